# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""IMU preparation (rig applied) and gtsam preintegration between keyframes.

A raw sample stamped ``t[k]`` covers ``(t[k-1], t[k]]`` (CSV contract). A keyframe that falls
inside an interval splits it: both parts use the same sample, which is exact for an IMU that
reports interval averages. Logs whose samples are instantaneous (ROS, MCAP, DataFlash:
:class:`fgnav.core.streams.ImuStamp`) are turned into that form by :func:`prepare_imu`: a sample
at ``t[k]`` is taken as the average over the interval centred on it, which ends half a sample
later (midpoint rule).

IMU gaps (issue 16): an interval longer than :data:`GAP_FACTOR` median intervals is a gap. The
bridge interpolates linearly between the 0.2 s means on either side of the gap, but the motion
during the gap is unknown: the preintegration adds, for the pieces inside a gap of length
``D``, a covariance ``sigma_f^2 D`` to the accelerometer and ``sigma_w^2 D`` to the gyro noise,
so the velocity and attitude increments over the gap get the variance ``(sigma D)^2``. That
variance is the bridge's own error measured on the record (:func:`_bridge_errors`): every stretch
of length ``D`` of intact samples within :data:`GAP_CONTEXT_GAPS` gap lengths (and
:data:`GAP_CONTEXT_S`) on either side is bridged the same way, and the RMS per axis of the
difference between its integrated samples and the integrated bridge is ``sigma D`` (plus the
white noise of a 0.2 s mean). A 10 s gap over a turn thus gets the attitude uncertainty of the
turns nearby, and a 0.1 s gap only what 0.1 s of that motion holds. With too little intact data
around (fewer than :data:`GAP_MIN_WINDOWS` stretches), the spread of the 0.2 s means within
:data:`GAP_CONTEXT_S` and half the jump across the gap, added in quadrature, are taken instead.
The rotation-compensation term uses the nominal interval, not the gap's.

Accelerometer saturation (issue 16): a sensor driven past its range reports its range value, so
a shock reads as a flat top at the axis's extreme. Samples at an axis's maximum (or minimum)
that lies beyond :data:`CLIP_MIN_M_S2` and is reached by at least :data:`CLIP_MIN_SAMPLES`
samples are clipped; clipped samples closer than :data:`CLIP_MERGE_S` form a span, and each span
is removed and bridged as a gap (the specific force beyond the range is unknown, and a clipped
vibration is not zero-mean: left in, it integrates into a velocity error the covariance does not
know).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import gtsam
import numpy as np

from fgnav import progress
from fgnav._typing import Array3, FloatArray, Vec3
from fgnav.core.masks import true_runs
from fgnav.core.streams import FlightStreams, ImuStamp
from fgnav.frames import earth_rate_enu, normal_gravity
from fgnav.io.flight import Flight
from fgnav.ppk.strapdown import cross_rows
from fgnav.rig import Rig

logger = logging.getLogger(__name__)

CLIP_MIN_M_S2 = 2.0 * 9.80665
"""An axis's extreme below this is not taken for a saturation (a flat top of a quantized log) [m/s^2]."""

CLIP_MIN_SAMPLES = 3
"""Samples at an axis's extreme needed to call it a saturation."""

CLIP_MERGE_S = 0.25
"""Clipped samples closer than this form one span (removed and bridged as a gap) [s]."""

GAP_FACTOR = 5.0
"""An IMU interval longer than this many median intervals is a gap."""
GAP_CONTEXT_S = 2.0
"""Seconds of IMU data on each side of a gap, beyond its own length multiples, that set the unknown motion in it."""
GAP_CONTEXT_GAPS = 3.0
"""Gap lengths of IMU data on each side of a gap whose stretches measure the bridge's error (:func:`_bridge_errors`)."""
GAP_MIN_WINDOWS = 4
"""Fewest stretches of intact data around a gap for the measured bridge error (else the local spread)."""
GAP_BLOCK_S = 0.2
"""Block length [s] whose means measure that spread (the white noise averages out)."""


