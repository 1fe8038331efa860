"""Null-space motion of a redundant arm: obstacle repulsion, and postures refined away from circles.

The reactive DLS peer moves by these each step; the planner refines the ELM postures of a
target with them where none is free (the family's uniform ``beta`` per group cannot bend
around every circle, other postures of the same end point can).
"""

from __future__ import annotations

import numpy as np

from hrm_gym.kinematics import chain_points, jacobian, joint_jacobians
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import FloatArray, Joints, Obstacles, Points

__all__ = ["repulsion", "refine_posture"]


def repulsion(q: Joints, spec: ArmSpec, obstacles: Obstacles, influence: float, gain: float) -> FloatArray:
    """Joint motion ``(n,)`` [rad/s] pushing every link that comes within ``influence`` of a circle away from it.

    For each link and circle, the link's point nearest the circle is pushed straight away
    from it, through that point's Jacobian, by ``gain`` times how far inside ``influence``
    it is.
    """
    out = np.zeros(spec.n_links)
    if obstacles.shape[0] == 0:
        return out
    pts = chain_points(q, spec.link_length)
    jacs = joint_jacobians(q, spec)
    a, b = pts[:-1], pts[1:]
    ab = b - a
    for cx, cy, r in obstacles:
        c = np.array([cx, cy])
        t = np.clip(np.einsum("ij,ij->i", c - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        away = a + t[:, None] * ab - c
        dist = np.linalg.norm(away, axis=1) - r - 0.5 * spec.link_width
        for j in np.flatnonzero(dist < influence):
            jp = (1.0 - t[j]) * jacs[j] + t[j] * jacs[j + 1]
            push = jp.T @ (away[j] / max(float(np.linalg.norm(away[j])), 1e-12))
            out += gain * (influence - dist[j]) / influence * push / max(float(np.linalg.norm(push)), 1e-9)
    return out


def refine_posture(
    q: Joints,
    target: Points,
    spec: ArmSpec,
    obstacles: Obstacles,
    influence: float,
    iterations: int = 80,
    step: float = 0.05,
    damping: float = 0.02,
) -> Joints:
    """``q`` moved away from the circles in the null space of its end effector, held on ``target``.

    Each iteration takes a damped least-squares step of the end-effector error and, projected
    so that it does not move the end effector, the :func:`repulsion` within ``influence`` and
    a pull to the middle of the joint ranges; joints stay within their limits. The caller
    checks the result (it may still collide, or miss the target where the limits bind).
    """
    q = np.clip(np.asarray(q, dtype=np.float64).copy(), -spec.joint_limit, spec.joint_limit)
    goal = np.asarray(target, dtype=np.float64).reshape(2)
    eye = np.eye(spec.n_links)
    for _ in range(iterations):
        jac = jacobian(q, spec)
        pinv = jac.T @ np.linalg.inv(jac @ jac.T + damping**2 * np.eye(2))
        error = goal - chain_points(q, spec.link_length)[-1]
        away = repulsion(q, spec, obstacles, influence, 1.0) - 0.1 * q / spec.joint_limit
        if not away.any() and float(np.linalg.norm(error)) < 1e-9:
            break
        dq = pinv @ error + (eye - pinv @ jac) @ (step * away)
        q = np.clip(q + dq, -spec.joint_limit, spec.joint_limit)
    return q
