"""The alignment package against the simulated multirotor's truth (issues 8, 15).

Each source is given on its own (velocity matching in the air, levelling at rest, the rig, the
log's attitude stream, a dual-antenna heading) and the chosen attitude is checked against the
simulator's truth at the alignment epoch with the reported 1-sigma; a static log flags the heading
unobservable instead of inventing one.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from fgnav.frames import matrix2rpy, wrap_angle
from fgnav.io.flight import Flight
from fgnav.ppk.align import align
from fgnav.ppk.align.inputs import inputs_from_solver
from fgnav.ppk.imu import NavEnvironment, prepare_imu
from fgnav.ppk.measurements import collect
from fgnav.ppk.problem import align_flight
from fgnav.rig import InitialAttitude
from fgnav.sim.multirotor import in_air_flight, takeoff_flight, truncate

DEG = math.pi / 180.0


def _align(flight: Flight, rig, *, at_end: bool = False):  # type: ignore[no-untyped-def]
    imu, meas = prepare_imu(flight, rig), collect(flight, rig)
    env = NavEnvironment.at(meas.origin, earth_rotation=rig.imu.earth_rotation)
    return align(inputs_from_solver(imu, meas, rig, env), at_end=at_end)


def _truth_rpy(mf, t: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    i = int(np.argmin(np.abs(mf.truth.t_s - t)))
    return matrix2rpy(mf.truth.enu_R_body[i])


@pytest.mark.parametrize(("speed", "crab"), [(5.0, 0.0), (4.0, 90.0), (8.0, 120.0)])
def test_in_air_start_by_velocity_matching(speed: float, crab: float) -> None:
    mf = in_air_flight(4, speed=speed, crab_deg=crab, duration_s=40.0)
    al = _align(mf.flight, mf.rig)
    assert al.heading_from == "motion" and al.heading_observable and not al.static
    d = np.abs(wrap_angle(al.rpy - _truth_rpy(mf, al.t_s)))
    assert d[2] < max(3.0 * al.sigma_rpy[2], 1.0 * DEG), (np.degrees(d), np.degrees(al.sigma_rpy))
    assert np.all(d[:2] < np.maximum(3.0 * al.sigma_rpy[:2], 0.3 * DEG))
    assert al.sigma_rpy[2] < 5.0 * DEG


def test_static_log_levels_and_flags_the_heading() -> None:
    mf = takeoff_flight(3)
    al = _align(truncate(mf.flight, 9.5), mf.rig)
    assert al.static and not al.heading_observable and al.heading_from == "none"
    assert al.sigma_rpy[2] == pytest.approx(math.pi)
    d = np.abs(wrap_angle(al.rpy[:2] - _truth_rpy(mf, al.t_s)[:2]))
    assert np.all(d < np.maximum(3.0 * al.sigma_rpy[:2], 0.05 * DEG))
    assert any("unobservable" in n for n in al.notes)


def test_rig_initial_attitude_wins_and_log_attitude_is_used() -> None:
    mf = takeoff_flight(5)
    fl = truncate(mf.flight, 9.5)  # static: nothing else gives a heading
    r, p, y = _truth_rpy(mf, 0.0)
    rig = dataclasses.replace(
        mf.rig, initial_attitude=InitialAttitude(rpy=(float(r), float(p), float(y + 2 * DEG)), sigma_rpy=(1e-2,) * 3)
    )
    al = _align(fl, rig)
    assert al.heading_from == "rig" and al.heading_observable
    assert abs(wrap_angle(al.rpy[2] - (y + 2 * DEG))) < 0.1 * DEG
    # the log's own attitude (truth plus 1 deg about z) as an attitude.csv stream
    k = np.arange(0, len(mf.truth.t_s), 20)
    k = k[mf.truth.t_s[k] <= 9.5]
    R = mf.truth.enu_R_body[k] @ Rotation.from_euler("z", 1.0, degrees=True).as_matrix()
    q = Rotation.from_matrix(R).as_quat()
    att = pd.DataFrame(
        {"t": mf.truth.t_s[k], "qw": q[:, 3], "qx": q[:, 0], "qy": q[:, 1], "qz": q[:, 2], "std_yaw": 2 * DEG}
    )
    al2 = _align(Flight(imu=fl.imu, gnss=fl.gnss, attitude=att, meta=dict(fl.meta)), mf.rig)
    assert al2.heading_from == "log attitude" and al2.heading_observable
    assert abs(wrap_angle(al2.rpy[2] - y)) < 3.0 * max(al2.sigma_rpy[2], 1 * DEG)


def test_dual_antenna_heading() -> None:
    mf = takeoff_flight(6)
    fl = truncate(mf.flight, 9.5)
    y = _truth_rpy(mf, 0.0)[2]
    head = pd.DataFrame({"t": fl.gnss["t"], "yaw": y + np.random.default_rng(0).normal(0, 0.5 * DEG, len(fl.gnss))})
    al = _align(Flight(imu=fl.imu, gnss=fl.gnss, heading=head, meta=dict(fl.meta)), mf.rig)
    assert al.heading_from == "dual-antenna gnss" and abs(wrap_angle(al.rpy[2] - y)) < 1.0 * DEG


def test_backward_alignment_takes_the_start_heading_when_the_end_has_none() -> None:
    """A flight that ends hovering without a heading source: the backward pass gets the start's heading."""
    mf = takeoff_flight(8)
    fl = mf.flight
    y0 = _truth_rpy(mf, 0.0)[2]
    rig = dataclasses.replace(
        mf.rig, initial_attitude=InitialAttitude(rpy=(0.0, 0.0, float(y0)), sigma_rpy=(0.05, 0.05, 1 * DEG))
    )
    cut = truncate(fl, 38.0)  # rest, climb, hover: no horizontal acceleration at the end
    end_own = _align(cut, mf.rig, at_end=True)
    assert not end_own.heading_observable
    imu, meas = prepare_imu(cut, rig), collect(cut, rig)
    env = NavEnvironment.at(meas.origin, earth_rotation=rig.imu.earth_rotation)
    end = align_flight(imu, meas, rig, env, at_end=True)
    assert end.heading_observable and "carried from the start" in end.heading_from
    assert abs(wrap_angle(end.rpy[2] - _truth_rpy(mf, end.t_s)[2])) < 3.0 * end.sigma_rpy[2]


