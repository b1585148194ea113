# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Full-flight factor-graph smoother (the ``batch`` method).

The problem (keyframes, IMU factors, aiding rows, priors) is :mod:`fgnav.ppk.problem`'s. The
whole flight is one graph: stage 1 solves it with the rig's M-estimators
(:func:`fgnav.ppk.lm.optimize`), the second stage (:mod:`fgnav.ppk.problem.robust`) re-decides
every aiding row at that solution and, if anything changed, stage 2 solves again from it.
Per-node 1-sigma from gtsam's marginals.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gtsam
import numpy as np

from fgnav import progress
from fgnav._blas import single_threaded
from fgnav._typing import FloatArray
from fgnav.core.streams import FlightStreams
from fgnav.errors import SolverError
from fgnav.frames import matrix2rpy
from fgnav.io.flight import Flight
from fgnav.io.trajectory import Trajectory
from fgnav.ppk.factors.blocks import nav_states, vectors
from fgnav.ppk.keys import B, V, X, v_keys, x_keys
from fgnav.ppk.lm import linearize, optimize, optimize_descending
from fgnav.ppk.problem import Problem, ProblemOptions, build_problem, update
from fgnav.ppk.problem.extra import estimates, header_text
from fgnav.ppk.problem.noise import resolve_noise_scale, with_noise_scale
from fgnav.ppk.solution import Method, Solution
from fgnav.rig import Rig

logger = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class BatchOptions(ProblemOptions):
    """Options of the batch smoother: those of :class:`~fgnav.ppk.problem.ProblemOptions` and the following.

    Attributes:
        marginals: compute per-node sigmas.
    """

    marginals: bool = True


