# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Calibration procedures (paper section 2.1) that write the sensor rig file."""
