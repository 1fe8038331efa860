"""The ELM planner: collision-free configurations and plans, checked independently."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from baselines import elm
from baselines.planner import ELMPlanner, motion_substeps
from baselines.posture_graph import Search
from hrm_gym import ArmSpec, paths
from hrm_gym.geometry import clearance, pair_gaps, points_pair_clearances, self_clearance
from hrm_gym.kinematics import chain_points, forward, max_point_travel, within_limits
from hrm_gym.scenarios import hard_scene, make_scene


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
        ({"sides": 0}, "sides"),
        ({"bridges": -1}, "bridges"),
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


@pytest.mark.parametrize("n_links", [6, 30, 64])
def test_posture_checks_agree_with_the_geometry(n_links: int) -> None:
    spec = ArmSpec(n_links, 0.6 / n_links, link_width=0.12 / n_links)
    scene = make_scene("random", spec, np.random.default_rng(3), n_obstacles=5)
    checker = ELMPlanner(spec, scene.obstacles).checker
    rng = np.random.default_rng(0)
    qs = rng.uniform(-1, 1, (500, n_links)) * rng.uniform(0.1, 1.4, (500, 1))  # straight to curled up
    qs[:, 0] = rng.uniform(-1.4, 1.4, 500)
    free, clr = checker.postures_free(qs)
    np.testing.assert_allclose(clr, clearance(qs, spec, scene.obstacles), atol=1e-12)
    expected = (clearance(qs, spec, scene.obstacles) >= checker.margin) & (
        self_clearance(qs, spec) >= checker.self_margin
    )
    np.testing.assert_array_equal(free, expected)
    assert 0 < free.sum() < free.size


def _densely_clear(planner: ELMPlanner, q_from: np.ndarray, q_to: np.ndarray, keep: float | None = None) -> bool:
    """An independent check every 0.5 mm of link travel: ``keep`` from the circles (default the
    guaranteed ``margin - link_width / 4``) and no self-contact."""
    spec = planner.spec
    keep = planner.margin - 0.25 * spec.link_width if keep is None else keep
    count = int(np.ceil(float(max_point_travel(q_to - q_from, spec)) / 5e-4)) + 1
    q = q_from + np.linspace(0.0, 1.0, count)[:, None] * (q_to - q_from)
    obstacle = clearance(q, spec, planner.obstacles).min() >= keep - 1e-9
    return bool(obstacle and self_clearance(q, spec).min() >= 0.0)


@pytest.mark.parametrize("n_links", [6, 30])
def test_motion_checks_pass_only_clear_motions(n_links: int) -> None:
    spec = ArmSpec(n_links, 0.6 / n_links, link_width=0.12 / n_links)
    scene = make_scene("random", spec, np.random.default_rng(3), n_obstacles=5)
    planner = ELMPlanner(spec, scene.obstacles)
    rng = np.random.default_rng(0)
    scale = 6.0 / n_links if n_links > 6 else 1.0
    q_from = rng.uniform(-1, 1, (60, n_links)) * scale
    q_to = np.clip(q_from + rng.uniform(-0.6, 0.6, (60, n_links)) * scale, -1.4, 1.4)
    q_to[:, 0] = rng.uniform(-1.4, 1.4, 60)  # swings of the base sweep the circles
    start_free, _ = planner.checker.postures_free(q_from)
    q_from, q_to = q_from[start_free], q_to[start_free]
    passed = planner.checker.motions_free(q_from, q_to)
    assert 0 < passed.sum() < passed.size
    assert all(_densely_clear(planner, a, b) for a, b in zip(q_from[passed], q_to[passed]))
    # A motion that densely touches a circle or itself is never passed.
    assert not any(passed[i] for i in range(passed.size) if not _densely_clear(planner, q_from[i], q_to[i], 0.0))


def test_motion_checks_of_a_curling_arm_pass_only_self_clear_motions() -> None:
    """Links far apart along the chain but close in space: what the relative-travel bound must not miss.

    With that bound 50 times too small, one of these motions passes though it touches itself.
    """
    spec = ArmSpec(30, 0.02, link_width=0.006)
    planner = ELMPlanner(spec, np.zeros((0, 3)))
    rng = np.random.default_rng(1)
    q_from, q_to = rng.uniform(0.1, 0.3, (2, 60, 30))  # spirals of 3-9 rad in all
    start_free = planner.checker.self_free(q_from) & planner.checker.self_free(q_to)
    q_from, q_to = q_from[start_free], q_to[start_free]
    passed = planner.checker.motions_free(q_from, q_to)
    assert 0 < passed.sum() < passed.size
    assert all(_densely_clear(planner, a, b) for a, b in zip(q_from[passed], q_to[passed]))


def test_motion_checks_with_a_self_margin_below_half_a_link_width_never_pass_a_self_contact() -> None:
    """Links allowed within a twentieth of a link width of each other: they must still never touch on the way."""
    spec = ArmSpec(30, 0.02, link_width=0.006)
    planner = ELMPlanner(spec, np.zeros((0, 3)), self_margin=0.05 * spec.link_width)
    rng = np.random.default_rng(2)
    q_from = rng.uniform(0.15, 0.3, (200, 30))  # spirals, their turns a link width or less apart
    q_to = q_from + rng.uniform(-0.2, 0.2, (200, 30))
    start_free = planner.checker.self_free(q_from) & planner.checker.self_free(q_to)
    q_from, q_to = q_from[start_free], q_to[start_free]
    tight = self_clearance(q_from, spec) < 0.5 * spec.link_width
    assert tight.sum() >= 10  # starts the default self margin refuses
    passed = planner.checker.motions_free(q_from, q_to)
    assert passed[tight].sum() >= 5
    assert all(_densely_clear(planner, a, b) for a, b in zip(q_from[passed], q_to[passed]))
    touching = [i for i in range(passed.size) if not _densely_clear(planner, q_from[i], q_to[i], -1.0)]
    assert len(touching) >= 5 and not passed[touching].any()


def test_self_margin_must_be_above_zero() -> None:
    for bad in (0.0, -0.001, float("nan")):
        with pytest.raises(ValueError, match="self_margin"):
            ELMPlanner(ArmSpec(), None, self_margin=bad)


def test_certified_gap_holds_all_along_a_motion() -> None:
    spec = ArmSpec(30, 0.02, link_width=0.006)
    planner = ELMPlanner(spec)
    rng = np.random.default_rng(1)
    q_from, q_to = rng.uniform(-0.3, 0.3, (20, 30)), rng.uniform(-0.3, 0.3, (20, 30))
    gaps = planner.checker.certified_gap(q_from, q_to)
    assert 0 < gaps.min() and gaps.max() < 28
    pair_gap = pair_gaps(30)
    for a, b, g in zip(q_from, q_to, gaps):
        q = a + np.linspace(0.0, 1.0, 200)[:, None] * (b - a)
        d = points_pair_clearances(chain_points(q, spec.link_length), spec)[:, pair_gap <= g]
        assert d.min() >= planner.self_margin


def test_plan_to_tries_coarse_waypoints_first_then_the_direct_motion_then_fine_ones(monkeypatch) -> None:
    planner = ELMPlanner(ArmSpec())
    calls: list[int] = []
    real = planner.plan_path

    def first_two_fail(points, q_start=None, max_skip=0):  # type: ignore[no-untyped-def]
        calls.append(len(points))
        plan = real(points, q_start, max_skip)
        return plan if len(calls) > 2 else dataclasses.replace(plan, ok=False, reason="made to fail")

    monkeypatch.setattr(planner, "plan_path", first_two_fail)
    plan = planner.plan_to(np.array([0.3, 0.2, 0.1, 0.0, 0.0, 0.0]), (0.0, 0.45))
    assert plan.ok and len(calls) == 3
    assert calls[1] == 1  # the goal alone: a straight joint motion
    assert calls[2] >= 2.5 * calls[0]  # the same route, at a third of the spacing


def test_a_route_that_leaves_the_reach_for_longer_than_the_skips_is_not_searched() -> None:
    planner = ELMPlanner(ArmSpec())
    reach = planner.spec.reach
    outside = np.array([[0.5 * reach, 0.0], [1.2 * reach, 0.0], [1.2 * reach, 0.5 * reach], [0.0, 0.5 * reach]])
    assert planner._follow_at(outside, np.zeros(6), planner.waypoint_spacing) is None
    inside = np.array([[0.5 * reach, 0.0], [0.0, 0.5 * reach]])
    assert planner._follow_at(inside, np.zeros(6), planner.waypoint_spacing) is not None


def test_coarse_waypoints_solve_what_fine_ones_solve() -> None:
    spec = ArmSpec(12, 0.05, link_width=0.012)
    for seed in range(4):
        scene = hard_scene(spec, np.random.default_rng(seed), "wrap")
        fine = ELMPlanner(spec, scene.obstacles, margin=0.02, coarse_spacing=0.02).plan_to(scene.q0, scene.target)
        both = ELMPlanner(spec, scene.obstacles, margin=0.02).plan_to(scene.q0, scene.target)
        assert both.ok or not fine.ok


def test_plan_to_fails_fast_where_no_posture_reaching_the_target_is_free(monkeypatch) -> None:
    planner = ELMPlanner(ArmSpec(), np.array([[0.3, 0.0, 0.08]]))  # every posture reaching (0.58, 0) crosses it
    calls: list[int] = []
    real = planner.plan_path

    def counted(points, q_start=None, max_skip=0):  # type: ignore[no-untyped-def]
        calls.append(len(points))
        return real(points, q_start, max_skip)

    monkeypatch.setattr(planner, "plan_path", counted)
    q0 = np.array([1.2, -0.3, -0.3, -0.3, 0.0, 0.0])
    plan = planner.plan_to(q0, (0.58, 0.0))
    assert not plan.ok and "no ELM configuration" in plan.reason
    # With each family (the paper's, then the wider): the approach to refined postures, then the route.
    assert len(calls) <= 4
    np.testing.assert_array_equal(plan.q[0], q0)


def test_refining_moves_a_posture_off_a_circle_and_keeps_its_end_effector() -> None:
    from baselines.nullspace import refine_posture

    spec = ArmSpec()
    q = np.array([0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
    target = forward(q, spec)[-1]
    mid = forward(q, spec)[3]
    circle = np.array([[mid[0] + 0.03, mid[1], 0.03]])  # across link 2 and 3
    before = float(clearance(q, spec, circle))
    refined = refine_posture(q, target, spec, circle, influence=0.05)
    assert before < 0 < float(clearance(refined, spec, circle))
    assert np.linalg.norm(forward(refined, spec)[-1] - target) < 1e-4
    assert np.all(np.abs(refined) <= spec.joint_limit)


def test_plan_to_reaches_a_target_no_posture_of_the_family_reaches_free() -> None:
    """A wrap scene of 6 links whose target only postures outside the uniform-beta family reach with the margin."""
    spec = ArmSpec()
    scene = hard_scene(spec, np.random.default_rng(3), "wrap")
    planner = ELMPlanner(spec, scene.obstacles, margin=0.02)
    assert not planner._reachable(scene.target)
    plan = planner.plan_to(scene.q0, scene.target)
    assert plan.ok
    assert np.linalg.norm(plan.ee[-1] - scene.target) < 1e-3
    assert all(_densely_clear(planner, a, b) for a, b in zip(plan.q[:-1], plan.q[1:]))


#: Two scenes of another generator (6 links, 6-7 circles of 2-7 cm) that the paper's postures alone do not solve.
_BRIDGED = (
    [[0.3434, 0.3051, 0.0511], [-0.2829, 0.2533, 0.0506], [-0.1036, 0.4553, 0.0693], [0.252, -0.157, 0.0417],
     [0.1308, -0.1744, 0.0376], [0.1173, 0.4683, 0.0629], [-0.1599, 0.2726, 0.036]],
    [-0.0013, -0.0427, -0.1376, 0.0861, -0.067, -0.1336],
    [-0.1415, -0.029],
)  # fmt: skip
_SIDED = (
    [[-0.0952, 0.362, 0.0563], [-0.181, 0.3444, 0.0492], [-0.2346, 0.243, 0.0366], [-0.0396, -0.4483, 0.0446],
     [0.2944, 0.2133, 0.0367], [0.2622, 0.158, 0.0284]],
    [0.0012, 0.0769, 0.1021, -0.1363, 0.1489, -0.0525],
    [0.0539, 0.354],
)  # fmt: skip


def test_side_patterns_start_with_the_papers_and_keep_the_first_link() -> None:
    from baselines.postures import side_patterns

    assert side_patterns(3, 1) == [(1.0, 1.0, 1.0)]
    for m in (2, 3, 6, 15):
        patterns = side_patterns(m, 8)
        assert patterns[0] == (1.0,) * m and len(set(patterns)) == len(patterns) <= 8
        assert all(p[0] == 1.0 and len(p) == m for p in patterns)
    assert len(side_patterns(3, 99)) == 4  # every pattern of three links with the first on +1


def test_wider_family_solves_where_every_link_bent_one_way_does_not() -> None:
    spec = ArmSpec()
    obstacles, q0, target = (np.array(a) for a in _SIDED)
    paper = ELMPlanner(spec, obstacles, margin=0.02, sides=1, bridges=0).plan_to(q0, target)
    wide = ELMPlanner(spec, obstacles, margin=0.02, sides=8, bridges=0).plan_to(q0, target)
    assert not paper.ok and wide.ok
    assert np.linalg.norm(wide.ee[-1] - target) < 1e-3
    assert_plan_collision_free(wide.q, spec, obstacles)
    assert wide.min_clearance >= 0.02 - 0.25 * spec.link_width


def test_a_search_bridges_a_waypoint_with_a_refined_posture() -> None:
    spec = ArmSpec()
    obstacles, q0, target = (np.array(a) for a in _BRIDGED)
    plain = ELMPlanner(spec, obstacles, margin=0.02, sides=1, bridges=0).plan_to(q0, target)
    bridged = ELMPlanner(spec, obstacles, margin=0.02, sides=1).plan_to(q0, target)
    assert not plain.ok and bridged.ok
    assert np.linalg.norm(bridged.ee[-1] - target) < 1e-3
    assert_plan_collision_free(bridged.q, spec, obstacles)


def test_joint_search_plans_where_every_route_fails(curled_12: dict[str, np.ndarray]) -> None:
    from hrm_gym.soak import arm_for

    spec = arm_for(12)
    scene = curled_12
    alone = ELMPlanner(spec, scene["obstacles"], margin=0.02, max_joint_step=0.05)
    assert not alone.joint_search and not alone.plan_to(scene["q0"], scene["target"]).ok
    planner = ELMPlanner(spec, scene["obstacles"], margin=0.02, max_joint_step=0.05, joint_search=True)
    plan = planner.plan_to(scene["q0"], scene["target"])
    assert plan.ok and plan.reason == ""
    np.testing.assert_allclose(plan.q[0], scene["q0"])
    np.testing.assert_allclose(forward(plan.q[-1], spec)[-1], scene["target"], atol=1e-6)
    assert np.abs(np.diff(plan.q, axis=0)).max() <= 0.05 + 1e-12
    assert planner.checker.motions_free(plan.q[:-1], plan.q[1:]).all()
    assert_plan_collision_free(plan.q, spec, scene["obstacles"])
    again = ELMPlanner(spec, scene["obstacles"], margin=0.02, max_joint_step=0.05, joint_search=True)
    np.testing.assert_array_equal(again.plan_to(scene["q0"], scene["target"]).q, plan.q)  # seeded: the same plan
    with pytest.raises(ValueError, match="joint_search"):
        ELMPlanner(spec, scene["obstacles"], joint_search="yes")  # type: ignore[arg-type]


def test_joint_plan_goes_through_joint_space_alone(curled_12: dict[str, np.ndarray]) -> None:
    from hrm_gym.soak import arm_for

    spec, scene = arm_for(12), curled_12
    planner = ELMPlanner(spec, scene["obstacles"], margin=0.02, max_joint_step=0.05)
    plan = planner.joint_plan(scene["q0"], scene["target"])  # without joint_search too
    assert plan.ok and plan.reason == ""
    np.testing.assert_allclose(plan.q[0], scene["q0"])
    np.testing.assert_allclose(forward(plan.q[-1], spec)[-1], scene["target"], atol=1e-6)
    assert np.abs(np.diff(plan.q, axis=0)).max() <= 0.05 + 1e-12
    assert_plan_collision_free(plan.q, spec, scene["obstacles"])
    far = planner.joint_plan(scene["q0"], [2.0, 0.0])
    assert not far.ok and "beyond the arm's reach" in far.reason
    with pytest.raises(ValueError, match="q_start"):
        planner.joint_plan(np.full(12, 2.0), scene["target"])


def test_connect_joins_start_and_goals_by_free_motions(spec: ArmSpec) -> None:
    from baselines.collision import CollisionChecker
    from baselines.joint_search import connect

    wall = np.array([[0.3, 0.0, 0.06]])
    checker = CollisionChecker(spec, wall, margin=0.01)
    q0 = np.r_[-1.2, np.zeros(5)]
    goal = np.r_[1.2, np.zeros(5)]  # the straight motion sweeps the arm through the circle
    assert not checker.motions_free(q0, goal)[0]
    keys = connect(checker, q0, goal[None], np.random.default_rng(3))
    assert keys is not None and keys.shape[0] > 2
    np.testing.assert_array_equal(keys[0], q0)
    np.testing.assert_array_equal(keys[-1], goal)
    assert checker.motions_free(keys[:-1], keys[1:]).all()
    assert np.all(within_limits(keys, spec))
    np.testing.assert_array_equal(connect(checker, q0, goal[None], np.random.default_rng(3)), keys)
    assert connect(checker, q0, np.zeros((0, 6)), np.random.default_rng(0)) is None
    open_goal = np.r_[-1.0, np.zeros(5)]
    np.testing.assert_array_equal(connect(checker, q0, open_goal[None], np.random.default_rng(0)), [q0, open_goal])


def test_shorten_keeps_the_ends_and_free_motions_and_never_lengthens_a_joint(spec: ArmSpec) -> None:
    from baselines.collision import CollisionChecker
    from baselines.joint_search import connect, shorten

    wall = np.array([[0.3, 0.0, 0.06]])
    checker = CollisionChecker(spec, wall, margin=0.01)
    q0, goal = np.r_[-1.2, np.zeros(5)], np.r_[1.2, np.zeros(5)]
    keys = connect(checker, q0, goal[None], np.random.default_rng(3))
    assert keys is not None
    short = shorten(checker, keys, np.random.default_rng(0))
    np.testing.assert_array_equal(short[0], q0)
    np.testing.assert_array_equal(short[-1], goal)
    assert checker.motions_free(short[:-1], short[1:]).all()
    travel = np.abs(np.diff(keys, axis=0)).sum(axis=0)
    assert np.all(np.abs(np.diff(short, axis=0)).sum(axis=0) <= travel + 1e-12)
    assert np.abs(np.diff(short, axis=0)).max(axis=1).sum() < np.abs(np.diff(keys, axis=0)).max(axis=1).sum()
    detour = np.array([q0, np.r_[-0.6, 0.5, np.zeros(4)], np.r_[-0.3, -0.5, np.zeros(4)], np.r_[-0.7, np.zeros(5)]])
    np.testing.assert_array_equal(shorten(checker, detour, np.random.default_rng(0)), detour[[0, -1]])


#: Twelve links among eight circles, with a target that no posture of either family reaches
#: free of them, nor a null-space refinement of one.
_ADJUSTED_SCENE = (
    np.array(
        [
            [-0.2945, 0.4011, 0.0496],
            [-0.2803, 0.3465, 0.0664],
            [0.2182, -0.1762, 0.0332],
            [-0.1154, -0.1848, 0.0524],
            [-0.2933, -0.45, 0.0538],
            [-0.3365, -0.0812, 0.0418],
            [0.4738, -0.0722, 0.0291],
            [-0.1539, -0.2177, 0.0659],
        ]
    ),  # fmt: skip
    np.array([-0.3846, -0.0066]),
)


def test_a_beta_per_equivalent_link_reaches_what_the_family_cannot() -> None:
    spec = ArmSpec(n_links=12, link_length=0.05, link_width=0.01)
    obstacles, target = _ADJUSTED_SCENE
    planner = ELMPlanner(spec, obstacles, margin=0.01)
    for family in (planner.family, planner._wide[0] if planner._wide else planner.family):
        q, ok = family.layer(*target)
        assert not planner.checker.postures_free(q[ok])[0].any()
    assert planner.refined_goals(target).shape[0] == 0
    adjusted = planner.adjusted(target)
    assert adjusted.shape[0] > 0
    assert np.all(within_limits(adjusted, spec))
    np.testing.assert_allclose(
        chain_points(adjusted, spec.link_length)[:, -1], np.broadcast_to(target, (len(adjusted), 2)), atol=1e-9
    )
    assert clearance(adjusted, spec, obstacles).min() >= 0.01
    assert self_clearance(adjusted, spec).min() >= 0.0
    plan = planner.configure(target)
    assert plan.ok and clearance(plan.q, spec, obstacles).min() >= 0.01


def test_an_arm_of_a_prime_number_of_links_searches_mixed_groups_first() -> None:
    spec = ArmSpec(13, 0.6 / 13, link_width=0.12 / 13)
    planner = ELMPlanner(spec, np.array([[0.3, 0.1, 0.04]]), margin=0.01)
    family = planner.family
    assert [tuple(g.sizes) for g, _ in family.tiers[0]] == [(2, 2, 2, 2, 2, 3), (3, 3, 3, 2, 2)]
    arcs = sum(g.beta.size for g, _ in family.layer_grids if not isinstance(g, elm.MixedGrid))
    q, ok = family.layer(0.2, 0.35)
    assert q.shape[0] > arcs and ok[arcs:].sum() > 0
    one_by_one = [g.solve(0.2, 0.35) for g, _ in family.mixed_grids]  # solved together, the same postures
    np.testing.assert_array_equal(ok[arcs:], np.concatenate([sol.ok for sol in one_by_one]))
    np.testing.assert_array_equal(q[arcs:][ok[arcs:]], np.concatenate([sol.q[sol.ok] for sol in one_by_one]))
    np.testing.assert_allclose(forward(q[ok], spec)[:, -1], np.broadcast_to([0.2, 0.35], (int(ok.sum()), 2)), atol=1e-9)
    points = np.array([[0.2, 0.35], [0.1, -0.4]])
    q_all, ok_all = family.layers(points)
    np.testing.assert_array_equal(q_all[0][ok], q[ok])
    plan = planner.plan_to(np.zeros(13), [0.1, -0.4])
    assert plan.ok
    assert all(_densely_clear(planner, a, b) for a, b in zip(plan.q[:-1], plan.q[1:]))
    assert "mixed groups" in planner._no_config_reason([0.59, 0.0])


def test_rows_through_keyframes_pass_every_key_in_steps_of_at_most_max_joint_step() -> None:
    planner = ELMPlanner(ArmSpec(), max_joint_step=0.05)
    keys = np.random.default_rng(3).uniform(-1.0, 1.0, (7, 6))
    keys[3] = keys[2]  # a key repeated: one row still
    rows = planner._through(keys)
    expected = [keys[0]]
    for a, b in zip(keys[:-1], keys[1:]):
        count = max(1, int(np.ceil(np.abs(b - a).max() / 0.05 - 1e-12)))
        expected.extend(a + np.arange(1, count + 1)[:, None] / count * (b - a))
    np.testing.assert_array_equal(rows, np.array(expected))
    assert np.abs(np.diff(rows, axis=0)).max() <= 0.05 + 1e-12
    ends = np.concatenate(([0], np.cumsum(planner._steps(keys))))
    np.testing.assert_allclose(rows[ends], keys, rtol=0.0, atol=1e-12)
    assert planner._through(keys[:1]).shape == (1, 6)


def test_plan_to_searches_again_with_every_posture_change_where_the_lazy_searches_fail(monkeypatch) -> None:
    planner = ELMPlanner(ArmSpec(), obstacles=[[0.4, 0.1, 0.05]])
    calls: list[bool] = []
    for graph in (planner.graph, planner._wide[1]):  # type: ignore[index]
        real = graph._search

        def lazy_fails(pts, q0, max_skip, bridges, lazy, real=real):  # type: ignore[no-untyped-def]
            calls.append(lazy)
            found = real(pts, q0, max_skip, bridges, lazy)
            return Search(found.keyframes, False, "made to fail", left_out=True) if lazy else found

        monkeypatch.setattr(graph, "_search", lazy_fails)
    plan = planner.plan_to(np.array([0.3, 0.2, 0.1, 0.0, 0.0, 0.0]), (0.1, 0.5))
    assert plan.ok
    assert True in calls and calls[-1] is False and calls.index(False) > 0


def test_a_path_search_keeps_the_lazy_result_where_it_succeeds() -> None:
    planner = ELMPlanner(ArmSpec(), obstacles=[[0.4, 0.1, 0.05]])
    pts = paths.resample(paths.line((0.5, 0.2), (0.2, 0.5)), 0.05)
    lazy = planner.graph.search(pts, None, 0, lazy=True)
    full = planner.graph.search(pts, None, 0, lazy=False)
    either = planner.graph.search(pts, None, 0)
    assert lazy.ok and full.ok and either.ok
    assert [w for _, w in either.keyframes] == [w for _, w in lazy.keyframes]
