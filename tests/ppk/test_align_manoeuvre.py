"""Alignment of a multirotor that starts in the air in a weave, with GNSS positions only (issue 8).

The DJI segments of ``../shared/data/ansfl_quadrotor_mimu`` start in a turn with 2-7 m/s^2 of
horizontal acceleration reversing within 2 s, and their GNSS (from the flight record) has no
velocity. Two parts of the alignment are checked against the simulator's truth
(:func:`fgnav.sim.multirotor.manoeuvring_flight`: the IMU is made from the thrust attitude and the
velocity, nothing here inverts it):

- velocity matching with velocities differenced from the fixes: each is the *mean* velocity over
  the span of its two fixes and is matched with the IMU's mean there. Modelled as instantaneous,
  the residuals were 14-133x the noise on these flights and the heading was never found;
- the averaged tilt (no rest, nothing better): its 1-sigma takes the RMS horizontal acceleration
  the GNSS shows around the averaging span, not only the net change of velocity, which is small
  when the acceleration reverses inside it (error/sigma up to 4.1 before, RMS 2.0 in roll).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fgnav.frames import matrix2rpy, wrap_angle
from fgnav.io.flight import Flight
from fgnav.ppk.align import align
from fgnav.ppk.align.core import _carry, _fallback_tilt, _gnss_velocity_or_differences
from fgnav.ppk.align.inputs import inputs_from_solver
from fgnav.ppk.align.model import AlignmentInputs, AlignOptions
from fgnav.ppk.align.motion import GyroTrack, _vectors, choose_window, fit_window
from fgnav.ppk.imu import NavEnvironment, prepare_imu
from fgnav.ppk.measurements import collect
from fgnav.sim.multirotor import MultirotorFlight, MultirotorNoise, manoeuvring_flight

DEG = math.pi / 180.0


def _positions_only(mf: MultirotorFlight) -> AlignmentInputs:
    assert mf.flight.gnss is not None
    fl = Flight(imu=mf.flight.imu, gnss=mf.flight.gnss.drop(columns=["ve", "vn", "vu"]), meta=mf.flight.meta)
    rig = dataclasses.replace(mf.rig, gnss=dataclasses.replace(mf.rig.gnss, use_velocity=False))
    imu, meas = prepare_imu(fl, rig), collect(fl, rig)
    env = NavEnvironment.at(meas.origin, earth_rotation=rig.imu.earth_rotation)
    return inputs_from_solver(imu, meas, rig, env)


def _truth_rpy(mf: MultirotorFlight, t: float) -> np.ndarray:
    i = int(np.argmin(np.abs(mf.truth.t_s - t)))
    return matrix2rpy(mf.truth.enu_R_body[i])


ONE_HZ = MultirotorNoise(gnss_rate_hz=1.0, gnss_sigma_pos=(0.03, 0.03, 0.05))


def test_velocity_matching_of_differenced_fixes_fits_their_noise_and_finds_the_heading() -> None:
    found = 0
    for seed in range(1, 9):
        mf = manoeuvring_flight(seed, noise=ONE_HZ)
        inp = _positions_only(mf)
        opts = AlignOptions()
        track = GyroTrack.build(inp.t_s, inp.gyro_body, inp.accel_body)
        vec = _vectors(inp, track, opts)
        assert vec is not None
        win = choose_window(vec, opts, at_end=False)
        assert win is not None
        fit = fit_window(inp, track, vec, win[0], win[1], opts)
        # the model fits the fixes to a few times their noise (the IMU's errors over the 2 s
        # intervals make the rest); modelled as instantaneous velocities: 14-133
        assert fit.rms < 5.0, (seed, fit.rms)
        al = align(inp)
        d = np.abs(wrap_angle(al.rpy - _truth_rpy(mf, al.t_s)))
        assert al.tilt_from == "motion"
        assert np.all(d[:2] < np.maximum(3.0 * al.sigma_rpy[:2], 0.2 * DEG)), (seed, np.degrees(d), al.sigma_rpy)
        if al.heading_observable:
            found += 1
            assert al.heading_from == "motion"
            assert d[2] < 3.0 * al.sigma_rpy[2], (seed, np.degrees(d[2]), np.degrees(al.sigma_rpy[2]))
    # the 4 s weave sampled by differences on a 2 s grid leaves the heading weak on some seeds
    # (3 of these 8); before, it was found on none
    assert found >= 4, found


@pytest.mark.parametrize("rate_hz", [1.0, 5.0])
def test_averaged_tilt_sigma_covers_a_reversing_acceleration(rate_hz: float) -> None:
    sp = 0.03 if rate_hz == 1.0 else 0.5
    noise = MultirotorNoise(gnss_rate_hz=rate_hz, gnss_sigma_pos=(sp, sp, 1.6 * sp))
    z = []
    for seed in range(1, 13):
        mf = manoeuvring_flight(seed, noise=noise)
        inp = _positions_only(mf)
        c = _fallback_tilt(inp, AlignOptions(), _gnss_velocity_or_differences(inp), at_end=False)
        c0 = _carry(c, GyroTrack.build(inp.t_s, inp.gyro_body, inp.accel_body), inp, float(inp.t_s[0]))
        d = wrap_angle(matrix2rpy(c0.enu_R_body) - _truth_rpy(mf, float(inp.t_s[0])))[:2]
        z.append(d / c0.sigma_rpy[:2])
    za = np.asarray(z)
    rms = np.sqrt(np.mean(za**2, axis=0))
    # measured: 1 Hz RMS 1.43/0.89, max 2.0 (before 1.61/0.90, max 2.6); 5 Hz 0.96/0.61, max 1.8
    # (before 2.01/1.17, max 4.1): at 1 Hz the fixes resolve the 2 s span's acceleration only in part
    assert np.all(rms < (1.5 if rate_hz == 1.0 else 1.2)), rms
    assert np.abs(za).max() < 3.0, za
