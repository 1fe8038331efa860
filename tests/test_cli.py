"""Command lines: exit status 0 on success, 2 and one ``error:`` line on a bad line, before any work."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ray")

from agents import sweep  # noqa: E402


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--algo", "foo"], "--algo"),
        (["--env", "Nope-v0"], "--env"),
        (["--grid", "learning_rate=abc"], "--grid learning_rate"),
        (["--cpus-per-trial", "-1"], "--cpus-per-trial"),
        (["--cpus-per-trial", "nan"], "--cpus-per-trial"),
        (["-n", "0"], "-n"),
    ],
)
def test_a_bad_sweep_stops_before_ray_with_one_error_line(argv: list[str], flag: str, tmp_path, capsys) -> None:
    out = tmp_path / "sweep"
    with pytest.raises(SystemExit) as info:
        sweep.main([*argv, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2
    assert "error:" in err[-1] and flag in err[-1]
    assert not out.exists()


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


def _agents_bad_lines(tmp_path: Path) -> list[tuple[str, list[str], str]]:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    twelve = _ppo_for(12, tmp_path / "twelve.zip")
    return [
        ("imitate", ["--max-minutes", "nan", "--finetune", "4096", "--warmup", "0"], "--max-minutes"),
        ("imitate", ["--finetune-lr", "-1"], "--finetune-lr"),
        ("imitate", ["--warmup", "1000", "--finetune", "512"], "--warmup"),
        ("imitate", ["--env-kwargs", "n_links:abc"], "--env-kwargs"),
        ("imitate", ["--env-kwargs", "w_collision:-5"], "w_collision"),
        ("imitate", ["--env-kwargs", "control:'foo'"], "control"),
        ("imitate", ["--init", str(a_file)], "--init"),
        ("imitate", ["--init", str(twelve)], "do not fit"),
        ("imitate", ["--out", str(a_file)], "is a file"),
        ("offpolicy", ["--out", str(a_file)], "is a file"),
        ("offpolicy", ["--max-minutes", "nan"], "--max-minutes"),
        ("curves", ["--out", str(a_file / "x.png")], "is a file"),
        ("curves", ["--results", str(a_file)], "--results"),
    ]


def test_bad_agents_command_lines_stop_before_any_work(tmp_path, capsys) -> None:
    import importlib

    for module, argv, message in _agents_bad_lines(tmp_path):
        main = importlib.import_module(f"agents.{module}").main
        out = ["--out", str(tmp_path / "out" / module)] if "--out" not in argv else []
        if module == "curves" and "--out" not in argv:
            out = ["--out", str(tmp_path / "out" / "curves.png")]
        with pytest.raises(SystemExit) as info:
            main([*argv, *out])
        err = capsys.readouterr().err.strip().splitlines()
        assert info.value.code == 2, (module, argv)
        assert err and "error:" in err[-1] and message in err[-1], (module, argv, err)
        assert not (tmp_path / "out").exists(), (module, argv)


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--algo", "foo"], "--algo"),
        (["-n", "0"], "-n"),
        (["--env", "Nope-v0"], "--env"),
        (["--env-kwargs", "n_links:abc"], "--env-kwargs"),
        (["--env-kwargs", "foo:1"], "foo"),
        (["--env-kwargs", "w_collision:-5"], "w_collision"),
        (["--env-kwargs", "control:'foo'"], "control"),
        (["--env-kwargs", "success_threshold:0"], "success_threshold"),
    ],
)
def test_a_bad_training_command_line_stops_before_the_zoo(argv: list[str], flag: str, tmp_path, capsys) -> None:
    from agents import train

    logs = tmp_path / "logs"
    with pytest.raises(SystemExit) as info:
        train.main([*argv, "-f", str(logs)])
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and err[-1].startswith("hrm-train: error:") and flag in err[-1]
    assert not logs.exists()
