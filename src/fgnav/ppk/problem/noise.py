# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
r"""Noise scale factors from the flight itself: variance component estimation (``docs/solvers.md``).

A user's first rig is wrong (the template's values or a datasheet's white noise, which ignores
vibration, filtering and the log's rate). Each sensor group ``k`` gets a sigma multiplier
``s_k``, estimated from the flight by the iterated Helmert (chi-square) rule: at the least-squares
solution of the whole-flight graph, a group's weighted squared residuals ``q_k`` have the
expectation ``s_k^2 (n_k - t_k)``, where ``n_k`` is its number of rows and
``t_k = tr(A_k N^{-1} A_k^T)`` the part of them the states absorb (``r_k = n_k - t_k`` is the
group's redundancy). So ``s_k^2 <- s_k^2 q_k / r_k``, re-solve, repeat until the factors settle.

Groups: ``accel`` and ``gyro`` (the white noise densities of the IMU: the velocity/position block
and the rotation block of each preintegrated factor, each whitened by its own covariance block),
``gnss_pos`` and ``gnss_up`` (east/north and up of the white part, the correlated part scaled
alike: receivers' vertical errors are not a fixed multiple of the horizontal), ``gnss_vel``, and each
station's ``<id>_range`` and ``<id>_angles``, and ``nhc_lateral`` and ``nhc_vertical`` (the
non-holonomic constraint of a wheeled vehicle, where it is applied). The start priors, the
zero-velocity updates, the bias random walks and the GNSS error process are held fixed (they enter ``N``).

The traces ``t_k`` are estimated without inverting ``N``: with ``z ~ N(0, I)`` over every whitened
row, ``v = (I - A N^{-1} A^T) z`` is a sample of the residual projection, and every trace of
Helmert's equations is an expectation over such samples (:func:`helmert_step`).

The factors are applied as data (:func:`apply_noise_scale`): the rig's IMU densities and the
measurements' sigmas are multiplied before any solver sees them, so the batch smoother, the
sliding windows and the EKF use the same scaled noise.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypeVar

import gtsam
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.stats import chi2

from fgnav._blas import single_threaded
from fgnav._typing import FloatArray
from fgnav.errors import SolverError
from fgnav.ppk.keys import B
from fgnav.ppk.lm import LmParams, LmStatus, optimize_descending
from fgnav.ppk.measurements import Measurements, correlated_inflation
from fgnav.rig import Rig

if TYPE_CHECKING:
    from fgnav.core.streams import FlightStreams
    from fgnav.ppk.problem import Problem
    from fgnav.ppk.problem.options import ProblemOptions
    from fgnav.ppk.solution import Solution

logger = logging.getLogger(__name__)
_Options = TypeVar("_Options", bound="ProblemOptions")
_Components = Mapping[str, "FloatArray | Sequence[FloatArray]"]
"""IMU group -> each preintegrated factor's covariance component (15 x 15; a list or a stack)."""

IMU_GROUPS = ("accel", "gyro", "accel_bias", "gyro_bias")
PRIOR_GROUPS = ("gyro_bias_prior",)
"""The start prior of the gyro bias (``fgnav.ppk.problem.bias_prior_sigma``: the rig's residual
bias sigma and the calibration's): raised, never lowered, when the flight's bias estimate is
beyond it (:func:`prior_inflation`). The accelerometer's (``accel_bias_prior``, applied when given
in the options) is not estimated: at the start its bias trades with the tilt (a log attitude's or
the alignment's), so a conflict there does not say which prior is wrong; raised from the data it
moved the Husky's pitch 0.8 -> 2.2 deg off its IMU's own and ansfl StraightLine 0.040 -> 0.059 m."""
PRIOR_TEST_PROBABILITY = 0.99
"""A bias prior is raised only when its whitened residual exceeds this chi-square quantile."""
GNSS_GROUPS = ("gnss_pos", "gnss_up", "gnss_vel")
NHC_GROUPS = ("nhc_lateral", "nhc_vertical")
"""The non-holonomic constraint's two components (``rig.nonholonomic.sigma``)."""
SUSPECT_FACTOR = 10.0
"""A GNSS factor above this is reported as a likely model error (time offset, lever arm), not noise;
so is an accelerometer or gyro white-noise factor (vibration, a clock, scale errors, damaged spans)."""
MIN_FACTOR = 0.02
MAX_FACTOR = 50.0
"""Bounds of an estimated sigma multiplier (beyond them the rig, or the data, is broken)."""


@dataclass(frozen=True)
class NoiseScale:
    """Estimated sigma multipliers.

    Attributes:
        factors: group -> sigma multiplier (1: the rig/file value fits the data).
        redundancy: group -> redundancy ``r_k`` at the last iteration.
        rows: group -> number of rows ``n_k``.
        iterations: re-solves done.
        converged: whether the factors settled (relative change below the tolerance).
        notes: what was decided (groups not estimable, bounds hit).
    """

    factors: Mapping[str, float]
    redundancy: Mapping[str, float] = field(default_factory=dict)
    rows: Mapping[str, int] = field(default_factory=dict)
    iterations: int = 0
    converged: bool = True
    notes: tuple[str, ...] = ()

    def text(self) -> str:
        """``gnss_pos=2.30, gnss_vel=1.05, accel=1.00`` (the trajectory header's ``noise_scale``)."""
        return ", ".join(f"{k}={v:.2f}" for k, v in self.factors.items())

    def summary(self) -> str:
        """One line for the notes and the log."""
        state = "" if self.converged else f" (not settled after {self.iterations} iterations)"
        return f"noise scale (sigma multipliers estimated from the flight): {self.text()}{state}"


