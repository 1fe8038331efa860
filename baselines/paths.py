"""End-effector paths for the planner; they live in :mod:`hrm_gym.paths`, shared with the scenarios."""

from hrm_gym.paths import *  # noqa: F401,F403
from hrm_gym.paths import __all__  # noqa: F401
