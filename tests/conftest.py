# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Shared fixtures: seeded rng, the shared real-data folder, small simulated flights."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data folder {SHARED_DATA} is absent")
    return SHARED_DATA


@pytest.fixture(scope="session")
def short_sim():  # type: ignore[no-untyped-def]
    """A 150 s paper-style flight with all sensors (seed 7)."""
    from fgnav.sim.paper import PaperScenario, simulate_paper_flight

    return simulate_paper_flight(PaperScenario(seed=7, duration_s=150.0))
