"""Exporters: a :class:`~rotequil_logs.sim.flight.FlightSim` into log files, one format each.

A :class:`FlightSim` holds every signal in canonical form (SI, ENU/FLU, current positive on
discharge, seconds of simulation). Each exporter converts it into one format's conventions —
PX4 ULog is NED/FRD with microseconds since boot; ROS is REP-103 with a negative
``BatteryState`` current; DataFlash and MAVLink have their own units — and writes one log per
vehicle; some formats can also write the motion-capture recording. :data:`EXPORTERS` is the one
registry, format name → :class:`Exporter`; :func:`export_flight` writes the logs it names plus
``truth.json`` beside them.

Formats
-------
Names are :data:`rotequil_logs.vocab.WRITABLE_FORMATS` (the readers' names); the older
spellings ``bin`` and ``bag`` are accepted as aliases (:func:`rotequil_logs.vocab.canonical_format`).

``ulog``
    PX4 ULog (``.ulg``), written with :mod:`rotequil_logs.sim.ulog_writer`.
``dataflash`` (``.bin``), ``tlog``, ``mcap``, ``ros1`` (``.bag``), ``ros2``
    ArduPilot DataFlash, MAVLink telemetry log, MCAP (ROS 2), ROS 1 bag and ROS 2 bag
    (sqlite3 storage; :func:`ros2_exporter` for mcap storage): the conversions live in
    :mod:`rotequil_logs.sim.export_formats` (which says what each file holds), imported when
    first used; a format whose writer module or library is missing raises
    :class:`WriterUnavailableError` from its ``check``.
Motion capture
    Written by the ROS formats as ``geometry_msgs/PoseStamped`` on
    ``/vrpn_client_node/<body>/pose`` (the VRPN client's layout), with
    :mod:`rotequil_logs.sim.ros_writers`, as a recording of its own (the mocap computer's,
    on its own clock); formats without a mocap recording use the ROS 1 bag
    (:data:`MOCAP_FALLBACK`).
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Literal, get_args

import numpy as np
import numpy.typing as npt

from ..atomic import write_text_atomic
from ..errors import ConfigError, RotequilError
from ..frames import Q_FLU_TO_FRD, Q_NED_TO_ENU, quat_multiply, yaw_deg
from ..vocab import FormatName, canonical_format
from .flight import FlightSim, VehicleTrack, WrittenLog

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "EXPORTERS",
    "MOCAP_FALLBACK",
    "ExportResult",
    "Exporter",
    "OutputWriteError",
    "UnknownOutputFormatError",
    "WriterUnavailableError",
    "enu_flu_to_ned_frd",
    "enu_to_ned",
    "export_flight",
    "get_exporter",
    "ros2_exporter",
    "write_json_atomic",
]

#: Storage plugins of a ROS 2 bag.
Ros2Storage = Literal["sqlite3", "mcap"]
#: Format whose mocap writer is used when the chosen format has none.
MOCAP_FALLBACK: FormatName = "ros1"
#: Mocap topic of one body (ROS), the VRPN client's layout.
MOCAP_TOPIC = "/vrpn_client_node/{body}/pose"


class WriterUnavailableError(RotequilError, NotImplementedError):
    """The writer of an output format is not available (yet) in this installation."""


class UnknownOutputFormatError(RotequilError, ValueError):
    """An output format name no exporter has."""


class OutputWriteError(RotequilError, OSError):
    """An output file or directory cannot be written."""


VehicleWriter = Callable[[FlightSim, Path, str, Sequence[str]], list[WrittenLog]]
MocapWriter = Callable[[FlightSim, Path, str], WrittenLog]


@dataclass(frozen=True, slots=True)
class Exporter:
    """One output format.

    Attributes
    ----------
    name : FormatName
        Format name (:data:`rotequil_logs.vocab.WRITABLE_FORMATS`).
    description : str
        Human name.
    suffix : str
        File suffix of a vehicle log (``""`` for a bag directory).
    write_logs : callable
        ``write_logs(flight, out_dir, stem, vehicles) -> [WrittenLog]``: one log per vehicle
        named ``{stem}_{vehicle}{suffix}`` in ``out_dir``.
    write_mocap : callable or None
        ``write_mocap(flight, out_dir, stem) -> WrittenLog``, or None when the format has no
        motion-capture recording.
    check : callable
        Raises :class:`WriterUnavailableError` when the writer cannot be used; cheap (no
        simulation needed), so a command can fail before simulating.
    """

    name: FormatName
    description: str
    suffix: str
    write_logs: VehicleWriter
    write_mocap: MocapWriter | None
    check: Callable[[], None]


@dataclass(frozen=True, slots=True)
class ExportResult:
    """What :func:`export_flight` wrote.

    Attributes
    ----------
    logs : tuple of WrittenLog
        The vehicle logs, then the mocap log if written.
    truth_path : pathlib.Path
        ``truth.json``.
    skipped : tuple of dict
        Outputs asked for but not written: ``{"what", "reason"}``.
    """

    logs: tuple[WrittenLog, ...]
    truth_path: Path
    skipped: tuple[dict[str, str], ...]


# ----------------------------------------------------------------------------- conventions
def enu_to_ned(xyz_enu: npt.ArrayLike) -> FloatArray:
    """ENU vectors (..., 3) to NED: (e, n, u) → (n, e, −u).

    Examples
    --------
    >>> enu_to_ned([1.0, 2.0, 3.0]).tolist()
    [2.0, 1.0, -3.0]
    """
    v = np.asarray(xyz_enu, dtype=np.float64)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def enu_flu_to_ned_frd(q_enu_flu: npt.ArrayLike) -> FloatArray:
    """Attitude quaternions FLU→ENU (canonical) into FRD→NED (PX4, MAVLink), with ``w >= 0``.

    The inverse of :func:`rotequil_logs.frames.ned_frd_to_enu_flu`; both frame changes are
    half-turns, so the same products undo them.

    Examples
    --------
    >>> import numpy as np
    >>> from rotequil_logs.frames import ned_frd_to_enu_flu
    >>> q = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    >>> bool(np.allclose(ned_frd_to_enu_flu(enu_flu_to_ned_frd(q)), q))
    True
    """
    q = quat_multiply(quat_multiply(Q_NED_TO_ENU, q_enu_flu), Q_FLU_TO_FRD)
    return np.asarray(np.where(q[..., :1] < 0.0, -q, q), dtype=np.float64)


def write_json_atomic(path: Path, document: Any) -> Path:
    """Write ``document`` as indented JSON to ``path`` through a temporary file and a rename."""
    return write_text_atomic(path, json.dumps(document, indent=2, allow_nan=False) + "\n")


def _log_slice(v: VehicleTrack) -> slice:
    t = v.t_s
    i0 = int(np.searchsorted(t, v.log_start_s - 1e-9))
    i1 = int(np.searchsorted(t, v.log_end_s + 1e-9))
    return slice(i0, i1)


def _events(t: FloatArray, flag: npt.NDArray[np.bool_]) -> tuple[list[float], list[float]]:
    """Times where ``flag`` rises and falls."""
    f = flag.astype(np.int8)
    d = np.diff(f)
    return [float(x) for x in t[1:][d > 0]], [float(x) for x in t[1:][d < 0]]


# ----------------------------------------------------------------------------- PX4 ULog
def ulog_topics(flight: FlightSim, vehicle: str) -> dict[str, Any]:
    """The PX4 topics, parameters, info and messages of one vehicle's ULog.

    Everything in PX4 conventions: positions and velocities NED, attitude FRD→NED, thrust
    setpoint normalised in body FRD, timestamps in microseconds since boot, battery current
    as the (uncalibrated) sensor reports it.

    Parameters
    ----------
    flight : FlightSim
        The simulated flight.
    vehicle : str
        Vehicle name.

    Returns
    -------
    dict
        ``topics``, ``start_timestamp_us``, ``parameters``, ``info``, ``messages`` for
        :func:`~rotequil_logs.sim.ulog_writer.write_ulog`, and ``start_sim_s``, ``end_sim_s``.
    """
    from .ulog_writer import LoggedText

    v = flight.vehicle(vehicle)
    f32 = np.float32
    sl = _log_slice(v)
    t = v.t_s[sl]
    boot = v.boot_time_s

    def us(times: FloatArray) -> npt.NDArray[np.uint64]:
        return np.round((boot + times) * 1e6).astype(np.uint64)

    pos = enu_to_ned(v.est_position_m[sl])
    vel = enu_to_ned(v.est_velocity_m_s[sl])
    q = enu_flu_to_ned_frd(v.est_attitude_q[sl])
    yaw_enu = np.radians(yaw_deg(v.est_attitude_q[sl]))
    heading_ned = np.angle(np.exp(1j * (np.pi / 2 - yaw_enu)))  # NED yaw from north, wrapped
    thrust_norm = np.linalg.norm(v.thrust_setpoint_n[sl], axis=1) / flight.max_thrust_n

    bl = v.battery_log
    tb = bl.t_s
    every = max(1, round(float(tb[1] - tb[0]) / float(t[1] - t[0]))) if tb.size > 1 and t.size > 1 else 1
    slow = slice(0, t.size, every)  # the battery rate, on the simulation grid
    ts = t[slow]
    volt_slow = np.interp(ts, tb, bl.voltage_v)
    k = np.clip(np.searchsorted(v.t_s, ts), 0, v.t_s.size - 1)
    prop_current = v.propulsion_power_w[k] / v.battery.voltage_v[k]
    rotors = flight.system.rotors
    rpm = np.round(v.rotor_speed_rad_s[k] * 60.0 / (2.0 * np.pi)).astype(np.int32)
    armed = v.armed[sl][slow]
    landed = v.landed[sl][slow]
    tg = t[:: max(1, round(1.0 / float(t[1] - t[0])))] if t.size > 1 else t
    utc0_us = round(flight.start_utc.timestamp() * 1e6)

    topics: dict[str, dict[str, npt.NDArray[Any]]] = {
        "battery_status": {
            "timestamp": us(tb),
            "connected": np.ones(tb.size, np.bool_),
            "voltage_v": bl.voltage_v.astype(f32),
            "current_a": bl.current_a.astype(f32),
            "discharged_mah": bl.discharged_mah.astype(f32),
            "remaining": bl.remaining_frac.astype(f32),
            "cell_count": np.full(tb.size, v.hardware.powertrain.battery.cells, np.uint8),
        },
        "esc_status": {
            "timestamp": us(ts),
            "esc_count": np.full(ts.size, rotors, np.uint8),
            **{f"esc[{j}].esc_rpm": rpm[:, j] for j in range(rotors)},
            **{f"esc[{j}].esc_voltage": volt_slow.astype(f32) for j in range(rotors)},
            **{f"esc[{j}].esc_current": (prop_current / rotors).astype(f32) for j in range(rotors)},
        },
        "vehicle_attitude": {"timestamp": us(t), **{f"q[{j}]": q[:, j].astype(f32) for j in range(4)}},
        "vehicle_local_position": {
            "timestamp": us(t),
            "x": pos[:, 0].astype(f32),
            "y": pos[:, 1].astype(f32),
            "z": pos[:, 2].astype(f32),
            "vx": vel[:, 0].astype(f32),
            "vy": vel[:, 1].astype(f32),
            "vz": vel[:, 2].astype(f32),
            "heading": heading_ned.astype(f32),
            "xy_valid": np.ones(t.size, np.bool_),
            "z_valid": np.ones(t.size, np.bool_),
        },
        "vehicle_thrust_setpoint": {
            "timestamp": us(t),
            "xyz[0]": np.zeros(t.size, f32),
            "xyz[1]": np.zeros(t.size, f32),
            "xyz[2]": (-thrust_norm).astype(f32),
        },
        "vehicle_status": {
            "timestamp": us(ts),
            "arming_state": np.where(armed, 2, 1).astype(np.uint8),  # ARMING_STATE_ARMED / STANDBY
            "nav_state": np.where(armed, 14, 2).astype(np.uint8),  # OFFBOARD while flying, else POSCTL
        },
        "vehicle_land_detected": {"timestamp": us(ts), "landed": landed.astype(np.bool_)},
        "sensor_gps": {
            "timestamp": us(tg),
            "time_utc_usec": (utc0_us + np.round(tg * 1e6)).astype(np.uint64),
            "fix_type": np.full(tg.size, 3, np.uint8),
        },
    }
    arm_up, arm_down = _events(t, v.armed[sl])
    off_ground, on_ground = _events(t, ~v.landed[sl])
    messages = [
        LoggedText(int(us(np.array([x]))[0]), "[commander] Armed by external command") for x in arm_up
    ]
    messages += [LoggedText(int(us(np.array([x]))[0]), "[commander] Takeoff detected") for x in off_ground]
    messages += [LoggedText(int(us(np.array([x]))[0]), "[commander] Landing detected") for x in on_ground]
    messages += [LoggedText(int(us(np.array([x]))[0]), "[commander] Disarmed by landing") for x in arm_down]
    pack = v.hardware.powertrain.battery
    return {
        "topics": topics,
        "start_timestamp_us": int(us(t[:1])[0]),
        "parameters": {
            "BAT1_N_CELLS": int(pack.cells),
            "BAT1_CAPACITY": float(pack.capacity_ah * 1000.0),
            "BAT1_R_INTERNAL": -1.0,
            "SYS_AUTOSTART": 4001,
        },
        "info": {
            "sys_name": "PX4",
            "ver_hw": "ROTEQUIL_SIM",
            "sys_uuid": vehicle,
            "rotequil_sim_flight": flight.name,
            "rotequil_sim_seed": str(flight.seed),
        },
        "messages": sorted(messages, key=lambda m: m.timestamp_us),
        "start_sim_s": float(t[0]),
        "end_sim_s": float(t[-1]),
    }


def _write_ulog_logs(
    flight: FlightSim, out_dir: Path, stem: str, vehicles: Sequence[str]
) -> list[WrittenLog]:
    from .ulog_writer import write_ulog

    out = []
    for name in vehicles:
        spec = ulog_topics(flight, name)
        path = write_ulog(
            out_dir / f"{stem}_{name}.ulg",
            spec["topics"],
            start_timestamp_us=spec["start_timestamp_us"],
            parameters=spec["parameters"],
            info=spec["info"],
            messages=spec["messages"],
        )
        out.append(WrittenLog(path, "ulog", "vehicle", name, spec["start_sim_s"], spec["end_sim_s"]))
    return out


# ----------------------------------------------------------------------------- other formats
def _require(module: str, fmt: str) -> ModuleType:
    """Import a writer module, or raise :class:`WriterUnavailableError` naming the format."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name != module:
            raise
        raise WriterUnavailableError(
            f"format {fmt} writer not available yet: this installation has no {module}; "
            "write --format ulog instead, or update rotequil-logs"
        ) from None


