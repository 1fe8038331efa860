"""The ELM posture family a planner searches: every (``beta``, elbow) pair of each group size.

For a target point, each group size ``k`` gives a grid of ``n_beta`` values of ``beta``
over its whole range, each with both elbows (:class:`~baselines.elm.ELMGrid`). The
planner checks them with its collision checker; this module only builds and solves them.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from baselines import elm
from hrm_gym.geometry import segment_circle_distance
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import FloatArray, Joints, Obstacles, Points

__all__ = ["PostureFamily", "posture_family", "side_patterns", "default_groups", "Grid"]

#: A prepared grid of one group size (or of mixed sizes) and the chord deviation of each of its
#: postures (zero for mixed sizes, which have no chord bound).
Grid = tuple[elm.ELMGrid | elm.MixedGrid, FloatArray]


def side_patterns(m: int, count: int) -> list[tuple[float, ...]]:
    """Up to ``count`` patterns of sides for ``m`` equivalent links, the paper's (all +1) first.

    The first equivalent link is always +1 (its mirror is the same pattern with ``-beta``,
    which the grid holds). Then: alternating sides, one part bent either way (split after
    the first ``j`` links), and one link flipped, the splits and flips spread along the chain.
    """
    if m < 2 or count <= 1:
        return [(1.0,) * max(m, 1)]
    out: list[tuple[float, ...]] = [(1.0,) * m, tuple(1.0 if i % 2 == 0 else -1.0 for i in range(m))]
    for j in _spread(m - 1, m - 1):
        out.append(tuple(1.0 if i <= j else -1.0 for i in range(m)))
        out.append(tuple(-1.0 if i == j + 1 else 1.0 for i in range(m)))
    unique = list(dict.fromkeys(out))
    return unique[:count]


def _spread(size: int, count: int) -> list[int]:
    """``count`` indices of ``range(size)``, the middle first, then spread outwards."""
    order = sorted(range(size), key=lambda i: (abs(2 * i + 1 - size), i))
    return order[:count]


def default_groups(n: int) -> tuple[int, ...]:
    """Group sizes to search, the paper's 2 and 3 first, then every other divisor of ``n``."""
    divisors = [d for d in range(1, n + 1) if n % d == 0]
    first = [d for d in (2, 3) if d in divisors and n // d >= 2]
    return tuple(first + [d for d in divisors if d not in first])


class PostureFamily:
    """The grids of every group size, in tiers of preference, and which postures neighbour which.

    Args:
        spec: The arm.
        groups: Checked group sizes, in order of preference. The first two, where they are
            2 or 3, form the first tier; the rest the second. Where no group of 2 or 3 divides
            the arm (a prime number of links, say), groups of 2 and 3 mixed
            (:func:`~baselines.elm.mixed_patterns`, :class:`~baselines.elm.MixedGrid`) come first.
        n_beta: Values of ``beta`` per group, over its whole range.
    """

    def __init__(self, spec: ArmSpec, groups: tuple[int, ...], n_beta: int, sides: int = 1) -> None:
        self.spec, self.groups = spec, groups
        primary = [k for k in groups[:2] if k in (2, 3)] or list(groups[:1])
        grids = {
            k: [self._beta_grid(k, n_beta, pattern) for pattern in side_patterns(spec.n_links // k, sides)]
            for k in groups
        }
        #: Grids of groups of mixed sizes (where no group of 2 or 3 divides the arm), and the same
        #: solved together, one set per sizes: ``(sizes, beta, elbow, sides (S, m))``.
        self.mixed_grids, self._mixed_sets = self._mixed(n_beta, sides)
        tiers = [
            self.mixed_grids,
            [g for k in primary for g in grids[k]],
            [g for k in groups if k not in primary for g in grids[k]],
        ]
        #: Grids searched for one configuration: a tier only where those before have no free posture.
        self.tiers: list[list[Grid]] = [t for t in tiers if t]
        #: Grids of a path's waypoints, every group size at once (the mixed ones last).
        self.layer_grids: list[Grid] = [g for k in groups for g in grids[k]] + self.mixed_grids
        #: For every posture ``g`` of the concatenated layer grids, its neighbours (the next beta
        #: either way and the other elbow) are ``neighbour_index[neighbour_start[g]:neighbour_start[g + 1]]``.
        self.neighbour_start, self.neighbour_index = self._grid_neighbours(self.layer_grids)
        self._packed = elm.PackedGrids([grid for grid, _ in self.layer_grids if isinstance(grid, elm.ELMGrid)])
        #: For every posture of the layer grids: its group size (0 where it has no beta per
        #: equivalent link to adjust: one link per group, or one group), elbow and signed betas.
        self.profile_group, self.profile_elbow, self.profile_betas = self._profiles(self.layer_grids)

    def _beta_grid(self, k: int, n_beta: int, sides: tuple[float, ...]) -> Grid:
        """The prepared solver for every (beta, elbow) pair of group ``k`` and ``sides``, and each chord deviation."""
        m = self.spec.n_links // k
        if k == 1 or m == 1:
            betas = np.zeros(1)
        else:
            bmax = elm.beta_range(self.spec, k) * (1.0 - 1e-9)
            betas = np.linspace(-bmax, bmax, n_beta) if n_beta > 1 else np.zeros(1)
        beta, elbow = np.repeat(betas, 2), np.tile([1.0, -1.0], betas.size)
        return elm.ELMGrid(self.spec, k, beta, elbow, sides), elm.chord_deviation(self.spec, k, beta)

    def _mixed(
        self, n_beta: int, sides: int
    ) -> tuple[list[Grid], list[tuple[np.ndarray, FloatArray, FloatArray, FloatArray]]]:
        """A grid for every (beta, elbow) pair of each of :func:`~baselines.elm.mixed_patterns` and side pattern.

        Also the grids of one sizes as one set, for :func:`~baselines.elm.solve_mixed_sides`.
        """
        grids: list[Grid] = []
        sets = []
        for sizes in elm.mixed_patterns(self.spec.n_links):
            bmax = elm.mixed_beta_range(self.spec, sizes) * (1.0 - 1e-9)
            betas = np.linspace(-bmax, bmax, n_beta) if n_beta > 1 else np.zeros(1)
            beta, elbow = np.repeat(betas, 2), np.tile([1.0, -1.0], betas.size)
            patterns = side_patterns(len(sizes), sides)
            grids += [
                (elm.MixedGrid(self.spec, sizes, beta, elbow, pattern), np.zeros(beta.size)) for pattern in patterns
            ]
            sets.append((np.asarray(sizes, dtype=np.int64), beta, elbow, np.asarray(patterns, dtype=np.float64)))
        return grids, sets

    def _profiles(self, grids: list[Grid]) -> tuple[np.ndarray, FloatArray, list[FloatArray]]:
        """The group size, elbow and betas ``(m,)`` (``sides`` times ``beta``) of every posture of ``grids``."""
        group: list[int] = []
        elbow: list[float] = []
        betas: list[FloatArray] = []
        for grid, _ in grids:
            flat_beta = np.broadcast_to(grid.beta, np.broadcast_shapes(grid.beta.shape, grid.elbow.shape)).ravel()
            flat_elbow = np.broadcast_to(grid.elbow, flat_beta.shape).ravel()
            sides = grid.sides if grid.sides is not None else np.ones(grid.m)
            adjustable = grid.k > 1 and grid.m > 1
            for b, e in zip(flat_beta, flat_elbow):
                group.append(grid.k if adjustable else 0)
                elbow.append(float(e))
                betas.append(sides * b)
        return np.asarray(group, dtype=np.intp), np.asarray(elbow), betas

    @staticmethod
    def _grid_neighbours(grids: list[Grid]) -> tuple[np.ndarray, np.ndarray]:
        """The neighbours of every posture of the concatenated grids, as start offsets ``(G + 1,)`` and indices."""
        index: list[int] = []
        start = [0]
        offset = 0
        for grid, _ in grids:
            size = grid.beta.size
            for g in range(size):
                index.extend(offset + h for h in (g - 2, g + 2, g ^ 1) if 0 <= h < size)
                start.append(len(index))
            offset += size
        return np.asarray(start, dtype=np.intp), np.asarray(index, dtype=np.intp)

    def neighbour_pairs(self, sources: np.ndarray, open_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every (source, neighbour) pair of postures whose neighbour ``open_`` allows, in the order of ``sources``."""
        lo, hi = self.neighbour_start[sources], self.neighbour_start[sources + 1]
        counts = hi - lo
        src = np.repeat(sources, counts)
        within = np.arange(src.size) - np.repeat(np.cumsum(counts) - counts, counts)
        dst = self.neighbour_index[np.repeat(lo, counts) + within]
        keep = open_[dst]
        return src[keep], dst[keep]

    def layer(self, x: float, y: float) -> tuple[Joints, np.ndarray]:
        """Every posture of the layer grids reaching ``(x, y)`` ``(G, n)``, and which lie within the limits ``(G,)``."""
        xs, ys = np.array([x]), np.array([y])
        q, ok = self._with_mixed(xs, ys, *self._packed.solve(xs, ys, scalar=True))
        return q[0], ok[0]

    def layers(self, points: Points) -> tuple[Joints, np.ndarray]:
        """:meth:`layer` of every point ``(P, 2)`` at once: postures ``(P, G, n)`` and within the limits ``(P, G)``."""
        x, y = np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])
        return self._with_mixed(x, y, *self._packed.solve(x, y))

    def _with_mixed(self, x: FloatArray, y: FloatArray, q: Joints, ok: np.ndarray) -> tuple[Joints, np.ndarray]:
        """The packed grids' postures ``q`` ``(P, G, n)`` and ``ok`` with the mixed grids' appended."""
        if not self.mixed_grids:
            return q, ok
        solved = [elm.solve_mixed_sides(self.spec, *args, x, y) for args in self._mixed_sets]
        q_all = np.concatenate([q] + [part[0] for part in solved], axis=1)
        return q_all, np.concatenate([ok] + [part[1] for part in solved], axis=1)

    def chord_clearance_bound(
        self, sol: elm.GridSolution, k: int, deviation: FloatArray, obstacles: Obstacles
    ) -> FloatArray:
        """A lower bound on the clearance of every ``ok`` posture of a solved grid, from its equivalent links.

        Conservative: a real link never leaves its chord by more than the chord
        deviation, so chord clearance minus the deviation bounds the real clearance. ``-inf``
        (no bound) for groups of mixed sizes (``k`` 0).
        """
        if k == 0:
            return np.full(int(np.count_nonzero(sol.ok)), -np.inf)
        m = self.spec.n_links // k
        ok = sol.ok
        g = np.arange(m)
        ang = sol.alpha[ok][:, None] - g * sol.theta[ok][:, None]
        steps = sol.length[ok][:, None, None] * np.stack((np.cos(ang), np.sin(ang)), axis=-1)
        verts = np.zeros((ang.shape[0], m + 1, 2))
        np.cumsum(steps, axis=1, out=verts[:, 1:])
        d = segment_circle_distance(verts[:, :-1], verts[:, 1:], obstacles).min(axis=(1, 2))
        return d - deviation[ok] - 0.5 * self.spec.link_width


@lru_cache(maxsize=64)
def posture_family(spec: ArmSpec, groups: tuple[int, ...], n_beta: int, sides: int = 1) -> PostureFamily:
    """The :class:`PostureFamily` of these arguments, built once per process (it does not depend on the circles)."""
    return PostureFamily(spec, groups, n_beta, sides)
