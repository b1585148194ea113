# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""What a report shows, computed once: the QC summary (JSON-able) and the arrays of the figures.

:func:`analyze` reads what the trajectory carries (sigmas, the QC columns of ``combined``, the
header keys of ``docs/formats.md``) and, when given, the flight, the rig, the truth and the
in-memory :class:`fgnav.ppk.solution.Solution` (solver decisions, timings, noise scale factors,
alignment). Whatever is missing is reported as not available; nothing is guessed.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import chi2

from fgnav._typing import FloatArray
from fgnav.core.masks import true_runs
from fgnav.io.flight import Flight
from fgnav.io.trajectory import Trajectory
from fgnav.report.qc import QcOptions, QcVerdict, judge
from fgnav.rig import Rig

SCHEMA = "fgnav-qc/1"
SOLVER_COUNTS = ("gnss_downweighted", "gnss_vel_downweighted", "range_removed", "angle_removed")
RESERVED_HEADER_KEYS = ("noise_scale", "alignment", "timings_s", "solver_qc")


@dataclass(frozen=True)
class Separation:
    """Forward-backward position separation of a ``combined`` trajectory.

    Attributes:
        sep: (N, 3) forward minus backward position, ENU [m].
        sigma: (N, 3) its 1-sigma [m] (``sep_std_*`` columns, else ``sqrt(2)`` times the fused
            sigma, an approximation).
        beyond: (N,) epochs flagged by the solver's separation check (``sep_flag``), or, in files
            without it, where an axis exceeds ``separation_k`` sigma.
        source: where ``sigma`` came from.
    """

    sep: FloatArray
    sigma: FloatArray
    beyond: np.ndarray
    source: str


@dataclass(frozen=True)
class FlightAnalysis:
    """Everything a report needs.

    Attributes:
        traj: the trajectory.
        summary: the QC summary (``docs/report.md``), JSON-able.
        verdict: the QC verdict.
        options: the thresholds used.
        aiding: epochs of each aiding sensor [s] (``gnss``, station ids).
        gnss_outages: (start, end) of GNSS gaps longer than ``gap_s`` [s].
        unaided: (start, end) of gaps of every position aiding longer than ``gap_s`` [s].
        residuals: normalized post-fit residuals (:mod:`fgnav.ppk.residuals`), or None.
        separation: the forward-backward separation, or None.
        errors: errors against the truth (:class:`fgnav.ppk.evaluate.Errors`), or None.
        stations: ENU position of each rig station at the trajectory's origin [m].
    """

    traj: Trajectory
    summary: dict[str, Any]
    verdict: QcVerdict
    options: QcOptions
    aiding: dict[str, FloatArray] = field(default_factory=dict)
    gnss_outages: list[tuple[float, float]] = field(default_factory=list)
    unaided: list[tuple[float, float]] = field(default_factory=list)
    residuals: list[Any] | None = None
    separation: Separation | None = None
    errors: Any = None
    stations: dict[str, FloatArray] = field(default_factory=dict)


def parse_key_values(text: str) -> dict[str, float | str]:
    """Parse ``a=1.0, b=x`` (commas, semicolons or spaces between items) into a dict.

    Numbers become floats; other values stay text. Items without ``=`` are ignored.
    """
    out: dict[str, float | str] = {}
    for item in re.split(r"[,;\s]+", text.strip()):
        key, sep, val = item.partition("=")
        if not sep or not key:
            continue
        try:
            out[key] = float(val)
        except ValueError:
            out[key] = val
    return out


def epoch_weights(t_s: FloatArray) -> FloatArray:
    """Time each epoch stands for [s]: half the intervals to its neighbours (ends: half of one)."""
    t = np.asarray(t_s, float)
    if len(t) < 2:
        return np.zeros(len(t))
    d = np.diff(t)
    w = np.zeros(len(t))
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    return w


def runs(mask: np.ndarray, t_s: FloatArray) -> list[tuple[float, float, float]]:
    """Contiguous runs of True: ``(start [s], end [s], duration [s])`` (duration from epoch weights)."""
    m = np.asarray(mask, bool)
    if not m.any():
        return []
    w = epoch_weights(t_s)
    return [(float(t_s[a]), float(t_s[b - 1]), float(w[a:b].sum())) for a, b in true_runs(m)]