@dataclass(frozen=True)
class ImuSamples:
    """Calibrated IMU samples in the body frame.

    Attributes:
        t_s: (N,) interval-end stamps in the flight time base (rig time offset applied) [s].
        accel_body: (N, 3) specific force, eq. 1 applied and rotated into FLU [m/s^2].
        gyro_body: (N, 3) angular rate, eq. 2 applied, FLU [rad/s].
        gap_accel_sigma: (N, 3) 1-sigma of the unknown specific-force deviation over the interval
            of each sample [m/s^2]: zero except for samples that end a gap (module docstring).
        gap_gyro_sigma: (N, 3) the same for the angular rate [rad/s].
        gap_length_s: (N,) length of the gap a bridged sample belongs to (0 elsewhere) [s].
    """

    t_s: FloatArray
    accel_body: Array3
    gyro_body: Array3
    gap_accel_sigma: Array3 | None = None
    gap_gyro_sigma: Array3 | None = None
    gap_length_s: FloatArray | None = None

    @property
    def gaps(self) -> np.ndarray:
        """(N,) True for samples whose interval is a gap."""
        out = np.zeros(len(self.t_s), bool)
        for sigma in (self.gap_accel_sigma, self.gap_gyro_sigma):  # either may be given alone
            if sigma is not None:
                out |= np.asarray(sigma).any(axis=1)
        return out

    def interval_index(self, t: FloatArray) -> np.ndarray:
        """Index of the sample whose interval ``(t[k-1], t[k]]`` contains each time in ``t``."""
        return np.clip(np.searchsorted(self.t_s, t, side="left"), 0, len(self.t_s) - 1)


@dataclass(frozen=True)
class NavEnvironment:
    """Local gravity and Earth rate at the ENU origin.

    Attributes:
        origin: (lat [deg], lon [deg], h [m]).
        gravity: normal gravity magnitude [m/s^2].
        omega_ie_enu: Earth rate in ENU [rad/s] (zeros when the rig says the gyros do not sense it).
    """

    origin: tuple[float, float, float]
    gravity: float
    omega_ie_enu: Vec3

    @classmethod
    def at(cls, origin: tuple[float, float, float], *, earth_rotation: bool = True) -> NavEnvironment:
        """Environment at ``origin``."""
        lat = origin[0] * math.pi / 180.0
        w = earth_rate_enu(lat) if earth_rotation else np.zeros(3)
        return cls(origin=origin, gravity=normal_gravity(lat, origin[2]), omega_ie_enu=w)


def prepare_imu(flight: Flight | FlightStreams, rig: Rig, *, rotation_compensation: bool = True) -> ImuSamples:
    """Apply the rig's intrinsics, mounting and time offset to the flight's raw IMU stream.

    Args:
        flight: the flight.
        rig: the rig (IMU section).
        rotation_compensation: add the velocity rotation-compensation term ``1/2 dtheta x dv``
            of strapdown algorithms to the specific force. gtsam's preintegration rotates each
            sample's velocity increment with the attitude at the *start* of the interval; a
            sample is the average over an interval in which the body turns by ``dtheta``, so
            without this term a 0.1 rad/s turn at 100 Hz leaves about 5 mm/s of velocity error
            per 10 s (measured in the preintegration tests).
    """
    from fgnav.ppk.measurements import as_streams

    fs = as_streams(flight)
    acc, gyr = rig.imu.to_body(fs.imu.accel_imu, fs.imu.gyro_imu)
    t, nominal, keep = _kept_samples(fs, rig)
    if not keep.all():
        spans = true_runs(~keep)
        logger.warning(
            "IMU: accelerometer saturated (flat at its range) in %d span(s), %d samples (first t = %.3f-%.3f s); "
            "the spans are bridged as gaps, the covariance grown for the unknown specific force",
            len(spans),
            int((~keep).sum()),
            float(t[spans[0][0]]),
            float(t[spans[0][1] - 1]),
        )
        t, acc, gyr = t[keep], acc[keep], gyr[keep]
    dt = np.diff(t, prepend=t[0] - nominal)
    gap = dt > GAP_FACTOR * nominal
    if rotation_compensation:
        # a sample integrates over its own (nominal) interval; a gap is missing data, not a longer sample
        acc = acc + 0.5 * cross_rows(gyr * np.minimum(dt, nominal)[:, None], acc)
    sa = sw = gl = None
    if gap.any():
        t0 = t
        t, acc, gyr, sa, sw, gl = _bridge(t, acc, gyr, gap, rig, nominal)
        k = int(np.argmax(np.where(gap, dt, 0.0)))
        logger.warning(
            "IMU: %d gap(s) longer than %.0f median intervals (largest %.3f s, ending at t = %.3f s); bridged by "
            "interpolation, the covariance grown for the unknown motion",
            int(gap.sum()),
            GAP_FACTOR,
            float(dt[k]),
            float(t0[k]),
        )
    return ImuSamples(t_s=t, accel_body=acc, gyro_body=gyr, gap_accel_sigma=sa, gap_gyro_sigma=sw, gap_length_s=gl)


