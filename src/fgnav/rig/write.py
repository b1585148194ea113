# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Writing a rig file: the on-disk mapping (units in the key names) and the atomic YAML writer."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from fgnav.atomic import atomic_write_text
from fgnav.rig.schema import DEG, Channel, GnssConfig, Rig, Station


def _l(v: Any, unit: float = 1.0) -> list[float]:
    return [float(x) / unit for x in v]


def _channel_dict(c: Channel, bias_key: str, sigma_key: str, unit: float) -> dict[str, Any]:
    return {
        "scale": float(c.scale),
        bias_key: float(c.bias) / unit,
        sigma_key: _l(c.sigma_poly, unit),
        "scale_sigma": float(c.scale_sigma),
        bias_key.replace("bias_", "bias_sigma_"): float(c.bias_sigma) / unit,
    }


def _drift_dict(c: GnssConfig | Station) -> dict[str, Any]:
    """A sensor's clock drift keys, only when a drift is set (rigs without one are written as before)."""
    if c.time_drift_ppm == 0.0 and c.time_drift_epoch_s is None:
        return {}
    out: dict[str, Any] = {"time_drift_ppm": float(c.time_drift_ppm)}
    if c.time_drift_epoch_s is not None:
        out["time_drift_epoch_s"] = float(c.time_drift_epoch_s)
    return out


def rig_to_dict(rig: Rig) -> dict[str, Any]:
    """The on-disk mapping of a rig (units in the key names, angles in degrees)."""
    imu = rig.imu
    out: dict[str, Any] = {"schema_version": rig.schema_version}
    out["origin"] = (
        None if rig.origin is None else {"lat_deg": rig.origin[0], "lon_deg": rig.origin[1], "h_m": rig.origin[2]}
    )
    out["imu"] = {
        "body_R_imu": [[float(x) for x in r] for r in imu.body_R_imu],
        "earth_rotation": imu.earth_rotation,
        "time_offset_s": float(imu.time_offset_s),
        "accelerometer_noise_density": imu.accelerometer_noise_density,
        "accelerometer_random_walk": imu.accelerometer_random_walk,
        "gyroscope_noise_density": imu.gyroscope_noise_density,
        "gyroscope_random_walk": imu.gyroscope_random_walk,
        "accelerometer": {
            "misalignment": _l(imu.accel.misalignment),
            "scale": _l(imu.accel.scale),
            "bias_m_s2": _l(imu.accel.bias),
            "misalignment_sigma": _l(imu.accel.misalignment_sigma),
            "scale_sigma": _l(imu.accel.scale_sigma),
            "bias_sigma_m_s2": _l(imu.accel.bias_sigma),
            "residual_bias_sigma_m_s2": imu.accel_bias_sigma,
        },
        "gyroscope": {
            "misalignment": _l(imu.gyro.misalignment),
            "scale": _l(imu.gyro.scale),
            "bias_deg_s": _l(imu.gyro.bias, DEG),
            "misalignment_sigma": _l(imu.gyro.misalignment_sigma),
            "scale_sigma": _l(imu.gyro.scale_sigma),
            "bias_sigma_deg_s": _l(imu.gyro.bias_sigma, DEG),
            "residual_bias_sigma_deg_h": imu.gyro_bias_sigma / DEG * 3600.0,
        },
    }
    g = rig.gnss
    out["gnss"] = {
        "lever_arm_m": _l(g.lever_arm),
        "sigma_pos_m": _l(g.sigma_pos),
        "sigma_vel_m_s": _l(g.sigma_vel),
        "sigma_pos_correlated_m": _l(g.sigma_pos_correlated),
        "correlation_time_s": g.correlation_time_s,
        "use_velocity": g.use_velocity,
        "time_offset_s": float(g.time_offset_s),
        **_drift_dict(g),
        "robust": {"loss": g.robust.kind.value, "threshold": float(g.robust.threshold)},
    }
    stations = []
    for s in rig.stations:
        pos: dict[str, Any] = (
            {"enu_m": _l(s.position_enu)}
            if s.position_enu is not None
            else dict(zip(("lat_deg", "lon_deg", "h_m"), _l(s.position_geodetic or ()), strict=True))
        )
        stations.append(
            {
                "id": s.id,
                "kind": s.kind.value,
                "position": pos,
                "enu_R_station": [[float(x) for x in r] for r in s.enu_R_station],
                "target_lever_arm_m": _l(s.body_p_target),
                "time_offset_s": float(s.time_offset_s),
                **_drift_dict(s),
                "range": _channel_dict(s.range, "bias_m", "sigma_m", 1.0),
                "azimuth": _channel_dict(s.azimuth, "bias_deg", "sigma_deg", DEG),
                "elevation": _channel_dict(s.elevation, "bias_deg", "sigma_deg", DEG),
                "robust": {"loss": s.robust.kind.value, "threshold": s.robust.threshold},
            }
        )
    out["stations"] = stations
    if rig.vehicle is not None:
        out["vehicle"] = rig.vehicle.value
    nh = rig.nonholonomic
    if nh != type(nh)():
        out["nonholonomic"] = {
            **({} if nh.enabled is None else {"enabled": bool(nh.enabled)}),
            "sigma_m_s": [float(x) for x in nh.sigma],
            "lever_arm_m": _l(nh.lever_arm),
            "robust": {"loss": nh.robust.kind.value, "threshold": nh.robust.threshold},
        }
    ia = rig.initial_attitude
    if ia is not None:
        if ia.has_tilt:
            out["initial_attitude"] = {"rpy_deg": _l(ia.rpy, DEG), "sigma_deg": _l(ia.sigma_rpy, DEG)}
        else:
            out["initial_attitude"] = {
                "heading_deg": float((90.0 - ia.rpy[2] / DEG) % 360.0),
                "heading_sigma_deg": float(ia.sigma_rpy[2] / DEG),
            }
    if rig.points_of_interest:
        out["points_of_interest"] = {
            name: {"lever_arm_m": _l(p.lever_arm), "mounting_rpy_deg": _l(p.mount_rpy, DEG)}
            for name, p in rig.points_of_interest.items()
        }
    out["calibration"] = dict(rig.calibration)
    return out


def save_rig(rig: Rig, path: str | Path, *, overwrite: bool = True, backup: bool = False) -> Path:
    """Write ``rig`` as YAML atomically.

    Args:
        rig: the rig.
        path: destination.
        overwrite: if False and ``path`` exists, raise :class:`FileExistsError`.
        backup: keep an existing file as ``<name>.bak`` (or ``.bak1``, ``.bak2`` ...).

    Returns:
        The backup path if one was made, else ``path``.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(path)
    made = path
    if backup and path.exists():
        made = path.with_name(path.name + ".bak")
        i = 1
        while made.exists():
            made = path.with_name(f"{path.name}.bak{i}")
            i += 1
        made.write_bytes(path.read_bytes())
    text = "# fgnav sensor rig file (docs/rig.md)\n" + yaml.safe_dump(
        rig_to_dict(rig), sort_keys=False, default_flow_style=None
    )
    atomic_write_text(path, text)
    return made
