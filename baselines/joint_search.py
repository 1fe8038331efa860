"""A seeded bidirectional RRT in joint space (RRT-Connect), for where no end-effector route gives a plan.

    path = connect(checker, q_start, goals, np.random.default_rng(0))   # (K, n) keyframes, or None
    path = shorten(checker, path, np.random.default_rng(0))             # fewer, shorter motions

The equivalent-links search follows the end effector along routes around the circles; from
a start curled among many circles every route may need a posture the family has not, while
a joint-space search still finds a way. One tree grows from the start and one from every
goal posture at once; each extends towards a uniform sample within the joint limits by at
most ``step`` of point travel (:func:`hrm_gym.kinematics.max_point_travel`, also the metric
of the nearest node), and the other tree then tries to join the new node by one straight
motion, else by steps towards it. A tree's path wanders; :func:`shorten` then drops the
keyframes a free straight motion skips and tries random shortcuts between points of the
path, as sampling planners' path simplifiers do (OMPL's ``PathSimplifier``). Every motion
between keyframes is checked by the :class:`~baselines.collision.CollisionChecker`, so a path
is as safe as any plan of the planner. The same inputs and generator state give the same path.
"""

from __future__ import annotations

import numpy as np

from baselines.collision import CollisionChecker
from hrm_gym.kinematics import max_point_travel
from hrm_gym.type_aliases import Joints

__all__ = ["connect", "shorten"]

#: Steps towards a new node that the other tree takes at most when one straight motion does not join them
#: (a bound on the tree's growth per sample; the steps stop earlier where a motion is blocked).
_JOIN_STEPS = 64


class _Tree:
    """Nodes ``(N, n)`` grown in place (the arrays double when full), each with its parent's index (-1 for a root)."""

    def __init__(self, roots: Joints) -> None:
        count, n = roots.shape
        self.q = np.empty((max(64, 2 * count), n))
        self.q[:count] = roots
        self.parent = np.full(self.q.shape[0], -1, dtype=np.intp)
        self.size = count

    def nearest(self, q: Joints, lever: np.ndarray) -> int:
        """The node nearest ``q`` in point travel."""
        return int(np.argmin(np.abs(self.q[: self.size] - q) @ lever))

    def add(self, q: Joints, parent: int) -> int:
        """Append ``q`` as a child of ``parent``; its index."""
        if self.size == self.q.shape[0]:
            self.q = np.concatenate((self.q, np.empty_like(self.q)))
            self.parent = np.concatenate((self.parent, np.full_like(self.parent, -1)))
        self.q[self.size], self.parent[self.size] = q, parent
        self.size += 1
        return self.size - 1

    def branch(self, node: int) -> list[Joints]:
        """The postures from a root to ``node``."""
        out = []
        while node >= 0:
            out.append(self.q[node])
            node = int(self.parent[node])
        return out[::-1]


def _towards(q_from: Joints, q_to: Joints, lever: np.ndarray, step: float) -> Joints:
    """``q_to``, or the posture ``step`` of point travel from ``q_from`` towards it."""
    travel = float(np.abs(q_to - q_from) @ lever)
    return q_to if travel <= step else q_from + (step / travel) * (q_to - q_from)


def connect(
    checker: CollisionChecker,
    q_start: Joints,
    goals: Joints,
    rng: np.random.Generator,
    samples: int = 4000,
    step: float | None = None,
) -> Joints | None:
    """Keyframes ``(K, n)`` from ``q_start`` to one of ``goals`` ``(G, n)``, every straight motion between them free.

    Args:
        checker: The collision checker of the arm and its circles.
        q_start: A free start posture ``(n,)``.
        goals: Free goal postures ``(G, n)``, all roots of the goal tree.
        rng: The generator of the samples.
        samples: Samples drawn at most before giving up.
        step: Point travel of one extension [m]; ``None`` for the reach (long steps: the other
            tree joins by as many as it takes, so the trees meet where the space is open).

    Returns:
        The keyframes, start first and a goal last, or ``None`` when the trees did not meet.
    """
    spec = checker.spec
    if goals.shape[0] == 0:
        return None
    lever = max_point_travel(np.eye(spec.n_links), spec)
    step = spec.reach if step is None else step
    direct = checker.motions_free(np.broadcast_to(q_start, goals.shape), goals)
    if direct.any():
        return np.stack((q_start, goals[int(np.argmax(direct))]))
    start_tree = _Tree(q_start[None])
    goal_tree = _Tree(goals)
    grow, other = start_tree, goal_tree
    lim = spec.joint_limit
    for _ in range(samples):
        sample = rng.uniform(-lim, lim, spec.n_links)
        near = grow.nearest(sample, lever)
        q_new = _towards(grow.q[near], sample, lever, step)
        if not checker.motions_free(grow.q[near], q_new)[0]:  # the end is tested with the full margin
            grow, other = other, grow
            continue
        new = grow.add(q_new, near)
        joined = _join(other, q_new, checker, lever, step)
        if joined is not None:
            ends = {id(grow): new, id(other): joined}
            path = start_tree.branch(ends[id(start_tree)]) + goal_tree.branch(ends[id(goal_tree)])[::-1]
            return np.array(path)
        grow, other = other, grow
    return None


def _join(tree: _Tree, q: Joints, checker: CollisionChecker, lever: np.ndarray, step: float) -> int | None:
    """The node of ``tree`` at ``q`` after joining it, by one straight motion or by steps; ``None`` if blocked."""
    near = tree.nearest(q, lever)
    if checker.motions_free(tree.q[near], q)[0]:
        return tree.add(q, near)
    for _ in range(_JOIN_STEPS):
        q_next = _towards(tree.q[near], q, lever, step)
        if not checker.motions_free(tree.q[near], q_next)[0]:
            return None
        near = tree.add(q_next, near)
        if q_next is q:
            return near
    return None


def shorten(checker: CollisionChecker, keys: Joints, rng: np.random.Generator, tries: int = 100) -> Joints:
    """A path of keyframes ``(K, n)`` no longer than ``keys`` in any joint's travel, its motions all free.

    First, from each kept keyframe the farthest one that a free straight motion reaches is kept
    next. Then ``tries`` times two points are drawn along the path (on two different motions);
    where the straight motion between them is free it replaces the stretch between them. A
    straight motion is never longer than the stretch it replaces, so no joint's travel grows;
    the ends stay.
    """
    keys = np.asarray(keys, dtype=np.float64)
    kept = [0]
    while kept[-1] < keys.shape[0] - 1:
        i = kept[-1]
        ahead = np.arange(i + 1, keys.shape[0])
        free = checker.motions_free(np.broadcast_to(keys[i], (ahead.size, keys.shape[1])), keys[ahead])
        kept.append(int(ahead[free].max()) if free.any() else i + 1)
    path = keys[kept]
    for _ in range(tries):
        if path.shape[0] < 3:
            break
        i, j = np.sort(rng.choice(path.shape[0] - 1, size=2, replace=False))
        a = path[i] + rng.random() * (path[i + 1] - path[i])
        b = path[j] + rng.random() * (path[j + 1] - path[j])
        if checker.motions_free(a, b)[0]:
            path = np.concatenate((path[: i + 1], a[None], b[None], path[j + 1 :]))
    return path
