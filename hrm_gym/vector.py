"""Many arms stepped in one process: the native vector env of ``HRMAvoid-v0`` and ``HRMAvoidGoal-v0``.

``gym.make_vec("HRMAvoid-v0", num_envs=N, vectorization_mode="vector_entry_point")`` makes
an :class:`HRMAvoidVectorEnv`. Each arm is an :class:`~hrm_gym.env.HRMAvoidEnv` of its own (its
scene, seed and simulation); a step runs each arm's simulation and does the rest for all arms
at once: the action check, the observation (:func:`hrm_gym.observe.observe_arms`), the episode
ends (:func:`hrm_gym.env.step_ends`), the reward (:func:`hrm_gym.reward.reward_terms`) and the
infos. Every arm's trajectory equals that of a single env with the same seed and actions.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike

from hrm_gym import checks
from hrm_gym.env import _INFO_TERMS, HRMAvoidEnv, HRMAvoidGoalEnv, step_ends
from hrm_gym.observe import observe_arms
from hrm_gym.physics import command_sims, step_sims
from hrm_gym.reward import REWARD_TERMS, reward_terms
from hrm_gym.task import MAX_EPISODE_STEPS

__all__ = ["HRMAvoidVectorEnv", "HRMAvoidGoalVectorEnv", "AUTORESET_MODES"]

#: The autoreset modes the vector env offers.
AUTORESET_MODES = ("NextStep", "SameStep")
_INFO_KEYS = ("is_success", "collision", "cost", "clearance", "distance", "contacts")


class HRMAvoidVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` arms of ``HRMAvoid-v0`` in one process, the Gymnasium 1.x vector API.

    Args:
        num_envs: Number of arms, at least 1.
        max_episode_steps: Steps after which an episode is truncated (each arm's own count).
        autoreset_mode: ``"NextStep"`` (Gymnasium's default: the step after an episode's
            end resets that arm and returns its first observation, reward 0) or
            ``"SameStep"`` (the ending step resets it at once; the last observation and
            info are in ``info["final_obs"]`` and ``info["final_info"]``).
        num_threads: Threads that run the arms' physics, each a share of the arms (the
            calling thread is one of them). The physics runs without the GIL, so on a machine
            with a core to spare 2 threads step faster; the rest of a step (servo, observations,
            rewards, resets) stays in the calling thread. Every arm's trajectory is the same for
            any number.
        **kwargs: The arguments of :class:`~hrm_gym.env.HRMAvoidEnv`, the same for every arm
            (no ``render_mode``).

    ``reset(seed=s)`` seeds arm ``i`` with ``s + i``, as ``SyncVectorEnv`` does; a list seeds
    each arm. ``options`` go to every arm's reset. Infos are dicts of arrays with ``_key``
    masks. ``envs`` holds the arms, for reading their state (``call``, ``get_attr`` and
    ``set_attr`` reach them as ``SyncVectorEnv``'s do).
    """

    _env_class: type[HRMAvoidEnv] = HRMAvoidEnv

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int = MAX_EPISODE_STEPS,
        autoreset_mode: str | AutoresetMode = "NextStep",
        num_threads: int = 1,
        **kwargs: Any,
    ) -> None:
        self.num_envs = checks.integer("num_envs", num_envs, 1, None)
        self.num_threads = checks.integer("num_threads", num_threads, 1, None)
        self._pool: ThreadPoolExecutor | None = None
        self._limit = checks.integer("max_episode_steps", max_episode_steps, 1, None)
        mode = autoreset_mode.value if isinstance(autoreset_mode, AutoresetMode) else autoreset_mode
        self._same_step = checks.choice("autoreset_mode", mode, AUTORESET_MODES) == "SameStep"
        if kwargs.get("render_mode") is not None:
            raise ValueError("render_mode: the vector env does not render; use gym.make for one arm to render")
        kwargs.pop("render_mode", None)
        self.envs = [self._env_class(**kwargs) for _ in range(self.num_envs)]
        for env in self.envs:
            env.set_episode_limit(self._limit)
        first = self.envs[0]
        self.metadata = {"autoreset_mode": AutoresetMode(mode), "render_modes": []}
        self.render_mode = None
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n, k = first.spec_arm.n_links, first.max_obstacles
        self._circles = np.zeros((self.num_envs, k, 3))
        self._n_circles = np.zeros(self.num_envs, dtype=np.int64)
        self._blocks = np.zeros((self.num_envs, 4 * k), dtype=np.float32)
        self._flat = np.zeros((self.num_envs, first.layout.size), dtype=np.float32)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._ended = np.zeros(self.num_envs, dtype=bool)
        self._n_links = n

    # ------------------------------------------------------------------ api
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset every arm: seed ``s`` gives arm ``i`` the seed ``s + i``."""
        seeds = self._seeds(seed)
        infos = []
        for i in range(self.num_envs):
            infos.append(self._reset_arm(i, seeds[i], options))
        self._elapsed[:] = 0
        self._ended[:] = False
        return self._observations(), _stack_infos(infos)

    def step(self, actions: ArrayLike) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every arm (an arm whose episode ended the step before is reset instead, in ``NextStep`` mode)."""
        a = self._check_actions(actions)
        count = self.num_envs
        rewards = np.zeros(count)
        terminated = np.zeros(count, dtype=bool)
        reset_infos: dict[int, dict[str, Any]] = {}
        for i in np.flatnonzero(self._ended).tolist():
            reset_infos[i] = self._reset_arm(i, None, None)
            self._elapsed[i] = 0
        idx = np.flatnonzero(~self._ended)
        contacts = np.zeros(count, dtype=np.int64)
        d_prev, control = np.zeros(count), np.zeros(count)
        self._step_sims(idx, a, contacts, d_prev, control)
        infos = self._step_arms(idx, contacts, d_prev, control, rewards, terminated)
        self._elapsed[idx] += 1
        truncated = np.zeros(count, dtype=bool)
        truncated[idx] = self._elapsed[idx] >= self._limit
        ended = terminated | truncated
        for i, info in reset_infos.items():
            _put_info(infos, i, info, count)
        if self._same_step and ended.any():
            return self._reset_ended(ended, rewards, terminated, truncated, infos)
        self._ended = ended
        return self._observations(), rewards, terminated, truncated, infos

    def _step_sims(
        self, idx: np.ndarray, a: np.ndarray, contacts: np.ndarray, d_prev: np.ndarray, control: np.ndarray
    ) -> None:
        """Step the simulations of arms ``idx``; write their contacts, distances before and control costs."""
        envs = [self.envs[i] for i in idx]
        ends = [env._points[-1] for env in envs]
        sims = [env._sim for env in envs]
        first = self.envs[0]
        scale = first.max_delta if first._position else first.physics.max_speed
        same = (first.max_delta, first.physics.max_speed, first.control)
        if all((env.max_delta, env.physics.max_speed, env.control) == same for env in envs):
            command_sims(sims, a[idx], scale, first.control)
        else:  # an arm whose settings were changed since (set_attr)
            for env, i in zip(envs, idx):
                env._act(a[i])
        pool = self._executor() if self.num_threads > 1 else None
        contacts[idx] = step_sims(sims, pool, self.num_threads)
        for env, i, ee in zip(envs, idx, ends):
            env._advance_target()
            target, ai = env.target, a[i]
            d_prev[i] = math.hypot(target[0] - ee[0], target[1] - ee[1])
            control[i] = float(ai @ ai) / ai.size

    def _executor(self) -> ThreadPoolExecutor:
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.num_threads - 1, thread_name_prefix="hrm-arms")
        return self._pool

    def set_success_threshold(self, value: float) -> None:
        """Every arm's :meth:`~hrm_gym.env.HRMAvoidEnv.set_success_threshold`."""
        for env in self.envs:
            env.set_success_threshold(value)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call (or read) ``name`` on every arm, as ``SyncVectorEnv.call``."""
        out = []
        for env in self.envs:
            attr = getattr(env, name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(out)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """``name`` of every arm."""
        return tuple(getattr(env, name) for env in self.envs)

    def set_attr(self, name: str, values: Any) -> None:
        """Set ``name`` on every arm: one value for all, or a list of ``num_envs``."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"values must be one value or a list of num_envs={self.num_envs}, got {len(values)}")
        for env, value in zip(self.envs, values):
            setattr(env, name, value)

    def close_extras(self, **kwargs: Any) -> None:
        """Close every arm and the stepping threads."""
        for env in self.envs:
            env.close()
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    # -------------------------------------------------------------- helpers
    def _seeds(self, seed: int | list[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must be an int or a list of num_envs={self.num_envs} seeds, got {len(seeds)}")
        return seeds

    def _check_actions(self, actions: ArrayLike) -> np.ndarray:
        return checks.actions("actions", actions, (self.num_envs, self._n_links))

    def _reset_arm(self, i: int, seed: int | None, options: dict[str, Any] | None) -> dict[str, Any]:
        """Reset arm ``i``, keep its scene's circles for the batch, write its observation; returns its info."""
        env = self.envs[i]
        _, info = env.reset(seed=seed, options=options)
        k = env.obstacles.shape[0]
        self._circles[i] = 0.0
        self._circles[i, :k] = env.obstacles
        self._n_circles[i] = k
        self._blocks[i] = env._obstacle_block
        self._flat[i] = env._flat_observation()
        return info

    def _step_arms(
        self,
        idx: np.ndarray,
        contacts: np.ndarray,
        d_prev: np.ndarray,
        control: np.ndarray,
        rewards: np.ndarray,
        terminated: np.ndarray,
    ) -> dict[str, Any]:
        """Read the stepped arms ``idx`` at once; fill their rewards and ends; returns the infos."""
        envs = [self.envs[i] for i in idx]
        infos: dict[str, Any] = {}
        if not envs:
            return infos
        first = envs[0]
        rows = np.stack([env._sim.link_rows() for env in envs if env._sim is not None])
        servo = np.stack([env._sim.targets for env in envs if env._sim is not None])
        targets = np.stack([env.target for env in envs])
        flat = np.empty((idx.size, first.layout.size), dtype=np.float32)
        q, speeds, points, clearance = observe_arms(
            rows,
            servo,
            targets,
            self._circles[idx],
            self._n_circles[idx],
            self._blocks[idx],
            flat,
            first._offsets,
            first._scales,
        )
        distance = np.empty(idx.size)
        still = np.empty(idx.size, dtype=bool)
        steps_left = np.empty(idx.size, dtype=np.int64)
        ee, clear = points[:, -1].tolist(), clearance.tolist()
        for j, env in enumerate(envs):
            env._q, env._speeds, env._points = q[j], speeds[j], points[j]
            target = env.target
            env._clearance = clear[j]
            env._distance = distance[j] = math.hypot(target[0] - ee[j][0], target[1] - ee[j][1])
            env._obs = flat[j]
            env._flat_observation()  # writes the layout's blocks beyond the base ones into flat[j]
            still[j], steps_left[j] = env._path is None, self._limit - env._t
        self._flat[idx] = flat
        collision, ended, cost = step_ends(
            first.task, first._reward, contacts[idx], clearance, distance, still, steps_left
        )
        terms = self._terms(envs, d_prev[idx], distance, control[idx], cost)
        counts = np.empty(idx.size, dtype=np.int64)
        for j, (env, touched) in enumerate(zip(envs, collision.tolist())):
            env._contacts += touched
            counts[j] = env._contacts
        total = terms["progress"] + terms["success"] + terms["time"] + terms["control"] + terms["collision"]
        rewards[idx] = total
        terminated[idx] = ended
        values = {
            "is_success": distance <= first.success_threshold,
            "collision": collision,
            "cost": collision * 1.0,
            "clearance": clearance,
            "distance": distance,
            "contacts": counts,
        }
        values.update({_INFO_TERMS[k]: np.asarray(v, dtype=np.float64) for k, v in terms.items()})
        every = idx.size == self.num_envs  # no arm was reset: the columns are the values themselves
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[idx] = True
        for key, value in values.items():
            if every:
                column = value
            else:
                column = np.zeros(self.num_envs, dtype=value.dtype)
                column[idx] = value
            infos[key], infos[f"_{key}"] = column, mask.copy()
        return infos

    def _terms(
        self, envs: list[HRMAvoidEnv], d_prev: np.ndarray, distance: np.ndarray, control: np.ndarray, cost: np.ndarray
    ) -> dict[str, np.ndarray]:
        """The reward terms of the stepped arms."""
        first = envs[0]
        return reward_terms(first._reward, first.spec_arm.reach, d_prev, distance, control, cost)

    def _observations(self) -> Any:
        return self._flat.copy()

    def _reset_ended(
        self,
        ended: np.ndarray,
        rewards: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        infos: dict[str, Any],
    ) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """``SameStep`` mode: reset the arms whose episode just ended; the last observations go in the infos."""
        final_obs = self._observations()
        final_info = {key: value.copy() for key, value in infos.items()}
        for i in np.flatnonzero(ended):
            _put_info(infos, int(i), self._reset_arm(int(i), None, None), self.num_envs)
            self._elapsed[i] = 0
        infos["final_obs"], infos["_final_obs"] = _object_rows(final_obs, ended), ended
        infos["final_info"], infos["_final_info"] = final_info, ended
        return self._observations(), rewards, terminated, truncated, infos


class HRMAvoidGoalVectorEnv(HRMAvoidVectorEnv):
    """``num_envs`` arms of ``HRMAvoidGoal-v0`` in one process (see :class:`HRMAvoidVectorEnv`).

    Observations are dicts of arrays (``observation``, ``achieved_goal``, ``desired_goal``);
    ``compute_reward`` is the single env's, which takes the vector env's dict-of-arrays infos.
    """

    _env_class = HRMAvoidGoalEnv

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        super().__init__(num_envs, **kwargs)
        self._goals = np.zeros((self.num_envs, 2, 2), dtype=np.float32)  # achieved, desired

    def compute_reward(self, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any) -> np.ndarray:
        """The goal env's :meth:`~hrm_gym.env.HRMAvoidGoalEnv.compute_reward`."""
        goal_env = self.envs[0]
        assert isinstance(goal_env, HRMAvoidGoalEnv)
        return goal_env.compute_reward(achieved_goal, desired_goal, info)

    def _terms(
        self, envs: list[HRMAvoidEnv], d_prev: np.ndarray, distance: np.ndarray, control: np.ndarray, cost: np.ndarray
    ) -> dict[str, np.ndarray]:
        del d_prev, distance
        goal_envs = [env for env in envs if isinstance(env, HRMAvoidGoalEnv)]
        goals = np.stack([np.stack(env._goals()) for env in goal_envs])
        previous = np.stack([env._previous_goal for env in goal_envs])
        first = goal_envs[0]
        terms = first._goal_terms(goals[:, 0], goals[:, 1], previous)
        terms["control"] = -first.task.reward.w_control * control
        terms["collision"] = -cost
        for env, (achieved, _) in zip(goal_envs, goals):
            env._previous_goal = achieved.copy()
        return {k: terms[k] for k in REWARD_TERMS}

    def _observations(self) -> dict[str, np.ndarray]:
        goals = np.stack([np.stack(env._goals()) for env in self.envs if isinstance(env, HRMAvoidGoalEnv)])
        return {"observation": self._flat.copy(), "achieved_goal": goals[:, 0], "desired_goal": goals[:, 1]}

    def _step_arms(self, idx: np.ndarray, *args: Any) -> dict[str, Any]:
        previous = {int(i): self.envs[i]._previous_goal.copy() for i in idx}
        infos = super()._step_arms(idx, *args)
        if idx.size:
            column = np.zeros((self.num_envs, 2), dtype=np.float32)
            for i, goal in previous.items():
                column[i] = goal
            infos["previous_achieved_goal"], infos["_previous_achieved_goal"] = column, infos["_is_success"]
        return infos


def _stack_infos(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-arm info dicts as one dict of arrays with ``_key`` masks."""
    out: dict[str, Any] = {}
    for i, info in enumerate(infos):
        _put_info(out, i, info, len(infos))
    return out


def _put_info(infos: dict[str, Any], i: int, info: dict[str, Any], count: int) -> None:
    """Write arm ``i``'s info dict into the dict of arrays ``infos`` of ``count`` arms."""
    for key, value in info.items():
        value = np.asarray(value)
        if key not in infos:
            infos[key] = np.zeros((count,) + value.shape, dtype=value.dtype)
            infos[f"_{key}"] = np.zeros(count, dtype=bool)
        infos[key][i] = value
        infos[f"_{key}"][i] = True


def _object_rows(values: Any, mask: np.ndarray) -> np.ndarray:
    """An object array of ``values[i]`` where ``mask``, ``None`` elsewhere (Gymnasium's ``final_obs``)."""
    out = np.full(mask.size, None, dtype=object)
    for i in np.flatnonzero(mask):
        out[i] = {k: v[i] for k, v in values.items()} if isinstance(values, dict) else values[i]
    return out
