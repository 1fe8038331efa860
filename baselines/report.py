"""The results tables of the README and the documentation, written from the committed results.

    python -m baselines.report            # rewrite every generated table of README.md and docs/*.md
    python -m baselines.report --check    # exit 1 if a committed table differs from the data

A generated table sits between ``<!-- report:NAME -->`` and ``<!-- /report -->``;
:data:`TABLES` says what writes each one and from which files under ``docs/results/``.
Nothing between the markers is typed by hand.
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import math
import re
import statistics
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["TABLES", "render", "main"]

RESULTS = Path("docs/results")
#: Display names of the suite's policies, in the tables' order.
PEERS = {"elm": "elm", "ompl": "ompl (RRTConnect)", "fabrik": "fabrik", "dls-avoid": "dls-avoid", "random": "random"}


#: Seeds a recipe needs for the leaderboard: fewer is an anecdote beside it.
HEADLINE_SEEDS = 3

#: What each of the suite's policies is, for the leaderboard.
METHODS = {
    "elm": "the ELM expert (planner)",
    "ompl": "OMPL RRTConnect to free IK postures, the same collision checker",
    "fabrik": "FABRIK IK, then a straight joint move (ignores circles)",
    "dls-avoid": "damped least squares with obstacle repulsion (reactive)",
    "random": "uniform random actions",
}


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _num(text: str, digits: int) -> str:
    value = float(text)
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def default_suite(root: Path) -> str:
    """The ``random`` rows of the default suite: every peer at 6 and 12 links."""
    rows = {(r["policy"], r["n_links"]): r for r in _rows(root / "evaluation.csv") if r["scenario"] == "random"}
    out = []
    for n in ("6", "12"):
        for policy, name in PEERS.items():
            r = rows[(policy, n)]
            out.append([
                name, f"{n} links", r["episodes"], _num(r["success_rate"], 3), _num(r["collision_rate"], 3),
                _num(r["steps_to_goal"], 1), _num(r["ee_path_length_m"], 3), _num(r["joint_path_length_rad"], 2),
                _num(r["planning_ms"], 1),
            ])  # fmt: skip
    header = ["policy", "arm", "episodes", "success", "collision", "steps to goal", "EE path [m]", "joint path [rad]"]
    return _table([*header, "planning [ms, median]"], out)


def hard_suite(root: Path) -> str:
    """Success by arm size and the contact rate over all arms, of every peer on the hard suite."""
    episodes = _rows(root / "hard" / "episodes.csv")
    arms = sorted({int(e["n_links"]) for e in episodes})
    out = []
    for policy in PEERS:
        mine = [e for e in episodes if e["policy"] == policy]
        cells = [_share([e for e in mine if int(e["n_links"]) == n], "success") for n in arms]
        out.append([policy, *cells, _share(mine, "collision")])
    return _table(["policy", *(f"{n} links" for n in arms), "contact (all)"], out)


def hard_families(root: Path) -> str:
    """Success by hard family over all arms, and over every family, of every peer on the hard suite."""
    episodes = _rows(root / "hard" / "episodes.csv")
    families = list(dict.fromkeys(e["scenario"] for e in episodes))
    out = []
    for policy in PEERS:
        mine = [e for e in episodes if e["policy"] == policy]
        cells = [_share([e for e in mine if e["scenario"] == f], "success") for f in families]
        out.append([policy, *cells, _share(mine, "success")])
    return _table(["policy", *(f"`{f}`" for f in families), "all"], out)


def hard_times(root: Path) -> str:
    """Median planning time per plan of ELM and of OMPL on the hard suite, per arm, and their ratio."""
    episodes = _rows(root / "hard" / "episodes.csv")
    out = []
    for n in sorted({int(e["n_links"]) for e in episodes}):
        medians = []
        for policy in ("elm", "ompl"):
            times = [float(e["planning_ms"]) for e in episodes if e["policy"] == policy and int(e["n_links"]) == n]
            medians.append(statistics.median(t for t in times if not math.isnan(t)))
        out.append([str(n), f"{medians[0]:.1f}", f"{medians[1]:.1f}", f"{medians[1] / medians[0]:.1f}"])
    return _table(["links", "ELM median planning [ms]", "OMPL median planning [ms]", "OMPL / ELM"], out)


def _share(rows: list[dict[str, str]], key: str) -> str:
    """The share of ``rows`` whose ``key`` is True, two decimals."""
    return f"{sum(r[key] == 'True' for r in rows) / len(rows):.2f}"


def _agent_rows(folder: Path, cells: Callable[[dict[str, str], dict[str, str]], list[str]]) -> list[list[str]]:
    """One row per agent of ``folder/agents.json`` (its name and training), the numbers from the suite's results."""
    rows = {r["policy"]: r for r in _rows(folder / "evaluation.csv") if r["scenario"] == "random"}
    agents = json.loads((folder / "agents.json").read_text())
    return [[a["name"], a["training"], *cells(rows[a["label"]], rows[a["label"] + "+shield"])] for a in agents]


