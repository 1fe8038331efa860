"""Environment benchmark: prints medians and ratios, all measured in one run.

    python benchmarks/bench_env.py [--quick] [--n-links 6 12 30 64]

Env steps/s for each arm (reach 0.6 m) in one process (``step()`` calls; resets timed apart), with
the default observation and with ``observe_links=True``, the share of that time in the
simulation's step (``ArmSim.step``: servo, substep choice, pymunk, projection; the rest is
the env's own work: action check, kinematics, clearance, reward, observation, wrappers) and
the physics steps per control step; then ``gym.make_vec`` with two workers, sync and async
(resets included there, as the vector env resets itself).
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from hrm_gym.physics import ArmSim, PhysicsConfig
from hrm_gym.soak import arm_for


def env_rate(n: int, steps: int, observe_links: bool = False) -> tuple[float, float, float, float]:
    """Env ``step()`` calls per second, the share of that time in ``ArmSim.step``, ``reset()`` [ms], mean substeps.

    ``gym.make("HRMAvoid-v0")`` under random actions. The median ``reset()`` time is timed
    apart: random actions end episodes early. ``observe_links`` adds the link geometry
    blocks to the observation.
    """
    simulating, substeps = [0.0], [0]
    original = ArmSim.step

    def timed(sim: ArmSim) -> int:
        t0 = time.perf_counter()
        contacts = original(sim)
        simulating[0] += time.perf_counter() - t0
        substeps[0] += getattr(sim, "last_substeps", sim.config.substeps)
        return contacts

    arm: dict[str, Any] = {"n_links": n, "link_length": 0.6 / n, "link_width": min(0.02, 0.3 / n)}
    env = gym.make("HRMAvoid-v0", observe_links=observe_links, **arm)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n)).astype(np.float32)
    stepping, resets = 0.0, []
    ArmSim.step = timed  # type: ignore[method-assign,assignment]
    try:
        for a in actions:
            t0 = time.perf_counter()
            _, _, term, trunc, _ = env.step(a)
            stepping += time.perf_counter() - t0
            if term or trunc:
                t0 = time.perf_counter()
                env.reset()
                resets.append(time.perf_counter() - t0)
    finally:
        ArmSim.step = original  # type: ignore[method-assign]
    reset_ms = 1e3 * statistics.median(resets) if resets else float("nan")
    return steps / stepping, simulating[0] / stepping, reset_ms, substeps[0] / steps


def fast_motion(n: int, steps: int = 40) -> tuple[float, float, float]:
    """Milliseconds per control step, mean substeps, and the share of the commanded turn the joints made.

    The arm of :func:`hrm_gym.soak.arm_for` coiled (every joint but the base at 5.1 rad / n),
    every joint of its first half at 12 / n rad/s (at most 1), half a second each way, in velocity
    control: a fast motion beside itself, whose link-point speeds ask for finer physics steps.
    """
    spec = arm_for(n)
    q0 = np.r_[0.0, np.full(n - 1, 5.1 / n)]
    sim = ArmSim(spec, np.zeros((0, 3)), q0, PhysicsConfig.for_arm(spec))
    rates = np.r_[np.full(n // 2, min(1.0, 12.0 / n)), np.zeros(n - n // 2)]  # 1 rad/s: the default max_speed
    t0, count, made = time.perf_counter(), 0, 0.0
    for k in range(steps):
        command = rates if k % 10 < 5 else -rates
        q = sim.joint_angles()
        sim.command(command, "velocity")
        sim.step()
        count += getattr(sim, "last_substeps", sim.config.substeps)
        made += float((sim.joint_angles() - q)[: n // 2] @ command[: n // 2]) / float(command @ command)
    return 1e3 * (time.perf_counter() - t0) / steps, count / steps, made / (steps * sim.config.control_period)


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
    parser.add_argument("--n-links", type=int, nargs="+", default=[6, 12, 30, 64])
    args = parser.parse_args()
    steps, reps = (1000, 1) if args.quick else (4000, 3)
    for n in args.n_links:
        for links in (False, True):
            runs = [env_rate(n, steps, links) for _ in range(reps)]
            env, share = statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)
            reset_ms = statistics.median(r[2] for r in runs)
            sub = statistics.median(r[3] for r in runs)
            label = "observe_links" if links else "default      "
            print(
                f"n={n:2d} {label}  env {env:8.0f} steps/s   of it in ArmSim.step {share:4.0%}   "
                f"reset {reset_ms:5.1f} ms   substeps {sub:5.1f}",
                flush=True,
            )
    for n in args.n_links:
        motions = [fast_motion(n) for _ in range(reps)]
        ms, sub, made = (statistics.median(m[i] for m in motions) for i in range(3))
        print(
            f"n={n:2d} coiled, its first half turning fast: {ms:6.2f} ms a control step   substeps {sub:5.1f}   "
            f"turned {made:4.0%} of the command"
        )
    for mode in ("sync", "async"):
        print(f"make_vec {mode:5s}, 2 envs, n=6: {vec_rate(steps, mode):8.0f} steps/s")


if __name__ == "__main__":
    main()
