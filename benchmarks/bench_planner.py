"""Planner benchmark: prints medians and ratios, all measured in one run.

    python benchmarks/bench_planner.py [--quick] [--out docs/results/speed]

ELM solve latency and batch throughput for n = 6, 12, 30; damped least squares on the
same targets and the ratio; ``configure`` with 0, 3 and 5 circles (with and without the
chord broad phase); ``plan_to`` on random 5-circle scenes at 6, 30 and 64 links, with OMPL
RRTConnect on the same queries; and ``plan_to`` on the hard
families at 6, 12, 30, 40 and 64 links (the suite's arms), with OMPL RRTConnect (1 s budget,
the OMPL peer's own query) on the same queries in the same run, and the ratio. Each set of
queries is planned once untimed by both planners before it is timed, so that the times are of
planning, not of compiled kernels loading. ``--out`` also
writes them as ``planner.csv`` and ``planner-hard.csv`` there (``python -m baselines.report``
makes the documentation's planner tables of them).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from baselines import elm
from baselines.peers import dls_ik
from baselines.planner import ELMPlanner
from baselines.results import write_csv_tables
from hrm_gym import ArmSpec
from hrm_gym.scenarios import make_scene


def arm(n: int) -> ArmSpec:
    """An arm of reach 0.6 m with ``n`` links."""
    return ArmSpec(n_links=n, link_length=0.6 / n, link_width=min(0.02, 0.3 / n))


def per_call_us(fn: Callable[[], object], repeat: int) -> float:
    """Mean time of ``repeat`` back-to-back calls [us]."""
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t0) / repeat * 1e6


def reachable_targets(spec: ArmSpec, count: int, seed: int = 0) -> np.ndarray:
    """End effectors of ELM solutions (k = 2, beta = 0.2), so that every target is reachable."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.3, 0.95, 20 * count) * spec.reach
    a = rng.uniform(-1.2, 1.2, 20 * count)
    pts = np.column_stack((r * np.cos(a), r * np.sin(a)))
    _, ok = elm.solve_batch(pts, spec, 2, 0.2)
    return pts[ok][:count]


Row = dict[str, Any]


def bench_solve(n: int, quick: bool) -> Row:
    """Scalar and batched ELM against DLS on the same targets."""
    spec = arm(n)
    targets = reachable_targets(spec, 50 if quick else 200)
    t_elm = [per_call_us(partial(elm.solve, t, spec, 2, 0.2), 20) for t in targets]
    t_dls = [per_call_us(partial(dls_ik, t, spec), 3) for t in targets[:50]]
    dls_ok = np.mean([dls_ik(t, spec).ok for t in targets[:50]])
    batch = np.resize(targets, (100_000, 2))
    reps = 3 if quick else 7
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        elm.solve_batch(batch, spec, 2, 0.2)
        times.append(time.perf_counter() - t0)
    rate = batch.shape[0] / statistics.median(times)
    m_elm, m_dls = statistics.median(t_elm), statistics.median(t_dls)
    print(
        f"n={n:2d}  elm.solve {m_elm:7.1f} us   solve_batch {rate / 1e6:5.2f} M solves/s   "
        f"dls_ik {m_dls:8.1f} us (converged {dls_ok:.0%})   dls/elm {m_dls / m_elm:6.1f}x"
    )
    return {"measure": "solve", "n_links": n, "elm_us": round(m_elm, 1), "batch_m_per_s": round(rate / 1e6, 2),
            "dls_us": round(m_dls, 1), "dls_converged": round(float(dls_ok), 2)}  # fmt: skip


def bench_configure(n_circles: int, quick: bool) -> Row:
    """``configure`` on random scenes' targets, exact test only and with the broad phase."""
    spec = arm(6)
    res = {}
    for broad in (False, True):
        times = []
        for seed in range(20 if quick else 60):
            scene = make_scene("random", spec, np.random.default_rng(seed), n_obstacles=n_circles)
            planner = ELMPlanner(spec, scene.obstacles, broad_phase=broad)
            times.append(per_call_us(partial(planner.configure, scene.target), 10))
        res[broad] = statistics.median(times)
    print(
        f"configure, {n_circles} circles: {res[False] / 1e3:6.3f} ms exact test   "
        f"{res[True] / 1e3:6.3f} ms with chord broad phase   (broad/exact {res[True] / res[False]:.2f}x)"
    )
    return {"measure": "configure", "circles": n_circles, "exact_ms": round(res[False] / 1e3, 3),
            "broad_ms": round(res[True] / 1e3, 3)}  # fmt: skip


def _timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    """``fn()`` and its wall time [ms]."""
    t0 = time.perf_counter()
    out = fn()
    return out, (time.perf_counter() - t0) * 1e3