def agents_6(root: Path) -> str:
    """The shipped agents on the 300 ``random`` scenes of 6 links, bare and behind the shield."""
    return _six_link_agents(root / "agents")


def her_suite(root: Path) -> str:
    """The goal-conditioned agents on the 300 ``random`` scenes of 6 links, bare and behind the shield."""
    return _six_link_agents(root / "her" / "suite")


def _six_link_agents(folder: Path) -> str:
    """The agents of ``folder/agents.json`` on the suite's ``random`` scenes of 6 links."""

    def cells(r: dict[str, str], s: dict[str, str]) -> list[str]:
        return [
            _num(r["success_rate"], 3), _num(r["collision_rate"], 3), _num(r["steps_to_goal"], 0),
            _num(r["decision_mean_ms"], 2), _num(s["success_rate"], 3), _num(s["collision_rate"], 3),
            _num(s["shield_share"], 3), _num(s["decision_mean_ms"], 2),
        ]  # fmt: skip

    header = ["policy", "training", "success", "contact", "steps to goal", "decision per step, mean [ms]"]
    header += ["behind the shield: success", "contact", "steps changed", "decision [ms]"]
    return _table(header, _agent_rows(folder, cells))


def agents_12(root: Path) -> str:
    """The 12-link agents on the suite's 100 ``random`` scenes of 12 links, bare and behind the shield."""

    def cells(r: dict[str, str], s: dict[str, str]) -> list[str]:
        return [
            _num(r["success_rate"], 2), _num(r["collision_rate"], 2), _num(r["decision_mean_ms"], 2),
            _num(s["success_rate"], 2), _num(s["collision_rate"], 2), _num(s["shield_share"], 3),
        ]  # fmt: skip

    header = ["policy", "training", "success", "contact", "decision per step, mean [ms]"]
    header += ["behind the shield: success", "contact", "steps changed"]
    return _table(header, _agent_rows(root / "agents-12", cells))


def outside_scenes(root: Path) -> str:
    """Whole episodes on the scenes of ``benchmarks/outside_scenes.py``, by family and arm."""
    out = []
    for r in _rows(root / "outside" / "outside.csv"):
        scenes, anyone = int(r["scenes"]), int(r["solved_by_any"])
        share = f"{int(r['elm_solved']) / anyone:.2f}" if anyone else "-"
        out.append([
            r["family"], r["n_links"], f"{r['elm_solved']} / {scenes}", r["elm_contacts"],
            f"{r['elm_timeouts']} ({r['elm_timeouts_without_reason']})", f"{r['routes_solved']} / {scenes}",
            r["routes_contacts"], f"{r['ompl_solved']} / {scenes}", r["ompl_contacts"], str(anyone), share,
        ])  # fmt: skip
    header = ["scenes", "links", "ELM solved", "ELM contacts", "ELM time-outs (without a reason)"]
    header += ["routes alone: solved", "contacts", "OMPL solved", "OMPL contacts", "solved by any", "ELM / any"]
    return _table(header, out)


def _her_table(root: Path, task: str) -> str:
    """The runs of ``her/runs.json`` on ``task``: evaluation success at every evaluation of each run.

    Each run's ``evaluations.npz`` (the zoo's) lies in ``her/<name>/``; a run without a
    ``task`` is a reaching run.
    """
    import numpy as np

    runs = [r for r in json.loads((root / "her" / "runs.json").read_text()) if r.get("task", "reach") == task]
    curves: dict[str, dict[int, float]] = {}
    for r in runs:
        evaluations = np.load(root / "her" / r["name"] / "evaluations.npz")
        curves[r["name"]] = dict(zip(evaluations["timesteps"].tolist(), evaluations["successes"].mean(axis=1).tolist()))
    steps = sorted({t for curve in curves.values() for t in curve})
    out = []
    for r in runs:
        curve = curves[r["name"]]
        out.append([r["setting"], str(r["seed"]), *(f"{curve[t]:.2f}" if t in curve else "-" for t in steps)])
    return _table(["setting", "seed", *(f"{t:,} steps" for t in steps)], out)


