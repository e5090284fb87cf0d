"""Crazyflie uSD logs: the real col-trans flight against facts.json, logs written here, damaged copies.

Expected values come from ``facts.json`` (computed with Bitcraze's ``cfusdlog.py``), from logs
this module writes itself with :func:`write_usd` (plain ``struct``, independent of the reader),
or from formulas typed here.
"""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from rotequil_logs.cli import app
from rotequil_logs.errors import CorruptLogError, InputFileError, RotequilError
from rotequil_logs.ingest import Reader, get_reader, guess_format, open_log
from rotequil_logs.ingest.crazyflie import (
    align_payload,
    decode,
    pair_logs,
    payload_residual_m,
    vehicle_from_name,
)
from rotequil_logs.streams import FlightLog

CF_LOGS = ["crazyflie/cf3_02", "crazyflie/cf9_02"]
FF = 0xFFFF

Var = tuple[str, str]  # name, struct code


def write_usd(
    path: Path,
    events: Sequence[tuple[int, str, Sequence[Var]]],
    records: Sequence[tuple[int, int, Sequence[float]]],
    *,
    version: int = 2,
    crc: bool = True,
) -> Path:
    """Write a uSD log the way the firmware does: header, records (id, timestamp, values), CRC-32.

    ``records`` carry the timestamp in the file's unit (v2: us, v1: ms).
    """
    out = bytearray(struct.pack("<BHH", 0xBC, version, len(events)))
    fmt: dict[int, str] = {}
    for eid, name, variables in events:
        out += struct.pack("<H", eid) + name.encode() + b"\0" + struct.pack("<H", len(variables))
        for var, code in variables:
            out += f"{var}({code})".encode() + b"\0"
        fmt[eid] = "<" + "".join(code for _, code in variables)
    ts_code = "Q" if version == 2 else "I"
    for eid, ts, values in records:
        out += struct.pack(f"<H{ts_code}", eid, ts) + struct.pack(fmt[eid], *values)
    if crc:
        out += struct.pack("<I", zlib.crc32(bytes(out)))
    path.write_bytes(bytes(out))
    return path


FF_VARS: list[Var] = [
    ("stateEstimateZ.x", "h"),
    ("stateEstimateZ.y", "h"),
    ("stateEstimateZ.z", "h"),
    ("stateEstimateZ.px", "h"),
    ("stateEstimateZ.py", "h"),
    ("stateEstimateZ.pz", "h"),
    ("ctrlLeeP.rpyx", "f"),
    ("ctrlLeeP.rpyy", "f"),
    ("ctrlLeeP.rpyz", "f"),
    ("ctrlLeeP.thrustSI", "f"),
    ("pwm.m1_pwm", "H"),
    ("pwm.m2_pwm", "H"),
    ("pwm.m3_pwm", "H"),
    ("pwm.m4_pwm", "H"),
    ("pm.vbat", "f"),
]
EVENT_VARS: list[Var] = [("Fd", "e"), ("total", "H")]


def _ff_values(i: int) -> list[float]:
    t = i * 0.01
    return [
        round(1000 * (-1.0 + 0.2 * t)),  # x mm
        250,
        900,
        round(1000 * (-1.0 + 0.2 * t)),
        0,
        400,
        0.1,
        -0.05,
        0.5,
        0.42,
        40000 + i,
        41000,
        42000,
        43000,
        4.1 - 0.01 * t,
    ]


def _known(
    tmp_path: Path, *, n: int = 200, drop: Sequence[int] = (), version: int = 2, name: str = "cf7_05"
) -> Path:
    """A 100 Hz fixedFrequency log plus a float16 event every 5th record; records in ``drop`` are left out."""
    t0_us = 12_000_000
    records: list[tuple[int, int, Sequence[float]]] = []
    for i in range(n):
        t_us = t0_us + i * 10_000
        if i in drop:
            continue
        ts = t_us if version == 2 else t_us // 1000
        records.append((FF, ts, _ff_values(i)))
        if i % 5 == 0:
            records.append((2, ts + (500 if version == 2 else 0), [0.125 * (i % 7), i]))
    return write_usd(
        tmp_path / name,
        [(FF, "fixedFrequency", FF_VARS), (2, "qpSolved", EVENT_VARS)],
        records,
        version=version,
    )


