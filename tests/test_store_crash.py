"""The store under kills, concurrent writers and concurrent readers (real subprocesses).

A child process puts a flight with a ``fault_hook`` that SIGKILLs it at one
named step of :meth:`Store.put`; the store must then hold every flight fully
or not at all, a replaced flight in its old or its new version, and the
commit point must be exactly the catalog transaction. The checks use DuckDB
and the file system directly (``check_consistent``), not the store's readers.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import duckdb
import pytest

from rotequil_logs.store import PUT_STEPS, Store

from .test_store import check_consistent, put_flight

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_data" / "formats"

# put_flight(root, name, marker, n_phases, extra) with a hook that SIGKILLs at the nth `step`
_KILL_AT = """
import sys
from pathlib import Path
from tests.test_store import kill_at, put_flight
root, name, marker, step, nth, n_phases, extra = sys.argv[1:]
hook = kill_at(step, int(nth))
put_flight(Path(root), name, marker, n_phases=int(n_phases), extra=extra == "1", fault_hook=hook)
print("survived")
"""

# put flights in a loop until killed: replace "a", add a new one, ...
_LOOP = """
import sys
from pathlib import Path
from tests.test_store import put_flight
root, start = Path(sys.argv[1]), int(sys.argv[2])
for i in range(start, start + 10000):
    put_flight(root, "a", f"r{i}", n_phases=1 + i % 4, extra=i % 2 == 1)
    put_flight(root, f"n{i}", "v1")
    if i == start:
        print("ready", flush=True)
"""

# wait for the go file, then put `count` flights named prefix0..
_BATCH = """
import sys, time
from pathlib import Path
from tests.test_store import put_flight
root, go, prefix, count = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3], int(sys.argv[4])
while not go.exists():
    time.sleep(0.005)
for i in range(count):
    put_flight(root, f"{prefix}{i}", "v1", n_phases=2)
