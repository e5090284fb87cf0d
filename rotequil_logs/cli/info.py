"""``rotequil-logs info LOG``: what a log holds and which canonical signals were found."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

import typer

from ._common import emit_json, err_console, user_errors, warn


@user_errors
def info(
    log: Annotated[
        Path, typer.Argument(metavar="LOG", help="A log file (or ROS 2 bag directory).", show_default=False)
    ],
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON document on stdout.")] = False,
    vehicle: Annotated[
        str | None,
        typer.Option(
            "--vehicle", metavar="NAME", help="For logs holding several vehicles or bodies: which one."
        ),
    ] = None,
    mapping: Annotated[
        Path | None,
        typer.Option(
            "--mapping",
            metavar="FILE.toml",
            help="A mapping TOML tried before the packaged one (ROS/MCAP topic patterns).",
        ),
    ] = None,
) -> None:
    """Show a log's format, duration, start time, topics (counts, rates) and canonical signals."""
    from rich.markup import escape
    from rich.table import Table

    from ..ingest import open_log

    flight = open_log(log, vehicle=vehicle, mapping=mapping)
    doc = flight.summary()
    for w in flight.warnings:
        warn(w)

    err_console.print(
        f"[bold]{flight.source}[/bold]  {flight.format}  {flight.duration_s:.3f} s"
        + (f"  start {flight.start_utc.isoformat()}" if flight.start_utc else "  start time unknown"),
        markup=True,
    )
    topics = Table(
        "topic", "type", "count", "rate Hz", title=f"{len(flight.topics)} topics", title_justify="left"
    )
    for t in flight.topics:
        topics.add_row(escape(t.name), t.type, str(t.count), f"{t.rate_hz:.2f}")
    err_console.print(topics)
    streams = Table(
        "stream", "from", "samples", "rate Hz", "signals", title="canonical streams", title_justify="left"
    )
    for s in flight.streams.values():
        streams.add_row(
            escape(s.name),
            escape(s.provenance.topic),
            str(len(s)),
            f"{s.rate_hz:.2f}",
            ", ".join(s.valid_columns()),
        )
    err_console.print(streams)
    _print_details(flight.details)
    if not flight.has_signal("battery", "voltage_v") and not flight.has_signal("battery", "current_a"):
        err_console.print("no battery data in this log (it can still serve as a pose/attitude source).")
    if json_out:
        emit_json(doc)


def _print_details(details: Mapping[str, Any]) -> None:
    """Format-specific facts: event types (as Bitcraze's decoder lists them), CRC, gaps, scalars."""
    from rich.table import Table

    events = details.get("events")
    if isinstance(events, list) and events:
        table = Table(
            "id",
            "event type",
            "variables",
            "records",
            "first s",
            "last s",
            title="event types",
            title_justify="left",
        )
        for e in events:
            first, last = e.get("first_s"), e.get("last_s")
            table.add_row(
                str(e.get("id")),
                str(e.get("name")),
                str(len(e.get("variables", []))),
                str(e.get("records")),
                "-" if first is None else f"{first:.3f}",
                "-" if last is None else f"{last:.3f}",
            )
        err_console.print(table)
    scalars = [f"{k} {v}" for k, v in details.items() if isinstance(v, str | int | float) and k != "events"]
    if scalars:
        err_console.print("; ".join(scalars), markup=False)
    gaps = details.get("gaps")
    if isinstance(gaps, Mapping):
        err_console.print(
            f"gaps in {gaps.get('stream')}: {gaps.get('count')} (about {gaps.get('records_lost')} records "
            f"lost), longest {float(gaps.get('longest_s') or 0.0) * 1e3:.1f} ms",
            markup=False,
        )
