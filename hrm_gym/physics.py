"""The pymunk simulation of the arm: the only module that imports pymunk.

Links are dynamic bodies carrying segment shapes of the link width, joined by pivot
joints with a rotary limit at the joint limit; adjacent links do not collide with each
other, non-adjacent links do; obstacles are static circles. Each joint has a motor
with a finite torque: in ``"position"`` mode a servo sets its speed from the angle
error every control step, in ``"velocity"`` mode it holds a commanded speed. At the end of
every control step the links are projected back onto a chain of closed pivots within the
joint limits (:meth:`ArmSim._project`).
"""

from __future__ import annotations

import functools
import math
import time
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
import pymunk
import pymunk.batch
from llvmlite import ir
from numba import carray, cfunc, njit, prange, types
from numba.extending import intrinsic
from numpy.typing import ArrayLike
from pymunk._chipmunk_cffi import ffi as _ffi
from pymunk._chipmunk_cffi import lib as _chipmunk

from hrm_gym import checks
from hrm_gym.collide import certified_gaps, motion_may_touch, peak_point_speed
from hrm_gym.kinematics import chain_points, joint_jacobians, joint_velocities
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import FloatArray, Joints, Obstacles

__all__ = [
    "PhysicsConfig",
    "ArmSim",
    "SimBatch",
    "CONTROL_MODES",
    "command_sims",
    "joint_torques",
    "step_sims",
    "time_bare_loop",
]

CONTROL_MODES = ("position", "velocity")
_LINK, _OBSTACLE = 1, 2
#: Fraction of a joint's error left after one second (pymunk's default leaves 0.18 %):
#: a pivot or limit pushed open by a contact or by gravity closes within a few steps.
_ERROR_BIAS = 1e-6
#: How far a step's link-point speed, measured at three instants, may be exceeded in between:
#: the travel bound that decides whether a link could reach a circle within the step.
_TRAVEL_MARGIN = 1.5
#: Joint error [rad] within which the servo's integral action accumulates (reset beyond it).
_INTEGRAL_BAND = 0.05
#: Fraction of a contact's overlap left after one second (pymunk's default leaves 0.18 %):
#: a link pressed into a circle by the motors is pushed out within a few steps.
_COLLISION_BIAS = 1e-8
#: Solver iterations in a step where a link may touch a circle or another link, per
#: iteration of a free step: pressed against a circle by the motors, a chain needs them to
#: hold its contacts (at 6 links the deepest a link sat in a circle over 16,000 soak steps
#: went from 13.6 to 6.0 mm).
_CONTACT_ITERATIONS = 3
#: Fewest solver iterations of a physics step, however finely a control step is cut.
_MIN_ITERATIONS = 10
#: Pivot gap [m] beyond which the end-of-step projection fits the joint angles to the pivots
#: rather than taking the links' own angles; a step that leaves every pivot closer than this
#: and every joint within its limits is not projected at all.
_FIT_GAP = 1e-4
#: What one batch read or write of the bodies carries: ``[angle, x, y, vx, vy, w]`` per body.
_STATE_FIELDS = (
    pymunk.batch.BodyFields.ANGLE
    | pymunk.batch.BodyFields.POSITION
    | pymunk.batch.BodyFields.VELOCITY
    | pymunk.batch.BodyFields.ANGULAR_VELOCITY
)


#: Entries a batch read's array keeps free at its end: pymunk's batch reader grows (reallocates)
#: its array once it comes within two entries of full, which an array it does not own must not.
_READ_SLACK = 8
#: Where the compiled kernels outside :func:`_plan_step` find their entries of a simulation's
#: ``_constants`` (link length, joint limit, control period, largest joint speed, base physics steps, solver
#: iterations), and how many it has.
_C_LINK_LENGTH, _C_LIMIT, _C_PERIOD, _C_MAX_SPEED, _C_SUBSTEPS, _C_ITERATIONS, _N_CONSTANTS = 0, 2, 3, 8, 10, 12, 13


class _SpaceCalls:
    """What compiled code needs to run a space's control step through Chipmunk's C functions.

    The rows of every body ``[angle, x, y, vx, vy, w]`` are read and written in one call each
    through pymunk's batch functions on fixed arrays, in the order of Chipmunk's body
    iteration (the dynamic bodies as they were added, then the static ones).
    :attr:`addresses` and :attr:`motor_addresses` begin a simulation's address table
    (:func:`_address_table`); they stay valid while this object and the space it was last
    bound to (:meth:`bind`) live.

    Args:
        bodies: How many bodies the spaces hold.
    """

    def __init__(self, bodies: int) -> None:
        self._space: Any = _ffi.NULL
        self._reader, self._writer, self._functions = _functions()
        #: What a read fills (beyond the rows, the slack pymunk's reader keeps free).
        self.read_rows = np.zeros(6 * bodies + _READ_SLACK)
        #: The rows :meth:`write` puts into the space, ``(bodies, 6)``; the space's state when bound.
        self.out = np.zeros((bodies, 6))
        self._read_buffer, self._write_buffer = pymunk.batch.Buffer(), pymunk.batch.Buffer()
        self._read_buffer.set_float_buf(self.read_rows)
        self._write_buffer.set_float_buf(self.out)
        self._read_data = _batch_data(self._read_buffer)
        self._write_data = _batch_data(self._write_buffer)
        #: The ``num`` fields of the read and write arrays, which a call must start at 0.
        self.read_count = _count_field(self._read_buffer)
        self.write_count = _count_field(self._write_buffer)
        self.addresses: list[int] = []
        self.motor_addresses: list[int] = []

    def bind(self, space: Any, motors: list[Any]) -> None:
        """Read and write ``space`` (all its bodies added) from now on; :attr:`out` gets its rows."""
        self._space = space
        self.out[:] = self.read(len(self.out))
        #: The addresses of the space, the C functions, the call data and the read and write
        #: arrays' ``num`` fields (the first entries of :func:`_address_table`), and of the motors.
        self.addresses = [_address(space), *self._functions, _address(self._read_data), _address(self._write_data)]
        self.addresses += [self.read_count.ctypes.data, self.write_count.ctypes.data]
        self.motor_addresses = [_address(m) for m in motors]

    def read(self, count: int) -> FloatArray:
        """A copy of the first ``count`` bodies' rows ``(count, 6)``, as the space has them now."""
        self.read_count[0] = 0
        _chipmunk.cpSpaceEachBody(self._space, self._reader, self._read_data)
        return self.read_rows[: 6 * count].reshape(count, 6).copy()

    def write(self) -> None:
        """Put :attr:`out` into the space."""
        self.write_count[0] = 0
        _chipmunk.cpSpaceEachBody(self._space, self._writer, self._write_data)


#: What a control step adds to a simulation's log (see :meth:`ArmSim.__getstate__`).
_STEP_ENTRY = ("step", None)

#: The entries of a simulation's address table (:func:`_address_table`), in order; the motors follow.
_TABLE_FIELDS = (
    "space",
    "step",
    "set_rate",
    "set_iterations",
    "each_body",
    "reader",
    "writer",
    "read_data",
    "write_data",
    "read_count",
    "write_count",
    "read_rows",
    "rows",
    "bodies",
    "links",
    "targets",
    "speeds",
    "integral",
    "motor_rates",
    "obstacles",
    "circles",
    "constants",
    "lever",
    "touching",
    "motors",
)
(
    _SPACE,
    _STEP,
    _SET_RATE,
    _SET_ITERATIONS,
    _EACH_BODY,
    _READER,
    _WRITER,
    _READ_DATA,
    _WRITE_DATA,
    _READ_COUNT,
    _WRITE_COUNT,
    _READ_ROWS,
    _ROWS,
    _BODIES,
    _LINKS,
    _TARGETS,
    _SPEEDS,
    _INTEGRAL,
    _MOTOR_RATES,
    _OBSTACLES,
    _CIRCLES,
    _CONSTANTS,
    _LEVER,
    _TOUCHING,
    _MOTORS,
) = range(len(_TABLE_FIELDS))