def gaps(epochs: FloatArray, start_s: float, end_s: float, max_gap_s: float) -> list[tuple[float, float]]:
    """Gaps longer than ``max_gap_s`` between sorted ``epochs`` within ``[start_s, end_s]``.

    The span before the first and after the last epoch count as gaps too.
    """
    e = np.asarray(epochs, float)
    e = e[(e >= start_s) & (e <= end_s)]
    bounds = np.concatenate([[start_s], np.unique(e), [end_s]])
    d = np.diff(bounds)
    return [(float(bounds[i]), float(bounds[i + 1])) for i in np.flatnonzero(d > max_gap_s)]


def _stats(x: FloatArray) -> dict[str, float]:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not len(x):
        return {"mean": math.nan, "median": math.nan, "p95": math.nan, "max": math.nan}
    return {
        "mean": float(np.mean(x)),
        "median": float(np.median(x)),
        "p95": float(np.percentile(x, 95)),
        "max": float(np.max(x)),
    }


def _sigma_summary(traj: Trajectory, o: QcOptions) -> dict[str, Any]:
    if traj.sigma_p is None:
        return {"available": False}
    sp = np.asarray(traj.sigma_p, float)
    h = np.hypot(sp[:, 0], sp[:, 1])
    u = sp[:, 2]
    w = epoch_weights(traj.t_s)
    out: dict[str, Any] = {"available": True, "nonfinite_epochs": int((~np.isfinite(sp)).any(axis=1).sum())}
    for key, x, check, fail in (
        ("horizontal_m", h, o.sigma_h_check_m, o.sigma_h_fail_m),
        ("vertical_m", u, o.sigma_u_check_m, o.sigma_u_fail_m),
    ):
        s = _stats(x)
        s["time_above_check_s"] = float(w[x > check].sum())
        s["time_above_fail_s"] = float(w[x > fail].sum())
        out[key] = s
    if traj.sigma_v is not None:
        out["velocity_mps"] = _stats(np.linalg.norm(traj.sigma_v, axis=1))
    if traj.sigma_att is not None:
        att = np.degrees(np.asarray(traj.sigma_att, float))
        out["attitude_deg"] = {ax: _stats(att[:, i]) for i, ax in enumerate(("roll", "pitch", "yaw"))}
    return out


def _separation(traj: Trajectory, o: QcOptions) -> tuple[Separation | None, dict[str, Any] | None]:
    ex = traj.extra
    cols = ("sep_e", "sep_n", "sep_u")
    if not all(c in ex for c in cols):
        return None, None
    sep = np.column_stack([np.asarray(ex[c], float) for c in cols])
    std_cols = ("sep_std_e", "sep_std_n", "sep_std_u")
    if all(c in ex for c in std_cols):
        sigma = np.column_stack([np.asarray(ex[c], float) for c in std_cols])
        source = "sep_std columns (covariance of the difference)"
    elif traj.sigma_p is not None:
        sigma = math.sqrt(2.0) * np.asarray(traj.sigma_p, float)
        source = "sqrt(2) x fused sigma (approximation: the file has no sep_std columns)"
    else:
        return None, None
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.abs(sep) / sigma
    ratio = np.where(np.isfinite(ratio), ratio, 0.0)
    threshold = None
    if "sep_flag" in ex:
        # the solver's own check (chi-square of the separation with its covariance at 3 sigma,
        # spans of consecutive keyframes, failed window checks), the one its output acted on,
        # confirmed at the flight-wide false-alarm rate (qc module docstring)
        beyond = np.asarray(ex["sep_flag"], float) > 0.5
        check = "solver's separation check (sep_flag)"
        if "sep_nis_p" in ex and "sep_nis_att" in ex:
            nis = np.column_stack([np.asarray(ex["sep_nis_p"], float), np.asarray(ex["sep_nis_att"], float)])
            n = max(int(np.isfinite(nis).all(axis=1).sum()), 1)
            threshold = float(chi2.isf(o.separation_false_alarm / n, 3))
            with np.errstate(invalid="ignore"):
                significant = ~np.isfinite(nis).all(axis=1) | (nis > threshold).any(axis=1)
            if "window_inconsistent" in ex:
                significant |= np.asarray(ex["window_inconsistent"], float) > 0.5
            beyond &= significant
            check += (
                f" confirmed at chi-square(3) > {threshold:.1f} (flight-wide false alarm "
                f"{o.separation_false_alarm:g} over {n} keyframes) or a failed window check"
            )
    else:
        beyond = np.asarray((ratio > o.separation_k).any(axis=1), bool)
        check = f"|separation| > {o.separation_k:g} sigma on an axis"
    rr = runs(beyond, traj.t_s)
    longest = max(rr, key=lambda r: r[2]) if rr else None
    norm = np.linalg.norm(sep, axis=1)
    in_longest = beyond & (traj.t_s >= longest[0]) & (traj.t_s <= longest[1]) if longest else beyond
    worst = int(np.argmax(ratio.max(axis=1)))
    spans = traj.meta.get("separation_spans")
    summary = {
        "sigma_source": source,
        "check": check,
        "spans": str(spans) if spans else None,
        "k": o.separation_k,
        "position_m": {"rmse": float(np.sqrt(np.mean(norm**2))), "max": float(norm.max())},
        "max_ratio": float(ratio.max()),
        "worst_t_s": float(traj.t_s[worst]),
        "time_beyond_s": float(sum(r[2] for r in rr)),
        "longest_beyond_s": float(longest[2]) if longest else 0.0,
        "longest_beyond": [longest[0], longest[1]] if longest else None,
        "max_beyond_m": float(np.nanmax(norm[in_longest])) if in_longest.any() else 0.0,
        "nis_threshold": threshold,
    }
    return Separation(sep=sep, sigma=sigma, beyond=beyond, source=source), summary


