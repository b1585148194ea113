# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
r"""gtsam wrappers of the measurement models: aiding factors evaluated for all epochs at once.

gtsam calls a Python ``CustomFactor`` once per factor and per linearization; on a 600 s flight
with ~9,000 station factors that costs about 0.1 ms each and dominates the solve. A block holds
the rows of one sensor, evaluates the model of :mod:`fgnav.models` on every row in one
vectorized pass and hands gtsam ready ``JacobianFactor`` s (whitened, robustly reweighted), one
per node. The models' Jacobians are with respect to the navigation tangent ``[dtheta, dp, dv]``
(ENU position); gtsam's ``Pose3`` tangent is ``[dtheta, dt]`` with a body-frame translation
``dp = R dt``, converted here and nowhere else.

The robust loss follows gtsam's ``noiseModel::Robust``: the cost of a factor is
``rho(||whitened error||)`` and its linearization is the whitened system scaled by ``sqrt(w)``,
``w = rho'(x) / x`` (checked against gtsam's mEstimators in the tests). Each row's components
form one or more *groups*, robustified and switched off separately (a station epoch: range, and
azimuth/elevation together).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Self

import gtsam
import numpy as np

from fgnav._typing import Array3, FloatArray
from fgnav.core.state import NavStates
from fgnav.models.base import Linearized
from fgnav.models.gnss import GnssPositionModel, GnssPositionShifted, GnssVelocityModel, GnssVelocityShifted
from fgnav.models.nhc import NonHolonomicModel
from fgnav.models.station import StationAerModel, channel_jacobian
from fgnav.rig import LossKind, RobustLoss


def robust_rho_weight(x: FloatArray, loss: RobustLoss | None) -> tuple[FloatArray, FloatArray]:
    """Cost ``rho(x)`` and weight ``w(x)`` for whitened-error norms ``x`` (gtsam's conventions)."""
    x = np.abs(np.asarray(x, float))
    if loss is None or loss.kind is LossKind.NONE:
        return 0.5 * x * x, np.ones_like(x)
    k = loss.threshold
    if loss.kind is LossKind.HUBER:
        inside = x <= k
        rho = np.where(inside, 0.5 * x * x, k * x - 0.5 * k * k)
        w = np.where(inside, 1.0, k / np.maximum(x, 1e-300))
        return rho, w
    rho = 0.5 * k * k * np.log1p((x / k) ** 2)
    return rho, 1.0 / (1.0 + (x / k) ** 2)


def nav_states(values: gtsam.Values, x_keys: np.ndarray, v_keys: np.ndarray | None = None) -> NavStates:
    """States at the pose keys ``x_keys`` (and velocity keys ``v_keys``; zero velocity without)."""
    M = _pose_rows(values, x_keys)
    v = np.zeros((len(x_keys), 3)) if v_keys is None else vectors(values, v_keys)
    return NavStates(M[:, :9].reshape(-1, 3, 3), M[:, 9:], v)


def vectors(values: gtsam.Values, keys: np.ndarray, dim: int = 3) -> FloatArray:
    """(len(keys), dim) vector values."""
    if len(keys):
        u, inv, char = _key_lookup(keys)
        if char is not None:  # one symbol: gtsam copies them out in one call
            out = gtsam.utilities.extractVectors(values.extract(u), char)
            if out.shape == (len(u), dim):
                return np.asarray(out[inv])
    return np.array([values.atVector(int(k)) for k in keys]).reshape(-1, dim)


_INDEX_BITS = 56  # gtsam.Symbol: 8-bit character, 56-bit index (fgnav.ppk.keys)
_LOOKUPS: dict[int, tuple[np.ndarray, list[int], np.ndarray, str | None]] = {}
_LOOKUPS_MAX = 256


def _key_lookup(keys: np.ndarray) -> tuple[list[int], np.ndarray, str | None]:
    """Unique keys (sorted, as ints), the index of each key among them, and their symbol if they share one.

    A block's key arrays are read at every evaluation and never change: the lookup is kept for
    the last few hundred arrays seen (by identity; the array is held, so its id stays its own).
    """
    hit = _LOOKUPS.get(id(keys))
    if hit is not None and hit[0] is keys:
        return hit[1], hit[2], hit[3]
    k = np.asarray(keys, np.uint64)
    u, inv = np.unique(k, return_inverse=True)
    chars = u >> np.uint64(_INDEX_BITS)
    char = chr(int(chars[0])) if len(u) and (chars == chars[0]).all() else None
    if len(_LOOKUPS) >= _LOOKUPS_MAX:
        _LOOKUPS.pop(next(iter(_LOOKUPS)))  # the oldest entry
    _LOOKUPS[id(keys)] = (keys, u.tolist(), inv, char)
    return _LOOKUPS[id(keys)][1], inv, char


def _pose_rows(values: gtsam.Values, keys: np.ndarray) -> FloatArray:
    """(len(keys), 12) Pose3 values as rows ``[R (row-major), t]``, copied by gtsam in one call.

    ``gtsam.utilities.extractPose3`` returns the poses of a ``Values`` in key order; the unique
    keys are extracted first (``Values.extract``) and the rows mapped back to ``keys``.
    """
    if not len(keys):
        return np.zeros((0, 12))
    u, inv, _ = _key_lookup(keys)
    out: FloatArray = gtsam.utilities.extractPose3(values.extract(u))[inv]
    return out


def shared_vectors(values: gtsam.Values, keys: np.ndarray, dim: int) -> FloatArray:
    """(len(keys), dim) values of vector variables that many rows share (read once per key)."""
    u, inv = np.unique(np.asarray(keys), return_inverse=True)
    vals = np.array([values.atVector(int(k)) for k in u]).reshape(-1, dim)
    out: FloatArray = vals[inv]
    return out


@dataclass
class TimeOffsetColumns:
    """Time-offset state of a block's rows: ``tau = T[0] + T[1] rate`` (drift optional).

    Attributes:
        keys: (M,) key of each row's time-offset variable (one per aiding sensor).
        rate: (M,) time of each row from the sensor's reference epoch [s] (drift column).
        dim: 1 (constant offset) or 2 (offset and drift).
    """

    keys: np.ndarray
    rate: FloatArray
    dim: int = 1

    def take(self, rows: np.ndarray) -> TimeOffsetColumns:
        """Copy keeping ``rows``."""
        return TimeOffsetColumns(self.keys[rows], self.rate[rows], self.dim)

    def tau(self, values: gtsam.Values) -> FloatArray:
        """(M,) offset of each row [s]."""
        v = shared_vectors(values, self.keys, self.dim)
        return v[:, 0] + (v[:, 1] * self.rate if self.dim == 2 else 0.0)

    def columns(self, J_delta: FloatArray) -> ExtraColumns:
        """The columns of ``d prediction / d delta`` (M, m, 1) on the offset (and drift) variable."""
        J = J_delta if self.dim == 1 else np.concatenate([J_delta, J_delta * self.rate[:, None, None]], axis=2)
        return ExtraColumns(self.keys, J)


@dataclass
class ExtraColumns:
    """Jacobian columns of a block on variables other than the node's pose and velocity.

    Attributes:
        keys: (M,) key of the variable for each row.
        J: (M, m, k) Jacobian of each row's prediction with respect to it (unwhitened).
    """

    keys: np.ndarray
    J: FloatArray


@dataclass
class ModelBlock:
    """Rows of one sensor (see the module docstring); subclasses evaluate their model.

    Attributes:
        x_keys: (M,) pose key of each row's node.
        z: (M, m) measurements.
        sigma: (M, m) 1-sigma.
        source: (M,) index of each row in its measurement stream.
        scale: (M,) sigma multiplier (second-stage down-weighting); empty: ones.
        active: (M, G) whether each group of each row is in the graph; empty: all.
        v_keys: (M,) velocity key of each row's node, or None when the model ignores velocity.
    """

    x_keys: np.ndarray
    z: FloatArray
    sigma: FloatArray
    source: np.ndarray
    scale: np.ndarray = field(default_factory=lambda: np.zeros(0))
    active: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    v_keys: np.ndarray | None = None

    groups: tuple[slice, ...] = field(default=(slice(0, 3),), init=False)
    shared_fields: ClassVar[tuple[str, ...]] = ()
    """Array fields that are not per row (kept whole by :meth:`take`)."""

    def __post_init__(self) -> None:
        m = len(self.x_keys)
        if len(self.scale) != m:
            self.scale = np.ones(m)
        if self.active.shape != (m, len(self.groups)):
            self.active = np.ones((m, len(self.groups)), bool)

    def take(self, rows: np.ndarray, **overrides: Any) -> Self:
        """Copy keeping ``rows`` (a mask or indices): every per-row field is cut, the rest shared."""
        n = len(self.x_keys)
        kw: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if not f.init:
                continue
            v = getattr(self, f.name)
            if f.name in self.shared_fields:
                pass
            elif isinstance(v, np.ndarray) and v.ndim >= 1 and len(v) == n:
                v = v[rows]
            elif isinstance(v, StationAerModel | TimeOffsetColumns):
                v = v.take(rows)
            kw[f.name] = v
        kw.update(overrides)
        return type(self)(**kw)

    # ---- what a subclass provides
    def evaluate(self, values: gtsam.Values) -> tuple[Linearized, NavStates, list[ExtraColumns]]:
        """Model prediction and Jacobians at ``values``, the states, and any extra columns."""
        raise NotImplementedError

    def residual(self, z_hat: FloatArray) -> FloatArray:
        """(M, m) ``z_hat - z`` (angles wrapped where the model has them)."""
        return z_hat - self.z

    def losses(self) -> list[tuple[RobustLoss | None, np.ndarray]]:
        """Robust loss of each subset of rows: ``(loss, row mask)`` pairs covering every row."""
        raise NotImplementedError

    # ---- shared machinery
    def _whitened(
        self, values: gtsam.Values, *, nominal: bool = False
    ) -> tuple[FloatArray, Linearized, NavStates, list[ExtraColumns]]:
        lin, x, extra = self.evaluate(values)
        s = self.sigma if nominal else self.sigma * self.scale[:, None]
        return self.residual(lin.z) / s, lin, x, extra

    def group_norms(self, r: FloatArray) -> FloatArray:
        """(M, G) whitened norm of each group."""
        return np.column_stack([np.linalg.norm(r[:, g], axis=1) for g in self.groups])

    def norms(self, values: gtsam.Values) -> FloatArray:
        """(M, G) whitened group norms with the nominal sigma (no down-weighting, non-robust).

        From the evaluation :meth:`error_keep` kept when it was at the very same ``values`` (an
        optimizer's result, checked before the blocks' ``forget``): the same numbers, no model call.
        """
        kept = self.__dict__.get("_kept")
        if kept is not None and kept[0] is values:
            return self.group_norms(self.residual(kept[2].z) / self.sigma)
        r, *_ = self._whitened(values, nominal=True)
        return self.group_norms(r)

    def _weights(self, x: FloatArray) -> tuple[float, FloatArray]:
        cost = 0.0
        w = np.ones_like(x)
        losses = self.__dict__.get("_losses")
        if losses is None:  # the rows and their losses do not change: found once per block
            losses = self.__dict__["_losses"] = self.losses()
        for loss, rows in losses:
            rho, wr = robust_rho_weight(x[rows], loss)
            cost += float(rho[self.active[rows]].sum())
            w[rows] = wr
        return cost, w

    def error(self, values: gtsam.Values) -> float:
        """Total robust cost of the active groups."""
        r, *_ = self._whitened(values)
        return self._weights(self.group_norms(r))[0]

    def error_keep(self, values: gtsam.Values) -> float:
        """:meth:`error`, keeping the model evaluation for the next :meth:`linearize` at the same ``values``.

        For an optimizer that linearizes where it last evaluated the cost (an accepted step): the
        evaluation is reused when :meth:`linearize` receives the very same ``Values`` object, which
        must not have been modified in between (:func:`fgnav.ppk.lm.optimize` never modifies one).
        """
        r, lin, x, extra = self._whitened(values)
        cost, w = self._weights(self.group_norms(r))
        self._kept = (values, r, lin, x, extra, w)
        return cost

    def forget(self) -> None:
        """Drop the evaluation kept by :meth:`error_keep`."""
        self.__dict__.pop("_kept", None)

    def holds(self, values: gtsam.Values) -> bool:
        """Whether the evaluation kept by :meth:`error_keep` is at ``values`` (this very object)."""
        kept = self.__dict__.get("_kept")
        return kept is not None and kept[0] is values

    def hand_kept(self, sub: ModelBlock, rows: np.ndarray, values: gtsam.Values) -> bool:
        """Give ``sub`` the evaluation kept at ``values``, cut to ``rows`` (indices into this block).

        ``sub`` must hold exactly those rows with the same flags (``take(rows)`` with this block's
        ``scale`` and ``active``; checked): its next :meth:`linearize` or :meth:`norms` at ``values``
        then makes no model call. The models are evaluated row by row, so the cut is the evaluation
        of ``sub`` itself. Returns whether there was an evaluation to give.
        """
        if not self.holds(values) or type(sub) is not type(self):
            return False
        same = (
            np.array_equal(sub.x_keys, self.x_keys[rows])
            and np.array_equal(sub.scale, self.scale[rows])
            and np.array_equal(sub.active, self.active[rows])
        )
        if not same:
            return False
        _, r, lin, x, extra, w = self.__dict__["_kept"]
        cut = [ExtraColumns(e.keys[rows], e.J[rows]) for e in extra]
        sub.__dict__["_kept"] = (values, r[rows], Linearized(z=lin.z[rows], H=lin.H[rows]), x[rows], cut, w[rows])
        return True

    def linearize(self, values: gtsam.Values) -> list[gtsam.GaussianFactor]:
        """One whitened, reweighted ``JacobianFactor`` per node (a ``HessianFactor`` on more than three keys)."""
        kept = self.__dict__.pop("_kept", None)
        if kept is not None and kept[0] is values:
            _, r, lin, x, extra, w = kept
        else:
            r, lin, x, extra = self._whitened(values)
            _, w = self._weights(self.group_norms(r))
        m = r.shape[1]
        s = np.zeros((len(r), m))
        for j, g in enumerate(self.groups):
            s[:, g] = (np.sqrt(w[:, j]) * self.active[:, j])[:, None]
        inv = s / (self.sigma * self.scale[:, None])
        H = lin.H
        A_pose = np.empty((len(r), m, 6))
        A_pose[:, :, :3] = H[:, :, :3]
        A_pose[:, :, 3:] = H[:, :, 3:6] @ x.enu_R_body  # dp = R dt (Pose3 tangent)
        A_pose *= inv[:, :, None]
        A_v = H[:, :, 6:] * inv[:, :, None] if self.v_keys is not None else None
        cols = [(e.keys, e.J * inv[:, :, None]) for e in extra]
        b = -r * s
        return _node_factors(self.x_keys, A_pose, self.v_keys, A_v, cols, b, np.any(s > 0, axis=1), s > 0)


def _node_factors(
    x_keys: np.ndarray,
    A_pose: FloatArray,
    v_keys: np.ndarray | None,
    A_v: FloatArray | None,
    cols: Sequence[tuple[np.ndarray, FloatArray]],
    b: FloatArray,
    row_on: np.ndarray,
    comp_on: np.ndarray,
) -> list[gtsam.GaussianFactor]:
    """Stack the rows of each node into one JacobianFactor (active components only; HessianFactor beyond 3 keys)."""
    rows = np.flatnonzero(row_on)
    if not len(rows):
        return []
    order = rows[np.argsort(x_keys[rows], kind="stable")]
    keys_sorted = x_keys[order]
    splits = np.flatnonzero(np.diff(keys_sorted)) + 1
    out: list[gtsam.GaussianFactor] = []
    m = A_pose.shape[1]
    use_v = A_v is not None and bool(np.any(A_v))
    fast, rest = _stacked_factors(x_keys, A_pose, v_keys, A_v if use_v else None, cols, b, comp_on, order, splits)
    for grp in rest:
        comp = comp_on[grp].reshape(-1)
        if len(grp) == 1 and comp.all():
            sel: slice | np.ndarray = slice(None)
        else:
            sel = comp
        terms: dict[int, FloatArray] = {int(x_keys[grp[0]]): A_pose[grp].reshape(-1, 6)[sel]}
        if use_v:
            assert A_v is not None and v_keys is not None
            terms[int(v_keys[grp[0]])] = A_v[grp].reshape(-1, 3)[sel]
        for keys, A in cols:
            k_dim = A.shape[2]
            if len(grp) == 1:
                kk = int(keys[grp[0]])
                terms[kk] = terms.get(kk, 0.0) + A[grp[0]][comp_on[grp[0]]]
                continue
            for kk in np.unique(keys[grp]):
                part = np.zeros((len(grp), m, k_dim))
                mine = keys[grp] == kk
                part[mine] = A[grp][mine]
                terms[int(kk)] = terms.get(int(kk), 0.0) + part.reshape(-1, k_dim)[sel]
        bb = b[grp].reshape(-1)[sel]
        if len(terms) > 3:
            out.append(hessian_factor(terms, bb))
            continue
        out.append(_jacobian_factor(terms, bb))
    it = iter(out)  # the general path's factors, in the order of the groups it was given
    return [f if f is not None else next(it) for f in fast]


_UNIT_MODELS: dict[int, Any] = {}


def _unit(dim: int) -> Any:
    """The unit noise model of a dimension (gtsam's models are immutable: one is shared by every factor)."""
    model = _UNIT_MODELS.get(dim)
    if model is None:
        model = _UNIT_MODELS[dim] = gtsam.noiseModel.Unit.Create(dim)
    return model


def _stacked_factors(
    x_keys: np.ndarray,
    A_pose: FloatArray,
    v_keys: np.ndarray | None,
    A_v: FloatArray | None,
    cols: Sequence[tuple[np.ndarray, FloatArray]],
    b: FloatArray,
    comp_on: np.ndarray,
    order: np.ndarray,
    splits: np.ndarray,
) -> tuple[list[gtsam.JacobianFactor | None], list[np.ndarray]]:
    """The node factors of :func:`_node_factors` whose rows are all fully active, stacked in bulk.

    Nodes with the same number of rows are stacked with one numpy operation per array, leaving
    a loop that only constructs the factors. The same matrices as the general path, so the same
    factors. Left to the general path (returned as row groups, in node order): nodes with a
    switched-off component, nodes of several rows with extra columns (their columns may go to
    different keys), rows whose extra columns share a key with another term, and any factor on
    more than three keys.

    Returns:
        One entry per node (key order): the factor, or None where the general path builds it;
        and the row groups of those nodes.
    """
    starts = np.concatenate([[0], splits])
    counts = np.diff(np.append(starts, len(order)))
    simple = np.logical_and.reduceat(comp_on[order].all(axis=1), starts)
    if 1 + (A_v is not None) + len(cols) > 3:
        simple[:] = False
    elif cols:
        simple &= counts == 1
        first = order[starts]
        term_keys = [x_keys[first]] + ([v_keys[first]] if A_v is not None and v_keys is not None else [])
        for keys, _ in cols:
            k = keys[first]
            for other in term_keys:
                simple &= k != other
            term_keys.append(k)
    fast: list[gtsam.JacobianFactor | None] = [None] * len(starts)
    m = A_pose.shape[1]
    for c in np.unique(counts[simple]).tolist():
        g = np.flatnonzero(simple & (counts == c))
        idx = order[starts[g][:, None] + np.arange(c)]  # (G, c) rows of each node
        n_rows = c * m
        unit = _unit(n_rows)
        kx = x_keys[idx[:, 0]].tolist()
        Ap = A_pose[idx].reshape(len(g), n_rows, 6)
        bb = b[idx].reshape(len(g), n_rows)
        terms: list[tuple[list[int], FloatArray]] = [(kx, Ap)]
        if A_v is not None and v_keys is not None:
            terms.append((v_keys[idx[:, 0]].tolist(), A_v[idx].reshape(len(g), n_rows, 3)))
        for keys, A in cols:  # one row per node here
            terms.append((keys[idx[:, 0]].tolist(), A[idx[:, 0]]))
        gl = g.tolist()
        if len(terms) == 1:
            for n, gi in enumerate(gl):
                fast[gi] = gtsam.JacobianFactor(kx[n], Ap[n], bb[n], unit)
        elif len(terms) == 2:
            (k2, A2) = terms[1]
            for n, gi in enumerate(gl):
                fast[gi] = gtsam.JacobianFactor(kx[n], Ap[n], k2[n], A2[n], bb[n], unit)
        else:
            (k2, A2), (k3, A3) = terms[1], terms[2]
            for n, gi in enumerate(gl):
                fast[gi] = gtsam.JacobianFactor(kx[n], Ap[n], k2[n], A2[n], k3[n], A3[n], bb[n], unit)
    rest = [order[starts[i] : starts[i] + counts[i]] for i in np.flatnonzero(~simple).tolist()]
    return fast, rest


def _jacobian_factor(terms: dict[int, FloatArray], b: FloatArray) -> gtsam.JacobianFactor:
    """``JacobianFactor`` on one to three keys (the arities gtsam's Python constructor has)."""
    unit = gtsam.noiseModel.Unit.Create(len(b))
    (k1, A1), *more = terms.items()
    if not more:
        return gtsam.JacobianFactor(k1, A1, b, unit)
    (k2, A2), *last = more
    if not last:
        return gtsam.JacobianFactor(k1, A1, k2, A2, b, unit)
    ((k3, A3),) = last
    return gtsam.JacobianFactor(k1, A1, k2, A2, k3, A3, b, unit)


def hessian_factor(terms: dict[int, FloatArray], b: FloatArray) -> gtsam.HessianFactor:
    """``0.5 ||sum_k A_k x_k - b||^2`` on more than three keys (gtsam's Python JacobianFactor takes three).

    The information form ``G = A^T A``, ``g = A^T b``, ``f = b^T b`` is split into two-key
    HessianFactors (each cross block once; every diagonal block and ``g`` once, with the first
    key's pairs) and combined by gtsam into one dense HessianFactor: the same quadratic, exactly.
    """
    keys = list(terms)
    A = [np.asarray(terms[k], float) for k in keys]
    gfg = gtsam.GaussianFactorGraph()
    first = True
    n = len(keys)
    for j in range(1, n):
        i = 0
        Gii = A[i].T @ A[i] if j == 1 else np.zeros((A[i].shape[1],) * 2)
        gi = A[i].T @ b if j == 1 else np.zeros(A[i].shape[1])
        gfg.add(
            gtsam.HessianFactor(
                keys[i], keys[j], Gii, A[i].T @ A[j], gi, A[j].T @ A[j], A[j].T @ b, float(b @ b) if first else 0.0
            )
        )
        first = False
    for i in range(1, n):
        for j in range(i + 1, n):
            zi, zj = np.zeros((A[i].shape[1],) * 2), np.zeros((A[j].shape[1],) * 2)
            gfg.add(
                gtsam.HessianFactor(
                    keys[i], keys[j], zi, A[i].T @ A[j], np.zeros(A[i].shape[1]), zj, np.zeros(A[j].shape[1]), 0.0
                )
            )
    return gtsam.HessianFactor(gfg)


@dataclass
class GnssPositionBlock(ModelBlock):
    """GNSS antenna position rows ``p + R l (+ g) - z`` (paper eq. 3), one per epoch.

    With a Gauss-Markov error model each epoch has a state ``g`` (``g_keys``) for the correlated
    part and ``sigma`` is the white part (:class:`GaussMarkovRows`).

    Attributes:
        lever: (3,) ``body_p_ant`` [m] (the value of ``l_key`` is used instead when set).
        loss: robust loss.
        g_keys: (M,) error-state keys, or None.
        l_key: key of an estimated lever arm (Point3), or None.
    """

    lever: FloatArray = field(default_factory=lambda: np.zeros(3))
    loss: RobustLoss | None = None
    g_keys: np.ndarray | None = None
    l_key: int | None = None
    time: TimeOffsetColumns | None = None
    omega_body: Array3 = field(default_factory=lambda: np.zeros((0, 3)))
    accel_body: Array3 = field(default_factory=lambda: np.zeros((0, 3)))
    gravity: float = 0.0
    shared_fields: ClassVar[tuple[str, ...]] = ("lever",)

    def _lever(self, values: gtsam.Values) -> FloatArray:
        return np.asarray(values.atVector(self.l_key)) if self.l_key is not None else np.asarray(self.lever, float)

    def evaluate(self, values: gtsam.Values) -> tuple[Linearized, NavStates, list[ExtraColumns]]:
        """Model :class:`~fgnav.models.gnss.GnssPositionModel` (shifted with a time offset) plus the error state."""
        extra = []
        model: GnssPositionModel | GnssPositionShifted
        if self.time is not None:
            x = nav_states(values, self.x_keys, self.v_keys)
            tau = self.time.tau(values)
            model = GnssPositionShifted(self._lever(values), tau, self.omega_body, self.accel_body, self.gravity)
            extra.append(self.time.columns(model.jacobian_delta(x)))
        else:
            x = nav_states(values, self.x_keys)
            model = GnssPositionModel(self._lever(values))
        lin = model.linearize(x)
        if self.g_keys is not None:
            lin = Linearized(z=lin.z + vectors(values, self.g_keys), H=lin.H)
            extra.append(ExtraColumns(self.g_keys, np.broadcast_to(np.eye(3), (len(x), 3, 3))))
        if self.l_key is not None:
            extra.append(ExtraColumns(np.full(len(x), self.l_key, np.uint64), model.jacobian_lever(x)))
        return lin, x, extra

    def losses(self) -> list[tuple[RobustLoss | None, np.ndarray]]:
        """One loss for all rows."""
        return [(self.loss, np.ones(len(self.x_keys), bool))]


@dataclass
class GnssVelocityBlock(ModelBlock):
    """GNSS antenna velocity rows ``v + R (w x l) - z``, one per epoch, on (pose, velocity).

    Attributes:
        lever: (3,) ``body_p_ant`` [m].
        omega_body: (M, 3) body rate relative to ENU at each epoch (gyro-measured) [rad/s].
        loss: robust loss.
        l_key: key of an estimated lever arm, or None.
    """

    lever: FloatArray = field(default_factory=lambda: np.zeros(3))
    omega_body: Array3 = field(default_factory=lambda: np.zeros((0, 3)))
    loss: RobustLoss | None = None
    l_key: int | None = None
    time: TimeOffsetColumns | None = None
    accel_body: Array3 = field(default_factory=lambda: np.zeros((0, 3)))
    gravity: float = 0.0
    shared_fields: ClassVar[tuple[str, ...]] = ("lever",)

    def evaluate(self, values: gtsam.Values) -> tuple[Linearized, NavStates, list[ExtraColumns]]:
        """Model :class:`~fgnav.models.gnss.GnssVelocityModel` (time-shifted with a time offset)."""
        x = nav_states(values, self.x_keys, self.v_keys)
        lever = np.asarray(values.atVector(self.l_key)) if self.l_key is not None else self.lever
        model: GnssVelocityModel | GnssVelocityShifted
        extra = []
        if self.time is not None:
            tau = self.time.tau(values)
            model = GnssVelocityShifted(lever, tau, self.omega_body, self.accel_body, self.gravity)
            extra.append(self.time.columns(model.jacobian_delta(x)))
        else:
            model = GnssVelocityModel(lever, self.omega_body)
        if self.l_key is not None:  # d/dl of R (w x l) (the shifted term does not depend on l)
            J_l = GnssVelocityModel(lever, self.omega_body).jacobian_lever(x)
            extra.append(ExtraColumns(np.full(len(x), self.l_key, np.uint64), J_l))
        return model.linearize(x), x, extra

    def losses(self) -> list[tuple[RobustLoss | None, np.ndarray]]:
        """One loss for all rows."""
        return [(self.loss, np.ones(len(self.x_keys), bool))]


@dataclass
class NonHolonomicBlock(ModelBlock):
    """Non-holonomic rows of a wheeled vehicle, one per node: ``S (R^T v + w x l)``, measured 0.

    Attributes:
        lever: (3,) the no-slip point from the IMU, FLU [m].
        omega_body: (M, 3) body rate relative to ENU at each node (gyro-measured) [rad/s].
        loss: robust loss (slides, skids).
    """

    lever: FloatArray = field(default_factory=lambda: np.zeros(3))
    omega_body: Array3 = field(default_factory=lambda: np.zeros((0, 3)))
    loss: RobustLoss | None = None
    shared_fields: ClassVar[tuple[str, ...]] = ("lever",)

    groups: tuple[slice, ...] = field(default=(slice(0, 1), slice(1, 2)), init=False)
    """Lateral and vertical, robustified apart (a slide is not a bump)."""

    def evaluate(self, values: gtsam.Values) -> tuple[Linearized, NavStates, list[ExtraColumns]]:
        """Model :class:`~fgnav.models.nhc.NonHolonomicModel`."""
        x = nav_states(values, self.x_keys, self.v_keys)
        return NonHolonomicModel(self.lever, self.omega_body).linearize(x), x, []

    def losses(self) -> list[tuple[RobustLoss | None, np.ndarray]]:
        """One loss for all rows."""
        return [(self.loss, np.ones(len(self.x_keys), bool))]


@dataclass
class StationBlock(ModelBlock):
    """Range and angle rows of station epochs (several stations, several epochs per node).

    Groups: range (component 0) and azimuth/elevation (1, 2), robust and removable separately.

    Attributes:
        model: the rows' :class:`~fgnav.models.station.StationAerModel` (association terms included).
        station: (M,) station id of each row.
        loss: robust loss per station id.
    """

    model: StationAerModel | None = None
    station: np.ndarray = field(default_factory=lambda: np.zeros(0, str))
    loss: dict[str, RobustLoss] = field(default_factory=dict)
    c_keys: np.ndarray | None = None
    raw: Array3 = field(default_factory=lambda: np.zeros((0, 3)))
    c_mask: FloatArray = field(default_factory=lambda: np.zeros((0, 6)))
    time: TimeOffsetColumns | None = None

    groups: tuple[slice, ...] = field(default=(slice(0, 1), slice(1, 3)), init=False)

    def evaluate(self, values: gtsam.Values) -> tuple[Linearized, NavStates, list[ExtraColumns]]:
        """Model :class:`~fgnav.models.station.StationAerModel` (+ calibration leftovers, time offsets).

        With calibration states (``c_keys``) the prediction is ``h(x) + b + k raw``
        (:func:`~fgnav.models.station.channel_jacobian`) with ``[b, k] = c_mask u``: the state
        ``u`` is normalized by the rig's sigmas (``c_mask``, 0 where a component is not stated);
        with a time offset the rows are predicted ``tau`` later.
        """
        assert self.model is not None
        model = self.model
        extra = []
        if self.time is not None:
            model = model.shifted(self.time.tau(values))
        use_v = self.time is not None or (model.delta_s is not None and bool(np.any(model.delta_s)))
        x = nav_states(values, self.x_keys, self.v_keys if use_v else None)
        lin = model.linearize(x)
        if self.time is not None:
            extra.append(self.time.columns(model.jacobian_delta(x)))
        if self.c_keys is not None:
            J = channel_jacobian(self.raw) * self.c_mask[:, None, :]
            c = shared_vectors(values, self.c_keys, 6)
            lin = Linearized(z=lin.z + np.einsum("nij,nj->ni", J, c), H=lin.H)
            extra.append(ExtraColumns(self.c_keys, J))
        return lin, x, extra

    def residual(self, z_hat: FloatArray) -> FloatArray:
        """Azimuth wrapped."""
        e = z_hat - self.z
        e[:, 1] = (e[:, 1] + math.pi) % (2 * math.pi) - math.pi
        return e

    def losses(self) -> list[tuple[RobustLoss | None, np.ndarray]]:
        """The loss of each station."""
        return [(self.loss.get(str(sid)), self.station == sid) for sid in np.unique(self.station)]


@dataclass
class GaussMarkovRows:
    """First-order Gauss-Markov process on the GNSS error states (linear factors).

    ``g[0] ~ N(0, sigma^2)``; ``g[j+1] - phi_j g[j] ~ N(0, sigma^2 (1 - phi_j^2))`` with
    ``phi_j = exp(-|dt_j| / tau)``: the exact discretization for any spacing (outages included).
    The process is stationary and reversible, so the same density can be factored from either
    end: :meth:`reversed` gives the chain with the prior on the last epoch (a backward pass), and
    :meth:`take` a subset of its factors (a sliding window).

    Attributes:
        g_keys: (M,) keys in chain order (time order, or reversed).
        t_s: (M,) epochs [s].
        sigma: (3,) stationary 1-sigma [m].
        tau_s: correlation time [s].
        links: indices ``j`` of the steps ``g[j] -> g[j+1]`` in the graph (None: all).
        prior: whether the stationary prior on ``g[0]`` is in the graph.
    """

    g_keys: np.ndarray
    t_s: FloatArray
    sigma: FloatArray
    tau_s: float
    links: np.ndarray | None = None
    prior: bool = True

    def __post_init__(self) -> None:
        phi = np.exp(-np.abs(np.diff(self.t_s)) / self.tau_s)
        self._phi = phi
        self._q = np.sqrt(np.maximum(1.0 - phi**2, 1e-12))[:, None] * self.sigma[None, :]
        self._links = np.arange(len(phi)) if self.links is None else np.asarray(self.links, int)

    def reversed(self) -> GaussMarkovRows:
        """The same process factored from the last epoch (prior there, steps backwards in time)."""
        return GaussMarkovRows(self.g_keys[::-1].copy(), self.t_s[::-1].copy(), self.sigma, self.tau_s)

    def take(self, links: np.ndarray, prior: bool) -> GaussMarkovRows:
        """The steps ``links`` (indices into the chain) and, if ``prior``, the prior on ``g[0]``."""
        out = copy.copy(self)  # the whole chain's transition terms are shared, not recomputed
        out.links = out._links = np.asarray(links, int)
        out.prior = prior
        return out

    def _res(self, values: gtsam.Values) -> tuple[FloatArray, FloatArray]:
        j = self._links
        r0 = values.atVector(int(self.g_keys[0])) / self.sigma if self.prior else np.zeros(0)
        if not len(j):
            return r0, np.zeros((0, 3))
        ends = self.__dict__.get("_ends")
        if ends is None or ends[0] is not j:  # the steps' end keys, the same arrays at every evaluation
            ends = self.__dict__["_ends"] = (j, self.g_keys[j], self.g_keys[j + 1])
        g0, g1 = vectors(values, ends[1]), vectors(values, ends[2])
        return r0, (g1 - self._phi[j, None] * g0) / self._q[j]

    def error(self, values: gtsam.Values) -> float:
        """0.5 * squared whitened norm."""
        r0, r = self._res(values)
        return 0.5 * float(r0 @ r0 + (r * r).sum())

    def linearize(self, values: gtsam.Values) -> list[gtsam.GaussianFactor]:
        """The prior and one factor per step."""
        r0, r = self._res(values)
        unit = _unit(3)
        out: list[gtsam.GaussianFactor] = []
        if self.prior:
            out.append(gtsam.JacobianFactor(int(self.g_keys[0]), np.diag(1.0 / self.sigma), -r0, unit))
        j = self._links
        if not len(j):
            return out
        inv = 1.0 / self._q[j]
        d = np.arange(3)
        A0 = np.zeros((len(j), 3, 3))
        A0[:, d, d] = -self._phi[j][:, None] * inv
        A1 = np.zeros((len(j), 3, 3))
        A1[:, d, d] = inv
        k0, k1, rhs = self.g_keys[j].tolist(), self.g_keys[j + 1].tolist(), -r
        for n in range(len(j)):
            out.append(gtsam.JacobianFactor(k0[n], A0[n], k1[n], A1[n], rhs[n], unit))
        return out
