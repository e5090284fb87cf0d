"""One flight's summary: the entry ``ingest --json`` prints for each flight.

Later stages (calibration, phases, windows, model comparison) add their keys
to the same document; this module only reads canonical streams. Every
summary carries the log's warnings, the applied record's own warnings
(:func:`~rotequil_logs.calibration.calibration_warnings`) and the
plausibility checks (:func:`~rotequil_logs.plausibility.plausibility_warnings`).
A value that was never measured is ``None``, never ``0.0``.
"""

from __future__ import annotations

import math
from typing import Any

from .calibration import Calibration, battery_energy, calibration_warnings
from .plausibility import battery_disconnected, plausibility_warnings
from .stats import time_weighted_mean
from .streams import FlightLog, Stream

__all__ = ["battery_summary", "calibration_summary", "flight_summary", "primary_battery"]


def _mean(stream: Stream, column: str) -> float | None:
    if column not in stream.columns:
        return None
    m = time_weighted_mean(stream.t_s, stream[column])
    return m if math.isfinite(m) else None


def primary_battery(log: FlightLog) -> Stream | None:
    """The battery the flight is powered from: the lowest instance with a valid current, else voltage.

    A battery that reports itself disconnected throughout is taken only when no other has data.
    """
    every = log.streams_of("battery")
    batteries = [b for b in every if not battery_disconnected(b)] + [
        b for b in every if battery_disconnected(b)
    ]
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
        "vehicle_ids": list(calibration.vehicle_ids),
        "failed_checks": list(calibration.failed_checks),
    }


def flight_summary(
    log: FlightLog,
    *,
    vehicle: str,
    calibration: Calibration | None = None,
    record: str | None = None,
    cells: int | None = None,
    max_power_w: float | None = None,
    warnings: tuple[str, ...] | list[str] = (),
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
    cells, max_power_w : optional
        The pack's cell count and the motors' most power, W, for
        :func:`~rotequil_logs.plausibility.plausibility_warnings`.
    warnings : sequence of str
        More warnings to list (the vehicle check's, from
        :func:`~rotequil_logs.calibration.check_calibration_vehicle`).

    Notes
    -----
    ``battery.current_mean_a`` is the calibrated (true) current where a
    calibration was applied; ``current_reported_mean_a`` is the sensor's own.
    Energy, charge and power are integrated from calibrated samples, never
    taken from the firmware's counters. ``warnings`` lists, in order, the
    log's own, the ones passed in, the calibration record's (repeated on
    every apply) and the plausibility checks' (prefixed with the file name).
    """
    name = log.source.name
    found = [
        *log.warnings,
        *warnings,
        *(calibration_warnings(calibration, record=record or "") if calibration is not None else []),
        *(f"{name}: {w}" for w in plausibility_warnings(log, cells=cells, max_power_w=max_power_w)),
    ]
    doc: dict[str, Any] = {
        "source": str(log.source),
        "format": log.format,
        "vehicle": vehicle,
        "sha256": log.sha256,
        "start_utc": log.start_utc.isoformat() if log.start_utc else None,
        "duration_s": log.duration_s,
        "battery": battery_summary(log),
        "signals": log.signals(),
        "warnings": list(dict.fromkeys(found)),
    }
    if calibration is not None:
        doc["calibration"] = calibration_summary(calibration, record=record)
    return doc
