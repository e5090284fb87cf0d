"""Clock alignment of a flight's sources (issue 10 item 1)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.errors import AlignmentError, RotequilError
from rotequil_logs.ingest import open_log
from rotequil_logs.streams import FlightLog, Provenance, Stream
from rotequil_logs.timeline import align, join, shift

from .synth import mocap_log, rotating_profile, static_two_hovers, vehicle_log

CAMPAIGN = Path(__file__).resolve().parents[2] / "sample_data" / "campaign"


def test_unknown_clock_offset_found_within_50_ms() -> None:
    p = rotating_profile()
    v = vehicle_log(p)
    for offset in (3.217, 0.731, 11.05):
        m = mocap_log(p, t_start=offset, utc_error_s=None, seed=int(offset * 1000))
        a = align(v, m, vehicle="quad1")
        assert abs(a.offset_s - offset) < 0.05, (offset, a)
        assert a.method == "xcorr:local_position~pose[quad1]"
        assert 0.9 <= a.confidence <= 1.0


def test_wrong_absolute_clock_is_overruled_and_reported() -> None:
    p = rotating_profile()
    v = vehicle_log(p)
    m = mocap_log(p, t_start=2.5, utc_error_s=0.6)  # its UTC runs 0.6 s ahead
    a = align(v, m, vehicle="quad1")
    assert abs(a.offset_s - 2.5) < 0.05
    assert a.method.startswith("xcorr:")
    assert "start_utc says" in a.detail


def test_agreeing_absolute_clock_is_used() -> None:
    p = rotating_profile()
    v = vehicle_log(p)
    m = mocap_log(p, t_start=2.5, utc_error_s=0.0)
    a = align(v, m, vehicle="quad1")
    assert a.method == "utc"
    assert a.offset_s == pytest.approx(2.5, abs=1e-9)
    assert a.confidence >= 0.9


def test_forced_offset_is_taken_as_given() -> None:
    p = rotating_profile()
    a = align(vehicle_log(p), mocap_log(p, t_start=2.5), vehicle="quad1", forced_offset_s=1.25, name="m")
    assert (a.source, a.offset_s, a.method, a.confidence) == ("m", 1.25, "forced", 1.0)


def test_mocap_overlapping_half_the_flight() -> None:
    p = rotating_profile()
    v = vehicle_log(p)
    m = mocap_log(p, t_start=32.0, t_end=p.duration_s, utc_error_s=None)  # the second half only
    a = align(v, m, vehicle="quad1")
    assert abs(a.offset_s - 32.0) < 0.05
    first = mocap_log(p, t_start=1.3, t_end=34.0, utc_error_s=None)  # the first half only
    assert abs(align(v, first, vehicle="quad1").offset_s - 1.3) < 0.05


def test_two_vehicle_logs_align_on_altitude() -> None:
    p = static_two_hovers()
    q1 = vehicle_log(p, vehicle=1, seed=3)
    q2 = vehicle_log(p, vehicle=2, seed=4, t_start=1.7, source="synth_quad2.ulg", start_utc=None)
    a = align(q1, q2, vehicle="quad1")
    assert a.method == "xcorr:local_position.z_m"
    assert abs(a.offset_s - 1.7) < 0.05


def _z_log(name: str, t: np.ndarray, z: np.ndarray) -> FlightLog:
    s = Stream("local_position", t, {"x_m": 0 * t, "y_m": 0 * t, "z_m": z}, Provenance(name, "", "lp"))
    return FlightLog(Path(name), "ulog", "", float(t[-1]), streams={s.name: s})


def test_flat_signals_are_refused() -> None:
    t = np.arange(0.0, 60.0, 0.02)
    rng = np.random.default_rng(0)
    a = _z_log("a.ulg", t, 0.01 * rng.standard_normal(t.size))
    b = _z_log("b.bag", t, 0.01 * rng.standard_normal(t.size))
    with pytest.raises(AlignmentError, match=r"flat.*--offset b\.bag=SECONDS"):
        align(a, b, vehicle="quad1")


def test_two_similar_peaks_are_refused() -> None:
    # the same bobbing altitude every 12 s: any whole period matches as well as another
    t = np.arange(0.0, 72.0, 0.02)
    z = 1.0 + 0.5 * np.sin(2 * np.pi * t / 12.0)
    a = _z_log("a.ulg", t, z)
    tb = np.arange(0.0, 48.0, 0.02)
    b = _z_log("b.bag", tb, 1.0 + 0.5 * np.sin(2 * np.pi * (tb + 3.0) / 12.0))
    with pytest.raises(AlignmentError, match=r"ambiguous.*--offset b\.bag=SECONDS") as err:
        align(a, b, vehicle="quad1")
    assert isinstance(err.value, RotequilError) and isinstance(err.value, ValueError)
    assert str(err.value).count(". ") == 0  # one sentence


def test_too_little_overlap_is_refused() -> None:
    p = rotating_profile()
    m = mocap_log(p, t_start=5.0, t_end=11.0, utc_error_s=None)
    with pytest.raises(AlignmentError, match="less than the 10 s needed"):
        align(vehicle_log(p), m, vehicle="quad1")


def test_no_shared_signal_and_no_clock_is_refused() -> None:
    p = rotating_profile()
    v = vehicle_log(p)
    m = mocap_log(p, t_start=2.0, utc_error_s=None, names=("other1", "other2"))
    bare = dataclasses.replace(m, streams={k: s for k, s in m.streams.items() if k != "pose[payload]"})
    with pytest.raises(AlignmentError, match="share no position signal"):
        align(v, bare, vehicle="quad1")


def test_shift_moves_every_time_and_keeps_absolute_time() -> None:
    p = rotating_profile()
    v = vehicle_log(p)
    s = shift(v, 2.5)
    assert s.stream("local_position").t_s[0] == pytest.approx(v.stream("local_position").t_s[0] + 2.5)
    assert v.start_utc is not None and s.start_utc is not None
    assert (v.start_utc - s.start_utc).total_seconds() == pytest.approx(2.5)
    assert s.duration_s == v.duration_s


def test_join_keeps_names_unique_and_provenance() -> None:
    p = rotating_profile()
    q1 = vehicle_log(p, vehicle=1)
    q2 = vehicle_log(p, vehicle=2, seed=5, source="synth_quad2.ulg")
    m = mocap_log(p, t_start=3.0, utc_error_s=None)
    a_m, a_2 = align(q1, m, vehicle="quad1"), align(q1, q2, vehicle="quad1")
    j = join(q1, [(m, a_m), (q2, a_2)])
    assert {
        "local_position",
        "attitude",
        "pose[quad1]",
        "pose[payload]",
        "local_position@synth_quad2",
    } <= set(j.streams)
    assert j.stream("local_position").provenance.source == "synth_quad1.ulg"
    assert j.stream("local_position@synth_quad2").provenance.source == "synth_quad2.ulg"
    # the mocap samples now sit on the vehicle's timeline
    pm = j.stream("pose[quad1]")
    assert pm.t_s[0] == pytest.approx(a_m.offset_s)
    k = int(np.searchsorted(pm.t_s, 30.0))
    lp = j.stream("local_position")
    assert np.interp(pm.t_s[k], lp.t_s, lp["z_m"]) == pytest.approx(pm["z_m"][k], abs=0.03)
    assert j.duration_s == q1.duration_s
    assert any("synth_mocap.bag" in v for v in j.metadata.values())


@pytest.mark.parametrize("flight", ["rot_b60", "static_b45", "rot_b45", "static_b60"])
def test_sample_campaign_clock_offsets(flight: str) -> None:
    d = CAMPAIGN / "logs" / flight
    truth = json.loads((d / "truth.json").read_text())
    off = truth["clock_offsets"]["offsets_s"]  # t_sim = log t + offset
    q1, q2, mocap = (open_log(d / f"{flight}_{n}") for n in ("quad1.ulg", "quad2.ulg", "mocap.bag"))
    a = align(q1, mocap, vehicle="quad1")
    assert abs(a.offset_s - (off["mocap"] - off["quad1"])) < 0.05
    assert a.method.startswith("xcorr:")  # the mocap clock is off UTC in the sample, so UTC is overruled
    assert abs(truth["mocap"]["clock_error_s"]) > 0.1
    b = align(q2, mocap, vehicle="quad2")
    assert abs(b.offset_s - (off["mocap"] - off["quad2"])) < 0.05
    c = align(q1, q2, vehicle="quad1")
    assert abs(c.offset_s - (off["quad2"] - off["quad1"])) < 0.05
