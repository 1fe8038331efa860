"""hrm_gym: a Gymnasium environment of a planar hyper-redundant (snake) arm among circles.

``gym.make("HRMAvoid-v0")`` and ``gym.make("HRMAvoidGoal-v0")`` after ``import hrm_gym``.
The arm model (:class:`ArmSpec`), its kinematics (:mod:`hrm_gym.kinematics`) and its
collision geometry (:mod:`hrm_gym.geometry`) are pure numpy and shared by the
environment and every planner.
"""

from gymnasium.envs.registration import WrapperSpec, register, registry

from hrm_gym import geometry, kinematics
from hrm_gym.spec import ArmSpec
from hrm_gym.task import MAX_EPISODE_STEPS

__all__ = ["ArmSpec", "MAX_EPISODE_STEPS", "geometry", "kinematics"]
__version__ = "0.2.0"


# The passive checker is off: a reset that raises on bad options (as it should) before the
# checker's first check leaves gymnasium's PassiveEnvChecker broken for the next step.
# The environments are checked by gymnasium's full check_env in the tests instead.
# EpisodeLimit tells the env the TimeLimit's steps (the crash charge counts the steps left).
_LIMIT = WrapperSpec("EpisodeLimit", "hrm_gym.env:EpisodeLimit", {})
for _id, _entry in (("HRMAvoid-v0", "hrm_gym.env:HRMAvoidEnv"), ("HRMAvoidGoal-v0", "hrm_gym.env:HRMAvoidGoalEnv")):
    if _id not in registry:
        register(
            id=_id, entry_point=_entry, max_episode_steps=MAX_EPISODE_STEPS, disable_env_checker=True,
            additional_wrappers=(_LIMIT,),
        )  # fmt: skip
