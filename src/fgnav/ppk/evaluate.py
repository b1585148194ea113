# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Accuracy statistics of a trajectory against a reference (truth), in the layout of Table 4.

The reference is interpolated to the trajectory's epochs (linear for position and velocity;
attitude by the nearest reference epoch, adequate at the truth's IMU rate). Errors are
``estimate - reference`` in ENU; statistics are evo's names (``max, mean, median, rmse, std,
min``) of the absolute error per axis. Epochs outside the reference's time span are left out.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from fgnav._typing import FloatArray
from fgnav.errors import FgnavError
from fgnav.frames import geodetic2enu, wrap_angle
from fgnav.io.trajectory import Trajectory

COLUMNS = ("E", "N", "U", "VE", "VN", "VU")
STATS = ("max", "mean", "median", "rmse", "std", "min")

PAPER_TABLE4 = pd.DataFrame(
    [
        [4.2951, 4.3285, 4.0561, 0.4837, 0.5117, 0.7012],
        [2.1606, 2.1854, 2.2010, 0.2390, 0.2485, 0.2816],
        [1.5692, 1.7398, 1.8945, 0.3217, 0.3336, 0.3019],
        [0.6948, 0.7353, 0.7867, 0.1128, 0.1095, 0.1016],
    ],
    index=pd.MultiIndex.from_tuples(
        [("paper EKF", "max"), ("paper EKF", "mean"), ("paper FGO", "max"), ("paper FGO", "mean")],
        names=["algorithm", "statistic"],
    ),
    columns=list(COLUMNS),
)
"""Table 4 of the reference paper: E/N/U position [m] and velocity [m/s] error statistics."""


@dataclass(frozen=True)
class Errors:
    """Per-epoch errors of a trajectory against the reference.

    Attributes:
        t_s: (N,) epochs used [s].
        pos: (N, 3) ENU position error [m].
        vel: (N, 3) ENU velocity error [m/s].
        att: (N, 3) roll, pitch, yaw error [rad] (wrapped).
        sigma_p: (N, 3) reported position 1-sigma, or None.
        sigma_v: (N, 3) reported velocity 1-sigma, or None.
    """

    t_s: FloatArray
    pos: FloatArray
    vel: FloatArray
    att: FloatArray
    sigma_p: FloatArray | None
    sigma_v: FloatArray | None


def _truth_enu(truth: Trajectory, origin: tuple[float, float, float]) -> FloatArray:
    if tuple(np.round(truth.origin, 9)) == tuple(np.round(origin, 9)):
        return truth.enu_p
    geo = truth.geodetic()
    return geodetic2enu(geo[:, 0], geo[:, 1], geo[:, 2], origin)


def compute_errors(traj: Trajectory, truth: Trajectory) -> Errors:
    """Errors of ``traj`` at its epochs inside the truth's span (truth re-expressed at traj's origin).

    Raises:
        FgnavError: if the two do not overlap in time.
    """
    t = traj.t_s
    inside = (t >= truth.t_s[0]) & (t <= truth.t_s[-1])
    if not inside.any():
        raise FgnavError(
            f"trajectory ({t[0]:.3f}-{t[-1]:.3f} s) and truth ({truth.t_s[0]:.3f}-"
            f"{truth.t_s[-1]:.3f} s) do not overlap in time"
        )
    ti = t[inside]
    ref_p = _truth_enu(truth, traj.origin)
    p = np.column_stack([np.interp(ti, truth.t_s, ref_p[:, i]) for i in range(3)])
    v = np.column_stack([np.interp(ti, truth.t_s, truth.enu_v[:, i]) for i in range(3)])
    j = np.clip(np.searchsorted(truth.t_s, ti), 0, len(truth.t_s) - 1)
    att = wrap_angle(traj.rpy[inside] - truth.rpy[j])
    return Errors(
        t_s=ti,
        pos=traj.enu_p[inside] - p,
        vel=traj.enu_v[inside] - v,
        att=np.asarray(att),
        sigma_p=None if traj.sigma_p is None else traj.sigma_p[inside],
        sigma_v=None if traj.sigma_v is None else traj.sigma_v[inside],
    )


def error_statistics(traj: Trajectory, truth: Trajectory, *, mask: np.ndarray | None = None) -> pd.DataFrame:
    """Absolute-error statistics per axis: rows ``STATS``, columns E, N, U [m], VE, VN, VU [m/s].

    Args:
        traj: the estimate.
        truth: the reference.
        mask: optional selection of the epochs returned by :func:`compute_errors`.
    """
    e = compute_errors(traj, truth)
    a = np.abs(np.column_stack([e.pos, e.vel]))
    if mask is not None:
        a = a[mask]
    rows = {
        "max": a.max(0),
        "mean": a.mean(0),
        "median": np.median(a, 0),
        "rmse": np.sqrt((a * a).mean(0)),
        "std": a.std(0),
        "min": a.min(0),
    }
    return pd.DataFrame(rows, index=list(COLUMNS)).T.loc[list(STATS)]


