# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""EKF baseline against the batch smoother on the paper flight, Table 4 layout per seed.

    python benchmarks/ekf_vs_batch.py [--seeds 2024 1 2 3] [--duration 600] [--no-batch]

Prints, per seed, the max/mean absolute ENU position [m] and velocity [m/s] errors of each
solver (truth interpolated to the solver's epochs), the fraction of epochs inside 2 sigma per
axis, and the wall time of each solve.
"""

from __future__ import annotations

import argparse
import time

from fgnav.ppk.ekf import solve_ekf
from fgnav.ppk.evaluate import format_table, sigma_consistency, table4
from fgnav.sim.paper import PaperScenario, simulate_paper_flight


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[2024, 1, 2, 3])
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--no-batch", action="store_true")
    args = ap.parse_args()
    for seed in args.seeds:
        sim = simulate_paper_flight(PaperScenario(seed=seed, duration_s=args.duration))
        results, times = {}, {}
        t = time.perf_counter()
        ekf = solve_ekf(sim.flight, sim.rig)
        times["EKF"] = time.perf_counter() - t
        results["EKF"] = ekf.trajectory
        if not args.no_batch:
            from fgnav.ppk.batch import solve_batch

            t = time.perf_counter()
            results["batch"] = solve_batch(sim.flight, sim.rig).trajectory
            times["batch"] = time.perf_counter() - t
        print(f"\n## seed {seed}, {args.duration:.0f} s")
        print(format_table(table4(results, sim.truth, with_paper=seed == args.seeds[0]), fmt="markdown"))
        for name, traj in results.items():
            cons = sigma_consistency(traj, sim.truth)
            print(
                f"{name}: {times[name]:.2f} s wall, {len(traj.t_s)} epochs, inside 2 sigma: "
                + ", ".join(f"{k} {v:.3f}" for k, v in cons.items())
            )
        d = ekf.diagnostics
        print("EKF rejections: " + ", ".join(f"{k}={v}" for k, v in d.items() if k.endswith("_rejected")))
        print("EKF stage timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in ekf.timings_s.items()))


if __name__ == "__main__":
    main()
