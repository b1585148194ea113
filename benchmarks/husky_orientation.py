"""Is the Husky bag's ``Imu.orientation`` a heading reference? (issue 8's "within 5 deg" criterion)

Solves ``../shared/data/robot_localization/test1.bag`` with its documented rig
(``examples/rigs/husky_robot_localization.yaml``, default method) and prints, per 50 s segment:

- the stream's yaw minus the solution's yaw (both of the body, the rig's mounting applied);
- the solution's yaw minus the GNSS course (4 s windows faster than 1 m/s), the check that the
  solution's heading is the vehicle's;

and the offset that the driver's documented convention predicts. The bag's covariances
(orientation 1.2e-3 rad^2, acceleration 9.6e-3 (m/s^2)^2) are the defaults of the
``ros-drivers/microstrain_3dmgx2_imu`` node, the 3DM-GX2 named by the upstream test launch. That
node publishes ``diag(-1, 1, -1) M^T`` with ``M`` the device's orientation matrix against magnetic
north-east-down, i.e. a south-east-up world on magnetic north. In true-north ENU that is the
stream's yaw minus 90 deg minus the declination, so the stream's yaw minus the true yaw is
``90 deg + declination`` (the declination from the WMM at the bag's place and date).

Usage::

    PYTHONPATH=src python benchmarks/husky_orientation.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import real_logs as R  # noqa: E402

from fgnav.frames import matrix2rpy, wrap_angle  # noqa: E402
from fgnav.ppk import solve  # noqa: E402
from fgnav.ppk.align.geomag import decimal_year, field_at  # noqa: E402
from fgnav.rig import load_rig  # noqa: E402


def main() -> None:
    bag = R.data_dir() / "robot_localization" / "test1.bag"
    rig_path = R.RIGS / "husky_robot_localization.yaml"
    fl = R._flight(bag)
    rig = load_rig(rig_path)
    tr = solve(fl, rig).trajectory
    att = R.onboard_attitude(fl, rig_path)
    assert att is not None, f"{bag}: no Imu.orientation stream"
    keep, R_stream = R._interp_R(att[0], att[1], tr.t_s)
    t = tr.t_s[keep]
    off = np.degrees(wrap_angle(matrix2rpy(R_stream)[:, 2] - tr.rpy[keep, 2]))
    tm, vs_course = R.yaw_minus_course(fl.gnss, tr, rig.gnss.time_offset_s)
    vs_course = np.degrees(vs_course)

    lat, lon, h = tr.origin
    assert tr.time_base is not None and tr.time_base.source_scale == "unix", "the bag is stamped in unix time"
    year = decimal_year(tr.time_base.origin_ns * 1e-9)
    dec = math.degrees(field_at(lat, lon, h, year).declination)
    print(f"{bag.name}: {len(t)} keyframes, declination {dec:.1f} deg (WMM, {year:.2f})")
    print(f"driver convention (south-east-up on magnetic north): stream yaw - true yaw = {90.0 + dec:+.1f} deg")
    print("segment s | stream - solution yaw, median deg | solution - GNSS course, median deg (n)")
    for a in range(0, int(t[-1]) + 1, 50):
        s = (t >= a) & (t < a + 50)
        c = (tm >= a) & (tm < a + 50)
        if s.any():
            cc = f"{np.median(vs_course[c]):+.1f} ({int(c.sum())})" if c.any() else "-"
            print(f"{a:4d}-{a + 50:<4d} | {np.median(off[s]):+7.1f} | {cc}")
    q1, q2, q3 = np.percentile(off, [25, 50, 75])
    print(
        f"whole flight: stream - solution {q2:+.1f} deg median (IQR {q1:+.1f} to {q3:+.1f}); "
        f"solution - course {np.median(np.abs(vs_course)):.2f} deg median absolute"
    )


if __name__ == "__main__":
    main()
