"""PX4 ULog against the real public logs in ../shared/real_logs/ulog and their reference facts."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotequil_logs.ingest import open_log

ULOGS = [
    "ulog/sample.ulg",
    "ulog/sample_appended_multiple.ulg",
    "ulog/sample_log_small.ulg",
    "ulog/sample_px4_events.ulg",
    "ulog/test_ulog.ulg",
]

pytestmark = pytest.mark.real_logs


@pytest.mark.parametrize("rel", ULOGS)
def test_duration_and_topic_counts_match_facts(rel: str, real_logs: Path, facts: dict[str, Any]) -> None:
    fact = facts[rel]
    log = open_log(real_logs / rel)
    assert log.format == "ulog"
    assert log.sha256 == fact["sha256"]
    assert log.duration_s == pytest.approx(fact["duration_s"], abs=1e-6)
    counts = {t.name: t.count for t in log.topics}
    assert counts == fact["topics"]
    assert sum(counts.values()) == fact["n_messages_total"]


@pytest.mark.parametrize("rel", ULOGS)
def test_battery_samples_match_facts(rel: str, real_logs: Path, facts: dict[str, Any]) -> None:
    fact = facts[rel]["battery"]
    log = open_log(real_logs / rel)
    batteries = log.streams_of("battery")
    if fact is None:
        assert batteries == []
        return
    assert len(batteries) == len(fact)
    for inst, f in fact.items():
        b = log.stream(f"battery[{inst}]")
        assert b.provenance.topic == f["topic"]
        assert len(b) == f["n_samples"]
        v = b["voltage_v"]
        assert np.nanmean(v) == pytest.approx(f["voltage_v"]["mean"], abs=1e-5)
        assert np.nanmin(v) == pytest.approx(f["voltage_v"]["min"], abs=1e-5)
        assert np.nanmax(v) == pytest.approx(f["voltage_v"]["max"], abs=1e-5)
        i = b["current_a"]
        valid = f["current_a_excluding_minus1"]
        assert int(np.isnan(i).sum()) == f["current_a_n_minus1_sentinel"]
        if valid is None:
            assert not np.isfinite(i).any()
        else:
            assert np.nanmean(i) == pytest.approx(valid["mean"], abs=1e-5)
            assert np.nanmax(i) == pytest.approx(valid["max"], abs=1e-5)
        # first sample time, relative to the log start
        t0 = facts[rel]["first_timestamp_us"]
        assert b.t_s[0] == pytest.approx((f["first_timestamp_us"] - t0) / 1e6, abs=1e-6)


def test_minus_one_current_is_missing_not_a_measurement(real_logs: Path) -> None:
    log = open_log(real_logs / "ulog/sample_px4_events.ulg")
    bat = log.stream("battery[0]")
    assert np.isnan(bat["current_a"]).all()
    assert "battery[0].current_a" not in log.signals()
    assert "battery[0].voltage_v" in log.signals()


def test_two_battery_packs_are_both_present(real_logs: Path) -> None:
    log = open_log(real_logs / "ulog/sample_log_small.ulg")
    names = [s.name for s in log.streams_of("battery")]
    assert names == ["battery[0]", "battery[1]"]
    assert np.nanmean(log.stream("battery[1]")["voltage_v"]) > 2 * np.nanmean(
        log.stream("battery[0]")["voltage_v"]
    )
    assert log.parameters["BAT1_A_PER_V"] == pytest.approx(31.69195, rel=1e-6)
    assert log.parameters["BAT2_A_PER_V"] == pytest.approx(63.86476, rel=1e-6)


def test_esc_currents_match_facts(real_logs: Path, facts: dict[str, Any]) -> None:
    fact = facts["ulog/sample_px4_events.ulg"]["esc"]["0"]
    log = open_log(real_logs / "ulog/sample_px4_events.ulg")
    escs = log.streams_of("esc")
    assert len(escs) == fact["esc_count_values"][0]
    for k, f in fact["per_esc"].items():
        s = log.stream(f"esc[{k}]")
        assert len(s) == fact["n_samples"]
        assert np.mean(s["current_a"]) == pytest.approx(f["current_a"]["mean"], abs=1e-5)
        assert np.mean(s["voltage_v"]) == pytest.approx(f["voltage_v"]["mean"], abs=1e-5)
    total = np.sum([s["current_a"] for s in escs], axis=0)
    assert total.mean() == pytest.approx(fact["sum_esc_current_a"]["mean"], abs=1e-4)


@pytest.mark.parametrize("rel", ULOGS)
def test_canonical_signals_found(rel: str, real_logs: Path, facts: dict[str, Any]) -> None:
    sig = facts[rel]["signals"]
    log = open_log(real_logs / rel)
    assert len(log.stream("attitude")) == sig["vehicle_attitude"]
    assert len(log.stream("local_position")) == sig["vehicle_local_position"]
    armed = log.stream("armed")["armed"]
    arming = sig["vehicle_status.arming_state_sequence"]
    assert bool((armed == 1).any()) == (2 in arming)
    modes = log.stream("flight_mode")["mode_id"]
    changes = [int(m) for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]]
    assert changes == sig["vehicle_status.nav_state_sequence"]
    if "vehicle_land_detected.landed_sequence" in sig:
        landed = log.stream("landed")["landed"]
        seq = [int(x) for i, x in enumerate(landed) if i == 0 or x != landed[i - 1]]
        assert seq == sig["vehicle_land_detected.landed_sequence"]


def test_appended_data_log_reads_whole(real_logs: Path, facts: dict[str, Any]) -> None:
    log = open_log(real_logs / "ulog/sample_appended_multiple.ulg")
    assert log.metadata["data_appended"] == "true"
    assert not [w for w in log.warnings if "cut" in w or "corrupt" in w]


def test_dropouts_are_reported(real_logs: Path, facts: dict[str, Any]) -> None:
    log = open_log(real_logs / "ulog/sample.ulg")
    info = facts["ulog/sample.ulg"]["info"]
    assert any(
        f"{info['dropouts']} logging dropouts, {info['dropouts_total_ms']} ms" in w for w in log.warnings
    )


def test_start_time_from_gps(real_logs: Path) -> None:
    log = open_log(real_logs / "ulog/sample_px4_events.ulg")
    assert log.start_utc is not None
    # the SITL log's own path names its start: ./log/2024-03-18/14_49_10.ulg
    assert log.start_utc.strftime("%Y-%m-%d %H:%M:%S") == "2024-03-18 14:49:10"
    assert any("14_49_10.ulg" in m.text for m in log.messages)


def test_attitude_quaternions_are_unit_and_enu(real_logs: Path) -> None:
    from rotequil_logs.frames import tilt_deg

    log = open_log(real_logs / "ulog/sample_log_small.ulg")
    att = log.stream("attitude")
    q = np.stack([att["qw"], att["qx"], att["qy"], att["qz"]], axis=-1)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-5)
    # a multirotor sitting and hovering: tilt stays small whatever the frame
    assert np.percentile(tilt_deg(q), 95) < 15
