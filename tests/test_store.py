"""The result store: tables, round trips, replacement, sweeping, migration from version 1.

The crash, lock and concurrency tests are in ``test_store_crash.py``; the
helpers here (``make_log``, ``put_flight``, ``check_consistent``) are shared
with it and with the subprocesses it starts.
"""

from __future__ import annotations

import dataclasses
import fcntl
import gzip
import hashlib
import json
import os
import shutil
import signal
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import duckdb
import numpy as np
import pytest

from rotequil_logs.errors import ConfigError, StoreError
from rotequil_logs.results import Phase, SourceInfo, Window
from rotequil_logs.store import SCHEMA_VERSION, Store, flight_id_for
from rotequil_logs.streams import FlightLog, Provenance, Stream
from rotequil_logs.vocab import PhaseName

V1_STORE = Path(__file__).parent / "data" / "store_v1"


# ---------------------------------------------------------------------- helpers shared with the crash tests


def make_log(folder: Path, name: str, *, n: int = 200) -> FlightLog:
    """A small canonical log whose source file (random bytes from ``name``) is written to ``folder``."""
    rng = np.random.default_rng(int(hashlib.sha256(name.encode()).hexdigest()[:8], 16))
    src = folder / f"{name}.ulg"
    folder.mkdir(parents=True, exist_ok=True)
    if not src.exists():
        src.write_bytes(rng.bytes(256))
    t = np.arange(n, dtype=np.float64) * 0.1
    prov = Provenance(str(src), hashlib.sha256(src.read_bytes()).hexdigest(), "battery_status[0]")
    battery = Stream(
        "battery[0]",
        t,
        {"voltage_v": 16.0 - 0.001 * t, "current_a": 10.0 + rng.normal(0, 0.1, n)},
        prov,
    )
    att = Stream(
        "attitude", t, {"qw": np.ones(n), "qx": np.zeros(n), "qy": np.zeros(n), "qz": np.zeros(n)}, prov
    )
    return FlightLog(
        source=src,
        format="ulog",
        sha256=prov.sha256,
        duration_s=float(t[-1]),
        streams={"battery[0]": battery, "attitude": att},
    )


def summary_for(log: FlightLog, marker: str) -> dict[str, Any]:
    """A summary in the shape of ``ingest --json``; ``marker`` tells versions apart."""
    b = log.streams["battery[0]"]
    v, i = float(np.mean(b["voltage_v"])), float(np.mean(b["current_a"]))
    return {
        "source": str(log.source),
        "format": log.format,
        "marker": marker,
        "battery": {
            "stream": "battery[0]",
            "voltage_mean_v": v,
            "current_mean_a": i,
            "power_mean_w": v * i,
            "power_prop_mean_w": v * i - 5.0,
            "energy_wh": v * i * log.duration_s / 3600,
        },
        "calibration": {
            "record": None,
            "identity": True,
            "vehicle": "quad1",
            "slope": 1.0,
            "offset_a": 0.0,
            "idle_power_w": 0.0,
        },
    }


def phases_for(n: int) -> list[Phase]:
    names: tuple[PhaseName, ...] = ("ground", "takeoff", "hover", "landing", "ground")
    return [Phase(names[k], 4.0 * k, 4.0 * (k + 1)) for k in range(n)]


def window(phase: str = "hover", *, start_s: float = 8.0, power: float | None = 150.0) -> Window:
    return Window(
        phase="hover" if phase == "hover" else "takeoff",
        start_s=start_s,
        end_s=start_s + 4.0,
        power_source="electrical",
        power_mean_w=power,
        power_std_w=None if power is None else 3.5,
        power_min_w=None if power is None else 140.0,
        power_max_w=None if power is None else 161.25,
        power_ci95_w=None if power is None else (power - 1.5, power + 1.75),
        n_eff=None if power is None else 12.5,
        ci_method="student-t",
        electrical_power_mean_w=None if power is None else power + 6.0,
        voltage_mean_v=15.9,
        current_mean_a=None,
        energy_j=None if power is None else power * 4.0,
        covered_s=3.9,
        omega_mean_rad_s=2.9,
        beta_mean_deg=60.0,
        beta_source="reference",
        tilt_mean_deg=None,
        model_power_w=110.0,
        measured_over_model=None if power is None else power / 110.0,
        warnings=("hover shorter than the window",) if power is None else (),
    )


