"""Training callbacks named in the shipped hyperparameters (rl-zoo3's ``callback:`` key)."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["ContactRateCallback"]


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
