# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Numpy aliases. numpy cannot check shapes, so the shape is in the name's docstring."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
"""Any float64 array; the shape is given where it is used."""
Vec3 = NDArray[np.float64]
"""(3,) vector."""
Mat3 = NDArray[np.float64]
"""(3, 3) matrix."""
Array3 = NDArray[np.float64]
"""(N, 3) array, one row per epoch."""
