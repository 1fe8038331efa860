"""Environment benchmark: prints medians and ratios, all measured in one run.

    python benchmarks/bench_env.py [--quick] [--n-links 6 12 30 64] [--arms 16 64] [--out docs/results/speed]

Env steps/s for each arm (reach 0.6 m) in one process (``step()`` calls; resets timed apart),
with the default observation and with ``observe_links=True``, beside a bare pymunk loop of the
same arm in the same scene (:func:`hrm_gym.physics.time_bare_loop`: motor rates written, the
base substeps of ``Space.step``, nothing else) and their ratio; the share of the env's time in
the simulation's step (``ArmSim.step``: servo, substep choice, pymunk, projection; the rest
is the env's own work: action check, kinematics, clearance, reward, observation, wrappers),
``reset()`` and the physics steps per control step. Then the native vector env of ``--arms``
arms, on one thread and with its physics on two, against as many single envs in Gymnasium's
``SyncVectorEnv``, stepped by turns (resets included, as a vector env resets itself), and
``AsyncVectorEnv`` with two workers. ``--out`` also writes
the figures as ``env.csv``, ``coiled.csv`` and ``vector.csv`` there (``python -m
baselines.report`` makes the documentation's speed tables of them).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from baselines.results import write_csv_tables
from hrm_gym.env import unwrap
from hrm_gym.physics import ArmSim, PhysicsConfig, time_bare_loop
from hrm_gym.soak import arm_for

#: Steps the env and the bare loop each run before the other takes its turn.
TURN = 200


def env_rate(n: int, steps: int, observe_links: bool = False) -> tuple[float, float, float, float, float]:
    """Env ``step()`` calls per second, the bare loop's rate, the share in ``ArmSim.step``, ``reset()`` [ms], substeps.

    ``gym.make("HRMAvoid-v0")`` under random actions. The median ``reset()`` time is timed
    apart: random actions end episodes early. The bare loop runs the same number of control
    steps on a simulation of the first scene, with random motor rates; the two take turns,
    :data:`TURN` steps each, so that the machine's drift falls on both alike.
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
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, n)).astype(np.float32)
    env.reset(seed=0)
    for a in actions[:20]:  # compiled kernels load on their first call
        env.step(a)
    env.reset(seed=0)
    base = unwrap(env)
    scene = base.scene
    assert scene is not None
    sim = ArmSim(base.spec_arm, scene.obstacles, scene.q0, base.physics)
    rates = rng.uniform(-1, 1, (steps, n)) * base.physics.max_speed
    stepping, bare_time, resets = 0.0, 0.0, []
    ArmSim.step = timed  # type: ignore[method-assign,assignment]
    try:
        for start in range(0, steps, TURN):
            for a in actions[start : start + TURN]:
                t0 = time.perf_counter()
                _, _, term, trunc, _ = env.step(a)
                stepping += time.perf_counter() - t0
                if term or trunc:
                    t0 = time.perf_counter()
                    env.reset()
                    resets.append(time.perf_counter() - t0)
            bare_time += time_bare_loop(sim, rates[start : start + TURN])
    finally:
        ArmSim.step = original  # type: ignore[method-assign]
    bare = steps / bare_time
    reset_ms = 1e3 * statistics.median(resets) if resets else float("nan")
    return steps / stepping, bare, simulating[0] / stepping, reset_ms, substeps[0] / steps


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


def vector_rates(arms: int, rounds: int, steps: int = 20) -> dict[str, float]:
    """Env steps per second, summed over the arms, of ``gym.make_vec`` in each way to step ``arms`` arms (6 links).

    ``SyncVectorEnv`` over single envs, the native vector env, and the native vector env with its
    physics on two threads, stepped by turns, ``steps`` steps each for ``rounds`` rounds (the
    first not counted), so that the machine's drift falls on all three alike.
    """
    ways: dict[str, dict[str, Any]] = {
        "sync": {"vectorization_mode": "sync"},
        "native": {"vectorization_mode": "vector_entry_point"},
        "native_2_threads": {"vectorization_mode": "vector_entry_point", "num_threads": 2},
    }
    envs = {name: gym.make_vec("HRMAvoid-v0", num_envs=arms, **kwargs) for name, kwargs in ways.items()}
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, arms, 6)).astype(np.float32)
    spent = dict.fromkeys(envs, 0.0)
    for env in envs.values():
        env.reset(seed=0)
    for turn in range(rounds + 1):
        for name, env in envs.items():
            # Numba's OpenMP threads spin a few milliseconds after their last parallel loop before
            # they sleep; the pause keeps them off the next way's turn.
            time.sleep(0.02)
            t0 = time.perf_counter()
            for a in actions:
                env.step(a)
            if turn:
                spent[name] += time.perf_counter() - t0
    for env in envs.values():
        env.close()
    return {name: rounds * steps * arms / seconds for name, seconds in spent.items()}


