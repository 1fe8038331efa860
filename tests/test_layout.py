"""The observation layout: one description, used by the env to write and by the policies to read."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hrm_gym  # noqa: F401
from baselines.expert import ELMExpert
from baselines.policy import EnvConstants, decode
from hrm_gym.kinematics import chain_points, forward
from hrm_gym.layout import ObservationLayout


@pytest.mark.parametrize("servo", [True, False])
@pytest.mark.parametrize("goal", [True, False])
def test_round_trip(servo: bool, goal: bool) -> None:
    layout = ObservationLayout(7, 3, servo=servo, goal=goal)
    rng = np.random.default_rng(0)
    values = {f.name: rng.uniform(f.low, f.high).astype(np.float32) for f in layout.fields}
    obs = layout.encode(values)
    assert obs.shape == (layout.size,) and layout.space().contains(obs)
    for name, part in layout.decode(obs).items():
        np.testing.assert_array_equal(part, values[name])
    assert sum(layout.observation_structure.values()) == layout.size
    assert ("servo" in layout.names) == servo and ("target" in layout.names) == (not goal)


def test_decode_refuses_another_size() -> None:
    with pytest.raises(ValueError, match="observation"):
        ObservationLayout(6, 5).decode(np.zeros(10))


@pytest.mark.parametrize("env_id", ["HRMAvoid-v0", "HRMAvoidGoal-v0"])
@pytest.mark.parametrize("control", ["position", "velocity"])
def test_policies_decode_what_the_env_wrote(env_id: str, control: str) -> None:
    env = gym.make(env_id, control=control, n_obstacles=4)
    base = env.unwrapped
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        obs, *_ = env.step(env.action_space.sample())
    ob = decode(obs, EnvConstants.from_env(env))
    np.testing.assert_allclose(ob.q, base.joint_angles, atol=1e-6)
    np.testing.assert_allclose(ob.ee, base.end_effector, atol=1e-6)
    np.testing.assert_allclose(ob.target, base.target, atol=1e-6)
    np.testing.assert_allclose(ob.obstacles, base.obstacles, atol=1e-6)
    flat = obs["observation"] if isinstance(obs, dict) else obs
    if control == "position":
        servo = base.layout.decode(flat)["servo"] * base.spec_arm.joint_limit
        np.testing.assert_allclose(servo, base._sim.targets, atol=1e-6)


def test_the_next_action_moves_what_the_observation_shows() -> None:
    """Markov in position control: the servo block shifts by the action times max_delta."""
    env = gym.make("HRMAvoid-v0", n_obstacles=0)
    obs, _ = env.reset(seed=0)
    layout, lim = env.unwrapped.layout, env.unwrapped.spec_arm.joint_limit
    action = np.full(6, 0.5, dtype=np.float32)
    nxt, *_ = env.step(action)
    shift = (layout.decode(nxt)["servo"] - layout.decode(obs)["servo"]) * lim
    np.testing.assert_allclose(shift, 0.5 * 0.05, atol=1e-6)


def test_rollouts_stay_inside_the_bounds_with_spread() -> None:
    """Expert and random rollouts: every entry within its bounds, and the blocks move."""
    env = gym.make("HRMAvoid-v0", n_obstacles=5)
    layout = env.unwrapped.layout
    rows = []
    for seed in range(4):
        for policy in ("expert", "random"):
            obs, _ = env.reset(seed=seed)
            env.action_space.seed(seed)  # a fixed draw: the spread asserted is the rollouts', not luck's
            expert = ELMExpert(env)
            done = False
            while not done:
                action = expert.predict(obs)[0] if policy == "expert" else env.action_space.sample()
                obs, _, terminated, truncated, _ = env.step(action)
                rows.append(obs)
                done = terminated or truncated
    data = np.array(rows)
    assert np.all(data >= layout.low) and np.all(data <= layout.high)
    parts = layout.decode(data)
    for name in ("sin_q", "cos_q", "speed", "servo", "ee", "delta"):
        assert parts[name].std(axis=0).min() > 0.01, name
    # Joint speeds reach the commanded maximum (1) but rarely more: the bound (2) leaves room
    # for contacts without clipping often.
    speed = np.abs(parts["speed"])
    assert 0.5 < np.quantile(speed, 0.99) < 0.6 * layout.high[layout.slices["speed"]][0]


def test_link_blocks_hold_each_links_nearest_circle() -> None:
    """observe_links: joints, per-link clearance and direction, checked against sampled link points."""
    env = gym.make("HRMAvoid-v0", observe_links=True, n_obstacles=4)
    base = env.unwrapped
    obs, _ = env.reset(seed=5)
    for _ in range(8):
        obs, *_ = env.step(env.action_space.sample())
    blocks, r = base.layout.decode(obs), base.spec_arm.reach
    points = base.joint_points
    np.testing.assert_allclose(blocks["joints"].reshape(-1, 2) * r, points[1:-1], atol=1e-6)
    half = 0.5 * base.spec_arm.link_width
    for i, direction in enumerate(blocks["link_direction"].reshape(-1, 2)):
        along = points[i] + np.linspace(0.0, 1.0, 2001)[:, None] * (points[i + 1] - points[i])
        to_centre = base.obstacles[None, :, :2] - along[:, None, :]
        gaps = np.linalg.norm(to_centre, axis=-1) - base.obstacles[:, 2] - half
        j, k = np.unravel_index(np.argmin(gaps), gaps.shape)
        assert blocks["link_clearance"][i] * r == pytest.approx(min(gaps.min(), r), abs=1e-4)
        np.testing.assert_allclose(direction, to_centre[j, k] / np.linalg.norm(to_centre[j, k]), atol=2e-2)
    assert min(blocks["link_clearance"]) * r == pytest.approx(base._clearance, abs=1e-6)


def test_link_blocks_without_circles_and_in_the_goal_env() -> None:
    env = gym.make("HRMAvoidGoal-v0", observe_links=True, n_obstacles=0)
    obs, _ = env.reset(seed=0)
    blocks = env.unwrapped.layout.decode(obs["observation"])
    np.testing.assert_array_equal(blocks["link_clearance"], 1.0)
    np.testing.assert_array_equal(blocks["link_direction"], 0.0)
    plain = gym.make("HRMAvoidGoal-v0", n_obstacles=0).observation_space["observation"].shape[0]
    assert obs["observation"].shape[0] == plain + 2 * 5 + 6 + 12


def test_link_blocks_stay_inside_their_bounds() -> None:
    env = gym.make("HRMAvoid-v0", observe_links=True, n_obstacles=5)
    env.action_space.seed(0)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs)
            done = terminated or truncated


def test_the_clearance_blocks_are_the_nearest_circle_and_its_joint_space_gradient() -> None:
    """observe_clearance: the clearance of the nearest link and circle, and a central difference of it."""
    from hrm_gym.geometry import clearance_gradient, nearest_obstacles

    env = gym.make("HRMAvoid-v0", observe_clearance=True, n_obstacles=5)
    base = env.unwrapped
    layout, spec, r = base.layout, base.spec_arm, base.spec_arm.reach
    rng = np.random.default_rng(3)
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        for _ in range(5):
            obs, *_ = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        blocks = layout.decode(obs)
        q = base.joint_angles
        distance, gradient = clearance_gradient(chain_points(q, spec.link_length), spec, base.obstacles)
        assert distance >= nearest_obstacles(base.joint_points, spec, base.obstacles)[0].min() - 1e-12
        assert blocks["circle_clearance"][0] == pytest.approx(min(distance / r, 1.0), abs=1e-6)
        np.testing.assert_allclose(blocks["clearance_gradient"], gradient / r, atol=1e-6)
        h = 1e-6
        for j in range(6):
            step = np.eye(6)[j] * h
            up = clearance_gradient(chain_points(q + step, spec.link_length), spec, base.obstacles)[0]
            down = clearance_gradient(chain_points(q - step, spec.link_length), spec, base.obstacles)[0]
            assert (up - down) / (2 * h) == pytest.approx(gradient[j], abs=1e-5)
        assert np.any(gradient != 0.0)
        assert np.all(np.abs(blocks["clearance_gradient"]) <= 1.0)
    empty = gym.make("HRMAvoid-v0", observe_clearance=True, n_obstacles=0)
    blocks = layout.decode(empty.reset(seed=0)[0])
    assert blocks["circle_clearance"][0] == 1.0 and not blocks["clearance_gradient"].any()


def test_observe_links_must_be_a_flag() -> None:
    with pytest.raises(ValueError, match="observe_links"):
        gym.make("HRMAvoid-v0", observe_links="yes")


def test_approach_blocks_resolve_the_last_centimetres() -> None:
    """observe_approach: the way to the target and from the servos' posture, squashed by g / (|g| + s)."""
    env = gym.make("HRMAvoid-v0", observe_approach=True, n_obstacles=2)
    base = env.unwrapped
    obs, _ = env.reset(seed=3)
    s = base.approach_scale
    assert s == pytest.approx(5 * base.success_threshold)
    for _ in range(10):
        obs, *_ = env.step(env.action_space.sample())
        blocks = base.layout.decode(obs)
        gap = base.target - base.joint_points[-1]
        np.testing.assert_allclose(blocks["approach"], gap / (np.linalg.norm(gap) + s), atol=1e-6)
        heading = base.target - forward(base._sim.targets, base.spec_arm)[-1]
        np.testing.assert_allclose(blocks["command"], heading / (np.linalg.norm(heading) + s), atol=1e-6)
        assert np.linalg.norm(blocks["approach"]) < 1.0
    # Between 4 and 2 cm from the target the block changes over three times as much as delta.
    at = lambda d: np.linalg.norm(np.array([d, 0.0]) / (d + s))  # noqa: E731
    assert at(0.04) - at(0.02) > 3 * (0.04 - 0.02) / base.spec_arm.reach
    velocity = gym.make("HRMAvoid-v0", observe_approach=True, control="velocity").unwrapped.layout
    assert "approach" in velocity.names and "command" not in velocity.names


