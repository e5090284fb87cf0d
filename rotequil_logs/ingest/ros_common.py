"""What the MCAP, ROS 1 and ROS 2 readers share: ROS messages in, canonical streams out.

The format adapters (:mod:`.mcap`, :mod:`.rosbag`) only walk their files and
hand each message to a :class:`RosCollector`: topic, message type, the log
(receive) time in ns and, for the topics the mapping needs, the decoded
message. The collector flattens messages into :class:`~.mapping.TopicTable`
columns (``pose.pose.position.x``, ``q[0]``), adds a few derived fields, and
lets ``mappings/ros.toml`` decide which topics become which canonical
streams. Matching is by message type (``sensor_msgs/BatteryState``), so a
topic name the mapping has never seen still works; topic-name patterns pick
bodies and vehicles out of motion-capture and multi-vehicle recordings.

Conventions applied here, once:

* Times: ``header.stamp`` where it is sane (non-zero and within
  :data:`HEADER_STAMP_MAX_OFFSET_S` of the receive time for every message of
  the topic), otherwise the log's receive time; ``t_s`` counts from the log's
  first message, so a header-stamped sample may sit a few ms before 0.
  ``start_utc`` is the first log time (ROS time is Unix time) when it is after
  2000 (simulation clocks are not dates).
* ``sensor_msgs/BatteryState`` current is negative while discharging by
  definition; the mapping negates it, and :func:`battery_sign_warnings` says so
  when the result still looks reversed. NaN fields mean "not measured".
* Frames: ROS (REP-103) is already ENU / FLU. ``px4_msgs`` from the
  uXRCE-DDS bridge are NED / FRD and are converted by the mapping; derived
  fields put velocities into the world frame first (``twist_world.*`` for
  ``nav_msgs/Odometry``, whose twist is in the child (body) frame, and
  ``velocity_ned[i]`` for ``px4_msgs/VehicleOdometry`` in any
  ``velocity_frame``).
* Bodies: the ``[bodies]`` table of the mapping names the payload body
  (``payload = "payload"``) and the ``vehicle_patterns`` that say which
  vehicle or body a topic belongs to. Without a vehicle every tracked body
  is a stream ``pose[<body>]``; with ``vehicle="quad1"`` only topics naming
  ``quad1``, the payload, and topics naming no body are kept. The payload
  body's stream is always called ``pose[payload]``, whatever its
  motion-capture name, so later stages need no configuration.

A pipeline can override the packaged mapping with a user TOML: its
``[[stream]]`` entries come first (so they win for their kind) and its
``[bodies]`` keys replace the packaged ones (:func:`load_ros_mapping`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, CorruptLogError, MissingSignalError
from ..frames import rotate
from ..streams import FlightLog, FloatArray, LogMessage, Stream, TopicInfo
from .base import describe_error, one_line, ordered_mask
from .mapping import LoadedMapping, TopicTable, apply_mapping, load_mapping, matching_kinds

__all__ = [
    "EXTRA_MSG_DEFINITIONS",
    "HEADER_STAMP_MAX_OFFSET_S",
    "BodyConfig",
    "RosCollector",
    "battery_sign_warnings",
    "flatten_message",
    "header_stamp_ns",
    "load_ros_mapping",
    "normalise_type",
]

#: A topic's header stamps are used only when every one is within this of the receive time, s.
HEADER_STAMP_MAX_OFFSET_S = 60.0
#: Numeric arrays longer than this (covariances, images, scans) are not flattened.
MAX_FLAT_ARRAY = 16
_MAX_DEPTH = 6
#: Log and header times at or beyond this (2100-01-01 in ns since 1970) are damage, not time.
MAX_TIME_NS = 4_102_444_800 * 10**9
# 2000-01-01T00:00:00Z in ns: earlier "ROS times" are simulation clocks, not dates
_EPOCH_2000_NS = 946_684_800 * 10**9

#: Definitions (ROS 2 .msg text) of stable message types the ROS 2 Humble type store lacks,
#: registered for bags that carry no definitions of their own (ROS 2 sqlite3 bags before Iron).
EXTRA_MSG_DEFINITIONS: Mapping[str, str] = {
    "mavros_msgs/msg/State": (
        "std_msgs/Header header\n"
        "bool connected\n"
        "bool armed\n"
        "bool guided\n"
        "bool manual_input\n"
        "string mode\n"
        "uint8 system_status\n"
    ),
    "mavros_msgs/msg/ExtendedState": (
        "std_msgs/Header header\n"
        "uint8 VTOL_STATE_UNDEFINED=0\n"
        "uint8 LANDED_STATE_UNDEFINED=0\n"
        "uint8 LANDED_STATE_ON_GROUND=1\n"
        "uint8 LANDED_STATE_IN_AIR=2\n"
        "uint8 LANDED_STATE_TAKEOFF=3\n"
        "uint8 LANDED_STATE_LANDING=4\n"
        "uint8 vtol_state\n"
        "uint8 landed_state\n"
    ),
}

# string fields kept (as per-topic codes with labels) for these types
_STRING_FIELDS: Mapping[str, frozenset[str]] = {"mavros_msgs/State": frozenset({"mode"})}
# text-message types -> (severity number -> level name)
_LOG_TYPES: Mapping[str, Mapping[int, str]] = {
    "rosgraph_msgs/Log": {1: "debug", 2: "info", 4: "warning", 8: "error", 16: "critical"},
    "rcl_interfaces/Log": {10: "debug", 20: "info", 30: "warning", 40: "error", 50: "critical"},
}
_BATTERY_TYPES = ("sensor_msgs/BatteryState", "px4_msgs/BatteryStatus")
_BATTERY_STATE_DISCHARGING = 2
_NOISE_A = 0.05


def normalise_type(msgtype: str) -> str:
    """Message type in one spelling for every format: ``sensor_msgs/msg/Imu`` -> ``sensor_msgs/Imu``.

    Examples
    --------
    >>> normalise_type("sensor_msgs/msg/BatteryState")
    'sensor_msgs/BatteryState'
    >>> normalise_type("nav_msgs/Odometry")
    'nav_msgs/Odometry'
    """
    return msgtype.replace("/msg/", "/")


# ----------------------------------------------------------------------------- mapping + bodies


def load_ros_mapping(override: str | Path | Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The packaged ROS mapping, optionally overridden by a user mapping.

    Parameters
    ----------
    override : str, path or mapping, optional
        A user TOML file (or an already loaded document). Its ``[[stream]]``
        entries are placed before the packaged ones, so for every kind they
        define they are tried first; its ``[bodies]`` keys replace the packaged
        ones (``payload``, ``vehicle_patterns``).

    Returns
    -------
    dict
        A mapping document for :func:`~.mapping.apply_mapping`.

    Raises
    ------
    ConfigError
        A file is missing, is not TOML, or has an invalid rule or ``[bodies]`` table.
    """
    base = load_mapping("ros")
    if override is None:
        doc = base
    else:
        user = dict(override) if isinstance(override, Mapping) else load_mapping(Path(override))
        merged = {**base, **{k: v for k, v in user.items() if k not in ("stream", "bodies")}}
        merged["stream"] = [*user.get("stream", []), *base.get("stream", [])]
        merged["bodies"] = {**base.get("bodies", {}), **user.get("bodies", {})}
        doc = LoadedMapping(merged, source="mapping")  # validated, rules built once for every topic
    BodyConfig.from_mapping(doc)  # validate early
    return doc


