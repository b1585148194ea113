# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Automatic time offsets: a sensor clock the rig does not correct is found and estimated.

A sensor whose stamps are late against the IMU by ``tau`` puts every measurement ``tau`` away
from where the trajectory is: at 16 m/s a laser 20 ms late is 0.3 m along the track, many of its
sigmas, and the solver's sigmas do not know it (``benchmarks/robustness.md``, clock offsets the
rig does not give: error/sigma RMS 4.8 along the track). :func:`check_time_offsets` runs after
every default solve (:func:`fgnav.ppk.solve`):

1. the post-fit test of :func:`fgnav.ppk.residuals.time_offset_tests` on the solution (about
   0.1 s for a 300 s flight with stations); no sensor beyond ``DETECT_SIGMAS`` and
   ``DETECT_MIN_S`` (the thresholds of the report's ``time_offset`` rule): the solution is
   returned as it is, nothing else runs;
2. otherwise one batch solve with a time-offset state per aiding sensor (``T(j)``, the measurement
   predicted at ``t + tau`` with the IMU-propagated state), with the noise scale of the first solve
   and marginals: every sensor's offset relative to the IMU with its sigma. The test sees only
   offsets relative to the other sensors (the trajectory follows the best ones), so all sensors get
   their state, not only the one that fired;
3. the rig's ``time_offset_s`` are corrected by the observed estimates and the requested method
   solves again: the noise scale re-estimated on the corrected rig, the batch and the windows with
   the time-offset states on (the batch re-estimates them from the data, the windows take the
   rig's wide prior, fused jointly), the EKF with the corrected stamps. An offset the flight does
   not determine (the state's sigma not well below its prior, or above 20 ms) is not applied: that
   sensor's sigmas are inflated by its rate times the test's offset instead and a warning names it
   and ``fgnav calib time``;
4. if every sensor that fired still fires on the estimating solve with the corrected stamps, with
   at least ``UNEXPLAINED`` of its first offset, the offsets did not explain the residuals: the
   first solution is returned with a warning (``diagnostics["time_offsets_rejected"]``) and the
   re-solve of step 3 is not run.

The result names what was found and done in ``diagnostics["time_offsets"]``, a warning, the
trajectory header (``clock_offsets`` and the notes) and the CLI output. Switch it off with
``auto_time_offset=False`` in the method's options or ``fgnav solve --no-auto-time-offset``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from fgnav.core.streams import FlightStreams
from fgnav.errors import SolverError
from fgnav.ppk.solution import Method, Solution
from fgnav.rig import Rig

if TYPE_CHECKING:
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.ekf import EkfOptions
    from fgnav.ppk.problem.extra import StateEstimate
    from fgnav.ppk.problem.options import ProblemOptions
    from fgnav.ppk.residuals import TimeOffsetTest
    from fgnav.ppk.window_problem import WindowOptions

logger = logging.getLogger(__name__)

DETECT_SIGMAS = 5.0
"""A post-fit offset beyond this many of its sigmas fires (the report's ``time_offset_sigmas``)."""
DETECT_MIN_S = 0.01
"""... and at least this large [s] (the report's ``time_offset_min_s``)."""
UNEXPLAINED = 0.5
"""When every sensor that fired still fires on the estimating solve with the corrected stamps, with
at least this share of its first test offset, the time-offset states did not explain it: the first
solution is kept and the re-solve is not run. The
paper flight with calibration leftovers (seed 3, radar -12 +- 2 ms before and after) lost 6-8 %
of its accuracy to the re-solve (batch 0.086/0.093 -> 0.091/0.100 m E/N)."""


def enabled(options: BatchOptions | EkfOptions | WindowOptions | None) -> bool:
    """Whether the options ask for the automatic check (and do not estimate time offsets themselves)."""
    if options is None:
        return True
    prob = getattr(options, "problem", options)
    if getattr(prob, "time_offsets", False):
        return False  # the caller's own time-offset states already model the clocks
    return bool(getattr(options, "auto_time_offset", getattr(prob, "auto_time_offset", True)))


def _problem(options: BatchOptions | EkfOptions | WindowOptions | None) -> ProblemOptions | None:
    from fgnav.ppk.problem.options import ProblemOptions

    prob = getattr(options, "problem", options)
    return prob if isinstance(prob, ProblemOptions) else None


def detect(sol: Solution, streams: FlightStreams, rig: Rig, options: Any) -> list[TimeOffsetTest]:
    """The post-fit time-offset test of every aiding sensor of ``sol`` (empty if it cannot be computed)."""
    from fgnav.ppk.residuals import aiding_residuals, time_offset_tests

    prob = _problem(options)
    kw = {}
    if prob is not None:
        kw = {"gnss_outlier_sigma": prob.gnss_outlier_sigma, "track_outlier_sigma": prob.track_outlier_sigma}
    try:
        res = aiding_residuals(sol.trajectory, streams, rig, velocity=False, **kw)
    except SolverError as err:  # a trajectory the residuals cannot be evaluated against: no test
        logger.debug("time-offset check skipped: %s", err)
        return []
    return time_offset_tests(res)


def _fired(tests: list[TimeOffsetTest]) -> list[TimeOffsetTest]:
    return [x for x in tests if x.significant(DETECT_SIGMAS, DETECT_MIN_S)]


def _estimate_options(
    options: BatchOptions | EkfOptions | WindowOptions | None, noise_scale: Mapping[str, float] | None
) -> BatchOptions:
    """Batch options of the estimating solve: the caller's problem, time offsets on, noise scale fixed."""
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.ekf import EkfOptions

    if isinstance(options, BatchOptions):
        base = options
    elif isinstance(options, EkfOptions):
        base = BatchOptions(
            zupt=options.zupt,
            zupt_sigma=options.zupt_sigma,
            noise_estimation_span_s=options.noise_estimation_span_s,
            nonholonomic=options.nonholonomic,
        )
    else:
        prob = _problem(options)
        fields: dict[str, Any] = {k: v for k, v in (prob.problem_fields() if prob else {}).items() if k != "lm"}
        base = BatchOptions(**fields)
    return dataclasses.replace(
        base,
        time_offsets=True,
        time_drift=False,
        marginals=True,
        noise_scale=dict(noise_scale) if noise_scale else None,
        noise_estimation=False if not noise_scale else base.noise_estimation,
    )


def _rates(streams: FlightStreams, rig: Rig, sol: Solution, sensor: str) -> dict[str, float]:
    """Per noise group of ``sensor``, the RMS of its normalized prediction rate along ``sol`` [1/s]."""
    from fgnav.ppk.residuals import aiding_residuals

    out = {}
    for r in aiding_residuals(sol.trajectory, streams, rig, velocity=False):
        if r.sensor != sensor or r.rate is None:
            continue
        d = r.rate[np.isfinite(r.rate).all(axis=1)]
        if len(d):
            group = "gnss_pos" if r.sensor == "gnss" else f"{r.sensor}_{r.group}"
            out[group] = float(np.sqrt(np.mean(np.sum(d**2, axis=1) / d.shape[1])))
    return out


def _final_options(
    m: Method,
    options: BatchOptions | EkfOptions | WindowOptions | None,
    noise_scale: Mapping[str, float] | None,
) -> BatchOptions | EkfOptions | WindowOptions | None:
    """The requested method's options for the re-solve (time-offset states on, noise scale fixed).

    ``noise_scale`` None: the caller's noise settings as they are. The windows estimate the
    offsets around the corrected rig with the options' own (wide) prior: each pass from its own
    data, and the passes' joint fusion (:class:`fgnav.ppk.fusion.SharedStates`) counts that prior
    once. With the batch estimate's sigma as their prior they counted the flight's information on
    the offsets twice (clock-offset scenario of ``benchmarks/robustness.py``, 4 seeds: error/sigma
    RMS 1.63/1.32/1.02 and 69 % inside 2 sigma on E; 0.87/0.86/0.99 and 99 % with the wide prior).
    """
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.ekf import EkfOptions
    from fgnav.ppk.window_problem import WindowOptions

    ns = dict(noise_scale) if noise_scale is not None else None
    if m is Method.BATCH:
        b = options if isinstance(options, BatchOptions) else BatchOptions()
        return dataclasses.replace(b, time_offsets=True, noise_scale=ns if ns is not None else b.noise_scale)
    if m is Method.EKF:
        k = options if isinstance(options, EkfOptions) else EkfOptions()
        return dataclasses.replace(k, noise_scale=ns if ns is not None else k.noise_scale)
    w = options if isinstance(options, WindowOptions) else WindowOptions()
    prob = dataclasses.replace(
        w.problem,
        time_offsets=True,
        noise_scale=ns if ns is not None else w.problem.noise_scale,
    )
    return dataclasses.replace(w, problem=prob)


def _resolve_noise(
    streams: FlightStreams, rig: Rig, m: Method, options: BatchOptions | EkfOptions | WindowOptions | None
) -> tuple[Any, float]:
    """The noise scale of the corrected rig as the caller's options ask (estimated, given or none)."""
    from fgnav.ppk.ekf import EkfOptions
    from fgnav.ppk.problem.noise import resolve_noise_scale

    if m is Method.EKF:
        return None, 0.0  # the filter estimates its own, on the corrected rig
    prob = _problem(options)
    if prob is None:
        from fgnav.ppk.batch import BatchOptions
        from fgnav.ppk.window_problem import WindowOptions

        prob = BatchOptions() if m is Method.BATCH else WindowOptions().problem
    assert not isinstance(options, EkfOptions)
    t0 = time.perf_counter()
    _, ns = resolve_noise_scale(streams, rig, prob)
    return ns, time.perf_counter() - t0


def check_time_offsets(
    sol: Solution,
    streams: FlightStreams,
    rig: Rig,
    m: Method,
    options: BatchOptions | EkfOptions | WindowOptions | None,
    resolve: Any,
) -> Solution:
    """Test ``sol`` for a sensor clock the rig does not correct; re-solve with its offset if one is found.

    Args:
        sol: the requested method's solution with the rig as given.
        streams: the flight's typed streams.
        rig: the rig it was solved with.
        m: the method.
        options: the method's options (None: defaults).
        resolve: ``resolve(rig, method, options) -> Solution`` (the dispatcher without this check).

    Returns:
        ``sol`` itself when no sensor's test fires (nothing else computed); else the re-solved
        solution with ``diagnostics["time_offsets"]`` and header notes (module docstring).
    """
    from fgnav.ppk.refine import apply_time_offsets, current_time_offset

    if not enabled(options):
        return sol
    t0, c0 = time.perf_counter(), time.process_time()
    tests = detect(sol, streams, rig, options)
    fired = _fired(tests)
    if not fired:
        return sol
    names = ", ".join(f"{x.sensor} {x.offset_s * 1e3:+.0f} +- {x.sigma_s * 1e3:.0f} ms" for x in fired)
    logger.warning(
        "%s: the post-fit residuals fit shifted stamps (%s): a clock offset the rig does not give; "
        "estimating the time offsets (--no-auto-time-offset to keep the rig's)",
        m.value,
        names,
    )
    ns0 = sol.diagnostics.get("noise_scale")
    try:
        est_sol = resolve(rig, Method.BATCH, _estimate_options(options, ns0))
    except SolverError as err:
        logger.warning("%s: the time offsets could not be estimated (%s); the rig's are kept", m.value, err)
        return sol
    est: list[StateEstimate] = [
        e for e in est_sol.diagnostics.get("calibration_estimates", []) if e.state.kind == "time"
    ]
    by = {e.state.sensor: e for e in est}
    current = {e.state.sensor: current_time_offset(rig, e.state.sensor) for e in est}
    fired_names = {x.sensor for x in fired}
    ok = {s: e for s, e in by.items() if bool(e.observed[0]) and math.isfinite(float(e.sigma[0]))}
    unobserved = sorted(s for s in fired_names if s not in ok)
    applied = {s: current[s] + float(e.value[0]) for s, e in ok.items()}
    rig1 = apply_time_offsets(rig, applied) if applied else rig
    if not unobserved:
        # the estimating solve with the corrected stamps: if the residuals still fit the same
        # shifts, the offsets explain nothing, and the re-solve is not run
        pre = detect(est_sol, streams, rig1, options)
        if _unexplained(fired, pre):
            return _rejected(sol, m, names, tests, pre, t0, c0, est_sol)
    warns: list[str] = []
    inflate: dict[str, float] = {}
    for s in unobserved:
        x = next(t for t in fired if t.sensor == s)
        shift = abs(x.offset_s) + 2 * x.sigma_s
        for group, rate in _rates(streams, rig, sol, s).items():
            inflate[group] = math.sqrt(1.0 + (rate * shift) ** 2)
        mine = ", ".join(f"{g} x{f:.2f}" for g, f in sorted(inflate.items()) if g.startswith(s))
        warns.append(
            f"{s}: its post-fit residuals fit its stamps shifted by {x.offset_s * 1e3:+.0f} +- "
            f"{x.sigma_s * 1e3:.0f} ms but the flight does not determine its offset against the IMU: its sigmas "
            f"are inflated for a shift of {shift * 1e3:.0f} ms ({mine}); measure it with fgnav calib time on a "
            f"flight with speed changes and turns, and give it in the rig"
        )
    ns1, t_ns = _resolve_noise(streams, rig1, m, options)
    factors: dict[str, float] | None = dict(ns1.factors) if ns1 is not None else None
    if inflate:
        # the EKF estimates its own noise scale: the first solve's, inflated
        factors = dict(factors or (ns0 if m is Method.EKF and ns0 else {}))
        for g, f in inflate.items():
            factors[g] = factors.get(g, 1.0) * f
    final = resolve(rig1, m, _final_options(m, options, factors))
    rows, final = _report(final, m, by, ok, current, applied, fired, tests)
    after = detect(final, streams, rig1, options)
    still = _fired([x for x in after if x.sensor not in unobserved])
    for x in still:
        warns.append(
            f"{x.sensor}: after the time-offset estimate its post-fit residuals still fit its stamps shifted by "
            f"{x.offset_s * 1e3:+.0f} +- {x.sigma_s * 1e3:.0f} ms; check its clock (fgnav calib time --drift)"
        )
    for w in warns:
        logger.warning("%s: %s", m.value, w)
    final = _with_noise_note(final, ns1, t_ns, inflate)
    summary = "; ".join(
        f"{r['sensor']} {r['offset_s'] * 1e3:+.1f} +- {r['sigma_s'] * 1e3:.1f} ms"
        + ("" if r["applied"] else " (not determined)")
        for r in rows
    )
    note = (
        f"clock offsets: the post-fit residuals fit shifted stamps ({names}); re-solved with the time "
        f"offsets estimated against the IMU (added to the rig's time_offset_s): {summary}"
    )
    return _annotated(
        final,
        sol,
        est_sol,
        t0,
        c0,
        [note, *warns],
        {"clock_offsets": summary},
        {"time_offsets": rows, "time_offset_warnings": warns},
        tests,
        after,
    )


def _annotated(
    out: Solution,
    sol: Solution,
    est_sol: Solution,
    t0: float,
    c0: float,
    notes: list[str],
    meta: dict[str, Any],
    diag: dict[str, Any],
    tests: list[TimeOffsetTest],
    after: list[TimeOffsetTest],
) -> Solution:
    """``out`` (the re-solve, or the first solution kept) with the check's notes, diagnostics and timings."""
    tr = out.trajectory
    text = "; ".join(x for x in (str(tr.meta.get("notes", "")), *notes) if x)
    tm = dict(out.timings_s)
    if out is not sol:
        tm["first_solve"] = float(sol.timings_s.get("total", 0.0))
    tm["time_offset_estimate"] = float(est_sol.timings_s.get("total", 0.0))
    tm["time_offset_check_cpu"] = time.process_time() - c0
    tm["total"] = float(sol.timings_s.get("total", 0.0)) + time.perf_counter() - t0
    return Solution(
        trajectory=dataclasses.replace(tr, meta={**tr.meta, **meta, "notes": text}),
        method=out.method,
        timings_s=tm,
        diagnostics={
            **out.diagnostics,
            **diag,
            "time_offset_tests": [_test_row(x) for x in tests],
            "time_offset_tests_after": [_test_row(x) for x in after],
        },
    )


def _unexplained(fired: list[TimeOffsetTest], after: list[TimeOffsetTest]) -> bool:
    """Whether every sensor that fired still fires, with at least ``UNEXPLAINED`` of its first offset."""
    first = {x.sensor: abs(x.offset_s) for x in fired}
    kept = {x.sensor for x in _fired(after) if x.sensor in first and abs(x.offset_s) >= UNEXPLAINED * first[x.sensor]}
    return kept == set(first)


def _rejected(
    sol: Solution,
    m: Method,
    names: str,
    tests: list[TimeOffsetTest],
    after: list[TimeOffsetTest],
    t0: float,
    c0: float,
    est_sol: Solution,
) -> Solution:
    """The first solution, kept: the time-offset states did not explain what the test saw."""
    left = ", ".join(f"{x.sensor} {x.offset_s * 1e3:+.0f} +- {x.sigma_s * 1e3:.0f} ms" for x in _fired(after))
    msg = (
        f"the post-fit residuals fit shifted stamps ({names}), but with the time offsets estimated they still "
        f"do ({left}): not a clock offset the flight shows (a calibration leftover or another model error "
        f"correlated with the motion); the solution with the rig's clocks is kept (fgnav calib time to check)"
    )
    logger.warning("%s: %s", m.value, msg)
    diag = {"time_offset_warnings": [msg], "time_offsets_rejected": True}
    return _annotated(sol, sol, est_sol, t0, c0, [f"clock offsets: {msg}"], {}, diag, tests, after)


def _test_row(x: TimeOffsetTest) -> dict[str, Any]:
    return {
        "sensor": x.sensor,
        "offset_s": float(x.offset_s),
        "sigma_s": float(x.sigma_s),
        "n": int(x.n),
        "significant": x.significant(DETECT_SIGMAS, DETECT_MIN_S),
    }


def _report(
    final: Solution,
    m: Method,
    by: Mapping[str, StateEstimate],
    ok: Mapping[str, StateEstimate],
    current: Mapping[str, float],
    applied: Mapping[str, float],
    fired: list[TimeOffsetTest],
    tests: list[TimeOffsetTest],
) -> tuple[list[dict[str, Any]], Solution]:
    """Per sensor, the offset the final solution stands on with its sigma; the batch's header in totals."""
    from fgnav.ppk.problem.extra import header_text

    test = {x.sensor: x for x in tests}
    fin: dict[str, StateEstimate] = {}
    if m is Method.BATCH:
        fest = final.diagnostics.get("calibration_estimates", [])
        fin = {e.state.sensor: e for e in fest if e.state.kind == "time"}
    rows = []
    for s, e in by.items():
        base = applied.get(s, current[s])
        if s in fin and math.isfinite(float(fin[s].sigma[0])):
            value, sigma = base + float(fin[s].value[0]), float(fin[s].sigma[0])  # re-estimated around it
        else:
            value, sigma = (base, float(e.sigma[0])) if s in ok else (current[s], float("nan"))
        x = test.get(s)
        rows.append(
            {
                "sensor": s,
                "offset_s": value,
                "sigma_s": sigma,
                "rig_offset_s": current[s],
                "applied": s in ok,
                "estimate_sigma_s": float(e.sigma[0]),
                "observed": bool(e.observed[0]),
                "fired": any(t.sensor == s for t in fired),
                "test_offset_s": float(x.offset_s) if x else float("nan"),
                "test_sigma_s": float(x.sigma_s) if x else float("nan"),
            }
        )
    if fin:
        # the batch's states are corrections to the corrected rig: its header and rows give totals
        tot = {s: applied.get(s, current[s]) for s in fin}
        est = [
            dataclasses.replace(e, value=e.value + np.r_[tot[e.state.sensor], np.zeros(e.state.dim - 1)])
            if e.state.kind == "time"
            else e
            for e in final.diagnostics.get("calibration_estimates", [])
        ]
        diag = {**final.diagnostics, "calibration_estimates": est, "calibration": [r for e in est for r in e.rows()]}
        tr = final.trajectory
        traj = dataclasses.replace(tr, meta={**tr.meta, "calibration": header_text(est)})
        final = Solution(trajectory=traj, method=final.method, timings_s=final.timings_s, diagnostics=diag)
    return rows, final


def _with_noise_note(sol: Solution, ns: Any, t_ns: float, inflate: Mapping[str, float]) -> Solution:
    """The re-solve was given the noise scale estimated on the corrected rig: its notes say so.

    The solvers note a given scale as ``given in the options`` next to its factors; here they were
    estimated (on the corrected rig, ``ns``), and inflated where an offset is not determined.
    """
    given = "noise scale: given in the options"
    if ns is None or given in ns.notes:
        return sol
    tr = sol.trajectory
    said = [*ns.notes]
    if inflate:
        said.append(
            "noise scale inflated for undetermined time offsets: "
            + ", ".join(f"{g} x{f:.2f}" for g, f in sorted(inflate.items()))
        )
    notes = "; ".join([x for x in str(tr.meta.get("notes", "")).split("; ") if x and x != given] + said)
    traj = dataclasses.replace(tr, meta={**tr.meta, "notes": notes})
    diag = {**sol.diagnostics, "noise_scale_iterations": ns.iterations, "noise_scale_converged": ns.converged}
    tm = {**sol.timings_s, "noise_estimation": t_ns}
    return Solution(trajectory=traj, method=sol.method, timings_s=tm, diagnostics=diag)


__all__ = ["DETECT_MIN_S", "DETECT_SIGMAS", "check_time_offsets", "detect", "enabled"]
