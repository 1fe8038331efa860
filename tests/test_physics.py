"""The pymunk simulation, tested without the environment."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from hrm_gym import ArmSpec
from hrm_gym.geometry import clearance
from hrm_gym.kinematics import chain_points
from hrm_gym.physics import MAX_JOINT_SPEED, ArmSim, PhysicsConfig, SimBatch, _step_error, command_sims, step_sims
from hrm_gym.scenarios import make_scene
from hrm_gym.soak import arm_for, soak


def _soak(mode: str, steps: int, seed: int = 0) -> tuple[float, float]:
    """Random full-scale commands among obstacles: worst limit excess [rad] and pivot drift [m]."""
    spec = ArmSpec()
    scene = make_scene("random", spec, np.random.default_rng(seed), n_obstacles=5)
    cfg = PhysicsConfig()
    sim = ArmSim(spec, scene.obstacles, scene.q0, cfg)
    rng = np.random.default_rng(seed)
    excess = drift = 0.0
    for _ in range(steps):
        a = rng.uniform(-1, 1, spec.n_links)
        if mode == "position":
            sim.command(sim.targets + 0.05 * a, "position")
        else:
            sim.command(a * cfg.max_speed, "velocity")
        sim.step()
        q = sim.joint_angles()
        assert np.all(np.isfinite(q))
        excess = max(excess, float(np.abs(q).max()) - spec.joint_limit)
        drift = max(drift, sim.pivot_drift())
    return excess, drift


@pytest.mark.parametrize("mode", ["position", "velocity"])
def test_limits_and_pivots_hold_under_random_commands(mode: str) -> None:
    excess, drift = _soak(mode, 10_000)
    assert excess < math.radians(1.0)
    assert drift < 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["position", "velocity"])
def test_soak_one_million_steps(mode: str) -> None:
    excess, drift = _soak(mode, 1_000_000, seed=1)
    assert excess < math.radians(1.0)
    assert drift < 1e-3


@pytest.mark.parametrize("n_links", [6, 12, 30])
@pytest.mark.parametrize("pattern", ["held", "alternating", "saturated"])
@pytest.mark.parametrize("gravity", [0.0, 9.81])
@pytest.mark.parametrize("n_obstacles", [0, 5])
def test_limits_and_pivots_hold_under_held_alternating_and_saturated_commands(
    n_links: int, pattern: str, gravity: float, n_obstacles: int
) -> None:
    """The README's promise, command pattern by pattern: observed joints within 1 deg of their
    limits, pivots within 1 mm, and no link sunk by its width into a circle."""
    spec = arm_for(n_links)
    for mode in ("position", "velocity"):
        r = soak(spec, pattern, 200, mode=mode, n_obstacles=n_obstacles, gravity=gravity, episode=100)
        assert r.limit_excess < math.radians(1.0)
        assert r.pivot_drift < 1e-3
        assert r.missed_contacts == 0
        assert r.penetration < spec.link_width


def test_a_joint_whipped_past_its_limit_by_a_contact_is_put_back_at_the_step_end() -> None:
    """Saturated commands among circles drive a light last link against its limit faster than
    the limit joint, which acts only once crossed, can stop it; the projection at the end of
    the step removes what the substeps left."""
    r = soak(arm_for(6), "saturated", 1000, n_obstacles=5)
    assert r.corrected_excess > math.radians(0.2)  # the substeps did leave a joint past its limit
    assert r.limit_excess < 1e-9
    assert r.pivot_drift <= 1e-4  # pivots closer than that are left as they are


def test_the_projection_keeps_the_motion_of_a_free_arm() -> None:
    spec = ArmSpec()
    sim = ArmSim(spec, np.zeros((0, 3)), np.zeros(6), PhysicsConfig())
    sim.command(np.r_[0.5, np.zeros(5)], "velocity")
    for _ in range(10):
        sim.step()
        assert sim.correction == (0.0, pytest.approx(0.0, abs=1e-4))
    assert sim.joint_speeds()[0] == pytest.approx(0.5, abs=0.02)


def _tip(rows: np.ndarray, link_length: float) -> np.ndarray:
    """The far end of the last link, from the bodies' rows ``[angle, x, y, ...]``."""
    return rows[-1, 1:3] + link_length * np.array([np.cos(rows[-1, 0]), np.sin(rows[-1, 0])])


