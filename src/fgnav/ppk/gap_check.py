# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Sigmas in aiding gaps checked against outages simulated on the flight itself.

The noise scale factors (:mod:`fgnav.ppk.problem.noise`) fit the IMU's white noise to what the
aided flight shows between two fixes. Inside a gap in the position aiding (a GNSS outage with no
station in view) the error grows from what the IMU model leaves out: scale factors,
misalignments, vibration, a bias that is not a random walk. On the real logs the sigmas there
were too small: the RTKLIB car drive with three withheld windows had 80 % of the withheld fixes
inside 2 sigma, the handheld walk 72 % (``benchmarks/real_logs.md``).

A professional user checks this by withholding fixes where they exist and comparing. After
every default solve of a flight that has such gaps (:func:`fgnav.ppk.solve`),
:func:`check_gap_sigmas` does exactly that:

1. The flight's gaps: intervals between consecutive position-aiding epochs (GNSS, laser,
   radar) longer than ``GAP_INTERVALS`` times their median interval and ``MIN_GAP_S``. None:
   nothing runs, the solution is returned as it is.
2. Up to ``MAX_WINDOWS`` windows of the gaps' median length are placed in the aided part of the
   noise-estimation span (``noise_estimation_span_s``), each with an aided margin of half its
   length (at least ``MIN_MARGIN_S``) on either side, none in the first ``START_S``; shorter
   ones (down to the median over ``MAX_SHORTER``) where those do not fit.
3. The same method solves that span again with the windows' aiding withheld (the GNSS fixes
   kept as nodes with a sigma of ``WITHHELD_SIGMA_M``, station epochs removed), with the noise
   scale of the solve fixed.
4. At every withheld fix, per axis: the error of the antenna position against the fix ``e``, the
   solution's sigma ``s``, the sigma ``s_a`` at the window's aided edges (linear in time between
   them) and the fix's white sigma ``s_f`` (with its noise scale factor). The growth in the gap
   is ``g = max(s^2 - s_a^2, 0)``. The scale ``k >= 1`` solves ``mean(e^2 / (s_a^2 + k^2 g +
   s_f^2)) = 1``.
5. ``k`` is applied only when the mean at ``k = 1`` exceeds the 95 % point of a chi-square with
   three degrees of freedom per window, divided by those degrees (each window is one draw of a
   slowly varying error): a model whose sigmas are right is left alone 19 times in 20.
   Applied: in the flight's real gaps the position and velocity sigmas become
   ``sqrt(s_a^2 + k^2 g)`` (``s_a`` from the gap's edges; gaps longer than ``MAX_SHORTER`` times
   the simulated outages keep theirs), a warning and the trajectory header
   (``gap_sigma_scale``) say so, and ``diagnostics["gap_check"]`` has the figures.

The trajectory itself is not changed: inflating the IMU noise in the solve instead gave the same
coverage at a 15 % larger error on the car drive (x2: 0.314 -> 0.361 m). Attitude sigmas are
left as they are. The check never lowers a sigma. Switch it off with ``gap_check=False`` in the
method's options or ``fgnav solve --no-gap-check``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from fgnav._typing import FloatArray
from fgnav.core.streams import FlightStreams, head
from fgnav.errors import FgnavError
from fgnav.frames import geodetic2enu
from fgnav.ppk.solution import Method, Solution
from fgnav.rig import Rig

if TYPE_CHECKING:
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.ekf import EkfOptions
    from fgnav.ppk.window_problem import WindowOptions

    Options = BatchOptions | EkfOptions | WindowOptions | None

logger = logging.getLogger(__name__)

