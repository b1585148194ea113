# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The factor graphs' initial velocities come from the fixes, not from node positions still zero.

Until 2026-12-24 the velocity was the gradient of the node positions taken before the gaps were
filled: a node beside one without a fix differenced against a zero position. At the KITTI drive's
end (last fix at 471.3 s, the IMU on to 472.0 s) that gave the last fix -62 m/s against its 10 m/s,
and that was the backward pass's start prior (1-sigma 2 m/s): the passes separated by 78 m there.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from realdata import kitti_drive

from fgnav.frames import geodetic2enu
from fgnav.ppk.differencing import fix_velocities
from fgnav.ppk.problem import build_problem
from fgnav.ppk.window_problem import WindowOptions
from fgnav.rig import load_rig

RIG = Path(__file__).resolve().parents[2] / "examples" / "rigs" / "kitti_gtsam.yaml"


def test_fix_velocities_central_one_sided_and_isolated(rng: np.random.Generator) -> None:
    t = np.r_[np.arange(0.0, 10.0, 0.25), np.arange(40.0, 50.0, 0.25), 70.0]  # a 30 s gap, an isolated fix
    v_true = np.array([3.0, -4.0, 0.5])
    acc = np.array([0.2, 0.1, 0.0])
    p = np.outer(t, v_true) + 0.5 * np.outer(t**2, acc) + rng.normal(0.0, 0.01, (len(t), 3))
    v = fix_velocities(t, p)
    truth = v_true + np.outer(t, acc)
    fin = np.isfinite(v).all(axis=1)
    assert not fin[-1] and fin[:-1].all()  # the isolated fix has no velocity; every other one has
    # about 1 s spans: the 1 cm noise gives about 1.4 cm/s; one-sided at the gap's edges
    np.testing.assert_allclose(v[fin], truth[fin], atol=0.12)
    edge = [int(np.searchsorted(t, 9.75)), int(np.searchsorted(t, 40.0))]
    np.testing.assert_allclose(v[edge], truth[edge], atol=0.2)  # not the 30 s average across the gap


def test_kitti_start_priors_have_the_fixes_velocity(shared_data: Path) -> None:
    fl = kitti_drive(shared_data)
    rig = load_rig(RIG)
    g = fl.gnss
    assert g is not None
    opts = dataclasses.replace(WindowOptions().problem, noise_estimation=False)
    for backward in (False, True):
        pb = build_problem(fl, rig, opts, backward=backward)
        k = pb.start_node
        # the fixes' own velocity near the start node (about 1 s differences)
        t = g["t"].to_numpy()
        i = int(np.argmin(np.abs(t - pb.t_nodes[k])))
        j = i + 1 if i + 1 < len(t) else i - 1
        enu = geodetic2enu(g["lat"].to_numpy(), g["lon"].to_numpy(), g["h"].to_numpy(), pb.meas.origin)
        v_fix = (enu[max(i, j)] - enu[min(i, j)]) / abs(t[j] - t[i])
        # measured: within 0.4 m/s at both ends (the start at 8.6 m/s; before, the end read -62 m/s)
        assert np.linalg.norm(pb.V_init[k, :2] - v_fix[:2]) < 1.0, (backward, pb.V_init[k], v_fix)
