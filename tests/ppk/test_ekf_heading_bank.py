"""The EKF's bank of heading hypotheses (issue 8: in-flight starts without a heading source)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from fgnav import ppk
from fgnav.io.flight import Flight
from fgnav.ppk.ekf import HEADING_BANK_MARGIN, EkfOptions, solve_ekf
from fgnav.ppk.solution import Solution
from fgnav.rig import load_rig
from fgnav.sim.multirotor import MultirotorFlight, in_air_flight


def _yaw_error(yaw: np.ndarray, truth: np.ndarray) -> np.ndarray:
    return np.abs((yaw - truth + math.pi) % (2 * math.pi) - math.pi)


def _in_flight_start(seed: int) -> tuple[MultirotorFlight, Flight]:
    """A 23 s segment already under way at 6 m/s, 1 Hz GNSS positions only, no fix in 5-15 s: the
    shape of the ansfl segments, where nothing gives the heading at the start."""
    mf = in_air_flight(seed, speed=6.0, crab_deg=0.0, duration_s=23.0)
    g = mf.flight.gnss[["t", "lat", "lon", "h"]]
    t = g["t"].to_numpy()
    g = g[(np.abs(t - np.round(t)) < 1e-6) & ~((t > 5.0) & (t < 15.0))].reset_index(drop=True)
    return mf, dataclasses.replace(mf.flight, gnss=g)


def _errors(mf: MultirotorFlight, sol: Solution) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    tr = sol.trajectory
    i = np.minimum(np.searchsorted(mf.truth.t_s, tr.t_s), len(mf.truth.t_s) - 1)
    yaw_true = np.arctan2(mf.truth.enu_R_body[i, 1, 0], mf.truth.enu_R_body[i, 0, 0])
    e_h = np.linalg.norm(tr.enu_p[:, :2] - mf.truth.enu_p[i, :2], axis=1)
    return _yaw_error(tr.rpy[:, 2], yaw_true), yaw_true, e_h


@pytest.mark.parametrize("seed", [5, 6])
def test_the_bank_finds_the_heading_of_an_in_flight_start(seed: int) -> None:
    """The alignment has no heading and no re-alignment finds one: the bank's 12 filters, scored
    on the fixes, pick the true heading's sector (simulated truth). Without it the filter collapsed
    its 180 deg sigma on a wrong heading: seed 5 124 deg off (median) and 90 m off at most, seed 6
    14 deg and 29 m; with it 1.0 and 0.1 deg, 2.1 and 22.8 m."""
    mf, fl = _in_flight_start(seed)
    sol = solve_ekf(fl, mf.rig, EkfOptions(noise_estimation=False))
    bank = sol.diagnostics["heading_bank"]
    assert bank["decided"] and bank["margin"] >= HEADING_BANK_MARGIN, bank
    err, yaw_true, e_h = _errors(mf, sol)
    assert math.degrees(_yaw_error(np.radians([bank["yaw_deg"]]), yaw_true[:1])[0]) < 15.0, bank
    assert math.degrees(float(np.median(err))) < 3.0
    assert "heading from a bank of 12 filters" in sol.trajectory.meta["notes"]
    old = solve_ekf(fl, mf.rig, EkfOptions(noise_estimation=False, heading_bank=False))
    err_old, _, e_old = _errors(mf, old)
    assert "heading_bank" not in old.diagnostics
    assert np.median(err_old) > 4.0 * np.median(err) and e_old.max() > e_h.max(), (err_old, e_old.max())


@pytest.mark.parametrize("seed", [3, 4])
def test_the_bank_on_a_slow_flight_under_way(seed: int) -> None:
    """60 s under way at 2 m/s, 5 Hz positions only: the alignment declines the heading (too
    little horizontal acceleration) and so does the re-alignment. With the bank the heading is
    within 1 deg (median) and honest after 30 s; without it seed 3 was 28 deg off (19 sigma) and
    18 m, seed 4 90 deg (26 sigma) and 34 m."""
    mf = in_air_flight(seed, speed=2.0, crab_deg=0.0, duration_s=60.0)
    fl = dataclasses.replace(mf.flight, gnss=mf.flight.gnss[["t", "lat", "lon", "h"]])
    out = {}
    for bank in (None, False):
        sol = solve_ekf(fl, mf.rig, EkfOptions(noise_estimation=False, heading_bank=bank))
        err, _, e_h = _errors(mf, sol)
        tr = sol.trajectory
        assert tr.sigma_att is not None
        late = tr.t_s > 30.0
        out[bank] = (math.degrees(float(np.median(err))), float((err[late] / tr.sigma_att[late, 2]).max()), e_h.max())
    assert out[None][0] < 1.5 and out[None][1] < 3.0 and out[None][2] < 1.0, out
    assert out[False][0] > 10.0 and out[False][1] > 5.0 and out[False][2] > 10.0, out


def test_an_undecided_bank_leaves_the_filter_as_it_was() -> None:
    """Seed 1: the best hypothesis is 34 deg from the truth and only 7.7 ahead of the next (below
    9): no heading is imposed, the filter runs as without the bank, and the notes say so."""
    mf, fl = _in_flight_start(1)
    sol = solve_ekf(fl, mf.rig, EkfOptions(noise_estimation=False))
    bank = sol.diagnostics["heading_bank"]
    assert not bank["decided"] and bank["margin"] < HEADING_BANK_MARGIN, bank
    old = solve_ekf(fl, mf.rig, EkfOptions(noise_estimation=False, heading_bank=False))
    np.testing.assert_array_equal(sol.trajectory.enu_p, old.trajectory.enu_p)
    assert "no hypothesis decided" in sol.trajectory.meta["notes"]


def test_the_bank_starts_the_ekf_on_an_in_flight_ansfl_segment(shared_data: Path) -> None:
    """ansfl StraightLine/path_1 (DJI Phantom 4 in flight, 1 Hz positions from the flight record,
    a 10 s gap, no heading source): without the bank the filter collapsed its 180 deg heading
    sigma to 7.7 deg around a heading 99 deg off and was 107 m off in the gap, its aiding lost; with
    it the heading is within 30 deg of the record's and the gap error a fifth of that."""
    from realdata import RIGS, ansfl_flight, horizontal_errors

    af = ansfl_flight(shared_data, "StraightLine/path_1")
    rig = load_rig(RIGS / "ansfl_xsens_dot.yaml")
    out = {}
    for bank in (None, False):
        sol = ppk.solve(af.flight, rig, method="ekf", options=EkfOptions(heading_bank=bank))
        tr = sol.trajectory
        _, e, _ = horizontal_errors(tr, af)
        yaw_ref = np.interp(tr.t_s, af.truth_t_s, np.unwrap(np.radians(af.truth_yaw_deg)))
        out[bank] = (float(e.max()), float(np.degrees(np.median(_yaw_error(tr.rpy[:, 2], yaw_ref)))), sol.diagnostics)
    e_max, yaw_med, diag = out[None]
    assert diag["heading_bank"]["decided"], diag["heading_bank"]
    assert e_max < 40.0 and yaw_med < 30.0, out[None][:2]
    assert not diag["lost_aiding"]
    e_old, yaw_old, diag_old = out[False]
    assert e_old > 80.0 and yaw_old > 60.0 and diag_old["lost_aiding"], out[False][:2]


