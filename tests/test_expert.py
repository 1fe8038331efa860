"""The ELM expert and the peer policies, acting in the environment."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import hrm_gym  # noqa: F401
from baselines.expert import ELMExpert, predict_path
from baselines.peers import DLSAvoidPolicy, FabrikPolicy, RandomPolicy, fabrik
from baselines.planner import ELMPlanner
from baselines.policy import decode
from hrm_gym import ArmSpec, paths
from hrm_gym.geometry import clearance, self_clearance
from hrm_gym.kinematics import forward
from hrm_gym.soak import arm_for

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


def _success_rate_through_evaluate_policy(policy_factory, n_envs: int, episodes: int, seed: int, **env_kwargs):
    venv = DummyVecEnv([lambda: Monitor(gym.make("HRMAvoid-v0", **env_kwargs)) for _ in range(n_envs)])
    venv.seed(seed)
    policy = policy_factory(venv)
    outcomes: list[tuple[bool, bool]] = []
    touched = [False] * n_envs

    def record(local: dict, _: dict) -> None:
        i, info = local["i"], local["info"]
        touched[i] |= bool(info.get("collision", False))
        if local["done"]:
            outcomes.append((bool(info.get("is_success", False)), touched[i]))
            touched[i] = False

    evaluate_policy(policy, venv, n_eval_episodes=episodes, deterministic=True, callback=record, warn=False)
    venv.close()
    return outcomes


def test_expert_reaches_random_targets_in_a_vector_env() -> None:
    # Measured: 100 % of 100 episodes (seeds 0..99, position control); 90 % leaves margin.
    outcomes = _success_rate_through_evaluate_policy(ELMExpert, n_envs=4, episodes=24, seed=1000)
    assert len(outcomes) >= 24
    success = np.mean([ok and not touched for ok, touched in outcomes])
    assert success >= 0.9
    assert not any(touched for _, touched in outcomes)


def test_expert_in_velocity_control() -> None:
    outcomes = _success_rate_through_evaluate_policy(ELMExpert, 2, 8, 2000, control="velocity")
    assert np.mean([ok and not touched for ok, touched in outcomes]) >= 0.75


@pytest.mark.parametrize("scenario", ["paper-single", "paper-multi", "narrow"])
def test_expert_solves_the_paper_scenes(scenario: str) -> None:
    env = gym.make("HRMAvoid-v0", scenario=scenario)
    expert = ELMExpert(env)
    obs, _ = env.reset(seed=0)
    done, touched = False, False
    while not done:
        action, _ = expert.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        done, touched = term or trunc, touched or info["collision"]
    assert info["is_success"] and not touched


def test_expert_tracks_the_circle() -> None:
    env = gym.make("HRMAvoid-v0", scenario="circle-track")
    expert = ELMExpert(env)
    obs, _ = env.reset(seed=0)
    errors = []
    for _ in range(200):
        action, _ = expert.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        errors.append(info["distance"])
        assert not info["collision"]
    # After the approach (first 2 s), the end effector stays on the circle.
    assert np.sqrt(np.mean(np.square(errors[40:]))) < 0.01


def test_expert_works_on_the_goal_env_and_batches() -> None:
    env = gym.make("HRMAvoidGoal-v0")
    expert = ELMExpert(env)
    obs, _ = env.reset(seed=0)
    action, state = expert.predict(obs)
    assert env.action_space.contains(action) and state is None
    batch = {k: np.stack([v, v]) for k, v in obs.items()}
    actions, _ = expert.predict(batch, episode_start=np.array([True, True]))
    assert actions.shape == (2, 6) and actions.dtype == np.float32


def test_predict_path_continues_a_circle() -> None:
    ang = np.linspace(0, 0.3, 4)
    pts = np.c_[np.cos(ang), np.sin(ang)]
    future = predict_path(pts[:3], 1)
    np.testing.assert_allclose(future[0], pts[3], atol=1e-12)


@pytest.mark.parametrize("policy_cls", [DLSAvoidPolicy, FabrikPolicy, RandomPolicy])
def test_peers_give_valid_actions(policy_cls) -> None:
    env = gym.make("HRMAvoid-v0", n_obstacles=3)
    policy = policy_cls(env)
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        action, _ = policy.predict(obs)
        assert env.action_space.contains(action)
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            obs, _ = env.reset()


def _open_scene(policy_cls, **kwargs) -> bool:
    env = gym.make("HRMAvoid-v0")
    policy = policy_cls(env, **kwargs)
    obs, _ = env.reset(options={"obstacles": np.zeros((0, 3)), "target": [0.35, 0.25], "q0": np.zeros(6)})
    for _ in range(200):
        action, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        if term or trunc:
            break
    return bool(info["is_success"])


@pytest.mark.parametrize("policy_cls", [DLSAvoidPolicy, FabrikPolicy, ELMExpert])
def test_peers_solve_an_open_scene(policy_cls) -> None:
    assert _open_scene(policy_cls)


def test_ompl_solves_an_open_scene() -> None:
    pytest.importorskip("ompl")
    from baselines.peers import OMPLPolicy

    assert _open_scene(OMPLPolicy)


def test_ompl_rejects_unknown_planner() -> None:
    pytest.importorskip("ompl")
    from baselines.peers import OMPLPolicy

    with pytest.raises(ValueError, match="planner"):
        OMPLPolicy(gym.make("HRMAvoid-v0"), planner="NoSuchPlanner")


def test_fabrik_respects_limits_and_converges(rng: np.random.Generator) -> None:
    spec = ArmSpec()
    hits = 0
    for _ in range(30):
        q = rng.uniform(-0.6, 0.6, 6)
        target = forward(q, spec)[-1]
        res = fabrik(target, spec)
        assert np.all(np.abs(res.q) <= spec.joint_limit + 1e-12)
        if res.ok:
            hits += 1
            np.testing.assert_allclose(forward(res.q, spec)[-1], target, atol=1e-5)
    assert hits >= 25


def test_expert_reads_constants_from_vector_envs() -> None:
    envs = gym.make_vec("HRMAvoid-v0", num_envs=2, vectorization_mode="async")
    expert = ELMExpert(envs)
    obs, _ = envs.reset(seed=0)
    actions, _ = expert.predict(obs)
    assert actions.shape == (2, 6)
    envs.close()


def _episode(policy, env, options=None, seed=None) -> tuple[bool, bool]:
    """One episode of ``policy``: whether it succeeded and whether it touched anything."""
    obs, _ = env.reset(seed=seed, options=options)
    touched = False
    while True:
        action, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        touched |= bool(info["collision"])
        if term or trunc:
            return bool(info["is_success"]), touched


def _close_start() -> dict:
    """The straight arm with a circle 8 mm above its middle, inside the 2 cm margin; the target below."""
    r = 0.04
    return {"obstacles": [[0.3, 0.01 + 0.008 + r, r]], "target": [0.35, -0.3], "q0": np.zeros(6)}


def test_the_expert_leaves_a_legal_start_inside_its_margin() -> None:
    env = gym.make("HRMAvoid-v0")
    assert _episode(ELMExpert(env), env, _close_start()) == (True, False)


def _record_plan_margins(monkeypatch, attribute: str) -> list[float]:
    """The ``margin`` or ``self_margin`` of every planner whose ``plan_to`` is called from now on, in order."""
    margins: list[float] = []
    plan_to = ELMPlanner.plan_to

    def recorded(self: ELMPlanner, *args, **kwargs):
        margins.append(getattr(self, attribute))
        return plan_to(self, *args, **kwargs)

    monkeypatch.setattr(ELMPlanner, "plan_to", recorded)
    return margins


def test_a_plan_from_a_start_inside_the_margin_is_made_again_with_the_whole_margin(monkeypatch) -> None:
    margins = _record_plan_margins(monkeypatch, "margin")
    env = gym.make("HRMAvoid-v0")
    expert = ELMExpert(env)
    assert _episode(expert, env, _close_start()) == (True, False)
    assert margins[0] < expert.margin  # the start keeps 8 mm
    assert expert.margin in margins[1:]  # the rest, once the arm has left the circle


def test_a_plan_the_arm_cannot_finish_in_time_gives_way_to_a_joint_plan_it_finishes_sooner(monkeypatch) -> None:
    env = gym.make("HRMAvoid-v0")
    expert = ELMExpert(env)
    scene = _close_start()
    q0, target, obstacles = scene["q0"], np.array(scene["target"]), np.array(scene["obstacles"])
    direct = ELMPlanner(expert.c.spec, obstacles, margin=0.005).plan_to(q0, target)
    assert direct.ok
    detour = dataclasses.replace(direct, q=np.vstack((direct.q, direct.q[::-1], direct.q)))  # there, back, there
    monkeypatch.setattr(ELMPlanner, "plan_to", lambda self, q, t: detour)
    monkeypatch.setattr(ELMPlanner, "joint_plan", lambda self, q, t: direct)
    np.testing.assert_array_equal(expert.plan(q0, target, obstacles)[0], detour.q)  # outside an episode
    expert.steps_left = 1000
    np.testing.assert_array_equal(expert.plan(q0, target, obstacles)[0], detour.q)
    expert.steps_left = 1
    np.testing.assert_array_equal(expert.plan(q0, target, obstacles)[0], direct.q)
    failed = dataclasses.replace(direct, ok=False, reason="none")
    monkeypatch.setattr(ELMPlanner, "joint_plan", lambda self, q, t: failed)
    np.testing.assert_array_equal(expert.plan(q0, target, obstacles)[0], detour.q)  # nothing sooner: the route


def test_the_servo_targets_move_along_the_plan_and_never_cut_a_bend() -> None:
    env = gym.make("HRMAvoid-v0")
    expert = ELMExpert(env)
    obs, _ = env.reset(options=_close_start())
    off: list[float] = []
    done = False
    while not done:
        action, _ = expert.predict(obs)
        slot = expert.slots[0]
        if slot.plan is not None and slot.plan.shape[0] > 1:
            on_path = expert._at(slot.plan, slot.extra["command"])
            off.append(float(np.abs(slot.servo_target - on_path).max()))
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc
    assert info["is_success"] and len(off) > 20
    assert max(off) < 1e-5  # each step's servo targets are a posture of the plan


def test_the_follower_retreats_along_the_path() -> None:
    expert = ELMExpert(gym.make("HRMAvoid-v0"))
    plan = np.zeros((3, 6))
    plan[1, 0], plan[2, :2] = 0.1, (0.1, 0.2)  # two segments of 0.1 and 0.2 rad (largest joint)
    assert expert._retreat(plan, 2.0, 0.1) == pytest.approx(1.5)
    assert expert._retreat(plan, 2.0, 0.25) == pytest.approx(0.5)
    assert expert._retreat(plan, 1.5, 1.0) == 0.0
    assert expert._advance(plan, expert._retreat(plan, 1.75, 0.12), 0.12) == pytest.approx(1.75)


def test_ompl_leaves_a_legal_start_inside_its_margin_and_times_its_parts() -> None:
    pytest.importorskip("ompl")
    from baselines.peers import OMPLPolicy

    env = gym.make("HRMAvoid-v0")
    policy = OMPLPolicy(env)
    assert _episode(policy, env, _close_start()) == (True, False)
    assert policy.solve_times and policy.simplify_times


#: A 12-link start drawn within the limits whose links curl within 3.1 mm of each other (half a link width is 1 cm).
_CURLED_12 = [-1.44, -1.073, 0.914, -0.498, 0.176, -1.319, 0.151, -1.401, -0.869, -0.155, 0.071, -1.112]


def _curled_start() -> dict:
    """A 12-link start curled nearer to itself than half a link width, a circle beside it, a target ahead."""
    return {"obstacles": [[0.2, -0.45, 0.05]], "target": [0.6, 0.1], "q0": np.array(_CURLED_12)}


def test_a_start_curled_nearer_than_half_a_link_width_is_planned_from_with_the_margin_it_has(monkeypatch) -> None:
    env = gym.make("HRMAvoid-v0", n_links=12)
    spec = env.unwrapped.spec_arm
    scene = _curled_start()
    assert not ELMPlanner(spec, np.array(scene["obstacles"])).plan_to(scene["q0"], scene["target"]).ok
    self_margins = _record_plan_margins(monkeypatch, "self_margin")
    expert = ELMExpert(env)
    assert _episode(expert, env, scene) == (True, False)
    assert 0.0 < self_margins[0] < 0.5 * spec.link_width
    assert 0.5 * spec.link_width in self_margins[1:]  # the rest, once the arm has uncurled


def test_links_two_thirds_as_wide_as_long_leave_and_regain_half_a_width_between_them() -> None:
    # Nearly straight, links i and i + 2 are about l0 - w = w / 2 apart: the expert must measure
    # the start's self clearance as its checker does, or it plans again with a margin the arm
    # only seems to keep, and the checker refuses the start.
    env = gym.make("HRMAvoid-v0", n_links=8, link_length=0.075, link_width=0.05, max_obstacles=4)
    scene = {
        "q0": np.array([-0.0938125946005989, 0.130500734686368, 0.0699353075199127, -0.0796101598927973,
                        0.0720054343244152, -0.0721003003815904, -0.08729081379162, -0.0886564101648023]),
        "obstacles": [[-0.328029011610944, 0.138027585738758, 0.0211030989533459],
                      [-0.331435515835647, 0.157011838935682, 0.0636975162776965],
                      [-0.22296691676967, 0.234621731061705, 0.0392177257581216],
                      [-0.194994751034027, -0.427094777544393, 0.0452022668894989]],
        "target": [0.365012099881863, -0.288378832602172],
    }  # fmt: skip
    assert _episode(ELMExpert(env), env, scene) == (True, False)


def _ompl_plan(env: gym.Env, scene: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The OMPL peer's plan of ``scene`` (which it must find, with time to spare: its search is random),
    and the scene's start, target and circles."""
    pytest.importorskip("ompl")
    from baselines.peers import OMPLPolicy

    q0, target, obstacles = scene["q0"], np.array(scene["target"]), np.array(scene["obstacles"])
    rows, ok = OMPLPolicy(env, time_limit=10.0).plan(q0, target, obstacles)
    assert ok
    return rows, q0, target, obstacles


