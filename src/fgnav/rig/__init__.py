# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The sensor rig file: one YAML document with everything fgnav knows about the sensors.

Calibration writes it, the solvers read it; neither imports the other. The on-disk layout,
with units in the key names, is documented in ``docs/rig.md``; :func:`rig_template` prints
a commented example. Inside Python every value is SI (m, s, rad, m/s^2, rad/s).

Schema history:

- ``schema_version: 1`` (fgnav 0.1): origin, imu (mounting, intrinsics of eq. 1-2, Kalibr-style
  noise names), gnss (lever arm, sigmas, correlated error), stations (laser/radar ground
  stations with channel calibration and range-dependent sigma polynomials of eq. 6),
  free-form ``calibration`` notes that the calibration commands write. Later additions that
  keep version 1 (optional keys, old files read unchanged): ``vehicle`` and ``initial_attitude``
  (alignment hints, :mod:`fgnav.ppk.align`); ``points_of_interest`` (named lever arms and
  mountings of cameras, LiDARs ... for ``fgnav export --poi``); the calibration 1-sigmas
  ``bias_sigma_*``, ``scale_sigma`` of every station channel and ``misalignment_sigma``,
  ``scale_sigma``, ``bias_sigma_*`` of the IMU triads (absent: 0, not stated).
"""

from __future__ import annotations

from fgnav.rig.parse import load_rig, rig_from_dict
from fgnav.rig.schema import (
    DEG,
    SCHEMA_VERSION,
    AxisIntrinsics,
    Channel,
    GnssConfig,
    ImuConfig,
    InitialAttitude,
    LossKind,
    NonHolonomic,
    PointOfInterest,
    Rig,
    RobustLoss,
    Station,
    StationKind,
    VehicleKind,
)
from fgnav.rig.template import rig_template
from fgnav.rig.write import rig_to_dict, save_rig

__all__ = [
    "DEG",
    "SCHEMA_VERSION",
    "AxisIntrinsics",
    "Channel",
    "GnssConfig",
    "ImuConfig",
    "InitialAttitude",
    "LossKind",
    "NonHolonomic",
    "PointOfInterest",
    "RobustLoss",
    "Rig",
    "Station",
    "StationKind",
    "VehicleKind",
    "load_rig",
    "rig_from_dict",
    "rig_template",
    "rig_to_dict",
    "save_rig",
]
