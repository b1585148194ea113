# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Importers and exporters: logs and CSV into a :class:`Flight`, trajectories out."""

from __future__ import annotations

from fgnav.io.flight import Flight, load_flight, read_flight_csv, write_flight_csv
from fgnav.io.trajectory import read_trajectory, write_trajectory

__all__ = ["Flight", "load_flight", "read_flight_csv", "write_flight_csv", "read_trajectory",
           "write_trajectory"]