def _aiding_epochs(flight: Flight | None, rig: Rig | None, meas: Any) -> dict[str, FloatArray]:
    """Epochs per aiding sensor: from the rig-applied measurements, else the raw flight."""
    out: dict[str, FloatArray] = {}
    if meas is not None:
        if meas.gnss is not None:
            out["gnss"] = np.asarray(meas.gnss.t_s, float)
        for tr in meas.tracks:
            out[tr.station_id] = np.asarray(tr.t_s, float)
        return out
    if flight is None:
        return out
    if flight.gnss is not None and len(flight.gnss):
        out["gnss"] = flight.gnss["t"].to_numpy(float)
    for kind in ("laser", "radar"):
        df = getattr(flight, kind)
        if df is None or not len(df):
            continue
        if "station" in df.columns:
            for sid, part in df.groupby(df["station"].astype(str)):
                out[str(sid)] = part["t"].to_numpy(float)
        else:
            out[kind] = df["t"].to_numpy(float)
    return out


def _solver_counts(solution: Any, traj: Trajectory) -> dict[str, dict[str, int]] | None:
    """Second-stage decisions of the solver: ``{pass: {count: n}}`` (``all`` for one pass)."""
    diag: Mapping[str, Any] = getattr(solution, "diagnostics", None) or {}
    out: dict[str, dict[str, int]] = {}
    for name, d in (("all", diag), ("forward", diag.get("forward")), ("backward", diag.get("backward"))):
        if isinstance(d, Mapping):
            c = {k: int(d[k]) for k in SOLVER_COUNTS if isinstance(d.get(k), int | float)}
            if c:
                out[name] = c
    if out:
        return out
    text = traj.meta.get("solver_qc")
    if not text:
        return None
    for key, val in parse_key_values(str(text)).items():
        if not isinstance(val, float):
            continue
        pname, _, cname = key.rpartition(".")
        out.setdefault(pname or "all", {})[cname] = int(val)
    return out or None


def _dict_from(solution: Any, traj: Trajectory, key: str) -> dict[str, Any] | None:
    diag = getattr(solution, "diagnostics", None) or {}
    val = diag.get(key)
    if isinstance(val, Mapping) and val:
        return {
            str(k): (float(v) if isinstance(v, int | float) and not isinstance(v, bool) else v) for k, v in val.items()
        }
    text = traj.meta.get(key)
    if text:
        parsed = parse_key_values(str(text))
        return dict(parsed) if parsed else {"text": str(text)}
    return None