def _needs(fmt: FormatName, module: str, packages: Sequence[str]) -> Callable[[], None]:
    """``check`` of a format: its writer module and the third-party packages the writer uses."""

    def check() -> None:
        _require(module, fmt)
        for pkg in packages:
            if importlib.util.find_spec(pkg) is None:
                raise WriterUnavailableError(
                    f"format {fmt} writer not available: it needs the Python package {pkg}, which is not "
                    f"installed; install it (pip install {pkg.replace('_', '-')}) or write --format ulog instead"
                )

    return check


def _lazy(function: str, **options: Any) -> VehicleWriter:
    """A :data:`VehicleWriter` calling ``export_formats.<function>`` (imported when first used)."""

    def write(flight: FlightSim, out_dir: Path, stem: str, vehicles: Sequence[str]) -> list[WrittenLog]:
        from . import export_formats

        result: list[WrittenLog] = getattr(export_formats, function)(
            flight, out_dir, stem, vehicles, **options
        )
        return result

    return write


_ROS = "rotequil_logs.sim.ros_writers"


def _mocap_messages(flight: FlightSim) -> list[Any]:
    ros = _require(_ROS, "mocap")
    m = flight.mocap
    if m is None:  # pragma: no cover - callers check
        raise WriterUnavailableError("this flight was simulated without motion capture")
    stamps_ns = np.round(m.stamp_utc_s * 1e9).astype(np.int64)
    out = []
    for body in m.bodies:
        topic = MOCAP_TOPIC.format(body=body)
        pos, q = m.positions_m[body], m.attitudes_q[body]
        for i, ns in enumerate(stamps_ns.tolist()):
            data = ros.pose_stamped(ns, pos[i], q[i], frame_id="world")
            out.append(ros.RosMessage(topic, "geometry_msgs/msg/PoseStamped", ns, data))
    return out


