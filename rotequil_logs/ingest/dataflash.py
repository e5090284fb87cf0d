"""ArduPilot DataFlash ``.bin`` adapter (reference reader: pymavlink ``DFReader``).

pymavlink parses the records; this module reads the whole file once, keeps
each message type's raw field values, turns them into one
:class:`~rotequil_logs.ingest.mapping.TopicTable` per type and instance
(``BAT`` ``Inst``, ``ESC`` ``Instance``, or the legacy numbered names
``BAT2``/``ESC3``) and lets ``mappings/dataflash.toml`` say which become
canonical streams.

What the adapter decides, and where it says so:

* **Time** is boot time: ``TimeUS``, or ``TimeMS`` × 1000 in legacy logs,
  except legacy ``GPS*`` records whose ``TimeMS`` is GPS time of week (their
  ``T`` field is boot time). Records without a time field (``PARM``, legacy
  ``EV``) take the time of the record before them. ``t_s`` counts from the
  earliest boot time; ``duration_s`` is latest − earliest, over the records
  that carry a time of their own. GPS week time never enters ``t_s``; it only
  gives :attr:`FlightLog.start_utc` (GPS − UTC leap seconds from a table).
* **Legacy centi-units**: integer-coded ``CURR.Volt``/``CURR.Curr``
  (ArduCopter 3.3) are divided by 100; the stream's provenance says so.
* **Damage**: pymavlink stops silently at a record cut by the end of the
  file and skips garbage between records; both are measured here (bytes
  consumed by records vs. file size) and reported as warnings.
* pymavlink prints to stdout/stderr; that output is captured so stdout stays
  clean for ``--json``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import math
import re
import struct
import tempfile
from collections.abc import Collection, Iterable, Iterator, Mapping, Sequence
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from ..config import validate_mapping
from ..errors import ConfigError, CorruptLogError
from ..frames import EULER_SCRATCH_BUFFERS, euler_zyx_rows
from ..streams import FlightLog, FloatArray, LogMessage, Stream, TopicInfo
from .base import describe_error, non_decreasing, one_line, ordered_mask
from .engine import resolve_engine
from .mapping import TopicTable, apply_mapping, load_mapping, split_instances

__all__ = ["DataFlashReader", "derive_tables", "empty_battery_warnings", "gps_to_utc"]

MAGIC = b"\xa3\x95\x80"  # record header + type 128 (FMT): every DataFlash log starts with FMT
_STRING_CHARS = frozenset("nNZ")
_INTEGER_CHARS = frozenset("bBhHiIqQM")
_GPS_EPOCH = datetime(1980, 1, 6, tzinfo=UTC)
#: (first UTC day it applies, GPS - UTC in seconds), IERS Bulletin C; newest last.
_LEAP_SECONDS = (
    (datetime(1999, 1, 1, tzinfo=UTC), 13),
    (datetime(2006, 1, 1, tzinfo=UTC), 14),
    (datetime(2009, 1, 1, tzinfo=UTC), 15),
    (datetime(2012, 7, 1, tzinfo=UTC), 16),
    (datetime(2015, 7, 1, tzinfo=UTC), 17),
    (datetime(2017, 1, 1, tzinfo=UTC), 18),
)
# MAV_TYPE numbers for pymavlink's mode tables, by the firmware name a log's MSG records carry
_VEHICLE_TYPES = (
    ("copter", ("ArduCopter", "APM:Copter", "Copter"), 2),
    ("helicopter", ("Heli",), 4),
    ("plane", ("ArduPlane", "APM:Plane", "Plane"), 1),
    ("rover", ("ArduRover", "APM:Rover", "Rover"), 10),
    ("sub", ("ArduSub",), 12),
    ("blimp", ("Blimp",), 7),
)
# pymavlink's own reports of records it could not decode (framing damage is measured separately)
_PYMAVLINK_ERROR = re.compile(r"Failed to parse|bad msg|Unsupported format|Failed to transform")
_FIRMWARE_RE = re.compile(r"^(APM:\w+|Ardu\w+|Blimp)\s+V\d")
_MAX_GPS_WEEK = 10_000.0  # the year 2171
_MS_PER_WEEK = 604_800_000.0
# boot-time microseconds beyond this (about 100 years) are damage, not time
_MAX_BOOT_US = 100 * 365 * 86_400 * 1e6
_FMT_TYPE = 0x80
_FMT_HEADER = b"\xa3\x95\x80"
_FMT_LEN = 89


def gps_to_utc(week: float, ms_of_week: float) -> datetime:
    """UTC time of a GPS week number and milliseconds of week, with the leap seconds of that date.

    Raises
    ------
    ValueError
        The week is outside 0..10000 or the milliseconds outside two weeks (damage, not a time).

    Examples
    --------
    >>> gps_to_utc(2000, 0.0).isoformat()
    '2018-05-05T23:59:42+00:00'
    """
    week, ms_of_week = float(week), float(ms_of_week)
    if not (0.0 <= week <= _MAX_GPS_WEEK and 0.0 <= ms_of_week <= 2 * _MS_PER_WEEK):
        raise ValueError(f"GPS week {week!r} / ms of week {ms_of_week!r} is not a GPS time")
    gps = _GPS_EPOCH + timedelta(weeks=week, milliseconds=ms_of_week)
    leap = 0
    for start, offset in _LEAP_SECONDS:
        if gps - timedelta(seconds=offset) >= start:
            leap = offset
    return gps - timedelta(seconds=leap)


@dataclasses.dataclass
class _TypeData:
    """Raw records of one message type while the file is read."""

    name: str
    fmt: Any  # pymavlink DFFormat
    time_col: int | None  # column holding this type's boot time
    time_scale: int  # to microseconds
    rows: list[list[Any]] = dataclasses.field(default_factory=list)
    t_us: list[float] = dataclasses.field(default_factory=list)  # own or inherited, NaN before any
    own_time: list[bool] = dataclasses.field(default_factory=list)


def _time_rule(name: str, columns: Sequence[str]) -> tuple[int | None, int]:
    if "TimeUS" in columns:
        return columns.index("TimeUS"), 1
    if name.startswith("GPS") and "TimeMS" in columns:
        # legacy GPS: TimeMS is GPS milliseconds of week; T is boot milliseconds
        return (columns.index("T"), 1000) if "T" in columns else (None, 1)
    if "TimeMS" in columns:
        return columns.index("TimeMS"), 1000
    return None, 1


def _text(value: Any) -> str:
    if isinstance(value, bytes):
        value = value.split(b"\0", 1)[0].decode("utf-8", errors="replace")
    return str(value).split("\0", 1)[0].strip()


class DataFlashReader:
    """ArduPilot DataFlash (``.bin``) logs, read with pymavlink's DFReader."""

    name: ClassVar[str] = "dataflash"
    suffixes: ClassVar[tuple[str, ...]] = (".bin",)
    description: ClassVar[str] = "ArduPilot DataFlash log"

    def __init__(self, *, engine: str | None = None) -> None:
        self.engine = resolve_engine(engine)

    def sniff(self, path: Path, head: bytes) -> bool:
        """True when the file starts with a DataFlash FMT record (``A3 95 80``)."""
        return head.startswith(MAGIC)

    def read(
        self,
        path: Path,
        *,
        streams: Collection[str] | None = None,
        vehicle: str | None = None,
    ) -> FlightLog:
        """Read a DataFlash log into canonical streams (see :class:`~rotequil_logs.ingest.base.Reader`).

        ``vehicle`` is ignored: a DataFlash log is one vehicle's onboard log.

        Raises
        ------
        CorruptLogError
            The file is not a DataFlash log, or holds no records pymavlink can parse.
        """
        from pymavlink import DFReader

        size = path.stat().st_size
        with path.open("rb") as fh:
            head = fh.read(len(MAGIC))
        if head != MAGIC:
            raise CorruptLogError(
                f"{path}: not an ArduPilot DataFlash log (it starts with {head.hex(' ')}, a DataFlash .bin "
                f"starts with an FMT record, a3 95 80); check that this is the .bin from the flight "
                "controller's SD card (a .tlog is a telemetry log, a .log a text log)."
            )

        warnings: list[str] = []
        data = path.read_bytes()
        scan = fast_candidates(data) if self.engine == "fast" else None
        fmt_at = None if scan is None else scan[0][scan[1] == _FMT_TYPE].tolist()
        repaired, notes = _repair_formats(data, fmt_at=fmt_at)
        warnings.extend(f"{path.name}: {n}" for n in notes)
        captured = io.StringIO()
        fast = read_fast(data, scan=scan) if scan is not None and repaired is None else None
        if fast is not None:
            types, consumed, skipped, n_records, n_absurd = (
                fast.types,
                fast.consumed,
                fast.skipped,
                fast.n_records,
                fast.n_absurd,
            )
        else:
            with contextlib.ExitStack() as stack:
                source = str(path)
                if repaired is not None:
                    tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="rotequil-")))
                    (tmp / "repaired.bin").write_bytes(repaired)
                    source = str(tmp / "repaired.bin")
                stack.enter_context(contextlib.redirect_stdout(captured))
                stack.enter_context(contextlib.redirect_stderr(captured))
                try:
                    reader = DFReader.DFReader_binary(source, zero_time_base=True)
                except Exception as err:  # pymavlink raises bare Exception for bad FMT records
                    raise CorruptLogError(
                        f"{path}: pymavlink cannot parse this DataFlash log ({describe_error(err)}); "
                        "the file is damaged in its format (FMT) records."
                    ) from err
                try:
                    types, consumed, skipped, n_records, n_absurd = _read_all(path, reader)
                finally:
                    reader.close()
        sha = hashlib.sha256(data).hexdigest()  # the bytes read above: file_sha256 of the file
        columnar = fast is not None
        del data, scan, repaired, fast  # the file's bytes and candidates: not needed any more
        if n_records == 0 or not any(t.name != "FMT" for t in types.values()):
            raise CorruptLogError(
                f"{path}: the DataFlash log holds no data records ({n_records} FMT records only); "
                "the logger stopped before it wrote anything, or the file is cut in its header."
            )

        lost = size - consumed
        if n_absurd:
            warnings.append(
                f"{path.name}: {n_absurd:,} records carry an impossible boot time (not finite or beyond 100 "
                "years: damaged records); they were kept without a time of their own."
            )
        if lost > 0:
            warnings.append(
                f"{path.name}: the log ends inside a record: the last {lost:,} bytes (after byte "
                f"{consumed:,} of {size:,}) could not be read; the file was cut while being written or "
                "copied, and everything before the cut is used."
            )
        if skipped > 0:
            warnings.append(
                f"{path.name}: {skipped:,} bytes between records were not valid DataFlash records "
                "and were skipped (corruption inside the file)."
            )
        noted = sorted({ln.strip() for ln in captured.getvalue().splitlines() if _PYMAVLINK_ERROR.search(ln)})
        warnings.extend(f"{path.name}: pymavlink: {one_line(ln)}" for ln in noted[:5])
        if len(noted) > 5:
            warnings.append(
                f"{path.name}: pymavlink reported {len(noted) - 5} more parse problems like these."
            )

        mapping = load_mapping(self.name)
        cfg: Mapping[str, Any] = mapping.get("dataflash", {})
        own = [_own_times(t) for t in types.values()]
        # duration over the times that keep each type in order (a lone damaged TimeUS is not the end)
        timed = [_in_order(a) for a in own if a.size]
        if not timed:
            raise CorruptLogError(
                f"{path}: no DataFlash record carries a boot time (TimeUS or TimeMS); "
                "this log cannot be put on a timeline."
            )
        t0_us = min(float(a.min()) for a in timed)
        t1_us = max(float(a.max()) for a in timed)

        topics: list[TopicInfo] = []
        for td, ts in zip(types.values(), own, strict=True):
            span = (float(ts.max()) - float(ts.min())) / 1e6 if ts.size > 1 else 0.0
            rate = (ts.size - 1) / span if span > 0 else 0.0
            topics.append(TopicInfo(name=td.name, count=len(td.rows), rate_hz=rate, type=td.name))
        topics.sort(key=lambda t: t.name)

        if not columnar:
            tables, scaled, backwards = _tables(types.values(), t0_us, cfg)
        else:  # only the columns something reads: float64 copies of the rest would be dropped unread
            tables, scaled, backwards = fast_tables(types.values(), t0_us, cfg, used=used_fields(mapping))
            release_blocks(types.values())  # the tables hold what the mapping reads
        if backwards:
            listed = ", ".join(f"{n} {one_line(k, limit=8)}" for k, n in sorted(backwards.items())[:6])
            warnings.append(
                f"{path.name}: {sum(backwards.values()):,} records have a boot time earlier than the record "
                f"before them ({listed}): damaged records, left out."
            )
        tables = derive_tables(tables, mapping.get("derive", []))
        canon = apply_mapping(
            mapping, tables, source=str(path), sha256=sha, kinds=None if streams is None else set(streams)
        )
        canon = _annotate_scaling(canon, scaled)

        texts = _messages(types, t0_us)
        vehicle_type, mav_type = _vehicle_type([m.text for m in texts])
        if "flight_mode" in canon:
            canon["flight_mode"] = dataclasses.replace(
                canon["flight_mode"], labels={"mode_id": _mode_names(mav_type)}
            )
        warnings.extend(empty_battery_warnings(path, canon))

        params, changes, n_bad_params = _parameters(types, t0_us)
        if n_bad_params:
            warnings.append(
                f"{path.name}: {n_bad_params:,} PARM records have a value that is not a number "
                "(a damaged FMT for PARM); those parameters were left out."
            )
        metadata: dict[str, str] = {"autopilot": "ArduPilot", "vehicle_type": vehicle_type}
        firmware = next((m.text for m in texts if _FIRMWARE_RE.match(m.text)), None)
        if firmware:
            metadata["software"] = firmware
        metadata["time_base"] = (
            "TimeUS (microseconds since boot)"
            if any(td.fmt.columns and "TimeUS" in td.fmt.columns for td in types.values())
            else "TimeMS (legacy, milliseconds since boot)"
        )
        if scaled:
            metadata["battery_scaling"] = "; ".join(
                f"{k}: raw integer x {v:g} (legacy centi-units)" for k, v in sorted(scaled.items())
            )

        return FlightLog(
            source=path,
            format=self.name,
            sha256=sha,
            duration_s=(t1_us - t0_us) / 1e6,
            start_utc=_start_utc(tables),
            topics=tuple(topics),
            streams=canon,
            parameters=params,
            parameter_changes=changes,
            messages=tuple(texts),
            warnings=tuple(warnings),
            metadata=metadata,
        )


