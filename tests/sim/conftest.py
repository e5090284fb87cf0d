"""Shared simulated flights: each costs about a second of CPU, so the tests that only read one share it."""

from __future__ import annotations

from pathlib import Path

import pytest

from rotequil_logs.sim.export import ExportResult, export_flight
from rotequil_logs.sim.flight import FlightSim, simulate_flight
from rotequil_logs.sim.powertrain import MotionCapture


@pytest.fixture(scope="session")
def rotating_flight() -> FlightSim:
    """A short rotating flight at β = 45° with motion capture (default gusts and noise)."""
    return simulate_flight("rotating", 45.0, hover_s=8.0, seed=11, mocap=MotionCapture())


@pytest.fixture(scope="session")
def rotating_export(rotating_flight: FlightSim, tmp_path_factory: pytest.TempPathFactory) -> ExportResult:
    """``rotating_flight`` written as PX4 ULogs (and mocap, where a writer exists)."""
    out: Path = tmp_path_factory.mktemp("rot_b45")
    return export_flight(rotating_flight, out, format="ulog", mocap=True)