def bench_plan_to(n: int, quick: bool) -> Row:
    """``plan_to`` from each random 5-circle scene's start to its target, and OMPL on the same queries.

    Every query is planned once untimed by both first (:func:`_warm_up`), then timed.
    """
    from baselines.evaluate import ARMS, make_env

    spec = ArmSpec(ARMS[n]["n_links"], ARMS[n]["link_length"], link_width=ARMS[n]["link_width"])
    ompl = _ompl(make_env(n))
    seeds = range(30 if quick else 100)
    scenes = [make_scene("random", spec, np.random.default_rng(seed), n_obstacles=5) for seed in seeds]
    elm_query = partial(ELMPlanner, spec)
    _warm_up(scenes, elm_query, ompl)
    times, ok, t_ompl = [], [], []
    for scene in scenes:
        plan, elapsed = _timed(partial(elm_query(scene.obstacles).plan_to, scene.q0, scene.target))
        times.append(elapsed)
        ok.append(plan.ok)
        if ompl is not None:
            t_ompl.append(_timed(partial(ompl.plan, scene.q0, scene.target, scene.obstacles))[1])
    median = statistics.median(times)
    m_ompl = statistics.median(t_ompl) if ompl is not None else math.nan
    print(
        f"plan_to, 5 circles, {n} links: median {median:6.1f} ms, worst {max(times):6.1f} ms "
        f"({max(times) / median:.1f} x the median); solved {np.mean(ok):.0%} of {len(ok)}; "
        f"OMPL median {m_ompl:.1f} ms ({m_ompl / median:.1f} x)"
    )
    return {"measure": "plan_to", "n_links": n, "median_ms": round(median, 2), "worst_ms": round(max(times), 2),
            "solved": round(float(np.mean(ok)), 3), "scenes": len(ok), "ompl_median_ms": round(m_ompl, 1)}  # fmt: skip


def _warm_up(scenes: list[Any], planner: Callable[[np.ndarray], ELMPlanner], ompl: Any) -> None:
    """Plan every query once with ELM and OMPL, untimed.

    Compiled kernels load on their first call, and the code paths of a planner differ from query
    to query, so one warm-up query would leave some of them cold.
    """
    for scene in scenes:
        planner(scene.obstacles).plan_to(scene.q0, scene.target)
        if ompl is not None:
            ompl.plan(scene.q0, scene.target, scene.obstacles)


def _ompl(env: Any) -> Any:
    """The OMPL peer on ``env``, or ``None`` (with a note) where OMPL is not installed."""
    from baselines.peers import OMPLPolicy

    try:
        return OMPLPolicy(env)
    except ImportError:
        print("(OMPL is not installed: its columns stay empty)")
        return None


def bench_hard(quick: bool) -> list[Row]:
    """``plan_to`` against OMPL RRTConnect on the hard families, per arm: medians, worst and success."""
    from baselines.evaluate import ARMS, env_kwargs_for, make_env
    from hrm_gym.scenarios import HARD_FAMILIES, hard_scene

    seeds = range(100, 102 if quick else 105)
    rows: list[Row] = []
    print("| arm | family | ELM median ms | ELM worst / median | ELM solved | OMPL median ms | OMPL solved |", end="")
    print(" OMPL / ELM |")
    print("|---|---|---|---|---|---|---|---|")
    for n in ARMS:
        a = ARMS[n]
        spec = ArmSpec(a["n_links"], a["link_length"], link_width=a["link_width"])
        env = make_env(n, **env_kwargs_for(HARD_FAMILIES))
        ompl = _ompl(env)
        elm_query = partial(ELMPlanner, spec, margin=0.02, max_joint_step=0.05)
        scenes = {f: [hard_scene(spec, np.random.default_rng(seed), f) for seed in seeds] for f in HARD_FAMILIES}
        _warm_up([scene for family in scenes.values() for scene in family], elm_query, ompl)
        for family in HARD_FAMILIES:
            t_elm, ok_elm, t_ompl, ok_ompl = [], [], [], []
            for scene in scenes[family]:
                plan, elapsed = _timed(partial(elm_query(scene.obstacles).plan_to, scene.q0, scene.target))
                ok_elm.append(plan.ok)
                t_elm.append(elapsed)
                if ompl is not None:
                    (_, found), elapsed = _timed(partial(ompl.plan, scene.q0, scene.target, scene.obstacles))
                    ok_ompl.append(found)
                    t_ompl.append(elapsed)
            m_elm = statistics.median(t_elm)
            m_ompl = statistics.median(t_ompl) if t_ompl else math.nan
            print(
                f"| {n} | {family} | {m_elm:.1f} | {max(t_elm) / m_elm:.1f} | {sum(ok_elm)}/{len(ok_elm)} | "
                f"{m_ompl:.1f} | {sum(ok_ompl)}/{len(ok_ompl)} | {m_ompl / m_elm:.2f} |",
                flush=True,
            )
            rows.append(
                {"n_links": n, "family": family, "elm_median_ms": round(m_elm, 1),
                 "elm_worst_over_median": round(max(t_elm) / m_elm, 1), "elm_solved": sum(ok_elm),
                 "ompl_median_ms": round(m_ompl, 1), "ompl_solved": sum(ok_ompl), "queries": len(ok_elm)}
            )  # fmt: skip
        env.close()
    return rows


def main() -> None:
    """Run every benchmark and print one line each."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer samples, for a smoke run")
    parser.add_argument("--out", type=Path, help="folder to write planner.csv and planner-hard.csv to")
    args = parser.parse_args()
    measures = [bench_solve(n, args.quick) for n in (6, 12, 30)]
    measures += [bench_configure(k, args.quick) for k in (0, 3, 5)]
    measures += [bench_plan_to(n, args.quick) for n in (6, 30, 64)]
    hard = bench_hard(args.quick)
    if args.out is not None:
        keys = list(dict.fromkeys(k for row in measures for k in row))
        write_csv_tables(args.out, {"planner": [{k: row.get(k, "") for k in keys} for row in measures]})
        write_csv_tables(args.out, {"planner-hard": hard})


if __name__ == "__main__":
    main()
