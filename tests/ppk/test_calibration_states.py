"""Calibration leftovers and time offsets estimated in flight, against simulated truth (issue 11)."""

from __future__ import annotations

import dataclasses

import pytest

from fgnav.ppk.batch import BatchOptions, solve_batch
from fgnav.ppk.evaluate import error_statistics, sigma_consistency
from fgnav.ppk.fusion import fuse_passes
from fgnav.ppk.refine import apply_time_offsets, estimate_time_offsets, refine_calibration
from fgnav.rig import DEG, Rig
from fgnav.sim.leftovers import with_stated_sigmas
from fgnav.sim.paper import PaperScenario, simulate_paper_flight

LEFT = {"laser1": (0.15, 0.015 * DEG, -0.012 * DEG), "radar1": (-0.45, -0.06 * DEG, 0.07 * DEG)}
"""Station leftovers (range m, azimuth rad, elevation rad) of about 1.5 stated sigmas."""


def _shifted(rig: Rig) -> Rig:
    """The rig a calibration with the leftovers above gives (the truth is the simulator's rig), sigmas stated."""
    rig = with_stated_sigmas(rig)
    out = []
    for st in rig.stations:
        dr, da, de = LEFT[st.id]
        out.append(
            dataclasses.replace(
                st,
                range=dataclasses.replace(st.range, bias=st.range.bias + dr),
                azimuth=dataclasses.replace(st.azimuth, bias=st.azimuth.bias + da),
                elevation=dataclasses.replace(st.elevation, bias=st.elevation.bias + de),
            )
        )
    return dataclasses.replace(rig, stations=tuple(out))


@pytest.fixture(scope="module")
def sim():  # type: ignore[no-untyped-def]
    return simulate_paper_flight(PaperScenario(seed=11, duration_s=300.0))


@pytest.fixture(scope="module")
def leftover_solves(sim):  # type: ignore[no-untyped-def]
    rig = _shifted(sim.rig)
    return {on: solve_batch(sim.flight, rig, BatchOptions(calibration_states=on)) for on in (False, True)}


def test_station_leftovers_are_estimated_within_their_sigmas(leftover_solves) -> None:  # type: ignore[no-untyped-def]
    rows = {(r["sensor"], r["parameter"]): r for r in leftover_solves[True].diagnostics["calibration"]}
    for sid, (dr, da, de) in LEFT.items():
        for name, true, unit in (("range bias", dr, 1.0), ("azimuth bias", da, DEG), ("elevation bias", de, DEG)):
            r = rows[(sid, name)]
            assert abs(r["estimate"] - true / unit) < 3 * r["sigma"], (sid, name, r, true / unit)
            assert r["sigma"] < r["prior_sigma"]
    # the radar range bias is well determined by this flight (posterior well under the prior)
    assert rows[("radar1", "range bias")]["observed"]


def test_states_restore_accuracy_and_consistency(sim, leftover_solves) -> None:  # type: ignore[no-untyped-def]
    exact = solve_batch(sim.flight, sim.rig, BatchOptions())  # the truth, declared exact
    m_exact = error_statistics(exact.trajectory, sim.truth).loc["mean", ["E", "N", "U"]]
    m_off = error_statistics(leftover_solves[False].trajectory, sim.truth).loc["mean", ["E", "N", "U"]]
    m_on = error_statistics(leftover_solves[True].trajectory, sim.truth).loc["mean", ["E", "N", "U"]]
    c_off = sigma_consistency(leftover_solves[False].trajectory, sim.truth)
    c_on = sigma_consistency(leftover_solves[True].trajectory, sim.truth)
    assert (m_on < m_off).all() and (m_on < 1.3 * m_exact).all(), (m_exact, m_off, m_on)
    assert min(c_on[a] for a in "ENU") > 0.88 > min(c_off[a] for a in "ENU"), (c_off, c_on)
    assert "laser1 range bias" in leftover_solves[True].trajectory.meta["calibration"]


def test_combined_fuses_the_passes_jointly_with_the_leftovers(sim, leftover_solves) -> None:  # type: ignore[no-untyped-def]
    """Both passes estimate the same station leftovers from the same prior: fused jointly with them
    (fusion.SharedStates), the combined solution is the batch graph's; as navigation marginals it
    was 1.46x the batch's E error on this flight (0.102 against 0.070 m)."""
    from fgnav.ppk.window import run_both
    from fgnav.ppk.window_problem import WindowOptions

    fw, bw = run_both(sim.flight, _shifted(sim.rig), WindowOptions())
    for p in (fw, bw):
        sh = p.causal.shared
        # two stations, six components each, then the GNSS Gauss-Markov error state of the keyframe's epoch
        assert sh is not None and sh.value.shape[1] == 12 + 3
        assert sh.recorded.mean() > 0.99
    # the passes' own estimates of the leftovers at their far ends agree with the batch graph's
    rows = leftover_solves[True].diagnostics["calibration"]
    batch = {(r["sensor"], r["parameter"]): r for r in rows}
    last_fw = fw.causal.shared.value[-1]
    k = 0  # laser1 range bias: first component of C(0), normalized by its prior sigma 0.1 m
    r = batch[("laser1", "range bias")]
    assert abs(last_fw[k] * 0.1 - r["estimate"]) < r["sigma"], (last_fw[k] * 0.1, r)
    traj = fuse_passes(fw, bw)
    m_comb = error_statistics(traj, sim.truth).loc["mean", ["E", "N", "U"]]
    m_batch = error_statistics(leftover_solves[True].trajectory, sim.truth).loc["mean", ["E", "N", "U"]]
    assert (m_comb < 1.1 * m_batch).all(), (m_comb, m_batch)
    c = sigma_consistency(traj, sim.truth)
    assert min(c[a] for a in "ENU") > 0.9, c