def _residual_summary(residuals: list[Any]) -> dict[str, Any]:
    out = {}
    for r in residuals:
        z = r.normalized[r.flag == 0] if (r.flag == 0).any() else r.normalized
        out[r.name] = {
            "sensor": r.sensor,
            "group": r.group,
            "components": list(r.components),
            "count": int(len(r.t_s)),
            "used": int((r.flag == 0).sum()),
            "downweighted": int((r.flag == 1).sum()),
            "rejected": int((r.flag == 2).sum()),
            # of the measurements kept (flag 0): the noise model's check; the flagged ones count above
            "rms": [float(v) for v in np.sqrt(np.mean(z**2, axis=0))],
            "mean": [float(v) for v in np.mean(z, axis=0)],
            "max_norm": float(r.norm.max()),
        }
    return out


def _factor_total(residuals: dict[str, Any] | None, aiding: dict[str, FloatArray], flight: Flight | None) -> int:
    if residuals:
        return int(sum(r["count"] for r in residuals.values()))
    n = 0
    for name, t in aiding.items():
        if name == "gnss":
            has_v = flight is not None and flight.gnss is not None and {"ve", "vn", "vu"} <= set(flight.gnss.columns)
            n += len(t) * (2 if has_v else 1)
        else:
            n += 2 * len(t)  # a range and an angle pair per station epoch
    return n


def _gnss_error_summary(traj: Trajectory) -> dict[str, Any] | None:
    """The ``gnss_err_flag`` column (``fgnav.ppk.gnss_error``) summarized; None without it."""
    ex = traj.extra or {}
    if "gnss_err_flag" not in ex:
        return None
    flag = np.asarray(ex["gnss_err_flag"], float) > 0
    g = np.column_stack([np.asarray(ex.get(f"gnss_err_{c}", np.full(len(flag), np.nan)), float) for c in "en"])
    has = np.isfinite(g).all(axis=1)
    spans = [(float(traj.t_s[a]), float(traj.t_s[b - 1])) for a, b in true_runs(flag)]
    longest = max(spans, key=lambda s: s[1] - s[0]) if spans else None
    norm = np.hypot(g[:, 0], g[:, 1])
    return {
        "flagged_epochs": int((flag & has).sum()),
        "spans": [list(s) for s in spans],
        "longest_s": float(longest[1] - longest[0]) if longest else 0.0,
        "longest": list(longest) if longest else None,
        "max_m": float(norm[flag & has].max()) if (flag & has).any() else 0.0,
    }


