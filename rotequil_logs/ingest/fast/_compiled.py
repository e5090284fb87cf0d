"""The compiled inner loops of the fast paths, when they were built at install; else None.

The module ``_rotequil_speedups`` (C source in ``csrc/``; built by ``pip install``
when a C compiler is at hand, skipped without one) holds the ULog fast path's
inner loops (message-header walk, grouping by id, timestamps, time summaries)
the tlog fast path's record chain and CRCs, and the record copy (``take``)
used by the ULog, DataFlash, tlog and CDR (MCAP, ROS 1, ROS 2) fast paths. Each has a numpy version beside it, which is the reference (the tests run
both and compare) and what runs when the module is missing or when the
environment variable :data:`SPEEDUPS_ENV` is ``0``.
"""

from __future__ import annotations

import importlib
import os
from typing import Any

__all__ = ["SPEEDUPS_ENV", "speedups"]

#: Environment variable: ``0`` runs the numpy versions even where the compiled module is installed.
SPEEDUPS_ENV = "ROTEQUIL_SPEEDUPS"


def _load() -> Any:
    """The compiled module, or None when it was not built (or :data:`SPEEDUPS_ENV` is ``0``)."""
    if os.environ.get(SPEEDUPS_ENV, "1").strip() == "0":
        return None
    try:
        return importlib.import_module("_rotequil_speedups")
    except ImportError:
        return None


#: ``_rotequil_speedups`` (functions ``ulog_walk`` and ``take``), or None: read it at call time.
speedups: Any = _load()
