"""The result store: Parquet per stream per flight, and an embedded DuckDB catalog.

Layout of a store directory (default ``.rotequil/`` under the working directory)::

    catalog.duckdb                 one row per ingested flight
    flights/<flight_id>/flight.json    summary, metadata, parameters, messages, warnings
    flights/<flight_id>/<stream>.parquet   t_s + columns, provenance in the schema metadata

A flight is identified by the source's SHA-256 and the vehicle name, so
re-ingesting the same file for the same vehicle replaces its entry. A
flight's directory is built beside the final one and renamed into place; the
catalog row is replaced inside one DuckDB transaction. Nothing is ever
written next to the source log.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import uuid
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from .errors import StoreError
from .streams import FlightLog, Provenance, Stream

__all__ = ["DEFAULT_STORE", "Store", "flight_id_for"]

#: Default store directory, relative to the working directory.
DEFAULT_STORE = Path(".rotequil")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS flights (
    flight_id    VARCHAR PRIMARY KEY,
    source_path  VARCHAR NOT NULL,
    sha256       VARCHAR NOT NULL,
    format       VARCHAR NOT NULL,
    vehicle      VARCHAR NOT NULL,
    start_utc    TIMESTAMPTZ,
    duration_s   DOUBLE,
    tags         VARCHAR,          -- JSON object
    ingested_utc TIMESTAMPTZ NOT NULL,
    n_streams    INTEGER,
    summary      VARCHAR           -- JSON: the ingest --json entry of this flight
)
"""


