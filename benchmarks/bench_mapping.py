"""The mapping stage (``apply_mapping``): time and minor page faults, against a baseline checkout.

Run::

    git archive 832e061 | tar -x -C /tmp/base        # a baseline checkout (optional)
    python benchmarks/bench_mapping.py --generate /tmp/hm [--baseline /tmp/base] [--repeat 3]
    python benchmarks/bench_mapping.py LOG... [--baseline /tmp/base] [--repeat 3]

``--generate DIR`` writes (or reuses) ``bench_formats.py``'s simulated logs,
``DIR/ulog/big.ulg`` (100 MB, about 10 s) and ``DIR/dataflash/big.bin`` (30 MB,
about 30 s), and measures them. Any log ``open_log`` reads can be given
instead (an MCAP, a tlog...). Two measurements per log, nothing asserted:

* **in one process, alternating**: ``open_log`` runs once with every adapter's
  ``apply_mapping`` captured; then the captured tables go through the current
  ``apply_mapping`` and, with ``--baseline``, through the baseline checkout's
  ``ingest/mapping.py`` (loaded from its file as a module of this package),
  alternating, ``--repeat`` rounds; best time and the fewest minor faults of
  each are printed, and both engines' streams are checked bit for bit equal.
  Here freed memory is re-touched, which is cheap on this machine.
* **fresh processes, alternating**: a new interpreter per run (the
  ``--baseline`` checkout first, then this one, ``--repeat`` times), with
  ``PYTHONPATH`` set to the checkout; each prints ``open_log``'s whole time,
  its minor faults and peak RSS, and the time and minor faults of the
  ``apply_mapping`` call inside it. On this kind of VM fresh memory costs
  about 10 ms per MB in page faults, so these are the numbers users see.
  For a ULog the adapter's big steps (reading, pyulog + fast decoding,
  ``ordered_mask``) are timed too and shown for each tree's fastest run.

Times are ``time.perf_counter``; faults are ``resource.getrusage().ru_minflt``
(and ``ru_stime``, the system time they cost).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
_ADAPTERS = (
    "rotequil_logs.ingest.ulog",
    "rotequil_logs.ingest.dataflash",
    "rotequil_logs.ingest.tlog",
    "rotequil_logs.ingest.fast.tlog",
    "rotequil_logs.ingest.ros_common",
    "rotequil_logs.ingest.crazyflie",
)


def _usage() -> tuple[int, float]:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_minflt, r.ru_stime


def _hwm_mb() -> float:
    from bench_formats import _hwm_kb  # this directory is the script's: sys.path[0]

    return _hwm_kb() / 1024


def _instrument(calls: list[dict[str, Any]], keep_args: bool) -> None:
    """Wrap every adapter's ``apply_mapping`` to record time, faults (and the arguments)."""
    import importlib

    for name in _ADAPTERS:
        mod = importlib.import_module(name)
        inner = getattr(mod, "apply_mapping", None)
        if inner is None:
            continue

        def timed(*args: Any, _inner: Any = inner, **kwargs: Any) -> Any:
            f0, s0 = _usage()
            t0 = time.perf_counter()
            out = _inner(*args, **kwargs)
            f1, s1 = _usage()
            rec: dict[str, Any] = {"s": time.perf_counter() - t0, "minflt": f1 - f0, "sys_s": s1 - s0}
            if keep_args:
                rec["args"], rec["kwargs"] = args, kwargs
            calls.append(rec)
            return out

        mod.apply_mapping = timed  # type: ignore[attr-defined]


#: ULog adapter steps timed in a fresh process: (owner, attribute, label).
_ULOG_STEPS = (
    ("pathlib.Path", "read_bytes", "read the file"),
    ("rotequil_logs.ingest.ulog.ULogReader", "_parse", "pyulog definitions + fast decode"),
    ("rotequil_logs.ingest.ulog", "_monotonic", "ordered_mask (per topic)"),
)


