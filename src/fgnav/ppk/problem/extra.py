# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Flight-wide calibration states: station calibration leftovers ``C(i)`` and time offsets ``T(j)``.

A calibration leaves each station channel with a bias and a scale error of the size of its
sigma (:class:`fgnav.rig.Channel` ``bias_sigma``, ``scale_sigma``); treated as exact they are
a systematic error the solver would average as if it were white. Here each becomes one state for
the whole flight with the rig's sigma as its prior, so the flight estimates what the calibration
left and the uncertainty of what it cannot estimate reaches every node through the graph. Time
offsets are the same kind of variable: one per aiding sensor relative to the IMU clock.

The batch smoother and the windows insert these variables once (:func:`extra_states`) and never
marginalize them; a window carries them in its marginal prior.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np

from fgnav._typing import FloatArray
from fgnav.ppk.factors.noise import noise_model
from fgnav.ppk.keys import C, T
from fgnav.ppk.measurements import Measurements
from fgnav.ppk.problem.options import ProblemOptions

DEG = np.pi / 180.0

CHANNEL_LABELS = ("range bias", "azimuth bias", "elevation bias", "range scale", "azimuth scale", "elevation scale")
CHANNEL_UNITS = ("m", "deg", "deg", "", "", "")
_CHANNEL_DISPLAY = (1.0, 1.0 / DEG, 1.0 / DEG, 1.0, 1.0, 1.0)

UNOBSERVED_RATIO = 0.7
"""A state whose posterior sigma stays above this share of its prior sigma is reported as not
determined by the flight (its estimate is mostly the prior)."""
TIME_OFFSET_MAX_SIGMA_S = 0.02
"""A time offset whose posterior sigma exceeds this is reported as not determined, whatever its
prior: 20 ms is 0.2 m at 10 m/s, the size of what the offset is estimated to remove [s]."""


@dataclass(frozen=True)
class ExtraState:
    """One flight-wide variable.

    Attributes:
        key: gtsam key.
        sensor: ``gnss`` or the station id.
        kind: ``calibration`` (station leftovers, dimension 6) or ``time`` (offset [, drift]).
        labels: name of each component.
        units: unit of each component as reported.
        display: factor from SI to the reported unit, per component.
        prior_sigma: (dim,) prior 1-sigma (SI).
        active: (dim,) components the data can move (others are held by a unit prior and not reported).
        max_sigma: (dim,) largest posterior sigma reported as determined (SI; inf: only the prior ratio).
        normalized: the variable holds ``value / prior_sigma`` (prior N(0, I); better conditioned).
        reference_t_s: ``time`` states: the solver time the offset holds at (the drift's epoch) [s].
    """

    key: int
    sensor: str
    kind: str
    labels: tuple[str, ...]
    units: tuple[str, ...]
    display: tuple[float, ...]
    prior_sigma: FloatArray
    active: np.ndarray
    max_sigma: FloatArray | None = None
    normalized: bool = False
    reference_t_s: float = 0.0

    @property
    def dim(self) -> int:
        """Number of components."""
        return len(self.labels)

    @property
    def unit(self) -> FloatArray:
        """(dim,) SI value of one unit of the variable: station leftovers are normalized by their sigmas."""
        if self.normalized:
            return np.where(self.active, self.prior_sigma, 1.0)
        return np.ones(self.dim)

    @property
    def variable_prior_sigma(self) -> FloatArray:
        """(dim,) 1-sigma of :meth:`prior` in the variable's units (1: normalized variables, inactive components)."""
        sig: FloatArray = np.ones(self.dim) if self.normalized else np.where(self.active, self.prior_sigma, 1.0)
        return sig

    def prior(self) -> gtsam.PriorFactorVector:
        """Zero-mean prior with the stated sigmas (unit for normalized variables and inactive components)."""
        return gtsam.PriorFactorVector(self.key, np.zeros(self.dim), noise_model(self.variable_prior_sigma))


