"""One benchmark suite, every policy scored on the same episodes.

    python -m baselines.evaluate --policies elm dls-avoid fabrik ompl random
    python -m baselines.evaluate --suite small --model ppo:logs/ppo/HRMAvoid-v0_1
    python -m baselines.evaluate --suite default --ray            # a local Ray on every core
    python -m baselines.evaluate --suite default --ray auto       # the running Ray cluster
    python -m baselines.evaluate --suite default --resume         # skip what episodes.csv holds
    python -m baselines.evaluate --suite default --policies elm --out docs/results --rescore   # elm's rows anew
    python -m baselines.evaluate --suite hard --policies elm ompl fabrik random   # 6, 12, 30, 40, 64 links
    python -m baselines.evaluate --suite small --policies fabrik --model ppo:RUN --shield   # each also shielded
    python -m baselines.evaluate --suite small --policies fabrik --shield --shield-margin 0.008   # as fabrik+shield@8mm

Writes ``episodes.csv`` (one row per episode, appended as episodes finish) and
``evaluation.md``, ``evaluation.csv``, ``evaluation.json`` (one row per policy, arm and
scenario) into ``--out``. Everything the run needs is checked before the first episode.
Loading an SB3 model (``--model``) unpickles it, which can run code: load only files you trust.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
import zipfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from baselines.distributed import check_ray_address
from baselines.results import (
    EpisodeLog,
    EpisodeResult,
    check_out_folder,
    failure_counts,
    markdown_table,
    paired_steps,
    read_episodes,
    summarise,
    write_summary,
)
from hrm_gym.env import unwrap
from hrm_gym.scenarios import HARD_FAMILIES
from hrm_gym.spec import ArmSpec

__all__ = [
    "Episode",
    "ARMS",
    "HARD_ARMS",
    "failure_reason",
    "POLICY_NAMES",
    "PolicySpec",
    "EpisodeResult",
    "suite",
    "run_episodes",
    "evaluate_policy_on",
    "summarise",
    "markdown_table",
    "main",
    "make_policy",
    "model_spec",
]

#: Environment keyword arguments of the two arms of the suite, both of reach 0.6 m.
ARMS: dict[int, dict[str, Any]] = {
    6: {"n_links": 6, "link_length": 0.1, "link_width": 0.02},
    12: {"n_links": 12, "link_length": 0.05, "link_width": 0.012},
    30: {"n_links": 30, "link_length": 0.02, "link_width": 0.006},
    40: {"n_links": 40, "link_length": 0.015, "link_width": 0.0045},
    64: {"n_links": 64, "link_length": 0.009375, "link_width": 0.003},
}
FIXED_SCENES = ("paper-single", "paper-multi", "narrow", "circle-track")
#: Suites of ``random`` and fixed scenes (6 and 12 links): ``random`` seeds per arm.
SUITES = {"default": (300, 100), "small": (20, 10), "tiny": (3, 1)}
#: Suites of the hard families (6, 12, 30, 40 and 64 links): seeds per family and arm.
HARD_SUITES = {"hard": 8, "hard-small": 1}
#: The arms of the hard suite.
HARD_ARMS = (6, 12, 30, 40, 64)
#: Circles the environment of a hard-suite episode observes (dense clutter has up to 12).
HARD_MAX_OBSTACLES = 12
#: The suite's own policies (``ompl-<planner>`` too, for the planners in :data:`OMPL_PLANNERS`).
POLICY_NAMES = ("elm", "dls-avoid", "fabrik", "ompl", "random")
OMPL_PLANNERS = {"rrtconnect": "RRTConnect", "rrtstar": "RRTstar", "rrt": "RRT", "prm": "PRM", "kpiece1": "KPIECE1"}
#: What the label of a shielded policy ends with.
SHIELD_SUFFIX = "+shield"
#: Env flags that add optional observation blocks; a model is scored with the ones it was trained on.
OBSERVATION_FLAGS = ("observe_links", "observe_approach", "observe_command", "observe_clearance")
SB3_ALGOS = ("a2c", "ddpg", "dqn", "ppo", "sac", "td3", "tqc", "trpo", "crossq")


@dataclass(frozen=True)
class Episode:
    """One episode of the suite: a scenario, a seed and an arm."""

    scenario: str
    seed: int
    n_links: int


def suite_names() -> list[str]:
    """Every suite's name."""
    return sorted([*SUITES, *HARD_SUITES])


