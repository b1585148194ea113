# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Post-fit residuals of every aiding measurement against a trajectory, normalized by their sigma.

The trajectory (any method, or a file) is interpolated to each measurement's time: position
with the cubic Hermite spline through positions and velocities, attitude by spherical linear
interpolation. Each measurement is predicted with its model (:mod:`fgnav.models`: the same
vectorized definitions the solvers use), so ``residual = measured - predicted`` (azimuth wrapped), and
divided by the measurement's 1-sigma from :func:`fgnav.ppk.measurements.collect` (the rig's
calibration applied, the GNSS correlated-error inflation included).

Flags follow the second stage of the solvers (:class:`fgnav.ppk.batch.BatchOptions`): a GNSS
position or velocity epoch whose whitened norm exceeds ``gnss_outlier_sigma * sqrt(3)`` is
``DOWNWEIGHTED``; a station range above ``track_outlier_sigma`` or an angle pair whose norm
exceeds ``track_outlier_sigma * sqrt(2)`` is ``REJECTED``. They are evaluated at the final
trajectory, so they can differ from the solver's own decisions (taken at the stage-1 or window
estimate), which the solution's diagnostics count.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.spatial.transform import Rotation, Slerp

from fgnav._typing import FloatArray
from fgnav.core.state import NavStates
from fgnav.core.streams import FlightStreams
from fgnav.frames import geodetic2enu
from fgnav.io.flight import Flight
from fgnav.io.trajectory import Trajectory
from fgnav.models import GnssPositionModel, GnssVelocityModel
from fgnav.ppk.imu import NavEnvironment, prepare_imu
from fgnav.ppk.measurements import collect
from fgnav.rig import Rig


class Flag(enum.IntEnum):
    """What the second-stage rule does with a measurement at this residual."""

    USED = 0
    DOWNWEIGHTED = 1
    REJECTED = 2


@dataclass(frozen=True)
class SensorResiduals:
    """Normalized residuals of one factor group (GNSS position, GNSS velocity, a station's range or angles).

    Attributes:
        sensor: ``gnss`` or the station id.
        group: ``position``, ``velocity``, ``range`` or ``angles``.
        components: names of the columns of ``normalized`` (``e, n, u``; ``range``;
            ``azimuth, elevation``).
        t_s: (N,) measurement epochs [s].
        normalized: (N, C) ``(measured - predicted) / sigma`` [-].
        norm: (N,) Euclidean norm of each row of ``normalized`` [-].
        flag: (N,) :class:`Flag` values.
        enu_p: (N, 3) interpolated IMU position at each epoch [m] (for maps).
        rate: (N, C) time derivative of the normalized prediction along the trajectory [1/s]
            (:func:`time_offset_tests`), or None.
    """

    sensor: str
    group: str
    components: tuple[str, ...]
    t_s: FloatArray
    normalized: FloatArray
    norm: FloatArray
    flag: np.ndarray
    enu_p: FloatArray
    rate: FloatArray | None = None

    @property
    def name(self) -> str:
        """``sensor group``, e.g. ``gnss position`` or ``laser1 range``."""
        return f"{self.sensor} {self.group}"


class _Interpolator:
    """Position (Hermite), velocity and attitude (slerp) of a trajectory at arbitrary times."""

    def __init__(self, traj: Trajectory, origin: tuple[float, float, float]) -> None:
        t = np.asarray(traj.t_s, float)
        keep = np.concatenate([[True], np.diff(t) > 0])
        self.t = t[keep]
        p = traj.enu_p
        if tuple(np.round(traj.origin, 9)) != tuple(np.round(origin, 9)):
            geo = traj.geodetic()
            p = geodetic2enu(geo[:, 0], geo[:, 1], geo[:, 2], origin)
        self.spline = CubicHermiteSpline(self.t, p[keep], traj.enu_v[keep], axis=0)
        self.slerp = Slerp(self.t, Rotation.from_matrix(traj.enu_R_body[keep]))

    def inside(self, t: FloatArray) -> np.ndarray:
        return np.asarray((t >= self.t[0]) & (t <= self.t[-1]), bool)

    def at(self, t: FloatArray) -> NavStates:
        return NavStates(enu_R_body=self.slerp(t).as_matrix(), enu_p=self.spline(t), enu_v=self.spline(t, 1))


