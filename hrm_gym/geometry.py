"""Distances between links and circles, and between links: the one collision model.

A link is the segment between two joint points swept by a disc of diameter
``spec.link_width``; an obstacle is a circle ``(x, y, radius)``. All distances are
surface to surface: negative when the shapes overlap.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from hrm_gym.kinematics import as_joints, chain_points, reach_postures
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import FloatArray, Joints, Obstacles, Points

__all__ = [
    "as_obstacles",
    "closest_free_reach",
    "point_segment_distance",
    "segment_circle_distance",
    "nearest_obstacles",
    "clearance_gradient",
    "segment_segment_distance",
    "link_clearances",
    "circles_clear",
    "clearance",
    "points_clearance",
    "self_clearance",
    "points_self_clearance",
    "points_pair_clearances",
    "pair_gaps",
    "self_clearance_bound",
    "postures_self_clear",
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
        a: Segment starts, shape ``(..., S, 2)``.
        b: Segment ends, same shape.
        circles: ``(K, 3)`` rows ``(x, y, radius)``.

    Returns:
        Shape ``(..., S, K)``; negative where a segment enters a circle.
    """
    dx, dy, _ = _local_offsets(a, b, circles)
    return np.sqrt(dx * dx + dy * dy) - circles[:, 2]


def _local_offsets(a: Points, b: Points, circles: Obstacles) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Each circle centre less its nearest segment point, in the segment's frame, and the frame.

    Returns ``dx`` (along the segment) and ``dy`` (across it), ``(..., S, K)`` each, and
    the unit direction of each segment as complex numbers ``(..., S, 1)`` (0 for a
    zero-length one).
    """
    za = _as_complex(a)[..., None]
    u = _as_complex(b)[..., None] - za
    length = np.abs(u)
    unit = u / np.maximum(length, 1e-300)
    local = (circles[:, 0] + 1j * circles[:, 1] - za) * unit.conj()
    x = local.real
    return x - np.minimum(np.maximum(x, 0.0), length), local.imag, unit


def nearest_obstacles(points: Points, spec: ArmSpec, obstacles: Obstacles) -> tuple[FloatArray, FloatArray]:
    """Each link's nearest obstacle: its surface distance and the direction towards it.

    Args:
        points: Joint points ``(..., n + 1, 2)``.
        spec: The arm (its ``link_width`` counts).
        obstacles: ``(K, 3)`` circles.

    Returns:
        ``distance`` ``(..., n)`` [m], as :func:`points_clearance` measures it per link
        (``+inf`` with no obstacles), and ``direction`` ``(..., n, 2)``, the unit vector
        from the link's nearest point to that circle's centre (zeros with no obstacles).
    """
    n = points.shape[-2] - 1
    if obstacles.shape[0] == 0:
        return np.full(points.shape[:-2] + (n,), np.inf), np.zeros(points.shape[:-2] + (n, 2))
    if points.ndim == 2 and points.dtype == np.float64 and obstacles.dtype == np.float64:
        distance, direction = _nearest_one(points, obstacles)  # one posture: a compiled loop
        return distance - 0.5 * spec.link_width, direction
    dx, dy, unit = _local_offsets(points[..., :-1, :], points[..., 1:, :], obstacles)
    gap = np.sqrt(dx * dx + dy * dy) - obstacles[:, 2]
    k = np.argmin(gap, axis=-1)[..., None]
    nearest = np.take_along_axis(dx, k, axis=-1)[..., 0] + 1j * np.take_along_axis(dy, k, axis=-1)[..., 0]
    world = nearest * unit[..., 0]
    size = np.maximum(np.abs(world), 1e-300)
    direction = np.stack((world.real / size, world.imag / size), axis=-1)
    return np.take_along_axis(gap, k, axis=-1)[..., 0] - 0.5 * spec.link_width, direction


def clearance_gradient(points: Points, spec: ArmSpec, obstacles: Obstacles) -> tuple[float, FloatArray]:
    """The arm's clearance to its nearest circle and how each joint angle changes it.

    Pairs whose nearest point is the base, which no joint moves, are left out: their distance
    stays what the scene made it.

    Args:
        points: One posture's joint points ``(n + 1, 2)``.
        spec: The arm (its ``link_width`` counts).
        obstacles: ``(K, 3)`` circles.

    Returns:
        The surface distance [m] of the nearest link and circle (``+inf`` with none) and
        its derivative by each joint angle ``(n,)`` [m/rad]: turning joint ``j`` moves the
        link's nearest point about joint ``j``'s pivot, nearer the circle where the derivative
        is negative (zeros beyond that link, and with no circle).
    """
    circles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3)
    distance, gradient = _clearance_gradient(np.asarray(points, dtype=np.float64), circles)
    return distance - 0.5 * spec.link_width, gradient


@njit(cache=True)
def _clearance_gradient(points: Points, circles: Obstacles) -> tuple[float, FloatArray]:
    """:func:`clearance_gradient` before the half width, as a loop over links and circles."""
    n = points.shape[0] - 1
    gradient = np.zeros(n)
    best, link, px, py, ux, uy = np.inf, -1, 0.0, 0.0, 0.0, 0.0
    for i in range(n):
        ax, ay = points[i, 0], points[i, 1]
        ex, ey = points[i + 1, 0] - ax, points[i + 1, 1] - ay
        length2 = max(ex * ex + ey * ey, 1e-300)
        for k in range(circles.shape[0]):
            t = min(max(((circles[k, 0] - ax) * ex + (circles[k, 1] - ay) * ey) / length2, 0.0), 1.0)
            if i == 0 and t == 0.0:
                continue  # nearest at the base, which no joint moves: a distance the arm cannot change
            qx, qy = ax + t * ex, ay + t * ey
            dx, dy = circles[k, 0] - qx, circles[k, 1] - qy
            d = math.sqrt(dx * dx + dy * dy)
            if d - circles[k, 2] < best:
                size = max(d, 1e-300)
                best, link, px, py, ux, uy = d - circles[k, 2], i, qx, qy, dx / size, dy / size
    for j in range(link + 1):
        # Joint j turns the nearest point p about its pivot: dp = (-(py - yj), px - xj) per radian;
        # the distance changes by -u . dp.
        vx, vy = px - points[j, 0], py - points[j, 1]
        gradient[j] = ux * vy - uy * vx
    return best, gradient


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def segment_segment_distance(a: Points, b: Points, c: Points, d: Points) -> FloatArray:
    """Distance between segments ``a``-``b`` and ``c``-``d`` (0 where they cross), broadcast.

    The smallest of the four endpoint-to-segment distances, in one vectorised call,
    unless the segments properly cross.
    """
    a, b, c, d = np.broadcast_arrays(a, b, c, d)
    ends = np.stack((a, b, c, d), axis=-2)
    seg_a = np.stack((c, c, a, a), axis=-2)
    seg_b = np.stack((d, d, b, b), axis=-2)
    dist = point_segment_distance(ends, seg_a, seg_b).min(axis=-1)
    ab, cd = b - a, d - c
    o1, o2 = _cross(ab, c - a), _cross(ab, d - a)
    o3, o4 = _cross(cd, a - c), _cross(cd, b - c)
    crossing = (o1 * o2 < 0) & (o3 * o4 < 0)
    return np.where(crossing, 0.0, dist)


def link_clearances(q: ArrayLike, spec: ArmSpec, obstacles: ArrayLike | None) -> FloatArray:
    """Surface distance from every link to every obstacle, shape ``(..., n, K)`` [m]."""
    q = as_joints(q, spec)
    obs = as_obstacles(obstacles)
    pts = chain_points(q, spec.link_length)
    return segment_circle_distance(pts[..., :-1, :], pts[..., 1:, :], obs) - 0.5 * spec.link_width


def points_clearance(points: Points, spec: ArmSpec, obstacles: Obstacles) -> FloatArray:
    """Like :func:`clearance`, from joint points ``(..., n + 1, 2)`` already computed.

    One posture's points ``(n + 1, 2)`` go through a compiled loop of the same
    arithmetic in real numbers (equal to the batched result within 1e-15 m: numpy's
    complex products and magnitudes round differently in the last bit).
    """
    if obstacles.shape[0] == 0:
        return np.full(points.shape[:-2], np.inf)
    if points.ndim == 2 and points.dtype == np.float64 and obstacles.dtype == np.float64:
        return np.asarray(_clearance_one(points, obstacles) - 0.5 * spec.link_width)
    d = segment_circle_distance(points[..., :-1, :], points[..., 1:, :], obstacles)
    return d.reshape(d.shape[:-2] + (d.shape[-2] * d.shape[-1],)).min(axis=-1) - 0.5 * spec.link_width


@njit(cache=True)
def _clearance_one(points: Points, circles: Obstacles) -> float:
    """Smallest :func:`segment_circle_distance` of one posture's links to the circles, as a loop."""
    best = math.inf
    for i in range(points.shape[0] - 1):
        ax, ay, ux, uy, length = _link_frame(points, i)
        for k in range(circles.shape[0]):
            best = min(best, _frame_circle(ax, ay, ux, uy, length, circles[k]))
    return best