def check_factors(factors: Mapping[str, float] | None, *, where: str) -> None:
    """Raise :class:`SolverError` unless every factor is a finite positive number."""
    if factors is None:
        return
    if not isinstance(factors, Mapping):
        raise SolverError(f"{where}: expected a mapping group -> sigma multiplier, found {type(factors).__name__}")
    for k, v in factors.items():
        if not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
            raise SolverError(f"{where}[{k!r}]: expected a positive number, found {v!r}")


def _scaled3(v: tuple[float, float, float], f: float) -> tuple[float, float, float]:
    return (float(v[0]) * f, float(v[1]) * f, float(v[2]) * f)


def prior_inflation(q: float, redundancy: float) -> float:
    """Sigma multiplier of a bias prior from its whitened squared residual ``q`` (1: keep it).

    ``q`` is ``sum (b_i / sigma_i)^2`` over the prior's axes at the flight's solution and its
    expectation, with the prior right, is the prior's redundancy ``r`` (``tr(P B)``: about one
    per axis the flight determines, zero for an axis it does not). The prior is raised to
    ``sqrt(q / r)`` (at most x10 a step) only when ``q`` exceeds the chi-square quantile
    :data:`PRIOR_TEST_PROBABILITY` for ``r`` degrees of freedom, and never lowered: three rows
    cannot tell a lucky small bias from a tight IMU, and a prior that is too wide costs little,
    one too tight (the flight's bias far beyond it) makes every method confident and wrong.
    """
    if redundancy < 0.5 or not math.isfinite(q):
        return 1.0
    if q <= float(chi2.ppf(PRIOR_TEST_PROBABILITY, redundancy)):
        return 1.0
    return min(math.sqrt(q / redundancy), 10.0)


def apply_noise_scale(rig: Rig, meas: Measurements, factors: Mapping[str, float] | None) -> tuple[Rig, Measurements]:
    """The rig and measurements with every sigma multiplied by its group's factor (missing: 1)."""
    if not factors:
        return rig, meas
    f = dict(factors)
    imu = dataclasses.replace(
        rig.imu,
        accelerometer_noise_density=rig.imu.accelerometer_noise_density * f.get("accel", 1.0),
        gyroscope_noise_density=rig.imu.gyroscope_noise_density * f.get("gyro", 1.0),
        accelerometer_random_walk=rig.imu.accelerometer_random_walk * f.get("accel_bias", 1.0),
        gyroscope_random_walk=rig.imu.gyroscope_random_walk * f.get("gyro_bias", 1.0),
    )
    fa, fg = f.get("accel_bias_prior", 1.0), f.get("gyro_bias_prior", 1.0)
    if fa != 1.0 or fg != 1.0:
        imu = dataclasses.replace(
            imu,
            accel_bias_sigma=imu.accel_bias_sigma * fa,
            gyro_bias_sigma=imu.gyro_bias_sigma * fg,
            accel=dataclasses.replace(imu.accel, bias_sigma=_scaled3(imu.accel.bias_sigma, fa)),
            gyro=dataclasses.replace(imu.gyro, bias_sigma=_scaled3(imu.gyro.bias_sigma, fg)),
        )
    nh = rig.nonholonomic
    f_lat, f_vert = (f.get(g, 1.0) for g in NHC_GROUPS)
    rig2 = dataclasses.replace(
        rig, imu=imu, nonholonomic=dataclasses.replace(nh, sigma=(nh.sigma[0] * f_lat, nh.sigma[1] * f_vert))
    )
    g = meas.gnss
    if g is not None:
        sp_ = np.array([f.get("gnss_pos", 1.0)] * 2 + [f.get("gnss_up", f.get("gnss_pos", 1.0))])
        sv_ = f.get("gnss_vel", 1.0)
        sw = g.sigma_white * sp_ if g.sigma_white is not None else None
        sc = g.sigma_correlated * sp_ if g.sigma_correlated is not None else None
        if sw is not None and sc is not None and g.correlated:
            dt = float(np.median(np.diff(g.t_s))) if len(g.t_s) > 1 else 1.0
            sig_p = correlated_inflation(sw, sc, g.correlation_time_s, dt)
        else:
            sig_p = g.sigma_p * sp_
        g = dataclasses.replace(
            g,
            sigma_p=sig_p,
            sigma_white=sw,
            sigma_correlated=sc,
            sigma_v=g.sigma_v * sv_ if g.sigma_v is not None else None,
        )
    tracks = []
    for tr in meas.tracks:
        s = np.array(
            [f.get(f"{tr.station_id}_range", 1.0), f.get(f"{tr.station_id}_angles", 1.0), 0.0],
        )
        s[2] = s[1]
        tracks.append(dataclasses.replace(tr, sigma=tr.sigma * s[None, :]))
    return rig2, dataclasses.replace(meas, gnss=g, tracks=tuple(tracks))


