# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The reliability campaign of the readers: cases, a sandboxed runner and the outcome classes.

A case is one reader (:data:`READERS`), the seed recording with at most one fault built in
(:data:`fgnav.testing.seeds.FAULTS`) and at most one mutation of one of its files
(:mod:`fgnav.testing.mutate`). :func:`run_case` runs it in a forked child with a time limit
and its stdout/stderr captured at the file-descriptor level; the outcome is one of
:data:`OUTCOMES`:

- ``accepted``: read, and what was read passes :func:`flight_problems` / :func:`rig_problems`;
- ``warned``: read with warnings (the damage reported and dropped), plausible;
- ``error``: a one-line :class:`~fgnav.errors.FgnavError` naming the file;
- ``bad_message``: an FgnavError, but several lines, no file name, or a numpy repr in it;
- ``traceback``: any other exception;
- ``hang``: over the time limit;
- ``garbage``: accepted with implausible content (NaN, backward or jumping time, absurd
  values, units off, a stream silently lost), or a must-detect fault accepted without a word;
- ``truncation``: a file cut inside a record read as complete, with data lost;
- ``boundary_cut``: a ULog/DataFlash file cut exactly between records (a complete shorter log:
  nothing in the file can tell).

``noisy`` is counted besides: a case whose third-party libraries printed more than
:data:`NOISE_LINES` lines.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import shutil
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fgnav.testing import seeds
from fgnav.testing.mutate import (
    BINARY_KINDS,
    RIG_KINDS,
    TEXT_KINDS,
    Expect,
    Mutation,
    TextLayout,
    mutate_bytes,
    mutate_rig,
    mutate_text,
)

OUTCOMES = (
    "accepted",
    "warned",
    "error",
    "bad_message",
    "traceback",
    "hang",
    "garbage",
    "truncation",
    "boundary_cut",
)
NOISE_LINES = 20
"""More printed lines than this in one case is third-party noise."""
TIME_LIMIT_S = 20.0


@dataclass(frozen=True)
class Target:
    """A file of a seed that mutations hit.

    Attributes:
        pattern: glob of the file inside the case folder.
        kind: ``text``, ``binary`` or ``rig``.
        layout: line layout of a text file.
        boundaries: offsets of record ends of a binary file (cuts there are undetectable).
    """

    pattern: str
    kind: str
    layout: TextLayout = field(default_factory=TextLayout)
    boundaries: Callable[[bytes], set[int]] | None = None


@dataclass(frozen=True)
class ReaderSpec:
    """One row of the campaign table.

    Attributes:
        name: row label.
        text: a text format (1000 cases by default) rather than a binary one (300).
        write: writes the seed recording into a case folder.
        read: reads a case folder (returns a Flight, or a Rig).
        cli: the ``fgnav`` arguments that read the same folder (``{d}`` and ``{out}`` filled in).
        targets: files mutations hit (the first one twice as often).
        faults: the faults of :data:`~fgnav.testing.seeds.FAULTS` this format can carry.
    """

    name: str
    text: bool
    write: Callable[[seeds.SeedData, Path], object]
    read: Callable[[Path], Any]
    cli: tuple[str, ...]
    targets: tuple[Target, ...]
    faults: tuple[str, ...] = ()


_TRACK_OPT = f"{seeds.TRACK_TOPIC}:range=point.x,azimuth=point.y,elevation=point.z,station=laser1"
_ALL = tuple(seeds.FAULTS)
_NO_TRACK = tuple(f for f in _ALL if not f.startswith("track_"))
_IMU_ONLY = tuple(f for f in _ALL if f.startswith("imu_") or f == "none")


def _opts_track() -> Any:
    from fgnav.io.raw import ImportOptions, TrackMapping

    return ImportOptions(tracks={seeds.TRACK_TOPIC: TrackMapping("point.x", "point.y", "point.z", station="laser1")})


def _read_log(rel: str, *extra: str, options: Callable[[], Any] | None = None) -> Callable[[Path], Any]:
    def read(d: Path) -> Any:
        from fgnav.io.readers import read_log

        return read_log(d / rel, options() if options else None, extra=[d / e for e in extra])

    return read


def _options_columns(*, columns: dict[str, str]) -> Any:
    from fgnav.io.raw import ImportOptions

    return ImportOptions(columns=columns)


def _options_local() -> Any:
    from fgnav.io.raw import ImportOptions

    return ImportOptions(local_origin=seeds.LOCAL_ORIGIN)


def _read_flight(d: Path) -> Any:
    from fgnav.io import read_flight_csv

    return read_flight_csv(d / "flight")


def _read_rig(d: Path) -> Any:
    from fgnav.rig import load_rig

    return load_rig(d / "rig.yaml")


def _write_rig(data: seeds.SeedData, d: Path) -> None:
    seeds.write_rig(d / "rig.yaml")


_GNSS_LAYOUT = TextLayout(optional_cols=(4, 5, 6, 7, 8, 9))
_HEADERLESS = TextLayout(header=False)
_YAML = TextLayout(header=False, time_col=None, ordered=False)

