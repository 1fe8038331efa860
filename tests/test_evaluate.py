"""The evaluation CLI and the figures, end to end on tiny budgets."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import imageio.v2 as imageio
import pytest

from baselines import evaluate, figures
from baselines.results import TIMING_COLUMNS, EpisodeResult, paired_steps, read_episodes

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
    episodes = read_episodes(tmp_path / "episodes.csv")
    assert all((r.failure == "") == r.success for r in episodes)
    random_failures = {r.failure for r in episodes if r.policy == "random" and not r.success}
    assert random_failures and random_failures <= {"contact", "time-out"}
    assert "Why episodes failed" in (tmp_path / "evaluation.md").read_text()
    # The closest approach: within the threshold on a success, and the end distance bounds it.
    reached = [r.closest_m for r in episodes if r.success and r.scenario != "circle-track"]
    assert reached and max(reached) <= 0.02
    timed_out = [r for r in episodes if r.failure == "time-out"]
    assert all(r.closest_m > 0.02 for r in timed_out)


def test_failure_reasons_say_what_stopped_the_episode() -> None:
    assert evaluate.failure_reason(True, ["no route"]) == "contact"
    assert evaluate.failure_reason(False, None) == "time-out"
    assert "not finished" in evaluate.failure_reason(False, [])
    assert evaluate.failure_reason(False, ["no posture", "no posture", "no route"]) == "time-out: no posture; no route"


def _episode(policy: str, seed: int, success: bool, steps: int) -> EpisodeResult:
    nan = float("nan")
    return EpisodeResult(policy, "random", seed, 6, success, False, steps, nan, nan, nan, nan, nan, nan)


def test_paired_steps_compare_only_the_scenes_both_solved() -> None:
    runs = [
        _episode("elm", 0, True, 30), _episode("elm", 1, True, 20), _episode("elm", 2, False, 150),
        _episode("ppo", 0, True, 20), _episode("ppo", 1, True, 40), _episode("ppo", 2, True, 10),
    ]  # fmt: skip
    (row,) = paired_steps(runs, "elm")
    assert row["policy"] == "ppo" and row["scenes"] == 2  # seed 2: the reference failed it
    assert row["steps"] == 30.0 and row["elm_steps"] == 25.0 and row["fewer_steps"] == 0.5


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


def _tiny_ppo(path: Path) -> Path:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO("MlpPolicy", gym.make("HRMAvoid-v0"), n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.save(path)
    return path


def _bad_command_lines(tmp_path: Path) -> list[tuple[list[str], str]]:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    model = _tiny_ppo(tmp_path / "ppo.zip")
    truncated = tmp_path / "truncated.zip"
    truncated.write_bytes(model.read_bytes()[:2000])
    return [
        (["--policies", "elm", "nope"], "nope"),
        (["--policies"], "nothing to score"),
        (["--n-links"], "--n-links"),
        (["--n-links", "30"], "has the arms [6, 12]"),
        (["--policies", "elm", "elm"], "twice"),
        (["--out", str(a_file)], "a file"),
        (["--out", str(a_file / "below")], "cannot write"),
        (["--policies", "--model", "nocolon.zip"], "ALGO:PATH"),
        (["--policies", "--model", "ppo:missing.zip"], "does not exist"),
        (["--policies", "--model", "nope:" + str(model)], "algorithm"),
        (["--policies", "--model", "ppo:" + str(truncated)], "cannot load"),
        (["--policies", "--model", "sac:" + str(model)], "saved by PPO, not SAC"),
        (["--policies", "--model", "a2c:" + str(model)], "saved by PPO, not A2C"),
        (["--policies", "--model", "trpo:" + str(model)], "saved by PPO, not TRPO"),
        (["--policies", "--model", f"ppo:{model}", "--model", f"ppo:{model}"], "second policy"),
        (["--ray", "203.0.113.7:6379"], "--allow-public-ray"),
        (["--ray", "10.0.0.1:port"], "port must be a number"),
        (["--ray", "127.0.0.1:1"], "nothing answers at 127.0.0.1:1"),
        (["--shield", "--shield-margin", "1e-9"], "--shield-margin must be a clearance in [0.005, 0.06]"),
        (["--shield", "--shield-margin", "1e6"], "--shield-margin"),
    ]


def test_bad_command_lines_stop_before_any_episode(tmp_path, capsys) -> None:
    for argv, message in _bad_command_lines(tmp_path):
        out = tmp_path / "out"
        full = ["--suite", "tiny", *argv] if "--out" in argv else ["--suite", "tiny", "--out", str(out), *argv]
        with pytest.raises(SystemExit) as info:
            evaluate.main(full)
        err = capsys.readouterr().err.strip().splitlines()
        assert info.value.code == 2, argv
        assert len(err) == 1 and message in err[0], (argv, err)
        assert not (out / "episodes.csv").exists(), argv
        assert "--out" in argv or not out.exists(), argv


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]


def test_resume_after_an_interrupt_gives_the_full_run(tmp_path) -> None:
    argv = ["--suite", "tiny", "--policies", "elm", "random", "--n-links", "6"]
    full, part = tmp_path / "full", tmp_path / "part"
    evaluate.main([*argv, "--out", str(full)])
    lines = (full / "episodes.csv").read_text().splitlines(keepends=True)
    part.mkdir()
    # Four whole rows and a torn fifth: what an interrupt inside a write leaves.
    (part / "episodes.csv").write_text("".join(lines[:5]) + lines[5][:17])
    evaluate.main([*argv, "--out", str(part), "--resume"])
    assert _rows(part / "episodes.csv") == _rows(full / "episodes.csv")
    assert _rows(part / "evaluation.csv") == _rows(full / "evaluation.csv")


def test_json_is_strict(tmp_path) -> None:
    evaluate.main(["--suite", "tiny", "--policies", "random", "--n-links", "6", "--out", str(tmp_path)])

    def refuse(token: str) -> None:
        raise AssertionError(f"non-standard JSON token {token}")

    data = json.loads((tmp_path / "evaluation.json").read_text(), parse_constant=refuse)
    assert any(r["steps_to_goal"] is None for r in data)  # undefined means are null, not NaN


class _Flaky:
    """A policy that raises on the episodes of seed 1."""

    def __init__(self, env) -> None:
        from baselines.expert import ELMExpert

        self.inner = ELMExpert(env)
        self.slots: list = []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        if self.seed == 1:
            raise RuntimeError("planner exploded")
        return self.inner.predict(obs, state, episode_start, deterministic)

    def reseed(self, seed: int) -> None:
        self.seed = seed
        self.inner.slots = []


def test_a_policy_that_raises_fails_that_episode_and_the_run_goes_on() -> None:
    episodes = [e for e in evaluate.suite("tiny") if e.n_links == 6 and e.scenario == "random"]
    results = evaluate.evaluate_policy_on("flaky", episodes, factory=_Flaky)
    assert [r.error for r in results] == ["", "RuntimeError: planner exploded", ""]
    assert [r.success for r in results] == [True, False, True]
    assert evaluate.summarise(results)[0]["errors"] == 1


def test_ray_gives_the_sequential_answer(tmp_path) -> None:
    pytest.importorskip("ray")
    argv = ["--suite", "tiny", "--policies", "elm", "fabrik", "dls-avoid", "random", "--chunk-size", "2"]
    seq, par = tmp_path / "seq", tmp_path / "ray"
    evaluate.main([*argv, "--out", str(seq)])
    evaluate.main([*argv, "--out", str(par), "--ray", "--ray-cpus", "2"])
    assert _rows(par / "episodes.csv") == _rows(seq / "episodes.csv")
    assert _rows(par / "evaluation.csv") == _rows(seq / "evaluation.csv")
    assert len(_rows(seq / "episodes.csv")) == 4 * 12


class _DiesOnce:
    """A policy spec whose first worker dies (a killed process); the retry builds a random policy."""

    label, goal, observe = "dies-once", False, ()

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def build(self, env):
        if not os.path.exists(self.marker):
            open(self.marker, "w").close()
            os._exit(1)
        from baselines.policy import RandomPolicy

        return RandomPolicy(env)


def test_a_chunk_whose_worker_dies_is_run_again(tmp_path) -> None:
    ray = pytest.importorskip("ray")
    import sys

    from baselines.distributed import run_on_ray

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import tests/
    episodes = [e for e in evaluate.suite("tiny") if e.n_links == 6][:2]
    got: list = []
    run_on_ray([(_DiesOnce(str(tmp_path / "died")), episodes)], got.extend, num_cpus=1)
    assert (tmp_path / "died").exists()
    assert [(r.policy, r.seed, r.error) for r in got] == [("dies-once", e.seed, "") for e in episodes]


def test_hard_suite_covers_every_family_and_arm() -> None:
    episodes = evaluate.suite("hard")
    families = ("clutter", "gap", "wrap", "behind", "curled", "dense", "scatter")
    assert {(e.scenario, e.n_links) for e in episodes} == {(f, n) for f in families for n in (6, 12, 30, 40, 64)}
    assert len(episodes) == 7 * 5 * evaluate.HARD_SUITES["hard"]


def test_cli_runs_the_small_hard_suite(tmp_path) -> None:
    rows = evaluate.main(
        ["--suite", "hard-small", "--n-links", "6", "--policies", "fabrik", "random", "--out", str(tmp_path)]
    )
    assert {(r["policy"], r["scenario"]) for r in rows} == {
        (p, f) for p in ("fabrik", "random") for f in ("clutter", "gap", "wrap", "behind", "curled", "dense", "scatter")
    }
    assert all(r["episodes"] == 1 for r in rows)
    from baselines import claim

    claim.main(["--results", str(tmp_path), "--out", str(tmp_path / "fig")])
    for name in ("claim_success.png", "claim_time.png"):
        assert (tmp_path / "fig" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = claim.claim_table(read_episodes(tmp_path / "episodes.csv"))
    assert "| fabrik | 6 | 7 |" in table and "| random | 6 | 7 |" in table


@pytest.mark.parametrize("flags", [("observe_links",), ("observe_approach",), ("observe_links", "observe_approach")])
def test_the_suite_scores_a_model_that_observes_optional_blocks(tmp_path, flags: tuple[str, ...]) -> None:
    """A model trained with optional observation blocks is scored in an env that writes them."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = gym.make("HRMAvoid-v0", **dict.fromkeys(flags, True))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    path = tmp_path / "links.zip"
    model.save(path)
    argv = ["--suite", "tiny", "--n-links", "6", "--policies", "--model", f"ppo:{path}", "--out", str(tmp_path / "res")]
    rows = evaluate.main(argv)
    assert sum(r["episodes"] for r in rows) == 3 + 4
    assert all(r["errors"] == 0 for r in rows)


