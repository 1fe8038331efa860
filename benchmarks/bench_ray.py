"""The suite on Ray against the sequential run, in one invocation: wall times, their ratio, Ray's start-up.

    python benchmarks/bench_ray.py [--suite small] [--cpus 2] [--chunk-size 4] [--policies ...]

Runs ``python -m baselines.evaluate`` in-process three times with the same arguments:
sequentially, with ``--ray`` starting a local Ray of ``--cpus`` CPUs itself (start-up
included), and with ``--ray`` on a Ray already running (as on a cluster); and times a bare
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
    parser.add_argument("--chunk-size", type=int, default=4)
    parser.add_argument("--policies", nargs="+", default=list(evaluate.POLICY_NAMES))
    args = parser.parse_args()
    t0 = time.perf_counter()
    ray, _ = init_ray(num_cpus=args.cpus)
    started = time.perf_counter() - t0
    t0 = time.perf_counter()
    ray.shutdown()
    stopped = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        common = ["--suite", args.suite, "--policies", *args.policies, "--chunk-size", str(args.chunk_size)]
        ray_args = ["--ray", "--ray-cpus", str(args.cpus)]
        times = {}
        for name, extra in (("sequential", []), ("ray", ray_args), ("running", ray_args)):
            if name == "running":
                init_ray(num_cpus=args.cpus)
            t0 = time.perf_counter()
            evaluate.main([*common, *extra, "--out", str(Path(tmp) / name)])
            times[name] = time.perf_counter() - t0
        ray.shutdown()
        seq = _rows(Path(tmp) / "sequential" / "episodes.csv")
        same = all(_rows(Path(tmp) / n / "episodes.csv") == seq for n in ("ray", "running"))
    episodes = len([e for e in evaluate.suite(args.suite)]) * len(args.policies)
    print(f"suite {args.suite!r}, {episodes} episodes, policies {args.policies}")
    print(f"ray.init() on {args.cpus} CPUs: {started:.1f} s, ray.shutdown(): {stopped:.1f} s")
    print(
        f"sequential {times['sequential']:.1f} s; ray {times['ray']:.1f} s starting it "
        f"({times['sequential'] / times['ray']:.2f}x); ray already running {times['running']:.1f} s "
        f"({times['sequential'] / times['running']:.2f}x)"
    )
    print(f"episodes.csv agree with the sequential run (OMPL aside): {same}")


if __name__ == "__main__":
    main()
