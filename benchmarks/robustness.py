# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Reliability campaign of issue 16: readers under malformed input, solvers under sensor faults.

    PYTHONPATH=src python benchmarks/robustness.py [--text-cases 1000] [--binary-cases 300]
        [--cli-cases 10] [--cli-text-cases N --cli-binary-cases N] [--cli-launch exec|fork]
        [--workers 2] [--only READER ...] [--scenarios NAME ...]
        [--skip readers|cli|faults ...] [--details] [--markdown OUT.md]

Part 1, readers in-process: for every reader (``fgnav.testing.campaign.READERS``) the seed log
with one built-in fault or one mutation (truncation, byte flips, NaN/inf, huge values,
duplicated and backward stamps, missing and extra columns, wrong units and encodings, YAML of
wrong shapes ...), each case in a forked worker with a 20 s limit. Part 2: cases of another seed
through the CLI (import / rig check): ``python -m fgnav`` per case (``--cli-launch exec``, a
sample: about 1 s of interpreter start each), or the same entry point in a child forked from
this process (``fork``, about 0.14 s a case: the issue's 1000 per text reader and 300 per binary
format, ``--cli-text-cases 1000 --cli-binary-cases 300``). Part 3: fault scenarios of the
simulated paper flight (``fgnav.sim.faults``), each solved with the default method (combined)
and batch: completion, QC-flagged epochs, share of epochs inside 2 sigma in the fault window and
over the flight, the largest horizontal error in the window, and the true and false rejection
rates of the robust stage against the simulator's labels.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from fgnav.ppk.evaluate import consistency_verdict, effective_sample_size, share_interval  # noqa: E402
from fgnav.sim.faults import SensorFaults  # noqa: E402
from fgnav.testing import campaign  # noqa: E402

# ---- parts 1 and 2: readers --------------------------------------------------------------


def reader_cases(names: Sequence[str], text_cases: int, binary_cases: int, seed: int = 16) -> list[campaign.Case]:
    return [
        c
        for n in names
        for c in campaign.make_cases(n, text_cases if campaign.READERS[n].text else binary_cases, seed=seed)
    ]


def report_readers(results: list[campaign.Result], title: str, details: bool) -> str:
    out = [f"### {title}", "", campaign.table(campaign.tally(results)), ""]
    bad = [r for r in results if r.outcome in ("traceback", "hang", "garbage", "truncation", "bad_message") or r.noisy]
    total = {k: sum(r.outcome == k for r in results) for k in ("traceback", "hang", "garbage", "truncation")}
    out.append(
        f"{len(results)} cases: {total['traceback']} tracebacks, {total['hang']} hangs, "
        f"{total['garbage']} silent garbage, "
        f"{total['truncation']} silent truncations, {sum(r.noisy for r in results)} noisy"
    )
    for r in bad if details else bad[:20]:
        out.append(f"- {r.outcome}: {r.case}: {r.detail[:240]}")
    if not details and len(bad) > 20:
        out.append(f"- ... {len(bad) - 20} more (--details)")
    return "\n".join(out) + "\n"


# ---- part 3: fault scenarios -------------------------------------------------------------


@dataclass(frozen=True)
class Scenario:
    """One fault scenario of the paper flight.

    Attributes:
        name: row label.
        window: ``(start, length)`` where the fault acts (None: the whole flight after 60 s).
        duration_s: flight length.
        stations: simulate the laser and radar stations.
        gnss_outages: GNSS outage windows.
        gnss_gross_errors: number of GNSS gross errors.
        faults: the sensor faults.
        clock_offsets_s: stamp offsets per sensor (``PaperScenario.clock_offsets_s``).
        rig_knows_clock_offsets: the rig's time offsets undo them.
    """

    name: str
    window: tuple[float, float] | None
    duration_s: float = 300.0
    stations: bool = True
    gnss_outages: tuple[tuple[float, float], ...] = ()
    gnss_gross_errors: int = 0
    faults: SensorFaults = field(default_factory=SensorFaults)
    clock_offsets_s: tuple[tuple[str, float], ...] = ()
    rig_knows_clock_offsets: bool = False


