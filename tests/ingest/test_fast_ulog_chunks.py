"""ULog fast path in small chunks: the data section decoded chunk by chunk gives the library's logs.

The fast path walks and decodes the data section in chunks (4 MiB in use,
so that a mapped file never has to be resident at once); the real logs are
smaller than one chunk, so here the chunks are made as small as they can be
(one longest message, 64 KiB) to put many chunk boundaries, and damage found
in a later chunk, inside every file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

import rotequil_logs.ingest.fast.ulog as fast_ulog
from rotequil_logs.ingest.fast.ulog import FastULog, wanted_topics
from rotequil_logs.ingest.mapping import load_mapping
from tests.ingest.differential import assert_engines_agree, damaged_copies

from .test_fast_ulog import REAL, _data_start

# every test here runs with the compiled inner loops and again with their numpy versions
pytestmark = pytest.mark.usefixtures("kernel")


@pytest.fixture(autouse=True)
def small_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fast_ulog, "_SPAN", 1)  # each chunk then holds one longest message: 64 KiB


@pytest.mark.real_logs
@pytest.mark.parametrize("rel", REAL)
def test_real_logs_identical_in_small_chunks(rel: str, real_logs: Path) -> None:
    path = real_logs / rel
    log = assert_engines_agree(path)
    assert log is not None and log.streams


@pytest.mark.real_logs
def test_clean_log_stays_on_the_fast_path_across_chunks(real_logs: Path) -> None:
    path = real_logs / "ulog/sample.ulg"
    data = path.read_bytes()
    assert len(data) > 40 * (3 + 0xFFFF)  # dozens of chunks
    ulog = FastULog(data, wanted=wanted_topics(load_mapping("ulog")))
    assert ulog.fallbacks == []
    assert ulog.framing is not None and ulog.framing.bad_offset is None
    # topics no mapping wants are summarised: counts and sane time range as pyulog's own reader has them
    assert ulog.timestamp_summaries
    ref = {(d.name, d.multi_id): d.data["timestamp"] for d in ULog(str(path)).data_list}
    for sm in ulog.timestamp_summaries:
        ts = ref[(sm.name, sm.multi_id)]
        sane = ts[(ts != 0) & (ts <= 100 * 365 * 86_400 * 10**6)]
        assert sm.count == ts.size
        assert sm.n_sane == sane.size
        if sane.size:
            assert (sm.first, sm.last) == (int(sane.min()), int(sane.max()))
        assert sm.ordered == bool((np.diff(sane.astype(np.int64)) >= 0).all())
    assert {(d.name, d.multi_id) for d in ulog.data_list}.isdisjoint(
        (sm.name, sm.multi_id) for sm in ulog.timestamp_summaries
    )


@pytest.mark.real_logs
@pytest.mark.parametrize("rel", ["ulog/sample.ulg", "ulog/sample_px4_events.ulg"])
def test_damage_in_a_later_chunk_identical(rel: str, real_logs: Path, tmp_path: Path) -> None:
    # damage past the first chunks: the topics kept as timestamps are decoded again, whole, from the
    # chunks before it, and pyulog reads on from the damage
    src = real_logs / rel
    for p in damaged_copies(src, tmp_path, data_start=_data_start(src.read_bytes())):
        assert_engines_agree(p)


@pytest.mark.real_logs
@pytest.mark.parametrize("where", [0.3, 0.6, 0.95])
def test_unknown_message_type_in_a_later_chunk_identical(
    where: float, real_logs: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    data = bytearray((real_logs / "ulog/sample.ulg").read_bytes())
    start = _data_start(bytes(data))
    at = start + int(where * (len(data) - start))
    pos = start
    while pos < at:  # a message header at about ``where`` of the data section
        pos += 3 + int.from_bytes(data[pos : pos + 2], "little")
    data[pos + 2] = ord("Z")
    p = tmp_path / "bad_type.ulg"
    p.write_bytes(bytes(data))
    with caplog.at_level("DEBUG", logger="rotequil_logs.ingest.fast.ulog"):
        log = assert_engines_agree(p)
    assert log is not None and log.streams
    assert any(f"from byte {pos}" in r.getMessage() for r in caplog.records)


@pytest.mark.real_logs
def test_unmapped_topic_whose_time_goes_backwards_identical(real_logs: Path, tmp_path: Path) -> None:
    # one message of a topic no mapping reads gets an early timestamp, in a later chunk: its summary
    # says its times go backwards, so its timestamps are read again and dropped as the library drops them
    src = real_logs / "ulog/sample.ulg"
    data = bytearray(src.read_bytes())
    ref = ULog(str(src))
    wanted = wanted_topics(load_mapping("ulog"))
    name = next(d.name for d in ref.data_list if not wanted(d.name) and len(d.data["timestamp"]) > 100)
    ids: dict[int, int] = {}  # msg_id -> timestamp offset of ``name``'s subscriptions
    pos, hit = _data_start(bytes(data)), -1
    formats = ref.message_formats
    while pos + 3 <= len(data):
        size, kind = int.from_bytes(data[pos : pos + 2], "little"), data[pos + 2]
        body = bytes(data[pos + 3 : pos + 3 + size])
        if kind == ord("A") and body[3:].decode() == name:
            header = ULog._MessageHeader()
            header.initialize(bytes(data[pos : pos + 3]))
            ids[int.from_bytes(body[1:3], "little")] = ULog._MessageAddLogged(
                body, header, formats
            ).timestamp_offset
        elif kind == ord("D") and int.from_bytes(body[:2], "little") in ids and pos > len(data) * 0.6:
            hit = pos + 5 + ids[int.from_bytes(body[:2], "little")]
            break
        pos += 3 + size
    assert hit > 0
    data[hit : hit + 8] = (1_000).to_bytes(8, "little")
    p = tmp_path / "backwards.ulg"
    p.write_bytes(bytes(data))
    log = assert_engines_agree(p)
    assert log is not None and any("go backwards" in w for w in log.warnings)
    ulog = FastULog(bytes(data), wanted=wanted)
    assert any(n == name for n, _ in ulog.timestamp_only)


@pytest.mark.real_logs
@pytest.mark.parametrize("rel", REAL)
def test_rare_messages_are_pyulogs_across_chunks(rel: str, real_logs: Path) -> None:
    # the data section's rare messages (logging, tagged logging, parameter changes, dropouts, info,
    # sync counts) as pyulog's own reader keeps them, with chunk boundaries everywhere
    path = real_logs / rel
    fast = FastULog(path.read_bytes(), wanted=wanted_topics(load_mapping("ulog")))
    ref = ULog(str(path))

    def logged(u: ULog) -> list[tuple[int, int, str]]:
        return [(m.timestamp, m.log_level, m.message) for m in u.logged_messages]

    assert logged(fast) == logged(ref)
    assert {k: [(m.timestamp, m.message) for m in v] for k, v in fast.logged_messages_tagged.items()} == {
        k: [(m.timestamp, m.message) for m in v] for k, v in ref.logged_messages_tagged.items()
    }
    assert fast.changed_parameters == ref.changed_parameters
    assert [(d.timestamp, d.duration) for d in fast.dropouts] == [
        (d.timestamp, d.duration) for d in ref.dropouts
    ]
    assert fast.msg_info_dict == ref.msg_info_dict
    assert fast._sync_seq_cnt == ref._sync_seq_cnt