@dataclass(frozen=True, slots=True)
class BodyConfig:
    """Which topics belong to which vehicle or tracked body.

    Attributes
    ----------
    payload : str
        Body name of the payload; its pose becomes stream ``pose[payload]``.
    vehicle_patterns : tuple of re.Pattern
        Searched in order on a topic name; the group ``vehicle`` of the first
        match names the vehicle or body the topic belongs to.
    """

    payload: str
    vehicle_patterns: tuple[re.Pattern[str], ...]

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> BodyConfig:
        """Read the ``[bodies]`` table of a mapping.

        Raises
        ------
        ConfigError
            A pattern is not a regular expression with a group ``vehicle``.
        """
        table = mapping.get("bodies", {})
        payload = table.get("payload", "payload")
        if not isinstance(payload, str) or not payload:
            raise ConfigError("mapping [bodies]: 'payload' must be a non-empty body name.")
        patterns = []
        for pat in table.get("vehicle_patterns", []):
            try:
                rx = re.compile(pat)
            except (re.error, TypeError) as err:
                raise ConfigError(
                    f"mapping [bodies]: vehicle pattern {pat!r} is not a regex ({err})."
                ) from err
            if "vehicle" not in rx.groupindex:
                raise ConfigError(
                    f"mapping [bodies]: vehicle pattern {pat!r} needs a group (?P<vehicle>...)."
                )
            patterns.append(rx)
        return cls(payload=payload, vehicle_patterns=tuple(patterns))

    def body_of(self, topic: str) -> str | None:
        """The vehicle or body a topic belongs to, or None when its name names none.

        Examples
        --------
        >>> cfg = BodyConfig("payload", (re.compile(r"^/vrpn_client_node/(?P<vehicle>[^/]+)/"),))
        >>> cfg.body_of("/vrpn_client_node/quad1/pose"), cfg.body_of("/battery")
        ('quad1', None)
        """
        for rx in self.vehicle_patterns:
            m = rx.search(topic)
            if m is not None and m.group("vehicle"):
                return m.group("vehicle")
        return None


# ----------------------------------------------------------------------------- flattening


def _attr(obj: Any, name: str) -> Any:
    if isinstance(obj, Mapping):
        return obj.get(name)
    return getattr(obj, name, None)


def header_stamp_ns(msg: Any) -> int:
    """``header.stamp`` of a message in ns (0 when it has none).

    Works for rosbags (``sec``/``nanosec``), mcap-ros2 dynamic messages,
    genpy messages of mcap-ros1 (``secs``/``nsecs``) and JSON dicts.
    """
    header = _attr(msg, "header")
    stamp = _attr(header, "stamp") if header is not None else None
    if stamp is None:
        return 0
    sec = _attr(stamp, "sec")
    if sec is None:
        sec = _attr(stamp, "secs")
    nsec = _attr(stamp, "nanosec")
    if nsec is None:
        nsec = _attr(stamp, "nsecs")
    try:
        ns = int(sec or 0) * 1_000_000_000 + int(nsec or 0)
    except (TypeError, ValueError, OverflowError):
        return 0
    return ns if 0 < ns < MAX_TIME_NS else 0


def _field_names(obj: Any, cache: dict[type, tuple[str, ...]]) -> Iterable[str]:
    if isinstance(obj, Mapping):
        return [k for k in obj if isinstance(k, str)]
    cls = type(obj)
    names = cache.get(cls)
    if names is None:
        dc = getattr(cls, "__dataclass_fields__", None)
        raw: Iterable[str]
        if dc is not None:
            raw = dc.keys()
        elif hasattr(cls, "__slots__"):
            slots = cls.__slots__
            raw = [slots] if isinstance(slots, str) else list(slots)
        else:
            raw = list(vars(obj))
        names = tuple(n for n in raw if not n.startswith("_") and not n.isupper())
        cache[cls] = names
    return names