def analyze(
    traj: Trajectory,
    *,
    flight: Flight | None = None,
    rig: Rig | None = None,
    truth: Trajectory | None = None,
    solution: Any = None,
    options: QcOptions | None = None,
    sources: Mapping[str, str | None] | None = None,
) -> FlightAnalysis:
    """Compute the QC summary, the verdict and the figure data of a trajectory.

    Args:
        traj: the trajectory (any method; ``combined`` carries the separation QC columns).
        flight: the flight it was solved from (aiding availability; residuals with ``rig``).
        rig: the rig it was solved with (residuals, station positions, time offsets).
        truth: a reference trajectory (errors, Table 4 statistics, sigma consistency).
        solution: the in-memory solution (solver decisions, timings, noise scale factors,
            alignment), or None to read them from the trajectory's header.
        options: QC thresholds.
        sources: paths to record in the summary (``trajectory``, ``flight``, ``rig``, ``truth``).

    Returns:
        The analysis; ``summary`` follows ``docs/report.md``.

    Raises:
        FgnavError: if the flight cannot be read with the rig, or the truth does not overlap.
    """
    from fgnav.ppk.evaluate import (
        compute_errors,
        consistency_detail,
        consistency_summary,
        error_statistics,
        shares_inside,
    )

    o = options or QcOptions()
    t = np.asarray(traj.t_s, float)
    t0, t1 = float(t[0]), float(t[-1])
    meas = None
    residuals = None
    stations: dict[str, FloatArray] = {}
    if rig is not None:
        stations = {st.id: np.asarray(st.enu_p_station(traj.origin), float) for st in rig.stations}
    if flight is not None and rig is not None:
        from fgnav.ppk.measurements import collect
        from fgnav.ppk.residuals import aiding_residuals

        meas = collect(flight, rig)
        residuals = aiding_residuals(
            traj, flight, rig, gnss_outlier_sigma=o.gnss_outlier_sigma, track_outlier_sigma=o.track_outlier_sigma
        )
    aiding = _aiding_epochs(flight, rig, meas)
    ex = traj.extra
    aiding_source = "flight" if aiding else None
    if not aiding and "aiding_used_fwd" in ex:
        n_aid = np.asarray(ex["aiding_used_fwd"], float) + np.asarray(ex.get("aiding_rejected_fwd", 0.0), float)
        aiding = {"aided keyframes": t[n_aid > 0]}
        aiding_source = "trajectory (keyframes with aiding factors)"
    # GNSS outages: from the GNSS epochs, else the combined solution's gnss_available column
    if "gnss" in aiding:
        gnss_out = gaps(aiding["gnss"], t0, t1, o.gap_s)
    elif "gnss_available" in ex:
        gnss_out = [(a, b) for a, b, _ in runs(np.asarray(ex["gnss_available"], float) < 0.5, t)]
    else:
        gnss_out = []
    position_epochs = np.unique(np.concatenate(list(aiding.values()))) if aiding else np.zeros(0)
    unaided = gaps(position_epochs, t0, t1, o.gap_s) if aiding else []
    duration = max(t1 - t0, 1e-9)
    sensors = {}
    for name, e in aiding.items():
        inside = e[(e >= t0) & (e <= t1)]
        sensors[name] = {
            "epochs": int(len(inside)),
            "rate_hz": float(len(inside) / duration),
            "first_s": float(inside[0]) if len(inside) else None,
            "last_s": float(inside[-1]) if len(inside) else None,
            "longest_gap_s": float(max((b - a for a, b in gaps(inside, t0, t1, 0.0)), default=0.0)),
        }
    longest_unaided = max(unaided, key=lambda g: g[1] - g[0]) if unaided else None
    longest_gnss = max(gnss_out, key=lambda g: g[1] - g[0]) if gnss_out else None
    have_gnss_info = "gnss" in aiding or "gnss_available" in ex
    outages = {
        "gnss": [list(g) for g in gnss_out] if have_gnss_info else None,
        "longest_gnss_outage_s": (float(longest_gnss[1] - longest_gnss[0]) if longest_gnss else 0.0)
        if have_gnss_info
        else None,
        "unaided": [list(g) for g in unaided] if aiding else None,
        "longest_unaided_s": (float(longest_unaided[1] - longest_unaided[0]) if longest_unaided else 0.0)
        if aiding
        else None,
        "longest_unaided": list(longest_unaided) if longest_unaided else None,
    }
    # measurement decisions
    res_summary = _residual_summary(residuals) if residuals is not None else None
    solver = _solver_counts(solution, traj)
    total = _factor_total(res_summary, aiding if aiding_source == "flight" else {}, flight)
    frac = None
    src = None
    if solver and total:
        frac = max(sum(c.values()) for c in solver.values()) / total
        src = "solver's second stage"
    elif res_summary and total:
        frac = sum(r["downweighted"] + r["rejected"] for r in res_summary.values()) / total
        src = "post-fit residuals"
    elif "aiding_rejected_fwd" in ex and "aiding_used_fwd" in ex:
        rej = max(float(np.sum(ex["aiding_rejected_fwd"])), float(np.sum(ex.get("aiding_rejected_bwd", 0.0))))
        used = float(np.sum(ex["aiding_used_fwd"]))
        frac = rej / (rej + used) if rej + used > 0 else None
        src = "trajectory QC columns"
    time_offsets = None
    if residuals is not None:
        from fgnav.ppk.residuals import time_offset_tests

        time_offsets = [
            {
                "sensor": x.sensor,
                "offset_s": x.offset_s,
                "sigma_s": x.sigma_s,
                "n": x.n,
                "significant": x.significant(o.time_offset_sigmas, o.time_offset_min_s),
            }
            for x in time_offset_tests(residuals)
        ]
    measurements = {
        "solver": solver,
        "residuals": res_summary,
        "time_offsets": time_offsets,
        "factors": total or None,
        "rejected_fraction": frac,
        "rejected_source": src,
    }
    sep_data, sep_summary = _separation(traj, o)
    errors = None
    truth_summary = None
    if truth is not None:
        errors = compute_errors(traj, truth)
        st = error_statistics(traj, truth)
        cons = shares_inside(errors)
        truth_summary = {
            "epochs": int(len(errors.t_s)),
            "statistics": {row: {c: float(v) for c, v in st.loc[row].items()} for row in st.index},
            "inside_2sigma": {k: (None if v != v else float(v)) for k, v in cons.items()},
        }
        if errors.sigma_p is not None:
            truth_summary["inside_2sigma_samples"] = consistency_summary(consistency_detail(errors))
    notes = [n.strip() for n in str(traj.meta.get("notes", "")).split(";") if n.strip()]
    timings = getattr(solution, "timings_s", None) or None
    if timings is None and traj.meta.get("timings_s"):
        timings = {k: v for k, v in parse_key_values(str(traj.meta["timings_s"])).items() if isinstance(v, float)}
    geo0 = traj.geodetic()[0]
    summary: dict[str, Any] = {
        "schema": SCHEMA,
        "flight": {
            **{k: (str(v) if v is not None else None) for k, v in (sources or {}).items()},
            "method": str(traj.meta.get("method", "unknown")),
            "epochs": int(len(t)),
            "start_s": t0,
            "end_s": t1,
            "duration_s": t1 - t0,
            "origin": [float(x) for x in traj.origin],
            "start_lat_lon_h": [float(x) for x in geo0],
        },
        "sigma": _sigma_summary(traj, o),
        "separation": sep_summary,
        "gnss_error": _gnss_error_summary(traj),
        "aiding": {
            "source": aiding_source,
            "sensors": sensors,
            "position_rate_hz": float(
                len(position_epochs[(position_epochs >= t0) & (position_epochs <= t1)]) / duration
            )
            if aiding
            else None,
        },
        "outages": outages,
        "measurements": measurements,
        "noise_scale": _dict_from(solution, traj, "noise_scale"),
        "alignment": _dict_from(solution, traj, "alignment"),
        "timings_s": {str(k): float(v) for k, v in timings.items()} if timings else None,
        "notes": notes,
        "truth": truth_summary,
        "thresholds": o.to_dict(),
    }
    verdict = judge(summary, o)
    summary.update(verdict.to_dict())
    return FlightAnalysis(
        traj=traj,
        summary=summary,
        verdict=verdict,
        options=o,
        aiding=aiding,
        gnss_outages=gnss_out,
        unaided=unaided,
        residuals=residuals,
        separation=sep_data,
        errors=errors,
        stations=stations,
    )


