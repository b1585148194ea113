# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Acceptance of the default method on real multirotor flights that start in the air (issue 15).

The ansfl DJI Phantom 4 segments (``../shared/data/ansfl_quadrotor_mimu``), built as a new user
would (``benchmarks/realdata.py``): GNSS from the flight record at 1 Hz with a few cm of noise and
a 10 s gap, the IMU axes as the body frame, the Xsens DOT datasheet rig, and the IMU time offset of
``fgnav calib time --into-imu`` where the flight determines it (``ansfl_timed_rig``: the dataset's
IMU-to-record alignment is off by 0.42 s on ``Horizontal/path_11``, docs/calibration.md). The
default method must not fail, must stay within 1.2x of ``batch``, and within 5 cm RMS (GNSS on)
and 0.3 m RMS (gap) horizontally against the flight record.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fgnav import ppk
from fgnav.rig import load_rig

CASES = [("StraightLine/path_1", k) for k in (1, 2, 3, 4)] + [("Vertical/path_1", 1), ("Horizontal/path_11", 1)]


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


@pytest.mark.parametrize(("segment", "imu"), CASES)
def test_default_method_on_ansfl_segments(shared_data: Path, segment: str, imu: int) -> None:
    from realdata import RIGS, ansfl_flight, ansfl_timed_rig, horizontal_errors

    af = ansfl_flight(shared_data, segment, imu)
    rig, est = ansfl_timed_rig(af.flight, load_rig(RIGS / "ansfl_xsens_dot.yaml"))
    if segment.startswith("Horizontal"):
        # the periodic sideways flight determines the offset (0.465 +- 0.004 s on IMU_1); without it
        # batch and combined are 1.3-1.4 m off with the GNSS on
        assert est.observed["gnss"] and not est.warnings, est
        assert 0.3 < -rig.imu.time_offset_s < 0.6, est.offset_s
    out = {}
    for method in ("batch", "combined"):
        sol = ppk.solve(af.flight, rig, method=method)
        _, e, gap = horizontal_errors(sol.trajectory, af)
        assert gap.any() and (~gap).any()
        out[method] = (_rms(e[~gap]), _rms(e[gap]))
    (b_on, b_gap), (c_on, c_gap) = out["batch"], out["combined"]
    assert c_on <= 1.2 * b_on and c_gap <= 1.2 * b_gap, out
    assert c_on <= 0.05, out
    assert c_gap <= 0.3, out


def test_path_11_misfit_is_the_imu_clock(shared_data: Path) -> None:
    """Why path_11 needed the offset, measured without the solver (``benchmarks/ansfl_timing.py``).

    The DOT is 0.42 s late against the record's attitude, and with that shift its gyro matches the
    record's rotation (no scale or axis error); Vertical/path_1 has no such lag.
    """
    from ansfl_timing import dot_timing

    root = shared_data / "ansfl_quadrotor_mimu"
    h = dot_timing(root / "Horizontal" / "path_11", 1)
    assert 0.40 <= h.lag_s <= 0.44 and h.cc > 0.98 and abs(h.cc_at_0) < 0.2, h
    assert max(h.window_lags_s) - min(h.window_lags_s) <= 0.01, h  # constant: no drift, no lost samples
    assert abs(h.ratio - 1.0) < 0.01 and h.residual_deg < 0.1 * h.rms_deg, h
    assert h.ratio_at_0 < 0.7 and h.residual_at_0_deg > 0.8 * h.rms_deg, h
    v = dot_timing(root / "Vertical" / "path_1", 1)
    assert abs(v.lag_s) <= 0.02 and abs(v.ratio - 1.0) < 0.01, v


def test_path_11_untimed_noise_scale_names_the_likely_cause(shared_data: Path) -> None:
    """Solved as documented but without the clock fix, the GNSS factor comes out x29: said to be a model error."""
    from realdata import RIGS, ansfl_flight

    from fgnav.ppk.batch import BatchOptions
    from fgnav.ppk.problem.noise import estimate_noise_scale

    af = ansfl_flight(shared_data, "Horizontal/path_11")
    ns = estimate_noise_scale(af.flight.typed(), load_rig(RIGS / "ansfl_xsens_dot.yaml"), BatchOptions())
    assert ns.factors["gnss_pos"] > 10.0, ns.factors
    assert any("fgnav calib time" in n and "gnss_pos x" in n for n in ns.notes), ns.notes


def test_first_window_is_optimized_until_it_stops_descending(shared_data: Path) -> None:
    """A pass whose first window holds the whole flight, started with the heading unknown (yaw 0
    with 180 deg: Horizontal/path_11 without its IMU offset, which no source aligns).

    From there the first window needs more than the 50 bootstrap iterations. Judged where it
    stopped (still descending), the forward pass was 26 deg off the record's heading (median) and
    the output 2.03 / 5.84 m mean / max off horizontally; optimized on while it descends (as the
    batch smoother), 3.6 deg and 1.33 / 3.04 m, the same as when the flight spans two windows.
    """
    from realdata import RIGS, ansfl_flight, horizontal_errors

    from fgnav.ppk.window_problem import WindowOptions

    af = ansfl_flight(shared_data, "Horizontal/path_11", 1)
    rig = load_rig(RIGS / "ansfl_xsens_dot.yaml")
    opts = WindowOptions(window_nodes=100, step_nodes=80)  # the 56 keyframes in one window
    sol = ppk.solve(af.flight, rig, method="combined", options=opts)
    fwd = sol.diagnostics["forward"]
    assert fwd["steps"] == 1 and not fwd["windows_not_converged"], fwd
    tr = sol.trajectory
    t, e, _ = horizontal_errors(tr, af)
    yaw_ref = np.interp(t, af.truth_t_s, np.unwrap(np.radians(af.truth_yaw_deg)))
    inside = (tr.t_s >= af.truth_t_s[0]) & (tr.t_s <= af.truth_t_s[-1])
    dyaw = np.degrees(np.abs(np.angle(np.exp(1j * (tr.rpy[inside, 2] - yaw_ref)))))
    assert np.median(dyaw) < 8.0, np.median(dyaw)
    assert e.mean() < 1.6 and e.max() < 4.0, (e.mean(), e.max())
