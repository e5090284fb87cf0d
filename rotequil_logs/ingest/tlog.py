"""MAVLink telemetry log (``.tlog``) adapter (reference reader: pymavlink ``mavutil``).

A tlog is what a ground station records off the radio link: every MAVLink
packet, each preceded by its arrival time (8-byte big-endian microseconds
since the Unix epoch). pymavlink decodes the packets (MAVLink 1 and 2,
``ardupilotmega`` dialect); this module groups them by sending system, turns
one system's messages into :class:`~rotequil_logs.ingest.mapping.TopicTable`
objects and lets ``mappings/tlog.toml`` say which become canonical streams.

What the adapter decides, and where it says so:

* **Time** is the arrival stamp: ``t_s`` counts from the earliest stamp of
  the file, ``start_utc`` is that stamp, ``duration_s`` is latest − earliest
  (undecodable ``BAD_DATA`` records excluded).
* **Vehicles**: every system id that sends an autopilot ``HEARTBEAT`` is a
  vehicle (ground stations, gimbals, ADS-B receivers and companion computers
  are not). ``read(vehicle=...)`` picks one by system id (``"2"``,
  ``"sysid2"``, ``"sys2"``); any other name is accepted as a label when the
  log holds a single vehicle. Without ``vehicle`` the vehicle that sent the
  most messages is used, and a warning names the others. ``HEARTBEAT`` is
  taken from the vehicle's autopilot component only; a message type sent by
  several components of the vehicle is taken from the autopilot (else from
  the component that sent most of it).
* **Topics** are listed per system as ``sysid<N>/<MESSAGE>`` with ``type``
  the message name, so ``info`` shows each system's message counts;
  undecodable records are one ``BAD_DATA`` entry.
* **Damage**: a record cut by the end of the file and undecodable records are
  measured (bytes consumed vs. file size) and reported as warnings.
* pymavlink selects its MAVLink 2 parser through the ``MAVLINK20``
  environment variable and a module-level dialect; the adapter sets both while
  it reads (the MAVLink 2 parser also reads MAVLink 1 packets) and restores
  them afterwards. pymavlink output on stdout/stderr is captured.
* **Engine**: with ``engine="fast"`` (the default, see :mod:`.engine`) the
  numpy fast path (:mod:`.fast.tlog`) reads clean files and gives the same
  log; a damaged file (cut, bad CRC, unknown message id, a stamp after 2100)
  is read by pymavlink whole, so its warnings are the reference reader's.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import re
import struct
from collections import Counter, defaultdict
from collections.abc import Collection, Iterator, Mapping, Sequence, Sized
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..errors import CorruptLogError, MissingSignalError
from ..streams import FlightLog, LogMessage, Stream, TopicInfo
from .base import describe_error, file_sha256, ordered_mask
from .dataflash import derive_tables, empty_battery_warnings
from .engine import resolve_engine
from .mapping import TopicTable, apply_mapping, load_mapping, split_instances

__all__ = ["TlogReader"]

# 2000-01-01 .. 2100-01-01 in microseconds: what a tlog's first time stamp can be
_MIN_STAMP_US = 946_684_800_000_000
_MAX_STAMP_US = 4_102_444_800_000_000
_MARKERS = (0xFE, 0xFD)  # MAVLink 1, MAVLink 2
# HEARTBEATs that do not come from a vehicle's autopilot (pymavlink's probably_vehicle_heartbeat)
_MAV_TYPE_NOT_VEHICLE = frozenset({6, 18, 26, 27})  # GCS, ONBOARD_CONTROLLER, GIMBAL, ADSB
_MAV_AUTOPILOT_INVALID = 8
_MAV_COMP_ID_GIMBAL = 154
_SEVERITY = ("emergency", "alert", "critical", "error", "warning", "notice", "info", "debug")
_VEHICLE_ID = re.compile(r"^\s*(?:sysid|sys|system)?\s*[_#-]?\s*(\d+)\s*$", re.IGNORECASE)
_FIRMWARE_RE = re.compile(r"^(APM:\w+|Ardu\w+|PX4\w*)\s+v?\d", re.IGNORECASE)


@dataclasses.dataclass(frozen=True, slots=True)
class _Record:
    t_us: int
    system: int
    component: int
    type: str
    msg: Any


@contextlib.contextmanager
def _mavlink2_parser() -> Iterator[Any]:
    """pymavlink's mavutil with the MAVLink 2 ardupilotmega dialect selected, restored afterwards."""
    from pymavlink import mavutil

    prev_env = os.environ.get("MAVLINK20")
    prev_dialect = mavutil.current_dialect
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect("ardupilotmega")
    try:
        yield mavutil
    finally:
        if prev_env is None:
            os.environ.pop("MAVLINK20", None)
        else:
            os.environ["MAVLINK20"] = prev_env
        mavutil.set_dialect(prev_dialect)


