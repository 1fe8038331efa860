"""Peer methods for the same tasks as the ELM planner: IK solvers and policies."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from baselines.collision import CollisionChecker
from baselines.elm import as_target
from baselines.nullspace import repulsion
from baselines.policy import EnvSlot, JointTargetPolicy, Observation, PlanFollowingPolicy, RandomPolicy, path_rows
from hrm_gym.geometry import clearance, points_clearance
from hrm_gym.kinematics import as_joints, chain_points, jacobian
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import Joints, Obstacles, Points

__all__ = [
    "IKResult",
    "dls_ik",
    "fabrik",
    "DLSAvoidPolicy",
    "FabrikPolicy",
    "OMPLPolicy",
    "RandomPolicy",
    "POLICIES",
    "start_margin",
    "start_self_margin",
]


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
    x, y = as_target(target)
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


# --------------------------------------------------------------------------- FABRIK
def fabrik(
    target: ArrayLike,
    spec: ArmSpec,
    q0: ArrayLike | None = None,
    tol: float = 1e-6,
    max_iter: int = 200,
) -> IKResult:
    """FABRIK (forward and backward reaching IK) with the joint limits enforced.

    Each backward pass drags the chain from the target to the base, each forward pass
    from the base back out; in both passes every link's direction is clamped to
    ``+-joint_limit`` from its neighbour's, and the forward pass (which fixes the base)
    makes the result respect the limits exactly.

    Args:
        target: End-effector position ``(x, y)`` [m].
        spec: The arm.
        q0: Start configuration; default a slight curl.
        tol: Success when the end effector is this close to the target [m].
        max_iter: Number of backward-forward iterations allowed.
    """
    x, y = as_target(target)
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be an int >= 1, got {max_iter!r}")
    q = np.full(spec.n_links, 0.1) if q0 is None else as_joints(q0, spec, "q0")
    pts = chain_points(q, spec.link_length).copy()
    goal = np.array([x, y])
    l0, lim, n = spec.link_length, spec.joint_limit, spec.n_links
    err = math.inf
    for it in range(1, max_iter + 1):
        pts[-1] = goal
        for i in range(n - 1, -1, -1):
            d = pts[i] - pts[i + 1]
            ang = math.atan2(d[1], d[0])
            if i < n - 1:
                # Link i points from pts[i] to pts[i + 1]; keep it within the limit of link i + 1.
                nxt = pts[i + 2] - pts[i + 1]
                out = math.atan2(nxt[1], nxt[0])
                rel = (out - (ang + math.pi) + math.pi) % (2 * math.pi) - math.pi
                rel = min(max(rel, -lim), lim)
                ang = out - rel - math.pi
            pts[i] = pts[i + 1] + l0 * np.array([math.cos(ang), math.sin(ang)])
        pts[0] = 0.0
        heading = 0.0
        for i in range(n):
            d = pts[i + 1] - pts[i]
            ang = math.atan2(d[1], d[0])
            rel = (ang - heading + math.pi) % (2 * math.pi) - math.pi
            rel = min(max(rel, -lim), lim)
            heading += rel
            q[i] = rel
            pts[i + 1] = pts[i] + l0 * np.array([math.cos(heading), math.sin(heading)])
        err = float(np.linalg.norm(pts[-1] - goal))
        if err <= tol:
            return IKResult(q.copy(), True, "", it, err)
    return IKResult(q.copy(), False, f"did not converge in {max_iter} iterations (error {err:.3g} m)", max_iter, err)


# ------------------------------------------------------------------- the policies
class DLSAvoidPolicy(JointTargetPolicy):
    """A reactive controller: damped-least-squares IK with null-space obstacle avoidance.

    Each step: end-effector velocity towards the target, ``dq = J# v``, plus, projected
    into the Jacobian's null space, a repulsion of every link point that comes within
    ``influence`` of an obstacle (through that point's Jacobian) and a pull to the
    middle of the joint ranges. Very close to an obstacle the repulsion is applied
    unprojected too, so safety wins over the task.

    Args:
        env: The environment.
        gain: End-effector speed per metre of error [1/s].
        damping: DLS damping [m].
        influence: Distance within which obstacles repel [m].
        repulsion: Repulsion gain [rad/s].
    """

    name = "dls-avoid"

    def __init__(
        self, env: Any, gain: float = 2.0, damping: float = 0.05, influence: float = 0.06, repulsion: float = 1.5
    ) -> None:
        super().__init__(env)
        self.gain, self.damping, self.influence, self.repulsion = gain, damping, influence, repulsion

    def desired(self, slot: EnvSlot, ob: Observation) -> Joints:
        """One damped least-squares step towards the target, with the null-space push away from circles."""
        spec = self.c.spec
        q = ob.q
        pts = chain_points(q, spec.link_length)
        e = ob.target - pts[-1]
        v = self.gain * e
        speed = float(np.linalg.norm(v))
        vmax = 0.5 * spec.reach
        if speed > vmax:
            v *= vmax / speed
        jac = jacobian(q, spec)
        jjt = jac @ jac.T + self.damping**2 * np.eye(2)
        pinv = jac.T @ np.linalg.inv(jjt)
        dq = pinv @ v
        null = np.eye(spec.n_links) - pinv @ jac
        rep = repulsion(q, spec, ob.obstacles, self.influence, self.repulsion)
        centre = -0.2 * q / spec.joint_limit
        dq = dq + null @ (rep + centre)
        clr = float(points_clearance(pts, spec, ob.obstacles)) if ob.obstacles.shape[0] else math.inf
        if clr < 0.5 * self.influence:
            dq = dq + rep
        return q + dq * self.c.period


class FabrikPolicy(PlanFollowingPolicy):
    """FABRIK to the target, then a straight joint-space move: IK with no obstacle awareness."""

    name = "fabrik"

    def plan(self, q: Joints, target: Points, obstacles: Obstacles) -> tuple[Joints, bool]:
        """FABRIK's posture for the target, reached by a straight joint move (obstacles ignored)."""
        res = fabrik(target, self.c.spec, q0=q, tol=1e-5)
        return path_rows(q, res.q, self.c.max_delta), res.ok


class OMPLPolicy(PlanFollowingPolicy):
    """OMPL in joint space to a goal region of collision-free IK postures, with the project's collision checker.

    The goal region is up to ``goals`` collision-free postures that reach the target
    (the ELM planner's candidates, nearest the start first); the planner
    (``RRTConnect`` by default, any OMPL geometric planner by name) searches the joint
    box within the limits with :class:`~baselines.collision.CollisionChecker` as its
    validity checker; the path is simplified, cut into rows of at most ``max_delta``
    and every motion between rows checked like the ELM planner's. A start that is legal
    but inside ``margin`` of a circle is planned from with the margin it has (90 % of
    its clearance, at least a quarter link width), as the ELM expert does; where no
    posture of the target keeps that margin, the goals and every state keep the first of the
    expert's narrower margins that has goals (:func:`plan_margins`), and a target beside a
    circle that none has is aimed at within the success threshold (:func:`near_goals`). The
    times of the search and of the simplification are kept apart (``solve_times``,
    ``simplify_times``). Needs the ``ompl`` extra.

    Args:
        env: The environment.
        planner: Name of an ``ompl.geometric`` planner, e.g. ``"RRTConnect"``, ``"RRTstar"``, ``"PRM"``.
        time_limit: Planning time budget [s].
        margin: Clearance every valid state keeps [m].
        goals: Largest number of goal postures.
    """

    name = "ompl"

    def __init__(
        self, env: Any, planner: str = "RRTConnect", time_limit: float = 1.0, margin: float = 0.02, goals: int = 8
    ) -> None:
        super().__init__(env)
        try:
            from ompl import base as ob
            from ompl import geometric as og
            from ompl import util as ou
        except ImportError as exc:
            raise ImportError('OMPLPolicy needs the ompl package: pip install "hrm-gym[ompl]"') from exc
        if not hasattr(og, planner):
            raise ValueError(f"planner must name an ompl.geometric planner such as 'RRTConnect', got {planner!r}")
        ou.setLogLevel(ou.LOG_ERROR)
        self._ob, self._og = ob, og
        self.planner_name, self.time_limit, self.margin, self.goals = planner, time_limit, margin, goals
        self.name = f"ompl-{planner.lower()}"
        self.solve_times: list[float] = []
        self.simplify_times: list[float] = []

    def plan(self, q: Joints, target: Points, obstacles: Obstacles) -> tuple[Joints, bool]:
        """An OMPL joint-space plan to any of several collision-free ELM postures of the target.

        The goal postures, and the margin every state keeps, are those of the first of
        :func:`plan_margins` that has any; failing all, those of a point of :func:`near_goals`
        (a target beside a circle), as the ELM expert takes them.
        """
        spec = self.c.spec
        margins = plan_margins(q, spec, obstacles, self.margin)
        points = [target] + near_goals(target, spec, obstacles, self.margin, self.c.success_threshold)
        self_margin = start_self_margin(q, spec)
        for point in points:
            for margin in margins:
                elm_planner = self._elm_planner(obstacles, margin, self_margin)
                goals = self._goal_postures(elm_planner, q, point)
                if goals.shape[0]:
                    rows = self._solve(q, goals, elm_planner.checker)
                    return (q[None].copy(), False) if rows is None else (rows, True)
        return q[None].copy(), False

    def _elm_planner(self, obstacles: Obstacles, margin: float, self_margin: float) -> Any:
        """The ELM planner whose candidates are the goal postures and whose checker validates states."""
        from baselines.planner import ELMPlanner

        return ELMPlanner(
            self.c.spec, obstacles, margin=margin, max_joint_step=self.c.max_delta, self_margin=self_margin
        )

    def _goal_postures(self, planner: Any, q: Joints, target: Points) -> Joints:
        """Up to ``goals`` free postures reaching ``target``, nearest ``q`` first."""
        cand, _ = planner.candidates(target)
        if cand.shape[0] == 0:
            return cand
        cand = cand[np.argsort(np.sum((cand - q) ** 2, axis=1), kind="stable")]
        free = planner.checker.self_free(cand[: 4 * self.goals])
        return cand[: 4 * self.goals][free][: self.goals]

    def _solve(self, q_start: Joints, goals: Joints, checker: Any) -> Joints | None:
        ob, og, spec = self._ob, self._og, self.c.spec
        n = spec.n_links
        space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        bounds.setLow(-spec.joint_limit)
        bounds.setHigh(spec.joint_limit)
        space.setBounds(bounds)
        setup = og.SimpleSetup(space)

        def valid(state: Any) -> bool:
            qs = np.array([state[i] for i in range(n)])
            free, _ = checker.postures_free(qs[None])
            return bool(free[0])

        setup.setStateValidityChecker(valid)
        si = setup.getSpaceInformation()
        # Resolution as a fraction of the space's extent: about 0.01 rad per check.
        si.setStateValidityCheckingResolution(0.01 / (2 * spec.joint_limit * math.sqrt(n)))
        start = si.allocState()
        for i in range(n):
            start[i] = float(q_start[i])
        setup.setStartState(start)
        region = ob.GoalStates(si)
        for g in goals:
            state = si.allocState()
            for i in range(n):
                state[i] = float(g[i])
            region.addState(state)
        setup.setGoal(region)
        setup.setPlanner(getattr(og, self.planner_name)(si))
        t0 = time.perf_counter()
        solved = setup.solve(self.time_limit) and setup.haveExactSolutionPath()
        self.solve_times.append(time.perf_counter() - t0)
        if not solved:
            return None
        t0 = time.perf_counter()
        setup.simplifySolution(0.2)
        self.simplify_times.append(time.perf_counter() - t0)
        path = setup.getSolutionPath()
        keys = np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])
        rows = [keys[0]]
        for a, b in zip(keys[:-1], keys[1:]):
            seg = path_rows(a, b, self.c.max_delta)[1:]
            if not checker.motions_free(np.vstack((a, seg[:-1])), seg).all():
                return None
            rows.extend(seg)
        return np.array(rows)


