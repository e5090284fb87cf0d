"""The fast ROS paths against the reference readers: identical canonical streams, file by file.

Every file is read twice, with ``engine="library"`` (the reference: mcap,
mcap-ros2 and rosbags decoding one message at a time) and ``engine="fast"``
(numpy bulk decoding), and everything a later stage sees must be the same:
stream names, columns, times and values bit for bit (NaN where NaN), topics,
warnings, hash. Inputs: the real third-party logs, the bundled sample logs,
logs the simulator writes here, MCAP copies rewritten with other chunk
compressions, and damaged copies (cut, one flipped byte). A damaged file the
reference refuses must be refused by the fast path with the same error.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rotequil_logs.ingest.mcap as mcap_mod
import rotequil_logs.ingest.rosbag as rosbag_mod
from rotequil_logs.errors import RotequilError
from rotequil_logs.ingest import open_log
from rotequil_logs.sim.export import export_flight
from rotequil_logs.sim.flight import simulate_flight
from rotequil_logs.streams import FlightLog

# every test here runs with the compiled record copies and again with numpy's
pytestmark = pytest.mark.usefixtures("kernel")

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"
SAMPLE_LOGS = [
    SAMPLE / "formats/mcap/static_b45_quad1.mcap",
    SAMPLE / "formats/bag/static_b45_quad1.bag",
    SAMPLE / "formats/ros2/static_b45_quad1",
    *sorted((SAMPLE / "campaign/logs").glob("*/*.bag")),
]
REAL = ["mcap/nav2_turtlebot.mcap", "ros1/example.bag", "ros1/tilt_laser.bag", "ros2/rosbag2_test"]


def assert_same(lib: FlightLog, fast: FlightLog) -> None:
    """Everything downstream stages read is identical."""
    assert sorted(lib.streams) == sorted(fast.streams)
    for name, a in lib.streams.items():
        b = fast.streams[name]
        assert list(a.columns) == list(b.columns), name
        assert a.t_s.dtype == b.t_s.dtype and np.array_equal(a.t_s, b.t_s), name
        for col, va in a.columns.items():
            vb = b.columns[col]
            assert va.dtype == vb.dtype, (name, col)
            both_nan = np.isnan(va) & np.isnan(vb)
            assert np.array_equal(va.view(np.uint64)[~both_nan], vb.view(np.uint64)[~both_nan]), (name, col)
        assert a.provenance == b.provenance and a.labels == b.labels and a.kind == b.kind, name
    assert lib.topics == fast.topics
    assert lib.warnings == fast.warnings
    assert lib.messages == fast.messages
    assert (lib.sha256, lib.duration_s, lib.start_utc, lib.format) == (
        fast.sha256,
        fast.duration_s,
        fast.start_utc,
        fast.format,
    )
    assert lib.metadata == fast.metadata


def compare(path: Path, **kw: object) -> FlightLog | None:
    """Read with both engines; equal results, or the same refusal. The library's result (None if refused)."""
    try:
        lib = open_log(path, engine="library", **kw)  # type: ignore[arg-type]
    except RotequilError as err:
        refusal = str(err)
        kind = type(err)
    else:
        assert_same(lib, open_log(path, engine="fast", **kw))  # type: ignore[arg-type]
        return lib
    with pytest.raises(kind) as fast_err:
        open_log(path, engine="fast", **kw)  # type: ignore[arg-type]
    assert str(fast_err.value) == refusal
    return None


@pytest.mark.parametrize("rel", REAL)
def test_real_logs_identical(real_logs: Path, rel: str) -> None:
    lib = compare(real_logs / rel)
    assert lib is not None and lib.streams


@pytest.mark.parametrize("path", SAMPLE_LOGS, ids=lambda p: p.name)
def test_sample_logs_identical(path: Path) -> None:
    lib = compare(path)
    assert lib is not None and lib.streams
    compare(path, vehicle="quad1", streams={"battery", "pose"})


def test_fast_path_reads_without_the_reference_walk(monkeypatch: pytest.MonkeyPatch) -> None:
    """On clean files the fast path does the whole read itself (the reference walk is never called)."""

    def boom(*_a: object, **_k: object) -> None:
        raise AssertionError("the reference walk was used")

    monkeypatch.setattr(mcap_mod, "scan_mcap", boom)
    monkeypatch.setattr(rosbag_mod, "_walk", boom)
    for path in SAMPLE_LOGS[:3]:
        log = open_log(path, engine="fast")
        assert "battery[0]" in log.streams and len(log.streams["battery[0]"]) > 100