# stamps late by 50 ms (GNSS), 20 ms (laser), 100 ms (radar): PaperScenario.clock_offsets_s
CLOCK_OFFSETS = (("gnss", -0.05), ("laser1", -0.02), ("radar1", -0.1))

SCENARIOS = (
    Scenario("gnss outage 10 s (GNSS only)", (150, 10), stations=False, gnss_outages=((150, 10),)),
    Scenario("gnss outage 60 s (GNSS only)", (150, 60), stations=False, gnss_outages=((150, 60),)),
    Scenario("gnss outage 300 s (GNSS only)", (200, 300), 720.0, False, ((200, 300),)),
    Scenario("gnss outage 600 s (GNSS only)", (150, 600), 900.0, False, ((150, 600),)),
    Scenario("gnss outage 60 s (stations aid)", (150, 60), gnss_outages=((150, 60),)),
    Scenario("all aiding lost 60 s", (150, 60), faults=SensorFaults(aiding_outages=((150, 60),))),
    Scenario("gnss jumps 15 m / 30 m", (100, 105), faults=SensorFaults(gnss_jumps=((100, 20, 15.0), (200, 5, 30.0)))),
    Scenario("gnss multipath 8 m for 30 s", (120, 30), faults=SensorFaults(gnss_multipath=((120, 30, 8.0),))),
    Scenario("gnss gross errors (8)", None, gnss_gross_errors=8),
    Scenario("laser false returns 5 %", None, faults=SensorFaults(laser_false_returns=0.05)),
    Scenario("laser occlusions 30 s + 20 s", (100, 120), faults=SensorFaults(laser_occlusions=((100, 30), (200, 20)))),
    Scenario("radar false alarms 0.5/s", None, faults=SensorFaults(radar_false_alarms=0.5)),
    Scenario("radar track swap 20 s", (180, 20), faults=SensorFaults(radar_track_swaps=((180, 20),))),
    Scenario("imu gap 0.1 s", (150, 2.1), faults=SensorFaults(imu_gaps=((150, 0.1),))),
    Scenario("imu gap 1 s", (150, 3), faults=SensorFaults(imu_gaps=((150, 1.0),))),
    Scenario("imu gap 10 s", (150, 12), faults=SensorFaults(imu_gaps=((150, 10.0),))),
    Scenario("imu gap 10 s (GNSS only)", (150, 12), stations=False, faults=SensorFaults(imu_gaps=((150, 10.0),))),
    Scenario("imu duplicated samples 1 %", None, faults=SensorFaults(imu_duplicates=0.01)),
    Scenario("imu saturation 1 s", (150, 6), faults=SensorFaults(imu_saturation=((150, 1.0),))),
    Scenario("clock offsets, rig unaware", None, clock_offsets_s=CLOCK_OFFSETS),
    Scenario("clock offsets, rig knows", None, clock_offsets_s=CLOCK_OFFSETS, rig_knows_clock_offsets=True),
)


