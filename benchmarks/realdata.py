"""Flights built from the real public logs of ``../shared/data`` that need a conversion step.

Shared by the benchmarks and the tests (``tests/conftest.py`` puts this folder on ``sys.path``).

ansfl (``ansfl_quadrotor_mimu``, Hurwitz & Klein, arXiv:2310.13452, CC BY 4.0): a DJI Phantom 4
RTK with strapped Xsens DOT IMUs at 120 Hz and the DJI flight record (``GT.csv``, 10 Hz, NED from
the segment start). As the real-flights issue describes a user would: GNSS made from the flight
record at 1 Hz with a few cm of white noise and a 10 s gap in the middle, the IMU axes taken as the
body frame, angular rate converted from deg/s, the rig from the DOT datasheet
(``examples/rigs/ansfl_xsens_dot.yaml``), zero lever arm. The flight record is also the truth (it is
the same DJI solution the GNSS is made from, so only the gap and the noise make it a test).
The dataset says IMU and record are time-aligned, but the alignment is one per recording session
and off by up to 0.7 s: the DOT angular rate against the record's attitude rate is late by
+0.42 s on ``Horizontal/path_11`` (all four DOTs, constant over the segment), 0.00 s on
``Vertical/path_1`` (``docs/calibration.md``, "A misaligned IMU clock"). :func:`ansfl_timed_rig`
is what a user does about it: ``fgnav calib time --into-imu``, written only when the flight
determines it.

RTKLIB car drive (``rtklibexplorer_GNSS_IMU/drive_0708``, SOURCES.md section 6): 100 Hz MEMS IMU
and 4 Hz RTK; :func:`rtklib_drive` reads it, :func:`rtklib_gnss_split` decimates the fixes to 1 Hz
and withholds those in :data:`RTKLIB_WINDOWS`, :func:`rtklib_rig` is the published rig
(``examples/rigs/rtklib_drive_0708.yaml``) with its IMU noise densities scaled (x3: the "test" or
"hand-tuned" rig of the tests and benchmarks).

KITTI (``gtsam_kitti``, SOURCES.md section 1): the OXTS RT3003 IMU at 100 Hz and its INS/GNSS
positions at 1 Hz in a local frame, as gtsam ships them for its ``IMUKittiExampleGPS``;
:func:`kitti_drive` imports them with the origin the rig names (:data:`KITTI_ORIGIN`), and
:data:`KITTI_WINDOWS` are the outages withheld in the benchmark.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from fgnav.frames import enu2geodetic, geodetic2enu
from fgnav.io.flight import Flight
from fgnav.io.trajectory import Trajectory
from fgnav.rig import Rig

if TYPE_CHECKING:
    from fgnav.ppk.refine import TimeOffsets

HAIFA = (32.8256829718786, 34.9559595644856, 10.1942341)
"""Origin for the NED of the segments without lat/lon (the StraightLine record's first fix)."""

ANSFL_SEGMENTS = ("StraightLine/path_1", "Horizontal/path_11", "Vertical/path_1")
RIGS = Path(__file__).resolve().parents[1] / "examples" / "rigs"

RTKLIB_DRIVE = Path("rtklibexplorer_GNSS_IMU") / "drive_0708"
RTKLIB_WINDOWS = ((120.0, 20.0), (260.0, 25.0), (420.0, 30.0))
"""GNSS outages simulated on the drive: (start after the first fix, length) [s]."""


def rtklib_drive(data: Path) -> Flight:
    """The drive as imported (IMU from the ``.csv`` with its ``.tag``, GNSS from the ``.pos``)."""
    from fgnav.io import read_log

    d = Path(data) / RTKLIB_DRIVE
    return read_log(d / "imu_1934.csv", extra=[d / "gnss_1934_sf.pos"])


RTKLIB_WALK = Path("rtklibexplorer_GNSS_IMU") / "walk_0827"
WALK_WINDOWS = ((30.0, 5.0), (50.0, 5.0), (70.0, 5.0))
"""GNSS outages simulated on the handheld walk: (start after the first fix, length) [s]. After 85 s
the walk has float solutions only: the windows lie where every withheld epoch is RTK-fixed."""


def rtklib_walk(data: Path) -> Flight:
    """The handheld walk as imported (IMU from the ``.csv`` with its ``.tag``, GNSS from the ``.pos``)."""
    from fgnav.io import read_log

    d = Path(data) / RTKLIB_WALK
    return read_log(d / "imu_1730.csv", extra=[d / "gnss_1730_sf.pos"])


def walk_gnss_split(
    gnss: pd.DataFrame, windows: tuple[tuple[float, float], ...] = WALK_WINDOWS
) -> tuple[np.ndarray, np.ndarray]:
    """``(used, withheld)`` row masks of the walk: every fix outside the windows (4 Hz), every fix inside."""
    inside = in_windows(gnss["t"].to_numpy(), windows)
    return ~inside, inside


KITTI = Path("gtsam_kitti")
KITTI_ORIGIN = (49.0, 8.4, 115.0)
"""Geodetic origin given to the KITTI positions' local frame (Karlsruhe; examples/rigs/kitti_gtsam.yaml)."""
KITTI_WINDOWS = ((100.0, 30.0), (230.0, 30.0), (360.0, 30.0))
"""GNSS outages simulated on the KITTI drive: (start after the first fix, length) [s]."""


def kitti_drive(data: Path) -> Flight:
    """gtsam's KITTI example data as imported: ``fgnav import IMU GPS --local-origin 49.0,8.4,115``."""
    from fgnav.io import read_log
    from fgnav.io.raw import ImportOptions

    d = Path(data) / KITTI
    return read_log(
        d / "KittiEquivBiasedImu.txt",
        extra=[d / "KittiGps_converted.txt"],
        options=ImportOptions(local_origin=KITTI_ORIGIN),
    )


def in_windows(t: np.ndarray, windows: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Epochs inside any ``(start after the first epoch, length)`` window."""
    inside = np.zeros(len(t), bool)
    for start, length in windows:
        inside |= (t - t[0] >= start) & (t - t[0] < start + length)
    return inside


def rtklib_gnss_split(
    gnss: pd.DataFrame, windows: tuple[tuple[float, float], ...] = RTKLIB_WINDOWS
) -> tuple[np.ndarray, np.ndarray]:
    """``(used, withheld)`` row masks: the first fix of each second outside the windows, every fix inside."""
    t = gnss["t"].to_numpy()
    one_hz = np.r_[True, np.diff(np.floor(t)) > 0]
    inside = in_windows(t, windows)
    return one_hz & ~inside, inside


def rtklib_rig(noise_factor: float = 3.0, imu_offset_s: float | None = None) -> Rig:
    """The published rig with its IMU white-noise densities times ``noise_factor`` (and another IMU offset)."""
    import dataclasses

    from fgnav.rig import load_rig

    rig = load_rig(RIGS / "rtklib_drive_0708.yaml")
    imu = dataclasses.replace(
        rig.imu,
        accelerometer_noise_density=noise_factor * rig.imu.accelerometer_noise_density,
        gyroscope_noise_density=noise_factor * rig.imu.gyroscope_noise_density,
        time_offset_s=rig.imu.time_offset_s if imu_offset_s is None else imu_offset_s,
    )
    return dataclasses.replace(rig, imu=imu)


def ansfl_timed_rig(flight: Flight, rig: Rig) -> tuple[Rig, TimeOffsets]:
    """The rig with the IMU time offset of ``fgnav calib time --into-imu``, if the flight determines it.

    The offset is estimated from the flight's own GNSS (:func:`fgnav.ppk.refine.estimate_time_offsets`)
    and written as ``imu.time_offset_s`` only when it is reported determined and converged (no
    warning); otherwise the rig is returned unchanged (a straight constant-speed flight leaves the
    offset unobservable, and the estimate wanders).

    Returns:
        ``(rig, estimate)``.
    """
    import dataclasses

    from fgnav.ppk.refine import estimate_time_offsets

    est = estimate_time_offsets(flight, rig)
    if not est.observed.get("gnss", False) or est.warnings:
        return rig, est
    imu = dataclasses.replace(rig.imu, time_offset_s=est.imu_offset_s(rig))
    return dataclasses.replace(rig, imu=imu), est


@dataclass(frozen=True)
class AnsflFlight:
    """A flight built from an ansfl segment, with its truth.

    Attributes:
        flight: the flight (IMU at 120 Hz, GNSS at ``gnss_rate_hz`` with noise and the gap).
        truth_t_s: (M,) flight-record epochs [s].
        truth_enu: (M, 3) flight-record positions, ENU at ``origin`` [m].
        truth_yaw_deg: (M,) flight-record compass heading turned into ENU yaw (ccw from east) [deg].
        gap: (start, end) of the GNSS gap [s].
        origin: ENU origin (lat, lon, h).
    """

    flight: Flight
    truth_t_s: np.ndarray
    truth_enu: np.ndarray
    truth_yaw_deg: np.ndarray
    gap: tuple[float, float]
    origin: tuple[float, float, float]


def ansfl_flight(
    data: Path,
    segment: str = "StraightLine/path_1",
    imu: int = 1,
    *,
    gnss_rate_hz: float = 1.0,
    gap_s: float = 10.0,
    noise_m: tuple[float, float, float] = (0.03, 0.03, 0.05),
    seed: int = 0,
) -> AnsflFlight:
    """Build a flight from an ansfl segment.

    Args:
        data: the shared data folder (``../shared/data``).
        segment: ``StraightLine/path_1``, ``Horizontal/path_11`` or ``Vertical/path_1``.
        imu: which DOT (1..4 on StraightLine, 1 elsewhere).
        gnss_rate_hz: rate of the GNSS made from the flight record [Hz].
        gap_s: length of the GNSS gap centred in the segment [s] (0: none).
        noise_m: white noise 1-sigma of the GNSS positions (e, n, u) [m].
        seed: noise seed.
    """
    folder = Path(data) / "ansfl_quadrotor_mimu" / segment
    gt = pd.read_csv(folder / "GT.csv", skipinitialspace=True)
    gt.columns = [c.strip() for c in gt.columns]
    raw = pd.read_csv(folder / f"IMU_{imu}.csv")
    ext = folder / "GTExtended.csv"
    origin = HAIFA
    if ext.exists():
        e = pd.read_csv(ext, skipinitialspace=True)
        origin = (float(e["latitude"].iloc[0]), float(e["longitude"].iloc[0]), float(e.iloc[0, 3]))
    t_gt = gt["time"].to_numpy(float)
    enu = np.column_stack([gt["East"].to_numpy(float), gt["North"].to_numpy(float), -gt["Down"].to_numpy(float)])
    deg = math.pi / 180.0
    imu_df = pd.DataFrame(
        {
            "t": raw["time"].to_numpy(float),
            "ax": raw["Acc_X"].to_numpy(float),
            "ay": raw["Acc_Y"].to_numpy(float),
            "az": raw["Acc_Z"].to_numpy(float),
            "wx": raw["Gyr_X"].to_numpy(float) * deg,
            "wy": raw["Gyr_Y"].to_numpy(float) * deg,
            "wz": raw["Gyr_Z"].to_numpy(float) * deg,
        }
    )
    t0, t1 = float(imu_df["t"].iloc[0]), float(imu_df["t"].iloc[-1])
    tg = np.arange(math.ceil(t0 * gnss_rate_hz) / gnss_rate_hz, min(t1, t_gt[-1]) + 1e-9, 1.0 / gnss_rate_hz)
    mid = 0.5 * (t0 + t1)
    gap = (mid - gap_s / 2, mid + gap_s / 2) if gap_s > 0 else (math.inf, math.inf)
    tg = tg[(tg < gap[0]) | (tg > gap[1])]
    p = np.column_stack([np.interp(tg, t_gt, enu[:, k]) for k in range(3)])
    p = p + np.random.default_rng(seed).normal(0.0, 1.0, p.shape) * np.asarray(noise_m)
    geo = enu2geodetic(p, origin)
    gnss = pd.DataFrame(
        {
            "t": tg,
            "lat": geo[:, 0],
            "lon": geo[:, 1],
            "h": geo[:, 2],
            "std_e": noise_m[0],
            "std_n": noise_m[1],
            "std_u": noise_m[2],
        }
    )
    meta = {
        "source": f"{folder} (IMU_{imu}.csv, GNSS from GT.csv at {gnss_rate_hz:g} Hz, gap {gap_s:g} s)",
        "format": "ansfl-derived",
    }
    yaw = 90.0 - gt["compass_heading(degrees)"].to_numpy(float)
    return AnsflFlight(
        flight=Flight(imu=imu_df, gnss=gnss, meta=meta),
        truth_t_s=t_gt,
        truth_enu=enu,
        truth_yaw_deg=(yaw + 180.0) % 360.0 - 180.0,
        gap=gap,
        origin=origin,
    )


def horizontal_errors(traj: Trajectory, af: AnsflFlight) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Horizontal error [m] of a trajectory against the flight record, at the trajectory's epochs.

    Returns:
        ``(t_s, error, in_gap)`` for the epochs inside the record.
    """
    inside = (traj.t_s >= af.truth_t_s[0]) & (traj.t_s <= af.truth_t_s[-1])
    t = traj.t_s[inside]
    geo = traj.geodetic()[inside]
    est = geodetic2enu(geo[:, 0], geo[:, 1], geo[:, 2], af.origin)
    ref = np.column_stack([np.interp(t, af.truth_t_s, af.truth_enu[:, k]) for k in range(2)])
    return t, np.linalg.norm(est[:, :2] - ref, axis=1), (t >= af.gap[0]) & (t <= af.gap[1])
