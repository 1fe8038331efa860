"""Training through the real CLI (rl-zoo3) on tiny budgets, and what it leaves behind."""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hrm_gym  # noqa: F401

pytest.importorskip("rl_zoo3")

from agents import train  # noqa: E402
from baselines import evaluate  # noqa: E402

CASES = [
    ("ppo", "HRMAvoid-v0"),
    ("sac", "HRMAvoid-v0"),
    ("td3", "HRMAvoid-v0"),
    ("tqc", "HRMAvoid-v0"),
    ("sac", "HRMAvoidGoal-v0"),
]


def _train(tmp_path: Path, algo: str, env_id: str, steps: int = 300) -> Path:
    argv = ["--algo", algo, "--env", env_id, "-n", str(steps), "-f", str(tmp_path), "--seed", "0"]
    argv += [
        "--eval-freq",
        str(steps),
        "--eval-episodes",
        "1",
        "-params",
        "learning_starts:160",
    ]  # HER samples only after one whole episode
    if algo == "ppo":
        argv[-1] = "n_steps:32"
    train.main(argv)
    return tmp_path / algo / f"{env_id}_1"


@pytest.mark.parametrize(("algo", "env_id"), CASES)
def test_each_algorithm_trains_through_the_cli_into_a_zoo_run_folder(tmp_path, algo: str, env_id: str) -> None:
    run = _train(tmp_path, algo, env_id)
    for name in (f"{env_id}.zip", "evaluations.npz", f"{env_id}/config.yml", f"{env_id}/args.yml"):
        assert (run / name).is_file(), name
    evaluations = np.load(run / "evaluations.npz")
    assert "successes" in evaluations.files  # the eval callback saw info["is_success"]

    from baselines.evaluate import SB3Policy

    policy = SB3Policy(run, algo)
    env = gym.make(env_id, n_links=6)
    obs, _ = env.reset(seed=0)
    again = SB3Policy(run, algo)
    for _ in range(5):
        a, _ = policy.predict(obs)
        b, _ = again.predict(obs)
        np.testing.assert_array_equal(a, b)
        obs, *_ = env.step(a)


def test_defaults_are_filled_in_and_flags_win() -> None:
    args = train.zoo_arguments(["--algo", "sac", "-f", "elsewhere"])
    assert args[args.index("--env") + 1] == "HRMAvoid-v0"
    assert args[args.index("--gym-packages") + 1] == "hrm_gym"
    assert args[args.index("-conf") + 1].endswith("sac.yml")
    assert args.count("-f") == 1 and args[args.index("-f") + 1] == "elsewhere"
    with pytest.raises(ValueError, match="hyperparameters"):
        train.zoo_arguments(["--algo", "ars"])


