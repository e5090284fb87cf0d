"""The benchmark's real-mix ULog (a real PX4 log tiled at byte level) is a valid log K times as long.

``benchmarks/bench_formats.py --ulog-kind real`` times the readers on it, so
it must be what it claims: pyulog parses it without corruption, every topic
has K times the messages of the real log, and ``open_log`` gives K times the
samples of every canonical stream, identically with both engines.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from pyulog import ULog

from rotequil_logs.ingest import open_log

from .differential import assert_engines_agree

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_formats.py"
COPIES = 3


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_formats", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def tiled(bench: ModuleType, real_logs: Path, tmp_path: Path) -> tuple[Path, Path]:
    src = real_logs / "ulog" / "sample_px4_events.ulg"
    out: Path = bench.tile_ulog(src, tmp_path / "tiled.ulg", COPIES)
    return src, out


def test_pyulog_reads_k_times_the_messages(tiled: tuple[Path, Path]) -> None:
    src, out = tiled
    one, many = ULog(str(src)), ULog(str(out))
    assert not many.file_corruption
    counts = {(d.name, d.multi_id): len(d.data["timestamp"]) for d in one.data_list}
    assert {(d.name, d.multi_id): len(d.data["timestamp"]) for d in many.data_list} == {
        k: COPIES * n for k, n in counts.items()
    }
    assert len(many.logged_messages) == COPIES * len(one.logged_messages)
    # times keep increasing across copies: each copy starts after the previous one ends
    for d in many.data_list:
        ts = d.data["timestamp"].astype(np.int64)
        live = ts[ts != 0]
        per = live.size // COPIES
        if per:
            assert live[per:].min() > live[:per].max(), d.name


def test_open_log_gives_k_times_the_samples(tiled: tuple[Path, Path]) -> None:
    src, out = tiled
    one = open_log(src)
    many = assert_engines_agree(out)
    assert many is not None
    assert list(many.streams) == list(one.streams)
    for name, s in one.streams.items():
        assert len(many.streams[name].t_s) == COPIES * len(s.t_s), name
    assert {t.name: t.count for t in many.topics} == {t.name: COPIES * t.count for t in one.topics}
    assert many.duration_s > COPIES * one.duration_s * 0.99
