# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Sensor faults of the simulated paper flight and their ground-truth labels (issue 16)."""

from __future__ import annotations

import numpy as np
import pytest

from fgnav.frames import geodetic2enu
from fgnav.sim.faults import SensorFaults
from fgnav.sim.paper import PaperScenario, simulate_paper_flight

BASE = PaperScenario(seed=11, duration_s=150.0)


@pytest.fixture(scope="module")
def clean():  # type: ignore[no-untyped-def]
    return simulate_paper_flight(BASE)


def _sim(**faults: object):  # type: ignore[no-untyped-def]
    import dataclasses

    return simulate_paper_flight(dataclasses.replace(BASE, faults=SensorFaults(**faults)))  # type: ignore[arg-type]


def test_no_fault_changes_nothing(clean) -> None:  # type: ignore[no-untyped-def]
    # faults draw from their own generator: a scenario without faults is the documented flight
    again = _sim()
    for name in ("imu", "gnss", "laser", "radar"):
        assert getattr(again.flight, name).equals(getattr(clean.flight, name))
    assert not any(np.any(v) for k, v in again.info["faulty"].items())


def test_gnss_jump_moves_exactly_the_labelled_epochs(clean) -> None:  # type: ignore[no-untyped-def]
    sim = _sim(gnss_jumps=((60.0, 10.0, 20.0),))
    lab = sim.info["faulty"]["gnss"]
    g, g0 = sim.flight.gnss, clean.flight.gnss
    assert lab.sum() == 10 and np.all((g["t"][lab] >= 60) & (g["t"][lab] < 70))
    o = BASE.origin
    d = geodetic2enu(g["lat"], g["lon"], g["h"], o) - geodetic2enu(g0["lat"], g0["lon"], g0["h"], o)
    np.testing.assert_allclose(d[~lab], 0.0, atol=1e-6)
    np.testing.assert_allclose(np.hypot(d[lab, 0], d[lab, 1]), 20.0, atol=1e-3)
    np.testing.assert_allclose(d[lab, 2], 0.0, atol=1e-3)


def test_aiding_outage_removes_every_position_source() -> None:
    sim = _sim(aiding_outages=((70.0, 20.0),))
    for name in ("gnss", "laser", "radar"):
        t = getattr(sim.flight, name)["t"].to_numpy()
        assert len(t) and not np.any((t >= 70) & (t < 90))


def test_imu_gap_duplicates_and_saturation(clean) -> None:  # type: ignore[no-untyped-def]
    sim = _sim(imu_gaps=((50.0, 2.0),))
    t = sim.flight.imu["t"].to_numpy()
    assert not np.any((t >= 50) & (t < 52)) and len(t) == len(clean.flight.imu) - 200
    np.testing.assert_allclose(sim.info["faulty"]["imu_t"][[0, -1]], [50.0, 51.99], atol=1e-9)
    dup = _sim(imu_duplicates=0.01)
    # the copies are exact, so building the Flight drops them again, with a warning
    assert dup.flight.imu.equals(clean.flight.imu)
    assert any("150 exact duplicate row(s)" in w for w in dup.flight.meta["warnings"])
    sat = _sim(imu_saturation=((60.0, 1.0),), accel_range_m_s2=39.0)
    a = sat.flight.imu[["ax", "ay", "az"]].to_numpy()
    assert np.abs(a).max() == pytest.approx(39.0)
    ts = sat.info["faulty"]["imu_t"]
    assert len(ts) > 10 and ts.min() >= 60.0 and ts.max() < 61.0


