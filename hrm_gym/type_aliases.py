"""Names for the array shapes used across the package."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["FloatArray", "BoolArray", "Joints", "Points", "Obstacles"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
#: Joint angles, shape ``(..., n)`` [rad].
Joints = FloatArray
#: Planar points, shape ``(..., 2)`` [m].
Points = FloatArray
#: Circular obstacles, shape ``(K, 3)``, rows ``(x, y, radius)`` [m].
Obstacles = FloatArray
