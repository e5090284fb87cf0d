"""Bounded memory and light start-up: checked in fresh subprocesses."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from rotequil_logs.sim.ulog_writer import write_ulog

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
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run(
        [sys.executable, "-c", _PEAK, str(path), engine], check=True, capture_output=True, text=True, env=env
    )
    result: dict[str, Any] = json.loads(out.stdout)
    return result


def test_reading_a_50_mb_ulog_adds_under_twice_the_file_to_peak_rss(tmp_path: Path) -> None:
    path = _big_ulog(tmp_path / "big.ulg", 280_000)
    size_kb = path.stat().st_size / 1024
    assert size_kb > 45_000
    fast = _peak(path, "fast")
    assert fast["streams"] == ["attitude", "battery[0]"]
    # reading adds the file once plus the extracted streams, not a multiple of the file
    # (pyulog's own reader adds about 3.3 times the file here: benchmarks/RESULTS.md)
    assert fast["peak_kb"] - fast["base_kb"] < 2 * size_kb, (fast, size_kb)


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
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, text=True, env=env)
    assert out.stdout.strip() == ""
