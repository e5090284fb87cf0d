"""Plausibility: every number a user sees is a measurement or says why not (each case a log built here)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from rotequil_logs.calibration import Calibration, apply_to_log, identity_calibration
from rotequil_logs.flight import battery_summary, flight_summary, primary_battery
from rotequil_logs.ingest import open_log
from rotequil_logs.plausibility import plausibility_warnings
from rotequil_logs.sim.ulog_writer import write_ulog
from rotequil_logs.streams import FlightLog, Provenance, Stream

REPO = Path(__file__).resolve().parents[1]
T = np.arange(0.0, 30.0, 0.1)  # 300 samples at 10 Hz
US = (1_000_000 + T * 1e6).astype(np.uint64)
RNG = np.random.default_rng(7)


def healthy_current() -> npt.NDArray[np.float32]:
    return np.asarray(5.0 + 0.2 * np.sin(T) + RNG.normal(0, 0.02, T.size), dtype=np.float32)


def battery_topic(voltage_v: Any, current_a: Any, **extra: Any) -> dict[str, Any]:
    return {
        "timestamp": US,
        "voltage_v": np.broadcast_to(np.asarray(voltage_v, np.float32), T.shape).copy(),
        "current_a": np.broadcast_to(np.asarray(current_a, np.float32), T.shape).copy(),
        **extra,
    }


def ulog(tmp_path: Path, topics: dict[str, dict[str, Any]], **params: float | int) -> FlightLog:
    return open_log(write_ulog(tmp_path / "f.ulg", topics, parameters=params, info={"sys_name": "PX4"}))


def battery_log(
    columns: dict[str, npt.ArrayLike], *, parameters: dict[str, float | int | str] | None = None
) -> FlightLog:
    cols = {k: np.broadcast_to(np.asarray(v, np.float64), T.shape).copy() for k, v in columns.items()}
    stream = Stream("battery[0]", T.copy(), cols, Provenance("f.bin", "", "BAT", {}))
    return FlightLog(
        source=Path("f.bin"), format="dataflash", sha256="", duration_s=float(T[-1]),
        streams={"battery[0]": stream}, parameters=parameters or {},
    )  # fmt: skip


def test_a_healthy_flight_raises_nothing(tmp_path: Path) -> None:
    log = ulog(
        tmp_path,
        {"battery_status": battery_topic(15.6, healthy_current(), connected=np.ones(T.size, np.bool_))},
    )
    assert plausibility_warnings(log) == []
    assert plausibility_warnings(log, cells=4, max_power_w=400.0) == []


def test_sample_flights_raise_nothing() -> None:
    for path in sorted((REPO / "sample_data" / "campaign" / "logs").glob("*/*.ulg")):
        log = open_log(path)
        cal = Calibration.load(REPO / "calibration" / f"{path.stem.split('_')[-1]}.json")
        assert plausibility_warnings(apply_to_log(log, cal)) == [], path


# ------------------------------------------------------------------ disconnected battery


def test_disconnected_battery(tmp_path: Path) -> None:
    """The issue's PX4 log: connected = 0 throughout, 0.004–0.13 V on a 4-cell pack."""
    volts = np.linspace(0.004, 0.13, T.size)
    log = ulog(
        tmp_path,
        {"battery_status": battery_topic(volts, 0.0004, connected=np.zeros(T.size, np.bool_))},
        BAT1_N_CELLS=4,
    )
    (w,) = plausibility_warnings(log)
    assert w.startswith("battery[0] (battery_status")
    assert "connected = 0 in all 300 samples" in w and "0.004–0.130 V" in w
    summary = flight_summary(apply_to_log(log, identity_calibration()), vehicle="q")
    assert f"f.ulg: {w}" in summary["warnings"]


def test_a_connected_pack_is_the_flights_battery(tmp_path: Path) -> None:
    """battery_status[0] disconnected, [1] the real pack: the summary is about [1]."""
    log = ulog(
        tmp_path,
        {
            "battery_status": battery_topic(0.05, 0.01, connected=np.zeros(T.size, np.bool_)),
            "battery_status[1]": battery_topic(15.6, healthy_current(), connected=np.ones(T.size, np.bool_)),
        },
    )
    main = primary_battery(log)
    assert main is not None and main.name == "battery[1]"
    warnings = plausibility_warnings(log)
    assert len(warnings) == 1 and warnings[0].startswith("battery[0]")
    assert battery_summary(log)["voltage_mean_v"] == pytest.approx(15.6, abs=1e-5)


# ------------------------------------------------------------------ voltage per cell


def test_voltage_below_2_5_v_per_cell_for_configured_cells() -> None:
    log = battery_log({"voltage_v": 9.0, "current_a": healthy_current()})  # 4 cells: 2.25 V each
    assert plausibility_warnings(log) == []  # inferred: 9 V looks like a healthy 3-cell pack
    (w,) = plausibility_warnings(log, cells=4)
    assert w.startswith("battery[0] (BAT): voltage_v is below 2.5 V per cell in 100 % of the samples")
    assert "lowest 9.000 V = 2.250 V per cell for 4 cells, configured" in w


def test_voltage_above_4_5_v_per_cell_for_the_logged_cell_count(tmp_path: Path) -> None:
    log = ulog(tmp_path, {"battery_status": battery_topic(16.8, healthy_current())}, BAT1_N_CELLS=3)
    (w,) = plausibility_warnings(log)
    assert "voltage_v is above 4.5 V per cell" in w
    assert "highest 16.800 V = 5.600 V per cell for 3 cells, the log's parameter BAT1_N_CELLS" in w
    assert plausibility_warnings(log, cells=4) == []  # the configured count wins over the parameter


