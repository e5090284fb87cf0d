"""Applying a record: the formula exactly, identity, vehicle check, coverage, energy and charge."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.calibration import (
    Calibration,
    apply_calibration,
    apply_to_log,
    battery_energy,
    charge_mah,
    check_vehicle,
    coverage_warning,
    energy_wh,
    identity_calibration,
    true_current,
)
from rotequil_logs.errors import CalibrationError
from rotequil_logs.stats import integrate
from rotequil_logs.streams import FlightLog, FloatArray, Provenance, Stream

CAL = Calibration(vehicle="quad1", slope=0.95, offset_a=0.2, idle_power_w=6.4, current_range_a=(0.2, 10.3))


def battery(t: FloatArray, v: FloatArray, i: FloatArray) -> Stream:
    return Stream(
        "battery[0]", t, {"voltage_v": v, "current_a": i}, Provenance("x.ulg", "0" * 64, "battery_status[0]")
    )


def test_formula_exactly() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 10.0, 0.1)
    v, i = 16.0 + rng.normal(0, 0.1, t.size), rng.uniform(0, 10, t.size)
    i[5] = np.nan
    s = apply_calibration(battery(t, v, i), CAL)
    cur = s["current_true_a"]
    assert np.array_equal(cur, 0.95 * i + 0.2, equal_nan=True)
    assert np.array_equal(s["power_w"], v * (0.95 * i + 0.2), equal_nan=True)
    assert np.array_equal(s["power_prop_w"], v * (0.95 * i + 0.2) - 6.4, equal_nan=True)
    assert np.array_equal(s["current_a"], i, equal_nan=True)  # the source column is kept
    assert "0.95 * current_a + 0.2" in s.provenance.fields["current_true_a"]


def test_identity() -> None:
    t = np.arange(0.0, 5.0, 0.5)
    s = apply_calibration(battery(t, np.full(t.size, 12.0), np.full(t.size, 3.0)), identity_calibration("q"))
    assert np.array_equal(s["current_true_a"], np.full(t.size, 3.0))
    assert np.array_equal(s["power_prop_w"], s["power_w"])
    assert "identity" in s.provenance.fields["current_true_a"]
    assert coverage_warning(identity_calibration("q"), [100.0]) is None


def test_apply_to_log_only_touches_battery() -> None:
    t = np.arange(0.0, 2.0, 0.5)
    other = Stream("armed", t, {"armed": np.ones(t.size)}, Provenance("x", "", "vehicle_status"))
    streams = {"battery[0]": battery(t, np.full(t.size, 12.0), np.ones(t.size)), "armed": other}
    log = FlightLog(source=Path("x.ulg"), format="ulog", sha256="", duration_s=2.0, streams=streams)
    out = apply_to_log(log, CAL)
    assert "current_true_a" in out.stream("battery[0]").columns
    assert out.stream("armed") is other
    with pytest.raises(CalibrationError, match="no current_a column"):
        apply_calibration(other, CAL)


def test_check_vehicle() -> None:
    check_vehicle(CAL, "quad1")
    check_vehicle(CAL, None)
    check_vehicle(CAL, "quad2", force=True)
    with pytest.raises(CalibrationError, match="calibration record is for vehicle 'quad1', not 'quad2'"):
        check_vehicle(CAL, "quad2", source="cal.json")


def test_coverage_warning() -> None:
    assert coverage_warning(CAL, np.linspace(0.3, 10.0, 100)) is None
    assert coverage_warning(CAL, [np.nan]) is None
    msg = coverage_warning(CAL, np.concatenate([np.full(90, 5.0), np.full(10, 14.0)]))
    assert msg is not None and "reach 5.00–14.00 A" in msg and "0.20–10.30 A" in msg and "10 %" in msg


def test_energy_and_charge_over_ranges() -> None:
    t = np.arange(0.0, 3600.5, 0.5)
    p = np.full(t.size, 120.0)
    assert energy_wh(t, p) == pytest.approx(120.0)
    assert energy_wh(t, p, 0.0, 1800.0) == pytest.approx(60.0)
    assert charge_mah(t, np.full(t.size, 2.0), 900.0, 2700.0) == pytest.approx(1000.0)
    gappy = t.copy()
    gappy[gappy > 1800] += 600.0  # a 10-minute dropout is not bridged
    assert energy_wh(gappy, p) == pytest.approx(energy_wh(t, p) - 0.5 * 120.0 / 3600.0)


def test_battery_energy_matches_integrals() -> None:
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.05, 0.15, 2000))
    v, i = 16.0 - 0.02 * t, 5 + np.sin(t)
    s = apply_calibration(battery(t, v, i), CAL)
    e = battery_energy(s)
    assert e.energy_wh == pytest.approx(integrate(t, v * (0.95 * i + 0.2)) / 3600.0, rel=1e-12)
    assert e.charge_mah == pytest.approx(integrate(t, 0.95 * i + 0.2) / 3.6, rel=1e-12)
    duration = t[-1] - t[0]
    assert e.energy_wh - e.energy_prop_wh == pytest.approx(6.4 * duration / 3600.0, rel=1e-9)
    assert e.power_mean_w - e.power_prop_mean_w == pytest.approx(6.4)
    half = battery_energy(s, t_start_s=float(t[0]), t_end_s=float(t[1000]))
    assert 0 < half.energy_wh < e.energy_wh
    assert set(e.to_dict()) == {"energy_wh", "energy_prop_wh", "charge_mah", "power_mean_w", "power_prop_mean_w",
                                "current_mean_a"}  # fmt: skip
    with pytest.raises(CalibrationError, match="apply a calibration"):
        battery_energy(battery(t, v, i))


def test_true_current() -> None:
    assert true_current([0.0, 10.0], CAL).tolist() == [0.2, 9.7]
