"""The shared reader contract on a Crazyflie uSD log written here (stock-firmware variable names).

A uSD log has one periodic record (``fixedFrequency``) for every logged variable, so the known
flight is written at its battery rate (5 Hz): positions and attitude are checked at their own
sample times, the battery sample for sample. Battery data come from the ACS37800 current-sensing
deck (``asc37800.v`` in V, ``asc37800.i`` in A, positive on discharge).
"""

from __future__ import annotations

from pathlib import Path

from .contract import ReaderContract
from .known_flight import KNOWN
from .test_crazyflie import write_usd

STOCK_VARS = [
    ("stateEstimate.x", "f"),
    ("stateEstimate.y", "f"),
    ("stateEstimate.z", "f"),
    ("stateEstimate.vx", "f"),
    ("stateEstimate.vy", "f"),
    ("stateEstimate.vz", "f"),
    ("stateEstimate.qw", "f"),
    ("stateEstimate.qx", "f"),
    ("stateEstimate.qy", "f"),
    ("stateEstimate.qz", "f"),
    ("asc37800.v", "f"),
    ("asc37800.i", "f"),
]


def write_known_usd(path: Path) -> Path:
    """KNOWN as the uSD deck logs it: ENU world / FLU body already, v2 timestamps in us since boot."""
    t = KNOWN.t_battery_s
    pos = KNOWN.position_enu_m(t)
    vel = KNOWN.velocity_enu_m_s(t)
    q = KNOWN.q_enu_flu(t)
    v, i = KNOWN.voltage_v(t), KNOWN.current_a(t)
    records = [
        (
            0xFFFF,
            KNOWN.t0_us + round(t[k] * 1e6),
            [*pos[k], *vel[k], *q[k], v[k], i[k]],
        )
        for k in range(t.size)
    ]
    return write_usd(path, [(0xFFFF, "fixedFrequency", STOCK_VARS)], records)


class TestCrazyflieContract(ReaderContract):
    format_name = "crazyflie"
    time_tol_s = 1e-6

    def write_known(self, directory: Path) -> Path:
        return write_known_usd(directory / "cf1_01")
