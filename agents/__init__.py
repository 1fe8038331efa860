"""agents: Stable-Baselines3 agents trained on HRMAvoid-v0 and compared with the ELM expert."""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["TRAINED", "shipped_agents"]

#: Where the shipped agents live: rl-zoo3 run folders ``<algo>/<env>_<N>/``, students of
#: :mod:`agents.imitate` (``<name>/<name>.zip``, PPO policies) and agents of
#: :mod:`agents.offpolicy` (the same layout, their ``report.json`` naming the algorithm).
TRAINED = Path(__file__).resolve().parent / "trained"


def shipped_agents(root: Path = TRAINED) -> list[tuple[str, Path]]:
    """``(algo, path)`` of every shipped agent, as ``--model ALGO:PATH`` of the suite takes them."""
    found: list[tuple[str, Path]] = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []:
        if (folder / "report.json").is_file():  # a student: PPO unless its report names the algorithm
            algo = json.loads((folder / "report.json").read_text()).get("algo", "ppo")
            found.append((algo, folder / f"{folder.name}.zip"))
            continue
        found += [(folder.name, run) for run in sorted(folder.iterdir()) if run.is_dir() and any(run.glob("*.zip"))]
    return found
