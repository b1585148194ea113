# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""IMU gaps, duplicated samples and laser false returns against simulated truth (issue 16).

Before the bridge in :mod:`fgnav.ppk.imu` a 1 s gap left none of its epochs inside 2 sigma on E
and U, and a 10 s gap of a GNSS-only flight ended in gtsam's IndeterminantLinearSystem.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fgnav import ppk
from fgnav.ppk.imu import prepare_imu
from fgnav.sim.faults import SensorFaults
from fgnav.sim.paper import PaperScenario, simulate_paper_flight

BASE = PaperScenario(seed=7, duration_s=150.0)


def _errors(sim, sol, window):  # type: ignore[no-untyped-def]
    tr = sol.trajectory
    p = np.column_stack([np.interp(tr.t_s, sim.truth.t_s, sim.truth.enu_p[:, i]) for i in range(3)])
    w = (tr.t_s >= window[0]) & (tr.t_s <= window[0] + window[1])
    return tr.enu_p - p, tr.sigma_p, w


@pytest.mark.parametrize("gap_s", [1.0, 10.0])
def test_gap_is_bridged_with_honest_sigma(gap_s: float) -> None:
    sim = simulate_paper_flight(dataclasses.replace(BASE, faults=SensorFaults(imu_gaps=((80.0, gap_s),))))
    imu = prepare_imu(sim.flight, sim.rig)
    inside = (imu.t_s > 79.995) & (imu.t_s < 80.0 + gap_s + 0.005)
    # bridged at the nominal rate, and every bridged sample marked as part of the gap
    assert np.diff(imu.t_s).max() < 0.0101 and imu.gaps[inside].all() and imu.gaps.sum() == inside.sum()
    sol = ppk.solve(sim.flight, sim.rig, method="batch")
    # the QC column flags the epochs whose interval overlaps the gap, and only those
    tr = sol.trajectory
    flag = np.asarray(tr.extra["imu_gap"]) > 0
    prev = np.concatenate([[-np.inf], tr.t_s[:-1]])
    overlaps = (tr.t_s >= 80.0 - 0.011) & (prev <= 80.0 + gap_s + 0.011)
    assert flag.any() and np.array_equal(flag, overlaps), (tr.t_s[flag], tr.t_s[overlaps])
    assert "imu_gap" in tr.meta["notes"]
    err, sig, w = _errors(sim, sol, (80.0, gap_s + 2.0))
    share = (np.abs(err[w]) <= 2 * sig[w]).mean(axis=0)
    assert np.all(share >= 0.9), share
    assert np.abs(err[w]).max() < 0.5
    # the covariance grows with the gap, and no more than the data justify
    ratio = sig[w].mean(axis=0) / sig[~w].mean(axis=0)
    assert np.all(ratio > (1.3 if gap_s > 5 else 0.9)) and np.all(ratio < 3.0), ratio


def test_clean_flight_has_no_imu_gap_column() -> None:
    sim = simulate_paper_flight(dataclasses.replace(BASE, duration_s=120.0, laser=False, radar=False))
    assert "imu_gap" not in ppk.solve(sim.flight, sim.rig, method="batch").trajectory.extra


@pytest.mark.parametrize("method", ["batch", "combined"])
def test_gnss_only_flight_with_a_10_s_gap_completes(method: str) -> None:
    sc = dataclasses.replace(BASE, laser=False, radar=False, faults=SensorFaults(imu_gaps=((80.0, 10.0),)))
    sim = simulate_paper_flight(sc)
    sol = ppk.solve(sim.flight, sim.rig, method=method)
    err, sig, w = _errors(sim, sol, (80.0, 12.0))
    assert np.all((np.abs(err[w]) <= 2 * sig[w]).mean(axis=0) >= 0.9)
    assert np.abs(err[w]).max() < 3.0


def test_duplicated_samples_are_dropped_and_change_nothing() -> None:
    clean = simulate_paper_flight(dataclasses.replace(BASE, laser=False, radar=False))
    dup = simulate_paper_flight(
        dataclasses.replace(BASE, laser=False, radar=False, faults=SensorFaults(imu_duplicates=0.01))
    )
    assert any("exact duplicate" in w for w in dup.flight.meta["warnings"])
    a = ppk.solve(clean.flight, clean.rig, method="batch").trajectory
    b = ppk.solve(dup.flight, dup.rig, method="batch").trajectory
    np.testing.assert_allclose(a.enu_p, b.enu_p, atol=1e-9)


