# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
""":func:`align`: the initial attitude of a pass from every source the flight offers.

Roll and pitch (the tilt) and the heading are chosen separately, each from the candidate with the
smallest 1-sigma after carrying it with the gyros to the alignment epoch (the first IMU epoch, or
the last with ``at_end``); the rig's ``initial_attitude`` always wins when given (forward only).

Tilt candidates: levelling over a rest segment near that end (or over the whole log when it is
static), the log's own attitude, velocity matching (:mod:`fgnav.ppk.align.motion`), and as a last
resort the mean specific force over the first/last ``level_fallback_s`` with a 1-sigma from the
horizontal acceleration GNSS shows there.

Heading candidates, built on the chosen tilt: the rig, a dual-antenna GNSS heading, the log's
own attitude, the magnetometer (tilt-compensated, WMM declination, rejected when its norm or
inclination disagrees with the model), velocity matching, and the GNSS course only for a
``fixed_wing`` or ``ground`` vehicle. A static log never uses motion or course. Candidates that
disagree with the chosen one beyond three combined sigmas are named in the notes. Without any
heading the yaw is reported unobservable (``heading_observable`` False, 1-sigma
``unobservable_sigma``), which the solvers carry as a nearly flat prior instead of a fake value.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from fgnav.frames import matrix2rpy, rpy2matrix, wrap_angle
from fgnav.ppk.align.model import (
    DEG,
    Alignment,
    AlignmentInputs,
    AlignOptions,
    HeadingSource,
    TiltSource,
)
from fgnav.ppk.align.motion import GyroTrack, motion_alignment
from fgnav.ppk.align.sources import (
    Candidate,
    course_candidate,
    dual_antenna_candidate,
    levelling,
    log_attitude_candidate,
    mag_candidate,
    rig_candidate,
    with_yaw,
)
from fgnav.ppk.align.still import rest_segments, static_log
from fgnav.ppk.differencing import fix_velocities

logger = logging.getLogger(__name__)


def _gnss_velocity_or_differences(inp: AlignmentInputs) -> np.ndarray | None:
    if inp.gnss_t_s is None:
        return None
    if inp.gnss_enu_v is not None:
        return inp.gnss_enu_v
    if inp.gnss_enu_p is not None and len(inp.gnss_t_s) > 2:
        return fix_velocities(inp.gnss_t_s, inp.gnss_enu_p)  # NaN at an isolated fix: not slow, not used
    return None


def _log_heading_vs_course(inp: AlignmentInputs, min_speed: float = 0.5, window_s: float = 4.0) -> float | None:
    """Median (log attitude yaw - GNSS course) [rad] of a nose-first vehicle over the flight, or None.

    Only for ``ground`` and ``fixed_wing`` vehicles (their course is their heading, a crab angle or
    reversing aside), over the GNSS epochs faster than ``min_speed`` (course over ``window_s``);
    None with fewer than 20 such epochs or without an attitude stream.
    """
    from fgnav.rig import VehicleKind

    att = inp.attitude
    if (
        att is None
        or inp.hints.vehicle not in (VehicleKind.GROUND, VehicleKind.FIXED_WING)
        or inp.gnss_t_s is None
        or inp.gnss_enu_p is None
        or len(inp.gnss_t_s) < 20
    ):
        return None
    tg, p = inp.gnss_t_s, inp.gnss_enu_p
    k = np.searchsorted(tg, tg + window_s)
    ok = k < len(tg)
    d = p[k[ok], :2] - p[ok, :2]
    dt = tg[k[ok]] - tg[ok]
    fast = np.hypot(d[:, 0], d[:, 1]) / np.maximum(dt, 1e-6) > min_speed
    tm = 0.5 * (tg[k[ok]] + tg[ok])
    fast &= (tm >= att.t_s[0]) & (tm <= att.t_s[-1])
    if fast.sum() < 20:
        return None
    course = np.arctan2(d[fast, 1], d[fast, 0])
    yaw_log = np.arctan2(att.enu_R_body[:, 1, 0], att.enu_R_body[:, 0, 0])
    yaw = np.interp(tm[fast], att.t_s, np.unwrap(yaw_log))
    diff = wrap_angle(yaw - course)
    return float(np.arctan2(np.median(np.sin(diff)), np.median(np.cos(diff))))


def _carry(c: Candidate, track: GyroTrack, inp: AlignmentInputs, t_ref: float) -> Candidate:
    """The candidate at ``t_ref``, its 1-sigma grown by the gyro bias and noise over the carry."""
    dt = abs(t_ref - c.t_s)
    if dt == 0:
        return c
    R = track.carry(c.enu_R_body, c.t_s, np.array([t_ref]), inp.omega_ie_enu)[0]
    return Candidate(c.source, t_ref, R, np.hypot(c.sigma_rpy, inp.carry_drift(dt)), c.note)


def _window_acceleration(inp: AlignmentInputs, v: np.ndarray, lo: float, hi: float) -> float | None:
    """Horizontal acceleration over ``[lo, hi]`` from the GNSS velocities ``v`` there [m/s^2], or None.

    The larger of the net (first to last velocity) and the RMS over successive velocities at least
    1 s apart, each pair's noise variance taken off (receiver velocities: their sigmas; velocities
    differenced from fixes: twice the fixes' variance, a difference over 1 s). The RMS sees a
    manoeuvre whose acceleration reverses inside the span, where the net change is small while the
    body's mean specific force is far from the vertical. The differences' exact spans (0.8 s at
    5 Hz, 2 s at 1 Hz) were tried: they take off more at 5 Hz and left the averaged tilt's
    error/sigma RMS at 1.53 instead of 0.96 (``tests/ppk/test_align_manoeuvre.py``); the
    acceleration between velocities 1 s apart only approximates what the averaging misses.
    """
    assert inp.gnss_t_s is not None
    sel = np.flatnonzero((inp.gnss_t_s >= lo) & (inp.gnss_t_s <= hi) & np.isfinite(v).all(axis=1))
    if len(sel) < 2:
        return None
    tt, vv = inp.gnss_t_s[sel], v[sel, :2]
    if inp.gnss_enu_v is not None and inp.gnss_sigma_v is not None:
        var = np.sum(np.asarray(inp.gnss_sigma_v, float)[sel, :2] ** 2, axis=1)
    elif inp.gnss_sigma_p is not None:
        var = 2.0 * np.sum(np.asarray(inp.gnss_sigma_p, float)[sel, :2] ** 2, axis=1)
    else:
        var = np.zeros(len(sel))
    var = np.where(np.isfinite(var), var, 0.0)
    net = float(np.linalg.norm(vv[-1] - vv[0])) / max(float(tt[-1] - tt[0]), 1e-3)
    keep = [0]
    for k in range(1, len(tt)):
        if tt[k] - tt[keep[-1]] >= 1.0 - 1e-6:
            keep.append(k)
    if len(keep) < 2:
        return net
    kk = np.asarray(keep)
    dv2 = np.sum(np.diff(vv[kk], axis=0) ** 2, axis=1) - (var[kk[1:]] + var[kk[:-1]])
    rms = math.sqrt(float(np.mean(np.maximum(dv2, 0.0) / np.diff(tt[kk]) ** 2)))
    return max(net, rms)


def _fallback_tilt(inp: AlignmentInputs, opts: AlignOptions, v: np.ndarray | None, *, at_end: bool) -> Candidate:
    """Mean specific force over the first/last ``level_fallback_s``; 1-sigma from the GNSS velocities ``v`` there.

    The mean specific force is vertical only if the body does not accelerate; its 1-sigma takes
    the horizontal acceleration the GNSS shows around the span (:func:`_window_acceleration`, at
    least 2 deg; 5 deg without GNSS velocities there).
    """
    t = inp.t_s
    n = len(t)
    m = int(np.clip(round(opts.level_fallback_s / max(float(np.median(np.diff(t))), 1e-6)), 2, n))
    i0, i1 = (n - m, n) if at_end else (0, m)
    extra = 5.0 * DEG
    if v is not None and inp.gnss_t_s is not None:
        acc = _window_acceleration(inp, v, t[i0] - 1.0, t[i1 - 1] + 1.0)
        if acc is not None:
            extra = max(2.0 * DEG, math.atan2(acc, inp.gravity))
    c = levelling(t, inp.accel_body, i0, i1, inp, source=TiltSource.AVERAGED.value, extra_tilt=extra)
    return Candidate(c.source, c.t_s, c.enu_R_body, c.sigma_rpy, c.note + " (no rest: averaged)")


def align(inp: AlignmentInputs, *, at_end: bool = False, options: AlignOptions | None = None) -> Alignment:
    """Initial attitude at the first (``at_end``: last) IMU epoch from every available source.

    Args:
        inp: the flight's data (calibrated body-frame IMU, ENU GNSS, optional streams, rig hints).
        at_end: align at the end of the flight (the backward pass).
        options: tuning (defaults: :class:`AlignOptions`).

    Returns:
        The attitude with its 1-sigma, sources, static and observability flags and notes. A bench
        or parked log gives ``static`` True (tilt by levelling, heading from a source or flagged
        unobservable); no input makes it raise.
    """
    opts = options or AlignOptions()
    t = np.asarray(inp.t_s, float)
    t_ref = float(t[-1] if at_end else t[0])
    track = GyroTrack.build(t, inp.gyro_body, inp.accel_body)
    notes: list[str] = []
    v_g = _gnss_velocity_or_differences(inp)
    rest = rest_segments(
        t,
        inp.accel_body,
        inp.gyro_body,
        inp.gnss_t_s,
        v_g,
        accel_noise_density=inp.accel_noise_density,
        gyro_noise_density=inp.gyro_noise_density,
    )
    static = static_log(
        t,
        inp.gyro_body,
        inp.gnss_t_s,
        inp.gnss_enu_p,
        inp.gnss_sigma_p,
        inp.gnss_enu_v,
        rest=rest,
        max_rotation=opts.static_rotation_deg * DEG,
        max_speed=opts.static_speed,
    )

    # -- tilt ---------------------------------------------------------------------------------
    tilts: list[Candidate] = []
    still_span = None
    accel_std = float(np.linalg.norm(inp.accel_body.std(axis=0)))
    span = float(t[-1] - t[0])
    if static:
        i0, i1 = max(rest, key=lambda s: s[1] - s[0]) if rest else (0, len(t))
        if rest and (t[i1 - 1] - t[i0]) < 0.5 * span:
            i0, i1 = 0, len(t)
        tilts.append(levelling(t, inp.accel_body, i0, i1, inp, source=TiltSource.LEVELLING.value))
        still_span = (float(t[i0]), float(t[i1 - 1]))
        accel_std = float(np.linalg.norm(inp.accel_body[i0:i1].std(axis=0)))
        notes.append(f"static log: at rest throughout (levelling {t[i1 - 1] - t[i0]:.1f} s; zero-velocity updates)")
    elif rest:
        seg = rest[-1] if at_end else rest[0]
        near = (t[-1] - t[seg[1] - 1] < 0.2 * span) if at_end else (t[seg[0]] - t[0] < 0.2 * span)
        if near:
            i0, i1 = seg
            tilts.append(levelling(t, inp.accel_body, i0, i1, inp, source=TiltSource.LEVELLING.value))
            still_span = (float(t[i0]), float(t[i1 - 1]))
            accel_std = float(np.linalg.norm(inp.accel_body[i0:i1].std(axis=0)))
            notes.append(f"levelling: still {t[i1 - 1] - t[i0]:.1f} s from t={t[i0]:.2f} s")
    rig = rig_candidate(inp, float(t[0])) if not at_end else None
    log_att = log_attitude_candidate(inp, t_ref, opts)
    log_heading_ok = True
    off = _log_heading_vs_course(inp)
    if log_att is not None and off is not None and abs(off) > 20.0 * DEG:
        log_heading_ok = False
        notes.append(
            f"heading: the log's attitude is {math.degrees(off):+.0f} deg (median) off the GNSS course of this "
            "nose-first vehicle over the flight: its heading is not used (a frame or declination error in "
            "that stream); its roll/pitch are"
        )
        logger.warning("alignment: %s", notes[-1])
    if log_att is not None:
        tilts.append(Candidate(TiltSource.LOG_ATTITUDE.value, log_att.t_s, log_att.enu_R_body, log_att.sigma_rpy, ""))
    fit = None
    if not static:
        fit, note = motion_alignment(inp, track, opts, at_end=at_end)
        notes.append(note)
        if fit is not None:
            tilts.append(Candidate(TiltSource.MOTION.value, fit.t_s, fit.enu_R_body, fit.sigma_rpy, note))
    tilts.append(_fallback_tilt(inp, opts, v_g, at_end=at_end))
    carried = [_carry(c, track, inp, t_ref) for c in tilts]
    if rig is not None and np.isfinite(rig.sigma_rpy[:2]).all():
        tilt = Candidate(TiltSource.RIG.value, rig.t_s, rig.enu_R_body, rig.sigma_rpy, rig.note)
    else:
        tilt = min(carried, key=lambda c: float(np.mean(c.sigma_rpy[:2])))
    tilt_sig = np.asarray(tilt.sigma_rpy[:2], float)
    if tilt.source == TiltSource.AVERAGED.value:
        notes.append(tilt.note)

    # -- heading ------------------------------------------------------------------------------
    heads: list[tuple[str, float, float, str]] = []  # source, yaw at t_ref, sigma, note

    def add(c: Candidate | None) -> None:
        if c is None:
            return
        cc = _carry(c, track, inp, t_ref)
        heads.append((c.source, float(matrix2rpy(cc.enu_R_body)[2]), float(cc.sigma_rpy[2]), c.note))

    if rig is not None:
        add(Candidate(HeadingSource.RIG.value, rig.t_s, rig.enu_R_body, rig.sigma_rpy, rig.note))
    add(dual_antenna_candidate(inp, track, tilt, t_ref))
    if log_att is not None and log_heading_ok:
        add(Candidate(HeadingSource.LOG_ATTITUDE.value, log_att.t_s, log_att.enu_R_body, log_att.sigma_rpy, ""))
    mc, mnote = mag_candidate(inp, track, tilt, t_ref, opts)
    if mnote:
        notes.append(mnote)
    add(mc)
    if fit is not None and fit.observable:
        add(Candidate(HeadingSource.MOTION.value, fit.t_s, fit.enu_R_body, fit.sigma_rpy, ""))
    if not static:
        cc, cnote = course_candidate(inp, track, tilt, opts, at_end=at_end)
        if cnote:
            notes.append(cnote)
        add(cc)
    limit = opts.observable_sigma_deg * DEG
    usable = [h for h in heads if h[2] <= limit or h[0] == HeadingSource.RIG.value]
    observable = bool(usable)
    if rig is not None:
        chosen = next(h for h in heads if h[0] == HeadingSource.RIG.value)
    elif usable:
        chosen = min(usable, key=lambda h: h[2])
    else:
        chosen = (HeadingSource.NONE.value, float(matrix2rpy(tilt.enu_R_body)[2]), opts.unobservable_sigma, "")
    # the log's attitude and the magnetometer can carry a convention, declination or disturbance
    # error that their sigma does not show; the kinematic sources (velocity matching, the course of
    # a nose-first vehicle) cannot: when one of those disagrees beyond three combined sigmas, it wins
    if rig is None and chosen[0] in (HeadingSource.LOG_ATTITUDE.value, HeadingSource.MAGNETOMETER.value):
        kin = [h for h in usable if h[0] in (HeadingSource.MOTION.value, HeadingSource.GNSS_COURSE.value)]
        for h in sorted(kin, key=lambda h: h[2]):
            d = float(wrap_angle(h[1] - chosen[1]))
            if abs(d) > max(3.0 * math.hypot(h[2], chosen[2]), 2.0 * DEG):
                notes.append(
                    f"heading: {chosen[0]} rejected, {h[0]} disagrees by {math.degrees(d):+.1f} deg "
                    f"(1-sigma {math.degrees(h[2]):.1f}); check that stream's frame or declination"
                )
                logger.warning("alignment: %s", notes[-1])
                chosen = h
                break
    for h in heads:
        if h is chosen:
            continue
        d = float(wrap_angle(h[1] - chosen[1]))
        lim = 3.0 * math.hypot(h[2], chosen[2])
        verdict = "disagrees" if abs(d) > max(lim, 2.0 * DEG) else "agrees"
        notes.append(
            f"heading check: {h[0]} {verdict} with {chosen[0]} by {math.degrees(d):+.1f} deg "
            f"(1-sigma {math.degrees(h[2]):.1f})"
        )
        if verdict == "disagrees":
            logger.warning("alignment: %s", notes[-1])
    R0 = with_yaw(tilt.enu_R_body, chosen[1]) if observable else tilt.enu_R_body
    if not observable:
        # the best weak candidate (say velocity matching at 1 m/s, 1-sigma 11 deg) is still a far better
        # starting point for the solvers than 0: it is used as the initial value, not as information
        weak = min(heads, key=lambda h: h[2]) if heads else None
        guess = 0.0 if weak is None or weak[2] > 45.0 * DEG else weak[1]
        roll, pitch, _ = matrix2rpy(tilt.enu_R_body)
        R0 = rpy2matrix(float(roll), float(pitch), guess)
        start = (
            f"yaw {math.degrees(guess):.1f} deg (initial value from {weak[0]}, 1-sigma {math.degrees(weak[2]):.1f})"
            if weak is not None and guess != 0.0
            else "yaw 0"
        )
        notes.append(
            "heading: unobservable (no rig heading, dual antenna, log attitude or usable magnetometer, and no "
            "horizontal acceleration"
            + (" in a static log)" if static else ")")
            + f"; {start} with 1-sigma {math.degrees(opts.unobservable_sigma):.0f} deg"
        )
        logger.info("alignment: %s", notes[-1])  # in the solution's notes; the solvers warn if it matters
    sigma = np.array([tilt_sig[0], tilt_sig[1], chosen[2]], float)
    out = Alignment(
        t_s=t_ref,
        enu_R_body=R0,
        sigma_rpy=sigma,
        still_span_s=still_span,
        accel_std=accel_std,
        heading_from=chosen[0],
        notes=(),
        tilt_from=tilt.source,
        static=static,
        heading_observable=observable,
        motion_window_s=fit.window_s if fit is not None else None,
    )
    notes.insert(0, out.summary())
    logger.info("%s", notes[0])
    return Alignment(**{**out.__dict__, "notes": tuple(n for n in notes if n)})


STATIC_GRAPH_YAW_SIGMA = 0.05
"""Largest yaw 1-sigma [rad] handed to the solvers in a static log (numerical limit, see :func:`for_graph`)."""


def for_graph(al: Alignment) -> Alignment:
    """The alignment as the solvers' prior takes it: in a static log the yaw 1-sigma is capped.

    Nothing but the prior holds the yaw of a static log; with a prior much weaker than
    :data:`STATIC_GRAPH_YAW_SIGMA` the factor graphs' information matrices are numerically
    indeterminate. The yaw then stays at the aligned value (0 when unobservable), and the notes
    keep the honest figure.
    """
    if not al.static or al.sigma_rpy[2] <= STATIC_GRAPH_YAW_SIGMA:
        return al
    sig = np.array([al.sigma_rpy[0], al.sigma_rpy[1], STATIC_GRAPH_YAW_SIGMA])
    what = "unobservable" if not al.heading_observable else f"1-sigma {math.degrees(al.sigma_rpy[2]):.1f} deg"
    note = (
        f"static log: the solvers hold the yaw at {math.degrees(float(al.rpy[2])):.1f} deg with a "
        f"{math.degrees(STATIC_GRAPH_YAW_SIGMA):.1f} deg prior (numerical limit); the heading is {what}, "
        f"so std_yaw of the output is not a heading accuracy"
    )
    return Alignment(**{**al.__dict__, "sigma_rpy": sig, "notes": (*al.notes, note)})
