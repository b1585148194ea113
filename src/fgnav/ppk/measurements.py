# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Aiding measurements of a flight, in the ENU frame with the rig applied.

Both the EKF and the factor graphs take their measurements from :func:`collect`, so they see
the same data, the same sigmas and the same calibrations.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fgnav._typing import Array3, FloatArray
from fgnav.core.streams import FlightStreams
from fgnav.errors import SolverError
from fgnav.frames import geodetic2enu
from fgnav.io.flight import Flight
from fgnav.models.station import StationAerModel
from fgnav.ppk.align.model import AttitudeSeries, HeadingSeries, MagSeries
from fgnav.rig import GnssConfig, Rig, Station, StationKind

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class GnssData:
    """GNSS fixes in ENU.

    Attributes:
        t_s: (N,) epochs (rig time offset applied) [s].
        enu_p: (N, 3) antenna position [m].
        sigma_p: (N, 3) 1-sigma for a solver that treats the error as white (white + the
            correlated-error rule of :func:`correlated_inflation`) [m].
        enu_v: (N, 3) antenna velocity [m/s] or None.
        sigma_v: (N, 3) [m/s] or None.
        sigma_white: (N, 3) white part of the position error [m].
        sigma_correlated: (3,) 1-sigma of the Gauss-Markov part [m] (zeros: none).
        correlation_time_s: its correlation time [s].
    """

    t_s: FloatArray
    enu_p: Array3
    sigma_p: Array3
    enu_v: Array3 | None
    sigma_v: Array3 | None
    sigma_white: Array3 | None = None
    sigma_correlated: FloatArray | None = None
    correlation_time_s: float = 0.0

    @property
    def correlated(self) -> bool:
        """Whether the error model has a Gauss-Markov component."""
        return (
            self.correlation_time_s > 0
            and self.sigma_correlated is not None
            and bool(np.any(self.sigma_correlated > 0))
        )


@dataclass(frozen=True)
class TrackData:
    """Range/azimuth/elevation of one station, calibrated.

    Attributes:
        station: the rig's station.
        model: its measurement model (ENU pose at the flight's origin, lever arm of the target).
        t_s: (N,) epochs (station time offset applied) [s].
        z: (N, 3) corrected range [m], azimuth [rad], elevation [rad].
        sigma: (N, 3) range-dependent 1-sigma (eq. 6).
    """

    station: Station
    model: StationAerModel
    t_s: FloatArray
    z: Array3
    sigma: Array3

    @property
    def station_id(self) -> str:
        """The station's id."""
        return self.station.id

    @property
    def kind(self) -> StationKind:
        """Laser or radar."""
        return self.station.kind


@dataclass(frozen=True)
class Measurements:
    """Everything that aids the IMU.

    Attributes:
        origin: the ENU origin used (lat [deg], lon [deg], h [m]).
        gnss: GNSS data or None.
        tracks: one entry per station with data.
        notes: what was decided while collecting (for the trajectory's provenance).
        attitude: the log's own attitude (body frame, IMU clock offset applied), for the alignment.
        mag: magnetometer in the body frame, for the alignment.
        heading: dual-antenna GNSS heading, for the alignment.
        epoch_year: decimal year of the flight (geomagnetic model), None if the log does not tell.
    """

    origin: tuple[float, float, float]
    gnss: GnssData | None
    tracks: tuple[TrackData, ...]
    notes: tuple[str, ...] = field(default=())
    attitude: AttitudeSeries | None = None
    mag: MagSeries | None = None
    heading: HeadingSeries | None = None
    epoch_year: float | None = None

    def aiding_times(self) -> FloatArray:
        """Sorted unique epochs of every aiding measurement [s]."""
        ts = [self.gnss.t_s] if self.gnss is not None else []
        ts += [tr.t_s for tr in self.tracks]
        return np.unique(np.concatenate(ts)) if ts else np.zeros(0)


def correlated_inflation(sigma_white: FloatArray, sigma_corr: FloatArray, tau_s: float, dt_s: float) -> FloatArray:
    """1-sigma to use for a Gauss-Markov-correlated error when it is treated as white.

    A first-order Gauss-Markov error of 1-sigma ``sigma_corr`` and correlation time ``tau_s``,
    sampled every ``dt_s``, has the same long-run averaging power as white noise of variance
    ``sigma_corr^2 (1 + phi) / (1 - phi)`` with ``phi = exp(-dt/tau)`` (the sum of its
    autocorrelation). The rule returns ``sqrt(sigma_white^2 + that)``, so that sigmas derived from
    many epochs stay honest.
    """
    sigma_white = np.asarray(sigma_white, float)
    if tau_s <= 0 or not np.any(np.asarray(sigma_corr) > 0):
        return sigma_white
    phi = math.exp(-dt_s / tau_s)
    return np.sqrt(sigma_white**2 + np.asarray(sigma_corr, float) ** 2 * (1 + phi) / (1 - phi))


