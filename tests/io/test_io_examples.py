# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The importer example runs (so it cannot rot)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_rtklib_drive_example(data: Path, tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    out = subprocess.run(
        [
            sys.executable,
            str(ROOT / "examples" / "rtklib_drive_import.py"),
            str(data / "rtklibexplorer_GNSS_IMU" / "drive_0708"),
            "-o",
            str(tmp_path / "f"),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=True,
    ).stdout
    assert "imu  :  54858 rows" in out and "gnss :   2197 rows" in out
    assert "Q=1 fixes 2189, Q=2 float 8" in out
    assert (tmp_path / "f" / "imu.csv").exists() and (tmp_path / "f" / "flight.yaml").exists()
