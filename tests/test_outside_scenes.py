"""The generators of ``benchmarks/outside_scenes.py`` make the scenes their description promises."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import numpy as np
import pytest

import hrm_gym  # noqa: F401
from hrm_gym.env import HRMAvoidEnv
from hrm_gym.geometry import in_collision
from hrm_gym.soak import arm_for


@pytest.fixture(scope="module")
def outside() -> ModuleType:
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "outside_scenes.py"
    module_spec = importlib.util.spec_from_file_location("outside_scenes", path)
    assert module_spec is not None and module_spec.loader is not None
    module = importlib.util.module_from_spec(module_spec)
    sys.modules["outside_scenes"] = module
    module_spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("n_links", [6, 30])
def test_across_scenes_stand_in_the_way_and_leave_start_and_target_free(outside: ModuleType, n_links: int) -> None:
    spec = arm_for(n_links)
    rng = np.random.default_rng(3)
    beside = 0
    for _ in range(20):
        scene = outside.across_scene(spec, rng, (2, 8), (0.01, 0.10))
        circles, target, q0 = scene["obstacles"], scene["target"], scene["q0"]
        assert 1 <= circles.shape[0] <= 8 and circles.shape[1] == 3
        assert np.all((circles[:, 2] >= 0.01) & (circles[:, 2] <= 0.10))
        assert np.all(np.abs(q0) <= 0.5)
        assert not in_collision(q0, spec, circles)
        assert np.all(np.hypot(circles[:, 0], circles[:, 1]) - circles[:, 2] >= 0.02)  # none over the base
        gaps = np.hypot(*(target[None] - circles[:, :2]).T) - circles[:, 2]
        assert gaps.min() > 0.0  # the target lies outside every circle
        beside += int(gaps.min() <= 0.05 + 1e-9)
    assert beside >= 10  # most scenes have a circle beside the target


def test_outside_scenes_go_into_the_env(outside: ModuleType) -> None:
    spec = arm_for(12)
    arm = {"n_links": 12, "link_length": spec.link_length, "link_width": spec.link_width}
    env = gym.make("HRMAvoid-v0", max_obstacles=12, **arm)
    base = env.unwrapped
    assert isinstance(base, HRMAvoidEnv)
    rng = np.random.default_rng(0)
    for scene in (
        outside.across_scene(spec, rng, (2, 8), (0.01, 0.10)),
        outside.outside_scene(spec, rng, (6, 10), (0.01, 0.08), True),
    ):
        obs, _ = env.reset(seed=0, options=scene)
        assert env.observation_space.contains(obs)
        np.testing.assert_allclose(base.target, scene["target"])
        assert math.isclose(float(np.abs(base.joint_angles - scene["q0"]).max()), 0.0, abs_tol=1e-6)