def test_ompl_plans_from_a_start_curled_nearer_than_half_a_link_width() -> None:
    env = gym.make("HRMAvoid-v0", n_links=12)
    spec = env.unwrapped.spec_arm
    rows, q0, target, obstacles = _ompl_plan(env, _curled_start())
    np.testing.assert_array_equal(rows[0], q0)
    assert np.linalg.norm(forward(rows[-1], spec)[-1] - target) < 1e-6
    checker = ELMPlanner(spec, obstacles, self_margin=0.9 * float(self_clearance(q0, spec))).checker
    assert checker.motions_free(rows[:-1], rows[1:]).all()


def test_the_expert_stays_on_its_plan_at_30_links() -> None:
    """A hard scene with a 30-link arm: reached without contact, never more than 1.5 cm off the plan."""
    from baselines.evaluate import ARMS

    env = gym.make("HRMAvoid-v0", **ARMS[30], max_obstacles=10, scenario="clutter")
    expert = ELMExpert(env)
    assert _episode(expert, env, seed=0) == (True, False)
    assert max(expert.deviations) < 1.5 * expert.max_deviation


def test_a_failed_plan_still_moves_towards_the_target_and_says_why() -> None:
    """A target behind the base that no posture of the family reaches from the start's side."""
    spec = ArmSpec()
    planner = ELMPlanner(spec, [[0.25, 0.25, 0.06]], margin=0.02)
    plan = planner.plan_path(paths.line([0.55, 0.1], [-0.55, 0.1]), q_start=np.zeros(6), max_skip=0)
    assert not plan.ok and plan.reason.startswith("waypoint")
    assert plan.q.shape[0] > 1  # the checked motion up to the last waypoint reached
    reached = plan.waypoint_rows[plan.waypoint_rows >= 0]
    assert reached.size and reached.max() == plan.q.shape[0] - 1
    env = gym.make("HRMAvoid-v0")
    expert = ELMExpert(env)
    # Postures within the limits reach (-0.45, 0.2), those of the family do not: refined ones do.
    obs, _ = env.reset(options={"obstacles": np.zeros((0, 3)), "target": [-0.45, 0.2], "q0": np.zeros(6)})
    done = False
    while not done:
        action, _ = expert.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc
    assert info["is_success"] and not expert.failures


