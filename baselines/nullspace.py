"""Null-space motion of a redundant arm: obstacle repulsion, and postures refined away from circles.

The reactive DLS peer moves by these each step; the planner refines the ELM postures of a
target with them where none is free (the family's uniform ``beta`` per group cannot bend
around every circle, other postures of the same end point can). Both are compiled loops
(numba): a refinement takes 80 iterations of a Jacobian, a 2x2 inverse and the repulsion of
every link by every circle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import FloatArray, Joints, Obstacles, Points

__all__ = ["repulsion", "refine_posture"]


def repulsion(q: Joints, spec: ArmSpec, obstacles: Obstacles, influence: float, gain: float) -> FloatArray:
    """Joint motion ``(n,)`` [rad/s] pushing every link that comes within ``influence`` of a circle away from it.

    For each link and circle, the link's point nearest the circle is pushed straight away
    from it, through that point's Jacobian, by ``gain`` times how far inside ``influence``
    it is (the push of each pair normalised to unit length in joint space).
    """
    q = np.ascontiguousarray(q, dtype=np.float64)
    circles = np.ascontiguousarray(obstacles, dtype=np.float64).reshape(-1, 3)
    return _repulsion(q, _points(q, spec.link_length), circles, 0.5 * spec.link_width, influence, gain)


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
    start = np.clip(np.asarray(q, dtype=np.float64), -spec.joint_limit, spec.joint_limit)
    goal = np.asarray(target, dtype=np.float64).reshape(2)
    circles = np.ascontiguousarray(obstacles, dtype=np.float64).reshape(-1, 3)
    return _refine(
        np.ascontiguousarray(start),
        goal[0],
        goal[1],
        spec.link_length,
        spec.joint_limit,
        0.5 * spec.link_width,
        circles,
        influence,
        iterations,
        step,
        damping,
    )


@njit(cache=True)
def _points(q: Joints, length: float) -> Points:
    """Joint points ``(n + 1, 2)`` of one posture, the base first."""
    pts = np.zeros((q.size + 1, 2))
    phi = 0.0
    for i in range(q.size):
        phi += q[i]
        pts[i + 1, 0] = pts[i, 0] + length * math.cos(phi)
        pts[i + 1, 1] = pts[i, 1] + length * math.sin(phi)
    return pts


@njit(cache=True)
def _repulsion(
    q: Joints, pts: Points, circles: Obstacles, half_width: float, influence: float, gain: float
) -> FloatArray:
    """:func:`repulsion` of one posture whose joint points are ``pts``.

    The Jacobian column ``i`` of a point ``x`` beyond joint ``i`` is ``x - p_i`` turned by
    90 degrees, so the push of joint ``i`` is ``(x - p_i) x u`` for the unit direction ``u``
    away from the circle.
    """
    n = q.size
    out = np.zeros(n)
    push = np.zeros(n)
    for k in range(circles.shape[0]):
        cx, cy, r = circles[k, 0], circles[k, 1], circles[k, 2]
        for j in range(n):
            ax, ay = pts[j, 0], pts[j, 1]
            bx, by = pts[j + 1, 0] - ax, pts[j + 1, 1] - ay
            t = min(max(((cx - ax) * bx + (cy - ay) * by) / (bx * bx + by * by), 0.0), 1.0)
            x, y = ax + t * bx, ay + t * by
            wx, wy = x - cx, y - cy
            norm = math.hypot(wx, wy)
            dist = norm - r - half_width
            if dist >= influence:
                continue
            ux, uy = wx / max(norm, 1e-12), wy / max(norm, 1e-12)
            size = 0.0
            for i in range(n):
                push[i] = (x - pts[i, 0]) * uy - (y - pts[i, 1]) * ux if i <= j else 0.0
                size += push[i] * push[i]
            scale = gain * (influence - dist) / influence / max(math.sqrt(size), 1e-9)
            for i in range(j + 1):
                out[i] += scale * push[i]
    return out


@njit(cache=True)
def _refine(
    q: Joints,
    gx: float,
    gy: float,
    length: float,
    limit: float,
    half_width: float,
    circles: Obstacles,
    influence: float,
    iterations: int,
    step: float,
    damping: float,
) -> Joints:
    """:func:`refine_posture` of a posture already within the limits, as one loop."""
    n = q.size
    q = q.copy()
    jac = np.zeros((2, n))
    for _ in range(iterations):
        pts = _points(q, length)
        ex, ey = gx - pts[n, 0], gy - pts[n, 1]
        # End-effector Jacobian: column i is (p_n - p_i) turned by 90 degrees.
        for i in range(n):
            jac[0, i] = -(pts[n, 1] - pts[i, 1])
            jac[1, i] = pts[n, 0] - pts[i, 0]
        a = jac[0] @ jac[0] + damping * damping
        b = jac[0] @ jac[1]
        d = jac[1] @ jac[1] + damping * damping
        det = a * d - b * b
        away = _repulsion(q, pts, circles, half_width, influence, 1.0) - 0.1 * q / limit
        if not np.any(away) and math.hypot(ex, ey) < 1e-9:
            break
        # dq = J^+ e + (I - J^+ J) step * away, with J^+ = J^T (J J^T + damping^2 I)^-1.
        v = step * away
        jx, jy = jac[0] @ v, jac[1] @ v
        rx, ry = ex - jx, ey - jy
        wx, wy = (d * rx - b * ry) / det, (a * ry - b * rx) / det
        for i in range(n):
            q[i] = min(max(q[i] + v[i] + jac[0, i] * wx + jac[1, i] * wy, -limit), limit)
    return q