def _mocap_writer(
    fmt: FormatName, suffix: str, write: Callable[[ModuleType, Path, list[Any]], Path]
) -> MocapWriter:
    def writer(flight: FlightSim, out_dir: Path, stem: str) -> WrittenLog:
        ros = _require(_ROS, fmt)
        m = flight.mocap
        if m is None:
            raise WriterUnavailableError("this flight was simulated without motion capture; pass mocap")
        path = write(ros, out_dir / f"{stem}_mocap{suffix}", _mocap_messages(flight))
        return WrittenLog(path, fmt, "mocap", None, float(m.t_s[0]), float(m.t_s[-1]), m.clock_error_s)

    return writer


def _write_bag(ros: ModuleType, path: Path, msgs: list[Any]) -> Path:
    result: Path = ros.write_ros1_bag(path, msgs)
    return result


def _write_mcap(ros: ModuleType, path: Path, msgs: list[Any]) -> Path:
    result: Path = ros.write_mcap_ros2(path, msgs)
    return result


def _write_ros2(ros: ModuleType, path: Path, msgs: list[Any], *, storage: Ros2Storage = "sqlite3") -> Path:
    if path.exists():
        import shutil

        shutil.rmtree(path)
    result: Path = ros.write_ros2_bag(path, msgs, storage=storage)
    return result