def test_laser_false_returns_are_rejected_by_the_second_stage() -> None:
    # the rejection statistics of benchmarks/robustness.py, on one scenario the solver passes
    sim = simulate_paper_flight(dataclasses.replace(BASE, faults=SensorFaults(laser_false_returns=0.05)))
    sol = ppk.solve(sim.flight, sim.rig, method="batch")
    lab = sim.info["faulty"]["laser"]
    sid, src = sol.diagnostics["station_rejected_rows"]
    rejected = np.zeros(len(lab), bool)
    rejected[src[sid == "laser1"]] = True
    assert lab.sum() > 20 and rejected[lab].mean() >= 0.95 and rejected[~lab].mean() <= 0.01
    clean = simulate_paper_flight(BASE)
    err_f, _, _ = _errors(sim, sol, (0.0, 150.0))
    err_c, _, _ = _errors(clean, ppk.solve(clean.flight, clean.rig, method="batch"), (0.0, 150.0))
    assert np.abs(err_f).max() <= 1.2 * np.abs(err_c).max() + 0.05


@pytest.mark.parametrize("given", ["accel", "gyro", "both"])
def test_gaps_flag_from_either_gap_sigma_alone(given: str) -> None:
    # ImuSamples is public: a gap sigma given for one triad only flags its samples (it raised
    # AttributeError when only the accelerometer's was given, and ignored a gyro-only one)
    from fgnav.ppk.imu import ImuSamples

    n = 6
    sig = np.zeros((n, 3))
    sig[2, 1] = 0.5
    sig[4, 0] = 1e-3
    kw = {"accel": {"gap_accel_sigma": sig}, "gyro": {"gap_gyro_sigma": sig}}
    extra = kw.get(given, {"gap_accel_sigma": sig, "gap_gyro_sigma": np.zeros((n, 3))})
    imu = ImuSamples(t_s=np.arange(n) * 0.01, accel_body=np.zeros((n, 3)), gyro_body=np.zeros((n, 3)), **extra)
    np.testing.assert_array_equal(imu.gaps, [False, False, True, False, True, False])
    assert not ImuSamples(t_s=np.arange(n) * 0.01, accel_body=sig, gyro_body=sig).gaps.any()


def test_saturated_accelerometer_is_bridged_with_honest_sigma(caplog: pytest.LogCaptureFixture) -> None:
    """A 1 s shock clipped at 4 g: before, the clipped (non-zero-mean) vibration was integrated as
    it was and the window's errors were 2-5 sigma (RMS over 8 seeds, benchmarks/robustness.py)."""
    from fgnav.ppk.imu import clipped_spans

    clean = simulate_paper_flight(BASE)
    assert not clipped_spans(clean.flight.imu[["ax", "ay", "az"]].to_numpy(), clean.flight.imu["t"].to_numpy()).any()
    sim = simulate_paper_flight(dataclasses.replace(BASE, faults=SensorFaults(imu_saturation=((80.0, 1.0),))))
    raw = sim.flight.imu[["ax", "ay", "az"]].to_numpy()
    t = sim.flight.imu["t"].to_numpy()
    span = clipped_spans(raw, t)
    faulty = np.isin(t, np.asarray(sim.info["faulty"]["imu_t"], float))
    assert faulty.any() and span[faulty].all()  # every clipped sample is inside a removed span
    assert (t[span] >= 80.0).all() and (t[span] < 81.0).all()
    with caplog.at_level("WARNING"):
        imu = prepare_imu(sim.flight, sim.rig)
    assert "accelerometer saturated" in caplog.text
    assert imu.gaps[(imu.t_s > t[span][0]) & (imu.t_s < t[span][-1])].all()
    sol = ppk.solve(sim.flight, sim.rig, method="batch")
    flagged = sol.trajectory.t_s[np.asarray(sol.trajectory.extra["imu_gap"]) > 0]
    assert len(flagged) and flagged.min() >= t[span][0] - 0.01 and flagged.max() <= t[span][-1] + 1.01, flagged
    err, sig, w = _errors(sim, sol, (80.0, 6.0))
    # one realization of errors correlated over the window: its error/sigma RMS is about |N(0, 1)|
    # per axis (left in, the clipped shock gave 4.2 / 1.1 / 5.0 and 1.28 m here)
    z = np.sqrt(np.mean((err[w] / sig[w]) ** 2, axis=0))
    assert (z < 2.5).all(), z
    assert np.hypot(err[w, 0], err[w, 1]).max() < 0.6