def read_fast(data: bytes, *, scan: tuple[np.ndarray, np.ndarray] | None = None) -> Any:
    """The records decoded by the numpy fast path (:mod:`.fast.dataflash`), or None to use pymavlink."""
    from .fast.dataflash import read_fast as fast_read

    return fast_read(data, scan=scan)


def fast_candidates(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Offsets and types of every ``A3 95 <type>`` in ``data`` (:func:`.fast.dataflash.candidates`)."""
    from .fast.dataflash import candidates

    return candidates(data)


def fast_tables(
    types: Iterable[Any], t0_us: float, cfg: Mapping[str, Any], *, used: Collection[str] | None = None
) -> Any:
    """:func:`_tables` of the fast path's columnar types (``used``: the columns to keep, None for all)."""
    from .fast.dataflash import tables

    return tables(types, t0_us, cfg, used=used)


def release_blocks(types: Iterable[Any]) -> None:
    """Free the fast path's decoded records once :func:`fast_tables` has made the tables from them."""
    from .fast.dataflash import ColumnarType

    for td in types:
        if isinstance(td, ColumnarType):
            td.release()


#: Columns the adapter itself reads from the tables besides the mapping's (:func:`_start_utc`).
_ADAPTER_FIELDS = frozenset({"GWk", "GMS", "Week", "TimeMS", "Status"})


def used_fields(mapping: Mapping[str, Any]) -> frozenset[str] | None:
    """Every column name that the mapping's rules and ``[[derive]]`` entries, or the adapter, can read
    from a table; None when some rule reads columns by a pattern (``each_index``, ``sum_valid``).

    Tables are consumed only by :func:`derive_tables`, :func:`~.mapping.apply_mapping` and the start
    time search, so leaving the other columns out changes no stream.

    Parameters
    ----------
    mapping : Mapping
        A loaded mapping (:func:`~.mapping.load_mapping`).
    """
    doc = validate_mapping(mapping, source="mapping")
    names = set(_ADAPTER_FIELDS)
    for rule in doc.stream:
        if rule.each_index is not None:
            return None
        # a leading '-' negates: the name with and without it (the engine strips one or all)
        wanted = [spec.field for spec in rule.columns.values()]
        for group in (rule.quaternion, rule.euler):
            wanted.extend(() if group is None else group.fields)
        for f in wanted:
            names.update((f, f[1:], f.lstrip("-")) if f.startswith("-") else (f,))
    for d in doc.derive:
        if d.op == "sum_valid":
            return None
        names.update(d.fields or ())
        if d.field is not None:
            names.add(d.field)
    return frozenset(names)


def _read_all(path: Path, reader: Any) -> tuple[dict[str, _TypeData], int, int, int, int]:
    """Every record of the file, in file order, grouped by message type.

    Returns
    -------
    (types, consumed, skipped, n_records, n_absurd)
        Per-type raw rows; the offset just after the last complete record;
        bytes skipped between records; number of records; records whose boot
        time is impossible (they inherit the time before them).
    """
    types: dict[str, _TypeData] = {}
    by_fmt: dict[int, _TypeData] = {}
    last_t = math.nan
    consumed = 0
    skipped = 0
    n = 0
    n_absurd = 0
    recv = reader.recv_msg
    while True:
        try:
            m = recv()
        except Exception as err:  # pymavlink raises bare Exception on damaged records
            raise CorruptLogError(
                f"{path}: pymavlink cannot read this DataFlash log after byte {consumed:,} "
                f"({describe_error(err)}); the file is damaged there."
            ) from err
        if m is None:
            break
        fmt = m.fmt
        end = int(reader.offset)
        start = end - int(fmt.len)
        if start > consumed:
            skipped += start - consumed
        consumed = end
        n += 1
        td = by_fmt.get(id(fmt))
        if td is None:
            td = types.get(fmt.name)
            if td is None:
                col, scale = _time_rule(fmt.name, list(fmt.columns))
                td = _TypeData(name=fmt.name, fmt=fmt, time_col=col, time_scale=scale)
                types[fmt.name] = td
            by_fmt[id(fmt)] = td
        elements = m._elements
        own = False
        if td.time_col is not None and len(elements) == len(td.fmt.columns):
            t = _as_float(elements[td.time_col]) * td.time_scale
            if 0.0 <= t <= _MAX_BOOT_US:
                last_t = t
                own = True
            else:
                n_absurd += 1
        td.own_time.append(own)
        td.rows.append(elements)
        td.t_us.append(last_t)
    return types, consumed, skipped, n, n_absurd


def _own_times(td: _TypeData) -> FloatArray:
    """The boot times (us) of a type's records that carry one of their own."""
    t_us = np.asarray(td.t_us, dtype=np.float64)
    own = np.asarray(td.own_time, dtype=bool)
    return t_us if own.all() else t_us[own]


def _as_float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return math.nan


def _find_all(data: bytes, needle: bytes) -> Iterator[int]:
    """Every offset of ``needle`` in ``data``, ascending (overlapping ones too)."""
    pos = data.find(needle)
    while pos >= 0:
        yield pos
        pos = data.find(needle, pos + 1)


def _repair_formats(data: bytes, *, fmt_at: Iterable[int] | None = None) -> tuple[bytes | None, list[str]]:
    """Fix FMT records whose Length cannot be a record's (below 3 bytes), in a copy of ``data``.

    pymavlink steps from record to record by the Length of each type's FMT; a
    Length of 0 makes its indexer loop forever on the same offset. Where the
    format string is known the Length is recomputed from it; otherwise the
    record's type is marked unknown so pymavlink skips its records.

    Parameters
    ----------
    data : bytes
        The whole file.
    fmt_at : iterable of int, optional
        Every offset of ``A3 95 80`` in ``data``, ascending, when already found
        (else they are searched for here).

    Returns
    -------
    (repaired, notes)
        The repaired bytes (None when nothing needed repair) and one note per repair.
    """
    from pymavlink.DFReader import FORMAT_TO_STRUCT

    buf: bytearray | None = None
    notes: list[str] = []
    for pos in _find_all(data, _FMT_HEADER) if fmt_at is None else fmt_at:
        if pos + _FMT_LEN > len(data):
            break
        length = data[pos + 4]
        if length < 3:
            fmt = data[pos + 9 : pos + 25].split(b"\0", 1)[0].decode("ascii", errors="replace")
            name = one_line(data[pos + 5 : pos + 9].split(b"\0", 1)[0].decode("ascii", errors="replace"))
            try:
                want = 3 + struct.calcsize("<" + "".join(FORMAT_TO_STRUCT[c][0] for c in fmt))
            except (KeyError, struct.error):
                want = 0
            if buf is None:
                buf = bytearray(data)
            if 3 <= want <= 255:
                buf[pos + 4] = want
                notes.append(
                    f"the FMT record at byte {pos:,} gives type {data[pos + 3]} ({name!r}) a Length of {length} "
                    f"bytes; its format string needs {want}, which was used."
                )
            else:
                buf[pos + 4] = _FMT_LEN
                notes.append(
                    f"the FMT record at byte {pos:,} gives type {data[pos + 3]} ({name!r}) a Length of {length} "
                    "bytes and an unreadable format; its records cannot be read."
                )
    return (None if buf is None else bytes(buf)), notes[:5] + (
        [f"{len(notes) - 5} more FMT records were repaired the same way."] if len(notes) > 5 else []
    )


def instance_column(td: _TypeData, cfg: Mapping[str, Any]) -> int | None:
    """Index of a type's instance column: its FMTU instance field, else the first of the mapping's
    ``instance_fields`` for the type that it has; None when it has neither."""
    cols = list(td.fmt.columns)
    if td.fmt.instance_field is not None and td.fmt.instance_field in cols:
        return cols.index(td.fmt.instance_field)
    for c in cfg.get("instance_fields", {}).get(td.name, ()):
        if c in cols:
            return cols.index(c)
    return None


def kept_records(name: str, t_us: np.ndarray, backwards: dict[str, int]) -> npt.NDArray[np.bool_]:
    """Mask of a type's records with a finite boot time that does not go backwards; the
    backwards ones (damaged records) are counted in ``backwards[name]``."""
    keep: npt.NDArray[np.bool_] = np.isfinite(t_us)
    timed = t_us if keep.all() else t_us[keep]
    if not non_decreasing(timed):
        ordered = ordered_mask(timed)
        backwards[name] = int((~ordered).sum())
        keep[np.flatnonzero(keep)[~ordered]] = False
    return keep


def _in_order(a: np.ndarray) -> np.ndarray:
    """``a[ordered_mask(a)]`` for times without NaN; ``a`` itself when it never decreases."""
    return a if non_decreasing(a) else a[ordered_mask(a)]


def scaled_column(
    td: _TypeData, i: int, values: FloatArray, *, legacy: Mapping[str, float], scaled: dict[str, float]
) -> FloatArray:
    """Column ``i`` of a type in SI-ish units: its FMTU multiplier, then a legacy integer scaling
    (``legacy_integer_scale``, recorded in ``scaled``).

    ``values`` (float64) is the caller's own array: it is scaled in place and returned.
    """
    col, ch = td.fmt.columns[i], td.fmt.format[i]
    mult = td.fmt.msg_mults[i]
    if mult is not None:
        # as pymavlink does: divide by 1/mult for accuracy (0.01 -> / 100)
        if 0.0 < mult < 1.0:
            np.divide(values, 1.0 / mult, out=values)
        else:
            np.multiply(values, mult, out=values)
    key = f"{td.name}.{col}"
    if key in legacy and ch in _INTEGER_CHARS:
        np.multiply(values, float(legacy[key]), out=values)
        scaled[key] = float(legacy[key])
    return values


def type_tables(
    td: _TypeData,
    t_s: FloatArray,
    fields: Mapping[str, np.ndarray],
    cfg: Mapping[str, Any],
    numbered: Sequence[str],
) -> list[TopicTable]:
    """The tables of one message type: one per value of its instance column, else one whose
    instance comes from a legacy numbered name (``BAT2`` is instance 1 of ``BAT`` when ``BAT`` is
    in ``numbered``), else instance 0."""
    inst_col = instance_column(td, cfg)
    if inst_col is not None:
        inst = fields[td.fmt.columns[inst_col]]
        if inst.size and np.isfinite(inst[0]) and bool((inst == inst[0]).all()):
            # one instance: what split_instances gives, without copying every column
            return [TopicTable(name=td.name, instance=int(inst[0]), t_s=t_s, fields=fields, type=td.name)]
        return split_instances(td.name, t_s, fields, inst, type=td.name)
    instance = 0
    m = re.fullmatch(r"([A-Z]+)(\d)", td.name)
    if m and m.group(1) in numbered:
        instance = int(m.group(2)) - 1
    return [TopicTable(name=td.name, instance=instance, t_s=t_s, fields=fields, type=td.name)]


def _tables(
    types: Iterable[_TypeData], t0_us: float, cfg: Mapping[str, Any]
) -> tuple[list[TopicTable], dict[str, float], dict[str, int]]:
    """Numeric columns of every type, one table per instance; the legacy scalings applied; and
    per type, how many records were left out because their boot time goes backwards."""
    legacy: Mapping[str, float] = cfg.get("legacy_integer_scale", {})
    numbered = tuple(cfg.get("numbered_instances", ()))
    scaled: dict[str, float] = {}
    tables: list[TopicTable] = []
    backwards: dict[str, int] = {}
    for td in types:
        ncols = len(td.fmt.columns)
        rows = [r for r in td.rows if len(r) == ncols]
        if not rows or td.name == "FMT":
            continue
        t_us = np.asarray([t for r, t in zip(td.rows, td.t_us, strict=True) if len(r) == ncols])
        keep = kept_records(td.name, t_us, backwards)
        fields: dict[str, np.ndarray] = {}
        columns = list(zip(*rows, strict=True))
        for i, (col, ch) in enumerate(zip(td.fmt.columns, td.fmt.format, strict=False)):
            if ch in _STRING_CHARS or ch == "a":
                continue
            values = scaled_column(
                td, i, np.asarray(columns[i], dtype=np.float64), legacy=legacy, scaled=scaled
            )
            fields[col] = values[keep]
        t_s = (t_us[keep] - t0_us) / 1e6
        tables.extend(type_tables(td, t_s, fields, cfg, numbered))
    return tables, scaled, backwards


#: Rows per chunk of :func:`quat_columns_from_euler` (its scratch buffers stay in cache).
_EULER_CHUNK = 1 << 14


def quat_columns_from_euler(
    roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray, *, scale: float = 1.0
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`~rotequil_logs.frames.euler_zyx_to_quat` of ``angle * scale`` as four contiguous columns,
    bit for bit, computed in chunks.

    The same operations in the same order as ``euler_zyx_to_quat(roll * scale, ...)``
    followed by a contiguous copy of each component, without the full-length
    half angles, sines, cosines and products, and the (N, 4) stack.

    Parameters
    ----------
    roll, pitch, yaw : numpy.ndarray
        Angles, 1-D of one length, in units that ``scale`` turns into radians.
    scale : float
        Radians per unit of the angles (``pi / 180`` for degrees).

    Returns
    -------
    (w, x, y, z) : tuple of numpy.ndarray
        Scalar-first quaternion components (FRD body -> NED world for ATT angles).
    """
    n = len(roll)
    w, x, y, z = (np.empty(n) for _ in range(4))
    size = max(1, min(n, _EULER_CHUNK))
    scratch = [np.empty(size) for _ in range(EULER_SCRATCH_BUFFERS)]
    rows = np.empty((size, 4))
    for lo in range(0, n, size):
        hi = min(lo + size, n)
        m = hi - lo
        r, p, yw = (buf[:m] for buf in scratch[:3])
        for angle, buf in zip((roll, pitch, yaw), (r, p, yw), strict=True):
            np.multiply(angle[lo:hi], scale, out=buf, dtype=np.float64)
        euler_zyx_rows(r, p, yw, rows[:m], scratch)
        for i, dest in enumerate((w, x, y, z)):
            dest[lo:hi] = rows[:m, i]
    return w, x, y, z


def derive_tables(tables: Sequence[TopicTable], specs: Sequence[Mapping[str, Any]]) -> list[TopicTable]:
    """Apply a mapping file's ``[[derive]]`` entries: computed fields and row selections.

    Operations (``op``):

    ``quaternion_from_euler``
        ``fields = [roll, pitch, yaw]`` (``unit`` ``deg`` or ``rad``) ->
        ``into[0..3]``, the FRD->NED quaternion (:func:`~rotequil_logs.frames.euler_zyx_to_quat`).
    ``select_rows``
        A new table ``into`` with the rows whose ``field`` is in ``in``.
    ``bitmask``
        ``into`` = 1 where ``int(field) & mask`` is non-zero, else 0.
    ``sum_valid``
        ``into`` = sum over ``terms`` (each ``{pattern, invalid}``: the fields
        whose names match ``pattern``, skipping the ``invalid`` values); NaN
        where no term is valid.
    ``local_from_geodetic``
        ``fields = [lat, lon]`` in degrees -> ``into = [east, north]`` in
        metres from the first finite sample (equirectangular, WGS-84 radius).

    Parameters
    ----------
    tables : sequence of TopicTable
        The log's tables.
    specs : sequence of Mapping
        The ``derive`` array of a loaded mapping.

    Returns
    -------
    list of TopicTable
        The tables with derived fields added, plus any selected-row tables.

    Raises
    ------
    ConfigError
        An entry names an unknown ``op``.
    """
    out = list(tables)
    for spec in specs:
        op = spec.get("op")
        topic = spec.get("topic")
        for idx, tb in enumerate(list(out)):
            if tb.name != topic:
                continue
            f = dict(tb.fields)
            if op == "quaternion_from_euler":
                names = list(spec["fields"])
                if not all(n in f for n in names):
                    continue
                k = math.pi / 180.0 if spec.get("unit", "rad") == "deg" else 1.0
                q = quat_columns_from_euler(*(f[n] for n in names), scale=k)
                for i in range(4):
                    f[f"{spec['into']}[{i}]"] = q[i]
            elif op == "bitmask":
                if spec["field"] not in f:
                    continue
                v = np.asarray(f[spec["field"]], dtype=np.float64)
                bits = np.where(np.isfinite(v), v, 0).astype(np.int64)
                res = ((bits & int(spec["mask"])) != 0).astype(np.float64)
                res[~np.isfinite(v)] = np.nan
                f[str(spec["into"])] = res
            elif op == "sum_valid":
                total = np.zeros(len(tb.t_s))
                any_valid = np.zeros(len(tb.t_s), dtype=bool)
                for term in spec["terms"]:
                    pat = re.compile(term["pattern"])
                    invalid = np.asarray(term.get("invalid", []), dtype=np.float64)
                    for name, v in tb.fields.items():
                        if not pat.fullmatch(name):
                            continue
                        vals = np.asarray(v, dtype=np.float64)
                        ok = np.isfinite(vals) & ~np.isin(vals, invalid)
                        total += np.where(ok, vals, 0.0)
                        any_valid |= ok
                f[str(spec["into"])] = np.where(any_valid, total, np.nan)
            elif op == "local_from_geodetic":
                lat_n, lon_n = spec["fields"]
                if lat_n not in f or lon_n not in f:
                    continue
                lat = np.asarray(f[lat_n], dtype=np.float64)
                lon = np.asarray(f[lon_n], dtype=np.float64)
                ok = np.isfinite(lat) & np.isfinite(lon) & ((lat != 0) | (lon != 0))
                east = np.full(lat.shape, np.nan)
                north = np.full(lat.shape, np.nan)
                if ok.any():
                    i0 = int(np.argmax(ok))
                    r_earth = 6_378_137.0
                    north[ok] = np.radians(lat[ok] - lat[i0]) * r_earth
                    east[ok] = np.radians(lon[ok] - lon[i0]) * r_earth * math.cos(math.radians(lat[i0]))
                e_name, n_name = spec["into"]
                f[e_name] = east
                f[n_name] = north
            elif op == "select_rows":
                if spec["field"] not in f:
                    continue
                sel = np.isin(
                    np.asarray(f[spec["field"]], dtype=np.float64), np.asarray(spec["in"], dtype=float)
                )
                if sel.any():
                    out.append(
                        TopicTable(
                            name=str(spec["into"]),
                            instance=tb.instance,
                            t_s=tb.t_s[sel],
                            fields={k: np.asarray(v)[sel] for k, v in tb.fields.items()},
                            type=tb.type,
                        )
                    )
                continue
            else:
                raise ConfigError(
                    f"mapping [[derive]] op {op!r} is unknown; use one of quaternion_from_euler, "
                    "select_rows, bitmask, sum_valid, local_from_geodetic."
                )
            out[idx] = dataclasses.replace(tb, fields=f)
    return out


def _source_field(expr: str) -> str:
    """The source field an engine expression starts with (``-PD`` -> ``PD``, ``Volt * 0.01`` -> ``Volt``)."""
    return re.split(r"[ *+=&]", expr.lstrip("-"), maxsplit=1)[0]


def _annotate_scaling(canon: dict[str, Stream], scaled: Mapping[str, float]) -> dict[str, Stream]:
    """Say in the provenance of streams built from legacy-scaled fields which scaling was used."""
    if not scaled:
        return canon
    out = dict(canon)
    for name, s in canon.items():
        topic = s.provenance.topic.split("[", 1)[0]
        fields = dict(s.provenance.fields)
        changed = False
        for col, expr in fields.items():
            factor = scaled.get(f"{topic}.{_source_field(expr)}")
            if factor is not None:
                fields[col] = f"{expr} (raw integer x {factor:g}: legacy centi-units, no FMTU in the log)"
                changed = True
        if changed:
            out[name] = dataclasses.replace(s, provenance=dataclasses.replace(s.provenance, fields=fields))
    return out


def _messages(types: Mapping[str, _TypeData], t0_us: float) -> list[LogMessage]:
    td = types.get("MSG")
    if td is None or "Message" not in td.fmt.columns:
        return []
    i = list(td.fmt.columns).index("Message")
    out = []
    seen: dict[bytes | str, str] = {}
    for row, t in zip(td.rows, td.t_us, strict=True):
        if len(row) > i:
            t_s = (t - t0_us) / 1e6 if math.isfinite(t) else 0.0
            out.append(LogMessage(t_s=max(t_s, 0.0), level="info", text=_clean_text(row[i], 500, seen)))
    return out


def _clean_text(raw: Any, limit: int, seen: dict[bytes | str, str]) -> str:
    """``one_line(_text(raw), limit=limit)``, remembered in ``seen`` for text fields (logs repeat
    their texts; a damaged FMT's number or array is not remembered)."""
    if not isinstance(raw, bytes | str):
        return one_line(_text(raw), limit=limit)
    text = seen.get(raw)
    if text is None:
        text = seen[raw] = one_line(_text(raw), limit=limit)
    return text


def _parameters(
    types: Mapping[str, _TypeData], t0_us: float
) -> tuple[dict[str, float | int | str], tuple[tuple[float, str, float | int | str], ...], int]:
    td = types.get("PARM")
    params: dict[str, float | int | str] = {}
    current: dict[str, float] = {}
    changes: list[tuple[float, str, float | int | str]] = []
    n_bad = 0
    if td is None or "Name" not in td.fmt.columns or "Value" not in td.fmt.columns:
        return params, (), 0
    i_name = list(td.fmt.columns).index("Name")
    i_value = list(td.fmt.columns).index("Value")
    seen: dict[bytes | str, str] = {}
    for row, t in zip(td.rows, td.t_us, strict=True):
        if len(row) <= max(i_name, i_value):
            continue
        name = _clean_text(row[i_name], 64, seen)
        value = _as_float(row[i_value]) if not isinstance(row[i_value], str | bytes) else math.nan
        if not math.isfinite(value) and not isinstance(row[i_value], float):
            n_bad += 1
            continue
        if name not in params:
            params[name] = value
        elif current[name] != value:
            t_s = (t - t0_us) / 1e6 if math.isfinite(t) else 0.0
            changes.append((max(t_s, 0.0), name, value))
        current[name] = value
    return params, tuple(changes), n_bad


def _vehicle_type(texts: Sequence[str]) -> tuple[str, int]:
    for text in texts:
        for label, keys, mav_type in _VEHICLE_TYPES:
            if any(text.startswith(k) or f" {k} " in f" {text} " for k in keys) and _FIRMWARE_RE.match(text):
                return label, mav_type
    return "unknown (ArduCopter mode names assumed)", 2


def _mode_names(mav_type: int) -> dict[int, str]:
    from pymavlink import mavutil

    table = mavutil.mode_mapping_bynumber(mav_type) or {}
    return {int(k): str(v) for k, v in table.items()}


def empty_battery_warnings(path: Path, canon: Mapping[str, Stream]) -> list[str]:
    """One warning per battery stream whose voltage and current are all 'unavailable' markers."""
    out = []
    for s in canon.values():
        if s.kind != "battery" or not len(s):
            continue
        cols = [c for c in ("voltage_v", "current_a") if c in s.columns]
        if cols and not any(np.isfinite(s.columns[c]).any() for c in cols):
            fields = [_source_field(s.provenance.fields.get(c, c)) for c in cols]
            out.append(
                f"{path.name}: {s.name} ({s.provenance.topic}) has {len(s)} samples but every "
                f"{' and '.join(fields)} value is an 'unavailable' marker (not measured): "
                "the log holds no battery measurements."
            )
    return out


def _start_utc(tables: Sequence[TopicTable]) -> datetime | None:
    """Absolute time of t_s = 0 from the first GPS record with a 3D fix and a week number."""
    for tb in sorted((t for t in tables if t.name == "GPS"), key=lambda t: t.instance):
        f = tb.fields
        week, ms = ("GWk", "GMS") if "GWk" in f else ("Week", "TimeMS")
        if week not in f or ms not in f or not len(tb.t_s):
            continue
        status = np.asarray(f.get("Status", np.full(len(tb.t_s), 3.0)), dtype=np.float64)
        wk = np.asarray(f[week], dtype=np.float64)
        gms = np.asarray(f[ms], dtype=np.float64)
        ok = (
            (wk > 0) & (wk <= _MAX_GPS_WEEK) & (gms >= 0) & (gms <= 2 * _MS_PER_WEEK) & (status >= 3)
            & np.isfinite(tb.t_s)
        )  # fmt: skip
        if ok.any():
            i = int(np.argmax(ok))
            utc = gps_to_utc(float(wk[i]), float(gms[i]))
            return utc - timedelta(seconds=float(tb.t_s[i]))
    return None