def test_a_diverged_filter_is_one_line_not_a_traceback() -> None:
    """A covariance grown to 1e18 m^2 (forced updates widening it again and again) made the
    innovation covariance singular in double precision: numpy's LinAlgError reached the user. The
    update now names the epoch and the remedy."""
    from fgnav.errors import FgnavError
    from fgnav.ppk.ekf_update import Block, GatedFilter, StreamGate
    from fgnav.ppk.strapdown import N_STATES, InsState

    x = InsState.at(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3))
    H = np.zeros((3, N_STATES))
    H[:, 0:3] = np.eye(3)
    ok = GatedFilter(x, np.eye(N_STATES), gate_probability=0.999, reopen_gate_s=10.0)
    assert (
        ok.update(
            65.4,
            np.array([0.5, -0.9, 0.6]),
            H,
            np.diag([0.25, 0.25, 1.0]),
            [Block(slice(0, 3), StreamGate("gnss_pos"))],
        )
        == 1
    )
    flt = GatedFilter(x, np.eye(N_STATES) * 1e18, gate_probability=0.999, reopen_gate_s=10.0)
    with pytest.raises(FgnavError, match=r"ekf: the filter diverged by t=65\.40 s .*\(gnss_pos\)"):
        flt.update(
            65.4,
            np.array([5.3, -9.0, 6.6]),
            H,
            np.diag([0.25, 0.25, 1.0]),
            [Block(slice(0, 3), StreamGate("gnss_pos"))],
        )


def test_the_bank_scores_by_likelihood_and_a_diverged_hypothesis_loses() -> None:
    """The selection itself, with the filter replaced by a known likelihood of the start heading:
    the sector nearest the likely heading wins with the computed margin; a hypothesis whose filter
    diverges (SolverError) counts as the least likely instead of ending the solve; when every one
    diverges nothing is decided."""
    from fgnav.errors import SolverError
    from fgnav.frames import matrix2rpy
    from fgnav.ppk.ekf import _Timeline, heading_bank
    from fgnav.ppk.strapdown import N_STATES, InsState

    n = 50
    tl = _Timeline(
        np.arange(n, dtype=float),
        [[] for _ in range(n)],
        np.arange(n),
        np.ones(n),
        np.arange(n - 1),
        np.arange(n - 1),
        np.zeros(n, bool),
    )
    x0 = InsState.at(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3))
    P0 = np.eye(N_STATES)
    seen_ends: list[float] = []

    def run(x, P, short, *, likely_deg=100.0, diverge=()):  # type: ignore[no-untyped-def]
        yaw = float(matrix2rpy(x.enu_R_body[None])[0][2])
        seen_ends.append(float(short.nodes[-1]))
        assert math.isclose(math.sqrt(P[8, 8]), math.radians(15.0))  # the heading's variance is the sector's
        if any(abs(math.remainder(yaw - d, 2 * math.pi)) < 1e-6 for d in diverge):
            raise SolverError("diverged")
        return {}, {"nll": 40.0 * (1.0 - math.cos(yaw - math.radians(likely_deg)))}

    bank = heading_bank(run, x0, P0, tl, 20.0)
    assert bank.decided and math.isclose(math.degrees(bank.yaw), 90.0, abs_tol=1e-6)
    # the best hypothesis more than 45 deg away is 150 or 30 deg: 40 (1 - cos 50 deg) - 40 (1 - cos 10 deg)
    assert math.isclose(bank.margin, 40.0 * (math.cos(math.radians(10.0)) - math.cos(math.radians(50.0))), rel_tol=1e-9)
    assert set(seen_ends) == {20.0}  # every hypothesis scored up to t_end
    bad = tuple(math.radians(a) for a in range(0, 360, 30) if a != 90)
    lone = heading_bank(lambda x, P, s: run(x, P, s, diverge=bad), x0, P0, tl, 20.0)
    assert lone.decided and math.isclose(math.degrees(lone.yaw), 90.0, abs_tol=1e-6) and math.isinf(lone.margin)
    none = heading_bank(lambda x, P, s: run(x, P, s, diverge=bad + (math.radians(90.0),)), x0, P0, tl, 20.0)
    assert not none.decided
