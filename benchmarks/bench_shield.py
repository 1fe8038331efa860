"""Safety-shield benchmark: episodes with contact and time per decision, without and with the shield.

    python benchmarks/bench_shield.py [--quick]

A policy that sends one random constant action a whole episode (a fresh one per scene)
drives into whatever lies in its way. On the same ``random`` scenes and actions, for
each arm and control mode, it runs bare and behind :class:`~baselines.shield.ShieldedPolicy`;
printed: the episodes with contact of each, the share of steps the shield changed, the
median time the shield adds to a decision, and the median env step beside it for scale.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from baselines.evaluate import ARMS
from baselines.shield import ShieldedPolicy


class ConstantPolicy:
    """One action, whatever the observation."""

    def __init__(self, action: np.ndarray) -> None:
        self.action = action.astype(np.float32)

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        """The action."""
        return self.action.copy(), state


def episode(policy: Any, env: gym.Env, seed: int) -> tuple[bool, list[float], list[float]]:
    """Whether the episode touched, and the time of each decision and of each env step [s]."""
    obs, _ = env.reset(seed=seed)
    touched = done = False
    decisions, steps = [], []
    while not done:
        t0 = time.perf_counter()
        action, _ = policy.predict(obs, deterministic=True)
        t1 = time.perf_counter()
        obs, _, terminated, truncated, info = env.step(action)
        decisions.append(t1 - t0)
        steps.append(time.perf_counter() - t1)
        touched |= bool(info["collision"])
        done = terminated or truncated
    return touched, decisions, steps


def measure(n_links: int, control: str, scenes: int) -> dict[str, float]:
    """Contacts, shield share and decision times of the bare and the shielded policy."""
    env = gym.make("HRMAvoid-v0", control=control, **ARMS[n_links])
    rng = np.random.default_rng(0)
    bare_contacts = shielded_contacts = changed = decided = 0
    shield_times: list[float] = []
    step_times: list[float] = []
    for seed in range(scenes):
        policy = ConstantPolicy(rng.uniform(-1.0, 1.0, n_links))
        touched, _, steps = episode(policy, env, seed)
        bare_contacts += touched
        step_times += steps
        shielded = ShieldedPolicy(policy, env)
        touched, decisions, _ = episode(shielded, env, seed)
        shielded_contacts += touched
        shield_times += decisions
        changed += shielded.interventions
        decided += shielded.decisions
    return {
        "bare": bare_contacts,
        "shielded": shielded_contacts,
        "share": changed / decided,
        "shield_ms": 1e3 * statistics.median(shield_times),
        "step_ms": 1e3 * statistics.median(step_times),
    }


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="10 scenes per row instead of 40")
    args = parser.parse_args()
    scenes = 10 if args.quick else 40
    print(f"{scenes} random scenes per row, one random constant action per scene\n")
    print("| links | control | episodes with contact, bare | behind the shield | steps changed | "
          "shield per decision [ms] | env step [ms] |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for n in (6, 12, 30):
        for control in ("position", "velocity"):
            r = measure(n, control, scenes)
            print(
                f"| {n} | {control} | {r['bare']} | {r['shielded']} | {r['share']:.2f} | {r['shield_ms']:.3f} | "
                f"{r['step_ms']:.3f} |"
            )


if __name__ == "__main__":
    main()
