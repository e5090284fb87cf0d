"""Formation kinematics: β, ω_C, tangential speed, axis, tilt (issue 10 item 2, issue 14 item 4)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.ingest import open_log
from rotequil_logs.kinematics import KINEMATICS_COLUMNS, cable_angle_deg, formation_kinematics, tilt_deg
from rotequil_logs.model.params import SystemParams
from rotequil_logs.streams import FlightLog, Stream
from rotequil_logs.timeline import align, join, shift
from rotequil_logs.vocab import StreamOrigin

from .synth import Profile, mocap_log, positions, rotating_profile, vehicle_log

CAMPAIGN = Path(__file__).resolve().parents[2] / "sample_data" / "campaign"
PARAMS = SystemParams(quad_mass_kg=0.45, payload_mass_kg=0.25, tether_length_m=1.4, rotor_radius_m=0.064)
HOVER = (20.0, 45.0)  # inside the synthetic hover [17, 47]


def _hover_mean(s: Stream, column: str, span: tuple[float, float] = HOVER) -> float:
    sel = (s.t_s >= span[0]) & (s.t_s < span[1])
    return float(np.nanmean(s[column][sel]))


def _joined(p: Profile) -> FlightLog:
    v = vehicle_log(p)
    m = mocap_log(p, t_start=2.0, utc_error_s=None)
    return join(v, [(m, align(v, m, vehicle="quad1"))])


def test_mocap_beta_omega_tilt_speed_centre() -> None:
    p = rotating_profile()
    k = formation_kinematics(_joined(p), vehicle="quad1", params=PARAMS)
    assert k.beta_source == "mocap"
    assert k.stream is not None and tuple(k.stream.columns) == KINEMATICS_COLUMNS
    s = k.stream
    assert abs(_hover_mean(s, "beta_deg") - p.beta_deg) < 0.5
    w_true = -1.8
    assert abs(_hover_mean(s, "omega_rad_s") - w_true) < 0.01 * abs(w_true)
    assert abs(_hover_mean(s, "tilt_deg") - p.tilt_deg) < 0.5
    speed = abs(w_true) * p.tether_m * math.sin(math.radians(p.beta_deg))
    assert _hover_mean(s, "tangential_speed_m_s") == pytest.approx(speed, rel=0.01)
    assert _hover_mean(s, "centre_x_m") == pytest.approx(p.centre[0], abs=0.01)
    assert _hover_mean(s, "centre_y_m") == pytest.approx(p.centre[1], abs=0.01)
    # in the spin-up the rate is between 0 and the hover's, with the same sign
    mid = _hover_mean(s, "omega_rad_s", (12.5, 13.5))
    assert w_true < mid < 0
    assert mid == pytest.approx(w_true * (13.0 - 9.0) / 8.0, rel=0.05)


def test_both_vehicles_give_beta_from_their_separation() -> None:
    p = rotating_profile()
    q1 = vehicle_log(p, vehicle=1, seed=7)
    q2 = vehicle_log(p, vehicle=2, seed=8, t_start=1.1, source="synth_quad2.ulg", start_utc=None)
    partner = shift(q2, align(q1, q2, vehicle="quad1").offset_s)
    k = formation_kinematics(q1, vehicle="quad1", params=PARAMS, partner=partner)
    assert k.beta_source == "vehicles"
    assert k.stream is not None
    assert abs(_hover_mean(k.stream, "beta_deg") - p.beta_deg) < 0.5
    assert abs(_hover_mean(k.stream, "omega_rad_s") + 1.8) < 0.018


def test_one_vehicle_circling_gives_beta_from_its_radius() -> None:
    p = rotating_profile()
    k = formation_kinematics(vehicle_log(p), vehicle="quad1", params=PARAMS)
    assert k.beta_source == "circle"
    assert k.stream is not None
    assert abs(_hover_mean(k.stream, "beta_deg") - p.beta_deg) < 0.5
    assert abs(_hover_mean(k.stream, "omega_rad_s") + 1.8) < 0.018
    assert any("only while it circles" in w for w in k.warnings)
    ground = k.stream["beta_deg"][k.stream.t_s < 4.0]
    assert np.isnan(ground).all()  # standing still: no circle, no β


def test_static_single_vehicle_falls_back_to_the_reference() -> None:
    p = dataclasses.replace(
        rotating_profile(), knots=[(t, z, 0.0) for t, z, _ in rotating_profile().knots]
    )  # the same flight without rotation
    v = vehicle_log(p)
    k = formation_kinematics(v, vehicle="quad1", params=PARAMS, beta_ref_deg=35.0)
    assert k.beta_source == "reference"
    assert k.stream is not None
    assert np.all(k.stream["beta_deg"] == 35.0)
    none = formation_kinematics(v, vehicle="quad1", params=PARAMS)
    assert none.beta_source == "none"
    assert none.stream is not None and np.isnan(none.stream["beta_deg"]).all()
    assert abs(_hover_mean(none.stream, "tilt_deg") - p.tilt_deg) < 0.5  # tilt is still measured


def test_crazyflie_shape_cable_angle_from_own_and_payload_position() -> None:
    """Each Crazyflie logs local_position and the payload's position (pose[payload]) only."""
    p = rotating_profile()
    v = vehicle_log(p, states=False)
    m = mocap_log(p, t_start=0.0, rate_hz=50.0, utc_error_s=None)
    log = dataclasses.replace(v, streams={**v.streams, "pose[payload]": m.stream("pose[payload]")})
    k = formation_kinematics(log, vehicle="cf3", params=PARAMS)
    assert k.beta_source == "mocap"
    assert k.stream is not None
    # expected per sample from the geometry typed here: atan(R / h) between vehicle and payload
    t = np.arange(20.0, 45.0, 0.5)
    rv, rp = positions(p, t, vehicle=1), positions(p, t, vehicle=0)
    expected = np.degrees(np.arctan2(np.hypot(*(rv - rp)[:, :2].T), (rv - rp)[:, 2]))
    got = np.interp(t, k.stream.t_s, k.stream["beta_deg"])
    assert np.max(np.abs(got - expected)) < 0.5


