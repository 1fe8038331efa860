"""End-effector paths as polylines resampled by arc length, and routes around circles.

A path is an array of points ``(N, 2)`` [m]. Arcs are polylines with vertices every
:data:`ARC_STEP` on the circle, then :func:`resample` spaces points evenly by arc length.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit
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


def _segments_clear(a: np.ndarray, b: np.ndarray, circles: Obstacles, tol: float = 1e-9) -> np.ndarray:
    """Whether each segment ``a[e]``-``b[e]`` ``(E, 2)`` keeps out of every circle, ``(E,)``."""
    if circles.shape[0] == 0:
        return np.ones(a.shape[0], dtype=bool)
    d = point_segment_distance(circles[None, :, :2], a[:, None], b[:, None]) - circles[:, 2]
    return np.all(d >= -tol, axis=1)


def _arcs_clear(obs: Obstacles, own: np.ndarray, a0: np.ndarray, a1: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Whether each arc of circle ``own[e]`` from ``a0[e]`` to ``a1[e] > a0[e]`` keeps out of the other circles.

    Exact: the point of a circle nearest another centre lies in the direction of that
    centre, so an arc's distance to it is reached there when the arc covers that
    direction, and at an end of the arc otherwise.
    """
    c, r = obs[own, None, :2], obs[own, None, 2]
    offset = obs[None, :, :2] - c
    centre_distance = np.hypot(offset[..., 0], offset[..., 1])
    towards = np.arctan2(offset[..., 1], offset[..., 0])
    covered = np.mod(towards - a0[:, None], 2.0 * math.pi) <= (a1 - a0)[:, None]
    ends = [
        np.hypot(r * np.cos(a)[:, None] - offset[..., 0], r * np.sin(a)[:, None] - offset[..., 1]) for a in (a0, a1)
    ]
    nearest = np.where(covered, np.abs(centre_distance - r), np.minimum(*ends))
    clear = nearest - obs[None, :, 2] >= -tol
    clear[np.arange(own.shape[0]), own] = True
    return np.all(clear, axis=1)


def _point_tangents(p: np.ndarray, obs: Obstacles) -> tuple[np.ndarray, np.ndarray]:
    """Circle index and angle (around its centre) of the tangent points from ``p`` to each circle it lies outside."""
    d = np.hypot(p[0] - obs[:, 0], p[1] - obs[:, 1])
    outside = np.flatnonzero(d > obs[:, 2])
    base = np.arctan2(p[1] - obs[outside, 1], p[0] - obs[outside, 0])
    phi = np.arccos(obs[outside, 2] / d[outside])
    return np.repeat(outside, 2), np.stack((base + phi, base - phi), axis=1).ravel()


