"""What the environment costs inside training: SB3 throughput on HRMAvoid-v0 against a trivial env.

    python benchmarks/bench_train.py [--ppo-steps 20000] [--sac-steps 2000] [--her-steps 3000] [--repeats 3]
                                     [--default-nets] [--out DIR]

The trivial env has the same observation and action spaces and does no work (a constant
observation, zero reward, episodes of the same length), so the ratio of the two rates is
the share of training time that is not the environment. Both run as the shipped training
does: the ``HRMAvoid-v0`` entries of ``agents/hyperparams/ppo.yml`` and ``sac.yml`` (PPO
with 8 ``DummyVecEnv`` envs and ``VecNormalize``, SAC with one, ``Monitor`` on each, the
same networks), ``torch.set_num_threads(1)``; PPO also on the native vector env (the 8 arms
stepped as one ``HRMAvoidVectorEnv`` through ``agents.vecenv.ArmsVecEnv``), with its physics on
one thread and on two (``num_threads=2``: the second core runs half the arms' physics). ``--default-nets``
uses SB3's default networks instead (64 x 64 for PPO). The envs take turns, ``--repeats``
times, and the medians are printed: on a shared machine one run of each is not enough.
``--out`` also writes them as ``train.csv`` there.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import yaml
from stable_baselines3 import HerReplayBuffer

import hrm_gym  # noqa: F401  (registers the environments)
from baselines.results import write_csv_tables
from hrm_gym import MAX_EPISODE_STEPS


class Trivial(gym.Env):
    """The spaces of an env, no dynamics."""

    def __init__(self, like: gym.Env) -> None:
        self.observation_space, self.action_space = like.observation_space, like.action_space
        self._obs: np.ndarray = np.zeros(like.observation_space.shape or (), dtype=np.float32)
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode."""
        super().reset(seed=seed)
        self._t = 0
        return self._obs.copy(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One step of nothing."""
        self._t += 1
        return self._obs.copy(), 0.0, False, self._t >= MAX_EPISODE_STEPS, {"is_success": False, "contacts": 0}


#: Keys of a zoo entry that are not arguments of the algorithm.
_ZOO_ONLY = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "monitor_kwargs", "callback")
_HYPERPARAMS = Path(__file__).resolve().parents[1] / "agents" / "hyperparams"


def shipped(algo: str, default_nets: bool = False, env_id: str = "HRMAvoid-v0") -> dict[str, Any]:
    """The ``env_id`` entry of the shipped ``agents/hyperparams/<algo>.yml``, as plain values.

    String values the zoo evaluates (``policy_kwargs``, ``monitor_kwargs``, the replay
    buffer's class and arguments) are evaluated here the same way: our own shipped file.
    """
    entry = dict(yaml.safe_load((_HYPERPARAMS / f"{algo}.yml").read_text())[env_id])
    for key in ("policy_kwargs", "monitor_kwargs", "replay_buffer_class", "replay_buffer_kwargs"):
        if isinstance(entry.get(key), str):
            entry[key] = eval(entry[key], {"dict": dict, "HerReplayBuffer": HerReplayBuffer})
    if default_nets:
        entry.pop("policy_kwargs", None)
    return entry


def rate(algo: str, make: Any, steps: int, default_nets: bool = False) -> float:
    """Env steps per second of ``algo`` learning for ``steps`` steps on envs from ``make``, as shipped.

    ``make="native"`` steps the arms as one native vector env (:class:`agents.vecenv.ArmsVecEnv`
    under ``VecMonitor``) instead of single envs in a ``DummyVecEnv``; ``"native-2"`` the same
    with its physics on two threads.
    """
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.callbacks import ContactRateCallback
    from agents.vecenv import ArmsVecEnv

    entry = shipped(algo, default_nets)
    n_envs = int(entry.get("n_envs", 1))
    venv: Any
    if make in ("native", "native-2"):
        keywords = entry["monitor_kwargs"].get("info_keywords", ())
        threads = 2 if make == "native-2" else 1
        venv = VecMonitor(ArmsVecEnv("HRMAvoid-v0", n_envs, seed=0, num_threads=threads), info_keywords=keywords)
    else:
        venv = make_vec_env(make, n_envs=n_envs, seed=0, monitor_kwargs=entry["monitor_kwargs"])
    if entry.get("normalize"):
        venv = VecNormalize(venv)
    kwargs = {k: v for k, v in entry.items() if k not in _ZOO_ONLY}
    model = {"ppo": PPO, "sac": SAC}[algo](entry["policy"], venv, seed=0, device="cpu", **kwargs)
    t0 = time.perf_counter()
    model.learn(steps, callback=ContactRateCallback())
    return steps / (time.perf_counter() - t0)


def her_rate(buffer: str, steps: int) -> float:
    """Env steps per second of the shipped TQC, on ``HRMAvoid-v0`` (``buffer="none"``) or with HER on the goal env.

    ``buffer="lean"`` is the shipped goal entry (``agents.her.LeanHerReplayBuffer``),
    ``"sb3"`` the same with SB3's own ``HerReplayBuffer``, which deep-copies whole infos.
    """
    from sb3_contrib import TQC
    from stable_baselines3.common.env_util import make_vec_env

    env_id = "HRMAvoid-v0" if buffer == "none" else "HRMAvoidGoal-v0"
    entry = shipped("tqc", env_id=env_id)
    if buffer == "sb3":
        entry["replay_buffer_class"] = HerReplayBuffer
    venv = make_vec_env(env_id, n_envs=1, seed=0, monitor_kwargs=entry["monitor_kwargs"])
    kwargs = {k: v for k, v in entry.items() if k not in _ZOO_ONLY}
    model = TQC(entry["policy"], venv, seed=0, device="cpu", **kwargs)
    t0 = time.perf_counter()
    model.learn(steps)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    """Print the median rates and their ratios: PPO and SAC against the trivial env, TQC with HER against without."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ppo-steps", type=int, default=20_000)
    parser.add_argument("--sac-steps", type=int, default=2_000)
    parser.add_argument(
        "--her-steps", type=int, default=3_000, help="TQC steps with and without HER (1,000 to start); 0 skips them"
    )
    parser.add_argument("--repeats", type=int, default=3, help="turns of each env; medians are printed")
    parser.add_argument("--default-nets", action="store_true", help="SB3's default networks, not the shipped ones")
    parser.add_argument("--out", type=Path, help="folder to write train.csv to")
    args = parser.parse_args()
    if args.repeats < 1 or args.ppo_steps < 1 or args.sac_steps < 1 or args.her_steps < 0:
        parser.error("--repeats, --ppo-steps and --sac-steps must be >= 1 and --her-steps >= 0")
    torch.set_num_threads(1)
    like = gym.make("HRMAvoid-v0")
    rows: list[dict[str, Any]] = []
    print("| algorithm | HRMAvoid-v0 [steps/s] | trivial env, same spaces [steps/s] | ratio |")
    print("|---|---|---|---|")
    for algo, steps in (("ppo", args.ppo_steps), ("sac", args.sac_steps)):
        real: list[float] = []
        trivial: list[float] = []
        native: list[float] = []
        threaded: list[float] = []
        for _ in range(args.repeats):
            real.append(rate(algo, lambda: gym.make("HRMAvoid-v0"), steps, args.default_nets))
            trivial.append(rate(algo, lambda: Trivial(like), steps, args.default_nets))
            if algo == "ppo":
                native.append(rate(algo, "native", steps, args.default_nets))
                threaded.append(rate(algo, "native-2", steps, args.default_nets))
        t = statistics.median(trivial)
        labels = (algo, f"{algo}, native vector env", f"{algo}, native vector env, 2 threads")
        for label, values in zip(labels, (real, native, threaded)):
            if values:
                r = statistics.median(values)
                rows.append({"algorithm": label, "env": round(r), "trivial": round(t), "ratio": round(r / t, 2)})
                print(f"| {label} | {r:,.0f} | {t:,.0f} | {r / t:.2f} |", flush=True)
    tables: dict[str, list[dict[str, Any]]] = {"train": rows}
    if args.her_steps:
        tables["her"] = her_table(args.her_steps, args.repeats)
    if args.out is not None:
        write_csv_tables(args.out, tables)


def her_table(steps: int, repeats: int) -> list[dict[str, Any]]:
    """Print and return the median rates of TQC with each replay buffer and their ratios to TQC without HER."""
    her: dict[str, list[float]] = {"none": [], "sb3": [], "lean": []}
    for _ in range(repeats):
        for buffer, values in her.items():
            values.append(her_rate(buffer, steps))
    base = statistics.median(her["none"])
    names = {"none": "TQC, HRMAvoid-v0", "sb3": "TQC + SB3's HerReplayBuffer", "lean": "TQC + LeanHerReplayBuffer"}
    her_rows = []
    for buffer, values in her.items():
        r = statistics.median(values)
        her_rows.append({"algorithm": names[buffer], "steps_per_s": round(r, 1), "ratio": round(r / base, 2)})
        print(f"| {names[buffer]} | {r:,.1f} steps/s | of TQC without HER {r / base:.2f} |", flush=True)
    return her_rows


if __name__ == "__main__":
    main()