def put_flight(
    root: Path, name: str, marker: str, *, n_phases: int = 2, extra: bool = False, **store_kw: Any
) -> str:
    """Put the flight ``name`` (vehicle quad1) with version ``marker`` into the store at ``root``."""
    log = make_log(root.parent / "logs", name)
    extra_streams = None
    if extra:
        b = log.streams["battery[0]"]
        extra_streams = {
            "power": Stream("power", b.t_s, {"power_w": b["voltage_v"] * b["current_a"]}, b.provenance)
        }
    return Store(root, **store_kw).put(
        log,
        vehicle="quad1",
        summary=summary_for(log, marker),
        tags={"version": marker},
        extra_streams=extra_streams,
        phases=phases_for(n_phases),
        windows=[window(start_s=float(k)) for k in range(n_phases)],
    )


def kill_at(step: str, nth: int) -> Callable[[str], None]:
    """A store ``fault_hook`` that SIGKILLs this process the ``nth`` time the write reaches ``step``."""
    seen = 0

    def hook(s: str) -> None:
        nonlocal seen
        if s == step:
            seen += 1
            if seen == nth:
                os.kill(os.getpid(), signal.SIGKILL)

    return hook


def check_consistent(root: Path, *, swept: bool = False) -> dict[str, dict[str, Any]]:
    """Check a store with DuckDB and the file system alone; return ``{flight_id: {marker, ...}}``.

    Every catalog row points at a complete folder whose ``flight.json`` is the
    same version as the row; the child tables hold rows of catalogued flights
    only, in the row's version. With ``swept``, no unreferenced folder remains.
    """
    cat = root / "catalog.duckdb"
    if not cat.exists():
        assert not swept or not (root / "flights").exists() or not any((root / "flights").iterdir())
        return {}
    con = duckdb.connect(str(cat), read_only=True)
    try:
        rows = con.execute("SELECT flight_id, directory, tags, n_streams, summary FROM flights").fetchall()
        fids = {r[0] for r in rows}
        for table in ("sources", "calibrations", "phases", "windows"):
            orphans = con.execute(f"SELECT DISTINCT flight_id FROM {table}").fetchall()
            assert {o[0] for o in orphans} <= fids, f"{table} has rows of uncatalogued flights"
        out: dict[str, dict[str, Any]] = {}
        for fid, directory, tags, n_streams, summary in rows:
            folder = root / "flights" / directory
            doc = json.loads((folder / "flight.json").read_text())
            assert doc["flight_id"] == fid
            assert len(doc["streams"]) == n_streams
            for file in doc["streams"].values():
                assert (folder / file).stat().st_size > 0
                con.execute(f"SELECT count(*) FROM read_parquet('{folder / file}')").fetchall()
            marker = json.loads(tags)["version"]
            assert doc["tags"]["version"] == marker == json.loads(summary)["marker"]
            n_phases = con.execute("SELECT count(*) FROM phases WHERE flight_id = ?", [fid]).fetchone()
            n_windows = con.execute("SELECT count(*) FROM windows WHERE flight_id = ?", [fid]).fetchone()
            assert n_phases is not None and n_windows is not None
            assert n_phases[0] == len(doc["phases"]) == n_windows[0]
            out[fid] = {"marker": marker, "directory": directory, "streams": set(doc["streams"])}
        if swept:
            present = {p.name for p in (root / "flights").iterdir()}
            assert present == {r[1] for r in rows}, (
                f"unreferenced folders left: {present - {r[1] for r in rows}}"
            )
    finally:
        con.close()
    return out


def rows_dirs(con: duckdb.DuckDBPyConnection) -> list[str]:
    return [r[0] for r in con.execute("SELECT directory FROM flights ORDER BY flight_id").fetchall()]


def v1_copy(tmp_path: Path) -> Path:
    """A scratch copy of the committed version-1 store, catalog unpacked."""
    root = tmp_path / "v1"
    shutil.copytree(V1_STORE, root)
    with gzip.open(root / "catalog.duckdb.gz") as src, (root / "catalog.duckdb").open("wb") as dst:
        shutil.copyfileobj(src, dst)
    (root / "catalog.duckdb.gz").unlink()
    (root / "README.md").unlink()
    return root


