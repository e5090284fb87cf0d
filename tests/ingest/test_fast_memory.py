"""Bounded memory and light start-up: checked in fresh subprocesses."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from rotequil_logs.sim.ulog_writer import write_ulog
from tests.fresh_process import run_python

_BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_formats.py"

# VmHWM: this process's peak RSS (ru_maxrss would carry the parent's peak across exec)
_PEAK = """
import json, sys
def hwm():
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmHWM:"))
import pyulog, rotequil_logs.ingest.ulog, rotequil_logs.ingest.fast.ulog
from rotequil_logs.ingest import open_log
base = hwm()
log = open_log(sys.argv[1], engine=sys.argv[2])
peak = hwm()
print(json.dumps({"base_kb": base, "peak_kb": peak, "streams": sorted(log.streams)}))
"""


def _big_ulog(path: Path, n: int) -> Path:
    """A ULog of about ``n`` * 190 bytes: battery and attitude wanted, a wide IMU topic not."""
    rng = np.random.default_rng(5)
    ts = np.arange(n, dtype=np.uint64) * 1000 + 1_000_000
    topics: dict[str, dict[str, Any]] = {
        "battery_status": {
            "timestamp": ts[::10],
            "voltage_v": np.full(ts[::10].size, 16.0, dtype=np.float32),
            "current_a": rng.normal(10.0, 1.0, ts[::10].size).astype(np.float32),
        },
        "vehicle_attitude": {
            "timestamp": ts[::2] + 1,
            **{f"q[{i}]": rng.normal(size=ts[::2].size).astype(np.float32) for i in range(4)},
        },
        "sensor_accel": {
            "timestamp": ts + 2,
            **{f"x{i}": rng.normal(size=n).astype(np.float32) for i in range(40)},
        },
    }
    return write_ulog(path, topics, start_timestamp_us=1_000_000)


def _peak(path: Path, engine: str) -> dict[str, Any]:
    out = run_python(_PEAK, path, engine)
    assert out.returncode == 0, out.stderr
    result: dict[str, Any] = json.loads(out.stdout)
    return result


def test_reading_a_50_mb_ulog_adds_under_the_file_size_to_peak_rss(tmp_path: Path) -> None:
    path = _big_ulog(tmp_path / "big.ulg", 280_000)
    size_kb = path.stat().st_size / 1024
    assert size_kb > 45_000
    fast = _peak(path, "fast")
    assert fast["streams"] == ["attitude", "battery[0]"]
    # the file is mapped and released chunk by chunk, the unmapped topic kept as timestamps only:
    # reading adds the extracted streams, not the file (about 0.6 times the file here; reading the
    # whole file into memory first added 1.45 times, pyulog's own reader about 3.3 times)
    assert fast["peak_kb"] - fast["base_kb"] < size_kb, (fast, size_kb)


def test_reading_a_real_mix_ulog_adds_under_the_file_size_to_peak_rss(
    real_logs: Path, tmp_path: Path
) -> None:
    # a real PX4 log's content repeated (benchmarks/bench_formats.py --ulog-kind real): 69 topics of
    # small messages, the mapped ones (battery, ESC, attitude, position, status) about a quarter
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_formats", _BENCH)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    path = bench.tile_ulog(real_logs / "ulog" / "sample_px4_events.ulg", tmp_path / "mix.ulg", 40)
    size_kb = path.stat().st_size / 1024
    assert size_kb > 50_000
    fast = _peak(path, "fast")
    assert "battery[0]" in fast["streams"] and "esc[3]" in fast["streams"]
    # about 0.6 times the file here; 2.0 times when the whole file was read into memory first
    assert fast["peak_kb"] - fast["base_kb"] < size_kb, (fast, size_kb)


def test_help_and_info_import_no_heavy_library() -> None:
    probe = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from rotequil_logs.cli import app\n"
        "r = CliRunner().invoke(app, ['--help'])\n"
        "assert r.exit_code == 0, r.output\n"
        "heavy = [m for m in ('numpy', 'pandas', 'pyulog', 'pymavlink', 'mcap', 'rosbags') if m in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    out = run_python(probe)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
