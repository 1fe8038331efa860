"""Checks shared by the command lines of ``agents``: each raises ``ValueError`` naming its flag.

Every command checks its whole line with these (and with :func:`hrm_gym.checks.number` for
numbers, :func:`baselines.results.check_out_folder` for output folders) before any work or
file, and turns the error into one ``error:`` line and exit status 2 (``parser.error``).
"""

from __future__ import annotations

import argparse
import ast
from typing import Any

__all__ = ["LiteralDict", "parse_kwargs", "check_env"]


def parse_kwargs(items: list[str], flag: str = "--env-kwargs") -> dict[str, Any]:
    """``name:value`` items (rl-zoo3's syntax) as a dict, each value a Python literal.

    Unlike rl-zoo3's parser, which runs ``eval`` on each value, only literals are read:
    ``observe_links:True``, ``w_collision:10.0``, ``control:'velocity'``.
    """
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition(":")
        if not sep or not name.isidentifier():
            raise ValueError(f"{flag} takes name:value items, got {item!r}")
        try:
            out[name] = ast.literal_eval(text)
        except (ValueError, SyntaxError) as exc:
            raise ValueError(
                f"{flag} {item!r}: the value must be a Python literal (a number, True, None or a quoted string "
                f"such as {name}:'{text}')"
            ) from exc
    return out


class LiteralDict(argparse.Action):
    """``argparse`` action for ``name:value`` items read by :func:`parse_kwargs`; a bad item is a usage error."""

    def __call__(
        self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any, option: str | None = None
    ) -> None:
        """Store the parsed items, or stop with a usage error naming the flag."""
        try:
            setattr(namespace, self.dest, parse_kwargs(list(values), option or self.dest))
        except ValueError as exc:
            parser.error(str(exc))


def check_env(env_id: str, kwargs: dict[str, Any], flag: str = "--env-kwargs") -> None:
    """Build and close ``env_id`` with ``kwargs``: the env's own checks, before any work.

    Raises:
        ValueError: An env id that is not registered, or keyword arguments the env refuses.
    """
    import gymnasium as gym

    import hrm_gym  # noqa: F401  (registers the environments)

    if env_id not in gym.registry:
        ours = sorted(k for k in gym.registry if k.startswith("HRM"))
        raise ValueError(f"--env must be a registered env id such as {ours}, got {env_id!r}")
    try:
        gym.make(env_id, **kwargs).close()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{flag}: {exc}") from exc
