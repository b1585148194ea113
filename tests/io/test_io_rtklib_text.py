# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""RTKLIB .pos/.tag, the KITTI and quadrotor text files, CSV column maps and the i2Nav formats."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fgnav.errors import LogFormatError
from fgnav.io import AccelUnit, GyroUnit, ImportOptions, inspect_log, read_log
from fgnav.io.text import read_i2nav_truth

DRIVE = "rtklibexplorer_GNSS_IMU/drive_0708"


def _pos_rows(path: Path) -> list[list[str]]:
    return [ln.split() for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("%")]


def test_rtklib_drive(data: Path) -> None:
    d = data / DRIVE
    f = read_log(d / "imu_1934.csv", extra=[d / "gnss_1934_sf.pos"])
    lines = (d / "imu_1934.csv").read_text().splitlines()
    assert len(f.imu) == len(lines) - 2 == 54858  # first and last lines skipped as upstream does
    rows = _pos_rows(d / "gnss_1934_sf.pos")
    assert len(f.gnss) == len(rows) == 2197
    q = np.array([float(r[5]) for r in rows])
    assert (f.gnss["q"] == 1).sum() == (q == 1).sum() == 2189 and (f.gnss["q"] == 2).sum() == 8
    np.testing.assert_allclose(f.gnss["lat"], [float(r[2]) for r in rows])
    np.testing.assert_allclose(f.gnss["std_n"], [float(r[7]) for r in rows])
    np.testing.assert_allclose(f.gnss["ve"], [float(r[16]) for r in rows])  # header order vn ve vu
    # time tag: GPST start = time + fraction, end = start + last tick / 1000
    tag = (d / "imu_1934.csv.tag").read_bytes()
    _, time_s, frac = struct.unpack_from("<IId", tag, 60)
    last_tick = struct.unpack_from("<I", tag, len(tag) - 8)[0]
    origin = f.meta["time_base"]["origin_ns"] / 1e9
    assert f.imu["t"].iloc[0] + origin == pytest.approx(time_s + frac, abs=1e-6)
    assert f.imu["t"].iloc[-1] + origin == pytest.approx(time_s + frac + last_tick / 1000, abs=1e-6)
    assert f.meta["time_base"]["scale"] == "gpst"
    # GPST 19:34:18.499 .. 19:43:27.499 for the RTK solution
    assert f.gnss["t"].iloc[-1] - f.gnss["t"].iloc[0] == pytest.approx(549.0, abs=1e-6)
    assert f.imu["t"].iloc[-1] - f.imu["t"].iloc[0] == pytest.approx(548.731, abs=1e-3)
    # g and deg/s converted: the car starts parked, |a| about 9.8 m/s^2; max gyro about 53 deg/s
    acc0 = np.linalg.norm(f.imu[["ax", "ay", "az"]].to_numpy()[:200], axis=1).mean()
    assert acc0 == pytest.approx(9.8, abs=0.25)
    gmax = np.rad2deg(np.abs(f.imu[["wx", "wy", "wz"]].to_numpy()).max())
    assert 45 < gmax < 60
    assert f.gnss["std_n"].between(0.005, 1.0).all()


def test_rtklib_folder_and_walk(data: Path) -> None:
    f = read_log(data / "rtklibexplorer_GNSS_IMU/walk_0827")
    assert len(f.gnss) == len(_pos_rows(data / "rtklibexplorer_GNSS_IMU/walk_0827/gnss_1730_sf.pos")) == 536
    tag = (data / "rtklibexplorer_GNSS_IMU/walk_0827/imu_1730.csv.tag").read_bytes()
    span = struct.unpack_from("<I", tag, len(tag) - 8)[0] / 1000
    assert f.imu["t"].iloc[-1] - f.imu["t"].iloc[0] == pytest.approx(span, abs=1e-6)
    lines = (data / "rtklibexplorer_GNSS_IMU/walk_0827/imu_1730.csv").read_text().splitlines()
    assert len(f.imu) == len(lines) - 2
    assert f.gnss["q"].isin([1, 2]).all()


