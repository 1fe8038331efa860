"""Episode records and the suite's output files: appended as they arrive, summaries written atomically.

``episodes.csv`` grows one whole line per finished episode (flushed and synced), so an
interrupted run leaves every finished episode on disk and at most one torn last line,
which :func:`read_episodes` drops. ``evaluation.md``, ``.csv`` and ``.json`` are written to
a temporary file and renamed over the old one, so they are always whole; the JSON is
strict (``null`` where a value is undefined).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "EpisodeResult",
    "EpisodeLog",
    "read_episodes",
    "summarise",
    "markdown_table",
    "failure_counts",
    "write_summary",
    "atomic_write_text",
    "write_csv_tables",
    "check_out_folder",
    "TIMING_COLUMNS",
]

#: Columns that measure time and differ from run to run.
TIMING_COLUMNS = ("decision_ms", "planning_ms", "decision_mean_ms")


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
    decision_ms: float  #: median time of one predict() call [ms]
    planning_ms: float  #: median time of one plan, for planners [ms]
    decision_mean_ms: float = math.nan  #: mean time of one predict() call, plans included [ms]
    error: str = ""  #: what the policy raised, if it did (the episode then counts as failed)
    #: Why a failed episode failed ("" on success): contact, the policy's error, or a time-out
    #: with the planner's reasons where the policy plans (see :func:`baselines.evaluate.failure_reason`).
    failure: str = ""
    #: Share of the steps whose action the safety shield changed (NaN for a policy without it).
    shield_share: float = math.nan
    #: The end effector's closest approach to the target over the episode's steps [m].
    closest_m: float = math.nan

    @property
    def key(self) -> tuple[str, str, int, int]:
        """Policy, scenario, seed and arm: what identifies the episode in a run."""
        return (self.policy, self.scenario, self.seed, self.n_links)


_COLUMNS = [f.name for f in fields(EpisodeResult)]
_TYPES = {f.name: f.type for f in fields(EpisodeResult)}


def _parse(name: str, text: str) -> Any:
    kind = _TYPES[name]
    if kind in ("bool", bool):
        return text == "True"
    if kind in ("int", int):
        return int(text)
    if kind in ("float", float):
        return float(text)
    return text


def _row_text(result: EpisodeResult) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([getattr(result, c) for c in _COLUMNS])
    return buf.getvalue()


def _whole_lines(path: Path) -> str:
    """The file's text up to its last newline (a torn last line is left out)."""
    text = path.read_text() if path.exists() else ""
    return text[: text.rfind("\n") + 1] if "\n" in text else ""


def read_episodes(path: Path) -> list[EpisodeResult]:
    """Every whole row of an ``episodes.csv``; a torn last line is ignored."""
    text = _whole_lines(path)
    if not text:
        return []
    reader = csv.DictReader(io.StringIO(text))
    if reader.fieldnames != _COLUMNS:
        raise ValueError(f"{path} was written with other columns; --resume needs {_COLUMNS} (start afresh without it)")
    rows = []
    for line, row in enumerate(reader, start=2):
        try:
            rows.append(EpisodeResult(**{k: _parse(k, v) for k, v in row.items()}))
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"{path}, line {line}: {exc} (fix or delete the row, or start afresh without --resume)"
            ) from exc
    return rows


class EpisodeLog:
    """``episodes.csv``, appended one whole, synced line per episode.

    Args:
        path: The file.
        resume: Keep the rows already there (a torn last line is cut off); otherwise start
            it afresh.
    """

    def __init__(self, path: Path, resume: bool = False) -> None:
        self.path = path
        kept = _whole_lines(path) if resume else ""
        header = ",".join(_COLUMNS) + "\n"
        atomic_write_text(path, kept if kept.startswith(header) else header)
        self._file = open(path, "a", newline="")

    def append(self, results: list[EpisodeResult]) -> None:
        """Write the rows and make them durable before returning."""
        self._file.write("".join(_row_text(r) for r in results))
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Close the file."""
        self._file.close()

    def rewrite(self, results: list[EpisodeResult]) -> None:
        """Replace the file's rows by ``results`` (in their order), atomically."""
        self.close()
        atomic_write_text(self.path, ",".join(_COLUMNS) + "\n" + "".join(_row_text(r) for r in results))

    def keep(self, results: list[EpisodeResult]) -> None:
        """Replace the file's rows by ``results`` atomically, and go on appending after them."""
        self.rewrite(results)
        self._file = open(self.path, "a", newline="")


