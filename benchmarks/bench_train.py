"""What the environment costs inside training: SB3 throughput on HRMAvoid-v0 against a trivial env.

    python benchmarks/bench_train.py [--ppo-steps 40000] [--sac-steps 3000]

The trivial env has the same observation and action spaces and does no work (a constant
observation, zero reward, episodes of the same length), so the ratio of the two rates is
the share of training time that is not the environment. PPO with 8 DummyVecEnv envs, SAC
with one; ``torch.set_num_threads(1)``; the hyperparameters of ``agents/hyperparams``.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import hrm_gym  # noqa: F401  (registers the environments)
from hrm_gym import MAX_EPISODE_STEPS


class Trivial(gym.Env):
    """The spaces of an env, no dynamics."""

    def __init__(self, like: gym.Env) -> None:
        self.observation_space, self.action_space = like.observation_space, like.action_space
        self._obs: np.ndarray = np.zeros(like.observation_space.shape or (), dtype=np.float32)
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode."""
        super().reset(seed=seed)
        self._t = 0
        return self._obs.copy(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One step of nothing."""
        self._t += 1
        return self._obs.copy(), 0.0, False, self._t >= MAX_EPISODE_STEPS, {"is_success": False}


def rate(algo: str, make: Any, steps: int) -> float:
    """Env steps per second of ``algo`` learning for ``steps`` steps on envs from ``make``."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env

    if algo == "ppo":
        venv = make_vec_env(make, n_envs=8, seed=0)
        model: Any = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, seed=0, device="cpu")
    else:
        venv = make_vec_env(make, n_envs=1, seed=0)
        model = SAC("MlpPolicy", venv, batch_size=256, learning_starts=500, train_freq=8, gradient_steps=8)
    t0 = time.perf_counter()
    model.learn(steps)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    """Print both rates and their ratio for PPO and SAC."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ppo-steps", type=int, default=40_000)
    parser.add_argument("--sac-steps", type=int, default=3_000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    like = gym.make("HRMAvoid-v0")
    print("| algorithm | HRMAvoid-v0 [steps/s] | trivial env, same spaces [steps/s] | ratio |")
    print("|---|---|---|---|")
    for algo, steps in (("ppo", args.ppo_steps), ("sac", args.sac_steps)):
        real = rate(algo, lambda: gym.make("HRMAvoid-v0"), steps)
        trivial = rate(algo, lambda: Trivial(like), steps)
        print(f"| {algo} | {real:,.0f} | {trivial:,.0f} | {real / trivial:.2f} |", flush=True)


if __name__ == "__main__":
    main()
