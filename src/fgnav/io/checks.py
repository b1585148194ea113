# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Plausibility checks shared by the flight-folder reader and the log normalization.

Limits (``docs/robustness.md``): values beyond them cannot come from a working sensor, so a
row holding one is damaged. The flight-folder reader (the CSV contract is fgnav's own,
normalized format) refuses such rows with a one-line error naming the row; the importers drop
them with a warning. Unit mistakes (g for m/s^2, deg/s for rad/s, radians for degrees, ms for s)
and streams on different clocks are errors that name the fix.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

MAX_ACCEL = 2000.0
"""Largest plausible |specific force| [m/s^2] (about 200 g, beyond any IMU's range)."""
MAX_GYRO = 100.0
"""Largest plausible |angular rate| [rad/s] (about 5700 deg/s, beyond any gyro's range)."""
DEGPS_RATE = 10.0
"""A 99.9th percentile of |angular rate| above this [rad/s] is taken as deg/s."""
MAX_GNSS_JUMP = 2000.0
"""Largest plausible speed between consecutive GNSS fixes [m/s]."""
MAX_VELOCITY = 1000.0
"""Largest plausible GNSS velocity component [m/s]."""
HEIGHT_RANGE = (-2000.0, 100_000.0)
"""Plausible ellipsoidal heights [m]."""
MAX_RANGE = 1.0e6
"""Largest plausible laser/radar range [m]."""
MAX_SIGMA = 1000.0
"""A GNSS sigma above this [m or m/s] is absurd."""
IMU_DT_RANGE = (1e-4, 1.0)
"""Plausible median IMU sample interval [s] (1 Hz .. 10 kHz)."""
TIME_JUMP_S = 3600.0
"""A stamp interval above this [s] is a time jump, not a gap."""


MAX_LINE = 65_536
"""Longest line [characters] a text log may have (sensor rows are a few hundred)."""


def check_line_lengths(path: Path, *, error: type[Exception], limit: int = MAX_LINE) -> None:
    """Refuse a text file with a line longer than ``limit`` (a damaged or binary file).

    Scans the bytes with numpy (GB/s), so pandas never tokenizes a 200 000-field line.
    """
    try:
        fh = open(path, "rb")
    except OSError as err:
        raise error(f"{path}: cannot read ({err.strerror or err})") from err
    with fh:
        line, run, pos = 1, 0, 0
        while chunk := fh.read(1 << 24):
            nl = np.flatnonzero(np.frombuffer(chunk, np.uint8) == 10)
            starts = np.concatenate([[-1 - run], nl])
            ends = np.concatenate([nl, [len(chunk)]])
            lengths = ends - starts - 1
            worst = int(np.argmax(lengths))
            if lengths[worst] > limit:
                raise error(
                    f"{path}: line {line + worst} is longer than {limit} characters "
                    f"(at byte {pos + int(starts[worst]) + 1}): not a text log"
                )
            run = int(lengths[-1])
            line += len(nl)
            pos += len(chunk)


def read_csv(path: Path, *, error: type[Exception], what: str = "a readable CSV file", **kwargs: Any) -> pd.DataFrame:
    """``pandas.read_csv`` that refuses what it would otherwise guess at or drop quietly.

    A data row with more fields than the header (pandas would turn the extra ones into an index,
    or drop them with a ``ParserWarning``) is an error; a UTF-8 byte-order mark is accepted.

    Args:
        path: the file.
        error: exception class to raise (one line naming the file).
        what: what the file should be, for the message.
        kwargs: further ``pandas.read_csv`` arguments.
    """
    import warnings

    check_line_lengths(path, error=error)
    kwargs.setdefault("encoding", "utf-8-sig")
    if kwargs.get("header", "infer") is not None or "names" in kwargs:
        kwargs.setdefault("index_col", False)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", pd.errors.ParserWarning)
            df: pd.DataFrame = pd.read_csv(path, **kwargs)
    except pd.errors.EmptyDataError as err:
        raise error(f"{path}: empty file; expected {what}") from err
    except pd.errors.ParserWarning as err:
        raise error(f"{path}: not {what}: a row has more fields than the header") from err
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError, OverflowError, IndexError) as err:
        raise error(
            f"{path}: not {what}: {str(err).splitlines()[0][:200] if str(err) else type(err).__name__}"
        ) from err
    except OSError as err:
        raise error(f"{path}: cannot read ({err.strerror or err})") from err
    return df


