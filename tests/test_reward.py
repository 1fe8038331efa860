"""The reward as a learning signal: no policy gains by contact; the terms add up; HER relabels consistently."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import hrm_gym  # noqa: F401
from baselines.expert import ELMExpert
from hrm_gym.env import EpisodeLimit
from hrm_gym.kinematics import joint_jacobians
from hrm_gym.reward import REWARD_TERMS, RewardConfig, collision_bound, reward_terms

IDS = ["HRMAvoid-v0", "HRMAvoidGoal-v0"]
REWARDS = ["dense", "sparse"]
#: Scenes in which both folding and ramming touch something (folding sweeps through the
#: target without contact in some others, e.g. seeds 2, 3 and 15).
SEEDS = [1, 5, 6]
GAMMA = 0.99

Policy = Callable[[Any, Any], np.ndarray]


def _hold(env: gym.Env, obs: Any) -> np.ndarray:
    return np.zeros(env.action_space.shape, dtype=np.float32)


def _fold(env: gym.Env, obs: Any) -> np.ndarray:
    """Every joint driven to the same side at full scale: the arm curls into itself."""
    return np.ones(env.action_space.shape, dtype=np.float32)


def _ram(env: gym.Env, obs: Any) -> np.ndarray:
    """Full-scale joint motion that drives the link point nearest a circle straight at its centre."""
    base = env.unwrapped
    spec, q = base.spec_arm, base.joint_angles
    pts = base.joint_points
    circles = base.obstacles
    gaps = np.hypot(*(pts[:, None, :] - circles[None, :, :2]).transpose(2, 0, 1)) - circles[None, :, 2]
    j, k = np.unravel_index(np.argmin(gaps), gaps.shape)
    jac = joint_jacobians(q, spec)[j]
    push = jac.T @ (circles[k, :2] - pts[j])
    return np.sign(push).astype(np.float32)


def _discounted_return(env: gym.Env, seed: int, policy: Policy | str) -> tuple[float, bool]:
    """The discounted return of one episode, and whether it touched anything."""
    obs, _ = env.reset(seed=seed)
    expert = ELMExpert(env) if policy == "expert" else None
    total, discount, done, touched = 0.0, 1.0, False, False
    while not done:
        if expert is not None:
            action, _ = expert.predict(obs)
        else:
            action = policy(env, obs)  # type: ignore[operator]
        obs, reward, terminated, truncated, info = env.step(action)
        total += discount * float(reward)
        discount *= GAMMA
        done = terminated or truncated
        touched |= bool(info["collision"])
    return total, touched


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("reward_type", REWARDS)
@pytest.mark.parametrize("seed", SEEDS)
def test_expert_beats_holding_still_beats_contact(env_id: str, reward_type: str, seed: int) -> None:
    kwargs: dict[str, Any] = {"reward_type": reward_type, "n_obstacles": 3}
    if env_id == "HRMAvoidGoal-v0":
        kwargs["terminate_on_success"] = True
    env = gym.make(env_id, **kwargs)
    expert, expert_touched = _discounted_return(env, seed, "expert")
    hold, _ = _discounted_return(env, seed, _hold)
    assert not expert_touched and expert > hold
    for policy in (_fold, _ram):
        ret, touched = _discounted_return(env, seed, policy)
        assert touched and ret < hold


@pytest.mark.parametrize("reward_type", REWARDS)
def test_crashing_never_beats_holding_still_when_contact_ends_the_episode(reward_type: str) -> None:
    env = gym.make("HRMAvoid-v0", reward_type=reward_type, n_obstacles=3, terminate_on_collision=True)
    for seed in SEEDS:
        hold, _ = _discounted_return(env, seed, _hold)
        for policy in (_fold, _ram):
            ret, touched = _discounted_return(env, seed, policy)
            assert hold > ret or not touched


def test_default_contact_cost_outweighs_what_contact_can_gain() -> None:
    assert RewardConfig().w_collision > collision_bound(RewardConfig(), hrm_gym.MAX_EPISODE_STEPS)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("reward_type", REWARDS)
@pytest.mark.parametrize("control", ["position", "velocity"])
def test_reward_is_the_sum_of_its_terms(env_id: str, reward_type: str, control: str) -> None:
    env = gym.make(env_id, reward_type=reward_type, control=control, n_obstacles=5)
    rng = np.random.default_rng(0)
    steps = contacts = 0
    for seed in range(10):
        obs, info = env.reset(seed=seed)
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
            assert reward == pytest.approx(sum(info[f"reward_{k}"] for k in REWARD_TERMS), abs=1e-12)
            if env_id == "HRMAvoidGoal-v0":
                assert reward == env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
            steps += 1
            contacts += info["collision"]
            done = terminated or truncated
    assert steps >= 300 and contacts > 0


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_one_step_of_floats_gives_the_terms_of_the_batched_formula(reward_type: str) -> None:
    # step() passes floats and takes a shortcut without arrays; it must be the same formula.
    config = RewardConfig(reward_type=reward_type)
    rng = np.random.default_rng(0)
    d0, d1 = rng.uniform(0.0, 0.06, 200), rng.uniform(0.0, 0.06, 200)  # both sides of the 2 cm threshold
    control, cost = rng.uniform(0.0, 1.0, 200), rng.choice([0.0, 25.0], 200)
    batch = reward_terms(config, 0.6, d0, d1, control, cost)
    for i in range(200):
        one = reward_terms(config, 0.6, float(d0[i]), float(d1[i]), float(control[i]), float(cost[i]))
        assert {k: float(v) for k, v in one.items()} == {k: float(batch[k][i]) for k in REWARD_TERMS}


def test_relabelled_goal_gives_the_reward_of_an_episode_with_that_goal() -> None:
    """HER's relabelling, checked against the real thing: the same motion with the other target."""
    q0 = np.r_[0.2, np.full(5, 0.1)]
    scene = {"obstacles": [[0.3, -0.25, 0.05]], "q0": q0}
    targets = ([0.35, 0.3], [0.45, 0.05])
    actions = np.random.default_rng(1).uniform(-1, 1, (60, 6)).astype(np.float32)
    actions[:, 1:] *= 0.3
    runs = []
    for target in targets:
        env = gym.make("HRMAvoidGoal-v0")
        env.reset(options={**scene, "target": target})
        runs.append([env.step(a) for a in actions])
    env = gym.make("HRMAvoidGoal-v0").unwrapped
    first, second = runs
    stored = [step[4] for step in first]
    achieved = np.stack([step[0]["achieved_goal"] for step in first])
    other_goal = np.stack([step[0]["desired_goal"] for step in second])
    relabelled = env.compute_reward(achieved, other_goal, stored)
    np.testing.assert_allclose(relabelled, [step[1] for step in second], rtol=0, atol=1e-6)
    assert len({round(float(r), 6) for r in relabelled}) > 10


