# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""``fgnav simulate`` sub-commands that generate calibration data sets (see fgnav.sim.calib_data)."""

from __future__ import annotations

import click

SIM_COMMANDS: list[click.Command] = []
"""Commands attached to the ``fgnav simulate`` group."""
