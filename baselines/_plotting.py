"""Lazy matplotlib import with a clear message when the ``plot`` extra is missing."""

from __future__ import annotations

from types import ModuleType


def pyplot() -> ModuleType:
    """``matplotlib.pyplot`` on the non-interactive Agg backend."""
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError('plotting needs matplotlib: pip install "hrm-gym[plot]"') from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