# ---------------------------------------------------------------------- round trips


def test_round_trip_of_every_table(tmp_path: Path) -> None:
    root = tmp_path / "store"
    log = make_log(tmp_path / "logs", "rot_b60")
    mocap = tmp_path / "logs" / "mocap.bag"
    mocap.write_bytes(b"mocap")
    record = tmp_path / "quad1.json"
    record.write_text('{"vehicle": "quad1"}')
    phases = phases_for(5)
    windows = [window(), window(start_s=12.0, power=None), window("takeoff", start_s=4.0, power=90.0)]
    sources = [
        SourceInfo(str(log.source), "ulog", log.sha256),
        SourceInfo(str(mocap), "ros1", "ab" * 32, offset_s=-1.25, role="pose"),
    ]
    summary = summary_for(log, "v1")
    fid = Store(root).put(
        log,
        vehicle="quad1",
        summary=summary,
        tags={"pilot": "anna"},
        name="rot_b60",
        mode="rotating",
        beta_ref_deg=60.0,
        sources=sources,
        calibration={
            "record": str(record),
            "vehicle": "quad1",
            "slope": 0.94,
            "offset_a": -0.25,
            "idle_power_w": 6.3,
            "identity": False,
            "forced": True,
            "warnings": ["R² 0.99 below 0.995"],
        },
        phases=phases,
        windows=windows,
    )
    store = Store(root)
    assert fid == flight_id_for(log.sha256, "quad1")
    assert store.phases(fid) == phases
    assert store.windows(fid) == windows
    assert store.sources(fid) == [dataclasses.replace(s, path=str(Path(s.path).resolve())) for s in sources]
    (cal,) = store.calibrations()
    assert cal["record_sha256"] == hashlib.sha256(record.read_bytes()).hexdigest()
    assert (cal["slope"], cal["offset_a"], cal["idle_power_w"]) == (0.94, -0.25, 6.3)
    assert cal["forced"] is True and cal["identity"] is False
    assert cal["warnings"] == ["R² 0.99 below 0.995"]
    (row,) = store.flights()
    assert (row["name"], row["mode"], row["beta_ref_deg"], row["vehicle"]) == (
        "rot_b60",
        "rotating",
        60.0,
        "quad1",
    )
    for key in ("voltage_mean_v", "current_mean_a", "power_mean_w", "power_prop_mean_w", "energy_wh"):
        assert row[key] == summary["battery"][key]
    assert json.loads(row["summary"]) == summary and json.loads(row["tags"]) == {"pilot": "anna"}
    assert row["source_path"] == str(log.source.resolve()) and row["n_streams"] == 2
    assert store.schema_version() == SCHEMA_VERSION
    assert store.stream_names(fid) == ["attitude", "battery[0]"]
    back = store.load_stream(fid, "battery[0]")
    np.testing.assert_array_equal(back.t_s, log.streams["battery[0]"].t_s)
    np.testing.assert_array_equal(back["current_a"], log.streams["battery[0]"]["current_a"])
    assert back.provenance.topic == "battery_status[0]"
    assert store.load_flight(fid)["phases"][2] == {"name": "hover", "start_s": 8.0, "end_s": 12.0}


def test_windows_table_has_a_column_for_every_window_field(tmp_path: Path) -> None:
    put_flight(tmp_path / "s", "a", "v1")
    con = duckdb.connect(str(tmp_path / "s" / "catalog.duckdb"), read_only=True)
    cols = {r[0] for r in con.execute("DESCRIBE windows").fetchall()}
    con.close()
    expected = {"flight_id", "idx", "power_ci95_lo_w", "power_ci95_hi_w"} | {
        f.name for f in dataclasses.fields(Window) if f.name != "power_ci95_w"
    }
    assert cols == expected


