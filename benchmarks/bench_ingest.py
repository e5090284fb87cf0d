"""Ingest throughput and peak memory, against the reference reader in the same run.

Run: ``python benchmarks/bench_ingest.py [LOG ...]`` (default: the real ULogs in
../shared/real_logs/ulog). Prints MB/s and peak traced memory for
``rotequil_logs.open_log`` and for a bare ``pyulog.ULog`` parse of the same file,
and their ratio. Not a test: nothing here asserts on time.
"""

from __future__ import annotations

import contextlib
import io
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def measure(fn: Callable[[], Any], repeat: int = 3) -> tuple[float, float]:
    """Best wall time (s) over ``repeat`` runs, and peak traced memory (MiB) of one run."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return best, peak / 2**20


def main(paths: list[Path]) -> None:
    from pyulog import ULog

    from rotequil_logs.ingest import open_log

    print(
        f"{'file':34} {'MB':>6} {'ours MB/s':>10} {'pyulog MB/s':>12} {'ratio':>6} {'ours MiB':>9} {'pyulog MiB':>11}"
    )
    for p in paths:
        mb = p.stat().st_size / 1e6

        def ref(p: Path = p) -> None:
            with contextlib.redirect_stdout(io.StringIO()):
                ULog(str(p))

        ours_s, ours_mem = measure(lambda p=p: open_log(p))
        ref_s, ref_mem = measure(ref)
        print(
            f"{p.name:34} {mb:6.2f} {mb / ours_s:10.1f} {mb / ref_s:12.1f} {ours_s / ref_s:6.2f} "
            f"{ours_mem:9.1f} {ref_mem:11.1f}"
        )


if __name__ == "__main__":
    args = [Path(a) for a in sys.argv[1:]] or sorted((REPO.parent / "shared/real_logs/ulog").glob("*.ulg"))
    main(args)