# ---------------------------------------------------------------- the real flight (facts.json)


@pytest.fixture(scope="module")
def cf_logs(real_logs: Path) -> dict[str, FlightLog]:
    return {rel: open_log(real_logs / rel) for rel in CF_LOGS}


@pytest.mark.parametrize("rel", CF_LOGS)
def test_real_log_event_types_and_counts(
    rel: str, cf_logs: dict[str, FlightLog], facts: dict[str, Any]
) -> None:
    fact = facts[rel]
    log = cf_logs[rel]
    assert log.format == "crazyflie"
    d = log.details
    assert d["version"] == fact["version"]
    assert d["header_bytes"] == fact["header_bytes"]
    assert len(d["events"]) == fact["n_event_types"]
    assert d["crc32"] == ("ok" if fact["crc32_ok"] else "mismatch")
    by_name = {e["name"]: e for e in d["events"]}
    for name, ev in fact["events"].items():
        got = by_name[name]
        assert got["id"] == ev["event_id"]
        assert got["records"] == ev["records"]
        assert got["variables"] == ev["variables"]
        assert got["record_payload_bytes"] == ev["record_payload_bytes"]
        assert got["first_boot_us"] == ev["first_ts_us"]
        assert got["last_boot_us"] == ev["last_ts_us"]
        topic = next(t for t in log.topics if t.name == name)
        assert topic.count == ev["records"]


@pytest.mark.parametrize("rel", CF_LOGS)
def test_real_log_time_span(rel: str, cf_logs: dict[str, FlightLog], facts: dict[str, Any]) -> None:
    fact = facts[rel]
    log = cf_logs[rel]
    ff = fact["events"]["fixedFrequency"]
    first = min(e["first_ts_us"] for e in fact["events"].values())
    last = max(e["last_ts_us"] for e in fact["events"].values())
    assert log.duration_s == pytest.approx((last - first) / 1e6, abs=1e-9)
    pos = log.stream("local_position")
    assert pos.t_s[-1] - pos.t_s[0] == pytest.approx(fact["fixedFrequency_duration_s"], abs=1e-6)
    assert pos.t_s[0] == pytest.approx((ff["first_ts_us"] - first) / 1e6, abs=1e-9)
    assert np.all(np.diff(pos.t_s) > 0)


@pytest.mark.parametrize("rel", CF_LOGS)
def test_real_log_signals(rel: str, cf_logs: dict[str, FlightLog], facts: dict[str, Any]) -> None:
    sig = facts[rel]["signals"]
    log = cf_logs[rel]

    def mmm(values: np.ndarray) -> list[float]:
        return [float(np.min(values)), float(np.median(values)), float(np.max(values))]

    # int16 millimetres converted to metres (facts rounded to 1 mm)
    np.testing.assert_allclose(
        mmm(log.stream("local_position")["z_m"]), sig["stateEstimateZ.z"]["min_median_max"], atol=6e-4
    )
    np.testing.assert_allclose(
        mmm(log.stream("pose[payload]")["z_m"]), sig["stateEstimateZ.pz"]["min_median_max"], atol=6e-4
    )
    np.testing.assert_allclose(
        mmm(log.stream("thrust")["thrust_n"]), sig["ctrlLeeP.thrustSI"]["min_median_max"], atol=6e-5
    )
    np.testing.assert_allclose(
        mmm(log.stream("motor_pwm[0]")["duty_frac"] * 65535), sig["pwm.m1_pwm"]["min_median_max"], atol=1e-6
    )
    mean4 = np.mean([log.stream(f"motor_pwm[{i}]")["duty_frac"] * 65535 for i in range(4)], axis=0)
    np.testing.assert_allclose(mmm(mean4), sig["mean_pwm_4motors"]["min_median_max"], atol=1e-6)
    assert log.metadata["vehicle"] == Path(rel).name.split("_")[0]
    assert not log.streams_of("battery")  # no pm.vbat in these logs


