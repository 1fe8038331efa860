"""End-effector routes that ``ELMPlanner.plan_to`` follows from the start to the target."""

from __future__ import annotations

import math

import numpy as np

from hrm_gym import paths
from hrm_gym.type_aliases import Obstacles, Points

__all__ = ["around_circles", "polar_route"]


def around_circles(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles, pad: float) -> Points | None:
    """Shortest line-arc-line route from ``start`` to ``goal`` around the circles inflated by ``pad``.

    The inflation never swallows the start or the goal; ``None`` where no route is found.
    """
    if obstacles.shape[0] == 0:
        return paths.line(start, goal)
    room = min(
        float((np.hypot(*(start - obstacles[:, :2]).T) - obstacles[:, 2]).min()),
        float((np.hypot(*(goal - obstacles[:, :2]).T) - obstacles[:, 2]).min()),
    )
    inflated = obstacles.copy()
    inflated[:, 2] += max(0.0, min(pad, 0.999 * room))
    return paths.tangent_route(start, goal, inflated)


def polar_route(start: np.ndarray, goal: np.ndarray, radius: float, long_way: bool) -> Points:
    """In to ``radius`` from ``start``, around the base on that circle (the long way if asked), out to ``goal``."""
    a0, a1 = math.atan2(start[1], start[0]), math.atan2(goal[1], goal[0])
    turn = (a1 - a0 + math.pi) % (2.0 * math.pi) - math.pi
    if long_way:
        turn -= math.copysign(2.0 * math.pi, turn)
    inner = radius * np.array([math.cos(a0), math.sin(a0)])
    around = paths.arc(np.zeros(2), radius, a0, a0 + turn) if abs(turn) > 1e-9 else inner[None]
    return np.vstack((start, around, goal))
