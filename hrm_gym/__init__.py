"""hrm_gym: a Gymnasium environment of a planar hyper-redundant (snake) arm among circles.

The arm model (:class:`ArmSpec`), its kinematics (:mod:`hrm_gym.kinematics`) and its
collision geometry (:mod:`hrm_gym.geometry`) are pure numpy and shared by the
environment and every planner.
"""

from hrm_gym import geometry, kinematics
from hrm_gym.spec import ArmSpec

__all__ = ["ArmSpec", "geometry", "kinematics"]
__version__ = "0.1.0"
