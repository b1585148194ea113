# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Registry of log readers: file format -> function returning a :class:`~fgnav.io.flight.Flight`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from fgnav.errors import FlightFormatError
from fgnav.io.flight import Flight, read_flight_csv

Reader = Callable[[Path], Flight]
_READERS: dict[str, Reader] = {}


def register(*suffixes: str) -> Callable[[Reader], Reader]:
    """Decorator registering a reader for file suffixes such as ``.bag``."""

    def deco(fn: Reader) -> Reader:
        for s in suffixes:
            _READERS[s.lower()] = fn
        return fn

    return deco


def read_log(path: Path) -> Flight:
    """Read any supported source into a :class:`Flight`.

    Raises:
        FlightFormatError: if the path does not exist or its format is not supported.
    """
    if not path.exists():
        raise FlightFormatError(f"{path}: no such file or folder")
    if path.is_dir():
        if (path / "imu.csv").exists():
            return read_flight_csv(path)
        raise FlightFormatError(f"{path}: folder is neither a flight folder (imu.csv) nor a ROS 2 bag")
    fn = _READERS.get(path.suffix.lower())
    if fn is None:
        raise FlightFormatError(f"{path}: unsupported format {path.suffix!r}; supported: "
                                f"flight folder{', ' if _READERS else ''}{', '.join(sorted(_READERS))}")
    return fn(path)
