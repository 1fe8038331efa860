"""Whole episodes on scenes the project's generators never make: what a new user brings.

    python benchmarks/outside_scenes.py [--n-links 6 12 30 64] [--scenes 30] [--circles 1 5] [--curled | --across]
        [--ompl] [--out CSV]

A scene: ``K`` circles (``--circles LO HI``) of radii ``--radii`` [m, scaled by reach / 0.6]
with centres between 25 % and 90 % of the reach in any direction, none touching the start;
a start posture of small random joint angles (``--curled`` draws it anywhere within the
limits); a target at the end effector of a random collision-free posture within the limits.
``--across`` draws the circles where they are in the way instead: 40 % across the line from
the start's end effector to the target (a few centimetres to either side of it), 20 % near the
base (8-30 % of the reach) and 40 % beside the target (1.5-5 cm from it, so that the end link
may have no room on it with the planners' margin); the start's joints within a random share of
+-0.5 rad, the target posture within a random share of 30-100 % of the limits, neither touching
a circle. Scenes go in through ``reset(options={"obstacles", "target", "q0"})``. The generators
are this file's own (numpy only), not ``hrm_gym.scenarios``.

Prints, per arm: the ELM expert's successes, contacts, time-outs, time-outs with no reason, the
successes of the expert without its joint-space search (``joint_search=False``: the
equivalent-links routes alone), and (with ``--ompl``) the OMPL peer's; "solved by any" counts
the scenes that some method solved.
``--out`` appends the rows to a CSV (``docs/results/outside/outside.csv`` holds the
README's; ``python -m baselines.report`` turns it into the table).
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from collections import Counter
from pathlib import Path

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from baselines.evaluate import failure_reason
from baselines.policy import PlanFollowingPolicy
from hrm_gym.geometry import in_collision
from hrm_gym.kinematics import forward
from hrm_gym.soak import arm_for
from hrm_gym.spec import ArmSpec


def outside_scene(
    spec: ArmSpec, rng: np.random.Generator, circles: tuple[int, int], radii: tuple[float, float], curled: bool
) -> dict[str, np.ndarray]:
    """One scene as ``reset`` options: obstacles ``(K, 3)``, target ``(2,)``, start ``q0`` ``(n,)``."""
    n, lim, reach = spec.n_links, spec.joint_limit, spec.reach
    scale = reach / 0.6
    while True:
        spread = lim if curled else 0.15
        q0 = rng.uniform(-spread, spread, n)
        if in_collision(q0, spec, None):
            continue
        count = int(rng.integers(circles[0], circles[1] + 1))
        kept: list[np.ndarray] = []
        for _ in range(50 * count):
            if len(kept) == count:
                break
            r = rng.uniform(*radii) * scale
            rho, phi = rng.uniform(0.25, 0.9) * reach, rng.uniform(-math.pi, math.pi)
            circle = np.array([rho * math.cos(phi), rho * math.sin(phi), r])
            if not in_collision(q0, spec, circle[None], margin=0.005 * scale):
                kept.append(circle)
        obstacles = np.array(kept).reshape(-1, 3)
        for _ in range(200):
            q_goal = rng.uniform(-lim, lim, n)
            if not in_collision(q_goal, spec, obstacles, margin=0.005 * scale):
                return {"obstacles": obstacles, "target": forward(q_goal, spec)[-1], "q0": q0}


#: Shares of the circles of an ``--across`` scene across the way and near the base (the rest beside the target).
_ACROSS, _NEAR_BASE = 0.4, 0.2


def across_scene(
    spec: ArmSpec, rng: np.random.Generator, circles: tuple[int, int], radii: tuple[float, float]
) -> dict[str, np.ndarray]:
    """One ``--across`` scene as ``reset`` options (see the module's description)."""
    n, lim, reach = spec.n_links, spec.joint_limit, spec.reach
    scale = reach / 0.6
    while True:
        q0 = rng.uniform(-0.5, 0.5, n) * rng.uniform(0.0, 1.0)
        q_goal = rng.uniform(-lim, lim, n) * rng.uniform(0.3, 1.0)
        if in_collision(q0, spec, None) or in_collision(q_goal, spec, None):
            continue
        p0, goal = forward(q0, spec)[-1], forward(q_goal, spec)[-1]
        count = int(rng.integers(circles[0], circles[1] + 1))
        kept: list[np.ndarray] = []
        for _ in range(50 * count):
            if len(kept) == count:
                break
            r, u = rng.uniform(*radii) * scale, rng.random()
            if u < _ACROSS:
                t = rng.uniform(0.2, 0.8)
                centre = (1.0 - t) * p0 + t * goal + rng.normal(0.0, 0.05 * scale, 2)
            elif u < _ACROSS + _NEAR_BASE:
                rho, phi = rng.uniform(0.08, 0.3) * reach, rng.uniform(-math.pi, math.pi)
                centre = np.array([rho * math.cos(phi), rho * math.sin(phi)])
            else:
                phi, gap = rng.uniform(-math.pi, math.pi), r + rng.uniform(0.015, 0.05) * scale
                centre = goal + gap * np.array([math.cos(phi), math.sin(phi)])
            circle = np.array([centre[0], centre[1], r])
            if math.hypot(*centre) - r < 0.02 * scale:
                continue  # over the base
            if not any(in_collision(q, spec, circle[None], margin=0.005 * scale) for q in (q0, q_goal)):
                kept.append(circle)
        if kept:
            return {"obstacles": np.array(kept), "target": goal, "q0": q0}


def episode(env: gym.Env, policy: object, options: dict) -> tuple[bool, bool, str, int, float]:
    """Success, contact, failure reason, steps and the least end-effector distance of one episode."""
    obs, info = env.reset(seed=0, options=options)
    start, done, touched, steps, closest = True, False, False, 0, math.inf
    before = len(getattr(policy, "failures", []))
    while not done:
        action, _ = policy.predict(obs, episode_start=np.array([start]))  # type: ignore[attr-defined]
        obs, _, terminated, truncated, info = env.step(action)
        start, done, steps = False, terminated or truncated, steps + 1
        touched |= bool(info["collision"])
        closest = min(closest, float(info["distance"]))
    success = bool(info["is_success"]) and not touched
    reasons = getattr(policy, "failures", [])[before:]
    why = "" if success else info.get("failure") or failure_reason(touched, reasons)
    return success, touched, why, steps, closest


def main() -> None:
    """Print one table row per arm, then the failure reasons."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n-links", type=int, nargs="+", default=[6, 12, 30, 64])
    parser.add_argument("--scenes", type=int, default=30)
    parser.add_argument("--circles", type=int, nargs=2, default=[1, 5], metavar=("LO", "HI"))
    parser.add_argument("--radii", type=float, nargs=2, default=[0.02, 0.07], metavar=("LO", "HI"))
    parser.add_argument("--curled", action="store_true", help="start postures anywhere within the limits")
    parser.add_argument("--across", action="store_true", help="circles in the way, near the base, beside the target")
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--ompl", action="store_true", help="also run the OMPL peer (needs the ompl extra)")
    parser.add_argument("--out", type=Path, default=None, help="append the rows to this CSV")
    args = parser.parse_args()
    if args.across and args.curled:
        parser.error("--across and --curled are two generators: give one")
    family = f"{args.circles[0]}-{args.circles[1]} circles of {100 * args.radii[0]:g}-{100 * args.radii[1]:g} cm" + (
        ", curled starts" if args.curled else ", across the way" if args.across else ""
    )
    from baselines.expert import ELMExpert

    print("| arm | ELM solved | ELM contacts | ELM time-outs | no reason | routes alone", end="")
    print(" | OMPL solved | OMPL contacts | any | s |\n|---|---|---|---|---|---|---|---|---|---|")
    for n in args.n_links:
        spec = arm_for(n)
        rng = np.random.default_rng(args.seed + n)
        circles, radii = tuple(args.circles), tuple(args.radii)
        if args.across:
            scenes = [across_scene(spec, rng, circles, radii) for _ in range(args.scenes)]
        else:
            scenes = [outside_scene(spec, rng, circles, radii, args.curled) for _ in range(args.scenes)]
        env = gym.make(
            "HRMAvoid-v0", n_links=n, link_length=spec.link_length, link_width=spec.link_width, max_obstacles=12
        )
        policies: dict[str, PlanFollowingPolicy] = {"elm": ELMExpert(env), "routes": ELMExpert(env, joint_search=False)}
        if args.ompl:
            from baselines.peers import OMPLPolicy

            policies["ompl"] = OMPLPolicy(env)
        t0 = time.perf_counter()
        solved: dict[str, list[bool]] = {k: [] for k in policies}
        contacts: Counter = Counter()
        reasons: Counter = Counter()
        timeouts = silent = 0
        for options in scenes:
            for name, policy in policies.items():
                policy.slots = []
                ok, touched, why, _, _ = episode(env, policy, options)
                solved[name].append(ok)
                contacts[name] += touched
                if name == "elm" and not ok:
                    reasons[why] += 1
                    timeouts += not touched
                    silent += (not touched) and why.startswith("time-out: plan found")
        anyone = np.any([solved[k] for k in solved], axis=0).sum()
        ompl = f"{sum(solved['ompl'])} | {contacts['ompl']}" if args.ompl else "- | -"
        seconds = time.perf_counter() - t0
        print(
            f"| {n} | {sum(solved['elm'])} | {contacts['elm']} | {timeouts} | {silent} | {sum(solved['routes'])} "
            f"| {ompl} | {anyone} | {seconds:.0f} |",
            flush=True,
        )
        for why, count in reasons.most_common():
            print(f"    {count} x {why[:160]}", flush=True)
        env.close()
        if args.out is not None:
            row = {
                "family": family, "n_links": n, "scenes": args.scenes, "seed": args.seed,
                "elm_solved": sum(solved["elm"]), "elm_contacts": contacts["elm"], "elm_timeouts": timeouts,
                "elm_timeouts_without_reason": silent, "routes_solved": sum(solved["routes"]),
                "routes_contacts": contacts["routes"],
                "ompl_solved": sum(solved["ompl"]) if args.ompl else "",
                "ompl_contacts": contacts["ompl"] if args.ompl else "",
                "solved_by_any": int(anyone),
            }  # fmt: skip
            _append(args.out, row)


def _append(path: Path, row: dict) -> None:
    """Append ``row`` to the CSV at ``path``, with a header if the file is new."""
    path.parent.mkdir(parents=True, exist_ok=True)
    new = not path.exists()
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)


if __name__ == "__main__":
    main()
