"""Command lines: exit status 0 on success, 2 and one ``error:`` line on a bad line, before any work."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ray")


def _script(name: str) -> str:
    found = shutil.which(name, path=str(Path(sys.executable).parent))
    if found is None:
        pytest.skip(f"the console script {name} is not installed")
    return found


def test_the_console_scripts_exit_0_after_a_successful_run(tmp_path) -> None:
    done = subprocess.run(
        [_script("hrm-evaluate"), "--suite", "tiny", "--policies", "random", "--n-links", "6", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "[{" not in done.stderr  # no return value printed
    assert (tmp_path / "evaluation.md").is_file()


@pytest.mark.parametrize(
    ("script", "argv"),
    [
        ("hrm-evaluate", ["--suite", "tiny", "--policies", "nope"]),
        ("hrm-evaluate", ["--suite", "tiny", "--ray", "203.0.113.7:6379"]),
        ("hrm-sweep", ["--algo", "foo"]),
    ],
)
def test_the_console_scripts_exit_2_on_a_bad_command_line(script: str, argv: list[str], tmp_path) -> None:
    out = tmp_path / "out"
    done = subprocess.run([_script(script), *argv, "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "error:" in done.stderr.strip().splitlines()[-1]
    assert not out.exists()


def _ppo_for(n_links: int, path: Path) -> Path:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    from baselines.evaluate import ARMS

    torch.set_num_threads(1)
    PPO("MlpPolicy", gym.make("HRMAvoid-v0", **ARMS[n_links]), n_steps=64, batch_size=32, device="cpu").save(path)
    return path


#: Bad command lines of every ``agents`` command: the module, its arguments (``{file}`` a file,
#: ``{twelve}`` a PPO zip of the 12-link arm) and what the one error line must name.
BAD_LINES = [
    ("sweep", ["--algo", "foo"], "--algo"),
    ("sweep", ["--env", "Nope-v0"], "--env"),
    ("sweep", ["--grid", "learning_rate=abc"], "--grid learning_rate"),
    ("sweep", ["--cpus-per-trial", "-1"], "--cpus-per-trial"),
    ("sweep", ["--cpus-per-trial", "nan"], "--cpus-per-trial"),
    ("sweep", ["-n", "0"], "-n"),
    ("train", ["--algo", "foo"], "--algo"),
    ("train", ["-n", "0"], "-n"),
    ("train", ["--env", "Nope-v0"], "--env"),
    ("train", ["--env-kwargs", "n_links:abc"], "--env-kwargs"),
    ("train", ["--env-kwargs", "foo:1"], "foo"),
    ("train", ["--env-kwargs", "w_collision:-5"], "w_collision"),
    ("train", ["--env-kwargs", "control:'foo'"], "control"),
    ("train", ["--env-kwargs", "success_threshold:0"], "success_threshold"),
    ("imitate", ["--max-minutes", "nan", "--finetune", "4096", "--warmup", "0"], "--max-minutes"),
    ("imitate", ["--finetune-lr", "-1"], "--finetune-lr"),
    ("imitate", ["--warmup", "1000", "--finetune", "512"], "--warmup"),
    ("imitate", ["--env-kwargs", "n_links:abc"], "--env-kwargs"),
    ("imitate", ["--env-kwargs", "w_collision:-5"], "w_collision"),
    ("imitate", ["--env-kwargs", "control:'foo'"], "control"),
    ("imitate", ["--init", "{file}"], "--init"),
    ("imitate", ["--init", "{twelve}"], "do not fit"),
    ("imitate", ["--out", "{file}"], "is a file"),
    ("offpolicy", ["--out", "{file}"], "is a file"),
    ("offpolicy", ["--max-minutes", "nan"], "--max-minutes"),
    ("curves", ["--out", "{file}/x.png"], "is a file"),
    ("curves", ["--results", "{file}"], "--results"),
    ("curves", ["--min-seeds", "0"], "--min-seeds"),
]
#: The flag each command writes its output under, and what its error line starts with.
OUTPUT = {"train": ("-f", "hrm-train: error:"), "curves": ("--out", "")}


@pytest.mark.parametrize(("module", "argv", "message"), BAD_LINES)
def test_a_bad_agents_command_line_stops_before_any_work(
    module: str, argv: list[str], message: str, tmp_path, capsys
) -> None:
    import importlib

    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    twelve = _ppo_for(12, tmp_path / "twelve.zip") if "{twelve}" in argv else None
    argv = [a.replace("{file}", str(a_file)).replace("{twelve}", str(twelve)) for a in argv]
    flag, prefix = OUTPUT.get(module, ("--out", ""))
    out = tmp_path / "out" / ("curves.png" if module == "curves" else module)
    main = importlib.import_module(f"agents.{module}").main
    with pytest.raises(SystemExit) as info:
        main([*argv, *([] if flag in argv else [flag, str(out)])])
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2, err
    assert err and "error:" in err[-1] and err[-1].startswith(prefix) and message in err[-1], err
    assert not (tmp_path / "out").exists()
