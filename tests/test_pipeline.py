"""fgnav batch: flights from folders, globs and manifests; Dask LocalCluster runs; failures isolated."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from fgnav.cli.main import cli
from fgnav.errors import ReportError
from fgnav.io import read_trajectory
from fgnav.pipeline import PipelineOptions, find_flights, read_manifest, run_batch
from fgnav.sim.paper import PaperScenario, simulate_paper_flight, write_simulation


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """flights/f1, f2 (fgnav simulate layout) and flights/broken (a bad IMU value in row 7)."""
    root = tmp_path_factory.mktemp("flights")
    for i, seed in ((1, 31), (2, 32)):
        write_simulation(simulate_paper_flight(PaperScenario(seed=seed, duration_s=130.0)), root / f"f{i}")
    bad = root / "broken"
    shutil.copytree(root / "f1", bad)
    imu = bad / "flight" / "imu.csv"
    lines = imu.read_text(encoding="utf-8").splitlines(keepends=True)
    lines[6] = "abc" + lines[6][lines[6].index(",") :]
    imu.write_text("".join(lines), encoding="utf-8")
    return root


def test_find_flights_folder_glob_and_manifest(flights: Path, tmp_path: Path) -> None:
    jobs = find_flights([flights])
    assert [j.name for j in jobs] == ["broken", "f1", "f2"]
    assert all(j.rig.name == "rig.yaml" and j.truth is not None for j in jobs)
    assert [j.name for j in find_flights([str(flights / "f*")])] == ["f1", "f2"]
    # the same flight twice gets unique names
    assert [j.name for j in find_flights([flights / "f1", flights / "f1"])] == ["f1", "f1_2"]
    man = tmp_path / "manifest.csv"
    rel = Path(os.path.relpath(flights, tmp_path))  # relative to the manifest's folder
    man.write_text(
        "# flights of the day\nname,flight,rig\n"
        f"morning,{rel}/f1/flight,{rel}/f1/rig.yaml\nevening,{flights}/f2/flight,\n",
        encoding="utf-8",
    )
    jobs = find_flights([man], rig=flights / "f2" / "rig.yaml")
    assert [(j.name, j.flight.name, j.rig.parent.name) for j in jobs] == [
        ("morning", "flight", "f1"),
        ("evening", "flight", "f2"),
    ]
    man.write_text("flight,rig\nnowhere/flight,\n", encoding="utf-8")
    with pytest.raises(ReportError, match=r"manifest.csv: row 2 column 'flight': nowhere/flight does not exist"):
        read_manifest(man, rig=flights / "f1" / "rig.yaml")
    with pytest.raises(ReportError, match="no such file or folder"):
        find_flights([str(tmp_path / "none*")])


def _rows(path: Path) -> dict[str, dict[str, str]]:
    with open(path, encoding="utf-8", newline="") as fh:
        return {r["name"]: r for r in csv.DictReader(fh)}


def test_local_cluster_run_isolates_the_failing_flight(flights: Path, tmp_path: Path) -> None:
    jobs = find_flights([flights])
    seen = []
    res = run_batch(jobs, tmp_path / "out", options=PipelineOptions(), workers=2, on_done=seen.append)
    assert res.scheduler.startswith("tcp://127.0.0.1:") and sorted(o.name for o in seen) == ["broken", "f1", "f2"]
    rows = _rows(res.summary_csv)
    assert (
        rows["broken"]["status"] == "failed"
        and "imu.csv: row 7 column 't': expected a number" in rows["broken"]["error"]
    )
    for name in ("f1", "f2"):
        r = rows[name]
        assert r["status"] == "ok" and r["verdict"] in ("ok", "check", "fail")
        tr = read_trajectory(r["trajectory"])
        assert tr.meta["method"] == "combined" and "sep_std_e" in tr.extra
        qc = json.loads(Path(r["qc_json"]).read_text(encoding="utf-8"))
        assert (
            qc["verdict"] == r["verdict"] and abs(float(r["max_sigma_h_m"]) - qc["sigma"]["horizontal_m"]["max"]) < 1e-4
        )
        assert Path(r["report"]).name == "index.html" and (Path(r["report"]).parent / "map.png").stat().st_size > 0
        # the passes' own log lines reach the flight's log (the window's summary line, INFO whatever
        # the pass's duration; its progress "done" line is DEBUG for steps under 1 s)
        assert re.search(r"forward pass: \d+ keyframes, \d+ steps", Path(r["log"]).read_text(encoding="utf-8"))
    doc = json.loads(res.summary_json.read_text(encoding="utf-8"))
    assert doc["flights"] == 3 and doc["failed"] == 1 and len(doc["results"]) == 3
    # outputs exist now: a second run refuses to start
    with pytest.raises(FileExistsError):
        run_batch(jobs, tmp_path / "out", options=PipelineOptions(), workers=2)


def test_existing_scheduler_runs_the_same_tasks(flights: Path, tmp_path: Path) -> None:
    from dask.distributed import LocalCluster

    jobs = find_flights([flights / "f1", flights / "f2"])
    opts = PipelineOptions(method="batch", report=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster:
        res = run_batch(jobs, tmp_path / "out", options=opts, scheduler=cluster.scheduler_address)
    assert res.scheduler == cluster.scheduler_address and res.failed == 0
    seq = run_batch(jobs, tmp_path / "seq", options=opts, sequential=True)
    for a, b in zip(res.outcomes, seq.outcomes, strict=True):
        assert a.verdict == b.verdict and a.epochs == b.epochs
        assert a.max_sigma_h_m == pytest.approx(b.max_sigma_h_m, rel=1e-9)  # same task, same numbers
        assert a.report is None and Path(a.qc_json).exists()
        assert a.worker.startswith("tcp://127.0.0.1:") and b.worker == ""
        assert 0 < a.cpu_seconds < 1.5 * a.seconds + 1 and 0 < b.cpu_seconds


def test_cli_batch_exit_code_and_summary(flights: Path, tmp_path: Path) -> None:
    out = tmp_path / "cli"
    r = CliRunner().invoke(
        cli,
        ["batch", str(flights / "f1"), str(flights / "broken"), "-o", str(out), "--sequential"]
        + ["--no-report", "--method", "batch", "--json", "-q"],
    )
    assert r.exit_code == 3, r.output
    doc = json.loads(r.stdout)
    assert doc["failed"] == 1 and {x["name"]: x["status"] for x in doc["results"]} == {"f1": "ok", "broken": "failed"}
    r = CliRunner().invoke(cli, ["batch", str(flights / "f1"), "-o", str(out), "--sequential"])
    assert r.exit_code == 2 and "exists; pass --overwrite" in r.output
