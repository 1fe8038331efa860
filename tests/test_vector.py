"""The native vector env: Gymnasium's vector API, and every arm equal to a single env."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecMonitor

import hrm_gym  # noqa: F401
from agents.vecenv import ArmsVecEnv
from hrm_gym.env import HRMAvoidEnv
from hrm_gym.physics import ArmSim, time_bare_loop
from hrm_gym.vector import HRMAvoidGoalVectorEnv, HRMAvoidVectorEnv

CASES = [
    ("HRMAvoid-v0", {}),
    (
        "HRMAvoid-v0",
        {"control": "velocity", "observe_links": True, "observe_approach": True, "observe_clearance": True},
    ),
    ("HRMAvoid-v0", {"n_links": 12, "link_length": 0.05, "max_obstacles": 8}),
    ("HRMAvoid-v0", {"scenario": "paper-multi"}),
    ("HRMAvoid-v0", {"terminate_on_collision": False, "reward_type": "sparse"}),
    ("HRMAvoidGoal-v0", {}),
    ("HRMAvoid-v0", {"terminate_on_collision": False, "num_threads": 2}),
    ("HRMAvoid-v0", {"n_links": 12, "link_length": 0.05, "num_threads": 3}),
]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return bool(np.array_equal(np.asarray(a), np.asarray(b)))


@pytest.mark.parametrize(("env_id", "kwargs"), CASES)
def test_every_arm_steps_as_a_single_env_of_the_same_seed(env_id: str, kwargs: dict) -> None:
    """Observations, rewards, ends and infos equal SyncVectorEnv's over single envs, resets included.

    With ``num_threads`` the arms' physics runs on that many threads at once.
    """
    native = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    kwargs = {k: v for k, v in kwargs.items() if k != "num_threads"}
    single = gym.make_vec(env_id, num_envs=3, vectorization_mode="sync", **kwargs)
    assert _same(native.reset(seed=11), single.reset(seed=11))
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(330):
        actions = rng.uniform(-1.3, 1.3, native.action_space.shape)  # some beyond [-1, 1]: clipped alike
        got, want = native.step(actions), single.step(actions)
        for mine, theirs in zip(got[:4], want[:4]):
            assert _same(mine, theirs)
        for key, value in want[4].items():
            if key.lstrip("_") != "TimeLimit.truncated":  # rl_zoo3, once imported, patches TimeLimit to add it
                assert _same(got[4][key], value), key
        ends += int(np.sum(want[2] | want[3]))
        if rng.random() < 0.1:  # the arms' envs, read between steps, hold what the single envs do
            for arm, twin in zip(native.unwrapped.envs, single.unwrapped.envs):
                twin = twin.unwrapped
                assert np.array_equal(arm.joint_angles, twin.joint_angles)
                assert np.array_equal(arm.end_effector, twin.end_effector)
                assert (arm._t, arm._contacts, arm._clearance, arm._distance) == (
                    twin._t,
                    twin._contacts,
                    twin._clearance,
                    twin._distance,
                )
                assert np.array_equal(arm._obs, twin._obs)
    assert ends >= 6  # every arm was truncated at least twice, so autoresets were compared too


def test_a_reset_mask_resets_those_arms_with_their_seeds_and_leaves_the_others() -> None:
    envs = gym.make_vec("HRMAvoid-v0", num_envs=3)
    envs.reset(seed=3)
    for _ in range(4):
        before, *_ = envs.step(np.full((3, 6), 0.5))
    obs, info = envs.reset(seed=[None, 99, None], options={"reset_mask": np.array([False, True, False])})
    want, _ = gym.make("HRMAvoid-v0").reset(seed=99)
    np.testing.assert_array_equal(obs[1], want)
    np.testing.assert_array_equal(obs[[0, 2]], before[[0, 2]])
    assert info["_is_success"].tolist() == [False, True, False]
    after, *_ = envs.step(np.zeros((3, 6)))
    assert envs.unwrapped._elapsed.tolist() == [5, 1, 5]  # arm 1 stepped from its new start, the others on
    for mask, match in ((np.array([1, 0, 0]), "bool"), (np.zeros(3, dtype=bool), "at least one"), ([True] * 3, "bool")):
        with pytest.raises(ValueError, match=match):
            envs.reset(options={"reset_mask": mask})


def test_the_vector_api_of_gymnasium() -> None:
    envs = gym.make_vec("HRMAvoid-v0", num_envs=4)  # the vector entry point is the default
    assert isinstance(envs.unwrapped, HRMAvoidVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    single = gym.make("HRMAvoid-v0")
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    obs, info = envs.reset(seed=0)
    assert obs.shape == (4, 50) and obs.dtype == np.float32 and envs.observation_space.contains(obs)
    assert info["_is_success"].all() and info["is_success"].dtype == bool
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert reward.shape == terminated.shape == truncated.shape == (4,)
    assert set(info) >= {"is_success", "_is_success", "clearance", "reward_collision", "contacts"}
    goal = gym.make_vec("HRMAvoidGoal-v0", num_envs=2)
    assert isinstance(goal.unwrapped, HRMAvoidGoalVectorEnv)
    obs, _ = goal.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"} and obs["achieved_goal"].shape == (2, 2)


def test_time_limit_and_crash_charge_follow_max_episode_steps() -> None:
    envs = gym.make_vec("HRMAvoid-v0", num_envs=2, max_episode_steps=5, n_obstacles=0)
    envs.reset(seed=0)
    for t in range(1, 6):
        _, _, terminated, truncated, _ = envs.step(np.zeros((2, 6)))
        assert truncated.all() == (t == 5) and not terminated.any()
    assert all(env.episode_limit == 5 for env in envs.unwrapped.envs)
    _, reward, terminated, truncated, info = envs.step(np.zeros((2, 6)))  # next-step autoreset
    assert not (terminated | truncated).any() and (reward == 0.0).all()


def test_same_step_autoreset_keeps_the_last_observation() -> None:
    envs = HRMAvoidVectorEnv(2, max_episode_steps=3, autoreset_mode="SameStep", n_obstacles=0)
    twin = HRMAvoidVectorEnv(2, max_episode_steps=3, n_obstacles=0)
    envs.reset(seed=4)
    twin.reset(seed=4)
    for _ in range(3):
        obs, _, _, truncated, info = envs.step(np.full((2, 6), 0.5))
        last, *_ = twin.step(np.full((2, 6), 0.5))
    assert truncated.all() and info["_final_obs"].all()
    assert np.array_equal(np.stack(info["final_obs"]), last)
    assert not np.array_equal(obs, last)  # already the next episode's first observation


def test_goal_vector_rewards_equal_compute_reward() -> None:
    envs = HRMAvoidGoalVectorEnv(3)
    envs.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(20):
        obs, reward, _, _, info = envs.step(rng.uniform(-1, 1, (3, 6)))
        again = envs.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        assert np.allclose(again, reward, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 0}, "num_envs"),
        ({"num_threads": 0}, "num_threads"),
        ({"autoreset_mode": "Sometimes"}, "autoreset_mode"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"render_mode": "human"}, "render_mode"),
        ({"n_links": 1}, "n_links"),
    ],
)
def test_bad_vector_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        HRMAvoidVectorEnv(**{"num_envs": 2, **kwargs})


def test_bad_actions_and_seeds_lose_nothing() -> None:
    envs = HRMAvoidVectorEnv(2)
    obs, _ = envs.reset(seed=0)
    for actions, match in ((np.zeros((3, 6)), "shape"), (np.full((2, 6), np.nan), "finite"), ("left", "numeric")):
        with pytest.raises(ValueError, match=match):
            envs.step(actions)
    with pytest.raises(ValueError, match="seed"):
        envs.reset(seed=[1, 2, 3])
    after, *_ = envs.step(np.zeros((2, 6)))  # the refused calls changed nothing
    twin = HRMAvoidVectorEnv(2)
    twin.reset(seed=0)
    assert np.array_equal(after, twin.step(np.zeros((2, 6)))[0])


@pytest.mark.parametrize("env_id", ["HRMAvoid-v0", "HRMAvoidGoal-v0"])
def test_the_sb3_adapter_equals_a_dummy_vec_env(env_id: str) -> None:
    """ArmsVecEnv gives SB3 what make_vec_env's DummyVecEnv of the same seed gives, terminal observations too."""
    mine, theirs = VecMonitor(ArmsVecEnv(env_id, 3, seed=5)), make_vec_env(env_id, n_envs=3, seed=5)
    assert _same(mine.reset(), theirs.reset())
    rng = np.random.default_rng(2)
    dones = 0
    for _ in range(320):
        actions = rng.uniform(-1, 1, (3, 6)).astype(np.float32)
        got, want = mine.step(actions), theirs.step(actions)
        for a, b in zip(got[:3], want[:3]):
            assert _same(a, b)
        for a, b in zip(got[3], want[3]):
            episode_a, episode_b = a.pop("episode", {}), b.pop("episode", {})  # Monitor's and VecMonitor's
            assert set(a) == set(b) and all(_same(a[k], b[k]) for k in b)
            assert episode_a.get("l") == episode_b.get("l")  # and the return, which Monitor rounds
            assert float(episode_a.get("r", 0.0)) == pytest.approx(float(episode_b.get("r", 0.0)), abs=1e-5)
        dones += int(want[2].sum())
    assert dones >= 6
    assert mine.get_attr("spec_arm")[0] == theirs.get_attr("spec_arm")[0]
    mine.env_method("set_success_threshold", 0.05)
    assert all(env.success_threshold == 0.05 for env in mine.venv.envs)


def test_the_bare_loop_moves_the_arm() -> None:
    env = HRMAvoidEnv(n_obstacles=0)
    env.reset(seed=0)
    scene = env.scene
    assert scene is not None
    sim = ArmSim(env.spec_arm, scene.obstacles, scene.q0, env.physics)
    seconds = time_bare_loop(sim, np.full((5, 6), 0.5))
    assert seconds > 0.0 and not np.allclose(sim.joint_angles(), scene.q0)


def test_a_pickled_vector_env_steps_on_as_the_original_and_apart_from_it() -> None:
    import pickle

    envs = gym.make_vec("HRMAvoid-v0", num_envs=3).unwrapped
    envs.reset(seed=0)
    for _ in range(5):
        envs.step(np.full((3, 6), 0.3))
    copy = pickle.loads(pickle.dumps(envs))
    for _ in range(4):
        mine, theirs = envs.step(np.full((3, 6), -0.2)), copy.step(np.full((3, 6), -0.2))
        assert _same(mine[:4], theirs[:4])
    held = [env.joint_angles for env in envs.envs]
    for _ in range(3):
        copy.step(np.full((3, 6), 0.5))
    assert all(np.array_equal(env.joint_angles, q) for env, q in zip(envs.envs, held))
