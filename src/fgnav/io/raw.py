# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""What a format reader hands to :mod:`fgnav.io.normalize`: raw streams with integer stamps.

Every reader (bag, MCAP, ULog, DataFlash, RTKLIB, text) produces a :class:`RawLog`. Its streams
are already in the contract's frames (FLU body, ENU velocity) and carry the contract's column
names, but stamps are still absolute integers in the source's time scale, and units, order,
duplicates and sigmas are not checked yet: that is the job of :func:`fgnav.io.normalize.normalize`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray


class Role(enum.Enum):
    """What a topic or log message feeds in the flight."""

    IMU = "imu"
    GNSS = "gnss"
    GNSS_VEL = "gnss_vel"
    LASER = "laser"
    RADAR = "radar"
    ATTITUDE = "attitude"
    MAG = "mag"
    HEADING = "heading"
    EVENT = "event"
    """Camera triggers and other time marks (``t`` plus optional ``seq``)."""


class StampSource(enum.Enum):
    """Which stamp of a bag/MCAP message is the measurement time."""

    HEADER = "header"
    RECEIVE = "receive"


class AccelUnit(enum.Enum):
    """Unit of specific force in a source; AUTO detects it from a static segment."""

    AUTO = "auto"
    MPS2 = "m/s^2"
    G = "g"


class GyroUnit(enum.Enum):
    """Unit of angular rate in a source; AUTO detects it from the rate's magnitude."""

    AUTO = "auto"
    RADPS = "rad/s"
    DEGPS = "deg/s"


@dataclass(frozen=True)
class TrackMapping:
    """How one topic carries laser/radar range, azimuth and elevation.

    Attributes:
        range_field: dotted field path of the range [m] in the message (e.g. ``point.x``).
        azimuth_field: field path of the azimuth (clockwise from the station's +y axis).
        elevation_field: field path of the elevation (up from the station's horizontal plane).
        angles_deg: True if the angles are in degrees (else radians).
        station: station id written to the ``station`` column, or None.
    """

    range_field: str = "range"
    azimuth_field: str = "azimuth"
    elevation_field: str = "elevation"
    angles_deg: bool = False
    station: str | None = None


POINT_MAPPING = {
    "geometry_msgs/PointStamped": TrackMapping("point.x", "point.y", "point.z"),
    "geometry_msgs/Vector3Stamped": TrackMapping("vector.x", "vector.y", "vector.z"),
}
"""Default mapping of the two generic stamped 3-vectors: x = range, y = azimuth, z = elevation."""


@dataclass(frozen=True)
class TopicInfo:
    """One topic (bag/MCAP) or message type (ULog/DataFlash) of a log, for ``fgnav inspect``.

    Attributes:
        name: topic or message name.
        msgtype: message type (``sensor_msgs/Imu`` ...).
        stamps_ns: (N,) int64 log/receive stamps in the log's time scale [ns].
        role: the stream it feeds, or None if fgnav does not use it.
        count: message count when the stamps were not read (DataFlash types fgnav skips).
    """

    name: str
    msgtype: str
    stamps_ns: NDArray[np.int64]
    role: Role | None = None
    count: int | None = None


@dataclass
class RawStream:
    """One stream as read from the source, before normalization.

    Attributes:
        role: which flight stream it feeds.
        source: topic or message name it came from.
        msgtype: message type.
        data: columns; ``stamp_ns`` (int64, header stamp when there is one), optional
            ``recv_ns`` (int64 receive/log stamp), ``msg_index`` (index within the topic) and
            the contract's value columns.
        accel_unit / gyro_unit: what the source declares (IMU only).
        notes: conversions already applied by the reader, for the provenance.
    """

    role: Role
    source: str
    msgtype: str
    data: pd.DataFrame
    accel_unit: AccelUnit = AccelUnit.MPS2
    gyro_unit: GyroUnit = GyroUnit.RADPS
    notes: list[str] = field(default_factory=list)


@dataclass
class RawLog:
    """Everything a reader found in one log.

    Attributes:
        path: the log (file or ROS 2 bag folder).
        format: short format name (``ros1-bag``, ``mcap`` ...).
        time_scale: what the integer stamps count (``unix``, ``gpst``, ``px4-boot`` ...).
        streams: the streams fgnav uses.
        topics: every topic or message type in the log.
        partial: why the log was read only in part (``allow_partial``), else None.
        notes: reader-level remarks for the provenance.
        extra: further provenance (e.g. the RTKLIB tag header).
        imu_stamp: what the IMU stamps mean, ``interval_end`` (a sample averages the interval
            ending at its stamp) or ``instantaneous`` (:class:`fgnav.core.streams.ImuStamp`).
        warnings: reader-level warnings (damage found and dropped), copied to the flight's warnings.
    """

    path: str
    format: str
    time_scale: str
    streams: list[RawStream] = field(default_factory=list)
    topics: list[TopicInfo] = field(default_factory=list)
    partial: str | None = None
    notes: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    imu_stamp: str = "interval_end"
    warnings: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class ImportOptions:
    """Options shared by every reader (keyword-only in the public functions).

    Attributes:
        topics: role -> topic (or message name) overrides, e.g. ``{Role.IMU: "/mavros/imu/data_raw"}``.
        tracks: topic -> :class:`TrackMapping` for laser/radar topics.
        stamp: header stamp (default) or receive/log time.
        accel_unit / gyro_unit: force the IMU units (AUTO: trust the format, check a static segment).
        allow_partial: keep what could be read from a truncated or corrupt log.
        columns: CSV column map ``canonical -> column in the file`` (text readers only).
        time_unit_s: CSV time column unit in seconds (1e-3 for ms ticks).
        imu_instance: which instance of a multi-IMU ULog/DataFlash log.
        max_gap_s: a stamp difference above this (and above 5 median intervals) is a gap.
        local_origin: ``(lat [deg], lon [deg], h [m])`` of the frame of positions given as local
            ``x, y, z`` east, north, up [m] in a text log (a survey or motion-capture frame, the
            KITTI "GPS" of gtsam's example data); they are converted to WGS84 ``lat, lon, h``.
    """

    topics: dict[Role, str] = field(default_factory=dict)
    tracks: dict[str, TrackMapping] = field(default_factory=dict)
    stamp: StampSource = StampSource.HEADER
    accel_unit: AccelUnit = AccelUnit.AUTO
    gyro_unit: GyroUnit = GyroUnit.AUTO
    allow_partial: bool = False
    columns: dict[str, str] = field(default_factory=dict)
    time_unit_s: float = 1.0
    imu_instance: int = 0
    max_gap_s: float = 0.5
    local_origin: tuple[float, float, float] | None = None


def norm_msgtype(msgtype: str) -> str:
    """``sensor_msgs/msg/Imu`` and ``sensor_msgs::msg::Imu`` -> ``sensor_msgs/Imu``."""
    parts = msgtype.replace("::", "/").split("/")
    parts = [p for p in parts if p and p != "msg"]
    return "/".join(parts)
