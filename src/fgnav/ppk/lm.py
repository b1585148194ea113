# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Levenberg-Marquardt on a gtsam graph, with the damping loop in Python.

gtsam's C++ optimizer copies all values into every Python ``CustomFactor`` callback, which
costs tens of seconds per iteration on a flight. Here the graph is linearized once per
iteration (``graph.linearize``), damped with ``sqrt(lambda) I`` priors on every variable (as
gtsam's ``LevenbergMarquardtOptimizer`` does), and solved by gtsam's multifrontal Cholesky
with a COLAMD ordering computed once.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import gtsam
import numpy as np

logger = logging.getLogger(__name__)


class LinearizableBlock(Protocol):
    """Factors evaluated outside gtsam's nonlinear graph (see :mod:`fgnav.ppk.factors.vectorized`)."""

    def error(self, values: gtsam.Values) -> float:
        """Cost (gtsam's convention: 0.5 * squared whitened norm, robustified)."""
        ...

    def linearize(self, values: gtsam.Values) -> list[gtsam.GaussianFactor]:
        """Whitened linear factors at ``values``."""
        ...


def total_error(
    graph: gtsam.NonlinearFactorGraph, blocks: Sequence[LinearizableBlock], values: gtsam.Values, *, keep: bool = False
) -> float:
    """Cost of the graph plus the blocks.

    ``keep``: blocks that can (``error_keep``) keep their evaluation for a linearization at the
    same, unmodified ``values`` object (the optimizer's next iteration after an accepted step).
    """
    if not keep:
        return float(graph.error(values)) + sum(b.error(values) for b in blocks)
    return float(graph.error(values)) + sum(getattr(b, "error_keep", b.error)(values) for b in blocks)


def linearize(
    graph: gtsam.NonlinearFactorGraph, blocks: Sequence[LinearizableBlock], values: gtsam.Values
) -> gtsam.GaussianFactorGraph:
    """Linearization of the graph plus the blocks."""
    gfg = graph.linearize(values)
    for b in blocks:
        for f in b.linearize(values):
            gfg.push_back(f)
    return gfg


@dataclass(frozen=True)
class LmParams:
    """Optimizer parameters.

    Attributes:
        max_iterations: outer iterations.
        relative_tolerance: stop when the cost falls by less than this fraction.
        lambda_initial: initial damping.
        lambda_max: give up increasing the damping past this.
        absolute_tolerance: an accepted step that lowers the cost by less than this converges; when
            no step lowers the cost, a decrease promised by the linear model below this (or below
            ``max(relative_tolerance, 1e-6)`` of the cost) means convergence (round-off at the
            minimum), above it a failure (gtsam's ``absoluteErrorTol``).
    """

    max_iterations: int = 30
    relative_tolerance: float = 1e-5
    lambda_initial: float = 1e-4
    lambda_max: float = 1e8
    absolute_tolerance: float = 1e-5


class LmStatus(enum.Enum):
    """How an optimization ended."""

    CONVERGED = "converged"
    """The cost fell by less than the relative tolerance, or no step can lower it measurably."""
    MAX_ITERATIONS = "max_iterations"
    """The iteration limit was reached while the cost was still falling."""
    STUCK = "stuck"
    """The damping reached its ceiling without a decrease although the linear model promised one
    (a poor linearization point, or numerically broken factors)."""
    NOT_FINITE = "not_finite"
    """The cost at the start is not finite."""
    INDETERMINATE = "indeterminate"
    """The linear system stayed numerically indeterminate up to the damping ceiling (gtsam's
    ``IndeterminateLinearSystemException`` at every damping: unconstrained variables, or values
    that are not finite)."""


@dataclass(frozen=True)
class LmResult:
    """Outcome of an optimization.

    Attributes:
        values: the optimized values.
        iterations: accepted iterations.
        initial_error: cost at the start.
        final_error: cost at the end (gtsam's 0.5 * sum of squared whitened errors, robust).
        status: how it ended.
        seconds: wall time [s].
        history: cost after each accepted step.
    """

    values: gtsam.Values
    iterations: int
    initial_error: float
    final_error: float
    status: LmStatus
    seconds: float
    history: tuple[float, ...] = field(default=())

    @property
    def converged(self) -> bool:
        """Whether the optimization converged."""
        return self.status is LmStatus.CONVERGED


def _node_groups(keys: list[int], dim_of: dict[int, int]) -> tuple[list[tuple[int, int, int]], list[int]]:
    """Keyframes whose pose ``x``, velocity ``v`` and bias ``b`` (6, 3, 6) are all variables, and the other keys."""
    by: dict[int, dict[int, int]] = {ord("x"): {}, ord("v"): {}, ord("b"): {}}
    index = (1 << 56) - 1
    for k in keys:  # (a loop over the keys: numpy's per-call overhead is more for a window's few hundred)
        of = by.get(k >> 56)
        if of is not None:
            of[k & index] = k
    nodes = []
    grouped: set[int] = set()
    by_v, by_b = by[ord("v")], by[ord("b")]
    for i, kx in by[ord("x")].items():
        kv, kb = by_v.get(i), by_b.get(i)
        if kv is None or kb is None or (dim_of[kx], dim_of[kv], dim_of[kb]) != (6, 3, 6):
            continue
        nodes.append((kx, kv, kb))
        grouped.update((kx, kv, kb))
    return nodes, [key for key in keys if key not in grouped]


def colamd_ordering(gfg: gtsam.GaussianFactorGraph, last: Sequence[int] = ()) -> gtsam.Ordering:
    """COLAMD ordering of ``gfg``, with the keys ``last`` (flight-wide variables) eliminated last.

    A variable tied to every epoch of a sensor (a station's calibration leftover, a time offset)
    eliminated before the last keyframes of a flight sent the Schur complement through closely
    spaced (13 ms) keyframes and made the system numerically indeterminate; last, it is exact.
    """
    ks = gfg.keys()
    present = [int(k) for k in last if ks.count(int(k))]
    if not present:
        return gtsam.Ordering.ColamdGaussianFactorGraph(gfg)
    kv = gtsam.KeyVector()
    for k in present:
        kv.append(k)
    return gtsam.Ordering.ColamdConstrainedLastGaussianFactorGraph(gfg, kv)


class DampingCache:
    """Damping priors kept across the optimizations of one sliding-window pass.

    Consecutive windows share most of their variables and go through the same dampings (every
    optimization starts at ``lambda_initial``): a variable's ``sqrt(lambda) I`` prior at a given
    ``lambda`` is built once and shared by every damped system that needs it (gtsam's elimination
    does not modify the factors it is given). Entries of variables that have left the optimized set
    are dropped at the next optimization, so the cache holds about one window's variables.
    """

    def __init__(self) -> None:
        self.factors: dict[tuple[int, ...], dict[float, gtsam.JacobianFactor]] = {}
        """Per variable (a keyframe's pose, velocity and bias keys for their joint prior, else the
        variable's key), the prior at each exact ``lambda``."""
        self.dims: dict[int, int] = {}
        """Tangent dimension of each variable seen."""

    def keep_only(self, keys: Sequence[int]) -> None:
        """Forget the variables not in ``keys`` (when the cache holds twice as many: the cost is spread)."""
        if len(self.dims) <= 2 * len(keys):
            return
        want = set(keys)
        for t in [t for t in self.factors if not want.issuperset(t)]:
            del self.factors[t]
        for k in [k for k in self.dims if k not in want]:
            del self.dims[k]


def _snap(lam: float) -> float:
    """``lam`` on a grid of quarter decades (each damping's priors are built once and cached)."""
    return float(10.0 ** (round(4.0 * math.log10(lam)) / 4.0))


def optimize(
    graph: gtsam.NonlinearFactorGraph,
    values: gtsam.Values,
    params: LmParams | None = None,
    ordering: gtsam.Ordering | None = None,
    blocks: Sequence[LinearizableBlock] = (),
    *,
    last_keys: Sequence[int] = (),
    forget: bool = True,
    cache: DampingCache | None = None,
) -> LmResult:
    """Minimize the cost of ``graph`` and ``blocks`` from ``values``.

    Args:
        graph: the factor graph.
        values: the initial estimate (not modified).
        params: optimizer parameters.
        ordering: elimination ordering; default COLAMD of the linearized graph and blocks.
        blocks: vectorized factor blocks.
        last_keys: keys the default ordering eliminates last (:func:`colamd_ordering`).
        forget: drop the blocks' kept evaluation at the result (False: a linearization at
            ``result.values`` that follows reuses it; the caller then calls the blocks' ``forget``).
        cache: damping priors shared with other optimizations over overlapping variables (a
            sliding window's, :class:`DampingCache`); the same priors, built fewer times.
    """
    p = params or LmParams()
    t0 = time.perf_counter()
    keys = list(values.keys())
    zero = values.zeroVectors()
    if cache is None:
        dim_of = {k: zero.at(k).shape[0] for k in keys}
        store: dict[tuple[int, ...], dict[float, gtsam.JacobianFactor]] = {}
    else:
        cache.keep_only(keys)
        known = cache.dims
        for k in keys:
            if k not in known:
                known[k] = zero.at(k).shape[0]
        dim_of = {k: known[k] for k in keys}
        store = cache.factors
    current = gtsam.Values(values)
    # ``current`` and every trial are new objects, never modified: the blocks may keep their
    # evaluation at a trial for the linearization there when the step is accepted
    err = total_error(graph, blocks, current, keep=True)
    first: gtsam.GaussianFactorGraph | None = None  # the linearization at the start, also for the ordering
    if ordering is None:
        first = linearize(graph, blocks, current)
        ordering = colamd_ordering(first, last_keys)
    e0 = err
    lam = _snap(p.lambda_initial)
    nu = 2.0
    history = []
    it = 0
    nodes, singles = _node_groups(keys, dim_of)
    eyes = {d: np.eye(d) for d in set(dim_of.values())}
    zeros = {d: np.zeros(d) for d in set(dim_of.values()) | {15}}
    unit = {d: gtsam.noiseModel.Unit.Create(d) for d in set(dim_of.values()) | {15}}
    node_blocks = [np.zeros((15, d)) for d in (6, 3, 6)]  # a keyframe's [X; V; B] rows of sqrt(lambda) I
    for A, (r0, r1) in zip(node_blocks, ((0, 6), (6, 9), (9, 15)), strict=True):
        A[r0:r1] = np.eye(r1 - r0)
    damping_cache: dict[float, gtsam.GaussianFactorGraph] = {}

    def damping(lam: float) -> gtsam.GaussianFactorGraph:
        # lambda moves on a grid of quarter decades: build each set of damping priors once; one factor per
        # keyframe (its pose, velocity and bias: the same quadratic as three, a third of the factors)
        # (the priors themselves are kept per variable and exact lambda: in ``cache`` across optimizations)
        key = round(math.log10(lam), 6)
        if key not in damping_cache:
            s = math.sqrt(lam)
            scaled = {d: e * s for d, e in eyes.items()}
            ax, av, ab = (A * s for A in node_blocks)
            g = gtsam.GaussianFactorGraph()
            for node in nodes:
                at = store.setdefault(node, {})
                f = at.get(lam)
                if f is None:
                    kx, kv, kb = node
                    f = at[lam] = gtsam.JacobianFactor(kx, ax, kv, av, kb, ab, zeros[15], unit[15])
                g.push_back(f)
            for k in singles:
                at = store.setdefault((k,), {})
                f = at.get(lam)
                if f is None:
                    d = dim_of[k]
                    f = at[lam] = gtsam.JacobianFactor(k, scaled[d], zeros[d], unit[d])
                g.push_back(f)
            damping_cache[key] = g
        return damping_cache[key]

    status = LmStatus.MAX_ITERATIONS if np.isfinite(err) else LmStatus.NOT_FINITE
    for it in range(1, p.max_iterations + 1 if status is LmStatus.MAX_ITERATIONS else 1):
        gfg = first if first is not None else linearize(graph, blocks, current)
        first = None
        accepted = False
        promised = 0.0
        indeterminate = 0
        at_zero: float | None = None  # the undamped model's cost at the linearization point (once per gfg)
        first_delta: gtsam.VectorValues | None = None  # the step the promise was computed for
        while lam <= p.lambda_max:
            # the same factors (shared, never modified by the elimination), not copies: clone() copied
            # every factor at every damping (9.5 ms for 3000 15-column factors)
            damped = gtsam.GaussianFactorGraph()
            damped.push_back(gfg)
            damped.push_back(damping(lam))
            try:
                delta = damped.optimize(ordering)
            except RuntimeError:
                # the only RuntimeError of a linear solve is gtsam's IndeterminateLinearSystemException
                # (the wrapper has no own type for it): a pivot vanished at this damping (a badly scaled
                # or unconstrained direction); more damping regularizes it
                indeterminate += 1
                lam *= 10.0
                continue
            if promised == 0.0:
                # decrease the undamped linear model predicts for the first (least damped) step
                if at_zero is None:
                    at_zero = gfg.error(zero)
                promised = float(at_zero - gfg.error(delta))
                first_delta = delta
            trial = current.retract(delta)
            new_err = total_error(graph, blocks, trial, keep=True)
            if np.isfinite(new_err) and new_err <= err:
                accepted = True
                break
            lam = _snap(lam * nu)  # Nielsen: each further rejection raises the damping faster
            nu *= 2.0
        if not accepted:
            # no step lowers the cost: converged if the model promised no measurable decrease either
            # (a floor of 1e-6 of the cost: below it the promise is round-off near the minimum)
            floor = max(max(p.relative_tolerance, 1e-6) * err, p.absolute_tolerance)
            if promised == 0.0 and indeterminate:
                status = LmStatus.INDETERMINATE
            else:
                status = LmStatus.CONVERGED if promised <= floor else LmStatus.STUCK
            logger.debug("LM: damping reached %g without decrease (promised %.3g); %s", lam, promised, status.value)
            break
        decrease = err - new_err
        rel = decrease / max(err, 1e-300)
        # Nielsen's update from the gain ratio (actual over predicted decrease of the undamped model):
        # a step the model predicts well lowers the damping (by 3 at most), a poor one raises it (by 2
        # at most). Dividing by 10 after every accepted step made it alternate between a rejected and an
        # accepted damping a decade apart and crawl: 30 iterations of 0.6-1 % each on the Husky bag
        if delta is first_delta:  # the first step taken: its predicted decrease is the promise
            predicted = promised
        else:
            if at_zero is None:
                at_zero = gfg.error(zero)
            predicted = float(at_zero - gfg.error(delta))
        rho = decrease / predicted if predicted > 0 else 1.0
        current, err = trial, new_err
        history.append(err)
        lam = max(_snap(lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)), 1e-12)
        nu = 2.0
        logger.debug("LM iteration %d: error %.6g (rel decrease %.2e, lambda %.1e)", it, err, rel, lam)
        if rel < p.relative_tolerance or decrease <= p.absolute_tolerance:
            # as gtsam's checkConvergence: a relative or an absolute decrease below its tolerance
            status = LmStatus.CONVERGED
            break
    if forget:
        for b in blocks:
            getattr(b, "forget", lambda: None)()
    return LmResult(
        values=current,
        iterations=it,
        initial_error=e0,
        final_error=err,
        status=status,
        seconds=time.perf_counter() - t0,
        history=tuple(history),
    )


