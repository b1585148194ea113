# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Calibration from a flight: station calibration leftovers and aiding-sensor time offsets.

:func:`refine_calibration` solves the batch graph with the calibration-leftover states
(:mod:`fgnav.ppk.problem.extra`) and returns the estimates with their sigmas and the rig with them
applied; :func:`estimate_time_offsets` does the same for the time offset of every aiding sensor
(GNSS, each station) relative to the IMU clock. ``fgnav calib refine`` and ``fgnav calib time``
write the results into the rig file (with a backup).

Time offsets are estimated by iterating: a solve with the offset states, the estimates moved
into the rig (so the stamps, the keyframes and the node association follow), and again, until
the correction is below ``tol_s``. One solve alone is biased towards zero when the IMU is noisy:
each shifted prediction extrapolates with the measured specific force, whose noise is not in the
measurement's sigma (errors in the variables), and the bias grows with the offset; at the fixed
point the remaining shift is zero and so is the bias.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

from fgnav.core.streams import FlightStreams
from fgnav.errors import SolverError
from fgnav.io.flight import Flight
from fgnav.ppk.batch import BatchOptions, solve_batch
from fgnav.ppk.measurements import as_streams, clock_offset, first_imu_time
from fgnav.ppk.problem.extra import StateEstimate
from fgnav.ppk.solution import Solution
from fgnav.rig import Channel, GnssConfig, Rig, Station

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class CalibrationRefinement:
    """Station calibration leftovers estimated from a flight.

    Attributes:
        estimates: per station, the leftover state's estimate and sigma.
        rig: the input rig with the estimates applied (channels corrected, sigmas replaced by the posterior).
        solution: the batch solution.
        warnings: components the flight hardly determined (their posterior sigma stays near the prior).
    """

    estimates: list[StateEstimate]
    rig: Rig
    solution: Solution
    warnings: tuple[str, ...] = ()

    def table(self) -> list[dict[str, object]]:
        """One row per estimated component (display units)."""
        return [r for e in self.estimates for r in e.rows()]


def _refined_channel(c: Channel, b: float, k: float, sb: float, sk: float, on_b: bool, on_k: bool) -> Channel:
    # the state is the error of the corrected value, z = truth + b + k raw: remove it
    return dataclasses.replace(
        c,
        scale=c.scale - k if on_k else c.scale,
        bias=c.bias - b if on_b else c.bias,
        scale_sigma=sk if on_k else c.scale_sigma,
        bias_sigma=sb if on_b else c.bias_sigma,
    )


def apply_leftovers(rig: Rig, estimates: list[StateEstimate]) -> Rig:
    """The rig with the estimated station leftovers removed from its channels.

    Every estimated component is applied with its posterior sigma (the prior was the rig's own, so
    the posterior is the better statement even where the flight added little: its sigma says so,
    and :attr:`StateEstimate.warnings` names it); components with sigma 0 stay as they are.
    """
    by_id = {e.state.sensor: e for e in estimates if e.state.kind == "calibration"}
    stations = []
    for st in rig.stations:
        e = by_id.get(st.id)
        if e is None:
            stations.append(st)
            continue
        v, s, ok = e.value, e.sigma, e.state.active
        chans = [
            _refined_channel(c, v[k], v[3 + k], s[k], s[3 + k], bool(ok[k]), bool(ok[3 + k]))
            for k, c in enumerate((st.range, st.azimuth, st.elevation))
        ]
        stations.append(dataclasses.replace(st, range=chans[0], azimuth=chans[1], elevation=chans[2]))
    return dataclasses.replace(rig, stations=tuple(stations))