def test_rl_zoo3_enjoy_runs_a_trained_agent(tmp_path) -> None:
    _train(tmp_path, "ppo", "HRMAvoid-v0", steps=64)
    cmd = [sys.executable, "-m", "rl_zoo3.enjoy", "--algo", "ppo", "--env", "HRMAvoid-v0", "-f", str(tmp_path)]
    cmd += ["--exp-id", "1", "--no-render", "-n", "20", "--gym-packages", "hrm_gym", "--device", "cpu"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


def test_every_shipped_agent_loads_and_is_scored_on_suite_episodes(tmp_path) -> None:
    from agents import shipped_agents
    from baselines import evaluate

    agents = shipped_agents()
    assert agents, "agents/trained ships no agent"
    for algo, path in agents:
        rows = evaluate.main(["--suite", "tiny", "--policies", "--model", f"{algo}:{path}", "--n-links", "6", "12"]
                             + ["--out", str(tmp_path / path.name)])  # fmt: skip
        # The tiny suite has 3 random and 4 fixed scenes for 6 links, 1 and 4 for 12; a model fits one arm.
        assert sum(r["episodes"] for r in rows) in (3 + 4, 1 + 4) and all(r["errors"] == 0 for r in rows)


def test_a_two_trial_sweep_on_a_local_ray_writes_both_run_folders(tmp_path) -> None:
    pytest.importorskip("ray")
    import ray

    from agents import sweep

    argv = ["--algo", "ppo", "--grid", "seed=0,1", "n_steps=32", "-n", "256", "--out", str(tmp_path)]
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        first = sweep.main(argv)
        again = sweep.main(argv)  # into the same folder: the zoo makes HRMAvoid-v0_2 in each trial's
    finally:
        ray.shutdown()
    assert sorted(r["seed"] for r in first) == [0, 1]
    for row in first:
        run = Path(row["run"])
        assert (run / "HRMAvoid-v0.zip").is_file() and (run / "evaluations.npz").is_file()
    assert all(Path(r["run"]).name == "HRMAvoid-v0_2" for r in again)
    with open(tmp_path / "sweep.csv", newline="") as f:
        assert sorted(r["run"] for r in csv.DictReader(f)) == sorted(r["run"] for r in again)
    assert (tmp_path / "best" / "HRMAvoid-v0.zip").is_file()


def test_grid_arguments_are_checked() -> None:
    from agents import sweep

    assert sweep.parse_grid(["seed=0,1", "learning_rate=3e-4"]) == {"seed": [0, 1], "learning_rate": [3e-4]}
    for bad in (["seed"], ["n_links=7"]):
        with pytest.raises(ValueError, match="grid"):
            sweep.parse_grid(bad)


def test_the_success_threshold_schedule_reaches_every_training_env() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from agents.callbacks import SuccessThresholdSchedule

    venv = make_vec_env("HRMAvoid-v0", n_envs=2, seed=0)
    schedule = SuccessThresholdSchedule(start=0.1, end=0.02, steps=128)
    PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, device="cpu").learn(192, callback=schedule)
    assert schedule.threshold(0) == 0.1 and schedule.threshold(10**6) == 0.02
    assert venv.get_attr("success_threshold") == [0.02, 0.02]
    with pytest.raises(ValueError, match="start"):
        SuccessThresholdSchedule(start=0.0)


def test_the_zoo_trains_behind_the_shield_from_its_hyperparameters(tmp_path) -> None:
    wrapper = "env_wrapper:[{'baselines.shield.ShieldWrapper': {'w_intervention': 1.0}}]"
    argv = ["--algo", "ppo", "-n", "64", "-f", str(tmp_path), "--seed", "0", "--eval-freq", "64"]
    train.main([*argv, "--eval-episodes", "1", "-params", "n_steps:32", wrapper])
    config = (tmp_path / "ppo" / "HRMAvoid-v0_1" / "HRMAvoid-v0" / "config.yml").read_text()
    assert "baselines.shield.ShieldWrapper" in config
    from rl_zoo3.utils import get_wrapper_class

    wrap = get_wrapper_class({"env_wrapper": [{"baselines.shield.ShieldWrapper": {"w_intervention": 1.0}}]})
    assert wrap is not None
    env = wrap(gym.make("HRMAvoid-v0"))
    env.reset(seed=0)
    assert "shield" in env.step(np.zeros(6, dtype=np.float32))[-1]


def test_learning_curves_draw_each_recipe_as_the_mean_of_its_seeds(tmp_path) -> None:
    import json

    from agents import curves

    for name, successes in (("seed-1", [[0, 0], [1, 0]]), ("seed-2", [[1, 1], [1, 1], [1, 1]]), ("solo", [[0, 1]])):
        run = tmp_path / "trained" / "tqc" / name
        run.mkdir(parents=True)
        np.savez(run / "evaluations.npz", timesteps=10 * np.arange(1, len(successes) + 1), successes=successes)
    results = tmp_path / "results"
    (results / "seeds").mkdir(parents=True)
    (results / "agents").mkdir()
    seeds = [{"recipe": "R", "run": str(tmp_path / "trained" / "tqc" / s)} for s in ("seed-1", "seed-2")]
    (results / "seeds" / "runs.json").write_text(json.dumps(seeds))
    single = [{"label": "tqc:solo", "recipe": "S"}, {"label": "tqc:seed-1", "recipe": "R"}, {"label": "elm"}]
    (results / "agents" / "agents.json").write_text(json.dumps(single))
    arms = curves.recipe_runs(results, tmp_path / "trained")
    assert list(arms) == [6] and list(arms[6]) == ["R", "S"] and len(arms[6]["R"]) == 2
    both = [c for c in map(curves._curve, arms[6]["R"]) if c is not None]
    steps, mean, low, high = curves._mean_curve(both)
    assert steps.tolist() == [10, 20] and mean.tolist() == [0.5, 0.75]  # up to the shorter run
    assert low.tolist() == [0.0, 0.5] and high.tolist() == [1.0, 1.0]
    out = curves.plot_curves(tmp_path / "curves.png", results, tmp_path / "trained", min_seeds=1)
    assert out.stat().st_size > 1000
    student = tmp_path / "trained" / "student"
    student.mkdir()
    stages = [{"stage": "bc", "labels": 400, "success": 0.5}, {"stage": "dagger-1", "labels": 1000, "success": 0.75}]
    (student / "report.json").write_text(json.dumps({"args": {"mirror": "True"}, "stages": stages}))
    steps, success = curves._curve(student)
    assert steps.tolist() == [200, 500] and success.tolist() == [0.5, 0.75]  # each label mirrored: half are steps
    assert curves._curve(tmp_path / "trained" / "nothing") is None