def groups_of(meas: Measurements) -> list[str]:
    """The groups a flight's data can estimate, in report order."""
    out: list[str] = []
    g = meas.gnss
    if g is not None:
        out += ["gnss_pos", "gnss_up"]
        if g.enu_v is not None:
            out.append("gnss_vel")
    for tr in meas.tracks:
        out += [f"{tr.station_id}_range", f"{tr.station_id}_angles"]
    return [*out, *IMU_GROUPS]


# ---- the linear system at a solution ------------------------------------------------------------


def _factor_rows(jf: gtsam.GaussianFactor) -> tuple[FloatArray, FloatArray]:
    """Whitened rows ``A``, ``b`` of a linear factor (``error = 0.5 ||A x - b||^2``).

    A JacobianFactor gives its own. A HessianFactor (aiding rows on more than three keys,
    :func:`fgnav.ppk.factors.blocks.hessian_factor`) holds ``[A b]^T [A b]``; its rows are
    recovered as ``U^T [A b]`` from the eigen-decomposition of that augmented information (``U``
    orthogonal, so residual norms and each row group's share are those of the original rows).
    gtsam's ``jacobian()`` would take a Cholesky factor of the rank-deficient information, which
    fails (``IndeterminantLinearSystem``) or not depending on round-off.
    """
    if not isinstance(jf, gtsam.HessianFactor):
        A, b = jf.jacobian()
        return np.asarray(A, float), np.asarray(b, float)
    G = np.asarray(jf.information(), float)
    g = np.asarray(jf.linearTerm(), float).reshape(-1)
    n = G.shape[0]
    M = np.empty((n + 1, n + 1))
    M[:n, :n], M[:n, n], M[n, :n], M[n, n] = G, g, g, float(jf.constantTerm())
    w, V = np.linalg.eigh(M)
    keep = w > max(float(w.max()), 0.0) * 1e-12
    R = np.sqrt(w[keep])[::-1, None] * V[:, keep][:, ::-1].T
    return R[:, :n], R[:, n]


@dataclass
class _System:
    """The whitened rows ``A``, ``b`` of the flight and each group's covariance share ``B_k``.

    In whitened row space the model covariance is the identity, ``I = sum_k B_k + B_fixed``: an
    aiding group's ``B_k`` selects its rows; an IMU group's is ``R Q_k R^T`` on each preintegrated
    factor's 15 rows (``Q_k``: that factor's covariance from the accelerometer, or gyroscope, white
    noise alone; ``R``: the factor's whitening).

    ``groups`` holds each group's row ranges ``(first, m)``; ``dense`` the blocks ``R Q_k R^T`` of
    an IMU group, one per range (a group absent from ``dense`` selects its rows).
    """

    cols: dict[int, tuple[int, int]]
    rows: list[np.ndarray] = field(default_factory=list)
    colidx: list[np.ndarray] = field(default_factory=list)
    vals: list[np.ndarray] = field(default_factory=list)
    b: list[np.ndarray] = field(default_factory=list)
    n_rows: int = 0
    groups: dict[str, list[tuple[int, int]]] = field(default_factory=dict)
    dense: dict[str, FloatArray] = field(default_factory=dict)
    _ranges: dict[tuple[int, ...], np.ndarray] = field(default_factory=dict)

    @property
    def n_cols(self) -> int:
        return max((hi for _, hi in self.cols.values()), default=0)

    def add(self, jf: gtsam.GaussianFactor, group: str | None) -> int:
        """Append a linear factor's rows; return their first row index."""
        A, b = _factor_rows(jf)
        m = A.shape[0]
        keys = tuple(jf.keys())
        cols = self._ranges.get(keys)  # the column of each of A's columns (the same key sets recur)
        if cols is None:
            cols = self._ranges[keys] = np.concatenate([np.arange(*self.cols[int(k)]) for k in keys])
        nz = A.nonzero()
        self.rows.append(nz[0] + self.n_rows)
        self.colidx.append(cols[nz[1]])
        self.vals.append(A[nz])
        self.b.append(np.asarray(b, float))
        first = self.n_rows
        self.n_rows += m
        if group is not None:
            self.groups.setdefault(group, []).append((first, m))
        return first

    def add_enu(self, jf: gtsam.GaussianFactor, horizontal: str, vertical: str) -> None:
        """Append a GNSS position factor: its E/N rows to ``horizontal``, its U rows to ``vertical``.

        A node's JacobianFactor stacks its epochs' whitened ``[E, N, U]`` rows (the sigmas are per
        axis, so whitening keeps the rows apart); a HessianFactor's recovered rows mix the axes
        and go to ``horizontal`` whole.
        """
        if isinstance(jf, gtsam.HessianFactor):
            self.add(jf, horizontal)
            return
        first = self.add(jf, None)
        m = self.n_rows - first
        if m % 3:
            self.groups.setdefault(horizontal, []).append((first, m))
            return
        for k in range(0, m, 3):
            self.groups.setdefault(horizontal, []).append((first + k, 2))
            self.groups.setdefault(vertical, []).append((first + k + 2, 1))

    def matrix(self) -> sp.csc_matrix:
        return sp.csc_matrix(
            (np.concatenate(self.vals), (np.concatenate(self.rows), np.concatenate(self.colidx))),
            shape=(self.n_rows, self.n_cols),
        )

    def share(self, group: str) -> sp.csr_matrix:
        """``B_k`` (n_rows x n_rows, block diagonal)."""
        shape = (self.n_rows,) * 2
        first, m = (np.array(x, dtype=np.int64).reshape(-1) for x in zip(*self.groups[group], strict=True))
        blocks = self.dense.get(group)
        if blocks is None:  # a selection of rows
            idx = np.arange(int(m.sum())) + np.repeat(first - (np.cumsum(m) - m), m)
            return sp.csr_matrix((np.ones(len(idx)), (idx, idx)), shape=shape)
        # dense blocks on disjoint row ranges: the canonical CSR at once (rows, then columns, ascending)
        mb = blocks.shape[1]
        if not np.all(m == mb):
            raise SolverError(f"noise estimation: {group} blocks of {sorted(set(m.tolist()))} rows, expected {mb}")
        order = np.argsort(first, kind="stable")
        first, blocks = first[order], blocks[order]
        span = np.arange(mb)
        count = np.zeros(self.n_rows, np.int64)
        count[(first[:, None] + span).ravel()] = mb
        indptr = np.concatenate([[0], np.cumsum(count)])
        indices = np.broadcast_to(first[:, None, None] + span[None, None, :], blocks.shape).ravel()
        return sp.csr_matrix((blocks.reshape(-1), indices, indptr), shape=shape)


