"""Environment benchmark: prints medians and ratios, all measured in one run.

    python benchmarks/bench_env.py [--quick]

Env steps/s for n = 6, 12, 30 in one process (``step()`` calls; resets timed apart),
against a bare pymunk loop stepping the same bodies with the same substeps and servo law
(``ArmSim.step`` alone), and the ratio; then ``gym.make_vec`` with two workers, sync and
async (resets included there, as the vector env resets itself).
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from hrm_gym.env import unwrap
from hrm_gym.physics import ArmSim
from hrm_gym.scenarios import make_scene


def env_rate(n: int, steps: int) -> tuple[float, float]:
    """``step()`` calls per second of ``gym.make("HRMAvoid-v0")`` under random actions, and ``reset()`` [ms].

    The median ``reset()`` time is timed apart: random actions end episodes early.
    """
    env = gym.make("HRMAvoid-v0", n_links=n, link_length=0.6 / n, link_width=min(0.02, 0.3 / n))
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n)).astype(np.float32)
    stepping, resets = 0.0, []
    for a in actions:
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        stepping += time.perf_counter() - t0
        if term or trunc:
            t0 = time.perf_counter()
            env.reset()
            resets.append(time.perf_counter() - t0)
    return steps / stepping, 1e3 * statistics.median(resets) if resets else float("nan")


def bare_rate(n: int, steps: int) -> float:
    """Steps per second of the same pymunk bodies, substeps and servo, with no env around them.

    A new scene (not timed) follows every contact, as the env's episode ends there: steps
    in contact take more solver iterations.
    """
    env = gym.make("HRMAvoid-v0", n_links=n, link_length=0.6 / n, link_width=min(0.02, 0.3 / n))
    env.reset(seed=0)
    base = unwrap(env)
    rng = np.random.default_rng(0)

    def fresh() -> ArmSim:
        scene = make_scene("random", base.spec_arm, rng)
        return ArmSim(base.spec_arm, scene.obstacles, scene.q0, base.physics)

    sim = fresh()
    deltas = np.random.default_rng(0).uniform(-1, 1, (steps, n)) * base.max_delta
    stepping = 0.0
    for d in deltas:
        t0 = time.perf_counter()
        sim.command(sim.targets + d, "position")
        contacts = sim.step()
        stepping += time.perf_counter() - t0
        if contacts:
            sim = fresh()
    return steps / stepping


def vec_rate(steps: int, mode: str) -> float:
    """Env steps per second (summed over 2 workers) of ``gym.make_vec``."""
    envs = gym.make_vec("HRMAvoid-v0", num_envs=2, vectorization_mode=mode)
    envs.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 2, 6)).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        envs.step(a)
    rate = 2 * steps / (time.perf_counter() - t0)
    envs.close()
    return rate


def main() -> None:
    """Print one line per arm size, then the vector-env lines."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer steps, for a smoke run")
    args = parser.parse_args()
    steps, reps = (1000, 1) if args.quick else (4000, 3)
    for n in (6, 12, 30):
        runs = [env_rate(n, steps) for _ in range(reps)]
        env, reset_ms = statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)
        bare = statistics.median(bare_rate(n, steps) for _ in range(reps))
        print(
            f"n={n:2d}  env {env:8.0f} steps/s   bare pymunk loop {bare:8.0f} steps/s   env/bare {env / bare:.2f}"
            f"   reset {reset_ms:5.1f} ms"
        )
    for mode in ("sync", "async"):
        print(f"make_vec {mode:5s}, 2 envs, n=6: {vec_rate(steps, mode):8.0f} steps/s")


if __name__ == "__main__":
    main()
