# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Velocities differenced from position fixes.

One rule for the factor graphs' initial values, the EKF's start velocity and the alignment. A
leaf module: the alignment imports it while ``fgnav.ppk.measurements`` may still be initializing
(a Dask worker's first import of the solvers ended in a circular import from ``fgnav.ppk.initial``).
"""

from __future__ import annotations

import numpy as np

from fgnav._typing import Array3, FloatArray


def fix_differences(
    t_s: FloatArray, p: Array3, half_window_s: float = 0.5, max_span_s: float = 3.0
) -> tuple[Array3, np.ndarray, np.ndarray]:
    """Velocity at each fix from the fixes themselves, and the two fixes ``(a, b)`` it differences.

    The difference between the first and the last fix within ``half_window_s`` on either side
    (at least the neighbours: about a 1 s central difference, which smooths the fixes' noise), or
    one-sided where the other side is more than ``max_span_s`` away (a gap), or NaN (an
    isolated fix; its ``a`` and ``b`` are -1).
    """
    n = len(t_s)
    v = np.full((n, 3), np.nan)
    a_of = np.full(n, -1)
    b_of = np.full(n, -1)
    if n < 2:
        return v, a_of, b_of
    idx = np.arange(n)
    lo = np.minimum(np.searchsorted(t_s, t_s - half_window_s, side="left"), np.maximum(idx - 1, 0))
    hi = np.maximum(np.searchsorted(t_s, t_s + half_window_s, side="right") - 1, np.minimum(idx + 1, n - 1))
    for a, b in ((lo, hi), (idx, hi), (lo, idx)):  # central, then one-sided
        span = t_s[b] - t_s[a]
        ok = (a_of < 0) & (b > a) & (span > 0.0) & (span <= max_span_s)
        v[ok] = (p[b[ok]] - p[a[ok]]) / span[ok, None]
        a_of[ok], b_of[ok] = a[ok], b[ok]
    return v, a_of, b_of


def fix_velocities(t_s: FloatArray, p: Array3, half_window_s: float = 0.5, max_span_s: float = 3.0) -> Array3:
    """(N, 3) velocity at each fix (:func:`fix_differences`), NaN where no neighbour is near enough."""
    return fix_differences(t_s, p, half_window_s, max_span_s)[0]