def _instrument_steps(steps: dict[str, list[float]]) -> None:
    """Wrap the ULog adapter's big steps to record time and minor faults (absent ones are skipped)."""
    import importlib

    for owner, attr, label in _ULOG_STEPS:
        mod_name, _, cls = owner.rpartition(".")
        try:
            mod = importlib.import_module(owner)
            obj: Any = mod
        except ImportError:
            obj = getattr(importlib.import_module(mod_name), cls, None)
        inner = getattr(obj, attr, None)
        if inner is None:
            continue

        def timed(*args: Any, _inner: Any = inner, _label: str = label, **kwargs: Any) -> Any:
            f0, _ = _usage()
            t0 = time.perf_counter()
            out = _inner(*args, **kwargs)
            f1, _ = _usage()
            acc = steps.setdefault(_label, [0.0, 0.0])
            acc[0] += time.perf_counter() - t0
            acc[1] += f1 - f0
            return out

        setattr(obj, attr, timed)


def child(path: Path) -> dict[str, Any]:
    """One fresh-process run: ``open_log`` with its ``apply_mapping`` calls (and ULog steps) timed."""
    from rotequil_logs.ingest import open_log

    calls: list[dict[str, Any]] = []
    _instrument(calls, keep_args=False)
    steps: dict[str, list[float]] = {}
    if path.suffix.lower() == ".ulg":
        _instrument_steps(steps)
    f0, s0 = _usage()
    t0 = time.perf_counter()
    log = open_log(path)
    total = time.perf_counter() - t0
    f1, s1 = _usage()
    return {
        "open_log_s": total,
        "open_log_minflt": f1 - f0,
        "open_log_sys_s": s1 - s0,
        "peak_mb": _hwm_mb(),
        "mapping_s": sum(c["s"] for c in calls),
        "mapping_minflt": sum(c["minflt"] for c in calls),
        "mapping_sys_s": sum(c["sys_s"] for c in calls),
        "streams": len(log.streams),
        "steps": steps,
    }


def _load_baseline_mapping(checkout: Path) -> Any:
    """The baseline's ``ingest/mapping.py`` as a module of this package (its relative imports resolve here)."""
    spec = importlib.util.spec_from_file_location(
        "rotequil_logs.ingest._mapping_baseline", checkout / "rotequil_logs" / "ingest" / "mapping.py"
    )
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _same_streams(a: dict[str, Any], b: dict[str, Any]) -> bool:
    import numpy as np

    if a.keys() != b.keys():
        return False
    for k, s in a.items():
        o = b[k]
        if s.columns.keys() != o.columns.keys() or s.provenance != o.provenance:
            return False
        pairs = [(s.t_s, o.t_s), *((s.columns[c], o.columns[c]) for c in s.columns)]
        if not all(
            x.dtype == y.dtype and np.array_equal(x.view(np.uint8), y.view(np.uint8)) for x, y in pairs
        ):
            return False
    return True


def in_process(path: Path, baseline: Path | None, repeat: int) -> None:
    """Capture the tables of one ``open_log`` and map them again, current and baseline alternating."""
    import gc

    import rotequil_logs.ingest.mapping as current
    from rotequil_logs.ingest import open_log

    calls: list[dict[str, Any]] = []
    _instrument(calls, keep_args=True)
    log = open_log(path)
    del log
    gc.collect()
    engines: list[tuple[str, Any]] = [("current", current.apply_mapping)]
    if baseline is not None:
        engines.insert(0, ("baseline", _load_baseline_mapping(baseline).apply_mapping))
    best: dict[str, list[float]] = {name: [float("inf"), float("inf"), float("inf")] for name, _ in engines}
    results: dict[str, dict[str, Any]] = {}
    for _ in range(repeat):
        for name, fn in engines:
            f0, s0 = _usage()
            t0 = time.perf_counter()
            out: dict[str, Any] = {}
            for c in calls:
                out.update(fn(*c["args"], **c["kwargs"]))
            dt = time.perf_counter() - t0
            f1, s1 = _usage()
            b = best[name]
            b[0], b[1], b[2] = min(b[0], dt), min(b[1], f1 - f0), min(b[2], s1 - s0)
            results[name] = out
            del out
            gc.collect()
    print(f"{path.name}: in one process, {len(calls)} apply_mapping call(s), best of {repeat}, alternating")
    for name, (t, f, s) in best.items():
        print(f"  {name:9s} {t:7.3f} s  minflt {f:7.0f}  sys {s:6.3f} s")
    if baseline is not None:
        same = _same_streams(results["baseline"], results["current"])
        print(f"  streams bit for bit equal: {same}")


