# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The normalized flight: what every importer produces and every solver takes.

The CSV contract (``docs/formats.md``): a folder with ``imu.csv`` (required), ``gnss.csv``,
``laser.csv`` and ``radar.csv`` (optional), and the optional alignment streams ``attitude.csv``
(the log's own attitude estimate), ``mag.csv`` (magnetometer) and ``heading.csv`` (dual-antenna
GNSS heading), sharing one time base in seconds.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fgnav.core.streams import (
    AttitudeStream,
    FlightStreams,
    GnssStream,
    HeadingStream,
    ImuStamp,
    ImuStream,
    MagStream,
    TrackStream,
)
from fgnav.errors import FlightFormatError
from fgnav.io import checks
from fgnav.io.checks import show

logger = logging.getLogger(__name__)

IMU_COLUMNS = ("t", "ax", "ay", "az", "wx", "wy", "wz")
GNSS_COLUMNS = ("t", "lat", "lon", "h")
GNSS_OPTIONAL = ("ve", "vn", "vu", "std_e", "std_n", "std_u", "std_ve", "std_vn", "std_vu")
TRACK_COLUMNS = ("t", "range", "azimuth", "elevation")
ATTITUDE_COLUMNS = ("t", "qw", "qx", "qy", "qz")
ATTITUDE_OPTIONAL = ("std_roll", "std_pitch", "std_yaw")
MAG_COLUMNS = ("t", "mx", "my", "mz")
HEADING_COLUMNS = ("t", "yaw")
HEADING_OPTIONAL = ("std_yaw",)
EVENT_COLUMNS = ("t",)
STREAMS = ("imu", "gnss", "laser", "radar", "attitude", "mag", "heading", "events")
REQUIRED = {
    "imu": IMU_COLUMNS,
    "gnss": GNSS_COLUMNS,
    "laser": TRACK_COLUMNS,
    "radar": TRACK_COLUMNS,
    "attitude": ATTITUDE_COLUMNS,
    "mag": MAG_COLUMNS,
    "heading": HEADING_COLUMNS,
    "events": EVENT_COLUMNS,
}


