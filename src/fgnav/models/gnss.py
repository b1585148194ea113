# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
r"""GNSS antenna position and velocity with the lever arm (paper eq. 3).

.. math::
    p_{ant} = p + R\,l, \qquad v_{ant} = v + R\,(\omega_{nb}^b \times l)

``R = enu_R_body``, ``l = body_p_ant`` (FLU), ``omega_nb`` the body rate relative to ENU
(gyro rate minus the Earth rate in body axes). Jacobians are with respect to the state tangent
``[dtheta, dp, dv]`` of :class:`fgnav.core.state.NavStates` and, for lever-arm estimation, the
lever arm itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgnav._typing import Array3, FloatArray
from fgnav.core.state import NAV_DIM, NavStates
from fgnav.frames import skew_rows
from fgnav.models.base import Linearized, VectorResidual


def _rows(a: FloatArray, n: int) -> Array3:
    a = np.asarray(a, float)
    return np.broadcast_to(a, (n, 3)) if a.ndim == 1 else a


@dataclass(frozen=True)
class GnssPositionModel(VectorResidual):
    """Antenna position ``p + R l`` in ENU [m].

    Attributes:
        body_p_ant: (3,) or (N, 3) lever arm, IMU point to antenna phase centre, FLU [m].
    """

    body_p_ant: FloatArray
    dim: int = 3

    def predict(self, x: NavStates) -> FloatArray:
        """(N, 3) antenna positions [m]."""
        out: FloatArray = x.enu_p + np.einsum("nij,nj->ni", x.enu_R_body, _rows(self.body_p_ant, len(x)))
        return out

    def linearize(self, x: NavStates) -> Linearized:
        """Prediction; ``H = [-R [l]x, I, 0]``."""
        n = len(x)
        lever = _rows(self.body_p_ant, n)
        H = np.zeros((n, 3, NAV_DIM))
        H[:, :, :3] = -x.enu_R_body @ skew_rows(lever)
        H[:, :, 3:6] = np.eye(3)
        return Linearized(z=self.predict(x), H=H)

    def jacobian_lever(self, x: NavStates) -> FloatArray:
        """(N, 3, 3) Jacobian with respect to the lever arm: ``R``."""
        return np.asarray(x.enu_R_body)


@dataclass(frozen=True)
class GnssVelocityModel(VectorResidual):
    """Antenna velocity ``v + R (w_nb x l)`` in ENU [m/s].

    Attributes:
        body_p_ant: (3,) or (N, 3) lever arm, FLU [m].
        omega_nb_body: (N, 3) body rate relative to ENU at each epoch [rad/s].
    """

    body_p_ant: FloatArray
    omega_nb_body: Array3
    dim: int = 3

    def _lever_velocity(self, n: int) -> Array3:
        out: Array3 = np.cross(_rows(self.omega_nb_body, n), _rows(self.body_p_ant, n))
        return out

    def predict(self, x: NavStates) -> FloatArray:
        """(N, 3) antenna velocities [m/s]."""
        out: FloatArray = x.enu_v + np.einsum("nij,nj->ni", x.enu_R_body, self._lever_velocity(len(x)))
        return out

    def linearize(self, x: NavStates) -> Linearized:
        """Prediction; ``H = [-R [w x l]x, 0, I]``."""
        n = len(x)
        H = np.zeros((n, 3, NAV_DIM))
        H[:, :, :3] = -x.enu_R_body @ skew_rows(self._lever_velocity(n))
        H[:, :, 6:] = np.eye(3)
        return Linearized(z=self.predict(x), H=H)

    def jacobian_lever(self, x: NavStates) -> FloatArray:
        """(N, 3, 3) Jacobian with respect to the lever arm: ``R [w]x``."""
        out: FloatArray = x.enu_R_body @ skew_rows(_rows(self.omega_nb_body, len(x)))
        return out


@dataclass(frozen=True)
class GnssPositionShifted(VectorResidual):
    """Antenna position ``delta_s`` after the state, IMU-propagated: a GNSS epoch whose clock lags the IMU's.

    ``p + R l + delta (v + R (w x l)) + delta^2 / 2 (R f + g)``, second order in ``delta``
    (Coriolis neglected: below 0.1 mm for 0.2 s at 20 m/s).

    Attributes:
        body_p_ant: (3,) lever arm, FLU [m].
        delta_s: (N,) time from the state to the measurement [s].
        omega_nb_body: (N, 3) body rate relative to ENU [rad/s].
        accel_body: (N, 3) specific force [m/s^2].
        gravity: local gravity magnitude [m/s^2].
    """

    body_p_ant: FloatArray
    delta_s: FloatArray
    omega_nb_body: Array3
    accel_body: Array3
    gravity: float
    dim: int = 3

    def _g(self) -> FloatArray:
        return np.array([0.0, 0.0, -self.gravity])

    def _body_terms(self, n: int) -> tuple[Array3, Array3, FloatArray]:
        lever = _rows(self.body_p_ant, n)
        d = np.asarray(self.delta_s, float)[:, None]
        rate = np.cross(_rows(self.omega_nb_body, n), lever)
        return lever + d * rate + 0.5 * d * d * _rows(self.accel_body, n), rate, d

    def predict(self, x: NavStates) -> FloatArray:
        """(N, 3) antenna positions at the measurement times [m]."""
        body, _, d = self._body_terms(len(x))
        out: FloatArray = x.enu_p + d * x.enu_v + np.einsum("nij,nj->ni", x.enu_R_body, body) + 0.5 * d * d * self._g()
        return out

    def linearize(self, x: NavStates) -> Linearized:
        """Prediction; ``H = [-R [l + d (w x l) + d^2 f / 2]x, I, d I]``."""
        n = len(x)
        body, _, d = self._body_terms(n)
        H = np.zeros((n, 3, NAV_DIM))
        H[:, :, :3] = -x.enu_R_body @ skew_rows(body)
        H[:, :, 3:6] = np.eye(3)
        H[:, :, 6:] = d[:, :, None] * np.eye(3)
        return Linearized(z=self.predict(x), H=H)

    def jacobian_lever(self, x: NavStates) -> FloatArray:
        """(N, 3, 3) Jacobian with respect to the lever arm: ``R (I + delta [w]x)``."""
        d = np.asarray(self.delta_s, float)[:, None, None]
        out: FloatArray = x.enu_R_body @ (np.eye(3) + d * skew_rows(_rows(self.omega_nb_body, len(x))))
        return out

    def jacobian_delta(self, x: NavStates) -> FloatArray:
        """(N, 3, 1) derivative with respect to ``delta``: the antenna velocity at the measurement time."""
        n = len(x)
        _, rate, d = self._body_terms(n)
        body_dot = rate + d * _rows(self.accel_body, n)
        out: FloatArray = x.enu_v + np.einsum("nij,nj->ni", x.enu_R_body, body_dot) + d * self._g()
        return out[:, :, None]


@dataclass(frozen=True)
class GnssVelocityShifted(VectorResidual):
    """Antenna velocity ``delta_s`` after the state: ``v + R (w x l) + delta (R f + g)`` [m/s].

    Attributes:
        body_p_ant: (3,) lever arm, FLU [m].
        delta_s: (N,) time from the state to the measurement [s].
        omega_nb_body: (N, 3) body rate relative to ENU [rad/s].
        accel_body: (N, 3) specific force [m/s^2].
        gravity: local gravity magnitude [m/s^2].
    """

    body_p_ant: FloatArray
    delta_s: FloatArray
    omega_nb_body: Array3
    accel_body: Array3
    gravity: float
    dim: int = 3

    def _body(self, n: int) -> Array3:
        d = np.asarray(self.delta_s, float)[:, None]
        out: Array3 = np.cross(_rows(self.omega_nb_body, n), _rows(self.body_p_ant, n)) + d * _rows(self.accel_body, n)
        return out

    def predict(self, x: NavStates) -> FloatArray:
        """(N, 3) antenna velocities at the measurement times [m/s]."""
        d = np.asarray(self.delta_s, float)[:, None]
        g = np.array([0.0, 0.0, -self.gravity])
        out: FloatArray = x.enu_v + np.einsum("nij,nj->ni", x.enu_R_body, self._body(len(x))) + d * g
        return out

    def linearize(self, x: NavStates) -> Linearized:
        """Prediction; ``H = [-R [w x l + d f]x, 0, I]``."""
        n = len(x)
        H = np.zeros((n, 3, NAV_DIM))
        H[:, :, :3] = -x.enu_R_body @ skew_rows(self._body(n))
        H[:, :, 6:] = np.eye(3)
        return Linearized(z=self.predict(x), H=H)

    def jacobian_delta(self, x: NavStates) -> FloatArray:
        """(N, 3, 1) derivative with respect to ``delta``: ``R f + g``."""
        g = np.array([0.0, 0.0, -self.gravity])
        out: FloatArray = np.einsum("nij,nj->ni", x.enu_R_body, _rows(self.accel_body, len(x))) + g
        return out[:, :, None]