class TlogReader:
    """MAVLink telemetry logs (``.tlog``), read with pymavlink."""

    name: ClassVar[str] = "tlog"
    suffixes: ClassVar[tuple[str, ...]] = (".tlog",)
    description: ClassVar[str] = "MAVLink telemetry log"

    def __init__(self, *, engine: str | None = None) -> None:
        self.engine = resolve_engine(engine)

    def sniff(self, path: Path, head: bytes) -> bool:
        """True when the file starts with a plausible tlog time stamp followed by a MAVLink packet."""
        if len(head) < 9:
            return False
        (t_us,) = struct.unpack(">Q", head[:8])
        return _MIN_STAMP_US <= t_us <= _MAX_STAMP_US and head[8] in _MARKERS

    def read(
        self,
        path: Path,
        *,
        streams: Collection[str] | None = None,
        vehicle: str | None = None,
    ) -> FlightLog:
        """Read a tlog into canonical streams (see :class:`~rotequil_logs.ingest.base.Reader`).

        Parameters
        ----------
        path : pathlib.Path
            The ``.tlog`` file.
        streams : collection of str, optional
            Canonical stream kinds to build; all when None.
        vehicle : str, optional
            System id (``"1"``, ``"sysid1"``) of the vehicle to read, for tlogs
            holding several; see the module notes.

        Raises
        ------
        CorruptLogError
            Not a tlog, or no MAVLink packet in it can be decoded.
        MissingSignalError
            ``vehicle`` names no vehicle of the log.
        """
        size = path.stat().st_size
        with path.open("rb") as fh:
            head = fh.read(9)
        if len(head) < 9 or head[8] not in _MARKERS:
            raise CorruptLogError(
                f"{path}: not a MAVLink telemetry log (a .tlog record is an 8-byte big-endian microsecond "
                f"time stamp followed by a MAVLink packet starting fe or fd; this file starts with "
                f"{head.hex(' ') or 'nothing'}); check that it is the ground station's .tlog, not a "
                "DataFlash .bin or a text export."
            )
        captured = io.StringIO()
        with (
            contextlib.redirect_stdout(captured),
            contextlib.redirect_stderr(captured),
            _mavlink2_parser() as mavutil,
        ):
            if self.engine == "fast":
                from .fast.tlog import read_fast

                fast = read_fast(self, path, streams, vehicle, mavutil)
                if fast is not None:
                    return fast
            try:
                # the sequential reader: mavmmaplog's index pass decodes ahead and fails on cut files
                conn = mavutil.mavlogfile(str(path))
            except Exception as err:  # pymavlink raises many types on damaged files
                raise CorruptLogError(
                    f"{path}: pymavlink cannot open this tlog ({describe_error(err)}); the file is damaged."
                ) from err
            try:
                records, consumed, n_bad, bad_bytes, n_absurd = _read_all(path, conn)
            finally:
                conn.close()
            return self._build(
                path, size, records, consumed, n_bad, bad_bytes, n_absurd, streams, vehicle, mavutil
            )

    def _build(
        self,
        path: Path,
        size: int,
        records: list[_Record],
        consumed: int,
        n_bad: int,
        bad_bytes: int,
        n_absurd: int,
        streams: Collection[str] | None,
        vehicle: str | None,
        mavutil: Any,
    ) -> FlightLog:
        if not records:
            raise CorruptLogError(
                f"{path}: no MAVLink packet in this file could be decoded ({n_bad:,} damaged records, "
                f"{size:,} bytes); it is not a telemetry log or is damaged throughout."
            )
        warnings: list[str] = []
        lost = size - consumed
        if lost > 0:
            warnings.append(
                f"{path.name}: the log ends inside a record: the last {lost:,} bytes (after byte "
                f"{consumed:,} of {size:,}) could not be read; the file was cut while being written or "
                "copied, and everything before the cut is used."
            )
        if n_bad:
            warnings.append(
                f"{path.name}: {n_bad:,} records ({bad_bytes:,} bytes) could not be decoded (bad CRC, "
                "unknown message id or corruption) and were skipped."
            )
        if n_absurd:
            warnings.append(
                f"{path.name}: {n_absurd:,} records carry an arrival time stamp after the year 2100 "
                "(a damaged record header) and were left out."
            )
        records, n_back = _in_order(records)
        if n_back:
            warnings.append(
                f"{path.name}: {n_back:,} messages carry an arrival stamp earlier than the message of their "
                "type before them (a clock step or damaged records) and were left out."
            )
        t_all = np.fromiter((r.t_us for r in records), dtype=np.int64, count=len(records))
        t0_us = int(t_all.min())
        t1_us = int(t_all.max())
        if t0_us < _MIN_STAMP_US:
            warnings.append(
                f"{path.name}: the arrival time stamps start at {t0_us / 1e6:,.3f} s, before the year 2000, "
                "so they are not Unix time; the log has no absolute start time (times are relative)."
            )

        by_system: dict[int, list[_Record]] = defaultdict(list)
        for r in records:
            by_system[r.system].append(r)
        topics = _topics(by_system, n_bad)
        autopilots = _autopilots(by_system)
        sysid, note = _choose_vehicle(path, vehicle, by_system, autopilots)
        if note:
            warnings.append(note)
        comp = autopilots.get(sysid)

        mapping = load_mapping(self.name)
        chosen, dropped = _vehicle_records(by_system[sysid], comp)
        for mtype, (kept_comp, others) in sorted(dropped.items()):
            warnings.append(
                f"{path.name}: sysid{sysid} {mtype} also comes from component(s) "
                f"{', '.join(f'{c} ({n} messages)' for c, n in others)}; component {kept_comp}'s is used."
            )
        tables = _tables(chosen, t0_us, mapping.get("tlog", {}))
        tables = derive_tables(tables, mapping.get("derive", []))
        sha = file_sha256(path)
        canon = apply_mapping(
            mapping, tables, source=str(path), sha256=sha, kinds=None if streams is None else set(streams)
        )
        return _flight_log(
            path,
            fmt=self.name,
            sha=sha,
            canon=canon,
            topics=topics,
            warnings=warnings,
            heartbeats=[r.msg for r in chosen.get("HEARTBEAT", [])],
            param_records=chosen.get("PARAM_VALUE", []),
            text_records=chosen.get("STATUSTEXT", []),
            span_us=(t0_us, t1_us),
            vehicle=vehicle,
            sysid=sysid,
            systems=sorted(by_system),
            autopilots=sorted(autopilots),
            comp=comp,
            mavutil=mavutil,
        )


