"""Forward kinematics, Jacobians and the arm model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrm_gym import ArmSpec
from hrm_gym.kinematics import (
    chain_points,
    forward,
    jacobian,
    joint_jacobians,
    joint_velocities,
    within_limits,
    wrap_angle,
)


def test_straight_arm_lies_on_x_axis(spec: ArmSpec) -> None:
    pts = forward(np.zeros(6), spec)
    assert pts.shape == (7, 2)
    np.testing.assert_allclose(pts[:, 0], np.arange(7) * 0.1, atol=1e-15)
    np.testing.assert_allclose(pts[:, 1], 0.0, atol=1e-15)


def test_hand_computed_pose() -> None:
    spec = ArmSpec(n_links=3, link_length=1.0, joint_limit=math.pi, link_width=0.1)
    # Up, then left, then down: (0,1), (-1,1), (-1,0).
    pts = forward([math.pi / 2, math.pi / 2, math.pi / 2], spec)
    np.testing.assert_allclose(pts, [[0, 0], [0, 1], [-1, 1], [-1, 0]], atol=1e-12)


def test_relative_angles_accumulate(spec: ArmSpec) -> None:
    q = np.array([0.3, -0.2, 0.1, 0.0, 0.4, -0.5])
    pts = forward(q, spec)
    phi = np.cumsum(q)
    steps = np.diff(pts, axis=0)
    np.testing.assert_allclose(np.arctan2(steps[:, 1], steps[:, 0]), phi, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(steps, axis=1), 0.1, atol=1e-12)


@pytest.mark.parametrize("shape", [(), (5,), (3, 4)])
def test_batch_shape_and_equality(spec: ArmSpec, rng: np.random.Generator, shape: tuple[int, ...]) -> None:
    q = rng.uniform(-1, 1, shape + (6,))
    pts = forward(q, spec)
    assert pts.shape == shape + (7, 2)
    flat = q.reshape(-1, 6)
    for i, row in enumerate(flat):
        np.testing.assert_array_equal(pts.reshape(-1, 7, 2)[i], forward(row, spec))


@pytest.mark.parametrize("n", [2, 6, 30, 64])
def test_one_posture_is_the_batch_bit_for_bit(n: int, rng: np.random.Generator) -> None:
    # One posture takes a compiled loop; a simulation replays identically only if it gives the same floats.
    q, rates = rng.uniform(-1.5, 1.5, (200, n)), rng.uniform(-3.0, 3.0, (200, n))
    points, speeds = chain_points(q, 0.1), joint_velocities(q, rates, 0.1)
    for i in range(q.shape[0]):
        np.testing.assert_array_equal(chain_points(q[i], 0.1), points[i])
        np.testing.assert_array_equal(joint_velocities(q[i], rates[i], 0.1), speeds[i])
    np.testing.assert_array_equal(
        chain_points(q[0].astype(np.float32), 0.1), chain_points(q[:1].astype(np.float32), 0.1)[0]
    )


def test_jacobian_matches_finite_differences(spec: ArmSpec, rng: np.random.Generator) -> None:
    q = rng.uniform(-1, 1, 6)
    jac = jacobian(q, spec)
    eps = 1e-7
    num = np.stack(
        [(forward(q + eps * e, spec)[-1] - forward(q - eps * e, spec)[-1]) / (2 * eps) for e in np.eye(6)], axis=1
    )
    np.testing.assert_allclose(jac, num, atol=1e-7)
    np.testing.assert_allclose(joint_jacobians(q, spec)[-1], jac, atol=1e-12)


def test_joint_velocities_are_the_time_derivative_of_the_joint_points(rng: np.random.Generator) -> None:
    spec = ArmSpec(n_links=8, link_length=0.07)
    q, rates = rng.uniform(-1, 1, (3, 8)), rng.uniform(-1, 1, (3, 8))
    eps = 1e-6
    num = (forward(q + eps * rates, spec) - forward(q - eps * rates, spec)) / (2 * eps)
    np.testing.assert_allclose(joint_velocities(q, rates, spec.link_length), num, atol=1e-8)
    np.testing.assert_allclose(joint_velocities(q[0], rates[0], spec.link_length), num[0], atol=1e-8)


def test_within_limits_and_wrap(spec: ArmSpec) -> None:
    lim = spec.joint_limit
    assert within_limits(np.full(6, lim), spec)
    assert not within_limits(np.r_[lim + 1e-3, np.zeros(5)], spec)
    np.testing.assert_allclose(wrap_angle([3 * math.pi, -3 * math.pi + 0.1]), [-math.pi, -math.pi + 0.1])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_links": 0}, "n_links"),
        ({"n_links": 2.5}, "n_links"),
        ({"link_length": 0.0}, "link_length"),
        ({"link_length": -1.0}, "link_length"),
        ({"link_length": float("nan")}, "link_length"),
        ({"joint_limit": 0.0}, "joint_limit"),
        ({"joint_limit": 4.0}, "joint_limit"),
        ({"link_width": -0.01}, "link_width"),
        ({"link_width": 0.2}, "link_width"),
    ],
)
def test_armspec_rejects_bad_fields(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        ArmSpec(**kwargs)


@pytest.mark.parametrize("q", [np.zeros(5), np.zeros((2, 7)), [0, 0, 0, 0, 0, float("nan")], "abc"])
def test_forward_rejects_bad_q(spec: ArmSpec, q: object) -> None:
    with pytest.raises(ValueError, match="q"):
        forward(q, spec)


@pytest.mark.parametrize("n", [1, 6, 30])
def test_the_compiled_peak_point_speed_is_the_largest_joint_point_speed_at_three_instants(n: int) -> None:
    from hrm_gym.collide import peak_point_speed

    rng = np.random.default_rng(n)
    for _ in range(20):
        q, rates = rng.uniform(-1.4, 1.4, n), rng.uniform(-1.0, 1.0, n)
        instants = np.array([0.0, 0.025, 0.05])[:, None]
        v = joint_velocities(q + instants * rates, rates, 0.1)
        rim = 0.01 * np.abs(np.cumsum(rates)).max()
        expected = float(np.sqrt((v**2).sum(axis=-1)).max()) + rim
        assert peak_point_speed(q, rates, 0.1, 0.05, 0.01) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("n", [2, 6, 30, 64])
def test_the_compiled_batch_is_numpys_arithmetic_bit_for_bit(n: int, rng: np.random.Generator) -> None:
    # Batches of postures take a compiled loop; scenes and plans stay what numpy's passes give only if it agrees.
    q = rng.uniform(-3.0, 3.0, (4, 50, n))
    phi = np.cumsum(q, axis=-1)
    expected = np.zeros(q.shape[:-1] + (n + 1, 2))
    expected[..., 1:, 0] = np.cumsum(np.cos(phi), axis=-1)
    expected[..., 1:, 1] = np.cumsum(np.sin(phi), axis=-1)
    expected *= 0.1
    np.testing.assert_array_equal(chain_points(q, 0.1), expected)
    np.testing.assert_array_equal(chain_points(np.asfortranarray(q[0]), 0.1), expected[0])
