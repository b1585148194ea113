"""IMU-to-flight-record timing and gyro fit of the ansfl segments, without the solver.

For each segment folder (``GT.csv`` + ``IMU_k.csv``, SOURCES.md section 7) and each DOT in it:

- lag: the shift of the DOT stamps that best aligns the DOT's angular-rate magnitude (0.2 s box
  mean) with the flight record's attitude rate (its roll/pitch/compass heading differenced over
  0.2 s), searched over +-0.8 s in 5 ms steps; positive = the DOT is late. Both magnitudes do not
  depend on how the DOT is mounted. Also per 10 s window, to show a drift or dropped samples.
- after that shift, over 0.5 s spans turning more than 5 deg: the ratio of the gyro-integrated
  rotation angle to the record's (a gyro scale error), the DOT-to-body rotation that best maps
  the gyro rotation vectors onto the record's (Wahba) and the residual (a misalignment or an
  axis error), and the per-body-axis gain and correlation.
- stamp quirks: repeated or skipped stamps.

Run::

    python benchmarks/ansfl_timing.py [--root ../shared/data/ansfl_quadrotor_mimu] [SEGMENT ...]

``--root`` can also be a checkout of the upstream dataset (all 58 segments, four DOTs each).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation, Slerp

sys.path.insert(0, str(Path(__file__).resolve().parent))

from real_logs import data_dir  # noqa: E402

STEP_S = 0.005
MAX_LAG_S = 0.8
SPAN_S = 0.5


def _record(folder: Path) -> tuple[np.ndarray, Slerp]:
    g = pd.read_csv(folder / "GT.csv", skipinitialspace=True)
    g.columns = [c.strip() for c in g.columns]
    ypr = np.column_stack([g["compass_heading(degrees)"], g["pitch(degrees)"], g["roll(degrees)"]])
    t = g["time"].to_numpy(float)
    return t, Slerp(t, Rotation.from_euler("ZYX", ypr, degrees=True))  # body (FRD) -> NED


def _dot(path: Path) -> tuple[np.ndarray, np.ndarray, int, int]:
    d = pd.read_csv(path)
    t = d["time"].to_numpy(float)
    dt = np.diff(t)
    med = float(np.median(dt))
    ok = np.r_[True, dt > 0]
    w = np.radians(d[["Gyr_X", "Gyr_Y", "Gyr_Z"]].to_numpy(float))
    return t[ok], w[ok], int(np.sum(dt <= 0)), int(np.sum(dt > 1.5 * med))


def _lag(tq: np.ndarray, rate_rec: np.ndarray, t: np.ndarray, w_mag: np.ndarray) -> tuple[float, float, float]:
    lags = np.arange(-MAX_LAG_S, MAX_LAG_S + 1e-9, STEP_S)
    cc = np.array([np.corrcoef(np.interp(tq + lag, t, w_mag), rate_rec)[0, 1] for lag in lags])
    k = int(np.argmax(cc))
    return float(lags[k]), float(cc[k]), float(cc[int(np.argmin(np.abs(lags)))])


def _integrate(t: np.ndarray, w: np.ndarray) -> Slerp:
    dt = np.diff(t)
    steps = Rotation.from_rotvec(0.5 * (w[1:] + w[:-1]) * dt[:, None])
    q = [Rotation.identity()]
    for s in steps:
        q.append(q[-1] * s)
    return Slerp(t, Rotation.concatenate(q))


def _gyro_fit(
    t: np.ndarray, w: np.ndarray, lag: float, rec: Slerp, t0: float, end: float
) -> tuple[float, Rotation, float, float, list[str], int]:
    """Gyro against the record with the DOT stamps moved by ``-lag``, over ``SPAN_S`` spans."""
    gyro = _integrate(t - lag, w)
    ts = np.arange(max(t0, t[0] - lag) + 1.0, min(end, t[-1] - lag) - SPAN_S - 1.0, 0.1)
    d_rec = rec(ts).inv() * rec(ts + SPAN_S)
    d_imu = gyro(ts).inv() * gyro(ts + SPAN_S)
    a_rec, a_imu = d_rec.magnitude(), d_imu.magnitude()
    turn = a_rec > np.radians(5.0)
    ratio = float(np.sum(a_imu[turn] * a_rec[turn]) / np.sum(a_rec[turn] ** 2))
    v_rec, v_imu = d_rec.as_rotvec(), d_imu.as_rotvec()
    mount, _ = Rotation.align_vectors(v_rec, v_imu)  # DOT -> body (FRD)
    v_b = mount.apply(v_imu)
    resid = float(np.degrees(np.sqrt(np.mean(np.sum((v_b - v_rec) ** 2, axis=1)))))
    rms_rec = float(np.degrees(np.sqrt(np.mean(np.sum(v_rec**2, axis=1)))))
    axes = []
    for k, ax in enumerate("xyz"):
        gain = float(np.sum(v_b[:, k] * v_rec[:, k]) / np.sum(v_rec[:, k] ** 2))
        axes.append(f"{ax} {gain:.3f}/{np.corrcoef(v_b[:, k], v_rec[:, k])[0, 1]:.3f}")
    return ratio, mount, resid, rms_rec, axes, int(turn.sum())


@dataclass(frozen=True)
class DotTiming:
    """The figures of one DOT on one segment (see the module docstring).

    Attributes:
        lag_s: DOT stamps late by [s]; cc, cc_at_0: correlation at the lag and at 0 s.
        window_lags_s: the lag per 10 s window [s].
        repeated, skipped: stamp quirks.
        ratio, residual_deg, rms_deg, mount_rpy_deg, axes: gyro fit after the shift.
        ratio_at_0, residual_at_0_deg: the same fit without the shift.
        spans: 0.5 s spans turning more than 5 deg.
    """

    lag_s: float
    cc: float
    cc_at_0: float
    window_lags_s: tuple[float, ...]
    repeated: int
    skipped: int
    ratio: float
    residual_deg: float
    rms_deg: float
    mount_rpy_deg: tuple[float, float, float]
    axes: tuple[str, ...]
    spans: int
    ratio_at_0: float
    residual_at_0_deg: float


def dot_timing(folder: Path, imu: int) -> DotTiming:
    """Lag and gyro fit of ``IMU_{imu}.csv`` against the ``GT.csv`` of a segment folder."""
    t_rec, rec = _record(folder)
    t, w, repeated, skipped = _dot(folder / f"IMU_{imu}.csv")
    end = min(t[-1], t_rec[-1])
    tq = np.arange(t_rec[0] + 1.0, end - 1.0, STEP_S)
    h = 0.1
    rate_rec = (rec(tq - h).inv() * rec(tq + h)).magnitude() / (2 * h)
    box = int(round(0.2 / float(np.median(np.diff(t)))))
    w_mag = np.convolve(np.linalg.norm(w, axis=1), np.ones(box) / box, "same")
    lag, cc, cc0 = _lag(tq, rate_rec, t, w_mag)
    windows = []
    for a in np.arange(tq[0], tq[-1] - 10.0 + 1e-9, 10.0):
        m = (tq >= a) & (tq < a + 10.0)
        windows.append(_lag(tq[m], rate_rec[m], t, w_mag)[0])
    ratio, mount, resid, rms_rec, axes, n_turn = _gyro_fit(t, w, lag, rec, t_rec[0], end)
    ratio0, _, resid0, _, _, _ = _gyro_fit(t, w, 0.0, rec, t_rec[0], end)
    r, p, y = (float(x) for x in mount.as_euler("xyz", degrees=True))
    return DotTiming(
        lag,
        cc,
        cc0,
        tuple(windows),
        repeated,
        skipped,
        ratio,
        resid,
        rms_rec,
        (r, p, y),
        tuple(axes),
        n_turn,
        ratio0,
        resid0,
    )


def segment_report(folder: Path, imu: int) -> str:
    """The figures of one DOT on one segment, as one text block."""
    d = dot_timing(folder, imu)
    rpy = d.mount_rpy_deg
    return (
        f"{folder.parent.name}/{folder.name} IMU_{imu}: DOT late by {d.lag_s:+.3f} s (cc {d.cc:.3f}; "
        f"at 0 s: {d.cc_at_0:.3f}); per 10 s: {' '.join(f'{x:+.3f}' for x in d.window_lags_s)}\n"
        f"  stamps: {d.repeated} repeated, {d.skipped} skipped; gyro/record angle over {SPAN_S} s: {d.ratio:.3f} "
        f"({d.spans} spans > 5 deg); DOT->body roll/pitch/yaw {rpy[0]:+.1f}/{rpy[1]:+.1f}/{rpy[2]:+.1f} deg, "
        f"residual {d.residual_deg:.2f} deg rms of {d.rms_deg:.2f}; body axis gain/corr: {', '.join(d.axes)}\n"
        f"  unshifted (0 s): gyro/record angle {d.ratio_at_0:.3f}, residual {d.residual_at_0_deg:.2f} deg rms"
    )


def main() -> None:
    """Print the figures of every DOT of the segments asked for."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", type=Path, default=data_dir() / "ansfl_quadrotor_mimu")
    ap.add_argument("segments", nargs="*", help="e.g. Horizontal/path_11 (default: every folder with a GT.csv)")
    args = ap.parse_args()
    folders = [args.root / s for s in args.segments] or sorted(
        (p.parent for p in args.root.glob("*/path_*/GT.csv")), key=lambda p: (p.parent.name, int(p.name[5:]))
    )
    for f in folders:
        for imu in sorted(int(p.stem[4:]) for p in f.glob("IMU_[0-9].csv")):
            print(segment_report(f, imu), flush=True)


if __name__ == "__main__":
    main()