def _flight_log(
    path: Path,
    *,
    fmt: str,
    sha: str,
    canon: dict[str, Stream],
    topics: Sequence[TopicInfo],
    warnings: list[str],
    heartbeats: Sequence[Any],
    param_records: Sequence[_Record],
    text_records: Sequence[_Record],
    span_us: tuple[int, int],
    vehicle: str | None,
    sysid: int,
    systems: Sequence[int],
    autopilots: Sequence[int],
    comp: int | None,
    mavutil: Any,
) -> FlightLog:
    """The :class:`FlightLog` of one chosen system, from its canonical streams and its heartbeat,
    parameter and text records (shared by the library and the fast path).

    Of ``heartbeats`` only the first and the first of each ``custom_mode`` are read (the fast
    path passes just those).

    Adds the flight-mode names, the empty-battery warnings, the parameters, messages and the
    metadata (vehicle, system and component ids, autopilot, vehicle type, firmware).
    """
    t0_us, t1_us = span_us
    if "flight_mode" in canon and heartbeats:
        canon["flight_mode"] = dataclasses.replace(
            canon["flight_mode"], labels={"mode_id": _mode_names(heartbeats, mavutil)}
        )
    warnings.extend(empty_battery_warnings(path, canon))
    params, changes = _parameters(param_records, t0_us)
    texts = _messages(text_records, t0_us)
    metadata = {
        "vehicle": vehicle if vehicle and not _VEHICLE_ID.match(vehicle) else f"sysid{sysid}",
        "system_id": str(sysid),
        "systems": ", ".join(f"sysid{s}" for s in systems),
        "vehicles": ", ".join(f"sysid{s}" for s in autopilots) or "none",
    }
    if comp is not None:
        metadata["component_id"] = str(comp)
    if heartbeats:
        hb = heartbeats[0]
        metadata["autopilot"] = _enum_name(mavutil, "MAV_AUTOPILOT", int(hb.autopilot))
        metadata["vehicle_type"] = _enum_name(mavutil, "MAV_TYPE", int(hb.type))
    firmware = next((m.text for m in texts if _FIRMWARE_RE.match(m.text)), None)
    if firmware:
        metadata["software"] = firmware
    return FlightLog(
        source=path,
        format=fmt,
        sha256=sha,
        duration_s=(t1_us - t0_us) / 1e6,
        start_utc=(
            datetime(1970, 1, 1, tzinfo=UTC) + timedelta(microseconds=t0_us)
            if t0_us >= _MIN_STAMP_US
            else None
        ),
        topics=tuple(topics),
        streams=canon,
        parameters=params,
        parameter_changes=changes,
        messages=tuple(texts),
        warnings=tuple(warnings),
        metadata=metadata,
    )