def test_readme_query_over_windows_and_flights(tmp_path: Path) -> None:
    root = tmp_path / ".rotequil"
    put_flight(root, "a", "v1", n_phases=3)
    put_flight(root, "b", "v1", n_phases=1)
    con = duckdb.connect(str(root / "catalog.duckdb"), read_only=True)
    rows = con.execute(
        """SELECT f.name, f.vehicle, w.phase, w.power_mean_w, w.power_ci95_lo_w, w.power_ci95_hi_w
           FROM windows w JOIN flights f USING (flight_id) WHERE w.phase = 'hover'
           ORDER BY f.flight_id, w.idx"""
    ).fetchall()
    assert len(rows) == 4 and all(r[3] == 150.0 and (r[4], r[5]) == (148.5, 151.75) for r in rows)
    # a leftover of a killed write: the glob sees it, the join with the catalog does not
    leftover = root / "flights" / "0123456789abcdef-quad1.0123456789ab"
    shutil.copytree(root / "flights" / str(rows_dirs(con)[0]), leftover)
    glob = f"read_parquet('{root}/flights/*/battery@0.parquet', filename = true)"
    assert con.execute(f"SELECT count(*) FROM {glob}").fetchall() == [(600,)]
    pq = con.execute(
        f"""SELECT count(*), min(b.current_a) > 9 FROM {glob} AS b
            JOIN flights AS f ON parse_filename(parse_dirpath(b.filename)) = f.directory"""
    ).fetchall()
    con.close()
    assert pq == [(400, True)]


def test_nan_and_numpy_values_are_stored_as_null_and_numbers(tmp_path: Path) -> None:
    log = make_log(tmp_path / "logs", "nan")
    summary = summary_for(log, "v1")
    summary["battery"]["energy_wh"] = float("nan")
    summary["battery"]["current_mean_a"] = np.float32(10.5)
    fid = Store(tmp_path / "s").put(log, vehicle="quad1", summary=summary, tags={"version": "v1"})
    (row,) = Store(tmp_path / "s").flights()
    assert row["energy_wh"] is None and row["current_mean_a"] == 10.5
    assert json.loads(row["summary"])["battery"]["energy_wh"] is None
    assert Store(tmp_path / "s").phases(fid) == [] and Store(tmp_path / "s").windows(fid) == []


def test_extra_streams_are_stored_and_counted(tmp_path: Path) -> None:
    fid = put_flight(tmp_path / "s", "a", "v1", extra=True)
    store = Store(tmp_path / "s")
    assert store.stream_names(fid) == ["attitude", "battery[0]", "power"]
    assert store.flights()[0]["n_streams"] == 3
    p = store.load_stream(fid, "power")
    b = store.load_stream(fid, "battery[0]")
    np.testing.assert_allclose(p["power_w"], b["voltage_v"] * b["current_a"])


def test_streams_come_back_bit_for_bit_through_the_store_and_duckdb(tmp_path: Path) -> None:
    log = make_log(tmp_path / "logs", "bits", n=5000)
    rng = np.random.default_rng(5)
    special = np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 5e-324, -1e308, 1.0 / 3.0])
    values = rng.normal(0.0, 1e3, 5000)
    values[: special.size] = special
    values[4000:4100] = 7.25  # a constant stretch
    t = np.arange(5000, dtype=np.float64) * 0.02
    odd = Stream(
        "kinematics",
        t,
        {"beta_deg": values, "flag": (values > 0).astype(np.float64)},
        log.streams["attitude"].provenance,
    )
    store = Store(tmp_path / "s")
    fid = store.put(log, vehicle="quad1", summary=summary_for(log, "m"), extra_streams={"kinematics": odd})
    back = store.load_stream(fid, "kinematics")
    assert back.t_s.tobytes() == t.tobytes()
    assert back["beta_deg"].tobytes() == values.tobytes()  # NaN, infinities, -0.0 and subnormals included
    assert back["flag"].tobytes() == odd["flag"].tobytes()
    folder = tmp_path / "s" / "flights" / store.flights()[0]["directory"]
    with duckdb.connect() as con:
        rows = con.execute(
            f"SELECT t_s, beta_deg FROM read_parquet('{folder / 'kinematics.parquet'}')"
        ).fetchall()
    got = np.array([r[1] for r in rows], dtype=np.float64)
    assert np.array_equal([r[0] for r in rows], t) and np.array_equal(got, values, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(values))


# ---------------------------------------------------------------------- replacement and sweeping


def test_a_durable_store_writes_the_same_flight(tmp_path: Path) -> None:
    fid = put_flight(tmp_path / "s", "a", "v1", durable=True)
    fid2 = put_flight(tmp_path / "s", "a", "v2", durable=True)
    assert fid == fid2 and check_consistent(tmp_path / "s", swept=True)[fid]["marker"] == "v2"


