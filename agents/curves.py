"""Learning curves: each recipe's success rate against environment steps, one panel per arm size.

    python -m agents.curves [--out docs/learning_curves.png] [--results docs/results] [--min-seeds 3]

One line per recipe of at least ``--min-seeds`` runs (3, as on the leaderboard): the mean over
its seeds (``docs/results/seeds/runs.json``) with the band of the seeds' range, or its one run
(the entries of ``agents/agents.json`` and ``agents-12/agents.json`` that name a ``recipe``)
where ``--min-seeds 1``. The curve of a run is its ``evaluations.npz`` (the zoo's, or a
fine-tuning's), or for a student that only imitated the evaluations of its ``report.json``
after each stage, at the steps it had labelled; the steps of a fine-tuning count the
environment steps of the start it began from (the expert and DAgger episodes of a student,
the PPO steps of a run it continued). The ELM expert's success on the suite's ``random``
scenes of that arm is a horizontal line.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from agents import TRAINED
from baselines.results import check_out_folder

__all__ = ["plot_curves", "recipe_runs", "start_steps", "main"]

#: The results folders whose ``agents.json`` name single-run recipes, and their arm.
_SINGLE_RUNS = {"agents": 6, "agents-12": 12}


def start_steps(run: Path, depth: int = 0) -> int:
    """Environment steps a fine-tuning run began from: those of the student it started from, and of that one's start.

    A run continued from another (``--init``) adds that one's own steps (its PPO steps, or its
    labelled steps where it only imitated) and that one's start; a run that cloned and
    fine-tuned in one go starts from its labelled steps. Labelled steps are half the labels
    with ``--mirror``, whose every label is also mirrored. A zoo run starts from nothing.
    """
    report = run / "report.json"
    if not report.is_file() or depth > 8:
        return 0
    data = json.loads(report.read_text())
    init = str(data.get("args", {}).get("init", "None"))
    parent = run.parent / Path(init).parent.name  # a shipped student beside it
    if init != "None" and parent != run and (parent / "report.json").is_file():
        return (int(data.get("init_steps", 0)) or _own_steps(parent)) + start_steps(parent, depth + 1)
    imitation = [stage for stage in data.get("stages", []) if not str(stage["stage"]).startswith("ppo")]
    fine_tuned = (run / "evaluations.npz").is_file()  # else the labelled steps are the run's own, not its start
    return _labelled_steps(data, imitation[-1]) if imitation and fine_tuned else 0


def _own_steps(run: Path) -> int:
    """The environment steps a student's own training took: its fine-tuning's, else its labelled steps."""
    npz = run / "evaluations.npz"
    if npz.is_file():
        return int(np.load(npz)["timesteps"].max())
    data = json.loads((run / "report.json").read_text())
    return _labelled_steps(data, data["stages"][-1])


def _imitation_curve(run: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """Labelled steps and success of each evaluated stage of an imitation run's report, or ``None``."""
    report = run / "report.json"
    data = json.loads(report.read_text()) if report.is_file() else {}
    stages = [s for s in data.get("stages", []) if s.get("success") is not None and int(s.get("labels", 0)) > 0]
    if not stages:
        return None
    steps = np.array([_labelled_steps(data, s) for s in stages])
    return steps, np.array([float(s["success"]) for s in stages])


def _labelled_steps(report: dict, stage: dict) -> int:
    labels = int(stage["labels"])
    return labels // 2 if str(report.get("args", {}).get("mirror")) == "True" else labels


def _run_folder(label: str, root: Path) -> Path:
    """The shipped run a suite label names: ``algo:name/zip`` is ``root/name``, ``algo:run`` ``root/algo/run``."""
    algo, _, name = label.partition(":")
    return root / name.split("/")[0] if "/" in name else root / algo / name


def recipe_runs(results: Path, root: Path = TRAINED) -> dict[int, dict[str, list[Path]]]:
    """The runs of each recipe, by arm size: the seeds' runs, then the single-run recipes not among them.

    A seed's ``run`` is a path from the repository's top; a single run's is found from its
    suite label under ``root``.
    """
    out: dict[int, dict[str, list[Path]]] = {}
    seeds = results / "seeds" / "runs.json"
    for r in json.loads(seeds.read_text()) if seeds.is_file() else []:
        out.setdefault(int(r.get("n_links", 6)), {}).setdefault(r["recipe"], []).append(Path(r["run"]))
    for folder, arm in _SINGLE_RUNS.items():
        listing = results / folder / "agents.json"
        for a in json.loads(listing.read_text()) if listing.is_file() else []:
            if "recipe" in a and a["recipe"] not in out.get(arm, {}):
                out.setdefault(arm, {})[a["recipe"]] = [_run_folder(a["label"], root)]
    return out


