"""Whether the default physics of arms of other sizes and loads follows the ELM expert.

    python benchmarks/follow.py [--seeds 6]

For each arm (the default one, the 3 m arm of 30 links of 0.1 m, the suite's 30-link arm
of 2 cm links; each in the horizontal plane and under ``gravity=9.81``) the expert runs the
``random`` scenes of seeds ``0 .. seeds - 1`` with the env's defaults (torques, gains and
masses scaled by the arm, see ``hrm_gym.physics.PhysicsConfig.for_arm``). Prints successes,
episodes with contact and the wall time per arm.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from baselines.expert import ELMExpert

#: (name, env keyword arguments) of the arms.
ARMS = (
    ("6 x 0.1 m", {"n_links": 6, "link_length": 0.1, "link_width": 0.02}),
    ("30 x 0.1 m", {"n_links": 30, "link_length": 0.1, "link_width": 0.02}),
    ("30 x 0.02 m", {"n_links": 30, "link_length": 0.02, "link_width": 0.006}),
)


def run(kwargs: dict, gravity: float, seeds: int) -> tuple[int, int]:
    """Successes and episodes with contact of the expert on ``seeds`` random scenes."""
    env = gym.make("HRMAvoid-v0", gravity=gravity, **kwargs)
    expert = ELMExpert(env)
    success = contact = 0
    for seed in range(seeds):
        obs, _ = env.reset(seed=seed)
        start, done, touched = True, False, False
        info: dict = {}
        while not done:
            action, _ = expert.predict(obs, episode_start=np.array([start]))
            obs, _, terminated, truncated, info = env.step(action)
            start, done = False, terminated or truncated
            touched |= bool(info["collision"])
        success += bool(info["is_success"]) and not touched
        contact += touched
    env.close()
    return success, contact


def main() -> None:
    """Print one row per arm and gravity."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=6)
    args = parser.parse_args()
    print("| arm | gravity | success | contact | s |")
    print("|---|---|---|---|---|")
    for name, kwargs in ARMS:
        for gravity in (0.0, 9.81):
            t0 = time.perf_counter()
            ok, touched = run(kwargs, gravity, args.seeds)
            seconds = time.perf_counter() - t0
            print(f"| {name} | {gravity:g} | {ok}/{args.seeds} | {touched}/{args.seeds} | {seconds:.0f} |", flush=True)


if __name__ == "__main__":
    main()
