# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The reference paper's simulated flight (section 4, Table 3) and its sensors.

Scenario: a UAV rests 30 s on the ground (for levelling), takes off, accelerates, flies a
racetrack pattern with left and right turns, speed changes, climbs and descents, and finally
decelerates and descends. Sensors:

- IMU at 100 Hz: Table 3 residual errors (gyro constant bias 5 deg/h and ARW 0.05 deg/sqrt(h);
  accelerometer constant bias 50 ug and random noise 5 m/s/sqrt(h)); the raw output also
  carries the deterministic intrinsics of Tables 1-2 (eq. 1-2, biases in m/s^2 and deg/s), which
  the rig file records. Gyros sense the Earth rate, accelerometers the Coriolis term.
- GNSS at 1 Hz: position error [3, 3, 5] m (1-sigma in total), of which a first-order
  Gauss-Markov component with 30 s correlation time carries half of the standard deviation per
  axis ([1.5, 1.5, 2.5] m) and white noise the rest; velocity 0.1 m/s white. Antenna on a lever
  arm.
- Laser ranging-and-angle station at 5 Hz: range 0.5 m; the paper gives no angle accuracy, we
  use 0.05 deg for the gimbal encoder. Radar at 2 Hz: range 1 m, angles 0.3 deg (also our
  choice). Both stations within ~1.5 km of the flight, on ground 15-20 m below the take-off
  pad so they see the UAV from the pad on; no measurement below 0.5 deg elevation or beyond the
  station's maximum range. Both carry channel biases/scales that the rig records.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from fgnav._typing import Array3, FloatArray
from fgnav.frames import earth_rate_enu, enu2geodetic, matrix2rpy, normal_gravity
from fgnav.io.flight import Flight, write_flight_csv
from fgnav.io.trajectory import Trajectory, write_trajectory
from fgnav.rig import (
    DEG,
    AxisIntrinsics,
    Channel,
    GnssConfig,
    ImuConfig,
    Rig,
    Station,
    StationKind,
    save_rig,
)
from fgnav.sim.faults import (
    SWAP_OFFSET_ENU,
    SensorFaults,
    duplicate_rows,
    false_alarm_times,
    gnss_errors,
    vibration_shock,
)
from fgnav.sim.faults import in_windows as _in_fault_windows
from fgnav.sim.leftovers import CalibrationSigmas, draw_leftover_rig, with_stated_sigmas
from fgnav.sim.oracle import aer_truth, channel_raw, imu_raw
from fgnav.sim.trajectory import Segment, coordinated_attitude, design_path, imu_from_attitude_velocity

logger = logging.getLogger(__name__)

UG = 9.80665e-6  # one micro-g [m/s^2]
MIN_ELEVATION = 0.5 * math.pi / 180.0
"""Stations see the UAV above this elevation [rad]."""

TABLE1_ACCEL = AxisIntrinsics(misalignment=(0.02, 0.01, 0.01), scale=(0.99, 1.01, 0.98), bias=(0.51, 0.65, 0.82))
"""Paper Table 1: accelerometer S_yx, S_zx, S_zy; K; b [m/s^2]."""
TABLE2_GYRO = AxisIntrinsics(
    misalignment=(0.02, 0.01, 0.02), scale=(0.99, 1.00, 0.98), bias=(-1.51 * DEG, 1.52 * DEG, 1.01 * DEG)
)
"""Paper Table 2: gyroscope S, K; b (deg/s, stored in rad/s)."""


