# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Checks of a flight and its rig at the solvers' entry: one line that names the fix.

The importers check their own units; a flight folder written by hand, or a rig from another
flight, reaches the solvers unchecked. :func:`check_inputs` catches what would otherwise end in a
traceback or in silent errors of metres:

- a rig origin far (more than :data:`MAX_ORIGIN_DISTANCE_M`) from the data;
- specific force in g (static ``|f|`` about 1) or without gravity, angular rate in deg/s (gyros
  that rotate the measured gravity 57 times too fast, or rates beyond any gyro's range);
- latitude/longitude in radians (positions that move 57 times slower than the GNSS velocity says);
- GNSS and IMU clocks that do not describe one time line: time in milliseconds, spans that do not
  overlap, or implausible fix rates;
- a log too short to align (:data:`MIN_ALIGN_SPAN_S`).
"""

from __future__ import annotations

import math

import numpy as np

from fgnav.core.streams import FlightStreams
from fgnav.errors import SolverError
from fgnav.frames import exp_so3, geodetic2enu, prefix_products
from fgnav.ppk.measurements import sensor_times
from fgnav.rig import Rig

MAX_ORIGIN_DISTANCE_M = 50_000.0
"""Largest distance between the rig's ENU origin and the first GNSS fix [m]."""
MIN_ALIGN_SPAN_S = 3.0
"""Shortest IMU record that can be aligned (levelling or velocity matching) [s]."""
GRAVITY = 9.80665


def _span(t: np.ndarray) -> str:
    return f"{t[0]:.3f}-{t[-1]:.3f} s" if len(t) else "nothing"


def check_inputs(fs: FlightStreams, rig: Rig) -> None:
    """Raise :class:`SolverError` (one line naming the fix) if the flight cannot be what it claims.

    Args:
        fs: the flight's typed streams (raw IMU, as in ``imu.csv``).
        rig: the rig.
    """
    imu = fs.imu
    if imu is None or len(imu.stamp_ns) < 3:
        raise SolverError("the flight has no IMU data (imu.csv with at least 3 rows is needed)")
    t = fs.t_s(imu.stamp_ns) + rig.imu.time_offset_s
    span = float(t[-1] - t[0])
    if span < MIN_ALIGN_SPAN_S:
        raise SolverError(
            f"log too short to align: the IMU covers {span:.2f} s ({_span(t)}); at least {MIN_ALIGN_SPAN_S:g} s "
            "are needed (levelling at rest or velocity matching in motion)"
        )
    _check_accel(imu.accel_imu)
    g = fs.gnss
    if g is None or not len(g):
        _check_gyro(t, imu.accel_imu, imu.gyro_imu, None)
        return
    tg = sensor_times(fs, g.stamp_ns, rig.gnss)
    _check_times(t, tg)
    _check_gyro(t, imu.accel_imu, imu.gyro_imu, _rest_times(tg, g.lat_deg, g.lon_deg, g.h_m, g.enu_v_ant))
    _check_radians(tg, g.lat_deg, g.lon_deg, g.h_m, g.enu_v_ant)
    if rig.origin is not None:
        d = geodetic2enu(np.array([g.lat_deg[0]]), np.array([g.lon_deg[0]]), np.array([g.h_m[0]]), rig.origin)[0]
        dist = float(np.hypot(d[0], d[1]))
        if not math.isfinite(dist) or dist > MAX_ORIGIN_DISTANCE_M:
            o = rig.origin
            raise SolverError(
                f"rig origin ({o[0]:.4f}, {o[1]:.4f}) is {dist / 1000:.0f} km from the first GNSS fix "
                f"({g.lat_deg[0]:.4f}, {g.lon_deg[0]:.4f}): set the rig's origin near the flight, or remove it "
                "(origin: null uses the first fix)"
            )


def _check_accel(accel: np.ndarray) -> None:
    f = np.linalg.norm(accel, axis=1)
    f = f[np.isfinite(f)]
    if not len(f):
        raise SolverError("imu.csv: the accelerometer columns ax, ay, az hold no finite value")
    med = float(np.median(f))
    if 0.5 < med < 2.0:
        raise SolverError(
            f"imu.csv: the specific force |f| is {med:.2f} (median): in g, not m/s^2; multiply ax, ay, az by 9.80665"
        )
    if med < 0.5:
        raise SolverError(
            f"imu.csv: the specific force |f| is {med:.3f} m/s^2 (median): gravity is missing (linear acceleration?); "
            "ax, ay, az must be the accelerometer's specific force, about 9.8 m/s^2 at rest"
        )
    if med > 30.0:
        raise SolverError(
            f"imu.csv: the specific force |f| is {med:.1f} (median), not about 9.8 m/s^2: check the unit of ax, ay, az "
            "(m/s^2 expected; mg or cm/s^2?)"
        )


def _rest_times(
    tg: np.ndarray, lat: np.ndarray, lon: np.ndarray, h: np.ndarray, enu_v: np.ndarray | None
) -> np.ndarray | None:
    """GNSS epochs at which the vehicle is at rest (horizontal speed below 0.3 m/s), or None."""
    if len(tg) < 3:
        return None
    if enu_v is not None and np.isfinite(enu_v).all():
        sp = np.hypot(enu_v[:, 0], enu_v[:, 1])
    else:
        p = geodetic2enu(lat, lon, h, (float(lat[0]), float(lon[0]), float(h[0])))
        k = np.minimum(np.searchsorted(tg, tg + 3.0), len(tg) - 1)
        sp = np.hypot(*(p[k, :2] - p[:, :2]).T) / np.maximum(tg[k] - tg, 1e-6)
    rest: np.ndarray = tg[sp < 0.3]
    return rest


def _check_gyro(t: np.ndarray, accel: np.ndarray, gyro: np.ndarray, rest_t: np.ndarray | None) -> None:
    w = np.linalg.norm(gyro, axis=1)
    w = w[np.isfinite(w)]
    if len(w) and float(np.max(w)) > 40.0:  # beyond the 2000 deg/s full scale of any MEMS gyro
        raise SolverError(
            f"imu.csv: the angular rate reaches {np.max(w):.0f} rad/s: in deg/s, not rad/s; multiply wx, wy, wz by "
            "pi/180"
        )
    if rest_t is None or len(rest_t) < 3:
        return
    ratio = _gyro_gravity_ratio(t, accel, gyro, rest_t)
    if ratio is not None and ratio > 5.0:
        raise SolverError(
            f"imu.csv: the gyros turn the measured gravity {ratio:.0f} times faster than the accelerometers see it "
            "turn: angular rate in deg/s, not rad/s; multiply wx, wy, wz by pi/180"
        )


STEADY_ACCEL_STD = 0.25
"""Largest standard deviation of one accelerometer axis within a window at rest [m/s^2]."""


def _gyro_gravity_ratio(
    t: np.ndarray, accel: np.ndarray, gyro: np.ndarray, rest_t: np.ndarray, window_s: float = 1.0
) -> float | None:
    """How much more the gyros turn the measured gravity than the accelerometers see it turn, at rest.

    Over consecutive windows at rest (a GNSS epoch slower than 0.3 m/s within 1 s and a steady
    specific force, ``STEADY_ACCEL_STD``: there it is gravity, which a multirotor's thrust in hover
    or flight is not), the gyros' rotation
    of the first window's ``f`` into the next (``turned``) against the angle between the two
    (``seen``, at least 1 deg): the median ratio over the windows where the gyros turn ``f`` by more
    than 10 deg; None when fewer than three do. A gyro in rad/s at rest turns ``f`` by far less than
    10 deg a second; deg/s read as rad/s turns it by tens of degrees while the accelerometers see
    nothing turn.
    """
    n = len(t)
    dt = float(np.median(np.diff(t)))
    if not (dt > 0) or not np.isfinite(accel).all() or not np.isfinite(gyro).all():
        return None
    m = max(int(round(window_s / dt)), 1)
    k = n // m
    if k < 3:
        return None
    windows = accel[: k * m].reshape(k, m, 3)
    f = windows.mean(axis=1)
    steps = exp_so3(gyro[1 : k * m] * np.diff(t[: k * m])[:, None])
    C = prefix_products(np.concatenate([np.eye(3)[None], steps]))  # body attitude change since the start
    Ck = C[m // 2 :: m][:k]
    norm = np.linalg.norm(f, axis=1)
    tc = t[: k * m].reshape(k, m).mean(axis=1)
    j = np.clip(np.searchsorted(rest_t, tc), 1, max(len(rest_t) - 1, 1))
    near_rest = np.minimum(np.abs(rest_t[j] - tc), np.abs(rest_t[j - 1] - tc)) < 1.0
    # at rest the specific force is steady: a hovering multirotor's (thrust, along the body z
    # whatever the gyros turn) shakes by about 1 m/s^2 at 1 s windows, one on the ground by 0.01-0.03
    # (the ArduCopter log: a GNSS shift of 64 ms made its hover windows "at rest" and the ratio 7)
    steady = windows.std(axis=1).max(axis=1) < STEADY_ACCEL_STD
    near_g = (np.abs(norm - GRAVITY) < 1.5) & near_rest & steady
    ratios = []
    for i in range(k - 1):
        if not (near_g[i] and near_g[i + 1]):
            continue
        a, b = f[i] / norm[i], f[i + 1] / norm[i + 1]
        seen = math.acos(float(np.clip(a @ b, -1.0, 1.0)))
        pred = Ck[i + 1].T @ Ck[i] @ a  # f of window i expressed in the body axes of window i+1
        turned = math.acos(float(np.clip(pred @ a, -1.0, 1.0)))
        if turned > math.radians(10.0):
            ratios.append(turned / max(seen, math.radians(1.0)))
    if len(ratios) < 3:
        return None
    return float(np.median(ratios))


def _check_times(t: np.ndarray, tg: np.ndarray) -> None:
    if len(tg) < 2:
        return
    span_i, span_g = float(t[-1] - t[0]), float(tg[-1] - tg[0])
    dtg = float(np.median(np.diff(tg)))
    where = f"GNSS covers {_span(tg)}, IMU {_span(t)}"
    if dtg > 20.0 and span_i > 0 and span_g > 100.0 * span_i:
        raise SolverError(f"{where}: GNSS time in milliseconds? gnss.csv t must be in seconds")
    if span_i > 0 and span_g > 0 and span_i > 100.0 * span_g and len(tg) > 10:
        raise SolverError(
            f"{where} ({len(tg)} fixes in {span_g:.3g} s): GNSS or IMU time in the wrong unit? both must be in seconds"
        )
    lo, hi = max(t[0], tg[0]), min(t[-1], tg[-1])
    overlap = max(0.0, float(hi - lo))
    if overlap < 0.5 * min(span_i, span_g):
        raise SolverError(
            f"{where}: the IMU and GNSS time spans do not overlap ({overlap:.1f} s in common); do they share one "
            "time base (imu/gnss time_offset_s in the rig)?"
        )


def _check_radians(tg: np.ndarray, lat: np.ndarray, lon: np.ndarray, h: np.ndarray, enu_v: np.ndarray | None) -> None:
    if not (np.all(np.abs(lat) <= math.pi / 2 + 1e-9) and np.all(np.abs(lon) <= math.pi + 1e-9)):
        return
    if enu_v is None or len(tg) < 5 or not np.isfinite(enu_v).all():
        return
    p = geodetic2enu(lat, lon, h, (float(lat[0]), float(lon[0]), float(h[0])))
    d_pos = float(np.sum(np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1]))))
    sp = np.hypot(enu_v[:, 0], enu_v[:, 1])
    d_vel = float(np.sum(0.5 * (sp[1:] + sp[:-1]) * np.diff(tg)))
    if d_vel > 20.0 and d_pos < d_vel / 20.0:
        raise SolverError(
            f"gnss.csv: the fixes move {d_pos:.1f} m while the GNSS velocity says {d_vel:.0f} m, and every lat/lon "
            "lies within +-pi: lat/lon in radians? they must be in degrees"
        )