def test_the_projection_closes_pivots_and_puts_a_joint_back_with_least_motion() -> None:
    """Joint 2 pushed 0.05 rad past its limit (the links beyond it turned with it) and a pivot
    opened 2 mm: afterwards the chain is closed and within its limits, and its tip has moved
    far less than turning the links beyond joint 2 back would move it."""
    spec = ArmSpec()
    lim = spec.joint_limit
    q0 = np.array([0.2, -0.3, lim - 0.01, 0.4, -0.2, 0.1])
    sim = ArmSim(spec, np.zeros((0, 3)), q0, PhysicsConfig())
    rows = sim._body_state()
    pivot = rows[2, 1:3].copy()
    turn = np.array([[np.cos(0.06), -np.sin(0.06)], [np.sin(0.06), np.cos(0.06)]])
    rows[2:, 1:3] = pivot + (rows[2:, 1:3] - pivot) @ turn.T
    rows[2:, 0] += 0.06
    rows[4, 1] += 0.002
    sim._rows[: spec.n_links] = rows
    sim._io.write()
    tip_before = _tip(sim._body_state(), spec.link_length)
    sim._links[:] = sim._body_state()
    sim._settle(*_step_error(sim._links, lim, spec.link_length))
    assert sim.correction[0] == pytest.approx(0.05, abs=1e-9)
    assert sim.correction[1] == pytest.approx(0.002, abs=1e-6)
    assert np.abs(sim.joint_angles()).max() <= lim + 1e-12
    assert sim.pivot_drift() < 1e-9
    tip_after = _tip(sim._body_state(), spec.link_length)
    turned_back = 0.05 * np.linalg.norm(tip_before - pivot)
    assert np.linalg.norm(tip_after - np.asarray(tip_before)) < 0.5 * turned_back


def test_position_servo_reaches_targets() -> None:
    spec = ArmSpec()
    sim = ArmSim(spec, np.zeros((0, 3)), np.zeros(6), PhysicsConfig())
    sim.command(np.full(6, 0.3), "position")
    for _ in range(60):  # 3 s
        sim.step()
    np.testing.assert_allclose(sim.joint_angles(), 0.3, atol=2e-3)
    np.testing.assert_allclose(sim.joint_speeds(), 0.0, atol=1e-2)


def test_velocity_command_holds_speed() -> None:
    spec = ArmSpec()
    sim = ArmSim(spec, np.zeros((0, 3)), np.zeros(6), PhysicsConfig())
    sim.command(np.r_[0.5, np.zeros(5)], "velocity")
    for _ in range(10):
        sim.step()
    # Joint 0 turns at the commanded speed; the others hold still relative to their parents.
    assert sim.joint_speeds()[0] == pytest.approx(0.5, abs=0.02)
    np.testing.assert_allclose(sim.joint_speeds()[1:], 0.0, atol=0.02)


def test_infinite_torque_is_rejected() -> None:
    with pytest.raises(ValueError, match="max_torque"):
        PhysicsConfig(max_torque=float("inf"))


def test_gravity_pulls_a_limp_arm_down() -> None:
    spec = ArmSpec()
    sim = ArmSim(spec, np.zeros((0, 3)), np.zeros(6), PhysicsConfig(gravity=9.81, max_torque=0.01))
    sim.command(np.zeros(6), "position")
    for _ in range(20):
        sim.step()
    assert sim.joint_angles()[0] < -0.2


def test_pickle_rebuilds_state() -> None:
    import pickle

    spec = ArmSpec()
    sim = ArmSim(spec, np.array([[0.3, 0.3, 0.05]]), np.full(6, 0.1), PhysicsConfig())
    sim.command(np.full(6, 0.3), "position")
    for _ in range(5):
        sim.step()
    clone = pickle.loads(pickle.dumps(sim))
    np.testing.assert_array_equal(clone.joint_angles(), sim.joint_angles())
    np.testing.assert_array_equal(clone.joint_speeds(), sim.joint_speeds())
    np.testing.assert_array_equal(clone.targets, sim.targets)
    sim.step()
    clone.step()
    np.testing.assert_array_equal(clone.joint_angles(), sim.joint_angles())


def test_link_0_is_stopped_by_a_circle_like_every_other_link() -> None:
    spec = ArmSpec()
    circle = np.array([[0.05, 0.035, 0.01]])  # only link 0 reaches it
    sim = ArmSim(spec, circle, np.zeros(6), PhysicsConfig())
    contacts = 0
    for _ in range(40):
        sim.command(np.r_[1.0, np.zeros(5)], "velocity")
        contacts += sim.step()
    assert contacts > 0
    assert float(clearance(sim.joint_angles(), spec, circle)) > -0.25 * spec.link_width


