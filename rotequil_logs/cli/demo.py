"""``rotequil-logs demo``: the bundled sample campaign, run and reported, as a newcomer's first command."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..errors import InputFileError
from ._common import user_errors

#: The demo's pipeline, relative to the checkout that holds ``sample_data/`` and ``calibration/``.
DEMO_PIPELINE = Path("pipelines") / "demo.toml"


def find_demo_pipeline(data: Path | None = None) -> Path:
    """Where the bundled campaign's pipeline is: under ``data``, else the current directory, else the checkout.

    Parameters
    ----------
    data : Path, optional
        A folder holding ``pipelines/demo.toml`` (with ``sample_data/`` and
        ``calibration/`` beside it).

    Raises
    ------
    InputFileError
        When none of the places holds it.
    """
    if data is not None:
        candidates = [data / DEMO_PIPELINE]
    else:
        checkout = Path(__file__).resolve().parents[2]  # an editable install or a source checkout
        candidates = [Path.cwd() / DEMO_PIPELINE, checkout / DEMO_PIPELINE]
    for c in candidates:
        if c.is_file():
            return c
    where = " or ".join(str(c) for c in candidates)
    raise InputFileError(
        f"the bundled sample campaign is not here ({where} does not exist); run rotequil-logs demo from "
        "the rotequil-logs checkout (it holds pipelines/, sample_data/ and calibration/), or pass --data CHECKOUT."
    )


@user_errors
def demo(
    out: Annotated[
        Path, typer.Option("--out", metavar="DIR", help="Folder for the results (store and report).")
    ] = Path("rotequil-demo"),
    data: Annotated[
        Path | None,
        typer.Option(
            "--data",
            metavar="DIR",
            help="The checkout holding pipelines/demo.toml, sample_data/ and calibration/ "
            "[default: the current directory, else the package's checkout].",
        ),
    ] = None,
    json_out: Annotated[
        bool,
        typer.Option("--json", help="Print one JSON document {report, flights, campaign, errors} on stdout."),
    ] = False,
) -> None:
    """Run the bundled sample campaign (4 flights, 2 vehicles, motion capture) and write its report."""
    from .run import run_pipeline

    pipeline = find_demo_pipeline(data)
    report = out / "report.html"
    code = run_pipeline(pipeline, store=out / "store", out=report, json_out=json_out)
    if not json_out:
        typer.echo(str(report))
    typer.echo(
        f"open it in a browser: xdg-open {report}  (macOS: open {report}); it needs no network.",
        err=True,
    )
    if code:
        raise typer.Exit(code)
