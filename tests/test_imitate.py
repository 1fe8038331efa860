"""Learning from the expert: BC lowers the action error, DAgger labels the student's own states."""

from __future__ import annotations

import numpy as np
import pytest

from agents import imitate


@pytest.fixture(scope="module")
def env():
    return imitate.make_env(6)


@pytest.fixture(scope="module")
def demos(env):
    return imitate.collect_demonstrations(env, episodes=4)


@pytest.mark.parametrize("loss", ["nll", "mse"])
def test_behaviour_cloning_beats_an_untrained_policy(env, demos, loss: str) -> None:
    model = imitate.make_student(env, seed=0)
    before = imitate.action_error(model, demos)
    losses = imitate.behaviour_clone(model, demos, epochs=15, loss=loss)
    assert losses[-1] < losses[0]
    assert imitate.action_error(model, demos) < 0.5 * before


@pytest.mark.parametrize("label", ["fresh", "follow"])
def test_a_dagger_round_labels_the_states_the_student_visited(env, label: str) -> None:
    model = imitate.make_student(env, seed=0)
    rng = np.random.default_rng(0)
    data, count = imitate.dagger_round(model, env, episodes=1, beta=0.0, label=label, seed=123, rng=rng)
    assert count == len(data) > 0
    # Replaying the student alone from the same scene visits exactly the labelled states.
    obs, _ = env.reset(seed=123)
    for stored in data.obs[:20]:
        np.testing.assert_array_equal(obs, stored)
        action, _ = model.predict(obs, deterministic=True)
        obs, *_ = env.step(action)
    assert np.all(np.abs(data.actions) <= 1.0)


def test_the_cli_writes_an_sb3_zip_and_a_report(tmp_path) -> None:
    from stable_baselines3 import PPO

    out = tmp_path / "student"
    stages = imitate.main(["--episodes", "2", "--rounds", "1", "--round-episodes", "1", "--eval-episodes", "1"]
                          + ["--epochs", "1", "--out", str(out)])  # fmt: skip
    assert [s.stage for s in stages] == ["untrained", "bc", "dagger-1"]
    assert stages[-1].labels > stages[1].labels > 0
    PPO.load(out / "student.zip", device="cpu")
    assert (out / "report.json").is_file() and (out / "command.txt").is_file()


def test_init_starts_the_finetuning_from_a_saved_student(env, tmp_path) -> None:
    import json

    student = imitate.make_student(env, seed=0)
    student.num_timesteps = 12_345
    student.save(tmp_path / "start.zip")
    out = tmp_path / "continued"
    stages = imitate.main(["--init", str(tmp_path / "start.zip"), "--episodes", "1", "--rounds", "0"]
                          + ["--finetune", "2048", "--warmup", "0", "--eval-freq", "2048", "--eval-episodes", "1"]
                          + ["--out", str(out)])  # fmt: skip
    assert [s.stage for s in stages][0] == "init" and stages[-1].stage.startswith("ppo-")
    report = json.loads((out / "report.json").read_text())
    assert report["init_steps"] == 12_345
    with pytest.raises(SystemExit):
        imitate.main(["--init", str(tmp_path / "missing.zip"), "--out", str(out)])


def _params(module) -> list[np.ndarray]:
    return [p.detach().cpu().numpy().copy() for p in module.parameters()]


def test_finetuning_trains_the_critic_alone_during_warmup(env, tmp_path) -> None:
    student = imitate.make_student(env, seed=0)
    tuned = imitate.finetune(student, 6, steps=2048, warmup=2048, out=tmp_path, eval_freq=2048, eval_episodes=1)
    actor = (student.policy.mlp_extractor.policy_net, student.policy.action_net)
    tuned_actor = (tuned.policy.mlp_extractor.policy_net, tuned.policy.action_net)
    for a, b in zip(actor, tuned_actor):
        for x, y in zip(_params(a), _params(b)):
            np.testing.assert_array_equal(x, y)
    critic = zip(_params(student.policy.value_net), _params(tuned.policy.value_net))
    assert any(not np.array_equal(x, y) for x, y in critic)
    saved = np.load(tmp_path / "evaluations.npz")
    assert saved["timesteps"].size >= 1 and saved["successes"].shape[0] == saved["timesteps"].size


