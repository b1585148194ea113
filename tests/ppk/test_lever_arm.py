"""GNSS lever arm as an unknown of the batch factor graph."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fgnav.ppk.lever_arm import estimate_lever_arm
from fgnav.sim.paper import PaperScenario, simulate_paper_flight

TRUE = np.array([0.5, -0.5, 0.5])


def _rtk_mems(seed: int, **kw: object) -> PaperScenario:
    """RTK-grade GNSS and an ADIS16465-class IMU: the set-up of a lever-arm calibration flight."""
    base = dict(
        seed=seed,
        duration_s=200.0,
        gnss_lever_arm=tuple(TRUE),
        gnss_sigma_pos=(0.02, 0.02, 0.03),
        correlated_fraction=0.0,
        gnss_sigma_vel=0.02,
        laser=False,
        radar=False,
        accel_vrw_m_s_rth=0.1,
        gyro_arw_deg_rth=0.15,
        gyro_bias_deg_h=2.0,
        accel_bias_ug=100.0,
    )
    base.update(kw)
    return PaperScenario(**base)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", [1, 2])
def test_lever_arm_recovered_within_5cm(seed: int) -> None:
    sim = simulate_paper_flight(_rtk_mems(seed))
    rig0 = dataclasses.replace(sim.rig, gnss=dataclasses.replace(sim.rig.gnss, lever_arm=(0.0, 0.0, 0.0)))
    est = estimate_lever_arm(sim.flight, rig0)
    assert np.all(np.abs(est.lever_arm - TRUE) < 0.05), est.lever_arm
    assert np.all(np.abs(est.lever_arm - TRUE) < 3.5 * est.sigma)  # honest sigma
    assert est.observable.all() and not est.warnings


def test_unobservable_lever_arm_is_flagged() -> None:
    # the paper's 3 m GNSS and very noisy accelerometers cannot resolve a lever arm
    sim = simulate_paper_flight(PaperScenario(seed=3, duration_s=150.0, laser=False, radar=False))
    est = estimate_lever_arm(sim.flight, sim.rig)
    assert not est.observable.all() and est.warnings
    assert np.all(est.sigma > 0.05)


def test_a_gnss_timing_error_is_named_not_taken_for_a_lever_arm() -> None:
    """GNSS stamps 60 ms early: the lever arm alone absorbs it forward; the joint re-solve names it."""
    sim = simulate_paper_flight(_rtk_mems(3, clock_offsets_s=(("gnss", 0.06),)))
    est = estimate_lever_arm(sim.flight, sim.rig)
    assert est.lever_arm[0] - TRUE[0] > 0.3  # the lever arm alone is off by about v tau
    text = " ".join(est.timing_warnings)
    assert "with a GNSS time offset of +6" in text and "fgnav calib time" in text, est.warnings


def test_sparse_lu_fallback_gives_the_lever_arm_covariance_of_gtsams_marginals() -> None:
    """Where gtsam's Cholesky gives up, the batch takes its sigmas from a sparse LU: the lever arm's too.

    (It raised ``KeyError: 'lever_arm_cov'`` in ``estimate_lever_arm`` on the ansfl path_11 segment.)
    Checked on a well-conditioned flight where both exist.
    """
    import gtsam

    from fgnav.ppk.batch import BatchOptions, lu_node_sigmas
    from fgnav.ppk.keys import X
    from fgnav.ppk.lm import LmParams, linearize, optimize
    from fgnav.ppk.problem import build_problem

    sim = simulate_paper_flight(_rtk_mems(4, duration_s=120.0))
    pb = build_problem(sim.flight, sim.rig, BatchOptions(estimate_lever_arm=True, noise_estimation=False))
    assert pb.l_key is not None
    K = pb.n_nodes
    graph, blocks = pb.factors(0, K - 1, 0, K - 2, [], pb.rows.new_state())
    vals = optimize(graph, pb.full_values(), LmParams(), None, blocks).values
    gfg = linearize(graph, blocks, vals)
    want = gtsam.Marginals(gfg, vals).marginalCovariance(pb.l_key)
    R = np.array([vals.atPose3(X(i)).rotation().matrix() for i in range(K)])
    *_, covs = lu_node_sigmas(gfg, vals, K, R, extra_keys=[pb.l_key])
    np.testing.assert_allclose(covs[pb.l_key], want, rtol=1e-6, atol=1e-12)
