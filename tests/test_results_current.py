"""The committed results still come out of today's code: a sample of their episodes run again.

A change to the physics, the scenes, the planner or a policy that alters what a seed gives
fails here, so that the tables are scored again (``python -m baselines.evaluate ... --rescore``)
instead of going stale.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from baselines.evaluate import Episode, evaluate_policy_on, model_spec, run_chunk
from baselines.results import EpisodeResult

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"


def _rows(path: Path, policy: str) -> dict[tuple[str, int, int], dict[str, str]]:
    """The committed rows of ``policy``, by (scenario, seed, links)."""
    with path.open() as f:
        rows = [r for r in csv.DictReader(f) if r["policy"] == policy]
    return {(r["scenario"], int(r["seed"]), int(r["n_links"])): r for r in rows}


def _assert_same(result: EpisodeResult, row: dict[str, str]) -> None:
    for key in ("success", "collision"):
        assert str(getattr(result, key)) == row[key], key
    assert result.steps == int(row["steps"])
    for key in ("ee_path_length", "joint_path_length"):
        assert math.isclose(getattr(result, key), float(row[key]), rel_tol=1e-9, abs_tol=1e-12), key


#: Expert episodes of the default suite: random scenes at both arms and two fixed scenes.
EXPERT = [Episode("random", s, 6) for s in (0, 1, 2, 7)] + [Episode("random", 3, 12), Episode("narrow", 0, 6)]


@pytest.mark.parametrize("episode", EXPERT, ids=lambda e: f"{e.scenario}-{e.seed}-{e.n_links}")
def test_the_experts_committed_episodes_come_out_again(episode: Episode) -> None:
    row = _rows(RESULTS / "episodes.csv", "elm")[(episode.scenario, episode.seed, episode.n_links)]
    (result,) = evaluate_policy_on("elm", [episode])
    _assert_same(result, row)


def test_a_shipped_students_committed_episodes_come_out_again() -> None:
    # Our own shipped model (loading a zip unpickles it: load only files you trust).
    name = "bc-dagger-mirror-approach-0"
    rows = _rows(RESULTS / "seeds" / "episodes.csv", f"ppo:{name}/{name}")
    spec = model_spec(f"ppo:{ROOT / 'agents' / 'trained' / name / name}.zip", 6)
    episodes = [Episode("random", s, 6) for s in (0, 5, 11)]
    for result, episode in zip(run_chunk(spec, episodes), episodes):
        _assert_same(result, rows[(episode.scenario, episode.seed, episode.n_links)])
