# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
r"""Marginalization of states leaving a sliding window (Schur complement on the linearized graph).

The states to drop and every factor that touches them are linearized at the current estimate;
gtsam eliminates the dropped variables (``GaussianFactorGraph.eliminatePartialMultifrontal``,
a sparse Schur complement) and the factors that remain on the kept variables (the separator)
become :class:`gtsam.LinearContainerFactor`\ s. Such a factor stores its linearization point and
evaluates, at any later estimate ``x``, the linear residual ``A (x [-] x_lin) - b``: its Jacobian
is frozen at the first estimate (first-estimate Jacobians for the prior), while every other
factor on the separator is relinearized normally. The small inconsistency this creates is the
classic fixed-lag caveat; it is negligible when the separator moves little after it enters the
prior (the window is long enough to have converged it), see ``docs/window.md``.

Why not gtsam's ``BatchFixedLagSmoother``/``IncrementalFixedLagSmoother``: they drive gtsam's
C++ optimizer, which cannot take the numpy blocks of :mod:`fgnav.ppk.factors.vectorized`, and
with Python factors it is two orders of magnitude slower (see :mod:`fgnav.ppk.lm`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from collections.abc import Set as AbstractSet

import gtsam
import numpy as np

from fgnav._typing import FloatArray
from fgnav.ppk.lm import LinearizableBlock


def marginalize_linear(gfg: gtsam.GaussianFactorGraph, drop: Iterable[int]) -> gtsam.GaussianFactorGraph:
    """Marginal of a linear graph on the variables not in ``drop``.

    Args:
        gfg: the linear factors that involve the dropped variables (and possibly others).
        drop: keys to eliminate.

    Returns:
        The factors of ``gfg`` that do not involve ``drop`` plus the new ones from the
        elimination: together a Gaussian density on the kept variables equal to the marginal of
        ``gfg``'s density (the Schur complement of the dropped block of the information matrix).
    """
    keys = [int(k) for k in drop]
    if not keys:
        return gfg
    _, remaining = gfg.eliminatePartialMultifrontal(keys)
    return remaining


def marginal_prior(
    graph: gtsam.NonlinearFactorGraph, blocks: Sequence[LinearizableBlock], values: gtsam.Values, drop: Iterable[int]
) -> list[gtsam.LinearContainerFactor]:
    """Marginalize ``drop`` out of ``graph`` + ``blocks`` into prior factors on the rest.

    Args:
        graph: the nonlinear factors that involve the dropped variables (only those: the
            others carry no information about them and stay in the window as they are).
        blocks: vectorized factor blocks restricted likewise.
        values: the current estimate (linearization point), containing every key involved.
        drop: keys to eliminate.

    Returns:
        Linear-container factors on the kept keys of ``graph``/``blocks``, with their
        linearization point; empty when nothing is kept (all keys dropped).
    """
    gfg = graph.linearize(values)
    for b in blocks:
        for f in b.linearize(values):
            gfg.push_back(f)
    drop_keys = {int(k) for k in drop}
    remaining = marginalize_linear(gfg, drop_keys)
    factors = [remaining.at(i) for i in range(remaining.size())]
    factors = [f for f in factors if f is not None and len(f.keys())]
    kept = {int(k) for f in factors for k in f.keys()}
    lin = subset_values(values, kept)
    return [gtsam.LinearContainerFactor(f, lin) for f in factors]


def linear_prior(remaining: gtsam.GaussianFactorGraph, values: gtsam.Values) -> list[gtsam.LinearContainerFactor]:
    """Wrap the linear factors of a marginal as prior factors linearized at ``values``."""
    factors = [remaining.at(i) for i in range(remaining.size())]
    factors = [f for f in factors if f is not None and len(f.keys())]
    kept = {int(k) for f in factors for k in f.keys()}
    lin = subset_values(values, kept)
    return [gtsam.LinearContainerFactor(f, lin) for f in factors]


def dense_marginal(
    gfg: gtsam.GaussianFactorGraph, keys: Sequence[int], dim: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Mean offset, covariance and information of ``keys`` under a small linear graph (dense).

    The other variables are eliminated by a Schur complement of the information matrix; the
    marginal information is inverted through its eigen-decomposition with the eigenvalues floored
    at 1e-14 of the largest: a direction that no factor constrains comes out with a huge variance
    (and its information, returned as well, near zero) instead of a failed Cholesky.

    Args:
        gfg: linear factors (a few variables: a marginal density and one keyframe's factors).
        keys: the variables wanted, in order.
        dim: their total tangent dimension.

    Returns:
        ``(delta, cov, info)``: the minimizer of ``gfg`` on ``keys`` (tangent offsets from the
        linearization point, concatenated), their joint covariance and information.
    """
    H, eta = dense_hessian(gfg, keys)
    delta, cov, info = marginals_from_hessians([H], [eta], dim)
    return delta[0], cov[0], info[0]