def _check_stream(name: str, df: pd.DataFrame, source: str) -> tuple[pd.DataFrame, list[str]]:
    """Columns, numbers, finiteness and time order of one stream.

    Rows repeating the previous time are dropped with a warning (exact duplicates, and rows
    that repeat a stamp with other values: the first is kept); time going backwards is an error.

    Returns:
        The stream (index reset) and the warnings.
    """
    missing = [c for c in REQUIRED[name] if c not in df.columns]
    if missing:
        raise FlightFormatError(
            f"{source}: missing column(s) {missing}; expected at least {list(REQUIRED[name])}, found {list(df.columns)}"
        )
    numeric = [
        c for c in df.columns if c in REQUIRED[name] or c in GNSS_OPTIONAL or c in ATTITUDE_OPTIONAL + HEADING_OPTIONAL
    ]
    for c in numeric:
        if not pd.api.types.is_numeric_dtype(df[c]) or pd.api.types.is_bool_dtype(df[c]):
            conv = pd.to_numeric(df[c], errors="coerce")
            bad = np.flatnonzero(conv.isna().to_numpy() & df[c].notna().to_numpy())
            if len(bad):
                row = int(bad[0])
                raise FlightFormatError(
                    f"{source}: row {row + 2} column {c!r}: expected a number, found {show(df[c].iloc[row])}"
                )
            df = df.assign(**{c: conv.astype(float)})
    req = df[list(REQUIRED[name])].to_numpy(float)
    finite = np.isfinite(req).all(axis=1)
    if not finite.all():
        row = int(np.flatnonzero(~finite)[0])
        col = REQUIRED[name][int(np.flatnonzero(~np.isfinite(req[row]))[0])]
        raise FlightFormatError(
            f"{source}: row {row + 2} column {col!r}: expected a finite number, "
            f"found {show(req[row, REQUIRED[name].index(col)])}"
        )
    warnings: list[str] = []
    t = df["t"].to_numpy(float)
    if len(t) > 1:
        dt = np.diff(t)
        if np.any(dt < 0):
            row = int(np.flatnonzero(dt < 0)[0]) + 1
            raise FlightFormatError(
                f"{source}: row {row + 2}: time {show(t[row])} is before the previous "
                f"row's {show(t[row - 1])}; stamps must increase"
            )
        if name == "imu" and dt.max() > checks.TIME_JUMP_S:
            row = int(np.argmax(dt)) + 1
            raise FlightFormatError(
                f"{source}: row {row + 2}: time {show(t[row])} is {dt[row - 1]:.6g} s after the previous row's "
                f"{show(t[row - 1])}; an IMU samples continuously, so a jump of more than {checks.TIME_JUMP_S:g} s "
                "is a damaged stamp or a second clock"
            )
        same = np.concatenate([[False], dt == 0])
        if same.any():
            cols = [c for c in df.columns if c != "station"]
            exact = same & df.duplicated(subset=cols, keep="first").to_numpy()
            first = int(np.flatnonzero(same)[0])
            n_exact, n_other = int(exact.sum()), int((same & ~exact).sum())
            parts = [f"{n_exact} exact duplicate row(s)"] if n_exact else []
            parts += (
                [f"{n_other} row(s) repeating the previous time with other values (the first is kept)"]
                if n_other
                else []
            )
            warnings.append(f"{source}: {' and '.join(parts)} dropped (first: row {first + 2}, t = {show(t[first])})")
            df = df.loc[~same]
    if name == "gnss":
        lat, lon = df["lat"].to_numpy(), df["lon"].to_numpy()
        bad = np.flatnonzero((np.abs(lat) > 90) | (np.abs(lon) > 360))
        if len(bad):
            raise FlightFormatError(
                f"{source}: row {int(df.index[bad[0]]) + 2}: lat/lon {show(lat[bad[0]])}, {show(lon[bad[0]])} "
                f"are not WGS84 degrees"
            )
    if name == "attitude":
        q = df[list(ATTITUDE_COLUMNS[1:])].to_numpy(float)
        bad = np.flatnonzero(np.abs(np.linalg.norm(q, axis=1) - 1.0) > 1e-3)
        if len(bad):
            raise FlightFormatError(
                f"{source}: row {bad[0] + 2}: quaternion (qw, qx, qy, qz) {q[bad[0]].tolist()} is not of unit norm"
            )
    if name in ("laser", "radar"):
        rng = df["range"].to_numpy()
        bad = np.flatnonzero(rng <= 0)
        if len(bad):
            raise FlightFormatError(
                f"{source}: row {int(df.index[bad[0]]) + 2}: range {show(rng[bad[0]])} must be positive"
            )
    return df, warnings


@dataclass(frozen=True)
class Flight:
    """One recorded flight, normalized to the CSV contract.

    Attributes:
        imu: columns ``t, ax, ay, az, wx, wy, wz``: time [s], raw specific force [m/s^2] and raw
            angular rate [rad/s] in the IMU's axes (the rig's mounting and intrinsics still apply).
        gnss: ``t, lat, lon, h`` [s, deg, deg, m] plus optional ``ve, vn, vu`` [m/s] and
            ``std_*`` 1-sigma columns, or None.
        laser: ``t, range, azimuth, elevation`` [s, m, rad, rad] (optional ``station``), or None.
        radar: as ``laser``, or None.
        attitude: the log's own attitude estimate ``t, qw, qx, qy, qz``: unit quaternion of
            ``enu_R_imu`` (IMU axes to ENU; the rig's mounting still applies), optional
            ``std_roll, std_pitch, std_yaw`` 1-sigma [rad]; only valid estimates. Or None.
        mag: magnetometer ``t, mx, my, mz`` in the IMU's axes [T], or None.
        heading: dual-antenna GNSS heading ``t, yaw`` [rad] of the body x axis (ENU convention:
            counter-clockwise from east), optional ``std_yaw`` [rad], or None.
        meta: provenance (source, time base, conversions applied ...), kept verbatim.
        events: time marks ``t`` [s] (camera triggers: PX4 ``camera_capture``/``camera_trigger``,
            ArduPilot ``CAM``/``TRIG``) plus optional ``seq``, or None; the solvers ignore them,
            the dense output (``fgnav export --events log``) uses them.
    """

    imu: pd.DataFrame
    gnss: pd.DataFrame | None = None
    laser: pd.DataFrame | None = None
    radar: pd.DataFrame | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)
    attitude: pd.DataFrame | None = None
    mag: pd.DataFrame | None = None
    heading: pd.DataFrame | None = None
    events: pd.DataFrame | None = None

    def __post_init__(self) -> None:
        warnings: list[str] = []
        for name in STREAMS:
            df = getattr(self, name)
            if df is None:
                if name == "imu":
                    raise FlightFormatError("a flight needs an IMU stream")
                continue
            if not isinstance(df, pd.DataFrame):
                raise FlightFormatError(f"Flight.{name}: expected a pandas DataFrame")
            if name == "imu" and len(df) < 2:
                raise FlightFormatError(
                    f"{self.meta.get('source', 'flight')}: the IMU stream has "
                    f"{len(df)} sample(s); at least 2 are needed"
                )
            checked, found = _check_stream(name, df, f"{self.meta.get('source', 'flight')}/{name}")
            object.__setattr__(self, name, checked.reset_index(drop=True))
            warnings += found
        if warnings:
            for w in warnings:
                logger.warning("%s", w)
            meta = dict(self.meta)
            meta["warnings"] = [*meta.get("warnings", []), *warnings]
            object.__setattr__(self, "meta", meta)

    @property
    def t_span(self) -> tuple[float, float]:
        """First and last IMU time [s]."""
        t = self.imu["t"].to_numpy()
        return float(t[0]), float(t[-1])

    def streams(self) -> dict[str, pd.DataFrame]:
        """The streams present, by name."""
        return {n: getattr(self, n) for n in STREAMS if getattr(self, n) is not None}

    def typed(self) -> FlightStreams:
        """The flight as typed streams (:func:`flight_streams`)."""
        return flight_streams(self)


