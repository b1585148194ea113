# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""QC of the GNSS error states: a correlated receiver error far beyond its prior is a fault the model absorbed.

With ``gnss.sigma_pos_correlated_m`` in the rig the solvers carry a first-order Gauss-Markov error
state ``G`` per GNSS epoch (:class:`fgnav.ppk.factors.blocks.GaussMarkovRows`). A constant jump of
the fixes (a wrong ambiguity fix, a multipath episode, a receiver reset) can then be explained as
a correlated error instead of being rejected: a 15 m jump for 20 s on the paper flight with
``sigma_pos_correlated_m`` 1.5 m was "absorbed" by ``G`` at all 20 epochs while the robust stage
rejected none of them (the trajectory stayed right: the stations hold it). Under the model
``|G_i|`` exceeds 3 sigma of its stationary prior at 0.27 % of the epochs per axis; an estimate
beyond it is a fault, and it is reported: the QC columns ``gnss_err_e/n/u`` (the estimate [m]) and
``gnss_err_flag`` (1 where beyond :data:`FLAG_SIGMAS`), a note and a warning naming the spans.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from fgnav._typing import FloatArray
from fgnav.core.masks import true_runs

logger = logging.getLogger(__name__)

FLAG_SIGMAS = 3.0
"""An error state beyond this many stationary sigmas (any axis) is flagged."""


@dataclass(frozen=True)
class GnssErrorQC:
    """The GNSS error states at the keyframes and where they are beyond their prior.

    Attributes:
        columns: ``gnss_err_e/n/u`` [m] (NaN at keyframes without a GNSS epoch) and
            ``gnss_err_flag`` (1 where flagged), one value per keyframe.
        spans: ``(t_first, t_last, epochs, largest |G| [m], largest |G_i| / sigma_i)`` per run of
            flagged GNSS epochs.
    """

    columns: dict[str, FloatArray] = field(default_factory=dict)
    spans: list[tuple[float, float, int, float, float]] = field(default_factory=list)

    @property
    def flagged(self) -> int:
        """Keyframes flagged."""
        return int(np.sum(self.columns.get("gnss_err_flag", np.zeros(0)) > 0))

    def note(self) -> str | None:
        """One line for the notes and the log, or None when nothing is flagged."""
        if not self.spans:
            return None
        # no ';' inside: the notes are joined and split on it
        parts = [f"{a:.1f}-{b:.1f} s: {n} epochs, up to {g:.2f} m, {z:.1f} sigma" for a, b, n, g, z in self.spans[:5]]
        more = f", and {len(self.spans) - 5} more span(s)" if len(self.spans) > 5 else ""
        return (
            f"GNSS: the correlated-error state is beyond {FLAG_SIGMAS:g} sigma of its prior at {self.flagged} "
            f"epoch(s) ({', '.join(parts)}{more}), a jump or multipath the solver explained as receiver error: "
            "the fixes there are suspect (QC column gnss_err_flag)"
        )


def gnss_error_qc(
    t_nodes: FloatArray, node_gnss: np.ndarray, t_gnss: FloatArray, G: FloatArray, sigma: FloatArray
) -> GnssErrorQC:
    """The QC of the error states ``G`` (M, 3) of the GNSS epochs ``t_gnss`` held by the keyframes ``node_gnss``.

    Every keyframe from the first to the last GNSS epoch of a flagged run is flagged (the station
    epochs between the fixes too).

    Args:
        t_nodes: (K,) keyframe epochs [s].
        node_gnss: (M,) keyframe of each GNSS epoch.
        t_gnss: (M,) epochs [s].
        G: (M, 3) estimated error states [m].
        sigma: (3,) stationary 1-sigma [m].
    """
    G = np.asarray(G, float).reshape(-1, 3)
    z = np.abs(G) / np.maximum(np.asarray(sigma, float), 1e-12)[None, :]
    bad = z.max(axis=1) > FLAG_SIGMAS
    t_nodes = np.asarray(t_nodes, float)
    n_nodes = len(t_nodes)
    cols = {f"gnss_err_{c}": np.full(n_nodes, np.nan) for c in "enu"}
    for i, c in enumerate("enu"):
        cols[f"gnss_err_{c}"][node_gnss] = G[:, i]
    flag = np.zeros(n_nodes)
    flag[node_gnss[bad]] = 1.0
    spans = [
        (
            float(t_gnss[a]),
            float(t_gnss[b - 1]),
            int(b - a),
            float(np.linalg.norm(G[a:b], axis=1).max()),
            float(z[a:b].max()),
        )
        for a, b in true_runs(bad)
    ]
    for t0, t1, *_ in spans:
        flag[(t_nodes >= t0) & (t_nodes <= t1)] = 1.0
    cols["gnss_err_flag"] = flag
    out = GnssErrorQC(columns=cols, spans=spans)
    if spans:
        logger.warning("%s", out.note())
    return out
