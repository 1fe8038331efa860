"""What the expert would have done where a student touches: its label against the student's action, step by step.

    python benchmarks/contact_labels.py [--model ZIP] [--env-kwargs observe_approach:True] [--scenes 165 204 87 83]
                                        [--steps 5]

Replays a bare student (a trusted zip: loading one runs code) on suite scenes of the 6-link arm
(``random`` seeds of ``baselines.evaluate``; by default four that every shipped approach-blocks
run touches, ``benchmarks/shared_contacts.py``) and, at every state it visits, asks the ELM
expert for its label there (a fresh plan, as the DAgger labels are made). Prints each episode's
end, and for its last ``--steps`` steps the clearance, the cosine between the student's action
and the expert's label, and how each changes the clearance to the nearest circle (the
derivative of :func:`hrm_gym.geometry.clearance_gradient` along the action, in metres a step).
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import hrm_gym  # noqa: F401  (registers the environments)
from agents.cli import LiteralDict
from agents.imitate import check_env_kwargs, load_student
from baselines.evaluate import ARMS
from baselines.expert import ELMExpert
from hrm_gym.geometry import clearance_gradient

STUDENT = Path("agents/trained/bc-dagger-mirror-approach-mix-0/bc-dagger-mirror-approach-mix-0.zip")


def replay(model: Any, seed: int, env_kwargs: dict[str, Any]) -> list[tuple[float, float, float, float]]:
    """The student's episode on ``seed``: per step the clearance, cos(action, label) and both clearance rates."""
    env = gym.make("HRMAvoid-v0", **ARMS[6], **check_env_kwargs(env_kwargs))
    base: Any = env.unwrapped
    expert = ELMExpert(env)
    obs, _ = env.reset(seed=seed, options={"scenario": "random"})
    rows, start, done = [], True, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        label, _ = expert.predict(obs, episode_start=np.array([start]))
        _, gradient = clearance_gradient(base.joint_points, base.spec_arm, base.obstacles)
        cos = float(action @ label / (np.linalg.norm(action) * np.linalg.norm(label) + 1e-12))
        rows.append(
            (base._clearance, cos, base.max_delta * float(gradient @ action), base.max_delta * float(gradient @ label))
        )
        obs, _, terminated, truncated, info = env.step(action)
        start, done = False, terminated or truncated
    rows.append((float(info["collision"]), float(info["is_success"]), 0.0, 0.0))
    return rows


def main() -> None:
    """Print each scene's last steps, then the median cosine before the contacts."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, default=STUDENT)
    parser.add_argument("--env-kwargs", nargs="*", action=LiteralDict, default={"observe_approach": True})
    parser.add_argument("--scenes", type=int, nargs="+", default=[165, 204, 87, 83])
    parser.add_argument("--steps", type=int, default=5, help="steps before the end that are printed")
    args = parser.parse_args()
    if args.steps < 1:
        parser.error("--steps must be >= 1")
    torch.set_num_threads(1)
    model = load_student(args.model)
    before: list[float] = []
    for seed in args.scenes:
        *steps, (collision, success, _, _) = replay(model, seed, args.env_kwargs)
        end = "contact" if collision else "success" if success else "time-out"
        print(f"scene {seed}: {end} after {len(steps)} steps")
        for t, (clear, cos, rate, rate_label) in enumerate(steps[-args.steps :], start=max(0, len(steps) - args.steps)):
            print(f"  step {t:3d}  clearance {clear:6.3f} m  cos(action, label) {cos:+.2f}  "
                  f"clearance change: action {rate:+.4f} m, label {rate_label:+.4f} m")  # fmt: skip
        if collision:
            before += [cos for _, cos, _, _ in steps[-args.steps :]]
    if before:
        median = statistics.median(before)
        print(f"median cos(action, label) over the last {args.steps} steps before the contacts: {median:+.2f}")


if __name__ == "__main__":
    main()
