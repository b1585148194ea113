# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Ground-station range and angle factors on a Pose3 (IMU pose ``enu_T_body``).

Range and the two angles are separate factors, so that a robust loss that rejects a false range
keeps good angles (and the other way round). Jacobians are analytic: w.r.t. the Pose3 tangent
``[dtheta, dt]`` (body frame), ``dh/dt = dh/dp R`` and ``dh/dtheta = -dh/dp R [l]x``, the same
maths as :class:`~fgnav.ppk.models.ground.GroundAerModel` (tests check the two agree and check
both against numerical derivatives). The callbacks are written lean because gtsam calls them
from Python once per factor and linearization: they dominate the solve time.
"""

from __future__ import annotations

import math
from typing import Any

import gtsam
import numpy as np

from fgnav.frames import skew
from fgnav.ppk.factors.noise import noise_model
from fgnav.ppk.models.ground import GroundAerModel

_TWO_PI = 2.0 * math.pi


class _Kernel:
    """Station constants and the shared prediction/Jacobian of one station."""

    __slots__ = ("l", "ps", "RsT", "skew_l")

    def __init__(self, model: GroundAerModel) -> None:
        self.l = np.asarray(model.body_p_target, float)
        self.ps = np.asarray(model.enu_p_station, float)
        self.RsT = np.ascontiguousarray(np.asarray(model.enu_R_station, float).T)
        self.skew_l = skew(self.l)

    def predict(self, pose: gtsam.Pose3, rows: slice | None) -> tuple[float, float, float, np.ndarray | None]:
        d = self.RsT @ (pose.transformFrom(self.l) - self.ps)
        dx, dy, dz = d.tolist()
        h2 = dx * dx + dy * dy
        r2 = h2 + dz * dz
        r = math.sqrt(r2)
        h = math.sqrt(h2)
        rng, az, el = r, math.atan2(dx, dy), math.atan2(dz, h)
        if rows is None:
            return rng, az, el, None
        J_d = np.array([[dx / r, dy / r, dz / r],
                        [dy / h2, -dx / h2, 0.0],
                        [-dz * dx / (h * r2), -dz * dy / (h * r2), h / r2]])[rows]
        H_t = J_d @ (self.RsT @ pose.rotation().matrix())  # d/d(translation tangent) = dh/dp R
        H = np.empty((H_t.shape[0], 6))
        H[:, 3:] = H_t
        H[:, :3] = -H_t @ self.skew_l     # d/d(dtheta) = -dh/dp R [l]x
        return rng, az, el, H


def range_factor(model: GroundAerModel, key: int, z_range: float, sigma: float,
                 *, robust: bool = True) -> gtsam.CustomFactor:
    """Factor on ``X(key)``: predicted minus measured slant range [m]."""
    k = _Kernel(model)
    rows = slice(0, 1)
    z = float(z_range)

    def err(this: gtsam.CustomFactor, values: gtsam.Values, H: Any) -> np.ndarray:
        rng, _, _, J = k.predict(values.atPose3(this.keys()[0]), rows if H is not None else None)
        if H is not None:
            H[0] = J
        return np.array([rng - z])

    return gtsam.CustomFactor(noise_model([sigma], model.robust if robust else None), [key], err)


def angle_factor(model: GroundAerModel, key: int, z_az: float, z_el: float, sigma_az: float, sigma_el: float,
                 *, robust: bool = True) -> gtsam.CustomFactor:
    """Factor on ``X(key)``: predicted minus measured azimuth (wrapped) and elevation [rad]."""
    k = _Kernel(model)
    rows = slice(1, 3)
    za, ze = float(z_az), float(z_el)

    def err(this: gtsam.CustomFactor, values: gtsam.Values, H: Any) -> np.ndarray:
        _, az, el, J = k.predict(values.atPose3(this.keys()[0]), rows if H is not None else None)
        if H is not None:
            H[0] = J
        e_az = (az - za + math.pi) % _TWO_PI - math.pi
        return np.array([e_az, el - ze])

    return gtsam.CustomFactor(noise_model([sigma_az, sigma_el], model.robust if robust else None), [key], err)