def _read_all(path: Path, conn: Any) -> tuple[list[_Record], int, int, int, int]:
    """Every decodable message in file order.

    Returns
    -------
    (records, consumed, n_bad, bad_bytes, n_absurd)
        The records; the offset after the last record; BAD_DATA count and
        bytes; records left out for an arrival stamp after the year 2100.
    """
    records: list[_Record] = []
    consumed = 0
    n_bad = 0
    bad_bytes = 0
    n_absurd = 0
    recv = conn.recv_msg
    fh = conn.f
    while True:
        try:
            m = recv()
        except Exception as err:  # pymavlink raises many types on damaged packets
            raise CorruptLogError(
                f"{path}: pymavlink cannot read this tlog after byte {consumed:,} ({describe_error(err)}); "
                "the file is damaged."
            ) from err
        if m is None:
            break
        consumed = fh.tell()
        mtype = m.get_type()
        if mtype == "BAD_DATA":
            n_bad += 1
            bad_bytes += len(m.get_msgbuf() or b"")
            continue
        stamp = float(getattr(m, "_timestamp", 0.0) or 0.0)
        if not 0.0 <= stamp * 1e6 < _MAX_STAMP_US:
            n_absurd += 1
            continue
        records.append(
            _Record(
                t_us=round(stamp * 1e6),
                system=int(m.get_srcSystem()),
                component=int(m.get_srcComponent()),
                type=mtype,
                msg=m,
            )
        )
    return records, consumed, n_bad, bad_bytes, n_absurd


def _in_order(records: list[_Record]) -> tuple[list[_Record], int]:
    """The records without those whose stamp breaks the time order of their (system, component, type)."""
    groups: dict[tuple[int, int, str], list[int]] = defaultdict(list)
    for k, r in enumerate(records):
        groups[(r.system, r.component, r.type)].append(k)
    drop: set[int] = set()
    for idx in groups.values():
        stamps = np.fromiter((records[k].t_us for k in idx), dtype=np.int64, count=len(idx))
        ok = ordered_mask(stamps)
        drop.update(k for k, good in zip(idx, ok, strict=True) if not good)
    if not drop:
        return records, 0
    return [r for k, r in enumerate(records) if k not in drop], len(drop)


def _topics(by_system: Mapping[int, list[_Record]], n_bad: int) -> list[TopicInfo]:
    out: list[TopicInfo] = []
    for sysid, recs in sorted(by_system.items()):
        times: dict[str, list[int]] = defaultdict(list)
        for r in recs:
            times[r.type].append(r.t_us)
        for mtype, ts in sorted(times.items()):
            span = (max(ts) - min(ts)) / 1e6
            rate = (len(ts) - 1) / span if span > 0 else 0.0
            out.append(TopicInfo(name=f"sysid{sysid}/{mtype}", count=len(ts), rate_hz=rate, type=mtype))
    if n_bad:
        out.append(TopicInfo(name="BAD_DATA", count=n_bad, rate_hz=0.0, type="BAD_DATA"))
    return out


def _is_autopilot_heartbeat(r: _Record) -> bool:
    m = r.msg
    return (
        r.component != _MAV_COMP_ID_GIMBAL
        and int(m.type) not in _MAV_TYPE_NOT_VEHICLE
        and int(m.autopilot) != _MAV_AUTOPILOT_INVALID
    )