@pytest.mark.parametrize("rel", CF_LOGS)
def test_real_log_gaps_reported(rel: str, cf_logs: dict[str, FlightLog], facts: dict[str, Any]) -> None:
    ff = facts[rel]["events"]["fixedFrequency"]
    gaps = cf_logs[rel].details["gaps"]
    assert gaps["longest_s"] == pytest.approx(ff["max_dt_us"] / 1e6, abs=1e-9)
    assert gaps["nominal_period_s"] == pytest.approx(ff["median_dt_us"] / 1e6, abs=1e-9)
    assert gaps["count"] >= 1
    assert any("gap" in w and "ms" in w for w in cf_logs[rel].warnings)


def test_real_log_sniffed_without_suffix(real_logs: Path) -> None:
    for rel in CF_LOGS:
        assert guess_format(real_logs / rel) == "crazyflie"
    for other in ("ulog/sample.ulg", "dataflash/test.BIN", "tlog/vtol.tlog", "mcap/nav2_turtlebot.mcap"):
        assert guess_format(real_logs / other) != "crazyflie"


@pytest.mark.parametrize("rel", CF_LOGS)
def test_info_cli_on_real_log(rel: str, real_logs: Path, facts: dict[str, Any]) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "rotequil_logs", "info", str(real_logs / rel), "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    fact = facts[rel]
    assert doc["format"] == "crazyflie"
    assert doc["start_utc"] is None
    assert doc["duration_s"] > fact["fixedFrequency_duration_s"]
    counts = {t["name"]: t["count"] for t in doc["topics"]}
    assert counts == {name: ev["records"] for name, ev in fact["events"].items()}
    assert "pose[payload].z_m" in doc["signals"] and "thrust.thrust_n" in doc["signals"]
    assert doc["details"]["crc32"] == "ok"
    # the human summary names the event types, like Bitcraze's decoder
    assert "qpSolved" in proc.stderr and "fixedFrequency" in proc.stderr and "crc32 ok" in proc.stderr


# ---------------------------------------------------------------- the two-vehicle flight


def test_pair_logs_from_data_yaml(real_logs: Path, tmp_path: Path) -> None:
    d = real_logs / "crazyflie"
    assert pair_logs([d / "cf9_02", d / "cf3_02"]) == [(d / "cf3_02", d / "cf9_02")]
    # without data.yaml: by flight number
    for name in ("a1_07", "b2_07", "a1_08"):
        (tmp_path / name).write_bytes(b"\xbc")
    assert pair_logs([tmp_path / "a1_07", tmp_path / "a1_08", tmp_path / "b2_07"]) == [
        (tmp_path / "a1_07", tmp_path / "b2_07")
    ]
    # data.yaml pairs names that differ in number (cf3_34 with cf9_33)
    (tmp_path / "data.yaml").write_text("x:\n  - y:\n    - cf3_34 cf9_33\n")
    for name in ("cf3_34", "cf9_33"):
        (tmp_path / name).write_bytes(b"\xbc")
    assert pair_logs([tmp_path / "cf3_34", tmp_path / "cf9_33"]) == [
        (tmp_path / "cf3_34", tmp_path / "cf9_33")
    ]


def _brute_force_offset(ref: FlightLog, other: FlightLog) -> tuple[float, float]:
    """Offset minimising the RMS payload distance, by plain search (independent of align_payload)."""
    r, o = ref.stream("pose[payload]"), other.stream("pose[payload]")
    pr = np.stack([r["x_m"], r["y_m"], r["z_m"]], axis=1)
    best = (np.inf, 0.0)
    for off in np.arange(-0.2, 0.2, 0.0005):
        t = r.t_s - off
        inside = (t >= o.t_s[0]) & (t <= o.t_s[-1])
        po = np.stack([np.interp(t[inside], o.t_s, o[c]) for c in ("x_m", "y_m", "z_m")], axis=1)
        rms = float(np.sqrt(np.mean(np.sum((po - pr[inside]) ** 2, axis=1))))
        best = min(best, (rms, float(off)))
    return best[1], best[0]


