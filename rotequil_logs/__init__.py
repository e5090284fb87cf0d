"""rotequil-logs: flight logs to honest power numbers for multirotor energy experiments.

The pipeline, one module per stage, data flowing one way::

    ingest/ -> streams -> calibration -> segment -> stats -> model -> store / report

``open_log(path)`` is the entry point for reading any supported log.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:  # pragma: no cover
    from .ingest import open_log as open_log

__all__ = ["__version__", "open_log"]


def __getattr__(name: str) -> Any:
    # Keep `import rotequil_logs` (and so `rotequil-logs --help`) light.
    if name == "open_log":
        from .ingest import open_log

        return open_log
    raise AttributeError(name)
