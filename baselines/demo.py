"""``make demo``: the planner on the paper's scenes, and the workspace plot."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from baselines import elm
from baselines.planner import ELMPlanner
from baselines.workspace import plot_workspace, sample_workspace
from hrm_gym.geometry import clearance
from hrm_gym.scenarios import make_scene
from hrm_gym.spec import ArmSpec


def main(argv: list[str] | None = None) -> None:
    """Print an ELM solve and plans on the fixed scenes; write the workspace figure."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder for figures")
    args = parser.parse_args(argv)
    spec = ArmSpec()
    res = elm.solve([0.45, 0.1], spec, group=2, beta=0.3)
    print(f"ELM solve of (0.45, 0.1) with k=2, beta=0.3: ok={res.ok} q={np.round(res.q, 4).tolist()}")
    for name in ("paper-single", "paper-multi", "narrow"):
        scene = make_scene(name, spec, np.random.default_rng(0))
        planner = ELMPlanner(spec, scene.obstacles)
        t0 = time.perf_counter()
        plan = planner.plan_to(scene.q0, scene.target)
        ms = (time.perf_counter() - t0) * 1e3
        end = float(np.linalg.norm(plan.ee[-1] - scene.target))
        min_clr = float(clearance(plan.q, spec, scene.obstacles).min())
        print(
            f"{name:13s} plan_to: ok={plan.ok} rows={len(plan.q)} end error={end:.2e} m "
            f"min clearance={min_clr:.4f} m time={ms:.1f} ms {plan.reason}"
        )
    path = plot_workspace(sample_workspace(spec), spec, args.out / "fig9_workspace.png")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
