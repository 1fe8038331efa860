"""Why a model's episodes fail: each outcome, and whether the arm ends it pinned at a joint limit.

    python benchmarks/time_outs.py --model tqc:agents/trained/tqc/tqc-curriculum-0 [--n-links 6] [--episodes 300]

Runs the model (deterministic, as the suite does) on the suite's first ``--episodes``
``random`` scenes of one arm and prints one row per outcome (success; contact; a time-out
that came within 5 cm of the target; a time-out further off): the episodes, the median of
their closest approach to the target, how many end with a servo target at its joint limit
(a command that the limit clips), the mean share of their steps with one there, and how many
of their scenes have no circle. Loading the model unpickles it: load only files you trust.
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import dataclass

import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from baselines.evaluate import Episode, PolicySpec, make_env, markdown_table, model_spec
from baselines.policy import EnvConstants, decode

#: A time-out whose closest approach was within this of the target [m] is a near miss.
NEAR = 0.05
OUTCOMES = ("success", "contact", f"time-out within {100 * NEAR:g} cm", f"time-out beyond {100 * NEAR:g} cm")


@dataclass(frozen=True)
class Outcome:
    """One episode: how it ended and how it spent its steps against the joint limits."""

    kind: str
    closest: float
    ends_at_limit: bool
    steps_at_limit: float
    no_circle: bool


def at_limit(obs: np.ndarray, c: EnvConstants) -> bool:
    """Whether a servo target of the observation sits at its joint limit."""
    servo = decode(obs, c).servo
    return servo is not None and bool(np.any(np.abs(servo) >= c.spec.joint_limit * (1.0 - 1e-9)))


def run(spec: PolicySpec, episodes: list[Episode]) -> list[Outcome]:
    """Roll out ``spec`` on each episode (all of one arm) and classify them."""
    env = make_env(episodes[0].n_links, **dict.fromkeys(spec.observe, True))
    policy, c = spec.build(env), EnvConstants.from_env(env)
    outcomes = []
    for episode in episodes:
        obs, info = env.reset(seed=episode.seed, options={"scenario": episode.scenario})
        no_circle = decode(obs, c).obstacles.shape[0] == 0
        closest, pinned, steps, done = np.inf, 0, 0, False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            done, steps = terminated or truncated, steps + 1
            closest = min(closest, float(info["distance"]))
            pinned += at_limit(obs, c)
        contact = info["contacts"] > 0
        if info["is_success"] and not contact:
            kind = OUTCOMES[0]
        else:
            kind = OUTCOMES[1] if contact else OUTCOMES[2] if closest <= NEAR else OUTCOMES[3]
        outcomes.append(Outcome(kind, closest, at_limit(obs, c), pinned / steps, no_circle))
    env.close()
    return outcomes


def table(outcomes: list[Outcome]) -> list[dict[str, object]]:
    """One row per outcome class that occurred."""
    rows: list[dict[str, object]] = []
    for kind in OUTCOMES:
        group = [o for o in outcomes if o.kind == kind]
        if group:
            rows.append(
                {
                    "outcome": kind,
                    "episodes": len(group),
                    "closest approach, median [cm]": round(100 * statistics.median(o.closest for o in group), 1),
                    "end at a joint limit": sum(o.ends_at_limit for o in group),
                    "steps at a joint limit": round(statistics.fmean(o.steps_at_limit for o in group), 2),
                    "no circle": sum(o.no_circle for o in group),
                }
            )
    return rows


def main() -> None:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True, help="an SB3 model as ALGO:PATH (a zip or an rl-zoo3 run folder)")
    parser.add_argument("--n-links", type=int, default=6, help="the arm (6 or 12 for the suite's random scenes)")
    parser.add_argument("--episodes", type=int, default=300, help="random scenes, seeds 0 to N-1")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    try:
        spec = model_spec(args.model, args.n_links)
    except ValueError as exc:
        parser.error(str(exc))
    outcomes = run(spec, [Episode("random", seed, args.n_links) for seed in range(args.episodes)])
    print(f"{spec.label}, {args.n_links} links, {args.episodes} random scenes of the suite")
    print(markdown_table(table(outcomes)))


if __name__ == "__main__":
    main()
