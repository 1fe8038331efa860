"""Soak the simulation: the worst joint-limit overshoot, pivot drift and missed contact per arm size.

Overshoot and drift are measured at the control steps (what observations report); the
corrections columns are what the substeps had left there and the projection at the end of
each step removed (``ArmSim.correction``); depth is the deepest a link sat in a circle at a
step's end.

    python benchmarks/soak.py [--steps 100000] [--n-links 6 12 30] [--iterations 20]

Every command pattern of :data:`hrm_gym.soak.PATTERNS` (random, held for 10 steps,
alternating, saturated), in position and velocity control, among five random circles,
with and without gravity (9.81 m/s^2), at the environment's default physics for each arm.
"""

from __future__ import annotations

import argparse
import math
import time

from hrm_gym.soak import PATTERNS, arm_for, soak


def main() -> None:
    """Print one row per arm, pattern, mode and gravity, then the worst per arm."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=100_000, help="control steps per arm, split over the cases")
    parser.add_argument("--n-links", type=int, nargs="+", default=[6, 12, 30])
    parser.add_argument("--iterations", type=int, default=20, help="constraint solver iterations per physics step")
    args = parser.parse_args()
    cases = [(p, m, g) for p in PATTERNS for m in ("position", "velocity") for g in (0.0, 9.81)]
    per_case = max(1, args.steps // len(cases))
    print(
        "| arm | pattern | control | gravity | overshoot [deg] | pivot drift [mm] | missed contacts "
        "| corrected overshoot [deg] | corrected gap [mm] | depth [mm] | s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.n_links:
        worst = [-math.inf, 0.0, 0, 0.0, 0.0, 0.0]
        for pattern, mode, gravity in cases:
            t0 = time.perf_counter()
            r = soak(arm_for(n), pattern, per_case, mode=mode, gravity=gravity, iterations=args.iterations)
            row = [r.limit_excess, r.pivot_drift, r.missed_contacts, r.corrected_excess, r.corrected_gap, r.penetration]
            worst = [a + b if i == 2 else max(a, b) for i, (a, b) in enumerate(zip(worst, row))]
            seconds = time.perf_counter() - t0
            print(f"| {n} | {pattern} | {mode} | {gravity:g} | {_cells(row)} | {seconds:.0f} |", flush=True)
        print(f"| **{n}, worst** | | | | {_cells(worst, bold=True)} | |", flush=True)


def _cells(row: list, bold: bool = False) -> str:
    """Table cells of one soak row: degrees and millimetres."""
    excess, drift, missed, fixed_excess, fixed_gap, depth = row
    cells = [
        f"{max(0.0, math.degrees(excess)):.2f}", f"{1e3 * drift:.2f}", f"{missed}",
        f"{math.degrees(fixed_excess):.2f}", f"{1e3 * fixed_gap:.2f}", f"{1e3 * max(0.0, depth):.2f}",
    ]  # fmt: skip
    return " | ".join(f"**{c}**" if bold else c for c in cells)


if __name__ == "__main__":
    main()
