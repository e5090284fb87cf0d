"""ArduPilot DataFlash .bin: the shared contract, the real logs in ../shared/real_logs/dataflash, bad input.

Known logs are written in the test with rotequil_logs.sim.dataflash_writer (which does not use
pymavlink) in the layouts ArduPilot writes: modern (TimeUS, FMTU with instance columns, float
BAT) and ArduCopter 3.3 legacy (TimeMS, no FMTU, integer centi-unit CURR, GPS time of week).
"""

from __future__ import annotations

import math
import struct
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from rotequil_logs.errors import CorruptLogError, InputFileError, UnknownFormatError
from rotequil_logs.frames import tilt_deg, yaw_deg
from rotequil_logs.ingest import guess_format, open_log
from rotequil_logs.ingest.dataflash import gps_to_utc
from rotequil_logs.sim.dataflash_writer import DataFlashFormat, interleave, write_dataflash
from rotequil_logs.streams import FlightLog

from .contract import ReaderContract
from .known_flight import KNOWN

DATAFLASH_LOGS = ["dataflash/log171.bin", "dataflash/test.BIN"]

# ArduPilot 4.x layouts (AP_Logger LogStructure.h), trimmed to the columns the tests use
MODERN = [
    DataFlashFormat("PARM", "QNf", ("TimeUS", "Name", "Value"), units="s--"),
    DataFlashFormat("MSG", "QZ", ("TimeUS", "Message"), units="s-"),
    DataFlashFormat(
        "BAT",
        "QBfffffB",
        ("TimeUS", "Inst", "Volt", "VoltR", "Curr", "CurrTot", "EnrgTot", "RemPct"),
        units="s#vvA--%",
    ),
    DataFlashFormat(
        "ATT",
        "QccccCCCC",
        ("TimeUS", "DesRoll", "Roll", "DesPitch", "Pitch", "DesYaw", "Yaw", "ErrRP", "ErrYaw"),
    ),
    DataFlashFormat(
        "XKF1",
        "QBccCffffffff",
        ("TimeUS", "C", "Roll", "Pitch", "Yaw", "VN", "VE", "VD", "dPD", "PN", "PE", "PD", "OH"),
        units="s#dddnnnnmmmm",
    ),
    DataFlashFormat("ESC", "QBffff", ("TimeUS", "Instance", "RPM", "Volt", "Curr", "Temp"), units="s#qvAO"),
    DataFlashFormat("MODE", "QMBB", ("TimeUS", "Mode", "ModeNum", "Rsn"), units="s---"),
    DataFlashFormat("ARM", "QBIBB", ("TimeUS", "ArmState", "ArmChecks", "Forced", "Method"), units="s----"),
    DataFlashFormat("EV", "QB", ("TimeUS", "Id"), units="s-"),
    DataFlashFormat(
        "GPS",
        "QBBIHBcLLeffff",
        (
            "TimeUS",
            "I",
            "Status",
            "GMS",
            "GWk",
            "NSats",
            "HDop",
            "Lat",
            "Lng",
            "Alt",
            "Spd",
            "GCrs",
            "VZ",
            "Yaw",
        ),
        units="s#-s--------h-",
    ),
]
GPS_WEEK, GPS_MS = 2300, 345_600_000  # 2024-02-04 + 4 days


def _esc_rpm(t: np.ndarray, i: int) -> np.ndarray:
    return np.asarray(9000.0 + 100.0 * i + 50.0 * np.sin(t), dtype=np.float64)


