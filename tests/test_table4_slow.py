"""The full Table 4 run on the documented seed (slow)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fgnav.demo import run_demo


@pytest.mark.slow
def test_table4_targets(tmp_path: Path) -> None:
    methods = ("batch",)
    try:
        import fgnav.ppk.ekf  # noqa: F401

        methods = ("ekf", "batch")
    except ImportError:
        pass
    res = run_demo(tmp_path, seed=2024, methods=methods)
    t = res.table
    b_max, b_mean = t.loc[("fgnav batch", "max")], t.loc[("fgnav batch", "mean")]
    assert (b_mean[["E", "N", "U"]] <= 0.2).all()
    assert (b_max[["E", "N", "U"]] <= 1.0).all()
    assert (b_mean[["VE", "VN", "VU"]] <= 0.06).all()
    c = res.consistency["fgnav batch"]
    assert all(0.90 <= c[k] <= 0.99 for k in ("E", "N", "U")), c
    if "ekf" in methods:
        assert (b_max < t.loc[("fgnav ekf", "max")]).all() and (b_mean < t.loc[("fgnav ekf", "mean")]).all()