def test_the_expert_stays_clear_where_no_posture_of_the_family_reaches_the_target() -> None:
    """A 20-link arm (not a suite size) in a wrap scene whose target no posture of the family reaches
    with the margin: the expert reaches it along refined postures without touching a circle."""
    env = gym.make("HRMAvoid-v0", n_links=20, link_length=0.03, link_width=0.009, max_obstacles=10, scenario="wrap")
    expert = ELMExpert(env)
    _, touched = _episode(expert, env, seed=503)
    assert not touched


def test_the_follower_strays_at_most_half_a_tight_plans_clearance() -> None:
    env = gym.make("HRMAvoid-v0")
    expert = ELMExpert(env)
    spec = ArmSpec()
    circle = np.array([[0.3, 0.05, 0.03]])
    plan = np.zeros((3, 6))
    clr = float(clearance(plan, spec, circle).min())
    assert expert._deviation_bound(plan, circle) == pytest.approx(0.5 * clr)
    assert expert._deviation_bound(plan, np.zeros((0, 3))) == expert.max_deviation


@pytest.mark.parametrize("target", [(0.2, 0.0), (0.12, 0.05)])
def test_a_64_link_arm_curling_in_free_space_finishes_its_plan_at_the_commanded_speed(target: tuple) -> None:
    """A target near the base: the arm curls beside itself and still takes about a step per plan row."""
    spec = arm_for(64)
    env = gym.make("HRMAvoid-v0", n_links=64, link_length=spec.link_length, link_width=spec.link_width)
    expert = ELMExpert(env)
    q0 = np.random.default_rng(3).uniform(-0.15, 0.15, 64)
    obs, _ = env.reset(options={"obstacles": np.zeros((0, 3)), "target": np.array(target), "q0": q0})
    steps, done, info = 0, False, {}
    while not done:
        action, _ = expert.predict(obs, episode_start=np.array([steps == 0]))
        obs, _, terminated, truncated, info = env.step(action)
        steps, done = steps + 1, terminated or truncated
    rows = expert.slots[0].plan.shape[0]
    assert info["is_success"] and not expert.failures
    assert steps <= rows + 10  # the servo's lag at full speed is four steps


