# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Vectorized rotation helpers: exponential map and ordered products of many increments."""

from __future__ import annotations

import numpy as np

from fgnav._typing import FloatArray, Mat3


def expm_batch(phi: FloatArray) -> FloatArray:
    """Rodrigues' formula for (N, 3) rotation vectors -> (N, 3, 3)."""
    th = np.linalg.norm(phi, axis=1)
    small = th < 1e-8
    ths = np.where(small, 1.0, th)
    A = np.where(small, 1.0 - th**2 / 6.0, np.sin(ths) / ths)
    B = np.where(small, 0.5 - th**2 / 24.0, (1.0 - np.cos(ths)) / ths**2)
    K = np.zeros((len(phi), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -phi[:, 2], phi[:, 1], -phi[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = phi[:, 2], -phi[:, 1], phi[:, 0]
    out: FloatArray = np.eye(3) + A[:, None, None] * K + B[:, None, None] * (K @ K)
    return out


def ordered_product(R: FloatArray) -> Mat3:
    """R[0] @ R[1] @ ... @ R[N-1] by pairwise reduction (vectorized)."""
    while len(R) > 1:
        if len(R) % 2:
            R = np.concatenate([R, np.eye(3)[None]], axis=0)
        R = R[0::2] @ R[1::2]
    return R[0] if len(R) else np.eye(3)


def integrate_rotation(t_s: FloatArray, omega: FloatArray) -> Mat3:
    """Body-frame rotation over a record of angular rate (trapezoidal increments).

    Args:
        t_s: (N,) sample times [s].
        omega: (N, 3) angular rate in the moving frame [rad/s].

    Returns:
        ``start_R_end`` (3, 3), the attitude at the last sample relative to the first.
    """
    dt = np.diff(t_s)[:, None]
    return ordered_product(expm_batch(0.5 * (omega[1:] + omega[:-1]) * dt))