READERS: dict[str, ReaderSpec] = {
    "csv contract": ReaderSpec(
        "csv contract",
        True,
        lambda s, d: seeds.write_flight_folder(s, d / "flight"),
        _read_flight,
        ("import", "{d}/flight", "-o", "{out}"),
        (
            Target("flight/imu.csv", "text"),
            Target("flight/gnss.csv", "text", _GNSS_LAYOUT),
            Target("flight/laser.csv", "text", TextLayout(text_cols=(4,))),
            Target("flight/radar.csv", "text", TextLayout(text_cols=(4,))),
        ),
        _ALL,
    ),
    "rig yaml": ReaderSpec(
        "rig yaml", True, _write_rig, _read_rig, ("rig", "check", "{d}/rig.yaml"), (Target("rig.yaml", "rig"),)
    ),
    "ros1 bag": ReaderSpec(
        "ros1 bag",
        False,
        lambda s, d: seeds.write_ros1_bag(s, d / "log.bag"),
        _read_log("log.bag", options=_opts_track),
        ("import", "{d}/log.bag", "--track", _TRACK_OPT, "-o", "{out}"),
        (Target("log.bag", "binary"),),
        _ALL,
    ),
    "ros2 sqlite3": ReaderSpec(
        "ros2 sqlite3",
        False,
        lambda s, d: seeds.write_ros2_bag(s, d / "bag"),
        _read_log("bag", options=_opts_track),
        ("import", "{d}/bag", "--track", _TRACK_OPT, "-o", "{out}"),
        (Target("bag/*.db3", "binary"), Target("bag/metadata.yaml", "text", _YAML)),
        _ALL,
    ),
    "ros2 mcap": ReaderSpec(
        "ros2 mcap",
        False,
        lambda s, d: seeds.write_ros2_bag(s, d / "bag", storage="mcap"),
        _read_log("bag", options=_opts_track),
        ("import", "{d}/bag", "--track", _TRACK_OPT, "-o", "{out}"),
        (Target("bag/*.mcap", "binary"), Target("bag/metadata.yaml", "text", _YAML)),
        _ALL,
    ),
    "mcap": ReaderSpec(
        "mcap",
        False,
        lambda s, d: seeds.write_mcap(s, d / "log.mcap"),
        _read_log("log.mcap", options=_opts_track),
        ("import", "{d}/log.mcap", "--track", _TRACK_OPT, "-o", "{out}"),
        (Target("log.mcap", "binary"),),
        _ALL,
    ),
    "px4 ulog": ReaderSpec(
        "px4 ulog",
        False,
        lambda s, d: seeds.write_ulog(s, d / "log.ulg"),
        _read_log("log.ulg"),
        ("import", "{d}/log.ulg", "-o", "{out}"),
        (Target("log.ulg", "binary", boundaries=seeds.ulog_message_ends),),
        _NO_TRACK,
    ),
    "dataflash": ReaderSpec(
        "dataflash",
        False,
        lambda s, d: seeds.write_dataflash(s, d / "log.bin"),
        _read_log("log.bin"),
        ("import", "{d}/log.bin", "-o", "{out}"),
        (Target("log.bin", "binary", boundaries=seeds.dataflash_record_ends),),
        _NO_TRACK,
    ),
    "rtklib .pos": ReaderSpec(
        "rtklib .pos",
        True,
        lambda s, d: seeds.write_rtklib(s, d / "rtk"),
        _read_log("rtk/imu.csv", "rtk/gnss.pos"),
        ("import", "{d}/rtk/imu.csv", "{d}/rtk/gnss.pos", "-o", "{out}"),
        (
            # fields 13, 14 and 21-23 (age, ratio, velocity cross terms) are not read
            Target(
                "rtk/gnss.pos",
                "text",
                TextLayout(header=False, time_col=None, comment=("%",), text_cols=(13, 14, 21, 22, 23)),
            ),
        ),
        _NO_TRACK,
    ),
    "rtklib .tag": ReaderSpec(
        "rtklib .tag",
        False,
        lambda s, d: seeds.write_rtklib(s, d / "rtk"),
        _read_log("rtk/imu.csv", "rtk/gnss.pos"),
        ("import", "{d}/rtk/imu.csv", "{d}/rtk/gnss.pos", "-o", "{out}"),
        (
            Target("rtk/imu.csv.tag", "binary", boundaries=lambda raw: {76 + 8 * k for k in range(len(raw) // 8)}),
            Target("rtk/imu.csv", "text", TextLayout(header=False, time_col=6, ignored_rows=(0, -1))),
        ),
        _NO_TRACK,
    ),
    "i2nav text": ReaderSpec(
        "i2nav text",
        True,
        lambda s, d: seeds.write_i2nav(s, d / "i2"),
        _read_log("i2/imu.txt", "i2/gnss.txt"),
        ("import", "{d}/i2/imu.txt", "{d}/i2/gnss.txt", "-o", "{out}"),
        (
            Target("i2/imu.txt", "text", TextLayout(header=False, ignored_rows=(0,))),
            Target("i2/gnss.txt", "text", _HEADERLESS),
        ),
        _NO_TRACK,
    ),
    "csv column map": ReaderSpec(
        "csv column map",
        True,
        lambda s, d: seeds.write_mapped_csv(s, d / "m.csv"),
        _read_log(
            "m.csv",
            options=lambda: _options_columns(columns=dict(seeds.MAPPED_COLUMNS)),
        ),
        (
            "import",
            "{d}/m.csv",
            "--columns",
            ",".join(f"{k}={v}" for k, v in seeds.MAPPED_COLUMNS.items()),
            "-o",
            "{out}",
        ),
        (Target("m.csv", "text", TextLayout(text_cols=(1,))),),
        _IMU_ONLY,
    ),
    "csv local positions": ReaderSpec(
        "csv local positions",
        True,
        lambda s, d: seeds.write_local_positions(s, d / "lp"),
        _read_log("lp/imu.csv", "lp/pos.csv", options=_options_local),
        (
            "import",
            "{d}/lp/imu.csv",
            "{d}/lp/pos.csv",
            "--local-origin",
            ",".join(f"{v:g}" for v in seeds.LOCAL_ORIGIN),
            "-o",
            "{out}",
        ),
        (Target("lp/pos.csv", "text", TextLayout()), Target("lp/imu.csv", "text", TextLayout())),
        # positions only: no sigma and no velocity columns to damage
        tuple(f for f in _NO_TRACK if "sigma" not in f),
    ),
}


@dataclass(frozen=True)
class Case:
    """One campaign case: a reader, a fault (or ``none``) and a mutation of one target (or None)."""

    reader: str
    index: int
    fault: str = "none"
    target: int = 0
    mutation: Mutation | None = None

    def __str__(self) -> str:
        what = f"fault {self.fault}" if self.mutation is None else f"{self.mutation} on target {self.target}"
        return f"{self.reader} #{self.index}: {what}"


def make_cases(reader: str, n: int, *, seed: int = 16) -> list[Case]:
    """``n`` deterministic cases of one reader: about a quarter faults, the rest mutations."""
    spec = READERS[reader]
    rng = np.random.default_rng([seed, sum(map(ord, reader))])
    faults = [f for f in spec.faults if f != "none"]
    out = []
    for i in range(n):
        if faults and rng.random() < 0.25:
            out.append(Case(reader, i, fault=str(faults[int(rng.integers(len(faults)))])))
            continue
        k = int(rng.integers(len(spec.targets) + 1))
        k = 0 if k >= len(spec.targets) else k
        tgt = spec.targets[k]
        kinds = {"text": TEXT_KINDS, "binary": BINARY_KINDS, "rig": RIG_KINDS}[tgt.kind]
        m = Mutation(
            str(kinds[int(rng.integers(len(kinds)))]), float(rng.random()), float(rng.random()), int(rng.integers(1000))
        )
        out.append(Case(reader, i, target=k, mutation=m))
    return out


# ---- plausibility of what was accepted ----------------------------------------------------


def flight_problems(flight: Any, reference: Any | None = None) -> list[str]:
    """What is implausible in an accepted flight (empty: nothing).

    Args:
        flight: the :class:`~fgnav.io.flight.Flight` a reader returned.
        reference: the flight read from the unmutated seed, to tell lost streams and radians.
    """
    out: list[str] = []
    # documented "unknown" values of optional columns
    allowed_nan = {"ve", "vn", "vu", "std_e", "std_n", "std_u", "std_ve", "std_vn", "std_vu"}
    allowed_nan |= {"std_roll", "std_pitch", "std_yaw", "seq"}
    for name, df in flight.streams().items():
        for c in df.columns:
            if c == "station" or c in allowed_nan or df[c].dtype == object:
                continue
            v = df[c].to_numpy(float)
            if not np.isfinite(v).all():
                out.append(f"{name}.{c}: non-finite values")
        t = df["t"].to_numpy(float)
        if len(t) > 1 and (np.diff(t) <= 0).any():
            out.append(f"{name}: time not increasing")
        if len(t) > 1 and np.diff(t).max() > 3600.0:
            out.append(f"{name}: time jumps by {np.diff(t).max():.3g} s")
    imu = flight.imu
    t = imu["t"].to_numpy(float)
    acc = imu[["ax", "ay", "az"]].to_numpy(float)
    gyr = imu[["wx", "wy", "wz"]].to_numpy(float)
    if len(t) > 1:
        dt = float(np.median(np.diff(t)))
        if not 1e-4 <= dt <= 1.0:
            out.append(f"imu: median interval {dt:.3g} s")
    an, wn = np.linalg.norm(acc, axis=1), np.linalg.norm(gyr, axis=1)
    if np.nanmax(an, initial=0) > 2000 or np.nanmax(wn, initial=0) > 100:
        out.append("imu: values beyond any sensor's range")
    from fgnav.io.normalize import quiet_window_accel

    if len(acc) > 10:
        static = quiet_window_accel(acc, window=min(50, len(acc) // 2))
        if not 7.0 <= static <= 13.0:
            out.append(f"imu: static |a| = {static:.3g} (not m/s^2 with gravity)")
        if float(np.percentile(wn, 99.9)) > 10.0:
            out.append("imu: angular rates look like deg/s")
    span = (t[0], t[-1]) if len(t) else (0.0, 0.0)
    g = flight.gnss
    if g is not None and len(g):
        lat, lon, h = (g[c].to_numpy(float) for c in ("lat", "lon", "h"))
        if (np.abs(lat) > 90).any() or (np.abs(lon) > 180).any() or ((h < -2000) | (h > 1e5)).any():
            out.append("gnss: position out of range")
        ref_g = reference.gnss if reference is not None else None
        if ref_g is not None and len(ref_g) and np.abs(ref_g["lat"]).max() > 2 and (np.abs(lat) < 1.6).all():
            out.append("gnss: lat/lon look like radians")
        tg = g["t"].to_numpy(float)
        if not ((tg >= span[0] - 1.0) & (tg <= span[1] + 1.0)).any():
            out.append("gnss: no epoch inside the IMU span")
        if len(tg) > 1:
            from fgnav.frames import geodetic2enu

            enu = geodetic2enu(lat, lon, h, (float(np.median(lat)), float(np.median(lon)), float(np.median(h))))
            speed = np.linalg.norm(np.diff(enu, axis=0), axis=1) / np.maximum(np.diff(tg), 1e-9)
            if (speed > 2000).any():
                out.append(f"gnss: fixes {speed.max():.3g} m/s apart")
        for c in ("std_e", "std_n", "std_u", "std_ve", "std_vn", "std_vu"):
            if c in g.columns:
                s = g[c].to_numpy(float)
                s = s[np.isfinite(s)]
                if ((s <= 0) | (s > 1000)).any():
                    out.append(f"gnss.{c}: sigma out of range")
        for c in ("ve", "vn", "vu"):
            if c in g.columns and (np.abs(g[c].to_numpy(float)) > 1000).any():
                out.append(f"gnss.{c}: velocity out of range")
    for name in ("laser", "radar"):
        df = getattr(flight, name)
        if df is None or not len(df):
            continue
        r, az, el = (df[c].to_numpy(float) for c in ("range", "azimuth", "elevation"))
        if (r <= 0).any() or (r > 1e6).any() or (np.abs(az) > 2 * np.pi).any() or (np.abs(el) > np.pi / 2).any():
            out.append(f"{name}: range/angles out of range")
        tt = df["t"].to_numpy(float)
        if not ((tt >= span[0] - 1.0) & (tt <= span[1] + 1.0)).any():
            out.append(f"{name}: no epoch inside the IMU span")
    if reference is not None:
        # the navigation streams; the optional alignment streams (attitude, mag, heading, events)
        # are not the campaign's subject
        for name in ("imu", "gnss", "laser", "radar"):
            if name in reference.streams() and getattr(flight, name) is None:
                out.append(f"{name}: stream lost")
    return out


RIG_LIMITS = {
    "noise density / random walk": (0.0, 10.0),
    "lever arm": (-100.0, 100.0),
    "sigma": (0.0, 1e4),
    "time offset": (-3600.0, 3600.0),
}


def rig_problems(rig: Any) -> list[str]:
    """What is implausible in an accepted rig (empty: nothing); limits of ``docs/robustness.md``."""
    out: list[str] = []
    imu = rig.imu
    vals = {
        "imu noise": [
            imu.accelerometer_noise_density,
            imu.accelerometer_random_walk,
            imu.gyroscope_noise_density,
            imu.gyroscope_random_walk,
            imu.accel_bias_sigma,
            imu.gyro_bias_sigma,
        ],
    }
    for v in vals["imu noise"]:
        if not (np.isfinite(v) and 0 < v <= 10.0):
            out.append(f"imu noise value {v}")
    for tri in (imu.accel, imu.gyro):
        if not all(0.5 <= s <= 2.0 for s in tri.scale) or not all(abs(m) <= 0.5 for m in tri.misalignment):
            out.append("imu intrinsics out of range")
        if not all(np.isfinite(b) and abs(b) <= 100 for b in tri.bias):
            out.append("imu bias out of range")
    if not np.allclose(np.asarray(imu.body_R_imu) @ np.asarray(imu.body_R_imu).T, np.eye(3), atol=1e-6):
        out.append("imu mounting is not a rotation")
    if abs(imu.time_offset_s) > 3600:
        out.append("imu time offset out of range")
    g = rig.gnss
    if any(abs(x) > 100 for x in g.lever_arm):
        out.append("gnss lever arm out of range")
    if any(not 0 < s <= 1e3 for s in (*g.sigma_pos, *g.sigma_vel)):
        out.append("gnss sigma out of range")
    if any(not 0 <= s <= 1e3 for s in g.sigma_pos_correlated) or not 0 <= g.correlation_time_s <= 1e6:
        out.append("gnss correlated error out of range")
    if abs(g.time_offset_s) > 3600 or not 0 < g.robust.threshold <= 100:
        out.append("gnss time offset / robust threshold out of range")
    if not isinstance(g.use_velocity, bool) or not isinstance(imu.earth_rotation, bool):
        out.append("a flag is not a boolean")
    if rig.origin is not None:
        lat, lon, h = rig.origin
        if not (-90 <= lat <= 90 and -180 <= lon <= 360 and -2000 <= h <= 1e5):
            out.append("origin out of range")
    for st in rig.stations:
        for ch in (st.range, st.azimuth, st.elevation):
            if not 0.5 <= ch.scale <= 2.0 or not all(np.isfinite(c) and 0 <= c <= 1e4 for c in ch.sigma_poly):
                out.append(f"station {st.id}: channel out of range")
        p = st.position_enu or ()
        if any(abs(x) > 1e6 for x in p) or abs(st.time_offset_s) > 3600 or any(abs(x) > 100 for x in st.body_p_target):
            out.append(f"station {st.id}: position/offset out of range")
    return out


# ---- running one case ---------------------------------------------------------------------


@contextlib.contextmanager
def _captured_fds() -> Iterator[Path]:
    """Send file descriptors 1 and 2 (C libraries included) to a temporary file."""
    fd, name = tempfile.mkstemp(prefix="fgnav-fuzz-", suffix=".out")
    saved = os.dup(1), os.dup(2)
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    try:
        yield Path(name)
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(fd)
        os.close(saved[0])
        os.close(saved[1])


def prepare(case: Case, root: Path, cache: dict[tuple[str, str], Path]) -> tuple[Path, Expect]:
    """Build the case folder under ``root``: the seed (with its fault), then the mutation."""
    spec = READERS[case.reader]
    key = (case.reader, case.fault)
    if key not in cache:
        base = Path(tempfile.mkdtemp(prefix=f"seed-{case.fault}-", dir=root))
        data = seeds.seed_data()
        if case.fault != "none":
            data = seeds.apply_fault(data, case.fault, np.random.default_rng(3))
        spec.write(data, base)
        cache[key] = base
    d = Path(tempfile.mkdtemp(prefix=f"case{case.index}-", dir=root))
    shutil.copytree(cache[key], d, dirs_exist_ok=True)
    expect = Expect.DETECT if seeds.FAULTS.get(case.fault) else Expect.ANY
    if case.mutation is not None:
        tgt = spec.targets[case.target]
        path = next(iter(sorted(d.glob(tgt.pattern))))
        raw = path.read_bytes()
        if tgt.kind == "binary":
            new, expect = mutate_bytes(raw, case.mutation, boundaries=tgt.boundaries(raw) if tgt.boundaries else None)
        elif tgt.kind == "text":
            new, expect = mutate_text(raw, case.mutation, tgt.layout)
        else:
            new, expect = mutate_rig(seeds.rig_document(), case.mutation)
        path.write_bytes(new)
    return d, expect


@dataclass
class Result:
    """The outcome of one case."""

    case: Case
    outcome: str
    detail: str = ""
    noisy: bool = False
    seconds: float = 0.0


def _one_line_names_file(msg: str, d: Path) -> bool:
    return "\n" not in msg.strip() and str(d) in msg and not any(s in msg for s in ("np.", "array(", "dtype="))


def classify(case: Case, d: Path, expect: Expect, reference: Any) -> tuple[str, str]:
    """Run the reader on the case folder and classify (runs in the child process)."""
    from fgnav.errors import FgnavError

    spec = READERS[case.reader]
    try:
        res = spec.read(d)
    except FgnavError as err:
        msg = str(err)
        return ("error" if _one_line_names_file(msg, d) else "bad_message"), msg.replace(str(d), "<case>").replace(
            "\n", "\\n"
        )
    except BaseException as err:  # what the campaign looks for: anything else is a traceback
        tb = traceback.format_exception(type(err), err, err.__traceback__)
        where = tb[-2].strip().splitlines()[0] if len(tb) > 1 else ""
        return "traceback", f"{type(err).__name__}: {str(err)[:200]} @ {where[:200]}".replace("\n", " ")
    if case.reader == "rig yaml":
        problems = rig_problems(res)
        if problems:
            return "garbage", "; ".join(problems)
        return ("garbage", f"{expect.value} case accepted") if expect is Expect.DETECT else ("accepted", "")
    problems = flight_problems(res, reference if case.fault == "none" else None)
    warned = bool(res.meta.get("warnings")) or bool(res.meta.get("partial"))
    if expect is Expect.CUT and not res.meta.get("partial"):
        lost = reference is not None and any(
            len(getattr(res, n)) < len(df) if getattr(res, n) is not None else True
            for n, df in reference.streams().items()
        )
        if lost and not warned:
            tgt = spec.targets[case.target]
            return "truncation", f"cut accepted as complete ({tgt.pattern})"
    if problems:
        return ("warned" if warned else "garbage"), "; ".join(problems)
    if expect is Expect.DETECT and not warned:
        return "garbage", "must-detect damage accepted without a warning"
    return ("warned" if warned else "accepted"), ""


def _run_one(case: Case, root: Path, cache: dict[tuple[str, str], Path], reference: Any) -> tuple[str, str, bool]:
    """Prepare, read and classify one case with its output captured; the case folder is removed."""
    with _captured_fds() as out:
        d, expect = prepare(case, root, cache)
        try:
            outcome, detail = classify(case, d, expect, reference)
        finally:
            shutil.rmtree(d, ignore_errors=True)
        tgt = READERS[case.reader].targets[case.target]
        m = case.mutation
        at_boundary = m is not None and m.kind == "truncate" and tgt.boundaries is not None and expect is Expect.ANY
        if at_boundary and outcome in ("accepted", "warned"):
            outcome, detail = "boundary_cut", "cut between two records"
    lines = out.read_text(errors="replace").splitlines()
    out.unlink()
    noisy = len(lines) > NOISE_LINES
    if noisy:
        detail += f" [printed {len(lines)} lines: {lines[0][:80]!r}]"
    return outcome, detail, noisy


def _worker(conn: Any, root: Path, cache: dict[tuple[str, str], Path], refs: dict[str, Any]) -> None:
    """A forked worker: run the cases it receives until it gets None."""
    while True:
        case = conn.recv()
        if case is None:
            return
        try:
            res = _run_one(case, root, cache, refs.get(case.reader))
        except BaseException as err:  # the harness itself failed: report it as such
            res = ("traceback", f"harness: {type(err).__name__}: {err}", False)
        conn.send(res)


def references(root: Path) -> dict[str, Any]:
    """The flight (or rig) each reader returns for its clean seed."""
    out: dict[str, Any] = {}
    for name, spec in READERS.items():
        d = root / f"ref-{name.replace(' ', '_')}"
        d.mkdir(parents=True, exist_ok=True)
        spec.write(seeds.seed_data(), d)
        out[name] = spec.read(d)
    return out


def run_cases(
    cases: Sequence[Case],
    *,
    workers: int = 2,
    time_limit_s: float = TIME_LIMIT_S,
    progress: Callable[[Result], None] | None = None,
) -> list[Result]:
    """Run cases in forked worker processes, each case with a time limit.

    A worker that exceeds the limit (a hang) or dies (a crash, counted as a traceback) is
    killed and replaced.
    """
    ctx = mp.get_context("fork")
    root = Path(tempfile.mkdtemp(prefix="fgnav-campaign-"))
    results: list[Result] = []
    try:
        refs = references(root / "refs")
        cache: dict[tuple[str, str], Path] = {}
        for c in cases:  # build the seeds before forking, so workers only copy them
            prepare(Case(c.reader, -1, c.fault), root, cache)

        def spawn() -> tuple[Any, Any]:
            a, b = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(b, root, cache, refs), daemon=True)
            p.start()
            b.close()
            return p, a

        pool = [spawn() for _ in range(max(1, workers))]
        busy: dict[int, tuple[Case, float]] = {}
        pending = list(cases)
        while pending or busy:
            for k, (_p, conn) in enumerate(pool):
                if k not in busy and pending:
                    c = pending.pop(0)
                    conn.send(c)
                    busy[k] = (c, time.perf_counter())
            time.sleep(0.001)
            for k in list(busy):
                p, conn = pool[k]
                c, t0 = busy[k]
                dt = time.perf_counter() - t0
                restart = False
                if conn.poll():
                    try:
                        outcome, detail, noisy = conn.recv()
                    except EOFError:
                        outcome, detail, noisy, restart = "traceback", "worker died", False, True
                elif not p.is_alive():
                    outcome, detail, noisy, restart = "traceback", f"crash (exit code {p.exitcode})", False, True
                elif dt > time_limit_s:
                    outcome, detail, noisy, restart = "hang", f"over {time_limit_s:.0f} s", False, True
                else:
                    continue
                del busy[k]
                if restart:
                    p.kill()
                    p.join()
                    conn.close()
                    pool[k] = spawn()
                r = Result(c, outcome, detail, noisy, dt)
                results.append(r)
                if progress is not None:
                    progress(r)
        for p, conn in pool:
            conn.send(None)
            p.join(5.0)
            if p.is_alive():
                p.kill()
    finally:
        shutil.rmtree(root, ignore_errors=True)
    results.sort(key=lambda r: (list(READERS).index(r.case.reader), r.case.index))
    return results


def tally(results: Sequence[Result]) -> dict[str, dict[str, int]]:
    """Outcome counts per reader (plus ``cases`` and ``noisy``)."""
    out: dict[str, dict[str, int]] = {}
    for r in results:
        row = out.setdefault(r.case.reader, {k: 0 for k in ("cases", *OUTCOMES, "warned_kept", "noisy")})
        row["cases"] += 1
        row[r.outcome] += 1
        row["noisy"] += int(r.noisy)
        # accepted with a warning, but implausible content was kept (e.g. radians nothing can confirm)
        row["warned_kept"] += int(r.outcome == "warned" and bool(r.detail))
    return out


def table(counts: dict[str, dict[str, int]], *, title: str = "reader") -> str:
    """Markdown table of :func:`tally`."""
    cols = (
        "cases",
        "accepted",
        "warned",
        "warned_kept",
        "error",
        "bad_message",
        "traceback",
        "hang",
        "garbage",
        "truncation",
        "boundary_cut",
        "noisy",
    )
    heads = (
        "cases",
        "accepted",
        "warned + dropped",
        "of which kept, warned",
        "clean error",
        "bad message",
        "traceback",
        "hang",
        "silent garbage",
        "silent truncation",
        "cut between records",
        "noisy",
    )
    lines = [f"| {title} | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    for name, row in counts.items():
        lines.append(f"| {name} | " + " | ".join(str(row[c]) for c in cols) + " |")
    return "\n".join(lines)


# ---- through the CLI ----------------------------------------------------------------------


def _cli_args(case: Case, d: Path) -> list[str]:
    return [a.replace("{d}", str(d)).replace("{out}", str(d / "out_flight")) for a in READERS[case.reader].cli]


def _exec_cli(args: list[str], time_limit_s: float) -> tuple[int, str, str] | None:
    """``python -m fgnav ARGS`` in a new interpreter: exit code, stdout, stderr; None over the limit."""
    import subprocess

    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[2]), os.environ.get("PYTHONPATH", "")]),
    }
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "fgnav", *args], capture_output=True, text=True, timeout=time_limit_s, env=env
        )
    except subprocess.TimeoutExpired:
        return None
    return proc.returncode, proc.stdout, proc.stderr


