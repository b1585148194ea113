"""Noise scale factors from the flight (variance component estimation, issue 8).

The simulated multirotor's rig declares the simulated noise; each test makes the rig wrong the way
a user's first rig is (a datasheet's densities, a receiver's optimistic sigmas) and checks that the
estimated sigma multipliers bring it back, that the sigmas of the solution become honest against
the simulator's truth, and that every method reports the same factors.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from fgnav.io.trajectory import read_trajectory
from fgnav.ppk import solve
from fgnav.ppk.batch import BatchOptions, solve_batch
from fgnav.ppk.ekf import EkfOptions
from fgnav.ppk.measurements import collect
from fgnav.ppk.problem.noise import apply_noise_scale, estimate_noise_scale
from fgnav.sim.multirotor import MultirotorNoise, in_air_flight

# RTK-grade GNSS at 1 Hz and a noisy MEMS IMU: every group is identifiable
NOISE = MultirotorNoise(
    accel_noise_density=0.02,
    gyro_noise_density=1e-3,
    gnss_sigma_pos=(0.02, 0.02, 0.04),
    gnss_sigma_vel=0.02,
    gnss_rate_hz=1.0,
    imu_rate_hz=100.0,
)


@pytest.fixture(scope="module")
def mf():  # type: ignore[no-untyped-def]
    return in_air_flight(1, speed=5.0, crab_deg=30.0, duration_s=120.0, noise=NOISE)


def wrong_rig(rig, k: float):  # type: ignore[no-untyped-def]
    """Accelerometer and GNSS position sigmas x k, gyroscope and GNSS velocity / k."""
    imu = dataclasses.replace(
        rig.imu,
        accelerometer_noise_density=rig.imu.accelerometer_noise_density * k,
        gyroscope_noise_density=rig.imu.gyroscope_noise_density / k,
    )
    gnss = dataclasses.replace(
        rig.gnss,
        sigma_pos=tuple(s * k for s in rig.gnss.sigma_pos),
        sigma_vel=tuple(s / k for s in rig.gnss.sigma_vel),
    )
    return dataclasses.replace(rig, imu=imu, gnss=gnss)


@pytest.mark.parametrize("k", [0.3, 3.0])
def test_wrong_noise_is_recovered(mf, k: float) -> None:  # type: ignore[no-untyped-def]
    ns = estimate_noise_scale(mf.flight.typed(), wrong_rig(mf.rig, k), BatchOptions())
    f = ns.factors
    expected = {"accel": 1 / k, "gyro": k, "gnss_pos": 1 / k, "gnss_vel": k}
    for g, want in expected.items():
        assert f[g] == pytest.approx(want, rel=0.25), (g, f[g], want)
    assert ns.redundancy["accel"] > 20 and ns.redundancy["gnss_pos"] > 20


def test_vertical_gnss_sigma_is_its_own_group() -> None:
    """A rig whose vertical GNSS sigma alone is 4x too small: gnss_up finds it, gnss_pos stays 1.

    240 s: the up rows have half the redundancy of the east/north ones (about 200 here); on the
    120 s flight of the other tests one seed's estimate is 1.39 for an exact rig (0.97 at 240 s).
    """
    mf = in_air_flight(1, speed=5.0, crab_deg=30.0, duration_s=240.0, noise=NOISE)
    exact = estimate_noise_scale(mf.flight.typed(), mf.rig, BatchOptions()).factors
    assert exact["gnss_up"] == pytest.approx(1.0, rel=0.2), exact
    gnss = dataclasses.replace(mf.rig.gnss, sigma_pos=(*mf.rig.gnss.sigma_pos[:2], mf.rig.gnss.sigma_pos[2] / 4))
    f = estimate_noise_scale(mf.flight.typed(), dataclasses.replace(mf.rig, gnss=gnss), BatchOptions()).factors
    assert f["gnss_up"] == pytest.approx(4.0, rel=0.2), f
    assert f["gnss_pos"] == pytest.approx(1.0, rel=0.2), f


def test_rig_that_fits_keeps_factors_near_one(mf) -> None:  # type: ignore[no-untyped-def]
    f = estimate_noise_scale(mf.flight.typed(), mf.rig, BatchOptions()).factors
    for g in ("accel", "gyro", "gnss_pos", "gnss_vel"):
        assert f[g] == pytest.approx(1.0, rel=0.25), (g, f[g])


def test_sigmas_become_honest(mf) -> None:  # type: ignore[no-untyped-def]
    """x0.3 sigmas: most truth errors outside 2 sigma without the estimation, 90-99 % inside with it."""
    rig = wrong_rig(mf.rig, 0.3)
    tr_t = mf.truth

    def share(opts: BatchOptions) -> float:
        tr = solve_batch(mf.flight, rig, opts).trajectory
        p = np.column_stack([np.interp(tr.t_s, tr_t.t_s, tr_t.enu_p[:, i]) for i in range(3)])
        return float(np.mean(np.abs(tr.enu_p - p) <= 2.0 * tr.sigma_p))

    off = share(BatchOptions(noise_estimation=False))
    on = share(BatchOptions())
    assert off < 0.8, off
    assert 0.9 <= on <= 0.995, on


def test_every_method_reports_the_factors(mf, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from click.testing import CliRunner

    from fgnav.cli.main import cli
    from fgnav.io.flight import write_flight_csv
    from fgnav.rig import save_rig

    rig = wrong_rig(mf.rig, 3.0)
    b = solve(mf.flight, rig, method="batch")
    e = solve(mf.flight, rig, method="ekf")
    for sol in (b, e):
        ns = sol.diagnostics["noise_scale"]
        assert set(ns) == {"gnss_pos", "gnss_up", "gnss_vel", "accel", "gyro", "accel_bias", "gyro_bias"}
        text = sol.trajectory.meta["noise_scale"]
        assert text.startswith("gnss_pos=") and f"gnss_pos={ns['gnss_pos']:.2f}" in text
    assert b.diagnostics["noise_scale"]["gnss_pos"] == pytest.approx(0.33, rel=0.25)
    # the EKF estimates with the same problem layer: the same factors within the estimator's sampling
    for g in ("gnss_pos", "gnss_vel"):
        assert e.diagnostics["noise_scale"][g] == pytest.approx(b.diagnostics["noise_scale"][g], rel=0.1)
    off = solve(mf.flight, rig, method="ekf", options=EkfOptions(noise_estimation=False))
    assert "noise_scale" not in off.diagnostics and "noise_scale" not in off.trajectory.meta

    folder = tmp_path / "flight"
    write_flight_csv(mf.flight, folder)
    rig_path = save_rig(rig, tmp_path / "rig.yaml")
    out = tmp_path / "t.csv"
    r = CliRunner().invoke(cli, ["solve", str(folder), "--rig", str(rig_path), "--method", "batch", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "noise scale (sigma multipliers from the data): gnss_pos=" in r.output
    assert read_trajectory(out).meta["noise_scale"].startswith("gnss_pos=")
    r = CliRunner().invoke(
        cli,
        ["solve", str(folder), "--rig", str(rig_path), "--method", "batch", "-o", str(out), "--overwrite"]
        + ["--no-noise-estimation"],
    )
    assert r.exit_code == 0 and "noise_scale" not in read_trajectory(out).meta


def test_apply_scales_every_sigma(mf) -> None:  # type: ignore[no-untyped-def]
    meas = collect(mf.flight, mf.rig)
    f = {"gnss_pos": 2.0, "gnss_vel": 0.5, "accel": 3.0, "gyro": 4.0}
    rig2, m2 = apply_noise_scale(mf.rig, meas, f)
    assert m2.gnss is not None and meas.gnss is not None
    np.testing.assert_allclose(m2.gnss.sigma_p, 2.0 * meas.gnss.sigma_p)
    np.testing.assert_allclose(m2.gnss.sigma_v, 0.5 * meas.gnss.sigma_v)
    assert rig2.imu.accelerometer_noise_density == pytest.approx(3.0 * mf.rig.imu.accelerometer_noise_density)
    assert rig2.imu.gyroscope_noise_density == pytest.approx(4.0 * mf.rig.imu.gyroscope_noise_density)
    assert rig2.imu.accelerometer_random_walk == mf.rig.imu.accelerometer_random_walk  # no factor: unchanged


def test_bad_factor_is_one_line() -> None:
    from fgnav.errors import SolverError

    with pytest.raises(SolverError, match=r"noise_scale\['gnss_pos'\]: expected a positive number"):
        BatchOptions(noise_scale={"gnss_pos": -1.0})


def test_rows_of_a_four_key_hessian_factor_reproduce_its_quadratic() -> None:
    """Aiding rows on four keys are a HessianFactor; the noise estimation needs them back as rows."""
    import gtsam

    from fgnav.ppk.factors.blocks import hessian_factor
    from fgnav.ppk.problem.noise import _factor_rows

    rng = np.random.default_rng(3)
    dims = {1: 6, 2: 3, 3: 3, 4: 1}
    terms = {k: rng.normal(size=(3, d)) for k, d in dims.items()}
    b = rng.normal(size=3)
    hf = hessian_factor(terms, b)
    # (gtsam's own hf.jacobian() takes a Cholesky factor of this rank-3 13x13 matrix: it raises
    # IndeterminantLinearSystem or not depending on round-off, as on the lever-arm flight of seed 1)
    A2, b2 = _factor_rows(hf)
    A = np.hstack([terms[k] for k in hf.keys()])
    assert A2.shape == (3, 13)
    np.testing.assert_allclose(A2.T @ A2, A.T @ A, atol=1e-10)
    np.testing.assert_allclose(A2.T @ b2, A.T @ b, atol=1e-10)
    np.testing.assert_allclose(b2 @ b2, b @ b, atol=1e-10)
    # the factor's error at a point equals that of the recovered rows
    x = rng.normal(size=13)
    vv = gtsam.VectorValues()
    off = 0
    for k in hf.keys():
        vv.insert(k, x[off : off + dims[k]])
        off += dims[k]
    assert hf.error(vv) == pytest.approx(0.5 * np.sum((A2 @ x - b2) ** 2), rel=1e-9)
    # a JacobianFactor passes through unchanged
    jf = gtsam.JacobianFactor(1, terms[1], b, gtsam.noiseModel.Unit.Create(3))
    A3, b3 = _factor_rows(jf)
    np.testing.assert_array_equal(A3, terms[1])
    np.testing.assert_array_equal(b3, b)


def test_estimation_uses_the_first_span_of_a_long_flight(mf) -> None:  # type: ignore[no-untyped-def]
    """A flight longer than ``noise_estimation_span_s`` is estimated from its head, and says so."""
    from fgnav.core.streams import head

    fs = mf.flight.typed()
    short = head(fs, 60.0)
    t = fs.t_s(fs.imu.stamp_ns)
    assert len(short.imu.stamp_ns) == int(np.sum(t - t[0] <= 60.0 + 1e-9))
    assert short.gnss is not None and fs.gnss is not None
    tg = fs.t_s(fs.gnss.stamp_ns)
    assert len(short.gnss) == int(np.sum(tg <= t[0] + 60.0 + 1e-9)) and len(short.gnss) < len(fs.gnss)
    assert short.gnss.lat_deg.shape == short.gnss.stamp_ns.shape
    assert head(fs, 1e6) is fs
    rig = wrong_rig(mf.rig, 3.0)
    cut = estimate_noise_scale(fs, rig, BatchOptions(noise_estimation_span_s=60.0))
    alone = estimate_noise_scale(short, rig, BatchOptions(noise_estimation_span_s=None))
    assert cut.factors == alone.factors
    assert any("first 60 s of the 120 s flight" in n for n in cut.notes)
    whole = estimate_noise_scale(fs, rig, BatchOptions(noise_estimation_span_s=None))
    assert not any("first" in n for n in whole.notes)
    # both still bring the wrong GNSS sigmas back (x3 -> factor about 1/3)
    for ns in (cut, whole):
        assert 0.25 < ns.factors["gnss_pos"] < 0.45
    with pytest.raises(Exception, match="noise_estimation_span_s"):
        BatchOptions(noise_estimation_span_s=0.0)


def test_combined_solve_times_its_noise_estimation(mf) -> None:  # type: ignore[no-untyped-def]
    """The estimation runs before the passes: the combined solve's total must include it."""
    sol = solve(mf.flight, wrong_rig(mf.rig, 3.0), method="combined")
    tm = sol.timings_s
    assert tm["noise_estimation"] > 0 and tm["noise_estimation_cpu"] > 0
    assert tm["total"] >= tm["noise_estimation"] + max(tm["forward"], tm["backward"])
    assert 0.25 < sol.diagnostics["noise_scale"]["gnss_pos"] < 0.45


