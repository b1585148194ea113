# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The motion alignment's GNSS velocities from positions across a GNSS gap (no velocity in the log).

The velocity-matching alignment weights each grid velocity by its stated variance. Differenced
beside a gap, the velocity is a one-sided difference over the grid step; ``np.gradient`` gave that
difference but the variance of the whole span across the gap (1024x too small beside a 60 s gap),
so the epoch at the gap's edge outweighed the rest of the window.
"""

from __future__ import annotations

import numpy as np

from fgnav.ppk.align.model import AlignmentInputs
from fgnav.ppk.align.motion import _gnss_velocity


def _inputs(gnss_t: np.ndarray, p: np.ndarray, sigma: float) -> AlignmentInputs:
    t = np.arange(0.0, 200.0, 0.01)
    return AlignmentInputs(
        t_s=t,
        accel_body=np.tile([0.0, 0.0, 9.8], (len(t), 1)),
        gyro_body=np.zeros((len(t), 3)),
        omega_ie_enu=np.zeros(3),
        gravity=9.8,
        gnss_t_s=gnss_t,
        gnss_enu_p=p,
        gnss_sigma_p=np.full((len(gnss_t), 3), sigma),
    )


def test_stated_variance_is_the_scatter_of_the_velocities_beside_a_gap() -> None:
    # 1 Hz fixes of a straight line at 5 m/s, none from 60 to 120 s
    tg = np.arange(1.0, 200.0, 1.0)
    tg = tg[(tg < 60.0) | (tg > 120.0)]
    v_true = np.array([3.0, 4.0, 0.0])
    sigma = 0.5
    rng = np.random.default_rng(7)
    draws = []
    var_stated = None
    for _ in range(400):
        p = tg[:, None] * v_true + rng.normal(0.0, sigma, (len(tg), 3))
        tau, v, var, _spans = _gnss_velocity(_inputs(tg, p, sigma), interval_s=1.0)
        draws.append(v)
        var_stated = var
    assert var_stated is not None
    vs = np.array(draws)  # (draws, grid, 3)
    # the velocities are unbiased everywhere (a straight line: every difference is exact)
    assert np.abs(vs.mean(axis=0) - v_true).max() < 0.1
    # per grid epoch, the scatter of each axis against the stated variance (mean over axes)
    ratio = vs.var(axis=0).mean(axis=1) / var_stated
    edge = np.flatnonzero(np.isin(tau, [59.0, 121.0]))
    assert len(edge) == 2, tau
    assert np.all((ratio > 0.7) & (ratio < 1.4)), (tau[(ratio <= 0.7) | (ratio >= 1.4)], ratio[edge])
    # the gap is not differenced across: no grid velocity spans it
    assert not np.any((tau > 60.0) & (tau < 120.0))


def test_an_isolated_fix_gets_no_velocity() -> None:
    tg = np.concatenate([np.arange(0.0, 40.0, 1.0), [80.0], np.arange(120.0, 200.0, 1.0)])
    p = tg[:, None] * np.array([1.0, 0.0, 0.0])
    tau, v, var, _spans = _gnss_velocity(_inputs(tg, p, 0.1), interval_s=1.0)
    assert 80.0 not in tau
    np.testing.assert_allclose(v[:, 0], 1.0, atol=1e-9)
    assert np.all(np.isfinite(var)) and np.all(var > 0)
