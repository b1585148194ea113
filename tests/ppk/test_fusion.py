# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fgnav.core.state import NavStates
from fgnav.io.trajectory import Trajectory
from fgnav.ppk.fusion import (
    STATE_DIM,
    FusionOptions,
    PassEstimate,
    PassResult,
    SharedStates,
    Weighting,
    fuse_gaussian,
    fuse_passes,
    outage_clocks,
    outage_weights,
    quality,
    separation_statistics,
    two_filter,
)

GAP = (100.0, 160.0)  # GNSS missing strictly between these epochs


def _gnss() -> np.ndarray:
    t = np.arange(0.0, 301.0)
    return t[(t <= GAP[0]) | (t >= GAP[1])]


def test_weights_equal_while_gnss_healthy() -> None:
    t = np.arange(0.0, 100.0, 0.2)
    w, q_f, q_b = outage_weights(t, _gnss(), FusionOptions())
    np.testing.assert_array_equal(w, 0.5)
    np.testing.assert_array_equal(q_f, 1.0)


def test_weights_at_outage_edges() -> None:
    opts = FusionOptions()
    eps = 0.2
    t = np.array([GAP[0] + eps, 0.5 * (GAP[0] + GAP[1]), GAP[1] - eps])
    w, _, _ = outage_weights(t, _gnss(), opts)
    # just after the outage starts the forward pass has barely lost GNSS, the backward one has
    # been without it for the whole outage: and the reverse at the end
    q_short, q_long = quality(np.array([eps]), opts)[0], quality(np.array([GAP[1] - GAP[0] - eps]), opts)[0]
    assert w[0] == pytest.approx(q_short / (q_short + q_long))
    assert w[0] > 0.99
    assert w[1] == pytest.approx(0.5)
    assert w[2] == pytest.approx(1.0 - w[0])
    dense = np.linspace(GAP[0] + eps, GAP[1] - eps, 200)
    assert np.all(np.diff(outage_weights(dense, _gnss(), opts)[0]) < 0)


def test_decay_law_is_configurable() -> None:
    t = np.array([GAP[0] + 10.0])
    slow = outage_weights(t, _gnss(), FusionOptions(decay_time_s=100.0))[0]
    fast = outage_weights(t, _gnss(), FusionOptions(decay_time_s=2.0))[0]
    # the forward pass is 10 s into a 60 s outage: the backward clock reads 50 s
    assert fast > slow > 0.5


def test_bridged_estimates_count_from_the_nearer_end() -> None:
    t = np.array([GAP[0] + 5.0, GAP[1] - 5.0])
    tau_f, tau_b = outage_clocks(t, _gnss(), 2.5, seen_forward_s=t + 100.0, seen_backward_s=t - 100.0)
    np.testing.assert_allclose(tau_f, 5.0)
    np.testing.assert_allclose(tau_b, 5.0)
    tau_f, tau_b = outage_clocks(t, _gnss(), 2.5)
    np.testing.assert_allclose(tau_f, [5.0, 55.0])
    np.testing.assert_allclose(tau_b, [55.0, 5.0])


def test_no_gnss_before_first_epoch_counts_for_forward_only() -> None:
    g = np.arange(50.0, 100.0)
    tau_f, tau_b = outage_clocks(np.array([10.0]), g, 2.5)
    assert math.isinf(tau_f[0]) and tau_b[0] == pytest.approx(40.0)
    w, _, _ = outage_weights(np.array([10.0]), g, FusionOptions())
    assert w[0] == 0.0


def test_fully_correlated_equal_estimates_keep_their_covariance() -> None:
    C = np.tile(np.diag([1.0, 4.0, 9.0]), (3, 1, 1))
    x = np.zeros((3, 3))
    _, Cf = fuse_gaussian(x, C, x, C, np.full(3, 0.5), np.ones(3))
    np.testing.assert_allclose(Cf, C)
    _, Ci = fuse_gaussian(x, C, x, C, np.full(3, 0.5), np.zeros(3))
    np.testing.assert_allclose(Ci, C / 2)


def _estimate(R: np.ndarray, p: np.ndarray, cov: np.ndarray) -> PassEstimate:
    n = len(p)
    return PassEstimate(NavStates(R, p, np.zeros((n, 3))), np.zeros((n, 6)), cov)


