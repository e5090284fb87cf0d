"""Batched writes: :meth:`Store.put_many` and the campaign's :class:`StoreWriter`.

A batch must leave the same files and catalog rows as one :meth:`Store.put`
per flight, land whole or not at all under a kill at any step, and the
writer must commit flights in order, in batches, and say when it cannot.
The kill tests run real subprocesses (as ``test_store_crash.py`` does) and
check the store with DuckDB and the file system alone (``check_consistent``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import duckdb
import pytest

from rotequil_logs.errors import ConfigError, StoreError
from rotequil_logs.pipeline import StoreWriter
from rotequil_logs.store import PUT_STEPS, FlightWrite, Store

from .test_store import check_consistent, make_log, phases_for, put_flight, summary_for, window

REPO = Path(__file__).resolve().parents[1]


def flight_write(root: Path, name: str, marker: str, *, n_phases: int = 2) -> FlightWrite:
    """The write :func:`tests.test_store.put_flight` makes, as a :class:`FlightWrite`."""
    log = make_log(root.parent / "logs", name)
    return FlightWrite(
        log,
        vehicle="quad1",
        summary=summary_for(log, marker),
        tags={"version": marker},
        phases=phases_for(n_phases),
        windows=[window(start_s=float(k)) for k in range(n_phases)],
    )


def catalog_rows(root: Path) -> dict[str, list[tuple[Any, ...]]]:
    """Every table's rows, without the columns that differ between two writes of the same flight."""
    con = duckdb.connect(str(root / "catalog.duckdb"), read_only=True)
    try:
        out = {}
        for table in ("flights", "sources", "calibrations", "phases", "windows"):
            cur = con.execute(f"SELECT * FROM {table}")
            cols = [d[0] for d in cur.description]
            keep = [i for i, c in enumerate(cols) if c not in ("ingested_utc", "directory")]
            out[table] = sorted(
                (tuple(str(r[i]) for i in keep) for r in cur.fetchall()), key=lambda r: r[0:2]
            )
        return out
    finally:
        con.close()


def folder_files(root: Path, fid: str) -> dict[str, bytes]:
    """The files of a flight's folder; ``flight.json`` without its random folder name."""
    (row,) = [r for r in Store(root).flights() if r["flight_id"] == fid]
    folder = root / "flights" / row["directory"]
    files = {p.name: p.read_bytes() for p in folder.iterdir()}
    files["flight.json"] = files["flight.json"].replace(row["directory"].encode(), b"DIR")
    return files


def test_a_batch_writes_what_one_put_per_flight_writes(tmp_path: Path) -> None:
    one, batch = tmp_path / "one-store", tmp_path / "batch-store"
    writes = [flight_write(one, n, "v1", n_phases=k) for n, k in (("a", 2), ("b", 3), ("c", 1))]
    ids_one = [
        Store(one).put(
            w.log, vehicle=w.vehicle, summary=w.summary, tags=w.tags, phases=w.phases, windows=w.windows
        )
        for w in writes
    ]
    ids_batch = Store(batch).put_many(writes)
    assert ids_batch == ids_one and len(set(ids_one)) == 3
    assert catalog_rows(batch) == catalog_rows(one)
    for fid in ids_one:
        assert folder_files(batch, fid) == folder_files(one, fid)
    assert check_consistent(batch, swept=True).keys() == set(ids_one)


def test_a_batch_replaces_stored_flights_and_a_flight_given_twice_ends_in_its_last_version(
    tmp_path: Path,
) -> None:
    root = tmp_path / "store"
    fid_a = put_flight(root, "a", "old", n_phases=4)
    writes = [flight_write(root, "a", "new1"), flight_write(root, "b", "v1"), flight_write(root, "a", "new2")]
    ids = Store(root).put_many(writes)
    assert ids[0] == ids[2] == fid_a
    state = check_consistent(root, swept=True)  # one folder per flight: the old and the first new are gone
    assert {f: s["marker"] for f, s in state.items()} == {fid_a: "new2", ids[1]: "v1"}
    assert [p.name for p in Store(root).phases(fid_a)] == [p.name for p in phases_for(2)]


def test_an_empty_batch_writes_nothing(tmp_path: Path) -> None:
    assert Store(tmp_path / "store").put_many([]) == []
    assert not (tmp_path / "store").exists()


def test_a_bad_phase_in_a_batch_writes_none_of_it(tmp_path: Path) -> None:
    root = tmp_path / "store"
    good = flight_write(root, "a", "v1")
    bad = FlightWrite(good.log, vehicle="quad2", summary=good.summary, mode="hovering")
    with pytest.raises(ConfigError, match="hovering"):
        Store(root).put_many([good, bad])
    assert check_consistent(root) == {}


# a batch of two flights (a replacement of "a" and a new "b") killed at the nth `step`
_KILL_BATCH = """
import sys
from pathlib import Path
from rotequil_logs.store import Store
from tests.test_store import kill_at
from tests.test_store_batch import flight_write
root, step, nth = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
Store(root, fault_hook=kill_at(step, nth)).put_many([flight_write(root, "a", "new"), flight_write(root, "b", "new")])
print("survived")
"""

