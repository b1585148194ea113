# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from fgnav import ppk
from fgnav.io.flight import Flight
from fgnav.io.trajectory import Trajectory
from fgnav.ppk.batch import BatchOptions, solve_batch
from fgnav.ppk.imu import prepare_imu
from fgnav.ppk.measurements import collect
from fgnav.ppk.problem import assign_nodes, node_times
from fgnav.ppk.window import WindowOptions, solve_window
from fgnav.rig import AxisIntrinsics, InitialAttitude, Rig
from fgnav.sim.paper import PaperScenario, SimulatedFlight, simulate_paper_flight

OUTAGE = (85.0, 30.0)  # inside the first turn (82-112 s)
OCCLUSION = (90.0, 15.0)


@pytest.fixture(scope="module")
def gnss_only() -> SimulatedFlight:
    return simulate_paper_flight(PaperScenario(duration_s=130.0, laser=False, radar=False, seed=5))


@pytest.fixture(scope="module")
def outage_flight() -> SimulatedFlight:
    return simulate_paper_flight(
        PaperScenario(duration_s=150.0, seed=9, gnss_outages=(OUTAGE,), track_occlusions=(OCCLUSION,))
    )


def _errors(traj: Trajectory, sim: SimulatedFlight) -> np.ndarray:
    tt = sim.truth
    ref = np.column_stack([np.interp(traj.t_s, tt.t_s, tt.enu_p[:, i]) for i in range(3)])
    return traj.enu_p - ref


def _in_outage(t: np.ndarray) -> np.ndarray:
    return (t >= OUTAGE[0]) & (t < OUTAGE[0] + OUTAGE[1])


def test_window_without_marginalization_is_the_batch_smoother(gnss_only: SimulatedFlight) -> None:
    # one problem for both: the same GNSS rows with the Gauss-Markov error states; solve_window itself
    # does not estimate noise scale factors (ppk.solve does, for every method)
    batch = solve_batch(gnss_only.flight, gnss_only.rig, BatchOptions(noise_estimation=False)).trajectory
    k = len(batch.t_s)
    win = solve_window(
        gnss_only.flight, gnss_only.rig, "forward", WindowOptions(window_nodes=k + 1, step_nodes=k)
    ).trajectory
    np.testing.assert_allclose(win.t_s, batch.t_s)
    np.testing.assert_allclose(win.enu_p, batch.enu_p, atol=1e-4)
    assert batch.sigma_p is not None and win.sigma_p is not None
    np.testing.assert_allclose(win.sigma_p, batch.sigma_p, rtol=1e-3)


def test_fixed_lag_window_stays_within_the_smoother_uncertainty(gnss_only: SimulatedFlight) -> None:
    batch = solve_batch(gnss_only.flight, gnss_only.rig, BatchOptions(noise_estimation=False)).trajectory
    opts = WindowOptions(window_nodes=20, step_nodes=10)
    fwd = solve_window(gnss_only.flight, gnss_only.rig, "forward", opts)
    assert fwd.diagnostics["steps"] > 2  # the window really slid and marginalized
    win = fwd.trajectory
    assert batch.sigma_p is not None and win.sigma_p is not None
    # a fixed-lag estimate differs from the full smoother by less than its own uncertainty
    inside = np.abs(win.enu_p - batch.enu_p) < 2 * win.sigma_p
    assert inside.mean() > 0.95
    # the filtered (newest-state) estimate is kept beside it, and the fixed lag refines it
    filt_p = np.column_stack([win.extra[f"filt_{c}"] for c in "enu"])
    assert np.isfinite(filt_p).all()
    ref = np.column_stack([np.interp(win.t_s, gnss_only.truth.t_s, gnss_only.truth.enu_p[:, i]) for i in range(3)])
    assert np.abs(win.enu_p - ref).mean() < np.abs(filt_p - ref).mean()