@dataclass
class FaultRow:
    scenario: str
    method: str
    completed: str
    epochs: int = 0
    flagged: float = float("nan")
    inside_window: tuple[float, float, float] = (float("nan"),) * 3
    inside_flight: tuple[float, float, float] = (float("nan"),) * 3
    max_err_h: float = float("nan")
    true_rej: float = float("nan")
    false_rej: float = float("nan")
    seconds: float = 0.0
    warnings: int = 0
    z_rms_window: tuple[float, float, float] = (float("nan"),) * 3
    z_att_window: tuple[float, float, float] = (float("nan"),) * 3
    n_eff_window: tuple[float, float, float] = (float("nan"),) * 3
    n_eff_flight: tuple[float, float, float] = (float("nan"),) * 3
    inside_clean: tuple[float, float, float] = (float("nan"),) * 3

    @property
    def basis(self) -> tuple[str, tuple[float, float, float], tuple[float, float, float]]:
        """``(where, shares, independent samples)`` the verdict is judged on: the window, or the
        whole flight when the window holds fewer than 20 epochs."""
        if self.epochs >= 20:
            return "window", self.inside_window, self.n_eff_window
        return "flight", self.inside_flight, self.n_eff_flight

    @property
    def verdict(self) -> str:
        """The shares inside 2 sigma against 90-99 %, with the sampling they carry.

        A share outside the band is a miss only when its 95 % interval (Clopper-Pearson on the
        effective number of independent samples, ``fgnav.ppk.evaluate.consistency_verdict``)
        lies wholly outside it; otherwise the row is "undecided" (not counted as meeting).
        """
        if self.completed != "yes":
            return "FAILS: " + self.completed
        where, shares, n_eff = self.basis
        # the band is judged on whole percents, as the table prints them (99.4 % meets)
        shares = tuple(round(100 * x) / 100 for x in shares)  # type: ignore[assignment]
        v = consistency_verdict(list(shares), list(n_eff))
        lo, hi = round(100 * min(shares)), round(100 * max(shares))
        if v == "sigma too small":
            return f"sigma too small ({where} min {lo} %)"
        if v == "sigma too large":
            return f"sigma too large ({where} max {hi} %)"
        if v == "undecided":
            k = int(np.argmin(shares)) if min(shares) < 0.9 else int(np.argmax(shares))
            share_lo, share_hi = share_interval(shares[k], n_eff[k])
            return (
                f"undecided ({where} {round(100 * shares[k])} % on {'ENU'[k]}, about {round(n_eff[k])} "
                f"independent samples: 95 % interval {round(100 * share_lo)}-{round(100 * share_hi)} %)"
            )
        return "meets 90-99 %"


def _rejections(sim: object, sol: object, method: str) -> tuple[float, float]:
    """True and false rejection rates of the aiding measurements against the simulator's labels."""
    flight, info = sim.flight, sim.info  # type: ignore[attr-defined]
    faulty = info["faulty"]
    streams = [(n, getattr(flight, n)) for n in ("gnss", "laser", "radar") if getattr(flight, n) is not None]
    labels = {n: np.asarray(faulty[n], bool) for n, _ in streams}
    rejected = {n: np.zeros(len(df), bool) for n, df in streams}
    diag, traj = sol.diagnostics, sol.trajectory  # type: ignore[attr-defined]
    if method == "batch":
        if "gnss_rejected_epochs" not in diag:
            return float("nan"), float("nan")
        if "gnss" in rejected:
            rejected["gnss"][diag["gnss_rejected_epochs"]] = True
        if "station_rejected_rows" in diag:
            sids, src = diag["station_rejected_rows"]
            for n, df in streams:
                if n == "gnss":
                    continue
                ids = df["station"].astype(str).to_numpy()
                for sid in np.unique(sids):
                    rows = np.flatnonzero(ids == sid)
                    if len(rows):
                        rejected[n][rows[src[sids == sid]]] = True
    else:
        ex = traj.extra
        if "aiding_rejected_fwd" not in ex:
            return float("nan"), float("nan")
        rej_kf = (np.asarray(ex["aiding_rejected_fwd"]) + np.asarray(ex["aiding_rejected_bwd"])) > 0
        tk = traj.t_s
        bad_kf = np.zeros(len(tk), bool)
        kf_of = {}
        for n, df in streams:
            t = df["t"].to_numpy(float)
            j = np.clip(np.searchsorted(tk, t), 1, len(tk) - 1)
            k = np.where(np.abs(tk[j - 1] - t) <= np.abs(tk[j] - t), j - 1, j)
            near = np.abs(tk[k] - t) <= 0.1 + 1e-6
            kf_of[n] = np.where(near, k, -1)
            bad_kf[k[near & labels[n]]] = True
        for n, _ in streams:
            k = kf_of[n]
            ok = k >= 0
            # keyframe-level: a faulty measurement counts as rejected if its keyframe rejected anything;
            # a clean one as falsely rejected only at keyframes holding no faulty measurement
            rejected[n][ok] = rej_kf[k[ok]] & (labels[n][ok] | ~bad_kf[k[ok]])
    lab = np.concatenate([labels[n] for n, _ in streams]) if streams else np.zeros(0, bool)
    rej = np.concatenate([rejected[n] for n, _ in streams]) if streams else np.zeros(0, bool)
    tr = float(rej[lab].mean()) if lab.any() else float("nan")
    fr = float(rej[~lab].mean()) if (~lab).any() else float("nan")
    return tr, fr


