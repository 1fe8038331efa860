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
