# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Fusion of the forward and backward sliding-window passes (``combined``), QC statistics.

Two rules (:class:`Weighting`):

- ``two-filter`` (default): the two-filter smoother (Fraser and Potter 1969; how Inertial
  Explorer combines its forward and reverse solutions). Each pass records, per keyframe, its
  *causal* estimate with the covariance over ``[dtheta, dp, dv, d bias]`` (the navigation tangent
  of :class:`fgnav.core.state.NavStates` plus the IMU bias): the forward pass its filtered
  estimate (every factor up to and including the keyframe's aiding), the backward pass its
  predicted estimate (every factor after the keyframe, its own aiding excluded). The two rest on
  disjoint factors, so their errors are independent and the information-weighted combination on
  the manifold,

  ``x = x_f [+] (P_f^-1 + P_b^-1)^-1 P_b^-1 (x_b [-] x_f)``, ``P = (P_f^-1 + P_b^-1)^-1``,

  is the full smoother's estimate in the linear case, with an honest covariance. Flight-wide
  states (station calibration leftovers, time offsets) are in both passes' models with the same
  prior, and the fixes before and after a keyframe share the GNSS Gauss-Markov error of its
  epoch: each causal estimate is recorded jointly with those states and that keyframe's ``G``
  state (:class:`SharedStates`; :class:`fgnav.ppk.window` records them) and the combination is
  over that augmented state, their prior counted once. Only two shared pieces of
  prior knowledge are counted twice: the bias prior at each pass's first end and the
  alignment's roll/pitch levelling there (both weak next to the data of a flight).
- ``outage`` (the paper's section 3.1 rule): the fixed-lag estimates, weighted by how long each
  pass has been *unaided* (no position-fixing measurement: GNSS, laser or radar). Inside an
  unaided gap ``(a, b)`` the forward pass has been without aiding for ``tau_f = t - a`` and the
  backward one for ``tau_b = b - t``; an estimate whose window already reached the far end of the
  gap counts from the nearer end (:func:`outage_clocks`). Each gets the quality
  ``q(tau) = 1 / (1 + (tau / decay_time_s) ** decay_power)`` and ``w_f = q_f / (q_f + q_b)``.
  The fixed-lag estimates share data, so the fused covariance is that of the linear combination
  with a modelled correlation (:func:`correlation`); a heuristic, kept because it is the paper's.

Separation check (both rules): the forward and backward estimates that are fused are compared
with the covariance of their difference (``P_f + P_b`` for the independent causal estimates); a
keyframe whose position, attitude or whole-state separation exceeds ``separation_sigma`` (the
chi-square quantile of that many sigmas, 3 or 15 dof) is inconsistent. At least
``separation_min_nodes`` consecutive inconsistent keyframes form a span that is logged as a
warning and listed in the diagnostics; there the fused output takes the pass that agrees
better with the GNSS around the span (normalized residuals of its fixed-lag estimate; without
GNSS, the one with the smaller position covariance; never a pass whose window failed its own
consistency check; the GNSS decides only when one pass's fit is clearly worse, by
``NIS_DECISIVE``) with that pass's own covariance, and the QC columns ``sep_flag`` and
``fused_from`` mark those epochs. Where nothing decides, the pass with the smaller covariance is
taken with its covariance multiplied by the factor that brings the separation inside
``separation_sigma`` (:func:`_excess`), since either pass may be the one that understates its
error; in a span without any position aiding the fused estimate is kept with that factor instead.
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.special import erf
from scipy.stats import chi2

from fgnav._typing import Array3, FloatArray
from fgnav.core.masks import true_runs
from fgnav.core.state import NavStates
from fgnav.frames import log_so3, matrix2rpy
from fgnav.io.trajectory import Trajectory
from fgnav.ppk.marginalize import pinv_psd

if TYPE_CHECKING:
    from fgnav.ppk.gnss_error import GnssErrorQC

logger = logging.getLogger(__name__)

STATE_DIM = 15
"""Dimension of a pass's estimate tangent: ``[dtheta (body), dp (ENU), dv (ENU), d accel bias, d gyro bias]``."""


class Weighting(enum.Enum):
    """Forward/backward fusion rule."""

    TWO_FILTER = "two-filter"
    OUTAGE = "outage"


@dataclass(frozen=True)
class FusionOptions:
    """Options of the forward/backward fusion.

    Attributes:
        weighting: the rule (module docstring).
        decay_time_s: ``outage`` rule: time unaided at which a pass's quality has halved [s].
        decay_power: ``outage`` rule: exponent of the decay law.
        max_gap_s: aiding gaps up to this long count as aided [s].
        correlation_scale: ``outage`` rule: multiplier of the modelled forward/backward error
            correlation in the fused covariance (0: independent).
        separation_sigma: separation check threshold, in sigmas (chi-square quantile, 3 dof).
        separation_min_nodes: consecutive keyframes beyond the threshold that make a span (a
            single 3-sigma exceedance among thousands of keyframes is expected, not a failure).
    """

    weighting: Weighting = Weighting.TWO_FILTER
    decay_time_s: float = 10.0
    decay_power: float = 3.0
    max_gap_s: float = 2.5
    correlation_scale: float = 1.0
    separation_sigma: float = 3.0
    separation_min_nodes: int = 3


@dataclass(frozen=True)
class SharedStates:
    """A pass's causal estimate of the shared states jointly with the navigation state.

    The flight-wide states (station calibration leftovers, time offsets:
    :mod:`fgnav.ppk.problem.extra`) are in every keyframe's model, and both passes start from the
    same prior on them (the rig's sigmas). Where the flight leaves one close to its prior, both
    passes' navigation errors carry the same leftover: fused as navigation marginals they look
    independent and the fused covariance is too small; fused jointly (the two-filter smoother on
    the state augmented with the flight-wide states, their prior counted once) they are the full
    smoother's estimate in the linear case. With a Gauss-Markov GNSS error process the last three
    shared components are the ``G`` state of the keyframe's GNSS epoch (a different variable per
    keyframe, the same stationary prior; the prior itself where the keyframe has no GNSS epoch).

    Attributes:
        value: (K, m) estimates, in the variables' units.
        info: (K, 15 + m, 15 + m) joint information over ``[dtheta, dp (ENU), dv, d bias, shared]``
            (zero where the pass had no information).
        recorded: (K,) where the pass's density held the shared states (and so their prior, once).
        prior_info: (m, m) information of the prior each pass starts from.
    """

    value: FloatArray
    info: FloatArray
    recorded: np.ndarray
    prior_info: FloatArray


@dataclass(frozen=True)
class PassEstimate:
    """Per-keyframe estimates of one kind (fixed-lag, filtered or predicted).

    Attributes:
        states: the K navigation states.
        bias: (K, 6) accelerometer [m/s^2] and gyro [rad/s] bias.
        cov: (K, 15, 15) covariance over ``[dtheta (body), dp (ENU), dv (ENU), d bias]``
            (:data:`STATE_DIM`); NaN where not computed, an infinite diagonal where the pass has
            no information yet (the backward prediction at the last keyframe).
        info: (K, 15, 15) the information matrices, where the pass computed them directly (the
            causal estimates; a covariance with both huge and tiny eigenvalues cannot be inverted
            back accurately), or None.
        shared: the joint estimate with the flight-wide states (causal estimates of a problem that
            has them), or None.
    """

    states: NavStates
    bias: FloatArray
    cov: FloatArray
    info: FloatArray | None = None
    shared: SharedStates | None = None

    def __reduce__(self) -> tuple[Any, ...]:
        # a covariance that is one value broadcast (the fixed-lag one when not computed: NaN) is
        # sent between processes as that value, not as K x 15 x 15 copies of it
        c = self.cov
        if isinstance(c, np.ndarray) and c.size and not any(c.strides):
            return (_with_broadcast_cov, (self.states, self.bias, c.shape, float(c.flat[0]), self.info, self.shared))
        return (PassEstimate, (self.states, self.bias, self.cov, self.info, self.shared))

    @classmethod
    def empty(cls, n: int) -> PassEstimate:
        """K estimates, every entry NaN."""
        nan = np.full((n, 3), np.nan)
        return cls(
            NavStates(np.full((n, 3, 3), np.nan), nan, nan.copy()),
            np.full((n, 6), np.nan),
            np.full((n, STATE_DIM, STATE_DIM), np.nan),
        )


def _with_broadcast_cov(
    states: NavStates,
    bias: FloatArray,
    shape: tuple[int, ...],
    value: float,
    info: FloatArray | None,
    shared: SharedStates | None = None,
) -> PassEstimate:
    return PassEstimate(states, bias, np.broadcast_to(np.float64(value), shape), info, shared)


@dataclass(frozen=True)
class PassResult:
    """One sliding-window pass at its keyframes.

    Attributes:
        t_s: (K,) keyframe epochs [s].
        lagged: the fixed-lag estimates (the window's when each keyframe left it); their
            covariance only when the pass was asked for it (NaN otherwise).
        filtered: the causal estimates including each keyframe's own aiding.
        predicted: the causal estimates without the keyframe's own aiding.
        aiding_used: (K,) aiding factors used at each keyframe.
        aiding_rejected: (K,) removed (stations) or down-weighted (GNSS) by the second stage.
        backward: direction of the pass.
        seen_t_s: (K,) time of the newest (forward) or oldest (backward) keyframe in the window
            when each fixed-lag estimate was taken [s].
        consistent: (K,) False where the window that estimated the keyframe failed its GNSS
            consistency check even after re-initialization.
        gnss_nis: (K,) mean squared normalized GNSS position residual of the fixed-lag estimate
            at each keyframe (NaN without GNSS).
        origin: ENU origin.
        gnss_t_s: (M,) GNSS epochs of the flight [s].
        aiding_t_s: (L,) epochs of every position aiding (GNSS and stations) [s].
        timings: wall time per stage [s].
        gnss_error: (K, 3) fixed-lag GNSS Gauss-Markov error state of each keyframe's own GNSS
            epoch [m] (NaN without one), or None when the rig has no correlated GNSS error.
        gnss_error_sigma: (3,) its stationary 1-sigma [m], or None.
        diagnostics: counts.
        notes: provenance notes.
    """

    t_s: FloatArray
    lagged: PassEstimate
    filtered: PassEstimate
    predicted: PassEstimate
    aiding_used: np.ndarray
    aiding_rejected: np.ndarray
    backward: bool
    seen_t_s: FloatArray
    consistent: np.ndarray
    gnss_nis: FloatArray
    origin: tuple[float, float, float]
    gnss_t_s: FloatArray
    aiding_t_s: FloatArray
    timings: Mapping[str, float] = field(default_factory=dict)
    gnss_error: FloatArray | None = None
    gnss_error_sigma: FloatArray | None = None
    diagnostics: Mapping[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def causal(self) -> PassEstimate:
        """The estimate the two-filter fusion uses: forward filtered, backward predicted."""
        return self.predicted if self.backward else self.filtered


def _sig(C: FloatArray) -> Array3:
    with np.errstate(invalid="ignore"):
        out: Array3 = np.sqrt(np.maximum(np.einsum("nii->ni", C), 0.0))
    return out


def _trajectory(
    t: FloatArray,
    x: NavStates,
    cov: FloatArray,
    origin: tuple[float, float, float],
    extra: Mapping[str, FloatArray],
    meta: Mapping[str, Any],
) -> Trajectory:
    have = np.isfinite(cov[:, :9, :9]).all(axis=(1, 2)).any()
    return Trajectory(
        t_s=t,
        enu_p=x.enu_p,
        enu_v=x.enu_v,
        rpy=matrix2rpy(x.enu_R_body),
        origin=origin,
        sigma_p=_sig(cov[:, 3:6, 3:6]) if have else None,
        sigma_v=_sig(cov[:, 6:9, 6:9]) if have else None,
        sigma_att=_sig(cov[:, :3, :3]) if have else None,
        extra=extra,
        meta=meta,
    )


def pass_trajectory(r: PassResult, *, method: str, options: str = "") -> Trajectory:
    """A pass's fixed-lag trajectory, with its causal (filtered) estimate in ``filt_*`` extra columns."""
    extra = {k: r.lagged.bias[:, i] for i, k in enumerate(("bax", "bay", "baz", "bgx", "bgy", "bgz"))}
    f = r.filtered
    f_rpy = matrix2rpy(f.states.enu_R_body)
    fsig = _sig(f.cov[:, :9, :9])
    for i, c in enumerate("enu"):
        extra[f"filt_{c}"] = f.states.enu_p[:, i]
        extra[f"filt_v{c}"] = f.states.enu_v[:, i]
        extra[f"filt_std_{c}"] = fsig[:, 3 + i]
        extra[f"filt_std_v{c}"] = fsig[:, 6 + i]
    for i, c in enumerate(("roll", "pitch", "yaw")):
        extra[f"filt_{c}"] = np.degrees(f_rpy[:, i])
    extra["aiding_used"] = r.aiding_used.astype(float)
    extra["aiding_rejected"] = r.aiding_rejected.astype(float)
    extra["window_consistent"] = r.consistent.astype(float)
    meta = {"method": method, "options": options, "notes": "; ".join(r.notes)}
    return _trajectory(r.t_s, r.lagged.states, r.lagged.cov, r.origin, extra, meta)


def outage_clocks(
    t_s: FloatArray,
    gnss_t_s: FloatArray,
    max_gap_s: float,
    *,
    seen_forward_s: FloatArray | None = None,
    seen_backward_s: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Time each direction has been without aiding at each epoch.

    Args:
        t_s: (K,) epochs [s].
        gnss_t_s: (M,) sorted epochs of the aiding (GNSS alone, or every position aiding) [s].
        max_gap_s: gaps up to this long count as aided (both clocks 0) [s].
        seen_forward_s: (K,) latest data time the forward estimate of each epoch had seen (a
            fixed-lag estimate sees its window); None: the epoch itself (a filter).
        seen_backward_s: (K,) earliest data time of the backward estimate; None: the epoch.

    Returns:
        ``(tau_forward, tau_backward)`` (K,) [s]. Inside a gap ``(a, b)`` the forward clock is
        ``t - a`` and the backward one ``b - t``; an estimate that has already seen the other end
        of the gap (``seen_forward >= b``, ``seen_backward <= a``) is an interpolation between
        both ends and gets ``min(t - a, b - t)``. ``inf`` before the first (forward) or after the
        last (backward) GNSS epoch unless bridged; both ``inf`` without GNSS.
    """
    t = np.asarray(t_s, float)
    g = np.asarray(gnss_t_s, float)
    if not len(g):
        return np.full(len(t), np.inf), np.full(len(t), np.inf)
    seen_f = t if seen_forward_s is None else np.asarray(seen_forward_s, float)
    seen_b = t if seen_backward_s is None else np.asarray(seen_backward_s, float)
    j = np.searchsorted(g, t, side="right")
    a = np.where(j > 0, g[np.maximum(j - 1, 0)], -np.inf)
    b = np.where(j < len(g), g[np.minimum(j, len(g) - 1)], np.inf)
    in_gap = (b - a > max_gap_s) & ~np.isclose(a, t, atol=1e-6)
    with np.errstate(invalid="ignore"):
        bridged = np.minimum(t - a, b - t)
        tau_f = np.where(seen_f >= b, bridged, t - a)
        tau_b = np.where(seen_b <= a, bridged, b - t)
    return np.where(in_gap, tau_f, 0.0), np.where(in_gap, tau_b, 0.0)


def quality(tau_s: FloatArray, opts: FusionOptions) -> FloatArray:
    """Decay law ``q(tau) = 1 / (1 + (tau / T) ** p)`` (0 for infinite tau)."""
    tau = np.asarray(tau_s, float)
    with np.errstate(over="ignore", invalid="ignore"):
        q = 1.0 / (1.0 + (tau / opts.decay_time_s) ** opts.decay_power)
    return np.where(np.isfinite(tau), q, 0.0)


def outage_weights(
    t_s: FloatArray,
    gnss_t_s: FloatArray,
    opts: FusionOptions,
    *,
    seen_forward_s: FloatArray | None = None,
    seen_backward_s: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Forward weight, and the two direction qualities, at each epoch.

    Args:
        t_s: (K,) epochs [s].
        gnss_t_s: (M,) GNSS epochs [s].
        opts: fusion options (decay law).
        seen_forward_s: see :func:`outage_clocks`.
        seen_backward_s: see :func:`outage_clocks`.

    Returns:
        ``(w_forward, q_forward, q_backward)``, each (K,); ``w_backward = 1 - w_forward``
        (equal weights where both qualities vanish).
    """
    tau_f, tau_b = outage_clocks(
        t_s, gnss_t_s, opts.max_gap_s, seen_forward_s=seen_forward_s, seen_backward_s=seen_backward_s
    )
    q_f, q_b = quality(tau_f, opts), quality(tau_b, opts)
    tot = q_f + q_b
    w = np.where(tot > 0, q_f / np.where(tot > 0, tot, 1.0), 0.5)
    return w, q_f, q_b


def _sqrtm(C: FloatArray) -> FloatArray:
    """Symmetric square roots of (K, n, n) covariances."""
    lam, U = np.linalg.eigh(0.5 * (C + np.swapaxes(C, 1, 2)))
    out: FloatArray = np.einsum("nij,nj,nkj->nik", U, np.sqrt(np.maximum(lam, 0.0)), U)
    return out


def fuse_gaussian(
    x_f: FloatArray, C_f: FloatArray, x_b: FloatArray, C_b: FloatArray, w_f: FloatArray | None, rho: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Weighted combination of two correlated estimates.

    Args:
        x_f: (K, n) forward estimate (for attitude: zero, the tangent origin).
        C_f: (K, n, n) its covariance.
        x_b: (K, n) backward estimate (for attitude: the tangent difference).
        C_b: (K, n, n) its covariance.
        w_f: (K,) scalar forward weights, or None for information (covariance) weighting.
        rho: (K,) correlation coefficient of the two errors (module docstring).

    Returns:
        ``(x, C)``: the fused estimate (K, n) and covariance (K, n, n).
    """
    n = x_f.shape[1]
    eye = np.eye(n)
    if w_f is None:
        I_f, I_b = np.linalg.inv(C_f), np.linalg.inv(C_b)
        C_inf = np.linalg.inv(I_f + I_b)
        W_f = C_inf @ I_f
        W_b = C_inf @ I_b
    else:
        W_f = w_f[:, None, None] * eye
        W_b = (1.0 - w_f)[:, None, None] * eye
    x = np.einsum("nij,nj->ni", W_f, x_f) + np.einsum("nij,nj->ni", W_b, x_b)
    X = _sqrtm(C_f) @ _sqrtm(C_b)

    def WT(M: FloatArray) -> FloatArray:  # noqa: N802
        return np.swapaxes(M, 1, 2)

    cross = W_f @ X @ WT(W_b)
    C = W_f @ C_f @ WT(W_f) + W_b @ C_b @ WT(W_b) + rho[:, None, None] * (cross + WT(cross))
    return x, 0.5 * (C + WT(C))


def information(est: PassEstimate) -> FloatArray:
    """(K, 15, 15) information matrices of estimates; zero where a covariance is not finite (no information)."""
    if est.info is not None:
        return est.info
    C = np.asarray(est.cov, float)
    out = np.zeros_like(C)
    ok = np.isfinite(C).all(axis=(1, 2))
    if ok.any():
        out[ok] = _inv_psd(C[ok])
    return out


def _inv_psd(M: FloatArray) -> FloatArray:
    """Inverses of (K, n, n) symmetric positive semi-definite matrices (:func:`fgnav.ppk.marginalize.pinv_psd`)."""
    return pinv_psd(0.5 * (M + np.swapaxes(M, 1, 2)))


@dataclass(frozen=True)
class TwoFilter:
    """The two-filter combination of independent estimates (:func:`two_filter`).

    Attributes:
        estimate: the fused estimates (states, bias, covariance).
        delta: (K, 15) ``x_b [-] x_f`` in the tangent at the forward estimate.
        cov_delta: (K, 15, 15) its covariance ``P_f + P_b`` (NaN where either has no information).
        w_forward: (K,) forward share of the position information (mean diagonal of the weight).
    """

    estimate: PassEstimate
    delta: FloatArray
    cov_delta: FloatArray
    w_forward: FloatArray


def two_filter(f: PassEstimate, b: PassEstimate) -> TwoFilter:
    """Information-weighted combination of two independent estimates on the manifold.

    ``x = x_f [+] (I_f + I_b)^-1 I_b (x_b [-] x_f)``, ``P = (I_f + I_b)^-1`` in the tangent at the
    forward estimate, ``I = P^-1`` (zero where an estimate has no information: the other is taken).
    Where both carry their joint estimate with the flight-wide states (:class:`SharedStates`), the
    combination is over the augmented state with the shared prior's information subtracted once
    (both passes hold it), and the navigation part of the result is kept.

    Args:
        f: the forward (past) estimates.
        b: the backward (future) estimates, at the same keyframes.
    """
    good_f: NDArray[np.bool_] = np.all(np.isfinite(f.bias), axis=1) & np.all(np.isfinite(f.states.enu_p), axis=1)
    base_states, base_bias = f.states, f.bias
    if not good_f.all():  # no forward estimate at all: take the tangent at the backward one there
        R = np.where(good_f[:, None, None], f.states.enu_R_body, b.states.enu_R_body)
        base_states = NavStates(
            R,
            np.where(good_f[:, None], f.states.enu_p, b.states.enu_p),
            np.where(good_f[:, None], f.states.enu_v, b.states.enu_v),
        )
        base_bias = np.where(good_f[:, None], f.bias, b.bias)
    d_f = np.concatenate([f.states.minus(base_states), f.bias - base_bias], axis=1)
    d_b = np.concatenate([b.states.minus(base_states), b.bias - base_bias], axis=1)
    d_f, d_b = np.nan_to_num(d_f), np.nan_to_num(d_b)
    if _joint(f, b):
        x, C, W = _two_filter_shared(f, b, d_f, d_b)
    else:
        I_f, I_b = information(f), information(b)
        C = _inv_psd(I_f + I_b)
        x = np.einsum("nij,nj->ni", C, np.einsum("nij,nj->ni", I_f, d_f) + np.einsum("nij,nj->ni", I_b, d_b))
        W = C @ I_f
    est = PassEstimate(base_states.plus(x[:, :9]), base_bias + x[:, 9:], C)
    with np.errstate(invalid="ignore"):
        S = f.cov + b.cov
    return TwoFilter(est, d_b - d_f, S, np.einsum("nii->n", W[:, 3:6, 3:6]) / 3.0)


def _joint(f: PassEstimate, b: PassEstimate) -> bool:
    sf, sb = f.shared, b.shared
    return sf is not None and sb is not None and sf.value.shape[1] == sb.value.shape[1] > 0


def _two_filter_shared(
    f: PassEstimate, b: PassEstimate, d_f: FloatArray, d_b: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The fused navigation tangent (K, 15), its covariance and the forward weight, from the joint estimates."""
    sf, sb = f.shared, b.shared
    assert sf is not None and sb is not None
    I_f, I_b = np.nan_to_num(sf.info), np.nan_to_num(sb.info)
    e_f = np.concatenate([d_f, np.nan_to_num(sf.value)], axis=1)
    e_b = np.concatenate([d_b, np.nan_to_num(sb.value)], axis=1)
    info = I_f + I_b
    both = sf.recorded & sb.recorded
    # each pass holds the prior of the shared states once; the joint density holds it once (its mean is 0)
    info[both, STATE_DIM:, STATE_DIM:] -= sf.prior_info
    C = _inv_psd(info)
    x = np.einsum("nij,nj->ni", C, np.einsum("nij,nj->ni", I_f, e_f) + np.einsum("nij,nj->ni", I_b, e_b))
    return x[:, :STATE_DIM], C[:, :STATE_DIM, :STATE_DIM], (C @ I_f)[:, :STATE_DIM, :STATE_DIM]


def separation_nis(delta: FloatArray, cov: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Squared Mahalanobis norms of the position, the attitude and the whole separation (NaN without covariance).

    Args:
        delta: (K, n >= 6) separation ``[dtheta, dp, ...]``.
        cov: (K, n, n) its covariance.
    """
    out = []
    for sl in (slice(3, 6), slice(0, 3), slice(0, delta.shape[1])):
        d, S = delta[:, sl], cov[:, sl, sl]
        nis = np.full(len(d), np.nan)
        ok = np.isfinite(S).all(axis=(1, 2)) & np.isfinite(d).all(axis=1)
        if ok.any():
            nis[ok] = np.einsum("ni,nij,nj->n", d[ok], _inv_psd(S[ok]), d[ok])
        out.append(nis)
    return out[0], out[1], out[2]


def _beyond(nis: tuple[FloatArray, FloatArray, FloatArray], sigmas: float) -> np.ndarray:
    """Where any of the separations of :func:`separation_nis` exceeds ``sigmas``."""
    thr3, thr_all = separation_threshold(sigmas), separation_threshold(sigmas, STATE_DIM)
    with np.errstate(invalid="ignore"):
        return (nis[0] > thr3) | (nis[1] > thr3) | (nis[2] > thr_all)


def _excess(nis: tuple[FloatArray, FloatArray, FloatArray], sl: slice, sigmas: float) -> FloatArray:
    """Per keyframe of ``sl``, the covariance factor (at least 1) that brings the separations within ``sigmas``.

    The factor multiplies both passes' covariances; every NIS of :func:`separation_nis` scales as its
    inverse.
    """
    thr3, thr_all = separation_threshold(sigmas), separation_threshold(sigmas, STATE_DIM)
    r = np.column_stack([nis[0][sl] / thr3, nis[1][sl] / thr3, nis[2][sl] / thr_all])
    out: FloatArray = np.maximum(np.nan_to_num(r, nan=1.0).max(axis=1), 1.0)
    return out


def linear_range(r: PassResult, sigmas: float) -> np.ndarray:
    """(K,) whether a pass's causal estimate is within ``sigmas`` of its own fixed-lag estimate.

    The chi-square of the position, the attitude and the whole state, under the causal covariance.
    In the linear-Gaussian case the fixed-lag estimate is the causal one refined by more data, so
    their difference is inside the causal covariance; far outside it, the causal estimate has been
    linearized where it is not linear (a heading not yet observed at a pass's first end).
    """
    c = r.causal
    d = np.concatenate([r.lagged.states.minus(c.states), r.lagged.bias - c.bias], axis=1)
    return ~_beyond(separation_nis(d, c.cov), sigmas)


def separation_threshold(sigmas: float, dof: int = 3) -> float:
    """Chi-square quantile of ``dof`` degrees of freedom with the two-sided probability of ``sigmas``."""
    return float(chi2.ppf(float(erf(sigmas / math.sqrt(2.0))), dof))


def spans(flag: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` index pairs (inclusive) of the runs of True in ``flag``."""
    return [(a, b - 1) for a, b in true_runs(flag)]


def _finite_mean(x: FloatArray) -> float:
    """Mean of the finite values of ``x``; NaN (and no numpy warning) when there are none."""
    v = x[np.isfinite(x)]
    return float(v.mean()) if v.size else math.nan


NIS_DECISIVE = 1.25
"""The GNSS fit decides between the passes only when one's mean NIS near a span exceeds the
other's by this factor; closer, the fixes near the span fit both and the better-informed pass
(smaller causal position covariance) is taken: choosing on 0.85 against 0.85 took the backward
pass at its own first keyframes, the flight's end, 4.5 m off (clock-offset scenario of
``benchmarks/robustness.py``, seed 2044)."""


class Choice(NamedTuple):
    """Which pass to trust on a span (:func:`_choose`).

    Attributes:
        side: +1 forward, -1 backward.
        reason: why, for the log.
        evidence: whether the data decided (a failed window check, a decisive GNSS fit); False when
            the smaller causal covariance was taken because nothing else decides.
    """

    side: int
    reason: str
    evidence: bool


def _choose(fw: PassResult, bw: PassResult, lo: int, hi: int, t: FloatArray, pad_s: float = 10.0) -> Choice:
    """Which pass to trust on keyframes ``lo..hi``, with the reason and whether the data decided."""
    ok_f, ok_b = bool(fw.consistent[lo : hi + 1].all()), bool(bw.consistent[lo : hi + 1].all())
    if ok_f != ok_b:
        return (
            Choice(1, "the backward window failed its GNSS check", True)
            if ok_f
            else Choice(-1, "the forward window failed its GNSS check", True)
        )
    near = (t >= t[lo] - pad_s) & (t <= t[hi] + pad_s)
    s_f, s_b = _finite_mean(fw.gnss_nis[near]), _finite_mean(bw.gnss_nis[near])
    if np.isfinite(s_f) and np.isfinite(s_b) and max(s_f, s_b) > NIS_DECISIVE * min(s_f, s_b):
        return (
            Choice(1, f"GNSS NIS {s_f:.2f} vs {s_b:.2f}", True)
            if s_f < s_b
            else Choice(-1, f"GNSS NIS {s_b:.2f} vs {s_f:.2f}", True)
        )
    tr_f = _finite_mean(np.einsum("nii->n", fw.causal.cov[lo : hi + 1, 3:6, 3:6]))
    tr_b = _finite_mean(np.einsum("nii->n", bw.causal.cov[lo : hi + 1, 3:6, 3:6]))
    why = "smaller covariance" + (f"; GNSS NIS {s_f:.2f} vs {s_b:.2f} not decisive" if np.isfinite(s_f + s_b) else "")
    return Choice(1 if not tr_b < tr_f else -1, why, False)


@dataclass(frozen=True)
class SeparationSpan:
    """A span of keyframes where the forward and backward passes disagree beyond their sigmas.

    Attributes:
        t0_s: first keyframe [s].
        t1_s: last keyframe [s].
        nodes: keyframes in the span.
        max_nis_p: largest squared normalized position separation.
        max_nis_att: largest squared normalized attitude separation.
        max_sep_m: largest position separation [m].
        max_sep_att_deg: largest attitude separation [deg].
        taken: ``forward`` or ``backward``: the pass the output takes there; ``fused``: the fused
            estimate kept with its covariance inflated (an unaided span, :func:`fuse_passes`).
        reason: why.
    """

    t0_s: float
    t1_s: float
    nodes: int
    max_nis_p: float
    max_nis_att: float
    max_sep_m: float
    max_sep_att_deg: float
    taken: str
    reason: str

    def text(self) -> str:
        """One line for the log."""
        return (
            f"{self.t0_s:.1f}-{self.t1_s:.1f} s ({self.nodes} keyframes): separation up to {self.max_sep_m:.3f} m "
            f"/ {self.max_sep_att_deg:.2f} deg (NIS {self.max_nis_p:.0f} / {self.max_nis_att:.0f}), "
            + (
                f"kept the fused estimate ({self.reason})"
                if self.taken == "fused"
                else f"took the {self.taken} pass ({self.reason})"
            )
        )


def fuse_passes(fw: PassResult, bw: PassResult, opts: FusionOptions | None = None, *, options: str = "") -> Trajectory:
    """Fuse a forward and a backward pass at their (shared) keyframes.

    Args:
        fw: forward pass.
        bw: backward pass (same keyframes).
        opts: fusion options.
        options: solver options text for the provenance.

    Returns:
        The combined trajectory with 1-sigma columns and the QC extra columns: ``sep_e, sep_n,
        sep_u`` (forward minus backward position of the fused estimates [m]), ``sep_ve, sep_vn,
        sep_vu`` [m/s], ``sep_att_x, sep_att_y, sep_att_z`` (``Log(R_f^T R_b)``, body axes [rad]),
        ``sep_std_e ... sep_std_att_z`` (their 1-sigma per axis from the covariance of the
        difference), ``sep_nis_p``/``sep_nis_att`` (their squared normalized norms), ``sep_flag`` (1 where the
        separation check failed), ``window_inconsistent`` (1 where a pass's window failed its own
        GNSS consistency check), ``fused_from`` (0 fused, 1 forward only, -1 backward only),
        ``gnss_available`` (1 outside GNSS gaps), ``aided`` (1 outside gaps of every position
        aiding), ``outage_fwd_s``/``outage_bwd_s`` (the unaided clocks, -1 for infinite),
        ``w_forward``, ``fwd_e/n/u`` and ``bwd_e/n/u`` (each pass's fixed-lag position),
        ``aiding_used_fwd/bwd`` and ``aiding_rejected_fwd/bwd``. The separation spans are in
        ``meta["separation_spans"]`` (one per line) and logged as warnings.

    Raises:
        ValueError: if the passes have different keyframes.
    """
    o = opts or FusionOptions()
    if len(fw.t_s) != len(bw.t_s) or not np.allclose(fw.t_s, bw.t_s):
        raise ValueError("fuse_passes: the forward and backward passes have different keyframes")
    t = fw.t_s
    seen = {"seen_forward_s": fw.seen_t_s, "seen_backward_s": bw.seen_t_s}
    tau_f, tau_b = outage_clocks(t, fw.aiding_t_s, o.max_gap_s, **seen)
    single = np.zeros(len(t), bool)
    if o.weighting is Weighting.TWO_FILTER:
        f, b = fw.causal, bw.causal
        tf = two_filter(f, b)
        fused, delta, S, w_f = tf.estimate, tf.delta, tf.cov_delta, tf.w_forward
        # a causal estimate far from its own pass's fixed-lag estimate (beyond its covariance) is
        # outside the linear range (a heading not yet observed): the two-filter step is not valid there
        single = ~(linear_range(fw, o.separation_sigma) & linear_range(bw, o.separation_sigma))
    else:
        f, b = fw.lagged, bw.lagged
        w_f, q_f, q_b = outage_weights(t, fw.aiding_t_s, o, **seen)
        fused = _fuse_weighted(f, b, w_f, correlation(t, fw, bw, q_f, q_b, o))
        delta = np.concatenate([b.states.minus(f.states), b.bias - f.bias], axis=1)
        # the check ignores the modelled correlation (which would make the difference's covariance
        # vanish while aided): it only catches separations beyond the passes' own sigmas
        S = f.cov + b.cov
    nis = separation_nis(delta, S)
    nis_p, nis_att = nis[0], nis[1]
    beyond = _beyond(nis, o.separation_sigma)
    for lo, hi in spans(beyond):
        if hi - lo + 1 < o.separation_min_nodes:
            beyond[lo : hi + 1] = False
    flag = beyond | ~fw.consistent | ~bw.consistent
    src = np.zeros(len(t), int)
    R, p, v = fused.states.enu_R_body.copy(), fused.states.enu_p.copy(), fused.states.enu_v.copy()
    cov = fused.cov.copy()
    bias = fused.bias.copy()
    found: list[SeparationSpan] = []

    def take(side: int, sl: slice) -> None:
        # one pass's fixed-lag estimate with its own covariance on the keyframes ``sl``
        pr = fw if side > 0 else bw
        x = pr.lagged
        R[sl], p[sl], v[sl] = x.states.enu_R_body[sl], x.states.enu_p[sl], x.states.enu_v[sl]
        cov[sl] = x.cov[sl] if np.isfinite(x.cov[sl]).all() else pr.filtered.cov[sl]
        bias[sl] = x.bias[sl]
        src[sl] = side

    for lo, hi in spans(single & ~flag):
        take(_choose(fw, bw, lo, hi, t).side, slice(lo, hi + 1))
    a_f, a_b = outage_clocks(t, fw.aiding_t_s, o.max_gap_s)
    aided = (a_f == 0) & (a_b == 0)
    for lo, hi in spans(flag):
        side, why, evidence = _choose(fw, bw, lo, hi, t)
        sl = slice(lo, hi + 1)
        taken = "forward" if side > 0 else "backward"
        if not evidence and not aided[sl].any() and not single[sl].any():
            # no position aiding in the span and no evidence against either pass: both passes
            # dead-reckon, and a separation beyond their sigmas says their covariances understate
            # the drift, not which of them is wrong. One pass's fixed-lag estimate there drops the
            # other's information (a 600 s GNSS outage: 1021 m off, the batch 182 m); the fused
            # estimate is kept, with both covariances inflated until the separation is inside
            # ``separation_sigma`` (the same factor on both leaves the fused mean as it is)
            k = _excess(nis, sl, o.separation_sigma)
            cov[sl] = fused.cov[sl] * k[:, None, None]
            taken, why = "fused", f"no aiding in the span, neither pass shown wrong: covariance x{k.max():.2f}"
        else:
            take(side, sl)
            if not evidence:
                # the separation shows that at least one pass's covariance understates its error, and
                # nothing shows which: the pass taken (the better-informed one) may be it, so its
                # covariance is inflated by the factor that brings the separation inside
                # ``separation_sigma`` (keyframes outside a pass's linear range excepted: their NIS
                # measures the linearization, not the covariances). Without it the Husky bag's
                # output kept 0.26 m sigmas where the passes' causal estimates were 1 m apart
                k = np.where(single[sl], 1.0, _excess(nis, sl, o.separation_sigma))
                cov[sl] = cov[sl] * k[:, None, None]
                if k.max() > 1.0:
                    why += f"; covariance x{k.max():.2f} at most (neither pass shown wrong)"
        found.append(
            SeparationSpan(
                t0_s=float(t[lo]),
                t1_s=float(t[hi]),
                nodes=int(hi - lo + 1),
                max_nis_p=float(np.nanmax(np.append(nis_p[sl], 0.0))),
                max_nis_att=float(np.nanmax(np.append(nis_att[sl], 0.0))),
                max_sep_m=float(np.linalg.norm(delta[sl, 3:6], axis=1).max()),
                max_sep_att_deg=float(np.degrees(np.linalg.norm(delta[sl, :3], axis=1).max())),
                taken=taken,
                reason=why,
            )
        )
    if found:
        logger.warning(
            "combined: forward and backward passes disagree beyond %.1f sigma in %d span(s): %s",
            o.separation_sigma,
            len(found),
            "; ".join(s.text() for s in found[:10]) + (" ..." if len(found) > 10 else ""),
        )
    states = NavStates(R, p, v)
    sep_att = log_so3(np.swapaxes(f.states.enu_R_body, 1, 2) @ b.states.enu_R_body)
    extra: dict[str, FloatArray] = {}
    for i, c in enumerate("enu"):
        extra[f"sep_{c}"] = f.states.enu_p[:, i] - b.states.enu_p[:, i]
    for i, c in enumerate("enu"):
        extra[f"sep_v{c}"] = f.states.enu_v[:, i] - b.states.enu_v[:, i]
    for i, c in enumerate("xyz"):
        extra[f"sep_att_{c}"] = sep_att[:, i]
    # 1-sigma of the separation per axis from the covariance of the difference the check uses
    # (tangent [dtheta, dp, dv, bias]): the envelope of the report's separation plot
    sd = np.sqrt(np.maximum(np.einsum("nii->ni", S[:, :9, :9]), 0.0))
    for i, c in enumerate("enu"):
        extra[f"sep_std_{c}"] = sd[:, 3 + i]
        extra[f"sep_std_v{c}"] = sd[:, 6 + i]
    for i, c in enumerate("xyz"):
        extra[f"sep_std_att_{c}"] = sd[:, i]
    extra["sep_nis_p"] = nis_p
    extra["sep_nis_att"] = nis_att
    extra["sep_flag"] = flag.astype(float)
    extra["window_inconsistent"] = (~fw.consistent | ~bw.consistent).astype(float)
    extra["fused_from"] = src.astype(float)
    g_f, g_b = outage_clocks(t, fw.gnss_t_s, o.max_gap_s)
    extra["gnss_available"] = ((g_f == 0) & (g_b == 0)).astype(float)
    extra["aided"] = aided.astype(float)
    extra["outage_fwd_s"] = np.where(np.isfinite(tau_f), tau_f, -1.0)
    extra["outage_bwd_s"] = np.where(np.isfinite(tau_b), tau_b, -1.0)
    extra["w_forward"] = np.asarray(w_f, float)
    for i, c in enumerate("enu"):
        extra[f"fwd_{c}"] = fw.lagged.states.enu_p[:, i]
    for i, c in enumerate("enu"):
        extra[f"bwd_{c}"] = bw.lagged.states.enu_p[:, i]
    # residual IMU biases of the fused estimate, for the dense output (fgnav.ppk.dense)
    extra.update({k: bias[:, i] for i, k in enumerate(("bax", "bay", "baz", "bgx", "bgy", "bgz"))})
    extra["aiding_used_fwd"] = fw.aiding_used.astype(float)
    extra["aiding_rejected_fwd"] = fw.aiding_rejected.astype(float)
    extra["aiding_used_bwd"] = bw.aiding_used.astype(float)
    extra["aiding_rejected_bwd"] = bw.aiding_rejected.astype(float)
    gq = _gnss_error_qc(fw, bw)
    notes = fw.notes + bw.notes
    if gq is not None:
        extra.update(gq.columns)
        note = gq.note()
        notes = notes + ((note,) if note else ())
    meta = {
        "method": "combined",
        "options": options,
        "fusion": f"weighting={o.weighting.value}, decay_time_s={o.decay_time_s}, decay_power={o.decay_power}, "
        f"max_gap_s={o.max_gap_s}, correlation_scale={o.correlation_scale}, separation_sigma={o.separation_sigma}",
        "notes": "; ".join(dict.fromkeys(notes)),
        "separation_spans": "\n".join(s.text() for s in found),
    }
    return _trajectory(t, states, cov, fw.origin, extra, meta)


def _gnss_error_qc(fw: PassResult, bw: PassResult) -> GnssErrorQC | None:
    """:func:`fgnav.ppk.gnss_error.gnss_error_qc` of the passes' fixed-lag GNSS error states (their mean).

    None when the rig has no correlated GNSS error (no error states).
    """
    from fgnav.ppk.gnss_error import gnss_error_qc

    if fw.gnss_error is None or bw.gnss_error is None or fw.gnss_error_sigma is None:
        return None
    G = np.stack([fw.gnss_error, bw.gnss_error])
    nodes = np.flatnonzero(np.isfinite(G[..., 0]).any(axis=0))  # a G state is recorded whole or not at all
    if not len(nodes):
        return None
    return gnss_error_qc(fw.t_s, nodes, fw.t_s[nodes], np.nanmean(G[:, nodes], axis=0), fw.gnss_error_sigma)


def _fuse_weighted(f: PassEstimate, b: PassEstimate, w_f: FloatArray, rho: FloatArray) -> PassEstimate:
    """Scalar-weighted combination of two correlated estimates on the manifold (the ``outage`` rule)."""
    d = np.concatenate([b.states.minus(f.states), b.bias - f.bias], axis=1)
    x, C = fuse_gaussian(np.zeros_like(d), f.cov, d, b.cov, w_f, rho)
    return PassEstimate(f.states.plus(x[:, :9]), f.bias + x[:, 9:], C)


def correlation(
    t_s: FloatArray, fw: PassResult, bw: PassResult, q_f: FloatArray, q_b: FloatArray, o: FusionOptions
) -> FloatArray:
    """Modelled correlation of the forward and backward fixed-lag errors at each epoch (``outage`` rule).

    ``q_f q_b`` of the unaided clocks (1 while aided, towards 0 deep in an unaided gap where the
    passes rest on disjoint data), except where both fixed-lag estimates have seen both ends of
    the gap: they then rest on the same data and the correlation is 1. Times
    ``correlation_scale``.
    """
    plain_f, plain_b = outage_clocks(t_s, fw.aiding_t_s, o.max_gap_s)
    seen_f, seen_b = outage_clocks(
        t_s, fw.aiding_t_s, o.max_gap_s, seen_forward_s=fw.seen_t_s, seen_backward_s=bw.seen_t_s
    )
    both = (seen_f != plain_f) & (seen_b != plain_b)
    rho = np.where(both, 1.0, q_f * q_b)
    return np.clip(o.correlation_scale * rho, 0.0, 1.0)


SEPARATION_GROUPS = {
    "position": ("sep_e", "sep_n", "sep_u"),
    "velocity": ("sep_ve", "sep_vn", "sep_vu"),
    "attitude": ("sep_att_x", "sep_att_y", "sep_att_z"),
}


def separation_statistics(traj: Trajectory) -> pd.DataFrame:
    """Forward-backward separation statistics of a ``combined`` trajectory (for ``fgnav stats``).

    Args:
        traj: a trajectory with the ``sep_*`` QC columns of :func:`fuse_passes`.

    Returns:
        One row per quantity (``position`` [m], ``velocity`` [m/s], ``attitude`` [deg]: norms of
        the separation vectors; then each component as ``|sep_e|`` etc.) and epoch subset
        (``all``, ``gnss``, ``outage``), with columns ``quantity, subset, count, rmse, mean,
        median, std, min, max`` (evo's names).

    Raises:
        KeyError: if the trajectory has no separation columns.
    """
    ex = traj.extra
    missing = [c for cols in SEPARATION_GROUPS.values() for c in cols if c not in ex]
    if missing:
        raise KeyError(f"separation_statistics: trajectory lacks QC columns {missing} (not a combined solution?)")
    avail = np.asarray(ex.get("gnss_available", np.ones(len(traj.t_s))), float) > 0.5
    subsets = {"all": np.ones(len(avail), bool), "gnss": avail, "outage": ~avail}
    rows = []
    for name, cols in SEPARATION_GROUPS.items():
        unit = 180.0 / math.pi if name == "attitude" else 1.0
        comp = np.column_stack([np.asarray(ex[c], float) for c in cols]) * unit
        series = {name: np.linalg.norm(comp, axis=1)}
        series.update({f"|{c}|": np.abs(comp[:, i]) for i, c in enumerate(cols)})
        for qname, x in series.items():
            for sname, m in subsets.items():
                y = x[m]
                if not len(y):
                    rows.append({"quantity": qname, "subset": sname, "count": 0})
                    continue
                rows.append(
                    {
                        "quantity": qname,
                        "subset": sname,
                        "count": int(len(y)),
                        "rmse": float(np.sqrt(np.mean(y**2))),
                        "mean": float(np.mean(y)),
                        "median": float(np.median(y)),
                        "std": float(np.std(y)),
                        "min": float(np.min(y)),
                        "max": float(np.max(y)),
                    }
                )
    return pd.DataFrame(rows, columns=["quantity", "subset", "count", "rmse", "mean", "median", "std", "min", "max"])


def _enu_at(traj: Trajectory, p: FloatArray, origin: tuple[float, float, float]) -> FloatArray:
    """Positions ``p`` (in ``traj``'s ENU) in the ENU frame at ``origin``."""
    from fgnav.frames import enu2geodetic, geodetic2enu

    if tuple(traj.origin) == tuple(origin):
        return p
    geo = enu2geodetic(p, traj.origin)
    return np.asarray(geodetic2enu(geo[:, 0], geo[:, 1], geo[:, 2], origin))


def outage_comparison(
    combined: Trajectory, truth: Trajectory, others: Mapping[str, Trajectory] | None = None
) -> pd.DataFrame:
    """Per outage, the 3-D position error of forward, backward, fused (and other solutions) side by side.

    Outages are the spans where the combined trajectory's ``aided`` column is 0 (no position
    aiding at all), or, in older files, ``gnss_available``.

    Args:
        combined: a ``combined`` trajectory with its QC columns (``fwd_*``, ``bwd_*``).
        truth: the reference trajectory.
        others: further solutions by name (a ``batch`` one, say), compared on their own epochs.

    Returns:
        One row per outage with ``outage, t0_s, t1_s`` and ``<name> mean``/``<name> max`` [m]
        for ``forward``, ``backward``, ``combined`` and each of ``others``.
    """
    ex = combined.extra
    col = "aided" if "aided" in ex else "gnss_available"
    if col not in ex:
        raise KeyError(
            "outage_comparison: the trajectory has no aided/gnss_available column (not a combined solution?)"
        )
    t = combined.t_s
    series: dict[str, tuple[FloatArray, FloatArray, Trajectory]] = {}
    if all(f"fwd_{c}" in ex for c in "enu"):
        series["forward"] = (t, np.column_stack([ex[f"fwd_{c}"] for c in "enu"]), combined)
        series["backward"] = (t, np.column_stack([ex[f"bwd_{c}"] for c in "enu"]), combined)
    series["combined"] = (t, combined.enu_p, combined)
    for name, tr in (others or {}).items():
        series[name] = (tr.t_s, tr.enu_p, tr)
    rows = []
    for n, (lo, hi) in enumerate(spans(np.asarray(ex[col], float) < 0.5), start=1):
        t0, t1 = float(t[max(lo - 1, 0)]), float(t[min(hi + 1, len(t) - 1)])
        row: dict[str, Any] = {"outage": n, "t0_s": t0, "t1_s": t1}
        for name, (ts, p, tr) in series.items():
            m = (ts > t0) & (ts < t1)
            if not m.any():
                continue
            ref = np.column_stack([np.interp(ts[m], truth.t_s, truth.enu_p[:, i]) for i in range(3)])
            e = np.linalg.norm(_enu_at(tr, p[m], truth.origin) - ref, axis=1)
            row[f"{name} mean"], row[f"{name} max"] = float(e.mean()), float(e.max())
        rows.append(row)
    return pd.DataFrame(rows)
