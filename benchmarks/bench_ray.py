"""The suite on Ray against the sequential run, in one invocation: wall times, their ratio, Ray's start-up.

    python benchmarks/bench_ray.py [--suite small] [--cpus 2] [--policies elm dls-avoid fabrik ompl random]

Runs ``python -m baselines.evaluate`` in-process twice with the same arguments, once
sequentially and once with ``--ray`` on a local Ray of ``--cpus`` CPUs, and times a bare
``ray.init()`` / ``ray.shutdown()`` apart. Prints the wall times, the speed-up, and whether
the two ``episodes.csv`` agree row for row (timing columns and OMPL aside: OMPL's planners
are randomised and time-limited, so its episodes differ from run to run).
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

from baselines import evaluate
from baselines.distributed import init_ray
from baselines.results import TIMING_COLUMNS


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        rows = [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]
    return [r for r in rows if not r["policy"].startswith("ompl")]


def main() -> None:
    """Time both runs and print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--suite", default="small")
    parser.add_argument("--cpus", type=int, default=2)
    parser.add_argument("--policies", nargs="+", default=list(evaluate.POLICY_NAMES))
    args = parser.parse_args()
    t0 = time.perf_counter()
    ray, _ = init_ray(num_cpus=args.cpus)
    started = time.perf_counter() - t0
    t0 = time.perf_counter()
    ray.shutdown()
    stopped = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        common = ["--suite", args.suite, "--policies", *args.policies]
        times = {}
        for name, extra in (("sequential", []), ("ray", ["--ray", "--ray-cpus", str(args.cpus)])):
            t0 = time.perf_counter()
            evaluate.main([*common, *extra, "--out", str(Path(tmp) / name)])
            times[name] = time.perf_counter() - t0
        same = _rows(Path(tmp) / "sequential" / "episodes.csv") == _rows(Path(tmp) / "ray" / "episodes.csv")
    episodes = len([e for e in evaluate.suite(args.suite)]) * len(args.policies)
    print(f"suite {args.suite!r}, {episodes} episodes, policies {args.policies}")
    print(f"ray.init() on {args.cpus} CPUs: {started:.1f} s, ray.shutdown(): {stopped:.1f} s")
    print(f"sequential {times['sequential']:.1f} s, ray {times['ray']:.1f} s (start-up included)")
    print(f"speed-up {times['sequential'] / times['ray']:.2f}x; episodes.csv agree (OMPL aside): {same}")


if __name__ == "__main__":
    main()
