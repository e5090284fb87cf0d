"""Bench calibration of a vehicle's current sensor, idle power, and calibrated energy.

The bench step (``rotequil-logs calibrate``)::

    read_psu_csv ──▶ PsuTrace ─┐
    open_log ──▶ reported_current_from_log ─┴─▶ calibrate_bench ──▶ BenchCalibration
                                                   │ align (clock offset)
                                                   │ find/pair plateaus, fit_linear
                                                   ▼
                                      Calibration (record) ──save──▶ calibration/NAME.json
                                                         └─ write_calibration_page ──▶ NAME.html

After flights (``ingest --calibration``): :meth:`Calibration.load`,
:func:`check_calibration_vehicle` (with :func:`log_vehicle_id`: the log's
own vehicle id against the record's), :func:`calibration_warnings` (what the
record says about itself, repeated on every apply), :func:`apply_to_log` (or
:func:`apply_calibration` per battery stream), :func:`coverage_warning`, :func:`battery_energy` /
:func:`energy_wh` / :func:`charge_mah`. Without a record use
:func:`identity_calibration`.

Clock convention: ``log_time_s = psu_time_s + clock_offset_s``.
"""

from __future__ import annotations

from .align import ClockAlignment, estimate_clock_offset
from .apply import (
    BatteryEnergy,
    apply_calibration,
    apply_to_log,
    battery_energy,
    calibration_warnings,
    charge_mah,
    check_vehicle,
    coverage_warning,
    energy_wh,
    identity_calibration,
    true_current,
)
from .fit import (
    BenchCalibration,
    LinearFit,
    ReportedCurrent,
    calibrate_bench,
    fit_linear,
    parameter_warnings,
    reported_current_from_log,
    reported_current_from_trace,
)
from .page import write_calibration_page
from .plateaus import Plateau, find_plateaus, noise_sigma, pair_plateaus
from .psu_csv import ColumnInfo, PsuTrace, describe_column, read_psu_csv
from .record import SCHEMA_VERSION, Calibration, PlateauRecord, SourceFile
from .vehicle import check_calibration_vehicle, log_vehicle_id, log_vehicle_ids

__all__ = [
    "SCHEMA_VERSION",
    "BatteryEnergy",
    "BenchCalibration",
    "Calibration",
    "ClockAlignment",
    "ColumnInfo",
    "LinearFit",
    "Plateau",
    "PlateauRecord",
    "PsuTrace",
    "ReportedCurrent",
    "SourceFile",
    "apply_calibration",
    "apply_to_log",
    "battery_energy",
    "calibrate_bench",
    "calibration_warnings",
    "charge_mah",
    "check_calibration_vehicle",
    "check_vehicle",
    "coverage_warning",
    "describe_column",
    "energy_wh",
    "estimate_clock_offset",
    "find_plateaus",
    "fit_linear",
    "identity_calibration",
    "log_vehicle_id",
    "log_vehicle_ids",
    "noise_sigma",
    "pair_plateaus",
    "parameter_warnings",
    "read_psu_csv",
    "reported_current_from_log",
    "reported_current_from_trace",
    "true_current",
    "write_calibration_page",
]
