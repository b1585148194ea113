# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""In-motion alignment by velocity matching: roll, pitch and heading with neither rest nor nose-first motion.

Optimization-based alignment (Wu & Pan, "Velocity/Position Integration Formula Part I:
Application to In-Flight Coarse Alignment", IEEE T-AES 49(2), 2013; Silson, "Coarse alignment of
a ship's strapdown inertial attitude reference system using velocity loci", IEEE T-IM 60(6),
2011). The attitude is split as ``enu_R_body(t) = E(t) C_a B(t)``:

- ``B(t) = P(t_a)^T P(t)``: the body's rotation since the window start ``t_a``, carried by the
  gyros (``P`` is the running product of ``Exp(w dt)``, :func:`fgnav.frames.prefix_products`);
- ``E(t) = Exp(-w_ie (t - t_a))``: the rotation of the Earth-fixed ENU frame (as in
  :func:`fgnav.ppk.align.still.propagate_attitude`);
- ``C_a``: the unknown attitude at ``t_a``.

With ``psi(t) = E(t)^T v(t)``, the navigation equation ``dv/dt = R f - 2 w_ie x v + g`` integrates
over ``[t_i, t_{i+1}]`` to one vector pair per interval,

    u_i = psi_{i+1} - psi_i + int E^T (w_ie x v) dt - int E^T g dt  =  C_a b_i,
    b_i = P_a^T [ int P f dt + P (w x l) |_{t_i}^{t_{i+1}} ],

where ``l`` is the GNSS lever arm (the antenna velocity is ``v + R (w x l)``). ``u_i`` comes from
GNSS velocity alone and ``b_i`` from the IMU alone, so ``C_a`` is the solution of Wahba's problem
(closed form through the SVD of the attitude profile matrix, Markley 1988): a global optimum, no
initial guess, no heading hypotheses. Gravity in ``u_i`` fixes roll and pitch; the heading is
fixed by the horizontal velocity changes, so it is observable exactly when the vehicle
accelerates horizontally, whatever the direction of motion relative to the nose.

The window grows from ``motion_min_window_s`` until the predicted yaw 1-sigma (from the
information ``sum w_i [u_i]x^T [u_i]x``, known before solving) falls below
``motion_target_sigma_deg``; when it never gets below ``observable_sigma_deg`` within
``motion_max_window_s`` the window slides on, and without any such span the heading is reported
unobservable. The returned covariance is the inverse information at the solution, scaled up by
the fit's residuals, plus the accelerometer bias (tilt) and gyro bias (drift over the window)
terms. Everything is vectorized over samples and intervals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fgnav._typing import Array3, FloatArray, Mat3, Vec3
from fgnav.frames import exp_so3, prefix_products, skew_rows
from fgnav.ppk.align.model import DEG, AlignmentInputs, AlignOptions
from fgnav.ppk.differencing import fix_differences


