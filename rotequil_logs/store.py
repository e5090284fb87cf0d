"""The result store: Parquet per stream per flight, and an embedded DuckDB catalog.

Layout of a store directory (default ``.rotequil/`` under the working directory)::

    catalog.duckdb                       the catalog (tables below); the commit point
    write.lock                           flock: one writer at a time
    catalog.lock                         flock: the writer's catalog transaction vs readers
    flights/<flight_id>.<version>/flight.json        summary, sources, calibration, phases,
                                                     windows, metadata, parameters, messages
    flights/<flight_id>.<version>/<stream>.parquet   t_s + columns, provenance in the schema metadata
                                                     (source, sha256, topic, fields; origin
                                                     where the mapping gives one)

(``<version>`` is a random token; a store migrated from version 1 keeps its
folders named ``<flight_id>``. ``flights.directory`` names the folder.)

Catalog tables (schema version :data:`SCHEMA_VERSION`):

``schema_version``
    One row per schema version the store went through (``max(version)`` is current).
``flights``
    One row per vehicle and flight, keyed by ``flight_id`` (SHA-256 of the
    primary source and the vehicle name); ``directory`` names the flight's
    folder under ``flights/``; typed battery means beside the JSON summary.
``sources``
    Every input file of a flight (:class:`~rotequil_logs.results.SourceInfo`).
``calibrations``
    The calibration applied to each flight.
``phases``
    :class:`~rotequil_logs.results.Phase` rows, ``idx`` in time order.
``windows``
    :class:`~rotequil_logs.results.Window` rows, ``power_ci95_w`` as
    ``power_ci95_lo_w``/``power_ci95_hi_w``.

Child tables carry ``flight_id`` and ``idx`` without index constraints (each
index adds to the checkpoint of every commit); every write replaces all of a
flight's rows in one transaction, so ``(flight_id, idx)`` is unique by
construction.

How a write commits (:meth:`Store.put`, :meth:`Store.put_many`): under
``write.lock`` each flight is written into ``flights/.tmp-<directory>/`` and
renamed to a directory name no other version ever had; then one DuckDB
transaction replaces the rows of every flight of the batch in every table,
pointing ``flights.directory`` at the new folders. That transaction is the
commit point (DuckDB syncs its write-ahead log there; the catalog is opened,
committed and checkpointed once per batch, which is most of a write's cost).
Only after it are the superseded folders deleted, and every folder the catalog
does not reference (a killed write's leftovers, ``.tmp-*``, ``.old-*``) is
swept away. A process killed at any moment therefore leaves each flight fully
present (row and complete folder) or absent, and a replaced flight in its old
or its new version; a batch lands whole or not at all. The flight folders are
not fsynced unless ``durable`` (a killed process loses nothing the kernel has;
a power cut is what ``durable`` is for). A new
catalog is built under a temporary name and renamed into place; a missing
catalog beside stored flights is an error, never a reason to sweep them.

Readers open the catalog read-only under a shared ``catalog.lock``, so they
wait for a writer's transaction (milliseconds) instead of failing on DuckDB's
own file lock; a connection refused because some other program holds the
catalog is retried until ``lock_timeout_s``. A store written by the first
release (schema version 1: one ``flights`` table) is migrated in place the
first time it is opened. Nothing is ever written next to a source log.

A :class:`Store` object may be used from one thread at a time; separate
objects (and processes) may share a store directory.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import fcntl
import json
import math
import os
import shutil
import time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal, get_args

import numpy as np

from .errors import StoreError
from .results import Phase, SourceInfo, Window
from .streams import FlightLog, Provenance, Stream
from .vocab import check_mode, check_phase

__all__ = [
    "DEFAULT_STORE",
    "PUT_STEPS",
    "SCHEMA_VERSION",
    "EncodedStream",
    "FlightWrite",
    "PutStep",
    "Store",
    "flight_id_for",
]

#: Default store directory, relative to the working directory.
DEFAULT_STORE = Path(".rotequil")

#: Schema version this code writes. 1: the single ``flights`` table of the first release.
SCHEMA_VERSION = 2

#: The named steps of :meth:`Store.put`, in order, as passed to ``fault_hook``. A batch
#: (:meth:`Store.put_many`) passes the folder steps once per flight and the others once.
PutStep = Literal[
    "locked",  # the write lock is held, nothing written yet
    "stream_written",  # after each Parquet file in the temporary folder
    "flight_json_written",  # the temporary folder is complete
    "renamed",  # the folder has its final, unique name; the catalog does not know it
    "catalog_open",  # the catalog is connected (and migrated), no transaction yet
    "rows_deleted",  # inside the transaction: the flights' old rows deleted
    "rows_inserted",  # inside the transaction: the new rows inserted, not committed
    "committed",  # the catalog points at the new folders; the old ones still exist
    "old_removed",  # the superseded folders are gone
    "swept",  # unreferenced folders are gone; the write lock is about to be released
]
PUT_STEPS: tuple[PutStep, ...] = get_args(PutStep)

_TMP_PREFIX = ".tmp-"

_TABLES: dict[str, str] = {
    "schema_version": """
CREATE TABLE schema_version (
    version     INTEGER NOT NULL,
    applied_utc TIMESTAMPTZ NOT NULL,
    note        VARCHAR
)""",
    "flights": """
CREATE TABLE flights (
    flight_id         VARCHAR PRIMARY KEY,
    name              VARCHAR,
    vehicle           VARCHAR NOT NULL,
    mode              VARCHAR,          -- static | rotating | NULL
    beta_ref_deg      DOUBLE,
    source_path       VARCHAR NOT NULL, -- the primary source, resolved
    sha256            VARCHAR NOT NULL, -- of the primary source
    format            VARCHAR NOT NULL,
    start_utc         TIMESTAMPTZ,
    duration_s        DOUBLE,
    tags              JSON,
    ingested_utc      TIMESTAMPTZ NOT NULL,
    n_streams         INTEGER,
    directory         VARCHAR NOT NULL, -- folder under flights/
    voltage_mean_v    DOUBLE,
    current_mean_a    DOUBLE,
    power_mean_w      DOUBLE,
    power_prop_mean_w DOUBLE,
    energy_wh         DOUBLE,
    summary           JSON              -- the ingest --json entry of this flight
)""",
    "sources": """
CREATE TABLE sources (
    flight_id VARCHAR NOT NULL,
    idx       INTEGER NOT NULL,
    path      VARCHAR NOT NULL,
    format    VARCHAR NOT NULL,
    sha256    VARCHAR NOT NULL,
    offset_s  DOUBLE NOT NULL,  -- flight t_s = source t_s + offset_s
    role      VARCHAR NOT NULL
)""",
    "calibrations": """
CREATE TABLE calibrations (
    flight_id     VARCHAR NOT NULL,
    vehicle       VARCHAR,
    record_path   VARCHAR,
    record_sha256 VARCHAR,
    slope         DOUBLE,
    offset_a      DOUBLE,
    idle_power_w  DOUBLE,
    identity      BOOLEAN NOT NULL,
    forced        BOOLEAN NOT NULL,
    warnings      JSON
)""",
    "phases": """
CREATE TABLE phases (
    flight_id VARCHAR NOT NULL,
    idx       INTEGER NOT NULL,
    name      VARCHAR NOT NULL,
    start_s   DOUBLE NOT NULL,
    end_s     DOUBLE NOT NULL
)""",
    "windows": """
