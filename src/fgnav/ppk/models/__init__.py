# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Measurement models shared by the EKF (predict/jacobian) and the factor graphs (factors)."""

from __future__ import annotations

from fgnav.ppk.models.gnss import GnssPositionModel, GnssVelocityModel
from fgnav.ppk.models.ground import GroundAerModel

__all__ = ["GroundAerModel", "GnssPositionModel", "GnssVelocityModel"]
