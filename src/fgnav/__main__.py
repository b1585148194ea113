# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""``python -m fgnav`` runs the CLI."""

from fgnav.cli.main import cli

cli()
