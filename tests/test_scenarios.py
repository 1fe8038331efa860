"""The hard scene families: each has its defining property and a witness that certifies it solvable."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.evaluate import ARMS
from hrm_gym import ArmSpec
from hrm_gym.geometry import clearance, segment_circle_distance
from hrm_gym.kinematics import chain_points, within_limits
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
