# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Small valid logs of every format fgnav reads, optionally with a fault built in.

The content is one short made-up recording (:func:`seed_data`): 6 s of IMU at 50 Hz (2 s at
rest, then a turn peaking at 0.8 rad/s), 1 Hz GNSS fixes with velocity and sigmas near 47 N 8 E,
a 5 Hz laser and a 2 Hz radar track. It is not a consistent trajectory (the readers do not
check kinematics), but every value is plausible, so a fault applied to it by :func:`apply_fault`
(NaN rows, duplicated or backward stamps, g instead of m/s^2, deg/s, radians, ms ...) is the
only thing wrong with the file. Each ``write_*`` function writes the same content in one format
through the format's own library where one exists (rosbags, mcap) and by its published layout
otherwise (ULog, DataFlash, RTKLIB, i2Nav), so the files are real inputs for the readers.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

G0 = 9.80665
T0_UNIX_NS = 1_700_000_000_000_000_000
"""Absolute start of the bag/MCAP seeds (unix ns)."""
BOOT0_US = 10_000_000
"""Boot time of the first ULog/DataFlash sample [us]."""
GPST0_NS = (1_384_000_000 + 315_964_800) * 1_000_000_000
"""GPST calendar time of the RTKLIB seeds [ns since 1970 in the GPS calendar]."""
SOW0 = 456_250.0
"""GPS seconds of week of the i2Nav seeds."""


@dataclass(frozen=True)
class SeedData:
    """Streams in the contract's columns and units, ``t`` relative to the start [s].

    Attributes:
        imu: ``t, ax, ay, az, wx, wy, wz``.
        gnss: ``t, lat, lon, h, ve, vn, vu, std_e, std_n, std_u`` (may be empty).
        laser: ``t, range, azimuth, elevation, station``.
        radar: as ``laser``.
    """

    imu: pd.DataFrame
    gnss: pd.DataFrame
    laser: pd.DataFrame
    radar: pd.DataFrame


def _rows(df: pd.DataFrame) -> Iterator[Any]:
    """The table's rows as named tuples (``r.t``, ``r.lat`` ...).

    Typed ``Any``: a row's fields are the columns' values, all numbers in the seed tables, which
    the pandas stubs cannot tell from the other scalars a column may hold.
    """
    return iter(df.itertuples())


def seed_data(*, rate_hz: float = 50.0, duration_s: float = 6.0, seed: int = 1) -> SeedData:
    """The recording every seed file holds (module docstring)."""
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(1, int(round(duration_s * rate_hz)) + 1) / rate_hz, 9)
    turn = np.clip((t - 2.0) / 4.0, 0.0, 1.0)
    wz = 0.8 * np.sin(np.pi * turn)
    imu = pd.DataFrame(
        {
            "t": t,
            "ax": 0.3 * np.sin(np.pi * turn) + rng.normal(0, 0.02, len(t)),
            "ay": 2.0 * np.sin(np.pi * turn) + rng.normal(0, 0.02, len(t)),
            "az": 9.81 + rng.normal(0, 0.02, len(t)),
            "wx": rng.normal(0, 0.002, len(t)),
            "wy": rng.normal(0, 0.002, len(t)),
            "wz": wz + rng.normal(0, 0.002, len(t)),
        }
    )
    tg = np.arange(1.0, math.floor(duration_s) + 1.0)
    gnss = pd.DataFrame(
        {
            "t": tg,
            "lat": 47.0 + 3e-5 * tg,
            "lon": 8.0 + 4e-5 * tg,
            "h": 500.0 + 0.1 * tg,
            "ve": np.full(len(tg), 3.0),
            "vn": np.full(len(tg), 3.3),
            "vu": np.full(len(tg), 0.1),
            "std_e": np.full(len(tg), 0.5),
            "std_n": np.full(len(tg), 0.5),
            "std_u": np.full(len(tg), 1.0),
        }
    )

    def track(rate: float, phase: float, rng0: float, sid: str) -> pd.DataFrame:
        tt = np.round(np.arange(phase, duration_s - 0.1, 1.0 / rate), 9)
        return pd.DataFrame(
            {
                "t": tt,
                "range": rng0 + 5.0 * tt,
                "azimuth": 0.5 + 0.01 * tt,
                "elevation": 0.2 + 0.005 * tt,
                "station": sid,
            }
        )

    return SeedData(imu, gnss, track(5.0, 0.013, 400.0, "laser1"), track(2.0, 0.037, 900.0, "radar1"))


