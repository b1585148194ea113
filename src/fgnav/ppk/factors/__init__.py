# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Factor builders for the measurement models: vectorized aiding blocks and noise models."""
