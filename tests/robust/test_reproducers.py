"""Every hostile input listed in issue 13, rebuilt here, read under a time and memory limit.

The files are built byte by byte (:mod:`tests.robust.builders`) or derived from
the simulated sample logs. All of them go through the fuzz worker
(:mod:`tests.fuzz.harness`) in one batch, so a regression that hangs or
allocates without bound fails its test instead of stalling the suite; the
exact numbers (samples kept, warnings) are then checked in-process.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotequil_logs.errors import CorruptLogError, InputFileError
from rotequil_logs.ingest import open_log
from tests.fuzz.harness import run_cases
from tests.robust import builders as b

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "sample_data" / "formats"
T_US = list(range(1_000_000, 21_000_000, 200_000))


def _ulog_cases() -> dict[str, bytes]:
    gps = b.ulog_format("sensor_gps:uint64_t timestamp;uint64_t time_utc_usec;")
    return {
        "ulog_ver_sw_release_text.ulg": b.battery_ulog(
            T_US, info=b.ulog_info("char[7] ver_sw_release", b"v1.15.0")
        ),
        # a subscription header claiming 200 bytes at the end of the file: pyulog seeks before the start
        "ulog_19_bytes.ulg": b.ulog_header() + struct.pack("<HB", 200, ord("A")),
        "ulog_self_containing.ulg": b.battery_ulog(
            T_US, extra_definitions=b.ulog_format("loop:uint64_t timestamp;loop inner;")
        )
        + b.ulog_subscribe("loop", 1),
        "ulog_mutual_recursion.ulg": b.battery_ulog(
            T_US, extra_definitions=b.ulog_format("a:uint64_t timestamp;b x;") + b.ulog_format("b:a y;")
        )
        + b.ulog_subscribe("a", 1),
        "ulog_no_timestamp_field.ulg": b.battery_ulog(T_US, extra_definitions=b.ulog_format("nt:float x;"))
        + b.ulog_subscribe("nt", 1)
        + b.ulog_data(1, struct.pack("<f", 1.0)),
        "ulog_start_timestamp_max.ulg": b.battery_ulog(T_US, start_us=2**64 - 1),
        "ulog_time_utc_max.ulg": b.battery_ulog(T_US, extra_definitions=gps)
        + b.ulog_subscribe("sensor_gps", 1)
        + b.ulog_data(1, struct.pack("<QQ", 2_500_000, 2**63 + 5)),
        "ulog_nested_arrays.ulg": b.battery_ulog(
            T_US,
            extra_definitions=b.ulog_format("c:uint8_t v;")
            + b.ulog_format("b:c[65535] x;")
            + b.ulog_format("big:uint64_t timestamp;b[65535] y;"),
        )
        + b.ulog_subscribe("big", 1),
        "ulog_last_timestamp_max.ulg": b.battery_ulog([*T_US[:49], 2**64 - 1]),
        # 80 kB of info messages, then an unknown message type claiming 60,000 bytes where 1,999 are
        # left: pyulog seeks back by the claimed size, lands 58 kB before, re-reads the info messages
        # (appending each again) and returns to the same place, forever
        "ulog_definitions_loop.ulg": b.ulog_header()
        + b"".join(
            b.ulog_msg("M", b"\x00" + bytes([14]) + b"char[1] k_%04d" % (k % 10_000) + b"x")
            for k in range(4000)
        )
        + struct.pack("<HB", 60_000, 0)
        + b"\x00" * 1_999,  # 60,002 - 3 - 1,999 = 58,000: back onto a message boundary
    }


def _dataflash_cases() -> dict[str, bytes]:
    base = b.dataflash_log(T_US)
    i = base.index(b"PARM") - 5
    parm_str = (
        base[:i]
        + b.df_fmt(132, 3 + 8 + 16 + 16, "PARM", "QNN", "TimeUS,Name,Value")
        + base[i + 89 :]
        + b.df_record(132, struct.pack("<Q16s16s", 1_500_000, b"BATT_CAPACITY", b"abc"))
    )
    return {
        "df_gps_week_max.bin": b.dataflash_log(T_US, gps=[(2_000_000, 100_000.0, 2.0**32 - 1)]),
        "df_gps_week_inf.bin": b.dataflash_log(T_US, gps=[(2_000_000, 100_000.0, float("inf"))]),
        "df_gps_ms_nan.bin": b.dataflash_log(T_US, gps=[(2_000_000, float("nan"), 2200.0)]),
        "df_parm_value_string.bin": parm_str,
        "df_fmt_length_0.bin": base[:89]
        + b.df_fmt(133, 0, "ZERO", "Q", "TimeUS")
        + base[89:]
        + b.df_record(133, struct.pack("<Q", 2_000_000)),
        "df_timeus_max.bin": b.dataflash_log([*T_US, 2**64 - 1]),
        "df_control_byte_in_fmt.bin": base[:89] + b.df_fmt(133, 0, "ZERO", "Q\x07", "TimeUS") + base[89:],
    }


def _tlog_cases() -> dict[str, bytes]:
    real = b.tlog_record(1_500_000_000_000_000, b.mavlink2_battery_status(0))
    seventy = real + b"\x00" * (70 - len(real))
    early = b.tlog_record(5_000_000, b.mavlink2_battery_status(0))
    later = b.tlog_record(2**63 + 10, b.mavlink2_battery_status(1))
    return {
        "tlog_70_bytes.tlog": seventy,
        "tlog_70_bytes_relative_stamp.tlog": early + b"\x00" * (70 - len(early)),
        "tlog_stamp_2_63.tlog": real
        + later
        + b.tlog_record(1_500_000_000_100_000, b.mavlink2_battery_status(2)),
        "tlog_random_after_header.tlog": real[:9] + np.random.default_rng(7).bytes(4000),
        **{f"tlog_cut_{n}.tlog": (real * 3)[:n] for n in (20, 40, 60, 100)},
    }


def _mcap_cases() -> dict[str, bytes]:
    m = (SAMPLES / "mcap" / "static_b45_quad1.mcap").read_bytes()
    out: dict[str, bytes] = {}
    k = m.index(b"zstd") if b"zstd" in m else m.index(b"lz4")
    out["mcap_compression_foo.mcap"] = m[: k - 4] + struct.pack("<I", 4) + b"fooo" + m[k + 4 :]
    # flip one byte inside the first chunk's records: its CRC no longer matches
    chunk = m.index(b"\x06", 8)  # first Chunk opcode after the magic/header
    flip = chunk + 200
    out["mcap_chunk_crc.mcap"] = m[:flip] + bytes([m[flip] ^ 0x01]) + m[flip + 1 :]
    # a wrong data-section CRC in DataEnd (opcode 0x0F: 1 + 8 + 4 bytes)
    de = m.rindex(b"\x0f\x04\x00\x00\x00\x00\x00\x00\x00")
    out["mcap_data_crc.mcap"] = m[: de + 9] + b"\x01\x02\x03\x04" + m[de + 13 :]
    return out


def _csv_cases() -> dict[str, bytes]:
    rows = "\n".join(f"{0.5 * k:.1f},16.0,{1.0 + (k // 20) % 3:.2f}" for k in range(200))
    epoch = "\n".join(f"{1_700_000_000 + 0.5 * k:.1f},16.0,{1.0 + (k // 20) % 3:.2f}" for k in range(200))
    lost = epoch.splitlines()
    lost[100] = "0000123.5,16.0,2.00"  # a time that lost its leading digits
    return {
        "csv_huge_field.csv": (
            "Time (s),Voltage (V),Current (A)\n" + rows + "\n" + "x" * 200_000 + ",1,2\n"
        ).encode(),
        "csv_20000_columns.csv": (
            ",".join(f"c{k}" for k in range(20_000))
            + "\n"
            + ",".join(["1"] * 20_000) * 1
            + "\n"
            + ",".join(["2"] * 20_000)
            + "\n"
        ).encode(),
        "csv_times_1e300.csv": (
            "Time (s),Voltage (V),Current (A)\n"
            + "\n".join(f"{1e300 * (k + 1)},16.0,{1.0 + k % 3}" for k in range(50))
            + "\n"
        ).encode(),
        "csv_time_lost_digits.csv": ("Time (s),Voltage (V),Current (A)\n" + "\n".join(lost) + "\n").encode(),
    }


def _ros2_cases(root: Path) -> dict[str, Path]:
    src = SAMPLES / "ros2" / "static_b45_quad1"
    orig = (src / "metadata.yaml").read_text()
    out: dict[str, Path] = {}

    def bag(name: str, meta: str | None = None, db: bytes | None = None, wal: bytes | None = None) -> None:
        d = root / name
        shutil.copytree(src, d)
        if meta is not None:
            (d / "metadata.yaml").write_text(meta)
        if db is not None:
            (d / "static_b45_quad1.db3").write_bytes(db)
        if wal is not None:
            (d / "static_b45_quad1.db3-wal").write_bytes(wal)
        out[name] = d

    bag("ros2_yaml_3000_deep", meta=orig + "\nx: " + "[" * 3000 + "]" * 3000 + "\n")
    laughs = 'a: &a ["x","x","x","x","x","x","x","x","x"]\n' + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [" + ",".join([f"*{chr(97 + i)}"] * 9) + "]\n" for i in range(8)
    )
    bag("ros2_yaml_billion_laughs", meta=orig + "\n" + laughs)
    bag("ros2_not_sqlite_with_wal", db=b"not an sqlite database " * 50, wal=b"w" * 100)
    bag("ros2_yaml_multiline_error", meta="rosbag2_bagfile_information: {\n  foo: [1,\n  bar")
    return out


@pytest.fixture(scope="module")
def built(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[dict[str, Path], dict[str, dict[str, Any]], dict[str, str]]:
    root = tmp_path_factory.mktemp("reproducers")
    paths: dict[str, Path] = {}
    for name, data in {
        **_ulog_cases(),
        **_dataflash_cases(),
        **_tlog_cases(),
        **_mcap_cases(),
        **_csv_cases(),
    }.items():
        (root / name).write_bytes(data)
        paths[name] = root / name
    paths.update(_ros2_cases(root))
    nested = root / "calibration_nested.json"
    nested.write_text("[" * 100_000 + "]" * 100_000)
    paths["calibration_nested.json"] = nested
    fifo = root / "fifo.ulg"
    os.mkfifo(fifo)
    paths["fifo.ulg"] = fifo
    hashes = {k: _digest(p) for k, p in paths.items() if k != "fifo.ulg"}
    cases = [
        {
            "id": name,
            "kind": "csv" if name.endswith(".csv") else "calibration" if name.endswith(".json") else "log",
            "path": str(p),
        }
        for name, p in paths.items()
    ]
    results = {r["id"]: r for r in run_cases(cases, timeout_s=20.0, mem_mb=2048)}
    return paths, results, hashes


def _digest(p: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(p.rglob("*")) if p.is_dir() else [p]:
        if f.is_file():
            h.update(f.name.encode() + f.read_bytes())
    return h.hexdigest()


ALL = sorted(
    [
        *_ulog_cases(),
        *_dataflash_cases(),
        *_tlog_cases(),
        *_csv_cases(),
        "mcap_compression_foo.mcap",
        "mcap_chunk_crc.mcap",
        "mcap_data_crc.mcap",
        "ros2_yaml_3000_deep",
        "ros2_yaml_billion_laughs",
        "ros2_not_sqlite_with_wal",
        "ros2_yaml_multiline_error",
        "calibration_nested.json",
        "fifo.ulg",
    ]
)


@pytest.mark.parametrize("name", ALL)
def test_no_traceback_hang_or_runaway_memory(name: str, built: Any) -> None:
    paths, results, hashes = built
    r = results[name]
    assert r["outcome"] in ("ok", "error"), json.dumps(r)
    if name in hashes:
        assert _digest(paths[name]) == hashes[name], "the source changed"


def _log(built: Any, name: str) -> Any:
    return open_log(built[0][name])


def test_ver_sw_release_as_text_keeps_the_data(built: Any) -> None:
    log = _log(built, "ulog_ver_sw_release_text.ulg")
    assert len(log.streams["battery[0]"]) == len(T_US)
    assert log.metadata["software_release"] == "v1.15.0"
    assert any("ver_sw_release" in w for w in log.warnings)


@pytest.mark.parametrize(
    "name", ["ulog_self_containing.ulg", "ulog_mutual_recursion.ulg", "ulog_nested_arrays.ulg"]
)
def test_damaged_ulog_definitions_are_skipped_with_a_warning(name: str, built: Any) -> None:
    log = _log(built, name)
    assert len(log.streams["battery[0]"]) == len(T_US)
    assert any("format definitions are damaged" in w for w in log.warnings)


def test_one_huge_last_timestamp_is_dropped_not_the_good_samples(built: Any) -> None:
    log = _log(built, "ulog_last_timestamp_max.ulg")
    bat = log.streams["battery[0]"]
    assert len(bat) == 49
    assert log.duration_s == pytest.approx((T_US[48] - 1_000_000) / 1e6)
    assert any("1 samples carry timestamps beyond 100 years" in w for w in log.warnings)


def test_ulog_impossible_header_start(built: Any) -> None:
    log = _log(built, "ulog_start_timestamp_max.ulg")
    assert log.duration_s == pytest.approx((T_US[-1] - T_US[0]) / 1e6)
    assert log.start_utc is None


def test_ulog_topic_without_timestamp_is_named(built: Any) -> None:
    log = _log(built, "ulog_no_timestamp_field.ulg")
    assert any("no timestamp field (nt[0])" in w for w in log.warnings)


def test_ulog_definitions_loop_is_refused_quickly(built: Any) -> None:
    r = built[1]["ulog_definitions_loop.ulg"]
    assert r["outcome"] == "error" and "again and again" in r["message"], r
    assert r["seconds"] < 5.0


def test_ulog_header_at_end_of_file(built: Any) -> None:
    with pytest.raises(CorruptLogError, match="no data messages"):
        _log(built, "ulog_19_bytes.ulg")


def test_seventy_byte_tlog_reads_its_battery_status(built: Any) -> None:
    for name in ("tlog_70_bytes.tlog", "tlog_70_bytes_relative_stamp.tlog"):
        log = _log(built, name)
        bat = log.streams["battery[0]"]
        assert len(bat) == 1
        assert bat.columns["current_a"][0] == pytest.approx(12.0)  # 1200 cA


def test_tlog_stamp_beyond_2100_is_left_out(built: Any) -> None:
    log = _log(built, "tlog_stamp_2_63.tlog")
    assert len(log.streams["battery[0]"]) == 2
    assert log.duration_s == pytest.approx(0.1)
    assert any("after the year 2100" in w for w in log.warnings)


def test_dataflash_timeus_max_does_not_become_the_duration(built: Any) -> None:
    log = _log(built, "df_timeus_max.bin")
    assert log.duration_s == pytest.approx((T_US[-1] - T_US[0]) / 1e6)
    assert any("impossible boot time" in w for w in log.warnings)


def test_dataflash_fmt_length_0_is_repaired(built: Any) -> None:
    log = _log(built, "df_fmt_length_0.bin")
    assert len(log.streams["battery[0]"]) == len(T_US)
    assert any("Length of 0" in w for w in log.warnings)


def test_dataflash_fmt_length_0_with_pymavlinks_own_indexer(
    built: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """pymavlink's pure-Python indexer (no Cython dfindexer) steps by Length: 0 never advanced."""
    monkeypatch.setenv("PYMAVLINK_FAST_INDEX", "0")
    path = built[0]["df_fmt_length_0.bin"]
    (r,) = run_cases([{"id": "fmt0", "kind": "log", "path": str(path)}], timeout_s=20.0, workers=1)
    assert r["outcome"] == "ok", r
    assert any("Length of 0" in w for w in r["warnings"])


