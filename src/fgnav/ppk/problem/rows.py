# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The whole flight's aiding rows, built once, restricted to any node range.

:class:`AidingRows` holds one block per sensor (:mod:`fgnav.ppk.factors.blocks`) over every
epoch of the flight, with each row's node index; :meth:`AidingRows.select` returns the blocks of a
node range (a sliding window, or the whole flight for the batch smoother) carrying the current
second-stage state (:class:`~fgnav.ppk.problem.robust.RobustState`). Building the rows is the
only place where measurements meet nodes: the GNSS lever arm with the gyro body rate, the
station rows' association terms (:meth:`fgnav.models.station.StationAerModel.associated`), the
Gauss-Markov error states.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fgnav._typing import FloatArray
from fgnav.models.station import StationAerModel
from fgnav.ppk.factors.blocks import (
    GaussMarkovRows,
    GnssPositionBlock,
    GnssVelocityBlock,
    ModelBlock,
    NonHolonomicBlock,
    StationBlock,
    TimeOffsetColumns,
)
from fgnav.ppk.imu import ImuSamples, NavEnvironment, window_mean
from fgnav.ppk.keys import c_keys, g_keys, t_keys, v_keys, x_keys
from fgnav.ppk.measurements import Measurements
from fgnav.ppk.problem.robust import RobustState
from fgnav.rig import Rig


@dataclass
class AidingRows:
    """Aiding blocks of the whole flight and the node of each row.

    Attributes:
        gnss_pos: GNSS position rows, or None.
        gnss_vel: GNSS velocity rows, or None.
        stations: station rows (every station), or None.
        gauss_markov: the GNSS error process on ``G`` keys, or None (inflation rule instead).
        node_gnss: (M,) node of each GNSS position row.
        node_vel: (V,) node of each GNSS velocity row.
        node_st: (S,) node of each station row.
        nhc: the non-holonomic rows of a wheeled vehicle (one per node), or None.
        node_nhc: (N,) node of each non-holonomic row.
    """

    gnss_pos: GnssPositionBlock | None
    gnss_vel: GnssVelocityBlock | None
    stations: StationBlock | None
    gauss_markov: GaussMarkovRows | None
    node_gnss: np.ndarray
    node_vel: np.ndarray
    node_st: np.ndarray
    nhc: NonHolonomicBlock | None = None
    node_nhc: np.ndarray = field(default_factory=lambda: np.zeros(0, int))

    def rows_on(self, nodes: np.ndarray, lo: int, hi: int) -> np.ndarray:
        """Indices (ascending) of the rows of ``nodes`` (one of the node arrays) on nodes ``lo..hi``.

        A binary search in a sorted copy of ``nodes`` made once (the node arrays are not modified
        after :func:`build_rows`): a window's rows cost their own number, not the flight's.
        """
        index = self.__dict__.setdefault("_node_index", {})
        entry = index.get(id(nodes))
        if entry is None or entry[0] is not nodes:
            order = np.argsort(nodes, kind="stable")
            entry = index[id(nodes)] = (nodes, order, nodes[order])
        _, order, sorted_nodes = entry
        a, b = np.searchsorted(sorted_nodes, lo, "left"), np.searchsorted(sorted_nodes, hi, "right")
        return np.sort(order[a:b])

    def new_state(self) -> RobustState:
        """A second-stage state with every row at nominal weight and in the graph."""
        return RobustState.nominal(len(self.node_gnss), len(self.node_vel), len(self.node_st))

    def select(self, lo: int, hi: int, state: RobustState) -> list[Any]:
        """The blocks with rows on nodes ``lo..hi`` (inclusive), carrying ``state``'s flags."""
        out: list[Any] = []
        parts: tuple[tuple[Any, np.ndarray, Callable[[np.ndarray], dict[str, np.ndarray]]], ...] = (
            (self.gnss_pos, self.node_gnss, lambda m: {"scale": state.gnss_scale[m]}),
            (self.gnss_vel, self.node_vel, lambda m: {"scale": state.vel_scale[m]}),
            (
                self.stations,
                self.node_st,
                lambda m: {"active": np.column_stack([state.range_on[m], state.angle_on[m]])},
            ),
            (self.nhc, self.node_nhc, lambda m: {}),
        )
        for block, nodes, extra in parts:
            if block is None:
                continue
            m = self.rows_on(nodes, lo, hi)
            if len(m):
                out.append(block.take(m, **extra(m)))
        return out

    def blocks_for(self, state: RobustState) -> list[Any]:
        """Every block of the flight with ``state``'s flags, and the Gauss-Markov process (batch smoother)."""
        hi = int(max([n.max(initial=-1) for n in (self.node_gnss, self.node_vel, self.node_st, self.node_nhc)]))
        out = self.select(0, max(hi, 0), state)
        if self.gauss_markov is not None:
            out.append(self.gauss_markov)
        return out

    def measurement_blocks(self) -> list[ModelBlock]:
        """The model blocks present (without the Gauss-Markov process)."""
        return [b for b in (self.gnss_pos, self.gnss_vel, self.stations) if b is not None]