def aiding_residuals(
    traj: Trajectory,
    flight: Flight | FlightStreams,
    rig: Rig,
    *,
    gnss_outlier_sigma: float = 4.0,
    track_outlier_sigma: float = 4.0,
    velocity: bool = True,
) -> list[SensorResiduals]:
    """Compute the normalized post-fit residuals of the flight's aiding measurements against ``traj``.

    Args:
        traj: the trajectory (IMU reference point), any method.
        flight: the flight it was solved from.
        rig: the rig it was solved with (lever arms, station positions, calibrations, sigmas).
        gnss_outlier_sigma: GNSS flag threshold (as :class:`fgnav.ppk.batch.BatchOptions`).
        track_outlier_sigma: station flag threshold.
        velocity: also the GNSS velocity residuals (they need the IMU stream; the time-offset
            test does not use them).

    Returns:
        One entry per factor group that has measurements inside the trajectory's time span
        (GNSS position, GNSS velocity, then each station's range and angles).

    Raises:
        SolverError: if the flight cannot be read with the rig (no ENU origin ...).
    """
    meas = collect(flight, rig)
    ip = _Interpolator(traj, meas.origin)
    out: list[SensorResiduals] = []
    thr_g = gnss_outlier_sigma * math.sqrt(3.0)
    g = meas.gnss
    if g is not None:
        m = ip.inside(g.t_s)
        if m.any():
            t = g.t_s[m]
            x = ip.at(t)
            lever = np.asarray(rig.gnss.lever_arm, float)
            gm = GnssPositionModel(lever)
            z = -gm.residual(gm.predict(x), g.enu_p[m]) / g.sigma_p[m]
            dz = _rate(lambda tt: gm.predict(ip.at(tt)), t, ip) / g.sigma_p[m]
            out.append(_entry("gnss", "position", ("e", "n", "u"), t, z, x.enu_p, thr_g, Flag.DOWNWEIGHTED, dz))
            if velocity and g.enu_v is not None and g.sigma_v is not None:
                imu = prepare_imu(flight, rig)
                env = NavEnvironment.at(meas.origin, earth_rotation=rig.imu.earth_rotation)
                gyro = imu.gyro_body[imu.interval_index(t)]
                omega_nb = gyro - np.einsum("nji,j->ni", x.enu_R_body, env.omega_ie_enu)
                vm = GnssVelocityModel(lever, omega_nb)
                zv = -vm.residual(vm.predict(x), g.enu_v[m]) / g.sigma_v[m]
                out.append(_entry("gnss", "velocity", ("ve", "vn", "vu"), t, zv, x.enu_p, thr_g, Flag.DOWNWEIGHTED))
    for tr in meas.tracks:
        m = ip.inside(tr.t_s)
        if not m.any():
            continue
        t = tr.t_s[m]
        x = ip.at(t)
        z = -tr.model.residual(tr.model.predict(x), tr.z[m]) / tr.sigma[m]
        pred0 = tr.model.predict(x)

        def shifted(tt: FloatArray, model=tr.model, base=pred0) -> FloatArray:  # type: ignore[no-untyped-def]
            # the change from the prediction at t, on the measurement's manifold (azimuth wrapped)
            return np.asarray(model.residual(model.predict(ip.at(tt)), base), float)

        dz = _rate(shifted, t, ip) / tr.sigma[m]
        sid = tr.station_id
        thr_a = track_outlier_sigma * math.sqrt(2.0)
        out.append(
            _entry(sid, "range", ("range",), t, z[:, :1], x.enu_p, track_outlier_sigma, Flag.REJECTED, dz[:, :1])
        )
        out.append(
            _entry(sid, "angles", ("azimuth", "elevation"), t, z[:, 1:], x.enu_p, thr_a, Flag.REJECTED, dz[:, 1:])
        )
    return out