@pytest.mark.parametrize("n_links", [6, 30])
def test_the_fastest_allowed_commands_do_not_tunnel_through_a_thin_circle(n_links: int) -> None:
    spec = arm_for(n_links)
    tip = spec.reach
    circle = np.array([[0.7 * tip * math.cos(0.6), 0.7 * tip * math.sin(0.6), 0.001]])
    cfg = PhysicsConfig.for_arm(spec, max_speed=MAX_JOINT_SPEED, max_torque=50.0)
    sim = ArmSim(spec, circle, np.zeros(n_links), cfg)
    contacts = 0
    for _ in range(30):
        sim.command(np.r_[MAX_JOINT_SPEED, np.zeros(n_links - 1)], "velocity")
        contacts += sim.step()
    # Either the arm is held at the circle or it reported the contact it had on the way.
    assert contacts > 0
    assert float(clearance(sim.joint_angles(), spec, circle)) > -spec.link_width


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"dt": 1.0}, "dt"),
        ({"substeps": 10**6}, "substeps"),
        ({"gravity": 1e9}, "gravity"),
        ({"max_speed": 1e9}, "max_speed"),
        ({"servo_integral": -1.0}, "servo_integral"),
        ({"servo_integral": 1e6}, "servo_integral"),
    ],
)
def test_nonsense_physics_is_refused(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        PhysicsConfig(**kwargs)


def test_max_point_speed_caps_the_link_points() -> None:
    """A drive's speed limit scales the commands as a whole: no link point outruns it."""
    spec = ArmSpec()
    cfg = PhysicsConfig(max_point_speed=0.3)
    sim = ArmSim(spec, np.zeros((0, 3)), np.zeros(6), cfg)
    sim.command(np.full(6, cfg.max_speed), "velocity")
    for _ in range(4):
        before = chain_points(sim.joint_angles(), spec.link_length)
        sim.step()
        moved = chain_points(sim.joint_angles(), spec.link_length) - before
        assert float(np.sqrt((moved**2).sum(-1)).max()) <= 1.05 * 0.3 * cfg.control_period


@pytest.mark.parametrize(
    ("kwargs", "name"), [({"max_substeps": 5}, "max_substeps"), ({"max_point_speed": 0}, "max_point_speed")]
)
def test_substep_bounds_out_of_range_are_refused(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        PhysicsConfig(**kwargs)


def test_default_torques_hold_the_arm_against_gravity() -> None:
    spec = ArmSpec()
    sim = ArmSim(spec, np.zeros((0, 3)), np.zeros(6), PhysicsConfig.for_arm(spec, gravity=9.81))
    sim.command(np.zeros(6), "position")
    for _ in range(40):  # 2 s
        sim.step()
    assert np.abs(sim.joint_angles()).max() < math.radians(3.0)


@pytest.mark.parametrize("n_links", [6, 12, 30, 64])
def test_long_arms_settle_on_their_servo_targets(n_links: int) -> None:
    """Started at rest and commanded a new posture, every joint point ends within 1 mm of it."""
    spec = ArmSpec(n_links, 0.6 / n_links, link_width=max(0.003, 0.18 / n_links))
    rng = np.random.default_rng(0)
    q0 = rng.uniform(-0.3, 0.3, n_links) * 6 / n_links
    target = q0 + rng.uniform(-0.3, 0.3, n_links) * 6 / n_links
    target[0] = q0[0] + 0.5
    sim = ArmSim(spec, np.zeros((0, 3)), q0, PhysicsConfig.for_arm(spec))
    sim.command(target, "position")
    for _ in range(60):  # 3 s
        sim.step()
    gap = chain_points(sim.joint_angles(), spec.link_length) - chain_points(target, spec.link_length)
    assert np.sqrt((gap**2).sum(-1)).max() < 1e-3


@pytest.mark.parametrize("n_links", [30, 64])
def test_a_long_arm_in_free_space_moves_all_its_joints_at_full_speed(n_links: int) -> None:
    """Far from circles and from itself, many joints turning at once are not slowed by a sum of their levers."""
    spec = ArmSpec(n_links, 0.6 / n_links, link_width=max(0.003, 0.18 / n_links))
    cfg = PhysicsConfig.for_arm(spec)
    target = 0.2 * (-1.0) ** np.arange(n_links)  # a zigzag: every joint moves by 0.2 rad
    sim = ArmSim(spec, np.zeros((0, 3)), np.zeros(n_links), cfg)
    sim.command(target, "position")
    for _ in range(8):  # 0.4 s: 0.2 s at full speed, then the servo's approach
        sim.step()
    assert np.abs(sim.joint_angles() - target).max() < 0.05


@pytest.mark.parametrize("n_links", [6, 30, 64])
def test_fast_motions_are_cut_into_substeps_not_slowed(n_links: int) -> None:
    """The straight arm swung by every joint at once moves as commanded, no link point over half its width a substep."""
    spec = arm_for(n_links)
    cfg = PhysicsConfig.for_arm(spec)
    sim = ArmSim(spec, np.zeros((0, 3)), np.zeros(n_links), cfg)
    rates = np.full(n_links, cfg.max_speed * 6 / n_links)
    finer = False
    for _ in range(4):
        q, before = sim.joint_angles(), chain_points(sim.joint_angles(), spec.link_length)
        sim.command(rates, "velocity")
        sim.step()
        moved = chain_points(sim.joint_angles(), spec.link_length) - before
        assert float(np.sqrt((moved**2).sum(-1)).max()) / sim.last_substeps <= 1.05 * 0.5 * spec.link_width
        np.testing.assert_allclose(sim.joint_angles() - q, rates * cfg.control_period, rtol=0.1, atol=2e-3)
        finer |= sim.last_substeps > cfg.substeps
    assert finer


def test_a_curled_64_link_arm_beside_itself_follows_its_plan_at_the_commanded_speed() -> None:
    """Links within a step's reach of each other no longer slow the arm: it moves at its servo's speed."""
    spec = arm_for(64)
    cfg = PhysicsConfig.for_arm(spec)
    q0 = np.r_[0.0, np.full(63, 0.085)]  # a coil whose tip is a few millimetres from its base links
    # A wave along the coil: 32 joints at full servo speed, in turn each way (a sum of the
    # joints' levers would have cut the commands to a twentieth).
    plan = q0 + np.linspace(0.0, 1.0, 7)[:, None] * np.r_[0.3 * (-1.0) ** np.arange(32), np.zeros(32)]
    sim = ArmSim(spec, np.zeros((0, 3)), q0, cfg)
    for row in plan[1:]:
        sim.command(row, "position")
        sim.step()
    for _ in range(10):  # the servo's lag at full speed, gain 5 /s: 0.2 rad, four steps
        sim.command(plan[-1], "position")
        sim.step()
    gap = chain_points(sim.joint_angles(), spec.link_length) - chain_points(plan[-1], spec.link_length)
    assert np.sqrt((gap**2).sum(-1)).max() < 5e-3


@pytest.mark.parametrize(("integral", "tip_error"), [(None, 0.01), (0.0, 0.03)])
def test_a_long_arm_under_gravity_holds_its_posture_by_integral_action(
    integral: float | None, tip_error: float
) -> None:
    """A 30-link arm of 2 cm links commanded to stay put under gravity: its tip ends within 1 cm with the
    default integral action, and sags more than 3 cm without it."""
    spec = ArmSpec(30, 0.02, link_width=0.006)
    q0 = np.zeros(30)
    q0[0] = 0.3
    sim = ArmSim(spec, np.zeros((0, 3)), q0, PhysicsConfig.for_arm(spec, gravity=9.81, servo_integral=integral))
    sim.command(q0, "position")
    for _ in range(60):  # 3 s
        sim.step()
    gap = float(np.linalg.norm(chain_points(sim.joint_angles(), 0.02)[-1] - chain_points(q0, 0.02)[-1]))
    assert (gap < tip_error) if integral is None else (gap > tip_error)


def test_the_servo_integral_is_off_in_the_horizontal_plane_unless_asked() -> None:
    spec = ArmSpec()
    assert PhysicsConfig.for_arm(spec).integral_gain() == 0.0
    assert PhysicsConfig.for_arm(spec, gravity=9.81).integral_gain() == pytest.approx(0.25 * 5.0**2)
    assert PhysicsConfig.for_arm(spec, servo_integral=2.0).integral_gain() == 2.0


def test_simulations_stepped_together_on_threads_step_as_each_alone() -> None:
    """step_sims with its physics on two threads: each simulation's rows and contacts equal its own stepping."""
    spec = ArmSpec()
    rng = np.random.default_rng(5)
    scenes = [make_scene("random", spec, np.random.default_rng(seed), n_obstacles=5) for seed in range(5)]
    together = [ArmSim(spec, s.obstacles, s.q0, PhysicsConfig()) for s in scenes]
    alone = [ArmSim(spec, s.obstacles, s.q0, PhysicsConfig()) for s in scenes]
    touched = 0
    for _ in range(60):
        commands = rng.uniform(-1.0, 1.0, (len(scenes), spec.n_links)) * MAX_JOINT_SPEED / 10
        for a, b, command in zip(together, alone, commands):
            a.command(command, "velocity")
            b.command(command, "velocity")
        contacts = step_sims(together, threads=2)
        assert contacts == [sim.step() for sim in alone]
        touched += sum(c > 0 for c in contacts)
        for a, b in zip(together, alone):
            assert np.array_equal(a.link_rows(), b.link_rows())
    assert touched > 0  # contacts, whose callbacks run on either thread, were compared too
    assert all(len(sim._batches) <= 1 for sim in together)  # the batches of past calls are not kept


def test_commands_of_many_simulations_are_checked_and_equal_their_own() -> None:
    spec = ArmSpec()
    sims = [ArmSim(spec, np.zeros((0, 3)), np.full(spec.n_links, 0.1 * k), PhysicsConfig()) for k in range(3)]
    twins = [ArmSim(spec, np.zeros((0, 3)), np.full(spec.n_links, 0.1 * k), PhysicsConfig()) for k in range(3)]
    actions = np.random.default_rng(1).uniform(-40.0, 40.0, (3, spec.n_links))  # beyond the limits: clipped
    command_sims(sims, actions, 0.05, "position")
    for twin, a in zip(twins, actions):
        twin.command(twin.targets + a * 0.05, "position")
    assert all(np.array_equal(s.targets, t.targets) for s, t in zip(sims, twins))
    with pytest.raises(ValueError, match="actions"):
        command_sims(sims, actions[:2], 0.05, "position")
    with pytest.raises(ValueError, match="mode"):
        command_sims(sims, actions, 0.05, "torque")


def _run(sim: ArmSim, commands: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """The links' rows after each of a series of position commands (relative to the targets), and the contacts."""
    rows, contacts = [], []
    for a in commands:
        sim.command(sim.targets + a, "position")
        contacts.append(sim.step())
        rows.append(sim.link_rows().copy())
    return np.stack(rows), contacts


def test_a_restarted_simulation_steps_as_a_new_one_bit_for_bit() -> None:
    # Driven into its circles, so the contacts' cached impulses of the first episode would show if they were kept.
    spec, cfg = ArmSpec(), PhysicsConfig()
    first, second = (make_scene("random", spec, np.random.default_rng(s), n_obstacles=5) for s in (3, 4))
    commands = np.random.default_rng(0).uniform(-0.15, 0.15, (60, spec.n_links))
    fresh_rows, fresh_contacts = _run(ArmSim(spec, second.obstacles, second.q0, cfg), commands)
    assert sum(fresh_contacts) > 0
    sim = ArmSim(spec, first.obstacles, first.q0, cfg)
    _run(sim, commands[::-1])
    sim.restart(second.obstacles, second.q0)
    rows, contacts = _run(sim, commands)
    np.testing.assert_array_equal(rows, fresh_rows)
    assert contacts == fresh_contacts
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(sim)).link_rows(), rows[-1])


def test_a_batch_steps_the_new_space_of_a_restarted_simulation_and_any_subset() -> None:
    spec, cfg = ArmSpec(), PhysicsConfig()
    scenes = [make_scene("random", spec, np.random.default_rng(s), n_obstacles=5) for s in range(4)]
    batch = SimBatch([ArmSim(spec, s.obstacles, s.q0, cfg) for s in scenes])
    alone = [ArmSim(spec, s.obstacles, s.q0, cfg) for s in scenes]
    commands = np.random.default_rng(2).uniform(-1.0, 1.0, (30, len(scenes), spec.n_links))
    chosen = np.array([0, 2, 3])
    for t, command in enumerate(commands):
        if t == 10:  # a new episode for simulation 2, in the batch and alone
            for sim in (batch.sims[2], alone[2]):
                sim.restart(scenes[0].obstacles, scenes[1].q0)
        idx = chosen if t % 3 else None
        arms = chosen.tolist() if t % 3 else list(range(len(scenes)))
        batch.command(idx, command[arms], 0.05, "position")
        for i in arms:
            alone[i].command(alone[i].targets + 0.05 * command[i], "position")
        assert batch.step(idx, threads=2).tolist() == [alone[i].step() for i in arms]
        rows, servo = np.empty((len(arms), spec.n_links, 6)), np.empty((len(arms), spec.n_links))
        batch.read(idx, rows, servo)
        for j, i in enumerate(arms):
            np.testing.assert_array_equal(rows[j], alone[i].link_rows())
            np.testing.assert_array_equal(servo[j], alone[i].targets)
    with pytest.raises(ValueError, match="actions"):
        batch.command(None, commands[0, :2], 0.05, "position")
    with pytest.raises(ValueError, match="one arm size"):
        SimBatch([batch.sims[0], ArmSim(ArmSpec(n_links=12, link_length=0.05), np.zeros((0, 3)), np.zeros(12), cfg)])