"""


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO)}


def _child(code: str, *args: object) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", code, *map(str, args)],
        cwd=REPO,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


COMMIT = PUT_STEPS.index("committed")


@pytest.mark.parametrize("scenario", ["new", "replace", "first"])
def test_a_kill_at_each_step_of_put_leaves_a_consistent_store(tmp_path: Path, scenario: str) -> None:
    """new: a second flight; replace: a new version of the one flight; first: into an empty store."""
    steps = list(PUT_STEPS)
    if scenario == "first":  # the steps around the catalog's creation and the commit point
        steps = ["locked", "renamed", "rows_inserted", "committed", "swept"]
    children = {}
    for step in steps:
        root = tmp_path / step / "store"
        if scenario == "first":
            args: tuple[object, ...] = (root, "b", "new", step, 1, 2, 0)
        else:
            put_flight(root, "a", "old", n_phases=4)
            args = (
                (root, "b", "new", step, 1, 2, 0) if scenario == "new" else (root, "a", "new", step, 1, 2, 1)
            )
        children[step] = (root, _child(_KILL_AT, *args))
    fid_a = put_flight(tmp_path / "ids", "a", "x")
    for step, (root, child) in children.items():
        out, err = child.communicate(timeout=120)
        assert child.returncode == -signal.SIGKILL, f"{step}: {child.returncode} {out} {err}"
        state = check_consistent(root)
        committed = PUT_STEPS.index(step) >= COMMIT
        if scenario == "replace":
            assert set(state) == {fid_a}, step
            assert state[fid_a]["marker"] == ("new" if committed else "old"), step
            assert ("power" in state[fid_a]["streams"]) == committed, step
        else:
            if scenario == "new":
                assert state[fid_a]["marker"] == "old", step
            new = [s for f, s in state.items() if f != fid_a]
            assert [s["marker"] for s in new] == (["new"] if committed else []), step
        # the store's own readers work after the kill, and the next write sweeps the leftovers
        rows = Store(root).flights()
        assert {r["flight_id"] for r in rows} == set(state)
        for r in rows:
            assert len(Store(root).load_stream(r["flight_id"], "battery[0]")) == 200
        put_flight(root, "c", "v1")
        after = check_consistent(root, swept=True)
        assert {f: s["marker"] for f, s in after.items() if f in state} == {
            f: s["marker"] for f, s in state.items()
        }
        assert not [p for p in (root / "flights").iterdir() if p.name.startswith(".")], step
        assert not list(root.glob(".catalog-*")), step


def test_a_kill_midway_through_the_parquet_files_of_a_replacement(tmp_path: Path) -> None:
    root = tmp_path / "store"
    fid = put_flight(root, "a", "old", n_phases=4)
    child = _child(_KILL_AT, root, "a", "new", "stream_written", 2, 2, 1)  # 2 of 3 files written
    child.communicate(timeout=120)
    assert child.returncode == -signal.SIGKILL
    assert check_consistent(root)[fid]["marker"] == "old"
    assert len(list((root / "flights").iterdir())) == 2  # the old folder and the half-written .tmp-*
    assert Store(root).sweep() != [] and check_consistent(root, swept=True)[fid]["marker"] == "old"


def test_kills_at_random_moments_leave_a_consistent_store(tmp_path: Path) -> None:
    root = tmp_path / "store"
    rng = random.Random(20260317)
    flights_seen = 0
    for round_ in range(4):
        child = _child(_LOOP, root, 1000 * round_)
        assert child.stdout is not None
        line = child.stdout.readline()
        assert line.strip() == "ready", child.stderr.read() if child.stderr else ""
        time.sleep(rng.uniform(0.0, 0.25))
        child.send_signal(signal.SIGKILL)
        child.communicate(timeout=60)
        state = check_consistent(root)
        assert len(state) >= max(flights_seen, 2)  # committed flights are never lost
        flights_seen = len(state)
    Store(root).sweep()
    check_consistent(root, swept=True)


def test_two_concurrent_writers_both_land(tmp_path: Path) -> None:
    root = tmp_path / "store"
    go = tmp_path / "go"
    writers = [_child(_BATCH, root, go, prefix, 6) for prefix in ("x", "y")]
    time.sleep(0.5)
    go.touch()
    for w in writers:
        _, err = w.communicate(timeout=180)
        assert w.returncode == 0, err
    state = check_consistent(root, swept=True)
    assert len(state) == 12
    assert sorted(Path(r["source_path"]).stem for r in Store(root).flights()) == sorted(
        [f"x{i}" for i in range(6)] + [f"y{i}" for i in range(6)]
    )


def test_two_concurrent_ingests_both_land(tmp_path: Path) -> None:
    store = tmp_path / "store"
    exe = Path(sys.executable).with_name("rotequil-logs")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-c", "from rotequil_logs.cli import main; main()"]
    logs = [SAMPLE / "tlog" / "static_b45_quad1.tlog", SAMPLE / "bin" / "static_b45_quad1.bin"]
    procs = [
        subprocess.Popen(
            [*cmd, "ingest", str(log), "--vehicle", "quad1", "--store", str(store), "--json"],
            cwd=tmp_path,
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for log in logs
    ]
    for p in procs:
        _, err = p.communicate(timeout=180)
        assert p.returncode == 0, err
    rows = Store(store).flights()
    assert sorted(r["format"] for r in rows) == ["dataflash", "tlog"]
    assert {p.name for p in (store / "flights").iterdir()} == {r["directory"] for r in rows}
    for r in rows:
        assert len(Store(store).load_stream(r["flight_id"], "battery[0]")) > 100


def test_readers_do_not_crash_while_another_process_writes(tmp_path: Path) -> None:
    root = tmp_path / "store"
    fid = put_flight(root, "a", "r0")
    writer = _child(_LOOP, root, 1)
    reads = 0
    versions: set[str] = set()
    try:
        assert writer.stdout is not None and writer.stdout.readline().strip() == "ready"
        deadline = time.monotonic() + 3.0
        store = Store(root)
        while time.monotonic() < deadline or reads < 3:
            rows = store.flights()
            assert fid in {r["flight_id"] for r in rows}
            assert len(store.load_stream(fid, "battery[0]")) == 200
            assert 1 <= len(store.windows(fid)) <= 4 and 1 <= len(store.phases(fid)) <= 4
            doc = store.load_flight(fid)
            assert doc["flight_id"] == fid
            versions.add(doc["tags"]["version"])
            reads += 1
        assert writer.poll() is None, "the writer stopped: the reads did not overlap writes"
        assert len(versions) >= 2, "the reads saw one version only: no write overlapped them"
    finally:
        writer.send_signal(signal.SIGKILL)
        writer.communicate(timeout=60)
    check_consistent(root)


def test_a_reader_waits_for_another_program_holding_the_catalog(tmp_path: Path) -> None:
    root = tmp_path / "store"
    put_flight(root, "a", "v1")
    release = tmp_path / "release"
    hold = (
        "import duckdb, sys, time\n"
        "from pathlib import Path\n"
        "con = duckdb.connect(sys.argv[1])\n"
        "print('held', flush=True)\n"
        "while not Path(sys.argv[2]).exists():\n"
        "    time.sleep(0.01)\n"
        "con.close()\n"
    )
    holder = _child(hold, root / "catalog.duckdb", release)
    assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
    with pytest.raises(duckdb.IOException):  # DuckDB alone refuses while the file is held
        duckdb.connect(str(root / "catalog.duckdb"), read_only=True)
    got: list[int] = []
    reader = threading.Thread(target=lambda: got.append(len(Store(root).flights())))
    reader.start()
    reader.join(0.5)
    assert reader.is_alive() and not got  # retrying, not failing
    release.touch()
    reader.join(60)
    holder.communicate(timeout=60)
    assert got == [1]
    put_flight(root, "b", "v1")
    assert len(Store(root).flights()) == 2
