"""The paper's experiments, reproduced in the pymunk environment, as PNG figures and a GIF.

Fig. 9 (workspace) lives in :mod:`baselines.workspace`; here: Fig. 13 (circular
trajectory, desired vs measured), Fig. 14 (one obstacle, arm snapshots), Figs. 15-16
(several obstacles, the line-arc-line path outside the inflated circles) and an
animation of one ``paper-multi`` episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from baselines._plotting import pyplot
from baselines.expert import ELMExpert
from baselines.planner import ELMPlanner
from baselines.policy import PlanFollowingPolicy
from hrm_gym import paths
from hrm_gym.env import unwrap
from hrm_gym.geometry import clearance
from hrm_gym.kinematics import chain_points
from hrm_gym.type_aliases import Joints, Obstacles, Points

__all__ = ["Rollout", "rollout", "fig13_circle", "fig14_single", "fig15_multi", "animation"]


@dataclass
class Rollout:
    """An episode recorded step by step."""

    q: Joints  #: joint angles ``(T + 1, n)``
    ee: Points  #: end effector ``(T + 1, 2)``
    targets: Points  #: the target at each step ``(T + 1, 2)``
    obstacles: Obstacles
    collision: bool
    success: bool
    frames: list[np.ndarray]


class FixedPlan(PlanFollowingPolicy):
    """Follows one given joint trajectory (a plan made outside the episode)."""

    def __init__(self, env: Any, rows: Joints) -> None:
        super().__init__(env)
        self.rows = rows

    def plan(self, q: Joints, target: Points, obstacles: Obstacles) -> tuple[Joints, bool]:
        return self.rows, True


def rollout(env: gym.Env, policy: Any, seed: int = 0, frames: bool = False) -> Rollout:
    """Run one episode of ``policy`` in ``env`` and record it."""
    obs, _ = env.reset(seed=seed)
    base = unwrap(env)
    qs, ees, tgts = [base.joint_angles.copy()], [base.end_effector], [base.target.copy()]
    images: list[np.ndarray] = []
    if frames:
        images.append(np.asarray(env.render()))
    collision, done, start = False, False, np.array([True])
    info: dict[str, Any] = {}
    while not done:
        action, _ = policy.predict(obs, episode_start=start)
        start = np.array([False])
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc
        collision |= info["collision"]
        qs.append(base.joint_angles.copy())
        ees.append(base.end_effector)
        tgts.append(base.target.copy())
        if frames:
            images.append(np.asarray(env.render()))
    return Rollout(
        np.array(qs), np.array(ees), np.array(tgts), base.obstacles.copy(), collision, bool(info["is_success"]), images
    )


def _draw_scene(ax: Any, obstacles: Obstacles, inflate: float) -> None:
    plt = pyplot()
    for x, y, r in obstacles:
        ax.add_patch(plt.Circle((x, y), r, color="0.55", zorder=1))
        ax.add_patch(plt.Circle((x, y), r + inflate, fill=False, ls="--", color="tab:red", lw=1, zorder=1))
    ax.plot(0, 0, "ks", ms=6, zorder=3)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _snapshots(ax: Any, q: Joints, spec: Any, count: int = 8) -> None:
    idx = np.unique(np.linspace(0, len(q) - 1, count).round().astype(int))
    cmap = pyplot().get_cmap("viridis")
    for j, i in enumerate(idx):
        pts = chain_points(q[i], spec.link_length)
        ax.plot(pts[:, 0], pts[:, 1], "-o", color=cmap(j / max(len(idx) - 1, 1)), lw=2, ms=3, alpha=0.8, zorder=2)


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    pyplot().close(fig)
    return path


def fig13_circle(out: Path, n_links: int = 6) -> tuple[Path, float]:
    """Fig. 13: the end effector on a circle under position control; returns the RMS error [m].

    The error is measured from the step the end effector first reaches the moving target.
    """
    kwargs: dict[str, Any] = {6: {}, 12: {"n_links": 12, "link_length": 0.05, "link_width": 0.012}}[n_links]
    env = gym.make("HRMAvoid-v0", scenario="circle-track", **kwargs)
    run = rollout(env, ELMExpert(env))
    err = np.linalg.norm(run.ee - run.targets, axis=1)
    first = int(np.argmax(err <= unwrap(env).success_threshold))
    rms = float(np.sqrt(np.mean(err[first:] ** 2)))
    plt = pyplot()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 5))
    ax.plot(run.targets[:, 0], run.targets[:, 1], "k--", lw=1.5, label="desired")
    ax.plot(run.ee[:, 0], run.ee[:, 1], "tab:blue", lw=1.2, label="measured (pymunk)")
    _snapshots(ax, run.q[first:], unwrap(env).spec_arm, count=6)
    _draw_scene(ax, run.obstacles, 0.0)
    ax.legend(loc="lower left")
    ax.set_title(f"Circular trajectory, {n_links} links, position control")
    t = np.arange(len(err)) * unwrap(env).physics.control_period
    ax2.plot(t, 1e3 * err, "tab:blue")
    ax2.axvline(t[first], color="0.5", ls=":", label="first reached")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("tracking error [mm]")
    ax2.set_title(f"RMS error after reaching: {1e3 * rms:.1f} mm")
    ax2.legend()
    env.close()
    return _save(fig, out / "fig13_circle_track.png"), rms


def fig14_single(out: Path) -> tuple[Path, float, bool]:
    """Fig. 14: one obstacle, the expert's avoiding motion; returns (path, min clearance, success)."""
    env = gym.make("HRMAvoid-v0", scenario="paper-single")
    run = rollout(env, ELMExpert(env))
    spec = unwrap(env).spec_arm
    min_clr = float(clearance(run.q, spec, run.obstacles).min())
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 6))
    _draw_scene(ax, run.obstacles, 0.5 * spec.link_width + 0.02)
    _snapshots(ax, run.q, spec)
    ax.plot(run.ee[:, 0], run.ee[:, 1], "tab:red", lw=1.5, label="end effector")
    ax.plot(*run.targets[-1], "r*", ms=14, label="target")
    ax.legend(loc="lower left")
    ax.set_title(f"One obstacle: min clearance {1e3 * min_clr:.1f} mm, success={run.success}")
    env.close()
    return _save(fig, out / "fig14_single_obstacle.png"), min_clr, run.success and not run.collision


