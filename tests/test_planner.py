"""The ELM planner: collision-free configurations and plans, checked independently."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.planner import ELMPlanner, motion_substeps
from hrm_gym import ArmSpec, paths
from hrm_gym.geometry import clearance, self_clearance
from hrm_gym.kinematics import forward, within_limits
from hrm_gym.scenarios import make_scene


def assert_plan_collision_free(q: np.ndarray, spec: ArmSpec, obstacles: np.ndarray) -> None:
    """Sample every motion between rows so finely that no link point moves more than 0.5 mm."""
    assert np.all(within_limits(q, spec))
    for a, b in zip(q[:-1], q[1:]):
        count = motion_substeps(b - a, spec, 5e-4)
        t = np.linspace(0, 1, count + 1)[:, None]
        dense = a + t * (b - a)
        assert clearance(dense, spec, obstacles).min() >= 0.0
        assert self_clearance(dense, spec).min() >= 0.0


def test_configure_keeps_margin_and_reaches(spec: ArmSpec) -> None:
    obs = np.array([[0.35, 0.1, 0.05], [0.25, -0.2, 0.04], [0.45, -0.05, 0.03]])
    planner = ELMPlanner(spec, obs, margin=0.01)
    plan = planner.configure([0.4, 0.2])
    assert plan.ok and plan.q.shape == (1, 6)
    np.testing.assert_allclose(forward(plan.q[0], spec)[-1], [0.4, 0.2], atol=1e-9)
    assert clearance(plan.q[0], spec, obs) >= 0.01 - 1e-12


def test_configure_prefers_previous_posture(spec: ArmSpec) -> None:
    planner = ELMPlanner(spec, None)
    first = planner.configure([0.45, 0.1]).q[0]
    nxt = planner.configure([0.455, 0.1], prev_q=first).q[0]
    assert np.abs(nxt - first).max() < 0.05


def test_configure_reports_unreachable(spec: ArmSpec) -> None:
    plan = ELMPlanner(spec, None).configure([1.0, 0.0])
    assert not plan.ok and "reach" in plan.reason and plan.q.shape == (0, 6)


def test_broad_phase_gives_the_same_choice(spec: ArmSpec, rng: np.random.Generator) -> None:
    for seed in range(10):
        scene = make_scene("random", spec, np.random.default_rng(seed), n_obstacles=4)
        a = ELMPlanner(spec, scene.obstacles, broad_phase=True).configure(scene.target)
        b = ELMPlanner(spec, scene.obstacles, broad_phase=False).configure(scene.target)
        assert a.ok == b.ok
        if a.ok:
            np.testing.assert_allclose(a.q, b.q)


@pytest.mark.parametrize("n_links", [6, 12])
def test_random_scene_plans_are_collision_free(n_links: int) -> None:
    spec = ArmSpec(n_links=n_links, link_length=0.6 / n_links, link_width=0.3 / max(n_links, 15))
    solved = 0
    for seed in range(12):
        scene = make_scene("random", spec, np.random.default_rng(seed), n_obstacles=1 + seed % 5)
        planner = ELMPlanner(spec, scene.obstacles)
        plan = planner.plan_to(scene.q0, scene.target)
        assert plan.reason == "" if plan.ok else plan.reason
        if not plan.ok:
            continue
        solved += 1
        np.testing.assert_allclose(plan.q[0], scene.q0)
        np.testing.assert_allclose(plan.ee[-1], scene.target, atol=1e-9)
        assert np.abs(np.diff(plan.q, axis=0)).max() <= planner.max_joint_step + 1e-12
        assert_plan_collision_free(plan.q, spec, scene.obstacles)
    assert solved >= 8


def test_plan_path_follows_line_arc_line(spec: ArmSpec) -> None:
    scene = make_scene("paper-multi", spec, np.random.default_rng(0))
    planner = ELMPlanner(spec, scene.obstacles)
    pts = paths.resample(scene.waypoints, 0.02)
    plan = planner.plan_path(pts)
    assert plan.ok, plan.reason
    assert_plan_collision_free(plan.q, spec, scene.obstacles)
    # Every waypoint is passed exactly by some row.
    d = np.linalg.norm(plan.ee[:, None] - pts[None], axis=2).min(axis=0)
    assert d.max() < 1e-9


@pytest.mark.parametrize("name", ["paper-single", "paper-multi", "narrow"])
def test_fixed_scenes_are_solved(spec: ArmSpec, name: str) -> None:
    scene = make_scene(name, spec, np.random.default_rng(0))
    plan = ELMPlanner(spec, scene.obstacles).plan_to(scene.q0, scene.target)
    assert plan.ok, plan.reason
    assert_plan_collision_free(plan.q, spec, scene.obstacles)


def test_start_in_collision_is_reported(spec: ArmSpec) -> None:
    plan = ELMPlanner(spec, [[0.3, 0.0, 0.05]]).plan_to(np.zeros(6), [0.3, 0.3])
    assert not plan.ok and "q_start" in plan.reason


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"margin": -0.1}, "margin"),
        ({"max_joint_step": 0.0}, "max_joint_step"),
        ({"n_beta": 0}, "n_beta"),
        ({"groups": (4,)}, "group"),
        ({"obstacles": [[0.1, 0.1, -1.0]]}, "obstacles"),
    ],
)
def test_bad_planner_arguments(spec: ArmSpec, kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ELMPlanner(spec, **kwargs)


def test_bad_plan_inputs(spec: ArmSpec) -> None:
    planner = ELMPlanner(spec, None)
    with pytest.raises(ValueError, match="target"):
        planner.configure([np.nan, 0.0])
    with pytest.raises(ValueError, match="q_start"):
        planner.plan_to(np.zeros(5), [0.3, 0.3])
    with pytest.raises(ValueError, match="points"):
        planner.plan_path(np.zeros((3, 3)))


def test_chunked_batch_checks_give_the_unchunked_answer(monkeypatch) -> None:
    import baselines.planner as planner_module

    spec = ArmSpec()
    scene = make_scene("random", spec, np.random.default_rng(3), n_obstacles=5)
    planner = ELMPlanner(spec, scene.obstacles)
    rng = np.random.default_rng(0)
    q_from, q_to, qs = rng.uniform(-1, 1, (40, 6)), rng.uniform(-1, 1, (40, 6)), rng.uniform(-1, 1, (500, 6))
    whole, configs = planner.motion_free_batch(q_from, q_to), planner._config_free(qs)
    monkeypatch.setattr(planner_module, "CHUNK_ENTRIES", 500)  # 11 configurations a chunk
    monkeypatch.setattr(planner_module, "MAX_SAMPLES", 50)
    np.testing.assert_array_equal(planner.motion_free_batch(q_from, q_to), whole)
    chunked = planner._config_free(qs)
    np.testing.assert_array_equal(chunked[0], configs[0])
    np.testing.assert_array_equal(chunked[1], configs[1])
    assert 0 < whole.sum() < whole.size and 0 < configs[0].sum() < configs[0].size