def test_finetuning_after_warmup_moves_the_actor_and_stops_at_its_wall_clock_bound(env, tmp_path) -> None:
    student = imitate.make_student(env, seed=0)
    tuned = imitate.finetune(student, 6, steps=4096, warmup=2048, out=tmp_path, eval_freq=10**6, eval_episodes=1)
    assert tuned.num_timesteps >= 4096
    assert any(
        not np.array_equal(x, y) for x, y in zip(_params(student.policy.action_net), _params(tuned.policy.action_net))
    )
    stopped = imitate.finetune(student, 6, steps=10**6, warmup=0, out=tmp_path, max_minutes=1e-4, eval_episodes=1)
    assert stopped.num_timesteps < 10**5


def test_finetuning_holds_the_action_std_it_is_given_while_the_mean_learns(env, tmp_path) -> None:
    student = imitate.make_student(env, seed=0)
    learned = imitate.finetune(student, 6, steps=2048, warmup=0, out=tmp_path, eval_freq=10**6, eval_episodes=1)
    held = imitate.finetune(
        student, 6, steps=2048, warmup=0, out=tmp_path, eval_freq=10**6, eval_episodes=1, action_std=0.1
    )
    np.testing.assert_allclose(np.exp(held.policy.log_std.detach().numpy()), 0.1, rtol=1e-6)
    assert not np.allclose(np.exp(learned.policy.log_std.detach().numpy()), 0.1)
    assert any(
        not np.array_equal(x, y) for x, y in zip(_params(student.policy.action_net), _params(held.policy.action_net))
    )
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="action_std"):
            imitate.finetune(student, 6, steps=64, warmup=0, out=tmp_path, eval_episodes=1, action_std=bad)


def test_finetuning_validates_bare_or_behind_the_shield_as_asked(env, tmp_path) -> None:
    from baselines.shield import ShieldWrapper

    kwargs = imitate.ARMS[6]
    for shield in (False, True):
        validation = imitate._validation_env(kwargs, shield)
        assert validation.env_is_wrapped(ShieldWrapper) == [shield]
        validation.close()
    student = imitate.make_student(env, seed=0)
    with pytest.raises(ValueError, match="validate"):
        imitate.finetune(student, 6, steps=64, warmup=0, out=tmp_path, eval_episodes=1, validate="shielded")


def test_offpolicy_fills_the_replay_buffer_with_the_experts_transitions(env) -> None:
    from agents import offpolicy

    model = offpolicy.make_agent("tqc", env, seed=0)
    count = offpolicy.add_expert_transitions(model, env, episodes=2)
    buffer = model.replay_buffer
    assert count == buffer.size() > 0
    # Each stored transition is the expert's action from the stored observation, and the
    # next observation is the one after it within an episode.
    obs, _ = env.reset(seed=imitate.TRAIN_SEED)
    np.testing.assert_array_equal(buffer.observations[0, 0], obs)
    np.testing.assert_array_equal(buffer.next_observations[0, 0], buffer.observations[1, 0])
    assert buffer.dones[:count, 0].sum() == 2  # both episodes end in the buffer


def test_offpolicy_cli_writes_an_agent_the_suite_scores(tmp_path) -> None:
    from sb3_contrib import TQC

    from agents import offpolicy, shipped_agents

    out = tmp_path / "tqc-demos"
    offpolicy.main(["--episodes", "1", "--steps", "1100", "--eval-freq", "1100", "--eval-episodes", "1"]
                   + ["--out", str(out)])  # fmt: skip
    TQC.load(out / "tqc-demos.zip", device="cpu")
    assert shipped_agents(tmp_path) == [("tqc", out / "tqc-demos.zip")]
    assert (out / "evaluations.npz").is_file() and (out / "command.txt").is_file()
    with pytest.raises(ValueError, match="algo"):
        offpolicy.make_agent("ppo", None, seed=0)