def imu_components(pb: Problem) -> dict[str, list[gtsam.PreintegratedCombinedMeasurements]]:
    """The flight's preintegrated factors with only the accelerometer (or gyroscope) white noise.

    Their covariances are the components ``Q_accel``, ``Q_gyro`` of each factor's covariance (the
    propagation is linear in the noise covariances). The covariance an IMU gap adds for its unknown
    motion (:mod:`fgnav.ppk.imu`) is in none of them: it is not a density of the rig, and counted in
    each of the four it made the components sum to more than the factor's covariance (every
    group then came out "not estimable" on a flight with a 10 s gap).
    """
    from fgnav.ppk.imu import preintegrate, preintegration_params

    out = {}
    z = np.zeros((3, 3))
    setters = {
        "accel": "setAccelerometerCovariance",
        "gyro": "setGyroscopeCovariance",
        "accel_bias": "setBiasAccCovariance",
        "gyro_bias": "setBiasOmegaCovariance",
    }
    for group in IMU_GROUPS:
        p = preintegration_params(pb.rig, pb.env)
        p.setIntegrationCovariance(z)
        for other, setter in setters.items():
            if other != group:
                getattr(p, setter)(z)
        out[group] = preintegrate(pb.imu, pb.t_nodes, p, gap_noise=False)
    return out


def _columns(values: gtsam.Values) -> dict[int, tuple[int, int]]:
    """Each key's column range ``[start, stop)`` in a system over ``values`` (keys in increasing order)."""
    zero = values.zeroVectors()
    cols: dict[int, tuple[int, int]] = {}
    off = 0
    for k in sorted(int(x) for x in values.keys()):
        d = zero.at(k).shape[0]
        cols[k] = (off, off + d)
        off += d
    return cols


