"""Distances between links and circles, and between links: the one collision model.

A link is the segment between two joint points swept by a disc of diameter
``spec.link_width``; an obstacle is a circle ``(x, y, radius)``. All distances are
surface to surface: negative when the shapes overlap.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from hrm_gym.kinematics import as_joints, chain_points
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import FloatArray, Obstacles, Points

__all__ = [
    "as_obstacles",
    "point_segment_distance",
    "segment_circle_distance",
    "segment_segment_distance",
    "link_clearances",
    "clearance",
    "points_clearance",
    "self_clearance",
    "points_self_clearance",
    "in_collision",
]


def as_obstacles(obstacles: ArrayLike | None, name: str = "obstacles") -> Obstacles:
    """Return obstacles as a float array ``(K, 3)`` of ``(x, y, radius)``, or raise ``ValueError``.

    ``None`` and empty inputs give a ``(0, 3)`` array.
    """
    if obstacles is None:
        return np.zeros((0, 3))
    try:
        arr = np.asarray(obstacles, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (K, 3)") from exc
    if arr.size == 0:
        return np.zeros((0, 3))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (K, 3) with rows (x, y, radius), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    if np.any(arr[:, 2] <= 0):
        raise ValueError(f"{name} radii (column 2) must be > 0, got {arr[:, 2].tolist()}")
    return arr


def point_segment_distance(p: Points, a: Points, b: Points) -> FloatArray:
    """Distance from points ``p`` to segments ``a``-``b``, broadcast over ``(..., 2)``."""
    abx, aby = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    apx, apy = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    # A degenerate segment has a zero numerator too, so the floor on denom gives t = 0.
    denom = np.maximum(abx * abx + aby * aby, 1e-300)
    t = np.minimum(np.maximum((apx * abx + apy * aby) / denom, 0.0), 1.0)
    dx, dy = apx - t * abx, apy - t * aby
    return np.sqrt(dx * dx + dy * dy)


def _as_complex(p: Points) -> np.ndarray:
    """Planar points ``(..., 2)`` as complex numbers ``(...)``, a view where possible."""
    return np.ascontiguousarray(p, dtype=np.float64).view(np.complex128)[..., 0]


def segment_circle_distance(a: Points, b: Points, circles: Obstacles) -> FloatArray:
    """Distance from each segment to each circle's surface.

    Args:
        a, b: Segment ends, shape ``(..., S, 2)``.
        circles: ``(K, 3)`` rows ``(x, y, radius)``.

    Returns:
        Shape ``(..., S, K)``; negative where a segment enters a circle.
    """
    za = _as_complex(a)[..., None]
    u = _as_complex(b)[..., None] - za
    length = np.abs(u)
    # Each centre in its segment's frame: x along the segment from a, y across it.
    local = (circles[:, 0] + 1j * circles[:, 1] - za) * (u.conj() / np.maximum(length, 1e-300))
    x, y = local.real, local.imag
    dx = x - np.minimum(np.maximum(x, 0.0), length)
    return np.sqrt(dx * dx + y * y) - circles[:, 2]


def _segments_cross(a: Points, b: Points, c: Points, d: Points) -> np.ndarray:
    """Whether segments ``a``-``b`` and ``c``-``d`` properly cross (broadcast)."""

    def orient(p: Points, q: Points, r: Points) -> FloatArray:
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    o1, o2 = orient(a, b, c), orient(a, b, d)
    o3, o4 = orient(c, d, a), orient(c, d, b)
    return (o1 * o2 < 0) & (o3 * o4 < 0)


def segment_segment_distance(a: Points, b: Points, c: Points, d: Points) -> FloatArray:
    """Distance between segments ``a``-``b`` and ``c``-``d`` (0 where they cross), broadcast."""
    dist = np.minimum(
        np.minimum(point_segment_distance(a, c, d), point_segment_distance(b, c, d)),
        np.minimum(point_segment_distance(c, a, b), point_segment_distance(d, a, b)),
    )
    return np.where(_segments_cross(a, b, c, d), 0.0, dist)


def link_clearances(q: ArrayLike, spec: ArmSpec, obstacles: ArrayLike | None) -> FloatArray:
    """Surface distance from every link to every obstacle, shape ``(..., n, K)`` [m]."""
    q = as_joints(q, spec)
    obs = as_obstacles(obstacles)
    pts = chain_points(q, spec.link_length)
    return segment_circle_distance(pts[..., :-1, :], pts[..., 1:, :], obs) - 0.5 * spec.link_width


def points_clearance(points: Points, spec: ArmSpec, obstacles: Obstacles) -> FloatArray:
    """Like :func:`clearance`, from joint points ``(..., n + 1, 2)`` already computed."""
    if obstacles.shape[0] == 0:
        return np.full(points.shape[:-2], np.inf)
    d = segment_circle_distance(points[..., :-1, :], points[..., 1:, :], obstacles)
    return d.reshape(d.shape[:-2] + (d.shape[-2] * d.shape[-1],)).min(axis=-1) - 0.5 * spec.link_width


def clearance(q: ArrayLike, spec: ArmSpec, obstacles: ArrayLike | None) -> FloatArray:
    """Smallest distance from any link surface to any obstacle surface.

    Args:
        q: Joint angles ``(..., n)``.
        spec: The arm (its ``link_width`` counts).
        obstacles: ``(K, 3)`` circles, or ``None``.

    Returns:
        Shape ``(...,)`` [m]; negative where a link overlaps an obstacle, ``+inf`` with no
        obstacles.
    """
    q = as_joints(q, spec)
    return points_clearance(chain_points(q, spec.link_length), spec, as_obstacles(obstacles))


@lru_cache(maxsize=None)
def _non_adjacent_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = np.triu_indices(n, k=2)
    return i, j


def points_self_clearance(points: Points, spec: ArmSpec) -> FloatArray:
    """Like :func:`self_clearance`, from joint points ``(..., n + 1, 2)`` already computed."""
    i, j = _non_adjacent_pairs(spec.n_links)
    if i.size == 0:
        return np.full(points.shape[:-2], np.inf)
    a, b = points[..., :-1, :], points[..., 1:, :]
    d = segment_segment_distance(a[..., i, :], b[..., i, :], a[..., j, :], b[..., j, :])
    return d.min(axis=-1) - spec.link_width


def self_clearance(q: ArrayLike, spec: ArmSpec) -> FloatArray:
    """Smallest surface distance between non-adjacent links, shape ``(...,)`` [m].

    Adjacent links share a joint and are never counted; ``+inf`` for fewer than 3 links.
    """
    q = as_joints(q, spec)
    return points_self_clearance(chain_points(q, spec.link_length), spec)


def in_collision(
    q: ArrayLike, spec: ArmSpec, obstacles: ArrayLike | None, margin: float = 0.0
) -> np.ndarray:
    """Whether a link comes within ``margin`` of an obstacle or touches a non-adjacent link."""
    q = as_joints(q, spec)
    pts = chain_points(q, spec.link_length)
    obs = as_obstacles(obstacles)
    return (points_clearance(pts, spec, obs) < margin) | (points_self_clearance(pts, spec) < 0.0)
