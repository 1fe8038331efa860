"""Paths: resampling by arc length and routes around circles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrm_gym import paths


def test_resample_even_spacing() -> None:
    pts = paths.resample(paths.polyline([[0, 0], [1, 0], [1, 1]]), 0.1)
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert pts[0].tolist() == [0, 0] and pts[-1].tolist() == [1, 1]
    np.testing.assert_allclose(step.sum(), 2.0, atol=1e-12)
    assert step.max() <= 0.1 + 1e-12


def test_circle_length() -> None:
    c = paths.circle([0.3, 0.0], 0.1)
    assert paths.path_length(c) == pytest.approx(2 * math.pi * 0.1, rel=1e-3)
    np.testing.assert_allclose(np.linalg.norm(c - [0.3, 0.0], axis=1), 0.1)


@pytest.mark.parametrize("side", [1, -1])
def test_line_arc_line_tangent_and_outside(side: int) -> None:
    centre, r = np.array([0.5, 0.0]), 0.1
    p = paths.line_arc_line([0.5, -0.2], [0.5, 0.2], centre, r, side)
    d = np.linalg.norm(paths.resample(p, 0.002) - centre, axis=1)
    assert d.min() >= r * math.cos(paths.ARC_STEP / 2) - 1e-12
    # Shortest way around: two tangents of length sqrt(0.2^2 - 0.1^2) and a 60-degree arc.
    assert paths.path_length(p) == pytest.approx(2 * math.sqrt(0.03) + r * math.pi / 3, rel=1e-3)


def test_tangent_route_straight_when_clear() -> None:
    route = paths.tangent_route([0, 0], [1, 0], [[0.5, 0.5, 0.1]])
    assert route.shape == (2, 2)


def test_tangent_route_avoids_several_circles(rng: np.random.Generator) -> None:
    routes = 0
    for _ in range(20):
        circles = np.column_stack((rng.uniform(0.2, 0.8, (4, 2)), rng.uniform(0.03, 0.08, 4)))
        start, goal = np.array([0.0, 0.5]), np.array([1.0, 0.5])
        route = paths.tangent_route(start, goal, circles)
        if route is None:
            continue
        routes += 1
        dense = paths.resample(route, 0.001)
        d = np.linalg.norm(dense[:, None] - circles[None, :, :2], axis=2) - circles[:, 2] * math.cos(paths.ARC_STEP / 2)
        assert d.min() >= -1e-12
        np.testing.assert_allclose(route[0], start)
        np.testing.assert_allclose(route[-1], goal)
    assert routes >= 15, "most draws leave a way around the circles"


def test_arc_check_is_exact(rng: np.random.Generator) -> None:
    """The arc test agrees with dense sampling of the arc, including arcs that only graze a circle."""
    checked = blocked = 0
    for _ in range(400):
        obs = np.column_stack((rng.uniform(-0.3, 0.3, (3, 2)), rng.uniform(0.02, 0.15, 3)))
        a0 = rng.uniform(0.0, 2.0 * math.pi)
        a1 = a0 + rng.uniform(0.05, 2.0 * math.pi)
        dense = obs[0, :2] + obs[0, 2] * np.stack([np.cos(t := np.linspace(a0, a1, 20001)), np.sin(t)], axis=1)
        margin = (np.linalg.norm(dense[:, None] - obs[None, 1:, :2], axis=2) - obs[1:, 2]).min()
        if abs(margin) < 1e-6:
            continue
        checked += 1
        blocked += margin < 0
        assert paths._arcs_clear(obs, np.array([0]), np.array([a0]), np.array([a1]))[0] == (margin > 0)
    assert checked > 300 and 50 < blocked < checked - 50


def test_tangent_route_is_shortest_around_one_circle() -> None:
    """Around one circle the route is the paper's line-arc-line path on the shorter side."""
    centre, r = np.array([0.5, 0.02]), 0.1
    route = paths.tangent_route([0.5, -0.2], [0.5, 0.2], [[*centre, r]])
    shorter = min(paths.path_length(paths.line_arc_line([0.5, -0.2], [0.5, 0.2], centre, r, s)) for s in (1, -1))
    assert paths.path_length(route) == pytest.approx(shorter, rel=1e-9)


def test_tangent_route_none_when_goal_inside() -> None:
    assert paths.tangent_route([0, 0], [0.5, 0.0], [[0.5, 0.0, 0.1]]) is None


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: paths.resample([[0, 0], [1, 1]], 0.0), "spacing"),
        (lambda: paths.resample([[0, 0, 0]], 0.1), "points"),
        (lambda: paths.line_arc_line([0, 0], [1, 0], [0.5, 0], 0.1, side=2), "side"),
        (lambda: paths.arc([0, 0], -1.0, 0, 1), "radius"),
    ],
)
def test_bad_input(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()
