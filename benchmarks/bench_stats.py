"""Window statistics: vectorised ``window_stats`` against the old per-sample loop and ``np.trapezoid``.

Run: ``python benchmarks/bench_stats.py [N_SAMPLES] [N_WINDOWS]`` (default 10^6 samples at
~100 Hz with dropouts and NaNs, 100 windows of 20 s). Prints one table row per method: best
wall time over a few runs, and the largest difference of the window means from the vectorised
result. The old loop (the implementation before issue 9, kept here verbatim in spirit: a Python
``while`` over samples to find runs, redone for every window) is timed on a few windows and
scaled to all of them, since at 10^6 samples it takes seconds per window. ``np.trapezoid`` on
each window's slice is the no-gap baseline: fast, but it bridges every dropout.
Not a test: nothing here asserts on time.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rotequil_logs.stats import gap_threshold_s, mean_ci, window_stats

Arr = npt.NDArray[np.float64]


def best_time(fn: Callable[[], Any], repeat: int = 3) -> float:
    """Best wall time (s) over ``repeat`` runs."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def old_runs(t: Arr, v: Arr, gap_s: float) -> list[slice]:
    """The pre-issue-9 run finder: a Python loop over samples."""
    ok = np.isfinite(v) & np.isfinite(t)
    out: list[slice] = []
    n = t.size
    i = 0
    while i < n:
        if not ok[i]:
            i += 1
            continue
        j = i + 1
        while j < n and ok[j] and (t[j] - t[j - 1]) <= gap_s:
            j += 1
        out.append(slice(i, j))
        i = j
    return out


def old_mean(t: Arr, v: Arr, lo: float, hi: float, gap_s: float) -> float:
    """The pre-issue-9 time-weighted mean of one window (runs found again for every call)."""
    total = 0.0
    span = 0.0
    for r in old_runs(t, v, gap_s):
        tt, vv = t[r], v[r]
        if tt.size < 2 or tt[-1] <= lo or tt[0] >= hi:
            continue
        a, b = max(tt[0], lo), min(tt[-1], hi)
        if b <= a:
            continue
        inner = (tt > a) & (tt < b)
        ts = np.concatenate(([a], tt[inner], [b]))
        vs = np.concatenate(([np.interp(a, tt, vv)], vv[inner], [np.interp(b, tt, vv)]))
        total += float(np.sum(0.5 * (vs[1:] + vs[:-1]) * np.diff(ts)))
        span += float(b - a)
    return total / span if span > 0 else float("nan")


def signal(n: int, seed: int = 0) -> tuple[Arr, Arr]:
    """~100 Hz jittered samples of an 80 W power with noise, a few dropouts and NaNs."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.005, 0.015, n))
    y = 80.0 + 2.0 * np.sin(t) + rng.normal(0.0, 1.0, n)
    y[rng.integers(0, n, n // 1000)] = np.nan
    for start in rng.uniform(0.0, float(t[-1]), 20):
        y[(t > start) & (t < start + 2.0)] = np.nan
    return t, y


def main(argv: list[str]) -> None:
    n = int(argv[0]) if argv else 1_000_000
    n_win = int(argv[1]) if len(argv) > 1 else 100
    t, y = signal(n)
    gap = gap_threshold_s(t)
    starts = np.linspace(float(t[0]), float(t[-1]) - 20.0, n_win)
    edges = np.column_stack([starts, starts + 20.0])

    new = window_stats(t, y, edges, gap_s=gap)
    t_new = best_time(lambda: window_stats(t, y, edges, gap_s=gap))

    lo_i = np.searchsorted(t, edges[:, 0])
    hi_i = np.searchsorted(t, edges[:, 1])

    def trapz_means() -> Arr:
        out = np.empty(n_win)
        for i in range(n_win):
            tt, yy = t[lo_i[i] : hi_i[i]], y[lo_i[i] : hi_i[i]]
            fin = np.isfinite(yy)
            out[i] = np.trapezoid(yy[fin], tt[fin]) / (tt[fin][-1] - tt[fin][0])
        return out

    trap = trapz_means()
    t_trap = best_time(trapz_means)

    sample = min(n_win, 5)
    t0 = time.perf_counter()
    old = np.array([old_mean(t, y, a, b, gap) for a, b in edges[:sample]])
    t_old = (time.perf_counter() - t0) * n_win / sample

    t_ci = best_time(lambda: [mean_ci(t, y, a, b, gap_s=gap) for a, b in edges], repeat=1)

    rows = [
        ("window_stats (vectorised, all statistics)", t_new, 0.0),
        ("old per-sample loop (mean only)", t_old, float(np.max(np.abs(old - new.mean[:sample])))),
        ("np.trapezoid per window (bridges gaps)", t_trap, float(np.nanmax(np.abs(trap - new.mean)))),
        ("mean_ci n_eff, loop over windows", t_ci, 0.0),
    ]
    print(f"{n:,} samples, {n_win} windows of 20 s, gap threshold {gap:.3f} s")
    print(f"{'method':<46} {'time (s)':>10} {'× new':>8} {'max |Δ mean| (W)':>18}")
    for name, sec, diff in rows:
        note = " *" if name.startswith("old") else ""
        print(f"{name:<46} {sec:>10.4f} {sec / t_new:>8.1f} {diff:>18.3g}{note}")
    print(f"* timed on {sample} windows and scaled to {n_win}")


if __name__ == "__main__":
    main(sys.argv[1:])