CREATE TABLE windows (
    flight_id               VARCHAR NOT NULL,
    idx                     INTEGER NOT NULL,
    phase                   VARCHAR NOT NULL,
    start_s                 DOUBLE NOT NULL,
    end_s                   DOUBLE NOT NULL,
    power_source            VARCHAR NOT NULL,
    power_mean_w            DOUBLE,
    power_std_w             DOUBLE,
    power_min_w             DOUBLE,
    power_max_w             DOUBLE,
    power_ci95_lo_w         DOUBLE,
    power_ci95_hi_w         DOUBLE,
    n_eff                   DOUBLE,
    ci_method               VARCHAR NOT NULL,
    electrical_power_mean_w DOUBLE,
    voltage_mean_v          DOUBLE,
    current_mean_a          DOUBLE,
    energy_j                DOUBLE,
    covered_s               DOUBLE NOT NULL,
    omega_mean_rad_s        DOUBLE,
    beta_mean_deg           DOUBLE,
    beta_source             VARCHAR NOT NULL,
    tilt_mean_deg           DOUBLE,
    model_power_w           DOUBLE,
    measured_over_model     DOUBLE,
    warnings                JSON
)""",
}

_FLIGHT_COLUMNS = (
    "flight_id",
    "name",
    "vehicle",
    "mode",
    "beta_ref_deg",
    "source_path",
    "sha256",
    "format",
    "start_utc",
    "duration_s",
    "tags",
    "ingested_utc",
    "n_streams",
    "directory",
    "voltage_mean_v",
    "current_mean_a",
    "power_mean_w",
    "power_prop_mean_w",
    "energy_wh",
    "summary",
)
#: Typed copies of ``summary["battery"][key]`` in the flights table.
_BATTERY_COLUMNS = ("voltage_mean_v", "current_mean_a", "power_mean_w", "power_prop_mean_w", "energy_wh")
_WINDOW_FIELDS = tuple(f.name for f in dataclasses.fields(Window))
_WINDOW_COLUMNS = (
    "flight_id",
    "idx",
    *(
        c
        for f in _WINDOW_FIELDS
        for c in (("power_ci95_lo_w", "power_ci95_hi_w") if f == "power_ci95_w" else (f,))
    ),
)
_SOURCE_COLUMNS = ("flight_id", "idx", "path", "format", "sha256", "offset_s", "role")
_PHASE_COLUMNS = ("flight_id", "idx", "name", "start_s", "end_s")
_CALIBRATION_COLUMNS = (
    "flight_id",
    "vehicle",
    "record_path",
    "record_sha256",
    "slope",
    "offset_a",
    "idle_power_w",
    "identity",
    "forced",
    "warnings",
)


@dataclasses.dataclass(frozen=True, slots=True)
class EncodedStream:
    """A stream already encoded as the bytes of the Parquet file :meth:`Store.put` would write for it.

    Made by :meth:`encode` wherever the stream is (a worker process), so the
    one process writing the store only copies bytes into the flight's folder;
    the commit is :meth:`Store.put`'s, unchanged.

    Attributes
    ----------
    name : str
        The stream's name.
    parquet : bytes
        The file's bytes.
    """

    name: str
    parquet: bytes

    @classmethod
    def encode(cls, stream: Stream) -> EncodedStream:
        """``stream`` as its Parquet file's bytes: :func:`_write_parquet` into memory instead of a file."""
        import pyarrow as pa

        sink = pa.BufferOutputStream()
        _write_parquet(sink, stream)  # pyarrow writes to an output stream as to a path
        return cls(stream.name, sink.getvalue().to_pybytes())


@dataclasses.dataclass(frozen=True, slots=True)
class FlightWrite:
    """One flight to store: what :meth:`Store.put` takes, as a value for :meth:`Store.put_many`.

    Attributes
    ----------
    log : FlightLog
        The canonical log; its ``sha256`` is the primary source's.
    vehicle : str
        Vehicle name.
    summary : Mapping
        The flight's JSON summary (as ``ingest --json`` prints it); the
        typed battery columns are taken from ``summary["battery"]``.
    tags : Mapping, optional
        Free ``key=value`` tags.
    extra_streams : Mapping, optional
        Derived streams to store beside the log's own (calibrated power...);
        an :class:`EncodedStream` (made by a worker) replaces the log's
        stream of its name and is written as it is.
    name : str, optional
        Flight name (a pipeline's ``[[flights]] name``).
    mode : {"static", "rotating"}, optional
        Flight mode.
    beta_ref_deg : float, optional
        Reference tether angle, deg.
    sources : sequence of SourceInfo
        Every input file, primary first; by default (empty) the log itself.
    calibration : Mapping, optional
        The calibration applied: ``record`` (path or None), ``vehicle``,
        ``slope``, ``offset_a`` (A), ``idle_power_w`` (W), ``identity``,
        and optionally ``forced``, ``warnings``, ``record_sha256`` (computed
        from the record file when absent). By default ``summary["calibration"]``.
    phases : sequence of Phase
        The flight's phases, in time order.
    windows : sequence of Window
        The flight's windows.
    """

    log: FlightLog
    vehicle: str
    summary: Mapping[str, Any]
    tags: Mapping[str, str] | None = None
    extra_streams: Mapping[str, Stream | EncodedStream] | None = None
    name: str | None = None
    mode: str | None = None
    beta_ref_deg: float | None = None
    sources: Sequence[SourceInfo] = ()
    calibration: Mapping[str, Any] | None = None
    phases: Sequence[Phase] = ()
    windows: Sequence[Window] = ()


@dataclasses.dataclass(frozen=True, slots=True)
class _Pending:
    """A flight ready to be written: its folder's content and its catalog rows."""

    fid: str
    directory: str
    streams: tuple[Stream | EncodedStream, ...]
    doc_text: str
    flight_row: Mapping[str, Any]
    sources: tuple[SourceInfo, ...]
    cal_row: Sequence[Any] | None
    phases: tuple[Phase, ...]
    windows: tuple[Window, ...]


