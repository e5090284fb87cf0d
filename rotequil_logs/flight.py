"""One flight's summary: the entry ``ingest --json`` prints for each flight.

Later stages (calibration, phases, windows, model comparison) add their keys
to the same document; this module only reads canonical streams.
"""

from __future__ import annotations

import math
from typing import Any

from .stats import time_weighted_mean
from .streams import FlightLog, Stream

__all__ = ["battery_summary", "flight_summary", "primary_battery"]


def _mean(stream: Stream, column: str) -> float | None:
    if column not in stream.columns:
        return None
    m = time_weighted_mean(stream.t_s, stream[column])
    return m if math.isfinite(m) else None


def primary_battery(log: FlightLog) -> Stream | None:
    """The battery the flight is powered from: the lowest instance with a valid current, else voltage."""
    batteries = log.streams_of("battery")
    for col in ("current_a", "voltage_v"):
        for b in batteries:
            if col in b.valid_columns():
                return b
    return None


def battery_summary(log: FlightLog) -> dict[str, Any]:
    """Time-weighted battery means of the primary battery, plus every instance.

    Returns
    -------
    dict
        ``stream``, ``voltage_mean_v``, ``current_mean_a`` (None where not
        measured) and ``instances``: the same for each battery stream.
    """
    instances = [
        {
            "stream": b.name,
            "from": b.provenance.topic,
            "samples": len(b),
            "voltage_mean_v": _mean(b, "voltage_v"),
            "current_mean_a": _mean(b, "current_a"),
        }
        for b in log.streams_of("battery")
    ]
    main = primary_battery(log)
    if main is None:
        return {"stream": None, "voltage_mean_v": None, "current_mean_a": None, "instances": instances}
    return {
        "stream": main.name,
        "voltage_mean_v": _mean(main, "voltage_v"),
        "current_mean_a": _mean(main, "current_a"),
        "instances": instances,
    }


def flight_summary(log: FlightLog, *, vehicle: str) -> dict[str, Any]:
    """The ``flights[]`` entry of ``ingest --json`` for one log.

    Parameters
    ----------
    log : FlightLog
        The canonical log.
    vehicle : str
        Vehicle name.
    """
    return {
        "source": str(log.source),
        "format": log.format,
        "vehicle": vehicle,
        "sha256": log.sha256,
        "start_utc": log.start_utc.isoformat() if log.start_utc else None,
        "duration_s": log.duration_s,
        "battery": battery_summary(log),
        "signals": log.signals(),
        "warnings": list(log.warnings),
    }
