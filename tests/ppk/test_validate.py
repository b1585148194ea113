"""One-line errors that name the fix, at the solvers' entry (issue 8).

A correct simulated multirotor flight is broken in one way at a time as a user's flight folder
would be (units, clocks, origin, length) and solved from the CLI; the correct one solves.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from fgnav.cli.main import cli
from fgnav.errors import SolverError
from fgnav.io.flight import Flight, write_flight_csv
from fgnav.ppk import solve
from fgnav.ppk.validate import check_inputs, solver_failure
from fgnav.rig import save_rig
from fgnav.sim.multirotor import MultirotorNoise, in_air_flight, takeoff_flight, truncate


@pytest.fixture(scope="module")
def mf():  # type: ignore[no-untyped-def]
    return in_air_flight(2, speed=4.0, crab_deg=20.0, duration_s=30.0)


@pytest.fixture(scope="module")
def rest_first():  # type: ignore[no-untyped-def]
    """10 s at rest, then the climb, with a MEMS gyro's 0.5 deg/s raw bias: where the gyro unit shows at rest."""
    return takeoff_flight(2, duration_s=30.0, noise=MultirotorNoise(gyro_bias=0.5 * math.pi / 180.0))


def _broken(mf, what: str, rest_first=None):  # type: ignore[no-untyped-def]
    if what == "gyro_deg" and rest_first is not None:
        mf = rest_first
    imu, gnss, rig = mf.flight.imu.copy(), mf.flight.gnss.copy(), mf.rig
    if what == "accel_g":
        imu[["ax", "ay", "az"]] /= 9.80665
    elif what == "no_gravity":
        imu["az"] -= 9.80665
    elif what == "gyro_deg":
        imu[["wx", "wy", "wz"]] *= 180.0 / math.pi
    elif what == "latlon_rad":
        gnss[["lat", "lon"]] = np.radians(gnss[["lat", "lon"]])
    elif what == "gnss_ms":
        gnss["t"] *= 1000.0
    elif what == "no_overlap":
        gnss["t"] += 1000.0
    elif what == "origin":
        rig = dataclasses.replace(rig, origin=(43.8, 125.3, 220.0))  # the template's origin (China)
    elif what == "short":
        return truncate(mf.flight, 1.0), rig
    return Flight(imu=imu, gnss=gnss, meta=dict(mf.flight.meta)), rig


CASES = {
    "accel_g": "in g, not m/s^2",
    "no_gravity": "gravity is missing",
    "gyro_deg": "deg/s, not rad/s",
    "latlon_rad": "lat/lon in radians",
    "gnss_ms": "milliseconds",
    "no_overlap": "do not overlap",
    "origin": "km from the first GNSS fix",
    "short": "log too short to align",
}


@pytest.mark.parametrize("what", list(CASES))
def test_broken_flight_is_one_line_naming_the_fix(mf, rest_first, what: str) -> None:  # type: ignore[no-untyped-def]
    flight, rig = _broken(mf, what, rest_first)
    with pytest.raises(SolverError, match=re.escape(CASES[what])) as err:
        check_inputs(flight.typed(), rig)
    assert "\n" not in str(err.value)


def test_correct_flight_passes(mf, rest_first) -> None:  # type: ignore[no-untyped-def]
    check_inputs(mf.flight.typed(), mf.rig)  # no error on the flights as simulated
    check_inputs(rest_first.flight.typed(), rest_first.rig)


def test_real_logs_pass(shared_data: Path) -> None:
    """The checks accept the real logs (a multirotor's thrust in flight is not gravity)."""
    from fgnav.io import load_flight
    from fgnav.rig import load_rig

    rigs = Path(__file__).resolve().parents[2] / "examples" / "rigs"
    for log, rig in (
        ("uob_mav_log_data_science/2023-07-06_10-12-18.bin", "ardupilot_cubeorange.yaml"),
        ("robot_localization/test1.bag", "husky_robot_localization.yaml"),
        ("pyulog/sample_log_small.ulg", "px4_cubeorange_vtol.yaml"),
    ):
        check_inputs(load_flight(shared_data / log).typed(), load_rig(rigs / rig))


def test_hover_is_not_rest_for_the_gyro_unit_check(shared_data: Path) -> None:
    """The ArduCopter log with its GNSS 64 ms earlier (as ``fgnav calib time`` moves it): its hover
    epochs slower than 0.3 m/s are not at rest (the gyro check read them so: ratio 7, 'deg/s')."""
    from fgnav.io import load_flight
    from fgnav.rig import load_rig

    rigs = Path(__file__).resolve().parents[2] / "examples" / "rigs"
    rig = load_rig(rigs / "ardupilot_cubeorange.yaml")
    rig = dataclasses.replace(rig, gnss=dataclasses.replace(rig.gnss, time_offset_s=-0.064))
    check_inputs(load_flight(shared_data / "uob_mav_log_data_science/2023-07-06_10-12-18.bin").typed(), rig)


@pytest.mark.parametrize("what", ["accel_g", "gyro_deg", "gnss_ms", "origin", "short"])
def test_cli_exits_2_with_one_line(mf, rest_first, what: str, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    flight, rig = _broken(mf, what, rest_first)
    folder = tmp_path / "flight"
    write_flight_csv(flight, folder)
    rig_path = save_rig(rig, tmp_path / "rig.yaml")
    r = CliRunner().invoke(
        cli, ["solve", str(folder), "--rig", str(rig_path), "--method", "batch", "-o", str(tmp_path / "t.csv")]
    )
    assert r.exit_code == 2, r.output
    lines = [x for x in r.output.strip().splitlines() if x.startswith("fgnav: error:")]
    assert len(lines) == 1 and "Traceback" not in r.output


def test_api_raises_solver_error_for_every_method(mf, rest_first) -> None:  # type: ignore[no-untyped-def]
    flight, rig = _broken(mf, "gyro_deg", rest_first)
    for method in ("batch", "ekf", "combined"):
        with pytest.raises(SolverError, match="deg/s"):
            solve(flight, rig, method=method)


def test_indeterminate_system_names_state_and_epoch() -> None:
    msg = (
        "\nIndeterminate linear system detected while working near variable\n"
        "7061644215716939449 (Symbol: b12).\n\nThrown when a linear system is ill-posed."
    )
    err = solver_failure(RuntimeError(msg), "batch", np.arange(20) * 0.5)
    assert "IMU biases of node 12 at t=6.00 s" in str(err) and "\n" not in str(err)
    other = solver_failure(np.linalg.LinAlgError("Singular matrix\nmore"), "ekf")
    assert str(other).startswith("ekf: LinAlgError: Singular matrix") and "\n" not in str(other)
