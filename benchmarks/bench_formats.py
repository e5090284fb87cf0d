"""Throughput of the binary autopilot readers on large simulated logs, against their reference libraries.

Run: ``python benchmarks/bench_formats.py [--size-mb 100] [--formats ulog,dataflash,tlog]
[--ulog-kind sim|real|both] [--skip METHOD,...] [--keep DIR]``

For each format, the project's simulator flies one short mission; its
vehicle log content is repeated end to end, every repetition shifted by the
mission's duration (so the times keep increasing), and written with the
project's own writers until the file reaches about ``--size-mb`` MB (default
100). The logs are generated under a temporary directory (removed at the
end unless ``--keep`` names one) and never committed.

Two kinds of ULog (``--ulog-kind``, default ``sim``):

* ``sim`` (``ulog/big.ulg``, rows ``ulog``): the simulator's topics, every one
  of them mapped to a canonical stream: the worst case for the fast path,
  which decodes and converts everything;
* ``real`` (``ulog/real.ulg``, rows ``ulog-real``): the content of a real PX4
  log, ``../shared/real_logs/ulog/sample_px4_events.ulg`` (1.5 MB, 69 topics),
  tiled at byte level by :func:`tile_ulog`: header and definitions once, the
  subscriptions once, then the data section's messages repeated with their
  timestamps shifted copy by copy. As in a real flight log, the mapped topics
  (battery, ESC, attitude, local position, status) are a small share of the
  bytes (about 12 %) and most topics are decoded for nothing but their counts.
  A 1 GB file is written in a few seconds.

``both`` runs both.

Then, on the same file and each in a fresh process (so peak RSS is that
method's own; times after imports, best of ``--repeat``):

* ``raw read``: reading the file's bytes (the floor);
* ``reference``: the format's library extracting the same signals into pandas
  (pyulog with ``message_name_filter_list``; pymavlink ``DFReader`` with a
  type filter; pymavlink ``mavlink_connection`` over the tlog with a type filter);
* ``library``: ``open_log(path, engine="library")`` (our reference path);
* ``fast``: ``open_log(path)`` (the fast path, the default; for tlogs
  the whole file goes to pymavlink when the fast path has any doubt), with
  the compiled inner loops where ``_rotequil_speedups`` is installed;
* ``fast-numpy`` (ULog, DataFlash): the same with ``ROTEQUIL_SPEEDUPS=0``,
  the fast path's numpy versions of those loops (what runs where no C
  compiler was at install);
* ``decode`` (ULog, DataFlash): the fast path's decoding alone, bytes in and
  per-topic numpy arrays out, before the adapter's mapping to canonical
  streams: the same output as the reference library's parse.

It prints MB/s, messages/s, peak RSS (VmHWM) and the time ratio against the
reference; for the ULog also the whole ``rotequil-logs ingest`` command
against a whole pyulog process. Not a test: nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]

ULOG_TOPICS = ["battery_status", "esc_status", "vehicle_attitude", "vehicle_local_position", "vehicle_status"]
DATAFLASH_TYPES = ["BAT", "ESC", "ATT", "POS", "XKF1", "MODE"]
TLOG_TYPES = ["SYS_STATUS", "BATTERY_STATUS", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "HEARTBEAT"]


# ----------------------------------------------------------------------------- generation
def _flight() -> Any:
    from rotequil_logs.sim.flight import simulate_flight

    return simulate_flight("rotating", 45.0, hover_s=20.0, seed=11)


def _repeats(one_copy_bytes: int, size_mb: float) -> int:
    return max(1, int(np.ceil(size_mb * 1e6 / max(one_copy_bytes, 1))))


def make_ulog(out: Path, size_mb: float) -> Path:
    """A ULog of about ``size_mb`` MB: the simulated vehicle topics repeated, time-shifted."""
    from rotequil_logs.sim.export import ulog_topics
    from rotequil_logs.sim.ulog_writer import write_ulog

    spec = ulog_topics(_flight(), "quad1")
    topics = spec["topics"]
    stamps = np.concatenate([np.asarray(t["timestamp"], dtype=np.uint64) for t in topics.values()])
    span = int(stamps.max() - stamps.min()) + 1000
    one = write_ulog(out / "one.ulg", topics, start_timestamp_us=spec["start_timestamp_us"]).stat().st_size
    k = _repeats(one, size_mb)
    tiled = {}
    for name, fields in topics.items():
        n = len(fields["timestamp"])
        shift = np.repeat(np.arange(k, dtype=np.uint64) * np.uint64(span), n)
        tiled[name] = {
            f: (
                np.tile(np.asarray(v, dtype=np.uint64), k) + shift
                if f == "timestamp"
                else np.tile(np.asarray(v), k)
            )
            for f, v in fields.items()
        }
    (out / "one.ulg").unlink()
    return write_ulog(
        out / "big.ulg",
        tiled,
        start_timestamp_us=spec["start_timestamp_us"],
        parameters=spec["parameters"],
        info=spec["info"],
        messages=spec["messages"],
    )


#: The real PX4 log whose content ``--ulog-kind real`` tiles (69 topics; battery and ESC among them).
REAL_ULOG = REPO.parent / "shared" / "real_logs" / "ulog" / "sample_px4_events.ulg"
_TILE_BATCH = 32 << 20  # bytes of tiled data section built and written at once


def _ulog_messages(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, type byte, payload size) of every message of a ULog, walked over the 3-byte headers."""
    import struct

    unpack = struct.Struct("<HB").unpack_from
    out = []
    pos = 16
    while pos + 3 <= len(data):
        size, mtype = unpack(data, pos)
        if pos + 3 + size > len(data):
            raise ValueError(f"message at byte {pos} runs past the end of the file")
        out.append((pos, mtype, size))
        pos += 3 + size
    return out


