# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""gtsam factor builders for the measurement models."""