def _pass(t: np.ndarray, R: np.ndarray, p: np.ndarray, sigma: float, *, backward: bool) -> PassResult:
    n = len(t)
    cov = np.tile(np.eye(STATE_DIM) * sigma**2, (n, 1, 1))
    est = _estimate(R, p, cov)
    return PassResult(
        t_s=t,
        lagged=est,
        filtered=est,
        predicted=est,
        aiding_used=np.ones(n, int),
        aiding_rejected=np.zeros(n, int),
        backward=backward,
        seen_t_s=t,
        consistent=np.ones(n, bool),
        gnss_nis=np.ones(n),
        origin=(43.0, 125.0, 200.0),
        gnss_t_s=_gnss(),
        aiding_t_s=_gnss(),
    )


def test_two_filter_is_the_information_fusion_of_independent_estimates(rng: np.random.Generator) -> None:
    # linear parts (positions, velocities, biases): the product of the two Gaussians exactly
    n = 200
    L = rng.normal(0, 0.01, (2, n, STATE_DIM, STATE_DIM))  # attitude sigma ~0.04 rad: the linear range
    C = L @ np.swapaxes(L, 2, 3) + 1e-4 * np.eye(STATE_DIM)
    truth = NavStates(np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    est = []
    for k in range(2):
        e = np.einsum("nij,nj->ni", np.linalg.cholesky(C[k]), rng.normal(0, 1, (n, STATE_DIM)))
        est.append(PassEstimate(truth.plus(e[:, :9]), e[:, 9:], C[k]))
    tf = two_filter(est[0], est[1])
    info = np.linalg.inv(C[0]) + np.linalg.inv(C[1])
    np.testing.assert_allclose(tf.estimate.cov, np.linalg.inv(info), rtol=1e-6, atol=1e-10)
    # the fused error is consistent with the fused covariance (independent inputs): NEES ~ chi2(15)
    err = np.concatenate([tf.estimate.states.minus(truth), tf.estimate.bias], axis=1)
    nees = np.einsum("ni,nij,nj->n", err, np.linalg.inv(tf.estimate.cov), err)
    assert 13.0 < nees.mean() < 17.0
    # and beats each input
    for e in est:
        e_in = np.concatenate([e.states.minus(truth), e.bias], axis=1)
        assert np.mean(err[:, 3:6] ** 2) < np.mean(e_in[:, 3:6] ** 2)


def _shared_pass(
    rng: np.random.Generator, c: np.ndarray, m: int, n_rows: int, prior: np.ndarray
) -> tuple[PassEstimate, np.ndarray, np.ndarray]:
    """One pass of a linear problem: rows ``z = A x + G c + e`` on the 15-D state ``x = 0`` and the
    shared parameters ``c`` (prior information ``prior``, mean 0). Returns the pass's joint estimate
    of ``[x, c]``, its data information and information vector (the prior excluded)."""
    n = len(c)
    A = rng.normal(0, 1, (n, n_rows, STATE_DIM))
    G = rng.normal(0, 3, (n, n_rows, m))  # a leftover that moves every row: weakly determined next to x
    # the attitude on rows of its own (1e-3 rad): its manifold steps do not reach the linear parts
    A[:, :, :3], A[:, :3], G[:, :3] = 0.0, 0.0, 0.0
    A[:, :3, :3] = 1e3 * np.eye(3)
    J = np.concatenate([A, G], axis=2)
    z = np.einsum("nij,nj->ni", G, c) + rng.normal(0, 1, (n, n_rows))
    I_data = np.swapaxes(J, 1, 2) @ J
    eta = np.einsum("nji,nj->ni", J, z)
    info = I_data.copy()
    info[:, STATE_DIM:, STATE_DIM:] += prior  # each pass starts from the shared prior
    cov = np.linalg.inv(info)
    est = np.einsum("nij,nj->ni", cov, eta)
    truth = NavStates(np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    x = est[:, :STATE_DIM]
    I_nav = np.linalg.inv(cov[:, :STATE_DIM, :STATE_DIM])
    shared = SharedStates(est[:, STATE_DIM:], info, np.ones(n, bool), prior)
    return PassEstimate(truth.plus(x[:, :9]), x[:, 9:], cov[:, :STATE_DIM, :STATE_DIM], I_nav, shared), I_data, eta


def test_two_filter_fuses_the_shared_states_jointly_with_their_prior_once(rng: np.random.Generator) -> None:
    # both passes estimate the same flight-wide leftovers c from the same prior: as navigation
    # marginals their errors look independent (they are not); fused on the augmented state, with the
    # prior counted once, the result is the whole problem's (linear case: exactly)
    n, m = 400, 3
    prior = np.diag([1.0, 4.0, 0.25])
    c = rng.normal(0, 1, (n, m)) / np.sqrt(np.diag(prior))  # the draw the prior describes
    f, I_f, eta_f = _shared_pass(rng, c, m, 20, prior)
    b, I_b, eta_b = _shared_pass(rng, c, m, 20, prior)
    info = I_f + I_b
    info[:, STATE_DIM:, STATE_DIM:] += prior
    cov = np.linalg.inv(info)
    joint = np.einsum("nij,nj->ni", cov, eta_f + eta_b)[:, :STATE_DIM]
    tf = two_filter(f, b)
    np.testing.assert_allclose(tf.estimate.cov, cov[:, :STATE_DIM, :STATE_DIM], rtol=1e-6, atol=1e-12)
    got = np.concatenate([tf.estimate.states.enu_p, tf.estimate.bias], axis=1)
    np.testing.assert_allclose(got, np.concatenate([joint[:, 3:6], joint[:, 9:]], axis=1), atol=1e-9)
    # and so the fused errors are consistent with the fused covariance (NEES ~ chi2(15))
    truth = NavStates(np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    err = np.concatenate([tf.estimate.states.minus(truth), tf.estimate.bias], axis=1)
    nees = np.einsum("ni,nij,nj->n", err, np.linalg.inv(tf.estimate.cov), err)
    assert 13.5 < nees.mean() < 16.5
    # the navigation marginals alone lose what the passes share: a larger error (here ~1.2x the MSE)
    alone = two_filter(dataclasses.replace(f, shared=None), dataclasses.replace(b, shared=None))
    err_alone = np.concatenate([alone.estimate.states.minus(truth), alone.estimate.bias], axis=1)
    assert np.mean(err_alone[:, 3:] ** 2) > 1.1 * np.mean(err[:, 3:] ** 2)


def test_two_filter_takes_the_other_estimate_where_one_has_no_information() -> None:
    n = 2
    R = np.tile(np.eye(3), (n, 1, 1))
    f = _estimate(R, np.zeros((n, 3)), np.tile(np.eye(STATE_DIM), (n, 1, 1)))
    none = np.tile(np.diag(np.full(STATE_DIM, np.inf)), (n, 1, 1))
    b = _estimate(R, np.ones((n, 3)), none)
    tf = two_filter(f, b)
    np.testing.assert_allclose(tf.estimate.states.enu_p, 0.0, atol=1e-12)
    np.testing.assert_allclose(tf.estimate.cov, f.cov, atol=1e-9)
    tf = two_filter(b, f)
    np.testing.assert_allclose(tf.estimate.states.enu_p, 0.0, atol=1e-9)


def test_attitude_is_fused_on_the_manifold() -> None:
    t = np.array([10.0, 20.0])
    # yaw +170 deg and -170 deg: the geodesic mean is 180 deg, the Euler mean 0 deg
    Rf = Rotation.from_euler("z", [[170.0], [170.0]], degrees=True).as_matrix()
    Rb = Rotation.from_euler("z", [[-170.0], [-170.0]], degrees=True).as_matrix()
    p = np.zeros((2, 3))
    for weighting in Weighting:
        traj = fuse_passes(
            _pass(t, Rf, p, 0.3, backward=False),
            _pass(t, Rb, p, 0.3, backward=True),
            FusionOptions(weighting=weighting),
        )
        yaw = np.degrees(traj.rpy[:, 2])
        np.testing.assert_allclose(np.abs(yaw), 180.0, atol=1e-6)
        np.testing.assert_allclose(np.degrees(traj.extra["sep_att_z"]), 20.0, atol=1e-6)


def test_fused_trajectory_qc_columns_and_statistics() -> None:
    t = np.array([50.0, 130.0, 200.0])
    R = np.tile(np.eye(3), (3, 1, 1))
    pf = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 0, 0]])
    pb = np.array([[0.2, 0, 0], [-1.0, 0, 0], [0.0, 0, 0]])
    traj = fuse_passes(_pass(t, R, pf, 0.5, backward=False), _pass(t, R, pb, 0.5, backward=True))
    assert isinstance(traj, Trajectory)
    np.testing.assert_array_equal(traj.extra["gnss_available"], [1.0, 0.0, 1.0])
    np.testing.assert_array_equal(traj.extra["aided"], [1.0, 0.0, 1.0])
    np.testing.assert_allclose(traj.extra["sep_e"], pf[:, 0] - pb[:, 0])
    np.testing.assert_allclose(traj.extra["fwd_e"], pf[:, 0])
    stats = separation_statistics(traj)
    row = stats[(stats.quantity == "position") & (stats.subset == "outage")].iloc[0]
    assert row["count"] == 1 and row["max"] == pytest.approx(2.0)
    row = stats[(stats.quantity == "position") & (stats.subset == "all")].iloc[0]
    assert row["mean"] == pytest.approx((0.2 + 2.0 + 0.0) / 3)
    assert {"rmse", "mean", "median", "std", "min", "max"} <= set(stats.columns)