def _ring(centre: np.ndarray, reach: float, count: int = 8) -> np.ndarray:
    """``count`` circles around ``centre`` that overlap one another: no link reaches inside."""
    radius = 0.12 * reach / 0.6
    angles = np.arange(count) * 2 * np.pi / count
    size = np.full(count, 1.15 * radius * np.sin(np.pi / count))
    return np.c_[centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles), size]


@pytest.mark.parametrize("n_links", [6, 12, 30, 64])
@pytest.mark.parametrize("target", [(0.1, 0.4), (-0.2, -0.3)])
def test_the_expert_never_touches_where_no_plan_reaches_the_target(n_links: int, target: tuple) -> None:
    """A target inside a closed ring of circles: the expert fails, says why, and keeps clear."""
    spec = arm_for(n_links)
    env = gym.make(
        "HRMAvoid-v0", n_links=n_links, link_length=spec.link_length, link_width=spec.link_width,
        max_obstacles=8, max_episode_steps=60,
    )  # fmt: skip
    expert = ELMExpert(env)
    goal = np.array(target) * spec.reach / 0.6
    q0 = np.random.default_rng(n_links).uniform(-0.1, 0.1, n_links)
    obs, _ = env.reset(options={"obstacles": _ring(goal, spec.reach), "target": goal, "q0": q0})
    done, start = False, True
    while not done:
        action, _ = expert.predict(obs, episode_start=np.array([start]))
        obs, _, terminated, truncated, info = env.step(action)
        start, done = False, terminated or truncated
        assert not info["collision"] and info["clearance"] > 0.0
    assert not info["is_success"] and expert.failures


