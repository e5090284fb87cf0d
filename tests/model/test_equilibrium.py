"""Equilibrium of the three-mass system: the paper's numbers, the geometry, and the domain."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rotequil_logs.errors import ModelDomainError
from rotequil_logs.model import (
    Equilibrium,
    SystemParams,
    equilibrium,
    omega_star_rad_s,
    optimal_equilibrium,
    rotating_thrust_n,
    static_thrust_n,
    tangential_speed_m_s,
    tether_tension_n,
    thrust_components_n,
    thrust_n,
    tilt_deg,
)

PAPER = SystemParams()
MASSES = {"quad_mass_kg": 0.7, "payload_mass_kg": 0.6, "tether_length_m": 1.0}

# What the paper states in its Experiments section for beta = 60 deg ("omega* = 2.9 rad/s,
# tangential velocity of 2.5 m/s"), to the precision of the issue's acceptance criteria.
PAPER_OMEGA_STAR_60_RAD_S = 2.90
PAPER_TANGENTIAL_SPEED_60_M_S = 2.51
PAPER_TANGENTIAL_SPEED_45_M_S = 1.72

betas_open = st.floats(min_value=0.01, max_value=89.0, allow_nan=False)
masses = st.floats(min_value=0.05, max_value=50.0, allow_nan=False)


def test_paper_vehicle_defaults() -> None:
    assert (PAPER.quad_mass_kg, PAPER.payload_mass_kg, PAPER.tether_length_m) == (0.7, 0.6, 1.0)
    assert (PAPER.rotor_radius_m, PAPER.rotors, PAPER.air_density_kg_m3, PAPER.g_m_s2) == (
        0.1,
        4,
        1.225,
        9.81,
    )


def test_omega_star_and_speed_at_60_deg_match_the_paper() -> None:
    eq = optimal_equilibrium(60.0)
    assert float(eq.omega_rad_s) == pytest.approx(PAPER_OMEGA_STAR_60_RAD_S, abs=0.01)
    assert float(eq.tangential_speed_m_s) == pytest.approx(PAPER_TANGENTIAL_SPEED_60_M_S, abs=0.01)


def test_tangential_speed_at_45_deg() -> None:
    w = omega_star_rad_s(45.0, **MASSES)
    assert float(tangential_speed_m_s(45.0, w, tether_length_m=1.0)) == pytest.approx(
        PAPER_TANGENTIAL_SPEED_45_M_S, abs=0.01
    )


def test_tension_uses_payload_mass_not_quad_mass() -> None:
    # The paper's eq-forces prints m_q; the payload's vertical balance 2 F cos(beta) = m_p g needs m_p.
    beta = np.radians(50.0)
    f = float(tether_tension_n(50.0, payload_mass_kg=0.6))
    assert 2 * f * math.cos(beta) == pytest.approx(0.6 * 9.81, rel=1e-12)
    assert f != pytest.approx(0.7 * 9.81 / (2 * math.cos(beta)))


@given(beta=st.floats(min_value=0.0, max_value=85.0), omega=st.floats(min_value=0.0, max_value=6.0))
def test_thrust_satisfies_newton_for_the_quad_in_3d(beta: float, omega: float) -> None:
    """Independent check of T_x's sign and geometry: rebuild the force balance as vectors."""
    m_q, m_p, length, g = 0.7, 0.6, 1.0, 9.81
    b = math.radians(beta)
    unit_payload_to_quad = np.array([math.sin(b), 0.0, math.cos(b)])  # radial (outward), tangential, up
    tension = m_p * g / (2 * math.cos(b))
    accel = np.array([-(omega**2) * length * math.sin(b), 0.0, 0.0])  # centripetal, towards the axis
    gravity = np.array([0.0, 0.0, -g])
    # m_q a = T + m_q g_vec + F * (-unit): the tether pulls the quad towards the payload
    thrust_vec = m_q * accel - m_q * gravity + tension * unit_payload_to_quad
    h, v = thrust_components_n(beta, omega, **MASSES)
    assert float(h) == pytest.approx(thrust_vec[0], abs=1e-9)
    assert float(v) == pytest.approx(thrust_vec[2], abs=1e-9)
    assert float(thrust_n(beta, omega, **MASSES)) == pytest.approx(
        float(np.linalg.norm(thrust_vec)), abs=1e-9
    )
    # DESIGN.md's formula, typed independently
    design = math.sqrt(
        (m_p * g / 2 + m_q * g) ** 2
        + (math.sin(b) * (m_p * g / (2 * math.cos(b)) - m_q * omega**2 * length)) ** 2
    )
    assert float(thrust_n(beta, omega, **MASSES)) == pytest.approx(design, rel=1e-12)


@given(beta=betas_open, m_q=masses, m_p=masses, length=st.floats(min_value=0.1, max_value=20.0))
def test_rotating_thrust_is_the_weight_share_for_every_beta(
    beta: float, m_q: float, m_p: float, length: float
) -> None:
    kw = {"quad_mass_kg": m_q, "payload_mass_kg": m_p, "tether_length_m": length}
    w = omega_star_rad_s(beta, **kw)
    expected = (m_p / 2 + m_q) * 9.81
    assert float(thrust_n(beta, w, **kw)) == pytest.approx(expected, rel=1e-9)
    assert float(rotating_thrust_n(quad_mass_kg=m_q, payload_mass_kg=m_p)) == pytest.approx(
        expected, rel=1e-12
    )
    h, _ = thrust_components_n(beta, w, **kw)
    assert abs(float(h)) <= 1e-9 * expected


