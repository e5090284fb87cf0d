"""``rotequil-logs report (--store DIR | PIPELINE.toml) --out FILE.html``: the report from stored results."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..errors import ConfigError
from ._common import emit_json, err_console, user_errors, warn


@user_errors
def report(
    pipeline: Annotated[
        Path | None,
        typer.Argument(
            help="A pipeline TOML whose store to report (its .rotequil beside it).", show_default=False
        ),
    ] = None,
    store: Annotated[
        Path | None, typer.Option("--store", help="The result store directory to report.")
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
    from .run import default_report, default_store, print_summary

    if (pipeline is None) == (store is None):
        raise ConfigError(
            "give either --store DIR or a PIPELINE.toml (whose store is .rotequil beside it), not both."
        )
    cfg = None
    if pipeline is not None:
        from ..config import load_pipeline

        cfg = load_pipeline(pipeline, check_files=False)
        store_dir = default_store(pipeline)
        target = out if out is not None else default_report(pipeline, cfg.report.out)
    else:
        assert store is not None
        store_dir = store
        target = out if out is not None else store_dir / "report.html"
    data = report_data_from_store(Store(store_dir), config=cfg, pipeline=pipeline)
    written = write_report(data, target)
    for where, text in data.all_warnings():
        warn(f"{where}: {text}")
    print_summary(data, written)
    if json_out:
        emit_json(store_document(data, written))
    err_console.print(f"wrote {written}", markup=False)
