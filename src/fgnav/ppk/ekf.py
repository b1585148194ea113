# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Error-state EKF baseline (the ``ekf`` method); see ``docs/ekf.md``.

Forward filter over the flight: strapdown mechanization of every IMU piece
(:mod:`fgnav.ppk.strapdown`), the 15-state error covariance propagated once per step between
aiding epochs with the summed increments, and loosely coupled updates from the measurement
models shared with the factor graphs: GNSS position and velocity (lever arm), laser/radar range
and, separately, azimuth/elevation (eq. 6 sigmas, azimuth wrapped), ZUPT at rest (the batch
smoother's rule). Every update passes a chi-square gate on its innovation; rejections are
counted per stream. Output: the state after the updates at every step end (every aiding epoch,
plus fill epochs in gaps longer than ``max_step_s``), 1-sigma from ``P``.
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fgnav._blas import single_threaded
from fgnav._typing import Array3, FloatArray, Vec3
from fgnav.core.streams import FlightStreams
from fgnav.errors import SolverError
from fgnav.frames import matrix2rpy, rpy2matrix
from fgnav.io.flight import Flight
from fgnav.io.trajectory import Trajectory
from fgnav.models.gnss import GnssPositionModel, GnssVelocityModel
from fgnav.models.nhc import NonHolonomicModel
from fgnav.models.station import channel_jacobian
from fgnav.ppk.align import Alignment, propagate_attitude
from fgnav.ppk.align import align as align_alignment
from fgnav.ppk.align.inputs import inputs_from_solver
from fgnav.ppk.differencing import fix_differences
from fgnav.ppk.ekf_update import Block, GatedFilter, StreamGate, gnss_epoch_sigma, station_update
from fgnav.ppk.imu import ImuSamples, NavEnvironment, pieces, prepare_imu
from fgnav.ppk.measurements import Measurements, as_streams, collect
from fgnav.ppk.problem import bias_prior_sigma, zupt_nodes
from fgnav.ppk.problem.noise import NoiseScale, apply_noise_scale, check_factors, estimate_noise_scale, with_noise_scale
from fgnav.ppk.problem.options import ProblemOptions, check_positive
from fgnav.ppk.solution import Method, Solution
from fgnav.ppk.strapdown import (
    N_STATES,
    P_,
    TH_,
    V_,
    ImuNoise,
    InsState,
    Pieces,
    error_state_jacobian,
    error_transition,
    propagate,
)
from fgnav.ppk.validate import check_inputs
from fgnav.rig import Rig

logger = logging.getLogger(__name__)

_GNSS = -1  # source id of the GNSS stream in the event table (stations use their track index)


@dataclass(frozen=True, kw_only=True)
class EkfOptions:
    """Options of the EKF baseline.

    Attributes:
        gate_probability: chi-square gate: an update is rejected when its normalized innovation
            squared exceeds the ``gate_probability`` quantile for its dimension (None: no gating).
        reopen_gate_s: if a stream has rejected everything for this long, its next measurement
            is accepted without gating (recovery from a wrong state) [s].
        max_step_s: longest covariance step; gaps in the aiding get fill epochs [s].
        zupt: zero-velocity updates at rest (rule of :func:`fgnav.ppk.problem.zupt_nodes`).
        zupt_sigma: their 1-sigma [m/s].
        min_attitude_sigma: floor of the initial attitude 1-sigma from the alignment [rad].
        initial_velocity_sigma: initial velocity 1-sigma when GNSS has no velocity and no two fixes
            around the start give one (:func:`fix_velocity`) [m/s].
        consider_calibration: carry the stations' calibration leftovers (the rig's ``bias_sigma``
            and ``scale_sigma``) as consider parameters (Schmidt-Kalman): not estimated, but their
            covariance weights every station update and stays in the reported sigmas.
        noise_estimation: estimate per-group sigma multipliers from the flight first (the factor
            graph's variance component estimation, :mod:`fgnav.ppk.problem.noise`) and filter
            with them; ignored when ``noise_scale`` is given.
        noise_scale: sigma multipliers to apply (group -> factor), or None.
        noise_estimation_span_s: estimate them from the first this many seconds (None: all;
            :class:`fgnav.ppk.problem.options.ProblemOptions`).
        nonholonomic: the non-holonomic constraint of a wheeled vehicle at every epoch
            (``rig.nonholonomic``; None: as the rig says, on for ``vehicle: ground``).
        auto_time_offset: test the post-fit residuals for a sensor clock offset and, where one is
            significant, filter again with the offsets a batch solve estimates
            (:mod:`fgnav.ppk.clock`; :func:`fgnav.ppk.solve` only).
        gap_check: check the sigmas in the aiding gaps by simulated outages and scale their
            growth where they are too small (:mod:`fgnav.ppk.gap_check`; :func:`fgnav.ppk.solve` only).
        heading_bank: start from a bank of heading hypotheses (:func:`heading_bank`) when the
            heading is unobservable at the start: None (default) where no re-alignment at the
            first horizontal acceleration finds it, True wherever it is unobservable at the start
            (not at rest), False never.
    """

    gate_probability: float | None = 0.999
    reopen_gate_s: float = 10.0
    max_step_s: float = 1.0
    zupt: bool = True
    zupt_sigma: float = 0.01
    min_attitude_sigma: float = 1e-3
    initial_velocity_sigma: float = 2.0
    consider_calibration: bool = True
    noise_estimation: bool = True
    noise_scale: Mapping[str, float] | None = None
    noise_estimation_span_s: float | None = 600.0
    nonholonomic: bool | None = None
    auto_time_offset: bool = True
    gap_check: bool = True
    heading_bank: bool | None = None

    def __post_init__(self) -> None:
        check_factors(self.noise_scale, where="EkfOptions.noise_scale")
        check_positive(
            self, "reopen_gate_s", "max_step_s", "zupt_sigma", "min_attitude_sigma", "initial_velocity_sigma"
        )
        p = self.gate_probability
        if p is not None and not 0.0 < p < 1.0:
            raise SolverError(f"EkfOptions.gate_probability: expected a probability in (0, 1) or None, found {p!r}")


def _events(meas: Measurements, t_lo: float, t_hi: float) -> tuple[FloatArray, list[list[tuple[int, int]]]]:
    """Collect the unique aiding epochs in ``(t_lo, t_hi]`` and each epoch's (source, row) pairs."""
    srcs, rows, ts = [], [], []
    if meas.gnss is not None:
        ts.append(meas.gnss.t_s)
        srcs.append(np.full(len(meas.gnss.t_s), _GNSS))
        rows.append(np.arange(len(meas.gnss.t_s)))
    for k, tr in enumerate(meas.tracks):
        ts.append(tr.t_s)
        srcs.append(np.full(len(tr.t_s), k))
        rows.append(np.arange(len(tr.t_s)))
    t = np.concatenate(ts)
    src = np.concatenate(srcs)
    row = np.concatenate(rows)
    keep = (t > t_lo) & (t <= t_hi)
    t, src, row = t[keep], src[keep], row[keep]
    order = np.lexsort((src, t))  # GNSS (-1) first within an epoch
    t, src, row = t[order], src[order], row[order]
    epochs, inverse = np.unique(t, return_inverse=True)
    per: list[list[tuple[int, int]]] = [[] for _ in epochs]
    for i, s, r in zip(inverse.tolist(), src.tolist(), row.tolist(), strict=True):
        per[i].append((s, r))
    return epochs, per


def fix_velocity(
    t_s: FloatArray,
    enu_p: Array3,
    sigma_p: Array3,
    j: int,
    imu: ImuSamples,
    gravity: float,
    min_accel: float = 0.5,
) -> tuple[Vec3, Vec3] | None:
    """Velocity at fix ``j`` differenced from the fixes around it, and its 1-sigma per axis.

    The difference is the factor graphs' (:func:`fgnav.ppk.differencing.fix_differences`, about 1 s). Its
    sigma holds the two fixes' noise over the span and the velocity change between fix ``j`` and
    the span, ``a_h * (|t_mid - t_j| + span / 2)``, with the IMU's horizontal acceleration over the
    span ``a_h = sqrt(mean |f|^2 - g^2)`` (an acceleration perpendicular to gravity adds ``a_h^2``
    to ``|f|^2``), at least ``min_accel``. None for an isolated fix.
    """
    v, a_of, b_of = fix_differences(t_s, enu_p)
    a, b = int(a_of[j]), int(b_of[j])
    if a < 0:
        return None
    span = float(t_s[b] - t_s[a])
    f = imu.accel_body[np.searchsorted(imu.t_s, t_s[a]) : np.searchsorted(imu.t_s, t_s[b], side="right")]
    f2 = float(np.mean(np.sum(f**2, axis=1))) if len(f) else gravity**2
    a_h = max(min_accel, math.sqrt(max(f2 - gravity**2, 0.0)))
    lag = abs(0.5 * (t_s[a] + t_s[b]) - t_s[j]) + 0.5 * span
    return v[j], np.hypot(np.hypot(sigma_p[a], sigma_p[b]) / span, a_h * lag)


def _initial(
    imu: ImuSamples, meas: Measurements, rig: Rig, env: NavEnvironment, opts: EkfOptions
) -> tuple[float, InsState, FloatArray, Alignment]:
    """Start epoch (first GNSS fix), state, covariance and the coarse alignment they start from."""
    g = meas.gnss
    if g is None or not len(g.t_s):
        raise SolverError("ekf: the flight has no GNSS fix to start from")
    j0 = int(np.searchsorted(g.t_s, imu.t_s[0], side="right"))
    if j0 >= len(g.t_s):
        raise SolverError("ekf: no GNSS fix inside the IMU record")
    t0 = float(g.t_s[j0])
    t_aid = meas.aiding_times()
    if not ((t_aid > t0) & (t_aid <= imu.t_s[-1])).any():
        raise SolverError("ekf: no aiding measurement after the first GNSS fix")
    # the EKF takes the alignment as it is: the static-log yaw cap of the graphs (for_graph) is a
    # numerical limit of their information matrices, which the filter does not have
    align = align_alignment(inputs_from_solver(imu, meas, rig, env), at_end=False)
    R0 = propagate_attitude(imu.t_s, imu.gyro_body, align.t_s, t0, align.enu_R_body, env.omega_ie_enu)
    lever = np.array(rig.gnss.lever_arm, float)
    p0 = g.enu_p[j0] - R0 @ lever
    sig_v = np.full(3, opts.initial_velocity_sigma)
    v0 = np.zeros(3)
    if g.enu_v is None:  # a moving start without GNSS velocity: the fixes around it, differenced
        diff = fix_velocity(g.t_s, g.enu_p, gnss_epoch_sigma(g), j0, imu, env.gravity)
        if diff is not None:
            v0, sig_v = diff
    if g.enu_v is not None and g.sigma_v is not None:
        w_nb = imu.gyro_body[imu.interval_index(np.array([t0]))[0]] - R0.T @ env.omega_ie_enu
        v0 = g.enu_v[j0] - R0 @ np.cross(w_nb, lever)
        sig_v = g.sigma_v[j0]
    sig_a = np.maximum(np.asarray(align.sigma_rpy, float), opts.min_attitude_sigma)
    P0: FloatArray = np.diag(
        np.concatenate(
            [
                gnss_epoch_sigma(g)[j0],
                sig_v,
                sig_a,
                bias_prior_sigma(rig, env),
            ]
        )
        ** 2
    )
    x0 = InsState.at(p0, v0, R0)
    return t0, x0, P0, align


@single_threaded
def solve_ekf(flight: Flight | FlightStreams, rig: Rig, options: EkfOptions | None = None) -> Solution:
    """Filter the flight forward with the error-state EKF.

    Args:
        flight: the flight (raw IMU; the rig is applied here).
        rig: the sensor rig.
        options: EKF options (None: defaults).

    Returns:
        The solution at every step end (aiding epochs and fill epochs), with 1-sigma from the
        covariance, timings and per-stream counts of used/rejected updates.

    Raises:
        SolverError: if the flight has no GNSS to start from or no aiding inside the IMU record.
    """
    opts = options or EkfOptions()
    timings: dict[str, float] = {}
    t_start = time.perf_counter()
    streams = as_streams(flight)
    check_inputs(streams, rig)
    imu = prepare_imu(streams, rig, rotation_compensation=False)  # the mechanization compensates per piece
    meas = collect(streams, rig)
    ns: NoiseScale | None = None
    if opts.noise_scale is not None:
        ns = NoiseScale(factors=dict(opts.noise_scale), notes=("noise scale: given in the options",))
    elif opts.noise_estimation:
        t_ns = time.perf_counter()
        ns = estimate_noise_scale(
            streams,
            rig,
            ProblemOptions(
                zupt=opts.zupt,
                zupt_sigma=opts.zupt_sigma,
                noise_estimation_span_s=opts.noise_estimation_span_s,
                nonholonomic=opts.nonholonomic,
            ),
        )
        timings["noise_estimation"] = time.perf_counter() - t_ns
    rig, meas = apply_noise_scale(rig, meas, ns.factors if ns is not None else None)
    env = NavEnvironment.at(meas.origin, earth_rotation=rig.imu.earth_rotation)
    timings["load"] = time.perf_counter() - t_start - timings.get("noise_estimation", 0.0)

    t1 = time.perf_counter()
    t0, x0, P0, al = _initial(imu, meas, rig, env, opts)
    align_notes = al.notes
    t_heading = math.inf if not al.heading_observable else -math.inf
    if not al.heading_observable:
        t_heading = first_horizontal_acceleration(meas)
        realign = None
        if al.static or not math.isfinite(t_heading):
            align_notes = (*align_notes, "ekf: heading unobservable throughout (a consider state: its sigma is kept)")
        else:
            realign = _realignment(imu, meas, rig, env, t_heading)
            what = (
                f"re-aligned there by {realign.heading_from} (1-sigma {math.degrees(realign.sigma_rpy[2]):.1f} deg)"
                if realign is not None
                else "no re-alignment found the heading"
            )
            align_notes = (
                *align_notes,
                f"ekf: heading held as a consider state until the first horizontal acceleration (t={t_heading:.2f} s); "
                + what,
            )
    epochs, per_epoch = _events(meas, t0, float(imu.t_s[-1]))
    if not len(epochs):
        raise SolverError("ekf: no aiding measurement after the first GNSS fix")
    nodes = np.concatenate([[t0], epochs])
    gaps = np.flatnonzero(np.diff(nodes) > opts.max_step_s)
    if len(gaps):
        fills = [
            np.linspace(
                nodes[i],
                nodes[i + 1],
                int(np.ceil((nodes[i + 1] - nodes[i]) / opts.max_step_s)) + 1,
            )[1:-1]
            for i in gaps
        ]
        nodes = np.unique(np.concatenate([nodes, *fills]))
    node_events: list[list[tuple[int, int]]] = [[] for _ in nodes]
    for e, lst in zip(np.searchsorted(nodes, epochs).tolist(), per_epoch, strict=True):
        node_events[e] = lst
    idx, dt, node_end = pieces(imu, nodes)
    ends = np.flatnonzero(node_end >= 0)
    starts = np.concatenate([[0], ends[:-1] + 1])
    zupt = np.zeros(len(nodes), bool)
    if opts.zupt:
        zupt[zupt_nodes(imu, nodes, rig, meas)] = True
    timings["setup"] = time.perf_counter() - t1

    t2 = time.perf_counter()
    tl = _Timeline(nodes, node_events, idx, dt, starts, ends, zupt)
    bank: HeadingBank | None = None
    if (
        not al.heading_observable
        and math.isfinite(t_heading)
        and opts.heading_bank is not False
        and (realign is None or opts.heading_bank)
    ):
        # nothing gives the heading: a bank of filters, one per heading sector, scored on the
        # aiding they see until HEADING_BANK_SCORE_S after the first horizontal acceleration
        bank = heading_bank(
            functools.partial(_run, imu, meas, rig, env, opts, score=True), x0, P0, tl, t_heading + HEADING_BANK_SCORE_S
        )
        align_notes = (*align_notes, bank.text())
        if bank.decided:
            logger.info("%s", bank.text())
            x0, P0 = with_heading(x0, P0, bank.yaw, bank.sigma)
            t_heading, realign = -math.inf, None
        else:  # the filter goes on as without the bank
            logger.warning("%s", bank.text())
    out, diag = _run(imu, meas, rig, env, opts, x0, P0, tl, t_heading, realign if not al.heading_observable else None)
    if bank is not None:
        diag["heading_bank"] = {"yaw_deg": math.degrees(bank.yaw), "margin": bank.margin, "decided": bank.decided}
    timings["filter"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t_start
    lost = lost_aiding(diag, opts.reopen_gate_s)
    diag["lost_aiding"] = lost is not None
    if lost is not None:
        logger.warning("%s", lost)
    logger.info(
        "ekf: %d epochs in %.2f s; %s",
        len(nodes) - 1,
        timings["filter"],
        ", ".join(f"{k}={v}" for k, v in diag.items() if k.endswith("_rejected") and v),
    )
    keep = slice(1, None)  # the start epoch holds only the initializing fix: not output
    b = out["b"][keep]
    traj = Trajectory(
        t_s=nodes[keep],
        enu_p=out["p"][keep],
        enu_v=out["v"][keep],
        rpy=matrix2rpy(out["R"][keep]),
        origin=meas.origin,
        sigma_p=out["sp"][keep],
        sigma_v=out["sv"][keep],
        sigma_att=out["sa"][keep],
        extra={
            "bax": b[:, 0],
            "bay": b[:, 1],
            "baz": b[:, 2],
            "bgx": b[:, 3],
            "bgy": b[:, 4],
            "bgz": b[:, 5],
            "n_updates": out["n_upd"][keep],
        },
        meta={
            "method": Method.EKF.value,
            "options": _opts_text(opts),
            "notes": "; ".join(meas.notes + align_notes),
            # its own header line (as combined's separation_spans): readers test the key, not a note's text
            **({"lost_aiding": lost} if lost is not None else {}),
        },
    )
    return with_noise_scale(Solution(trajectory=traj, method=Method.EKF, timings_s=timings, diagnostics=diag), ns)


END_RUN_MIN_REJECTED = 3
"""Least number of consecutive rejections at the end of the record that count as lost aiding."""

END_RUN_MIN_S = 2.0
"""Least span of those rejections [s]."""


def lost_aiding(diag: Mapping[str, Any], reopen_gate_s: float) -> str | None:
    """One line naming the streams the gate had to force back in or that it rejected to the end, or None.

    A stream forced back in (``<stream>_forced``) rejected every measurement for ``reopen_gate_s``:
    the filter's state and its aiding disagreed far beyond the filter's covariance for that long.
    Either the state went wrong (its covariance then understates its error, before and after the
    forced update) or the aiding was faulty for that long; the filter cannot tell which, and its
    sigmas around those times are not to be trusted. A stream whose last
    :data:`END_RUN_MIN_REJECTED` or more measurements, over at least :data:`END_RUN_MIN_S`, were all
    rejected (``<stream>_rejected_to_end``) is the same disagreement cut short by the end of the
    record, where no forced update comes. An honest filter rejects about ``1 - gate_probability``
    of its measurements, about one in a thousand, so three in a row at random is a one in 10^9 event.
    """
    parts = []
    for key, n in diag.items():
        if not key.endswith("_forced") or not n:
            continue
        name = key[: -len("_forced")]
        used, rejected = int(diag.get(f"{name}_used", 0)), int(diag.get(f"{name}_rejected", 0))
        parts.append(
            f"{name} {n} time(s) ({rejected} of {used + rejected} rejected) forced back in after rejecting every "
            f"measurement for {reopen_gate_s:g} s"
        )
    for key, run in diag.items():
        if not key.endswith("_rejected_to_end"):
            continue
        t_from, t_last, n_run = run
        if n_run >= END_RUN_MIN_REJECTED and t_last - t_from >= END_RUN_MIN_S:
            name = key[: -len("_rejected_to_end")]
            parts.append(
                f"{name} rejected every measurement from t={t_from:.2f} s to the end "
                f"({n_run}, the last at t={t_last:.2f} s)"
            )
    if not parts:
        return None
    return (
        f"ekf: the filter lost its aiding: {'; '.join(parts)}; its sigmas understate its error around those "
        "times (a wrong state the gate kept out, or faulty aiding); the factor-graph methods (combined, batch) "
        "re-linearize the whole flight"
    )


@dataclass(frozen=True)
class _Timeline:
    """The filter's epochs and the IMU pieces between them.

    Attributes:
        nodes: (n,) output epochs (the start, every aiding epoch, fill epochs) [s].
        events: per epoch, the ``(source, row)`` aiding measurements there.
        piece_index: (M,) IMU sample of each piece.
        piece_dt: (M,) piece lengths [s].
        starts: (n-1,) first piece of each step.
        ends: (n-1,) last piece of each step.
        zupt: (n,) zero-velocity epochs.
    """

    nodes: FloatArray
    events: list[list[tuple[int, int]]]
    piece_index: np.ndarray
    piece_dt: FloatArray
    starts: np.ndarray
    ends: np.ndarray
    zupt: np.ndarray


@dataclass(frozen=True)
class ConsiderParameters:
    """The stations' calibration leftovers as consider parameters of the EKF (Schmidt-Kalman).

    Attributes:
        stations: station ids with stated sigmas, in the order of their blocks.
        cov: (6 S, 6 S) diagonal covariance (bias and scale of range, azimuth, elevation per station).
        column: per track index, the first column of its block (-1: none).
        raw: per track index, (N, 3) raw channel values (the scale columns).
    """

    stations: tuple[str, ...]
    cov: FloatArray
    column: tuple[int, ...]
    raw: tuple[FloatArray, ...]

    def jacobian(self, track: int, row: int) -> FloatArray | None:
        """(3, 6 S) consider Jacobian of one station epoch, or None for a station without sigmas."""
        c = self.column[track]
        if c < 0:
            return None
        Hc = np.zeros((3, len(self.cov)))
        Hc[:, c : c + 6] = channel_jacobian(self.raw[track][row][None])[0]
        return Hc


def consider_parameters(meas: Measurements) -> ConsiderParameters | None:
    """Consider parameters of the flight's stations whose rig channels state sigmas (None: none)."""
    ids: list[str] = []
    var: list[FloatArray] = []
    col: list[int] = []
    raws: list[FloatArray] = []
    for tr in meas.tracks:
        st = tr.station
        chans = (st.range, st.azimuth, st.elevation)
        sig = np.array([c.bias_sigma for c in chans] + [c.scale_sigma for c in chans])
        raws.append(np.column_stack([(tr.z[:, k] - c.bias) / c.scale for k, c in enumerate(chans)]))
        if not np.any(sig > 0):
            col.append(-1)
            continue
        col.append(6 * len(ids))
        ids.append(st.id)
        var.append(sig**2)
    if not ids:
        return None
    return ConsiderParameters(tuple(ids), np.diag(np.concatenate(var)), tuple(col), tuple(raws))


def _run(
    imu: ImuSamples,
    meas: Measurements,
    rig: Rig,
    env: NavEnvironment,
    opts: EkfOptions,
    x0: InsState,
    P0: FloatArray,
    tl: _Timeline,
    t_heading: float = -math.inf,
    realign: Any = None,
    *,
    score: bool = False,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run the filter loop: propagate to each node, apply its updates, record.

    Before ``t_heading`` (the heading unobservable) the heading is a consider state. With
    ``score`` the diagnostics hold ``nll``, the likelihood score of the gated innovations
    (:attr:`GatedFilter.nll`, for :func:`heading_bank`).
    """
    nodes, node_events, idx, dt, starts, ends, zupt = (
        tl.nodes,
        tl.events,
        tl.piece_index,
        tl.piece_dt,
        tl.starts,
        tl.ends,
        tl.zupt,
    )
    n = len(nodes)
    consider = consider_parameters(meas) if opts.consider_calibration else None
    flt = GatedFilter(
        x0,
        P0,
        gate_probability=opts.gate_probability,
        reopen_gate_s=opts.reopen_gate_s,
        consider_cov=None if consider is None else consider.cov,
        score=score,
    )
    noise = ImuNoise.from_densities(
        rig.imu.accelerometer_noise_density,
        rig.imu.gyroscope_noise_density,
        rig.imu.accelerometer_random_walk,
        rig.imu.gyroscope_random_walk,
    )
    pcs = Pieces.build(imu.accel_body[idx], imu.gyro_body[idx], dt)
    g = meas.gnss
    lever = np.array(rig.gnss.lever_arm, float)
    pos_model = GnssPositionModel(lever)
    gnss_R = gnss_gate = None
    if g is not None:
        gnss_R = g.sigma_p**2
        gnss_gate = gnss_epoch_sigma(g) ** 2
    use_nhc = rig.uses_nonholonomic if opts.nonholonomic is None else opts.nonholonomic
    nhc_lever = np.array(rig.nonholonomic.lever_arm, float)
    nhc_R = np.diag(np.array(rig.nonholonomic.sigma, float) ** 2)
    names = ["gnss_pos", "gnss_vel", "zupt", "nhc"] + [
        f"{tr.station_id}_{c}" for tr in meas.tracks for c in ("range", "angles")
    ]
    gates = {name: StreamGate(name) for name in names}
    w_ie = env.omega_ie_enu
    out: dict[str, Any] = {k: np.zeros((n, 3)) for k in ("p", "v", "sp", "sv", "sa")}
    out["R"] = np.tile(np.eye(3), (n, 1, 1))
    out["b"] = np.zeros((n, 6))
    out["n_upd"] = np.zeros(n, int)

    def record(i: int) -> None:
        x, P = flt.x, flt.P
        out["p"][i], out["v"][i], out["R"][i] = x.enu_p, x.enu_v, x.enu_R_body
        out["b"][i, :3], out["b"][i, 3:] = x.bias_acc, x.bias_gyro
        d = np.sqrt(np.diag(P))
        out["sp"][i], out["sv"][i], out["sa"][i] = d[P_], d[V_], d[TH_]

    for i in range(1, n):
        s, e = int(starts[i - 1]), int(ends[i - 1]) + 1
        R_a = flt.x.enu_R_body
        flt.x, inc = propagate(flt.x, pcs, s, e, gravity=env.gravity, omega_ie_enu=w_ie)
        Phi, Qd = error_transition(inc, R_a, flt.x.enu_R_body, w_ie, noise)
        flt.propagate(Phi, Qd)
        t = float(nodes[i])
        flt.consider_yaw = t < t_heading
        if realign is not None and t >= realign.t_s:
            # the heading found at the first horizontal acceleration, carried by the gyros to here
            R_al = propagate_attitude(imu.t_s, imu.gyro_body, realign.t_s, t, realign.enu_R_body, w_ie)
            flt.x, flt.P = with_heading(flt.x, flt.P, math.atan2(R_al[1, 0], R_al[0, 0]), float(realign.sigma_rpy[2]))
            realign = None
        used = 0
        for src, row in node_events[i]:
            x = flt.x
            if src == _GNSS:
                assert g is not None and gnss_R is not None and gnss_gate is not None
                with_vel = g.enu_v is not None and g.sigma_v is not None
                m = 6 if with_vel else 3
                H = np.zeros((m, N_STATES))
                r = np.empty(m)
                xs = x.nav
                lp = pos_model.linearize(xs)
                H[:3] = error_state_jacobian(lp.H[0])
                r[:3] = g.enu_p[row] - lp.z[0]
                Rm = np.zeros((m, m))
                Rm[:3, :3] = np.diag(gnss_R[row])
                blocks = [Block(slice(0, 3), gates["gnss_pos"], np.diag(gnss_gate[row]))]
                if with_vel:
                    assert g.enu_v is not None and g.sigma_v is not None
                    w_nb = pcs.gyro_body[e - 1] - x.bias_gyro - x.enu_R_body.T @ w_ie
                    lv = GnssVelocityModel(lever, w_nb[None]).linearize(xs)
                    H[3:] = error_state_jacobian(lv.H[0])
                    r[3:] = g.enu_v[row] - lv.z[0]
                    Rm[3:, 3:] = np.diag(g.sigma_v[row] ** 2)
                    blocks.append(Block(slice(3, 6), gates["gnss_vel"]))
                used += flt.update(t, r, H, Rm, blocks)
            else:
                tr = meas.tracks[src]
                Hc = consider.jacobian(src, row) if consider is not None else None
                used += station_update(flt, t, tr.station_id, tr.model, tr.z[row], tr.sigma[row], gates, Hc)
        if zupt[i]:
            H = np.zeros((3, N_STATES))
            H[:, V_] = np.eye(3)
            zupt_block = [Block(slice(0, 3), gates["zupt"], gated=False)]
            used += flt.update(t, -flt.x.enu_v, H, np.eye(3) * opts.zupt_sigma**2, zupt_block)
        elif use_nhc:
            x = flt.x
            w_nb = pcs.gyro_body[e - 1] - x.bias_gyro - x.enu_R_body.T @ w_ie
            ln = NonHolonomicModel(nhc_lever, w_nb[None]).linearize(x.nav)
            nhc_block = [Block(slice(0, 2), gates["nhc"])]
            flt.update(t, -ln.z[0], error_state_jacobian(ln.H[0]), nhc_R, nhc_block)
        out["n_upd"][i] = used
        record(i)
    diag: dict[str, Any] = {
        **({"nll": flt.nll} if score else {}),
        "consider": [] if consider is None else list(consider.stations),
        "epochs": n - 1,
        "zupt_epochs": int(zupt[1:].sum()),
        "nonholonomic": bool(use_nhc),
        "gate_probability": opts.gate_probability,
    }
    rejected_t: dict[str, list[float]] = {}
    for name, gt in gates.items():
        diag[f"{name}_used"] = gt.used
        diag[f"{name}_rejected"] = gt.rejected
        if gt.forced:
            diag[f"{name}_forced"] = gt.forced
        if gt.run_start_s is not None:
            # the stream rejected every measurement from run_start_s to the end of the record
            n_end = len(gt.times) - bisect.bisect_left(gt.times, gt.run_start_s)  # the times are in order
            diag[f"{name}_rejected_to_end"] = (float(gt.run_start_s), float(gt.times[-1]), n_end)
        rejected_t[name] = gt.times
    diag["rejected_t_s"] = rejected_t
    return out, diag


HEADING_HYPOTHESES = 12
"""Heading hypotheses of the bank, evenly spaced (30 deg apart)."""

HEADING_BANK_SCORE_S = 30.0
"""The bank's filters are scored on the aiding up to this long after the first horizontal acceleration [s]."""

HEADING_BANK_MARGIN = 9.0
"""Least margin of the best hypothesis's ``-2 log L`` over the best one more than 45 deg from it
(a likelihood ratio of 0.011); closer, the heading stays unobservable."""


@dataclass(frozen=True)
class HeadingBank:
    """The EKF's heading hypotheses (:func:`heading_bank`).

    Attributes:
        yaw: the best hypothesis's initial yaw [rad].
        sigma: the initial yaw 1-sigma each hypothesis starts with [rad].
        nll: ``-2 log L`` (without the constant) of each hypothesis's gated innovations.
        margin: the best's margin over the best hypothesis more than 45 deg from it.
        decided: the margin is at least :data:`HEADING_BANK_MARGIN`.
        t_end_s: the end of the scoring [s].
    """

    yaw: float
    sigma: float
    nll: FloatArray
    margin: float
    decided: bool
    t_end_s: float

    def text(self) -> str:
        """One line for the log and the notes."""
        n = len(self.nll)
        head = (
            f"ekf: heading from a bank of {n} filters {360 // n} deg apart scored on the aiding "
            f"until t={self.t_end_s:.1f} s"
        )
        if self.decided:
            return (
                f"{head}: initial yaw {math.degrees(self.yaw):+.0f} deg (1-sigma {math.degrees(self.sigma):.1f} deg), "
                f"-2 log L {self.margin:.1f} below the best hypothesis more than 45 deg away"
            )
        return (
            f"{head}: no hypothesis decided (margin {self.margin:.1f} < {HEADING_BANK_MARGIN:g}); the heading is "
            "estimated from the first horizontal acceleration on, as without the bank: its sigma there may be too "
            "small (a heading source in the rig would settle it)"
        )


def with_heading(x: InsState, P: FloatArray, yaw: float, sigma: float) -> tuple[InsState, FloatArray]:
    """The state with its yaw set to ``yaw`` (roll and pitch kept) and the heading's variance ``sigma**2``."""
    r_, p_, _ = matrix2rpy(x.enu_R_body[None])[0]
    x = InsState.at(x.enu_p, x.enu_v, rpy2matrix(float(r_), float(p_), float(yaw)), x.bias_acc, x.bias_gyro)
    u = x.enu_R_body.T @ np.array([0.0, 0.0, 1.0])  # the heading direction in body axes
    keep = np.eye(3) - np.outer(u, u)
    P = P.copy()
    Pth = P[TH_, TH_].copy()
    P[TH_, :] = keep @ P[TH_, :]
    P[:, TH_] = P[:, TH_] @ keep
    P[TH_, TH_] = keep @ Pth @ keep + np.outer(u, u) * sigma**2
    return x, P


def heading_bank(
    run: Callable[[InsState, FloatArray, _Timeline], tuple[dict[str, Any], dict[str, Any]]],
    x0: InsState,
    P0: FloatArray,
    tl: _Timeline,
    t_end: float,
) -> HeadingBank:
    """Filter the start of the flight once per heading hypothesis and keep the most likely.

    A loosely coupled EKF cannot start from an unknown heading: with a 180 deg sigma its first
    updates linearize far from the truth and collapse the heading's variance around a wrong
    value (ansfl StraightLine/path_1: 99 deg off with a 7.7 deg sigma, 107 m off in its GNSS
    gap). Each of :data:`HEADING_HYPOTHESES` filters starts from one sector's centre with the
    sector's spread as its sigma, so each stays in its linear range, and runs to ``t_end``; the
    one whose gated innovations are the most likely (smallest ``sum NIS + log det S``, rejected
    ones included, each capped) is kept. The standard remedy (a bank of filters, the
    multiple-model start of in-motion alignment), used only when nothing else gives the heading.

    Args:
        run: the filter (:func:`_run` with the flight's inputs bound) from a state, its
            covariance and a timeline.
        x0: the start state (its roll and pitch are kept).
        P0: its covariance.
        tl: the flight's timeline (cut at ``t_end``).
        t_end: end of the scoring [s].
    """
    n = HEADING_HYPOTHESES
    sector = 2.0 * math.pi / n
    sigma = sector / 2.0  # the sector's half-width as 1-sigma: each filter covers its sector in its linear range
    m = max(int(np.searchsorted(tl.nodes, t_end, side="right")), 2)
    short = _Timeline(
        tl.nodes[:m], tl.events[:m], tl.piece_index, tl.piece_dt, tl.starts[: m - 1], tl.ends[: m - 1], tl.zupt[:m]
    )
    yaw0 = float(matrix2rpy(x0.enu_R_body[None])[0][2])
    yaws = np.array([yaw0 + k * sector for k in range(n)])
    nll = np.empty(n)
    quiet = logging.getLogger("fgnav.ppk.ekf_update")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # the wrong hypotheses' forced updates are expected
    try:
        for k, yaw in enumerate(yaws):
            xk, Pk = with_heading(x0, P0, float(yaw), sigma)
            try:
                _, d = run(xk, Pk, short)
            except (SolverError, np.linalg.LinAlgError):  # a hypothesis whose filter diverged is the least likely
                nll[k] = math.inf
                continue
            nll[k] = float(d["nll"])
    finally:
        quiet.setLevel(level)
    best = int(np.argmin(nll))
    apart = np.abs(np.angle(np.exp(1j * (yaws - yaws[best])))) > math.radians(45.0)
    margin = float(np.min(nll[apart]) - nll[best]) if np.isfinite(nll[best]) else 0.0
    yaw_best = math.atan2(math.sin(yaws[best]), math.cos(yaws[best]))
    return HeadingBank(yaw_best, sigma, nll, margin, margin >= HEADING_BANK_MARGIN, float(tl.nodes[m - 1]))


def _realignment(imu: ImuSamples, meas: Measurements, rig: Rig, env: NavEnvironment, t_from: float) -> Any:
    """The alignment of the flight from ``t_from`` on (its heading observable), or None."""
    inp = inputs_from_solver(imu, meas, rig, env)
    i = int(np.searchsorted(inp.t_s, t_from))
    if len(inp.t_s) - i < 10:
        return None
    sub = dataclasses.replace(inp, t_s=inp.t_s[i:], accel_body=inp.accel_body[i:], gyro_body=inp.gyro_body[i:])
    try:
        al = align_alignment(sub, at_end=False)
    except (ValueError, IndexError, np.linalg.LinAlgError):
        return None
    return al if al.heading_observable else None


def first_horizontal_acceleration(meas: Measurements, threshold: float = 0.5, window_s: float = 2.0) -> float:
    """First epoch [s] where GNSS shows a horizontal acceleration above ``threshold`` [m/s^2] (inf: never).

    The acceleration is the change of the horizontal GNSS velocity (or of the position differences)
    over ``window_s``: what makes the heading observable to a loosely coupled filter.
    """
    g = meas.gnss
    if g is None or len(g.t_s) < 3:
        return math.inf
    t = g.t_s
    if g.enu_v is not None:
        v = g.enu_v[:, :2]
    else:  # velocity over the window from the positions (their noise averages down)
        k = np.minimum(np.searchsorted(t, t + window_s), len(t) - 1)
        v = (g.enu_p[k, :2] - g.enu_p[:, :2]) / np.maximum(t[k] - t, 1e-6)[:, None]
    j = np.searchsorted(t, t + window_s)
    ok = j < len(t)
    i = np.flatnonzero(ok)
    a = np.linalg.norm(v[j[i]] - v[i], axis=1) / np.maximum(t[j[i]] - t[i], 1e-6)
    hit = np.flatnonzero(a > threshold)
    return float(t[i[hit[0]]]) if len(hit) else math.inf


def _opts_text(opts: EkfOptions) -> str:
    return (
        f"gate_probability={opts.gate_probability}, max_step_s={opts.max_step_s}, "
        f"zupt={opts.zupt}, "
        f"zupt_sigma={opts.zupt_sigma}"
    )


__all__ = ["EkfOptions", "gnss_epoch_sigma", "solve_ekf"]
