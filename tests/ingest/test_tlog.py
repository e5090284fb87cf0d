"""MAVLink .tlog: the shared contract, several systems in one log, the real vtol.tlog, bad input.

Known tlogs are written in the test with rotequil_logs.sim.tlog_writer, i.e. pymavlink's own
MAVLink encoder, each packet preceded by its 8-byte big-endian microsecond arrival time.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from rotequil_logs.errors import CorruptLogError, InputFileError, MissingSignalError
from rotequil_logs.frames import tilt_deg, yaw_deg
from rotequil_logs.ingest import guess_format, open_log
from rotequil_logs.sim.tlog_writer import TlogWriter
from rotequil_logs.streams import FlightLog

from .contract import ReaderContract
from .known_flight import KNOWN

START_US = 1_700_000_000_000_000  # 2023-11-14T22:13:20Z
ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED
CUSTOM = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
runner = CliRunner()


def _us(t: float) -> int:
    return START_US + round(t * 1e6)


def write_known_tlog(
    path: Path,
    *,
    system: int = 1,
    mavlink2: bool = True,
    current_scale: float = 1.0,
    extra_systems: tuple[int, ...] = (),
) -> Path:
    """KNOWN as a ground station records it: MAVLink NED/FRD, mV / cA, heartbeats from the GCS too."""
    t = KNOWN.t_s
    tb = KNOWN.t_battery_s
    ned = KNOWN.position_ned_m(t)
    vned = KNOWN.velocity_ned_m_s(t)
    events: list[tuple[float, int, str, int, int, dict[str, Any]]] = []

    def add(ts: float, name: str, sysid: int = system, comp: int = 1, **fields: Any) -> None:
        events.append((ts, len(events), name, sysid, comp, fields))

    for sysid in (system, *extra_systems):
        scale = current_scale if sysid == system else 2.0
        n_hb = int(KNOWN.duration_s) + 1
        for k in range(n_hb):
            armed = 2 <= k < 18
            add(
                float(k),
                "HEARTBEAT",
                sysid,
                type=2,
                autopilot=3,
                base_mode=CUSTOM | (ARMED if armed else 0),
                custom_mode=5 if k < 10 else 2,  # LOITER, then ALT_HOLD
                system_status=4,
            )
        for ts in tb:
            add(
                float(ts),
                "SYS_STATUS",
                sysid,
                voltage_battery=round(float(KNOWN.voltage_v(ts)) * 1000),
                current_battery=round(float(KNOWN.current_a(ts)) * scale * 100),
                battery_remaining=80,
            )
        if sysid != system:
            continue
        for i, ts in enumerate(t):
            add(
                float(ts),
                "ATTITUDE",
                time_boot_ms=round(5000 + ts * 1000),
                roll=math.radians(float(KNOWN.euler_ned_frd_deg(np.array([ts]))[0][0])),
                pitch=math.radians(float(KNOWN.euler_ned_frd_deg(np.array([ts]))[1][0])),
                yaw=math.radians(float(KNOWN.euler_ned_frd_deg(np.array([ts]))[2][0])),
            )
            add(
                float(ts),
                "LOCAL_POSITION_NED",
                time_boot_ms=round(5000 + ts * 1000),
                x=float(ned[i, 0]),
                y=float(ned[i, 1]),
                z=float(ned[i, 2]),
                vx=float(vned[i, 0]),
                vy=float(vned[i, 1]),
                vz=float(vned[i, 2]),
            )
        add(0.05, "STATUSTEXT", severity=6, text="ArduCopter V4.5.7 (2a3dc4b7)")
        add(0.06, "STATUSTEXT", severity=4, text="PreArm: battery low")
        add(
            0.1,
            "PARAM_VALUE",
            param_id="BATT_AMP_PERVLT",
            param_value=17.0,
            param_type=9,
            param_count=2,
            param_index=0,
        )
        add(
            0.1,
            "PARAM_VALUE",
            param_id="BATT_AMP_OFFSET",
            param_value=0.25,
            param_type=9,
            param_count=2,
            param_index=1,
        )
        add(
            12.0,
            "PARAM_VALUE",
            param_id="BATT_AMP_OFFSET",
            param_value=0.5,
            param_type=9,
            param_count=2,
            param_index=1,
        )
    # the ground station's own heartbeat (sysid 255, MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID)
    for k in range(int(KNOWN.duration_s)):
        add(k + 0.5, "HEARTBEAT", 255, 190, type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=0)
    events.sort(key=lambda e: (e[0], e[1]))
    with TlogWriter(path, mavlink2=mavlink2) as w:
        for ts, _, name, sysid, comp, fields in events:
            w.write(_us(ts), name, system=sysid, component=comp, **fields)
    return path


class TestTlogContract(ReaderContract):
    format_name = "tlog"

    def write_known(self, directory: Path) -> Path:
        return write_known_tlog(directory / "known.tlog")


@pytest.fixture
def known(tmp_path: Path) -> Path:
    return write_known_tlog(tmp_path / "known.tlog")


# --- written-in-test logs ---------------------------------------------------------------------


def test_time_base_heartbeat_armed_and_modes(known: Path) -> None:
    log = open_log(known)
    assert log.start_utc is not None
    assert log.start_utc.timestamp() == pytest.approx(START_US / 1e6)
    assert log.duration_s == pytest.approx(20.0)
    armed = log.stream("armed")
    assert armed.provenance.topic == "HEARTBEAT[0]"
    assert len(armed) == 21  # the GCS heartbeats are not the vehicle's
    np.testing.assert_array_equal(armed["armed"], [(2 <= k < 18) * 1.0 for k in range(21)])
    mode = log.stream("flight_mode")
    assert {mode.labels["mode_id"][int(m)] for m in mode["mode_id"]} == {"LOITER", "ALT_HOLD"}
    assert log.metadata["vehicle_type"] == "QUADROTOR"
    assert log.metadata["autopilot"] == "ARDUPILOTMEGA"
    assert log.metadata["software"] == "ArduCopter V4.5.7 (2a3dc4b7)"
    assert log.metadata["vehicles"] == "sysid1"
    assert log.warnings == ()


def test_parameters_and_text_messages(known: Path) -> None:
    log = open_log(known)
    assert log.parameters == {"BATT_AMP_PERVLT": pytest.approx(17.0), "BATT_AMP_OFFSET": pytest.approx(0.25)}
    ((t_change, name, value),) = log.parameter_changes
    assert t_change == pytest.approx(12.0)
    assert name == "BATT_AMP_OFFSET"
    assert value == pytest.approx(0.5)
    assert [(m.level, m.text) for m in log.messages] == [
        ("info", "ArduCopter V4.5.7 (2a3dc4b7)"),
        ("warning", "PreArm: battery low"),
    ]


def test_topics_are_listed_per_system(known: Path) -> None:
    log = open_log(known)
    counts = {t.name: t.count for t in log.topics}
    assert counts["sysid1/SYS_STATUS"] == len(KNOWN.t_battery_s)
    assert counts["sysid1/HEARTBEAT"] == 21
    assert counts["sysid255/HEARTBEAT"] == 20
    info = next(t for t in log.topics if t.name == "sysid1/ATTITUDE")
    assert info.type == "ATTITUDE"
    assert info.rate_hz == pytest.approx(10.0)


def test_mavlink1_tlog_reads_the_same(tmp_path: Path) -> None:
    v1 = open_log(write_known_tlog(tmp_path / "v1.tlog", mavlink2=False))
    v2 = open_log(write_known_tlog(tmp_path / "v2.tlog"))
    for kind in ("battery[0]", "local_position", "attitude", "armed"):
        a, b = v1.stream(kind), v2.stream(kind)
        np.testing.assert_array_equal(a.t_s, b.t_s)
        for c in a.columns:
            np.testing.assert_array_equal(a[c], b[c])


@pytest.mark.parametrize("env", [None, "1"])
def test_reading_leaves_pymavlink_environment_as_it_was(
    known: Path, env: str | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """pymavlink picks its parser from os.environ and a module global: both are restored."""
    from pymavlink import mavutil

    if env is None:
        monkeypatch.delenv("MAVLINK20", raising=False)
    else:
        monkeypatch.setenv("MAVLINK20", env)
    mavutil.set_dialect("ardupilotmega")
    before = mavutil.mavlink
    log = open_log(known)
    assert len(log.stream("attitude")) == len(KNOWN.t_s)
    assert os.environ.get("MAVLINK20") == env
    assert mavutil.mavlink.__name__ == before.__name__


def test_two_systems_are_two_vehicles(tmp_path: Path) -> None:
    path = write_known_tlog(tmp_path / "two.tlog", extra_systems=(2,))
    log = open_log(path)
    # sysid 1 sends attitude and position too: it has the most messages
    assert log.metadata["system_id"] == "1"
    assert log.metadata["vehicles"] == "sysid1, sysid2"
    assert any("holds 2 vehicles" in w and "sysid2" in w and "--vehicle" in w for w in log.warnings)
    tb = KNOWN.t_battery_s
    assert np.nanmean(log.stream("battery[0]")["current_a"]) == pytest.approx(KNOWN.current_a(tb).mean())
    for pick in ("2", "sysid2", "SYS2"):
        other = open_log(path, vehicle=pick)
        assert other.metadata["system_id"] == "2"
        assert other.warnings == ()
        bat = other.stream("battery[0]")
        assert np.nanmean(bat["current_a"]) == pytest.approx(2.0 * KNOWN.current_a(tb).mean())
        assert "attitude" not in other.streams
    counts = {t.name: t.count for t in log.topics}
    assert counts["sysid2/SYS_STATUS"] == counts["sysid1/SYS_STATUS"] == len(tb)
    assert "sysid2/ATTITUDE" not in counts


def test_vehicle_that_is_not_in_the_log_is_a_clear_error(tmp_path: Path) -> None:
    path = write_known_tlog(tmp_path / "two.tlog", extra_systems=(2,))
    with pytest.raises(MissingSignalError, match=r"no vehicle with system id 7 .* sysid1 \(.*sysid2"):
        open_log(path, vehicle="sysid7")
    with pytest.raises(MissingSignalError, match=r"several vehicles .* 'quad1' is not a system id"):
        open_log(path, vehicle="quad1")
    # the GCS (sysid 255) is not a vehicle
    with pytest.raises(MissingSignalError, match="system id 255"):
        open_log(path, vehicle="255")


def test_a_name_labels_the_only_vehicle(known: Path) -> None:
    log = open_log(known, vehicle="quad1")
    assert log.metadata["vehicle"] == "quad1"
    assert log.metadata["system_id"] == "1"


def test_cli_vehicle_selects_a_system(tmp_path: Path) -> None:
    path = write_known_tlog(tmp_path / "two.tlog", extra_systems=(2,))
    res = runner.invoke(app, ["info", str(path), "--json", "--vehicle", "sysid2"])
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["format"] == "tlog"
    assert doc["metadata"]["system_id"] == "2"
    assert "attitude.qw" not in doc["signals"]
    bad = runner.invoke(app, ["info", str(path), "--vehicle", "sysid9"])
    assert bad.exit_code == 2
    assert "no vehicle with system id 9" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_battery_status_cells_instances_and_sentinels(tmp_path: Path) -> None:
    path = tmp_path / "bat.tlog"
    with TlogWriter(path) as w:
        for k in range(10):
            ts = _us(k * 0.5)
            w.write(ts, "HEARTBEAT", type=2, autopilot=3, base_mode=CUSTOM, custom_mode=0)
            w.write(ts, "SYS_STATUS", voltage_battery=11111, current_battery=111)
            w.write(
                ts + 10,
                "BATTERY_STATUS",
                id=0,
                voltages=[4100, 4100, 4100, 4000] + [65535] * 6,
                current_battery=1234 if k % 2 else -1,
                current_consumed=10 * k,
                battery_remaining=90,
            )
            # a pack without cell voltages: the total in cell 0, above 65.534 V split over cells 0 and 1
            w.write(
                ts + 20,
                "BATTERY_STATUS",
                id=1,
                voltages=[65534, 4466] + [65535] * 8,
                current_battery=500,
                current_consumed=-1,
                battery_remaining=-1,
            )
    log = open_log(path)
    b0, b1 = log.stream("battery[0]"), log.stream("battery[1]")
    assert b0.provenance.topic == "BATTERY_STATUS[0]"  # preferred over SYS_STATUS
    np.testing.assert_allclose(b0["voltage_v"], 16.3)
    np.testing.assert_allclose(b0["current_a"][1::2], 12.34)
    assert np.isnan(b0["current_a"][0::2]).all()  # -1: not measured
    np.testing.assert_allclose(b0["firmware_discharged_mah"], 10.0 * np.arange(10))
    np.testing.assert_allclose(b0["remaining_frac"], 0.9)
    np.testing.assert_allclose(b1["voltage_v"], 70.0)
    assert np.isnan(b1["remaining_frac"]).all() and np.isnan(b1["firmware_discharged_mah"]).all()


def test_unknown_sys_status_values_are_missing_with_a_warning(tmp_path: Path) -> None:
    path = tmp_path / "nobat.tlog"
    with TlogWriter(path) as w:
        for k in range(20):
            w.write(_us(k * 0.2), "HEARTBEAT", type=1, autopilot=3, base_mode=CUSTOM, custom_mode=19)
            w.write(_us(k * 0.2), "SYS_STATUS", voltage_battery=0 if k % 2 else 65535, current_battery=-1)
    log = open_log(path)
    bat = log.stream("battery[0]")
    assert len(bat) == 20
    assert bat.valid_columns() == []
    assert not log.has_signal("battery", "voltage_v")
    assert any(
        "battery[0] (SYS_STATUS[0]) has 20 samples" in w and "no battery measurements" in w
        for w in log.warnings
    )
    assert log.stream("flight_mode").labels["mode_id"][19] == "QLOITER"  # a plane's mode names


def test_esc_telemetry_one_stream_per_esc(tmp_path: Path) -> None:
    path = tmp_path / "esc.tlog"
    with TlogWriter(path) as w:
        for k in range(5):
            ts = _us(k * 0.1)
            w.write(ts, "HEARTBEAT", type=13, autopilot=3, base_mode=CUSTOM | ARMED, custom_mode=0)
            w.write(
                ts,
                "ESC_TELEMETRY_1_TO_4",
                temperature=[30] * 4,
                voltage=[1620, 1621, 1622, 1623],
                current=[510, 520, 530, 540],
                totalcurrent=[1, 2, 3, 4],
                rpm=[9000, 9100, 9200, 9300],
                count=[k] * 4,
            )
            w.write(
                ts,
                "ESC_TELEMETRY_5_TO_8",
                temperature=[30, 30, 0, 0],
                voltage=[1610, 1611, 0, 0],
                current=[500, 505, 0, 0],
                totalcurrent=[5, 6, 0, 0],
                rpm=[8800, 8900, 0, 0],
                count=[k, k, 0, 0],
            )
    log = open_log(path)
    escs = log.streams_of("esc")
    assert [e.name for e in escs] == [f"esc[{i}]" for i in range(6)]  # slots 7, 8 are empty
    e5 = log.stream("esc[5]")
    assert e5.provenance.topic == "ESC_TELEMETRY_5_TO_8[5]"
    np.testing.assert_allclose(e5["voltage_v"], 16.11)
    np.testing.assert_allclose(e5["current_a"], 5.05)
    np.testing.assert_allclose(e5["rotor_speed_rad_s"], 8900 * 2 * math.pi / 60)
    np.testing.assert_allclose(log.stream("esc[2]")["current_a"], 5.3)


def test_attitude_quaternion_preferred_and_gimbal_heartbeat_ignored(tmp_path: Path) -> None:
    q = KNOWN.q_ned_frd(np.array([1.0]))[0]
    path = tmp_path / "q.tlog"
    with TlogWriter(path) as w:
        for k in range(10):
            ts = _us(k * 0.1)
            w.write(ts, "HEARTBEAT", type=2, autopilot=3, base_mode=CUSTOM, custom_mode=4)
            # a gimbal on the same system: not the autopilot
            w.write(ts, "HEARTBEAT", component=154, type=26, autopilot=8, base_mode=ARMED, custom_mode=99)
            w.write(ts, "ATTITUDE", roll=1.0, pitch=1.0, yaw=1.0)
            w.write(ts, "ATTITUDE_QUATERNION", q1=q[0], q2=q[1], q3=q[2], q4=q[3])
    log = open_log(path)
    att = log.stream("attitude")
    assert att.provenance.topic == "ATTITUDE_QUATERNION[0]"
    qq = np.stack([att["qw"], att["qx"], att["qy"], att["qz"]], axis=-1)
    np.testing.assert_allclose(yaw_deg(qq), KNOWN.yaw_enu_deg(np.array([1.0]))[0], atol=1e-4)
    np.testing.assert_allclose(tilt_deg(qq), KNOWN.tilt_deg(np.array([1.0]))[0], atol=1e-4)
    assert (log.stream("armed")["armed"] == 0).all()
    assert len(log.stream("flight_mode")) == 10
    assert log.metadata["component_id"] == "1"


def test_landed_from_extended_sys_state(tmp_path: Path) -> None:
    path = tmp_path / "land.tlog"
    states = [1, 1, 3, 2, 2, 4, 1, 0]
    with TlogWriter(path) as w:
        for k, s in enumerate(states):
            w.write(_us(k), "HEARTBEAT", type=2, autopilot=3, base_mode=CUSTOM)
            w.write(_us(k), "EXTENDED_SYS_STATE", vtol_state=0, landed_state=s)
    landed = open_log(path).stream("landed")["landed"]
    np.testing.assert_array_equal(landed[:-1], [1, 1, 0, 0, 0, 0, 1])
    assert np.isnan(landed[-1])  # MAV_LANDED_STATE_UNDEFINED


def test_cut_mid_packet_warns_with_bytes_unread(known: Path, tmp_path: Path) -> None:
    data = known.read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[: len(data) // 2 + 11])
    log = open_log(cut)
    w = [x for x in log.warnings if "ends inside a record" in x]
    assert len(w) == 1
    lost = int(w[0].split("the last ")[1].split(" bytes")[0].replace(",", ""))
    assert 0 < lost < 300
    assert log.duration_s < 12


def test_corrupt_packet_is_skipped_with_a_warning(known: Path, tmp_path: Path) -> None:
    data = bytearray(known.read_bytes())
    mid = data.index(b"\xfd", len(data) // 2)
    data[mid + 12] ^= 0xFF  # a payload byte: the CRC no longer matches
    bad = tmp_path / "crc.tlog"
    bad.write_bytes(bytes(data))
    log = open_log(bad)
    assert any("could not be decoded" in w for w in log.warnings)
    assert any(t.name == "BAD_DATA" for t in log.topics)
    assert log.duration_s == pytest.approx(open_log(known).duration_s)


def test_random_bytes_named_tlog_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "random.tlog"
    path.write_bytes(np.random.default_rng(5).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    assert guess_format(path) == "tlog"  # by suffix only
    with pytest.raises(CorruptLogError, match=r"random\.tlog: not a MAVLink telemetry log .*fe or fd"):
        open_log(path)
    res = runner.invoke(app, ["info", str(path)])
    assert res.exit_code == 2
    assert "not a MAVLink telemetry log" in res.stderr
    assert "Traceback" not in res.stderr


def test_only_undecodable_packets_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "junk.tlog"
    with TlogWriter(path) as w:
        for k in range(5):
            w.write_raw(_us(k), b"\xfd\x09\x00\x00\x00\x01\x01\x00\x00\x00" + bytes(11))  # bad CRC
    with pytest.raises(CorruptLogError, match=r"junk\.tlog: no MAVLink packet in this file could be decoded"):
        open_log(path)


def test_empty_tlog_is_a_clear_error(tmp_path: Path) -> None:
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    with pytest.raises(InputFileError, match=r"empty\.tlog: the file is empty"):
        open_log(empty)


# --- the real log ---------------------------------------------------------------------------------

VTOL = "tlog/vtol.tlog"


@pytest.fixture(scope="module")
def vtol(real_logs: Path) -> FlightLog:
    return open_log(real_logs / VTOL)


@pytest.mark.real_logs
def test_vtol_duration_and_counts_match_facts(vtol: FlightLog, facts: dict[str, Any]) -> None:
    fact = facts[VTOL]
    assert vtol.format == "tlog"
    assert vtol.sha256 == fact["sha256"]
    assert vtol.duration_s == pytest.approx(fact["duration_s"], abs=1e-6)
    assert vtol.start_utc is not None
    assert vtol.start_utc.timestamp() == pytest.approx(fact["first_timestamp_unix_s"], abs=1e-6)
    per_system: dict[str, dict[str, int]] = {}
    for t in vtol.topics:
        sysid, _, mtype = t.name.partition("/")
        assert mtype == t.type
        per_system.setdefault(sysid, {})[mtype] = t.count
    assert per_system == {"sysid1": fact["topics"]}
    assert sum(per_system["sysid1"].values()) == fact["n_messages_total"]
    assert vtol.metadata["system_id"] == "1" and vtol.metadata["component_id"] == "1"


@pytest.mark.real_logs
def test_vtol_battery_fields_present_but_unavailable(vtol: FlightLog, facts: dict[str, Any]) -> None:
    fact = facts[VTOL]["battery"]["SYS_STATUS"]
    bat = vtol.stream("battery[0]")
    assert bat.provenance.topic == "SYS_STATUS[0]"
    assert len(bat) == fact["n_samples"]
    assert int(np.isfinite(bat["voltage_v"]).sum()) == fact["n_valid_voltage"] == 0
    assert int(np.isfinite(bat["current_a"]).sum()) == fact["n_valid_current"] == 0
    assert not any(s.startswith("battery") for s in vtol.signals())
    assert any("has 796 samples" in w and "no battery measurements" in w for w in vtol.warnings)
    t0 = facts[VTOL]["first_timestamp_unix_s"]
    assert bat.t_s[0] == pytest.approx(fact["first_timestamp_unix_s"] - t0, abs=1e-6)
    assert bat.t_s[-1] == pytest.approx(fact["last_timestamp_unix_s"] - t0, abs=1e-6)


@pytest.mark.real_logs
def test_vtol_modes_armed_and_motion(vtol: FlightLog, facts: dict[str, Any]) -> None:
    sig = facts[VTOL]["signals"]
    mode = vtol.stream("flight_mode")
    names = [mode.labels["mode_id"][int(m)] for m in mode["mode_id"]]
    collapsed = [n for i, n in enumerate(names) if i == 0 or n != names[i - 1]]
    assert collapsed == sig["HEARTBEAT_mode_sequence"]
    armed = vtol.stream("armed")["armed"]
    runs = [bool(a) for i, a in enumerate(armed) if i == 0 or a != armed[i - 1]]
    assert runs == sig["HEARTBEAT_armed_sequence"]
    assert len(vtol.stream("attitude")) == sig["ATTITUDE"]
    pos = vtol.stream("local_position")
    assert len(pos) == sig["LOCAL_POSITION_NED"]
    assert np.nanmax(pos["z_m"]) > 10  # a flight goes up: ENU z
    assert vtol.metadata["software"] == "ArduPlane V3.10.0-dev (f2b4e06a)"
    assert vtol.metadata["vehicle_type"] == "FIXED_WING"
