"""The arm model: a planar chain of equal links with symmetric joint limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hrm_gym import checks

__all__ = ["ArmSpec"]


@dataclass(frozen=True)
class ArmSpec:
    """Geometry of a planar hyper-redundant arm with ``n_links`` equal links.

    Joint ``i`` is relative to the previous link; joint 0 is relative to the base
    x-axis. The base sits at the origin.

    Attributes:
        n_links: Number of links and of revolute joints, >= 1.
        link_length: Length of every link [m], > 0.
        joint_limit: Symmetric joint limit [rad], every joint in
            ``[-joint_limit, joint_limit]``, in ``(0, pi]``.
        link_width: Thickness of a link [m], in ``[0, link_length)``; collision
            tests treat a link as a segment swept by a disc of this diameter.
    """

    n_links: int = 6
    link_length: float = 0.1
    joint_limit: float = math.radians(85.0)
    link_width: float = 0.02

    def __post_init__(self) -> None:
        # Normalise NumPy scalars to Python types, so equal specs compare and hash equal.
        object.__setattr__(self, "n_links", checks.integer("n_links", self.n_links, low=1))
        object.__setattr__(self, "link_length", checks.number("link_length", self.link_length, low=0.0, low_open=True))
        joint_limit = checks.number("joint_limit", self.joint_limit, low=0.0, high=math.pi, low_open=True)
        object.__setattr__(self, "joint_limit", joint_limit)
        link_width = checks.number("link_width", self.link_width, low=0.0, high=self.link_length, high_open=True)
        object.__setattr__(self, "link_width", link_width)

    @property
    def reach(self) -> float:
        """Length of the straight arm [m]."""
        return self.n_links * self.link_length
