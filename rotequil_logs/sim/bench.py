"""A bench motor test: the data the calibration is fitted from, with its truth.

The paper calibrates each vehicle's current sensor by powering it from a bench supply and
running a motor-test script at several thrust levels: the autopilot logs the current its sensor
reports, the supply logs the true current, and a linear fit maps one onto the other; the idle
power (motors stopped) is measured the same way. :func:`simulate_bench` simulates that test for
one vehicle:

* the motors are stepped through ``levels_frac`` of the hover thrust, each held for
  ``plateau_s``, with ``idle_s`` of motors stopped between plateaus and at both ends; the
  rotors follow each step with a first-order lag;
* the vehicle draws ``P = P_idle + P_ad(T) / η`` (the same power train as in flight) through
  leads of resistance ``lead_resistance_ohm`` from a constant-voltage supply;
* the autopilot logs (ULog, 10 Hz) the voltage at the vehicle and its sensor's *reported* current
  (``true = slope · reported + offset``, the vehicle's :class:`~rotequil_logs.sim.powertrain.CurrentSensor`);
* the supply's PC logs (``psu_rate_hz``, slightly irregular) the terminal voltage and the true
  current in the korad-logger layout (``# Timestamp[s] Voltage[V] Current[A]``, Unix epoch
  seconds, V to 10 mV and A to 1 mA; one of the layouts in ``../shared/bench_csv``), starting
  ``clock_offset_s`` after the log on a PC clock that is ``psu_clock_error_s`` off UTC.

Clock convention (the calibration package's): ``log_t_s = psu_t_s + clock_offset_s``, where
``psu_t_s`` counts from the CSV's first row.

Examples
--------
>>> from rotequil_logs.sim.powertrain import default_vehicles
>>> bench = simulate_bench(default_vehicles()[0], seed=1)
>>> len(bench.plateaus), bench.truth_dict()["calibration"]["slope"]
(5, 0.94)
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import __version__
from ..atomic import write_bytes_atomic
from ..errors import ModelDomainError
from ..model.params import SystemParams
from .flight import DEFAULT_START_UTC, time_weighted_mean
from .powertrain import VehicleHardware

FloatArray = npt.NDArray[np.float64]

__all__ = ["BENCH_TRUTH_SCHEMA", "BenchResult", "BenchSim", "BenchTest", "simulate_bench", "write_bench"]

#: Identifies the layout of a bench ``truth.json``.
BENCH_TRUTH_SCHEMA = "rotequil-logs/sim-bench-truth/1"
_SIM_RATE_HZ = 100.0


@dataclass(frozen=True, slots=True)
class BenchTest:
    """The motor-test script and the bench.

    Attributes
    ----------
    levels_frac : tuple of float
        Thrust levels as fractions of the hover thrust (m_q + m_p / 2) g.
    plateau_s : float
        Time at each level (s).
    idle_s : float
        Motors stopped between levels (s).
    lead_idle_s, tail_idle_s : float
        Motors stopped before the first and after the last level (s).
    rotor_time_constant_s : float
        First-order lag of the rotors after a step (s).
    supply_voltage_v : float
        Set voltage of the constant-voltage supply (V).
    supply_drop_v_per_a : float
        Drop of the supply's terminal voltage with current (V/A).
    lead_resistance_ohm : float
        Leads and connectors between supply and vehicle (Ω).
    max_thrust_n : float
        Thrust at a motor command of 1 (N), for the logged command.
    psu_rate_hz : float
        Mean logging rate of the supply (Hz).
    psu_current_noise_a, psu_voltage_noise_v : float
        White noise of the supply's readings (A, V) before rounding.
    psu_current_limit_a : float
        The supply's current rating (A): levels that would exceed it are refused.
    """

    levels_frac: tuple[float, ...] = (0.2, 0.45, 0.7, 0.95, 1.2)  # up to above a static hover at 60 deg
    plateau_s: float = 8.0
    idle_s: float = 5.0
    lead_idle_s: float = 6.0
    tail_idle_s: float = 6.0
    rotor_time_constant_s: float = 0.35
    supply_voltage_v: float = 16.0
    supply_drop_v_per_a: float = 0.0015
    lead_resistance_ohm: float = 0.03
    max_thrust_n: float = 22.0
    psu_rate_hz: float = 2.0
    psu_current_noise_a: float = 0.002
    psu_voltage_noise_v: float = 0.003
    psu_current_limit_a: float = 10.2  # a 30 V / 10 A supply (Korad KA3010P, same logger)

    @property
    def duration_s(self) -> float:
        """Length of the test (s)."""
        n = len(self.levels_frac)
        return self.lead_idle_s + n * self.plateau_s + (n - 1) * self.idle_s + self.tail_idle_s

    def command_frac(self, t_s: FloatArray) -> FloatArray:
        """The commanded level (fraction of hover thrust) at times ``t_s`` of the test."""
        out = np.zeros_like(t_s)
        for j, level in enumerate(self.levels_frac):
            a = self.lead_idle_s + j * (self.plateau_s + self.idle_s)
            out[(t_s >= a) & (t_s < a + self.plateau_s)] = level
        return out


@dataclass(frozen=True)
class BenchSim:
    """One simulated bench test.

    Attributes
    ----------
    vehicle : VehicleHardware
        The vehicle on the bench (its current sensor is the calibration truth).
    system : SystemParams
        Masses and rotors (the hover thrust the levels refer to).
    test : BenchTest
        The script and the bench.
    t_s : numpy.ndarray
        Simulation grid on the bench log's clock (s since its first sample), 100 Hz.
    thrust_n, current_a, vehicle_voltage_v, supply_voltage_v : numpy.ndarray
        Rotor thrust (N), true current (A), voltage at the vehicle and at the supply (V).
    log_t_s, log_voltage_v, log_current_a : numpy.ndarray
        What the autopilot logs: times (s), measured voltage (V), reported current (A).
    psu_t_s, psu_voltage_v, psu_current_a : numpy.ndarray
        What the supply logs, times on the *log's* clock (s), as written (rounded).
    clock_offset_s : float
        ``log_t_s = psu_t_s + clock_offset_s`` with ``psu_t_s`` from the CSV's first row (s).
    psu_clock_error_s : float
        The supply PC's clock minus UTC (s).
    start_utc : datetime
        UTC of the bench log's first sample.
    boot_time_s : float
        The autopilot's time since boot at the log's first sample (s).
    seed : int
        Noise seed.
    """

    vehicle: VehicleHardware
    system: SystemParams
    test: BenchTest
    t_s: FloatArray
    thrust_n: FloatArray
    current_a: FloatArray
    vehicle_voltage_v: FloatArray
    supply_voltage_v: FloatArray
    log_t_s: FloatArray
    log_voltage_v: FloatArray
    log_current_a: FloatArray
    psu_t_s: FloatArray
    psu_voltage_v: FloatArray
    psu_current_a: FloatArray
    clock_offset_s: float
    psu_clock_error_s: float
    start_utc: datetime
    boot_time_s: float
    seed: int

    @property
    def hover_thrust_n(self) -> float:
        """The thrust the levels refer to, (m_q + m_p / 2) g (N)."""
        s = self.system
        return (s.quad_mass_kg + s.payload_mass_kg / 2.0) * s.g_m_s2

    @property
    def plateaus(self) -> list[dict[str, float]]:
        """Each level: command span and its steady part on the log clock, true and reported current."""
        test = self.test
        out = []
        sensor = self.vehicle.current_sensor
        for j, level in enumerate(test.levels_frac):
            a = test.lead_idle_s + j * (test.plateau_s + test.idle_s)
            b = a + test.plateau_s
            steady = a + 5.0 * test.rotor_time_constant_s
            m = (self.t_s >= steady) & (self.t_s <= b)
            true = time_weighted_mean(self.t_s[m], self.current_a[m])
            out.append(
                {
                    "level_frac": float(level),
                    "thrust_n": float(level * self.hover_thrust_n),
                    "start_s": float(a),
                    "steady_start_s": float(steady),
                    "end_s": float(b),
                    "true_current_a": true,
                    "reported_current_a": (true - sensor.offset_a) / sensor.slope,
                }
            )
        return out

    @property
    def idle_periods(self) -> list[dict[str, float]]:
        """Spans with the motors stopped (log clock, s)."""
        test = self.test
        spans = [(0.0, test.lead_idle_s)]
        for j in range(len(test.levels_frac) - 1):
            a = test.lead_idle_s + j * (test.plateau_s + test.idle_s) + test.plateau_s
            spans.append((a, a + test.idle_s))
        spans.append((test.duration_s - test.tail_idle_s, test.duration_s))
        return [{"start_s": a, "end_s": b} for a, b in spans]

    def truth_dict(self, *, log: str | None = None, psu_csv: str | None = None) -> dict[str, Any]:
        """The bench truth as a JSON-ready dict (see the module docstring for the clocks)."""
        s = self.vehicle.current_sensor
        pt = self.vehicle.powertrain
        return {
            "schema": BENCH_TRUTH_SCHEMA,
            "generator": {"package": "rotequil-logs", "version": __version__, "seed": self.seed},
            "vehicle": self.vehicle.name,
            "log": log,
            "psu_csv": psu_csv,
            "psu_layout": "korad-logger (derf/korad-logger --save): '#' header, whitespace, Unix epoch s",
            "calibration": {
                "slope": s.slope,
                "offset_a": s.offset_a,
                "noise_a": s.noise_a,
                "relation": "true_current_a = slope * reported_current_a + offset_a",
            },
            "idle_power_w": pt.idle_power_w,
            "idle_power_note": (
                "power of flight controller and ESCs at the vehicle with the motors stopped; the "
                "supply sees it plus the lead loss I^2 R (under 10 mW at idle)"
            ),
            "clock_offset_s": self.clock_offset_s,
            "clock_convention": "log_t_s = psu_t_s + clock_offset_s; psu_t_s from the CSV's first row",
            "psu_clock_error_s": self.psu_clock_error_s,
            "start_utc": self.start_utc.isoformat(timespec="microseconds"),
            "log_duration_s": float(self.log_t_s[-1] - self.log_t_s[0]),
            "psu_rows": int(self.psu_t_s.size),
            "psu_rate_hz": self.test.psu_rate_hz,
            "supply_voltage_v": self.test.supply_voltage_v,
            "lead_resistance_ohm": self.test.lead_resistance_ohm,
            "efficiency": pt.efficiency,
            "plateaus": self.plateaus,
            "idle_periods": self.idle_periods,
            "n_plateaus": len(self.test.levels_frac),
        }


def simulate_bench(
    vehicle: VehicleHardware,
    *,
    system: SystemParams | None = None,
    test: BenchTest | None = None,
    seed: int = 1,
    clock_offset_s: float | None = None,
    start_utc: datetime | None = None,
) -> BenchSim:
    """Simulate the bench motor test of one vehicle.

    Parameters
    ----------
    vehicle : VehicleHardware
        The vehicle: power train (idle power, efficiency) and current sensor.
    system : SystemParams, optional
        Masses and rotors; the paper's vehicle by default.
    test : BenchTest, optional
        Script and bench; the defaults by default.
    seed : int, optional
        Noise seed.
    clock_offset_s : float, optional
        ``log_t_s = psu_t_s + clock_offset_s``; default drawn from the seed, 2–6 s either way.
    start_utc : datetime, optional
        UTC of the bench log's first sample.

    Returns
    -------
    BenchSim

    Raises
    ------
    ModelDomainError
        If a level would draw more than the supply's current limit.
    """
    s = system or SystemParams()
    tb = test or BenchTest()
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    dt = 1.0 / _SIM_RATE_HZ
    t = np.round(np.arange(0.0, tb.duration_s + dt / 2, dt), 9)
    hover = (s.quad_mass_kg + s.payload_mass_kg / 2.0) * s.g_m_s2
    cmd = tb.command_frac(t) * hover
    a = 1.0 - math.exp(-dt / tb.rotor_time_constant_s)
    thrust = np.empty_like(cmd)
    acc = 0.0
    for k, c in enumerate(cmd):
        thrust[k] = acc
        acc += a * (c - acc)
    pt = vehicle.powertrain
    power = pt.idle_power_w + pt.propulsion_power_w(thrust, 0.0, s)
    # (V_s - (R_lead + r_s) I) I = P at the vehicle
    r = tb.lead_resistance_ohm + tb.supply_drop_v_per_a
    disc = tb.supply_voltage_v**2 - 4.0 * r * power
    if np.any(disc < 0.0):  # pragma: no cover - far outside the defaults
        raise ModelDomainError(
            "the bench supply cannot deliver the motor test's power; raise supply_voltage_v"
        )
    current = (tb.supply_voltage_v - np.sqrt(disc)) / (2.0 * r)
    if current.max() > tb.psu_current_limit_a:
        raise ModelDomainError(
            f"the motor test draws {current.max():.2f} A, above the supply's {tb.psu_current_limit_a:g} A "
            "rating; lower the top level in levels_frac"
        )
    v_supply = tb.supply_voltage_v - tb.supply_drop_v_per_a * current
    v_vehicle = v_supply - tb.lead_resistance_ohm * current

    # the autopilot's log, 10 Hz on the grid
    step = round(_SIM_RATE_HZ / vehicle.battery_rate_hz)
    lt = t[::step]
    log_v = vehicle.voltage_sensor.measured_v(v_vehicle[::step], rng)
    log_i = vehicle.current_sensor.reported_a(current[::step], rng)

    # the supply's log: starts clock_offset_s after the bench log, slightly irregular
    if clock_offset_s is None:
        offset = float(rng.choice([-1.0, 1.0]) * rng.uniform(2.0, 6.0))
    else:
        offset = float(clock_offset_s)
    period = 1.0 / tb.psu_rate_hz
    n_rows = int((tb.duration_s + 3.0 - offset) / period)  # the supply logs until 3 s after the test
    pt_log = offset + np.arange(n_rows) * period + rng.uniform(-0.04, 0.04, n_rows) * period
    pt_log[0] = offset
    pt_in = np.clip(pt_log, t[0], t[-1])  # outside the log the motors are stopped: idle current
    psu_i = np.interp(pt_in, t, current) + rng.normal(0.0, tb.psu_current_noise_a, n_rows)
    psu_v = np.interp(pt_in, t, v_supply) + rng.normal(0.0, tb.psu_voltage_noise_v, n_rows)
    psu_i = np.round(psu_i, 3)
    psu_v = np.round(psu_v, 2)

    utc0 = start_utc or DEFAULT_START_UTC - timedelta(hours=2)
    return BenchSim(
        vehicle=vehicle,
        system=s,
        test=tb,
        t_s=t,
        thrust_n=thrust,
        current_a=current,
        vehicle_voltage_v=v_vehicle,
        supply_voltage_v=v_supply,
        log_t_s=lt,
        log_voltage_v=log_v,
        log_current_a=log_i,
        psu_t_s=pt_log,
        psu_voltage_v=psu_v,
        psu_current_a=psu_i,
        clock_offset_s=offset,
        psu_clock_error_s=float(rng.uniform(-3.0, 3.0)),
        start_utc=utc0,
        boot_time_s=float(rng.uniform(20.0, 90.0)),
        seed=seed,
    )


@dataclass(frozen=True, slots=True)
class BenchResult:
    """The files :func:`write_bench` wrote.

    Attributes
    ----------
    log_path : pathlib.Path
        The bench ULog.
    csv_path : pathlib.Path
        The supply's CSV.
    truth_path : pathlib.Path
        ``truth.json``.
    """

    log_path: Path
    csv_path: Path
    truth_path: Path


def _psu_csv_text(bench: BenchSim) -> str:
    epoch0 = bench.start_utc.timestamp() + bench.clock_offset_s + bench.psu_clock_error_s
    lines = [
        "# Device: KORADKA3010PV2.0",
        "# Vmax: 16.00",
        f"# Imax: {bench.test.psu_current_limit_a:.3f}",
        "# Timestamp[s] Voltage[V] Current[A]",
    ]
    t_rel = bench.psu_t_s - bench.psu_t_s[0]
    for tr, v, i in zip(t_rel, bench.psu_voltage_v, bench.psu_current_a, strict=True):
        lines.append(f"{epoch0 + tr:.3f} {v:5.2f} {i:5.3f}")
    return "\n".join(lines) + "\n"


def _bench_topics(bench: BenchSim) -> dict[str, Any]:
    f32 = np.float32
    boot = bench.boot_time_s

    def us(times: FloatArray) -> npt.NDArray[np.uint64]:
        return np.round((boot + times) * 1e6).astype(np.uint64)

    lt = bench.log_t_s
    step = max(1, round(float(lt[1] - lt[0]) * _SIM_RATE_HZ)) if lt.size > 1 else 1
    thrust = bench.thrust_n[::step][: lt.size]
    cmd = bench.test.command_frac(lt) * bench.hover_thrust_n / bench.test.max_thrust_n
    rotors = bench.system.rotors
    omega = bench.vehicle.powertrain.rotor_speed_rad_s(thrust, rotors)
    rpm = np.round(omega * 60.0 / (2.0 * np.pi)).astype(np.int32)
    mah = np.concatenate(
        [[0.0], np.cumsum(0.5 * (bench.log_current_a[1:] + bench.log_current_a[:-1]) * np.diff(lt))]
    )
    tg = lt[:: max(1, round(1.0 / float(lt[1] - lt[0])))] if lt.size > 1 else lt
    utc0_us = round(bench.start_utc.timestamp() * 1e6)
    return {
        "battery_status": {
            "timestamp": us(lt),
            "connected": np.ones(lt.size, np.bool_),
            "voltage_v": bench.log_voltage_v.astype(f32),
            "current_a": bench.log_current_a.astype(f32),
            "discharged_mah": (mah / 3.6).astype(f32),
            "remaining": np.ones(lt.size, f32),
        },
        "actuator_motors": {
            "timestamp": us(lt),
            **{f"control[{j}]": cmd.astype(f32) for j in range(rotors)},
        },
        "esc_status": {
            "timestamp": us(lt),
            "esc_count": np.full(lt.size, rotors, np.uint8),
            **{f"esc[{j}].esc_rpm": rpm for j in range(rotors)},
        },
        "vehicle_status": {
            "timestamp": us(lt),
            "arming_state": np.ones(lt.size, np.uint8),  # the motor test runs disarmed (STANDBY)
            "nav_state": np.full(lt.size, 2, np.uint8),
        },
        "sensor_gps": {
            "timestamp": us(tg),
            "time_utc_usec": (utc0_us + np.round(tg * 1e6)).astype(np.uint64),
            "fix_type": np.full(tg.size, 3, np.uint8),
        },
    }


def write_bench(bench: BenchSim, out_dir: str | os.PathLike[str], *, stem: str | None = None) -> BenchResult:
    """Write the bench ULog, the supply CSV and ``truth.json`` into ``out_dir``.

    Parameters
    ----------
    bench : BenchSim
        The simulated test.
    out_dir : path-like
        Output directory (created if missing); files of the same names are replaced.
    stem : str, optional
        File-name stem; default the vehicle name (``quad1_bench.ulg``, ``quad1_psu.csv``).

    Returns
    -------
    BenchResult
    """
    from .export import write_json_atomic
    from .ulog_writer import LoggedText, write_ulog

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = stem or bench.vehicle.name
    boot_us = round(bench.boot_time_s * 1e6)
    messages = [LoggedText(boot_us + 500_000, "[commander] Motor test started (actuator_test)")]
    log_path = write_ulog(
        out / f"{base}_bench.ulg",
        _bench_topics(bench),
        start_timestamp_us=boot_us,
        parameters={"BAT1_N_CELLS": 4, "SYS_AUTOSTART": 4001},
        info={"sys_name": "PX4", "ver_hw": "ROTEQUIL_SIM", "sys_uuid": bench.vehicle.name},
        messages=messages,
    )
    csv_path = out / f"{base}_psu.csv"
    write_bytes_atomic(csv_path, _psu_csv_text(bench).encode("ascii"))
    truth = bench.truth_dict(log=log_path.name, psu_csv=csv_path.name)
    truth_path = write_json_atomic(out / "truth.json", truth)
    return BenchResult(log_path, csv_path, truth_path)
