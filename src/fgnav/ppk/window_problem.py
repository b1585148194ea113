# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Options of the sliding-window passes; their problem is :mod:`fgnav.ppk.problem`'s."""

from __future__ import annotations

from dataclasses import dataclass, field

from fgnav.errors import SolverError
from fgnav.ppk.fusion import FusionOptions
from fgnav.ppk.lm import LmParams
from fgnav.ppk.problem import ProblemOptions, StartAlignment

START_METHODS = (None, "fork", "spawn", "forkserver")


def _default_problem() -> ProblemOptions:
    # the batch smoother's problem (Gauss-Markov GNSS error states included); fewer LM iterations
    # per window: the window starts from the converged estimate of the previous one
    return ProblemOptions(lm=LmParams(max_iterations=10, relative_tolerance=1e-5))


@dataclass(frozen=True, kw_only=True)
class WindowOptions:
    """Options of the sliding-window passes and of their fusion.

    Attributes:
        window_nodes: keyframes kept in the window (>= 2).
        step_nodes: keyframes inserted (and marginalized) per step (1 <= step < window).
        problem: keyframe policy, factor and robustness options shared with the batch smoother.
        fusion: forward/backward fusion options (``combined``).
        parallel: run the two directions of ``combined`` in two processes (sequentially if
            processes cannot be started).
        start_method: multiprocessing start method of those processes (None: the platform's).
        lagged_covariance: compute the fixed-lag covariance in ``combined`` (None: only when the
            fusion rule needs it, ``outage``); ``forward``/``backward`` always compute it.
        moving_level_sigma: lower bound of the roll/pitch prior 1-sigma when the flight does not
            start (forward) or end (backward) at rest [rad].
        bootstrap_iterations: LM iterations of the first window of a pass and of a re-initialized
            window (at least the problem's).
        reinitialize: re-initialize a window that fails its consistency check.
        max_bad_fraction: a window is inconsistent when more than this fraction of its GNSS
            epochs and station groups have normalized residuals beyond the outlier thresholds.
        min_check_rows: windows with fewer rows than this are not checked.
    """

    window_nodes: int = 60
    step_nodes: int = 40
    problem: ProblemOptions = field(default_factory=_default_problem)
    fusion: FusionOptions = field(default_factory=FusionOptions)
    parallel: bool = True
    start_method: str | None = None
    lagged_covariance: bool | None = None
    moving_level_sigma: float = 0.02
    bootstrap_iterations: int = 50
    reinitialize: bool = True
    max_bad_fraction: float = 0.5
    min_check_rows: int = 3

    def __post_init__(self) -> None:
        if self.window_nodes < 2 or not 1 <= self.step_nodes < self.window_nodes:
            raise SolverError(
                f"WindowOptions: need window_nodes >= 2 and 1 <= step_nodes < window_nodes, "
                f"found {self.window_nodes} and {self.step_nodes}"
            )
        if self.problem.estimate_lever_arm:
            raise SolverError("WindowOptions: the lever arm is estimated by the batch smoother only")
        if self.start_method not in START_METHODS:
            raise SolverError(
                f"WindowOptions.start_method: expected one of {START_METHODS}, found {self.start_method!r}"
            )
        if not 0.0 < self.max_bad_fraction <= 1.0:
            raise SolverError(
                f"WindowOptions.max_bad_fraction: expected a fraction in (0, 1], found {self.max_bad_fraction}"
            )

    @property
    def start_alignment(self) -> StartAlignment:
        """How each pass aligns at its first end."""
        return StartAlignment(moving_level_sigma=self.moving_level_sigma)
