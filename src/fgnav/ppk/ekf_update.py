# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Gated EKF measurement updates of the 15-state error filter (:mod:`fgnav.ppk.ekf`).

Each update tests the normalized innovation squared against a chi-square quantile of its
dimension; rejections are counted per stream. A stream that has rejected everything for
``reopen_gate_s`` gets its next measurement accepted (recovery after a wrong state). The
update is in Joseph form, the error estimate is injected into the nominal state and the
attitude block of ``P`` is reset for the right perturbation.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2

from fgnav._typing import FloatArray
from fgnav.errors import SolverError
from fgnav.frames import skew
from fgnav.models.station import StationAerModel
from fgnav.ppk.measurements import GnssData
from fgnav.ppk.strapdown import N_STATES, TH_, InsState, error_state_jacobian

logger = logging.getLogger(__name__)


def gnss_epoch_sigma(gnss: GnssData) -> FloatArray:
    """(N, 3) 1-sigma of one GNSS position error, white plus correlated, for gating [m].

    The update weight is ``gnss.sigma_p``, inflated by
    :func:`fgnav.ppk.measurements.correlated_inflation`
    so that estimates averaging many epochs of a Gauss-Markov error stay honest. One epoch's
    innovation, however, spreads with the marginal ``sqrt(white^2 + correlated^2)``: the gate
    uses that.
    """
    if not gnss.correlated or gnss.sigma_white is None or gnss.sigma_correlated is None:
        return gnss.sigma_p
    return np.sqrt(gnss.sigma_white**2 + gnss.sigma_correlated[None] ** 2)


@dataclass
class StreamGate:
    """Gating bookkeeping of one measurement stream.

    Attributes:
        name: stream name (``gnss_pos``, ``<station>_range`` ...).
        used: updates applied.
        rejected: updates rejected by the gate.
        forced: updates accepted by the reopening rule.
        run_start_s: epoch of the first rejection since the last accepted update, or None.
        times: epochs of the rejections [s].
    """

    name: str
    used: int = 0
    rejected: int = 0
    forced: int = 0
    run_start_s: float | None = None
    times: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class Block:
    """Rows of a joint update that are gated together.

    Attributes:
        rows: the rows of the innovation.
        gate: the stream's bookkeeping.
        R_gate: covariance of one measurement's error for the gate (None: the update's ``R``).
        gated: whether the gate applies (ZUPTs come from a detector and are not gated).
    """

    rows: slice
    gate: StreamGate
    R_gate: FloatArray | None = None
    gated: bool = True


DIVERGED_VARIANCE = 1e12
"""A position [m^2], velocity [(m/s)^2] or attitude [rad^2] variance beyond which the filter has
diverged: its innovation covariances are then singular in double precision (a forced update
after another widened ``P`` by the NIS each time: 1e18-1e20 on a simulated flight whose heading
stayed a consider state while it flew)."""

NLL_CAP = 100.0
"""Largest NIS one gated block adds to :attr:`GatedFilter.nll`: a gross outlier weighs on every
heading hypothesis alike instead of deciding between them."""


