"""A small, standard-conforming PX4 ULog writer (file format version 1).

Used by the tests and the sample data to write logs with known content; the
files it writes are read back by pyulog, the reference reader. Topics are
given the way pyulog returns them: a dict of flat field names to arrays,
where array and nested fields are spelled ``q[0]`` and ``esc[2].esc_current``.

Examples
--------
>>> import numpy as np, tempfile, os
>>> t = np.arange(0, 1_000_000, 100_000, dtype=np.uint64)
>>> path = os.path.join(tempfile.mkdtemp(), "x.ulg")
>>> _ = write_ulog(path, {"battery_status": {"timestamp": t, "voltage_v": np.full(10, 12.0),
...                                      "current_a": np.full(10, 3.0)}})
>>> from pyulog import ULog
>>> float(ULog(path).get_dataset("battery_status").data["current_a"][0])
3.0
"""

from __future__ import annotations

import os
import re
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..atomic import write_bytes_atomic

__all__ = ["LoggedText", "write_ulog"]

_MAGIC = b"ULog\x01\x12\x35"
_VERSION = 1

_NUMPY_TO_ULOG = {
    np.dtype(np.float32): "float",
    np.dtype(np.float64): "double",
    np.dtype(np.int8): "int8_t",
    np.dtype(np.uint8): "uint8_t",
    np.dtype(np.int16): "int16_t",
    np.dtype(np.uint16): "uint16_t",
    np.dtype(np.int32): "int32_t",
    np.dtype(np.uint32): "uint32_t",
    np.dtype(np.int64): "int64_t",
    np.dtype(np.uint64): "uint64_t",
    np.dtype(np.bool_): "bool",
}

_FIELD_RE = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:\[(?P<idx>\d+)\])?(?:\.(?P<rest>.+))?$")

# PX4 log levels (ASCII digits as in the ULog spec)
_LEVELS = {
    "emerg": 48,
    "alert": 49,
    "crit": 50,
    "error": 51,
    "warning": 52,
    "notice": 53,
    "info": 54,
    "debug": 55,
}


@dataclass(frozen=True, slots=True)
class LoggedText:
    """A text message to log (``L`` message).

    Attributes
    ----------
    timestamp_us : int
        Microseconds since boot.
    text : str
        The message.
    level : str
        One of emerg, alert, crit, error, warning, notice, info, debug.
    """

    timestamp_us: int
    text: str
    level: str = "info"


def _msg(msg_type: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), msg_type[0]) + payload


def _key_value(key_type: str, key: str, value: bytes) -> bytes:
    k = f"{key_type} {key}".encode()
    return struct.pack("<B", len(k)) + k + value


def _param_bytes(name: str, value: float | int) -> bytes:
    if isinstance(value, int) and not isinstance(value, bool):
        return _key_value("int32_t", name, struct.pack("<i", value))
    return _key_value("float", name, struct.pack("<f", float(value)))


@dataclass(slots=True)
class _Field:
    ulog_type: str  # scalar type name, or "" for a nested struct
    nested: _Struct | None
    length: int  # array length, 0 for a scalar


class _Struct:
    """A message format built from flat pyulog-style field names."""

    def __init__(self, type_name: str) -> None:
        self.type_name = type_name
        self.fields: dict[str, _Field] = {}

    def add(self, flat: str, dtype: np.dtype[Any], parent: str) -> None:
        m = _FIELD_RE.match(flat)
        if not m:
            raise ValueError(f"field name {flat!r} is not a ULog field name")
        name, idx, rest = m.group("name"), m.group("idx"), m.group("rest")
        length = int(idx) + 1 if idx is not None else 0
        entry = self.fields.get(name)
        if rest is None:
            if dtype not in _NUMPY_TO_ULOG:
                raise ValueError(f"field {flat!r}: dtype {dtype} has no ULog type")
            if entry is None:
                self.fields[name] = _Field(_NUMPY_TO_ULOG[dtype], None, length)
            else:
                entry.length = max(entry.length, length)
            return
        if entry is None:
            entry = _Field("", _Struct(f"{parent}_{name}"), length)
            self.fields[name] = entry
        else:
            entry.length = max(entry.length, length)
        assert entry.nested is not None
        entry.nested.add(rest, dtype, f"{parent}_{name}")

    def nested_structs(self) -> list[_Struct]:
        out: list[_Struct] = []
        for f in self.fields.values():
            if f.nested is not None:
                out.extend(f.nested.nested_structs())
                out.append(f.nested)
        return out

    def format_string(self) -> str:
        parts = []
        for name, f in self.fields.items():
            tname = f.nested.type_name if f.nested is not None else f.ulog_type
            arr = f"[{f.length}]" if f.length else ""
            parts.append(f"{tname}{arr} {name};")
        return f"{self.type_name}:" + "".join(parts)

    def struct_code(self) -> str:
        code = ""
        for f in self.fields.values():
            n = max(f.length, 1)
            code += (f.nested.struct_code() if f.nested is not None else _CODES[f.ulog_type]) * n
        return code

    def flat_order(self, prefix: str = "") -> list[str]:
        out: list[str] = []
        for name, f in self.fields.items():
            idxs = [f"[{i}]" for i in range(f.length)] if f.length else [""]
            for ix in idxs:
                if f.nested is not None:
                    out.extend(f.nested.flat_order(f"{prefix}{name}{ix}."))
                else:
                    out.append(f"{prefix}{name}{ix}")
        return out