def _near_target(offset: float, control: str = "position") -> tuple[gym.Env, np.ndarray, np.ndarray]:
    """An open scene at rest whose target is where the posture ``offset`` rad further on each joint ends."""
    env = gym.make("HRMAvoid-v0", control=control)
    q0 = np.array([0.3, -0.2, 0.4, 0.1, -0.3, 0.2])
    spec = ELMExpert(env).c.spec
    target = forward(q0 + offset, spec)[-1]
    obs, _ = env.reset(options={"obstacles": np.zeros((0, 3)), "target": target, "q0": q0})
    return env, obs, target


@pytest.mark.parametrize("control", ["position", "velocity"])
def test_finish_heads_for_the_target_from_the_commanded_posture(control: str) -> None:
    env, obs, target = _near_target(0.02, control)
    expert = ELMExpert(env, finish_radius=0.06)
    c = expert.c
    action, _ = expert.predict(obs, episode_start=np.array([True]))
    assert expert.slots[0].plan is None  # the finish, not a plan
    ob = decode(obs, c)
    base, step = (ob.servo, c.max_delta) if control == "position" else (ob.q, c.period * c.max_speed)
    before = np.linalg.norm(forward(base, c.spec)[-1] - target)
    after = np.linalg.norm(forward(base + action * step, c.spec)[-1] - target)
    assert 0.01 < before < 0.06 and after < 0.5 * before
    # Nearby states get nearly the same label, which fresh plans need not give.
    nearby, _ = expert.predict(obs + np.float32(1e-4), episode_start=np.array([True]))
    assert float(action @ nearby) / (np.linalg.norm(action) * np.linalg.norm(nearby)) > 0.99


