# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""fgnav: factor-graph post-processing of UAV flights.

The Python API mirrors the CLI one function per command:

- :func:`fgnav.io.load_flight` reads a flight (CSV folder; logs via the importers).
- :func:`fgnav.rig.load_rig` / :func:`fgnav.rig.save_rig` read and write the sensor rig file.
- :func:`fgnav.sim.simulate_paper_flight` writes the reference paper's simulated flight.
- :func:`fgnav.ppk.solve` runs a solver (``ekf``, ``batch``, ...) and returns a trajectory.
- :func:`fgnav.ppk.evaluate.error_statistics` compares a trajectory with the truth.
"""

from __future__ import annotations

import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = ["__version__"]
