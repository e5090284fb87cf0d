"""The LQR in the rotating frame: the paper's weights, a stabilising gain, an exact feed-forward."""

from __future__ import annotations

import numpy as np
import pytest

from rotequil_logs.model import omega_star_rad_s
from rotequil_logs.sim.control import FormationController, LqrWeights, formation_geometry, linearize, lqr_gain
from rotequil_logs.sim.dynamics import DynamicsParams, ThreeMassDynamics
from rotequil_logs.sim.mission import MissionPlan


def _omega_star(beta: float) -> float:
    return float(omega_star_rad_s(beta, quad_mass_kg=0.7, payload_mass_kg=0.6, tether_length_m=1.0))


def test_paper_weights() -> None:
    w = LqrWeights()
    q, r = w.q_matrix(), w.r_matrix()
    assert q.shape == (18, 18) and r.shape == (6, 6)
    # state [x_p, v_p, x_1, v_1, x_2, v_2]: 5 on every position, 0 on every velocity
    assert np.diag(q).tolist() == ([5.0] * 3 + [0.0] * 3) * 3
    assert np.diag(r).tolist() == [1.2, 1.2, 1.0] * 2


@pytest.mark.parametrize("beta", [30.0, 45.0, 60.0])
@pytest.mark.parametrize("rotating", [False, True])
def test_lqr_stabilises_the_linear_model(beta: float, rotating: bool) -> None:
    p = DynamicsParams()
    omega = _omega_star(beta) if rotating else 0.0
    a, b = linearize(p, formation_geometry(p, beta), omega)
    k = lqr_gain(a, b, LqrWeights().q_matrix(), LqrWeights().r_matrix())
    assert k.shape == (6, 18)
    poles = np.linalg.eigvals(a - b @ k)
    assert poles.real.max() < -0.05
    # the open loop is not stable on its own (a free double integrator at least)
    assert np.linalg.eigvals(a).real.max() > -1e-6


def test_linear_model_has_kinematics_and_thrust_input() -> None:
    p = DynamicsParams()
    a, b = linearize(p, formation_geometry(p, 45.0), 0.0)
    # d x_1 / dt = v_1 (rows 6..8, columns 9..11) in the paper's state order
    np.testing.assert_allclose(a[6:9, 9:12], np.eye(3), atol=1e-6)
    # thrust of quad 1 accelerates quad 1 by 1/m_q
    np.testing.assert_allclose(b[9:12, 0:3], np.eye(3) / 0.7, rtol=1e-6)
    assert np.abs(b[3:6]).max() < 1e-9  # and not the payload directly


@pytest.mark.parametrize("mode", ["static", "rotating"])
def test_feedforward_holds_the_reference_exactly(mode: str) -> None:
    """At the reference state, the feed-forward thrust produces exactly the reference acceleration."""
    p = DynamicsParams()
    omega = _omega_star(60.0) if mode == "rotating" else 0.0
    ctrl = FormationController(p, 60.0, omega)
    plan = MissionPlan(mode, 60.0, omega_rad_s=omega, hover_s=10.0)  # type: ignore[arg-type]
    ref = plan.reference(plan.phase("hover").start_s + 2.0, ctrl.geometry)
    ff = ctrl.feedforward_n(ref)
    y = np.concatenate([ref.position_m.ravel(), ref.velocity_m_s.ravel(), ff.ravel()])
    acc = ThreeMassDynamics(p, ground=False).derivative(y, ff, np.zeros((3, 3)))[9:18].reshape(3, 3)
    np.testing.assert_allclose(acc, ref.accel_m_s2, atol=1e-9)
    # and the feedback is zero there
    np.testing.assert_allclose(ctrl.command_n(y, ref), ff, atol=1e-9)


def test_command_respects_thrust_and_tilt_limits() -> None:
    p = DynamicsParams()
    ctrl = FormationController(p, 45.0, 0.0, max_thrust_n=15.0, max_tilt_deg=30.0)
    plan = MissionPlan("static", 45.0, hover_s=10.0)
    ref = plan.reference(plan.phase("hover").start_s, ctrl.geometry)
    y = np.concatenate([ref.position_m.ravel(), ref.velocity_m_s.ravel(), np.zeros(6)])
    y[3] += 20.0  # quad1 20 m off: a huge correction
    cmd = ctrl.command_n(y, ref)
    assert np.linalg.norm(cmd, axis=1).max() <= 15.0 + 1e-9
    tilt = np.degrees(np.arctan2(np.hypot(cmd[:, 0], cmd[:, 1]), cmd[:, 2]))
    assert tilt.max() <= 30.0 + 1e-6


def test_gain_schedule_interpolates_between_rates() -> None:
    p = DynamicsParams()
    w = _omega_star(45.0)
    ctrl = FormationController(p, 45.0, w, schedule_points=3)
    np.testing.assert_allclose(ctrl.gain(0.0), ctrl.gains[0])
    np.testing.assert_allclose(ctrl.gain(w), ctrl.gains[-1])
    np.testing.assert_allclose(ctrl.gain(w / 4), 0.5 * (ctrl.gains[0] + ctrl.gains[1]))
    assert not np.allclose(ctrl.gains[0], ctrl.gains[-1])  # the rate does change the gain
