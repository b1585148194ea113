"""``fgnav solve`` prints the solver's diagnostics as sentences with rounded numbers, not Python reprs."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from fgnav.cli.main import cli
from fgnav.cli.summary import diagnostic_lines, fmt_value
from fgnav.sim.paper import PaperScenario, simulate_paper_flight, write_simulation

REPR = re.compile(r"\{'|\['|\d\.\d{6,}|array\(")
"""A dict or list repr, a float printed to full precision, a numpy array."""


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("summary")
    sim = simulate_paper_flight(PaperScenario(duration_s=120.0, seed=4, gnss_outages=((60.0, 10.0),)))
    paths = write_simulation(sim, tmp / "sim")
    return paths["flight"], paths["rig"]


@pytest.mark.parametrize("method", ["combined", "batch", "ekf"])
def test_solve_summary_reads_as_sentences(tmp_path: Path, flight: tuple[Path, Path], method: str) -> None:
    fl, rig = flight
    r = CliRunner().invoke(
        cli, ["-q", "solve", str(fl), "--rig", str(rig), "--method", method, "-o", str(tmp_path / "t.csv")]
    )
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert lines[0].startswith(f"{method}: ") and " epochs " in lines[0]
    body = lines[1:]
    assert body and all(x.startswith("  ") for x in body), r.output
    bad = [x for x in body if REPR.search(x)]
    assert not bad, bad
    text = "\n".join(body)
    noise = r"noise scale \(sigma multipliers from the data\): gnss_pos=\d\.\d\d.* \(\d+ solves?\)$"
    assert re.search(noise, text, re.M), text
    assert "not settled" not in text  # the estimation converges on this flight
    if method == "combined":
        for name in ("forward", "backward"):
            m = re.search(rf"^  {name} pass: (\d+) keyframes, (\d+) windows, (\d+) LM iterations", text, re.M)
            assert m is not None, text
            assert int(m.group(1)) > 100 and int(m.group(2)) >= 2 and int(m.group(3)) >= int(m.group(2)), m.groups()
        assert "separation check: " in text
    elif method == "batch":
        pattern = r"^  batch: \d+ keyframes, \d+( \+ \d+ \(second stage\))? LM iterations \(converged\)"
        assert re.search(pattern, text, re.M), text
    else:
        m = re.search(r"^  ekf: (\d+) epochs.*used: gnss_pos (\d+)", text, re.M)
        assert m is not None, text
        assert int(m.group(2)) > 0 and "laser1_range" in text and "radar1_angles" in text


def test_diagnostic_lines_round_and_name_what_went_wrong() -> None:
    diag = {
        "forward": {
            "direction": "forward",
            "nodes": 300,
            "steps": 8,
            "iterations": 31,
            "zupt_nodes": 0,
            "windows_not_converged": {"max_iterations": 2},
            "reinitialized": ["10.0-22.0 s: positions from the fixes (bad fraction 0.61 -> 0.10)"],
            "inconsistent_nodes": 12,
            "range_removed": 3,
        },
        "separation_flagged": 0,
        "noise_scale": {"gnss_pos": 1.2345678},  # printed on its own line by the CLI
        "some_new_figure": 0.123456789,
        "some_new_flags": {"a": True, "b": 2.0},
        "forward_trajectory": object(),  # not for people
    }
    lines = diagnostic_lines(diag)
    fwd = next(x for x in lines if x.startswith("forward pass:"))
    assert fwd.startswith("forward pass: 300 keyframes, 8 windows, 31 LM iterations")
    assert "windows not converged: 2 max iterations" in fwd
    assert "re-initialized at 10.0-22.0 s: positions from the fixes" in fwd
    assert "12 keyframes from windows inconsistent with the data" in fwd
    assert "3 station ranges removed" in fwd and "zero-velocity" not in fwd  # zero counts left out
    assert "separation check: the passes agree within their sigmas" in lines
    assert "some_new_figure: 0.1235" in lines and "some_new_flags: a yes, b 2" in lines
    assert not any("noise_scale" in x or "trajectory" in x for x in lines)
    assert fmt_value(float("nan")) == "nan" and fmt_value([1, 2.5]) == "1; 2.5" and fmt_value({}) == "none"


def test_repeated_info_lines_are_shown_once_and_warnings_always() -> None:
    """The CLI's log filter: the alignment line of every re-solve once, every warning each time."""
    import io
    import logging

    from fgnav.cli.main import RepeatedInfoFilter

    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    handler.addFilter(RepeatedInfoFilter())
    log = logging.getLogger("fgnav.test_repeated_info")
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
    try:
        for _ in range(8):
            log.info("alignment: roll/pitch from log attitude (1-sigma %.2f deg)", 1.0)
        log.info("alignment: roll/pitch from log attitude (1-sigma %.2f deg)", 1.02)
        for _ in range(3):
            log.warning("noise scale: gyro at the bound x50")
    finally:
        log.removeHandler(handler)
    lines = stream.getvalue().splitlines()
    assert lines.count("alignment: roll/pitch from log attitude (1-sigma 1.00 deg)") == 1
    assert lines.count("alignment: roll/pitch from log attitude (1-sigma 1.02 deg)") == 1
    assert lines.count("noise scale: gyro at the bound x50") == 3


def test_solve_says_when_the_noise_estimation_did_not_settle(tmp_path: Path, shared_data: Path) -> None:
    """The ArduCopter log: its 25 Hz IMU samples push the accelerometer and gyro factors to the
    bound over the six solves, the last of them still moving; the noise line says so."""
    log = shared_data / "uob_mav_log_data_science" / "2023-07-06_10-12-18.bin"
    rig = Path(__file__).parents[2] / "examples" / "rigs" / "ardupilot_cubeorange.yaml"
    r = CliRunner().invoke(
        cli, ["-q", "solve", str(log), "--rig", str(rig), "--method", "batch", "-o", str(tmp_path / "t.csv")]
    )
    assert r.exit_code == 0, r.output
    line = next(x for x in r.output.splitlines() if x.startswith("  noise scale"))
    assert re.search(r"\(\d+ solves; not settled: a factor still moved at the last solve\)$", line), line