def write_known_dataflash(path: Path, *, second_battery: bool = False) -> Path:
    """KNOWN in ArduPilot 4.x conventions: TimeUS since boot, NED positions, FRD Euler angles in degrees."""
    t = KNOWN.t_s
    tb = KNOWN.t_battery_s
    us = KNOWN.t0_us + np.round(t * 1e6).astype(np.int64)
    us_b = KNOWN.t0_us + np.round(tb * 1e6).astype(np.int64)
    ned = KNOWN.position_ned_m(t)
    vned = KNOWN.velocity_ned_m_s(t)
    roll, pitch, yaw_ned = KNOWN.euler_ned_frd_deg(t)
    n = len(t)
    tables: dict[str, dict[str, Any]] = {
        "PARM": {
            "TimeUS": np.full(3, KNOWN.t0_us),
            "Name": ["BATT_AMP_PERVLT", "BATT_AMP_OFFSET", "BATT_MONITOR"],
            "Value": [17.0, 0.25, 4.0],
        },
        "MSG": {"TimeUS": [KNOWN.t0_us], "Message": ["ArduCopter V4.5.7 (2a3dc4b7)"]},
        "BAT@0": {
            "TimeUS": us_b,
            "Inst": np.zeros(len(tb), int),
            "Volt": KNOWN.voltage_v(tb),
            "VoltR": KNOWN.voltage_v(tb),
            "Curr": KNOWN.current_a(tb),
            "CurrTot": np.cumsum(KNOWN.current_a(tb)) * 0.2 / 3.6,
            "EnrgTot": np.zeros(len(tb)),
            "RemPct": np.full(len(tb), 90),
        },
        "ATT": {"TimeUS": us, "Roll": roll, "Pitch": pitch, "Yaw": yaw_ned},
        "XKF1@0": {
            "TimeUS": us,
            "C": np.zeros(n, int),
            "PN": ned[:, 0],
            "PE": ned[:, 1],
            "PD": ned[:, 2],
            "VN": vned[:, 0],
            "VE": vned[:, 1],
            "VD": vned[:, 2],
        },
        # a second EKF core far away: the lowest core must be the one used
        "XKF1@1": {
            "TimeUS": us,
            "C": np.ones(n, int),
            "PN": ned[:, 0] + 100.0,
            "PE": ned[:, 1],
            "PD": ned[:, 2],
        },
        "MODE": {"TimeUS": [KNOWN.t0_us, KNOWN.t0_us + 10_000_000], "Mode": [0, 5], "ModeNum": [0, 5]},
        "ARM": {"TimeUS": [KNOWN.t0_us + 2_000_000, KNOWN.t0_us + 18_000_000], "ArmState": [1, 0]},
        "EV": {
            "TimeUS": KNOWN.t0_us + np.array([2_000_000, 3_000_000, 3_500_000, 18_000_000]),
            "Id": [10, 15, 28, 11],
        },
        "GPS@0": {
            "TimeUS": us_b,
            "I": np.zeros(len(tb), int),
            "Status": np.where(tb >= 1.0, 3, 1),
            "GMS": GPS_MS + np.round(tb * 1000).astype(np.int64),
            "GWk": np.full(len(tb), GPS_WEEK),
            "Lat": np.full(len(tb), 47.397742),
            "Lng": np.full(len(tb), 8.545594),
        },
    }
    for i in range(4):
        tables[f"ESC@{i}"] = {
            "TimeUS": us,
            "Instance": np.full(n, i),
            "RPM": _esc_rpm(t, i),
            "Volt": KNOWN.voltage_v(t),
            "Curr": KNOWN.current_a(t) / 4.0,
            "Temp": np.full(n, 35.0),
        }
    if second_battery:
        tables["BAT@1"] = {
            "TimeUS": us_b + 1000,
            "Inst": np.ones(len(tb), int),
            "Volt": np.full(len(tb), 50.0),
            "Curr": np.full(len(tb), 2.0),
        }
    return write_dataflash(path, MODERN, interleave(tables))


LEGACY = [
    DataFlashFormat("PARM", "Nf", ("Name", "Value")),
    DataFlashFormat(
        "GPS",
        "BIHBcLLeeEefI",
        (
            "Status",
            "TimeMS",
            "Week",
            "NSats",
            "HDop",
            "Lat",
            "Lng",
            "RelAlt",
            "Alt",
            "Spd",
            "GCrs",
            "VZ",
            "T",
        ),
    ),
    DataFlashFormat("CURR", "IhhhHfh", ("TimeMS", "Throttle", "Volt", "Curr", "Vcc", "CurrTot", "Volt2")),
    DataFlashFormat(
        "ATT",
        "IccccCCCC",
        ("TimeMS", "DesRoll", "Roll", "DesPitch", "Pitch", "DesYaw", "Yaw", "ErrRP", "ErrYaw"),
    ),
    DataFlashFormat("MODE", "IMB", ("TimeMS", "Mode", "ModeNum")),
    DataFlashFormat("EV", "B", ("Id",)),
    DataFlashFormat("MSG", "Z", ("Message",)),
]