def test_dagger_stops_at_its_wall_clock_bound_and_keeps_what_it_made(tmp_path) -> None:
    import json

    out = tmp_path / "bounded"
    stages = imitate.main(["--episodes", "1", "--rounds", "50", "--round-episodes", "1", "--eval-episodes", "1"]
                          + ["--epochs", "1", "--dagger-minutes", "1e-6", "--out", str(out)])  # fmt: skip
    assert [s.stage for s in stages] == ["untrained", "bc"]
    report = json.loads((out / "report.json").read_text())
    assert [s["stage"] for s in report["stages"]] == ["untrained", "bc"]
    assert (out / "bounded.zip").is_file()
    with pytest.raises(SystemExit):
        imitate.main(["--dagger-minutes", "0", "--out", str(out)])


def test_success_selection_keeps_the_evaluation_of_the_highest_success_rate(env, tmp_path, monkeypatch) -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common import callbacks as sb3_callbacks
    from stable_baselines3.common.env_util import make_vec_env

    from agents.callbacks import SuccessEvalCallback

    # Scripted evaluations (success of two episodes, their returns): the best return comes
    # first, the best success rate second, a tie on success with a lower return third.
    script = iter([([1, 0], [10.0, 10.0]), ([1, 1], [2.0, 2.0]), ([1, 1], [1.0, 1.0])])

    def scripted(model, eval_env, n_eval_episodes, callback=None, **kwargs):
        successes, returns = next(script)
        for ok in successes:
            callback({"done": True, "info": {"is_success": bool(ok)}}, {})
        return returns, [5] * len(returns)

    monkeypatch.setattr(sb3_callbacks, "evaluate_policy", scripted)
    saved: list[int] = []
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, device="cpu")
    monkeypatch.setattr(model, "save", lambda path: saved.append(model.num_timesteps))
    eval_env = make_vec_env("HRMAvoid-v0", n_envs=1, seed=imitate.VALIDATION_SEED)
    callback = SuccessEvalCallback(eval_env, eval_freq=64, log_path=str(tmp_path), best_model_save_path=str(tmp_path))
    model.learn(192, callback=callback)
    assert saved == [64, 128]  # the first, then the better success rate; not the tie with a lower return
    assert callback.best_score == (1.0, 2.0)


def test_the_cli_acts_through_the_shield_when_asked(tmp_path) -> None:
    out = tmp_path / "shielded"
    stages = imitate.main(["--episodes", "1", "--rounds", "1", "--round-episodes", "1", "--eval-episodes", "3"]
                          + ["--epochs", "1", "--shield", "--out", str(out)])  # fmt: skip
    assert all(s.contact == 0.0 for s in stages)
    bad_flags = (["--w-intervention", "1"], ["--w-intervention", "-1", "--shield"], ["--select", "luck"])
    for bad in (*bad_flags, ["--validate", "shield"], ["--validate", "both", "--shield"], ["--arms", "2", "--shield"]):
        with pytest.raises(SystemExit):
            imitate.main([*bad, "--out", str(out)])


def test_env_kwargs_reach_every_env_of_the_run(tmp_path) -> None:
    """--env-kwargs observe_links:True: the student is cloned and evaluated on the larger observation."""
    from stable_baselines3 import PPO

    out = tmp_path / "links"
    imitate.main(["--episodes", "1", "--rounds", "1", "--round-episodes", "1", "--eval-episodes", "1"]
                 + ["--epochs", "1", "--env-kwargs", "observe_links:True", "--out", str(out)])  # fmt: skip
    model = PPO.load(out / "links.zip", device="cpu")
    links = imitate.make_env(6, env_kwargs={"observe_links": True})
    assert model.observation_space == links.observation_space != imitate.make_env(6).observation_space
    with pytest.raises(ValueError, match="env_kwargs"):
        imitate.make_env(6, env_kwargs={"n_links": 12})