def test_separation_check_flags_the_span_and_takes_the_pass_that_fits_the_gnss(
    caplog: pytest.LogCaptureFixture,
) -> None:
    t = np.arange(0.0, 20.0)
    n = len(t)
    R = np.tile(np.eye(3), (n, 1, 1))
    pf = np.zeros((n, 3))
    pb = np.zeros((n, 3))
    pb[5:9, 0] = 2.0  # 2 m apart with sigma 0.1 m: 14 sigma
    fw = _pass(t, R, pf, 0.1, backward=False)
    bw = dataclasses.replace(_pass(t, R, pb, 0.1, backward=True), gnss_nis=np.where(np.arange(n) < 10, 30.0, 1.0))
    with caplog.at_level("WARNING", logger="fgnav.ppk.fusion"):
        traj = fuse_passes(fw, bw)
    np.testing.assert_array_equal(np.flatnonzero(traj.extra["sep_flag"]), [5, 6, 7, 8])
    np.testing.assert_array_equal(traj.extra["fused_from"][5:9], 1.0)
    np.testing.assert_allclose(traj.enu_p[5:9], 0.0)  # the forward pass, which fits the GNSS
    assert traj.sigma_p is not None
    np.testing.assert_allclose(traj.sigma_p[5:9], 0.1)  # with its own covariance, not the fused one
    np.testing.assert_allclose(traj.sigma_p[:5], 0.1 / math.sqrt(2.0))
    assert "5.0-8.0 s (4 keyframes)" in caplog.text and "forward" in caplog.text
    assert "5.0-8.0 s" in traj.meta["separation_spans"]


