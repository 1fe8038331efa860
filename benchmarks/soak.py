"""Soak the simulation: the worst joint-limit overshoot, pivot drift and missed contact per arm size.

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
    print("| arm | pattern | control | gravity | overshoot [deg] | pivot drift [mm] | missed contacts | s |")
    print("|---|---|---|---|---|---|---|---|")
    for n in args.n_links:
        worst = [-math.inf, 0.0, 0]
        for pattern, mode, gravity in cases:
            t0 = time.perf_counter()
            r = soak(arm_for(n), pattern, per_case, mode=mode, gravity=gravity, iterations=args.iterations)
            worst = [max(worst[0], r.limit_excess), max(worst[1], r.pivot_drift), worst[2] + r.missed_contacts]
            print(
                f"| {n} | {pattern} | {mode} | {gravity:g} | {max(0.0, math.degrees(r.limit_excess)):.2f} | "
                f"{1e3 * r.pivot_drift:.2f} | {r.missed_contacts} | {time.perf_counter() - t0:.0f} |",
                flush=True,
            )
        print(
            f"| **{n}, worst** | | | | **{max(0.0, math.degrees(worst[0])):.2f}** | **{1e3 * worst[1]:.2f}** | "
            f"**{worst[2]}** | |",
            flush=True,
        )


if __name__ == "__main__":
    main()
