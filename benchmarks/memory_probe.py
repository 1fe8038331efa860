"""Peak memory of the ELM expert on long arms: one process, a few ``random`` scenes.

    python benchmarks/memory_probe.py [--n-links 64] [--episodes 2] [--obstacles 5]

Prints the peak resident memory of this process (``getrusage``) after each episode, with the
episode's result and wall time. Run it under ``ulimit -v`` to be safe on a shared machine.
"""

from __future__ import annotations

import argparse
import resource
import time

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from baselines.expert import ELMExpert
from hrm_gym.soak import arm_for


def main() -> None:
    """Run the episodes and print the peaks."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n-links", type=int, default=64)
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--obstacles", type=int, default=5)
    args = parser.parse_args()
    spec = arm_for(args.n_links)
    env = gym.make(
        "HRMAvoid-v0",
        n_links=spec.n_links,
        link_length=spec.link_length,
        link_width=spec.link_width,
        n_obstacles=args.obstacles,
    )
    expert = ELMExpert(env)
    for seed in range(args.episodes):
        obs, _ = env.reset(seed=seed)
        t0, start, done, steps, touched = time.perf_counter(), True, False, 0, False
        info: dict = {}
        while not done:
            action, _ = expert.predict(obs, episode_start=np.array([start]))
            obs, _, terminated, truncated, info = env.step(action)
            start, done, steps = False, terminated or truncated, steps + 1
            touched |= bool(info["collision"])
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(
            f"n={args.n_links} seed={seed}: success={info['is_success']} contact={touched} steps={steps} "
            f"{time.perf_counter() - t0:.1f} s, peak memory so far {peak:.0f} MiB",
            flush=True,
        )


if __name__ == "__main__":
    main()
