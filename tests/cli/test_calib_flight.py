"""``fgnav calib time`` and ``fgnav calib refine`` on simulated flights written to disk."""

from __future__ import annotations

from pathlib import Path

import yaml
from click.testing import CliRunner

from fgnav.cli.main import cli
from fgnav.rig import load_rig
from fgnav.sim.paper import PaperScenario, simulate_paper_flight, write_simulation


def test_time_command_writes_the_offsets_with_backup(tmp_path: Path) -> None:
    sc = PaperScenario(seed=4, duration_s=240.0, clock_offsets_s=(("laser1", 0.15), ("radar1", -0.1)))
    paths = write_simulation(simulate_paper_flight(sc), tmp_path)
    before = paths["rig"].read_text()
    r = CliRunner().invoke(cli, ["calib", "time", str(paths["flight"]), "--rig", str(paths["rig"]), "--yes"])
    assert r.exit_code == 0, r.output
    assert "laser1" in r.output and "as an IMU offset" in r.output and "wrote" in r.output
    new = load_rig(paths["rig"])
    # relative to the GNSS (the common shift against this noisy IMU is known to ~10 ms only)
    rel_l = new.station("laser1").time_offset_s - new.gnss.time_offset_s
    rel_r = new.station("radar1").time_offset_s - new.gnss.time_offset_s
    assert abs(rel_l - 0.15) < 0.005 and abs(rel_r + 0.1) < 0.01, r.output
    assert "time_offsets" in new.calibration
    assert (tmp_path / "rig.yaml.bak").read_text() == before


def test_time_into_imu_and_refine_dry_run(tmp_path: Path) -> None:
    sc = PaperScenario(seed=5, duration_s=200.0, clock_offsets_s=(("gnss", 0.1),), radar=False)
    paths = write_simulation(simulate_paper_flight(sc), tmp_path, leftovers_seed=1)
    r = CliRunner().invoke(
        cli, ["calib", "time", str(paths["flight"]), "--rig", str(paths["rig"]), "--yes", "--into-imu"]
    )
    assert r.exit_code == 0, r.output
    new = load_rig(paths["rig"])
    assert new.gnss.time_offset_s == 0.0 and new.imu.time_offset_s < -0.05  # GNSS late by 0.1 s = IMU early
    assert abs(new.station("laser1").time_offset_s - new.imu.time_offset_s) < 0.03
    # the simulator's own rig declares no calibration sigma: nothing to refine, one clear line
    r = CliRunner().invoke(cli, ["calib", "refine", str(paths["flight"]), "--rig", str(paths["rig"]), "--dry-run"])
    assert r.exit_code != 0 and "bias_sigma" in r.output and "Traceback" not in r.output, r.output
    left = paths["rig_leftovers"]
    text = left.read_text()
    r = CliRunner().invoke(cli, ["calib", "refine", str(paths["flight"]), "--rig", str(left), "--dry-run"])
    assert r.exit_code == 0, r.output
    assert "laser1" in r.output and "range bias" in r.output
    assert left.read_text() == text  # dry run: nothing written
    assert "flight_refine" not in yaml.safe_load(text)["calibration"]


def test_time_refuses_a_drift_moved_into_the_imu(tmp_path: Path) -> None:
    sc = PaperScenario(seed=5, duration_s=120.0, radar=False)
    paths = write_simulation(simulate_paper_flight(sc), tmp_path)
    before = paths["rig"].read_text()
    args = ["calib", "time", str(paths["flight"]), "--rig", str(paths["rig"]), "--yes", "--drift", "--into-imu"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 2 and "a drift stays with its sensor" in r.output and "Traceback" not in r.output
    assert paths["rig"].read_text() == before