def async_rate(steps: int) -> float:
    """Env steps per second, summed over the arms, of ``AsyncVectorEnv`` with two workers (6 links)."""
    envs = gym.make_vec("HRMAvoid-v0", num_envs=2, vectorization_mode="async")
    envs.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 2, 6)).astype(np.float32)
    for a in actions[:5]:
        envs.step(a)
    t0 = time.perf_counter()
    for a in actions:
        envs.step(a)
    rate = 2 * steps / (time.perf_counter() - t0)
    envs.close()
    return rate


def main() -> None:
    """Print one line per arm size, the coiled-motion lines, then the vector-env lines."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer steps, for a smoke run")
    parser.add_argument("--n-links", type=int, nargs="+", default=[6, 12, 30, 64])
    parser.add_argument("--arms", type=int, nargs="+", default=[16, 64], help="arms of the vector envs")
    parser.add_argument("--out", type=Path, help="folder to write env.csv, coiled.csv and vector.csv to")
    args = parser.parse_args()
    if any(n < 2 or n > 64 for n in args.n_links) or any(a < 1 for a in args.arms):
        parser.error("--n-links must be within 2..64 and --arms at least 1")
    steps, reps = (1000, 1) if args.quick else (4000, 3)
    tables: dict[str, list[dict[str, Any]]] = {"env": [], "coiled": [], "vector": []}
    for n in args.n_links:
        for links in (False, True):
            runs = [env_rate(n, steps, links) for _ in range(reps)]
            env, bare, share, reset_ms, sub = (statistics.median(r[i] for r in runs) for i in range(5))
            label = "observe_links" if links else "default"
            row = {"n_links": n, "observation": label, "env": round(env), "bare": round(bare)}
            row.update(ratio=round(env / bare, 2), armsim_share=round(share, 2), reset_ms=round(reset_ms, 2))
            tables["env"].append({**row, "substeps": round(sub, 1)})
            print(
                f"n={n:2d} {label:13s}  env {env:7.0f} steps/s   bare pymunk loop {bare:7.0f}   "
                f"ratio {env / bare:4.2f}   in ArmSim.step {share:4.0%}   reset {reset_ms:5.2f} ms   "
                f"substeps {sub:5.1f}",
                flush=True,
            )
    for n in args.n_links:
        motions = [fast_motion(n) for _ in range(reps)]
        ms, sub, made = (statistics.median(m[i] for m in motions) for i in range(3))
        tables["coiled"].append({"n_links": n, "ms": round(ms, 2), "substeps": round(sub, 1), "turned": round(made, 2)})
        print(
            f"n={n:2d} coiled, its first half turning fast: {ms:6.2f} ms a control step   substeps {sub:5.1f}   "
            f"turned {made:4.0%} of the command"
        )
    rounds = 10 if args.quick else 60
    for arms in args.arms:
        rate = vector_rates(arms, rounds)
        sync, native, threaded = rate["sync"], rate["native"], rate["native_2_threads"]
        tables["vector"].append(
            {
                "arms": arms,
                "native": round(native),
                "native_2_threads": round(threaded),
                "sync": round(sync),
                "ratio": round(native / sync, 2),
                "ratio_2_threads": round(threaded / sync, 2),
            }
        )
        print(
            f"{arms:3d} arms, n=6: SyncVectorEnv {sync:7.0f} steps/s   native vector env {native:7.0f} "
            f"(ratio {native / sync:4.2f})   with 2 threads {threaded:7.0f} (ratio {threaded / sync:4.2f})",
            flush=True,
        )
    print(f"AsyncVectorEnv, 2 workers, n=6: {async_rate(steps):7.0f} steps/s")
    if args.out is not None:
        write_csv_tables(args.out, tables)


if __name__ == "__main__":
    main()