def sigma_consistency(traj: Trajectory, truth: Trajectory, k: float = 2.0) -> dict[str, float]:
    """Fraction of epochs with ``|error| < k sigma`` per position and velocity axis (NaN: no sigma)."""
    return shares_inside(compute_errors(traj, truth), k)


def shares_inside(e: Errors, k: float = 2.0) -> dict[str, float]:
    """:func:`sigma_consistency` of errors already computed (:func:`compute_errors`)."""
    out = {}
    for name, err, sig in (
        ("E", e.pos[:, 0], None if e.sigma_p is None else e.sigma_p[:, 0]),
        ("N", e.pos[:, 1], None if e.sigma_p is None else e.sigma_p[:, 1]),
        ("U", e.pos[:, 2], None if e.sigma_p is None else e.sigma_p[:, 2]),
        ("VE", e.vel[:, 0], None if e.sigma_v is None else e.sigma_v[:, 0]),
        ("VN", e.vel[:, 1], None if e.sigma_v is None else e.sigma_v[:, 1]),
        ("VU", e.vel[:, 2], None if e.sigma_v is None else e.sigma_v[:, 2]),
    ):
        out[name] = math.nan if sig is None else float(np.mean(np.abs(err) < k * sig))
    return out


CONSISTENCY_BAND = (0.90, 0.99)
"""The share of errors inside 2 sigma that an honest sigma gives (95 % for Gaussian errors)."""