def test_default_engine_is_fast(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*_a: object, **_k: object) -> None:
        raise AssertionError("the reference walk was used")

    monkeypatch.setattr(mcap_mod, "scan_mcap", boom)
    assert open_log(SAMPLE_LOGS[0]).streams


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("sim")
    flight = simulate_flight("rotating", 60.0, hover_s=6.0, seed=7, name="rot_b60")
    paths: dict[str, Path] = {}
    for fmt in ("mcap", "ros1", "ros2"):
        res = export_flight(flight, out / fmt, format=fmt)
        for i, w in enumerate(res.logs):
            paths[f"{fmt}-{i}"] = Path(w.path)
    res = export_flight(flight, out / "ros2mcap", format="ros2", ros2_storage="mcap", vehicles=["quad1"])
    paths["ros2-mcap"] = Path(res.logs[0].path)
    return paths


def test_simulated_logs_identical(simulated: dict[str, Path]) -> None:
    assert {"mcap-0", "mcap-1", "ros1-0", "ros1-1", "ros2-0", "ros2-1", "ros2-mcap"} <= set(simulated)
    for path in simulated.values():
        lib = compare(path)
        assert lib is not None and lib.streams


@pytest.mark.parametrize("batch", [8192, 7])
@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
def test_mcap_chunk_compressions_identical(
    tmp_path: Path, compression: str, batch: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The sample MCAP rewritten with uncompressed, lz4 and zstd chunks (small chunks: many of them).

    ``batch``: messages of uncompressed chunks decoded together (7: almost every chunk on its own).
    """
    import rotequil_logs.ingest.fast.mcap as fast_mcap

    monkeypatch.setattr(fast_mcap, "_DECODE_BATCH", batch)
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    src = SAMPLE_LOGS[0]
    dst = tmp_path / f"copy_{compression}.mcap"
    with src.open("rb") as fin, dst.open("wb") as fout:
        reader = make_reader(fin)
        w = Writer(fout, compression=CompressionType[compression.upper()], chunk_size=16 * 1024)
        header = reader.get_header()
        w.start(profile=header.profile, library=header.library)
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages():
            if schema is not None and schema.id not in schema_ids:
                schema_ids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channel_ids:
                channel_ids[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schema_ids.get(channel.schema_id, 0)
                )
            w.add_message(channel_ids[channel.id], message.log_time, message.data, message.publish_time)
        w.finish()  # type: ignore[no-untyped-call]
    lib = compare(dst)
    assert lib is not None and len(lib.streams["battery[0]"]) > 100
    ref = open_log(src, engine="library")
    assert sorted(lib.streams) == sorted(ref.streams)
    for name, s in ref.streams.items():
        assert np.array_equal(s.t_s, lib.streams[name].t_s)
        for col, v in s.columns.items():
            assert np.array_equal(v, lib.streams[name][col], equal_nan=True), (name, col)


def _damaged(src: Path, dst_dir: Path, how: str, where: float) -> Path:
    """A copy of ``src`` (file or bag directory) cut at, or with one byte flipped at, a fraction of its size."""
    if src.is_dir():
        dst = dst_dir / src.name
        shutil.copytree(src, dst)
        target = sorted(dst.glob("*.db3"))[0]
    else:
        dst = dst_dir / src.name
        shutil.copyfile(src, dst)
        target = dst
    data = bytearray(target.read_bytes())
    pos = int(where * (len(data) - 1))
    if how == "cut":
        del data[max(pos, 1) :]
    else:
        data[pos] ^= 0x5A
    target.write_bytes(bytes(data))
    return dst


@pytest.mark.parametrize("src", SAMPLE_LOGS[:4], ids=lambda p: p.name)
@pytest.mark.parametrize(
    ("how", "where"),
    [
        ("cut", 0.37),
        ("cut", 0.9),
        ("cut", 0.999),
        ("flip", 0.05),
        ("flip", 0.3),
        ("flip", 0.55),
        ("flip", 0.8),
        ("flip", 0.97),
        ("flip", 0.995),
    ],
)
def test_damaged_copies_identical(tmp_path: Path, src: Path, how: str, where: float) -> None:
    compare(_damaged(src, tmp_path, how, where))


def test_real_damaged_copies_identical(tmp_path: Path, real_logs: Path) -> None:
    for i, rel in enumerate(REAL):
        for how, where in (("cut", 0.6), ("flip", 0.42), ("flip", 0.9)):
            d = tmp_path / f"{i}-{how}-{where}"
            d.mkdir()
            compare(_damaged(real_logs / rel, d, how, where))


def test_fallbacks_are_logged(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    cut = _damaged(SAMPLE_LOGS[0], tmp_path, "cut", 0.9)
    with caplog.at_level(logging.DEBUG, logger="rotequil_logs.ingest.fast"):
        assert open_log(cut, engine="fast").warnings
    assert any("fast MCAP path not used" in r.getMessage() for r in caplog.records)


def _rewrite_bag(src: Path, dst: Path, *, compression: str = "none", edit: object = None) -> Path:
    """``src`` rewritten in small chunks, its battery topic split over two connections (alternating).

    ``edit(i, raw)`` may replace the serialised bytes of the i-th battery message.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Writer

    with AnyReader([src]) as r:
        conns = list(r.connections)
        msgs = [(c, t, bytes(raw)) for c, t, raw in r.messages()]
    w = Writer(dst)
    if compression != "none":
        w.set_compression(Writer.CompressionFormat[compression.upper()])
    w.chunk_threshold = 16 * 1024
    with w:
        out = {
            c.id: w.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest) for c in conns
        }
        battery = next(c for c in conns if c.msgtype.endswith("BatteryState"))
        second = w.add_connection(
            battery.topic,
            battery.msgtype,
            msgdef=battery.msgdef.data,
            md5sum=battery.digest,
            callerid="/other",
        )
        k = 0
        for c, t, raw in msgs:
            if c.id == battery.id:
                if callable(edit):
                    raw = edit(k, raw)
                w.write(second if k % 3 == 1 else out[c.id], t, raw)
                k += 1
            else:
                w.write(out[c.id], t, raw)
    return dst