def gap_spans(imu: ImuSamples) -> tuple[tuple[float, float], ...]:
    """``(start, end)`` [s] of each bridged span: from the last sample before it to the one that ends it."""
    if imu.gap_accel_sigma is None and imu.gap_gyro_sigma is None:
        return ()
    t = imu.t_s
    return tuple((float(t[max(a - 1, 0)]), float(t[b - 1])) for a, b in true_runs(imu.gaps))


def gap_rotation_sigma(imu: ImuSamples, t0: float, t1: float) -> float:
    """1-sigma [rad] the IMU gaps between ``t0`` and ``t1`` add to a rotation carried by the gyros.

    Each gap of length ``D`` adds ``|sigma_w| D`` (the norm over the axes of the rate sigma that
    the preintegration gets for it; independent gaps add in quadrature).
    """
    if imu.gap_gyro_sigma is None or imu.gap_length_s is None:
        return 0.0
    lo, hi = min(t0, t1), max(t0, t1)
    inside = imu.gaps & (imu.t_s > lo) & (imu.t_s <= hi)
    var = 0.0
    for a, _ in true_runs(inside):
        var += float(np.sum(imu.gap_gyro_sigma[a] ** 2)) * float(imu.gap_length_s[a]) ** 2
    return math.sqrt(var)


def missing_spans(flight: Flight | FlightStreams, rig: Rig) -> list[tuple[float, float]]:
    """The spans [s] that :func:`prepare_imu` bridges: gaps between samples and saturated stretches.

    Each is ``(start, end)`` on the solver's time axis (IMU interval ends plus the rig's offset):
    from the last good sample before to the first good one after. Cheap (no bridging): the QC
    column ``imu_gap`` of :func:`fgnav.ppk.solve` is made from it.
    """
    from fgnav.ppk.measurements import as_streams

    fs = as_streams(flight)
    if len(fs.imu.stamp_ns) < 3:
        return []
    t, nominal, keep = _kept_samples(fs, rig)
    out = [(float(t[a - 1]), float(t[b])) for a, b in true_runs(~keep)]
    tk = t[keep]
    out += [(float(tk[k]), float(tk[k + 1])) for k in np.flatnonzero(np.diff(tk) > GAP_FACTOR * nominal)]
    return sorted(out)


def _kept_samples(fs: FlightStreams, rig: Rig) -> tuple[FloatArray, float, np.ndarray]:
    """Every sample's solver stamp, the nominal interval, and the samples kept (not clipped).

    The record's first and last samples are always kept: a removed span is bridged between samples.
    """
    t = interval_ends(fs.t_s(fs.imu.stamp_ns), fs.imu.stamp) + rig.imu.time_offset_s
    nominal = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    keep = ~clipped_spans(fs.imu.accel_imu, t)
    keep[0] = keep[-1] = True
    return t, nominal, keep


