"""``rotequil-logs ingest LOG...``: read logs into canonical streams and store them."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from ..errors import InputFileError
from ._common import emit_json, err_console, user_errors, warn


def _parse_tags(tags: list[str]) -> dict[str, str]:
    out = {}
    for t in tags:
        key, sep, value = t.partition("=")
        if not sep or not key:
            raise InputFileError(f"--tag {t!r}: a tag is written key=value, e.g. --tag pilot=anna.")
        out[key.strip()] = value.strip()
    return out


@user_errors
def ingest(
    logs: Annotated[list[Path], typer.Argument(help="One or more logs (files or ROS 2 bag directories).")],
    vehicle: Annotated[
        str | None,
        typer.Option("--vehicle", help="Vehicle name (and, for multi-vehicle logs, which one to read)."),
    ] = None,
    store: Annotated[
        Path, typer.Option("--store", help="Result store directory (Parquet + DuckDB catalog).")
    ] = Path(".rotequil"),
    tag: Annotated[
        list[str], typer.Option("--tag", help="Attach key=value to the flights (repeatable).")
    ] = [],  # noqa: B006
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON document on stdout.")] = False,
) -> None:
    """Read each log into canonical streams, summarise it and store it."""
    from rich.table import Table

    from ..flight import flight_summary
    from ..ingest import open_log
    from ..store import Store

    tags = _parse_tags(tag)
    target = Store(store)
    flights: list[dict[str, Any]] = []
    for path in logs:
        log = open_log(path, vehicle=vehicle)
        for w in log.warnings:
            warn(w)
        name = vehicle or log.metadata.get("vehicle") or log.metadata.get("vehicle_uuid") or "unnamed"
        entry = flight_summary(log, vehicle=name)
        entry["flight_id"] = target.put(log, vehicle=name, summary=entry, tags=tags)
        entry["tags"] = tags
        flights.append(entry)

    table = Table(
        "source", "format", "vehicle", "duration s", "V mean", "A mean", title=f"stored in {store}/"
    )
    for f in flights:
        b = f["battery"]
        table.add_row(
            Path(f["source"]).name,
            f["format"],
            f["vehicle"],
            f"{f['duration_s']:.2f}",
            "-" if b["voltage_mean_v"] is None else f"{b['voltage_mean_v']:.3f}",
            "-" if b["current_mean_a"] is None else f"{b['current_mean_a']:.3f}",
        )
    err_console.print(table)
    err_console.print("means are time-weighted; no calibration applied (identity map, zero idle power).")
    if json_out:
        emit_json({"store": str(store), "flights": flights})