def refine_calibration(
    flight: Flight | FlightStreams, rig: Rig, options: BatchOptions | None = None
) -> CalibrationRefinement:
    """Estimate each station's calibration leftovers from a flight (batch graph, marginals on).

    Raises:
        SolverError: if the rig states no calibration sigma for any station with data.
    """
    opts = dataclasses.replace(options or BatchOptions(), calibration_states=True, marginals=True)
    sol = solve_batch(flight, rig, opts)
    est = [e for e in sol.diagnostics.get("calibration_estimates", []) if e.state.kind == "calibration"]
    if not est:
        raise SolverError(
            "no station calibration state: the rig states no bias_sigma/scale_sigma for the stations "
            "with data (docs/rig.md), or the flight has no station data"
        )
    warns = tuple(w for e in est for w in e.warnings())
    for w in warns:
        logger.warning(w)
    return CalibrationRefinement(estimates=est, rig=apply_leftovers(rig, est), solution=sol, warnings=warns)


@dataclass(frozen=True)
class TimeOffsets:
    """Time offsets of the aiding sensors relative to the IMU clock.

    Attributes:
        offset_s: per sensor (``gnss`` or station id), the offset to add to its stamps [s]
            (the rig's ``time_offset_s`` after the estimate).
        sigma_s: their 1-sigma [s].
        drift: per sensor, the drift [s/s] and its sigma when estimated (written to the rig as
            ``time_drift_ppm`` with ``time_drift_epoch_s`` mid-flight, where ``offset_s`` holds).
        observed: per sensor, whether the flight determined it.
        rig: the input rig with the offsets written (:func:`apply_time_offsets`).
        iterations: solves run.
        history: per iteration, the correction of each sensor [s].
        solution: the last batch solution.
        warnings: unobservable offsets and non-convergence.
    """

    offset_s: dict[str, float]
    sigma_s: dict[str, float]
    observed: dict[str, bool]
    rig: Rig
    iterations: int
    history: list[dict[str, float]]
    solution: Solution
    drift: dict[str, tuple[float, float]] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def imu_offset_s(self, rig: Rig, sensor: str = "gnss") -> float:
        """The same result as an IMU offset: the IMU's ``time_offset_s`` that makes ``sensor``'s offset 0."""
        return float(rig.imu.time_offset_s - (self.offset_s[sensor] - current_time_offset(rig, sensor)))


def aiding_sensor(rig: Rig, sensor: str) -> GnssConfig | Station:
    """The rig's section of an aiding sensor: ``gnss`` or a station id."""
    return rig.gnss if sensor == "gnss" else rig.station(sensor)


def current_time_offset(rig: Rig, sensor: str) -> float:
    """The rig's ``time_offset_s`` of an aiding sensor (``gnss`` or a station id) [s]."""
    return float(aiding_sensor(rig, sensor).time_offset_s)


def apply_time_offsets(
    rig: Rig, offsets: dict[str, float], drifts: dict[str, tuple[float, float]] | None = None
) -> Rig:
    """The rig with ``offsets`` (per sensor, the stamps' total offset [s]) written.

    ``drifts``: per sensor, ``(time_drift_ppm, time_drift_epoch_s)`` written as well (the offset
    then holds at that epoch); sensors not named keep their drift.
    """
    drifts = drifts or {}

    def one(c: Any, name: str) -> Any:
        if name not in offsets:
            return c
        c = dataclasses.replace(c, time_offset_s=float(offsets[name]))
        if name in drifts:
            ppm, epoch = drifts[name]
            c = dataclasses.replace(c, time_drift_ppm=float(ppm), time_drift_epoch_s=float(epoch))
        return c

    return dataclasses.replace(rig, gnss=one(rig.gnss, "gnss"), stations=tuple(one(s, s.id) for s in rig.stations))


def _drift_update(rig: Rig, est: StateEstimate, first_imu_s: float) -> tuple[float, tuple[float, float]]:
    """A drift solve's correction ``T0 + T1 (t - t_ref)`` added to the sensor's rig clock model.

    Returns the new ``time_offset_s`` (at ``t_ref``) and ``(time_drift_ppm, time_drift_epoch_s=t_ref)``.
    """
    c = aiding_sensor(rig, est.state.sensor)
    t_ref = est.state.reference_t_s
    offset = float(clock_offset(c, t_ref, first_imu_s)) + float(est.value[0])
    return offset, (c.time_drift_ppm + 1e6 * float(est.value[1]), t_ref)


