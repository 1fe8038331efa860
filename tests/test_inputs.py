"""Bad input is refused up front with a ValueError naming the parameter; good input of any numeric type works."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import hrm_gym  # noqa: F401
from hrm_gym import ArmSpec, checks


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_links": np.int64(6)},
        {"link_length": np.float32(0.1)},
        {"max_obstacles": np.int32(3), "n_obstacles": np.int8(2)},
        {"terminate_on_collision": np.bool_(True)},
        {"dt": np.float64(0.004)},
    ],
)
def test_numpy_scalars_are_accepted(kwargs: dict) -> None:
    env = gym.make("HRMAvoid-v0", **kwargs)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert type(env.unwrapped.spec_arm.n_links) is int


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"dt": True}, "dt"),
        ({"max_torque": True}, "max_torque"),
        ({"gravity": True}, "gravity"),
        ({"max_delta": True}, "max_delta"),
        ({"terminate_on_collision": "no"}, "terminate_on_collision"),
        ({"terminate_on_success": 1}, "terminate_on_success"),
        ({"scenario": ["random"]}, "scenario"),
        ({"n_links": 6.0}, "n_links"),
        ({"dt": 1.0}, "dt"),
        ({"gravity": 1e9}, "gravity"),
        ({"max_speed": 1e9}, "max_speed"),
        ({"substeps": 10**6}, "substeps"),
        ({"servo_gain": 100.0}, "servo_gain"),
        ({"max_delta": 2.0}, "max_delta"),
        ({"w_collision": -1.0}, "w_collision"),
        ({"w_progress": float("nan")}, "w_progress"),
        ({"link_width": 0.099}, "link_width"),
        ({"joint_limit": 1e-6}, "joint_limit"),
        ({"max_obstacles": 1000}, "max_obstacles"),
    ],
)
def test_bad_constructor_arguments_name_the_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        gym.make("HRMAvoid-v0", **kwargs)


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ("abc", "options"),
        (["random"], "options"),
        ({"scenario": ["random"]}, "scenario"),
        ({"goal": [0.3, 0.0]}, "options"),
        ({"target": ["a", "b"]}, "target"),
        ({"target": [-0.59, 0.0]}, "target"),  # within the radius, not within the limits
        ({"obstacles": [[0.3, 0.3, 0.05]], "target": [0.3, 0.3]}, "target"),  # inside a circle
        ({"obstacles": [[100.0, 100.0, 1.0]]}, "obstacles"),
        ({"obstacles": [[1e300, 0.0, 1.0]]}, "obstacles"),
        ({"obstacles": [[0.3, 0.0, 0.05]], "q0": np.zeros(6)}, "q0"),
    ],
)
def test_bad_reset_options_name_the_parameter_and_leave_the_env_usable(options: object, name: str) -> None:
    env = gym.make("HRMAvoid-v0")
    with pytest.raises(ValueError, match=name):
        env.reset(options=options)  # type: ignore[arg-type]
    obs, _ = env.reset(seed=0)
    obs, reward, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and math.isfinite(reward)


def test_a_target_the_limited_arm_reaches_is_accepted() -> None:
    env = gym.make("HRMAvoid-v0")
    env.reset(options={"target": [-0.45, 0.2], "obstacles": []})
    assert np.allclose(env.unwrapped.target, [-0.45, 0.2])


def test_render_before_reset_draws_the_empty_scene() -> None:
    pytest.importorskip("pygame")
    env = gym.make("HRMAvoid-v0", render_mode="rgb_array").unwrapped
    frame = env.render()
    assert frame is not None and frame.shape == (480, 480, 3) and len(np.unique(frame.reshape(-1, 3), axis=0)) > 2


@pytest.mark.parametrize("link_length", [1e3, 1e6])
def test_arms_of_any_size_draw_scenes(link_length: float) -> None:
    env = gym.make("HRMAvoid-v0", link_length=link_length, link_width=0.2 * link_length)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(
    ("fn", "name"),
    [
        (lambda: checks.integer("k", True), "k"),
        (lambda: checks.integer("k", 2.0), "k"),
        (lambda: checks.integer("k", 5, 0, 3), r"k must be an int in \[0, 3\]"),
        (lambda: checks.number("x", "1"), "x"),
        (lambda: checks.number("x", math.inf), "x"),
        (lambda: checks.number("x", 0.0, 0.0, low_open=True), r"x must be a finite number > 0"),
        (lambda: checks.flag("f", 0), "f"),
        (lambda: checks.choice("c", 3, ["a"]), "c"),
        (lambda: ArmSpec(n_links=0), "n_links"),
        (lambda: ArmSpec(link_width=0.2), "link_width"),
    ],
)
def test_checks_name_the_parameter_and_the_allowed_values(fn, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        fn()


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"waypoint_spacing": 1e-9}, "waypoint_spacing"),
        ({"coarse_spacing": 0.01}, "coarse_spacing"),
        ({"coarse_spacing": 5.0}, "coarse_spacing"),
        ({"max_joint_step": 1e-7}, "max_joint_step"),
        ({"groups": ()}, "groups"),
        ({"margin": True}, "margin"),
        ({"n_beta": 0}, "n_beta"),
    ],
)
def test_bad_planner_arguments_are_refused(kwargs: dict, name: str) -> None:
    from baselines.planner import ELMPlanner

    with pytest.raises(ValueError, match=name):
        ELMPlanner(ArmSpec(), **kwargs)


def test_planning_from_outside_the_joint_limits_is_refused() -> None:
    from baselines.planner import ELMPlanner

    with pytest.raises(ValueError, match="q_start"):
        ELMPlanner(ArmSpec()).plan_to(np.full(6, 2.0), [0.4, 0.2])


@pytest.mark.parametrize(
    ("args", "kwargs", "name"),
    [
        (([0.4, 0.1], None), {}, "spec"),
        (([0.4, 0.1], ArmSpec()), {"beta": [0.1, 0.2]}, "beta"),
        (([0.4, 0.1], ArmSpec()), {"beta": float("nan")}, "beta"),
    ],
)
def test_bad_elm_arguments_are_refused(args: tuple, kwargs: dict, name: str) -> None:
    from baselines import elm

    with pytest.raises(ValueError, match=name):
        elm.solve(*args, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"max_speed": 0}, "max_speed"), ({"max_speed": None}, "max_speed"), ({"max_speed": "a"}, "max_speed"),
     ({"success_threshold": 10}, "success_threshold"), ({"success_threshold": 0}, "success_threshold")],
)  # fmt: skip
def test_physics_and_task_settings_out_of_range_name_their_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        gym.make("HRMAvoid-v0", **kwargs)


def test_an_unbounded_number_says_only_that_it_must_be_finite() -> None:
    with pytest.raises(ValueError, match=r"^beta must be a finite number, got nan$"):
        checks.number("beta", math.nan)


def test_a_start_inside_the_margin_is_not_called_a_collision() -> None:
    from baselines.planner import ELMPlanner

    plan = ELMPlanner(ArmSpec(), np.array([[0.3, 0.1, 0.05]]), margin=0.5).plan_to(np.zeros(6), np.array([0.0, 0.4]))
    assert not plan.ok and "inside the margin" in plan.reason and "collision" not in plan.reason


def test_a_start_folded_onto_itself_is_refused_for_its_own_links_not_the_circles() -> None:
    from baselines.planner import ELMPlanner

    spec = ArmSpec(n_links=12)
    folded = np.r_[0.0, np.full(11, 0.99 * spec.joint_limit)]  # coiled: far links meet the near ones
    planner = ELMPlanner(spec, np.array([[0.0, -0.5, 0.02]]), margin=0.01)
    assert not planner.checker.self_free(folded)[0]
    plan = planner.plan_to(folded, np.array([0.3, 0.0]))
    assert not plan.ok and "two of its links closer than self_margin" in plan.reason
    assert "inside the margin" not in plan.reason


@pytest.mark.parametrize("n_links", [6, 30])
def test_a_target_only_a_posture_lying_on_the_arm_reaches_is_refused(n_links: int) -> None:
    from hrm_gym.soak import arm_for

    spec = arm_for(n_links)
    env = gym.make("HRMAvoid-v0", n_links=n_links, link_length=spec.link_length, link_width=spec.link_width)
    options = {"obstacles": np.zeros((0, 3)), "q0": np.zeros(n_links)}
    with pytest.raises(ValueError, match="lays a link on the arm itself"):
        env.reset(options={**options, "target": np.zeros(2)})
    rng = np.random.default_rng(0)
    from hrm_gym.geometry import self_clearance
    from hrm_gym.kinematics import forward

    accepted = 0
    while accepted < 10:  # the end effectors of free postures anywhere within the limits are reachable
        q = rng.uniform(-spec.joint_limit, spec.joint_limit, n_links)
        if self_clearance(q, spec) > 0.0:
            env.reset(options={**options, "target": forward(q, spec)[-1]})
            accepted += 1
