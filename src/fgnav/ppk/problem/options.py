# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Options of the factor-graph problem, shared by the batch smoother and the sliding windows."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

from fgnav.errors import SolverError
from fgnav.ppk.lm import LmParams


def check_positive(obj: object, *names: str, allow_zero: tuple[str, ...] = ()) -> None:
    """Raise :class:`SolverError` unless the named fields of ``obj`` are finite and positive."""
    for n in names:
        v = getattr(obj, n)
        ok = isinstance(v, int | float) and math.isfinite(v) and (v > 0 or (n in allow_zero and v == 0))
        if not ok:
            raise SolverError(f"{type(obj).__name__}.{n}: expected a positive number, found {v!r}")


@dataclass(frozen=True, kw_only=True)
class ProblemOptions:
    """Keyframes, factors and robustness of the factor-graph problem.

    Attributes:
        max_node_spacing_s: largest time between nodes (fill nodes in gaps) [s].
        merge_tol_s: GNSS epochs closer than this share a node [s].
        snap_threshold_s: a station epoch within this of a node is attached to it with the
            IMU-propagated pose; farther ones get a node of their own (0: always a new node) [s].
        zupt: zero-velocity updates at nodes inside rest segments (0.5 s margins).
        zupt_sigma: their 1-sigma [m/s].
        gnss_error_states: model the rig's correlated GNSS error as Gauss-Markov states (one per
            epoch); False: treat it as white with the averaging-rule sigma
            (:func:`fgnav.ppk.measurements.correlated_inflation`).
        estimate_lever_arm: estimate the GNSS lever arm as a variable ``L(0)`` with the prior
            ``lever_arm_prior_sigma`` [m] per axis around the rig's value.
        lever_arm_prior_sigma: see above [m].
        calibration_states: estimate each station's calibration leftovers (range/azimuth/elevation
            bias and scale) as a state ``C(i)`` with the prior the rig's ``bias_sigma``/``scale_sigma``
            state; components with sigma 0 are taken as exact (no state).
        time_offsets: estimate a constant time offset of every aiding sensor (GNSS, each station)
            relative to the IMU as a state ``T(j)``: its measurements are predicted at ``t + tau`` with
            the IMU-propagated state.
        time_offset_prior_sigma: prior 1-sigma of each offset around the rig's value [s].
        time_drift: also estimate a linear drift of each offset (``tau = T0 + T1 (t - t_mid)``).
        time_drift_prior_sigma: its prior 1-sigma [s/s] (1000 ppm: wide, so that the flight decides and
            the iterations of :func:`fgnav.ppk.refine.estimate_time_offsets` do not stack the prior).
        auto_time_offset: after the solve (:func:`fgnav.ppk.solve`), test each aiding sensor's
            post-fit residuals for a clock offset; where one is significant, estimate the time
            offsets and solve again with them (:mod:`fgnav.ppk.clock`). A flight without one
            costs the test only (about 0.1 s) and gives the same result as without the check.
        gap_check: after the solve (:func:`fgnav.ppk.solve`), check the sigmas in the flight's
            gaps in the position aiding by outages simulated on the flight and scale their growth
            where they are too small (:mod:`fgnav.ppk.gap_check`). A flight without gaps costs
            nothing.
        initial_position_sigma: prior 1-sigma of the first position [m].
        initial_velocity_sigma: prior 1-sigma of the first velocity [m/s].
        second_stage: run the residual-based second stage (:mod:`fgnav.ppk.problem.robust`).
        gnss_outlier_sigma: normalized GNSS residual above which an epoch is down-weighted.
        track_outlier_sigma: normalized laser/radar residual above which a factor is removed.
        lm: optimizer parameters.
        noise_estimation: estimate per-group sigma multipliers from the flight before solving
            (:mod:`fgnav.ppk.problem.noise`; ignored when ``noise_scale`` is given).
        noise_scale: sigma multipliers to apply (group -> factor, e.g. ``{"gnss_pos": 2.3}``), or None.
        nonholonomic: the non-holonomic constraint of a wheeled vehicle (``rig.nonholonomic``;
            None: as the rig says, which is on for ``vehicle: ground``).
        noise_estimation_span_s: the noise scale factors are estimated from the first this many
            seconds of the flight (None: all of it; the estimation re-solves the span several
            times, so its cost grows with the span, not with the flight).
    """

    max_node_spacing_s: float = 1.0
    merge_tol_s: float = 1e-4
    snap_threshold_s: float = 0.1
    zupt: bool = True
    zupt_sigma: float = 0.01
    gnss_error_states: bool = True
    estimate_lever_arm: bool = False
    lever_arm_prior_sigma: float = 1.0
    calibration_states: bool = True
    time_offsets: bool = False
    time_offset_prior_sigma: float = 0.5
    time_drift: bool = False
    time_drift_prior_sigma: float = 1e-3
    auto_time_offset: bool = True
    gap_check: bool = True
    initial_position_sigma: float = 50.0
    initial_velocity_sigma: float = 2.0
    second_stage: bool = True
    gnss_outlier_sigma: float = 4.0
    track_outlier_sigma: float = 4.0
    lm: LmParams = field(default_factory=LmParams)
    noise_estimation: bool = True
    noise_scale: Mapping[str, float] | None = None
    noise_estimation_span_s: float | None = 600.0
    nonholonomic: bool | None = None

    def __post_init__(self) -> None:
        check_positive(
            self,
            "max_node_spacing_s",
            "merge_tol_s",
            "snap_threshold_s",
            "zupt_sigma",
            "lever_arm_prior_sigma",
            "time_offset_prior_sigma",
            "time_drift_prior_sigma",
            "initial_position_sigma",
            "initial_velocity_sigma",
            "gnss_outlier_sigma",
            "track_outlier_sigma",
            allow_zero=("snap_threshold_s",),
        )
        if self.noise_estimation_span_s is not None and not self.noise_estimation_span_s > 0:
            raise SolverError(
                f"{type(self).__name__}.noise_estimation_span_s: expected a positive number of seconds or None, "
                f"found {self.noise_estimation_span_s!r}"
            )
        from fgnav.ppk.problem.noise import check_factors

        check_factors(self.noise_scale, where=f"{type(self).__name__}.noise_scale")
        if not isinstance(self.lm, LmParams):
            raise SolverError(f"{type(self).__name__}.lm: expected LmParams, found {type(self.lm).__name__}")

    def problem_fields(self) -> dict[str, object]:
        """The :class:`ProblemOptions` fields of this object (for subclasses)."""
        return {f.name: getattr(self, f.name) for f in fields(ProblemOptions)}
