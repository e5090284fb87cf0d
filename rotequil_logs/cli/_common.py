"""What every command shares: one JSON document on stdout, humans on stderr, exit 2 on user error."""

from __future__ import annotations

import functools
import json
import math
import os
import sys
from collections.abc import Callable
from typing import Any, ParamSpec, TypeVar

import typer
from rich.console import Console

from ..errors import RotequilError

P = ParamSpec("P")
R = TypeVar("R")

#: Human output, progress and warnings: always stderr, so stdout stays machine-readable.
err_console = Console(
    stderr=True,
    highlight=False,
    soft_wrap=True,
    # rich assumes 80 columns when stderr is not a terminal (CI logs, pipes): tables need more
    width=None if sys.stderr.isatty() or os.environ.get("COLUMNS") else 120,
)

EXIT_USER_ERROR = 2


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # numpy scalar
        return _jsonable(obj.item())
    return obj


def emit_json(document: Any) -> None:
    """Write exactly one JSON document to stdout (NaN/inf become null)."""
    sys.stdout.write(json.dumps(_jsonable(document), indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()


def warn(message: str) -> None:
    """Show a warning to the user on stderr."""
    err_console.print(f"[yellow]warning:[/yellow] {message}", markup=True)


def user_errors(func: Callable[P, R]) -> Callable[P, R]:
    """Turn a :class:`RotequilError` into one sentence on stderr and exit code 2."""

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return func(*args, **kwargs)
        except RotequilError as err:
            err_console.print(f"error: {err}", markup=False)
            raise typer.Exit(EXIT_USER_ERROR) from None
        except KeyboardInterrupt:
            err_console.print("interrupted", markup=False)
            raise typer.Exit(130) from None

    return wrapper
