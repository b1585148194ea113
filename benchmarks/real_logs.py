"""Every real log of ``../shared/data`` with an IMU and GNSS through ``fgnav solve``, as a user would.

Each log is solved from the command line (``python -m fgnav solve LOG --rig RIG --method M``) with
a rig written from the log's documentation only (``examples/rigs/*.yaml``; every number's source is
in the file's comments), and the trajectory is compared with what the log itself says:

- its GNSS: mean/max horizontal distance of the solution (antenna point) to the fixes, and the
  share of fixes inside 2 sigma per axis (sigma: the solution's and the fix's, combined); the
  solution at the fix epochs is the dense output (the IMU integrated between the keyframes, as
  ``fgnav export --rate`` gives it; ``--linear``: the keyframes interpolated, as before 2026-12-23);
- its onboard attitude (ArduPilot ``ATT``, PX4 ``vehicle_attitude``, ROS ``Imu.orientation``, the DJI
  flight record's compass heading): median absolute roll/pitch/yaw difference;
- for the RTKLIB drive (GNSS decimated to 1 Hz, three 20-30 s windows withheld), the KITTI drive
  of gtsam's example data (positions in a local frame, ``--local-origin``; three 30 s windows
  withheld) and the ansfl segments (GNSS made from the flight record, 10 s gap): the withheld
  fixes / the flight record.

One table per log, one row per method: completes?, alignment source and sigma, attitude and
position figures, noise scale factors (trajectory header ``noise_scale``). A method that fails is a
row with its one-line error. Run::

    python benchmarks/real_logs.py [--methods batch,ekf,combined] [--logs ardupilot,px4,husky,rtklib,walk,kitti,ansfl]
        [--markdown out.md] [--no-noise-estimation] [--linear]
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from fgnav.frames import geodetic2enu, matrix2rpy, wrap_angle  # noqa: E402
from fgnav.io import load_flight  # noqa: E402
from fgnav.io.flight import Flight, write_flight_csv  # noqa: E402
from fgnav.io.trajectory import Trajectory, read_trajectory  # noqa: E402
from fgnav.rig import Rig, load_rig, save_rig  # noqa: E402

RIGS = ROOT / "examples" / "rigs"
DEG = math.pi / 180.0


def data_dir() -> Path:
    """``FGNAV_DATA`` or ``../shared/data`` beside the checkout."""
    env = os.environ.get("FGNAV_DATA")
    if env:
        return Path(env)
    for p in (ROOT.parent / "shared" / "data", ROOT.parents[1] / "shared" / "data"):
        if p.is_dir():
            return p
    return ROOT.parent / "shared" / "data"


@dataclass
class Case:
    """One log to solve.

    Attributes:
        name: table title.
        flight: what ``fgnav solve`` reads (a log file or a flight folder).
        rig: rig file.
        group: ``--logs`` group.
        ref_gnss: the fixes to score against (the log's own, or the withheld ones), as a Flight's gnss table.
        used_gnss: whether ``ref_gnss`` were used by the solver (residuals) or withheld (errors).
        attitude: onboard attitude for the comparison ``(t, enu_R_body)``, or None.
        truth: ``(t, enu at the trajectory origin's frame computed later, yaw_rad)`` for ansfl, or None.
        static: a static log (compare roll/pitch only; yaw is unobservable).
    """

    name: str
    flight: Path
    rig: Path
    group: str
    ref_gnss: object = None
    used_gnss: bool = True
    attitude: tuple[np.ndarray, np.ndarray] | None = None
    truth: tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float, float]] | None = None
    static: bool = False
    notes: list[str] = field(default_factory=list)


def onboard_attitude(fl: Flight, rig_path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """The log's attitude stream as body attitudes (the rig's mounting applied)."""
    from scipy.spatial.transform import Rotation

    a = fl.attitude
    if a is None or not len(a):
        return None
    rig = load_rig(rig_path)
    q = a[["qx", "qy", "qz", "qw"]].to_numpy(float)
    R = Rotation.from_quat(q).as_matrix() @ rig.imu.R_mount.T
    return a["t"].to_numpy(float), R


def cases(data: Path, tmp: Path, groups: set[str]) -> list[Case]:
    """The logs (flight folders are written into ``tmp`` where a conversion step is needed)."""
    out: list[Case] = []

    def add_log(name: str, path: Path, rig: str, group: str, *, static: bool = False) -> None:
        if group not in groups:
            return
        if not path.exists():
            print(f"missing: {path}", file=sys.stderr)
            return
        fl = _flight(path)
        out.append(
            Case(
                name,
                path,
                RIGS / rig,
                group,
                ref_gnss=fl.gnss,
                attitude=onboard_attitude(fl, RIGS / rig),
                static=static,
            )
        )

    add_log(
        "ArduCopter CubeOrange .bin (uob 2023-07-06)",
        data / "uob_mav_log_data_science" / "2023-07-06_10-12-18.bin",
        "ardupilot_cubeorange.yaml",
        "ardupilot",
    )
    add_log(
        "PX4 FMU-V6C fixed wing on the ground (foxglove test_ulog.ulg)",
        data / "foxglove_mcap" / "test_ulog.ulg",
        "px4_fmu_v6c_fixed_wing.yaml",
        "px4",
        static=True,
    )
    add_log(
        "PX4 CubeOrange VTOL armed (pyulog sample_log_small.ulg)",
        data / "pyulog" / "sample_log_small.ulg",
        "px4_cubeorange_vtol.yaml",
        "px4",
        static=True,
    )
    add_log(
        "PX4 FMU-V5 quad armed (roboto test.ulg)",
        data / "roboto_px4_actions" / "test.ulg",
        "px4_fmu_v5_quad.yaml",
        "px4",
        static=True,
    )
    rl = data / "robot_localization"
    add_log("Husky ROS 1 bag (test1.bag)", rl / "test1.bag", "husky_robot_localization.yaml", "husky")
    add_log("Husky ROS 2 MCAP (test1_ros2_mcap)", rl / "test1_ros2_mcap", "husky_robot_localization.yaml", "husky")
    add_log(
        "Husky ROS 2 sqlite3, first 60 s (test1_first60s_ros2_sqlite3)",
        rl / "test1_first60s_ros2_sqlite3",
        "husky_robot_localization.yaml",
        "husky",
    )
    if "rtklib" in groups:
        from realdata import RTKLIB_DRIVE, rtklib_drive, rtklib_gnss_split, rtklib_rig

        if (data / RTKLIB_DRIVE).exists():
            fl = rtklib_drive(data)
            g = fl.gnss
            used, inwin = rtklib_gnss_split(g)
            folder = tmp / "rtklib_drive_1hz_withheld"
            write_flight_csv(Flight(imu=fl.imu, gnss=g[used].reset_index(drop=True), meta=fl.meta), folder)
            ref = g[inwin & (g["q"] == 1)].reset_index(drop=True)
            out.append(
                Case(
                    "RTKLIB car drive, published densities (1 Hz GNSS, 3 windows withheld)",
                    folder,
                    RIGS / "rtklib_drive_0708.yaml",
                    "rtklib",
                    ref_gnss=ref,
                    used_gnss=False,
                )
            )
            hand = save_rig(rtklib_rig(3.0), tmp / "rtklib_hand_tuned.yaml")  # the published densities x3
            out.append(
                Case(
                    "RTKLIB car drive, hand-tuned densities x3 (reference for the published ones)",
                    folder,
                    hand,
                    "rtklib",
                    ref_gnss=ref,
                    used_gnss=False,
                    notes=["hand"],
                )
            )
    if "walk" in groups:
        from realdata import RTKLIB_WALK, rtklib_walk, walk_gnss_split

        add_log(
            "RTKLIB handheld walk (walk_0827), every fix used",
            data / RTKLIB_WALK,
            "rtklib_walk_0827.yaml",
            "walk",
        )
        if (data / RTKLIB_WALK).exists():
            fl = rtklib_walk(data)
            g = fl.gnss
            assert g is not None
            used, inwin = walk_gnss_split(g)
            folder = tmp / "rtklib_walk_withheld"
            write_flight_csv(Flight(imu=fl.imu, gnss=g[used].reset_index(drop=True), meta=fl.meta), folder)
            out.append(
                Case(
                    "RTKLIB handheld walk (walk_0827), three 5 s windows withheld",
                    folder,
                    RIGS / "rtklib_walk_0827.yaml",
                    "walk",
                    ref_gnss=g[inwin & (g["q"] == 1)].reset_index(drop=True),
                    used_gnss=False,
                )
            )
    if "kitti" in groups:
        from realdata import KITTI, KITTI_WINDOWS, in_windows, kitti_drive

        if (data / KITTI).exists():
            fl = kitti_drive(data)
            g = fl.gnss
            assert g is not None
            folder = tmp / "kitti"
            write_flight_csv(fl, folder)
            out.append(
                Case(
                    "KITTI OXTS RT3003 (gtsam example data), every fix used",
                    folder,
                    RIGS / "kitti_gtsam.yaml",
                    "kitti",
                    ref_gnss=g,
                )
            )
            inwin = in_windows(g["t"].to_numpy(), KITTI_WINDOWS)
            folder = tmp / "kitti_withheld"
            write_flight_csv(Flight(imu=fl.imu, gnss=g[~inwin].reset_index(drop=True), meta=fl.meta), folder)
            out.append(
                Case(
                    "KITTI OXTS RT3003 (gtsam example data), three 30 s windows withheld",
                    folder,
                    RIGS / "kitti_gtsam.yaml",
                    "kitti",
                    ref_gnss=g[inwin].reset_index(drop=True),
                    used_gnss=False,
                )
            )
    if "ansfl" in groups:
        from realdata import ANSFL_SEGMENTS, ansfl_flight, ansfl_timed_rig

        for seg in ANSFL_SEGMENTS:
            if not (data / "ansfl_quadrotor_mimu" / seg).exists():
                continue
            af = ansfl_flight(data, seg)
            folder = tmp / ("ansfl_" + seg.replace("/", "_"))
            write_flight_csv(af.flight, folder)
            title = f"ansfl DJI Phantom 4 + Xsens DOT, {seg} (GNSS from the flight record, 1 Hz, 10 s gap)"
            truth = (af.truth_t_s, af.truth_enu, np.radians(af.truth_yaw_deg), af.origin)
            rig_path = RIGS / "ansfl_xsens_dot.yaml"
            out.append(Case(title, folder, rig_path, "ansfl", ref_gnss=af.flight.gnss, truth=truth))
            # the same with the IMU offset of `fgnav calib time --into-imu` where the flight
            # determines it (the dataset's IMU-to-record alignment is off by 0.42 s on path_11)
            timed, est = ansfl_timed_rig(af.flight, load_rig(rig_path))
            if timed.imu.time_offset_s != 0.0:
                name = f"ansfl_{seg.replace('/', '_')}_calib_time.yaml"
                how = f"imu.time_offset_s {timed.imu.time_offset_s:+.3f} s from `fgnav calib time --into-imu`"
                out.append(
                    Case(
                        f"{title[:-1]}; {how}, 1-sigma {est.sigma_s['gnss'] * 1e3:.1f} ms)",
                        folder,
                        save_rig(timed, tmp / name),
                        "ansfl",
                        ref_gnss=af.flight.gnss,
                        truth=truth,
                    )
                )
    return out


@dataclass
class Row:
    """One method's figures on one log."""

    method: str
    ok: bool
    seconds: float
    error: str = ""
    alignment: str = ""
    att_med_deg: tuple[float, float, float] | None = None
    pos_mean_max: tuple[float, float] | None = None
    inside_2s: float | None = None
    noise_scale: str = ""
    max_sigma_h: float | None = None
    yaw_course: float | None = None
    gap_check: str = "-"
    lost_aiding: bool = False


def _interp_R(t_ref: np.ndarray, R_ref: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from scipy.spatial.transform import Rotation, Slerp

    keep = (t >= t_ref[0]) & (t <= t_ref[-1])
    order = np.argsort(t_ref)
    t_ref, R_ref = t_ref[order], R_ref[order]
    u = np.r_[True, np.diff(t_ref) > 0]
    s = Slerp(t_ref[u], Rotation.from_matrix(R_ref[u]))
    return keep, s(t[keep]).as_matrix()


LINEAR = False
"""``--linear``: the solution at the fix epochs by linear interpolation of the keyframes (before
2026-12-23): through a car's turn or a walker's steps between the 1 s keyframes of an outage
that is the chord, not the trajectory (``tests/ppk/test_dense_real.py``: 11 cm against 1.3 cm)."""


@functools.cache
def _flight(path: Path) -> Flight:
    """A log as imported, once per log (the cases and the dense output of every method read it)."""
    return load_flight(path)


def _dense_at(case: Case, tr: Trajectory, rig: Rig, t: np.ndarray) -> tuple[np.ndarray, np.ndarray | None] | None:
    """Antenna positions and the solution's 1-sigma at ``t`` from the dense output (IMU integrated between keyframes).

    What a user gets with ``fgnav export --rate`` or at event epochs (``docs/export.md``); None if
    the trajectory cannot be densified (the reason printed).
    """
    from fgnav.errors import FgnavError
    from fgnav.ppk.dense import dense_output
    from fgnav.ppk.poi import transfer

    try:
        d = transfer(dense_output(tr, _flight(Path(case.flight)), rig, times_s=t), np.array(rig.gnss.lever_arm, float))
    except (FgnavError, ValueError) as err:
        print(f"  {case.name}: dense output failed ({err}); keyframes interpolated", file=sys.stderr)
        return None
    if len(d.t_s) != len(t):
        return None
    return d.enu_p, d.sigma_p


def score(case: Case, tr: Trajectory) -> dict[str, object]:
    """Attitude and position figures of a trajectory against the log."""
    out: dict[str, object] = {}
    rig = load_rig(case.rig)
    lever = np.array(rig.gnss.lever_arm, float)
    if case.attitude is not None:
        keep, Rref = _interp_R(case.attitude[0], case.attitude[1], tr.t_s)
        if keep.any():
            d = matrix2rpy(Rref) - tr.rpy[keep]
            med = np.degrees(np.median(np.abs(wrap_angle(d)), axis=0))
            out["att"] = (float(med[0]), float(med[1]), float(med[2]))
    if case.truth is not None:
        t_gt, enu_gt, yaw_gt, origin = case.truth
        keep = (tr.t_s >= t_gt[0]) & (tr.t_s <= t_gt[-1])
        yaw_ref = np.interp(tr.t_s[keep], t_gt, np.unwrap(yaw_gt))
        out["att"] = (math.nan, math.nan, float(np.degrees(np.median(np.abs(wrap_angle(tr.rpy[keep, 2] - yaw_ref))))))
        geo = tr.geodetic()[keep]
        est = geodetic2enu(geo[:, 0], geo[:, 1], geo[:, 2], origin)
        ref = np.column_stack([np.interp(tr.t_s[keep], t_gt, enu_gt[:, k]) for k in range(3)])
        eh = np.linalg.norm(est[:, :2] - ref[:, :2], axis=1)
        out["pos"] = (float(eh.mean()), float(eh.max()))
        if tr.sigma_p is not None:
            e = est - ref
            s = tr.sigma_p[keep]
            out["inside"] = float(np.mean(np.abs(e) <= 2.0 * s))
        return out
    g = case.ref_gnss
    if g is None or not len(g):
        return out
    if rig.vehicle is not None and rig.vehicle.value == "ground" and case.used_gnss:
        out["course"] = _yaw_vs_course(g, tr, rig.gnss.time_offset_s)
    tg = g["t"].to_numpy(float) + rig.gnss.time_offset_s
    keep = (tg >= tr.t_s[0]) & (tg <= tr.t_s[-1])
    tg = tg[keep]
    zg = geodetic2enu(g["lat"].to_numpy()[keep], g["lon"].to_numpy()[keep], g["h"].to_numpy()[keep], tr.origin)
    at = None if LINEAR else _dense_at(case, tr, rig, tg)
    if at is None:  # the keyframes linearly interpolated (--linear, or no dense output)
        p = np.column_stack([np.interp(tg, tr.t_s, tr.enu_p[:, k]) for k in range(3)])
        idx = np.clip(np.searchsorted(tr.t_s, tg), 0, len(tr.t_s) - 1)
        p = p + tr.enu_R_body[idx] @ lever
        s_at = None
        if tr.sigma_p is not None:
            s_at = np.column_stack([np.interp(tg, tr.t_s, tr.sigma_p[:, k]) for k in range(3)])
    else:
        p, s_at = at
    e = p - zg
    eh = np.hypot(e[:, 0], e[:, 1])
    out["pos"] = (float(eh.mean()), float(eh.max()))
    if s_at is not None:
        s_tr = s_at
        if case.used_gnss and {"std_e", "std_n", "std_u"} <= set(g.columns):
            s_fix = g[["std_e", "std_n", "std_u"]].to_numpy(float)[keep]
            s = np.sqrt(s_tr**2 + np.nan_to_num(s_fix, nan=0.0) ** 2)
        else:
            s = s_tr
        out["inside"] = float(np.mean(np.abs(e) <= 2.0 * s))
        out["max_sigma_h"] = float(np.median(np.hypot(s_tr[:, 0], s_tr[:, 1])))
    return out


def yaw_minus_course(g, tr: Trajectory, dt_off: float, window_s: float = 4.0) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """The trajectory's yaw minus the GNSS course [rad] at the middle ``t`` [s] of each ``window_s`` of fixes.

    Only windows faster than 1 m/s inside the trajectory (a ground vehicle's course is its heading there).
    """
    t = g["t"].to_numpy(float) + dt_off
    p = geodetic2enu(g["lat"].to_numpy(), g["lon"].to_numpy(), g["h"].to_numpy(), tr.origin)
    k = np.searchsorted(t, t + window_s)
    ok = k < len(t)
    d = p[k[ok]] - p[ok]
    dt = t[k[ok]] - t[ok]
    fast = np.hypot(d[:, 0], d[:, 1]) / dt > 1.0
    tm = 0.5 * (t[k[ok]] + t[ok])
    inside = fast & (tm >= tr.t_s[0]) & (tm <= tr.t_s[-1])
    course = np.arctan2(d[inside, 1], d[inside, 0])
    yaw = np.interp(tm[inside], tr.t_s, np.unwrap(tr.rpy[:, 2]))
    return tm[inside], wrap_angle(yaw - course)


def _yaw_vs_course(g, tr: Trajectory, dt_off: float, window_s: float = 4.0) -> float:  # type: ignore[no-untyped-def]
    """Median |yaw - GNSS course| [deg] (:func:`yaw_minus_course`), NaN without a fast window."""
    _, e = yaw_minus_course(g, tr, dt_off, window_s)
    return float(np.degrees(np.median(np.abs(e)))) if len(e) else math.nan


def run(case: Case, method: str, tmp: Path, extra: list[str]) -> Row:
    """Solve one case with one method through the CLI and score it."""
    out = tmp / f"{abs(hash((case.name, method, case.rig)))}.csv"
    cmd = [
        sys.executable,
        "-m",
        "fgnav",
        "solve",
        str(case.flight),
        "--rig",
        str(case.rig),
        "--method",
        method,
        "-o",
        str(out),
        "--overwrite",
        *extra,
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1800)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        lines = [x for x in (r.stderr + r.stdout).strip().splitlines() if x.strip()]
        msg = lines[-1] if lines else f"exit {r.returncode}"
        if len(lines) > 5:
            msg = f"{len(lines)}-line output ending: {msg}"
        return Row(method, False, dt, error=msg[:200])
    tr = read_trajectory(out)
    notes = str(tr.meta.get("notes", ""))
    al = next((s.strip() for s in notes.split(";") if s.strip().startswith("alignment:")), "")
    sc = score(case, tr)
    return Row(
        method,
        True,
        dt,
        gap_check=_gap_check(notes, tr.meta),
        alignment=al.replace("alignment: ", ""),
        att_med_deg=sc.get("att"),  # type: ignore[arg-type]
        pos_mean_max=sc.get("pos"),  # type: ignore[arg-type]
        inside_2s=sc.get("inside"),  # type: ignore[arg-type]
        noise_scale=str(tr.meta.get("noise_scale", "-")),
        max_sigma_h=sc.get("max_sigma_h"),  # type: ignore[arg-type]
        yaw_course=sc.get("course"),  # type: ignore[arg-type]
        lost_aiding="lost_aiding" in tr.meta,
    )


def _gap_check(notes: str, meta: Mapping[str, object]) -> str:
    """The gap check's outcome for the table: its scale, kept (with the test's RMS), not run, or - (no gaps)."""
    line = next((x for x in notes.split("; ") if x.startswith("gap check:")), "")
    if not line:
        return "-"
    if "not run" in line:
        return "not run"
    rms = re.search(r"error/sigma RMS ([0-9.]+)", line)
    r = rms.group(1) if rms else "?"
    if "sigma growth" in line:
        return f"x{float(str(meta.get('gap_sigma_scale', 'nan'))):.2f} (RMS {r})"
    return f"kept (RMS {r})"


def table(case: Case, rows: list[Row]) -> str:
    """Markdown table of one case."""
    fixes = "withheld fixes" if not case.used_gnss else ("flight record" if case.truth is not None else "log GNSS")
    att = "roll/pitch/yaw vs " + ("flight record (yaw)" if case.truth is not None else "onboard attitude")
    lines = [
        f"### {case.name}",
        "",
        f"`{case.flight.name}` with `{case.rig.name}`",
        "",
        f"| method | completes | s | alignment | {att} median deg | horiz. vs {fixes} mean/max m "
        f"| inside 2 sigma | median sigma_h m | noise scale | gap check |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if not r.ok:
            lines.append(f"| {r.method} | **no**: {r.error} | {r.seconds:.0f} | | | | | | | |")
            continue
        a = "-" if r.att_med_deg is None else "/".join("-" if math.isnan(x) else f"{x:.2f}" for x in r.att_med_deg)
        if r.yaw_course is not None:
            a += f" (yaw vs GNSS course {r.yaw_course:.2f})"
        p = "-" if r.pos_mean_max is None else f"{r.pos_mean_max[0]:.3f} / {r.pos_mean_max[1]:.3f}"
        ins = "-" if r.inside_2s is None else f"{100 * r.inside_2s:.0f} %"
        sh = "-" if r.max_sigma_h is None else f"{r.max_sigma_h:.3f}"
        done = "yes, lost aiding" if r.lost_aiding else "yes"  # the EKF's gate forced a stream back in
        lines.append(
            f"| {r.method} | {done} | {r.seconds:.0f} | {r.alignment} | {a} | {p} | {ins} | {sh} | {r.noise_scale} "
            f"| {r.gap_check} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    """Run the cases and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--methods", default="batch,ekf,combined")
    ap.add_argument("--logs", default="ardupilot,px4,husky,rtklib,walk,kitti,ansfl")
    ap.add_argument("--markdown", type=Path, default=None)
    ap.add_argument("--no-noise-estimation", action="store_true", help="pass --no-noise-estimation to fgnav solve")
    ap.add_argument("--no-gap-check", action="store_true", help="pass --no-gap-check to fgnav solve")
    ap.add_argument(
        "--linear", action="store_true", help="the solution at the fix epochs by linear interpolation of the keyframes"
    )
    args = ap.parse_args()
    global LINEAR
    LINEAR = args.linear
    extra = ["--no-noise-estimation"] if args.no_noise_estimation else []
    extra += ["--no-gap-check"] if args.no_gap_check else []
    data = data_dir()
    text = [f"Real logs through `fgnav solve` (data: {data}; methods {args.methods})\n"]
    print(text[0], flush=True)
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        for case in cases(data, tmp, set(args.logs.split(","))):
            rows = [run(case, m, tmp, extra) for m in args.methods.split(",")]
            t = table(case, rows)
            print(t, flush=True)
            text.append(t)
    if args.markdown:
        args.markdown.write_text("\n".join(text))


if __name__ == "__main__":
    main()