def test_paper_flight_with_its_exact_rig_keeps_the_imu_factor_near_one() -> None:
    """With the stations' 5 Hz keyframes the flight's columns span 1e16 in scale: the estimation's
    regularization must not act as a prior (it did: accel 0.77 on this flight, sigmas too small)."""
    from fgnav.sim import PaperScenario, simulate_paper_flight

    sim = simulate_paper_flight(PaperScenario(seed=2024, duration_s=300.0))
    ns = estimate_noise_scale(sim.flight.typed(), sim.rig, BatchOptions())
    assert ns.redundancy["accel"] > 100
    for g in ("accel", "gnss_pos", "gnss_vel", "laser1_range", "laser1_angles", "radar1_range", "radar1_angles"):
        assert ns.factors[g] == pytest.approx(1.0, abs=0.12), (g, ns.factors[g])


def test_flight_ending_in_a_long_gnss_outage_keeps_the_imu_factor_near_one() -> None:
    """The IMU chain after the last fix has no redundancy: it must not enter the estimation.

    A flight (here the estimation span) that ends inside a long GNSS outage is dead reckoning there,
    hundreds of metres from its initial values; the optimizer had not converged on it within its
    iterations and the Helmert step read the misfit as accelerometer noise (x6.6 on the 600 s
    outage of the robustness benchmark, every sigma of the solution too large)."""
    from fgnav.ppk.problem.noise import aided_head
    from fgnav.sim import PaperScenario, simulate_paper_flight

    sim = simulate_paper_flight(
        PaperScenario(seed=2024, duration_s=500.0, laser=False, radar=False, gnss_outages=((150.0, 400.0),))
    )
    fs = sim.flight.typed()
    cut = aided_head(fs)
    assert fs.gnss is not None and cut.gnss is not None
    t_imu = fs.t_s(cut.imu.stamp_ns)
    assert len(cut.gnss) == len(fs.gnss)
    assert t_imu[-1] == pytest.approx(fs.t_s(fs.gnss.stamp_ns)[-1] + 1.0, abs=0.02)
    assert aided_head(cut) is cut  # nothing unaided left to cut
    ns = estimate_noise_scale(fs, sim.rig, BatchOptions())
    assert ns.converged
    for g in ("accel", "gnss_pos", "gnss_vel"):
        assert ns.factors[g] == pytest.approx(1.0, abs=0.12), (g, ns.factors[g])
    assert any("after the last position aiding" in n for n in ns.notes)


