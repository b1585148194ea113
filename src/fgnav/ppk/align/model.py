# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Data in, data out: what :func:`fgnav.ppk.align.align` reads and what it returns.

Everything is in the solver's frames and units: IMU samples calibrated and in the body frame
(FLU), GNSS in the local ENU frame, attitudes as ``enu_R_body``, times in the flight's time base
with the rig's time offsets applied.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from fgnav._typing import Array3, FloatArray, Mat3, Vec3
from fgnav.frames import matrix2rpy
from fgnav.rig import VehicleKind

DEG = math.pi / 180.0


class HeadingSource(enum.StrEnum):
    """Where the initial heading came from (``Alignment.heading_from``)."""

    RIG = "rig"
    DUAL_ANTENNA = "dual-antenna gnss"
    LOG_ATTITUDE = "log attitude"
    MAGNETOMETER = "magnetometer"
    MOTION = "motion"
    GNSS_COURSE = "gnss course"
    NONE = "none"


class TiltSource(enum.StrEnum):
    """Where the initial roll and pitch came from (``Alignment.tilt_from``)."""

    RIG = "rig"
    LEVELLING = "levelling"
    LOG_ATTITUDE = "log attitude"
    MOTION = "motion"
    AVERAGED = "averaged"


@dataclass(frozen=True)
class AttitudeSeries:
    """The log's own attitude estimate (PX4 ``vehicle_attitude``, ArduPilot ``ATT``, ROS ``Imu.orientation``).

    Attributes:
        t_s: (K,) epochs [s].
        enu_R_body: (K, 3, 3) attitude of the body frame (the rig's mounting applied).
        sigma_rpy: (K, 3) 1-sigma of roll, pitch, yaw [rad]; NaN where the log gives none.
    """

    t_s: FloatArray
    enu_R_body: FloatArray
    sigma_rpy: Array3


@dataclass(frozen=True)
class MagSeries:
    """Magnetometer samples in the body frame.

    Attributes:
        t_s: (K,) epochs [s].
        field_body: (K, 3) magnetic flux density, FLU [T].
    """

    t_s: FloatArray
    field_body: Array3


@dataclass(frozen=True)
class HeadingSeries:
    """A heading measured directly (dual-antenna GNSS).

    Attributes:
        t_s: (K,) epochs [s].
        yaw: (K,) yaw of the body x axis, ENU convention (counter-clockwise from east) [rad].
        sigma_yaw: (K,) 1-sigma [rad].
    """

    t_s: FloatArray
    yaw: FloatArray
    sigma_yaw: FloatArray


@dataclass(frozen=True)
class AlignmentHints:
    """What the rig says about the vehicle and its attitude.

    Attributes:
        vehicle: how it moves (None: not stated, no nose-first assumption).
        initial_rpy: roll, pitch, yaw at the first IMU epoch [rad] (NaN where not given), or None.
        initial_sigma_rpy: their 1-sigma [rad], or None.
    """

    vehicle: VehicleKind | None = None
    initial_rpy: Vec3 | None = None
    initial_sigma_rpy: Vec3 | None = None


@dataclass(frozen=True)
class AlignmentInputs:
    """Everything the alignment may use.

    Attributes:
        t_s: (N,) IMU stamps, interval ends [s].
        accel_body: (N, 3) calibrated specific force, FLU [m/s^2] (rotation compensation applied).
        gyro_body: (N, 3) calibrated angular rate, FLU [rad/s].
        omega_ie_enu: Earth rate in ENU [rad/s] (zeros if the gyros do not sense it).
        gravity: local gravity magnitude [m/s^2].
        origin: ENU origin (lat [deg], lon [deg], h [m]), for the geomagnetic model.
        accel_noise_density: [m/s^2/sqrt(Hz)].
        gyro_noise_density: [rad/s/sqrt(Hz)].
        accel_bias_sigma: residual accelerometer bias 1-sigma [m/s^2].
        gyro_bias_sigma: residual gyro bias 1-sigma [rad/s].
        gnss_t_s: (M,) GNSS epochs [s] or None.
        gnss_enu_p: (M, 3) antenna positions [m] or None.
        gnss_sigma_p: (M, 3) their 1-sigma [m] or None.
        gnss_enu_v: (M, 3) antenna velocities [m/s] or None (then differenced from positions).
        gnss_sigma_v: (M, 3) their 1-sigma [m/s] or None.
        lever_arm: IMU -> antenna, FLU [m].
        attitude: the log's attitude estimate, or None.
        mag: magnetometer, or None.
        heading: dual-antenna heading, or None.
        hints: the rig's alignment keys.
        epoch_year: decimal year of the flight for the geomagnetic model, or None (unknown).
        imu_gaps_s: ``(start, end)`` spans [s] the IMU record bridges (no samples): nothing carries
            an attitude across them, so no velocity-matching window spans one.
    """

    t_s: FloatArray
    accel_body: Array3
    gyro_body: Array3
    omega_ie_enu: Vec3
    gravity: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_noise_density: float = 1e-3
    gyro_noise_density: float = 1e-4
    accel_bias_sigma: float = 5e-3
    gyro_bias_sigma: float = 1e-4
    gnss_t_s: FloatArray | None = None
    gnss_enu_p: Array3 | None = None
    gnss_sigma_p: Array3 | None = None
    gnss_enu_v: Array3 | None = None
    gnss_sigma_v: Array3 | None = None
    lever_arm: Vec3 = field(default_factory=lambda: np.zeros(3))
    attitude: AttitudeSeries | None = None
    mag: MagSeries | None = None
    heading: HeadingSeries | None = None
    hints: AlignmentHints = field(default_factory=AlignmentHints)
    epoch_year: float | None = None
    imu_gaps_s: tuple[tuple[float, float], ...] = ()

    def carry_drift(self, dt_s: float) -> float:
        """1-sigma [rad] an attitude gains when the gyros carry it ``dt_s`` (residual bias and white noise)."""
        dt = abs(dt_s)
        return math.hypot(self.gyro_bias_sigma * dt, self.gyro_noise_density * math.sqrt(dt))

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if n < 2 or np.shape(self.accel_body) != (n, 3) or np.shape(self.gyro_body) != (n, 3):
            raise ValueError(
                f"AlignmentInputs: need >= 2 IMU samples with (N, 3) accel and gyro, found t {n}, "
                f"accel {np.shape(self.accel_body)}, gyro {np.shape(self.gyro_body)}"
            )