MIN_GAP_S = 2.0
"""A gap in the position aiding is at least this long [s] ..."""
GAP_INTERVALS = 3.0
"""... and this many median aiding intervals."""
MAX_WINDOWS = 8
"""Simulated outages at most."""
MIN_WINDOWS = 3
"""Fewer placements than this: the check is not run (noted)."""
MIN_MARGIN_S = 3.0
"""Aided margin on either side of a simulated outage, at least [s] (else half its length)."""
START_S = 15.0
"""No simulated outage starts within this long of the first aiding epoch [s] (alignment)."""
WITHHELD_SIGMA_M = 1.0e4
"""Position (and velocity) sigma of a withheld fix: a node, no information [m]."""
MAX_SCALE = 10.0
"""Largest scale applied; a larger need is reported as a broken IMU model."""
MAX_SHORTER = 4.0
"""Simulated outages are at least the gaps' median length over this; the scale they give is
applied to gaps at most this many times their length."""
CONFIDENCE = 0.95
"""Significance of the test that applies the scale."""


@dataclass(frozen=True)
class GapCheck:
    """What the check found.

    Attributes:
        gaps: the flight's gaps in the position aiding ``(start, end)`` [s].
        windows: the simulated outages ``(start, end)`` [s].
        n_fixes: withheld fixes scored.
        rms_before: RMS of error / sigma at the withheld fixes (the solution's sigmas).
        rms_after: the same with the scale.
        threshold: the mean square above which the scale is applied.
        scale: the growth scale found (1: none needed).
        applied: whether the flight's gaps got it.
        seconds: wall time of the check [s].
        error_h_mean: mean horizontal error of the antenna at the withheld fixes [m]: what a gap
            of that length costs on this flight (a QC figure for the user).
        error_h_max: its maximum [m].
        n_scaled: gaps whose sigmas were scaled (those at most ``MAX_SHORTER`` times the outages' length).
    """

    gaps: tuple[tuple[float, float], ...]
    windows: tuple[tuple[float, float], ...]
    n_fixes: int
    rms_before: float
    rms_after: float
    threshold: float
    scale: float
    applied: bool
    seconds: float
    error_h_mean: float = math.nan
    error_h_max: float = math.nan
    n_scaled: int = 0

    def text(self) -> str:
        """One line for the notes, the log and the CLI."""
        lw = self.windows[0][1] - self.windows[0][0] if self.windows else 0.0
        what = (
            f"sigma growth in {self.n_scaled} of the {len(self.gaps)} aiding gap(s) x{self.scale:.2f}"
            if self.applied
            else "sigmas in the aiding gaps kept"
        )
        return (
            f"gap check: {len(self.windows)} simulated outages of {lw:.0f} s, {self.n_fixes} withheld fixes "
            f"(horizontal error {self.error_h_mean:.3g} m mean, {self.error_h_max:.3g} m max), "
            f"error/sigma RMS {self.rms_before:.2f}"
            + (f" -> {self.rms_after:.2f}" if self.applied else f" (test threshold {math.sqrt(self.threshold):.2f})")
            + f": {what}"
        )

    def as_dict(self) -> dict[str, Any]:
        """The figures for ``diagnostics["gap_check"]`` (every field, and ``text``)."""
        return {**dataclasses.asdict(self), "text": self.text()}


def enabled(options: Any) -> bool:
    """Whether the options ask for the check (default yes)."""
    return bool(getattr(getattr(options, "problem", options), "gap_check", True))


def aiding_times(streams: FlightStreams, rig: Rig) -> FloatArray:
    """Sorted solver times of every position-aiding epoch (GNSS fixes, station epochs) [s]."""
    from fgnav.ppk.measurements import sensor_times

    parts = []
    if streams.gnss is not None and len(streams.gnss.stamp_ns):
        parts.append(sensor_times(streams, streams.gnss.stamp_ns, rig.gnss))
    for tr in streams.tracks.values():
        if len(tr.stamp_ns):
            parts.append(streams.t_s(tr.stamp_ns))
    return np.unique(np.concatenate(parts)) if parts else np.zeros(0)