def test_approach_blocks_are_refused_where_the_goal_is_relabelled() -> None:
    with pytest.raises(ValueError, match="observe_approach"):
        gym.make("HRMAvoidGoal-v0", observe_approach=True)
    with pytest.raises(ValueError, match="observe_approach"):
        gym.make("HRMAvoid-v0", observe_approach=1)


@pytest.mark.parametrize("env_id", ["HRMAvoid-v0", "HRMAvoidGoal-v0"])
def test_command_block_is_where_the_servos_take_the_end_effector(env_id: str) -> None:
    """observe_command: the end effector of the servo targets' posture, which the lagging arm then reaches."""
    env = gym.make(env_id, observe_command=True, n_obstacles=0)
    base = env.unwrapped
    obs, _ = env.reset(seed=5)
    flat = obs["observation"] if isinstance(obs, dict) else obs
    layout = base.layout
    assert "command_ee" in layout.names and layout.space().contains(flat)
    for _ in range(8):
        obs, *_ = env.step(np.ones(base.spec_arm.n_links, dtype=np.float32))
    flat = obs["observation"] if isinstance(obs, dict) else obs
    command = layout.decode(flat)["command_ee"] * base.spec_arm.reach
    np.testing.assert_allclose(command, forward(base._sim.targets, base.spec_arm)[-1], atol=1e-6)
    lead = np.linalg.norm(command - base.joint_points[-1])
    for _ in range(30):  # no more commands: the arm settles where the block said
        env.step(np.zeros(base.spec_arm.n_links, dtype=np.float32))
    assert np.linalg.norm(base.joint_points[-1] - command) < 0.2 * lead


