# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Simulators that write flights (CSV contract), matching rig files and truth."""

from __future__ import annotations

from fgnav.sim.paper import PaperScenario, SimulatedFlight, simulate_paper_flight, write_simulation

__all__ = ["PaperScenario", "SimulatedFlight", "simulate_paper_flight", "write_simulation"]
