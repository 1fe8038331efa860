"""One benchmark suite, every policy scored on the same episodes.

    python -m baselines.evaluate --policies elm dls-avoid fabrik ompl random
    python -m baselines.evaluate --suite small --model ppo:logs/ppo/HRMAvoid-v0_1/best_model.zip

Writes ``evaluation.md``, ``evaluation.csv`` and ``evaluation.json`` (one row per policy,
arm and scenario) and ``episodes.csv`` (one row per episode) into ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from hrm_gym.env import unwrap

__all__ = ["Episode", "ARMS", "suite", "evaluate_policy_on", "summarise", "main", "make_policy"]

#: Environment keyword arguments of the two arms of the suite, both of reach 0.6 m.
ARMS: dict[int, dict[str, Any]] = {
    6: {"n_links": 6, "link_length": 0.1, "link_width": 0.02},
    12: {"n_links": 12, "link_length": 0.05, "link_width": 0.012},
}
FIXED_SCENES = ("paper-single", "paper-multi", "narrow", "circle-track")
SUITES = {"default": (300, 100), "small": (20, 10), "tiny": (3, 1)}


@dataclass(frozen=True)
class Episode:
    """One episode of the suite: a scenario, a seed and an arm."""

    scenario: str
    seed: int
    n_links: int


def suite(name: str = "default") -> list[Episode]:
    """The fixed list of episodes: ``random`` seeds and every fixed scene, for n = 6 and n = 12."""
    if name not in SUITES:
        raise ValueError(f"suite must be one of {sorted(SUITES)}, got {name!r}")
    short, long = SUITES[name]
    episodes = [Episode("random", s, 6) for s in range(short)]
    episodes += [Episode(scene, 0, 6) for scene in FIXED_SCENES]
    episodes += [Episode("random", s, 12) for s in range(long)]
    episodes += [Episode(scene, 0, 12) for scene in FIXED_SCENES]
    return episodes


@dataclass
class EpisodeResult:
    """What one episode measured."""

    policy: str
    scenario: str
    seed: int
    n_links: int
    success: bool
    collision: bool
    steps: int
    steps_to_goal: float
    ee_path_length: float
    joint_path_length: float
    tracking_error: float  #: RMS distance to a moving target once first reached [m]
    decision_ms: float
    planning_ms: float


def make_env(episode: Episode, goal: bool = False, **kwargs: Any) -> gym.Env:
    """The environment of an episode's arm and scenario."""
    env_id = "HRMAvoidGoal-v0" if goal else "HRMAvoid-v0"
    return gym.make(env_id, scenario=episode.scenario, **ARMS[episode.n_links], **kwargs)


def run_episode(policy: Any, env: gym.Env, episode: Episode, name: str) -> EpisodeResult:
    """Roll out one episode with ``policy.predict`` and measure it."""
    obs, info = env.reset(seed=episode.seed)
    base = unwrap(env)
    q_prev, ee_prev = base.joint_angles.copy(), base.end_effector.copy()
    ee_len = q_len = 0.0
    errors: list[float] = []
    decisions: list[float] = []
    collision, steps, reached = False, 0, math.nan
    start = np.array([True])
    plans_before = len(getattr(policy, "planning_times", []))
    done = False
    while not done:
        t0 = time.perf_counter()
        action, _ = policy.predict(obs, state=None, episode_start=start, deterministic=True)
        decisions.append(time.perf_counter() - t0)
        start = np.array([False])
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        done = terminated or truncated
        collision |= bool(info["collision"])
        errors.append(float(info["distance"]))
        if info["is_success"] and math.isnan(reached):
            reached = steps
        ee_len += float(np.linalg.norm(base.end_effector - ee_prev))
        q_len += float(np.linalg.norm(base.joint_angles - q_prev))
        q_prev, ee_prev = base.joint_angles.copy(), base.end_effector.copy()
    plans = getattr(policy, "planning_times", [])[plans_before:]
    tracking = episode.scenario == "circle-track"
    return EpisodeResult(
        policy=name,
        scenario=episode.scenario,
        seed=episode.seed,
        n_links=episode.n_links,
        success=bool(info["is_success"]) and not collision,
        collision=collision,
        steps=steps,
        steps_to_goal=reached,
        ee_path_length=ee_len,
        joint_path_length=q_len,
        tracking_error=_tracking_rms(errors, reached) if tracking else math.nan,
        decision_ms=1e3 * statistics.median(decisions),
        planning_ms=1e3 * statistics.median(plans) if plans else math.nan,
    )