class GatedFilter:
    """The filter's mutable core: nominal state, error covariance and gated updates.

    Optional *consider* parameters (Schmidt-Kalman): constant errors the filter does not estimate
    but whose covariance it carries (``Pcc``) with their cross-covariance to the state (``Pxc``),
    so that a systematic error such as a station's calibration leftover is not averaged as white
    noise: every update that depends on it (``Hc``) is weighted with it, and the state covariance
    keeps its effect. Their gain is zero (they are never corrected).
    """

    def __init__(
        self,
        x: InsState,
        P: FloatArray,
        *,
        gate_probability: float | None,
        reopen_gate_s: float,
        consider_cov: FloatArray | None = None,
        score: bool = False,
    ) -> None:
        """Start from state ``x`` with error covariance ``P`` (15, 15).

        Args:
            x: nominal state.
            P: error-state covariance.
            gate_probability: chi-square gate probability (None: no gating).
            reopen_gate_s: accept a stream's measurement after it rejected all for this long [s].
            consider_cov: (c, c) covariance of the consider parameters, or None.
            score: accumulate :attr:`nll` (a log-determinant per gated block; off, it stays 0).
        """
        self.x = x
        self.P = P
        self.reopen_gate_s = reopen_gate_s
        self._eye = np.eye(N_STATES)
        self._thr = {m: (float(chi2.ppf(gate_probability, m)) if gate_probability else math.inf) for m in (1, 2, 3)}
        nc = 0 if consider_cov is None else len(consider_cov)
        self.Pcc = np.zeros((0, 0)) if consider_cov is None else np.asarray(consider_cov, float)
        self.Pxc = np.zeros((N_STATES, nc))
        self.consider_yaw = False
        """While True, updates leave the heading alone (Schmidt "consider" state): an unobservable
        heading keeps its variance instead of being shrunk by updates that cannot tell it."""
        self.score = score
        self.nll = 0.0
        """Negative log-likelihood (times 2, without the constant) of the gated innovations so far:
        the sum of ``min(NIS, NLL_CAP) + log det S`` over every gated block, accepted or not (the
        score of the EKF's heading hypotheses, :mod:`fgnav.ppk.ekf`)."""

    def propagate(self, Phi: FloatArray, Qd: FloatArray) -> None:
        """Covariance propagation ``P <- Phi P Phi^T + Qd``; ``Pxc <- Phi Pxc`` (the considered errors are constant)."""
        self.P = Phi @ self.P @ Phi.T + Qd
        if self.Pxc.shape[1]:
            self.Pxc = Phi @ self.Pxc

    def update(
        self,
        t_s: float,
        r: FloatArray,
        H: FloatArray,
        R_meas: FloatArray,
        blocks: Sequence[Block],
        Hc: FloatArray | None = None,
    ) -> int:
        """Joint EKF update with innovation ``r = z - h(x)``, each block gated on its own.

        The blocks (e.g. range and the two angles of a station, or GNSS position and velocity)
        share one linearization; each is tested with its marginal normalized innovation squared
        and the accepted rows are applied together (Joseph form, then error injection).

        Args:
            t_s: epoch [s].
            r: (m,) innovation.
            H: (m, 15) Jacobian of ``h`` w.r.t. the error state.
            R_meas: (m, m) block-diagonal measurement covariance used for the update weight.
            blocks: the row blocks with their stream bookkeeping.
            Hc: (m, c) Jacobian of ``h`` w.r.t. the consider parameters, or None.

        Returns:
            The number of blocks applied.
        """
        consider = Hc is not None and self.Pxc.shape[1] > 0
        d = np.diag(self.P)
        if not np.isfinite(self.P).all() or d[:9].max() > DIVERGED_VARIANCE:
            names = ", ".join(sorted({b.gate.name for b in blocks}))
            raise SolverError(
                f"ekf: the filter diverged by t={t_s:.2f} s (a position, velocity or attitude variance of "
                f"{d[:9].max():.3g}, or not finite) and its aiding ({names}) cannot bring it back: solve with a "
                "factor-graph method (--method batch or combined), or give the rig an initial heading"
            )

        def projected() -> tuple[FloatArray, FloatArray]:
            PHt = self.P @ H.T
            if consider:
                assert Hc is not None
                PHt = PHt + self.Pxc @ Hc.T  # cov(x, h): through the state and the considered errors
                return PHt, H @ PHt + Hc @ (self.Pxc.T @ H.T + self.Pcc @ Hc.T)
            return PHt, H @ PHt

        PHt, HPH = projected()
        rows: list[int] = []
        n_ok = 0
        inflate = 1.0
        for b in blocks:
            idx = list(range(b.rows.start or 0, b.rows.stop))
            if b.gated:
                S_b = HPH[b.rows, b.rows] + (R_meas[b.rows, b.rows] if b.R_gate is None else b.R_gate)
                r_b = r[b.rows]
                nis = float(r_b @ np.linalg.solve(S_b, r_b))
                if self.score:
                    self.nll += min(nis, NLL_CAP) + float(np.linalg.slogdet(S_b)[1])
                if nis > self._thr[len(idx)]:
                    if not self._reopen(b.gate, t_s, nis):
                        continue
                    inflate = max(inflate, nis / len(idx))
            b.gate.used += 1
            b.gate.run_start_s = None
            rows += idx
            n_ok += 1
        if not rows:
            return 0
        if inflate > 1.0:
            # a stream forced back in after rejecting everything: the state has lost it, and its
            # covariance says otherwise; widen it so that the forced innovation is plausible
            # (NIS = dim) and the measurement pulls the state back instead of nudging it
            # (the cross-covariance with the consider parameters stays valid as it is)
            self.P = self.P * inflate
            PHt, HPH = projected()
        if len(rows) < len(r):
            r, H, PHt = r[rows], H[rows], PHt[:, rows]
            HPH, R_meas = HPH[np.ix_(rows, rows)], R_meas[np.ix_(rows, rows)]
            if consider:
                assert Hc is not None
                Hc = Hc[rows]
        K = PHt @ np.linalg.inv(HPH + R_meas)
        if self.consider_yaw:
            # no gain along the ENU vertical of the body-frame attitude error (the heading); the
            # Joseph form below keeps P consistent for any gain
            u = self.x.enu_R_body.T @ np.array([0.0, 0.0, 1.0])
            K[TH_] = K[TH_] - np.outer(u, u @ K[TH_])
        dx = K @ r
        IKH = self._eye - K @ H
        P = IKH @ self.P @ IKH.T + K @ R_meas @ K.T
        if consider:  # Joseph form of the Schmidt update, gain [K; 0]
            assert Hc is not None
            B = -K @ Hc
            AxB = IKH @ self.Pxc @ B.T
            P = P + AxB + AxB.T + B @ self.Pcc @ B.T
            self.Pxc = IKH @ self.Pxc + B @ self.Pcc
        # reset of the right attitude perturbation after injection (first order):
        # P <- G P G^T with G = I - 1/2 [dx_theta]x on the attitude block
        G3 = np.eye(3) - 0.5 * skew(dx[TH_])
        P[TH_, :] = G3 @ P[TH_, :]
        P[:, TH_] = P[:, TH_] @ G3.T
        if consider:
            self.Pxc[TH_, :] = G3 @ self.Pxc[TH_, :]
        self.P = 0.5 * (P + P.T)
        self.x = self.x.corrected(dx)
        return n_ok

    def _reopen(self, gate: StreamGate, t_s: float, nis: float) -> bool:
        """Count a rejection, or accept anyway if the stream has rejected all for too long."""
        if gate.run_start_s is None:
            gate.run_start_s = t_s
        if t_s - gate.run_start_s <= self.reopen_gate_s:
            gate.rejected += 1
            gate.times.append(t_s)
            return False
        gate.forced += 1
        logger.warning(
            "ekf: %s rejected every measurement since t=%.2f s; accepting one at t=%.2f s (NIS %.1f)",
            gate.name,
            gate.run_start_s,
            t_s,
            nis,
        )
        return True


def station_update(
    flt: GatedFilter,
    t: float,
    station_id: str,
    model: StationAerModel,
    z: FloatArray,
    sigma: FloatArray,
    gates: dict[str, StreamGate],
    Hc: FloatArray | None = None,
) -> int:
    """Range and azimuth/elevation update of one station epoch, range and angles gated apart.

    ``Hc`` (3, c): the epoch's Jacobian on the filter's consider parameters (the station's
    calibration leftovers, :func:`fgnav.models.station.channel_jacobian`), or None.
    """
    lin = model.linearize(flt.x.nav)
    H = error_state_jacobian(lin.H[0])
    r = -model.residual(lin.z, z[None])[0]
    blocks = (Block(slice(0, 1), gates[f"{station_id}_range"]), Block(slice(1, 3), gates[f"{station_id}_angles"]))
    return flt.update(t, r, H, np.diag(sigma**2), blocks, Hc=Hc)
