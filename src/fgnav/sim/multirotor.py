# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Multirotor flights for the alignment: logs that start in the air, crab, vertical take-off and hover.

A multirotor's attitude follows its acceleration, not its velocity: the thrust axis (body z) is
along ``a + g`` and the heading is free. Here the heading is the course plus a crab angle (0-120
deg: the vehicle flies sideways or backwards), or constant while it climbs and hovers. The truth
is a smooth velocity and heading history; the IMU samples come from it through
:func:`fgnav.sim.trajectory.imu_from_attitude_velocity` (exact per interval), then MEMS noise and
residual biases are added; GNSS positions and velocities get white noise. Nothing here uses the
alignment code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from fgnav._typing import Array3, FloatArray
from fgnav.frames import earth_rate_enu, enu2geodetic, normal_gravity
from fgnav.io.flight import Flight
from fgnav.rig import GnssConfig, ImuConfig, Rig, VehicleKind
from fgnav.sim.trajectory import TruthSamples, imu_from_attitude_velocity

ORIGIN = (47.0, 8.0, 500.0)
DEG = math.pi / 180.0


@dataclass(frozen=True)
class MultirotorNoise:
    """Sensor errors (a Pixhawk-class MEMS IMU, a u-blox class receiver).

    Attributes:
        accel_noise_density: [m/s^2/sqrt(Hz)].
        gyro_noise_density: [rad/s/sqrt(Hz)].
        accel_bias: residual accelerometer bias 1-sigma, drawn once per flight [m/s^2].
        gyro_bias: residual gyro bias 1-sigma, drawn once per flight [rad/s].
        gnss_sigma_pos: GNSS position 1-sigma (e, n, u) [m].
        gnss_sigma_vel: GNSS velocity 1-sigma per axis [m/s].
        imu_rate_hz: IMU rate.
        gnss_rate_hz: GNSS rate.
    """

    accel_noise_density: float = 2.0e-3
    gyro_noise_density: float = 1.0e-4
    accel_bias: float = 0.02
    gyro_bias: float = 0.01 * DEG
    gnss_sigma_pos: tuple[float, float, float] = (0.5, 0.5, 1.0)
    gnss_sigma_vel: float = 0.05
    imu_rate_hz: float = 200.0
    gnss_rate_hz: float = 5.0


@dataclass(frozen=True)
class MultirotorFlight:
    """A simulated multirotor flight.

    Attributes:
        flight: IMU and GNSS in the CSV contract (IMU axes = body FLU).
        rig: the rig a user would write (noise from the datasheet, ``vehicle: multirotor``).
        truth: truth at the IMU epochs.
        t_accel_s: first epoch with horizontal acceleration above 0.2 m/s^2 [s].
        kind: scenario name.
    """

    flight: Flight
    rig: Rig
    truth: TruthSamples
    t_accel_s: float
    kind: str


def multirotor_attitude(enu_a: Array3, yaw: FloatArray, gravity: float) -> FloatArray:
    """(N, 3, 3) ``enu_R_body``: body z along ``a + g`` (thrust), body x at heading ``yaw`` projected."""
    f = enu_a + np.array([0.0, 0.0, gravity])
    z = f / np.linalg.norm(f, axis=1)[:, None]
    xc = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)])
    y = np.cross(z, xc)
    y /= np.linalg.norm(y, axis=1)[:, None]
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=2)