def _autopilots(by_system: Mapping[int, list[_Record]]) -> dict[int, int]:
    """System id -> component id of its autopilot, for every system that sends autopilot heartbeats."""
    out: dict[int, int] = {}
    for sysid, recs in by_system.items():
        comps = Counter(r.component for r in recs if r.type == "HEARTBEAT" and _is_autopilot_heartbeat(r))
        if comps:
            out[sysid] = comps.most_common(1)[0][0]
    return out


def _choose_vehicle(
    path: Path, vehicle: str | None, by_system: Mapping[int, Sized], autopilots: Mapping[int, int]
) -> tuple[int, str | None]:
    """The system id to read, and a warning when the choice was not the user's."""
    candidates = sorted(autopilots) or sorted(by_system)
    counts = {s: len(by_system[s]) for s in candidates}
    listing = ", ".join(f"sysid{s} ({counts[s]:,} messages)" for s in candidates)
    if vehicle is not None:
        m = _VEHICLE_ID.match(vehicle)
        if m:
            sysid = int(m.group(1))
            if sysid in counts:
                return sysid, None
            raise MissingSignalError(
                f"{path}: no vehicle with system id {sysid} in this tlog; vehicles present: {listing}. "
                "Pass --vehicle sysidN with one of these."
            )
        if len(candidates) == 1:
            return candidates[0], None
        raise MissingSignalError(
            f"{path}: this tlog holds several vehicles ({listing}) and {vehicle!r} is not a system id; "
            "pass --vehicle sysidN to pick one."
        )
    best = max(candidates, key=lambda s: (counts[s], -s))
    if len(candidates) > 1:
        others = ", ".join(f"sysid{s} ({counts[s]:,} messages)" for s in candidates if s != best)
        return best, (
            f"{path.name}: this tlog holds {len(candidates)} vehicles; reading sysid{best} "
            f"({counts[best]:,} messages, the most); the others are {others}: pass --vehicle sysidN for one of them."
        )
    return best, None


def _vehicle_records(
    recs: Sequence[_Record], autopilot: int | None
) -> tuple[dict[str, list[_Record]], dict[str, tuple[int, list[tuple[int, int]]]]]:
    """One component's messages per type (see module notes), and what was left out."""
    by_type: dict[str, dict[int, list[_Record]]] = defaultdict(lambda: defaultdict(list))
    for r in recs:
        if r.type == "HEARTBEAT" and not _is_autopilot_heartbeat(r):
            continue
        by_type[r.type][r.component].append(r)
    chosen: dict[str, list[_Record]] = {}
    dropped: dict[str, tuple[int, list[tuple[int, int]]]] = {}
    for mtype, comps in by_type.items():
        if autopilot is not None and autopilot in comps:
            keep = autopilot
        else:
            keep = max(comps, key=lambda c: (len(comps[c]), -c))
        chosen[mtype] = comps[keep]
        others = [(c, len(v)) for c, v in sorted(comps.items()) if c != keep]
        if others and mtype not in ("HEARTBEAT", "PARAM_VALUE", "STATUSTEXT", "COMMAND_ACK", "TIMESYNC"):
            dropped[mtype] = (keep, others)
    return chosen, dropped


def _numeric_layout(msg: Any) -> list[tuple[str, int]]:
    """(field, array length or 0) for the numeric fields of a message."""
    out = []
    for f in msg.get_fieldnames():
        v = getattr(msg, f)
        if isinstance(v, str | bytes):
            continue
        if isinstance(v, list | tuple):
            if all(isinstance(x, int | float) for x in v):
                out.append((f, len(v)))
            continue
        if isinstance(v, int | float):
            out.append((f, 0))
    return out


def _tables(chosen: Mapping[str, list[_Record]], t0_us: int, cfg: Mapping[str, Any]) -> list[TopicTable]:
    tables: list[TopicTable] = []
    for mtype, recs in sorted(chosen.items()):
        msgs = [r.msg for r in recs]
        layout = _numeric_layout(msgs[0])
        fields: dict[str, np.ndarray] = {}
        for f, n in layout:
            values = [getattr(m, f) for m in msgs]
            if n == 0:
                fields[f] = np.asarray(values, dtype=np.float64)
            else:
                arr = np.asarray(values, dtype=np.float64).reshape(len(msgs), n)
                for i in range(n):
                    fields[f"{f}[{i}]"] = np.ascontiguousarray(arr[:, i])
        t_s = (np.asarray([r.t_us for r in recs], dtype=np.int64) - t0_us) / 1e6
        inst_field = getattr(type(msgs[0]), "instance_field", None)
        if isinstance(inst_field, str) and inst_field in fields:
            tables.extend(split_instances(mtype, t_s, fields, fields[inst_field], type=mtype))
        else:
            tables.append(TopicTable(name=mtype, instance=0, t_s=t_s, fields=fields, type=mtype))
    return _split_arrays(tables, cfg.get("split_arrays", []))


