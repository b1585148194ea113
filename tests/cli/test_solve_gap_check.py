"""``fgnav solve`` prints the gap check's outcome, writes its scale to the header, and can be told not to run it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from click.testing import CliRunner

from fgnav.cli.main import cli
from fgnav.io.trajectory import read_trajectory
from fgnav.rig import save_rig
from fgnav.sim.paper import PaperScenario, simulate_paper_flight, write_simulation


def test_solve_reports_and_switches_the_gap_check(tmp_path: Path) -> None:
    sc = PaperScenario(
        seed=12,
        duration_s=300.0,
        laser=False,
        radar=False,
        gnss_outages=((70.0, 20.0), (150.0, 20.0), (230.0, 20.0)),
        gnss_sigma_pos=(0.03, 0.03, 0.06),
    )
    sim = simulate_paper_flight(sc)
    paths = write_simulation(sim, tmp_path / "sim")
    # a rig that claims a quarter of the IMU's noise, and the estimation switched off
    imu = dataclasses.replace(
        sim.rig.imu,
        accelerometer_noise_density=sim.rig.imu.accelerometer_noise_density / 4,
        gyroscope_noise_density=sim.rig.imu.gyroscope_noise_density / 4,
    )
    rig = save_rig(dataclasses.replace(sim.rig, imu=imu), tmp_path / "too_good.yaml")
    base = ["solve", str(paths["flight"]), "--rig", str(rig), "--method", "batch", "--no-noise-estimation"]
    r = CliRunner().invoke(cli, [*base, "-o", str(tmp_path / "on.csv")])
    assert r.exit_code == 0, r.output
    line = next(x for x in r.output.splitlines() if x.strip().startswith("gap check:"))
    assert "sigma growth in 3 of the 3 aiding gap(s) x" in line, line
    on = read_trajectory(tmp_path / "on.csv")
    assert float(on.meta["gap_sigma_scale"]) > 2.0
    r = CliRunner().invoke(cli, [*base, "--no-gap-check", "-o", str(tmp_path / "off.csv")])
    assert r.exit_code == 0, r.output
    assert "gap check" not in r.output
    off = read_trajectory(tmp_path / "off.csv")
    assert "gap_sigma_scale" not in off.meta
    assert (on.sigma_p >= off.sigma_p - 1e-9).all() and (on.sigma_p > off.sigma_p + 1e-6).any()