def aiding_gaps(t_aid: FloatArray) -> tuple[list[tuple[float, float]], float]:
    """The gaps ``(start, end)`` of the aiding epochs (module docstring) and the threshold used [s]."""
    if len(t_aid) < 3:
        return [], math.inf
    d = np.diff(t_aid)
    thr = max(MIN_GAP_S, GAP_INTERVALS * float(np.median(d)))
    idx = np.flatnonzero(d > thr)
    return [(float(t_aid[i]), float(t_aid[i + 1])) for i in idx], thr


def place_windows(t_aid: FloatArray, thr: float, length: float, end_s: float) -> list[tuple[float, float]]:
    """Up to ``MAX_WINDOWS`` outages of ``length`` in the aided part before ``end_s``, spread evenly."""
    margin = max(0.5 * length, MIN_MARGIN_S)
    d = np.diff(t_aid)
    # aided stretches: runs of aiding epochs with no interval above the threshold
    cuts = np.flatnonzero(d > thr)
    starts = np.r_[0, cuts + 1]
    stops = np.r_[cuts, len(t_aid) - 1]
    lo_all = float(t_aid[0]) + max(START_S, margin)
    cand: list[tuple[float, float]] = []  # (first start, last start) per stretch
    for a, b in zip(starts, stops, strict=True):
        lo = max(float(t_aid[a]) + margin, lo_all)
        hi = min(float(t_aid[b]), end_s) - margin - length
        if hi >= lo:
            cand.append((lo, hi))
    if not cand:
        return []
    total = sum(hi - lo for lo, hi in cand)
    step = max(length + 2 * margin, (total + length + 2 * margin) / MAX_WINDOWS)
    out: list[tuple[float, float]] = []
    for lo, hi in cand:
        s = lo if not out else max(lo, out[-1][1] + 2 * margin)
        while s <= hi and len(out) < MAX_WINDOWS:
            out.append((s, s + length))
            s += step
    return out


def inside(t: FloatArray, windows: list[tuple[float, float]]) -> np.ndarray:
    """Epochs strictly inside any of ``windows``."""
    t = np.asarray(t, float)
    return np.any([(t > a) & (t < b) for a, b in windows], axis=0) if windows else np.zeros(len(t), bool)


def withheld(streams: FlightStreams, rig: Rig, windows: list[tuple[float, float]]) -> tuple[FlightStreams, np.ndarray]:
    """The flight with the aiding of ``windows`` withheld, and the mask of the withheld GNSS rows.

    The withheld fixes keep their rows with a sigma of ``WITHHELD_SIGMA_M``; the other rows keep
    the file's sigma or, where it has none (NaN), the rig's, as
    :func:`fgnav.ppk.measurements.collect` reads them.
    """
    from fgnav.core.streams import cut_rows
    from fgnav.ppk.measurements import sensor_times

    g = streams.gnss
    assert g is not None
    mask = inside(sensor_times(streams, g.stamp_ns, rig.gnss), windows)

    def sigma(s: FloatArray | None) -> FloatArray:
        out = np.full((len(mask), 3), np.nan) if s is None else np.array(s, float, copy=True)
        out[mask] = WITHHELD_SIGMA_M
        return out

    sv = None if g.enu_v_ant is None else sigma(g.sigma_enu_v)
    gnss = dataclasses.replace(g, sigma_enu_p=sigma(g.sigma_enu_p), sigma_enu_v=sv)
    tracks = {k: cut_rows(tr, ~inside(streams.t_s(tr.stamp_ns), windows)) for k, tr in streams.tracks.items()}
    return dataclasses.replace(streams, gnss=gnss, tracks=tracks), mask


def _check_options(m: Method, options: Any, factors: Mapping[str, float] | None) -> Any:
    """The method's options for the check's solve: noise scale fixed, no further checks."""
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.ekf import EkfOptions
    from fgnav.ppk.window_problem import WindowOptions

    ns = dict(factors) if factors else None
    # the solve's own noise: its factors, or none when it used the rig's sigmas as they are
    common: dict[str, Any] = {
        "noise_scale": ns,
        "noise_estimation": False,
        "auto_time_offset": False,
        "gap_check": False,
    }
    if m is Method.BATCH:
        return dataclasses.replace(options if isinstance(options, BatchOptions) else BatchOptions(), **common)
    if m is Method.EKF:
        return dataclasses.replace(options if isinstance(options, EkfOptions) else EkfOptions(), **common)
    w = options if isinstance(options, WindowOptions) else WindowOptions()
    return dataclasses.replace(w, problem=dataclasses.replace(w.problem, **common))


