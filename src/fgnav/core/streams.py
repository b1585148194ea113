# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Typed sensor streams: what the solvers and calibrations take from a flight.

The importers and the CSV contract produce :class:`fgnav.io.flight.Flight` (pandas tables with
the short on-disk column names of ``docs/formats.md``); :func:`fgnav.io.flight.flight_streams`
converts it once into these frozen dataclasses, so no DataFrame column name reaches the solvers.
Stamps are integer nanoseconds in the flight's time scale (``time_scale``: ``gpst``, ``unix``,
a boot clock ...); :meth:`FlightStreams.t_s` gives the relative solver time in seconds from
``origin_ns``. Field names carry frame and unit (STYLE.md section 2).
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fgnav._typing import Array3, FloatArray


def _check_stamps(name: str, stamp_ns: NDArray[np.int64], *arrays: FloatArray | None) -> None:
    if stamp_ns.ndim != 1:
        raise ValueError(f"{name}.stamp_ns: expected a 1-D array, found shape {stamp_ns.shape}")
    if len(stamp_ns) > 1 and np.any(np.diff(stamp_ns) <= 0):
        raise ValueError(f"{name}.stamp_ns: stamps must increase strictly")
    for a in arrays:
        if a is not None and len(a) != len(stamp_ns):
            raise ValueError(f"{name}: a field has {len(a)} rows for {len(stamp_ns)} stamps")


class ImuStamp(enum.Enum):
    """What an IMU sample's stamp means (``flight.yaml`` key ``imu_stamp``).

    ``interval_end``: the sample is the average over ``(stamp[k-1], stamp[k]]`` (the CSV
    contract; increment-based logs such as i2Nav). ``instantaneous``: the sample is the rate at
    ``stamp[k]`` (ROS ``sensor_msgs/Imu``, MCAP, PX4 ULog, ArduPilot DataFlash): it is the best
    estimate of the average over the interval *centred* on its stamp, so fgnav moves its interval
    end half a sample later (:func:`fgnav.ppk.imu.prepare_imu`); left unhandled that is 5 ms at
    100 Hz, about 5 cm at 10 m/s.
    """

    INTERVAL_END = "interval_end"
    INSTANTANEOUS = "instantaneous"


@dataclass(frozen=True)
class ImuStream:
    """Raw IMU samples in the IMU's own axes (the rig's mounting and intrinsics not applied).

    Attributes:
        stamp_ns: (N,) strictly increasing stamps [ns]; what a stamp means is ``stamp``.
        accel_imu: (N, 3) specific force [m/s^2].
        gyro_imu: (N, 3) angular rate [rad/s].
        stamp: interval-end (a sample covers ``(stamp[k-1], stamp[k]]``) or instantaneous.
    """

    stamp_ns: NDArray[np.int64]
    accel_imu: Array3
    gyro_imu: Array3
    stamp: ImuStamp = ImuStamp.INTERVAL_END

    def __post_init__(self) -> None:
        _check_stamps("ImuStream", self.stamp_ns, self.accel_imu, self.gyro_imu)


@dataclass(frozen=True)
class GnssStream:
    """GNSS antenna fixes.

    Attributes:
        stamp_ns: (N,) strictly increasing stamps [ns].
        lat_deg: (N,) WGS84 latitude [deg].
        lon_deg: (N,) longitude [deg].
        h_m: (N,) ellipsoidal height [m].
        enu_v_ant: (N, 3) antenna velocity in ENU [m/s], or None.
        sigma_enu_p: (N, 3) position 1-sigma [m] (NaN where the source gives none), or None.
        sigma_enu_v: (N, 3) velocity 1-sigma [m/s] (NaN where none), or None.
    """

    stamp_ns: NDArray[np.int64]
    lat_deg: FloatArray
    lon_deg: FloatArray
    h_m: FloatArray
    enu_v_ant: Array3 | None = None
    sigma_enu_p: Array3 | None = None
    sigma_enu_v: Array3 | None = None

    def __post_init__(self) -> None:
        _check_stamps(
            "GnssStream",
            self.stamp_ns,
            self.lat_deg,
            self.lon_deg,
            self.h_m,
            self.enu_v_ant,
            self.sigma_enu_p,
            self.sigma_enu_v,
        )

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass(frozen=True)
class TrackStream:
    """Raw (uncalibrated) range/azimuth/elevation of ground stations of one kind.

    Attributes:
        kind: ``laser`` or ``radar``.
        stamp_ns: (N,) stamps [ns] (increasing per station).
        range_m: (N,) slant range [m].
        azimuth_rad: (N,) azimuth, clockwise from the station frame's +y axis [rad].
        elevation_rad: (N,) elevation above the station frame's x-y plane [rad].
        station: (N,) station id of each row, or None (the rig's only station of that kind).
    """

    kind: str
    stamp_ns: NDArray[np.int64]
    range_m: FloatArray
    azimuth_rad: FloatArray
    elevation_rad: FloatArray
    station: NDArray[np.str_] | None = None

    def __post_init__(self) -> None:
        for a in (self.range_m, self.azimuth_rad, self.elevation_rad, self.station):
            if a is not None and len(a) != len(self.stamp_ns):
                raise ValueError(f"TrackStream({self.kind}): a field has {len(a)} rows for {len(self.stamp_ns)} stamps")

    @property
    def raw_aer(self) -> Array3:
        """(N, 3) range [m], azimuth [rad], elevation [rad]."""
        return np.column_stack([self.range_m, self.azimuth_rad, self.elevation_rad])