def test_two_vehicle_clocks_aligned_by_payload(cf_logs: dict[str, FlightLog]) -> None:
    cf3, cf9 = (cf_logs[rel] for rel in CF_LOGS)
    al = align_payload(cf3, cf9)
    assert al.method == "xcorr:pose[payload]"
    assert al.source.endswith("cf9_02")
    want, want_rms = _brute_force_offset(cf3, cf9)
    assert al.offset_s == pytest.approx(want, abs=2e-3)
    rms, worst, overlap = payload_residual_m(cf3, cf9, al.offset_s)
    # measured: 0.9 mm RMS, 6.0 mm max over 8.0 s (positions are logged in whole millimetres)
    assert rms < 2e-3
    assert worst < 1e-2
    assert rms <= want_rms + 1e-4
    assert overlap > 7.5
    assert al.confidence > 0.99
    assert "mm RMS" in al.detail
    # unaligned (boot clocks taken as equal) is measurably worse
    boot_only = cf3.details["boot_time_start_s"] - cf9.details["boot_time_start_s"]
    assert payload_residual_m(cf3, cf9, -boot_only)[0] > 3 * rms


def test_align_recovers_a_known_shift(tmp_path: Path) -> None:
    ref = open_log(_known(tmp_path, n=400, name="a_01"))
    (tmp_path / "b").mkdir()
    other_path = _known(tmp_path / "b", n=400, name="b_01")
    other = open_log(other_path)
    # the same track: shift the other's time base by a known amount through a renamed copy
    shifted = FlightLog(
        source=other.source,
        format=other.format,
        sha256=other.sha256,
        duration_s=other.duration_s,
        streams={
            "pose[payload]": type(other.stream("pose[payload]"))(
                name="pose[payload]",
                t_s=other.stream("pose[payload]").t_s - 0.137,
                columns=other.stream("pose[payload]").columns,
                provenance=other.stream("pose[payload]").provenance,
            )
        },
    )
    al = align_payload(ref, shifted)
    assert al.offset_s == pytest.approx(0.137, abs=1e-3)


@pytest.mark.parametrize("rel", CF_LOGS)
def test_cable_angle_from_positions_matches_controller(rel: str, cf_logs: dict[str, FlightLog]) -> None:
    log = cf_logs[rel]
    pos, pay, cable = log.stream("local_position"), log.stream("pose[payload]"), log.stream("cable")
    v = np.stack([pos[c] - pay[c] for c in ("x_m", "y_m", "z_m")], axis=1)  # vehicle - payload
    length = np.linalg.norm(v, axis=1)
    beta_pos = np.degrees(np.arccos(v[:, 2] / length))
    beta_ctrl = np.degrees(np.arccos(np.clip(cable["uz_norm"], -1, 1)))
    # measured: 0.15 deg max, 0.07 deg RMS (1 mm position quantisation on a 0.5 m cable is 0.11 deg)
    assert np.max(np.abs(beta_pos - beta_ctrl)) < 0.25
    # the full direction agrees too, and the cable is the 0.5 m of the setup
    u = v / length[:, None]
    uc = np.stack([cable["ux_norm"], cable["uy_norm"], cable["uz_norm"]], axis=1)
    assert np.degrees(np.arccos(np.clip(np.sum(u * uc, axis=1), -1, 1))).max() < 0.25
    assert np.median(length) == pytest.approx(0.5, abs=0.01)
    assert 5.0 < np.median(beta_pos) < 25.0
    # the controller's desired direction is a setpoint, not a measurement: it differs by degrees
    sp = log.stream("cable_setpoint")
    beta_sp = np.degrees(np.arccos(np.clip(sp["uz_norm"], -1, 1)))
    assert np.sqrt(np.mean((beta_sp - beta_pos) ** 2)) < 6.0


@pytest.mark.parametrize("rel", CF_LOGS)
def test_attitude_tilts_thrust_towards_the_acceleration(rel: str, cf_logs: dict[str, FlightLog]) -> None:
    """FLU body to ENU world: the body z axis leans the way the vehicle accelerates (from its velocity)."""
    log = cf_logs[rel]
    att, pos = log.stream("attitude"), log.stream("local_position")
    q = np.stack([att[c] for c in ("qw", "qx", "qy", "qz")], axis=1)
    w, x, y, z = q.T
    body_z_east = 2 * (x * z + w * y)  # third column of the rotation matrix, typed here
    body_z_north = 2 * (y * z - w * x)
    smooth = np.ones(9) / 9
    a_east = np.gradient(np.convolve(pos["vx_m_s"], smooth, "same"), pos.t_s)
    a_north = np.gradient(np.convolve(pos["vy_m_s"], smooth, "same"), pos.t_s)
    # measured: 0.98 / 0.99 (cf3), 0.99 / 0.99 (cf9)
    assert np.corrcoef(body_z_east, a_east)[0, 1] > 0.9
    assert np.corrcoef(body_z_north, a_north)[0, 1] > 0.9