def write_legacy_dataflash(path: Path) -> Path:
    """An ArduCopter 3.3-style log: TimeMS, integer CURR in centi-units, GPS TimeMS = time of week."""
    t = np.arange(0.0, 10.0 + 1e-9, 0.1)
    ms = 20_000 + np.round(t * 1000).astype(np.int64)  # boot ms
    volts = 16.54 - 0.05 * t
    amps = np.where(t > 2.0, 12.34, 0.52)
    records: list[tuple[str, dict[str, Any]]] = [
        ("MSG", {"Message": "APM:Copter V3.3 (d6053245)"}),
        ("PARM", {"Name": "BATT_AMP_PERVLT", "Value": 17.0}),
        ("PARM", {"Name": "BATT_AMP_OFFSET", "Value": 0.0}),
    ]
    tables: dict[str, dict[str, Any]] = {
        "CURR": {
            "TimeMS": ms,
            "Throttle": np.full(len(t), 500),
            "Volt": np.round(volts * 100).astype(int),
            "Curr": np.round(amps * 100).astype(int),
            "Vcc": np.full(len(t), 5012),
            "CurrTot": np.cumsum(amps) * 0.1 / 3.6,
            "Volt2": np.zeros(len(t), int),
        },
        "ATT": {
            "TimeMS": ms,
            "Roll": np.full(len(t), 5.0),
            "Pitch": np.zeros(len(t)),
            "Yaw": np.full(len(t), 90.0),
        },
        "MODE": {"TimeMS": [20_000, 25_000], "Mode": [5, 1], "ModeNum": [5, 1]},
        # GPS.TimeMS is milliseconds of the GPS week (huge), T is boot ms
        "GPS": {
            "TimeMS": 400_000_000 + np.round(t[::5] * 1000).astype(np.int64),
            "T": ms[::5],
            "Status": np.full(len(t[::5]), 3),
            "Week": np.full(len(t[::5]), 1871),
            "Lat": np.full(len(t[::5]), -35.36),
            "Lng": np.full(len(t[::5]), 149.16),
        },
    }
    ordered = sorted(
        [
            (float(r["TimeMS"] if name != "GPS" else r["T"]), i, name, r)
            for i, (name, r) in enumerate(_rows(tables))
        ],
        key=lambda e: (e[0], e[1]),
    )
    for _, _, name, row in ordered:
        records.append((name, row))
        if name == "CURR" and row["TimeMS"] == 21_000:
            records.append(("EV", {"Id": 10}))  # legacy EV has no time: it takes the record before it
        if name == "CURR" and row["TimeMS"] == 29_000:
            records.append(("EV", {"Id": 11}))
    return write_dataflash(path, LEGACY, records)


def _rows(tables: dict[str, dict[str, Any]]) -> list[tuple[str, dict[str, Any]]]:
    out: list[tuple[str, dict[str, Any]]] = []
    for name, cols in tables.items():
        lists = {c: np.asarray(v).tolist() for c, v in cols.items()}
        n = len(next(iter(lists.values())))
        out.extend((name, {c: v[i] for c, v in lists.items()}) for i in range(n))
    return out


class TestDataflashContract(ReaderContract):
    format_name = "dataflash"
    has_esc = True

    def write_known(self, directory: Path) -> Path:
        return write_known_dataflash(directory / "known.bin")


# --- written-in-test logs ---------------------------------------------------------------------


@pytest.fixture
def known(tmp_path: Path) -> Path:
    return write_known_dataflash(tmp_path / "known.bin", second_battery=True)


