"""Window placement and per-window statistics on flights the tests build themselves."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from scipy.signal import lfilter

from rotequil_logs.calibration import Calibration, apply_to_log
from rotequil_logs.model.params import SystemParams
from rotequil_logs.options import WindowOptions
from rotequil_logs.results import Phase
from rotequil_logs.streams import FlightLog, Provenance, Stream
from rotequil_logs.windows import compute_windows, thrust_power_w, window_edges

Arr = npt.NDArray[np.float64]
PROV = Provenance(source="built-in-test", sha256="0" * 64, topic="test")
G = 9.81


def opts(**kw: object) -> WindowOptions:
    """``WindowOptions`` built as from a ``[window]`` table (mypy sees no pydantic plugin here)."""
    return WindowOptions.model_validate(kw)


def stream(name: str, t: Arr, **columns: Arr) -> Stream:
    return Stream(name=name, t_s=t, columns=columns, provenance=PROV)


def model_power(beta_deg: float, omega: float, p: SystemParams) -> float:
    """The paper's thrust and actuator-disk power, typed here independently of rotequil_logs.model."""
    b = math.radians(beta_deg)
    vertical = p.payload_mass_kg * G / 2 + p.quad_mass_kg * G
    horizontal = math.sin(b) * (
        p.payload_mass_kg * G / (2 * math.cos(b)) - p.quad_mass_kg * omega**2 * p.tether_length_m
    )
    thrust = math.hypot(vertical, horizontal)
    return float(thrust**1.5 / (p.rotor_radius_m * math.sqrt(2 * math.pi * p.air_density_kg_m3 * p.rotors)))


