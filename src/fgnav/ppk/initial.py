# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Initial estimate of the node states for the factor graphs, from the data alone.

Attitude: the coarse alignment carried along the preintegrated rotations. Position: fixes from
the ground stations (range/azimuth/elevation inverted to a position; preferred, being more
precise) and GNSS (antenna position), each moved to the IMU with the rotated lever arm; where
no fix is near a node, the state is propagated with the preintegrated IMU from the last fixed
node and the mismatch at the next fix is spread linearly over the gap. Velocity: differences of
the fixes themselves (:func:`fix_velocities`, about 1 s central), interpolated to the nodes the
fixes position; in gaps, the propagated one. (Until 2026-12-24 the velocity was the gradient of the
node positions taken before the gaps were filled, so a node next to one without a fix differenced
against a zero position: at the KITTI drive's end the last fix got -62 m/s against its 10 m/s, the
backward pass's start prior.)
"""

from __future__ import annotations

import gtsam
import numpy as np

from fgnav._typing import Array3, FloatArray, Mat3
from fgnav.errors import SolverError
from fgnav.frames import exp_so3, prefix_products
from fgnav.ppk.differencing import fix_velocities
from fgnav.ppk.measurements import Measurements


def chain_attitudes(
    R0: Mat3, pims: list[gtsam.PreintegratedCombinedMeasurements], omega_ie_enu: FloatArray
) -> FloatArray:
    """(K, 3, 3) attitudes at the nodes from ``R0`` and the K-1 preintegrated rotations.

    The Earth rate separates exactly as a nav-side rotation (see
    :func:`fgnav.ppk.align.propagate_attitude`): ``R_k = Exp(-w_ie t_k) R0 dR_0 ... dR_{k-1}``.
    """
    dR = np.array([R0] + [pim.deltaRij().matrix() for pim in pims])
    t = np.concatenate([[0.0], np.cumsum([pim.deltaTij() for pim in pims])])
    E = exp_so3(-t[:, None] * np.asarray(omega_ie_enu, float)[None, :])
    return np.asarray(E @ prefix_products(dR))


def _nearest(R_nodes: FloatArray, t_nodes: FloatArray, t: FloatArray) -> FloatArray:
    return R_nodes[np.clip(np.searchsorted(t_nodes, t), 0, len(t_nodes) - 1)]


def _fixes(
    meas: Measurements, t_nodes: FloatArray, R_nodes: FloatArray, lever_gnss: FloatArray
) -> list[tuple[FloatArray, Array3]]:
    """IMU-point position fixes, most precise source first: each station, then GNSS."""
    out = []

    for tr in meas.tracks:
        p_target = tr.model.target_position(tr.z)
        out.append(
            (tr.t_s, p_target - np.einsum("nij,j->ni", _nearest(R_nodes, t_nodes, tr.t_s), tr.model.body_p_target))
        )
    if meas.gnss is not None:
        g = meas.gnss
        out.append((g.t_s, g.enu_p - np.einsum("nij,j->ni", _nearest(R_nodes, t_nodes, g.t_s), lever_gnss)))
    return out


def initial_states(
    t_nodes: FloatArray,
    pims: list[gtsam.PreintegratedCombinedMeasurements],
    R0: Mat3,
    meas: Measurements,
    lever_gnss: FloatArray,
    omega_ie_enu: FloatArray,
    *,
    max_gap_s: float = 1.5,
) -> tuple[FloatArray, Array3, Array3]:
    """Attitudes (K, 3, 3), positions (K, 3) and velocities (K, 3) at the nodes."""
    R = chain_attitudes(R0, pims, omega_ie_enu)
    P = np.zeros((len(t_nodes), 3))
    V = np.zeros((len(t_nodes), 3))
    have = np.zeros(len(t_nodes), bool)
    for ts, ps in _fixes(meas, t_nodes, R, lever_gnss):
        if not len(ts):
            continue
        j = np.searchsorted(ts, t_nodes)
        lo = np.clip(j - 1, 0, len(ts) - 1)
        hi = np.clip(j, 0, len(ts) - 1)
        ok = (
            (~have)
            & (ts[lo] <= t_nodes + 1e-9)
            & (ts[hi] >= t_nodes - 1e-9)
            & (t_nodes - ts[lo] <= max_gap_s)
            & (ts[hi] - t_nodes <= max_gap_s)
        )
        vs = fix_velocities(ts, ps)
        fin = np.isfinite(vs).all(axis=1)
        for i in range(3):
            P[ok, i] = np.interp(t_nodes[ok], ts, ps[:, i])
            if fin.any():
                V[ok, i] = np.interp(t_nodes[ok], ts[fin], vs[fin, i])
        have |= ok
    if not have.any():
        raise SolverError("no position fix (GNSS or station) near any node: cannot initialize the states")
    # fill the gaps by IMU propagation, spreading the closing error
    bias = gtsam.imuBias.ConstantBias()
    idx = np.flatnonzero(have)
    first, last = idx[0], idx[-1]
    for i in range(first - 1, -1, -1):  # before the first fix: hold the first fix
        P[i], V[i] = P[first], V[first] * 0.0
    i = first
    while i < last:
        if have[i + 1]:
            i += 1
            continue
        j = i + 1
        while not have[j]:
            j += 1
        st = gtsam.NavState(gtsam.Rot3(R[i]), P[i], V[i])
        pred_p = []
        pred_v = []
        for m in range(i, j):
            st = pims[m].predict(st, bias)
            pred_p.append(st.position())
            pred_v.append(st.velocity())
        close = P[j] - pred_p[-1]
        frac = (t_nodes[i + 1 : j + 1] - t_nodes[i]) / (t_nodes[j] - t_nodes[i])
        for m, f in zip(range(i + 1, j), frac[:-1], strict=True):
            P[m] = pred_p[m - i - 1] + f * close
            V[m] = pred_v[m - i - 1] + close / (t_nodes[j] - t_nodes[i])
        i = j
    for m in range(last + 1, len(t_nodes)):  # after the last fix: propagate
        st = pims[m - 1].predict(gtsam.NavState(gtsam.Rot3(R[m - 1]), P[m - 1], V[m - 1]), bias)
        P[m], V[m] = st.position(), st.velocity()
    return R, P, V
