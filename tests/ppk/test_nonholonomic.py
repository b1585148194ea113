"""The non-holonomic constraint of a wheeled vehicle (rig ``nonholonomic``, ``vehicle: ground``).

The model's Jacobian against a numerical derivative on the navigation manifold, the rig keys
read and written, and the solvers on a simulated car whose truth holds the constraint up to a
small tyre slip: a 40 s GNSS outage is bridged better with it than without, with honest sigmas.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fgnav.core.state import NavStates
from fgnav.errors import RigError
from fgnav.io.flight import Flight
from fgnav.models.nhc import NonHolonomicModel
from fgnav.ppk import solve
from fgnav.ppk.batch import BatchOptions
from fgnav.ppk.ekf import EkfOptions
from fgnav.rig import VehicleKind, load_rig, rig_template, save_rig
from fgnav.sim.ground import ground_drive
from fgnav.sim.multirotor import DEG, MultirotorNoise


def test_jacobian_matches_a_numerical_derivative() -> None:
    rng = np.random.default_rng(3)
    n = 5
    R = Rotation.random(n, random_state=4).as_matrix()
    x = NavStates(R, rng.normal(0, 10, (n, 3)), rng.normal(0, 5, (n, 3)))
    model = NonHolonomicModel(np.array([0.4, -0.3, 0.8]), rng.normal(0, 0.5, (n, 3)))
    lin = model.linearize(x)
    assert lin.z.shape == (n, 2) and lin.H.shape == (n, 2, 9)
    h = 1e-6
    for k in range(9):
        d = np.zeros((n, 9))
        d[:, k] = h
        num = (model.predict(x.plus(d)) - model.predict(x.plus(-d))) / (2 * h)
        np.testing.assert_allclose(lin.H[:, :, k], num, atol=1e-6)
    # the prediction itself: body-frame velocity of the point, across and up
    u = np.einsum("nji,nj->ni", R, x.enu_v) + np.cross(model.omega_nb_body, model.body_p_point)
    np.testing.assert_allclose(lin.z, u[:, 1:3])


def test_rig_keys_round_trip_and_bad_values_name_the_key(tmp_path) -> None:  # type: ignore[no-untyped-def]
    text = rig_template().replace("vehicle: multirotor", "vehicle: ground")
    text += "nonholonomic:\n  sigma_m_s: [0.2, 0.05]\n  lever_arm_m: [-1.2, 0.0, -0.4]\n"
    p = tmp_path / "rig.yaml"
    p.write_text(text)
    rig = load_rig(p)
    assert rig.uses_nonholonomic and rig.nonholonomic.sigma == (0.2, 0.05)
    assert rig.nonholonomic.lever_arm == (-1.2, 0.0, -0.4)
    again = load_rig(save_rig(rig, tmp_path / "again.yaml"))
    assert again.nonholonomic == rig.nonholonomic
    off = dataclasses.replace(rig, nonholonomic=dataclasses.replace(rig.nonholonomic, enabled=False))
    assert not load_rig(save_rig(off, tmp_path / "off.yaml")).uses_nonholonomic
    assert not dataclasses.replace(rig, vehicle=VehicleKind.MULTIROTOR).uses_nonholonomic
    p.write_text(text.replace("[0.2, 0.05]", "[0.2]"))
    with pytest.raises(RigError, match=r"nonholonomic\.sigma_m_s: expected \[lateral, vertical\]"):
        load_rig(p)
    p.write_text(text + "  slip: 1\n")
    with pytest.raises(RigError, match=r"nonholonomic: unknown key\(s\) \['slip'\]"):
        load_rig(p)


def _outage_figures(seed: int, method: str, nonholonomic: bool) -> tuple[float, float]:
    """Horizontal RMS error [m] and RMS error/sigma over a 40 s GNSS outage of a 150 s drive."""
    noise = MultirotorNoise(accel_noise_density=5e-3, gyro_noise_density=5e-4, accel_bias=0.1, gyro_bias=0.1 * DEG)
    mf = ground_drive(seed, speed=5.0, duration_s=150.0, noise=noise)
    g = mf.flight.gnss
    gap = (g["t"] >= 60.0) & (g["t"] < 100.0)
    fl = Flight(imu=mf.flight.imu, gnss=g[~gap].reset_index(drop=True), meta=dict(mf.flight.meta))
    opts = BatchOptions(nonholonomic=nonholonomic) if method == "batch" else EkfOptions(nonholonomic=nonholonomic)
    tr = solve(fl, mf.rig, method=method, options=opts).trajectory
    te = mf.truth
    p = np.column_stack([np.interp(tr.t_s, te.t_s, te.enu_p[:, k]) for k in range(3)])
    m = (tr.t_s >= 60.0) & (tr.t_s < 100.0)
    e = (tr.enu_p - p)[m, :2]
    assert tr.sigma_p is not None
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1)))), float(np.sqrt(np.mean((e / tr.sigma_p[m, :2]) ** 2)))


def test_outage_of_a_car_is_bridged_better_with_the_constraint() -> None:
    """Seeds 1-3 pooled.

    Measured: batch 0.18/0.22/0.17 m with it, 0.40/0.39/0.26 m without; EKF 0.8-1.3 m against 11-22 m.
    """
    seeds = (1, 2, 3)
    fig = {(m, nh): [_outage_figures(s, m, nh) for s in seeds] for m in ("batch", "ekf") for nh in (True, False)}

    def rms(m: str, nh: bool) -> float:
        return float(np.mean([f[0] for f in fig[(m, nh)]]))

    assert rms("batch", True) < 0.7 * rms("batch", False), fig
    # a filter has no future to interpolate from: the constraint is most of what bridges the gap
    assert rms("ekf", True) < 0.2 * rms("ekf", False), fig
    for m in ("batch", "ekf"):
        z = [f[1] for f in fig[(m, True)]]
        assert all(0.3 < v < 1.5 for v in z), (m, z)