def tile_ulog(src: Path, out: Path, copies: int) -> Path:
    """Write ``out``: the real ULog ``src`` with its data section repeated ``copies`` times, at byte level.

    The file header, flag bits and definitions section are copied once, then
    the data section's subscriptions (``A``) once, then ``copies`` copies of
    the data section's other messages (data, logging, sync, dropouts,
    parameter changes) in their order. Copy ``i`` has every data message's
    ``timestamp`` (at its subscription's timestamp offset) and every logging
    message's timestamp shifted by ``i`` times the log's span (plus 1 ms), so
    times keep increasing; zero timestamps (published before the clock ran)
    stay zero. Info messages of the data section (``I``, ``M``: a real log
    writes them once) are kept in the first copy only. Written with numpy,
    about ``_TILE_BATCH`` bytes at a time.
    """
    from pyulog import ULog

    data = src.read_bytes()
    msgs = _ulog_messages(data)
    ends_defs = [o for o, t, _ in msgs if t in b"ALC"]
    if not ends_defs:
        raise ValueError(f"{src}: no data section")
    first = ends_defs[0]
    flags = next((o for o, t, _ in msgs if t == ord("B")), None)
    if flags is not None and data[flags + 3 + 8] & 1:
        raise ValueError(f"{src}: has appended data; tiling it is not supported")
    formats = ULog(str(src), parse_header_only=True).message_formats
    header = ULog._MessageHeader()
    ts_offset: dict[int, int] = {}  # msg_id -> byte offset of timestamp in the D payload (after msg_id)
    subs = bytearray()
    body = {True: bytearray(), False: bytearray()}  # first copy (with I/M) / the others
    stamps: dict[bool, list[int]] = {True: [], False: []}  # offsets of uint64 timestamps in body
    for o, t, size in msgs:
        if o < first:
            continue
        raw = data[o : o + 3 + size]
        if t == ord("A"):
            header.initialize(raw[:3])
            sub = ULog._MessageAddLogged(raw[3:], header, formats)
            ts_offset[sub.msg_id] = 2 + sub.timestamp_offset
            subs += raw
            continue
        at = {ord("D"): None, ord("L"): 1, ord("C"): 3}.get(t, -1)
        if t == ord("D"):
            at = ts_offset[data[o + 3] | (data[o + 4] << 8)]
        for one in (True, False) if t not in b"IM" else (True,):
            if at is not None and at >= 0:
                stamps[one].append(len(body[one]) + 3 + at)
            body[one] += raw
    arrays = {one: np.frombuffer(bytes(body[one]), dtype=np.uint8) for one in body}
    offs = {one: np.asarray(stamps[one], dtype=np.int64) for one in body}

    def u64_view(buf: np.ndarray) -> np.ndarray:
        return np.ndarray((max(buf.size - 7, 0),), dtype="<u8", buffer=buf, strides=(1,))

    vals = {one: u64_view(arrays[one])[offs[one]].copy() for one in body}
    live = vals[True][vals[True] != 0]
    span = int(live.max() - live.min()) + 1000 if live.size else 1000
    with out.open("wb") as fh:
        fh.write(data[:first])
        fh.write(bytes(subs))
        fh.write(arrays[True].tobytes())
        rest, off, val = arrays[False], offs[False], vals[False]
        per = max(1, _TILE_BATCH // max(rest.size, 1))
        zero = val == 0
        for i0 in range(1, copies, per):
            m = min(per, copies - i0)
            buf = np.tile(rest, m)
            shifts = (np.arange(i0, i0 + m, dtype=np.uint64) * np.uint64(span))[:, None]
            new = val[None, :] + shifts
            new[:, zero] = 0
            at = (np.arange(m, dtype=np.int64)[:, None] * rest.size + off[None, :]).ravel()
            u64_view(buf)[at] = new.ravel()
            fh.write(buf.data)
    return out


def make_ulog_real(out: Path, size_mb: float) -> Path:
    """A ULog of about ``size_mb`` MB whose content is a real PX4 log's, tiled (see :func:`tile_ulog`)."""
    if not REAL_ULOG.is_file():
        raise SystemExit(f"{REAL_ULOG}: the real log to tile is missing (see ../shared/real_logs)")
    data = REAL_ULOG.read_bytes()
    msgs = _ulog_messages(data)
    first = next(o for o, t, _ in msgs if t in b"ALC")
    once = first + sum(3 + n for o, t, n in msgs if o >= first and t in b"AIM")
    k = _repeats(len(data) - once, size_mb - once / 1e6)
    return tile_ulog(REAL_ULOG, out / "real.ulg", k)


def make_dataflash(out: Path, size_mb: float) -> Path:
    """A DataFlash log of about ``size_mb`` MB: the simulated tables repeated, ``TimeUS`` shifted."""
    from rotequil_logs.sim.dataflash_writer import interleave, write_dataflash
    from rotequil_logs.sim.export_formats import dataflash_formats, dataflash_tables

    tables, _, _ = dataflash_tables(_flight(), "quad1")
    formats = dataflash_formats()
    one = write_dataflash(out / "one.bin", formats, interleave(tables)).stat().st_size
    (out / "one.bin").unlink()
    k = _repeats(one, size_mb)
    times = np.concatenate(
        [np.asarray(t["TimeUS"], dtype=np.int64) for t in tables.values() if "TimeUS" in t]
    )
    span = int(times.max() - times.min()) + 1000
    tiled: dict[str, dict[str, Any]] = {}
    for name, cols in tables.items():
        n = len(next(iter(cols.values())))
        out_cols: dict[str, Any] = {}
        for c, v in cols.items():
            arr = np.asarray(v)
            if c == "TimeUS":
                out_cols[c] = np.tile(arr.astype(np.int64), k) + np.repeat(
                    np.arange(k, dtype=np.int64) * span, n
                )
            elif arr.dtype.kind in "OUS":
                out_cols[c] = list(arr) * k
            else:
                out_cols[c] = np.tile(arr, k)
        tiled[name] = out_cols
    return write_dataflash(out / "big.bin", formats, interleave(tiled))


def make_tlog(out: Path, size_mb: float) -> Path:
    """A tlog of about ``size_mb`` MB: the simulated telemetry repeated, arrival stamps shifted."""
    from rotequil_logs.sim.export_formats import tlog_records, vehicle_view
    from rotequil_logs.sim.tlog_writer import TlogWriter

    flight = _flight()
    recs = tlog_records(flight, "quad1")
    stamps = vehicle_view(flight, "quad1").utc_us(np.array([r.t_sim_s for r in recs])).astype(np.int64)
    span = int(stamps.max() - stamps.min()) + 1000
    path = out / "big.tlog"
    with TlogWriter(path) as w:
        for r, us in zip(recs, stamps.tolist(), strict=True):
            w.write(us, r.name, system=r.system, component=r.component, **r.fields)
    k = _repeats(path.stat().st_size, size_mb)
    with TlogWriter(path) as w:
        for i in range(k):
            for r, us in zip(recs, (stamps + i * span).tolist(), strict=True):
                w.write(us, r.name, system=r.system, component=r.component, **r.fields)
    return path


MAKERS = {"ulog": make_ulog, "dataflash": make_dataflash, "tlog": make_tlog}


# ----------------------------------------------------------------------------- one measurement (child process)
def _hwm_kb() -> int:
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmHWM:"))


def _reference(fmt: str, path: Path) -> Any:
    import pandas as pd

    if fmt == "ulog":
        from pyulog import ULog

        u = ULog(str(path), message_name_filter_list=ULOG_TOPICS)
        return {f"{d.name}[{d.multi_id}]": pd.DataFrame(d.data) for d in u.data_list}
    rows: dict[str, list[dict[str, Any]]] = {}
    if fmt == "dataflash":
        from pymavlink import DFReader

        r = DFReader.DFReader_binary(str(path), zero_time_base=True)
        while (m := r.recv_match(type=DATAFLASH_TYPES)) is not None:
            rows.setdefault(m.get_type(), []).append(m.to_dict())
    else:
        from pymavlink import mavutil

        conn = mavutil.mavlink_connection(str(path))
        while (m := conn.recv_match(type=TLOG_TYPES)) is not None:
            d = m.to_dict()
            d["_t"] = m._timestamp
            rows.setdefault(m.get_type(), []).append(d)
    return {k: pd.DataFrame(v) for k, v in rows.items()}


def _decode(fmt: str, path: Path) -> Any:
    """Our fast path's decoding only: file in, per-topic numpy arrays out (what pyulog's parse gives).

    The ULog is memory-mapped and its pages released chunk by chunk, as the adapter reads it.
    """
    if fmt == "ulog":
        from rotequil_logs.ingest.fast.ulog import FastULog, wanted_topics
        from rotequil_logs.ingest.mapping import load_mapping
        from rotequil_logs.ingest.ulog import _mapped, _page_dropper

        with _mapped(path) as data:
            return FastULog(data, wanted=wanted_topics(load_mapping("ulog")), drop_pages=_page_dropper(data))
    from rotequil_logs.ingest.fast.dataflash import read_fast

    return read_fast(path.read_bytes())


def _prepare(method: str, fmt: str) -> None:
    """Imports, so that the timed part is the reading only."""
    if method == "reference":
        import pandas  # noqa: F401

        if fmt == "ulog":
            import pyulog
        else:
            from pymavlink import DFReader, mavutil
    elif method in ("library", "fast", "fast-numpy", "decode"):
        import rotequil_logs.ingest
        from rotequil_logs.ingest.engine import resolve_engine

        reader = rotequil_logs.ingest.get_reader(fmt)
        reader.read  # noqa: B018
        resolve_engine()
        if fmt == "ulog":
            import pyulog  # noqa: F401

            import rotequil_logs.ingest.fast.ulog
        else:
            from pymavlink import DFReader, mavutil  # noqa: F401

            if fmt == "dataflash":
                import rotequil_logs.ingest.fast.dataflash
            else:  # the MAVLink 2 dialect the tlog reader selects, and its fast path
                import pymavlink.dialects.v20.ardupilotmega  # noqa: F401

                import rotequil_logs.ingest.fast.tlog


def child(method: str, fmt: str, path: Path, repeat: int) -> dict[str, Any]:
    """Time one method on one file in this (fresh) process."""
    _prepare(method, fmt)
    best = float("inf")
    n_messages = 0
    for _ in range(repeat):
        t = time.perf_counter()
        if method == "raw":
            path.read_bytes()
        elif method == "decode":
            _decode(fmt, path)
        elif method == "reference":
            _reference(fmt, path)
        else:
            from rotequil_logs.ingest import open_log

            log = open_log(path, format=fmt, engine="fast" if method == "fast-numpy" else method)
            n_messages = sum(t.count for t in log.topics)
        best = min(best, time.perf_counter() - t)
    return {"seconds": best, "peak_rss_mb": _hwm_kb() / 1024, "messages": n_messages}


def _run_child(method: str, fmt: str, path: Path, repeat: int) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    if method == "fast-numpy":
        env["ROTEQUIL_SPEEDUPS"] = "0"
    out = subprocess.run(
        [sys.executable, __file__, "--child", method, fmt, str(path), str(repeat)],
        check=True,
        capture_output=True,
        text=True,
        env=env,
    )
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def _whole_process(cmd: list[str], cwd: Path) -> tuple[float, float]:
    """Wall time (s) and peak RSS (MB) of a whole command, from /usr/bin/time when present."""
    t = time.perf_counter()
    timer = ["/usr/bin/time", "-f", "%M"] if Path("/usr/bin/time").exists() else []
    out = subprocess.run([*timer, *cmd], capture_output=True, text=True, cwd=cwd)
    wall = time.perf_counter() - t
    rss = float(out.stderr.strip().splitlines()[-1]) / 1024 if timer else float("nan")
    return wall, rss


# ----------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    """Generate the logs, time every method, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--size-mb", type=float, default=100.0, help="approximate size of each generated log (MB)"
    )
    ap.add_argument("--formats", default="ulog,dataflash,tlog", help="comma-separated: ulog,dataflash,tlog")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs per method (best is kept)")
    ap.add_argument("--keep", type=Path, default=None, help="write the logs here and keep them")
    ap.add_argument("--no-ingest", action="store_true", help="skip the whole-command ULog comparison")
    ap.add_argument(
        "--ulog-kind",
        choices=("sim", "real", "both"),
        default="sim",
        help="ULog content: the simulator's (every topic mapped), a real PX4 log's tiled, or both",
    )
    ap.add_argument(
        "--skip",
        default="",
        type=lambda text: {m.strip() for m in text.split(",") if m.strip()},
        help="comma-separated methods not to run (raw, reference, library, fast, fast-numpy, decode)",
    )
    args = ap.parse_args(argv)
    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    unknown = [f for f in formats if f not in MAKERS]
    if unknown:
        print(f"unknown format(s) {', '.join(unknown)}; choose from {', '.join(MAKERS)}", file=sys.stderr)
        return 2
    ulog_kinds = {"sim": ["sim"], "real": ["real"], "both": ["sim", "real"]}[args.ulog_kind]
    # (format, label, maker): the ULog may come in two kinds
    jobs: list[tuple[str, str, Any]] = []
    for fmt in formats:
        if fmt != "ulog":
            jobs.append((fmt, fmt, MAKERS[fmt]))
            continue
        for kind in ulog_kinds:
            jobs.append(
                (
                    "ulog",
                    "ulog" if kind == "sim" else "ulog-real",
                    MAKERS["ulog"] if kind == "sim" else make_ulog_real,
                )
            )
    work = args.keep or Path(tempfile.mkdtemp(prefix="rotequil-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        rows = []
        for fmt, label, maker in jobs:
            t = time.perf_counter()
            sub = work / fmt
            sub.mkdir(exist_ok=True)
            path = maker(sub, args.size_mb)
            size_mb = path.stat().st_size / 1e6
            print(
                f"{label}: generated {path.name}, {size_mb:.1f} MB in {time.perf_counter() - t:.1f} s",
                flush=True,
            )
            methods = ["raw", "reference", "library", "fast"]
            methods += ["fast-numpy", "decode"] if fmt != "tlog" else []
            methods = [m for m in methods if m not in args.skip]
            res = {m: _run_child(m, fmt, path, args.repeat) for m in methods}
            n_msgs = max(r["messages"] for r in res.values())
            ref_s = res["reference"]["seconds"] if "reference" in res else float("nan")
            for m, r in res.items():
                rows.append((label, size_mb, m, r, n_msgs, ref_s))
            if fmt == "ulog" and not args.no_ingest:
                store = sub / f"store-{label}"
                ing = _whole_process(
                    [sys.executable, "-m", "rotequil_logs", "ingest", str(path), "--store", str(store)], sub
                )
                ref = _whole_process(
                    [sys.executable, "-c", f"from pyulog import ULog; ULog({str(path)!r})"], sub
                )
                print(
                    f"{label} whole process: `rotequil-logs ingest` {ing[0]:.2f} s, peak RSS {ing[1]:.0f} MB; "
                    f"a whole pyulog process {ref[0]:.2f} s, peak RSS {ref[1]:.0f} MB; "
                    f"ratio {ref[0] / ing[0]:.2f}x",
                    flush=True,
                )
        print()
        print(
            f"{'format':<10} {'MB':>6} {'method':<10} {'s':>7} {'MB/s':>8} {'msg/s':>11} {'peak RSS MB':>12} "
            f"{'x reference':>12}"
        )
        for fmt, size_mb, m, r, n_msgs, ref_s in rows:
            s = r["seconds"]
            print(
                f"{fmt:<10} {size_mb:>6.1f} {m:<10} {s:>7.3f} {size_mb / s:>8.1f} {n_msgs / s:>11,.0f} "
                f"{r['peak_rss_mb']:>12.0f} {ref_s / s:>12.2f}"
            )
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        _, _, method, fmt, path, repeat = sys.argv
        print(json.dumps(child(method, fmt, Path(path), int(repeat))))
        sys.exit(0)
    sys.exit(main())