def options_estimate_noise(options: BatchOptions | None) -> bool:
    """Whether the caller's options ask for the noise scale factors to be estimated."""
    o = options or BatchOptions()
    return o.noise_scale is None and o.noise_estimation


def estimate_time_offsets(
    flight: Flight | FlightStreams,
    rig: Rig,
    *,
    drift: bool = False,
    max_iterations: int = 6,
    tol_s: float = 5e-4,
    options: BatchOptions | None = None,
) -> TimeOffsets:
    """Estimate the time offset of every aiding sensor relative to the IMU (iterated batch solves).

    Args:
        flight: the flight.
        rig: the rig; its ``time_offset_s`` values are the starting point.
        drift: also estimate a linear drift per sensor (written as ``time_drift_ppm``; the offsets
            then hold at ``time_drift_epoch_s``, mid-flight).
        max_iterations: most solves.
        tol_s: stop when every correction is below this [s].
        options: batch options (``time_offsets`` and ``marginals`` are forced on).
    """
    opts = dataclasses.replace(options or BatchOptions(), time_offsets=True, time_drift=drift, marginals=True)
    cur = rig
    if drift:
        fs = as_streams(flight)
        t_first = first_imu_time(fs)
        half = 0.5 * (float(fs.t_s(fs.imu.stamp_ns[-1:])[0]) - t_first)
    history: list[dict[str, float]] = []
    sol: Solution | None = None
    est: list[StateEstimate] = []
    reestimated = False
    for it in range(max_iterations):
        sol = solve_batch(flight, cur, opts)
        est = [e for e in sol.diagnostics.get("calibration_estimates", []) if e.state.kind == "time"]
        if not est:
            raise SolverError("no time-offset state: the flight has no aiding measurement")
        corr = {e.state.sensor: float(e.value[0]) for e in est}
        history.append(corr)
        if drift:
            upd = {e.state.sensor: _drift_update(cur, e, t_first) for e in est}
            cur = apply_time_offsets(cur, {s: u[0] for s, u in upd.items()}, {s: u[1] for s, u in upd.items()})
            # a drift correction moves the offset by up to T1 * half the flight at its ends
            moved = [abs(float(e.value[0])) + abs(float(e.value[1])) * half for e in est]
        else:
            cur = apply_time_offsets(cur, {s: current_time_offset(cur, s) + c for s, c in corr.items()})
            moved = [abs(c) for c in corr.values()]
        converged = max(moved) < tol_s
        ns = sol.diagnostics.get("noise_scale")
        if opts.noise_scale is None and opts.noise_estimation and ns:
            # the noise scale factors are estimated once and reused by the next solves (a full
            # estimation per solve costs 2-6 solves each); they are estimated again once, with the
            # corrected offsets, before the last solve (offsets wrong by 0.1 s inflate the GNSS factor)
            opts = dataclasses.replace(opts, noise_scale=dict(ns))
        elif converged and not reestimated and options_estimate_noise(options) and it + 1 < max_iterations:
            opts = dataclasses.replace(opts, noise_scale=None)
            reestimated = True
            continue
        if converged:
            break
    assert sol is not None
    warns = [w for e in est for w in e.warnings()]
    if len(history) == max_iterations and max(abs(c) for c in history[-1].values()) >= tol_s:
        warns.append(
            f"time offsets: still moving by {max(abs(c) for c in history[-1].values()) * 1e3:.1f} ms after "
            f"{max_iterations} solves; the flight barely determines them"
        )
    for w in warns:
        logger.warning(w)
    return TimeOffsets(
        offset_s={e.state.sensor: current_time_offset(cur, e.state.sensor) for e in est},
        sigma_s={e.state.sensor: float(e.sigma[0]) for e in est},
        observed={e.state.sensor: bool(e.observed[0]) for e in est},
        rig=cur,
        iterations=len(history),
        history=history,
        solution=sol,
        drift={
            e.state.sensor: (1e-6 * aiding_sensor(cur, e.state.sensor).time_drift_ppm, float(e.sigma[1])) for e in est
        }
        if drift
        else {},
        warnings=tuple(warns),
    )
