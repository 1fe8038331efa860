"""Training callbacks named in the shipped hyperparameters (rl-zoo3's ``callback:`` key)."""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

__all__ = ["ContactRateCallback", "SuccessEvalCallback", "SuccessThresholdSchedule", "StopAfterMinutes"]


class ContactRateCallback(BaseCallback):
    """Log ``rollout/contact_rate`` and ``rollout/success_rate`` of the recent training episodes.

    Reads the episodes SB3 keeps from ``Monitor`` (``info_keywords=("is_success",
    "contacts")`` in ``monitor_kwargs``): the share of them with any contact, and of them
    that ended at the target. The zoo's ``EvalCallback`` logs ``eval/success_rate`` beside them.
    """

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        episodes = list(self.model.ep_info_buffer or [])
        if episodes and "contacts" in episodes[0]:
            self.logger.record("rollout/contact_rate", float(np.mean([e["contacts"] > 0 for e in episodes])))
        if episodes and "is_success" in episodes[0]:
            self.logger.record("rollout/success_rate", float(np.mean([e["is_success"] for e in episodes])))


class SuccessThresholdSchedule(BaseCallback):
    """A curriculum on the success threshold: from ``start`` to ``end`` [m], linearly over ``steps`` env steps.

    Calls ``set_success_threshold`` on every training env; evaluation envs keep the
    threshold of ``gym.make`` (the default), so ``eval/success_rate`` stays comparable.
    In a zoo YAML::

        callback:
          - agents.callbacks.SuccessThresholdSchedule:
              start: 0.1
              end: 0.02
              steps: 500000
    """

    def __init__(self, start: float = 0.1, end: float = 0.02, steps: int = 500_000, verbose: int = 0) -> None:
        super().__init__(verbose)
        if not (start > 0 and end > 0 and steps > 0):
            raise ValueError(f"start, end and steps must be > 0, got {start}, {end}, {steps}")
        self.start, self.end, self.steps = float(start), float(end), int(steps)

    def threshold(self, step: int) -> float:
        """The threshold after ``step`` env steps."""
        frac = min(max(step / self.steps, 0.0), 1.0)
        return (1.0 - frac) * self.start + frac * self.end

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        value = self.threshold(self.num_timesteps)
        self.training_env.env_method("set_success_threshold", value)
        self.logger.record("curriculum/success_threshold", value)


class StopAfterMinutes(BaseCallback):
    """Stop training once ``minutes`` of wall clock have passed since the first ``learn`` it served.

    ``continue_training`` stays ``False`` afterwards, so a later ``learn`` call with the same
    callback stops at once.
    """

    def __init__(self, minutes: float, verbose: int = 0) -> None:
        super().__init__(verbose)
        if not minutes > 0:
            raise ValueError(f"minutes must be > 0, got {minutes!r}")
        self.seconds = 60.0 * float(minutes)
        self._start: float | None = None
        self.continue_training = True

    def _on_training_start(self) -> None:
        if self._start is None:
            self._start = time.monotonic()

    def _on_step(self) -> bool:
        assert self._start is not None
        self.continue_training = self.continue_training and time.monotonic() - self._start < self.seconds
        return self.continue_training


class SuccessEvalCallback(EvalCallback):
    """SB3's ``EvalCallback`` whose best model is the one of the highest success rate, not return.

    The mean return breaks ties. The return weighs a contact against distance covered and
    steps taken, so its best can be an early model that fails more often; the success
    rate is what the evaluation reports. Takes ``EvalCallback``'s arguments; the best
    model goes to ``best_model_save_path/best_model.zip`` as there.
    """

    def __init__(self, eval_env: Any, *, best_model_save_path: str | None = None, **kwargs: Any) -> None:
        super().__init__(eval_env, best_model_save_path=None, **kwargs)
        self.success_save_path = best_model_save_path
        self.best_score = (-math.inf, -math.inf)

    def _init_callback(self) -> None:
        super()._init_callback()
        if self.success_save_path is not None:
            os.makedirs(self.success_save_path, exist_ok=True)

    def _on_step(self) -> bool:
        continue_training = super()._on_step()
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0 and self._is_success_buffer:
            score = (float(np.mean(self._is_success_buffer)), self.last_mean_reward)
            if score > self.best_score:
                self.best_score = score
                if self.success_save_path is not None:
                    self.model.save(os.path.join(self.success_save_path, "best_model"))
        return continue_training
