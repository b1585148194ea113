# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Variable keys (gtsam symbol shorthand): X pose, V velocity, B IMU bias, L lever arm, G GNSS
Gauss-Markov error.
"""

from __future__ import annotations

from gtsam.symbol_shorthand import B, G, L, V, X

__all__ = ["X", "V", "B", "L", "G"]
