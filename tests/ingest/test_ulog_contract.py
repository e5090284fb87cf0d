"""PX4 ULog against the shared ingest contract, with a ULog written by rotequil_logs.sim.ulog_writer."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rotequil_logs.sim.ulog_writer import write_ulog

from .contract import ReaderContract
from .known_flight import KNOWN


def write_known_ulog(path: Path) -> Path:
    """KNOWN in PX4 conventions: NED positions, FRD->NED quaternions, timestamps in us since boot."""
    t = KNOWN.t_s
    tb = KNOWN.t_battery_s
    us = (KNOWN.t0_us + np.round(t * 1e6)).astype(np.uint64)
    us_b = (KNOWN.t0_us + np.round(tb * 1e6)).astype(np.uint64)
    ned = KNOWN.position_ned_m(t)
    vned = KNOWN.velocity_ned_m_s(t)
    q = KNOWN.q_ned_frd(t)
    f32 = np.float32
    topics: dict[str, dict[str, np.ndarray]] = {
        "battery_status": {
            "timestamp": us_b,
            "voltage_v": KNOWN.voltage_v(tb).astype(f32),
            "current_a": KNOWN.current_a(tb).astype(f32),
            "discharged_mah": np.zeros(len(tb), f32),
            "remaining": np.ones(len(tb), f32),
        },
        "vehicle_local_position": {
            "timestamp": us,
            "x": ned[:, 0].astype(f32),
            "y": ned[:, 1].astype(f32),
            "z": ned[:, 2].astype(f32),
            "vx": vned[:, 0].astype(f32),
            "vy": vned[:, 1].astype(f32),
            "vz": vned[:, 2].astype(f32),
        },
        "vehicle_attitude": {"timestamp": us, **{f"q[{i}]": q[:, i].astype(f32) for i in range(4)}},
        "vehicle_status": {
            "timestamp": us,
            "arming_state": np.where((t > 2) & (t < 18), 2, 1).astype(np.uint8),
            "nav_state": np.full(len(t), 2, np.uint8),
        },
    }
    return write_ulog(path, topics, start_timestamp_us=KNOWN.t0_us, parameters={"BAT1_A_PER_V": 36.0})


class TestULogContract(ReaderContract):
    format_name = "ulog"

    def write_known(self, directory: Path) -> Path:
        return write_known_ulog(directory / "known.ulg")
