"""Ingest throughput and peak memory, against each format's reference reader in the same run.

Run: ``python benchmarks/bench_ingest.py [LOG ...]`` (default: every log in
../shared/real_logs). For each file it prints MB/s and peak traced memory of
``rotequil_logs.open_log`` and of a bare full read with the format's own
library (pyulog, pymavlink, mcap, rosbags), and the time ratio ours/reference.
Without its inputs (a named log missing, or no logs in the default folder) it
says which and exits with code 2 instead of printing an empty table.

``python benchmarks/bench_ingest.py --stages LOG [--repeat N]`` instead breaks
one log's ``ingest`` into its stages, in this process after imports and in the
order :func:`rotequil_logs.pipeline.process_flight` runs them (reading,
calibration, kinematics, segmentation, windows, summary, then the store into a
temporary directory): wall and CPU seconds, MB of fresh memory faulted in
(minor page faults, which cost time on a VM that returns freed memory to its
host) and the peak RSS so far; wall and CPU are the best of ``--repeat`` runs,
faults and RSS the first run's. Between the summary and the store,
``process_flight`` builds the stored result again (untimed; its peak shows in
the store's RSS). Not a test: nothing here asserts on time.
"""

from __future__ import annotations

import contextlib
import io
import itertools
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


def stages(path: Path, repeat: int = 1) -> None:
    """Print the per-stage breakdown of one log's ``ingest`` (module docstring)."""
    import resource
    import tempfile

    from rotequil_logs import flight as flight_mod
    from rotequil_logs.calibration import apply_to_log, identity_calibration
    from rotequil_logs.ingest import open_log
    from rotequil_logs.kinematics import formation_kinematics
    from rotequil_logs.model.params import SystemParams
    from rotequil_logs.pipeline import ProcessOptions, process_flight, store_flight
    from rotequil_logs.segment import segment
    from rotequil_logs.store import Store
    from rotequil_logs.windows import compute_windows

    def usage() -> tuple[float, float, int, float]:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return time.perf_counter(), r.ru_utime + r.ru_stime, r.ru_minflt, r.ru_maxrss / 1024

    opts, system = ProcessOptions(), SystemParams()
    best: dict[str, tuple[float, float, float, float]] = {}
    order: list[str] = []
    for _ in range(repeat):
        laps: list[tuple[str, tuple[float, float, int, float]]] = [("", usage())]
        lap = laps.append
        log = open_log(path)
        lap(("read (open_log)", usage()))
        cal = identity_calibration("vehicle")
        calibrated = apply_to_log(log, cal)
        lap(("calibrate", usage()))
        kin = formation_kinematics(
            calibrated, vehicle="vehicle", params=system, smooth_s=opts.segmentation.smooth_s
        )
        lap((f"kinematics ({kin.beta_source})", usage()))
        phases = segment(calibrated, kinematics=kin, options=opts.segmentation)
        lap((f"segment ({len(phases)} phases)", usage()))
        windows = compute_windows(
            calibrated,
            phases,
            kinematics=kin.stream,
            options=opts.window,
            params=system,
            beta_ref_deg=None,
            beta_source=kin.beta_source,
        )
        lap((f"windows ({len(windows)})", usage()))
        flight_mod.flight_summary(calibrated, vehicle="vehicle", calibration=cal, warnings=[])
        lap(("summary", usage()))
        del calibrated, kin, phases, windows  # process_flight builds them again, for the store
        result = process_flight([log], options=opts)  # what ingest stores (not a stage: not shown)
        laps.append(("", usage()))
        with tempfile.TemporaryDirectory() as tmp:
            store_flight(Store(Path(tmp) / "store"), result)
            lap(("store (Parquet + catalog)", usage()))
        for (_, (w0, c0, f0, _)), (name, (w1, c1, f1, rss)) in itertools.pairwise(laps):
            if not name:
                continue
            faulted = (f1 - f0) * resource.getpagesize() / 2**20
            if name not in best:  # fresh memory and peak RSS: the first run's
                order.append(name)
                best[name] = (w1 - w0, c1 - c0, faulted, rss)
            w, c, f, r = best[name]
            best[name] = (min(w, w1 - w0), min(c, c1 - c0), f, r)
        del log, result
    print(
        f"{path.name}: {size_mb(path):.1f} MB; wall and cpu best of {repeat}, faults and RSS of the first run"
    )
    print(f"{'stage':32} {'wall s':>8} {'cpu s':>8} {'faulted MB':>11} {'peak RSS so far MB':>19}")
    for name in order:
        w, c, f, rss = best[name]
        print(f"{name:32} {w:8.3f} {c:8.3f} {f:11.1f} {rss:19.0f}")


DEFAULT_ROOT = REPO.parent / "shared" / "real_logs"


def default_logs(root: Path = DEFAULT_ROOT) -> list[Path]:
    logs = [
        p for p in sorted(root.glob("*/*")) if p.suffix.lower() in {".ulg", ".bin", ".tlog", ".mcap", ".bag"}
    ]
    return logs + sorted(p for p in (root / "ros2").glob("*") if p.is_dir())


if __name__ == "__main__":
    if sys.argv[1:2] == ["--stages"]:
        args = sys.argv[2:]
        n = 1
        if "--repeat" in args:
            i = args.index("--repeat")
            n = int(args[i + 1])
            del args[i : i + 2]
        logs = [Path(a) for a in args]
        problem = missing_inputs(logs, default_root=None) if logs else "bench_ingest: --stages needs a LOG."
        if problem:
            print(problem, file=sys.stderr)
            sys.exit(EXIT_MISSING_INPUT)
        for log_path in logs:
            stages(log_path, n)
        sys.exit(0)
    named = [Path(a) for a in sys.argv[1:]]
    chosen = named or default_logs()
    problem = missing_inputs(chosen, default_root=None if named else DEFAULT_ROOT)
    if problem:
        print(problem, file=sys.stderr)
        sys.exit(EXIT_MISSING_INPUT)
    main(chosen)
