# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""GNSS factors: position with lever arm (gtsam's GPSFactorArm) and velocity with lever arm."""

from __future__ import annotations

from typing import Any

import gtsam
import numpy as np

from fgnav._typing import FloatArray, Vec3
from fgnav.frames import skew
from fgnav.ppk.factors.noise import noise_model
from fgnav.ppk.models.gnss import GnssVelocityModel
from fgnav.rig import RobustLoss


def position_factor(key: int, enu_p_ant: Vec3, body_p_ant0: Vec3, sigmas: FloatArray,
                    robust: RobustLoss | None) -> gtsam.NonlinearFactor:
    """Antenna position factor on ``X(key)`` (eq. 3), gtsam's built-in ``GPSFactorArm``."""
    return gtsam.GPSFactorArm(key, np.asarray(enu_p_ant, float), np.asarray(body_p_ant0, float),
                              noise_model(sigmas, robust))


def velocity_factor(x_key: int, v_key: int, enu_v_ant: Vec3, omega_nb_body: Vec3, model: GnssVelocityModel,
                    sigmas: FloatArray, robust: RobustLoss | None) -> gtsam.CustomFactor:
    """Antenna velocity factor on ``X(x_key), V(v_key)``; the body rate is the gyro's (known)."""
    z = np.asarray(enu_v_ant, float)
    w = np.asarray(omega_nb_body, float)
    c = np.cross(w, model.body_p_ant0)  # body-frame lever-arm velocity, constant for this epoch
    skew_c = skew(c)
    eye = np.eye(3)

    def err(this: gtsam.CustomFactor, values: gtsam.Values, H: Any) -> np.ndarray:
        R = values.atPose3(this.keys()[0]).rotation().matrix()
        v = values.atVector(this.keys()[1])
        if H is not None:
            J = np.zeros((3, 6))
            J[:, :3] = -R @ skew_c
            H[0] = J
            H[1] = eye
        return v + R @ c - z

    return gtsam.CustomFactor(noise_model(sigmas, robust), [x_key, v_key], err)