# ---------------------------------------------------------------- logs written here


@pytest.mark.parametrize("version", [1, 2])
def test_written_log_round_trip(tmp_path: Path, version: int) -> None:
    path = _known(tmp_path, version=version)
    assert guess_format(path) == "crazyflie"
    log = open_log(path)
    assert not log.warnings
    pos = log.stream("local_position")
    assert len(pos) == 200
    assert pos.t_s[-1] - pos.t_s[0] == pytest.approx(1.99, abs=1e-9)
    np.testing.assert_allclose(pos["x_m"], [_ff_values(i)[0] / 1000 for i in range(200)])
    np.testing.assert_allclose(pos["y_m"], 0.25)
    np.testing.assert_allclose(log.stream("pose[payload]")["z_m"], 0.4)
    np.testing.assert_allclose(log.stream("thrust")["thrust_n"], 0.42, rtol=1e-6)
    np.testing.assert_allclose(log.stream("motor_pwm[3]")["duty_frac"], 43000 / 65535)
    np.testing.assert_allclose(log.stream("motor_pwm[0]")["duty_frac"] * 65535, 40000 + np.arange(200))
    bat = log.stream("battery[0]")
    np.testing.assert_allclose(bat["voltage_v"], 4.1 - 0.01 * pos.t_s + pos.t_s[0] * 0.01, rtol=1e-6)
    # attitude: roll 0.1, pitch -0.05, yaw 0.5 rad; tilt cos = cos(roll) cos(pitch)
    att = log.stream("attitude")
    q = np.stack([att["qw"], att["qx"], att["qy"], att["qz"]], axis=1)
    tilt = np.degrees(np.arccos(1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)))
    np.testing.assert_allclose(tilt, np.degrees(np.arccos(np.cos(0.1) * np.cos(-0.05))), atol=1e-5)
    yaw = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
    np.testing.assert_allclose(yaw, 0.5, atol=1e-6)
    # float16 event payload
    usd = decode(path)
    np.testing.assert_allclose(usd.values["qpSolved"]["Fd"], [0.125 * (i % 7) for i in range(0, 200, 5)])
    assert usd.crc == "ok"
    assert log.metadata["vehicle"] == "cf7"
    assert open_log(path, vehicle="payload_cf").metadata["vehicle"] == "payload_cf"


def test_ring_buffer_drops_are_gaps(tmp_path: Path) -> None:
    log = open_log(_known(tmp_path, drop=[50, 51, 52, 120]))
    g = log.details["gaps"]
    assert g["count"] == 2
    assert g["records_lost"] == 4
    assert g["longest_s"] == pytest.approx(0.04, abs=1e-9)
    assert g["longest_at_s"] == pytest.approx(0.49, abs=1e-9)
    assert any("2 gaps" in w and "4 records lost" in w and "40.0 ms" in w for w in log.warnings)


def test_vehicle_from_name() -> None:
    assert vehicle_from_name("cf3_02") == "cf3"
    assert vehicle_from_name("/x/cf12_103") == "cf12"
    assert vehicle_from_name("log00") is None


# ---------------------------------------------------------------- damaged copies

runner = CliRunner()


def _cli_info(path: Path) -> tuple[int, str]:
    res = runner.invoke(app, ["info", str(path), "--json"])
    assert "Traceback" not in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    return res.exit_code, res.output


