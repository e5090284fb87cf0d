"""Crazyflie uSD-deck binary logs (reference decoder: Bitcraze's ``tools/usdlog/cfusdlog.py``).

The Crazyflie firmware's uSD deck writes one file per logging session, with no
suffix. Layout (little-endian, no padding)::

    u8  0xBC                       magic
    u16 version                    1 or 2
    u16 n_event_types
    n_event_types x:
        u16 id                     0xFFFF = fixedFrequency, the periodic record
        NUL-terminated name
        u16 n_vars
        n_vars NUL-terminated "group.name(T)" strings, T a struct code:
        B b H h I i f, and e (float16) in event payloads
    records until the end:
        u16 id, timestamp (v2: u64 us since boot; v1: u32 ms), values in definition order
    u32 CRC-32 (zlib) of everything before it, written only on a clean stop

Decoding is our own (numpy structured dtypes over the record bytes); this
module never imports Bitcraze code. The firmware drops whole records when its
ring buffer is full, without a counter: those drops are found as gaps in the
periodic stream's timestamps and reported. Each vehicle's log runs on its own
boot clock; :func:`pair_logs` and :func:`align_payload` put the two logs of a
two-vehicle flight (IMRCLab col-trans) on one timeline by the payload position
that both vehicles estimate.
"""

from __future__ import annotations

import re
import struct
import zlib
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
import numpy.typing as npt

from ..errors import CorruptLogError, InputFileError, MissingSignalError
from ..results import Alignment
from ..streams import FlightLog, TopicInfo
from .base import file_sha256
from .mapping import TopicTable, apply_mapping, load_mapping

__all__ = [
    "FIXED_FREQUENCY_ID",
    "CrazyflieReader",
    "EventType",
    "Gaps",
    "UsdLog",
    "align_payload",
    "decode",
    "find_gaps",
    "pair_logs",
    "payload_residual_m",
    "vehicle_from_name",
]

MAGIC = 0xBC
VERSIONS = (1, 2)
#: Event id of the periodic record (``fixedFrequency``).
FIXED_FREQUENCY_ID = 0xFFFF
#: Struct codes the firmware writes -> numpy dtypes.
_DTYPES: Mapping[str, str] = {
    "B": "u1",
    "b": "i1",
    "H": "<u2",
    "h": "<i2",
    "I": "<u4",
    "i": "<i4",
    "f": "<f4",
    "e": "<f2",
}
_VAR_RE = re.compile(r"^(?P<name>[\x21-\x7e]+)\((?P<type>.)\)$")
_NAME_RE = re.compile(r"^[\x20-\x7e]+$")
#: Shortest header entry of a variable: one name character, "(T)" and the NUL.
_MIN_VAR_BYTES = 5
#: Shortest header entry of an event type: id, one name character and its NUL, variable count.
_MIN_TYPE_BYTES = 6
#: A fixedFrequency step longer than this many nominal periods is a ring-buffer drop.
_GAP_FACTOR = 1.5
_VEHICLE_RE = re.compile(r"^(?P<vehicle>[A-Za-z][A-Za-z0-9]*?)_\d+$")

CrcStatus = Literal["ok", "mismatch", "missing"]


@dataclass(frozen=True, slots=True)
class EventType:
    """One event type declared in the header.

    Attributes
    ----------
    id : int
        Record id (0xFFFF for ``fixedFrequency``).
    name : str
        Event name.
    variables : tuple of str
        Variable names without the type suffix (``stateEstimateZ.x``).
    types : str
        Struct code of each variable, in order.
    offset : int
        Byte offset of the entry in the file.
    """

    id: int
    name: str
    variables: tuple[str, ...]
    types: str
    offset: int

    @property
    def payload_bytes(self) -> int:
        """Bytes of one record's values."""
        return sum(np.dtype(_DTYPES[t]).itemsize for t in self.types)