def _tracking_rms(errors: list[float], reached: float) -> float:
    """RMS distance to the moving target from the step the end effector first reached it."""
    if math.isnan(reached):
        return math.nan
    return float(np.sqrt(np.mean(np.square(errors[int(reached) - 1 :]))))


class SB3Policy:
    """A trained SB3 model as a policy of the suite (``predict`` passes straight through)."""

    def __init__(self, path: str, algo: str) -> None:
        import stable_baselines3 as sb3
        import torch

        torch.set_num_threads(1)  # small MLPs on the CPU: one thread is fastest

        classes = {name.lower(): getattr(sb3, name) for name in ("PPO", "SAC", "TD3", "A2C", "DDPG", "DQN")}
        try:
            import sb3_contrib

            classes.update(
                {
                    name.lower(): getattr(sb3_contrib, name)
                    for name in ("TQC", "TRPO", "CrossQ")
                    if hasattr(sb3_contrib, name)
                }
            )
        except ImportError:
            pass
        if algo.lower() not in classes:
            raise ValueError(f"algo must be one of {sorted(classes)}, got {algo!r}")
        self.model = classes[algo.lower()].load(path, device="cpu")
        self.goal = type(self.model.observation_space).__name__ == "Dict"

    def fits(self, env: gym.Env) -> bool:
        """Whether the model was trained on observations of this env's shape (its arm)."""
        return self.model.observation_space == env.observation_space

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


def make_policy(name: str, env: gym.Env) -> Any:
    """A policy of the suite by name: ``elm``, ``dls-avoid``, ``fabrik``, ``ompl[-PLANNER]``, ``random``."""
    from baselines.expert import ELMExpert
    from baselines.peers import POLICIES, OMPLPolicy

    if name == "elm":
        return ELMExpert(env)
    if name.startswith("ompl"):
        planner = name.split("-", 1)[1] if "-" in name else "RRTConnect"
        known = {"rrtconnect": "RRTConnect", "rrtstar": "RRTstar", "rrt": "RRT", "prm": "PRM", "kpiece1": "KPIECE1"}
        return OMPLPolicy(env, planner=known.get(planner.lower(), planner))
    if name in POLICIES:
        return POLICIES[name](env)
    raise ValueError(
        f"policy must be one of ['elm', 'dls-avoid', 'fabrik', 'ompl', 'ompl-<planner>', 'random'], got {name!r}"
    )


def evaluate_policy_on(
    name: str,
    episodes: Iterable[Episode],
    factory: Callable[[gym.Env], Any] | None = None,
    goal: bool = False,
    progress: Callable[[int], None] | None = None,
) -> list[EpisodeResult]:
    """Run one policy on every episode; one policy object per arm, fresh memory per episode."""
    results = []
    policies: dict[int, Any] = {}
    for episode in episodes:
        env = make_env(episode, goal=goal)
        if episode.n_links not in policies:
            policies[episode.n_links] = factory(env) if factory else make_policy(name, env)
        policy = policies[episode.n_links]
        if hasattr(policy, "slots"):
            policy.slots = []
        results.append(run_episode(policy, env, episode, name))
        env.close()
        if progress:
            progress(1)
    return results


def _mean(values: list[float]) -> float:
    vals = [v for v in values if not math.isnan(v)]
    return float(np.mean(vals)) if vals else math.nan


def _median(values: list[float]) -> float:
    vals = [v for v in values if not math.isnan(v)]
    return float(np.median(vals)) if vals else math.nan


