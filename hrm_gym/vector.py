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
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike

from hrm_gym import checks
from hrm_gym.env import _INFO_TERMS, HRMAvoidEnv, HRMAvoidGoalEnv, step_ends
from hrm_gym.observe import observe_arms
from hrm_gym.physics import SimBatch
from hrm_gym.reward import REWARD_TERMS, mean_squares, reward_terms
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
        num_threads: Threads that run the arms' physics (Numba's threads, at most its
            ``NUMBA_NUM_THREADS``, the machine's cores by default), each taking the next arm as
            it is free. The physics runs without the GIL, so on a machine with a core to spare 2
            threads step faster; the rest of a step (servo, observations, rewards, resets) stays
            in the calling thread. Every arm's trajectory is the same for any number.
        **kwargs: The arguments of :class:`~hrm_gym.env.HRMAvoidEnv`, the same for every arm
            (no ``render_mode``).

    ``reset(seed=s)`` seeds arm ``i`` with ``s + i``, as ``SyncVectorEnv`` does; a list seeds
    each arm. ``options`` go to every arm's reset. Infos are dicts of arrays with ``_key``
    masks. ``envs`` holds the arms, for reading their state (``call``, ``get_attr`` and
    ``set_attr`` reach them as ``SyncVectorEnv``'s do).
    """

    _env_class: type[HRMAvoidEnv] = HRMAvoidEnv
    _eager = False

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
        self._limit = checks.integer("max_episode_steps", max_episode_steps, 1, None)
        mode = autoreset_mode.value if isinstance(autoreset_mode, AutoresetMode) else autoreset_mode
        self._same_step = checks.choice("autoreset_mode", mode, AUTORESET_MODES) == "SameStep"
        if kwargs.get("render_mode") is not None:
            raise ValueError("render_mode: the vector env does not render; use gym.make for one arm to render")
        kwargs.pop("render_mode", None)
        self._arms = [self._env_class(**kwargs) for _ in range(self.num_envs)]
        for env in self._arms:
            env.set_episode_limit(self._limit)
        first = self._arms[0]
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
        self._every = np.arange(self.num_envs)
        self._n_links = n
        self._rows = np.zeros((self.num_envs, n, 6))
        self._servo = np.zeros((self.num_envs, n))
        self._targets = np.zeros((self.num_envs, 2))
        self._distance = np.zeros(self.num_envs)
        self._ee = np.zeros((self.num_envs, 2))
        self._still = np.ones(self.num_envs, dtype=bool)
        self._touches = np.zeros(self.num_envs, dtype=np.int64)
        self._settings = [(env.task, env.physics) for env in self._arms]
        self._uniform = True
        #: The last step's arms and what it read of them, written into the arms' envs when read (see ``envs``).
        self._unsynced: tuple[list[int], np.ndarray, np.ndarray, np.ndarray, list[float], list[float]] | None = None
        #: Whether every step writes the arms' envs at once: their observation or goals need them.
        self._extra = bool({"joints", "command_ee", "approach", "circle_clearance"} & set(first.layout.slices))
        self._eager = self._eager or self._extra
        self._batch: SimBatch | None = None

    @property
    def envs(self) -> list[HRMAvoidEnv]:
        """The arms' envs, for reading their state (up to date with the last step)."""
        self._sync_arms()
        return self._arms

    def _sync_arms(self) -> None:
        """Write the last step's state into the envs of the arms it stepped."""
        if self._unsynced is None:
            return
        arms, q, speeds, points, clear, far = self._unsynced
        self._unsynced = None
        elapsed, touches, flat = self._elapsed.tolist(), self._touches.tolist(), self._flat
        for j, i in enumerate(arms):
            env = self._arms[i]
            env._q, env._speeds, env._points = q[j], speeds[j], points[j]
            env._clearance, env._distance, env._obs = clear[j], far[j], flat[i].copy()
            env._t, env._contacts = elapsed[i], touches[i]

    # ------------------------------------------------------------------ api
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset every arm: seed ``s`` gives arm ``i`` the seed ``s + i``.

        ``options["reset_mask"]``, a boolean array of ``num_envs`` with at least one ``True``
        (Gymnasium's), resets only those arms, each with its seed, and leaves the others as they
        are; the observations are all arms', the infos the reset arms'.
        """
        seeds = self._seeds(seed)
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            options = dict(options)
            mask = self._reset_mask(options.pop("reset_mask"))
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask).tolist():
            _put_info(infos, i, self._reset_arm(i, seeds[i], options), self.num_envs)
        self._elapsed[mask] = 0
        self._ended[mask] = False
        return self._observations(), infos

    def _reset_mask(self, mask: Any) -> np.ndarray:
        if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (self.num_envs,)):
            raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape ({self.num_envs},)")
        if not mask.any():
            raise ValueError("options['reset_mask'] must reset at least one arm (one True)")
        return mask

    def step(self, actions: ArrayLike) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every arm (an arm whose episode ended the step before is reset instead, in ``NextStep`` mode)."""
        a = self._check_actions(actions)
        count = self.num_envs
        rewards = np.zeros(count)
        terminated = np.zeros(count, dtype=bool)
        reset_infos: dict[int, dict[str, Any]] = {}
        if self._ended.any():
            for i in np.flatnonzero(self._ended).tolist():
                reset_infos[i] = self._reset_arm(i, None, None)
                self._elapsed[i] = 0
            idx = np.flatnonzero(~self._ended)
        else:
            idx = self._every
        sel = idx if reset_infos else slice(None)  # the stepped arms, as a view where they are all
        contacts = np.zeros(count, dtype=np.int64)
        d_prev, control = np.zeros(count), np.zeros(count)
        self._step_sims(idx, a, contacts, d_prev, control)
        self._elapsed[sel] += 1
        infos = self._step_arms(idx, contacts, d_prev, control, rewards, terminated)
        truncated = np.zeros(count, dtype=bool)
        truncated[sel] = self._elapsed[sel] >= self._limit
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
        envs, batch = self._arms, self._batch
        if batch is None or any(
            env._sim is not sim or env.task is not task or env.physics is not physics
            for env, sim, (task, physics) in zip(envs, batch.sims, self._settings)
        ):  # an arm has a new simulation, or new settings (set_attr), since the last step
            batch = self._refresh()
        chosen = None if idx.size == self.num_envs else idx
        sel = slice(None) if chosen is None else idx
        rows = a[sel]
        first = envs[0]
        if self._uniform:
            scale = first.max_delta if first._position else first.physics.max_speed
            batch.command(chosen, rows, scale, first.control)
        else:  # an arm whose settings were changed since (set_attr)
            for i in idx.tolist():
                envs[i]._act(a[i])
        contacts[sel] = batch.step(chosen, self.num_threads)
        control[sel] = mean_squares(rows)
        d_prev[sel] = self._distance[sel]  # a target that stays: the distance the last step left
        if self._still.all():
            return
        for i in idx[~self._still[idx]].tolist():  # a moving target: its step, then the distance from where it is now
            env = envs[i]
            env._t = int(self._elapsed[i])
            env._advance_target()
            ee, target = self._ee[i], env.target
            self._targets[i] = target
            d_prev[i] = math.hypot(target[0] - ee[0], target[1] - ee[1])

    def _refresh(self) -> SimBatch:
        """The arms' simulations as one batch made anew, and their settings noted (are they all the first's?)."""
        sims = [env._sim for env in self._arms]
        if any(sim is None for sim in sims):
            raise RuntimeError("call reset() before step()")
        self._batch = SimBatch(sims)  # type: ignore[arg-type]
        self._settings = [(env.task, env.physics) for env in self._arms]
        first = self._arms[0]
        same = (first.max_delta, first.physics.max_speed, first.control)
        self._uniform = all((env.max_delta, env.physics.max_speed, env.control) == same for env in self._arms)
        return self._batch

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
        """Close every arm."""
        for env in self.envs:
            env.close()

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
        self._sync_arms()  # the last step's state of the others, before this arm's is new
        env = self._arms[i]
        _, info = env.reset(seed=seed, options=options)
        k = env.obstacles.shape[0]
        self._circles[i] = 0.0
        self._circles[i, :k] = env.obstacles
        self._n_circles[i] = k
        self._blocks[i] = env._obstacle_block
        self._flat[i] = env._flat_observation()
        self._targets[i] = env.target
        self._distance[i], self._ee[i] = env._distance, env._points[-1]
        self._still[i] = env._path is None
        self._touches[i] = 0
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
        infos: dict[str, Any] = {}
        if not idx.size:
            return infos
        first = self._arms[0]
        every = idx.size == self.num_envs  # no arm was reset: whole arrays, no copies
        sel = slice(None) if every else idx
        if every:
            rows, servo, targets, flat = self._rows, self._servo, self._targets, self._flat
            circles, n_circles, blocks = self._circles, self._n_circles, self._blocks
        else:
            n = self._n_links
            rows, servo = np.empty((idx.size, n, 6)), np.empty((idx.size, n))
            targets, flat = self._targets[idx], np.empty((idx.size, first.layout.size), dtype=np.float32)
            circles, n_circles, blocks = self._circles[idx], self._n_circles[idx], self._blocks[idx]
        batch = self._batch
        assert batch is not None  # made by _step_sims
        batch.read(None if every else idx, rows, servo)
        q, speeds, points, clearance = observe_arms(
            rows, servo, targets, circles, n_circles, blocks, flat, first._offsets, first._scales
        )
        ee, aims = points[:, -1].tolist(), targets.tolist()
        far = [math.hypot(t[0] - e[0], t[1] - e[1]) for t, e in zip(aims, ee)]
        distance = np.array(far)
        if not every:
            self._flat[idx] = flat
        self._distance[sel], self._ee[sel] = distance, points[:, -1]
        steps_left = self._limit - self._elapsed[sel]
        collision, ended, cost = step_ends(
            first.task, first._reward, contacts[sel], clearance, distance, self._still[sel], steps_left
        )
        self._touches[sel] += collision
        self._unsynced = (idx.tolist(), q, speeds, points, clearance.tolist(), far)
        if self._eager:
            self._sync_arms()
            if self._extra:
                for i in idx.tolist():
                    self._flat[i] = self._arms[i]._flat_observation()  # the layout's blocks beyond the base ones
        terms = self._terms(idx, d_prev[sel], distance, control[sel], cost)
        total = terms["progress"] + terms["success"] + terms["time"] + terms["control"] + terms["collision"]
        rewards[sel] = total
        terminated[sel] = ended
        values = {
            "is_success": distance <= first.success_threshold,
            "collision": collision,
            "cost": collision * 1.0,
            "clearance": clearance,
            "distance": distance,
            "contacts": self._touches[sel].copy(),
        }
        values.update({_INFO_TERMS[k]: np.asarray(v, dtype=np.float64) for k, v in terms.items()})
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
        self, idx: np.ndarray, d_prev: np.ndarray, distance: np.ndarray, control: np.ndarray, cost: np.ndarray
    ) -> dict[str, np.ndarray]:
        """The reward terms of the stepped arms ``idx``."""
        first = self._arms[0]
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
    _eager = True  # the goals are read off the arms' envs

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        super().__init__(num_envs, **kwargs)
        self._goals = np.zeros((self.num_envs, 2, 2), dtype=np.float32)  # achieved, desired

    def compute_reward(self, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any) -> np.ndarray:
        """The goal env's :meth:`~hrm_gym.env.HRMAvoidGoalEnv.compute_reward`."""
        goal_env = self._arms[0]
        assert isinstance(goal_env, HRMAvoidGoalEnv)
        return goal_env.compute_reward(achieved_goal, desired_goal, info)

    def _terms(
        self, idx: np.ndarray, d_prev: np.ndarray, distance: np.ndarray, control: np.ndarray, cost: np.ndarray
    ) -> dict[str, np.ndarray]:
        del d_prev, distance
        goal_envs = [env for env in (self._arms[i] for i in idx.tolist()) if isinstance(env, HRMAvoidGoalEnv)]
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
        goals = np.stack([np.stack(env._goals()) for env in self._arms if isinstance(env, HRMAvoidGoalEnv)])
        return {"observation": self._flat.copy(), "achieved_goal": goals[:, 0], "desired_goal": goals[:, 1]}

    def _step_arms(self, idx: np.ndarray, *args: Any) -> dict[str, Any]:
        previous = {int(i): self._arms[i]._previous_goal.copy() for i in idx}
        infos = super()._step_arms(idx, *args)
        if idx.size:
            column = np.zeros((self.num_envs, 2), dtype=np.float32)
            for i, goal in previous.items():
                column[i] = goal
            infos["previous_achieved_goal"], infos["_previous_achieved_goal"] = column, infos["_is_success"]
        return infos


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