def test_pos_week_tow_and_utc(tmp_path: Path) -> None:
    hdr = (
        "%  GPST                  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)  "
        "sdne(m)  sdeu(m)  sdun(m) age(s)  ratio\n"
    )
    body = (
        "2370 400000.000   40.0 -105.0  1600.0   1  20  0.0100  0.0200  0.0300  -0.0050  0.0000  0.0040  0.0  9.9\n"
        "2370 400001.000   40.0 -105.0  1600.0   0   0  0.0000  0.0000  0.0000   0.0000  0.0000  0.0000  0.0  0.0\n"
        "2370 400002.000   40.0 -105.0  1600.0   5   8  0.0000  2.0000  3.0000   0.0000  0.0000  0.0000  0.0  0.0\n"
    )
    p = tmp_path / "w.pos"
    p.write_text(hdr + body)
    s = inspect_log(p)
    assert s.time_scale == "gpst" and s.start_s == pytest.approx(315964800 + 2370 * 604800 + 400000.0)
    from fgnav.io.readers import read_raw

    raw = read_raw(p)
    g = raw.streams[0].data
    assert g["cov_ne"].iloc[0] == pytest.approx(-0.000025) and g["cov_un"].iloc[0] == pytest.approx(0.000016)
    assert g["fix_ok"].tolist() == [True, False, True]
    u = tmp_path / "u.pos"
    u.write_text(
        hdr.replace("GPST ", "UTC  ").replace("GPST", "UTC ")
        + "2025/07/08 19:34:00.000 40.0 -105.0 1600.0 1 20 0.01 0.01 0.01 0 0 0 0 0\n"
    )
    raw = read_raw(u)
    ns = raw.streams[0].data["stamp_ns"].iloc[0]
    assert ns == (np.datetime64("2025-07-08T19:34:18", "ns").astype(np.int64))  # + 18 leap seconds


def test_tag_errors(tmp_path: Path, data: Path) -> None:
    d = tmp_path / "d"
    d.mkdir()
    (d / "imu.csv").write_bytes((data / DRIVE / "imu_1934.csv").read_bytes()[:100_000])
    tag = (data / DRIVE / "imu_1934.csv.tag").read_bytes()
    (d / "imu.csv.tag").write_bytes(tag[:70])
    with pytest.raises(LogFormatError, match=r"imu\.csv\.tag: not an RTKLIB time-tag file"):
        read_log(d / "imu.csv")
    (d / "imu.csv.tag").write_bytes(tag[:1003])
    with pytest.raises(LogFormatError, match=r"imu\.csv\.tag: record \d+: torn record"):
        read_log(d / "imu.csv")
    with pytest.raises(LogFormatError, match=r"no RTKLIB column header"):
        (d / "x.pos").write_text("1 2 3\n")
        read_log(d / "x.pos")


def test_kitti_text(data: Path) -> None:
    f = read_log(data / "gtsam_kitti/KittiEquivBiasedImu.txt")
    ref = pd.read_csv(data / "gtsam_kitti/KittiEquivBiasedImu.txt", sep=r"\s+")
    assert len(f.imu) == len(ref) == 46968
    np.testing.assert_allclose(f.imu["t"] + f.meta["time_base"]["origin_ns"] / 1e9, ref["Time"], atol=1e-6)
    np.testing.assert_allclose(f.imu["wz"], ref["omegaZ"])
    assert f.meta["streams"]["imu"]["gaps"]["count"] == 1
    assert f.meta["streams"]["imu"]["gaps"]["largest_s"] == pytest.approx(1.92, abs=0.01)


def test_quadrotor_csv_deg_per_s(data: Path) -> None:
    p = data / "ansfl_quadrotor_mimu/StraightLine/path_1/IMU_1.csv"
    ref = pd.read_csv(p)
    f = read_log(p)
    assert len(f.imu) == len(ref) == 2880
    np.testing.assert_allclose(f.imu["wx"], np.deg2rad(ref["Gyr_X"]))  # detected as deg/s, with a warning
    assert any("look like deg/s" in w for w in f.meta["warnings"])
    g = read_log(p, ImportOptions(gyro_unit=GyroUnit.DEGPS))
    assert not g.meta["warnings"]
    rate = (len(f.imu) - 1) / (f.imu["t"].iloc[-1] - f.imu["t"].iloc[0])
    assert rate == pytest.approx(120, rel=0.01)