def fresh(path: Path, baseline: Path | None, repeat: int) -> None:
    trees = [("current", REPO)] if baseline is None else [("baseline", baseline), ("current", REPO)]
    rows: dict[str, list[dict[str, Any]]] = {name: [] for name, _ in trees}
    for _ in range(repeat):
        for name, tree in trees:
            env = {**os.environ, "PYTHONPATH": str(tree)}
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            out = subprocess.run(
                [sys.executable, str(Path(__file__).resolve()), "--child", str(path)],
                check=True,
                capture_output=True,
                text=True,
                env=env,
                cwd=tree,
            )
            rows[name].append(json.loads(out.stdout.strip().splitlines()[-1]))
    print(f"{path.name}: fresh processes, alternating, {repeat} each (every run shown)")
    for name, runs in rows.items():
        for r in runs:
            print(
                f"  {name:9s} open_log {r['open_log_s']:6.3f} s  minflt {r['open_log_minflt']:6d}  "
                f"peak {r['peak_mb']:5.0f} MB | apply_mapping {r['mapping_s']:6.3f} s  "
                f"minflt {r['mapping_minflt']:6d}  sys {r['mapping_sys_s']:5.3f} s"
            )
        t = min(r["open_log_s"] for r in runs)
        m = min(r["mapping_s"] for r in runs)
        print(f"  {name:9s} best: open_log {t:.3f} s, apply_mapping {m:.3f} s")
        fastest = min(runs, key=lambda r: r["open_log_s"])
        for label, (sec, faults) in fastest["steps"].items():
            print(f"  {name:9s}   in its fastest run: {label:34s} {sec:6.3f} s  minflt {faults:6.0f}")


#: Simulated logs of ``--generate``: format -> (file under DIR/format, MB).
_GENERATED = {"ulog": ("big.ulg", 100.0), "dataflash": ("big.bin", 30.0)}


def _generate(root: Path) -> list[Path]:
    """``bench_formats.py``'s simulated logs under ``root``, written where missing."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_formats

    paths = []
    for fmt, (name, mb) in _GENERATED.items():
        path = root / fmt / name
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            t = time.perf_counter()
            made = bench_formats.MAKERS[fmt](path.parent, mb)
            print(f"{fmt}: generated {made} in {time.perf_counter() - t:.1f} s")
            path = made
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", type=Path, nargs="*", help="log files (e.g. bench_formats.py --keep output)")
    ap.add_argument("--generate", type=Path, default=None, help="write or reuse the simulated logs here")
    ap.add_argument("--baseline", type=Path, default=None, help="a checkout of the code to compare with")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of each measurement")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--only", choices=("in-process", "fresh"), default=None, help="run one measurement only")
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(child(a.logs[0])))
        return 0
    if a.generate is not None:
        a.logs = [*a.logs, *_generate(a.generate)]
    if not a.logs:
        ap.error("give log files or --generate DIR")
    missing = [p for p in a.logs if not p.exists()]
    if missing or (a.baseline is not None and not (a.baseline / "rotequil_logs").is_dir()):
        print(f"missing input: {', '.join(map(str, missing)) or a.baseline}", file=sys.stderr)
        return 2
    for path in a.logs:
        if a.only in (None, "in-process"):
            in_process(path, a.baseline, a.repeat)
        if a.only in (None, "fresh"):
            fresh(path, a.baseline, a.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
