"""``rotequil-logs run PIPELINE.toml``: a whole campaign, stored and reported."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, cast

import typer

from ._common import EXIT_USER_ERROR, emit_json, err_console, user_errors, warn

if TYPE_CHECKING:  # pragma: no cover
    from ..pipeline import Executor, FlightResult
    from ..report.data import ReportData


def default_store(pipeline: Path) -> Path:
    """The store a pipeline's results go to unless ``--store`` says otherwise: ``.rotequil`` beside it."""
    return pipeline.parent / ".rotequil"


def default_report(pipeline: Path, configured: Path | None) -> Path:
    """``[report] out`` if given, else ``reports/<pipeline stem>.html`` beside the pipeline."""
    return configured if configured is not None else pipeline.parent / "reports" / f"{pipeline.stem}.html"


@contextmanager
def progress_steps(total: int) -> Iterator[Any]:
    """A callback ``step(description, done, total)`` drawing a rich progress bar when stderr is a terminal."""
    if not err_console.is_terminal:

        def quiet(description: str, done: int, total: int) -> None:
            return None

        yield quiet
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
    ) as progress:
        task = progress.add_task("flights", total=total)

        def step(description: str, done: int, total: int) -> None:
            progress.update(task, description=description, completed=done, total=total)

        yield step


#: Most warnings printed on stderr; the report lists every one.
MAX_WARNINGS_SHOWN = 6


def show_warnings(data: ReportData) -> None:
    """The run's warnings on stderr: all of them up to :data:`MAX_WARNINGS_SHOWN`, else the first few and a count."""
    items = data.all_warnings()
    for where, text in items[:MAX_WARNINGS_SHOWN]:
        warn(f"{where}: {text}")
    if len(items) > MAX_WARNINGS_SHOWN:
        warn(
            f"… and {len(items) - MAX_WARNINGS_SHOWN} more: every warning is listed in the report's Provenance."
        )


def print_summary(data: ReportData, report: Path) -> None:
    """The campaign's per-β table and fits on stderr."""
    from rich.table import Table

    def num(value: float | None, spec: str) -> str:
        return "-" if value is None else format(value, spec)

    def ci(value: tuple[float, float] | None, spec: str) -> str:
        return "-" if value is None else f"{format(value[0], spec)} – {format(value[1], spec)}"

    table = Table(
        "β deg",
        "static W",
        "rotating W",
        "saving %",
        "95 % CI %",
        "p",
        "model %",
        title=f"{data.title}: power per vehicle (mean ± std of the windows)",
        title_justify="left",
    )
    for r in data.campaign.rows:
        table.add_row(
            f"{r.beta_deg:.1f}",
            f"{num(r.static_power_w, '.2f')} ± {num(r.static_std_w, '.2f')}",
            f"{num(r.rotating_power_w, '.2f')} ± {num(r.rotating_std_w, '.2f')}",
            num(r.saving_pct, ".2f"),
            ci(r.saving_ci95_pct, ".2f"),
            num(r.p_value, ".3g"),
            num(r.model_saving_pct, ".2f"),
        )
    err_console.print(table)
    c = data.campaign
    if c.eta is not None:
        err_console.print(
            f"power-train efficiency η = {c.eta:.4f} (95 % CI {ci(c.eta_ci95, '.4f')}): "
            "measured power ≈ model / η",
            markup=False,
        )
    n_vehicle_flights = sum(len(f.vehicles) for f in data.flights)
    err_console.print(
        f"{len(data.flights)} flights ({n_vehicle_flights} vehicle flights) processed, "
        f"{len(data.errors)} failed; report: {report}",
        markup=False,
    )