def test_a_fine_tuning_counts_the_steps_of_the_students_it_began_from(tmp_path) -> None:
    import json

    from agents import curves

    def student(name: str, init: str, steps: int, labels: int, tuned: bool) -> None:
        (tmp_path / name).mkdir()
        stages = [{"stage": "dagger-1", "labels": labels}]
        report = {"args": {"init": init, "mirror": "True"}, "init_steps": steps, "stages": stages}
        (tmp_path / name / "report.json").write_text(json.dumps(report))
        if tuned:
            np.savez(tmp_path / name / "evaluations.npz", timesteps=[100, 300], successes=[[1], [1]])

    student("imitated", "None", 0, 1000, tuned=False)  # 500 steps, each label mirrored
    student("tuned", "agents/trained/imitated/imitated.zip", 0, 10, tuned=True)
    student("continued", "agents/trained/tuned/tuned.zip", 300, 10, tuned=True)
    student("cloned-and-tuned", "None", 0, 60, tuned=True)
    steps = [curves.start_steps(tmp_path / n) for n in ("imitated", "tuned", "continued", "cloned-and-tuned")]
    assert steps == [0, 500, 800, 30]


def test_model_spec_names_what_does_not_fit() -> None:
    run = Path(__file__).resolve().parents[1] / "agents" / "trained" / "tqc" / "tqc-curriculum-0"
    with pytest.raises(ValueError, match="n_links must be one of"):
        evaluate.model_spec(f"tqc:{run}", 7)
    with pytest.raises(ValueError, match="ALGO:PATH"):
        evaluate.model_spec(str(run), 6)
    spec = evaluate.model_spec(f"tqc:{run}", 6)
    assert spec.observe == ("observe_approach",) and spec.algo == "tqc"


def test_the_time_out_table_counts_every_episode() -> None:
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "time_outs.py"
    module_spec = importlib.util.spec_from_file_location("time_outs", path)
    assert module_spec is not None and module_spec.loader is not None
    time_outs = importlib.util.module_from_spec(module_spec)
    sys.modules["time_outs"] = time_outs  # its dataclass looks its module up there
    module_spec.loader.exec_module(time_outs)
    episodes = [evaluate.Episode("random", seed, 6) for seed in range(3)]
    outcomes = time_outs.run(evaluate.PolicySpec("fabrik"), episodes)
    assert [o.kind in time_outs.OUTCOMES for o in outcomes] == [True] * 3
    rows = time_outs.table(outcomes)
    assert sum(r["episodes"] for r in rows) == 3
    assert all(0 <= r["end at a joint limit"] <= r["episodes"] for r in rows)


def test_shared_contacts_counts_each_bare_run_on_one_arm(capsys) -> None:
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "shared_contacts.py"
    module_spec = importlib.util.spec_from_file_location("shared_contacts", path)
    assert module_spec is not None and module_spec.loader is not None
    shared = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(shared)

    def row(policy: str, seed: int, n_links: int, collision: bool, steps: int = 9) -> dict[str, str]:
        return {"policy": policy, "scenario": "random", "seed": str(seed), "n_links": str(n_links),
                "collision": str(collision), "steps": str(steps)}  # fmt: skip

    rows = [
        row("ppo:a", 1, 6, True, 4), row("ppo:a", 2, 6, False), row("ppo:b", 1, 6, True, 6),
        row("ppo:b+shield", 2, 6, True), row("ppo:a", 2, 12, True), row("elm", 1, 6, False), row("tqc:c", 2, 6, True),
    ]  # fmt: skip
    assert shared.contacts_by_run(rows, "ppo:", "random", 6) == {"ppo:a": {"1": 4}, "ppo:b": {"1": 6}}
    assert shared.contacts_by_run(rows, "ppo:", "random", 12) == {"ppo:a": {"2": 9}}
    shared.main(["--match", "approach"])
    assert "scenes touched by every run" in capsys.readouterr().out
    with pytest.raises(ValueError, match="--match"):
        shared.main(["--match", "no-such-run"])


