# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Text logs: CSV/whitespace tables with a header and a column map, and the i2Nav formats.

With a header, columns are found by the canonical names (``t, ax ... wz, lat, lon, h, ve ...``),
by common aliases (``time``, ``Acc_X``, ``accelX``, ``Gyr_X``, ``omegaX``, ``latitude`` ...) or by
the user's map (``ImportOptions.columns``: canonical -> file column). The time unit is
``ImportOptions.time_unit_s`` (or ``(ms)``/``(millisecond)`` in the column name). Units of the
values: ``accel_unit``/``gyro_unit`` options, else detection (see :mod:`fgnav.io.normalize`).

Positions in a local frame (``x, y, z``: east, north, up [m] about a point, as a survey grid,
a motion-capture room or the KITTI "GPS" of gtsam's example data give them) are read as GNSS
fixes when the file has no ``lat, lon, h`` and ``ImportOptions.local_origin`` gives the frame's
geodetic origin: they are converted to WGS84 with pymap3d (``enu2geodetic``). Without the
origin a file holding only such positions is refused, naming ``--local-origin``.

Without a header, the i2Nav group's formats (KF-GINS, OB_GINS) are recognized:

- IMU, 7 columns: GPS seconds of week at the interval end, increments dtheta_xyz [rad] and
  dv_xyz [m/s], body FRD. Rates are increments / interval (the first sample, whose interval
  is unknown, is dropped); FRD -> FLU.
- GNSS, 7 or 13 columns: ``sow lat lon h std_n std_e std_d`` [s, deg, deg, m, m, m, m] (+ ``vn
  ve vd std_vn std_ve std_vd``).
- reference ``.nav``, 11 columns ``week sow lat lon h vn ve vd roll pitch yaw`` [deg for angles,
  NED/FRD]: truth, read with :func:`read_i2nav_truth`.

An rtklibexplorer IMU CSV with a ``.tag`` file beside it goes to :mod:`fgnav.io.rtklib`.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np
import pandas as pd

from fgnav.errors import LogFormatError
from fgnav.frames import ENU_R_NED, FLU_R_FRD, enu2geodetic, matrix2rpy, rpy2matrices
from fgnav.io.checks import read_csv, seconds_to_ns, show
from fgnav.io.raw import AccelUnit, GyroUnit, ImportOptions, RawLog, RawStream, Role, TopicInfo

logger = logging.getLogger(__name__)

ALIASES: dict[str, tuple[str, ...]] = {
    "t": ("t", "time", "timestamp", "stamp", "sec", "seconds", "time_s"),
    "ax": ("ax", "acc_x", "accel_x", "accx", "accelx", "acceleration_x", "linear_acceleration_x"),
    "ay": ("ay", "acc_y", "accel_y", "accy", "accely", "acceleration_y", "linear_acceleration_y"),
    "az": ("az", "acc_z", "accel_z", "accz", "accelz", "acceleration_z", "linear_acceleration_z"),
    "wx": ("wx", "gyr_x", "gyro_x", "gyrx", "gyrox", "omegax", "omega_x", "angular_velocity_x"),
    "wy": ("wy", "gyr_y", "gyro_y", "gyry", "gyroy", "omegay", "omega_y", "angular_velocity_y"),
    "wz": ("wz", "gyr_z", "gyro_z", "gyrz", "gyroz", "omegaz", "omega_z", "angular_velocity_z"),
    "lat": ("lat", "latitude", "lat_deg"),
    "lon": ("lon", "longitude", "lng", "lon_deg"),
    "h": ("h", "height", "alt", "altitude", "height_m", "alt_m", "altitude_above_sealevel"),
    "ve": ("ve", "vel_e"),
    "vn": ("vn", "vel_n"),
    "vu": ("vu", "vel_u"),
    "std_e": ("std_e", "sde"),
    "std_n": ("std_n", "sdn"),
    "std_u": ("std_u", "sdu"),
    "x": ("x", "pos_x", "position_x", "x_m", "east", "east_m"),
    "y": ("y", "pos_y", "position_y", "y_m", "north", "north_m"),
    "z": ("z", "pos_z", "position_z", "z_m", "up", "up_m"),
    "range": ("range",),
    "azimuth": ("azimuth",),
    "elevation": ("elevation",),
}
_IMU = ("ax", "ay", "az", "wx", "wy", "wz")
_GNSS = ("lat", "lon", "h")
_LOCAL = ("x", "y", "z")
_TRACK = ("range", "azimuth", "elevation")


def _key(name: str) -> str:
    return re.sub(r"\(.*?\)", "", str(name)).strip().lower()


def _resolve(columns: list[str], user: dict[str, str], path: Path) -> dict[str, str]:
    found: dict[str, str] = {}
    for canon, col in user.items():
        if canon not in ALIASES:
            raise LogFormatError(f"{path}: column map names {canon!r}, not a canonical column ({', '.join(ALIASES)})")
        if col not in columns:
            raise LogFormatError(f"{path}: column map {canon}={col!r}: no such column (found {columns})")
        found[canon] = col
    keyed = {_key(c): c for c in columns}
    for canon, names in ALIASES.items():
        if canon in found:
            continue
        for n in names:
            if n in keyed:
                found[canon] = keyed[n]
                break
    return found


def _first_line(path: Path) -> str:
    from fgnav.io.checks import check_line_lengths

    check_line_lengths(path, error=LogFormatError)
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if line.strip() and not line.lstrip().startswith(("#", "%")):
                return line
    raise LogFormatError(f"{path}: empty file")


def _is_numeric_row(line: str) -> bool:
    try:
        [float(x) for x in re.split(r"[,\s]+", line.strip()) if x]
    except ValueError:
        return False
    return True


def read_csv_log(path: Path, opts: ImportOptions) -> RawLog:
    """Read a CSV log (header + column map, or i2Nav numeric, or tagged rtklibexplorer IMU).

    Raises:
        LogFormatError: no recognizable columns, a non-numeric value, or an unknown layout.
    """
    if path.with_name(path.name + ".tag").exists():
        from fgnav.io.rtklib import read_tagged_imu

        return read_tagged_imu(path, opts)
    return read_text_log(path, opts)


def read_text_log(path: Path, opts: ImportOptions) -> RawLog:
    """Read a CSV or whitespace text log (see the module docstring for the layouts).

    Raises:
        LogFormatError: as :func:`read_csv_log`.
    """
    line = _first_line(path)
    sep = "," if "," in line else r"\s+"
    if _is_numeric_row(line):
        data = _numeric(path, sep)
        return _i2nav(path, data)
    df = read_csv(
        path,
        error=LogFormatError,
        what="a readable table with a header",
        sep=sep,
        comment="#",
        skipinitialspace=True,
        engine="c",
    )
    df.columns = [str(c).strip() for c in df.columns]
    cols = _resolve(list(df.columns), opts.columns, path)
    if "t" not in cols:
        raise LogFormatError(f"{path}: no time column (found {list(df.columns)}); map one with --columns t=NAME")
    tcol = cols["t"]
    unit = opts.time_unit_s
    if re.search(r"\((ms|millisecond)", tcol, re.I):
        unit = 1e-3
    t = pd.to_numeric(df[tcol], errors="coerce").to_numpy(float)
    bad = np.flatnonzero(~np.isfinite(t))
    if len(bad):
        raise LogFormatError(
            f"{path}: row {bad[0] + 2} column {tcol!r}: expected a number, found {show(df[tcol].iloc[bad[0]])}"
        )
    stamp = seconds_to_ns(t * unit, where=f"{path}: column {tcol!r}", error=LogFormatError)
    streams: list[RawStream] = []
    local = not all(c in cols for c in _GNSS) and all(c in cols for c in _LOCAL)
    origin = _local_origin(path, opts) if local else None
    gnss_need = _LOCAL if origin is not None else _GNSS
    for role, need in ((Role.IMU, _IMU), (Role.GNSS, gnss_need), (Role.LASER, _TRACK)):
        if not all(c in cols for c in need):
            continue
        out = pd.DataFrame({"stamp_ns": stamp, "msg_index": np.arange(len(df))})
        extra = [
            c
            for c in ALIASES
            if c in cols
            and c != "t"
            and (c in need or role is Role.GNSS and c in ("ve", "vn", "vu", "std_e", "std_n", "std_u"))
        ]
        for c in extra:
            v = pd.to_numeric(df[cols[c]], errors="coerce")
            nonnum = np.flatnonzero(v.isna().to_numpy() & df[cols[c]].notna().to_numpy())
            if len(nonnum):
                raise LogFormatError(
                    f"{path}: row {nonnum[0] + 2} column {cols[c]!r}: expected a number, "
                    f"found {show(df[cols[c]].iloc[nonnum[0]])}"
                )
            out[c] = v.to_numpy(float)
        notes = [f"columns: {', '.join(f'{c}={cols[c]}' for c in ['t', *extra])}; time unit {unit:g} s"]
        if role is Role.GNSS and origin is not None:
            out = _local_to_geodetic(out, origin)
            notes.append(
                f"positions x, y, z taken as east, north, up [m] of a local frame with origin "
                f"lat {origin[0]:.8f}, lon {origin[1]:.8f}, h {origin[2]:.3f} m; converted to WGS84 (pymap3d)"
            )
        if role is Role.GNSS and "h" in cols and "sea" in cols["h"].lower():
            notes.append(f"h from {cols['h']!r}: height above mean sea level, not ellipsoidal")
        streams.append(RawStream(role, path.name, "csv", out, AccelUnit.AUTO, GyroUnit.AUTO, notes))
    if local and origin is None:
        where = f"columns {', '.join(repr(cols[c]) for c in _LOCAL)}"
        if not streams:
            raise LogFormatError(
                f"{path}: {where} look like positions in a local frame; give its geodetic origin with "
                f"--local-origin LAT,LON,H (axes taken as east, north, up), or map lat, lon, h with --columns"
            )
        logger.warning("%s: %s not read as positions: no --local-origin given", path, where)
    if not streams:
        raise LogFormatError(
            f"{path}: no IMU (ax..wz), GNSS (lat, lon, h or local x, y, z) or range/azimuth/elevation "
            f"columns among {list(df.columns)}; map them with --columns ax=COL,..."
        )
    return RawLog(
        path=str(path),
        format="csv",
        time_scale="file",
        streams=streams,
        topics=[TopicInfo(path.name, "csv", stamp, streams[0].role)],
        extra={}
        if origin is None
        else {"local_origin": {"lat_deg": origin[0], "lon_deg": origin[1], "h_m": origin[2]}},
    )


def _local_origin(path: Path, opts: ImportOptions) -> tuple[float, float, float] | None:
    """The checked ``local_origin`` option (None when not given)."""
    if opts.local_origin is None:
        return None
    try:
        lat, lon, h = (float(v) for v in opts.local_origin)
    except (TypeError, ValueError) as err:
        raise LogFormatError(f"{path}: local origin {opts.local_origin!r}: expected (lat, lon, h)") from err
    if not (abs(lat) <= 90.0 and -180.0 <= lon <= 360.0 and abs(h) < 1e5):
        raise LogFormatError(
            f"{path}: local origin lat {lat:g}, lon {lon:g}, h {h:g}: expected lat in [-90, 90] deg, "
            f"lon in [-180, 360] deg and h in metres"
        )
    return lat, lon, h


def _local_to_geodetic(out: pd.DataFrame, origin: tuple[float, float, float]) -> pd.DataFrame:
    """Replace the local ``x, y, z`` columns by WGS84 ``lat, lon, h`` (NaN rows stay NaN)."""
    enu = out[list(_LOCAL)].to_numpy(float)
    geo = enu2geodetic(enu, origin)
    out = out.drop(columns=list(_LOCAL))
    for n, c in enumerate(_GNSS):
        out.insert(2 + n, c, geo[:, n])
    return out


def _numeric(path: Path, sep: str) -> np.ndarray:
    first = [x for x in re.split(r"[,\s]+", _first_line(path).strip()) if x]
    df = read_csv(
        path,
        error=LogFormatError,
        what=f"a numeric table of {len(first)} columns (as its first row)",
        sep=sep,
        header=None,
        names=list(range(len(first))),
        comment="#",
        engine="c",
    )
    if not all(dt.kind in "fiu" for dt in df.dtypes):  # a non-numeric token somewhere: NaN, dropped later
        df = df.apply(pd.to_numeric, errors="coerce")
    data: np.ndarray = df.to_numpy(float)
    return data


def _i2nav(path: Path, data: np.ndarray) -> RawLog:
    n = data.shape[1]
    if path.suffix.lower() == ".nav" or n == 11:
        raise LogFormatError(
            f"{path}: an i2Nav reference trajectory (week sow lat lon h vn ve vd roll pitch "
            f"yaw), not a flight; read it with fgnav.io.read_i2nav_truth"
        )
    if n == 7 and np.nanmax(np.abs(data[:, 1:4])) < 1.0:
        return _i2nav_imu(path, data)
    if n in (7, 13):
        return _i2nav_gnss(path, data)
    raise LogFormatError(
        f"{path}: {n} numeric columns without a header: not an i2Nav IMU (7), GNSS (7/13) or "
        f".nav (11) file; add a header or use --columns"
    )


def _i2nav_imu(path: Path, data: np.ndarray) -> RawLog:
    sow = data[:, 0]
    dt = np.diff(sow)
    with np.errstate(divide="ignore", invalid="ignore"):
        # einsum, not ``@``: an (N, 3) @ (3, 3) product goes through BLAS and is several times slower
        gyro = np.einsum("ij,nj->ni", FLU_R_FRD, data[1:, 1:4] / dt[:, None])
        acc = np.einsum("ij,nj->ni", FLU_R_FRD, data[1:, 4:7] / dt[:, None])
    stamps = seconds_to_ns(sow, where=str(path), error=LogFormatError, first_row=1)
    stamp = stamps[1:]
    df = pd.DataFrame(
        {
            "stamp_ns": stamp,
            "ax": acc[:, 0],
            "ay": acc[:, 1],
            "az": acc[:, 2],
            "wx": gyro[:, 0],
            "wy": gyro[:, 1],
            "wz": gyro[:, 2],
            "msg_index": np.arange(1, len(sow)),
        }
    )
    bad = np.flatnonzero(dt <= 0)
    if len(bad):
        df.loc[bad, ["ax", "ay", "az", "wx", "wy", "wz"]] = np.nan  # dropped, with a warning, by normalize
    notes = [
        "i2Nav IMU increments divided by the interval to their stamp (first sample dropped)",
        "body FRD -> FLU",
    ]
    st = RawStream(Role.IMU, path.name, "i2nav/imu-increments", df, AccelUnit.MPS2, GyroUnit.RADPS, notes)
    return RawLog(
        path=str(path),
        format="i2nav-imu",
        time_scale="gpst-sow",
        streams=[st],
        topics=[TopicInfo(path.name, "i2nav/imu-increments", stamps, Role.IMU)],
    )


def _i2nav_gnss(path: Path, data: np.ndarray) -> RawLog:
    stamp = seconds_to_ns(data[:, 0], where=str(path), error=LogFormatError, first_row=1)
    df = pd.DataFrame(
        {
            "stamp_ns": stamp,
            "lat": data[:, 1],
            "lon": data[:, 2],
            "h": data[:, 3],
            "std_n": data[:, 4],
            "std_e": data[:, 5],
            "std_u": data[:, 6],
            "msg_index": np.arange(len(data)),
        }
    )
    notes = ["i2Nav GNSS: sow lat lon h std_n std_e std_d"]
    sig = [4, 5, 6]
    if data.shape[1] == 13:
        df["vn"], df["ve"], df["vu"] = data[:, 7], data[:, 8], -data[:, 9]
        df["std_vn"], df["std_ve"], df["std_vu"] = data[:, 10], data[:, 11], data[:, 12]
        notes.append("velocity vn ve vd -> ENU")
        sig += [10, 11, 12]
    warnings = []
    # the format has no "unknown" sigma: one that is not a number is a damaged field (the rig's is used)
    unread = np.isnan(data[:, sig]).any(axis=1) & np.isfinite(data[:, :4]).all(axis=1)
    if unread.any():
        warnings.append(
            f"{int(unread.sum())} row(s) with a sigma that is not a number (first: row "
            f"{int(np.flatnonzero(unread)[0]) + 1}); the rig's sigma is used there"
        )
    st = RawStream(Role.GNSS, path.name, "i2nav/gnss", df, notes=notes)
    return RawLog(
        path=str(path),
        format="i2nav-gnss",
        time_scale="gpst-sow",
        streams=[st],
        topics=[TopicInfo(path.name, "i2nav/gnss", stamp, Role.GNSS)],
        warnings=warnings,
    )


def read_i2nav_truth(path: str | Path) -> pd.DataFrame:
    """Read an i2Nav reference ``.nav`` file as a truth table for ``fgnav stats``.

    Args:
        path: ``week sow lat lon h vn ve vd roll pitch yaw`` (deg, m, m/s; attitude of body FRD
            in NED, Z-Y-X).

    Returns:
        Columns ``t`` (GPS seconds of week, the i2Nav files' time base), ``week``, ``lat, lon, h``,
        ``ve, vn, vu`` and ``roll, pitch, yaw`` [deg] in fgnav's convention (FLU body in ENU,
        :mod:`fgnav.frames`).

    Raises:
        LogFormatError: if the file does not have 11 numeric columns.
    """
    path = Path(path)
    data = _numeric(path, "," if "," in _first_line(path) else r"\s+")
    if data.shape[1] != 11 or not np.isfinite(data).all():
        raise LogFormatError(
            f"{path}: expected 11 numeric columns (week sow lat lon h vn ve vd roll pitch yaw), "
            f"found {data.shape[1]}{' with non-numeric values' if data.shape[1] == 11 else ''}"
        )
    ned_R_frd = rpy2matrices(np.deg2rad(data[:, 8:11]))
    enu_R_flu = ENU_R_NED @ ned_R_frd @ FLU_R_FRD
    rpy = np.rad2deg(matrix2rpy(enu_R_flu))
    return pd.DataFrame(
        {
            "t": data[:, 1],
            "week": data[:, 0].astype(int),
            "lat": data[:, 2],
            "lon": data[:, 3],
            "h": data[:, 4],
            "ve": data[:, 6],
            "vn": data[:, 5],
            "vu": -data[:, 7],
            "roll": rpy[:, 0],
            "pitch": rpy[:, 1],
            "yaw": rpy[:, 2],
        }
    )