_STATE_NAMES = {"x": "pose", "v": "velocity", "b": "IMU biases", "g": "GNSS error state", "l": "lever arm"}


def indeterminate_key(err: BaseException) -> tuple[str, int] | None:
    """``(symbol character, index)`` of the variable gtsam names in an indeterminate-system error."""
    import re

    m = re.search(r"Symbol:\s*([A-Za-z])(\d+)", str(err))
    if m:
        return m.group(1).lower(), int(m.group(2))
    return None


def solver_failure(err: BaseException, what: str, t_nodes: np.ndarray | None = None) -> SolverError:
    """One-line :class:`SolverError` for an unexpected failure inside a solver (gtsam, numpy, indexing).

    An indeterminate system (gtsam's ``IndeterminantLinearSystemException``) names the variable
    (state and node, with its epoch when ``t_nodes`` is known) and what usually causes it.
    """
    key = indeterminate_key(err)
    if key is not None or "Indeterminant" in str(err):
        where = ""
        if key is not None:
            c, i = key
            state = _STATE_NAMES.get(c, f"variable {c}")
            when = ""
            if t_nodes is not None and c in "xvb" and 0 <= i < len(t_nodes):
                lo, hi = max(i - 1, 0), min(i + 1, len(t_nodes) - 1)
                when = f" at t={t_nodes[i]:.2f} s (nodes {lo}-{hi}: {t_nodes[lo]:.2f}-{t_nodes[hi]:.2f} s)"
            where = f" near the {state} of node {i}{when}"
        return SolverError(
            f"{what}: the system is indeterminate{where}: that state is not observable from the data there "
            "(no aiding, a heading nothing fixes, or sigmas far too small); check the rig's noise and the aiding "
            "in that span, or try --method batch"
        )
    first = str(err).strip().splitlines()[0] if str(err).strip() else ""
    return SolverError(f"{what}: {type(err).__name__}: {first[:200]} (unexpected; please report it with the log)")