def hover_flight(
    *,
    hover: tuple[float, float] = (5.0, 45.0),
    duration: float = 50.0,
    rate_hz: float = 50.0,
    noise_w: float = 1.5,
    level_w: float = 80.0,
    seed: int = 0,
) -> tuple[FlightLog, list[Phase], Calibration, Arr, Arr, Arr]:
    """A battery log whose propulsion power is ``level_w`` (80 W) plus a 0.5 Hz ripple plus AR(1) noise.

    The reported current is what a power module with slope 1.05 and offset -0.2 A would show.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate_hz)
    volt = 15.2 - 0.01 * t  # sagging battery
    cal = Calibration(vehicle="quadT", slope=1.05, offset_a=-0.2, idle_power_w=6.0)
    noise = lfilter([1.0], [1.0, -0.95], rng.normal(0.0, noise_w * math.sqrt(1 - 0.95**2), t.size))
    prop = level_w + 2.0 * np.sin(2 * np.pi * 0.5 * t) + noise
    true_current = (prop + cal.idle_power_w) / volt
    reported = (true_current - cal.offset_a) / cal.slope
    log = FlightLog(
        source=Path("built.ulg"),
        format="ulog",
        sha256="0" * 64,
        duration_s=duration,
        streams={"battery[0]": stream("battery[0]", t, voltage_v=volt, current_a=reported)},
    )
    phases = [
        Phase("takeoff", 0.0, hover[0]),
        Phase("hover", hover[0], hover[1]),
        Phase("landing", hover[1], duration),
    ]
    return apply_to_log(log, cal), phases, cal, t, volt, true_current


def kinematics(t: Arr, *, omega: float, beta: float | None, tilt: float, seed: int = 1) -> Stream:
    rng = np.random.default_rng(seed)
    cols = {
        "omega_rad_s": omega + rng.normal(0.0, 0.02, t.size),
        "tilt_deg": tilt + rng.normal(0.0, 0.3, t.size),
    }
    if beta is not None:
        cols["beta_deg"] = beta + rng.normal(0.0, 0.2, t.size)
    return stream("kinematics", t, **cols)


def test_window_edges_rules() -> None:
    ph = [
        Phase("takeoff", 0.0, 5.0),
        Phase("hover", 5.0, 45.0),
        Phase("landing", 45.0, 50.0),
        Phase("hover", 50.0, 80.0),
    ]
    last = window_edges(ph, opts(), duration_s=80.0)
    assert [(w.phase, w.start_s, w.end_s, w.warnings) for w in last] == [
        ("hover", 25.0, 45.0, ()),
        ("hover", 60.0, 80.0, ()),
    ]
    first = window_edges(ph, opts(first_s=10.0, skip_s=3.0), duration_s=80.0)
    assert [(w.start_s, w.end_s) for w in first] == [(8.0, 18.0), (53.0, 63.0)]
    whole = window_edges(ph, opts(last_s=None), duration_s=80.0)
    assert [(w.start_s, w.end_s) for w in whole] == [(5.0, 45.0), (50.0, 80.0)]
    explicit = window_edges(ph, opts(start_s=30.0, end_s=90.0), duration_s=80.0)
    assert [(w.phase, w.start_s, w.end_s) for w in explicit] == [("hover", 30.0, 80.0)]
    assert "outside the log" in explicit[0].warnings[0]
    assert window_edges(ph, opts(phase="spinup"), duration_s=80.0) == []
    eaten = window_edges([Phase("hover", 0.0, 2.0)], opts(skip_s=5.0), duration_s=2.0)
    assert eaten[0].duration_s == 0.0 and "empty" in eaten[0].warnings[0]


def test_a_transit_only_log_gets_its_whole_phase() -> None:
    spans = window_edges([Phase("transit", 0.0, 31.5)], opts(), duration_s=31.5)
    assert [(w.phase, w.start_s, w.end_s) for w in spans] == [("transit", 0.0, 31.5)]
    assert "no hover phase" in spans[0].warnings[0]


def test_window_statistics_of_a_built_hover() -> None:
    log, phases, cal, t, volt, true_current = hover_flight()
    params = SystemParams()
    kin = kinematics(t, omega=2.9, beta=60.0, tilt=3.0)
    (w,) = compute_windows(
        log,
        phases,
        kinematics=kin,
        options=opts(),
        params=params,
        beta_ref_deg=None,
        beta_source="mocap",
    )
    assert (w.phase, w.start_s, w.end_s, w.power_source) == ("hover", 25.0, 45.0, "electrical")
    # truth from the built signal: the ripple has whole periods in 25..45 s, the noise has mean 0
    sel = (t >= 25.0) & (t <= 45.0)
    prop = volt[sel] * true_current[sel] - cal.idle_power_w
    truth_mean = float(np.trapezoid(prop, t[sel]) / 20.0)
    assert w.power_mean_w == pytest.approx(80.0, rel=0.005)
    assert w.power_mean_w == pytest.approx(truth_mean, rel=1e-9)
    assert w.power_ci95_w is not None and w.power_ci95_w[0] < truth_mean < w.power_ci95_w[1]
    assert w.ci_method == "n_eff" and w.n_eff is not None and 5 < w.n_eff < sel.sum() / 5
    assert w.power_std_w == pytest.approx(float(np.std(prop)), rel=0.05)
    assert w.power_min_w == pytest.approx(float(prop.min()), abs=1e-9)
    assert w.electrical_power_mean_w == pytest.approx(truth_mean + 6.0, rel=1e-9)
    assert w.energy_j == pytest.approx(truth_mean * 20.0, rel=1e-9)
    assert w.covered_s == pytest.approx(20.0)
    assert w.voltage_mean_v == pytest.approx(15.2 - 0.01 * 35.0, rel=1e-6)
    assert w.current_mean_a == pytest.approx(float(np.trapezoid(true_current[sel], t[sel]) / 20.0), rel=1e-9)
    assert w.omega_mean_rad_s == pytest.approx(2.9, rel=0.01)
    assert w.beta_mean_deg == pytest.approx(60.0, abs=0.5) and w.beta_source == "mocap"
    assert w.tilt_mean_deg == pytest.approx(3.0, abs=0.5)
    assert w.beta_mean_deg is not None and w.omega_mean_rad_s is not None and w.power_mean_w is not None
    want_model = model_power(w.beta_mean_deg, w.omega_mean_rad_s, params)
    assert w.model_power_w == pytest.approx(want_model, rel=1e-9)
    assert w.measured_over_model == pytest.approx(w.power_mean_w / want_model, rel=1e-9)
    assert w.warnings == ()


def test_hover_shorter_than_the_window_shrinks_it() -> None:
    log, phases, *_ = hover_flight(hover=(5.0, 17.0), duration=22.0)
    (w,) = compute_windows(
        log, phases, kinematics=None, options=opts(last_s=20.0), params=SystemParams(),
        beta_ref_deg=45.0, beta_source="mocap", omega_ref_rad_s=0.0,
    )  # fmt: skip
    assert (w.start_s, w.end_s) == (5.0, 17.0)
    assert w.covered_s == pytest.approx(12.0)
    assert any("shrinks to 12.0 s" in msg for msg in w.warnings)
    assert w.power_mean_w == pytest.approx(80.0, rel=0.01)
    # no kinematics: beta is the reference, and the model runs at the given omega (static)
    assert (w.beta_mean_deg, w.beta_source, w.omega_mean_rad_s) == (45.0, "reference", None)
    assert w.model_power_w == pytest.approx(model_power(45.0, 0.0, SystemParams()), rel=1e-9)


def test_a_dropout_inside_the_window() -> None:
    log, phases, cal, t, volt, true_current = hover_flight()
    bat = log.streams["battery[0]"]
    keep = ~((bat.t_s > 30.0) & (bat.t_s < 34.0))  # 4 s without any sample
    cut = Stream(bat.name, bat.t_s[keep], {k: v[keep] for k, v in bat.columns.items()}, bat.provenance)
    log2 = FlightLog(
        source=log.source, format=log.format, sha256=log.sha256, duration_s=50.0, streams={bat.name: cut}
    )
    (w,) = compute_windows(
        log2, phases, kinematics=None, options=opts(), params=SystemParams(),
        beta_ref_deg=None, beta_source="none",
    )  # fmt: skip
    # the last sample before the hole is at 30.0 s, the first after it at 34.0 s
    assert w.covered_s == pytest.approx(16.0, abs=1e-6)
    assert any("cover 16.00 s of the 20.00 s window" in msg for msg in w.warnings)
    sel = keep & (t >= 25.0) & (t <= 45.0)
    prop = volt * true_current - cal.idle_power_w
    before, after = sel & (t <= 30.0 + 1e-9), sel & (t >= 34.0 - 1e-9)
    truth = (np.trapezoid(prop[before], t[before]) + np.trapezoid(prop[after], t[after])) / w.covered_s
    assert w.power_mean_w == pytest.approx(float(truth), rel=1e-9)
    assert w.energy_j == pytest.approx(float(truth) * w.covered_s, rel=1e-9)
    assert w.beta_source == "none" and w.model_power_w is None
    assert any("no tether angle" in msg for msg in w.warnings)


def test_thrust_based_power_is_the_actuator_disk_power_of_the_logged_thrust() -> None:
    cf = SystemParams(quad_mass_kg=0.034, payload_mass_kg=0.01, tether_length_m=0.5, rotor_radius_m=0.0231)
    t = np.arange(0.0, 30.0, 0.01)
    thrust = 0.38 + 0.02 * np.sin(2 * np.pi * 0.3 * t)
    vbat = np.full(t.size, 3.9)
    log = FlightLog(
        source=Path("cf3_02"),
        format="crazyflie",
        sha256="0" * 64,
        duration_s=30.0,
        streams={
            "thrust": stream("thrust", t, thrust_n=thrust),
            "battery[0]": stream("battery[0]", t, voltage_v=vbat),
        },
    )
    kin = kinematics(t, omega=0.0, beta=20.0, tilt=4.0)
    (w,) = compute_windows(
        log, [Phase("transit", 0.0, 30.0)], kinematics=kin, options=opts(), params=cf,
        beta_ref_deg=None, beta_source="mocap",
    )  # fmt: skip
    typed = thrust**1.5 / (0.0231 * math.sqrt(2 * math.pi * 1.225 * 4))
    assert w.power_source == "thrust"
    assert w.power_mean_w == pytest.approx(float(np.trapezoid(typed, t) / (t[-1] - t[0])), rel=1e-9)
    assert w.power_max_w == pytest.approx(float(typed[:-1].max()), rel=1e-9)
    assert w.electrical_power_mean_w is None and w.voltage_mean_v == pytest.approx(3.9)
    assert any("not a measured electrical power" in msg for msg in w.warnings)
    assert w.model_power_w == pytest.approx(
        model_power(w.beta_mean_deg or 0.0, abs(w.omega_mean_rad_s or 0.0), cf)
    )
    const = thrust_power_w(np.full(3, 0.4), params=cf)
    assert const.tolist() == pytest.approx([0.4**1.5 / (0.0231 * math.sqrt(2 * math.pi * 1.225 * 4))] * 3)


def test_beta_falls_back_to_the_reference_when_kinematics_lack_it() -> None:
    log, phases, _, t, *_ = hover_flight()
    kin = kinematics(t, omega=0.0, beta=None, tilt=2.0)
    (w,) = compute_windows(
        log, phases, kinematics=kin, options=opts(), params=SystemParams(),
        beta_ref_deg=30.0, beta_source="mocap",
    )  # fmt: skip
    assert (w.beta_mean_deg, w.beta_source) == (30.0, "reference")
    assert w.omega_mean_rad_s is not None
    assert w.model_power_w == pytest.approx(
        model_power(30.0, abs(w.omega_mean_rad_s), SystemParams()), rel=1e-9
    )


def test_no_power_at_all_is_said() -> None:
    t = np.arange(0.0, 50.0, 0.1)
    log = FlightLog(
        source=Path("x.ulg"), format="ulog", sha256="0" * 64, duration_s=50.0,
        streams={"attitude": stream("attitude", t, qw=np.ones(t.size))},
    )  # fmt: skip
    (w,) = compute_windows(
        log, [Phase("hover", 0.0, 50.0)], kinematics=None, options=opts(), params=SystemParams(),
        beta_ref_deg=None, beta_source="none",
    )  # fmt: skip
    assert w.power_mean_w is None and w.power_ci95_w is None and w.ci_method == "none" and w.covered_s == 0.0
    assert any("no calibrated battery power" in msg for msg in w.warnings)
