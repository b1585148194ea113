# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The bridge from the solvers' prepared data to :class:`AlignmentInputs` (the only coupling to them)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from fgnav.ppk.align.model import AlignmentHints, AlignmentInputs
from fgnav.ppk.align.still import rest_segments, static_log
from fgnav.ppk.differencing import fix_velocities

if TYPE_CHECKING:
    from fgnav.ppk.imu import ImuSamples, NavEnvironment
    from fgnav.ppk.measurements import Measurements
    from fgnav.rig import Rig


def inputs_from_solver(imu: ImuSamples, meas: Measurements, rig: Rig, env: NavEnvironment) -> AlignmentInputs:
    """Alignment inputs from the calibrated IMU, the collected measurements, the rig and the environment."""
    from fgnav.ppk.imu import gap_spans

    g = meas.gnss
    ia = rig.initial_attitude
    hints = AlignmentHints(
        vehicle=rig.vehicle,
        initial_rpy=None if ia is None else np.array(ia.rpy, float),
        initial_sigma_rpy=None if ia is None else np.array(ia.sigma_rpy, float),
    )
    return AlignmentInputs(
        t_s=imu.t_s,
        accel_body=imu.accel_body,
        gyro_body=imu.gyro_body,
        omega_ie_enu=np.asarray(env.omega_ie_enu, float),
        gravity=env.gravity,
        origin=meas.origin,
        accel_noise_density=rig.imu.accelerometer_noise_density,
        gyro_noise_density=rig.imu.gyroscope_noise_density,
        accel_bias_sigma=rig.imu.accel_bias_sigma,
        gyro_bias_sigma=rig.imu.gyro_bias_sigma,
        gnss_t_s=None if g is None else g.t_s,
        gnss_enu_p=None if g is None else g.enu_p,
        gnss_sigma_p=None if g is None else (g.sigma_white if g.sigma_white is not None else g.sigma_p),
        gnss_enu_v=None if g is None else g.enu_v,
        gnss_sigma_v=None if g is None else g.sigma_v,
        lever_arm=np.array(rig.gnss.lever_arm, float),
        attitude=meas.attitude,
        mag=meas.mag,
        heading=meas.heading,
        hints=hints,
        epoch_year=meas.epoch_year,
        imu_gaps_s=gap_spans(imu),
    )


def zupt_segments(imu: ImuSamples, rig: Rig, meas: Measurements) -> tuple[list[tuple[int, int]], bool]:
    """Sample ranges ``[i0, i1)`` for zero-velocity updates and whether the whole log is static.

    Rest segments (:func:`rest_segments`); for a static log (:func:`static_log`) the whole record.
    """
    g = meas.gnss
    gt = gv = gp = gs = None
    if g is not None and len(g.t_s) > 1:
        gt, gp = g.t_s, g.enu_p
        gs = g.sigma_white if g.sigma_white is not None else g.sigma_p
        gv = g.enu_v if g.enu_v is not None else fix_velocities(g.t_s, g.enu_p)
    segs = rest_segments(
        imu.t_s,
        imu.accel_body,
        imu.gyro_body,
        gt,
        gv,
        accel_noise_density=rig.imu.accelerometer_noise_density,
        gyro_noise_density=rig.imu.gyroscope_noise_density,
    )
    if static_log(imu.t_s, imu.gyro_body, gt, gp, gs, None if g is None else g.enu_v, rest=segs):
        return [(0, len(imu.t_s))], True
    return segs, False
