# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The attitude sources other than velocity matching, each returning a candidate with its 1-sigma.

Every candidate is an attitude at one epoch; :func:`fgnav.ppk.align.core.align` carries them to the
alignment epoch with the gyros (:meth:`GyroTrack.carry`) and picks the best.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fgnav._typing import Array3, FloatArray, Mat3, Vec3
from fgnav.frames import matrix2rpy, rpy2matrix, wrap_angle
from fgnav.ppk.align.geomag import field_at
from fgnav.ppk.align.model import DEG, AlignmentInputs, AlignOptions
from fgnav.ppk.align.motion import GyroTrack
from fgnav.rig import VehicleKind


@dataclass(frozen=True)
class Candidate:
    """One source's attitude.

    Attributes:
        source: HeadingSource or TiltSource value.
        t_s: epoch [s].
        enu_R_body: attitude (yaw arbitrary for a tilt-only source).
        sigma_rpy: 1-sigma of roll, pitch, yaw [rad] (yaw inf for tilt-only).
        note: what was done.
    """

    source: str
    t_s: float
    enu_R_body: Mat3
    sigma_rpy: Vec3
    note: str


def circmean(a: FloatArray, w: FloatArray | None = None) -> tuple[float, float]:
    """Weighted circular mean and spread (standard deviation about it) of angles [rad]."""
    a = np.asarray(a, float)
    w = np.ones(len(a)) if w is None else np.asarray(w, float)
    m = float(np.angle(np.sum(w * np.exp(1j * a))))
    d = wrap_angle(a - m)
    return m, float(np.sqrt(np.sum(w * d * d) / np.sum(w))) if len(a) > 1 else 0.0


def with_yaw(R: Mat3, yaw: float) -> Mat3:
    """``R`` turned about the vertical so that its yaw is ``yaw`` (roll, pitch kept)."""
    r, p, _ = matrix2rpy(R)
    return rpy2matrix(float(r), float(p), yaw)


def levelling(
    t_s: FloatArray, accel: Array3, i0: int, i1: int, inp: AlignmentInputs, *, source: str, extra_tilt: float = 0.0
) -> Candidate:
    """Roll and pitch from the mean specific force over samples ``[i0, i1)``.

    ``f = g [-sin(pitch), sin(roll) cos(pitch), cos(roll) cos(pitch)]``; 1-sigma from the white
    noise averaged over the span and the residual accelerometer bias, plus ``extra_tilt`` [rad].
    """
    f = accel[i0:i1].mean(axis=0)
    roll = math.atan2(f[1], f[2])
    pitch = math.atan2(-f[0], math.hypot(f[1], f[2]))
    dur = max(float(t_s[i1 - 1] - t_s[i0]), 1e-3)
    sig = math.hypot(
        math.hypot(inp.accel_noise_density / math.sqrt(dur), inp.accel_bias_sigma) / inp.gravity, extra_tilt
    )
    t_mid = float(t_s[i0] + t_s[i1 - 1]) / 2.0
    return Candidate(
        source=source,
        t_s=t_mid,
        enu_R_body=rpy2matrix(roll, pitch, 0.0),
        sigma_rpy=np.array([sig, sig, np.inf]),
        note=f"levelling over {t_s[i0]:.2f}-{t_s[i1 - 1]:.2f} s",
    )


def rig_candidate(inp: AlignmentInputs, t_ref: float) -> Candidate | None:
    """The rig's ``initial_attitude`` at the first IMU epoch."""
    h = inp.hints
    if h.initial_rpy is None or h.initial_sigma_rpy is None:
        return None
    rpy = np.asarray(h.initial_rpy, float)
    sig = np.asarray(h.initial_sigma_rpy, float)
    tilt = bool(np.isfinite(rpy[:2]).all())
    R = rpy2matrix(float(rpy[0]) if tilt else 0.0, float(rpy[1]) if tilt else 0.0, float(rpy[2]))
    s = np.array([sig[0] if tilt else np.inf, sig[1] if tilt else np.inf, sig[2]])
    return Candidate("rig", t_ref, R, s, "rig initial_attitude")


