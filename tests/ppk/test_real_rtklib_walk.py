"""End to end on real data: the rtklibexplorer handheld walk (167 Hz MEMS IMU, 4 Hz RTK, 134 s).

The rig is written from the author's published configuration only
(``examples/rigs/rtklib_walk_0827.yaml``). Three 5 s windows of GNSS are withheld and the
solution is scored at the withheld RTK-fixed epochs with the dense output, as a user would get it
at those epochs (``fgnav export --rate``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from realdata import WALK_WINDOWS, rtklib_walk, walk_gnss_split

from fgnav import ppk
from fgnav.frames import geodetic2enu
from fgnav.io.flight import Flight
from fgnav.ppk.dense import dense_output
from fgnav.ppk.poi import transfer
from fgnav.ppk.window_problem import WindowOptions
from fgnav.rig import load_rig

RIG = Path(__file__).resolve().parents[2] / "examples" / "rigs" / "rtklib_walk_0827.yaml"


@pytest.fixture(scope="module")
def walk(shared_data: Path):  # type: ignore[no-untyped-def]
    return rtklib_walk(shared_data)


def test_withheld_windows_by_the_default_method(walk) -> None:  # type: ignore[no-untyped-def]
    g = walk.gnss
    used, inwin = walk_gnss_split(g)
    flight = Flight(imu=walk.imu, gnss=g[used].reset_index(drop=True), meta=walk.meta)
    rig = load_rig(RIG)
    sol = ppk.solve(flight, rig)
    tr = sol.trajectory
    # the passes agree almost everywhere with the documented rig (measured: 8 of 533 keyframes)
    assert sol.diagnostics["separation_flagged"] < 0.05 * len(tr.t_s)
    # the gyro group has redundancy (24) but a variance estimate that is not positive: the note
    # says so instead of a bare "not estimable (redundancy 24.0)"
    gyro = [n for n in tr.meta["notes"].split("; ") if n.startswith("noise scale: gyro not estimable")]
    assert gyro and "not positive" in gyro[0], gyro
    ref = g[inwin & (g["q"] == 1)]
    t = ref["t"].to_numpy()
    enu = geodetic2enu(ref["lat"].to_numpy(), ref["lon"].to_numpy(), ref["h"].to_numpy(), tr.origin)
    ant = transfer(dense_output(tr, flight, rig, times_s=t), np.array(rig.gnss.lever_arm))
    eh = np.hypot(*(ant.enu_p - enu)[:, :2].T)
    for a, length in WALK_WINDOWS:
        m = (t - g["t"].iloc[0] >= a) & (t - g["t"].iloc[0] < a + length)
        assert m.sum() >= 10
        # measured: 5 cm mean, 9 cm max over the three windows; a wrong mounting or a broken
        # dense output gives decimetres to metres
        assert eh[m].mean() < 0.10 and eh[m].max() < 0.20, (a, eh[m].mean(), eh[m].max())
    # the sigmas in the gaps: scaled by the gap check (simulated 5 s outages on the walk: error/sigma
    # RMS 1.34, scale 1.43); measured 90 % of the withheld fixes inside 2 sigma per axis, 72 % without
    gc = sol.diagnostics["gap_check"]
    assert gc["applied"] and 1.2 < gc["scale"] < 2.0, gc
    inside = float(np.mean(np.abs(ant.enu_p - enu) <= 2.0 * ant.sigma_p))
    assert 0.85 < inside < 0.995, inside
    wo = WindowOptions()
    off = ppk.solve(
        flight,
        rig,
        options=dataclasses.replace(wo, problem=dataclasses.replace(wo.problem, gap_check=False)),
    )
    ant0 = transfer(dense_output(off.trajectory, flight, rig, times_s=t), np.array(rig.gnss.lever_arm))
    assert np.allclose(ant0.enu_p, ant.enu_p, atol=1e-9)  # the check changes the sigmas only
    assert float(np.mean(np.abs(ant0.enu_p - enu) <= 2.0 * ant0.sigma_p)) < 0.80


def test_a_wrong_gyro_bias_prior_is_widened_from_the_walk(walk) -> None:  # type: ignore[no-untyped-def]
    """The template's residual gyro bias sigma (10 deg/h) for this MEMS logger, whose rig states
    720 deg/h: the noise estimation widens the start prior (measured x40.7, to 407 deg/h) and the
    fused output is as with the published rig (8 of 533 keyframes flagged by the separation check
    either way; 142 before the prior was estimated, as below)."""
    rig = load_rig(RIG)
    tight = dataclasses.replace(rig, imu=dataclasses.replace(rig.imu, gyro_bias_sigma=np.radians(10.0) / 3600.0))
    sol = ppk.solve(walk, tight)
    f = sol.diagnostics["noise_scale"]
    assert 20.0 < f["gyro_bias_prior"] < 100.0, f
    assert "gyro_bias_prior" not in ppk.solve(walk, rig).diagnostics["noise_scale"]
    assert sol.diagnostics["separation_flagged"] < 0.05 * len(sol.trajectory.t_s)
    assert "gyro_bias_prior x" in sol.trajectory.meta["notes"]


def test_a_wrong_gyro_bias_prior_kept_is_flagged_not_hidden(walk) -> None:  # type: ignore[no-untyped-def]
    """The same tight prior kept as written (the other factors given, as estimated): the passes
    disagree beyond their sigmas over a quarter of the walk and the fused output says so
    (measured: 142 of 533 keyframes flagged, against 8 with the published-order 720 deg/h)."""
    rig = load_rig(RIG)
    tight = dataclasses.replace(rig, imu=dataclasses.replace(rig.imu, gyro_bias_sigma=np.radians(10.0) / 3600.0))
    factors = {k: v for k, v in ppk.solve(walk, tight).diagnostics["noise_scale"].items() if k != "gyro_bias_prior"}
    wo = WindowOptions()
    opts = dataclasses.replace(wo, problem=dataclasses.replace(wo.problem, noise_scale=factors))
    sol = ppk.solve(walk, tight, options=opts)
    assert "gyro_bias_prior" not in sol.diagnostics["noise_scale"]
    assert sol.diagnostics["separation_flagged"] > 0.15 * len(sol.trajectory.t_s)
    assert sol.diagnostics["separation_spans"]