def _ok() -> None:
    return None


def ros2_exporter(storage: Ros2Storage = "sqlite3") -> Exporter:
    """The ``ros2`` exporter with a storage plugin: ``sqlite3`` (the registry's) or ``mcap``.

    Parameters
    ----------
    storage : {"sqlite3", "mcap"}, optional
        Storage of the bag directories (vehicle logs and mocap): ``metadata.yaml`` plus a
        ``.db3`` or an ``.mcap`` file.

    Returns
    -------
    Exporter

    Raises
    ------
    UnknownOutputFormatError
        For another storage name.
    """
    if storage not in get_args(Ros2Storage):
        raise UnknownOutputFormatError(
            f"unknown ROS 2 bag storage {storage!r}; choose one of {', '.join(get_args(Ros2Storage))}"
        )

    def write_mocap(ros: ModuleType, path: Path, msgs: list[Any]) -> Path:
        return _write_ros2(ros, path, msgs, storage=storage)

    return Exporter(
        "ros2",
        f"ROS 2 bag ({storage})",
        "",
        _lazy("write_ros2_logs", storage=storage),
        _mocap_writer("ros2", "", write_mocap),
        _needs("ros2", _ROS, ("rosbags",)),
    )


def _build_registry() -> dict[FormatName, Exporter]:
    registry: dict[FormatName, Exporter] = {
        "ulog": Exporter("ulog", "PX4 ULog", ".ulg", _write_ulog_logs, None, _ok),
        "dataflash": Exporter(
            "dataflash",
            "ArduPilot DataFlash",
            ".bin",
            _lazy("write_dataflash_logs"),
            None,
            _needs("dataflash", "rotequil_logs.sim.dataflash_writer", ()),
        ),
        "tlog": Exporter(
            "tlog",
            "MAVLink telemetry log",
            ".tlog",
            _lazy("write_tlog_logs"),
            None,
            _needs("tlog", "rotequil_logs.sim.tlog_writer", ("pymavlink",)),
        ),
        "mcap": Exporter(
            "mcap",
            "MCAP (ROS 2)",
            ".mcap",
            _lazy("write_mcap_logs"),
            _mocap_writer("mcap", ".mcap", _write_mcap),
            _needs("mcap", _ROS, ("mcap_ros2", "rosbags")),
        ),
        "ros1": Exporter(
            "ros1",
            "ROS 1 bag",
            ".bag",
            _lazy("write_bag_logs"),
            _mocap_writer("ros1", ".bag", _write_bag),
            _needs("ros1", _ROS, ("rosbags",)),
        ),
        "ros2": ros2_exporter("sqlite3"),
    }
    return registry


