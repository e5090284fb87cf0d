"""Ingest throughput and peak memory, against each format's reference reader in the same run.

Run: ``python benchmarks/bench_ingest.py [LOG ...]`` (default: every log in
../shared/real_logs). For each file it prints MB/s and peak traced memory of
``rotequil_logs.open_log`` and of a bare full read with the format's own
library (pyulog, pymavlink, mcap, rosbags), and the time ratio ours/reference.
Without its inputs (a named log missing, or no logs in the default folder) it
says which and exits with code 2 instead of printing an empty table.
Not a test: nothing here asserts on time.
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
    """Best wall time (s) over ``repeat`` runs, and peak traced memory (MiB) of one more run."""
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


def reference_reader(fmt: str, path: Path) -> Callable[[], Any]:
    """A full read of ``path`` with the format's own library, decoding every message."""
    if fmt == "ulog":
        from pyulog import ULog

        def ulog() -> None:
            with contextlib.redirect_stdout(io.StringIO()):
                ULog(str(path))

        return ulog
    if fmt in ("dataflash", "tlog"):
        from pymavlink import mavutil

        def mav() -> None:
            with contextlib.redirect_stdout(io.StringIO()):
                conn = mavutil.mavlink_connection(str(path))
                while conn.recv_match() is not None:
                    pass

        return mav
    if fmt == "mcap":
        from mcap.reader import make_reader
        from mcap_ros1.decoder import DecoderFactory as Ros1
        from mcap_ros2.decoder import DecoderFactory as Ros2

        def mcap() -> None:
            with path.open("rb") as fh:
                for _ in make_reader(fh, decoder_factories=[Ros2(), Ros1()]).iter_decoded_messages():
                    pass

        return mcap
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    def bag() -> None:
        with AnyReader([path], default_typestore=get_typestore(Stores.LATEST)) as reader:
            for conn, _, raw in reader.messages():
                reader.deserialize(raw, conn.msgtype)

    return bag


def size_mb(path: Path) -> float:
    files = [p for p in path.rglob("*") if p.is_file()] if path.is_dir() else [path]
    return sum(f.stat().st_size for f in files) / 1e6


EXIT_MISSING_INPUT = 2


def missing_inputs(paths: list[Path], *, default_root: Path | None) -> str | None:
    """One sentence saying which inputs are missing, or None when there is something to measure."""
    if default_root is not None and not paths:
        where = (
            "does not exist"
            if not default_root.exists()
            else "holds no .ulg, .bin, .tlog, .mcap, .bag or ROS 2 bag"
        )
        return (
            f"bench_ingest: no logs to measure: {default_root} {where} (the real third-party logs beside the "
            "checkout); put them there or name logs: python benchmarks/bench_ingest.py LOG [LOG ...]."
        )
    absent = [str(p) for p in paths if not p.exists()]
    if absent:
        return (
            f"bench_ingest: no such log: {', '.join(absent)}; name existing files or ROS 2 bag directories."
        )
    return None


def main(paths: list[Path]) -> None:
    from rotequil_logs.ingest import guess_format, open_log

    print(
        f"{'file':34} {'format':9} {'MB':>6} {'ours MB/s':>10} {'ref MB/s':>9} {'ratio':>6} "
        f"{'ours MiB':>9} {'ref MiB':>8}"
    )
    for p in paths:
        fmt = guess_format(p)
        mb = size_mb(p)
        ours_s, ours_mem = measure(lambda p=p: open_log(p))
        ref_s, ref_mem = measure(reference_reader(fmt, p))
        print(
            f"{p.name:34} {fmt:9} {mb:6.2f} {mb / ours_s:10.1f} {mb / ref_s:9.1f} {ours_s / ref_s:6.2f} "
            f"{ours_mem:9.1f} {ref_mem:8.1f}"
        )


DEFAULT_ROOT = REPO.parent / "shared" / "real_logs"


def default_logs(root: Path = DEFAULT_ROOT) -> list[Path]:
    logs = [
        p for p in sorted(root.glob("*/*")) if p.suffix.lower() in {".ulg", ".bin", ".tlog", ".mcap", ".bag"}
    ]
    return logs + sorted(p for p in (root / "ros2").glob("*") if p.is_dir())


if __name__ == "__main__":
    named = [Path(a) for a in sys.argv[1:]]
    chosen = named or default_logs()
    problem = missing_inputs(chosen, default_root=None if named else DEFAULT_ROOT)
    if problem:
        print(problem, file=sys.stderr)
        sys.exit(EXIT_MISSING_INPUT)
    main(chosen)