@dataclass(frozen=True, slots=True)
class Gaps:
    """Silent ring-buffer drops found in the periodic stream.

    Attributes
    ----------
    count : int
        Steps longer than 1.5 nominal periods.
    longest_s : float
        The longest step, s (0 when there is no gap).
    records_lost : int
        Estimated records dropped (each gap's length in periods, minus one).
    nominal_period_s : float
        Median step of the periodic stream, s.
    at_s : float or None
        Where the longest gap starts, s since the log start.
    """

    count: int
    longest_s: float
    records_lost: int
    nominal_period_s: float
    at_s: float | None

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "stream": "fixedFrequency",
            "count": self.count,
            "longest_s": self.longest_s,
            "records_lost": self.records_lost,
            "nominal_period_s": self.nominal_period_s,
            "longest_at_s": self.at_s,
        }


@dataclass(frozen=True, slots=True)
class UsdLog:
    """A decoded Crazyflie uSD log, before mapping to canonical streams.

    Attributes
    ----------
    version : int
        File format version (1: u32 ms timestamps, 2: u64 us).
    header_bytes : int
        Length of the header (magic, version and event types).
    file_bytes : int
        File size.
    parsed_bytes : int
        Bytes covered by the header and complete records.
    event_types : tuple of EventType
        Every type the header declares, in header order.
    timestamps_us : Mapping[str, numpy.ndarray]
        Boot-clock time of each record (int64 us) per event name.
    values : Mapping[str, Mapping[str, numpy.ndarray]]
        Decoded variables per event name (float16 and float32 widened to float64, integers as logged).
    crc : {"ok", "mismatch", "missing"}
        ``ok``: the last 4 bytes are the CRC-32 of all before them.
        ``mismatch``: the records end 4 bytes before the end of the file and
        those bytes are not their CRC-32 (damaged bytes). ``missing``: no
        CRC-32 after the records (the log was cut or not stopped cleanly, or
        reading stopped at an undeclared record id).
    warnings : tuple of str
        Damage found while decoding, one sentence each.
    """

    version: int
    header_bytes: int
    file_bytes: int
    parsed_bytes: int
    event_types: tuple[EventType, ...]
    timestamps_us: Mapping[str, npt.NDArray[np.int64]]
    values: Mapping[str, Mapping[str, np.ndarray]]
    crc: CrcStatus
    warnings: tuple[str, ...]


def _cstring(data: bytes, pos: int, limit: int, path: Path, what: str) -> tuple[str, int]:
    end = data.find(b"\0", pos, limit)
    if end < 0:
        raise CorruptLogError(
            f"{path}: the header ends inside {what} at byte {pos:,} (no NUL before byte {limit:,}); "
            "the file is cut in its header or is not a Crazyflie uSD log."
        )
    try:
        text = data[pos:end].decode("ascii")
    except UnicodeDecodeError:
        text = ""
    return text, end + 1


