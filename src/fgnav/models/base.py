# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The measurement-model protocol and the linearization it returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from fgnav._typing import FloatArray
from fgnav.core.state import NavStates


@dataclass(frozen=True)
class Linearized:
    """A model evaluated at N states.

    Attributes:
        z: (N, m) predicted measurements.
        H: (N, m, 9) Jacobians with respect to the state tangent ``[dtheta, dp, dv]``.
    """

    z: FloatArray
    H: FloatArray


class MeasurementModel(Protocol):
    """What every model in :mod:`fgnav.models` offers."""

    dim: int

    def predict(self, x: NavStates) -> FloatArray:
        """(N, m) predicted measurements at the states ``x``."""
        ...

    def linearize(self, x: NavStates) -> Linearized:
        """Prediction and Jacobian at the states ``x``."""
        ...

    def residual(self, z_hat: FloatArray, z: FloatArray) -> FloatArray:
        """(N, m) ``z_hat - z`` on the measurement's manifold (angles wrapped)."""
        ...


class VectorResidual:
    """``residual`` of a model whose measurement is a plain vector: ``z_hat - z``."""

    def residual(self, z_hat: FloatArray, z: FloatArray) -> FloatArray:
        """``z_hat - z``."""
        return np.asarray(z_hat, np.float64) - np.asarray(z, np.float64)