def effective_sample_size(z: FloatArray) -> float:
    """How many independent samples a sequence of normalized errors ``error / sigma`` is worth.

    An estimator's errors are correlated in time (an outage's drift is one error seen at every
    epoch), so the share of ``n`` epochs inside 2 sigma carries the information of far fewer than
    ``n`` draws. The integrated autocorrelation time ``tau = 1 + 2 sum_k rho_k`` is estimated by
    Geyer's initial monotone sequence (the sums of adjacent lag pairs, kept while positive and
    non-increasing) and ``n / tau`` returned, within ``[1, n]``.

    The autocorrelation is taken about zero, the mean the errors have if the sigmas are honest, not
    about the sample mean: a window whose error sits at 1.5 sigma throughout is one sample, while
    its scatter about its own mean would look white.

    Args:
        z: (n,) normalized errors in time order (non-finite values are dropped).

    Returns:
        The effective number of independent samples (0 for an empty sequence).
    """
    x = np.asarray(z, float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n < 3:
        return float(n)
    c0 = float(x @ x) / n
    if c0 <= 0.0:
        return float(n)
    m = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(x, m)
    acov = np.fft.irfft(f * np.conj(f), m)[:n] / n
    rho = acov / c0
    pairs = rho[: n - 1 : 2] + rho[1:n:2]  # rho_2m + rho_2m+1
    stop = np.flatnonzero(pairs <= 0.0)
    pairs = np.minimum.accumulate(pairs[: stop[0]] if len(stop) else pairs)
    tau = -1.0 + 2.0 * float(pairs.sum())
    return float(min(max(n / max(tau, 1e-12), 1.0), n))


def share_interval(share: float, n_eff: float, level: float = 0.95) -> tuple[float, float]:
    """Clopper-Pearson interval of a share observed on ``n_eff`` independent samples.

    ``n_eff`` need not be an integer (the effective sample size of correlated epochs); the beta
    quantiles of the exact binomial interval are evaluated at ``share * n_eff`` successes.

    Returns:
        ``(low, high)`` bounds of the true share at the given confidence ``level``; ``(0, 1)``
        without samples.
    """
    from scipy.stats import beta

    if not n_eff > 0 or not math.isfinite(share):
        return 0.0, 1.0
    a = 1.0 - level
    x = min(max(share, 0.0), 1.0) * n_eff
    lo = 0.0 if x <= 0.0 else float(beta.ppf(a / 2, x, n_eff - x + 1))
    hi = 1.0 if x >= n_eff else float(beta.ppf(1 - a / 2, x + 1, n_eff - x))
    return lo, hi


def consistency_verdict(
    shares: tuple[float, ...] | list[float],
    n_eff: tuple[float, ...] | list[float],
    band: tuple[float, float] = CONSISTENCY_BAND,
    level: float = 0.95,
) -> str:
    """Whether per-axis shares inside 2 sigma show honest sigmas, given how many samples they hold.

    Returns:
        ``"meets"`` (every share inside ``band``), ``"sigma too small"`` / ``"sigma too large"``
        (some axis' :func:`share_interval` lies wholly below / above the band; too small wins),
        or ``"undecided"`` (a share outside the band, but its interval reaches the band: the
        sample cannot tell; more seeds or a longer record can).
    """
    lo_b, hi_b = band
    small = large = undecided = False
    for s, n in zip(shares, n_eff, strict=True):
        if lo_b <= s <= hi_b:
            continue
        lo, hi = share_interval(s, n, level)
        if hi < lo_b:
            small = True
        elif lo > hi_b:
            large = True
        else:
            undecided = True
    if small:
        return "sigma too small"
    if large:
        return "sigma too large"
    return "undecided" if undecided else "meets"


@dataclass(frozen=True)
class AxisConsistency:
    """The share of one axis' errors inside ``k`` sigma and what it can show.

    Attributes:
        share: fraction of epochs with ``|error| < k sigma``.
        n_eff: independent samples the epochs are worth (:func:`effective_sample_size`).
        low, high: 95 % interval of the share (:func:`share_interval`).
        error_sigma_rms: RMS of ``error / sigma`` (1 for honest Gaussian sigmas).
    """

    share: float
    n_eff: float
    low: float
    high: float
    error_sigma_rms: float


def consistency_detail(e: Errors, k: float = 2.0) -> dict[str, AxisConsistency]:
    """Per position axis E, N, U: the share inside ``k`` sigma with its effective sample size.

    ``e``: the errors :func:`compute_errors` gave.

    Raises:
        FgnavError: if the trajectory had no position sigma.
    """
    if e.sigma_p is None:
        raise FgnavError("the trajectory has no position sigma (sigma_e, sigma_n, sigma_u columns)")
    out = {}
    for i, name in enumerate(("E", "N", "U")):
        z = e.pos[:, i] / e.sigma_p[:, i]
        z = z[np.isfinite(z)]
        share = float(np.mean(np.abs(z) < k)) if len(z) else math.nan
        n = effective_sample_size(z)
        lo, hi = share_interval(share, n)
        out[name] = AxisConsistency(share, n, lo, hi, float(np.sqrt(np.mean(z * z))) if len(z) else math.nan)
    return out


def consistency_summary(detail: Mapping[str, AxisConsistency]) -> dict[str, Any]:
    """:func:`consistency_detail` and its :func:`consistency_verdict` as plain data.

    ``{"axes": {"E": {share, n_eff, low, high, error_sigma_rms}, ...}, "verdict": ...}``, as
    ``fgnav stats --json`` and the report's ``qc.json`` carry it.
    """
    return {
        "axes": {k: dataclasses.asdict(a) for k, a in detail.items()},
        "verdict": consistency_verdict([a.share for a in detail.values()], [a.n_eff for a in detail.values()]),
    }


def table4(results: dict[str, Trajectory], truth: Trajectory, *, with_paper: bool = True) -> pd.DataFrame:
    """Table 4 layout: for each algorithm the MAX and MEAN rows; the paper's rows appended."""
    parts = []
    for name, traj in results.items():
        st = error_statistics(traj, truth).loc[["max", "mean"]]
        st.index = pd.MultiIndex.from_tuples([(name, s) for s in st.index], names=["algorithm", "statistic"])
        parts.append(st)
    if with_paper:
        parts.append(PAPER_TABLE4)
    return pd.concat(parts)


def format_table(df: pd.DataFrame, *, fmt: str = "text") -> str:
    """Render a statistics table as aligned text, Markdown or CSV."""
    if fmt == "csv":
        return df.to_csv(float_format="%.4f")
    flat = df.copy()
    if isinstance(flat.index, pd.MultiIndex):
        flat.index = [" ".join(map(str, ix)) for ix in flat.index]
    header = ["", "E [m]", "N [m]", "U [m]", "VE [m/s]", "VN [m/s]", "VU [m/s]"][: len(flat.columns) + 1]
    rows = [[str(ix)] + [f"{v:.4f}" for v in r] for ix, r in zip(flat.index, flat.to_numpy(), strict=True)]
    if fmt == "markdown":
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines) + "\n"
    widths = [max(len(x) for x in col) for col in zip(header, *rows, strict=True)]

    def line(r: list[str]) -> str:
        return "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))

    return "\n".join([line(header)] + [line(r) for r in rows]) + "\n"
