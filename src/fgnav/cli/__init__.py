# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""The click command-line interface: a thin layer over the Python API."""
