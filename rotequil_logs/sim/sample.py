"""The bundled sample data: small PX4 ULogs of a hover flight with known truth.

A stand-in until the full simulator writes realistic campaigns: a 60 s flight
(ground idle, take-off, hover, landing, idle) with a battery, four ESCs,
attitude, position, arming and land detection in PX4 conventions (NED/FRD),
plus ``truth.json`` with what a reader must recover.

Regenerate with ``python -m rotequil_logs.sim.sample sample_data``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .ulog_writer import LoggedText, write_ulog

__all__ = ["hover_flight", "write_sample_data"]

_BOOT_US = 12_000_000
_UTC_START_US = 1_767_225_600_000_000  # 2026-01-01T00:00:00Z


def hover_flight(
    *, seed: int = 1, duration_s: float = 60.0
) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, Any]]:
    """Topics of one hover flight and its truth.

    Parameters
    ----------
    seed : int
        Noise seed.
    duration_s : float
        Flight length, s.

    Returns
    -------
    (topics, truth)
        ``write_ulog`` topics (PX4 names and frames) and a JSON-ready truth.
    """
    rng = np.random.default_rng(seed)
    f32 = np.float32

    def us(t: np.ndarray) -> np.ndarray:
        return (_BOOT_US + np.round(t * 1e6)).astype(np.uint64)

    t_takeoff, t_hover, t_land, t_down = 8.0, 11.0, 48.0, 51.0
    hover_alt_m = 1.5

    def altitude(t: np.ndarray) -> np.ndarray:
        up = np.clip((t - t_takeoff) / (t_hover - t_takeoff), 0, 1)
        down = np.clip((t - t_land) / (t_down - t_land), 0, 1)
        return hover_alt_m * (up - down)

    def airborne(t: np.ndarray) -> np.ndarray:
        return (t >= t_takeoff) & (t < t_down)

    # battery, 10 Hz
    tb = np.arange(0.0, duration_s, 0.1)
    idle_a, hover_a = 0.62, 9.4
    current = np.where(airborne(tb), hover_a, idle_a) + rng.normal(0, 0.08, tb.size)
    charge_c = np.concatenate(([0.0], np.cumsum(0.5 * (current[1:] + current[:-1]) * np.diff(tb))))
    voltage = 16.6 - 0.0004 * charge_c - 0.025 * current + rng.normal(0, 0.01, tb.size)

    # attitude and position, 50 Hz / 10 Hz
    ta = np.arange(0.0, duration_s, 0.02)
    yaw_ned = np.radians(20.0)
    roll = np.where(airborne(ta), np.radians(2.0) * np.sin(1.3 * ta), 0.0)
    pitch = np.where(airborne(ta), np.radians(1.5) * np.sin(0.7 * ta + 1.0), 0.0)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw_ned / 2), np.sin(yaw_ned / 2)
    q = np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )
    tp = np.arange(0.0, duration_s, 0.1)
    alt = altitude(tp)
    valt = np.gradient(alt, tp)
    north = 0.05 * np.sin(0.2 * tp)
    east = 0.04 * np.cos(0.25 * tp) - 0.04

    armed = (tp >= 5.0) & (tp < 54.0)
    te = np.arange(0.0, duration_s, 0.2)
    esc_i = np.where(airborne(te), hover_a / 4, 0.1) + rng.normal(0, 0.03, (4, te.size))
    rpm = np.where(airborne(te), 5200.0, np.where((te >= 5.0) & (te < 54.0), 1100.0, 0.0))

    topics: dict[str, dict[str, np.ndarray]] = {
        "battery_status": {
            "timestamp": us(tb),
            "voltage_v": voltage.astype(f32),
            "current_a": current.astype(f32),
            "discharged_mah": (charge_c / 3.6).astype(f32),
            "remaining": (1.0 - charge_c / 3.6 / 5000.0).astype(f32),
            "connected": np.ones(tb.size, np.bool_),
        },
        "esc_status": {
            "timestamp": us(te),
            "esc_count": np.full(te.size, 4, np.uint8),
            **{f"esc[{k}].esc_current": esc_i[k].astype(f32) for k in range(4)},
            **{f"esc[{k}].esc_voltage": np.interp(te, tb, voltage).astype(f32) for k in range(4)},
            **{f"esc[{k}].esc_rpm": rpm.astype(np.int32) for k in range(4)},
        },
        "vehicle_attitude": {"timestamp": us(ta), **{f"q[{i}]": q[:, i].astype(f32) for i in range(4)}},
        "vehicle_local_position": {
            "timestamp": us(tp),
            "x": north.astype(f32),
            "y": east.astype(f32),
            "z": (-alt).astype(f32),
            "vx": np.gradient(north, tp).astype(f32),
            "vy": np.gradient(east, tp).astype(f32),
            "vz": (-valt).astype(f32),
        },
        "vehicle_status": {
            "timestamp": us(tp),
            "arming_state": np.where(armed, 2, 1).astype(np.uint8),
            "nav_state": np.full(tp.size, 2, np.uint8),
        },
        "vehicle_land_detected": {"timestamp": us(tp), "landed": ~airborne(tp)},
        "vehicle_thrust_setpoint": {
            "timestamp": us(ta),
            "xyz[0]": np.zeros(ta.size, f32),
            "xyz[1]": np.zeros(ta.size, f32),
            "xyz[2]": np.where(airborne(ta), -0.48, 0.0).astype(f32),
        },
        "sensor_gps": {
            "timestamp": us(tb[::10]),
            "time_utc_usec": (_UTC_START_US + np.round(tb[::10] * 1e6)).astype(np.uint64),
        },
    }
    truth = {
        "duration_s": float(ta[-1]),
        "start_utc": "2026-01-01T00:00:00+00:00",
        "phases_s": {
            "takeoff": [t_takeoff, t_hover],
            "hover": [t_hover, t_land],
            "landing": [t_land, t_down],
        },
        "hover_altitude_m": hover_alt_m,
        "battery": {
            "voltage_sample_mean_v": float(voltage.astype(f32).mean()),
            "current_sample_mean_a": float(current.astype(f32).mean()),
            "idle_current_a": idle_a,
            "hover_current_a": hover_a,
        },
        "heading_enu_deg": 90.0 - 20.0,
        "note": "PX4 conventions in the file (NED/FRD); truth in canonical ENU/FLU.",
    }
    return topics, truth


def write_sample_data(out_dir: str | Path) -> list[Path]:
    """Write the bundled sample logs and their truth files into ``out_dir``.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for vehicle, seed in (("quad1", 1), ("quad2", 2)):
        topics, truth = hover_flight(seed=seed)
        path = write_ulog(
            out / f"hover_{vehicle}.ulg",
            topics,
            start_timestamp_us=_BOOT_US,
            parameters={"BAT1_A_PER_V": 36.367515, "BAT1_V_DIV": 18.1, "BAT1_I_FILT": 0.0, "BAT1_N_CELLS": 4},
            info={"sys_name": "PX4", "ver_hw": "ROTEQUIL_SIM", "sys_uuid": vehicle},
            messages=[
                LoggedText(_BOOT_US + 5_000_000, "[commander] Armed by RC"),
                LoggedText(_BOOT_US + 8_000_000, "[commander] Takeoff detected"),
                LoggedText(_BOOT_US + 51_000_000, "[commander] Landing detected"),
                LoggedText(_BOOT_US + 54_000_000, "[commander] Disarmed by landing"),
            ],
        )
        truth_path = out / f"hover_{vehicle}.truth.json"
        truth_path.write_text(json.dumps({"vehicle": vehicle, **truth}, indent=2) + "\n", encoding="utf-8")
        written += [path, truth_path]
    return written


if __name__ == "__main__":  # pragma: no cover
    for p in write_sample_data(sys.argv[1] if len(sys.argv) > 1 else "sample_data"):
        print(p)
