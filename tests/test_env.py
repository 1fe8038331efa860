"""HRMAvoid-v0 and HRMAvoidGoal-v0, tested as Gymnasium tests its own environments."""

from __future__ import annotations

import os
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import hrm_gym  # noqa: F401
from hrm_gym.geometry import clearance, self_clearance
from hrm_gym.kinematics import max_point_travel
from hrm_gym.scenarios import SCENARIOS

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
IDS = ["HRMAvoid-v0", "HRMAvoidGoal-v0"]
CONTROLS = ["position", "velocity"]


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("control", CONTROLS)
def test_checkers_pass_without_warnings(env_id: str, control: str) -> None:
    env = gym.make(env_id, control=control)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
        # SB3's checker reads compute_reward from the env itself, not through the wrappers.
        sb3_check_env(env.unwrapped)
    # SB3 names a goal env it has found; that notice is expected, nothing else is allowed.
    messages = [str(w.message) for w in caught if "GoalEnv" not in str(w.message)]
    assert messages == []
    env.close()


def _rollout(env: gym.Env, seed: int, steps: int) -> list:
    out = [env.reset(seed=seed)]
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps,) + env.action_space.shape).astype(np.float32)
    for a in actions:
        step = env.step(a)
        out.append(step)
        if step[2] or step[3]:
            out.append(env.reset())
    return out


def _assert_equal(a: object, b: object) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_equal(a[k], b[k])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _assert_equal(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b or (a != a and b != b)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("control", CONTROLS)
def test_determinism_200_steps(env_id: str, control: str) -> None:
    kwargs = {"control": control, "terminate_on_collision": False}
    _assert_equal(_rollout(gym.make(env_id, **kwargs), 7, 200), _rollout(gym.make(env_id, **kwargs), 7, 200))


@pytest.mark.parametrize("env_id", IDS)
def test_a_seed_gives_the_same_episode_whatever_came_before(env_id: str) -> None:
    # A reset starts its simulation afresh in place (the same space object is not kept), so history must not show.
    fresh = _rollout(gym.make(env_id), 9, 120)
    used = gym.make(env_id)
    _rollout(used, 4, 300)
    _assert_equal(_rollout(used, 9, 120), fresh)


def test_seeds_change_scene() -> None:
    env = gym.make("HRMAvoid-v0")
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    assert not np.array_equal(a, b)


def test_pickle_round_trip() -> None:
    env = gym.make("HRMAvoid-v0", terminate_on_collision=False)
    env.reset(seed=3)
    for _ in range(10):
        env.step(env.action_space.sample())
    clone = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(clone.unwrapped.joint_angles, env.unwrapped.joint_angles)
    np.testing.assert_array_equal(clone.unwrapped.obstacles, env.unwrapped.obstacles)
    a = np.full(6, 0.5, dtype=np.float32)
    o1, r1, *_ = env.step(a)
    o2, r2, *_ = clone.step(a)
    np.testing.assert_array_equal(o1, o2)
    assert r1 == r2
    _assert_equal(env.reset(seed=5), clone.reset(seed=5))


@pytest.mark.parametrize("env_id", IDS)
def test_render_rgb_array(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (480, 480, 3)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3
    env.close()


def test_render_human_headless() -> None:
    env = gym.make("HRMAvoid-v0", render_mode="human")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    renderer = env.unwrapped._renderer
    assert renderer is not None and renderer._window is not None  # a (dummy) window was drawn to
    assert len(renderer.trail) == 2  # one end-effector point per frame: reset and step
    env.close()
    assert env.unwrapped._renderer is None


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_every_scenario_resets_and_steps(scenario: str) -> None:
    env = gym.make("HRMAvoid-v0", scenario=scenario)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["clearance"] >= 0
    for _ in range(5):
        obs, reward, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and np.isfinite(reward)
    env.reset(options={"scenario": "narrow"})
    assert env.unwrapped.obstacles.shape == (2, 3)


def test_circle_track_target_moves() -> None:
    env = gym.make("HRMAvoid-v0", scenario="circle-track")
    env.reset(seed=0)
    first = env.unwrapped.target.copy()
    env.step(np.zeros(6, dtype=np.float32))
    assert not np.allclose(env.unwrapped.target, first)


def test_custom_scene_and_success() -> None:
    env = gym.make("HRMAvoid-v0")
    q0 = np.r_[0.3, np.zeros(5)]
    _, info = env.reset(options={"obstacles": [[0.3, 0.3, 0.05]], "target": [0.6, 0.0], "q0": q0})
    assert not info["is_success"]
    action = np.r_[-1.0, np.zeros(5)].astype(np.float32)
    bonuses = []
    for _ in range(40):
        _, _, terminated, _, info = env.step(action if env.unwrapped.joint_angles[0] > 0.05 else 0 * action)
        bonuses.append(info["reward_success"])
        if terminated:
            break
    assert terminated and info["is_success"]
    # Paid once, on the step that reaches the target.
    assert bonuses[-1] == 5.0 and sum(bonuses) == 5.0


def test_contact_costs_without_ending_the_episode_when_asked() -> None:
    env = gym.make("HRMAvoid-v0", control="velocity", terminate_on_collision=False)
    env.reset(options={"obstacles": [[0.35, 0.1, 0.05]], "target": [0.3, 0.3], "q0": np.zeros(6)})
    costs = []
    for _ in range(50):
        _, _, terminated, _, info = env.step(np.r_[1.0, np.zeros(5)].astype(np.float32))
        assert not terminated
        costs.append(info["reward_collision"])
        if info["collision"]:
            assert info["cost"] == 1.0 and info["reward_collision"] == -25.0
    assert costs.count(-25.0) >= 10, "the arm should press on the circle"


def test_contact_terminates_by_default_and_costs_the_steps_left() -> None:
    env = gym.make("HRMAvoid-v0", control="velocity")
    env.reset(options={"obstacles": [[0.35, 0.1, 0.05]], "target": [0.3, 0.3], "q0": np.zeros(6)})
    steps = 0
    while steps < 50:
        _, _, terminated, _, info = env.step(np.r_[1.0, np.zeros(5)].astype(np.float32))
        steps += 1
        if terminated:
            break
    assert terminated and info["collision"]
    assert info["reward_collision"] == pytest.approx(-25.0 - 0.01 * (150 - steps))


def test_goal_compute_reward_batches() -> None:
    env = gym.make("HRMAvoidGoal-v0", reward_type="sparse").unwrapped
    obs, info = env.reset(seed=0)
    obs, reward, *_, info = env.step(env.action_space.sample())
    assert reward == env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
    a = np.stack([obs["achieved_goal"]] * 3)
    g = np.stack([obs["desired_goal"], obs["achieved_goal"], obs["desired_goal"]])
    hit = {**info, "reward_collision": -25.0}
    for infos in ([info, info, hit], np.array([info, info, hit], dtype=object)):
        r = env.compute_reward(a, g, infos)
        assert r.shape == (3,)
        assert r[0] == reward and r[2] == pytest.approx(reward - 25.0)
        assert r[1] > r[0]  # relabelled to where the arm is: no step cost (and a success bonus)
    with pytest.raises(ValueError, match="copy_info_dict"):
        env.compute_reward(a, g, [{}, {}, {}])


def test_make_vec_sync_and_async() -> None:
    for mode in ("sync", "async"):
        envs = gym.make_vec("HRMAvoid-v0", num_envs=2, vectorization_mode=mode)
        obs, _ = envs.reset(seed=0)
        assert obs.shape == (2, 50)
        obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
        assert rew.shape == (2,) and "is_success" in info
        envs.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scenario": "maze"}, "scenario"),
        ({"control": "torque"}, "control"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"n_links": 1}, "n_links"),
        ({"n_links": 65}, "n_links"),
        ({"link_length": 0.0}, "link_length"),
        ({"link_length": -0.1}, "link_length"),
        ({"n_obstacles": 6, "max_obstacles": 5}, "n_obstacles"),
        ({"reward_type": "shaped"}, "reward_type"),
        ({"dt": 0.0}, "dt"),
        ({"success_threshold": -1.0}, "success_threshold"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode.*:UserWarning")
def test_bad_constructor_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make("HRMAvoid-v0", **kwargs)


def test_bad_actions_and_scenes() -> None:
    env = gym.make("HRMAvoid-v0")
    env.reset(seed=0)
    for bad, match in ((np.zeros(5), "shape"), (np.full(6, np.nan), "finite"), (np.full(6, np.inf), "finite")):
        with pytest.raises(ValueError, match=match):
            env.unwrapped.step(bad)
    obs, *_ = env.step(np.full(6, 100.0, dtype=np.float32))  # clipped, not an error
    assert env.observation_space.contains(obs)
    with pytest.raises(ValueError, match="scenario"):
        env.reset(options={"scenario": "maze"})
    with pytest.raises(ValueError, match="q0"):
        env.reset(options={"obstacles": [[0.3, 0.0, 0.05]], "q0": np.zeros(6)})
    with pytest.raises(ValueError, match="reach"):
        env.reset(options={"target": [2.0, 0.0]})
    with pytest.raises(ValueError, match="max_obstacles"):
        env.reset(options={"obstacles": [[0.1 * i - 0.3, 0.5, 0.01] for i in range(6)]})
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"goal": [0.3, 0.0]})


