"""Reproduce the paper's Table 4 with our EKF and batch factor graph on four seeds.

Usage: python examples/table4.py [--seeds 2024 1 2 3] [--out DIR]
Prints, per seed, the Table 4 layout (max / mean absolute E, N, U position [m] and velocity
[m/s] errors) beside the paper's rows, the fraction of epochs inside 2 sigma, and a check of
the issue's targets: batch mean position <= 0.2 m and max <= 1.0 m per axis, mean velocity
<= 0.06 m/s, batch better than the EKF in every column, 90-99 % inside 2 sigma.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from fgnav.demo import run_demo
from fgnav.ppk.evaluate import format_table


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[2024, 1, 2, 3])
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    base = a.out or Path(tempfile.mkdtemp(prefix="fgnav-table4-"))
    failures = 0
    for seed in a.seeds:
        res = run_demo(base / f"seed{seed}", seed=seed)
        print(f"\n=== seed {seed} ===")
        print(format_table(res.table), end="")
        t = res.table
        b_max, b_mean = t.loc[("fgnav batch", "max")], t.loc[("fgnav batch", "mean")]
        checks = {
            "batch mean pos <= 0.2 m": bool((b_mean[["E", "N", "U"]] <= 0.2).all()),
            "batch max pos <= 1.0 m": bool((b_max[["E", "N", "U"]] <= 1.0).all()),
            "batch mean vel <= 0.06 m/s": bool((b_mean[["VE", "VN", "VU"]] <= 0.06).all()),
        }
        if ("fgnav ekf", "max") in t.index:
            e_max, e_mean = t.loc[("fgnav ekf", "max")], t.loc[("fgnav ekf", "mean")]
            checks["batch beats EKF in every column"] = bool((b_max < e_max).all() and (b_mean < e_mean).all())
        c = res.consistency["fgnav batch"]
        checks["batch 90-99 % inside 2 sigma (E, N, U)"] = all(0.90 <= c[k] <= 0.99 for k in ("E", "N", "U"))
        for name, cons in res.consistency.items():
            print(f"inside 2 sigma, {name}: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in cons.items()))
        print("timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in res.timings_s.items()))
        for k, ok in checks.items():
            print(f"  [{'ok' if ok else 'FAIL'}] {k}")
            failures += not ok
    print(f"\n{failures} target check(s) failed")
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