def time_reference(t_nodes: FloatArray) -> float:
    """The epoch of the time-offset states' drift: mid-flight, where offset and drift are uncorrelated [s]."""
    return 0.5 * float(t_nodes[0] + t_nodes[-1])


def build_rows(
    meas: Measurements,
    rig: Rig,
    t_nodes: FloatArray,
    node_of: dict[str, np.ndarray],
    imu: ImuSamples,
    R_nodes: FloatArray,
    env: NavEnvironment,
    *,
    l_key: int | None = None,
    gnss_error_states: bool = True,
    calibration_states: bool = False,
    time_offsets: bool = False,
    time_drift: bool = False,
    nonholonomic: bool = False,
) -> AidingRows:
    """Build the aiding rows of the flight.

    Args:
        meas: the flight's measurements.
        rig: the rig (lever arm, robust losses).
        t_nodes: (K,) node times [s].
        node_of: node of each epoch by stream (:func:`~fgnav.ppk.problem.keyframes.assign_nodes`; -1: none).
        imu: the calibrated IMU (body rates and specific force for the association terms).
        R_nodes: (K, 3, 3) initial attitudes (the Earth rate in body axes for the lever velocity).
        env: gravity and Earth rate.
        l_key: key of an estimated lever arm, or None.
        gnss_error_states: Gauss-Markov states for a correlated GNSS error (else the inflation rule).
        calibration_states: station rows carry the calibration-leftover state ``C(i)`` of their station.
        time_offsets: every aiding sensor's rows carry its time-offset state ``T(j)``.
        time_drift: the time-offset states hold a drift too (rate from the mid-flight epoch).
        nonholonomic: add the rig's non-holonomic rows (a wheeled vehicle), one per node.
    """
    t_mid = time_reference(t_nodes)
    t_dim = 2 if time_drift else 1

    def timing(j: int, t_rows: FloatArray) -> TimeOffsetColumns | None:
        if not time_offsets:
            return None
        return TimeOffsetColumns(t_keys(np.full(len(t_rows), j)), np.asarray(t_rows, float) - t_mid, t_dim)

    g = meas.gnss
    lever = np.array(rig.gnss.lever_arm, float)
    pos = vel = gm = None
    node_gnss = node_vel = np.zeros(0, int)
    if g is not None:
        nodes = node_of["gnss"]
        src = np.flatnonzero(nodes >= 0)
        node_gnss = nodes[src]
        gk = None
        if gnss_error_states and g.correlated and g.sigma_correlated is not None and g.sigma_white is not None:
            gk = g_keys(src)
            gm = GaussMarkovRows(g_keys=gk, t_s=g.t_s[src], sigma=g.sigma_correlated, tau_s=g.correlation_time_s)
            sig = g.sigma_white[src]
        else:
            sig = g.sigma_p[src]
        k_imu = imu.interval_index(g.t_s[src])
        w_nb = imu.gyro_body[k_imu] - np.einsum("nji,j->ni", R_nodes[node_gnss], env.omega_ie_enu)
        f_shift = imu.accel_body[k_imu]
        if time_offsets:  # shifted predictions: window means, not one noisy sample
            f_shift, w_mean = window_mean(imu, g.t_s[src])
            w_nb = w_mean - np.einsum("nji,j->ni", R_nodes[node_gnss], env.omega_ie_enu)
        pos = GnssPositionBlock(
            x_keys=x_keys(node_gnss),
            v_keys=v_keys(node_gnss) if time_offsets else None,
            z=g.enu_p[src],
            sigma=sig,
            source=src,
            lever=lever,
            loss=rig.gnss.robust,
            g_keys=gk,
            l_key=l_key,
            time=timing(0, g.t_s[src]),
            omega_body=w_nb,
            accel_body=f_shift,
            gravity=env.gravity,
        )
        if g.enu_v is not None and g.sigma_v is not None:
            node_vel = node_gnss
            vel = GnssVelocityBlock(
                x_keys=x_keys(node_vel),
                v_keys=v_keys(node_vel),
                z=g.enu_v[src],
                sigma=g.sigma_v[src],
                source=src,
                lever=lever,
                omega_body=w_nb,
                loss=rig.gnss.robust,
                l_key=l_key,
                time=timing(0, g.t_s[src]),
                accel_body=f_shift,
                gravity=env.gravity,
            )
    stations = None
    node_st = np.zeros(0, int)
    if meas.tracks:
        parts: list[dict[str, Any]] = []
        for i_st, tr in enumerate(meas.tracks):
            nodes = node_of[tr.station_id]
            ok = nodes >= 0
            k_imu = imu.interval_index(tr.t_s[ok])
            f_st, w_st = imu.accel_body[k_imu], imu.gyro_body[k_imu]
            if time_offsets:
                f_st, w_st = window_mean(imu, tr.t_s[ok])
            m = int(ok.sum())
            st = tr.station
            chans = (st.range, st.azimuth, st.elevation)
            raw = np.column_stack([(tr.z[ok, k] - c.bias) / c.scale for k, c in enumerate(chans)])
            # the state is normalized, c = sigma u with u ~ N(0, I): columns scaled by the sigmas
            # (a range scale's raw column of ~1e3 m against bias columns of 1 made the elimination
            # indeterminate next to closely spaced keyframes); components with sigma 0 drop out
            mask = [c.bias_sigma for c in chans] + [c.scale_sigma for c in chans]
            parts.append(
                {
                    "node": nodes[ok],
                    "delta": tr.t_s[ok] - t_nodes[nodes[ok]],
                    "w": w_st,
                    "f": f_st,
                    "l": np.tile(tr.model.body_p_target, (m, 1)),
                    "ps": np.tile(tr.model.enu_p_station, (m, 1)),
                    "Rs": np.tile(tr.model.enu_R_station, (m, 1, 1)),
                    "z": tr.z[ok],
                    "sigma": tr.sigma[ok],
                    "sid": np.full(m, tr.station_id),
                    "src": np.flatnonzero(ok),
                    "raw": raw,
                    "cmask": np.tile(np.array(mask, float), (m, 1)),
                    "ckey": c_keys(np.full(m, i_st)),
                    "tkey": t_keys(np.full(m, 1 + i_st)),
                    "t": tr.t_s[ok],
                }
            )

        def cat(k: str) -> np.ndarray:
            return np.concatenate([p[k] for p in parts])

        node_st = cat("node")
        model = StationAerModel.associated(
            cat("ps"), cat("Rs"), cat("l"), cat("delta"), cat("w"), cat("f"), env.gravity
        )
        stations = StationBlock(
            x_keys=x_keys(node_st),
            v_keys=v_keys(node_st),
            z=cat("z"),
            sigma=cat("sigma"),
            source=cat("src"),
            model=model,
            station=cat("sid"),
            loss={tr.station_id: tr.station.robust for tr in meas.tracks},
            c_keys=cat("ckey") if calibration_states else None,
            raw=cat("raw"),
            c_mask=cat("cmask"),
            time=TimeOffsetColumns(cat("tkey"), cat("t") - t_mid, t_dim) if time_offsets else None,
        )
        if calibration_states and not stations.c_mask.any():
            stations.c_keys = None
    nhc = None
    node_nhc = np.zeros(0, int)
    if nonholonomic:
        nh = rig.nonholonomic
        node_nhc = np.arange(len(t_nodes))
        k_imu = imu.interval_index(t_nodes)
        w_nodes = imu.gyro_body[k_imu] - np.einsum("nji,j->ni", R_nodes, env.omega_ie_enu)
        nhc = NonHolonomicBlock(
            x_keys=x_keys(node_nhc),
            v_keys=v_keys(node_nhc),
            z=np.zeros((len(node_nhc), 2)),
            sigma=np.tile(np.array(nh.sigma, float), (len(node_nhc), 1)),
            source=node_nhc,
            lever=np.array(nh.lever_arm, float),
            omega_body=w_nodes,
            loss=nh.robust,
        )
    return AidingRows(
        nhc=nhc,
        node_nhc=node_nhc,
        gnss_pos=pos,
        gnss_vel=vel,
        stations=stations,
        gauss_markov=gm,
        node_gnss=node_gnss,
        node_vel=node_vel,
        node_st=node_st,
    )