@given(beta=st.floats(min_value=0.0, max_value=89.0))
def test_static_case_is_the_general_formula_at_zero_rate(beta: float) -> None:
    assert float(static_thrust_n(beta, quad_mass_kg=0.7, payload_mass_kg=0.6)) == pytest.approx(
        float(thrust_n(beta, 0.0, **MASSES)), rel=1e-12
    )


def test_tilt_outward_static_zero_at_omega_star_inward_above() -> None:
    beta = 45.0
    w = float(omega_star_rad_s(beta, **MASSES))
    tilts = equilibrium(beta, [0.0, 0.5 * w, w, 1.5 * w]).tilt_deg
    assert tilts[0] > tilts[1] > 0.0
    assert tilts[2] == pytest.approx(0.0, abs=1e-9)
    assert tilts[3] < 0.0
    # static tilt: tan(phi) = (m_p g/2 tan beta) / (m_p g/2 + m_q g)
    expected = math.degrees(math.atan(0.3 * math.tan(math.radians(beta)) / 1.0))
    assert tilts[0] == pytest.approx(expected, rel=1e-12)
    assert float(tilt_deg(-1.0, 1.0)) == pytest.approx(-45.0)


def test_equilibrium_broadcasts_and_is_a_frozen_slotted_value() -> None:
    eq = equilibrium(np.array([[30.0], [45.0], [60.0]]), np.linspace(0.0, 3.0, 4))
    assert isinstance(eq, Equilibrium)
    for field in dataclasses.fields(eq):
        assert getattr(eq, field.name).shape == (3, 4), field.name
    assert eq.tangential_speed_m_s[2, 3] == pytest.approx(3.0 * math.sin(math.radians(60.0)))
    assert eq.tension_n[:, 0] == pytest.approx(eq.tension_n[:, 3])
    with pytest.raises(dataclasses.FrozenInstanceError):
        eq.thrust_n = np.zeros(1)  # type: ignore[misc]
    assert not hasattr(eq, "__dict__")


def test_equilibrium_uses_the_params_given() -> None:
    heavy = SystemParams(payload_mass_kg=1.2)
    assert float(optimal_equilibrium(60.0, params=heavy).omega_rad_s) == pytest.approx(
        math.sqrt(2) * float(optimal_equilibrium(60.0).omega_rad_s)
    )


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: omega_star_rad_s(90.0, **MASSES), r"beta_deg must be in \[0, 90\) deg .*got 90"),
        (lambda: omega_star_rad_s([30.0, 95.0], **MASSES), r"beta_deg .*got 95"),
        (lambda: thrust_n(-1.0, 0.0, **MASSES), r"beta_deg .*got -1"),
        (lambda: thrust_n(30.0, -0.5, **MASSES), r"omega_rad_s must be in \[0, inf\) rad/s .*got -0.5"),
        (lambda: thrust_n(30.0, float("nan"), **MASSES), r"omega_rad_s must be finite"),
        (
            lambda: thrust_n(30.0, 1.0, quad_mass_kg=0.0, payload_mass_kg=0.6, tether_length_m=1.0),
            r"quad_mass_kg .*got 0",
        ),
        (
            lambda: tether_tension_n(30.0, payload_mass_kg=-0.6),
            r"payload_mass_kg must be in \(0, inf\) kg; got -0.6",
        ),
        (lambda: tangential_speed_m_s(30.0, 1.0, tether_length_m=0.0), r"tether_length_m .*got 0"),
        (lambda: equilibrium("steep", 0.0), r"beta_deg must be a number"),
    ],
)
def test_domain_errors_name_the_parameter_value_and_range(call: object, match: str) -> None:
    with pytest.raises(ModelDomainError, match=match):
        call()  # type: ignore[operator]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"quad_mass_kg": -0.7}, r"quad_mass_kg must be in \(0, inf\) kg; got -0.7"),
        ({"payload_mass_kg": 0.0}, r"payload_mass_kg .*got 0"),
        ({"air_density_kg_m3": 0.0}, r"air_density_kg_m3 must be in \(0, inf\) kg/m\^3; got 0"),
        ({"rotor_radius_m": -0.1}, r"rotor_radius_m .*got -0.1"),
        ({"tether_length_m": 0.0}, r"tether_length_m .*got 0"),
        ({"rotors": 0}, r"rotors must be in \[1, inf\) .*got 0"),
        ({"rotors": 2.5}, r"rotors must be a whole number >= 1; got 2.5"),
        ({"rotors": True}, r"rotors must be a whole number"),
    ],
)
def test_system_params_domain(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ModelDomainError, match=match):
        SystemParams(**kwargs)  # type: ignore[arg-type]


def test_domain_error_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="beta_deg"):
        omega_star_rad_s(120.0, **MASSES)
