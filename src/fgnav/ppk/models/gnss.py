# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""GNSS antenna position and velocity with the lever arm (paper eq. 3).

.. math::
    p_{ant} = p + R\\,l, \\qquad v_{ant} = v + R (\\omega_{nb}^b \\times l)

Jacobians w.r.t. ENU position/velocity and the body-frame rotation perturbation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgnav._typing import FloatArray, Mat3, Vec3
from fgnav.frames import skew


@dataclass(frozen=True)
class GnssPositionModel:
    """Antenna position. Attributes: ``body_p_ant0`` lever arm in FLU [m]."""

    body_p_ant0: Vec3

    def predict(self, enu_p: Vec3, enu_R_body: Mat3) -> Vec3:
        """Antenna position in ENU [m]."""
        return enu_p + enu_R_body @ self.body_p_ant0

    def jacobian(self, enu_p: Vec3, enu_R_body: Mat3) -> tuple[FloatArray, FloatArray]:
        """(H_p, H_theta), each (3, 3)."""
        return np.eye(3), -enu_R_body @ skew(self.body_p_ant0)


@dataclass(frozen=True)
class GnssVelocityModel:
    """Antenna velocity. Attributes: ``body_p_ant0`` [m]."""

    body_p_ant0: Vec3

    def predict(self, enu_v: Vec3, enu_R_body: Mat3, omega_nb_body: Vec3) -> Vec3:
        """Antenna velocity in ENU [m/s] given the body rate relative to ENU [rad/s]."""
        return enu_v + enu_R_body @ np.cross(omega_nb_body, self.body_p_ant0)

    def jacobian(self, enu_R_body: Mat3, omega_nb_body: Vec3) -> tuple[FloatArray, FloatArray]:
        """(H_v, H_theta), each (3, 3)."""
        return np.eye(3), -enu_R_body @ skew(np.cross(omega_nb_body, self.body_p_ant0))