@dataclass(frozen=True)
class GyroTrack:
    """Body rotation and integrated specific force since the first IMU sample.

    Attributes:
        t_s: (N,) IMU stamps [s].
        P: (N, 3, 3) attitude of the body at ``t_s[k]`` relative to the body at ``t_s[0]``.
        Q: (N, 3) ``int_{t_0}^{t_k} P f dt`` in the body-at-``t_0`` frame [m/s].
        gyro: (N, 3) angular rate [rad/s].
        accel: (N, 3) specific force [m/s^2].
    """

    t_s: FloatArray
    P: FloatArray
    Q: Array3
    gyro: Array3
    accel: Array3

    @classmethod
    def build(cls, t_s: FloatArray, gyro: Array3, accel: Array3) -> GyroTrack:
        """Running products and integrals (sample ``k`` covers ``(t_{k-1}, t_k]``)."""
        dt = np.diff(t_s)
        P = np.empty((len(t_s), 3, 3))
        P[0] = np.eye(3)
        chunk = 1 << 16  # the increments are written in pieces and scanned in place: no record-size temporaries
        for i in range(0, len(dt), chunk):
            P[1 + i : 1 + i + chunk] = exp_so3(gyro[1 + i : 1 + i + chunk] * dt[i : i + chunk, None])
        if len(dt):
            prefix_products(P[1:], out=P[1:])
        Q = np.zeros((len(t_s), 3))
        if len(dt):
            Q[1:] = np.cumsum(np.einsum("nij,nj->ni", P[:-1], accel[1:] * dt[:, None]), axis=0)
        return cls(t_s=t_s, P=P, Q=Q, gyro=gyro, accel=accel)

    def _split(self, tau: FloatArray) -> tuple[np.ndarray, FloatArray]:
        t = self.t_s
        k = np.clip(np.searchsorted(t, tau, side="left"), 1, len(t) - 1)
        h = np.clip(tau - t[k - 1], 0.0, t[k] - t[k - 1])
        return k, h

    def rotation_at(self, tau: FloatArray) -> FloatArray:
        """(M, 3, 3) body attitude at times ``tau`` relative to the body at ``t_s[0]``."""
        k, h = self._split(np.asarray(tau, float))
        out: FloatArray = self.P[k - 1] @ exp_so3(self.gyro[k] * h[:, None])
        return out

    def force_integral_at(self, tau: FloatArray) -> Array3:
        """(M, 3) ``int_{t_0}^{tau} P f dt`` (linear inside a sample interval)."""
        k, h = self._split(np.asarray(tau, float))
        out: Array3 = self.Q[k - 1] + np.einsum("nij,nj->ni", self.P[k - 1], self.accel[k] * h[:, None])
        return out

    def rate_at(self, tau: FloatArray) -> Array3:
        """(M, 3) angular rate of the sample covering each time [rad/s]."""
        k, _ = self._split(np.asarray(tau, float))
        out: Array3 = self.gyro[k]
        return out

    def carry(self, R_a: Mat3, t_a: float, tau: FloatArray, omega_ie_enu: Vec3) -> FloatArray:
        """(M, 3, 3) attitude at ``tau`` of a body whose attitude at ``t_a`` is ``R_a``.

        ``R(tau) = Exp(-w_ie (tau - t_a)) R_a P(t_a)^T P(tau)`` (either direction).
        """
        tau = np.atleast_1d(np.asarray(tau, float))
        Pa = self.rotation_at(np.array([t_a]))[0]
        B = np.einsum("ji,njk->nik", Pa, self.rotation_at(tau))
        E = exp_so3(-(tau - t_a)[:, None] * np.asarray(omega_ie_enu, float)[None, :])
        out: FloatArray = E @ (R_a @ B)
        return out


@dataclass(frozen=True)
class MotionFit:
    """Result of the velocity-matching alignment.

    Attributes:
        t_s: window start, the epoch of ``enu_R_body`` [s].
        enu_R_body: attitude at ``t_s``.
        sigma_rpy: roll, pitch (body axes) and yaw 1-sigma [rad].
        window_s: (start, end) of the window [s].
        n_vectors: vector pairs used.
        rms: weighted RMS of the residuals (1 = as the noise model predicts).
        observable: whether the yaw 1-sigma is below ``observable_sigma_deg``.
    """

    t_s: float
    enu_R_body: Mat3
    sigma_rpy: Vec3
    window_s: tuple[float, float]
    n_vectors: int
    rms: float
    observable: bool


def wahba(u: Array3, b: Array3, w: FloatArray) -> Mat3:
    """Rotation ``C`` minimizing ``sum w_i |u_i - C b_i|^2`` (SVD of the attitude profile matrix)."""
    B = np.einsum("n,ni,nj->ij", w, u, b)
    U, _, Vt = np.linalg.svd(B)
    M = np.diag([1.0, 1.0, float(np.linalg.det(U) * np.linalg.det(Vt))])
    C: Mat3 = U @ M @ Vt
    return C


def _grid(tau: FloatArray, interval_s: float) -> np.ndarray:
    """Indices of epochs spaced by about ``interval_s`` (first epoch of each bin)."""
    bins = np.floor((tau - tau[0]) / interval_s + 1e-9).astype(np.int64)
    return np.flatnonzero(np.concatenate([[True], np.diff(bins) > 0]))