def _span(options: Any) -> float | None:
    from fgnav.ppk.problem.options import ProblemOptions

    v = getattr(getattr(options, "problem", options), "noise_estimation_span_s", ProblemOptions.noise_estimation_span_s)
    return None if v is None else float(v)


def edge_sigma(t: FloatArray, t_s: FloatArray, sigma: FloatArray, a: float, b: float) -> FloatArray:
    """Sigma at ``t`` linear between the solution's sigma at the aided edges ``a`` and ``b`` of a gap."""
    ia = int(np.clip(np.searchsorted(t_s, a + 1e-6) - 1, 0, len(t_s) - 1))
    ib = int(np.clip(np.searchsorted(t_s, b - 1e-6), 0, len(t_s) - 1))
    w = np.clip((np.asarray(t, float) - a) / max(b - a, 1e-9), 0.0, 1.0)[:, None]
    out: FloatArray = (1.0 - w) * sigma[ia] + w * sigma[ib]
    return out


def fit_scale(e: FloatArray, s: FloatArray, s_a: FloatArray, s_f: FloatArray) -> tuple[float, float, float]:
    """``(mean square at k=1, k, mean square at k)`` of ``e / sqrt(s_a^2 + k^2 g + s_f^2)`` (module docstring)."""
    g = np.maximum(s**2 - s_a**2, 0.0)
    base = s_a**2 + s_f**2

    def ms(k: float) -> float:
        return float(np.mean(e**2 / np.maximum(base + k * k * g, 1e-300)))

    m1 = ms(1.0)
    if m1 <= 1.0 or not g.any():
        return m1, 1.0, m1
    if ms(MAX_SCALE) > 1.0:
        return m1, MAX_SCALE, ms(MAX_SCALE)
    from scipy.optimize import brentq

    k = float(brentq(lambda x: ms(x) - 1.0, 1.0, MAX_SCALE, xtol=1e-10))
    return m1, k, ms(k)


def _score(
    tr: Any, streams: FlightStreams, rig: Rig, mask: np.ndarray, windows: list[tuple[float, float]], factors: Any
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, np.ndarray]:
    """Per withheld fix and axis: error, sigma, edge sigma, fix sigma; and each fix's window (fixes at a node)."""
    from fgnav.ppk.measurements import collect
    from fgnav.ppk.problem.keyframes import nearest_node

    g = streams.gnss
    fixes = collect(streams, rig).gnss  # the fixes as the solver reads them: times, white sigma
    assert g is not None and fixes is not None and tr.sigma_p is not None
    tg = fixes.t_s
    t_s = np.asarray(tr.t_s, float)
    j = nearest_node(t_s, tg)
    at_node = np.abs(t_s[j] - tg) < 1e-3
    z = geodetic2enu(g.lat_deg, g.lon_deg, g.h_m, tr.origin)
    lever = np.array(rig.gnss.lever_arm, float)
    f = dict(factors or {})
    fs = np.array([f.get("gnss_pos", 1.0)] * 2 + [f.get("gnss_up", f.get("gnss_pos", 1.0))])
    sf = fixes.sigma_white if fixes.sigma_white is not None else fixes.sigma_p
    E, S, SA, SF, W = [], [], [], [], []
    for iw, (a, b) in enumerate(windows):
        rows = np.flatnonzero(mask & at_node & (tg > a) & (tg < b))
        if not len(rows):
            continue
        jj = j[rows]
        p = tr.enu_p[jj] + np.einsum("nij,j->ni", tr.enu_R_body[jj], lever)
        E.append(p - z[rows])
        S.append(tr.sigma_p[jj])
        SA.append(edge_sigma(tg[rows], t_s, tr.sigma_p, a, b))
        SF.append(sf[rows] * fs)
        W.append(np.full(len(rows), iw))
    if not E:
        z3 = np.zeros((0, 3))
        return z3, z3, z3, z3, np.zeros(0, int)
    return np.vstack(E), np.vstack(S), np.vstack(SA), np.vstack(SF), np.concatenate(W)