@functools.cache
def _functions() -> tuple[Any, Any, tuple[int, ...]]:
    """The batch reader and writer, and the addresses of the C functions a control step calls, in table order."""
    reader = _ffi.addressof(_chipmunk, "pmSpaceBodyGetIteratorFuncBatched")
    writer = _ffi.addressof(_chipmunk, "pmSpaceBodySetIteratorFuncBatched")
    names = ("cpSpaceStep", "cpSimpleMotorSetRate", "cpSpaceSetIterations", "cpSpaceEachBody")
    functions = tuple(_address(_ffi.addressof(_chipmunk, f)) for f in names)
    return reader, writer, (*functions, _address(reader), _address(writer))


def _address(cdata: Any) -> int:
    """The address of a cffi pointer or function, as an integer."""
    return int(_ffi.cast("intptr_t", cdata))


def _batch_data(buffer: pymunk.batch.Buffer) -> Any:
    """The call data of pymunk's batch read or write of :data:`_STATE_FIELDS` through ``buffer``."""
    data = _ffi.new("pmBatchedData *")
    data.fields = _STATE_FIELDS.value
    data.floatArray = buffer._float_arr
    data.intArray = buffer._int_arr
    return data


def _count_field(buffer: pymunk.batch.Buffer) -> np.ndarray:
    """The ``num`` field of ``buffer``'s float array, as a one-entry ``int32`` array on its memory."""
    floats = buffer._float_arr
    return np.frombuffer(_ffi.buffer(floats, _ffi.sizeof("pmFloatArray")), dtype=np.int32)[:1]


_VOID_P = ir.IntType(8).as_pointer()


def _c_caller(kinds: str) -> Any:
    """A compiled-code call of a C function ``void f(...)`` at an address: ``call(address, *args)``.

    ``kinds`` gives each parameter: ``p`` a pointer (passed as an ``int64`` address), ``d``
    a ``double``, ``i`` an ``int`` (passed as an ``int64``). Chipmunk's functions are called
    this way from the compiled control step: their addresses are read at run time, so the
    compiled code holds none and its cache stays valid from one process to the next.
    """
    llvm = {"p": _VOID_P, "d": ir.DoubleType(), "i": ir.IntType(32)}
    numba_types = {"p": types.int64, "d": types.float64, "i": types.int64}

    def typed(context: Any) -> Any:
        del context

        def codegen(context: Any, builder: Any, signature: Any, values: Any) -> Any:
            function = builder.inttoptr(
                values[0], ir.FunctionType(ir.VoidType(), [llvm[k] for k in kinds]).as_pointer()
            )
            passed = []
            for kind, value in zip(kinds, values[1:]):
                if kind == "p":
                    value = builder.inttoptr(value, _VOID_P)
                elif kind == "i":
                    value = builder.trunc(value, ir.IntType(32))
                passed.append(value)
            builder.call(function, passed)
            return context.get_dummy_value()

        return types.void(types.int64, *(numba_types[k] for k in kinds)), codegen

    # numba reads the parameters off the typing function, so it takes exactly len(kinds) + 1.
    if len(kinds) == 2:

        def typer2(context: Any, fn: Any, a: Any, b: Any) -> Any:
            return typed(context)

        return intrinsic(typer2)

    def typer3(context: Any, fn: Any, a: Any, b: Any, c: Any) -> Any:
        return typed(context)

    return intrinsic(typer3)


_call_pd = _c_caller("pd")  # cpSpaceStep, cpSimpleMotorSetRate
_call_pi = _c_caller("pi")  # cpSpaceSetIterations
_call_ppp = _c_caller("ppp")  # cpSpaceEachBody


def _pointer_to(item: Any) -> Any:
    """A compiled-code cast of an ``int64`` address to a pointer to ``item`` (a numba type), for ``carray``."""

    def typer(context: Any, address: Any) -> Any:
        del context, address

        def codegen(context: Any, builder: Any, signature: Any, values: Any) -> Any:
            return builder.inttoptr(values[0], context.get_value_type(types.CPointer(item)))

        return types.CPointer(item)(types.int64), codegen

    return intrinsic(typer)


_float_pointer = _pointer_to(types.float64)
_int32_pointer = _pointer_to(types.int32)


@cfunc(types.void(types.intp, types.intp, types.intp), cache=True)
def _count_touching(arbiter: int, space: int, counter: int) -> None:
    """Chipmunk's pre-solve callback: one more pair in touch (Chipmunk calls it only for pairs with contacts).

    Compiled, so that a physics step with contacts calls no Python and needs no interpreter lock.
    """
    count = carray(_float_pointer(counter), (1,))
    count[0] += 1.0


class _Parts:
    """A Chipmunk space and its bodies, shapes and constraints, made and freed through Chipmunk's C API.

    What pymunk's ``Space`` would hold, without its Python objects: they cost more to make than
    the whole rest of a reset, and a simulation needs none of what they add. A compiled
    pre-solve callback (:func:`_count_touching`) counts the pairs in touch, links with circles and
    links with each other; :meth:`free` frees everything (run by a finalizer when the
    simulation is collected).

    Args:
        config: Physical constants (gravity, damping, solver iterations).
    """

    def __init__(self, config: PhysicsConfig) -> None:
        self._config = config
        #: Pairs in touch counted since the count was last reset (what :func:`_count_touching` adds to).
        self.touching = np.zeros(1)
        self._callback = _ffi.cast("void(*)(struct cpArbiter *, struct cpSpace *, void *)", _count_touching.address)
        self._counter = _ffi.cast("void *", self.touching.ctypes.data)
        self.space: Any = _ffi.NULL
        self._bodies: list[Any] = []
        self._shapes: list[Any] = []
        self._constraints: list[Any] = []
        self.renew()

    def renew(self) -> None:
        """Free what there is and start an empty space, as a new one is made."""
        self.free()
        self.space = _chipmunk.cpSpaceNew()
        _chipmunk.cpSpaceSetGravity(self.space, (0.0, -self._config.gravity))
        _chipmunk.cpSpaceSetDamping(self.space, self._config.damping)
        _chipmunk.cpSpaceSetCollisionSlop(self.space, 1e-4)
        _chipmunk.cpSpaceSetIterations(self.space, self._config.iterations)
        _chipmunk.cpSpaceSetCollisionBias(self.space, _COLLISION_BIAS)
        for a, b in ((_LINK, _OBSTACLE), (_LINK, _LINK)):
            handler = _chipmunk.cpSpaceAddCollisionHandler(self.space, a, b)
            handler.preSolveFunc = self._callback
            handler.userData = self._counter
        self.touching[0] = 0.0

    @property
    def bodies(self) -> int:
        """How many bodies are in the space."""
        return len(self._bodies)

    def add_body(self, body: Any) -> Any:
        """Add ``body`` to the space; returns it."""
        self._bodies.append(body)
        _chipmunk.cpSpaceAddBody(self.space, body)
        return body

    def add_shape(self, shape: Any) -> None:
        """Add ``shape`` (its body already in) to the space."""
        self._shapes.append(shape)
        _chipmunk.cpSpaceAddShape(self.space, shape)

    def add_constraint(self, constraint: Any) -> None:
        """Add ``constraint`` to the space."""
        self._constraints.append(constraint)
        _chipmunk.cpSpaceAddConstraint(self.space, constraint)

    def free(self) -> None:
        """Take everything out of the space, free it, then free the space (if there is one)."""
        if self.space == _ffi.NULL:
            return
        for constraint in self._constraints:
            _chipmunk.cpSpaceRemoveConstraint(self.space, constraint)
            _chipmunk.cpConstraintFree(constraint)
        for shape in self._shapes:
            _chipmunk.cpSpaceRemoveShape(self.space, shape)
            _chipmunk.cpShapeFree(shape)
        for body in self._bodies:
            _chipmunk.cpSpaceRemoveBody(self.space, body)
            _chipmunk.cpBodyFree(body)
        self._constraints, self._shapes, self._bodies = [], [], []
        _chipmunk.cpSpaceFree(self.space)
        self.space = _ffi.NULL


#: Duration of a control step the defaults keep [s] (20 Hz).
CONTROL_PERIOD = 0.05
#: Largest physics time step [s]; beyond it the joint limits and pivots loosen.
MAX_DT = 0.01
#: Largest fixed substeps per control step.
MAX_SUBSTEPS = 100
#: Largest substeps a control step may be cut into where its motion is fast (``max_substeps``).
MAX_ADAPTIVE_SUBSTEPS = 1000
#: Largest joint speed command [rad/s].
MAX_JOINT_SPEED = 10.0
#: Largest |gravity| [m/s^2] (two Earth g).
MAX_GRAVITY = 20.0
#: Default linear density of a link [kg/m] (0.5 kg for a 0.1 m link).
LINK_DENSITY = 5.0
#: Angular acceleration the default torques give the straight arm at its base [rad/s^2].
REFERENCE_ACCELERATION = 5.0
#: Factor on the torque that holds the straight arm against gravity.
GRAVITY_MARGIN = 2.0