def test_finish_falls_back_to_the_plan() -> None:
    env, obs, target = _near_target(0.15)  # beyond the radius
    expert = ELMExpert(env, finish_radius=0.06)
    expert.predict(obs, episode_start=np.array([True]))
    assert expert.slots[0].plan is not None
    env, obs, target = _near_target(0.02)
    expert = ELMExpert(env, finish_radius=0.06)
    expert.predict(obs, episode_start=np.array([True]))
    ob = decode(obs, expert.c)
    blocked = replace(ob, obstacles=np.array([[target[0], target[1], 0.01]]))  # a circle on the target
    assert expert.finish(blocked) is None
    assert expert.finish(ob) is not None


@pytest.mark.parametrize("joint_search", [True, False])
def test_the_expert_searches_joint_space_where_every_route_fails(curled_12, joint_search: bool) -> None:
    spec = arm_for(12)
    env = gym.make(
        "HRMAvoid-v0", n_links=12, link_length=spec.link_length, link_width=spec.link_width, max_obstacles=12
    )
    expert = ELMExpert(env, joint_search=joint_search)
    obs, _ = env.reset(seed=0, options=curled_12)
    done, start, touched = False, True, False
    while not done:
        action, _ = expert.predict(obs, episode_start=np.array([start]))
        obs, _, terminated, truncated, info = env.step(action)
        start, done, touched = False, terminated or truncated, touched or info["collision"]
    assert info["is_success"] == joint_search and not touched
    assert bool(expert.failures) != joint_search  # without the search it says why it stopped
    with pytest.raises(ValueError, match="joint_search"):
        ELMExpert(env, joint_search=1)


@pytest.mark.parametrize("radius", [-0.01, float("nan"), "0.05"])
def test_finish_radius_is_checked(radius) -> None:
    with pytest.raises(ValueError, match="finish_radius"):
        ELMExpert(gym.make("HRMAvoid-v0"), finish_radius=radius)


def test_the_margins_halve_down_to_the_fallback() -> None:
    circle = np.array([[0.3, 0.2, 0.03]])
    assert ELMExpert(gym.make("HRMAvoid-v0")).margins(np.zeros(6), circle) == [0.02, 0.01]
    env = gym.make("HRMAvoid-v0", n_links=30, link_length=0.02, link_width=0.004)
    assert ELMExpert(env).margins(np.zeros(30), circle) == pytest.approx([0.02, 0.01, 0.005])
    close = _close_start()
    assert ELMExpert(gym.make("HRMAvoid-v0")).margins(np.zeros(6), np.array(close["obstacles"])) == pytest.approx(
        [0.9 * 0.008]
    )  # a start inside the fallback margin keeps its own