def dense_hessian(
    gfg: gtsam.GaussianFactorGraph, keys: Sequence[int], present: AbstractSet[int] | None = None
) -> tuple[FloatArray, FloatArray]:
    """Information matrix and vector of a small linear graph, ``keys`` first, then its other variables.

    ``present``: the graph's keys when the caller has them (``set(gfg.keyVector())``).
    """
    ordering = gtsam.Ordering()
    want = [int(k) for k in keys]
    for k in want:
        ordering.push_back(k)
    others = sorted((set(gfg.keyVector()) if present is None else present) - set(want))
    for k in others:
        ordering.push_back(k)
    H, eta = gfg.hessian(ordering)
    return np.asarray(H), np.asarray(eta)


def joint_marginal_covariance(gfg: gtsam.GaussianFactorGraph, keys: Sequence[int]) -> FloatArray:
    """Joint covariance of ``keys`` under a linear graph, robust to poor conditioning.

    gtsam's ``Marginals`` eliminates every variable and fails ("indeterminate linear system") when
    the window mixes very stiff directions (the IMU bias random walk between keyframes a few
    hundredths of a second apart: information ~1e13) with weakly determined ones (the common mode
    of the Gauss-Markov GNSS error states and the position: ~0.1), a condition number of ~1e14. Here
    every other variable is eliminated once (gtsam's partial multifrontal Cholesky, QR if that fails
    too), which leaves the joint information of ``keys``; it is inverted through its eigen-
    decomposition (:func:`pinv_psd`). One elimination serves all the keys, whatever their number.

    Args:
        gfg: the linear graph.
        keys: the variables wanted, in order.

    Returns:
        Their joint covariance (gtsam tangent order of the keys).
    """
    want = [int(k) for k in keys]
    others = sorted({int(k) for i in range(gfg.size()) if gfg.at(i) is not None for k in gfg.at(i).keys()} - set(want))
    rest = gfg
    if others:
        ordering = gtsam.Ordering()
        for k in others:
            ordering.push_back(k)
        try:
            _, rest = gfg.eliminatePartialMultifrontal(ordering)
        except RuntimeError:
            _, rest = gfg.eliminatePartialMultifrontal(ordering, gtsam.EliminateQR)
    wanted = gtsam.Ordering()
    for k in want:
        wanted.push_back(k)
    H, _ = rest.hessian(wanted)
    return pinv_psd(0.5 * (H + H.T))


