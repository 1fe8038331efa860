"""Compiled collision queries for planners: postures and straight joint motions, checked one at a time.

The same distances as :mod:`hrm_gym.geometry` (a link is a segment of the link width, a
circle is a disc; the tests hold the two to each other), in loops that numba compiles,
so that a query can stop at the first pair of links that settles it. A motion is
checked by conservative advancement: each sample bounds how far along the motion it is
safe to jump. A link of obstacle clearance ``c`` may travel ``c - margin + w / 4`` (``w``
the link width), bounded by the joints' lever bound; two links of clearance ``s`` may
close by ``s - self_margin + h`` (``h`` the self slack, half a link width or ``self_margin`` where
that is less), bounded by the lever bound of the joints between them alone, since the joints
before both carry them as one rigid body. Samples are at least ``h`` of travel apart; in open
space a few cover a long motion. Links therefore keep ``self_margin - h >= 0`` apart all along.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hrm_gym.type_aliases import FloatArray

__all__ = [
    "postures_clearance",
    "postures_within",
    "postures_room",
    "motions_free",
    "motions_pass",
    "certified_gaps",
    "motion_may_touch",
    "peak_point_speed",
]


@njit(cache=True)
def _chain(q: FloatArray, l0: float, out: FloatArray) -> None:
    """Joint points of one posture into ``out`` ``(n + 1, 2)``."""
    phi, x, y = 0.0, 0.0, 0.0
    out[0, 0], out[0, 1] = 0.0, 0.0
    for i in range(q.shape[0]):
        phi += q[i]
        x += l0 * math.cos(phi)
        y += l0 * math.sin(phi)
        out[i + 1, 0], out[i + 1, 1] = x, y


@njit(cache=True)
def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    abx, aby = bx - ax, by - ay
    apx, apy = px - ax, py - ay
    denom = max(abx * abx + aby * aby, 1e-300)
    t = min(max((apx * abx + apy * aby) / denom, 0.0), 1.0)
    dx, dy = apx - t * abx, apy - t * aby
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def _segment_segment(pts: FloatArray, i: int, j: int) -> float:
    """Distance between links ``i`` and ``j`` (0 where they cross)."""
    ax, ay, bx, by = pts[i, 0], pts[i, 1], pts[i + 1, 0], pts[i + 1, 1]
    cx, cy, dx, dy = pts[j, 0], pts[j, 1], pts[j + 1, 0], pts[j + 1, 1]
    o1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    o2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    o3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    o4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    if o1 * o2 < 0.0 and o3 * o4 < 0.0:
        return 0.0
    d = _point_segment(ax, ay, cx, cy, dx, dy)
    d = min(d, _point_segment(bx, by, cx, cy, dx, dy))
    d = min(d, _point_segment(cx, cy, ax, ay, bx, by))
    return min(d, _point_segment(dx, dy, ax, ay, bx, by))


@njit(cache=True)
def _obstacle_clearance(pts: FloatArray, circles: FloatArray, half_width: float) -> float:
    best = math.inf
    for i in range(pts.shape[0] - 1):
        for k in range(circles.shape[0]):
            d = _point_segment(circles[k, 0], circles[k, 1], pts[i, 0], pts[i, 1], pts[i + 1, 0], pts[i + 1, 1])
            best = min(best, d - circles[k, 2] - half_width)
    return best


@njit(cache=True)
def _self_clearance(pts: FloatArray, l0: float, width: float, min_gap: int, cap: float) -> float:
    """Self clearance over pairs with more than ``min_gap`` links between: exact below ``cap``, else ``>= cap``.

    A pair whose nearest joint points are further apart than two links plus ``cap`` is skipped.
    """
    n = pts.shape[0] - 1
    best = cap
    for i in range(n):
        for j in range(i + 2 + min_gap, n):
            best = _nearer_pair(pts, i, j, l0, width, best)
    return best


@njit(cache=True, inline="always")
def _nearer_pair(pts: FloatArray, i: int, j: int, l0: float, width: float, best: float) -> float:
    """``best`` lowered to the clearance of links ``i`` and ``j`` where their joint points allow it to be lower."""
    ex, ey = pts[i, 0] - pts[j, 0], pts[i, 1] - pts[j, 1]
    if math.sqrt(ex * ex + ey * ey) - 2.0 * l0 - width >= best:
        return best
    return min(best, _segment_segment(pts, i, j) - width)


@njit(cache=True)
def _blocked_obstacle_clearance(
    pts: FloatArray, circles: FloatArray, half_width: float, centre: FloatArray, radius: FloatArray, count: int
) -> float:
    """:func:`_obstacle_clearance` passing over each block of links whose bounding circle cannot lower the minimum.

    The minimum is exact either way, so the result is the same to the bit.
    """
    n = pts.shape[0] - 1
    best = math.inf
    for k in range(circles.shape[0]):
        for b in range(count):
            ex, ey = circles[k, 0] - centre[b, 0], circles[k, 1] - centre[b, 1]
            if math.sqrt(ex * ex + ey * ey) - radius[b] - circles[k, 2] - half_width >= best:
                continue
            for i in range(b * _BLOCK, min(n, (b + 1) * _BLOCK)):
                d = _point_segment(circles[k, 0], circles[k, 1], pts[i, 0], pts[i, 1], pts[i + 1, 0], pts[i + 1, 1])
                best = min(best, d - circles[k, 2] - half_width)
    return best


@njit(cache=True)
def _blocked_self_clearance(
    pts: FloatArray,
    l0: float,
    width: float,
    cap: float,
    centre: FloatArray,
    radius: FloatArray,
    count: int,
    min_gap: int = 0,
) -> float:
    """:func:`_self_clearance` passing over pairs of blocks whose bounding circles keep them ``>= best`` apart.

    Skipped pairs lie no nearer than the minimum found, so the result is the same to the bit.
    """
    n = pts.shape[0] - 1
    best = cap
    for b1 in range(count):
        for b2 in range(b1, count):
            if min(n, (b2 + 1) * _BLOCK) - 1 < b1 * _BLOCK + 2 + min_gap:
                continue
            if b2 >= b1 + 2:
                ex, ey = centre[b1, 0] - centre[b2, 0], centre[b1, 1] - centre[b2, 1]
                if math.sqrt(ex * ex + ey * ey) - radius[b1] - radius[b2] - width >= best:
                    continue
            for i in range(b1 * _BLOCK, min(n, (b1 + 1) * _BLOCK)):
                for j in range(max(b2 * _BLOCK, i + 2 + min_gap), min(n, (b2 + 1) * _BLOCK)):
                    best = _nearer_pair(pts, i, j, l0, width, best)
    return best


@njit(cache=True)
def postures_clearance(
    q: FloatArray, l0: float, width: float, circles: FloatArray, self_cap: float
) -> tuple[FloatArray, FloatArray]:
    """Obstacle clearance and self clearance (exact below ``self_cap``, else ``>= self_cap``) of postures ``(C, n)``.

    Longer arms are cut into blocks of :data:`_BLOCK` links, whose bounding circles settle
    whole blocks against a circle or another block at once; the minima are the same.
    """
    count, n = q.shape
    pts = np.empty((n + 1, 2))
    centre = np.empty((n // _BLOCK + 1, 2))
    radius = np.empty(n // _BLOCK + 1)
    obstacle = np.empty(count)
    selfc = np.empty(count)
    blocked = n > 2 * _BLOCK
    for c in range(count):
        _chain(q[c], l0, pts)
        if blocked:
            blocks = _blocks(pts, centre, radius)
            obstacle[c] = _blocked_obstacle_clearance(pts, circles, 0.5 * width, centre, radius, blocks)
            selfc[c] = _blocked_self_clearance(pts, l0, width, self_cap, centre, radius, blocks)
        else:
            obstacle[c] = _obstacle_clearance(pts, circles, 0.5 * width)
            selfc[c] = _self_clearance(pts, l0, width, 0, self_cap) if n >= 3 else math.inf
    return obstacle, selfc


@njit(cache=True)
def postures_within(
    q: FloatArray, l0: float, width: float, circles: FloatArray, margin: float, self_margin: float
) -> np.ndarray:
    """Whether each posture ``(C, n)`` keeps ``margin`` from every circle and ``self_margin`` between its links.

    The test of :func:`postures_clearance` against both margins, settled at the first link that
    breaks the circles' margin; the links' own clearance is then measured only between links
    further apart along the chain than :func:`certified_gaps` of the posture alone certifies.
    """
    count, n = q.shape
    pts = np.empty((n + 1, 2))
    centre = np.empty((n // _BLOCK + 1, 2))
    radius = np.empty(n // _BLOCK + 1)
    out = np.zeros(count, dtype=np.bool_)
    blocked = n > 2 * _BLOCK
    gaps = certified_gaps(q, q, l0, self_margin + width) if n >= 3 else np.zeros(count, dtype=np.int64)
    for c in range(count):
        _chain(q[c], l0, pts)
        blocks = _blocks(pts, centre, radius) if blocked else 1
        if _breaks_margin(pts, circles, 0.5 * width, margin, centre, radius, blocks, blocked):
            continue
        if n < 3 or gaps[c] >= n - 2:
            out[c] = True
        elif blocked:
            selfc = _blocked_self_clearance(pts, l0, width, self_margin, centre, radius, blocks, gaps[c])
            out[c] = selfc >= self_margin
        else:
            out[c] = _self_clearance(pts, l0, width, gaps[c], self_margin) >= self_margin
    return out


@njit(cache=True)
def postures_room(
    q: FloatArray, l0: float, width: float, circles: FloatArray, margin: float, self_margin: float
) -> FloatArray:
    """Obstacle clearance less ``margin`` of postures ``(C, n)``; ``-inf`` where links come nearer than ``self_margin``.

    The links' own clearance is only tested, and only between links further apart along the
    chain than :func:`certified_gaps` of the posture certifies.
    """
    count, n = q.shape
    pts = np.empty((n + 1, 2))
    centre = np.empty((n // _BLOCK + 1, 2))
    radius = np.empty(n // _BLOCK + 1)
    out = np.empty(count)
    blocked = n > 2 * _BLOCK
    gaps = certified_gaps(q, q, l0, self_margin + width) if n >= 3 else np.zeros(count, dtype=np.int64)
    for c in range(count):
        _chain(q[c], l0, pts)
        if blocked:
            blocks = _blocks(pts, centre, radius)
            out[c] = _blocked_obstacle_clearance(pts, circles, 0.5 * width, centre, radius, blocks) - margin
        else:
            blocks = 1
            out[c] = _obstacle_clearance(pts, circles, 0.5 * width) - margin
        if n < 3 or gaps[c] >= n - 2:
            continue
        if blocked:
            selfc = _blocked_self_clearance(pts, l0, width, self_margin, centre, radius, blocks, gaps[c])
        else:
            selfc = _self_clearance(pts, l0, width, gaps[c], self_margin)
        if selfc < self_margin:
            out[c] = -math.inf
    return out


@njit(cache=True)
def _breaks_margin(
    pts: FloatArray,
    circles: FloatArray,
    half_width: float,
    margin: float,
    centre: FloatArray,
    radius: FloatArray,
    count: int,
    blocked: bool,
) -> bool:
    """Whether a link comes nearer a circle than ``margin``; blocks whose bounding circle keeps it are passed over."""
    n = pts.shape[0] - 1
    for k in range(circles.shape[0]):
        for b in range(count):
            lo, hi = (b * _BLOCK, min(n, (b + 1) * _BLOCK)) if blocked else (0, n)
            if blocked:
                ex, ey = circles[k, 0] - centre[b, 0], circles[k, 1] - centre[b, 1]
                if math.sqrt(ex * ex + ey * ey) - radius[b] - circles[k, 2] - half_width >= margin:
                    continue
            for i in range(lo, hi):
                d = _point_segment(circles[k, 0], circles[k, 1], pts[i, 0], pts[i, 1], pts[i + 1, 0], pts[i + 1, 1])
                if d - circles[k, 2] - half_width < margin:
                    return True
    return False


@njit(cache=True)
def _link_travel(dq: FloatArray, l0: float, out: FloatArray, turn: FloatArray, moment: FloatArray) -> None:
    """Bound on how far any point of each link moves along the motion ``dq``: ``l0 sum_{k<=i} |dq_k| (i + 1 - k)``.

    Also the prefix sums ``turn[i] = sum_{k<=i} |dq_k|`` and ``moment[i] = sum_{k<=i} k |dq_k|``
    that :func:`_relative_travel` needs.
    """
    a, b = 0.0, 0.0
    for i in range(dq.shape[0]):
        a += abs(dq[i])
        b += i * abs(dq[i])
        turn[i], moment[i] = a, b
        out[i] = l0 * ((i + 1) * a - b)


@njit(cache=True)
def _relative_travel(turn: FloatArray, moment: FloatArray, l0: float, i: int, j: int) -> float:
    """Bound on how far link ``j`` moves relative to link ``i < j``: ``l0 sum_{i<k<=j} |dq_k| (j + 1 - k)``.

    The joints up to ``i`` carry both links as one rigid body, so only those between them
    change their distance.
    """
    return l0 * ((j + 1) * (turn[j] - turn[i]) - (moment[j] - moment[i]))


#: Links per block of :func:`_blocks`: a block's bound settles all its links against a circle
#: or another block at once.
_BLOCK = 8


@njit(cache=True, inline="always")
def _blocks(pts: FloatArray, centre: FloatArray, radius: FloatArray) -> int:
    """Circles bounding each block of :data:`_BLOCK` links into ``centre`` and ``radius``; the number of blocks.

    A block's links lie in the convex hull of its joint points, so within the circle
    about the middle of its end joints that holds all of them.
    """
    n = pts.shape[0] - 1
    count = (n + _BLOCK - 1) // _BLOCK
    for b in range(count):
        lo, hi = b * _BLOCK, min(n, (b + 1) * _BLOCK)
        cx, cy = 0.5 * (pts[lo, 0] + pts[hi, 0]), 0.5 * (pts[lo, 1] + pts[hi, 1])
        r = 0.0
        for k in range(lo, hi + 1):
            ex, ey = pts[k, 0] - cx, pts[k, 1] - cy
            r = max(r, ex * ex + ey * ey)
        centre[b, 0], centre[b, 1], radius[b] = cx, cy, math.sqrt(r)
    return count


@njit(cache=True, inline="always")
def _obstacle_step(
    pts: FloatArray,
    tau: FloatArray,
    circles: FloatArray,
    width: float,
    margin: float,
    best: float,
    centre: FloatArray,
    radius: FloatArray,
    count: int,
) -> float:
    """The obstacle part of :func:`_step`: ``best`` lowered by each link's room to the circles, or -1.

    With more than one block (``count``), a block whose bounding circle keeps every link
    clear and whose farthest-travelling link could not lower ``best`` is passed over
    (``tau`` grows along the chain).
    """
    n = pts.shape[0] - 1
    for k in range(circles.shape[0]):
        for b in range(count):
            lo, hi = b * _BLOCK, min(n, (b + 1) * _BLOCK)
            if count > 1:
                ex, ey = circles[k, 0] - centre[b, 0], circles[k, 1] - centre[b, 1]
                low = math.sqrt(ex * ex + ey * ey) - radius[b] - circles[k, 2] - 0.5 * width
                if low >= margin and (tau[hi - 1] <= 0.0 or (low - margin + 0.25 * width) / tau[hi - 1] >= best):
                    continue
            for i in range(lo, hi):
                d = _point_segment(circles[k, 0], circles[k, 1], pts[i, 0], pts[i, 1], pts[i + 1, 0], pts[i + 1, 1])
                c = d - circles[k, 2] - 0.5 * width
                if c < margin:
                    return -1.0
                if tau[i] > 0.0:
                    best = min(best, (c - margin + 0.25 * width) / tau[i])
    return best


@njit(cache=True, inline="always")
def _self_slack(width: float, self_margin: float) -> float:
    """How far below ``self_margin`` two links may come between samples: half a link width, at most ``self_margin``."""
    return min(0.5 * width, self_margin)


@njit(cache=True, inline="always")
def _self_step(
    pts: FloatArray,
    turn: FloatArray,
    moment: FloatArray,
    width: float,
    l0: float,
    self_margin: float,
    min_gap: int,
    best: float,
    centre: FloatArray,
    radius: FloatArray,
    count: int,
) -> float:
    """The self part of :func:`_step`: ``best`` lowered by each pair of links' room, or -1.

    Pairs of blocks two or more apart are passed over where their bounding circles keep
    every pair apart and the pair that moves most relative to the other (the first link of
    one block, the last of the other) could not lower ``best``.
    """
    n = pts.shape[0] - 1
    slack = _self_slack(width, self_margin)
    for b1 in range(count):
        lo1, hi1 = b1 * _BLOCK, min(n, (b1 + 1) * _BLOCK)
        for b2 in range(b1, count):
            lo2, hi2 = b2 * _BLOCK, min(n, (b2 + 1) * _BLOCK)
            if hi2 - 1 < lo1 + 2 + min_gap:
                continue
            if b2 >= b1 + 2:
                ex, ey = centre[b1, 0] - centre[b2, 0], centre[b1, 1] - centre[b2, 1]
                low = math.sqrt(ex * ex + ey * ey) - radius[b1] - radius[b2] - width
                rel = _relative_travel(turn, moment, l0, lo1, hi2 - 1)
                if low >= self_margin and (rel <= 0.0 or (low - self_margin + slack) / rel >= best):
                    continue
            for i in range(lo1, hi1):
                for j in range(max(lo2, i + 2 + min_gap), hi2):
                    rel = _relative_travel(turn, moment, l0, i, j)
                    ex, ey = pts[i, 0] - pts[j, 0], pts[i, 1] - pts[j, 1]
                    low = math.sqrt(ex * ex + ey * ey) - 2.0 * l0 - width
                    if low >= self_margin and (rel <= 0.0 or (low - self_margin + slack) / rel >= best):
                        continue
                    d = _segment_segment(pts, i, j) - width
                    if d < self_margin:
                        return -1.0
                    if rel > 0.0:
                        best = min(best, (d - self_margin + slack) / rel)
    return best


@njit(cache=True)
def _step(
    pts: FloatArray,
    tau: FloatArray,
    turn: FloatArray,
    moment: FloatArray,
    circles: FloatArray,
    width: float,
    l0: float,
    margin: float,
    self_margin: float,
    min_gap: int,
    limit: float,
    centre: FloatArray,
    radius: FloatArray,
) -> float:
    """Largest fraction of the motion from this sample that keeps every link safe, capped at ``limit``.

    Negative when the sample itself breaks a margin. Link ``i`` keeps at least
    ``margin - w / 4`` while it travels no more than its clearance beyond that; two links
    stay apart while one travels less than their distance relative to the other. The
    result is the smallest of these bounds; blocks of links whose bounds cannot be the
    smallest are passed over (``centre`` and ``radius`` are work space of one row per block).
    """
    count = _blocks(pts, centre, radius) if pts.shape[0] > _BLOCK + 1 else 1
    best = _obstacle_step(pts, tau, circles, width, margin, limit, centre, radius, count)
    if best < 0.0:
        return best
    return _self_step(pts, turn, moment, width, l0, self_margin, min_gap, best, centre, radius, count)


@njit(cache=True)
def motions_free(
    q_from: FloatArray,
    dq: FloatArray,
    travel: FloatArray,
    gap: np.ndarray,
    l0: float,
    width: float,
    circles: FloatArray,
    margin: float,
    self_margin: float,
    probe: bool = True,
) -> np.ndarray:
    """Whether each straight motion ``q_from + t dq`` keeps the margins, by conservative advancement.

    ``travel`` bounds each motion's link-point travel, ``gap`` the link gaps certified
    free all along it (pairs with at most that many links between are not measured).
    Samples are half a link width of travel apart (``self_margin`` where that is less) where
    clearance is tight and further where it is not (see :func:`_step`). The start is stepped from, not tested
    (callers check it). With ``probe``, the rest of a motion that takes more than a few
    samples is probed at a few points (:func:`_probe_fails`), which refuses sooner what
    advancement would refuse; the answers are the same without it.
    """
    count, n = q_from.shape
    pts = np.empty((n + 1, 2))
    q = np.empty(n)
    tau = np.empty(n)
    turn = np.empty(n)
    moment = np.empty(n)
    centre = np.empty((n // _BLOCK + 1, 2))
    radius = np.empty(n // _BLOCK + 1)
    ok = np.ones(count, dtype=np.bool_)
    for p in range(count):
        if travel[p] <= 0.0:
            continue  # no motion: the start is the whole of it
        _link_travel(dq[p], l0, tau, turn, moment)
        guard = _self_slack(width, self_margin) / travel[p]
        t = min(1.0, guard)
        samples = 0
        while True:
            for i in range(n):
                q[i] = q_from[p, i] + t * dq[p, i]
            _chain(q, l0, pts)
            step = _step(
                pts, tau, turn, moment, circles, width, l0, margin, self_margin, gap[p], 1.0 - t, centre, radius
            )
            if step < 0.0:
                ok[p] = False
                break
            if t >= 1.0:
                break
            samples += 1
            if (
                probe
                and samples == _PROBE_AFTER
                and _probe_fails(
                    q_from[p], dq[p], t, q, pts, circles, width, l0, margin, self_margin, gap[p], centre, radius
                )
            ):
                ok[p] = False
                break
            t = min(1.0, t + max(guard, step))
    return ok


#: Samples of conservative advancement after which the rest of a motion is probed (:func:`_probe_fails`).
_PROBE_AFTER = 12
#: Where the rest of a motion is probed, as fractions of it: its end, then halves, quarters, eighths.
_PROBES = (1.0, 0.5, 0.25, 0.75, 0.125, 0.375, 0.625, 0.875)
#: Rounding allowance of a probe [m]: it refuses only what advancement would surely refuse.
_PROBE_SLACK = 1e-12


@njit(cache=True)
def _probe_fails(
    q_from: FloatArray,
    dq: FloatArray,
    t0: float,
    q: FloatArray,
    pts: FloatArray,
    circles: FloatArray,
    width: float,
    l0: float,
    margin: float,
    self_margin: float,
    min_gap: int,
    centre: FloatArray,
    radius: FloatArray,
) -> bool:
    """Whether a few samples of the rest of a motion, from ``t0`` on, show that advancement would refuse it.

    Advancement refuses an end that breaks the margins, and any motion it passes keeps at least
    ``margin - w / 4`` from every circle and ``self_margin - h`` between links all along (see
    :func:`_step`); a sample below those bounds settles the motion as refused at the cost of a few
    postures, where advancement in a tight place could take hundreds of small steps to reach it.
    The answer is the same either way. ``q``, ``pts``, ``centre`` and ``radius`` are work space.
    """
    n = q.shape[0]
    blocked = n > 2 * _BLOCK
    for f in _PROBES:
        t = t0 + f * (1.0 - t0)
        for i in range(n):
            q[i] = q_from[i] + t * dq[i]
        _chain(q, l0, pts)
        floor = margin if f == 1.0 else margin - 0.25 * width
        self_floor = self_margin if f == 1.0 else self_margin - _self_slack(width, self_margin)
        blocks = _blocks(pts, centre, radius) if blocked else 1
        if _breaks_margin(pts, circles, 0.5 * width, floor - _PROBE_SLACK, centre, radius, blocks, blocked):
            return True
        if n < 3 or min_gap >= n - 2:
            continue
        if blocked:
            selfc = _blocked_self_clearance(pts, l0, width, self_floor, centre, radius, blocks, min_gap)
        else:
            selfc = _self_clearance(pts, l0, width, min_gap, self_floor)
        if selfc < self_floor - _PROBE_SLACK:
            return True
    return False


@njit(cache=True)
def motions_pass(
    q_from: FloatArray,
    q_to: FloatArray,
    l0: float,
    width: float,
    circles: FloatArray,
    margin: float,
    self_margin: float,
) -> np.ndarray:
    """:func:`motions_free` of the straight motions from ``q_from`` to ``q_to`` ``(P, n)``, in one call.

    Each motion's travel bound is :func:`hrm_gym.kinematics.max_point_travel` (each joint's
    turn times the length of the chain beyond it) and its certified gap
    :func:`certified_gaps` for ``self_margin`` plus the link width.
    """
    count, n = q_from.shape
    dq = q_to - q_from
    travel = np.zeros(count)
    for p in range(count):
        for i in range(n):
            travel[p] += abs(dq[p, i]) * (l0 * (n - i))
    gap = certified_gaps(q_from, q_to, l0, self_margin + width)
    return motions_free(q_from, dq, travel, gap, l0, width, circles, margin, self_margin)


@njit(cache=True)
def certified_gaps(q_from: FloatArray, q_to: FloatArray, l0: float, need: float) -> np.ndarray:
    """For each straight motion: the most links ``G`` between two links that keep ``need`` between their axes.

    Along a straight joint motion no joint turns further from zero than at one of its
    ends; the links from ``i`` to ``j`` then head within ``s / 2`` of one direction, ``s``
    the sum of those largest turns, and if ``s < pi`` the ``g`` links between them hold
    them ``g l0 cos(s / 2)`` apart. ``n - 2`` means every pair is certified.
    """
    count, n = q_from.shape
    out = np.empty(count, dtype=np.int64)
    total = np.empty(n)
    for p in range(count):
        total[0] = 0.0
        for k in range(1, n):
            total[k] = total[k - 1] + max(abs(q_from[p, k]), abs(q_to[p, k]))
        out[p] = max(n - 2, 0)
        for g in range(1, n - 1):
            span = 0.0
            for i in range(n - g - 1):
                span = max(span, total[i + g + 1] - total[i])
            if span >= math.pi or g * l0 * math.cos(0.5 * span) < need:
                out[p] = g - 1
                break
    return out


@njit(cache=True)
def motion_may_touch(q: FloatArray, l0: float, width: float, circles: FloatArray, reach: float, min_gap: int) -> bool:
    """Whether a link of ``q`` is within ``reach`` of a circle, or ``2 reach`` of a link over ``min_gap`` links away."""
    n = q.shape[0]
    pts = np.empty((n + 1, 2))
    _chain(q, l0, pts)
    if _obstacle_clearance(pts, circles, 0.5 * width) < reach:
        return True
    return n >= 3 and min_gap < n - 2 and _self_clearance(pts, l0, width, min_gap, 2.0 * reach) < 2.0 * reach


@njit(cache=True)
def peak_point_speed(q: FloatArray, rates: FloatArray, l0: float, period: float, half_width: float) -> float:
    """Largest speed of any link point [m/s] along the motion ``q + t rates``, at ``t`` = 0, period / 2, period.

    At each instant the joint points' velocities (as :func:`hrm_gym.kinematics.joint_velocities`
    gives them; points along a link move at speeds between its two ends'), plus the largest
    link turn rate times ``half_width`` for the rim.
    """
    n = q.shape[0]
    best, rim, turn = 0.0, 0.0, 0.0
    for i in range(n):
        turn += rates[i]
        rim = max(rim, abs(turn))
    for k in range(3):
        t = 0.5 * k * period
        phi, omega, vx, vy = 0.0, 0.0, 0.0, 0.0
        for i in range(n):
            phi += q[i] + t * rates[i]
            omega += rates[i]
            vx -= l0 * omega * math.sin(phi)
            vy += l0 * omega * math.cos(phi)
            best = max(best, vx * vx + vy * vy)
    return math.sqrt(best) + half_width * rim