def _classify_cli(
    case: Case,
    d: Path,
    expect: Expect,
    reference: Any,
    run: tuple[int, str, str] | None,
    time_limit_s: float,
    dt: float,
) -> Result:
    """The outcome of one CLI run (``run``: exit code, stdout, stderr; None when it hung)."""
    if run is None:
        return Result(case, "hang", f"over {time_limit_s:.0f} s", False, dt)
    returncode, stdout, stderr = run
    err_lines = stderr.splitlines()
    own = ("fgnav: ", "warning: ", "INFO ", "WARNING ", "DEBUG ", "ERROR ")
    foreign = [ln for ln in err_lines if not ln.startswith(own)] + stdout.splitlines()
    noisy = len([ln for ln in foreign if ln.strip()]) > NOISE_LINES + 20  # stdout holds our own summary lines too
    try:
        if "Traceback (most recent call last)" in stderr:
            last = next((ln for ln in reversed(err_lines) if ln.strip()), "")
            return Result(case, "traceback", last[:200], noisy, dt)
        if returncode != 0:
            errs = [ln for ln in err_lines if ln.startswith("fgnav: error: ")]
            ok = len(errs) == 1 and str(d) in errs[0] and not any(s in errs[0] for s in ("np.", "array(", "dtype="))
            return Result(case, "error" if ok else "bad_message", (errs or err_lines or [""])[-1][:200], noisy, dt)
        if case.reader == "rig yaml":
            return Result(case, "garbage" if expect is Expect.DETECT else "accepted", "", noisy, dt)
        from fgnav.io import read_flight_csv

        flight = read_flight_csv(d / "out_flight")
        warned = any(ln.startswith("warning: ") for ln in err_lines)
        problems = flight_problems(flight, reference if case.fault == "none" else None)
        if problems:
            return Result(case, "warned" if warned else "garbage", "; ".join(problems), noisy, dt)
        if expect is Expect.DETECT and not warned:
            return Result(case, "garbage", "must-detect damage accepted without a warning", noisy, dt)
        if expect is Expect.CUT and not warned and reference is not None:
            lost = any(
                getattr(flight, n) is None or len(getattr(flight, n)) < len(df) for n, df in reference.streams().items()
            )
            if lost:
                return Result(case, "truncation", "cut accepted as complete", noisy, dt)
        return Result(case, "warned" if warned else "accepted", "", noisy, dt)
    except Exception as err:  # reading back the CLI's output failed: what it wrote is garbage
        return Result(case, "garbage", f"output unreadable: {type(err).__name__}: {err}"[:200], noisy, dt)


