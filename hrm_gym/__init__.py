"""hrm_gym: a Gymnasium environment of a planar hyper-redundant (snake) arm among circles.

``gym.make("HRMAvoid-v0")`` and ``gym.make("HRMAvoidGoal-v0")`` after ``import hrm_gym``.
The arm model (:class:`ArmSpec`), its kinematics (:mod:`hrm_gym.kinematics`) and its
collision geometry (:mod:`hrm_gym.geometry`) are pure numpy and shared by the
environment and every planner.
"""

from gymnasium.envs.registration import register, registry

from hrm_gym import geometry, kinematics
from hrm_gym.spec import ArmSpec
from hrm_gym.task import MAX_EPISODE_STEPS

__all__ = ["ArmSpec", "MAX_EPISODE_STEPS", "geometry", "kinematics"]
__version__ = "0.3.0"


# The passive checker is off: a reset that raises on bad options (as it should) before the
# checker's first check leaves gymnasium's PassiveEnvChecker broken for the next step.
# The environments are checked by gymnasium's full check_env in the tests instead.
_IDS = (
    ("HRMAvoid-v0", "hrm_gym.env:HRMAvoidEnv", "hrm_gym.vector:HRMAvoidVectorEnv"),
    ("HRMAvoidGoal-v0", "hrm_gym.env:HRMAvoidGoalEnv", "hrm_gym.vector:HRMAvoidGoalVectorEnv"),
)
for _id, _entry, _vector in _IDS:
    if _id not in registry:
        register(
            id=_id, entry_point=_entry, vector_entry_point=_vector, max_episode_steps=MAX_EPISODE_STEPS,
            disable_env_checker=True,
        )  # fmt: skip
