"""``rotequil-logs report (--store DIR | PIPELINE.toml) --out FILE.html``: the report from stored results."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..errors import ConfigError
from ._common import emit_json, err_console, user_errors


@user_errors
def report(
    pipeline: Annotated[
        Path | None,
        typer.Argument(
            metavar="PIPELINE.toml",
            help="A pipeline TOML whose store to report (its .rotequil beside it).",
            show_default=False,
        ),
    ] = None,
    store: Annotated[
        Path | None,
        typer.Option(
            "--store", metavar="DIR", help="The result store [default: .rotequil beside the pipeline]."
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            metavar="FILE.html",
            help="The report to write [default: the pipeline's [report] out, else reports/NAME.html].",
        ),
    ] = None,
    json_out: Annotated[
        bool,
        typer.Option("--json", help="Print one JSON document {report, flights, campaign, errors} on stdout."),
    ] = False,
) -> None:
    """Write the campaign report from what `run` stored, without reading any log again."""
    from ..report import write_report
    from ..report.build import report_data_from_store, store_document
    from ..store import Store
    from .run import default_report, default_store, print_summary, show_warnings

    cfg = None
    if pipeline is not None:  # its flights, system and report path; its store unless --store says otherwise
        from ..config import load_pipeline

        cfg = load_pipeline(pipeline, check_files=False)
        store_dir = store if store is not None else default_store(pipeline)
        target = out if out is not None else default_report(pipeline, cfg.report.out)
    elif store is not None:
        store_dir = store
        target = out if out is not None else store_dir / "report.html"
    else:
        raise ConfigError(
            "report needs stored results: give --store DIR, or a PIPELINE.toml whose store is .rotequil beside it."
        )
    data = report_data_from_store(Store(store_dir), config=cfg, pipeline=pipeline)
    written = write_report(data, target)
    show_warnings(data)
    print_summary(data, written)
    if json_out:
        emit_json(store_document(data, written))
    err_console.print(f"wrote {written}", markup=False)