def _system_at(pb: Problem, values: gtsam.Values, state: Any, comps: _Components, split_up: bool = True) -> _System:
    """The whitened linear system of the whole flight at ``values``, with each group's share."""
    sysm = _System(cols=_columns(values))
    K = pb.n_nodes
    graph, blocks = pb.factors(0, K - 1, 0, K - 2, [], state)
    imu_first: list[int] = []
    imu_j: list[int] = []
    imu_R: list[np.ndarray] = []
    for i in range(graph.size()):
        f = graph.at(i)
        first = sysm.add(f.linearize(values), None)
        if isinstance(f, gtsam.PriorFactorConstantBias) and sysm.n_rows - first == 6:
            # the start prior of the bias: [accelerometer, gyroscope] rows, whitened per axis
            sysm.groups.setdefault("gyro_bias_prior", []).append((first + 3, 3))
        elif isinstance(f, gtsam.CombinedImuFactor):
            j = int(gtsam.Symbol(int(f.keys()[0])).index())
            model = f.noiseModel()
            if not isinstance(model, gtsam.noiseModel.Gaussian):  # preintegrated factors carry their full covariance
                raise SolverError(
                    f"noise estimation: IMU factor {j} has a {type(model).__name__} noise model, not Gaussian"
                )
            imu_first.append(first)
            imu_j.append(j)
            imu_R.append(np.asarray(model.R(), float))
    if imu_first:
        Rs = np.stack(imu_R)
        js = np.array(imu_j)
        for group in IMU_GROUPS:
            Qs = np.asarray(comps[group], float)[js]
            sysm.groups[group] = [(f0, 15) for f0 in imu_first]
            sysm.dense[group] = Rs @ Qs @ Rs.transpose(0, 2, 1)
    rows = pb.rows
    thr_g = pb.opts.gnss_outlier_sigma * math.sqrt(3.0)
    thr_t = pb.opts.track_outlier_sigma

    def add_split(block: Any, inlier: np.ndarray, group: str) -> None:
        # rows the second stage would reject stay in the system but out of the group's estimate
        for mask, g in ((inlier, group), (~inlier, None)):
            if mask.any():
                for jf in block.take(mask).linearize(values):
                    if g == "gnss_pos":
                        sysm.add_enu(jf, "gnss_pos", "gnss_up" if split_up else "gnss_pos")
                    else:
                        sysm.add(jf, g)

    def add_component(block: Any, x: np.ndarray, rows_of: np.ndarray, gi: int, thr: float, group: str) -> None:
        # one robust group of a block's rows ``rows_of`` alone (the other groups switched off): its
        # inliers (whitened norm x[:, gi] within ``thr``) to ``group``, the rest in the system only
        act = np.zeros_like(block.active)
        act[:, gi] = block.active[:, gi]
        on = rows_of & act[:, gi]
        for m, g in ((on & (x[:, gi] <= thr), group), (on & (x[:, gi] > thr), None)):
            if m.any():
                for jf in block.take(m, active=act[m]).linearize(values):
                    sysm.add(jf, g)

    for block in blocks:
        if rows.nhc is not None and type(block) is type(rows.nhc):
            x = block.norms(values)
            for gi, name in enumerate(NHC_GROUPS):
                add_component(block, x, np.ones(len(x), bool), gi, thr_t, name)
            continue
        if block is rows.gauss_markov or not hasattr(block, "x_keys"):
            for jf in block.linearize(values):
                sysm.add(jf, None)
            continue
        if rows.stations is not None and type(block) is type(rows.stations):
            x = block.norms(values)
            for sid in np.unique(block.station):
                mine = block.station == sid
                for name, gi, thr in (("range", 0, thr_t), ("angles", 1, thr_t * math.sqrt(2.0))):
                    add_component(block, x, mine, gi, thr, f"{sid}_{name}")
            continue
        group = "gnss_vel" if rows.gnss_vel is not None and type(block) is type(rows.gnss_vel) else "gnss_pos"
        inl = block.norms(values)[:, 0] <= thr_g
        add_split(block, inl, group)
    return sysm


def sparse_system(
    gfg: gtsam.GaussianFactorGraph, values: gtsam.Values
) -> tuple[sp.csc_matrix, dict[int, tuple[int, int]]]:
    """The whitened Jacobian of a linearized graph as a scipy matrix, and each key's column range."""
    sysm = _System(cols=_columns(values))
    for i in range(gfg.size()):
        f = gfg.at(i)
        if f is not None:
            sysm.add(f, None)
    return sysm.matrix(), sysm.cols


@dataclass(frozen=True)
class HelmertStep:
    """One Helmert step at a solution.

    Attributes:
        groups: the groups, in the order of the arrays.
        theta: variance multipliers relative to the current model (1: fits).
        redundancy: ``r_k = tr(P B_k)`` per group.
        q: ``a^T B_k a`` per group (``a``: whitened residuals).
        ok: groups whose ``theta`` is determined (redundancy and conditioning).
    """

    groups: tuple[str, ...]
    theta: np.ndarray
    redundancy: np.ndarray
    q: np.ndarray
    ok: np.ndarray


