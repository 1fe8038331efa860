"""The arm model: a planar chain of equal links with symmetric joint limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ArmSpec"]


def _require_finite_positive(name: str, value: float) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")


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
        if isinstance(self.n_links, bool) or not isinstance(self.n_links, int):
            raise ValueError(f"n_links must be an int >= 1, got {self.n_links!r}")
        if self.n_links < 1:
            raise ValueError(f"n_links must be an int >= 1, got {self.n_links!r}")
        _require_finite_positive("link_length", self.link_length)
        _require_finite_positive("joint_limit", self.joint_limit)
        if self.joint_limit > math.pi:
            raise ValueError(f"joint_limit must be in (0, pi], got {self.joint_limit!r}")
        if isinstance(self.link_width, bool) or not isinstance(self.link_width, (int, float)):
            raise ValueError(f"link_width must be a real number, got {self.link_width!r}")
        if not math.isfinite(self.link_width) or not 0 <= self.link_width < self.link_length:
            raise ValueError(
                f"link_width must be in [0, link_length={self.link_length}), got {self.link_width!r}"
            )

    @property
    def reach(self) -> float:
        """Length of the straight arm [m]."""
        return self.n_links * self.link_length
