# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""A simulated wheeled ground vehicle: nose-first, its wheels neither slipping sideways nor lifting.

The truth's velocity lies along the body x axis up to a small lateral slip (a first-order
Gauss-Markov velocity, as tyres give in turns), so the non-holonomic constraint holds to the
degree a real car's does; the IMU is derived from the attitude and velocity by the simulators'
own strapdown inverse (:func:`fgnav.sim.truth.imu_from_attitude_velocity`), independently of the
solvers' models.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

from fgnav.frames import rpy2matrices
from fgnav.rig import VehicleKind
from fgnav.sim.multirotor import DEG, MultirotorFlight, MultirotorNoise, _finish


def ground_drive(
    seed: int,
    *,
    speed: float = 5.0,
    duration_s: float = 120.0,
    slip_sigma: float = 0.02,
    noise: MultirotorNoise | None = None,
) -> MultirotorFlight:
    """A drive at about ``speed`` [m/s] with weaving course, speed changes and gentle slopes.

    Args:
        seed: random seed.
        speed: mean speed [m/s].
        duration_s: length [s].
        slip_sigma: 1-sigma of the lateral slip velocity (Gauss-Markov, 5 s) [m/s].
        noise: sensor errors (default: a MEMS IMU and a u-blox class receiver).
    """
    noise = noise or MultirotorNoise()
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration_s * noise.imu_rate_hz)) + 1) / noise.imu_rate_hz
    ph = rng.uniform(0, 2 * math.pi, 4)
    chi = rng.uniform(-math.pi, math.pi) + 40 * DEG * np.sin(2 * math.pi * t / 40.0 + ph[0])
    s = speed * (1.0 + 0.3 * np.sin(2 * math.pi * t / 23.0 + ph[1]))
    pitch = 2.0 * DEG * np.sin(2 * math.pi * t / 60.0 + ph[2])
    dt = 1.0 / noise.imu_rate_hz
    phi = math.exp(-dt / 5.0)
    w = rng.normal(0.0, slip_sigma * math.sqrt(1 - phi * phi), len(t))
    slip = np.empty(len(t))
    slip[0] = rng.normal(0.0, slip_sigma)
    slip[1:] = lfilter([1.0], [1.0, -phi], w[1:], zi=[phi * slip[0]])[0]  # slip[k] = phi slip[k-1] + w[k]
    # smooth the white-driven slip so the IMU sees a differentiable velocity
    ker = np.ones(int(noise.imu_rate_hz // 2)) / int(noise.imu_rate_hz // 2)
    slip = np.convolve(slip, ker, mode="same")
    R = rpy2matrices(np.column_stack([np.zeros_like(pitch), pitch, chi]))
    v_body = np.column_stack([s, slip, np.zeros_like(s)])
    v = np.einsum("nij,nj->ni", R, v_body)
    return _finish(t, v, chi, noise, rng, f"ground {speed:g} m/s", R=R, vehicle=VehicleKind.GROUND)