def log_attitude_candidate(inp: AlignmentInputs, t_ref: float, opts: AlignOptions) -> Candidate | None:
    """The log's own attitude nearest to ``t_ref`` (within 2 s)."""
    att = inp.attitude
    if att is None or not len(att.t_s):
        return None
    k = int(np.argmin(np.abs(att.t_s - t_ref)))
    if abs(att.t_s[k] - t_ref) > 2.0:
        return None
    sig = np.asarray(att.sigma_rpy[k], float)
    default = np.asarray(opts.log_attitude_sigma_deg, float) * DEG
    sig = np.where(np.isfinite(sig) & (sig > 0), sig, default)
    return Candidate(
        "log attitude",
        float(att.t_s[k]),
        np.asarray(att.enu_R_body[k], float),
        sig,
        f"log attitude at t={att.t_s[k]:.2f} s",
    )


def dual_antenna_candidate(inp: AlignmentInputs, track: GyroTrack, tilt: Candidate, t_ref: float) -> Candidate | None:
    """Dual-antenna heading over the 2 s nearest ``t_ref``, on the chosen tilt."""
    hd = inp.heading
    if hd is None or not len(hd.t_s):
        return None
    sel = np.abs(hd.t_s - t_ref) <= max(2.0, float(np.min(np.abs(hd.t_s - t_ref))) + 1.0)
    sel &= np.isfinite(hd.yaw) & np.isfinite(hd.sigma_yaw) & (hd.sigma_yaw > 0)
    if not sel.any():
        return None
    R_t = track.carry(tilt.enu_R_body, tilt.t_s, hd.t_s[sel], inp.omega_ie_enu)
    body_yaw = np.arctan2(R_t[:, 1, 0], R_t[:, 0, 0])
    d, spread = circmean(hd.yaw[sel] - body_yaw, 1.0 / hd.sigma_yaw[sel] ** 2)
    sig = max(float(np.sqrt(1.0 / np.sum(1.0 / hd.sigma_yaw[sel] ** 2))), float(np.min(hd.sigma_yaw[sel])) / 2.0)
    R = rpy2matrix(0.0, 0.0, d) @ tilt.enu_R_body
    return Candidate(
        "dual-antenna gnss",
        tilt.t_s,
        R,
        np.array([np.inf, np.inf, math.hypot(sig, spread / math.sqrt(sel.sum()))]),
        f"dual-antenna heading, {int(sel.sum())} epochs",
    )


def mag_candidate(
    inp: AlignmentInputs, track: GyroTrack, tilt: Candidate, t_ref: float, opts: AlignOptions
) -> tuple[Candidate | None, str]:
    """Tilt-compensated magnetometer heading over 2 s at ``t_ref``, with the WMM declination.

    The magnetometer is not used when its field norm or its inclination (measured on the chosen
    tilt) disagrees with the model beyond the tolerances: an uncalibrated or disturbed magnetometer
    gives a wrong heading with no warning otherwise.
    """
    mg = inp.mag
    if mg is None or len(mg.t_s) < 1:
        return None, ""
    near = np.abs(mg.t_s - t_ref)
    sel = near <= max(2.0, float(near.min()) + 1.0)
    if not sel.any() or near.min() > 5.0:
        return None, "magnetometer: no sample within 5 s of the alignment epoch"
    ref = field_at(*inp.origin, inp.epoch_year)
    R_t = track.carry(tilt.enu_R_body, tilt.t_s, mg.t_s[sel], inp.omega_ie_enu)
    m = np.einsum("nij,nj->ni", R_t, mg.field_body[sel])  # in ENU up to the unknown yaw
    norm = np.linalg.norm(m, axis=1)
    f_ref = float(np.linalg.norm(ref.enu_b))
    dip = np.arctan2(-m[:, 2], np.hypot(m[:, 0], m[:, 1]))
    rel = float(np.median(norm)) / f_ref - 1.0
    ddip = float(np.median(dip)) - ref.inclination
    head = f"magnetometer: |B| {np.median(norm) * 1e6:.1f} uT vs WMM {f_ref * 1e6:.1f} uT, inclination " + (
        f"{math.degrees(float(np.median(dip))):.1f} vs {math.degrees(ref.inclination):.1f} deg"
    )
    if abs(rel) > opts.mag_norm_tolerance or abs(ddip) > opts.mag_dip_tolerance_deg * DEG:
        return None, head + "; disagrees with the model (uncalibrated or disturbed): not used"
    want = math.atan2(ref.enu_b[1], ref.enu_b[0])  # ENU angle of the model's horizontal field
    d, spread = circmean(want - np.arctan2(m[:, 1], m[:, 0]))
    tilt_sig = float(np.nanmax(np.where(np.isfinite(tilt.sigma_rpy[:2]), tilt.sigma_rpy[:2], 0.0)))
    sig = math.sqrt(
        (opts.mag_sigma_deg * DEG) ** 2
        + spread**2
        + (tilt_sig * math.tan(abs(ref.inclination))) ** 2
        + ref.extra_sigma**2
    )
    R = rpy2matrix(0.0, 0.0, d) @ tilt.enu_R_body
    note = head + f"; declination {math.degrees(ref.declination):.2f} deg ({ref.model}, {ref.year:.1f})"
    return Candidate("magnetometer", tilt.t_s, R, np.array([np.inf, np.inf, sig]), note), note


