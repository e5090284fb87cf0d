"""Power train and sensors: actuator-disk power over η, the battery, the current sensor's line."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotequil_logs.errors import ModelDomainError
from rotequil_logs.model import SystemParams, actuator_disk_power_w
from rotequil_logs.sim.powertrain import (
    BatteryParams,
    CurrentSensor,
    Powertrain,
    default_vehicles,
    simulate_battery,
)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.5, 30.0), st.floats(1.1, 4.0))
def test_propulsion_power_scales_as_thrust_to_the_three_halves(thrust: float, factor: float) -> None:
    pt = Powertrain(efficiency=0.8)
    p1 = float(pt.propulsion_power_w(thrust, 0.0, SystemParams()))
    p2 = float(pt.propulsion_power_w(thrust * factor, 0.0, SystemParams()))
    assert p2 / p1 == pytest.approx(factor**1.5, rel=1e-9)


def test_propulsion_power_is_ideal_plus_drag_over_efficiency() -> None:
    s = SystemParams()
    pt = Powertrain(efficiency=0.77)
    ideal = float(actuator_disk_power_w(9.81, rotor_radius_m=0.1, rotors=4, air_density_kg_m3=1.225))
    assert float(pt.propulsion_power_w(9.81, 1.5, s)) == pytest.approx((ideal + 1.5) / 0.77)
    # about 30 % above the paper's model, as the paper measured
    assert float(pt.propulsion_power_w(9.81, 0.0, s)) / ideal == pytest.approx(1.3, abs=0.01)


def test_battery_delivers_the_power_and_discharges() -> None:
    t = np.arange(0.0, 120.0, 0.02)
    power = np.where(t < 60.0, 80.0, 6.0)
    pack = BatteryParams(capacity_ah=1.0)
    s = simulate_battery(t, power, pack)
    np.testing.assert_allclose(s.voltage_v * s.current_a, power, rtol=1e-9)
    charge = np.concatenate([[0.0], np.cumsum(s.current_a[:-1] * np.diff(t))]) / 3600.0
    np.testing.assert_allclose(s.charge_ah, charge, rtol=1e-9, atol=1e-12)
    assert s.soc_frac[-1] == pytest.approx(pack.initial_soc - s.charge_ah[-1] / 1.0)
    assert s.open_circuit_voltage_v[-1] < s.open_circuit_voltage_v[0]  # discharged
    # sag under load, recovery (polarisation relaxing) after it
    assert s.voltage_v[2999] < s.open_circuit_voltage_v[2999] - 80.0 / 16.0 * pack.internal_resistance_ohm
    assert s.voltage_v[-1] > s.voltage_v[3001]


def test_battery_refuses_impossible_power() -> None:
    t = np.arange(0.0, 1.0, 0.02)
    with pytest.raises(ModelDomainError, match="cannot deliver"):
        simulate_battery(t, np.full(t.size, 1e5), BatteryParams())


def test_current_sensor_line() -> None:
    sensor = CurrentSensor(slope=1.05, offset_a=-0.3, noise_a=0.02)
    true = np.linspace(0.3, 8.0, 20_000)
    reported = sensor.reported_a(true, np.random.default_rng(1))
    slope, offset = np.polyfit(reported, true, 1)
    assert slope == pytest.approx(1.05, abs=2e-3) and offset == pytest.approx(-0.3, abs=1e-2)
    assert np.std(reported - (true + 0.3) / 1.05) == pytest.approx(0.02, rel=0.05)
    with pytest.raises(ModelDomainError, match="slope must be > 0"):
        CurrentSensor(slope=0.0)


def test_the_two_vehicles_differ() -> None:
    q1, q2 = default_vehicles()
    assert q1.current_sensor != q2.current_sensor
    assert q1.powertrain.idle_power_w != q2.powertrain.idle_power_w