def suite(name: str = "default") -> list[Episode]:
    """The fixed list of episodes.

    ``default``, ``small``, ``tiny``: ``random`` seeds and every fixed scene, for n = 6
    and 12. ``hard``, ``hard-small``: seeds of every hard family
    (:data:`hrm_gym.scenarios.HARD_FAMILIES`) for every arm of :data:`HARD_ARMS`; every such
    scene carries a witness motion that certifies it solvable within the episode.
    """
    if name in HARD_SUITES:
        return [
            Episode(family, seed, n) for n in HARD_ARMS for family in HARD_FAMILIES for seed in range(HARD_SUITES[name])
        ]
    if name not in SUITES:
        raise ValueError(f"suite must be one of {suite_names()}, got {name!r}")
    short, long = SUITES[name]
    episodes = [Episode("random", s, 6) for s in range(short)]
    episodes += [Episode(scene, 0, 6) for scene in FIXED_SCENES]
    episodes += [Episode("random", s, 12) for s in range(long)]
    episodes += [Episode(scene, 0, 12) for scene in FIXED_SCENES]
    return episodes


def env_kwargs_for(scenarios: Iterable[str]) -> dict[str, Any]:
    """Environment keyword arguments episodes of these scenarios need: more circles for the hard families."""
    return {"max_obstacles": HARD_MAX_OBSTACLES} if set(scenarios) & set(HARD_FAMILIES) else {}


def make_env(n_links: int, goal: bool = False, **kwargs: Any) -> gym.Env:
    """The environment of one of the suite's arms; each episode picks its scenario at reset."""
    env_id = "HRMAvoidGoal-v0" if goal else "HRMAvoid-v0"
    if goal:
        kwargs.setdefault("terminate_on_success", True)  # scored by episode, like the flat env
    return gym.make(env_id, **ARMS[n_links], **kwargs)


# ------------------------------------------------------------------ policies
#: The algorithms of sb3-contrib that a model may name.
_CONTRIB = ("tqc", "trpo", "crossq")


def _sb3_classes() -> dict[str, Any]:
    """SB3's algorithm classes by lower-case name, with sb3-contrib's where it is installed."""
    import stable_baselines3 as sb3

    classes = {name.lower(): getattr(sb3, name) for name in ("PPO", "SAC", "TD3", "A2C", "DDPG", "DQN")}
    try:
        import sb3_contrib

        classes.update(
            {n.lower(): getattr(sb3_contrib, n) for n in ("TQC", "TRPO", "CrossQ") if hasattr(sb3_contrib, n)}
        )
    except ImportError:
        pass
    return classes


#: Algorithms whose zips the saved data cannot tell apart.
_SAME_ALGORITHM = {"td3": ("td3", "ddpg")}


def saved_algorithm(zip_path: Path) -> str | None:
    """The algorithm that saved an SB3 zip, read from its ``data`` (no unpickling); ``None`` if unknown.

    The policy's module names the off-policy ones (``sac``, ``td3`` or ``ddpg``, ``tqc``,
    ``dqn``, ``crossq``); the on-policy ones share a policy and are told by their settings:
    TRPO's conjugate-gradient steps, PPO's clip range and epochs, else A2C.
    """
    try:
        with zipfile.ZipFile(zip_path) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None  # not ours to judge here: loading it says what is wrong
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    for algo in ("tqc", "crossq", "sac", "td3", "dqn"):
        if f".{algo}." in module:
            return algo
    if module.endswith("common.policies"):
        if "cg_max_steps" in data:
            return "trpo"
        return "ppo" if "clip_range" in data and "n_epochs" in data else "a2c"
    return None


