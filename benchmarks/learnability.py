"""Does PPO learn ``HRMAvoid-v0`` without learning to crash? The default reward against the old one.

    python benchmarks/learnability.py [--steps 200000] [--episodes 100] [--env-kwargs JSON] [--new-only]

Trains PPO twice with the same seed, budget and hyperparameters on ``scenario="random"``
(6 links): once with the default reward, once with the earlier distance-only reward
(``-d / R`` a step, 1 per contact, 10 per step within the threshold, an episode that ends
on contact), rebuilt here as a wrapper. Prints success and contact rates of both on the
same evaluation seeds, never used in training. ``--env-kwargs`` (a JSON object, e.g.
``'{"w_progress": 5, "terminate_on_collision": true}'``) changes the default-reward run's
environment, to compare reward weights.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import hrm_gym  # noqa: F401  (registers the environments)
from hrm_gym.env import unwrap

EVAL_SEEDS = range(100_000, 100_100)


class DistanceReward(gym.Wrapper):
    """The reward ``HRMAvoid-v0`` had before: distance a step, a small contact cost, a bonus inside the threshold."""

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Step the env and replace its reward by the old one."""
        obs, _, terminated, truncated, info = self.env.step(action)
        base = unwrap(self.env)
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        reward = -info["distance"] / base.spec_arm.reach - 0.01 * float(a @ a) / a.size
        reward += -1.0 * info["collision"] + 10.0 * info["is_success"]
        return obs, reward, terminated, truncated, info


def make_env(old_reward: bool, env_kwargs: dict[str, Any]) -> gym.Env:
    """The training env: the old reward also ended episodes on contact, as it did then."""
    if old_reward:
        return DistanceReward(gym.make("HRMAvoid-v0", terminate_on_collision=True))
    return gym.make("HRMAvoid-v0", **env_kwargs)


def train(old_reward: bool, steps: int, seed: int, env_kwargs: dict[str, Any]) -> tuple[Any, float]:
    """A PPO model trained for ``steps`` env steps, and the wall time [s]."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    venv = make_vec_env(lambda: make_env(old_reward, env_kwargs), n_envs=8, seed=seed)
    venv = VecNormalize(venv, gamma=0.99)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=256,
        batch_size=256,
        n_epochs=10,
        gae_lambda=0.95,
        gamma=0.99,
        learning_rate=3e-4,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    return model, time.perf_counter() - t0


def evaluate(model: Any, episodes: int) -> dict[str, float]:
    """Success and contact rates on the evaluation seeds, with the default env."""
    env = gym.make("HRMAvoid-v0")
    norm = model.get_vec_normalize_env()
    success = contact = 0
    for seed in list(EVAL_SEEDS)[:episodes]:
        obs, _ = env.reset(seed=seed)
        done, touched = False, False
        while not done:
            action, _ = model.predict(norm.normalize_obs(obs[None]), deterministic=True)
            obs, _, terminated, truncated, info = env.step(action[0])
            touched |= bool(info["collision"])
            done = terminated or truncated
        success += bool(info["is_success"]) and not touched
        contact += touched
    return {"success": success / episodes, "contact": contact / episodes}


def main() -> None:
    """Train both, print one table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=200_000, help="env steps per training")
    parser.add_argument("--episodes", type=int, default=100, help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env-kwargs", type=json.loads, default={}, help="JSON kwargs of the default-reward env")
    parser.add_argument("--new-only", action="store_true", help="skip the run with the old reward")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"PPO, {args.steps} steps, seed {args.seed}, {args.episodes} evaluation episodes (seeds {EVAL_SEEDS.start}+)")
    print("| reward | success | episodes with contact | training wall time |")
    print("|---|---|---|---|")
    for old in (False,) if args.new_only else (False, True):
        model, wall = train(old, args.steps, args.seed, args.env_kwargs)
        res = evaluate(model, args.episodes)
        name = "distance-only (before)" if old else f"default {json.dumps(args.env_kwargs)}"
        print(f"| {name} | {res['success']:.2f} | {res['contact']:.2f} | {wall:.0f} s |", flush=True)


if __name__ == "__main__":
    main()
