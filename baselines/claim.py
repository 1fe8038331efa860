"""The paper's claim against the hard suite: success and planning time against the number of links.

    python -m baselines.evaluate --suite hard --out docs/results/hard
    python -m baselines.claim --results docs/results/hard --out docs

Reads the suite's ``episodes.csv`` and draws, one line per policy, the success rate
(over the hard families, every scene certified solvable) and the median planning time
per plan (log scale; the median decision time for policies that do not plan) against
the number of links, as ``claim_success.png`` and ``claim_time.png``; prints the table
behind them in Markdown.
"""

from __future__ import annotations

import argparse
import math
import statistics
from collections import defaultdict
from pathlib import Path

from baselines._plotting import pyplot
from baselines.results import EpisodeResult, read_episodes

__all__ = ["by_policy_and_arm", "claim_table", "plot_claim", "main"]


def by_policy_and_arm(results: list[EpisodeResult]) -> dict[str, dict[int, list[EpisodeResult]]]:
    """Episodes grouped by policy, then by number of links."""
    groups: dict[str, dict[int, list[EpisodeResult]]] = defaultdict(lambda: defaultdict(list))
    for r in results:
        groups[r.policy][r.n_links].append(r)
    return groups


def _time_ms(episodes: list[EpisodeResult]) -> float:
    """Median planning time per plan, or the median decision time where the policy does not plan [ms]."""
    plans = [r.planning_ms for r in episodes if not math.isnan(r.planning_ms)]
    if plans:
        return statistics.median(plans)
    decisions = [r.decision_ms for r in episodes if not math.isnan(r.decision_ms)]
    return statistics.median(decisions) if decisions else math.nan


def claim_table(results: list[EpisodeResult]) -> str:
    """Markdown: per policy and arm, episodes, success, contacts and median time."""
    lines = [
        "| policy | links | episodes | success | contact | median planning (or decision) time [ms] |",
        "|---|---|---|---|---|---|",
    ]
    for policy, arms in by_policy_and_arm(results).items():
        for n in sorted(arms):
            eps = arms[n]
            success = sum(r.success for r in eps) / len(eps)
            contact = sum(r.collision for r in eps) / len(eps)
            lines.append(f"| {policy} | {n} | {len(eps)} | {success:.2f} | {contact:.2f} | {_time_ms(eps):.2f} |")
    return "\n".join(lines)


def plot_claim(results: list[EpisodeResult], out: Path) -> tuple[Path, Path]:
    """Write ``claim_success.png`` and ``claim_time.png`` into ``out``."""
    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    groups = by_policy_and_arm(results)
    families = ", ".join(dict.fromkeys(r.scenario for r in results))
    paths = (out / "claim_success.png", out / "claim_time.png")
    for path, ylabel, value, log in (
        (paths[0], "success rate (certified solvable scenes)", lambda e: sum(r.success for r in e) / len(e), False),
        (paths[1], "median planning time per plan [ms]", _time_ms, True),
    ):
        fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
        for policy, arms in groups.items():
            ns = sorted(arms)
            ax.plot(ns, [value(arms[n]) for n in ns], marker="o", label=policy)
        ax.set_xlabel("number of links")
        ax.set_ylabel(ylabel)
        ax.set_xscale("log")
        ticks = sorted({n for arms in groups.values() for n in arms})
        ax.set_xticks(ticks, [str(t) for t in ticks])
        ax.xaxis.set_minor_locator(plt.NullLocator())
        if log:
            ax.set_yscale("log")
        else:
            ax.set_ylim(-0.02, 1.02)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"hard suite: {families}", fontsize=9)
        fig.tight_layout()
        fig.savefig(path)
        plt.close(fig)
    return paths


def main(argv: list[str] | None = None) -> None:
    """Command line: read a hard-suite run, print the table, write the two figures."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=Path("docs/results/hard"), help="a --suite hard run folder")
    parser.add_argument("--out", type=Path, default=Path("docs"), help="where the PNGs go")
    args = parser.parse_args(argv)
    results = read_episodes(args.results / "episodes.csv")
    if not results:
        parser.error(f"no episodes in {args.results / 'episodes.csv'}: run python -m baselines.evaluate --suite hard")
    print(claim_table(results))
    for path in plot_claim(results, args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