def flatten_message(
    msg: Any,
    *,
    keep_strings: Collection[str] = (),
    cache: dict[type, tuple[str, ...]] | None = None,
) -> dict[str, float | str]:
    """Flatten a decoded ROS message into ``{"a.b[0].c": number}``.

    Numbers and booleans become floats; numeric arrays of at most
    :data:`MAX_FLAT_ARRAY` elements become ``name[i]``; nested messages are
    joined with dots. The top-level ``header`` is left out (see
    :func:`header_stamp_ns`); strings are kept only when named in
    ``keep_strings``.

    Parameters
    ----------
    msg : object
        A message from rosbags, mcap-ros2, mcap-ros1 (genpy), or a JSON dict.
    keep_strings : collection of str
        Flattened names of string fields to keep as ``str``.
    cache : dict, optional
        Field-name cache per message class, shared across calls for speed.

    Examples
    --------
    >>> flatten_message({"header": {}, "pose": {"position": {"x": 1, "y": 2.5}}, "q": [1, 0, 0, 0]})
    {'pose.position.x': 1.0, 'pose.position.y': 2.5, 'q[0]': 1.0, 'q[1]': 0.0, 'q[2]': 0.0, 'q[3]': 0.0}
    """
    out: dict[str, float | str] = {}
    _flatten_into(msg, "", out, keep_strings, {} if cache is None else cache, 0)
    return out


def _flatten_into(
    obj: Any,
    prefix: str,
    out: dict[str, float | str],
    keep_strings: Collection[str],
    cache: dict[type, tuple[str, ...]],
    depth: int,
) -> None:
    for name in _field_names(obj, cache):
        if depth == 0 and name == "header":
            continue
        _flatten_value(_attr(obj, name), prefix + name, out, keep_strings, cache, depth)


def _flatten_value(
    value: Any,
    key: str,
    out: dict[str, float | str],
    keep_strings: Collection[str],
    cache: dict[type, tuple[str, ...]],
    depth: int,
) -> None:
    if value is None:
        return
    if isinstance(value, bool | int | float | np.bool_ | np.integer | np.floating):
        out[key] = float(value)
    elif isinstance(value, str):
        if key in keep_strings:
            out[key] = value
    elif isinstance(value, np.ndarray):
        if value.dtype.kind in "biuf" and value.ndim == 1 and value.size <= MAX_FLAT_ARRAY:
            for i, v in enumerate(value.tolist()):
                out[f"{key}[{i}]"] = float(v)
        elif value.dtype.kind == "O" and value.size <= MAX_FLAT_ARRAY and depth < _MAX_DEPTH:
            for i, v in enumerate(value.tolist()):
                _flatten_value(v, f"{key}[{i}]", out, keep_strings, cache, depth + 1)
    elif isinstance(value, bytes | bytearray):
        if len(value) <= MAX_FLAT_ARRAY:
            for i, b in enumerate(value):
                out[f"{key}[{i}]"] = float(b)
    elif isinstance(value, list | tuple):
        if len(value) <= MAX_FLAT_ARRAY and depth < _MAX_DEPTH:
            for i, v in enumerate(value):
                _flatten_value(v, f"{key}[{i}]", out, keep_strings, cache, depth + 1)
    elif depth < _MAX_DEPTH:
        _flatten_into(value, key + ".", out, keep_strings, cache, depth + 1)


# ----------------------------------------------------------------------------- derived fields


def _col(fields: Mapping[str, np.ndarray], name: str, n: int) -> FloatArray:
    v = fields.get(name)
    if v is None:
        return np.full(n, np.nan)
    return np.asarray(v, dtype=np.float64)


def _derive_battery_state(fields: dict[str, np.ndarray], n: int) -> None:
    capacity = _col(fields, "capacity", n)
    charge = _col(fields, "charge", n)
    used = (capacity - charge) * 1000.0
    used[~(capacity > 0)] = np.nan
    fields["discharged_mah"] = used


def _derive_imu(fields: dict[str, np.ndarray], n: int) -> None:
    # orientation_covariance[0] == -1: "no orientation estimate" (sensor_msgs/Imu)
    cov0 = _col(fields, "orientation_covariance[0]", n)
    absent = cov0 == -1.0
    if absent.any():
        for c in ("w", "x", "y", "z"):
            key = f"orientation.{c}"
            if key in fields:
                v = np.array(fields[key], dtype=np.float64)
                v[absent] = np.nan
                fields[key] = v


def _quat(fields: Mapping[str, np.ndarray], names: tuple[str, str, str, str], n: int) -> FloatArray:
    return np.stack([_col(fields, f, n) for f in names], axis=-1)


def _derive_odometry(fields: dict[str, np.ndarray], n: int) -> None:
    # nav_msgs/Odometry: twist is in the child (body) frame; rotate it into the world frame
    o = "pose.pose.orientation."
    q = _quat(fields, (o + "w", o + "x", o + "y", o + "z"), n)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    q = q / np.where(norm > 1e-9, norm, np.nan)
    v = np.stack([_col(fields, f"twist.twist.linear.{c}", n) for c in "xyz"], axis=-1)
    w = rotate(q, v)
    for i, c in enumerate("xyz"):
        fields[f"twist_world.linear.{c}"] = w[:, i]