def test_outage_clocks_count_every_position_aiding() -> None:
    # GNSS missing 100-160 s, a station keeps aiding 120-140 s: the unaided gaps are 100-120, 140-160
    station = np.arange(120.0, 140.5, 0.5)
    aiding = np.sort(np.concatenate([_gnss(), station]))
    t = np.array([110.0, 130.0, 150.0])
    tau_f, tau_b = outage_clocks(t, aiding, 2.5)
    np.testing.assert_allclose(tau_f, [10.0, 0.0, 10.0])
    np.testing.assert_allclose(tau_b, [10.0, 0.0, 10.0])
    tau_f, _ = outage_clocks(t, _gnss(), 2.5)
    np.testing.assert_allclose(tau_f, [10.0, 30.0, 50.0])


def test_separation_statistics_needs_qc_columns() -> None:
    t = np.array([0.0, 1.0])
    z = np.zeros((2, 3))
    with pytest.raises(KeyError, match="sep_e"):
        separation_statistics(Trajectory(t_s=t, enu_p=z, enu_v=z, rpy=z, origin=(0.0, 0.0, 0.0)))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(11)


def test_choosing_a_pass_without_gnss_near_the_span_takes_the_smaller_covariance_silently() -> None:
    """No GNSS NIS near a separation span (a station-only stretch): the pass with the smaller
    causal covariance is trusted, and numpy's "Mean of empty slice" warning no longer reaches the
    user (it was printed on such spans)."""
    import warnings

    from fgnav.ppk.fusion import _choose

    t = np.arange(0.0, 20.0)
    R = np.tile(np.eye(3), (len(t), 1, 1))
    p = np.zeros((len(t), 3))
    fw = _pass(t, R, p, 0.5, backward=False)
    bw = _pass(t, R, p, 0.2, backward=True)
    fw = dataclasses.replace(fw, gnss_nis=np.full(len(t), np.nan))
    bw = dataclasses.replace(bw, gnss_nis=np.full(len(t), np.nan))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _choose(fw, bw, 5, 9, t) == (-1, "smaller covariance", False)
        assert _choose(bw, fw, 5, 9, t) == (1, "smaller covariance", False)