def test_voltage_per_cell_with_an_inferred_count() -> None:
    volts = np.where(T < 15.0, 16.4, 1.2)  # half the log the pack reads 1.2 V
    (w,) = plausibility_warnings(battery_log({"voltage_v": volts, "current_a": healthy_current()}))
    assert "below 2.5 V per cell in 50 % of the samples" in w
    assert "1.200 V = 0.300 V per cell for 4 cells, inferred from its highest voltages, ~16.40 V" in w


def test_a_single_glitch_is_not_a_pack_out_of_range() -> None:
    volts = np.full(T.size, 15.6)
    volts[100] = 2.0  # one sample in 300 is under 1 %
    assert (
        plausibility_warnings(battery_log({"voltage_v": volts, "current_a": healthy_current()}), cells=4)
        == []
    )


# ------------------------------------------------------------------ current


def test_negative_mean_current() -> None:
    """The issue's ArduSub log: −11.2 A throughout (here with noise, so only the sign is wrong)."""
    cur = -11.2 + RNG.normal(0, 0.1, T.size)
    (w,) = plausibility_warnings(battery_log({"voltage_v": 15.6, "current_a": cur}))
    assert w.startswith("battery[0] (BAT): the mean current_a is -11.")
    assert "negative" in w


def test_negative_after_calibration() -> None:
    log = battery_log({"voltage_v": 15.6, "current_a": 0.1 + RNG.normal(0, 0.01, T.size)})
    assert plausibility_warnings(log) == []
    cal = Calibration(vehicle="q", slope=1.0, offset_a=-0.6)  # an offset that overshoots
    (w,) = plausibility_warnings(apply_to_log(log, cal))
    assert "the mean calibrated current_true_a is -0.5" in w


def test_current_constant_to_the_last_digit() -> None:
    (w,) = plausibility_warnings(battery_log({"voltage_v": 15.6 + 0.01 * np.sin(T), "current_a": 2.5}))
    assert w == (
        "battery[0] (BAT): current_a is 2.500 A in every one of its 300 samples; a current that never changes "
        "in the last digit is not a measurement (no sensor, or a firmware override)."
    )
    nearly = np.full(T.size, 2.5)
    nearly[7] = 2.5001
    assert plausibility_warnings(battery_log({"voltage_v": 15.6, "current_a": nearly})) == []


# ------------------------------------------------------------------ power


def test_power_above_the_motors(tmp_path: Path) -> None:
    cur = healthy_current()
    log = ulog(tmp_path, {"battery_status": battery_topic(15.6, cur)})
    peak = float(np.max(np.float32(15.6) * cur.astype(np.float64)))
    assert plausibility_warnings(log, max_power_w=peak + 1.0) == []
    (w,) = plausibility_warnings(log, max_power_w=60.0)
    assert w.startswith("battery[0] (battery_status")
    assert f"voltage_v × current_a reaches {peak:.1f} W" in w and "above 60 W" in w
    # the calibrated power is what is checked once a record is applied
    (wc,) = plausibility_warnings(
        apply_to_log(log, Calibration(vehicle="q", slope=2.0, offset_a=0.0)), max_power_w=100.0
    )
    assert "power_w reaches" in wc


def test_absurd_power_without_a_configured_limit() -> None:
    cur = healthy_current().astype(np.float64)
    cur[50] = 1.0e6  # one damaged sample: 15.6 MW
    (w,) = plausibility_warnings(battery_log({"voltage_v": 15.6, "current_a": cur}))
    assert "reaches 15600000.0 W (0.3 % of the samples above 10000 W)" in w


def test_bad_arguments() -> None:
    log = battery_log({"voltage_v": 15.6, "current_a": healthy_current()})
    with pytest.raises(ValueError, match="cells"):
        plausibility_warnings(log, cells=0)
    with pytest.raises(ValueError, match="max_power_w"):
        plausibility_warnings(log, max_power_w=-5.0)


# ------------------------------------------------------------------ never measured: null, not 0.0


def test_current_never_measured_gives_null_energy(tmp_path: Path) -> None:
    """PX4 writes −1 when the current is not measured: energy, charge and power are unknown, not zero."""
    log = ulog(tmp_path, {"battery_status": battery_topic(15.6, -1.0, connected=np.ones(T.size, np.bool_))})
    assert "battery[0].current_a" not in log.signals()
    summary = flight_summary(
        apply_to_log(log, identity_calibration()), vehicle="q", calibration=identity_calibration()
    )
    b = summary["battery"]
    assert b["voltage_mean_v"] == pytest.approx(15.6, abs=1e-5)  # measured
    for key in ("current_mean_a", "current_reported_mean_a", "energy_wh", "energy_prop_wh", "charge_mah",
                "power_mean_w", "power_prop_mean_w"):  # fmt: skip
        assert b[key] is None, key
    # a calibration with an offset does not turn "not measured" into a number either
    cal = Calibration(vehicle="q", slope=1.0, offset_a=0.3, idle_power_w=5.0)
    assert battery_summary(apply_to_log(log, cal))["energy_wh"] is None


def test_measured_zero_energy_stays_zero(tmp_path: Path) -> None:
    """A current that was measured and is 0 A (with noise in the last digit) integrates to ~0, not null."""
    cur = RNG.normal(0, 1e-4, T.size).astype(np.float32)
    log = ulog(tmp_path, {"battery_status": battery_topic(15.6, cur)})
    b = battery_summary(apply_to_log(log, identity_calibration()))
    assert b["energy_wh"] is not None and abs(b["energy_wh"]) < 1e-4
    assert b["charge_mah"] is not None
