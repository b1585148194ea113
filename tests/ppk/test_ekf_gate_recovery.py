"""The EKF's gate reopening: a stream forced back in after rejecting everything pulls the state back.

GNSS jumps 40 m east for good at t = 60 s (a datum change, a wrong base station): every fix is
rejected by the chi-square gate until ``reopen_gate_s`` passes and one is forced in. Before, that
fix went in with the filter's own (small) covariance and moved the state by a fraction of the
jump, so the gate rejected the next ones again and the filter stayed tens of metres off for the
rest of the flight; now the covariance is widened to make the forced innovation plausible, and
the filter is on the new fixes within seconds.
"""

from __future__ import annotations

import numpy as np

from fgnav.frames import enu2geodetic, geodetic2enu
from fgnav.io.flight import Flight
from fgnav.ppk import solve
from fgnav.ppk.ekf import EkfOptions
from fgnav.sim.multirotor import in_air_flight


def test_forced_fix_after_a_permanent_gnss_jump_recovers_the_filter() -> None:
    mf = in_air_flight(5, speed=5.0, crab_deg=0.0, duration_s=120.0)
    g = mf.flight.gnss.copy()
    origin = mf.rig.origin
    assert origin is not None
    enu = geodetic2enu(g["lat"].to_numpy(), g["lon"].to_numpy(), g["h"].to_numpy(), origin)
    late = g["t"].to_numpy() >= 60.0
    enu[late, 0] += 40.0
    llh = enu2geodetic(enu, origin)
    g["lat"], g["lon"], g["h"] = llh[:, 0], llh[:, 1], llh[:, 2]
    fl = Flight(imu=mf.flight.imu, gnss=g, meta=dict(mf.flight.meta))
    sol = solve(fl, mf.rig, method="ekf", options=EkfOptions(noise_estimation=False))
    tr = sol.trajectory
    te = mf.truth
    truth_e = np.interp(tr.t_s, te.t_s, te.enu_p[:, 0]) + np.where(tr.t_s >= 60.0, 40.0, 0.0)
    err = np.abs(tr.enu_p[:, 0] - truth_e)
    after = tr.t_s >= 60.0 + EkfOptions().reopen_gate_s + 5.0
    assert np.median(err[after]) < 1.0, np.median(err[after])
    assert err[after].max() < 5.0, err[after].max()
    # the forced fix is named: the filter and its aiding disagreed for 10 s (here the aiding jumped)
    assert sol.diagnostics["gnss_pos_forced"] >= 1 and sol.diagnostics["lost_aiding"] is True
    assert tr.meta["lost_aiding"].startswith("ekf: the filter lost its aiding: gnss_pos")
    clean = solve(mf.flight, mf.rig, method="ekf", options=EkfOptions(noise_estimation=False))
    assert clean.diagnostics["lost_aiding"] is False and "lost_aiding" not in clean.trajectory.meta


def _jumped(mf, t_from: float, east_m: float) -> Flight:  # type: ignore[no-untyped-def]
    g = mf.flight.gnss.copy()
    origin = mf.rig.origin
    assert origin is not None
    enu = geodetic2enu(g["lat"].to_numpy(), g["lon"].to_numpy(), g["h"].to_numpy(), origin)
    enu[g["t"].to_numpy() >= t_from, 0] += east_m
    llh = enu2geodetic(enu, origin)
    g["lat"], g["lon"], g["h"] = llh[:, 0], llh[:, 1], llh[:, 2]
    return Flight(imu=mf.flight.imu, gnss=g, meta=dict(mf.flight.meta))


def test_a_stream_rejected_to_the_end_of_the_record_is_lost_aiding() -> None:
    # the jump comes 6 s before the end: the gate rejects every fix from there on and the record
    # ends before the 10 s reopening; before, the solve said nothing (lost_aiding False)
    mf = in_air_flight(5, speed=5.0, crab_deg=0.0, duration_s=120.0)
    t_end = float(mf.flight.imu["t"].iloc[-1])
    sol = solve(_jumped(mf, t_end - 6.0, 40.0), mf.rig, method="ekf", options=EkfOptions(noise_estimation=False))
    d = sol.diagnostics
    assert "gnss_pos_forced" not in d
    t_from, t_last, n = d["gnss_pos_rejected_to_end"]
    assert abs(t_from - (t_end - 6.0)) < 0.5 and t_last > t_end - 0.5 and n >= 25, (t_from, t_last, n)
    assert d["lost_aiding"] is True
    line = sol.trajectory.meta["lost_aiding"]
    assert f"gnss_pos rejected every measurement from t={t_from:.2f} s to the end ({n}," in line, line
    # one rejected fix at the very end (1 s before it) is what an honest gate does now and then
    one = solve(_jumped(mf, t_end - 0.1, 40.0), mf.rig, method="ekf", options=EkfOptions(noise_estimation=False))
    assert one.diagnostics["lost_aiding"] is False and "lost_aiding" not in one.trajectory.meta
