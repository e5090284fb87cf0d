"""Writers for ROS recordings with known content: MCAP (ROS 2), ROS 1 bags and ROS 2 bags.

Each writer uses the format's own library, so what it writes is what a
recorder would write: :func:`write_mcap_ros2` uses mcap-ros2-support's
``Writer``; :func:`write_ros1_bag` and :func:`write_ros2_bag` (sqlite3 or
mcap storage) use the rosbags writers. Messages are given as
:class:`RosMessage` objects whose ``data`` is a nested dict of the message's
fields (missing fields get their zero value); the builders below make those
dicts from canonical values (ENU / FLU, current positive on discharge) in
each message's own convention — e.g. :func:`battery_state` writes the current
negative, as ``sensor_msgs/BatteryState`` defines it, and the ``px4_*``
builders write NED / FRD.

Types come from the rosbags type stores (ROS 2 Humble, ROS 1 Noetic) plus
:data:`EXTRA_DEFINITIONS`: ``mavros_msgs`` (full definitions) and the
``px4_msgs`` used by the readers (abbreviated to the fields rotequil-logs
reads; a bag written with them embeds these definitions, so any reader
decodes it, but it is not byte-compatible with a real PX4 release).

Examples
--------
>>> import tempfile, os
>>> from rotequil_logs.ingest import open_log
>>> t0 = 1_700_000_000 * 10**9
>>> msgs = [RosMessage("/battery", "sensor_msgs/msg/BatteryState", t0 + i * 10**8,
...                    battery_state(t0 + i * 10**8, voltage_v=16.0, current_a=5.0)) for i in range(3)]
>>> with tempfile.TemporaryDirectory() as d:
...     path = write_mcap_ros2(os.path.join(d, "x.mcap"), msgs)
...     float(open_log(path).stream("battery[0]")["current_a"][0])
5.0
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from ..atomic import atomic_file
from ..frames import rotate
from ..ingest.ros_common import EXTRA_MSG_DEFINITIONS

__all__ = [
    "BATTERY_DISCHARGING",
    "EXTRA_DEFINITIONS",
    "PX4_DEFINITIONS",
    "RosMessage",
    "battery_state",
    "header",
    "imu",
    "mavros_state",
    "odometry",
    "pose_stamped",
    "px4_battery_status",
    "px4_vehicle_attitude",
    "px4_vehicle_local_position",
    "px4_vehicle_odometry",
    "transform_stamped",
    "write_mcap_ros2",
    "write_ros1_bag",
    "write_ros2_bag",
]

#: sensor_msgs/BatteryState POWER_SUPPLY_STATUS_DISCHARGING
BATTERY_DISCHARGING = 2

#: Abbreviated px4_msgs definitions (field names and types as in PX4 v1.14/v1.15).
PX4_DEFINITIONS: Mapping[str, str] = {
    "px4_msgs/msg/BatteryStatus": (
        "uint64 timestamp\nbool connected\nfloat32 voltage_v\nfloat32 current_a\n"
        "float32 discharged_mah\nfloat32 remaining\n"
    ),
    "px4_msgs/msg/VehicleLocalPosition": (
        "uint64 timestamp\nfloat32 x\nfloat32 y\nfloat32 z\nfloat32 vx\nfloat32 vy\nfloat32 vz\n"
    ),
    "px4_msgs/msg/VehicleAttitude": "uint64 timestamp\nfloat32[4] q\n",
    "px4_msgs/msg/VehicleOdometry": (
        "uint64 timestamp\nuint8 POSE_FRAME_NED=1\nuint8 VELOCITY_FRAME_NED=1\nuint8 VELOCITY_FRAME_BODY_FRD=3\n"
        "uint8 pose_frame\nfloat32[3] position\nfloat32[4] q\nuint8 velocity_frame\nfloat32[3] velocity\n"
    ),
    "px4_msgs/msg/VehicleStatus": "uint64 timestamp\nuint8 arming_state\nuint8 nav_state\n",
    "px4_msgs/msg/SensorCombined": "uint64 timestamp\nfloat32[3] gyro_rad\nfloat32[3] accelerometer_m_s2\n",
}

#: Every extra type the writers know, ROS 2 spelling -> .msg text.
EXTRA_DEFINITIONS: Mapping[str, str] = {**EXTRA_MSG_DEFINITIONS, **PX4_DEFINITIONS}


@dataclass(frozen=True, slots=True)
class RosMessage:
    """One message to write.

    Attributes
    ----------
    topic : str
        Topic name (``/mavros/battery``).
    msgtype : str
        Message type in ROS 2 spelling (``sensor_msgs/msg/BatteryState``).
    log_time_ns : int
        Recording (receive) time, ns since the Unix epoch.
    data : Mapping
        Nested field values; missing fields are zero / empty.
    """

    topic: str
    msgtype: str
    log_time_ns: int
    data: Mapping[str, Any] = field(default_factory=dict)


# ----------------------------------------------------------------------------- builders


def header(stamp_ns: int, frame_id: str = "") -> dict[str, Any]:
    """A ``std_msgs/Header`` dict with ``stamp`` = ``stamp_ns`` (0 writes an unset stamp)."""
    return {"stamp": {"sec": int(stamp_ns // 10**9), "nanosec": int(stamp_ns % 10**9)}, "frame_id": frame_id}


def _xyz(v: npt.ArrayLike) -> dict[str, float]:
    a = np.asarray(v, dtype=np.float64)
    return {"x": float(a[0]), "y": float(a[1]), "z": float(a[2])}


def _quat(q_wxyz: npt.ArrayLike) -> dict[str, float]:
    q = np.asarray(q_wxyz, dtype=np.float64)
    return {"w": float(q[0]), "x": float(q[1]), "y": float(q[2]), "z": float(q[3])}


def _conj(q_wxyz: npt.ArrayLike) -> npt.NDArray[np.float64]:
    q = np.asarray(q_wxyz, dtype=np.float64)
    return np.array([q[0], -q[1], -q[2], -q[3]])


def battery_state(
    stamp_ns: int,
    *,
    voltage_v: float,
    current_a: float,
    percentage: float = math.nan,
    status: int = BATTERY_DISCHARGING,
    frame_id: str = "",
) -> dict[str, Any]:
    """A ``sensor_msgs/BatteryState`` from canonical values.

    Parameters
    ----------
    stamp_ns : int
        Header stamp, ns.
    voltage_v : float
        Terminal voltage, V.
    current_a : float
        Current, A, positive on discharge (written negated: BatteryState is
        negative while discharging).
    percentage : float
        Charge, 0..1 (NaN: not measured).
    status : int
        ``power_supply_status``.
    frame_id : str
        Header frame.
    """
    nan = math.nan
    return {
        "header": header(stamp_ns, frame_id),
        "voltage": float(voltage_v),
        "temperature": nan,
        "current": -float(current_a),
        "charge": nan,
        "capacity": nan,
        "design_capacity": nan,
        "percentage": float(percentage),
        "power_supply_status": int(status),
        "present": True,
    }


def pose_stamped(
    stamp_ns: int, position_enu_m: npt.ArrayLike, q_enu_flu: npt.ArrayLike, *, frame_id: str = "map"
) -> dict[str, Any]:
    """A ``geometry_msgs/PoseStamped`` (REP-103: ENU position, FLU->ENU orientation)."""
    return {
        "header": header(stamp_ns, frame_id),
        "pose": {"position": _xyz(position_enu_m), "orientation": _quat(q_enu_flu)},
    }


def transform_stamped(
    stamp_ns: int,
    position_enu_m: npt.ArrayLike,
    q_enu_flu: npt.ArrayLike,
    *,
    frame_id: str = "world",
    child: str = "",
) -> dict[str, Any]:
    """A ``geometry_msgs/TransformStamped`` (vicon_bridge style body transform)."""
    return {
        "header": header(stamp_ns, frame_id),
        "child_frame_id": child,
        "transform": {"translation": _xyz(position_enu_m), "rotation": _quat(q_enu_flu)},
    }


def odometry(
    stamp_ns: int,
    position_enu_m: npt.ArrayLike,
    q_enu_flu: npt.ArrayLike,
    velocity_enu_m_s: npt.ArrayLike,
    *,
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
) -> dict[str, Any]:
    """A ``nav_msgs/Odometry``; the world velocity is written in the child (body) frame, as the message defines."""
    v_body = rotate(_conj(q_enu_flu), np.asarray(velocity_enu_m_s, dtype=np.float64))
    return {
        "header": header(stamp_ns, frame_id),
        "child_frame_id": child_frame_id,
        "pose": {"pose": {"position": _xyz(position_enu_m), "orientation": _quat(q_enu_flu)}},
        "twist": {"twist": {"linear": _xyz(v_body), "angular": _xyz([0.0, 0.0, 0.0])}},
    }


def imu(
    stamp_ns: int,
    q_enu_flu: npt.ArrayLike,
    gyro_flu_rad_s: npt.ArrayLike,
    accel_flu_m_s2: npt.ArrayLike,
    *,
    frame_id: str = "base_link",
    has_orientation: bool = True,
) -> dict[str, Any]:
    """A ``sensor_msgs/Imu`` (FLU body rates and specific force; ``has_orientation=False`` sets covariance[0] = -1)."""
    cov = np.zeros(9)
    if not has_orientation:
        cov[0] = -1.0
    return {
        "header": header(stamp_ns, frame_id),
        "orientation": _quat(q_enu_flu),
        "orientation_covariance": cov,
        "angular_velocity": _xyz(gyro_flu_rad_s),
        "linear_acceleration": _xyz(accel_flu_m_s2),
    }


def mavros_state(stamp_ns: int, *, armed: bool, mode: str, connected: bool = True) -> dict[str, Any]:
    """A ``mavros_msgs/State``."""
    return {"header": header(stamp_ns), "connected": connected, "armed": bool(armed), "mode": mode}


def px4_battery_status(timestamp_us: int, *, voltage_v: float, current_a: float) -> dict[str, Any]:
    """A ``px4_msgs/BatteryStatus`` (PX4: current positive on discharge, -1 = not measured)."""
    return {"timestamp": int(timestamp_us), "connected": True, "voltage_v": voltage_v, "current_a": current_a}


def px4_vehicle_local_position(
    timestamp_us: int, position_ned_m: npt.ArrayLike, velocity_ned_m_s: npt.ArrayLike
) -> dict[str, Any]:
    """A ``px4_msgs/VehicleLocalPosition`` (NED)."""
    p = np.asarray(position_ned_m, dtype=np.float64)
    v = np.asarray(velocity_ned_m_s, dtype=np.float64)
    return {
        "timestamp": int(timestamp_us),
        "x": p[0],
        "y": p[1],
        "z": p[2],
        "vx": v[0],
        "vy": v[1],
        "vz": v[2],
    }


def px4_vehicle_attitude(timestamp_us: int, q_ned_frd: npt.ArrayLike) -> dict[str, Any]:
    """A ``px4_msgs/VehicleAttitude`` (quaternion FRD body -> NED world, scalar first)."""
    return {"timestamp": int(timestamp_us), "q": np.asarray(q_ned_frd, dtype=np.float32)}


def px4_vehicle_odometry(
    timestamp_us: int,
    position_ned_m: npt.ArrayLike,
    q_ned_frd: npt.ArrayLike,
    velocity_ned_m_s: npt.ArrayLike,
    *,
    body_frame_velocity: bool = False,
) -> dict[str, Any]:
    """A ``px4_msgs/VehicleOdometry`` (NED pose; velocity in NED, or in the FRD body frame)."""
    v = np.asarray(velocity_ned_m_s, dtype=np.float64)
    if body_frame_velocity:
        v = rotate(_conj(q_ned_frd), v)
    return {
        "timestamp": int(timestamp_us),
        "pose_frame": 1,
        "position": np.asarray(position_ned_m, dtype=np.float32),
        "q": np.asarray(q_ned_frd, dtype=np.float32),
        "velocity_frame": 3 if body_frame_velocity else 1,
        "velocity": v.astype(np.float32),
    }


# ----------------------------------------------------------------------------- typestores


def _typestore(ros_version: Literal[1, 2], definitions: Mapping[str, str] | None) -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name, text in {**EXTRA_DEFINITIONS, **(definitions or {})}.items():
        if name not in store.fielddefs:
            types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


_DTYPES = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


def _build(store: Any, msgtype: str, data: Mapping[str, Any] | None) -> Any:
    """A rosbags message object of ``msgtype`` from a nested dict (zero for missing fields)."""
    from rosbags.interfaces import Nodetype

    _, fields = store.fielddefs[msgtype]
    data = data or {}
    kwargs: dict[str, Any] = {}
    for name, (nodetype, desc) in fields:
        value = data.get(name)
        if nodetype == Nodetype.BASE:
            kwargs[name] = _base(desc[0], value)
        elif nodetype == Nodetype.NAME:
            kwargs[name] = _build(store, desc, value)
        else:
            (subtype, subdesc), length = desc
            if nodetype == Nodetype.ARRAY and value is None:
                value = [None] * length
            items = list(value) if value is not None else []
            if subtype == Nodetype.BASE and subdesc[0] in _DTYPES:
                kwargs[name] = np.asarray([0 if v is None else v for v in items], dtype=_DTYPES[subdesc[0]])
            elif subtype == Nodetype.BASE:
                kwargs[name] = [_base(subdesc[0], v) for v in items]
            else:
                kwargs[name] = [_build(store, subdesc, v) for v in items]
    return store.types[msgtype](**kwargs)


def _base(typ: str, value: Any) -> Any:
    if typ == "string":
        return "" if value is None else str(value)
    if typ == "bool":
        return bool(value) if value is not None else False
    if typ.startswith("float"):
        return float(value) if value is not None else 0.0
    return int(value) if value is not None else 0


# ----------------------------------------------------------------------------- writers


def _sorted(messages: Iterable[RosMessage]) -> list[RosMessage]:
    return sorted(messages, key=lambda m: m.log_time_ns)


def _plain(value: Any) -> Any:
    """Numpy arrays and scalars as Python lists and numbers (for the mcap-ros2 encoder)."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def write_mcap_ros2(
    path: str | os.PathLike[str],
    messages: Iterable[RosMessage],
    *,
    definitions: Mapping[str, str] | None = None,
    chunk_size: int = 1024 * 1024,
) -> Path:
    """Write a ROS 2 MCAP file with mcap-ros2-support's writer (``ros2msg`` schemas, CDR).

    Parameters
    ----------
    path : path-like
        Output file; written to a temporary file first, then renamed.
    messages : iterable of RosMessage
        Written in log-time order.
    definitions : Mapping, optional
        Extra message definitions (ROS 2 type -> .msg text).
    chunk_size : int
        MCAP chunk size in bytes (smaller: more chunks, finer recovery of a cut file).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    from mcap_ros2.writer import Writer

    path = Path(path)
    store = _typestore(2, definitions)
    schemas: dict[str, Any] = {}
    with atomic_file(path) as fh:
        writer: Any = Writer(fh, chunk_size=chunk_size)
        for m in _sorted(messages):
            schema = schemas.get(m.msgtype)
            if schema is None:
                text, _ = store.generate_msgdef(m.msgtype, ros_version=2)
                schema = schemas[m.msgtype] = writer.register_msgdef(m.msgtype, text)
            writer.write_message(
                m.topic, schema, _plain(m.data), log_time=m.log_time_ns, publish_time=m.log_time_ns
            )
        writer.finish()
    return path


def write_ros1_bag(
    path: str | os.PathLike[str],
    messages: Iterable[RosMessage],
    *,
    definitions: Mapping[str, str] | None = None,
) -> Path:
    """Write a ROS 1 bag (format 2.0) with the rosbags writer (ROS 1 Noetic types).

    Parameters
    ----------
    path : path-like
        Output ``.bag`` file; written to a temporary file first, then renamed.
    messages : iterable of RosMessage
        Written in log-time order; ``msgtype`` in ROS 2 spelling as rosbags uses it.
    definitions : Mapping, optional
        Extra message definitions (type -> .msg text).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    from rosbags.rosbag1 import Writer

    path = Path(path)
    store = _typestore(1, definitions)
    with tempfile.TemporaryDirectory(prefix=".rotequil-", dir=path.parent) as tmpdir:
        tmp = Path(tmpdir) / "out.bag"
        conns: dict[tuple[str, str], Any] = {}
        with Writer(tmp) as writer:
            for m in _sorted(messages):
                conn = conns.get((m.topic, m.msgtype))
                if conn is None:
                    conn = conns[(m.topic, m.msgtype)] = writer.add_connection(
                        m.topic, m.msgtype, typestore=store
                    )
                raw = store.serialize_ros1(_build(store, m.msgtype, m.data), m.msgtype)
                writer.write(conn, m.log_time_ns, raw)
        os.replace(tmp, path)
    return path


