# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Zero-velocity update: at rest the ENU velocity is zero (``z = v``, measured 0)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgnav._typing import FloatArray
from fgnav.core.state import NAV_DIM, NavStates
from fgnav.models.base import Linearized, VectorResidual


@dataclass(frozen=True)
class ZeroVelocityModel(VectorResidual):
    """``z = v`` [m/s]; the factor graphs use gtsam's ``PriorFactorVector`` on ``V`` (the same model)."""

    dim: int = 3

    def predict(self, x: NavStates) -> FloatArray:
        """(N, 3) velocities [m/s]."""
        return np.asarray(x.enu_v)

    def linearize(self, x: NavStates) -> Linearized:
        """Prediction; ``H = [0, 0, I]``."""
        H = np.zeros((len(x), 3, NAV_DIM))
        H[:, :, 6:] = np.eye(3)
        return Linearized(z=self.predict(x), H=H)