@pytest.mark.parametrize("keep", [3, 20, 1000, 1294, 1300, 100_000, 207_004, 207_006])
def test_cut_real_log(real_logs: Path, tmp_path: Path, keep: int) -> None:
    data = (real_logs / "crazyflie/cf3_02").read_bytes()
    cut = tmp_path / "cf3_02"
    cut.write_bytes(data[:keep])
    header = 1294
    if keep < header + 10 + 228:  # cut in the header or before the first complete record
        with pytest.raises(CorruptLogError, match=str(cut)) as err:
            open_log(cut)
        assert "\n" not in str(err.value)
        code, out = _cli_info(cut)
        assert code == 2 and "error:" in out
        return
    log = open_log(cut)
    assert log.details["crc32"] == "missing"
    assert any("byte" in w and "CRC" in w for w in log.warnings)
    assert log.duration_s <= 8.0325
    code, _ = _cli_info(cut)
    assert code == 0


def test_cut_at_record_boundary_says_no_crc(tmp_path: Path) -> None:
    path = _known(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[:-4])  # a log not stopped cleanly: complete records, no CRC
    log = open_log(path)
    assert log.details["crc32"] == "missing"
    assert any(f"{len(data) - 4:,} bytes" in w and "CRC-32" in w for w in log.warnings)
    assert len(log.stream("local_position")) == 200


def test_crc_flipped(real_logs: Path, tmp_path: Path) -> None:
    data = bytearray((real_logs / "crazyflie/cf9_02").read_bytes())
    data[-1] ^= 0xFF
    bad = tmp_path / "cf9_02"
    bad.write_bytes(bytes(data))
    log = open_log(bad)
    assert log.details["crc32"] == "mismatch"
    assert any(f"first {len(data) - 4:,} bytes" in w for w in log.warnings)
    assert log.topics[0].count == 809  # every record still read
    code, out = _cli_info(bad)
    assert code == 0 and "CRC-32" in out


def test_damaged_value_byte_fails_crc(tmp_path: Path) -> None:
    path = _known(tmp_path)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    assert open_log(path).details["crc32"] == "mismatch"


def test_record_id_not_in_header(real_logs: Path, tmp_path: Path) -> None:
    data = bytearray((real_logs / "crazyflie/cf3_02").read_bytes())
    usd = decode(real_logs / "crazyflie/cf3_02")
    # walk to the 100th record with the sizes facts.json gives (10-byte head + payload)
    size = {0xFFFF: 10 + 228, 2: 10 + 8}
    pos = usd.header_bytes
    for _ in range(100):
        pos += size[data[pos] | (data[pos + 1] << 8)]
    data[pos : pos + 2] = struct.pack("<H", 77)
    bad = tmp_path / "cf3_02"
    bad.write_bytes(bytes(data))
    log = open_log(bad)
    assert any(
        f"byte {pos:,} has id 77" in w and f"last {len(data) - pos:,} bytes" in w for w in log.warnings
    )
    assert sum(t.count for t in log.topics) == 100
    code, _ = _cli_info(bad)
    assert code == 0


def test_first_record_id_not_in_header(tmp_path: Path) -> None:
    path = write_usd(tmp_path / "x_01", [(FF, "fixedFrequency", [("a.b", "f")])], [], crc=False)
    path.write_bytes(path.read_bytes() + struct.pack("<HQf", 9, 1, 1.0))
    header = 5 + 2 + len(b"fixedFrequency\0") + 2 + len(b"a.b(f)\0")
    with pytest.raises(CorruptLogError, match=rf"first record \(byte {header}\) has id 9"):
        open_log(path)


@pytest.mark.parametrize("delta", [-2, -1, 1, 5])
def test_header_variable_count_lies(real_logs: Path, tmp_path: Path, delta: int) -> None:
    data = bytearray((real_logs / "crazyflie/cf3_02").read_bytes())
    # fixedFrequency is the first event type: u16 id at 5, name + NUL, then u16 n_vars
    at = 5 + 2 + len(b"fixedFrequency\0")
    (n_vars,) = struct.unpack_from("<H", data, at)
    assert n_vars == 68
    data[at : at + 2] = struct.pack("<H", n_vars + delta)
    bad = tmp_path / "cf3_02"
    bad.write_bytes(bytes(data))
    with pytest.raises(CorruptLogError, match=str(bad)) as err:
        open_log(bad)
    assert "header" in str(err.value)
    code, out = _cli_info(bad)
    assert code == 2 and "error:" in out


