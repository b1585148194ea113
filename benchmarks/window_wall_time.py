"""Wall time of the default method against the batch smoother on the 600 s paper flight (issue 10).

Usage: PYTHONPATH=src python benchmarks/window_wall_time.py [--seed 2024] [--repeats 3]

Target (issue 10): forward + backward + fusion within 1.5x of the batch wall time on 2 cores.
Printed per repeat: with the noise scale factors fixed (estimated once beforehand, so both solvers
do only their own work), the batch smoother and the two passes plus the fusion
(:func:`fgnav.ppk.window.solve_window`, passes in two processes); and end to end as users run
them (:func:`fgnav.ppk.solve`: noise estimation, automatic time-offset test).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from fgnav.ppk import solve
from fgnav.ppk.batch import BatchOptions, solve_batch
from fgnav.ppk.problem.noise import resolve_noise_scale
from fgnav.ppk.window import solve_window
from fgnav.ppk.window_problem import WindowOptions
from fgnav.sim.paper import PaperScenario, simulate_paper_flight


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    sim = simulate_paper_flight(PaperScenario(seed=args.seed))
    wo = WindowOptions()
    prob, _ = resolve_noise_scale(sim.flight, sim.rig, wo.problem)
    wo = dataclasses.replace(wo, problem=prob)
    bo = BatchOptions(noise_scale=dict(prob.noise_scale) if prob.noise_scale else None, noise_estimation=False)
    for rep in range(args.repeats):
        t = time.perf_counter()
        solve_batch(sim.flight, sim.rig, bo)
        tb = time.perf_counter() - t
        t = time.perf_counter()
        solve_window(sim.flight, sim.rig, "combined", wo)
        tc = time.perf_counter() - t
        t = time.perf_counter()
        solve(sim.flight, sim.rig, method="batch")
        eb = time.perf_counter() - t
        t = time.perf_counter()
        solve(sim.flight, sim.rig, method="combined")
        ec = time.perf_counter() - t
        print(
            f"repeat {rep + 1}: noise fixed: batch {tb:.2f} s, passes + fusion {tc:.2f} s, ratio {tc / tb:.2f}; "
            f"end to end: batch {eb:.2f} s, combined {ec:.2f} s, ratio {ec / eb:.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