def test_every_battery_instance_and_esc(known: Path) -> None:
    log = open_log(known)
    assert [s.name for s in log.streams_of("battery")] == ["battery[0]", "battery[1]"]
    b1 = log.stream("battery[1]")
    assert np.nanmean(b1["voltage_v"]) == pytest.approx(50.0)
    assert b1.provenance.topic == "BAT[1]"
    b0 = log.stream("battery[0]")
    assert np.nanmean(b0["remaining_frac"]) == pytest.approx(0.9)
    tb = KNOWN.t_battery_s
    np.testing.assert_allclose(
        b0["firmware_discharged_mah"], np.cumsum(KNOWN.current_a(tb)) * 0.2 / 3.6, rtol=1e-6
    )
    escs = log.streams_of("esc")
    assert [s.name for s in escs] == ["esc[0]", "esc[1]", "esc[2]", "esc[3]"]
    for i, e in enumerate(escs):
        t = e.t_s - e.t_s[0]
        np.testing.assert_allclose(e["rotor_speed_rad_s"], _esc_rpm(t, i) * 2 * math.pi / 60, rtol=1e-5)
        assert np.nanmean(e["current_a"]) == pytest.approx(KNOWN.current_a(t).mean() / 4, rel=1e-5)


def test_lowest_ekf_core_is_the_local_position(known: Path) -> None:
    pos = open_log(known).stream("local_position")
    assert pos.provenance.topic == "XKF1[0]"
    assert np.nanmax(np.abs(pos["y_m"])) < 1.0  # core 1 is 100 m north


def test_arming_mode_parameters_messages(known: Path) -> None:
    log = open_log(known)
    armed = log.stream("armed")
    assert armed.provenance.topic == "ARM[0]"
    np.testing.assert_allclose(armed.t_s, [2.0, 18.0])
    np.testing.assert_array_equal(armed["armed"], [1.0, 0.0])
    landed = log.stream("landed")
    np.testing.assert_array_equal(landed["landed"], [0.0])  # NOT_LANDED at 3.5 s; 15 (AUTO_ARMED) ignored
    mode = log.stream("flight_mode")
    np.testing.assert_array_equal(mode["mode_id"], [0.0, 5.0])
    assert mode.labels["mode_id"][5] == "LOITER"
    assert mode.labels["mode_id"][0] == "STABILIZE"
    assert log.parameters["BATT_AMP_PERVLT"] == pytest.approx(17.0)
    assert log.parameters["BATT_AMP_OFFSET"] == pytest.approx(0.25)
    assert log.messages[0].text == "ArduCopter V4.5.7 (2a3dc4b7)"
    assert log.metadata["vehicle_type"] == "copter"
    assert log.metadata["software"] == "ArduCopter V4.5.7 (2a3dc4b7)"


def test_start_utc_from_gps_week_with_leap_seconds(known: Path) -> None:
    log = open_log(known)
    # first 3D fix at t = 1.0 s; 2024: GPS - UTC = 18 s
    want = datetime(1980, 1, 6, tzinfo=UTC) + timedelta(weeks=GPS_WEEK, milliseconds=GPS_MS + 1000 - 18_000)
    assert log.start_utc is not None
    assert abs((log.start_utc - (want - timedelta(seconds=1.0))).total_seconds()) < 1e-3


def test_gps_to_utc_leap_second_steps() -> None:
    # 2016-12-31 23:59:59 UTC had GPS-UTC = 17 s, 2017-01-01 00:00:01 has 18 s
    # GPS week 1930 starts on Sunday 2017-01-01
    before = gps_to_utc(1929, (6 * 86400 + 23 * 3600 + 59 * 60 + 59 + 17) * 1000.0)
    assert before == datetime(2016, 12, 31, 23, 59, 59, tzinfo=UTC)
    after = gps_to_utc(1930, (1 + 18) * 1000.0)
    assert after == datetime(2017, 1, 1, 0, 0, 1, tzinfo=UTC)


