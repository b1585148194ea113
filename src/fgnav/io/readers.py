# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Registry of log readers: file format -> function returning a :class:`~fgnav.io.raw.RawLog`.

Built-in readers are registered by name and imported only when a file of their format is read,
so ``import fgnav.io`` stays light. :func:`read_log` normalizes the result into a
:class:`~fgnav.io.flight.Flight`, which is what :func:`fgnav.io.load_flight` returns for logs.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from pathlib import Path

from fgnav.errors import LogFormatError
from fgnav.io.flight import Flight, read_flight_csv
from fgnav.io.raw import ImportOptions, RawLog, Role
from fgnav.rig import Rig

RawReader = Callable[[Path, ImportOptions], RawLog]
_READERS: dict[str, RawReader] = {}
_BUILTIN: dict[str, str] = {
    ".bag": "fgnav.io.rosbag:read_rosbag",
    ".db3": "fgnav.io.rosbag:read_rosbag",
    ".mcap": "fgnav.io.mcap_reader:read_mcap",
    ".ulg": "fgnav.io.ulog:read_ulog",
    ".bin": "fgnav.io.dataflash:read_dataflash",
    ".pos": "fgnav.io.readers:read_pos_file",
    ".csv": "fgnav.io.text:read_csv_log",
    ".txt": "fgnav.io.text:read_text_log",
    ".imu": "fgnav.io.text:read_text_log",
    ".nav": "fgnav.io.text:read_text_log",
}
"""Suffix -> ``module:function`` of the readers that ship with fgnav (imported on first use)."""


def read_pos_file(path: Path, opts: ImportOptions) -> RawLog:
    """A ``.pos`` file by its content: an i2Nav GNSS table (headerless rows of 7 or 13 numbers), else RTKLIB.

    OB_GINS's own sample data names its i2Nav GNSS file ``GNSS_RTK.pos``.
    """
    from fgnav.io.rtklib import read_pos
    from fgnav.io.text import read_text_log

    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            first = next((ln for ln in fh if ln.strip()), "")
    except OSError as err:
        raise LogFormatError(f"{path}: cannot read ({err.strerror})") from err
    fields = first.replace(",", " ").split()
    try:
        numeric = bool(fields) and all(float(x) == float(x) for x in fields)
    except ValueError:
        numeric = False
    if numeric and len(fields) in (7, 13):  # i2Nav GNSS: sow lat lon h std_n std_e std_d (+ velocities)
        return read_text_log(path, opts)
    return read_pos(path, opts)


def register(*suffixes: str) -> Callable[[RawReader], RawReader]:
    """Register a reader ``(path, options) -> RawLog`` for suffixes such as ``.bag``."""

    def deco(fn: RawReader) -> RawReader:
        for s in suffixes:
            _READERS[s.lower()] = fn
        return fn

    return deco


def _reader_for(suffix: str) -> RawReader | None:
    suffix = suffix.lower()
    if suffix in _READERS:
        return _READERS[suffix]
    spec = _BUILTIN.get(suffix)
    if spec is None:
        return None
    mod, fn = spec.split(":")
    reader: RawReader = getattr(importlib.import_module(mod), fn)
    return reader


def supported_suffixes() -> list[str]:
    """Every suffix a reader is known for."""
    return sorted(set(_BUILTIN) | set(_READERS))


def read_raw(path: str | Path, options: ImportOptions | None = None) -> RawLog:
    """Read one log (file or folder) without normalizing it.

    Folders: a ROS 2 bag (``metadata.yaml``), or an RTKLIB folder (an IMU ``.csv`` with its
    ``.tag`` and a ``.pos`` solution), which are merged.

    Raises:
        LogFormatError: the path does not exist, its format is not supported, or it is unreadable.
    """
    path = Path(path)
    opts = options or ImportOptions()
    if not path.exists():
        raise LogFormatError(f"{path}: no such file or folder")
    if path.is_dir():
        if (path / "metadata.yaml").exists():
            from fgnav.io.rosbag import read_rosbag

            return read_rosbag(path, opts)
        tagged = sorted(p.with_suffix("") for p in path.glob("*.csv.tag"))
        pos = sorted(path.glob("*.pos"))
        if tagged or pos:
            return merge_raw([read_raw(p, opts) for p in [*tagged, *pos]])
        raise LogFormatError(
            f"{path}: folder is neither a flight folder (imu.csv), a ROS 2 bag "
            f"(metadata.yaml) nor an RTKLIB folder (.csv + .csv.tag, .pos)"
        )
    fn = _reader_for(path.suffix)
    if fn is None:
        raise LogFormatError(
            f"{path}: unsupported format {path.suffix!r}; supported: flight folder, "
            f"ROS 2 bag folder, {', '.join(supported_suffixes())}"
        )
    if path.suffix.lower() == ".db3":
        path = path.parent
    return fn(path, opts)


def merge_raw(logs: Sequence[RawLog]) -> RawLog:
    """Combine logs that share one time scale (e.g. an IMU file and a GNSS solution).

    Raises:
        LogFormatError: if the time scales differ.
    """
    if len(logs) == 1:
        return logs[0]
    scales = {lg.time_scale for lg in logs}
    if len(scales) > 1:
        raise LogFormatError(
            f"{', '.join(lg.path for lg in logs)}: different time scales "
            f"({', '.join(f'{lg.path}: {lg.time_scale}' for lg in logs)}); cannot merge"
        )
    first = logs[0]
    extra: dict[str, object] = {}
    for lg in logs:
        extra.update(lg.extra)
    return RawLog(
        path=" + ".join(lg.path for lg in logs),
        format=" + ".join(lg.format for lg in logs),
        time_scale=first.time_scale,
        streams=[s for lg in logs for s in lg.streams],
        topics=[t for lg in logs for t in lg.topics],
        partial="; ".join(lg.partial for lg in logs if lg.partial) or None,
        notes=[n for lg in logs for n in lg.notes],
        extra=extra,
        imu_stamp=next((lg.imu_stamp for lg in logs if any(s.role is Role.IMU for s in lg.streams)), first.imu_stamp),
        warnings=[w for lg in logs for w in lg.warnings],
    )


def read_log(
    path: str | Path,
    options: ImportOptions | None = None,
    *,
    rig: Rig | None = None,
    extra: Sequence[str | Path] = (),
) -> Flight:
    """Read any supported source (plus ``extra`` sources on the same clock) into a :class:`Flight`.

    Args:
        path: a flight folder, a log file or a ROS 2 bag folder.
        options: import options.
        rig: its GNSS default sigmas replace bad ones (default: the rig defaults).
        extra: further logs merged into the same flight (e.g. an RTKLIB ``.pos``).

    Raises:
        FlightFormatError: if the path does not exist, its format is not supported or it is bad.
    """
    from fgnav.io.normalize import normalize

    path = Path(path)
    if path.is_dir() and (path / "imu.csv").exists() and not extra:
        return read_flight_csv(path)
    opts = options or ImportOptions()
    raw = merge_raw([read_raw(p, opts) for p in [path, *map(Path, extra)]])
    if opts.local_origin is not None and "local_origin" not in raw.extra:
        # an option that changed nothing is said, not dropped silently
        raw.warnings.append("--local-origin given, but no file holds positions as local x, y, z; it was not used")
    return normalize(raw, opts, gnss_defaults=rig.gnss if rig is not None else None)