def test_command_block_needs_position_control() -> None:
    with pytest.raises(ValueError, match="observe_command"):
        gym.make("HRMAvoid-v0", observe_command=True, control="velocity")
    with pytest.raises(ValueError, match="observe_command"):
        gym.make("HRMAvoid-v0", observe_command="yes")


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"control": "velocity"},
        {"observe_links": True},
        {"observe_approach": True},
        {"observe_command": True},
        {"observe_clearance": True},
    ],
)
def test_the_mirrored_scene_under_negated_actions_is_the_mirror_image(kwargs) -> None:
    """layout.mirror: the env is symmetric about the x-axis, step for step."""
    env = gym.make("HRMAvoid-v0", n_obstacles=3, **kwargs)
    obs, _ = env.reset(seed=4)
    scene, layout = env.unwrapped.scene, env.unwrapped.layout
    flip = np.array([1.0, -1.0])
    mirrored = gym.make("HRMAvoid-v0", **kwargs)
    options = {"obstacles": scene.obstacles * [1.0, -1.0, 1.0], "target": scene.target * flip, "q0": -scene.q0}
    obs_m, _ = mirrored.reset(seed=0, options=options)
    rng = np.random.default_rng(0)
    for _ in range(40):
        np.testing.assert_allclose(layout.mirror(obs), obs_m, atol=1e-5)
        action = rng.uniform(-1, 1, 6).astype(np.float32)
        obs, reward, *_ = env.step(action)
        obs_m, reward_m, *_ = mirrored.step(-action)
        assert reward == pytest.approx(reward_m, abs=1e-6)
    assert not np.allclose(layout.mirror(obs), obs)  # the scene is not its own mirror image
    with pytest.raises(ValueError, match="observation"):
        layout.mirror(np.zeros(3))