def clipped_spans(accel_raw: Array3, t_s: FloatArray) -> np.ndarray:
    """(N,) samples inside a span of accelerometer saturation (module docstring).

    Args:
        accel_raw: (N, 3) raw specific force in the IMU's axes [m/s^2].
        t_s: (N,) sample times [s].
    """
    a = np.asarray(accel_raw, float)
    n = len(a)
    hit = np.zeros(n, bool)
    if n < CLIP_MIN_SAMPLES:
        return hit
    with np.errstate(invalid="ignore"):
        for k in range(a.shape[1]):
            x = a[:, k]
            for ext in (np.nanmax(x), np.nanmin(x)):
                if not np.isfinite(ext) or abs(ext) < CLIP_MIN_M_S2:
                    continue
                at = x * np.sign(ext) >= abs(ext) * (1.0 - 1e-9)
                if int(at.sum()) >= CLIP_MIN_SAMPLES:
                    hit |= at
    out = np.zeros(n, bool)
    idx = np.flatnonzero(hit)
    if not len(idx):
        return out
    t = np.asarray(t_s, float)
    breaks = np.flatnonzero(np.diff(t[idx]) > CLIP_MERGE_S)
    for a0, a1 in zip(np.r_[0, breaks + 1], np.r_[breaks, len(idx) - 1], strict=True):
        out[idx[a0] : idx[a1] + 1] = True
    return out


def _bridge(
    t: FloatArray, acc: Array3, gyr: Array3, gap: np.ndarray, rig: Rig, nominal: float
) -> tuple[FloatArray, Array3, Array3, Array3, Array3, FloatArray]:
    """Fill each gap with samples at the nominal interval.

    They are interpolated linearly between the means of :data:`GAP_BLOCK_S` of samples on either
    side, and carry the gap's sigmas (:func:`_gap_sigmas`).
    """
    sa0, sw0 = _gap_sigmas(t, acc, gyr, gap, rig, nominal)
    block = max(1, int(round(GAP_BLOCK_S / nominal)))
    dt = np.diff(t, prepend=t[0])
    ts, accs, gyrs, sas, sws = [t], [acc], [gyr], [np.zeros_like(acc)], [np.zeros_like(gyr)]
    gls = [np.where(gap, dt, 0.0)]
    for k in np.flatnonzero(gap):
        if k == 0:
            continue
        n_fill = int(np.ceil((t[k] - t[k - 1]) / nominal)) - 1
        if n_fill < 1:
            continue
        tf = t[k - 1] + (np.arange(1, n_fill + 1) / (n_fill + 1)) * (t[k] - t[k - 1])
        w = ((tf - t[k - 1]) / (t[k] - t[k - 1]))[:, None]
        ts.append(tf)
        # interpolate between the means of a block on each side: single samples would carry their
        # white noise into every bridged sample
        a0, a1 = _edge_means(acc, int(k), block)
        w0, w1 = _edge_means(gyr, int(k), block)
        accs.append((1 - w) * a0 + w * a1)
        gyrs.append((1 - w) * w0 + w * w1)
        sas.append(np.tile(sa0[k], (n_fill, 1)))
        sws.append(np.tile(sw0[k], (n_fill, 1)))
        gls.append(np.full(n_fill, dt[k]))
    # the sample that ends the gap now covers one nominal interval, but it is the gap's too
    sa_k, sw_k = sas[0].copy(), sws[0].copy()
    sa_k[gap], sw_k[gap] = sa0[gap], sw0[gap]
    sas[0], sws[0] = sa_k, sw_k
    tt = np.concatenate(ts)
    order = np.argsort(tt, kind="stable")
    return (
        tt[order],
        np.concatenate(accs)[order],
        np.concatenate(gyrs)[order],
        np.concatenate(sas)[order],
        np.concatenate(sws)[order],
        np.concatenate(gls)[order],
    )


def _edge_means(x: Array3, k: int, block: int) -> tuple[Vec3, Vec3]:
    """Means of the ``block`` samples before gap sample ``k`` and of the ``block`` from ``k`` on."""
    return x[max(0, k - block) : k].mean(axis=0), x[k : k + block].mean(axis=0)


