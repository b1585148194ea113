# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""What every solver returns."""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from fgnav.io.trajectory import Trajectory


class Method(enum.Enum):
    """Solver methods of ``fgnav solve --method``."""

    EKF = "ekf"
    BATCH = "batch"
    FORWARD = "forward"
    BACKWARD = "backward"
    COMBINED = "combined"


@dataclass(frozen=True)
class Solution:
    """A solver's result.

    Attributes:
        trajectory: the estimated trajectory with 1-sigma columns.
        method: the method that produced it.
        timings_s: wall time of each stage [s].
        diagnostics: counts (measurements used/rejected, iterations, warnings ...).
    """

    trajectory: Trajectory
    method: Method
    timings_s: Mapping[str, float] = field(default_factory=dict)
    diagnostics: Mapping[str, Any] = field(default_factory=dict)
