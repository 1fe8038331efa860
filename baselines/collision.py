"""The collision checker every planner here uses: postures and straight joint motions of one arm among circles.

    checker = CollisionChecker(spec, obstacles, margin=0.02)
    free, clearance = checker.postures_free(q)          # (C, n) postures
    ok = checker.motions_free(q_from, q_to)             # (P, n) pairs, straight in joint space

A posture is free when every link keeps ``margin`` from every circle and non-adjacent
links keep ``self_margin`` apart. A motion passes when it keeps at least
``margin - link_width / 4`` from every circle all along it and never touches itself
(see :mod:`hrm_gym.collide`), so a checked plan is contact-free in the geometry of
:mod:`hrm_gym.geometry`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from hrm_gym import checks
from hrm_gym.collide import certified_gaps, motions_pass, postures_clearance, postures_room, postures_within
from hrm_gym.geometry import as_obstacles, clearance
from hrm_gym.kinematics import as_joints
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import BoolArray, FloatArray, Joints, Obstacles

__all__ = ["CollisionChecker"]


class CollisionChecker:
    """Posture and motion queries for one arm among fixed circles.

    Args:
        spec: The arm.
        obstacles: ``(K, 3)`` circles ``(x, y, radius)`` [m], or ``None``.
        margin: Clearance every free posture keeps to every circle [m]; at least a
            quarter link width is always kept, so that a passed motion never touches.
        self_margin: Clearance between non-adjacent links [m], above 0; ``None`` for half a link
            width. Below half a link width, motions are sampled that much more finely, so that a
            passed motion still never lets two links touch (for starts curled that tight).
    """

    def __init__(
        self, spec: ArmSpec, obstacles: ArrayLike | None, margin: float = 0.01, self_margin: float | None = None
    ) -> None:
        self.spec = spec
        self.obstacles = as_obstacles(obstacles)
        self.margin = max(checks.number("margin", margin, low=0.0), 0.25 * spec.link_width)
        if self_margin is None:
            self.self_margin = 0.5 * spec.link_width
        else:
            self.self_margin = checks.number("self_margin", self_margin, low=0.0, low_open=True)

    def clearance(self, q: ArrayLike) -> FloatArray:
        """Smallest link-to-circle clearance of postures ``(..., n)`` [m]; ``inf`` without circles."""
        return clearance(q, self.spec, self.obstacles)

    def postures_free(self, q: ArrayLike) -> tuple[BoolArray, FloatArray]:
        """Whether each posture ``(C, n)`` is free, and its clearance to the circles ``(C,)`` [m]."""
        q2 = np.ascontiguousarray(np.atleast_2d(as_joints(q, self.spec)), dtype=np.float64)
        spec = self.spec
        obstacle, selfc = postures_clearance(q2, spec.link_length, spec.link_width, self.obstacles, self.self_margin)
        return (obstacle >= self.margin) & (selfc >= self.self_margin), obstacle

    def free(self, q: ArrayLike) -> BoolArray:
        """Whether each posture ``(C, n)`` is free: :meth:`postures_free` without the clearance, so settled sooner."""
        q2 = np.ascontiguousarray(np.atleast_2d(as_joints(q, self.spec)), dtype=np.float64)
        spec = self.spec
        return postures_within(q2, spec.link_length, spec.link_width, self.obstacles, self.margin, self.self_margin)

    def room(self, q: ArrayLike) -> FloatArray:
        """Obstacle clearance less ``margin`` of postures ``(C, n)`` [m]; ``-inf`` where links break ``self_margin``.

        Non-negative exactly where the posture is free; cheaper than :meth:`slack`, since the
        links' own clearance is only tested, not measured.
        """
        q2 = np.ascontiguousarray(np.atleast_2d(as_joints(q, self.spec)), dtype=np.float64)
        spec = self.spec
        return postures_room(q2, spec.link_length, spec.link_width, self.obstacles, self.margin, self.self_margin)

    def slack(self, q: ArrayLike) -> FloatArray:
        """How far each posture ``(C, n)`` lies inside the free set [m] (negative outside it).

        The smaller of its obstacle clearance less ``margin`` and its self clearance less
        ``self_margin``; the self term is exact up to ``3 * self_margin`` and held there
        beyond, so it has a slope near the margin and costs little far from it.
        """
        q2 = np.ascontiguousarray(np.atleast_2d(as_joints(q, self.spec)), dtype=np.float64)
        spec = self.spec
        cap = 4.0 * self.self_margin
        obstacle, selfc = postures_clearance(q2, spec.link_length, spec.link_width, self.obstacles, cap)
        return np.minimum(obstacle - self.margin, selfc - self.self_margin)

    def self_free(self, q: ArrayLike) -> BoolArray:
        """Whether non-adjacent links of each posture ``(C, n)`` keep ``self_margin`` apart."""
        return self.self_clearance(q) >= self.self_margin

    def self_clearance(self, q: ArrayLike) -> FloatArray:
        """Distance between the nearest non-adjacent links of postures ``(C, n)`` as the checks measure it [m].

        Exact below ``self_margin``, ``self_margin`` at or above it (the checks' own arithmetic,
        so that a margin taken from it agrees with them to the last bit).
        """
        q2 = np.ascontiguousarray(np.atleast_2d(as_joints(q, self.spec)), dtype=np.float64)
        spec = self.spec
        return postures_clearance(q2, spec.link_length, spec.link_width, np.zeros((0, 3)), self.self_margin)[1]

    def certified_gap(self, q_from: Joints, q_to: Joints) -> np.ndarray:
        """For straight joint motions ``(P, n)``: the most links ``G`` between two links that are sure to stay apart.

        Every pair with at most ``G`` links between keeps ``self_margin`` all along the
        motion: along it no joint turns further from zero than at one of its ends, so the
        links from ``i`` to ``j`` head within ``s / 2`` of one direction, ``s`` the sum of
        those largest turns, and if ``s < pi`` the ``g`` links between them hold them
        ``g l0 cos(s / 2)`` apart. ``n - 2`` means no pair needs measuring.
        """
        a = np.ascontiguousarray(np.atleast_2d(np.asarray(q_from, dtype=np.float64)))
        b = np.ascontiguousarray(np.atleast_2d(np.asarray(q_to, dtype=np.float64)))
        return certified_gaps(a, b, self.spec.link_length, self.self_margin + self.spec.link_width)

    def motions_free(self, q_from: ArrayLike, q_to: ArrayLike) -> BoolArray:
        """For pairs of postures ``(P, n)``: whether each straight joint motion between them passes.

        The start of each motion is not tested (check it with :meth:`postures_free`).
        """
        a = np.ascontiguousarray(np.atleast_2d(np.asarray(q_from, dtype=np.float64)))
        b = np.ascontiguousarray(np.atleast_2d(np.asarray(q_to, dtype=np.float64)))
        if a.shape != b.shape or a.shape[-1] != self.spec.n_links:
            raise ValueError(f"q_from and q_to must both be (P, {self.spec.n_links}), got {a.shape} and {b.shape}")
        if a.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        return motions_pass(a, b, *self.motion_params())

    def motion_params(self) -> tuple[float, float, Obstacles, float, float]:
        """The arguments of :func:`hrm_gym.collide.motions_pass` after the motions (link sizes, circles, margins)."""
        return self.spec.link_length, self.spec.link_width, self.obstacles, self.margin, self.self_margin
