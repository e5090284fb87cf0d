"""A :class:`~rotequil_logs.report.data.ReportData` from what the pipeline produced.

- :func:`vehicle_traces`: the timeline signals of one
  :class:`~rotequil_logs.pipeline.FlightResult` (propulsion power, altitude,
  ω_C, β, tilt, voltage, current) at full rate;
- :func:`flight_views`: flight results grouped into flights, both vehicles
  together, put on one time axis through a source they share;
- :func:`calibration_infos`: each vehicle's calibration record with the
  SHA-256 of its file.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .data import CalibrationInfo, FlightView, Trace, TraceKind, VehicleFlight

if TYPE_CHECKING:  # pragma: no cover
    from ..pipeline import FlightResult
    from ..streams import Stream

__all__ = [
    "calibration_infos",
    "file_sha256",
    "flight_views",
    "tilt_deg_from_quaternion",
    "traces_from_streams",
    "vehicle_traces",
]


def file_sha256(path: str | Path) -> str | None:
    """SHA-256 (hex) of a file's bytes, ``None`` when it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                digest.update(chunk)
    except OSError:
        return None
    return digest.hexdigest()


def tilt_deg_from_quaternion(qw: Any, qx: Any, qy: Any, qz: Any) -> np.ndarray:
    """Angle between the body z axis (FLU) and the world vertical (ENU), deg.

    The body z axis in the world frame has vertical component
    ``1 − 2 (qx² + qy²)`` for a unit quaternion (body to world).

    Examples
    --------
    >>> import math
    >>> float(tilt_deg_from_quaternion(math.cos(0.25), math.sin(0.25), 0.0, 0.0)[()])  # 0.5 rad about x
    28.64788975654116
    """
    w, x, y, z = (np.asarray(a, dtype=np.float64) for a in (qw, qx, qy, qz))
    norm2 = w * w + x * x + y * y + z * z
    with np.errstate(invalid="ignore", divide="ignore"):
        cz = 1.0 - 2.0 * (x * x + y * y) / norm2
    return np.degrees(np.arccos(np.clip(cz, -1.0, 1.0)))


def _first_with(streams: Mapping[str, Stream], kind: str, columns: Iterable[str]) -> Stream | None:
    from ..streams import stream_kind

    cols = list(columns)
    for name in sorted(streams):
        s = streams[name]
        if stream_kind(name) == kind and all(c in s.valid_columns() for c in cols):
            return s
    return None


def _primary_battery(streams: Mapping[str, Stream]) -> Stream | None:
    from ..flight import primary_battery
    from ..streams import FlightLog

    return primary_battery(FlightLog(source=Path("."), format="", sha256="", duration_s=0.0, streams=streams))


def traces_from_streams(streams: Mapping[str, Stream], *, idle_power_w: float) -> dict[TraceKind, Trace]:
    """The timeline signals found in a flight's canonical streams, at full rate.

    Power is propulsion power: calibrated voltage × current of the primary
    battery minus ``idle_power_w``. Altitude is the local position's ``z_m``
    (else the first pose's). ω_C, β and tilt come from the ``kinematics``
    stream where there is one; tilt otherwise from the attitude quaternion.

    Parameters
    ----------
    streams : Mapping[str, Stream]
        Canonical streams by name (a flight log's, or as read back from a store).
    idle_power_w : float
        The idle power of the calibration applied, W.

    Returns
    -------
    dict
        Trace kind -> :class:`Trace`; kinds not measured are absent.
    """
    out: dict[TraceKind, Trace] = {}
    battery = _primary_battery(streams)
    if battery is not None:
        valid = battery.valid_columns()
        if "voltage_v" in valid:
            out["voltage_v"] = Trace(battery.t_s, battery["voltage_v"])
        if "current_a" in valid:
            out["current_a"] = Trace(battery.t_s, battery["current_a"])
        if "voltage_v" in valid and "current_a" in valid:
            power = battery["voltage_v"] * battery["current_a"] - float(idle_power_w)
            out["power_w"] = Trace(battery.t_s, power)
    pos = _first_with(streams, "local_position", ["z_m"]) or _first_with(streams, "pose", ["z_m"])
    if pos is not None:
        out["altitude_m"] = Trace(pos.t_s, pos["z_m"])
    kin = streams.get("kinematics")
    if kin is not None:
        valid = kin.valid_columns()
        kinds: tuple[TraceKind, ...] = ("omega_rad_s", "beta_deg", "tilt_deg")
        for kind in kinds:
            if kind in valid:
                out[kind] = Trace(kin.t_s, kin[kind])
    if "tilt_deg" not in out:
        att = _first_with(streams, "attitude", ["qw", "qx", "qy", "qz"])
        if att is not None:
            out["tilt_deg"] = Trace(
                att.t_s, tilt_deg_from_quaternion(att["qw"], att["qx"], att["qy"], att["qz"])
            )
    return out


def vehicle_traces(result: FlightResult) -> dict[TraceKind, Trace]:
    """The timeline signals of one vehicle's flight (:func:`traces_from_streams` of its log and kinematics)."""
    streams = dict(result.log.streams)
    kin = getattr(result.kinematics, "stream", None)
    if kin is not None and "kinematics" not in streams:
        streams["kinematics"] = kin
    return traces_from_streams(streams, idle_power_w=float(result.calibration.idle_power_w))


def _shared_offset(first: FlightResult, other: FlightResult) -> float:
    """Shift putting ``other``'s timeline on ``first``'s, through a source both aligned (0 when none)."""
    mine = {a.source: a for a in first.alignment if a.method not in ("none", "primary")}
    for a in other.alignment:
        b = mine.get(a.source)
        if b is not None and a.method not in ("none", "primary"):
            return float(b.offset_s - a.offset_s)  # t_first = t_src + b = (t_other - a) + b
    return 0.0


def flight_views(
    results: Sequence[FlightResult], *, modes: Mapping[str, Any] | None = None
) -> tuple[FlightView, ...]:
    """Group flight results (one per vehicle and flight) into flights, in the order first met.

    Parameters
    ----------
    results : sequence of FlightResult
        What the pipeline produced.
    modes : mapping, optional
        Flight name -> ``(mode, beta_ref_deg)`` overriding what the results
        carry (from the pipeline TOML).
    """
    groups: dict[str, list[FlightResult]] = {}
    for r in results:
        groups.setdefault(r.name, []).append(r)
    views = []
    for name, members in groups.items():
        first = members[0]
        mode, beta = (modes or {}).get(name, (first.mode, first.beta_ref_deg))
        vehicles = tuple(
            VehicleFlight(
                vehicle=r.vehicle,
                traces=vehicle_traces(r),
                phases=tuple(r.phases),
                windows=tuple(r.windows),
                alignment=tuple(r.alignment),
                sources=tuple(r.sources),
                time_offset_s=0.0 if r is first else _shared_offset(first, r),
                calibration=r.calibration_record,
                warnings=tuple(r.warnings),
            )
            for r in members
        )
        views.append(FlightView(name=name, mode=mode, beta_ref_deg=beta, vehicles=vehicles))
    return tuple(views)


def calibration_infos(results: Iterable[FlightResult]) -> tuple[CalibrationInfo, ...]:
    """Each vehicle's calibration record once (identity maps left out), with its file's SHA-256."""
    seen: dict[str, CalibrationInfo] = {}
    for r in results:
        cal = r.calibration
        if getattr(cal, "is_identity", False) or r.vehicle in seen:
            continue
        path = r.calibration_record
        seen[r.vehicle] = CalibrationInfo(path, file_sha256(path) if path else None, cal)
    return tuple(seen.values())
