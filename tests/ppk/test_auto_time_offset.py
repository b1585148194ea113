"""A sensor clock the rig does not correct is found by the default solve and estimated (fgnav.ppk.clock).

Before, the paper flight with GNSS 50 ms, laser 20 ms and radar 100 ms late (the robustness
campaign's ``clock offsets, rig unaware``) came out with error/sigma RMS 5.1/3.1 on E/N from the
default batch solve: a wrong answer with small sigmas.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fgnav import ppk
from fgnav.ppk.batch import BatchOptions
from fgnav.ppk.window_problem import WindowOptions
from fgnav.sim.paper import PaperScenario, simulate_paper_flight

# the simulator's convention: stamp = true time - offset, so a negative offset is a late stamp
LATE = (("gnss", -0.05), ("laser1", -0.02), ("radar1", -0.1))


def _z_rms(sol: ppk.Solution, truth) -> np.ndarray:  # type: ignore[no-untyped-def]
    tr = sol.trajectory
    p = np.column_stack([np.interp(tr.t_s, truth.t_s, truth.enu_p[:, i]) for i in range(3)])
    w = tr.t_s > 60.0
    return np.asarray(np.sqrt(np.mean(((tr.enu_p[w] - p[w]) / tr.sigma_p[w]) ** 2, axis=0)))


@pytest.fixture(scope="module")
def late():  # type: ignore[no-untyped-def]
    return simulate_paper_flight(PaperScenario(seed=2024, duration_s=300.0, clock_offsets_s=LATE))


def test_the_default_batch_finds_late_clocks_and_its_sigmas_hold(late) -> None:  # type: ignore[no-untyped-def]
    sol = ppk.solve(late.flight, late.rig, method="batch")
    rows = {r["sensor"]: r for r in sol.diagnostics["time_offsets"]}
    assert set(rows) == {"gnss", "laser1", "radar1"}
    for sensor, true in LATE:
        r = rows[sensor]
        assert r["applied"] and r["rig_offset_s"] == 0.0
        assert 0.0 < r["sigma_s"] < 0.03 and abs(r["offset_s"] - true) < 3 * r["sigma_s"], r
    assert rows["radar1"]["fired"]  # the radar, 80 ms against the laser the trajectory follows
    # relative to each other the sensors are determined to a few ms
    assert abs((rows["radar1"]["offset_s"] - rows["laser1"]["offset_s"]) - (-0.08)) < 0.01
    assert not any(x["significant"] for x in sol.diagnostics["time_offset_tests_after"])
    z = _z_rms(sol, late.truth)
    assert (z < 1.5).all(), z
    meta = sol.trajectory.meta
    assert "radar1" in meta["clock_offsets"] and "clock offsets:" in meta["notes"]
    assert "radar1 time offset -0.1" in meta["calibration"]  # totals, not the corrections to the rig
    # switched off: the rig's clocks, the old wrong answer with small sigmas
    off = ppk.solve(late.flight, late.rig, method="batch", options=BatchOptions(auto_time_offset=False))
    assert "time_offsets" not in off.diagnostics
    assert _z_rms(off, late.truth)[:2].max() > 2.5


def test_the_default_combined_windows_find_them_too(late) -> None:  # type: ignore[no-untyped-def]
    sol = ppk.solve(late.flight, late.rig, method="combined", options=WindowOptions(parallel=False))
    rows = {r["sensor"]: r for r in sol.diagnostics["time_offsets"]}
    for sensor, true in LATE:
        assert rows[sensor]["applied"] and abs(rows[sensor]["offset_s"] - true) < 3 * rows[sensor]["sigma_s"]
    z = _z_rms(sol, late.truth)
    assert (z < 1.5).all(), z


def test_a_clean_flight_gives_the_same_solution_as_without_the_check() -> None:
    sim = simulate_paper_flight(PaperScenario(seed=2, duration_s=200.0))
    on = ppk.solve(sim.flight, sim.rig, method="batch")
    off = ppk.solve(sim.flight, sim.rig, method="batch", options=BatchOptions(auto_time_offset=False))
    assert "time_offsets" not in on.diagnostics and "clock_offsets" not in on.trajectory.meta
    a, b = on.trajectory, off.trajectory
    assert np.array_equal(a.enu_p, b.enu_p) and np.array_equal(a.sigma_p, b.sigma_p)
    assert a.meta == b.meta
    assert set(on.timings_s) == set(off.timings_s)  # no re-solve


def test_the_options_switch_the_check() -> None:
    from fgnav.ppk.clock import enabled

    assert enabled(None) and enabled(BatchOptions()) and enabled(WindowOptions())
    assert not enabled(BatchOptions(time_offsets=True)) and not enabled(BatchOptions(auto_time_offset=False))
    w = WindowOptions()
    assert not enabled(dataclasses.replace(w, problem=dataclasses.replace(w.problem, auto_time_offset=False)))


@pytest.mark.slow
def test_residuals_the_offsets_do_not_explain_keep_the_first_solution() -> None:
    # the paper flight with a rig carrying calibration leftovers (seed 3): the radar's post-fit
    # residuals fit stamps shifted by -12 +- 2 ms, and still do on the estimating solve with the time
    # offsets applied; the re-solve with them had lost accuracy (0.086/0.093 -> 0.091/0.100 m E/N), so the
    # first solution is kept, with the warning
    from fgnav.ppk.evaluate import error_statistics

    sim = simulate_paper_flight(PaperScenario(seed=3))
    sol = ppk.solve(sim.flight, sim.leftover_rig(3), method="batch")
    assert sol.diagnostics.get("time_offsets_rejected") is True
    assert "time_offsets" not in sol.diagnostics
    assert any(t["sensor"] == "radar1" and t["significant"] for t in sol.diagnostics["time_offset_tests_after"])
    assert "not a clock offset the flight shows" in sol.trajectory.meta["notes"]
    off = ppk.solve(sim.flight, sim.leftover_rig(3), method="batch", options=BatchOptions(auto_time_offset=False))
    np.testing.assert_array_equal(sol.trajectory.enu_p, off.trajectory.enu_p)
    e = error_statistics(sol.trajectory, sim.truth).loc["mean", ["E", "N"]].to_numpy()
    assert (e < 0.095).all() and (e > 0.06).all(), e  # the re-solve: 0.091/0.100
