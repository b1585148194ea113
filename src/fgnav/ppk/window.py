# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Forward and backward sliding-window factor graphs and their fusion (``combined``).

Keyframes, factors and robustness are the batch smoother's (:mod:`fgnav.ppk.problem`: one GNSS
factor path, Gauss-Markov GNSS error states, station association), so the window, the batch and
the EKF see the same factors. The window holds ``window_nodes`` keyframes. A step inserts
``step_nodes`` keyframes at the front (initial values: the IMU-propagated attitude and bias of the
neighbouring estimate, position and velocity from the aiding fixes where there are any, the IMU
prediction in aiding gaps), optimizes the window with :func:`fgnav.ppk.lm.optimize` (the robust
second stage of the batch smoother applied to the window's factors), checks it against the
GNSS and station data (:func:`window_consistency`) and re-initializes it when it fails, then
marginalizes the keyframes beyond ``window_nodes`` at the back.

The marginalization eliminates the leaving keyframes one at a time in pass order (the same
Schur complement as eliminating them together, :mod:`fgnav.ppk.marginalize`). Each elimination
step is one step of an information filter on the linearized factors, so it also gives each
keyframe's *causal* estimates for free: the *predicted* one (every factor before the keyframe)
and the *filtered* one (plus the keyframe's own aiding), with their covariance over the
navigation state and the IMU bias. The fusion (:mod:`fgnav.ppk.fusion`) combines the forward
filtered and the backward predicted estimates, which rest on disjoint factors, as a two-filter
smoother. The *fixed-lag* estimate (the window's when the keyframe leaves it, lag between
``window_nodes - step_nodes`` and ``window_nodes`` keyframes) is the single-pass product
(``forward``, ``backward``).

The backward pass is the same code with the node order reversed: insertion at decreasing
times, marginalization of the latest keyframes, alignment and prior at the end of the flight
(:func:`fgnav.ppk.align.align` with ``at_end``), the Gauss-Markov chain factored from its last
epoch (:meth:`fgnav.ppk.factors.blocks.GaussMarkovRows.reversed`). The IMU factors are the same
objects as forward.

Memory per step is bounded by the window; the whole-flight preintegration and aiding rows are
built once (linear in the flight length) and sliced per step.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import math
import multiprocessing as mp
import pickle
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import gtsam
import numpy as np

from fgnav import progress
from fgnav._blas import single_threaded
from fgnav._typing import FloatArray
from fgnav.core.state import NavStates
from fgnav.core.streams import FlightStreams
from fgnav.errors import SolverError
from fgnav.frames import rot_z
from fgnav.io.flight import Flight
from fgnav.ppk.factors.blocks import (
    GaussMarkovRows,
    GnssPositionBlock,
    GnssVelocityBlock,
    StationBlock,
    nav_states,
)
from fgnav.ppk.factors.noise import noise_model
from fgnav.ppk.fusion import (
    STATE_DIM,
    PassEstimate,
    PassResult,
    SharedStates,
    Weighting,
    fuse_passes,
    pass_trajectory,
)
from fgnav.ppk.keys import INDEX_MASK, B, V, X, v_keys, x_keys
from fgnav.ppk.lm import DampingCache, LmParams, LmResult, LmStatus, linearize, optimize, optimize_descending
from fgnav.ppk.marginalize import (
    dense_hessian,
    joint_marginal_covariance,
    linear_prior,
    marginals_from_hessians,
    pinv_psd,
)
from fgnav.ppk.measurements import as_streams
from fgnav.ppk.problem import Problem, bias_prior_sigma, build_problem, update
from fgnav.ppk.problem.extra import ExtraState
from fgnav.ppk.solution import Method, Solution
from fgnav.ppk.window_problem import WindowOptions
from fgnav.rig import Rig

logger = logging.getLogger(__name__)

_X_CHR = ord("x")
_INDEX_BITS = 56  # gtsam.Symbol: 8-bit character, 56-bit index (fgnav.ppk.keys)


class _Chain:
    """The GNSS Gauss-Markov chain of a pass: which ``G`` keys and steps belong to which keyframe."""

    def __init__(self, pb: Problem, pos: np.ndarray, backward: bool) -> None:
        gm = pb.rows.gauss_markov
        self.gm: GaussMarkovRows | None = None
        if gm is None:
            return
        nodes = pb.rows.node_gnss
        self.gm = gm.reversed() if backward else gm
        self.node = nodes[::-1].copy() if backward else nodes.copy()  # node of each chain epoch
        self.cpos = pos[self.node]  # pass position of each chain epoch
        m = len(self.node)
        # a G state leaves with the keyframe of the next chain epoch (its last factor, the step into it)
        nxt = np.append(self.cpos[1:], self.cpos[-1]) if m else self.cpos
        self.release = np.maximum(nxt, self.cpos)
        self.keys = self.gm.g_keys
        self.pos_of_key = {int(k): int(p) for k, p in zip(self.keys, self.cpos, strict=True)}
        self.by_node: dict[int, list[int]] = {}
        for k, n in zip(self.keys, self.node, strict=True):
            self.by_node.setdefault(int(n), []).append(int(k))
        self.by_release: dict[int, list[int]] = {}
        for k, p in zip(self.keys.tolist(), self.release.tolist(), strict=True):
            self.by_release.setdefault(int(p), []).append(int(k))
        # the chain runs in pass order, so its positions increase: ranges of epochs by binary search
        self.sorted = bool(np.all(np.diff(self.cpos) >= 0))

    def keys_at(self, node: int) -> list[int]:
        """G keys of the GNSS epochs at a keyframe."""
        return self.by_node.get(node, []) if self.gm is not None else []

    def block(self, p_lo: int, p_hi: int) -> GaussMarkovRows | None:
        """The chain factors whose later epoch sits on pass positions ``p_lo..p_hi``."""
        if self.gm is None or not len(self.cpos):
            return None
        if self.sorted:  # epochs a..b-1 are inside: steps into them are a-1..b-2
            a, b = int(np.searchsorted(self.cpos, p_lo, "left")), int(np.searchsorted(self.cpos, p_hi, "right"))
            links = np.arange(max(a - 1, 0), b - 1) if b > a else np.zeros(0, int)
            prior = bool(a == 0 and b > 0)
        else:
            inside = (self.cpos >= p_lo) & (self.cpos <= p_hi)
            links = np.flatnonzero(inside[1:])
            prior = bool(inside[0])
        if not len(links) and not prior:
            return None
        return self.gm.take(links, prior)

    def node_at(self, p: int) -> int:
        """The keyframe of the first chain epoch at pass position ``p``."""
        i = int(np.searchsorted(self.cpos, p, "left")) if self.sorted else int(np.flatnonzero(self.cpos == p)[0])
        return int(self.node[i])

    def released_at(self, p: int) -> list[int]:
        """G keys eliminated with the keyframe at pass position ``p``."""
        if self.gm is None:
            return []
        return self.by_release.get(int(p), [])

    def dangling(self, values: gtsam.Values, p_first_kept: int) -> list[int]:
        """G keys in ``values`` whose keyframe has left but whose chain step has not."""
        if self.gm is None:
            return []
        return [int(k) for k, p in zip(self.keys, self.cpos, strict=True) if p < p_first_kept and values.exists(int(k))]


@dataclass
class _Step:
    """Outcome of one window optimization."""

    result: LmResult
    consistent: bool
    fraction_bad: float
    reinit: str = ""
    norms: dict[str, FloatArray] = field(default_factory=dict)
    """Nominal whitened group norms at ``result.values`` of the window's GNSS and station rows, by
    the name of their block in the flight's rows (:func:`fgnav.ppk.problem.update` takes them)."""
    blocks: list[Any] = field(default_factory=list)
    """The window's blocks, holding their evaluation at ``result.values`` where the optimizer kept
    one (the marginalization's linearization there takes it, :func:`_hand_over`)."""


def window_consistency(
    blocks: list[Any],
    values: gtsam.Values,
    gnss_sigma: float,
    track_sigma: float,
    norms: dict[str, FloatArray] | None = None,
) -> tuple[int, float]:
    """Rows checked and fraction of them beyond the outlier thresholds, at ``values``.

    A converged window fits its GNSS and station data up to a few outliers; one that has diverged
    (a wrong attitude, a poor start) misfits most of it. Norms are with the nominal sigmas
    (``norms``: those of the blocks already evaluated at ``values``, as :func:`_block_norms`).
    """
    n = bad = 0
    known = norms or {}
    for blk in blocks:
        if isinstance(blk, GnssPositionBlock):
            x = (known["gnss_pos"] if "gnss_pos" in known else blk.norms(values))[:, 0]
            thr = gnss_sigma
        elif isinstance(blk, StationBlock):
            x = (known["stations"] if "stations" in known else blk.norms(values))[blk.active]
            thr = track_sigma
        else:
            continue
        n += len(x)
        bad += int(np.sum(~(x <= thr)))
    return n, (bad / n if n else 0.0)


@single_threaded
def run_pass(
    flight: Flight | FlightStreams,
    rig: Rig,
    options: WindowOptions | None = None,
    *,
    backward: bool = False,
    lagged_covariance: bool = True,
) -> PassResult:
    """Run one sliding-window pass over the flight.

    Args:
        flight: the flight (raw IMU).
        rig: the sensor rig.
        options: window options.
        backward: run from the last keyframe to the first.
        lagged_covariance: compute the fixed-lag covariance (gtsam ``Marginals`` of each window;
            the two-filter fusion does not need it).

    Returns:
        Per-keyframe fixed-lag, filtered and predicted estimates with covariances and QC.

    Raises:
        SolverError: if the data cannot support a solution.
    """
    opts = options or WindowOptions()
    po = opts.problem
    t_start, c_start = time.perf_counter(), time.process_time()
    direction = "backward" if backward else "forward"
    pb = build_problem(flight, rig, po, backward=backward, alignment=opts.start_alignment)
    state = pb.rows.new_state()
    K = pb.n_nodes
    order = np.arange(K)[::-1] if backward else np.arange(K)
    pos = np.empty(K, int)
    pos[order] = np.arange(K)
    chain = _Chain(pb, pos, backward)
    aided = _aided_nodes(pb)
    W, S = opts.window_nodes, opts.step_nodes
    rec = _Recorder(
        K, lagged_covariance, pb.extra, backward=backward, gm_sigma=None if chain.gm is None else chain.gm.sigma
    )
    values = gtsam.Values()
    priors: list[gtsam.NonlinearFactor] = []
    a = b = 0  # window = order[a:b]
    n_steps = iters = stage2 = 0
    not_converged: dict[str, int] = {}
    reinits: list[str] = []
    covariance_fallbacks = 0
    t_opt = t_marg = t_cov = 0.0
    bootstrap = replace(po.lm, max_iterations=max(po.lm.max_iterations, opts.bootstrap_iterations))
    damping = DampingCache()  # consecutive windows share most variables and their damping priors
    bar = progress.task(f"{'backward' if backward else 'forward'} pass", total=-(-K // S), unit="windows")
    while b < K:
        new = order[b : min(b + S, K)]
        _insert(pb, chain, values, new, b == 0, backward, aided)
        b += len(new)
        win = order[a:b]
        lo, hi = int(win.min()), int(win.max())
        t0 = time.perf_counter()
        lm = bootstrap if a == 0 else po.lm
        step = _solve_window(pb, chain, opts, values, priors, state, lo, hi, a, b, lm, damping)
        if not step.consistent and opts.reinitialize:
            step, priors = _recover(
                pb, chain, opts, values, priors, state, order, lo, hi, a, b, aided, bootstrap, step, damping
            )
            if step.reinit:
                reinits.append(f"{pb.t_nodes[lo]:.1f}-{pb.t_nodes[hi]:.1f} s: {step.reinit}")
        r = step.result
        evaluated = step.blocks  # the blocks holding their evaluation at r.values (for the sweep)
        iters += r.iterations
        if po.second_stage and step.consistent and update(state, pb.rows, r.values, po, lo, hi, step.norms):
            graph, blocks = _factors(pb, chain, lo, hi, a, b, priors, state)
            last = [e.key for e in pb.extra]
            r2 = optimize(graph, r.values, po.lm, None, blocks, last_keys=last, forget=False, cache=damping)
            iters += r2.iterations
            stage2 += 1
            _forget(evaluated)
            if r2.status not in (LmStatus.NOT_FINITE, LmStatus.INDETERMINATE):
                r, evaluated = r2, blocks
            else:
                _forget(blocks)
                evaluated = []
        values = r.values
        if not r.converged:
            not_converged[r.status.value] = not_converged.get(r.status.value, 0) + 1
        t1 = time.perf_counter()
        t_opt += t1 - t0
        n_out = max(0, (b - a) - W) if b < K else b - a
        leaving = order[a : a + n_out]
        if lagged_covariance and n_out:  # the window's factors again only for its marginals
            graph, blocks = _factors(pb, chain, lo, hi, a, b, priors, state)
            covariance_fallbacks += rec.lagged_covariance(graph, blocks, values, leaving)
        rec.record_lagged(values, leaving, pb.qc_counts(leaving, state), step.consistent, chain.keys_at)
        if n_out:
            rec.gnss_nis[int(leaving.min()) : int(leaving.max()) + 1] = _gnss_nis(
                pb, values, int(leaving.min()), int(leaving.max()), evaluated, (lo, hi)
            )
        rec.seen[leaving] = pb.t_nodes[new[-1]]
        t2 = time.perf_counter()
        t_cov += t2 - t1
        if n_out:
            nxt = int(order[a + n_out]) if a + n_out < K else None
            priors = _sweep(pb, chain, pos, values, priors, state, leaving, nxt, backward, rec, evaluated, (lo, hi))
            a += n_out
        _forget(evaluated)  # (``values`` is modified from here on)
        t_marg += time.perf_counter() - t2
        n_steps += 1
        bar.advance()
    bar.close()
    timings = dict(pb.timings)
    timings.update(optimize=t_opt, covariance=t_cov, marginalize=t_marg, total=time.perf_counter() - t_start)
    timings["cpu"] = time.process_time() - c_start  # the pass's CPU time (wall time depends on the machine's load)
    g = pb.meas.gnss
    diag = {
        "direction": direction,
        "nodes": K,
        "steps": n_steps,
        "iterations": iters,
        "stage2_steps": stage2,
        "zupt_nodes": int(pb.zupt.sum()),
        "nonholonomic_nodes": len(pb.rows.node_nhc),
        "windows_not_converged": not_converged,
        "reinitialized": reinits,
        "inconsistent_nodes": int((~rec.consistent).sum()),
        "covariance_fallbacks": covariance_fallbacks,
        "gnss_error_states": chain.gm is not None,
        **state.counts(),
    }
    for msg in reinits:
        logger.warning("%s pass: window re-initialized at %s", direction, msg)
    if diag["inconsistent_nodes"]:
        logger.warning(
            "%s pass: %d keyframes from windows that stayed inconsistent with the GNSS/station data",
            direction,
            diag["inconsistent_nodes"],
        )
    logger.info(
        "%s pass: %d keyframes, %d steps, %d LM iterations (%.2f s)", direction, K, n_steps, iters, timings["total"]
    )
    return rec.result(
        pb.t_nodes,
        backward=backward,
        origin=pb.meas.origin,
        gnss_t_s=g.t_s if g is not None else np.zeros(0),
        aiding_t_s=pb.meas.aiding_times(),
        timings=timings,
        diagnostics=diag,
        notes=tuple(pb.meas.notes) + tuple(pb.align.notes),
    )


def _aided_nodes(pb: Problem, max_gap_s: float = 1.5) -> np.ndarray:
    """Keyframes with a position fix within ``max_gap_s`` on both sides (their initial position is the fix's)."""
    ta = np.sort(pb.meas.aiding_times())
    t = pb.t_nodes
    if not len(ta):
        return np.zeros(len(t), bool)
    j = np.searchsorted(ta, t)
    before = np.where(j > 0, t - ta[np.maximum(j - 1, 0)], np.inf)
    after = np.where(j < len(ta), ta[np.minimum(j, len(ta) - 1)] - t, np.inf)
    exact = np.isclose(np.minimum(before, after), 0.0, atol=1e-6)
    return exact | ((before <= max_gap_s) & (after <= max_gap_s))


def _insert(
    pb: Problem, chain: _Chain, values: gtsam.Values, new: np.ndarray, first: bool, backward: bool, aided: np.ndarray
) -> None:
    """Initial values of the keyframes entering the window.

    The attitude and bias come from the neighbouring estimate through the IMU; the position and
    velocity from the aiding fixes (the batch smoother's initial values) where there are any,
    so that a poor attitude cannot drag a whole window away, and from the IMU prediction in gaps.
    """
    for n, i in enumerate(int(x) for x in new):
        if first and n == 0:
            pb.insert_extra(values)  # flight-wide calibration states: never marginalized, carried by the prior
            # keyword arguments pick gtsam's overload at once (positionally ~60 are tried first)
            values.insert(j=X(i), pose3=gtsam.Pose3(gtsam.Rot3(pb.R_init[i]), pb.P_init[i]))
            values.insert(V(i), pb.V_init[i])
            values.insert(j=B(i), constant_bias=gtsam.imuBias.ConstantBias())
        else:
            prev = i + (1 if backward else -1)
            st, bias = pb.predict(values, prev, i)
            p, v = (pb.P_init[i], pb.V_init[i]) if aided[i] else (st.position(), st.velocity())
            values.insert(j=X(i), pose3=gtsam.Pose3(st.attitude(), p))
            values.insert(V(i), v)
            values.insert(j=B(i), constant_bias=bias)
        for k in chain.keys_at(i):
            values.insert(k, np.zeros(3))


def _factors(
    pb: Problem,
    chain: _Chain,
    lo: int,
    hi: int,
    p_lo: int,
    p_end: int,
    priors: list[gtsam.NonlinearFactor],
    state: Any,
) -> tuple[gtsam.NonlinearFactorGraph, list[Any]]:
    """The window's graph (nodes ``lo..hi``, pass positions ``p_lo..p_end-1``) and its blocks."""
    graph, _ = pb.factors(lo, hi, lo, hi - 1, priors, state)
    blocks = pb.rows.select(lo, hi, state)
    gm = chain.block(p_lo, p_end - 1)
    if gm is not None:
        blocks.append(gm)
    return graph, blocks


_BLOCK_NAMES = ((GnssPositionBlock, "gnss_pos"), (GnssVelocityBlock, "gnss_vel"), (StationBlock, "stations"))
"""The window's model blocks the checks evaluate, and the name of their rows in the flight's rows."""


def _block_norms(blocks: list[Any], values: gtsam.Values) -> dict[str, FloatArray]:
    """Nominal whitened group norms at ``values`` of the window's GNSS and station blocks, by name.

    Called on an optimizer's result before the blocks' ``forget``: their kept evaluation there
    gives the norms without a model call (``ModelBlock.norms``).
    """
    out: dict[str, FloatArray] = {}
    for blk in blocks:
        for kind, name in _BLOCK_NAMES:
            if isinstance(blk, kind):
                out[name] = blk.norms(values)
    return out


def _check(pb: Problem, blocks: list[Any], r: LmResult, opts: WindowOptions) -> _Step:
    if r.status in (LmStatus.NOT_FINITE, LmStatus.INDETERMINATE) or not math.isfinite(r.final_error):
        _forget(blocks)
        return _Step(r, False, 1.0)
    po = opts.problem
    norms = _block_norms(blocks, r.values)
    n, frac = window_consistency(blocks, r.values, po.gnss_outlier_sigma, po.track_outlier_sigma, norms)
    ok = n < opts.min_check_rows or frac <= opts.max_bad_fraction
    return _Step(r, ok, frac, norms=norms, blocks=blocks)


def _forget(blocks: list[Any]) -> None:
    for b in blocks:
        getattr(b, "forget", lambda: None)()


def _solve_window(
    pb: Problem,
    chain: _Chain,
    opts: WindowOptions,
    values: gtsam.Values,
    priors: list[gtsam.NonlinearFactor],
    state: Any,
    lo: int,
    hi: int,
    a: int,
    b: int,
    lm: LmParams,
    damping: DampingCache | None = None,
) -> _Step:
    graph, blocks = _factors(pb, chain, lo, hi, a, b, priors, state)
    last = [e.key for e in pb.extra]  # flight-wide states: eliminated last
    if a == 0 and b >= pb.n_nodes:
        # the whole flight in a window that starts from the alignment (nothing marginalized, no
        # later window to carry on from it), which may be far (a heading unknown to 180 deg): as
        # the batch smoother, it is given more runs while it is still descending at its limit.
        # A first window with more to come is not: the next windows go on converging it (a
        # 120 s paper flight's backward pass: 80 more iterations, the same output)
        res = optimize_descending(graph, values, lm, blocks, last_keys=last, forget=False, cache=damping)
        return _check(pb, blocks, res, opts)
    res = optimize(graph, values, lm, None, blocks, last_keys=last, forget=False, cache=damping)
    return _check(pb, blocks, res, opts)  # (the blocks' evaluation kept at the result gives the checks' norms)


def _recover(
    pb: Problem,
    chain: _Chain,
    opts: WindowOptions,
    values: gtsam.Values,
    priors: list[gtsam.NonlinearFactor],
    state: Any,
    order: np.ndarray,
    lo: int,
    hi: int,
    a: int,
    b: int,
    aided: np.ndarray,
    lm: LmParams,
    failed: _Step,
    damping: DampingCache | None = None,
) -> tuple[_Step, list[gtsam.NonlinearFactor]]:
    """Re-initialize a window that failed its consistency check.

    1. The window's positions and velocities from the aiding fixes (attitude and bias kept), with
       the prior from the past, optimized longer.
    2. A restart: the prior from the past dropped (it is what pulled the window away), a loose
       prior on the oldest keyframe (the fixes' position and velocity, the current roll and pitch
       with 0.1 rad, yaw hypotheses 90 deg apart with 0.5 rad), the best consistent hypothesis kept.

    Returns the best step (``reinit`` says what was done) and the priors to carry on with.
    """
    nodes = order[a:b]
    best = failed
    v1 = gtsam.Values(values)
    for i in (int(x) for x in nodes):
        if aided[i]:
            v1.update(X(i), gtsam.Pose3(v1.atPose3(X(i)).rotation(), pb.P_init[i]))
            v1.update(V(i), pb.V_init[i])
    s1 = _solve_window(pb, chain, opts, v1, priors, state, lo, hi, a, b, lm, damping)
    if s1.consistent:
        s1.reinit = f"positions from the fixes (bad fraction {failed.fraction_bad:.2f} -> {s1.fraction_bad:.2f})"
        return s1, priors
    if s1.result.final_error < best.result.final_error:
        best = s1
    first = int(order[a])
    restart_priors = _restart_priors(pb, chain, values, first, a)
    tried = []
    for yaw_deg in (0.0, 90.0, 180.0, -90.0):
        v2 = gtsam.Values(v1)
        Rz = rot_z(math.radians(yaw_deg))
        for i in (int(x) for x in nodes):
            R = Rz @ v1.atPose3(X(i)).rotation().matrix()
            p = pb.P_init[i] if aided[i] else v1.atPose3(X(i)).translation()
            v2.update(X(i), gtsam.Pose3(gtsam.Rot3(R), p))
            v2.update(V(i), pb.V_init[i] if aided[i] else Rz @ v1.atVector(V(i)))
        pri = restart_priors(v2)
        s2 = _solve_window(pb, chain, opts, v2, pri, state, lo, hi, a, b, lm, damping)
        tried.append((s2, pri, yaw_deg))
        if s2.consistent:
            break
    ok = [x for x in tried if x[0].consistent]
    if ok:
        s2, pri, yaw_deg = min(ok, key=lambda x: x[0].result.final_error)
        s2.reinit = (
            f"restarted without the past (yaw hypothesis {yaw_deg:+.0f} deg; bad fraction "
            f"{failed.fraction_bad:.2f} -> {s2.fraction_bad:.2f})"
        )
        return s2, pri
    best.reinit = f"still inconsistent after re-initialization (bad fraction {best.fraction_bad:.2f})"
    return best, priors


def _restart_priors(pb: Problem, chain: _Chain, values: gtsam.Values, first: int, a: int) -> Any:
    po = pb.opts
    rig = pb.rig
    dangling = chain.dangling(values, a)
    gm = chain.gm

    def make(v: gtsam.Values) -> list[gtsam.NonlinearFactor]:
        pose = v.atPose3(X(first))
        out: list[gtsam.NonlinearFactor] = [
            gtsam.PriorFactorPose3(
                X(first), pose, noise_model(np.array([0.1, 0.1, 0.5, *[po.initial_position_sigma] * 3]))
            ),
            gtsam.PriorFactorVector(V(first), v.atVector(V(first)), noise_model(np.full(3, po.initial_velocity_sigma))),
            gtsam.PriorFactorConstantBias(
                B(first),
                gtsam.imuBias.ConstantBias(),
                noise_model(bias_prior_sigma(rig, pb.env)),
            ),
        ]
        # the flight-wide calibration states lose the past with the prior: their rig prior again
        out += [e.prior() for e in pb.extra]
        if gm is not None:
            for k in dangling:  # the stationary marginal of the GNSS error process
                out.append(gtsam.PriorFactorVector(k, np.zeros(3), noise_model(np.asarray(gm.sigma, float))))
        return out

    return make


def _gnss_nis(
    pb: Problem,
    values: gtsam.Values,
    lo: int,
    hi: int,
    evaluated: Sequence[Any] = (),
    window: tuple[int, int] = (0, -1),
) -> FloatArray:
    """Per-node mean squared normalized GNSS position residual on nodes ``lo..hi`` (NaN without GNSS).

    ``evaluated``: the blocks of the window on nodes ``window`` (inclusive), whose evaluation kept
    at ``values`` gives the norms without a model call.
    """
    out = np.full(hi - lo + 1, np.nan)
    gp = pb.rows.gnss_pos
    if gp is None:
        return out
    m = pb.rows.rows_on(pb.rows.node_gnss, lo, hi)
    if not len(m):
        return out
    x: FloatArray | None = None
    for w in evaluated:
        if isinstance(w, GnssPositionBlock) and w.holds(values):
            at = _positions(pb.rows.rows_on(pb.rows.node_gnss, *window), m)
            if at is not None:
                x = w.norms(values)[at, 0]
    if x is None:
        x = gp.take(m).norms(values)[:, 0]
    r2 = x**2 / 3.0
    nodes = pb.rows.node_gnss[m] - lo
    s = np.bincount(nodes, r2, minlength=len(out))
    c = np.bincount(nodes, minlength=len(out))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(c > 0, s / np.maximum(c, 1), np.nan)
    return out


def _positions(outer: np.ndarray, inner: np.ndarray) -> np.ndarray | None:
    """Indices into ``outer`` (ascending row indices) of the rows ``inner``, or None if one is missing."""
    at = np.searchsorted(outer, inner)
    if len(inner) and (at.max() >= len(outer) or not np.array_equal(outer[at], inner)):
        return None
    return at


def _hand_over(pb: Problem, evaluated: Sequence[Any], blk: Any, window: tuple[int, int], lo: int, hi: int) -> Any:
    """``blk`` (the rows on nodes ``lo..hi``), given the evaluation a window block holds of its rows.

    ``evaluated``: the blocks of the window on nodes ``window`` (inclusive), each with the rows
    :meth:`~fgnav.ppk.problem.rows.AidingRows.select` gave it.
    """
    r = pb.rows
    for block, nodes in (
        (r.gnss_pos, r.node_gnss),
        (r.gnss_vel, r.node_vel),
        (r.stations, r.node_st),
        (r.nhc, r.node_nhc),
    ):
        if block is None or type(blk) is not type(block):
            continue
        for w in evaluated:
            if type(w) is type(blk):
                at = _positions(r.rows_on(nodes, *window), r.rows_on(nodes, lo, hi))
                return (w, at) if at is not None else None
    return None


def _node_of_factor(f: gtsam.GaussianFactor) -> int:
    for k in f.keys():
        if k >> _INDEX_BITS == _X_CHR:  # gtsam.Symbol's character (the pose key of a keyframe)
            return int(k & INDEX_MASK)
    return -1


def _sweep(
    pb: Problem,
    chain: _Chain,
    pos: np.ndarray,
    values: gtsam.Values,
    priors: list[gtsam.NonlinearFactor],
    state: Any,
    leaving: np.ndarray,
    nxt: int | None,
    backward: bool,
    rec: _Recorder,
    evaluated: Sequence[Any] = (),
    window: tuple[int, int] = (0, -1),
) -> list[gtsam.NonlinearFactor]:
    """Marginalize the leaving keyframes one at a time, recording their causal estimates.

    ``evaluated``: the blocks of the window on nodes ``window`` (inclusive); the leaving rows' linearization at
    ``values`` takes the evaluation they kept there (the same numbers, no model call).

    Returns the prior on what stays (the first kept keyframe and the G states still waiting for
    their chain step), as linear-container factors; empty at the end of the flight.
    """
    steps: dict[int, list[gtsam.GaussianFactor]] = {int(j): [] for j in leaving}
    D = gtsam.GaussianFactorGraph()
    for f in priors:
        D.push_back(f.linearize(values))
    start = pb.start_node
    if start in steps:
        for f in pb.start_priors:
            steps[start].append(f.linearize(values))
    for j in steps:
        if pb.zupt[j]:
            steps[j].append(gtsam.PriorFactorVector(V(j), np.zeros(3), pb.zupt_noise).linearize(values))
    m_lo, m_hi = int(leaving.min()), int(leaving.max())
    for blk in pb.rows.select(m_lo, m_hi, state):
        src = _hand_over(pb, evaluated, blk, window, m_lo, m_hi)
        if src is not None:
            src[0].hand_kept(blk, src[1], values)
        for jf in blk.linearize(values):
            steps[_node_of_factor(jf)].append(jf)
    p_lo, p_hi = int(pos[leaving[0]]), int(pos[leaving[-1]])
    gm = chain.block(p_lo, p_hi)
    # the chain's steps into a keyframe's G states are process knowledge, not its data: they go
    # in before its predicted estimate (the backward prediction then holds the keyframe's own G;
    # the navigation marginal is unchanged, the new G being free)
    gm_steps: dict[int, list[gtsam.GaussianFactor]] = {}
    if gm is not None:
        for jf in gm.linearize(values):
            p = max(chain.pos_of_key[int(k)] for k in jf.keys())
            gm_steps.setdefault(chain.node_at(p), []).append(jf)
    order_after = list(int(x) for x in leaving[1:]) + ([nxt] if nxt is not None else [None])
    for j, after in zip((int(x) for x in leaving), order_after, strict=True):
        g_at = chain.keys_at(j)
        for gf in gm_steps.get(j, ()):
            D.push_back(gf)
        rec.record_causal(values, D, j, predicted=True, g_key=g_at[0] if len(g_at) == 1 else None)
        for gf in steps[j]:
            D.push_back(gf)
        rec.record_causal(values, D, j, predicted=False, g_key=g_at[0] if len(g_at) == 1 else None)
        if after is not None:
            D.push_back(pb.imu_factors[after if backward else j].linearize(values))
        drop = [X(j), V(j), B(j)] + [k for k in chain.released_at(int(pos[j])) if D.keys().count(k)]
        ordering = gtsam.Ordering()
        for k in drop:
            ordering.push_back(k)
        _, D = D.eliminatePartialMultifrontal(ordering)
        for k in drop:
            values.erase(k)
    rec.flush()
    if nxt is None:
        return []
    return [*linear_prior(D, values)]


_Pending = tuple[str, int, FloatArray, FloatArray, gtsam.Pose3, FloatArray, FloatArray, FloatArray | None, bool]
"""A causal estimate to solve: kind, keyframe, information matrix and vector, linearization point
(pose, velocity, bias, the shared states or None when they are not recorded with it), and whether
the G state's stationary prior is still to be inserted into the system (:func:`_insert_priors`)."""


def _insert_priors(H: FloatArray, eta: FloatArray, at: int, info_diag: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Systems ``H`` (m, n, n), ``eta`` (m, n) with independent variables of information ``diag(info_diag)`` added.

    The new variables go in at index ``at``; the stack is done at once (one call per flush, not
    one per keyframe: 0.15 s of a 600 s pass's marginalization).
    """
    m, n, k = H.shape[0], H.shape[1], len(info_diag)
    idx = np.r_[0:at, at + k : n + k]
    H2 = np.zeros((m, n + k, n + k))
    H2[:, idx[:, None], idx[None, :]] = H
    H2[:, at : at + k, at : at + k] = np.diag(info_diag)
    e2 = np.zeros((m, n + k))
    e2[:, idx] = eta
    return H2, e2


class _Recorder:
    """Per-keyframe estimates as the window produces them."""

    def __init__(
        self,
        K: int,
        lagged_covariance: bool = True,
        extra: Sequence[ExtraState] = (),
        *,
        backward: bool = False,
        gm_sigma: FloatArray | None = None,
    ) -> None:
        self.K = K
        shape = (K, STATE_DIM, STATE_DIM)
        # the flight-wide states, recorded jointly with the causal estimate the fusion uses
        # (fusion.SharedStates: forward filtered, backward predicted), and after them the GNSS
        # Gauss-Markov error state of the keyframe's own GNSS epoch: the past's and the future's
        # fixes share that error, so their estimates are independent only given it
        self.extra_keys = [e.key for e in extra]
        self.g_sigma = None if gm_sigma is None else np.asarray(gm_sigma, float)
        self.g_at = STATE_DIM + sum(e.dim for e in extra)  # where the G components start
        m = self.g_at - STATE_DIM + (0 if self.g_sigma is None else 3)
        self.m = m
        prior = [e.variable_prior_sigma**-2 for e in extra] + ([self.g_sigma**-2] if self.g_sigma is not None else [])
        self.extra_prior = np.diag(np.concatenate(prior)) if m else np.zeros((0, 0))
        self.shared = {
            kind: {
                "value": np.full((K, m), np.nan),
                "info": np.zeros((K, STATE_DIM + m, STATE_DIM + m)),
                "recorded": np.zeros(K, bool),
            }
            for kind in (("predicted",) if backward else ("filtered",))
        }
        self.arrays = {
            kind: {
                "R": np.full((K, 3, 3), np.nan),
                "p": np.full((K, 3), np.nan),
                "v": np.full((K, 3), np.nan),
                "bias": np.full((K, 6), np.nan),
                "cov": np.full(shape, np.nan),
                "info": np.full(shape, np.nan),
            }
            for kind in ("filtered", "predicted")
        }
        # the fixed-lag estimate has no information matrix, and a covariance only when asked
        # for: otherwise a read-only NaN view that takes no memory (nor pickle space)
        nan_cov = np.full(shape, np.nan) if lagged_covariance else np.broadcast_to(np.float64(np.nan), shape)
        self.arrays["lagged"] = {
            "R": np.full((K, 3, 3), np.nan),
            "p": np.full((K, 3), np.nan),
            "v": np.full((K, 3), np.nan),
            "bias": np.full((K, 6), np.nan),
            "cov": nan_cov,
        }
        self.used = np.zeros(K, int)
        self.rejected = np.zeros(K, int)
        self.seen = np.full(K, np.nan)
        self.consistent = np.ones(K, bool)
        self.gnss_nis = np.full(K, np.nan)
        # fixed-lag GNSS error state of each keyframe's own GNSS epoch (the QC of fgnav.ppk.gnss_error)
        self.g_lagged = None if self.g_sigma is None else np.full((K, 3), np.nan)
        self.pending: list[_Pending] = []
        self._at: tuple[int, gtsam.Values, tuple[int, int, int], gtsam.Pose3, FloatArray, FloatArray] | None = None
        """The last keyframe read by :meth:`record_causal`: index, values, keys, pose, velocity, bias."""

    def record_lagged(
        self,
        values: gtsam.Values,
        nodes: np.ndarray,
        qc: tuple[np.ndarray, np.ndarray],
        consistent: bool,
        g_keys_at: Callable[[int], list[int]] | None = None,
    ) -> None:
        L = self.arrays["lagged"]
        idx = np.asarray(nodes, int)
        st = nav_states(values, x_keys(idx), v_keys(idx))  # (gtsam copies the poses out in one call)
        L["R"][idx], L["p"][idx], L["v"][idx] = st.enu_R_body, st.enu_p, st.enu_v
        for i in idx.tolist():
            L["bias"][i] = values.atConstantBias(B(i)).vector()
            if self.g_lagged is not None and g_keys_at is not None:
                ks = g_keys_at(i)
                if len(ks) == 1 and values.exists(ks[0]):
                    self.g_lagged[i] = values.atVector(ks[0])
        self.used[nodes], self.rejected[nodes] = qc
        self.consistent[nodes] = consistent

    def lagged_covariance(
        self, graph: gtsam.NonlinearFactorGraph, blocks: list[Any], values: gtsam.Values, nodes: np.ndarray
    ) -> int:
        """Fixed-lag covariances from the window's marginals; 1 if the dense fallback was needed."""
        gfg = linearize(graph, blocks, values)
        L = self.arrays["lagged"]
        try:
            marg = gtsam.Marginals(gfg, values)
            for i in (int(x) for x in nodes):
                kv = gtsam.KeyVector()
                for k in (X(i), V(i), B(i)):
                    kv.append(k)
                C = marg.jointMarginalCovariance(kv).fullMatrix()
                L["cov"][i] = _to_nav(C, values.atPose3(X(i)).rotation().matrix())
            return 0
        except RuntimeError:
            # gtsam's Cholesky met a pivot below its tolerance (a direction constrained only by a
            # loose prior next to a stiff one): invert the window's information densely instead
            logger.debug("window marginals indeterminate, joint-marginal fallback")
        idx = [int(x) for x in nodes]
        C_all = joint_marginal_covariance(gfg, [k for i in idx for k in (X(i), V(i), B(i))])
        for m, i in enumerate(idx):
            sl = slice(m * STATE_DIM, (m + 1) * STATE_DIM)
            L["cov"][i] = _to_nav(C_all[sl, sl], values.atPose3(X(i)).rotation().matrix())
        return 1

    def record_causal(
        self,
        values: gtsam.Values,
        D: gtsam.GaussianFactorGraph,
        j: int,
        *,
        predicted: bool,
        g_key: int | None = None,
    ) -> None:
        """Take the causal estimate of keyframe ``j`` from the density ``D`` (completed by :meth:`flush`).

        ``g_key``: the G state of the keyframe's GNSS epoch, recorded with the shared states where
        the density holds it (else its stationary prior stands in: independent, no information).
        """
        kind = "predicted" if predicted else "filtered"
        keys = set(D.keyVector())
        at = self._at
        if at is None or at[0] != j or at[1] is not values:  # (read once for both estimates of a keyframe)
            kx, kv, kb = X(j), V(j), B(j)
            pose = values.atPose3(kx)
            at = self._at = (j, values, (kx, kv, kb), pose, values.atVector(kv), values.atConstantBias(kb).vector())
        _, _, own, pose, v, bias = at
        if not all(k in keys for k in own):
            A = self.arrays[kind]
            A["R"][j], A["p"][j] = pose.rotation().matrix(), pose.translation()
            A["v"][j], A["bias"][j] = v, bias
            A["cov"][j] = np.diag(np.full(STATE_DIM, np.inf))
            A["info"][j] = 0.0
            return
        joint = kind in self.shared and bool(self.m) and all(k in keys for k in self.extra_keys)
        ks = [*own, *(self.extra_keys if joint else [])]
        with_g = joint and self.g_sigma is not None
        held = with_g and g_key is not None and g_key in keys
        if held and g_key is not None:
            ks.append(g_key)
        H, eta = dense_hessian(D, ks, keys)
        c = None
        if joint:
            parts = [values.atVector(k) for k in ks[3:]]
            if with_g and not held:  # the stationary prior of the error state, independent of the rest
                parts.append(np.zeros(3))  # (inserted into the system at the flush, all at once)
            c = np.concatenate(parts) if parts else np.zeros(0)
        self.pending.append((kind, j, H, eta, pose, v, bias, c, bool(joint and with_g and not held)))

    def flush(self) -> None:
        """Solve the causal estimates taken since the last flush, all at once (:func:`marginals_from_hessians`)."""
        self._at = None
        if not self.pending:
            return
        pending, self.pending = self.pending, []
        for joint in (False, True):
            group = [p for p in pending if (p[7] is not None) == joint]
            if group:
                self._solve(group, joint)

    def _solve(
        self,
        group: list[_Pending],
        joint: bool,
    ) -> None:
        kinds, nodes, Hs_, etas_, poses, vs, biases, cs, inserts = zip(*group, strict=True)
        Hs, etas = list(Hs_), list(etas_)
        if any(inserts):  # the G states' stationary priors, per system size at once
            assert self.g_sigma is not None
            info_g = self.g_sigma**-2
            for n_sys in sorted({Hs[i].shape[0] for i in range(len(Hs)) if inserts[i]}):
                idx = [i for i in range(len(Hs)) if inserts[i] and Hs[i].shape[0] == n_sys]
                H2, e2 = _insert_priors(
                    np.stack([Hs[i] for i in idx]), np.stack([etas[i] for i in idx]), self.g_at, info_g
                )
                for m, i in enumerate(idx):
                    Hs[i], etas[i] = H2[m], e2[m]
        d = STATE_DIM + (self.m if joint else 0)
        delta, C, info = marginals_from_hessians(Hs, etas, d)
        R = np.array([pose.rotation().matrix() for pose in poses])
        T = np.tile(np.eye(d), (len(R), 1, 1))
        T[:, 3:6, 3:6] = R  # T^-T I T^-1 = T I T^T with T orthogonal
        C_all, I_all = T @ C @ np.swapaxes(T, 1, 2), T @ info @ np.swapaxes(T, 1, 2)
        C_nav = C_all[:, :STATE_DIM, :STATE_DIM]
        I_nav = I_all[:, :STATE_DIM, :STATE_DIM]
        if joint:  # the navigation marginal: the shared states eliminated (Schur complement)
            G = I_all[:, :STATE_DIM, STATE_DIM:] @ pinv_psd(I_all[:, STATE_DIM:, STATE_DIM:])
            I_nav = I_nav - G @ I_all[:, STATE_DIM:, :STATE_DIM]
            I_nav = 0.5 * (I_nav + np.swapaxes(I_nav, 1, 2))
        R_new, p_new = np.empty((len(poses), 3, 3)), np.empty((len(poses), 3))
        for n, pose in enumerate(poses):
            new = pose.retract(delta[n, :6])
            R_new[n], p_new[n] = new.rotation().matrix(), new.translation()
        v_new, b_new = np.array(vs) + delta[:, 6:9], np.array(biases) + delta[:, 9:15]
        kind_of, node_of = np.array(kinds), np.array(nodes, int)
        for kind in sorted(set(kinds)):  # each keyframe once per kind: stored by kind at once
            n_k = np.flatnonzero(kind_of == kind)
            j_k = node_of[n_k]
            A = self.arrays[kind]
            A["R"][j_k], A["p"][j_k], A["v"][j_k], A["bias"][j_k] = R_new[n_k], p_new[n_k], v_new[n_k], b_new[n_k]
            A["cov"][j_k], A["info"][j_k] = C_nav[n_k], I_nav[n_k]
            if joint:
                S = self.shared[kind]
                S["value"][j_k] = np.array([cs[n] for n in n_k.tolist()]) + delta[n_k, STATE_DIM:]
                S["info"][j_k] = I_all[n_k]
                S["recorded"][j_k] = True

    def estimate(self, kind: str) -> PassEstimate:
        A = self.arrays[kind]
        info = A["info"] if "info" in A and np.isfinite(A["info"]).all() else None
        shared = None
        if self.m and kind in self.shared:
            S = self.shared[kind]
            shared = SharedStates(S["value"], S["info"], S["recorded"], self.extra_prior)
        return PassEstimate(NavStates(A["R"], A["p"], A["v"]), A["bias"], A["cov"], info, shared)

    def result(self, t_nodes: FloatArray, **kw: Any) -> PassResult:
        return PassResult(
            t_s=t_nodes,
            lagged=self.estimate("lagged"),
            filtered=self.estimate("filtered"),
            predicted=self.estimate("predicted"),
            aiding_used=self.used,
            aiding_rejected=self.rejected,
            seen_t_s=self.seen,
            consistent=self.consistent,
            gnss_nis=self.gnss_nis,
            gnss_error=self.g_lagged,
            gnss_error_sigma=self.g_sigma,
            **kw,
        )


def _to_nav(C: FloatArray, R: FloatArray) -> FloatArray:
    """Convert a gtsam ``[rot, trans (body), vel, bias]`` covariance to ``[dtheta, dp (ENU), dv, dbias]``."""
    T = np.eye(STATE_DIM)
    T[3:6, 3:6] = R
    out: FloatArray = T @ C @ T.T
    return out


def _run(args: tuple[Flight | FlightStreams, Rig, WindowOptions, bool, bool]) -> PassResult:
    flight, rig, opts, backward, cov = args
    return run_pass(flight, rig, opts, backward=backward, lagged_covariance=cov)


_INHERITED: dict[int, tuple[Flight | FlightStreams, Rig, WindowOptions, bool, bool]] = {}
"""Arguments of the passes of :func:`run_both` for processes made by ``fork``: they inherit them."""


def _run_inherited(token: int) -> PassResult:
    return _run(_INHERITED[token])


def run_both(
    flight: Flight | FlightStreams, rig: Rig, opts: WindowOptions, *, lagged_covariance: bool = True
) -> tuple[PassResult, PassResult]:
    """Forward and backward passes, in two processes when ``opts.parallel``.

    The processes use ``opts.start_method`` (None: the platform's default; ``spawn`` works as
    well as ``fork``, the arguments are plain picklable data). Processes made by ``fork`` inherit
    the flight (its typed streams, made once here) instead of receiving a pickled copy each: no
    copy of a long flight is made or sent. If they cannot be started (a daemonic parent, no
    ``fork``/semaphores on the platform, an unpicklable input) the passes run one after the
    other; a solver error inside a pass is raised as it is.
    """
    if opts.parallel:
        tokens: list[int] = []
        try:
            ctx = mp.get_context(opts.start_method)
            args = [(flight, rig, opts, backward, lagged_covariance) for backward in (False, True)]
            with progress.relay(ctx) as relay_kw, cf.ProcessPoolExecutor(2, mp_context=ctx, **relay_kw) as ex:
                if ctx.get_start_method() == "fork":  # the workers fork at the first submit
                    streams = as_streams(flight)
                    for a in args:
                        tokens.append(id(a))
                        _INHERITED[id(a)] = (streams, *a[1:])
                    fw, bw = (ex.submit(_run_inherited, t) for t in tokens)
                else:
                    fw, bw = (ex.submit(_run, a) for a in args)
                return fw.result(), bw.result()
        except (cf.process.BrokenProcessPool, OSError, pickle.PicklingError, AssertionError, ValueError) as err:
            logger.warning(
                "parallel passes unavailable (%s: %s); running them one after the other", type(err).__name__, err
            )
        finally:
            for t in tokens:
                _INHERITED.pop(t, None)
    return (
        run_pass(flight, rig, opts, backward=False, lagged_covariance=lagged_covariance),
        run_pass(flight, rig, opts, backward=True, lagged_covariance=lagged_covariance),
    )


def solve_window(
    flight: Flight | FlightStreams,
    rig: Rig,
    method: Method | str = Method.COMBINED,
    options: WindowOptions | None = None,
) -> Solution:
    """Solve with the sliding window: ``forward``, ``backward`` or ``combined``.

    Args:
        flight: the flight (raw IMU; the rig is applied here).
        rig: the sensor rig.
        method: which pass, or the fusion of both.
        options: window options.

    Returns:
        The solution at the keyframes: the fixed-lag estimate for one pass (with the filtered
        estimate in ``extra`` as ``filt_*`` columns), or the fused one with QC columns. For
        ``combined`` the diagnostics hold both passes' diagnostics and trajectories and the
        separation spans (``separation_spans``).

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
        return Solution(trajectory=traj, method=m, timings_s=dict(r.timings), diagnostics=dict(r.diagnostics))
    if m is not Method.COMBINED:
        raise SolverError(f"solve_window: method {m.value!r} is not a sliding-window method")
    cov = opts.lagged_covariance if opts.lagged_covariance is not None else opts.fusion.weighting is Weighting.OUTAGE
    fw, bw = run_both(flight, rig, opts, lagged_covariance=cov)
    t1, c1 = time.perf_counter(), time.process_time()
    traj = fuse_passes(fw, bw, opts.fusion, options=text)
    timings = {
        "forward": fw.timings["total"],
        "backward": bw.timings["total"],
        "fusion": time.perf_counter() - t1,
        "total": time.perf_counter() - t0,
        # CPU times: on an unloaded machine with two cores the passes' wall time is about their CPU time
        "forward_cpu": fw.timings.get("cpu", float("nan")),
        "backward_cpu": bw.timings.get("cpu", float("nan")),
        "fusion_cpu": time.process_time() - c1,
    }
    spans_text = traj.meta.get("separation_spans", "")
    diag = {
        "forward": dict(fw.diagnostics),
        "backward": dict(bw.diagnostics),
        "forward_trajectory": pass_trajectory(fw, method="forward", options=text),
        "backward_trajectory": pass_trajectory(bw, method="backward", options=text),
        "separation_spans": [s for s in spans_text.split("\n") if s],
        "separation_flagged": int(np.sum(traj.extra["sep_flag"] > 0)),
    }
    if "gnss_err_flag" in traj.extra:
        diag["gnss_error_flagged"] = int(np.sum(traj.extra["gnss_err_flag"] > 0))
    return Solution(trajectory=traj, method=m, timings_s=timings, diagnostics=diag)


def _opts_text(opts: WindowOptions) -> str:
    so, fo = opts.problem, opts.fusion
    return (
        f"window_nodes={opts.window_nodes}, step_nodes={opts.step_nodes}, "
        f"max_node_spacing_s={so.max_node_spacing_s}, snap_threshold_s={so.snap_threshold_s}, "
        f"gnss_error_states={so.gnss_error_states}, second_stage={so.second_stage}, "
        f"fusion={fo.weighting.value}"
    )


__all__ = ["WindowOptions", "run_pass", "run_both", "solve_window", "window_consistency"]
