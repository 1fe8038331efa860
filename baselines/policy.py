"""Policies over ``HRMAvoid`` observations, with SB3's ``predict`` protocol.

A :class:`JointTargetPolicy` decodes the observation (joint angles, target, obstacles),
asks its subclass for the joint angles the arm should have next, and turns them into an
action for either control mode. It keeps one small state per environment of a vector
env (reset by ``episode_start``), so SB3's ``evaluate_policy`` and the project's own
evaluation take it like any trained agent.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hrm_gym.geometry import clearance
from hrm_gym.kinematics import chain_points
from hrm_gym.layout import ObservationLayout
from hrm_gym.spec import ArmSpec
from hrm_gym.task import MAX_EPISODE_STEPS
from hrm_gym.type_aliases import FloatArray, Joints, Obstacles, Points

__all__ = ["EnvConstants", "Observation", "JointTargetPolicy", "RandomPolicy", "EnvSlot"]


@dataclass(frozen=True)
class EnvConstants:
    """What a policy needs to know of the environment beside the observation."""

    spec: ArmSpec
    max_obstacles: int
    control: str
    max_delta: float
    max_speed: float
    period: float
    servo_gain: float
    goal_env: bool
    layout: ObservationLayout
    episode_steps: int = MAX_EPISODE_STEPS  # the env's time limit (``HRMAvoidEnv.episode_limit``)
    success_threshold: float = 0.02  # the env's success radius when the policy was made [m]

    @classmethod
    def from_env(cls, env: Any) -> EnvConstants:
        """Read them from a Gymnasium env (wrapped or not) or an SB3 / Gymnasium vector env."""
        if hasattr(env, "get_attr") and not hasattr(env, "envs"):  # subprocess vector envs

            def get(name: str) -> Any:
                try:
                    return env.get_attr(name, indices=[0])[0]  # SB3's SubprocVecEnv
                except TypeError:
                    return env.get_attr(name)[0]  # Gymnasium's AsyncVectorEnv

        else:
            base = env.envs[0] if hasattr(env, "envs") else env  # SB3 DummyVecEnv or Gymnasium sync vector
            base = base.unwrapped if hasattr(base, "unwrapped") else base

            def get(name: str) -> Any:
                if not hasattr(base, name):
                    raise ValueError(f"env must be an HRMAvoid environment (missing {name!r})")
                return getattr(base, name)

        physics = get("physics")
        return cls(
            spec=get("spec_arm"),
            max_obstacles=get("max_obstacles"),
            control=get("control"),
            max_delta=get("max_delta"),
            max_speed=physics.max_speed,
            period=physics.control_period,
            servo_gain=physics.servo_gain,
            goal_env=type(get("observation_space")).__name__ == "Dict",
            layout=get("layout"),
            episode_steps=_time_limit(env) or get("episode_limit"),
            success_threshold=get("success_threshold"),
        )


def _time_limit(env: Any) -> int | None:
    """The ``max_episode_steps`` of the (first) env's ``TimeLimit``, where its spec says (``gym.make``'s envs)."""
    first = env.envs[0] if hasattr(env, "envs") else env
    spec = getattr(first, "spec", None)
    steps = getattr(spec, "max_episode_steps", None)
    return steps if isinstance(steps, int) else None


@dataclass
class Observation:
    """One decoded observation, in metres and radians."""

    q: Joints
    speeds: np.ndarray
    ee: Points
    target: Points
    obstacles: Obstacles
    servo: Joints | None = None  #: the servo targets (position control), else ``None``


def decode(obs: np.ndarray | dict[str, np.ndarray], c: EnvConstants) -> Observation:
    """Decode one (unbatched) observation of ``HRMAvoid-v0`` or ``HRMAvoidGoal-v0`` with the env's layout."""
    reach = c.spec.reach
    if isinstance(obs, dict):
        parts = c.layout.decode(np.asarray(obs["observation"], dtype=np.float64))
        target = np.asarray(obs["desired_goal"], dtype=np.float64) * reach
    else:
        parts = c.layout.decode(np.asarray(obs, dtype=np.float64))
        target = parts["target"] * reach
    q = np.arctan2(parts["sin_q"], parts["cos_q"])
    rows = parts["obstacles"].reshape(c.max_obstacles, 4)
    obstacles = rows[rows[:, 3] > 0.5, :3] * reach
    servo = parts["servo"] * c.spec.joint_limit if "servo" in parts else None
    return Observation(q, parts["speed"] * c.max_speed, parts["ee"] * reach, target, obstacles, servo)