def inflate(tr: Any, gaps: list[tuple[float, float]], k: float) -> Any:
    """``tr`` with the position and velocity sigma growth in ``gaps`` scaled by ``k``."""
    t = np.asarray(tr.t_s, float)
    out = {}
    for name in ("sigma_p", "sigma_v"):
        sig = getattr(tr, name)
        if sig is None:
            continue
        new = np.array(sig, float, copy=True)
        for a, b in gaps:
            w = (t > a + 1e-6) & (t < b - 1e-6)
            if not w.any():
                continue
            sa = edge_sigma(t[w], t, sig, a, b)
            grow = np.maximum(sig[w] ** 2 - sa**2, 0.0)
            new[w] = np.sqrt(np.minimum(sa**2, sig[w] ** 2) + k * k * grow)
        out[name] = new
    return dataclasses.replace(tr, **out)


def check_gap_sigmas(
    sol: Solution,
    streams: FlightStreams,
    rig: Rig,
    m: Method,
    options: Any,
    resolve: Callable[[Rig, Method, Any, FlightStreams], Solution],
) -> Solution:
    """Check the sigmas of ``sol`` in its aiding gaps by simulated outages; scale them if they are too small.

    Args:
        sol: the method's solution (after the time-offset check).
        streams: the flight's typed streams.
        rig: the rig ``sol`` was solved with.
        m: the method.
        options: the method's options (None: defaults).
        resolve: ``resolve(rig, method, options, streams) -> Solution`` (the dispatcher).

    Returns:
        ``sol`` itself when the flight has no aiding gap, the check is off, or it cannot run;
        else ``sol`` with ``diagnostics["gap_check"]`` and, when the test fires, the scaled sigmas
        (module docstring).
    """
    if not enabled(options) or streams.gnss is None or len(streams.gnss.stamp_ns) < 10:
        return sol
    tr = sol.trajectory
    if tr.sigma_p is None:
        return sol
    t_aid = aiding_times(streams, rig)
    gaps, thr = aiding_gaps(t_aid)
    t_lo, t_hi = float(tr.t_s[0]), float(tr.t_s[-1])
    gaps = [(a, b) for a, b in gaps if b > t_lo and a < t_hi]
    if not gaps:
        return sol
    t0 = time.perf_counter()
    from fgnav.ppk.measurements import first_imu_time

    length = median = float(np.median([b - a for a, b in gaps]))
    span = _span(options)
    t_first = first_imu_time(streams)
    end = t_hi if span is None else min(t_hi, t_first + span)
    windows = place_windows(t_aid, thr, length, end)
    while len(windows) < MIN_WINDOWS and length > max(3 * MIN_GAP_S, median / MAX_SHORTER):
        # long gaps: shorter outages where they fit, down to a quarter of the gaps' median length
        length = max(length / 2, 3 * MIN_GAP_S, median / MAX_SHORTER)
        windows = place_windows(t_aid, thr, length, end)
    if len(windows) < MIN_WINDOWS:
        note = f"gap check: not run (room for {len(windows)} simulated outages of {length:.0f} s, {MIN_WINDOWS} needed)"
        return _noted(sol, note, None)
    factors = sol.diagnostics.get("noise_scale")
    cut = streams
    if span is not None:  # the solve of the check ends after its last window's aided margin
        cut = head(streams, min(span, windows[-1][1] - t_first + 2 * length + 30.0))
    try:
        test, mask = withheld(cut, rig, windows)
        chk = resolve(rig, m, _check_options(m, options, factors), test)
        e, s, sa, sf, iw = _score(chk.trajectory, cut, rig, mask, windows, factors)
    except (FgnavError, RuntimeError, ArithmeticError, LookupError, ValueError, np.linalg.LinAlgError) as err:
        # a check that cannot run never costs the user the solution it checks
        msg = str(err).strip().splitlines()
        return _noted(
            sol,
            f"gap check: not run (the solve with simulated outages failed: {msg[0] if msg else type(err).__name__})",
            None,
        )
    # only where the gap's growth is most of the variance: elsewhere (a fix's own sigma or the
    # edges' dominate, a float fix) the error says nothing about the growth. The selection is on
    # sigmas alone, not on the errors, so it does not bias the test.
    use = np.maximum(s**2 - sa**2, 0.0) > sa**2 + sf**2
    per_window = np.zeros((len(windows), 3), bool)  # (window, axis) pairs with a scored row
    np.logical_or.at(per_window, iw, use)
    n_win = int(per_window.any(axis=1).sum())
    if n_win < MIN_WINDOWS:
        note = (
            f"gap check: not run ({n_win} of {len(windows)} simulated outages of {length:.0f} s where the sigma "
            f"growth exceeds the fixes' own sigmas; {MIN_WINDOWS} needed)"
        )
        return _noted(sol, note, None)
    from scipy.stats import chi2

    dof = int(per_window.sum())
    threshold = float(chi2.ppf(CONFIDENCE, dof) / dof)
    m1, k, mk = fit_scale(e[use], s[use], sa[use], sf[use])
    applied = m1 > threshold and k > 1.0
    res = GapCheck(
        gaps=tuple(gaps),
        windows=tuple(windows),
        n_fixes=int(use.any(axis=1).sum()),
        rms_before=math.sqrt(m1),
        rms_after=math.sqrt(mk) if applied else math.sqrt(m1),
        threshold=threshold,
        scale=k if applied else 1.0,
        applied=applied,
        seconds=time.perf_counter() - t0,
        error_h_mean=float(np.hypot(e[:, 0], e[:, 1]).mean()),
        error_h_max=float(np.hypot(e[:, 0], e[:, 1]).max()),
        n_scaled=sum(1 for a, b in gaps if b - a <= MAX_SHORTER * length) if applied else 0,
    )
    if applied:
        # a scale found on outages of `length` is not carried to gaps many times longer
        tr = inflate(tr, [(a, b) for a, b in gaps if b - a <= MAX_SHORTER * length], k)
        logger.warning("%s: %s", m.value, res.text())
        if k >= MAX_SCALE:
            logger.warning(
                "%s: gap check: the sigmas in the gaps would need more than x%g: the IMU model of the rig is broken "
                "(noise densities, intrinsics)",
                m.value,
                MAX_SCALE,
            )
    else:
        logger.info("%s: %s", m.value, res.text())
    sol = dataclasses.replace(sol, trajectory=tr)
    return _noted(sol, res.text(), res)


def _noted(sol: Solution, note: str, res: GapCheck | None) -> Solution:
    tr = sol.trajectory
    meta = dict(tr.meta)
    meta["notes"] = "; ".join(x for x in (str(meta.get("notes", "")), note) if x)
    if res is not None and res.applied:
        meta["gap_sigma_scale"] = f"{res.scale:.3f}"
    diag = {**sol.diagnostics, "gap_check": res.as_dict() if res is not None else {"text": note, "applied": False}}
    tm = dict(sol.timings_s)
    if res is not None:
        tm["gap_check"] = res.seconds
        tm["total"] = float(tm.get("total", 0.0)) + res.seconds
    return Solution(trajectory=dataclasses.replace(tr, meta=meta), method=sol.method, timings_s=tm, diagnostics=diag)


__all__ = ["GapCheck", "check_gap_sigmas"]
