"""Named, seeded, reproducible scenes: obstacles, start posture, target (and a target path).

Coordinates of the fixed scenes are given for an arm of reach 0.6 m (the default six
links of 0.1 m) and scaled by ``spec.reach / 0.6`` for other arms.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np
from numba import njit

from hrm_gym.geometry import (
    _boxes_clear,
    _link_boxes,
    as_obstacles,
    circles_clear,
    link_clearances,
    postures_self_clear,
    segment_circle_distance,
    self_clearance,
    self_clearance_bound,
)
from hrm_gym.kinematics import _chain_many, _chain_one, chain_points, max_point_travel
from hrm_gym.paths import line_arc_line
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import FloatArray, Joints, Obstacles, Points

__all__ = [
    "Scene",
    "SCENARIOS",
    "HARD_FAMILIES",
    "make_scene",
    "random_scene",
    "hard_scene",
    "witness_motion",
    "certificate_clearance",
]

_REF_REACH = 0.6
_CHUNK = 50


@dataclass(frozen=True)
class Scene:
    """One episode's world.

    Attributes:
        name: Scenario name.
        obstacles: ``(K, 3)`` circles ``(x, y, radius)`` [m].
        q0: Start joint angles ``(n,)`` [rad], collision-free.
        target: End-effector goal ``(2,)`` [m]; for a tracking scene, the path's first point.
        path: For tracking scenes, the target's position at every control step ``(T, 2)``;
            else ``None``.
        waypoints: For path-following scenes, the end-effector path a planner may follow
            (the paper's line-arc-line); else ``None``.
        witness: Keyframe postures ``(W, n)`` of a motion, straight in joint space between
            them, from ``q0`` to a posture on the target: the scene's certificate that it
            is solvable (see :func:`certificate_clearance`); ``None`` where none is known.
    """

    name: str
    obstacles: Obstacles
    q0: Joints
    target: Points
    path: Points | None = None
    waypoints: Points | None = field(default=None)
    witness: Joints | None = field(default=None)


def _scaled(spec: ArmSpec, xy: list[list[float]] | list[float]) -> np.ndarray:
    return np.asarray(xy, dtype=np.float64) * (spec.reach / _REF_REACH)


def _curl(spec: ArmSpec, first: float, rest: float) -> Joints:
    """A start posture: joint 0 at ``first``, every other joint at ``rest`` per 6 links [rad]."""
    q = np.full(spec.n_links, rest * 6.0 / spec.n_links)
    q[0] = first
    return np.clip(q, -spec.joint_limit, spec.joint_limit)


def _paper_single(spec: ArmSpec, rng: np.random.Generator) -> Scene:
    del rng
    obstacles = np.hstack((_scaled(spec, [[0.5, 0.0]]), _scaled(spec, [[0.05]])))
    return Scene(
        "paper-single",
        obstacles,
        _curl(spec, -0.75, 0.12),
        _scaled(spec, [0.42, 0.24]),
    )


def _paper_multi(spec: ArmSpec, rng: np.random.Generator) -> Scene:
    del rng
    xy = _scaled(spec, [[0.47, 0.02], [0.22, 0.33], [0.2, -0.34]])
    radii = _scaled(spec, [[0.05], [0.04], [0.04]])
    q0 = _curl(spec, -0.6, 0.15)
    start, goal = chain_points(q0, spec.link_length)[-1], _scaled(spec, [0.45, 0.25])
    # Line - arc - line around the first circle (inflated by 4 cm) on its base side,
    # clockwise: its far side lies at the edge of the reach.
    waypoints = line_arc_line(start, goal, xy[0], radii[0, 0] + 0.04 * spec.reach / _REF_REACH, side=-1)
    return Scene("paper-multi", np.hstack((xy, radii)), q0, goal, waypoints=waypoints)


def _circle_track(spec: ArmSpec, rng: np.random.Generator, steps: int = 150) -> Scene:
    del rng
    # Centre and radius chosen so that one ELM posture family covers the whole circle.
    centre, radius = _scaled(spec, [0.4, 0.0]), 0.1 * spec.reach / _REF_REACH
    ang = np.linspace(0.0, 2.0 * math.pi, steps + 1)
    path = centre + radius * np.stack((np.cos(ang), np.sin(ang)), axis=1)
    return Scene("circle-track", np.zeros((0, 3)), _curl(spec, -0.5, 0.2), path[0].copy(), path=path)


def _narrow(spec: ArmSpec, rng: np.random.Generator) -> Scene:
    del rng
    # Two circles leave a gap of four link widths; the straight start threads it and the
    # target lies beyond it, off the axis.
    r = 0.08 * spec.reach / _REF_REACH
    gap = 4.0 * spec.link_width
    cx = 0.3 * spec.reach / _REF_REACH
    half = r + 0.5 * gap
    obstacles = np.array([[cx, half, r], [cx, -half, r]])
    return Scene("narrow", obstacles, _curl(spec, 0.0, 0.0), _scaled(spec, [0.52, 0.1]))


def _straight_motion(q_from: Joints, q_to: Joints, spec: ArmSpec, max_move: float) -> Joints:
    """Samples of the straight joint motion, so dense that no link point moves more than ``max_move``."""
    count = max(2, int(math.ceil(float(max_point_travel(q_to - q_from, spec)) / max_move)) + 1)
    t = np.linspace(0.0, 1.0, count)[:, None]
    return q_from + t * (q_to - q_from)


def _self_clear(q: Joints, spec: ArmSpec, margin: float) -> bool:
    """Whether every configuration keeps ``margin`` between non-adjacent links (cheap bound first)."""
    unsure = self_clearance_bound(q, spec) < margin
    return not unsure.any() or bool(self_clearance(q[unsure], spec).min() > margin)


def _candidates_ok(cand: Obstacles, witness: Joints, target: Points, spec: ArmSpec, clearance_min: float) -> np.ndarray:
    """Which candidate circles keep ``clearance_min`` from the witness and twice that from the target."""
    ok = np.hypot(*(target - cand[:, :2]).T) - cand[:, 2] >= 2.0 * clearance_min
    ok &= np.hypot(cand[:, 0], cand[:, 1]) - cand[:, 2] > 2.0 * clearance_min  # off the base
    if ok.any():
        ok[ok] = circles_clear(witness, spec, cand[ok], clearance_min)
    return ok


def random_scene(
    spec: ArmSpec,
    rng: np.random.Generator,
    n_obstacles: int | None = None,
    max_obstacles: int = 5,
    clearance_min: float | None = None,
) -> Scene:
    """A random scene, solvable by construction but not by a straight joint move.

    The start ``q0`` is a mild curl; the target is the end effector of a random goal
    posture. The witness is a motion from ``q0`` through a random middle posture to the
    goal posture, straight in joint space on each leg. Circles are drawn and kept only
    where the whole witness keeps ``clearance_min`` from them (so a collision-free
    motion from start to target exists) and the target keeps twice that; the first
    circle is drawn across the straight joint-space motion from start to goal where one
    fits, so that going straight in joint space collides. 1000 candidate circles are
    drawn for the ``n_obstacles`` kept; in a crowded draw fewer may remain.

    Args:
        spec: The arm.
        rng: Random generator (the environment's ``np_random``).
        n_obstacles: Number of circles; drawn from ``0..max_obstacles`` when ``None``.
        max_obstacles: Upper bound for the drawn number.
        clearance_min: Clearance kept along the witness [m]; ``None`` for 2 cm per 0.6 m of reach.
    """
    scale = spec.reach / _REF_REACH
    if clearance_min is None:
        clearance_min = 0.02 * scale
    found, circles, target, witness = _draw_random(
        rng,
        spec.n_links,
        spec.link_length,
        spec.link_width,
        spec.joint_limit,
        float(clearance_min),
        -1 if n_obstacles is None else int(n_obstacles),
        int(max_obstacles),
    )
    if not found:  # pragma: no cover - only for arms whose links are nearly as wide as long
        raise RuntimeError("could not draw a goal posture free of self-collision for this arm")
    return Scene("random", circles, witness[0].copy(), target, witness=witness)


@njit(cache=True)
def _lerp(q_from: Joints, q_to: Joints, link_length: float, max_move: float) -> Joints:
    """:func:`_straight_motion`, compiled: ``numpy.linspace`` and the travel bound, operation for operation."""
    n = q_from.shape[0]
    travel = 0.0
    for i in range(n):
        travel += abs(q_to[i] - q_from[i]) * (link_length * (n - i))
    count = max(2, int(math.ceil(travel / max_move)) + 1)
    step = 1.0 / (count - 1)
    out = np.empty((count, n))
    for t in range(count):
        f = 1.0 if t == count - 1 else float(t) * step + 0.0
        for i in range(n):
            out[t, i] = q_from[i] + f * (q_to[i] - q_from[i])
    return out


@njit(cache=True)
def _circles_ok(
    cand: Obstacles,
    points: Points,
    frames: FloatArray,
    box: FloatArray,
    target: Points,
    half_width: float,
    clearance_min: float,
) -> np.ndarray:
    """:func:`_candidates_ok`, compiled, on the witness's :func:`~hrm_gym.geometry._link_boxes`."""
    ok = np.empty(cand.shape[0], dtype=np.bool_)
    for k in range(cand.shape[0]):
        to_target = math.hypot(target[0] - cand[k, 0], target[1] - cand[k, 1]) - cand[k, 2] >= 2.0 * clearance_min
        ok[k] = to_target and math.hypot(cand[k, 0], cand[k, 1]) - cand[k, 2] > 2.0 * clearance_min
    if ok.any():
        ok[ok] = _boxes_clear(points, frames, box, cand[ok], half_width, clearance_min)
    return ok


@njit(cache=True)
def _draw_random(
    rng: np.random.Generator,
    n: int,
    l0: float,
    width: float,
    lim: float,
    clearance_min: float,
    n_obstacles: int,
    max_obstacles: int,
) -> tuple[bool, Obstacles, Points, Joints]:
    """The draws and tests of :func:`random_scene`, compiled, in its order and arithmetic.

    ``n_obstacles`` below 0 draws it from ``0..max_obstacles``. Returns whether a goal posture
    was found, the circles ``(K, 3)``, the target and the witness ``(3, n)`` (start, middle
    and goal postures).
    """
    count = int(rng.integers(0, max_obstacles + 1)) if n_obstacles < 0 else n_obstacles
    found, keyframes, target, points = _draw_witness(rng, n, l0, width, lim, clearance_min)
    if not found:
        return found, np.empty((0, 3)), target, keyframes
    direct = _lerp(keyframes[0], keyframes[2], l0, clearance_min)
    circles = _draw_circles(rng, direct, points, target, l0, width, clearance_min, count)
    return found, circles, target, keyframes


@njit(cache=True)
def _draw_witness(
    rng: np.random.Generator, n: int, l0: float, width: float, lim: float, clearance_min: float
) -> tuple[bool, Joints, Points, Points]:
    """The start, middle and goal postures ``(3, n)`` of a random scene, its target and the witness's joint points.

    The first value is whether a goal posture free of self-collision was found.
    """
    reach = n * l0
    q0 = np.minimum(np.maximum(rng.uniform(-0.25, 0.25, n), -lim), lim)
    q0[0] = rng.uniform(-0.8, 0.8) * min(lim, 1.2)
    shrink = 6.0 / max(n, 6)
    start = _chain_one(q0, l0)[-1]
    keyframes = np.empty((3, n))
    keyframes[0] = q0
    for _ in range(10_000):
        q_goal = rng.uniform(-0.7 * lim, 0.7 * lim, n) * shrink
        q_goal[0] = rng.uniform(-lim, lim)
        q_mid = rng.uniform(-0.7 * lim, 0.7 * lim, n) * shrink
        q_mid[0] = rng.uniform(-lim, lim)
        target = _chain_one(q_goal, l0)[-1]
        dx, dy = target[0] - start[0], target[1] - start[1]
        if not (math.sqrt(dx * dx + dy * dy) > 0.15 * reach and math.hypot(target[0], target[1]) > 0.25 * reach):
            continue
        # Sampled so no link point moves more than clearance_min between samples: the whole
        # motion then keeps at least half of clearance_min.
        witness = np.concatenate((_lerp(q0, q_mid, l0, clearance_min), _lerp(q_mid, q_goal, l0, clearance_min)))
        points = _chain_many(witness, l0)
        if postures_self_clear(witness, points, l0, width, 0.25 * width):
            keyframes[1], keyframes[2] = q_mid, q_goal
            return True, keyframes, target, points
    return False, keyframes, start, np.empty((0, n + 1, 2))


@njit(cache=True)
def _draw_circles(
    rng: np.random.Generator,
    direct: Joints,
    points: Points,
    target: Points,
    l0: float,
    width: float,
    clearance_min: float,
    count: int,
) -> Obstacles:
    """Up to ``count`` circles ``(K, 3)`` clear of the witness (its joint points), as :func:`random_scene` draws them.

    The first sits on a link point of the straight joint move ``direct`` (so that move
    collides), the others anywhere; each keeps ``clearance_min`` from the witness, twice that
    from the target and does not overlap another.
    """
    n = points.shape[1] - 1
    scale = n * l0 / _REF_REACH
    frames, box = _link_boxes(points)
    circles = np.empty((count, 3))
    kept = 0
    if count > 0:
        pts = _chain_many(direct[rng.integers(0, len(direct), _CHUNK)], l0)
        links = rng.integers(0, n, _CHUNK)
        s = rng.uniform(0.0, 1.0, _CHUNK)
        cand = np.empty((_CHUNK, 3))
        for k in range(_CHUNK):
            for c in range(2):
                cand[k, c] = (1 - s[k]) * pts[k, links[k], c] + s[k] * pts[k, links[k] + 1, c]
        cand[:, 2] = rng.uniform(0.02, 0.06, _CHUNK) * scale
        ok = _circles_ok(cand, points, frames, box, target, 0.5 * width, clearance_min)
        if ok.any():
            circles[0] = cand[np.flatnonzero(ok)[0]]
            kept = 1
    for _ in range(1000 // _CHUNK):  # the others anywhere, tested in chunks
        if kept >= count:
            break
        dist = rng.uniform(0.2, 0.95, _CHUNK) * (n * l0)
        ang = rng.uniform(-0.75 * math.pi, 0.75 * math.pi, _CHUNK)
        cand = np.empty((_CHUNK, 3))
        cand[:, 0], cand[:, 1] = dist * np.cos(ang), dist * np.sin(ang)
        cand[:, 2] = rng.uniform(0.02, 0.06, _CHUNK) * scale
        for j in np.flatnonzero(_circles_ok(cand, points, frames, box, target, 0.5 * width, clearance_min)):
            if kept >= count:
                break
            if not _overlaps(circles[:kept], cand[j]):
                circles[kept] = cand[j]
                kept += 1
    return circles[:kept].copy()


@njit(cache=True)
def _overlaps(circles: Obstacles, circle: FloatArray) -> bool:
    """Whether ``circle`` overlaps any of ``circles``."""
    for m in range(circles.shape[0]):
        if math.hypot(circles[m, 0] - circle[0], circles[m, 1] - circle[1]) < circles[m, 2] + circle[2]:
            return True
    return False


#: The hard families: clutter (6-10 circles), narrow gaps (pairs of circles a witness
#: threads), wrap-around (a circle between the start and the target), behind the base;
#: curled starts (anywhere within the limits, 1-5 circles of 1-8 cm, targets from 15 % to
#: 95 % of the reach) and dense clutter (7-12 circles of 1-8 cm, the same targets).
HARD_FAMILIES = ("clutter", "gap", "wrap", "behind", "curled", "dense", "scatter")
#: Families whose targets lie anywhere from 15 % to 95 % of the reach, with circles of 1-8 cm.
_WIDE_FAMILIES = ("curled", "dense", "scatter")
#: Middle postures a ``scatter`` scene tries for its witness.
_SCATTER_TRIES = 64
#: Control steps a witness may take at ``max_delta = 0.05`` rad a step (of the 150 an episode has).
_WITNESS_STEPS = 100
_WITNESS_STEP = 0.05


def witness_motion(scene: Scene, spec: ArmSpec, max_move: float) -> Joints:
    """The scene's witness as postures so dense that no link point moves more than ``max_move`` between them."""
    if scene.witness is None:
        raise ValueError(f"scene {scene.name!r} has no witness")
    legs = [_straight_motion(a, b, spec, max_move) for a, b in zip(scene.witness[:-1], scene.witness[1:])]
    return np.vstack(legs)


def certificate_clearance(scene: Scene, spec: ArmSpec, max_move: float = 5e-4) -> tuple[float, float]:
    """Smallest obstacle and self clearance along the witness, sampled every ``max_move`` of link travel [m].

    A scene is certified solvable when both are positive, the witness starts at ``q0``,
    stays within the joint limits and ends on the target.
    """
    q = witness_motion(scene, spec, max_move)
    obstacle = math.inf
    selfc = math.inf
    for start in range(0, q.shape[0], 2000):
        part = q[start : start + 2000]
        if scene.obstacles.shape[0]:
            obstacle = min(obstacle, float(link_clearances(part, spec, scene.obstacles).min()))
        unsure = self_clearance_bound(part, spec) < spec.link_width
        if unsure.any():
            selfc = min(selfc, float(self_clearance(part[unsure], spec).min()))
    return obstacle, selfc


def _start_posture(spec: ArmSpec, rng: np.random.Generator) -> Joints:
    """Small random joint angles, the base turned anywhere within 0.8 of its range."""
    lim = spec.joint_limit
    q0 = np.clip(rng.uniform(-0.25, 0.25, spec.n_links) * 6.0 / max(spec.n_links, 6), -lim, lim)
    q0[0] = rng.uniform(-0.8, 0.8) * lim
    return q0


def _random_posture(spec: ArmSpec, rng: np.random.Generator, behind: bool) -> Joints:
    """A posture within the limits; with ``behind``, one curled to one side (its tip tends to the back)."""
    lim, shrink = spec.joint_limit, 6.0 / max(spec.n_links, 6)
    if behind:
        sign = rng.choice([-1.0, 1.0])
        q = sign * rng.uniform(0.2, 0.9, spec.n_links) * lim * shrink
        q[0] = sign * rng.uniform(0.6, 1.0) * lim
        return q
    q = rng.uniform(-0.7 * lim, 0.7 * lim, spec.n_links) * shrink
    q[0] = rng.uniform(-lim, lim)
    return q


def _witness_steps(keyframes: Joints) -> int:
    """Control steps the witness takes when every joint moves at most ``_WITNESS_STEP`` a step."""
    return int(sum(math.ceil(np.abs(b - a).max() / _WITNESS_STEP) for a, b in zip(keyframes[:-1], keyframes[1:])))


def _curled_posture(spec: ArmSpec, rng: np.random.Generator) -> Joints:
    """A posture drawn anywhere within the limits (for more than 12 links, within 12 / n of them)."""
    return rng.uniform(-1.0, 1.0, spec.n_links) * spec.joint_limit * min(1.0, 12.0 / spec.n_links)


def _spread_goal_posture(spec: ArmSpec, rng: np.random.Generator) -> Joints:
    """A posture drawn as :func:`_curled_posture`, its end effector near a distance drawn from 15-95 % of the reach.

    Of 64 such postures, the one nearest the drawn distance: uniform joint angles alone
    seldom put the end effector near the base.
    """
    want = rng.uniform(0.15, 0.95) * spec.reach
    pool = np.stack([_curled_posture(spec, rng) for _ in range(64)])
    dist = np.hypot(*chain_points(pool, spec.link_length)[:, -1].T)
    return pool[int(np.argmin(np.abs(dist - want)))]


def _random_circles(spec: ArmSpec, rng: np.random.Generator, count: int, wide: bool = False) -> Obstacles:
    """``count`` candidate circles of 2-7 cm (per 0.6 m of reach) between 25 % and 90 % of the reach.

    With ``wide``: of 1-8 cm, between 15 % and 95 % of the reach.
    """
    scale = spec.reach / _REF_REACH
    (near, far), (small, large) = ((0.15, 0.95), (0.01, 0.08)) if wide else ((0.25, 0.9), (0.02, 0.07))
    dist = rng.uniform(near, far, count) * spec.reach
    ang = rng.uniform(-math.pi, math.pi, count)
    return np.column_stack((dist * np.cos(ang), dist * np.sin(ang), rng.uniform(small, large, count) * scale))


def _add_circles(circles: list[np.ndarray], cand: Obstacles, ok: np.ndarray, limit: int) -> None:
    """Append the accepted candidates that overlap no kept circle, up to ``limit`` in all."""
    for c in cand[ok]:
        if len(circles) >= limit:
            return
        if circles:
            kept = np.asarray(circles)
            if np.any(np.hypot(*(kept[:, :2] - c[:2]).T) < kept[:, 2] + c[2]):
                continue
        circles.append(c)


def _room(points: Points, witness: Joints, spec: ArmSpec) -> np.ndarray:
    """Distance from each point ``(P, 2)`` to the surface of the arm anywhere along the witness [m]."""
    tiny = 1e-9
    out = np.empty(points.shape[0])
    for lo in range(0, points.shape[0], _CHUNK):
        probe = np.column_stack((points[lo : lo + _CHUNK], np.full(len(points[lo : lo + _CHUNK]), tiny)))
        out[lo : lo + _CHUNK] = link_clearances(witness, spec, probe).min(axis=(0, 1)) + tiny
    return out


def _gap_pairs(spec: ArmSpec, rng: np.random.Generator, witness: Joints, clear: float) -> list[Obstacles]:
    """Pairs of circles that the witness passes between, each as large as keeps ``clear`` from it.

    Centres are drawn between 25 % and 90 % of the reach and grown to keep exactly
    ``clear`` from the witness (at most 7 cm per 0.6 m of reach, at least 2 cm); a pair
    qualifies where the gap between the two surfaces is at most ``2 clear`` plus 16 cm and
    the middle of the gap lies inside the region the witness sweeps. Narrowest first.
    """
    scale = spec.reach / _REF_REACH
    centres = _random_circles(spec, rng, 4 * _CHUNK)[:, :2]
    radii = np.minimum(0.07 * scale, _room(centres, witness, spec) - clear)
    keep = radii >= 0.02 * scale
    centres, radii = centres[keep], radii[keep]
    i, j = np.triu_indices(centres.shape[0], k=1)
    between = np.hypot(*(centres[i] - centres[j]).T)
    gap = between - radii[i] - radii[j]
    close = (gap >= 2.0 * clear) & (gap <= 2.0 * clear + 0.16 * scale)
    i, j = i[close], j[close]
    if i.size == 0:
        return []
    # The middle of the gap between the two surfaces.
    u = (centres[j] - centres[i]) / between[close][:, None]
    middle = centres[i] + u * (radii[i] + 0.5 * gap[close])[:, None]
    swept = np.flatnonzero(_room(middle, witness, spec) < 0.0)
    order = swept[np.argsort(gap[close][swept], kind="stable")]  # narrowest first
    return [np.array([[*centres[i[k]], radii[i[k]]], [*centres[j[k]], radii[j[k]]]]) for k in order]


def hard_scene(spec: ArmSpec, rng: np.random.Generator, family: str = "clutter", max_obstacles: int = 12) -> Scene:
    """A scene of one of :data:`HARD_FAMILIES`, solvable by construction, with its witness.

    The start is a posture of small joint angles; the target is the end effector of a
    random goal posture (curled to one side for ``behind``, whose target lies behind the
    base), at least 30 % of the reach from the start's end effector. The witness is a
    straight joint motion from the start through a random middle posture (for ``wrap``
    ``clutter`` and ``dense`` curled in half the time, so that it can leave the straight line)
    to the goal posture, free of self-collision, taking at most 100 control steps of 0.05 rad;
    every circle keeps 3 cm (per 0.6 m of reach) from its postures 3 cm of link travel apart
    (2 cm from postures 1 cm apart in ``curled`` and ``dense``), so a motion of at least 1.5 cm
    clearance exists (:func:`certificate_clearance` checks it densely).

    Families: ``clutter``, 6-10 circles of 2-7 cm between 25 % and 90 % of the reach, the
    first across the straight joint move; ``gap``, one or two pairs of circles that the witness
    passes between, each as large as keeps 3 cm from it, the narrowest found (their
    surfaces at most 22 cm apart), and 2-4 more; ``wrap``, a circle
    of 4-7 cm across the straight end-effector line, in its half nearer the target, so
    that the arm must reach round it, and 1-3 more; ``behind``, a target behind the base
    (``x < -0.1`` of the reach) and 1-4 circles; ``curled``, a start drawn anywhere within the
    limits (within ``12 / n`` of them beyond 12 links), a target of a posture drawn the same
    way between 15 % and 95 % of the reach (near the base, where the arm must curl, and
    behind it), and 1-5 circles of 1-8 cm between 15 % and 95 % of the reach; ``dense``, the
    same targets from a start of small angles among 7-12 such circles (at most
    ``max_obstacles``); ``scatter``, the circles first (1-12 of 1-8 cm anywhere between 15 % and
    95 % of the reach, clear of a small-angle or curled start), then a goal posture whose straight
    joint motion they block, and a witness searched among them (:func:`_scatter_scene`).
    Half the circles drawn after the
    defining ones are drawn near the straight end-effector line, the route a method
    that ignores circles takes, and in ``clutter`` one circle cuts that line.
    At most ``max_obstacles`` circles.

    Raises:
        ValueError: ``family`` is not one of :data:`HARD_FAMILIES`.
        RuntimeError: No scene of the family could be drawn for this arm.
    """
    if family not in HARD_FAMILIES:
        raise ValueError(f"family must be one of {list(HARD_FAMILIES)}, got {family!r}")
    if family == "scatter":
        return _scatter_scene(spec, rng, max_obstacles)
    scale = spec.reach / _REF_REACH
    wide = family in _WIDE_FAMILIES
    # The wide families keep 2 cm from a witness sampled every 1 cm of link travel (so at least
    # 1.5 cm from all of it); the others 3 cm from one sampled every 3 cm.
    clear, step = (0.02 * scale, 0.01 * scale) if wide else (0.03 * scale, 0.03 * scale)
    for _ in range(400):
        q0 = _curled_posture(spec, rng) if family == "curled" else _start_posture(spec, rng)
        q_goal = _spread_goal_posture(spec, rng) if wide else _random_posture(spec, rng, behind=family == "behind")
        q_mid = _random_posture(spec, rng, behind=False)
        if family in ("wrap", "clutter", "dense") and rng.uniform() < 0.5:
            q_mid = _random_posture(spec, rng, behind=True)  # curled in, so the witness leaves the line
            q_mid[0] = rng.uniform(-1.0, 1.0) * spec.joint_limit
        target = chain_points(q_goal, spec.link_length)[-1]
        start_ee = chain_points(q0, spec.link_length)[-1]
        near, far = (0.15, 0.95) if wide else (0.25, 1.0)
        if not near * spec.reach <= np.hypot(*target) <= far * spec.reach:
            continue
        if np.linalg.norm(target - start_ee) < 0.3 * spec.reach:
            continue
        if family == "behind" and target[0] > -0.1 * spec.reach:
            continue
        keyframes = np.stack((q0, q_mid, q_goal))
        if _witness_steps(keyframes) > _WITNESS_STEPS:
            continue
        witness = np.vstack((_straight_motion(q0, q_mid, spec, step), _straight_motion(q_mid, q_goal, spec, step)))
        if not _self_clear(witness, spec, 0.5 * spec.link_width):
            continue
        circles = _family_circles(spec, rng, family, witness, q0, q_goal, target, start_ee, clear, max_obstacles)
        if circles is not None:
            return Scene(family, as_obstacles(circles), q0, target, witness=keyframes)
    raise RuntimeError(f"could not draw a {family!r} scene for this arm")


def _scatter_scene(spec: ArmSpec, rng: np.random.Generator, max_obstacles: int) -> Scene:
    """A ``scatter`` scene: the circles first, anywhere; then a witness searched among them.

    The start is a small-angle or a curled posture (half each); 1-12 circles of 1-8 cm between
    15 % and 95 % of the reach keep 5 cm from it; the target is the end effector of a free goal
    posture (:func:`_spread_goal_posture`) whose straight joint motion from the start is blocked.
    The witness goes from the start through one of :data:`_SCATTER_TRIES` random middle postures
    to the goal, keeping 2.5 cm from every circle at postures 2 cm of link travel apart (so at
    least 1.5 cm from all of it).
    """
    scale = spec.reach / _REF_REACH
    clear, step = 0.025 * scale, 0.02 * scale
    for _ in range(400):
        q0 = _curled_posture(spec, rng) if rng.uniform() < 0.5 else _start_posture(spec, rng)
        if not _self_clear(q0[None], spec, 0.5 * spec.link_width):
            continue
        circles: list[np.ndarray] = []
        want = min(int(rng.integers(1, 13)), max_obstacles)
        for _ in range(1000 // _CHUNK):
            if len(circles) >= want:
                break
            cand = _random_circles(spec, rng, _CHUNK, wide=True)
            ok = np.hypot(cand[:, 0], cand[:, 1]) - cand[:, 2] > 2.0 * clear
            ok[ok] = circles_clear(q0[None], spec, cand[ok], 2.0 * clear)
            _add_circles(circles, cand, ok, want)
        obstacles = as_obstacles(np.asarray(circles).reshape(-1, 3))
        keyframes = _scatter_witness(spec, rng, q0, obstacles, clear, step)
        if keyframes is not None:
            return Scene("scatter", obstacles, q0, chain_points(keyframes[-1], spec.link_length)[-1], witness=keyframes)
    raise RuntimeError("could not draw a 'scatter' scene for this arm")


def _scatter_witness(
    spec: ArmSpec, rng: np.random.Generator, q0: Joints, obstacles: Obstacles, clear: float, step: float
) -> Joints | None:
    """Keyframes ``(3, n)`` from ``q0`` through a middle posture to a goal posture among the circles, or ``None``."""
    q_goal = _spread_goal_posture(spec, rng)
    target = chain_points(q_goal, spec.link_length)[-1]
    start_ee = chain_points(q0, spec.link_length)[-1]
    if np.linalg.norm(target - start_ee) < 0.3 * spec.reach or not 0.15 <= np.hypot(*target) / spec.reach <= 0.95:
        return None
    if not _motion_clear(q_goal[None], spec, obstacles, 2.0 * clear):
        return None
    if _motion_clear(_straight_motion(q0, q_goal, spec, step), spec, obstacles, clear):
        return None  # the straight joint motion is free: not a hard scene
    for _ in range(_SCATTER_TRIES):
        q_mid = _curled_posture(spec, rng) if rng.uniform() < 0.5 else _random_posture(spec, rng, behind=False)
        keyframes = np.stack((q0, q_mid, q_goal))
        if _witness_steps(keyframes) > _WITNESS_STEPS:
            continue
        witness = np.vstack((_straight_motion(q0, q_mid, spec, step), _straight_motion(q_mid, q_goal, spec, step)))
        if _motion_clear(witness, spec, obstacles, clear) and _self_clear(witness, spec, 0.5 * spec.link_width):
            return keyframes
    return None


def _motion_clear(q: Joints, spec: ArmSpec, obstacles: Obstacles, margin: float) -> bool:
    """Whether every posture ``(T, n)`` keeps ``margin`` from every circle."""
    return obstacles.shape[0] == 0 or bool(circles_clear(q, spec, obstacles, margin).all())


#: The fewest circles a scene of these families has (fewer where ``max_obstacles`` is smaller).
_FAMILY_MIN = {"clutter": 6, "dense": 7}


def _family_circles(
    spec: ArmSpec,
    rng: np.random.Generator,
    family: str,
    witness: Joints,
    q0: Joints,
    q_goal: Joints,
    target: Points,
    start_ee: Points,
    clear: float,
    max_obstacles: int,
) -> list[np.ndarray] | None:
    """The circles of one family around a witness, or ``None`` where its defining circles do not fit."""
    scale = spec.reach / _REF_REACH
    defining = _defining_circles(spec, rng, family, witness, q0, q_goal, target, start_ee, clear, max_obstacles)
    if defining is None:
        return None
    circles, limit = defining
    wide = family in _WIDE_FAMILIES
    for _ in range(1000 // _CHUNK):
        if len(circles) >= limit:
            break
        # Half the candidates near the straight end-effector line, the route that ignores circles.
        cand = _random_circles(spec, rng, _CHUNK, wide)
        near = rng.uniform(size=_CHUNK) < 0.5
        u = rng.uniform(0.2, 0.9, (_CHUNK, 1))
        cand[near, :2] = (start_ee + u * (target - start_ee) + rng.normal(0.0, 0.04 * scale, (_CHUNK, 2)))[near]
        _add_circles(circles, cand, _candidates_ok(cand, witness, target, spec, clear), limit)
    if len(circles) < min(_FAMILY_MIN.get(family, 0), max_obstacles):
        return None
    if family == "clutter" and not _blocks_line(np.asarray(circles), start_ee, target):
        # No straight way either: one of the circles must cut the straight end-effector line.
        if len(circles) >= max_obstacles:
            circles.pop()
        blocker = _line_blocker(spec, rng, witness, start_ee, target, clear, (0.1, 0.9))
        if blocker is None or not _apart(np.asarray(circles), blocker[None]):
            return None
        circles.append(blocker)
    return circles


def _defining_circles(
    spec: ArmSpec,
    rng: np.random.Generator,
    family: str,
    witness: Joints,
    q0: Joints,
    q_goal: Joints,
    target: Points,
    start_ee: Points,
    clear: float,
    max_obstacles: int,
) -> tuple[list[np.ndarray], int] | None:
    """The circles that define a family's scene and how many circles it has in all, or ``None``."""
    scale = spec.reach / _REF_REACH
    circles: list[np.ndarray] = []
    if family == "clutter":
        want = min(int(rng.integers(6, 11)), max_obstacles)
        direct = _straight_motion(q0, q_goal, spec, clear)
        pts = chain_points(direct[rng.integers(0, len(direct), _CHUNK)], spec.link_length)
        rows, links = np.arange(_CHUNK), rng.integers(0, spec.n_links, _CHUNK)
        cand = np.column_stack((pts[rows, links], rng.uniform(0.02, 0.07, _CHUNK) * scale))
        _add_circles(circles, cand, _candidates_ok(cand, witness, target, spec, clear), 1)
        return circles, want
    if family == "gap":
        want = min(int(rng.integers(1, 3)), max_obstacles // 2)
        for pair in _gap_pairs(spec, rng, witness, clear):
            if len(circles) >= 2 * want:
                break
            ok = _candidates_ok(pair, witness, target, spec, 0.999 * clear)
            if ok.all() and (not circles or _apart(np.asarray(circles), pair)):
                circles.extend(pair)
        if len(circles) < 2:
            return None
        return circles, min(len(circles) + int(rng.integers(2, 5)), max_obstacles)
    if family == "wrap":
        blocker = _line_blocker(spec, rng, witness, start_ee, target, clear, (0.05, 0.5))
        if blocker is None:
            return None
        return [blocker], min(1 + int(rng.integers(1, 4)), max_obstacles)
    if family == "curled":
        return circles, min(int(rng.integers(1, 6)), max_obstacles)
    if family == "dense":
        return circles, min(int(rng.integers(7, 13)), max_obstacles)
    return circles, min(int(rng.integers(1, 5)), max_obstacles)  # behind


def _blocks_line(circles: Obstacles, start: Points, end: Points) -> bool:
    """Whether any circle cuts the segment from ``start`` to ``end``."""
    if circles.shape[0] == 0:
        return False
    return bool((segment_circle_distance(start[None], end[None], circles) < 0.0).any())


def _line_blocker(
    spec: ArmSpec,
    rng: np.random.Generator,
    witness: Joints,
    start_ee: Points,
    target: Points,
    clear: float,
    span: tuple[float, float],
) -> np.ndarray | None:
    """A circle of 4-7 cm across the straight end-effector line that keeps ``clear`` from the witness, or ``None``.

    Its centre lies within ``span`` of the way from the target back to the start
    (fractions), at most 0.9 of its radius off the line.
    """
    scale = spec.reach / _REF_REACH
    r = rng.uniform(0.04, 0.07, 64) * scale
    along = target + rng.uniform(*span, 64)[:, None] * (start_ee - target)
    line = (start_ee - target) / np.linalg.norm(start_ee - target)
    side = rng.uniform(-0.9, 0.9, 64) * r
    cand = np.column_stack((along + side[:, None] * np.array([-line[1], line[0]]), r))
    ok = _candidates_ok(cand, witness, target, spec, clear)
    return cand[np.flatnonzero(ok)[0]] if ok.any() else None


def _apart(kept: Obstacles, new: Obstacles) -> bool:
    """Whether no new circle overlaps a kept one."""
    d = np.hypot(kept[:, None, 0] - new[None, :, 0], kept[:, None, 1] - new[None, :, 1])
    return bool(np.all(d >= kept[:, None, 2] + new[None, :, 2]))


SCENARIOS: dict[str, Callable[..., Scene]] = {
    "random": random_scene,
    "paper-single": _paper_single,
    "paper-multi": _paper_multi,
    "circle-track": _circle_track,
    "narrow": _narrow,
    **{f: partial(hard_scene, family=f) for f in HARD_FAMILIES},
}


def make_scene(name: str, spec: ArmSpec, rng: np.random.Generator, **kwargs: object) -> Scene:
    """The scene of scenario ``name`` (one of :data:`SCENARIOS`) for ``spec``, drawn with ``rng``."""
    if name not in SCENARIOS:
        raise ValueError(f"scenario must be one of {sorted(SCENARIOS)}, got {name!r}")
    return SCENARIOS[name](spec, rng, **kwargs)
