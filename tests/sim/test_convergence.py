"""The closed loop settles to the paper's analytical equilibrium (β, ω*, vertical thrust).

Stated tolerances, over the last 5 s of a 12 s hover in still air (no gusts):

* tether tension within 0.1 % of m_p g / (2 cos β);
* measured tether angle within 0.05° of β, formation rate within 0.05 % of ω*;
* static: thrust tilt within 0.02° of atan(m_p g tan β / 2 / (m_p g / 2 + m_q g)), outward;
* rotating at ω*: thrust in the radial-vertical plane within 0.1° of vertical (the tethers
  stretch ~1–2 mm, which tips it inward by up to 0.06°), and tilted along the direction of
  motion by exactly what the drag needs, atan(f_d(v) / T_z), within 0.02°; without drag the
  whole thrust is within 0.1° of vertical.
"""

from __future__ import annotations

import math

import pytest

from rotequil_logs.model import omega_star_rad_s
from rotequil_logs.sim.dynamics import DynamicsParams
from rotequil_logs.sim.flight import Gusts, WindowTruth, simulate_flight

M_Q, M_P, G = 0.7, 0.6, 9.81
CALM = Gusts(0.0, 0.0)


def _window(mode: str, beta: float, **kw: object) -> WindowTruth:
    sim = simulate_flight(mode, beta, hover_s=12.0, seed=5, gusts=kw.pop("gusts", CALM), **kw)  # type: ignore[arg-type]
    return sim.window("quad1", last_s=5.0)


def _tension(beta: float) -> float:
    return M_P * G / (2.0 * math.cos(math.radians(beta)))


@pytest.mark.parametrize("beta", [30.0, 45.0, 60.0])
def test_static_formation_settles_to_the_static_equilibrium(beta: float) -> None:
    w = _window("static", beta)
    tilt = math.degrees(math.atan(M_P * G * math.tan(math.radians(beta)) / 2.0 / (M_P * G / 2.0 + M_Q * G)))
    assert w.tension_n == pytest.approx(_tension(beta), rel=1e-3)
    assert w.tilt_deg == pytest.approx(tilt, abs=0.02)
    assert w.tilt_radial_deg == pytest.approx(tilt, abs=0.02)  # outward
    assert abs(w.tilt_tangential_deg) < 0.02
    assert w.beta_deg == pytest.approx(beta, abs=0.05)
    assert abs(w.omega_rad_s) < 1e-3


@pytest.mark.parametrize("beta", [30.0, 45.0, 60.0])
def test_rotating_formation_settles_to_omega_star_with_vertical_thrust(beta: float) -> None:
    w = _window("rotating", beta)
    star = float(omega_star_rad_s(beta, quad_mass_kg=M_Q, payload_mass_kg=M_P, tether_length_m=1.0))
    p = DynamicsParams()
    drag_n = (p.quad_drag_linear_n_s_m + p.quad_drag_quadratic_kg_m * w.speed_m_s) * w.speed_m_s
    assert w.omega_rad_s == pytest.approx(star, rel=5e-4)
    assert w.speed_m_s == pytest.approx(star * math.sin(math.radians(beta)), rel=5e-3)
    assert w.tension_n == pytest.approx(_tension(beta), rel=1e-3)
    assert w.beta_deg == pytest.approx(beta, abs=0.05)
    assert abs(w.tilt_radial_deg) < 0.1
    assert w.tilt_tangential_deg == pytest.approx(
        math.degrees(math.atan(drag_n / (M_P * G / 2 + M_Q * G))), abs=0.02
    )
    # far from the static tilt at the same β
    static_tilt = math.degrees(
        math.atan(M_P * G * math.tan(math.radians(beta)) / 2.0 / (M_P * G / 2.0 + M_Q * G))
    )
    assert w.tilt_deg < static_tilt / 3.0


def test_without_drag_the_rotating_thrust_is_vertical() -> None:
    no_drag = DynamicsParams(
        quad_drag_linear_n_s_m=0.0, quad_drag_quadratic_kg_m=0.0, payload_drag_quadratic_kg_m=0.0
    )
    w = _window("rotating", 60.0, dynamics=no_drag)
    assert w.tilt_deg < 0.1
    assert w.thrust_n == pytest.approx(M_P * G / 2 + M_Q * G, rel=1e-3)  # T* = m_p g/2 + m_q g


def test_gusty_air_stays_near_the_equilibrium() -> None:
    w = _window("rotating", 45.0, gusts=Gusts())
    assert w.tension_n == pytest.approx(_tension(45.0), rel=0.02)
    assert abs(w.tilt_radial_deg) < 0.5
    assert w.beta_deg == pytest.approx(45.0, abs=0.5)
