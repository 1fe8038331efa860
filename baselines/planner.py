"""Collision-free planning with the equivalent-links method (paper Fig. 10, done in full).

:class:`ELMPlanner` searches the ELM posture (``beta``, the elbow sign and the group
size) for each end-effector waypoint, keeps every link at least ``margin`` from every
circle, prefers the posture nearest the previous one, and checks the joint motion
between consecutive configurations with :class:`~baselines.collision.CollisionChecker`
(conservative advancement: a passed motion keeps ``margin - link_width / 4`` from every
circle and never touches itself).

Its parts: the posture family (:mod:`baselines.postures`), the checker, the layered
posture graph through waypoints (:mod:`baselines.posture_graph`), and the end-effector
routes point-to-point planning tries (:mod:`baselines.routes`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from functools import partial

import numpy as np
from numpy.typing import ArrayLike

from baselines import elm, joint_search, routes
from baselines.collision import CollisionChecker
from baselines.nullspace import refine_posture
from baselines.posture_graph import PostureGraph
from baselines.postures import PostureFamily, default_groups, posture_family
from baselines.profiles import adjusted_postures
from hrm_gym import checks, paths
from hrm_gym.geometry import (
    as_obstacles,
    points_clearance,
)
from hrm_gym.kinematics import as_joints, chain_points, max_point_travel, within_limits
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import FloatArray, Joints, Points

__all__ = [
    "Plan",
    "ELMPlanner",
    "motion_substeps",
    "MIN_JOINT_STEP",
    "MIN_SPACING_FRACTION",
    "JOINT_SEARCH_SAMPLES",
    "joint_search_samples",
    "JOINT_GOAL_SEEDS",
]

#: Smallest ``max_joint_step`` [rad]: a full turn of a joint is then 6,000 rows at most.
MIN_JOINT_STEP = 1e-3
#: Smallest ``waypoint_spacing``, as a fraction of the reach.
MIN_SPACING_FRACTION = 1e-3
#: Samples the joint-space search draws at most before it gives up, up to 12 links; beyond, 12 / n
#: of it (a sample's checks grow with the links), and never fewer than 4,000.
JOINT_SEARCH_SAMPLES = 20_000
#: Postures drawn within the limits and refined onto the target, as goals of the joint-space search.
JOINT_GOAL_SEEDS = 16


@dataclass(frozen=True)
class Plan:
    """A joint trajectory and what it achieves.

    Attributes:
        q: Joint angles ``(T, n)`` [rad]; consecutive rows differ by at most the
            planner's ``max_joint_step`` in every joint. Empty ``(0, n)`` when nothing
            could be planned.
        ee: End-effector positions ``(T, 2)`` [m].
        ok: Whether the whole trajectory is collision-free and reaches the goal.
        reason: Empty when ``ok``; otherwise what failed.
        min_clearance: Smallest link-to-obstacle clearance over the rows [m].
        waypoint_rows: For a path plan, the row at which each waypoint is reached
            ``(N,)``, -1 for a waypoint left out; else ``None``.
    """

    q: Joints
    ee: Points
    ok: bool
    reason: str
    min_clearance: float
    waypoint_rows: np.ndarray | None = None


def joint_search_samples(n_links: int) -> int:
    """Samples the joint-space search of an arm of ``n_links`` draws at most (:data:`JOINT_SEARCH_SAMPLES`)."""
    return max(4_000, min(JOINT_SEARCH_SAMPLES, JOINT_SEARCH_SAMPLES * 12 // n_links))


def motion_substeps(dq: FloatArray, spec: ArmSpec, max_move: float) -> int:
    """Samples needed along a joint motion ``dq`` so no link point moves more than ``max_move`` between them.

    See :func:`~hrm_gym.kinematics.max_point_travel`.
    """
    return max(1, int(math.ceil(float(max_point_travel(dq, spec)) / max_move)))


class ELMPlanner:
    """Equivalent-links planner for one arm among fixed circular obstacles.

    Args:
        spec: The arm.
        obstacles: ``(K, 3)`` circles ``(x, y, radius)`` [m], or ``None``.
        margin: Smallest clearance kept between any link surface and any obstacle [m].
            At least a quarter link width is always kept, so that a passed motion,
            which keeps ``margin - link_width / 4``, never touches a circle.
        groups: Group sizes to search, in order of preference; default: 2 and 3 first,
            then every other divisor of ``n``. The first two, where they are 2 or 3, are
            searched together; the rest only where those give no free configuration.
        n_beta: Number of ``beta`` values searched per group, over its whole range.
        max_joint_step: Largest change of any joint between consecutive rows [rad].
        waypoint_spacing: Spacing of the end-effector waypoints along a route [m].
        coarse_spacing: Spacing ``plan_to`` tries first on each route, before
            ``waypoint_spacing`` [m]; ``None`` for three times ``waypoint_spacing``. Fewer
            waypoints make a plan faster (2-3x on the hard suite) and succeed as often where
            the route is open; the fine spacing is there for the routes that need it.
        route_clearance: Extra distance by which a route around circles passes outside
            them, beyond ``margin`` and half a link width [m].
        broad_phase: Test the equivalent links against circles inflated by the chord
            deviation first, and the real links only where that is inconclusive. Off by
            default: with numpy the extra pass costs more than the exact test it saves
            (see ``benchmarks/bench_planner.py``).
        max_skip: Consecutive route waypoints that ``plan_to`` may leave out where no
            free posture reaches them (see :meth:`plan_path`).
        sides: Side patterns per group size of the wider family (see
            :func:`~baselines.postures.side_patterns`): where the paper's postures, every
            real link bent to the same side of its equivalent link, give no plan or no
            configuration, ``plan_to`` and ``configure`` search again with each equivalent
            link bent to its own side. 1 searches the paper's postures only.
        bridges: Times one search through waypoints may go on from a posture refined onto
            a waypoint in the null space where it reaches no posture of the family there
            (see :mod:`baselines.posture_graph`); 0 never leaves the family.
        link_betas: Where no posture of the widest family reaching a point is free, search
            postures with a ``beta`` of their own per equivalent link (:meth:`adjusted`): as
            goals, and as bridges where a search through waypoints stops.
        joint_search: Where every route of ``plan_to`` fails, search joint space for a way
            to the free postures of the target (:func:`baselines.joint_search.connect`, a
            seeded RRT-Connect with this checker) before giving up. Off by default, so
            that a plan is the equivalent-links method's own; the expert turns it on.
        self_margin: Clearance kept between non-adjacent links [m], above 0; ``None`` for half
            a link width (see :class:`~baselines.collision.CollisionChecker`). A start curled
            tighter than that is planned from with less (see :func:`~baselines.peers.start_self_margin`).
    """

    def __init__(
        self,
        spec: ArmSpec,
        obstacles: ArrayLike | None = None,
        margin: float = 0.01,
        groups: tuple[int, ...] | None = None,
        n_beta: int = 17,
        max_joint_step: float = 0.05,
        waypoint_spacing: float = 0.02,
        coarse_spacing: float | None = None,
        route_clearance: float = 0.02,
        broad_phase: bool = False,
        max_skip: int = 10,
        sides: int = 8,
        bridges: int = 2,
        link_betas: bool = True,
        joint_search: bool = False,
        self_margin: float | None = None,
    ) -> None:
        elm.check_spec(spec)
        margin = checks.number("margin", margin, low=0.0)
        self.route_clearance = checks.number("route_clearance", route_clearance, low=0.0)
        # Bounded below so that a plan stays a few thousand rows at most.
        self.max_joint_step = checks.number("max_joint_step", max_joint_step, MIN_JOINT_STEP, math.pi)
        self.waypoint_spacing = checks.number(
            "waypoint_spacing", waypoint_spacing, MIN_SPACING_FRACTION * spec.reach, spec.reach
        )
        self.coarse_spacing = (
            3.0 * self.waypoint_spacing
            if coarse_spacing is None
            else checks.number("coarse_spacing", coarse_spacing, self.waypoint_spacing, spec.reach)
        )
        n_beta = checks.integer("n_beta", n_beta, 1, 10_000)
        self.max_skip = checks.integer("max_skip", max_skip, low=0)
        self.broad_phase = checks.flag("broad_phase", broad_phase)
        self.joint_search = checks.flag("joint_search", joint_search)
        self.link_betas = checks.flag("link_betas", link_betas)
        if groups is not None and len(groups) == 0:
            raise ValueError("groups must name at least one group size, or be None for the default")
        self.spec = spec
        self.obstacles = as_obstacles(obstacles)
        self.checker = CollisionChecker(spec, self.obstacles, margin, self_margin)
        self.margin, self.self_margin = self.checker.margin, self.checker.self_margin
        self._clearance_cap = 4.0 * self.margin
        self.groups = tuple(elm.check_group(spec, g) for g in (groups or default_groups(spec.n_links)))
        sides = checks.integer("sides", sides, 1, 64)
        bridges = checks.integer("bridges", bridges, 0, 16)
        self.family = posture_family(spec, self.groups, n_beta)
        self.graph = self._graph(self.family, bridges)
        self._narrow = (self.family, self.graph)
        self._adjusted: dict[tuple[float, float], Joints] = {}
        # How plan_path searches (see PostureGraph.search), whether one left changes unsearched, and
        # the lazy searches that left none out (a full search would find the same).
        self._lazy: bool | None = None
        self._left_out = False
        self._complete: dict[tuple[int, bytes, bytes | None, int], Plan] = {}
        self._wide: tuple[PostureFamily, PostureGraph] | None = None
        if sides > 1:
            wide = posture_family(spec, self.groups, n_beta, sides)
            self._wide = (wide, self._graph(wide, bridges))

    def _graph(self, family: PostureFamily, bridges: int) -> PostureGraph:
        """The search of a posture family with this planner's checks and refinement."""
        return PostureGraph(
            family, self.checker, self._no_config_reason, self._refined_onto, bridges, self._adjusted_onto
        )

    # ----------------------------------------------------------------- checks
    def _config_free(self, q: Joints) -> tuple[np.ndarray, FloatArray]:
        """Whether each configuration is free (see :meth:`CollisionChecker.postures_free`), and its clearance."""
        return self.checker.postures_free(q)

    def motion_free_batch(self, q_from: Joints, q_to: Joints) -> np.ndarray:
        """For pairs of rows ``(P, n)``: whether each straight joint motion passes.

        See :meth:`~baselines.collision.CollisionChecker.motions_free`.
        """
        return self.checker.motions_free(q_from, q_to)

    # ------------------------------------------------------------- candidates
    def candidates(self, target: ArrayLike) -> tuple[Joints, FloatArray]:
        """ELM configurations reaching ``target`` that keep ``margin`` to every obstacle.

        Searches ``beta`` over its whole range and both elbows for the first tier of
        group sizes (the paper's 2 and 3); only when none is free does it try the other
        group sizes, and when none of those is free, a ``beta`` of its own per equivalent link
        (:meth:`adjusted`, free of self-collision too). Self-collision is not otherwise tested
        here (see :meth:`select`).

        Returns:
            ``(q, clearance)`` with shapes ``(C, n)`` and ``(C,)``.
        """
        x, y = elm.as_target(target)
        for tier in self.family.tiers:
            sols = [(grid, grid.solve(x, y), dev) for grid, dev in tier]
            q = np.concatenate([sol.q[sol.ok] for _, sol, _ in sols])
            if q.shape[0] == 0:
                continue
            if self.obstacles.shape[0] == 0:
                return q, np.full(q.shape[0], np.inf)
            if self.broad_phase:
                # Chords first: where their bound already reaches the ranking cap, the exact
                # clearance could change neither the test nor the choice.
                clr = np.concatenate(
                    [self.family.chord_clearance_bound(sol, g.k, dev, self.obstacles) for g, sol, dev in sols]
                )
                unsure = clr < self._clearance_cap
                clr[unsure] = self.checker.clearance(q[unsure])
                free = clr >= self.margin
            else:
                clr = self.checker.clearance(q)
                free = clr >= self.margin
            if free.any():
                return q[free], clr[free]
        adjusted = self._adjusted_onto(np.array([x, y]))
        return adjusted, self.checker.clearance(adjusted)

    def _adjusted_onto(self, point: Points) -> Joints:
        """:meth:`adjusted` postures of ``point`` while the widest family is searched, else none."""
        if self.link_betas and self._widest():
            return self.adjusted(point)
        return np.zeros((0, self.spec.n_links))

    def _widest(self) -> bool:
        """Whether the family searched now is the widest (the wider one, where there is one)."""
        return self._wide is None or self.family is self._wide[0]

    def adjusted(self, target: Points) -> Joints:
        """Free postures reaching ``target`` with a ``beta`` of its own per equivalent link (``(A, n)``, maybe none).

        The search of :func:`~baselines.profiles.adjusted_postures` from the widest family's
        postures of the target, done once per target. The planner turns to it where no posture
        of the widest family reaching the target is free.
        """
        key = (float(target[0]), float(target[1]))
        if key not in self._adjusted:
            if len(self._adjusted) > 256:
                self._adjusted.clear()
            family = self._narrow[0] if self._wide is None else self._wide[0]
            self._adjusted[key] = adjusted_postures(target, family, self.checker)
        return self._adjusted[key]

    def select(self, q: Joints, clr: FloatArray, prev_q: Joints | None, batch: int = 8) -> np.ndarray:
        """Indices of candidates free of self-collision, best first (at most ``batch`` checked at a time).

        Best is nearest to ``prev_q``; without it, the most clearance (capped at four
        margins, so that ties go to the straighter posture).
        """
        if prev_q is not None:
            cost = np.sum((q - prev_q) ** 2, axis=1)
        else:
            cost = -np.minimum(clr, self._clearance_cap) + 1e-3 * np.sum(q * q, axis=1)
        order = np.argsort(cost, kind="stable")
        out: list[int] = []
        for lo in range(0, order.size, batch):
            idx = order[lo : lo + batch]
            free = self.checker.self_free(q[idx])
            out.extend(idx[free].tolist())
            if out:
                break
        return np.asarray(out, dtype=np.intp)

    def _plan(
        self, rows: list[Joints] | Joints, ok: bool, reason: str, waypoint_rows: np.ndarray | None = None
    ) -> Plan:
        q = np.array(rows, dtype=np.float64).reshape(-1, self.spec.n_links)
        pts = chain_points(q, self.spec.link_length)
        clr = points_clearance(pts, self.spec, self.obstacles)
        return Plan(
            q=q,
            ee=pts[:, -1, :].copy(),
            ok=ok,
            reason=reason,
            min_clearance=float(clr.min()) if clr.size else math.inf,
            waypoint_rows=waypoint_rows,
        )

    # ------------------------------------------------------------- public API
    def configure(self, target: ArrayLike, prev_q: ArrayLike | None = None) -> Plan:
        """A collision-free configuration reaching ``target``, nearest ``prev_q`` if given.

        Returns:
            A :class:`Plan` with one row, or no rows and ``ok=False`` with a reason.
        """
        prev = None if prev_q is None else as_joints(prev_q, self.spec, "prev_q")
        return self._or_wider(lambda: self._configure(target, prev))

    def _configure(self, target: ArrayLike, prev: Joints | None) -> Plan:
        """:meth:`configure` with the current family."""
        q, clr = self.candidates(target)
        best = self.select(q, clr, prev) if q.shape[0] else np.zeros(0, dtype=np.intp)
        if best.size == 0:
            return self._plan([], False, self._no_config_reason(target))
        return self._plan([q[best[0]]], True, "")

    def _or_wider(self, attempt: Callable[[], Plan]) -> Plan:
        """``attempt()``, and where it fails, ``attempt()`` again with the wider family if there is one."""
        plan = attempt()
        if plan.ok or self._wide is None:
            return plan
        self.family, self.graph = self._wide
        try:
            wide = attempt()
        finally:
            self.family, self.graph = self._narrow
        return wide if wide.ok else plan

    def _no_config_reason(self, target: ArrayLike) -> str:
        x, y = elm.as_target(target)
        if math.hypot(x, y) > self.spec.reach:
            return f"target ({x:.4g}, {y:.4g}) is beyond the arm's reach {self.spec.reach:.4g} m"
        mixed = [list(sizes) for sizes in elm.mixed_patterns(self.spec.n_links)] if self.family.mixed_grids else []
        groups = f"groups {list(self.groups)}" + (f" and mixed groups {mixed}" if mixed else "")
        return (
            f"no ELM configuration reaching ({x:.4g}, {y:.4g}) keeps margin {self.margin:.4g} m "
            f"within the joint limits ({groups})"
        )

    def _steps(self, keys: Joints) -> np.ndarray:
        """Rows from each key of ``keys`` ``(K, n)`` to the next: no joint moves more than ``max_joint_step`` a row."""
        moves = np.abs(np.diff(keys, axis=0)).max(axis=1, initial=0.0)
        return np.maximum(1, np.ceil(moves / self.max_joint_step - 1e-12).astype(np.intp))

    def _through(self, keys: Joints) -> Joints:
        """The rows through ``keys`` ``(K, n)``: the first key, then each motion to the next in :meth:`_steps` steps."""
        keys = np.asarray(keys, dtype=np.float64).reshape(-1, self.spec.n_links)
        if keys.shape[0] < 2:
            return keys.copy()
        counts = self._steps(keys)
        pair = np.repeat(np.arange(counts.size), counts)
        step = np.arange(pair.size) - np.repeat(np.cumsum(counts) - counts, counts) + 1
        t = (step / counts[pair])[:, None]
        return np.vstack((keys[:1], keys[pair] + t * (keys[pair + 1] - keys[pair])))

    def _start_reason(self, q0: Joints, clearance: float) -> str:
        """Why a start posture was refused: in collision, closer to a circle than the margin, or to itself."""
        if clearance < 0.0:
            return f"q_start is in collision (clearance {clearance:.4g} m)"
        if clearance >= self.margin and not self.checker.self_free(q0)[0]:
            return (
                f"q_start has two of its links closer than self_margin {self.checker.self_margin:.4g} m to each "
                f"other (its clearance to the circles is {clearance:.4g} m; plan with a smaller self_margin)"
            )
        return (
            f"q_start is inside the margin: {clearance:.4g} m from a circle, the planner keeps "
            f"{self.margin:.4g} m (plan with a smaller margin)"
        )

    def plan_path(
        self,
        points: ArrayLike,
        q_start: ArrayLike | None = None,
        max_skip: int = 0,
    ) -> Plan:
        """A joint trajectory whose end effector passes through the points of a path.

        The paper's loop (solve, test, change beta) picks one posture per waypoint and
        can walk into a dead end. Here every searched posture of every waypoint is a
        node: a posture is reached when the motion to it from the same posture at the
        previous waypoint is free (or from a neighbouring one, or, within a waypoint,
        from a neighbouring beta or the other elbow). The trajectory is traced back
        from the reached posture at the last waypoint with the least joint motion.

        Args:
            points: End-effector waypoints ``(N, 2)`` [m], e.g. from :mod:`hrm_gym.paths`.
            q_start: Where the arm starts; the first move from it is checked too.
            max_skip: Consecutive intermediate waypoints that may be left out where no
                free posture is reachable; the motion then goes on to the next one. The
                last waypoint is never skipped.

        Returns:
            A :class:`Plan`. Consecutive rows differ by at most ``max_joint_step``, and
            every motion between rows was checked for collision. A plan that fails
            (``ok=False``, with the reason) still holds the checked motion to the last
            waypoint it reached.
        """
        pts = paths.as_points(points, "points")
        if isinstance(max_skip, bool) or not isinstance(max_skip, int) or max_skip < 0:
            raise ValueError(f"max_skip must be an int >= 0, got {max_skip!r}")
        q0 = None if q_start is None else as_joints(q_start, self.spec, "q_start")
        if q0 is not None:
            free0, clr0 = self._config_free(q0[None])
            if not free0[0]:
                return self._plan([q0], False, self._start_reason(q0, float(clr0[0])))
        key = (id(self.graph), pts.tobytes(), None if q0 is None else q0.tobytes(), max_skip)
        if self._lazy is False and key in self._complete:
            return self._complete[key]
        found = self.graph.search(pts, q0, max_skip, lazy=self._lazy)
        plan = self._from_keyframes(found.keyframes, len(pts), found.ok, found.reason)
        self._left_out |= found.left_out
        if self._lazy and not found.left_out:
            self._complete[key] = plan
        return plan

    def _from_keyframes(self, keyframes: list[tuple[Joints, int]], n_points: int, ok: bool, reason: str) -> Plan:
        """The plan through the keyframes, interpolated row by row, with the row of each waypoint."""
        waypoint_rows = np.full(n_points, -1, dtype=np.intp)
        if not keyframes:
            return self._plan([], ok, reason, waypoint_rows)
        keys = np.array([posture for posture, _ in keyframes])
        ends = np.concatenate(([0], np.cumsum(self._steps(keys))))
        for end, (_, waypoint) in zip(ends, keyframes):
            if waypoint >= 0:
                waypoint_rows[waypoint] = end
        return self._plan(self._through(keys), ok, reason, waypoint_rows)

    def route(self, start: ArrayLike, goal: ArrayLike, clearance: float | None = None) -> Points | None:
        """Shortest end-effector route from ``start`` to ``goal`` around the inflated circles.

        Circles are inflated by ``margin + link_width / 2 + route_clearance`` (or by
        ``clearance``), but never so much that they swallow the start or the goal.
        """
        s, g = paths.as_points(start, "start")[0], paths.as_points(goal, "goal")[0]
        pad = self.margin + 0.5 * self.spec.link_width + self.route_clearance if clearance is None else clearance
        return routes.around_circles(s, g, self.obstacles, pad)

    def plan_to(self, q_start: ArrayLike, target: ArrayLike, shortcut: bool = True) -> Plan:
        """Point to point: from ``q_start`` until the end effector is on ``target``.

        Tries, in order, until one is free: the straight end-effector line when it
        clears the inflated circles, else the shortest line-arc-line route around them
        (circles inflated once, twice and four times as much), following each with a
        few waypoints allowed to be skipped; then a straight joint-space motion to a goal
        posture; then "retract, swing, extend" routes that pull the end effector in to
        half (then a third) of the reach, around the base either way, and out to the
        goal. Every motion is checked like any other. With ``shortcut``, the found
        trajectory is then shortened (see :meth:`shortcut`). Where no searched posture
        reaching the target is free, the family's postures and the arm's own are refined in
        the null space of the end effector (:meth:`refined_goals`) and reached by a checked
        joint motion from the end of the route or from the start; failing that, it fails at
        once, with the plan along the first route as far as that goes (``reason`` says which
        waypoint stopped it and why), unless ``joint_search`` finds a way in joint space.
        """
        q0, goal, refused = self._query(q_start, target)
        if refused is not None:
            return refused
        plan = self._searched(lambda: self._or_wider(lambda: self._plan_to(q0, goal)))
        if not plan.ok and self.joint_search:
            plan = self._joint_plan(q0, goal) or plan
        return self.shortcut(plan) if shortcut and plan.ok else plan

    def _searched(self, attempt: Callable[[], Plan]) -> Plan:
        """``attempt()`` with lazy searches through waypoints, and where it fails, with full ones.

        The lazy searches change posture within a waypoint only where needed (see
        :mod:`baselines.posture_graph`); where every one of the attempt's fails and one of them left
        such changes unsearched, the attempt is made again with searches that make them all (those
        that left none out are not made again), so that ``plan_to`` fails only where it fails with those.
        """
        self._lazy, self._left_out = True, False
        try:
            plan = attempt()
            if plan.ok or not self._left_out:
                return plan
            self._lazy = False
            full = attempt()
        finally:
            self._lazy, self._left_out = None, False
            self._complete.clear()
        return full if full.ok else plan

    def joint_plan(self, q_start: ArrayLike, target: ArrayLike) -> Plan:
        """A plan through joint space alone, from ``q_start`` until the end effector is on ``target``.

        What :meth:`plan_to` falls back on with ``joint_search`` where every end-effector route
        fails (see :meth:`_joint_plan`), shortcut; without routes first, its motion is often the
        shorter where the routes take the end effector the long way round. A failed plan says why.
        """
        q0, goal, refused = self._query(q_start, target)
        if refused is not None:
            return refused
        plan = self._joint_plan(q0, goal)
        if plan is None:
            return self._plan([q0], False, "no joint-space path to a free posture reaching the target was found")
        return self.shortcut(plan)

    def _joint_plan(self, q0: Joints, goal: Points, goals: int = 8) -> Plan | None:
        """A plan through joint space to one of ``goals`` free postures reaching ``goal``, nearest ``q0``, or ``None``.

        The goal postures are :meth:`joint_goals`; the search is :func:`~baselines.joint_search.connect`
        (at most :func:`joint_search_samples` samples), its path then shortened by
        :func:`~baselines.joint_search.shorten`, with a generator of fixed seed, so that the same
        query gives the same plan.
        """
        targets = self.joint_goals(q0, goal, goals)
        rng = np.random.default_rng(0)
        keys = joint_search.connect(self.checker, q0, targets, rng, samples=joint_search_samples(self.spec.n_links))
        if keys is None:
            return None
        keys = joint_search.shorten(self.checker, keys, rng)
        return self._plan(self._through(keys), True, "")

    def joint_goals(self, q0: Joints, goal: Points, goals: int = 8) -> Joints:
        """Goal postures of a joint-space search from ``q0`` to ``goal`` ``(G, n)``: up to ``goals`` of each kind.

        The family's free postures reaching ``goal`` (self-collision tested), nearest ``q0``
        first, then postures refined onto it (:meth:`refined_goals`) from ``q0`` and from
        :data:`JOINT_GOAL_SEEDS` postures drawn within the limits (a generator of fixed seed),
        nearest ``q0`` first: the family's postures of a point are few and alike, and where a
        circle shuts them all in, other arms of the arm's redundancy still reach it.
        """
        q, _ = self.candidates(goal)
        q = q[np.argsort(np.sum((q - q0) ** 2, axis=1), kind="stable")][: 4 * goals]
        family = q[self.checker.self_free(q)][:goals] if q.shape[0] else q
        lim, n = self.spec.joint_limit, self.spec.n_links
        seeds = np.vstack((q0[None], np.random.default_rng(0).uniform(-lim, lim, (JOINT_GOAL_SEEDS, n))))
        refined = self.refined_goals(goal, starts=seeds, seeds=0)
        refined = refined[np.argsort(np.sum((refined - q0) ** 2, axis=1), kind="stable")][:goals]
        return np.vstack((family.reshape(-1, n), refined.reshape(-1, n)))

    def _query(self, q_start: ArrayLike, target: ArrayLike) -> tuple[Joints, Points, Plan | None]:
        """A point-to-point query checked: the start, the target, and the failed plan that refuses it or ``None``."""
        q0 = as_joints(q_start, self.spec, "q_start")
        if q0.ndim != 1 or not within_limits(q0, self.spec):
            lim = self.spec.joint_limit
            raise ValueError(f"q_start must be one posture (n,) within the joint limits +-{lim:.4g} rad")
        goal = paths.as_points(target, "target")[0]
        return q0, goal, self._refusal(q0, goal)

    def _refusal(self, q0: Joints, goal: Points) -> Plan | None:
        """The failed plan of a start in collision or inside the margin, or of a target out of reach; else ``None``."""
        free, clr = self._config_free(q0[None])
        if not free[0]:
            return self._plan([q0], False, self._start_reason(q0, float(clr[0])))
        if math.hypot(*goal) > self.spec.reach:
            return self._plan(
                [q0], False, f"target ({goal[0]:.4g}, {goal[1]:.4g}) is beyond the arm's reach {self.spec.reach:g} m"
            )
        return None

    def shortcut(self, plan: Plan, candidates: int = 8) -> Plan:
        """Shorten a joint trajectory by straight joint moves that skip ahead where they are free.

        From each kept row, the farthest of ``candidates`` rows ahead (spread towards the
        end) that a checked straight motion reaches is kept next; the rows between are
        dropped and the kept ones interpolated again. The end effector then leaves the
        route between kept rows, so this is for point-to-point plans, not path following.
        """
        q = plan.q
        if q.shape[0] <= 2:
            return plan
        kept = [0]
        while kept[-1] < q.shape[0] - 1:
            i = kept[-1]
            ahead = np.unique(np.linspace(i + 1, q.shape[0] - 1, candidates).round().astype(int))
            free = self.motion_free_batch(np.broadcast_to(q[i], (ahead.size, q.shape[1])), q[ahead])
            kept.append(int(ahead[free].max()) if free.any() else i + 1)
        return self._plan(self._through(q[kept]), True, "")

    def _plan_to(self, q0: Joints, goal: Points) -> Plan:
        """:meth:`plan_to` of a free start and a target within reach with the current family, before shortcutting.

        The routes around the circles are followed with coarse waypoints first, each of them
        (with the direct motion after the first), and only then with fine ones: a wider route
        that is open costs less than the fine waypoints of a narrow one.
        """
        start = chain_points(q0, self.spec.link_length)[-1]
        base_pad = self.margin + 0.5 * self.spec.link_width + self.route_clearance
        if not self._reachable(goal):
            return self._plan_to_refined(q0, start, goal, base_pad)
        failed: dict[tuple[float, int], Plan] = {}
        direct: Plan | None = None
        for key, attempt in self._route_attempts(q0, start, goal, base_pad):
            plan = attempt()
            if plan is not None and plan.ok:
                return plan
            if key is None:
                direct = plan
            elif plan is not None:
                failed[key] = plan
        # Retract, swing, extend: the end effector pulls in towards the base, where the
        # arm is compact, turns around it on an arc and reaches out to the goal.
        for fraction in (0.5, 0.35):
            for long_way in (False, True):
                plan = self._follow(routes.polar_route(start, goal, fraction * self.spec.reach, long_way), q0)
                if plan.ok:
                    return plan
        firsts = [failed.get((spacing, 0)) for spacing in (self.waypoint_spacing, self.coarse_spacing)]
        return next(plan for plan in (*firsts, *failed.values(), direct) if plan is not None)

    def _route_attempts(
        self, q0: Joints, start: Points, goal: Points, pad: float
    ) -> Iterator[tuple[tuple[float, int] | None, Callable[[], Plan | None]]]:
        """The attempts of :meth:`_plan_to` along the routes, in order, each keyed by spacing and route.

        Every route with coarse waypoints, the direct motion to the goal (key ``None``) after the
        first (or alone where there is no route), then every route with fine waypoints.
        """
        tried: list[Points] = []
        for i, route in enumerate(self._routes(start, goal, pad)):
            tried.append(route)
            yield (self.coarse_spacing, i), partial(self._follow_at, route, q0, self.coarse_spacing)
            if i == 0:
                # One waypoint, checked before the wider routes: where it passes, it is the shorter motion.
                yield None, partial(self.plan_path, goal[None], q0)
        if not tried:
            yield None, partial(self.plan_path, goal[None], q0)
        for i, route in enumerate(tried if self.waypoint_spacing < self.coarse_spacing else []):
            yield (self.waypoint_spacing, i), partial(self._follow_at, route, q0, self.waypoint_spacing)

    def _routes(self, start: Points, goal: Points, pad: float) -> Iterator[Points]:
        """The distinct routes around the circles inflated by ``pad`` times 1, 2 and 4, each made when asked for."""
        made: list[Points] = []
        for scale in (1.0, 2.0, 4.0):
            route = self.route(start, goal, pad * scale)
            if route is not None and not any(r.shape == route.shape and np.allclose(r, route) for r in made):
                made.append(route)
                yield route

    def _plan_to_refined(self, q0: Joints, start: Points, goal: Points, pad: float) -> Plan:
        """Where no posture of the family reaching ``goal`` is free: refined postures.

        Along the route to just short of the goal as far as it goes (or from the start), then
        a checked straight joint motion to a free posture reaching the goal refined from
        there or from the family's (see :meth:`refined_goals`). Where none passes, the plan
        along the route as far as it goes, failed, with its reason (the waypoint that stopped
        it, or the goal, which no free posture of the family reaches).
        """
        route = self.route(start, goal, pad)
        points = paths.resample(route if route is not None else paths.line(start, goal), self.coarse_spacing)
        approach = self.plan_path(points[:-1], q_start=q0, max_skip=self.max_skip) if len(points) > 1 else None
        heads = [list(approach.q)] if approach is not None and approach.q.shape[0] > 1 else []
        from_family = np.vstack((self._adjusted_onto(goal), self.refined_goals(goal)))
        for head in [*heads, [q0]]:
            goals = np.vstack((self.refined_goals(goal, starts=head[-1][None], seeds=0), from_family))
            if goals.shape[0]:
                ok = self.motion_free_batch(np.broadcast_to(head[-1], goals.shape), goals)
                if ok.any():
                    q_goal = goals[int(np.argmax(ok))]
                    return self._plan(head + list(self._through(np.vstack((head[-1], q_goal)))[1:]), True, "")
        if approach is None:
            return self.plan_path(points, q_start=q0, max_skip=self.max_skip)
        reason = approach.reason or f"waypoint {len(points) - 1}: {self._no_config_reason(goal)}"
        rows = None if approach.waypoint_rows is None else np.append(approach.waypoint_rows, -1)
        return replace(approach, ok=False, reason=reason, waypoint_rows=rows)

    def refined_goals(self, goal: Points, starts: Joints | None = None, seeds: int = 4) -> Joints:
        """Free postures reaching ``goal``, refined from ``starts`` and the family's postures of it.

        Each seed (``starts`` first, then the ``seeds`` family postures of most clearance) is
        moved onto ``goal`` and away from the circles in the null space of the end effector
        (:func:`~baselines.nullspace.refine_posture`). A result counts where its end effector
        is within a millimetre per metre of reach of ``goal`` and it is free of circles and of
        itself. Returns ``(G, n)``, in the order of their seeds.
        """
        family = np.zeros((0, self.spec.n_links))
        if seeds > 0:
            q, ok = self.family.layer(float(goal[0]), float(goal[1]))
            if ok.any():
                family = q[ok][np.argsort(-self.checker.clearance(q[ok]), kind="stable")[:seeds]]
        pool = family if starts is None else np.vstack((np.atleast_2d(starts), family))
        influence = self.margin + 0.5 * self.spec.link_width + self.route_clearance
        refined = np.array([refine_posture(s, goal, self.spec, self.obstacles, influence) for s in pool])
        if refined.shape[0] == 0:
            return refined.reshape(0, self.spec.n_links)
        reach_error = np.hypot(*(chain_points(refined, self.spec.link_length)[:, -1] - goal).T)
        keep = reach_error <= 1e-3 * self.spec.reach
        if keep.any():
            keep[keep] = self.checker.free(refined[keep])
        return refined[keep]

    def _refined_onto(self, q: Joints, point: Points) -> Joints | None:
        """``q`` moved onto ``point`` and away from the circles in the null space (``None`` where it misses it)."""
        influence = self.margin + 0.5 * self.spec.link_width + self.route_clearance
        refined = refine_posture(q, point, self.spec, self.obstacles, influence)
        miss = float(np.hypot(*(chain_points(refined, self.spec.link_length)[-1] - point)))
        return refined if miss <= 1e-3 * self.spec.reach else None

    def _reachable(self, goal: Points) -> bool:
        """Whether any searched posture reaching ``goal`` is free of circles and of itself."""
        q, ok = self.family.layer(float(goal[0]), float(goal[1]))
        return bool(ok.any() and self.checker.free(q[ok]).any())

    def _follow(self, route: Points, q0: Joints) -> Plan:
        """``plan_path`` along a route with waypoints ``coarse_spacing`` apart, then ``waypoint_spacing`` apart.

        Either may leave out as much of the route as ``max_skip`` fine waypoints span.
        """
        fine = () if self.coarse_spacing <= self.waypoint_spacing else (self.waypoint_spacing,)
        for spacing in (self.coarse_spacing, *fine):
            plan = self._follow_at(route, q0, spacing)
            if plan is not None and plan.ok:
                break
        return plan or self._plan([q0], False, "the route leaves the arm's reach for longer than it may skip")

    def _follow_at(self, route: Points, q0: Joints, spacing: float) -> Plan | None:
        """``plan_path`` along a route with waypoints ``spacing`` apart, or ``None`` where it cannot pass.

        It may leave out as much of the route as ``max_skip`` fine waypoints span; a route with
        more waypoints in a row beyond the arm's reach than that is not searched.
        """
        skip = int(self.max_skip * self.waypoint_spacing / spacing)
        points = paths.resample(route, spacing)
        beyond = np.hypot(points[:, 0], points[:, 1]) > self.spec.reach
        if _longest_run(beyond) > skip:
            return None
        return self.plan_path(points, q_start=q0, max_skip=skip)


def _longest_run(flags: np.ndarray) -> int:
    """The most ``True`` entries of ``flags`` in a row."""
    best = run = 0
    for flag in flags.tolist():
        run = run + 1 if flag else 0
        best = max(best, run)
    return best
