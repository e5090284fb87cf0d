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
    calibration: Annotated[
        Path | None,
        typer.Option("--calibration", help="Calibration record (JSON) from `rotequil-logs calibrate`."),
    ] = None,
    force_calibration: Annotated[
        bool,
        typer.Option("--force-calibration", help="Apply a calibration record made for another vehicle."),
    ] = False,
    mapping: Annotated[
        Path | None,
        typer.Option(
            "--mapping", help="A mapping TOML tried before the packaged one (ROS/MCAP topic patterns)."
        ),
    ] = None,
    tag: Annotated[
        list[str], typer.Option("--tag", help="Attach key=value to the flights (repeatable).")
    ] = [],  # noqa: B006
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON document on stdout.")] = False,
) -> None:
    """Read each log into canonical streams, summarise it and store it."""
    import dataclasses

    from rich.table import Table

    from ..calibration import (
        Calibration,
        apply_to_log,
        check_vehicle,
        coverage_warning,
        identity_calibration,
    )
    from ..flight import flight_summary, primary_battery
    from ..ingest import open_log
    from ..store import Store

    tags = _parse_tags(tag)
    record = Calibration.load(calibration) if calibration is not None else None
    if record is not None:
        check_vehicle(record, vehicle, force=force_calibration, source=str(calibration))
    target = Store(store)
    flights: list[dict[str, Any]] = []
    for path in logs:
        log = open_log(path, vehicle=vehicle, mapping=mapping)
        name = (
            vehicle
            or (record.vehicle if record is not None else None)
            or log.metadata.get("vehicle")
            or log.metadata.get("vehicle_uuid")
            or "unnamed"
        )
        cal = record if record is not None else identity_calibration(name)
        log = apply_to_log(log, cal)
        main = primary_battery(log)
        if main is not None and "current_a" in main.columns:
            covered = coverage_warning(cal, main["current_a"])
            if covered:
                log = dataclasses.replace(log, warnings=(*log.warnings, f"{path.name}: {covered}"))
        for w in log.warnings:
            warn(w)
        entry = flight_summary(
            log, vehicle=name, calibration=cal, record=str(calibration) if calibration else None
        )
        entry["flight_id"] = target.put(log, vehicle=name, summary=entry, tags=tags)
        entry["tags"] = tags
        flights.append(entry)

    table = Table(
        "source",
        "format",
        "vehicle",
        "duration s",
        "V mean",
        "A mean",
        "W mean",
        "Wh",
        title=f"stored in {store}/",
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
            "-" if b["power_mean_w"] is None else f"{b['power_mean_w']:.2f}",
            "-" if b["energy_wh"] is None else f"{b['energy_wh']:.4f}",
        )
    err_console.print(table)
    if record is None:
        err_console.print(
            "means are time-weighted; no calibration applied (identity map, zero idle power): "
            "pass --calibration calibration/VEHICLE.json for true current and propulsion power."
        )
    else:
        err_console.print(
            f"means are time-weighted; calibration {calibration} applied: current_true = "
            f"{record.slope:.5f} × current {'-' if record.offset_a < 0 else '+'} {abs(record.offset_a):.4f} A, "
            f"idle power {record.idle_power_w:.3f} W."
        )
    if json_out:
        emit_json({"store": str(store), "flights": flights})
