# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Non-holonomic constraint of a wheeled vehicle: no velocity across or up at its no-slip point.

``z = S (R^T v + w_nb x l)``, measured 0, with ``S`` the body y (left) and z (up) rows, ``R`` the
body attitude, ``v`` the ENU velocity of the IMU, ``w_nb`` the body rate relative to ENU and ``l``
the point from the IMU (body FLU). The navigation tangent is ``[dtheta, dp, dv]`` with the
attitude perturbed on the right (``R Exp(dtheta)``): ``d(R^T v) = [R^T v]x dtheta + R^T dv``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgnav._typing import Array3, FloatArray
from fgnav.core.state import NAV_DIM, NavStates
from fgnav.frames import skew_rows
from fgnav.models.base import Linearized, VectorResidual


@dataclass(frozen=True)
class NonHolonomicModel(VectorResidual):
    """Lateral and vertical body-frame velocity of the no-slip point [m/s].

    Attributes:
        body_p_point: (3,) the point from the IMU, FLU [m].
        omega_nb_body: (N, 3) body rate relative to ENU at each epoch [rad/s].
    """

    body_p_point: FloatArray
    omega_nb_body: Array3
    dim: int = 2

    def _body_velocity(self, x: NavStates) -> Array3:
        u: Array3 = np.einsum("nji,nj->ni", x.enu_R_body, x.enu_v)
        return u

    def predict(self, x: NavStates) -> FloatArray:
        """(N, 2) lateral and vertical velocity of the point in body axes [m/s]."""
        u = self._body_velocity(x) + np.cross(np.asarray(self.omega_nb_body, float), np.asarray(self.body_p_point))
        out: FloatArray = u[:, 1:3]
        return out

    def linearize(self, x: NavStates) -> Linearized:
        """Prediction; ``H = S [[R^T v]x, 0, R^T]``."""
        n = len(x)
        H = np.zeros((n, 3, NAV_DIM))
        H[:, :, :3] = skew_rows(self._body_velocity(x))
        H[:, :, 6:] = np.transpose(x.enu_R_body, (0, 2, 1))
        return Linearized(z=self.predict(x), H=H[:, 1:3, :])