@dataclass(frozen=True)
class AttitudeStream:
    """The log's own attitude estimate (valid epochs only).

    Attributes:
        stamp_ns: (N,) stamps [ns].
        enu_q_imu_wxyz: (N, 4) unit quaternions of ``enu_R_imu`` (IMU axes to ENU).
        sigma_rpy: (N, 3) roll/pitch/yaw 1-sigma [rad] (NaN where the log gives none).
    """

    stamp_ns: NDArray[np.int64]
    enu_q_imu_wxyz: FloatArray
    sigma_rpy: FloatArray


@dataclass(frozen=True)
class MagStream:
    """Magnetometer samples in the IMU's axes.

    Attributes:
        stamp_ns: (N,) stamps [ns].
        field_imu_t: (N, 3) magnetic field [T].
    """

    stamp_ns: NDArray[np.int64]
    field_imu_t: Array3


@dataclass(frozen=True)
class HeadingStream:
    """Dual-antenna GNSS heading of the body x axis (ENU: counter-clockwise from east).

    Attributes:
        stamp_ns: (N,) stamps [ns].
        yaw_rad: (N,) heading [rad].
        sigma_yaw_rad: (N,) 1-sigma [rad] (NaN where none).
    """

    stamp_ns: NDArray[np.int64]
    yaw_rad: FloatArray
    sigma_yaw_rad: FloatArray


@dataclass(frozen=True)
class FlightStreams:
    """All streams of one flight on one time base.

    Attributes:
        imu: the IMU stream.
        gnss: GNSS fixes, or None.
        tracks: station tracks by kind (``laser``, ``radar``).
        attitude: the log's own attitude estimate, or None.
        mag: magnetometer, or None.
        heading: dual-antenna heading, or None.
        origin_ns: stamp of relative time 0 [ns].
        time_scale: the stamps' time scale (``gpst``, ``unix``, ``ardupilot-boot`` ...).
        source: where the flight came from (for messages).
        meta: the flight's provenance (``flight.yaml``), read-only.
    """

    imu: ImuStream
    gnss: GnssStream | None
    tracks: dict[str, TrackStream]
    attitude: AttitudeStream | None = None
    mag: MagStream | None = None
    heading: HeadingStream | None = None
    origin_ns: int = 0
    time_scale: str = "unknown"
    source: str = "flight"
    meta: Mapping[str, Any] = field(default_factory=dict)

    def t_s(self, stamp_ns: NDArray[np.int64]) -> FloatArray:
        """Relative solver time [s] of absolute stamps [ns]."""
        out: FloatArray = ((np.asarray(stamp_ns, np.int64) - self.origin_ns) * 1e-9).astype(np.float64, copy=False)
        return out


def cut_rows(stream: Any, keep: np.ndarray) -> Any:
    """A stream dataclass with the rows of ``keep`` (every per-row array field cut alike)."""
    n = len(keep)
    out = {}
    for f in dataclasses.fields(stream):
        v = getattr(stream, f.name)
        out[f.name] = v[keep] if isinstance(v, np.ndarray) and v.ndim >= 1 and len(v) == n else v
    return type(stream)(**out)


def head(streams: FlightStreams, duration_s: float) -> FlightStreams:
    """The first ``duration_s`` of a flight (from its first IMU sample), every stream cut alike.

    Args:
        streams: the flight.
        duration_s: length to keep [s].

    Returns:
        ``streams`` itself when the flight is no longer than that, else the cut flight.
    """
    imu_ns = streams.imu.stamp_ns
    end_ns = int(imu_ns[0]) + int(round(duration_s * 1e9))
    if int(imu_ns[-1]) <= end_ns:
        return streams

    def cut(s: Any) -> Any:
        return None if s is None else cut_rows(s, np.asarray(s.stamp_ns) <= end_ns)

    return dataclasses.replace(
        streams,
        imu=cut(streams.imu),
        gnss=cut(streams.gnss),
        tracks={k: cut(v) for k, v in streams.tracks.items()},
        attitude=cut(streams.attitude),
        mag=cut(streams.mag),
        heading=cut(streams.heading),
    )
