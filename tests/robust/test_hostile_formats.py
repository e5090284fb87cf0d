"""For every format: empty, random, header only, cut at ten offsets, a corrupted definition, a lying
length field, absurd timestamps (0, max, backwards), NaN/Inf values and unexpected metadata types.

Each file is read through the fuzz worker (a subprocess with a time and a
memory limit): the outcome must be a flight log (with a warning where the
file is damaged) or one sentence (a RotequilError), never a traceback or a
hang, and the source must be unchanged.
"""

from __future__ import annotations

import hashlib
import math
import random
import shutil
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotequil_logs.sim.ros_writers import (
    RosMessage,
    battery_state,
    write_mcap_ros2,
    write_ros1_bag,
    write_ros2_bag,
)
from tests.fuzz.harness import run_cases
from tests.fuzz.mutate import _lie, records
from tests.robust import builders as b

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "sample_data" / "formats"
SEEDS = {
    "ulog": REPO / "sample_data/campaign/logs/static_b45/static_b45_quad1.ulg",
    "dataflash": SAMPLES / "bin" / "static_b45_quad1.bin",
    "tlog": SAMPLES / "tlog" / "static_b45_quad1.tlog",
    "mcap": SAMPLES / "mcap" / "static_b45_quad1.mcap",
    "ros1": SAMPLES / "bag" / "static_b45_quad1.bag",
    "ros2": SAMPLES / "ros2" / "static_b45_quad1",
}
SUFFIX = {
    "ulog": ".ulg",
    "dataflash": ".bin",
    "tlog": ".tlog",
    "mcap": ".mcap",
    "ros1": ".bag",
    "ros2": ".db3",
}
HEADERS = {
    "ulog": b.ulog_header(),
    "dataflash": b.df_fmt(128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns"),
    "tlog": struct.pack(">Q", 1_600_000_000_000_000) + b"\xfd\x09",
    "mcap": b"\x89MCAP0\r\n\x01\x0e\x00\x00\x00\x00\x00\x00\x00\x04\x00\x00\x00ros2\x02\x00\x00\x00py",
    "ros1": b"#ROSBAG V2.0\n",
    "ros2": b"SQLite format 3\x00",
}
#: Cases where data is lost or repaired: a flight log read from them must say so in a warning.
#: (A lying length or corrupted definition that the reader never needs may be read silently:
#: the mcap library parses records by content, rosbags decodes with its own type store.)
MUST_WARN = ("cut", "ts-max", "ts-backwards")
T0_NS = 1_700_000_000 * 10**9


def _times(kind: str, n: int = 40) -> list[int]:
    """Boot-time microseconds with the named absurdity."""
    base = [1_000_000 + 100_000 * k for k in range(n)]
    if kind == "ts-zero":
        return [0] * 5 + base
    if kind == "ts-max":
        return [*base, 2**64 - 1]
    return [*base[:20], base[5], *base[20:]]  # backwards


def _ros_messages(times_ns: list[int], *, values: tuple[float, float] = (16.0, 10.0)) -> list[RosMessage]:
    v, i = values
    return [
        RosMessage(
            "/battery",
            "sensor_msgs/msg/BatteryState",
            t,
            battery_state(t if t < 2**31 * 10**9 else T0_NS, voltage_v=v, current_a=i),  # int32 seconds
        )
        for t in times_ns
    ]


def _ros_times(kind: str, fmt: str = "mcap") -> list[int]:
    base = [T0_NS + 100_000_000 * k for k in range(40)]
    if kind == "ts-zero":
        return [1] * 5 + base
    if kind == "ts-max":  # the largest time each format can store (ROS 1: uint32 seconds)
        return [*base, (2**32 - 1) * 10**9 + 999999999 if fmt == "ros1" else 2**63 - 1]
    return [*base[:20], base[5], *base[20:]]


def _write(fmt: str, root: Path, name: str, data: bytes) -> Path:
    if fmt == "ros2":
        d = root / name
        shutil.copytree(SEEDS["ros2"], d)
        (d / "static_b45_quad1.db3").write_bytes(data)
        return d
    p = root / f"{name}{SUFFIX[fmt]}"
    p.write_bytes(data)
    return p


def _seed_bytes(fmt: str) -> bytes:
    p = SEEDS[fmt]
    return (p / "static_b45_quad1.db3").read_bytes() if fmt == "ros2" else p.read_bytes()


def _corrupt_definition(fmt: str, data: bytes) -> bytes:
    buf = bytearray(data)
    if fmt == "ulog":
        k = data.index(b"battery_status:")
        buf[k + 15 : k + 40] = b"Q[99999999] ;;; float ]]["[:25]
    elif fmt == "dataflash":
        k = data.index(b"\xa3\x95\x80", 89)
        buf[k + 9 : k + 25] = b"\x07zz\xff" * 4
    elif fmt == "tlog":
        # a packet of an unknown message id with a consistent length
        buf[9 + 8 : 9 + 10] = b"\xff\xff"
    else:  # a message definition inside the file: the BatteryState text
        for needle in (b"float32 voltage", b"voltage", b"BatteryState"):
            k = data.find(needle)
            if k >= 0:
                buf[k : k + len(needle)] = bytes((c ^ 0x55) for c in needle)
                break
    return bytes(buf)


def _build(root: Path) -> dict[str, tuple[str, Path, str]]:
    """case id -> (format, path, case kind)."""
    rng = np.random.default_rng(13)
    out: dict[str, tuple[str, Path, str]] = {}
    for fmt in SEEDS:
        seed = _seed_bytes(fmt)

        def add(kind: str, data: bytes, *, label: str = "", fmt: str = fmt) -> None:
            name = f"{fmt}-{kind}{label}"
            out[name] = (fmt, _write(fmt, root, name, data), kind)

        add("empty", b"")
        add("random", rng.bytes(4096))
        add("random-magic", HEADERS[fmt] + rng.bytes(4096))
        add("header-only", HEADERS[fmt])
        bounds = {e for _, e in records(seed, fmt)} if fmt in ("ulog", "dataflash", "tlog", "mcap") else set()
        for k in range(10):
            at = (k + 1) * len(seed) // 11
            at += 1 if at in bounds else 0  # inside a record, so the cut is visible
            add("cut", seed[:at], label=f"-{k}")
        add("definition", _corrupt_definition(fmt, seed))
        for k in range(3):
            buf = bytearray(seed)
            recs = records(seed, "csv" if fmt == "ros2" else fmt)
            _lie(buf, random.Random(k), fmt, recs[: max(4, len(recs) // 4)])
            add("lying-length", bytes(buf), label=f"-{k}")

        for kind in ("ts-zero", "ts-max", "ts-backwards"):
            if fmt == "ulog":
                add(kind, b.battery_ulog(_times(kind)))
            elif fmt == "dataflash":
                add(kind, b.dataflash_log(_times(kind)))
            elif fmt == "tlog":
                stamps = [1_600_000_000_000_000 + t for t in _times(kind)]
                if kind == "ts-max":
                    stamps[-1] = 2**64 - 1
                add(
                    kind,
                    b"".join(
                        b.tlog_record(s, b.mavlink2_battery_status(k % 256)) for k, s in enumerate(stamps)
                    ),
                )
            else:
                _ros_log(fmt, root, f"{fmt}-{kind}", _ros_messages(_ros_times(kind, fmt)))
                out[f"{fmt}-{kind}"] = (fmt, _ros_path(fmt, root, f"{fmt}-{kind}"), kind)

        for label, values in (("nan", (math.nan, math.nan)), ("inf", (math.inf, -math.inf))):
            name = f"{fmt}-values-{label}"
            if fmt == "ulog":
                data = bytearray(b.battery_ulog(_times("ts-backwards")[:20]))
                data += b.ulog_data(0, struct.pack("<Qff", 9_000_000, *values))
                add(f"values-{label}", bytes(data))
            elif fmt == "dataflash":
                data = bytearray(b.dataflash_log(_times("ts-zero")[5:]))
                data += b.df_record(130, struct.pack("<Qff", 9_000_000, *values))
                add(f"values-{label}", bytes(data))
            elif fmt == "tlog":
                stamp = 1_600_000_000_000_000
                add(
                    f"values-{label}",
                    b.tlog_record(stamp, b.mavlink2_battery_status(0))
                    + b.tlog_record(stamp + 1000, b.mavlink2_attitude(1, *values)),
                )
            else:
                _ros_log(fmt, root, name, _ros_messages(_ros_times("ts-zero")[5:], values=values))
                out[name] = (fmt, _ros_path(fmt, root, name), f"values-{label}")

        for label, info in _metadata_variants(fmt):
            name = f"{fmt}-metadata-{label}"
            if fmt == "ulog":
                add(f"metadata-{label}", b.battery_ulog(_times("ts-zero")[5:], info=info))
            elif fmt == "ros2":
                d = root / name
                shutil.copytree(SEEDS["ros2"], d)
                (d / "metadata.yaml").write_bytes(info)
                out[name] = (fmt, d, f"metadata-{label}")
            elif fmt == "dataflash":
                log = b.dataflash_log(_times("ts-zero")[5:]) + b.df_fmt(134, 3 + 64, "MSG", "Z", "Message")
                add(f"metadata-{label}", log + b.df_record(134, info.ljust(64, b"\0")[:64]))
            elif fmt == "tlog":
                add(
                    f"metadata-{label}",
                    b.tlog_record(1_600_000_000_000_000, b.mavlink2_battery_status(0)) + info,
                )
            else:
                add(f"metadata-{label}", seed.replace(b"ros2", info[:4].ljust(4, b"\0"), 1))
    return out


def _metadata_variants(fmt: str) -> list[tuple[str, bytes]]:
    if fmt == "ulog":
        keys = ("sys_name", "ver_hw", "ver_sw", "sys_uuid", "ver_sw_release", "time_ref_utc")
        out = []
        for key in keys:
            out.append((f"{key}-int", b.ulog_info(f"int32_t {key}", struct.pack("<i", -7))))
            out.append((f"{key}-text", b.ulog_info(f"char[5] {key}", b"\x07ab\xffc")))
            out.append(
                (f"{key}-array", b.ulog_info(f"float[3] {key}", struct.pack("<3f", 1.0, math.nan, 3.0)))
            )
        return out
    if fmt == "ros2":
        text = (SEEDS["ros2"] / "metadata.yaml").read_text()
        return [
            ("storage-int", text.replace("storage_identifier: sqlite3", "storage_identifier: 7").encode()),
            ("paths-map", text.replace("relative_file_paths:", "relative_file_paths: {a: 1}\nx:").encode()),
            ("count-text", text.replace("message_count:", "message_count: many\n  y:", 1).encode()),
            ("distro-list", (text + "\n  ros_distro: [1, 2]\n").encode()),
        ]
    if fmt == "dataflash":
        return [("firmware-binary", b"ArduCopter V4\x07\x08\xff\xfe"), ("firmware-empty", b"")]
    return [("garbage", b"\x07\x00\xff" * 5), ("binary", bytes(range(256)))]


def _ros_path(fmt: str, root: Path, name: str) -> Path:
    return root / (f"{name}.mcap" if fmt == "mcap" else f"{name}.bag" if fmt == "ros1" else name)


def _ros_log(fmt: str, root: Path, name: str, messages: list[RosMessage]) -> None:
    path = _ros_path(fmt, root, name)
    writer: Callable[..., Any] = {"mcap": write_mcap_ros2, "ros1": write_ros1_bag, "ros2": write_ros2_bag}[
        fmt
    ]
    writer(path, messages)


def _digest(p: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(p.rglob("*")) if p.is_dir() else [p]:
        if f.is_file():
            h.update(f.name.encode() + f.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[str, dict[str, Any], bool]]:
    root = tmp_path_factory.mktemp("hostile")
    built = _build(root)
    before = {k: _digest(p) for k, (_, p, _) in built.items()}
    cases = [{"id": k, "kind": "log", "path": str(p)} for k, (_, p, _) in built.items()]
    results = {r["id"]: r for r in run_cases(cases, timeout_s=20.0, mem_mb=2048)}
    return {k: (kind, results[k], _digest(p) == before[k]) for k, (_, p, kind) in built.items()}


def test_every_format_has_every_kind_of_case(outcomes: dict[str, tuple[str, dict[str, Any], bool]]) -> None:
    kinds = {"empty", "random", "header-only", "cut", "definition", "lying-length", "ts-zero", "ts-max",
             "ts-backwards", "values-nan", "values-inf"}  # fmt: skip
    for fmt in SEEDS:
        have = {kind for k, (kind, _, _) in outcomes.items() if k.startswith(f"{fmt}-")}
        assert kinds <= have, (fmt, kinds - have)
        assert sum(kind == "cut" for k, (kind, _, _) in outcomes.items() if k.startswith(f"{fmt}-")) == 10
        assert any(
            kind.startswith("metadata-") for k, (kind, _, _) in outcomes.items() if k.startswith(f"{fmt}-")
        )


@pytest.mark.parametrize("fmt", list(SEEDS))
def test_no_traceback_hang_or_change(fmt: str, outcomes: dict[str, tuple[str, dict[str, Any], bool]]) -> None:
    bad = {
        k: r
        for k, (kind, r, same) in outcomes.items()
        if k.startswith(f"{fmt}-") and (r["outcome"] not in ("ok", "error") or not same)
    }
    assert not bad, bad


@pytest.mark.parametrize("fmt", list(SEEDS))
def test_damage_that_is_read_is_warned_about(
    fmt: str, outcomes: dict[str, tuple[str, dict[str, Any], bool]]
) -> None:
    silent = [
        k
        for k, (kind, r, _) in outcomes.items()
        if k.startswith(f"{fmt}-") and kind in MUST_WARN and r["outcome"] == "ok" and not r.get("warnings")
    ]
    assert not silent, silent