def find_model(path: Path) -> tuple[Path, Path | None]:
    """The model zip and ``vecnormalize.pkl`` (or ``None``) of a zip or an rl-zoo3 run folder.

    In a run folder (``logs/<algo>/<env>_<N>/``) the model is ``best_model.zip``, else
    ``<env>.zip``, else the newest zip; the statistics are ``<env>/vecnormalize.pkl``, else
    ``vecnormalize.pkl`` beside the zip, else the one ``vecnormalize.pkl`` of a subfolder (the
    zoo's config folder of a run folder that was renamed). Several in subfolders are a
    ``ValueError``: which one normalised the model cannot be told.
    """
    if path.is_file():
        beside = path.parent / "vecnormalize.pkl"
        return path, beside if beside.is_file() else None
    zips = sorted(path.glob("*.zip"), key=lambda p: p.stat().st_mtime)
    if not zips:
        raise ValueError(f"{path} holds no model zip")
    env_id = path.name.rsplit("_", 1)[0]
    named = [path / "best_model.zip", path / f"{env_id}.zip"]
    model = next((p for p in named if p.is_file()), zips[-1])
    stats = [p for p in (path / env_id / "vecnormalize.pkl", path / "vecnormalize.pkl") if p.is_file()]
    if stats:
        return model, stats[0]
    nested = sorted(path.glob("*/vecnormalize.pkl"))
    if len(nested) > 1:
        raise ValueError(f"{path} holds several vecnormalize.pkl ({', '.join(str(p) for p in nested)}): keep one")
    return model, nested[0] if nested else None


class SB3Policy:
    """A trained SB3 model as a policy of the suite, with its observation normalisation if it had one.

    Loading unpickles the zip (and ``vecnormalize.pkl``), which can run code: load only
    files you trust.

    Args:
        path: The model zip, or an rl-zoo3 run folder (see :func:`find_model`).
        algo: Its algorithm (``ppo``, ``sac``, ``tqc``, ...).
    """

    def __init__(self, path: str | Path, algo: str) -> None:
        import pickle

        import torch

        torch.set_num_threads(1)  # small MLPs on the CPU: one thread is fastest
        classes = _sb3_classes()
        if algo.lower() in _CONTRIB and algo.lower() not in classes:
            raise ValueError(f"algo {algo!r} needs sb3-contrib: pip install '.[train]' (or pip install sb3-contrib)")
        if algo.lower() not in classes:
            raise ValueError(f"algo must be one of {sorted(classes)}, got {algo!r}")
        model_path, stats = find_model(Path(path))
        # For acting only: no replay buffer (HER's would also need the training env).
        inference: dict[str, Any] = {"buffer_size": 1, "replay_buffer_class": None, "replay_buffer_kwargs": {}}
        self.model = classes[algo.lower()].load(model_path, device="cpu", custom_objects=inference)
        self.goal = type(self.model.observation_space).__name__ == "Dict"
        self.normalizer: Any = None
        if stats is not None:
            with open(stats, "rb") as f:
                self.normalizer = pickle.load(f)
            self.normalizer.training = False

    def fits(self, env: gym.Env) -> bool:
        """Whether the model was trained on observations of this env's shape (its arm)."""
        return bool(self.model.observation_space == env.observation_space)

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        """The model's action for (normalised) ``obs``."""
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


def make_policy(name: str, env: gym.Env) -> Any:
    """A policy of the suite by name: ``elm``, ``dls-avoid``, ``fabrik``, ``ompl[-PLANNER]``, ``random``."""
    from baselines.expert import ELMExpert
    from baselines.peers import POLICIES, OMPLPolicy

    if name == "elm":
        return ELMExpert(env)
    if name == "ompl" or name.startswith("ompl-"):
        planner = name.split("-", 1)[1] if "-" in name else "RRTConnect"
        if planner.lower() not in OMPL_PLANNERS:
            raise ValueError(f"OMPL planner must be one of {sorted(OMPL_PLANNERS)}, got {planner!r}")
        return OMPLPolicy(env, planner=OMPL_PLANNERS[planner.lower()])
    if name in POLICIES:
        return POLICIES[name](env)
    allowed = [*POLICY_NAMES, *(f"ompl-{p}" for p in OMPL_PLANNERS)]
    raise ValueError(f"policy must be one of {allowed}, got {name!r}")