def test_replacing_a_flight_keeps_one_row_and_one_folder(tmp_path: Path) -> None:
    root = tmp_path / "s"
    fid = put_flight(root, "a", "old", n_phases=4)
    first = check_consistent(root, swept=True)[fid]["directory"]
    assert put_flight(root, "a", "new", n_phases=2, extra=True) == fid
    state = check_consistent(root, swept=True)
    assert state[fid]["marker"] == "new" and state[fid]["directory"] != first
    assert not (root / "flights" / first).exists()
    assert len(Store(root).phases(fid)) == 2 and "power" in Store(root).stream_names(fid)


def test_leftovers_of_killed_writes_are_swept_by_the_next_write(tmp_path: Path) -> None:
    root = tmp_path / "s"
    fid = put_flight(root, "a", "v1")
    flights = root / "flights"
    for junk in (".tmp-x.123", ".old-y-abc", "0123456789abcdef-quad9.deadbeef"):
        (flights / junk).mkdir()
        (flights / junk / "battery@0.parquet").write_bytes(b"half")
    (flights / "notes.txt").write_text("a user's file is not a flight folder")
    put_flight(root, "b", "v1")
    names = {p.name for p in flights.iterdir()}
    assert names == {d["directory"] for d in check_consistent(root).values()} | {"notes.txt"}
    assert fid in check_consistent(root)
    (flights / ".tmp-z").mkdir()
    assert Store(root).sweep() == [".tmp-z"]


# ---------------------------------------------------------------------- errors


def test_flight_folders_without_their_catalog_are_never_swept(tmp_path: Path) -> None:
    root = tmp_path / "s"
    put_flight(root, "a", "v1")
    (root / "catalog.duckdb").unlink()
    before = sorted(p.name for p in (root / "flights").iterdir())
    with pytest.raises(StoreError, match=r"catalog is missing or empty but .* holds 1 stored flight"):
        put_flight(root, "b", "v1")
    with pytest.raises(StoreError, match=r"restore catalog\.duckdb"):
        Store(root).sweep()
    assert sorted(p.name for p in (root / "flights").iterdir()) == before
    assert Store(root).flights() == []


def test_bad_mode_and_phase_are_config_errors(tmp_path: Path) -> None:
    log = make_log(tmp_path / "logs", "a")
    with pytest.raises(ConfigError, match="unknown flight mode 'spinning'"):
        Store(tmp_path / "s").put(log, vehicle="q", summary={}, mode="spinning")
    assert not (tmp_path / "s" / "flights").exists() or not any((tmp_path / "s" / "flights").iterdir())


def test_unknown_flight_and_stream_are_store_errors(tmp_path: Path) -> None:
    fid = put_flight(tmp_path / "s", "a", "v1")
    store = Store(tmp_path / "s")
    with pytest.raises(StoreError, match="flight nope is not in the store"):
        store.load_stream("nope", "battery[0]")
    with pytest.raises(StoreError, match="no stream 'gps' stored"):
        store.load_stream(fid, "gps")


def test_a_file_that_is_not_a_catalog_is_a_store_error(tmp_path: Path) -> None:
    root = tmp_path / "s"
    root.mkdir()
    (root / "catalog.duckdb").write_bytes(b"this is not duckdb" * 100)
    with pytest.raises(StoreError, match=r"catalog\.duckdb: the catalog cannot be opened"):
        Store(root).flights()


def test_a_newer_schema_is_refused(tmp_path: Path) -> None:
    put_flight(tmp_path / "s", "a", "v1")
    con = duckdb.connect(str(tmp_path / "s" / "catalog.duckdb"))
    con.execute("INSERT INTO schema_version VALUES (99, now(), 'future')")
    con.close()
    with pytest.raises(StoreError, match=r"schema version 99, newer than .* upgrade rotequil-logs"):
        Store(tmp_path / "s").flights()
    with pytest.raises(StoreError, match="schema version 99"):
        put_flight(tmp_path / "s", "b", "v1")


