"""Is the GNSS-only sigma honest, or was the draw unlucky? The solver's error against the fixes' own error.

Usage: PYTHONPATH=src python benchmarks/gnss_only_height.py [--seeds 48] [--seed 1]
       [--duration 300] [--no-velocities] [--no-noise-estimation] [--fixes-only]

The paper flight without stations (``PaperScenario(laser=False, radar=False)``): 1 Hz GNSS whose
stated sigma is half a 30 s Gauss-Markov error (the rig models it) and half white, with GNSS
velocities. With the velocities the trajectory's shape is pinned and the position error is nearly
one offset per flight, the mean of that flight's correlated receiver error, which no solver can
see. So the pooled ``error / sigma`` over a few dozen seeds measures the seeds' draws as much as
the solver. Printed per seed and pooled (batch, after the first 60 s, per axis E/N/U):

- ``error/sigma RMS``: the honesty figure of ``docs/robustness.md``;
- the flight-mean error of the solution and of the fixes themselves (fix minus true antenna
  position), their correlation over the seeds and the RMS of their difference;
- ``fix-mean RMS`` against its model value, ``sqrt(1' S 1) / n`` with ``S`` the rig's
  white-plus-Gauss-Markov covariance at the flight's GNSS epochs: a ratio above 1 says the seeds
  drew larger receiver errors than the rig states, which then shows in the solver's ratio too.

``--fixes-only`` prints the last figure alone, without solving (the simulator's draws over many
seeds in seconds).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging

import numpy as np
from pymap3d import geodetic2enu

from fgnav.ppk import solve
from fgnav.ppk.batch import BatchOptions
from fgnav.sim.paper import PaperScenario, simulate_paper_flight

AXES = "ENU"


def fix_mean_model_sigma(t: np.ndarray, white: np.ndarray, correlated: np.ndarray, tau: float) -> np.ndarray:
    """Per-axis 1-sigma of the mean of the fixes at epochs ``t`` under the rig's error model."""
    d = np.abs(t[:, None] - t[None, :])
    rho = np.exp(-d / tau) if tau > 0 else (d == 0).astype(float)
    n = len(t)
    out = []
    for sw, sc in zip(white, correlated, strict=True):
        total = sc**2 * rho.sum() + sw**2 * n
        out.append(np.sqrt(total) / n)
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=48)
    ap.add_argument("--seed", type=int, default=1, help="first seed")
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--skip-s", type=float, default=60.0, help="epochs before this are not scored")
    ap.add_argument("--no-velocities", action="store_true", help="drop the GNSS velocity columns")
    ap.add_argument("--no-noise-estimation", action="store_true")
    ap.add_argument("--fixes-only", action="store_true", help="only the fixes' flight-mean errors (no solve)")
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    z_rms, e_sol, e_fix, sig, model = [], [], [], [], []
    for s in range(args.seed, args.seed + args.seeds):
        sc = PaperScenario(seed=s, duration_s=args.duration, laser=False, radar=False)
        sim = simulate_paper_flight(sc)
        flight = sim.flight
        if args.no_velocities:
            flight = dataclasses.replace(flight, gnss=flight.gnss.drop(columns=["ve", "vn", "vu"]))
        truth = sim.truth
        g = sim.flight.gnss
        tg = g["t"].to_numpy(float)
        zg = np.column_stack(geodetic2enu(g["lat"].to_numpy(), g["lon"].to_numpy(), g["h"].to_numpy(), *sc.origin))
        idx = np.clip(np.searchsorted(truth.t_s, tg), 0, len(truth.t_s) - 1)
        antenna = truth.enu_p[idx] + np.einsum("nij,j->ni", truth.enu_R_body[idx], np.array(sc.gnss_lever_arm))
        e_fix.append((zg - antenna).mean(axis=0))
        gc = sim.rig.gnss
        model.append(
            fix_mean_model_sigma(
                tg, np.array(gc.sigma_pos, float), np.array(gc.sigma_pos_correlated, float), gc.correlation_time_s
            )
        )
        if args.fixes_only:
            continue
        opts = BatchOptions(noise_estimation=not args.no_noise_estimation, auto_time_offset=False)
        tr = solve(flight, sim.rig, method="batch", options=opts).trajectory
        assert tr.sigma_p is not None
        m = tr.t_s >= args.skip_s
        ref = np.column_stack([np.interp(tr.t_s[m], truth.t_s, truth.enu_p[:, k]) for k in range(3)])
        e = tr.enu_p[m] - ref
        z_rms.append(np.sqrt(np.mean((e / tr.sigma_p[m]) ** 2, axis=0)))
        e_sol.append(e.mean(axis=0))
        sig.append(tr.sigma_p[m].mean(axis=0))
        print(
            f"seed {s}: error/sigma RMS {np.round(z_rms[-1], 2)}, mean error {np.round(e_sol[-1], 2)} m, "
            f"fixes' mean error {np.round(e_fix[-1], 2)} m, sigma {np.round(sig[-1], 2)} m",
            flush=True,
        )
    ef, md = np.array(e_fix), np.array(model)
    fm_rms = np.sqrt(np.mean(ef**2, axis=0))
    md_rms = np.sqrt(np.mean(md**2, axis=0))
    print(f"seeds {args.seed}-{args.seed + args.seeds - 1}, E/N/U:")
    print(
        f"  fixes' flight-mean error RMS {'/'.join(f'{x:.3f}' for x in fm_rms)} m against the rig's model "
        f"{'/'.join(f'{x:.3f}' for x in md_rms)} m (ratio {'/'.join(f'{x:.2f}' for x in fm_rms / md_rms)})"
    )
    if args.fixes_only:
        return
    z, es, sg = np.array(z_rms), np.array(e_sol), np.array(sig)
    print(
        f"  batch, after {args.skip_s:g} s: error/sigma RMS (pooled) "
        f"{'/'.join(f'{x:.2f}' for x in np.sqrt(np.mean(z**2, axis=0)))}"
    )
    print(f"  flight-mean error / sigma RMS: {'/'.join(f'{x:.2f}' for x in np.sqrt(np.mean((es / sg) ** 2, axis=0)))}")
    corr = [float(np.corrcoef(ef[:, k], es[:, k])[0, 1]) for k in range(3)]
    print(
        f"  solution vs fixes' flight-mean error: correlation {'/'.join(f'{x:.2f}' for x in corr)}, "
        f"RMS difference {'/'.join(f'{x:.3f}' for x in np.sqrt(np.mean((es - ef) ** 2, axis=0)))} m"
    )


if __name__ == "__main__":
    main()
