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


EXIT_INTERNAL_ERROR = 1


#: Environment variable the global ``--debug`` option sets (also settable by hand).
DEBUG_ENV = "ROTEQUIL_DEBUG"


def debug_enabled() -> bool:
    """True when the global ``--debug`` option was given (or ``ROTEQUIL_DEBUG=1``): tracebacks are shown."""
    return os.environ.get(DEBUG_ENV, "") not in ("", "0")


def sentence(text: object) -> str:
    """An error message as one line of printable text (newlines folded, control bytes escaped)."""
    s = " ".join(part.strip() for part in str(text).splitlines() if part.strip())
    return "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in s)


def user_errors(func: Callable[P, R]) -> Callable[P, R]:
    """Turn a :class:`RotequilError` into one sentence on stderr and exit code 2.

    Any other exception is a bug of rotequil-logs: one sentence saying so and
    exit code 1. With the global ``--debug`` option both propagate with their
    traceback instead.
    """

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return func(*args, **kwargs)
        except RotequilError as err:
            if debug_enabled():
                raise
            err_console.print(f"error: {sentence(err)}", markup=False)
            raise typer.Exit(EXIT_USER_ERROR) from None
        except KeyboardInterrupt:
            err_console.print("interrupted", markup=False)
            raise typer.Exit(130) from None
        except (typer.Exit, typer.Abort, SystemExit):
            raise
        except Exception as err:
            if debug_enabled():
                raise
            err_console.print(
                f"internal error ({type(err).__name__}: {sentence(err)[:200]}); this is a bug in "
                "rotequil-logs: rerun with --debug for the traceback and report it.",
                markup=False,
            )
            raise typer.Exit(EXIT_INTERNAL_ERROR) from None

    return wrapper


def parse_angle_range(
    text: str, *, option: str, example: str, max_angles: int, allow_single: bool = False
) -> list[float]:
    """Parse ``START:STOP:STEP`` (deg) into angles from START up to STOP, STOP included when a step lands on it.

    Parameters
    ----------
    text : str
        The option's value.
    option : str
        The option's name, for messages (``--beta-range``).
    example : str
        An example value, for messages.
    max_angles : int
        Most angles allowed.
    allow_single : bool
        Also accept one number (one angle).

    Raises
    ------
    ModelDomainError
        For text that is not START:STOP:STEP with a positive STEP and STOP >= START, or too many angles.

    Examples
    --------
    >>> parse_angle_range("30:60:7", option="--beta-range", example="30:60:5", max_angles=100)
    [30.0, 37.0, 44.0, 51.0, 58.0]
    """
    from ..errors import ModelDomainError

    parts = text.split(":")
    try:
        if allow_single and len(parts) == 1:
            return [float(parts[0])]
        if len(parts) != 3:
            raise ValueError(text)
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        single = " or one angle" if allow_single else ""
        raise ModelDomainError(
            f"{option} must be START:STOP:STEP in degrees (e.g. {example}){single}; got {text!r}"
        ) from None
    if not all(math.isfinite(x) for x in (start, stop, step)) or step <= 0.0:
        raise ModelDomainError(f"{option} STEP must be a positive number of degrees; got {text!r}")
    if stop < start:
        raise ModelDomainError(f"{option} STOP must not be below START; got {text!r}")
    count = math.floor((stop - start) / step + 1e-9)
    if count + 1 > max_angles:
        raise ModelDomainError(
            f"{option} {text!r} gives {count + 1} angles; use a larger STEP (at most {max_angles} angles)"
        )
    return [round(start + i * step, 12) for i in range(count + 1)]
