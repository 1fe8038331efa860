"""Peer methods for the same tasks as the ELM planner."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from baselines.elm import _as_target
from hrm_gym.kinematics import as_joints, chain_points, jacobian
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import Joints

__all__ = ["IKResult", "dls_ik"]


@dataclass(frozen=True)
class IKResult:
    """Result of an iterative inverse-kinematics solve.

    Attributes:
        q: Joint angles ``(n,)`` [rad], within the joint limits.
        ok: Whether the end effector is within ``tol`` of the target.
        reason: Empty when ``ok``; otherwise why not.
        iterations: Iterations used.
        error: Final end-effector distance to the target [m].
    """

    q: Joints
    ok: bool
    reason: str
    iterations: int
    error: float


def dls_ik(
    target: ArrayLike,
    spec: ArmSpec,
    q0: ArrayLike | None = None,
    damping: float = 0.05,
    tol: float = 1e-6,
    max_iter: int = 200,
) -> IKResult:
    """Damped-least-squares inverse kinematics, joints clipped to their limits each step.

    ``dq = J^T (J J^T + lambda^2 I)^{-1} e``: robust at singularities, and the usual
    iterative peer of a closed-form method.

    Args:
        target: End-effector position ``(x, y)`` [m].
        spec: The arm.
        q0: Start configuration; default a slight curl (the straight arm is singular).
        damping: ``lambda`` [m].
        tol: Success when the end effector is this close to the target [m].
        max_iter: Iteration budget.
    """
    x, y = _as_target(target)
    if not (math.isfinite(damping) and damping >= 0):
        raise ValueError(f"damping must be a finite number >= 0, got {damping!r}")
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a finite number > 0, got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be an int >= 1, got {max_iter!r}")
    q = np.full(spec.n_links, 0.1) if q0 is None else as_joints(q0, spec, "q0").copy()
    goal = np.array([x, y])
    lam2 = damping * damping
    err = math.inf
    for it in range(1, max_iter + 1):
        e = goal - chain_points(q, spec.link_length)[-1]
        err = float(math.hypot(e[0], e[1]))
        if err <= tol:
            return IKResult(q, True, "", it - 1, err)
        jac = jacobian(q, spec)
        jjt = jac @ jac.T
        jjt[0, 0] += lam2
        jjt[1, 1] += lam2
        q = np.clip(q + jac.T @ np.linalg.solve(jjt, e), -spec.joint_limit, spec.joint_limit)
    e = goal - chain_points(q, spec.link_length)[-1]
    err = float(math.hypot(e[0], e[1]))
    if err <= tol:
        return IKResult(q, True, "", max_iter, err)
    return IKResult(q, False, f"did not converge in {max_iter} iterations (error {err:.3g} m)", max_iter, err)