_CODES = {
    "float": "f",
    "double": "d",
    "int8_t": "b",
    "uint8_t": "B",
    "int16_t": "h",
    "uint16_t": "H",
    "int32_t": "i",
    "uint32_t": "I",
    "int64_t": "q",
    "uint64_t": "Q",
    "bool": "?",
}


def _split_instance(key: str) -> tuple[str, int]:
    m = re.match(r"^(.*)\[(\d+)\]$", key)
    return (m.group(1), int(m.group(2))) if m else (key, 0)


def write_ulog(
    path: str | os.PathLike[str],
    topics: Mapping[str, Mapping[str, npt.ArrayLike]],
    *,
    start_timestamp_us: int | None = None,
    parameters: Mapping[str, float | int] | None = None,
    parameter_changes: Sequence[tuple[int, str, float | int]] = (),
    info: Mapping[str, str] | None = None,
    messages: Iterable[LoggedText] = (),
    dropouts: Sequence[tuple[int, int]] = (),
) -> Path:
    """Write a ULog file.

    Parameters
    ----------
    path : path-like
        Output file; written to a temporary file first, then renamed.
    topics : Mapping
        ``"topic"`` or ``"topic[instance]"`` -> ``{field: array}``; every topic
        needs a ``timestamp`` field (microseconds since boot, integer). Arrays
        keep their numpy dtype (``float64`` becomes ``double``); floats meant
        as PX4 ``float`` should be ``float32``.
    start_timestamp_us : int, optional
        Header timestamp; defaults to the smallest data timestamp.
    parameters : Mapping, optional
        Initial parameters (``int`` -> ``int32_t``, else ``float``).
    parameter_changes : sequence of (timestamp_us, name, value)
        Parameters changed during the log (written at their time).
    info : Mapping, optional
        ``I`` messages (strings), e.g. ``{"sys_name": "PX4"}``.
    messages : iterable of LoggedText
        Text messages.
    dropouts : sequence of (timestamp_us, duration_ms)
        Dropout markers written at the given times.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    path = Path(path)
    info = {"sys_name": "PX4", "ver_hw": "ROTEQUIL_SIM", **(info or {})}
    parameters = dict(parameters or {})

    # formats, one per topic name (instances share a format)
    formats: dict[str, _Struct] = {}
    columns: dict[str, dict[str, np.ndarray]] = {}
    for key, fields in topics.items():
        name, _ = _split_instance(key)
        cols = {f: np.asarray(v) for f, v in fields.items()}
        if "timestamp" not in cols:
            raise ValueError(f"topic {key}: a 'timestamp' field is required")
        cols["timestamp"] = cols["timestamp"].astype(np.uint64)
        columns[key] = cols
        fmt = formats.setdefault(name, _Struct(name))
        for f in ["timestamp", *[c for c in cols if c != "timestamp"]]:
            fmt.add(f, cols[f].dtype, name)

    all_ts = [int(c["timestamp"].min()) for c in columns.values() if len(c["timestamp"])]
    start = start_timestamp_us if start_timestamp_us is not None else (min(all_ts) if all_ts else 0)

    out = bytearray(_MAGIC + struct.pack("<BQ", _VERSION, start))
    out += _msg(b"B", bytes(8) + bytes(8) + bytes(24))
    for k, v in info.items():
        out += _msg(b"I", _key_value(f"char[{len(v.encode())}]", k, v.encode()))
    written: set[str] = set()
    for fmt in formats.values():
        for sub in [*fmt.nested_structs(), fmt]:
            if sub.type_name not in written:
                out += _msg(b"F", sub.format_string().encode())
                written.add(sub.type_name)
    for pname, pval in parameters.items():
        out += _msg(b"P", _param_bytes(pname, pval))

    # subscriptions
    packers: dict[int, tuple[struct.Struct, list[str], dict[str, np.ndarray]]] = {}
    for msg_id, (key, cols) in enumerate(columns.items()):
        name, instance = _split_instance(key)
        out += _msg(b"A", struct.pack("<BH", instance, msg_id) + name.encode())
        fmt = formats[name]
        order = fmt.flat_order()
        packers[msg_id] = (struct.Struct("<H" + fmt.struct_code()), order, cols)

    # data, interleaved by time
    events: list[tuple[int, int, int, bytes]] = []  # (t, priority, seq, bytes)
    seq = 0
    for msg_id, (packer, order, cols) in packers.items():
        n = len(cols["timestamp"])
        filled = {f: cols[f].tolist() if f in cols else [0] * n for f in order}
        for i in range(n):
            vals = [filled[f][i] for f in order]
            payload = packer.pack(msg_id, *vals)
            events.append((int(cols["timestamp"][i]), 1, seq, _msg(b"D", payload)))
            seq += 1
    for m in messages:
        level = _LEVELS[m.level]
        payload = struct.pack("<BQ", level, int(m.timestamp_us)) + m.text.encode()
        events.append((int(m.timestamp_us), 0, seq, _msg(b"L", payload)))
        seq += 1
    for t, pname, pval in parameter_changes:
        events.append((int(t), 0, seq, _msg(b"P", _param_bytes(pname, pval))))
        seq += 1
    for t, dur_ms in dropouts:
        events.append((int(t), 2, seq, _msg(b"O", struct.pack("<H", int(dur_ms)))))
        seq += 1
    events.sort()
    for _, _, _, b in events:
        out += b

    write_bytes_atomic(path, bytes(out))
    return path
