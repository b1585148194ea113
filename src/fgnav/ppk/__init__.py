# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The solvers: EKF baseline and factor-graph smoothers. :func:`solve` dispatches by method."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from fgnav.core.streams import FlightStreams
from fgnav.errors import FgnavError, SolverError
from fgnav.io.flight import Flight
from fgnav.ppk.solution import Method, Solution
from fgnav.rig import Rig

if TYPE_CHECKING:
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.ekf import EkfOptions
    from fgnav.ppk.window_problem import WindowOptions

__all__ = ["Method", "Solution", "solve", "stamp_time_base"]


def solve(
    flight: Flight | FlightStreams,
    rig: Rig,
    *,
    method: Method | str = Method.COMBINED,
    options: BatchOptions | EkfOptions | WindowOptions | None = None,
) -> Solution:
    """Solve a flight.

    Args:
        flight: the flight (any importer's output, or its typed streams).
        rig: the sensor rig.
        method: ``ekf``, ``batch``, ``forward``, ``backward`` or ``combined``.
        options: the method's options: :class:`~fgnav.ppk.batch.BatchOptions` for ``batch``,
            :class:`~fgnav.ppk.ekf.EkfOptions` for ``ekf``, :class:`~fgnav.ppk.window_problem.WindowOptions`
            for ``forward``/``backward``/``combined``; None for defaults.

    Returns:
        The solution (trajectory with 1-sigma, timings, diagnostics). Unless the options say
        ``auto_time_offset=False``, the post-fit residuals are tested for a sensor clock offset the
        rig does not give; where one is significant the flight is solved again with the estimated
        time offsets (:mod:`fgnav.ppk.clock`, ``diagnostics["time_offsets"]``).

    Raises:
        SolverError: an unknown method, options of the wrong type, or data that cannot support a solution.
    """
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.ekf import EkfOptions
    from fgnav.ppk.window_problem import WindowOptions

    try:
        m = Method(method)
    except ValueError as err:
        raise SolverError(f"unknown method {method!r}; expected one of {[x.value for x in Method]}") from err
    kind: type = {Method.BATCH: BatchOptions, Method.EKF: EkfOptions}.get(m, WindowOptions)
    if options is not None and not isinstance(options, kind):
        raise SolverError(f"method {m.value!r} takes {kind.__name__}, found {type(options).__name__}")
    streams = flight if isinstance(flight, FlightStreams) else flight.typed()
    try:
        from fgnav.ppk.clock import check_time_offsets
        from fgnav.ppk.gap_check import check_gap_sigmas

        sol = _dispatch(streams, rig, m, options, flight)
        used = [rig]

        def resolve(
            r: Rig, mm: Method, o: BatchOptions | EkfOptions | WindowOptions | None, s: FlightStreams = streams
        ) -> Solution:
            used[0] = r  # the time-offset check's last solve is the one it returns: the corrected rig
            return _dispatch(s, r, mm, o, flight)

        sol = check_time_offsets(sol, streams, rig, m, options, resolve)
        sol = check_gap_sigmas(sol, streams, used[0], m, options, resolve)
        return _flag_imu_gaps(sol, streams, rig)
    except FgnavError:
        raise
    except (RuntimeError, ArithmeticError, LookupError, ValueError, np.linalg.LinAlgError) as err:
        from fgnav.ppk.validate import solver_failure

        raise solver_failure(err, m.value) from err


def _flag_imu_gaps(sol: Solution, streams: FlightStreams, rig: Rig) -> Solution:
    """The QC column ``imu_gap`` (1 where an epoch's interval overlaps a bridged IMU gap or saturation).

    Only when the flight has such a span: a clean flight's trajectory is unchanged.
    """
    import dataclasses

    from fgnav.ppk.imu import missing_spans

    spans = missing_spans(streams, rig)
    if not spans:
        return sol
    tr = sol.trajectory
    t = np.asarray(tr.t_s, float)
    prev = np.concatenate([[-np.inf], t[:-1]])
    flag = np.zeros(len(t))
    for a, b in spans:
        flag[(t >= a) & (prev <= b)] = 1.0
    total = sum(b - a for a, b in spans)
    note = (
        f"IMU: {len(spans)} gap(s) or saturated span(s) bridged ({total:.2f} s in all, the longest "
        f"{max(b - a for a, b in spans):.2f} s at t = {spans[0][0]:.2f} s first); {int(flag.sum())} epoch(s) "
        "flagged in the imu_gap column"
    )
    meta = dict(tr.meta)
    meta["notes"] = "; ".join(x for x in (meta.get("notes", ""), note) if x)
    tr = dataclasses.replace(tr, extra={**tr.extra, "imu_gap": flag}, meta=meta)
    return dataclasses.replace(sol, trajectory=tr, diagnostics={**sol.diagnostics, "imu_gap_epochs": int(flag.sum())})


def _dispatch(
    streams: FlightStreams,
    rig: Rig,
    m: Method,
    options: BatchOptions | EkfOptions | WindowOptions | None,
    flight: Flight | FlightStreams,
) -> Solution:
    from fgnav.ppk.batch import BatchOptions, solve_batch
    from fgnav.ppk.ekf import EkfOptions, solve_ekf
    from fgnav.ppk.window import solve_window
    from fgnav.ppk.window_problem import WindowOptions

    if m is Method.BATCH:
        assert options is None or isinstance(options, BatchOptions)  # solve() checked the type
        sol = solve_batch(streams, rig, options)
    elif m is Method.EKF:
        assert options is None or isinstance(options, EkfOptions)
        sol = solve_ekf(streams, rig, options)
    else:
        import dataclasses

        from fgnav.ppk.problem.noise import resolve_noise_scale, with_noise_scale

        wopts = options or WindowOptions()
        assert isinstance(wopts, WindowOptions)
        t_ns, c_ns = time.perf_counter(), time.process_time()
        prob, ns = resolve_noise_scale(streams, rig, wopts.problem)
        t_ns, c_ns = time.perf_counter() - t_ns, time.process_time() - c_ns
        wopts = dataclasses.replace(wopts, problem=prob)
        sol = with_noise_scale(solve_window(streams, rig, m, wopts), ns)
        if ns is not None:  # the estimation runs before the passes, in this process: part of the solve's time
            tm = {**sol.timings_s, "noise_estimation": t_ns, "noise_estimation_cpu": c_ns}
            tm["total"] = sol.timings_s.get("total", 0.0) + t_ns
            sol = dataclasses.replace(sol, timings_s=tm)
    return stamp_time_base(sol, flight)


def stamp_time_base(sol: Solution, flight: Flight | FlightStreams) -> Solution:
    """The solution with the flight's absolute time base on its trajectory (for the exporters).

    Args:
        sol: a solver's result.
        flight: the flight it was solved from (``meta["time_base"]`` of its importer).
    """
    from dataclasses import replace

    from fgnav.timescales import TimeBase

    tb = TimeBase.from_flight_meta(flight.meta)
    traj = sol.trajectory
    if "source" not in traj.meta and flight.meta.get("source"):
        traj = replace(traj, meta={**traj.meta, "source": str(flight.meta["source"])})
    return replace(sol, trajectory=replace(traj, time_base=tb if tb is not None else traj.time_base))