def joint_torques(spec: ArmSpec, link_mass: float, gravity: float) -> FloatArray:
    """Default motor torques ``(n,)`` [N m]: each joint can turn and hold what it carries.

    For the straight arm turning rigidly about its base at an angular acceleration
    ``a``, joint ``i`` (at ``x_i`` from the base, links of density ``rho = m / l0`` out to
    the reach ``L``) must pass on the moment ``a * J_i`` with
    ``J_i = rho * int_{x_i}^{L} s (s - x_i) ds`` (the inertia about the base for
    ``i = 0``), and hold the moment ``S_i = rho * int_{x_i}^{L} (s - x_i) ds`` of the
    links beyond it against gravity. Its torque is
    ``REFERENCE_ACCELERATION * J_i + GRAVITY_MARGIN * |gravity| * S_i``. For the default
    six links of 0.5 kg this is 1.8 N m at the base and 0.07 N m at the last joint;
    the torques grow as ``m L^2`` with the arm.
    """
    rho = link_mass / spec.link_length
    reach = spec.reach
    x = spec.link_length * np.arange(spec.n_links, dtype=np.float64)
    rigid = rho * ((reach**3 - x**3) / 3.0 - x * (reach**2 - x**2) / 2.0)
    moment = rho * 0.5 * (reach - x) ** 2
    return REFERENCE_ACCELERATION * rigid + GRAVITY_MARGIN * abs(gravity) * moment


@dataclass(frozen=True)
class PhysicsConfig:
    """Physical constants of the simulation.

    Attributes:
        dt: Physics time step [s], in ``(0, MAX_DT]``.
        substeps: Physics steps per control step, in ``[1, MAX_SUBSTEPS]``.
        link_mass: Mass of each link [kg].
        max_torque: Largest motor torque [N m], one value for every joint, or ``None``
            for :func:`joint_torques` (what each joint carries, with gravity).
        servo_gain: Position servo gain [1/s]: commanded speed = gain * angle error,
            updated once per control step; at most ``1 / control_period``, beyond which
            the sampled servo overshoots its target.
        servo_integral: Integral gain of the position servo [1/s^2], acting on a joint's
            error while it is within 0.05 rad of its target; ``None`` for ``gain^2 / 4``
            (critically damped) under gravity and 0 without, where no steady load holds
            the arm off its targets and integral action only slows settling.
        max_speed: Largest commanded joint speed [rad/s], in ``(0, MAX_JOINT_SPEED]``.
        max_point_speed: Largest speed of any link point the joint commands may add up
            to [m/s], a safety limit of the drive; ``None`` for none. It does not keep
            contacts from being missed: the substeps do (see ``max_substeps``).
        max_substeps: Most physics steps a control step may be cut into, in
            ``[substeps, MAX_ADAPTIVE_SUBSTEPS]``; ``None`` for ``8 * substeps`` (at most
            :data:`MAX_ADAPTIVE_SUBSTEPS`). A step runs as many substeps of
            ``control_period / count`` as keep every link point within half the link
            width of where the last contact test saw it (pymunk tests contacts once per
            physics step, so no circle or link is skipped); only commands faster than
            ``max_substeps`` can make safe are scaled down.
        gravity: Acceleration along -y [m/s^2]; 0 for a horizontal plane.
        damping: Fraction of velocity kept per second (pymunk's space damping).
        iterations: Constraint solver iterations per physics step where no link can touch
            a circle or another link within the step; three times as many where one can.
    """

    dt: float = 0.005
    substeps: int = 10
    link_mass: float = 0.5
    max_torque: float | None = None
    servo_gain: float = 5.0
    servo_integral: float | None = None
    max_speed: float = 1.0
    max_point_speed: float | None = None
    max_substeps: int | None = None
    gravity: float = 0.0
    damping: float = 0.5
    iterations: int = 20

    def __post_init__(self) -> None:
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_("dt", checks.number("dt", self.dt, 0.0, MAX_DT, low_open=True))
        set_("substeps", checks.integer("substeps", self.substeps, 1, MAX_SUBSTEPS))
        set_("link_mass", checks.number("link_mass", self.link_mass, 0.0, low_open=True))
        if self.max_torque is not None:
            set_("max_torque", checks.number("max_torque", self.max_torque, 0.0, low_open=True))
        set_("max_speed", checks.number("max_speed", self.max_speed, 0.0, MAX_JOINT_SPEED, low_open=True))
        gain_max = 1.0 / (self.dt * self.substeps)
        set_("servo_gain", checks.number("servo_gain", self.servo_gain, 0.0, gain_max, low_open=True))
        if self.servo_integral is not None:
            set_("servo_integral", checks.number("servo_integral", self.servo_integral, 0.0, gain_max**2))
        if self.max_point_speed is not None:
            set_("max_point_speed", checks.number("max_point_speed", self.max_point_speed, 0.0, low_open=True))
        if self.max_substeps is None:
            set_("max_substeps", min(MAX_ADAPTIVE_SUBSTEPS, 8 * self.substeps))
        else:
            most = checks.integer("max_substeps", self.max_substeps, self.substeps, MAX_ADAPTIVE_SUBSTEPS)
            set_("max_substeps", most)
        set_("gravity", checks.number("gravity", self.gravity, -MAX_GRAVITY, MAX_GRAVITY))
        set_("damping", checks.number("damping", self.damping, 0.0, 1.0, low_open=True))
        set_("iterations", checks.integer("iterations", self.iterations, 1, 1000))

    @classmethod
    def for_arm(
        cls,
        spec: ArmSpec,
        link_mass: float | None = None,
        dt: float | None = None,
        substeps: int | None = None,
        **kwargs: Any,
    ) -> PhysicsConfig:
        """The config for ``spec``, with the defaults that scale with the arm.

        ``link_mass=None`` gives ``LINK_DENSITY * link_length``. With neither ``dt`` nor
        ``substeps`` given, the control period stays :data:`CONTROL_PERIOD` and the physics
        step is at most 5 ms and short enough that the straight arm turning at
        ``max_speed`` about its base moves no link point more than half the link width
        in it: long thin arms get more substeps (and faster motions more still, see
        ``max_substeps``). With one of them given, the other keeps the control period.
        """
        mass = LINK_DENSITY * spec.link_length if link_mass is None else link_mass
        if dt is None and substeps is None:
            max_speed = kwargs.get("max_speed", cls.max_speed)
            speed = spec.reach * checks.number("max_speed", max_speed, 0.0, MAX_JOINT_SPEED, low_open=True)
            dt_max = 0.5 * spec.link_width / speed if spec.link_width > 0 else MAX_DT
            substeps = max(cls.substeps, math.ceil(CONTROL_PERIOD / min(cls.dt, dt_max) - 1e-9))
            substeps = min(substeps, MAX_SUBSTEPS)
        if dt is None:
            dt = CONTROL_PERIOD / checks.integer("substeps", substeps, 1, MAX_SUBSTEPS)
        if substeps is None:
            substeps = max(1, round(CONTROL_PERIOD / checks.number("dt", dt, 0.0, MAX_DT, low_open=True)))
        return cls(link_mass=mass, dt=dt, substeps=substeps, **kwargs)

    @property
    def control_period(self) -> float:
        """Duration of one control step [s]."""
        return self.dt * self.substeps

    def integral_gain(self) -> float:
        """The servo's integral gain [1/s^2] (see ``servo_integral``)."""
        if self.servo_integral is not None:
            return self.servo_integral
        return 0.25 * self.servo_gain**2 if self.gravity != 0.0 else 0.0

    def torques(self, spec: ArmSpec) -> FloatArray:
        """Motor torque of every joint ``(n,)`` [N m]."""
        return np.array(_torques(self, spec))

    def step_travel(self, spec: ArmSpec) -> float:
        """Farthest a link point may move in one physics step [m]: half the link width."""
        return 0.5 * spec.link_width if spec.link_width > 0 else math.inf