@dataclass(frozen=True)
class PolicySpec:
    """What a worker needs to build a policy: a suite policy's name, or an SB3 model.

    Attributes:
        label: Its name in the tables.
        algo: The SB3 algorithm of a model; empty for the suite's own policies.
        path: The model zip or run folder.
        goal: Whether it acts in ``HRMAvoidGoal-v0``.
        shield: Whether its actions pass through :class:`~baselines.shield.ShieldedPolicy`
            (its label then ends in ``+shield``, or ``+shield@<margin>mm`` with ``shield_margin``).
        shield_margin: The shield's clearance to the circles [m]; ``None`` for its default.
        observe: The optional observation blocks it was trained on, as the env flags
            that add them (for example ``("observe_links",)``); empty for the default.
    """

    label: str
    algo: str = ""
    path: str = ""
    goal: bool = False
    shield: bool = False
    observe: tuple[str, ...] = ()
    shield_margin: float | None = None

    def build(self, env: gym.Env) -> Any:
        """The policy, for ``env``."""
        from baselines.shield import ShieldedPolicy

        base = self.label.partition(SHIELD_SUFFIX)[0] if self.shield else self.label
        policy = SB3Policy(self.path, self.algo) if self.algo else make_policy(base, env)
        return ShieldedPolicy(policy, env, margin=self.shield_margin) if self.shield else policy

    def shielded(self, margin: float | None = None) -> PolicySpec:
        """The same policy behind the safety shield, with its default margin or ``margin`` [m]."""
        suffix = SHIELD_SUFFIX if margin is None else f"{SHIELD_SUFFIX}@{1e3 * margin:g}mm"
        return replace(self, label=self.label + suffix, shield=True, shield_margin=margin)


# ------------------------------------------------------------------ episodes
def run_episode(policy: Any, env: gym.Env, episode: Episode, name: str) -> EpisodeResult:
    """Roll out one episode with ``policy.predict`` and measure it."""
    obs, info = env.reset(seed=episode.seed, options={"scenario": episode.scenario})
    base = unwrap(env)
    q_prev, ee_prev = base.joint_angles.copy(), base.end_effector
    ee_len = q_len = 0.0
    errors: list[float] = []
    decisions: list[float] = []
    collision, steps, reached = False, 0, math.nan
    start = np.array([True])
    plans_before = len(getattr(policy, "planning_times", []))
    shield_before = (getattr(policy, "decisions", 0), getattr(policy, "interventions", 0))
    failures_before = len(getattr(policy, "failures", []))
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
        q_prev, ee_prev = base.joint_angles.copy(), base.end_effector
    plans = getattr(policy, "planning_times", [])[plans_before:]
    tracking = episode.scenario == "circle-track"
    success = bool(info["is_success"]) and not collision
    reasons = getattr(policy, "failures", None)
    shielded = isinstance(getattr(policy, "interventions", None), int)
    changed = getattr(policy, "interventions", 0) - shield_before[1]
    share = changed / max(1, getattr(policy, "decisions", 0) - shield_before[0]) if shielded else math.nan
    return EpisodeResult(
        policy=name,
        scenario=episode.scenario,
        seed=episode.seed,
        n_links=episode.n_links,
        success=success,
        collision=collision,
        steps=steps,
        steps_to_goal=reached,
        ee_path_length=ee_len,
        joint_path_length=q_len,
        tracking_error=_tracking_rms(errors, reached) if tracking else math.nan,
        decision_ms=1e3 * statistics.median(decisions),
        planning_ms=1e3 * statistics.median(plans) if plans else math.nan,
        decision_mean_ms=1e3 * statistics.fmean(decisions),
        failure="" if success else failure_reason(collision, None if reasons is None else reasons[failures_before:]),
        shield_share=share,
        closest_m=min(errors) if errors else math.nan,
    )


def failure_reason(collision: bool, planner_failures: list[str] | None) -> str:
    """Why an episode failed: ``"contact"``, or a time-out and, for a planner, what its plans said.

    ``planner_failures`` is the reason of every plan of the episode that did not reach
    the target (``None`` for a policy that does not plan); with none, the planner found its
    plans but the arm did not finish them within the episode.
    """
    if collision:
        return "contact"
    if planner_failures is None:
        return "time-out"
    if not planner_failures:
        return "time-out: plan found, not finished in time"
    return "time-out: " + "; ".join(dict.fromkeys(planner_failures))


