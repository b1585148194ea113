# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""End to end on real data: the KITTI OXTS RT3003 IMU (100 Hz) and its positions (1 Hz, local frame)
as gtsam ships them for ``IMUKittiExampleGPS`` (``../shared/data/gtsam_kitti``, 471 s car drive).

The rig is written from those files and that example only (``examples/rigs/kitti_gtsam.yaml``);
the positions are imported with ``--local-origin``. Three 30 s windows of fixes are withheld and
the default method is scored at them with the dense output (``fgnav export --rate``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from realdata import KITTI_WINDOWS, in_windows, kitti_drive

from fgnav import ppk
from fgnav.frames import geodetic2enu
from fgnav.io.flight import Flight
from fgnav.ppk.dense import dense_output
from fgnav.rig import load_rig

RIG = Path(__file__).resolve().parents[2] / "examples" / "rigs" / "kitti_gtsam.yaml"


@pytest.fixture(scope="module")
def kitti(shared_data: Path) -> Flight:
    return kitti_drive(shared_data)


def test_withheld_windows_by_the_default_method(kitti: Flight) -> None:
    g = kitti.gnss
    assert g is not None
    inwin = in_windows(g["t"].to_numpy(), KITTI_WINDOWS)
    flight = Flight(imu=kitti.imu, gnss=g[~inwin].reset_index(drop=True), meta=kitti.meta)
    rig = load_rig(RIG)
    sol = ppk.solve(flight, rig)
    tr = sol.trajectory
    ref = g[inwin]
    t = ref["t"].to_numpy()
    enu = geodetic2enu(ref["lat"].to_numpy(), ref["lon"].to_numpy(), ref["h"].to_numpy(), tr.origin)
    d = dense_output(tr, flight, rig, times_s=t)
    e = d.enu_p - enu
    eh = np.hypot(e[:, 0], e[:, 1])
    assert len(t) == 90
    # measured: 0.53 m mean, 1.8 m max over the three windows (batch the same); a wrong mounting
    # or a lost heading gives tens of metres in 30 s
    assert eh.mean() < 0.8 and eh.max() < 3.0, (eh.mean(), eh.max())
    # measured 99 % of the withheld fixes inside 2 sigma per axis (its own 30 s gaps, checked by
    # the gap check on simulated outages elsewhere on the drive)
    inside = float(np.mean(np.abs(e) <= 2.0 * d.sigma_p))
    assert 0.90 <= inside <= 1.0, inside
    # the frame is the file's: the rig's origin is the import's, so the ENU is its X, Y, Z
    np.testing.assert_allclose(tr.origin, (49.0, 8.4, 115.0))


def test_an_implausible_gyro_factor_is_named(kitti: Flight) -> None:
    """The drive's gyro factor (x40: two turns where the z rate misses 9 and 12 deg of the course) is a warning."""
    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.problem.noise import estimate_noise_scale

    ns = estimate_noise_scale(kitti.typed(), load_rig(RIG), BatchOptions())
    # measured: gyro x40.5, accel x7.0 (below the x10 of a likely model error: not named)
    assert 20.0 < ns.factors["gyro"] < 50.0, ns.factors
    named = [n for n in ns.notes if "the IMU disagrees with the aiding" in n]
    assert len(named) == 1 and named[0].startswith("noise scale: gyro x"), ns.notes