@pytest.mark.parametrize(
    ("head", "match"),
    [
        (struct.pack("<BHH", 0xBC, 3, 1), "version 3"),
        (struct.pack("<BHH", 0xBC, 2, 0), "no event types"),
        (
            struct.pack("<BHHH", 0xBC, 2, 65535, FF) + b"fixedFrequency\0" + struct.pack("<H", 65535),
            "declares",
        ),
        (
            struct.pack("<BHHH", 0xBC, 2, 65535, FF) + b"ff\0" + struct.pack("<H", 1) + b"a.b(f)\0",
            "65535 event types",
        ),
        (struct.pack("<BHHH", 0xBC, 2, 1, FF) + b"ff\0" + struct.pack("<H", 1) + b"a.b(q)\0", "not a 'group"),
        (struct.pack("<BHHH", 0xBC, 2, 1, FF) + b"ff", "no NUL"),
    ],
)
def test_bad_headers_are_clear_errors(tmp_path: Path, head: bytes, match: str) -> None:
    path = tmp_path / "bad_01"
    path.write_bytes(head + b"\x01" * 8)
    with pytest.raises(CorruptLogError, match=match) as err:
        decode(path)
    assert str(path) in str(err.value)


def test_source_unchanged_and_copy_same_sha(real_logs: Path, tmp_path: Path) -> None:
    src = real_logs / "crazyflie/cf3_02"
    before = src.read_bytes()
    log = open_log(src)
    assert src.read_bytes() == before
    shutil.copy(src, tmp_path / "cf3_02")
    assert open_log(tmp_path / "cf3_02").sha256 == log.sha256


def test_empty_file_is_a_clear_error(tmp_path: Path) -> None:
    empty = tmp_path / "cf3_09"
    empty.write_bytes(b"")
    with pytest.raises(InputFileError, match="empty"):
        open_log(empty, format="crazyflie")
    code, out = _cli_info(empty)
    assert code == 2 and "empty" in out


def test_is_a_reader() -> None:
    assert isinstance(get_reader("crazyflie"), Reader)
    assert get_reader("crazyflie").suffixes == ()


def test_one_damaged_timestamp_drops_only_its_neighbourhood(tmp_path: Path) -> None:
    path = _known(tmp_path, n=100)
    data = bytearray(path.read_bytes())
    usd = decode(path)
    # fixedFrequency record 90: records before it are 90 periodic + 18 events (every 5th from 0)
    rec_ff = 10 + struct.calcsize("<" + "".join(c for _, c in FF_VARS))
    rec_ev = 10 + struct.calcsize("<" + "".join(c for _, c in EVENT_VARS))
    pos = usd.header_bytes + 90 * rec_ff + 18 * rec_ev
    assert data[pos : pos + 2] == b"\xff\xff"
    data[pos + 2 : pos + 10] = struct.pack("<Q", 0)  # a timestamp zeroed
    path.write_bytes(bytes(data))
    log = open_log(path)
    assert 97 <= len(log.stream("local_position")) <= 99
    assert any("out-of-order" in w for w in log.warnings)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    flips=st.lists(
        st.tuples(st.integers(min_value=0, max_value=1400), st.integers(min_value=1, max_value=255)),
        min_size=1,
        max_size=4,
    ),
    keep=st.integers(min_value=0, max_value=6000),
)
def test_damaged_header_or_start_never_a_traceback(
    real_logs: Path, flips: list[tuple[int, int]], keep: int
) -> None:
    """Bytes flipped in the header and the first records, the file cut anywhere: a warning or our error."""
    data = bytearray((real_logs / "crazyflie/cf3_02").read_bytes()[:6000])
    for at, mask in flips:
        data[at] ^= mask
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cf3_02"
        path.write_bytes(bytes(data[: max(keep, 1)] if keep < len(data) else data))
        try:
            log = open_log(path, format="crazyflie")
        except RotequilError as err:
            assert str(path) in str(err)  # noqa: PT017
            assert "\n" not in str(err)  # noqa: PT017
        else:
            assert log.warnings  # no CRC any more: it must say so
