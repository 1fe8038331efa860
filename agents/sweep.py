"""Sweeps of SB3 trainings on Ray Tune: a grid, or an Optuna search, one training per trial.

    python -m agents.sweep --algo ppo --grid seed=0,1 n_links=6,12 learning_rate=3e-4,1e-3 -n 300000
    python -m agents.sweep --algo sac --search optuna --trials 16 --grid learning_rate=1e-4,3e-4,1e-3 batch_size=128,256
    python -m agents.sweep ... --address auto        # on the running Ray cluster

Every trial runs :mod:`agents.train` (so rl-zoo3, with the shipped hyperparameters) into a
folder of its own, ``OUT/<trial>/<algo>/<env>_<N>/`` in the zoo layout (a rerun into
the same ``OUT`` makes ``<env>_2`` and reports that), and reports the
success rate of its last evaluation (``evaluations.npz``). ``seed`` and ``n_links`` (6 or 12:
the suite's arms) are trial settings; any other name is a hyperparameter passed as
``-params name:value``. The best trial's run folder is copied to ``OUT/best/`` and every
trial's settings and result go to ``OUT/sweep.csv``. Every machine of a cluster needs the
project installed; ``OUT`` must be a folder they all see (a shared file system), or use
one machine.
"""

from __future__ import annotations

import argparse
import ast
import csv
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from baselines.distributed import check_ray_address

__all__ = ["parse_grid", "trial_arguments", "run_trial", "main"]

#: Trial settings that are not hyperparameters.
SETTINGS = ("seed", "n_links")


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    """``name=v1,v2`` items as ``{name: [v1, v2]}``, values read as Python literals where they parse."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or not name or not values:
            raise ValueError(f"--grid takes name=value1,value2,..., got {item!r}")
        grid[name] = [_literal(v) for v in values.split(",")]
    if "n_links" in grid and not set(grid["n_links"]) <= {6, 12}:
        raise ValueError(f"--grid n_links takes the suite's arms 6 and 12, got {grid['n_links']}")
    return grid


#: Hyperparameters that must be numbers (a typo there fails every trial, inside Ray, after minutes).
NUMERIC = (
    "learning_rate", "gamma", "gae_lambda", "ent_coef", "vf_coef", "clip_range", "max_grad_norm",
    "batch_size", "n_steps", "n_epochs", "buffer_size", "learning_starts", "tau", "train_freq",
    "gradient_steps", "target_update_interval", "n_envs", "n_timesteps", "top_quantiles_to_drop_per_net",
)  # fmt: skip


def check_trials(algo: str, env_id: str, grid: dict[str, list[Any]], cpus_per_trial: float) -> None:
    """Refuse, before Ray starts, a sweep whose every trial would fail.

    Raises:
        ValueError: An algorithm without shipped hyperparameters, an env id not registered,
            a non-number for a numeric hyperparameter, or CPUs per trial not finite and > 0.
    """
    from agents.cli import check_env
    from agents.train import ALGOS

    if algo not in ALGOS:
        raise ValueError(f"--algo must be one of {list(ALGOS)}, got {algo!r}")
    check_env(env_id, {})
    for name in set(grid) & set(NUMERIC):
        bad = [v for v in grid[name] if isinstance(v, bool) or not isinstance(v, int | float)]
        if bad:
            raise ValueError(f"--grid {name} takes numbers, got {bad[0]!r}")
    if not (math.isfinite(cpus_per_trial) and cpus_per_trial > 0):
        raise ValueError(f"--cpus-per-trial must be a number > 0, got {cpus_per_trial}")


def _literal(text: str) -> Any:
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def trial_arguments(
    config: dict[str, Any], algo: str, env_id: str, steps: int, folder: Path, eval_episodes: int = 10
) -> list[str]:
    """The :mod:`agents.train` command line of one trial (five evaluations of ``eval_episodes``)."""
    from baselines.evaluate import ARMS

    argv = ["--algo", algo, "--env", env_id, "-n", str(steps), "-f", str(folder), "--seed", str(config.get("seed", 0))]
    argv += ["--eval-freq", str(max(steps // 5, 1)), "--eval-episodes", str(eval_episodes), "--vec-env", "dummy"]
    arm = ARMS[int(config.get("n_links", 6))]
    argv += ["--env-kwargs", *(f"{k}:{v}" for k, v in arm.items())]
    params = [f"{k}:{v!r}" for k, v in config.items() if k not in SETTINGS]
    if params:
        argv += ["-params", *params]
    return argv


def last_success(run: Path) -> float:
    """Success rate of the last evaluation in a zoo run folder (NaN without one)."""
    path = run / "evaluations.npz"
    if not path.is_file():
        return float("nan")
    data = np.load(path)
    return float(data["successes"][-1].mean()) if "successes" in data.files and data["successes"].size else float("nan")


def run_trial(
    config: dict[str, Any], algo: str, env_id: str, steps: int, out: Path, eval_episodes: int = 10
) -> dict[str, Any]:
    """Train one trial into ``out/<name>`` and return its result."""
    from agents import train

    name = "_".join(f"{k}={v}" for k, v in sorted(config.items())) or "default"
    folder = out / name
    before = set(_runs(folder / algo, env_id))
    train.main(trial_arguments(config, algo, env_id, steps, folder, eval_episodes))
    made = [r for r in _runs(folder / algo, env_id) if r not in before]
    if not made:
        raise RuntimeError(f"the training of trial {name} made no run folder in {folder / algo}")
    run = made[-1]
    return {"trial": name, "run": str(run), "success_rate": last_success(run), **config}


def _runs(folder: Path, env_id: str) -> list[Path]:
    """The zoo's run folders ``<env>_<N>`` in ``folder``, in the order of ``N``."""
    found = [
        (int(p.name.rsplit("_", 1)[1]), p) for p in folder.glob(f"{env_id}_*") if p.name.rsplit("_", 1)[1].isdigit()
    ]
    return [p for _, p in sorted(found)]