def flight_id_for(sha256: str, vehicle: str) -> str:
    """Stable id of a (source, vehicle) pair: ``<sha256[:16]>-<vehicle>``."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in vehicle)
    return f"{sha256[:16]}-{safe}"


def _stream_file(name: str) -> str:
    return name.replace("[", "@").replace("]", "") + ".parquet"


class Store:
    """A result store rooted at a directory.

    Parameters
    ----------
    root : path-like
        Store directory; created on first write.
    """

    def __init__(self, root: str | os.PathLike[str] = DEFAULT_STORE) -> None:
        self.root = Path(root)

    @property
    def catalog_path(self) -> Path:
        """The DuckDB catalog file."""
        return self.root / "catalog.duckdb"

    def _connect(self, *, read_only: bool = False) -> Any:
        import duckdb

        try:
            if not read_only:
                self.root.mkdir(parents=True, exist_ok=True)
            con = duckdb.connect(str(self.catalog_path), read_only=read_only)
            if not read_only:
                con.execute(_SCHEMA)
            return con
        except (duckdb.Error, OSError) as err:
            raise StoreError(
                f"{self.catalog_path}: the catalog cannot be opened ({err}); check the --store directory."
            ) from err

    def put(
        self,
        log: FlightLog,
        *,
        vehicle: str,
        summary: Mapping[str, Any],
        tags: Mapping[str, str] | None = None,
        extra_streams: Mapping[str, Stream] | None = None,
    ) -> str:
        """Store one flight (replacing an earlier ingest of the same source and vehicle).

        Parameters
        ----------
        log : FlightLog
            The canonical log.
        vehicle : str
            Vehicle name.
        summary : Mapping
            The flight's JSON summary (as ``ingest --json`` prints it).
        tags : Mapping, optional
            Free ``key=value`` tags.
        extra_streams : Mapping, optional
            Derived streams to store beside the log's own (calibrated power...).

        Returns
        -------
        str
            The flight id.
        """
        fid = flight_id_for(log.sha256, vehicle)
        flights = self.root / "flights"
        final = flights / fid
        try:
            flights.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(dir=flights, prefix=f".tmp-{fid}-"))
            streams = {**dict(log.streams), **dict(extra_streams or {})}
            for s in streams.values():
                _write_parquet(tmp / _stream_file(s.name), s)
            doc = {
                "flight_id": fid,
                "vehicle": vehicle,
                "tags": dict(tags or {}),
                "summary": dict(summary),
                "source": str(log.source),
                "sha256": log.sha256,
                "format": log.format,
                "start_utc": log.start_utc.isoformat() if log.start_utc else None,
                "duration_s": log.duration_s,
                "metadata": dict(log.metadata),
                "parameters": dict(log.parameters),
                "parameter_changes": [list(c) for c in log.parameter_changes],
                "messages": [{"t_s": m.t_s, "level": m.level, "text": m.text} for m in log.messages],
                "warnings": list(log.warnings),
                "streams": {s.name: _stream_file(s.name) for s in streams.values()},
            }
            (tmp / "flight.json").write_text(
                json.dumps(doc, indent=1, default=_json_default), encoding="utf-8"
            )
            old = None
            if final.exists():
                old = flights / f".old-{fid}-{uuid.uuid4().hex[:8]}"
                final.rename(old)
            tmp.rename(final)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        except OSError as err:
            raise StoreError(
                f"{final}: cannot write the flight ({err.strerror}); check the --store directory."
            ) from err

        con = self._connect()
        try:
            con.execute("BEGIN TRANSACTION")
            con.execute("DELETE FROM flights WHERE flight_id = ?", [fid])
            con.execute(
                "INSERT INTO flights VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [
                    fid,
                    str(Path(log.source).resolve()),
                    log.sha256,
                    log.format,
                    vehicle,
                    log.start_utc,
                    log.duration_s,
                    json.dumps(dict(tags or {})),
                    datetime.now(UTC),
                    len(log.streams) + len(extra_streams or {}),
                    json.dumps(dict(summary), default=_json_default),
                ],
            )
            con.execute("COMMIT")
        except Exception:
            con.execute("ROLLBACK")
            raise
        finally:
            con.close()
        return fid

    def flights(self) -> list[dict[str, Any]]:
        """Catalog rows, oldest first (empty when nothing was stored)."""
        if not self.catalog_path.exists():
            return []
        con = self._connect(read_only=True)
        try:
            cur = con.execute("SELECT * FROM flights ORDER BY ingested_utc")
            cols = [d[0] for d in cur.description]
            return [dict(zip(cols, row, strict=True)) for row in cur.fetchall()]
        finally:
            con.close()

    def load_stream(self, flight_id: str, name: str) -> Stream:
        """Read one stored stream back.

        Raises
        ------
        StoreError
            The flight or stream is not in the store.
        """
        import pyarrow.parquet as pq

        path = self.root / "flights" / flight_id / _stream_file(name)
        if not path.exists():
            raise StoreError(f"{path}: no stream {name!r} stored for flight {flight_id}.")
        table = pq.read_table(path)
        meta = table.schema.metadata or {}
        prov = json.loads(meta.get(b"rotequil.provenance", b"{}"))
        labels = json.loads(meta.get(b"rotequil.labels", b"{}"))
        cols = {c: table.column(c).to_numpy().astype(np.float64) for c in table.column_names if c != "t_s"}
        return Stream(
            name=name,
            t_s=table.column("t_s").to_numpy().astype(np.float64),
            columns=cols,
            provenance=Provenance(**prov) if prov else Provenance("", "", ""),
            labels={k: {int(i): v for i, v in d.items()} for k, d in labels.items()},
        )

    def load_flight(self, flight_id: str) -> dict[str, Any]:
        """The stored ``flight.json`` document of a flight."""
        path = self.root / "flights" / flight_id / "flight.json"
        if not path.exists():
            raise StoreError(f"{path}: flight {flight_id} is not in the store.")
        doc: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
        return doc


def _write_parquet(path: Path, stream: Stream) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {"t_s": pa.array(stream.t_s, type=pa.float64())}
    arrays.update({c: pa.array(v, type=pa.float64()) for c, v in stream.columns.items()})
    table = pa.table(arrays)
    prov = stream.provenance
    table = table.replace_schema_metadata(
        {
            "rotequil.stream": stream.name,
            "rotequil.provenance": json.dumps(
                {
                    "source": prov.source,
                    "sha256": prov.sha256,
                    "topic": prov.topic,
                    "fields": dict(prov.fields),
                }
            ),
            "rotequil.labels": json.dumps(
                {k: {str(i): v for i, v in d.items()} for k, d in stream.labels.items()}
            ),
        }
    )
    pq.write_table(table, path, compression="zstd")


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, datetime):
        return obj.isoformat()
    if isinstance(obj, float | int | str):
        return obj
    return str(obj)
