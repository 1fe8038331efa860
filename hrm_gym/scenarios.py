"""Named, seeded, reproducible scenes: obstacles, start posture, target (and a target path).

Coordinates of the fixed scenes are given for an arm of reach 0.6 m (the default six
links of 0.1 m) and scaled by ``spec.reach / 0.6`` for other arms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hrm_gym.geometry import as_obstacles, link_clearances, self_clearance, self_clearance_bound
from hrm_gym.kinematics import chain_points, max_point_travel
from hrm_gym.paths import line_arc_line
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import Joints, Obstacles, Points

__all__ = ["Scene", "SCENARIOS", "make_scene", "random_scene"]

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
    """

    name: str
    obstacles: Obstacles
    q0: Joints
    target: Points
    path: Points | None = None
    waypoints: Points | None = field(default=None)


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


def _clearance_to_each(q: Joints, spec: ArmSpec, circles: Obstacles) -> np.ndarray:
    """Smallest clearance of the configurations ``q`` ``(T, n)`` to each circle, ``(K,)``."""
    return link_clearances(q, spec, circles).min(axis=(0, 1))


def _candidates_ok(cand: Obstacles, witness: Joints, target: Points, spec: ArmSpec, clearance_min: float) -> np.ndarray:
    """Which candidate circles keep ``clearance_min`` from the witness and twice that from the target."""
    ok = np.hypot(*(target - cand[:, :2]).T) - cand[:, 2] >= 2.0 * clearance_min
    ok &= np.hypot(cand[:, 0], cand[:, 1]) - cand[:, 2] > 2.0 * clearance_min  # off the base
    if ok.any():
        ok[ok] = _clearance_to_each(witness, spec, cand[ok]) >= clearance_min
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
    if n_obstacles is None:
        n_obstacles = int(rng.integers(0, max_obstacles + 1))
    lim = spec.joint_limit
    q0 = np.clip(rng.uniform(-0.25, 0.25, spec.n_links), -lim, lim)
    q0[0] = rng.uniform(-0.8, 0.8) * min(lim, 1.2)
    shrink = 6.0 / max(spec.n_links, 6)
    for _ in range(10_000):
        q_goal = rng.uniform(-0.7 * lim, 0.7 * lim, spec.n_links) * shrink
        q_goal[0] = rng.uniform(-lim, lim)
        q_mid = rng.uniform(-0.7 * lim, 0.7 * lim, spec.n_links) * shrink
        q_mid[0] = rng.uniform(-lim, lim)
        target = chain_points(q_goal, spec.link_length)[-1]
        far = np.linalg.norm(target - chain_points(q0, spec.link_length)[-1]) > 0.15 * spec.reach
        if not (far and np.hypot(*target) > 0.25 * spec.reach):
            continue
        # Sampled so no link point moves more than clearance_min between samples: the whole
        # motion then keeps at least half of clearance_min.
        legs = (_straight_motion(q0, q_mid, spec, clearance_min), _straight_motion(q_mid, q_goal, spec, clearance_min))
        witness = np.vstack(legs)
        if _self_clear(witness, spec, 0.25 * spec.link_width):
            break
    else:  # pragma: no cover - only for arms whose links are nearly as wide as long
        raise RuntimeError("could not draw a goal posture free of self-collision for this arm")
    direct = _straight_motion(q0, q_goal, spec, clearance_min)
    circles: list[np.ndarray] = []
    if n_obstacles > 0:
        # The first circle sits on a link point of the straight joint move (so that move
        # collides), where it keeps clear of the witness.
        pts = chain_points(direct[rng.integers(0, len(direct), _CHUNK)], spec.link_length)
        links = rng.integers(0, spec.n_links, _CHUNK)
        s = rng.uniform(0.0, 1.0, _CHUNK)[:, None]
        rows = np.arange(_CHUNK)
        centres = (1 - s) * pts[rows, links] + s * pts[rows, links + 1]
        cand = np.column_stack((centres, rng.uniform(0.02, 0.06, _CHUNK) * scale))
        ok = _candidates_ok(cand, witness, target, spec, clearance_min)
        if ok.any():
            circles.append(cand[np.flatnonzero(ok)[0]])
    for _ in range(1000 // _CHUNK):  # the others anywhere, tested in chunks
        if len(circles) >= n_obstacles:
            break
        dist = rng.uniform(0.2, 0.95, _CHUNK) * spec.reach
        ang = rng.uniform(-0.75 * math.pi, 0.75 * math.pi, _CHUNK)
        cand = np.column_stack((dist * np.cos(ang), dist * np.sin(ang), rng.uniform(0.02, 0.06, _CHUNK) * scale))
        for c in cand[_candidates_ok(cand, witness, target, spec, clearance_min)]:
            if len(circles) >= n_obstacles:
                break
            if circles and np.any(np.hypot(*(np.asarray(circles)[:, :2] - c[:2]).T) < np.asarray(circles)[:, 2] + c[2]):
                continue
            circles.append(c)
    return Scene("random", as_obstacles(circles), q0, target)


SCENARIOS = {
    "random": random_scene,
    "paper-single": _paper_single,
    "paper-multi": _paper_multi,
    "circle-track": _circle_track,
    "narrow": _narrow,
}


def make_scene(name: str, spec: ArmSpec, rng: np.random.Generator, **kwargs: object) -> Scene:
    """The scene of scenario ``name`` (one of :data:`SCENARIOS`) for ``spec``, drawn with ``rng``."""
    if name not in SCENARIOS:
        raise ValueError(f"scenario must be one of {sorted(SCENARIOS)}, got {name!r}")
    return SCENARIOS[name](spec, rng, **kwargs)