def _split_arrays(tables: list[TopicTable], specs: Sequence[Mapping[str, Any]]) -> list[TopicTable]:
    """One table per array element (per ESC) for the message types ``[[tlog.split_arrays]]`` names."""
    out: list[TopicTable] = []
    for tb in tables:
        spec = next((s for s in specs if re.fullmatch(s["topic_pattern"], tb.name)), None)
        if spec is None:
            out.append(tb)
            continue
        m = re.fullmatch(spec["topic_pattern"], tb.name)
        groups: list[tuple[int, np.ndarray]]
        if "first_field" in spec and spec["first_field"] in tb.fields:
            first = tb.fields[spec["first_field"]]
            groups = [(int(v), first == v) for v in np.unique(first[np.isfinite(first)])]
        else:
            base = int(m.group("first")) if m and "first" in m.groupdict() else 0
            groups = [(base + int(spec.get("first_offset", 0)), np.ones(len(tb.t_s), dtype=bool))]
        for first_index, sel in groups:
            j = 0
            while all(f"{f}[{j}]" in tb.fields for f in spec["fields"]):
                cols = {f: np.asarray(tb.fields[f"{f}[{j}]"])[sel] for f in spec["fields"]}
                if any(np.nan_to_num(v).any() for v in cols.values()):  # all zero: no ESC there
                    out.append(
                        TopicTable(
                            name=tb.name, instance=first_index + j, t_s=tb.t_s[sel], fields=cols, type=tb.type
                        )
                    )
                j += 1
    return out


def _mode_names(heartbeats: Sequence[Any], mavutil: Any) -> dict[int, str]:
    hb = heartbeats[0]
    names: dict[int, str] = {}
    if int(hb.autopilot) == 3:  # MAV_AUTOPILOT_ARDUPILOTMEGA: pymavlink's table for the vehicle type
        names.update({int(k): str(v) for k, v in (mavutil.mode_mapping_bynumber(int(hb.type)) or {}).items()})
    for m in heartbeats:
        cm = int(m.custom_mode)
        if cm not in names:
            names[cm] = str(mavutil.mode_string_v10(m))
    return names


def _enum_name(mavutil: Any, enum: str, value: int) -> str:
    entry = mavutil.mavlink.enums.get(enum, {}).get(value)
    name = str(entry.name) if entry is not None else str(value)
    return name.removeprefix(enum + "_")


def _parameters(
    recs: Sequence[_Record], t0_us: int
) -> tuple[dict[str, float | int | str], tuple[tuple[float, str, float | int | str], ...]]:
    params: dict[str, float | int | str] = {}
    current: dict[str, float] = {}
    changes: list[tuple[float, str, float | int | str]] = []
    for r in recs:
        name = str(r.msg.param_id).split("\0", 1)[0]
        value = float(r.msg.param_value)
        if name not in params:
            params[name] = value
        elif current[name] != value:
            changes.append(((r.t_us - t0_us) / 1e6, name, value))
        current[name] = value
    return params, tuple(changes)


def _messages(recs: Sequence[_Record], t0_us: int) -> list[LogMessage]:
    out: list[LogMessage] = []
    pending: dict[int, tuple[float, str, list[str]]] = {}
    for r in recs:
        m = r.msg
        sev = int(m.severity)
        level = _SEVERITY[sev] if 0 <= sev < len(_SEVERITY) else str(sev)
        text = "".join(c if c.isprintable() else " " for c in str(m.text).split("\0", 1)[0])
        chunk_id = int(getattr(m, "id", 0) or 0)
        t_s = (r.t_us - t0_us) / 1e6
        if chunk_id:
            start, lvl, parts = pending.setdefault(chunk_id, (t_s, level, []))
            parts.append(text)
            if len(text) < 50:
                out.append(LogMessage(t_s=start, level=lvl, text="".join(parts).strip()))
                del pending[chunk_id]
            continue
        out.append(LogMessage(t_s=t_s, level=level, text=text.strip()))
    out.extend(LogMessage(t_s=s, level=lvl, text="".join(p).strip()) for s, lvl, p in pending.values())
    out.sort(key=lambda x: x.t_s)
    return out