def test_attitude_sigma_over_a_10_s_gap_in_a_manoeuvre_is_honest() -> None:
    """A 10 s gap over the paper flight's manoeuvre at 150 s: the bridge misses up to 6 deg of roll.

    With the gap's rate uncertainty taken from 2 s of straight flight next to it, the batch said
    roll 1-sigma 1.1 deg against a 6 deg error (RMS error/sigma 3.9 over 4 seeds), and the passes
    of the default method disagreed beyond their sigmas, so it took one pass with its wider
    covariance (position error/sigma 0.5-0.7 against the batch's 0.7-1.0). The bridge's error
    measured on the record around the gap (``fgnav.ppk.imu._bridge_errors``) gives both methods
    an attitude sigma that covers the error, and the same fused covariance.
    """
    from scipy.spatial.transform import Rotation, Slerp

    from fgnav.frames import log_so3

    sim = simulate_paper_flight(
        PaperScenario(seed=2024, duration_s=200.0, faults=SensorFaults(imu_gaps=((150.0, 10.0),)))
    )
    truth = Slerp(sim.truth.t_s, Rotation.from_matrix(sim.truth.enu_R_body))
    sig_p = {}
    for method in ("batch", "combined"):
        tr = ppk.solve(sim.flight, sim.rig, method=method).trajectory
        w = (tr.t_s >= 150.0) & (tr.t_s <= 160.0)
        e = log_so3(np.swapaxes(truth(tr.t_s[w]).as_matrix(), 1, 2) @ tr.enu_R_body[w])
        z = np.abs(e) / tr.sigma_att[w]
        assert np.degrees(np.abs(e[:, 0])).max() > 1.5  # the gap does hide a roll the bridge misses
        assert z.max() < 3.0 and np.all(np.sqrt(np.mean(z**2, axis=0)) < 1.5), (method, z.max(axis=0))
        sig_p[method] = tr.sigma_p[w]
        if method == "combined":
            assert not (np.asarray(tr.extra["sep_flag"])[w] > 0).any()
    ratio = np.median(sig_p["combined"] / sig_p["batch"], axis=0)
    assert np.all(np.abs(ratio - 1.0) < 0.15), ratio


@pytest.fixture(scope="module")
def gap_in_manoeuvre():  # type: ignore[no-untyped-def]
    return simulate_paper_flight(
        PaperScenario(seed=2024, duration_s=200.0, faults=SensorFaults(imu_gaps=((150.0, 10.0),)))
    )


def test_noise_estimation_is_not_disabled_by_an_imu_gap(gap_in_manoeuvre) -> None:  # type: ignore[no-untyped-def]
    """The gap's covariance was counted in each of the four IMU noise components: every group came
    out "not estimable" (redundancies of 400-2000) and kept 1."""
    from fgnav.ppk.measurements import as_streams
    from fgnav.ppk.problem.noise import estimate_noise_scale
    from fgnav.ppk.problem.options import ProblemOptions

    ns = estimate_noise_scale(as_streams(gap_in_manoeuvre.flight), gap_in_manoeuvre.rig, ProblemOptions())
    for g in ("gnss_pos", "laser1_range", "laser1_angles", "radar1_range", "accel"):
        assert not any(n.startswith(f"noise scale: {g} not estimable") for n in ns.notes), ns.notes
        assert ns.factors[g] != 1.0 and 0.8 < ns.factors[g] < 1.25, (g, ns.factors[g])


def test_backward_alignment_does_not_reach_across_an_imu_gap(gap_in_manoeuvre) -> None:  # type: ignore[no-untyped-def]
    """The end's velocity-matching window spanned the gap (110-168 s): heading 24 deg off, 1-sigma
    2.2 deg; then the passes disagreed over the last 27 s and the fused output took one of them."""
    from scipy.spatial.transform import Rotation

    from fgnav.frames import matrix2rpy, wrap_angle
    from fgnav.ppk.problem import build_problem
    from fgnav.ppk.problem.options import ProblemOptions

    sim = gap_in_manoeuvre
    al = build_problem(sim.flight, sim.rig, ProblemOptions(), backward=True).align
    R_true = Rotation.from_matrix(sim.truth.enu_R_body[np.searchsorted(sim.truth.t_s, al.t_s)]).as_matrix()
    yaw_err = float(wrap_angle(matrix2rpy(al.enu_R_body)[2] - matrix2rpy(R_true)[2]))
    assert al.t_s >= 159.9 or "carried" in al.heading_from, (al.t_s, al.heading_from)
    assert abs(yaw_err) < 3.0 * float(al.sigma_rpy[2]), (np.degrees(yaw_err), np.degrees(al.sigma_rpy[2]))
    tr = ppk.solve(sim.flight, sim.rig, method="combined").trajectory
    after = tr.t_s > 162.0
    assert not (np.asarray(tr.extra["sep_flag"])[after] > 0).any(), tr.meta["separation_spans"]
