"""Train an SB3 agent on HRMAvoid with rl-zoo3 and the project's hyperparameters.

    python -m agents.train --algo ppo [--env HRMAvoid-v0] [any rl_zoo3.train flag]
    hrm-train --algo tqc --env HRMAvoidGoal-v0 -n 200000 --eval-freq 10000

The same as ``python -m rl_zoo3.train`` with the project's defaults filled in where the
command line does not set them: ``--env HRMAvoid-v0``, ``--gym-packages hrm_gym``, ``-conf
agents/hyperparams/<algo>.yml``, ``-f logs``, ``--num-threads 1`` (small MLPs on the CPU),
``--device cpu``, the progress bar, and TensorBoard logs under ``logs/tensorboard`` when
TensorBoard is installed. Run folders are the zoo's (``logs/<algo>/<env>_<N>/``), so
``rl_zoo3.enjoy``, ``rl_zoo3.record_video`` and ``-optimize`` work on them unchanged.
"""

from __future__ import annotations

import importlib.util
import itertools
import sys
from pathlib import Path
from typing import Any

from agents.cli import check_env, parse_kwargs

__all__ = ["HYPERPARAMS", "ALGOS", "zoo_arguments", "check_command_line", "main"]

#: Folder of the shipped hyperparameters, one rl-zoo3 YAML per algorithm.
HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams"
#: Algorithms with shipped hyperparameters.
ALGOS = tuple(sorted(p.stem for p in HYPERPARAMS.glob("*.yml")))


def _given(argv: list[str], *flags: str) -> bool:
    return any(a == f or a.startswith(f + "=") for a in argv for f in flags)


def _value(argv: list[str], flag: str, default: str) -> str:
    for i, a in enumerate(argv):
        if a == flag and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith(flag + "="):
            return a.split("=", 1)[1]
    return default


def _shown(path: Path) -> str:
    """``path`` relative to the working folder where it lies below it (run folders record it)."""
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _items(argv: list[str], flag: str) -> list[str]:
    """The values after ``flag`` up to the next flag (``--env-kwargs a:1 b:2 --seed 0`` gives ``a:1``, ``b:2``)."""
    if flag not in argv:
        return []
    rest = argv[argv.index(flag) + 1 :]
    return list(itertools.takewhile(lambda a: not (a.startswith("-") and a[1:2].isalpha()), rest))


def check_command_line(argv: list[str]) -> None:
    """Check what the zoo would find wrong only after minutes, or not at all, before anything runs.

    The algorithm, ``-n`` (the zoo reads ``<= 0`` as "the YAML's", 2e6 steps), the env id,
    and the env's keyword arguments (the YAML's for that env with ``--env-kwargs`` over them)
    through the env's own checks.

    Raises:
        ValueError: Naming the flag.
    """
    algo = _algorithm(argv)
    for flag in ("-n", "--n-timesteps"):
        if _given(argv, flag):
            text = _value(argv, flag, "")
            if not text.lstrip("-").isdigit() or int(text) < 1:
                raise ValueError(f"{flag} must be a number of steps >= 1, got {text!r}")
    env_id = _value(argv, "--env", "HRMAvoid-v0")
    conf = _conf(argv, algo)
    kwargs = _yaml_env_kwargs(conf, env_id) if conf.is_file() else {}
    kwargs.update(parse_kwargs(_items(argv, "--env-kwargs")))
    check_env(env_id, kwargs)


def _algorithm(argv: list[str]) -> str:
    """``--algo`` (``ppo`` by default); refused without shipped hyperparameters unless ``-conf`` gives others."""
    algo = _value(argv, "--algo", "ppo")
    if algo not in ALGOS and not _given(argv, "-conf", "--conf-file"):
        raise ValueError(f"--algo: no shipped hyperparameters for {algo!r}; shipped: {list(ALGOS)}")
    return algo


def _conf(argv: list[str], algo: str) -> Path:
    """The hyperparameter file the run reads: ``-conf``'s, else the shipped one of ``algo``."""
    for flag in ("-conf", "--conf-file"):
        if _given(argv, flag):
            return Path(_value(argv, flag, ""))
    return HYPERPARAMS / f"{algo}.yml"


def _yaml_env_kwargs(conf: Path, env_id: str) -> dict[str, Any]:
    """The ``env_kwargs`` of ``env_id`` in the YAML ``conf`` (none for an env it does not list, or a Python conf)."""
    import yaml

    if conf.suffix not in (".yml", ".yaml"):
        return {}
    entry = (yaml.safe_load(conf.read_text()) or {}).get(env_id) or {}
    return dict(entry.get("env_kwargs") or {})


def _eval_env_kwargs(argv: list[str], algo: str) -> list[str]:
    """``--eval-env-kwargs`` with the YAML's ``env_kwargs``, where the command line gives neither flag.

    The zoo passes a YAML's ``env_kwargs`` to the training env only: without this, a run whose
    YAML sets the task (no circles, a shorter episode) would be evaluated on the default env.
    """
    if _given(argv, "--env-kwargs", "--eval-env-kwargs") or not _conf(argv, algo).is_file():
        return []
    kwargs = _yaml_env_kwargs(_conf(argv, algo), _value(argv, "--env", "HRMAvoid-v0"))
    return ["--eval-env-kwargs", *(f"{k}:{v!r}" for k, v in kwargs.items())] if kwargs else []


def zoo_arguments(argv: list[str]) -> list[str]:
    """``argv`` with the project's defaults added where it does not set them."""
    args = list(argv)
    algo = _algorithm(args)
    defaults: list[tuple[tuple[str, ...], list[str]]] = [
        (("--algo",), ["--algo", algo]),
        (("--env",), ["--env", "HRMAvoid-v0"]),
        (("--gym-packages",), ["--gym-packages", "hrm_gym"]),
        (("-conf", "--conf-file"), ["-conf", _shown(HYPERPARAMS / f"{algo}.yml")]),
        (("-f", "--log-folder"), ["-f", "logs"]),
        (("--num-threads",), ["--num-threads", "1"]),
        (("--device",), ["--device", "cpu"]),
        (("-P", "--progress"), ["-P"]),
    ]
    if importlib.util.find_spec("tensorboard") is not None:
        defaults.append((("-tb", "--tensorboard-log"), ["-tb", str(Path(_value(args, "-f", "logs")) / "tensorboard")]))
    for flags, extra in defaults:
        if not _given(args, *flags):
            args += extra
    return args + _eval_env_kwargs(args, algo)


def main(argv: list[str] | None = None) -> None:
    """Run ``rl_zoo3.train`` with the project's defaults, once the command line is checked."""
    given = list(sys.argv[1:] if argv is None else argv)
    if not {"-h", "--help"} & set(given):
        try:
            check_command_line(given)
        except ValueError as exc:
            print(f"hrm-train: error: {exc}", file=sys.stderr)
            raise SystemExit(2) from exc
    args = zoo_arguments(given)
    try:
        from rl_zoo3.train import train
    except ImportError as exc:
        raise SystemExit('hrm-train: error: rl-zoo3 is not installed: pip install "hrm-gym[train]"') from exc
    saved = sys.argv
    sys.argv = ["rl_zoo3.train", *args]
    try:
        train()
    finally:
        sys.argv = saved


def cli() -> int:
    """Console-script entry point: :func:`main` on ``sys.argv``, exit status 0 once it has finished."""
    main()
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
