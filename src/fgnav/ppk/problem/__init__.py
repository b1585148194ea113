# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The factor-graph problem of a flight: everything the batch smoother and the windows share.

:func:`build_problem` turns a flight and a rig into a :class:`Problem`: the calibrated IMU
(:func:`fgnav.ppk.imu.prepare_imu`), the aiding measurements
(:func:`fgnav.ppk.measurements.collect`), the keyframes and node association
(:mod:`~fgnav.ppk.problem.keyframes`), the preintegrated IMU factors, the alignment and the
initial node states, the zero-velocity nodes, the aiding rows (:mod:`~fgnav.ppk.problem.rows`)
and the start priors. :meth:`Problem.factors` assembles the graph of any node range (the whole
flight for the batch smoother, a window for the sliding passes); the second stage lives in
:mod:`~fgnav.ppk.problem.robust`. The EKF shares the measurements, the alignment and the rest
detection, not the keyframes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import gtsam
import numpy as np

from fgnav._typing import FloatArray
from fgnav.core.streams import FlightStreams
from fgnav.errors import SolverError
from fgnav.io.flight import Flight
from fgnav.ppk.align import Alignment, align, for_graph, propagate_attitude
from fgnav.ppk.align.inputs import inputs_from_solver, zupt_segments
from fgnav.ppk.factors.noise import noise_model
from fgnav.ppk.imu import ImuSamples, NavEnvironment, preintegrate, preintegration_params, prepare_imu
from fgnav.ppk.initial import initial_states
from fgnav.ppk.keys import B, L, V, X
from fgnav.ppk.measurements import Measurements, as_streams, collect
from fgnav.ppk.problem.extra import ExtraState, extra_states
from fgnav.ppk.problem.keyframes import assign_nodes, check_overlap, nearest_node, node_times
from fgnav.ppk.problem.noise import apply_noise_scale
from fgnav.ppk.problem.options import ProblemOptions
from fgnav.ppk.problem.robust import RobustState, update
from fgnav.ppk.problem.rows import AidingRows, build_rows, time_reference
from fgnav.ppk.validate import check_inputs
from fgnav.rig import Rig

__all__ = [
    "AidingRows",
    "Problem",
    "ProblemOptions",
    "RobustState",
    "StartAlignment",
    "align_flight",
    "assign_nodes",
    "bias_prior_sigma",
    "build_problem",
    "check_overlap",
    "nearest_node",
    "node_times",
    "update",
    "zupt_nodes",
]


@dataclass(frozen=True, kw_only=True)
class StartAlignment:
    """How a pass uses the alignment at its first end.

    Attributes:
        moving_level_sigma: when GNSS shows the vehicle moving at that end, a lower bound of the
            roll/pitch prior 1-sigma [rad] (None: the alignment's own sigma, the batch smoother's rule).
    """

    moving_level_sigma: float | None = None


def align_flight(imu: ImuSamples, meas: Measurements, rig: Rig, env: NavEnvironment, *, at_end: bool) -> Alignment:
    """Initial alignment (:func:`fgnav.ppk.align.align`: every source the flight and the rig offer).

    In a static log nothing but this prior holds the yaw, and the graphs' information matrices are
    numerically indeterminate for a yaw prior above about 0.1 rad: there the yaw 1-sigma handed to
    the solvers is capped at :data:`fgnav.ppk.align.STATIC_GRAPH_YAW_SIGMA`, and the notes say so.
    """
    inp = inputs_from_solver(imu, meas, rig, env)
    al = align(inp, at_end=at_end)
    if at_end and not al.static:
        al = _best_heading_at_end(al, align(inp, at_end=False), imu, rig, env)
    return for_graph(al)


