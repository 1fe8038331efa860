"""The safety shield: actions that would touch are changed, the others are sent as they are."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hrm_gym  # noqa: F401
from baselines import evaluate
from baselines.collision import CollisionChecker
from baselines.peers import FabrikPolicy
from baselines.shield import SafetyShield, ShieldedPolicy, ShieldWrapper
from hrm_gym.spec import ArmSpec

#: A circle right beside the second link of the straight start posture.
WALL = np.array([[0.25, 0.05, 0.02]])
STRAIGHT = np.zeros(6)


class Constant:
    """A policy that sends one action whatever it sees (here: every joint turns left)."""

    def __init__(self, action: np.ndarray) -> None:
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(obs)
        return (np.tile(self.action, (len(obs), 1)) if obs.ndim == 2 else self.action.copy()), state


def _rollout(policy, env: gym.Env, steps: int = 60) -> tuple[bool, bool]:
    """Whether any step touched, and whether every action stayed in [-1, 1]."""
    obs, _ = env.reset(seed=0, options={"obstacles": WALL, "q0": STRAIGHT, "target": np.array([0.0, 0.55])})
    touched, bounded = False, True
    for _ in range(steps):
        action, _ = policy.predict(obs, deterministic=True)
        bounded &= bool(np.all(np.abs(action) <= 1.0))
        obs, _, terminated, truncated, info = env.step(action)
        touched |= bool(info["collision"])
        if terminated or truncated:
            break
    return touched, bounded


@pytest.mark.parametrize("control", ["position", "velocity"])
def test_a_policy_that_drives_into_a_circle_is_held_off_it(control: str) -> None:
    env = gym.make("HRMAvoid-v0", control=control)
    left = np.full(6, 0.6)
    assert _rollout(Constant(left), env)[0], "the unshielded policy must touch, or the test shows nothing"
    shielded = ShieldedPolicy(Constant(left), env)
    touched, bounded = _rollout(shielded, env)
    assert not touched and bounded
    assert 0 < shielded.interventions <= shielded.decisions


@pytest.mark.parametrize("n_links", [6, 12])
def test_random_constant_actions_never_touch_in_position_control(n_links: int) -> None:
    env = gym.make("HRMAvoid-v0", **evaluate.ARMS[n_links])
    rng = np.random.default_rng(1)
    raw = shielded = 0
    for seed in range(12):
        action = rng.uniform(-1.0, 1.0, n_links)
        for shield in (False, True):
            policy = ShieldedPolicy(Constant(action), env) if shield else Constant(action)
            obs, _ = env.reset(seed=seed)
            touched = done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
                touched |= bool(info["collision"])
                done = terminated or truncated
            raw += int(touched and not shield)
            shielded += int(touched and shield)
    assert raw >= 3, "the unshielded actions must touch, or the test shows nothing"
    assert shielded == 0


def test_a_free_action_is_sent_unchanged_and_the_filter_is_a_function_of_the_observation() -> None:
    env = gym.make("HRMAvoid-v0")
    obs, _ = env.reset(seed=3, options={"obstacles": np.array([[-0.4, -0.4, 0.05]]), "q0": STRAIGHT})
    shield = SafetyShield(env)
    action = np.array([0.5, -0.2, 0.1, 0.0, 0.3, -0.4], dtype=np.float32)
    safe, changed = shield.filter(obs, action)
    assert not changed and np.array_equal(safe, action)
    obs, _ = env.reset(options={"obstacles": WALL, "q0": STRAIGHT})
    first, changed = shield.filter(obs, np.ones(6))
    again, _ = SafetyShield(env).filter(obs, np.ones(6))
    assert changed and np.array_equal(first, again)


def test_a_shielded_batch_matches_one_observation_at_a_time() -> None:
    env = gym.make("HRMAvoid-v0")
    obs_a, _ = env.reset(options={"obstacles": WALL, "q0": STRAIGHT})
    obs_b, _ = env.reset(seed=5)
    policy = ShieldedPolicy(Constant(np.full(6, 0.8)), env)
    batch, _ = policy.predict(np.stack([obs_a, obs_b]))
    assert np.array_equal(batch[0], policy.predict(obs_a)[0])
    assert np.array_equal(batch[1], policy.predict(obs_b)[0])


def test_the_wrapper_filters_reports_and_charges_the_change() -> None:
    base = gym.make("HRMAvoid-v0")
    env = ShieldWrapper(base, w_intervention=2.0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6))
    env.reset(seed=0, options={"obstacles": WALL, "q0": STRAIGHT, "target": np.array([0.0, 0.55])})
    charged = False
    for _ in range(40):
        _, reward, terminated, truncated, info = env.step(np.full(6, 0.6))
        assert not info["collision"]
        if info["shield"]:
            charged = True
            assert info["shield_change"] > 0
            plain = sum(v for k, v in info.items() if k.startswith("reward_"))
            assert reward == pytest.approx(plain - 2.0 * info["shield_change"])
        if terminated or truncated:
            break
    assert charged


@pytest.mark.parametrize(
    ("kwargs", "action", "match"),
    [
        ({"w_intervention": -1.0}, None, "w_intervention"),
        ({"margin": float("nan")}, None, "margin"),
        ({"self_margin": 0.0}, None, "self_margin"),
        ({}, np.zeros(5), "action"),
        ({}, np.array([0, 0, 0, np.nan, 0, 0]), "action"),
        ({}, "left", "action"),
    ],
)
def test_bad_settings_and_actions_name_what_is_wrong(kwargs, action, match) -> None:
    with pytest.raises(ValueError, match=match):
        env = ShieldWrapper(gym.make("HRMAvoid-v0"), **kwargs)
        env.reset(seed=0)
        env.step(action)


def test_slack_is_positive_exactly_on_free_postures() -> None:
    spec = ArmSpec()
    checker = CollisionChecker(spec, WALL, margin=0.01)
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.4, 1.4, size=(400, 6))
    free, _ = checker.postures_free(q)
    slack = checker.slack(q)
    assert free.any() and (~free).any()
    assert np.array_equal(slack >= 0, free)


def test_the_suite_scores_shielded_twins(tmp_path) -> None:
    rows = evaluate.main(
        ["--suite", "tiny", "--policies", "fabrik", "--n-links", "6", "--shield", "--out", str(tmp_path)]
    )
    plain = [r for r in rows if r["policy"] == "fabrik"]
    shielded = [r for r in rows if r["policy"] == "fabrik+shield"]
    assert len(plain) == len(shielded) == 5
    assert sum(r["collision_rate"] for r in plain) > 0, "fabrik touches on the tiny suite, or the test shows nothing"
    assert all(r["collision_rate"] == 0 for r in shielded)
    assert all(np.isnan(r["shield_share"]) for r in plain)
    assert all(0.0 <= r["shield_share"] <= 1.0 for r in shielded)


def test_a_shielded_planner_keeps_its_records() -> None:
    env = gym.make("HRMAvoid-v0")
    shielded = ShieldedPolicy(FabrikPolicy(env), env)
    assert shielded.decision_times == [] and shielded.planning_times == []
    shielded.predict(env.reset(seed=0)[0])
    assert shielded.policy.slots
    shielded.slots = []  # what the suite does between episodes
    assert shielded.policy.slots == []
    assert not hasattr(ShieldedPolicy(Constant(np.zeros(6)), env), "slots")


def test_the_suite_passes_its_shield_margin_on() -> None:
    spec = evaluate.PolicySpec("fabrik").shielded(0.008)
    assert spec.label == "fabrik+shield@8mm"
    policy = spec.build(gym.make("HRMAvoid-v0"))
    assert policy.shield.margin == 0.008
    assert evaluate.PolicySpec("fabrik").shielded().build(gym.make("HRMAvoid-v0")).shield.margin == pytest.approx(0.006)


@pytest.mark.parametrize(
    ("extra", "message"),
    [(["--shield-margin", "0.008"], "needs --shield"), (["--shield", "--shield-margin", "-1"], "must be a clearance")],
)
def test_the_suite_refuses_a_bad_shield_margin(tmp_path, capsys, extra: list[str], message: str) -> None:
    with pytest.raises(SystemExit):
        evaluate.main(["--suite", "tiny", "--policies", "fabrik", "--out", str(tmp_path), *extra])
    assert message in capsys.readouterr().err


def test_a_policy_that_answers_a_batch_with_one_action_is_named() -> None:
    class OneAction:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros(6, dtype=np.float32), state

    env = gym.make("HRMAvoid-v0")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"one action per observation, \(2, 6\)"):
        ShieldedPolicy(OneAction(), env).predict(np.stack([obs, obs]))