@functools.lru_cache(maxsize=64)
def _torques(config: PhysicsConfig, spec: ArmSpec) -> tuple[float, ...]:
    """:meth:`PhysicsConfig.torques`, worked out once per configuration and arm (every reset builds the motors)."""
    if config.max_torque is not None:
        return (float(config.max_torque),) * spec.n_links
    return tuple(joint_torques(spec, config.link_mass, config.gravity).tolist())


class ArmSim:
    """One episode's Chipmunk space (pymunk's physics): the arm at ``q0`` (at rest) among static circles.

    It keeps a log of its commands (a few floats per step) so that a pickled copy
    replays them and continues bit for bit. :meth:`restart` begins the next episode in the same
    object, as a new one would.

    Args:
        spec: The arm.
        obstacles: ``(K, 3)`` circles.
        q0: Start joint angles ``(n,)`` [rad].
        config: Physical constants.
    """

    def __init__(self, spec: ArmSpec, obstacles: Obstacles, q0: Joints, config: PhysicsConfig) -> None:
        self.spec, self.config = spec, config
        self._parts = _Parts(config)
        weakref.finalize(self, self._parts.free)
        #: The batches that step this simulation and its row in each (see :class:`SimBatch`).
        self._batches: list[tuple[weakref.ref[SimBatch], int]] = []
        #: Set to keep where the links are after each physics step of a control step in
        #: ``substep_links``, ``(n, 3)`` rows ``[angle, x, y]`` of each link's origin (for the
        #: soak's contact audit; costs a state read per physics step).
        self.record_substeps = False
        #: The links' rows as the last step left them (what joint_state reads), updated in place;
        #: read from the space first where not ``_fresh``.
        self._links = np.zeros((spec.n_links, 6))
        self.targets = np.zeros(spec.n_links)
        self.speeds = np.zeros(spec.n_links)
        self._integral = np.zeros(spec.n_links)
        self._motor_rates = np.zeros(spec.n_links)
        self._step_travel = config.step_travel(spec)
        self._lever = spec.link_length * np.arange(spec.n_links, 0, -1, dtype=np.float64)
        # What every step's plan reads (see _plan_step): link length, link width, joint limit,
        # control period, physics step, step travel, servo gain, integral gain, largest joint
        # speed, largest point speed, base and most physics steps, solver iterations.
        speed_limit = math.inf if config.max_point_speed is None else config.max_point_speed
        self._constants = np.array(
            [
                spec.link_length,
                spec.link_width,
                spec.joint_limit,
                config.control_period,
                config.dt,
                self._step_travel,
                config.servo_gain,
                config.integral_gain(),
                config.max_speed,
                speed_limit,
                config.substeps,
                config.max_substeps or config.substeps,
                config.iterations,
            ]
        )
        self._io = _SpaceCalls(spec.n_links + 2)  # the links, the space's static body and the ground
        self._rows = self._io.out
        self._start(obstacles, q0)

    def restart(self, obstacles: Obstacles, q0: Joints) -> None:
        """Start a new episode in this simulation: afterwards it is what ``ArmSim(spec, obstacles, q0, config)`` is.

        The space is made anew (Chipmunk keeps no state from the last episode); the arrays
        and the compiled code's calls are kept, which is most of what building costs.
        """
        self._parts.renew()
        self.record_substeps = False
        self._start(obstacles, q0)

    def _start(self, obstacles: Obstacles, q0: Joints) -> None:
        """Build the arm at ``q0`` among ``obstacles`` in the (empty) space and set every episode's state."""
        config = self.config
        #: The Chipmunk space (a ``cpSpace *``), alive while this simulation is and until :meth:`restart`.
        self.space = self._parts.space
        #: The links' bodies and the joints' motors, in order (Chipmunk pointers).
        self.bodies: list[Any] = []
        self.motors: list[Any] = []
        #: What the last step's projection corrected: the largest joint excess past its
        #: limit [rad] and the largest pivot gap [m] the substeps left (see :meth:`_project`).
        self.correction = (0.0, 0.0)
        #: Physics steps the last control step was cut into (see :func:`_step_space`).
        self.last_substeps = config.substeps
        self.substep_links: list[FloatArray] | None = None
        self._fresh = False
        q0 = np.asarray(q0, dtype=np.float64)
        self._build_arm(q0)
        # The obstacles get a static body of their own: link 0 is pinned to the space's
        # static body with collide_bodies=False, which would drop every link-0 contact.
        ground = self._parts.add_body(_chipmunk.cpBodyNewStatic())
        for x, y, r in np.asarray(obstacles, dtype=np.float64).reshape(-1, 3).tolist():
            shape = _chipmunk.cpCircleShapeNew(ground, r, (x, y))
            _chipmunk.cpShapeSetCollisionType(shape, _OBSTACLE)
            _chipmunk.cpShapeSetFriction(shape, 0.5)
            self._parts.add_shape(shape)
        self.targets[:] = q0
        self.speeds[:] = 0.0
        self._integral[:] = 0.0
        self._motor_rates[:] = 0.0
        self.mode = "position"
        # What a pickle needs to rebuild this exact state; one entry per command and step.
        self._obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3).copy()
        self._q0 = q0.copy()
        self._log: list[tuple[str, np.ndarray | None]] = []
        self._space_iterations = config.iterations
        self._io.bind(self.space, self.motors)
        self._table = _address_table(self)
        for ref, row in self._batches:
            batch = ref()
            if batch is not None:
                batch.tables[row] = self._table

    def _build_arm(self, q0: Joints) -> None:
        """Add the links, their pivots, limits and motors, in the order pymunk's ``Space.add`` would."""
        spec, cfg, parts = self.spec, self.config, self._parts
        l0, radius = spec.link_length, 0.5 * spec.link_width
        moment = _chipmunk.cpMomentForSegment(cfg.link_mass, (0.0, 0.0), (l0, 0.0), radius)
        prev = parts.add_body(_chipmunk.cpBodyNewStatic())
        phi, pos = 0.0, (0.0, 0.0)
        torques = _torques(cfg, spec)
        links = []
        for i, angle in enumerate(np.asarray(q0, dtype=np.float64).tolist()):
            phi += angle
            body = _chipmunk.cpBodyNew(cfg.link_mass, moment)
            _chipmunk.cpBodySetPosition(body, pos)
            _chipmunk.cpBodySetAngle(body, phi)
            shape = _chipmunk.cpSegmentShapeNew(body, (0.0, 0.0), (l0, 0.0), radius)
            _chipmunk.cpShapeSetCollisionType(shape, _LINK)
            _chipmunk.cpShapeSetFriction(shape, 0.5)
            pivot = _chipmunk.cpPivotJointNew2(prev, body, (0.0, 0.0) if i == 0 else (l0, 0.0), (0.0, 0.0))
            _chipmunk.cpConstraintSetCollideBodies(pivot, False)
            limit = _chipmunk.cpRotaryLimitJointNew(prev, body, -spec.joint_limit, spec.joint_limit)
            motor = _chipmunk.cpSimpleMotorNew(prev, body, 0.0)
            _chipmunk.cpConstraintSetMaxForce(motor, torques[i])
            _chipmunk.cpConstraintSetErrorBias(pivot, _ERROR_BIAS)
            _chipmunk.cpConstraintSetErrorBias(limit, _ERROR_BIAS)
            links.append((body, shape, pivot, limit, motor))
            self.motors.append(motor)
            prev = body
            pos = (pos[0] + l0 * math.cos(phi), pos[1] + l0 * math.sin(phi))
        # pymunk's Space.add puts the bodies in first, then the rest in the order given.
        self.bodies = [parts.add_body(body) for body, *_ in links]
        for _, shape, pivot, limit, motor in links:
            parts.add_shape(shape)
            for constraint in (pivot, limit, motor):
                parts.add_constraint(constraint)

    @property
    def contacts(self) -> int:
        """Pairs in touch (a link with a circle or another link) counted over the last control step's physics steps."""
        return int(self._parts.touching[0])

    @contacts.setter
    def contacts(self, value: int) -> None:
        self._parts.touching[0] = value

    # --------------------------------------------------------------- pickling
    def __getstate__(self) -> dict:
        """The build and every command since it.

        pymunk spaces do not round-trip bit-exactly, but replaying the same commands on
        the same build does.
        """
        return {
            "spec": self.spec,
            "config": self.config,
            "obstacles": self._obstacles,
            "q0": self._q0,
            "log": list(self._log),
        }

    def __setstate__(self, state: dict) -> None:
        ArmSim.__init__(self, state["spec"], state["obstacles"], state["q0"], state["config"])
        for mode, values in state["log"]:
            if mode == "step":
                self.step()
            else:
                self.command(values, mode)

    # ------------------------------------------------------------------ state
    def _body_state(self) -> FloatArray:
        """``(n, 6)`` rows ``[angle, x, y, vx, vy, w]`` of the links, in one batch read.

        The links are the space's first dynamic bodies, in the order they were added.
        """
        return self._io.read(len(self.bodies))

    def joint_angles(self) -> Joints:
        """Joint angles ``(n,)`` [rad], relative to the previous link (joint 0 to the base)."""
        return self.joint_state()[0]

    def link_rows(self) -> FloatArray:
        """The links' rows ``(n, 6)`` ``[angle, x, y, vx, vy, w]`` as the last step left them.

        The simulation's own array, which the next step updates in place: do not write to it,
        and copy it to keep it.
        """
        if not self._fresh:
            self._links[:] = self._body_state()
            self._fresh = True
        return self._links

    def joint_state(self) -> tuple[Joints, FloatArray]:
        """Joint angles [rad] and speeds [rad/s], ``(n,)`` each, read in one pass."""
        state = self.link_rows()
        return _relative(state[:, 0]), _relative(state[:, 5])

    def joint_speeds(self) -> FloatArray:
        """Joint speeds ``(n,)`` [rad/s]."""
        return self.joint_state()[1]

    def pivot_drift(self) -> float:
        """Largest distance between the two anchors of any pivot [m]: how loose the joints are."""
        rows, l0 = self._body_state(), self.spec.link_length
        ends = rows[:, 1:3] + l0 * np.stack((np.cos(rows[:, 0]), np.sin(rows[:, 0])), axis=1)
        anchors = np.vstack(([0.0, 0.0], ends[:-1]))  # where each link's pivot is on its parent
        return float(np.hypot(*(rows[:, 1:3] - anchors).T).max())

    # ---------------------------------------------------------------- control
    def command(self, values: FloatArray, mode: str) -> None:
        """Set joint targets [rad] (``"position"``) or joint speeds [rad/s] (``"velocity"``).

        ``targets`` and ``speeds`` are updated in place (compiled code reads them by address).
        """
        self._command_own(np.array(values, dtype=np.float64), mode)

    def _command_own(self, values: FloatArray, mode: str) -> None:
        """:meth:`command` of a ``float64`` array made for it that the caller does not keep (it is logged as it is)."""
        self._log.append((mode, values))
        if mode == "position":
            _clip_into(values, self.spec.joint_limit, self.targets)
        else:
            _clip_into(values, self.config.max_speed, self.speeds)
        self.mode = mode

    def command_action(self, action: FloatArray, scale: float, mode: str) -> None:
        """:meth:`command` of ``targets + scale * action`` (``"position"``) or ``scale * action`` (``"velocity"``).

        In one compiled call, as :func:`command_sims` commands many; ``mode`` is not checked.
        """
        values = np.empty(self.spec.n_links)
        _command_row(self._table, action, scale, mode == "position", values)
        self._log.append((mode, values))
        self.mode = mode

    def step(self) -> int:
        """Advance one control step; returns the number of contact events during it.

        The motors' speed commands are updated once per control step and held over its
        substeps (a sampled servo); the links start the step at the velocities the commands
        give them, as a stiff joint speed loop would, except in a step after a contact
        (see :func:`_plan_step`). No command may carry a joint past its limit within the
        step, as a servo drive stops at its limits; the limit joints are the backstop.
        """
        if self.record_substeps:
            touching, position = self._start_step(), self.mode == "position"
            count, self._space_iterations = _prepare_step(self._table, position, touching, self._space_iterations)
            self.last_substeps = count
            self._settle(*self._recorded_substeps(self.config.control_period / count, count))
        else:
            self._begin_step()
            count, self._space_iterations, excess, gap, _ = _step_space(
                self._table, self.mode == "position", self._space_iterations
            )
            self.last_substeps, self.substep_links = count, None
            self._settle(excess, gap)
        return self.contacts

    def _begin_step(self) -> None:
        """Log a control step and have the links' rows at hand for its plan."""
        self._log.append(_STEP_ENTRY)
        if not self._fresh:
            self.link_rows()

    def _start_step(self) -> bool:
        """:meth:`_begin_step`, and read and clear the contact count; returns whether the last step touched."""
        self._begin_step()
        count = self._parts.touching
        touching = bool(count[0] > 0.0)
        count[0] = 0.0
        self._fresh = False  # the plan writes the links' start velocities into the space
        return touching

    def _recorded_substeps(self, dt: float, count: int) -> tuple[float, float]:
        """:func:`_step_space`'s physics steps through pymunk's API, the links after each kept in ``substep_links``."""
        self.substep_links = []
        for _ in range(count):
            _chipmunk.cpSpaceStep(self.space, dt)
            self.substep_links.append(self._body_state()[:, :3])
        self._links[:] = self._body_state()
        return _step_error(self._links, self.spec.joint_limit, self.spec.link_length)

    def _settle(self, excess: float, gap: float) -> None:
        """End a control step whose physics left a joint ``excess`` and a pivot ``gap`` (see :meth:`_project`)."""
        self.correction = (excess, gap)
        self._fresh = True
        if excess or gap > _FIT_GAP:
            self._project()

    def _project(self) -> None:
        """Put the links back on a chain of closed pivots within the joint limits, as near as may be.

        Post-stabilisation (Cline and Pai, 2003): pymunk's iterative solver leaves pivots
        open by up to a few millimetres and lets a joint pass its limit where a contact
        whips a light link against it (the limit acts only once crossed) or the arm is
        jammed against a circle or itself. At the end of every control step the links are
        placed by forward kinematics from joint angles fitted to where the pivots are (one
        least-squares step, :func:`_least_motion`), each joint past its limit put back on it
        and the others moved so that the joint points move least: placing the links by
        their own angles, or turning the links beyond a joint with it, would shift them
        into whatever opened the pivot or pushed the joint. The links get the velocities of
        the measured joint speeds, less any speed out of a limit, corrected the same way.
        ``correction`` keeps the largest excess and pivot gap that this removed; a step that
        leaves every pivot within :data:`_FIT_GAP` and every joint within its limits is not
        projected (see :meth:`_settle`). The links' rows are projected in place.
        """
        lim, l0, state = self.spec.joint_limit, self.spec.link_length, self._links
        q = _relative(state[:, 0])
        origin = state[:, 1] + 1j * state[:, 2]
        ends = origin + l0 * np.exp(1j * state[:, 0])
        starts = np.concatenate(([0j], ends[:-1]))  # where each link's pivot is on its parent
        rates = _relative(state[:, 5])
        over = np.abs(q) > lim
        pivots = np.concatenate([0.5 * (origin + starts), ends[-1:]])
        jac = joint_jacobians(q, self.spec).reshape(-1, q.size)
        miss = (np.stack([pivots.real, pivots.imag], axis=1) - chain_points(q, l0)).ravel()
        q = np.clip(q + _least_motion(jac, over, np.clip(q, -lim, lim) - q, miss), -lim, lim)
        out = ((q >= lim) & (rates > 0.0)) | ((q <= -lim) & (rates < 0.0))
        if out.any():
            jac = joint_jacobians(q, self.spec).reshape(-1, q.size)
            rates = rates + _least_motion(jac, out, -rates, np.zeros(jac.shape[0]))
        state[:, 0] = np.cumsum(q)
        state[:, 1:3] = chain_points(q, l0)[:-1]
        state[:, 3:5] = joint_velocities(q, rates, l0)[:-1]
        state[:, 5] = np.cumsum(rates)
        self._rows[: len(self.bodies)] = state
        self._io.write()


