"""The ELM expert: the equivalent-links planner acting in ``HRMAvoid`` from observations."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from baselines.peers import dls_ik, fallback_margin, near_goals, plan_margins, start_margin, start_self_margin
from baselines.planner import ELMPlanner, Plan
from baselines.policy import EnvSlot, Observation, PlanFollowingPolicy, path_lengths
from hrm_gym import checks
from hrm_gym.geometry import clearance
from hrm_gym.kinematics import forward
from hrm_gym.type_aliases import Joints, Obstacles, Points

__all__ = ["ELMExpert", "predict_path"]

#: Share of an episode's steps left that a plan may need before a plan the arm finishes sooner is looked for.
_IN_TIME = 0.5


class ELMExpert(PlanFollowingPolicy):
    """The expert and baseline policy: :class:`~baselines.planner.ELMPlanner` plans, the arm follows.

    For a target it plans with ``plan_to`` (with ``margin``; again with narrower
    :meth:`margins` down to :attr:`fallback_margin` if that fails, then to points within the
    success threshold of the target beside its nearest circle; a failed
    plan is followed as far as it goes, then planned again from there, and its reason
    kept in ``last_reason`` and ``failures``); for a moving
    target (``circle-track``) it solves the ELM posture for the next target point near
    the last one, one waypoint at a time (see :meth:`track`).

    Args:
        env: The environment (or vector env); its arm and control constants are read once.
        margin: Clearance the plans keep [m]; above the planner's minimum, as the
            simulated arm lags its plan a little.
        lag: Lookahead along the plan [rad]; ``None`` for full servo speed (see
            :class:`~baselines.policy.PlanFollowingPolicy`).
        replan_deviation: Joint distance from the plan that triggers a replan [rad].
        horizon: Steps of a moving target's predicted path planned through.
        finish_radius: Within this distance of the target [m] (the end effector of the
            servo targets' posture), head straight in joint space for the damped
            least-squares posture nearest that posture where that motion is free, instead
            of following the plan; 0 (the default) never. A labelling option: the
            action is then the same small correction from nearby states, where fresh
            plans of a redundant arm may each pick another posture.
        joint_search: Where every end-effector route fails, let the planner search joint
            space for a way to the target (``ELMPlanner``'s ``joint_search``) before it
            gives up, and where a plan needs more than half the steps the episode has left,
            take a plan through joint space that the arm finishes sooner
            (:meth:`~baselines.planner.ELMPlanner.joint_plan`) if there is one; ``False``
            for the equivalent-links method alone.
    """

    name = "elm"

    def __init__(
        self,
        env: Any,
        margin: float = 0.02,
        lag: float | None = None,
        replan_deviation: float = 0.4,
        horizon: int = 200,
        finish_radius: float = 0.0,
        joint_search: bool = True,
    ) -> None:
        super().__init__(env, lag=lag, replan_deviation=replan_deviation)
        self.margin, self.horizon = margin, horizon
        self.joint_search = checks.flag("joint_search", joint_search)
        self.finish_radius = checks.number("finish_radius", finish_radius, low=0.0)
        self._planners: dict[bytes, ELMPlanner] = {}
        #: Whether the last plan keeps less than ``margin`` because its start did (see :meth:`plan`).
        self._narrow = False
        #: The planner's reason for the last plan ("" when it reached the target).
        self.last_reason = ""

    def planner_for(
        self,
        obstacles: Obstacles,
        margin: float | None = None,
        self_margin: float | None = None,
        joint_search: bool | None = None,
    ) -> ELMPlanner:
        """The planner for a set of obstacles and margins (``None``: the expert's, half a link width), built once.

        ``joint_search`` ``None`` is the expert's own.
        """
        margin = self.margin if margin is None else margin
        self_margin = 0.5 * self.c.spec.link_width if self_margin is None else self_margin
        joint_search = self.joint_search if joint_search is None else joint_search
        key = np.round(obstacles, 9).tobytes() + np.float64(margin).tobytes() + np.float64(self_margin).tobytes()
        key += bytes([joint_search])
        if key not in self._planners:
            if len(self._planners) > 64:
                self._planners.clear()
            self._planners[key] = ELMPlanner(
                self.c.spec,
                obstacles,
                margin=margin,
                max_joint_step=self.c.max_delta,
                joint_search=joint_search,
                self_margin=self_margin,
            )
        return self._planners[key]

    @property
    def fallback_margin(self) -> float:
        """The margin of the last plan where one with ``margin`` fails [m]: :func:`~baselines.peers.fallback_margin`."""
        return fallback_margin(self.c.spec)

    def margins(self, q: Joints, obstacles: Obstacles) -> list[float]:
        """The margins plans from ``q`` are tried with, widest first (:func:`~baselines.peers.plan_margins`)."""
        return plan_margins(q, self.c.spec, obstacles, self.margin)

    def plan(self, q: Joints, target: Points, obstacles: Obstacles) -> tuple[Joints, bool]:
        """``plan_to`` with each of :meth:`margins` in turn until one reaches the target.

        A legal start closer to a circle than the margin, or curled with two links nearer
        than half a link width, is planned from with the margins it has (see
        :func:`~baselines.peers.start_margin` and :func:`~baselines.peers.start_self_margin`);
        once the arm following that plan keeps the whole margins, the rest is planned again
        with them (see :meth:`desired`), so that the narrow margins of the start do not hold
        all the way to the target. Where no margin gives a way to a target beside a circle,
        the plan goes to a point half the success threshold from it, away from the circle
        (:meth:`near_goals`), by the routes alone: the end link may have no room on the target
        itself, and the episode succeeds within the threshold.
        """
        self_margin, margins = start_self_margin(q, self.c.spec), self.margins(q, obstacles)
        plan, planner = self._plan_margins(q, target, obstacles, margins, self_margin, self.joint_search)
        goal = target
        if not plan.ok:
            for near in self.near_goals(target, obstacles):
                near_plan, near_planner = self._plan_margins(q, near, obstacles, margins, self_margin, False)
                if near_plan.ok:
                    plan, planner, goal = near_plan, near_planner, near
                    break
        self._narrow = self_margin < 0.5 * self.c.spec.link_width or planner.margin == margins[0] < self.margin
        if plan.ok and self.joint_search:
            plan = self._in_time(planner, q, goal, plan)
        self.last_reason = plan.reason
        if not plan.ok:
            self.failures.append(plan.reason)
        return plan.q, plan.ok

    def _plan_margins(
        self,
        q: Joints,
        target: Points,
        obstacles: Obstacles,
        margins: list[float],
        self_margin: float,
        joint_search: bool,
    ) -> tuple[Plan, ELMPlanner]:
        """The first plan of ``margins`` reaching ``target`` (else the one that goes furthest), and its planner."""
        best: tuple[Plan, ELMPlanner] | None = None
        for margin in margins:
            planner = self.planner_for(obstacles, margin, self_margin, joint_search)
            plan = planner.plan_to(q, target)
            if best is None or plan.ok or plan.q.shape[0] > best[0].q.shape[0]:
                best = (plan, planner)
            if plan.ok:
                break
        assert best is not None
        return best

    def near_goals(self, target: Points, obstacles: Obstacles) -> list[Points]:
        """Points within the success threshold of a target beside a circle (:func:`~baselines.peers.near_goals`)."""
        return near_goals(target, self.c.spec, obstacles, self.margin, self.c.success_threshold)

    def _in_time(self, planner: ELMPlanner, q: Joints, target: Points, plan: Plan) -> Plan:
        """``plan``, or where the arm may not finish it in the steps left, a joint-space plan it finishes sooner.

        A plan may not be finished in time where it needs more than :data:`_IN_TIME` of the
        steps left: the estimate (:meth:`steps_to_finish`) leaves out the arm's start.
        """
        needed = self.steps_to_finish(path_lengths(plan.q), 0.0)
        if self.steps_left is None or needed <= _IN_TIME * self.steps_left:
            return plan
        other = planner.joint_plan(q, target)
        return other if other.ok and self.steps_to_finish(path_lengths(other.q), 0.0) < needed else plan

    def desired(self, slot: EnvSlot, ob: Observation) -> Joints:
        """The plan's next posture, or within ``finish_radius`` of a fixed target the free finish."""
        fixed = slot.target is None or float(np.linalg.norm(ob.target - slot.target)) <= 1e-6
        if self.finish_radius > 0.0 and fixed and not slot.extra.get("tracking", False):
            q_finish = self.finish(ob)
            if q_finish is not None:
                slot.target, slot.plan = ob.target.copy(), None  # leaving the radius plans afresh
                return q_finish
        if slot.plan is not None and slot.extra.get("narrow", False) and self._has_margin(ob):
            slot.plan = None  # out of the start's narrow place: plan the rest with the whole margin
        if slot.plan is not None and slot.extra.get("late", False) and not slot.extra.get("replanned_late", False):
            slot.plan, slot.extra["replanned_late"] = None, True  # behind its plan: once, a way that may be sooner
        planned = len(self.planning_times)
        q_des = super().desired(slot, ob)
        if len(self.planning_times) > planned:
            slot.extra["narrow"] = self._narrow
        return q_des

    def _has_margin(self, ob: Observation) -> bool:
        """Whether the measured arm keeps the whole ``margin`` from the circles and half a link width from itself."""
        spec = self.c.spec
        if start_self_margin(ob.q, spec) < 0.5 * spec.link_width:
            return False
        return ob.obstacles.shape[0] == 0 or float(clearance(ob.q, spec, ob.obstacles)) >= self.margin

    def finish(self, ob: Observation) -> Joints | None:
        """The damped least-squares posture of the target nearest the commanded one, if the way there is free.

        The commanded posture is the servo targets' (the measured one in velocity control).
        ``None`` when the commanded posture's end effector is further than
        ``finish_radius`` from the target, the posture found misses it by more than a
        millimetre, or it or the straight joint motion to it from the commanded or the
        measured posture comes closer to a circle than the planner's margin.
        """
        spec = self.c.spec
        base = ob.q if ob.servo is None else ob.servo  # velocity control has no commanded posture
        if float(np.linalg.norm(forward(base, spec)[-1] - ob.target)) > self.finish_radius:
            return None
        res = dls_ik(ob.target, spec, q0=base, tol=1e-4, max_iter=40)
        if res.error > 1e-3:
            return None
        margin = start_margin(ob.q, spec, ob.obstacles, self.margin)
        checker = self.planner_for(ob.obstacles, margin, start_self_margin(ob.q, spec)).checker
        free, _ = checker.postures_free(res.q)
        starts = np.stack((base, np.clip(ob.q, -spec.joint_limit, spec.joint_limit)))
        if not free[0] or not checker.motions_free(starts, np.stack((res.q, res.q))).all():
            return None
        return res.q

    def track(self, slot: EnvSlot, ob: Observation, target: Points) -> Joints:
        """Joint angles for a target that moves every step (``circle-track``).

        The target's next ``horizon`` positions are predicted from its last three (a
        circle through them, or a line) and ``plan_path`` plans through them from the
        last commanded posture; the plan is followed while the target stays on the
        prediction (within 1 mm) and made again when it leaves it. Where planning fails,
        the nearest free posture of the next point is taken. In position control the
        command leads by the servo's lag (velocity feed-forward).
        """
        history = slot.extra.setdefault("history", [])
        history.append(ob.target.copy())
        del history[:-3]
        prev = slot.extra.get("last")
        queue = slot.extra.get("queue", [])
        expected = slot.extra.get("expected")
        if expected is not None and float(np.linalg.norm(expected - ob.target)) > 1e-3:
            queue = []  # the target left the predicted path
        if not queue:
            queue = self._plan_ahead(np.array(history), ob, prev)
        if queue:
            slot.extra["expected"], q_next = queue.pop(0)
        else:
            slot.extra["expected"] = None
            q_next = self._nearest_posture(ob, target, ob.q if prev is None else prev)
        slot.extra["queue"] = queue
        slot.extra["last"] = q_next
        if self.c.control == "position" and prev is not None:
            return q_next + (q_next - prev) / (self.c.servo_gain * self.c.period)
        return q_next

    def _plan_ahead(self, history: np.ndarray, ob: Observation, prev: Joints | None) -> list[tuple[Points, Joints]]:
        """(predicted target, posture) for each of the next ``horizon`` steps, or nothing."""
        points = predict_path(history, self.horizon)
        radius = np.hypot(points[:, 0], points[:, 1])
        points = points * np.minimum(1.0, (1 - 1e-9) * self.c.spec.reach / np.maximum(radius, 1e-12))[:, None]
        t0 = time.perf_counter()
        plan = self.planner_for(ob.obstacles).plan_path(points, q_start=ob.q if prev is None else prev, max_skip=2)
        self.planning_times.append(time.perf_counter() - t0)
        if not plan.ok or plan.waypoint_rows is None:
            return []
        out, last = [], None
        for point, r in zip(points, plan.waypoint_rows):
            last = plan.q[r] if r >= 0 else last
            if last is not None:
                out.append((point, last))
        return out

    def _nearest_posture(self, ob: Observation, target: Points, prev: Joints) -> Joints:
        radius = float(np.hypot(*target))
        if radius > self.c.spec.reach:
            target = target * (self.c.spec.reach / radius) * (1 - 1e-9)
        cfg = self.planner_for(ob.obstacles).configure(target, prev_q=prev)
        return cfg.q[0] if cfg.ok else prev


def predict_path(history: np.ndarray, steps: int) -> Points:
    """The next ``steps`` positions of a point moving on a circle (or a line) through its last three."""
    p = history[-1]
    if len(history) < 3:
        step = history[-1] - history[-2] if len(history) == 2 else np.zeros(2)
        return p + step * np.arange(1, steps + 1)[:, None]
    a, b, c = history[-3:]
    d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-12:
        return p + (c - b) * np.arange(1, steps + 1)[:, None]
    sa, sb, sc = a @ a, b @ b, c @ c
    centre = (
        np.array(
            [
                sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1]),
                sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0]),
            ]
        )
        / d
    )
    ang_b, ang_c = np.arctan2(*(b - centre)[::-1]), np.arctan2(*(c - centre)[::-1])
    turn = (ang_c - ang_b + np.pi) % (2 * np.pi) - np.pi
    ang = ang_c + turn * np.arange(1, steps + 1)
    return centre + np.linalg.norm(c - centre) * np.stack((np.cos(ang), np.sin(ang)), axis=1)