@njit(cache=True)
def _link_frame(points: Points, i: int) -> tuple[float, float, float, float, float]:
    """Link ``i``'s start, unit direction and length, as :func:`_local_offsets` has them."""
    ax, ay = points[i, 0], points[i, 1]
    ux, uy = points[i + 1, 0] - ax, points[i + 1, 1] - ay
    length = math.hypot(ux, uy)
    scale = 1.0 / max(length, 1e-300)  # as numpy divides a complex number by a real one
    return ax, ay, ux * scale, uy * scale, length


@njit(cache=True)
def _frame_circle(ax: float, ay: float, ux: float, uy: float, length: float, circle: FloatArray) -> float:
    """:func:`segment_circle_distance` of one link (its :func:`_link_frame`) to one circle.

    The complex products of :func:`_local_offsets` written out in their real parts.
    """
    cx, cy = circle[0] - ax, circle[1] - ay
    along = cx * ux + cy * uy
    across = cy * ux - cx * uy
    dx = along - min(max(along, 0.0), length)
    return math.sqrt(dx * dx + across * across) - circle[2]


@njit(cache=True)
def _nearest_one(points: Points, circles: Obstacles) -> tuple[FloatArray, FloatArray]:
    """:func:`nearest_obstacles` of one posture's points ``(n + 1, 2)``, before the half width, as a loop.

    The arithmetic of :func:`_frame_circle` in real numbers (equal to the batched result
    within 1e-15: numpy's complex products round differently in the last bit).
    """
    n = points.shape[0] - 1
    distance, direction = np.empty(n), np.empty((n, 2))
    for i in range(n):
        ax, ay, ux, uy, length = _link_frame(points, i)
        best, best_dx, best_dy = np.inf, 0.0, 0.0
        for k in range(circles.shape[0]):
            cx, cy = circles[k, 0] - ax, circles[k, 1] - ay
            along = cx * ux + cy * uy
            dx = along - min(max(along, 0.0), length)
            dy = cy * ux - cx * uy
            gap = math.sqrt(dx * dx + dy * dy) - circles[k, 2]
            if gap < best:
                best, best_dx, best_dy = gap, dx, dy
        wx, wy = best_dx * ux - best_dy * uy, best_dx * uy + best_dy * ux
        size = max(math.hypot(wx, wy), 1e-300)
        distance[i], direction[i, 0], direction[i, 1] = best, wx / size, wy / size
    return distance, direction