def test_csv_column_map_and_units(tmp_path: Path) -> None:
    p = tmp_path / "x.csv"
    n = 500
    tick = 1000 + 10 * np.arange(n)
    pd.DataFrame({"tick_ms": tick, "f1": 0.0, "f2": 0.0, "f3": 1.0, "r1": 0.5, "r2": 0.0, "r3": -0.5}).to_csv(
        p, index=False
    )
    cols = {"t": "tick_ms", "ax": "f1", "ay": "f2", "az": "f3", "wx": "r1", "wy": "r2", "wz": "r3"}
    f = read_log(p, ImportOptions(columns=cols, time_unit_s=1e-3, gyro_unit=GyroUnit.DEGPS))
    assert f.imu["az"].iloc[0] == pytest.approx(9.80665)  # g detected from the static |a|
    assert f.imu["wx"].iloc[0] == pytest.approx(np.deg2rad(0.5))
    assert f.imu["t"].iloc[1] - f.imu["t"].iloc[0] == pytest.approx(0.01)
    with pytest.raises(LogFormatError, match=r"x\.csv: no time column"):
        read_log(p)
    h = read_log(p, ImportOptions(columns=cols, time_unit_s=1e-3, accel_unit=AccelUnit.MPS2))
    assert h.imu["az"].iloc[0] == 1.0 and any("declared in m/s^2" in w for w in h.meta["warnings"])
    bad = tmp_path / "bad.csv"
    bad.write_text("t,ax,ay,az,wx,wy,wz\n0,0,0,9.8,0,0,0\n0.01,0,zero,9.8,0,0,0\n")
    with pytest.raises(LogFormatError, match=r"bad\.csv: row 3 column 'ay': expected a number, found 'zero'"):
        read_log(bad)


def _i2nav_files(tmp_path: Path) -> tuple[Path, Path, Path]:
    sow = 456250.0 + np.arange(1, 2001) * 0.005  # 200 Hz, stamps at the interval end
    w_frd = np.array([0.01, -0.02, 0.03])  # rad/s
    f_frd = np.array([0.1, 0.2, -9.8])  # m/s^2
    dt = np.full(len(sow), 0.005)
    dt[1000:] = 0.01  # a stretch at 100 Hz: increments twice as large, rates the same
    sow = 456250.0 + np.cumsum(dt)
    imu = np.column_stack([sow, np.outer(dt, w_frd), np.outer(dt, f_frd)])
    ip = tmp_path / "ADIS16465.txt"
    np.savetxt(ip, imu, fmt="%.9f")
    gp = tmp_path / "GNSS_RTK.txt"
    g = np.column_stack(
        [
            np.arange(456251.0, 456260.0),
            np.full(9, 30.5),
            np.full(9, 114.3),
            np.full(9, 20.0),
            np.full(9, 0.02),
            np.full(9, 0.01),
            np.full(9, 0.0),
        ]
    )
    np.savetxt(gp, g, fmt="%.9f")
    nav = tmp_path / "truth.nav"
    np.savetxt(
        nav,
        [
            [2100, 456251.0, 30.5, 114.3, 20.0, 1.0, 2.0, -0.5, 0.0, 0.0, 0.0],
            [2100, 456252.0, 30.5, 114.3, 20.0, 1.0, 2.0, -0.5, 10.0, 0.0, 90.0],
        ],
        fmt="%.9f",
    )
    return ip, gp, nav