def her_runs(root: Path) -> str:
    """The goal-conditioned runs on plain reaching (no circle)."""
    return _her_table(root, "reach")


def her_circles(root: Path) -> str:
    """TQC with and without HER on the benchmark's ``random`` scenes with circles, at equal steps."""
    return _her_table(root, "circles")


def planner_ablation(root: Path) -> str:
    """``benchmarks/planner_ablation.py``: planning alone with each widening of the planner, and OMPL."""
    out = []
    for r in _rows(root / "outside" / "ablation.csv"):
        scenes = r["scenes"]
        variants = ("paper", "sides", "bridges", "betas", "both", "all", "ompl")
        solved = [f"{r[f'{k}_solved']} / {scenes}" for k in variants]
        times = [r["paper_median_ms"], r["all_median_ms"], r["ompl_median_ms"]]
        out.append([r["family"], r["n_links"], *solved, *times])
    header = ["scenes", "links", "paper's postures", "+ sides", "+ bridges", "+ betas", "sides + bridges"]
    return _table([*header, "all three (default)", "OMPL", "median ms: paper's", "all three", "OMPL"], out)


def leaderboard(root: Path) -> str:
    """The expert, the peers and each recipe of :data:`HEADLINE_SEEDS` or more seeds on the suite's 6-link scenes.

    A recipe trained over seeds on the current simulation (``docs/results/seeds/runs.json``)
    shows the mean over its seeds with the 95 % interval (:func:`seed_interval`). Recipes of
    fewer seeds, and single earlier runs, are in the documentation's recipe and agent tables.
    """
    suite = [r for r in _rows(root / "evaluation.csv") if r["scenario"] == "random" and r["n_links"] == "6"]
    peers = {r["policy"]: r for r in suite}
    out = [
        [f"`{policy}`", METHODS[policy], "-", _num(peers[policy]["success_rate"], 3),
         _num(peers[policy]["collision_rate"], 3), "-", "-"]
        for policy in PEERS
    ]  # fmt: skip
    runs, rows = _seed_runs(root)
    for (recipe, n_links), mine in _recipes_of(runs).items():
        if len(mine) < HEADLINE_SEEDS or n_links != 6:
            continue
        cells = [", ".join(f"`{Path(r['run']).name}`" for r in mine), recipe, str(len(mine))]
        for suffix in ("", "+shield"):
            cells += [_over_seeds(mine, rows, suffix, key)[0] for key in ("success_rate", "collision_rate")]
        out.append(cells)
    header = ["policy", "method", "seeds", "success [95 % CI]", "contact", "behind the shield: success", "contact"]
    return _table(header, out)


def paper_figures(root: Path) -> str:
    """The paper's figures as ``make demo`` draws them, with what ``paper_figures.json`` says they measured."""
    m = json.loads((root / "paper_figures.json").read_text())
    reached = "reached without contact" if m["fig14_reached"] else "not reached"
    planned = "" if m["fig15_ok"] else " (the plan failed)"
    out = [
        ["![Fig. 9](docs/fig9_workspace.png)", "**Fig. 9**, the Monte Carlo workspace of the 6-link arm at +-85 deg "
         "(50,000 configurations drawn within the limits)."],
        ["![Fig. 13](docs/fig13_circle_track.png)", "**Fig. 13**, a circular end-effector trajectory, desired vs "
         f"measured in pymunk under position control: RMS error {m['fig13_rms_mm']:.1f} mm once on the circle."],
        ["![Fig. 14](docs/fig14_single_obstacle.png)", "**Fig. 14**, one obstacle, arm snapshots along the expert's "
         f"avoiding motion: {reached}, minimum clearance {m['fig14_clearance_mm']:.1f} mm."],
        ["![Figs. 15-16](docs/fig15_16_multi_obstacle.png)", "**Figs. 15-16**, three obstacles, the line-arc-line "
         "path outside the inflated (dashed) circles, planned with `plan_path` and run in pymunk: minimum "
         f"clearance {m['fig15_clearance_mm']:.1f} mm{planned}."],
    ]  # fmt: skip
    return _table(["", ""], out)