def _cli_one(case: Case, root: Path, cache: dict[tuple[str, str], Path], reference: Any, time_limit_s: float) -> Result:
    d, expect = prepare(case, root, cache)
    t0 = time.perf_counter()
    try:
        run = _exec_cli(_cli_args(case, d), time_limit_s)
        return _classify_cli(case, d, expect, reference, run, time_limit_s, time.perf_counter() - t0)
    finally:
        shutil.rmtree(d, ignore_errors=True)


FORK_PRELOAD = ("fgnav.cli.main", "rosbags.rosbag1", "rosbags.rosbag2", "mcap.reader", "pyulog", "pymavlink.mavutil")
"""Modules the fork launcher's parent imports once, so a case costs its own work only."""


def _cli_child(args: list[str], out: Path, err: Path) -> None:  # pragma: no cover - runs in a forked child
    """The body of ``python -m fgnav ARGS`` in a forked child: its streams to ``out``/``err``, then ``os._exit``."""
    import logging
    import warnings

    code = 1
    try:
        for fd, path in ((1, out), (2, err)):
            f = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            os.dup2(f, fd)
            os.close(f)
        # the streams a new interpreter has on those descriptors (the parent's may be replaced, as
        # pytest replaces them, and would not write to the descriptors at all)
        import locale

        enc = locale.getpreferredencoding(False)
        sys.stdout = open(1, "w", encoding=enc, closefd=False)  # noqa: SIM115 - the process's stream
        sys.stderr = open(2, "w", encoding=enc, errors="backslashreplace", buffering=1, closefd=False)  # noqa: SIM115
        # a new interpreter's state: no logging handlers or levels from the parent, default warnings
        root_logger = logging.getLogger()
        for h in list(root_logger.handlers):
            root_logger.removeHandler(h)
        root_logger.setLevel(logging.WARNING)
        # Python's filters without -W or -X dev, as a new ``python -m fgnav`` starts (the last
        # added is the first matched)
        warnings.resetwarnings()
        warnings.filterwarnings("ignore", category=ResourceWarning)
        warnings.filterwarnings("ignore", category=ImportWarning)
        warnings.filterwarnings("ignore", category=PendingDeprecationWarning)
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("default", category=DeprecationWarning, module="__main__")
        from fgnav.cli.main import cli

        try:
            cli.main(args=args, prog_name="python -m fgnav", standalone_mode=True)
            code = 0
        except SystemExit as e:  # how click ends in standalone mode
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except BaseException:  # what the interpreter would print for an uncaught exception
            traceback.print_exc()
            code = 1
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        os._exit(code)


