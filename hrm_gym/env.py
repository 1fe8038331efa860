"""``HRMAvoid-v0`` and ``HRMAvoidGoal-v0``: a planar snake arm among circles, in pymunk."""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike

from hrm_gym.geometry import as_obstacles, in_collision, points_clearance
from hrm_gym.kinematics import as_joints, chain_points
from hrm_gym.physics import CONTROL_MODES, ArmSim, PhysicsConfig
from hrm_gym.scenarios import SCENARIOS, Scene, make_scene
from hrm_gym.spec import ArmSpec

__all__ = ["HRMAvoidEnv", "HRMAvoidGoalEnv", "REWARD_TYPES"]

REWARD_TYPES = ("dense", "sparse")
_N_LINKS_RANGE = (2, 64)


def _number(name: str, value: Any, low: float = 0.0, strict: bool = True) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (value <= low if strict else value < low):
        raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} {low}, got {value!r}")
    return float(value)


class HRMAvoidEnv(gym.Env):
    """A planar hyper-redundant arm must bring its end effector to a target among circles.

    ## Description
    An arm of ``n_links`` equal links (six of 0.1 m by default) is fixed at the origin of
    a horizontal plane, each joint within ``+-joint_limit`` (85 deg). It is simulated by
    pymunk: the links are rigid bodies joined by pivots with rotary limits, non-adjacent
    links collide with each other, and the circular obstacles are static. The task is the
    one the equivalent-links method of Wang et al. solves: reach the target (or follow a
    moving one) without touching an obstacle.

    ## Action Space
    ``Box(-1, 1, (n_links,), float32)``. With ``control="position"`` (default), the
    change of each joint's servo target in this step, as a fraction of ``max_delta``
    [rad]; the servo (a motor of finite torque) tracks the targets, as the paper's Webots
    model does with per-motor position commands. With ``control="velocity"``, each
    joint's speed as a fraction of ``max_speed`` [rad/s]. Finite values outside
    ``[-1, 1]`` are clipped.

    ## Observation Space
    ``Box`` of ``float32``, ``3 n + 6 + 4 max_obstacles`` values; positions are divided
    by the arm's reach ``R = n_links * link_length``:

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | 0 .. n-1 | sin of joint angle i | -1 | 1 |
    | n .. 2n-1 | cos of joint angle i | -1 | 1 |
    | 2n .. 3n-1 | joint speed i / ``max_speed`` | -5 | 5 |
    | 3n, 3n+1 | end effector x, y / R | -1.5 | 1.5 |
    | 3n+2, 3n+3 | target x, y / R | -1.5 | 1.5 |
    | 3n+4, 3n+5 | (target - end effector) x, y / R | -3 | 3 |
    | 3n+6+4j .. +3 | obstacle j: x / R, y / R, radius / R, present (1) or padding (0) | -2, -2, 0, 0 | 2, 2, 1, 1 |

    Obstacles are listed in the scene's order; absent slots are zeros.

    ## Rewards
    With ``reward_type="dense"``, the sum of named terms, each weighted by its argument
    and reported in ``info`` as ``reward_<name>``:
    ``distance = -w_distance * d / R`` (``d`` the end effector's distance to the target),
    ``control = -w_control * mean(action^2)``, ``collision = -w_collision`` on a step with
    contact, ``success = +w_success`` on the step that reaches the target. With
    ``reward_type="sparse"``, ``distance`` is ``-w_distance`` while ``d`` exceeds
    ``success_threshold`` and 0 after, the other terms unchanged.

    ## Starting State
    The scene's start posture at rest. ``scenario`` picks the scene: ``random`` (0..5
    circles, or ``n_obstacles``; start and target collision-free and reachable by
    construction), ``paper-single``, ``paper-multi``, ``circle-track`` (the target moves
    along a circle, one point per step), ``narrow``. ``reset(options=...)`` takes
    ``"scenario"``, or a scene of your own: ``"obstacles"`` ``(K, 3)``, ``"target"``
    ``(2,)``, ``"q0"`` ``(n,)`` (any of them; the rest comes from the scenario).

    ## Episode End
    Termination: the end effector is within ``success_threshold`` of the target (not in
    ``circle-track``, which tracks to the end), or a link touches an obstacle or another
    link while ``terminate_on_collision`` (default). Truncation: the time limit of the
    registration, 200 steps (10 s at the default 20 Hz control rate).

    ## Info
    ``is_success``, ``collision``, ``cost`` (1.0 on a step with contact, else 0.0, as
    safety-gymnasium), ``clearance`` (smallest link-to-obstacle distance [m], ``inf``
    without obstacles), ``distance`` [m], ``reward_<term>``. ``collision`` is any contact
    pymunk reports during the step (a link with an obstacle or with a non-adjacent
    link), or a link overlapping an obstacle at its end.

    ## Arguments
    ``gym.make("HRMAvoid-v0", n_links=6, link_length=0.1, joint_limit=radians(85),
    link_width=0.02, scenario="random", n_obstacles=None, max_obstacles=5,
    control="position", max_delta=0.05, reward_type="dense", w_distance=1.0,
    w_control=0.01, w_collision=1.0, w_success=10.0, success_threshold=0.02,
    terminate_on_collision=True, dt=0.005, substeps=10, max_torque=1.0, servo_gain=5.0,
    max_speed=1.0, link_mass=0.5, gravity=0.0, render_mode=None)``. Lengths in metres,
    angles in radians, times in seconds; ``gravity`` acts along -y (a vertical plane).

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
        w_distance: float = 1.0,
        w_control: float = 0.01,
        w_collision: float = 1.0,
        w_success: float = 10.0,
        success_threshold: float = 0.02,
        terminate_on_collision: bool = True,
        dt: float = 0.005,
        substeps: int = 10,
        max_torque: float = 1.0,
        servo_gain: float = 5.0,
        max_speed: float = 1.0,
        link_mass: float = 0.5,
        gravity: float = 0.0,
        render_mode: str | None = None,
    ) -> None:
        lo, hi = _N_LINKS_RANGE
        if isinstance(n_links, bool) or not isinstance(n_links, int) or not lo <= n_links <= hi:
            raise ValueError(f"n_links must be an int in [{lo}, {hi}], got {n_links!r}")
        self.spec_arm = ArmSpec(n_links, link_length, joint_limit, link_width)
        if scenario not in SCENARIOS:
            raise ValueError(f"scenario must be one of {sorted(SCENARIOS)}, got {scenario!r}")
        if control not in CONTROL_MODES:
            raise ValueError(f"control must be one of {list(CONTROL_MODES)}, got {control!r}")
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"reward_type must be one of {list(REWARD_TYPES)}, got {reward_type!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if isinstance(max_obstacles, bool) or not isinstance(max_obstacles, int) or max_obstacles < 0:
            raise ValueError(f"max_obstacles must be an int >= 0, got {max_obstacles!r}")
        if n_obstacles is not None and (
            isinstance(n_obstacles, bool) or not isinstance(n_obstacles, int) or not 0 <= n_obstacles <= max_obstacles
        ):
            raise ValueError(f"n_obstacles must be None or an int in [0, max_obstacles={max_obstacles}], got {n_obstacles!r}")
        self.physics = PhysicsConfig(
            dt=dt,
            substeps=substeps,
            link_mass=link_mass,
            max_torque=max_torque,
            servo_gain=servo_gain,
            max_speed=max_speed,
            gravity=gravity,
        )
        self.scenario, self.n_obstacles, self.max_obstacles = scenario, n_obstacles, max_obstacles
        self.control, self.reward_type = control, reward_type
        self.max_delta = _number("max_delta", max_delta)
        self.weights = {
            "distance": _number("w_distance", w_distance, strict=False),
            "control": _number("w_control", w_control, strict=False),
            "collision": _number("w_collision", w_collision, strict=False),
            "success": _number("w_success", w_success, strict=False),
        }
        self.success_threshold = _number("success_threshold", success_threshold)
        self.terminate_on_collision = bool(terminate_on_collision)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.physics.control_period}

        n, reach = self.spec_arm.n_links, self.spec_arm.reach
        self._reach = reach
        self.action_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        self.observation_space = self._make_observation_space()
        self._obs_size = self._flat_bounds()[0].size

        self._sim: ArmSim | None = None
        self._renderer = None
        self.obstacles = np.zeros((0, 3))
        self.target = np.zeros(2)
        self.joint_angles = np.zeros(n)
        self._scene: Scene | None = None
        self._t = 0

    # ---------------------------------------------------------------- spaces
    def _flat_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Low and high bounds of the flat observation (see the table in the class docstring)."""
        n, k = self.spec_arm.n_links, self.max_obstacles
        high = np.concatenate(
            [np.ones(2 * n), np.full(n, 5.0), np.full(4, 1.5), np.full(2, 3.0), np.tile([2.0, 2.0, 1.0, 1.0], k)]
        ).astype(np.float32)
        low = -high
        obstacle_block = 3 * n + 6
        low[obstacle_block + 2 :: 4] = 0.0  # radius
        low[obstacle_block + 3 :: 4] = 0.0  # presence flag
        return low, high

    def _make_observation_space(self) -> spaces.Space:
        low, high = self._flat_bounds()
        return spaces.Box(low, high, dtype=np.float32)

    # ----------------------------------------------------------------- scene
    def _scene_from_options(self, options: dict[str, Any] | None) -> Scene:
        options = dict(options or {})
        unknown = set(options) - {"scenario", "obstacles", "target", "q0"}
        if unknown:
            raise ValueError(f"options may hold 'scenario', 'obstacles', 'target', 'q0'; got {sorted(unknown)}")
        name = options.get("scenario", self.scenario)
        if name not in SCENARIOS:
            raise ValueError(f"scenario must be one of {sorted(SCENARIOS)}, got {name!r}")
        kwargs = {"n_obstacles": self.n_obstacles, "max_obstacles": self.max_obstacles} if name == "random" else {}
        scene = make_scene(name, self.spec_arm, self.np_random, **kwargs)
        if not {"obstacles", "target", "q0"} & set(options):
            return scene
        obstacles = as_obstacles(options.get("obstacles", scene.obstacles))
        target = np.asarray(options.get("target", scene.target), dtype=np.float64)
        if target.shape != (2,) or not np.all(np.isfinite(target)):
            raise ValueError(f"options['target'] must be a finite point of shape (2,), got {target!r}")
        if np.hypot(*target) > self.spec_arm.reach:
            raise ValueError(
                f"options['target'] {target.tolist()} is out of reach: farther than {self.spec_arm.reach:g} m from the base"
            )
        q0 = as_joints(options.get("q0", scene.q0), self.spec_arm, "options['q0']")
        if q0.ndim != 1 or np.any(np.abs(q0) > self.spec_arm.joint_limit + 1e-9):
            raise ValueError(f"options['q0'] must be (n,) within the joint limits +-{self.spec_arm.joint_limit:.4g} rad")
        path = scene.path if "target" not in options else None
        return Scene("custom", obstacles, q0, target, path=path, waypoints=None)

    def _check_scene(self, scene: Scene) -> None:
        if scene.obstacles.shape[0] > self.max_obstacles:
            raise ValueError(
                f"the scene has {scene.obstacles.shape[0]} obstacles, more than max_obstacles={self.max_obstacles}"
            )
        if in_collision(scene.q0, self.spec_arm, scene.obstacles):
            raise ValueError("the start posture q0 collides with an obstacle or with itself")

    # ------------------------------------------------------------------- api
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: draw (or take) the scene and rebuild the simulation."""
        super().reset(seed=seed)
        scene = self._scene_from_options(options)
        self._check_scene(scene)
        self._scene = scene
        self.obstacles = scene.obstacles.copy()
        self.target = scene.target.copy()
        self._t = 0
        self._sim = ArmSim(self.spec_arm, self.obstacles, scene.q0, self.physics)
        self._sim.command(scene.q0, "position" if self.control == "position" else "velocity")
        if self.control == "velocity":
            self._sim.command(np.zeros(self.spec_arm.n_links), "velocity")
        self._obs_buf = np.zeros(self._obs_size, dtype=np.float32)
        self._obs_buf[3 * self.spec_arm.n_links + 6 :] = self._encode_obstacles(self.obstacles)
        if self._renderer is not None:
            self._renderer.reset()
        self._read_state()
        info = self._info(collision=False, terms={k: 0.0 for k in self.weights})
        if self.render_mode == "human":
            self.render()
        return self._observation(), info

    def step(self, action: ArrayLike) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply one action for one control step (``substeps`` physics steps)."""
        if self._sim is None:
            raise RuntimeError("call reset() before step()")
        a = self._check_action(action)
        sim = self._sim
        if self.control == "position":
            sim.command(sim.targets + a * self.max_delta, "position")
        else:
            sim.command(a * self.physics.max_speed, "velocity")
        contacts = sim.step()
        self._t += 1
        if self._scene is not None and self._scene.path is not None:
            self.target = self._scene.path[min(self._t, len(self._scene.path) - 1)].copy()
        self._read_state()
        collision = contacts > 0 or self._clearance < 0.0
        success = self._distance <= self.success_threshold
        terms = self._reward_terms(a, collision, success)
        reward = float(sum(terms.values()))
        tracking = self._scene is not None and self._scene.path is not None
        terminated = bool((success and not tracking) or (collision and self.terminate_on_collision))
        info = self._info(collision, terms)
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, False, info

    def _check_action(self, action: ArrayLike) -> np.ndarray:
        n = self.spec_arm.n_links
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action must be a numeric array of shape ({n},)") from exc
        if a.shape != (n,):
            raise ValueError(f"action must have shape ({n},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action must be finite (no NaN or inf); finite values outside [-1, 1] are clipped")
        return np.minimum(np.maximum(a, -1.0), 1.0)

    # --------------------------------------------------------------- helpers
    def _read_state(self) -> None:
        self.joint_angles, self._speeds = self._sim.joint_state()
        self._points = chain_points(self.joint_angles, self.spec_arm.link_length)
        self._ee = self._points[-1]
        self._distance = float(math.hypot(*(self.target - self._ee)))
        self._clearance = float(points_clearance(self._points, self.spec_arm, self.obstacles))

    def _encode_obstacles(self, obstacles: np.ndarray) -> np.ndarray:
        block = np.zeros((self.max_obstacles, 4))
        k = obstacles.shape[0]
        block[:k, :3] = obstacles / self._reach
        block[:k, 3] = 1.0
        return block.ravel()

    def _observation(self) -> np.ndarray:
        # Only the speeds can leave their bounds: the positions lie within the reach (the
        # target is checked against it) and the obstacle block is written once per reset.
        q, r, n, buf = self.joint_angles, self._reach, self.spec_arm.n_links, self._obs_buf
        buf[:n] = np.sin(q)
        buf[n : 2 * n] = np.cos(q)
        buf[2 * n : 3 * n] = np.minimum(np.maximum(self._speeds / self.physics.max_speed, -5.0), 5.0)
        buf[3 * n : 3 * n + 2] = self._ee / r
        buf[3 * n + 2 : 3 * n + 4] = self.target / r
        buf[3 * n + 4 : 3 * n + 6] = (self.target - self._ee) / r
        return buf.copy()

    def _reward_terms(self, action: np.ndarray, collision: bool, success: bool) -> dict[str, float]:
        w = self.weights
        if self.reward_type == "dense":
            distance = -w["distance"] * self._distance / self._reach
        else:
            distance = 0.0 if success else -w["distance"]
        return {
            "distance": distance,
            "control": -w["control"] * float(action @ action) / action.size,
            "collision": -w["collision"] if collision else 0.0,
            "success": w["success"] if success else 0.0,
        }

    def _info(self, collision: bool, terms: dict[str, float]) -> dict[str, Any]:
        info = {
            "is_success": bool(self._distance <= self.success_threshold),
            "collision": bool(collision),
            "cost": 1.0 if collision else 0.0,
            "clearance": self._clearance,
            "distance": self._distance,
        }
        info.update({f"reward_{k}": float(v) for k, v in terms.items()})
        return info

    # ------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:
        """Draw the current state: an ``uint8 (H, W, 3)`` array in ``rgb_array`` mode."""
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

    ``observation`` holds everything of ``HRMAvoid-v0``'s observation but the target
    and the target offset (so that relabelling a goal is consistent); ``achieved_goal``
    is the end effector / R and ``desired_goal`` the target / R. The reward is
    :meth:`compute_reward`: the distance term (dense or sparse) plus the success term,
    and the collision term read from ``info["collision"]`` where an info is given (pass
    ``copy_info_dict=True`` to SB3's ``HerReplayBuffer`` to keep it); the control term
    is left out, as it is not a function of the goal (``info["reward_<term>"]`` still
    report the ``HRMAvoid-v0`` terms). See :class:`HRMAvoidEnv` for the rest.
    """

    def _make_observation_space(self) -> spaces.Space:
        box = super()._make_observation_space()
        n = self.spec_arm.n_links
        keep = self._goal_free_index(n, box.shape[0])
        goal = spaces.Box(-1.5, 1.5, (2,), dtype=np.float32)
        return spaces.Dict(
            {
                "observation": spaces.Box(box.low[keep], box.high[keep], dtype=np.float32),
                "achieved_goal": goal,
                "desired_goal": goal,
            }
        )

    @staticmethod
    def _goal_free_index(n: int, size: int) -> np.ndarray:
        drop = {3 * n + 2, 3 * n + 3, 3 * n + 4, 3 * n + 5}
        return np.array([i for i in range(size) if i not in drop], dtype=np.intp)

    def _observation(self) -> dict[str, np.ndarray]:  # type: ignore[override]
        flat = super()._observation()
        keep = self._goal_free_index(self.spec_arm.n_links, flat.shape[0])
        return {
            "observation": flat[keep],
            "achieved_goal": flat[3 * self.spec_arm.n_links : 3 * self.spec_arm.n_links + 2].copy(),
            "desired_goal": np.clip(self.target / self._reach, -1.5, 1.5).astype(np.float32),
        }

    def step(self, action: ArrayLike) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, _, terminated, truncated, info = super().step(action)
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        return obs, reward, terminated, truncated, info

    def compute_reward(self, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any) -> np.ndarray:
        """Reward for goals of shape ``(2,)`` or ``(B, 2)``; ``info`` a dict, or a sequence of ``B`` dicts.

        Returns:
            ``float32`` of shape ``()`` or ``(B,)``.
        """
        a = np.asarray(achieved_goal, dtype=np.float64)
        g = np.asarray(desired_goal, dtype=np.float64)
        d = np.linalg.norm(a - g, axis=-1) * self._reach
        w = self.weights
        success = d <= self.success_threshold
        if self.reward_type == "dense":
            reward = -w["distance"] * d / self._reach
        else:
            reward = np.where(success, 0.0, -w["distance"])
        reward = reward + np.where(success, w["success"], 0.0)
        if isinstance(info, dict):
            collision = np.asarray(bool(info.get("collision", False)))
        elif info is None:
            collision = np.zeros(d.shape, dtype=bool)
        else:
            collision = np.array([bool(i.get("collision", False)) for i in info]).reshape(d.shape)
        reward = reward - w["collision"] * collision
        return np.asarray(reward, dtype=np.float32)