def test_cable_angle_and_tilt_formulas() -> None:
    v = np.array([[1.0, 0.0, 1.0], [0.0, 0.0, 2.0], [0.0, -3.0, 0.0]])
    assert cable_angle_deg(v, np.zeros((3, 3))) == pytest.approx([45.0, 0.0, 90.0])
    a = math.radians(20.0) / 2  # 20 deg about an axis in the horizontal plane, after any yaw
    qz = (math.cos(0.6), 0.0, 0.0, math.sin(0.6))
    tilt = (math.cos(a), math.sin(a) / math.sqrt(2), math.sin(a) / math.sqrt(2), 0.0)
    w1, x1, y1, z1 = tilt
    w2, x2, y2, z2 = qz
    q = (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )
    got = tilt_deg(*(np.array([c]) for c in q))
    assert got == pytest.approx([20.0])


def test_no_positions_no_attitude_gives_no_stream() -> None:
    log = FlightLog(Path("x.ulg"), "ulog", "", 10.0)
    k = formation_kinematics(log, vehicle="quad1", params=PARAMS, beta_ref_deg=30.0)
    assert k.stream is None and k.beta_source == "reference"


def test_tether_length_unlike_the_geometry_is_warned() -> None:
    p = rotating_profile()
    k = formation_kinematics(
        _joined(p), vehicle="quad1", params=dataclasses.replace(PARAMS, tether_length_m=3.0)
    )
    assert any("the tether is 3 m" in w for w in k.warnings)


@pytest.mark.parametrize("flight", ["rot_b60", "static_b45", "rot_b45", "static_b60"])
def test_sample_campaign_beta_omega_tilt(flight: str) -> None:
    d = CAMPAIGN / "logs" / flight
    truth = json.loads((d / "truth.json").read_text())
    params = SystemParams(**truth["system"])
    mocap = open_log(d / f"{flight}_mocap.bag")
    for vehicle in ("quad1", "quad2"):
        own = open_log(d / f"{flight}_{vehicle}.ulg")
        log = join(own, [(mocap, align(own, mocap, vehicle=vehicle))])
        k = formation_kinematics(log, vehicle=vehicle, params=params)
        assert k.beta_source == "mocap"
        assert k.stream is not None
        w = truth["vehicles"][vehicle]["window"]
        span = (w["start_s"], w["end_s"])
        assert abs(_hover_mean(k.stream, "beta_deg", span) - w["beta_deg"]) < 0.5
        assert abs(_hover_mean(k.stream, "tilt_deg", span) - w["tilt_deg"]) < 0.5
        omega = _hover_mean(k.stream, "omega_rad_s", span)
        if truth["mode"] == "rotating":
            assert abs(omega - w["omega_rad_s"]) < 0.01 * abs(w["omega_rad_s"])
            assert _hover_mean(k.stream, "tangential_speed_m_s", span) == pytest.approx(
                w["speed_m_s"], rel=0.01
            )
        else:
            assert abs(omega) < 0.02


@pytest.mark.parametrize(
    ("origin", "label"), [("onboard", "onboard"), ("external", "mocap"), (None, "mocap")]
)
def test_beta_source_says_who_located_the_payload(origin: StreamOrigin | None, label: str) -> None:
    """The same payload track labels β by its stream's origin: the vehicle's own estimate, or motion capture."""
    p = rotating_profile()
    v = vehicle_log(p, states=False)
    tracked = mocap_log(p, t_start=0.0, rate_hz=50.0, utc_error_s=None).stream("pose[payload]")
    payload = dataclasses.replace(tracked, provenance=dataclasses.replace(tracked.provenance, origin=origin))
    log = dataclasses.replace(v, streams={**v.streams, "pose[payload]": payload})
    k = formation_kinematics(log, vehicle="cf3", params=PARAMS)
    assert k.beta_source == label
    assert k.stream is not None
    if label == "onboard":
        assert "own estimate" in k.stream.provenance.fields["beta_deg"]
    # the label is all that changes: the angle is the same geometry, sample for sample
    unmarked = dataclasses.replace(v, streams={**v.streams, "pose[payload]": tracked})
    ref = formation_kinematics(unmarked, vehicle="cf3", params=PARAMS).stream
    assert ref is not None
    for col in KINEMATICS_COLUMNS:
        np.testing.assert_array_equal(k.stream[col], ref[col])
    assert abs(_hover_mean(k.stream, "beta_deg") - p.beta_deg) < 0.5
