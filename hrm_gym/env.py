"""``HRMAvoid-v0`` and ``HRMAvoidGoal-v0``: a planar snake arm among circles, in pymunk."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit
from numpy.typing import ArrayLike

from hrm_gym import checks
from hrm_gym.geometry import (
    as_obstacles,
    clearance_gradient,
    closest_free_reach,
    in_collision,
    nearest_obstacles,
    points_clearance,
)
from hrm_gym.kinematics import as_joints, chain_points, closest_reach
from hrm_gym.layout import APPROACH_SCALE, SPEED_BOUND, ObservationLayout
from hrm_gym.observe import observe_into
from hrm_gym.physics import ArmSim, PhysicsConfig
from hrm_gym.reward import REWARD_TERMS, RewardConfig, collision_cost, mean_squares, reward_terms, step_terms
from hrm_gym.scenarios import HARD_FAMILIES, SCENARIOS, Scene, make_scene
from hrm_gym.spec import ArmSpec
from hrm_gym.task import MAX_EPISODE_STEPS, TaskConfig

__all__ = ["HRMAvoidEnv", "HRMAvoidGoalEnv", "N_LINKS_RANGE", "step_ends", "unwrap"]

#: Arm sizes the environment accepts.
N_LINKS_RANGE = (2, 64)
_OPTION_KEYS = ("scenario", "obstacles", "target", "q0")
#: The info key of each reward term.
_INFO_TERMS = {k: f"reward_{k}" for k in REWARD_TERMS}


class HRMAvoidEnv(gym.Env):
    """A planar hyper-redundant arm must bring its end effector to a target among circles.

    ## Description
    An arm of ``n_links`` equal links (six of 0.1 m by default) is fixed at the origin of
    a horizontal plane, each joint within ``+-joint_limit`` (85 deg). It is simulated by
    pymunk: the links are rigid bodies joined by pivots with rotary limits, non-adjacent
    links collide with each other, every link collides with the static circular
    obstacles. At the end of every control step the links are put back on a chain of
    closed pivots within the joint limits, so that what is observed keeps the limits
    exactly (see :class:`~hrm_gym.physics.ArmSim`). The task is the one the
    equivalent-links method of Wang et al. solves: reach the target (or follow a moving
    one) without touching an obstacle.

    ## Action Space
    ``Box(-1, 1, (n_links,), float32)``. With ``control="position"`` (default), the
    change of each joint's servo target in this step, as a fraction of ``max_delta``
    [rad]; the servo (a motor of finite torque) tracks the targets, as the paper's Webots
    model does with per-motor position commands. With ``control="velocity"``, each
    joint's speed as a fraction of ``max_speed`` [rad/s]. Finite values outside
    ``[-1, 1]`` are clipped.

    ## Observation Space
    ``Box`` of ``float32`` described by :attr:`layout` (an
    :class:`~hrm_gym.layout.ObservationLayout`; ``layout.observation_structure`` gives
    the size of each block). Positions are divided by the reach ``R = n_links *
    link_length``; with ``n`` joints and ``K = max_obstacles``, in position control:

    | Num | Name | Observation | Min | Max |
    |-----|------|-------------|-----|-----|
    | 0 .. n-1 | sin_q | sin of joint angle i | -1 | 1 |
    | n .. 2n-1 | cos_q | cos of joint angle i | -1 | 1 |
    | 2n .. 3n-1 | speed | joint speed i / ``max_speed`` (clipped) | -2 | 2 |
    | 3n .. 4n-1 | servo | servo target i / ``joint_limit`` | -1 | 1 |
    | 4n, 4n+1 | ee | end effector x, y / R | -1 | 1 |
    | 4n+2, 4n+3 | target | target x, y / R | -1 | 1 |
    | 4n+4, 4n+5 | delta | (target - end effector) x, y / R | -2 | 2 |
    | 4n+6+4j .. +3 | obstacles | circle j: x / R, y / R, radius / R, 1 (0: padding) | -2, -2, 0, 0 | 2, 2, 1, 1 |

    With ``control="velocity"`` the ``servo`` block is absent (the action sets the
    speeds directly, so the observation is Markov without it) and the later blocks move
    up by ``n``. Obstacles are listed in the scene's order; absent slots are zeros.

    With ``observe_links=True`` three blocks follow the obstacles, computed from the
    blocks above (so they add no information, only geometry a network need not learn):
    ``joints`` (``2 (n - 1)``: joints 1 .. n-1, x, y / R), ``link_clearance`` (``n``:
    each link's surface distance to its nearest circle / R, clipped to ``[-1, 1]``, 1
    with no circle) and ``link_direction`` (``2 n``: the unit vector from each link's
    nearest point towards that circle's centre, zeros with no circle).

    With ``observe_command=True`` (position control; ``HRMAvoidGoal-v0`` too) a block
    ``command_ee`` (``2``) follows: the end effector of the servo targets' posture / R.
    The links lag their servo targets (about 0.14 rad a joint after a few steps at full speed), so the
    end effector goes on moving after the commands stop; this is where it is going.

    With ``observe_approach=True`` (not in ``HRMAvoidGoal-v0``) two blocks come last,
    also functions of the blocks above: ``approach`` (``2``: ``g / (|g| + s)`` for ``g``
    = target - end effector [m], ``s`` = 5 success thresholds, 10 cm by default, so that
    the last centimetres are resolved) and, in position control, ``command`` (``2``: the
    same from the end effector of the servo targets' posture, where the servos are
    taking it).

    With ``observe_clearance=True`` (``HRMAvoidGoal-v0`` too) two blocks come last:
    ``circle_clearance`` (``1``: the surface distance of the arm's nearest link and circle / R,
    clipped to ``[-1, 1]``, 1 with no circle) and ``clearance_gradient`` (``n``: its derivative
    by each joint angle / R, the joint-space direction away from that circle; zeros with none).

    ## Rewards
    The sum of the named terms of :mod:`hrm_gym.reward`, each weighted by its argument
    and reported in ``info`` as ``reward_<name>``:

    - ``progress = w_progress * (d_prev - d) / R`` (``d`` the end effector's distance to
      the target): potential-based shaping, so it guides without changing which policy
      is best; left out with ``reward_type="sparse"``.
    - ``success = w_success`` on the step that reaches ``success_threshold``, and
      ``-w_success`` on a step that leaves it again.
    - ``time = -w_time`` on every step that ends outside the threshold.
    - ``control = -w_control * mean(action^2)``.
    - ``collision = -w_collision`` on a step with contact, plus the time cost of the
      steps left when the contact ends the episode (the default), so that a crash never
      saves step costs.

    Contact never pays: the progress and success terms sum over an episode to a value
    fixed by its first and last states, so a contact can only save step costs, at most
    ``150 * (w_time + w_control) = 3`` in an episode, plus ``2 w_progress + w_success =
    15`` for one step's change of the potentials; ``w_collision = 25`` is above both
    (:func:`hrm_gym.reward.collision_bound`). A policy that holds still earns
    ``-w_time`` a step; one that reaches the target earns about ``5 d_0 / R + 5`` less
    its step costs.

    ## Starting State
    The scene's start posture at rest. ``scenario`` picks the scene: ``random`` (0..5
    circles, or ``n_obstacles``; start and target collision-free and reachable by
    construction), ``paper-single``, ``paper-multi``, ``circle-track`` (the target moves
    along a circle, one point per step), ``narrow``, and the hard families ``clutter``,
    ``gap``, ``wrap``, ``behind``, ``curled``, ``dense`` (up to ``max_obstacles`` circles; every scene carries a
    certified collision-free witness motion, see :func:`hrm_gym.scenarios.hard_scene`).
    ``reset(options=...)`` takes
    ``"scenario"``, or a scene of your own: ``"obstacles"`` ``(K, 3)``, ``"target"``
    ``(2,)``, ``"q0"`` ``(n,)`` (any of them; the rest comes from the scenario). A custom
    target must lie outside every circle and within ``success_threshold`` of a posture
    that keeps the joint limits; obstacles within ``2 R`` of the base, radii up to ``R``.

    ## Episode End
    Termination: the end effector is within ``success_threshold`` of the target while
    ``terminate_on_success`` (default; not in ``circle-track``, which tracks to the end),
    or a contact while ``terminate_on_collision`` (default; with ``False`` pymunk stops
    the link at the obstacle and every step of contact is charged while the episode goes
    on, under which PPO learned to keep still: see the README). Truncation: the time limit of the
    registration, 150 steps (7.5 s at the default 20 Hz control rate; the expert's
    longest episode of the default suite is 126 steps), or ``gym.make(...,
    max_episode_steps=N)``.

    ## Info
    ``is_success``, ``collision``, ``cost`` (1.0 on a step with contact, else 0.0, as
    safety-gymnasium), ``clearance`` (smallest link-to-obstacle distance [m], ``inf``
    without obstacles), ``distance`` [m], ``contacts`` (steps with contact so far in the
    episode, for ``Monitor(info_keywords=("is_success", "contacts"))``), ``reward_<term>``.
    ``collision`` is any contact pymunk reports during the step (a link with an obstacle
    or with a non-adjacent link), or a link overlapping an obstacle at its end.

    ## Arguments
    ``gym.make("HRMAvoid-v0", n_links=6, link_length=0.1, joint_limit=radians(85),
    link_width=0.02, scenario="random", n_obstacles=None, max_obstacles=5,
    control="position", max_delta=0.05, reward_type="dense", w_progress=5.0,
    w_success=5.0, w_time=0.01, w_control=0.01, w_collision=25.0,
    success_threshold=0.02, terminate_on_collision=True, terminate_on_success=True,
    observe_links=False, observe_approach=False, observe_command=False, observe_clearance=False, dt=None,
    substeps=None, max_torque=None,
    servo_gain=5.0, servo_integral=None, max_speed=1.0, link_mass=None, gravity=0.0,
    render_mode=None)``. Lengths in metres, angles in radians, times in seconds;
    ``gravity`` acts along -y (a vertical plane);
    ``max_torque``, ``link_mass``, ``dt`` and ``substeps`` of ``None`` scale with the arm
    (:meth:`~hrm_gym.physics.PhysicsConfig.for_arm`: 10 substeps of 5 ms for the default
    arm, more and shorter ones for long thin arms, always a 50 ms control step; a fast
    motion is cut into more physics steps still); ``success_threshold`` is at most half
    the reach; a contact that ends the episode is charged the time cost of the
    steps its episode had left (of :attr:`episode_limit`: 150, or the ``max_episode_steps``
    of the vector env; with ``gym.make(..., max_episode_steps=N)`` wrap the env in
    :class:`EpisodeLimit` to charge against ``N``);
    ``servo_integral=None`` gives the position servo integral action under gravity only
    (see :class:`~hrm_gym.physics.PhysicsConfig`; its integral is state the observation does
    not show). :attr:`task` and :attr:`physics` hold them as frozen dataclasses.

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        n_links: int = 6,
        link_length: float = 0.1,
        joint_limit: float = math.radians(85.0),
        link_width: float = 0.02,
        scenario: str = "random",
        n_obstacles: int | None = None,
        max_obstacles: int = 5,
        control: str = "position",
        max_delta: float = 0.05,
        reward_type: str = "dense",
        w_progress: float = 5.0,
        w_success: float = 5.0,
        w_time: float = 0.01,
        w_control: float = 0.01,
        w_collision: float = 25.0,
        success_threshold: float = 0.02,
        terminate_on_collision: bool = True,
        terminate_on_success: bool = True,
        observe_links: bool = False,
        observe_approach: bool = False,
        observe_command: bool = False,
        observe_clearance: bool = False,
        dt: float | None = None,
        substeps: int | None = None,
        max_torque: float | None = None,
        servo_gain: float = 5.0,
        servo_integral: float | None = None,
        max_speed: float = 1.0,
        link_mass: float | None = None,
        gravity: float = 0.0,
        render_mode: str | None = None,
    ) -> None:
        lo, hi = N_LINKS_RANGE
        self.spec_arm = ArmSpec(checks.integer("n_links", n_links, lo, hi), link_length, joint_limit, link_width)
        if render_mode is not None:
            checks.choice("render_mode", render_mode, self.metadata["render_modes"])
        success_threshold = self._check_threshold(success_threshold)
        reward = RewardConfig(reward_type, w_progress, w_success, w_time, w_control, w_collision, success_threshold)
        self.task = TaskConfig(
            scenario,
            n_obstacles,
            max_obstacles,
            control,
            max_delta,
            terminate_on_collision,
            terminate_on_success,
            reward,
            observe_links,
            observe_approach,
            observe_command,
            observe_clearance,
        )
        self.physics = PhysicsConfig.for_arm(
            self.spec_arm,
            dt=dt,
            substeps=substeps,
            link_mass=link_mass,
            max_torque=max_torque,
            servo_gain=servo_gain,
            servo_integral=servo_integral,
            max_speed=max_speed,
            gravity=gravity,
        )
        self._check_scene_sampler()
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.physics.control_period}
        self.layout = ObservationLayout(
            self.spec_arm.n_links,
            self.max_obstacles,
            servo=self.control == "position",
            links=observe_links,
            approach=self.task.observe_approach,
            command=self.task.observe_command,
            clearance=self.task.observe_clearance,
        )
        #: The approach blocks' scale [m], fixed at construction (a threshold curriculum leaves it).
        self.approach_scale = APPROACH_SCALE * self.task.reward.success_threshold
        self.action_space = spaces.Box(-1.0, 1.0, (self.spec_arm.n_links,), dtype=np.float32)
        self.observation_space: spaces.Space = self.layout.space()
        self._reward = self.task.reward  # the task's, or another threshold (set_success_threshold)

        n = self.spec_arm.n_links
        self._sim: ArmSim | None = None
        self._renderer: Any = None
        self._scene: Scene | None = None
        self._path: np.ndarray | None = None  # the scene's moving target, if any
        self._position = self.control == "position"
        self._t = 0
        self._contacts = 0
        self._episode_limit = MAX_EPISODE_STEPS
        self.obstacles = np.zeros((0, 3))
        self.target = np.zeros(2)
        self._set_state(np.zeros(n), np.zeros(n))
        self._obstacle_block = np.zeros(4 * self.max_obstacles, dtype=np.float32)
        spec = self.spec_arm
        #: What observe_into scales by, and where it writes (set at reset: a subclass may change the layout).
        half, lim = 0.5 * spec.link_width, spec.joint_limit
        self._scales = (spec.reach, self.physics.max_speed, lim, spec.link_length, half, SPEED_BOUND)
        self._offsets = self.layout.base_offsets

    # ------------------------------------------------------------ read-only
    @property
    def episode_limit(self) -> int:
        """The time limit a crash is charged against: :data:`~hrm_gym.task.MAX_EPISODE_STEPS` unless set.

        A contact that ends the episode is charged the time cost of the steps left before it.
        :class:`EpisodeLimit` sets it from the ``TimeLimit`` below it, and the vector env
        from its ``max_episode_steps``.
        """
        return self._episode_limit

    def set_episode_limit(self, steps: int) -> None:
        """Set the time limit the crash charge counts the steps left against (:class:`EpisodeLimit` calls it)."""
        self._episode_limit = checks.integer("max_episode_steps", steps, 1, None)

    @property
    def scenario(self) -> str:
        """The default scenario."""
        return self.task.scenario

    @property
    def max_obstacles(self) -> int:
        """Obstacle slots of the observation."""
        return self.task.max_obstacles

    @property
    def control(self) -> str:
        """``"position"`` or ``"velocity"``."""
        return self.task.control

    @property
    def max_delta(self) -> float:
        """Largest servo-target change per step [rad]."""
        return self.task.max_delta

    @property
    def reward_type(self) -> str:
        """``"dense"`` or ``"sparse"``."""
        return self.task.reward.reward_type

    @property
    def success_threshold(self) -> float:
        """Distance to the target that counts as reached [m] (see :meth:`set_success_threshold`)."""
        return self._reward.success_threshold

    @property
    def joint_angles(self) -> np.ndarray:
        """Joint angles ``(n,)`` [rad] as the last step or reset left them (a copy)."""
        return self._q.copy()

    @property
    def end_effector(self) -> np.ndarray:
        """End-effector position ``(2,)`` [m] (a copy)."""
        return self._points[-1].copy()

    @property
    def joint_points(self) -> np.ndarray:
        """Positions of the base, every joint and the end effector ``(n + 1, 2)`` [m] (a copy)."""
        return self._points.copy()

    @property
    def scene(self) -> Scene | None:
        """The current episode's scene (``None`` before the first reset)."""
        return self._scene

    def set_success_threshold(self, value: float) -> None:
        """Change the success threshold [m] from the next step on, for a curriculum.

        Evaluate at the default: the suite and the shipped evaluation envs build fresh
        environments with the threshold of ``gym.make``.
        """
        self._reward = replace(self.task.reward, success_threshold=self._check_threshold(value))

    def _check_threshold(self, value: float) -> float:
        """A success threshold in ``(0, reach / 2]`` [m]: a curriculum may start wide, but no wider than that."""
        return checks.number("success_threshold", value, 0.0, 0.5 * self.spec_arm.reach, low_open=True)

    # ----------------------------------------------------------------- checks
    def _check_scene_sampler(self) -> None:
        """Refuse at ``make`` time an arm the ``random`` scenario cannot draw scenes for."""
        try:
            make_scene("random", self.spec_arm, np.random.default_rng(0), n_obstacles=0)
        except RuntimeError as exc:
            raise ValueError(
                f"the random scenario cannot draw a scene for this arm (link_width={self.spec_arm.link_width:g}, "
                f"link_length={self.spec_arm.link_length:g}, joint_limit={self.spec_arm.joint_limit:g}): {exc}"
            ) from exc

    def _scene_from_options(self, options: Any) -> Scene:
        opts = checks.mapping("options", options, _OPTION_KEYS)
        name = checks.choice("options['scenario']", opts.get("scenario", self.scenario), SCENARIOS)
        kwargs: dict[str, Any] = {}
        if name == "random":
            kwargs = {"n_obstacles": self.task.n_obstacles, "max_obstacles": self.max_obstacles}
        elif name in HARD_FAMILIES:
            if self.max_obstacles < 2:
                raise ValueError(f"scenario {name!r} needs max_obstacles >= 2, got {self.max_obstacles}")
            kwargs = {"max_obstacles": self.max_obstacles}
        try:
            scene = make_scene(name, self.spec_arm, self.np_random, **kwargs)
        except RuntimeError as exc:
            raise ValueError(f"scenario {name!r} cannot draw a scene for this arm: {exc}") from exc
        if not {"obstacles", "target", "q0"} & set(opts):
            return scene
        obstacles = self._check_obstacles(opts.get("obstacles", scene.obstacles))
        target = self._check_target(opts.get("target", scene.target), obstacles, "target" in opts)
        q0 = as_joints(opts.get("q0", scene.q0), self.spec_arm, "options['q0']")
        if q0.ndim != 1 or np.any(np.abs(q0) > self.spec_arm.joint_limit + 1e-9):
            raise ValueError(
                f"options['q0'] must be (n,) within the joint limits +-{self.spec_arm.joint_limit:.4g} rad"
            )
        path = scene.path if "target" not in opts else None
        return Scene("custom", obstacles, q0, target, path=path, waypoints=None)

    def _check_obstacles(self, value: Any) -> np.ndarray:
        obstacles = as_obstacles(value, "options['obstacles']")
        reach = self.spec_arm.reach
        if np.any(np.hypot(obstacles[:, 0], obstacles[:, 1]) > 2.0 * reach) or np.any(obstacles[:, 2] > reach):
            raise ValueError(
                f"options['obstacles'] must have centres within 2 * reach = {2 * reach:g} m of the base and "
                f"radii up to the reach {reach:g} m"
            )
        return obstacles

    def _check_target(self, value: Any, obstacles: np.ndarray, custom: bool) -> np.ndarray:
        try:
            target = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"options['target'] must be a finite point of shape (2,), got {value!r}") from exc
        if target.shape != (2,) or not np.all(np.isfinite(target)):
            raise ValueError(f"options['target'] must be a finite point of shape (2,), got {value!r}")
        if not custom:
            return target
        if math.hypot(*target) > self.spec_arm.reach:
            raise ValueError(
                f"options['target'] {target.tolist()} is out of reach: "
                f"farther than {self.spec_arm.reach:g} m from the base"
            )
        inside = np.hypot(*(obstacles[:, :2] - target).T) < obstacles[:, 2] if obstacles.size else np.zeros(0, bool)
        if np.any(inside):
            raise ValueError(f"options['target'] {target.tolist()} lies inside an obstacle")
        threshold = self.task.reward.success_threshold
        gap = closest_reach(target, self.spec_arm)
        if gap > threshold:
            raise ValueError(
                f"options['target'] {target.tolist()} is out of reach within the joint limits: the closest "
                f"posture ends {gap:.3g} m from it, more than success_threshold"
            )
        free = (closest_free_reach(target, self.spec_arm, starts) for starts in (24, 96))
        if all(gap > threshold for gap in free):  # the second, wider search only if the first finds none
            raise ValueError(
                f"options['target'] {target.tolist()} is out of reach: every posture found that reaches it "
                "within success_threshold lays a link on the arm itself"
            )
        return target

    def _check_scene(self, scene: Scene) -> None:
        if scene.obstacles.shape[0] > self.max_obstacles:
            raise ValueError(
                f"the scene has {scene.obstacles.shape[0]} obstacles, more than max_obstacles={self.max_obstacles}"
            )
        # A drawn random scene's start keeps clear of its circles and itself by construction.
        if scene.name != "random" and in_collision(scene.q0, self.spec_arm, scene.obstacles):
            raise ValueError("options['q0']: the start posture collides with an obstacle or with itself")

    # ------------------------------------------------------------------- api
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Start an episode: draw (or take) the scene and rebuild the simulation."""
        super().reset(seed=seed)
        scene = self._scene_from_options(options)
        self._check_scene(scene)
        self._scene = scene
        self._path = scene.path
        self.obstacles = scene.obstacles.copy()
        self.target = scene.target.copy()
        self._t = 0
        self._contacts = 0
        if self._sim is not None and self._sim.spec == self.spec_arm and self._sim.config == self.physics:
            self._sim.restart(self.obstacles, scene.q0)
        else:
            self._sim = ArmSim(self.spec_arm, self.obstacles, scene.q0, self.physics)
        self._sim.command(scene.q0, "position")
        if self.control == "velocity":
            self._sim.command(np.zeros(self.spec_arm.n_links), "velocity")
        self._obstacle_block = self._encode_obstacles(self.obstacles)
        self._offsets = self.layout.base_offsets
        if self._renderer is not None:
            self._renderer.reset()
        self._read_state()
        info = self._info(collision=False, terms={k: 0.0 for k in REWARD_TERMS})
        if self.render_mode == "human":
            self.render()
        return self._observation(), info

    def step(self, action: ArrayLike) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply one action for one control step (``substeps`` physics steps)."""
        if self._sim is None:
            raise RuntimeError("call reset() before step()")
        a = self._check_action(action)
        ee_prev = self._points[-1].copy()  # the step writes the points in place
        self._act(a)
        contacts = self._sim.step()
        self._advance_target()
        self._read_state()
        terminated, reward, info = self._outcome(contacts, ee_prev, float(mean_squares(a.reshape(1, -1))[0]))
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, False, info

    def _act(self, a: np.ndarray) -> None:
        """Command the simulation with the checked action ``a``."""
        sim = self._sim
        assert sim is not None
        if self._position:
            sim.command_action(a, self.max_delta, "position")
        else:
            sim.command_action(a, self.physics.max_speed, "velocity")

    def _advance_target(self) -> None:
        """Count the step; a moving target moves on along its path."""
        self._t += 1
        path = self._path
        if path is not None:
            self.target = path[min(self._t, len(path) - 1)].copy()

    def _outcome(self, contacts: int, ee_prev: np.ndarray, control: float) -> tuple[bool, float, dict[str, Any]]:
        """Whether the step just taken ended the episode, its reward and its info."""
        collision, terminated, cost = step_ends(
            self.task,
            self._reward,
            contacts,
            self._clearance,
            self._distance,
            self._path is None,
            self.episode_limit - self._t,
        )
        self._contacts += collision
        terms = self._terms(ee_prev, control, cost)
        reward = terms["progress"] + terms["success"] + terms["time"] + terms["control"] + terms["collision"]
        return terminated, reward, self._info(collision, terms)

    def _terms(self, ee_prev: np.ndarray, control: float, cost: float) -> dict[str, float]:
        """The reward terms of the step just taken (the end effector moved from ``ee_prev``)."""
        target = self.target
        d_prev = math.hypot(target[0] - ee_prev[0], target[1] - ee_prev[1])
        return step_terms(self._reward, self.spec_arm.reach, d_prev, self._distance, control, cost)

    def _check_action(self, action: ArrayLike) -> np.ndarray:
        return checks.actions("action", action, (self.spec_arm.n_links,))

    # --------------------------------------------------------------- helpers
    def _set_state(self, q: np.ndarray, speeds: np.ndarray) -> None:
        """Set the joint state the env reports from ``q`` and ``speeds`` (before any episode)."""
        self._q, self._speeds = q, speeds
        self._points = chain_points(q, self.spec_arm.link_length)
        self._distance = float(math.hypot(*(self.target - self._points[-1])))
        self._clearance = float(points_clearance(self._points, self.spec_arm, self.obstacles))
        self._obs = np.zeros(self.layout.size, dtype=np.float32)

    def _read_state(self) -> None:
        """Read the simulation: joint state, points, distance, clearance and the observation's base blocks."""
        assert self._sim is not None
        self._obs = np.empty(self.layout.size, dtype=np.float32)
        points, target = self._points, self.target
        self._clearance = observe_into(
            self._sim.link_rows(),
            self._sim.targets,
            target,
            self.obstacles,
            self._obstacle_block,
            self._obs,
            self._offsets,
            self._scales,
            self._q,
            self._speeds,
            points,
        )
        self._distance = math.hypot(target[0] - points[-1, 0], target[1] - points[-1, 1])

    def _encode_obstacles(self, obstacles: np.ndarray) -> np.ndarray:
        block = np.zeros((self.max_obstacles, 4), dtype=np.float32)
        k = obstacles.shape[0]
        block[:k, :3] = obstacles / self.spec_arm.reach
        block[:k, 3] = 1.0
        return block.ravel()

    def _flat_observation(self) -> np.ndarray:
        """The observation of :attr:`layout` (all entries within its bounds by construction)."""
        buf = self._obs
        sl = self.layout.slices
        if "joints" in sl:
            self._link_blocks(buf)
        if "command_ee" in sl:
            assert self._sim is not None
            buf[sl["command_ee"]] = chain_points(self._sim.targets, self.spec_arm.link_length)[-1] / self.spec_arm.reach
        if "approach" in sl:
            self._approach_blocks(buf)
        if "circle_clearance" in sl:
            self._clearance_blocks(buf)
        return buf

    def _clearance_blocks(self, buf: np.ndarray) -> None:
        """Write the clearance blocks of :attr:`layout` into ``buf``."""
        sl, r = self.layout.slices, self.spec_arm.reach
        distance, gradient = clearance_gradient(self._points, self.spec_arm, self.obstacles)
        buf[sl["circle_clearance"]] = min(max(distance / r, -1.0), 1.0)
        buf[sl["clearance_gradient"]] = gradient / r

    def _link_blocks(self, buf: np.ndarray) -> None:
        """Write the link geometry blocks of :attr:`layout` into ``buf``."""
        sl, r = self.layout.slices, self.spec_arm.reach
        buf[sl["joints"]] = (self._points[1:-1] / r).ravel()
        distance, direction = nearest_obstacles(self._points, self.spec_arm, self.obstacles)
        buf[sl["link_clearance"]] = np.minimum(np.maximum(distance / r, -1.0), 1.0)
        buf[sl["link_direction"]] = direction.ravel()

    def _approach_blocks(self, buf: np.ndarray) -> None:
        """Write the approach blocks of :attr:`layout` into ``buf``."""
        sl, s = self.layout.slices, self.approach_scale
        gap = self.target - self._points[-1]
        buf[sl["approach"]] = gap / (math.hypot(gap[0], gap[1]) + s)
        if "command" in sl:
            assert self._sim is not None
            heading = self.target - chain_points(self._sim.targets, self.spec_arm.link_length)[-1]
            buf[sl["command"]] = heading / (math.hypot(heading[0], heading[1]) + s)

    def _observation(self) -> Any:
        return self._flat_observation()

    def _info(self, collision: bool, terms: dict[str, float]) -> dict[str, Any]:
        info = {
            "is_success": bool(self._distance <= self.success_threshold),
            "collision": bool(collision),
            "cost": 1.0 if collision else 0.0,
            "clearance": self._clearance,
            "distance": self._distance,
            "contacts": self._contacts,
        }
        for k in REWARD_TERMS:
            info[_INFO_TERMS[k]] = float(terms[k])
        return info

    # ------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:
        """Draw the current state (the straight arm in an empty scene before the first reset).

        Returns an ``uint8 (H, W, 3)`` array in ``rgb_array`` mode.
        """
        if self.render_mode is None:
            gym.logger.warn('render() needs a render_mode, e.g. gym.make("HRMAvoid-v0", render_mode="rgb_array")')
            return None
        if self._renderer is None:
            from hrm_gym.rendering import Renderer

            self._renderer = Renderer(
                self.spec_arm,
                self.render_mode,
                fps=self.metadata["render_fps"],
                outline=0.5 * self.spec_arm.link_width + 0.01,
            )
        return self._renderer.draw(self._points, self.obstacles, self.target)

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


