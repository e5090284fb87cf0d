"""Campaign report: render time and file size against the number of flights and the trace length.

Run: ``python benchmarks/bench_report.py [N_PAIRS] [RATE_HZ] [DURATION_S]`` (default 5 tether
angles flown static and rotating = 10 flights of two vehicles, seven signals each, 250 Hz for
300 s = 75 000 samples per trace, the hand-built campaign of ``tests/report/synth.py``). Prints
one row per stage: best wall time over a few runs, and the report's size with plotly.js inlined
(the budget is 8 MB for a 10-flight campaign). Not a test: nothing here asserts on time.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rotequil_logs.report import render_report
from rotequil_logs.report.downsample import minmax_downsample
from tests.report.synth import report_data


def main(argv: list[str]) -> int:
    pairs = int(argv[1]) if len(argv) > 1 else 5
    rate = float(argv[2]) if len(argv) > 2 else 250.0
    duration = float(argv[3]) if len(argv) > 3 else 300.0
    data = report_data(n_pairs=pairs, rate_hz=rate, duration_s=duration)
    samples = sum(t.t_s.size for f in data.flights for v in f.vehicles for t in v.traces.values())
    trace = data.flights[0].vehicles[0].traces["power_w"]

    best_ds = min(
        _timed(lambda: minmax_downsample(trace.t_s, trace.values, data.max_points)) for _ in range(5)
    )
    times = []
    html = ""
    for _ in range(2):
        t0 = time.perf_counter()
        html = render_report(data)
        times.append(time.perf_counter() - t0)
    size = len(html.encode("utf-8"))
    print(f"{'stage':<34} {'best s':>9} {'size MB':>9}")
    print(
        f"{'downsample one trace':<34} {best_ds:>9.4f} {'':>9}  ({trace.t_s.size} -> {data.max_points} points)"
    )
    print(
        f"{'render report':<34} {min(times):>9.3f} {size / 1e6:>9.2f}  ({len(data.flights)} flights, {samples} samples)"
    )
    return 0


def _timed(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