def _derive_px4_odometry(fields: dict[str, np.ndarray], n: int) -> None:
    # px4_msgs/VehicleOdometry: velocity_frame 1 = NED, 2 = FRD (yaw-free world, taken as NED),
    # 3 = BODY_FRD (rotate by q, which takes FRD body vectors into NED)
    v = np.stack([_col(fields, f"velocity[{i}]", n) for i in range(3)], axis=-1)
    q = _quat(fields, ("q[0]", "q[1]", "q[2]", "q[3]"), n)
    frame = _col(fields, "velocity_frame", n)
    body = frame == 3
    if body.any():
        v = v.copy()
        v[body] = rotate(q[body], v[body])
    for i in range(3):
        fields[f"velocity_ned[{i}]"] = v[:, i]


def _derive_turtlesim(fields: dict[str, np.ndarray], n: int) -> None:
    # turtlesim/Pose is planar: x, y, theta (yaw, REP-103); z is 0
    theta = _col(fields, "theta", n)
    fields["z"] = np.zeros(n)
    fields["orientation.w"] = np.cos(theta / 2)
    fields["orientation.x"] = np.zeros(n)
    fields["orientation.y"] = np.zeros(n)
    fields["orientation.z"] = np.sin(theta / 2)


_DERIVED: Mapping[str, Callable[[dict[str, np.ndarray], int], None]] = {
    "sensor_msgs/BatteryState": _derive_battery_state,
    "sensor_msgs/Imu": _derive_imu,
    "nav_msgs/Odometry": _derive_odometry,
    "px4_msgs/VehicleOdometry": _derive_px4_odometry,
    "turtlesim/Pose": _derive_turtlesim,
}


# ----------------------------------------------------------------------------- collector


@dataclass(slots=True)
class _Times:
    """int64 times (ns) in the order they were added: whole arrays from the bulk paths, single
    values from the message-by-message ones (kept as a list until an array is needed)."""

    parts: list[np.ndarray] = field(default_factory=list)
    tail: list[int] = field(default_factory=list)
    n: int = 0

    def append(self, t: int) -> None:
        self.tail.append(t)
        self.n += 1

    def extend(self, ts: np.ndarray) -> None:
        if ts.size:
            self._flush()
            self.parts.append(np.asarray(ts, dtype=np.int64))
            self.n += int(ts.size)

    def _flush(self) -> None:
        if self.tail:
            self.parts.append(np.asarray(self.tail, dtype=np.int64))
            self.tail = []

    def array(self) -> np.ndarray:
        """All times as one int64 array (not to be modified)."""
        self._flush()
        if len(self.parts) != 1:
            self.parts = [np.concatenate(self.parts) if self.parts else np.zeros(0, dtype=np.int64)]
        return self.parts[0]

    def __len__(self) -> int:
        return self.n


@dataclass(slots=True)
class _Topic:
    name: str
    type: str
    decode: bool
    log_ns: _Times = field(default_factory=_Times)
    row_log_ns: _Times = field(default_factory=_Times)
    row_stamp_ns: _Times = field(default_factory=_Times)
    rows: list[dict[str, float | str]] = field(default_factory=list)
    columns: dict[str, np.ndarray] | None = None  # bulk-decoded rows (ingest.fast), instead of ``rows``
    failures: int = 0
    first_error: str = ""


@dataclass(frozen=True, slots=True)
class _Built:
    table: TopicTable
    labels: Mapping[str, Mapping[int, str]]