def helmert_step(
    pb: Problem,
    values: gtsam.Values,
    state: Any,
    comps: _Components,
    *,
    samples: int = 16,
    seed: int = 0,
    min_redundancy: float = 5.0,
    split_up: bool = True,
) -> HelmertStep:
    r"""Helmert's variance component equations at ``values`` (best invariant quadratic estimate).

    With ``P = I - A N^-1 A^T`` (whitened row space) and the whitened residuals ``a``:
    ``sum_j tr(P B_k P B_j) theta_j = a^T B_k a - tr(P B_k P B_fixed)`` for each estimated group
    ``k``. The traces are Hutchinson estimates with ``v = P z``, ``z ~ N(0, I)``:
    ``tr(P B_k P B_j) = E[v^T B_k P B_j v]`` (one sparse LU of ``N``, one solve per group; 16
    samples: a few per cent on groups of hundreds of rows, the iterations average them further).
    """
    sysm = _system_at(pb, values, state, comps, split_up)
    A = sysm.matrix()
    a = np.concatenate(sysm.b)
    N = (A.T @ A).tocsc()
    d = N.diagonal()
    N = N + sp.diags(np.maximum(1e-10 * d, 1e-12))  # relative to each column: the columns span 1e16 in scale
    try:
        lu = spla.splu(N, permc_spec="COLAMD")
    except RuntimeError as err:  # exactly singular even after the regularization
        raise SolverError(f"noise estimation: the flight's normal matrix is singular ({err})") from err

    def proj(X: np.ndarray) -> np.ndarray:
        out: np.ndarray = X - A @ lu.solve(np.asarray(A.T @ X))
        return out

    rng = np.random.default_rng(seed)
    Vs = proj(rng.standard_normal((A.shape[0], samples)))
    names = tuple(sysm.groups)
    Bs = [sysm.share(g) for g in names]
    BV = [B @ Vs for B in Bs]
    U = [proj(x) for x in BV]  # P B_j v
    G = len(names)
    # B_k v is zero off group k's rows: the column sums over its rows alone are the same sums (in the
    # same order, without the zero terms)
    sup = [np.flatnonzero(np.diff(B.indptr)) for B in Bs]
    same = [next(i for i in range(k + 1) if np.array_equal(sup[i], sup[k])) for k in range(G)]  # IMU groups
    BVs = [BV[k][sup[k]] for k in range(G)]
    S = np.empty((G, G))
    for j in range(G):
        Uj = {i: U[j][sup[i]] for i in set(same)}
        for k in range(G):
            S[k, j] = float(np.mean(np.sum(BVs[k] * Uj[same[k]], axis=0)))
    S = 0.5 * (S + S.T)
    U_fixed = Vs - sum(U)  # P B_fixed v
    s_fixed = np.array([float(np.mean(np.sum(BVs[k] * U_fixed[sup[k]], axis=0))) for k in range(G)])
    q = np.array([float(a @ (B @ a)) for B in Bs])
    red = np.array([float(np.mean(np.sum(Vs[sup[k]] * BVs[k], axis=0))) for k in range(G)])
    ok = red >= min_redundancy
    theta = np.ones(G)
    if ok.any():
        idx = np.flatnonzero(ok)
        Ss = S[np.ix_(idx, idx)]
        rhs = q[idx] - s_fixed[idx] - S[np.ix_(idx, np.flatnonzero(~ok))] @ np.ones(int((~ok).sum()))
        if np.linalg.cond(Ss) < 1e8:
            theta[idx] = np.linalg.solve(Ss, rhs)
        else:
            ok[:] = False
    bad = ok & ~(theta > 0)
    ok &= ~bad
    theta[~ok] = 1.0
    return HelmertStep(groups=names, theta=theta, redundancy=red, q=q, ok=ok)


