"""Issue 5's accuracy targets on the full-size simulated data sets (slow: ``-m slow``)."""

from __future__ import annotations

import numpy as np
import pytest

from fgnav.calib.imu_intrinsics import calibrate_six_face
from fgnav.calib.noise import calibrate_noise
from fgnav.sim.calib_data import PAPER_ACCEL, PAPER_GYRO, simulate_allan, simulate_six_face

DEG = np.pi / 180
pytestmark = pytest.mark.slow


@pytest.mark.parametrize("seed", [11, 12])
def test_six_face_meets_the_table_1_2_targets(seed):
    flight, truth = simulate_six_face(rng=np.random.default_rng(seed))
    cal = calibrate_six_face(flight, latitude_deg=truth.latitude_deg, height_m=truth.height_m)
    for est, tr in ((cal.accel, PAPER_ACCEL), (cal.gyro, PAPER_GYRO)):
        assert np.abs(np.subtract(est.misalignment, tr.misalignment)).max() < 0.002
        assert np.abs(np.subtract(est.scale, tr.scale)).max() < 0.002
    assert np.abs(np.subtract(cal.accel.bias, PAPER_ACCEL.bias)).max() < 0.01
    assert np.abs(np.subtract(cal.gyro.bias, PAPER_GYRO.bias)).max() / DEG < 0.01


def test_allan_meets_the_10_percent_target():
    flight, truth = simulate_allan(rng=np.random.default_rng(21))
    cal = calibrate_noise(flight)
    for fits, t in ((cal.accel, truth.accel), (cal.gyro, truth.gyro)):
        for f in fits:
            assert f.white == pytest.approx(t.white, rel=0.10)
            assert f.bias_instability == pytest.approx(t.bias_instability, rel=0.10)