def pooled(rows: list[FaultRow], n_seeds: int) -> FaultRow:
    """One row for a scenario and method over several seeds: the window's epochs pooled.

    A single run's window is one realization of errors correlated over the whole window (an
    outage's drift), so its share inside 2 sigma is close to 0 or 1 whatever the sigma's honesty;
    over seeds the pooled share estimates the probability the 90-99 % target is about.
    """
    ok = [r for r in rows if r.completed == "yes"]
    if not ok:
        return rows[0]

    def mean(attr: str, weight: bool) -> tuple[float, float, float]:
        w = np.array([r.epochs if weight else 1 for r in ok], float)
        x = np.array([getattr(r, attr) for r in ok], float)
        return tuple(float(v) for v in np.average(x, axis=0, weights=w))  # type: ignore[return-value]

    def nanmean(attr: str) -> float:
        x = np.array([getattr(r, attr) for r in ok], float)
        return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")

    done = f"yes ({len(ok)} of {n_seeds} seeds)" if len(ok) < len(rows) else "yes"
    return FaultRow(
        f"{ok[0].scenario} ({n_seeds} seeds)",
        ok[0].method,
        done,
        int(sum(r.epochs for r in ok)),
        nanmean("flagged"),
        mean("inside_window", True),
        mean("inside_flight", False),
        float(max(r.max_err_h for r in ok)),
        nanmean("true_rej"),
        nanmean("false_rej"),
        float(sum(r.seconds for r in ok)),
        int(sum(r.warnings for r in ok)),
        tuple(  # type: ignore[arg-type]
            float(v)
            for v in np.sqrt(
                np.average(np.array([r.z_rms_window for r in ok]) ** 2, axis=0, weights=[r.epochs for r in ok])
            )
        ),
        tuple(  # type: ignore[arg-type]
            float(v)
            for v in np.sqrt(
                np.average(np.array([r.z_att_window for r in ok]) ** 2, axis=0, weights=[r.epochs for r in ok])
            )
        ),
        tuple(float(v) for v in np.sum([r.n_eff_window for r in ok], axis=0)),  # type: ignore[arg-type]
        tuple(float(v) for v in np.sum([r.n_eff_flight for r in ok], axis=0)),  # type: ignore[arg-type]
        mean("inside_clean", True),
    )


def _attitude_z(truth: object, tr: object, w: np.ndarray) -> tuple[float, float, float]:
    """RMS of the attitude error over its 1-sigma per body axis in the window (NaN without attitude sigmas)."""
    from scipy.spatial.transform import Rotation, Slerp

    from fgnav.frames import log_so3

    sig = getattr(tr, "sigma_att", None)
    if sig is None or not w.any():
        return (float("nan"),) * 3
    R_true = Slerp(truth.t_s, Rotation.from_matrix(truth.enu_R_body))(tr.t_s[w]).as_matrix()  # type: ignore[attr-defined]
    e = log_so3(np.swapaxes(R_true, 1, 2) @ tr.enu_R_body[w])  # type: ignore[attr-defined]
    return tuple(float(v) for v in np.sqrt(np.mean((e / sig[w]) ** 2, axis=0)))  # type: ignore[return-value]