def test_a_gnss_fit_that_does_not_decide_leaves_the_choice_to_the_covariance() -> None:
    """The passes disagree at the flight's end, where the backward pass starts (its causal
    covariance is large), and the fixes near the span fit both (mean NIS 0.85 and 0.86): the
    better-informed forward pass is taken. Choosing on the 1 % NIS difference took the backward
    pass there, 4.5 m off (clock-offset scenario, seed 2044). A clear misfit still decides."""
    from fgnav.ppk.fusion import NIS_DECISIVE, _choose

    t = np.arange(0.0, 20.0)
    R = np.tile(np.eye(3), (len(t), 1, 1))
    p = np.zeros((len(t), 3))
    fw = dataclasses.replace(_pass(t, R, p, 0.1, backward=False), gnss_nis=np.full(len(t), 0.86))
    bw = dataclasses.replace(_pass(t, R, p, 2.0, backward=True), gnss_nis=np.full(len(t), 0.85))
    side, why, evidence = _choose(fw, bw, 15, 19, t)
    assert side == 1 and why.startswith("smaller covariance") and "not decisive" in why and not evidence
    misfit = dataclasses.replace(fw, gnss_nis=np.full(len(t), 0.85 * NIS_DECISIVE * 1.01))
    assert _choose(misfit, bw, 15, 19, t) == (-1, f"GNSS NIS 0.85 vs {0.85 * NIS_DECISIVE * 1.01:.2f}", True)


def test_an_unaided_span_without_evidence_keeps_the_fused_estimate_with_a_wider_covariance(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Inside a GNSS outage (no position aiding at all) the passes separate by 2 m with 0.3 m
    sigmas each (NIS 22 against the 3-sigma 14.2) and the fixes near the span fit both: nothing
    says which pass is wrong. Taking one pass's fixed-lag estimate there dropped the other's
    information (a 600 s outage, paper flight seed 2053 with walking biases: 1021 m off against the
    fused 182 m). The fused mean stays, its covariance inflated until the separation is inside 3
    sigma; the span is flagged and named. With aiding in the span the pass with the smaller
    covariance is taken as before, its covariance inflated by the same factor."""
    from fgnav.ppk.fusion import separation_threshold

    t = np.arange(95.0, 166.0)
    n = len(t)
    R = np.tile(np.eye(3), (n, 1, 1))
    pf = np.zeros((n, 3))
    pb = np.zeros((n, 3))
    inside = (t >= 110.0) & (t <= 150.0)
    pb[inside, 0] = 2.0
    fw = _pass(t, R, pf, 0.3, backward=False)
    bw = _pass(t, R, pb, 0.3, backward=True)
    with caplog.at_level("WARNING", logger="fgnav.ppk.fusion"):
        traj = fuse_passes(fw, bw)
    np.testing.assert_array_equal(traj.extra["sep_flag"], inside.astype(float))
    np.testing.assert_array_equal(traj.extra["fused_from"], 0.0)
    np.testing.assert_array_equal(traj.extra["aided"][inside], 0.0)
    np.testing.assert_allclose(traj.enu_p[inside, 0], 1.0)  # the fused mean, not a pass
    k = (2.0**2 / (2 * 0.3**2)) / separation_threshold(3.0)  # the position NIS over its threshold
    assert traj.sigma_p is not None
    np.testing.assert_allclose(traj.sigma_p[inside, 0], math.sqrt(0.3**2 / 2 * k), rtol=1e-6)
    np.testing.assert_allclose(traj.sigma_p[~inside, 0], 0.3 / math.sqrt(2.0), rtol=1e-6)
    assert "110.0-150.0 s (41 keyframes)" in caplog.text and "kept the fused estimate" in caplog.text
    # with a station aiding through the span, the pass with the smaller covariance is taken as before
    everywhere = np.arange(90.0, 170.0, 0.5)
    fw_a, bw_a = (dataclasses.replace(x, aiding_t_s=everywhere) for x in (fw, bw))
    with caplog.at_level("WARNING", logger="fgnav.ppk.fusion"):
        traj = fuse_passes(fw_a, bw_a)
    np.testing.assert_array_equal(traj.extra["fused_from"][inside], 1.0)
    np.testing.assert_allclose(traj.enu_p[inside, 0], 0.0)
    # ... but the separation shows that one of the passes understates its error and nothing shows
    # which: the pass taken gets its covariance times the same factor (the Husky bag: 0.26 m sigmas
    # where the passes' causal estimates were 1 m apart)
    assert traj.sigma_p is not None
    np.testing.assert_allclose(traj.sigma_p[inside, 0], 0.3 * math.sqrt(k), rtol=1e-6)
    np.testing.assert_allclose(traj.sigma_p[~inside, 0], 0.3 / math.sqrt(2.0), rtol=1e-6)
    assert f"covariance x{k:.2f} at most (neither pass shown wrong)" in caplog.text