def _parse_header(data: bytes, path: Path) -> tuple[int, list[EventType], int]:
    n = len(data)
    if 0 < n < 5 and data[0] == MAGIC:
        raise CorruptLogError(
            f"{path}: the file is only {n} bytes, cut inside the 5-byte start of its header; "
            "it holds no data, re-copy it from the uSD card."
        )
    if n < 5 or data[0] != MAGIC:
        raise CorruptLogError(
            f"{path}: not a Crazyflie uSD log (it starts with {data[:1].hex() or 'nothing'}, "
            f"a uSD log starts with byte 0x{MAGIC:02x}); check that this is the deck's log file."
        )
    version, n_types = struct.unpack_from("<HH", data, 1)
    if version not in VERSIONS:
        raise CorruptLogError(
            f"{path}: Crazyflie uSD log version {version} is not supported (only 1 and 2); "
            "decode it with the firmware's own tools/usdlog/cfusdlog.py."
        )
    if n_types == 0:
        raise CorruptLogError(f"{path}: the header declares no event types; the log holds no data.")
    if n_types * _MIN_TYPE_BYTES > n - 5:
        raise CorruptLogError(
            f"{path}: the header declares {n_types} event types, more than its {n - 5:,} remaining bytes "
            "can hold; the file is cut in its header or is damaged."
        )
    pos = 5
    types: list[EventType] = []
    seen: dict[int, str] = {}
    for k in range(n_types):
        start = pos
        if pos + 2 > n:
            raise CorruptLogError(
                f"{path}: the header declares {n_types} event types but the file ends at byte {n:,} "
                f"after {k}; the file is cut in its header."
            )
        (eid,) = struct.unpack_from("<H", data, pos)
        name, pos = _cstring(data, pos + 2, n, path, f"the name of event type #{k + 1}")
        if not _NAME_RE.match(name):
            raise CorruptLogError(
                f"{path}: event type #{k + 1} at byte {start:,} has no printable name; "
                "the header is damaged (a variable count before it may be wrong)."
            )
        if pos + 2 > n:
            raise CorruptLogError(f"{path}: the file ends inside the header entry of event {name!r}.")
        (n_vars,) = struct.unpack_from("<H", data, pos)
        pos += 2
        if n_vars * _MIN_VAR_BYTES > n - pos:
            raise CorruptLogError(
                f"{path}: event type {name!r} (byte {start:,}) declares {n_vars} variables, more than "
                f"the remaining {n - pos:,} bytes can hold; the header is damaged."
            )
        names: list[str] = []
        codes: list[str] = []
        for j in range(n_vars):
            at = pos
            spec, pos = _cstring(data, pos, n, path, f"variable #{j + 1} of event {name!r}")
            m = _VAR_RE.match(spec)
            if m is None or m["type"] not in _DTYPES:
                raise CorruptLogError(
                    f"{path}: variable #{j + 1} of event type {name!r} (byte {at:,}) is "
                    f"{spec[:40]!r}, not a 'group.name(T)' entry with T in {''.join(_DTYPES)}; the "
                    f"header is damaged or its variable count ({n_vars}) is wrong."
                )
            names.append(m["name"])
            codes.append(m["type"])
        if name in seen.values():
            raise CorruptLogError(
                f"{path}: event name {name!r} is declared twice in the header (byte {start:,}); "
                "the header is damaged."
            )
        if eid in seen:
            raise CorruptLogError(
                f"{path}: event id {eid} is declared twice in the header ({seen[eid]!r} and {name!r}); "
                "the header is damaged."
            )
        seen[eid] = name
        types.append(EventType(eid, name, tuple(names), "".join(codes), start))
    return version, types, pos


def _record_dtype(et: EventType, version: int) -> np.dtype[np.void]:
    ts = "<u8" if version == 2 else "<u4"
    return np.dtype([("id", "<u2"), ("ts", ts)] + [(f"v{i}", _DTYPES[t]) for i, t in enumerate(et.types)])