class RosCollector:
    """Accumulates the messages of one ROS log and builds its :class:`FlightLog`.

    Parameters
    ----------
    mapping : Mapping
        A ROS mapping (:func:`load_ros_mapping`).
    kinds : collection of str, optional
        Canonical stream kinds to build; all when None.

    Examples
    --------
    >>> c = RosCollector(load_ros_mapping())
    >>> c.wants("/battery", "sensor_msgs/msg/BatteryState"), c.wants("/scan", "sensor_msgs/msg/LaserScan")
    (True, False)
    """

    def __init__(self, mapping: Mapping[str, Any], *, kinds: Collection[str] | None = None) -> None:
        self.mapping = mapping
        self.kinds = None if kinds is None else frozenset(kinds)
        self.bodies = BodyConfig.from_mapping(mapping)
        self._topics: dict[tuple[str, str], _Topic] = {}
        self._cache: dict[type, tuple[str, ...]] = {}
        self._log: list[tuple[int, str, str]] = []
        self.n_bad_time = 0

    # -- feeding ---------------------------------------------------------
    def _topic(self, topic: str, msgtype: str) -> _Topic:
        key = (topic, msgtype)
        tp = self._topics.get(key)
        if tp is None:
            norm = normalise_type(msgtype)
            kinds = matching_kinds(self.mapping, topic, norm)
            if self.kinds is not None:
                kinds &= self.kinds
            tp = _Topic(name=topic, type=msgtype, decode=bool(kinds) or norm in _LOG_TYPES)
            self._topics[key] = tp
        return tp

    def wants(self, topic: str, msgtype: str) -> bool:
        """True when messages of this topic and type should be decoded and passed to :meth:`add`."""
        return self._topic(topic, msgtype).decode

    def _sane(self, log_ns: Any) -> int | None:
        try:
            t = int(log_ns)
        except (TypeError, ValueError, OverflowError):
            t = -1
        if 0 <= t < MAX_TIME_NS:
            return t
        self.n_bad_time += 1
        return None

    def add(self, topic: str, msgtype: str, log_ns: int, msg: Any = None) -> None:
        """Record one message (``msg`` None: counted only, not decoded).

        A log time before 1970 or after 2100 is damage: the message is left
        out (and counted in a warning).
        """
        t = self._sane(log_ns)
        if t is None:
            return
        log_ns = t
        tp = self._topic(topic, msgtype)
        tp.log_ns.append(int(log_ns))
        if msg is None or not tp.decode:
            return
        norm = normalise_type(msgtype)
        levels = _LOG_TYPES.get(norm)
        if levels is not None:
            text = _attr(msg, "msg")
            level = _attr(msg, "level")
            try:
                lvl = levels.get(int(level), "info")
            except (TypeError, ValueError):
                lvl = "info"
            name = _attr(msg, "name")
            stamp = header_stamp_ns(msg) or _stamp_ns(_attr(msg, "stamp")) or int(log_ns)
            self._log.append((stamp, lvl, f"[{one_line(name, limit=80)}] {text}" if name else str(text)))
            return
        tp.rows.append(flatten_message(msg, keep_strings=_STRING_FIELDS.get(norm, ()), cache=self._cache))
        tp.row_log_ns.append(int(log_ns))
        tp.row_stamp_ns.append(header_stamp_ns(msg))

    def _sane_many(self, log_ns: np.ndarray) -> np.ndarray:
        """Mask of the log times :meth:`_sane` accepts (the others are counted as damage)."""
        ok = (log_ns >= 0) & (log_ns < MAX_TIME_NS)
        self.n_bad_time += int(ok.size - int(ok.sum()))
        return ok

    def add_columns(
        self,
        topic: str,
        msgtype: str,
        log_ns: np.ndarray,
        stamp_ns: np.ndarray,
        columns: dict[str, np.ndarray],
    ) -> None:
        """Record all messages of a topic at once, decoded in bulk (:mod:`.fast`): flattened columns.

        The same rules as :meth:`add` apply: impossible log times are left out,
        impossible header stamps count as none.
        """
        ok = self._sane_many(log_ns)
        if not bool(ok.all()):
            log_ns, stamp_ns = log_ns[ok], stamp_ns[ok]
            columns = {k: v[ok] for k, v in columns.items()}
        if log_ns.size == 0:
            return
        stamp_ns = np.where((stamp_ns > 0) & (stamp_ns < MAX_TIME_NS), stamp_ns, 0)
        tp = self._topic(topic, msgtype)
        if tp.rows or tp.columns is not None:
            raise ValueError(f"{topic}: add_columns after other decoded messages of the topic")
        tp.log_ns.extend(log_ns)
        tp.row_log_ns.extend(log_ns)
        tp.row_stamp_ns.extend(stamp_ns)
        tp.columns = columns

    def add_counted(self, topic: str, msgtype: str, log_ns: np.ndarray) -> None:
        """Record many messages of a topic that are counted only, not decoded (:mod:`.fast`)."""
        ok = self._sane_many(log_ns)
        if bool(ok.any()):
            self._topic(topic, msgtype).log_ns.extend(log_ns[ok])

    def failed(self, topic: str, msgtype: str, log_ns: int, error: BaseException | str) -> None:
        """Record a message that could not be decoded (it still counts)."""
        t = self._sane(log_ns)
        if t is None:
            return
        log_ns = t
        tp = self._topic(topic, msgtype)
        tp.log_ns.append(int(log_ns))
        tp.failures += 1
        if not tp.first_error:
            tp.first_error = (
                describe_error(error) if isinstance(error, BaseException) else one_line(error)
            ) or "error"

    def stop_decoding(self, topic: str, msgtype: str) -> None:
        """Count but no longer decode this topic (its type cannot be decoded)."""
        self._topic(topic, msgtype).decode = False

    @property
    def n_messages(self) -> int:
        """Messages recorded so far."""
        return sum(len(t.log_ns) for t in self._topics.values())

    def counts(self) -> dict[str, int]:
        """Messages per topic name."""
        out: dict[str, int] = {}
        for tp in self._topics.values():
            out[tp.name] = out.get(tp.name, 0) + len(tp.log_ns)
        return out

    # -- building --------------------------------------------------------
    def build(
        self,
        *,
        path: Path,
        fmt: str,
        sha256: str,
        what: str,
        vehicle: str | None = None,
        warnings: Iterable[str] = (),
        metadata: Mapping[str, str] | None = None,
    ) -> FlightLog:
        """Turn the collected messages into a :class:`FlightLog`.

        Parameters
        ----------
        path : pathlib.Path
            The log as the user named it (provenance, messages).
        fmt : str
            Reader name (``mcap``, ``ros1``, ``ros2``).
        sha256 : str
            Hash of the log (:func:`~.base.file_sha256`).
        what : str
            Human name of the file kind for messages (``"MCAP file"``).
        vehicle : str, optional
            Keep only this vehicle's (and the payload's, and un-namespaced) topics.
        warnings : iterable of str
            Warnings the adapter already found.
        metadata : Mapping, optional
            Free-form facts of the adapter.

        Raises
        ------
        CorruptLogError
            The log holds no messages.
        MissingSignalError
            ``vehicle`` is named by no topic of a log whose topics name several bodies.
        """
        warn = list(warnings)
        meta = dict(metadata or {})
        name = path.name
        with_msgs = [t for t in self._topics.values() if t.log_ns]
        if not with_msgs:
            bad = f" ({self.n_bad_time:,} messages with impossible log times)" if self.n_bad_time else ""
            raise CorruptLogError(
                f"{path}: the {what} holds no messages{bad}; it was recorded empty or its data is missing."
            )
        if self.n_bad_time:
            warn.append(
                f"{name}: {self.n_bad_time:,} messages have a log time before 1970 or after 2100 "
                "(damaged records) and were left out."
            )
        every = np.concatenate([t.log_ns.array() for t in with_msgs])
        if np.median(every) > _EPOCH_2000_NS and (every < _EPOCH_2000_NS).any():
            # a few times near zero in a recording of dates: unset or damaged stamps, not times
            n_early = int((every < _EPOCH_2000_NS).sum())
            for tp in with_msgs:
                _drop_before(tp, _EPOCH_2000_NS)
            with_msgs = [t for t in with_msgs if t.log_ns]
            warn.append(
                f"{name}: {n_early:,} messages have a log time before the year 2000 in a recording made in "
                f"{datetime.fromtimestamp(float(np.median(every)) / 1e9, tz=UTC).year} (unset or damaged "
                "stamps); they were left out."
            )
        unordered = 0
        for tp in with_msgs:
            arrival = tp.log_ns.array()
            unordered += int((~ordered_mask(arrival)).sum()) + _repeats(arrival)
        if unordered:
            warn.append(
                f"{name}: {unordered:,} messages arrive out of time order or repeat the log time of another "
                "message of their topic; each topic was sorted by time."
            )
        t0 = min(int(t.log_ns.array().min()) for t in with_msgs)
        t_end = max(int(t.log_ns.array().max()) for t in with_msgs)

        topics = self._topic_infos(with_msgs)
        for tp in with_msgs:
            if tp.failures:
                warn.append(
                    f"{name}: {tp.failures} of {len(tp.log_ns)} messages of {one_line(tp.name, limit=80)} "
                    f"({one_line(tp.type, limit=80)}) could not be decoded ({one_line(tp.first_error)}); "
                    "they are counted but their values are missing."
                )

        built, offsets = self._tables(with_msgs, t0)
        if offsets:
            listed = ", ".join(f"{n} (~{off:,.0f} s)" for n, off in sorted(offsets.items()))
            warn.append(
                f"{name}: header stamps of {listed} disagree with the recording time (another clock, "
                "e.g. simulation time); those topics are timed by the recording (receive) time instead."
            )

        # which vehicle / body each table belongs to
        present = sorted({b for tp in with_msgs if (b := self.bodies.body_of(tp.name)) is not None})
        if present:
            meta["bodies"] = ", ".join(present)
        if vehicle is not None:
            meta["vehicle"] = vehicle
            if present:
                if vehicle not in present:
                    raise MissingSignalError(
                        f"{path}: no topic names vehicle {vehicle!r}; the vehicles and bodies in this log are "
                        f"{', '.join(present)}. Pass one of them as the vehicle."
                    )
                keep = {vehicle, self.bodies.payload}
                built = [b for b in built if self.bodies.body_of(b.table.name) in keep | {None}]

        by_key = {b.table.key: b for b in built}
        canon = apply_mapping(
            self.mapping,
            [b.table for b in built],
            source=str(path),
            sha256=sha256,
            kinds=None if self.kinds is None else set(self.kinds),
        )
        canon = self._finish_streams(canon, by_key)

        warn.extend(battery_sign_warnings(canon, {b.table.name: b.table for b in built}, name))
        pose_note = ""
        if self.kinds is None or "battery" in self.kinds:
            note = _no_battery_note(canon, topics, name)
            if note:
                warn.append(note)
                if canon:  # read as a pose/IMU source: the note states the log's role, as data too
                    pose_note = note
        kinds_found = {s.kind for s in canon.values()}
        if "battery" in kinds_found:
            meta["source_role"] = "vehicle"
        elif kinds_found & {"pose", "local_position", "attitude", "imu"}:
            meta["source_role"] = "pose"
        else:
            meta["source_role"] = "none"

        messages = tuple(
            LogMessage(t_s=(s - t0) / 1e9, level=lvl, text=text.strip()) for s, lvl, text in sorted(self._log)
        )
        start_utc = (
            datetime(1970, 1, 1, tzinfo=UTC) + timedelta(microseconds=t0 / 1000)
            if t0 > _EPOCH_2000_NS
            else None
        )
        return FlightLog(
            source=path,
            format=fmt,
            sha256=sha256,
            duration_s=(t_end - t0) / 1e9,
            start_utc=start_utc,
            topics=topics,
            streams=canon,
            messages=messages,
            warnings=tuple(warn),
            metadata=meta,
            pose_source_note=pose_note,
        )

    @staticmethod
    def _topic_infos(with_msgs: list[_Topic]) -> tuple[TopicInfo, ...]:
        grouped: dict[str, list[_Topic]] = {}
        for tp in with_msgs:
            grouped.setdefault(tp.name, []).append(tp)
        infos = []
        for topic, tps in sorted(grouped.items()):
            times = np.concatenate([t.log_ns.array() for t in tps])
            n = int(times.size)
            span = float(times.max() - times.min()) / 1e9 if n > 1 else 0.0
            types = sorted({t.type for t in tps})
            infos.append(
                TopicInfo(
                    name=topic, count=n, rate_hz=(n - 1) / span if span > 0 else 0.0, type=", ".join(types)
                )
            )
        return tuple(infos)

    def _tables(self, with_msgs: list[_Topic], t0: int) -> tuple[list[_Built], dict[str, float]]:
        offsets: dict[str, float] = {}
        decoded = sorted(
            (t for t in with_msgs if t.rows or t.columns is not None),
            key=lambda t: (normalise_type(t.type), t.name),
        )
        per_type: dict[str, int] = {}
        built: list[_Built] = []
        for tp in decoded:
            norm = normalise_type(tp.type)
            log = tp.row_log_ns.array()
            stamp = tp.row_stamp_ns.array()
            t_ns = log
            if (stamp > 0).all():
                off = np.abs(stamp - log) / 1e9
                if float(off.max()) <= HEADER_STAMP_MAX_OFFSET_S:
                    t_ns = stamp
                else:
                    offsets[tp.name] = float(np.median(off))
            elif (stamp > 0).any():
                offsets[tp.name] = float(np.median(np.abs(stamp[stamp > 0] - log[stamp > 0]) / 1e9))
            order = np.argsort(t_ns, kind="stable")
            if tp.columns is not None:
                in_order = order.size < 2 or bool((order[1:] - order[:-1] == 1).all())
                fields, labels = _bulk_columns(tp.columns, None if in_order else order)
            else:
                fields, labels = _columns([tp.rows[i] for i in order])
            n = len(order)
            derive = _DERIVED.get(norm)
            if derive is not None:
                derive(fields, n)
            instance = per_type.get(norm, 0)
            per_type[norm] = instance + 1
            table = TopicTable(
                name=tp.name,
                instance=instance,
                t_s=(t_ns[order] - t0).astype(np.float64) / 1e9,
                fields=fields,
                type=norm,
            )
            built.append(_Built(table=table, labels=labels))
        return built, offsets

    def _finish_streams(self, canon: Mapping[str, Stream], by_key: Mapping[str, _Built]) -> dict[str, Stream]:
        """Provenance topic = the ROS topic; labels for string-coded fields; the payload body renamed."""
        out: dict[str, Stream] = {}
        payload_name = f"pose[{self.bodies.payload}]"
        for sname, s in canon.items():
            b = by_key.get(s.provenance.topic)
            if b is not None:
                labels = dict(s.labels)
                for col, expr in s.provenance.fields.items():
                    if expr in b.labels:
                        labels[col] = b.labels[expr]
                s = replace(s, provenance=replace(s.provenance, topic=b.table.name), labels=labels)
            if sname == payload_name and sname != "pose[payload]":
                s = replace(s, name="pose[payload]")
            out[s.name] = s
        return out