def _gnss_velocity(
    inp: AlignmentInputs, interval_s: float
) -> tuple[FloatArray, Array3, FloatArray, tuple[FloatArray, FloatArray] | None] | None:
    """Grid epochs, antenna velocities, their per-epoch variance (mean over axes) and spans [s, m/s, m^2/s^2, s].

    Receiver velocities are instantaneous (spans None); velocities differenced from positions are
    the mean velocities over the spans ``(t_a, t_b)`` of their two fixes, and are matched as such
    (:func:`_interval_means`).
    """
    t = inp.gnss_t_s
    if t is None or inp.gnss_enu_p is None or len(t) < 4:
        return None
    lo, hi = inp.t_s[0], inp.t_s[-1]
    ok = (t >= lo) & (t <= hi)
    v = inp.gnss_enu_v
    if v is not None:
        ok &= np.isfinite(v).all(axis=1)
    if ok.sum() < 4:
        return None
    t = t[ok]
    if v is not None:
        g = _grid(t, interval_s)
        sv = inp.gnss_sigma_v[ok] if inp.gnss_sigma_v is not None else np.full((len(t), 3), 0.1)
        return t[g], v[ok][g], np.mean(sv[g] ** 2, axis=1), None
    # no velocity: differences of the positions on a coarser grid, by the factor graphs' rule
    # (fgnav.ppk.differencing.fix_differences): central over the grid neighbours, one-sided at the edge of
    # a GNSS gap (np.gradient there took the one-sided difference, but the variance of the span
    # across the gap: 1024x too small beside a 60 s gap), an isolated epoch dropped
    p = inp.gnss_enu_p[ok]
    sp = inp.gnss_sigma_p[ok] if inp.gnss_sigma_p is not None else np.full((len(t), 3), 3.0)
    g = _grid(t, max(interval_s, 2.0))
    if len(g) < 4:
        return None
    tg, pg, sg = t[g], p[g], np.mean(sp[g] ** 2, axis=1)
    vg, a, b = fix_differences(tg, pg, half_window_s=0.0, max_span_s=2.5 * float(np.median(np.diff(tg))))
    keep = a >= 0
    if keep.sum() < 4:
        return None
    var = (sg[a[keep]] + sg[b[keep]]) / (tg[b[keep]] - tg[a[keep]]) ** 2
    return tg[keep], vg[keep], var, (tg[a[keep]], tg[b[keep]])


def _interval_means(track: GyroTrack, lever: FloatArray, t_a: FloatArray, t_b: FloatArray) -> Array3:
    """(M, 3) mean over each ``[t_a, t_b]`` of ``int P f dt + P (w x l)`` (body-at-``t_0`` frame).

    The time integral of the running force integral (trapezoid over the IMU samples), differenced
    at the span ends (linear between samples).
    """
    t = track.t_s
    y = track.Q + np.einsum("nij,nj->ni", track.P, np.cross(track.gyro, lever))
    iy = np.zeros_like(y)
    if len(t) > 1:
        iy[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t)[:, None], axis=0)

    def at(tau: FloatArray) -> Array3:
        out: Array3 = np.column_stack([np.interp(tau, t, iy[:, k]) for k in range(3)])
        return out

    span = np.maximum(np.asarray(t_b, float) - np.asarray(t_a, float), 1e-9)
    out: Array3 = (at(t_b) - at(t_a)) / span[:, None]
    return out


@dataclass(frozen=True)
class _Vectors:
    tau: FloatArray  # (G,) grid epochs
    v: Array3  # (G, 3) antenna velocity
    var_v: FloatArray  # (G,)
    P: FloatArray  # (G, 3, 3) body rotation since t_s[0]
    body: Array3  # (G, 3) int P f dt + P (w x l), body-at-t_0 frame
    H: FloatArray  # (G-1, 3, 3) predicted information of each interval (unit scale)
    w: FloatArray  # (G-1,) weights
    seg: np.ndarray  # (G,) IMU gap count: even between gaps (equal: no gap between), odd inside one


def _vectors(inp: AlignmentInputs, track: GyroTrack, opts: AlignOptions) -> _Vectors | None:
    gv = _gnss_velocity(inp, opts.motion_interval_s)
    if gv is None:
        return None
    tau, v, var_v, spans = gv
    if len(tau) < 4:
        return None
    lever = np.asarray(inp.lever_arm, float)
    if spans is None:
        P = track.rotation_at(tau)
        body = track.force_integral_at(tau) + np.einsum("nij,nj->ni", P, np.cross(track.rate_at(tau), lever))
    else:
        # a differenced velocity is the mean over its span: matched with the IMU's mean there, at the
        # span's middle (gravity is linear in time); an instantaneous model of a 4 s mean in a
        # manoeuvre left residuals of 60-170x the noise on the DJI segments that start in the air
        tau = 0.5 * (spans[0] + spans[1])
        P = track.rotation_at(tau)
        body = _interval_means(track, lever, spans[0], spans[1])
    dt = np.diff(tau)
    g = np.array([0.0, 0.0, -inp.gravity])
    u0 = np.diff(v, axis=0) - g * dt[:, None]
    var = var_v[1:] + var_v[:-1] + inp.accel_noise_density**2 * dt
    w = 1.0 / var
    S = skew_rows(u0)
    H = w[:, None, None] * np.einsum("nji,njk->nik", S, S)
    seg = np.zeros(len(tau), int)
    for g0, g1 in inp.imu_gaps_s:
        seg += (tau > g0).astype(int) + (tau >= g1).astype(int)
    return _Vectors(tau=tau, v=v, var_v=var_v, P=P, body=body, H=H, w=w, seg=seg)