def _best_heading_at_end(end: Alignment, start: Alignment, imu: ImuSamples, rig: Rig, env: NavEnvironment) -> Alignment:
    """The backward pass's alignment with the heading of the start carried by the gyros, when better.

    The heading known at the start (rig, log attitude, magnetometer, motion), carried over the
    flight with the gyros, has a 1-sigma grown by the residual gyro bias, the white noise over
    the carry and the unknown rotation in the IMU gaps it crosses (:func:`fgnav.ppk.imu.gap_rotation_sigma`);
    when that is smaller than the end's own, the end takes it (the tilt stays the end's). So the
    backward pass is never worse off than the forward one for want of a heading.
    """
    import dataclasses
    import math

    from fgnav.frames import matrix2rpy, rpy2matrix
    from fgnav.ppk.imu import gap_rotation_sigma

    if not start.heading_observable:
        return end
    T = abs(end.t_s - start.t_s)
    drift = math.hypot(
        rig.imu.gyro_bias_sigma * T,
        rig.imu.gyroscope_noise_density * math.sqrt(T),
        gap_rotation_sigma(imu, start.t_s, end.t_s),
    )
    sig = math.hypot(float(start.sigma_rpy[2]), drift)
    if end.heading_observable and sig >= float(end.sigma_rpy[2]):
        return end
    R_c = propagate_attitude(imu.t_s, imu.gyro_body, start.t_s, end.t_s, start.enu_R_body, env.omega_ie_enu)
    yaw = float(matrix2rpy(R_c)[2])
    r, p, _ = matrix2rpy(end.enu_R_body)
    note = (
        f"backward alignment: heading from the start ({start.heading_from}) carried {T:.0f} s by the gyros, "
        f"1-sigma {math.degrees(sig):.2f} deg (the end's own: "
        + ("unobservable" if not end.heading_observable else f"{math.degrees(end.sigma_rpy[2]):.2f} deg")
        + ")"
    )
    return dataclasses.replace(
        end,
        enu_R_body=rpy2matrix(float(r), float(p), yaw),
        sigma_rpy=np.array([end.sigma_rpy[0], end.sigma_rpy[1], sig]),
        heading_from=f"{start.heading_from} (carried from the start)",
        heading_observable=True,
        notes=(*end.notes, note),
    )


def moving_at(meas: Measurements, *, at_end: bool, speed: float = 0.3) -> bool:
    """Whether GNSS shows the vehicle moving faster than ``speed`` [m/s] at that end of the flight."""
    g = meas.gnss
    if g is None or len(g.t_s) < 2:
        return True
    sel = slice(-3, None) if at_end else slice(0, 3)
    v = g.enu_v[sel] if g.enu_v is not None else np.diff(g.enu_p[sel], axis=0)
    return bool(np.linalg.norm(v, axis=1).max() > speed)


def zupt_nodes(imu: ImuSamples, t_nodes: FloatArray, rig: Rig, meas: Measurements, margin_s: float = 0.5) -> np.ndarray:
    """Indices of the nodes inside rest segments shrunk by ``margin_s``; every node of a static log.

    Rest segments and static logs: :func:`fgnav.ppk.align.inputs.zupt_segments`.
    """
    segs, static = zupt_segments(imu, rig, meas)
    if static:
        return np.arange(len(t_nodes))
    mask = np.zeros(len(t_nodes), bool)
    for a, b in segs:
        mask |= (t_nodes >= imu.t_s[a] + margin_s) & (t_nodes <= imu.t_s[b - 1] - margin_s)
    return np.flatnonzero(mask)