@single_threaded
def estimate_noise_scale(
    flight: FlightStreams,
    rig: Rig,
    opts: ProblemOptions,
    *,
    max_iterations: int = 6,
    tolerance: float = 0.1,
    min_redundancy: float = 5.0,
) -> NoiseScale:
    """Estimate the sigma multipliers of every group the flight's data can estimate (module docstring).

    Args:
        flight: the flight's typed streams.
        rig: the rig as written.
        opts: problem options (the second stage is not run while estimating; Huber losses are).
        max_iterations: re-solves at most.
        tolerance: stop when every factor changes by less than this fraction.
        min_redundancy: a group with less redundancy keeps factor 1 (noted).

    Raises:
        SolverError: if the flight cannot be solved at all (from :func:`~fgnav.ppk.problem.build_problem`).
    """
    from fgnav.core.streams import head
    from fgnav.ppk.problem import build_problem

    span = opts.noise_estimation_span_s
    full = float(flight.imu.stamp_ns[-1] - flight.imu.stamp_ns[0]) * 1e-9
    flight = head(flight, span) if span is not None else flight
    cut = float(flight.imu.stamp_ns[-1] - flight.imu.stamp_ns[0]) * 1e-9
    flight = aided_head(flight)
    used = float(flight.imu.stamp_ns[-1] - flight.imu.stamp_ns[0]) * 1e-9
    base = dataclasses.replace(opts, noise_estimation=False, noise_scale=None, second_stage=False, lm=LmParams())
    factors: dict[str, float] | None = None
    values = None
    notes: list[str] = []
    red: dict[str, float] = {}
    nrows: dict[str, int] = {}
    converged = False
    it = 0
    base_comps: dict[str, FloatArray] | None = None
    base_f: dict[str, float] = {}
    split_up = True
    prior_est: dict[str, FloatArray] = {}
    for it in range(1, max_iterations + 1):
        pb = build_problem(flight, rig, dataclasses.replace(base, noise_scale=factors))
        if factors is None:
            factors = {g: 1.0 for g in groups_of(pb.meas)}
            if pb.rows.nhc is not None:
                factors.update({g: 1.0 for g in NHC_GROUPS})
        state = pb.rows.new_state()
        K = pb.n_nodes
        graph, blocks = pb.factors(0, K - 1, 0, K - 2, [], state)
        init = values if values is not None and values.size() == pb.full_values().size() else pb.full_values()
        # from the initial estimate the first solve may need more than the limit: the variance
        # components are judged at a converged solution only (as the batch's first stage)
        res = optimize_descending(graph, init, base.lm, blocks)
        values = res.values
        if res.status is LmStatus.MAX_ITERATIONS:
            notes.append(
                f"noise scale: the solve of iteration {it} was still descending after {res.iterations} iterations; "
                "the factors stay as they were"
            )
            break
        if base_comps is None:  # the components scale with the squared factors: preintegrate them once
            base_comps = {
                g: np.array([np.asarray(p.preintMeasCov(), float) for p in v]).reshape(-1, 15, 15)
                for g, v in imu_components(pb).items()
            }
            base_f = dict(factors)
        comps = {g: Q * (factors.get(g, 1.0) / base_f.get(g, 1.0)) ** 2 for g, Q in base_comps.items()}
        step = helmert_step(pb, values, state, comps, seed=it, min_redundancy=min_redundancy, split_up=split_up)
        ok = dict(zip(step.groups, step.ok, strict=True))
        if split_up and "gnss_up" in ok and not (ok["gnss_up"] and ok.get("gnss_pos", False)):
            # a short flight (the up rows are a third of them) or residuals whose scatter is below
            # what the traces expect (time-correlated GNSS: a non-positive estimate): the vertical
            # takes the east/north factor (apply_noise_scale's default without gnss_up)
            split_up = False
            factors.pop("gnss_up", None)
            r_up = dict(zip(step.groups, step.redundancy, strict=True))["gnss_up"]
            notes.append(
                f"noise scale: gnss_pos and gnss_up not determined apart (up redundancy {r_up:.1f}: too few up "
                "rows, or a variance estimate that is not positive); one factor for E/N/U"
            )
            step = helmert_step(pb, values, state, comps, seed=it, min_redundancy=min_redundancy, split_up=False)
        rho = gnss_autocorrelation(pb, values)
        change = 0.0
        for g, th, r, good in zip(step.groups, step.theta, step.redundancy, step.ok, strict=True):
            if g not in factors or g in PRIOR_GROUPS:  # the priors are tested below, never lowered
                continue
            red[g] = float(r)
            nrows[g] = int(pb.rows.node_gnss.size) if g.startswith("gnss") else 0
            if not good:
                if it == 1:
                    why = (
                        f"redundancy {r:.1f}"
                        if r < min_redundancy
                        else f"redundancy {r:.1f}, but its variance estimate is not positive: the other "
                        "groups explain its residuals"
                    )
                    notes.append(f"noise scale: {g} not estimable ({why}); kept 1")
                continue
            f = min(max(math.sqrt(th), 0.1), 10.0)  # one step at most x10
            new = min(max(factors[g] * f, MIN_FACTOR), MAX_FACTOR)
            if g in ("gnss_pos", "gnss_up") and new < 1.0 and rho > MAX_WHITE_AUTOCORRELATION:
                new = 1.0
                if not any("time-correlated" in n for n in notes):
                    notes.append(
                        f"noise scale: the GNSS position residuals are time-correlated (lag-1 autocorrelation "
                        f"{rho:.2f}), so their scatter understates the receiver's error: gnss_pos/gnss_up not lowered "
                        "below 1 "
                        "(model the correlated part in the rig: gnss sigma_pos_correlated_m, correlation_time_s)"
                    )
            change = max(change, abs(new / factors[g] - 1.0))
            factors[g] = new
        for g in PRIOR_GROUPS:
            if g not in step.groups:
                continue
            k = step.groups.index(g)
            up = prior_inflation(float(step.q[k]), float(step.redundancy[k]))
            if up > 1.0:
                cur = factors.get(g, 1.0)
                new = min(cur * up, MAX_FACTOR)
                change = max(change, abs(new / cur - 1.0))
                factors[g] = new
                red[g] = float(step.redundancy[k])
                prior_est[g] = np.asarray(values.atConstantBias(B(pb.start_node)).gyroscope(), float)
        logger.info("noise scale iteration %d: %s (max change %.1f %%)", it, _fmt(factors), 100 * change)
        if change < tolerance:
            converged = True
            break
    assert factors is not None
    for g, b in prior_est.items():
        deg = 180.0 / math.pi
        notes.append(
            f"noise scale: {g} x{factors[g]:.1f}: the flight's gyro bias at the start "
            f"({', '.join(f'{x * deg:+.3g}' for x in b)} deg/s) is beyond the rig's residual bias sigma "
            f"({rig.imu.gyro_bias_sigma * deg:.3g} deg/s); the start prior is widened to "
            f"{rig.imu.gyro_bias_sigma * deg * factors[g]:.3g} deg/s (if this IMU is like that, write it in the rig: "
            f"gyroscope residual_bias_sigma_deg_h: {rig.imu.gyro_bias_sigma * deg * factors[g] * 3600.0:.0f})"
        )
        logger.warning("%s", notes[-1])
    for g, v in factors.items():
        if v in (MIN_FACTOR, MAX_FACTOR):
            notes.append(f"noise scale: {g} at the bound x{v:g}: the rig or the data of {g} is broken")
        elif g in GNSS_GROUPS and v > SUSPECT_FACTOR:
            # a receiver is rarely 10x worse than it says; an IMU that disagrees with it is
            notes.append(
                f"noise scale: {g} x{v:.1f}: the fixes disagree with the IMU far beyond their sigmas; a time "
                "offset between the IMU and the GNSS (fgnav calib time) or a wrong lever arm or mounting would "
                "do this"
            )
            logger.warning("%s", notes[-1])
        elif g in ("accel", "gyro") and v > SUSPECT_FACTOR:
            # a datasheet's white noise is rarely 10x off: the IMU model misses something the data holds
            notes.append(
                f"noise scale: {g} x{v:.1f}: the IMU disagrees with the aiding far beyond its stated noise; "
                "vibration above the datasheet's, a time offset (fgnav calib time), scale or mounting errors, "
                "or a few spans where the IMU record and the aiding disagree (the separation spans of combined) "
                "would do this; the sigmas include it"
            )
            logger.warning("%s", notes[-1])
    if used < cut - 1.0:
        notes.append(
            f"noise scale: estimated from the first {used:.0f} s of the {full:.0f} s flight "
            f"(the {cut - used:.0f} s after the last position aiding have no redundancy)"
        )
    elif span is not None and full > span:
        notes.append(f"noise scale: estimated from the first {span:g} s of the {full:.0f} s flight")
    out = NoiseScale(
        factors=factors, redundancy=red, rows=nrows, iterations=it, converged=converged, notes=tuple(notes)
    )
    logger.info("%s", out.summary())
    return out


