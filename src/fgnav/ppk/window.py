# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Forward and backward sliding-window factor graphs and their fusion (``combined``).

Keyframes are the batch smoother's (:func:`fgnav.ppk.batch.node_times`: a node at every GNSS
epoch, station epochs within ``snap_threshold_s`` of a node attached to it with the
IMU-propagated pose, farther ones a node of their own, fill nodes every
``max_node_spacing_s``), so the window, the batch and the EKF see the same factors. The window
holds ``window_nodes`` keyframes. A step inserts ``step_nodes`` new keyframes at the front
(initial values predicted with the preintegrated IMU from the neighbouring estimate), optimizes
the window with :func:`fgnav.ppk.lm.optimize` (the two-stage robust scheme of the batch smoother
applied to the window's factors), then marginalizes the keyframes beyond ``window_nodes`` at the
back (:mod:`fgnav.ppk.marginalize`) into a prior on the remaining window.

Per keyframe the pass records the *fixed-lag* estimate (the window's estimate and marginal
covariance at the moment the keyframe leaves the window, lag between ``window_nodes -
step_nodes`` and ``window_nodes`` keyframes) and the *filtered* estimate (at the step in which
it was inserted, i.e. with at most ``step_nodes - 1`` later keyframes).

The backward pass is the same code with the node order reversed: insertion at decreasing
times, marginalization of the latest keyframes, alignment and prior at the end of the flight
(:func:`fgnav.calib.align.coarse_alignment` with ``at_end``). The IMU factors are the same
objects as forward (a preintegrated factor constrains both of its nodes).

Memory per step is bounded by the window; the whole-flight preintegration and aiding rows are
built once (linear in the flight length) and sliced per step.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import logging
import multiprocessing as mp
import time
from dataclasses import dataclass, field
from typing import Any

import gtsam
import numpy as np

from fgnav._typing import FloatArray
from fgnav.calib.align import Alignment, propagate_attitude
from fgnav.errors import SolverError
from fgnav.io.flight import Flight
from fgnav.ppk.batch import BatchOptions, align_flight, assign_nodes, build_aiding, node_times, still_nodes
from fgnav.ppk.factors import gnss as gnss_factors
from fgnav.ppk.factors.noise import noise_model
from fgnav.ppk.factors.vectorized import GnssVelocityRows, StationRows
from fgnav.ppk.fusion import FusionOptions, PassResult, fuse_passes, pass_trajectory
from fgnav.ppk.imu import ImuSamples, NavEnvironment, preintegrate, preintegration_params, prepare_imu
from fgnav.ppk.initial import initial_states
from fgnav.ppk.keys import B, V, X
from fgnav.ppk.lm import LmParams, linearize, optimize
from fgnav.ppk.marginalize import marginal_prior
from fgnav.ppk.measurements import Measurements, collect
from fgnav.ppk.solution import Method, Solution
from fgnav.rig import Rig

logger = logging.getLogger(__name__)

_INDEX_MASK = (1 << 56) - 1  # gtsam.Symbol: 8-bit character, 56-bit index


def _default_solver() -> BatchOptions:
    return BatchOptions(lm=LmParams(max_iterations=10, relative_tolerance=1e-5), marginals=False)


@dataclass(frozen=True)
class WindowOptions:
    """Options of the sliding-window passes and of their fusion.

    Attributes:
        window_nodes: keyframes kept in the window (>= 2).
        step_nodes: keyframes inserted (and marginalized) per step (1 <= step < window).
        solver: keyframe policy, factor and robustness options shared with the batch smoother
            (``marginals`` is ignored: the window always computes its covariances).
        fusion: forward/backward fusion options (``combined``).
        parallel: run the two directions of ``combined`` in two processes.
        filtered_covariance: also compute the covariance of the filtered estimates (costs
            about 20 % more time; the fusion does not need them).
        end_align_span_s: IMU span levelled for the backward pass's alignment [s].
        moving_level_sigma: lower bound of the end roll/pitch prior 1-sigma when the flight
            does not end at rest (levelling in flight assumes no acceleration) [rad].
    """

    window_nodes: int = 40
    step_nodes: int = 20
    solver: BatchOptions = field(default_factory=_default_solver)
    fusion: FusionOptions = field(default_factory=FusionOptions)
    parallel: bool = True
    filtered_covariance: bool = False
    end_align_span_s: float = 10.0
    moving_level_sigma: float = 0.02

    def __post_init__(self) -> None:
        if self.window_nodes < 2 or not 1 <= self.step_nodes < self.window_nodes:
            raise ValueError(f"WindowOptions: need window_nodes >= 2 and 1 <= step_nodes < window_nodes, "
                             f"found {self.window_nodes} and {self.step_nodes}")


def _align(imu: ImuSamples, meas: Measurements, rig: Rig, env: NavEnvironment, opts: WindowOptions, *,
           backward: bool) -> Alignment:
    """Coarse alignment at the start, or on the last ``end_align_span_s`` of IMU data at the end.

    A flight rarely ends at rest, and smooth flight passes the still-segment test: levelling
    over a long stretch of manoeuvring flight averages attitudes, so the backward pass levels on
    the last seconds only (exact in steady flight, where the specific force is -g).
    """
    if not backward:
        return align_flight(imu, meas, rig, env, at_end=False)
    m = imu.t_s >= imu.t_s[-1] - opts.end_align_span_s
    tail = ImuSamples(t_s=imu.t_s[m], accel_body=imu.accel_body[m], gyro_body=imu.gyro_body[m])
    return align_flight(tail, meas, rig, env, at_end=True)


def _moving_at_end(meas: Measurements, speed: float = 0.3) -> bool:
    g = meas.gnss
    if g is None or not len(g.t_s):
        return True
    v = g.enu_v[-3:] if g.enu_v is not None else np.diff(g.enu_p[-3:], axis=0)
    return bool(np.linalg.norm(v, axis=1).max() > speed)


def _slice_rows(rows: Any, mask: np.ndarray, **overrides: Any) -> Any:
    """Copy a vectorized block, keeping the rows in ``mask``."""
    n = len(rows.x_keys)
    kw = {}
    for f in dataclasses.fields(rows):
        v = getattr(rows, f.name)
        kw[f.name] = v[mask] if isinstance(v, np.ndarray) and len(v) == n else v
    kw.update(overrides)
    return type(rows)(**kw)


class _Problem:
    """The whole flight's factors, built once, sliced into windows.

    Args:
        flight: the flight.
        rig: the rig.
        opts: window options.
        backward: align at the end and put the prior on the last keyframe.
    """

    def __init__(self, flight: Flight, rig: Rig, opts: WindowOptions, *, backward: bool) -> None:
        so = opts.solver
        self.opts = opts
        self.backward = backward
        self.timings: dict[str, float] = {}
        t0 = time.perf_counter()
        self.imu = imu = prepare_imu(flight, rig)
        self.meas = meas = collect(flight, rig)
        self.rig = rig
        self.env = env = NavEnvironment.at(meas.origin, earth_rotation=rig.imu.earth_rotation)
        self.t_nodes = t = node_times(meas, imu, so)
        if len(t) < 2:
            raise SolverError("fewer than two nodes: the flight has no usable aiding measurements")
        self.params = preintegration_params(rig, env)
        self.pims = preintegrate(imu, t, self.params)
        self.timings["preintegration"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        self.align = align = _align(imu, meas, rig, env, opts, backward=backward)
        lever = np.array(rig.gnss.lever_arm)
        if backward:
            R_end = propagate_attitude(imu.t_s, imu.gyro_body, align.t_s, float(t[-1]), align.enu_R_body,
                                       env.omega_ie_enu)
            R0 = R_end
            for pim in reversed(self.pims):
                R0 = R0 @ pim.deltaRij().matrix().T
        else:
            R0 = propagate_attitude(imu.t_s, imu.gyro_body, align.t_s, float(t[0]), align.enu_R_body,
                                    env.omega_ie_enu)
        self.R_init, self.P_init, self.V_init = initial_states(t, self.pims, R0, meas, lever, env.omega_ie_enu)
        if backward:
            self.R_init[-1] = R_end
        self.node_of = assign_nodes(meas, t, so)
        self.zupt = np.zeros(len(t), bool)
        if so.zupt:
            self.zupt[still_nodes(imu, t, rig, meas)] = True
        full = build_aiding(gtsam.NonlinearFactorGraph(), meas, rig, t, self.node_of, imu, self.R_init, env)
        self.stations: StationRows | None = full.stations
        self.gnss_vel: GnssVelocityRows | None = full.gnss_vel
        self.st_node = (self.stations.x_keys.astype(np.int64) & _INDEX_MASK) if self.stations else np.zeros(0, int)
        self.gv_node = (self.gnss_vel.x_keys.astype(np.int64) & _INDEX_MASK) if self.gnss_vel else np.zeros(0, int)
        g = meas.gnss
        self.gnss_node = self.node_of["gnss"] if g is not None else np.zeros(0, int)
        self.gnss_scale = np.ones(len(self.gnss_node))
        self.gv_scale = np.ones(len(self.gv_node))
        self.range_on = np.ones(len(self.st_node), bool)
        self.angle_on = np.ones(len(self.st_node), bool)
        self._gnss_cache: dict[int, tuple[float, gtsam.NonlinearFactor]] = {}
        self.imu_factors = [gtsam.CombinedImuFactor(X(i), V(i), X(i + 1), V(i + 1), B(i), B(i + 1), pim)
                            for i, pim in enumerate(self.pims)]
        k0 = len(t) - 1 if backward else 0
        sig_rot = np.maximum(np.asarray(align.sigma_rpy), 1e-3)
        if backward and _moving_at_end(meas):
            sig_rot[:2] = np.maximum(sig_rot[:2], opts.moving_level_sigma)
        self.start_node = k0
        self.start_priors = [
            gtsam.PriorFactorPose3(X(k0), gtsam.Pose3(gtsam.Rot3(self.R_init[k0]), self.P_init[k0]), noise_model(
                np.concatenate([sig_rot, np.full(3, so.initial_position_sigma)]))),
            gtsam.PriorFactorVector(V(k0), self.V_init[k0], noise_model(np.full(3, so.initial_velocity_sigma))),
            gtsam.PriorFactorConstantBias(B(k0), gtsam.imuBias.ConstantBias(), noise_model(
                np.concatenate([np.full(3, rig.imu.accel_bias_sigma), np.full(3, rig.imu.gyro_bias_sigma)])))]
        self.zupt_noise = noise_model(np.full(3, so.zupt_sigma))
        self.timings["setup"] = time.perf_counter() - t1

    # ---- factors of a node range
    def gnss_factor(self, j: int) -> gtsam.NonlinearFactor:
        """GNSS position factor of epoch ``j`` with its current second-stage scale."""
        s = float(self.gnss_scale[j])
        hit = self._gnss_cache.get(j)
        if hit is None or hit[0] != s:
            g = self.meas.gnss
            assert g is not None
            f = gnss_factors.position_factor(X(int(self.gnss_node[j])), g.enu_p[j], np.array(self.rig.gnss.lever_arm),
                                             g.sigma_p[j] * s, self.rig.gnss.robust)
            self._gnss_cache[j] = hit = (s, f)
        return hit[1]

    def factors(self, lo: int, hi: int, imu_lo: int, imu_hi: int, priors: list[gtsam.NonlinearFactor]
                ) -> tuple[gtsam.NonlinearFactorGraph, list[Any], np.ndarray]:
        """Factors on nodes ``lo..hi`` plus the IMU factors ``imu_lo..imu_hi`` (inclusive).

        Returns:
            ``(graph, blocks, gnss_epochs)`` (the GNSS epochs whose factors are in ``graph``).
        """
        graph = gtsam.NonlinearFactorGraph()
        for f in priors:
            graph.add(f)
        if lo <= self.start_node <= hi:
            for f in self.start_priors:
                graph.add(f)
        for i in range(imu_lo, imu_hi + 1):
            graph.add(self.imu_factors[i])
        gj = np.flatnonzero((self.gnss_node >= lo) & (self.gnss_node <= hi))
        for j in gj:
            graph.add(self.gnss_factor(int(j)))
        for z in np.flatnonzero(self.zupt[lo:hi + 1]) + lo:
            graph.add(gtsam.PriorFactorVector(V(int(z)), np.zeros(3), self.zupt_noise))
        blocks: list[Any] = []
        if self.stations is not None:
            m = (self.st_node >= lo) & (self.st_node <= hi)
            if m.any():
                blocks.append(_slice_rows(self.stations, m, range_on=self.range_on[m], angle_on=self.angle_on[m]))
        if self.gnss_vel is not None:
            m = (self.gv_node >= lo) & (self.gv_node <= hi)
            if m.any():
                blocks.append(_slice_rows(self.gnss_vel, m, scale=self.gv_scale[m]))
        return graph, blocks, gj

    def second_stage_flags(self, lo: int, hi: int, values: gtsam.Values, gj: np.ndarray) -> bool:
        """Re-decide the robust flags of the factors on nodes ``lo..hi`` at ``values``.

        Same rules as :func:`fgnav.ppk.batch.second_stage`. Returns whether any flag changed.
        """
        so = self.opts.solver
        thr_g = so.gnss_outlier_sigma * np.sqrt(3.0)
        changed = False
        g = self.meas.gnss
        for j in gj:
            f = self.gnss_factor(int(j))
            assert g is not None
            err = np.asarray(f.unwhitenedError(values))  # type: ignore[attr-defined]
            e = float(np.linalg.norm(err / g.sigma_p[j]))
            s = e / thr_g if e > thr_g else 1.0
            if (s > 1.0) != (self.gnss_scale[j] > 1.0) or (s > 1.0 and abs(s / self.gnss_scale[j] - 1) > 0.5):
                self.gnss_scale[j] = s
                changed = True
        if self.gnss_vel is not None:
            m = np.flatnonzero((self.gv_node >= lo) & (self.gv_node <= hi))
            if len(m):
                vn = _slice_rows(self.gnss_vel, m).norms(values)
                s = np.where(vn > thr_g, vn / thr_g, 1.0)
                if np.any((s > 1) != (self.gv_scale[m] > 1)):
                    self.gv_scale[m] = s
                    changed = True
        if self.stations is not None:
            m = np.flatnonzero((self.st_node >= lo) & (self.st_node <= hi))
            if len(m):
                x_r, x_a = _slice_rows(self.stations, m).norms(values)
                r_on = x_r <= so.track_outlier_sigma
                a_on = x_a <= so.track_outlier_sigma * np.sqrt(2.0)
                if np.any(r_on != self.range_on[m]) or np.any(a_on != self.angle_on[m]):
                    self.range_on[m], self.angle_on[m] = r_on, a_on
                    changed = True
        return changed

    def qc_counts(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Aiding factors used and rejected (removed or down-weighted) at each node."""
        used = np.zeros(len(nodes), int)
        rej = np.zeros(len(nodes), int)
        for arr, bad in ((self.gnss_node, self.gnss_scale > 1), (self.gv_node, self.gv_scale > 1),
                         (self.st_node, ~self.range_on), (self.st_node, ~self.angle_on)):
            if not len(arr):
                continue
            cnt_all = np.bincount(arr[arr >= 0], minlength=len(self.t_nodes))
            cnt_bad = np.bincount(arr[(arr >= 0) & bad], minlength=len(self.t_nodes))
            used += cnt_all[nodes] - cnt_bad[nodes]
            rej += cnt_bad[nodes]
        return used, rej

    # ---- initial values of a new node
    def predict(self, values: gtsam.Values, i_from: int, i_to: int
                ) -> tuple[gtsam.NavState, gtsam.imuBias.ConstantBias]:
        """Predict the state at node ``i_to`` predicted with the IMU from the estimate at its neighbour ``i_from``."""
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


def run_pass(flight: Flight, rig: Rig, options: WindowOptions | None = None, *, backward: bool = False) -> PassResult:
    """Run one sliding-window pass over the flight.

    Args:
        flight: the flight (raw IMU).
        rig: the sensor rig.
        options: window options.
        backward: run from the last keyframe to the first.

    Returns:
        Per-keyframe fixed-lag and filtered estimates with covariances and QC counts.

    Raises:
        SolverError: if the data cannot support a solution.
    """
    opts = options or WindowOptions()
    t_start = time.perf_counter()
    pb = _Problem(flight, rig, opts, backward=backward)
    K = len(pb.t_nodes)
    order = np.arange(K)[::-1] if backward else np.arange(K)
    W, S = opts.window_nodes, opts.step_nodes
    res = _Recorder(K)
    values = gtsam.Values()
    priors: list[gtsam.NonlinearFactor] = []
    a = 0  # window = order[a:b]
    b = 0
    n_steps = iters = stage2 = 0
    t_opt = t_marg = t_cov = 0.0
    while b < K:
        new = order[b:min(b + S, K)]
        for i in new:
            if b == 0 and i == new[0]:
                values.insert(X(int(i)), gtsam.Pose3(gtsam.Rot3(pb.R_init[i]), pb.P_init[i]))
                values.insert(V(int(i)), pb.V_init[i])
                values.insert(B(int(i)), gtsam.imuBias.ConstantBias())
                continue
            prev = int(i) + (1 if backward else -1)
            st, bias = pb.predict(values, prev, int(i))
            values.insert(X(int(i)), st.pose())
            values.insert(V(int(i)), st.velocity())
            values.insert(B(int(i)), bias)
        b += len(new)
        win = order[a:b]
        lo, hi = int(win.min()), int(win.max())
        t0 = time.perf_counter()
        graph, blocks, gj = pb.factors(lo, hi, lo, hi - 1, priors)
        r = optimize(graph, values, opts.solver.lm, None, blocks)
        iters += r.iterations
        if opts.solver.second_stage and pb.second_stage_flags(lo, hi, r.values, gj):
            graph, blocks, gj = pb.factors(lo, hi, lo, hi - 1, priors)
            r = optimize(graph, r.values, opts.solver.lm, None, blocks)
            iters += r.iterations
            stage2 += 1
        values = r.values
        t1 = time.perf_counter()
        t_opt += t1 - t0
        n_out = max(0, (b - a) - W) if b < K else b - a
        leaving = order[a:a + n_out]
        try:
            marg = gtsam.Marginals(linearize(graph, blocks, values), values)
        except RuntimeError as err:
            raise SolverError(
                f"{'backward' if backward else 'forward'} pass: the window's covariance is numerically "
                f"indeterminate at t = {pb.t_nodes[lo]:.2f}..{pb.t_nodes[hi]:.2f} s (keyframes very close "
                f"together? raise snap_threshold_s, now {opts.solver.snap_threshold_s} s)") from err
        res.record(values, marg, leaving, pb.qc_counts(leaving), lagged=True)
        res.seen[leaving] = pb.t_nodes[new[-1]]
        res.record(values, marg if opts.filtered_covariance else None, new, None, lagged=False)
        t2 = time.perf_counter()
        t_cov += t2 - t1
        if n_out and b < K:
            m_lo, m_hi = int(leaving.min()), int(leaving.max())
            imu_lo, imu_hi = (m_lo - 1, m_hi - 1) if backward else (m_lo, m_hi)
            mg, mb, _ = pb.factors(m_lo, m_hi, imu_lo, imu_hi, priors)
            drop = [k for i in leaving for k in (X(int(i)), V(int(i)), B(int(i)))]
            priors = list(marginal_prior(mg, mb, values, drop))
            for k in drop:
                values.erase(k)
            a += n_out
        t_marg += time.perf_counter() - t2
        n_steps += 1
    timings = dict(pb.timings)
    timings.update(optimize=t_opt, covariance=t_cov, marginalize=t_marg, total=time.perf_counter() - t_start)
    g = pb.meas.gnss
    diag = {"direction": "backward" if backward else "forward", "nodes": K, "steps": n_steps,
            "iterations": iters, "stage2_steps": stage2, "zupt_nodes": int(pb.zupt.sum()),
            "gnss_downweighted": int((pb.gnss_scale > 1).sum()), "gnss_vel_downweighted": int((pb.gv_scale > 1).sum()),
            "range_removed": int((~pb.range_on).sum()), "angle_removed": int((~pb.angle_on).sum())}
    logger.info("%s pass: %d keyframes, %d steps, %d LM iterations (%.2f s)", diag["direction"], K, n_steps,
                iters, timings["total"])
    return res.result(pb.t_nodes, backward=backward, origin=pb.meas.origin,
                      gnss_t_s=g.t_s if g is not None else np.zeros(0), aiding_t_s=pb.meas.aiding_times(),
                      timings=timings, diagnostics=diag,
                      notes=tuple(pb.meas.notes) + tuple(pb.align.notes))


class _Recorder:
    """Per-keyframe estimates as the window produces them."""

    def __init__(self, K: int) -> None:
        self.P = np.full((K, 3), np.nan)
        self.V = np.full((K, 3), np.nan)
        self.R = np.full((K, 3, 3), np.nan)
        self.bias = np.full((K, 6), np.nan)
        self.cov_pose = np.full((K, 6, 6), np.nan)
        self.cov_v = np.full((K, 3, 3), np.nan)
        self.cov_state = np.full((K, 9, 9), np.nan)
        self.fP = np.full((K, 3), np.nan)
        self.fV = np.full((K, 3), np.nan)
        self.fR = np.full((K, 3, 3), np.nan)
        self.f_cov_pose = np.full((K, 6, 6), np.nan)
        self.f_cov_v = np.full((K, 3, 3), np.nan)
        self.used = np.zeros(K, int)
        self.rejected = np.zeros(K, int)
        self.seen = np.full(K, np.nan)

    def record(self, values: gtsam.Values, marg: gtsam.Marginals | None, nodes: np.ndarray,
               qc: tuple[np.ndarray, np.ndarray] | None, *, lagged: bool) -> None:
        P, V_, R, cp, cv = (self.P, self.V, self.R, self.cov_pose, self.cov_v) if lagged else \
            (self.fP, self.fV, self.fR, self.f_cov_pose, self.f_cov_v)
        for i in nodes:
            i = int(i)
            pose = values.atPose3(X(i))
            P[i] = pose.translation()
            R[i] = pose.rotation().matrix()
            V_[i] = values.atVector(V(i))
            if marg is not None and lagged:
                kv = gtsam.KeyVector()
                kv.append(X(i))
                kv.append(V(i))
                J = marg.jointMarginalCovariance(kv).fullMatrix()  # [rot, trans (body), vel (ENU)]
                self.cov_state[i], cp[i], cv[i] = J, J[:6, :6], J[6:, 6:]
            elif marg is not None:
                cp[i] = marg.marginalCovariance(X(i))
                cv[i] = marg.marginalCovariance(V(i))
            if lagged:
                self.bias[i] = values.atConstantBias(B(i)).vector()
        if qc is not None:
            self.used[nodes], self.rejected[nodes] = qc

    def result(self, t_nodes: FloatArray, **kw: Any) -> PassResult:
        return PassResult(t_s=t_nodes, enu_p=self.P, enu_v=self.V, enu_R_body=self.R, bias=self.bias,
                          cov_pose=self.cov_pose, cov_v=self.cov_v, cov_state=self.cov_state,
                          filtered_enu_p=self.fP, filtered_enu_v=self.fV,
                          filtered_enu_R_body=self.fR, filtered_cov_pose=self.f_cov_pose,
                          filtered_cov_v=self.f_cov_v, aiding_used=self.used, aiding_rejected=self.rejected,
                          seen_t_s=self.seen, **kw)


def _run(args: tuple[Flight, Rig, WindowOptions, bool]) -> PassResult:
    flight, rig, opts, backward = args
    return run_pass(flight, rig, opts, backward=backward)


def run_both(flight: Flight, rig: Rig, opts: WindowOptions) -> tuple[PassResult, PassResult]:
    """Forward and backward passes, in two processes when ``opts.parallel``."""
    if opts.parallel:
        with cf.ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("fork")) as ex:
            fw = ex.submit(_run, (flight, rig, opts, False))
            bw = ex.submit(_run, (flight, rig, opts, True))
            return fw.result(), bw.result()
    return run_pass(flight, rig, opts, backward=False), run_pass(flight, rig, opts, backward=True)


def solve_window(flight: Flight, rig: Rig, method: Method | str = Method.COMBINED,
                 options: WindowOptions | None = None) -> Solution:
    """Solve with the sliding window: ``forward``, ``backward`` or ``combined``.

    Args:
        flight: the flight (raw IMU; the rig is applied here).
        rig: the sensor rig.
        method: which pass, or the fusion of both.
        options: window options.

    Returns:
        The solution at the keyframes: the fixed-lag estimate for one pass (with the filtered
        estimate in ``extra`` as ``filt_*`` columns), or the fused one with QC columns.

    Raises:
        SolverError: if the data cannot support a solution, or the method is not a window one.
    """
    m = Method(method)
    opts = options or WindowOptions()
    t0 = time.perf_counter()
    text = _opts_text(opts)
    if m in (Method.FORWARD, Method.BACKWARD):
        r = run_pass(flight, rig, opts, backward=m is Method.BACKWARD)
        traj = pass_trajectory(r, method=m.value, options=text)
        return Solution(trajectory=traj, method=m, timings_s=dict(r.timings),
                        diagnostics=dict(r.diagnostics))
    if m is not Method.COMBINED:
        raise SolverError(f"solve_window: method {m.value!r} is not a sliding-window method")
    fw, bw = run_both(flight, rig, opts)
    t1 = time.perf_counter()
    traj = fuse_passes(fw, bw, opts.fusion, options=text)
    timings = {"forward": fw.timings["total"], "backward": bw.timings["total"],
               "fusion": time.perf_counter() - t1, "total": time.perf_counter() - t0}
    diag = {"forward": dict(fw.diagnostics), "backward": dict(bw.diagnostics),
            "forward_trajectory": pass_trajectory(fw, method="forward", options=text),
            "backward_trajectory": pass_trajectory(bw, method="backward", options=text)}
    return Solution(trajectory=traj, method=m, timings_s=timings, diagnostics=diag)


def _opts_text(opts: WindowOptions) -> str:
    so, fo = opts.solver, opts.fusion
    return (f"window_nodes={opts.window_nodes}, step_nodes={opts.step_nodes}, "
            f"max_node_spacing_s={so.max_node_spacing_s}, snap_threshold_s={so.snap_threshold_s}, "
            f"second_stage={so.second_stage}, weighting={fo.weighting.value}, "
            f"decay_time_s={fo.decay_time_s}, decay_power={fo.decay_power}")


__all__ = ["WindowOptions", "run_pass", "run_both", "solve_window"]