def check_out_folder(path: Path, flag: str = "--out") -> None:
    """Raise ``ValueError`` unless ``path`` is a folder, or can be made one, that this user can write.

    Nothing is created: a command checks its whole line before it makes its output folder.
    """
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path} is a file, not a folder")
    base = path.absolute()
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise ValueError(f"{flag} {path}: cannot write there ({base} is a file)")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {path}: cannot write there ({base} is not writable)")


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_csv_tables(folder: Path, tables: dict[str, list[dict[str, Any]]]) -> None:
    """Each non-empty table (rows of one set of keys) as ``folder/<name>.csv``, written atomically."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, rows in tables.items():
        if not rows:
            continue
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(folder / f"{name}.csv", buffer.getvalue())


def _mean(values: list[float]) -> float:
    vals = [v for v in values if not math.isnan(v)]
    return float(np.mean(vals)) if vals else math.nan


def _median(values: list[float]) -> float:
    vals = [v for v in values if not math.isnan(v)]
    return float(np.median(vals)) if vals else math.nan


def summarise(results: list[EpisodeResult]) -> list[dict[str, Any]]:
    """One row per policy, arm and scenario, in order of first appearance: rates, means over successes, medians."""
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
                "decision_mean_ms": _mean([r.decision_mean_ms for r in rs]),
                "shield_share": _mean([r.shield_share for r in rs]),
                "errors": sum(bool(r.error) for r in rs),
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


def failure_counts(results: list[EpisodeResult]) -> list[dict[str, Any]]:
    """Failed episodes counted by policy, arm and reason, in order of first appearance."""
    counts: dict[tuple[str, int, str], int] = {}
    for r in results:
        if not r.success:
            key = (r.policy, r.n_links, r.failure or "unknown")
            counts[key] = counts.get(key, 0) + 1
    return [{"policy": p, "n_links": n, "failure": f, "episodes": c} for (p, n, f), c in counts.items()]


def paired_steps(results: list[EpisodeResult], reference: str) -> list[dict[str, Any]]:
    """Steps to the goal of each policy against ``reference`` on the scenes both solved.

    One row per other policy, arm and scenario with at least one such scene: how many, the
    mean steps of each, and the share of them the policy solved in fewer steps.
    """
    solved = {(r.scenario, r.seed, r.n_links): r.steps for r in results if r.policy == reference and r.success}
    pairs: dict[tuple[str, int, str], list[tuple[int, int]]] = {}
    for r in results:
        ref = solved.get((r.scenario, r.seed, r.n_links))
        if r.policy != reference and r.success and ref is not None:
            pairs.setdefault((r.policy, r.n_links, r.scenario), []).append((r.steps, ref))
    return [
        {
            "policy": policy,
            "n_links": n,
            "scenario": scenario,
            "scenes": len(both),
            "steps": _mean([float(a) for a, _ in both]),
            f"{reference}_steps": _mean([float(b) for _, b in both]),
            "fewer_steps": _mean([float(a < b) for a, b in both]),
        }  # fmt: skip
        for (policy, n, scenario), both in pairs.items()
    ]


def _strict(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def write_summary(
    rows: list[dict[str, Any]],
    out: Path,
    failures: list[dict[str, Any]] | None = None,
    paired: list[dict[str, Any]] | None = None,
) -> None:
    """``evaluation.md`` (with failures and paired steps), ``.csv`` and ``.json`` in ``out``, written atomically."""
    why = f"\n## Why episodes failed\n\n{markdown_table(failures)}" if failures else ""
    if paired:
        why += f"\n## Steps to the goal on the scenes both solved\n\n{markdown_table(paired)}"
    atomic_write_text(out / "evaluation.md", markdown_table(rows) + why)
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    atomic_write_text(out / "evaluation.csv", buf.getvalue())
    strict = [{k: _strict(v) for k, v in r.items()} for r in rows]
    atomic_write_text(out / "evaluation.json", json.dumps(strict, indent=2, allow_nan=False) + "\n")
