# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Simulators that write data sets with their truth."""

from __future__ import annotations