#: How far [m] beyond its margin a circle must be from the box around a link's positions
#: for :func:`_circles_clear` to pass them without measuring each: far above the rounding of
#: the exact distances, so the answers are the exact ones.
_BOX_SLACK = 1e-9
#: Consecutive postures whose positions of a link :func:`_circles_clear` puts in one box.
_BOX_POSTURES = 8


@njit(cache=True)
def _link_boxes(points: Points) -> tuple[FloatArray, FloatArray]:
    """Room for every link's frame in postures ``(T, n + 1, 2)``, ``(n, T, 6)``, and boxes around its positions.

    The boxes ``(n, B, 4)``, ``[x_min, x_max, y_min, y_max]``, each hold a link's positions in
    a run of :data:`_BOX_POSTURES` postures; :func:`_boxes_clear` fills in the
    :func:`_link_frame` of a link in a posture where it needs it (column 5 set to 1).
    """
    count, links = points.shape[0], points.shape[1] - 1
    blocks = (count + _BOX_POSTURES - 1) // _BOX_POSTURES
    box = np.empty((links, blocks, 4))
    for i in range(links):
        for b in range(blocks):
            box[i, b, 0] = box[i, b, 2] = np.inf
            box[i, b, 1] = box[i, b, 3] = -np.inf
        for t in range(count):
            b = t // _BOX_POSTURES
            for end in (i, i + 1):
                x, y = points[t, end, 0], points[t, end, 1]
                box[i, b, 0], box[i, b, 1] = min(box[i, b, 0], x), max(box[i, b, 1], x)
                box[i, b, 2], box[i, b, 3] = min(box[i, b, 2], y), max(box[i, b, 3], y)
    frames = np.zeros((links, count, 6))
    return frames, box