def _pair_tangents(obs: Obstacles) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The external and internal tangents between every two circles: circle and angle at each end."""
    i, j = np.triu_indices(obs.shape[0], 1)
    dx, dy = obs[j, 0] - obs[i, 0], obs[j, 1] - obs[i, 1]
    d = np.hypot(dx, dy)
    base = np.arctan2(dy, dx)
    ri, rj = obs[i, 2], obs[j, 2]
    external = d > np.abs(ri - rj)
    internal = d > ri + rj
    phi_e = np.arccos(np.clip((ri - rj) / np.where(external, d, 1.0), -1.0, 1.0))
    phi_i = np.arccos(np.clip((ri + rj) / np.where(internal, d, 1.0), -1.0, 1.0))
    on_i = np.stack((base + phi_e, base - phi_e, base + phi_i, base - phi_i), axis=1)
    on_j = on_i + np.array([0.0, 0.0, math.pi, math.pi])
    keep = np.stack((external, external, internal, internal), axis=1)
    rows = np.nonzero(keep)
    return i[rows[0]], on_i[rows], j[rows[0]], on_j[rows]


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
    if _segments_clear(s[None], g[None], obs)[0]:
        return line(s, g)
    graph = _TangentGraph(s, g, obs)
    order = _shortest_path(graph.points.shape[0], graph.tail, graph.head, graph.weight, 0, 1)
    if order is None:
        return None
    pieces = [s[None]]
    for u, v in zip(order[:-1], order[1:]):
        i, a0, a1 = graph.arc_between(u, v)
        pieces.append(arc(obs[i, :2], obs[i, 2], a0, a1)[1:] if i >= 0 else graph.points[v][None])
    return np.vstack(pieces)


class _TangentGraph:
    """The tangent graph of a start, a goal and circles: node 0 the start, 1 the goal, then tangent points.

    Its edges (``tail``, ``head``, ``weight``, undirected) are the free tangent segments
    and the free arcs between consecutive tangent points of a circle; an arc's circle and
    angles are kept by edge (``arc_circle`` is -1 for a segment).
    """

    def __init__(self, s: np.ndarray, g: np.ndarray, obs: Obstacles) -> None:
        start_circle, start_angle = _point_tangents(s, obs)
        goal_circle, goal_angle = _point_tangents(g, obs)
        pi, ai, pj, aj = _pair_tangents(obs)
        circle = np.concatenate((start_circle, goal_circle, pi, pj))
        angle = np.concatenate((start_angle, goal_angle, ai, aj))
        node = 2 + np.arange(circle.shape[0])
        n_s, n_g, n_p = start_circle.shape[0], goal_circle.shape[0], pi.shape[0]
        tail = np.concatenate((np.zeros(n_s, int), np.ones(n_g, int), node[n_s + n_g : n_s + n_g + n_p]))
        head = np.concatenate((node[: n_s + n_g], node[n_s + n_g + n_p :]))
        unit = np.stack((np.cos(angle), np.sin(angle)), axis=1)
        self.points = np.vstack((s, g, obs[circle, :2] + obs[circle, 2:3] * unit))
        free = _segments_clear(self.points[tail], self.points[head], obs)
        tail, head = tail[free], head[free]
        length = np.linalg.norm(self.points[tail] - self.points[head], axis=1)
        arc_tail, arc_head, circle, a0, a1 = _free_arcs(obs, circle, np.mod(angle, 2.0 * math.pi), node)
        self.tail = np.concatenate((tail, arc_tail))
        self.head = np.concatenate((head, arc_head))
        self.weight = np.concatenate((length, obs[circle, 2] * (a1 - a0)))
        self.arc_circle = np.concatenate((np.full(tail.shape[0], -1), circle))
        self.arc_angles = np.concatenate((np.zeros((tail.shape[0], 2)), np.stack((a0, a1), axis=1)))

    def arc_between(self, u: int, v: int) -> tuple[int, float, float]:
        """Circle and angles from ``u`` to ``v`` of the shortest edge joining them; circle -1 for a segment."""
        forward = (self.tail == u) & (self.head == v)
        edges = np.flatnonzero(forward | ((self.tail == v) & (self.head == u)))
        e = int(edges[np.argmin(self.weight[edges])])
        a0, a1 = self.arc_angles[e]
        return (int(self.arc_circle[e]), float(a0), float(a1)) if forward[e] else (int(self.arc_circle[e]), a1, a0)


def _free_arcs(
    obs: Obstacles, circle: np.ndarray, angle: np.ndarray, node: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The free arcs between consecutive tangent points of each circle: end nodes, circle, angles (``a1 > a0``)."""
    order = np.lexsort((angle, circle))
    circle, angle, node = circle[order], angle[order], node[order]
    begins = np.flatnonzero(np.r_[True, circle[1:] != circle[:-1]])
    nxt = np.arange(circle.shape[0]) + 1
    nxt[np.r_[begins[1:], circle.shape[0]] - 1] = begins
    a0, a1 = angle, angle[nxt]
    a1 = np.where(a1 <= a0, a1 + 2.0 * math.pi, a1)
    keep = np.flatnonzero(node != node[nxt])
    keep = keep[_arcs_clear(obs, circle[keep], a0[keep], a1[keep])]
    return node[keep], node[nxt[keep]], circle[keep], a0[keep], a1[keep]


def _shortest_path(
    count: int, tail: np.ndarray, head: np.ndarray, weight: np.ndarray, source: int, sink: int
) -> list[int] | None:
    """Nodes of the shortest path from ``source`` to ``sink`` over undirected edges (Dijkstra), or ``None``."""
    both = np.concatenate((tail, head)), np.concatenate((head, tail))
    order = np.argsort(both[0], kind="stable")
    start = np.searchsorted(both[0][order], np.arange(count + 1))
    prev = _dijkstra(start, both[1][order], np.concatenate((weight, weight))[order], source, sink)
    if prev[sink] < 0:
        return None
    path = [sink]
    while path[-1] != source:
        path.append(int(prev[path[-1]]))
    return path[::-1]


@njit(cache=True)
def _dijkstra(start: np.ndarray, neighbour: np.ndarray, weight: np.ndarray, source: int, sink: int) -> np.ndarray:
    """Predecessors on shortest paths from ``source`` over a CSR graph, until ``sink`` is settled; -1 if unreached."""
    count = start.shape[0] - 1
    dist = np.full(count, np.inf)
    prev = np.full(count, -1, dtype=np.int64)
    dist[source] = 0.0
    heap = [(0.0, source)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == sink:
            break
        if d > dist[u]:
            continue
        for k in range(start[u], start[u + 1]):
            v, nd = neighbour[k], d + weight[k]
            if nd < dist[v]:
                dist[v], prev[v] = nd, u
                heapq.heappush(heap, (nd, v))
    return prev
