"""What each widening of the planner adds, by planning alone on scenes of another generator.

    python benchmarks/planner_ablation.py [--n-links 6 12 30] [--scenes 30] [--ompl] [--out CSV]

The scenes of ``benchmarks/outside_scenes.py`` (1-5 and 6-10 circles of 2-7 cm, the same seeds),
and for each, ``ELMPlanner.plan_to`` from the start to the target (margin 2 cm, then half a link
width, as the expert plans) with: the paper's postures only (``sides=1, bridges=0,
link_betas=False``); a side per equivalent link (``sides=8``); bridges through refined postures
(``bridges=2``); a beta per equivalent link where no posture is free (``link_betas=True``); the
sides and the bridges; all three (the default); and, with ``--ompl``, the OMPL peer's
RRTConnect on the same checker. Prints, per family and arm, how many queries each solves and its
median time; ``--out`` writes the rows as a CSV (``docs/results/outside/ablation.csv`` holds the
documentation's, which ``python -m baselines.report`` turns into a table).
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from outside_scenes import outside_scene

import hrm_gym  # noqa: F401  (registers the environments)
from baselines.planner import ELMPlanner
from hrm_gym.soak import arm_for
from hrm_gym.spec import ArmSpec

#: The planners compared: name, ``sides``, ``bridges`` and ``link_betas``.
VARIANTS = (
    ("paper", 1, 0, False),
    ("sides", 8, 0, False),
    ("bridges", 1, 2, False),
    ("betas", 1, 0, True),
    ("both", 8, 2, False),
    ("all", 8, 2, True),
)
FAMILIES = ((1, 5), (6, 10))


def elm_query(
    spec: ArmSpec, scene: dict[str, np.ndarray], sides: int, bridges: int, link_betas: bool
) -> tuple[bool, float]:
    """Whether ``plan_to`` solves the scene at the margin of 2 cm or of half a link width, and its time [ms]."""
    t0 = time.perf_counter()
    for margin in (0.02, 0.5 * spec.link_width):
        planner = ELMPlanner(
            spec, scene["obstacles"], margin=margin, sides=sides, bridges=bridges, link_betas=link_betas
        )
        if planner.plan_to(scene["q0"], scene["target"]).ok:
            return True, 1e3 * (time.perf_counter() - t0)
    return False, 1e3 * (time.perf_counter() - t0)


def main() -> None:
    """Print one row per family and arm."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n-links", type=int, nargs="+", default=[6, 12, 30])
    parser.add_argument("--scenes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--ompl", action="store_true", help="also run the OMPL peer (needs the ompl extra)")
    parser.add_argument("--out", type=Path, default=None, help="write the rows to this CSV")
    args = parser.parse_args()
    names = [v[0] for v in VARIANTS] + (["ompl"] if args.ompl else [])
    print("| scenes | links | " + " | ".join(f"{n} solved | {n} median ms" for n in names) + " |")
    print("|---|---|" + "---|---|" * len(names))
    rows = []
    for circles in FAMILIES:
        for n in args.n_links:
            spec = arm_for(n)
            rng = np.random.default_rng(args.seed + n)
            scenes = [outside_scene(spec, rng, circles, (0.02, 0.07), False) for _ in range(args.scenes)]
            results = {
                name: [elm_query(spec, s, sides, bridges, betas) for s in scenes]
                for name, sides, bridges, betas in VARIANTS
            }
            if args.ompl:
                results["ompl"] = ompl_queries(spec, scenes)
            row = {"family": f"{circles[0]}-{circles[1]} circles of 2-7 cm", "n_links": n, "scenes": args.scenes}
            for name in names:
                row[f"{name}_solved"] = sum(ok for ok, _ in results[name])
                row[f"{name}_median_ms"] = round(statistics.median(t for _, t in results[name]), 1)
            rows.append(row)
            cells = " | ".join(f"{row[f'{k}_solved']} | {row[f'{k}_median_ms']}" for k in names)
            print(f"| {row['family']} | {n} | {cells} |", flush=True)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with open(args.out, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)


def ompl_queries(spec: ArmSpec, scenes: list[dict[str, np.ndarray]]) -> list[tuple[bool, float]]:
    """The OMPL peer's plan of every scene (its own 1 s budget): solved and time [ms]."""
    from baselines.peers import OMPLPolicy

    env = gym.make("HRMAvoid-v0", n_links=spec.n_links, link_length=spec.link_length, link_width=spec.link_width)
    peer = OMPLPolicy(env)
    out = []
    for s in scenes:
        t0 = time.perf_counter()
        ok = bool(peer.plan(s["q0"], s["target"], s["obstacles"])[1])
        out.append((ok, 1e3 * (time.perf_counter() - t0)))
    env.close()
    return out


if __name__ == "__main__":
    main()