def test_goal_env_does_not_end_on_success_by_default() -> None:
    env = gym.make("HRMAvoidGoal-v0")
    env.reset(options={"obstacles": [], "target": [0.6, 0.0], "q0": np.r_[0.1, np.zeros(5)]})
    rewards, ends = [], []
    for t in range(40):
        action = np.r_[-1.0 if t < 2 else 0.0, np.zeros(5)].astype(np.float32)  # servo target to 0
        _, reward, terminated, _, info = env.step(action)
        rewards.append(reward)
        ends.append(terminated)
    assert info["is_success"] and not any(ends)
    assert rewards[-1] == pytest.approx(0.0, abs=1e-3)  # at the goal: no step cost, no bonus again


def test_vector_env_info_dicts_work_in_compute_reward() -> None:
    envs = gym.make_vec("HRMAvoidGoal-v0", num_envs=2, vectorization_mode="sync")
    envs.reset(seed=0)
    obs, reward, _, _, info = envs.step(envs.action_space.sample())
    base = envs.envs[0].unwrapped
    np.testing.assert_array_equal(base.compute_reward(obs["achieved_goal"], obs["desired_goal"], info), reward)
    envs.close()


def test_success_threshold_can_follow_a_curriculum() -> None:
    env = gym.make("HRMAvoid-v0")
    # The straight arm sweeps past the target 3.7 cm away: reached at 0.2 m, not at 0.02 m.
    scene = {"obstacles": [], "target": [0.55, 0.12], "q0": np.r_[0.8, np.zeros(5)]}
    turn = np.r_[-1.0, np.zeros(5)].astype(np.float32)
    for threshold, reached in ((0.02, False), (0.2, True)):
        env.unwrapped.set_success_threshold(threshold)
        env.reset(options=scene)
        for _ in range(20):
            _, _, terminated, _, info = env.step(turn)
            if terminated:
                break
        assert terminated == reached
        assert info["is_success"] == reached and info["reward_success"] == 5.0 * reached
    with pytest.raises(ValueError, match="success_threshold"):
        env.unwrapped.set_success_threshold(-1.0)


@pytest.mark.parametrize("limit", [60, 150, 400])
def test_a_crash_is_charged_the_steps_its_episode_really_had_left(limit: int) -> None:
    """With any time limit, ending the episode by contact saves no step costs."""
    env = EpisodeLimit(gym.make("HRMAvoid-v0", n_obstacles=3, max_episode_steps=limit))
    config = RewardConfig()
    for seed in SEEDS:
        obs, _ = env.reset(seed=seed)
        for t in range(1, limit + 1):
            obs, _, terminated, truncated, info = env.step(_ram(env, obs))
            if info["collision"]:
                assert info["reward_collision"] == pytest.approx(-(config.w_collision + config.w_time * (limit - t)))
                return
            if terminated or truncated:
                break
    pytest.fail("no scene was rammed")