def test_a_held_write_lock_times_out_with_a_sentence(tmp_path: Path) -> None:
    root = tmp_path / "s"
    put_flight(root, "a", "v1")
    with (root / "write.lock").open("a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        with pytest.raises(StoreError, match=r"write\.lock: another process has held this store's lock"):
            put_flight(root, "b", "v1", lock_timeout_s=0.2)
        assert len(Store(root).flights()) == 1  # readers are not blocked by the write lock
    put_flight(root, "b", "v1")
    assert len(Store(root).flights()) == 2


def test_a_writer_waits_for_the_lock_instead_of_failing(tmp_path: Path) -> None:
    root = tmp_path / "s"
    put_flight(root, "a", "v1")
    with (root / "write.lock").open("a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        done: list[str] = []
        worker = threading.Thread(target=lambda: done.append(put_flight(root, "b", "v1")))
        worker.start()
        worker.join(0.3)
        assert worker.is_alive() and not done  # waiting for the lock
    worker.join(30)
    assert len(done) == 1 and len(check_consistent(root, swept=True)) == 2


# ---------------------------------------------------------------------- migration from version 1


def test_migration_opens_the_store_of_the_previous_release(tmp_path: Path) -> None:
    root = v1_copy(tmp_path)
    con = duckdb.connect(str(root / "catalog.duckdb"), read_only=True)
    tables = {r[0] for r in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()}
    assert tables == {"flights"}  # what the previous release wrote
    cur = con.execute("SELECT * FROM flights ORDER BY flight_id")
    v1_cols = [d[0] for d in cur.description]
    before = [dict(zip(v1_cols, r, strict=True)) for r in cur.fetchall()]
    con.close()
    assert len(before) == 2

    store = Store(root)
    after = {r["flight_id"]: r for r in store.flights()}
    assert store.schema_version() == 2
    assert set(after) == {r["flight_id"] for r in before}
    for old in before:
        new = after[old["flight_id"]]
        for col in ("source_path", "sha256", "format", "vehicle", "start_utc", "duration_s", "ingested_utc"):
            assert new[col] == old[col], col
        assert json.loads(new["summary"]) == json.loads(old["summary"])
        assert json.loads(new["tags"]) == json.loads(old["tags"])
        battery = json.loads(old["summary"])["battery"]
        assert new["power_mean_w"] == battery["power_mean_w"] and new["energy_wh"] == battery["energy_wh"]
        (src,) = store.sources(old["flight_id"])
        assert (src.path, src.sha256, src.offset_s, src.role) == (
            old["source_path"],
            old["sha256"],
            0.0,
            "vehicle",
        )
        assert store.phases(old["flight_id"]) == [] and store.windows(old["flight_id"]) == []
        stream = store.load_stream(old["flight_id"], "battery[0]")
        assert len(stream) > 100
    cals = {c["flight_id"]: c for c in store.calibrations()}
    quad1 = cals["bbb3483d8bf9fdde-quad1"]
    assert quad1["record_path"] == "calibration/quad1.json" and quad1["identity"] is False
    assert quad1["slope"] == json.loads(after["bbb3483d8bf9fdde-quad1"]["summary"])["calibration"]["slope"]
    assert cals["0b4b8379cb889b41-quad2"]["identity"] is True

    con = duckdb.connect(str(root / "catalog.duckdb"), read_only=True)
    tables = {r[0] for r in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()}
    versions = [r[0] for r in con.execute("SELECT version FROM schema_version ORDER BY version").fetchall()]
    con.close()
    assert tables == {"schema_version", "flights", "sources", "calibrations", "phases", "windows"}
    assert versions == [1, 2]

    # the migrated store takes new flights and keeps the old ones
    put_flight(root, "new", "v1")
    assert len(Store(root).flights()) == 3
    assert {p.name for p in (root / "flights").iterdir()} >= {r["flight_id"] for r in before}


def test_migration_puts_back_a_flight_that_version_1_left_between_its_renames(tmp_path: Path) -> None:
    root = v1_copy(tmp_path)
    fid = "bbb3483d8bf9fdde-quad1"
    # version 1 replacing a flight: final -> .old-*, (killed here) .tmp-* -> final, rm .old-*
    (root / "flights" / fid).rename(root / "flights" / f".old-{fid}-1a2b3c4d")
    (root / "flights" / f".tmp-{fid}-xyz").mkdir()
    store = Store(root)
    assert len(store.load_stream(fid, "battery[0]")) == 256
    assert not (root / "flights" / f".old-{fid}-1a2b3c4d").exists()
    put_flight(root, "new", "v1")
    assert not (root / "flights" / f".tmp-{fid}-xyz").exists()
    con = duckdb.connect(str(root / "catalog.duckdb"), read_only=True)
    note = con.execute("SELECT note FROM schema_version WHERE version = 2").fetchone()
    con.close()
    assert note is not None and f"previous version restored for {fid}" in note[0]


def test_migration_drops_a_row_whose_folder_is_gone(tmp_path: Path) -> None:
    root = v1_copy(tmp_path)
    shutil.rmtree(root / "flights" / "0b4b8379cb889b41-quad2")
    assert [r["flight_id"] for r in Store(root).flights()] == ["bbb3483d8bf9fdde-quad1"]


def test_bulk_readers_and_query_match_the_per_flight_readers(tmp_path: Path) -> None:
    root = tmp_path / "s"
    fa = put_flight(root, "a", "v1", n_phases=3)
    fb = put_flight(root, "b", "v1", n_phases=1)
    store = Store(root)
    assert store.phases_by_flight() == {fa: store.phases(fa), fb: store.phases(fb)}
    assert store.windows_by_flight() == {fa: store.windows(fa), fb: store.windows(fb)}
    assert len(store.phases(fa)) == 3 and len(store.windows(fb)) == 1
    rows = store.query(
        "SELECT f.flight_id, count(*) AS n FROM windows w JOIN flights f USING (flight_id) "
        "WHERE f.vehicle = ? GROUP BY ALL ORDER BY n",
        ["quad1"],
    )
    assert rows == [{"flight_id": fb, "n": 1}, {"flight_id": fa, "n": 3}]


def test_a_reader_follows_a_replacement_made_by_another_store_object(tmp_path: Path) -> None:
    root = tmp_path / "s"
    fid = put_flight(root, "a", "old")
    reader = Store(root)
    assert reader.stream_names(fid) == ["attitude", "battery[0]"]  # the reader now knows the old folder
    put_flight(root, "a", "new", extra=True)  # another writer replaces it; the old folder is deleted
    assert reader.load_flight(fid)["tags"] == {"version": "new"}
    assert len(reader.load_stream(fid, "power")) == 200
    with pytest.raises(StoreError, match="no stream 'gps' stored"):
        reader.load_stream(fid, "gps")


def test_a_folder_deleted_by_hand_is_a_store_error(tmp_path: Path) -> None:
    root = tmp_path / "s"
    fid = put_flight(root, "a", "v1")
    (directory,) = [d["directory"] for d in check_consistent(root).values()]
    shutil.rmtree(root / "flights" / directory)
    with pytest.raises(StoreError, match=f"missing from flight {fid}.*ingest the flight again"):
        Store(root).load_stream(fid, "battery[0]")


def test_a_reading_block_answers_like_single_reads_and_holds_writers_back(tmp_path: Path) -> None:
    root = tmp_path / "s"
    fa = put_flight(root, "a", "v1", n_phases=3)
    fb = put_flight(root, "b", "v1")
    single = Store(root)
    expected = (
        single.flights(),
        single.windows(fa),
        single.phases(fb),
        single.sources(fa),
        single.calibrations(),
    )
    with Store(root).reading() as store:
        got = (store.flights(), store.windows(fa), store.phases(fb), store.sources(fa), store.calibrations())
        assert len(store.load_stream(fb, "attitude")) == 200
        with pytest.raises(StoreError, match=r"catalog\.lock: another process has held"):
            put_flight(root, "c", "v1", lock_timeout_s=0.2)  # the commit waits for the block
    assert got == expected
    put_flight(root, "c", "v1")
    assert len(Store(root).flights()) == 3


def test_writing_a_flight_does_not_import_pandas(tmp_path: Path) -> None:
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(
        f"""
        import sys
        from pathlib import Path
        sys.path.insert(0, {str(Path(__file__).resolve().parents[1])!r})
        from tests.test_store import put_flight
        put_flight(Path({str(tmp_path / "s")!r}), "a", "v1", extra=True)
        print("pandas" in sys.modules)
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.strip() == "False"  # pandas costs 0.3-0.5 s to import; the write path needs none of it