def _curve(run: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """Environment steps and success rate of a run's evaluations, or ``None`` where it has none.

    A fine-tuning's are its ``evaluations.npz``; a student that only imitated has its report's
    evaluation after each stage (``report.json``), at the steps it had labelled by then.
    """
    npz = run / "evaluations.npz"
    if not npz.is_file():
        return _imitation_curve(run)
    data = np.load(npz)
    if "successes" not in data.files or data["successes"].size == 0:
        return None
    return start_steps(run) + data["timesteps"], data["successes"].mean(axis=1)


def _mean_curve(
    curves: Iterable[tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The seeds' mean, least and greatest success at the evaluation steps all of them reached."""
    curves = list(curves)
    steps = curves[0][0][: min(len(c[0]) for c in curves)]
    values = np.stack([np.interp(steps, x, y) for x, y in curves])
    return steps, values.mean(axis=0), values.min(axis=0), values.max(axis=0)


def _expert_success(results: Path, arm: int) -> float | None:
    path = results / "evaluation.json"
    rows = json.loads(path.read_text()) if path.is_file() else []
    hits = [r for r in rows if r["policy"] == "elm" and r["n_links"] == arm and r["scenario"] == "random"]
    return float(hits[0]["success_rate"]) if hits else None


def plot_curves(out: Path, results: Path = Path("docs/results"), root: Path = TRAINED, min_seeds: int = 3) -> Path:
    """Draw the curve of every recipe of at least ``min_seeds`` runs, one panel per arm size, into ``out`` (a PNG).

    The steps are on a log axis: imitation labels thousands of steps where RL takes millions.
    """
    from baselines._plotting import pyplot

    plt = pyplot()
    arms = recipe_runs(results, root)
    if not arms:
        raise ValueError(f"--results {results} names no recipe (seeds/runs.json, agents/agents.json)")
    fig, axes = plt.subplots(1, len(arms), figsize=(6.5 * len(arms), 4.6), squeeze=False, sharey=True)
    for ax, (arm, recipes) in zip(axes[0], sorted(arms.items())):
        for recipe, runs in recipes.items():
            curves = [c for c in map(_curve, runs) if c is not None]
            if not curves or len(curves) < min_seeds:
                continue
            steps, mean, low, high = _mean_curve(curves)
            seeds = f"{len(curves)} seeds" if len(curves) > 1 else "1 run"
            (line,) = ax.plot(steps, mean, marker="o", ms=3, label=f"{recipe} ({seeds})")
            if len(curves) > 1:
                ax.fill_between(steps, low, high, color=line.get_color(), alpha=0.2)
        expert = _expert_success(results, arm)
        if expert is not None:
            ax.axhline(expert, color="k", lw=1.5, label="ELM expert")
        ax.set_title(f"{arm} links")
        ax.set_xscale("log")
        ax.set_xlabel("environment steps (with the start a fine-tuning began from)")
        ax.set_ylim(0, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=7)
    axes[0][0].set_ylabel("success rate (evaluation episodes)")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("docs/learning_curves.png"))
    parser.add_argument("--results", type=Path, default=Path("docs/results"), help="the committed results folder")
    parser.add_argument("--min-seeds", type=int, default=3, help="draw only the recipes of at least this many runs")
    args = parser.parse_args(argv)
    try:
        if args.min_seeds < 1:
            raise ValueError(f"--min-seeds must be >= 1, got {args.min_seeds}")
        check_out_folder(args.out.parent, "--out")
        if args.out.is_dir():
            raise ValueError(f"--out {args.out} is a folder; give the image's file name")
        _check_results(args.results)
    except ValueError as exc:
        parser.error(str(exc))
    print(f"wrote {plot_curves(args.out, args.results, min_seeds=args.min_seeds)}")


def _check_results(path: Path) -> None:
    """``--results`` is a folder whose ``evaluation.json``, where there is one, is the suite's."""
    if not path.is_dir():
        raise ValueError(f"--results {path} is not a folder of results (docs/results)")
    summary = path / "evaluation.json"
    try:
        if summary.exists():
            json.loads(summary.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"--results {path}: evaluation.json is not the suite's ({exc})") from exc


def cli() -> int:
    """Console-script entry point: :func:`main` on ``sys.argv``, exit status 0 once it has finished."""
    main()
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