def test_backward_pass_against_truth_and_forward(gnss_only: SimulatedFlight) -> None:
    opts = WindowOptions(window_nodes=20, step_nodes=10)
    bwd = solve_window(gnss_only.flight, gnss_only.rig, "backward", opts)
    fwd = solve_window(gnss_only.flight, gnss_only.rig, "forward", opts)
    assert bwd.diagnostics["direction"] == "backward"
    e_b, e_f = _errors(bwd.trajectory, gnss_only), _errors(fwd.trajectory, gnss_only)
    sig = bwd.trajectory.sigma_p
    assert sig is not None
    assert (np.abs(e_b) < 3 * sig).mean() > 0.95
    # the backward pass is initialised at the end: it is as good there as forward at the start
    n = 10
    assert np.abs(e_b[-n:]).mean() < 3 * np.abs(e_f[:n]).mean() + 3 * sig[-n:].mean()
    assert np.abs(e_b).mean() < 2 * np.abs(e_f).mean()


def _reversed(sim: SimulatedFlight) -> tuple[Flight, Rig, Flight, Rig, float]:
    """The flight in calibrated form, and the same flight played backwards in time.

    Reversed, the vehicle flies tail first, so the reversed body frame is turned 180 deg about z
    (gyro and accelerometer x, y negated, as the lever arm) and it flies forwards again. Gyros
    change sign under time reversal; Earth rate does not, so both rigs ignore it (it is not in
    the data of an Earth-rate-free world either: the comparison is between the two runs).
    """
    rig = dataclasses.replace(
        sim.rig,
        imu=dataclasses.replace(sim.rig.imu, accel=AxisIntrinsics(), gyro=AxisIntrinsics(), earth_rotation=False),
    )
    imu = prepare_imu(sim.flight, sim.rig, rotation_compensation=False)
    t = imu.t_s
    T = float(t[-1] + t[0])
    cols = ["ax", "ay", "az", "wx", "wy", "wz"]
    orig = Flight(
        imu=pd.DataFrame(np.column_stack([t, imu.accel_body, imu.gyro_body]), columns=["t", *cols]),
        gnss=sim.flight.gnss,
        laser=None,
        radar=None,
        meta={},
    )
    flip = np.array([-1.0, -1.0, 1.0])
    # sample k covers (t[k-1], t[k]]; reversed it covers (T - t[k], T - t[k-1]]
    data = np.column_stack([T - t[:-1][::-1], imu.accel_body[1:][::-1] * flip, -imu.gyro_body[1:][::-1] * flip])
    g = sim.flight.gnss.iloc[::-1].reset_index(drop=True).copy()
    g["t"] = T - g["t"]
    g[["ve", "vn", "vu"]] = -g[["ve", "vn", "vu"]]
    rev = Flight(imu=pd.DataFrame(data, columns=["t", *cols]), gnss=g, laser=None, radar=None, meta={})
    rig_rev = dataclasses.replace(
        rig, gnss=dataclasses.replace(rig.gnss, lever_arm=tuple(np.array(rig.gnss.lever_arm) * flip))
    )
    return orig, rig, rev, rig_rev, T


def test_backward_pass_is_the_forward_pass_of_the_time_reversed_flight(gnss_only: SimulatedFlight) -> None:
    orig, rig, rev, rig_rev, T = _reversed(gnss_only)
    opts = WindowOptions(window_nodes=20, step_nodes=10)
    bwd = solve_window(orig, rig, "backward", opts).trajectory
    fwd_rev = solve_window(rev, rig_rev, "forward", opts).trajectory
    p_rev = np.column_stack([np.interp(T - bwd.t_s, fwd_rev.t_s, fwd_rev.enu_p[:, i]) for i in range(3)])
    assert bwd.sigma_p is not None
    d = np.abs(bwd.enu_p - p_rev)
    # same data, same factors: only the linearization/marginalization order differs
    assert (d < bwd.sigma_p).mean() > 0.98
    assert d.mean() < 0.1 * bwd.sigma_p.mean()
    # and both are right
    tt = gnss_only.truth
    ref = np.column_stack([np.interp(bwd.t_s, tt.t_s, tt.enu_p[:, i]) for i in range(3)])
    assert (np.abs(p_rev - ref) < 3 * bwd.sigma_p).mean() > 0.95


