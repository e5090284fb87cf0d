"""The project's one vocabulary: phase names, flight modes, format names.

Every stage (readers, writers, segmentation, windows, the store, the report and
the simulator) imports these names from here; nothing defines them twice.

Glossary
--------
log
    One recorded file (or ROS 2 bag directory) in any supported format.
source
    A log given to a flight, with its clock offset onto the flight's timeline.
stream
    A time series at its native rate: ``t_s`` plus unit-carrying columns.
signal
    One column of a stream, written ``stream.column``.
flight
    One vehicle's streams over one experiment (one or more sources joined).
phase
    A stretch of a flight's timeline with one name of :data:`PHASE_NAMES`;
    phases tile the timeline with no overlap or gap.
window
    The part of a phase whose statistics are reported (by default the last
    20 s of each hover, the paper's protocol).
campaign
    Several flights (static and rotating, several tether angles, both
    vehicles) analysed together.

Examples
--------
>>> canonical_format("bin")
'dataflash'
>>> canonical_format("ros1")
'ros1'
>>> check_mode("rotating")
'rotating'
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal, get_args

from .errors import ConfigError

__all__ = [
    "FORMAT_ALIASES",
    "FORMAT_NAMES",
    "MODES",
    "PHASE_NAMES",
    "POWER_SOURCES",
    "WRITABLE_FORMATS",
    "BetaSource",
    "FlightMode",
    "FormatName",
    "PhaseName",
    "PowerSource",
    "StreamOrigin",
    "canonical_format",
    "check_mode",
    "check_phase",
]

#: Phase names. ``transit`` is a whole trajectory-only log that neither takes
#: off nor lands inside the recording (e.g. Crazyflie SD-card logs).
PhaseName = Literal["ground", "takeoff", "spinup", "hover", "spindown", "landing", "transit"]
PHASE_NAMES: tuple[PhaseName, ...] = get_args(PhaseName)

#: A static formation (ω_C = 0 throughout) or a rotating one.
FlightMode = Literal["static", "rotating"]
MODES: tuple[FlightMode, ...] = get_args(FlightMode)

#: Format names, one spelling for reading and writing.
FormatName = Literal["ulog", "dataflash", "tlog", "mcap", "ros1", "ros2", "crazyflie"]
FORMAT_NAMES: tuple[FormatName, ...] = get_args(FormatName)

#: Formats the simulator writes (``simulate --format``), in the order it lists them.
WRITABLE_FORMATS: tuple[FormatName, ...] = ("ulog", "dataflash", "tlog", "mcap", "ros1", "ros2")

#: Older spellings accepted on input (the simulator's first writers used them).
FORMAT_ALIASES: Mapping[str, FormatName] = {
    "ulg": "ulog",
    "px4": "ulog",
    "bin": "dataflash",
    "ardupilot": "dataflash",
    "bag": "ros1",
    "rosbag": "ros1",
    "db3": "ros2",
    "usd": "crazyflie",
}

#: Where a window's power comes from: calibrated V·I, or actuator-disk power of the logged thrust.
PowerSource = Literal["electrical", "thrust"]
POWER_SOURCES: tuple[PowerSource, ...] = get_args(PowerSource)

#: Where a tether angle comes from: measured from poses, or the reference the user gave.
#: ``mocap`` and ``onboard`` are the same geometry (vehicle minus payload position); they differ in
#: who located the payload: a system outside the vehicles (motion capture) or the vehicle's own
#: estimator (:data:`StreamOrigin`; :mod:`rotequil_logs.kinematics` lists them all).
BetaSource = Literal["mocap", "onboard", "vehicles", "circle", "reference", "none"]

#: Who produced a stream's values, where its mapping says (``origin`` of a ``[[stream]]`` rule):
#: ``onboard``, the vehicle's own estimator or controller (a Crazyflie's estimate of its payload's
#: position); ``external``, a system outside the vehicle (motion capture).
StreamOrigin = Literal["onboard", "external"]


def canonical_format(name: str) -> FormatName:
    """The one spelling of a format name (aliases such as ``bin`` or ``bag`` accepted).

    Raises
    ------
    ConfigError
        For a name that is neither a format nor an alias; the message lists the formats.
    """
    key = name.strip().lower()
    for fmt in FORMAT_NAMES:
        if key == fmt:
            return fmt
    if key in FORMAT_ALIASES:
        return FORMAT_ALIASES[key]
    raise ConfigError(f"unknown format {name!r}; expected one of {', '.join(FORMAT_NAMES)}.")


def check_mode(mode: str) -> FlightMode:
    """``mode`` as a :data:`FlightMode`, or a :class:`ConfigError` naming the two modes."""
    for m in MODES:
        if mode == m:
            return m
    raise ConfigError(f"unknown flight mode {mode!r}; expected 'static' or 'rotating'.")


def check_phase(name: str) -> PhaseName:
    """``name`` as a :data:`PhaseName`, or a :class:`ConfigError` listing the phases."""
    for p in PHASE_NAMES:
        if name == p:
            return p
    raise ConfigError(f"unknown phase {name!r}; expected one of {', '.join(PHASE_NAMES)}.")