@dataclass
class EnvSlot:
    """A policy's memory of one environment of a (vector) env, cleared at each episode start."""

    servo_target: Joints | None = None
    obstacles: Obstacles | None = None
    target: Points | None = None
    plan: Joints | None = None
    index: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


class JointTargetPolicy:
    """Base of the planner and controller policies: from desired joint angles to actions.

    Subclasses implement :meth:`desired`. Args:
        env: The environment (or vector env) the policy acts in.
    """

    name = "joint-target"

    def __init__(self, env: Any) -> None:
        self.c = EnvConstants.from_env(env)
        self.slots: list[EnvSlot] = []
        self.decision_times: list[float] = []
        self.planning_times: list[float] = []

    # -------------------------------------------------------------- protocol
    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Actions for one observation ``(D,)`` or a batch ``(B, D)`` (dicts of such for goal envs)."""
        del deterministic
        first = observation["observation"] if isinstance(observation, dict) else observation
        first = np.asarray(first)
        batched = first.ndim == 2
        count = first.shape[0] if batched else 1
        while len(self.slots) < count:
            self.slots.append(EnvSlot())
        starts = np.ones(count, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(count)
        actions = np.zeros((count, self.c.spec.n_links), dtype=np.float32)
        for i in range(count):
            obs_i = (
                {k: np.asarray(v)[i] for k, v in observation.items()}
                if batched and isinstance(observation, dict)
                else (np.asarray(observation)[i] if batched else observation)
            )
            ob = decode(obs_i, self.c)
            slot = self.slots[i]
            if (episode_start is not None and starts[i]) or slot.servo_target is None or self._new_scene(slot, ob):
                start = ob.servo if ob.servo is not None else ob.q
                self.slots[i] = slot = EnvSlot(servo_target=start.copy())
            if ob.servo is not None:
                slot.servo_target = ob.servo.copy()  # the truth, whoever acted last
            t0 = time.perf_counter()
            q_des = self.desired(slot, ob)
            actions[i] = self._to_action(slot, ob, q_des)
            self.decision_times.append(time.perf_counter() - t0)
        return (actions if batched else actions[0]), state

    def __call__(self, observation: Any, state: Any = None, episode_start: Any = None) -> tuple[np.ndarray, Any]:
        """The same as :meth:`predict` (SB3's ``evaluate_policy`` also takes a callable)."""
        return self.predict(observation, state, episode_start)

    def _new_scene(self, slot: EnvSlot, ob: Observation) -> bool:
        """Without ``episode_start``: a change of obstacles means a new episode."""
        return slot.obstacles is not None and (
            slot.obstacles.shape != ob.obstacles.shape or not np.allclose(slot.obstacles, ob.obstacles, atol=1e-6)
        )

    def _to_action(self, slot: EnvSlot, ob: Observation, q_des: Joints) -> np.ndarray:
        lim = self.c.spec.joint_limit
        q_des = np.clip(q_des, -lim, lim)
        if slot.servo_target is None:
            slot.servo_target = ob.q.copy()
        # Scaled as a whole, not clipped joint by joint, so that the command heads straight
        # (in joint space) for q_des and a planned path is followed, not cut across.
        if self.c.control == "position":
            a = _within_unit((q_des - slot.servo_target) / self.c.max_delta)
            slot.servo_target = np.clip(slot.servo_target + a * self.c.max_delta, -lim, lim)
        else:
            a = _within_unit((q_des - ob.q) / (self.c.period * self.c.max_speed))
        slot.obstacles = ob.obstacles
        return a.astype(np.float32)

    # ------------------------------------------------------------- subclass
    def desired(self, slot: EnvSlot, ob: Observation) -> Joints:
        """The joint angles the arm should head for now."""
        raise NotImplementedError


def _within_unit(a: np.ndarray) -> np.ndarray:
    """``a`` scaled down, if needed, so that no entry exceeds 1 in magnitude."""
    peak = float(np.abs(a).max()) if a.size else 0.0
    return a / peak if peak > 1.0 else a


#: Steps without progress along a plan after which a follower notes that the arm has stalled.
_STALL_STEPS = 15


class PlanFollowingPolicy(JointTargetPolicy):
    """A policy that plans a joint trajectory and follows it closely.

    It replans when there is no plan, the target moves, the arm falls more than
    ``replan_deviation`` behind the plan, or it has followed a plan that stopped short of
    the target (a planner's partial answer) to its end. It follows the path by pursuit: each step it
    finds the path posture nearest the measured arm (its joint points nearest theirs, on
    the rows and the straight segments between them, at or ahead of where it was) and
    heads for the posture ``lookahead`` further along the path; in position control the
    servo targets move along the path towards it, at most ``max_delta`` of path a step, so
    that they never cut across a bend (:meth:`_command_on_path`). The lookahead shrinks as
    the arm strays from the path, to nothing at ``max_deviation`` or at half the plan's
    own clearance from the circles if that is less, where the command pulls the arm back
    onto the path before it goes on: the arm then keeps the plan's clearance less that
    deviation, whatever lag the servos have. A target that moves every step
    (``circle-track``) is tracked with :meth:`track` instead.

    Args:
        env: The environment.
        lag: Lookahead along the path [rad of the largest joint change]; ``None`` for
            ``max_speed / servo_gain``, at which the position servo runs at full speed.
        replan_deviation: Joint distance from the path that triggers a replan [rad].
        max_deviation: Distance of a joint point from the planned path at which the
            lookahead falls to nothing [m]; ``None`` for 1 cm per 0.6 m of reach.
    """

    def __init__(
        self, env: Any, lag: float | None = None, replan_deviation: float = 0.4, max_deviation: float | None = None
    ) -> None:
        super().__init__(env)
        self.lag = self.c.max_speed / self.c.servo_gain if lag is None else lag
        self.replan_deviation = replan_deviation
        self.max_deviation = 0.01 * self.c.spec.reach / 0.6 if max_deviation is None else max_deviation
        self.deviations: list[float] = []
        #: Why plans did not bring the arm to the target: the planner's reasons, plans that
        #: stop short, plans that cannot be finished in the steps left, and stalls.
        self.failures: list[str] = []
        #: Control steps the episode has left while :meth:`plan` runs (``None`` outside a plan of a fixed target).
        self.steps_left: int | None = None

    def desired(self, slot: EnvSlot, ob: Observation) -> Joints:
        moving = slot.target is not None and float(np.linalg.norm(ob.target - slot.target)) > 1e-6
        if moving or slot.extra.get("tracking", False):
            slot.extra["tracking"] = True
            step = ob.target - slot.target if slot.target is not None else np.zeros(2)
            slot.target = ob.target.copy()
            return self.track(slot, ob, ob.target + step)
        slot.target = ob.target.copy()
        slot.extra["t"] = slot.extra.get("t", 0) + 1
        if (
            slot.plan is not None
            and np.abs(ob.q - self._at(slot.plan, slot.extra.get("s", 0.0))).max() > self.replan_deviation
        ):
            slot.plan = None
        if slot.plan is not None and self._finished_partial(slot):
            slot.plan = None  # a plan that stopped short of the target, followed to its end: plan again from here
        if slot.plan is None:
            t0 = time.perf_counter()
            # The measured arm may sit a fraction of a degree past a limit; plans start within them.
            lim = self.c.spec.joint_limit
            known = len(self.failures)
            self.steps_left = self.c.episode_steps - slot.extra["t"] + 1
            try:
                slot.plan, complete = self.plan(np.clip(ob.q, -lim, lim), ob.target, ob.obstacles)
            finally:
                self.steps_left = None
            self.planning_times.append(time.perf_counter() - t0)
            if not complete and len(self.failures) == known:
                self.failures.append(f"the {self.name} plan stops short of the target")
            slot.extra.update(s=0.0, late=False, progress=(slot.extra["t"], 0.0), command=None)
            slot.extra["complete"] = complete or slot.plan.shape[0] <= 1
            if slot.plan.shape[0] == 0:
                slot.plan = ob.q[None].copy()
            slot.extra["lengths"] = path_lengths(slot.plan)
            slot.extra["max_deviation"] = self._deviation_bound(slot.plan, ob.obstacles)
        s, deviation = self._nearest_on_path(slot.plan, ob.q, slot.extra.get("s", 0.0))
        self.deviations.append(deviation)
        slot.extra["s"] = s
        self._check_schedule(slot, deviation)
        slot.index = int(s)
        bound = slot.extra.get("max_deviation", self.max_deviation)
        ahead = self.lag * max(0.0, 1.0 - deviation / bound)
        goal = self._advance(slot.plan, s, ahead)
        if self.c.control != "position" or slot.servo_target is None:
            return self._at(slot.plan, goal)
        return self._at(slot.plan, self._command_on_path(slot, goal))

    def _command_on_path(self, slot: EnvSlot, goal: float) -> float:
        """The path position of the next servo command: from the last one towards ``goal``, along the path.

        At most ``max_delta`` of path (its largest joint change) a step either way, so that the
        servo targets, which move at most ``max_delta`` a step in every joint, land on the path
        and never cut across a bend of it: at 64 links a shortcut of a few hundredths of a
        radian in joint space is centimetres at the links. A new plan starts from the path
        position nearest the servo targets.
        """
        assert slot.plan is not None and slot.servo_target is not None
        command = slot.extra.get("command")
        if command is None:
            command = self._nearest_on_path(slot.plan, slot.servo_target, 0.0)[0]
        if goal >= command:
            command = min(goal, self._advance(slot.plan, command, self.c.max_delta))
        else:
            command = max(goal, self._retreat(slot.plan, command, self.c.max_delta))
        slot.extra["command"] = command
        return command

    def steps_to_finish(self, lengths: FloatArray, s: float) -> int:
        """Control steps the arm needs to follow a plan from path position ``s`` to its end and settle.

        ``lengths`` is the plan's :func:`path_lengths`. The servo targets move at most
        ``max_delta`` (in velocity control ``max_speed`` times the period) in the largest
        joint per step, and the simulation moves the arm as commanded (it cuts fast motions
        into finer physics steps instead of slowing them); the arm then trails by the
        servo's lag, ``lag`` of joint motion.
        """
        per_step = self.c.max_delta if self.c.control == "position" else self.c.max_speed * self.c.period
        left = float(lengths[-1] - np.interp(s, np.arange(lengths.size), lengths))
        return math.ceil(max(0.0, left) / per_step) + math.ceil(self.lag / per_step) + 2

    def _check_schedule(self, slot: EnvSlot, deviation: float) -> None:
        """Note, once per plan, a plan that cannot be finished in the steps left, or an arm that stalls on it."""
        if slot.plan is None or slot.extra.get("late", False):
            return
        t, s, rows = slot.extra["t"], slot.extra["s"], slot.plan.shape[0]
        left = self.c.episode_steps - t + 1
        needed = self.steps_to_finish(slot.extra["lengths"], s)
        if slot.extra.get("complete", True) and needed > left:
            self.failures.append(f"the plan of {rows} rows needs {needed} more steps at step {t}, {left} left")
            slot.extra["late"] = True
            return
        since, at = slot.extra.get("progress", (t, s))
        if s > at + 0.25:
            slot.extra["progress"] = (t, s)
        elif t - since >= _STALL_STEPS:
            where = "at the end" if s >= rows - 1.01 else f"at row {s:.1f}"
            self.failures.append(
                f"the arm stalled {where} of its plan of {rows} rows for {t - since} steps, "
                f"{1e3 * deviation:.1f} mm off it"
            )
            slot.extra["late"] = True

    def _deviation_bound(self, plan: Joints, obstacles: Obstacles) -> float:
        """``max_deviation``, or half the plan's smallest clearance from the circles where that is less."""
        if obstacles.shape[0] == 0 or plan.shape[0] == 0:
            return self.max_deviation
        clr = float(clearance(plan, self.c.spec, obstacles).min())
        return min(self.max_deviation, max(0.5 * clr, 1e-4))

    @staticmethod
    def _finished_partial(slot: EnvSlot) -> bool:
        """Whether the slot's plan stopped short of the target and the arm has followed it to its end."""
        assert slot.plan is not None
        return not slot.extra.get("complete", True) and slot.extra.get("s", 0.0) >= slot.plan.shape[0] - 1 - 1e-6

    @staticmethod
    def _at(plan: Joints, s: float) -> Joints:
        """The posture at path position ``s`` (row ``floor(s)``, a fraction on towards the next)."""
        k = min(int(s), plan.shape[0] - 1)
        if k >= plan.shape[0] - 1:
            return plan[-1]
        return plan[k] + (s - k) * (plan[k + 1] - plan[k])

    @staticmethod
    def _advance(plan: Joints, s: float, distance: float) -> float:
        """The path position ``distance`` further on than ``s``, the largest joint change counted."""
        while distance > 0.0 and s < plan.shape[0] - 1:
            k = int(s)
            length = float(np.abs(plan[k + 1] - plan[k]).max())
            left = (k + 1 - s) * length
            if length <= 0.0 or left > distance:
                return s + (distance / length if length > 0.0 else 1.0)
            distance -= left
            s = float(k + 1)
        return min(s, float(plan.shape[0] - 1))

    @staticmethod
    def _retreat(plan: Joints, s: float, distance: float) -> float:
        """The path position ``distance`` further back than ``s``, the largest joint change counted."""
        while distance > 0.0 and s > 0.0:
            k = math.ceil(s) - 1
            length = float(np.abs(plan[k + 1] - plan[k]).max())
            left = (s - k) * length
            if length <= 0.0 or left > distance:
                return s - (distance / length if length > 0.0 else 1.0)
            distance -= left
            s = float(k)
        return max(s, 0.0)

    def _nearest_on_path(self, plan: Joints, q: Joints, s: float, window: int = 6) -> tuple[float, float]:
        """The path position at or after ``s`` (within ``window`` rows) nearest ``q``, and the distance.

        Distance: the largest distance of a joint point of ``q`` from the same joint
        point of that posture [m]; on each segment the posture nearest in joint space is taken.
        """
        lo = int(s)
        hi = min(plan.shape[0] - 1, lo + window)
        if hi == lo:
            positions = np.array([float(lo)])
        else:
            a, b = plan[lo:hi], plan[lo + 1 : hi + 1]
            d = b - a
            t = np.clip(np.einsum("ij,ij->i", q - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
            positions = np.arange(lo, hi) + t
            positions[0] = max(positions[0], s)
        postures = np.array([self._at(plan, p) for p in positions])
        pts = chain_points(postures, self.c.spec.link_length)
        here = chain_points(q, self.c.spec.link_length)
        dev = np.sqrt(((pts - here) ** 2).sum(-1)).max(axis=-1)
        best = int(np.argmin(dev))
        return float(positions[best]), float(dev[best])

    def plan(self, q: Joints, target: Points, obstacles: Obstacles) -> tuple[Joints, bool]:
        """A joint trajectory ``(T, n)`` from ``q`` to the target, and whether it is complete."""
        raise NotImplementedError

    def track(self, slot: EnvSlot, ob: Observation, target: Points) -> Joints:
        """Joint angles for a moving target; default: plan to it and take the last row."""
        lim = self.c.spec.joint_limit
        rows, _ = self.plan(np.clip(ob.q, -lim, lim), target, ob.obstacles)
        return rows[-1] if rows.shape[0] else ob.q


class RandomPolicy(JointTargetPolicy):
    """Uniform random actions: the floor of every table.

    Args:
        env: The environment.
        seed: Seed of its generator.
    """

    name = "random"

    def __init__(self, env: Any, seed: int = 0) -> None:
        super().__init__(env)
        self.rng = np.random.default_rng(seed)

    def reseed(self, seed: int) -> None:
        """Restart the generator, so that an episode's actions do not depend on the episodes before it."""
        self.rng = np.random.default_rng(seed)

    def desired(self, slot: EnvSlot, ob: Observation) -> Joints:
        """A random step of the servo targets (or of the joints, in velocity control)."""
        n = self.c.spec.n_links
        if self.c.control == "position" and slot.servo_target is not None:
            return slot.servo_target + self.rng.uniform(-1, 1, n) * self.c.max_delta
        return ob.q + self.rng.uniform(-1, 1, n) * self.c.max_speed * self.c.period


def path_lengths(plan: Joints) -> FloatArray:
    """Path length ``(T,)`` of ``plan`` ``(T, n)`` up to each row, a segment counted by its largest joint change."""
    return np.concatenate(([0.0], np.cumsum(np.abs(np.diff(plan, axis=0)).max(axis=1, initial=0.0))))


def path_rows(q_from: Joints, q_to: Joints, step: float) -> Joints:
    """Straight joint-space rows from ``q_from`` to ``q_to``, at most ``step`` apart in any joint."""
    count = max(1, int(math.ceil(np.abs(q_to - q_from).max() / step)))
    t = np.linspace(0.0, 1.0, count + 1)[:, None]
    return q_from + t * (q_to - q_from)