@single_threaded
def solve_batch(flight: Flight | FlightStreams, rig: Rig, options: BatchOptions | None = None) -> Solution:
    """Smooth the whole flight with one factor graph.

    Args:
        flight: the flight (raw IMU; the rig is applied here).
        rig: the sensor rig.
        options: batch options.

    Returns:
        The solution at the nodes, with marginal sigmas, timings and QC counts.

    Raises:
        SolverError: if the data cannot support a solution (no aiding, no alignment).
    """
    opts = options or BatchOptions()
    t0 = time.perf_counter()
    opts, ns = resolve_noise_scale(flight, rig, opts)
    t_ns = time.perf_counter() - t0
    pb = build_problem(flight, rig, opts)
    timings: dict[str, float] = dict(pb.timings)
    if ns is not None and opts.noise_estimation:
        timings["noise_estimation"] = t_ns
    t2 = time.perf_counter()
    values = pb.full_values()
    state = pb.rows.new_state()
    K = pb.n_nodes
    graph, blocks = pb.factors(0, K - 1, 0, K - 2, [], state)
    last = [e.key for e in pb.extra] + ([pb.l_key] if pb.l_key is not None else [])
    timings["graph_build"] = timings.pop("setup") + time.perf_counter() - t2

    t3 = time.perf_counter()
    # the COLAMD ordering (``last`` eliminated last) comes from the optimizer's first linearization
    keep = opts.marginals  # the blocks keep their last evaluation for the marginals' linearization
    # still descending (a far initial heading takes many steps): go on before judging
    res1 = optimize_descending(graph, values, opts.lm, blocks, last_keys=last, forget=not keep)
    timings["optimize_stage1"] = time.perf_counter() - t3
    logger.info(
        "batch stage 1: %d nodes, %d iterations, cost %.4g -> %.4g (%.2f s)",
        K,
        res1.iterations,
        res1.initial_error,
        res1.final_error,
        res1.seconds,
    )
    result = res1
    diag: dict[str, Any] = {
        "nodes": K,
        "zupt_nodes": int(pb.zupt.sum()),
        "nonholonomic_nodes": len(pb.rows.node_nhc),
        "stage1_iterations": res1.iterations,
    }
    if opts.second_stage:
        t4 = time.perf_counter()
        if update(state, pb.rows, res1.values, opts, 0, K - 1):
            graph, blocks = pb.factors(0, K - 1, 0, K - 2, [], state)
            result = optimize(graph, res1.values, opts.lm, None, blocks, last_keys=last, forget=not keep)
            diag["stage2_iterations"] = result.iterations
            c = state.counts()
            logger.info(
                "batch stage 2: %d GNSS epochs down-weighted, %d ranges and %d angle pairs removed",
                c["gnss_downweighted"],
                c["range_removed"],
                c["angle_removed"],
            )
        diag.update(_stage_counts(pb, state))
        diag.update(_rejected(pb, state))
        timings["optimize_stage2"] = time.perf_counter() - t4
    diag["converged"] = result.converged
    diag["lm_status"] = result.status.value
    if not result.converged:
        logger.warning(
            "batch: the optimizer ended %s after %d iterations (cost %.4g)",
            result.status.value,
            result.iterations,
            result.final_error,
        )
    diag["final_cost"] = result.final_error

    vals = result.values
    nodes = np.arange(K)
    states = nav_states(vals, x_keys(nodes), v_keys(nodes))
    P, Rm, Vv = states.enu_p, states.enu_R_body, states.enu_v
    bias = np.array([vals.atConstantBias(B(i)).vector() for i in range(K)])
    sp = sv = sa = None
    if pb.l_key is not None:
        diag["lever_arm"] = np.asarray(vals.atVector(pb.l_key)).copy()
    marg = None
    if opts.marginals:
        t5 = time.perf_counter()
        lu_cov: dict[int, FloatArray] = {}
        marg, held, (sp, sv, sa) = _marginals(pb, graph, blocks, vals, Rm, lu_cov)
        for b in blocks:
            getattr(b, "forget", lambda: None)()
        if held:
            diag["marginals_regularized"] = held
        if marg is None:
            diag["marginals"] = "sparse LU"
        if pb.l_key is not None and marg is not None:
            diag["lever_arm_cov"] = marg.marginalCovariance(pb.l_key)
        elif pb.l_key is not None and pb.l_key in lu_cov:
            diag["lever_arm_cov"] = lu_cov[pb.l_key]
        timings["marginals"] = time.perf_counter() - t5
    calib_text = ""
    if pb.extra:
        est = estimates(pb.extra, vals, marg)
        diag["calibration_estimates"] = est
        diag["calibration"] = [r for e in est for r in e.rows()]
        warns = [w for e in est for w in e.warnings()] if marg is not None else []
        diag["calibration_warnings"] = warns
        for w in warns:
            logger.warning("batch: %s", w)
        calib_text = header_text(est)
    gq = None
    if pb.rows.gauss_markov is not None:
        from fgnav.ppk.gnss_error import gnss_error_qc

        gm = pb.rows.gauss_markov
        gq = gnss_error_qc(pb.t_nodes, pb.rows.node_gnss, gm.t_s, vectors(vals, gm.g_keys), gm.sigma)
        diag["gnss_error_flagged"] = gq.flagged
    timings["total"] = time.perf_counter() - t0
    traj = Trajectory(
        t_s=pb.t_nodes,
        enu_p=P,
        enu_v=Vv,
        rpy=matrix2rpy(Rm),
        origin=pb.meas.origin,
        sigma_p=sp,
        sigma_v=sv,
        sigma_att=sa,
        extra={
            **{k: bias[:, i] for i, k in enumerate(("bax", "bay", "baz", "bgx", "bgy", "bgz"))},
            **(gq.columns if gq is not None else {}),
        },
        meta={
            "method": Method.BATCH.value,
            "options": _opts_text(opts),
            "notes": "; ".join(
                pb.meas.notes
                + pb.align.notes
                + tuple(_held_notes(diag.get("marginals_regularized")))
                + ((n,) if gq is not None and (n := gq.note()) is not None else ())
                + (
                    ()
                    if result.converged
                    else (f"optimizer ended {result.status.value}: the solution and its sigmas are not reliable",)
                )
            ),
            **({"calibration": calib_text} if calib_text else {}),
        },
    )
    return with_noise_scale(Solution(trajectory=traj, method=Method.BATCH, timings_s=timings, diagnostics=diag), ns)