def _failed(episode: Episode, name: str, exc: BaseException) -> EpisodeResult:
    """The record of an episode whose policy raised: failed, with the error text."""
    nan = math.nan
    return EpisodeResult(
        name, episode.scenario, episode.seed, episode.n_links, False, False, 0, nan, nan, nan, nan, nan, nan,
        error=f"{type(exc).__name__}: {exc}", failure="error",
    )  # fmt: skip


def _tracking_rms(errors: list[float], reached: float) -> float:
    """RMS distance to the moving target from the step the end effector first reached it."""
    if math.isnan(reached):
        return math.nan
    return float(np.sqrt(np.mean(np.square(errors[int(reached) - 1 :]))))


def run_episodes(
    name: str,
    factory: Callable[[gym.Env], Any],
    goal: bool,
    episodes: list[Episode],
    observe: tuple[str, ...] = (),
) -> list[EpisodeResult]:
    """One arm's episodes with one env and one policy object, fresh policy memory per episode.

    A policy that raises fails that episode (its ``error`` says why) and the rest go on.
    ``observe`` names env flags of :data:`OBSERVATION_FLAGS` to turn on (the optional
    blocks a model was trained on).
    """
    if not episodes:
        return []
    if len({e.n_links for e in episodes}) != 1:
        raise ValueError("episodes must all be of one arm")
    kwargs = env_kwargs_for(e.scenario for e in episodes)
    kwargs.update(dict.fromkeys(observe, True))
    env = make_env(episodes[0].n_links, goal=goal, **kwargs)
    policy = factory(env)
    results = []
    for episode in episodes:
        if hasattr(policy, "slots"):
            policy.slots = []
        if hasattr(policy, "reseed"):
            policy.reseed(episode.seed)
        try:
            results.append(run_episode(policy, env, episode, name))
        except Exception as exc:  # noqa: BLE001 - any policy failure is recorded, not fatal
            results.append(_failed(episode, name, exc))
    env.close()
    return results


def run_chunk(spec: PolicySpec, episodes: list[Episode]) -> list[EpisodeResult]:
    """:func:`run_episodes` for a :class:`PolicySpec` (what a Ray task runs)."""
    return run_episodes(spec.label, spec.build, spec.goal, episodes, spec.observe)


def evaluate_policy_on(
    name: str,
    episodes: Iterable[Episode],
    factory: Callable[[gym.Env], Any] | None = None,
    goal: bool = False,
    progress: Callable[[int], None] | None = None,
) -> list[EpisodeResult]:
    """Run one policy (a suite name, or ``factory``) on every episode, one policy object per arm."""
    make = factory or (lambda env: make_policy(name, env))
    eps = list(episodes)
    results: list[EpisodeResult] = []
    for n in dict.fromkeys(e.n_links for e in eps):
        arm = run_episodes(name, make, goal, [e for e in eps if e.n_links == n])
        results += arm
        if progress:
            progress(len(arm))
    return results


def chunks(plan: list[tuple[PolicySpec, Episode]], size: int) -> Iterator[tuple[PolicySpec, list[Episode]]]:
    """The plan cut into runs of at most ``size`` episodes of one policy and one arm."""
    group: list[Episode] = []
    current: tuple[PolicySpec, int] | None = None
    for spec, episode in plan:
        key = (spec, episode.n_links)
        if group and (key != current or len(group) >= size):
            assert current is not None
            yield current[0], group
            group = []
        current = key
        group.append(episode)
    if group and current is not None:
        yield current[0], group