def _finish(
    t: FloatArray,
    v: Array3,
    yaw: FloatArray,
    noise: MultirotorNoise,
    rng: np.random.Generator,
    kind: str,
    *,
    R: FloatArray | None = None,
    vehicle: VehicleKind = VehicleKind.MULTIROTOR,
) -> MultirotorFlight:
    """IMU from the attitude (a multirotor's thrust attitude unless ``R`` is given) and velocity, GNSS, rig."""
    lat = ORIGIN[0] * DEG
    g = normal_gravity(lat, ORIGIN[2])
    w_ie = earth_rate_enu(lat)
    a = np.gradient(v, t, axis=0)
    if R is None:
        R = multirotor_attitude(a, yaw, g)
    truth = imu_from_attitude_velocity(t, np.zeros(3), v, R, g, w_ie)
    n = len(t)
    dt = 1.0 / noise.imu_rate_hz
    ba = rng.normal(0.0, noise.accel_bias, 3)
    bg = rng.normal(0.0, noise.gyro_bias, 3)
    acc = truth.accel_body + ba + rng.normal(0.0, noise.accel_noise_density / math.sqrt(dt), (n, 3))
    gyr = truth.gyro_body + bg + rng.normal(0.0, noise.gyro_noise_density / math.sqrt(dt), (n, 3))
    imu = pd.DataFrame(
        {"t": t, "ax": acc[:, 0], "ay": acc[:, 1], "az": acc[:, 2], "wx": gyr[:, 0], "wy": gyr[:, 1], "wz": gyr[:, 2]}
    )
    step = int(round(noise.imu_rate_hz / noise.gnss_rate_hz))
    k = np.arange(0, n, step)
    sp = np.array(noise.gnss_sigma_pos)
    p = truth.enu_p[k] + rng.normal(0.0, 1.0, (len(k), 3)) * sp
    vv = truth.enu_v[k] + rng.normal(0.0, noise.gnss_sigma_vel, (len(k), 3))
    llh = enu2geodetic(p, ORIGIN)
    gnss = pd.DataFrame(
        {"t": t[k], "lat": llh[:, 0], "lon": llh[:, 1], "h": llh[:, 2], "ve": vv[:, 0], "vn": vv[:, 1], "vu": vv[:, 2]}
    )
    rig = Rig(
        origin=ORIGIN,
        imu=ImuConfig(
            accelerometer_noise_density=noise.accel_noise_density,
            gyroscope_noise_density=noise.gyro_noise_density,
            accelerometer_random_walk=1e-4,
            gyroscope_random_walk=1e-5,
            accel_bias_sigma=noise.accel_bias,
            gyro_bias_sigma=noise.gyro_bias,
        ),
        gnss=GnssConfig(
            lever_arm=(0.0, 0.0, 0.0),
            sigma_pos=(float(sp[0]), float(sp[1]), float(sp[2])),
            sigma_vel=(noise.gnss_sigma_vel,) * 3,
        ),
        vehicle=vehicle,
    )
    ah = np.linalg.norm(a[:, :2], axis=1)
    t_acc = float(t[np.argmax(ah > 0.2)]) if (ah > 0.2).any() else float("nan")
    what = "multirotor" if vehicle is VehicleKind.MULTIROTOR else vehicle.value.replace("_", " ") + " vehicle"
    flight = Flight(imu=imu, gnss=gnss, meta={"source": f"simulated {what} ({kind})"})
    return MultirotorFlight(flight=flight, rig=rig, truth=truth, t_accel_s=t_acc, kind=kind)


def in_air_flight(
    seed: int, *, speed: float, crab_deg: float, duration_s: float = 40.0, noise: MultirotorNoise | None = None
) -> MultirotorFlight:
    """A flight already under way at ``speed`` [m/s], its nose ``crab_deg`` off the course.

    The course weaves (+-20 deg, 25 s period) and the speed varies by 25 % (17 s period), as an
    operator's pattern; the heading is the course plus the crab angle plus a slow wander.
    """
    noise = noise or MultirotorNoise()
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration_s * noise.imu_rate_hz)) + 1) / noise.imu_rate_hz
    chi0 = rng.uniform(-math.pi, math.pi)
    ph1, ph2 = rng.uniform(0, 2 * math.pi, 2)
    chi = chi0 + 20 * DEG * np.sin(2 * math.pi * t / 25.0 + ph1)
    s = speed * (1.0 + 0.25 * np.sin(2 * math.pi * t / 17.0 + ph2))
    vu = 0.3 * np.sin(2 * math.pi * t / 20.0)
    v = np.column_stack([s * np.cos(chi), s * np.sin(chi), vu])
    yaw = chi + crab_deg * DEG + 5 * DEG * np.sin(2 * math.pi * t / 30.0)
    return _finish(t, v, yaw, noise, rng, f"in-air {speed:g} m/s crab {crab_deg:g} deg")