@njit(cache=True)
def _boxes_clear(
    points: Points, frames: FloatArray, box: FloatArray, circles: Obstacles, half_width: float, margin: float
) -> np.ndarray:
    """:func:`_circles_clear` of postures ``(T, n + 1, 2)`` whose :func:`_link_boxes` these are."""
    links, count = frames.shape[0], frames.shape[1]
    out = np.ones(circles.shape[0], dtype=np.bool_)
    for k in range(circles.shape[0]):
        cx, cy = circles[k, 0], circles[k, 1]
        needed = circles[k, 2] + half_width + margin + _BOX_SLACK
        for i in range(links):
            for b in range(box.shape[1]):
                dx = max(box[i, b, 0] - cx, 0.0, cx - box[i, b, 1])
                dy = max(box[i, b, 2] - cy, 0.0, cy - box[i, b, 3])
                if math.sqrt(dx * dx + dy * dy) >= needed:
                    continue
                for t in range(b * _BOX_POSTURES, min(count, (b + 1) * _BOX_POSTURES)):
                    row = frames[i, t]
                    if row[5] == 0.0:
                        row[0], row[1], row[2], row[3], row[4] = _link_frame(points[t], i)
                        row[5] = 1.0
                    if _frame_circle(row[0], row[1], row[2], row[3], row[4], circles[k]) - half_width < margin:
                        out[k] = False
                        break
                if not out[k]:
                    break
            if not out[k]:
                break
    return out


@njit(cache=True)
def _circles_clear(points: Points, circles: Obstacles, half_width: float, margin: float) -> np.ndarray:
    """Whether every link of postures ``(T, n + 1, 2)`` keeps ``margin`` from each circle, ``(K,)``.

    Each link's :func:`segment_circle_distance` less ``half_width``, compared with ``margin``
    (the arithmetic of :func:`link_clearances`), up to a circle's first link closer than that.
    The positions of a link in :data:`_BOX_POSTURES` consecutive postures share a box (around
    both ends); where a circle is farther than ``margin`` from it by :data:`_BOX_SLACK`, they
    are clear of the circle and are not measured.
    """
    frames, box = _link_boxes(points)
    return _boxes_clear(points, frames, box, circles, half_width, margin)