def _marginals(
    pb: Problem,
    graph: gtsam.NonlinearFactorGraph,
    blocks: list[Any],
    vals: gtsam.Values,
    Rm: FloatArray,
    lu_cov: dict[int, FloatArray],
) -> tuple[gtsam.Marginals | None, list[dict[str, Any]], tuple[FloatArray, FloatArray, FloatArray]]:
    """Gtsam's marginals; an indeterminate system gets weak priors at the named node, else a SolverError.

    Where gtsam's Cholesky fails and a sparse LU gives the sigmas (no ``Marginals`` then), the
    covariance of the estimated lever arm is put into ``lu_cov`` by its key.

    A state nothing in the data fixes (the heading of a static log, a span without aiding) makes
    the information matrix numerically indeterminate. Up to three times, a weak prior (attitude
    1 rad, position 1 km, velocity 100 m/s, biases 10x the rig's) is put on the node gtsam names
    and the marginals are tried again: the sigmas of that state then only say how weak the prior is,
    and the diagnostics (``marginals_regularized``) and the notes say so.
    """
    from fgnav.ppk.factors.noise import noise_model
    from fgnav.ppk.validate import indeterminate_key, solver_failure

    held: list[dict[str, Any]] = []
    extra = gtsam.NonlinearFactorGraph()
    rig = pb.rig
    for _ in range(4):
        gfg = linearize(graph, blocks, vals)
        g2 = extra.linearize(vals)
        for i in range(g2.size()):
            gfg.push_back(g2.at(i))
        try:
            marg = gtsam.Marginals(gfg, vals)
            return marg, held, node_sigmas(marg, pb.n_nodes, Rm)
        except RuntimeError as err:
            if not held:
                # gtsam's Cholesky gives up on a poorly conditioned system; an LU with pivoting of
                # the same normal matrix usually does not (exact sigmas, no prior added)
                try:
                    keys = [pb.l_key] if pb.l_key is not None else []
                    *sig, covs = lu_node_sigmas(gfg, vals, pb.n_nodes, Rm, extra_keys=keys)
                    logger.info("batch: marginals by sparse LU (gtsam's Cholesky found the system indeterminate)")
                    lu_cov.update(covs)
                    return None, held, (sig[0], sig[1], sig[2])
                except (SolverError, RuntimeError, np.linalg.LinAlgError):
                    pass
            key = indeterminate_key(err)
            if key is None or key[0] not in "xvb" or len(held) >= 3:
                raise solver_failure(err, "batch", pb.t_nodes) from err
            i = key[1]
            extra.add(gtsam.PriorFactorPose3(X(i), vals.atPose3(X(i)), noise_model(np.array([1.0] * 3 + [1000.0] * 3))))
            extra.add(gtsam.PriorFactorVector(V(i), vals.atVector(V(i)), noise_model(np.full(3, 100.0))))
            bs = np.concatenate([np.full(3, rig.imu.accel_bias_sigma), np.full(3, rig.imu.gyro_bias_sigma)]) * 10.0
            extra.add(gtsam.PriorFactorConstantBias(B(i), vals.atConstantBias(B(i)), noise_model(bs)))
            held.append({"node": i, "t_s": float(pb.t_nodes[i]), "state": key[0]})
            logger.warning(
                "batch: indeterminate system near node %d (t=%.2f s); marginals with a weak prior there",
                i,
                pb.t_nodes[i],
            )
    raise SolverError("batch: the marginals stayed indeterminate")  # pragma: no cover


