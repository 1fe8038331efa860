"""Learning curves: success rate against environment steps, from the zoo's ``evaluations.npz``.

    python -m agents.curves [--out docs/learning_curves.png] [--results docs/results/evaluation.json]

One line per shipped rl-zoo3 run (``agents/trained/<algo>/<env>_<N>/evaluations.npz``) and
per student fine-tuned by PPO (``agents/trained/<name>/evaluations.npz``), the final
students of :mod:`agents.imitate` as horizontal dotted lines (their success on the
evaluation seeds, from ``report.json``), and the ELM expert's success on the suite's
``random`` scenes (6 links, from ``--results``) as a horizontal line.
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
from pathlib import Path

import numpy as np

from agents import TRAINED
from baselines.results import check_out_folder

__all__ = ["plot_curves", "main"]


def _expert_success(results: Path) -> float | None:
    if not results.is_file():
        return None
    rows = json.loads(results.read_text())
    hits = [r for r in rows if r["policy"] == "elm" and r["n_links"] == 6 and r["scenario"] == "random"]
    return float(hits[0]["success_rate"]) if hits else None


def _arm_of(run: Path) -> str:
    """Number of links a zoo run trained on, from its ``config.yml`` (``?`` where it does not say).

    ``env_kwargs`` without ``n_links`` (only other env flags given) mean the env's default, 6.
    """
    config = next(iter(run.glob("*/config.yml")), None)
    text = config.read_text() if config is not None else ""
    found = re.search(r"n_links:\s*(\d+)", text)
    return found.group(1) if found else ("6" if "env_kwargs" in text else "?")


def _observes(run: Path) -> str:
    """``", observe_<blocks>"`` for each optional observation flag a zoo run turned on, else ``""``."""
    config = next(iter(run.glob("*/config.yml")), None)
    text = config.read_text() if config is not None else ""
    flags = re.findall(r"(observe_\w+):\s*true", text)
    return "".join(f", {flag}" for flag in flags)


def _shielded(run: Path) -> str:
    """``", behind the shield"`` for a run trained behind :class:`~baselines.shield.ShieldWrapper`, else ``""``."""
    config = next(iter(run.glob("*/config.yml")), None)
    report = run / "report.json"
    zoo = config is not None and "ShieldWrapper" in config.read_text()
    student = report.is_file() and json.loads(report.read_text()).get("args", {}).get("shield") == "True"
    return ", behind the shield" if zoo or student else ""


def _init_steps(student: Path, depth: int = 0) -> int:
    """PPO steps a student's fine-tuning started from (``--init``), from its ``report.json``.

    Where the ``--init`` zip is itself a shipped student's, that student's own start is
    added, so a chain of continued runs lines up end to end.
    """
    report = student / "report.json"
    if not report.is_file():
        return 0
    data = json.loads(report.read_text())
    steps = int(data.get("init_steps", 0))
    parent = student.parent / Path(str(data.get("args", {}).get("init", "None"))).parent.name
    if steps and depth < 8 and parent != student and (parent / "report.json").is_file():
        steps += _init_steps(parent, depth + 1)
    return steps


def _algo(student: Path) -> str:
    """The algorithm a student's ``report.json`` names (``ppo`` where it names none)."""
    report = student / "report.json"
    return str(json.loads(report.read_text()).get("algo", "ppo")) if report.is_file() else "ppo"


def plot_curves(out: Path, root: Path = TRAINED, results: Path = Path("docs/results/evaluation.json")) -> Path:
    """Draw the curves of every run under ``root`` into ``out`` (a PNG)."""
    from baselines._plotting import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(11, 5))
    for npz in sorted(root.glob("*/*/evaluations.npz")):
        data = np.load(npz)
        if "successes" not in data.files or data["successes"].size == 0:
            continue
        run = npz.parent
        label = f"{run.parent.name} ({_arm_of(run)} links, {run.name}{_observes(run)}{_shielded(run)})"
        ax.plot(data["timesteps"], data["successes"].mean(axis=1), marker="o", ms=3, label=label)
    for npz in sorted(root.glob("*/evaluations.npz")):  # students fine-tuned by RL
        data = np.load(npz)
        if "successes" in data.files and data["successes"].size:
            start, algo = _init_steps(npz.parent), _algo(npz.parent)
            how = f"PPO continued from a student at {start:,} steps" if start else "PPO from the cloned student"
            if algo != "ppo":
                how = f"{algo.upper()} with expert transitions in its replay buffer"
            label = f"{npz.parent.name} ({how}, fine-tuning steps{_shielded(npz.parent)})"
            ax.plot(start + data["timesteps"], data["successes"].mean(axis=1), marker="s", ms=3, label=label)
    styles = itertools.cycle((":", "-.", "--", (0, (1, 4)), (0, (5, 2, 1, 2))))
    for style, report in zip(styles, sorted(root.glob("*/report.json"))):
        last = json.loads(report.read_text())["stages"][-1]
        label = f"{report.parent.name} ({last['demonstrations']} expert episodes, {last['labels']} labels)"
        ax.axhline(last["success"], ls=style, color="tab:gray", label=label)
    expert = _expert_success(results)
    if expert is not None:
        ax.axhline(expert, color="k", lw=1.5, label="ELM expert (6 links)")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("success rate (evaluation episodes)")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("docs/learning_curves.png"))
    parser.add_argument("--results", type=Path, default=Path("docs/results/evaluation.json"))
    args = parser.parse_args(argv)
    try:
        check_out_folder(args.out.parent, "--out")
        if args.out.is_dir():
            raise ValueError(f"--out {args.out} is a folder; give the image's file name")
        _check_results(args.results)
    except ValueError as exc:
        parser.error(str(exc))
    print(f"wrote {plot_curves(args.out, results=args.results)}")


def _check_results(path: Path) -> None:
    """``--results`` is missing (no expert line) or the suite's ``evaluation.json``."""
    if not path.exists():
        return
    try:
        json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"--results {path} is not the suite's evaluation.json ({exc})") from exc


def cli() -> int:
    """Console-script entry point: :func:`main` on ``sys.argv``, exit status 0 once it has finished."""
    main()
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
