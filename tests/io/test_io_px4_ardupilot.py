# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""PX4 ULog and ArduPilot DataFlash: the real logs, checked against pyulog and pymavlink reads."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from fgnav.errors import LogFormatError
from fgnav.io import ImportOptions, Role, inspect_log, read_log

ULOGS = {  # file: has GNSS
    "pyulog/sample_log_small.ulg": True,
    "foxglove_mcap/test_ulog.ulg": True,
    "roboto_px4_actions/test.ulg": True,
    "pyulog/sample.ulg": False,
    "pyulog/sample_appended_multiple.ulg": False,
}


@pytest.mark.parametrize("rel", list(ULOGS))
def test_ulog_matches_pyulog(data: Path, rel: str) -> None:
    from pyulog import ULog

    u = ULog(str(data / rel), ["sensor_combined", "vehicle_gps_position"])
    sc = u.get_dataset("sensor_combined").data
    f = read_log(data / rel)
    # at most a few exact duplicates or repeated stamps may be dropped
    n = len(np.unique(sc["timestamp"]))
    assert len(f.imu) == n
    ts = np.unique(sc["timestamp"])
    np.testing.assert_allclose(f.imu["t"], (ts * 1000 - f.meta["time_base"]["origin_ns"]) / 1e9, atol=1e-9)
    _, first = np.unique(sc["timestamp"], return_index=True)
    # FRD -> FLU: x kept, y and z negated
    np.testing.assert_allclose(f.imu["ax"], sc["accelerometer_m_s2[0]"][first], rtol=1e-6)
    np.testing.assert_allclose(f.imu["ay"], -sc["accelerometer_m_s2[1]"][first], rtol=1e-6)
    np.testing.assert_allclose(f.imu["wz"], -sc["gyro_rad[2]"][first], rtol=1e-6)
    assert f.imu["az"].median() > 8.5  # level vehicle: +g on FLU z
    assert f.meta["time_base"]["scale"] == "px4-boot"
    assert f.meta["imu_stamp"] == "interval_end" and f.typed().imu.stamp.value == "interval_end"
    if ULOGS[rel]:
        gp = u.get_dataset("vehicle_gps_position").data
        ok = gp["fix_type"] >= 3
        assert len(f.gnss) == int(ok.sum())
        np.testing.assert_allclose(f.gnss["lat"], gp["lat"][ok] * 1e-7)
        np.testing.assert_allclose(f.gnss["h"], gp["alt_ellipsoid"][ok] * 1e-3)
        np.testing.assert_allclose(f.gnss["vu"], -gp["vel_d_m_s"][ok], rtol=1e-6)
        np.testing.assert_allclose(f.gnss["std_e"], gp["eph"][ok], rtol=1e-6)
    else:
        assert f.gnss is None


def test_ulog_small_rates_and_span(data: Path) -> None:
    s = inspect_log(data / "pyulog/sample_log_small.ulg")
    t = {x.name: x for x in s.topics}
    assert t["sensor_combined"].count == 1298 and t["sensor_combined"].rate_hz == pytest.approx(200, rel=0.02)
    assert t["vehicle_gps_position"].count == 32 and t["vehicle_gps_position"].rate_hz == pytest.approx(5, rel=0.05)
    assert s.streams == {"imu": "sensor_combined", "gnss": "vehicle_gps_position"}
    # the data cover about 6.5 s although the header span is 1174 s
    assert t["sensor_combined"].end_s - t["sensor_combined"].start_s == pytest.approx(6.5, abs=0.1)


def test_ulog_vehicle_imu_increments(data: Path) -> None:
    from pyulog import ULog

    f = read_log(data / "foxglove_mcap/test_ulog.ulg", ImportOptions(topics={Role.IMU: "vehicle_imu"}))
    d = ULog(str(data / "foxglove_mcap/test_ulog.ulg"), ["vehicle_imu"]).get_dataset("vehicle_imu").data
    np.testing.assert_allclose(f.imu["az"], -d["delta_velocity[2]"] / (d["delta_velocity_dt"] * 1e-6), rtol=1e-6)
    assert f.imu["az"].mean() == pytest.approx(9.8, abs=0.3)