def _beside_a_circle_at_30_links() -> dict:
    """A 30-link scene whose target lies 2.2 cm from a circle: no way keeps 2 cm, one keeps 1 cm."""
    q0 = [-0.12958, -0.12045, 0.2085, 0.04584, -0.10385, -0.06702, 0.14556, -0.14504, -0.12719, -0.0237, 0.02327]
    q0 += [-0.06472, -0.14398, 0.01812, 0.01198, 0.11738, 0.13421, -0.17736, -0.07696, -0.178, -0.09953, 0.02797]
    q0 += [0.0928, 0.04801, 0.06589, 0.01602, -0.2257, 0.16299, -0.01229, -0.20699]
    obstacles = [[0.25381, 0.41122, 0.07967], [0.18224, 0.39256, 0.03189], [0.3105, 0.13344, 0.04607]]
    obstacles += [[0.34755, 0.10962, 0.04087], [0.34887, 0.04506, 0.09625]]
    return {"obstacles": obstacles, "target": [0.13517, 0.36703], "q0": np.array(q0)}


def test_a_long_arm_keeps_the_widest_margin_a_way_allows(monkeypatch) -> None:
    """No way keeps 2 cm: the plan keeps 1 cm, not the 5 mm fallback, from which a 30-link arm strays up to 6 mm."""
    margins = _record_plan_margins(monkeypatch, "margin")
    env = gym.make("HRMAvoid-v0", n_links=30, link_length=0.02, link_width=0.004, max_obstacles=12)
    expert = ELMExpert(env)
    assert _episode(expert, env, _beside_a_circle_at_30_links()) == (True, False)
    assert margins[:2] == pytest.approx([0.02, 0.01])  # the plan kept 1 cm


def _beside_a_circle_at_6_links() -> dict:
    """A target 3.7 mm outside a 1.1 cm circle: the end link has no room on it with a 1 cm margin."""
    obstacles = [[0.55542, 0.17617, 0.01068], [0.6441, 0.01532, 0.0198], [0.6282, 0.10206, 0.01699]]
    obstacles += [[0.60879, 0.11909, 0.01309], [0.03478, -0.0774, 0.06181], [0.58504, 0.14372, 0.01095]]
    q0 = np.array([0.01158, 0.00537, 0.01367, 0.01331, 0.00576, 0.00063])
    return {"obstacles": obstacles, "target": [0.57134, 0.12148], "q0": q0}


def test_a_target_beside_a_circle_is_reached_within_the_success_threshold() -> None:
    env = gym.make("HRMAvoid-v0", max_obstacles=12)
    expert = ELMExpert(env)
    scene = _beside_a_circle_at_6_links()
    target, obstacles = np.array(scene["target"]), np.array(scene["obstacles"])
    plan = expert.planner_for(obstacles, expert.fallback_margin).plan_to(scene["q0"], target)
    assert not plan.ok  # no plan onto the target itself
    goals = expert.near_goals(target, obstacles)
    assert len(goals) == 3
    assert np.linalg.norm(goals - target, axis=1) == pytest.approx(0.5 * env.unwrapped.success_threshold)
    assert _episode(expert, env, scene) == (True, False)
    assert not expert.failures
    assert expert.near_goals(target, np.zeros((0, 3))) == []
    assert expert.near_goals(target - [0.1, 0.0], obstacles) == []  # 9 cm from the circles: beside none


def test_ompl_aims_within_the_success_threshold_of_a_target_beside_a_circle() -> None:
    from baselines.peers import start_margin

    env = gym.make("HRMAvoid-v0", max_obstacles=12)
    spec = env.unwrapped.spec_arm
    rows, q0, target, obstacles = _ompl_plan(env, _beside_a_circle_at_6_links())
    miss = float(np.linalg.norm(forward(rows[-1], spec)[-1] - target))
    assert miss == pytest.approx(0.5 * env.unwrapped.success_threshold, abs=1e-6)  # on a point beside it
    margin = start_margin(q0, spec, obstacles, 0.02)  # the start keeps 6 mm: the plan keeps 90 % of it
    checker = ELMPlanner(spec, obstacles, margin=margin).checker
    assert checker.motions_free(rows[:-1], rows[1:]).all()