def test_node_association_vs_insertion(outage_flight: SimulatedFlight) -> None:
    sim = outage_flight
    imu, meas = prepare_imu(sim.flight, sim.rig), collect(sim.flight, sim.rig)
    # a threshold of a couple of IMU samples inserts nearly every station epoch as a node (a
    # zero threshold would create keyframes 13 ms apart, whose IMU factors make the window's
    # marginal covariances numerically indeterminate)
    snap, insert = BatchOptions(snap_threshold_s=0.1), BatchOptions(snap_threshold_s=0.02)
    t_snap, t_ins = node_times(meas, imu, snap), node_times(meas, imu, insert)
    station_t = np.concatenate([tr.t_s for tr in meas.tracks])
    inside = (station_t >= t_ins[0]) & (station_t <= t_ins[-1])
    # insertion: station epochs become nodes; association: fewer nodes, epochs attached with
    # the IMU-propagated pose (nonzero delta) within the threshold
    assert np.isin(station_t[inside], t_ins).mean() > 0.7
    assert len(t_snap) < len(t_ins)
    of = assign_nodes(meas, t_snap, snap)
    for tr in meas.tracks:
        n = of[tr.station_id]
        ok = n >= 0
        delta = tr.t_s[ok] - t_snap[n[ok]]
        assert np.abs(delta).max() <= 0.1 + 1e-9
        assert np.count_nonzero(delta) > 0
    # The flight starts with 27 s at rest, where only the alignment's prior holds the heading; with
    # keyframes 24 ms apart the window's information matrix is then numerically indeterminate for a
    # heading 1-sigma above about 0.6 deg (the velocity-matching alignment gives 1.0 deg here; a
    # window-solver limitation, see docs/alignment.md). This test is about node association, so the
    # heading is given as an operator would, from the truth with 0.2 deg.
    rpy0 = sim.truth.rpy[0]
    rig_known_heading = dataclasses.replace(
        sim.rig,
        initial_attitude=InitialAttitude(rpy=tuple(map(float, rpy0)), sigma_rpy=(0.0017, 0.0017, 0.0035)),
    )
    errs = {}
    for name, so in (("snap", snap), ("insert", insert)):
        opts = WindowOptions(
            window_nodes=30,
            step_nodes=15,
            problem=dataclasses.replace(WindowOptions().problem, snap_threshold_s=so.snap_threshold_s),
        )
        traj = solve_window(sim.flight, rig_known_heading, "forward", opts).trajectory
        assert traj.sigma_p is not None
        e = _errors(traj, sim)
        assert (np.abs(e) < 3 * traj.sigma_p).mean() > 0.95
        errs[name] = np.abs(e).mean()
    assert errs["snap"] < 1.5 * errs["insert"]


def test_combined_short_flight_with_outage_against_truth(outage_flight: SimulatedFlight) -> None:
    sim = outage_flight
    sol = ppk.solve(sim.flight, sim.rig, method="combined")
    traj = sol.trajectory
    assert traj.meta["method"] == "combined" and "window_nodes" in traj.meta["options"]
    o = _in_outage(traj.t_s)
    assert traj.extra["gnss_available"][o].max() == 0.0 and traj.extra["gnss_available"][~o].mean() > 0.9
    e_c = np.linalg.norm(_errors(traj, sim), axis=1)[o]
    e_f = np.linalg.norm(_errors(sol.diagnostics["forward_trajectory"], sim), axis=1)[o]
    e_b = np.linalg.norm(_errors(sol.diagnostics["backward_trajectory"], sim), axis=1)[o]
    assert e_c.mean() <= max(e_f.mean(), e_b.mean())
    assert e_c.max() <= max(e_f.max(), e_b.max())
    assert traj.sigma_p is not None
    inside = np.abs(_errors(traj, sim)) < 2 * traj.sigma_p
    assert inside.mean() > 0.9
    for col in ("sep_e", "sep_vn", "sep_att_z", "aiding_used_fwd", "aiding_rejected_bwd", "w_forward"):
        assert col in traj.extra and np.isfinite(traj.extra[col]).all()
    assert (traj.extra["aiding_used_fwd"] > 0).mean() > 0.9


