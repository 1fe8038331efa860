"""The layered posture graph behind ``ELMPlanner.plan_path``.

Every searched posture of every end-effector waypoint is a node. A posture is reached when
the straight joint motion to it from the same posture at the previous waypoint is free (or,
failing any, from a neighbouring one), or, within a waypoint, from a neighbouring beta or the
other elbow. The result is traced back from the reached posture at the last waypoint with
the least joint motion, as keyframes: postures and the waypoint each reaches.

Posture changes within a waypoint are searched lazily: at the first waypoint, and at a later
one only where the postures reached there reach nothing at the next. A change within a
waypoint is a long joint motion, dear to check and to travel, and rarely needed where the
same posture carries on. Where the lazy search fails, the search with every waypoint's
changes is made.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numba import njit

from baselines.collision import CollisionChecker
from baselines.postures import PostureFamily
from hrm_gym.collide import motions_pass
from hrm_gym.type_aliases import FloatArray, Joints, Points

__all__ = ["PostureGraph", "Search"]

#: Postures of the last reached waypoint refined each time a search leaves the family.
_BRIDGE_SEEDS = 3
#: Waypoints whose postures are solved and checked together.
_LAYER_BATCH = 8


@dataclass(frozen=True)
class Search:
    """What a search found.

    Attributes:
        keyframes: Postures in order, each with the waypoint it reaches (-1 for a posture
            change within a waypoint, and for the start).
        ok: Whether the last waypoint was reached.
        reason: Empty when ``ok``; otherwise the waypoint where the search stopped, and why.
        left_out: Whether a failed search left a reached waypoint's posture changes unsearched
            (a search with every waypoint's might still succeed).
    """

    keyframes: list[tuple[Joints, int]]
    ok: bool
    reason: str
    left_out: bool = False


@dataclass
class _Layer:
    """The postures of one waypoint and how far the search got with them."""

    q: Joints
    free: np.ndarray
    reached: np.ndarray
    parent: np.ndarray  #: posture of the previous layer, or ``-2 - h`` for posture ``h`` of this one
    cost: FloatArray
    waypoint: int
    expanded: bool = False  #: whether its posture changes were searched (:meth:`PostureGraph._expand`)

    @classmethod
    def empty(cls, q: Joints, free: np.ndarray, waypoint: int) -> _Layer:
        size = free.size
        return cls(q, free, np.zeros(size, bool), np.full(size, -1, np.intp), np.full(size, np.inf), waypoint)

    def best(self) -> int:
        """The reached posture of least cost."""
        return int(np.argmin(np.where(self.reached, self.cost, np.inf)))


class PostureGraph:
    """Searches the posture family along waypoints with the checker's posture and motion tests.

    Args:
        family: The postures of each waypoint.
        checker: The collision checker.
        no_config_reason: Why no free posture reaches a point.
        refine: A posture moved onto a point off the family, or ``None`` where that fails;
            ``None`` for a search that never leaves the family.
        bridges: Times one search may leave the family for a refined posture.
        adjust: Free postures ``(A, n)`` reaching a point off the family (a ``beta`` per
            equivalent link), tried by a bridge after the refined ones; ``None`` for none.
    """

    def __init__(
        self,
        family: PostureFamily,
        checker: CollisionChecker,
        no_config_reason: Callable[[Points], str],
        refine: Callable[[Joints, Points], Joints | None] | None = None,
        bridges: int = 2,
        adjust: Callable[[Points], Joints] | None = None,
    ) -> None:
        self.family, self.checker, self._no_config_reason = family, checker, no_config_reason
        self._refine, self.bridges, self._adjust = refine, bridges, adjust

    def _layers(self, pts: Points) -> Iterator[_Layer]:
        """The free postures of every waypoint, solved and checked in batches of :data:`_LAYER_BATCH` waypoints.

        A search that stops early leaves the later waypoints unsolved.
        """
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        for lo in range(0, pts.shape[0], _LAYER_BATCH):
            q, within = self.family.layers(pts[lo : lo + _LAYER_BATCH])
            count, size = within.shape
            flat = np.ascontiguousarray(within).reshape(-1)
            idx = np.flatnonzero(flat)
            if idx.size:
                flat[idx] = self.checker.free(q.reshape(flat.size, -1)[idx])
            free = flat.reshape(count, size)
            yield from (_Layer.empty(q[i], free[i].copy(), lo + i) for i in range(count))

    def search(
        self, pts: Points, q0: Joints | None, max_skip: int, bridges: int | None = None, lazy: bool | None = None
    ) -> Search:
        """Postures through the waypoints ``pts`` ``(N, 2)``, from ``q0`` (checked free) if given.

        Up to ``max_skip`` consecutive intermediate waypoints may be left out where no free
        posture is reachable; the last never is. Where a waypoint is still not reached and the
        graph has a ``refine`` function, up to ``bridges`` (default :attr:`bridges`) times a posture of the last
        reached waypoint is moved onto it off the family (:meth:`_bridge`) and the search goes on
        from there. A failed search keeps the keyframes to the last waypoint it reached.

        Posture changes within a waypoint are searched lazily first (``lazy=None``); where that
        search fails and left a waypoint's changes unsearched, the search is made again with
        every waypoint's, so that it fails only where that one fails too. ``lazy=True`` makes
        the lazy search alone (its ``left_out`` says whether it left changes unsearched),
        ``False`` the other alone.
        """
        bridges = self.bridges if bridges is None else bridges
        found = self._search(pts, q0, max_skip, bridges, lazy=lazy is None or lazy)
        if lazy is not None or found.ok or not found.left_out:
            return found
        return self._search(pts, q0, max_skip, bridges, lazy=False)

    def _search(self, pts: Points, q0: Joints | None, max_skip: int, bridges: int, lazy: bool) -> Search:
        """:meth:`search`, with posture changes at every reached waypoint or (``lazy``) only where needed."""
        layers: list[_Layer] = []
        skipped = 0
        for i, (p, layer) in enumerate(zip(pts, self._layers(pts))):
            if not layers and q0 is None:
                layer.reached[:] = layer.free
                layer.cost[layer.free] = 0.0
            elif not layers and q0 is not None:
                idx = np.flatnonzero(layer.free)
                ok = self.checker.motions_free(np.broadcast_to(q0, (idx.size, q0.size)), layer.q[idx])
                layer.reached[idx[ok]] = True
                layer.cost[idx[ok]] = np.abs(layer.q[idx[ok]] - q0).sum(axis=1)
            else:
                self._continue(layers[-1], layer, layers[-1].reached)
                if not layer.reached.any() and not layers[-1].expanded:
                    self._continue(layers[-1], layer, self._expand(layers[-1]))
            if layer.reached.any() and (not layers or not lazy):
                self._expand(layer)
            if not layer.reached.any():
                if skipped < max_skip and i < len(pts) - 1:
                    skipped += 1
                    continue
                if layers and bridges > 0 and self._refine is not None:
                    bridged = self._bridge(self._refine, layers, pts, i, q0, max_skip, bridges - 1, lazy)
                    if bridged is not None:
                        return bridged
                why = "every free posture needs a colliding motion" if layer.free.any() else self._no_config_reason(p)
                partial = self._trace(layers, layers[-1].best()) if layers else []
                left_out = any(not reached.expanded for reached in layers)
                return Search(self._with_start(partial, q0), False, f"waypoint {i}: {why}", left_out)
            skipped = 0
            layers.append(layer)
        return Search(self._with_start(self._trace(layers, layers[-1].best()), q0), True, "")

    def _bridge(
        self,
        refine: Callable[[Joints, Points], Joints | None],
        layers: list[_Layer],
        pts: Points,
        i: int,
        q0: Joints | None,
        max_skip: int,
        bridges: int,
        lazy: bool,
    ) -> Search | None:
        """The search on from waypoint ``i`` through a posture off the family, or ``None``.

        The reached postures of least cost (at most :data:`_BRIDGE_SEEDS`) of the last reached
        layer (or the start ``q0``, where none was reached) are each refined onto
        ``pts[i]`` by ``refine``; then, with ``adjust``, its postures of ``pts[i]`` are tried from
        each of them. The first posture off the family that is free and reached by a free straight
        motion starts a search of the remaining waypoints, and the first such search that succeeds is kept.
        """
        if layers:
            prev = layers[-1]
        else:  # from the start itself, which the keyframes begin with anyway
            assert q0 is not None
            prev = _Layer.empty(q0[None], np.ones(1, bool), -1)
            prev.reached[0], prev.cost[0] = True, 0.0
        order = np.flatnonzero(prev.reached)
        order = order[np.argsort(prev.cost[order], kind="stable")][:_BRIDGE_SEEDS]
        for h, q_b in self._bridge_postures(refine, prev, order, pts[i]):
            head = (self._trace(layers, int(h)) if layers else []) + [(q_b, i)]
            if i == len(pts) - 1:
                return Search(self._with_start(head, q0), True, "")
            rest = self._search(pts[i + 1 :], q_b, max_skip, bridges, lazy)
            if rest.ok:
                tail = [(q, w + i + 1 if w >= 0 else -1) for q, w in rest.keyframes[1:]]
                return Search(self._with_start(head + tail, q0), True, "")
        return None

    def _bridge_postures(
        self, refine: Callable[[Joints, Points], Joints | None], prev: _Layer, order: np.ndarray, point: Points
    ) -> Iterator[tuple[int, Joints]]:
        """Pairs of a reached posture of ``prev`` (in ``order``) and a free posture on ``point`` off the family.

        Each pair is joined by a free straight motion: the refined postures first, then the adjusted ones.
        """
        for h in order:
            q_b = refine(prev.q[h], point)
            if q_b is None or not self.checker.free(q_b[None])[0]:
                continue
            if self.checker.motions_free(prev.q[h][None], q_b[None])[0]:
                yield int(h), q_b
        adjusted = self._adjust(point) if self._adjust is not None and order.size else np.zeros((0, 0))
        if adjusted.shape[0] == 0:
            return
        src = np.repeat(order, adjusted.shape[0])
        dst = np.tile(np.arange(adjusted.shape[0]), order.size)
        ok = self.checker.motions_free(prev.q[src], adjusted[dst])
        for h, a in zip(src[ok], dst[ok]):
            yield int(h), adjusted[a]

    def _continue(self, prev: _Layer, layer: _Layer, sources: np.ndarray) -> None:
        """Reach postures of a new layer from the ``sources`` of the previous one, in place.

        The same posture first, then, where none passes, neighbours.
        """
        same = np.flatnonzero(sources & layer.free)
        g = same[self.checker.motions_free(prev.q[same], layer.q[same])]
        if g.size:
            layer.reached[g], layer.parent[g] = True, g
            layer.cost[g] = prev.cost[g] + np.abs(layer.q[g] - prev.q[g]).sum(axis=1)
            return
        src, dst = self.family.neighbour_pairs(np.flatnonzero(sources), layer.free)
        if not src.size:
            return
        ok = self.checker.motions_free(prev.q[src], layer.q[dst])
        src, dst = src[ok], dst[ok]
        cost = prev.cost[src] + np.abs(layer.q[dst] - prev.q[src]).sum(axis=1)
        # Per posture, the pair of least cost (the first of equal ones).
        order = np.lexsort((np.arange(dst.size), cost, dst))
        first = order[np.unique(dst[order], return_index=True)[1]]
        layer.reached[dst[first]], layer.parent[dst[first]], layer.cost[dst[first]] = True, src[first], cost[first]

    def _expand(self, layer: _Layer) -> np.ndarray:
        """Reach more free postures of one layer by posture changes (next beta, other elbow), in place.

        Breadth first from the reached postures: each newly reached posture from its first
        passed pair, in the order they were found (:func:`_flood`); the costs are then added
        round by round, since a round's sources are the last round's postures. Returns
        which postures it reached.
        """
        layer.expanded = True
        family = self.family
        src, dst, rounds = _flood(
            layer.q,
            layer.free,
            layer.reached,
            family.neighbour_start,
            family.neighbour_index,
            *self.checker.motion_params(),
        )
        layer.reached[dst], layer.parent[dst] = True, -2 - src
        for lo, hi in zip(rounds[:-1], rounds[1:]):
            s, d = src[lo:hi], dst[lo:hi]
            layer.cost[d] = layer.cost[s] + np.abs(layer.q[d] - layer.q[s]).sum(axis=1)
        new = np.zeros(layer.free.size, bool)
        new[dst] = True
        return new

    @staticmethod
    def _trace(layers: list[_Layer], best: int) -> list[tuple[Joints, int]]:
        """The keyframes ending at posture ``best`` of the last layer."""
        keyframes: list[tuple[Joints, int]] = []
        g = best
        for layer in reversed(layers):
            chain = [(layer.q[g], layer.waypoint)]
            while layer.parent[g] <= -2:  # posture changes within the layer
                g = -2 - layer.parent[g]
                chain.append((layer.q[g], -1))
            keyframes.extend(chain)
            g = layer.parent[g]
        keyframes.reverse()
        return keyframes

    @staticmethod
    def _with_start(keyframes: list[tuple[Joints, int]], q0: Joints | None) -> list[tuple[Joints, int]]:
        return keyframes if q0 is None else [(q0, -1), *keyframes]


@njit(cache=True)
def _flood(
    q: FloatArray,
    free: np.ndarray,
    reached: np.ndarray,
    start: np.ndarray,
    index: np.ndarray,
    l0: float,
    width: float,
    circles: FloatArray,
    margin: float,
    self_margin: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The postures of one layer reached from ``reached`` by checked posture changes, breadth first.

    Each round checks every pair of a frontier posture (in order) and a neighbour
    (``index[start[g]:start[g + 1]]``) that is free and not yet reached, and reaches each
    neighbour from its first passed pair. Returns the pairs that reached a posture
    (``src``, ``dst``) in that order, and where each round's pairs begin and end.
    """
    done = reached.copy()
    frontier = np.flatnonzero(done)
    src_all, dst_all = np.empty(0, np.int64), np.empty(0, np.int64)
    rounds = [0]
    while frontier.size:
        count = 0
        for g in frontier:
            for e in range(start[g], start[g + 1]):
                count += free[index[e]] and not done[index[e]]
        if count == 0:
            break
        src, dst = np.empty(count, np.int64), np.empty(count, np.int64)
        k = 0
        for g in frontier:
            for e in range(start[g], start[g + 1]):
                h = index[e]
                if free[h] and not done[h]:
                    src[k], dst[k] = g, h
                    k += 1
        passed = motions_pass(q[src], q[dst], l0, width, circles, margin, self_margin)
        first = np.zeros(count, np.bool_)
        for p in range(count):
            if passed[p] and not done[dst[p]]:
                done[dst[p]] = True
                first[p] = True
        src_all = np.concatenate((src_all, src[first]))
        dst_all = np.concatenate((dst_all, dst[first]))
        rounds.append(src_all.size)
        frontier = dst[first]
    return src_all, dst_all, np.array(rounds)
