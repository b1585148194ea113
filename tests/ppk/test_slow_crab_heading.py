"""The slowest, most crabbed in-air start of the issue-15 campaign: 1 m/s, nose 120 deg off the course.

The batch optimizer needs 73 iterations here (the heading starts unobservable and is found by the
graph); with a limit of 30 (and one more run of 30) it stopped 8.6 deg off with a 1 deg sigma.
"""

from __future__ import annotations

import numpy as np

from fgnav.frames import wrap_angle
from fgnav.ppk import solve
from fgnav.sim.multirotor import in_air_flight


def test_batch_finds_the_heading_of_a_slow_crabbed_flight() -> None:
    sim = in_air_flight(0, speed=1.0, crab_deg=120.0, duration_s=40.0)
    sol = solve(sim.flight, sim.rig, method="batch")
    assert sol.diagnostics["converged"], sol.diagnostics.get("lm_status")
    tr = sol.trajectory
    i = np.clip(np.searchsorted(sim.truth.t_s, tr.t_s), 0, len(sim.truth.t_s) - 1)
    R = sim.truth.enu_R_body[i]
    err = np.degrees(np.abs(wrap_angle(tr.rpy[:, 2] - np.arctan2(R[:, 1, 0], R[:, 0, 0]))))
    assert err[tr.t_s >= 20.0].max() < 2.0, err[tr.t_s >= 20.0].max()
