# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The solvers: EKF baseline and factor-graph smoothers. :func:`solve` dispatches by method."""

from __future__ import annotations

from typing import Any

from fgnav.io.flight import Flight
from fgnav.ppk.solution import Method, Solution
from fgnav.rig import Rig

__all__ = ["Method", "Solution", "solve"]


def solve(flight: Flight, rig: Rig, *, method: Method | str = Method.COMBINED, options: Any = None) -> Solution:
    """Solve a flight.

    Args:
        flight: the flight (any importer's output).
        rig: the sensor rig.
        method: ``ekf``, ``batch``, ``forward``, ``backward`` or ``combined``.
        options: the method's options dataclass (:class:`fgnav.ppk.batch.BatchOptions`,
            :class:`fgnav.ppk.ekf.EkfOptions`, :class:`fgnav.ppk.window.WindowOptions` for
            ``forward``/``backward``/``combined`` ...); None for defaults.

    Returns:
        The solution (trajectory with 1-sigma, timings, diagnostics).
    """
    m = Method(method)
    if m is Method.BATCH:
        from fgnav.ppk.batch import solve_batch

        return solve_batch(flight, rig, options)
    if m is Method.EKF:
        from fgnav.ppk.ekf import solve_ekf

        return solve_ekf(flight, rig, options)
    from fgnav.ppk import window

    return window.solve_window(flight, rig, m, options)
