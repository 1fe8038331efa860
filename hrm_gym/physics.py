"""The pymunk simulation of the arm: the only module that imports pymunk.

Links are dynamic bodies carrying segment shapes of the link width, joined by pivot
joints with a rotary limit at the joint limit; adjacent links do not collide with each
other, non-adjacent links do; obstacles are static circles. Each joint has a motor
with a finite torque: in ``"position"`` mode a servo sets its speed from the angle
error every substep, in ``"velocity"`` mode it holds a commanded speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import FloatArray, Joints, Obstacles

__all__ = ["PhysicsConfig", "ArmSim", "CONTROL_MODES"]

CONTROL_MODES = ("position", "velocity")
_LINK, _OBSTACLE = 1, 2


@dataclass(frozen=True)
class PhysicsConfig:
    """Physical constants of the simulation.

    Attributes:
        dt: Physics time step [s].
        substeps: Physics steps per control step.
        link_mass: Mass of each link [kg].
        max_torque: Largest motor torque [N m]; finite, so the joint limits hold.
        servo_gain: Position servo gain [1/s]: commanded speed = gain * angle error,
            updated once per control step.
        max_speed: Largest commanded joint speed [rad/s].
        gravity: Acceleration along -y [m/s^2]; 0 for a horizontal plane.
        damping: Fraction of velocity kept per second (pymunk's space damping).
        iterations: Constraint solver iterations per physics step.

    The defaults keep every joint within 0.5 deg of its limit and every pivot within
    1 mm under random full-scale commands (``tests/test_physics.py``); a larger ``dt``
    or torque loosens both. In a vertical plane (``gravity=9.81``) the base motor
    needs several N m to hold the arm: raise ``max_torque`` with it.
    """

    dt: float = 0.005
    substeps: int = 10
    link_mass: float = 0.5
    max_torque: float = 1.0
    servo_gain: float = 5.0
    max_speed: float = 1.0
    gravity: float = 0.0
    damping: float = 0.5
    iterations: int = 10

    def __post_init__(self) -> None:
        for name in ("dt", "link_mass", "max_torque", "servo_gain", "max_speed"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("substeps", "iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        if not (isinstance(self.gravity, (int, float)) and math.isfinite(self.gravity)):
            raise ValueError(f"gravity must be a finite number, got {self.gravity!r}")
        if not (isinstance(self.damping, (int, float)) and 0 < self.damping <= 1):
            raise ValueError(f"damping must be in (0, 1], got {self.damping!r}")

    @property
    def control_period(self) -> float:
        """Duration of one control step [s]."""
        return self.dt * self.substeps


class ArmSim:
    """One episode's pymunk space: the arm at ``q0`` (at rest) among static circles.

    It keeps a log of its commands (a few floats per step) so that a pickled copy
    replays them and continues bit for bit.

    Args:
        spec: The arm.
        obstacles: ``(K, 3)`` circles.
        q0: Start joint angles ``(n,)`` [rad].
        config: Physical constants.
    """

    def __init__(self, spec: ArmSpec, obstacles: Obstacles, q0: Joints, config: PhysicsConfig) -> None:
        self.spec, self.config = spec, config
        self.space = pymunk.Space()
        self.space.gravity = (0.0, -config.gravity)
        self.space.damping = config.damping
        self.space.collision_slop = 1e-4
        self.space.iterations = config.iterations
        self.bodies: list[pymunk.Body] = []
        self.motors: list[pymunk.SimpleMotor] = []
        self.pivots: list[pymunk.PivotJoint] = []
        self.contacts = 0
        self._build_arm(np.asarray(q0, dtype=np.float64))
        for x, y, r in np.asarray(obstacles, dtype=np.float64).reshape(-1, 3):
            shape = pymunk.Circle(self.space.static_body, float(r), offset=(float(x), float(y)))
            shape.collision_type = _OBSTACLE
            shape.friction = 0.5
            self.space.add(shape)
        self.space.on_collision(_LINK, _OBSTACLE, pre_solve=self._count_contact)
        self.space.on_collision(_LINK, _LINK, pre_solve=self._count_contact)
        self.targets = np.asarray(q0, dtype=np.float64).copy()
        self.speeds = np.zeros(spec.n_links)
        self.mode = "position"
        # What a pickle needs to rebuild this exact state; one entry per command and step.
        self._obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3).copy()
        self._q0 = np.asarray(q0, dtype=np.float64).copy()
        self._log: list[tuple[str, np.ndarray | None]] = []

    def _build_arm(self, q0: Joints) -> None:
        spec, cfg = self.spec, self.config
        l0, radius = spec.link_length, 0.5 * spec.link_width
        moment = pymunk.moment_for_segment(cfg.link_mass, (0, 0), (l0, 0), radius)
        prev = self.space.static_body
        phi, pos = 0.0, (0.0, 0.0)
        for i in range(spec.n_links):
            phi += float(q0[i])
            body = pymunk.Body(cfg.link_mass, moment)
            body.position, body.angle = pos, phi
            shape = pymunk.Segment(body, (0, 0), (l0, 0), radius)
            shape.collision_type = _LINK
            shape.friction = 0.5
            anchor_prev = (0.0, 0.0) if i == 0 else (l0, 0.0)
            pivot = pymunk.PivotJoint(prev, body, anchor_prev, (0.0, 0.0))
            pivot.collide_bodies = False
            limit = pymunk.RotaryLimitJoint(prev, body, -spec.joint_limit, spec.joint_limit)
            motor = pymunk.SimpleMotor(prev, body, 0.0)
            motor.max_force = cfg.max_torque
            self.space.add(body, shape, pivot, limit, motor)
            self.bodies.append(body)
            self.pivots.append(pivot)
            self.motors.append(motor)
            prev = body
            pos = (pos[0] + l0 * math.cos(phi), pos[1] + l0 * math.sin(phi))

    def _count_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        del space, data
        if arbiter.contact_point_set.points:
            self.contacts += 1

    # --------------------------------------------------------------- pickling
    def __getstate__(self) -> dict:
        """The build and every command since it: pymunk spaces do not round-trip bit-exactly,
        but replaying the same commands on the same build does."""
        return {
            "spec": self.spec,
            "config": self.config,
            "obstacles": self._obstacles,
            "q0": self._q0,
            "log": list(self._log),
        }

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["spec"], state["obstacles"], state["q0"], state["config"])
        for mode, values in state["log"]:
            if mode == "step":
                self.step()
            else:
                self.command(values, mode)

    # ------------------------------------------------------------------ state
    def joint_angles(self) -> Joints:
        """Joint angles ``(n,)`` [rad], relative to the previous link (joint 0 to the base)."""
        ang = np.fromiter((b.angle for b in self.bodies), dtype=np.float64, count=len(self.bodies))
        ang[1:] -= ang[:-1].copy()
        return ang

    def joint_state(self) -> tuple[Joints, FloatArray]:
        """Joint angles [rad] and speeds [rad/s], ``(n,)`` each, read in one pass."""
        raw = np.array([(b.angle, b.angular_velocity) for b in self.bodies])
        raw[1:] -= raw[:-1].copy()
        return raw[:, 0].copy(), raw[:, 1].copy()

    def joint_speeds(self) -> FloatArray:
        """Joint speeds ``(n,)`` [rad/s]."""
        w = np.fromiter((b.angular_velocity for b in self.bodies), dtype=np.float64, count=len(self.bodies))
        w[1:] -= w[:-1].copy()
        return w

    def pivot_drift(self) -> float:
        """Largest distance between the two anchors of any pivot [m]: how loose the joints are."""
        worst = 0.0
        for pivot in self.pivots:
            a = pivot.a.local_to_world(pivot.anchor_a)
            b = pivot.b.local_to_world(pivot.anchor_b)
            worst = max(worst, math.hypot(a[0] - b[0], a[1] - b[1]))
        return worst

    # ---------------------------------------------------------------- control
    def command(self, values: FloatArray, mode: str) -> None:
        """Set joint targets [rad] (``"position"``) or joint speeds [rad/s] (``"velocity"``)."""
        self._log.append((mode, np.array(values, dtype=np.float64)))
        if mode == "position":
            lim = self.spec.joint_limit
            self.targets = np.minimum(np.maximum(values, -lim), lim)
        else:
            vmax = self.config.max_speed
            self.speeds = np.minimum(np.maximum(values, -vmax), vmax)
        self.mode = mode

    def step(self) -> int:
        """Advance one control step; returns the number of contact events during it.

        The motors' speed commands are updated once per control step and held over its
        substeps (a sampled servo). No command may carry a joint past its limit within
        the step, as a servo drive stops at its limits; the limit joints are the backstop.
        """
        self._log.append(("step", None))
        self.contacts = 0
        cfg = self.config
        q = self.joint_angles()
        if self.mode == "position":
            rates = np.minimum(np.maximum(cfg.servo_gain * (self.targets - q), -cfg.max_speed), cfg.max_speed)
        else:
            rates = self.speeds
        lim, period = self.spec.joint_limit, cfg.control_period
        rates = np.minimum(np.maximum(rates, (-lim - q) / period), (lim - q) / period)
        # pymunk's motor drives b.w - a.w towards -rate.
        for motor, rate in zip(self.motors, rates.tolist()):
            motor.rate = -rate
        for _ in range(cfg.substeps):
            self.space.step(cfg.dt)
        return self.contacts