def _stamps(df: pd.DataFrame, origin_ns: int) -> np.ndarray:
    return origin_ns + np.round(df["t"].to_numpy(float) * 1e9).astype(np.int64)


def _cols(df: pd.DataFrame, names: tuple[str, ...]) -> np.ndarray | None:
    if not all(c in df.columns for c in names):
        return None
    return df[list(names)].to_numpy(float)


def imu_stamp(meta: Mapping[str, Any]) -> ImuStamp:
    """What the flight's IMU stamps mean (``meta["imu_stamp"]``; absent: the CSV contract's interval end).

    Raises:
        FlightFormatError: on a value other than ``interval_end`` or ``instantaneous``.
    """
    v = meta.get("imu_stamp", ImuStamp.INTERVAL_END.value) if hasattr(meta, "get") else ImuStamp.INTERVAL_END.value
    try:
        return ImuStamp(v)
    except ValueError as err:
        src = meta.get("source", "flight") if hasattr(meta, "get") else "flight"
        raise FlightFormatError(
            f"{src}: flight.yaml imu_stamp: expected one of {[k.value for k in ImuStamp]}, found {v!r}"
        ) from err


def flight_streams(flight: Flight) -> FlightStreams:
    """Convert a flight's tables into the typed streams of :mod:`fgnav.core.streams`.

    This is the one place where the CSV contract's column names are read for the solvers and
    calibrations. Relative time ``t`` becomes integer nanoseconds from the flight's time-base
    origin (``meta["time_base"]["origin_ns"]``, 0 when the flight has none).
    """
    tb_meta = flight.meta.get("time_base")
    tb: Mapping[str, Any] = tb_meta if isinstance(tb_meta, Mapping) else {}
    origin_ns = int(tb.get("origin_ns", 0) or 0)
    scale = str(tb.get("scale", "unknown"))
    df = flight.imu
    imu = ImuStream(
        stamp_ns=_stamps(df, origin_ns),
        accel_imu=df[["ax", "ay", "az"]].to_numpy(float),
        gyro_imu=df[["wx", "wy", "wz"]].to_numpy(float),
        stamp=imu_stamp(flight.meta),
    )
    gnss = None
    g = flight.gnss
    if g is not None and len(g):
        gnss = GnssStream(
            stamp_ns=_stamps(g, origin_ns),
            lat_deg=g["lat"].to_numpy(float),
            lon_deg=g["lon"].to_numpy(float),
            h_m=g["h"].to_numpy(float),
            enu_v_ant=_cols(g, ("ve", "vn", "vu")),
            sigma_enu_p=_cols(g, ("std_e", "std_n", "std_u")),
            sigma_enu_v=_cols(g, ("std_ve", "std_vn", "std_vu")),
        )
    tracks = {}
    for kind in ("laser", "radar"):
        t = getattr(flight, kind)
        if t is None or not len(t):
            continue
        tracks[kind] = TrackStream(
            kind=kind,
            stamp_ns=_stamps(t, origin_ns),
            range_m=t["range"].to_numpy(float),
            azimuth_rad=t["azimuth"].to_numpy(float),
            elevation_rad=t["elevation"].to_numpy(float),
            station=t["station"].astype(str).to_numpy() if "station" in t.columns else None,
        )
    att = mag = head = None
    a = flight.attitude
    if a is not None and len(a):
        sig = np.full((len(a), 3), np.nan)
        for i, c in enumerate(ATTITUDE_OPTIONAL):
            if c in a.columns:
                sig[:, i] = a[c].to_numpy(float)
        att = AttitudeStream(_stamps(a, origin_ns), a[["qw", "qx", "qy", "qz"]].to_numpy(float), sig)
    m = flight.mag
    if m is not None and len(m):
        mag = MagStream(_stamps(m, origin_ns), m[["mx", "my", "mz"]].to_numpy(float))
    h = flight.heading
    if h is not None and len(h):
        sy = h["std_yaw"].to_numpy(float) if "std_yaw" in h.columns else np.full(len(h), np.nan)
        head = HeadingStream(_stamps(h, origin_ns), h["yaw"].to_numpy(float), sy)
    return FlightStreams(
        imu=imu,
        gnss=gnss,
        tracks=tracks,
        attitude=att,
        mag=mag,
        heading=head,
        origin_ns=origin_ns,
        time_scale=scale,
        source=str(flight.meta.get("source", "flight")),
        meta=flight.meta,
    )


