"""ULog fast path in small chunks: the data section decoded chunk by chunk gives the library's logs.

The fast path walks and decodes the data section in chunks (4 MiB in use,
so that a mapped file never has to be resident at once); the real logs are
smaller than one chunk, so here the chunks are made as small as they can be
(one longest message, 64 KiB) to put many chunk boundaries, and damage found
in a later chunk, inside every file.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import rotequil_logs.ingest.fast.ulog as fast_ulog
from rotequil_logs.ingest.fast.ulog import FastULog, wanted_topics
from rotequil_logs.ingest.mapping import load_mapping
from tests.ingest.differential import assert_engines_agree, damaged_copies

from .test_fast_ulog import REAL, _data_start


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
    assert ulog.timestamp_only  # topics no mapping wants were decoded as timestamps only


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