def manoeuvring_flight(
    seed: int,
    *,
    speed: float = 3.0,
    accel: float = 3.5,
    period_s: float = 4.0,
    duration_s: float = 40.0,
    noise: MultirotorNoise | None = None,
) -> MultirotorFlight:
    """A flight that starts in the air in a weave: lateral acceleration ``accel`` [m/s^2], reversing each half period.

    The course is held on average at ``speed`` [m/s]; the lateral velocity swings by
    ``accel * period_s / (2 pi)`` either side, so the thrust tilts by about ``atan(accel / g)``
    (20 deg at 3.5 m/s^2) one way and then the other, as on the DJI segments of
    ``../shared/data/ansfl_quadrotor_mimu`` that start in a turn. The heading follows the course.
    """
    noise = noise or MultirotorNoise()
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration_s * noise.imu_rate_hz)) + 1) / noise.imu_rate_hz
    chi0 = rng.uniform(-math.pi, math.pi)
    ph = rng.uniform(0, 2 * math.pi)
    w = 2 * math.pi / period_s
    lat = -(accel / w) * np.cos(w * t + ph)  # d/dt: accel sin(w t + ph)
    fwd = np.array([math.cos(chi0), math.sin(chi0)])
    left = np.array([-math.sin(chi0), math.cos(chi0)])
    vh = speed * fwd[None, :] + lat[:, None] * left[None, :]
    v = np.column_stack([vh, 0.2 * np.sin(2 * math.pi * t / 15.0)])
    yaw = np.arctan2(vh[:, 1], vh[:, 0])
    return _finish(t, v, yaw, noise, rng, f"weave {accel:g} m/s^2 every {period_s:g} s at {speed:g} m/s")


def takeoff_flight(seed: int, *, duration_s: float = 90.0, noise: MultirotorNoise | None = None) -> MultirotorFlight:
    """Rest 10 s, vertical climb at 2 m/s for 10 s, hover 20 s, then slow flight under 3 m/s.

    The slow flight starts at 40 s in a random direction unrelated to the (constant-then-drifting)
    heading, accelerating to 2.5 m/s within 5 s, with +-30 deg course changes.
    """
    noise = noise or MultirotorNoise()
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration_s * noise.imu_rate_hz)) + 1) / noise.imu_rate_hz

    def ramp(x: FloatArray) -> FloatArray:
        x = np.clip(x, 0.0, 1.0)
        return 0.5 - 0.5 * np.cos(math.pi * x)

    vu = 2.0 * (ramp((t - 10.0) / 2.0) - ramp((t - 18.0) / 2.0))
    chi = rng.uniform(-math.pi, math.pi) + 30 * DEG * np.sin(2 * math.pi * np.maximum(t - 40.0, 0.0) / 30.0)
    s = 2.5 * ramp((t - 40.0) / 5.0)
    v = np.column_stack([s * np.cos(chi), s * np.sin(chi), vu])
    yaw0 = rng.uniform(-math.pi, math.pi)
    yaw = yaw0 + 10 * DEG * ramp((t - 45.0) / 20.0)
    return _finish(t, v, yaw, noise, rng, "take-off, hover, slow flight")


def truncate(f: Flight, t_end: float) -> Flight:
    """The flight's IMU and GNSS up to ``t_end`` [s]."""
    return Flight(
        imu=f.imu[f.imu.t <= t_end].reset_index(drop=True),
        gnss=None if f.gnss is None else f.gnss[f.gnss.t <= t_end].reset_index(drop=True),
        meta=dict(f.meta),
    )
