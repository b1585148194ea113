# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The rig schema: frozen dataclasses of every section, SI units inside.

See :mod:`fgnav.rig` for the file layout and the schema history.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fgnav._typing import Array3, Mat3, Vec3
from fgnav.errors import RigError
from fgnav.frames import geodetic2enu

SCHEMA_VERSION = 1
DEG = math.pi / 180.0


class LossKind(enum.Enum):
    """Robust loss of a measurement's noise model."""

    NONE = "none"
    HUBER = "huber"
    CAUCHY = "cauchy"


class VehicleKind(enum.Enum):
    """How the vehicle moves, for the alignment: whether its GNSS course is its heading.

    ``fixed_wing`` and ``ground`` vehicles move nose-first (up to the crab angle of a fixed wing
    in wind, or a car reversing), so their GNSS course is a heading prior; a ``multirotor`` moves
    in any direction, so its course never is.
    """

    MULTIROTOR = "multirotor"
    FIXED_WING = "fixed_wing"
    GROUND = "ground"


@dataclass(frozen=True)
class InitialAttitude:
    """The attitude the user knows at the first IMU epoch (rig ``initial_attitude``).

    Attributes:
        rpy: roll, pitch, yaw [rad] of ``enu_R_body`` (Z-Y-X, yaw counter-clockwise from east);
            NaN where not given (for example only the heading).
        sigma_rpy: their 1-sigma [rad] (NaN where not given).
    """

    rpy: tuple[float, float, float]
    sigma_rpy: tuple[float, float, float]

    @property
    def has_tilt(self) -> bool:
        """Whether roll and pitch are given."""
        return bool(np.isfinite(self.rpy[0]) and np.isfinite(self.rpy[1]))


class StationKind(enum.Enum):
    """Kind of ground station."""

    LASER = "laser"
    RADAR = "radar"


@dataclass(frozen=True)
class RobustLoss:
    """M-estimator applied to a measurement's whitened residual.

    Attributes:
        kind: the loss function.
        threshold: its tuning constant, in sigmas of the whitened residual.
    """

    kind: LossKind = LossKind.HUBER
    threshold: float = 3.0


@dataclass(frozen=True)
class AxisIntrinsics:
    """Deterministic errors of a triad, paper eq. 1-2: ``corrected = T K raw - b``.

    ``T = [[1, 0, 0], [S_yx, 1, 0], [S_zx, S_zy, 1]]`` (lower triangular: the x axis defines the
    sensor frame, y lies in the x-y plane), ``K = diag(scale)``.

    Attributes:
        misalignment: (S_yx, S_zx, S_zy) [-].
        scale: (K_x, K_y, K_z) [-].
        bias: (b_x, b_y, b_z) in the triad's SI unit (m/s^2 or rad/s).
        misalignment_sigma: 1-sigma the calibration left on ``misalignment`` [-] (0: not stated).
        scale_sigma: 1-sigma of ``scale`` [-] (0: not stated).
        bias_sigma: 1-sigma of ``bias`` (same unit as ``bias``; 0: not stated).
    """

    misalignment: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    misalignment_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bias_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def has_sigmas(self) -> bool:
        """Whether any calibration 1-sigma is stated."""
        return any(v > 0 for v in (*self.misalignment_sigma, *self.scale_sigma, *self.bias_sigma))

    @property
    def T(self) -> Mat3:  # noqa: N802 - the paper's symbol
        """Misalignment matrix T (3, 3)."""
        syx, szx, szy = self.misalignment
        return np.array([[1.0, 0.0, 0.0], [syx, 1.0, 0.0], [szx, szy, 1.0]])

    @property
    def TK(self) -> Mat3:  # noqa: N802
        """The product T K (3, 3)."""
        return self.T @ np.diag(self.scale)

    def correct(self, raw: Array3) -> Array3:
        """Apply eq. 1/2 to raw samples (N, 3) and return the corrected samples (N, 3)."""
        # einsum, not ``raw @ TK.T``: an (N, 3) @ (3, 3) product goes through BLAS and is several times slower
        out: Array3 = np.einsum("ij,nj->ni", self.TK, np.asarray(raw, float)) - np.asarray(self.bias)
        return out