MAX_STAMP_S = 4.0e9
"""Largest |time| [s] a stamp may have (about 126 years: int64 nanoseconds hold 292)."""


def seconds_to_ns(t_s: np.ndarray, *, where: str, error: type[Exception], first_row: int = 2) -> np.ndarray:
    """Seconds to int64 nanoseconds, refusing what int64 cannot hold.

    Args:
        t_s: (N,) times [s].
        where: file (and column) for the message.
        error: exception class to raise.
        first_row: file row of ``t_s[0]`` (2 under a header row).

    Raises:
        error: naming the first row whose time is not finite or beyond :data:`MAX_STAMP_S`.
    """
    t = np.asarray(t_s, float)
    bad = ~np.isfinite(t) | (np.abs(t) > MAX_STAMP_S)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise error(
            f"{where}: row {i + first_row}: time {show(t[i])} s is not a plausible stamp (|t| <= {MAX_STAMP_S:g} s)"
        )
    out: np.ndarray = np.round(t * 1e9).astype(np.int64)
    return out


def show(value: object) -> str:
    """A value for an error message: plain Python text, never a numpy repr."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return repr(float(value)) if math.isfinite(value) else str(value)
    if isinstance(value, str):
        return repr(value[:40] + ("..." if len(value) > 40 else ""))
    return repr(value)


def imu_out_of_range(acc: np.ndarray, gyro: np.ndarray) -> np.ndarray:
    """(N,) True where |a| > :data:`MAX_ACCEL` or |w| > :data:`MAX_GYRO` (or not finite)."""
    with np.errstate(invalid="ignore", over="ignore"):
        an = np.linalg.norm(acc, axis=1)
        wn = np.linalg.norm(gyro, axis=1)
        bad: np.ndarray = ~(np.isfinite(an) & np.isfinite(wn)) | (an > MAX_ACCEL) | (wn > MAX_GYRO)
    return bad


def enu_of(lat: np.ndarray, lon: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(N, 3) ENU positions [m] at the median fix (for jump checks)."""
    from fgnav.frames import geodetic2enu

    o = (float(np.median(lat)), float(np.median(lon)), float(np.median(h)))
    enu: np.ndarray = geodetic2enu(lat, lon, h, o)
    return enu