def as_streams(flight: Flight | FlightStreams) -> FlightStreams:
    """The typed streams of a flight (converted once at the io edge)."""
    return flight if isinstance(flight, FlightStreams) else flight.typed()


def clock_offset(sensor: GnssConfig | Station, t_s: Any, first_imu_s: float) -> Any:
    """The rig's clock correction of an aiding sensor at its stamps ``t_s`` (solver time) [s].

    ``time_offset_s + 1e-6 time_drift_ppm (t - epoch)``, the epoch being the sensor's
    ``time_drift_epoch_s`` or, without one, the flight's first IMU sample ``first_imu_s``
    (``docs/rig.md``).
    """
    epoch = first_imu_s if sensor.time_drift_epoch_s is None else sensor.time_drift_epoch_s
    return sensor.time_offset_s + 1e-6 * sensor.time_drift_ppm * (np.asarray(t_s, float) - epoch)


def first_imu_time(fs: FlightStreams) -> float:
    """Solver time of the flight's first IMU sample [s] (the default epoch of a rig clock drift)."""
    return float(fs.t_s(fs.imu.stamp_ns[:1])[0])


def sensor_times(fs: FlightStreams, stamp_ns: Any, sensor: GnssConfig | Station) -> FloatArray:
    """Solver times [s] of an aiding sensor's stamps with its clock corrected (:func:`clock_offset`)."""
    t = fs.t_s(stamp_ns)
    out: FloatArray = t + clock_offset(sensor, t, first_imu_time(fs))
    return out


def collect(flight: Flight | FlightStreams, rig: Rig) -> Measurements:
    """Convert the flight's aiding streams into ENU measurements with calibrated channels.

    Raises:
        SolverError: if no ENU origin can be set (no rig origin and no GNSS).
    """
    fs = as_streams(flight)
    notes: list[str] = []
    g = fs.gnss
    if rig.origin is not None:
        origin = rig.origin
    elif g is not None and len(g):
        origin = (float(g.lat_deg[0]), float(g.lon_deg[0]), float(g.h_m[0]))
        notes.append("origin: first GNSS fix")
    else:
        raise SolverError("no ENU origin: the rig has no origin and the flight has no GNSS")
    gnss = None
    if g is not None and len(g):
        cfg = rig.gnss
        t = sensor_times(fs, g.stamp_ns, cfg)
        enu = geodetic2enu(g.lat_deg, g.lon_deg, g.h_m, origin)
        sig_w = np.tile(np.array(cfg.sigma_pos), (len(g), 1))
        if g.sigma_enu_p is not None:
            s = g.sigma_enu_p
            sig_w = np.where(np.isfinite(s) & (s > 0), s, sig_w)
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
        sig_p = correlated_inflation(sig_w, np.array(cfg.sigma_pos_correlated), cfg.correlation_time_s, dt)
        if cfg.correlation_time_s > 0 and any(cfg.sigma_pos_correlated):
            notes.append(f"gnss: correlated error ({list(cfg.sigma_pos_correlated)} m, tau {cfg.correlation_time_s} s)")
        vel = sv = None
        if cfg.use_velocity and g.enu_v_ant is not None:
            if np.isfinite(g.enu_v_ant).all():
                vel = g.enu_v_ant
                sv = np.tile(np.array(cfg.sigma_vel), (len(g), 1))
                if g.sigma_enu_v is not None:
                    s = g.sigma_enu_v
                    sv = np.where(np.isfinite(s) & (s > 0), s, sv)
            else:
                notes.append("gnss: velocity columns contain NaN; velocities not used")
        gnss = GnssData(
            t_s=t,
            enu_p=enu,
            sigma_p=sig_p,
            enu_v=vel,
            sigma_v=sv,
            sigma_white=sig_w,
            sigma_correlated=np.array(cfg.sigma_pos_correlated, float),
            correlation_time_s=cfg.correlation_time_s,
        )
    tracks: list[TrackData] = []
    for kind in (StationKind.LASER, StationKind.RADAR):
        ts = fs.tracks.get(kind.value)
        if ts is None or not len(ts.stamp_ns):
            continue
        stations = rig.stations_of(kind)
        n = len(ts.stamp_ns)
        if not stations:
            notes.append(f"{kind.value}: {n} measurements but no {kind.value} station in the rig; ignored")
            logger.warning("%s: %d measurements but no %s station in the rig; ignored", kind.value, n, kind.value)
            continue
        if ts.station is not None:
            ids = ts.station
        elif len(stations) == 1:
            ids = np.full(n, stations[0].id)
        else:
            raise SolverError(
                f"{kind.value}: the rig has {len(stations)} {kind.value} stations but the "
                f"flight's {kind.value} data has no 'station' column"
            )
        raw = ts.raw_aer
        for sid in np.unique(ids):
            st = rig.station(str(sid))
            if st.kind is not kind:
                raise SolverError(f"{kind.value} data names station {sid!r}, which the rig lists as {st.kind.value}")
            sel = ids == sid
            r = raw[sel]
            z = np.column_stack([st.range.correct(r[:, 0]), st.azimuth.correct(r[:, 1]), st.elevation.correct(r[:, 2])])
            sigma = np.column_stack([st.range.sigma(z[:, 0]), st.azimuth.sigma(z[:, 0]), st.elevation.sigma(z[:, 0])])
            model = StationAerModel(
                enu_p_station=st.enu_p_station(origin), enu_R_station=st.R, body_p_target=np.array(st.body_p_target)
            )
            tracks.append(
                TrackData(station=st, model=model, t_s=sensor_times(fs, ts.stamp_ns[sel], st), z=z, sigma=sigma)
            )
    att, mag, head = alignment_streams(fs, rig)
    return Measurements(
        origin=origin,
        gnss=gnss,
        tracks=tuple(tracks),
        notes=tuple(notes),
        attitude=att,
        mag=mag,
        heading=head,
        epoch_year=flight_year(fs.meta),
    )


