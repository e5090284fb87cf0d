"""Flight phases (issue 10 item 3; issue 14 item 4's transit rule)."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotequil_logs.errors import MissingSignalError
from rotequil_logs.ingest import open_log
from rotequil_logs.kinematics import formation_kinematics
from rotequil_logs.model.params import SystemParams
from rotequil_logs.options import SegmentationOptions
from rotequil_logs.results import Phase
from rotequil_logs.segment import analyse, segment
from rotequil_logs.streams import FlightLog, Provenance, Stream
from rotequil_logs.timeline import align, join
from rotequil_logs.vocab import PHASE_NAMES

from .synth import Profile, mocap_log, rotating_profile, static_two_hovers, vehicle_log

CAMPAIGN = Path(__file__).resolve().parents[2] / "sample_data" / "campaign"
PARAMS = SystemParams(quad_mass_kg=0.45, payload_mass_kg=0.25, tether_length_m=1.4, rotor_radius_m=0.064)
OPTIONS = SegmentationOptions()


def assert_tiles(phases: tuple[Phase, ...], duration: float) -> None:
    assert phases[0].start_s == 0.0
    assert phases[-1].end_s == pytest.approx(duration, abs=1e-9)
    for a, b in itertools.pairwise(phases):
        assert a.end_s == b.start_s
        assert a.name != b.name
    assert all(p.end_s > p.start_s for p in phases)
    assert all(p.name in PHASE_NAMES for p in phases)


def assert_matches(phases: tuple[Phase, ...], expected: list[tuple[str, float, float]], tol_s: float) -> None:
    assert [p.name for p in phases] == [n for n, _, _ in expected], phases
    for p, (_, a, b) in zip(phases, expected, strict=True):
        assert abs(p.start_s - a) <= tol_s, (p, a)
        assert abs(p.end_s - b) <= tol_s, (p, b)


def test_rotating_flight_with_mocap() -> None:
    p = rotating_profile()
    v = vehicle_log(p)
    m = mocap_log(p, t_start=2.7, utc_error_s=0.5)
    log = join(v, [(m, align(v, m, vehicle="quad1"))])
    _kin, phases = analyse(log, vehicle="quad1", params=PARAMS, options=OPTIONS)
    assert_tiles(phases, log.duration_s)
    assert_matches(phases, p.phases(), 0.5)


def test_rotating_flight_from_the_vehicle_log_alone() -> None:
    p = rotating_profile()
    _, phases = analyse(vehicle_log(p, seed=11), vehicle="quad1", params=PARAMS, options=OPTIONS)
    assert_matches(phases, p.phases(), 0.5)


def test_static_flight_with_two_hovers_and_no_state_streams() -> None:
    p = static_two_hovers()
    with_state = segment(vehicle_log(p), kinematics=None, options=OPTIONS)
    assert_matches(with_state, p.phases(), 0.5)
    # trajectory only (no armed/landed): the altitude alone places take-off and landing
    bare = segment(vehicle_log(p, states=False), kinematics=None, options=OPTIONS)
    assert_matches(bare, p.phases(), 0.5)


def test_min_hover_is_honoured() -> None:
    p = static_two_hovers()
    phases = segment(vehicle_log(p), kinematics=None, options=SegmentationOptions(min_hover_s=16.0))
    assert [x.name for x in phases].count("hover") == 1  # the 15 s hover is too short now


def test_flight_that_never_takes_off() -> None:
    p = Profile(knots=[(0.0, 0.05, 0.0), (40.0, 0.05, 0.0)], names=["ground"])
    v = vehicle_log(p, states=False)
    streams = {**v.streams}
    t = np.arange(0.0, 40.0, 0.1)
    prov = Provenance("x", "", "state")
    streams["armed"] = Stream("armed", t, {"armed": ((t > 5) & (t < 30)).astype(float)}, prov)
    # the land detector even says "flying" for 2 s (a hop the altitude does not confirm)
    streams["landed"] = Stream("landed", t, {"landed": 1.0 - ((t > 10) & (t < 12)).astype(float)}, prov)
    log = dataclasses.replace(v, streams=streams)
    assert segment(log, kinematics=None, options=OPTIONS) == (Phase("ground", 0.0, v.duration_s),)


def test_log_starting_mid_air() -> None:
    p = Profile(
        knots=[(0.0, 2.0, 0.0), (20.0, 2.0, 0.0), (25.0, 0.05, 0.0), (32.0, 0.05, 0.0)],
        names=["hover", "landing", "ground"],
    )
    for states in (True, False):
        phases = segment(vehicle_log(p, states=states), kinematics=None, options=OPTIONS)
        assert_tiles(phases, p.duration_s)
        assert "takeoff" not in [x.name for x in phases]
        assert_matches(phases, p.phases(), 0.5)


@pytest.mark.parametrize(
    ("z_amplitude_m", "expected"),
    [(0.0, "hover"), (0.4, "transit")],
)
def test_trajectory_only_log_in_the_air_throughout_is_one_phase(z_amplitude_m: float, expected: str) -> None:
    """A Crazyflie-like log: own position and the payload's, no state, airborne from start to end."""
    t = np.arange(0.0, 30.0, 0.02)
    rng = np.random.default_rng(4)
    x = 0.05 * t  # it translates slowly
    z = 0.8 + z_amplitude_m * np.sin(2 * np.pi * t / 10.0) + 0.003 * rng.standard_normal(t.size)
    prov = Provenance("cf3_02", "", "ctrl")
    lp = Stream("local_position", t, {"x_m": x, "y_m": 0 * t, "z_m": z}, prov)
    pl = Stream("pose[payload]", t, {"x_m": x, "y_m": 0 * t + 0.2, "z_m": z - 0.45}, prov)
    log = FlightLog(
        Path("cf3_02"), "crazyflie", "", float(t[-1]), streams={"local_position": lp, "pose[payload]": pl}
    )
    kin, phases = analyse(log, vehicle="cf3", params=SystemParams(tether_length_m=0.5), options=OPTIONS)
    assert phases == (Phase(expected, 0.0, log.duration_s),)  # type: ignore[arg-type]
    assert kin.beta_source == "mocap"
    assert kin.stream is not None
    assert float(np.nanmedian(kin.stream["beta_deg"])) == pytest.approx(
        np.degrees(np.arctan2(0.2, 0.45)), abs=0.1
    )