def env_speed(root: Path) -> str:
    """``benchmarks/bench_env.py``: env steps/s beside the bare physics loop of the same arm, and ``reset()``."""
    out = [
        [r["n_links"], r["observation"], f"{int(r['env']):,}", f"{int(r['bare']):,}", _num(r["ratio"], 2),
         f"{float(r['armsim_share']):.0%}", _num(r["reset_ms"], 2), _num(r["substeps"], 1)]
        for r in _rows(root / "speed" / "env.csv")
    ]  # fmt: skip
    header = ["links", "observation", "env step [steps/s]", "bare physics loop [steps/s]", "ratio"]
    return _table([*header, "in ArmSim.step", "reset() [ms]", "physics steps per control step"], out)


def coiled_speed(root: Path) -> str:
    """``benchmarks/bench_env.py``: the coiled arm's fast motion, per control step."""
    out = [
        [r["n_links"], _num(r["ms"], 2), _num(r["substeps"], 1), f"{float(r['turned']):.0%}"]
        for r in _rows(root / "speed" / "coiled.csv")
    ]
    return _table(["links", "ms a control step", "physics steps", "share of the command turned"], out)


def vector_speed(root: Path) -> str:
    """``benchmarks/bench_env.py``: the native vector env against single envs in ``SyncVectorEnv``."""
    out = [
        [
            r["arms"],
            f"{int(r['sync']):,}",
            f"{int(r['native']):,}",
            _num(r["ratio"], 2),
            f"{int(r['native_2_threads']):,}",
            _num(r["ratio_2_threads"], 2),
        ]
        for r in _rows(root / "speed" / "vector.csv")
    ]
    header = ["arms (6 links)", "SyncVectorEnv [steps/s]", "native vector env [steps/s]", "ratio"]
    return _table(header + ["native, 2 threads [steps/s]", "ratio"], out)


def train_speed(root: Path) -> str:
    """``benchmarks/bench_train.py``: SB3 training on the env against a trivial env of the same spaces."""
    out = [
        [r["algorithm"], f"{int(r['env']):,}", f"{int(r['trivial']):,}", _num(r["ratio"], 2)]
        for r in _rows(root / "speed" / "train.csv")
    ]
    return _table(["algorithm", "HRMAvoid-v0 [steps/s]", "trivial env, same spaces [steps/s]", "ratio"], out)


def her_speed(root: Path) -> str:
    """``benchmarks/bench_train.py``: TQC with hindsight relabelling against TQC without, in steps/s."""
    out = [[r["algorithm"], _num(r["steps_per_s"], 1), _num(r["ratio"], 2)] for r in _rows(root / "speed" / "her.csv")]
    return _table(["algorithm", "env steps/s", "of TQC without HER"], out)


def planner_speed(root: Path) -> str:
    """``benchmarks/bench_planner.py``: ELM's solves, ``configure`` and ``plan_to`` on random scenes."""
    rows = _rows(root / "speed" / "planner.csv")
    solve = [r for r in rows if r["measure"] == "solve"]
    configure = [r for r in rows if r["measure"] == "configure"]
    plan = [r for r in rows if r["measure"] == "plan_to"]
    arms = " / ".join(r["n_links"] for r in solve)
    out = [
        [f"`elm.solve`, n = {arms}", " / ".join(f"{float(r['elm_us']):.1f}" for r in solve) + " us"],
        [f"`elm.solve_batch`, n = {arms}", " / ".join(f"{float(r['batch_m_per_s']):.1f}" for r in solve) + " M/s"],
        [f"`peers.dls_ik` on the same targets, n = {arms}",
         " / ".join(f"{float(r['dls_us']):.0f}" for r in solve) + " us, converging on "
         + " / ".join(f"{float(r['dls_converged']):.0%}" for r in solve)],
        [f"`configure`, {' / '.join(r['circles'] for r in configure)} circles",
         " / ".join(f"{float(r['exact_ms']):.2f}" for r in configure) + " ms"],
    ]  # fmt: skip
    for r in plan:
        median, worst, share = float(r["median_ms"]), float(r["worst_ms"]), f"{float(r['solved']):.0%}"
        cell = f"median {median:.1f} ms, worst {worst:.1f} ms ({worst / median:.1f} x the median); solves {share}"
        if r.get("ompl_median_ms") not in (None, "", "nan"):
            ompl = float(r["ompl_median_ms"])
            cell += f"; OMPL median {ompl:.1f} ms ({ompl / median:.1f} x)"
        out.append([f"`plan_to`, {r['scenes']} random 5-circle scenes ({r.get('n_links') or 6} links)", cell])
    return _table(["measure", "figure"], out)


