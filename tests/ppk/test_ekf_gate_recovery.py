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