CONTINUATIONS = 3
"""Runs of ``max_iterations`` more that :func:`optimize_descending` gives a solve still descending."""


def optimize_descending(
    graph: gtsam.NonlinearFactorGraph,
    values: gtsam.Values,
    params: LmParams | None = None,
    blocks: Sequence[LinearizableBlock] = (),
    *,
    continuations: int = CONTINUATIONS,
    last_keys: Sequence[int] = (),
    forget: bool = True,
    cache: DampingCache | None = None,
) -> LmResult:
    """:func:`optimize`, run ``continuations`` more times while it ends at its iteration limit.

    A far initial estimate (a wrong initial heading, a poor start velocity) can take more steps
    than the limit while the cost still falls: the slowest crabbed in-air start needs 73. Judging a
    solution (a variance estimate, a robust reweighting) at such a point judges the optimizer.
    """
    res = optimize(graph, values, params, None, blocks, last_keys=last_keys, forget=forget, cache=cache)
    for _ in range(continuations):
        if res.status is not LmStatus.MAX_ITERATIONS:
            break
        more = optimize(graph, res.values, params, None, blocks, last_keys=last_keys, forget=forget, cache=cache)
        res = dataclasses.replace(
            more,
            iterations=res.iterations + more.iterations,
            initial_error=res.initial_error,
            seconds=res.seconds + more.seconds,
            history=res.history + more.history,
        )
    return res
