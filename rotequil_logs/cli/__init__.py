"""The ``rotequil-logs`` command line: one module per command, heavy imports inside commands.

Every command prints a human summary on stderr and, with ``--json``, exactly
one JSON document on stdout. A user error exits with code 2 and one or two
sentences naming the file and what to do; never a traceback.
"""

from __future__ import annotations

import typer

from .. import __version__

app = typer.Typer(
    name="rotequil-logs",
    help="Flight logs to honest power numbers for multirotor energy experiments.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain help for every command: option help is shown as written, so "[paper: 0.7]",
    # "[system]" and "[default: ...]" survive (rich markup would eat them as tags), and a
    # flag is listed without a "<bool>" value placeholder.
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"rotequil-logs {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
    debug: bool = typer.Option(
        False, "--debug", help="Show the traceback of an error instead of one sentence."
    ),
) -> None:
    """Flight logs to honest power numbers for multirotor energy experiments."""
    if debug:
        import os

        from ._common import DEBUG_ENV

        os.environ[DEBUG_ENV] = "1"


def _register() -> None:
    # one module per command; each imports its heavy dependencies inside the command
    from . import calibrate, demo, info, ingest, model, report, run, simulate

    app.command("info")(info.info)
    app.command("ingest")(ingest.ingest)
    app.command("calibrate")(calibrate.calibrate)
    app.command("model")(model.model)
    app.command("simulate")(simulate.simulate)
    app.command("simulate-campaign")(simulate.simulate_campaign)
    app.command("run")(run.run)
    app.command("report")(report.report)
    app.command("demo")(demo.demo)


_register()


def main() -> None:
    """Console-script entry point.

    When the command is done the process only ends: its objects are frozen
    (:func:`gc.freeze`) so that the interpreter's teardown does not walk
    every one of them for cycles (0.25-0.3 s after a campaign here); the
    operating system takes the memory back. Every output is closed (written
    atomically) and stdout/stderr are flushed by the teardown as before.
    """
    import gc

    try:
        app()
    finally:
        gc.freeze()