def lu_node_sigmas(
    gfg: gtsam.GaussianFactorGraph,
    vals: gtsam.Values,
    n: int,
    R: FloatArray,
    chunk: int = 150,
    *,
    extra_keys: Sequence[int] = (),
) -> tuple[FloatArray, FloatArray, FloatArray, dict[int, FloatArray]]:
    """Per-node 1-sigma as :func:`node_sigmas`, from a sparse LU (scipy) of the linearized system.

    Also the marginal covariance of each of ``extra_keys`` (a flight-wide state such as the lever arm).
    """
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla

    from fgnav.ppk.problem.noise import sparse_system

    A, cols = sparse_system(gfg, vals)
    N = (A.T @ A).tocsc()
    lu = spla.splu(N, permc_spec="COLAMD")
    if not np.all(np.isfinite(lu.U.diagonal())) or np.min(np.abs(lu.U.diagonal())) == 0.0:
        raise SolverError("batch: the normal matrix is singular")
    want = []
    for i in range(n):
        a, _ = cols[int(X(i))]
        b, _ = cols[int(V(i))]
        want.append(np.r_[np.arange(a, a + 6), np.arange(b, b + 3)])
    idx = np.concatenate(want)
    diag_blocks = np.empty((n, 9, 9))
    for lo in range(0, n, chunk):
        sel = idx[lo * 9 : (lo + chunk) * 9]
        E = sps.csc_matrix((np.ones(len(sel)), (sel, np.arange(len(sel)))), shape=(N.shape[0], len(sel)))
        Y = lu.solve(E.toarray())
        for k in range(len(sel) // 9):
            rows = sel[k * 9 : (k + 1) * 9]
            diag_blocks[lo + k] = Y[rows][:, k * 9 : (k + 1) * 9]
    sp = np.empty((n, 3))
    sv = np.empty((n, 3))
    sa = np.empty((n, 3))
    for i in range(n):
        C = diag_blocks[i]
        Ct = R[i] @ C[3:6, 3:6] @ R[i].T
        sp[i] = np.sqrt(np.abs(np.diag(Ct)))
        sa[i] = np.sqrt(np.abs(np.diag(C[:3, :3])))
        sv[i] = np.sqrt(np.abs(np.diag(C[6:9, 6:9])))
    covs: dict[int, FloatArray] = {}
    for key in extra_keys:
        a, stop = cols[int(key)]
        d = stop - a
        unit = np.zeros((N.shape[0], d))
        unit[np.arange(a, a + d), np.arange(d)] = 1.0
        covs[int(key)] = np.asarray(lu.solve(unit)[a : a + d], float)
    return sp, sv, sa, covs


def _held_notes(held: list[dict[str, Any]] | None) -> list[str]:
    if not held:
        return []
    where = ", ".join(f"node {h['node']} (t={h['t_s']:.2f} s)" for h in held)
    return [
        f"sigmas: the system was indeterminate at {where}; weak priors (1 rad, 1 km, 100 m/s) held it, so the "
        "std there bounds an unobservable state and is not an accuracy"
    ]


def _rejected(pb: Problem, state: Any) -> dict[str, Any]:
    """Which measurements the second stage rejected: GNSS epoch indices, station (id, index) pairs.

    Arrays, not printed by the CLI; the rejection statistics of ``benchmarks/robustness.py``.
    """
    out: dict[str, Any] = {}
    if pb.rows.gnss_pos is not None:
        out["gnss_rejected_epochs"] = pb.rows.gnss_pos.source[state.gnss_scale > 1]
    if pb.rows.stations is not None:
        off = ~state.range_on | ~state.angle_on
        out["station_rejected_rows"] = (pb.rows.stations.station[off], pb.rows.stations.source[off])
    return out


def _stage_counts(pb: Problem, state: Any) -> dict[str, int]:
    c = state.counts()
    out = {"gnss_downweighted": c["gnss_downweighted"]}
    if pb.rows.gnss_vel is not None:
        out["gnss_vel_downweighted"] = c["gnss_vel_downweighted"]
    if pb.rows.stations is not None:
        out["range_removed"] = c["range_removed"]
        out["angle_removed"] = c["angle_removed"]
    return out


def node_sigmas(m: gtsam.Marginals, n: int, R: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per-node 1-sigma of ENU position, velocity and body-axis attitude from gtsam's marginals."""
    sp = np.empty((n, 3))
    sv = np.empty((n, 3))
    sa = np.empty((n, 3))
    for i in progress.track(range(n), "marginals", unit="nodes"):
        C = m.marginalCovariance(X(i))  # Pose3 tangent [rot, trans], both body frame
        Ct = R[i] @ C[3:, 3:] @ R[i].T
        sp[i] = np.sqrt(np.diag(Ct))
        sa[i] = np.sqrt(np.diag(C[:3, :3]))
        sv[i] = np.sqrt(np.diag(m.marginalCovariance(V(i))))
    return sp, sv, sa


def _opts_text(opts: ProblemOptions) -> str:
    return (
        f"max_node_spacing_s={opts.max_node_spacing_s}, second_stage={opts.second_stage}, "
        f"gnss_outlier_sigma={opts.gnss_outlier_sigma}, track_outlier_sigma={opts.track_outlier_sigma}"
    )
