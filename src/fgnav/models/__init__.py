# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Measurement models: one vectorized definition per sensor, shared by every estimator.

Each model is a frozen dataclass holding its per-row parameters (lever arms, station poses,
association terms) and exposes ``predict(states) -> z`` and ``jacobian(states)`` over N
navigation states (:class:`fgnav.core.state.NavStates`), with Jacobians taken with respect to
the state tangent ``[dtheta, dp, dv]``. The EKF calls them on one state at a time, the batch
smoother and the sliding windows through the gtsam wrappers of :mod:`fgnav.ppk.factors.blocks`,
and the radar calibration through :func:`fgnav.models.station.station_aer`. The simulators do
*not* use them: they generate measurements with an independent oracle (``pymap3d``), so a
convention mismatch shows up in the tests.
"""

from __future__ import annotations

from fgnav.models.base import Linearized, MeasurementModel
from fgnav.models.gnss import GnssPositionModel, GnssPositionShifted, GnssVelocityModel, GnssVelocityShifted
from fgnav.models.nhc import NonHolonomicModel
from fgnav.models.station import StationAerModel
from fgnav.models.zupt import ZeroVelocityModel

__all__ = [
    "GnssPositionModel",
    "GnssPositionShifted",
    "GnssVelocityModel",
    "GnssVelocityShifted",
    "Linearized",
    "MeasurementModel",
    "NonHolonomicModel",
    "StationAerModel",
    "ZeroVelocityModel",
]