def _yaw_sigma(H: FloatArray) -> FloatArray:
    """(K,) predicted yaw 1-sigma from stacked (K, 3, 3) information matrices [rad]."""
    reg = H + np.eye(3)[None] * 1e-12 * np.maximum(np.trace(H, axis1=1, axis2=2), 1e-30)[:, None, None]
    det = np.linalg.det(reg)
    out = np.full(len(H), np.inf)
    ok = det > 0
    if ok.any():
        out[ok] = np.sqrt(np.maximum(np.linalg.inv(reg[ok])[:, 2, 2], 0.0))
    return out


def choose_window(
    vec: _Vectors, opts: AlignOptions, *, at_end: bool, drift_rate: float = 0.0
) -> tuple[int, int, float] | None:
    """Grid indices ``(a, b)`` of the window and its predicted yaw 1-sigma, or None (unobservable).

    Forward: windows start at the first epoch and grow up to ``motion_max_window_s``; the start
    then moves on by a quarter of that span. The first window whose predicted yaw 1-sigma, grown
    by ``drift_rate`` [rad/s] times the distance of its start from the flight's start (the gyro
    carry), reaches ``motion_target_sigma_deg`` is taken, else the best one seen up to three
    maximum windows into the flight, if it is below ``observable_sigma_deg``. ``at_end`` mirrors it.
    No window spans an IMU gap or lies beyond one (the gyros carry nothing across it: a window over a
    10 s gap in a manoeuvre gave the backward pass a heading 24 deg off with a 2.2 deg 1-sigma).
    """
    tau, H, seg = vec.tau, vec.H, vec.seg
    G = len(tau)
    if at_end:
        tau = -tau[::-1]
        H = H[::-1]
        seg = seg[::-1]
    same = seg == seg[0]  # no IMU gap between an epoch and this end (a prefix: seg is monotonic)
    target, limit = opts.motion_target_sigma_deg * DEG, opts.observable_sigma_deg * DEG
    best: tuple[int, int, float] | None = None
    a = 0
    while a < G - 3 and tau[a] - tau[0] <= 3.0 * opts.motion_max_window_s:
        cum = np.cumsum(H[a:], axis=0)  # cum[k]: intervals a..a+k, window a..a+k+1
        length = tau[a + 1 :] - tau[a]
        ok = (length >= opts.motion_min_window_s) & (length <= opts.motion_max_window_s)
        ok &= same[a + 1 :]
        if ok.any():
            carry = drift_rate * float(tau[a] - tau[0])
            sig = np.hypot(np.where(ok, _yaw_sigma(cum), np.inf), carry)
            good = np.flatnonzero(sig <= target)
            k = int(good[0]) if len(good) else int(np.argmin(sig))
            if best is None or sig[k] < best[2]:
                best = (a, a + k + 1, float(sig[k]))
            if len(good):
                break
        nxt = np.flatnonzero(tau > tau[a] + 0.25 * opts.motion_max_window_s)
        if not len(nxt):
            break
        a = int(nxt[0])
    if best is None or best[2] > limit:
        return None
    i0, i1, sg = best
    if at_end:
        i0, i1 = G - 1 - i1, G - 1 - i0
    return i0, i1, sg