def header_keys(solution: Any) -> dict[str, str]:
    """Header keys that let ``fgnav report TRAJ`` show what only the solution knows.

    ``timings_s`` (``stage=seconds, ...``), ``solver_qc`` (the second stage's counts, prefixed by
    the pass for ``combined``), and ``noise_scale`` / ``alignment`` when the solution's
    diagnostics carry them (``key=value, ...``). See ``docs/formats.md``.
    """
    out: dict[str, str] = {}
    timings = getattr(solution, "timings_s", None) or {}
    if timings:
        out["timings_s"] = ", ".join(f"{k}={float(v):.3f}" for k, v in timings.items())
    diag = getattr(solution, "diagnostics", None) or {}
    parts = []
    for name, d in (("", diag), ("forward.", diag.get("forward")), ("backward.", diag.get("backward"))):
        if isinstance(d, Mapping):
            parts += [f"{name}{k}={int(d[k])}" for k in SOLVER_COUNTS if isinstance(d.get(k), int | float)]
    if parts:
        out["solver_qc"] = ", ".join(parts)
    for key in ("noise_scale", "alignment"):
        val = diag.get(key)
        if isinstance(val, Mapping) and val:
            out[key] = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in val.items())
    return out


def annotate(solution: Any) -> Trajectory:
    """Return the solution's trajectory with :func:`header_keys` added to its header (existing keys kept)."""
    import dataclasses

    traj: Trajectory = solution.trajectory
    meta = dict(traj.meta)
    for k, v in header_keys(solution).items():
        meta.setdefault(k, v)
    return dataclasses.replace(traj, meta=meta)


__all__ = [
    "FlightAnalysis",
    "RESERVED_HEADER_KEYS",
    "SCHEMA",
    "Separation",
    "analyze",
    "annotate",
    "epoch_weights",
    "gaps",
    "header_keys",
    "parse_key_values",
    "runs",
]