def summarise(results: list[EpisodeResult]) -> list[dict[str, Any]]:
    """One row per policy, arm and scenario: rates, means over successes, median times."""
    groups: dict[tuple[str, int, str], list[EpisodeResult]] = {}
    for r in results:
        groups.setdefault((r.policy, r.n_links, r.scenario), []).append(r)
    rows = []
    for (policy, n, scenario), rs in groups.items():
        ok = [r for r in rs if r.success]
        rows.append(
            {
                "policy": policy,
                "n_links": n,
                "scenario": scenario,
                "episodes": len(rs),
                "success_rate": float(np.mean([r.success for r in rs])),
                "collision_rate": float(np.mean([r.collision for r in rs])),
                "steps_to_goal": _mean([r.steps_to_goal for r in ok]),
                "ee_path_length_m": _mean([r.ee_path_length for r in ok]),
                "joint_path_length_rad": _mean([r.joint_path_length for r in ok]),
                "tracking_rms_m": _mean([r.tracking_error for r in rs]),
                "decision_ms": _median([r.decision_ms for r in rs]),
                "planning_ms": _median([r.planning_ms for r in rs]),
            }
        )
    return rows


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        return f"{value:.3f}" if abs(value) < 100 else f"{value:.0f}"
    return str(value)


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The summary rows as a Markdown table."""
    if not rows:
        return ""
    keys = list(rows[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_fmt(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_outputs(results: list[EpisodeResult], out: Path) -> list[dict[str, Any]]:
    """Write the Markdown, CSV and JSON summaries and the per-episode CSV; return the summary."""
    out.mkdir(parents=True, exist_ok=True)
    rows = summarise(results)
    (out / "evaluation.md").write_text(markdown_table(rows))
    with open(out / "evaluation.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "evaluation.json").write_text(json.dumps(rows, indent=2, allow_nan=True))
    with open(out / "episodes.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(asdict(results[0])))
        writer.writeheader()
        writer.writerows(asdict(r) for r in results)
    return rows


def _constant(policy: Any) -> Callable[[gym.Env], Any]:
    """A policy factory that ignores the env and returns ``policy`` (an already loaded model)."""

    def factory(env: gym.Env) -> Any:
        del env
        return policy

    return factory


def _progress_bar(total: int) -> Any:
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a core dependency
        return None
    return tqdm(total=total, unit="episode", dynamic_ncols=True)


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    """Command line: score the chosen policies on the suite and write the three outputs."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--policies", nargs="*", default=["elm", "dls-avoid", "fabrik", "ompl", "random"], help="policy names"
    )
    parser.add_argument("--model", action="append", default=[], help="an SB3 model as ALGO:PATH.zip (repeatable)")
    parser.add_argument("--suite", default="default", choices=sorted(SUITES), help="episode list")
    parser.add_argument("--n-links", type=int, nargs="*", default=[6, 12], choices=sorted(ARMS), help="arms")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    args = parser.parse_args(argv)
    episodes = [e for e in suite(args.suite) if e.n_links in args.n_links]
    jobs: list[tuple[str, Callable[[gym.Env], Any] | None, bool, list[Episode]]] = []
    for name in args.policies:
        if name.startswith("ompl"):
            try:
                import ompl  # noqa: F401
            except ImportError:
                print(f'skipping {name}: the ompl package is not installed (pip install "hrm-gym[ompl]")')
                continue
        jobs.append((name, None, False, episodes))
    for spec in args.model:
        algo, _, path = spec.partition(":")
        if not path:
            raise SystemExit(f"--model takes ALGO:PATH.zip, got {spec!r}")
        model = SB3Policy(path, algo)
        arms = [n for n in args.n_links if model.fits(make_env(Episode("random", 0, n), goal=model.goal))]
        if not arms:
            raise SystemExit(f"{spec}: its observation space fits none of the arms {args.n_links}")
        mine = [e for e in episodes if e.n_links in arms]
        jobs.append((f"{algo}:{Path(path).parent.name}/{Path(path).stem}", _constant(model), model.goal, mine))
    bar = _progress_bar(sum(len(job[3]) for job in jobs))
    results: list[EpisodeResult] = []
    for name, factory, goal, eps in jobs:
        results += evaluate_policy_on(name, eps, factory, goal, progress=bar.update if bar else None)
    if bar:
        bar.close()
    rows = write_outputs(results, args.out)
    print(markdown_table(rows))
    print(f"wrote {args.out / 'evaluation.md'}, .csv, .json and episodes.csv")
    return rows


if __name__ == "__main__":
    main()
