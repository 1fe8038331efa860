"""Inverse kinematics by the equivalent-links method (ELM), for any group size.

Groups of ``k`` consecutive links are replaced by their chords (the equivalent links);
every real link makes the same angle ``beta`` with its chord. The ``m = n / k``
equivalent links of equal length ``L(beta)`` are solved as an equal-angle chain:
``x + i y = L e^{i alpha} sum_j e^{-i j theta}``, so the target distance fixes
``theta`` and its direction fixes ``alpha``. The joints are then (paper eq. 3, general
form): ``q_0 = alpha + beta``, ``-delta`` inside a group with
``delta = 2 beta / (k - 1)``, and ``2 beta - theta`` between groups.

Special group sizes:
    * ``group == 1``: the links are their own chords; ``beta`` is meaningless and taken as 0.
    * ``group == n`` (one equivalent link): the target distance fixes the posture, so
      ``beta`` is solved for; its given value is ignored and ``elbow`` sets its sign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from hrm_gym import checks
from hrm_gym.kinematics import wrap_angle
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import BoolArray, FloatArray, Joints

__all__ = [
    "ELMResult",
    "GridSolution",
    "ELMGrid",
    "MixedGrid",
    "mixed_patterns",
    "PackedGrids",
    "solve",
    "solve_batch",
    "solve_grid",
    "solve_profile",
    "solve_profiles",
    "chord_length",
    "chord_deviation",
    "beta_range",
    "mixed_beta_range",
    "solve_mixed_sides",
    "REASONS",
    "as_target",
    "check_group",
    "check_spec",
]

#: Failure codes of the vectorised solver, by number.
REASONS: tuple[str, ...] = (
    "",
    "out of reach for this beta",
    "beta outside the range where the equivalent link has length",
    "joint limit broken",
)
_OK, _OUT_OF_REACH, _BAD_BETA, _LIMIT = range(4)
_NEWTON_STEPS = 4


class GridSolution(NamedTuple):
    """Vectorised ELM output, all arrays broadcast to the same leading shape."""

    q: Joints  #: joints ``(..., n)`` [rad]
    ok: BoolArray  #: reachable within the joint limits ``(...)``
    code: np.ndarray  #: failure code ``(...)`` indexing :data:`REASONS`
    alpha: FloatArray  #: first equivalent link's angle ``(...)`` [rad]
    theta: FloatArray  #: relative angle between equivalent links ``(...)`` [rad]
    beta: FloatArray  #: link-to-chord angle actually used ``(...)`` [rad]
    length: FloatArray  #: equivalent-link length ``(...)`` [m]


@dataclass(frozen=True)
class ELMResult:
    """Result of one ELM inverse-kinematics solve.

    Attributes:
        q: Joint angles, shape ``(n,)`` [rad]; filled even when ``ok`` is False where a
            chain could be built (limits broken), else NaN.
        ok: Whether ``q`` reaches the target within the joint limits.
        reason: Empty when ``ok``; otherwise what failed.
        alpha: Angle of the first equivalent link to the x-axis [rad].
        theta: Relative angle between equivalent links [rad], signed by the elbow.
        beta: Angle between each real link and its equivalent link [rad].
        group: Links per equivalent link.
    """

    q: Joints
    ok: bool
    reason: str
    alpha: float
    theta: float
    beta: float
    group: int


def check_spec(spec: object) -> ArmSpec:
    """Return ``spec`` if it is an :class:`~hrm_gym.ArmSpec`, else raise ``ValueError``."""
    if not isinstance(spec, ArmSpec):
        raise ValueError(f"spec must be an hrm_gym.ArmSpec, got {type(spec).__name__}")
    return spec


def check_group(spec: ArmSpec, group: int) -> int:
    """Return ``group`` if it is an int in ``[1, n]`` dividing ``n``, else raise ``ValueError``."""
    n = spec.n_links
    if isinstance(group, bool) or not isinstance(group, (int, np.integer)):
        raise ValueError(f"group must be an int dividing n_links={n}, got {group!r}")
    group = int(group)
    if group < 1 or n % group:
        divisors = [d for d in range(1, n + 1) if n % d == 0]
        raise ValueError(f"group must divide n_links={n}: one of {divisors}, got {group}")
    return group


def _check_elbow(elbow: ArrayLike) -> None:
    if type(elbow) is int and (elbow == 1 or elbow == -1):
        return
    e = np.asarray(elbow)
    if not np.all((e == 1) | (e == -1)):
        raise ValueError(f"elbow must be +1 or -1, got {elbow!r}")


def _check_beta(beta: ArrayLike) -> None:
    if type(beta) is float and math.isfinite(beta):
        return
    try:
        b = np.asarray(beta, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"beta must be a finite number [rad], got {beta!r}") from exc
    if not np.all(np.isfinite(b)):
        raise ValueError(f"beta must be a finite number [rad], got {beta!r}")


def beta_range(spec: ArmSpec, group: int) -> float:
    """Largest ``|beta|`` whose within-group joint ``2 beta / (k - 1)`` respects the limit."""
    k = check_group(spec, group)
    if k == 1:
        return 0.0
    return min(spec.joint_limit * (k - 1) / 2.0, math.pi * (k - 1) / k)


def _ratio(m: int, t: FloatArray) -> FloatArray:
    """``sin(m t / 2) / sin(t / 2)``, equal to ``m`` at ``t = 0``."""
    s = np.sin(0.5 * t)
    safe = np.where(np.abs(s) < 1e-300, 1.0, s)
    return np.where(np.abs(s) < 1e-300, float(m), np.sin(0.5 * m * t) / safe)


def chord_length(spec: ArmSpec, group: int, beta: ArrayLike) -> FloatArray:
    """Length of an equivalent link ``L_k(beta) = l0 sin(k delta/2) / sin(delta/2)`` [m].

    ``delta = 2 beta / (k - 1)``; ``k = 2`` gives ``2 l0 cos(beta)``, ``k = 3`` gives
    ``l0 (1 + 2 cos(beta))``. Non-positive outside the valid range of ``beta``.
    """
    k = check_group(spec, group)
    b = np.asarray(beta, dtype=np.float64)
    if k == 1:
        return np.full(b.shape, spec.link_length)
    return spec.link_length * _ratio(k, 2.0 * b / (k - 1))


def chord_deviation(spec: ArmSpec, group: int, beta: ArrayLike) -> FloatArray:
    """Largest distance of a real link point from its chord [m], for the broad phase.

    The group's links form an arc of a circular polygon; the farthest vertex from the
    chord is the middle one. For ``k = 2`` this is ``l0 sin|beta|``.
    """
    k = check_group(spec, group)
    b = np.abs(np.asarray(beta, dtype=np.float64))
    if k == 1:
        return np.zeros(b.shape)
    delta = 2.0 * b / (k - 1)
    # Vertex i of the group lies at l0 * sum_{j<i} e^{i(beta - j delta)} from the chord start;
    # its distance from the chord line is l0 * sum_{j<i} sin(beta - j delta).
    dev = np.zeros(b.shape)
    acc = np.zeros(b.shape)
    for j in range(k):
        acc = acc + spec.link_length * np.sin(b - j * delta)
        dev = np.maximum(dev, acc)
    return dev


@cache
def _ratio_table(m: int, size: int = 4097) -> tuple[FloatArray, FloatArray]:
    """``(ratio, t)`` on a grid of the monotone branch ``t in [0, 2 pi / m]``, ratio increasing."""
    t = np.linspace(2.0 * math.pi / m, 0.0, size)
    return _ratio(m, t), t


def _invert_ratio(m: int, rho: FloatArray) -> FloatArray:
    """Solve ``sin(m t/2) / sin(t/2) = rho`` for ``t`` in ``[0, 2 pi / m]``, ``rho`` in ``[0, m]``.

    Closed form for ``m`` = 1, 2, 3. Otherwise the ratio falls monotonically from ``m``
    to 0 on that branch: a table lookup (or, near ``t = 0``, the small-angle expansion)
    starts Newton's method, which reaches machine precision in a few steps.
    """
    rho = np.clip(rho, 0.0, float(m))
    if m == 1:
        return np.zeros_like(rho)
    if m == 2:
        return 2.0 * np.arccos(0.5 * rho)
    if m == 3:
        return np.arccos(0.5 * (rho - 1.0))
    table_rho, table_t = _ratio_table(m)
    t = np.interp(rho, table_rho, table_t)
    hi = 2.0 * math.pi / m
    # Where the ratio is flat (t near 0) the table is coarse: use the expansion
    # ratio = m (1 - (m^2 - 1) t^2 / 24 + O(t^4)) instead.
    small = t < 0.05 * hi
    t = np.where(small, np.sqrt(24.0 * np.maximum(1.0 - rho / m, 0.0) / (m * m - 1.0)), t)
    for _ in range(_NEWTON_STEPS):
        s, c = np.sin(0.5 * t), np.cos(0.5 * t)
        sm, cm = np.sin(0.5 * m * t), np.cos(0.5 * m * t)
        tiny = np.abs(s) < 1e-8
        s_safe = np.where(tiny, 1.0, s)
        f = sm / s_safe - rho
        df = (0.5 * m * cm * s - 0.5 * sm * c) / (s_safe * s_safe)
        # Near t = 0 the derivative vanishes; there the table value is already exact enough.
        step = np.where(tiny | (df == 0.0), 0.0, f / np.where(df == 0.0, 1.0, df))
        t = np.clip(t - step, 0.0, hi)
    return np.where(rho >= m, 0.0, t)


class ELMGrid:
    """ELM solver prepared for fixed group size, betas and elbows.

    What does not depend on the target (chord lengths, reach, the within-group joint,
    the chord deviation) is computed once; :meth:`solve` then costs a handful of array
    operations per target. :func:`solve_grid` and :func:`solve_batch` use it, and the
    planner keeps one per group size.

    Args:
        spec: The arm.
        group: Links per equivalent link (must divide ``n``; not checked here).
        beta: Betas [rad], any shape broadcast against ``elbow``.
        elbow: Elbow signs (+-1).
        sides: Which side of its chord each equivalent link's real links bulge to, ``m``
            signs (+-1): equivalent link ``i`` takes ``sides[i] * beta``. Every chord keeps
            its length, so the chain and its solution stay the same; only the joints differ.
            ``None`` (the paper's posture) is all +1. Ignored for ``group == 1`` and ``m == 1``.
    """

    def __init__(
        self, spec: ArmSpec, group: int, beta: ArrayLike, elbow: ArrayLike, sides: ArrayLike | None = None
    ) -> None:
        n, k = spec.n_links, group
        self.spec, self.k, self.m = spec, k, n // k
        #: Side signs ``(m,)`` of the equivalent links, or ``None`` for all +1.
        self.sides = _check_sides(sides, self.m) if sides is not None and k > 1 and self.m > 1 else None
        beta = np.asarray(beta, dtype=np.float64)
        self.elbow = np.asarray(elbow, dtype=np.float64)
        self.beta = np.zeros_like(beta) if k == 1 else beta
        lim = spec.joint_limit + 1e-12
        if self.m == 1:
            self.length = np.zeros_like(self.beta)
            self.valid = np.ones(self.beta.shape, dtype=bool)
            self.within_ok = self.valid
        else:
            self.length = chord_length(spec, k, self.beta)
            self.valid = (self.length > 0) & ((k == 1) | (np.abs(self.beta) < math.pi * (k - 1) / k))
            self.within_ok = np.abs(2.0 * self.beta / (k - 1)) <= lim if k > 1 else self.valid
        self.reach = self.m * self.length
        self._within = -2.0 * self.beta / (k - 1) if k > 1 else np.zeros_like(self.beta)
        self._safe_length = np.where(self.length > 0, self.length, 1.0)
        # Group size 1 (all chords l0): one ratio to invert per target, done in scalar math.
        self._one_length = spec.link_length if k == 1 else None

    def solve(self, x: ArrayLike, y: ArrayLike) -> GridSolution:
        """Solve for targets ``(x, y)`` broadcast against the prepared betas and elbows."""
        spec, k, m, n = self.spec, self.k, self.m, self.spec.n_links
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        r = np.hypot(x, y)
        length: Any
        reach: Any
        if m == 1:
            # One equivalent link: its length must equal the distance, which fixes beta.
            ratio = r / spec.link_length
            delta = _invert_ratio_scalar(k, float(ratio)) if r.ndim == 0 else _invert_ratio(k, ratio)
            beta = self.elbow * 0.5 * (k - 1) * delta
            length, reach = r, spec.reach
            theta = np.zeros_like(beta)
        else:
            beta, length, reach = self.beta, self.length, self.reach
            if self._one_length is not None and r.ndim == 0:
                theta = self.elbow * _invert_ratio_scalar(m, float(r) / self._one_length)
            else:
                theta = self.elbow * _invert_ratio(m, r / self._safe_length)
        alpha = np.arctan2(y, x) + 0.5 * (m - 1) * theta
        q0 = wrap_angle(alpha + beta)
        between = 2.0 * beta - theta
        shape = np.broadcast_shapes(q0.shape, between.shape, np.shape(beta))
        q = np.empty(shape + (n,))
        lim = spec.joint_limit + 1e-12
        if self.sides is None:
            q[..., 1:] = (self._within if m > 1 else -2.0 * beta / max(k - 1, 1))[..., None]
            if m > 1:
                q[..., k::k] = between[..., None]
            between_ok = (m == 1) | (np.abs(between) <= lim)
        else:
            s = self.sides
            q0 = wrap_angle(alpha + s[0] * beta)
            q[..., 1:] = self._within[..., None] * np.repeat(s, k)[1:]
            q[..., k::k] = beta[..., None] * (s[:-1] + s[1:]) - theta[..., None]
            between_ok = np.abs(q[..., k::k]).max(axis=-1) <= lim
        q[..., 0] = q0
        within_ok = self.within_ok if m > 1 else np.abs(2.0 * beta / max(k - 1, 1)) <= lim
        limits_ok = within_ok & (np.abs(q0) <= lim) & between_ok
        code = np.where(limits_ok, _OK, _LIMIT).astype(np.int8)
        code = np.where(r <= reach * (1.0 + 1e-12), code, _OUT_OF_REACH)
        code = np.where(self.valid, code, _BAD_BETA)
        code = _fit(code, shape)
        return GridSolution(
            q, code == _OK, code, _fit(alpha, shape), _fit(theta, shape), _fit(beta, shape), _fit(length, shape)
        )


def mixed_patterns(n: int) -> list[tuple[int, ...]]:
    """Group sizes of 2 and 3 links that make up ``n`` links where no single size divides it.

    Mostly twos (one three), and mostly threes (one or two twos), the odd groups last: the
    paper's groups for an arm of, say, 13 links, which has no divisor but 1 and 13. Empty
    where 2 or 3 divides ``n`` (equal groups serve) or ``n < 5`` (fewer than two groups).
    """
    if n < 5 or n % 2 == 0 or n % 3 == 0:
        return []
    twos = (2,) * ((n - 3) // 2) + (3,)
    threes = (3,) * ((n - 4) // 3) + (2, 2) if n % 3 == 1 else (3,) * ((n - 2) // 3) + (2,)
    return list(dict.fromkeys((twos, threes)))


class MixedGrid:
    """ELM postures of equivalent links of mixed group sizes, every real link at one ``beta`` to its chord.

    The chords then differ in length (a group of ``k`` links spans ``L_k(beta)``), so the
    equal-angle chain ``x + i y = e^{i alpha} sum_j L_j e^{-i j theta}`` is solved for ``theta``
    numerically, as for a beta per equivalent link (:func:`solve_profile`); the joints follow
    the same rules: ``q_0 = alpha + s_0 beta``, ``-2 s_j beta / (k_j - 1)`` inside group ``j``,
    ``beta (s_j + s_{j+1}) - theta`` between groups. The same attributes as :class:`ELMGrid`
    (``k`` is 0: no single group size).

    Args:
        spec: The arm.
        sizes: Links per group, each at least 2, summing to ``n``.
        beta: Betas [rad] ``(G,)``, within the range of every size.
        elbow: Elbow signs ``(G,)``.
        sides: Side signs ``(m,)`` of the equivalent links, or ``None`` for all +1.
    """

    def __init__(
        self, spec: ArmSpec, sizes: tuple[int, ...], beta: ArrayLike, elbow: ArrayLike, sides: ArrayLike | None = None
    ) -> None:
        if sum(sizes) != spec.n_links or min(sizes) < 2 or len(sizes) < 2:
            raise ValueError(f"sizes must be at least two groups of 2 or more links summing to {spec.n_links}")
        self.spec, self.sizes, self.k, self.m = spec, np.asarray(sizes, dtype=np.int64), 0, len(sizes)
        self.sides = _check_sides(sides, self.m) if sides is not None else None
        self.beta = np.asarray(beta, dtype=np.float64).reshape(-1)
        self.elbow = np.broadcast_to(np.asarray(elbow, dtype=np.float64), self.beta.shape).copy()

    def solve_many(self, x: ArrayLike, y: ArrayLike) -> tuple[Joints, BoolArray]:
        """Postures ``(P, G, n)`` of every grid posture for targets ``x, y`` ``(P,)``, and which are ``ok``."""
        sides = np.ones((1, self.m)) if self.sides is None else self.sides[None]
        return solve_mixed_sides(self.spec, self.sizes, self.beta, self.elbow, sides, x, y)

    def solve(self, x: ArrayLike, y: ArrayLike) -> GridSolution:
        """Solve for one target ``(x, y)``: the :class:`GridSolution` of the ``G`` postures (``length`` is NaN)."""
        q, ok = self.solve_many(x, y)
        q, ok = q[0], ok[0]
        nan = np.full(ok.shape, np.nan)
        code = np.where(ok, _OK, _OUT_OF_REACH).astype(np.int8)
        return GridSolution(q, ok, code, nan, nan, self.beta, nan)


def solve_mixed_sides(
    spec: ArmSpec, sizes: np.ndarray, beta: FloatArray, elbow: FloatArray, sides: FloatArray, x: ArrayLike, y: ArrayLike
) -> tuple[Joints, BoolArray]:
    """:meth:`MixedGrid.solve_many` of the grids of one ``sizes`` and betas for each row of ``sides`` ``(S, m)``.

    The chain and its ``theta`` do not depend on the sides, so they are solved once for all of
    them. Returns postures ``(P, S * G, n)`` and ``ok`` ``(P, S * G)``, grid after grid.
    """
    return _solve_mixed(
        np.ascontiguousarray(x, dtype=np.float64).reshape(-1),
        np.ascontiguousarray(y, dtype=np.float64).reshape(-1),
        np.asarray(sizes, dtype=np.int64),
        np.ascontiguousarray(beta, dtype=np.float64),
        np.ascontiguousarray(elbow, dtype=np.float64),
        np.ascontiguousarray(sides, dtype=np.float64),
        float(spec.link_length),
        float(spec.joint_limit) + 1e-12,
    )


def mixed_beta_range(spec: ArmSpec, sizes: tuple[int, ...]) -> float:
    """Largest ``|beta|`` within :func:`beta_range` of every group size of ``sizes``."""
    return min(min(spec.joint_limit * (k - 1) / 2.0, math.pi * (k - 1) / k) for k in sizes)


def _check_sides(sides: ArrayLike, m: int) -> np.ndarray:
    """``sides`` as ``m`` floats of +-1, or ``ValueError``."""
    s = np.asarray(sides, dtype=np.float64)
    if s.shape != (m,) or not np.all((s == 1.0) | (s == -1.0)):
        raise ValueError(f"sides must be {m} signs (+1 or -1), one per equivalent link, got {np.shape(sides)}")
    return s


def _fit(a: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    """``a`` broadcast to ``shape``, without a copy or a call where it already fits."""
    if isinstance(a, np.ndarray) and a.shape == shape:
        return a
    return np.broadcast_to(a, shape)


def solve_grid(
    x: ArrayLike,
    y: ArrayLike,
    spec: ArmSpec,
    group: int,
    beta: ArrayLike,
    elbow: ArrayLike,
) -> GridSolution:
    """Vectorised ELM over broadcast targets, betas and elbows, without input checks.

    The single implementation behind :func:`solve_batch` and the planner's candidate
    search; :func:`solve` is its scalar fast path and agrees with it.
    """
    return ELMGrid(spec, group, beta, elbow).solve(x, y)


def as_target(target: ArrayLike, name: str = "target") -> tuple[float, float]:
    """``target`` as two finite floats ``(x, y)``, or ``ValueError`` naming ``name``."""
    try:
        arr = np.asarray(target, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a point (x, y) [m], got {target!r}") from exc
    if arr.shape != (2,):
        raise ValueError(f"{name} must have shape (2,), got {arr.shape}")
    x, y = float(arr[0]), float(arr[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return x, y


def _invert_ratio_scalar(m: int, rho: float) -> float:
    """Scalar :func:`_invert_ratio`: the same start and Newton steps, with the table lookup in scalar arithmetic."""
    table_rho, table_t = _ratio_table(m)
    return float(_invert_one(m, float(rho), table_rho, table_t, True))


def solve(
    target: ArrayLike,
    spec: ArmSpec,
    group: int = 2,
    beta: float = 0.0,
    elbow: int = 1,
) -> ELMResult:
    """ELM inverse kinematics for one end-effector target.

    Args:
        target: End-effector position ``(x, y)`` [m].
        spec: The arm.
        group: Links per equivalent link ``k``; must divide ``spec.n_links``.
        beta: Angle between each real link and its equivalent link [rad].
        elbow: ``+1`` or ``-1``, the mirror solution (sign of ``theta``).

    Returns:
        An :class:`ELMResult`. An unreachable target or a broken joint limit gives
        ``ok=False`` with a reason; it never raises for those.

    Raises:
        ValueError: For a malformed target, a group that does not divide ``n``, a
            non-finite beta or an elbow other than +-1.
    """
    k = check_group(check_spec(spec), group)
    x, y = as_target(target)
    beta = checks.number("beta", beta)
    _check_elbow(elbow)
    n, m = spec.n_links, spec.n_links // k
    if k == 1 or m == 1:
        sol = solve_grid(x, y, spec, k, beta, elbow)
        return _result(sol.q, bool(sol.ok), int(sol.code), float(sol.alpha), float(sol.theta), float(sol.beta), k, spec)
    b = float(beta)
    r = math.hypot(x, y)
    if k == 2:
        length = 2.0 * spec.link_length * math.cos(b)
    elif k == 3:
        length = spec.link_length * (1.0 + 2.0 * math.cos(b))
    else:
        length = float(chord_length(spec, k, b))
    if length <= 0 or abs(b) >= math.pi * (k - 1) / k:
        return _result(np.full(n, np.nan), False, _BAD_BETA, math.nan, math.nan, b, k, spec)
    if r > m * length * (1.0 + 1e-12):
        return _result(np.full(n, np.nan), False, _OUT_OF_REACH, math.nan, math.nan, b, k, spec, r, m * length)
    theta = elbow * _invert_ratio_scalar(m, r / length)
    alpha = math.atan2(y, x) + 0.5 * (m - 1) * theta
    q = np.full(n, -2.0 * b / (k - 1))
    q[k::k] = 2.0 * b - theta
    q[0] = (alpha + b + math.pi) % (2.0 * math.pi) - math.pi
    lim = spec.joint_limit + 1e-12
    ok = bool(np.abs(q).max() <= lim)
    return _result(q, ok, _OK if ok else _LIMIT, alpha, theta, b, k, spec)


def _result(
    q: Joints,
    ok: bool,
    code: int,
    alpha: float,
    theta: float,
    beta: float,
    group: int,
    spec: ArmSpec,
    r: float = math.nan,
    reach: float = math.nan,
) -> ELMResult:
    reason = ""
    if code == _OUT_OF_REACH:
        reason = f"out of reach for beta={beta:.4g} rad: target distance {r:.4g} m > m*L(beta)={reach:.4g} m"
    elif code == _BAD_BETA:
        reason = f"beta={beta:.4g} rad outside the range where the equivalent link has length"
    elif code == _LIMIT:
        over = np.flatnonzero(np.abs(q) > spec.joint_limit + 1e-12)
        reason = f"joint q[{int(over[0])}]={q[over[0]]:.4g} rad breaks its limit +-{spec.joint_limit:.4g} rad"
    return ELMResult(q=q, ok=ok, reason=reason, alpha=alpha, theta=theta, beta=beta, group=group)


def solve_batch(
    targets: ArrayLike,
    spec: ArmSpec,
    group: int = 2,
    beta: ArrayLike = 0.0,
    elbow: ArrayLike = 1,
) -> tuple[Joints, BoolArray]:
    """ELM inverse kinematics for ``N`` targets at once.

    Args:
        targets: ``(N, 2)`` end-effector positions [m].
        spec: The arm.
        group: Links per equivalent link; must divide ``spec.n_links``.
        beta: Scalar or ``(N,)`` betas [rad].
        elbow: Scalar or ``(N,)`` elbow signs (+-1).

    Returns:
        ``(q, ok)`` of shapes ``(N, n)`` and ``(N,)``; equal row by row to :func:`solve`.
    """
    k = check_group(check_spec(spec), group)
    try:
        pts = np.asarray(targets, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError("targets must be a numeric array of shape (N, 2)") from exc
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"targets must have shape (N, 2), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("targets must be finite (no NaN or inf)")
    _check_beta(beta)
    _check_elbow(elbow)
    for name, val in (("beta", beta), ("elbow", elbow)):
        if np.ndim(val) not in (0,) and np.shape(val) != (pts.shape[0],):
            raise ValueError(f"{name} must be a scalar or have shape ({pts.shape[0]},), got {np.shape(val)}")
    sol = solve_grid(pts[:, 0], pts[:, 1], spec, k, beta, elbow)
    return sol.q, sol.ok


class PackedGrids:
    """Several prepared :class:`ELMGrid` solved together for many targets, in one compiled call.

    The same postures and the same ``ok`` as solving each grid in turn and concatenating
    their postures along the grid axis, with the same arithmetic operation for operation;
    what is saved is the numpy work per grid and call, which dominates for the few dozen
    postures of a planner's layer.

    Args:
        grids: Prepared grids of one arm, each of any 1-d shape of betas and elbows.
    """

    def __init__(self, grids: list[ELMGrid]) -> None:
        if not grids:
            raise ValueError("grids must hold at least one ELMGrid")
        spec = grids[0].spec
        self.spec = spec
        shapes = [np.broadcast_shapes(g.beta.shape, g.elbow.shape) for g in grids]
        sizes = [math.prod(shape) for shape in shapes]
        #: ``(k, m, first posture, posture count, first side, ratio table row)`` of every grid.
        self.meta = np.zeros((len(grids), 6), dtype=np.int64)
        self.size = int(sum(sizes))
        orders = sorted({g.m if g.m > 1 else g.k for g in grids if (g.m if g.m > 1 else g.k) > 3})
        table_rows = {m: i for i, m in enumerate(orders)}
        width = _ratio_table(orders[0])[0].size if orders else 1
        self.table_rho = np.zeros((max(len(orders), 1), width))
        self.table_t = np.zeros_like(self.table_rho)
        for m, i in table_rows.items():
            self.table_rho[i], self.table_t[i] = _ratio_table(m)
        sides: list[float] = []
        start = 0
        for i, (g, size) in enumerate(zip(grids, sizes)):
            order = g.m if g.m > 1 else g.k
            side_start = len(sides) if g.sides is not None else -1
            if g.sides is not None:
                sides.extend(g.sides.tolist())
            self.meta[i] = (g.k, g.m, start, size, side_start, table_rows.get(order, -1))
            start += size

        def flat(name: str) -> np.ndarray:
            return np.concatenate([np.broadcast_to(getattr(g, name), shape).ravel() for g, shape in zip(grids, shapes)])

        self.beta, self.elbow = flat("beta").astype(np.float64), flat("elbow").astype(np.float64)
        self.length, self.reach = flat("length").astype(np.float64), flat("reach").astype(np.float64)
        self.within, self.safe_length = flat("_within").astype(np.float64), flat("_safe_length").astype(np.float64)
        self.valid, self.within_ok = flat("valid").astype(np.bool_), flat("within_ok").astype(np.bool_)
        self.sides = np.asarray(sides if sides else [1.0], dtype=np.float64)

    def solve(self, x: FloatArray, y: FloatArray, scalar: bool = False) -> tuple[Joints, BoolArray]:
        """Postures ``(P, G, n)`` of every grid posture for targets ``x, y`` ``(P,)``, and which are ``ok`` ``(P, G)``.

        ``scalar``: solve as :meth:`ELMGrid.solve` does for one target given as floats (the
        ratio of a chain of equal links inverted in scalar math), else as for an array of targets.
        """
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        y = np.ascontiguousarray(y, dtype=np.float64).reshape(-1)
        spec = self.spec
        return _solve_packed(
            x, y, self.meta, self.beta, self.elbow, self.length, self.reach, self.within, self.safe_length,
            self.valid, self.within_ok, self.sides, self.table_rho, self.table_t, spec.n_links,
            float(spec.link_length), float(spec.reach), float(spec.joint_limit) + 1e-12, scalar,
        )  # fmt: skip


@njit(cache=True)
def _wrap(a: float) -> float:
    """:func:`~hrm_gym.kinematics.wrap_angle` of one angle."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def _interp_array(x: float, xp: np.ndarray, fp: np.ndarray) -> float:
    """``np.interp(x, xp, fp)`` for increasing ``xp``, with numpy's arithmetic."""
    n = xp.size
    j = np.searchsorted(xp, x, side="right") - 1
    if j < 0:
        return fp[0]
    if j >= n - 1:
        return fp[n - 1]
    if xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    value = slope * (x - xp[j]) + fp[j]
    if np.isnan(value):
        value = slope * (x - xp[j + 1]) + fp[j + 1]
        if np.isnan(value) and fp[j] == fp[j + 1]:
            value = fp[j]
    return value


@njit(cache=True)
def _interp_scalar(x: float, xp: np.ndarray, fp: np.ndarray) -> float:
    """The table lookup of a target given as floats: linear between the two entries about ``x``."""
    i: int = min(max(int(np.searchsorted(xp, x, side="right")), 1), xp.size - 1)
    r0, r1 = xp[i - 1], xp[i]
    return fp[i - 1] + (fp[i] - fp[i - 1]) * ((x - r0) / (r1 - r0) if r1 > r0 else 0.0)


@njit(cache=True)
def _invert_one(m: int, rho: float, table_rho: np.ndarray, table_t: np.ndarray, scalar: bool) -> float:
    """:func:`_invert_ratio` of one ratio; with ``scalar``, its table read by :func:`_interp_scalar` instead."""
    rho = min(max(rho, 0.0), float(m))
    if m == 1:
        return 0.0
    if m == 2:
        return 2.0 * np.arccos(0.5 * rho)
    if m == 3:
        return np.arccos(0.5 * (rho - 1.0))
    if rho >= m:
        return 0.0
    hi = 2.0 * np.pi / m
    t = _interp_scalar(rho, table_rho, table_t) if scalar else _interp_array(rho, table_rho, table_t)
    if t < 0.05 * hi:
        t = np.sqrt(24.0 * max(1.0 - rho / m, 0.0) / (m * m - 1.0))
    for _ in range(_NEWTON_STEPS):
        s, c = np.sin(0.5 * t), np.cos(0.5 * t)
        if abs(s) < 1e-8:
            break
        sm, cm = np.sin(0.5 * m * t), np.cos(0.5 * m * t)
        df = (0.5 * m * cm * s - 0.5 * sm * c) / (s * s)
        if df == 0.0:
            break
        t = min(max(t - (sm / s - rho) / df, 0.0), hi)
    return t


@njit(cache=True)
def _solve_packed(
    xs: np.ndarray,
    ys: np.ndarray,
    meta: np.ndarray,
    beta_g: np.ndarray,
    elbow_g: np.ndarray,
    length_g: np.ndarray,
    reach_g: np.ndarray,
    within_g: np.ndarray,
    safe_length_g: np.ndarray,
    valid_g: np.ndarray,
    within_ok_g: np.ndarray,
    sides: np.ndarray,
    table_rho: np.ndarray,
    table_t: np.ndarray,
    n: int,
    l0: float,
    arm_reach: float,
    lim: float,
    scalar: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The loop of :meth:`PackedGrids.solve`: :meth:`ELMGrid.solve` of every grid posture, target by target."""
    count, total = xs.size, beta_g.size
    q = np.empty((count, total, n))
    ok = np.zeros((count, total), dtype=np.bool_)
    for i in range(count):
        x, y = xs[i], ys[i]
        r = np.hypot(x, y)
        heading = np.arctan2(y, x)
        for gi in range(meta.shape[0]):
            k, m, first, size, side0, row = meta[gi]
            rho_t, t_t = table_rho[max(row, 0)], table_t[max(row, 0)]
            one_scalar = scalar and (k == 1 or m == 1)
            for p in range(first, first + size):
                elbow = elbow_g[p]
                if m == 1:
                    beta = elbow * 0.5 * (k - 1) * _invert_one(k, r / l0, rho_t, t_t, one_scalar)
                    reach, theta = arm_reach, 0.0
                    within = -2.0 * beta / max(k - 1, 1)
                    within_ok = abs(2.0 * beta / max(k - 1, 1)) <= lim
                else:
                    beta, reach = beta_g[p], reach_g[p]
                    ratio = r / (l0 if one_scalar else safe_length_g[p])
                    theta = elbow * _invert_one(m, ratio, rho_t, t_t, one_scalar)
                    within, within_ok = within_g[p], within_ok_g[p]
                alpha = heading + 0.5 * (m - 1) * theta
                qp = q[i, p]
                between_ok = True
                if side0 < 0:
                    q0 = _wrap(alpha + beta)
                    qp[1:] = within
                    if m > 1:
                        between = 2.0 * beta - theta
                        qp[k::k] = between
                        between_ok = abs(between) <= lim
                else:
                    q0 = _wrap(alpha + sides[side0] * beta)
                    for j in range(1, n):
                        qp[j] = within * sides[side0 + j // k]
                    for e in range(m - 1):
                        value = beta * (sides[side0 + e] + sides[side0 + e + 1]) - theta
                        qp[(e + 1) * k] = value
                        between_ok = between_ok and abs(value) <= lim
                qp[0] = q0
                limits_ok = within_ok and abs(q0) <= lim and between_ok
                ok[i, p] = valid_g[p] and r <= reach * (1.0 + 1e-12) and limits_ok
    return q, ok


def solve_profile(
    target: ArrayLike, spec: ArmSpec, group: int, betas: ArrayLike, elbow: int = 1
) -> tuple[Joints, bool]:
    """ELM inverse kinematics with a ``beta`` of its own for each equivalent link.

    The paper clears an obstacle by changing the angle between the real links and their
    equivalent link; here each equivalent link ``i`` may take its own ``betas[i]``. The
    chords then differ in length, ``L_i = L(beta_i)``, and the equal-angle chain
    ``x + i y = e^{i alpha} sum_i L_i e^{-i i theta}`` is solved for ``theta`` numerically
    (the first root from a straight chain). Joints: ``q_0 = alpha + beta_0``, ``-2 beta_i / (k - 1)``
    inside group ``i``, ``beta_i + beta_{i+1} - theta`` between groups ``i`` and ``i + 1``. Equal betas give
    :func:`solve`'s posture.

    Args:
        target: End-effector position ``(x, y)`` [m].
        spec: The arm.
        group: Links per equivalent link ``k``, at least 2 and with at least two equivalent links.
        betas: ``n / k`` angles [rad], each within ``+-beta_range(spec, k)``.
        elbow: ``+1`` or ``-1``, the sign of ``theta``.

    Returns:
        ``(q, ok)``: joints ``(n,)`` [rad] (NaN where no chain reaches the target) and whether
        they reach it within the joint limits.

    Raises:
        ValueError: For a malformed target, a group that leaves fewer than two equivalent
            links or has one link, betas of the wrong count or out of range, or an elbow other than +-1.
    """
    k = check_group(check_spec(spec), group)
    m = spec.n_links // k
    if k < 2 or m < 2:
        raise ValueError(f"group must be at least 2 and leave at least two equivalent links (n_links={spec.n_links})")
    x, y = as_target(target)
    _check_elbow(elbow)
    b = np.asarray(betas, dtype=np.float64)
    bound = beta_range(spec, k)
    if b.shape != (m,) or not np.all(np.isfinite(b)) or np.abs(b).max() > bound:
        raise ValueError(f"betas must be {m} finite angles within +-{bound:.4g} rad (group {k}), got {betas!r}")
    q, ok = solve_profiles(np.array([x]), np.array([y]), spec, k, b[None], np.array([float(elbow)]))
    return q[0], bool(ok[0])


def solve_profiles(
    x: FloatArray, y: FloatArray, spec: ArmSpec, group: int, betas: FloatArray, elbow: FloatArray
) -> tuple[Joints, BoolArray]:
    """:func:`solve_profile` of ``P`` rows at once, without input checks: targets ``x, y`` ``(P,)`` or ``(1,)``.

    ``betas`` ``(P, m)``, ``elbow`` ``(P,)``. Returns postures ``(P, n)`` and ``ok`` ``(P,)``.
    """
    return _solve_profiles(
        np.ascontiguousarray(x, dtype=np.float64),
        np.ascontiguousarray(y, dtype=np.float64),
        np.ascontiguousarray(betas, dtype=np.float64),
        np.ascontiguousarray(elbow, dtype=np.float64),
        group,
        float(spec.link_length),
        float(spec.joint_limit) + 1e-12,
    )


#: Scan steps of ``theta`` per ``2 pi / m`` that bracket the root of a profile's chain.
_PROFILE_SCAN = 8


@njit(cache=True)
def _chain_sum(length: FloatArray, t: float) -> tuple[float, float, float]:
    """``S = sum_i L_i e^{-i i t}`` as ``(re, im)``, and ``d|S| / dt``, by one rotation per term."""
    c, s = math.cos(t), math.sin(t)
    ur, ui = 1.0, 0.0  # e^{-i i t}
    re, im, dre, dim = 0.0, 0.0, 0.0, 0.0
    for i in range(length.size):
        re += length[i] * ur
        im += length[i] * ui
        dre += i * length[i] * ui  # d/dt of L_i e^{-i i t} is -i i L_i e^{-i i t}
        dim -= i * length[i] * ur
        ur, ui = ur * c + ui * s, ui * c - ur * s
    size = math.hypot(re, im)
    slope = (re * dre + im * dim) / size if size > 0.0 else 0.0
    return re, im, slope


@njit(cache=True)
def _profile_theta(length: FloatArray, r: float) -> float:
    """The least ``t >= 0`` with ``|sum_i L_i e^{-i i t}| = r``, or NaN where the chain's span never meets ``r``.

    A coarse scan from ``t = 0`` brackets the first crossing; Newton's method, kept inside
    the bracket (bisection where it would leave it), then converges in a few steps.
    """
    m = length.size
    total = 0.0
    for i in range(m):
        total += length[i]
    if r > total * (1.0 + 1e-12):
        return math.nan
    if r >= total:
        return 0.0
    h = 2.0 * math.pi / m / _PROFILE_SCAN
    lo, hi = 0.0, -1.0
    while lo < math.pi:
        nxt = min(lo + h, math.pi)
        re, im, _ = _chain_sum(length, nxt)
        if math.hypot(re, im) <= r:
            hi = nxt
            break
        lo = nxt
    if hi < 0.0:
        return math.nan
    t = 0.5 * (lo + hi)
    for _ in range(60):
        re, im, slope = _chain_sum(length, t)
        f = math.hypot(re, im) - r
        if f > 0.0:
            lo = t
        else:
            hi = t
        if abs(f) <= 1e-15 * total or hi - lo <= 1e-15:
            break
        nxt = t - f / slope if slope != 0.0 else lo - 1.0
        t = nxt if lo < nxt < hi else 0.5 * (lo + hi)
    return t


@njit(cache=True, inline="always")
def _chain_pose(length: FloatArray, x: float, y: float, elbow: float) -> tuple[float, float]:
    """The base angle ``alpha`` and the bend ``theta`` of a chain of chords ``length`` ending on ``(x, y)``.

    ``theta`` is NaN where no bend reaches the point.
    """
    t = _profile_theta(length, math.hypot(x, y))
    if math.isnan(t):
        return math.nan, math.nan
    theta = elbow * t
    re, im, _ = _chain_sum(length, theta)
    return math.atan2(y, x) - math.atan2(im, re), theta


@njit(cache=True)
def _solve_mixed(
    xs: FloatArray,
    ys: FloatArray,
    sizes: np.ndarray,
    betas: FloatArray,
    elbows: FloatArray,
    sides: FloatArray,
    l0: float,
    lim: float,
) -> tuple[FloatArray, np.ndarray]:
    """The loop of :func:`solve_mixed_sides`."""
    count, total, m, patterns = xs.size, betas.size, sizes.size, sides.shape[0]
    n = 0
    for j in range(m):
        n += sizes[j]
    q = np.full((count, patterns * total, n), np.nan)
    ok = np.zeros((count, patterns * total), dtype=np.bool_)
    length, common, signed = np.empty(m), np.empty(m), np.empty(m)
    for p in range(total):
        common[:] = betas[p]
        if not _chord_lengths(sizes, common, l0, lim, length):
            continue
        for i in range(count):
            x, y = xs[i], ys[i]
            alpha, theta = _chain_pose(length, x, y, elbows[p])
            if math.isnan(theta):
                continue
            for s in range(patterns):
                for j in range(m):
                    signed[j] = sides[s, j] * betas[p]
                ok[i, s * total + p] = _chain_joints(sizes, signed, alpha, theta, lim, q[i, s * total + p])
    return q, ok


@njit(cache=True)
def _solve_profiles(
    xs: FloatArray, ys: FloatArray, betas: FloatArray, elbow: FloatArray, k: int, l0: float, lim: float
) -> tuple[FloatArray, np.ndarray]:
    """The loop of :func:`solve_profiles`."""
    count, m = betas.shape
    n = k * m
    q = np.full((count, n), np.nan)
    ok = np.zeros(count, dtype=np.bool_)
    length = np.empty(m)
    sizes = np.full(m, k, dtype=np.int64)
    for p in range(count):
        x, y = xs[min(p, xs.size - 1)], ys[min(p, ys.size - 1)]
        if not _chord_lengths(sizes, betas[p], l0, lim, length):
            continue
        alpha, theta = _chain_pose(length, x, y, elbow[p])
        if math.isnan(theta):
            continue
        ok[p] = _chain_joints(sizes, betas[p], alpha, theta, lim, q[p])
    return q, ok


@njit(cache=True)
def _chord_lengths(sizes: np.ndarray, betas: FloatArray, l0: float, lim: float, length: FloatArray) -> bool:
    """Each equivalent link's chord length into ``length``: ``sizes[j]`` links at ``betas[j]`` to it.

    Returns whether every chord has length and every within-group joint keeps the limit.
    """
    valid = True
    for j in range(sizes.size):
        k = sizes[j]
        delta = 2.0 * betas[j] / (k - 1)
        half = math.sin(0.5 * delta)
        length[j] = l0 * (math.sin(0.5 * k * delta) / half if abs(half) > 1e-300 else float(k))
        valid = valid and length[j] > 0.0 and abs(delta) <= lim
    return valid


@njit(cache=True)
def _chain_joints(
    sizes: np.ndarray, betas: FloatArray, alpha: float, theta: float, lim: float, row: FloatArray
) -> bool:
    """The joints of a solved chain into ``row``; returns whether they keep the limits.

    ``q_0 = alpha + beta_0``, ``-2 beta_j / (k_j - 1)`` inside group ``j`` of ``k_j`` links,
    ``beta_j + beta_{j+1} - theta`` between groups (``betas`` signed by each link's side).
    """
    row[0] = _wrap(alpha + betas[0])
    good = abs(row[0]) <= lim
    first = 0
    for j in range(sizes.size):
        k = sizes[j]
        inner = -2.0 * betas[j] / (k - 1)
        for e in range(first + 1, first + k):
            row[e] = inner
        first += k
        if j + 1 < sizes.size:
            row[first] = betas[j] + betas[j + 1] - theta
            good = good and abs(row[first]) <= lim
    return good