def _run_cli_forked(
    cases: Sequence[Case],
    root: Path,
    cache: dict[tuple[str, str], Path],
    refs: dict[str, Any],
    workers: int,
    time_limit_s: float,
    progress: Callable[[Result], None] | None,
) -> list[Result]:
    """The CLI cases in children forked from this process, ``workers`` at a time, each with a time limit."""
    import importlib
    import signal

    for name in FORK_PRELOAD:
        with contextlib.suppress(ImportError):
            importlib.import_module(name)
    io_dir = root / "cli-io"
    io_dir.mkdir(exist_ok=True)
    results: list[Result] = []
    pending = list(cases)
    running: dict[int, tuple[Case, Path, Expect, Path, Path, float]] = {}
    started = 0
    while pending or running:
        while pending and len(running) < max(1, workers):
            c = pending.pop(0)
            d, expect = prepare(c, root, cache)
            out, err = io_dir / f"{started}.out", io_dir / f"{started}.err"
            started += 1
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:  # pragma: no cover - the child
                _cli_child(_cli_args(c, d), out, err)
            running[pid] = (c, d, expect, out, err, time.perf_counter())
        time.sleep(0.002)
        for pid in list(running):
            c, d, expect, out, err, t0 = running[pid]
            done, status = os.waitpid(pid, os.WNOHANG)
            dt = time.perf_counter() - t0
            run: tuple[int, str, str] | None
            if done == 0:
                if dt <= time_limit_s:
                    continue
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                run = None
            else:
                run = (
                    os.waitstatus_to_exitcode(status),
                    out.read_text(errors="replace") if out.exists() else "",
                    err.read_text(errors="replace") if err.exists() else "",
                )
            del running[pid]
            try:
                r = _classify_cli(c, d, expect, refs.get(c.reader), run, time_limit_s, dt)
            finally:
                shutil.rmtree(d, ignore_errors=True)
                out.unlink(missing_ok=True)
                err.unlink(missing_ok=True)
            results.append(r)
            if progress is not None:
                progress(r)
    return results


