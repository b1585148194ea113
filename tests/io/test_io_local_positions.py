# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Positions in a local frame (``x, y, z`` east, north, up) with a geodetic origin: the KITTI "GPS"
of gtsam's example data, read from ``../shared/data/gtsam_kitti`` and from small files written here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from fgnav.cli.main import cli
from fgnav.errors import LogFormatError
from fgnav.frames import geodetic2enu
from fgnav.io import read_log
from fgnav.io.raw import ImportOptions

ORIGIN = (49.0, 8.4, 115.0)


def test_kitti_positions_round_trip_through_wgs84(data: Path) -> None:
    d = data / "gtsam_kitti"
    src = pd.read_csv(d / "KittiGps_converted.txt")
    fl = read_log(
        d / "KittiEquivBiasedImu.txt", ImportOptions(local_origin=ORIGIN), extra=[d / "KittiGps_converted.txt"]
    )
    g = fl.gnss
    assert g is not None and len(g) == len(src) == 470
    assert fl.imu is not None and len(fl.imu) == 46968
    # the flight's GNSS, taken back to the local frame about the same origin, is the file's X, Y, Z
    enu = geodetic2enu(g["lat"].to_numpy(), g["lon"].to_numpy(), g["h"].to_numpy(), ORIGIN)
    assert np.max(np.abs(enu - src[["X", "Y", "Z"]].to_numpy())) < 1e-6
    # on the IMU's clock: the first fix and the first IMU sample share the file's first stamp
    assert g["t"].iloc[0] == pytest.approx(fl.imu["t"].iloc[0], abs=1e-9)
    # a point 1 km north of the origin is 1 km north (0.009 deg of latitude), not a degree off
    assert abs(g["lat"].to_numpy() - ORIGIN[0]).max() < 0.01


def test_local_positions_without_an_origin_name_the_option(data: Path) -> None:
    with pytest.raises(
        LogFormatError, match=r"KittiGps_converted.txt: columns 'X', 'Y', 'Z'.*--local-origin LAT,LON,H"
    ):
        read_log(data / "gtsam_kitti" / "KittiGps_converted.txt")


def _write(tmp_path: Path, rows: str) -> Path:
    p = tmp_path / "pos.csv"
    p.write_text("time,east,north,up\n" + rows, encoding="utf-8")
    return p


def test_local_positions_with_imu_columns_and_no_origin_keep_the_imu(tmp_path: Path) -> None:
    p = tmp_path / "mixed.csv"
    t = np.arange(0, 2, 0.01)
    df = pd.DataFrame(
        {"t": t, "ax": 0.0, "ay": 0.0, "az": 9.81, "wx": 0.0, "wy": 0.0, "wz": 0.0, "x": 1.0, "y": 2.0, "z": 3.0}
    )
    df.to_csv(p, index=False)
    fl = read_log(p)
    assert fl.gnss is None and fl.imu is not None and len(fl.imu) == len(t)
    fl = read_log(p, ImportOptions(local_origin=(10.0, 20.0, 0.0)))
    assert fl.gnss is not None and len(fl.gnss) == len(t)
    enu = geodetic2enu(fl.gnss["lat"].to_numpy(), fl.gnss["lon"].to_numpy(), fl.gnss["h"].to_numpy(), (10.0, 20.0, 0.0))
    np.testing.assert_allclose(enu, np.tile([1.0, 2.0, 3.0], (len(t), 1)), atol=1e-6)


@pytest.mark.parametrize("origin", [(91.0, 8.4, 0.0), (49.0, -200.0, 0.0), (49.0, 8.4, 1e7), (float("nan"), 8.4, 0.0)])
def test_an_impossible_origin_is_refused(tmp_path: Path, origin: tuple[float, float, float]) -> None:
    p = _write(tmp_path, "0,0,0,0\n1,1,1,1\n")
    with pytest.raises(LogFormatError, match=r"pos.csv: local origin .*expected lat in \[-90, 90\]"):
        read_log(p, ImportOptions(local_origin=origin))


def test_cli_import_with_local_origin(data: Path, tmp_path: Path) -> None:
    d = data / "gtsam_kitti"
    out = tmp_path / "kitti"
    args = ["import", str(d / "KittiEquivBiasedImu.txt"), str(d / "KittiGps_converted.txt"), "-o", str(out)]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code != 0 and "--local-origin" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(cli, [*args, "--local-origin", "49.0,8.4"])
    assert r.exit_code != 0 and "--local-origin '49.0,8.4': expected LAT,LON,H" in r.output
    r = CliRunner().invoke(cli, [*args, "--local-origin", "49.0,8.4,115"])
    assert r.exit_code == 0, r.output
    assert "gnss: 470 rows" in r.output
    meta = yaml.safe_load((out / "flight.yaml").read_text(encoding="utf-8"))
    steps = " ".join(meta["streams"]["gnss"]["steps"])
    assert "east, north, up" in steps and "lat 49.00000000, lon 8.40000000, h 115.000 m" in steps
    assert meta["local_origin"] == {"lat_deg": 49.0, "lon_deg": 8.4, "h_m": 115.0}
    g = pd.read_csv(out / "gnss.csv")
    src = pd.read_csv(d / "KittiGps_converted.txt")
    enu = geodetic2enu(g["lat"].to_numpy(), g["lon"].to_numpy(), g["h"].to_numpy(), ORIGIN)
    assert np.max(np.abs(enu - src[["X", "Y", "Z"]].to_numpy())) < 1e-4  # the CSV's printed digits


def test_an_origin_no_file_uses_is_said(data: Path) -> None:
    fl = read_log(data / "gtsam_kitti" / "KittiEquivBiasedImu.txt", ImportOptions(local_origin=ORIGIN))
    assert fl.gnss is None
    assert any("--local-origin given, but no file holds positions as local x, y, z" in w for w in fl.meta["warnings"])
    d = data / "gtsam_kitti"
    used = read_log(
        d / "KittiEquivBiasedImu.txt", ImportOptions(local_origin=ORIGIN), extra=[d / "KittiGps_converted.txt"]
    )
    assert not any("--local-origin" in w for w in used.meta["warnings"])