def test_dataflash_bad_parm_and_gps(built: Any) -> None:
    log = _log(built, "df_parm_value_string.bin")
    assert any("not a number" in w for w in log.warnings)
    for name in ("df_gps_week_max.bin", "df_gps_week_inf.bin", "df_gps_ms_nan.bin"):
        assert _log(built, name).start_utc is None


def test_control_bytes_are_not_echoed(built: Any) -> None:
    with pytest.raises(CorruptLogError) as info:
        _log(built, "df_control_byte_in_fmt.bin")
    assert "\x07" not in str(info.value) and "\\x07" in str(info.value)


def test_mcap_integrity_problems_are_warned_or_refused(built: Any) -> None:
    results = built[1]
    assert results["mcap_compression_foo.mcap"]["outcome"] == "error"
    assert "unknown compression" in results["mcap_compression_foo.mcap"]["message"]
    log = _log(built, "mcap_chunk_crc.mcap")
    assert any("wrong CRC" in w for w in log.warnings)
    log = _log(built, "mcap_data_crc.mcap")
    assert any("data-section CRC" in w for w in log.warnings)


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("ros2_yaml_3000_deep", "nested deeper than 64"),
        ("ros2_yaml_billion_laughs", "YAML aliases"),
        ("ros2_not_sqlite_with_wal", "not an SQLite database"),
        ("ros2_yaml_multiline_error", "YAML does not parse"),
    ],
)
def test_ros2_hostile_metadata_one_sentence(name: str, match: str, built: Any) -> None:
    r = built[1][name]
    assert r["outcome"] == "error" and match in r["message"], r
    assert "\n" not in r["message"]