@dataclass(frozen=True)
class PaperScenario:
    """Options of the paper flight simulation (all defaults reproduce the documented run).

    Attributes:
        seed: random seed of every noise draw.
        duration_s: flight length [s] (>= 120).
        imu_rate_hz: IMU rate [Hz].
        origin: ENU origin (lat [deg], lon [deg], h [m]).
        gnss_outages: (start [s], length [s]) windows without GNSS.
        gnss_gross_errors: number of GNSS epochs given a 15-40 m gross error.
        track_gross_errors: fraction of laser/radar epochs replaced by false returns.
        track_occlusions: (start [s], length [s]) windows without laser and radar data.
        laser: whether the laser station is simulated.
        radar: whether the radar station is simulated.
        gnss_lever_arm: ``body_p_ant0`` [m].
        correlated_fraction: share of the GNSS position standard deviation carried by the
            Gauss-Markov component.
        correlation_time_s: its correlation time [s].
        accel_bias_rw: accelerometer bias random walk the rig declares [m/s^2/sqrt(s)] (the
            solver's process-noise model; the simulated biases are constant unless ``bias_walk``).
        gyro_bias_rw: gyro bias random walk the rig declares [rad/s/sqrt(s)].
        bias_walk: the simulated biases also walk as the rig declares (``accel_bias_rw``,
            ``gyro_bias_rw``, from their own random stream, so the rest of the flight stays the
            same): the truth then holds the process the solvers model (``docs/robustness.md``).
        faults: sensor faults with ground-truth labels (:mod:`fgnav.sim.faults`).
    """

    seed: int = 2024
    duration_s: float = 600.0
    imu_rate_hz: float = 100.0
    origin: tuple[float, float, float] = (43.85, 125.30, 220.0)
    gnss_outages: tuple[tuple[float, float], ...] = ()
    gnss_gross_errors: int = 0
    track_gross_errors: float = 0.0
    track_occlusions: tuple[tuple[float, float], ...] = ()
    laser: bool = True
    radar: bool = True
    gnss_lever_arm: tuple[float, float, float] = (0.25, -0.10, 0.40)
    correlated_fraction: float = 0.5
    correlation_time_s: float = 30.0
    gnss_sigma_pos: tuple[float, float, float] = (3.0, 3.0, 5.0)
    gnss_sigma_vel: float = 0.1
    gyro_bias_deg_h: float = 5.0
    gyro_arw_deg_rth: float = 0.05
    accel_bias_ug: float = 50.0
    accel_vrw_m_s_rth: float = 5.0
    laser_sigma_range_m: float = 0.5
    laser_sigma_angle_deg: float = 0.05
    radar_sigma_range_m: float = 1.0
    radar_sigma_angle_deg: float = 0.3
    accel_bias_rw: float = 2.0e-5
    gyro_bias_rw: float = 1.0e-6
    bias_walk: bool = False
    extra_stations: tuple[Station, ...] = field(default=())
    clock_offsets_s: tuple[tuple[str, float], ...] = ()
    """(sensor, offset [s]) pairs, sensor ``gnss`` or a station id: that sensor's stamps read
    ``offset`` early (stamp = true time - offset), so the rig's ``time_offset_s`` that corrects
    them is ``offset``; the simulated rig keeps 0 (the offset is what a solver must find)."""
    rig_knows_clock_offsets: bool = False
    """The simulated rig's ``time_offset_s`` undo ``clock_offsets_s`` (else they stay 0, for a solver
    or ``fgnav calib time`` to find)."""
    faults: SensorFaults = field(default_factory=SensorFaults)


@dataclass(frozen=True)
class SimulatedFlight:
    """A simulated flight with its rig and truth.

    Attributes:
        flight: the sensor data (raw IMU, GNSS, laser, radar).
        rig: the simulator's truth as a rig, declared exact (no calibration sigmas); for a rig
            with realistic calibration leftovers see :meth:`leftover_rig`.
        truth: the true IMU trajectory at every IMU epoch.
        scenario: the options used.
        info: side facts (true residual biases, outage windows ...).
    """

    flight: Flight
    rig: Rig
    truth: Trajectory
    scenario: PaperScenario
    info: dict[str, object]

    def leftover_rig(self, seed: int, sigmas: CalibrationSigmas | None = None) -> Rig:
        """A rig a user would have: ``sigmas`` stated and one calibration outcome drawn from them.

        ``rig`` is the simulator's truth declared exact (no calibration sigmas): its accuracy
        figures prove consistency; this one's are what a calibrated rig gets
        (:mod:`fgnav.sim.leftovers`).
        """
        return draw_leftover_rig(with_stated_sigmas(self.rig, sigmas), seed)


