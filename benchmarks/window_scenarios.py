# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Sliding-window scenarios of issue 3: forward, backward, combined against batch (and EKF).

Run: ``PYTHONPATH=src python benchmarks/window_scenarios.py [--only NAME ...] [--seed N] [--quick]``.

Scenarios (the paper flight, 600 s): GNSS outages of 30, 60 and 120 s starting in turns, with
laser/radar occlusions overlapping them; the 60 s one again with GNSS and station gross errors;
the GNSS-only ADIS16465-class MEMS flight with cm-level GNSS and three 60 s outages in turns; and
``mems1800``: the same MEMS class for 1800 s at 200 Hz with three 60 s outages and 15 bad fixes.
Per scenario a table method x (outage mean/max 3-D position error, flight mean position error per
axis, mean velocity error, fraction of position axis-epochs inside 2 sigma over the flight and
over the outages, wall time), then per outage forward / backward / combined (default
two-filter and the paper's outage rule) / batch mean and max with the ratios the targets of
issue 10 are read from. ``--quick``: one short scenario (smoke test).

As the default method (:func:`fgnav.ppk.solve`), the passes use the noise scale factors
estimated from the flight, and so does the batch (its own estimate); ``--no-noise-estimation``
runs both with the rig's noise as given. Until 2026-12-23 the passes always ran with the rig's
noise while the batch estimated its own: the comparison was not the default method's.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import logging
import time
from collections.abc import Callable

import numpy as np

from fgnav.io.trajectory import Trajectory
from fgnav.ppk.batch import BatchOptions, solve_batch
from fgnav.ppk.fusion import Weighting, fuse_passes, pass_trajectory, separation_statistics
from fgnav.ppk.problem.noise import resolve_noise_scale
from fgnav.ppk.window import WindowOptions, run_both
from fgnav.sim.paper import PaperScenario, SimulatedFlight, mems_gnss_scenario, simulate_paper_flight

Window = tuple[float, float]


def scenarios(seed: int) -> dict[str, tuple[PaperScenario, tuple[Window, ...]]]:
    base = PaperScenario(seed=seed)
    out: dict[str, tuple[PaperScenario, tuple[Window, ...]]] = {}
    for name, gap, occ in (
        ("outage30", (82.0, 30.0), (90.0, 15.0)),
        ("outage60", (233.0, 60.0), (245.0, 30.0)),
        ("outage120", (384.0, 120.0), (400.0, 60.0)),
    ):
        out[name] = (dataclasses.replace(base, gnss_outages=(gap,), track_occlusions=(occ,)), (gap,))
    out["gross60"] = (
        dataclasses.replace(
            base,
            gnss_outages=((233.0, 60.0),),
            track_occlusions=((245.0, 30.0),),
            gnss_gross_errors=8,
            track_gross_errors=0.01,
        ),
        ((233.0, 60.0),),
    )
    gaps = ((82.0, 60.0), (233.0, 60.0), (384.0, 60.0))
    out["mems60"] = (mems_gnss_scenario(base, gnss_outages=gaps), gaps)
    long_gaps = ((400.0, 60.0), (900.0, 60.0), (1400.0, 60.0))
    out["mems1800"] = (
        dataclasses.replace(
            mems_gnss_scenario(base, duration_s=1800.0, gnss_outages=long_gaps, gnss_gross_errors=15),
            imu_rate_hz=200.0,
        ),
        long_gaps,
    )
    return out


def quick_scenario(seed: int) -> tuple[PaperScenario, tuple[Window, ...]]:
    gaps = ((100.0, 30.0),)
    return mems_gnss_scenario(PaperScenario(seed=seed, duration_s=240.0), gnss_outages=gaps), gaps


def errors(traj: Trajectory, sim: SimulatedFlight) -> tuple[np.ndarray, np.ndarray]:
    tt = sim.truth
    p = np.column_stack([np.interp(traj.t_s, tt.t_s, tt.enu_p[:, i]) for i in range(3)])
    v = np.column_stack([np.interp(traj.t_s, tt.t_s, tt.enu_v[:, i]) for i in range(3)])
    return traj.enu_p - p, traj.enu_v - v


def in_windows(t: np.ndarray, windows: tuple[Window, ...]) -> np.ndarray:
    m = np.zeros(len(t), bool)
    for a, n in windows:
        m |= (t >= a) & (t < a + n)
    return m


def row(name: str, traj: Trajectory, sim: SimulatedFlight, gaps: tuple[Window, ...], seconds: float) -> dict:
    ep, ev = errors(traj, sim)
    o = in_windows(traj.t_s, gaps)
    n3 = np.linalg.norm(ep, axis=1)
    sig = traj.sigma_p
    inside = np.abs(ep) < 2 * sig if sig is not None else np.full(ep.shape, np.nan)
    per = [in_windows(traj.t_s, (g,)) for g in gaps]
    drift = [float(np.hypot(ep[m, 0], ep[m, 1]).max()) for m in per]
    return {
        "method": name,
        "out_mean": n3[o].mean(),
        "out_max": n3[o].max(),
        "mean_e": np.abs(ep[:, 0]).mean(),
        "mean_n": np.abs(ep[:, 1]).mean(),
        "mean_u": np.abs(ep[:, 2]).mean(),
        "vel_mean": np.abs(ev).mean(),
        "in2s": inside.mean(),
        "in2s_out": inside[o].mean(),
        "time_s": seconds,
        "drift": drift,
        "per_mean": [float(n3[m].mean()) for m in per],
        "per_max": [float(n3[m].max()) for m in per],
    }


def filtered(traj: Trajectory) -> Trajectory:
    ex = traj.extra
    p = np.column_stack([ex[f"filt_{c}"] for c in "enu"])
    v = np.column_stack([ex[f"filt_v{c}"] for c in "enu"])
    return dataclasses.replace(traj, enu_p=p, enu_v=v, sigma_p=None, sigma_v=None)


def run(
    name: str, sc: PaperScenario, gaps: tuple[Window, ...], opts: WindowOptions, ekf: bool = True, noise: bool = True
) -> list[dict]:
    t0 = time.perf_counter()
    sim = simulate_paper_flight(sc)
    logging.info("%s: simulated in %.1f s", name, time.perf_counter() - t0)
    rows = []
    if ekf and importlib.util.find_spec("fgnav.ppk.ekf") is not None:
        from fgnav.ppk.ekf import solve_ekf

        t = time.perf_counter()
        res = solve_ekf(sim.flight, sim.rig, None)
        rows.append(row("ekf", res.trajectory, sim, gaps, time.perf_counter() - t))
    # the default path (fgnav.ppk.solve): the noise scale factors estimated, both passes in
    # parallel without the fixed-lag marginals, then the fusion
    t = time.perf_counter()
    if noise:
        prob, _ = resolve_noise_scale(sim.flight, sim.rig, opts.problem)
        opts = dataclasses.replace(opts, problem=prob)
    fw, bw = run_both(sim.flight, sim.rig, opts, lagged_covariance=False)
    comb = fuse_passes(fw, bw, opts.fusion)
    t_comb = time.perf_counter() - t
    # the fixed-lag covariances for the single-pass rows and the paper's rule
    t = time.perf_counter()
    fwc, bwc = run_both(sim.flight, sim.rig, opts, lagged_covariance=True)
    t_cov = time.perf_counter() - t
    rows.append(row("forward", pass_trajectory(fwc, method="forward"), sim, gaps, fwc.timings["total"]))
    rows.append(row("fwd-filtered", filtered(pass_trajectory(fwc, method="forward")), sim, gaps, fwc.timings["total"]))
    rows.append(row("backward", pass_trajectory(bwc, method="backward"), sim, gaps, bwc.timings["total"]))
    rows.append(row("combined", comb, sim, gaps, t_comb))
    out = fuse_passes(fwc, bwc, dataclasses.replace(opts.fusion, weighting=Weighting.OUTAGE))
    rows.append(row("combined-outage", out, sim, gaps, t_cov))
    t = time.perf_counter()
    batch = solve_batch(sim.flight, sim.rig, BatchOptions(noise_estimation=noise))
    rows.append(row("batch", batch.trajectory, sim, gaps, time.perf_counter() - t))
    print_table(name, rows)
    sep = separation_statistics(comb)
    pos = sep[sep.quantity == "position"][["subset", "count", "rmse", "mean", "max"]]
    print(f"forward-backward (causal) position separation [m]:\n{pos.to_string(index=False)}")
    print(
        f"separation check: {int(comb.extra['sep_flag'].sum())} keyframes flagged; spans: "
        f"{comb.meta.get('separation_spans') or 'none'}\n"
    )
    return rows


def print_table(name: str, rows: list[dict]) -> None:
    print(f"\n## {name}\n")
    print(
        "| method | outage mean [m] | outage max [m] | mean E/N/U [m] | vel mean [m/s] | in 2σ | in 2σ outage "
        "| time [s] | max horiz. drift per outage [m] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    fmt: Callable[[float], str] = lambda x: "n/a" if not np.isfinite(x) else f"{x:.3f}"  # noqa: E731
    for r in rows:
        print(
            f"| {r['method']} | {fmt(r['out_mean'])} | {fmt(r['out_max'])} | {fmt(r['mean_e'])}/{fmt(r['mean_n'])}/"
            f"{fmt(r['mean_u'])} | {fmt(r['vel_mean'])} | {fmt(r['in2s'])} | {fmt(r['in2s_out'])} | "
            f"{r['time_s']:.2f} | {', '.join(fmt(d) for d in r['drift'])} |"
        )
    by = {r["method"]: r for r in rows}
    print("\nper outage, 3-D position error mean / max [m]:\n")
    names = [
        n for n in ("forward", "backward", "combined", "combined-no-resolve", "combined-outage", "batch") if n in by
    ]
    print("| outage | " + " | ".join(names) + " | combined/batch | combined/best pass |")
    print("|---|" + "---|" * (len(names) + 2))
    for k in range(len(by["batch"]["per_mean"])):
        cells = [f"{by[n]['per_mean'][k]:.3f} / {by[n]['per_max'][k]:.3f}" for n in names]
        c, bt = by["combined"], by["batch"]
        best_mean = min(by["forward"]["per_mean"][k], by["backward"]["per_mean"][k])
        best_max = min(by["forward"]["per_max"][k], by["backward"]["per_max"][k])
        print(
            f"| {k + 1} | " + " | ".join(cells) + f" | {c['per_mean'][k] / bt['per_mean'][k]:.2f} / "
            f"{c['per_max'][k] / bt['per_max'][k]:.2f} | {c['per_mean'][k] / best_mean:.2f} / "
            f"{c['per_max'][k] / best_max:.2f} |"
        )
    for n in ("combined", "combined-outage"):
        c = by[n]
        print(
            f"{n} / batch over all outages: mean {c['out_mean'] / by['batch']['out_mean']:.2f}, "
            f"max {c['out_max'] / by['batch']['out_max']:.2f}"
        )
    print(
        f"wall time combined / batch: {by['combined']['time_s'] / by['batch']['time_s']:.2f} "
        f"({by['combined']['time_s']:.2f} s / {by['batch']['time_s']:.2f} s)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None, help="scenario names")
    ap.add_argument("--seed", type=int, default=PaperScenario().seed)
    ap.add_argument("--quick", action="store_true", help="one short MEMS scenario (smoke test)")
    ap.add_argument("--no-ekf", action="store_true", help="skip the EKF rows")
    ap.add_argument(
        "--no-noise-estimation",
        action="store_true",
        help="the rig's noise as given for the passes and the batch (before 2026-12-23 the passes always ran so)",
    )
    ap.add_argument("--window-nodes", type=int, default=WindowOptions().window_nodes)
    ap.add_argument("--step-nodes", type=int, default=WindowOptions().step_nodes)
    ap.add_argument(
        "--max-node-spacing-s",
        type=float,
        default=None,
        help="fill-keyframe spacing in aiding gaps (default: the solver's)",
    )
    args = ap.parse_args()
    opts = WindowOptions(window_nodes=args.window_nodes, step_nodes=args.step_nodes)
    if args.max_node_spacing_s is not None:
        import dataclasses

        opts = dataclasses.replace(
            opts, problem=dataclasses.replace(opts.problem, max_node_spacing_s=args.max_node_spacing_s)
        )
    print(f"window: {opts.window_nodes} keyframes, step {opts.step_nodes}; seed {args.seed}")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("fgnav").setLevel(logging.WARNING)
    if args.quick:
        sc, gaps = quick_scenario(args.seed)
        run("quick", sc, gaps, opts, ekf=not args.no_ekf, noise=not args.no_noise_estimation)
        return
    for name, (sc, gaps) in scenarios(args.seed).items():
        if args.only and name not in args.only:
            continue
        run(name, sc, gaps, opts, ekf=not args.no_ekf, noise=not args.no_noise_estimation)


if __name__ == "__main__":
    main()
