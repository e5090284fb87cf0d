"""Store.put and the readers, against the store of an earlier revision in the same run.

Run: ``python benchmarks/bench_store.py [--baseline REV] [--repeat N] [LOG]``
(default: the sample campaign's ``rot_b45_quad1.ulg``, baseline ``6d0bd31``,
the last revision of the version-1 store). The baseline's ``store.py`` is
loaded from git beside the current package, so both write the same flight
into fresh stores, interleaved to share the machine's noise. New puts carry
five phases and three windows; the baseline has no such tables.
Not a test: nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from rotequil_logs.flight import flight_summary  # noqa: E402
from rotequil_logs.ingest import open_log  # noqa: E402
from rotequil_logs.results import Phase, Window  # noqa: E402
from rotequil_logs.store import Store  # noqa: E402


def baseline_module(rev: str, folder: Path) -> ModuleType:
    """``rotequil_logs/store.py`` of ``rev``, imported as ``rotequil_logs._store_baseline``."""
    text = subprocess.run(
        ["git", "-C", str(REPO), "show", f"{rev}:rotequil_logs/store.py"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    path = folder / "_store_baseline.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("rotequil_logs._store_baseline", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def timings(fn: Callable[[], Any], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("log", nargs="?", default=REPO / "sample_data/campaign/logs/rot_b45/rot_b45_quad1.ulg")
    ap.add_argument("--baseline", default="6d0bd31")
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()

    log = open_log(Path(args.log))
    summary = flight_summary(log, vehicle="quad1")
    phases = [Phase("ground", 0, 2), Phase("takeoff", 2, 5), Phase("hover", 5, 45), Phase("landing", 45, 50)]
    phases.append(Phase("ground", 50, log.duration_s))
    win = Window(
        "hover", 25, 45, "electrical", 150, 3, 140, 160, (149, 151), 12, "student-t", 156, 15.9, 9.8, 3000,
        20, 2.9, 60, "reference", 1.0, 110, 1.36,
    )  # fmt: skip
    tmp = Path(tempfile.mkdtemp())
    old = baseline_module(args.baseline, tmp)
    new_store = Store(tmp / "new")
    old_store = old.Store(tmp / "old")
    new_put = lambda: new_store.put(log, vehicle="quad1", summary=summary, phases=phases, windows=[win] * 3)  # noqa: E731
    old_put = lambda: old_store.put(log, vehicle="quad1", summary=summary)  # noqa: E731
    new_put(), old_put()  # warm up (imports, first catalog)
    t_new: list[float] = []
    t_old: list[float] = []
    for _ in range(args.repeat):
        t_new += timings(new_put, 1)
        t_old += timings(old_put, 1)
    n = sum(len(s) for s in log.streams.values())
    print(f"{Path(args.log).name}: {len(log.streams)} streams, {n} samples")
    for name, ts in (("put (this revision)", t_new), (f"put ({args.baseline})", t_old)):
        print(f"  {name:22s} best {min(ts) * 1e3:7.1f} ms   median {statistics.median(ts) * 1e3:7.1f} ms")
    fid = new_store.flights()[0]["flight_id"]

    def report_like(store: Store) -> None:
        for row in store.flights():
            f = row["flight_id"]
            store.calibrations(f), store.phases(f), store.windows(f), store.sources(f)
            for name in store.stream_names(f)[:3]:
                store.load_stream(f, name)

    def in_block() -> None:
        with Store(tmp / "new").reading() as store:
            report_like(store)

    for name, fn in (
        ("flights()", new_store.flights),
        ("windows(fid)", lambda: new_store.windows(fid)),
        ("load_stream(battery)", lambda: new_store.load_stream(fid, "battery[0]")),
        ("report-like, per call", lambda: report_like(Store(tmp / "new"))),
        ("report-like, reading()", in_block),
    ):
        ts = timings(fn, args.repeat)
        print(f"  {name:22s} best {min(ts) * 1e3:7.1f} ms   median {statistics.median(ts) * 1e3:7.1f} ms")


if __name__ == "__main__":
    main()
