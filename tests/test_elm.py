"""ELM inverse kinematics: round trips, paper eq. (3), limits and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import elm
from hrm_gym import ArmSpec
from hrm_gym.kinematics import forward, within_limits

CASES = [(6, 2), (6, 3), (12, 2), (12, 3), (12, 4), (30, 3), (30, 5)]


def _arm(n: int) -> ArmSpec:
    return ArmSpec(n_links=n, link_length=0.6 / n, link_width=min(0.02, 0.3 / n))


def _random_queries(spec: ArmSpec, k: int, rng: np.random.Generator, size: int = 500):
    r = rng.uniform(0.05, 1.0, size) * spec.reach
    a = rng.uniform(-math.pi, math.pi, size)
    targets = np.column_stack((r * np.cos(a), r * np.sin(a)))
    beta = rng.uniform(-1, 1, size) * elm.beta_range(spec, k)
    elbow = rng.choice([-1, 1], size)
    return targets, beta, elbow


@pytest.mark.parametrize(("n", "k"), CASES)
def test_round_trip_batch_and_scalar(n: int, k: int, rng: np.random.Generator) -> None:
    spec = _arm(n)
    targets, beta, elbow = _random_queries(spec, k, rng)
    q, ok = elm.solve_batch(targets, spec, k, beta, elbow)
    assert q.shape == (500, n) and ok.shape == (500,)
    assert ok.sum() >= 25, "too few reachable queries to test anything"
    np.testing.assert_allclose(forward(q[ok], spec)[:, -1], targets[ok], atol=1e-9)
    assert np.all(within_limits(q[ok], spec))
    for i in range(60):
        res = elm.solve(targets[i], spec, k, beta[i], int(elbow[i]))
        assert res.ok == ok[i]
        if res.ok:
            np.testing.assert_allclose(res.q, q[i], atol=1e-12)
            assert res.reason == ""
        else:
            assert res.reason


@pytest.mark.parametrize("beta", [0.0, 0.2, -0.3, 0.7])
@pytest.mark.parametrize("elbow", [1, -1])
def test_paper_equation_3(spec: ArmSpec, beta: float, elbow: int) -> None:
    res = elm.solve([0.42, 0.12], spec, group=2, beta=beta, elbow=elbow)
    q, th, al = res.q, res.theta, res.alpha
    assert q[0] == pytest.approx(al + beta, abs=1e-12)
    for j in (1, 3, 5):
        assert q[j] == pytest.approx(-2 * beta, abs=1e-12)
    for j in (2, 4):
        assert q[j] == pytest.approx(2 * beta - th, abs=1e-12)
    # Paper eq. (1): three equivalent links of length 2 l0 cos(beta) at alpha, alpha - theta, alpha - 2 theta.
    length = 2 * 0.1 * math.cos(beta)
    x = sum(length * math.cos(al - j * th) for j in range(3))
    y = sum(length * math.sin(al - j * th) for j in range(3))
    assert (x, y) == pytest.approx((0.42, 0.12), abs=1e-12)


def test_chord_lengths_closed_forms(spec: ArmSpec) -> None:
    b = np.linspace(-0.7, 0.7, 9)
    np.testing.assert_allclose(elm.chord_length(spec, 2, b), 2 * 0.1 * np.cos(b), atol=1e-15)
    np.testing.assert_allclose(elm.chord_length(spec, 3, b), 0.1 * (1 + 2 * np.cos(b)), atol=1e-15)
    # k = 2: the middle vertex leaves the chord by l0 sin(beta).
    np.testing.assert_allclose(elm.chord_deviation(spec, 2, b), 0.1 * np.abs(np.sin(b)), atol=1e-15)


def test_chord_deviation_bounds_real_links(spec: ArmSpec, rng: np.random.Generator) -> None:
    checked = 0
    for k in (2, 3):
        for beta, elbow in zip(rng.uniform(-1, 1, 20) * elm.beta_range(spec, k), [1, -1] * 10):
            res = elm.solve([0.3, 0.2], spec, k, beta, elbow)
            if not res.ok:
                continue
            checked += 1
            pts = forward(res.q, spec)
            dev = elm.chord_deviation(spec, k, beta)
            for g in range(6 // k):
                a, b = pts[g * k], pts[(g + 1) * k]
                u = (b - a) / np.linalg.norm(b - a)
                rel = pts[g * k : (g + 1) * k + 1] - a
                off = np.abs(u[0] * rel[:, 1] - u[1] * rel[:, 0])
                assert off.max() <= dev + 1e-12
    assert checked >= 5, "too few betas reach the target to test the bound"


def test_elbows_are_mirror_solutions(spec: ArmSpec) -> None:
    up, down = elm.solve([0.4, 0.0], spec, 2, 0.1, 1), elm.solve([0.4, 0.0], spec, 2, 0.1, -1)
    assert up.ok and down.ok
    assert up.theta == pytest.approx(-down.theta)


def test_unreachable_gives_reason_not_exception(spec: ArmSpec) -> None:
    far = elm.solve([2.0, 0.0], spec)
    assert not far.ok and "out of reach" in far.reason
    assert np.all(np.isnan(far.q))
    # Pointing backwards needs q[0] far beyond 85 deg.
    back = elm.solve([-0.5, 0.01], spec)
    assert not back.ok and "limit" in back.reason
    q, ok = elm.solve_batch([[2.0, 0.0], [0.4, 0.1]], spec)
    assert ok.tolist() == [False, True]


def test_group_sizes_one_and_n(spec: ArmSpec) -> None:
    for k in (1, 6):
        res = elm.solve([0.5, 0.05], spec, group=k)
        assert res.ok
        np.testing.assert_allclose(forward(res.q, spec)[-1], [0.5, 0.05], atol=1e-12)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda s: elm.solve([0.3, 0.1], s, group=4), "group"),
        (lambda s: elm.solve([0.3, 0.1], s, group=0), "group"),
        (lambda s: elm.solve([float("nan"), 0.1], s), "target"),
        (lambda s: elm.solve([0.3, 0.1, 0.0], s), "target"),
        (lambda s: elm.solve([0.3, 0.1], s, beta=float("inf")), "beta"),
        (lambda s: elm.solve([0.3, 0.1], s, elbow=0), "elbow"),
        (lambda s: elm.solve_batch(np.zeros((3, 3)), s), "targets"),
        (lambda s: elm.solve_batch([[np.nan, 0.0]], s), "targets"),
        (lambda s: elm.solve_batch(np.zeros((3, 2)), s, beta=np.zeros(2)), "beta"),
        (lambda s: elm.solve_batch(np.zeros((3, 2)), s, group=5), "group"),
    ],
)
def test_bad_input(spec: ArmSpec, call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call(spec)


@pytest.mark.parametrize(("n", "k"), [(6, 2), (6, 3), (12, 3), (12, 4), (30, 2)])
def test_sides_bend_each_equivalent_link_its_own_way_and_still_reach(n: int, k: int) -> None:
    spec = _arm(n)
    m = n // k
    beta, elbow = np.linspace(-0.9, 0.9, 7), np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
    target = np.array([[0.31], [0.12]]), np.array([[0.18], [-0.22]])
    paper = elm.ELMGrid(spec, k, beta, elbow).solve(*target)
    for sides in (np.where(np.arange(m) % 2 == 0, 1.0, -1.0), np.r_[np.ones(m - 1), -1.0]):
        sol = elm.ELMGrid(spec, k, beta, elbow, sides).solve(*target)
        reached = sol.code == 0
        assert reached.any()
        ee = np.array([forward(q, spec)[-1] for q in sol.q[reached]])
        goal = np.column_stack([np.broadcast_to(t, reached.shape)[reached] for t in target])
        np.testing.assert_allclose(ee, goal, atol=1e-9)
        # The same chords (alpha, theta, length) as the paper's posture; the real links on their own side.
        np.testing.assert_array_equal(sol.theta, paper.theta)
        np.testing.assert_array_equal(sol.alpha, paper.alpha)
        within = sol.q[..., 1:k]  # inside the first group: the same side as the paper's
        np.testing.assert_allclose(within, paper.q[..., 1:k])
        flipped = int(np.flatnonzero(sides < 0)[0])
        np.testing.assert_allclose(sol.q[..., flipped * k + 1], -paper.q[..., flipped * k + 1])
        assert np.all(within_limits(sol.q[sol.ok], spec))
    same = elm.ELMGrid(spec, k, beta, elbow, np.ones(m)).solve(*target)
    np.testing.assert_array_equal(same.q, paper.q)
    np.testing.assert_array_equal(same.ok, paper.ok)


def test_sides_must_be_one_sign_per_equivalent_link() -> None:
    spec = _arm(6)
    with pytest.raises(ValueError, match="sides must be 3 signs"):
        elm.ELMGrid(spec, 2, 0.3, 1.0, [1.0, -1.0])
    with pytest.raises(ValueError, match="sides must be 3 signs"):
        elm.ELMGrid(spec, 2, 0.3, 1.0, [1.0, 0.5, -1.0])


@pytest.mark.parametrize(("n", "sides"), [(6, 1), (6, 3), (12, 2), (30, 3), (64, 2)])
def test_packed_grids_solve_as_each_grid_does(n: int, sides: int, rng: np.random.Generator) -> None:
    """The compiled solve of a posture family's grids gives each grid's postures and ``ok``, for arrays and floats."""
    from baselines.postures import PostureFamily

    spec = ArmSpec(n_links=n, link_length=0.6 / n, link_width=0.12 / n)
    family = PostureFamily(spec, tuple(k for k in (2, 3, 1, 4, 5, 8, 16, n) if n % k == 0), 9, sides)
    grids = [grid for grid, _ in family.layer_grids]
    points = rng.uniform(-1.1, 1.1, (100, 2)) * spec.reach
    points[0], points[1] = (0.0, 0.0), (spec.reach, 0.0)  # the base and the full stretch
    q, ok = family.layers(points)
    sols = [g.solve(points[:, :1], points[:, 1:]) for g in grids]
    np.testing.assert_array_equal(ok, np.concatenate([s.ok for s in sols], axis=1))
    np.testing.assert_allclose(q, np.concatenate([s.q for s in sols], axis=1), rtol=0.0, atol=1e-12)
    assert 0.0 < ok.mean() < 1.0
    for x, y in points[:20]:
        q1, ok1 = family.layer(float(x), float(y))
        one = [g.solve(float(x), float(y)) for g in grids]
        np.testing.assert_array_equal(ok1, np.concatenate([s.ok for s in one]))
        np.testing.assert_allclose(q1, np.concatenate([s.q for s in one]), rtol=0.0, atol=1e-12)
    with pytest.raises(ValueError, match="grids"):
        elm.PackedGrids([])


@pytest.mark.parametrize("n,k", [(6, 2), (6, 3), (12, 4), (30, 3), (64, 2)])
def test_profile_of_equal_betas_is_the_uniform_posture(n: int, k: int, rng: np.random.Generator) -> None:
    spec = _arm(n)
    compared = 0
    for _ in range(60):
        beta = float(rng.uniform(-0.9, 0.9) * elm.beta_range(spec, k))
        r, phi = rng.uniform(0.1, 0.95) * spec.reach, rng.uniform(-math.pi, math.pi)
        target, elbow = (r * math.cos(phi), r * math.sin(phi)), int(rng.choice([-1, 1]))
        uniform = elm.solve(target, spec, k, beta, elbow)
        q, ok = elm.solve_profile(target, spec, k, np.full(n // k, beta), elbow)
        assert ok == uniform.ok
        if ok:
            compared += 1
            np.testing.assert_allclose(q, uniform.q, atol=1e-12)
    assert compared > 5


@pytest.mark.parametrize("n,k", [(6, 2), (12, 3), (30, 2), (64, 4)])
def test_profile_reaches_its_target_within_the_limits(n: int, k: int, rng: np.random.Generator) -> None:
    spec, m = _arm(n), n // k
    bound = elm.beta_range(spec, k)
    reached = 0
    for _ in range(80):
        betas = np.clip(rng.uniform(-0.6, 0.6) * bound + rng.normal(0.0, 0.1, m), -bound, bound)
        r, phi = rng.uniform(0.1, 0.95) * spec.reach, rng.uniform(-math.pi, math.pi)
        target = np.array([r * math.cos(phi), r * math.sin(phi)])
        q, ok = elm.solve_profile(target, spec, k, betas, int(rng.choice([-1, 1])))
        if ok:
            reached += 1
            assert within_limits(q, spec)
            np.testing.assert_allclose(forward(q, spec)[-1], target, atol=1e-12)
            np.testing.assert_allclose(q[1:k], -2.0 * betas[0] / (k - 1), atol=1e-15)  # inside group 0
    assert reached > 10


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"group": 2, "betas": [0.1, 0.2]}, "betas must be 3"),
        ({"group": 2, "betas": [0.1, 0.2, 9.0]}, "within"),
        ({"group": 2, "betas": [0.1, float("nan"), 0.2]}, "finite"),
        ({"group": 1, "betas": [0.0] * 6}, "at least 2"),
        ({"group": 6, "betas": [0.1]}, "at least two equivalent links"),
    ],
)
def test_profile_bad_input(spec: ArmSpec, kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        elm.solve_profile([0.3, 0.1], spec, **kwargs)


def test_mixed_patterns_make_up_arms_that_no_group_of_2_or_3_divides() -> None:
    assert elm.mixed_patterns(13) == [(2, 2, 2, 2, 2, 3), (3, 3, 3, 2, 2)]
    assert elm.mixed_patterns(31) == [(2,) * 14 + (3,), (3,) * 9 + (2, 2)]
    assert elm.mixed_patterns(25) == [(2,) * 11 + (3,), (3,) * 7 + (2, 2)]
    for n in (4, 6, 9, 12, 30, 64):
        assert elm.mixed_patterns(n) == []
    for n in (5, 7, 11, 13, 25, 31, 49):
        assert all(sum(sizes) == n and set(sizes) <= {2, 3} for sizes in elm.mixed_patterns(n))


@pytest.mark.parametrize("n", [13, 31])
def test_mixed_groups_reach_their_target_within_the_limits(n: int, rng: np.random.Generator) -> None:
    spec = ArmSpec(n, 0.6 / n, link_width=0.12 / n)
    for sizes in elm.mixed_patterns(n):
        bound = elm.mixed_beta_range(spec, sizes) * (1.0 - 1e-9)
        beta = np.repeat(np.linspace(-bound, bound, 9), 2)
        sides = np.where(np.arange(len(sizes)) % 2 == 0, 1.0, -1.0)
        for grid in (elm.MixedGrid(spec, sizes, beta, np.tile([1.0, -1.0], 9)),
                     elm.MixedGrid(spec, sizes, beta, np.tile([1.0, -1.0], 9), sides)):  # fmt: skip
            for target in rng.uniform(-0.45, 0.45, (5, 2)):
                sol = grid.solve(target[0], target[1])
                assert sol.ok.any()
                q = sol.q[sol.ok]
                np.testing.assert_allclose(forward(q, spec)[:, -1], np.broadcast_to(target, (q.shape[0], 2)), atol=1e-9)
                assert within_limits(q, spec).all()
                first = 0
                for k in sizes:  # every real link at beta to its chord: equal joints inside a group
                    inner = q[:, first + 1 : first + k]
                    np.testing.assert_allclose(inner, np.repeat(inner[:, :1], k - 1, axis=1), atol=1e-12)
                    first += k


def test_mixed_groups_of_one_size_are_the_profile_of_equal_betas() -> None:
    spec = ArmSpec(12, 0.05, link_width=0.01)
    grid = elm.MixedGrid(spec, (2,) * 6, np.array([0.3, 0.3, -0.2, -0.2]), np.array([1.0, -1.0, 1.0, -1.0]))
    q, ok = grid.solve_many([0.3], [0.2])
    betas = np.repeat([[0.3] * 6, [-0.2] * 6], 2, axis=0)
    q_ref, ok_ref = elm.solve_profiles(np.array([0.3]), np.array([0.2]), spec, 2, betas, grid.elbow)
    np.testing.assert_array_equal(ok[0], ok_ref)
    np.testing.assert_allclose(q[0][ok_ref], q_ref[ok_ref], atol=1e-12)


def test_mixed_groups_must_make_up_the_arm() -> None:
    spec = ArmSpec(13, 0.05, link_width=0.01)
    for sizes in ((2, 2, 2, 2, 2, 2), (13,), (1, 12)):
        with pytest.raises(ValueError, match="sizes"):
            elm.MixedGrid(spec, sizes, np.zeros(2), np.array([1.0, -1.0]))