def test_fifo_is_refused_before_open(built: Any) -> None:
    with pytest.raises(InputFileError, match="FIFO"):
        _log(built, "fifo.ulg")


def test_calibration_nested_json(built: Any) -> None:
    r = built[1]["calibration_nested.json"]
    assert r["outcome"] == "error" and "nested too deeply" in r["message"], r


@pytest.mark.parametrize(
    ("name", "outcome", "match"),
    [
        ("csv_huge_field.csv", "ok", ""),
        ("csv_20000_columns.csv", "error", "20,000 fields"),
        ("csv_times_1e300.csv", "error", "neither a time since the start nor a date"),
        ("csv_time_lost_digits.csv", "ok", ""),
    ],
)
def test_bench_csv_hostile(name: str, outcome: str, match: str, built: Any) -> None:
    r = built[1][name]
    assert r["outcome"] == outcome and match in r.get("message", ""), r


def test_time_that_lost_digits_is_dropped(built: Any) -> None:
    from rotequil_logs.calibration.psu_csv import read_psu_csv

    trace = read_psu_csv(built[0]["csv_time_lost_digits.csv"])
    assert len(trace) == 199
    assert float(trace.t_s[-1]) == pytest.approx(99.5)
    assert any("out of order" in w for w in trace.warnings)


def test_event_topic_last_change_is_not_damage(tmp_path: Path) -> None:
    """A topic logged on change may be silent for minutes, then change once more (a disarm)."""
    data = bytearray(b.ulog_header(1_000_000))
    data += b.ulog_format("battery_status:uint64_t timestamp;float voltage_v;float current_a;")
    data += b.ulog_format("vehicle_status:uint64_t timestamp;uint8_t arming_state;")
    data += b.ulog_subscribe("battery_status", 0) + b.ulog_subscribe("vehicle_status", 1)
    for k in range(4000):  # battery at 10 Hz for 400 s
        t = 1_000_000 + 100_000 * k
        data += b.ulog_data(0, struct.pack("<Qff", t, 16.0, 10.0))
        if k in (10, 3990):  # armed at 2 s, disarmed 398 s later
            data += b.ulog_data(1, struct.pack("<QB", t, 2 if k == 10 else 1))
    path = tmp_path / "events.ulg"
    path.write_bytes(bytes(data))
    log = open_log(path)
    assert not [w for w in log.warnings if "backwards" in w or "damaged" in w], log.warnings
    assert {t.name: t.count for t in log.topics}["vehicle_status[0]"] == 2
    assert log.duration_s == pytest.approx(399.9)