def aided_head(flight: FlightStreams, margin_s: float = 1.0) -> FlightStreams:
    """The flight up to ``margin_s`` after its last position aiding (GNSS fix or station epoch).

    Past the last aiding the IMU chain is free: each preintegrated factor brings as many rows as
    the keyframe it adds has states, so that tail has no redundancy for any group, and a long one
    (a flight, or an estimation span, that ends inside a GNSS outage) is dead reckoning hundreds of
    metres from its initial values, which the optimizer needs many more iterations to reach: the
    Helmert step at a solution not yet converged there reads the remaining misfit as IMU noise
    (the 600 s outage of ``benchmarks/robustness.py``: accelerometer x6.6). Without any aiding the
    flight is returned as it is.
    """
    from fgnav.core.streams import head

    ends = [int(s.stamp_ns[-1]) for s in (flight.gnss, *flight.tracks.values()) if s is not None and len(s.stamp_ns)]
    if not ends:
        return flight
    t0 = int(flight.imu.stamp_ns[0])
    return head(flight, max(max(ends) - t0, 0) * 1e-9 + margin_s)


MAX_WHITE_AUTOCORRELATION = 0.5
"""Lag-1 autocorrelation of the GNSS position residuals above which they are not white noise."""


def gnss_autocorrelation(pb: Problem, values: gtsam.Values) -> float:
    """Median over the axes of the lag-1 autocorrelation of the whitened GNSS position residuals."""
    block = pb.rows.gnss_pos
    if block is None or len(block.x_keys) < 10:
        return 0.0
    lin, _, _ = block.evaluate(values)
    r = block.residual(lin.z) / block.sigma
    order = np.argsort(block.source, kind="stable")
    r = r[order] - np.median(r, axis=0)
    num = np.sum(r[1:] * r[:-1], axis=0)
    den = np.sum(r * r, axis=0)
    return float(np.median(num / np.maximum(den, 1e-300)))


def _fmt(f: Mapping[str, float]) -> str:
    return ", ".join(f"{k}={v:.3f}" for k, v in f.items())


def with_noise_scale(sol: Solution, ns: NoiseScale | None) -> Solution:
    """The solution with ``diagnostics["noise_scale"]`` and the trajectory header ``noise_scale``."""
    from fgnav.ppk.solution import Solution

    if ns is None:
        return sol
    tr = sol.trajectory
    notes = "; ".join(x for x in (str(tr.meta.get("notes", "")), ns.summary(), *ns.notes) if x)
    traj = dataclasses.replace(tr, meta={**tr.meta, "noise_scale": ns.text(), "notes": notes})
    diag = {
        **sol.diagnostics,
        "noise_scale": dict(ns.factors),
        "noise_scale_iterations": ns.iterations,
        "noise_scale_converged": ns.converged,
    }
    return Solution(trajectory=traj, method=sol.method, timings_s=sol.timings_s, diagnostics=diag)


def resolve_noise_scale(flight: Any, rig: Rig, opts: _Options) -> tuple[_Options, NoiseScale | None]:
    """The options with the noise scale to use, and that scale (None: neither given nor estimated).

    Given factors (``opts.noise_scale``) are used as they are; otherwise, with
    ``opts.noise_estimation``, they are estimated from the flight (:func:`estimate_noise_scale`).
    """
    from fgnav.ppk.measurements import as_streams

    if opts.noise_scale is not None:
        return opts, NoiseScale(factors=dict(opts.noise_scale), notes=("noise scale: given in the options",))
    if not opts.noise_estimation:
        return opts, None
    ns = estimate_noise_scale(as_streams(flight), rig, opts)
    return dataclasses.replace(opts, noise_scale=dict(ns.factors)), ns
