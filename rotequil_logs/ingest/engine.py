"""Which decoding engine a reader uses: the format's library, or the numpy fast path.

``library`` is the reference: the format's own library decodes every record.
``fast`` (the default) decodes the bulk data records of the wanted message
types with numpy and must give identical canonical streams; the differential
tests in ``tests/ingest/test_fast_*.py`` hold the two paths together. The
environment variable :data:`ENGINE_ENV` overrides the default.
"""

from __future__ import annotations

import os
from typing import Literal, get_args

from ..errors import ConfigError

__all__ = ["DEFAULT_ENGINE", "ENGINES", "ENGINE_ENV", "Engine", "resolve_engine"]

#: Decoding engines of the readers that have a fast path.
Engine = Literal["library", "fast"]
ENGINES: tuple[Engine, ...] = get_args(Engine)
#: Environment variable naming the engine when the caller gives none.
ENGINE_ENV = "ROTEQUIL_ENGINE"
DEFAULT_ENGINE: Engine = "fast"


def resolve_engine(engine: str | None = None) -> Engine:
    """The engine to use: ``engine`` if given, else ``$ROTEQUIL_ENGINE``, else ``fast``.

    Raises
    ------
    ConfigError
        The name is not one of :data:`ENGINES`.
    """
    name = engine if engine is not None else os.environ.get(ENGINE_ENV, DEFAULT_ENGINE)
    for known in ENGINES:
        if name == known:
            return known
    where = "engine" if engine is not None else f"${ENGINE_ENV}"
    raise ConfigError(f"{where}: unknown decoding engine {name!r}; use one of {', '.join(ENGINES)}.")