@dataclass
class Problem:
    """One flight's factor-graph problem (module docstring).

    Attributes:
        streams: the flight's typed streams.
        rig: the rig.
        opts: the problem options.
        imu: calibrated IMU samples.
        meas: aiding measurements.
        env: gravity and Earth rate at the origin.
        t_nodes: (K,) node times [s].
        pims: K-1 preintegrated IMU measurements.
        align: the alignment at the start (or, ``backward``, the end).
        R_init, P_init, V_init: (K, 3, 3), (K, 3), (K, 3) initial node states.
        node_of: node of each aiding epoch by stream (-1: none).
        zupt: (K,) zero-velocity nodes.
        rows: the aiding rows.
        start_node: node of the start priors (0, or K-1 backward).
        start_priors: pose, velocity and bias priors at the start node.
        l_key: key of the estimated lever arm, or None.
        extra: flight-wide calibration states (station leftovers, time offsets; :mod:`~fgnav.ppk.problem.extra`).
        timings: set-up wall times [s].
    """

    streams: FlightStreams
    rig: Rig
    opts: ProblemOptions
    imu: ImuSamples
    meas: Measurements
    env: NavEnvironment
    t_nodes: FloatArray
    pims: list[gtsam.PreintegratedCombinedMeasurements]
    align: Alignment
    R_init: FloatArray
    P_init: FloatArray
    V_init: FloatArray
    node_of: dict[str, np.ndarray]
    zupt: np.ndarray
    rows: AidingRows
    start_node: int
    start_priors: list[gtsam.NonlinearFactor]
    l_key: int | None = None
    extra: list[ExtraState] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    imu_factors: list[gtsam.CombinedImuFactor] = field(default_factory=list)
    zupt_noise: Any = None

    def __post_init__(self) -> None:
        self.imu_factors = [
            gtsam.CombinedImuFactor(X(i), V(i), X(i + 1), V(i + 1), B(i), B(i + 1), pim)
            for i, pim in enumerate(self.pims)
        ]
        self.zupt_noise = noise_model(np.full(3, self.opts.zupt_sigma))

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return len(self.t_nodes)

    def factors(
        self, lo: int, hi: int, imu_lo: int, imu_hi: int, priors: list[gtsam.NonlinearFactor], state: RobustState
    ) -> tuple[gtsam.NonlinearFactorGraph, list[Any]]:
        """The graph and the vectorized blocks on nodes ``lo..hi`` with IMU factors ``imu_lo..imu_hi``.

        Args:
            lo: first node (inclusive).
            hi: last node (inclusive).
            imu_lo: first IMU factor (factor i joins nodes i and i+1).
            imu_hi: last IMU factor (inclusive; ``imu_hi < imu_lo`` for none).
            priors: extra factors (a window's marginal prior).
            state: the second-stage decisions to apply.
        """
        graph = gtsam.NonlinearFactorGraph()
        for f in priors:
            graph.add(f)
        if lo <= self.start_node <= hi:
            for f in self.start_priors:
                graph.add(f)
        for i in range(imu_lo, imu_hi + 1):
            graph.add(self.imu_factors[i])
        for z in np.flatnonzero(self.zupt[lo : hi + 1]) + lo:
            graph.add(gtsam.PriorFactorVector(V(int(z)), np.zeros(3), self.zupt_noise))
        if lo == 0 and hi == self.n_nodes - 1:
            return graph, self.rows.blocks_for(state)
        return graph, self.rows.select(lo, hi, state)

    def full_values(self) -> gtsam.Values:
        """Initial values of every node (and the lever arm and GNSS error states when estimated)."""
        values = gtsam.Values()
        for i in range(self.n_nodes):
            # keyword arguments pick gtsam's overload at once (positionally ~60 are tried first)
            values.insert(j=X(i), pose3=gtsam.Pose3(gtsam.Rot3(self.R_init[i]), self.P_init[i]))
            values.insert(V(i), self.V_init[i])
            values.insert(j=B(i), constant_bias=gtsam.imuBias.ConstantBias())
        if self.l_key is not None:
            values.insert(self.l_key, np.array(self.rig.gnss.lever_arm, float))
        self.insert_extra(values)
        gp = self.rows.gnss_pos
        if gp is not None and gp.g_keys is not None:
            for k in gp.g_keys:
                values.insert(int(k), np.zeros(3))
        return values

    def insert_extra(self, values: gtsam.Values) -> None:
        """Insert the flight-wide calibration states at zero (the rig's values)."""
        for e in self.extra:
            if not values.exists(e.key):
                values.insert(e.key, np.zeros(e.dim))

    def qc_counts(self, nodes: np.ndarray, state: RobustState) -> tuple[np.ndarray, np.ndarray]:
        """Aiding rows used and rejected (removed or down-weighted) at each of ``nodes``."""
        used = np.zeros(len(nodes), int)
        rej = np.zeros(len(nodes), int)
        if not len(nodes):
            return used, rej
        r = self.rows
        lo, hi = int(np.min(nodes)), int(np.max(nodes))
        node_arrays = (r.node_gnss, r.node_vel, r.node_st, r.node_st)
        for arr, (_, bad) in zip(node_arrays, state.rejected_rows(), strict=True):
            if not len(arr):
                continue
            m = r.rows_on(arr, lo, hi)  # only the rows of nodes lo..hi: a window's cost, not the flight's
            cnt_all = np.bincount(arr[m] - lo, minlength=hi - lo + 1)
            cnt_bad = np.bincount(arr[m][bad[m]] - lo, minlength=hi - lo + 1)
            used += cnt_all[nodes - lo] - cnt_bad[nodes - lo]
            rej += cnt_bad[nodes - lo]
        return used, rej

    def predict(
        self, values: gtsam.Values, i_from: int, i_to: int
    ) -> tuple[gtsam.NavState, gtsam.imuBias.ConstantBias]:
        """State at node ``i_to`` predicted with the IMU from the estimate at its neighbour ``i_from``."""
        bias = values.atConstantBias(B(i_from))
        st = gtsam.NavState(values.atPose3(X(i_from)), values.atVector(V(i_from)))
        if i_to == i_from + 1:
            return self.pims[i_from].predict(st, bias), bias
        # backward: invert p_j = p_i + v_i dt + g dt^2 / 2 + R_i dp, v_j = v_i + g dt + R_i dv,
        # R_j = R_i dR (Earth rate and bias correction neglected: an initial value only)
        pim = self.pims[i_to]
        dt = pim.deltaTij()
        g = np.array([0.0, 0.0, -self.env.gravity])
        R = st.attitude().compose(pim.deltaRij().inverse())
        Rm = R.matrix()
        v = st.velocity() - g * dt - Rm @ pim.deltaVij()
        p = st.position() - v * dt - 0.5 * g * dt * dt - Rm @ pim.deltaPij()
        return gtsam.NavState(R, p, v), bias