def test_ulog_bad_files(tmp_path: Path, data: Path) -> None:
    raw = (data / "foxglove_mcap/test_ulog.ulg").read_bytes()
    junk = tmp_path / "junk.ulg"
    junk.write_bytes(b"not a ulog" * 20)
    with pytest.raises(LogFormatError, match=r"junk\.ulg: not a readable ULog file"):
        read_log(junk)
    bad = bytearray(raw)
    rng = np.random.default_rng(4)
    bad[len(raw) // 2 : len(raw) // 2 + 2000] = rng.integers(0, 256, 2000, dtype=np.uint8).tobytes()
    corrupt = tmp_path / "corrupt.ulg"
    corrupt.write_bytes(bytes(bad))
    with pytest.raises(LogFormatError, match=r"corrupt\.ulg: the ULog file is corrupt"):
        read_log(corrupt)
    f = read_log(corrupt, ImportOptions(allow_partial=True))
    assert f.meta["partial"] and len(f.imu) > 100


def _mav(path: Path, types: list[str]) -> dict[str, list[dict]]:
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(path))
    out: dict[str, list[dict]] = {t: [] for t in types}
    while (msg := m.recv_match(type=types)) is not None:
        out[msg.get_type()].append(msg.to_dict())
    return out


def test_dataflash_matches_pymavlink(data: Path) -> None:
    path = data / "uob_mav_log_data_science/2023-07-06_10-12-18.bin"
    ref = _mav(path, ["IMU", "GPS", "GPA"])
    imu0 = [r for r in ref["IMU"] if r["I"] == 0]
    f = read_log(path)
    assert len(ref["IMU"]) == 7350 and len(f.imu) == len(imu0) == 2450
    np.testing.assert_allclose(f.imu["az"], [-r["AccZ"] for r in imu0], rtol=1e-6)
    np.testing.assert_allclose(f.imu["wy"], [-r["GyrY"] for r in imu0], rtol=1e-6)
    rate = (len(f.imu) - 1) / (f.imu["t"].iloc[-1] - f.imu["t"].iloc[0])
    assert rate == pytest.approx(25.0, rel=0.02)
    assert len(f.gnss) == 490
    und = np.array([r["Und"] for r in ref["GPA"]])
    np.testing.assert_allclose(f.gnss["h"], np.array([r["Alt"] for r in ref["GPS"]]) - und, rtol=1e-9)
    np.testing.assert_allclose(f.gnss["std_u"], [r["VAcc"] for r in ref["GPA"]], rtol=1e-6)
    span = f.gnss["t"].iloc[-1] - f.gnss["t"].iloc[0]
    assert span == pytest.approx(97.8, abs=0.3)
    assert f.meta["gpst_minus_boot_s"] > 1e9
    assert f.meta["imu_stamp"] == "instantaneous" and f.typed().imu.stamp.value == "instantaneous"


def test_dataflash_second_instance_and_truncated_log(data: Path) -> None:
    path = data / "pymavlink/test.BIN"  # 64 KiB: truncated, the last record may be partial
    assert path.stat().st_size == 65536
    f = read_log(path)
    g = read_log(path, ImportOptions(imu_instance=1))
    ref = _mav(path, ["IMU", "IMU2"])
    assert len(f.imu) == len(ref["IMU"]) == 45 and len(g.imu) == len(ref["IMU2"])
    np.testing.assert_allclose(g.imu["ax"], [r["AccX"] for r in ref["IMU2"]], rtol=1e-6)
    assert "NOT ellipsoidal" in " ".join(f.meta["streams"]["gnss"]["steps"])
    assert len(f.gnss) == 5


def test_dataflash_bad_file(tmp_path: Path) -> None:
    junk = tmp_path / "junk.bin"
    junk.write_bytes(os.urandom(4096))
    with pytest.raises(LogFormatError, match=r"junk\.bin"):
        read_log(junk)


def test_dataflash_damaged_att_fmt_is_dropped_with_a_warning(data: Path, tmp_path: Path) -> None:
    # a renamed column of the ATT FMT record: ATT dropped with a warning naming it (was dropped silently)
    raw = (data / "uob_mav_log_data_science/2023-07-06_10-12-18.bin").read_bytes()
    off = raw.find(b"\xa3\x95\x80")  # the FMT records, until the one of ATT
    while raw[off + 5 : off + 9] != b"ATT\x00":
        off = raw.find(b"\xa3\x95\x80", off + 1)
    cols = raw[off + 25 : off + 89]
    assert b",Roll," in cols
    path = tmp_path / "att.bin"
    path.write_bytes(raw[: off + 25] + cols.replace(b",Roll,", b",Rolx,") + raw[off + 89 :])
    full, f = read_log(data / "uob_mav_log_data_science/2023-07-06_10-12-18.bin"), read_log(path)
    assert full.attitude is not None and f.attitude is None
    assert any("message ATT: field Roll missing" in w and "records not used" in w for w in f.meta["warnings"])
    assert len(f.imu) == len(full.imu) and len(f.gnss) == len(full.gnss)