def write_ros2_bag(
    path: str | os.PathLike[str],
    messages: Iterable[RosMessage],
    *,
    storage: Literal["sqlite3", "mcap"] = "sqlite3",
    definitions: Mapping[str, str] | None = None,
    qos: Sequence[Any] = (),
) -> Path:
    """Write a ROS 2 bag directory (``metadata.yaml`` + storage) with the rosbags writer.

    Parameters
    ----------
    path : path-like
        Output bag directory (must not exist); written beside it first, then renamed.
    messages : iterable of RosMessage
        Written in log-time order.
    storage : {"sqlite3", "mcap"}
        Storage plugin.
    definitions : Mapping, optional
        Extra message definitions (ROS 2 type -> .msg text).
    qos : sequence of rosbags.interfaces.Qos
        Offered QoS profiles recorded for every topic.

    Returns
    -------
    pathlib.Path
        The bag directory.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path} exists; a ROS 2 bag is written as a new directory.")
    store = _typestore(2, definitions)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with tempfile.TemporaryDirectory(prefix=".rotequil-", dir=path.parent) as tmpdir:
        tmp = Path(tmpdir) / path.name
        conns: dict[tuple[str, str], Any] = {}
        with Writer(tmp, version=9, storage_plugin=plugin) as writer:
            for m in _sorted(messages):
                conn = conns.get((m.topic, m.msgtype))
                if conn is None:
                    conn = conns[(m.topic, m.msgtype)] = writer.add_connection(
                        m.topic, m.msgtype, typestore=store, offered_qos_profiles=list(qos)
                    )
                writer.write(
                    conn, m.log_time_ns, store.serialize_cdr(_build(store, m.msgtype, m.data), m.msgtype)
                )
        shutil.move(str(tmp), str(path))
    return path
