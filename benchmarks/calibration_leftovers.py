"""Calibration leftovers on the paper flight: exact rig vs a rig drawn from its stated sigmas (issue 11).

Usage: PYTHONPATH=src python benchmarks/calibration_leftovers.py [--seeds 2024 1 2 3] [--methods batch ekf combined]
       [--isolate]

Per seed and method: the solve with the exact rig (the simulator's truth, sigmas declared 0:
``declared_exact``), and with a rig whose calibrated parameters were moved by one draw of their
stated sigmas (:func:`fgnav.sim.leftovers.draw_leftover_rig`: laser range bias 0.1 m, radar
0.3 m, angle biases 0.01 / 0.05 deg, range scales 1e-4 / 2e-4, IMU misalignment and scale 2e-4,
accelerometer bias 2e-3 m/s^2, gyro 0.002 deg/s) without (``off``) and with (``on``) the
calibration states (batch, combined: estimated states; ekf: consider parameters). Printed: mean
absolute position error per axis [m], share of epochs inside 2 sigma per axis [%], the ratio of
the worst axis to the exact-rig solve of the same method, and the wall time. Targets (issue 11):
leftover ``on`` within 1.3x of exact, 90-99 % inside 2 sigma on every axis.

``--isolate``: which leftover drives the ratio. Per seed and method (states on), the rig with the
stated sigmas and no leftover at all (the cost of estimating the states), then each group of
leftovers alone (``only``) and every group but one (``all but``: that group known exactly and
declared so, sigmas 0: the lower bound if the flight determined it), and the estimated station
leftovers against the drawn ones (and against 0 without leftovers) with their posterior sigmas
(batch). ``--isolate --no-leftover-only``: just the exact rig and the stated one without leftovers:
whether the states' sigmas are honest over many seeds.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import time

from fgnav.ppk import solve
from fgnav.ppk.batch import BatchOptions
from fgnav.ppk.ekf import EkfOptions
from fgnav.ppk.evaluate import error_statistics, sigma_consistency
from fgnav.ppk.window_problem import WindowOptions
from fgnav.rig import Rig, StationKind
from fgnav.sim.leftovers import declared_exact, leftover_table, with_stated_sigmas
from fgnav.sim.paper import PaperScenario, simulate_paper_flight

AXES = ("E", "N", "U")


def _options(method: str, on: bool) -> object:
    if method == "batch":
        return BatchOptions(calibration_states=on)
    if method == "ekf":
        return EkfOptions(consider_calibration=on)
    wo = WindowOptions()
    return dataclasses.replace(wo, problem=dataclasses.replace(wo.problem, calibration_states=on))


GROUPS = (
    "laser range",
    "laser angles",
    "radar range",
    "radar angles",
    "accel bias",
    "accel scale+mis",
    "gyro bias",
    "gyro scale+mis",
)


def partial_rig(stated: Rig, drawn: Rig, groups: tuple[str, ...], exact: tuple[str, ...] = ()) -> Rig:
    """``stated`` (the truth with its sigmas) with the drawn values of ``groups`` only; the groups in
    ``exact`` keep the truth and declare it exact (sigmas 0: no state, nothing to estimate)."""
    imu = stated.imu
    zero = (0.0, 0.0, 0.0)
    for tri in ("accel", "gyro"):
        x, d = getattr(imu, tri), getattr(drawn.imu, tri)
        if f"{tri} bias" in groups:
            x = dataclasses.replace(x, bias=d.bias)
        if f"{tri} scale+mis" in groups:
            x = dataclasses.replace(x, scale=d.scale, misalignment=d.misalignment)
        if f"{tri} bias" in exact:
            x = dataclasses.replace(x, bias_sigma=zero)
        if f"{tri} scale+mis" in exact:
            x = dataclasses.replace(x, scale_sigma=zero, misalignment_sigma=zero)
        imu = dataclasses.replace(imu, **{tri: x})
    stations = []
    for a, b in zip(stated.stations, drawn.stations, strict=True):
        kind = "laser" if a.kind is StationKind.LASER else "radar"
        for g, names in ((f"{kind} range", ("range",)), (f"{kind} angles", ("azimuth", "elevation"))):
            for ch in names:
                c = getattr(b if g in groups else a, ch)
                if g in exact:
                    c = dataclasses.replace(c, bias_sigma=0.0, scale_sigma=0.0)
                a = dataclasses.replace(a, **{ch: c})
        stations.append(a)
    return dataclasses.replace(stated, imu=imu, stations=tuple(stations))


def isolate(seeds: list[int], methods: list[str], *, groups: bool = True) -> None:
    for seed in seeds:
        sim = simulate_paper_flight(PaperScenario(seed=seed))
        exact, stated, drawn = declared_exact(sim.rig), with_stated_sigmas(sim.rig), sim.leftover_rig(seed)
        drawn_values = {n: v for n, v, _ in leftover_table(exact, drawn)}
        for method in methods:
            print(f"seed {seed} {method}: states on; mean |err| E/N/U [m], inside 2 sigma E/N/U [%], ratio to exact")
            cases: list[tuple[str, Rig, bool]] = [
                ("exact (declared)", exact, False),
                ("stated, no leftover", stated, True),
            ]
            if groups:
                cases += [(f"only {g}", partial_rig(stated, drawn, (g,)), True) for g in GROUPS]
                but = [tuple(x for x in GROUPS if x != g) for g in GROUPS]
                cases += [
                    (f"all but {g}", partial_rig(stated, drawn, b, (g,)), True)
                    for g, b in zip(GROUPS, but, strict=True)
                ]
                cases += [("all (the drawn rig)", drawn, True)]
            ref: list[float] | None = None
            for name, rig, on in cases:
                sol = solve(sim.flight, rig, method=method, options=_options(method, on))
                st = error_statistics(sol.trajectory, sim.truth)
                c = sigma_consistency(sol.trajectory, sim.truth)
                mean = [float(st.loc["mean", a]) for a in AXES]
                ref = ref or mean
                ratio = max(m / e for m, e in zip(mean, ref, strict=True))
                print(
                    f"  {name:26s} "
                    + " ".join(f"{m:6.3f}" for m in mean)
                    + "   "
                    + " ".join(f"{100 * c[a]:5.1f}" for a in AXES)
                    + f"   {ratio:5.2f}",
                    flush=True,
                )
                if rig is drawn or rig is stated:
                    for r in sol.diagnostics.get("calibration", []):
                        key = f"{r['sensor']} {r['parameter']}"
                        true = drawn_values.get(key, 0.0) if rig is drawn else 0.0
                        z = (r["estimate"] - true) / r["sigma"] if r["sigma"] > 0 else float("nan")
                        print(
                            f"    {key:26s} drawn {true:+.4g}  estimate {r['estimate']:+.4g} +- {r['sigma']:.3g} "
                            f"(prior {r['prior_sigma']:.3g}; {z:+.1f} sigma off)"
                        )


def run(seeds: list[int], methods: list[str]) -> int:
    fails = 0
    print("seed  method    rig       states  mean |err| E/N/U [m]    inside 2 sigma E/N/U [%]   ratio  time [s]")
    for seed in seeds:
        sim = simulate_paper_flight(PaperScenario(seed=seed))
        exact, drawn = declared_exact(sim.rig), sim.leftover_rig(seed)
        for method in methods:
            ref = None
            for rig_name, rig, states in (("exact", exact, "-"), ("leftover", drawn, "off"), ("leftover", drawn, "on")):
                t0 = time.perf_counter()
                sol = solve(sim.flight, rig, method=method, options=_options(method, states == "on"))
                dt = time.perf_counter() - t0
                st = error_statistics(sol.trajectory, sim.truth)
                c = sigma_consistency(sol.trajectory, sim.truth)
                mean = [float(st.loc["mean", a]) for a in AXES]
                inside = [100 * c[a] for a in AXES]
                ref = ref or mean
                ratio = max(m / e for m, e in zip(mean, ref, strict=True))
                if states == "on" and not (ratio <= 1.3 and all(90.0 <= x <= 99.0 for x in inside)):
                    fails += 1
                print(
                    f"{seed:5d} {method:9s} {rig_name:9s} {states:6s}  "
                    + " ".join(f"{m:6.3f}" for m in mean)
                    + "       "
                    + " ".join(f"{x:5.1f}" for x in inside)
                    + f"        {ratio:5.2f}  {dt:6.1f}"
                )
    print(f"{fails} leftover solve(s) with states outside the targets (1.3x, 90-99 %)")
    return fails


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[2024, 1, 2, 3])
    ap.add_argument("--methods", nargs="+", default=["batch", "ekf"], choices=["batch", "ekf", "combined"])
    ap.add_argument("--isolate", action="store_true", help="one leftover group at a time (module docstring)")
    ap.add_argument("--no-leftover-only", action="store_true", help="--isolate: exact and no-leftover rigs only")
    a = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)
    if a.isolate:
        isolate(a.seeds, a.methods, groups=not a.no_leftover_only)
        return 0
    return run(a.seeds, a.methods)


if __name__ == "__main__":
    sys.exit(main())
