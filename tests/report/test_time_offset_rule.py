"""A sensor whose clock disagrees is found from the post-fit residuals (the ``time_offset`` QC rule).

Without the rule a radar 80 ms late against the laser left the verdict ``ok`` while the flight's
errors were 3-5 sigma along the track (``benchmarks/robustness_seeds.md``, clock offsets the rig
does not give).
"""

from __future__ import annotations

import pytest

from fgnav import ppk
from fgnav.ppk.batch import BatchOptions
from fgnav.ppk.residuals import aiding_residuals, time_offset_tests
from fgnav.report.analysis import analyze
from fgnav.sim.paper import PaperScenario, simulate_paper_flight


@pytest.mark.parametrize("late_s", [0.0, 0.08])
def test_a_late_radar_is_named(late_s: float) -> None:
    # the simulator's convention: stamp = true time - offset, so a negative offset is a late stamp
    offsets = (("laser1", -0.02), ("radar1", -0.02 - late_s))
    sim = simulate_paper_flight(PaperScenario(seed=2024, duration_s=300.0, clock_offsets_s=offsets))
    # the rule judges the solution with the rig's clocks (the default solve would correct them)
    sol = ppk.solve(sim.flight, sim.rig, method="batch", options=BatchOptions(auto_time_offset=False))
    tests = {x.sensor: x for x in time_offset_tests(aiding_residuals(sol.trajectory, sim.flight, sim.rig))}
    radar = tests["radar1"]
    # relative to the laser, which the trajectory follows: the radar's stamps want -late_s
    assert abs(radar.offset_s + late_s) < max(3 * radar.sigma_s, 0.01), radar
    assert radar.sigma_s < 0.02 and radar.n > 300
    assert abs(tests["laser1"].offset_s) < 0.005
    reasons = {r.rule: r for r in analyze(sol.trajectory, flight=sim.flight, rig=sim.rig).verdict.reasons}
    if late_s:
        assert "time_offset" in reasons and "radar1" in reasons["time_offset"].message
    else:
        assert "time_offset" not in reasons
