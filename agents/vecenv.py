"""An SB3 ``VecEnv`` over the native vector env: many arms in one process for SB3's algorithms.

``ArmsVecEnv("HRMAvoid-v0", n_envs=16, seed=0, env_kwargs={...})`` steps its arms as one
:class:`hrm_gym.vector.HRMAvoidVectorEnv` (``SameStep`` autoreset) and speaks SB3's protocol:
``done`` for an ended episode, ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]``, the ending step's own info (``is_success``, ``contacts``)
for ``VecMonitor`` and ``EvalCallback``. Arm ``i`` of a seed ``s`` has the seed ``s + i``, as
SB3's ``make_vec_env`` gives its envs, so a run's episodes equal those of a ``DummyVecEnv`` of
the same seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

import hrm_gym  # noqa: F401  (registers the environments)
from hrm_gym.vector import HRMAvoidVectorEnv

__all__ = ["ArmsVecEnv"]


class ArmsVecEnv(VecEnv):
    """SB3's ``VecEnv`` over ``n_envs`` arms of one native vector env.

    Args:
        env_id: ``"HRMAvoid-v0"`` or ``"HRMAvoidGoal-v0"``.
        n_envs: Number of arms.
        seed: Seed of the first reset (arm ``i`` gets ``seed + i``); ``None`` for none.
        env_kwargs: Arguments of the env, the same for every arm.
        max_episode_steps: The time limit of every arm.
        num_threads: Threads that run the arms' physics (see :class:`~hrm_gym.vector.HRMAvoidVectorEnv`).
    """

    def __init__(
        self,
        env_id: str = "HRMAvoid-v0",
        n_envs: int = 1,
        seed: int | None = None,
        env_kwargs: dict[str, Any] | None = None,
        max_episode_steps: int | None = None,
        num_threads: int = 1,
    ) -> None:
        kwargs: dict[str, Any] = {"autoreset_mode": "SameStep", "num_threads": num_threads, **(env_kwargs or {})}
        if max_episode_steps is not None:
            kwargs["max_episode_steps"] = max_episode_steps
        venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
        if not isinstance(venv.unwrapped, HRMAvoidVectorEnv):
            raise ValueError(f"env_id must be an HRMAvoid id with a native vector env, got {env_id!r}")
        self.venv: HRMAvoidVectorEnv = venv.unwrapped
        super().__init__(n_envs, self.venv.single_observation_space, self.venv.single_action_space)
        if seed is not None:
            self.seed(seed)
        self._actions: np.ndarray | None = None

    @property
    def envs(self) -> list[gym.Env]:
        """The arms' envs (as ``DummyVecEnv.envs``: for reading an arm's state)."""
        return list(self.venv.envs)

    def reset(self) -> VecEnvObs:
        """Reset every arm, with the seeds and options set since the last reset."""
        options = self._options[0] or None
        obs, infos = self.venv.reset(seed=list(self._seeds), options=options)
        self.reset_infos = _info_list(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the actions for :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every arm; an ended episode restarts at once, its last observation in its info."""
        if self._actions is None:
            raise RuntimeError("call step_async(actions) before step_wait()")
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        final = infos.get("final_info")  # every arm's info of this step, before any reset
        out = _info_list(final if final is not None else infos, self.num_envs)
        for i in range(self.num_envs):
            out[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if dones[i]:
                out[i]["terminal_observation"] = infos["final_obs"][i]
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        """Close the arms."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """``attr_name`` of the arms ``indices``."""
        return [getattr(self.venv.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` on the arms ``indices``."""
        for i in self._get_indices(indices):
            setattr(self.venv.envs[i], attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list:
        """Call ``method_name`` on the arms ``indices``."""
        return [
            getattr(self.venv.envs[i], method_name)(*method_args, **method_kwargs) for i in self._get_indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """No arm is wrapped."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """The arms are not rendered."""
        return [None for _ in range(self.num_envs)]


def _info_list(infos: dict[str, Any], count: int) -> list[dict[str, Any]]:
    """A Gymnasium vector env's dict of arrays as SB3's list of per-env dicts (scalars as Python numbers)."""
    out: list[dict[str, Any]] = [{} for _ in range(count)]
    for key, values in infos.items():
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        mask = infos.get(f"_{key}")
        arms = range(count) if mask is None else np.flatnonzero(mask).tolist()
        if isinstance(values, np.ndarray) and values.ndim == 1 and values.dtype != object:
            items = values.tolist()  # Python numbers, as .item() gives them, in one call
            for i in arms:
                out[i][key] = items[i]
            continue
        for i in arms:
            value = values[i]
            out[i][key] = value.item() if isinstance(value, np.generic) else value
    return out