def start_margin(q: Joints, spec: ArmSpec, obstacles: Obstacles, margin: float) -> float:
    """The margin to plan from ``q`` with: ``margin``, or 90 % of a closer start's clearance (at least ``w / 4``)."""
    if obstacles.shape[0] == 0:
        return margin
    c0 = float(clearance(q, spec, obstacles))
    return margin if c0 >= margin else max(0.25 * spec.link_width, 0.9 * c0)


#: Least margin of a plan where one with the policy's margin fails [m per 0.6 m of reach].
_FALLBACK_MARGIN = 0.005
#: Turns from the way straight out of the nearest circle of the points :func:`near_goals` gives [rad].
_NEAR_TURNS = (0.0, 0.7, -0.7)
#: Share of the reach within which those points must lie.
_NEAR_REACH = 0.999


def fallback_margin(spec: ArmSpec) -> float:
    """The narrowest margin a plan falls back on [m].

    Half a link width, so that a passed motion still keeps a quarter of it, and at least
    5 mm per 0.6 m of reach: a long arm's links follow their servo targets a few
    millimetres off in a bend, more than half its thin links' width.
    """
    return max(0.5 * spec.link_width, _FALLBACK_MARGIN * spec.reach / 0.6)


def plan_margins(q: Joints, spec: ArmSpec, obstacles: Obstacles, margin: float) -> list[float]:
    """The margins plans from ``q`` are tried with, widest first.

    The start's margin (:func:`start_margin`), then half of it again and again down to
    :func:`fallback_margin`, which comes last: a plan keeps the widest margin a way allows,
    since a long arm's links stray a few millimetres from a tight plan.
    """
    first, least = start_margin(q, spec, obstacles, margin), fallback_margin(spec)
    out, m = [first], 0.5 * first
    while m > least:
        out.append(m)
        m *= 0.5
    if least < first:
        out.append(least)
    return out


