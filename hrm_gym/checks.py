"""Argument checks shared by the arm model, the simulation, the environment and the planners.

Each check takes the parameter's name and value and returns the value in its canonical
Python type (``int``, ``float``, ``bool``, ``str``), or raises a ``ValueError`` that names
the parameter and the values it allows. NumPy scalars are accepted as their Python
counterparts; ``bool`` is never accepted as a number, nor a number as a ``bool``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Collection
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

__all__ = ["integer", "number", "flag", "choice", "mapping", "actions"]


def _range_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}"
    return ""


def _outside(value: float, low: float | None, high: float | None, low_open: bool, high_open: bool) -> bool:
    if low is not None and (value < low or (low_open and value == low)):
        return True
    return high is not None and (value > high or (high_open and value == high))


def integer(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an ``int`` within ``[low, high]`` (either bound optional)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an int {_range_text(low, high, False, False)}".rstrip() + f", got {value!r}")
    out = int(value)
    if _outside(out, low, high, False, False):
        raise ValueError(f"{name} must be an int {_range_text(low, high, False, False)}".rstrip() + f", got {value!r}")
    return out


def number(
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """``value`` as a finite ``float`` within the bounds (open or closed, either optional)."""
    allowed = f"a finite number {_range_text(low, high, low_open, high_open)}".rstrip()
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    out = float(value)
    if not math.isfinite(out) or _outside(out, low, high, low_open, high_open):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return out


def flag(name: str, value: Any) -> bool:
    """``value`` as a ``bool``; only ``True`` and ``False`` (NumPy's too) are accepted."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def choice(name: str, value: Any, allowed: Collection[str]) -> str:
    """``value`` as one of the strings ``allowed``."""
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {sorted(allowed)}, got {value!r}")
    return value


def mapping(name: str, value: Any, keys: Collection[str]) -> dict[str, Any]:
    """``value`` (``None`` or a mapping with string keys among ``keys``) as a new ``dict``."""
    if value is None:
        return {}
    if not hasattr(value, "keys") or not hasattr(value, "__getitem__"):
        raise ValueError(f"{name} must be None or a dict with keys among {sorted(keys)}, got {type(value).__name__}")
    unknown = [k for k in value.keys() if k not in keys]
    if unknown:
        raise ValueError(f"{name} may hold the keys {sorted(keys)}; got unknown {sorted(map(str, unknown))}")
    return {k: value[k] for k in value.keys()}


def actions(name: str, value: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a ``float64`` array of ``shape`` clipped to ``[-1, 1]``.

    Raises ``ValueError`` naming ``name`` for a value that is not numeric, not of ``shape``
    or not finite (finite values outside ``[-1, 1]`` are clipped, as Gymnasium's
    ``ClipAction`` would).
    """
    if type(value) is np.ndarray and value.shape == shape and value.dtype in _FAST_DTYPES:
        a = _clipped_unit(value.reshape(-1))  # one compiled pass for the usual action
    else:
        try:
            a = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name} must be a numeric array of shape {shape}") from exc
        if a.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
        a = _clipped_unit(a.reshape(-1))
    if a.size == 0 and int(np.prod(shape)):
        raise ValueError(f"{name} must be finite (no NaN or inf); finite values outside [-1, 1] are clipped")
    return a.reshape(shape)


_FAST_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


@njit(cache=True)
def _clipped_unit(flat: np.ndarray) -> np.ndarray:
    """``flat`` as ``float64`` clipped to ``[-1, 1]``, or an empty array if any entry is not finite."""
    out = np.empty(flat.size)
    for i in range(flat.size):
        x = float(flat[i])
        if not math.isfinite(x):
            return np.empty(0)
        out[i] = min(max(x, -1.0), 1.0)
    return out
