"""``fgnav solve`` names a sensor clock offset it found, writes it to the header, and can be told not to."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from fgnav.cli.main import cli
from fgnav.sim.paper import PaperScenario, simulate_paper_flight, write_simulation


def test_solve_reports_and_switches_the_automatic_time_offset(tmp_path: Path) -> None:
    sc = PaperScenario(seed=2024, duration_s=300.0, clock_offsets_s=(("laser1", -0.02), ("radar1", -0.1)))
    paths = write_simulation(simulate_paper_flight(sc), tmp_path / "sim")
    base = ["solve", str(paths["flight"]), "--rig", str(paths["rig"]), "--method", "batch"]
    r = CliRunner().invoke(cli, [*base, "-o", str(tmp_path / "on.csv")])
    assert r.exit_code == 0, r.output
    line = next(x for x in r.output.splitlines() if "clock offset radar1" in x)
    ms = float(line.split(":")[1].split("+-")[0])
    assert -130 < ms < -70 and "applied" in line, r.output
    head = (tmp_path / "on.csv").read_text().split("\n", 60)
    assert any("clock_offsets" in x and "radar1" in x for x in head[:60])
    r = CliRunner().invoke(cli, [*base, "--no-auto-time-offset", "-o", str(tmp_path / "off.csv")])
    assert r.exit_code == 0, r.output
    assert "clock offset" not in r.output
    assert "clock_offsets" not in (tmp_path / "off.csv").read_text()[:20000]