# ---- faults -------------------------------------------------------------------------------

FAULTS: dict[str, bool] = {
    "none": False,
    "imu_nan": True,
    "imu_inf": True,
    "imu_huge": True,
    "imu_dup_rows": True,
    "imu_backward": True,
    "imu_time_jump": True,
    "imu_accel_g": True,
    "imu_gyro_degps": True,
    "imu_time_ms": True,
    "imu_single_row": True,
    "gnss_nan": True,
    "gnss_time_ms": True,
    "gnss_radians": True,
    "gnss_clock_offset": True,
    "gnss_zero_sigma": True,
    "gnss_negative_sigma": True,
    "gnss_huge_sigma": True,
    "gnss_absurd_height": True,
    "gnss_jump": True,
    "gnss_dup_rows": True,
    "gnss_empty": False,
    "track_negative_range": True,
    "track_angles_deg": True,
}
"""Fault name -> whether a reader must report it (an error, or a warning with the damage dropped)."""


def apply_fault(data: SeedData, fault: str, rng: np.random.Generator) -> SeedData:
    """Build one fault of :data:`FAULTS` into the recording.

    Args:
        data: the clean recording.
        fault: a key of :data:`FAULTS`.
        rng: where rows are chosen.
    """
    imu, gnss, laser, radar = (d.copy() for d in (data.imu, data.gnss, data.laser, data.radar))
    n, m = len(imu), len(gnss)
    i = int(rng.integers(n // 4, 3 * n // 4))
    j = int(rng.integers(1, m - 1)) if m > 2 else 0
    col = str(rng.choice(["ax", "ay", "az", "wx", "wy", "wz"]))
    if fault == "imu_nan":
        imu.loc[i, col] = np.nan
    elif fault == "imu_inf":
        imu.loc[i, col] = np.inf
    elif fault == "imu_huge":
        imu.loc[i, col] = 1e30
    elif fault == "imu_dup_rows":
        rows = rng.choice(n, max(1, n // 100), replace=False)
        imu = pd.concat([imu, imu.iloc[rows]]).sort_values("t", kind="stable").reset_index(drop=True)
    elif fault == "imu_backward":
        imu.loc[[i, i + 1], "t"] = imu.loc[[i + 1, i], "t"].to_numpy()
    elif fault == "imu_time_jump":
        imu.loc[i, "t"] = imu["t"].loc[i] + 1e6
    elif fault == "imu_accel_g":
        imu[["ax", "ay", "az"]] = imu[["ax", "ay", "az"]] / G0
    elif fault == "imu_gyro_degps":
        imu[["wx", "wy", "wz"]] = np.degrees(imu[["wx", "wy", "wz"]])
    elif fault == "imu_time_ms":
        imu["t"] = imu["t"] * 1000.0
    elif fault == "imu_single_row":
        imu = imu.iloc[:1].copy()
    elif fault == "gnss_nan":
        gnss.loc[j, str(rng.choice(["lat", "lon", "h"]))] = np.nan
    elif fault == "gnss_time_ms":
        gnss["t"] = gnss["t"] * 1000.0
    elif fault == "gnss_radians":
        gnss["lat"], gnss["lon"] = np.radians(gnss["lat"]), np.radians(gnss["lon"])
    elif fault == "gnss_clock_offset":
        gnss["t"] = gnss["t"] + 1e5
    elif fault == "gnss_zero_sigma":
        gnss.loc[j, "std_e"] = 0.0
    elif fault == "gnss_negative_sigma":
        gnss.loc[j, "std_e"] = -0.5
    elif fault == "gnss_huge_sigma":
        gnss.loc[j, "std_u"] = 1e9
    elif fault == "gnss_absurd_height":
        gnss.loc[j, "h"] = 1e7
    elif fault == "gnss_jump":
        gnss.loc[j, "lat"] = gnss["lat"].loc[j] + 27.0
    elif fault == "gnss_dup_rows":
        gnss = pd.concat([gnss, gnss.iloc[[j]]]).sort_values("t", kind="stable").reset_index(drop=True)
    elif fault == "gnss_empty":
        gnss = gnss.iloc[:0].copy()
    elif fault == "track_negative_range":
        k = int(rng.integers(1, len(laser) - 1))
        laser.loc[k, "range"] = -abs(float(laser["range"].loc[k]))
    elif fault == "track_angles_deg":
        laser[["azimuth", "elevation"]] = np.degrees(laser[["azimuth", "elevation"]])
    elif fault != "none":
        raise ValueError(f"unknown fault {fault!r}")
    return SeedData(imu.reset_index(drop=True), gnss.reset_index(drop=True), laser, radar)


# ---- text formats -------------------------------------------------------------------------


def _csv(df: pd.DataFrame, path: Path) -> None:
    df.to_csv(path, index=False, float_format="%.10g")


def write_flight_folder(data: SeedData, folder: Path) -> Path:
    """The CSV contract (``docs/formats.md``): imu, gnss, laser, radar CSV files."""
    folder.mkdir(parents=True, exist_ok=True)
    _csv(data.imu, folder / "imu.csv")
    if len(data.gnss):
        _csv(data.gnss, folder / "gnss.csv")
    _csv(data.laser, folder / "laser.csv")
    _csv(data.radar, folder / "radar.csv")
    return folder


MAPPED_COLUMNS = {
    "t": "Time (s)",
    "ax": "AccX",
    "ay": "AccY",
    "az": "AccZ",
    "wx": "RateX",
    "wy": "RateY",
    "wz": "RateZ",
}
"""The column map of :func:`write_mapped_csv` (canonical -> file column)."""


LOCAL_ORIGIN = (47.0, 8.0, 480.0)
"""Geodetic origin of the local frame of :func:`write_local_positions` (near the seed's fixes)."""


def write_local_positions(data: SeedData, folder: Path) -> tuple[Path, Path]:
    """An IMU CSV and positions as local ``Time,X,Y,Z`` about :data:`LOCAL_ORIGIN`.

    East, north, up, as gtsam's KITTI example data gives them (read with ``--local-origin``).
    """
    from fgnav.frames import geodetic2enu

    folder.mkdir(parents=True, exist_ok=True)
    ip, pp = folder / "imu.csv", folder / "pos.csv"
    _csv(data.imu, ip)
    g = data.gnss
    enu = geodetic2enu(g["lat"].to_numpy(float), g["lon"].to_numpy(float), g["h"].to_numpy(float), LOCAL_ORIGIN)
    pos = pd.DataFrame({"Time": g["t"].to_numpy(float), "X": enu[:, 0], "Y": enu[:, 1], "Z": enu[:, 2]})
    pos.to_csv(pp, index=False, float_format="%.6f")
    return ip, pp


def write_mapped_csv(data: SeedData, path: Path) -> Path:
    """An IMU CSV with the user's own column names (read with ``--columns``, :data:`MAPPED_COLUMNS`)."""
    df = data.imu.rename(columns=MAPPED_COLUMNS)
    df.insert(1, "Temp", 25.0)
    _csv(df, path)
    return path


def write_i2nav(data: SeedData, folder: Path) -> tuple[Path, Path]:
    """i2Nav IMU increments (sow, dtheta, dv, FRD) and 7-column GNSS text files."""
    folder.mkdir(parents=True, exist_ok=True)
    imu = data.imu
    t = imu["t"].to_numpy()
    dt = np.diff(t, prepend=t[0] - (np.median(np.diff(t)) if len(t) > 1 else 0.02))
    frd = np.array([1.0, -1.0, -1.0])
    gyro = imu[["wx", "wy", "wz"]].to_numpy() * frd
    acc = imu[["ax", "ay", "az"]].to_numpy() * frd
    rows = np.column_stack([SOW0 + t, gyro * dt[:, None], acc * dt[:, None]])
    ip, gp = folder / "imu.txt", folder / "gnss.txt"
    np.savetxt(ip, rows, fmt="%.9f")
    g = data.gnss
    grows = np.column_stack([SOW0 + g["t"], g["lat"], g["lon"], g["h"], g["std_n"], g["std_e"], g["std_u"]]).reshape(
        -1, 7
    )
    np.savetxt(gp, grows, fmt="%.9f")
    return ip, gp


def write_rtklib(data: SeedData, folder: Path) -> tuple[Path, Path, Path]:
    """An rtklibexplorer IMU CSV (g, deg/s, ms ticks) with its ``.tag`` file, and a ``.pos``."""
    folder.mkdir(parents=True, exist_ok=True)
    imu = data.imu
    tick0 = 261_906
    # the first and last lines are dropped as partial by the reader: pad one line at each end
    t = imu["t"].to_numpy()
    ticks = np.concatenate([[t[0] - 0.02], t, [t[-1] + 0.02]]) * 1000.0 + tick0
    acc = imu[["ax", "ay", "az"]].to_numpy() / G0
    gyr = np.degrees(imu[["wx", "wy", "wz"]].to_numpy())
    acc = np.vstack([acc[:1], acc, acc[-1:]])
    gyr = np.vstack([gyr[:1], gyr, gyr[-1:]])
    ip = folder / "imu.csv"
    with open(ip, "w", encoding="ascii") as fh:
        for a, w, k in zip(acc, gyr, ticks, strict=True):
            fh.write(f"{a[0]:.5f},{a[1]:.5f},{a[2]:.5f},{w[0]:.4f},{w[1]:.4f},{w[2]:.4f},{k:.0f}\n")
    start_ns = GPST0_NS + int(round(t[0] * 1e9))
    # the reader maps the kept lines' tick span onto the tag span: make them equal
    span_ms = (ticks[-2] - ticks[1]) if len(ticks) > 3 else 0.0
    recs = np.array([[0, 0], [int(span_ms // 2), 1000], [int(span_ms), 2000]], dtype="<u4")
    head = b"TIMETAG RTKLIB demo5".ljust(60, b"\0")
    body = struct.pack("<IId", tick0, start_ns // 1_000_000_000, (start_ns % 1_000_000_000) / 1e9)
    (folder / "imu.csv.tag").write_bytes(head + body + recs.tobytes())
    g = data.gnss
    pp = folder / "gnss.pos"
    lines = [
        "% program   : RTKLIB ver.demo5",
        "% (lat/lon/height=WGS84/ellipsoidal,Q=1:fix,2:float,3:sbas,4:dgps,5:single,6:ppp,ns=# of satellites)",
        "%  GPST                  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)"
        "  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio    vn(m/s)    ve(m/s)    vu(m/s)      sdvn     sdve     sdvu"
        "    sdvne    sdveu    sdvun",
    ]
    for r in _rows(g):
        ns = GPST0_NS + int(round(r.t * 1e9))
        stamp = pd.Timestamp(ns, unit="ns").strftime("%Y/%m/%d %H:%M:%S.%f")[:-3]
        lines.append(
            f"{stamp}   {r.lat:14.9f} {r.lon:14.9f} {r.h:10.4f}   1  12 {r.std_n:8.4f} {r.std_e:8.4f} "
            f"{r.std_u:8.4f}   0.0000   0.0000   0.0000   0.00    0.0 {r.vn:10.5f} {r.ve:10.5f} {r.vu:10.5f}"
            f"   0.0200   0.0200   0.0200   0.0000   0.0000   0.0000"
        )
    pp.write_text("\n".join(lines) + "\n", encoding="ascii")
    return ip, ip.with_name("imu.csv.tag"), pp


# ---- ROS bags and MCAP --------------------------------------------------------------------


def _log_order(t: pd.Series) -> np.ndarray:
    """Log (receive) times [ns from the start] that follow the rows' order, whatever their stamps.

    A logger writes messages as they arrive, so a backward or repeated stamp shows up in log order;
    the running maximum of the stamps plus 1 us per row keeps that order (and makes log times distinct).
    """
    v = np.nan_to_num(t.to_numpy(float), nan=0.0, posinf=0.0, neginf=0.0)
    out: np.ndarray = np.round(np.maximum.accumulate(v) * 1e9).astype(np.int64) + np.arange(len(v)) * 1000
    return out


def _ros_items(data: SeedData, ts: Any, *, ros1: bool) -> list[tuple[str, str, int, Any]]:
    """``(topic, msgtype, log_ns, message)`` of the recording, in log order."""

    def stamp(ns: int) -> Any:
        return ts.types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def header(ns: int, frame: str) -> Any:
        H = ts.types["std_msgs/msg/Header"]
        return H(seq=0, stamp=stamp(ns), frame_id=frame) if ros1 else H(stamp=stamp(ns), frame_id=frame)

    V3 = ts.types["geometry_msgs/msg/Vector3"]
    Q = ts.types["geometry_msgs/msg/Quaternion"]
    items: list[tuple[str, str, int, Any]] = []
    log_imu, log_gnss, log_laser = (_log_order(df["t"]) for df in (data.imu, data.gnss, data.laser))
    for k, r in enumerate(_rows(data.imu)):
        ns = T0_UNIX_NS + int(round(r.t * 1e9)) if math.isfinite(r.t) else T0_UNIX_NS
        msg = ts.types["sensor_msgs/msg/Imu"](
            header=header(ns, "imu_link"),
            orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.zeros(9),
            angular_velocity=V3(x=float(r.wx), y=float(r.wy), z=float(r.wz)),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=V3(x=float(r.ax), y=float(r.ay), z=float(r.az)),
            linear_acceleration_covariance=np.zeros(9),
        )
        items.append(("/imu/data_raw", "sensor_msgs/msg/Imu", T0_UNIX_NS + int(log_imu[k]) + 1000, msg))
    St = ts.types["sensor_msgs/msg/NavSatStatus"]
    for k, r in enumerate(_rows(data.gnss)):
        ns = T0_UNIX_NS + int(round(r.t * 1e9))
        cov = np.zeros(9)
        cov[[0, 4, 8]] = np.sign([r.std_e, r.std_n, r.std_u]) * np.square([r.std_e, r.std_n, r.std_u])
        msg = ts.types["sensor_msgs/msg/NavSatFix"](
            header=header(ns, "gps"),
            status=St(status=0, service=1),
            latitude=float(r.lat),
            longitude=float(r.lon),
            altitude=float(r.h),
            position_covariance=cov,
            position_covariance_type=2,
        )
        items.append(("/fix", "sensor_msgs/msg/NavSatFix", T0_UNIX_NS + int(log_gnss[k]) + 2000, msg))
    P = ts.types["geometry_msgs/msg/Point"]
    for k, r in enumerate(_rows(data.laser)):
        ns = T0_UNIX_NS + int(round(r.t * 1e9))
        msg = ts.types["geometry_msgs/msg/PointStamped"](
            header=header(ns, "station"), point=P(x=float(r.range), y=float(r.azimuth), z=float(r.elevation))
        )
        items.append(("/laser/aer", "geometry_msgs/msg/PointStamped", T0_UNIX_NS + int(log_laser[k]) + 3000, msg))
    items.sort(key=lambda it: it[2])
    return items


TRACK_TOPIC = "/laser/aer"
"""The laser topic of the bag/MCAP seeds (a ``PointStamped``: pass ``--track /laser/aer``)."""


def write_ros1_bag(data: SeedData, path: Path) -> Path:
    """A ROS 1 bag (rosbags' writer, bz2 chunks) with Imu, NavSatFix and a PointStamped track."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    w = Writer(path)
    w.set_compression(Writer.CompressionFormat.BZ2)
    with w:
        conns: dict[str, Any] = {}
        for topic, msgtype, ns, msg in _ros_items(data, ts, ros1=True):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts)
            w.write(conns[topic], ns, ts.serialize_ros1(msg, msgtype))
    return path


def write_ros2_bag(data: SeedData, folder: Path, *, storage: str = "sqlite3") -> Path:
    """A ROS 2 bag folder (``sqlite3`` or ``mcap`` storage) of the recording."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(folder, version=9, storage_plugin=plugin) as w:
        conns: dict[str, Any] = {}
        for topic, msgtype, ns, msg in _ros_items(data, ts, ros1=False):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts)
            w.write(conns[topic], ns, ts.serialize_cdr(msg, msgtype))
    return folder


def write_mcap(data: SeedData, path: Path, *, chunk_size: int = 4096) -> Path:
    """An MCAP file (ROS 2 CDR, small zstd chunks so a cut or a flip hits the chunk index) of the recording."""
    from mcap.writer import CompressionType, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="fgnav.testing")
        chans: dict[str, int] = {}
        for seq, (topic, msgtype, ns, msg) in enumerate(_ros_items(data, ts, ros1=False)):
            if topic not in chans:
                text, _ = ts.generate_msgdef(msgtype, ros_version=2)
                sid = w.register_schema(msgtype, "ros2msg", text.encode())
                chans[topic] = w.register_channel(topic, "cdr", sid)
            w.add_message(chans[topic], ns, bytes(ts.serialize_cdr(msg, msgtype)), ns, seq)
        w.finish()  # type: ignore[no-untyped-call]  # mcap's Writer.finish has no annotations
    return path


# ---- PX4 ULog -----------------------------------------------------------------------------

_ULOG_FORMATS = {
    "sensor_combined": [
        ("uint64_t", "timestamp"),
        ("float[3]", "gyro_rad"),
        ("uint32_t", "gyro_integral_dt"),
        ("int32_t", "accelerometer_timestamp_relative"),
        ("float[3]", "accelerometer_m_s2"),
        ("uint32_t", "accelerometer_integral_dt"),
        ("uint8_t", "accelerometer_clipping"),
        ("uint8_t[3]", "_padding0"),
    ],
    "vehicle_gps_position": [
        ("uint64_t", "timestamp"),
        ("uint64_t", "time_utc_usec"),
        ("int32_t", "lat"),
        ("int32_t", "lon"),
        ("int32_t", "alt"),
        ("int32_t", "alt_ellipsoid"),
        ("float", "s_variance_m_s"),
        ("float", "eph"),
        ("float", "epv"),
        ("float", "vel_n_m_s"),
        ("float", "vel_e_m_s"),
        ("float", "vel_d_m_s"),
        ("uint8_t", "fix_type"),
        ("bool", "vel_ned_valid"),
        ("uint8_t", "satellites_used"),
        ("uint8_t", "_padding0"),
    ],
}


def _ulog_msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(data: SeedData, path: Path) -> Path:
    """A PX4 ULog (format version 1) with ``sensor_combined`` and ``vehicle_gps_position``.

    As the PX4 logger does, trailing padding fields are not written in data messages.

    Layout per the ULog specification: 16-byte header, flag bits, format, info and
    add-logged-message definitions, then data messages in time order (body FRD).
    """
    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", BOOT0_US))
    out += _ulog_msg(b"B", bytes(16) + bytes(24))
    for name, fields in _ULOG_FORMATS.items():
        spec = name + ":" + "".join(f"{t} {n};" for t, n in fields)
        out += _ulog_msg(b"F", spec.encode())
    key = b"char[8] sys_name"
    out += _ulog_msg(b"I", bytes([len(key)]) + key + b"fgnavsim")
    out += _ulog_msg(b"A", struct.pack("<BH", 0, 0) + b"sensor_combined")
    out += _ulog_msg(b"A", struct.pack("<BH", 0, 1) + b"vehicle_gps_position")
    recs: list[tuple[float, int, bytes]] = []
    order_imu, order_gnss = _log_order(data.imu["t"]), _log_order(data.gnss["t"])
    for k, r in enumerate(_rows(data.imu)):
        us = BOOT0_US + int(round(r.t * 1e6)) if math.isfinite(r.t) else BOOT0_US
        body = struct.pack("<Q3fIi3fIB", us, r.wx, -r.wy, -r.wz, 20000, 0, r.ax, -r.ay, -r.az, 20000, 0)
        recs.append((order_imu[k], 0, body))
    for k, r in enumerate(_rows(data.gnss)):
        us = BOOT0_US + int(round(r.t * 1e6))
        lat, lon = (
            int(np.clip(np.round(v * 1e7), -(2**31), 2**31 - 1)) if math.isfinite(v) else 0 for v in (r.lat, r.lon)
        )
        alt = int(np.clip(np.round(r.h * 1e3), -(2**31), 2**31 - 1)) if math.isfinite(r.h) else 0
        body = struct.pack(
            "<QQiiiiffffffBBB",
            us,
            1_700_000_000_000_000 + us,
            lat,
            lon,
            alt - 48_000,
            alt,
            0.05,
            r.std_e,
            r.std_u,
            r.vn,
            r.ve,
            -r.vu,
            3,
            1,
            12,
        )
        recs.append((order_gnss[k], 1, body))
    recs.sort(key=lambda x: x[0])
    for _, msg_id, body in recs:
        out += _ulog_msg(b"D", struct.pack("<H", msg_id) + body)
    path.write_bytes(bytes(out))
    return path


def ulog_message_ends(raw: bytes) -> set[int]:
    """Byte offsets where a ULog message ends (a cut there leaves a complete, shorter file)."""
    ends = {16}
    off = 16
    while off + 3 <= len(raw):
        size = struct.unpack_from("<H", raw, off)[0]
        off += 3 + size
        if off > len(raw):
            break
        ends.add(off)
    return ends


# ---- ArduPilot DataFlash ------------------------------------------------------------------

_DF = {
    # name: (type id, struct format, DataFlash format string, columns)
    "IMU": (0x81, "<QBffffff", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ"),
    "GPS": (0x82, "<QBBIHBiiifff", "QBBIHBLLefff", "TimeUS,I,Status,GMS,GWk,NSats,Lat,Lng,Alt,Spd,GCrs,VZ"),
    "GPA": (0x83, "<QBffff", "QBffff", "TimeUS,I,HAcc,VAcc,SAcc,Und"),
}


def _df_record(kind: int, payload: bytes) -> bytes:
    return bytes([0xA3, 0x95, kind]) + payload


def write_dataflash(data: SeedData, path: Path) -> Path:
    """An ArduPilot DataFlash ``.bin`` with ``FMT``, ``IMU``, ``GPS`` and ``GPA`` records (body FRD)."""
    out = bytearray()

    def fmt(kind: int, length: int, name: str, f: str, cols: str) -> bytes:
        return _df_record(0x80, struct.pack("<BB4s16s64s", kind, length, name.encode(), f.encode(), cols.encode()))

    out += fmt(0x80, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    for name, (kind, sfmt, dfmt, cols) in _DF.items():
        out += fmt(kind, 3 + struct.calcsize(sfmt), name, dfmt, cols)
    recs: list[tuple[int, bytes]] = []
    order_imu, order_gnss = _log_order(data.imu["t"]), _log_order(data.gnss["t"])
    for k, r in enumerate(_rows(data.imu)):
        us = BOOT0_US + int(round(r.t * 1e6)) if math.isfinite(r.t) else BOOT0_US
        recs.append(
            (
                int(order_imu[k]),
                _df_record(0x81, struct.pack(_DF["IMU"][1], us, 0, r.wx, -r.wy, -r.wz, r.ax, -r.ay, -r.az)),
            )
        )
    for k, r in enumerate(_rows(data.gnss)):
        us = BOOT0_US + int(round(r.t * 1e6))
        gms = int(300_000_000 + r.t * 1000)
        spd, crs = math.hypot(r.ve, r.vn), math.degrees(math.atan2(r.ve, r.vn)) % 360.0
        lat, lon = (
            int(np.clip(np.round(v * 1e7), -(2**31), 2**31 - 1)) if math.isfinite(v) else 0 for v in (r.lat, r.lon)
        )
        alt = int(np.clip(np.round((r.h + 48.0) * 100), -(2**31), 2**31 - 1)) if math.isfinite(r.h) else 0
        recs.append(
            (
                int(order_gnss[k]),
                _df_record(0x82, struct.pack(_DF["GPS"][1], us, 0, 3, gms, 2290, 12, lat, lon, alt, spd, crs, -r.vu)),
            )
        )
        recs.append(
            (int(order_gnss[k]), _df_record(0x83, struct.pack(_DF["GPA"][1], us, 0, r.std_e, r.std_u, 0.1, 48.0)))
        )
    recs.sort(key=lambda x: x[0])
    for _, rec in recs:
        out += rec
    path.write_bytes(bytes(out))
    return path


def dataflash_record_ends(raw: bytes) -> set[int]:
    """Byte offsets where a DataFlash record ends (a cut there leaves a complete, shorter log)."""
    lengths = {0x80: 89}
    ends = {0}
    off = 0
    while off + 3 <= len(raw) and raw[off] == 0xA3 and raw[off + 1] == 0x95:
        kind = raw[off + 2]
        if kind not in lengths:
            break
        if kind == 0x80 and off + 5 <= len(raw):
            lengths[raw[off + 3]] = raw[off + 4]
        off += lengths[kind]
        if off > len(raw):
            break
        ends.add(off)
    return ends


# ---- rig ----------------------------------------------------------------------------------


def rig_document() -> dict[str, Any]:
    """A full rig document (every section, two stations) as parsed YAML."""
    import yaml

    from fgnav.rig import rig_template

    doc: dict[str, Any] = yaml.safe_load(rig_template())
    return doc


def write_rig(path: Path, doc: dict[str, Any] | None = None) -> Path:
    """Write a rig document as YAML."""
    import yaml

    path.write_text(yaml.safe_dump(doc if doc is not None else rig_document(), sort_keys=False), encoding="utf-8")
    return path


def replace(data: SeedData, **changes: Any) -> SeedData:
    """A copy of the recording with some streams replaced."""
    return dataclasses.replace(data, **changes)
