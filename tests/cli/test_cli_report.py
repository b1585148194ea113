"""CLI: report, solve --report/--json, stats/inspect --json, -q/-v after the command, demo and simulate folders."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pytest
from click.testing import CliRunner

from _data import require_data
from fgnav.cli.main import cli, hoist_verbosity


@pytest.fixture(scope="module")
def solved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 130 s simulation solved with combined (trajectory traj.csv beside flight/, rig.yaml, truth.csv)."""
    out = tmp_path_factory.mktemp("sim")
    runner = CliRunner()
    r = runner.invoke(cli, ["simulate", "paper", str(out), "--duration-s", "130", "--seed", "8"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(cli, ["solve", str(out / "flight"), "--rig", str(out / "rig.yaml"), "-o", str(out / "traj.csv")])
    assert r.exit_code == 0, r.output
    return out


def test_hoist_verbosity() -> None:
    assert hoist_verbosity(["solve", "F", "-q", "--rig", "R"]) == ["-q", "solve", "F", "--rig", "R"]
    assert hoist_verbosity(["stats", "-vv", "T", "--", "-v"]) == ["-vv", "stats", "T", "--", "-v"]


def test_report_command_json_and_files(solved: Path, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    args = ["report", str(solved / "traj.csv"), "--flight", str(solved / "flight"), "--rig", str(solved / "rig.yaml")]
    r = CliRunner().invoke(cli, [*args, "--truth", str(solved / "truth.csv"), "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["verdict"] in ("ok", "check", "fail") and doc["truth"]["statistics"]["mean"]["E"] < 0.5
    assert json.loads((out / "qc.json").read_text(encoding="utf-8")) == doc
    assert (out / "index.html").stat().st_size > 100_000 and (out / "residuals.png").stat().st_size > 10_000
    # the share inside 2 sigma with its sample size, in the JSON and on the page
    verdicts = ("meets", "sigma too small", "sigma too large", "undecided")
    assert doc["truth"]["inside_2sigma_samples"]["verdict"] in verdicts
    assert "id='consistency-samples'" in (out / "index.html").read_text(encoding="utf-8")
    # again without --overwrite: one line, exit 2, report untouched
    before = (out / "qc.json").read_bytes()
    r = CliRunner().invoke(cli, [*args, "-o", str(out)])
    assert r.exit_code == 2 and "rep/index.html: exists; pass --overwrite" in r.output
    assert "load flight" not in r.output  # refused before reading anything
    assert (out / "qc.json").read_bytes() == before
    bad = tmp_path / "qc.yaml"
    bad.write_text("sigma_h_check: 1\n", encoding="utf-8")
    r = CliRunner().invoke(cli, ["report", str(solved / "traj.csv"), "-o", str(tmp_path / "x"), "--qc", str(bad)])
    assert r.exit_code == 2 and "qc.yaml: unknown key(s) ['sigma_h_check']" in r.output


def test_solve_with_report_and_json_quiet_after_the_command(solved: Path, tmp_path: Path) -> None:
    r = CliRunner().invoke(
        cli,
        ["solve", str(solved / "flight"), "--rig", str(solved / "rig.yaml"), "-o", str(tmp_path / "t.csv")]
        + ["--method", "batch", "--report", str(tmp_path / "rep"), "--json", "-q"],
    )
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["method"] == "batch" and doc["report"]["verdict"] in ("ok", "check", "fail")
    assert Path(doc["report"]["qc_json"]).exists() and doc["timings_s"]["total"] > 0
    assert "INFO" not in r.stderr  # -q after the command took effect


def test_verbose_after_the_command_logs_progress_lines(solved: Path, tmp_path: Path) -> None:
    r = CliRunner().invoke(
        cli,
        ["solve", str(solved / "flight"), "--rig", str(solved / "rig.yaml"), "-o", str(tmp_path / "t.csv")]
        + ["--method", "batch", "-vv"],
    )
    assert r.exit_code == 0, r.output
    # not a terminal: plain log lines for the steps (the quick ones at DEBUG, hence -vv)
    assert "DEBUG fgnav.progress: marginals: started (" in r.stderr
    assert "fgnav.progress: preintegration: done" in r.stderr
    assert "fgnav.progress: marginals: done, " in r.stderr and " nodes in " in r.stderr
    assert "fgnav.progress: export: done" in r.stderr


def test_stats_json(solved: Path) -> None:
    r = CliRunner().invoke(cli, ["stats", str(solved / "traj.csv"), "--truth", str(solved / "truth.csv"), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    rows = doc["separation"]["traj (combined)"]
    assert {(x["quantity"], x["subset"]) for x in rows} >= {("position", "all"), ("attitude", "gnss")}
    mean = [x for x in doc["table4"] if x["algorithm"] == "traj (combined)" and x["statistic"] == "mean"][0]
    assert 0 < mean["E"] < 0.5 and doc["inside_2sigma"]["traj (combined)"]["E"] > 0.7


def test_inspect_json() -> None:
    log = require_data("pyulog", "sample_log_small.ulg")
    r = CliRunner().invoke(cli, ["inspect", str(log), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["format"] == "px4-ulog" and doc["streams"]["imu"]
    imu = [t for t in doc["topics"] if t["role"] == "imu"][0]
    assert imu["count"] > 100 and imu["rate_hz"] > 10


def test_simulate_refuses_a_non_empty_folder(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("keep me", encoding="utf-8")
    r = CliRunner().invoke(cli, ["simulate", "paper", str(tmp_path), "--duration-s", "130"])
    assert r.exit_code == 2 and "folder is not empty; pass --overwrite" in r.output
    assert not (tmp_path / "flight").exists()
    r = CliRunner().invoke(cli, ["simulate", "allan", str(tmp_path), "--duration-s", "10"])
    assert r.exit_code == 2 and "not empty" in r.output
    assert (tmp_path / "notes.txt").read_text(encoding="utf-8") == "keep me"


def test_demo_removes_its_temporary_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    r = CliRunner().invoke(cli, ["demo", "--duration-s", "130", "--seed", "3"])
    assert r.exit_code == 0, r.output
    assert "Table 4" in r.output and "the temporary folder is removed" in r.output
    assert list(tmp_path.iterdir()) == []