def test_i2nav_formats(tmp_path: Path) -> None:
    ip, gp, nav = _i2nav_files(tmp_path)
    f = read_log(ip, extra=[gp])
    assert len(f.imu) == 1999  # the first increment has no known interval
    np.testing.assert_allclose(f.imu[["wx", "wy", "wz"]].to_numpy(), np.tile([0.01, 0.02, -0.03], (1999, 1)), rtol=1e-5)
    np.testing.assert_allclose(f.imu[["ax", "ay", "az"]].to_numpy(), np.tile([0.1, -0.2, 9.8], (1999, 1)), rtol=1e-5)
    assert f.meta["time_base"]["scale"] == "gpst-sow"
    assert len(f.gnss) == 9
    assert f.gnss["std_e"].iloc[0] == 0.01 and f.gnss["std_n"].iloc[0] == 0.02
    assert f.gnss["std_u"].iloc[0] == 5.0  # zero std_d -> rig default, with a warning
    with pytest.raises(LogFormatError, match=r"truth\.nav: an i2Nav reference trajectory"):
        read_log(nav)
    truth = read_i2nav_truth(nav)
    assert truth["ve"].tolist() == [2.0, 2.0] and truth["vu"].tolist() == [0.5, 0.5]
    # level and facing north (NED yaw 0) is yaw +90 deg in fgnav's ENU/FLU convention
    np.testing.assert_allclose(truth[["roll", "pitch", "yaw"]].iloc[0], [0.0, 0.0, 90.0], atol=1e-9)
    # facing east, right wing down 10 deg: yaw 0 and roll +10 deg (frames.py: roll > 0 = right wing down)
    np.testing.assert_allclose(truth[["roll", "pitch", "yaw"]].iloc[1], [10.0, 0.0, 0.0], atol=1e-9)


def test_pos_rows_with_an_impossible_q_or_cross_term_are_dropped(tmp_path: Path) -> None:
    # found by the CLI campaign (seed 61): Q = -1e308 was read as a float fix, sdun = -1e308 became
    # an infinite covariance; RTKLIB writes Q 0-6 and cross terms of metres
    hdr = (
        "%  GPST                  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)  "
        "sdne(m)  sdeu(m)  sdun(m) age(s)  ratio\n"
    )
    rows = [
        "2370 400000.000 40.0 -105.0 1600.0 1 20 0.01 0.02 0.03 -0.005 0.0 0.004 0.0 9.9",
        "2370 400001.000 40.0 -105.0 1600.0 -1e308 20 0.01 0.02 0.03 0.0 0.0 0.0 0.0 9.9",
        "2370 400002.000 40.0 -105.0 1600.0 1 20 0.01 0.02 0.03 0.0 0.0 -1e308 0.0 9.9",
        "2370 400003.000 40.0 -105.0 1600.0 7 20 0.01 0.02 0.03 0.0 0.0 0.0 0.0 9.9",
        "2370 400004.000 40.0 -105.0 1600.0 2 20 0.01 -0.5 0.03 0.0 0.0 0.0 0.0 9.9",
        "2370 400005.000 40.0 -105.0 1600.0 2 20 0.01 0.02 0.03 0.0 0.0 0.0 0.0 9.9",
    ]
    p = tmp_path / "w.pos"
    p.write_text(hdr + "\n".join(rows) + "\n")
    from fgnav.io.readers import read_raw

    raw = read_raw(p)
    g = raw.streams[0].data
    assert g["q"].tolist() == [1.0, 2.0, 2.0]  # rows 1, 5 and 6
    assert np.isfinite(g[["cov_ne", "cov_eu", "cov_un"]].to_numpy()).all()
    (w,) = [w for w in raw.warnings if "quality flag" in w]
    assert w.startswith("3 solution row(s)") and "first: data row 2" in w
    # a negative diagonal sigma is no damaged row: the reader keeps it for normalize, which replaces
    # it by the rig's as for every reader (test_io_normalize.py::test_gnss_sigmas_and_no_fix)
    assert g["std_e"].tolist() == [0.02, -0.5, 0.02]
    p.write_text(hdr + "\n".join(rows[1:4]) + "\n")
    with pytest.raises(LogFormatError, match=r"w\.pos: no row has a quality flag Q of 0-6"):
        read_raw(p)


def test_i2nav_gnss_sigma_that_is_not_a_number_is_warned(tmp_path: Path) -> None:
    ip, gp, _ = _i2nav_files(tmp_path)
    lines = gp.read_text().splitlines()
    f = lines[4].split()
    f[4] = "nan"  # std_n of the fifth fix
    lines[4] = " ".join(f)
    gp.write_text("\n".join(lines) + "\n")
    fl = read_log(ip, extra=[gp])
    assert len(fl.gnss) == 9
    (w,) = [w for w in fl.meta["warnings"] if "not a number" in w]
    assert "1 row(s)" in w and "first: row 5" in w
    assert fl.gnss["std_n"].iloc[4] == 3.0 and fl.gnss["std_n"].iloc[3] == 0.02  # the rig default, 3 m north