@dataclass(frozen=True)
class AlignOptions:
    """Tuning of the alignment (defaults suit MEMS IMUs with 1-10 Hz GNSS).

    Attributes:
        motion_interval_s: shortest span of one velocity-matching vector [s].
        motion_min_window_s: shortest in-motion alignment window [s].
        motion_max_window_s: longest window [s] (gyro drift grows with it).
        motion_target_sigma_deg: the window stops growing once the predicted yaw 1-sigma is below this.
        observable_sigma_deg: a heading whose 1-sigma exceeds this is reported unobservable.
        unobservable_sigma: yaw 1-sigma reported when the heading is unobservable [rad].
        course_min_speed: slowest horizontal speed whose GNSS course is used (fixed wing, ground) [m/s];
            a window must also be faster than five sigmas of its own speed estimate.
        course_fit_s: length of one course window (a velocity fitted to its fixes) [s].
        course_window_s: farthest a course window may lie from the alignment epoch [s].
        course_sigma_ground_deg: floor of the course-heading 1-sigma of a ground vehicle [deg].
        course_sigma_fixed_wing_deg: likewise for a fixed wing (crab in wind) [deg].
        log_attitude_sigma_deg: roll, pitch, yaw 1-sigma of the log's attitude where it gives none [deg].
        mag_sigma_deg: 1-sigma of a magnetometer heading from disturbances and calibration [deg].
        mag_norm_tolerance: relative deviation of |B| from the geomagnetic model beyond which the
            magnetometer is not used.
        mag_dip_tolerance_deg: likewise for the inclination [deg].
        level_fallback_s: averaging span for roll/pitch when nothing better exists [s].
        static_rotation_deg: largest gyro-integrated rotation of a static log [deg].
        static_speed: largest GNSS speed of a static log [m/s].
    """

    motion_interval_s: float = 1.0
    motion_min_window_s: float = 5.0
    motion_max_window_s: float = 60.0
    motion_target_sigma_deg: float = 1.0
    observable_sigma_deg: float = 10.0
    unobservable_sigma: float = math.pi
    course_min_speed: float = 0.5
    course_fit_s: float = 6.0
    course_window_s: float = 60.0
    course_sigma_ground_deg: float = 2.0
    course_sigma_fixed_wing_deg: float = 8.0
    log_attitude_sigma_deg: tuple[float, float, float] = (1.0, 1.0, 5.0)
    mag_sigma_deg: float = 5.0
    mag_norm_tolerance: float = 0.25
    mag_dip_tolerance_deg: float = 10.0
    level_fallback_s: float = 2.0
    static_rotation_deg: float = 10.0
    static_speed: float = 0.3


@dataclass(frozen=True)
class Alignment:
    """Initial attitude at one epoch, with its quality.

    Attributes:
        t_s: epoch of the attitude [s] (first IMU epoch; the last with ``at_end``).
        enu_R_body: attitude (3, 3).
        sigma_rpy: 1-sigma of roll, pitch, yaw [rad] (yaw: ``unobservable_sigma`` if unobservable).
        still_span_s: (start, end) of the rest segment used for levelling, or None.
        accel_std: spread of the specific force over the levelling span [m/s^2].
        heading_from: the heading's source (a :class:`HeadingSource` value).
        notes: human-readable quality lines (every source tried, agreement between them).
        tilt_from: roll and pitch's source (a :class:`TiltSource` value).
        static: the whole log is at rest (the solvers apply zero-velocity updates throughout).
        heading_observable: False when no source gave the heading (its yaw is arbitrary).
        motion_window_s: (start, end) of the in-motion alignment window used, or None.
    """

    t_s: float
    enu_R_body: Mat3
    sigma_rpy: Vec3
    still_span_s: tuple[float, float] | None
    accel_std: float
    heading_from: str
    notes: tuple[str, ...] = field(default=())
    tilt_from: str = TiltSource.AVERAGED.value
    static: bool = False
    heading_observable: bool = True
    motion_window_s: tuple[float, float] | None = None

    @property
    def rpy(self) -> Vec3:
        """Roll, pitch, yaw [rad]."""
        return matrix2rpy(self.enu_R_body)

    def summary(self) -> str:
        """One line: sources and sigmas."""
        s = np.degrees(self.sigma_rpy)
        yaw = (
            f"yaw from {self.heading_from} (1-sigma {s[2]:.2f} deg)" if self.heading_observable else "yaw unobservable"
        )
        state = "static; " if self.static else ""
        return f"alignment: {state}roll/pitch from {self.tilt_from} (1-sigma {s[0]:.2f}/{s[1]:.2f} deg), {yaw}"
