"""Drawing the arm and its world: the only module that imports pygame (inside its methods)."""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import Obstacles, Points

__all__ = ["Renderer"]

_BACKGROUND = (250, 250, 250)
_LINK = (40, 90, 170)
_JOINT = (20, 20, 20)
_OBSTACLE = (150, 150, 150)
_OUTLINE = (200, 60, 60)
_TARGET = (220, 40, 40)
_TRAIL = (60, 160, 90)


def _pygame() -> Any:
    try:
        import pygame
    except ImportError as exc:
        from gymnasium.error import DependencyNotInstalled

        raise DependencyNotInstalled('pygame is not installed, run `pip install "hrm-gym[render]"`') from exc
    return pygame


class Renderer:
    """Draws links, joints, obstacles with their inflated outline, the target and the trail.

    Args:
        spec: The arm; the view spans ``+-1.1 * reach`` around the base.
        mode: ``"rgb_array"`` (off screen) or ``"human"`` (a window).
        size: Width and height of the image [px].
        fps: Frame rate of the ``human`` window.
        outline: Distance of the drawn outline outside each obstacle [m].
        trail: Number of end-effector positions kept in the trail.
    """

    def __init__(
        self, spec: ArmSpec, mode: str, size: int = 480, fps: float = 20.0, outline: float = 0.02, trail: int = 200
    ) -> None:
        self.spec, self.mode, self.size, self.fps, self.outline = spec, mode, size, fps, outline
        self.scale = size / (2.2 * spec.reach)
        self.trail: deque[tuple[int, int]] = deque(maxlen=trail)
        self._window: Any = None
        self._clock: Any = None

    def reset(self) -> None:
        """Forget the trail (a new episode)."""
        self.trail.clear()

    def _px(self, p: np.ndarray) -> tuple[int, int]:
        c = self.size / 2
        return int(round(c + p[0] * self.scale)), int(round(c - p[1] * self.scale))

    def draw(self, points: Points, obstacles: Obstacles, target: np.ndarray) -> np.ndarray | None:
        """Draw one frame; returns ``uint8 (H, W, 3)`` in ``rgb_array`` mode, else shows it."""
        pygame = _pygame()
        surf = pygame.Surface((self.size, self.size))
        surf.fill(_BACKGROUND)
        for x, y, r in obstacles:
            centre = self._px(np.array([x, y]))
            pygame.draw.circle(surf, _OBSTACLE, centre, max(1, int(round(r * self.scale))))
            pygame.draw.circle(surf, _OUTLINE, centre, max(1, int(round((r + self.outline) * self.scale))), 1)
        self.trail.append(self._px(points[-1]))
        if len(self.trail) > 1:
            pygame.draw.lines(surf, _TRAIL, False, list(self.trail), 2)
        width = max(2, int(round(self.spec.link_width * self.scale)))
        pix = [self._px(p) for p in points]
        for a, b in zip(pix[:-1], pix[1:]):
            pygame.draw.line(surf, _LINK, a, b, width)
        for p in pix:
            pygame.draw.circle(surf, _JOINT, p, max(2, width // 2))
        tx, ty = self._px(target)
        pygame.draw.line(surf, _TARGET, (tx - 6, ty), (tx + 6, ty), 2)
        pygame.draw.line(surf, _TARGET, (tx, ty - 6), (tx, ty + 6), 2)
        pygame.draw.rect(surf, _JOINT, (*self._px(np.zeros(2)), 6, 6))
        if self.mode == "rgb_array":
            return np.ascontiguousarray(np.transpose(pygame.surfarray.pixels3d(surf), (1, 0, 2)), dtype=np.uint8)
        if self._window is None:
            pygame.display.init()
            self._window = pygame.display.set_mode((self.size, self.size))
            self._clock = pygame.time.Clock()
        self._window.blit(surf, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.fps)
        return None

    def close(self) -> None:
        """Close the window, if one was opened."""
        if self._window is not None:
            pygame = _pygame()
            pygame.display.quit()
            self._window = None
