"""Actuator-disk power, the paper's power analysis, and the extensions beyond the paper."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rotequil_logs.errors import ModelDomainError
from rotequil_logs.model import (
    OMEGA_ROW_KEYS,
    ROW_KEYS,
    SystemParams,
    actuator_disk_power_w,
    air_density_from_celsius_kg_m3,
    air_density_kg_m3,
    equilibrium,
    glauert_induced_power_w,
    glauert_induced_velocity_m_s,
    hover_induced_velocity_m_s,
    omega_star_rad_s,
    parasitic_drag_power_w,
    power_analysis,
    saving_pct,
    vehicle_power_w,
)
from rotequil_logs.model.power import check_induced_model

ROTOR = {"rotor_radius_m": 0.1, "rotors": 4, "air_density_kg_m3": 1.225}
MASSES = {"quad_mass_kg": 0.7, "payload_mass_kg": 0.6, "tether_length_m": 1.0}
# The paper's figure for its vehicle at beta = 60 deg (DESIGN.md): saving static -> rotating ~16.4 %.
PAPER_SAVING_60_PCT = 16.4

thrusts = st.floats(min_value=0.01, max_value=500.0, allow_nan=False)


@given(thrust=thrusts, scale=st.floats(min_value=0.1, max_value=10.0))
def test_power_scales_as_thrust_to_the_1_5(thrust: float, scale: float) -> None:
    p1 = float(actuator_disk_power_w(thrust, **ROTOR))
    p2 = float(actuator_disk_power_w(scale * thrust, **ROTOR))
    assert p2 / p1 == pytest.approx(scale**1.5, rel=1e-10)


@given(thrust=thrusts, radius=st.floats(min_value=0.01, max_value=2.0), rotors=st.integers(1, 12))
def test_power_is_thrust_times_hover_induced_velocity(thrust: float, radius: float, rotors: int) -> None:
    kw = {"rotor_radius_m": radius, "rotors": rotors, "air_density_kg_m3": 1.1}
    assert float(actuator_disk_power_w(thrust, **kw)) == pytest.approx(
        thrust * float(hover_induced_velocity_m_s(thrust, **kw)), rel=1e-12
    )
    # the paper's P = T^1.5 / (r_p sqrt(2 pi rho N_p)), typed independently
    assert float(actuator_disk_power_w(thrust, **kw)) == pytest.approx(
        thrust**1.5 / (radius * math.sqrt(2 * math.pi * 1.1 * rotors)), rel=1e-12
    )


def test_saving_at_60_deg_matches_the_paper() -> None:
    pa = power_analysis([60.0])
    assert float(pa.saving_pct[0]) == pytest.approx(PAPER_SAVING_60_PCT, abs=0.2)
    assert float(pa.saving_pct[0]) == pytest.approx(
        100 * (1 - (pa.thrust_rotating_n[0] / pa.thrust_static_n[0]) ** 1.5), rel=1e-12
    )


def test_static_power_grows_monotonically_with_beta_and_rotating_stays_flat() -> None:
    beta = np.linspace(0.0, 89.0, 891)
    pa = power_analysis(beta)
    assert np.all(np.diff(pa.power_static_w) > 0)
    assert np.ptp(pa.power_rotating_w) <= 1e-9 * pa.power_rotating_w[0]
    assert np.all(pa.saving_pct[1:] > 0) and pa.saving_pct[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("beta", [5.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0])
def test_power_vs_omega_has_its_minimum_at_omega_star(beta: float) -> None:
    w_star = float(omega_star_rad_s(beta, **MASSES))
    omega = np.linspace(0.0, 3.0 * w_star, 30_001)
    eq = equilibrium(beta, omega)
    power = vehicle_power_w(eq.thrust_n, eq.tangential_speed_m_s)
    step = omega[1] - omega[0]
    assert abs(omega[np.argmin(power)] - w_star) <= step
    # strictly falling before omega*, strictly rising after it
    i = int(np.argmin(power))
    assert np.all(np.diff(power[: i + 1]) < 0) and np.all(np.diff(power[i:]) > 0)


@given(beta=st.floats(min_value=1.0, max_value=85.0), payload=st.floats(min_value=0.1, max_value=5.0))
def test_power_minimum_at_omega_star_property(beta: float, payload: float) -> None:
    p = SystemParams(payload_mass_kg=payload)
    w_star = float(omega_star_rad_s(beta, quad_mass_kg=0.7, payload_mass_kg=payload, tether_length_m=1.0))
    at = vehicle_power_w(equilibrium(beta, w_star, params=p).thrust_n, 0.0, params=p)
    for factor in (0.9, 0.99, 1.01, 1.1):
        off = vehicle_power_w(equilibrium(beta, factor * w_star, params=p).thrust_n, 0.0, params=p)
        assert float(off) > float(at)


def test_power_analysis_rows_have_exactly_the_design_keys() -> None:
    rows = power_analysis([30.0, 45.0]).rows()
    assert [list(r) for r in rows] == [list(ROW_KEYS)] * 2
    assert ROW_KEYS == (
        "beta_deg",
        "omega_star_rad_s",
        "tangential_speed_m_s",
        "tension_n",
        "thrust_static_n",
        "thrust_rotating_n",
        "tilt_static_deg",
        "power_static_w",
        "power_rotating_w",
        "saving_pct",
    )


def test_power_analysis_at_a_given_omega() -> None:
    w = float(omega_star_rad_s(50.0, **MASSES))
    pa = power_analysis([50.0, 60.0], omega_rad_s=w)
    rows = pa.rows()
    assert list(rows[0]) == [*ROW_KEYS, *OMEGA_ROW_KEYS]
    assert rows[0]["power_at_omega_w"] == pytest.approx(rows[0]["power_rotating_w"], rel=1e-12)
    assert rows[0]["tilt_at_omega_deg"] == pytest.approx(0.0, abs=1e-9)
    assert rows[1]["power_at_omega_w"] > rows[1]["power_rotating_w"]  # below 60 deg's omega*
    assert rows[1]["tilt_at_omega_deg"] > 0.0
    assert power_analysis([50.0], omega_rad_s=0.0).rows()[0]["power_at_omega_w"] == pytest.approx(
        rows[0]["power_static_w"]
    )


# ---- beyond the paper -------------------------------------------------------------------------


def test_glauert_equals_hover_at_zero_speed() -> None:
    t = np.array([1.0, 9.81, 40.0])
    assert glauert_induced_power_w(t, 0.0, **ROTOR) == pytest.approx(
        actuator_disk_power_w(t, **ROTOR), rel=1e-12
    )
    assert glauert_induced_velocity_m_s(0.0, 3.0, **ROTOR) == pytest.approx(0.0)


def test_glauert_power_decreases_monotonically_with_speed() -> None:
    speed = np.linspace(0.0, 30.0, 3001)
    for alpha in (0.0, 10.0, 45.0, 90.0):
        p = glauert_induced_power_w(9.81, speed, disk_angle_of_attack_deg=alpha, **ROTOR)
        assert np.all(np.diff(p) < 0), alpha
        assert p[0] == pytest.approx(float(actuator_disk_power_w(9.81, **ROTOR)))


@given(thrust=thrusts, speed=st.floats(min_value=0.0, max_value=50.0))
def test_glauert_level_disk_matches_the_closed_form(thrust: float, speed: float) -> None:
    v_h = float(hover_induced_velocity_m_s(thrust, **ROTOR))
    # v_i^2 = -V^2/2 + sqrt(V^4/4 + v_h^4), written without the cancellation when v_h << V
    exact = math.sqrt(v_h**4 / (speed**2 / 2 + math.sqrt(speed**4 / 4 + v_h**4)))
    assert float(glauert_induced_velocity_m_s(thrust, speed, **ROTOR)) == pytest.approx(
        exact, rel=1e-9, abs=1e-12
    )


@given(
    thrust=thrusts,
    speed=st.floats(min_value=0.0, max_value=50.0),
    alpha=st.floats(min_value=0.0, max_value=90.0),
)
def test_glauert_solves_its_implicit_equation(thrust: float, speed: float, alpha: float) -> None:
    v_h = float(hover_induced_velocity_m_s(thrust, **ROTOR))
    v_i = float(glauert_induced_velocity_m_s(thrust, speed, disk_angle_of_attack_deg=alpha, **ROTOR))
    a = math.radians(alpha)
    rhs = v_h**2 / math.sqrt((speed * math.cos(a)) ** 2 + (speed * math.sin(a) + v_i) ** 2)
    assert v_i == pytest.approx(rhs, rel=1e-9)
    assert 0.0 < v_i <= v_h * (1 + 1e-12)


def test_glauert_axial_limit_is_classical_climb() -> None:
    speed = np.array([0.0, 1.0, 5.0, 20.0])
    v_h = float(hover_induced_velocity_m_s(9.81, **ROTOR))
    climb = -speed / 2 + np.sqrt(speed**2 / 4 + v_h**2)
    assert glauert_induced_velocity_m_s(9.81, speed, disk_angle_of_attack_deg=90.0, **ROTOR) == pytest.approx(
        climb
    )


def test_drag_power_and_vehicle_power_composition() -> None:
    assert parasitic_drag_power_w([0.0, 1.0, 3.0], drag_coeff_kg_m=0.2) == pytest.approx([0.0, 0.2, 5.4])
    thrust, speed = 9.81, 2.5
    paper = float(vehicle_power_w(thrust, speed))
    assert paper == pytest.approx(float(actuator_disk_power_w(thrust, **ROTOR)))
    assert float(vehicle_power_w(thrust, 0.0)) == pytest.approx(paper)  # the paper ignores speed
    ext = float(vehicle_power_w(thrust, speed, induced="glauert", drag_coeff_kg_m=0.3))
    assert ext == pytest.approx(float(glauert_induced_power_w(thrust, speed, **ROTOR)) + 0.3 * speed**3)


def test_extensions_change_the_rotating_power_only() -> None:
    paper = power_analysis([30.0, 60.0])
    ext = power_analysis([30.0, 60.0], induced="glauert", drag_coeff_kg_m=0.5)
    assert ext.power_static_w == pytest.approx(paper.power_static_w)  # static: no airspeed
    assert not np.allclose(ext.power_rotating_w, paper.power_rotating_w)
    expected = glauert_induced_power_w(paper.thrust_rotating_n, paper.tangential_speed_m_s, **ROTOR)
    expected = expected + 0.5 * paper.tangential_speed_m_s**3
    assert ext.power_rotating_w == pytest.approx(expected)


def test_air_density_from_temperature_and_pressure() -> None:
    # ISA sea level: 15 degC, 101325 Pa -> 1.225 kg/m^3
    assert float(air_density_kg_m3(temperature_k=288.15, pressure_pa=101_325.0)) == pytest.approx(
        1.225, abs=1e-3
    )
    assert float(air_density_from_celsius_kg_m3(temperature_c=35.0, pressure_pa=90_000.0)) == pytest.approx(
        float(air_density_kg_m3(temperature_k=308.15, pressure_pa=90_000.0))
    )
    hot = float(air_density_from_celsius_kg_m3(temperature_c=40.0, pressure_pa=101_325.0))
    assert hot < 1.225
    assert actuator_disk_power_w(
        9.81, rotor_radius_m=0.1, rotors=4, air_density_kg_m3=hot
    ) > actuator_disk_power_w(9.81, **ROTOR)


def test_saving_pct() -> None:
    assert saving_pct([100.0, 50.0], [80.0, 60.0]) == pytest.approx([20.0, -20.0])


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: actuator_disk_power_w(-1.0, **ROTOR), r"thrust_n must be in \[0, inf\) N; got -1"),
        (
            lambda: actuator_disk_power_w(1.0, rotor_radius_m=0.1, rotors=4, air_density_kg_m3=0.0),
            r"air_density_kg_m3 must be in \(0, inf\) kg/m\^3; got 0",
        ),
        (
            lambda: actuator_disk_power_w(1.0, rotor_radius_m=-0.1, rotors=4, air_density_kg_m3=1.2),
            r"rotor_radius_m",
        ),
        (
            lambda: actuator_disk_power_w(1.0, rotor_radius_m=0.1, rotors=0, air_density_kg_m3=1.2),
            r"rotors .*got 0",
        ),
        (lambda: glauert_induced_power_w(9.81, -1.0, **ROTOR), r"airspeed_m_s .*got -1"),
        (
            lambda: glauert_induced_power_w(9.81, 1.0, disk_angle_of_attack_deg=-5.0, **ROTOR),
            r"disk_angle_of_attack_deg must be in \[0, 90\] deg .*got -5",
        ),
        (lambda: parasitic_drag_power_w(1.0, drag_coeff_kg_m=-0.1), r"drag_coeff_kg_m .*got -0.1"),
        (
            lambda: air_density_kg_m3(temperature_k=0.0, pressure_pa=1e5),
            r"temperature_k must be in \(0, inf\) K",
        ),
        (lambda: air_density_kg_m3(temperature_k=288.0, pressure_pa=-1.0), r"pressure_pa .*got -1"),
        (
            lambda: air_density_from_celsius_kg_m3(temperature_c=-300.0, pressure_pa=1e5),
            r"temperature_c .*got -300",
        ),
        (lambda: power_analysis([30.0, 90.0]), r"beta_deg .*got 90"),
        (lambda: power_analysis([30.0], omega_rad_s=-1.0), r"omega_rad_s .*got -1"),
        (
            lambda: power_analysis([30.0], induced="blade_element"),  # type: ignore[arg-type]
            r"induced must be one of actuator_disk, glauert",
        ),
        (lambda: saving_pct(0.0, 1.0), r"power_static_w .*got 0"),
    ],
)
def test_power_domain_errors(call: object, match: str) -> None:
    with pytest.raises(ModelDomainError, match=match):
        call()  # type: ignore[operator]


def test_check_induced_model() -> None:
    assert check_induced_model("actuator_disk") == "actuator_disk"
    with pytest.raises(ModelDomainError, match="got 'x'"):
        check_induced_model("x")