@dataclass(frozen=True)
class ImuConfig:
    """IMU mounting, intrinsics and stochastic model.

    Attributes:
        body_R_imu: rotation from the IMU's own axes to the body frame FLU (3, 3).
        accel: accelerometer intrinsics (bias in m/s^2).
        gyro: gyroscope intrinsics (bias in rad/s).
        accelerometer_noise_density: white noise [m/s^2/sqrt(Hz)] (Kalibr's name).
        accelerometer_random_walk: bias random walk [m/s^3/sqrt(Hz)].
        gyroscope_noise_density: white noise [rad/s/sqrt(Hz)].
        gyroscope_random_walk: bias random walk [rad/s^2/sqrt(Hz)].
        accel_bias_sigma: 1-sigma of the residual accelerometer bias left after calibration [m/s^2].
        gyro_bias_sigma: 1-sigma of the residual gyro bias [rad/s].
        earth_rotation: whether the gyros sense the Earth rate (compensated with the local rate).
        time_offset_s: added to the IMU stamps to bring them to the flight's time base [s].
    """

    body_R_imu: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    accel: AxisIntrinsics = AxisIntrinsics()
    gyro: AxisIntrinsics = AxisIntrinsics()
    accelerometer_noise_density: float = 1.4e-3
    accelerometer_random_walk: float = 1.0e-4
    gyroscope_noise_density: float = 1.5e-4
    gyroscope_random_walk: float = 1.0e-6
    accel_bias_sigma: float = 5.0e-3
    gyro_bias_sigma: float = 10.0 * DEG / 3600.0
    earth_rotation: bool = True
    time_offset_s: float = 0.0

    @property
    def R_mount(self) -> Mat3:  # noqa: N802
        """``body_R_imu`` as an array (3, 3)."""
        return np.array(self.body_R_imu, dtype=float)

    def to_body(self, accel_raw: Array3, gyro_raw: Array3) -> tuple[Array3, Array3]:
        """Calibrate raw IMU samples and rotate them into the body frame.

        Args:
            accel_raw: (N, 3) raw specific force in IMU axes [m/s^2].
            gyro_raw: (N, 3) raw angular rate in IMU axes [rad/s].

        Returns:
            ``(accel_body, gyro_body)``, each (N, 3), corrected (eq. 1-2) and in FLU.
        """
        R = self.R_mount
        return np.einsum("ij,nj->ni", R, self.accel.correct(accel_raw)), np.einsum(
            "ij,nj->ni", R, self.gyro.correct(gyro_raw)
        )


@dataclass(frozen=True)
class GnssConfig:
    """GNSS antenna and error model.

    Attributes:
        lever_arm: ``body_p_ant0``, IMU reference point to antenna phase centre in FLU [m].
        sigma_pos: default white position 1-sigma (e, n, u) [m], used where the file has none.
        sigma_vel: default velocity 1-sigma (e, n, u) [m/s].
        sigma_pos_correlated: 1-sigma of a first-order Gauss-Markov error component (e, n, u) [m].
        correlation_time_s: its correlation time [s] (0: no correlated component).
        use_velocity: whether GNSS velocities (when present) are used.
        robust: robust loss on the position factor.
        time_offset_s: added to GNSS stamps [s] (at ``time_drift_epoch_s`` when a drift is set).
        time_drift_ppm: linear clock drift of the GNSS stamps against the IMU clock [1e-6 s/s]: the
            offset added at flight time ``t`` is ``time_offset_s + 1e-6 time_drift_ppm (t - epoch)``.
        time_drift_epoch_s: the epoch of the drift, in the flight's time base (its ``t`` column) [s];
            None: the flight's first IMU sample.
    """

    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sigma_pos: tuple[float, float, float] = (3.0, 3.0, 5.0)
    sigma_vel: tuple[float, float, float] = (0.1, 0.1, 0.1)
    sigma_pos_correlated: tuple[float, float, float] = (0.0, 0.0, 0.0)
    correlation_time_s: float = 0.0
    use_velocity: bool = True
    robust: RobustLoss = RobustLoss(LossKind.HUBER, 3.0)
    time_offset_s: float = 0.0
    time_drift_ppm: float = 0.0
    time_drift_epoch_s: float | None = None