def build_problem(
    flight: Flight | FlightStreams,
    rig: Rig,
    opts: ProblemOptions,
    *,
    backward: bool = False,
    alignment: StartAlignment | None = None,
) -> Problem:
    """Build the problem of a flight.

    Args:
        flight: the flight (raw IMU; the rig is applied here).
        rig: the sensor rig.
        opts: problem options.
        backward: align at the end and put the start priors on the last node.
        alignment: how to align at the first end (default: the batch smoother's rule).

    Raises:
        SolverError: if the data cannot support a solution (no aiding inside the IMU record,
            fewer than two nodes, no alignment).
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    streams = as_streams(flight)
    check_inputs(streams, rig)
    imu = prepare_imu(streams, rig)
    meas = collect(streams, rig)
    rig, meas = apply_noise_scale(rig, meas, opts.noise_scale)
    env = NavEnvironment.at(meas.origin, earth_rotation=rig.imu.earth_rotation)
    timings["load"] = time.perf_counter() - t0

    t1 = time.perf_counter()
    check_overlap(meas, imu)
    t = node_times(meas, imu, opts)
    if len(t) < 2:
        raise SolverError("fewer than two nodes: the flight has no usable aiding measurements")
    pims = preintegrate(imu, t, preintegration_params(rig, env))
    timings["preintegration"] = time.perf_counter() - t1

    t2 = time.perf_counter()
    how = alignment or StartAlignment()
    al = align_flight(imu, meas, rig, env, at_end=backward)
    lever = np.array(rig.gnss.lever_arm)
    if backward:
        R_end = propagate_attitude(imu.t_s, imu.gyro_body, al.t_s, float(t[-1]), al.enu_R_body, env.omega_ie_enu)
        R0 = R_end
        for pim in reversed(pims):
            R0 = R0 @ pim.deltaRij().matrix().T
    else:
        R0 = propagate_attitude(imu.t_s, imu.gyro_body, al.t_s, float(t[0]), al.enu_R_body, env.omega_ie_enu)
    R_init, P_init, V_init = initial_states(t, pims, R0, meas, lever, env.omega_ie_enu)
    if backward:
        R_init[-1] = R_end
    node_of = assign_nodes(meas, t, opts)
    zupt = np.zeros(len(t), bool)
    if opts.zupt:
        zupt[zupt_nodes(imu, t, rig, meas)] = True
    l_key = None
    if opts.estimate_lever_arm:
        if meas.gnss is None:
            raise SolverError("the lever arm cannot be estimated: the flight has no GNSS")
        l_key = L(0)
    rows = build_rows(
        meas,
        rig,
        t,
        node_of,
        imu,
        R_init,
        env,
        l_key=l_key,
        gnss_error_states=opts.gnss_error_states,
        calibration_states=opts.calibration_states,
        time_offsets=opts.time_offsets,
        time_drift=opts.time_drift,
        nonholonomic=rig.uses_nonholonomic if opts.nonholonomic is None else opts.nonholonomic,
    )
    extra = extra_states(meas, opts, time_reference_s=time_reference(t), time_half_span_s=0.5 * float(t[-1] - t[0]))
    k0 = len(t) - 1 if backward else 0
    sig_rot = np.maximum(np.asarray(al.sigma_rpy, float), 1e-3)
    if how.moving_level_sigma is not None and moving_at(meas, at_end=backward):
        sig_rot[:2] = np.maximum(sig_rot[:2], how.moving_level_sigma)
    priors: list[gtsam.NonlinearFactor] = [
        gtsam.PriorFactorPose3(
            X(k0),
            gtsam.Pose3(gtsam.Rot3(R_init[k0]), P_init[k0]),
            noise_model(np.concatenate([sig_rot, np.full(3, opts.initial_position_sigma)])),
        ),
        gtsam.PriorFactorVector(V(k0), V_init[k0], noise_model(np.full(3, opts.initial_velocity_sigma))),
        gtsam.PriorFactorConstantBias(
            B(k0),
            gtsam.imuBias.ConstantBias(),
            noise_model(bias_prior_sigma(rig, env)),
        ),
    ]
    priors += [e.prior() for e in extra]
    if l_key is not None:
        priors.append(
            gtsam.PriorFactorPoint3(l_key, lever.astype(float), noise_model(np.full(3, opts.lever_arm_prior_sigma)))
        )
    timings["setup"] = time.perf_counter() - t2
    return Problem(
        streams=streams,
        rig=rig,
        opts=opts,
        imu=imu,
        meas=meas,
        env=env,
        t_nodes=t,
        pims=pims,
        align=al,
        R_init=R_init,
        P_init=P_init,
        V_init=V_init,
        node_of=node_of,
        zupt=zupt,
        rows=rows,
        start_node=k0,
        start_priors=priors,
        l_key=l_key,
        extra=extra,
        timings=timings,
    )


def bias_prior_sigma(rig: Rig, env: NavEnvironment) -> FloatArray:
    """(6,) prior 1-sigma of the IMU bias state: the in-run residual and what the calibration left.

    The calibration's bias sigma adds to the residual one. Its scale and misalignment leftovers
    have no state of their own; in flight they act on the specific force they multiply: the z
    scale on gravity (``g sigma_Kz``, constant while the attitude stays near level, so the bias
    state absorbs it) and the misalignments ``S_yx``, ``S_zx``, ``S_zy`` on the horizontal
    specific force (taken as 0.2 g, a banked turn), folded in here. Gyro scale leftovers act
    only while turning (2e-4 of 6 deg/s) and are left out.
    """
    a, w = rig.imu.accel, rig.imu.gyro
    g = env.gravity
    k = np.array(a.scale_sigma)
    m = np.array(a.misalignment_sigma)
    extra = np.array([0.0, 0.2 * g * m[0], np.hypot(g * k[2], 0.2 * g * np.hypot(m[1], m[2]))])
    acc = np.sqrt(rig.imu.accel_bias_sigma**2 + np.array(a.bias_sigma) ** 2 + extra**2)
    gyr = np.sqrt(rig.imu.gyro_bias_sigma**2 + np.array(w.bias_sigma) ** 2)
    return np.concatenate([acc, gyr])
