"""``rotequil-logs ingest LOG...``: read logs into canonical streams and store them."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from ..errors import InputFileError, RotequilError

if TYPE_CHECKING:  # the pipeline (pydantic, numpy) is imported when the command runs, not for --help
    from ..pipeline import Requirement
from ._common import EXIT_USER_ERROR, emit_json, err_console, user_errors, warn


def _parse_tags(tags: list[str]) -> dict[str, str]:
    out = {}
    for t in tags:
        key, sep, value = t.partition("=")
        if not sep or not key:
            raise InputFileError(f"--tag {t!r}: a tag is written key=value, e.g. --tag pilot=anna.")
        out[key.strip()] = value.strip()
    return out


def _num(x: Any, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


#: At most this many window rows in the human table (the first and last halves); ``--json`` and
#: the store hold every window. A long log of repeated hovers has hundreds, and rich takes about
#: 2 ms per row to lay out.
MAX_WINDOW_ROWS = 40
#: At most this many phases on a flight's line (the first and last halves); ``--json`` and the
#: store hold every phase. A log of hours of repeated flights has thousands.
MAX_PHASES_SHOWN = 40


def _print_phases_and_windows(flights: list[dict[str, Any]]) -> None:
    """Phases (one line per flight) and a table of windows, on stderr."""
    from rich.table import Table
    from rich.text import Text

    for f in flights:
        listed = [f"{p['name']} {p['start_s']:.1f}–{p['end_s']:.1f}" for p in f["phases"]]
        if len(listed) > MAX_PHASES_SHOWN:
            half = MAX_PHASES_SHOWN // 2
            left_out = len(listed) - MAX_PHASES_SHOWN
            listed = [
                *listed[:half],
                f"… {left_out} more phases (ingest --json and the store hold all) …",
                *listed[-half:],
            ]
        phases = "  ".join(listed)
        offsets = ", ".join(
            f"{Path(a['source']).name} {a['offset_s']:+.3f} s ({a['method']}, {a['confidence']:.2f})"
            for a in f["alignment"][1:]
        )
        err_console.print(
            f"{f['name']} / {f['vehicle']}: {phases or 'no phases'}"
            + (f"; clocks: {offsets}" if offsets else ""),
            markup=False,
            highlight=False,
        )
    rows = [(f, w) for f in flights for w in f["windows"]]
    if not rows:
        return
    shown: list[tuple[dict[str, Any], dict[str, Any]] | None] = list(rows)
    if len(rows) > MAX_WINDOW_ROWS:
        half = MAX_WINDOW_ROWS // 2
        shown = [*rows[:half], None, *rows[-half:]]
    table = Table(
        "flight",
        "vehicle",
        "window s",
        "P W",
        "95% CI",
        "n_eff",
        "β°",
        "β from",
        "ω rad/s",
        "tilt°",
        "model W",
        "ratio",
        title="windows: propulsion power (T: from thrust, no current logged) against the model",
        caption=None
        if len(rows) <= MAX_WINDOW_ROWS
        else f"{MAX_WINDOW_ROWS} of {len(rows)} windows shown; ingest --json and the store hold all of them",
    )
    for row in shown:
        if row is None:
            table.add_row("…", "", f"{len(rows) - MAX_WINDOW_ROWS} more", *[""] * 9)
            continue
        f, w = row
        ci = w["power_ci95_w"]
        cells = (
            f["name"],
            f["vehicle"],
            f"{w['start_s']:.1f}–{w['end_s']:.1f}",
            _num(w["power_mean_w"], ".2f") + (" (T)" if w["power_source"] == "thrust" else ""),
            "-" if ci is None else f"{ci[0]:.1f}–{ci[1]:.1f}",
            _num(w["n_eff"], ".0f"),
            _num(w["beta_mean_deg"], ".2f"),
            w["beta_source"],
            _num(w["omega_mean_rad_s"], ".3f"),
            _num(w["tilt_mean_deg"], ".2f"),
            _num(w["model_power_w"], ".2f"),
            _num(w["measured_over_model"], ".3f"),
        )
        table.add_row(*(Text(c) for c in cells))  # plain text: no markup to parse in a flight name
    err_console.print(table)


def _parse_offsets(offsets: list[str]) -> dict[str, float]:
    out = {}
    for o in offsets:
        key, sep, value = o.rpartition("=")
        try:
            seconds = float(value)
        except ValueError:
            seconds = float("nan")
        if not sep or not key or seconds != seconds:
            raise InputFileError(
                f"--offset {o!r}: an offset is written SOURCE=SECONDS (the file name and the seconds "
                "added to its clock), e.g. --offset mocap.bag=-3.25."
            )
        out[key.strip()] = seconds
    return out


def _parse_require(require: list[str]) -> tuple[Requirement, ...]:
    from ..pipeline import REQUIREMENTS

    out: list[Requirement] = []
    for r in require:
        for part in r.split(","):
            name = part.strip()
            match = next((q for q in REQUIREMENTS if q == name), None)
            if match is None:
                raise InputFileError(
                    f"--require {part!r}: expected one of {', '.join(REQUIREMENTS)} (e.g. --require power)."
                )
            out.append(match)
    return tuple(out)


@user_errors
def ingest(
    logs: Annotated[
        list[Path],
        typer.Argument(metavar="LOG", help="One or more logs (files or ROS 2 bag directories)."),
    ],
    vehicle: Annotated[
        str | None,
        typer.Option(
            "--vehicle", metavar="NAME", help="Vehicle name (and, for multi-vehicle logs, which one to read)."
        ),
    ] = None,
    store: Annotated[
        Path,
        typer.Option("--store", metavar="DIR", help="Result store directory (Parquet + DuckDB catalog)."),
    ] = Path(".rotequil"),
    calibration: Annotated[
        Path | None,
        typer.Option(
            "--calibration",
            metavar="FILE.json",
            help="Calibration record (JSON) from `rotequil-logs calibrate`.",
        ),
    ] = None,
    force_calibration: Annotated[
        bool,
        typer.Option("--force-calibration", help="Apply a calibration record made for another vehicle."),
    ] = False,
    mapping: Annotated[
        Path | None,
        typer.Option(
            "--mapping",
            metavar="FILE.toml",
            help="A mapping TOML tried before the packaged one (ROS/MCAP topic patterns).",
        ),
    ] = None,
    beta: Annotated[
        float | None,
        typer.Option(
            "--beta",
            metavar="DEG",
            help="Reference tether angle from vertical, deg (where the logs cannot measure it).",
        ),
    ] = None,
    offset: Annotated[
        list[str],
        typer.Option(
            "--offset",
            metavar="SOURCE=SECONDS",
            help="Force a source's clock offset: SOURCE=SECONDS (repeatable).",
        ),
    ] = [],  # noqa: B006
    require: Annotated[
        list[str],
        typer.Option(
            "--require",
            metavar="SIGNAL",
            help="Fail unless the sources carry this signal: power, pose or attitude.",
        ),
    ] = [],  # noqa: B006
    flight: Annotated[
        str | None,
        typer.Option(
            "--flight", metavar="NAME", help="Put all the given sources into one flight with this name."
        ),
    ] = None,
    tag: Annotated[
        list[str],
        typer.Option("--tag", metavar="KEY=VALUE", help="Attach key=value to the flights (repeatable)."),
    ] = [],  # noqa: B006
    params: Annotated[
        Path | None,
        typer.Option(
            "--params",
            metavar="FILE.toml",
            help="TOML with [system] (and optionally [segmentation], [window]) for the model comparison.",
        ),
    ] = None,
    jobs: Annotated[
        int,
        typer.Option(
            "--jobs", "-j", metavar="N", min=1, help="Worker processes reading and processing the logs (1)."
        ),
    ] = 1,
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON document on stdout.")] = False,
) -> None:
    """Read each log into canonical streams, calibrate, summarise and store it (each flight alone)."""
    import dataclasses

    from rich.table import Table

    from ..config import load_params
    from ..pipeline import ProcessOptions, ingest_logs, store_flight, store_flights
    from ..store import Store

    try:
        settings = load_params(params) if params is not None else None
        options = ProcessOptions(
            mapping=mapping,
            force_calibration=force_calibration,
            beta_ref_deg=beta,
            name=flight,
            offsets_s=_parse_offsets(offset),
            require=_parse_require(require),
            tags=_parse_tags(tag),
        )
    except RotequilError as err:  # nothing was processed: the document still says why
        if json_out:
            where = str(params) if params is not None and str(params) in str(err) else ""
            emit_json({"store": str(store), "flights": [], "errors": [{"source": where, "error": str(err)}]})
        raise
    if settings is not None:
        options = dataclasses.replace(options, segmentation=settings.segmentation, window=settings.window)
    result = ingest_logs(
        logs,
        vehicle=vehicle,
        calibration=calibration,
        params=settings.params if settings else None,
        options=options,
        one_flight=flight is not None,
        jobs=jobs,
    )
    target = Store(store)
    flights: list[dict[str, Any]] = []
    errors = [e.to_dict() for e in result.errors]
    shown: set[str] = set()
    for f in result.flights:
        for w in f.warnings:
            if w not in shown:  # a shared source (motion capture) warns once, not once per vehicle
                shown.add(w)
                warn(w)
    try:  # every flight in one catalog transaction
        ids: list[str | RotequilError] = list(store_flights(target, result.flights))
    except RotequilError:  # one by one, so that each error names its flight and the others land
        ids = []
        for f in result.flights:
            try:
                ids.append(store_flight(target, f))
            except RotequilError as err:
                ids.append(err)
    for f, fid in zip(result.flights, ids, strict=True):
        entry = f.to_dict()
        if isinstance(fid, RotequilError):
            errors.append({"source": entry["source"], "error": str(fid)})
            continue
        entry["flight_id"] = fid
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
    for entry in flights:
        b = entry["battery"]
        table.add_row(
            Path(entry["source"]).name,
            entry["format"],
            entry["vehicle"],
            f"{entry['duration_s']:.2f}",
            "-" if b["voltage_mean_v"] is None else f"{b['voltage_mean_v']:.3f}",
            "-" if b["current_mean_a"] is None else f"{b['current_mean_a']:.3f}",
            "-" if b["power_mean_w"] is None else f"{b['power_mean_w']:.2f}",
            "-" if b["energy_wh"] is None else f"{b['energy_wh']:.4f}",
        )
    if flights:
        err_console.print(table)
        _print_phases_and_windows(flights)
        cal = result.flights[0].calibration
        if calibration is None:
            err_console.print(
                "means are time-weighted; no calibration applied (identity map, zero idle power): "
                "pass --calibration calibration/VEHICLE.json for true current and propulsion power."
            )
        else:
            err_console.print(
                f"means are time-weighted; calibration {calibration} applied: current_true = "
                f"{cal.slope:.5f} × current {'-' if cal.offset_a < 0 else '+'} {abs(cal.offset_a):.4f} A, "
                f"idle power {cal.idle_power_w:.3f} W."
            )
    for e in errors:
        err_console.print(f"error: {e['error']}", markup=False)
    if json_out:
        emit_json({"store": str(store), "flights": flights, "errors": errors})
    if errors:
        raise typer.Exit(EXIT_USER_ERROR)
