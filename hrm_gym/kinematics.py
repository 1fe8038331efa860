"""Forward kinematics, Jacobians and joint-limit helpers, batched over leading axes.

Every function takes joint angles ``q`` of shape ``(..., n)``; with ``m`` leading
configurations the result has ``m`` entries along the same leading axes. One posture
(``q`` of shape ``(n,)``, as a simulation step has) goes through a compiled loop that
does the same operations in the same order, so that both paths give the same floats.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import BoolArray, FloatArray, Joints, Points

__all__ = [
    "as_joints",
    "chain_points",
    "forward",
    "joint_jacobians",
    "jacobian",
    "max_point_travel",
    "joint_velocities",
    "within_limits",
    "closest_reach",
    "reach_postures",
    "wrap_angle",
    "sample_joints",
]


def as_joints(q: ArrayLike, spec: ArmSpec, name: str = "q") -> Joints:
    """Return ``q`` as a float array of shape ``(..., n)``, or raise ``ValueError``."""
    try:
        arr = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (..., {spec.n_links})") from exc
    if arr.ndim == 0 or arr.shape[-1] != spec.n_links:
        raise ValueError(f"{name} must have shape (..., {spec.n_links}) for n_links={spec.n_links}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def chain_points(q: Joints, link_length: float) -> Points:
    """Forward kinematics of validated joint angles ``(..., n)``: points ``(..., n + 1, 2)``.

    The single implementation behind :func:`forward`; hot loops that already hold a
    checked float array call it directly.
    """
    if _one_posture(q):
        return _chain_one(q, float(link_length))
    if isinstance(q, np.ndarray) and q.dtype == np.float64 and q.ndim >= 2:
        flat = _chain_many(np.ascontiguousarray(q.reshape(-1, q.shape[-1])), float(link_length))
        return flat.reshape(q.shape[:-1] + flat.shape[-2:])
    phi = np.cumsum(q, axis=-1)
    out = np.zeros(q.shape[:-1] + (q.shape[-1] + 1, 2))
    out[..., 1:, 0] = np.cumsum(np.cos(phi), axis=-1)
    out[..., 1:, 1] = np.cumsum(np.sin(phi), axis=-1)
    out *= link_length
    return out


def _one_posture(a: object) -> bool:
    """Whether ``a`` is one posture's float array ``(n,)``, for the compiled path."""
    return isinstance(a, np.ndarray) and a.ndim == 1 and a.dtype == np.float64


@njit(cache=True)
def _chain_many(q: Joints, link_length: float) -> Points:
    """:func:`chain_points` of postures ``(T, n)``, operation for operation as :func:`_chain_one` does each."""
    out = np.zeros((q.shape[0], q.shape[1] + 1, 2))
    for t in range(q.shape[0]):
        phi, x, y = 0.0, 0.0, 0.0
        for i in range(q.shape[1]):
            phi += q[t, i]
            x += math.cos(phi)
            y += math.sin(phi)
            out[t, i + 1, 0], out[t, i + 1, 1] = x * link_length, y * link_length
    return out


@njit(cache=True)
def _chain_one(q: Joints, link_length: float) -> Points:
    """:func:`chain_points` of one posture ``(n,)``, operation for operation."""
    out = np.empty((q.shape[0] + 1, 2))
    _chain_into(q, link_length, out)
    return out


@njit(cache=True)
def _chain_into(q: Joints, link_length: float, out: Points) -> None:
    """:func:`_chain_one` written into ``out`` ``(n + 1, 2)``."""
    phi, x, y = 0.0, 0.0, 0.0
    out[0, 0], out[0, 1] = 0.0, 0.0
    for i in range(q.shape[0]):
        phi += q[i]
        x += math.cos(phi)
        y += math.sin(phi)
        out[i + 1, 0], out[i + 1, 1] = x * link_length, y * link_length


def forward(q: ArrayLike, spec: ArmSpec) -> Points:
    """Joint positions of the arm.

    Args:
        q: Joint angles, shape ``(..., n)`` [rad].
        spec: The arm.

    Returns:
        Positions of shape ``(..., n + 1, 2)`` [m]: the base first, the end effector last.
    """
    return chain_points(as_joints(q, spec), spec.link_length)


def joint_jacobians(q: ArrayLike, spec: ArmSpec) -> FloatArray:
    """Position Jacobians of every joint point.

    Returns:
        Array of shape ``(..., n + 1, 2, n)``: entry ``[..., j, :, i]`` is the derivative
        of joint point ``j`` (base = 0, end effector = n) with respect to ``q_i``.
        A point at fraction ``s`` along link ``j`` has Jacobian
        ``(1 - s) * J[j] + s * J[j + 1]`` exactly, since it is affine in the two points.
    """
    q = as_joints(q, spec)
    n = spec.n_links
    phi = np.cumsum(q, axis=-1)
    perp = spec.link_length * np.stack((-np.sin(phi), np.cos(phi)), axis=-2)  # (..., 2, n)
    jac = np.zeros(q.shape[:-1] + (n + 1, 2, n))
    for j in range(1, n + 1):
        # d p_j / d q_i = sum_{i <= k < j} l * perp(phi_k) for i < j, else 0.
        tail = np.cumsum(perp[..., :j][..., ::-1], axis=-1)[..., ::-1]
        jac[..., j, :, :j] = tail
    return jac


def jacobian(q: ArrayLike, spec: ArmSpec) -> FloatArray:
    """End-effector position Jacobian, shape ``(..., 2, n)``."""
    q = as_joints(q, spec)
    phi = np.cumsum(q, axis=-1)
    perp = spec.link_length * np.stack((-np.sin(phi), np.cos(phi)), axis=-2)
    return np.cumsum(perp[..., ::-1], axis=-1)[..., ::-1]