def _drop_before(tp: _Topic, limit_ns: int) -> None:
    """Remove a topic's messages logged before ``limit_ns`` (counts and decoded rows alike)."""
    every = tp.log_ns.array()
    tp.log_ns = _Times()
    tp.log_ns.extend(every[every >= limit_ns])
    rows = tp.row_log_ns.array()
    keep = np.flatnonzero(rows >= limit_ns)
    if keep.size != rows.size:
        if tp.columns is not None:
            tp.columns = {name: v[keep] for name, v in tp.columns.items()}
        else:
            tp.rows = [tp.rows[k] for k in keep.tolist()]
        stamps = tp.row_stamp_ns.array()
        tp.row_stamp_ns, tp.row_log_ns = _Times(), _Times()
        tp.row_stamp_ns.extend(stamps[keep])
        tp.row_log_ns.extend(rows[keep])


def _repeats(t: np.ndarray) -> int:
    """How many values of ``t`` repeat an earlier one (``t.size`` minus its distinct values)."""
    if t.size < 2:
        return 0
    d = np.diff(t)
    if bool((d >= 0).all()):
        return int(np.count_nonzero(d == 0))
    st = np.sort(t)
    return int(np.count_nonzero(st[1:] == st[:-1]))


def _stamp_ns(stamp: Any) -> int:
    return header_stamp_ns({"header": {"stamp": stamp}}) if stamp is not None else 0


