"""``rotequil-logs calibrate BENCH_LOG PSU_CSV --vehicle NAME``: fit the current sensor against a bench supply."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any

import typer

from ._common import emit_json, err_console, user_errors, warn

_VEHICLE_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@user_errors
def calibrate(
    bench_log: Annotated[
        Path,
        typer.Argument(
            help="Log of the bench motor test (any supported format; or an ESC's own CSV log).",
            show_default=False,
        ),
    ],
    psu_csv: Annotated[
        Path, typer.Argument(metavar="PSU_CSV", help="The bench power supply's CSV log.", show_default=False)
    ],
    vehicle: Annotated[
        str,
        typer.Option(
            "--vehicle", metavar="NAME", help="Vehicle name (names the record).", show_default=False
        ),
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", help="Record to write (default calibration/VEHICLE.json); an existing one needs --force."
        ),
    ] = None,
    report: Annotated[
        Path | None,
        typer.Option(
            "--report", metavar="FILE.html", help="HTML page to write (default the record's path with .html)."
        ),
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON document on stdout.")] = False,
    time_col: Annotated[
        str | None, typer.Option("--time-col", metavar="COLUMN", help="Supply CSV: the time column.")
    ] = None,
    voltage_col: Annotated[
        str | None, typer.Option("--voltage-col", metavar="COLUMN", help="Supply CSV: the voltage column.")
    ] = None,
    current_col: Annotated[
        str | None, typer.Option("--current-col", metavar="COLUMN", help="Supply CSV: the current column.")
    ] = None,
    clock_offset: Annotated[
        float | None,
        typer.Option(
            "--clock-offset",
            help="Force the clock offset in seconds (log time = supply time + offset) instead of estimating it.",
        ),
    ] = None,
    channel: Annotated[
        int | None,
        typer.Option("--channel", metavar="N", help="Supply output channel to read (default 1).", min=1),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Replace an existing record (and its page) at the output path.")
    ] = False,
    accept_warnings: Annotated[
        bool,
        typer.Option(
            "--accept-warnings",
            help="Write the record even when the fit fails its own checks (R², plateaus, curvature); "
            "every ingest that applies it repeats the warnings.",
        ),
    ] = False,
) -> None:
    """Align the clocks, find steady plateaus, fit true = slope × reported + offset, measure idle power."""
    from rich.table import Table

    from ..calibration import (
        calibrate_bench,
        read_psu_csv,
        reported_current_from_log,
        reported_current_from_trace,
        write_calibration_page,
    )
    from ..errors import CalibrationError

    if not _VEHICLE_RE.match(vehicle):
        raise CalibrationError(
            f"vehicle name {vehicle!r} is not usable as a file name; use letters, digits, '.', '_' and '-'."
        )
    record_path = out if out is not None else Path("calibration") / f"{vehicle}.json"
    page_path = report if report is not None else record_path.with_suffix(".html")
    _refuse_to_replace(record_path, page_path, force=force)

    psu = read_psu_csv(
        psu_csv, time_col=time_col, voltage_col=voltage_col, current_col=current_col, channel=channel
    )
    if bench_log.suffix.lower() == ".csv":
        reported = reported_current_from_trace(read_psu_csv(bench_log))
    else:
        from ..ingest import open_log

        reported = reported_current_from_log(open_log(bench_log))
    err_console.print(f"supply: {psu.description}", markup=False)
    err_console.print(f"reported current: {reported.signal}", markup=False)

    bench = calibrate_bench(reported, psu, vehicle=vehicle, clock_offset_s=clock_offset)
    cal = bench.calibration

    table = Table("quantity", "value", "95 % CI", title=f"calibration of {vehicle}", title_justify="left")
    ci, oci = cal.slope_ci95, cal.offset_ci95_a
    table.add_row("slope", f"{cal.slope:.5f}", f"{ci[0]:.5f} – {ci[1]:.5f}" if ci else "n/a")
    table.add_row("offset", f"{cal.offset_a:+.4f} A", f"{oci[0]:+.4f} – {oci[1]:+.4f} A" if oci else "n/a")
    table.add_row("R²", f"{cal.r2:.6f}" if cal.r2 is not None else "n/a", "")
    idle_ci = cal.idle_power_ci95_w
    table.add_row(
        "idle power",
        f"{cal.idle_power_w:.3f} W",
        f"{idle_ci[0]:.3f} – {idle_ci[1]:.3f} W" if idle_ci else "n/a",
    )
    table.add_row("clock offset", f"{cal.clock_offset_s:+.3f} s ({cal.clock_offset_method})", "")
    table.add_row("plateaus used", f"{cal.n_plateaus} of {len(cal.plateaus)}", "")
    if cal.current_range_a is not None:
        lo, hi = cal.current_range_a
        table.add_row("reported range", f"{lo:.2f} – {hi:.2f} A", "")
    err_console.print(table)
    plateaus = Table("start s", "end s", "reported A", "supply A", "residual A", "", title="plateaus")
    for p in cal.plateaus:
        note = "idle" if p.idle else ""
        if not p.used:
            note = (note + " outlier").strip()
        plateaus.add_row(
            f"{p.start_s:.1f}",
            f"{p.end_s:.1f}",
            f"{p.reported_a:.3f}",
            f"{p.true_a:.3f}",
            f"{p.residual_a:+.4f}",
            note,
        )
    err_console.print(plateaus)
    for w in cal.warnings:
        warn(w)
    if cal.failed_checks and not accept_warnings:
        reasons = "; ".join(w.rstrip(".") for w in cal.failed_checks)
        raise CalibrationError(
            f"{bench_log}: the fit of {vehicle!r} fails its own checks, so nothing was written: {reasons}; "
            "repeat the bench test, or pass --accept-warnings to write the record anyway (every ingest "
            "that applies it then repeats these warnings)."
        )
    _refuse_to_replace(record_path, page_path, force=force)  # created meanwhile?
    written = cal.save(record_path)
    page = write_calibration_page(page_path, bench)
    if cal.failed_checks:
        warn(f"{written} was written despite {len(cal.failed_checks)} failed check(s) (--accept-warnings).")
    err_console.print(f"wrote {written} and {page}", markup=False)
    if json_out:
        doc: dict[str, Any] = cal.summary()
        doc["record"] = str(written)
        doc["report"] = str(page)
        emit_json(doc)


def _refuse_to_replace(record: Path, page: Path, *, force: bool) -> None:
    """Raise unless ``record`` and ``page`` are free (or ``force``): a record is never replaced silently."""
    from ..calibration import Calibration
    from ..errors import CalibrationError, RotequilError

    for path, what in ((record, "record"), (page, "page")):
        if path.is_dir():
            raise CalibrationError(f"{path}: is a directory; give --out / --report a file name.")
        if force or not path.exists():
            continue
        about = ""
        if what == "record":
            try:
                old = Calibration.load(path)
            except RotequilError:
                about = " (not a readable calibration record)"
            else:
                made = f", made {old.created_utc}" if old.created_utc else ""
                about = f" (the calibration of {old.vehicle!r}{made}, slope {old.slope:.5f})"
        else:
            about = " (a calibration page)"
        raise CalibrationError(
            f"{path} already exists{about}; calibrate never replaces a {what} silently: pass --force to "
            "replace it, or --out (and --report) to write elsewhere."
        )