def command_sims(sims: Sequence[ArmSim], actions: FloatArray, scale: float, mode: str) -> None:
    """Command each simulation by its row of ``actions``, as :meth:`ArmSim.command` of ``scale`` times it.

    In ``"position"`` mode relative to the simulation's targets (``targets + scale * action``),
    in ``"velocity"`` mode as joint speeds (``scale * action``); clipped and logged as
    :meth:`ArmSim.command` does, in one compiled call for all.
    """
    if mode not in CONTROL_MODES:
        raise ValueError(f"mode must be one of {CONTROL_MODES}, got {mode!r}")
    if not sims:
        return
    if len({sim._table.size for sim in sims}) > 1:
        for sim, a in zip(sims, np.asarray(actions, dtype=np.float64)):
            sim.command(sim.targets + scale * a if mode == "position" else scale * a, mode)
        return
    SimBatch(sims).command(None, actions, scale, mode)


def step_sims(sims: Sequence[ArmSim], threads: int = 1) -> list[int]:
    """Advance every simulation one control step, as :meth:`ArmSim.step` does; returns their contact counts.

    Simulations of one size step as a :class:`SimBatch` (their physics on ``threads`` threads);
    of different sizes, one by one.
    """
    if len(sims) < 2 or len({sim._table.size for sim in sims}) > 1:
        return [sim.step() for sim in sims]
    return SimBatch(sims).step(None, threads).tolist()


