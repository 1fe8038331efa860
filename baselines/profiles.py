"""Beta per equivalent link: postures of a target found where no posture of the family is free.

The family gives every equivalent link of a posture the same ``beta``. The paper clears an
obstacle by changing the angle of the equivalent link that meets it; here, from the family's
postures of the target nearest to free, each equivalent link's ``beta`` is changed in turn
(:func:`~baselines.elm.solve_profile`), and the change that most increases the posture's room to
the circles (:meth:`~baselines.collision.CollisionChecker.room`) is kept, round after round, halving the
change where none helps. A search of ``m`` changes per round, not a grid over all combinations.
"""

from __future__ import annotations

import numpy as np

from baselines import elm
from baselines.collision import CollisionChecker
from baselines.postures import PostureFamily
from hrm_gym.type_aliases import Joints, Points

__all__ = ["adjusted_postures"]


def adjusted_postures(
    target: Points,
    family: PostureFamily,
    checker: CollisionChecker,
    seeds: int = 8,
    rounds: int = 16,
) -> Joints:
    """Free postures reaching ``target`` with a ``beta`` of its own per equivalent link, most room first.

    Args:
        target: End-effector point ``(2,)`` [m].
        family: The posture family whose postures of ``target`` seed the search.
        checker: The collision checker that says what is free.
        seeds: The family's postures (within the limits, least inside a circle first) adjusted.
        rounds: Rounds of one-link changes per seed.

    Returns:
        ``(F, n)`` postures, each free of circles and of itself; ``(0, n)`` where none is found.
    """
    spec = checker.spec
    x, y = float(target[0]), float(target[1])
    q, ok = family.layer(x, y)
    idx = np.flatnonzero(ok & (family.profile_group > 0))
    if idx.size == 0:
        return np.zeros((0, spec.n_links))
    room = checker.room(q[idx])
    idx = idx[np.argsort(-room, kind="stable")][:seeds]
    found: list[tuple[float, Joints]] = []
    # Group sizes in the order of their best seed; the next only while none has reached the margin.
    for k in dict.fromkeys(family.profile_group[idx].tolist()):
        mine = idx[family.profile_group[idx] == k]
        betas = np.stack([family.profile_betas[g] for g in mine])
        found.extend(_ascend(x, y, k, betas, family.profile_elbow[mine], checker, rounds))
        if found and max(value for value, _ in found) >= checker.margin:
            break
    found.sort(key=lambda item: -item[0])
    if not found:
        return np.zeros((0, spec.n_links))
    return np.stack([posture for _, posture in found])


def _ascend(
    x: float,
    y: float,
    k: int,
    betas: np.ndarray,
    elbow: np.ndarray,
    checker: CollisionChecker,
    rounds: int,
) -> list[tuple[float, Joints]]:
    """Coordinate ascent of the room over each seed's betas ``(S, m)``; the free results with their room.

    Each round tries, for every seed, each equivalent link's beta moved by ``+-step`` and
    ``+-step / 2`` (within its range), all seeds solved and checked in one batch; a seed
    takes its best change where that raises its room, else halves its step. The search stops
    once one seed's room reaches the margin (a clearance of two margins).
    """
    spec = checker.spec
    seeds, m = betas.shape
    bound = elm.beta_range(spec, k) * (1.0 - 1e-9)
    q, ok = elm.solve_profiles(np.array([x]), np.array([y]), spec, k, betas, elbow)
    current = np.where(ok, checker.room(np.nan_to_num(q)), -np.inf)
    posture = q.copy()
    step = np.full(seeds, 0.25 * bound)
    moves = np.concatenate((np.eye(m), -np.eye(m)))  # (2m, m)
    tries = moves.shape[0]
    rows = np.arange(seeds)
    for _ in range(rounds):
        if current.max() >= checker.margin:
            break
        trial = np.clip(betas[:, None, :] + step[:, None, None] * moves[None], -bound, bound)
        q_t, ok_t = elm.solve_profiles(
            np.array([x]), np.array([y]), spec, k, trial.reshape(-1, m), np.repeat(elbow, tries)
        )
        flat = np.full(seeds * tries, -np.inf)
        if ok_t.any():
            flat[ok_t] = checker.room(q_t[ok_t])
        value = flat.reshape(seeds, tries)
        best = np.argmax(value, axis=1)
        gain = value[rows, best] > current
        step[~gain] *= 0.5
        won = rows[gain]
        betas[won] = trial[won, best[won]]
        current[won] = value[won, best[won]]
        posture[won] = q_t[won * tries + best[won]]
    return [(float(current[s]), posture[s]) for s in range(seeds) if current[s] >= 0.0]
