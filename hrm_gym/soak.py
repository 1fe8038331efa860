"""Stress runs of the simulation: command patterns, and what they do to limits, pivots and contacts.

Used by the physics tests (short runs) and ``benchmarks/soak.py`` (long ones), so both
measure the same thing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hrm_gym.geometry import points_clearance, segment_circle_distance
from hrm_gym.kinematics import chain_points
from hrm_gym.physics import ArmSim, PhysicsConfig
from hrm_gym.scenarios import make_scene
from hrm_gym.spec import ArmSpec

__all__ = ["PATTERNS", "SoakResult", "commands", "soak", "arm_for"]

#: Command patterns: fresh uniform draws each step, a full-scale draw held for 10 steps,
#: full scale flipping sign every step, and every joint at +1 all the time.
PATTERNS = ("random", "held", "alternating", "saturated")


@dataclass(frozen=True)
class SoakResult:
    """Worst figures of one run.

    Attributes:
        limit_excess: Largest joint angle beyond its limit [rad] (negative: never reached).
        pivot_drift: Largest gap between the two anchors of any pivot [m].
        missed_contacts: Steps on which a link went into a circle by more than a quarter
            link width at any of the step's physics steps with no contact reported.
        steps: Control steps run.
        corrected_excess: Largest joint excess past its limit the substeps left and the end
            of a step's projection removed [rad] (see ``ArmSim.correction``).
        corrected_gap: Largest pivot gap the projection closed [m].
        penetration: Deepest a link reached into a circle at the end of a step [m].
    """

    limit_excess: float
    pivot_drift: float
    missed_contacts: int
    steps: int
    corrected_excess: float = 0.0
    corrected_gap: float = 0.0
    penetration: float = 0.0


def arm_for(n_links: int) -> ArmSpec:
    """The suite's arm of ``n_links`` links: reach 0.6 m, link width scaled with the links."""
    scale = 6.0 / n_links
    return ArmSpec(n_links, 0.1 * scale, link_width=max(0.02 * scale, 0.003))


def commands(pattern: str, n: int, steps: int, rng: np.random.Generator) -> np.ndarray:
    """``(steps, n)`` actions in ``[-1, 1]`` for one of :data:`PATTERNS`."""
    if pattern == "random":
        return rng.uniform(-1.0, 1.0, (steps, n))
    if pattern == "held":
        draws = rng.choice([-1.0, 1.0], (steps // 10 + 1, n))
        return np.repeat(draws, 10, axis=0)[:steps]
    if pattern == "alternating":
        sign = np.where(np.arange(steps) % 2 == 0, 1.0, -1.0)[:, None]
        return sign * rng.choice([-1.0, 1.0], (1, n))
    if pattern == "saturated":
        return np.ones((steps, n))
    raise ValueError(f"pattern must be one of {list(PATTERNS)}, got {pattern!r}")


def _deepest(links: list[np.ndarray], spec: ArmSpec, obstacles: np.ndarray) -> float:
    """Deepest a link went into a circle [m] at any of a step's physics steps, where the bodies were.

    ``links`` holds each physics step's ``[angle, x, y]`` rows of the link origins; the links
    are measured where pymunk had them (pivots open mid-step are not closed first).
    """
    rows = np.concatenate(links)
    ends = rows[:, 1:3] + spec.link_length * np.stack([np.cos(rows[:, 0]), np.sin(rows[:, 0])], axis=1)
    gaps = segment_circle_distance(rows[:, 1:3], ends, obstacles) - 0.5 * spec.link_width
    return -float(gaps.min())


def soak(
    spec: ArmSpec,
    pattern: str,
    steps: int,
    mode: str = "position",
    n_obstacles: int = 5,
    gravity: float = 0.0,
    seed: int = 0,
    episode: int = 200,
    max_delta: float = 0.05,
    iterations: int = 20,
) -> SoakResult:
    """Drive the simulation with a command pattern, a new random scene every ``episode`` steps."""
    rng = np.random.default_rng(seed)
    cfg = PhysicsConfig.for_arm(spec, link_mass=None, gravity=gravity, iterations=iterations)
    excess, drift, missed, done = -math.inf, 0.0, 0, 0
    fixed_excess = fixed_gap = depth = 0.0
    while done < steps:
        scene = make_scene("random", spec, rng, n_obstacles=n_obstacles)
        sim = ArmSim(spec, scene.obstacles, scene.q0, cfg)
        sim.record_substeps = bool(scene.obstacles.size)
        sim.command(scene.q0, "position")
        for a in commands(pattern, spec.n_links, min(episode, steps - done), rng):
            if mode == "position":
                sim.command(sim.targets + max_delta * a, "position")
            else:
                sim.command(a * cfg.max_speed, "velocity")
            contacts = sim.step()
            q_new = sim.joint_angles()
            excess = max(excess, float(np.abs(q_new).max()) - spec.joint_limit)
            drift = max(drift, sim.pivot_drift())
            fixed_excess, fixed_gap = max(fixed_excess, sim.correction[0]), max(fixed_gap, sim.correction[1])
            if scene.obstacles.size:
                pts = chain_points(q_new[None], spec.link_length)
                depth = max(depth, -float(points_clearance(pts, spec, scene.obstacles).min()))
            if contacts == 0 and scene.obstacles.size and sim.substep_links:
                missed += _deepest(sim.substep_links, spec, scene.obstacles) > 0.25 * spec.link_width
            done += 1
    return SoakResult(excess, drift, missed, done, fixed_excess, fixed_gap, depth)