def read_flight_csv(folder: str | Path) -> Flight:
    """Read a flight folder of CSV files (the CSV contract).

    Besides the contract's format (columns, numbers, time order), the content is checked for
    plausibility (:mod:`fgnav.io.checks`, ``docs/robustness.md``): values beyond any sensor's
    range, GNSS fixes that jump faster than 2 km/s, accelerations in g, angular rates in deg/s,
    lat/lon in radians, times in ms and streams that do not overlap the IMU are errors naming
    the row or the fix. Rows repeating the previous time are dropped with a warning; GNSS
    sigmas that are not positive, or absurd, are replaced by the rig's (warning).

    Args:
        folder: directory holding ``imu.csv`` and optionally ``gnss.csv``, ``laser.csv``, ``radar.csv``.

    Raises:
        FlightFormatError: one line naming the file, row and what was expected.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FlightFormatError(f"{folder}: not a flight folder (expected a directory with imu.csv)")
    if not (folder / "imu.csv").exists():
        raise FlightFormatError(f"{folder}: no imu.csv (a flight folder needs at least imu.csv)")
    frames: dict[str, pd.DataFrame | None] = {}
    warnings: list[str] = []
    for name in STREAMS:
        p = folder / f"{name}.csv"
        if not p.exists():
            frames[name] = None
            continue
        df = checks.read_csv(
            p,
            error=FlightFormatError,
            what=f"a CSV file with a header row {list(REQUIRED[name])}",
            comment="#",
            skipinitialspace=True,
        )
        df.columns = [str(c).strip() for c in df.columns]
        dup = sorted({c for c in df.columns if list(df.columns).count(c) > 1})
        if dup:
            raise FlightFormatError(f"{p}: column(s) {dup} appear more than once in the header")
        df, found = _check_stream(name, df, str(p))
        df, more = _plausible(name, df, str(p))
        frames[name] = df
        warnings += found + more
    meta: dict[str, Any] = {"source": str(folder), "format": "csv"}
    yml = folder / "flight.yaml"
    if yml.exists():
        from fgnav._yaml import YamlProblem, load_yaml

        try:
            extra = load_yaml(yml.read_bytes(), max_bytes=16 << 20, max_nodes=1_000_000) or {}
        except YamlProblem as err:
            raise FlightFormatError(f"{yml}: {err}") from err
        except OSError as err:
            raise FlightFormatError(f"{yml}: cannot read ({err.strerror or err})") from err
        if isinstance(extra, dict):
            meta = {**{str(k): v for k, v in extra.items()}, **meta}
    imu = frames["imu"]
    assert imu is not None
    imported = isinstance(meta.get("streams"), dict) and isinstance(meta["streams"].get("imu"), dict)
    warnings += _units_and_clocks(folder, frames, trust_imu_units=imported)
    warnings += _within_imu_span(folder, frames)
    if warnings:
        old = meta.get("warnings")
        meta["warnings"] = [*(old if isinstance(old, list) else []), *warnings]
        for w in warnings:
            logger.warning("%s", w)
    return Flight(
        imu=imu,
        gnss=frames["gnss"],
        laser=frames["laser"],
        radar=frames["radar"],
        meta=meta,
        attitude=frames["attitude"],
        mag=frames["mag"],
        heading=frames["heading"],
        events=frames["events"],
    )


def _first(mask: np.ndarray, df: pd.DataFrame) -> tuple[int, int]:
    """(position, file row) of the first True of ``mask`` (the header is row 1)."""
    i = int(np.flatnonzero(mask)[0])
    return i, int(df.index[i]) + 2


def _plausible(name: str, df: pd.DataFrame, source: str) -> tuple[pd.DataFrame, list[str]]:
    """Physical plausibility of one stream of a flight folder (errors), GNSS sigmas (warnings)."""
    warnings: list[str] = []
    if name == "imu":
        acc, gyr = df[["ax", "ay", "az"]].to_numpy(float), df[["wx", "wy", "wz"]].to_numpy(float)
        bad = checks.imu_out_of_range(acc, gyr)
        if bad.any():
            i, row = _first(bad, df)
            vals = np.abs(np.concatenate([acc[i], gyr[i]]))
            col = ("ax", "ay", "az", "wx", "wy", "wz")[
                int(np.argmax(vals / [*[checks.MAX_ACCEL] * 3, *[checks.MAX_GYRO] * 3]))
            ]
            raise FlightFormatError(
                f"{source}: row {row} column {col!r}: {show(df[col].iloc[i])} is beyond any IMU's range "
                f"(|a| <= {checks.MAX_ACCEL:g} m/s^2, |w| <= {checks.MAX_GYRO:g} rad/s)"
            )
    elif name == "gnss":
        h = df["h"].to_numpy(float)
        bad = (h < checks.HEIGHT_RANGE[0]) | (h > checks.HEIGHT_RANGE[1])
        if bad.any():
            i, row = _first(bad, df)
            raise FlightFormatError(
                f"{source}: row {row} column 'h': {show(h[i])} m is not a plausible ellipsoidal height "
                f"({checks.HEIGHT_RANGE[0]:g} .. {checks.HEIGHT_RANGE[1]:g} m)"
            )
        for c in ("ve", "vn", "vu"):
            if c in df.columns:
                v = df[c].to_numpy(float)
                bad = np.isinf(v) | (np.abs(np.nan_to_num(v)) > checks.MAX_VELOCITY)
                if bad.any():
                    i, row = _first(bad, df)
                    raise FlightFormatError(
                        f"{source}: row {row} column {c!r}: {show(v[i])} m/s is not a plausible velocity "
                        f"(|v| <= {checks.MAX_VELOCITY:g} m/s)"
                    )
        t, lat, lon = df["t"].to_numpy(float), df["lat"].to_numpy(float), df["lon"].to_numpy(float)
        jump = checks.gnss_jumps(t, lat, lon, h)
        if jump.any():
            i, row = _first(jump, df)
            raise FlightFormatError(
                f"{source}: row {row}: the fix ({show(lat[i])}, {show(lon[i])}, {show(h[i])}) is further from "
                f"its neighbours than {checks.MAX_GNSS_JUMP:g} m/s allows; a damaged row?"
            )
        for c in ("std_e", "std_n", "std_u", "std_ve", "std_vn", "std_vu"):
            if c not in df.columns:
                continue
            sv = df[c].to_numpy(float)
            bad = ~np.isnan(sv) & (~np.isfinite(sv) | (sv <= 0) | (sv > checks.MAX_SIGMA))
            if bad.any():
                i, row = _first(bad, df)
                warnings.append(
                    f"{source}: {int(bad.sum())} {c} value(s) not positive or above {checks.MAX_SIGMA:g} (first: row "
                    f"{row}, {show(sv[i])}); the rig's sigma is used there"
                )
                df = df.assign(**{c: np.where(bad, np.nan, sv)})
    elif name in ("laser", "radar"):
        r, az, el = (df[c].to_numpy(float) for c in ("range", "azimuth", "elevation"))
        bad_az, bad_el = np.abs(az) > 2 * np.pi, np.abs(el) > np.pi / 2
        if len(az) and (bad_az.mean() > 0.5 or bad_el.mean() > 0.5):
            raise FlightFormatError(
                f"{source}: azimuth/elevation look like degrees (|azimuth| up to {show(float(np.abs(az).max()))}, "
                f"|elevation| up to {show(float(np.abs(el).max()))}); the contract wants radians"
            )
        bad = bad_az | bad_el | (r > checks.MAX_RANGE)
        if bad.any():
            i, row = _first(bad, df)
            raise FlightFormatError(
                f"{source}: row {row}: range {show(r[i])} m, azimuth {show(az[i])}, elevation {show(el[i])} rad "
                f"are out of range (range <= {checks.MAX_RANGE:g} m, |azimuth| <= 2 pi, |elevation| <= pi/2)"
            )
    return df, warnings


def _units_and_clocks(folder: Path, frames: Mapping[str, pd.DataFrame | None], *, trust_imu_units: bool) -> list[str]:
    """Unit mistakes and clocks of a flight folder: errors naming the fix, or warnings."""
    imu = frames["imu"]
    assert imu is not None
    t = imu["t"].to_numpy(float)
    warnings: list[str] = []
    problem = checks.time_base_problem(
        t,
        {
            f"{n}.csv": df["t"].to_numpy(float)
            for n, df in frames.items()
            if n in ("gnss", "laser", "radar") and df is not None and len(df)
        },
    )
    if problem is not None:
        raise FlightFormatError(f"{folder}: {problem}")
    if not trust_imu_units and len(imu) > 10:
        span = t[-1] - t[0]
        rate = (len(t) - 1) / span if span > 0 else 100.0
        static = checks.static_accel(imu[["ax", "ay", "az"]].to_numpy(float), rate)
        if 0.75 < static < 1.3:
            raise FlightFormatError(
                f"{folder / 'imu.csv'}: the quietest second has |a| = {static:.3f}: the accelerations look like g; "
                f"the contract wants m/s^2 (multiply by 9.80665, or import the file with `fgnav import --accel-unit g`)"
            )
        if not 7.0 < static < 13.0:
            warnings.append(
                f"{folder / 'imu.csv'}: the quietest second has |a| = {static:.3f} m/s^2, neither 1 g nor 9.8 m/s^2: "
                f"raw specific force including gravity is expected"
            )
        high = checks.rate_p999(imu[["wx", "wy", "wz"]].to_numpy(float))
        if high > checks.DEGPS_RATE:
            raise FlightFormatError(
                f"{folder / 'imu.csv'}: 0.1 % of the angular rates exceed {high:.1f}: they look like deg/s; the "
                f"contract wants rad/s (multiply by pi/180, or import the file with `fgnav import --gyro-unit deg/s`)"
            )
    g = frames["gnss"]
    if g is not None and len(g):
        lat, lon = g["lat"].to_numpy(float), g["lon"].to_numpy(float)
        rad = checks.looks_like_radians(lat, lon, g["t"].to_numpy(float), g)
        if rad:
            raise FlightFormatError(
                f"{folder / 'gnss.csv'}: lat/lon look like radians (all within +-pi/2, +-pi and the distances they "
                f"imply match the velocities only as radians); the contract wants degrees (multiply by 180/pi)"
            )
        if rad is None:
            warnings.append(
                f"{folder / 'gnss.csv'}: every lat/lon is within +-1.57, +-3.14; if they are radians, convert them to "
                f"degrees (the contract's unit)"
            )
    return warnings


def _within_imu_span(folder: Path, frames: dict[str, pd.DataFrame | None]) -> list[str]:
    """Drop the rows of every other stream that lie outside the IMU's span (warnings; ``frames`` updated).

    Nothing can use a measurement without IMU data around it; a stamp far outside (a first GNSS
    row 11 days early) is a damaged stamp or another clock, and kept it would make a time span
    nothing else has. The margin is :func:`fgnav.io.checks.span_margin` (the overlap check's).
    A GNSS, laser or radar stream with no row inside is the overlap check's error
    (:func:`_units_and_clocks`); another stream with none inside is dropped with a warning.
    """
    imu = frames["imu"]
    assert imu is not None
    t_imu = imu["t"].to_numpy(float)
    warnings: list[str] = []
    for name, df in frames.items():
        if name == "imu" or df is None or not len(df):
            continue
        out = ~checks.inside_imu_span(df["t"].to_numpy(float), t_imu)
        if not out.any():
            continue
        if out.all():  # (the aiding streams' overlap is an error above; these are the optional ones)
            warnings.append(
                f"{folder / (name + '.csv')}: every row ({len(df)}) lies outside the IMU's time span "
                f"({show(t_imu[0])} .. {show(t_imu[-1])} s): the stream is not used"
            )
            frames[name] = None
            continue
        i, row = _first(out, df)
        warnings.append(
            f"{folder / (name + '.csv')}: {int(out.sum())} row(s) outside the IMU's time span "
            f"({show(t_imu[0])} .. {show(t_imu[-1])} s) dropped (first: row {row}, t = {show(df['t'].iloc[i])})"
        )
        frames[name] = df.loc[~out]
    return warnings


OUTPUT_NAMES = tuple(f"{s}.{ext}" for s in STREAMS for ext in ("csv", "parquet")) + ("flight.yaml",)
"""The files a flight folder may hold (what :func:`write_flight_csv` writes or replaces)."""


def existing_flight_files(folder: str | Path) -> list[Path]:
    """The flight files (CSV, Parquet, ``flight.yaml``) already in ``folder``."""
    return [Path(folder) / n for n in OUTPUT_NAMES if (Path(folder) / n).exists()]


def write_flight_csv(
    flight: Flight, folder: str | Path, *, overwrite: bool = False, parquet: bool = False
) -> list[Path]:
    """Write a flight folder (CSV contract, optional Parquet copies, ``flight.yaml``) atomically.

    CSV floats are written in their shortest round-trip form (pyarrow's writer, ~10x pandas').
    Everything is written into a temporary folder beside ``folder`` first; it then becomes
    ``folder`` by one rename, or (``overwrite``) its files replace the old ones one by one and
    stale stream files of the old flight are removed.

    Args:
        flight: what to write.
        folder: the flight folder.
        overwrite: replace an existing flight in ``folder``.
        parquet: also write ``<stream>.parquet``.

    Returns:
        The files written, inside ``folder``.

    Raises:
        FileExistsError: if ``folder`` holds flight files and ``overwrite`` is False.
    """
    import errno
    import os
    import shutil
    import tempfile

    import yaml

    from fgnav.atomic import remove_stale_temps, temp_prefix

    out = Path(folder)
    existing = existing_flight_files(out)
    if existing and not overwrite:
        raise FileExistsError(errno.EEXIST, "exists", str(existing[0]))
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(out)
        tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(out), suffix=".tmp", dir=out.parent))
    except OSError as err:
        raise type(err)(err.errno, err.strerror or str(err), str(out)) from err
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes 0700; the folder gets the umask's mode
        for name, df in flight.streams().items():
            _write_csv(df, tmp / f"{name}.csv")
            if parquet:
                df.to_parquet(tmp / f"{name}.parquet", index=False)
        (tmp / "flight.yaml").write_text(yaml.safe_dump(_plain(dict(flight.meta)), sort_keys=False), encoding="utf-8")
        names = sorted(p.name for p in tmp.iterdir())
        if not out.exists():
            os.rename(tmp, out)
        else:
            for n in names:
                os.replace(tmp / n, out / n)
            for p in existing:
                if p.name not in names:
                    p.unlink()
            tmp.rmdir()
    except OSError as err:
        if err.filename is not None and str(err.filename).startswith(str(tmp)):
            raise type(err)(err.errno, err.strerror or str(err), str(out)) from err
        raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return [out / n for n in names]


def _write_csv(df: pd.DataFrame, path: Path) -> None:
    """CSV of the contract with pyarrow's writer (shortest round-trip floats)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    with open(path, "wb") as fh:
        fh.write((",".join(map(str, df.columns)) + "\n").encode())
        pacsv.write_csv(
            pa.Table.from_pandas(df, preserve_index=False),
            fh,
            pacsv.WriteOptions(include_header=False, quoting_style="needed"),
        )


def _plain(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj


def load_flight(source: str | Path) -> Flight:
    """Load a flight from a CSV folder or any log the importers read.

    Args:
        source: a flight folder, or a log file (dispatched by :mod:`fgnav.io.readers`).
    """
    source = Path(source)
    if source.is_dir() and (source / "imu.csv").exists():
        return read_flight_csv(source)
    from fgnav.io import readers

    return readers.read_log(source)
