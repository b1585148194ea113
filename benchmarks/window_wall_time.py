"""Wall time of the default method against the batch smoother on the 600 s paper flight (issue 10).

Usage: PYTHONPATH=src python benchmarks/window_wall_time.py [--seed 2024] [--repeats 3]
       [--window-nodes W --step-nodes S]

Target (issue 10): forward + backward + fusion within 1.5x of the batch wall time on 2 cores.
Printed per repeat: with the noise scale factors fixed (estimated once beforehand, so both solvers
do only their own work), the batch smoother and the two passes plus the fusion
(:func:`fgnav.ppk.window.solve_window`, passes in two processes); and end to end as users run
them (:func:`fgnav.ppk.solve`: noise estimation, automatic time-offset test); and the CPU time
of each pass (less noisy than the wall clock on a shared machine).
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
    ap.add_argument("--window-nodes", type=int, default=WindowOptions().window_nodes)
    ap.add_argument("--step-nodes", type=int, default=WindowOptions().step_nodes)
    args = ap.parse_args()
    win = dataclasses.replace(WindowOptions(), window_nodes=args.window_nodes, step_nodes=args.step_nodes)
    sim = simulate_paper_flight(PaperScenario(seed=args.seed))
    prob, _ = resolve_noise_scale(sim.flight, sim.rig, win.problem)
    wo = dataclasses.replace(win, problem=prob)
    bo = BatchOptions(noise_scale=dict(prob.noise_scale) if prob.noise_scale else None, noise_estimation=False)
    for rep in range(args.repeats):
        t = time.perf_counter()
        solve_batch(sim.flight, sim.rig, bo)
        tb = time.perf_counter() - t
        t = time.perf_counter()
        tm = solve_window(sim.flight, sim.rig, "combined", wo).timings_s
        tc = time.perf_counter() - t
        t = time.perf_counter()
        solve(sim.flight, sim.rig, method="batch")
        eb = time.perf_counter() - t
        t = time.perf_counter()
        solve(sim.flight, sim.rig, method="combined", options=win)
        ec = time.perf_counter() - t
        print(
            f"repeat {rep + 1}: noise fixed: batch {tb:.2f} s, passes + fusion {tc:.2f} s, ratio {tc / tb:.2f}; "
            f"end to end: batch {eb:.2f} s, combined {ec:.2f} s, ratio {ec / eb:.2f}; "
            f"pass CPU forward {tm['forward_cpu']:.2f} s, backward {tm['backward_cpu']:.2f} s "
            f"(window {args.window_nodes}/{args.step_nodes})",
            flush=True,
        )


if __name__ == "__main__":
    main()
