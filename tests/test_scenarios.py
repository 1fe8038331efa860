"""The hard scene families: each has its defining property and a witness that certifies it solvable."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.evaluate import ARMS
from hrm_gym import ArmSpec
from hrm_gym.geometry import clearance, link_clearances, segment_circle_distance, self_clearance, self_clearance_bound
from hrm_gym.kinematics import chain_points, max_point_travel, within_limits
from hrm_gym.scenarios import HARD_FAMILIES, certificate_clearance, hard_scene, make_scene


def _arm(n: int) -> ArmSpec:
    a = ARMS[n]
    return ArmSpec(a["n_links"], a["link_length"], link_width=a["link_width"])


def _assert_certified(scene, spec: ArmSpec, max_steps: int | None = 100) -> None:
    witness = scene.witness
    assert witness is not None
    np.testing.assert_allclose(witness[0], scene.q0)
    np.testing.assert_allclose(chain_points(witness[-1], spec.link_length)[-1], scene.target, atol=1e-9)
    assert np.all(within_limits(witness, spec))
    steps = sum(int(np.ceil(np.abs(b - a).max() / 0.05)) for a, b in zip(witness[:-1], witness[1:]))
    assert max_steps is None or steps <= max_steps
    obstacle, self_ = certificate_clearance(scene, spec)
    assert obstacle > 0.01 and self_ > 0.0


def _assert_family(scene, spec: ArmSpec) -> None:
    start = chain_points(scene.q0, spec.link_length)[-1]
    if scene.name == "clutter":
        assert len(scene.obstacles) >= 6
    elif scene.name == "gap":
        assert len(scene.obstacles) >= 2
    elif scene.name == "wrap":
        d = segment_circle_distance(start[None], scene.target[None], scene.obstacles)[0]
        assert (d < 0).any()  # the straight end-effector line runs into a circle
    elif scene.name == "behind":
        assert scene.target[0] < -0.1 * spec.reach
    elif scene.name == "scatter":
        assert 1 <= len(scene.obstacles) <= 12
        direct = np.linspace(scene.q0, scene.witness[-1], 400)
        assert clearance(direct, spec, scene.obstacles).min() < 0.025 * spec.reach / 0.6  # the straight move is blocked
    else:
        assert 1 <= len(scene.obstacles) <= 5 if scene.name == "curled" else len(scene.obstacles) >= 7
    if scene.name in ("curled", "dense", "scatter"):
        assert 0.15 * spec.reach <= np.hypot(*scene.target) <= 0.95 * spec.reach
        scale = spec.reach / 0.6
        assert np.all((scene.obstacles[:, 2] >= 0.01 * scale - 1e-12) & (scene.obstacles[:, 2] <= 0.08 * scale))


def test_curled_starts_and_near_targets_are_drawn() -> None:
    spec = _arm(6)
    scenes = [hard_scene(spec, np.random.default_rng(seed), "curled") for seed in range(12)]
    assert max(np.abs(s.q0).max() for s in scenes) > 0.8 * spec.joint_limit  # not the small-angle starts
    assert min(np.hypot(*s.target) for s in scenes) < 0.4 * spec.reach  # targets near the base, the arm curled


@pytest.mark.parametrize("n_links", [6, 12])
@pytest.mark.parametrize("family", HARD_FAMILIES)
def test_hard_scenes_are_certified_and_of_their_family(family: str, n_links: int) -> None:
    spec = _arm(n_links)
    for seed in range(3):
        scene = hard_scene(spec, np.random.default_rng(seed), family)
        assert scene.name == family and len(scene.obstacles) <= 12
        _assert_certified(scene, spec)
        _assert_family(scene, spec)


@pytest.mark.slow
@pytest.mark.parametrize("n_links", [30, 64])
@pytest.mark.parametrize("family", HARD_FAMILIES)
def test_long_arm_hard_scenes_are_certified(family: str, n_links: int) -> None:
    spec = _arm(n_links)
    scene = hard_scene(spec, np.random.default_rng(0), family)
    _assert_certified(scene, spec)
    _assert_family(scene, spec)


def test_hard_scenes_respect_max_obstacles_and_refuse_unknown_families() -> None:
    spec = _arm(6)
    assert len(hard_scene(spec, np.random.default_rng(0), "clutter", max_obstacles=5).obstacles) == 5
    with pytest.raises(ValueError, match="family"):
        hard_scene(spec, np.random.default_rng(0), "maze")


def test_random_scenes_carry_their_witness() -> None:
    spec = _arm(6)
    scene = make_scene("random", spec, np.random.default_rng(4), n_obstacles=5)
    _assert_certified(scene, spec, max_steps=None)


def _reference_random_scene(spec: ArmSpec, rng: np.random.Generator, max_obstacles: int) -> tuple:
    """``random_scene`` written with the library's numpy functions, draw for draw: the compiled one must equal it."""
    scale, clear, lim, chunk = spec.reach / 0.6, 0.02 * spec.reach / 0.6, spec.joint_limit, 50
    n_obstacles = int(rng.integers(0, max_obstacles + 1))
    q0 = np.clip(rng.uniform(-0.25, 0.25, spec.n_links), -lim, lim)
    q0[0] = rng.uniform(-0.8, 0.8) * min(lim, 1.2)
    shrink = 6.0 / max(spec.n_links, 6)

    def straight(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        count = max(2, int(np.ceil(float(max_point_travel(b - a, spec)) / clear)) + 1)
        return a + np.linspace(0.0, 1.0, count)[:, None] * (b - a)

    def ok(cand: np.ndarray, witness: np.ndarray, target: np.ndarray) -> np.ndarray:
        good = np.hypot(*(target - cand[:, :2]).T) - cand[:, 2] >= 2.0 * clear
        good &= np.hypot(cand[:, 0], cand[:, 1]) - cand[:, 2] > 2.0 * clear
        good[good] = link_clearances(witness, spec, cand[good]).min(axis=(0, 1)) >= clear
        return good

    while True:
        q_goal = rng.uniform(-0.7 * lim, 0.7 * lim, spec.n_links) * shrink
        q_goal[0] = rng.uniform(-lim, lim)
        q_mid = rng.uniform(-0.7 * lim, 0.7 * lim, spec.n_links) * shrink
        q_mid[0] = rng.uniform(-lim, lim)
        target = chain_points(q_goal, spec.link_length)[-1]
        far = np.linalg.norm(target - chain_points(q0, spec.link_length)[-1]) > 0.15 * spec.reach
        if not (far and np.hypot(*target) > 0.25 * spec.reach):
            continue
        witness = np.vstack((straight(q0, q_mid), straight(q_mid, q_goal)))
        unsure = self_clearance_bound(witness, spec) < 0.25 * spec.link_width
        if not unsure.any() or self_clearance(witness[unsure], spec).min() > 0.25 * spec.link_width:
            break
    direct, circles = straight(q0, q_goal), []
    if n_obstacles > 0:
        pts = chain_points(direct[rng.integers(0, len(direct), chunk)], spec.link_length)
        links, s = rng.integers(0, spec.n_links, chunk), rng.uniform(0.0, 1.0, chunk)[:, None]
        centres = (1 - s) * pts[np.arange(chunk), links] + s * pts[np.arange(chunk), links + 1]
        cand = np.column_stack((centres, rng.uniform(0.02, 0.06, chunk) * scale))
        good = ok(cand, witness, target)
        if good.any():
            circles.append(cand[np.flatnonzero(good)[0]])
    for _ in range(1000 // chunk):
        if len(circles) >= n_obstacles:
            break
        dist, ang = rng.uniform(0.2, 0.95, chunk) * spec.reach, rng.uniform(-0.75 * np.pi, 0.75 * np.pi, chunk)
        cand = np.column_stack((dist * np.cos(ang), dist * np.sin(ang), rng.uniform(0.02, 0.06, chunk) * scale))
        for c in cand[ok(cand, witness, target)]:
            if len(circles) >= n_obstacles:
                break
            placed = np.asarray(circles).reshape(-1, 3)
            if not np.any(np.hypot(*(placed[:, :2] - c[:2]).T) < placed[:, 2] + c[2]):
                circles.append(c)
    return np.asarray(circles).reshape(-1, 3), q0, target, np.stack((q0, q_mid, q_goal))


@pytest.mark.parametrize("n", [3, 6, 12, 30])
def test_random_scenes_are_the_numpy_reference_draw_for_draw(n: int) -> None:
    spec = _arm(n) if n in ARMS else ArmSpec(n, 0.2, link_width=0.02)
    for seed in range(60 if n < 30 else 15):
        max_obstacles = 12 if seed % 3 == 0 else 5
        mine, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
        scene = make_scene("random", spec, mine, max_obstacles=max_obstacles)
        circles, q0, target, witness = _reference_random_scene(spec, theirs, max_obstacles)
        np.testing.assert_array_equal(scene.obstacles, circles)
        np.testing.assert_array_equal(scene.q0, q0)
        np.testing.assert_array_equal(scene.target, target)
        np.testing.assert_array_equal(scene.witness, witness)
        assert mine.bit_generator.state == theirs.bit_generator.state