# ----------------------------------------------------------------- the CLI
class UsageError(ValueError):
    """A command line the run cannot start with."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hrm-evaluate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--policies", nargs="*", default=list(POLICY_NAMES), help="policy names")
    parser.add_argument(
        "--model", action="append", default=[], help="an SB3 model as ALGO:PATH (a zip or an rl-zoo3 run folder)"
    )
    parser.add_argument("--suite", default="default", choices=suite_names(), help="episode list")
    parser.add_argument(
        "--n-links",
        type=int,
        nargs="*",
        default=None,
        choices=sorted(ARMS),
        help="arms (default: every arm of the suite)",
    )
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--resume", action="store_true", help="skip the episodes already in OUT/episodes.csv")
    parser.add_argument(
        "--rescore", action="store_true",
        help="score this run's episodes again in place of their rows in OUT/episodes.csv, keeping the rows of "
        "other policies there; the summary is written from all of them",
    )  # fmt: skip
    parser.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="run on Ray: no address for a local Ray on every core, 'auto' for the running cluster",
    )
    parser.add_argument(
        "--allow-public-ray",
        action="store_true",
        help="join a --ray address that is not loopback, private or link-local (see SECURITY.md)",
    )
    parser.add_argument("--ray-cpus", type=int, default=None, help="CPUs of the local Ray (default: all)")
    parser.add_argument("--chunk-size", type=int, default=10, help="episodes per Ray task")
    parser.add_argument(
        "--shield", action="store_true",
        help="score every policy and model also behind the safety shield (baselines.shield), as NAME+shield",
    )  # fmt: skip
    parser.add_argument(
        "--shield-margin", type=float, default=None, metavar="M",
        help="the shield's clearance to the circles [m] (default: 1%% of the reach; never below a quarter "
        "link width), as NAME+shield@<M>mm",
    )  # fmt: skip
    return parser


def _check_policies(names: list[str]) -> list[PolicySpec]:
    if len(set(names)) != len(names):
        raise UsageError(f"--policies names a policy twice: {names}")
    specs = []
    for name in names:
        if name not in POLICY_NAMES and not (name.startswith("ompl-") and name[5:].lower() in OMPL_PLANNERS):
            allowed = [*POLICY_NAMES, *(f"ompl-{p}" for p in OMPL_PLANNERS)]
            raise UsageError(f"--policies: unknown policy {name!r}; known: {allowed}")
        if name.startswith("ompl"):
            try:
                import ompl  # noqa: F401
            except ImportError:
                print(f'skipping {name}: the ompl package is not installed (pip install "hrm-gym[ompl]")')
                continue
        specs.append(PolicySpec(name))
    return specs


def _check_model(text: str, arms: list[int], env_kwargs: dict[str, Any]) -> tuple[PolicySpec, list[int]]:
    algo, sep, path = text.partition(":")
    if not sep or not path:
        raise UsageError(f"--model takes ALGO:PATH, got {text!r}")
    if algo.lower() not in SB3_ALGOS:
        raise UsageError(f"--model {text}: algorithm must be one of {list(SB3_ALGOS)}, got {algo!r}")
    if not Path(path).exists():
        raise UsageError(f"--model {text}: {path} does not exist")
    try:
        saved = saved_algorithm(find_model(Path(path))[0])
    except ValueError as exc:
        raise UsageError(f"--model {text}: {exc}") from exc
    if saved is not None and algo.lower() not in _SAME_ALGORITHM.get(saved, (saved,)):
        raise UsageError(f"--model {text}: the model was saved by {saved.upper()}, not {algo.upper()}")
    try:
        model = SB3Policy(path, algo)
    except Exception as exc:  # noqa: BLE001 - whatever loading raised, the user needs one line
        raise UsageError(f"--model {text}: cannot load it as {algo.upper()}: {type(exc).__name__}: {exc}") from exc
    for observe in _observation_choices(model.goal):
        kwargs = {**env_kwargs, **dict.fromkeys(observe, True)}
        fits = [n for n in arms if model.fits(make_env(n, goal=model.goal, **kwargs))]
        if fits:
            break
    else:
        raise UsageError(
            f"--model {text}: its observation space fits none of the arms {arms}, with any of the optional "
            f"observation blocks {list(OBSERVATION_FLAGS)}"
        )
    p = Path(path)
    label = f"{algo}:{p.name}" if p.is_dir() else f"{algo}:{p.parent.name}/{p.stem}"
    return PolicySpec(label, algo.lower(), str(p), model.goal, observe=observe), fits


def model_spec(text: str, n_links: int) -> PolicySpec:
    """The suite's policy for an SB3 model given as ``ALGO:PATH``, checked to fit the arm of ``n_links``.

    Loading unpickles the model, which can run code: load only files you trust.

    Raises:
        ValueError: The text, the path or the model does not fit (the message says which).
    """
    if n_links not in ARMS:
        raise ValueError(f"n_links must be one of {sorted(ARMS)}, got {n_links!r}")
    spec, _ = _check_model(text, [n_links], {})
    return spec


def _observation_choices(goal: bool) -> list[tuple[str, ...]]:
    """Every set of :data:`OBSERVATION_FLAGS` an env can have, the default (none) first."""
    flags = [f for f in OBSERVATION_FLAGS if not (goal and f == "observe_approach")]
    return [tuple(f for i, f in enumerate(flags) if mask >> i & 1) for mask in range(2 ** len(flags))]


def _check_out(out: Path) -> None:
    try:
        check_out_folder(out)
    except ValueError as exc:
        raise UsageError(str(exc)) from exc


def _check_run_flags(args: argparse.Namespace) -> None:
    """The flags of how the run is done: chunks, Ray and the shield's margin."""
    if args.chunk_size < 1:
        raise UsageError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    if args.ray_cpus is not None and args.ray_cpus < 1:
        raise UsageError(f"--ray-cpus must be >= 1, got {args.ray_cpus}")
    if args.ray not in (None, "local"):
        try:
            check_ray_address(args.ray, args.allow_public_ray)
        except ValueError as exc:
            raise UsageError(f"--ray: {exc}") from exc
    if args.shield_margin is not None:
        if not args.shield:
            raise UsageError("--shield-margin needs --shield")
        from baselines.shield import margin_bounds

        for n in args.n_links:
            low, high = margin_bounds(ArmSpec(**ARMS[n]))
            if not (math.isfinite(args.shield_margin) and low <= args.shield_margin <= high):
                raise UsageError(
                    f"--shield-margin must be a clearance in [{low:g}, {high:g}] m for the {n}-link arm "
                    f"(a quarter link width to a tenth of the reach), got {args.shield_margin:g}"
                )


