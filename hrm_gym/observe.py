"""What a control step leaves for the env to read, compiled: joint state, joint points, clearance, observation.

One function per arm, :func:`observe_into`, and its batch form, :func:`observe_arms`, which the
vector env calls for all of its arms at once; both write the base blocks of an
:class:`~hrm_gym.layout.ObservationLayout` (everything up to and with ``obstacles``) with the
same arithmetic as :func:`hrm_gym.kinematics.chain_points` and
:func:`hrm_gym.geometry.points_clearance`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hrm_gym.geometry import _clearance_one
from hrm_gym.kinematics import _chain_into
from hrm_gym.type_aliases import FloatArray

__all__ = ["observe_into", "observe_arms"]


@njit(cache=True)
def observe_into(
    rows: FloatArray,
    servo: FloatArray,
    target: FloatArray,
    circles: FloatArray,
    obstacle_block: np.ndarray,
    out: np.ndarray,
    offsets: tuple[int, int, int, int, int, int, int, int],
    scales: tuple[float, float, float, float, float, float],
    q: FloatArray,
    speeds: FloatArray,
    points: FloatArray,
) -> float:
    """One arm's joint angles, joint speeds and joint points, written into the caller's arrays, and its clearance.

    The caller's arrays (the env's own, or rows of the vector env's batch): three arrays handed
    back to Python would cost more than the arithmetic.

    Args:
        rows: ``(n, 6)`` link rows ``[angle, x, y, vx, vy, w]`` of the simulation.
        servo: The servo targets ``(n,)`` [rad].
        target: The target ``(2,)`` [m].
        circles: ``(K, 3)`` obstacles.
        obstacle_block: The encoded ``obstacles`` block, ``float32``.
        out: The ``float32`` observation whose base blocks are written.
        offsets: Start of ``sin_q``, ``cos_q``, ``speed``, ``servo``, ``ee``, ``target``,
            ``delta`` and ``obstacles`` in ``out`` (-1 for a block the layout has not).
        scales: Reach, largest joint speed, joint limit, link length, half the link width
            and the speed block's bound.
        q: Written: the joint angles ``(n,)``.
        speeds: Written: the joint speeds ``(n,)``.
        points: Written: the joint points ``(n + 1, 2)``.

    Returns:
        The clearance [m] (``inf`` with no circle). The distance to the target is left to
        Python's ``math.hypot``, whose rounding numba's does not share.
    """
    o_sin, o_cos, o_speed, o_servo, o_ee, o_target, o_delta, o_obstacles = offsets
    reach, max_speed, lim, l0, half_width, bound = scales
    n = rows.shape[0]
    q[0], speeds[0] = rows[0, 0], rows[0, 5]
    for i in range(1, n):
        q[i] = rows[i, 0] - rows[i - 1, 0]
        speeds[i] = rows[i, 5] - rows[i - 1, 5]
    _chain_into(q, l0, points)
    ex, ey = points[n, 0], points[n, 1]
    clearance = _clearance_one(points, circles) - half_width if circles.shape[0] else math.inf
    for i in range(n):
        out[o_sin + i] = math.sin(q[i])
        out[o_cos + i] = math.cos(q[i])
        out[o_speed + i] = min(max(speeds[i] / max_speed, -bound), bound)
        if o_servo >= 0:
            out[o_servo + i] = servo[i] / lim
    ex, ey = ex / reach, ey / reach
    out[o_ee], out[o_ee + 1] = min(max(ex, -1.0), 1.0), min(max(ey, -1.0), 1.0)
    if o_target >= 0:
        tx, ty = target[0] / reach, target[1] / reach
        out[o_target], out[o_target + 1] = tx, ty
        out[o_delta], out[o_delta + 1] = tx - ex, ty - ey
    out[o_obstacles : o_obstacles + obstacle_block.size] = obstacle_block
    return clearance


@njit(cache=True)
def observe_arms(
    rows: FloatArray,
    servo: FloatArray,
    targets: FloatArray,
    circles: FloatArray,
    n_circles: np.ndarray,
    obstacle_blocks: np.ndarray,
    out: np.ndarray,
    offsets: tuple[int, int, int, int, int, int, int, int],
    scales: tuple[float, float, float, float, float, float],
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`observe_into` of ``N`` arms: rows ``(N, n, 6)``, servo ``(N, n)``, targets ``(N, 2)``.

    ``circles`` ``(N, K, 3)`` holds ``n_circles[i]`` circles of arm ``i`` (the rest is
    padding), ``obstacle_blocks`` ``(N, 4 K)`` and ``out`` ``(N, size)``. Returns the
    stacked results: ``(N, n)``, ``(N, n)``, ``(N, n + 1, 2)``, ``(N,)``.
    """
    count, n = rows.shape[0], rows.shape[1]
    q, speeds = np.empty((count, n)), np.empty((count, n))
    points = np.empty((count, n + 1, 2))
    clearance = np.empty(count)
    for a in range(count):
        clearance[a] = observe_into(
            rows[a], servo[a], targets[a], circles[a, : n_circles[a]], obstacle_blocks[a], out[a], offsets, scales,
            q[a], speeds[a], points[a],
        )  # fmt: skip
    return q, speeds, points, clearance