def paper_segments(duration_s: float) -> list[Segment]:
    """The command profile: rest, take-off, racetrack loops, final deceleration and descent."""
    if duration_s < 120:
        raise ValueError(f"duration_s must be at least 120 s, got {duration_s}")
    turn = 6.0 * DEG
    head = [Segment(30.0), Segment(12.0, accel=1.5), Segment(25.0, climb_rate=3.0)]
    loop = [
        Segment(10.0, accel=0.5, climb_rate=1.0),
        Segment(5.0),
        Segment(30.0, turn_rate=turn, climb_rate=1.5),  # 180 deg left, climbing
        Segment(10.0, accel=-0.7),
        Segment(15.0, turn_rate=-turn),
        Segment(15.0, turn_rate=turn),  # S-turn
        Segment(30.0, turn_rate=turn, climb_rate=-1.5),  # 180 deg left, descending
        Segment(8.0, accel=0.25),
        Segment(4.0, climb_rate=-1.0),
        Segment(12.0, turn_rate=-turn * 0.75),
        Segment(12.0, turn_rate=turn * 0.75),
    ]
    tail = [Segment(15.0, accel=-0.8, climb_rate=-2.0), Segment(20.0, climb_rate=-2.0)]
    segs = list(head)
    t_head = sum(s.duration_s for s in head)
    t_tail = sum(s.duration_s for s in tail)
    t = t_head
    i = 0
    while t + loop[i % len(loop)].duration_s <= duration_s - t_tail:
        segs.append(loop[i % len(loop)])
        t += loop[i % len(loop)].duration_s
        i += 1
    if duration_s - t_tail - t > 1e-9:
        segs.append(Segment(duration_s - t_tail - t))
    return segs + tail


def _gauss_markov(rng: np.random.Generator, n: int, dt: float, tau: float, sigma: FloatArray) -> Array3:
    """(n, 3) stationary first-order Gauss-Markov sequence with 1-sigma ``sigma`` (3,)."""
    out = np.zeros((n, 3))
    if tau <= 0 or not np.any(sigma > 0):
        return out
    phi = math.exp(-dt / tau)
    q = np.sqrt(1 - phi**2) * sigma
    out[0] = rng.normal(0, 1, 3) * sigma
    w = rng.normal(0, 1, (n, 3)) * q
    for k in range(1, n):
        out[k] = phi * out[k - 1] + w[k]
    return out


def _in_windows(t: FloatArray, windows: tuple[tuple[float, float], ...]) -> NDArray[np.bool_]:
    mask = np.zeros(len(t), bool)
    for start, length in windows:
        mask |= (t >= start) & (t < start + length)
    return mask


def _aer(enu_p_target: Array3, station: Station, origin: tuple[float, float, float]) -> Array3:
    return aer_truth(enu_p_target, station.enu_p_station(origin), station.R)


def _default_stations(sc: PaperScenario) -> tuple[Station, ...]:
    stations = []
    if sc.laser:
        stations.append(
            Station(
                id="laser1",
                kind=StationKind.LASER,
                position_enu=(650.0, 600.0, -15.0),
                enu_R_station=tuple(map(tuple, _rot_deg(0.3, -0.2, 12.0))),
                body_p_target=(0.0, 0.0, -0.15),
                range=Channel(scale=1.002, bias=0.35, sigma_poly=(sc.laser_sigma_range_m, 0.0, 0.0)),
                azimuth=Channel(scale=1.0005, bias=0.03 * DEG, sigma_poly=(sc.laser_sigma_angle_deg * DEG, 0, 0)),
                elevation=Channel(scale=0.9995, bias=-0.02 * DEG, sigma_poly=(sc.laser_sigma_angle_deg * DEG, 0, 0)),
            )
        )
    if sc.radar:
        stations.append(
            Station(
                id="radar1",
                kind=StationKind.RADAR,
                position_enu=(350.0, 1150.0, -20.0),
                enu_R_station=tuple(map(tuple, _rot_deg(0.0, 0.0, -35.0))),
                body_p_target=(0.05, 0.0, 0.10),
                range=Channel(scale=1.0, bias=-1.2, sigma_poly=(sc.radar_sigma_range_m, 0.0, 0.0)),
                azimuth=Channel(scale=1.0, bias=0.15 * DEG, sigma_poly=(sc.radar_sigma_angle_deg * DEG, 0, 0)),
                elevation=Channel(scale=1.0, bias=-0.1 * DEG, sigma_poly=(sc.radar_sigma_angle_deg * DEG, 0, 0)),
            )
        )
    return tuple(stations) + tuple(sc.extra_stations)


