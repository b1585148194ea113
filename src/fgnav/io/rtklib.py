# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""RTKLIB solution files (``.pos``) and time-tag files (``.tag``) beside raw IMU logs.

``.pos``: ``%`` comment lines, the last of which names the columns; time as a GPST (or UTC)
calendar date and time, or GPS week and seconds of week; ``latitude(deg) longitude(deg)
height(m)``, ``Q`` (1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP; 0 dropped), ``sdn sde sdu``
[m] and the signed-root cross terms ``sdne sdeu sdun`` (``cov = sign(x) x^2``, kept as
``cov_ne, cov_eu, cov_un`` [m^2]), optional ``vn ve vu`` and ``sdv*``. Stamps are GPST as
nanoseconds of a calendar count from 1970 (time scale ``gpst``; UTC files get the leap seconds).

``.tag``: 60 bytes of text (``TIMETAG RTKLIB ...``), ``uint32 tick_f``, ``uint32 time``
(GPST calendar seconds), ``double`` fraction, then ``(uint32 tick_ms, uint32 filepos)`` pairs,
little-endian. The IMU CSV beside it (rtklibexplorer loggers: ``acc_x,acc_y,acc_z [g],
gyro_x,gyro_y,gyro_z [deg/s], tick [ms]``, no header) is timed as upstream does: GPST start =
time + fraction, end = start + last tag tick / 1000, and the IMU ticks are stretched linearly
between start and end. Its first and last lines are partial and skipped.
"""

from __future__ import annotations

import logging
import math
import re
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fgnav.errors import LogFormatError, TimeScaleError
from fgnav.io.checks import MAX_SIGMA, check_line_lengths, read_csv
from fgnav.io.raw import AccelUnit, GyroUnit, ImportOptions, RawLog, RawStream, Role, TopicInfo
from fgnav.timescales import GPS_EPOCH_UNIX_S, leap_seconds, utc_to_gpst_ns

logger = logging.getLogger(__name__)

_TAG_HEADER = 60


def _header(path: Path) -> tuple[list[str], int]:
    check_line_lengths(path, error=LogFormatError)
    names: list[str] = []
    skip = 0
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if not line.startswith("%"):
                break
            skip += 1
            if re.search(r"(GPST|UTC|JST)", line) and ("latitude" in line or "x-ecef" in line or "e-baseline" in line):
                names = line[1:].split()
    return names, skip


def read_pos(path: Path, opts: ImportOptions) -> RawLog:
    """Read an RTKLIB ``.pos`` solution into a :class:`RawLog` (GNSS stream only).

    Raises:
        LogFormatError: no column header, not a lat/lon/height solution, or a malformed row.
    """
    names, skip = _header(path)
    if not names:
        raise LogFormatError(f"{path}: no RTKLIB column header (a '%  GPST  latitude(deg) ...' line)")
    if "latitude(deg)" not in names:
        raise LogFormatError(
            f"{path}: only lat/lon/height solutions are supported; header has "
            f"{' '.join(names[:4])} (set RTKLIB's solution format to llh, degrees)"
        )
    scale = names[0]
    if scale not in ("GPST", "UTC"):
        raise LogFormatError(f"{path}: time system {scale} is not supported (GPST or UTC)")
    # the time takes two fields (date + time, or week + seconds) under one header name
    cols = ["t0", "t1", *names[1:]]
    df = read_csv(
        path,
        error=LogFormatError,
        what=f"an RTKLIB solution of {len(cols)} fields per row (as its header names)",
        sep=r"\s+",
        comment="%",
        header=None,
        names=cols,
        skiprows=skip,
        engine="c",
    )
    num = df.drop(columns=["t0", "t1"]).apply(pd.to_numeric, errors="coerce")
    if not pd.api.types.is_numeric_dtype(df["t0"]):
        stamp = pd.to_datetime(
            df["t0"].astype(str) + " " + df["t1"].astype(str), format="%Y/%m/%d %H:%M:%S.%f", errors="coerce"
        )
        bad_t = stamp.isna().to_numpy()
    else:
        week, tow = pd.to_numeric(df["t0"], errors="coerce"), pd.to_numeric(df["t1"], errors="coerce")
        bad_t = ~(
            np.isfinite(week) & np.isfinite(tow) & (week >= 0) & (week < 10000) & (tow >= 0) & (tow < 604800)
        ).to_numpy()
    bad = bad_t | ~np.isfinite(num.to_numpy(float)).all(axis=1)
    warnings = []
    if bad.any():
        if bad.all():
            raise LogFormatError(f"{path}: no row has a readable time and numeric fields (first data row: {skip + 1})")
        warnings.append(
            f"{int(bad.sum())} solution row(s) with an unreadable time or a missing or non-numeric field dropped "
            f"(first: data row {int(np.flatnonzero(bad)[0]) + 1})"
        )
    keep = ~bad
    # RTKLIB writes Q as 0-6 and cross terms of metres; anything else is a damaged row (sdun 1e308
    # squared is an infinite covariance). The diagonal sigmas are normalize's, as for every reader
    # (an absurd one is replaced by the rig's, warned)
    odd = ~np.isin(num["Q"].to_numpy(float), np.arange(7)) if "Q" in num.columns else np.zeros(len(num), bool)
    for c in ("sdne(m)", "sdeu(m)", "sdun(m)", "sdvne", "sdveu", "sdvun"):
        if c in num.columns:
            odd |= np.abs(num[c].to_numpy(float)) > MAX_SIGMA
    odd &= keep
    if odd.any():
        if odd.sum() == keep.sum():
            raise LogFormatError(
                f"{path}: no row has a quality flag Q of 0-6 and cross terms within +-{MAX_SIGMA:g} m "
                f"(first data row: {skip + 1})"
            )
        warnings.append(
            f"{int(odd.sum())} solution row(s) with a quality flag Q outside 0-6 or a cross term beyond "
            f"+-{MAX_SIGMA:g} m dropped (first: data row {int(np.flatnonzero(odd)[0]) + 1})"
        )
        keep &= ~odd
    if not keep.all():
        df, num = df.loc[keep].reset_index(drop=True), num.loc[keep].reset_index(drop=True)
    if not pd.api.types.is_numeric_dtype(df["t0"]):
        ns = stamp.loc[keep].to_numpy("datetime64[ns]").astype(np.int64)
    else:
        gps_week = pd.to_numeric(df["t0"]).to_numpy(float).astype(np.int64)
        ns = (gps_week * 604800 + GPS_EPOCH_UNIX_S) * 1_000_000_000 + np.round(
            pd.to_numeric(df["t1"]).to_numpy(float) * 1e9
        ).astype(np.int64)
    notes = [f"RTKLIB {scale} solution"]
    if scale == "UTC":
        try:
            leap = int(leap_seconds(ns[:1])[0]) if len(ns) else 0
            ns = utc_to_gpst_ns(ns)
        except TimeScaleError as err:
            raise LogFormatError(f"{path}: {err}") from err
        notes.append(f"UTC -> GPST (+{leap} s)")

    def col(name: str) -> np.ndarray:
        return num[name].to_numpy(float) if name in num.columns else np.full(len(num), np.nan)

    def signed_sq(x: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.sign(x) * x**2
        return out

    q = col("Q")
    out = pd.DataFrame(
        {
            "stamp_ns": ns,
            "lat": col("latitude(deg)"),
            "lon": col("longitude(deg)"),
            "h": col("height(m)"),
            "fix_ok": q >= 1,
            "q": q,
            "ns": col("ns"),
            "std_e": col("sde(m)"),
            "std_n": col("sdn(m)"),
            "std_u": col("sdu(m)"),
            "cov_ne": signed_sq(col("sdne(m)")),
            "cov_eu": signed_sq(col("sdeu(m)")),
            "cov_un": signed_sq(col("sdun(m)")),
            "msg_index": np.arange(len(num)),
        }
    )
    if "vn(m/s)" in num.columns:
        out["ve"], out["vn"], out["vu"] = col("ve(m/s)"), col("vn(m/s)"), col("vu(m/s)")
        out["std_ve"], out["std_vn"], out["std_vu"] = col("sdve"), col("sdvn"), col("sdvu")
        notes.append("velocities vn/ve/vu -> ve/vn/vu")
    notes.append("signed-root cross terms sdne/sdeu/sdun -> cov_ne/cov_eu/cov_un [m^2]")
    vc = pd.Series(q[np.isfinite(q)]).value_counts()
    counts = {int(k): int(v) for k, v in zip(vc.index.to_numpy(float), vc.to_numpy(np.int64), strict=True)}
    return RawLog(
        path=str(path),
        format="rtklib-pos",
        time_scale="gpst",
        streams=[RawStream(Role.GNSS, path.name, "rtklib/pos", out, notes=notes)],
        topics=[TopicInfo(path.name, "rtklib/pos", ns, Role.GNSS)],
        notes=[f"Q counts {counts}"],
        extra={"rtklib_q_counts": counts},
        warnings=warnings,
    )


def read_tag(path: Path) -> dict[str, Any]:
    """Read an RTKLIB ``.tag`` file.

    Returns:
        ``program`` (header text), ``tick_f``, ``start_gpst_ns`` (time + fraction) and the
        (N, 2) ``records`` array of ``tick_ms, filepos``.

    Raises:
        LogFormatError: too short, wrong header, or a torn record.
    """
    data = path.read_bytes()
    if len(data) < _TAG_HEADER + 16 or not data.startswith(b"TIMETAG"):
        raise LogFormatError(
            f"{path}: not an RTKLIB time-tag file (expected 'TIMETAG' and a 76-byte header, found {len(data)} bytes)"
        )
    tick_f, time_s, frac = struct.unpack_from("<IId", data, _TAG_HEADER)
    if not (math.isfinite(frac) and 0.0 <= frac < 1.0):
        raise LogFormatError(f"{path}: the start-time fraction {frac!r} is not in [0, 1): a damaged tag header")
    body = data[_TAG_HEADER + 16 :]
    if len(body) % 8:
        raise LogFormatError(
            f"{path}: record {len(body) // 8}: torn record ({len(body) % 8} trailing bytes); the file is truncated"
        )
    recs = np.frombuffer(body, dtype="<u4").reshape(-1, 2)
    back = np.flatnonzero(np.diff(recs[:, 0].astype(np.int64)) < 0)
    if len(back):
        raise LogFormatError(
            f"{path}: record {int(back[0]) + 1}: tick {int(recs[back[0] + 1, 0])} ms is before the previous "
            f"{int(recs[back[0], 0])} ms: a damaged tag file"
        )
    return {
        "program": data[:_TAG_HEADER].split(b"\0")[0].decode("ascii", "replace"),
        "tick_f": int(tick_f),
        "start_gpst_ns": int(time_s) * 1_000_000_000 + int(round(frac * 1e9)),
        "records": recs,
    }


def read_tagged_imu(path: Path, opts: ImportOptions) -> RawLog:
    """Read an rtklibexplorer IMU CSV timed by the ``.tag`` file beside it.

    Args:
        path: the IMU CSV; ``path.tag`` must exist.
        opts: ``allow_partial`` keeps a torn last tag record out.

    Raises:
        LogFormatError: bad tag file, or fewer than 3 IMU lines.
    """
    tag_path = path.with_name(path.name + ".tag")
    tag = read_tag(tag_path)
    recs = tag["records"]
    if not len(recs):
        raise LogFormatError(f"{tag_path}: no tag records")
    import warnings as _warnings

    check_line_lengths(path, error=LogFormatError)
    try:
        with _warnings.catch_warnings(record=True) as caught:
            _warnings.simplefilter("always", pd.errors.ParserWarning)
            df = pd.read_csv(
                path,
                header=None,
                names=["ax", "ay", "az", "wx", "wy", "wz", "tick"],
                on_bad_lines="warn",
                engine="c",
                dtype=float,
            )
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError, UnicodeDecodeError, OverflowError) as err:
        raise LogFormatError(f"{path}: not an IMU CSV acc_x..gyro_z,tick ({str(err).splitlines()[0][:200]})") from err
    skipped = sum(
        str(w.message).count("Skipping line") for w in caught if issubclass(w.category, pd.errors.ParserWarning)
    )
    warnings = [f"{skipped} line(s) with more than 7 fields skipped"] if skipped else []
    if len(df) < 3:
        raise LogFormatError(f"{path}: {len(df)} IMU line(s); at least 3 are needed")
    df = df.iloc[1:-1].reset_index(drop=True)  # the first and last lines are partial (logger start/stop)
    df["msg_index"] = np.arange(1, len(df) + 1)
    tick = df["tick"].to_numpy(float)
    ok = np.isfinite(tick)
    if ok.sum() < 2:
        raise LogFormatError(f"{path}: fewer than 2 IMU lines with a tick (the 7th field, ms)")
    t0, t1 = tick[ok][0], tick[ok][-1]
    start = tag["start_gpst_ns"]
    end = start + int(recs[-1, 0]) * 1_000_000
    tag_span, imu_span = (end - start) / 1e9, (t1 - t0) / 1e3
    if not (imu_span > 0 and abs(tag_span / imu_span - 1.0) < 0.01):
        raise LogFormatError(
            f"{path}: the IMU ticks span {imu_span:.3f} s but its tag file {tag_path.name} {tag_span:.3f} s; they "
            f"must agree within 1 % (a damaged tick or tag file?)"
        )
    rel = np.round(np.where(ok, tick - t0, 0.0) / (t1 - t0) * (end - start)).astype(np.int64)
    df["stamp_ns"] = np.where(ok, start + rel, -1)
    df = df.loc[ok]
    scale_ppm = ((end - start) / 1e6 / (t1 - t0) - 1.0) * 1e6
    notes = [
        "first and last CSV lines skipped (partial)",
        f"IMU ticks stretched linearly onto the tag span: start {start / 1e9:.3f}, end {end / 1e9:.3f} "
        f"(GPST calendar s); clock scale {scale_ppm:+.1f} ppm",
        "axes: the IMU's own (no frame conversion)",
    ]
    stream = RawStream(
        Role.IMU,
        path.name,
        "rtklibexplorer/imu-csv",
        df.drop(columns=["tick"]),
        AccelUnit.G,
        GyroUnit.DEGPS,
        notes,
    )
    return RawLog(
        warnings=warnings,
        path=str(path),
        format="rtklib-tagged-imu-csv",
        imu_stamp="instantaneous",  # register reads at each tick
        time_scale="gpst",
        streams=[stream],
        topics=[TopicInfo(path.name, "rtklibexplorer/imu-csv", df["stamp_ns"].to_numpy(np.int64), Role.IMU)],
        notes=[f"time tag {tag_path.name}: {tag['program']}, {len(recs)} records"],
        extra={
            "tag": {
                "file": str(tag_path),
                "program": tag["program"],
                "start_gpst_ns": start,
                "end_gpst_ns": end,
                "records": len(recs),
            }
        },
    )