@pytest.mark.parametrize("batch", [8192, 7])
@pytest.mark.parametrize("compression", ["none", "lz4", "bz2"])
def test_bag_two_connections_small_chunks_identical(
    tmp_path: Path, simulated: dict[str, Path], compression: str, batch: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """One topic over two connections in many chunks, plain and compressed: merged by time as rosbags does.

    ``batch``: messages of uncompressed chunks decoded together (7: almost every chunk on its own).
    """
    import rotequil_logs.ingest.fast.rosbag1 as fast_bag

    monkeypatch.setattr(fast_bag, "_DECODE_BATCH", batch)
    bag = _rewrite_bag(simulated["ros1-0"], tmp_path / "two.bag", compression=compression)
    lib = compare(bag)
    assert lib is not None and len(lib.streams["battery[0]"]) > 100


@pytest.mark.parametrize("kind", ["longer", "shorter", "huge-sequence"])
def test_bag_one_unclean_message_late_identical(
    tmp_path: Path,
    simulated: dict[str, Path],
    kind: str,
    caplog: pytest.LogCaptureFixture,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A battery message deep in the bag that the bulk decoder refuses: the topic goes to rosbags, results equal."""

    def edit(i: int, raw: bytes) -> bytes:
        if i != 200:
            return raw
        if kind == "longer":
            return raw + b"\0\0\0\0"
        if kind == "shorter":
            return raw[:-3]
        # header (seq, stamp, frame_id), 7 float32, 4 uint8: then the length of cell_voltage
        at = 16 + int.from_bytes(raw[12:16], "little") + 28 + 4
        return raw[:at] + (1 << 20).to_bytes(4, "little") + raw[at + 4 :]

    import rotequil_logs.ingest.fast.rosbag1 as fast_bag

    monkeypatch.setattr(fast_bag, "_DECODE_BATCH", 50)  # the bad message is in a later batch
    bag = _rewrite_bag(simulated["ros1-0"], tmp_path / f"{kind}.bag", edit=edit)
    with caplog.at_level(logging.DEBUG, logger="rotequil_logs.ingest.fast"):
        lib = compare(bag)
    assert lib is not None and "battery[0]" in lib.streams
    assert any("not clean for the bulk decoder" in r.getMessage() for r in caplog.records)


def test_mcap_with_ros1_messages_identical(tmp_path: Path, simulated: dict[str, Path]) -> None:
    """ROS 1 messages in MCAP (``ros1``/``ros1msg``): decoded by mcap-ros1-support on both engines."""
    from mcap.writer import Writer
    from rosbags.highlevel import AnyReader

    dst = tmp_path / "ros1.mcap"
    with AnyReader([simulated["ros1-0"]]) as r, dst.open("wb") as fout:
        w = Writer(fout)
        w.start(profile="ros1", library="test")
        ids: dict[int, int] = {}
        for c in r.connections:
            sid = w.register_schema(c.msgtype.replace("/msg/", "/"), "ros1msg", c.msgdef.data.encode())
            ids[c.id] = w.register_channel(c.topic, "ros1", sid)
        for c, t, raw in r.messages():
            w.add_message(ids[c.id], t, bytes(raw), t)
        w.finish()  # type: ignore[no-untyped-call]
    lib = compare(dst)
    assert lib is not None and len(lib.streams["battery[0]"]) > 100


def _definitions(paths: list[Path]) -> list[tuple[str, str]]:
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    defs: list[tuple[str, str]] = []
    for p in paths:
        if p.suffix == ".mcap":
            with p.open("rb") as fh:
                summary = make_reader(fh).get_summary()
            assert summary is not None
            defs += [
                (s.data.decode(), s.name) for s in summary.schemas.values() if s.encoding.endswith("msg")
            ]
        else:
            with AnyReader([p]) as r:
                defs += [(c.msgdef.data, c.msgtype) for c in r.connections if c.msgdef.data]
    return defs


def test_sectioned_definition_parse_is_rosbags_parse(real_logs: Path) -> None:
    """Definitions parsed section by section (each once per file) give what one rosbags parse gives."""
    from rosbags.typesys import get_types_from_msg

    from rotequil_logs.ingest.fast.common import types_from_msg

    defs = _definitions([real_logs / r for r in REAL if not r.startswith("ros2/")] + SAMPLE_LOGS[:2])
    assert len(defs) > 20
    sep = "=" * 80
    header = next(t for t, n in defs if "MSG: std_msgs/Header" in t)
    odd = [
        (header.replace("MSG: std_msgs/Header", "std_msgs/Header"), "pkg/msg/NoSectionName"),
        (
            header.replace("MSG: std_msgs/Header\n", "MSG: std_msgs/Header\nnot a field line !\n"),
            "pkg/msg/Bad",
        ),
        (header + f"\n{sep}\n", "pkg/msg/TrailingSeparator"),
        ("float64 x\n", "pkg/msg/NoSections"),
    ]
    cache: dict[tuple[str, str], dict[str, object]] = {}
    for text, name in defs + odd:
        try:
            want: object = get_types_from_msg(text, name)
        except Exception as err:
            want = (type(err), str(err))
        try:
            got: object = types_from_msg(text, name, cache)
        except Exception as err:
            got = (type(err), str(err))
        assert got == want, name
        if isinstance(want, dict):
            assert isinstance(got, dict) and list(got) == list(want), name
    assert len(cache) < sum(t.count(sep) + 1 for t, _ in defs)  # shared sections were parsed once


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.integers(min_value=0, max_value=40), max_size=60),
    st.lists(st.integers(min_value=0, max_value=2), max_size=4),
)
def test_collector_times_and_repeats(values: list[int], cuts: list[int]) -> None:
    """Times added one by one and in arrays keep their order; repeats are size minus distinct values."""
    from rotequil_logs.ingest.ros_common import _repeats, _Times

    times = _Times()
    i = 0
    for k, c in enumerate([*cuts, len(values)]):
        step = values[i : i + c + 1] if k < len(cuts) else values[i:]
        if k % 2:
            times.extend(np.asarray(step, dtype=np.int64))
        else:
            for v in step:
                times.append(v)
        i += len(step)
    assert len(times) == len(values)
    assert times.array().tolist() == values
    arr = np.asarray(values, dtype=np.int64)
    assert _repeats(arr) == arr.size - np.unique(arr).size
    assert _repeats(np.sort(arr)) == arr.size - np.unique(arr).size
