"""The task of ``HRMAvoid``: scenes, control mode, episode end and reward, as one frozen config."""

from __future__ import annotations

from dataclasses import dataclass, field

from hrm_gym import checks
from hrm_gym.physics import CONTROL_MODES
from hrm_gym.reward import RewardConfig
from hrm_gym.scenarios import SCENARIOS

__all__ = ["TaskConfig", "MAX_OBSTACLES", "MAX_EPISODE_STEPS"]

#: Time limit of both registrations [control steps]: above the expert's longest episode
#: of the default suite (126 steps, ``paper-multi``) and about twice its longest
#: ``random`` one. A contact that ends an episode is charged the step costs up to it.
MAX_EPISODE_STEPS = 150

#: Largest number of obstacle slots in the observation.
MAX_OBSTACLES = 64


@dataclass(frozen=True)
class TaskConfig:
    """What the agent must do and how it is scored (the arm and physics live elsewhere).

    Attributes:
        scenario: Default scenario of :data:`hrm_gym.scenarios.SCENARIOS`.
        n_obstacles: Circles of a ``random`` scene; drawn from ``0..max_obstacles`` when ``None``.
        max_obstacles: Obstacle slots of the observation.
        control: ``"position"`` (the action moves the servo targets) or ``"velocity"``.
        max_delta: Largest servo-target change per step in position control [rad].
        terminate_on_collision: Whether a contact ends the episode.
        terminate_on_success: Whether reaching the target ends the episode.
        reward: Weights of the reward terms and the success threshold.
        observe_links: Whether the observation also holds the link geometry blocks
            (joint points, each link's clearance and direction to its nearest circle).
        observe_approach: Whether the observation also holds the approach blocks (the
            way to the target, and the way from where the servos are taking the end
            effector, both at a resolution that grows near the target).
        observe_command: Whether the observation also holds the ``command_ee`` block (the
            end effector of the servo targets' posture, where the servos are taking it;
            position control only).
        observe_clearance: Whether the observation also holds the clearance blocks (the
            arm's clearance to its nearest circle and its derivative by each joint angle).
    """

    scenario: str = "random"
    n_obstacles: int | None = None
    max_obstacles: int = 5
    control: str = "position"
    max_delta: float = 0.05
    terminate_on_collision: bool = True
    terminate_on_success: bool = True
    reward: RewardConfig = field(default_factory=RewardConfig)
    observe_links: bool = False
    observe_approach: bool = False
    observe_command: bool = False
    observe_clearance: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "scenario", checks.choice("scenario", self.scenario, SCENARIOS))
        k = checks.integer("max_obstacles", self.max_obstacles, low=0, high=MAX_OBSTACLES)
        object.__setattr__(self, "max_obstacles", k)
        if self.n_obstacles is not None:
            object.__setattr__(self, "n_obstacles", checks.integer("n_obstacles", self.n_obstacles, low=0, high=k))
        object.__setattr__(self, "control", checks.choice("control", self.control, CONTROL_MODES))
        # Beyond 0.5 rad a step the servo's sampled error outruns what one step can follow.
        object.__setattr__(self, "max_delta", checks.number("max_delta", self.max_delta, 0.0, 0.5, low_open=True))
        flags = (
            "terminate_on_collision",
            "terminate_on_success",
            "observe_links",
            "observe_approach",
            "observe_command",
            "observe_clearance",
        )
        for name in flags:
            object.__setattr__(self, name, checks.flag(name, getattr(self, name)))
        if self.observe_command and self.control != "position":
            raise ValueError("observe_command needs control='position': velocity control has no servo targets")
        if not isinstance(self.reward, RewardConfig):
            raise ValueError(f"reward must be a RewardConfig, got {type(self.reward).__name__}")
