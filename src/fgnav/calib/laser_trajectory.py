# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Laser reference samples from a reference trajectory instead of surveyed targets.

The raw laser log (CSV ``t, u_px, azimuth_raw_rad, elevation_raw_rad``) is matched in time with
a reference trajectory (an RTK-grade flight or the fgnav batch solution); the reference range,
azimuth and elevation of the tracked point follow from the station's surveyed position and
orientation in the rig (the :class:`fgnav.rig.Station` conventions, as for the radar).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from fgnav.calib.laser import LaserSamples
from fgnav.calib.radar import predict_aer
from fgnav.calib.tables import numeric_columns, read_table
from fgnav.errors import CalibrationError
from fgnav.frames import rpy2matrices
from fgnav.io.trajectory import Trajectory
from fgnav.rig import Station

logger = logging.getLogger(__name__)

RAW_COLUMNS = ("t", "u_px", "azimuth_raw_rad", "elevation_raw_rad")
"""Columns of a raw laser log for :func:`laser_samples_from_trajectory`."""


def read_raw_laser_log(path: str | Path) -> pd.DataFrame:
    """Read a raw laser log CSV (:data:`RAW_COLUMNS`), sorted by time.

    Raises:
        CalibrationError: naming the file and the missing or bad column.
    """
    out = pd.DataFrame(numeric_columns(read_table(path), RAW_COLUMNS, source=path))
    return out.sort_values("t", kind="stable").reset_index(drop=True)


def laser_samples_from_trajectory(
    raw: pd.DataFrame,
    reference: Trajectory,
    station: Station,
) -> LaserSamples:
    """Reference samples for :func:`fgnav.calib.laser.calibrate_laser` from a trajectory.

    Args:
        raw: raw laser log (:data:`RAW_COLUMNS`).
        reference: reference trajectory of the IMU point; positions and attitude are
            interpolated linearly to the laser stamps (samples outside its span are dropped).
        station: the laser station (position, ``enu_R_station``, ``body_p_target``).

    Raises:
        CalibrationError: if fewer than 10 samples fall inside the reference.
    """
    t = raw["t"].to_numpy(float)
    tr = reference.t_s
    inside = (t >= tr[0]) & (t <= tr[-1])
    if inside.sum() < 10:
        raise CalibrationError(
            f"{int(inside.sum())} laser samples fall inside the reference trajectory "
            f"({tr[0]:.1f}-{tr[-1]:.1f} s); at least 10 are needed"
        )
    t = t[inside]
    x = np.column_stack([np.interp(t, tr, reference.enu_p[:, k]) for k in range(3)])
    lever = np.asarray(station.body_p_target, float)
    if np.any(lever):
        rpy = np.column_stack([np.interp(t, tr, np.unwrap(reference.rpy[:, k])) for k in range(3)])
        x = x + rpy2matrices(rpy) @ lever
    aer = predict_aer(x, station.enu_p_station(reference.origin), station.R)
    r = raw[inside]
    return LaserSamples(
        r["u_px"].to_numpy(float),
        r["azimuth_raw_rad"].to_numpy(float),
        r["elevation_raw_rad"].to_numpy(float),
        aer[:, 0],
        aer[:, 1],
        aer[:, 2],
    )
