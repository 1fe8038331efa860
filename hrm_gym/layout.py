"""The observation layout of ``HRMAvoid``: names, slices and bounds of the flat observation.

One :class:`ObservationLayout` describes the flat ``Box`` observation; the environment
builds its space from it and writes the observation through it, and every policy decodes
an observation with it. ``layout.observation_structure`` maps each name to its shape, as
Gymnasium's MuJoCo environments publish theirs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

__all__ = ["Field", "ObservationLayout", "SPEED_BOUND", "APPROACH_SCALE"]

#: Joint speeds are reported as a fraction of ``max_speed``, clipped to this bound.
SPEED_BOUND = 2.0
#: Distance [success thresholds] at which an approach block has half its full length.
APPROACH_SCALE = 5.0


@dataclass(frozen=True)
class Field:
    """One named block of the observation.

    Attributes:
        name: Its name.
        doc: What each entry holds, with its unit or scale.
        low: Lower bound of every entry ``(size,)``.
        high: Upper bound of every entry ``(size,)``.
        flip: Each entry's sign when the scene is mirrored about the x-axis ``(size,)``.
    """

    name: str
    doc: str
    low: np.ndarray
    high: np.ndarray
    flip: np.ndarray

    @property
    def size(self) -> int:
        """Number of entries."""
        return int(self.low.size)


def _field(
    name: str, doc: str, size: int, low: float | list[float], high: float | list[float], flip: float | list[float]
) -> Field:
    lo = np.resize(np.asarray(low, dtype=np.float32), size)
    hi = np.resize(np.asarray(high, dtype=np.float32), size)
    return Field(name, doc, lo, hi, np.resize(np.asarray(flip, dtype=np.float32), size))


#: Sign of a point's x and y under the mirror about the x-axis.
_POINT = [1.0, -1.0]


class ObservationLayout:
    """Where each quantity sits in the flat observation.

    The blocks, in order (``n`` joints, ``K = max_obstacles``; positions divided by the
    reach ``R``):

    ``sin_q`` ``(n,)``, ``cos_q`` ``(n,)`` of the joint angles; ``speed`` ``(n,)``, joint
    speed / ``max_speed``; ``servo`` ``(n,)`` (position control only), the servo target /
    ``joint_limit``, which the next action changes; ``ee`` ``(2,)`` and ``target`` ``(2,)``
    / R; ``delta`` ``(2,)``, (target - end effector) / R; ``obstacles`` ``(4 K,)``, per
    circle x / R, y / R, radius / R and 1 where a circle is present (zeros pad the rest).
    With ``links``, three more blocks follow, all functions of the blocks before them:
    ``joints`` ``(2 (n - 1),)``, joints 1 .. n-1 x, y / R (the base is fixed, the last
    joint point is ``ee``); ``link_clearance`` ``(n,)``, each link's surface distance to
    its nearest circle / R, clipped to ``[-1, 1]`` (1 with no circle); ``link_direction``
    ``(2 n,)``, the unit vector from each link's nearest point towards that circle's
    centre (zeros with no circle). With ``approach`` (not in the goal env), two last
    blocks: ``approach`` ``(2,)``, ``g / (|g| + s)`` for ``g`` = target - end effector
    [m] and the scale ``s`` = :data:`APPROACH_SCALE` success thresholds, so that its
    length grows fastest near the target (0.17 at 2 cm, 0.5 at 10 cm for the default
    2 cm threshold); ``command`` ``(2,)`` (position control only), the same of target -
    the end effector of the servo targets' posture, where the servos are taking it. With
    ``command`` (position control only, the goal env too), a block between them:
    ``command_ee`` ``(2,)``, that end effector x, y / R (a function of ``servo``; the arm
    lags its servo targets, so this is where it is going rather than where it is). With
    ``clearance``, two blocks come last: ``circle_clearance`` ``(1,)``, the surface distance of
    the arm's nearest link and circle / R, clipped to ``[-1, 1]`` (1 with no circle), and
    ``clearance_gradient`` ``(n,)``, its derivative by each joint angle / R (the joint-space
    direction away from that circle, :func:`~hrm_gym.geometry.clearance_gradient`; a mirror
    image negates it, as it negates the angles).

    Args:
        n_links: Number of joints.
        max_obstacles: Obstacle slots.
        servo: Whether the servo targets are part of it (position control).
        goal: The ``observation`` part of the goal env's Dict: without ``target`` and
            ``delta``, which live in ``desired_goal``.
        links: Whether the link geometry blocks are part of it.
        approach: Whether the approach blocks are part of it.
        command: Whether the ``command_ee`` block is part of it (needs ``servo``).
        clearance: Whether the clearance blocks are part of it.
    """

    def __init__(
        self,
        n_links: int,
        max_obstacles: int,
        servo: bool = True,
        goal: bool = False,
        links: bool = False,
        approach: bool = False,
        command: bool = False,
        clearance: bool = False,
    ) -> None:
        if goal and approach:
            raise ValueError("approach blocks hold the target, so the goal env's observation cannot have them")
        n, k = n_links, max_obstacles
        self.n_links, self.max_obstacles, self.servo, self.goal, self.links = n, k, servo, goal, links
        self.approach = approach
        fields = [
            _field("sin_q", "sin of joint angle i", n, -1.0, 1.0, -1.0),
            _field("cos_q", "cos of joint angle i", n, -1.0, 1.0, 1.0),
            _field("speed", "joint speed i / max_speed", n, -SPEED_BOUND, SPEED_BOUND, -1.0),
        ]
        if servo:
            fields.append(_field("servo", "servo target i / joint_limit", n, -1.0, 1.0, -1.0))
        fields.append(_field("ee", "end effector x, y / R", 2, -1.0, 1.0, _POINT))
        if not goal:
            fields.append(_field("target", "target x, y / R", 2, -1.0, 1.0, _POINT))
            fields.append(_field("delta", "(target - end effector) x, y / R", 2, -2.0, 2.0, _POINT))
        fields.append(
            _field(
                "obstacles",
                "circle j: x / R, y / R, radius / R, present (1) or padding (0)",
                4 * k,
                [-2.0, -2.0, 0.0, 0.0],
                [2.0, 2.0, 1.0, 1.0],
                [1.0, -1.0, 1.0, 1.0],
            )
        )
        if links:
            fields.append(_field("joints", "joint i + 1 x, y / R", 2 * (n - 1), -1.0, 1.0, _POINT))
            fields.append(_field("link_clearance", "link i to its nearest circle / R", n, -1.0, 1.0, 1.0))
            fields.append(
                _field("link_direction", "link i towards its nearest circle: unit x, y", 2 * n, -1.0, 1.0, _POINT)
            )
        if command:
            if not servo:
                raise ValueError("command needs servo: the command_ee block is the end effector of the servo targets")
            fields.append(_field("command_ee", "end effector of the servo targets x, y / R", 2, -1.0, 1.0, _POINT))
        if approach:
            doc = "(target - {}) / (its length + APPROACH_SCALE success thresholds), x, y"
            fields.append(_field("approach", doc.format("end effector"), 2, -1.0, 1.0, _POINT))
            if servo:
                fields.append(_field("command", doc.format("end effector of the servo targets"), 2, -1.0, 1.0, _POINT))
        if clearance:
            fields.append(_field("circle_clearance", "the arm to its nearest circle / R", 1, -1.0, 1.0, 1.0))
            fields.append(_field("clearance_gradient", "d(that clearance) / d(joint angle i) / R", n, -1.0, 1.0, -1.0))
        self.fields: tuple[Field, ...] = tuple(fields)
        self.slices: dict[str, slice] = {}
        start = 0
        for f in self.fields:
            self.slices[f.name] = slice(start, start + f.size)
            start += f.size
        self.size = start
        self.low = np.concatenate([f.low for f in self.fields]).astype(np.float32)
        self.high = np.concatenate([f.high for f in self.fields]).astype(np.float32)
        self.flip = np.concatenate([f.flip for f in self.fields]).astype(np.float32)

    @property
    def base_offsets(self) -> tuple[int, int, int, int, int, int, int, int]:
        """Where the blocks ``sin_q`` to ``obstacles`` start (see below; -1 for one the layout has not).

        In order: ``sin_q``, ``cos_q``, ``speed``, ``servo``, ``ee``, ``target``, ``delta``, ``obstacles``.

        What :func:`hrm_gym.observe.observe_into` writes.
        """
        names = ("sin_q", "cos_q", "speed", "servo", "ee", "target", "delta", "obstacles")
        starts = [self.slices[k].start if k in self.slices else -1 for k in names]
        return (starts[0], starts[1], starts[2], starts[3], starts[4], starts[5], starts[6], starts[7])

    @property
    def names(self) -> tuple[str, ...]:
        """The block names, in order."""
        return tuple(f.name for f in self.fields)

    @property
    def observation_structure(self) -> dict[str, int]:
        """Size of each block, by name, in order."""
        return {f.name: f.size for f in self.fields}

    def space(self) -> spaces.Box:
        """The ``Box`` of this layout."""
        return spaces.Box(self.low, self.high, dtype=np.float32)

    def decode(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Every block of an observation ``(..., size)``, by name (views, leading axes kept)."""
        obs = np.asarray(obs)
        if obs.shape[-1:] != (self.size,):
            raise ValueError(f"observation must have shape (..., {self.size}) for this layout, got {obs.shape}")
        return {name: obs[..., s] for name, s in self.slices.items()}

    def mirror(self, obs: np.ndarray) -> np.ndarray:
        """Observations ``(..., size)`` of the scene mirrored about the x-axis (y to -y, angles negated).

        The arm, its limits and the physics are symmetric about the x-axis, so the mirrored
        state with every action negated behaves as the mirror image of the original.
        """
        obs = np.asarray(obs)
        if obs.shape[-1:] != (self.size,):
            raise ValueError(f"observation must have shape (..., {self.size}) for this layout, got {obs.shape}")
        return (obs * self.flip).astype(obs.dtype, copy=False)

    def encode(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """A ``float32`` observation from its blocks (every name of the layout), clipped to the bounds."""
        missing = set(self.names) - set(values)
        if missing:
            raise ValueError(f"values must hold every block of the layout; missing {sorted(missing)}")
        out = np.empty(self.size, dtype=np.float32)
        for name, s in self.slices.items():
            out[s] = values[name]
        return np.clip(out, self.low, self.high)

    def table(self) -> str:
        """The layout as a Markdown table (``| Num | Observation | Min | Max |``)."""
        rows = ["| Num | Name | Observation | Min | Max |", "|-----|------|-------------|-----|-----|"]
        for f in self.fields:
            s = self.slices[f.name]
            lo, hi = np.unique(f.low), np.unique(f.high)
            rows.append(
                f"| {s.start} .. {s.stop - 1} | {f.name} | {f.doc} | "
                f"{', '.join(f'{v:g}' for v in lo)} | {', '.join(f'{v:g}' for v in hi)} |"
            )
        return "\n".join(rows)
