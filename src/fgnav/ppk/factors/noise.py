# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Noise models with the rig's robust losses."""

from __future__ import annotations

import gtsam
import numpy as np

from fgnav._typing import FloatArray
from fgnav.rig import LossKind, RobustLoss


def noise_model(sigmas: FloatArray, robust: RobustLoss | None = None) -> gtsam.noiseModel.Base:
    """Diagonal Gaussian noise of ``sigmas``, wrapped in the M-estimator of ``robust``."""
    base = gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, float))
    if robust is None or robust.kind is LossKind.NONE:
        return base
    m: gtsam.noiseModel.mEstimator.Base
    if robust.kind is LossKind.HUBER:
        m = gtsam.noiseModel.mEstimator.Huber.Create(robust.threshold)
    else:
        m = gtsam.noiseModel.mEstimator.Cauchy.Create(robust.threshold)
    return gtsam.noiseModel.Robust.Create(m, base)
