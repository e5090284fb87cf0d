"""process_flight end to end on flights built here (not by the project's simulator).

A two-vehicle formation with its own numbers (tests/analysis/synth.py: ℓ = 1.4 m,
β = 35°, ω_C = −1.8 rad/s, tilt 4°), a battery whose reported current is the
truth passed through a known sensor error, and motion capture on a clock 3.7 s
off with no absolute time. Every expected value is typed here.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rotequil_logs.calibration import Calibration
from rotequil_logs.model.params import SystemParams
from rotequil_logs.pipeline import ProcessOptions, campaign_result, process_flight
from rotequil_logs.streams import FlightLog, Provenance, Stream

from .analysis.synth import Profile, mocap_log, rotating_profile, vehicle_log

SYSTEM = SystemParams(
    quad_mass_kg=1.1, payload_mass_kg=0.9, tether_length_m=1.4, rotor_radius_m=0.12, rotors=4
)
SLOPE, OFFSET_A, IDLE_W = 1.08, 0.15, 7.5  # the sensor reads (true - offset) / slope
VOLTAGE_V = 15.2
HOVER_TRUE_A, GROUND_TRUE_A = 6.0, 0.5
MOCAP_START_S = 3.7  # the mocap recording starts 3.7 s into the vehicle log, no UTC


def _static(p: Profile) -> Profile:
    return dataclasses.replace(p, knots=[(t, z, 0.0) for t, z, _ in p.knots])


def _true_current(p: Profile, t: np.ndarray, hover_a: float) -> np.ndarray:
    i = np.full(t.shape, GROUND_TRUE_A)
    for name, a, b in p.phases():
        if name != "ground":
            i[(t >= a) & (t < b)] = hover_a
    return i


def _with_battery(log: FlightLog, p: Profile, *, hover_a: float, seed: int) -> FlightLog:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, log.duration_s + 1e-9, 0.02)
    true_a = _true_current(p, t, hover_a)
    # AR(1) noise on the truth, so the window's CI must use an effective sample size
    e = np.zeros(t.size)
    for k in range(1, t.size):
        e[k] = 0.9 * e[k - 1] + rng.normal(0.0, 0.05)
    reported = (true_a + e - OFFSET_A) / SLOPE
    battery = Stream(
        "battery[0]",
        t,
        {"voltage_v": np.full(t.size, VOLTAGE_V), "current_a": reported},
        Provenance(str(log.source), log.sha256, "battery_status"),
    )
    return dataclasses.replace(log, streams={**log.streams, "battery[0]": battery})


def _flight(p: Profile, *, hover_a: float, mode: str, seed: int = 1):  # type: ignore[no-untyped-def]
    vehicle = _with_battery(vehicle_log(p, seed=seed, start_utc=None), p, hover_a=hover_a, seed=seed)
    mocap = mocap_log(p, t_start=MOCAP_START_S, utc_error_s=None, seed=seed + 1)
    record = Calibration(vehicle="quad1", slope=SLOPE, offset_a=OFFSET_A, idle_power_w=IDLE_W)
    return process_flight(
        [vehicle, mocap],
        vehicle="quad1",
        calibration=record,
        params=SYSTEM,
        options=ProcessOptions(mode=mode, name=f"{mode}_b35"),  # type: ignore[arg-type]
    )


def _model_power_w(beta_deg: float, omega_rad_s: float) -> float:
    """DESIGN.md's physics, typed independently of rotequil_logs.model."""
    g = 9.81
    mq, mp, ell = SYSTEM.quad_mass_kg, SYSTEM.payload_mass_kg, SYSTEM.tether_length_m
    b = math.radians(beta_deg)
    thrust = math.hypot(
        mp * g / 2 + mq * g, math.sin(b) * (mp * g / (2 * math.cos(b)) - mq * omega_rad_s**2 * ell)
    )
    power: float = thrust**1.5 / (
        SYSTEM.rotor_radius_m * math.sqrt(2 * math.pi * SYSTEM.air_density_kg_m3 * SYSTEM.rotors)
    )
    return power


