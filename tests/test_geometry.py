"""Clearance and self-collision against brute-force sampling."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.collision import CollisionChecker
from hrm_gym import ArmSpec
from hrm_gym.collide import motions_free
from hrm_gym.geometry import (
    as_obstacles,
    circles_clear,
    clearance,
    in_collision,
    link_clearances,
    nearest_obstacles,
    points_clearance,
    postures_self_clear,
    segment_segment_distance,
    self_clearance,
    self_clearance_bound,
)
from hrm_gym.kinematics import chain_points, forward


def _dense_link_points(q: np.ndarray, spec: ArmSpec, per_link: int = 400) -> np.ndarray:
    pts = forward(q, spec)
    s = np.linspace(0, 1, per_link)[:, None]
    return np.concatenate([pts[i] + s * (pts[i + 1] - pts[i]) for i in range(spec.n_links)])


def test_clearance_matches_dense_sampling(spec: ArmSpec, rng: np.random.Generator) -> None:
    for _ in range(30):
        q = rng.uniform(-spec.joint_limit, spec.joint_limit, 6)
        obs = np.column_stack((rng.uniform(-0.6, 0.6, (4, 2)), rng.uniform(0.01, 0.08, 4)))
        dense = _dense_link_points(q, spec)
        d = np.linalg.norm(dense[:, None, :] - obs[None, :, :2], axis=2) - obs[:, 2]
        brute = d.min() - spec.link_width / 2
        # Sampling every 0.25 mm overestimates the distance by at most that spacing.
        assert clearance(q, spec, obs) == pytest.approx(brute, abs=3e-4)
        assert clearance(q, spec, obs) <= brute + 1e-12


def test_clearance_batch_shape_and_empty(spec: ArmSpec, rng: np.random.Generator) -> None:
    q = rng.uniform(-1, 1, (3, 5, 6))
    obs = [[0.3, 0.1, 0.05], [0.1, -0.3, 0.02]]
    c = clearance(q, spec, obs)
    assert c.shape == (3, 5)
    assert link_clearances(q, spec, obs).shape == (3, 5, 6, 2)
    np.testing.assert_allclose(c[1, 2], clearance(q[1, 2], spec, obs), rtol=0, atol=1e-15)
    assert np.all(np.isinf(clearance(q, spec, None)))
    assert np.all(np.isinf(clearance(q, spec, np.zeros((0, 3)))))


@pytest.mark.parametrize("n", [2, 6, 30])
def test_one_posture_clearance_matches_batch(n: int, rng: np.random.Generator) -> None:
    # One posture takes a compiled loop; it must agree with the batched path everywhere.
    arm = ArmSpec(n_links=n, link_length=0.6 / n, link_width=0.12 / n)
    q = rng.uniform(-1.5, 1.5, (300, n))
    obs = np.column_stack([rng.uniform(-0.6, 0.6, (2, 2)), rng.uniform(0.02, 0.06, 2)])
    pts = chain_points(q, arm.link_length)
    batch = points_clearance(pts, arm, obs)
    one = np.array([points_clearance(p, arm, obs) for p in pts])
    np.testing.assert_allclose(one, batch, rtol=0, atol=1e-15)
    assert (one < 0).any() and (one > 0).any()  # both sides of contact are exercised


def test_clearance_negative_inside(spec: ArmSpec) -> None:
    # The straight arm runs through a circle centred on it.
    assert clearance(np.zeros(6), spec, [[0.3, 0.0, 0.05]]) == pytest.approx(-0.06)
    assert in_collision(np.zeros(6), spec, [[0.3, 0.0, 0.05]])
    assert not in_collision(np.zeros(6), spec, [[0.3, 0.2, 0.05]])


def test_self_clearance_folded_and_straight(spec: ArmSpec) -> None:
    assert self_clearance(np.zeros(6), spec) == pytest.approx(0.1 - spec.link_width)
    # Six joints at 85 deg turn 510 deg: the chain crosses itself.
    assert self_clearance(np.full(6, spec.joint_limit), spec) < 0
    assert np.isinf(self_clearance(np.zeros(2), ArmSpec(n_links=2)))


def test_self_clearance_matches_dense_sampling(spec: ArmSpec, rng: np.random.Generator) -> None:
    for _ in range(20):
        q = rng.uniform(-spec.joint_limit, spec.joint_limit, 6)
        pts = forward(q, spec)
        s = np.linspace(0, 1, 300)[:, None]
        links = [pts[i] + s * (pts[i + 1] - pts[i]) for i in range(6)]
        brute = min(
            np.linalg.norm(links[i][:, None] - links[j][None], axis=2).min() for i in range(6) for j in range(i + 2, 6)
        )
        assert self_clearance(q, spec) == pytest.approx(brute - spec.link_width, abs=1e-3)


def test_segment_segment_distance_cases() -> None:
    a, b = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    assert segment_segment_distance(a, b, np.array([0.5, -1.0]), np.array([0.5, 1.0])) == 0.0
    assert segment_segment_distance(a, b, np.array([2.0, 1.0]), np.array([3.0, 1.0])) == pytest.approx(np.sqrt(2))
    assert segment_segment_distance(a, b, np.array([0.0, 0.5]), np.array([1.0, 0.5])) == pytest.approx(0.5)


@pytest.mark.parametrize(
    "obstacles",
    [np.zeros((2, 2)), [[0.1, 0.1, -0.05]], [[0.1, 0.1, 0.0]], [[np.nan, 0.1, 0.05]], [[0.1, 0.1]]],
)
def test_bad_obstacles_rejected(spec: ArmSpec, obstacles: object) -> None:
    with pytest.raises(ValueError, match="obstacles"):
        clearance(np.zeros(6), spec, obstacles)
    with pytest.raises(ValueError, match="obstacles"):
        as_obstacles(obstacles)


def test_one_postures_nearest_circles_equal_the_batched_ones() -> None:
    """The compiled loop for one posture gives the batched arithmetic's distances and directions."""
    spec = ArmSpec()
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.uniform(-spec.joint_limit, spec.joint_limit, spec.n_links)
        points = forward(q, spec)
        circles = np.column_stack((rng.uniform(-0.6, 0.6, (7, 2)), rng.uniform(0.01, 0.08, 7)))
        one = nearest_obstacles(points, spec, circles)
        batched = nearest_obstacles(points[None], spec, circles)
        assert np.allclose(one[0], batched[0][0], rtol=0.0, atol=1e-12)
        assert np.allclose(one[1], batched[1][0], rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("n", [3, 6, 12])
def test_postures_self_clear_is_the_bound_then_the_exact_clearance(n: int, rng: np.random.Generator) -> None:
    spec = ArmSpec(n_links=n, link_length=0.6 / n, link_width=min(0.02, 0.3 / n))
    for curl in (0.3, 1.0, 1.5):
        q = rng.uniform(-curl, curl, (40, n))
        points = chain_points(q, spec.link_length)
        for margin in (0.0, 0.25 * spec.link_width, 0.01):
            unsure = self_clearance_bound(q, spec) < margin
            expected = not unsure.any() or bool(self_clearance(q[unsure], spec).min() > margin)
            assert postures_self_clear(q, points, spec.link_length, spec.link_width, margin) == expected
            for row, pts in zip(q[:10], points[:10]):
                alone = bool(self_clearance(row, spec) > margin) or self_clearance_bound(row, spec) >= margin
                assert postures_self_clear(row[None], pts[None], spec.link_length, spec.link_width, margin) == alone


def test_circles_clear_answers_as_the_clearances_do_at_the_margin(spec: ArmSpec, rng: np.random.Generator) -> None:
    # Circles placed so that their clearance from the motion is the margin to within 1e-12 m either way:
    # the boxes that let circles far from a link pass unmeasured must not change a single answer.
    q = np.linspace(rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), 60)
    cand = np.column_stack((rng.uniform(-0.7, 0.7, (400, 2)), rng.uniform(0.01, 0.08, 400)))
    gap = link_clearances(q, spec, cand).min(axis=(0, 1))
    margin = 0.02
    near = cand.copy()
    near[:, 2] += gap - margin + rng.choice([-1e-12, 1e-12], 400)
    for circles in (cand, near[near[:, 2] > 0]):
        expected = link_clearances(q, spec, circles).min(axis=(0, 1)) >= margin
        np.testing.assert_array_equal(circles_clear(q, spec, circles, margin), expected)