def max_point_travel(dq: ArrayLike, spec: ArmSpec) -> FloatArray:
    """Bound on how far any link point moves along a straight joint motion ``dq`` ``(..., n)`` [m].

    Rotating joint ``i`` by ``d`` moves a point at distance ``rho`` from it by at most
    ``rho * |d|``, and the farthest point beyond joint ``i`` is ``(n - i) * l0`` away;
    the bound is the sum over the joints. Shape ``(...,)``.
    """
    lever = spec.link_length * np.arange(spec.n_links, 0, -1)
    return np.abs(np.asarray(dq, dtype=np.float64)) @ lever


def joint_velocities(q: Joints, rates: FloatArray, link_length: float) -> Points:
    """Velocities of every joint point ``(..., n + 1, 2)`` [m/s] at ``q`` ``(..., n)`` with joint speeds ``rates``.

    Link ``k`` turns at the sum of the joint speeds up to ``k``; the velocity of a joint
    point is the sum, over the links before it, of that turn rate times the link's
    vector rotated by 90 degrees. Points along a link move at speeds between those of
    its two ends, so these bound every point on the links' axes.
    """
    if _one_posture(q) and _one_posture(rates):
        return _velocities_one(q, rates, float(link_length))
    omega = np.cumsum(rates, axis=-1)
    phi = np.cumsum(q, axis=-1)
    out = np.zeros(np.broadcast_shapes(np.shape(q), np.shape(rates))[:-1] + (np.shape(q)[-1] + 1, 2))
    out[..., 1:, 0] = np.cumsum(-omega * np.sin(phi), axis=-1)
    out[..., 1:, 1] = np.cumsum(omega * np.cos(phi), axis=-1)
    out *= link_length
    return out


@njit(cache=True)
def _velocities_one(q: Joints, rates: FloatArray, link_length: float) -> Points:
    """:func:`joint_velocities` of one posture ``(n,)``, operation for operation."""
    out = np.zeros((q.shape[0] + 1, 2))
    phi, omega, vx, vy = 0.0, 0.0, 0.0, 0.0
    for i in range(q.shape[0]):
        phi += q[i]
        omega += rates[i]
        vx += -omega * math.sin(phi)
        vy += omega * math.cos(phi)
        out[i + 1, 0], out[i + 1, 1] = vx * link_length, vy * link_length
    return out


def within_limits(q: ArrayLike, spec: ArmSpec, tol: float = 1e-9) -> BoolArray:
    """Whether every joint of each configuration is within ``+-(joint_limit + tol)``, shape ``(...,)``."""
    q = as_joints(q, spec)
    return np.all(np.abs(q) <= spec.joint_limit + tol, axis=-1)


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Angles wrapped into ``[-pi, pi)``."""
    a = np.asarray(angle, dtype=np.float64)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def sample_joints(spec: ArmSpec, size: int, rng: np.random.Generator) -> Joints:
    """``size`` configurations drawn uniformly within the joint limits, shape ``(size, n)``."""
    return rng.uniform(-spec.joint_limit, spec.joint_limit, size=(size, spec.n_links))


def closest_reach(target: Points, spec: ArmSpec, starts: int = 24, iterations: int = 80) -> float:
    """How close the end effector can come to ``target`` ``(2,)`` with every joint within its limits [m].

    Damped least squares projected onto the limits, from ``starts`` postures at once
    (straight, curled both ways, and seeded random ones), keeping the best; 0 up to
    the solver's tolerance for a target inside the limited workspace.
    """
    return reach_postures(target, spec, starts, iterations, stop_early=True)[2]


def reach_postures(
    target: Points, spec: ArmSpec, starts: int = 24, iterations: int = 80, stop_early: bool = False
) -> tuple[Joints, FloatArray, float]:
    """The descent of :func:`closest_reach`: its final postures ``(starts, n)``, their distances, and the best seen.

    With ``stop_early`` the descent stops once some posture is within 1 um of the target.
    """
    n, lim = spec.n_links, spec.joint_limit
    goal = np.asarray(target, dtype=np.float64)
    rng = np.random.default_rng(0)
    heading = float(np.arctan2(goal[1], goal[0]))
    q = rng.uniform(-lim, lim, (starts, n))
    q[:, 0] = np.clip(heading + rng.uniform(-lim, lim, starts), -lim, lim)
    q[0] = 0.0
    q[0, 0] = np.clip(heading, -lim, lim)
    for s, sign in ((1, 1.0), (2, -1.0)):
        q[s] = sign * min(lim, np.pi / n)
        q[s, 0] = np.clip(heading - sign * 0.5 * (n - 1) * min(lim, np.pi / n), -lim, lim)
    damping = (0.05 * spec.reach) ** 2
    best = np.inf
    for _ in range(iterations):
        err = goal - chain_points(q, spec.link_length)[:, -1]
        dist = np.hypot(err[:, 0], err[:, 1])
        best = min(best, float(dist.min()))
        if stop_early and best < 1e-6:
            break
        jac = jacobian(q, spec)
        jjt = jac @ jac.transpose(0, 2, 1) + damping * np.eye(2)
        step = (jac.transpose(0, 2, 1) @ np.linalg.solve(jjt, err[..., None]))[..., 0]
        q = np.clip(q + step, -lim, lim)
    dist = np.hypot(*(goal - chain_points(q, spec.link_length)[:, -1]).T)
    return q, dist, min(best, float(dist.min()))
