"""SB3's hindsight replay buffer, storing of each transition's info only what ``compute_reward`` reads.

``HRMAvoidGoal-v0``'s ``compute_reward`` needs three entries of a transition's info (the
previous achieved goal and the goal-free reward terms), so SB3's ``HerReplayBuffer`` needs
``copy_info_dict=True``, and then deep-copies every sampled transition's whole info dict (a
dozen diagnostics, arrays among them). :class:`LeanHerReplayBuffer` keeps those three as plain
floats (and ``TimeLimit.truncated``, which the replay buffer reads itself) in a dict that is
never changed once made, so that the buffer's deep copy of it is the dict itself. In an rl-zoo3
YAML, where ``replay_buffer_class`` is evaluated as Python:
``replay_buffer_class: "__import__('agents.her').her.LeanHerReplayBuffer"``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3 import HerReplayBuffer

__all__ = ["LeanHerReplayBuffer", "RewardInfo", "REWARD_INFO_KEYS", "lean_info"]

#: What ``HRMAvoidGoalEnv.compute_reward`` reads from a transition's info.
REWARD_INFO_KEYS = ("previous_achieved_goal", "reward_control", "reward_collision")


class RewardInfo(dict):
    """The few info entries a stored transition keeps; nothing changes it after it is made, so a deep copy is itself."""

    def __deepcopy__(self, memo: dict[int, Any]) -> RewardInfo:
        return self

    def __setitem__(self, key: str, value: Any) -> None:
        raise TypeError("a stored transition's info is not changed")


class LeanHerReplayBuffer(HerReplayBuffer):
    """``HerReplayBuffer`` that stores only :data:`REWARD_INFO_KEYS` of each info, as floats (see the module)."""

    def add(  # type: ignore[override]
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store the transitions with their infos cut down to what the reward and the buffer read."""
        super().add(obs, next_obs, action, reward, done, [lean_info(info) for info in infos])


def lean_info(info: dict[str, Any]) -> RewardInfo:
    """The entries of ``info`` that ``compute_reward`` and SB3's replay buffer read, as Python floats and tuples."""
    out: dict[str, Any] = {"TimeLimit.truncated": bool(info.get("TimeLimit.truncated", False))}
    for key in REWARD_INFO_KEYS:
        if key in info:
            value = np.asarray(info[key], dtype=np.float64)
            out[key] = float(value) if value.ndim == 0 else tuple(value.tolist())
    return RewardInfo(out)