def _clean_share(sc: Scenario, seed: int, bias_walk: bool) -> tuple[float, float, float]:
    """Share inside 2 sigma per axis in the scenario's window of the same flight without its faults (batch)."""
    from fgnav import ppk
    from fgnav.sim.paper import PaperScenario, simulate_paper_flight

    sim = simulate_paper_flight(
        PaperScenario(seed=seed, duration_s=sc.duration_s, laser=sc.stations, radar=sc.stations, bias_walk=bias_walk)
    )
    tr = ppk.solve(sim.flight, sim.rig, method="batch").trajectory
    err, w = _window_errors(sc, sim.truth, tr)
    inside = np.abs(err) <= 2 * tr.sigma_p
    return tuple(float(v) for v in inside[w].mean(axis=0))  # type: ignore[return-value]


def _window_errors(sc: Scenario, truth: object, tr: object) -> tuple[np.ndarray, np.ndarray]:
    """``(position error at the trajectory's epochs, mask of the scenario's window)``."""
    t, P = truth.t_s, truth.enu_p  # type: ignore[attr-defined]
    p = np.column_stack([np.interp(tr.t_s, t, P[:, i]) for i in range(3)])  # type: ignore[attr-defined]
    a, b = sc.window if sc.window is not None else (60.0, sc.duration_s)
    w = (tr.t_s >= a) & (tr.t_s <= a + b)  # type: ignore[attr-defined]
    return tr.enu_p - p, w  # type: ignore[attr-defined]


def run_scenario(
    sc: Scenario,
    seed: int,
    methods: Sequence[str] = ("combined", "batch"),
    bias_walk: bool = False,
    control: bool = False,
) -> list[FaultRow]:
    from fgnav import ppk
    from fgnav.sim.paper import PaperScenario, simulate_paper_flight

    clean = _clean_share(sc, seed, bias_walk) if control else (float("nan"),) * 3

    sim = simulate_paper_flight(
        PaperScenario(
            seed=seed,
            duration_s=sc.duration_s,
            laser=sc.stations,
            radar=sc.stations,
            gnss_outages=sc.gnss_outages,
            gnss_gross_errors=sc.gnss_gross_errors,
            faults=sc.faults,
            clock_offsets_s=sc.clock_offsets_s,
            rig_knows_clock_offsets=sc.rig_knows_clock_offsets,
            bias_walk=bias_walk,
        )
    )
    rows = []
    for method in methods:
        t0 = time.perf_counter()
        try:
            sol = ppk.solve(sim.flight, sim.rig, method=method)
        except Exception as err:  # the benchmark records what a user would see
            msg = str(err).strip().splitlines()
            rows.append(FaultRow(sc.name, method, f"{type(err).__name__}: {(msg[0] if msg else '')[:80]}"))
            continue
        dt = time.perf_counter() - t0
        tr = sol.trajectory
        truth = sim.truth
        err, w = _window_errors(sc, truth, tr)
        inside = np.abs(err) <= 2 * tr.sigma_p
        flagged = float("nan")
        if method == "combined" and "gnss_available" in tr.extra:
            ex = {k: np.asarray(v, float) for k, v in tr.extra.items()}
            flag = (ex["gnss_available"] == 0) | ((ex["aiding_rejected_fwd"] + ex["aiding_rejected_bwd"]) > 0)
            if "aided" in ex:
                flag |= ex["aided"] == 0
            if "sep_flag" in ex:
                flag |= ex["sep_flag"] > 0
            if "imu_gap" in ex:
                flag |= ex["imu_gap"] > 0
            if "gnss_err_flag" in ex:
                flag |= ex["gnss_err_flag"] > 0
            flagged = float(flag[w].mean()) if w.any() else float("nan")
        trr, frr = _rejections(sim, sol, method)
        rows.append(
            FaultRow(
                sc.name,
                method,
                "yes",
                int(w.sum()),
                flagged,
                tuple(inside[w].mean(axis=0)) if w.any() else (float("nan"),) * 3,
                tuple(inside.mean(axis=0)),
                float(np.hypot(err[w, 0], err[w, 1]).max()) if w.any() else float("nan"),
                trr,
                frr,
                dt,
                len(sim.flight.meta.get("warnings", [])),
                tuple(np.sqrt(np.mean((err[w] / tr.sigma_p[w]) ** 2, axis=0))) if w.any() else (float("nan"),) * 3,
                _attitude_z(truth, tr, w),
                tuple(effective_sample_size(err[w, i] / tr.sigma_p[w, i]) for i in range(3)),  # type: ignore[arg-type]
                tuple(effective_sample_size(err[:, i] / tr.sigma_p[:, i]) for i in range(3)),  # type: ignore[arg-type]
                clean,
            )
        )
    return rows


