# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
from __future__ import annotations

import gtsam
import numpy as np
import pytest

from fgnav.core.state import NavStates
from fgnav.ppk.marginalize import marginal_prior, marginalize_linear

A = gtsam.symbol_shorthand.A


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


def _chain(rng: np.random.Generator, n: int) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
    """A chain of n Vector3 states: a prior on the first, random-noise 'odometry' between
    neighbours, and absolute fixes on some states (a linear problem)."""
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    truth = np.cumsum(rng.normal(0, 1, (n, 3)), axis=0)
    graph.add(
        gtsam.PriorFactorVector(
            A(0), truth[0] + rng.normal(0, 0.5, 3), gtsam.noiseModel.Diagonal.Sigmas(np.full(3, 0.5))
        )
    )
    for i in range(n - 1):
        s = rng.uniform(0.1, 0.5, 3)
        graph.add(
            gtsam.BetweenFactorVector(
                A(i), A(i + 1), truth[i + 1] - truth[i] + rng.normal(0, 1, 3) * s, gtsam.noiseModel.Diagonal.Sigmas(s)
            )
        )
    for i in range(2, n, 3):
        s = rng.uniform(0.5, 2.0, 3)
        graph.add(
            gtsam.PriorFactorVector(A(i), truth[i] + rng.normal(0, 1, 3) * s, gtsam.noiseModel.Diagonal.Sigmas(s))
        )
    for i in range(n):
        values.insert(A(i), truth[i] + rng.normal(0, 3, 3))  # a poor linearization point
    return graph, values


def _solution(
    graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, keys: list[int]
) -> tuple[np.ndarray, np.ndarray]:
    res = gtsam.GaussNewtonOptimizer(graph, values).optimize()
    m = gtsam.Marginals(graph, res)
    kv = gtsam.KeyVector()
    for k in keys:
        kv.append(k)
    mean = np.concatenate([res.atVector(k) for k in keys])
    return mean, m.jointMarginalCovariance(kv).fullMatrix()


def _split(
    graph: gtsam.NonlinearFactorGraph, drop: set[int]
) -> tuple[gtsam.NonlinearFactorGraph, gtsam.NonlinearFactorGraph]:
    touching, rest = gtsam.NonlinearFactorGraph(), gtsam.NonlinearFactorGraph()
    for i in range(graph.size()):
        f = graph.at(i)
        (touching if drop & {int(k) for k in f.keys()} else rest).add(f)
    return touching, rest


@pytest.mark.parametrize("n_drop", [1, 4, 7])
def test_marginal_prior_matches_batch_on_linear_chain(rng: np.random.Generator, n_drop: int) -> None:
    n = 12
    graph, values = _chain(rng, n)
    drop = {A(i) for i in range(n_drop)}
    kept = [A(i) for i in range(n_drop, n)]
    mean_b, cov_b = _solution(graph, values, kept)

    touching, rest = _split(graph, drop)
    priors = marginal_prior(touching, [], values, drop)
    assert priors, "the marginal must leave a prior on the separator"
    assert all(not ({int(k) for k in f.keys()} & drop) for f in priors)
    window = gtsam.NonlinearFactorGraph(rest)
    for f in priors:
        window.add(f)
    kept_values = gtsam.Values()
    for k in kept:
        kept_values.insert(k, values.atVector(k))
    mean_w, cov_w = _solution(window, kept_values, kept)
    np.testing.assert_allclose(mean_w, mean_b, atol=1e-8 * (1 + np.abs(mean_b).max()))
    np.testing.assert_allclose(cov_w, cov_b, atol=1e-10, rtol=1e-8)


def test_marginalize_linear_is_the_schur_complement(rng: np.random.Generator) -> None:
    graph, values = _chain(rng, 6)
    gfg = graph.linearize(values)
    keys = [A(i) for i in range(6)]
    order = gtsam.Ordering()
    for k in keys:
        order.push_back(k)
    H, eta = gfg.hessian(order)
    drop = [A(0), A(1)]
    d = 6  # two Vector3 variables
    schur = H[d:, d:] - H[d:, :d] @ np.linalg.solve(H[:d, :d], H[:d, d:])
    rem = marginalize_linear(gfg, drop)
    order_k = gtsam.Ordering()
    for k in keys[2:]:
        order_k.push_back(k)
    # the remaining graph holds the untouched factors plus the Schur-complement factor
    H2, eta2 = rem.hessian(order_k)
    np.testing.assert_allclose(H2, schur, rtol=1e-9, atol=1e-9)
    eta_s = eta[d:] - H[d:, :d] @ np.linalg.solve(H[:d, :d], eta[:d])
    np.testing.assert_allclose(eta2, eta_s, rtol=1e-9, atol=1e-9)