#: Format name → exporter. The one registry of output formats.
EXPORTERS: Mapping[FormatName, Exporter] = _build_registry()


def get_exporter(name: str) -> Exporter:
    """The exporter of format ``name`` (a canonical name or an alias such as ``bin``, ``bag``).

    Raises
    ------
    UnknownOutputFormatError
        For a name no exporter has.

    Examples
    --------
    >>> get_exporter("ulog").suffix
    '.ulg'
    >>> get_exporter("bin").name, get_exporter("bag").suffix
    ('dataflash', '.bag')
    """
    choices = f"choose one of {', '.join(EXPORTERS)} (or the aliases bin, bag)"
    try:
        fmt = canonical_format(name)
    except ConfigError:
        raise UnknownOutputFormatError(f"unknown output format {name!r}; {choices}") from None
    if fmt not in EXPORTERS:
        raise UnknownOutputFormatError(f"the simulator writes no {fmt} logs; {choices}")
    return EXPORTERS[fmt]


def mocap_exporter(name: str) -> Exporter:
    """The exporter that writes the mocap recording for format ``name`` (itself, or the fallback)."""
    ex = get_exporter(name)
    return ex if ex.write_mocap is not None else get_exporter(MOCAP_FALLBACK)


def check_mocap(name: str) -> None:
    """Raise :class:`WriterUnavailableError` if no mocap recording can be written for format ``name``."""
    _require(_ROS, mocap_exporter(name).name)