def _entry(
    sensor: str,
    group: str,
    comps: tuple[str, ...],
    t: FloatArray,
    z: FloatArray,
    p: FloatArray,
    threshold: float,
    bad: Flag,
    rate: FloatArray | None = None,
) -> SensorResiduals:
    norm = np.linalg.norm(z, axis=1)
    flag = np.where(norm > threshold, int(bad), int(Flag.USED)).astype(np.int8)
    return SensorResiduals(
        sensor=sensor, group=group, components=comps, t_s=t, normalized=z, norm=norm, flag=flag, enu_p=p, rate=rate
    )


RATE_STEP_S = 0.01
"""Half step of the central difference of a prediction along the trajectory [s]."""


def _rate(predict: Callable[[FloatArray], FloatArray], t: FloatArray, ip: _Interpolator) -> FloatArray:
    """Central difference of ``predict`` along the trajectory (one-sided at its ends) [unit/s]."""
    lo = np.maximum(t - RATE_STEP_S, ip.t[0])
    hi = np.minimum(t + RATE_STEP_S, ip.t[-1])
    span = np.where(hi > lo, hi - lo, np.inf)
    out: FloatArray = (np.asarray(predict(hi), float) - np.asarray(predict(lo), float)) / span[:, None]
    return out


@dataclass(frozen=True)
class TimeOffsetTest:
    """Post-fit test of a sensor's time offset relative to the trajectory.

    Attributes:
        sensor: ``gnss`` or the station id.
        offset_s: the shift of its stamps that fits its residuals best [s] (to add to the rig's
            ``time_offset_s``).
        sigma_s: its 1-sigma, inflated for residuals that are correlated in time or larger than
            their sigma [s].
        n: measurements used.
    """

    sensor: str
    offset_s: float
    sigma_s: float
    n: int

    def significant(self, sigmas: float, min_s: float) -> bool:
        """Beyond ``sigmas`` of its 1-sigma and at least ``min_s``."""
        return bool(abs(self.offset_s) > max(sigmas * self.sigma_s, min_s))


def time_offset_tests(residuals: list[SensorResiduals]) -> list[TimeOffsetTest]:
    """Least-squares time shift per sensor from its post-fit residuals and prediction rates.

    A measurement stamped ``delta`` early reads the prediction at ``t + delta``: its normalized
    residual is about ``rate * delta``. Over a sensor's used measurements ``delta = sum(rate z) /
    sum(rate^2)`` with the 1-sigma ``1 / sqrt(sum(rate^2))``, inflated by the residuals' RMS (when
    above 1) and by ``sqrt((1 + rho) / (1 - rho))`` for their lag-1 autocorrelation ``rho``. The
    trajectory was fitted to these same measurements, so a shift common to every sensor is largely
    absorbed (the test sees each sensor's offset relative to the others, and to the IMU where the
    vehicle accelerates); a significant result is a sensor whose clock disagrees.
    """
    by: dict[str, list[SensorResiduals]] = {}
    for r in residuals:
        if r.rate is not None and r.group != "velocity":
            by.setdefault(r.sensor, []).append(r)
    out = []
    for sensor, groups in by.items():
        num = den = 0.0
        infl = 1.0
        n = 0
        for r in groups:
            assert r.rate is not None
            use = (r.flag == int(Flag.USED)) & np.isfinite(r.normalized).all(axis=1) & np.isfinite(r.rate).all(axis=1)
            if use.sum() < 10:
                continue
            z, d = r.normalized[use], r.rate[use]
            num += float(np.sum(d * z))
            den += float(np.sum(d * d))
            n += int(use.sum())
            rms = float(np.sqrt(np.mean(z**2)))
            rho = float(np.nanmean([np.corrcoef(z[:-1, k], z[1:, k])[0, 1] for k in range(z.shape[1])]))
            rho = min(max(rho if math.isfinite(rho) else 0.0, 0.0), 0.95)
            infl = max(infl, max(rms, 1.0) * math.sqrt((1 + rho) / (1 - rho)))
        if den > 0 and n:
            out.append(TimeOffsetTest(sensor, num / den, infl / math.sqrt(den), n))
    return out


__all__ = ["Flag", "SensorResiduals", "TimeOffsetTest", "aiding_residuals", "time_offset_tests"]