def test_mirror_doubles_the_labels_with_mirrored_states_and_negated_actions(env, tmp_path) -> None:
    data = imitate.collect_demonstrations(env, 1)
    both = data.with_mirror(env.unwrapped.layout)
    assert len(both) == 2 * len(data)
    np.testing.assert_array_equal(both.actions[len(data) :], -data.actions)
    np.testing.assert_array_equal(env.unwrapped.layout.mirror(both.obs[len(data) :]), data.obs)
    stages = imitate.main(["--episodes", "1", "--rounds", "1", "--round-episodes", "1", "--eval-episodes", "1"]
                          + ["--epochs", "1", "--mirror", "--out", str(tmp_path / "m")])  # fmt: skip
    assert stages[1].labels == 2 * len(data)


def test_finish_radius_changes_only_the_labels_near_the_target(tmp_path) -> None:
    env = imitate.make_env(6)
    plain = imitate.collect_demonstrations(env, 2)
    finish = imitate.collect_demonstrations(env, 2, expert={"finish_radius": 0.06})
    np.testing.assert_array_equal(plain.actions[:5], finish.actions[:5])  # the first steps are far from it
    n = min(len(plain), len(finish))
    assert len(plain) != len(finish) or not np.array_equal(plain.actions[:n], finish.actions[:n])
    for flag, bad in (("--finish-radius", "-0.01"), ("--finish-radius", "nan"), ("--expert-margin", "0")):
        with pytest.raises(SystemExit):
            imitate.main([flag, bad, "--out", str(tmp_path / "bad")])


def test_weights_pull_the_clone_towards_the_heavier_label(env) -> None:
    obs = np.repeat(imitate.collect_demonstrations(env, 1).obs[:1], 64, axis=0)
    actions = np.full((64, 6), -0.5, dtype=np.float32)
    actions[:32] = 0.5
    weights = np.ones(64, dtype=np.float32)
    weights[:32] = 9.0  # +0.5 weighs 9, -0.5 weighs 1: the weighted mean is +0.4
    means = []
    for data in (imitate.Dataset(obs, actions), imitate.Dataset(obs, actions, weights)):
        model = imitate.make_student(env, seed=0)
        imitate.behaviour_clone(model, data, epochs=200, loss="mse")
        means.append(float(model.predict(obs[:1], deterministic=True)[0].mean()))
    assert abs(means[0]) < 0.1 and 0.3 < means[1] < 0.5


def test_weights_survive_extend_and_mirror(env) -> None:
    base = imitate.Dataset(np.zeros((2, 3), np.float32), np.zeros((2, 6), np.float32))
    grown = base.extend(np.ones((1, 3), np.float32), np.ones((1, 6), np.float32), np.array([4.0], np.float32))
    np.testing.assert_array_equal(grown.weight_array(), [1.0, 1.0, 4.0])
    assert base.extend(base.obs, base.actions).weights is None
    layout = env.get_wrapper_attr("layout")
    demos = imitate.collect_demonstrations(env, 1)
    weighted = imitate.Dataset(demos.obs, demos.actions, np.arange(len(demos), dtype=np.float32))
    np.testing.assert_array_equal(weighted.with_mirror(layout).weight_array(), np.tile(weighted.weights, 2))


def test_intervention_weight_marks_the_steps_the_shield_would_change() -> None:
    from baselines.shield import SafetyShield

    class Sweep:
        """A student that turns every joint one way at full speed, into what is there."""

        def predict(self, obs, deterministic=True):
            return np.ones(6, dtype=np.float32), None

    env = imitate.make_env(6, env_kwargs={"n_obstacles": 5})
    model = Sweep()
    rng = np.random.default_rng(0)
    data, _ = imitate.dagger_round(model, env, 3, 0.0, "fresh", 123, rng, intervention_weight=4.0)
    shield = SafetyShield(env)
    changed = [shield.filter(o, model.predict(o, deterministic=True)[0])[1] for o in data.obs]
    np.testing.assert_array_equal(data.weights, np.where(changed, 5.0, 1.0))
    assert any(changed)
    plain, _ = imitate.dagger_round(model, env, 3, 0.0, "fresh", 123, np.random.default_rng(0))
    assert plain.weights is None and len(plain) == len(data)
    taught, _ = imitate.dagger_round(model, env, 3, 0.0, "fresh", 123, np.random.default_rng(0), shield_labels=True)
    safe = np.array([shield.filter(o, model.predict(o, deterministic=True)[0])[0] for o in data.obs])
    changed_rows = np.array(changed)
    np.testing.assert_array_equal(taught.actions[changed_rows], safe[changed_rows])
    np.testing.assert_array_equal(taught.actions[~changed_rows], plain.actions[~changed_rows])
    assert taught.weights is None and not np.array_equal(taught.actions, plain.actions)


