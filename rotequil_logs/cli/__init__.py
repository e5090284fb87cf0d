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
) -> None:
    """Flight logs to honest power numbers for multirotor energy experiments."""


def _register() -> None:
    from . import info as info_cmd
    from . import ingest as ingest_cmd

    app.command("info")(info_cmd.info)
    app.command("ingest")(ingest_cmd.ingest)
    # Commands added by later stages register here, one module each.
    for modname, cmdname, funcname in _OPTIONAL_COMMANDS:
        try:
            mod = __import__(f"{__name__}.{modname}", fromlist=[funcname])
        except ModuleNotFoundError as err:  # pragma: no cover - only while a stage is absent
            if err.name != f"{__name__}.{modname}":
                raise
            continue
        app.command(cmdname)(getattr(mod, funcname))


# (module, command name, function) for the stage commands
_OPTIONAL_COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("calibrate", "calibrate", "calibrate"),
    ("model", "model", "model"),
)

_register()


def main() -> None:
    """Console-script entry point."""
    app()
