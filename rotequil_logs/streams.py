"""Canonical streams: what every log turns into at ingest.

Vocabulary (used the same way everywhere in the package):

log
    One recorded file (or ROS 2 bag directory) in any supported format.
stream
    A time series at its native rate from one source topic: ``t_s`` plus
    named columns, e.g. stream ``battery[1]`` with columns ``voltage_v`` and
    ``current_a``.
signal
    One column of a stream, written ``stream.column``
    (``battery[0].current_a``).
flight
    The streams of one vehicle over one log (or several logs joined).

Conventions, converted once by the readers so no later stage asks which
format a signal came from:

* SI units, and the unit is part of the column name (``voltage_v``,
  ``vz_m_s``, ``rotor_speed_rad_s``); dimensionless columns end in
  ``_norm`` (normalised, -1..1) or ``_frac`` (0..1).
* World frame ENU (x east, y north, z up); body frame FLU (x forward,
  y left, z up). Quaternions are scalar-first ``(qw, qx, qy, qz)`` and
  rotate body-FLU vectors into world-ENU.
* Battery current is positive while the battery discharges.
* ``t_s`` is float seconds since the log's start; the absolute start
  (UTC) is on :class:`FlightLog` where the log knows it.
* A missing value (a sentinel such as PX4's ``-1`` current) is ``NaN``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .errors import MissingSignalError
from .vocab import StreamOrigin

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "CANONICAL_COLUMNS",
    "FlightLog",
    "FloatArray",
    "LogMessage",
    "Provenance",
    "Stream",
    "TopicInfo",
    "stream_kind",
]

#: Columns each canonical stream kind may carry, with their meaning.
CANONICAL_COLUMNS: Mapping[str, Mapping[str, str]] = {
    "battery": {
        "voltage_v": "battery terminal voltage, V",
        "current_a": "battery current, A, positive on discharge",
        "firmware_discharged_mah": "charge the firmware says was used, mAh (informational)",
        "remaining_frac": "state of charge estimated by the firmware, 0..1",
        "connected": "1 while the firmware says the battery is connected, 0 otherwise",
    },
    "esc": {
        "current_a": "ESC input current, A",
        "voltage_v": "ESC input voltage, V",
        "rotor_speed_rad_s": "rotor speed, rad/s",
    },
    "local_position": {
        "x_m": "east, m",
        "y_m": "north, m",
        "z_m": "up, m",
        "vx_m_s": "east velocity, m/s",
        "vy_m_s": "north velocity, m/s",
        "vz_m_s": "up velocity, m/s",
    },
    "attitude": {
        "qw": "quaternion scalar part (FLU body to ENU world)",
        "qx": "quaternion x",
        "qy": "quaternion y",
        "qz": "quaternion z",
    },
    "armed": {"armed": "1 while armed, 0 otherwise"},
    "landed": {"landed": "1 while the autopilot says landed, 0 otherwise"},
    "flight_mode": {"mode_id": "autopilot flight-mode number (names in Stream.labels)"},
    "pose": {
        "x_m": "east, m (world ENU; one stream per tracked body, pose[<body>]; Provenance.origin says "
        "when it is the vehicle's own estimate instead)",
        "y_m": "north, m",
        "z_m": "up, m",
        "qw": "quaternion scalar part (FLU body to ENU world)",
        "qx": "quaternion x",
        "qy": "quaternion y",
        "qz": "quaternion z",
    },
    "imu": {
        "gyro_x_rad_s": "angular velocity about body x (FLU), rad/s",
        "gyro_y_rad_s": "angular velocity about body y (FLU), rad/s",
        "gyro_z_rad_s": "angular velocity about body z (FLU), rad/s",
        "accel_x_m_s2": "specific force along body x (FLU), m/s^2",
        "accel_y_m_s2": "specific force along body y (FLU), m/s^2",
        "accel_z_m_s2": "specific force along body z (FLU, +9.81 when level and still), m/s^2",
    },
    "thrust_setpoint": {
        "thrust_x_norm": "commanded thrust along body x (FLU), fraction of maximum",
        "thrust_y_norm": "commanded thrust along body y (FLU), fraction of maximum",
        "thrust_z_norm": "commanded thrust along body z (FLU, up), fraction of maximum",
    },
    "thrust": {"thrust_n": "collective thrust the vehicle's controller commanded, N (along body z, up)"},
    "motor_pwm": {"duty_frac": "motor PWM duty cycle, 0..1 (one stream per motor, motor_pwm[0..3])"},
    "cable": {
        "ux_norm": "unit vector along the cable from the payload to the vehicle, east (world ENU)",
        "uy_norm": "north component of that unit vector",
        "uz_norm": "up component of that unit vector (cos of the cable angle from vertical)",
    },
    "cable_setpoint": {
        "ux_norm": "desired cable direction of the payload controller, payload to vehicle, east",
        "uy_norm": "north component of the desired direction",
        "uz_norm": "up component of the desired direction",
    },
}


def stream_kind(name: str) -> str:
    """Return the kind of a stream name: ``"battery[1]"`` -> ``"battery"``."""
    return name.split("[", 1)[0]


@dataclass(frozen=True, slots=True)
class Provenance:
    """Where a stream came from.

    Attributes
    ----------
    source : str
        Path of the log file as given by the user.
    sha256 : str
        SHA-256 of the source file's bytes (hex).
    topic : str
        Source topic or message type with instance, e.g. ``battery_status[1]``.
    fields : Mapping[str, str]
        Canonical column -> the source-field expression it was computed from.
    origin : {"onboard", "external"} or None
        Who produced the values, where the mapping rule says (its ``origin``):
        ``"onboard"``, the vehicle's own estimator or controller (a Crazyflie's
        estimate of its payload's position); ``"external"``, a system outside
        the vehicle (motion capture). None where the rule does not say: a
        ``pose[<body>]`` stream is then a tracked body, the kind's convention.
    """

    source: str
    sha256: str
    topic: str
    fields: Mapping[str, str] = field(default_factory=dict)
    origin: StreamOrigin | None = None


@dataclass(frozen=True, slots=True)
class Stream:
    """One canonical time series at its native rate.

    Attributes
    ----------
    name : str
        Canonical stream name (``battery[0]``, ``attitude``...).
    t_s : numpy.ndarray
        Sample times, float64 seconds since the log's start, non-decreasing.
    columns : Mapping[str, numpy.ndarray]
        float64 arrays of the same length as ``t_s``; NaN marks a missing value.
    provenance : Provenance
        Source file, topic and fields.
    labels : Mapping[str, Mapping[int, str]]
        Optional names for enumerated columns (``mode_id`` -> mode names).
    """

    name: str
    t_s: FloatArray
    columns: Mapping[str, FloatArray]
    provenance: Provenance
    labels: Mapping[str, Mapping[int, str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.t_s)
        for col, values in self.columns.items():
            if len(values) != n:
                raise ValueError(f"stream {self.name}: column {col} has {len(values)} samples, t_s has {n}")

    def __getitem__(self, column: str) -> FloatArray:
        try:
            return self.columns[column]
        except KeyError:
            raise MissingSignalError(
                f"stream {self.name} has no column {column!r}; it has {', '.join(self.columns)}."
            ) from None

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def kind(self) -> str:
        """Stream kind without instance (``battery``)."""
        return stream_kind(self.name)

    @property
    def rate_hz(self) -> float:
        """Mean sample rate in Hz (0 for fewer than two samples)."""
        if len(self.t_s) < 2:
            return 0.0
        span = float(self.t_s[-1] - self.t_s[0])
        return (len(self.t_s) - 1) / span if span > 0 else 0.0

    def valid_columns(self) -> list[str]:
        """Columns with at least one finite value."""
        return [c for c, v in self.columns.items() if _any_finite(v)]

    def to_pandas(self) -> pd.DataFrame:
        """Return the stream as a DataFrame with a ``t_s`` column."""
        import pandas as pd

        return pd.DataFrame({"t_s": self.t_s, **dict(self.columns)})


@dataclass(frozen=True, slots=True)
class TopicInfo:
    """One source topic (or message type) of a log.

    Attributes
    ----------
    name : str
        Topic name with instance where the format has instances.
    count : int
        Number of messages.
    rate_hz : float
        Mean message rate, Hz.
    type : str
        Message type name where the format has one, else ``""``.
    """

    name: str
    count: int
    rate_hz: float
    type: str = ""


@dataclass(frozen=True, slots=True)
class LogMessage:
    """A text message the vehicle logged.

    Attributes
    ----------
    t_s : float
        Seconds since the log's start.
    level : str
        Severity name (``info``, ``warning``, ``error``...).
    text : str
        The message.
    """

    t_s: float
    level: str
    text: str


@dataclass(frozen=True)
class FlightLog:
    """Everything one log holds, in canonical form.

    Attributes
    ----------
    source : pathlib.Path
        The log as the user named it.
    format : str
        Reader name (``ulog``, ``dataflash``, ``tlog``, ``mcap``, ``ros1``, ``ros2``).
    sha256 : str
        SHA-256 of the file (for a directory: of its files, in name order).
    duration_s : float
        Log duration, s.
    start_utc : datetime or None
        Absolute time of ``t_s = 0`` (UTC) where the log knows it.
    topics : tuple of TopicInfo
        Every source topic with its message count and rate.
    streams : Mapping[str, Stream]
        Canonical streams by name.
    parameters : Mapping[str, float | int | str]
        Parameters as logged at start (``BAT1_A_PER_V``...).
    parameter_changes : tuple of (t_s, name, value)
        Parameters changed during the log.
    messages : tuple of LogMessage
        Text messages.
    warnings : tuple of str
        Damage and oddities found while reading, one sentence each.
    metadata : Mapping[str, str]
        Free-form facts (autopilot, hardware, software version, vehicle id).
    details : Mapping[str, Any]
        Format-specific structured facts, JSON-ready (for a Crazyflie log: its
        event types, CRC status and ring-buffer gaps); ``info`` shows them.
    pose_source_note : str
        The one of ``warnings`` in which the reader says the log has no battery
        data and was read as a pose source instead (the ROS and MCAP readers'
        "no battery data ...; read as a pose/IMU source: ..."), or ``""``. It
        is the reader's statement of the log's role, as data: a warning while
        the log stands for a vehicle's own, moot once it joins a vehicle's
        flight as a pose source, where
        :func:`~rotequil_logs.pipeline.process_flight` leaves it out.
    """

    source: Path
    format: str
    sha256: str
    duration_s: float
    start_utc: datetime | None = None
    topics: tuple[TopicInfo, ...] = ()
    streams: Mapping[str, Stream] = field(default_factory=dict)
    parameters: Mapping[str, float | int | str] = field(default_factory=dict)
    parameter_changes: tuple[tuple[float, str, float | int | str], ...] = ()
    messages: tuple[LogMessage, ...] = ()
    warnings: tuple[str, ...] = ()
    metadata: Mapping[str, str] = field(default_factory=dict)
    details: Mapping[str, Any] = field(default_factory=dict)
    pose_source_note: str = ""

    def __iter__(self) -> Iterator[Stream]:
        return iter(self.streams.values())

    def stream(self, name: str) -> Stream:
        """Return stream ``name`` or raise :class:`MissingSignalError` naming those present."""
        try:
            return self.streams[name]
        except KeyError:
            have = ", ".join(self.streams) or "none"
            raise MissingSignalError(
                f"{self.source}: no canonical stream {name!r}; streams found: {have}."
            ) from None

    def streams_of(self, kind: str) -> list[Stream]:
        """All streams of one kind (every battery instance...), in name order."""
        return [s for n, s in sorted(self.streams.items()) if stream_kind(n) == kind]

    def signals(self) -> list[str]:
        """Canonical signals with at least one valid value, as ``stream.column``."""
        return [f"{s.name}.{c}" for s in self.streams.values() for c in s.valid_columns()]

    def has_signal(self, kind: str, column: str) -> bool:
        """True when any stream of ``kind`` has a valid value in ``column``."""
        return any(column in s.valid_columns() for s in self.streams_of(kind))

    def summary(self) -> dict[str, Any]:
        """JSON-ready description (the ``info`` command's document)."""
        return {
            "source": str(self.source),
            "format": self.format,
            "sha256": self.sha256,
            "duration_s": _finite_or_none(self.duration_s),
            "start_utc": self.start_utc.isoformat() if self.start_utc else None,
            "topics": [
                {"name": t.name, "type": t.type, "count": t.count, "rate_hz": round(t.rate_hz, 6)}
                for t in self.topics
            ],
            "signals": self.signals(),
            "streams": {
                s.name: {
                    "samples": len(s),
                    "rate_hz": round(s.rate_hz, 6),
                    "from": s.provenance.topic,
                    "columns": s.valid_columns(),
                }
                for s in self.streams.values()
            },
            "parameters": len(self.parameters),
            "messages": len(self.messages),
            "metadata": dict(self.metadata),
            "warnings": list(self.warnings),
            "details": dict(self.details),
        }


#: Values per step of :func:`_any_finite`: it stops at the first chunk holding a finite value.
_FINITE_CHUNK = 1 << 14


def _any_finite(v: npt.ArrayLike) -> bool:
    """``numpy.isfinite(v).any()``, chunk by chunk with one small buffer, stopping at the first finite value."""
    a = np.asarray(v)
    if a.ndim != 1 or a.size <= _FINITE_CHUNK or a.dtype.kind != "f":
        return bool(np.isfinite(a).any())
    buf = np.empty(_FINITE_CHUNK, dtype=bool)
    for start in range(0, a.size, _FINITE_CHUNK):
        part = a[start : start + _FINITE_CHUNK]
        hit = buf[: part.size]
        np.isfinite(part, out=hit)
        if hit.any():
            return True
    return False


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None
