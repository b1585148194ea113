"""Our Levenberg-Marquardt loop and marginalization against gtsam's own as oracles, on small graphs."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from fgnav.ppk.factors.blocks import GnssPositionBlock
from fgnav.ppk.factors.noise import noise_model
from fgnav.ppk.keys import X, x_keys
from fgnav.ppk.lm import DampingCache, LmParams, LmStatus, linearize, optimize, optimize_descending
from fgnav.ppk.marginalize import marginal_prior
from fgnav.rig import LossKind, RobustLoss


def _pose_chain(rng: np.random.Generator, n: int) -> tuple[list[gtsam.Pose3], gtsam.NonlinearFactorGraph]:
    """Poses on a curve with odometry (between factors), one prior and a robust GPS-like factor."""
    truth = [
        gtsam.Pose3(gtsam.Rot3.Ypr(0.3 * i, 0.05 * i, -0.02 * i), np.array([5.0 * i, 2.0 * i * i, 0.3 * i]))
        for i in range(n)
    ]
    g = gtsam.NonlinearFactorGraph()
    g.add(gtsam.PriorFactorPose3(X(0), truth[0], noise_model(np.full(6, 0.1))))
    odo = noise_model(np.array([0.01, 0.01, 0.01, 0.05, 0.05, 0.05]))
    for i in range(n - 1):
        d = truth[i].between(truth[i + 1]).retract(rng.normal(0, [0.01, 0.01, 0.01, 0.05, 0.05, 0.05]))
        g.add(gtsam.BetweenFactorPose3(X(i), X(i + 1), d, odo))
    return truth, g


def _perturbed(truth: list[gtsam.Pose3], rng: np.random.Generator, scale: float) -> gtsam.Values:
    v = gtsam.Values()
    for i, p in enumerate(truth):
        v.insert(X(i), p.retract(rng.normal(0, scale, 6)))
    return v


def test_lm_equals_gtsam_levenberg_marquardt(rng: np.random.Generator) -> None:
    truth, graph = _pose_chain(rng, 12)
    lever = np.array([0.2, -0.1, 0.4])
    z = np.array([p.transformFrom(lever) for p in truth]) + rng.normal(0, 0.5, (12, 3))
    z[5] += [15.0, -8.0, 3.0]  # a gross error: the robust loss matters
    loss = RobustLoss(LossKind.HUBER, 1.5)
    sigma = np.full((12, 3), 0.5)
    oracle = gtsam.NonlinearFactorGraph(graph)
    for i in range(12):
        oracle.add(gtsam.GPSFactorArm(X(i), z[i], lever, noise_model(sigma[i], loss)))
    init = _perturbed(truth, rng, 0.2)
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-14)
    params.setMaxIterations(200)
    expected = gtsam.LevenbergMarquardtOptimizer(oracle, init, params).optimize()
    block = GnssPositionBlock(
        x_keys=x_keys(np.arange(12)), z=z, sigma=sigma, source=np.arange(12), lever=lever, loss=loss
    )
    # the oracle's stopping rule: relative 1e-12, absolute 1e-14
    lm = LmParams(max_iterations=200, relative_tolerance=1e-12, absolute_tolerance=1e-14)
    ours = optimize(graph, init, lm, blocks=[block])
    assert ours.status is LmStatus.CONVERGED
    assert ours.final_error == pytest.approx(oracle.error(expected), rel=1e-8)
    for i in range(12):
        d = expected.atPose3(X(i)).localCoordinates(ours.values.atPose3(X(i)))
        assert np.abs(d).max() < 1e-6


def test_damping_cache_and_kept_norms_change_no_number(rng: np.random.Generator) -> None:
    truth, graph = _pose_chain(rng, 12)
    lever = np.array([0.2, -0.1, 0.4])
    z = np.array([p.transformFrom(lever) for p in truth]) + rng.normal(0, 0.5, (12, 3))

    def block() -> GnssPositionBlock:
        return GnssPositionBlock(
            x_keys=x_keys(np.arange(12)), z=z, sigma=np.full((12, 3), 0.5), source=np.arange(12), lever=lever
        )

    init = _perturbed(truth, rng, 0.2)
    plain = optimize(graph, init, blocks=[block()])
    cache = DampingCache()
    optimize(graph, _perturbed(truth, rng, 0.2), blocks=[block()], cache=cache)  # fills the cache
    assert cache.factors
    b = block()
    cached = optimize(graph, init, blocks=[b], cache=cache, forget=False)
    assert cached.history == plain.history and cached.iterations == plain.iterations
    for i in range(12):
        assert np.array_equal(cached.values.atPose3(X(i)).matrix(), plain.values.atPose3(X(i)).matrix())
    # the norms at the result come from the evaluation the optimizer kept there: the same numbers
    assert b.__dict__["_kept"][0] is cached.values
    np.testing.assert_array_equal(b.norms(cached.values), block().norms(cached.values))
    cache.keep_only([X(i) for i in range(6)])  # pruned only when it holds more than twice the keys
    assert len(cache.factors) == 12
    cache.keep_only([X(0), X(1)])  # the keys left: their priors are dropped
    assert set(cache.factors) == {(X(0),), (X(1),)}
    # a block of some of the rows takes the kept evaluation, cut: the same factors as its own
    rows = np.array([2, 3, 7])
    sub, fresh = b.take(rows), b.take(rows)
    assert not b.hand_kept(b.take(rows, scale=np.full(3, 2.0)), rows, cached.values)  # other flags: refused
    assert b.hand_kept(sub, rows, cached.values) and sub.holds(cached.values)
    for f, g in zip(sub.linearize(cached.values), fresh.linearize(cached.values), strict=True):
        assert f.keys() == g.keys()
        for x, y in zip(f.jacobian(), g.jacobian(), strict=True):
            np.testing.assert_array_equal(x, y)


def test_lm_status_reports_what_happened(rng: np.random.Generator) -> None:
    truth, graph = _pose_chain(rng, 6)
    far = _perturbed(truth, rng, 0.5)
    assert optimize(graph, far, LmParams(max_iterations=1)).status is LmStatus.MAX_ITERATIONS
    done = optimize(graph, far, LmParams(max_iterations=100, relative_tolerance=1e-12))
    assert done.status is LmStatus.CONVERGED
    again = optimize(graph, done.values, LmParams(max_iterations=5, relative_tolerance=1e-12))
    assert again.status is LmStatus.CONVERGED  # already at the minimum: no step lowers the cost, none is promised


def test_optimize_descending_goes_on_while_the_cost_falls(rng: np.random.Generator) -> None:
    truth, graph = _pose_chain(rng, 6)
    far = _perturbed(truth, rng, 0.5)
    few = LmParams(max_iterations=2, relative_tolerance=1e-12)
    once = optimize(graph, far, few)
    assert once.status is LmStatus.MAX_ITERATIONS
    more = optimize_descending(graph, far, few, continuations=20)
    # the same minimum as one long run, the iterations and the history of all the runs
    done = optimize(graph, far, LmParams(max_iterations=100, relative_tolerance=1e-12))
    assert more.status is LmStatus.CONVERGED and more.iterations > once.iterations
    assert more.final_error == pytest.approx(done.final_error, rel=1e-9)
    assert more.initial_error == once.initial_error and len(more.history) == more.iterations
    # no continuation when the first run converges
    assert optimize_descending(graph, done.values, few).iterations <= few.max_iterations


class _WrongGradient:
    """A block whose linearization points the wrong way (as a broken factor would)."""

    def error(self, values: gtsam.Values) -> float:
        t = values.atPose3(X(0)).translation()
        return 0.5 * float(np.sum((t - 3.0) ** 2))

    def linearize(self, values: gtsam.Values) -> list[gtsam.JacobianFactor]:
        R = values.atPose3(X(0)).rotation().matrix()
        t = values.atPose3(X(0)).translation()
        A = np.zeros((3, 6))
        A[:, 3:] = -R  # the true Jacobian is +R
        return [gtsam.JacobianFactor(X(0), A, -(t - 3.0), gtsam.noiseModel.Unit.Create(3))]


def test_lm_reports_stuck_when_the_damping_ceiling_is_hit() -> None:
    graph = gtsam.NonlinearFactorGraph()
    v = gtsam.Values()
    v.insert(X(0), gtsam.Pose3())
    graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), noise_model(np.array([0.1, 0.1, 0.1, 1e3, 1e3, 1e3]))))
    r = optimize(graph, v, LmParams(max_iterations=5, lambda_max=1e6), blocks=[_WrongGradient()])
    assert r.status is LmStatus.STUCK and not r.converged


def test_lm_refuses_a_non_finite_start() -> None:
    graph = gtsam.NonlinearFactorGraph()
    graph.add(gtsam.PriorFactorPoint3(X(0), np.zeros(3), noise_model(np.ones(3))))
    v = gtsam.Values()
    v.insert(X(0), np.array([np.nan, 0.0, 0.0]))
    r = optimize(graph, v)
    assert r.status is LmStatus.NOT_FINITE and r.iterations == 0


def _point_chain(rng: np.random.Generator, n: int) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
    g = gtsam.NonlinearFactorGraph()
    v = gtsam.Values()
    g.add(gtsam.PriorFactorPoint3(X(0), np.zeros(3), noise_model(np.full(3, 1.0))))
    for i in range(n):
        v.insert(X(i), rng.normal(0, 1, 3) + i)
        if i:
            g.add(
                gtsam.BetweenFactorPoint3(
                    X(i - 1), X(i), np.ones(3) + rng.normal(0, 0.1, 3), noise_model(np.full(3, 0.1))
                )
            )
        if i % 3 == 0:
            g.add(
                gtsam.PriorFactorPoint3(
                    X(i), np.full(3, float(i)) + rng.normal(0, 0.5, 3), noise_model(np.full(3, 0.5))
                )
            )
    return g, v


def test_marginal_prior_equals_gtsam_batch_fixed_lag_smoother(rng: np.random.Generator) -> None:
    """Linear-Gaussian chain: marginalizing the oldest states loses nothing, as in gtsam's smoother."""
    n, drop = 12, 5
    graph, init = _point_chain(rng, n)
    full = optimize(graph, init, LmParams(max_iterations=50, relative_tolerance=1e-14)).values
    full_marg = gtsam.Marginals(graph, full)
    # ours: factors touching the dropped states become a linear prior on the rest
    dropped = {X(i) for i in range(drop)}
    touching = gtsam.NonlinearFactorGraph()
    rest = gtsam.NonlinearFactorGraph()
    for i in range(graph.size()):
        f = graph.at(i)
        (touching if any(k in dropped for k in f.keys()) else rest).add(f)
    prior = marginal_prior(touching, [], full, dropped)
    kept = gtsam.NonlinearFactorGraph(rest)
    for f in prior:
        kept.add(f)
    kept_init = gtsam.Values()
    for i in range(drop, n):
        kept_init.insert(X(i), init.atPoint3(X(i)))
    ours = optimize(kept, kept_init, LmParams(max_iterations=50, relative_tolerance=1e-14)).values
    ours_marg = gtsam.Marginals(linearize(kept, [], ours), ours)
    # gtsam's BatchFixedLagSmoother, fed the same factors in time order with a lag that drops the same states
    smoother = gtsam.BatchFixedLagSmoother(float(n - drop) - 0.5)
    stamps = gtsam.FixedLagSmootherKeyTimestampMap()
    added = set()
    for i in range(n):
        new = gtsam.NonlinearFactorGraph()
        for j in range(graph.size()):
            f = graph.at(j)
            if j not in added and max(gtsam.Symbol(k).index() for k in f.keys()) == i:
                new.add(f)
                added.add(j)
        vals = gtsam.Values()
        vals.insert(X(i), init.atPoint3(X(i)))
        stamps = gtsam.FixedLagSmootherKeyTimestampMap()
        stamps.insert((X(i), float(i)))
        smoother.update(new, vals, stamps)
    est = smoother.calculateEstimate()
    assert not est.exists(X(0)) and est.exists(X(n - 1))
    for i in range(drop, n):
        np.testing.assert_allclose(ours.atPoint3(X(i)), full.atPoint3(X(i)), atol=1e-9)
        np.testing.assert_allclose(
            ours_marg.marginalCovariance(X(i)), full_marg.marginalCovariance(X(i)), rtol=1e-9, atol=1e-12
        )
        if est.exists(X(i)):
            np.testing.assert_allclose(est.atPoint3(X(i)), full.atPoint3(X(i)), atol=1e-6)