def alignment_streams(
    fs: FlightStreams, rig: Rig
) -> tuple[AttitudeSeries | None, MagSeries | None, HeadingSeries | None]:
    """The flight's attitude, magnetometer and heading streams in the body frame, clocks offset."""
    from scipy.spatial.transform import Rotation

    R_mount = rig.imu.R_mount
    att = mag = head = None
    a = fs.attitude
    if a is not None and len(a.stamp_ns):
        q = a.enu_q_imu_wxyz[:, [1, 2, 3, 0]]  # scipy: xyzw
        att = AttitudeSeries(
            t_s=fs.t_s(a.stamp_ns) + rig.imu.time_offset_s,
            enu_R_body=Rotation.from_quat(q).as_matrix() @ R_mount.T,
            sigma_rpy=a.sigma_rpy,
        )
    m = fs.mag
    if m is not None and len(m.stamp_ns):
        mag = MagSeries(t_s=fs.t_s(m.stamp_ns) + rig.imu.time_offset_s, field_body=m.field_imu_t @ R_mount.T)
    h = fs.heading
    if h is not None and len(h.stamp_ns):
        sy = np.where(np.isfinite(h.sigma_yaw_rad), h.sigma_yaw_rad, 0.5 * math.pi / 180)
        head = HeadingSeries(t_s=sensor_times(fs, h.stamp_ns, rig.gnss), yaw=h.yaw_rad, sigma_yaw=sy)
    return att, mag, head


GPS_EPOCH_UNIX_S = 315964800


def flight_year(meta: Any) -> float | None:
    """Decimal year of a flight from its provenance (time base and clock offsets), or None."""
    from fgnav.ppk.align.geomag import decimal_year

    tb = meta.get("time_base") if hasattr(meta, "get") else None
    if not isinstance(tb, Mapping) or "origin_ns" not in tb:
        return None
    try:
        s = float(tb["origin_ns"]) / 1e9
    except (TypeError, ValueError):
        return None
    scale = str(tb.get("scale", ""))
    if scale == "px4-boot" and "utc_minus_boot_s" in meta:
        s += float(meta["utc_minus_boot_s"])
    elif scale == "ardupilot-boot" and "gpst_minus_boot_s" in meta:
        s += float(meta["gpst_minus_boot_s"]) + GPS_EPOCH_UNIX_S
    elif scale not in ("unix", "gpst"):
        return None
    if not 6.3e8 < s < 4.1e9:  # 1990 .. 2100
        return None
    return decimal_year(s)