class SimBatch:
    """Simulations of one arm size, commanded, stepped and read together, each exactly as it would be alone.

    The commands of all simulations are one compiled call, and so are their control steps
    (contact counts, plans, physics steps and reads, :func:`_step_space`), through a stacked
    copy of their address tables (a simulation that starts again, :meth:`ArmSim.restart`,
    writes its new row). The steps run without the GIL, on Numba's threads where more than one
    is asked for, each thread taking the next simulation as it is free.

    Args:
        sims: The simulations, at least one, all of one arm size.
    """

    def __init__(self, sims: Sequence[ArmSim]) -> None:
        self.sims = list(sims)
        if not self.sims:
            raise ValueError("sims must hold at least one simulation")
        if len({sim._table.size for sim in self.sims}) > 1:
            raise ValueError("sims must all be of one arm size")
        self.tables = np.stack([sim._table for sim in self.sims])
        self.n_links = self.sims[0].spec.n_links
        ref = weakref.ref(self)
        for row, sim in enumerate(self.sims):
            # Batches made for one call (step_sims, command_sims) are gone by the next: drop them.
            sim._batches = [(old, i) for old, i in sim._batches if old() is not None]
            sim._batches.append((ref, row))

    def __reduce__(self) -> tuple[type[SimBatch], tuple[list[ArmSim]]]:
        """Pickled as its simulations: the copy stacks the tables of theirs, not the addresses of these."""
        return SimBatch, (self.sims,)

    def _chosen(self, idx: np.ndarray | None) -> tuple[list[ArmSim], np.ndarray]:
        """Simulations ``idx`` (``None``: all) and their address tables."""
        if idx is None:
            return self.sims, self.tables
        return [self.sims[i] for i in idx.tolist()], self.tables[idx]

    def command(self, idx: np.ndarray | None, actions: ArrayLike, scale: float, mode: str) -> None:
        """Command simulations ``idx`` (``None``: all) by the rows of ``actions``, as :func:`command_sims`."""
        sims, tables = self._chosen(idx)
        actions = np.asarray(actions, dtype=np.float64)
        shape = (len(sims), self.n_links)
        if actions.shape != shape:
            raise ValueError(f"actions must have shape {shape}, got {actions.shape}")
        values = np.empty(shape)
        _command_rows(tables, actions, scale, mode == "position", values)
        for sim, row in zip(sims, values):
            sim._log.append((mode, row))
            sim.mode = mode

    def step(self, idx: np.ndarray | None, threads: int = 1) -> np.ndarray:
        """Advance simulations ``idx`` (``None``: all) one control step, as :meth:`ArmSim.step`; returns their contacts.

        Args:
            idx: Which simulations.
            threads: Threads for their physics (at most Numba's ``NUMBA_NUM_THREADS``).
        """
        sims, tables = self._chosen(idx)
        if any(sim.record_substeps for sim in sims):  # an audit of the substeps
            return np.array([sim.step() for sim in sims], dtype=np.int64)
        for sim in sims:
            sim._begin_step()
        position = np.array([sim.mode == "position" for sim in sims], dtype=np.bool_)
        iterations = np.array([sim._space_iterations for sim in sims], dtype=np.int64)
        count = len(sims)
        counts, contacts = np.empty(count, dtype=np.int64), np.empty(count, dtype=np.int64)
        errors = np.empty((count, 2))
        _step_all(tables, position, iterations, counts, errors, contacts, threads)
        for sim, steps, wanted, (excess, gap) in zip(sims, counts.tolist(), iterations.tolist(), errors.tolist()):
            sim.last_substeps, sim._space_iterations, sim.substep_links = steps, wanted, None
            sim.correction, sim._fresh = (excess, gap), True
            if excess or gap > _FIT_GAP:
                sim._project()
        return contacts

    def read(self, idx: np.ndarray | None, rows: FloatArray, servo: FloatArray) -> None:
        """Copy simulations ``idx``'s links' rows into ``rows`` ``(N, n, 6)``, their servo targets into ``servo``."""
        _gather(self._chosen(idx)[1], rows, servo)


def _step_all(
    tables: np.ndarray,
    position: np.ndarray,
    iterations: np.ndarray,
    counts: np.ndarray,
    errors: FloatArray,
    contacts: np.ndarray,
    threads: int,
) -> None:
    """:func:`_step_spaces`, on ``threads`` of Numba's threads (1: this one)."""
    threads = min(threads, numba.config.NUMBA_NUM_THREADS, tables.shape[0])  # type: ignore[attr-defined]
    if threads < 2:
        _step_spaces(tables, position, iterations, counts, errors, contacts)
        return
    before, chunk = numba.get_num_threads(), numba.set_parallel_chunksize(1)
    numba.set_num_threads(threads)
    try:
        _step_spaces_parallel(tables, position, iterations, counts, errors, contacts)
    finally:
        numba.set_num_threads(before)
        numba.set_parallel_chunksize(chunk)


def time_bare_loop(sim: ArmSim, rates: FloatArray) -> float:
    """Seconds a plain pymunk loop takes to run ``sim``'s space through a control step per row of ``rates``.

    The floor under the env's step, for benchmarks: each row ``(n,)`` is written to the
    motors (Chipmunk's setter, which pymunk's ``rate`` property calls), then ``substeps``
    calls of Chipmunk's ``cpSpaceStep`` through pymunk's binding at the base physics step and
    the base solver iterations; no servo, substep choice, projection or reading.
    """
    cfg, space = sim.config, sim.space
    _chipmunk.cpSpaceSetIterations(space, cfg.iterations)
    set_rate, step = _chipmunk.cpSimpleMotorSetRate, _chipmunk.cpSpaceStep
    start = time.perf_counter()
    for row in np.asarray(rates, dtype=np.float64).tolist():
        for motor, rate in zip(sim.motors, row):
            set_rate(motor, rate)
        for _ in range(cfg.substeps):
            step(space, cfg.dt)
    return time.perf_counter() - start


def _address_table(sim: ArmSim) -> np.ndarray:
    """The addresses and sizes compiled code reads a simulation by (the entries of :data:`_TABLE_FIELDS`).

    Every array in it is the simulation's own, updated in place, so the table stays valid
    while the simulation lives.
    """
    entries = [
        sim._io.read_rows.ctypes.data,
        sim._rows.ctypes.data,
        len(sim._rows),
        sim._links.ctypes.data,
        sim.targets.ctypes.data,
        sim.speeds.ctypes.data,
        sim._integral.ctypes.data,
        sim._motor_rates.ctypes.data,
        sim._obstacles.ctypes.data,
        len(sim._obstacles),
        sim._constants.ctypes.data,
        sim._lever.ctypes.data,
        sim._parts.touching.ctypes.data,
    ]
    return np.array(sim._io.addresses + entries + sim._io.motor_addresses, dtype=np.int64)


@njit(cache=True)
def _floats(address: int, shape: Any) -> FloatArray:
    """The ``float64`` array of ``shape`` at ``address``."""
    return carray(_float_pointer(address), shape)


