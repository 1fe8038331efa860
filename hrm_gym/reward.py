"""The reward of ``HRMAvoid``: one function, called by ``step()`` and by the goal env's ``compute_reward``.

The reward is a sum of named terms (each reported in ``info`` as ``reward_<name>``):

``progress = w_progress * (d_prev - d) / R``
    Potential-based shaping (Ng et al., 1999) with the potential ``-w_progress * d / R``:
    over an episode it sums to ``w_progress * (d_0 - d_T) / R`` whatever the route, so it
    points the way without changing which policies are best. ``reward_type="sparse"``
    leaves it out.
``success = w_success * (reached - reached_prev)``
    Also a potential difference, of the indicator ``d <= success_threshold``: paid once on
    the step that reaches the target, taken back if the arm leaves it again (so an
    episode that does not end on success cannot farm it).
``time = -w_time`` on every step that ends outside the threshold
    The step cost that makes a shorter route better.
``control = -w_control * mean(action^2)``
    A small effort cost.
``collision = -w_collision`` on every step with contact
    With ``terminate_on_collision``, the contact that ends the episode also costs the
    time cost of every step the time limit had left (``-w_time * steps_left``), so that
    ending an episode by a crash never saves step costs.

Why no policy gains by contact: undiscounted, ``progress`` and ``success`` sum to the
difference of their potentials between the last and the first state, which does not
depend on the route; a contact can thus gain at most the ``time`` and ``control`` costs
of the steps it saves, ``T * (w_time + w_control)`` in an episode of ``T`` steps, plus
what the two potentials can change in one step, ``2 w_progress + w_success``. The
default ``w_collision`` (25) is above that sum for the default weights and time limit
(``10 + 5 + 150 * 0.02 = 18``); :func:`collision_bound` computes it for other weights.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from hrm_gym import checks

__all__ = [
    "REWARD_TYPES",
    "REWARD_TERMS",
    "RewardConfig",
    "reward_terms",
    "step_terms",
    "collision_cost",
    "collision_bound",
    "mean_squares",
]

REWARD_TYPES = ("dense", "sparse")
REWARD_TERMS = ("progress", "success", "time", "control", "collision")


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the reward terms and the success threshold.

    Attributes:
        reward_type: ``"dense"`` (with the progress term) or ``"sparse"`` (without).
        w_progress: Weight of the progress term (per reach travelled towards the target).
        w_success: Bonus for reaching the target.
        w_time: Cost of a step that ends outside the success threshold.
        w_control: Weight of the effort cost ``mean(action^2)``.
        w_collision: Cost of a step with contact.
        success_threshold: Largest end-effector distance to the target that counts as
            reached [m].
    """

    reward_type: str = "dense"
    w_progress: float = 5.0
    w_success: float = 5.0
    w_time: float = 0.01
    w_control: float = 0.01
    w_collision: float = 25.0
    success_threshold: float = 0.02

    def __post_init__(self) -> None:
        object.__setattr__(self, "reward_type", checks.choice("reward_type", self.reward_type, REWARD_TYPES))
        for name in ("w_progress", "w_success", "w_time", "w_control", "w_collision"):
            object.__setattr__(self, name, checks.number(name, getattr(self, name), low=0.0))
        threshold = checks.number("success_threshold", self.success_threshold, low=0.0, low_open=True)
        object.__setattr__(self, "success_threshold", threshold)


def collision_bound(config: RewardConfig, max_steps: int) -> float:
    """The most any terms but ``collision`` can gain from contact in an episode of ``max_steps``."""
    progress = 2.0 * config.w_progress if config.reward_type == "dense" else 0.0
    return progress + config.w_success + max_steps * (config.w_time + config.w_control)


def reward_terms(
    config: RewardConfig,
    reach: float,
    distance_prev: ArrayLike,
    distance: ArrayLike,
    control: ArrayLike,
    collision_cost: ArrayLike,
) -> dict[str, np.ndarray]:
    """The reward terms of one transition, or of a batch of them (all inputs broadcast).

    Args:
        config: Weights and threshold.
        reach: The arm's reach ``R`` [m].
        distance_prev: End-effector distance to the target before the step [m].
        distance: The same after the step [m].
        control: ``mean(action^2)`` of the step.
        collision_cost: The collision term's cost, >= 0 (see :func:`collision_cost`).

    Returns:
        One ``float64`` array (or scalar array) per name of :data:`REWARD_TERMS`.
    """
    d0, d1, c = distance_prev, distance, control
    if type(d0) is float and type(d1) is float and type(c) is float and type(collision_cost) is float:
        return _scalar_terms(config, reach, d0, d1, c, collision_cost)  # one env step, without arrays
    d0 = np.asarray(distance_prev, dtype=np.float64)
    d1 = np.asarray(distance, dtype=np.float64)
    threshold = config.success_threshold
    reached, reached_prev = d1 <= threshold, d0 <= threshold
    progress = config.w_progress * (d0 - d1) / reach if config.reward_type == "dense" else np.zeros_like(d1)
    return {
        "progress": progress,
        "success": config.w_success * (reached.astype(np.float64) - reached_prev),
        "time": np.where(reached, 0.0, -config.w_time),
        "control": -config.w_control * np.asarray(control, dtype=np.float64),
        "collision": -np.asarray(collision_cost, dtype=np.float64),
    }


def _scalar_terms(
    config: RewardConfig, reach: float, d0: float, d1: float, control: float, cost: float
) -> dict[str, np.ndarray]:
    """:func:`reward_terms` of one transition given as floats, operation for operation."""
    return {k: np.asarray(v) for k, v in step_terms(config, reach, d0, d1, control, cost).items()}


def step_terms(
    config: RewardConfig, reach: float, d0: float, d1: float, control: float, cost: float
) -> dict[str, float]:
    """:func:`reward_terms` of one env step, as floats: what ``step()`` adds up and reports."""
    threshold = config.success_threshold
    reached, reached_prev = d1 <= threshold, d0 <= threshold
    return {
        "progress": config.w_progress * (d0 - d1) / reach if config.reward_type == "dense" else 0.0,
        "success": config.w_success * (float(reached) - reached_prev),
        "time": 0.0 if reached else -config.w_time,
        "control": -config.w_control * control,
        "collision": -cost,
    }


def collision_cost(config: RewardConfig, contact: Any, terminal: Any, steps_left: Any) -> Any:
    """Cost of a step's contact: ``w_collision``, and the remaining step costs if it ends the episode.

    For one step (bools and an int) or a batch (arrays), with the same arithmetic; 0 without contact.
    """
    charge = config.w_time * (steps_left * (steps_left > 0))
    return contact * (config.w_collision + terminal * charge)


@njit(cache=True)
def mean_squares(actions: np.ndarray) -> np.ndarray:
    """The mean of the squares of each row of ``actions`` ``(N, n)``: the effort of the ``control`` term.

    One summation order for one arm and for many, so a vector env's arms pay what single envs do.
    """
    out = np.empty(actions.shape[0])
    for i in range(actions.shape[0]):
        total = 0.0
        for j in range(actions.shape[1]):
            total += actions[i, j] * actions[i, j]
        out[i] = total / actions.shape[1]
    return out