def flight_id_for(sha256: str, vehicle: str) -> str:
    """Stable id of a (source, vehicle) pair: ``<sha256[:16]>-<vehicle>``."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in vehicle)
    return f"{sha256[:16]}-{safe}"


def _stream_file(name: str) -> str:
    return name.replace("[", "@").replace("]", "") + ".parquet"


def _insert_sql(table: str, columns: Sequence[str], n_rows: int = 1) -> str:
    one = f"({', '.join('?' * len(columns))})"
    return f"INSERT INTO {table} ({', '.join(columns)}) VALUES {', '.join([one] * n_rows)}"


def _insert_rows(con: Any, table: str, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """Insert rows with multi-row ``VALUES`` statements (DuckDB's ``executemany`` costs ms per row)."""
    chunk = 256
    for k in range(0, len(rows), chunk):
        part = rows[k : k + chunk]
        con.execute(_insert_sql(table, columns, len(part)), [v for row in part for v in row])


def _column_types(table: str) -> dict[str, str]:
    """Column name -> DuckDB type of one of :data:`_TABLES`, from its ``CREATE TABLE`` text."""
    body = _TABLES[table].split("(", 1)[1].rsplit(")", 1)[0]
    return {(w := line.split())[0]: w[1].rstrip(",") for line in body.splitlines() if line.strip()}


def _insert_columns(con: Any, table: str, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """Insert many rows through numpy columns that DuckDB scans in one statement.

    Binding thousands of parameters costs DuckDB about 0.4 ms per row of the windows table;
    a scan of numpy arrays takes a few ms for all of them. DOUBLE columns travel as float64
    with NaN for NULL (the rows hold finite floats or None, :func:`_num`), turned back into
    NULL by the ``SELECT``; text and JSON columns as object arrays (None is NULL).
    """
    if not rows:
        return
    types = _column_types(table)
    data: dict[str, Any] = {}
    select = []
    for j, c in enumerate(columns):
        values = [r[j] for r in rows]
        kind = types[c]
        if kind == "DOUBLE":
            data[c] = np.array([np.nan if v is None else v for v in values], dtype=np.float64)
            select.append(f"CASE WHEN isnan({c}) THEN NULL ELSE {c} END")
        elif kind in ("INTEGER", "BIGINT"):
            data[c] = np.array(values, dtype=np.int64)
            select.append(c)
        else:
            data[c] = np.array(values, dtype=object)
            select.append(c)
    view = f"_rows_{table}"
    con.register(view, data)
    try:
        con.execute(f"INSERT INTO {table} ({', '.join(columns)}) SELECT {', '.join(select)} FROM {view}")
    finally:
        con.unregister(view)


class Store:
    """A result store rooted at a directory.

    Parameters
    ----------
    root : path-like
        Store directory; created on first write.
    lock_timeout_s : float
        How long a writer waits for another writer, and anyone waits for the
        catalog, before giving up with a :class:`StoreError`, s.
    durable : bool
        Also survive a power cut or an OS crash: fsync every file and folder
        of a flight before the commit (about 40 ms per flight here). Without
        it a write is safe against the process being killed at any moment;
        DuckDB's commit itself is always synced.
    fault_hook : callable, optional
        Called with each :data:`PutStep` name as :meth:`put` reaches it (tests
        kill the process there to check that every step is crash-safe).

    Examples
    --------
    >>> import tempfile
    >>> store = Store(tempfile.mkdtemp())
    >>> store.flights()
    []
    """

    def __init__(
        self,
        root: str | os.PathLike[str] = DEFAULT_STORE,
        *,
        lock_timeout_s: float = 120.0,
        durable: bool = False,
        fault_hook: Callable[[str], None] | None = None,
    ) -> None:
        self.root = Path(root)
        self.lock_timeout_s = lock_timeout_s
        self.durable = durable
        self._fault_hook = fault_hook
        self._dirs: dict[str, str] = {}  # flight_id -> folder, as last read from the catalog
        self._session: Any = None  # the connection of a reading() block

    # ------------------------------------------------------------------ paths and locks

    @property
    def catalog_path(self) -> Path:
        """The DuckDB catalog file."""
        return self.root / "catalog.duckdb"

    @property
    def flights_dir(self) -> Path:
        """The folder holding one sub-folder per stored flight version."""
        return self.root / "flights"

    def _step(self, name: PutStep) -> None:
        if self._fault_hook is not None:
            self._fault_hook(name)

    @contextlib.contextmanager
    def _flock(self, name: str, *, exclusive: bool) -> Iterator[None]:
        """Hold ``flock`` on ``root/name`` (created if possible), waiting up to ``lock_timeout_s``."""
        path = self.root / name
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as err:
            try:  # a store the user may read but not write: lock the existing file read-only
                fd = os.open(path, os.O_RDONLY)
            except OSError:
                if exclusive:
                    raise StoreError(
                        f"{path}: cannot create the store's lock file ({err.strerror}); "
                        "check that the --store directory is writable."
                    ) from err
                fd = -1  # no lock file and no right to create one: rely on DuckDB's lock and retries
        if fd < 0:
            yield
            return
        try:
            mode = (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB
            deadline = time.monotonic() + self.lock_timeout_s
            pause = 0.001
            while True:
                try:
                    fcntl.flock(fd, mode)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise StoreError(
                            f"{path}: another process has held this store's lock for more than "
                            f"{self.lock_timeout_s:.0f} s; wait for it to finish or look for a hung "
                            "rotequil-logs process."
                        ) from None
                    time.sleep(pause)
                    pause = min(pause * 2, 0.05)
            yield
        finally:
            os.close(fd)  # closing the descriptor releases the lock

    def _connect(self, *, read_only: bool) -> Any:
        """A DuckDB connection, retried while another program holds the catalog file."""
        import duckdb

        deadline = time.monotonic() + self.lock_timeout_s
        pause = 0.005
        while True:
            try:
                return duckdb.connect(str(self.catalog_path), read_only=read_only)
            except duckdb.IOException as err:
                message = str(err).lower()
                held = "could not set lock" in message or "conflicting lock" in message
                if not held or time.monotonic() > deadline:
                    raise StoreError(
                        f"{self.catalog_path}: the catalog cannot be opened ({_first_line(err)}); "
                        "check the --store directory and that no other program holds it open."
                    ) from err
            except duckdb.Error as err:
                raise StoreError(
                    f"{self.catalog_path}: the catalog cannot be opened ({_first_line(err)}); "
                    "it is not a rotequil-logs catalog or it is damaged."
                ) from err
            time.sleep(pause)
            pause = min(pause * 2, 0.1)

    # ------------------------------------------------------------------ schema

    def _version(self, con: Any) -> int:
        """Schema version of an open catalog (0: empty)."""
        import duckdb

        try:
            (v,) = con.execute("SELECT max(version) FROM schema_version").fetchone()
            return int(v)
        except duckdb.CatalogException:  # no schema_version table: a version-1 or an empty catalog
            tables = {r[0] for r in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()}
            return 1 if "flights" in tables else 0

    def _ensure_schema(self, con: Any) -> None:
        """Create the tables of a new catalog or migrate an old one (inside the caller's locks)."""
        version = self._version(con)
        if version == SCHEMA_VERSION:
            return
        if version > SCHEMA_VERSION:
            raise StoreError(
                f"{self.catalog_path}: the store has schema version {version}, newer than this "
                f"rotequil-logs understands ({SCHEMA_VERSION}); upgrade rotequil-logs."
            )
        if version == 0:
            self._refuse_if_flight_folders()
        con.execute("BEGIN TRANSACTION")
        try:
            if version == 0:
                for ddl in _TABLES.values():
                    con.execute(ddl)
                note = "new store"
            else:
                first = con.execute("SELECT min(ingested_utc) FROM flights").fetchone()[0]
                note = _migrate_v1(con, self.flights_dir)
                con.execute(
                    "INSERT INTO schema_version VALUES (1, ?, 'first release: one flights table')",
                    [first or datetime.now(UTC)],
                )
            con.execute(
                "INSERT INTO schema_version VALUES (?, ?, ?)", [SCHEMA_VERSION, datetime.now(UTC), note]
            )
            con.execute("COMMIT")
        except BaseException:
            con.execute("ROLLBACK")
            raise

    def _refuse_if_flight_folders(self) -> None:
        """A new catalog must not be started over flight folders: the first sweep would delete them."""
        try:
            found = [
                e.name
                for e in os.scandir(self.flights_dir)
                if not e.name.startswith(".") and os.path.exists(os.path.join(e.path, "flight.json"))
            ]
        except FileNotFoundError:
            return
        if found:
            raise StoreError(
                f"{self.catalog_path}: the catalog is missing or empty but {self.flights_dir} holds "
                f"{len(found)} stored flight(s) ({found[0]}...); restore catalog.duckdb, or move the "
                "flights folder away to start a new store."
            )

    def _create_catalog(self) -> None:
        """Create an absent catalog with every table, atomically (under the write lock).

        The catalog is built under a temporary name and renamed into place, so
        a kill leaves either no catalog or a complete one.
        """
        if self.catalog_path.exists():
            return
        import duckdb

        self._refuse_if_flight_folders()
        tmp = self.root / f".catalog-{uuid.uuid4().hex[:12]}.duckdb.tmp"
        try:
            con = duckdb.connect(str(tmp))
            try:
                self._ensure_schema(con)
            finally:
                con.close()
            os.replace(tmp, self.catalog_path)
        except (duckdb.Error, OSError) as err:
            raise StoreError(
                f"{self.catalog_path}: cannot create the catalog ({_first_line(err)}); "
                "check the --store directory."
            ) from err
        finally:
            for leftover in self.root.glob(f"{tmp.name}*"):
                leftover.unlink(missing_ok=True)

    def create(self) -> None:
        """Create the store's folders and an empty catalog where there is none (what the first write does).

        A writer that knows flights are coming calls this early, so that the
        first commit does not wait for it.

        Raises
        ------
        StoreError
            The store cannot be created.
        """
        try:
            self.flights_dir.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise StoreError(
                f"{self.flights_dir}: cannot create the store ({err.strerror}); check the --store directory."
            ) from err
        with self._flock("write.lock", exclusive=True):
            self._create_catalog()

    def migrate(self) -> int:
        """Bring the catalog to :data:`SCHEMA_VERSION` (done by every write and read anyway).

        Returns
        -------
        int
            The schema version of the store afterwards.
        """
        self.root.mkdir(parents=True, exist_ok=True)
        with self._flock("write.lock", exclusive=True), self._flock("catalog.lock", exclusive=True):
            self._create_catalog()
            con = self._connect(read_only=False)
            try:
                self._ensure_schema(con)
                return self._version(con)
            finally:
                con.close()

    # ------------------------------------------------------------------ writing

    def put(
        self,
        log: FlightLog,
        *,
        vehicle: str,
        summary: Mapping[str, Any],
        tags: Mapping[str, str] | None = None,
        extra_streams: Mapping[str, Stream | EncodedStream] | None = None,
        name: str | None = None,
        mode: str | None = None,
        beta_ref_deg: float | None = None,
        sources: Sequence[SourceInfo] = (),
        calibration: Mapping[str, Any] | None = None,
        phases: Sequence[Phase] = (),
        windows: Sequence[Window] = (),
    ) -> str:
        """Store one flight (replacing an earlier ingest of the same source and vehicle).

        The same as :meth:`put_many` of one :class:`FlightWrite` (see it for
        the parameters).

        Returns
        -------
        str
            The flight id.

        Raises
        ------
        StoreError
            The store cannot be written, or another writer holds it past ``lock_timeout_s``.
        ConfigError
            ``mode`` or a phase name is not in the vocabulary.
        """
        write = FlightWrite(
            log,
            vehicle=vehicle,
            summary=summary,
            tags=tags,
            extra_streams=extra_streams,
            name=name,
            mode=mode,
            beta_ref_deg=beta_ref_deg,
            sources=sources,
            calibration=calibration,
            phases=phases,
            windows=windows,
        )
        (fid,) = self.put_many([write])
        return fid

    def put_many(self, writes: Sequence[FlightWrite]) -> list[str]:
        """Store several flights with one catalog transaction (each replacing an earlier ingest of it).

        Every flight's folder is written first, then one DuckDB connection and
        one transaction put all their rows in: the catalog is opened, committed
        and checkpointed once for the batch instead of once per flight. The
        batch is all or nothing (a kill before the commit leaves none of its
        flights; their folders are swept by the next write); each flight stays
        fully present or absent, as with :meth:`put`. A flight given twice
        ends in its last version.

        Parameters
        ----------
        writes : sequence of FlightWrite
            The flights, in order.

        Returns
        -------
        list of str
            The flight ids, in the order of ``writes``.

        Raises
        ------
        StoreError
            The store cannot be written, or another writer holds it past ``lock_timeout_s``.
        ConfigError
            A ``mode`` or a phase name is not in the vocabulary (nothing is written).
        """
        if not writes:
            return []
        pending = [self._pending(w) for w in writes]
        flights = self.flights_dir
        try:
            flights.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise StoreError(
                f"{flights}: cannot create the store ({err.strerror}); check the --store directory."
            ) from err
        with self._flock("write.lock", exclusive=True):
            self._step("locked")
            self._create_catalog()
            written: list[str] = []
            try:
                for p in pending:
                    self._write_folder(p)
                    written.append(p.directory)
            except BaseException:
                for directory in written:  # no catalog row points at them: not part of the store
                    shutil.rmtree(flights / directory, ignore_errors=True)
                raise
            try:
                old, referenced = self._commit(pending)
            except BaseException:
                self._discard_unless_committed([(p.fid, p.directory) for p in pending])
                raise
            self._step("committed")
            for directory in old - referenced:
                shutil.rmtree(flights / directory, ignore_errors=True)
            self._step("old_removed")
            self._sweep(referenced)
            self._step("swept")
        return [p.fid for p in pending]

    def _pending(self, w: FlightWrite) -> _Pending:
        """Everything one flight's write needs, computed before any lock is taken (vocabulary checked)."""
        log = w.log
        fid = flight_id_for(log.sha256, w.vehicle)
        if w.mode is not None:
            check_mode(w.mode)
        for p in w.phases:
            check_phase(p.name)
        streams: dict[str, Stream | EncodedStream] = {**dict(log.streams), **dict(w.extra_streams or {})}
        cal = w.calibration if w.calibration is not None else w.summary.get("calibration")
        srcs = tuple(w.sources) or (SourceInfo(path=str(log.source), format=log.format, sha256=log.sha256),)
        tags_doc = dict(w.tags or {})
        summary_doc = _clean(dict(w.summary))
        cal_row = _calibration_row(fid, cal, w.vehicle) if cal is not None else None
        directory = f"{fid}.{uuid.uuid4().hex[:12]}"
        battery = _battery(summary_doc)
        flight_row = {
            "flight_id": fid,
            "name": w.name,
            "vehicle": w.vehicle,
            "mode": w.mode,
            "beta_ref_deg": _num(w.beta_ref_deg),
            "source_path": str(Path(log.source).resolve()),
            "sha256": log.sha256,
            "format": log.format,
            "start_utc": log.start_utc,
            "duration_s": _num(log.duration_s),
            "tags": json.dumps(tags_doc),
            "ingested_utc": datetime.now(UTC),
            "n_streams": len(streams),
            "directory": directory,
            **{c: _num(battery.get(c)) for c in _BATTERY_COLUMNS},
            "summary": json.dumps(summary_doc, allow_nan=False),
        }
        doc = {
            "flight_id": fid,
            "directory": directory,
            "vehicle": w.vehicle,
            "name": w.name,
            "mode": w.mode,
            "beta_ref_deg": w.beta_ref_deg,
            "tags": tags_doc,
            "summary": summary_doc,
            "source": str(log.source),
            "sha256": log.sha256,
            "format": log.format,
            "start_utc": log.start_utc.isoformat() if log.start_utc else None,
            "duration_s": log.duration_s,
            "sources": [s.to_dict() for s in srcs],
            "calibration": cal,
            "phases": [p.to_dict() for p in w.phases],
            "windows": [x.to_dict() for x in w.windows],
            "metadata": dict(log.metadata),
            "parameters": dict(log.parameters),
            "parameter_changes": [list(c) for c in log.parameter_changes],
            "messages": [{"t_s": m.t_s, "level": m.level, "text": m.text} for m in log.messages],
            "warnings": list(log.warnings),
            "streams": {s.name: _stream_file(s.name) for s in streams.values()},
        }
        # summary_doc is clean already; compact JSON keeps to the json module's C encoder (any
        # indent switches to its pure-Python one: 0.3 s for a log of a few hundred windows)
        doc_text = json.dumps(
            {k: v if k == "summary" else _clean(v) for k, v in doc.items()},
            allow_nan=False,
            separators=(",", ":"),
        )
        return _Pending(
            fid=fid,
            directory=directory,
            streams=tuple(streams.values()),
            doc_text=doc_text,
            flight_row=flight_row,
            sources=srcs,
            cal_row=cal_row,
            phases=tuple(w.phases),
            windows=tuple(w.windows),
        )

    def _write_folder(self, p: _Pending) -> None:
        """Write one flight's folder under a temporary name and rename it to its final, unique one."""
        flights = self.flights_dir
        final = flights / p.directory
        tmp = flights / f"{_TMP_PREFIX}{p.directory}"
        try:
            tmp.mkdir()
            for s in p.streams:
                if isinstance(s, EncodedStream):  # encoded in a worker: its bytes as they are
                    (tmp / _stream_file(s.name)).write_bytes(s.parquet)
                else:
                    _write_parquet(tmp / _stream_file(s.name), s)
                self._step("stream_written")
            (tmp / "flight.json").write_text(p.doc_text, encoding="utf-8")
            if self.durable:
                for f in tmp.iterdir():
                    _fsync(f)
                _fsync(tmp)
            self._step("flight_json_written")
            tmp.rename(final)
            if self.durable:
                _fsync(flights)
            self._step("renamed")
        except OSError as err:
            shutil.rmtree(tmp, ignore_errors=True)
            raise StoreError(
                f"{final}: cannot write the flight ({err.strerror}); check the --store directory."
            ) from err

    def _commit(self, pending: Sequence[_Pending]) -> tuple[set[str], set[str]]:
        """The catalog transaction of a batch; returns the superseded directories and every referenced one."""
        import duckdb

        latest = {p.fid: p for p in pending}  # a flight given twice: its last version
        with self._flock("catalog.lock", exclusive=True):
            con = self._connect(read_only=False)
            committed = False
            try:
                self._ensure_schema(con)
                self._step("catalog_open")
                con.execute("BEGIN TRANSACTION")
                try:
                    dirs = {
                        str(f): str(d)
                        for f, d in con.execute("SELECT flight_id, directory FROM flights").fetchall()
                    }
                    replaced = [fid for fid in latest if fid in dirs]
                    old = {dirs[fid] for fid in replaced}
                    old.update(p.directory for p in pending if latest[p.fid] is not p)
                    if replaced:  # child rows exist only for catalogued flights
                        where = f"flight_id IN ({', '.join('?' * len(replaced))})"
                        for table in ("flights", "sources", "calibrations", "phases", "windows"):
                            con.execute(f"DELETE FROM {table} WHERE {where}", replaced)
                    self._step("rows_deleted")
                    batch = list(latest.values())
                    _insert_rows(
                        con,
                        "flights",
                        _FLIGHT_COLUMNS,
                        [[p.flight_row[c] for c in _FLIGHT_COLUMNS] for p in batch],
                    )
                    _insert_rows(
                        con,
                        "sources",
                        _SOURCE_COLUMNS,
                        [
                            [p.fid, i, _resolved(s.path), s.format, s.sha256, float(s.offset_s), s.role]
                            for p in batch
                            for i, s in enumerate(p.sources)
                        ],
                    )
                    _insert_rows(
                        con,
                        "calibrations",
                        _CALIBRATION_COLUMNS,
                        [list(p.cal_row) for p in batch if p.cal_row is not None],
                    )
                    _insert_columns(
                        con,
                        "phases",
                        _PHASE_COLUMNS,
                        [
                            [p.fid, i, ph.name, float(ph.start_s), float(ph.end_s)]
                            for p in batch
                            for i, ph in enumerate(p.phases)
                        ],
                    )
                    _insert_columns(
                        con,
                        "windows",
                        _WINDOW_COLUMNS,
                        [_window_row(p.fid, i, w) for p in batch for i, w in enumerate(p.windows)],
                    )
                    dirs.update((p.fid, p.directory) for p in batch)
                    referenced = set(dirs.values())
                    self._step("rows_inserted")
                    con.execute("COMMIT")
                    committed = True
                except BaseException:
                    with contextlib.suppress(duckdb.Error):
                        con.execute("ROLLBACK")
                    raise
            except duckdb.Error as err:
                which = ", ".join(latest)
                raise StoreError(
                    f"{self.catalog_path}: the flight(s) {which} cannot be committed ({_first_line(err)})."
                ) from err
            finally:
                if committed:
                    with contextlib.suppress(duckdb.Error):
                        con.close()
                else:
                    con.close()
        return old, referenced

    def _discard_unless_committed(self, written: Sequence[tuple[str, str]]) -> None:
        """After a failed commit: remove each new folder the catalog does not point at.

        ``written`` holds ``(flight_id, directory)`` pairs. When in doubt a
        folder stays; an unreferenced folder is swept by the next write.
        """
        with contextlib.suppress(Exception), self._flock("catalog.lock", exclusive=False):
            con = self._connect(read_only=True)
            try:
                current = {
                    str(f): str(d)
                    for f, d in con.execute("SELECT flight_id, directory FROM flights").fetchall()
                }
            finally:
                con.close()
            for fid, directory in written:
                if current.get(fid) != directory:
                    shutil.rmtree(self.flights_dir / directory, ignore_errors=True)

    def _sweep(self, referenced: set[str]) -> list[str]:
        """Remove every folder under ``flights/`` the catalog does not reference (under the write lock)."""
        removed = []
        for leftover in self.root.glob(".catalog-*.duckdb.tmp*"):  # a killed _create_catalog
            leftover.unlink(missing_ok=True)
        try:
            entries = list(os.scandir(self.flights_dir))
        except FileNotFoundError:
            return []
        for entry in entries:
            if entry.name in referenced or not entry.is_dir(follow_symlinks=False):
                continue
            shutil.rmtree(entry.path, ignore_errors=True)
            removed.append(entry.name)
        return sorted(removed)

    def sweep(self) -> list[str]:
        """Remove leftovers of killed writes: folders under ``flights/`` that no catalog row references.

        :meth:`put` does this after every commit; call it to clean a store
        without writing to it.

        Returns
        -------
        list of str
            Names of the removed folders.
        """
        if not self.catalog_path.exists() and not self.flights_dir.exists():
            return []
        self.root.mkdir(parents=True, exist_ok=True)
        with self._flock("write.lock", exclusive=True):
            self._create_catalog()
            with self._flock("catalog.lock", exclusive=True):
                con = self._connect(read_only=False)
                try:
                    self._ensure_schema(con)
                    referenced = {r[0] for r in con.execute("SELECT directory FROM flights").fetchall()}
                finally:
                    con.close()
            return self._sweep(referenced)

    # ------------------------------------------------------------------ reading

    @contextlib.contextmanager
    def _reader(self) -> Iterator[Any]:
        """A read-only connection at the current schema version (None: absent or empty store).

        Held under a shared ``catalog.lock``; an older store is migrated first
        (which needs write access).
        """
        import duckdb

        if self._session is not None:
            yield self._session
            return
        for attempt in range(2):
            if not self.catalog_path.exists():
                yield None
                return
            with self._flock("catalog.lock", exclusive=False):
                con = self._connect(read_only=True)
                try:
                    try:
                        version = self._version(con)
                    except duckdb.Error as err:
                        raise StoreError(
                            f"{self.catalog_path}: the catalog cannot be read ({_first_line(err)})."
                        ) from err
                    if version in (0, SCHEMA_VERSION):
                        yield con if version else None
                        return
                    if version > SCHEMA_VERSION:
                        self._ensure_schema(con)  # raises the "newer store" error
                finally:
                    con.close()
            if attempt == 0:
                self.migrate()  # an older store: migrate once, then read
        raise StoreError(
            f"{self.catalog_path}: the catalog could not be migrated to version {SCHEMA_VERSION}."
        )

    @contextlib.contextmanager
    def reading(self) -> Iterator[Store]:
        """Serve every read inside the block from one catalog connection.

        Each reader method otherwise opens the catalog for itself (about
        15 ms); a report reading many flights is faster in one block. Writers
        wait until the block ends, so keep it short.

        Examples
        --------
        >>> import tempfile
        >>> with Store(tempfile.mkdtemp()).reading() as store:
        ...     store.flights()
        []
        """
        if self._session is not None:
            yield self
            return
        with self._reader() as con:
            self._session = con
            try:
                yield self
            finally:
                self._session = None

    def _query(self, sql: str, params: Sequence[Any] = ()) -> tuple[list[str], list[tuple[Any, ...]]]:
        """Run one read-only query; an absent catalog gives no rows."""
        import duckdb

        with self._reader() as con:
            if con is None:
                return [], []
            try:
                cur = con.execute(sql, list(params))
                return [d[0] for d in cur.description], cur.fetchall()
            except duckdb.Error as err:
                raise StoreError(
                    f"{self.catalog_path}: the catalog cannot be read ({_first_line(err)})."
                ) from err

    def _rows(self, sql: str, params: Sequence[Any] = ()) -> list[dict[str, Any]]:
        cols, rows = self._query(sql, params)
        return [dict(zip(cols, row, strict=True)) for row in rows]

    def schema_version(self) -> int:
        """The catalog's schema version (0 for an empty or absent store)."""
        _, rows = self._query("SELECT max(version) FROM schema_version")
        return int(rows[0][0]) if rows else 0

    def flights(self) -> list[dict[str, Any]]:
        """Catalog rows of the ``flights`` table, oldest first (empty when nothing was stored).

        JSON columns (``tags``, ``summary``) are JSON text, as DuckDB returns them.
        """
        rows = self._rows("SELECT * FROM flights ORDER BY ingested_utc, flight_id")
        self._dirs.update({r["flight_id"]: r["directory"] for r in rows})
        return rows

    def sources(self, flight_id: str) -> list[SourceInfo]:
        """The input files of one flight, primary first."""
        _, rows = self._query(
            "SELECT path, format, sha256, offset_s, role FROM sources WHERE flight_id = ? ORDER BY idx",
            [flight_id],
        )
        return [SourceInfo(path=r[0], format=r[1], sha256=r[2], offset_s=r[3], role=r[4]) for r in rows]

    def phases(self, flight_id: str) -> list[Phase]:
        """The phases of one flight, in time order."""
        _, rows = self._query(
            "SELECT name, start_s, end_s FROM phases WHERE flight_id = ? ORDER BY idx", [flight_id]
        )
        return [Phase(name=check_phase(r[0]), start_s=r[1], end_s=r[2]) for r in rows]

    def windows(self, flight_id: str) -> list[Window]:
        """The windows of one flight, in stored order."""
        cols, rows = self._query(
            f"SELECT {', '.join(_WINDOW_COLUMNS[2:])} FROM windows WHERE flight_id = ? ORDER BY idx",
            [flight_id],
        )
        return [_window_from_row(dict(zip(cols, r, strict=True))) for r in rows]

    def phases_by_flight(self) -> dict[str, list[Phase]]:
        """Every flight's phases (one catalog read), keyed by flight id."""
        _, rows = self._query("SELECT flight_id, name, start_s, end_s FROM phases ORDER BY flight_id, idx")
        out: dict[str, list[Phase]] = {}
        for r in rows:
            out.setdefault(r[0], []).append(Phase(name=check_phase(r[1]), start_s=r[2], end_s=r[3]))
        return out

    def windows_by_flight(self) -> dict[str, list[Window]]:
        """Every flight's windows (one catalog read), keyed by flight id."""
        cols, rows = self._query(
            f"SELECT flight_id, {', '.join(_WINDOW_COLUMNS[2:])} FROM windows ORDER BY flight_id, idx"
        )
        out: dict[str, list[Window]] = {}
        for r in rows:
            out.setdefault(r[0], []).append(_window_from_row(dict(zip(cols[1:], r[1:], strict=True))))
        return out

    def query(self, sql: str, params: Sequence[Any] = ()) -> list[dict[str, Any]]:
        """Run one read-only SQL query over the catalog (e.g. windows joined with flights).

        Examples
        --------
        >>> import tempfile
        >>> Store(tempfile.mkdtemp()).query("SELECT count(*) AS n FROM flights")
        []
        """
        return self._rows(sql, params)

    def calibrations(self, flight_id: str | None = None) -> list[dict[str, Any]]:
        """Rows of the ``calibrations`` table (one per flight), optionally of one flight.

        ``warnings`` is decoded into a list.
        """
        where, params = ("WHERE flight_id = ?", [flight_id]) if flight_id is not None else ("", [])
        rows = self._rows(f"SELECT * FROM calibrations {where} ORDER BY flight_id", params)
        for r in rows:
            r["warnings"] = json.loads(r["warnings"]) if r["warnings"] is not None else []
        return rows

    def _folder(self, flight_id: str, *, refresh: bool) -> Path:
        """The flight's current folder (from this instance's cache unless ``refresh``)."""
        if refresh or flight_id not in self._dirs:
            _, rows = self._query("SELECT directory FROM flights WHERE flight_id = ?", [flight_id])
            if not rows:
                self._dirs.pop(flight_id, None)
                raise StoreError(f"{self.catalog_path}: flight {flight_id} is not in the store.")
            self._dirs[flight_id] = str(rows[0][0])
        return self.flights_dir / self._dirs[flight_id]

    def _read_in_flight(self, flight_id: str, read: Callable[[Path], Any]) -> Any:
        """``read(folder)`` of the flight's folder, looked up again if a writer replaced it meanwhile."""
        last: FileNotFoundError | None = None
        tried: list[Path] = []
        for attempt in range(4):
            folder = self._folder(flight_id, refresh=attempt > 0)
            if folder in tried:
                break  # the catalog still points here: the file is really missing
            tried.append(folder)
            try:
                return read(folder)
            except FileNotFoundError as err:
                last = err
        if isinstance(last, _NoStreamError):
            raise StoreError(f"{last.filename}: no stream {last.stream!r} stored for flight {flight_id}.")
        raise StoreError(
            f"{last.filename if last else tried[-1]}: missing from flight {flight_id} of store {self.root}; "
            "the store was changed by hand or damaged: ingest the flight again."
        ) from last

    def load_flight(self, flight_id: str) -> dict[str, Any]:
        """The stored ``flight.json`` document of a flight."""

        def read(folder: Path) -> dict[str, Any]:
            path = folder / "flight.json"
            try:
                doc = json.loads(path.read_text(encoding="utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as err:
                raise StoreError(
                    f"{path}: the flight's document is damaged ({err}); the store was changed by hand "
                    "or damaged: run or ingest the flight again."
                ) from err
            if not isinstance(doc, dict):
                raise StoreError(
                    f"{path}: the flight's document is not a JSON object; the store was changed by hand "
                    "or damaged: run or ingest the flight again."
                )
            return doc

        result: dict[str, Any] = self._read_in_flight(flight_id, read)
        return result

    def stream_names(self, flight_id: str) -> list[str]:
        """Names of the streams stored for a flight (``battery[0]``, ``power``...), sorted."""
        return sorted(self.load_flight(flight_id)["streams"])

    def load_stream(self, flight_id: str, name: str) -> Stream:
        """Read one stored stream back.

        Raises
        ------
        StoreError
            The flight or stream is not in the store.
        """

        def read(folder: Path) -> Stream:
            path = folder / _stream_file(name)
            if not path.exists() and (folder / "flight.json").exists():
                raise _NoStreamError(name, str(path))
            return _read_parquet(path, name)

        stream: Stream = self._read_in_flight(flight_id, read)
        return stream


class _NoStreamError(FileNotFoundError):
    """A flight folder without the stream asked for (the folder itself exists)."""

    def __init__(self, stream: str, filename: str) -> None:
        super().__init__(errno.ENOENT, "no such stream", filename)
        self.stream = stream


# ---------------------------------------------------------------------- rows and values


def _first_line(err: BaseException) -> str:
    return str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__


def _num(value: Any) -> float | None:
    """A finite float, or None (NULL) for None, NaN and infinities."""
    if value is None:
        return None
    f = float(value)
    return f if math.isfinite(f) else None


def _clean(obj: Any) -> Any:
    """A JSON-ready copy: numpy scalars as Python numbers, non-finite floats as None, tuples as lists."""
    kind = type(obj)  # the exact built-in types first: ABC isinstance checks cost most of the walk
    if kind is float:
        return obj if math.isfinite(obj) else None
    if kind is str or kind is int or kind is bool or obj is None:
        return obj
    if kind is dict:
        return {str(k): _clean(v) for k, v in obj.items()}
    if kind is list or kind is tuple:
        return [_clean(v) for v in obj]
    if isinstance(obj, Mapping):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_clean(v) for v in obj.tolist()]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, bool | int | str) or obj is None:
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, datetime):
        return obj.isoformat()
    return str(obj)


def _battery(summary: Mapping[str, Any]) -> Mapping[str, Any]:
    """``summary["battery"]`` when it is a mapping, else an empty one."""
    b = summary.get("battery")
    return b if isinstance(b, Mapping) else {}


def _resolved(path: str) -> str:
    """``path`` made absolute (symlinks resolved) so the catalog is valid from any working directory."""
    return str(Path(path).resolve())


def _fsync(path: Path) -> None:
    """Flush a file's or a folder's data and metadata to stable storage."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _file_sha256(path: Path) -> str | None:
    """:func:`~rotequil_logs.ingest.base.file_sha256`, or None when the file cannot be read."""
    from .ingest.base import file_sha256

    try:
        return file_sha256(path)
    except OSError:
        return None


def _calibration_row(fid: str, cal: Mapping[str, Any], vehicle: str) -> list[Any]:
    record = cal.get("record")
    record_path: str | None = None
    sha = cal.get("record_sha256")
    if record is not None:
        path = Path(str(record))
        record_path = str(path.resolve()) if path.exists() else str(path)
        if sha is None and path.is_file():
            sha = _file_sha256(path)
    return [
        fid,
        cal.get("vehicle", vehicle),
        record_path,
        sha,
        _num(cal.get("slope")),
        _num(cal.get("offset_a")),
        _num(cal.get("idle_power_w")),
        bool(cal.get("identity", record is None)),
        bool(cal.get("forced", False)),
        json.dumps(_clean(list(cal.get("warnings", ())))),
    ]


def _window_row(fid: str, idx: int, w: Window) -> list[Any]:
    row: list[Any] = [fid, idx]
    for f in _WINDOW_FIELDS:
        v = getattr(w, f)
        if f == "power_ci95_w":
            row.extend([None, None] if v is None else [_num(v[0]), _num(v[1])])
        elif f == "warnings":
            row.append(json.dumps(list(v)))
        elif isinstance(v, str):
            row.append(v)
        else:
            row.append(_num(v))
    return row


def _window_from_row(r: Mapping[str, Any]) -> Window:
    lo, hi = r["power_ci95_lo_w"], r["power_ci95_hi_w"]
    kwargs: dict[str, Any] = {}
    for f in _WINDOW_FIELDS:
        if f == "power_ci95_w":
            kwargs[f] = None if lo is None or hi is None else (lo, hi)
        elif f == "warnings":
            kwargs[f] = tuple(json.loads(r[f])) if r[f] is not None else ()
        else:
            kwargs[f] = r[f]
    kwargs["phase"] = check_phase(kwargs["phase"])
    return Window(**kwargs)


# ---------------------------------------------------------------------- migration


def _migrate_v1(con: Any, flights_dir: Path) -> str:
    """Rewrite a version-1 catalog (one ``flights`` table) into the current tables, in the caller's transaction.

    Rows are kept; ``sources`` gets each flight's one source and
    ``calibrations`` the calibration recorded in its summary. A version-1
    write killed between its two renames left the row's folder missing and the
    previous version under ``.old-<flight_id>-*``: that folder is put back;
    a row whose folder is gone without trace is dropped (and said so in the note).
    """
    cur = con.execute("SELECT * FROM flights")
    cols = [d[0] for d in cur.description]
    old_rows = [dict(zip(cols, r, strict=True)) for r in cur.fetchall()]
    con.execute("ALTER TABLE flights RENAME TO flights_v1")
    for ddl in _TABLES.values():
        con.execute(ddl)
    restored, dropped = [], []
    for row in old_rows:
        fid = str(row["flight_id"])
        folder = flights_dir / fid
        if not (folder / "flight.json").exists():
            backups = sorted(flights_dir.glob(f".old-{fid}-*"), key=lambda p: p.stat().st_mtime)
            backups = [b for b in backups if (b / "flight.json").exists()]
            if backups:
                if folder.exists():
                    shutil.rmtree(folder)
                backups[-1].rename(folder)
                restored.append(fid)
            else:
                dropped.append(fid)
                continue
        summary = _loads(row.get("summary"))
        summary = summary if isinstance(summary, dict) else {}
        battery = _battery(summary)
        new = {
            "flight_id": fid,
            "name": None,
            "vehicle": row["vehicle"],
            "mode": None,
            "beta_ref_deg": None,
            "source_path": row["source_path"],
            "sha256": row["sha256"],
            "format": row["format"],
            "start_utc": row["start_utc"],
            "duration_s": _num(row["duration_s"]),
            "tags": json.dumps(_clean(_loads(row.get("tags")) or {})),
            "ingested_utc": row["ingested_utc"],
            "n_streams": row["n_streams"],
            "directory": fid,
            **{c: _num(battery.get(c)) for c in _BATTERY_COLUMNS},
            "summary": json.dumps(_clean(summary), allow_nan=False),
        }
        con.execute(_insert_sql("flights", _FLIGHT_COLUMNS), [new[c] for c in _FLIGHT_COLUMNS])
        con.execute(
            _insert_sql("sources", _SOURCE_COLUMNS),
            [fid, 0, row["source_path"], row["format"], row["sha256"], 0.0, "vehicle"],
        )
        cal = summary.get("calibration")
        if isinstance(cal, dict):
            # the path as version 1 recorded it; the record's hash at ingest time is unknown
            con.execute(
                _insert_sql("calibrations", _CALIBRATION_COLUMNS),
                [
                    fid,
                    cal.get("vehicle", row["vehicle"]),
                    cal.get("record"),
                    None,
                    _num(cal.get("slope")),
                    _num(cal.get("offset_a")),
                    _num(cal.get("idle_power_w")),
                    bool(cal.get("identity", cal.get("record") is None)),
                    bool(cal.get("forced", False)),
                    json.dumps(_clean(list(cal.get("warnings", ())))),
                ],
            )
    con.execute("DROP TABLE flights_v1")
    note = f"migrated from version 1: {len(old_rows) - len(dropped)} flights kept"
    if restored:
        note += f", previous version restored for {', '.join(restored)}"
    if dropped:
        note += f", dropped (folder missing): {', '.join(dropped)}"
    return note


def _loads(text: Any) -> Any:
    if text is None:
        return None
    try:
        return json.loads(str(text))
    except ValueError:
        return None


# ---------------------------------------------------------------------- Parquet


def _write_parquet(path: Path, stream: Stream) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = ["t_s", *stream.columns]
    table = pa.Table.from_arrays(
        [_float64_array(pa, stream.t_s), *(_float64_array(pa, v) for v in stream.columns.values())],
        names=names,
    )
    prov = stream.provenance
    provenance: dict[str, Any] = {
        "source": prov.source,
        "sha256": prov.sha256,
        "topic": prov.topic,
        "fields": dict(prov.fields),
    }
    if prov.origin is not None:  # only where a mapping says (files without it read as None)
        provenance["origin"] = prov.origin
    table = table.replace_schema_metadata(
        {
            "rotequil.stream": stream.name,
            "rotequil.provenance": json.dumps(provenance),
            "rotequil.labels": json.dumps(
                {k: {str(i): v for i, v in d.items()} for k, d in stream.labels.items()}
            ),
        }
    )
    pq.write_table(table, path, **_PARQUET_OPTIONS)


#: How stream files are written: zstd at level 1 over byte-stream-split floats (each value's
#: bytes regrouped by significance, which zstd compresses far better: 25 MB instead of 43 MB for
#: the 187 MB of float64 of a 100 MB ULog), and no dictionary pages (float samples are almost all
#: distinct, so building a dictionary was most of the write time and then discarded).
#: DuckDB, pyarrow and parquet-mr 1.12+ (Spark 3.2+) read these files; files written with the
#: earlier options (zstd, dictionary) read the same way.
_PARQUET_OPTIONS: Mapping[str, Any] = MappingProxyType(
    {"compression": "zstd", "compression_level": 1, "use_dictionary": False, "use_byte_stream_split": True}
)


def _float64_array(pa: Any, values: Any) -> Any:
    """A float64 Arrow array over ``values``' own memory (no copy when it is contiguous float64).

    ``pyarrow.array`` would first import pandas to check for a Series (about 0.3 s of every
    ``ingest``); an array over the buffer needs no such check.
    """
    arr = np.ascontiguousarray(values, dtype=np.float64)
    return pa.Array.from_buffers(pa.float64(), arr.size, [None, pa.py_buffer(arr)])


def float64_column(column: Any) -> np.ndarray:
    """An Arrow column as a new float64 array: what ``column.to_numpy().astype(np.float64)`` gives.

    pyarrow's own conversion imports pandas the first time it runs (~0.2 s
    of every ``report``), so a numeric column without nulls is read from
    its data buffer instead; anything else (nulls, booleans, other types)
    goes through pyarrow's conversion. The tests hold the two to the same
    arrays.

    Parameters
    ----------
    column : pyarrow.ChunkedArray or pyarrow.Array

    Returns
    -------
    numpy.ndarray
        float64, writable, not sharing memory with ``column``.
    """
    import pyarrow as pa

    chunks = getattr(column, "chunks", [column])
    parts: list[np.ndarray] = []
    for chunk in chunks:
        numeric = pa.types.is_integer(chunk.type) or pa.types.is_floating(chunk.type)
        if not numeric or chunk.null_count:
            parts.append(np.asarray(chunk.to_numpy(zero_copy_only=False), dtype=np.float64))
            continue
        dt = np.dtype(chunk.type.to_pandas_dtype())  # pyarrow's own numpy type (imports no pandas)
        data = chunk.buffers()[1]
        if data is None or len(chunk) == 0:
            continue
        parts.append(np.frombuffer(data, dtype=dt, count=len(chunk), offset=chunk.offset * dt.itemsize))
    if not parts:
        return np.empty(0, dtype=np.float64)
    joined = parts[0] if len(parts) == 1 else np.concatenate(parts)
    return joined.astype(np.float64)  # a copy, always: the buffers are pyarrow's, read-only


def _read_parquet(path: Path, name: str) -> Stream:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        # the file's reader, not read_table: that goes through pyarrow's dataset layer and a thread
        # pool, ~8 ms a small file against ~0.5 (and 0.2 s to import the layer the first time)
        with pq.ParquetFile(path) as parquet:
            table = parquet.read()
    except FileNotFoundError:
        raise
    except OSError as err:
        if getattr(err, "errno", None) == errno.ENOENT or not path.exists():
            raise FileNotFoundError(errno.ENOENT, "no such file", str(path)) from err
        raise StoreError(f"{path}: the stored stream cannot be read ({_first_line(err)}).") from err
    except pa.ArrowException as err:  # not Parquet (truncated, overwritten): ArrowInvalid, a ValueError
        raise StoreError(
            f"{path}: the stored stream is damaged ({_first_line(err)}); the store was changed by hand "
            "or damaged: run or ingest the flight again."
        ) from err
    try:
        meta = table.schema.metadata or {}
        prov = json.loads(meta.get(b"rotequil.provenance", b"{}"))
        labels = json.loads(meta.get(b"rotequil.labels", b"{}"))
        cols = {c: float64_column(table.column(c)) for c in table.column_names if c != "t_s"}
        return Stream(
            name=name,
            t_s=float64_column(table.column("t_s")),
            columns=cols,
            provenance=Provenance(**prov) if prov else Provenance("", "", ""),
            labels={k: {int(i): v for i, v in d.items()} for k, d in labels.items()},
        )
    except (KeyError, TypeError, ValueError, AttributeError, pa.ArrowException) as err:
        # Parquet, but not a stream this tool wrote: no t_s column, foreign or broken metadata
        raise StoreError(
            f"{path}: the stored stream is damaged ({type(err).__name__}: {_first_line(err)}); the store "
            "was changed by hand or damaged: run or ingest the flight again."
        ) from err
