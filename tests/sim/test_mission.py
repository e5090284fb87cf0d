"""The mission timeline and reference: phases tile the flight, the references are smooth."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotequil_logs.errors import ModelDomainError
from rotequil_logs.sim.control import formation_geometry
from rotequil_logs.sim.dynamics import DynamicsParams
from rotequil_logs.sim.mission import PHASE_NAMES, MissionPlan


@settings(max_examples=80, deadline=None)
@given(
    rotating=st.booleans(),
    hover=st.floats(1.0, 100.0),
    spin=st.floats(0.5, 20.0),
    ground=st.floats(0.5, 10.0),
)
def test_phases_tile_the_timeline(rotating: bool, hover: float, spin: float, ground: float) -> None:
    plan = MissionPlan(
        "rotating" if rotating else "static",
        45.0,
        omega_rad_s=2.4 if rotating else 0.0,
        hover_s=hover,
        spinup_s=spin,
        spindown_s=spin,
        ground_before_s=ground,
        arm_lead_s=ground / 2,
    )
    phases = plan.phases()
    assert phases[0].start_s == 0.0 and phases[-1].end_s == pytest.approx(plan.duration_s)
    for a, b in itertools.pairwise(phases):
        assert a.end_s == pytest.approx(b.start_s)
        assert a.duration_s > 0
    names = [p.name for p in phases]
    assert set(names) <= set(PHASE_NAMES)
    expected = ["ground", "takeoff", "spinup", "hover", "spindown", "landing", "ground"]
    assert names == (expected if rotating else [n for n in expected if not n.startswith("spin")])
    assert plan.phase("hover").duration_s == pytest.approx(hover)


def test_rotation_is_continuous_and_its_rate_is_the_derivative() -> None:
    plan = MissionPlan("rotating", 60.0, omega_rad_s=2.9, hover_s=5.0)
    t = np.arange(0.0, plan.duration_s, 0.001)
    rot = np.array([plan.rotation(float(x)) for x in t])
    theta, omega, domega = rot.T
    np.testing.assert_allclose(np.gradient(theta, t)[1:-1], omega[1:-1], atol=1e-3)
    np.testing.assert_allclose(np.gradient(omega, t)[1:-1], domega[1:-1], atol=2e-3)
    assert np.abs(np.diff(theta)).max() < 2.9 * 0.001 + 1e-9
    hover = plan.phase("hover")
    inside = (t > hover.start_s) & (t < hover.end_s)
    assert omega[inside] == pytest.approx(2.9)
    assert omega[0] == 0.0 and omega[-1] == 0.0
    assert theta[0] == pytest.approx(math.radians(plan.heading_deg))


def test_reference_positions_are_continuous_and_respect_the_floor() -> None:
    g = formation_geometry(DynamicsParams(), 45.0)
    plan = MissionPlan("rotating", 45.0, omega_rad_s=2.44, hover_s=3.0)
    t = np.arange(0.0, plan.duration_s, 0.01)
    pos = np.array([plan.reference(float(x), g).position_m for x in t])
    assert np.abs(np.diff(pos, axis=0)).max() < 0.05  # no jumps (< 5 m/s)
    assert pos[:, 0, 2].min() >= 0.0  # the payload never below the floor
    hover = plan.reference(plan.phase("hover").start_s + 1.0, g)
    tether = hover.position_m[1] - hover.position_m[0]
    assert math.degrees(math.atan2(np.hypot(*tether[:2]), tether[2])) == pytest.approx(45.0)
    assert hover.load == 1.0 and hover.motors_on
    before = plan.reference(0.5, g)
    assert not before.motors_on and before.load == 0.0
    assert before.position_m[1, 2] == pytest.approx(0.0)  # the vehicles start on the floor


def test_armed_window_brackets_the_flight() -> None:
    plan = MissionPlan("static", 45.0, hover_s=5.0)
    takeoff, landing = plan.phase("takeoff"), plan.phase("landing")
    assert not plan.armed(takeoff.start_s - plan.arm_lead_s - 0.01)
    assert plan.armed(takeoff.start_s - plan.arm_lead_s + 0.01)
    assert plan.armed(landing.end_s + plan.disarm_lag_s - 0.01)
    assert not plan.armed(landing.end_s + plan.disarm_lag_s + 0.01)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mode": "static", "omega_rad_s": 1.0}, "static flight has ω_C = 0"),
        ({"mode": "rotating", "omega_rad_s": 0.0}, "needs ω_C > 0"),
        ({"mode": "static", "hover_s": 0.0}, "hover_s must be > 0"),
    ],
)
def test_bad_plans_are_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ModelDomainError, match=match):
        MissionPlan(beta_deg=45.0, **kwargs)  # type: ignore[arg-type]
    with pytest.raises(ModelDomainError, match="no 'spinup' phase"):
        MissionPlan("static", 45.0).phase("spinup")


def test_mode_comes_from_the_vocabulary() -> None:
    from rotequil_logs.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown flight mode 'hovering'; expected 'static' or 'rotating'"):
        MissionPlan("hovering", 45.0)  # type: ignore[arg-type]