def test_resume_refuses_another_runs_rows_and_names_a_corrupt_row(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    evaluate.main(["--suite", "tiny", "--policies", "random", "--n-links", "6", "--out", str(out)])
    capsys.readouterr()
    log = out / "episodes.csv"
    before = log.read_text()
    cases = [
        (["--suite", "tiny", "--policies", "elm", "--n-links", "6"], "not in this run"),
        (["--suite", "tiny", "--policies", "random", "--n-links", "12"], "not in this run"),
    ]
    for argv, message in cases:
        with pytest.raises(SystemExit) as info:
            evaluate.main([*argv, "--out", str(out), "--resume"])
        assert info.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0] and str(log) in err[0], err
        assert log.read_text() == before
    lines = before.splitlines(keepends=True)
    fields = lines[1].split(",")
    fields[2] = "zz"  # the seed
    log.write_text(lines[0] + ",".join(fields) + "".join(lines[2:]))
    with pytest.raises(SystemExit) as info:
        evaluate.main(["--suite", "tiny", "--policies", "random", "--n-links", "6", "--out", str(out), "--resume"])
    err = capsys.readouterr().err.strip()
    assert info.value.code == 2 and f"{log}, line 2" in err and "zz" in err


def test_a_renamed_zoo_run_folder_keeps_its_observation_statistics(tmp_path) -> None:
    """find_model: the statistics of a run folder under any name, and no guess between two."""
    from baselines.evaluate import find_model

    zoo = tmp_path / "HRMAvoid-v0_3"
    renamed = tmp_path / "ppo-1"
    for run in (zoo, renamed):
        (run / "HRMAvoid-v0").mkdir(parents=True)
        (run / "best_model.zip").write_bytes(b"")
        (run / "HRMAvoid-v0" / "vecnormalize.pkl").write_bytes(b"")
    for run in (zoo, renamed):
        assert find_model(run) == (run / "best_model.zip", run / "HRMAvoid-v0" / "vecnormalize.pkl")
    (renamed / "other").mkdir()
    (renamed / "other" / "vecnormalize.pkl").write_bytes(b"")
    with pytest.raises(ValueError, match="several vecnormalize.pkl"):
        find_model(renamed)
    bare = tmp_path / "tqc-run"
    bare.mkdir()
    (bare / "best_model.zip").write_bytes(b"")
    assert find_model(bare) == (bare / "best_model.zip", None)