# flights added to an inline StoreWriter committing each at once, killed in the nth batch at `step`
_KILL_WRITER = """
import sys
from pathlib import Path
from rotequil_logs.pipeline import StoreWriter
from rotequil_logs.store import Store
from tests.test_store import kill_at
from tests.test_store_batch import flight_write
root, step, nth = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
with StoreWriter(Store(root, fault_hook=kill_at(step, nth)), interval_s=0.0, background=False) as writer:
    for name in ("p", "q", "r"):
        writer.add(flight_write(root, name, "v1"))
print("survived")
"""


def _run_child(code: str, *args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code, *map(str, args)],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("step", "nth"),
    [
        ("locked", 1),
        ("stream_written", 3),  # inside the second flight's folder
        ("renamed", 1),  # the first folder complete, the second not begun
        ("renamed", 2),
        ("catalog_open", 1),
        ("rows_deleted", 1),
        ("rows_inserted", 1),
        ("committed", 1),
        ("old_removed", 1),
        ("swept", 1),
    ],
)
def test_a_kill_at_any_step_of_a_batch_lands_all_of_it_or_none(tmp_path: Path, step: str, nth: int) -> None:
    root = tmp_path / "store"
    fid_a = put_flight(root, "a", "old", n_phases=4)
    fid_b = put_flight(tmp_path / "ids" / "store", "b", "x")
    child = _run_child(_KILL_BATCH, root, step, nth)
    assert child.returncode == -signal.SIGKILL, child.stdout + child.stderr
    state = check_consistent(root)
    if PUT_STEPS.index(step) >= PUT_STEPS.index("committed"):
        assert {f: s["marker"] for f, s in state.items()} == {fid_a: "new", fid_b: "new"}
    else:
        assert {f: s["marker"] for f, s in state.items()} == {fid_a: "old"}
    put_flight(root, "c", "v1")  # the next write sweeps what the kill left
    assert not [p for p in (root / "flights").iterdir() if p.name.startswith(".")]
    check_consistent(root, swept=True)


@pytest.mark.parametrize(("step", "nth", "kept"), [("locked", 2, 1), ("renamed", 3, 2), ("committed", 2, 2)])
def test_a_kill_between_the_batches_of_a_campaign_keeps_the_batches_before(
    tmp_path: Path, step: str, nth: int, kept: int
) -> None:
    root = tmp_path / "store"
    child = _run_child(_KILL_WRITER, root, step, nth)
    assert child.returncode == -signal.SIGKILL, child.stdout + child.stderr
    state = check_consistent(root)
    assert len(state) == kept
    Store(root).sweep()
    check_consistent(root, swept=True)


class CountingStore(Store):
    """A store counting its batches."""

    def __init__(self, root: Path) -> None:
        super().__init__(root)
        self.batches: list[int] = []

    def put_many(self, writes: Any) -> list[str]:
        self.batches.append(len(writes))
        return super().put_many(writes)


@pytest.mark.parametrize("background", [True, False])
def test_the_writer_commits_in_order_and_in_batches(tmp_path: Path, background: bool) -> None:
    root = tmp_path / "store"
    store = CountingStore(root)
    writes = [flight_write(root, n, "v1") for n in ("a", "b", "c", "d")]
    with StoreWriter(store, interval_s=3600.0, background=background) as writer:
        for w in writes[:3]:
            writer.add(w)
        writer.flush()
        if background:  # the thread took the three: the fourth is a batch of its own
            wait_for(lambda: bool(store.batches))
        writer.add(writes[3])
    ids = writer.close()  # closing again returns the same
    assert store.batches == [3, 1]
    assert [r["flight_id"] for r in Store(root).flights()] == ids
    assert ids == [w.log.sha256[:16] + "-quad1" for w in writes]  # the id's documented form


def wait_for(condition: Any, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.001)


def test_a_writer_with_no_interval_commits_each_flight_as_it_comes(tmp_path: Path) -> None:
    root = tmp_path / "store"
    store = CountingStore(root)
    with StoreWriter(store, interval_s=0.0, background=False) as writer:
        for n in ("a", "b"):
            writer.add(flight_write(root, n, "v1"))
            assert len(store.batches) == (1 if n == "a" else 2)  # inline: committed inside add()
    assert store.batches == [1, 1]


@pytest.mark.parametrize("background", [True, False])
def test_a_store_that_cannot_be_written_is_an_error_at_close(tmp_path: Path, background: bool) -> None:
    root = tmp_path / "store"
    root.mkdir()
    (root / "flights").write_text("not a folder")  # the flights folder cannot be made
    writer = StoreWriter(Store(root), interval_s=0.0, background=background)
    if background:
        writer.add(flight_write(root, "a", "v1"))
    else:
        with pytest.raises(StoreError, match="cannot create the store"):
            writer.add(flight_write(root, "a", "v1"))
    with pytest.raises(StoreError, match="cannot create the store"):
        writer.close()
