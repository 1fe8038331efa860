"""DAgger rounds one episode after another against the arms of a native vector env: prints medians and the ratio.

    python benchmarks/bench_dagger.py [--episodes 100] [--arms 16] [--repeats 3] [--model ZIP]

A round of ``--episodes`` student episodes on the 6-link arm with the approach blocks, labelled
afresh by the expert (``agents.imitate.dagger_round``), the student driving throughout, once
with ``arms=1`` and once with ``--arms``, taking turns ``--repeats`` times on new scenes each
turn. The student is a shipped one (a trusted file: loading a zip runs code).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from agents.imitate import TRAIN_SEED, dagger_round, load_student, make_env

STUDENT = Path("agents/trained/bc-dagger-mirror-approach-mix-0/bc-dagger-mirror-approach-mix-0.zip")


def main() -> None:
    """Print each turn's seconds and labels, then the medians and their ratio."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--arms", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--model", type=Path, default=STUDENT, help="a student zip trained with the approach blocks")
    args = parser.parse_args()
    if min(args.episodes, args.arms, args.repeats) < 1:
        parser.error("--episodes, --arms and --repeats must be >= 1")
    torch.set_num_threads(1)
    env = make_env(6, env_kwargs={"observe_approach": True})
    model = load_student(args.model)
    for arms in (1, args.arms):  # compiled kernels load on their first call
        dagger_round(model, env, 2, 0.0, "fresh", TRAIN_SEED, np.random.default_rng(0), arms=arms)
    spent: dict[int, list[float]] = {1: [], args.arms: []}
    for turn in range(args.repeats):
        seed = TRAIN_SEED + 1000 * (turn + 1)
        for arms in spent:
            t0 = time.perf_counter()
            _, labels = dagger_round(model, env, args.episodes, 0.0, "fresh", seed, np.random.default_rng(0), arms=arms)
            spent[arms].append(time.perf_counter() - t0)
            print(f"turn {turn}, arms {arms:3d}: {spent[arms][-1]:6.2f} s, {labels} labels", flush=True)
    one, many = statistics.median(spent[1]), statistics.median(spent[args.arms])
    print(f"median round of {args.episodes} episodes: one at a time {one:.2f} s, {args.arms} arms {many:.2f} s, "
          f"ratio {one / many:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