def planner_hard(root: Path) -> str:
    """``benchmarks/bench_planner.py``: ``plan_to`` against OMPL RRTConnect on the hard families."""
    out = []
    for r in _rows(root / "speed" / "planner-hard.csv"):
        elm, ompl, queries = float(r["elm_median_ms"]), float(r["ompl_median_ms"]), r["queries"]
        out.append([
            r["n_links"], r["family"], f"{elm:.1f}", _num(r["elm_worst_over_median"], 1),
            f"{r['elm_solved']}/{queries}",
            _num(r["ompl_median_ms"], 1), f"{r['ompl_solved']}/{queries}", f"{ompl / elm:.2f}",
        ])  # fmt: skip
    header = ["arm", "family", "ELM median ms", "ELM worst / median", "ELM solved", "OMPL median ms", "OMPL solved"]
    return _table([*header, "OMPL / ELM"], out)


def seed_interval(scores: list[float]) -> tuple[float, float, float, float]:
    """Mean, interquartile mean and the 95 % stratified-bootstrap interval of the mean of per-seed scores.

    Computed once per set of scores (the same recipe appears in several tables).
    """
    return _seed_interval(tuple(float(x) for x in scores))


@functools.cache
def _seed_interval(scores: tuple[float, ...]) -> tuple[float, float, float, float]:
    """:func:`seed_interval` of a tuple of scores.

    By ``rliable`` (Agarwal et al., 2021), one task: the runs are the strata's samples;
    2,000 resamples from a fixed generator, so the interval is the same on every run.
    rliable draws its resamples from numpy's global generator whatever ``random_state`` it
    is given, so that generator is seeded here for the call and restored after it.
    """
    import warnings

    import numpy as np
    from rliable import library as rly
    from rliable import metrics

    matrix = np.asarray(scores, dtype=np.float64)[:, None]

    def aggregates(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_mean(x), metrics.aggregate_iqm(x)])

    state = np.random.get_state()
    np.random.seed(0)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # arch's notice about its random_state argument
            point, interval = rly.get_interval_estimates(
                {"runs": matrix}, aggregates, reps=2000, random_state=np.random.RandomState(0)
            )
    finally:
        np.random.set_state(state)
    (mean, iqm), low, high = point["runs"], interval["runs"][0, 0], interval["runs"][1, 0]
    return float(mean), float(iqm), float(low), float(high)


def _arm(run: dict[str, Any]) -> int:
    """The arm a seed run was trained on (``n_links`` of ``runs.json``, 6 where it says none)."""
    return int(run.get("n_links", 6))


def _seed_runs(root: Path) -> tuple[list[dict[str, Any]], dict[str, dict[str, str]]]:
    """The seed runs of ``seeds/runs.json``, and the ``random`` row of each run (bare and shielded) on its arm."""
    runs = json.loads((root / "seeds" / "runs.json").read_text())
    wanted = {(r["label"] + suffix, str(_arm(r))) for r in runs for suffix in ("", "+shield")}
    rows = {
        r["policy"]: r
        for r in _rows(root / "seeds" / "evaluation.csv")
        if r["scenario"] == "random" and (r["policy"], r["n_links"]) in wanted
    }
    return runs, rows


def _recipes_of(runs: list[dict[str, Any]]) -> dict[tuple[str, int], list[dict[str, Any]]]:
    """The seed runs of each recipe and arm, in the order they first appear."""
    out: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in runs:
        out.setdefault((r["recipe"], _arm(r)), []).append(r)
    return out


def _over_seeds(mine: list[dict[str, Any]], rows: dict[str, dict[str, str]], suffix: str, key: str) -> list[str]:
    """``key`` of the runs ``mine`` (their ``suffix`` rows) over the seeds: ``"mean [low, high]"`` and the IQM.

    One run has no interval: its score alone, and ``-`` for the IQM.
    """
    scores = [float(rows[r["label"] + suffix][key]) for r in mine]
    if len(scores) == 1:
        return [f"{scores[0]:.3f}", "-"]
    mean, iqm, low, high = seed_interval(scores)
    return [f"{mean:.3f} [{low:.3f}, {high:.3f}]", f"{iqm:.3f}"]