def export_flight(
    flight: FlightSim,
    out_dir: str | os.PathLike[str],
    *,
    format: str = "ulog",
    stem: str | None = None,
    vehicles: Sequence[str] | None = None,
    mocap: bool = False,
    mocap_required: bool = False,
    last_s: float = 20.0,
    ros2_storage: Ros2Storage = "sqlite3",
) -> ExportResult:
    """Write one flight's logs and its ``truth.json`` into ``out_dir``.

    Parameters
    ----------
    flight : FlightSim
        The simulated flight.
    out_dir : path-like
        Output directory (created if missing). Files of the same names are replaced.
    format : str, optional
        A key of :data:`EXPORTERS`, or an alias (``bin``, ``bag``).
    stem : str, optional
        File-name stem; default the flight's name (``rot_b45`` → ``rot_b45_quad1.ulg``).
    vehicles : sequence of str, optional
        Which vehicles' logs to write; default all.
    mocap : bool, optional
        Also write the motion-capture recording (in the format's own mocap writer, or
        :data:`MOCAP_FALLBACK`'s).
    mocap_required : bool, optional
        With ``mocap``: raise when it cannot be written instead of skipping it with a note.
    last_s : float, optional
        Length of the truth's averaging window at the end of hover (s).
    ros2_storage : {"sqlite3", "mcap"}, optional
        Storage plugin of ROS 2 bags (``format="ros2"``; ignored otherwise).

    Returns
    -------
    ExportResult

    Raises
    ------
    UnknownOutputFormatError
        For an unknown format.
    WriterUnavailableError
        When the format's writer is not available (or the mocap writer, with ``mocap_required``).
    """
    out = Path(out_dir)
    ex = get_exporter(format)
    if ex.name == "ros2" and ros2_storage != "sqlite3":
        ex = ros2_exporter(ros2_storage)
    ex.check()
    names = list(flight.vehicle_names if vehicles is None else vehicles)
    for name in names:
        flight.vehicle(name)  # raises for an unknown vehicle
    out.mkdir(parents=True, exist_ok=True)
    base = stem or flight.name
    logs = list(ex.write_logs(flight, out, base, names))
    skipped: list[dict[str, str]] = []
    if mocap:
        mex = ex if ex.write_mocap is not None else mocap_exporter(ex.name)
        try:
            if flight.mocap is None:
                raise WriterUnavailableError("the flight was simulated without motion capture")
            check_mocap(ex.name)
            if mex.write_mocap is None:  # pragma: no cover - mocap_exporter returns one that has it
                raise WriterUnavailableError(f"format {mex.name} writes no motion capture")
            logs.append(mex.write_mocap(flight, out, base))
        except WriterUnavailableError as err:
            if mocap_required:
                raise
            skipped.append({"what": "mocap", "reason": str(err)})
    truth = flight.truth_dict(logs, relative_to=out, last_s=last_s, skipped=skipped)
    truth_path = write_json_atomic(out / "truth.json", truth)
    return ExportResult(tuple(logs), truth_path, tuple(skipped))