@njit(cache=True)
def _prepare_step(table: np.ndarray, position: bool, touching: bool, iterations: int) -> tuple[int, int]:
    """Plan a control step (:func:`_plan_step`) and set the space up for it; returns its physics steps and iterations.

    The simulation is read through its address table (:func:`_address_table`). The motors get
    their rates, the space its solver iterations for the step (set only where they change from
    ``iterations``) and, unless ``touching``, the links their rows.
    """
    n, bodies, k = table.shape[0] - _MOTORS, table[_BODIES], table[_CIRCLES]
    constants = _floats(table[_CONSTANTS], (_N_CONSTANTS,))
    motor_rates = _floats(table[_MOTOR_RATES], (n,))
    count, free = _plan_step(
        _floats(table[_LINKS], (n, 6)),
        _floats(table[_TARGETS], (n,)),
        _floats(table[_INTEGRAL], (n,)),
        _floats(table[_SPEEDS], (n,)),
        position,
        touching,
        _floats(table[_OBSTACLES], (k, 3)),
        _floats(table[_LEVER], (n,)),
        _floats(table[_ROWS], (bodies, 6)),
        constants,
        motor_rates,
    )
    for i in range(n):
        _call_pd(table[_SET_RATE], table[_MOTORS + i], motor_rates[i])
    per_step = int(constants[_C_ITERATIONS]) * (1 if free else _CONTACT_ITERATIONS)
    wanted = _iterations(per_step, int(constants[_C_SUBSTEPS]), count)
    if wanted != iterations:
        _call_pi(table[_SET_ITERATIONS], table[_SPACE], wanted)
    if not touching:
        carray(_int32_pointer(table[_WRITE_COUNT]), (1,))[0] = 0
        _call_ppp(table[_EACH_BODY], table[_SPACE], table[_WRITER], table[_WRITE_DATA])
    return count, wanted


@njit(cache=True, nogil=True)
def _run_steps(table: np.ndarray, dt: float, count: int) -> None:
    """Run ``count`` Chipmunk steps of ``dt`` on the simulation of address table ``table``."""
    for _ in range(count):
        _call_pd(table[_STEP], table[_SPACE], dt)


@njit(cache=True, nogil=True)
def _read_links(table: np.ndarray) -> tuple[float, float]:
    """Read the links' rows into the simulation's own; returns what :func:`_step_error` finds in them."""
    n = table.shape[0] - _MOTORS
    carray(_int32_pointer(table[_READ_COUNT]), (1,))[0] = 0
    _call_ppp(table[_EACH_BODY], table[_SPACE], table[_READER], table[_READ_DATA])
    links = _floats(table[_LINKS], (n, 6))
    links[:, :] = _floats(table[_READ_ROWS], (n, 6))
    constants = _floats(table[_CONSTANTS], (_N_CONSTANTS,))
    return _step_error(links, constants[_C_LIMIT], constants[_C_LINK_LENGTH])


@njit(cache=True)
def _command_rows(tables: np.ndarray, actions: FloatArray, scale: float, position: bool, values: FloatArray) -> None:
    """Each simulation's command of :func:`command_sims` into ``values``, and clipped into its targets or speeds."""
    for i in range(tables.shape[0]):
        _command_row(tables[i], actions[i], scale, position, values[i])


@njit(cache=True)
def _command_row(table: np.ndarray, action: FloatArray, scale: float, position: bool, values: FloatArray) -> None:
    """One simulation's command of ``scale`` times ``action`` into ``values``, clipped into its targets or speeds."""
    n = table.shape[0] - _MOTORS
    constants = _floats(table[_CONSTANTS], (_N_CONSTANTS,))
    if position:
        targets = _floats(table[_TARGETS], (n,))
        for j in range(n):
            values[j] = targets[j] + action[j] * scale
        _clip_into(values, constants[_C_LIMIT], targets)
    else:
        for j in range(n):
            values[j] = action[j] * scale
        _clip_into(values, constants[_C_MAX_SPEED], _floats(table[_SPEEDS], (n,)))


@njit(cache=True, nogil=True)
def _step_space(table: np.ndarray, position: bool, iterations: int) -> tuple[int, int, float, float, int]:
    """One simulation's control step through its address table, as :meth:`ArmSim.step` makes it.

    The contact count read and cleared, :func:`_prepare_step`, the physics steps over the control
    period and :func:`_read_links`. Returns the physics steps, the solver iterations, the joint
    excess and pivot gap found, and the new contact count.
    """
    count = _floats(table[_TOUCHING], (1,))
    touching = count[0] > 0.0
    count[0] = 0.0
    steps, wanted = _prepare_step(table, position, touching, iterations)
    _run_steps(table, _floats(table[_CONSTANTS], (_N_CONSTANTS,))[_C_PERIOD] / steps, steps)
    excess, gap = _read_links(table)
    return steps, wanted, excess, gap, int(count[0])


@njit(cache=True, nogil=True)
def _step_spaces(
    tables: np.ndarray, position: np.ndarray, iterations: np.ndarray, counts: np.ndarray, errors: FloatArray,
    contacts: np.ndarray,
) -> None:  # fmt: skip
    """:func:`_step_space` of every simulation (a row of ``tables``), in this thread.

    Writes the physics steps into ``counts``, the solver iterations into ``iterations``, the
    joint excess and pivot gap into ``errors`` ``(N, 2)`` and the contact counts into ``contacts``.
    """
    for i in range(tables.shape[0]):
        counts[i], iterations[i], errors[i, 0], errors[i, 1], contacts[i] = _step_space(
            tables[i], position[i], iterations[i]
        )


@njit(cache=True, nogil=True, parallel=True)
def _step_spaces_parallel(
    tables: np.ndarray, position: np.ndarray, iterations: np.ndarray, counts: np.ndarray, errors: FloatArray,
    contacts: np.ndarray,
) -> None:  # fmt: skip
    """:func:`_step_spaces` on Numba's threads (with a chunk size of 1, each takes the next free simulation)."""
    for i in prange(tables.shape[0]):
        counts[i], iterations[i], errors[i, 0], errors[i, 1], contacts[i] = _step_space(
            tables[i], position[i], iterations[i]
        )


@njit(cache=True)
def _gather(tables: np.ndarray, rows: FloatArray, servo: FloatArray) -> None:
    """Every simulation's links' rows into ``rows`` ``(N, n, 6)`` and servo targets into ``servo`` ``(N, n)``."""
    n = tables.shape[1] - _MOTORS
    for i in range(tables.shape[0]):
        rows[i] = _floats(tables[i, _LINKS], (n, 6))
        servo[i] = _floats(tables[i, _TARGETS], (n,))


@njit(cache=True)
def _iterations(per_step: int, substeps: int, count: int) -> int:
    """Solver iterations per physics step when a control step of ``substeps`` is cut into ``count``.

    The solver's work per control step stays what ``per_step`` iterations over ``substeps``
    give: small steps with few iterations hold joints and contacts at least as well as
    large ones with many (Macklin et al., "Small Steps in Physics Simulation", 2019).
    """
    return max(_MIN_ITERATIONS, math.ceil(per_step * substeps / count))


def _relative(absolute: FloatArray) -> FloatArray:
    """Each link's angle (or turn rate) relative to the link before it; link 0's to the base."""
    out = absolute.copy()
    out[1:] -= absolute[:-1]
    return out