def test_a_round_revisits_the_scenes_the_student_failed_and_forgets_those_it_solved() -> None:
    class Still:
        """A student that never moves: it fails every scene whose target is not already reached."""

        def predict(self, obs, deterministic=True):
            return np.zeros(6, dtype=np.float32), None

    env = imitate.make_env(6, env_kwargs={"n_obstacles": 2})
    failed: set[int] = set()
    imitate.dagger_round(Still(), env, 3, 0.0, "fresh", 500, np.random.default_rng(0), failed=failed)
    assert failed == {500, 501, 502}
    rng = np.random.default_rng(0)
    scenes = imitate.revisited_scenes(failed, 0.5, 4, 600, rng)
    assert len(scenes) == 4 and set(scenes[:2]) <= failed and scenes[2:] == [600, 601]
    assert imitate.revisited_scenes(failed, 0.0, 4, 600, rng) == [600, 601, 602, 603]
    assert imitate.revisited_scenes(set(), 1.0, 2, 7, rng) == [7, 8]
    imitate.dagger_round(Still(), env, 0, 1.0, "fresh", 0, np.random.default_rng(0), scenes=[501], failed=failed)
    assert failed == {500, 502}  # the expert drove (beta 1) and solved it
    with pytest.raises(SystemExit):
        imitate.main(["--revisit", "1.5"])


def test_a_dagger_round_on_the_arms_of_a_vector_env_labels_what_one_episode_after_another_does() -> None:
    class Reflex:
        """A student whose action is a function of each observation alone, for one or a batch."""

        def predict(self, obs, deterministic=True):
            return np.tanh(3.0 * np.asarray(obs)[..., :6] - 0.5).astype(np.float32), None

    env = imitate.make_env(6, env_kwargs={"n_obstacles": 4})
    scenes = [123, 7, 124, 125, 9, 126]
    rounds = {}
    for arms in (1, 4):
        failed = {7, 8}
        data, count = imitate.dagger_round(
            Reflex(), env, 6, 0.0, "fresh", 0, np.random.default_rng(0), intervention_weight=2.0, scenes=scenes,
            failed=failed, arms=arms,
        )  # fmt: skip
        rounds[arms] = (data, count, failed)
    (one, n_one, failed_one), (four, n_four, failed_four) = rounds[1], rounds[4]
    assert n_one == n_four == len(one) > 6
    np.testing.assert_array_equal(four.obs, one.obs)
    np.testing.assert_array_equal(four.actions, one.actions)
    np.testing.assert_array_equal(four.weights, one.weights)
    assert failed_four == failed_one and 8 in failed_one
    assert (four.weights > 1.0).any()  # the shield's marks were compared too


def test_disagreement_weight_marks_the_labels_the_student_acted_against() -> None:
    class Reflex:
        def predict(self, obs, deterministic=True):
            return np.tanh(3.0 * np.asarray(obs)[..., :6] - 0.5).astype(np.float32), None

    env = imitate.make_env(6, env_kwargs={"n_obstacles": 4})
    for arms in (1, 3):
        data, _ = imitate.dagger_round(
            Reflex(), env, 3, 0.0, "fresh", 123, np.random.default_rng(0), arms=arms, disagreement_weight=3.0
        )
        against = np.sum(Reflex().predict(data.obs)[0] * data.actions, axis=1) < 0.0
        np.testing.assert_array_equal(data.weights, np.where(against, 4.0, 1.0))
        assert against.any() and not against.all()