class HRMAvoidGoalEnv(HRMAvoidEnv):
    """``HRMAvoid-v0`` with a Dict observation for goal-conditioned learning (HER).

    ``observation`` holds everything of ``HRMAvoid-v0``'s observation but the ``target``
    and ``delta`` blocks (its :attr:`layout` has ``goal=True``), so that relabelling a
    goal is consistent; ``achieved_goal`` is the end effector / R and ``desired_goal`` the
    target / R. The reward is :meth:`compute_reward`, the same function as
    ``HRMAvoid-v0``'s (:func:`hrm_gym.reward.reward_terms`) on the relabelled goal: the
    goal-free terms (``control``, ``collision``) and the previous achieved goal are read
    from ``info`` (``reward_control``, ``reward_collision``,
    ``previous_achieved_goal``), so SB3's ``HerReplayBuffer`` needs
    ``copy_info_dict=True``. Within a step the goal is the target after it (for a moving
    target too).

    ``terminate_on_success`` defaults to ``False`` here, as in Gymnasium-Robotics: with
    HER, a relabelled transition must not inherit the episode end of the goal it was
    stored with. Set it to ``True`` for evaluation by episode. SB3's ``check_env`` reads
    ``compute_reward`` from the env itself: pass ``env.unwrapped``. See
    :class:`HRMAvoidEnv` for the rest.
    """

    def __init__(self, terminate_on_success: bool = False, **kwargs: Any) -> None:
        if checks.flag("observe_approach", kwargs.get("observe_approach", False)):
            raise ValueError("observe_approach must be False in HRMAvoidGoal-v0: its blocks hold the goal")
        super().__init__(terminate_on_success=terminate_on_success, **kwargs)
        self.layout = ObservationLayout(
            self.spec_arm.n_links,
            self.max_obstacles,
            servo=self.control == "position",
            goal=True,
            links=self.task.observe_links,
            command=self.task.observe_command,
            clearance=self.task.observe_clearance,
        )
        goal = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {"observation": self.layout.space(), "achieved_goal": goal, "desired_goal": goal}
        )
        self._previous_goal = np.zeros(2, dtype=np.float32)

    def _goals(self) -> tuple[np.ndarray, np.ndarray]:
        """Achieved and desired goal now, ``float32`` ``(2,)`` each."""
        r = self.spec_arm.reach
        achieved = np.clip(self._points[-1] / r, -1.0, 1.0).astype(np.float32)
        return achieved, (self.target / r).astype(np.float32)

    def _observation(self) -> dict[str, np.ndarray]:
        achieved, desired = self._goals()
        return {"observation": self._flat_observation(), "achieved_goal": achieved, "desired_goal": desired}

    def _info(self, collision: bool, terms: dict[str, float]) -> dict[str, Any]:
        info = super()._info(collision, terms)
        info["previous_achieved_goal"] = self._previous_goal.copy()
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Start an episode (see :meth:`HRMAvoidEnv.reset`)."""
        obs, info = super().reset(seed=seed, options=options)
        self._previous_goal = obs["achieved_goal"].copy()
        info["previous_achieved_goal"] = self._previous_goal.copy()
        return obs, info

    def step(self, action: ArrayLike) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply one action (see :meth:`HRMAvoidEnv.step`); the reward equals :meth:`compute_reward` of the step."""
        obs, reward, terminated, truncated, info = super().step(action)
        self._previous_goal = obs["achieved_goal"].copy()
        return obs, reward, terminated, truncated, info

    def _terms(self, ee_prev: np.ndarray, control: float, cost: float) -> dict[str, float]:
        del ee_prev  # the previous achieved goal is kept as the observation rounded it
        achieved, desired = self._goals()
        terms = self._goal_terms(achieved, desired, self._previous_goal)
        terms["control"] = np.asarray(-self.task.reward.w_control * control)
        terms["collision"] = np.asarray(-cost)
        return {k: float(terms[k]) for k in REWARD_TERMS}

    def _goal_terms(self, achieved: ArrayLike, desired: ArrayLike, previous: ArrayLike) -> dict[str, np.ndarray]:
        """The goal-dependent terms (``progress``, ``success``, ``time``) by :func:`reward_terms`."""
        r = self.spec_arm.reach
        a = np.asarray(achieved, dtype=np.float64)
        g = np.asarray(desired, dtype=np.float64)
        p = np.asarray(previous, dtype=np.float64)
        d = np.linalg.norm(a - g, axis=-1) * r
        d_prev = np.linalg.norm(p - g, axis=-1) * r
        return reward_terms(self._reward, r, d_prev, d, 0.0, 0.0)

    def compute_reward(self, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any) -> np.ndarray:
        """The reward of transitions for goals of shape ``(2,)`` or ``(B, 2)``.

        Args:
            achieved_goal: End effector / R after the step.
            desired_goal: Target / R, possibly relabelled.
            info: The step's info dict, a sequence (or object array) of ``B`` of them, or
                a dict of arrays (a Gymnasium vector env's); each must hold
                ``previous_achieved_goal``, ``reward_control`` and ``reward_collision``.

        Returns:
            ``float64`` of shape ``()`` or ``(B,)``, equal to what ``step()`` returned for
            the same transition and goal.
        """
        a = np.asarray(achieved_goal, dtype=np.float64)
        batch = a.shape[:-1]
        terms = self._goal_terms(a, desired_goal, _info_array(info, "previous_achieved_goal", batch))
        terms["control"] = _info_array(info, "reward_control", batch)
        terms["collision"] = _info_array(info, "reward_collision", batch)
        total = np.zeros(batch)
        for k in REWARD_TERMS:
            total = total + terms[k]
        return total


