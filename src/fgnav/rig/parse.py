# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Reading a rig file: validation of the parsed YAML/TOML into :class:`~fgnav.rig.schema.Rig`.

Every error is one line naming the file and the key (``rig.yaml.imu.scale: ...``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from fgnav.errors import RigError
from fgnav.frames import rpy2matrix
from fgnav.rig.schema import (
    DEG,
    SCHEMA_VERSION,
    AxisIntrinsics,
    Channel,
    GnssConfig,
    ImuConfig,
    InitialAttitude,
    LossKind,
    NonHolonomic,
    PointOfInterest,
    Rig,
    RobustLoss,
    Station,
    StationKind,
    VehicleKind,
)

LIMITS: dict[str, tuple[float, float]] = {
    "accelerometer_noise_density": (0.0, 10.0),
    "accelerometer_random_walk": (0.0, 10.0),
    "gyroscope_noise_density": (0.0, 1.0),
    "gyroscope_random_walk": (0.0, 1.0),
    "residual_bias_sigma_m_s2": (0.0, 10.0),
    "residual_bias_sigma_deg_h": (0.0, 200_000.0),
    "misalignment": (-0.5, 0.5),
    "scale": (0.5, 2.0),
    "bias_m_s2": (-100.0, 100.0),
    "bias_deg_s": (-1000.0, 1000.0),
    "time_offset_s": (-3600.0, 3600.0),
    "time_drift_ppm": (-1.0e4, 1.0e4),
    "lever_arm_m": (-100.0, 100.0),
    "target_lever_arm_m": (-100.0, 100.0),
    "sigma_pos_m": (0.0, 1000.0),
    "sigma_vel_m_s": (0.0, 1000.0),
    "sigma_pos_correlated_m": (0.0, 1000.0),
    "correlation_time_s": (0.0, 1.0e6),
    "threshold": (0.0, 100.0),
    "enu_m": (-1.0e6, 1.0e6),
    "lat_deg": (-90.0, 90.0),
    "lon_deg": (-180.0, 360.0),
    "h_m": (-2000.0, 100_000.0),
    "orientation_rpy_deg": (-360.0, 360.0),
    "mounting_rpy_deg": (-360.0, 360.0),
    "bias_m": (-1.0e4, 1.0e4),
    "bias_deg": (-360.0, 360.0),
    "sigma_m": (0.0, 1.0e4),
    "sigma_deg": (0.0, 90.0),
    # calibration sigmas (issue 11) and the initial attitude
    "misalignment_sigma": (0.0, 0.5),
    "scale_sigma": (0.0, 1.0),
    "bias_sigma_m_s2": (0.0, 100.0),
    "bias_sigma_deg_s": (0.0, 1000.0),
    "bias_sigma_m": (0.0, 1.0e4),
    "bias_sigma_deg": (0.0, 360.0),
    "rpy_deg": (-360.0, 360.0),
    "heading_deg": (-360.0, 360.0),
    "heading_sigma_deg": (0.0, 360.0),
    "sigma_m_s": (0.0, 1000.0),
}
"""Plausible range of each numeric key (file units); a value outside is an error (docs/rig.md)."""


def _limit(where: str) -> tuple[float, float] | None:
    return LIMITS.get(where.rsplit(".", 1)[-1].split("[")[0])


def _num(value: Any, *, where: str, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RigError(f"{where}: expected a number, found {_show(value)}")
    try:
        v = float(value)
    except OverflowError as err:
        raise RigError(
            f"{where}: expected a number of a plausible size, found an integer of {len(str(value))} digits"
        ) from err
    if not math.isfinite(v):
        raise RigError(f"{where}: expected a finite number, found {value!r}")
    if positive and v <= 0:
        raise RigError(f"{where}: expected a positive number, found {value!r}")
    if nonneg and v < 0:
        raise RigError(f"{where}: expected a non-negative number, found {value!r}")
    lim = _limit(where)
    if lim is not None and not lim[0] <= v <= lim[1]:
        raise RigError(f"{where}: {value!r} is outside the plausible range [{lim[0]:g}, {lim[1]:g}]")
    return v


def _drift(sec: Any, where: str) -> dict[str, Any]:
    """``time_drift_ppm`` and ``time_drift_epoch_s`` of a GNSS or station section (epoch: null or a number)."""
    epoch = sec.get("time_drift_epoch_s", None)
    return {
        "time_drift_ppm": _num(sec.get("time_drift_ppm", 0.0), where=f"{where}.time_drift_ppm"),
        "time_drift_epoch_s": None if epoch is None else _num(epoch, where=f"{where}.time_drift_epoch_s"),
    }


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."


def _vec3(values: Any, *, where: str) -> tuple[float, float, float]:
    if not isinstance(values, list | tuple) or len(values) != 3:
        raise RigError(f"{where}: expected 3 numbers, found {_show(values)}")
    x, y, z = (_num(v, where=where) for v in values)
    return (x, y, z)


def _bool(value: Any, *, where: str) -> bool:
    if not isinstance(value, bool):
        raise RigError(f"{where}: expected true or false, found {_show(value)}")
    return value


class _Section:
    """A mapping being read, that remembers which keys were used, for unknown-key errors."""

    def __init__(self, data: Any, where: str) -> None:
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise RigError(f"{where}: expected a mapping, found {type(data).__name__}")
        self.data = dict(data)
        self.where = where
        self.used: set[str] = set()

    def get(self, key: str, default: Any = None) -> Any:
        self.used.add(key)
        return self.data.get(key, default)

    def has(self, key: str) -> bool:
        return key in self.data

    def sub(self, key: str) -> _Section:
        self.used.add(key)
        return _Section(self.data.get(key), f"{self.where}.{key}")

    def done(self) -> None:
        unknown = sorted(map(str, set(self.data) - self.used))
        if unknown:
            raise RigError(f"{self.where}: unknown key(s) {unknown}; allowed: {sorted(self.used)}")


def _rotation(sec: _Section, key_rpy: str, key_matrix: str) -> tuple[tuple[float, ...], ...]:
    if sec.has(key_rpy) and sec.has(key_matrix):
        raise RigError(f"{sec.where}: give either {key_rpy} or {key_matrix}, not both")
    if sec.has(key_matrix):
        where = f"{sec.where}.{key_matrix}"
        raw = sec.get(key_matrix)
        if not isinstance(raw, list | tuple) or len(raw) != 3:
            raise RigError(f"{where}: expected a 3x3 rotation matrix (3 rows of 3 numbers), found {_show(raw)}")
        m = np.array([_vec3(row, where=f"{where}[{i}]") for i, row in enumerate(raw)])
        if not np.allclose(m @ m.T, np.eye(3), atol=1e-6) or np.linalg.det(m) < 0:
            raise RigError(f"{where}: expected a 3x3 rotation matrix, found {m.tolist()}")
        R = m
    else:
        rpy = _vec3(sec.get(key_rpy, [0.0, 0.0, 0.0]), where=f"{sec.where}.{key_rpy}")
        R = rpy2matrix(*(np.array(rpy) * DEG))
    return tuple(tuple(float(x) for x in row) for row in R)


def _loss(sec: _Section, default: RobustLoss) -> RobustLoss:
    if not sec.data:
        sec.done()
        return default
    kind_s = sec.get("loss", default.kind.value)
    try:
        kind = LossKind(kind_s)
    except (ValueError, TypeError) as err:
        raise RigError(
            f"{sec.where}.loss: expected one of {[k.value for k in LossKind]}, found {_show(kind_s)}"
        ) from err
    thr = _num(sec.get("threshold", default.threshold), where=f"{sec.where}.threshold", positive=True)
    sec.done()
    return RobustLoss(kind, thr)


def _sigma3(sec: _Section, key: str, unit: float = 1.0) -> tuple[float, float, float]:
    v = _vec3(sec.get(key, [0, 0, 0]), where=f"{sec.where}.{key}")  # >= 0: LIMITS
    return (v[0] * unit, v[1] * unit, v[2] * unit)


def _intrinsics(sec: _Section, bias_key: str, bias_unit: float) -> AxisIntrinsics:
    out = AxisIntrinsics(
        misalignment=_vec3(sec.get("misalignment", [0, 0, 0]), where=f"{sec.where}.misalignment"),
        scale=_vec3(sec.get("scale", [1, 1, 1]), where=f"{sec.where}.scale"),
        bias=tuple(np.array(_vec3(sec.get(bias_key, [0, 0, 0]), where=f"{sec.where}.{bias_key}")) * bias_unit),
        misalignment_sigma=_sigma3(sec, "misalignment_sigma"),
        scale_sigma=_sigma3(sec, "scale_sigma"),
        bias_sigma=_sigma3(sec, bias_key.replace("bias_", "bias_sigma_"), bias_unit),
    )
    if min(out.scale) <= 0:
        raise RigError(f"{sec.where}.scale: scale factors must be positive, found {out.scale}")
    return out


def _poly(value: Any, *, where: str, unit: float) -> tuple[float, float, float]:
    if isinstance(value, int | float) and not isinstance(value, bool):
        value = [value, 0.0, 0.0]
    if not isinstance(value, list | tuple) or not 1 <= len(value) <= 3:
        raise RigError(f"{where}: expected a number or a list [c0, c1, c2], found {_show(value)}")
    vals = [_num(v, where=where) for v in value] + [0.0] * (3 - len(value))
    if vals[0] <= 0 or any(v < 0 for v in vals):
        raise RigError(f"{where}: sigma coefficients must be >= 0 with c0 > 0, found {_show(value)}")
    return (vals[0] * unit, vals[1] * unit, vals[2] * unit)


def _channel(sec: _Section, bias_key: str, sigma_key: str, unit: float, default: Channel) -> Channel:
    scale = _num(sec.get("scale", default.scale), where=f"{sec.where}.scale", positive=True)
    bias = _num(sec.get(bias_key, default.bias / unit), where=f"{sec.where}.{bias_key}") * unit
    if sec.has(sigma_key):
        poly = _poly(sec.get(sigma_key), where=f"{sec.where}.{sigma_key}", unit=unit)
    else:
        poly = default.sigma_poly
    bias_sigma_key = bias_key.replace("bias_", "bias_sigma_")
    scale_sigma = _num(sec.get("scale_sigma", default.scale_sigma), where=f"{sec.where}.scale_sigma", nonneg=True)
    bias_sigma = (
        _num(sec.get(bias_sigma_key, default.bias_sigma / unit), where=f"{sec.where}.{bias_sigma_key}", nonneg=True)
        * unit
    )
    sec.done()
    return Channel(scale, bias, poly, scale_sigma=scale_sigma, bias_sigma=bias_sigma)


def _station(raw: Any, where: str) -> Station:
    sec = _Section(raw, where)
    sid = sec.get("id")
    if not isinstance(sid, str) or not sid or not sid.isprintable():
        raise RigError(f"{where}.id: expected a non-empty printable string, found {_show(sid)}")
    kind_s = sec.get("kind")
    try:
        kind = StationKind(kind_s)
    except (ValueError, TypeError) as err:
        raise RigError(f"{where}.kind: expected 'laser' or 'radar', found {_show(kind_s)}") from err
    pos = sec.sub("position")
    geo = enu = None
    if pos.has("enu_m"):
        enu = _vec3(pos.get("enu_m"), where=f"{pos.where}.enu_m")
    if pos.has("lat_deg") or pos.has("lon_deg") or pos.has("h_m"):
        if enu is not None:
            raise RigError(f"{pos.where}: give either enu_m or lat_deg/lon_deg/h_m, not both")
        geo = (
            _num(pos.get("lat_deg"), where=f"{pos.where}.lat_deg"),
            _num(pos.get("lon_deg"), where=f"{pos.where}.lon_deg"),
            _num(pos.get("h_m"), where=f"{pos.where}.h_m"),
        )
    if geo is None and enu is None:
        raise RigError(f"{pos.where}: missing; give enu_m: [e, n, u] or lat_deg, lon_deg, h_m")
    pos.done()
    d = Station(id=sid, kind=kind)
    if kind is StationKind.RADAR:
        d = dataclasses.replace(
            d,
            range=Channel(sigma_poly=(1.0, 0.0, 0.0)),
            azimuth=Channel(sigma_poly=(0.3 * DEG, 0.0, 0.0)),
            elevation=Channel(sigma_poly=(0.3 * DEG, 0.0, 0.0)),
        )
    st = Station(
        id=sid,
        kind=kind,
        position_geodetic=geo,
        position_enu=enu,
        enu_R_station=_rotation(sec, "orientation_rpy_deg", "enu_R_station"),
        body_p_target=_vec3(sec.get("target_lever_arm_m", [0, 0, 0]), where=f"{where}.target_lever_arm_m"),
        range=_channel(sec.sub("range"), "bias_m", "sigma_m", 1.0, d.range),
        azimuth=_channel(sec.sub("azimuth"), "bias_deg", "sigma_deg", DEG, d.azimuth),
        elevation=_channel(sec.sub("elevation"), "bias_deg", "sigma_deg", DEG, d.elevation),
        robust=_loss(sec.sub("robust"), d.robust),
        time_offset_s=_num(sec.get("time_offset_s", 0.0), where=f"{where}.time_offset_s"),
        **_drift(sec, where),
    )
    sec.done()
    return st


def rig_from_dict(data: Any, *, source: str = "<rig>") -> Rig:
    """Validate a parsed rig document and build a :class:`Rig`.

    Args:
        data: the parsed YAML/TOML mapping.
        source: file name used in error messages.

    Raises:
        RigError: naming the file and the key, on any unknown key, wrong shape or value.
    """
    top = _Section(data, source)
    ver = top.get("schema_version")
    if ver is None:
        raise RigError(f"{source}: missing schema_version (this fgnav writes {SCHEMA_VERSION})")
    if type(ver) is not int or ver != SCHEMA_VERSION:
        raise RigError(f"{source}: schema_version {ver!r} is not supported (expected {SCHEMA_VERSION})")
    origin = None
    if top.has("origin") and top.data["origin"] is not None:
        o = top.sub("origin")
        origin = (
            _num(o.get("lat_deg"), where=f"{o.where}.lat_deg"),
            _num(o.get("lon_deg"), where=f"{o.where}.lon_deg"),
            _num(o.get("h_m"), where=f"{o.where}.h_m"),
        )
        o.done()
    else:
        top.get("origin")

    d_imu = ImuConfig()
    s = top.sub("imu")
    acc = s.sub("accelerometer")
    gyr = s.sub("gyroscope")
    imu = ImuConfig(
        body_R_imu=_rotation(s, "mounting_rpy_deg", "body_R_imu"),
        accel=_intrinsics(acc, "bias_m_s2", 1.0),
        gyro=_intrinsics(gyr, "bias_deg_s", DEG),
        accelerometer_noise_density=_num(
            s.get("accelerometer_noise_density", d_imu.accelerometer_noise_density),
            where=f"{s.where}.accelerometer_noise_density",
            positive=True,
        ),
        accelerometer_random_walk=_num(
            s.get("accelerometer_random_walk", d_imu.accelerometer_random_walk),
            where=f"{s.where}.accelerometer_random_walk",
            positive=True,
        ),
        gyroscope_noise_density=_num(
            s.get("gyroscope_noise_density", d_imu.gyroscope_noise_density),
            where=f"{s.where}.gyroscope_noise_density",
            positive=True,
        ),
        gyroscope_random_walk=_num(
            s.get("gyroscope_random_walk", d_imu.gyroscope_random_walk),
            where=f"{s.where}.gyroscope_random_walk",
            positive=True,
        ),
        accel_bias_sigma=_num(
            acc.get("residual_bias_sigma_m_s2", d_imu.accel_bias_sigma),
            where=f"{acc.where}.residual_bias_sigma_m_s2",
            positive=True,
        ),
        gyro_bias_sigma=_num(
            gyr.get("residual_bias_sigma_deg_h", d_imu.gyro_bias_sigma / DEG * 3600),
            where=f"{gyr.where}.residual_bias_sigma_deg_h",
            positive=True,
        )
        * DEG
        / 3600,
        earth_rotation=_bool(s.get("earth_rotation", True), where=f"{s.where}.earth_rotation"),
        time_offset_s=_num(s.get("time_offset_s", 0.0), where=f"{s.where}.time_offset_s"),
    )
    acc.done()
    gyr.done()
    s.done()

    g = top.sub("gnss")
    d_g = GnssConfig()
    gnss = GnssConfig(
        lever_arm=_vec3(g.get("lever_arm_m", [0, 0, 0]), where=f"{g.where}.lever_arm_m"),
        sigma_pos=_vec3(g.get("sigma_pos_m", list(d_g.sigma_pos)), where=f"{g.where}.sigma_pos_m"),
        sigma_vel=_vec3(g.get("sigma_vel_m_s", list(d_g.sigma_vel)), where=f"{g.where}.sigma_vel_m_s"),
        sigma_pos_correlated=_vec3(
            g.get("sigma_pos_correlated_m", [0, 0, 0]), where=f"{g.where}.sigma_pos_correlated_m"
        ),
        correlation_time_s=_num(g.get("correlation_time_s", 0.0), where=f"{g.where}.correlation_time_s", nonneg=True),
        use_velocity=_bool(g.get("use_velocity", True), where=f"{g.where}.use_velocity"),
        robust=_loss(g.sub("robust"), d_g.robust),
        time_offset_s=_num(g.get("time_offset_s", 0.0), where=f"{g.where}.time_offset_s"),
        **_drift(g, g.where),
    )
    for name, v in (("sigma_pos_m", gnss.sigma_pos), ("sigma_vel_m_s", gnss.sigma_vel)):
        if min(v) <= 0:
            raise RigError(f"{g.where}.{name}: sigmas must be positive, found {list(v)}")
    g.done()

    raw_st = top.get("stations", [])
    if raw_st is None:
        raw_st = []
    if not isinstance(raw_st, list):
        raise RigError(f"{source}.stations: expected a list, found {type(raw_st).__name__}")
    stations = tuple(_station(x, f"{source}.stations[{i}]") for i, x in enumerate(raw_st))
    ids = [st.id for st in stations]
    if len(set(ids)) != len(ids):
        raise RigError(f"{source}.stations: station ids must be unique, found {ids}")
    vehicle = _vehicle(top.get("vehicle"), where=f"{source}.vehicle")
    initial = _initial_attitude(top.sub("initial_attitude")) if top.data.get("initial_attitude") is not None else None
    top.used.add("initial_attitude")
    points = _points_of_interest(top.get("points_of_interest", {}), f"{source}.points_of_interest")
    nhc = _nonholonomic(top.sub("nonholonomic")) if top.data.get("nonholonomic") is not None else NonHolonomic()
    top.used.add("nonholonomic")
    calib = top.get("calibration", {}) or {}
    if not isinstance(calib, Mapping):
        raise RigError(f"{source}.calibration: expected a mapping, found {type(calib).__name__}")
    top.done()
    return Rig(
        origin=origin,
        imu=imu,
        gnss=gnss,
        stations=stations,
        calibration=dict(calib),
        vehicle=vehicle,
        initial_attitude=initial,
        points_of_interest=points,
        nonholonomic=nhc,
    )


def _nonholonomic(sec: _Section) -> NonHolonomic:
    """``nonholonomic: {enabled, sigma_m_s: [lateral, vertical], lever_arm_m: [x, y, z], robust}``."""
    d = NonHolonomic()
    enabled = sec.get("enabled")
    sig = sec.get("sigma_m_s", list(d.sigma))
    where = f"{sec.where}.sigma_m_s"
    if not isinstance(sig, list | tuple) or len(sig) != 2:
        raise RigError(f"{where}: expected [lateral, vertical] 1-sigma [m/s], found {_show(sig)}")
    s2 = (_num(sig[0], where=where, positive=True), _num(sig[1], where=where, positive=True))
    out = NonHolonomic(
        enabled=None if enabled is None else _bool(enabled, where=f"{sec.where}.enabled"),
        sigma=s2,
        lever_arm=_vec3(sec.get("lever_arm_m", list(d.lever_arm)), where=f"{sec.where}.lever_arm_m"),
        robust=_loss(sec.sub("robust"), d.robust),
    )
    sec.done()
    return out


def _vehicle(value: Any, *, where: str) -> VehicleKind | None:
    if value is None:
        return None
    try:
        return VehicleKind(value)
    except ValueError as err:
        raise RigError(f"{where}: expected one of {[k.value for k in VehicleKind]}, found {value!r}") from err


def _initial_attitude(sec: _Section) -> InitialAttitude:
    """``initial_attitude``: ``rpy_deg`` + ``sigma_deg``, or ``heading_deg`` + ``heading_sigma_deg``."""
    if sec.has("rpy_deg") == sec.has("heading_deg"):
        raise RigError(
            f"{sec.where}: give either rpy_deg: [roll, pitch, yaw] with sigma_deg: [3 numbers], "
            f"or heading_deg (compass, clockwise from true north) with heading_sigma_deg"
        )
    if sec.has("rpy_deg"):
        rpy = _vec3(sec.get("rpy_deg"), where=f"{sec.where}.rpy_deg")
        if not sec.has("sigma_deg"):
            raise RigError(f"{sec.where}.sigma_deg: missing; the 1-sigma [deg] of roll, pitch and yaw is needed")
        sig = _vec3(sec.get("sigma_deg"), where=f"{sec.where}.sigma_deg")
        if min(sig) <= 0:
            raise RigError(f"{sec.where}.sigma_deg: sigmas must be positive, found {list(sig)}")
        if abs(rpy[0]) > 180 or abs(rpy[1]) > 90:
            raise RigError(
                f"{sec.where}.rpy_deg: roll must be within +-180 and pitch within +-90 deg, found {list(rpy)}"
            )
        out = InitialAttitude(
            rpy=(rpy[0] * DEG, rpy[1] * DEG, rpy[2] * DEG), sigma_rpy=(sig[0] * DEG, sig[1] * DEG, sig[2] * DEG)
        )
    else:
        hdg = _num(sec.get("heading_deg"), where=f"{sec.where}.heading_deg")
        if not sec.has("heading_sigma_deg"):
            raise RigError(f"{sec.where}.heading_sigma_deg: missing; the heading's 1-sigma [deg] is needed")
        sig_h = _num(sec.get("heading_sigma_deg"), where=f"{sec.where}.heading_sigma_deg", positive=True)
        yaw = math.remainder((90.0 - hdg) * DEG, 2 * math.pi)  # compass heading -> ENU yaw
        nan = float("nan")
        out = InitialAttitude(rpy=(nan, nan, yaw), sigma_rpy=(nan, nan, sig_h * DEG))
    sec.done()
    return out


def _points_of_interest(raw: Any, where: str) -> dict[str, PointOfInterest]:
    """``points_of_interest: {name: {lever_arm_m: [x, y, z], mounting_rpy_deg: [r, p, y]}}``."""
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise RigError(f"{where}: expected a mapping of names to points, found {type(raw).__name__}")
    out = {}
    for name, sec_raw in raw.items():
        if not isinstance(name, str) or not name or not name.isprintable():
            raise RigError(f"{where}: point names must be non-empty printable strings, found {_show(name)}")
        sec = _Section(sec_raw, f"{where}.{name}")
        lever = _vec3(sec.get("lever_arm_m", [0, 0, 0]), where=f"{sec.where}.lever_arm_m")
        rpy = _vec3(sec.get("mounting_rpy_deg", [0, 0, 0]), where=f"{sec.where}.mounting_rpy_deg")
        sec.done()
        out[str(name)] = PointOfInterest(lever_arm=lever, mount_rpy=(rpy[0] * DEG, rpy[1] * DEG, rpy[2] * DEG))
    return out


MAX_RIG_BYTES = 1 << 20
"""Largest rig file read [bytes] (a rig is a few kB)."""


def load_rig(path: str | Path) -> Rig:
    """Read and validate a rig file (YAML, or TOML by the ``.toml`` suffix).

    YAML is read strictly (:func:`fgnav._yaml.load_yaml`): UTF-8, at most 1 MB, no repeated
    keys, no alias bombs or recursive aliases.

    Raises:
        RigError: one line naming the file and the offending key.
    """
    from fgnav._yaml import YamlProblem, load_yaml

    path = Path(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_RIG_BYTES + 1)
    except OSError as err:
        raise RigError(f"{path}: cannot read rig file ({err.strerror or err})") from err
    if path.suffix.lower() == ".toml":
        import tomllib

        if len(raw) > MAX_RIG_BYTES:
            raise RigError(f"{path}: not a rig file (more than {MAX_RIG_BYTES} bytes)")
        try:
            data = tomllib.loads(raw.decode("utf-8-sig"))
        except UnicodeDecodeError as err:
            raise RigError(f"{path}: not valid TOML: not UTF-8 text (byte {err.start})") from err
        except (tomllib.TOMLDecodeError, RecursionError, ValueError) as err:
            raise RigError(
                f"{path}: not valid TOML: {str(err).splitlines()[0] if str(err) else 'nested too deeply'}"
            ) from err
    else:
        try:
            data = load_yaml(raw, max_bytes=MAX_RIG_BYTES)
        except YamlProblem as err:
            raise RigError(f"{path}: {err}") from err
    return rig_from_dict(data, source=str(path))