def gnss_jumps(t: np.ndarray, lat: np.ndarray, lon: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(N,) True for fixes that jump from both neighbours faster than :data:`MAX_GNSS_JUMP`.

    An end fix is flagged when the link to its neighbour is too fast and the neighbour's other
    link is not. Repeated until no fix is flagged, so short runs of bad fixes go too.
    """
    bad = np.zeros(len(t), bool)
    for _ in range(10):
        idx = np.flatnonzero(~bad)
        if len(idx) < 3:
            break
        enu = enu_of(lat[idx], lon[idx], h[idx])
        with np.errstate(divide="ignore", invalid="ignore"):
            v = np.linalg.norm(np.diff(enu, axis=0), axis=1) / np.maximum(np.diff(t[idx]), 1e-9)
        fast = v > MAX_GNSS_JUMP
        if not fast.any():
            break
        prev = np.concatenate([[False], fast])
        nxt = np.concatenate([fast, [False]])
        flag = prev & nxt
        flag[0] |= fast[0] and (len(fast) < 2 or not fast[1])
        flag[-1] |= fast[-1] and (len(fast) < 2 or not fast[-2])
        if not flag.any():
            # two-fix runs: drop the fix farther from the median
            med = np.median(enu, axis=0)
            k = int(np.flatnonzero(fast)[0])
            far = k if np.linalg.norm(enu[k] - med) > np.linalg.norm(enu[k + 1] - med) else k + 1
            flag[far] = True
        bad[idx[flag]] = True
    return bad


def looks_like_radians(lat: np.ndarray, lon: np.ndarray, t: np.ndarray, gnss: pd.DataFrame) -> bool | None:
    """Whether lat/lon [deg] are in fact radians: True, False, or None when it cannot tell.

    Every fix within +-pi/2, +-pi is suspicious (it would be within 1.6 deg of the equator and
    3.1 deg of Greenwich, in the Gulf of Guinea); the GNSS velocity decides: the distance
    covered as degrees and as radians is compared with the distance the velocity implies.
    """
    if not len(lat) or (np.abs(lat) > math.pi / 2).any() or (np.abs(lon) > math.pi).any():
        return False
    if not all(c in gnss.columns for c in ("ve", "vn")) or len(t) < 2:
        return None
    ve, vn = gnss["ve"].to_numpy(float), gnss["vn"].to_numpy(float)
    ok = np.isfinite(ve) & np.isfinite(vn)
    if ok.sum() < 2:
        return None
    dt = np.diff(t)
    moved = float(np.nansum(np.hypot(ve, vn)[1:] * dt))
    if moved < 5.0:
        return None
    h = np.zeros(len(lat))
    as_deg = float(np.linalg.norm(np.diff(enu_of(lat, lon, h), axis=0), axis=1).sum())
    as_rad = float(np.linalg.norm(np.diff(enu_of(np.degrees(lat), np.degrees(lon), h), axis=0), axis=1).sum())
    return abs(math.log(max(as_rad, 1e-9) / moved)) < abs(math.log(max(as_deg, 1e-9) / moved))


def span_margin(lo: float, hi: float) -> float:
    """How far [s] an aiding stamp may lie outside the IMU's span ``lo .. hi`` and still count as inside it."""
    return max(1.0, 0.05 * (hi - lo))


def inside_imu_span(t: np.ndarray, imu_t: np.ndarray) -> np.ndarray:
    """(M,) True for the stamps ``t`` within the IMU's span ``imu_t[0] .. imu_t[-1]`` widened by :func:`span_margin`."""
    if not len(imu_t):
        return np.ones(len(t), bool)
    lo, hi = float(imu_t[0]), float(imu_t[-1])
    m = span_margin(lo, hi)
    out: np.ndarray = (t >= lo - m) & (t <= hi + m)
    return out


def time_base_problem(imu_t: np.ndarray, others: Mapping[str, np.ndarray]) -> str | None:
    """Why the streams cannot share one time base in seconds, or None.

    Args:
        imu_t: (N,) IMU stamps [s].
        others: stream name -> (M,) stamps [s] of the aiding streams.

    Returns:
        A sentence naming the fix (IMU time in ms, a stream in ms, or different clocks).
    """
    if len(imu_t) > 1:
        dt = float(np.median(np.diff(imu_t)))
        if dt > IMU_DT_RANGE[1]:
            return (
                f"the IMU samples are {dt:.4g} s apart (median): not an IMU rate; is the time in ms "
                f"(the contract wants seconds; `fgnav import --time-unit ms` converts)?"
            )
    if not len(imu_t):
        return None
    lo, hi = float(imu_t[0]), float(imu_t[-1])
    for name, t in others.items():
        if not len(t) or inside_imu_span(t, imu_t).any():
            continue
        if inside_imu_span(t / 1000.0, imu_t).any():
            hint = f"is the {name} time in ms (divide by 1000)?"
        elif inside_imu_span(t * 1000.0, imu_t).any():
            hint = "is the IMU time in ms (divide it by 1000)?"
        else:
            hint = "do the streams share one clock (rig time offsets, or logs from different sources)?"
        return (
            f"the {name} stamps ({t[0]:.6g} .. {t[-1]:.6g} s) do not overlap the IMU's ({lo:.6g} .. {hi:.6g} s); {hint}"
        )
    return None


def static_accel(acc: np.ndarray, rate_hz: float) -> float:
    """Median |a| over the quietest 1 s window (:func:`fgnav.io.normalize.quiet_window_accel`)."""
    from fgnav.io.normalize import quiet_window_accel

    return quiet_window_accel(acc, window=max(10, min(int(round(rate_hz)), max(len(acc) // 2, 1))))


def rate_p999(gyro: np.ndarray) -> float:
    """99.9th percentile of |angular rate| (in the data's unit)."""
    return float(np.percentile(np.linalg.norm(gyro, axis=1), 99.9)) if len(gyro) else 0.0