def run_cli_cases(
    cases: Sequence[Case],
    *,
    workers: int = 2,
    time_limit_s: float = TIME_LIMIT_S,
    progress: Callable[[Result], None] | None = None,
    launch: str = "exec",
) -> list[Result]:
    """Run cases through the CLI, ``workers`` at a time.

    ``launch``: ``exec`` runs ``python -m fgnav`` (a new interpreter per case, about 1 s of start
    each); ``fork`` runs the same entry point (``fgnav.cli.main.cli``, standalone: the same exit
    code, stdout and stderr, an uncaught exception printed as the interpreter prints it) in a
    child forked from this process after it imported the CLI and the readers' libraries
    (:data:`FORK_PRELOAD`), with the logging and warning state of a new interpreter. What only a
    new interpreter shows (messages printed while those libraries import) is left to ``exec``.
    """
    if launch not in ("exec", "fork"):
        raise ValueError(f"launch must be 'exec' or 'fork', not {launch!r}")
    from concurrent.futures import ThreadPoolExecutor

    root = Path(tempfile.mkdtemp(prefix="fgnav-cli-campaign-"))
    try:
        refs = references(root / "refs")
        cache: dict[tuple[str, str], Path] = {}
        for c in cases:
            prepare(Case(c.reader, -1, c.fault), root, cache)
        if launch == "fork":
            results = _run_cli_forked(cases, root, cache, refs, workers, time_limit_s, progress)
        else:
            results = []
            with ThreadPoolExecutor(max_workers=max(1, workers)) as ex:
                for r in ex.map(lambda c: _cli_one(c, root, cache, refs.get(c.reader), time_limit_s), cases):
                    results.append(r)
                    if progress is not None:
                        progress(r)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    results.sort(key=lambda r: (list(READERS).index(r.case.reader), r.case.index))
    return results