def fit_window(inp: AlignmentInputs, track: GyroTrack, vec: _Vectors, a: int, b: int, opts: AlignOptions) -> MotionFit:
    """Solve Wahba's problem on grid epochs ``a..b`` (one pass of outlier rejection) with its covariance."""
    tau = vec.tau[a : b + 1]
    t_a = float(tau[0])
    w_ie = np.asarray(inp.omega_ie_enu, float)
    Et = exp_so3((tau - t_a)[:, None] * w_ie[None, :])  # E^T at each epoch
    psi = np.einsum("nij,nj->ni", Et, vec.v[a : b + 1])
    cor = np.einsum("nij,nj->ni", Et, np.cross(w_ie[None, :], vec.v[a : b + 1]))
    grav = np.einsum("nij,j->ni", Et, np.array([0.0, 0.0, -inp.gravity]))
    dt = np.diff(tau)
    u = np.diff(psi, axis=0) + 0.5 * dt[:, None] * (cor[1:] + cor[:-1] - grav[1:] - grav[:-1])
    Pa = vec.P[a]
    bvec = np.diff(vec.body[a : b + 1], axis=0) @ Pa  # P_a^T x for each row
    w = vec.w[a:b].copy()
    C = wahba(u, bvec, w)
    r = u - bvec @ C.T
    sig_model = 1.0 / np.sqrt(w)
    rn = np.linalg.norm(r, axis=1) / math.sqrt(3.0)
    scale = max(1.0, 1.4826 * float(np.median(rn / sig_model)))
    keep = rn <= 4.0 * scale * sig_model
    if keep.sum() >= 3 and not keep.all():
        w = np.where(keep, w, 0.0)
        C = wahba(u, bvec, w)
        r = u - bvec @ C.T
    n = int((w > 0).sum())
    chi2 = float(np.sum(w * np.einsum("ni,ni->n", r, r)))
    rms = math.sqrt(chi2 / max(1, 3 * n - 3))
    S = skew_rows(bvec @ C.T)
    Hs = np.einsum("n,nji,njk->ik", w, S, S)
    Pn = np.linalg.pinv(Hs) * max(1.0, rms) ** 2  # nav-frame (left) attitude error covariance
    Pb = C.T @ Pn @ C
    T = float(tau[-1] - t_a)
    drift2 = (inp.gyro_bias_sigma * T / 2.0) ** 2 + inp.gyro_noise_density**2 * T
    tilt2 = (inp.accel_bias_sigma / inp.gravity) ** 2
    # an accelerometer bias of a body that keeps its attitude reads as horizontal acceleration: the
    # heading error it causes is about bias / (rms horizontal acceleration) over the window
    a_h = math.sqrt(float(np.sum(w * np.sum((u[:, :2] / dt[:, None]) ** 2, axis=1)) / max(float(np.sum(w)), 1e-30)))
    head2 = (inp.accel_bias_sigma / max(a_h, 1e-6)) ** 2
    sig = np.sqrt(
        np.array([Pb[0, 0] + tilt2 + drift2, Pb[1, 1] + tilt2 + drift2, max(Pn[2, 2], 0.0) + drift2 + head2], float)
    )
    R_a = C  # enu_R_body(t_a) = E(0) C_a B(t_a) = C_a
    return MotionFit(
        t_s=t_a,
        enu_R_body=R_a,
        sigma_rpy=sig,
        window_s=(t_a, float(tau[-1])),
        n_vectors=n,
        rms=rms,
        observable=bool(sig[2] <= opts.observable_sigma_deg * DEG),
    )


def motion_alignment(
    inp: AlignmentInputs, track: GyroTrack, opts: AlignOptions, *, at_end: bool
) -> tuple[MotionFit | None, str]:
    """Velocity-matching alignment over the first (last) span with enough horizontal acceleration.

    Returns:
        The fit (None without GNSS velocity or without such a span) and a note.
    """
    vec = _vectors(inp, track, opts)
    if vec is None:
        return None, "motion: fewer than 4 GNSS epochs inside the IMU record; not tried"
    win = choose_window(vec, opts, at_end=at_end, drift_rate=inp.gyro_bias_sigma)
    if win is None:
        return None, (
            f"motion: no span of <= {opts.motion_max_window_s:g} s with enough horizontal acceleration for "
            f"a yaw 1-sigma below {opts.observable_sigma_deg:g} deg"
        )
    a, b, pred = win
    fit = fit_window(inp, track, vec, a, b, opts)
    note = (
        f"motion: velocity matching over {fit.window_s[0]:.1f}-{fit.window_s[1]:.1f} s ({fit.n_vectors} vectors, "
        f"residual rms {fit.rms:.2f} x model), 1-sigma roll/pitch/yaw "
        f"{', '.join(f'{x:.2f}' for x in np.degrees(fit.sigma_rpy))} deg"
    )
    return fit, note


def horizontal_accel(vec_t: FloatArray, vec_v: Array3) -> FloatArray:
    """(G-1,) horizontal acceleration magnitude between epochs [m/s^2] (diagnostics)."""
    out: FloatArray = np.linalg.norm(np.diff(vec_v[:, :2], axis=0), axis=1) / np.diff(vec_t)
    return out
