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
import sys
from pathlib import Path

__all__ = ["HYPERPARAMS", "ALGOS", "zoo_arguments", "main"]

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


def zoo_arguments(argv: list[str]) -> list[str]:
    """``argv`` with the project's defaults added where it does not set them."""
    args = list(argv)
    algo = _value(args, "--algo", "ppo")
    if algo not in ALGOS and not _given(args, "-conf", "--conf-file"):
        raise SystemExit(f"hrm-train: error: no shipped hyperparameters for --algo {algo!r}; shipped: {list(ALGOS)}")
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
    return args


def main(argv: list[str] | None = None) -> None:
    """Run ``rl_zoo3.train`` with the project's defaults."""
    args = zoo_arguments(list(sys.argv[1:] if argv is None else argv))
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