@dataclass(frozen=True)
class Channel:
    """Systematic error of one station channel: ``corrected = scale * raw + bias`` (eq. 5).

    Attributes:
        scale: [-].
        bias: in the channel's SI unit (m or rad).
        sigma_poly: (c0, c1, c2) of the range-dependent 1-sigma of eq. 6,
            ``sigma(rho) = c0 + c1 rho + c2 rho^2`` in the channel's unit, rho in m.
        scale_sigma: 1-sigma the calibration left on ``scale`` [-] (0: not stated, taken as exact).
        bias_sigma: 1-sigma the calibration left on ``bias`` (channel unit; 0: not stated).
    """

    scale: float = 1.0
    bias: float = 0.0
    sigma_poly: tuple[float, float, float] = (1.0, 0.0, 0.0)
    scale_sigma: float = 0.0
    bias_sigma: float = 0.0

    def correct(self, raw: np.ndarray) -> np.ndarray:
        """Apply the channel calibration to raw values."""
        out: np.ndarray = self.scale * np.asarray(raw, float) + self.bias
        return out

    def sigma(self, rho: np.ndarray) -> np.ndarray:
        """Range-dependent 1-sigma (eq. 6) at slant range ``rho`` [m]."""
        c0, c1, c2 = self.sigma_poly
        rho = np.asarray(rho, float)
        out: np.ndarray = c0 + c1 * rho + c2 * rho * rho
        return out


@dataclass(frozen=True)
class Station:
    """A ground station measuring range, azimuth and elevation to a point on the UAV.

    Azimuth is clockwise from the station frame's +y axis, elevation up from its x-y plane.

    Attributes:
        id: name used in the flight's ``station`` column.
        kind: laser or radar.
        position_geodetic: (lat [deg], lon [deg], h [m]) or None.
        position_enu: (e, n, u) [m] in the flight's ENU frame, or None (exactly one is set).
        enu_R_station: orientation of the station frame in ENU (3, 3).
        body_p_target: lever arm of the tracked point (reflector / transponder) in FLU [m].
        range: range channel (bias in m; sigma polynomial in m).
        azimuth: azimuth channel (bias in rad; sigma polynomial in rad).
        elevation: elevation channel (bias in rad; sigma polynomial in rad).
        robust: robust loss applied to the range factor and, separately, to the angle factor.
        time_offset_s: added to this station's stamps [s] (at ``time_drift_epoch_s`` when a drift is set).
        time_drift_ppm: linear clock drift of this station's stamps against the IMU clock [1e-6 s/s]
            (as :class:`GnssConfig`).
        time_drift_epoch_s: the epoch of the drift in the flight's time base [s]; None: the first IMU sample.
    """

    id: str
    kind: StationKind
    position_geodetic: tuple[float, float, float] | None = None
    position_enu: tuple[float, float, float] | None = None
    enu_R_station: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    body_p_target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    range: Channel = Channel(sigma_poly=(0.5, 0.0, 0.0))
    azimuth: Channel = Channel(sigma_poly=(0.05 * DEG, 0.0, 0.0))
    elevation: Channel = Channel(sigma_poly=(0.05 * DEG, 0.0, 0.0))
    robust: RobustLoss = RobustLoss(LossKind.HUBER, 2.5)
    time_offset_s: float = 0.0
    time_drift_ppm: float = 0.0
    time_drift_epoch_s: float | None = None

    def enu_p_station(self, origin: tuple[float, float, float]) -> Vec3:
        """Station position in the ENU frame at ``origin`` (lat°, lon°, h m) [m]."""
        if self.position_enu is not None:
            return np.array(self.position_enu, float)
        assert self.position_geodetic is not None
        lat, lon, h = self.position_geodetic
        enu: Vec3 = geodetic2enu(np.array([lat]), np.array([lon]), np.array([h]), origin)[0]
        return enu

    @property
    def R(self) -> Mat3:  # noqa: N802
        """``enu_R_station`` as an array (3, 3)."""
        return np.array(self.enu_R_station, float)