def _rot_deg(r: float, p: float, y: float) -> FloatArray:
    from fgnav.frames import rpy2matrix

    return rpy2matrix(r * DEG, p * DEG, y * DEG)


def simulate_paper_flight(scenario: PaperScenario | None = None) -> SimulatedFlight:
    """Simulate the paper's flight and its sensors.

    Args:
        scenario: options; None for the documented default (seed 2024, 600 s).

    Returns:
        The flight, the matching rig, the truth and side information.
    """
    sc = scenario or PaperScenario()
    rng = np.random.default_rng(sc.seed)
    lat0 = sc.origin[0] * DEG
    g = normal_gravity(lat0, sc.origin[2])
    w_ie = earth_rate_enu(lat0)
    dt = 1.0 / sc.imu_rate_hz
    segs = paper_segments(sc.duration_s)
    t, _, v = design_path(segs, dt_s=dt, start_enu=np.array([-300.0, -200.0, 2.0]), start_heading=20.0 * DEG)
    a = np.gradient(v, t, axis=0)
    R = coordinated_attitude(v, a, g, 20.0 * DEG)
    truth = imu_from_attitude_velocity(t, np.array([-300.0, -200.0, 2.0]), v, R, g, w_ie)
    n = len(t)

    # ---- IMU: Table 3 residual errors, then the Tables 1-2 intrinsics (eq. 1-2 inverted)
    gyro_bias = rng.choice([-1.0, 1.0], 3) * sc.gyro_bias_deg_h * DEG / 3600.0
    accel_bias = rng.choice([-1.0, 1.0], 3) * sc.accel_bias_ug * UG
    gyro_nd = sc.gyro_arw_deg_rth * DEG / 60.0  # [rad/s/sqrt(Hz)]
    accel_nd = sc.accel_vrw_m_s_rth / 60.0  # [m/s^2/sqrt(Hz)]
    fl = sc.faults
    frng = np.random.default_rng([sc.seed, 16])  # faults draw from their own stream: the clean data stay the same
    gyro_meas = truth.gyro_body + gyro_bias + rng.normal(0, gyro_nd / math.sqrt(dt), (n, 3))
    accel_meas = truth.accel_body + accel_bias + rng.normal(0, accel_nd / math.sqrt(dt), (n, 3))
    if sc.bias_walk:  # Wiener processes from 0 at the start, on top of the constants
        wrng = np.random.default_rng([sc.seed, 17])
        gyro_walk = np.cumsum(wrng.normal(0, sc.gyro_bias_rw * math.sqrt(dt), (n, 3)), axis=0)
        accel_walk = np.cumsum(wrng.normal(0, sc.accel_bias_rw * math.sqrt(dt), (n, 3)), axis=0)
        gyro_meas = gyro_meas + gyro_walk
        accel_meas = accel_meas + accel_walk
    if fl.imu_saturation:
        accel_meas = accel_meas + vibration_shock(t, fl.imu_saturation, frng)
    gyro_raw = imu_raw(gyro_meas, misalignment=TABLE2_GYRO.misalignment, scale=TABLE2_GYRO.scale, bias=TABLE2_GYRO.bias)
    accel_raw = imu_raw(
        accel_meas, misalignment=TABLE1_ACCEL.misalignment, scale=TABLE1_ACCEL.scale, bias=TABLE1_ACCEL.bias
    )
    imu_faulty = np.zeros(n, bool)
    if fl.imu_saturation:
        clipped = np.abs(accel_raw) >= fl.accel_range_m_s2
        accel_raw = np.clip(accel_raw, -fl.accel_range_m_s2, fl.accel_range_m_s2)
        imu_faulty |= clipped.any(axis=1)
    imu = pd.DataFrame(
        {
            "t": t,
            "ax": accel_raw[:, 0],
            "ay": accel_raw[:, 1],
            "az": accel_raw[:, 2],
            "wx": gyro_raw[:, 0],
            "wy": gyro_raw[:, 1],
            "wz": gyro_raw[:, 2],
        }
    )
    gap = _in_fault_windows(t, fl.imu_gaps)
    imu_faulty |= gap
    imu = duplicate_rows(imu.loc[~gap].reset_index(drop=True), fl.imu_duplicates, frng)

    # ---- GNSS at 1 Hz (epochs on whole seconds, as receivers align to GPS time)
    step = int(round(1.0 / dt))
    gi = np.arange(step, n, step)
    lever = np.array(sc.gnss_lever_arm)
    p_ant = truth.enu_p[gi] + np.einsum("nij,j->ni", truth.enu_R_body[gi], lever)
    w_nb = truth.gyro_body[gi] - np.einsum("nji,j->ni", truth.enu_R_body[gi], w_ie)
    v_ant = truth.enu_v[gi] + np.einsum("nij,nj->ni", truth.enu_R_body[gi], np.cross(w_nb, lever))
    sig = np.array(sc.gnss_sigma_pos)
    sig_c = sc.correlated_fraction * sig
    sig_w = np.sqrt(sig**2 - sig_c**2)
    err = _gauss_markov(rng, len(gi), 1.0, sc.correlation_time_s, sig_c) + rng.normal(0, 1, (len(gi), 3)) * sig_w
    keep = ~_in_windows(t[gi], sc.gnss_outages) & ~_in_windows(t[gi], fl.aiding_outages)
    f_err, gnss_faulty = gnss_errors(t[gi], fl, frng)
    err = err + f_err
    gross_idx = np.array([], int)
    if sc.gnss_gross_errors:
        cand = np.flatnonzero(keep & (t[gi] > 60))
        gross_idx = rng.choice(cand, min(sc.gnss_gross_errors, len(cand)), replace=False)
        mag = rng.uniform(15, 40, len(gross_idx))
        dirn = rng.normal(0, 1, (len(gross_idx), 3))
        err[gross_idx] += dirn / np.linalg.norm(dirn, axis=1, keepdims=True) * mag[:, None]
        gnss_faulty[gross_idx] = True
    meas = p_ant + err
    geo = enu2geodetic(meas, sc.origin)
    vel = v_ant + rng.normal(0, sc.gnss_sigma_vel, v_ant.shape)
    clock = dict(sc.clock_offsets_s)
    gnss = pd.DataFrame(
        {
            "t": t[gi] - clock.get("gnss", 0.0),
            "lat": geo[:, 0],
            "lon": geo[:, 1],
            "h": geo[:, 2],
            "ve": vel[:, 0],
            "vn": vel[:, 1],
            "vu": vel[:, 2],
            "fault": gnss_faulty,
        }
    )[keep].reset_index(drop=True)

    # ---- ground stations
    stations = _default_stations(sc)
    streams: dict[str, list[pd.DataFrame]] = {"laser": [], "radar": []}
    phase = {StationKind.LASER: 0.013, StationKind.RADAR: 0.037}
    rate = {StationKind.LASER: 5.0, StationKind.RADAR: 2.0}
    max_range = {StationKind.LASER: 2500.0, StationKind.RADAR: 8000.0}
    for st in stations:
        tm = np.arange(t[0] + phase[st.kind], t[-1] - dt, 1.0 / rate[st.kind])
        alarm = np.zeros(len(tm), bool)
        if st.kind is StationKind.RADAR and fl.radar_false_alarms > 0:
            fa = false_alarm_times(float(tm[0]), float(tm[-1]), fl.radar_false_alarms, frng)
            fa = fa[np.min(np.abs(fa[:, None] - tm[None, :]), axis=1) > 1e-3] if len(fa) else fa
            order = np.argsort(np.concatenate([tm, fa]), kind="stable")
            alarm = np.concatenate([alarm, np.ones(len(fa), bool)])[order]
            tm = np.concatenate([tm, fa])[order]
        real = ~alarm  # the clean measurements draw from the scenario's generator as without faults
        # truth at tm by linear interpolation of position; attitude from the nearest sample
        pos = np.column_stack([np.interp(tm, t, truth.enu_p[:, i]) for i in range(3)])
        Rn = truth.enu_R_body[np.clip(np.searchsorted(t, tm), 0, n - 1)]
        tgt = pos + np.einsum("nij,j->ni", Rn, np.array(st.body_p_target))
        faulty = alarm.copy()
        if st.kind is StationKind.RADAR and fl.radar_track_swaps:
            swap = _in_fault_windows(tm, fl.radar_track_swaps) & real
            tgt[swap] += SWAP_OFFSET_ENU
            faulty |= swap
        aer = _aer(tgt, st, sc.origin)
        sig = np.column_stack([st.range.sigma(aer[:, 0]), st.azimuth.sigma(aer[:, 0]), st.elevation.sigma(aer[:, 0])])
        noise = np.zeros(aer.shape)
        noise[real] = rng.normal(0, 1, (int(real.sum()), 3))
        noise[alarm] = frng.normal(0, 1, (int(alarm.sum()), 3))
        z = aer + noise * sig
        ok = (aer[:, 2] > MIN_ELEVATION) & (aer[:, 0] < max_range[st.kind]) & ~_in_windows(tm, sc.track_occlusions)
        if sc.track_gross_errors > 0:
            bad = np.zeros(len(tm), bool)
            bad[real] = rng.random(int(real.sum())) < sc.track_gross_errors
            k = int(bad.sum())
            z[bad, 0] += rng.choice([-1, 1], k) * rng.uniform(20, 80, k) * sig[bad, 0]
            z[bad, 1:] += rng.normal(0, 1, (k, 2)) * 2.0 * DEG
            faulty |= bad
        if st.kind is StationKind.LASER and fl.laser_false_returns > 0:
            bad = frng.random(len(tm)) < fl.laser_false_returns
            k = int(bad.sum())
            z[bad, 0] += frng.choice([-1, 1], k) * frng.uniform(20, 80, k) * sig[bad, 0]
            z[bad, 1:] += frng.normal(0, 1, (k, 2)) * 2.0 * DEG
            faulty |= bad
        if alarm.any():
            # a false plot sees nothing: uniform in range and angle inside the radar's field of view
            k = int(alarm.sum())
            z[alarm] = np.column_stack(
                [frng.uniform(200, 4000, k), frng.uniform(-np.pi, np.pi, k), frng.uniform(0.02, 0.6, k)]
            )
            ok[alarm] = ~_in_windows(tm[alarm], sc.track_occlusions)
        ok &= ~_in_windows(tm, fl.aiding_outages)
        if st.kind is StationKind.LASER:
            ok &= ~_in_windows(tm, fl.laser_occlusions)
        raw = np.column_stack(
            [
                channel_raw(z[:, k], scale=c.scale, bias=c.bias)
                for k, c in enumerate((st.range, st.azimuth, st.elevation))
            ]
        )
        df = pd.DataFrame(
            {
                "t": tm - clock.get(st.id, 0.0),
                "range": raw[:, 0],
                "azimuth": raw[:, 1],
                "elevation": raw[:, 2],
                "station": st.id,
                "fault": faulty,
            }
        )[ok]
        streams[st.kind.value].append(df)

    def cat(k: str) -> pd.DataFrame | None:
        if not streams[k]:
            return None
        return pd.concat(streams[k]).sort_values("t", kind="stable").reset_index(drop=True)

    laser, radar = cat("laser"), cat("radar")
    for name, table in (("laser", laser), ("radar", radar)):
        if table is not None and table["t"].duplicated().any():
            raise AssertionError(f"simulated {name} stations share epochs")
    faulty_rows: dict[str, object] = {"imu_t": t[imu_faulty]}
    for name, table in (("gnss", gnss), ("laser", laser), ("radar", radar)):
        if table is not None:
            faulty_rows[name] = table["fault"].to_numpy(bool)
    gnss = gnss.drop(columns=["fault"])
    laser = laser.drop(columns=["fault"]) if laser is not None else None
    radar = radar.drop(columns=["fault"]) if radar is not None else None

    rig = Rig(
        origin=sc.origin,
        imu=ImuConfig(
            accel=TABLE1_ACCEL,
            gyro=TABLE2_GYRO,
            accelerometer_noise_density=max(accel_nd, 1e-4),
            accelerometer_random_walk=sc.accel_bias_rw,
            gyroscope_noise_density=max(gyro_nd, 1e-6),
            gyroscope_random_walk=sc.gyro_bias_rw,
            accel_bias_sigma=max(sc.accel_bias_ug, 1.0) * UG,
            gyro_bias_sigma=max(sc.gyro_bias_deg_h, 0.1) * DEG / 3600.0,
            earth_rotation=True,
        ),
        gnss=GnssConfig(
            lever_arm=tuple(lever),
            sigma_pos=tuple(sig_w),
            sigma_vel=(sc.gnss_sigma_vel,) * 3,
            sigma_pos_correlated=tuple(sig_c),
            correlation_time_s=sc.correlation_time_s,
        ),
        stations=stations,
        calibration={"source": f"fgnav simulate paper (seed {sc.seed})"},
    )
    if sc.rig_knows_clock_offsets:
        clock = dict(sc.clock_offsets_s)
        rig = dataclasses.replace(
            rig,
            gnss=dataclasses.replace(rig.gnss, time_offset_s=clock.get("gnss", 0.0)),
            stations=tuple(dataclasses.replace(st, time_offset_s=clock.get(st.id, 0.0)) for st in rig.stations),
        )
    rpy = matrix2rpy(truth.enu_R_body)
    truth_traj = Trajectory(
        t_s=t,
        enu_p=truth.enu_p,
        enu_v=truth.enu_v,
        rpy=rpy,
        origin=sc.origin,
        meta={"method": "truth", "scenario": _scenario_text(sc)},
    )
    flight = Flight(
        imu=imu,
        gnss=gnss,
        laser=laser,
        radar=radar,
        meta={
            "source": "fgnav simulate paper",
            # a nominal absolute epoch, so exports of simulated flights carry GPS time and UTC
            "time_base": {
                "scale": "gpst",
                "origin_ns": SIM_EPOCH_GPST_NS,
                "t": "seconds from simulation start; nominal epoch 2024-06-01T00:00:00 GPST",
            },
            "scenario": _scenario_text(sc),
        },
    )
    info: dict[str, object] = {
        "gyro_bias": gyro_bias,
        "accel_bias": accel_bias,
        **({"gyro_bias_walk": gyro_walk, "accel_bias_walk": accel_walk} if sc.bias_walk else {}),
        "gravity": g,
        "gnss_gross_t": t[gi][gross_idx].tolist(),
        "faulty": faulty_rows,
    }
    return SimulatedFlight(flight=flight, rig=rig, truth=truth_traj, scenario=sc, info=info)


