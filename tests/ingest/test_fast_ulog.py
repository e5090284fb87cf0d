"""ULog: the numpy fast path gives the same logs as pyulog's reader (the reference)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotequil_logs.errors import ConfigError
from rotequil_logs.ingest import open_log
from rotequil_logs.ingest.engine import resolve_engine
from rotequil_logs.sim.ulog_writer import write_ulog
from tests.ingest.differential import assert_engines_agree, damaged_copies

# every test here runs with the compiled inner loops and again with their numpy versions
pytestmark = pytest.mark.usefixtures("kernel")

REPO = Path(__file__).resolve().parents[2]
REAL = sorted(
    [
        "ulog/sample.ulg",
        "ulog/sample_appended_multiple.ulg",
        "ulog/sample_log_small.ulg",
        "ulog/sample_px4_events.ulg",
        "ulog/test_ulog.ulg",
    ]
)
SAMPLES = sorted(p.relative_to(REPO).as_posix() for p in (REPO / "sample_data").rglob("*.ulg"))


def _data_start(data: bytes) -> int:
    """Offset of the first subscription (A) message: where the data section begins (spec walk)."""
    pos = 16
    while pos + 3 <= len(data):
        size = int.from_bytes(data[pos : pos + 2], "little")
        if data[pos + 2] in b"ALC":
            return pos
        pos += 3 + size
    return pos


@pytest.mark.real_logs
@pytest.mark.parametrize("rel", REAL)
def test_real_logs_identical(rel: str, real_logs: Path) -> None:
    log = assert_engines_agree(real_logs / rel)
    assert log is not None and log.streams


@pytest.mark.parametrize("rel", SAMPLES)
def test_sample_logs_identical(rel: str) -> None:
    log = assert_engines_agree(REPO / rel)
    assert log is not None and "battery[0]" in log.streams


@pytest.mark.real_logs
@pytest.mark.parametrize(
    "rel", ["ulog/sample.ulg", "ulog/sample_appended_multiple.ulg", "ulog/test_ulog.ulg"]
)
def test_damaged_real_logs_identical(rel: str, real_logs: Path, tmp_path: Path) -> None:
    src = real_logs / rel
    for p in damaged_copies(src, tmp_path, data_start=_data_start(src.read_bytes())):
        assert_engines_agree(p)


def _simulated(tmp_path: Path) -> Path:
    """A ULog written here: two battery instances, a nested array topic, text, params, a dropout."""
    t = np.arange(0, 3_000_000, 10_000, dtype=np.uint64) + 1_000_000
    rng = np.random.default_rng(7)
    topics: dict[str, dict[str, Any]] = {
        "battery_status[0]": {
            "timestamp": t,
            "voltage_v": (16.0 - np.arange(t.size) * 1e-3).astype(np.float32),
            "current_a": rng.normal(10.0, 1.0, t.size).astype(np.float32),
        },
        "battery_status[1]": {
            "timestamp": t[::2] + 3,
            "voltage_v": np.full(t[::2].size, np.nan, dtype=np.float32),
            "current_a": rng.normal(5.0, 1.0, t[::2].size).astype(np.float32),
        },
        "vehicle_attitude": {
            "timestamp": t[::3] + 1,
            "q[0]": np.ones(t[::3].size, dtype=np.float32),
            "q[1]": np.zeros(t[::3].size, dtype=np.float32),
            "q[2]": np.zeros(t[::3].size, dtype=np.float32),
            "q[3]": np.zeros(t[::3].size, dtype=np.float32),
        },
        "some_other_topic": {"timestamp": t[::5] + 2, "x": rng.integers(0, 9, t[::5].size).astype(np.int16)},
    }
    return write_ulog(
        tmp_path / "sim.ulg",
        topics,
        start_timestamp_us=1_000_000,
        parameters={"BAT_N_CELLS": 4, "MPC_XY_P": 0.95},
        parameter_changes=[(2_000_000, "MPC_XY_P", 1.1)],
        dropouts=[(1_500_000, 20)],
    )


def test_simulated_log_and_its_damaged_copies_identical(tmp_path: Path) -> None:
    src = _simulated(tmp_path)
    log = assert_engines_agree(src)
    assert log is not None
    assert log.parameter_changes and log.parameter_changes[0][1] == "MPC_XY_P"
    out = tmp_path / "damaged"
    out.mkdir()
    for p in damaged_copies(src, out, data_start=_data_start(src.read_bytes())):
        assert_engines_agree(p)


def test_fast_engine_falls_back_on_damage_and_says_so(
    real_logs: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    data = bytearray((real_logs / "ulog/sample.ulg").read_bytes())
    start = _data_start(bytes(data))
    at = (start + len(data)) // 2
    # find a message header near the middle and give it an unknown type
    pos = start
    while pos < at:
        pos += 3 + int.from_bytes(data[pos : pos + 2], "little")
    data[pos + 2] = ord("Z")
    p = tmp_path / "bad_type.ulg"
    p.write_bytes(bytes(data))
    with caplog.at_level("DEBUG", logger="rotequil_logs.ingest.fast.ulog"):
        assert_engines_agree(p)
    assert any(f"from byte {pos}" in r.getMessage() for r in caplog.records)


def test_engine_names(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("ROTEQUIL_ENGINE", raising=False)
    assert resolve_engine() == "fast"
    monkeypatch.setenv("ROTEQUIL_ENGINE", "library")
    assert resolve_engine() == "library"
    assert resolve_engine("fast") == "fast"
    with pytest.raises(ConfigError, match=r"unknown decoding engine 'numba'; use one of library, fast"):
        open_log(_simulated(tmp_path), engine="numba")  # type: ignore[arg-type]


def test_the_budgeted_view_reads_and_seeks_as_bytesio() -> None:
    # pyulog reads every ULog through _BudgetedView (bytes or a map): it must see what BytesIO shows
    import io
    import random

    from rotequil_logs.ingest.ulog import _BudgetedView

    rnd = random.Random(3)
    data = bytes(range(256)) * 4
    for _ in range(200):
        ref, view = io.BytesIO(data), _BudgetedView(data, 1 << 40, 1 << 40)
        for _ in range(20):
            if rnd.random() < 0.5:
                size = rnd.choice([-1, None, 0, 1, 7, 100, 5000])
                assert view.read(size) == ref.read(size)
            else:
                offset, whence = rnd.randint(-2000, 2000), rnd.randint(0, 2)
                if whence == 0 and offset < 0:
                    with pytest.raises(ValueError):
                        ref.seek(offset, whence)
                    with pytest.raises(ValueError):
                        view.seek(offset, whence)
                else:
                    assert view.seek(offset, whence) == ref.seek(offset, whence)
            assert view.tell() == ref.tell()
