"""The evaluation CLI and the figures, end to end on tiny budgets."""

from __future__ import annotations

import json
import os

import imageio.v2 as imageio
import pytest

from baselines import evaluate, figures

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


def test_cli_runs_tiny_suite_and_writes_outputs(tmp_path) -> None:
    rows = evaluate.main(["--suite", "tiny", "--policies", "elm", "random", "--n-links", "6", "--out", str(tmp_path)])
    for name in ("evaluation.md", "evaluation.csv", "evaluation.json", "episodes.csv"):
        assert (tmp_path / name).stat().st_size > 0
    data = json.loads((tmp_path / "evaluation.json").read_text())
    assert {r["policy"] for r in data} == {"elm", "random"}
    assert {r["scenario"] for r in data} == {"random", "paper-single", "paper-multi", "narrow", "circle-track"}
    elm_random = next(r for r in rows if r["policy"] == "elm" and r["scenario"] == "random")
    assert elm_random["episodes"] == 3 and elm_random["success_rate"] == 1.0
    assert "| policy |" in (tmp_path / "evaluation.md").read_text()


def test_cli_rejects_unknown_policy(tmp_path) -> None:
    with pytest.raises(ValueError, match="policy"):
        evaluate.main(["--suite", "tiny", "--policies", "nope", "--out", str(tmp_path)])


def test_suite_is_fixed() -> None:
    a, b = evaluate.suite("default"), evaluate.suite("default")
    assert a == b and len(a) == 300 + 100 + 8
    with pytest.raises(ValueError, match="suite"):
        evaluate.suite("huge")


@pytest.mark.parametrize(
    ("make", "shape"),
    [
        (lambda out: figures.fig14_single(out)[0], (660, 660)),
        (lambda out: figures.fig15_multi(out)[0], (660, 1320)),
        (lambda out: figures.fig13_circle(out)[0], (550, 1210)),
    ],
)
def test_figures_are_pngs_of_the_expected_size(tmp_path, make, shape) -> None:
    path = make(tmp_path)
    assert path.suffix == ".png"
    assert imageio.imread(path).shape[:2] == shape


def test_cli_scores_an_sb3_model(tmp_path) -> None:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO("MlpPolicy", gym.make("HRMAvoid-v0"), n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    path = tmp_path / "ppo_tiny.zip"
    model.save(path)
    rows = evaluate.main(["--suite", "tiny", "--policies", "--model", f"ppo:{path}", "--out", str(tmp_path / "res")])
    # Trained on the 6-link arm, so scored only there.
    assert {r["policy"] for r in rows} == {f"ppo:{tmp_path.name}/ppo_tiny"}
    assert sum(r["episodes"] for r in rows) == 3 + 4


def test_cli_rejects_a_malformed_model_argument(tmp_path) -> None:
    with pytest.raises(SystemExit):
        evaluate.main(["--suite", "tiny", "--policies", "--model", "nocolon.zip", "--out", str(tmp_path)])