def run_pipeline(
    pipeline: Path,
    *,
    store: Path | None,
    out: Path | None,
    json_out: bool,
    jobs: int = 1,
    executor: Executor = "process",
    scheduler: str | None = None,
) -> int:
    """Run, store, report, print; returns the exit code (2 when any flight failed).

    One pool of ``jobs`` worker processes serves every step: each worker
    processes a flight, encodes its streams' Parquet files and reduces its
    report traces for display, and sends back the flight without its
    full-rate data. This process commits each flight to the store as soon as
    it and every flight before it are done (the store has one writer) and
    hands a flight's timeline figure to the workers once all its vehicles
    are in (flights are handed out as workers free up, so the figure runs
    before the later flights). While the first flights run it hands the
    workers the calibration figures and loads the page; after the campaign
    fits the workers build the summary figures.
    The store is written by :class:`~rotequil_logs.pipeline.StoreWriter`: the
    flights in order, a batch per catalog transaction (once a second while
    flights keep coming, then all the rest as soon as the last is in); with
    worker processes in a thread of its own, while the fits and the report
    go on, and with ``jobs`` = 1 in this thread, which computes the flights.
    """
    from functools import partial

    from ..atomic import write_bytes_atomic
    from ..config import load_pipeline
    from ..pipeline import (
        PREPARE_MODULES,
        StoreWriter,
        Workers,
        campaign_modules,
        campaign_tasks,
        prepare_flight,
        run_campaign,
    )
    from ..report.build import campaign_document, flight_views, report_data_from_campaign
    from ..report.campaign import (
        calibration_figure_data,
        flight_figure_data,
        prepare_report,
        render_report_bytes,
    )
    from ..report.data import MAX_POINTS
    from ..store import Store

    cfg = load_pipeline(pipeline)
    total = sum(len(f.vehicles) for f in cfg.flights)
    target = Store(store if store is not None else default_store(pipeline))
    prepare = partial(prepare_flight, store=True, display_points=MAX_POINTS)
    pool_jobs = jobs if executor == "process" else 1
    preload = (*campaign_modules(cfg), *PREPARE_MODULES)
    modes = {f.name: (f.mode, f.beta_deg) for f in cfg.flights}
    last_task = {name: i for i, (name, _vehicle, _sources) in enumerate(campaign_tasks(cfg))}
    arrived: dict[str, list[FlightResult]] = {}
    figures: dict[str, Any] = {}

    with (
        Workers(pool_jobs, preload=preload).start() as workers,  # forked before any thread
        # the flights in the pipeline's order, a batch per commit; in a thread while workers compute
        StoreWriter(target, background=executor == "dask" or pool_jobs > 1) as writer,
    ):

        def figures_of_flights_done(upto: int) -> None:
            """Every flight whose vehicles are all done (tasks up to ``upto``): its timeline figure."""
            for name, last in last_task.items():
                if last <= upto and name not in figures and arrived.get(name):
                    (view,) = flight_views(arrived[name], modes=modes)
                    figures[name] = workers.submit(flight_figure_data, view, MAX_POINTS)

        def commit(index: int, flight: FlightResult) -> None:  # in pipeline order: tasks <= index are done
            arrived.setdefault(flight.name, []).append(flight)
            figures_of_flights_done(index)
            writer.add(flight)

        calibration_figures: dict[str, Any] = {}

        def meanwhile() -> None:
            """While the workers run the first flights: the calibration figures to them, the page here."""
            for v in cfg.vehicles:
                if v.calibration is not None and str(v.calibration) not in calibration_figures:
                    calibration_figures[str(v.calibration)] = workers.submit(
                        calibration_figure_data, v.calibration
                    )
            prepare_report()

        with progress_steps(total) as step:
            result = run_campaign(
                cfg,
                jobs=jobs,
                executor=executor,
                scheduler=scheduler,
                progress=step,
                workers=workers if executor == "process" else None,
                prepare=prepare,
                keep_logs=False,
                on_result=commit,
                meanwhile=meanwhile,
            )
        writer.flush()  # every flight is in: commit them while the report is made
        figures_of_flights_done(total)
        data = report_data_from_campaign(result, config=cfg, pipeline=pipeline)
        page = render_report_bytes(
            data, workers=workers, flight_figures=figures, calibration_figures=calibration_figures
        )
        writer.close()  # a store that cannot be written stops the command before the report is
        report = write_bytes_atomic(
            out if out is not None else default_report(pipeline, cfg.report.out), page
        )
    show_warnings(data)
    for source, error in data.errors:
        err_console.print(f"error: {source}: {error}", markup=False)
    print_summary(data, report)
    if json_out:
        emit_json(campaign_document(result.flights, data, report))
    return EXIT_USER_ERROR if data.errors else 0


@user_errors
def run(
    pipeline: Annotated[
        Path,
        typer.Argument(metavar="PIPELINE.toml", help="The campaign's pipeline TOML.", show_default=False),
    ],
    store: Annotated[
        Path | None,
        typer.Option(
            "--store", metavar="DIR", help="Result store directory [default: .rotequil beside the pipeline]."
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            metavar="FILE.html",
            help="The report to write [default: the pipeline's [report] out, else reports/NAME.html beside it].",
        ),
    ] = None,
    jobs: Annotated[
        int,
        typer.Option(
            "--jobs", "-j", min=1, help="Worker processes (or local Dask workers) for the flights (1)."
        ),
    ] = 1,
    executor: Annotated[
        str,
        typer.Option(
            "--executor", help="Where flights run: process (this machine) or dask (a Dask cluster)."
        ),
    ] = "process",
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            metavar="ADDRESS",
            help="With --executor dask: the scheduler (tcp://host:8786) [default: a local cluster of --jobs].",
        ),
    ] = None,
    json_out: Annotated[
        bool,
        typer.Option("--json", help="Print one JSON document {report, flights, campaign, errors} on stdout."),
    ] = False,
) -> None:
    """Run a whole campaign: every flight ingested, analysed and stored, the fits, the HTML report."""
    if executor not in ("process", "dask"):
        from ..errors import ConfigError

        raise ConfigError(f"--executor {executor!r}: choose process or dask.")
    code = run_pipeline(
        pipeline,
        store=store,
        out=out,
        json_out=json_out,
        jobs=jobs,
        executor=cast("Executor", executor),
        scheduler=scheduler,
    )
    if code:
        raise typer.Exit(code)
