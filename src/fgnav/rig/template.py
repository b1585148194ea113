# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The commented template rig printed by ``fgnav rig template``."""

from __future__ import annotations


def rig_template() -> str:
    """A commented template rig, as printed by ``fgnav rig template``."""
    return _TEMPLATE


_TEMPLATE = """\
# fgnav sensor rig file; see docs/rig.md. Units are in the key names; angles in degrees.
schema_version: 1
origin:                      # ENU origin; omit (or null) to use the first GNSS fix
  lat_deg: 43.8
  lon_deg: 125.3
  h_m: 220.0
imu:
  mounting_rpy_deg: [0, 0, 0]  # IMU axes -> body FLU (Z-Y-X roll, pitch, yaw); or body_R_imu: 3x3
  earth_rotation: true         # gyros sense the Earth rate (compensated)
  time_offset_s: 0.0
  accelerometer_noise_density: 1.4e-3   # [m/s^2/sqrt(Hz)]   (Kalibr names and units)
  accelerometer_random_walk: 1.0e-4     # [m/s^3/sqrt(Hz)]
  gyroscope_noise_density: 1.5e-4       # [rad/s/sqrt(Hz)]
  gyroscope_random_walk: 1.0e-6         # [rad/s^2/sqrt(Hz)]
  accelerometer:               # eq. 1: a' = T K a - b, T lower-triangular (S_yx, S_zx, S_zy)
    misalignment: [0, 0, 0]
    scale: [1, 1, 1]
    bias_m_s2: [0, 0, 0]
    misalignment_sigma: [2.0e-4, 2.0e-4, 2.0e-4]   # 1-sigma the calibration left (fgnav calib imu writes them)
    scale_sigma: [2.0e-4, 2.0e-4, 2.0e-4]
    bias_sigma_m_s2: [2.0e-3, 2.0e-3, 2.0e-3]
    residual_bias_sigma_m_s2: 0.005   # in-run residual bias (estimated in flight)
  gyroscope:                   # eq. 2
    misalignment: [0, 0, 0]
    scale: [1, 1, 1]
    bias_deg_s: [0, 0, 0]
    misalignment_sigma: [2.0e-4, 2.0e-4, 2.0e-4]
    scale_sigma: [2.0e-4, 2.0e-4, 2.0e-4]
    bias_sigma_deg_s: [0.002, 0.002, 0.002]
    residual_bias_sigma_deg_h: 10.0
gnss:
  lever_arm_m: [0.0, 0.0, 0.3]     # IMU -> antenna phase centre, body FLU (eq. 3)
  sigma_pos_m: [3, 3, 5]           # default white sigmas (e, n, u) where the file has none
  sigma_vel_m_s: [0.1, 0.1, 0.1]
  sigma_pos_correlated_m: [0, 0, 0]  # first-order Gauss-Markov component ...
  correlation_time_s: 0              # ... and its correlation time (0: none)
  use_velocity: true
  time_offset_s: 0.0
  robust: {loss: huber, threshold: 3.0}
stations:
  - id: laser1
    kind: laser
    position: {enu_m: [300.0, -200.0, 2.0]}   # or lat_deg / lon_deg / h_m
    orientation_rpy_deg: [0, 0, 0]            # station frame -> ENU; or enu_R_station: 3x3
    target_lever_arm_m: [0, 0, 0]             # tracked point on the UAV, body FLU
    time_offset_s: 0.0
    # corrected = scale * raw + bias; sigma = c0 + c1 r + c2 r^2 (eq. 6); *_sigma: 1-sigma the
    # calibration left on scale and bias (fgnav calib laser/radar write them; 0: taken as exact)
    range:     {scale: 1.0, bias_m: 0.0, sigma_m: [0.5, 0.0, 0.0], scale_sigma: 1.0e-4, bias_sigma_m: 0.1}
    azimuth:   {scale: 1.0, bias_deg: 0.0, sigma_deg: [0.05, 0.0, 0.0], scale_sigma: 0.0, bias_sigma_deg: 0.01}
    elevation: {scale: 1.0, bias_deg: 0.0, sigma_deg: [0.05, 0.0, 0.0], scale_sigma: 0.0, bias_sigma_deg: 0.01}
    robust: {loss: huber, threshold: 2.5}
vehicle: multirotor          # multirotor | fixed_wing | ground: GNSS course is a heading prior only for
                             # fixed_wing/ground (nose-first); omit: no nose-first assumption
# initial_attitude:          # optional: attitude at the first IMU epoch (ENU, Z-Y-X; yaw 0 = east, CCW)
#   rpy_deg: [0, 0, 90]      # roll, pitch, yaw ...
#   sigma_deg: [1, 1, 5]     # ... and their 1-sigma; or only the heading:
#   heading_deg: 0           # compass heading, clockwise from true north
#   heading_sigma_deg: 10
# nonholonomic:              # wheeled vehicles (on by default for vehicle: ground): no velocity across
#   enabled: true            # or up at the point between the non-steered wheels (docs/solvers.md)
#   sigma_m_s: [0.1, 0.1]    # lateral, vertical 1-sigma (tyre slip, suspension); scaled by the noise estimation
#   lever_arm_m: [0, 0, 0]   # that point from the IMU, body FLU [m]
points_of_interest:          # optional: points for `fgnav export --poi NAME` (body FLU, from the IMU)
  camera: {lever_arm_m: [0.10, 0.0, -0.05], mounting_rpy_deg: [0, 0, 0]}
calibration: {}              # notes written by `fgnav calib ...`
"""