def test_mocap_overlapping_only_half_the_flight() -> None:
    p = rotating_profile()
    v = vehicle_log(p)
    m = mocap_log(p, t_start=30.0, utc_error_s=None)  # recording started mid-hover
    a = align(v, m, vehicle="quad1")
    assert abs(a.offset_s - 30.0) < 0.05
    kin, phases = analyse(join(v, [(m, a)]), vehicle="quad1", params=PARAMS, options=OPTIONS)
    assert_tiles(phases, v.duration_s)
    assert_matches(phases, p.phases(), 0.5)
    assert kin.beta_source == "mocap"
    assert kin.stream is not None
    s = kin.stream
    assert np.isnan(s["beta_deg"][s.t_s < 29.0]).all()  # nothing measured before the recording
    sel = (s.t_s > 31.0) & (s.t_s < 46.0)
    assert abs(float(np.nanmean(s["beta_deg"][sel])) - p.beta_deg) < 0.5


def test_no_altitude_and_no_state_is_an_error() -> None:
    p = rotating_profile()
    v = vehicle_log(p, states=False)
    bare = dataclasses.replace(v, streams={"attitude": v.stream("attitude")})
    with pytest.raises(
        MissingSignalError, match=r"without an altitude \(local_position\).*streams found: attitude"
    ):
        segment(bare, kinematics=None, options=OPTIONS)


def test_events_only_flight_is_transit() -> None:
    p = rotating_profile()
    v = vehicle_log(p)
    log = dataclasses.replace(v, streams={k: s for k, s in v.streams.items() if k in ("armed", "landed")})
    names = [x.name for x in segment(log, kinematics=None, options=OPTIONS)]
    assert names == ["ground", "transit", "ground"]


@settings(max_examples=25, deadline=None)
@given(
    levels=st.lists(st.floats(0.0, 4.0), min_size=2, max_size=6),
    rates=st.lists(st.sampled_from([0.0, 0.0, 1.2, -2.0]), min_size=6, max_size=6),
    lengths=st.lists(st.floats(0.5, 15.0), min_size=6, max_size=6),
    states=st.booleans(),
    seed=st.integers(0, 1000),
    start_z=st.sampled_from([0.05, 0.05, 1.5]),
    end_z=st.sampled_from([0.05, 0.05, 2.0]),
)
def test_phases_tile_the_timeline(
    levels: list[float],
    rates: list[float],
    lengths: list[float],
    states: bool,
    seed: int,
    start_z: float,
    end_z: float,
) -> None:
    knots = [(0.0, start_z, 0.0)]
    t = 0.0
    for i, z in enumerate([*levels, end_z]):
        t += lengths[i % len(lengths)]
        knots.append((t, z, rates[i % len(rates)] if 0 < i < len(levels) else 0.0))
    p = Profile(knots=knots, names=["transit"] * (len(knots) - 1))
    v = vehicle_log(p, states=False, seed=seed)
    if states:
        t10 = np.arange(0.0, v.duration_s, 0.1)
        landed = (np.interp(t10, [k[0] for k in knots], [k[1] for k in knots]) < 0.2).astype(float)
        v = dataclasses.replace(
            v,
            streams={
                **v.streams,
                "landed": Stream("landed", t10, {"landed": landed}, Provenance("x", "", "l")),
            },
        )
    kin = formation_kinematics(v, vehicle="quad1", params=PARAMS)
    phases = segment(v, kinematics=kin, options=OPTIONS)
    assert_tiles(phases, v.duration_s)


@pytest.mark.parametrize("flight", ["rot_b60", "static_b45", "rot_b45", "static_b60"])
def test_sample_campaign_phases(flight: str) -> None:
    d = CAMPAIGN / "logs" / flight
    truth = json.loads((d / "truth.json").read_text())
    params = SystemParams(**truth["system"])
    mocap = open_log(d / f"{flight}_mocap.bag")
    for vehicle in ("quad1", "quad2"):
        own = open_log(d / f"{flight}_{vehicle}.ulg")
        log = join(own, [(mocap, align(own, mocap, vehicle=vehicle))])
        _, phases = analyse(log, vehicle=vehicle, params=params, options=OPTIONS)
        assert_tiles(phases, own.duration_s)
        expected = [(q["name"], q["start_s"], q["end_s"]) for q in truth["vehicles"][vehicle]["phases"]]
        assert_matches(phases, expected, 0.5)


def test_armed_throughout_falls_back_to_the_altitude() -> None:
    """A log armed from its first sample to its last still shows the take-off and landing inside it."""
    p = static_two_hovers()
    v = vehicle_log(p, states=False)
    t = np.arange(0.0, v.duration_s, 0.1)
    armed = Stream("armed", t, {"armed": np.ones_like(t)}, Provenance("x", "", "status"))
    log = dataclasses.replace(v, streams={**v.streams, "armed": armed})
    assert_matches(segment(log, kinematics=None, options=OPTIONS), p.phases(), 0.5)