def _monotonic(ts: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
    """Records whose timestamps keep the stream non-decreasing.

    A record out of order with a neighbour is dropped (a damaged timestamp, too
    early or too late, costs it and one neighbour), then any record earlier
    than one kept before it. One bad timestamp never drops the rest of the log.
    """
    keep = np.ones(ts.size, dtype=bool)
    if ts.size < 2:
        return keep
    step_ok = ts[1:] >= ts[:-1]
    keep[1:] &= step_ok
    keep[:-1] &= step_ok
    idx = np.flatnonzero(keep)
    kept = ts[idx]
    keep[idx[kept < np.maximum.accumulate(kept)]] = False
    return keep


def decode(path: str | PathLike[str]) -> UsdLog:
    """Decode a Crazyflie uSD log into per-event numpy arrays.

    Parameters
    ----------
    path : path-like
        The log file. Opened read-only.

    Returns
    -------
    UsdLog

    Raises
    ------
    CorruptLogError
        Not a uSD log, an unsupported version, a damaged header, or no
        complete record at all.

    Notes
    -----
    Recoverable damage is a warning on the result: a missing or wrong CRC-32
    (naming the bytes it covers), a log cut inside a record, a record id the
    header does not declare (reading stops there), out-of-order timestamps.
    Nothing allocated depends on a count in the file beyond what the file's
    bytes can hold.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as err:
        raise InputFileError(f"{p}: cannot be read ({err.strerror}); check its permissions.") from err
    n = len(data)
    version, types, header_end = _parse_header(data, p)
    warnings: list[str] = []

    crc_ok = False
    if n - header_end >= 4:
        (stored,) = struct.unpack_from("<I", data, n - 4)
        crc_ok = zlib.crc32(memoryview(data)[: n - 4]) == stored
    end = n - 4 if crc_ok else n

    rec_head = 10 if version == 2 else 6
    size_of = {et.id: rec_head + et.payload_bytes for et in types}
    chunks: dict[int, list[memoryview]] = {et.id: [] for et in types}
    view = memoryview(data)
    pos = header_end
    stop_reason = ""
    while pos + rec_head <= end:
        eid = data[pos] | (data[pos + 1] << 8)
        size = size_of.get(eid)
        if size is None:
            stop_reason = "unknown"
            break
        nxt = pos + size
        if nxt > end:
            stop_reason = "partial"
            break
        chunks[eid].append(view[pos:nxt])
        pos = nxt
    parsed = pos
    n_records = sum(len(c) for c in chunks.values())
    if stop_reason == "unknown":
        bad_id = data[pos] | (data[pos + 1] << 8)
        declared = ", ".join(f"{et.id} ({et.name})" for et in types)
        if n_records == 0:
            raise CorruptLogError(
                f"{p}: the first record (byte {pos:,}) has id {bad_id}, which the header does not "
                f"declare (it declares {declared}); the header is damaged, e.g. a variable count is wrong."
            )
        warnings.append(
            f"{p.name}: the record at byte {pos:,} has id {bad_id}, which the header does not declare "
            f"({declared}); reading stopped there, the last {n - pos:,} bytes of {n:,} were not read."
        )
    elif n_records == 0:
        raise CorruptLogError(
            f"{p}: the log holds no complete record after its {header_end:,}-byte header "
            f"({n - header_end:,} bytes follow it); the logging stopped before any data was written."
        )

    if crc_ok:
        crc: CrcStatus = "ok"
    elif stop_reason == "" and n - parsed == 4:
        crc = "mismatch"
        (stored,) = struct.unpack_from("<I", data, n - 4)
        computed = zlib.crc32(view[: n - 4])
        warnings.append(
            f"{p.name}: the CRC-32 over the first {n - 4:,} bytes is {computed:08x} but the log stores "
            f"{stored:08x}; some of its bytes are damaged, so values may be wrong."
        )
    else:
        crc = "missing"
        left = n - parsed
        if stop_reason == "unknown":
            pass  # already said where reading stopped
        elif left == 0:
            warnings.append(
                f"{p.name}: no CRC-32 after the last record: the log of {n:,} bytes was not stopped "
                "cleanly (cut or power lost), so its bytes cannot be checked."
            )
        else:
            warnings.append(
                f"{p.name}: the log is cut inside a record: the last {left:,} bytes of {n:,} were not "
                "read and there is no CRC-32 (it was not stopped cleanly)."
            )

    ts_all: dict[str, npt.NDArray[np.int64]] = {}
    values: dict[str, dict[str, np.ndarray]] = {}
    n_out_of_order = 0
    for et in types:
        dt = _record_dtype(et, version)
        raw = np.frombuffer(b"".join(chunks[et.id]), dtype=dt)
        ts = raw["ts"].astype(np.int64)
        if version == 1:
            ts = ts * 1000
        keep = _monotonic(ts)
        n_out_of_order += int((~keep).sum())
        ts_all[et.name] = ts[keep]
        cols: dict[str, np.ndarray] = {}
        for i, (var, code) in enumerate(zip(et.variables, et.types, strict=True)):
            col = raw[f"v{i}"][keep]
            if code in "ef":
                with np.errstate(invalid="ignore"):  # signalling NaNs in damaged bytes become quiet NaNs
                    cols[var] = col.astype(np.float64)
            else:
                cols[var] = col.copy()
        values[et.name] = cols
    if n_out_of_order:
        warnings.append(
            f"{p.name}: {n_out_of_order} records with out-of-order timestamps (damaged records) were "
            "left out."
        )
    return UsdLog(
        version=version,
        header_bytes=header_end,
        file_bytes=n,
        parsed_bytes=parsed + (4 if crc_ok else 0),
        event_types=tuple(types),
        timestamps_us=ts_all,
        values=values,
        crc=crc,
        warnings=tuple(warnings),
    )


def find_gaps(ts_us: npt.NDArray[np.int64], t0_us: int) -> Gaps:
    """Ring-buffer drops in a periodic stream: steps longer than 1.5 nominal periods.

    Parameters
    ----------
    ts_us : numpy.ndarray
        Record times, us, non-decreasing.
    t0_us : int
        Time of the log start, us (for :attr:`Gaps.at_s`).
    """
    if ts_us.size < 3:
        return Gaps(0, 0.0, 0, 0.0, None)
    dt = np.diff(ts_us).astype(np.float64)
    nominal = float(np.median(dt))
    if nominal <= 0:
        return Gaps(0, 0.0, 0, 0.0, None)
    gap = dt > _GAP_FACTOR * nominal
    if not gap.any():
        return Gaps(0, 0.0, 0, nominal / 1e6, None)
    i = int(np.argmax(dt))
    lost = int(np.sum(np.rint(dt[gap] / nominal) - 1))
    return Gaps(
        int(gap.sum()), float(dt[i]) / 1e6, max(lost, 0), nominal / 1e6, float(ts_us[i] - t0_us) / 1e6
    )


def vehicle_from_name(path: str | PathLike[str]) -> str | None:
    """The vehicle of a col-trans log from its file name: ``cf3_02`` -> ``cf3`` (None if no prefix)."""
    m = _VEHICLE_RE.match(Path(path).name)
    return m["vehicle"] if m else None


class CrazyflieReader:
    """Crazyflie uSD-deck binary logs (files without a suffix), versions 1 and 2."""

    name: ClassVar[str] = "crazyflie"
    suffixes: ClassVar[tuple[str, ...]] = ()
    description: ClassVar[str] = "Crazyflie uSD-card log"

    def sniff(self, path: Path, head: bytes) -> bool:
        """True when the head is a sane uSD header: 0xBC, version 1/2, event types, a printable name."""
        if len(head) < 3 or head[0] != MAGIC or struct.unpack_from("<H", head, 1)[0] not in VERSIONS:
            return False
        if len(head) < 8:  # a file cut inside its header: the reader says so
            return len(head) < 5 or struct.unpack_from("<H", head, 3)[0] > 0
        if struct.unpack_from("<H", head, 3)[0] == 0:
            return False
        end = head.find(b"\0", 7)
        name = head[7:end] if end >= 0 else head[7:]
        return len(name) > 0 and all(0x20 <= c < 0x7F for c in name)

    def read(
        self,
        path: Path,
        *,
        streams: Collection[str] | None = None,
        vehicle: str | None = None,
    ) -> FlightLog:
        """Read a uSD log into canonical streams (see :class:`~rotequil_logs.ingest.base.Reader`).

        ``vehicle`` names the vehicle (default: the file-name prefix, ``cf3_02`` -> ``cf3``).

        Raises
        ------
        CorruptLogError
            Not a uSD log, a damaged header, or no complete record.
        """
        log = decode(path)
        firsts = [int(t[0]) for t in log.timestamps_us.values() if t.size]
        lasts = [int(t[-1]) for t in log.timestamps_us.values() if t.size]
        if not firsts:
            raise CorruptLogError(
                f"{path}: none of its records has a usable timestamp (every one is out of order); "
                "the log is damaged."
            )
        t0, t1 = min(firsts), max(lasts)
        warnings = list(log.warnings)

        tables: list[TopicTable] = []
        topics: list[TopicInfo] = []
        events: list[dict[str, Any]] = []
        for et in log.event_types:
            ts = log.timestamps_us[et.name]
            t_s = (ts - t0) / 1e6
            n = int(ts.size)
            span = float(t_s[-1] - t_s[0]) if n > 1 else 0.0
            kind = "periodic" if et.id == FIXED_FREQUENCY_ID else "event"
            topics.append(
                TopicInfo(
                    name=et.name,
                    count=n,
                    rate_hz=(n - 1) / span if span > 0 else 0.0,
                    type=f"{kind} id {et.id}",
                )
            )
            events.append(
                {
                    "id": et.id,
                    "name": et.name,
                    "records": n,
                    "record_payload_bytes": et.payload_bytes,
                    "variables": [f"{v}({c})" for v, c in zip(et.variables, et.types, strict=True)],
                    "first_s": float(t_s[0]) if n else None,
                    "last_s": float(t_s[-1]) if n else None,
                    "first_boot_us": int(ts[0]) if n else None,
                    "last_boot_us": int(ts[-1]) if n else None,
                }
            )
            if n:
                tables.append(
                    TopicTable(name=et.name, instance=0, t_s=t_s, fields=dict(log.values[et.name]), type=kind)
                )

        details: dict[str, Any] = {
            "version": log.version,
            "header_bytes": log.header_bytes,
            "file_bytes": log.file_bytes,
            "parsed_bytes": log.parsed_bytes,
            "crc32": log.crc,
            "boot_time_start_s": t0 / 1e6,
            "events": events,
        }
        periodic = log.timestamps_us.get(
            next((et.name for et in log.event_types if et.id == FIXED_FREQUENCY_ID), "")
        )
        if periodic is not None:
            gaps = find_gaps(periodic, t0)
            details["gaps"] = gaps.to_dict()
            if gaps.count:
                warnings.append(
                    f"{path.name}: {gaps.count} gap{'s' if gaps.count > 1 else ''} in the fixedFrequency "
                    "records (ring-buffer drops, "
                    f"about {gaps.records_lost} records lost), the longest {gaps.longest_s * 1e3:.1f} ms "
                    f"at {gaps.at_s:.3f} s against the nominal {gaps.nominal_period_s * 1e3:.1f} ms."
                )

        sha = file_sha256(path)
        canon = apply_mapping(
            load_mapping(self.name),
            tables,
            source=str(path),
            sha256=sha,
            kinds=None if streams is None else set(streams),
        )
        metadata = {"log_version": str(log.version), "crc32": log.crc, "time_base": "boot clock, us"}
        name = vehicle or vehicle_from_name(path)
        if name:
            metadata["vehicle"] = name
        return FlightLog(
            source=path,
            format=self.name,
            sha256=sha,
            duration_s=(t1 - t0) / 1e6,
            start_utc=None,
            topics=tuple(topics),
            streams=canon,
            warnings=tuple(warnings),
            metadata=metadata,
            details=details,
        )


# ------------------------------------------------------------------ several vehicles, several clocks

_GROUP_RE = re.compile(r"^\s*-\s+(?P<names>[A-Za-z][\w.-]*(?:[ \t]+[A-Za-z][\w.-]*)+)\s*$")


def _groups_from_data_yaml(path: Path) -> list[list[str]]:
    """Groups of log names (``- cf3_02 cf9_02`` list items) in a col-trans ``data.yaml``."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise InputFileError(f"{path}: cannot be read ({err}); check the file.") from err
    out = []
    for line in text.splitlines():
        m = _GROUP_RE.match(line.split("#", 1)[0])
        if m:
            out.append(m["names"].split())
    return out


def _flight_number(path: Path) -> str | None:
    m = re.match(r"^[A-Za-z][A-Za-z0-9]*?_(?P<n>\d+)$", path.name)
    return m["n"] if m else None


def pair_logs(paths: Iterable[str | PathLike[str]]) -> list[tuple[Path, Path]]:
    """The two logs of each flight among ``paths``.

    A ``data.yaml`` beside the logs (the col-trans layout: list items such as
    ``- cf3_02 cf9_02`` naming the logs of one flight) decides first; logs it
    does not pair are paired by their flight number when exactly two of the
    given logs share it (``cf3_02`` with ``cf9_02``). For a group of three
    vehicles, the first log is paired with each of the others.

    Parameters
    ----------
    paths : iterable of path-like
        Log files.

    Returns
    -------
    list of (Path, Path)
        Pairs in the order the first member was given; logs without a partner are left out.
    """
    given = [Path(p) for p in paths]
    by_name: dict[str, list[Path]] = {}
    for p in given:
        by_name.setdefault(p.name, []).append(p)
    pairs: list[tuple[Path, Path]] = []
    used: set[Path] = set()
    yamls = {p.parent / "data.yaml" for p in given}
    for y in sorted(yamls):
        if not y.is_file():
            continue
        for group in _groups_from_data_yaml(y):
            members = [
                next((p for p in by_name.get(g, []) if p.parent / "data.yaml" == y), None) for g in group
            ]
            present = [m for m in members if m is not None and m not in used]
            if len(present) < 2:
                continue
            for other in present[1:]:
                pairs.append((present[0], other))
            used.update(present)
    by_number: dict[str, list[Path]] = {}
    for p in given:
        num = _flight_number(p)
        if p not in used and num is not None:
            by_number.setdefault(num, []).append(p)
    for group_paths in by_number.values():
        if len(group_paths) == 2:
            pairs.append((group_paths[0], group_paths[1]))
    order = {p: i for i, p in enumerate(given)}
    pairs.sort(key=lambda pr: order[pr[0]])
    return pairs


def _payload_xyz(log: FlightLog) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    s = log.stream("pose[payload]")
    xyz = np.stack([s["x_m"], s["y_m"], s["z_m"]], axis=-1)
    ok = np.isfinite(xyz).all(axis=1)
    return s.t_s[ok], xyz[ok]


def _resample(
    t: npt.NDArray[np.float64], xyz: npt.NDArray[np.float64], grid: npt.NDArray[np.float64], max_gap_s: float
) -> npt.NDArray[np.float64]:
    """Linear interpolation onto ``grid``; NaN outside the samples and inside gaps longer than ``max_gap_s``."""
    out = np.stack([np.interp(grid, t, xyz[:, k]) for k in range(3)], axis=-1)
    i = np.searchsorted(t, grid)
    inside = (i > 0) & (i < t.size)
    ic = np.clip(i, 1, max(t.size - 1, 1))
    span = t[ic] - t[ic - 1]
    exact = np.isin(grid, t)
    ok = (inside & (span <= max_gap_s)) | exact
    out[~ok] = np.nan
    return out


def payload_residual_m(reference: FlightLog, other: FlightLog, offset_s: float) -> tuple[float, float, float]:
    """Payload-position difference between two logs once ``other`` is shifted by ``offset_s``.

    Parameters
    ----------
    reference, other : FlightLog
        Logs with a ``pose[payload]`` stream.
    offset_s : float
        ``reference t_s = other t_s + offset_s``.

    Returns
    -------
    (rms_m, max_m, overlap_s) : tuple of float
        RMS and largest 3-D distance between the two payload estimates at the
        reference's sample times inside the overlap (other interpolated
        linearly, never across one of its gaps longer than 50 ms), and the
        overlap's length, s.

    Raises
    ------
    MissingSignalError
        A log has no payload position, or the two do not overlap.
    """
    tr, pr = _payload_xyz(reference)
    to, po = _payload_xyz(other)
    moved = _resample(to + offset_s, po, tr, 0.05)
    ok = np.isfinite(moved).all(axis=1)
    if ok.sum() < 2:
        raise MissingSignalError(
            f"{other.source}: its payload positions do not overlap those of {reference.source} "
            f"at a clock offset of {offset_s:.3f} s."
        )
    d = np.linalg.norm(moved[ok] - pr[ok], axis=1)
    return float(np.sqrt(np.mean(d**2))), float(d.max()), float(tr[ok][-1] - tr[ok][0])


def align_payload(
    reference: FlightLog,
    other: FlightLog,
    *,
    rate_hz: float = 200.0,
    max_lag_s: float | None = None,
    min_overlap: float = 0.5,
) -> Alignment:
    """Put ``other``'s clock on ``reference``'s by cross-correlating the payload position both estimate.

    Both payload tracks (``pose[payload]``, 3-D, the same body in the same
    motion-capture frame) are resampled onto one grid; for every lag with at
    least ``min_overlap`` of the shorter track overlapping, the mean squared
    distance between the two tracks over the overlap is computed from their
    FFT cross-correlation; the lag of the smallest distance is refined to
    sub-sample precision with a parabola through its neighbours.

    Parameters
    ----------
    reference, other : FlightLog
        Logs with a ``pose[payload]`` stream (e.g. the two vehicles of one col-trans flight).
    rate_hz : float
        Grid rate, Hz.
    max_lag_s : float, optional
        Largest offset searched, s (default: any offset leaving the overlap).
    min_overlap : float
        Least overlap, as a fraction of the shorter track.

    Returns
    -------
    Alignment
        ``offset_s`` with ``reference t_s = other t_s + offset_s``; method
        ``"xcorr:pose[payload]"``; ``confidence`` the share of the payload
        motion's variance the aligned tracks agree on (1 - residual / spread,
        0..1); ``detail`` the residual payload-position difference after
        alignment (RMS and max, mm) and the boot-clock offset.

    Raises
    ------
    MissingSignalError
        A log has no payload position or too few samples.
    """
    tr, pr = _payload_xyz(reference)
    to, po = _payload_xyz(other)
    if tr.size < 10 or to.size < 10:
        raise MissingSignalError(
            f"{other.source}: too few payload positions to align ({tr.size} and {to.size} samples)."
        )
    dt = 1.0 / rate_hz
    gr = np.arange(tr[0], tr[-1], dt)
    go = np.arange(to[0], to[-1], dt)
    a = _resample(tr, pr, gr, 0.5)
    b = _resample(to, po, go, 0.5)
    centre = np.asarray(np.nanmean(a, axis=0), dtype=np.float64)  # a common shift: differences stay
    a = a - centre
    b = b - centre
    ma = np.asarray(np.isfinite(a).all(axis=1), dtype=np.float64)
    mb = np.asarray(np.isfinite(b).all(axis=1), dtype=np.float64)
    a = np.where(ma[:, None] > 0, a, 0.0)
    b = np.where(mb[:, None] > 0, b, 0.0)
    size = 1 << int(np.ceil(np.log2(a.shape[0] + b.shape[0])))

    def xc(u: npt.NDArray[np.float64], v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        # full cross-correlation c[k] = sum_i u[i + k] v[i], lags k = -(len(v)-1) .. len(u)-1
        r = np.fft.irfft(np.fft.rfft(u, size) * np.conj(np.fft.rfft(v, size)), size)
        return np.concatenate([r[size - (v.size - 1) :], r[: u.size]])

    # mean squared 3-D distance over the overlap at every lag, from correlations:
    # sum |a - b|^2 = sum |a|^2 mb + sum ma |b|^2 - 2 sum a.b
    cross = sum(xc(a[:, k], b[:, k]) for k in range(3))
    ea = xc((a**2).sum(axis=1), mb)
    eb = xc(ma, (b**2).sum(axis=1))
    count = np.rint(xc(ma, mb))
    lags = np.arange(-(b.shape[0] - 1), a.shape[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        msd = np.asarray(np.maximum(ea + eb - 2.0 * cross, 0.0) / count, dtype=np.float64)
    ok = (count >= max(min_overlap * min(ma.sum(), mb.sum()), 3.0)) & np.isfinite(msd)
    if max_lag_s is not None:
        # lag k: other's grid sample i meets reference grid sample i + k
        ok &= np.abs(gr[0] - go[0] + lags * dt) <= max_lag_s
    if not ok.any():
        raise MissingSignalError(
            f"{other.source}: its payload track does not overlap that of {reference.source} "
            "by enough to align the clocks."
        )
    k = int(np.argmin(np.where(ok, msd, np.inf)))
    frac = 0.0
    if 0 < k < msd.size - 1 and ok[k - 1] and ok[k + 1]:
        y0, y1, y2 = msd[k - 1], msd[k], msd[k + 1]
        den = y0 - 2 * y1 + y2
        if den > 0:
            frac = float(np.clip(0.5 * (y0 - y2) / den, -0.5, 0.5))
    offset = float(gr[0] - go[0] + (lags[k] + frac) * dt)
    spread = float(np.sum(ma[:, None] * (a - (a * ma[:, None]).sum(axis=0) / ma.sum()) ** 2) / ma.sum())
    confidence = float(np.clip(1.0 - msd[k] / spread, 0.0, 1.0)) if spread > 0 else 0.0
    rms, worst, overlap = payload_residual_m(reference, other, offset)
    boot_ref = reference.details.get("boot_time_start_s")
    boot_other = other.details.get("boot_time_start_s")
    detail = (
        f"payload position residual after alignment {rms * 1e3:.1f} mm RMS, {worst * 1e3:.1f} mm max "
        f"over {overlap:.2f} s"
    )
    if isinstance(boot_ref, float) and isinstance(boot_other, float):
        detail += f"; boot clocks differ by {boot_ref - boot_other + offset:+.4f} s"
    return Alignment(
        source=str(other.source),
        offset_s=offset,
        method="xcorr:pose[payload]",
        confidence=confidence,
        detail=detail,
    )
