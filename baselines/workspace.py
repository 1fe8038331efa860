"""The Monte Carlo workspace of the arm (paper eqs. 4-5, Fig. 9)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hrm_gym.kinematics import chain_points, sample_joints
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import Points

__all__ = ["sample_workspace", "plot_workspace"]


def sample_workspace(spec: ArmSpec, n_samples: int = 50_000, seed: int | None = 0) -> Points:
    """End-effector positions of configurations drawn uniformly within the joint limits.

    The paper draws 500 values per joint and combines them; every combination of six
    joints (500^6) is out of reach, so this draws ``n_samples`` whole configurations,
    which samples the same distribution.

    Args:
        spec: The arm.
        n_samples: Number of configurations, >= 1.
        seed: Seed of the random generator.

    Returns:
        ``(n_samples, 2)`` end-effector positions [m].
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 1:
        raise ValueError(f"n_samples must be an int >= 1, got {n_samples!r}")
    rng = np.random.default_rng(seed)
    q = sample_joints(spec, n_samples, rng)
    return chain_points(q, spec.link_length)[:, -1, :]


def plot_workspace(points: Points, spec: ArmSpec, path: str | Path) -> Path:
    """Scatter the workspace points, with the reach circle, into a PNG at ``path``."""
    from baselines._plotting import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.scatter(points[:, 0], points[:, 1], s=0.5, alpha=0.4, color="tab:blue", rasterized=True)
    ang = np.linspace(0, 2 * np.pi, 361)
    ax.plot(spec.reach * np.cos(ang), spec.reach * np.sin(ang), "k--", lw=0.8, label="full reach")
    ax.plot(0, 0, "ks", ms=6, label="base")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        f"Workspace, {spec.n_links} links x {spec.link_length:g} m, "
        f"joints within +-{np.degrees(spec.joint_limit):.0f} deg"
    )
    ax.legend(loc="lower left")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