def _bulk_columns(
    columns: Mapping[str, np.ndarray], order: np.ndarray | None
) -> tuple[dict[str, np.ndarray], dict[str, dict[int, str]]]:
    """Bulk-decoded columns in time order (``order`` None: already in order, the arrays are taken
    as they are); string columns coded as :func:`_columns` codes them."""
    fields: dict[str, np.ndarray] = {}
    labels: dict[str, dict[int, str]] = {}
    for k, v in columns.items():
        w = v if order is None else v[order]
        if v.dtype == object:
            codes: dict[str, int] = {}
            fields[k] = np.array([codes.setdefault(x, len(codes)) for x in w.tolist()], dtype=np.float64)
            labels[k] = {c: s for s, c in codes.items()}
        else:
            fields[k] = w
    return fields, labels


def _columns(rows: list[dict[str, float | str]]) -> tuple[dict[str, np.ndarray], dict[str, dict[int, str]]]:
    keys: dict[str, None] = {}
    for r in rows:
        if len(r) != len(keys) or any(k not in keys for k in r):
            keys.update(dict.fromkeys(r))
    fields: dict[str, np.ndarray] = {}
    labels: dict[str, dict[int, str]] = {}
    nan = math.nan
    for k in keys:
        values = [r.get(k, nan) for r in rows]
        if any(isinstance(v, str) for v in values):
            codes: dict[str, int] = {}
            arr = np.full(len(values), np.nan)
            for i, v in enumerate(values):
                if isinstance(v, str):
                    arr[i] = codes.setdefault(v, len(codes))
            fields[k] = arr
            labels[k] = {c: s for s, c in codes.items()}
        else:
            fields[k] = np.asarray(values, dtype=np.float64)
    return fields, labels


# ----------------------------------------------------------------------------- checks