def test_attitude_roll_sign_is_physical(known: Path) -> None:
    """Right wing down (FRD +roll) tilts the FLU body's y axis (left wing) up."""
    from rotequil_logs.frames import rotate

    att = open_log(known).stream("attitude")
    q = np.stack([att["qw"], att["qx"], att["qy"], att["qz"]], axis=-1)
    t = att.t_s - att.t_s[0]
    left = rotate(q, np.array([0.0, 1.0, 0.0]))
    roll = KNOWN.roll_deg(t)
    big = np.abs(roll) > 2
    assert np.all(np.sign(left[big, 2]) == np.sign(roll[big]))
    np.testing.assert_allclose(tilt_deg(q), KNOWN.tilt_deg(t), atol=0.05)
    np.testing.assert_allclose(yaw_deg(q), KNOWN.yaw_enu_deg(t), atol=0.05)


def test_legacy_curr_centi_units_and_timems(tmp_path: Path) -> None:
    path = write_legacy_dataflash(tmp_path / "legacy.bin")
    log = open_log(path)
    assert log.format == "dataflash"
    # boot time 20.0 .. 30.0 s: the GPS week time (400 000 s) never enters the timeline
    assert log.duration_s == pytest.approx(10.0, abs=1e-9)
    bat = log.stream("battery[0]")
    assert bat.provenance.topic == "CURR[0]"
    t = np.arange(0.0, 10.0 + 1e-9, 0.1)
    np.testing.assert_allclose(bat.t_s, t, atol=1e-9)
    np.testing.assert_allclose(bat["voltage_v"], np.round((16.54 - 0.05 * t) * 100) / 100, atol=1e-12)
    np.testing.assert_allclose(bat["current_a"], np.where(t > 2.0, 12.34, 0.52), atol=1e-12)
    assert "centi" in bat.provenance.fields["voltage_v"]
    assert "centi" in bat.provenance.fields["current_a"]
    assert "CURR.Volt" in log.metadata["battery_scaling"]
    assert log.metadata["time_base"].startswith("TimeMS")
    # untimed EV records take the time of the record before them
    armed = log.stream("armed")
    np.testing.assert_allclose(armed.t_s, [1.0, 9.0])
    np.testing.assert_array_equal(armed["armed"], [1.0, 0.0])
    att = log.stream("attitude")
    q = np.stack([att["qw"], att["qx"], att["qy"], att["qz"]], axis=-1)
    np.testing.assert_allclose(yaw_deg(q), 0.0, atol=0.01)  # NED yaw 90 = facing east = ENU yaw 0
    np.testing.assert_allclose(tilt_deg(q), 5.0, atol=0.01)
    assert log.parameters["BATT_AMP_PERVLT"] == pytest.approx(17.0)
    # legacy GPS: Week + TimeMS (of week) at boot T
    assert log.start_utc is not None
    want = gps_to_utc(1871, 400_000_000) - timedelta(seconds=0.0)
    assert abs((log.start_utc - want).total_seconds()) < 1e-3
    mode = log.stream("flight_mode")
    assert [mode.labels["mode_id"][int(m)] for m in mode["mode_id"]] == ["LOITER", "ACRO"]


def test_float_curr_is_not_rescaled(tmp_path: Path) -> None:
    """A CURR whose Volt/Curr are floats is already in V / A (only integer fields are centi-units)."""
    fmt = [DataFlashFormat("CURR", "Qff", ("TimeUS", "Volt", "Curr"))]
    recs = [("CURR", {"TimeUS": 1_000_000 + 100_000 * i, "Volt": 16.5, "Curr": 7.25}) for i in range(10)]
    log = open_log(write_dataflash(tmp_path / "f.bin", fmt, recs))
    bat = log.stream("battery[0]")
    assert np.nanmean(bat["voltage_v"]) == pytest.approx(16.5)
    assert np.nanmean(bat["current_a"]) == pytest.approx(7.25)
    assert "centi" not in bat.provenance.fields["voltage_v"]