def plan_run(args: argparse.Namespace) -> list[tuple[PolicySpec, Episode]]:
    """Check everything the run needs and list its (policy, episode) pairs in the tables' order."""
    if not args.policies and not args.model:
        raise UsageError("--policies is empty and no --model is given: nothing to score")
    arms = sorted({e.n_links for e in suite(args.suite)})
    if args.n_links is None:
        args.n_links = arms
    if not args.n_links:
        raise UsageError(f"--n-links is empty: give one or more of {arms}")
    if len(set(args.n_links)) != len(args.n_links):
        raise UsageError(f"--n-links names an arm twice: {args.n_links}")
    if not set(args.n_links) <= set(arms):
        raise UsageError(f"--n-links: suite {args.suite!r} has the arms {arms}, got {args.n_links}")
    _check_run_flags(args)
    _check_out(args.out)
    episodes = [e for e in suite(args.suite) if e.n_links in args.n_links]
    plan = [(spec, e) for spec in _check_policies(args.policies) for e in episodes]
    labels = {spec.label for spec, _ in plan}
    for text in args.model:
        spec, fits = _check_model(text, args.n_links, env_kwargs_for(e.scenario for e in episodes))
        if spec.label in labels:
            raise UsageError(f"--model {text}: a second policy named {spec.label!r}")
        labels.add(spec.label)
        plan += [(spec, e) for e in episodes if e.n_links in fits]
    if args.shield:
        by_spec: dict[PolicySpec, list[Episode]] = {}
        for spec, e in plan:
            by_spec.setdefault(spec, []).append(e)
        twins = ((spec, spec.shielded(args.shield_margin), eps) for spec, eps in by_spec.items())
        plan = [(s, e) for spec, shielded, eps in twins for s in (spec, shielded) for e in eps]
    return plan


def _progress_bar(total: int) -> Any:
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a core dependency
        return None
    return tqdm(total=total, unit="episode", dynamic_ncols=True)


def _canonical(
    results: list[EpisodeResult],
    plan: list[tuple[PolicySpec, Episode]],
    first: Sequence[tuple[str, str, int, int]] = (),
) -> list[EpisodeResult]:
    """The results in the order of the keys ``first`` (a rescored file's rows), then of the plan, then the rest."""
    rank = {key: i for i, key in enumerate(first)}
    for spec, e in plan:
        rank.setdefault((spec.label, e.scenario, e.seed, e.n_links), len(rank))
    return sorted(results, key=lambda r: rank.get(r.key, len(rank)))


