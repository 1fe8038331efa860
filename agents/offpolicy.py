"""Off-policy RL from the expert: TQC or SAC with the expert's transitions in its replay buffer.

    python -m agents.offpolicy [--algo tqc|sac] [--episodes 200] [--steps 150000]
                               [--max-minutes 40] [--out agents/trained/tqc-demos]

1. ``--episodes`` expert episodes on ``random`` scenes (the seeds of :mod:`agents.imitate`'s
   demonstrations), every transition (observation, action, reward, next observation, end)
   added to the replay buffer of a fresh TQC (or SAC) model before it acts.
2. Training as the shipped ``tqc.yml`` / ``sac.yml`` sets it for ``HRMAvoid-v0``, with 4
   gradient steps per 8 env steps, the expert's transitions sampled with the agent's own
   until the buffer overwrites them; ``evaluations.npz`` records success every
   ``--eval-freq`` steps on validation scenes, the best evaluated model (by mean return) is
   the result, and the run stops at ``--max-minutes`` of wall clock.

The result is a TQC (or SAC) zip with ``report.json`` (success and contact on the evaluation
seeds, expert episodes and transitions used) and ``command.txt``; ``python -m
baselines.evaluate --model tqc:OUT/OUT_NAME.zip`` scores it. Loading a zip unpickles it,
which can run code: load only files you trust.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.imitate import EVAL_SEED, TRAIN_SEED, VALIDATION_SEED, evaluate, expert_steps, make_env
from baselines.evaluate import ARMS
from baselines.results import check_out_folder
from hrm_gym import checks

__all__ = ["add_expert_transitions", "make_agent", "main"]

ALGOS = ("tqc", "sac")


def make_agent(algo: str, env: Any, seed: int) -> Any:
    """A fresh TQC or SAC model with the shipped hyperparameters for ``HRMAvoid-v0`` (4 gradient steps per 8)."""
    import torch

    torch.set_num_threads(1)
    kwargs: dict[str, Any] = {
        "learning_rate": 1e-3, "buffer_size": 300_000, "batch_size": 256, "learning_starts": 1000,
        "gamma": 0.99, "tau": 0.02, "train_freq": 8, "gradient_steps": 4, "seed": seed, "device": "cpu",
        "verbose": 0,
    }  # fmt: skip
    if algo == "tqc":
        from sb3_contrib import TQC

        return TQC("MlpPolicy", env, policy_kwargs={"net_arch": [256, 256], "n_critics": 2}, **kwargs)
    if algo == "sac":
        from stable_baselines3 import SAC

        return SAC("MlpPolicy", env, policy_kwargs={"net_arch": [256, 256]}, **kwargs)
    raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")


def add_expert_transitions(model: Any, env: gym.Env, episodes: int, seed: int = TRAIN_SEED) -> int:
    """Add every transition of ``episodes`` expert episodes to ``model``'s replay buffer; return how many."""
    count = 0
    for obs, action, reward, next_obs, terminated, truncated, info in expert_steps(env, episodes, seed):
        action = np.clip(action, -1.0, 1.0)
        # SB3 bootstraps through a time limit: the buffer tells the two ends apart by this key.
        info = {**info, "TimeLimit.truncated": truncated and not terminated}
        done = np.array([terminated or truncated])
        model.replay_buffer.add(obs[None], next_obs[None], action[None], np.array([reward]), done, [info])
        count += 1
    return count


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Expert transitions, then off-policy training; save the agent and its report."""
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback
    from stable_baselines3.common.env_util import make_vec_env

    from agents.callbacks import StopAfterMinutes

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=ALGOS, default="tqc")
    parser.add_argument("--episodes", type=int, default=200, help="expert episodes in the replay buffer (0: none)")
    parser.add_argument("--steps", type=int, default=150_000, help="env steps of training")
    parser.add_argument("--eval-freq", type=int, default=10_000, help="env steps between evaluations")
    parser.add_argument("--eval-episodes", type=int, default=100, help="evaluation seeds of the final report")
    parser.add_argument("--max-minutes", type=float, default=40.0, help="wall-clock bound of the training")
    parser.add_argument("--n-links", type=int, default=6, choices=sorted(ARMS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("agents/trained/tqc-demos"))
    args = parser.parse_args(argv)
    if args.episodes < 0 or args.steps < 1 or args.eval_freq < 1 or args.eval_episodes < 1:
        parser.error("--episodes must be >= 0, --steps, --eval-freq and --eval-episodes >= 1")
    try:
        checks.number("--max-minutes", args.max_minutes, 0.0, low_open=True)
        check_out_folder(args.out)
    except ValueError as exc:
        parser.error(str(exc))
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    kwargs = {**ARMS[args.n_links]}
    monitor = {"info_keywords": ("is_success", "contacts")}
    train_env = make_vec_env("HRMAvoid-v0", n_envs=1, seed=TRAIN_SEED, env_kwargs=kwargs, monitor_kwargs=monitor)
    eval_env = make_vec_env("HRMAvoid-v0", n_envs=1, seed=VALIDATION_SEED, env_kwargs=kwargs)
    model = make_agent(args.algo, train_env, args.seed)
    env = make_env(args.n_links)
    transitions = add_expert_transitions(model, env, args.episodes)
    for stale in ("best_model.zip", "evaluations.npz"):
        (args.out / stale).unlink(missing_ok=True)
    evaluations = EvalCallback(
        eval_env, eval_freq=args.eval_freq, n_eval_episodes=50, log_path=str(args.out),
        best_model_save_path=str(args.out), verbose=0,
    )  # fmt: skip
    model.learn(args.steps, callback=CallbackList([evaluations, StopAfterMinutes(args.max_minutes)]))
    trained_steps = model.num_timesteps
    best = args.out / "best_model.zip"
    if best.is_file():  # written by this run's evaluations
        model = type(model).load(best, device="cpu")
        best.unlink()
    result = evaluate(model, env, args.eval_episodes, seed=EVAL_SEED)
    model.save(args.out / f"{args.out.name}.zip")
    report = {
        "algo": args.algo,
        "args": {k: str(v) for k, v in vars(args).items()},
        "stages": [
            {
                "stage": f"{args.algo}-{model.num_timesteps}",
                "demonstrations": args.episodes,
                "dagger_episodes": 0,
                "labels": transitions,
                "success": result["success"],
                "contact": result["contact"],
                "trained_steps": trained_steps,
                "seconds": time.perf_counter() - t0,
            }  # fmt: skip
        ],
    }
    (args.out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    command = "python -m agents.offpolicy " + " ".join(sys.argv[1:] if argv is None else argv)
    (args.out / "command.txt").write_text(f"{command}\nwall time {time.perf_counter() - t0:.0f} s\n")
    print(json.dumps(report["stages"][0], indent=2))
    train_env.close()
    eval_env.close()
    return report


def cli() -> int:
    """Console-script entry point: :func:`main` on ``sys.argv``, exit status 0 once it has finished."""
    main()
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