@dataclass(frozen=True)
class PointOfInterest:
    """A point of the vehicle whose trajectory can be exported (camera, LiDAR, antenna ...).

    Attributes:
        lever_arm: ``body_p_point`` from the IMU reference point, body FLU [m].
        mount_rpy: roll, pitch, yaw [rad] of the point's frame in the body frame
            (``body_R_point = Rz(yaw) Ry(pitch) Rx(roll)``); zeros: the body axes.
    """

    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class NonHolonomic:
    """The non-holonomic constraint of a wheeled ground vehicle (docs/solvers.md).

    A wheel that neither slips nor skids moves along its own heading: at the point between the
    wheels that do not steer (a car's rear axle centre, a skid-steer robot's centre), the body-frame
    velocity across and up is zero up to ``sigma`` (tyre slip, suspension, terrain).

    Attributes:
        enabled: apply it (None: for ``vehicle: ground`` only).
        sigma: 1-sigma of the lateral and vertical body-frame velocity [m/s].
        lever_arm: ``body_p_point``: that point from the IMU, body FLU [m].
        robust: loss of the constraint (slides and skids are its outliers).
    """

    enabled: bool | None = None
    sigma: tuple[float, float] = (0.1, 0.1)
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    robust: RobustLoss = RobustLoss(LossKind.HUBER, 3.0)


@dataclass(frozen=True)
class Rig:
    """The whole sensor rig.

    Attributes:
        origin: ENU origin (lat [deg], lon [deg], h [m]); None: the first GNSS fix.
        imu: IMU section.
        gnss: GNSS section.
        stations: ground stations.
        calibration: free-form notes written by the calibration commands (kept verbatim).
        vehicle: how the vehicle moves (None: not stated; no nose-first assumption is made).
        initial_attitude: the attitude known at the first IMU epoch, or None.
        points_of_interest: named points of the vehicle for ``fgnav export --poi NAME``.
        nonholonomic: the wheeled-vehicle constraint (applied by default for ``vehicle: ground``).
    """

    origin: tuple[float, float, float] | None = None
    imu: ImuConfig = ImuConfig()
    gnss: GnssConfig = GnssConfig()
    stations: tuple[Station, ...] = ()
    calibration: Mapping[str, Any] = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION
    vehicle: VehicleKind | None = None
    initial_attitude: InitialAttitude | None = None
    points_of_interest: Mapping[str, PointOfInterest] = field(default_factory=dict)
    nonholonomic: NonHolonomic = NonHolonomic()

    @property
    def uses_nonholonomic(self) -> bool:
        """Whether the solvers apply the non-holonomic constraint (stated, or a ground vehicle)."""
        if self.nonholonomic.enabled is not None:
            return self.nonholonomic.enabled
        return self.vehicle is VehicleKind.GROUND

    @classmethod
    def load(cls, path: str | Path) -> Rig:
        """Read and validate a rig file (:func:`fgnav.rig.load_rig`)."""
        from fgnav.rig.parse import load_rig

        return load_rig(path)

    def save(self, path: str | Path, *, overwrite: bool = True, backup: bool = False) -> Path:
        """Write the rig as YAML atomically (:func:`fgnav.rig.save_rig`)."""
        from fgnav.rig.write import save_rig

        return save_rig(self, path, overwrite=overwrite, backup=backup)

    def station(self, station_id: str) -> Station:
        """The station named ``station_id``.

        Raises:
            RigError: if the rig has no such station.
        """
        for s in self.stations:
            if s.id == station_id:
                return s
        raise RigError(f"the rig has no station {station_id!r} (it has {[s.id for s in self.stations]})")

    def stations_of(self, kind: StationKind) -> tuple[Station, ...]:
        """All stations of one kind."""
        return tuple(s for s in self.stations if s.kind is kind)