def test_a_solve_still_descending_keeps_the_factors(mf, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Variance components judged at an unconverged solve judge the optimizer: the factors stay.

    The optimizer is held to one iteration without continuation (a flight whose solve needs more
    than the continuations allow); with the rig 3x wrong the factors would otherwise move
    (``test_wrong_noise_is_recovered``).
    """
    import fgnav.ppk.problem.noise as noise
    from fgnav.ppk.lm import LmParams

    real = noise.optimize_descending

    def one_step(graph, values, params=None, blocks=(), **kw):  # type: ignore[no-untyped-def]
        return real(graph, values, dataclasses.replace(params or LmParams(), max_iterations=1), blocks, continuations=0)

    monkeypatch.setattr(noise, "optimize_descending", one_step)
    ns = estimate_noise_scale(mf.flight.typed(), wrong_rig(mf.rig, 3.0), BatchOptions())
    assert set(ns.factors.values()) == {1.0}, ns.factors
    assert not ns.converged
    assert any("still descending" in n for n in ns.notes), ns.notes


def test_prior_inflation_rule() -> None:
    from scipy.stats import chi2

    from fgnav.ppk.problem.noise import PRIOR_TEST_PROBABILITY, prior_inflation

    thr = float(chi2.ppf(PRIOR_TEST_PROBABILITY, 3.0))
    assert prior_inflation(0.9 * thr, 3.0) == 1.0  # within what a right prior gives
    assert prior_inflation(27.0, 3.0) == pytest.approx(3.0)  # (3 sigma per axis) -> x3
    assert prior_inflation(1e6, 3.0) == 10.0  # at most x10 a step
    assert prior_inflation(50.0, 0.2) == 1.0  # the flight does not determine the bias


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_a_gyro_bias_prior_that_is_too_tight_is_raised(seed: int) -> None:
    # the simulated gyro biases are drawn with 0.8 deg/s per axis; the rig says 0.2 deg/s (a
    # datasheet's "typical", as on the Xsens DOT segments, whose bias is 0.85 deg/s on x)
    deg = np.pi / 180.0
    mf = in_air_flight(seed, speed=5.0, crab_deg=0.0, duration_s=60.0, noise=MultirotorNoise(gyro_bias=0.8 * deg))
    tight = dataclasses.replace(mf.rig, imu=dataclasses.replace(mf.rig.imu, gyro_bias_sigma=0.2 * deg))
    from fgnav.ppk.measurements import as_streams
    from fgnav.ppk.problem.options import ProblemOptions

    ns = estimate_noise_scale(as_streams(mf.flight), tight, ProblemOptions())
    # measured on seeds 1-4: x2.05, 2.09, 5.22, 4.09
    assert 1.8 < ns.factors["gyro_bias_prior"] < 8.0, ns.factors
    note = next(n for n in ns.notes if n.startswith("noise scale: gyro_bias_prior x"))
    # the note gives the value to write in the rig (deg/h), the widened sigma
    wider = 0.2 * 3600.0 * ns.factors["gyro_bias_prior"]
    assert f"residual_bias_sigma_deg_h: {wider:.0f})" in note, note
    rig2, _ = apply_noise_scale(tight, collect(mf.flight, tight), ns.factors)
    assert rig2.imu.gyro_bias_sigma == pytest.approx(0.2 * deg * ns.factors["gyro_bias_prior"])
    # the rig that states the simulated spread keeps its prior
    right = estimate_noise_scale(as_streams(mf.flight), mf.rig, ProblemOptions())
    assert "gyro_bias_prior" not in right.factors, right.factors