def test_refine_writes_the_leftovers_out_of_the_rig(sim) -> None:  # type: ignore[no-untyped-def]
    rig = _shifted(sim.rig)
    ref = refine_calibration(sim.flight, rig)
    for st_ref, st_true, st_in in zip(ref.rig.stations, sim.rig.stations, rig.stations, strict=True):  # noqa: B007
        # closer to the truth than the rig it started from, and the sigma is the posterior
        assert abs(st_ref.range.bias - st_true.range.bias) < abs(st_in.range.bias - st_true.range.bias)
        assert st_ref.range.bias_sigma < st_in.range.bias_sigma
    again = solve_batch(sim.flight, ref.rig, BatchOptions())
    for r in again.diagnostics["calibration"]:
        if r["parameter"] == "range bias":
            assert abs(r["estimate"]) < 2 * r["sigma"], r


def test_exact_rig_without_sigmas_has_no_states(sim) -> None:  # type: ignore[no-untyped-def]
    assert not any(s.range.bias_sigma or s.azimuth.bias_sigma for s in sim.rig.stations)  # declared exact
    sol = solve_batch(sim.flight, sim.rig, BatchOptions(marginals=False))
    assert "calibration" not in sol.diagnostics
    drawn = sim.leftover_rig(3)
    assert drawn.station("laser1").range.bias_sigma == 0.1 and drawn.station("laser1").range.bias != 0.35


def test_ekf_considers_the_leftovers(sim) -> None:  # type: ignore[no-untyped-def]
    """Schmidt consider parameters: the same estimate, honest sigmas."""
    from fgnav.ppk.ekf import EkfOptions, solve_ekf

    rig = _shifted(sim.rig)
    out = {}
    for on in (False, True):
        sol = solve_ekf(sim.flight, rig, EkfOptions(consider_calibration=on))
        out[on] = (
            error_statistics(sol.trajectory, sim.truth).loc["mean", ["E", "N", "U"]],
            sigma_consistency(sol.trajectory, sim.truth),
            sol,
        )
    assert out[True][2].diagnostics["consider"] == ["laser1", "radar1"] and not out[False][2].diagnostics["consider"]
    assert (abs(out[True][0] - out[False][0]) < 0.3 * out[False][0]).all()  # not estimated: similar errors
    gain = [out[True][1][a] - out[False][1][a] for a in "ENU"]
    assert min(gain) > 0.0 and max(gain) > 0.05, (out[False][1], out[True][1])
    # the consider sigma is larger: the systematic part is no longer averaged away
    assert (out[True][2].trajectory.sigma_p[100:] >= out[False][2].trajectory.sigma_p[100:] - 1e-9).mean() > 0.95


OFFSETS = (("gnss", 0.0), ("laser1", 0.12), ("radar1", -0.08))


@pytest.fixture(scope="module")
def timed():  # type: ignore[no-untyped-def]
    return simulate_paper_flight(PaperScenario(seed=12, duration_s=300.0, clock_offsets_s=OFFSETS))


def test_time_offsets_are_recovered(timed) -> None:  # type: ignore[no-untyped-def]
    res = estimate_time_offsets(timed.flight, timed.rig)
    for sensor, true in OFFSETS:
        err = res.offset_s[sensor] - true
        assert abs(err) < max(3 * res.sigma_s[sensor], 0.005), (sensor, res.offset_s, res.sigma_s)
        assert res.sigma_s[sensor] < 0.03 and res.observed[sensor]
    # the stations relative to the GNSS are determined much better than the common shift against the
    # IMU (sigma about 11 ms with this IMU): a few ms, GNSS-limited (3 m at 1 Hz)
    rel = res.offset_s["laser1"] - res.offset_s["gnss"] - 0.12
    assert abs(rel) < 0.01 < res.sigma_s["laser1"]
    assert res.history[-1] and max(abs(c) for c in res.history[-1].values()) < 5e-4
    assert res.rig.station("laser1").time_offset_s == res.offset_s["laser1"]
    # solving with the estimated offsets removes most of the position error the offsets cause
    naive = error_statistics(solve_batch(timed.flight, timed.rig, BatchOptions()).trajectory, timed.truth)
    fixed = error_statistics(res.solution.trajectory, timed.truth)
    assert (fixed.loc["mean", ["E", "N"]] < 0.5 * naive.loc["mean", ["E", "N"]]).all()


def test_a_rest_only_record_leaves_the_offset_unobservable(timed) -> None:  # type: ignore[no-untyped-def]
    fl = timed.flight
    cut = dataclasses.replace(
        fl,
        imu=fl.imu[fl.imu["t"] < 25.0].reset_index(drop=True),
        gnss=fl.gnss[fl.gnss["t"] < 25.0].reset_index(drop=True),
        laser=None,
        radar=None,
    )
    sol = solve_batch(cut, timed.rig, BatchOptions(time_offsets=True))
    assert any("gnss time offset" in w and "unobservable" in w for w in sol.diagnostics["calibration_warnings"])


def test_apply_time_offsets_touches_only_the_named_sensors(timed) -> None:  # type: ignore[no-untyped-def]
    r = apply_time_offsets(timed.rig, {"radar1": 0.25})
    assert r.station("radar1").time_offset_s == 0.25
    assert r.station("laser1") == timed.rig.station("laser1") and r.gnss == timed.rig.gnss