def test_rescore_replaces_a_policys_rows_in_place_and_keeps_the_others(tmp_path, capsys) -> None:
    argv = ["--suite", "tiny", "--n-links", "6", "--out", str(tmp_path)]
    evaluate.main([*argv, "--policies", "elm", "random"])
    before, summary = _rows(tmp_path / "episodes.csv"), _rows(tmp_path / "evaluation.csv")
    path = tmp_path / "episodes.csv"
    lines = path.read_text().splitlines(keepends=True)
    stale = [line.replace(",True,", ",False,", 1) if line.startswith("elm,") else line for line in lines]
    path.write_text("".join(stale))  # the expert's rows as an earlier planner left them
    assert _rows(path) != before
    evaluate.main([*argv, "--policies", "elm", "--rescore"])
    assert _rows(path) == before  # the same rows in the same order, the expert's scored anew
    assert _rows(tmp_path / "evaluation.csv") == summary  # written from every policy's rows
    for flags, message in ((["--rescore", "--resume"], "exclude each other"), (["--rescore"], "holds no episodes")):
        with pytest.raises(SystemExit):
            evaluate.main(
                ["--suite", "tiny", "--n-links", "6", "--out", str(tmp_path / "new"), "--policies", "elm", *flags]
            )
        assert message in capsys.readouterr().err