SIM_EPOCH_GPST_NS = int(np.datetime64("2024-06-01T00:00:00", "ns").astype(np.int64))
"""Nominal start of every simulated flight (GPST calendar ns): t = 0."""


def _scenario_text(sc: PaperScenario) -> str:
    d = dataclasses.asdict(sc)
    d.pop("extra_stations")
    if not d["bias_walk"]:  # the text of the flights simulated before the option stays as it was
        d.pop("bias_walk")
    faults = d.pop("faults")
    d.update({k: v for k, v in faults.items() if v != getattr(SensorFaults(), k)})
    return ", ".join(f"{k}={v}" for k, v in d.items())


def write_simulation(
    sim: SimulatedFlight, out_dir: str | Path, *, overwrite: bool = False, leftovers_seed: int | None = None
) -> dict[str, Path]:
    """Write ``flight/`` (CSV contract), ``rig.yaml`` and ``truth.csv`` into ``out_dir``.

    With sensor faults also ``faults.yaml`` (the faulty rows of each stream, the damaged IMU times).

    Args:
        sim: the simulation.
        out_dir: destination folder.
        overwrite: replace existing files.
        leftovers_seed: also write ``rig_leftovers.yaml``, :meth:`SimulatedFlight.leftover_rig` of this seed.

    Returns:
        Paths by name: ``flight``, ``rig``, ``truth`` (and ``rig_leftovers``, ``faults``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"flight": out / "flight", "rig": out / "rig.yaml", "truth": out / "truth.csv"}
    if leftovers_seed is not None:
        paths["rig_leftovers"] = out / "rig_leftovers.yaml"
    if sim.scenario.faults.any:
        paths["faults"] = out / "faults.yaml"
    for p in paths.values():
        if p.exists() and not overwrite and not (p.is_dir() and not any(p.iterdir())):
            raise FileExistsError(p)
    write_flight_csv(sim.flight, paths["flight"], overwrite=True)
    save_rig(sim.rig, paths["rig"])
    if leftovers_seed is not None:
        save_rig(sim.leftover_rig(leftovers_seed), paths["rig_leftovers"])
    write_trajectory(paths["truth"], sim.truth)
    if "faults" in paths:
        import yaml

        from fgnav.atomic import atomic_write_text

        faulty = sim.info["faulty"]
        assert isinstance(faulty, dict)
        doc = {
            "rows": {k: [int(i) for i in np.flatnonzero(v)] for k, v in faulty.items() if k != "imu_t"},
            "imu_damaged_t": [round(float(x), 6) for x in faulty["imu_t"]],
            "note": "0-based data rows of flight/<stream>.csv that are faulty; damaged IMU times (gaps, clipping)",
        }
        atomic_write_text(paths["faults"], yaml.safe_dump(doc, sort_keys=False))
    return paths


def turn_windows(duration_s: float, *, min_length_s: float = 10.0) -> list[tuple[float, float]]:
    """(start [s], length [s]) of the turns of the paper flight's command profile.

    Args:
        duration_s: flight length [s].
        min_length_s: shortest turn segment reported [s].
    """
    out = []
    t = 0.0
    for seg in paper_segments(duration_s):
        if seg.turn_rate != 0.0 and seg.duration_s >= min_length_s:
            out.append((t, seg.duration_s))
        t += seg.duration_s
    return out


ADIS16465: dict[str, Any] = {
    "imu_rate_hz": 200.0,
    "gyro_bias_deg_h": 2.0,
    "gyro_arw_deg_rth": 0.15,
    "accel_bias_ug": 30.0,
    "accel_vrw_m_s_rth": 0.1,
    "accel_bias_rw": 2.0e-6,
    "gyro_bias_rw": 5.0e-7,
}
"""ADIS16465-class MEMS IMU (datasheet class: in-run gyro bias stability ~2 deg/h, ARW
0.15 deg/sqrt(h), VRW 0.1 m/s/sqrt(h), 200 Hz output here; the residual constant biases after
calibration and the bias random walks the rig declares are our choice)."""

CM_GNSS: dict[str, Any] = {
    "gnss_sigma_pos": (0.02, 0.02, 0.04),
    "gnss_sigma_vel": 0.02,
}
"""Centimetre-level (RTK/PPK) GNSS at 1 Hz: 2 cm horizontal, 4 cm vertical, 2 cm/s."""


def mems_gnss_scenario(base: PaperScenario | None = None, **changes: Any) -> PaperScenario:
    """Make the paper flight with an ADIS16465-class IMU, cm-level GNSS and no ground stations.

    Args:
        base: scenario to start from (default: the documented one).
        changes: further :class:`PaperScenario` fields (e.g. ``gnss_outages``).
    """
    sc = base or PaperScenario()
    return dataclasses.replace(sc, **ADIS16465, **CM_GNSS, laser=False, radar=False, **changes)