def extra_states(
    meas: Measurements, opts: ProblemOptions, *, time_reference_s: float = 0.0, time_half_span_s: float = 1.0
) -> list[ExtraState]:
    """The flight-wide variables the options ask for and the flight has data for.

    Args:
        meas: the measurements.
        opts: the options.
        time_reference_s: the drift's epoch of the time-offset states (the rows' ``time_reference``).
        time_half_span_s: half the flight [s]: a drift counts as determined when its sigma moves the
            offset at the flight's ends by at most ``TIME_OFFSET_MAX_SIGMA_S``.
    """
    out: list[ExtraState] = []
    if opts.calibration_states:
        for i, tr in enumerate(meas.tracks):
            st = tr.station
            chans = (st.range, st.azimuth, st.elevation)
            sig = np.array([c.bias_sigma for c in chans] + [c.scale_sigma for c in chans])
            if not np.any(sig > 0):
                continue
            out.append(
                ExtraState(
                    key=C(i),
                    sensor=st.id,
                    kind="calibration",
                    labels=CHANNEL_LABELS,
                    units=CHANNEL_UNITS,
                    display=_CHANNEL_DISPLAY,
                    prior_sigma=sig,
                    active=sig > 0,
                    normalized=True,
                )
            )
    if opts.time_offsets:
        labels: tuple[str, ...] = ("time offset",)
        units: tuple[str, ...] = ("s",)
        sig_t = [opts.time_offset_prior_sigma]
        if opts.time_drift:
            labels, units = labels + ("time drift",), units + ("s/s",)
            sig_t.append(opts.time_drift_prior_sigma)
        sensors = (["gnss"] if meas.gnss is not None else []) + [tr.station_id for tr in meas.tracks]
        index = ([0] if meas.gnss is not None else []) + [1 + i for i in range(len(meas.tracks))]
        for j, name in zip(index, sensors, strict=True):
            out.append(
                ExtraState(
                    key=T(j),
                    sensor=name,
                    kind="time",
                    labels=labels,
                    units=units,
                    display=(1.0,) * len(labels),
                    prior_sigma=np.array(sig_t),
                    active=np.ones(len(labels), bool),
                    max_sigma=np.array(
                        [TIME_OFFSET_MAX_SIGMA_S, TIME_OFFSET_MAX_SIGMA_S / max(time_half_span_s, 1.0)][: len(labels)]
                    ),
                    reference_t_s=time_reference_s,
                )
            )
    return out


@dataclass(frozen=True)
class StateEstimate:
    """A flight-wide state's estimate with its 1-sigma, in SI.

    Attributes:
        state: the variable.
        value: (dim,) estimate.
        sigma: (dim,) marginal 1-sigma (NaN without marginals).
    """

    state: ExtraState
    value: FloatArray
    sigma: FloatArray

    @property
    def observed(self) -> np.ndarray:
        """(dim,) whether the flight determined each active component (posterior well below the prior)."""
        ok = self.state.active & (self.sigma < UNOBSERVED_RATIO * self.state.prior_sigma)
        if self.state.max_sigma is not None:
            ok &= self.sigma <= self.state.max_sigma
        return ok

    def rows(self) -> list[dict[str, object]]:
        """One dict per active component (display units), for diagnostics and reports."""
        out: list[dict[str, object]] = []
        for k in np.flatnonzero(self.state.active):
            f = self.state.display[k]
            out.append(
                {
                    "sensor": self.state.sensor,
                    "parameter": self.state.labels[k],
                    "unit": self.state.units[k],
                    "estimate": float(self.value[k] * f),
                    "sigma": float(self.sigma[k] * f),
                    "prior_sigma": float(self.state.prior_sigma[k] * f),
                    "observed": bool(self.observed[k]),
                }
            )
        return out

    def warnings(self) -> list[str]:
        """A line per active component the flight did not determine."""
        out = []
        for r in self.rows():
            if not r["observed"]:
                what = (
                    "the flight's dynamics leave it unobservable (needs speed changes, turns, climbs)"
                    if self.state.kind == "time"
                    else "the flight's geometry leaves it close to its prior (fly over more distances and angles)"
                )
                u = f" {r['unit']}" if r["unit"] else ""
                out.append(
                    f"{r['sensor']} {r['parameter']}: sigma {r['sigma']:.3g}{u} against a prior of "
                    f"{r['prior_sigma']:.3g}{u}; {what}"
                )
        return out


def estimates(states: list[ExtraState], values: gtsam.Values, marginals: gtsam.Marginals | None) -> list[StateEstimate]:
    """The estimates of ``states`` in ``values`` with their marginal sigmas."""
    out = []
    for s in states:
        v = np.asarray(values.atVector(s.key), float) * s.unit
        sig = (
            np.sqrt(np.maximum(np.diag(marginals.marginalCovariance(s.key)), 0.0)) * s.unit
            if marginals is not None
            else np.full(s.dim, np.nan)
        )
        out.append(StateEstimate(s, v, sig))
    return out


def header_text(est: list[StateEstimate]) -> str:
    """Compact text of every estimate for the trajectory header."""
    parts = []
    for e in est:
        for r in e.rows():
            parts.append(
                f"{r['sensor']} {r['parameter']} {r['estimate']:+.4g} +- {r['sigma']:.2g}"
                + (f" {r['unit']}" if r["unit"] else "")
                + ("" if r["observed"] else " (unobserved)")
            )
    return "; ".join(parts)
