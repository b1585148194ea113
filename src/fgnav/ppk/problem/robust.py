# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The robust second stage as data (paper section 3.2).

Stage 1 solves with the rig's M-estimators. The second stage evaluates every aiding row's
normalized residual at that solution and decides, as data in :class:`RobustState`:

- a GNSS position (or velocity) epoch whose whitened norm ``e`` exceeds
  ``gnss_outlier_sigma * sqrt(3)`` is down-weighted: its sigma is multiplied by ``e / threshold``;
- a station range factor above ``track_outlier_sigma`` and an angle factor above
  ``track_outlier_sigma * sqrt(2)`` are removed.

The batch smoother applies it once to the whole flight; a sliding window re-decides the rows of
its nodes after each optimization (:func:`update`), and a decision is only changed when it
flips, or when a down-weighting factor moves by more than half, so that windows converge.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import gtsam
import numpy as np

from fgnav.ppk.problem.options import ProblemOptions

if TYPE_CHECKING:
    from fgnav.ppk.problem.rows import AidingRows


@dataclass
class RobustState:
    """Second-stage decisions over every aiding row of the flight.

    Attributes:
        gnss_scale: (M,) sigma multiplier of each GNSS position row (1: nominal).
        vel_scale: (V,) of each GNSS velocity row.
        range_on: (S,) station range factors kept.
        angle_on: (S,) station angle factors kept.
    """

    gnss_scale: np.ndarray
    vel_scale: np.ndarray
    range_on: np.ndarray
    angle_on: np.ndarray

    @classmethod
    def nominal(cls, n_gnss: int, n_vel: int, n_st: int) -> RobustState:
        """Everything at nominal weight and in the graph."""
        return cls(np.ones(n_gnss), np.ones(n_vel), np.ones(n_st, bool), np.ones(n_st, bool))

    def counts(self) -> dict[str, int]:
        """Down-weighted and removed counts (the solvers' diagnostics)."""
        return {
            "gnss_downweighted": int((self.gnss_scale > 1).sum()),
            "gnss_vel_downweighted": int((self.vel_scale > 1).sum()),
            "range_removed": int((~self.range_on).sum()),
            "angle_removed": int((~self.angle_on).sum()),
        }

    def rejected_rows(self) -> Sequence[tuple[str, np.ndarray]]:
        """``(stream, rejected mask)`` per row group, in :class:`~fgnav.ppk.problem.rows.AidingRows` order."""
        return (
            ("gnss", self.gnss_scale > 1),
            ("gnss_vel", self.vel_scale > 1),
            ("range", ~self.range_on),
            ("angle", ~self.angle_on),
        )


def _scale_decision(e: np.ndarray, thr: float, current: np.ndarray) -> tuple[np.ndarray, bool]:
    s = np.where(e > thr, e / thr, 1.0)
    flip = (s > 1.0) != (current > 1.0)
    moved = (s > 1.0) & (np.abs(s / current - 1.0) > 0.5)
    change = flip | moved
    out = np.where(change, s, current)
    return out, bool(change.any())


def update(
    state: RobustState,
    rows: AidingRows,
    values: gtsam.Values,
    opts: ProblemOptions,
    lo: int,
    hi: int,
    norms: Mapping[str, np.ndarray] | None = None,
) -> bool:
    """Re-decide the rows on nodes ``lo..hi`` at ``values``; return whether any decision changed.

    ``norms``: the nominal whitened group norms at ``values`` of the rows on ``lo..hi`` already
    evaluated (``ModelBlock.norms`` of ``rows.select(lo, hi, ...)``'s blocks), by the name of their
    block in ``rows`` (``gnss_pos``, ``gnss_vel``, ``stations``); the others are evaluated here.
    """
    thr_g = opts.gnss_outlier_sigma * np.sqrt(3.0)
    changed = False
    known = norms or {}
    for block, nodes, attr, name in (
        (rows.gnss_pos, rows.node_gnss, "gnss_scale", "gnss_pos"),
        (rows.gnss_vel, rows.node_vel, "vel_scale", "gnss_vel"),
    ):
        if block is None:
            continue
        m = rows.rows_on(nodes, lo, hi)
        if not len(m):
            continue
        e = (known[name] if name in known else block.take(m).norms(values))[:, 0]
        assert len(e) == len(m)
        cur = getattr(state, attr)
        new, ch = _scale_decision(e, thr_g, cur[m])
        cur[m] = new
        changed |= ch
    if rows.stations is not None:
        m = rows.rows_on(rows.node_st, lo, hi)
        if len(m):
            x = known["stations"] if "stations" in known else rows.stations.take(m).norms(values)
            assert len(x) == len(m)
            r_on = x[:, 0] <= opts.track_outlier_sigma
            a_on = x[:, 1] <= opts.track_outlier_sigma * np.sqrt(2.0)
            if np.any(r_on != state.range_on[m]) or np.any(a_on != state.angle_on[m]):
                state.range_on[m], state.angle_on[m] = r_on, a_on
                changed = True
    return changed
