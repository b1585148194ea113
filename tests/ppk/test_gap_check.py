# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The gap check (:mod:`fgnav.ppk.gap_check`): sigmas in aiding gaps against simulated outages."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fgnav import ppk
from fgnav.ppk.batch import BatchOptions
from fgnav.ppk.gap_check import (
    MAX_WINDOWS,
    aiding_gaps,
    fit_scale,
    inflate,
    place_windows,
)
from fgnav.sim.paper import PaperScenario, simulate_paper_flight


def test_gaps_and_windows_on_a_1_hz_record() -> None:
    t = np.arange(0.0, 400.0, 1.0)
    t = t[~(((t > 100) & (t < 120)) | ((t > 250) & (t < 262)))]  # outages of 20 s and 12 s
    gaps, thr = aiding_gaps(t)
    assert thr == 3.0 and gaps == [(100.0, 120.0), (250.0, 262.0)]
    w = place_windows(t, thr, 16.0, 400.0)
    assert 3 <= len(w) <= MAX_WINDOWS
    for a, b in w:
        assert b - a == 16.0 and a >= 15.0
        # an aided margin of half the length (8 s) on either side: no real gap, no record end, no overlap
        for ga, gb in gaps:
            assert b + 8.0 <= ga or a - 8.0 >= gb, (a, b)
        assert b + 8.0 <= t[-1]
    starts = [a for a, _ in w]
    assert all(s1 - s0 >= 32.0 for s0, s1 in zip(starts, starts[1:], strict=False))


def test_no_gap_in_a_regular_record() -> None:
    t = np.arange(0.0, 100.0, 0.25)
    assert aiding_gaps(t)[0] == []


def test_fit_scale_finds_the_growth_factor() -> None:
    rng = np.random.default_rng(3)
    n = 20000
    s_a = np.full(n, 0.02)
    s_f = np.full(n, 0.01)
    s = rng.uniform(0.05, 0.5, n)  # the solution's sigma, growing into the gap
    g = s**2 - s_a**2
    for k_true in (1.0, 2.0, 3.5):
        e = rng.normal(0.0, np.sqrt(s_a**2 + k_true**2 * g + s_f**2))
        m1, k, mk = fit_scale(e, s, s_a, s_f)
        if k_true == 1.0:
            assert abs(m1 - 1.0) < 0.05 and k < 1.05
        else:
            assert abs(k - k_true) / k_true < 0.03 and abs(mk - 1.0) < 1e-6, (k_true, k)


def test_inflate_scales_the_growth_only_inside_gaps() -> None:
    sim = simulate_paper_flight(PaperScenario(seed=5, duration_s=120.0, laser=False, radar=False))
    tr = sim.truth
    t = tr.t_s
    sig = np.tile([0.1, 0.1, 0.2], (len(t), 1))
    a, b = 20.0, 30.0
    inside = (t > a) & (t < b)
    bump = 0.1 + 0.4 * np.sin(np.pi * (t - a) / (b - a)).clip(0)  # sigma growing then shrinking in the gap
    sig[inside, 0] = bump[inside]
    tr = dataclasses.replace(tr, sigma_p=sig, sigma_v=sig.copy())
    out = inflate(tr, [(a, b)], 2.0)
    # outside the gap unchanged, inside sqrt(s_a^2 + 4 (s^2 - s_a^2)) with s_a = 0.1 at both edges
    assert np.array_equal(out.sigma_p[~inside], sig[~inside])
    want = np.sqrt(0.01 + 4.0 * (bump[inside] ** 2 - 0.01))
    np.testing.assert_allclose(out.sigma_p[inside, 0], want, rtol=1e-9)
    np.testing.assert_allclose(out.sigma_p[inside, 1:], sig[inside, 1:], rtol=1e-12)


OUTAGES = ((70.0, 20.0), (150.0, 20.0), (230.0, 20.0))


@pytest.fixture(scope="module")
def gnss_only():  # type: ignore[no-untyped-def]
    return simulate_paper_flight(
        PaperScenario(
            seed=12,
            duration_s=300.0,
            laser=False,
            radar=False,
            gnss_outages=OUTAGES,
            gnss_sigma_pos=(0.03, 0.03, 0.06),  # RTK: the withheld fixes measure the drift in a gap
        )
    )


def _outage_stats(sim, tr):  # type: ignore[no-untyped-def]
    p = np.column_stack([np.interp(tr.t_s, sim.truth.t_s, sim.truth.enu_p[:, i]) for i in range(3)])
    w = np.zeros(len(tr.t_s), bool)
    for a, n in OUTAGES:
        w |= (tr.t_s > a + 2.0) & (tr.t_s < a + n - 2.0)
    z = (tr.enu_p - p)[w] / tr.sigma_p[w]
    return float(np.sqrt(np.mean(z**2))), float(np.mean(np.abs(z) <= 2.0)), w


def _too_good_rig_solves(sim):  # type: ignore[no-untyped-def]
    """Batch solves with a rig that claims a quarter of the IMU's noise, estimation off: check off, check on."""
    imu = dataclasses.replace(
        sim.rig.imu,
        accelerometer_noise_density=sim.rig.imu.accelerometer_noise_density / 4,
        gyroscope_noise_density=sim.rig.imu.gyroscope_noise_density / 4,
    )
    rig = dataclasses.replace(sim.rig, imu=imu)
    off = ppk.solve(sim.flight, rig, method="batch", options=BatchOptions(noise_estimation=False, gap_check=False))
    on = ppk.solve(sim.flight, rig, method="batch", options=BatchOptions(noise_estimation=False))
    return off, on