@pytest.mark.slow
def test_combined_paper_flight_targets() -> None:
    """Issue 3 targets on the documented paper flight (600 s, seed 2024)."""
    sim = simulate_paper_flight(PaperScenario())
    traj = solve_window(sim.flight, sim.rig, "combined").trajectory
    e = _errors(traj, sim)
    tt = sim.truth
    ev = traj.enu_v - np.column_stack([np.interp(traj.t_s, tt.t_s, tt.enu_v[:, i]) for i in range(3)])
    assert np.all(np.abs(e).mean(axis=0) <= 0.2)
    assert np.all(np.abs(ev).mean(axis=0) <= 0.06)
    assert traj.sigma_p is not None
    inside = (np.abs(e) < 2 * traj.sigma_p).mean(axis=0)
    assert np.all((inside >= 0.9) & (inside <= 0.99))


def test_passes_run_in_spawned_processes(gnss_only: SimulatedFlight) -> None:
    from fgnav.ppk.window import run_both

    opts = WindowOptions(window_nodes=20, step_nodes=10, start_method="spawn")
    fw, bw = run_both(gnss_only.flight, gnss_only.rig, opts, lagged_covariance=False)
    seq_f, seq_b = run_both(
        gnss_only.flight, gnss_only.rig, dataclasses.replace(opts, parallel=False), lagged_covariance=False
    )
    np.testing.assert_allclose(fw.lagged.states.enu_p, seq_f.lagged.states.enu_p, atol=1e-9)
    np.testing.assert_allclose(bw.causal.states.enu_p, seq_b.causal.states.enu_p, atol=1e-9)
    assert not fw.backward and bw.backward


def test_combined_is_the_smoother_through_an_outage(gnss_only: SimulatedFlight) -> None:
    # the two-filter fusion of the causal estimates against the batch smoother on the same problem
    sim = simulate_paper_flight(
        dataclasses.replace(
            PaperScenario(duration_s=130.0, laser=False, radar=False, seed=5), gnss_outages=((60.0, 20.0),)
        )
    )
    opts = WindowOptions(window_nodes=20, step_nodes=10)
    comb = solve_window(sim.flight, sim.rig, "combined", opts)
    batch = solve_batch(sim.flight, sim.rig).trajectory
    e_c, e_b = np.linalg.norm(_errors(comb.trajectory, sim), axis=1), np.linalg.norm(_errors(batch, sim), axis=1)
    gap = (batch.t_s >= 60.0) & (batch.t_s < 80.0)
    assert e_c[gap].mean() < 1.1 * e_b[gap].mean()
    assert e_c[gap].max() < 1.1 * e_b[gap].max()
    sig = comb.trajectory.sigma_p
    assert sig is not None
    inside = (np.abs(_errors(comb.trajectory, sim)) < 2 * sig).mean()
    assert 0.85 < inside <= 1.0
    # the causal estimates differ from each other in the gap (each extrapolates) but within their sigmas
    assert comb.trajectory.extra["sep_flag"].mean() < 0.05


def test_combined_sigma_is_the_smoothers_with_correlated_gnss_errors(gnss_only: SimulatedFlight) -> None:
    # the paper flight's GNSS error is half Gauss-Markov (30 s): the forward and backward causal
    # estimates share it, so they are independent only given the G state of the keyframe's epoch;
    # fused without it the combined sigma was 0.88 of the smoother's here (mems1800 seed 1: 0.82, 92 % inside 2 sigma
    # against 96 %)
    assert gnss_only.rig.gnss.correlation_time_s > 0 and max(gnss_only.rig.gnss.sigma_pos_correlated) > 0
    comb = solve_window(gnss_only.flight, gnss_only.rig, "combined", WindowOptions(window_nodes=20, step_nodes=10))
    batch = solve_batch(gnss_only.flight, gnss_only.rig, BatchOptions(noise_estimation=False)).trajectory
    assert np.allclose(comb.trajectory.t_s, batch.t_s)
    s_c, s_b = comb.trajectory.sigma_p, batch.sigma_p
    assert s_c is not None and s_b is not None
    inner = (batch.t_s > batch.t_s[0] + 10.0) & (batch.t_s < batch.t_s[-1] - 10.0)
    ratio = np.median(s_c[inner] / s_b[inner], axis=0)
    assert np.all(np.abs(ratio - 1.0) < 0.03), ratio
    # and the estimates are the smoother's to a fraction of their sigma
    d = np.abs(comb.trajectory.enu_p - batch.enu_p)[inner] / s_b[inner]
    assert np.median(d) < 0.1, np.median(d, axis=0)
