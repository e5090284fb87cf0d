"""One flight's summary: the entry ``ingest --json`` prints for each flight.

Later stages (calibration, phases, windows, model comparison) add their keys
to the same document; this module only reads canonical streams.
"""

from __future__ import annotations

import math
from typing import Any

from .calibration import Calibration, battery_energy
from .stats import time_weighted_mean
from .streams import FlightLog, Stream

__all__ = ["battery_summary", "calibration_summary", "flight_summary", "primary_battery"]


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
    empty: dict[str, Any] = {
        "stream": None,
        "voltage_mean_v": None,
        "current_mean_a": None,
        "current_reported_mean_a": None,
        "energy_wh": None,
        "energy_prop_wh": None,
        "charge_mah": None,
        "power_mean_w": None,
        "power_prop_mean_w": None,
    }
    if main is None:
        return {**empty, "instances": instances}
    out = {
        **empty,
        "stream": main.name,
        "voltage_mean_v": _mean(main, "voltage_v"),
        "current_mean_a": _mean(main, "current_a"),
        "current_reported_mean_a": _mean(main, "current_a"),
        "instances": instances,
    }
    if "power_w" in main.columns and main.valid_columns():
        energy = battery_energy(main).to_dict()
        out["current_mean_a"] = energy.pop("current_mean_a")
        out.update(energy)
    return out


def calibration_summary(calibration: Calibration, *, record: str | None) -> dict[str, Any]:
    """What was applied: the record's file, vehicle, slope, offset and idle power."""
    return {
        "record": record,
        "identity": calibration.is_identity,
        "vehicle": calibration.vehicle,
        "slope": calibration.slope,
        "offset_a": calibration.offset_a,
        "idle_power_w": calibration.idle_power_w,
    }


def flight_summary(
    log: FlightLog,
    *,
    vehicle: str,
    calibration: Calibration | None = None,
    record: str | None = None,
) -> dict[str, Any]:
    """The ``flights[]`` entry of ``ingest --json`` for one log.

    Parameters
    ----------
    log : FlightLog
        The canonical log, after :func:`rotequil_logs.calibration.apply_to_log`
        when power and energy are wanted.
    vehicle : str
        Vehicle name.
    calibration : Calibration, optional
        The record that was applied (the identity when None was given).
    record : str, optional
        Path of the record file.

    Notes
    -----
    ``battery.current_mean_a`` is the calibrated (true) current where a
    calibration was applied; ``current_reported_mean_a`` is the sensor's own.
    Energy, charge and power are integrated from calibrated samples, never
    taken from the firmware's counters.
    """
    doc: dict[str, Any] = {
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
    if calibration is not None:
        doc["calibration"] = calibration_summary(calibration, record=record)
    return doc
