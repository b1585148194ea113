"""How many independent samples a share inside 2 sigma holds, and the verdict it supports.

The effective sample size is checked against the closed form of AR(1) sequences, the interval
against scipy's exact binomial interval, and the CLI (``fgnav stats``) on trajectories written to
files whose errors are drawn with a known correlation and a known sigma.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.signal import lfilter
from scipy.stats import binomtest

from fgnav.cli.main import cli
from fgnav.io.trajectory import Trajectory, write_trajectory
from fgnav.ppk.evaluate import (
    compute_errors,
    consistency_detail,
    consistency_verdict,
    effective_sample_size,
    share_interval,
)


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9])
def test_effective_sample_size_matches_the_ar1_closed_form(phi: float) -> None:
    # AR(1) with coefficient phi: integrated autocorrelation time (1 + phi) / (1 - phi)
    rng = np.random.default_rng(7)
    n = 40000
    taus = [n / effective_sample_size(lfilter([1.0], [1.0, -phi], rng.standard_normal(n))) for _ in range(8)]
    assert np.mean(taus) == pytest.approx((1 + phi) / (1 - phi), rel=0.1)


def test_an_error_that_sits_at_one_value_is_one_sample() -> None:
    # an outage's drift: 1.5 sigma at every epoch, a little jitter. About its own mean the jitter
    # is white (60 samples); about zero, the mean an honest sigma gives, it is one draw.
    z = 1.5 + 0.01 * np.random.default_rng(3).standard_normal(60)
    assert effective_sample_size(z) < 2.0
    assert effective_sample_size(z - z.mean()) > 30.0


@pytest.mark.parametrize(("x", "n"), [(16, 16), (14, 16), (0, 9), (95, 100), (480, 500)])
def test_share_interval_is_the_exact_binomial_interval(x: int, n: int) -> None:
    ci = binomtest(x, n).proportion_ci(confidence_level=0.95, method="exact")
    lo, hi = share_interval(x / n, n)
    assert lo == pytest.approx(ci.low, abs=1e-9) and hi == pytest.approx(ci.high, abs=1e-9)


def test_verdicts() -> None:
    assert consistency_verdict([0.95, 0.93, 0.97], [50, 50, 50]) == "meets"
    # all 16 inside: the true share may well be 95 %
    assert consistency_verdict([1.0, 0.95, 0.95], [16, 50, 50]) == "undecided"
    # all 600 inside: beyond doubt above 99 %
    assert consistency_verdict([1.0, 0.95, 0.95], [600, 50, 50]) == "sigma too large"
    assert consistency_verdict([0.86, 0.95, 1.0], [2000, 50, 600]) == "sigma too small"
    assert consistency_verdict([0.86, 0.95, 0.95], [20, 50, 50]) == "undecided"


def _pair(tmp_path: Path, scale: float, phi: float, seed: int = 0) -> tuple[Path, Path]:
    """A truth and an estimate with AR(1) errors of unit std whose stated sigma is ``scale``."""
    rng = np.random.default_rng(seed)
    n = 6000
    t = np.arange(n) * 0.1
    zero = np.zeros((n, 3))
    p = np.column_stack([10 * np.sin(t / 50), t, 0.01 * t])
    truth = Trajectory(t, p, zero, zero, (45.0, 7.0, 100.0))
    e = np.column_stack([lfilter([1.0], [1.0, -phi], rng.standard_normal(n)) * np.sqrt(1 - phi**2) for _ in range(3)])
    est = Trajectory(t, p + e, zero, zero, (45.0, 7.0, 100.0), sigma_p=np.full((n, 3), scale))
    a, b = tmp_path / "truth.csv", tmp_path / "est.csv"
    write_trajectory(a, truth)
    write_trajectory(b, est)
    return a, b


def test_detail_of_honest_sigmas_with_correlated_errors(tmp_path: Path) -> None:
    truth, est = _pair(tmp_path, 1.0, 0.95)
    from fgnav.io.trajectory import read_trajectory

    det = consistency_detail(compute_errors(read_trajectory(est), read_trajectory(truth)))
    for a in det.values():
        # 6000 epochs correlated over tau = 39: about 150 independent samples
        assert 80 < a.n_eff < 300
        assert a.low < 0.954 < a.high
        assert a.error_sigma_rms == pytest.approx(1.0, abs=0.2)


def test_stats_cli_reports_samples_and_verdict(tmp_path: Path) -> None:
    runner = CliRunner()
    truth, est = _pair(tmp_path, 0.4, 0.5)  # sigma 0.4 for errors of 1: far too small
    r = runner.invoke(cli, ["stats", str(est), "--truth", str(truth), "--no-paper"])
    assert r.exit_code == 0, r.output
    assert "independent samples" in r.output and "the sigmas are too small" in r.output
    r = runner.invoke(cli, ["stats", str(est), "--truth", str(truth), "--no-paper", "--json"])
    doc = json.loads(r.output)
    (entry,) = doc["inside_2sigma_samples"].values()
    assert entry["verdict"] == "sigma too small"
    assert 1000 < entry["axes"]["E"]["n_eff"] < 3000  # 6000 epochs, tau = 3
    # errors correlated over about 2000 epochs with a sigma of 3: all inside 2 sigma, but the 6000
    # epochs are about 3 draws, too few to call a share of 100 % too large
    truth, est = _pair(tmp_path, 3.0, 0.999)
    r = runner.invoke(cli, ["stats", str(est), "--truth", str(truth), "--no-paper"])
    assert r.exit_code == 0, r.output
    assert "too few independent samples" in r.output
