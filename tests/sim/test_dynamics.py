"""The three-mass dynamics: the fast scalar right-hand side, the integrator, attitude from thrust."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotequil_logs.frames import rotate, tilt_deg, yaw_deg
from rotequil_logs.sim.dynamics import (
    DynamicsParams,
    ThreeMassDynamics,
    attitude_from_thrust,
    make_scalar_rhs,
    rk4_steps,
    rotation_to_quaternion,
)


@pytest.mark.parametrize("ground", [True, False])
def test_scalar_rhs_equals_the_numpy_equations(ground: bool) -> None:
    p = DynamicsParams()
    dyn = ThreeMassDynamics(p, ground=ground)
    rhs = make_scalar_rhs(p, ground=ground)
    rng = np.random.default_rng(3)
    for _ in range(20):
        y = dyn.static_hover_state(float(rng.uniform(10, 70)), altitude_m=float(rng.uniform(-0.05, 1.0)))
        y += rng.normal(0.0, 0.05, y.shape)
        u = rng.normal(0.0, 3.0, 6) + np.array([0, 0, 9.8, 0, 0, 9.8])
        d = rng.normal(0.0, 0.1, 9)
        fast = np.array(rhs(y.tolist(), u.tolist(), d.tolist()))
        ref = dyn.derivative(y, u.reshape(2, 3), d.reshape(3, 3))
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-9)


def test_tether_pulls_but_never_pushes() -> None:
    dyn = ThreeMassDynamics(DynamicsParams(), ground=False)
    y = dyn.static_hover_state(45.0, altitude_m=1.0)
    assert dyn.tether_tension_n(y) == pytest.approx([0.6 * 9.81 / (2 * np.cos(np.radians(45)))] * 2)
    y[5] -= 0.3  # quad1 drops 30 cm: its tether goes slack
    assert dyn.tether_tension_n(y)[0] == 0.0
    assert dyn.tether_tension_n(y)[1] > 0.0


def test_floor_holds_a_resting_body() -> None:
    p = DynamicsParams()
    rhs = make_scalar_rhs(p)
    y = np.zeros(24)
    y[2] = -p.system.payload_mass_kg * p.system.g_m_s2 / p.ground_stiffness_n_m
    y[3:6] = [0.5, 0.0, -p.system.quad_mass_kg * p.system.g_m_s2 / p.ground_stiffness_n_m]
    y[6:9] = [-0.5, 0.0, y[5]]
    out = rk4_steps(rhs, y.tolist(), [0.0] * 6, [0.0] * 9, 0.02 / 6, 300)
    np.testing.assert_allclose(out, y, atol=1e-9)


def test_rk4_agrees_with_solve_ivp() -> None:
    """Six RK4 steps per 20 ms against a tight LSODA solution, over 2 s of a perturbed hover."""
    from scipy.integrate import solve_ivp

    p = DynamicsParams()
    rhs = make_scalar_rhs(p, ground=False)
    dyn = ThreeMassDynamics(p, ground=False)
    y0 = dyn.static_hover_state(60.0, altitude_m=1.0)
    y0[9:18] += np.random.default_rng(0).normal(0.0, 0.2, 9)  # kick every body
    u = y0[18:].tolist()
    d = [0.0] * 9
    y = y0.tolist()
    for _ in range(100):
        y = rk4_steps(rhs, y, u, d, 0.02 / 6, 6)
    sol = solve_ivp(lambda t, s: rhs(s, u, d), (0.0, 2.0), y0, method="LSODA", rtol=1e-10, atol=1e-12)
    assert np.abs(np.array(y[:9]) - sol.y[:9, -1]).max() < 1e-4  # m
    assert np.abs(np.array(y[:9]) - y0[:9]).max() > 1e-2  # the kick did move things


@settings(max_examples=60, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(1.0, 20.0), st.floats(-np.pi, np.pi))
def test_attitude_points_body_z_along_thrust(tx: float, ty: float, tz: float, heading: float) -> None:
    thrust = np.array([[tx, ty, tz]])
    q = attitude_from_thrust(thrust, np.array([heading]))
    z_body = rotate(q, np.array([0.0, 0.0, 1.0]))[0]
    np.testing.assert_allclose(z_body, thrust[0] / np.linalg.norm(thrust), atol=1e-9)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    # body x is the heading projected off the thrust axis: in the plane of heading and thrust, forward
    x_body = rotate(q, np.array([1.0, 0.0, 0.0]))[0]
    h = np.array([np.cos(heading), np.sin(heading), 0.0])
    assert abs(float(x_body @ np.cross(h, z_body))) < 1e-9
    assert float(x_body @ h) > 0.0
    assert float(tilt_deg(q)[0]) == pytest.approx(np.degrees(np.arctan2(np.hypot(tx, ty), tz)), abs=1e-6)


def test_level_attitude_faces_the_heading() -> None:
    q = attitude_from_thrust(np.array([[0.0, 0.0, 9.81], [0.0, 0.0, 0.0]]), np.radians([30.0, -120.0]))
    assert yaw_deg(q) == pytest.approx([30.0, -120.0])
    assert tilt_deg(q) == pytest.approx([0.0, 0.0], abs=1e-9)


def test_rotation_to_quaternion_round_trip() -> None:
    from scipy.spatial.transform import Rotation

    rots = Rotation.random(200, random_state=4)
    q = rotation_to_quaternion(rots.as_matrix())
    back = Rotation.from_quat(np.roll(q, -1, axis=1)).as_matrix()  # scipy is scalar-last
    np.testing.assert_allclose(back, rots.as_matrix(), atol=1e-12)
    assert (q[:, 0] >= 0).all()