def _rescored(log_path: Path) -> list[EpisodeResult]:
    """The rows ``--rescore`` starts from: every row of ``episodes.csv``; refused where there is none."""
    rows = read_episodes(log_path)
    if not rows:
        raise UsageError(f"--rescore: {log_path} holds no episodes to score again (run without --rescore)")
    return rows


def _resumed(log_path: Path, plan: list[tuple[PolicySpec, Episode]]) -> set[tuple[str, str, int, int]]:
    """The keys of the episodes ``--resume`` finds done; refused if the file holds another run's rows."""
    keys = {(s.label, e.scenario, e.seed, e.n_links) for s, e in plan}
    done = {r.key for r in read_episodes(log_path)}
    foreign = sorted(done - keys)
    if foreign:
        policy, scenario, seed, n_links = foreign[0]
        raise UsageError(
            f"--resume: {log_path} holds {len(foreign)} episodes that are not in this run "
            f"(e.g. {policy} on {scenario} seed {seed}, {n_links} links): another suite, policy set or arm; "
            "give another --out or start afresh without --resume"
        )
    return done


def _join_ray(args: argparse.Namespace) -> Any:
    """Start or join Ray before any file is written, so that an unreachable cluster costs nothing.

    Returns the ``ray`` module when this call started it (the caller shuts it down), else ``None``.
    """
    if args.ray is None:
        return None
    from baselines.distributed import init_ray, probe_ray_address

    address = None if args.ray == "local" else args.ray
    if address is not None:
        try:
            probe_ray_address(address)
        except ValueError as exc:
            raise UsageError(f"--ray: {exc}") from exc
    try:
        ray, started = init_ray(address, args.ray_cpus)
    except (ConnectionError, RuntimeError) as exc:
        raise UsageError(f"--ray {args.ray}: Ray could not start or join the cluster: {exc}") from exc
    return ray if started else None


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    """Command line: check the run, score the policies (here or on Ray), write the outputs."""
    parser = _parser()
    args = parser.parse_args(argv)
    log_path = args.out / "episodes.csv"
    try:
        if args.resume and args.rescore:
            raise UsageError("--resume and --rescore exclude each other: --resume skips the rows --rescore replaces")
        plan = plan_run(args)
        done = _resumed(log_path, plan) if args.resume else set()
        before = _rescored(log_path) if args.rescore else []
        ray = _join_ray(args)
    except (UsageError, ValueError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from exc
    todo = [(s, e) for s, e in plan if (s.label, e.scenario, e.seed, e.n_links) not in done]
    args.out.mkdir(parents=True, exist_ok=True)
    log = EpisodeLog(log_path, resume=args.resume or args.rescore)
    if args.rescore:
        planned = {(s.label, e.scenario, e.seed, e.n_links) for s, e in plan}
        log.keep([r for r in before if r.key not in planned])
    bar = _progress_bar(len(todo))

    def sink(results: list[EpisodeResult]) -> None:
        log.append(results)
        if bar:
            bar.update(len(results))

    work = list(chunks(todo, args.chunk_size))
    try:
        if args.ray is None:
            for spec, eps in work:
                sink(run_chunk(spec, eps))
        else:
            from baselines.distributed import run_on_ray

            run_on_ray(work, sink, address=None if args.ray == "local" else args.ray, num_cpus=args.ray_cpus)
    finally:
        if bar:
            bar.close()
        if ray is not None:
            ray.shutdown()
    results = _canonical(read_episodes(log_path), plan, [r.key for r in before])
    log.rewrite(results)
    rows = summarise(results)
    failures = failure_counts(results)
    paired = paired_steps(results, results[0].policy) if results else []
    write_summary(rows, args.out, failures, paired)
    print(markdown_table(rows))
    if failures:
        print("Why episodes failed:\n" + markdown_table(failures))
    print(f"wrote {args.out / 'evaluation.md'}, .csv, .json and episodes.csv")
    return rows


def cli() -> int:
    """Console-script entry point: :func:`main` on ``sys.argv``, exit status 0 once it has finished."""
    main()
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