@pytest.mark.parametrize("n_links", [6, 12, 30, 64])
def test_free_postures_by_either_test_are_the_same(n_links: int) -> None:
    spec = ArmSpec(n_links, 0.6 / n_links, link_width=min(0.02, 0.3 / n_links))
    rng = np.random.default_rng(n_links)
    for spread in (1.0, 0.4):
        circles = np.column_stack((rng.uniform(-0.6, 0.6, (6, 2)), rng.uniform(0.01, 0.08, 6)))
        checker = CollisionChecker(spec, circles, margin=0.01)
        q = rng.uniform(-1.0, 1.0, (1500, n_links)) * spec.joint_limit * spread
        free = checker.free(q)
        assert 0 < free.sum() < free.size
        np.testing.assert_array_equal(free, checker.postures_free(q)[0])
        room = checker.room(q)
        np.testing.assert_array_equal(room >= 0.0, free)
        finite = np.isfinite(room)
        np.testing.assert_allclose(room[finite], checker.postures_free(q[finite])[1] - checker.margin, atol=1e-12)


@pytest.mark.parametrize("n_links", [12, 30, 64])
def test_probing_long_motions_changes_no_answer(n_links: int) -> None:
    spec = ArmSpec(n_links, 0.6 / n_links, link_width=min(0.02, 0.3 / n_links))
    rng = np.random.default_rng(7)
    circles = np.column_stack((rng.uniform(-0.5, 0.5, (5, 2)), rng.uniform(0.02, 0.07, 5)))
    checker = CollisionChecker(spec, circles, margin=0.01)
    scale = 6.0 / n_links
    q_from = rng.uniform(-1.0, 1.0, (300, n_links)) * scale
    q_to = np.clip(q_from + rng.uniform(-1.5, 1.5, (300, n_links)) * scale, -1.4, 1.4)
    q_from, q_to = q_from[checker.free(q_from)], q_to[checker.free(q_from)]
    args = checker.motion_params()
    dq = q_to - q_from
    travel = np.abs(dq) @ (spec.link_length * np.arange(n_links, 0, -1.0))
    gaps = checker.certified_gap(q_from, q_to)
    probed = motions_free(q_from, dq, travel, gaps, *args, probe=True)
    advanced = motions_free(q_from, dq, travel, gaps, *args, probe=False)
    assert 0 < probed.sum() < probed.size
    np.testing.assert_array_equal(probed, advanced)