def _moving_at(streams: Mapping[str, Stream], t: FloatArray) -> tuple[np.ndarray, str]:
    """Where the vehicle moves (or is armed) at times ``t``, and from which stream that is known."""
    moving = np.zeros(len(t), dtype=bool)
    known = np.zeros(len(t), dtype=bool)
    source = ""
    # the vehicle's own position first, then tracked bodies, the payload last
    candidates = sorted(
        (s for n, s in streams.items() if n == "local_position" or n.startswith("pose[")),
        key=lambda s: (s.name != "local_position", s.name == "pose[payload]", s.name),
    )
    for s in candidates[:1]:
        if len(s) < 3 or not all(c in s.columns for c in ("x_m", "y_m", "z_m")):
            continue
        ts = s.t_s
        xyz = np.stack([s["x_m"], s["y_m"], s["z_m"]], axis=-1)
        dt = np.gradient(ts)
        with np.errstate(invalid="ignore", divide="ignore"):
            speed = np.linalg.norm(np.gradient(xyz, axis=0), axis=-1) / np.where(dt > 0, dt, np.nan)
        height = xyz[:, 2] - np.nanmin(xyz[:, 2])
        state = (speed > 0.2) | (height > 0.3)
        m, k = _sample(ts, state, t)
        moving |= m
        known |= k
        source = f"{s.name} ({s.provenance.topic})"
    armed = streams.get("armed")
    if armed is not None and "armed" in armed.columns:
        m, k = _sample(armed.t_s, armed["armed"] > 0.5, t, hold=True)
        moving |= m
        known |= k
        source = f"{source} and armed" if source else "armed"
    return moving & known, source


def _sample(
    ts: FloatArray, state: np.ndarray, t: FloatArray, *, hold: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    if len(ts) == 0:
        return np.zeros(len(t), bool), np.zeros(len(t), bool)
    i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 1)
    near = (t >= ts[0]) & (t <= ts[-1] + (np.inf if hold else 1.0))
    if not hold:
        near &= np.abs(ts[i] - t) <= 1.0
    return state[i] & near, near


def battery_sign_warnings(
    streams: Mapping[str, Stream], tables: Mapping[str, TopicTable], name: str
) -> list[str]:
    """Warnings for ``sensor_msgs/BatteryState`` streams whose current sign looks reversed.

    After the BatteryState sign is applied, current is positive on discharge.
    A stream whose current is still mostly negative is suspicious when the
    vehicle moves or is armed at the time, when the message's
    ``power_supply_status`` says DISCHARGING, or — with neither to go by —
    in (nearly) every sample. Values are never flipped silently.

    Parameters
    ----------
    streams : Mapping[str, Stream]
        Canonical streams of the log.
    tables : Mapping[str, TopicTable]
        Source tables by ROS topic name (for the message type and status).
    name : str
        File name for the messages.

    Returns
    -------
    list of str
        One sentence per suspicious battery stream.
    """
    out = []
    for sname, s in sorted(streams.items()):
        if s.kind != "battery" or "current_a" not in s.columns:
            continue
        table = tables.get(s.provenance.topic)
        if table is None or table.type != "sensor_msgs/BatteryState":
            continue
        cur = s["current_a"]
        finite = np.isfinite(cur)
        n = int(finite.sum())
        if n == 0:
            continue
        neg = finite & (cur < -_NOISE_A)
        reasons = []
        status = table.fields.get("power_supply_status")
        status_known = False
        if status is not None and len(status) == len(cur):
            st = np.asarray(status, dtype=np.float64)
            dis = finite & (st == _BATTERY_STATE_DISCHARGING)
            status_known = bool((finite & np.isin(st, (1, 2, 3, 4))).any())
            if dis.sum() >= 3 and neg[dis].mean() > 0.5:
                reasons.append(
                    f"power_supply_status says DISCHARGING in {int(dis.sum())} samples, "
                    f"{100.0 * neg[dis].mean():.0f} % of them with charging current"
                )
        moving, source = _moving_at(streams, s.t_s)
        m = moving & finite
        if m.sum() >= 5 and neg[m].mean() > 0.8:
            reasons.append(
                f"{100.0 * neg[m].mean():.0f} % of the {int(m.sum())} samples while the vehicle moves "
                f"(from {source}) are charging current"
            )
        if not reasons and not source and not status_known and neg.mean() > 0.9:
            reasons.append(f"{100.0 * neg.mean():.0f} % of its {n} samples are charging current")
        if reasons:
            out.append(
                f"{name}: {sname} from {s.provenance.topic} (sensor_msgs/BatteryState, negative current = "
                f"discharging) looks sign-reversed: {'; '.join(reasons)}. The publisher probably reports "
                "discharge as positive; the values are kept with the BatteryState sign applied "
                f"(current_a mean {float(np.nanmean(cur)):.3g} A). If it is reversed, map current_a = "
                f'"current" for {s.provenance.topic} in a mapping override.'
            )
        neg_v = s.columns.get("voltage_v")
        if neg_v is not None and bool((neg_v < 0).any()):
            out.append(
                f"{name}: {sname} from {s.provenance.topic} has negative voltages in "
                f"{int((neg_v < 0).sum())} of {len(neg_v)} samples (min {float(np.nanmin(neg_v)):.3g} V): "
                "not a physical battery voltage; kept as published."
            )
    return out


def _no_battery_note(streams: Mapping[str, Stream], topics: tuple[TopicInfo, ...], name: str) -> str:
    if any(s.kind == "battery" for s in streams.values()):
        return ""
    got = [f"{n} from {s.provenance.topic}" for n, s in sorted(streams.items())]
    listed = [f"{t.name} ({t.type})" for t in topics[:12]]
    if len(topics) > 12:
        listed.append(f"and {len(topics) - 12} more")
    role = (
        f"read as a pose/IMU source: {', '.join(got)}" if got else "and no pose, attitude or IMU data either"
    )
    return (
        f"{name}: no battery data (no {' or '.join(_BATTERY_TYPES)} topic); {role}. "
        f"Its topics: {', '.join(listed)}."
    )
