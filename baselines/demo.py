"""``make demo``: the paper's experiments in the pymunk environment, and the suite's headline table.

What the figures measure also goes to ``<out>/paper_figures.json``; a copy in
``docs/results/`` is what the README's figure table is written from.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

from baselines import figures  # noqa: E402
from baselines.evaluate import evaluate_policy_on, markdown_table, suite, summarise  # noqa: E402
from baselines.workspace import plot_workspace, sample_workspace  # noqa: E402
from hrm_gym.spec import ArmSpec  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    """Write the figures into ``--out`` and print what they measured, then a small table."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder for figures")
    parser.add_argument("--suite", default="small", help="suite for the headline table (tiny, small, default)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    spec = ArmSpec()
    print(f"Fig. 9  workspace: {plot_workspace(sample_workspace(spec), spec, args.out / 'fig9_workspace.png')}")
    path, rms = figures.fig13_circle(args.out)
    print(f"Fig. 13 circular trajectory under position control: RMS error {1e3 * rms:.1f} mm -> {path}")
    path, clr14, ok14 = figures.fig14_single(args.out)
    print(f"Fig. 14 one obstacle: reached without contact={ok14}, min clearance {1e3 * clr14:.1f} mm -> {path}")
    path, clr15, ok15 = figures.fig15_multi(args.out)
    print(f"Figs. 15-16 line-arc-line among three obstacles: ok={ok15}, min clearance {1e3 * clr15:.1f} mm -> {path}")
    measured = {"fig13_rms_mm": 1e3 * rms, "fig14_reached": bool(ok14), "fig14_clearance_mm": 1e3 * clr14}
    measured.update(fig15_ok=bool(ok15), fig15_clearance_mm=1e3 * clr15)
    (args.out / "paper_figures.json").write_text(json.dumps(measured, indent=2) + "\n")
    print(f"Animation: {figures.animation(args.out)}")
    names = ["elm", "dls-avoid", "fabrik", "random"]
    try:
        import ompl  # noqa: F401

        names.insert(1, "ompl")
    except ImportError:
        print('(ompl not installed: pip install "hrm-gym[ompl]" to add OMPL RRTConnect)')
    episodes = suite(args.suite)
    results = []
    for name in names:
        results += evaluate_policy_on(name, episodes)
    rows = [r for r in summarise(results) if r["scenario"] == "random"]
    print(f"\nSuite '{args.suite}', random scenes ({len([e for e in episodes if e.scenario == 'random'])} episodes):")
    print(markdown_table(rows))
    print(f"demo took {time.perf_counter() - t0:.0f} s; full table: python -m baselines.evaluate")


if __name__ == "__main__":
    main()