def recipes(root: Path) -> str:
    """Each recipe over its seeds on the suite's ``random`` scenes of its arm: mean, 95 % interval, IQM."""
    runs, rows = _seed_runs(root)
    out = []
    for (recipe, n_links), mine in _recipes_of(runs).items():
        cells = [recipe, str(n_links), str(len(mine))]
        for suffix in ("", "+shield"):
            cells += _over_seeds(mine, rows, suffix, "success_rate")
            cells += _over_seeds(mine, rows, suffix, "collision_rate")[:1]
        out.append(cells)
    header = ["recipe", "links", "seeds", "success: mean [95 % CI]", "IQM", "contact: mean [95 % CI]"]
    return _table([*header, "behind the shield: success", "IQM", "contact"], out)


def recipe_runs(root: Path) -> str:
    """Every seed's run of :func:`recipes`, with what trained it."""
    runs, rows = _seed_runs(root)
    out = [
        [r["recipe"], str(_arm(r)), str(r["seed"]), f"`{r['run']}`", r["training"],
         _num(rows[r["label"]]["success_rate"], 3), _num(rows[r["label"]]["collision_rate"], 3),
         _num(rows[r["label"] + "+shield"]["success_rate"], 3), _num(rows[r["label"] + "+shield"]["collision_rate"], 3)]
        for r in runs
    ]  # fmt: skip
    header = ["recipe", "links", "seed", "run", "training", "success", "contact", "behind the shield: success"]
    header.append("contact")
    return _table(header, out)


#: What writes each generated table.
TABLES: dict[str, Callable[[Path], str]] = {
    "leaderboard": leaderboard,
    "default-suite": default_suite,
    "hard-suite": hard_suite,
    "hard-families": hard_families,
    "hard-times": hard_times,
    "agents-6": agents_6,
    "agents-12": agents_12,
    "outside-scenes": outside_scenes,
    "planner-ablation": planner_ablation,
    "her-runs": her_runs,
    "her-circles": her_circles,
    "her-suite": her_suite,
    "paper-figures": paper_figures,
    "env-speed": env_speed,
    "coiled-speed": coiled_speed,
    "vector-speed": vector_speed,
    "train-speed": train_speed,
    "her-speed": her_speed,
    "planner-speed": planner_speed,
    "planner-hard": planner_hard,
    "recipes": recipes,
    "recipe-runs": recipe_runs,
}

_BLOCK = re.compile(r"(<!-- report:(?P<name>[a-z0-9-]+) -->\n)(?P<body>.*?)(<!-- /report -->)", re.S)


def render(text: str, root: Path = RESULTS) -> str:
    """``text`` with every generated table rewritten from the results under ``root``.

    Raises:
        ValueError: A marker names a table :data:`TABLES` does not know.
    """

    def table(match: re.Match[str]) -> str:
        name = match["name"]
        if name not in TABLES:
            raise ValueError(f"report:{name} is not a table of baselines.report; known: {sorted(TABLES)}")
        if "<!-- report:" in match["body"]:
            raise ValueError(f"report:{name} has no <!-- /report --> before the next table")
        return match[1] + TABLES[name](root) + "\n" + match[4]

    return _BLOCK.sub(table, text)


def main(argv: list[str] | None = None) -> int:
    """Command line: rewrite the tables, or check them (exit status 1 if one differs)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("files", type=Path, nargs="*", help="Markdown files (default: README.md and docs/*.md)")
    parser.add_argument("--check", action="store_true", help="compare instead of writing; exit 1 on a difference")
    parser.add_argument("--results", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    files = args.files or [Path("README.md"), *sorted(Path("docs").glob("*.md"))]
    stale: list[str] = []
    for path in files:
        try:
            text = path.read_text()
            new = render(text, args.results)
        except (OSError, KeyError, ValueError) as exc:
            parser.error(f"{path}: {type(exc).__name__}: {exc}")
        names = [m["name"] for m in _BLOCK.finditer(text)]
        if args.check:
            pairs = zip(_BLOCK.finditer(text), _BLOCK.finditer(new))
            stale += [f"{path}:{m['name']}" for m, n in pairs if m["body"] != n["body"]]
        elif new != text:
            path.write_text(new)
            print(f"wrote {len(names)} tables into {path}: {names}")
    if stale:
        print(f"tables that differ from the results: {stale}; run python -m baselines.report")
        return 1
    print(f"{len(files)} files: every generated table matches the results" if args.check else "done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