def step_ends(
    task: TaskConfig,
    reward: RewardConfig,
    contacts: Any,
    clearance: Any,
    distance: Any,
    still: Any,
    steps_left: Any,
) -> tuple[Any, Any, Any]:
    """Whether a step had contact, whether it ends the episode, and its collision cost.

    For one step (numbers and bools) or a batch of them (arrays), with the same arithmetic.

    Args:
        task: The task (what ends an episode).
        reward: The reward weights and success threshold.
        contacts: Contact events of the step.
        clearance: Clearance after it [m].
        distance: End-effector distance to the target after it [m].
        still: Whether the target stands still (a moving one is tracked to the time limit).
        steps_left: Steps the episode had left after it.

    Returns:
        ``collision``, ``terminated`` and the cost of :func:`~hrm_gym.reward.collision_cost`.
    """
    collision = (contacts > 0) | (clearance < 0.0)
    end_on_contact = collision & task.terminate_on_collision
    terminated = ((distance <= reward.success_threshold) & (still & task.terminate_on_success)) | end_on_contact
    return collision, terminated, collision_cost(reward, collision, end_on_contact, steps_left)


def _info_array(info: Any, key: str, batch: tuple[int, ...]) -> np.ndarray:
    """``info[key]`` from one info dict, a sequence of ``B`` of them or a dict of arrays, as ``float64``."""
    try:
        if isinstance(info, dict):
            return np.asarray(info[key], dtype=np.float64)
        items = np.asarray(info, dtype=object).reshape(-1)
        values = np.asarray([i[key] for i in items], dtype=np.float64)
    except (KeyError, TypeError, IndexError) as exc:
        raise ValueError(
            f"compute_reward needs info[{key!r}] of each transition; with SB3's HerReplayBuffer pass "
            "replay_buffer_kwargs=dict(copy_info_dict=True)"
        ) from exc
    return values.reshape(batch + values.shape[1:])


def unwrap(env: gym.Env) -> HRMAvoidEnv:
    """The :class:`HRMAvoidEnv` inside ``env`` (wrapped or not), or a ``ValueError``."""
    base = env.unwrapped
    if not isinstance(base, HRMAvoidEnv):
        raise ValueError(f"env must be an HRMAvoid environment, got {type(base).__name__}")
    return base


class EpisodeLimit(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Tells the env the time limit of the ``TimeLimit`` below it, which the env cannot see.

    ``EpisodeLimit(gym.make(id, max_episode_steps=N))`` charges a crash the steps its episode
    really had left; it changes nothing else. (Not registered as an additional wrapper:
    Gymnasium's ``make_vec`` refuses one for a ``vector_entry_point``.)
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        inner: Any = env
        while isinstance(inner, gym.Wrapper):
            if isinstance(inner, TimeLimit):
                unwrap(env).set_episode_limit(inner._max_episode_steps)
                break
            inner = inner.env