def test_legacy_numbered_bat2_is_instance_1(tmp_path: Path) -> None:
    fmts = [
        DataFlashFormat("BAT", "Qff", ("TimeUS", "Volt", "Curr")),
        DataFlashFormat("BAT2", "Qff", ("TimeUS", "Volt", "Curr")),
    ]
    recs: list[tuple[str, dict[str, Any]]] = []
    for i in range(5):
        recs.append(("BAT", {"TimeUS": 1_000_000 + i * 200_000, "Volt": 12.0, "Curr": 1.0}))
        recs.append(("BAT2", {"TimeUS": 1_000_001 + i * 200_000, "Volt": 24.0, "Curr": 2.0}))
    log = open_log(write_dataflash(tmp_path / "b.bin", fmts, recs))
    assert log.stream("battery[0]").provenance.topic == "BAT[0]"
    assert log.stream("battery[1]").provenance.topic == "BAT2[1]"
    assert np.nanmean(log.stream("battery[1]")["voltage_v"]) == pytest.approx(24.0)


def test_cut_mid_record_warns_with_bytes_unread(known: Path, tmp_path: Path) -> None:
    data = known.read_bytes()
    full = open_log(known)
    cut = tmp_path / "cut.bin"
    cut.write_bytes(data[: len(data) // 2 + 7])
    log = open_log(cut)
    msg = " ".join(log.warnings)
    assert "ends inside a record" in msg
    m = [w for w in log.warnings if "bytes (after byte" in w]
    assert len(m) == 1
    lost = int(m[0].split("the last ")[1].split(" bytes")[0].replace(",", ""))
    assert 0 < lost < 100
    assert log.duration_s < full.duration_s


def test_garbage_inside_the_file_is_skipped_with_a_warning(known: Path, tmp_path: Path) -> None:
    data = known.read_bytes()
    mid = data.index(b"\xa3\x95", len(data) // 2)
    bad = tmp_path / "garbage.bin"
    bad.write_bytes(data[:mid] + b"\x00\x11\x22\x33\x44" * 10 + data[mid:])
    log = open_log(bad)
    assert any("50 bytes between records" in w for w in log.warnings)
    assert log.duration_s == pytest.approx(open_log(known).duration_s)


def test_header_only_log_is_a_clear_error(tmp_path: Path) -> None:
    path = write_dataflash(
        tmp_path / "hdr.bin", [DataFlashFormat("BAT", "Qff", ("TimeUS", "Volt", "Curr"))], []
    )
    with pytest.raises(CorruptLogError, match=r"hdr\.bin: the DataFlash log holds no data records"):
        open_log(path)


def _fmt_record(type_id: int, length: int, name: bytes, fmt: bytes, columns: bytes) -> bytes:
    return b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", type_id, length, name, fmt, columns)


_FMT_OF_FMT = _fmt_record(128, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns")


def test_damaged_format_record_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "badfmt.bin"
    path.write_bytes(
        _FMT_OF_FMT + _fmt_record(129, 12, b"XX", b"QX", b"TimeUS,Foo") + b"\xa3\x95\x81" + bytes(9)
    )
    with pytest.raises(
        CorruptLogError, match=r"badfmt\.bin: pymavlink cannot parse .*Unsupported format char"
    ):
        open_log(path)


def test_log_without_any_boot_time_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "notime.bin"
    path.write_bytes(_FMT_OF_FMT + _fmt_record(129, 4, b"EV", b"B", b"Id") + b"\xa3\x95\x81\x0a")
    with pytest.raises(CorruptLogError, match=r"notime\.bin: no DataFlash record carries a boot time"):
        open_log(path)


def test_unknown_derive_op_is_a_config_error() -> None:
    from rotequil_logs.errors import ConfigError
    from rotequil_logs.ingest.dataflash import derive_tables
    from rotequil_logs.ingest.mapping import TopicTable

    table = TopicTable(name="ATT", instance=0, t_s=np.zeros(1), fields={"Roll": np.zeros(1)})
    with pytest.raises(ConfigError, match="op 'rotate' is unknown"):
        derive_tables([table], [{"op": "rotate", "topic": "ATT"}])


def test_random_bytes_named_bin_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "random.bin"
    path.write_bytes(np.random.default_rng(3).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    assert guess_format(path) == "dataflash"  # by suffix only
    with pytest.raises(InputFileError, match=r"random\.bin: not an ArduPilot DataFlash log .* a3 95 80"):
        open_log(path)


def test_random_bytes_without_a_known_suffix_is_unknown_format(tmp_path: Path) -> None:
    path = tmp_path / "random.dat"
    path.write_bytes(np.random.default_rng(4).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(UnknownFormatError, match=r"random\.dat: not a log format"):
        open_log(path)


def test_cut_inside_the_first_record_is_a_clear_error(known: Path, tmp_path: Path) -> None:
    cut = tmp_path / "tiny.bin"
    cut.write_bytes(known.read_bytes()[:40])
    with pytest.raises(CorruptLogError, match=r"tiny\.bin: the DataFlash log holds no data records"):
        open_log(cut)


def test_empty_bin_is_a_clear_error(tmp_path: Path) -> None:
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    with pytest.raises(InputFileError, match=r"empty\.bin: the file is empty"):
        open_log(empty)


def test_cli_info_bad_bin_exits_2_without_traceback(tmp_path: Path) -> None:
    path = tmp_path / "random.bin"
    path.write_bytes(b"\x00" * 1000)
    res = CliRunner().invoke(app, ["info", str(path), "--json"])
    assert res.exit_code == 2
    assert "not an ArduPilot DataFlash log" in res.stderr
    assert "Traceback" not in res.stderr
    assert res.stdout == ""


def test_streams_filter(known: Path) -> None:
    log = open_log(known, streams={"battery"})
    assert {s.kind for s in log} == {"battery"}


# --- the real logs ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def real(real_logs: Path) -> dict[str, FlightLog]:
    """Each real DataFlash log, read once for this module."""
    return {rel: open_log(real_logs / rel) for rel in DATAFLASH_LOGS}


@pytest.mark.real_logs
@pytest.mark.parametrize("rel", DATAFLASH_LOGS)
def test_real_duration_and_counts_match_facts(
    rel: str, real: dict[str, FlightLog], facts: dict[str, Any]
) -> None:
    fact = facts[rel]
    log = real[rel]
    assert log.format == "dataflash"
    assert log.sha256 == fact["sha256"]
    assert log.duration_s == pytest.approx(fact["duration_s"], abs=1e-9)
    counts = {t.name: t.count for t in log.topics}
    assert counts == fact["topics"]
    assert sum(counts.values()) == fact["n_messages_total"]
    for name, (lo, hi) in fact["topic_time_ranges_us"].items():
        info = next(t for t in log.topics if t.name == name)
        n = fact["topics"][name]
        if n > 1 and hi > lo:
            assert info.rate_hz == pytest.approx((n - 1) / ((hi - lo) / 1e6), rel=1e-9)


@pytest.mark.real_logs
@pytest.mark.parametrize("rel", DATAFLASH_LOGS)
def test_real_battery_matches_facts(rel: str, real: dict[str, FlightLog], facts: dict[str, Any]) -> None:
    fact = facts[rel]
    log = real[rel]
    batteries = log.streams_of("battery")
    assert len(batteries) == len(fact["battery"])
    for key, f in fact["battery"].items():
        inst = 0 if key == "CURR" else int(key)
        b = log.stream(f"battery[{inst}]")
        assert len(b) == f["n_samples"]
        assert b.t_s[0] == pytest.approx((f["first_timestamp_us"] - fact["min_timestamp_us"]) / 1e6, abs=1e-9)
        assert b.t_s[-1] == pytest.approx((f["last_timestamp_us"] - fact["min_timestamp_us"]) / 1e6, abs=1e-9)
        for col, fcol in (("voltage_v", "voltage_v"), ("current_a", "current_a")):
            v = b[col]
            assert np.isfinite(v).all()
            assert float(np.mean(v)) == pytest.approx(f[fcol]["mean"], abs=1e-5)
            assert float(np.min(v)) == pytest.approx(f[fcol]["min"], abs=1e-5)
            assert float(np.max(v)) == pytest.approx(f[fcol]["max"], abs=1e-5)


@pytest.mark.real_logs
def test_log171_curr_is_centi_units(real: dict[str, FlightLog], facts: dict[str, Any]) -> None:
    fact = facts["dataflash/log171.bin"]["battery"]["CURR"]
    log = real["dataflash/log171.bin"]
    b = log.stream("battery[0]")
    assert b.provenance.topic == "CURR[0]"
    # V = Volt / 100: the raw mean is 1573.59 "volts"
    assert float(np.mean(b["voltage_v"])) == pytest.approx(fact["volt_raw"]["mean"] / 100, abs=1e-6)
    assert float(np.mean(b["current_a"])) == pytest.approx(fact["curr_raw"]["mean"] / 100, abs=1e-6)
    assert "legacy centi-units" in b.provenance.fields["voltage_v"]
    assert log.metadata["software"] == "APM:Copter V3.3-dev (ae3192b8)"
    assert log.warnings == ()


@pytest.mark.real_logs
def test_log171_modes_time_base_and_start(real: dict[str, FlightLog], facts: dict[str, Any]) -> None:
    fact = facts["dataflash/log171.bin"]
    log = real["dataflash/log171.bin"]
    mode = log.stream("flight_mode")
    seq = fact["signals"]["MODE_sequence"]
    np.testing.assert_array_equal(mode["mode_id"], [s["ModeNum"] for s in seq])
    np.testing.assert_allclose(mode.t_s, [(s["time_us"] - fact["min_timestamp_us"]) / 1e6 for s in seq])
    assert [mode.labels["mode_id"][int(m)] for m in mode["mode_id"]] == ["LOITER", "LOITER", "ACRO"]
    # GPS.TimeMS is time of week: it must not stretch the timeline (a 604091 s duration)
    assert log.duration_s < 300
    assert log.stream("attitude").provenance.topic == "ATT[0]"
    assert len(log.stream("attitude")) == fact["signals"]["ATT"]
    assert len(log.stream("local_position")) == fact["signals"]["EKF1"]
    # start: pymavlink's wall clock of the first record, which uses 18 leap seconds; 2015-11 had 17
    assert log.start_utc is not None
    pymavlink_start = fact["wallclock_first_last_unix_s"][0]
    assert log.start_utc.timestamp() - pymavlink_start == pytest.approx(1.0, abs=2e-3)
    # ArduCopter 3.3 spells it BATT_AMP_PERVOLT (BATT_AMP_PERVLT from 4.0 on); names are kept as logged
    assert log.parameters["BATT_AMP_PERVOLT"] == pytest.approx(17.0)
    assert log.parameters["BATT_AMP_OFFSET"] == pytest.approx(0.0)


@pytest.mark.real_logs
def test_test_bin_is_truncated_and_says_so(real: dict[str, FlightLog], facts: dict[str, Any]) -> None:
    fact = facts["dataflash/test.BIN"]
    log = real["dataflash/test.BIN"]
    lost = fact["unparsed_tail_bytes"]
    assert lost == 24
    assert any(f"the last {lost} bytes" in w and "65,536" in w for w in log.warnings)
    assert log.metadata["vehicle_type"] == "plane"
    assert log.stream("flight_mode").labels["mode_id"][0] == "MANUAL"
    assert log.start_utc is not None
    assert log.start_utc.timestamp() == pytest.approx(fact["wallclock_first_last_unix_s"][0], abs=2e-3)
    assert len(log.stream("local_position")) == fact["signals"]["NKF1"]
    assert log.parameters["BATT_AMP_PERVOLT"] == pytest.approx(22.0)
    assert log.parameters["BATT_AMP_OFFSET"] == pytest.approx(-0.053, abs=1e-6)


@pytest.mark.real_logs
def test_real_logs_through_cli_info(real_logs: Path, facts: dict[str, Any]) -> None:
    import json

    res = CliRunner().invoke(app, ["info", str(real_logs / "dataflash/log171.bin"), "--json"])
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["format"] == "dataflash"
    assert doc["duration_s"] == pytest.approx(facts["dataflash/log171.bin"]["duration_s"])
    assert "battery[0].voltage_v" in doc["signals"]
    assert {t["name"]: t["count"] for t in doc["topics"]}["CURR"] == 2384