def test_the_lean_her_buffer_keeps_what_compute_reward_reads_and_copies_it_for_free() -> None:
    import copy

    import yaml

    from agents.her import LeanHerReplayBuffer, lean_info

    env = gym.make("HRMAvoidGoal-v0")
    env.reset(seed=3)
    infos = [env.step(env.action_space.sample())[-1] for _ in range(40)]
    lean = [lean_info(i) for i in infos]
    assert set(lean[0]) == {"TimeLimit.truncated", "previous_achieved_goal", "reward_control", "reward_collision"}
    assert copy.deepcopy(lean[0]) is lean[0]
    with pytest.raises(TypeError):
        lean[0]["reward_control"] = 0.0
    rng = np.random.default_rng(0)
    achieved, desired = rng.uniform(-1, 1, (40, 2)), rng.uniform(-1, 1, (40, 2))  # relabelled goals
    full = env.unwrapped.compute_reward(achieved, desired, np.array(infos, dtype=object))
    assert np.array_equal(env.unwrapped.compute_reward(achieved, desired, np.array(lean, dtype=object)), full)
    for algo in ("tqc", "sac", "td3"):
        entry = yaml.safe_load((Path(train.__file__).parent / "hyperparams" / f"{algo}.yml").read_text())
        assert eval(entry["HRMAvoidGoal-v0"]["replay_buffer_class"]) is LeanHerReplayBuffer  # as the zoo reads it


def test_the_yamls_env_kwargs_reach_the_evaluation_env_too() -> None:
    conf = str(Path(train.__file__).parent / "hyperparams" / "reach" / "tqc.yml")
    args = train.zoo_arguments(["--algo", "tqc", "--env", "HRMAvoidGoal-v0", "-conf", conf])
    evaluated = args[args.index("--eval-env-kwargs") + 1 :]
    assert "max_episode_steps:50" in evaluated and "n_obstacles:0" in evaluated and "reward_type:'sparse'" in evaluated
    given = train.zoo_arguments(["--algo", "tqc", "-conf", conf, "--env-kwargs", "n_obstacles:2"])
    assert "--eval-env-kwargs" not in given  # the zoo evaluates on the command line's env_kwargs


def test_the_reaching_config_trains_her_on_short_episodes_without_circles(tmp_path) -> None:
    conf = Path(train.__file__).parent / "hyperparams" / "reach" / "tqc.yml"
    argv = ["--algo", "tqc", "--env", "HRMAvoidGoal-v0", "-conf", str(conf), "-n", "160", "-f", str(tmp_path)]
    train.main([*argv, "--seed", "0", "--eval-freq", "160", "--eval-episodes", "1", "-params", "learning_starts:60"])
    run = tmp_path / "tqc" / "HRMAvoidGoal-v0_1"
    lengths = [int(row.split(",")[1]) for row in (run / "0.monitor.csv").read_text().splitlines()[2:]]
    assert lengths and set(lengths) <= {50} | set(range(1, 50))  # the time limit, or a contact
    assert np.load(run / "evaluations.npz")["ep_lengths"].max() <= 50
    config = (run / "HRMAvoidGoal-v0" / "config.yml").read_text()
    assert "n_obstacles" in config and "success_threshold" in config and "LeanHerReplayBuffer" in config
    assert "observe_command" in config  # where the lagging arm is going


def test_a_contrib_algorithm_without_sb3_contrib_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(evaluate, "_sb3_classes", lambda: {"ppo": object})
    with pytest.raises(ValueError, match=r"algo 'tqc' needs sb3-contrib"):
        evaluate.SB3Policy("agents/trained/tqc/tqc-curriculum-0", "tqc")
    with pytest.raises(ValueError, match=r"algo must be one of \['ppo'\], got 'sac'"):
        evaluate.SB3Policy("agents/trained/tqc/tqc-curriculum-0", "sac")