def test_track_faults_are_labelled(clean) -> None:  # type: ignore[no-untyped-def]
    sim = _sim(radar_false_alarms=0.5, radar_track_swaps=((80.0, 10.0),), laser_false_returns=0.1)
    r, r0 = sim.flight.radar, clean.flight.radar
    lab = sim.info["faulty"]["radar"]
    alarms = ~np.isin(r["t"].to_numpy(), r0["t"].to_numpy())  # plots at times the radar did not measure
    # Poisson false plots at 0.5/s over the radar's ~148 s: 74 expected, 4 sigma band; all labelled
    assert 74 - 4 * 74**0.5 < alarms.sum() < 74 + 4 * 74**0.5 and lab[alarms].all()
    real = r.loc[~alarms].reset_index(drop=True)
    moved = np.abs(real["range"].to_numpy() - r0["range"].to_numpy()) > 10.0
    t = real["t"].to_numpy()
    # the swap: 2 Hz for 10 s ranging the other aircraft, exactly the labelled real plots
    assert moved.sum() == 20 and np.array_equal(moved, lab[~alarms]) and np.all((t[moved] >= 80) & (t[moved] < 90))
    lab_l = sim.info["faulty"]["laser"]
    assert 0.05 < lab_l.mean() < 0.16
    dr = np.abs(sim.flight.laser["range"].to_numpy() - clean.flight.laser["range"].to_numpy())
    assert np.all(dr[lab_l] > 5.0) and np.all(dr[~lab_l] == 0.0)


def test_clock_offsets_shift_stamps_and_the_rig_may_know_them(clean) -> None:  # type: ignore[no-untyped-def]
    import dataclasses

    offsets = (("gnss", -0.05), ("radar1", 0.1))  # GNSS stamps 50 ms late, radar 100 ms early
    sim = simulate_paper_flight(dataclasses.replace(BASE, clock_offsets_s=offsets))
    np.testing.assert_allclose(sim.flight.gnss["t"] - clean.flight.gnss["t"], 0.05, atol=1e-9)
    np.testing.assert_allclose(sim.flight.radar["t"] - clean.flight.radar["t"], -0.1, atol=1e-9)
    assert sim.rig.gnss.time_offset_s == 0.0
    knows = simulate_paper_flight(dataclasses.replace(BASE, clock_offsets_s=offsets, rig_knows_clock_offsets=True))
    assert knows.rig.gnss.time_offset_s == -0.05 and knows.rig.station("radar1").time_offset_s == 0.1


def test_bias_walk_is_a_random_walk_of_the_declared_density() -> None:
    """``bias_walk``: the raw IMU differs from the flight without it by the walks alone (through the
    Tables 1-2 intrinsics: within 2 % of the identity), the increments of their 10 s means have the
    variance of a Wiener process of the density the rig declares (``2/3 rw^2 10 s`` for adjacent
    means), and nothing else of the flight changes."""
    import dataclasses

    base = dataclasses.replace(BASE, duration_s=600.0, laser=False, radar=False)
    clean = simulate_paper_flight(base)
    walked = simulate_paper_flight(dataclasses.replace(base, bias_walk=True))
    assert walked.flight.gnss.equals(clean.flight.gnss)
    assert walked.flight.imu["t"].equals(clean.flight.imu["t"])
    assert "bias_walk=True" in walked.flight.meta["scenario"]
    assert "bias_walk" not in clean.flight.meta["scenario"]  # the text of earlier flights is unchanged
    t = clean.flight.imu["t"].to_numpy()
    step = int(round(10.0 / float(np.median(np.diff(t)))))
    for cols, rw in ((["wx", "wy", "wz"], base.gyro_bias_rw), (["ax", "ay", "az"], base.accel_bias_rw)):
        d = walked.flight.imu[cols].to_numpy() - clean.flight.imu[cols].to_numpy()
        m = d[: len(d) // step * step].reshape(-1, step, 3).mean(axis=1)  # 10 s means
        ratio = float(np.mean(np.diff(m, axis=0) ** 2)) / (2.0 / 3.0 * rw**2 * 10.0)
        assert 0.7 < ratio < 1.3, (cols, ratio)  # 177 increments: about 11 % sampling
        # the walks start at zero: the first second is the flight without them
        assert np.abs(d[:100]).max() < 5 * rw