def _gap_sigmas(
    t: FloatArray, acc: Array3, gyr: Array3, gap: np.ndarray, rig: Rig, nominal: float
) -> tuple[Array3, Array3]:
    """Per-axis 1-sigma of the unknown specific force and rate during each gap (module docstring)."""
    sa = np.zeros((len(t), 3))
    sw = np.zeros((len(t), 3))
    block = max(1, int(round(GAP_BLOCK_S / nominal)))
    floor_a = rig.imu.accelerometer_noise_density / math.sqrt(nominal * block)
    floor_w = rig.imu.gyroscope_noise_density / math.sqrt(nominal * block)
    dt = np.diff(t, prepend=t[0] - nominal)
    both = np.hstack([acc, gyr])
    for k in np.flatnonzero(gap):
        if k == 0:
            continue
        D = float(t[k] - t[k - 1])
        reach = GAP_CONTEXT_GAPS * D + GAP_CONTEXT_S
        # t increases: each side is an index range (no scan of the whole record per gap)
        sides = (
            np.arange(np.searchsorted(t, t[k - 1] - reach), k),
            np.arange(k, np.searchsorted(t, t[k] + reach, side="right")),
        )
        # one pass over both sensors: the stretches and their blocks are the same
        parts = [_bridge_errors(t, dt, both, gap, idx, D, block) for idx in sides if len(idx)]
        err = np.concatenate(parts) if parts else np.zeros((0, 6))
        if len(err) >= GAP_MIN_WINDOWS:
            ms = np.mean(err**2, axis=0) / D**2
            sa[k], sw[k] = np.sqrt(ms[:3] + floor_a**2), np.sqrt(ms[3:] + floor_w**2)
            continue
        near = np.concatenate(sides)
        for out, x, floor in ((sa, acc, floor_a), (sw, gyr, floor_w)):
            # too little intact data around the gap: the spread of the motion next to it
            xs = x[near]
            nb = len(xs) // block
            means = xs[: nb * block].reshape(nb, block, 3).mean(axis=1) if nb > 1 else xs
            spread = means.std(axis=0) if len(means) > 1 else np.zeros(3)
            before, after = _edge_means(x, int(k), block)
            out[k] = np.sqrt(spread**2 + (0.5 * (after - before)) ** 2 + floor**2)
    return sa, sw


def _bridge_errors(
    t: FloatArray, dt: FloatArray, x: FloatArray, gap: np.ndarray, idx: np.ndarray, length_s: float, block: int
) -> FloatArray:
    """Errors of the gap bridge on intact stretches of the record (module docstring).

    Every stretch ``(t[i0], t[i1]]`` of about ``length_s`` among the contiguous samples ``idx``
    whose ``block`` samples on either side are intact too is bridged as :func:`_bridge` would:
    linearly between the mean of the block ending at ``i0`` and that of the block starting at
    ``i1``. Returns the integrated samples minus the integrated bridge, one row per stretch (at
    most 400, evenly spread), one column per column of ``x``.
    """
    lo, hi = int(idx[0]), int(idx[-1])
    if hi - lo < 2 * block + 1:
        return np.zeros((0, x.shape[1]))
    seg = slice(lo, hi + 1)
    ts, xs, bad = t[seg], x[seg], gap[seg].copy()
    bad[0] = False  # the first sample's interval lies before the stretch
    z = np.zeros((1, x.shape[1]))
    F = np.vstack([z, np.cumsum(xs * dt[seg][:, None], axis=0)])  # F[j]: integral up to ts[j-1]
    C = np.vstack([z, np.cumsum(xs, axis=0)])
    nbad = np.r_[0, np.cumsum(bad)]
    i0 = np.arange(block - 1, len(ts))
    i1 = np.searchsorted(ts, ts[i0] + length_s)
    ok = i1 + block <= len(ts)
    i0, i1 = i0[ok], i1[ok]
    ok = nbad[i1 + block] - nbad[i0 - block + 2] == 0  # no gap inside the stretch nor its blocks
    i0, i1 = i0[ok], i1[ok]
    if len(i0) > 400:
        pick = np.linspace(0, len(i0) - 1, 400).round().astype(int)
        i0, i1 = i0[pick], i1[pick]
    a0 = (C[i0 + 1] - C[i0 + 1 - block]) / block
    a1 = (C[i1 + block] - C[i1]) / block
    span = (ts[i1] - ts[i0])[:, None]
    err: FloatArray = (F[i1 + 1] - F[i0 + 1]) - span * 0.5 * (a0 + a1)
    return err