def test_a_rig_whose_imu_is_too_good_gets_honest_sigmas_in_the_gaps(gnss_only) -> None:  # type: ignore[no-untyped-def]
    """The rig claims 1/4 of the IMU's noise and the estimation is off: confident garbage in the outages."""
    sim = gnss_only
    off, on = _too_good_rig_solves(sim)
    rms_off, in_off, w = _outage_stats(sim, off.trajectory)
    rms_on, in_on, _ = _outage_stats(sim, on.trajectory)
    gc = on.diagnostics["gap_check"]
    assert gc["applied"] and len(gc["gaps"]) == 3 and len(gc["windows"]) >= 3, gc
    # measured: error/sigma RMS 3.6 -> 1.07 in the real outages, 46 % -> 91 % inside 2 sigma (scale 3.4)
    assert rms_off > 2.0 and in_off < 0.75, (rms_off, in_off)
    assert 0.6 < rms_on < 1.4 and in_on > 0.88, (rms_on, in_on)
    # the estimate is the same; outside the gaps the sigmas too
    assert np.array_equal(on.trajectory.enu_p, off.trajectory.enu_p)
    tr = on.trajectory
    aided = np.ones(len(tr.t_s), bool)
    for a, b in gc["gaps"]:
        aided &= ~((tr.t_s > a) & (tr.t_s < b))
    assert np.array_equal(tr.sigma_p[aided], off.trajectory.sigma_p[aided])
    assert float(tr.meta["gap_sigma_scale"]) == pytest.approx(gc["scale"], rel=1e-3)
    assert "gap check:" in tr.meta["notes"]


def test_an_honest_model_is_left_alone(gnss_only) -> None:  # type: ignore[no-untyped-def]
    sim = gnss_only
    sol = ppk.solve(sim.flight, sim.rig, method="batch")
    gc = sol.diagnostics["gap_check"]
    # measured: error/sigma RMS 0.9 at the simulated outages, under the test's threshold
    assert not gc["applied"] and gc["scale"] == 1.0, gc
    assert 0.5 < gc["rms_before"] < np.sqrt(gc["threshold"]), gc
    assert "gap_sigma_scale" not in sol.trajectory.meta
    # what a 20 s outage costs on this flight, from fixes: the same order as in the real outages
    # (measured: 0.36 m mean at the simulated outages, 0.59 m in the real ones)
    tr = sol.trajectory
    p = np.column_stack([np.interp(tr.t_s, sim.truth.t_s, sim.truth.enu_p[:, i]) for i in range(2)])
    _, _, w = _outage_stats(sim, tr)
    real = float(np.hypot(*(tr.enu_p[w, :2] - p[w]).T).mean())
    assert 0.3 < gc["error_h_mean"] / real < 3.0 and gc["error_h_max"] >= gc["error_h_mean"], (gc, real)


def test_a_flight_without_gaps_is_not_touched() -> None:
    sim = simulate_paper_flight(PaperScenario(seed=4, duration_s=120.0, laser=False, radar=False))
    on = ppk.solve(sim.flight, sim.rig, method="batch")
    off = ppk.solve(sim.flight, sim.rig, method="batch", options=BatchOptions(gap_check=False))
    assert "gap_check" not in on.diagnostics
    assert np.array_equal(on.trajectory.sigma_p, off.trajectory.sigma_p)


def test_a_check_that_fails_keeps_the_solution(gnss_only) -> None:  # type: ignore[no-untyped-def]
    from fgnav.errors import SolverError
    from fgnav.ppk.gap_check import check_gap_sigmas
    from fgnav.ppk.solution import Method

    sim = gnss_only
    sol = ppk.solve(sim.flight, sim.rig, method="batch", options=BatchOptions(gap_check=False))

    def broken(*_):  # type: ignore[no-untyped-def]
        raise SolverError("batch: the system is indeterminate near node 3")

    out = check_gap_sigmas(sol, sim.flight.typed(), sim.rig, Method.BATCH, None, broken)
    assert np.array_equal(out.trajectory.sigma_p, sol.trajectory.sigma_p)
    assert (
        "gap check: not run (the solve with simulated outages failed: batch: the system is indeterminate"
        in (out.trajectory.meta["notes"])
    )
    assert out.diagnostics["gap_check"]["applied"] is False


def test_a_gap_much_longer_than_the_simulated_outages_keeps_its_sigmas() -> None:
    """Three 20 s outages and one of 100 s: the scale of 20 s outages is not carried to 100 s."""
    outages = ((60.0, 20.0), (120.0, 20.0), (180.0, 20.0), (260.0, 100.0))
    sim = simulate_paper_flight(
        PaperScenario(
            seed=3,
            duration_s=400.0,
            laser=False,
            radar=False,
            gnss_outages=outages,
            gnss_sigma_pos=(0.03, 0.03, 0.06),
        )
    )
    off, on = _too_good_rig_solves(sim)
    gc = on.diagnostics["gap_check"]
    assert gc["applied"] and len(gc["gaps"]) == 4 and gc["n_scaled"] == 3, gc
    # 21 s outages (the median gap) fit twice only: half as long, 10.5 s, fit 8 times
    assert all(b - a == pytest.approx(10.5, abs=0.1) for a, b in gc["windows"]), gc["windows"]
    t = on.trajectory.t_s
    long_gap = (t > 259.5) & (t < 361.0)
    short = (t > 61.0) & (t < 80.0)
    assert np.array_equal(on.trajectory.sigma_p[long_gap], off.trajectory.sigma_p[long_gap])
    assert (on.trajectory.sigma_p[short] > off.trajectory.sigma_p[short]).all()
    assert "in 3 of the 4 aiding gap(s)" in gc["text"]
