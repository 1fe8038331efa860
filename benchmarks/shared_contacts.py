"""Whether the learned agents touch circles in the same scenes: contacts by scene over many runs.

    python benchmarks/shared_contacts.py [--results docs/results/seeds] [--match approach] [--n-links 6]

Reads the scored episodes of a results folder (``episodes.csv`` of ``baselines.evaluate``),
takes every bare policy (no ``+shield``) whose label contains ``--match`` on the ``--scenario``
scenes of the ``--n-links`` arm (a seed names another scene on another arm), and prints each
run's contacts, then how many scenes any run touched, how many every run touched, and the
scenes touched most often: the median step of the contact (an episode ends at its first) beside
the expert's steps to the target there. Contacts that fall on the same few scenes in every seed
are the scenes' doing, not a seed's.
"""

from __future__ import annotations

import argparse
import csv
import statistics
from collections import Counter
from pathlib import Path


def contacts_by_run(rows: list[dict[str, str]], match: str, scenario: str, n_links: int) -> dict[str, dict[str, int]]:
    """The step of each contact (by scene seed) of each bare policy matching ``match``, by policy label."""
    runs: dict[str, dict[str, int]] = {}
    for r in rows:
        policy = r["policy"]
        if r["scenario"] != scenario or r["n_links"] != str(n_links) or policy == "elm":
            continue
        if policy.endswith("+shield") or match not in policy:
            continue
        touched = runs.setdefault(policy, {})
        if r["collision"] == "True":
            touched[r["seed"]] = int(r["steps"])
    return runs


def main(argv: list[str] | None = None) -> None:
    """Print the contacts of the matching runs by scene."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("docs/results/seeds"))
    parser.add_argument("--match", default="", help="keep the policies whose label contains this")
    parser.add_argument("--scenario", default="random")
    parser.add_argument("--n-links", type=int, default=6, help="the arm whose episodes are read")
    parser.add_argument("--top", type=int, default=10, help="scenes listed")
    args = parser.parse_args(argv)
    path = args.results / "episodes.csv"
    if not path.exists():
        raise ValueError(f"--results must be a folder holding episodes.csv, got {args.results}")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    runs = contacts_by_run(rows, args.match, args.scenario, args.n_links)
    if not runs:
        raise ValueError(
            f"--match {args.match!r} names no bare policy on {args.scenario!r} at {args.n_links} links in {path}"
        )
    arm = str(args.n_links)
    expert = {
        r["seed"]: r for r in rows if r["policy"] == "elm" and r["scenario"] == args.scenario and r["n_links"] == arm
    }
    for policy, touched in runs.items():
        print(f"{len(touched):3d} contacts  {policy}")
    count = Counter(seed for touched in runs.values() for seed in touched)
    every = sum(c == len(runs) for c in count.values())
    half = sum(2 * c >= len(runs) for c in count.values())
    total = sum(len(t) for t in runs.values())
    print(f"\n{len(runs)} runs, {total} contacts on {len(count)} scenes; {every} scenes touched by every run,")
    print(f"{half} by at least half of them\n")
    print("| scene | runs touching it | median step of the contact | the expert's steps to the target |")
    print("|---|---|---|---|")
    for seed, c in count.most_common(args.top):
        step = statistics.median(t[seed] for t in runs.values() if seed in t)
        steps = expert[seed]["steps"] if seed in expert else "-"
        print(f"| {seed} | {c} / {len(runs)} | {step:g} | {steps} |")


if __name__ == "__main__":
    main()