def _pct(x: float) -> str:
    return "-" if x != x else f"{100 * x:.0f}"


def report_faults(rows: list[FaultRow]) -> str:
    head = (
        "| scenario | method | completes | window epochs | QC-flagged % | inside 2σ E/N/U % (window) | "
        "inside 2σ E/N/U % (flight) | inside 2σ E/N/U % (same window, no fault; batch) | "
        "error/σ RMS E/N/U (window) | attitude error/σ RMS x/y/z (window) | "
        "max horiz. error (window) m | true rej. % | "
        "false rej. % | independent samples E/N/U (verdict basis) | verdict |"
    )
    out = ["### Fault scenarios (paper flight, seed as given; with --seeds, the windows of N seeds pooled)", "", head]
    out.append("|" + "---|" * 15)
    for r in rows:
        out.append(
            f"| {r.scenario} | {r.method} | {r.completed} | {r.epochs} | {_pct(r.flagged)} | "
            f"{'/'.join(_pct(x) for x in r.inside_window)} | {'/'.join(_pct(x) for x in r.inside_flight)} | "
            f"{'/'.join(_pct(x) for x in r.inside_clean)} | "
            f"{'/'.join('-' if x != x else f'{x:.2f}' for x in r.z_rms_window)} | "
            f"{'/'.join('-' if x != x else f'{x:.2f}' for x in r.z_att_window)} | "
            f"{'-' if r.max_err_h != r.max_err_h else f'{r.max_err_h:.2f}'} | "
            f"{_pct(r.true_rej)} | {_pct(r.false_rej)} | "
            f"{'/'.join('-' if x != x else f'{x:.0f}' for x in r.basis[2])} | "
            f"{r.verdict} |"
        )
    meets = sum(r.verdict.startswith("meets") for r in rows)
    undecided = sum(r.verdict.startswith("undecided") for r in rows)
    out += [
        "",
        f"{meets} of {len(rows)} runs meet the 90-99 % target, {len(rows) - meets - undecided} miss it, "
        f"{undecided} are undecided (a share outside the band whose 95 % interval reaches it: more seeds decide).",
    ]
    return "\n".join(out) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--text-cases", type=int, default=1000, help="cases per text reader")
    ap.add_argument("--binary-cases", type=int, default=300, help="cases per binary format")
    ap.add_argument("--cli-cases", type=int, default=10, help="cases per reader through the CLI")
    ap.add_argument(
        "--cli-text-cases", type=int, default=None, help="cases per text reader through the CLI (default --cli-cases)"
    )
    ap.add_argument(
        "--cli-binary-cases",
        type=int,
        default=None,
        help="cases per binary format through the CLI (default --cli-cases)",
    )
    ap.add_argument(
        "--cli-launch",
        choices=("exec", "fork"),
        default="exec",
        help="exec: a new python -m fgnav per case; fork: the same CLI entry point in a child forked from a parent "
        "that imported it (campaign.run_cli_cases), about 0.14 s a case instead of 1 s",
    )
    ap.add_argument(
        "--case-seed",
        type=int,
        default=None,
        help="seed of the readers' cases (default: 16 in-process, 61 through the CLI, two different samples)",
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", nargs="*", default=None, help="readers to run (names of the table)")
    ap.add_argument("--scenarios", nargs="*", default=None, help="fault scenarios to run (name prefixes)")
    ap.add_argument("--skip", nargs="*", default=(), choices=("readers", "cli", "faults"))
    ap.add_argument("--seed", type=int, default=2024, help="simulation seed of the fault scenarios")
    ap.add_argument(
        "--seeds", type=int, default=1, help="fault scenarios: seeds seed..seed+N-1, the windows pooled (one row each)"
    )
    ap.add_argument("--methods", nargs="+", default=["combined", "batch"], choices=["combined", "batch"])
    ap.add_argument(
        "--bias-walk",
        action="store_true",
        help="fault scenarios: the simulated IMU biases walk as the rig declares (PaperScenario.bias_walk)",
    )
    ap.add_argument(
        "--control",
        action="store_true",
        help="fault scenarios: also solve each seed's flight without its faults (batch) and report its share "
        "inside 2 sigma in the same window (what the fault changed, against what that window shows anyway)",
    )
    ap.add_argument("--details", action="store_true", help="list every failing case")
    ap.add_argument("--markdown", type=Path, default=None, help="also write the report here")
    args = ap.parse_args(argv)
    names = args.only or list(campaign.READERS)
    parts = []
    t_all = time.perf_counter()
    if "readers" not in args.skip:
        t0 = time.perf_counter()
        seed = 16 if args.case_seed is None else args.case_seed
        res = campaign.run_cases(reader_cases(names, args.text_cases, args.binary_cases, seed), workers=args.workers)
        parts.append(report_readers(res, f"Readers, in-process ({time.perf_counter() - t0:.0f} s)", args.details))
        print(parts[-1], flush=True)
    n_text = args.cli_cases if args.cli_text_cases is None else args.cli_text_cases
    n_binary = args.cli_cases if args.cli_binary_cases is None else args.cli_binary_cases
    if "cli" not in args.skip and max(n_text, n_binary) > 0:
        t0 = time.perf_counter()
        cases = reader_cases(names, n_text, n_binary, 61 if args.case_seed is None else args.case_seed)
        res = campaign.run_cli_cases(cases, workers=args.workers, launch=args.cli_launch)
        how = "python -m fgnav" if args.cli_launch == "exec" else "the CLI entry point, forked"
        parts.append(
            report_readers(res, f"Readers, through the CLI ({how}; {time.perf_counter() - t0:.0f} s)", args.details)
        )
        print(parts[-1], flush=True)
    if "faults" not in args.skip:
        rows: list[FaultRow] = []
        chosen = [sc for sc in SCENARIOS if not args.scenarios or any(sc.name.startswith(p) for p in args.scenarios)]
        # every (scenario, seed) is one independent job: spread over --workers processes, results
        # collected in order (the same numbers whatever the worker count)
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=max(1, args.workers)) as ex:
            jobs = {
                (i, k): ex.submit(run_scenario, sc, args.seed + k, args.methods, args.bias_walk, args.control)
                for i, sc in enumerate(chosen)
                for k in range(args.seeds)
            }
            for i, sc in enumerate(chosen):
                runs = [jobs[(i, k)].result() for k in range(args.seeds)]
                new = [
                    pooled([r[j] for r in runs], args.seeds) if args.seeds > 1 else runs[0][j]
                    for j in range(len(runs[0]))
                ]
                rows += new
                print(
                    f"  {sc.name}: " + "; ".join(f"{r.method} {r.verdict} ({r.seconds:.1f} s)" for r in new), flush=True
                )
        parts.append(report_faults(rows))
        print(parts[-1], flush=True)
    print(f"total {time.perf_counter() - t_all:.0f} s")
    if args.markdown is not None:
        args.markdown.write_text("\n".join(parts), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