def fig15_multi(out: Path) -> tuple[Path, float, bool]:
    """Figs. 15-16: the line-arc-line path among several obstacles, planned and run in pymunk."""
    env = gym.make("HRMAvoid-v0", scenario="paper-multi")
    env.reset(seed=0)
    base = unwrap(env)
    spec, scene = base.spec_arm, base.scene
    assert scene is not None and scene.waypoints is not None
    planner = ELMPlanner(spec, scene.obstacles, margin=0.02, max_joint_step=base.max_delta)
    points = paths.resample(scene.waypoints, planner.waypoint_spacing)
    plan = planner.plan_path(points, q_start=scene.q0)
    run = rollout(env, FixedPlan(env, plan.q if plan.ok else scene.q0[None]))
    min_clr = float(clearance(run.q, spec, run.obstacles).min())
    plt = pyplot()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 6))
    inflate = 0.04 * spec.reach / 0.6  # as the scene's line-arc-line path is built
    _draw_scene(ax, run.obstacles, inflate)
    ax.plot(scene.waypoints[:, 0], scene.waypoints[:, 1], "k--", lw=1.2, label="planned line-arc-line")
    ax.plot(run.ee[:, 0], run.ee[:, 1], "tab:red", lw=1.5, label="end effector (pymunk)")
    ax.legend(loc="lower left")
    ax.set_title("End-effector path outside the inflated circles")
    _draw_scene(ax2, run.obstacles, inflate)
    _snapshots(ax2, run.q, spec, count=10)
    ax2.set_title(f"Arm snapshots: min clearance {1e3 * min_clr:.1f} mm, plan ok={plan.ok}")
    env.close()
    return _save(fig, out / "fig15_16_multi_obstacle.png"), min_clr, plan.ok and not run.collision


def animation(out: Path, every: int = 2) -> Path:
    """A GIF of the expert in one ``paper-multi`` episode, from ``rgb_array`` frames."""
    import imageio.v2 as imageio

    env = gym.make("HRMAvoid-v0", scenario="paper-multi", render_mode="rgb_array")
    run = rollout(env, ELMExpert(env), frames=True)
    env.close()
    path = out / "paper_multi.gif"
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(path, list(run.frames[::every]), duration=every * unwrap(env).physics.control_period, loop=0)
    return path
