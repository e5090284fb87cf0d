"""Synthetic bench tests with known truth: a motor test logged by the vehicle and by a supply.

The true current steps through ``levels`` with first-order transitions; the
vehicle reports ``(true − offset) / slope`` (so ``true = slope × reported +
offset``) plus noise, optionally curved or with one glitched plateau; the
supply samples the true current on its own clock, where
``log_time = psu_time + clock_offset_s``.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, replace
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np
import numpy.typing as npt

from rotequil_logs.sim.ulog_writer import write_ulog

FloatArray = npt.NDArray[np.float64]

LEVELS = (0.4, 1.5, 3.0, 5.0, 7.5, 10.0)


@dataclass(frozen=True)
class BenchTruth:
    """What the synthetic bench test really was."""

    slope: float = 0.95
    offset_a: float = 0.2
    clock_offset_s: float = 7.3
    supply_v: float = 16.0
    lead_ohm: float = 0.002
    levels: tuple[float, ...] = LEVELS
    hold_s: float = 8.0
    idle_s: float = 14.0
    tau_s: float = 0.35
    log_rate_hz: float = 20.0
    psu_rate_hz: float = 1.0
    log_noise_a: float = 0.03
    psu_noise_a: float = 0.005
    psu_noise_v: float = 0.002
    quadratic_per_a: float = 0.0
    knee_a: float = 0.0
    outlier: tuple[int, float] | None = None
    plateau_bias_a: tuple[float, ...] = ()
    seed: int = 0

    @property
    def edges_s(self) -> FloatArray:
        """Log times where a new level starts (idle, levels..., idle)."""
        n = len(self.levels)
        return self.idle_s + self.hold_s * np.arange(n + 1, dtype=np.float64)

    @property
    def duration_s(self) -> float:
        """Length of the bench log, s."""
        return float(self.edges_s[-1] + self.idle_s)

    @property
    def idle_power_w(self) -> float:
        """Supply V·I with the motors stopped, W."""
        i = self.levels[0]
        return (self.supply_v - self.lead_ohm * i) * i

    def true_current(self, t_log: FloatArray) -> FloatArray:
        """True current at log times, A."""
        seq = (self.levels[0], *self.levels[1:], self.levels[0])
        y = np.full(t_log.shape, seq[0], dtype=np.float64)
        for k, edge in enumerate(self.edges_s[: len(seq) - 1]):
            step = seq[k + 1] - seq[k]
            y += step * np.where(
                t_log >= edge, 1.0 - np.exp(-np.clip(t_log - edge, 0, None) / self.tau_s), 0.0
            )
        return y

    def plateau_index(self, t_log: FloatArray) -> npt.NDArray[np.int64]:
        """Which level segment each time is in (0 = leading idle)."""
        return np.searchsorted(self.edges_s, t_log, side="right").astype(np.int64)


@dataclass(frozen=True)
class BenchData:
    """Arrays of one synthetic bench test."""

    truth: BenchTruth
    log_t_s: FloatArray
    log_current_a: FloatArray
    log_voltage_v: FloatArray
    psu_t_s: FloatArray
    psu_current_a: FloatArray
    psu_voltage_v: FloatArray


def make_bench(truth: BenchTruth) -> BenchData:
    """Sample a bench test."""
    rng = np.random.default_rng(truth.seed)
    t_log = np.arange(0.0, truth.duration_s, 1.0 / truth.log_rate_hz)
    true_log = truth.true_current(t_log)
    reported = (true_log - truth.offset_a) / truth.slope
    if truth.quadratic_per_a:
        # amps-per-volt rising with current above the knee: the sensor under-reads at high current
        reported = reported - truth.quadratic_per_a * np.clip(reported - truth.knee_a, 0.0, None) ** 2
    if truth.outlier is not None:
        seg, bias = truth.outlier
        reported = reported + np.where(truth.plateau_index(t_log) == seg, bias, 0.0)
    if truth.plateau_bias_a:
        seg_index = truth.plateau_index(t_log)
        for seg, bias in enumerate(truth.plateau_bias_a):
            reported = reported + np.where(seg_index == seg, bias, 0.0)
    reported = reported + rng.normal(0.0, truth.log_noise_a, t_log.size)
    log_v = truth.supply_v - 0.025 * true_log + rng.normal(0.0, 0.01, t_log.size)
    # the supply logs on its own clock: its row at psu_t happened at log time psu_t + clock_offset_s
    psu_t = np.arange(0.0, truth.duration_s + 1.0, 1.0 / truth.psu_rate_hz)
    psu_t = psu_t + rng.uniform(0.0, 0.02, psu_t.size)
    psu_t.sort()
    at_log = psu_t + truth.clock_offset_s
    true_psu = truth.true_current(at_log)
    psu_i = true_psu + rng.normal(0.0, truth.psu_noise_a, psu_t.size)
    psu_v = truth.supply_v - truth.lead_ohm * true_psu + rng.normal(0.0, truth.psu_noise_v, psu_t.size)
    psu_t = psu_t - psu_t[0]  # a CSV's time starts at its first row
    shift = float(at_log[0] - truth.clock_offset_s)  # the first row's own time
    return BenchData(
        truth=replace(truth, clock_offset_s=truth.clock_offset_s + shift),
        log_t_s=t_log,
        log_current_a=reported,
        log_voltage_v=log_v,
        psu_t_s=psu_t,
        psu_current_a=psu_i,
        psu_voltage_v=psu_v,
    )


def write_bench_ulog(
    path: Path,
    data: BenchData,
    *,
    parameters: dict[str, float | int] | None = None,
    armed_from_s: float | None = None,
) -> Path:
    """Write the bench log as a PX4 ULog (battery_status, and vehicle_status when armed_from_s is given)."""
    t0_us = 10_000_000
    us = (t0_us + np.round(data.log_t_s * 1e6)).astype(np.uint64)
    n = us.size
    topics: dict[str, dict[str, npt.ArrayLike]] = {
        "battery_status": {
            "timestamp": us,
            "voltage_v": data.log_voltage_v.astype(np.float32),
            "current_a": data.log_current_a.astype(np.float32),
            "discharged_mah": np.zeros(n, np.float32),
            "remaining": np.full(n, 0.9, np.float32),
        }
    }
    if armed_from_s is not None:
        ts = np.arange(0.0, data.truth.duration_s, 0.5)
        state = np.where((ts >= armed_from_s) & (ts < data.truth.edges_s[-1] + 0.5), 2, 1).astype(np.uint8)
        topics["vehicle_status"] = {
            "timestamp": (t0_us + np.round(ts * 1e6)).astype(np.uint64),
            "arming_state": state,
        }
    params: dict[str, float | int] = {"BAT1_A_PER_V": 36.367515563964844, "BAT1_I_FILT": 0.0}
    params.update(parameters or {})
    return write_ulog(path, topics, parameters=params, start_timestamp_us=t0_us)


def write_psu_csv(path: Path, data: BenchData, *, layout: str = "plain") -> Path:
    """Write the supply's trace as a CSV.

    Layouts: ``plain`` (``Time (s),Voltage (V),Current (A)``), ``ma`` (current
    in mA as ``current_mA``, voltage in mV), ``iso`` (ISO date-times with
    microseconds), ``nocurrent`` (no current column at all).
    """
    rows: list[list[str]]
    if layout == "plain":
        header = ["Time (s)", "Voltage (V)", "Current (A)"]
        rows = [
            [f"{t:.4f}", f"{v:.5f}", f"{i:.5f}"]
            for t, v, i in zip(data.psu_t_s, data.psu_voltage_v, data.psu_current_a, strict=True)
        ]
    elif layout == "ma":
        header = ["time_s", "voltage_mV", "current_mA"]
        rows = [
            [f"{t:.4f}", f"{1000 * v:.2f}", f"{1000 * i:.2f}"]
            for t, v, i in zip(data.psu_t_s, data.psu_voltage_v, data.psu_current_a, strict=True)
        ]
    elif layout == "iso":
        start = datetime(2025, 3, 5, 14, 7, 31, 250000)
        header = ["Timestamp", "CH1 Voltage(V)", "CH1 Current(A)", "CH2 Voltage(V)", "CH2 Current(A)"]
        rows = [
            [(start + timedelta(seconds=float(t))).isoformat(), f"{v:.4f}", f"{i:.4f}", "0.0000", "0.0000"]
            for t, v, i in zip(data.psu_t_s, data.psu_voltage_v, data.psu_current_a, strict=True)
        ]
    elif layout == "nocurrent":
        header = ["Time (s)", "Voltage (V)", "Thrust (gf)", "Mode"]
        rows = [
            [f"{t:.4f}", f"{v:.5f}", "12.5", "CV"]
            for t, v in zip(data.psu_t_s, data.psu_voltage_v, strict=True)
        ]
    else:  # pragma: no cover - test helper misuse
        raise ValueError(layout)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path