@pytest.mark.parametrize("seed", [1, 2])
def test_crawling_ground_vehicle_takes_its_heading_from_the_gnss_track(seed: int) -> None:
    """A ground vehicle at 1 m/s with 0.9 m fixes at 2.5 Hz and no GNSS velocity (the Husky's case).

    Each fix's course is noise (a 0.9 m error over 0.4 s); a line fitted through 6 s of fixes
    gives the course to a few degrees, and the nose-first vehicle's heading with it.
    """
    from fgnav.rig import VehicleKind
    from fgnav.sim.multirotor import MultirotorNoise

    noise = MultirotorNoise(gnss_sigma_pos=(0.9, 0.9, 1.8), gnss_rate_hz=2.5, accel_bias=0.05)
    mf = in_air_flight(seed, speed=1.0, crab_deg=0.0, duration_s=60.0, noise=noise)
    gnss = mf.flight.gnss[["t", "lat", "lon", "h"]]
    rig = dataclasses.replace(
        mf.rig, vehicle=VehicleKind.GROUND, gnss=dataclasses.replace(mf.rig.gnss, use_velocity=False)
    )
    al = _align(Flight(imu=mf.flight.imu, gnss=gnss, meta=dict(mf.flight.meta)), rig)
    assert al.heading_from == "gnss course" and al.heading_observable, al.notes
    err = abs(wrap_angle(al.rpy[2] - _truth_rpy(mf, al.t_s)[2]))
    assert err < 3.0 * al.sigma_rpy[2], (math.degrees(err), math.degrees(al.sigma_rpy[2]))
    assert al.sigma_rpy[2] < 8.0 * DEG
