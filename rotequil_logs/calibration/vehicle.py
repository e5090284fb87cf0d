"""Which vehicle a log belongs to, and whether a calibration record may be applied to it.

Users name vehicles (``quad1``); logs carry an identity of their own. The
readers put it in :attr:`~rotequil_logs.streams.FlightLog.metadata` and
:attr:`~rotequil_logs.streams.FlightLog.parameters`:

===============  ===========================================  ======================
format           where                                        id written here
===============  ===========================================  ======================
PX4 ULog         ``metadata["vehicle_uuid"]`` (``sys_uuid``)   ``sys_uuid=<uuid>``
                 parameter ``MAV_SYS_ID``                      ``sysid=<n>``
MAVLink tlog     ``metadata["system_id"]`` (the system read)   ``sysid=<n>``
DataFlash        parameter ``SYSID_THISMAV``                   ``sysid=<n>``
ROS 1/2, MCAP    ``metadata["bodies"]`` of a vehicle log       ``ros_namespace=<ns>``
===============  ===========================================  ======================

An id is ``kind=value``; ids of different kinds are never compared (a record
fitted on a ULog bench log knows the vehicle's ``sys_uuid`` and perhaps its
``sysid``, so a tlog of the same vehicle is checked by ``sysid``). A record
stores the ids of its bench log in
:attr:`~rotequil_logs.calibration.record.Calibration.vehicle_ids`. A ROS
namespace is a name, so it is also compared with the record's vehicle name;
uuids and system ids only ever *match* a name (the simulator writes the
vehicle's name as its ``sys_uuid``), they never contradict one.

Examples
--------
>>> from pathlib import Path
>>> from rotequil_logs.streams import FlightLog
>>> log = FlightLog(source=Path("f.ulg"), format="ulog", sha256="", duration_s=1.0,
...                 metadata={"vehicle_uuid": "quad2"}, parameters={"MAV_SYS_ID": 2})
>>> log_vehicle_id(log), log_vehicle_ids(log)
('sys_uuid=quad2', ('sys_uuid=quad2', 'sysid=2'))
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence

from ..errors import CalibrationError
from ..streams import FlightLog
from .record import Calibration

__all__ = ["check_calibration_vehicle", "log_vehicle_id", "log_vehicle_ids"]

#: Body names that are never a vehicle (the payload of the tethered formation).
_NOT_VEHICLES = frozenset({"payload"})
#: ``--vehicle 2`` / ``sysid2`` picks a system of a tlog (as the tlog reader reads it): an id, not a name.
_SYSID_SELECTOR = re.compile(r"^\s*(?:sysid|sys|system)?\s*[_#-]?\s*(\d+)\s*$", re.IGNORECASE)


def _sysid(value: float | int | str | None) -> str | None:
    """A MAVLink system id from a parameter value (1–255), else None."""
    if value is None or isinstance(value, bool):
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(v) or v != int(v) or not 1 <= v <= 255:
        return None
    return f"sysid={int(v)}"


def _ros_namespace(metadata: Mapping[str, str]) -> str | None:
    if metadata.get("source_role") != "vehicle":
        return None  # a motion-capture or pose-only source names many bodies, not its vehicle
    bodies = [b.strip() for b in metadata.get("bodies", "").split(",") if b.strip()]
    vehicles = [b for b in bodies if b not in _NOT_VEHICLES]
    if len(vehicles) == 1:
        return vehicles[0]
    chosen = metadata.get("vehicle")  # several namespaces: the one the reader kept (--vehicle)
    return chosen if chosen in vehicles else None


def log_vehicle_ids(log: FlightLog) -> tuple[str, ...]:
    """Every vehicle identity the log carries, most specific first, as ``kind=value``.

    Parameters
    ----------
    log : FlightLog
        A log as :func:`rotequil_logs.ingest.open_log` returns it.

    Returns
    -------
    tuple of str
        ``sys_uuid=…`` (PX4), ``sysid=N`` (tlog system read, or the
        ``MAV_SYS_ID`` / ``SYSID_THISMAV`` parameter), ``ros_namespace=…``
        (a ROS vehicle log with one vehicle namespace); empty when the log
        names no vehicle.
    """
    meta = log.metadata
    ids: list[str] = []
    uuid = meta.get("vehicle_uuid", "").strip()
    if uuid:
        ids.append(f"sys_uuid={uuid}")
    sysid = _sysid(meta.get("system_id"))
    if sysid is None:
        for name in ("MAV_SYS_ID", "SYSID_THISMAV"):
            sysid = _sysid(log.parameters.get(name))
            if sysid is not None:
                break
    if sysid is not None:
        ids.append(sysid)
    ns = _ros_namespace(meta)
    if ns is not None:
        ids.append(f"ros_namespace={ns}")
    return tuple(ids)


def log_vehicle_id(log: FlightLog) -> str | None:
    """The log's own vehicle identity (the most specific of :func:`log_vehicle_ids`), or None."""
    ids = log_vehicle_ids(log)
    return ids[0] if ids else None