SMOOTH_HALF_WINDOW_S = 0.5
"""Half width of the window over which :func:`window_mean` averages the IMU for time-shift terms [s]."""


def window_mean(imu: ImuSamples, t: FloatArray, half_s: float = SMOOTH_HALF_WINDOW_S) -> tuple[Array3, Array3]:
    """Mean body specific force and rate (each (N, 3)) over ``[t - half_s, t + half_s]``.

    A time offset moves a prediction by up to a few tenths of a second with the IMU's specific
    force and rate; one sample of a navigation-grade-noise MEMS (0.8 m/s^2 per sample at 100 Hz)
    would put its noise into every shifted prediction, the window mean a twentieth of it.
    """
    t = np.asarray(t, float)
    ca = np.vstack([np.zeros((1, 3)), np.cumsum(imu.accel_body, axis=0)])
    cg = np.vstack([np.zeros((1, 3)), np.cumsum(imu.gyro_body, axis=0)])
    lo = np.clip(np.searchsorted(imu.t_s, t - half_s, side="left"), 0, len(imu.t_s) - 1)
    hi = np.clip(np.searchsorted(imu.t_s, t + half_s, side="right"), lo + 1, len(imu.t_s))
    n = (hi - lo)[:, None]
    return (ca[hi] - ca[lo]) / n, (cg[hi] - cg[lo]) / n


def interval_ends(t_s: FloatArray, stamp: ImuStamp) -> FloatArray:
    """Interval-end times [s] of samples stamped ``t_s`` with the meaning ``stamp``.

    Interval-end stamps are returned unchanged; an instantaneous sample at ``t[k]`` stands for the
    interval ``((t[k-1] + t[k]) / 2, (t[k] + t[k+1]) / 2]``, so its end is the midpoint to the next
    sample (the last one: half its preceding spacing later).
    """
    t = np.asarray(t_s, float)
    if stamp is ImuStamp.INTERVAL_END or len(t) < 2:
        return t
    half = 0.5 * np.diff(t)
    end: FloatArray = t + np.append(half, half[-1])
    return end


def preintegration_params(rig: Rig, env: NavEnvironment) -> gtsam.PreintegrationCombinedParams:
    """Gtsam parameters from the rig's noise model, local gravity and Earth rate."""
    p = gtsam.PreintegrationCombinedParams.MakeSharedU(env.gravity)
    imu = rig.imu
    p.setAccelerometerCovariance(np.eye(3) * imu.accelerometer_noise_density**2)
    p.setGyroscopeCovariance(np.eye(3) * imu.gyroscope_noise_density**2)
    p.setIntegrationCovariance(np.eye(3) * 1e-8)
    p.setBiasAccCovariance(np.eye(3) * imu.accelerometer_random_walk**2)
    p.setBiasOmegaCovariance(np.eye(3) * imu.gyroscope_random_walk**2)
    if np.any(env.omega_ie_enu):
        p.setOmegaCoriolis(np.asarray(env.omega_ie_enu, float))
    return p