def test_rotating_flight_with_mocap_phases_alignment_kinematics_window_and_model() -> None:
    p = rotating_profile()
    result = _flight(p, hover_a=HOVER_TRUE_A, mode="rotating")

    # phases within 0.5 s of the profile
    got = [(ph.name, ph.start_s, ph.end_s) for ph in result.phases]
    assert [g[0] for g in got] == [e[0] for e in p.phases()]
    for (_, a, b), (_, ea, eb) in zip(got, p.phases(), strict=True):
        assert a == pytest.approx(ea, abs=0.5) and b == pytest.approx(eb, abs=0.5)

    # the mocap clock found by cross-correlation, within 0.05 s
    (mocap,) = [a for a in result.alignment if a.source.endswith("mocap.bag")]
    assert mocap.offset_s == pytest.approx(MOCAP_START_S, abs=0.05)
    assert mocap.method.startswith("xcorr")

    (w,) = result.windows
    hover_end = p.phases()[3][2]
    assert w.phase == "hover" and w.end_s == pytest.approx(hover_end, abs=0.5)
    assert w.end_s - w.start_s == pytest.approx(20.0)
    assert w.beta_source == "mocap"
    assert w.beta_mean_deg == pytest.approx(p.beta_deg, abs=0.5)
    assert w.omega_mean_rad_s == pytest.approx(-1.8, rel=0.01)
    assert w.tilt_mean_deg == pytest.approx(p.tilt_deg, abs=0.5)
    # propulsion power = V (slope I_reported + offset) - idle = V I_true - idle, within 0.5 %
    truth_w = VOLTAGE_V * HOVER_TRUE_A - IDLE_W
    assert w.power_source == "electrical"
    assert w.power_mean_w == pytest.approx(truth_w, rel=0.005)
    assert w.electrical_power_mean_w == pytest.approx(VOLTAGE_V * HOVER_TRUE_A, rel=0.005)
    lo, hi = w.power_ci95_w
    assert lo < truth_w < hi
    assert w.n_eff is not None and w.n_eff < 1000 / 2  # AR(1) noise: far fewer than the 1000 samples
    expected_model = _model_power_w(w.beta_mean_deg, w.omega_mean_rad_s)
    assert w.model_power_w == pytest.approx(expected_model, rel=1e-6)
    assert w.measured_over_model == pytest.approx(w.power_mean_w / expected_model, rel=1e-9)

    doc = result.to_dict()
    assert {"phases", "alignment", "windows"} <= set(doc)
    assert doc["windows"][0]["beta_source"] == "mocap"


def test_static_versus_rotating_saving_with_a_ci() -> None:
    p = rotating_profile()
    rotating = _flight(p, hover_a=HOVER_TRUE_A, mode="rotating", seed=3)
    static_a = 6.6
    static = _flight(_static(p), hover_a=static_a, mode="static", seed=5)
    assert [ph.name for ph in static.phases] == ["ground", "takeoff", "hover", "landing", "ground"]
    camp = campaign_result("synthetic", [static, rotating], params=SYSTEM)
    (row,) = camp.rows
    assert row.beta_deg == pytest.approx(35.0, abs=0.5)
    s_w, r_w = VOLTAGE_V * static_a - IDLE_W, VOLTAGE_V * HOVER_TRUE_A - IDLE_W
    assert row.static_power_w == pytest.approx(s_w, rel=0.005)
    assert row.rotating_power_w == pytest.approx(r_w, rel=0.005)
    truth_pct = 100 * (s_w - r_w) / s_w
    assert row.saving_pct == pytest.approx(truth_pct, abs=0.5)
    lo, hi = row.saving_ci95_pct  # type: ignore[misc]
    assert lo < truth_pct < hi
    assert row.p_value is not None and row.p_value < 0.01