def _course_windows(
    inp: AlignmentInputs, track: GyroTrack, tilt: Candidate, opts: AlignOptions, t_ref: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None:
    """Per non-overlapping window of ``course_fit_s``: mid time, course - body yaw, its 1-sigma, speed.

    Only the fixes within ``course_window_s`` (plus one window) of the alignment epoch ``t_ref``.

    With a GNSS velocity stream each epoch's course is compared with the gyro-carried body yaw at
    that epoch and the window's value is their weighted circular mean (weights speed^2 / sigma_v^2);
    without one the window's velocity is a weighted least-squares line through its positions, its
    course compared with the mean body yaw over the window (a constant turn keeps the chord parallel
    to the mid-window heading). The 1-sigma is the cross-track velocity sigma over the speed. Windows
    slower than ``course_min_speed`` or than five sigmas of their own speed are dropped.
    """
    t = inp.gnss_t_s
    if t is None or inp.gnss_enu_p is None:
        return None
    p = np.asarray(inp.gnss_enu_p, float)[:, :2]
    sp = inp.gnss_sigma_p
    s2 = (
        np.full(len(t), 1.0)
        if sp is None
        else np.nan_to_num(np.mean(np.asarray(sp, float)[:, :2] ** 2, axis=1), nan=1.0, posinf=1e6)
    )
    v = inp.gnss_enu_v
    sv = inp.gnss_sigma_v
    ok = (t >= inp.t_s[0]) & (t <= inp.t_s[-1]) & np.isfinite(p).all(axis=1) & (s2 > 0)
    ok &= np.abs(t - t_ref) <= opts.course_window_s + opts.course_fit_s
    if v is not None:
        ok &= np.isfinite(np.asarray(v, float)[:, :2]).all(axis=1)
    idx = np.flatnonzero(ok)
    if len(idx) < 3:
        return None
    R_t = track.carry(tilt.enu_R_body, tilt.t_s, t[idx], inp.omega_ie_enu)
    yaw = np.unwrap(np.arctan2(R_t[:, 1, 0], R_t[:, 0, 0]))
    edges = np.arange(t[idx[0]], t[idx[-1]] + opts.course_fit_s, opts.course_fit_s)
    which = np.searchsorted(edges, t[idx], side="right") - 1
    out: list[tuple[float, float, float, float]] = []
    for w in np.unique(which):
        m = np.flatnonzero(which == w)
        if len(m) < 3:
            continue
        tt = t[idx[m]]
        if v is not None:
            vv = np.asarray(v, float)[idx[m], :2]
            var = (
                np.full(len(m), 0.1**2)
                if sv is None
                else np.nan_to_num(np.mean(np.asarray(sv, float)[idx[m], :2] ** 2, axis=1), nan=1.0)
            )
            speed_j = np.hypot(vv[:, 0], vv[:, 1])
            wj = speed_j**2 / np.maximum(var, 1e-12)
            if wj.sum() <= 0:
                continue
            d, _ = circmean(np.arctan2(vv[:, 1], vv[:, 0]) - yaw[m], wj)
            speed = float(np.mean(speed_j))
            sig_v = float(np.sqrt(1.0 / np.sum(1.0 / np.maximum(var, 1e-12))))
            sig = float(1.0 / np.sqrt(wj.sum()))
        else:
            wj = 1.0 / s2[idx[m]]
            tc = float(np.sum(wj * tt) / wj.sum())
            stt = float(np.sum(wj * (tt - tc) ** 2))
            if stt <= 0:
                continue
            pc = np.sum(wj[:, None] * p[idx[m]], axis=0) / wj.sum()
            vel = np.sum((wj * (tt - tc))[:, None] * (p[idx[m]] - pc), axis=0) / stt
            speed = float(np.hypot(vel[0], vel[1]))
            sig_v = float(np.sqrt(1.0 / stt))
            if speed <= 0:
                continue
            yaw_mid, _ = circmean(yaw[m], wj)
            d = float(wrap_angle(np.arctan2(vel[1], vel[0]) - yaw_mid))
            sig = sig_v / speed
        if speed < max(opts.course_min_speed, 5.0 * sig_v):
            continue
        out.append((float(np.mean(tt)), float(d), float(sig), speed))
    if not out:
        return None
    a = np.array(out)
    return a[:, 0], a[:, 1], a[:, 2], a[:, 3]


def course_candidate(
    inp: AlignmentInputs, track: GyroTrack, tilt: Candidate, opts: AlignOptions, *, at_end: bool
) -> tuple[Candidate | None, str]:
    """GNSS course as the heading, only for vehicles that move nose-first (fixed wing, ground).

    The course comes from windows of ``course_fit_s`` (:func:`_course_windows`), so a vehicle that
    crawls with metre-level fixes (a ground robot at 1 m/s, 0.9 m fixes) still gives one. Windows
    are taken from the alignment epoch on, as long as adding one lowers the 1-sigma: the windows'
    combined sigma (inflated when they scatter more than it predicts: reversing, skidding) and the
    gyro drift over the carry from the windows back to the alignment epoch.
    """
    kind = inp.hints.vehicle
    if kind not in (VehicleKind.FIXED_WING, VehicleKind.GROUND):
        return None, ""
    if inp.gnss_t_s is None:
        return None, "gnss course: no GNSS"
    t_ref = float(inp.t_s[-1] if at_end else inp.t_s[0])
    wins = _course_windows(inp, track, tilt, opts, t_ref)
    if wins is None:
        return None, (
            f"gnss course: no {opts.course_fit_s:g} s stretch of the track faster than "
            f"{opts.course_min_speed:g} m/s and five sigmas of its own speed"
        )
    tm, d, sig, speed = wins
    order = np.argsort(np.abs(tm - t_ref))
    order = order[np.abs(tm[order] - t_ref) <= opts.course_window_s]
    if not len(order):
        return None, f"gnss course: not under way within {opts.course_window_s:g} s of the alignment epoch"
    best: tuple[float, float, int, float] | None = None  # sigma, mean, windows used, scatter
    for k in range(1, len(order) + 1):
        sel = order[:k]
        w = 1.0 / sig[sel] ** 2
        m, _ = circmean(d[sel], w)
        s_meas = float(np.sqrt(1.0 / w.sum()))
        chi2 = float(np.sum(w * wrap_angle(d[sel] - m) ** 2) / (k - 1)) if k > 1 else 1.0
        s_meas *= math.sqrt(max(chi2, 1.0))
        dt = float(np.sum(w * np.abs(tm[sel] - t_ref)) / w.sum())
        s_tot = math.hypot(s_meas, inp.carry_drift(dt))
        if best is None or s_tot < best[0]:
            best = (s_tot, m, k, chi2)
    assert best is not None
    s_tot, m, k, chi2 = best
    floor = opts.course_sigma_ground_deg if kind is VehicleKind.GROUND else opts.course_sigma_fixed_wing_deg
    sigma = max(s_tot, floor * DEG)
    R = rpy2matrix(0.0, 0.0, m) @ tilt.enu_R_body
    note = (
        f"gnss course ({kind.value}): {k} window(s) of {opts.course_fit_s:g} s, "
        f"{float(np.min(speed[order[:k]])):.1f}-{float(np.max(speed[order[:k]])):.1f} m/s, "
        f"scatter {math.sqrt(max(chi2, 0.0)):.1f} of its sigma, 1-sigma {math.degrees(sigma):.2f} deg"
    )
    return Candidate("gnss course", tilt.t_s, R, np.array([np.inf, np.inf, sigma]), note), note