def marginals_from_hessians(
    H: Sequence[FloatArray], eta: Sequence[FloatArray], dim: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`dense_marginal` of many small systems at once (the first ``dim`` variables wanted).

    Systems of the same size are solved together: numpy's eigen-decomposition of a stack of
    matrices costs little more than one of them (a sliding window's sweep has two per keyframe).

    Args:
        H: information matrices, each (d_i, d_i) with ``d_i >= dim``.
        eta: information vectors, each (d_i,).
        dim: dimension of the wanted variables (the leading block).

    Returns:
        ``(delta, cov, info)``: (n, dim), (n, dim, dim), (n, dim, dim).
    """
    n = len(H)
    delta, cov, info = np.empty((n, dim)), np.empty((n, dim, dim)), np.empty((n, dim, dim))
    sizes = np.array([h.shape[0] for h in H], int)
    for d in np.unique(sizes).tolist():
        idx = np.flatnonzero(sizes == d)
        Hs = np.stack([H[i] for i in idx.tolist()])
        es = np.stack([eta[i] for i in idx.tolist()])
        Hs = 0.5 * (Hs + np.swapaxes(Hs, 1, 2))
        Im, e = Hs[:, :dim, :dim], es[:, :dim]
        if d > dim:
            G = Hs[:, :dim, dim:] @ pinv_psd(Hs[:, dim:, dim:])
            Im = Im - G @ Hs[:, dim:, :dim]
            e = e - np.einsum("nij,nj->ni", G, es[:, dim:])
        Im = 0.5 * (Im + np.swapaxes(Im, 1, 2))
        C = pinv_psd(Im)
        delta[idx] = np.einsum("nij,nj->ni", C, e)
        cov[idx], info[idx] = C, Im
    return delta, cov, info


def pinv_psd(M: FloatArray) -> FloatArray:
    """Pseudo-inverses of symmetric PSD matrices (n, d, d), robust to poor conditioning.

    Each matrix is first scaled to a unit diagonal (``S M S``, ``S = diag(M)^-1/2``; a zero diagonal
    stays unscaled), then inverted through its eigen-decomposition with the eigenvalues floored at
    1e-14 of the largest. The scaling matters: a navigation state's information spans ~1e14
    between its axes by units alone (a gyro bias known to 1e-5 rad/s: 1e10; a position 135 m off
    after a long GNSS outage: 5e-5), and a floor relative to the largest eigenvalue of the raw
    matrix would cap every position sigma at ~135 m there. After the scaling the floor only
    touches directions that are near-singular as combinations of the axes, whatever their units.
    """
    d = np.einsum("...ii->...i", M)
    s = np.where(d > 0, 1.0 / np.sqrt(np.where(d > 0, d, 1.0)), 1.0)
    Ms = M * s[..., :, None] * s[..., None, :]
    inv = _inv_well_conditioned(Ms)
    out: FloatArray = inv * s[..., :, None] * s[..., None, :]
    return out


CHOLESKY_CHUNK = 256
"""Matrices per batched Cholesky in :func:`_inv_well_conditioned`."""

CHOLESKY_MAX_TRACE = 1e8
"""Largest trace of a unit-diagonal matrix's inverse taken from its Cholesky factor: its smallest
eigenvalue is then above ``1 / 1e8``, far from the ``1e-14`` floor of :func:`pinv_psd`, where the
two inverses agree to rounding (a condition number below ``d * 1e8``)."""


def _inv_well_conditioned(Ms: FloatArray) -> FloatArray:
    """:func:`pinv_psd`'s inverse of unit-diagonal matrices: Cholesky where well conditioned, else ``eigh``.

    The eigen-decomposition costs 2-3.5 times a Cholesky inverse on stacks of 15-24 dim matrices
    (0.3 s of the 0.42 s of the two-filter fusion of a 600 s flight). The result is the same where
    the floor does not act: a matrix is taken from its Cholesky factor only when it is finite, its
    factorization succeeds and the trace of its inverse (at least its largest eigenvalue) is below
    :data:`CHOLESKY_MAX_TRACE`; the others go through ``eigh`` with the floor.
    """
    flat = Ms.reshape((-1, *Ms.shape[-2:]))
    if flat.shape[-1] == 0:
        return _inv_eigh(Ms)
    inv = np.empty_like(flat)
    bad = np.asarray(~np.isfinite(flat).all(axis=(1, 2)))
    idx = np.flatnonzero(~bad)
    for a in range(0, len(idx), CHOLESKY_CHUNK):
        sel = idx[a : a + CHOLESKY_CHUNK]
        got, ok = _cholesky_inverse(flat[sel])
        inv[sel[ok]] = got[ok]
        bad[sel[~ok]] = True
    if bad.any():
        inv[bad] = _inv_eigh(flat[bad])
    return inv.reshape(Ms.shape)


def _cholesky_inverse(M: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Inverses of a stack of matrices from their Cholesky factors, and which of them to keep.

    numpy factors a stack at once but fails it whole when one matrix is not positive definite:
    the stack is then halved until the failing matrices stand alone, so the others keep the
    fast path.
    """
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        if len(M) == 1:
            return np.empty_like(M), np.zeros(1, bool)
        h = len(M) // 2
        (i1, k1), (i2, k2) = _cholesky_inverse(M[:h]), _cholesky_inverse(M[h:])
        return np.concatenate([i1, i2]), np.concatenate([k1, k2])
    Li = np.linalg.solve(L, np.broadcast_to(np.eye(M.shape[-1]), M.shape))
    inv: FloatArray = np.swapaxes(Li, -1, -2) @ Li
    return inv, np.einsum("...ii->...", inv) <= CHOLESKY_MAX_TRACE


def _inv_eigh(Ms: FloatArray) -> FloatArray:
    """Pseudo-inverses through the eigen-decomposition, eigenvalues floored at 1e-14 of the largest."""
    lam, U = np.linalg.eigh(Ms)
    floor = np.maximum(lam.max(axis=-1, initial=0.0), 1e-300) * 1e-14
    inv: FloatArray = (U / np.maximum(lam, floor[..., None])[..., None, :]) @ np.swapaxes(U, -1, -2)
    return inv


def subset_values(values: gtsam.Values, keys: Iterable[int]) -> gtsam.Values:
    """Copy of the values at ``keys`` (any value types)."""
    want = {int(k) for k in keys}
    out = gtsam.Values(values)
    for k in list(out.keys()):
        if int(k) not in want:
            out.erase(k)
    return out
