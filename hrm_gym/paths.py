"""End-effector paths as polylines resampled by arc length, and routes around circles.

A path is an array of points ``(N, 2)`` [m]. Arcs are polylines with vertices every
:data:`ARC_STEP` on the circle, then :func:`resample` spaces points evenly by arc length.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numpy.typing import ArrayLike

from hrm_gym.geometry import as_obstacles, point_segment_distance
from hrm_gym.type_aliases import Obstacles, Points

__all__ = [
    "as_points",
    "resample",
    "path_length",
    "line",
    "arc",
    "circle",
    "polyline",
    "line_arc_line",
    "tangent_route",
]

#: Angular step of arc polylines [rad]; their chords dip inside the circle by at most
#: ``radius * (1 - cos(ARC_STEP / 2))``, 0.015 % of the radius.
ARC_STEP = math.radians(2.0)


def as_points(points: ArrayLike, name: str, min_points: int = 1) -> Points:
    """``points`` as a float array ``(N, 2)`` (a single ``(2,)`` point becomes ``(1, 2)``), or ``ValueError``."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (N, 2)") from exc
    if arr.ndim == 1 and arr.shape == (2,) and min_points == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < min_points:
        raise ValueError(f"{name} must have shape (N, 2) with N >= {min_points}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def path_length(points: ArrayLike) -> float:
    """Length of the polyline through ``points`` [m]."""
    pts = as_points(points, "points")
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def resample(points: ArrayLike, spacing: float) -> Points:
    """Points evenly spaced by arc length along a polyline, both ends kept.

    Args:
        points: Polyline vertices ``(N, 2)``.
        spacing: Largest distance between consecutive output points [m].
    """
    pts = as_points(points, "points")
    spacing = _positive("spacing", spacing)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    total = s[-1]
    if total == 0.0:
        return pts[:1].copy()
    count = max(1, int(math.ceil(total / spacing - 1e-9)))
    u = np.linspace(0.0, total, count + 1)
    keep = np.concatenate(([True], seg > 0))
    s, pts = s[keep], pts[keep]
    return np.stack((np.interp(u, s, pts[:, 0]), np.interp(u, s, pts[:, 1])), axis=1)


def line(start: ArrayLike, end: ArrayLike) -> Points:
    """The segment from ``start`` to ``end`` as a two-point polyline."""
    return np.vstack((as_points(start, "start"), as_points(end, "end")))


def arc(centre: ArrayLike, radius: float, start_angle: float, end_angle: float) -> Points:
    """Arc of a circle from ``start_angle`` to ``end_angle`` [rad], counter-clockwise if increasing."""
    c = as_points(centre, "centre")[0]
    radius = _positive("radius", radius)
    count = max(2, int(math.ceil(abs(end_angle - start_angle) / ARC_STEP)) + 1)
    a = np.linspace(start_angle, end_angle, count)
    return c + radius * np.stack((np.cos(a), np.sin(a)), axis=1)


def circle(centre: ArrayLike, radius: float, start_angle: float = 0.0, turns: float = 1.0) -> Points:
    """A full circle (or ``turns`` of one), counter-clockwise from ``start_angle``."""
    return arc(centre, radius, start_angle, start_angle + 2.0 * math.pi * turns)


def polyline(vertices: ArrayLike) -> Points:
    """The polyline through ``vertices`` ``(N, 2)``, N >= 2."""
    return as_points(vertices, "vertices", min_points=2).copy()


def _tangent_angles(p: np.ndarray, c: np.ndarray, r: float) -> list[float]:
    """Angles (around ``c``) of the two tangent points from ``p`` to the circle."""
    d = math.hypot(p[0] - c[0], p[1] - c[1])
    if d <= r:
        return []
    base = math.atan2(p[1] - c[1], p[0] - c[0])
    phi = math.acos(r / d)
    return [base + phi, base - phi]


def line_arc_line(start: ArrayLike, goal: ArrayLike, centre: ArrayLike, radius: float, side: int = 1) -> Points:
    """The paper's line-arc-line path: tangent to a circle, around it, tangent to the goal.

    Args:
        start: First end point, outside the circle.
        goal: Last end point, outside the circle.
        centre: Centre of the (inflated) circle to pass.
        radius: Its radius.
        side: ``+1`` travels around the circle counter-clockwise, ``-1`` clockwise.
    """
    s, g = as_points(start, "start")[0], as_points(goal, "goal")[0]
    c = as_points(centre, "centre")[0]
    radius = _positive("radius", radius)
    if side not in (1, -1):
        raise ValueError(f"side must be +1 or -1, got {side!r}")
    ts, tg = _tangent_angles(s, c, radius), _tangent_angles(g, c, radius)
    if not ts or not tg:
        raise ValueError("start and goal must lie outside the circle")
    # Counter-clockwise travel leaves the start at the tangent point base + phi and
    # reaches the goal's tangent line at base - phi (angles around the centre).
    a0 = ts[0] if side == 1 else ts[1]
    a1 = tg[1] if side == 1 else tg[0]
    if side == 1:
        while a1 < a0:
            a1 += 2.0 * math.pi
    else:
        while a1 > a0:
            a1 -= 2.0 * math.pi
    return np.vstack((s, arc(c, radius, a0, a1), g))


def _segment_clear(a: np.ndarray, b: np.ndarray, circles: Obstacles, tol: float = 1e-9) -> bool:
    if circles.shape[0] == 0:
        return True
    d = point_segment_distance(circles[:, :2], a, b) - circles[:, 2]
    return bool(np.all(d >= -tol))


def _arc_clear(c: np.ndarray, r: float, a0: float, a1: float, circles: Obstacles, own: int) -> bool:
    pts = arc(c, r, a0, a1)
    others = np.delete(circles, own, axis=0)
    if others.shape[0] == 0:
        return True
    d = np.linalg.norm(pts[:, None, :] - others[None, :, :2], axis=2) - others[:, 2]
    return bool(np.all(d >= -1e-9))


def _circle_tangent_angles(ci: np.ndarray, cj: np.ndarray) -> list[tuple[float, float]]:
    """Angle pairs ``(on i, on j)`` of the external and internal tangents between two circles."""
    (xi, yi, ri), (xj, yj, rj) = ci, cj
    dx, dy = xj - xi, yj - yi
    d = math.hypot(dx, dy)
    base = math.atan2(dy, dx)
    pairs = []
    if d > abs(ri - rj):
        phi = math.acos((ri - rj) / d)
        for sgn in (1, -1):
            pairs.append((base + sgn * phi, base + sgn * phi))
    if d > ri + rj:
        phi = math.acos((ri + rj) / d)
        for sgn in (1, -1):
            pairs.append((base + sgn * phi, base + sgn * phi + math.pi))
    return pairs


def tangent_route(start: ArrayLike, goal: ArrayLike, circles: ArrayLike | None) -> Points | None:
    """Shortest path from ``start`` to ``goal`` that stays outside every circle.

    The straight segment when it is clear; otherwise lines tangent to the circles
    joined by arcs along them (the tangent graph), found by Dijkstra's algorithm.

    Returns:
        The route as a polyline ``(N, 2)``, or ``None`` when start or goal lies inside a
        circle or no route exists.
    """
    s, g = as_points(start, "start")[0], as_points(goal, "goal")[0]
    obs = as_obstacles(circles, "circles")
    if obs.shape[0] and (
        np.any(np.hypot(*(s - obs[:, :2]).T) < obs[:, 2]) or np.any(np.hypot(*(g - obs[:, :2]).T) < obs[:, 2])
    ):
        return None
    if _segment_clear(s, g, obs):
        return line(s, g)
    # Nodes: 0 = start, 1 = goal, then tangent points (circle index, angle).
    coords: list[np.ndarray] = [s, g]
    on_circle: dict[int, list[tuple[float, int]]] = {i: [] for i in range(obs.shape[0])}
    edges: dict[int, list[tuple[int, float]]] = {0: [], 1: []}

    def add_node(i: int, a: float) -> int:
        idx = len(coords)
        c = obs[i]
        coords.append(np.array([c[0] + c[2] * math.cos(a), c[1] + c[2] * math.sin(a)]))
        on_circle[i].append((a % (2.0 * math.pi), idx))
        edges[idx] = []
        return idx

    def connect(u: int, v: int) -> None:
        if _segment_clear(coords[u], coords[v], obs):
            w = float(np.linalg.norm(coords[u] - coords[v]))
            edges[u].append((v, w))
            edges[v].append((u, w))

    for i in range(obs.shape[0]):
        for end in (0, 1):
            for a in _tangent_angles(coords[end], obs[i, :2], obs[i, 2]):
                connect(end, add_node(i, a))
        for j in range(i + 1, obs.shape[0]):
            for ai, aj in _circle_tangent_angles(obs[i], obs[j]):
                u, v = add_node(i, ai), add_node(j, aj)
                connect(u, v)
    arcs = _arc_edges(obs, on_circle, edges)
    order = _shortest_path(edges, 0, 1)
    if order is None:
        return None
    pieces = [coords[0][None]]
    for u, v in zip(order[:-1], order[1:]):
        if (u, v) in arcs:
            i, a0, a1 = arcs[(u, v)]
            pieces.append(arc(obs[i, :2], obs[i, 2], a0, a1)[1:])
        else:
            pieces.append(coords[v][None])
    return np.vstack(pieces)


_Edges = dict[int, list[tuple[int, float]]]


def _arc_edges(
    obs: np.ndarray, on_circle: dict[int, list[tuple[float, int]]], edges: _Edges
) -> dict[tuple[int, int], tuple[int, float, float]]:
    """Join consecutive tangent points on each circle by their free arcs; the arcs by node pair."""
    arcs: dict[tuple[int, int], tuple[int, float, float]] = {}
    for i, nodes in on_circle.items():
        nodes.sort()
        r = obs[i, 2]
        for idx in range(len(nodes)):
            (a0, u), (a1, v) = nodes[idx], nodes[(idx + 1) % len(nodes)]
            if a1 <= a0:
                a1 += 2.0 * math.pi
            if u == v or not _arc_clear(obs[i, :2], r, a0, a1, obs, i):
                continue
            w = r * (a1 - a0)
            edges[u].append((v, w))
            edges[v].append((u, w))
            arcs[(u, v)] = (i, a0, a1)
            arcs[(v, u)] = (i, a1, a0)
    return arcs


def _shortest_path(edges: _Edges, source: int, sink: int) -> list[int] | None:
    """Nodes of the shortest path from ``source`` to ``sink`` (Dijkstra), or ``None``."""
    dist = {source: 0.0}
    prev: dict[int, int] = {}
    heap = [(0.0, source)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == sink:
            break
        if d > dist.get(u, math.inf):
            continue
        for v, w in edges[u]:
            nd = d + w
            if nd < dist.get(v, math.inf):
                dist[v], prev[v] = nd, u
                heapq.heappush(heap, (nd, v))
    if sink not in prev:
        return None
    order = [sink]
    while order[-1] != source:
        order.append(prev[order[-1]])
    return order[::-1]