def _describe(vehicle_id: str) -> str:
    kind, _, value = vehicle_id.partition("=")
    label = {"sys_uuid": "PX4 sys_uuid", "sysid": "MAVLink system id", "ros_namespace": "ROS namespace"}
    return f"{label.get(kind, kind)} {value!r}"


def _verdict(calibration: Calibration, log_vehicle: str) -> bool | None:
    """True: the id is the record's vehicle; False: another vehicle; None: cannot tell."""
    kind, sep, value = log_vehicle.partition("=")
    if not sep:
        kind, value = "name", log_vehicle
    if log_vehicle in calibration.vehicle_ids or value == calibration.vehicle:
        return True
    same_kind = [v for v in calibration.vehicle_ids if v.partition("=")[0] == kind]
    if same_kind or kind in {"ros_namespace", "name"}:
        return False
    return None


def check_calibration_vehicle(
    calibration: Calibration,
    *,
    log_vehicle: str | Sequence[str] | None,
    requested: str | None,
    force: bool,
    source: str = "",
    record: str = "",
) -> list[str]:
    """Refuse a calibration record made for another vehicle than the log's; return the warnings.

    Parameters
    ----------
    calibration : Calibration
        The record about to be applied.
    log_vehicle : str, sequence of str, or None
        The log's own identity, :func:`log_vehicle_id` (``kind=value``; a
        bare name is compared with the record's name). :func:`log_vehicle_ids`
        checks every kind the log carries: a match by any id accepts, else
        a contradiction by any id refuses.
    requested : str or None
        The vehicle the user named (``--vehicle``), if any. A MAVLink system
        id (``2``, ``sysid2``: which system of a tlog to read) names no
        vehicle; the log's id, which then is that system's, is checked.
    force : bool
        ``--force-calibration``: apply it anyway, with a warning.
    source : str
        The log, for messages.
    record : str
        The record's file, for messages.

    Returns
    -------
    list of str
        Warnings to show and store with the flight: one when a mismatch was
        overridden (by ``force``, or by ``requested`` naming the record's
        vehicle while the log's id says otherwise); empty when all agree or
        for the identity record.

    Raises
    ------
    CalibrationError
        ``requested`` names another vehicle than the record, or the log's id
        belongs to another vehicle and ``requested`` does not name the
        record's vehicle, and ``force`` is False.

    Examples
    --------
    >>> cal = Calibration(vehicle="quad1", slope=0.95, offset_a=0.2, vehicle_ids=("sys_uuid=quad1",))
    >>> check_calibration_vehicle(cal, log_vehicle="sys_uuid=quad1", requested=None, force=False)
    []
    >>> check_calibration_vehicle(cal, log_vehicle="sys_uuid=quad2", requested=None, force=False)
    Traceback (most recent call last):
    ...
    rotequil_logs.errors.CalibrationError: the log names its vehicle by PX4 sys_uuid 'quad2' but the calibration record is for 'quad1' (seen on its bench log as PX4 sys_uuid 'quad1'); pass the record of this vehicle, or --vehicle quad1 if this log really is quad1's, or --force-calibration.
    """
    if calibration.is_identity:
        return []
    where = f"{source}: " if source else ""
    rec = f"the calibration record {record}" if record else "the calibration record"
    name = calibration.vehicle
    if requested is not None and requested != name and _SYSID_SELECTOR.match(requested):
        requested = None  # it chose which system of a tlog to read; the log's sysid is checked below
    if requested is not None and requested != name:
        if not force:
            raise CalibrationError(
                f"{where}{rec} is for vehicle {name!r}, not {requested!r}; pass the record of {requested}, "
                f"or --force-calibration to apply {name}'s record anyway."
            )
        return [
            f"{where}{rec} of vehicle {name!r} was applied to vehicle {requested!r} "
            "because --force-calibration said so; its current map and idle power may be wrong for this vehicle."
        ]
    ids = (log_vehicle,) if isinstance(log_vehicle, str) else tuple(log_vehicle or ())
    verdicts = [(v, _verdict(calibration, v)) for v in ids]
    if not verdicts or any(ok for _, ok in verdicts) or all(ok is None for _, ok in verdicts):
        return []
    other = next(v for v, ok in verdicts if ok is False)
    kind = other.partition("=")[0]
    seen = [_describe(v) for v in calibration.vehicle_ids if v.partition("=")[0] == kind]
    also = f" (seen on its bench log as {', '.join(seen)})" if seen else ""
    names = _describe(other) if "=" in other else repr(other)
    if requested == name:
        return [
            f"{where}the log names its vehicle by {names} but --vehicle {name} says it is {name!r}; "
            f"{rec} of {name!r}{also} was applied as asked."
        ]
    if not force:
        raise CalibrationError(
            f"{where}the log names its vehicle by {names} but {rec} is for {name!r}{also}; "
            f"pass the record of this vehicle, or --vehicle {name} if this log really is {name}'s, "
            "or --force-calibration."
        )
    return [
        f"{where}the log names its vehicle by {names} but {rec} of {name!r}{also} was applied "
        "because --force-calibration said so; its current map and idle power may be wrong for this vehicle."
    ]