def _trainable(config: dict[str, Any]) -> None:
    from ray import tune

    fixed = config.pop("_sweep")
    tune.report(
        run_trial(config, fixed["algo"], fixed["env"], fixed["steps"], Path(fixed["out"]), fixed["eval_episodes"])
    )


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    """Command line: run the sweep on Ray Tune, write ``sweep.csv`` and export the best run."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", default="ppo")
    parser.add_argument("--env", default="HRMAvoid-v0")
    parser.add_argument("--grid", nargs="*", default=["seed=0,1"], help="name=value1,value2 ...")
    parser.add_argument("-n", "--n-timesteps", type=int, default=300_000, help="env steps per trial")
    parser.add_argument("--search", choices=["grid", "optuna"], default="grid")
    parser.add_argument("--trials", type=int, default=8, help="Optuna trials")
    parser.add_argument("--address", default=None, help="Ray cluster address ('auto' for the running one)")
    parser.add_argument(
        "--allow-public-ray",
        action="store_true",
        help="join an --address that is not loopback, private or link-local (see SECURITY.md)",
    )
    parser.add_argument("--cpus-per-trial", type=float, default=1.0)
    parser.add_argument("--eval-episodes", type=int, default=10, help="episodes of each evaluation")
    parser.add_argument("--out", type=Path, default=Path("logs/sweep"))
    args = parser.parse_args(argv)
    try:
        grid = parse_grid(args.grid)
    except ValueError as exc:
        parser.error(str(exc))
    if args.n_timesteps < 1 or args.trials < 1 or args.eval_episodes < 1:
        parser.error("-n, --trials and --eval-episodes must be >= 1")
    try:
        check_trials(args.algo, args.env, grid, args.cpus_per_trial)
    except ValueError as exc:
        parser.error(str(exc))
    if args.address is not None:
        try:
            check_ray_address(args.address, args.allow_public_ray)
        except ValueError as exc:
            parser.error(f"--address: {exc}")
    from ray import tune

    from baselines.distributed import init_ray

    ray, started = init_ray(args.address)
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    fixed = {
        "algo": args.algo,
        "env": args.env,
        "steps": args.n_timesteps,
        "out": str(out),
        "eval_episodes": args.eval_episodes,
    }
    if args.search == "grid":
        space: dict[str, Any] = {k: tune.grid_search(v) for k, v in grid.items()}
        tune_config = tune.TuneConfig(metric="success_rate", mode="max")
    else:
        from ray.tune.search.optuna import OptunaSearch

        space = {k: tune.choice(v) for k, v in grid.items()}
        tune_config = tune.TuneConfig(
            metric="success_rate", mode="max", search_alg=OptunaSearch(), num_samples=args.trials
        )
    space["_sweep"] = fixed
    trainable = tune.with_resources(_trainable, {"cpu": args.cpus_per_trial})
    run_config = tune.RunConfig(name="sweep", storage_path=str(out / "tune"), verbose=1)
    try:
        results = tune.Tuner(trainable, param_space=space, tune_config=tune_config, run_config=run_config).fit()
    finally:
        if started:
            ray.shutdown()
    trials = [results[i] for i in range(len(results))]
    rows = [dict(r.metrics) for r in trials if r.metrics and "trial" in r.metrics]
    keys = ["trial", "success_rate", "run", *grid]
    if not rows:
        raise SystemExit(f"hrm-sweep: error: no trial finished; Ray Tune's log is in {out / 'tune'}")
    with open(out / "sweep.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    scored = [r for r in rows if r["success_rate"] == r["success_rate"]]
    if scored:
        best = max(scored, key=lambda r: r["success_rate"])
        shutil.rmtree(out / "best", ignore_errors=True)  # an earlier sweep's best must not linger
        shutil.copytree(best["run"], out / "best")
        print(f"best trial {best['trial']}: success rate {best['success_rate']:.2f}, exported to {out / 'best'}")
    print(f"wrote {out / 'sweep.csv'}")
    return rows


def cli() -> int:
    """Console-script entry point: :func:`main` on ``sys.argv``, exit status 0 once it has finished."""
    main()
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
