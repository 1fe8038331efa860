"""Shared fixtures."""

from __future__ import annotations

import numpy as np
import pytest

from hrm_gym import ArmSpec


@pytest.fixture
def spec() -> ArmSpec:
    """The paper's arm: six links of 0.1 m, joints within +-85 deg."""
    return ArmSpec()


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, the same in every test."""
    return np.random.default_rng(12345)


@pytest.fixture
def curled_12() -> dict[str, np.ndarray]:
    """A 12-link scene of another generator (``reset`` options): a curled start among ten circles.

    Every end-effector route of the ELM planner fails from this start; a joint-space search does not.
    """
    obstacles = [
        [-0.2286, 0.049, 0.0109], [0.1427, -0.2466, 0.0425], [0.4561, -0.2051, 0.0305], [-0.158, 0.2924, 0.0563],
        [-0.0495, 0.5138, 0.0358], [-0.1895, 0.0843, 0.0277], [-0.288, 0.2852, 0.0626], [0.079, 0.3006, 0.0349],
        [0.1409, -0.3087, 0.0706], [-0.0722, -0.2512, 0.0633],
    ]  # fmt: skip
    q0 = [0.801, 0.563, 1.032, 0.675, 0.621, -0.081, 0.841, -0.608, -0.116, 0.285, 1.399, 0.088]
    return {"obstacles": np.array(obstacles), "target": np.array([0.4786, -0.0875]), "q0": np.array(q0)}