def circles_clear(q: ArrayLike, spec: ArmSpec, obstacles: ArrayLike | None, margin: float) -> np.ndarray:
    """Whether every link of every posture ``q`` ``(T, n)`` keeps ``margin`` [m] from each obstacle, ``(K,)``.

    ``link_clearances(q, spec, obstacles).min(axis=(0, 1)) >= margin`` in a compiled loop of the
    same arithmetic in real numbers (within 1e-15 m of it), answered circle by circle at the
    first link that settles it.
    """
    q = as_joints(q, spec).reshape(-1, spec.n_links)
    pts = np.ascontiguousarray(chain_points(q, spec.link_length))
    return _circles_clear(pts, as_obstacles(obstacles), 0.5 * spec.link_width, margin)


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


@cache
def _pair_tables(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Index tables over the ``(n + 1) x n`` point-to-link matrix for non-adjacent link pairs.

    For each pair ``(i, j)``, ``j >= i + 2``: the four endpoint-to-other-link entries, and
    the two pairs of orientation entries of the crossing test.
    """
    i, j = np.triu_indices(n, k=2)
    flat = lambda p, link: p * n + link  # noqa: E731
    ends = np.stack((flat(i, j), flat(i + 1, j), flat(j, i), flat(j + 1, i)), axis=-1)
    return ends, np.stack((flat(i, j), flat(i + 1, j)), -1), np.stack((flat(j, i), flat(j + 1, i)), -1)


def pair_gaps(n: int) -> np.ndarray:
    """Links between the two links of each non-adjacent pair, in the order of :func:`points_pair_clearances`."""
    i, j = np.triu_indices(n, k=2)
    return j - i - 1


def points_pair_clearances(points: Points, spec: ArmSpec) -> FloatArray:
    """Surface distance of every non-adjacent link pair, from joint points ``(..., n + 1, 2)``: ``(..., P)`` [m].

    Every joint point against every link in one vectorised pass; a pair of links is at
    the smallest of its four endpoint-to-link distances, or 0 where the two cross.
    Pairs ``(i, j)``, ``j >= i + 2``, in ``numpy.triu_indices(n, 2)`` order.
    """
    n = spec.n_links
    ends, side_i, side_j = _pair_tables(n)
    a, b = points[..., None, :-1, :], points[..., None, 1:, :]
    p = points[..., :, None, :]
    dist = point_segment_distance(p, a, b).reshape(points.shape[:-2] + (-1,))
    u = b - a
    w = p - a
    orient = (u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]).reshape(dist.shape)
    pair = dist[..., ends].min(axis=-1)
    oi, oj = orient[..., side_i], orient[..., side_j]
    crossing = (oi[..., 0] * oi[..., 1] < 0) & (oj[..., 0] * oj[..., 1] < 0)
    return np.where(crossing, 0.0, pair) - spec.link_width


def points_self_clearance(points: Points, spec: ArmSpec) -> FloatArray:
    """Like :func:`self_clearance`, from joint points ``(..., n + 1, 2)`` already computed."""
    if spec.n_links < 3:
        return np.full(points.shape[:-2], np.inf)
    return points_pair_clearances(points, spec).min(axis=-1)


def self_clearance_bound(q: ArrayLike, spec: ArmSpec) -> FloatArray:
    """A cheap lower bound on :func:`self_clearance`, shape ``(...,)`` [m].

    If every link direction lies within ``+-s/2`` of one direction (``s`` the span of the
    absolute link angles, below pi), two non-adjacent links are separated along it by at
    least one whole link between them, projected: ``l0 cos(s/2)``. ``-inf`` otherwise.
    """
    phi = np.cumsum(np.asarray(q, dtype=np.float64), axis=-1)
    span = phi.max(axis=-1) - phi.min(axis=-1)
    bound = spec.link_length * np.cos(0.5 * np.minimum(span, np.pi)) - spec.link_width
    return (
        np.where((span < np.pi) & (spec.n_links >= 3), bound, -np.inf)
        if spec.n_links >= 3
        else np.full(span.shape, np.inf)
    )


@njit(cache=True)
def _point_link(points: Points, p: int, link: int) -> tuple[float, float]:
    """:func:`point_segment_distance` from joint point ``p`` to link ``link`` of one posture, and the cross product.

    The cross product of the link with the point (from the link's start) is the orientation
    :func:`points_pair_clearances` tests crossings by.
    """
    ax, ay = points[link, 0], points[link, 1]
    abx, aby = points[link + 1, 0] - ax, points[link + 1, 1] - ay
    apx, apy = points[p, 0] - ax, points[p, 1] - ay
    denom = max(abx * abx + aby * aby, 1e-300)
    t = min(max((apx * abx + apy * aby) / denom, 0.0), 1.0)
    dx, dy = apx - t * abx, apy - t * aby
    return math.sqrt(dx * dx + dy * dy), abx * apy - aby * apx


@njit(cache=True)
def _pair_clearance(points: Points, i: int, j: int, width: float) -> float:
    """:func:`points_pair_clearances` of links ``i`` and ``j >= i + 2`` of one posture, operation for operation."""
    d0, o0 = _point_link(points, i, j)
    d1, o1 = _point_link(points, i + 1, j)
    d2, o2 = _point_link(points, j, i)
    d3, o3 = _point_link(points, j + 1, i)
    crossing = o0 * o1 < 0 and o2 * o3 < 0
    return (0.0 if crossing else min(min(d0, d1), min(d2, d3))) - width


@njit(cache=True)
def postures_self_clear(q: Joints, points: Points, link_length: float, width: float, margin: float) -> bool:
    """Whether every posture ``q`` ``(T, n)`` (joint points ``(T, n + 1, 2)``) keeps more than ``margin`` from itself.

    :func:`self_clearance` (between non-adjacent links) measured only where
    :func:`self_clearance_bound` is below ``margin``, operation for operation.
    """
    n = q.shape[1]
    if n < 3:
        return math.inf > margin
    for t in range(q.shape[0]):
        phi, low, high = 0.0, math.inf, -math.inf
        for i in range(n):
            phi += q[t, i]
            low, high = min(low, phi), max(high, phi)
        span = high - low
        bound = link_length * math.cos(0.5 * min(span, math.pi)) - width if span < math.pi else -math.inf
        if bound >= margin:
            continue
        for i in range(n - 2):
            for j in range(i + 2, n):
                if _pair_clearance(points[t], i, j, width) <= margin:
                    return False
    return True


def self_clearance(q: ArrayLike, spec: ArmSpec) -> FloatArray:
    """Smallest surface distance between non-adjacent links, shape ``(...,)`` [m].

    Adjacent links share a joint and are never counted; ``+inf`` for fewer than 3 links.
    """
    q = as_joints(q, spec)
    return points_self_clearance(chain_points(q, spec.link_length), spec)


def in_collision(q: ArrayLike, spec: ArmSpec, obstacles: ArrayLike | None, margin: float = 0.0) -> np.ndarray:
    """Whether a link comes within ``margin`` of an obstacle or touches a non-adjacent link."""
    q = as_joints(q, spec)
    pts = chain_points(q, spec.link_length)
    obs = as_obstacles(obstacles)
    return (points_clearance(pts, spec, obs) < margin) | (points_self_clearance(pts, spec) < 0.0)


def closest_free_reach(target: Points, spec: ArmSpec, starts: int = 96) -> float:
    """How close the end effector of a posture clear of the arm itself comes to ``target`` [m]; ``inf`` if none.

    The postures :func:`~hrm_gym.kinematics.reach_postures` ends in, those with a
    non-negative :func:`self_clearance` counted: a sufficient test (a target it says is
    reachable is), which refuses targets that only a posture lying on the arm reaches.
    """
    q, dist, _ = reach_postures(target, spec, starts)
    free = self_clearance(q, spec) >= 0.0
    return float(dist[free].min()) if free.any() else math.inf
