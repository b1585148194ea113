# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The EKF starting on a moving vehicle whose GNSS has no velocity.

Before, the filter started at rest (0 +- 2 m/s): the KITTI drive of gtsam's example data starts at
8.6 m/s, so every fix of its first 11 s failed the gate and the EKF ran 140 m off with a 17 m
sigma. Now the start velocity is differenced from the fixes around the start
(:func:`fgnav.ppk.ekf.fix_velocity`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from realdata import kitti_drive

from fgnav import ppk
from fgnav.frames import geodetic2enu
from fgnav.ppk.ekf import fix_velocity
from fgnav.ppk.imu import ImuSamples
from fgnav.rig import load_rig

G = 9.81
RIG = Path(__file__).resolve().parents[2] / "examples" / "rigs" / "kitti_gtsam.yaml"


def _drive(a: float, v0: float, rng: np.random.Generator, sigma: float = 0.1) -> tuple[np.ndarray, ...]:
    """Fixes at 1 Hz of a straight drive accelerating at ``a`` along x, and its 100 Hz level IMU."""
    t = np.arange(0.0, 6.0, 1.0)
    p = np.column_stack([v0 * t + 0.5 * a * t**2, np.zeros_like(t), np.zeros_like(t)])
    p = p + rng.normal(0.0, sigma, p.shape)
    ti = np.arange(0.01, 6.0, 0.01)
    acc = np.tile([a, 0.0, G], (len(ti), 1))
    imu = ImuSamples(t_s=ti, accel_body=acc, gyro_body=np.zeros_like(acc))
    return t, p, np.full_like(p, sigma), imu


@pytest.mark.parametrize("a", [0.0, 1.5])
def test_fix_velocity_against_the_true_velocity(a: float, rng: np.random.Generator) -> None:
    misses = 0
    for _ in range(200):
        t, p, s, imu = _drive(a, 8.0, rng)
        for j in (0, 1, 3, 5):  # the first fix (one-sided), inner ones (central), the last (one-sided)
            out = fix_velocity(t, p, s, j, imu, G)
            assert out is not None
            v, sig = out
            truth = np.array([8.0 + a * t[j], 0.0, 0.0])
            # the sigma holds the fixes' noise over the span (0.14 m/s over 1 s) and the velocity
            # change within the span (at least 0.5 m/s^2 times the lag): honest or conservative
            misses += int(np.any(np.abs(v - truth) > 2 * sig))
            assert np.all(sig >= np.hypot(s[0], s[0]) / 2.0)
            assert np.all(sig < 3.0)
    assert misses <= 0.05 * 800


def test_fix_velocity_needs_a_neighbouring_fix(rng: np.random.Generator) -> None:
    t, p, s, imu = _drive(0.0, 8.0, rng)
    assert fix_velocity(t[[0, 5]], p[[0, 5]], s[[0, 5]], 0, imu, G) is None  # 5 s apart: too far
    assert fix_velocity(t[:1], p[:1], s[:1], 0, imu, G) is None  # a single fix


def test_ekf_starts_on_the_moving_kitti_drive(shared_data: Path) -> None:
    fl = kitti_drive(shared_data)
    sol = ppk.solve(fl, load_rig(RIG), method="ekf")
    tr = sol.trajectory
    g = fl.gnss
    enu = geodetic2enu(g["lat"].to_numpy(), g["lon"].to_numpy(), g["h"].to_numpy(), tr.origin)
    m = (g["t"].to_numpy() > tr.t_s[0]) & (g["t"].to_numpy() < 35.0)
    p = np.column_stack([np.interp(g["t"].to_numpy()[m], tr.t_s, tr.enu_p[:, i]) for i in range(2)])
    eh = np.hypot(*(p - enu[m, :2]).T)
    # measured: 0.16 m max over the first 35 s (140 m at 14 s before, every fix rejected 4-15 s)
    assert m.sum() >= 25 and eh.max() < 0.5, eh.max()
    # and no fix of those 35 s failed the gate (before: every one from 4.4 to 15.4 s)
    rejected = np.asarray(sol.diagnostics["rejected_t_s"]["gnss_pos"], float)
    assert not np.any(rejected < 35.0), rejected[:5]