def test_collision_flag_agrees_with_clearance() -> None:
    """``info["collision"]`` (pymunk contacts) against the geometry at the end of each step.

    Tolerance: a contact early in a step may leave the arm separated again by its end, by
    up to what a link point travels in that step (the lever bound of its joint motion).
    """
    env = gym.make("HRMAvoid-v0", control="velocity", terminate_on_collision=False, n_obstacles=5)
    rng = np.random.default_rng(0)
    collisions = 0
    for episode in range(6):
        env.reset(seed=episode)
        base = env.unwrapped
        for _ in range(150):
            q_before = base.joint_angles.copy()
            _, _, _, _, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
            c = float(clearance(base.joint_angles, base.spec_arm, base.obstacles))
            s = float(self_clearance(base.joint_angles, base.spec_arm))
            assert c == pytest.approx(info["clearance"])
            if min(c, s) < 0:
                assert info["collision"]
            if info["collision"]:
                collisions += 1
                assert min(c, s) <= float(max_point_travel(base.joint_angles - q_before, base.spec_arm)) + 1e-3
    assert collisions >= 10, "the rollout should touch something to test anything"


def test_record_video(tmp_path) -> None:
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    folder = tmp_path / "videos"
    env = RecordVideo(
        gym.make("HRMAvoid-v0", render_mode="rgb_array"),
        str(folder),
        episode_trigger=lambda e: True,
        disable_logger=True,
    )
    env.reset(seed=0)
    for _ in range(10):
        env.step(env.action_space.sample())
    env.close()
    assert [p.suffix for p in folder.iterdir()] == [".mp4"]