@njit(cache=True)
def _plan_step(
    state: FloatArray,
    targets: Joints,
    integral: FloatArray,
    speeds: FloatArray,
    position: bool,
    touching: bool,
    circles: FloatArray,
    lever: FloatArray,
    rows: FloatArray,
    constants: FloatArray,
    motor_rates: FloatArray,
) -> tuple[int, bool]:
    """A control step's physics steps and whether it is free; its joint rates and the servo's integral.

    From the links' rows ``state`` (``[angle, x, y, vx, vy, w]``): the servo's (or the
    commanded) rates, clipped so that no joint passes its limit within the step. After a
    contact (``touching``) they are scaled as a whole to a lever bound of half a link width
    per base physics step (the sum of each joint's rate times the arm length beyond it,
    ``lever``): a long arm pressed against a circle or curled onto itself by full-scale
    commands otherwise whips a light link far past its limit (a 30-link arm 39 deg under
    gravity, ``benchmarks/soak.py``).

    The count of physics steps is the least (at least the base count) at which no link point
    moves more than half the link width between two of pymunk's contact tests, from the
    exact link-point speeds of the commanded motion at the step's start, middle and end
    (:func:`~hrm_gym.collide.peak_point_speed`; not the lever bound, which grows with the
    joints moving at once). Where a link could reach a circle, or a link it is not
    certified apart from (:func:`~hrm_gym.collide.certified_gaps`), within the step, or
    after a contact, contacts may change the speeds: the bound is the larger of the
    commanded and the measured speeds, with :data:`_TRAVEL_MARGIN`, and the step is not
    free. Only where even the most steps would not do (or the drive's point-speed limit is
    passed) are the rates scaled down, as a whole.

    Unless ``touching``, ``rows[:n]`` get the links as ``state`` has them, moving at the
    velocities the rates give them, as a stiff joint speed loop would: pymunk's iterative
    solver cannot make a long chain of motor constraints agree within a step (a 30-link
    arm settled 0.6 m from its target), and started from these velocities it only has to
    resolve what contacts, gravity and the torque limits change. After a contact the
    motors' torque limits, not the commands, must decide how hard a link presses.

    Args:
        state: ``(n, 6)`` link rows.
        targets: The servo's joint targets ``(n,)``.
        integral: The servo's integral state ``(n,)``, updated in place.
        speeds: Commanded joint speeds ``(n,)`` (velocity control).
        position: Position (servo) or velocity control.
        touching: Whether the last step had a contact.
        circles: ``(K, 3)`` obstacles.
        lever: Arm length beyond each joint ``(n,)``.
        rows: ``(bodies, 6)`` rows to write into the space.
        constants: Link length, link width, joint limit, control period, physics step, step
            travel, servo gain, integral gain, largest joint speed, largest point speed, base
            and most physics steps.
        motor_rates: Written: what each motor is set to, the negated joint rate (a motor
            drives ``b.w - a.w`` towards ``-rate``).
    """
    l0, width, lim, period = constants[0], constants[1], constants[2], constants[3]
    dt, travel, gain, ki = constants[4], constants[5], constants[6], constants[7]
    max_speed, max_point_speed = constants[8], constants[9]
    base, most = int(constants[10]), int(constants[11])
    n = state.shape[0]
    q = np.empty(n)
    q[0] = state[0, 0]
    for i in range(1, n):
        q[i] = state[i, 0] - state[i - 1, 0]
    if position:
        rates, held = _servo_rates(targets, q, integral, gain, ki, max_speed, period)
    else:
        rates, held = speeds, integral
    rates = _within_limits(rates, q, lim, period)
    if touching:
        total = 0.0
        for i in range(n):
            total += abs(rates[i]) * lever[i]
        cap = travel / dt
        if total > cap:
            rates = rates * (cap / total)
    speed = peak_point_speed(q, rates, l0, period, 0.5 * width)
    if speed > max_point_speed:
        rates, speed = rates * (max_point_speed / speed), max_point_speed
    measured, reach = 0.0, l0 + 0.5 * width
    for i in range(n):
        measured = max(measured, math.hypot(state[i, 3], state[i, 4]) + abs(state[i, 5]) * reach)
    bound = _TRAVEL_MARGIN * max(speed, measured)
    free = not touching and not _may_touch(q, rates, bound * period, circles, l0, width, period)
    if free:
        bound = speed
    fastest = most * travel / period
    if bound > fastest:
        count = most
        if speed > 0.0:
            rates = rates * (fastest / bound)
    else:
        count = max(base, math.ceil(bound * period / travel - 1e-9))
    if not touching:
        phi, omega, vx, vy = 0.0, 0.0, 0.0, 0.0
        for i in range(n):
            rows[i, :3] = state[i, :3]
            rows[i, 3], rows[i, 4] = vx * l0, vy * l0  # the velocity of the link's proximal joint
            phi += q[i]
            omega += rates[i]
            vx += -omega * math.sin(phi)
            vy += omega * math.cos(phi)
            rows[i, 5] = omega
    integral[:] = held
    for i in range(n):
        motor_rates[i] = -rates[i]
    return count, free


@njit(cache=True)
def _may_touch(
    q: Joints, rates: FloatArray, travel: float, circles: FloatArray, l0: float, width: float, period: float
) -> bool:
    """Whether a link could reach a circle, or a link it is not certified apart from, within ``travel``.

    ``travel`` bounds how far any link point moves in the step; two links close at most
    twice that. Pairs that the step's joint angles hold apart are not measured.
    """
    n = q.shape[0]
    a = q.reshape(1, n)
    b = (q + rates * period).reshape(1, n)
    gap = certified_gaps(a, b, l0, 1.5 * width)  # apart all along the step
    return motion_may_touch(q, l0, width, circles, travel + 0.5 * width, gap[0])


@njit(cache=True)
def _step_error(state: FloatArray, lim: float, l0: float) -> tuple[float, float]:
    """What a physics step left to project: the largest joint excess past ``lim`` [rad] and pivot gap [m]."""
    worst, prev = 0.0, 0.0
    for i in range(state.shape[0]):
        worst = max(worst, abs(state[i, 0] - prev))
        prev = state[i, 0]
    return max(0.0, worst - lim), _pivot_gap(state, l0)


@njit(cache=True)
def _pivot_gap(state: FloatArray, l0: float) -> float:
    """Largest distance [m] between a link's origin and the end of the link before it (the base for link 0).

    ``state`` holds the link rows ``[angle, x, y, ...]`` of :meth:`ArmSim._body_state`.
    """
    gap, end_x, end_y = 0.0, 0.0, 0.0
    for i in range(state.shape[0]):
        gap = max(gap, math.hypot(state[i, 1] - end_x, state[i, 2] - end_y))
        end_x = state[i, 1] + l0 * math.cos(state[i, 0])
        end_y = state[i, 2] + l0 * math.sin(state[i, 0])
    return gap


@njit(cache=True)
def _servo_rates(
    targets: Joints, q: Joints, integral: FloatArray, gain: float, ki: float, max_speed: float, period: float
) -> tuple[FloatArray, FloatArray]:
    """The position servo's joint speed commands ``(n,)`` and its new integral state.

    A synchronised servo: the commands are scaled together, so that the arm heads
    straight (in joint space) for its targets and stays on a planned path however the
    joints' errors differ. Integral action (gain ``ki``) where a joint is within
    :data:`_INTEGRAL_BAND` of its target: a long chain under load settles short of its
    targets otherwise (a 30-link arm's tip 5 cm low).
    """
    n = q.shape[0]
    rates = np.empty(n)
    held = integral.copy()
    peak = 0.0
    for i in range(n):
        error = targets[i] - q[i]
        rate = gain * error
        if ki > 0.0:
            held[i] = integral[i] + error * period if abs(error) < _INTEGRAL_BAND else 0.0
            rate = rate + ki * held[i]
        rates[i] = rate
        peak = max(peak, abs(rate))
    if peak > max_speed:
        scale = max_speed / peak
        for i in range(n):
            rates[i] *= scale
    return rates, held


@njit(cache=True)
def _clip_into(values: FloatArray, bound: float, out: FloatArray) -> None:
    """``values`` clipped to ``[-bound, bound]``, written into ``out``."""
    for i in range(out.shape[0]):
        out[i] = min(max(values[i], -bound), bound)


@njit(cache=True)
def _within_limits(rates: FloatArray, q: Joints, lim: float, period: float) -> FloatArray:
    """``rates`` clipped so that no joint passes ``+-lim`` within one control step of ``period``."""
    out = np.empty(q.shape[0])
    for i in range(q.shape[0]):
        out[i] = min(max(rates[i], (-lim - q[i]) / period), (lim - q[i]) / period)
    return out


def _least_motion(jac: FloatArray, fixed: np.ndarray, change: FloatArray, target: FloatArray) -> FloatArray:
    """Joint changes ``(n,)`` that move the joint points by ``target`` as nearly as may be.

    ``change`` on the ``fixed`` joints; on the others the least-squares change that moves
    the joint points (Jacobian ``jac``, ``(2 (n + 1), n)``) by ``target`` (raveled).
    """
    dq = np.where(fixed, change, 0.0)
    free = ~fixed
    if free.any():
        dq[free] = np.linalg.lstsq(jac[:, free], target - jac[:, fixed] @ dq[fixed], rcond=None)[0]
    return dq