def test_pinv_psd_keeps_a_large_variance_next_to_a_stiff_bias(rng: np.random.Generator) -> None:
    """A navigation state after a long GNSS outage: a gyro bias known to 2e-5 rad/s (information
    ~1e10) beside a position known to 1 km (1e-6). Floored at 1e-14 of the raw matrix's largest
    eigenvalue, the inverse capped every position sigma at ~135 m in the 600 s outage of the
    robustness benchmark; the unit-diagonal scaling keeps the inverse exact."""
    from fgnav.ppk.fusion import PassEstimate, information
    from fgnav.ppk.marginalize import pinv_psd

    sig = np.array([1e-3] * 3 + [1e3] * 3 + [5.0] * 3 + [1e-4] * 3 + [2e-5] * 3)  # [dtheta, dp, dv, b_a, b_g]
    L = np.tril(rng.normal(0, 0.3, (15, 15)), -1) + np.eye(15)
    Rc = L @ L.T
    Rc /= np.sqrt(np.outer(np.diag(Rc), np.diag(Rc)))  # a correlation matrix (condition ~1e2)
    C = Rc * np.outer(sig, sig)
    info = np.linalg.inv(C)
    info = 0.5 * (info + info.T)
    got = pinv_psd(info[None])[0]
    np.testing.assert_allclose(np.sqrt(np.diag(got)), sig, rtol=1e-6)
    np.testing.assert_allclose(got / np.outer(sig, sig), Rc, atol=1e-6)
    # the fusion's information of a covariance goes through the same inverse
    n = 2
    est = PassEstimate(
        NavStates(np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), np.zeros((n, 3))), np.zeros((n, 6)), np.stack([C, C])
    )
    I_back = information(est)
    np.testing.assert_allclose(np.linalg.inv(I_back[1]) / np.outer(sig, sig), Rc, atol=1e-6)
    # a direction no factor constrains still comes out huge, not as a failure
    z = info.copy()
    z[3, :], z[:, 3] = 0.0, 0.0
    assert np.all(np.isfinite(pinv_psd(z[None]))) and pinv_psd(z[None])[0][3, 3] > 1e10


def test_pinv_psd_cholesky_path_matches_the_eigen_path_and_leaves_the_floor_to_it(rng: np.random.Generator) -> None:
    """The Cholesky inverse (the fast path) agrees with the floored eigen-decomposition where the
    floor does not act, every matrix it would get wrong (singular, nearly singular) goes the eigen
    path, and the good matrices of a chunk that holds such a one keep the fast path (numpy fails a
    batched factorization whole: until the stack was halved down to the failing matrix, one
    singular matrix sent its 255 neighbours to ``eigh``)."""
    from fgnav.ppk import marginalize as mz

    n, d = 2 * mz.CHOLESKY_CHUNK + 37, 21
    A = rng.normal(size=(n, d, d + 4))
    M = A @ np.swapaxes(A, 1, 2)
    M[::5] *= np.outer(np.logspace(-6, 6, d), np.logspace(-6, 6, d))  # badly scaled, well conditioned
    B = rng.normal(size=(n, d, 4))
    sing = (np.arange(n) % 97 == 3) | (np.arange(n) == n - 5)  # one in each chunk at least
    M[sing] = (B @ np.swapaxes(B, 1, 2))[sing]  # rank 4
    near = (np.arange(n) % 89 == 6) & (np.arange(n) % 5 != 0) & ~sing
    lam, U = np.linalg.eigh(M[near])
    lam[:, 0] = lam[:, -1] * 1e-13  # below the trace bound, above the floor
    M[near] = (U * lam[:, None, :]) @ np.swapaxes(U, 1, 2)

    def eigen_path(M: np.ndarray) -> np.ndarray:
        dg = np.einsum("...ii->...i", M)
        s = 1.0 / np.sqrt(dg)
        return mz._inv_eigh(M * s[..., :, None] * s[..., None, :]) * s[..., :, None] * s[..., None, :]

    got, ref = mz.pinv_psd(M), eigen_path(M)
    ok = ~(sing | near)
    np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-7, atol=0)
    # ... from the Cholesky factor, every one of them (the eigen path gives other last bits); every
    # chunk here holds a singular matrix
    assert all(sing[a : a + mz.CHOLESKY_CHUNK].any() for a in range(0, n, mz.CHOLESKY_CHUNK))
    same = [bool(np.array_equal(g, r)) for g, r in zip(got[ok], ref[ok], strict=True)]
    assert not any(same), f"{sum(same)} of {len(same)} good matrices went the eigen path"
    # the floored ones are the eigen path's own result, bit for bit
    np.testing.assert_array_equal(got[sing | near], ref[sing | near])
    # an inverse of a well-conditioned matrix is one
    plain = np.flatnonzero(ok & (np.arange(n) % 5 != 0))[:5]
    np.testing.assert_allclose(got[plain] @ M[plain], np.broadcast_to(np.eye(d), (5, d, d)), atol=1e-8)
    # one matrix and a stack of one give the same
    np.testing.assert_array_equal(mz.pinv_psd(M[0]), mz.pinv_psd(M[:1])[0])