def near_goals(
    target: Points, spec: ArmSpec, obstacles: Obstacles, margin: float, success_threshold: float
) -> list[Points]:
    """Points half ``success_threshold`` from a target beside a circle, away from it and 40 degrees either side.

    A target is beside a circle when it lies nearer to it than ``margin`` and a link width:
    there the end link may have no room with the margin, and an episode succeeds within the
    threshold. Only points within the reach; none for a target beside no circle.
    """
    if obstacles.shape[0] == 0:
        return []
    target = np.asarray(target, dtype=np.float64)
    away = target[None] - obstacles[:, :2]
    gaps = np.hypot(away[:, 0], away[:, 1]) - obstacles[:, 2]
    k = int(np.argmin(gaps))
    if gaps[k] >= margin + spec.link_width:
        return []
    heading = math.atan2(away[k, 1], away[k, 0])
    step = 0.5 * success_threshold
    points = [target + step * np.array([math.cos(heading + a), math.sin(heading + a)]) for a in _NEAR_TURNS]
    return [p for p in points if float(np.hypot(*p)) < _NEAR_REACH * spec.reach]


#: Least self margin of a plan from a start curled tight [link widths]: a start nearer than that is refused.
_LEAST_SELF_MARGIN = 0.01


def start_self_margin(q: Joints, spec: ArmSpec) -> float:
    """The self margin to plan from ``q`` with: half a link width, or 90 % of a start's closer self clearance.

    A start drawn anywhere within the limits may curl two links nearer than half a link width
    without touching; planned from with the margin it has, the arm can still uncurl. Measured
    as the checker measures it, so that a start it keeps half a width is one the checker frees.
    """
    half = 0.5 * spec.link_width
    s0 = float(CollisionChecker(spec, None).self_clearance(q)[0])
    return half if s0 >= half else max(0.9 * s0, _LEAST_SELF_MARGIN * spec.link_width)


POLICIES: dict[str, type[JointTargetPolicy]] = {
    "dls-avoid": DLSAvoidPolicy,
    "fabrik": FabrikPolicy,
    "ompl": OMPLPolicy,
    "random": RandomPolicy,
}