def pieces(imu: ImuSamples, t_nodes: FloatArray) -> tuple[np.ndarray, FloatArray, np.ndarray]:
    """Split the IMU time line at the node times.

    Returns:
        ``(sample_index (M,), dt (M,), node_end (M,))``: for each piece the sample that covers
        it, its length [s], and the index of the node it ends at (-1 if it ends at a sample
        boundary inside a node interval).
    """
    t0, t1 = float(t_nodes[0]), float(t_nodes[-1])
    inner = imu.t_s[(imu.t_s > t0) & (imu.t_s < t1)]
    bounds = np.union1d(inner, t_nodes)
    dt = np.diff(bounds)
    ends = bounds[1:]
    idx = imu.interval_index(ends)
    node_pos = np.searchsorted(t_nodes, ends)
    is_node = (node_pos < len(t_nodes)) & (t_nodes[np.minimum(node_pos, len(t_nodes) - 1)] == ends)
    return idx, dt, np.where(is_node, node_pos, -1)


def preintegrate(
    imu: ImuSamples,
    t_nodes: FloatArray,
    params: gtsam.PreintegrationCombinedParams,
    bias: gtsam.imuBias.ConstantBias | None = None,
    *,
    gap_noise: bool = True,
) -> list[gtsam.PreintegratedCombinedMeasurements]:
    """Preintegrated measurements between consecutive nodes.

    Args:
        imu: calibrated samples; they must cover ``[t_nodes[0], t_nodes[-1]]``.
        t_nodes: (K,) strictly increasing node times [s].
        params: from :func:`preintegration_params`.
        bias: linearization point of the residual biases (default zero).
        gap_noise: add the covariance of the unknown motion in IMU gaps (module docstring); off
            for the noise components of :func:`fgnav.ppk.problem.noise.imu_components`, which
            hold the rig's densities alone.

    Returns:
        K-1 preintegrated measurements, element i from node i to node i+1.
    """
    bias = bias or gtsam.imuBias.ConstantBias()
    idx, dt, node_end = pieces(imu, t_nodes)
    acc, gyr = imu.accel_body, imu.gyro_body
    out: list[gtsam.PreintegratedCombinedMeasurements] = []
    gaps = imu.gaps
    if not gaps.any() or not gap_noise:
        pim = gtsam.PreintegratedCombinedMeasurements(params, bias)
        chunk = 1 << 15  # progress is reported per chunk of pieces: the loop itself stays bare
        with progress.task("preintegration", len(idx), unit="IMU pieces") as bar:
            for lo in range(0, len(idx), chunk):
                hi = min(lo + chunk, len(idx))
                for a, w, d, e in zip(
                    acc[idx[lo:hi]], gyr[idx[lo:hi]], dt[lo:hi].tolist(), node_end[lo:hi].tolist(), strict=True
                ):
                    if d > 0:
                        pim.integrateMeasurement(a, w, d)
                    if e >= 0:
                        out.append(pim)
                        pim = gtsam.PreintegratedCombinedMeasurements(params, bias)
                bar.advance(hi - lo)
        return out
    # a node interval that holds part of a gap gets its own params, whose noise grows for the gap's pieces
    assert imu.gap_accel_sigma is not None and imu.gap_gyro_sigma is not None and imu.gap_length_s is not None
    base_a, base_w = params.getAccelerometerCovariance(), params.getGyroscopeCovariance()
    length = imu.gap_length_s
    ends = np.flatnonzero(node_end >= 0)
    start = 0
    for stop in progress.track(ends.tolist(), "preintegration", total=len(ends), unit="node intervals"):
        ks = idx[start : stop + 1]
        p = params
        if gaps[ks].any():
            p = gtsam.PreintegrationCombinedParams.MakeSharedU(0.0)
            p.deserialize(params.serialize())
        pim = gtsam.PreintegratedCombinedMeasurements(p, bias)
        for k, d in zip(ks.tolist(), dt[start : stop + 1].tolist(), strict=True):
            if d <= 0:
                continue
            if p is not params:
                held = gaps[k]
                p.setAccelerometerCovariance(
                    base_a + np.diag(imu.gap_accel_sigma[k] ** 2 * length[k]) if held else base_a
                )
                p.setGyroscopeCovariance(base_w + np.diag(imu.gap_gyro_sigma[k] ** 2 * length[k]) if held else base_w)
            pim.integrateMeasurement(acc[k], gyr[k], d)
        out.append(pim)
        start = stop + 1
    return out
