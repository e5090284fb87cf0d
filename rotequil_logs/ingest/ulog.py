"""PX4 ULog adapter (reference reader: pyulog).

pyulog parses the file; this module turns its per-topic numpy arrays into
:class:`TopicTable` objects and lets ``mappings/ulog.toml`` say which become
canonical streams. pyulog prints its warnings to stdout: they are captured
here (stdout stays clean for ``--json``) and turned into warnings on the
:class:`FlightLog`, together with what a framing walk finds about damage
(how many bytes could not be read).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import struct
from collections.abc import Collection
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..errors import CorruptLogError
from ..streams import FlightLog, LogMessage, TopicInfo
from .engine import resolve_engine
from .mapping import TopicTable, apply_mapping, load_mapping

__all__ = ["Framing", "ULogReader", "scan_framing"]

MAGIC = b"ULog\x01\x12\x35"
_HEADER_LEN = 16
# message types defined by the ULog spec (definitions and data sections)
_KNOWN_TYPES = frozenset(b"BFIMPQALCDROSc")
_LEVELS = {
    "EMERGENCY": "emergency",
    "ALERT": "alert",
    "CRITICAL": "critical",
    "ERROR": "error",
    "WARNING": "warning",
    "NOTICE": "notice",
    "INFO": "info",
    "DEBUG": "debug",
}
# sentinel for "not a real time": PX4 writes 0 for topics published before the clock ran
_UNSET_TIMESTAMP = 0


@dataclass(frozen=True, slots=True)
class Framing:
    """What a walk over the ULog message framing found.

    Attributes
    ----------
    parsed_bytes : int
        Bytes covered by complete, well-formed messages from the start.
    file_bytes : int
        File size.
    bad_offset : int or None
        Where the framing broke, or None if the whole file frames cleanly.
    cut : bool
        True when the break is a message running past the end of the file
        (the log was cut), False when it is damage inside the file.
    """

    parsed_bytes: int
    file_bytes: int
    bad_offset: int | None
    cut: bool


def scan_framing(path: Path, data: bytes | None = None) -> Framing:
    """Walk the ULog message framing (sizes and types only), without decoding messages."""
    if data is None:
        data = path.read_bytes()
    n = len(data)
    pos = _HEADER_LEN
    largest = 0
    unpack = struct.Struct("<HB").unpack_from
    while pos + 3 <= n:
        size, mtype = unpack(data, pos)
        end = pos + 3 + size
        if mtype not in _KNOWN_TYPES:
            return Framing(pos, n, pos, cut=False)
        if end > n:
            # a cut leaves less than one message; garbage claims a size bigger than any seen
            return Framing(pos, n, pos, cut=size <= max(largest, 512))
        largest = max(largest, size)
        pos = end
    return Framing(pos, n, None if pos == n else pos, cut=pos != n)


class ULogReader:
    """PX4 ULog (``.ulg``) files, read with pyulog."""

    name: ClassVar[str] = "ulog"
    suffixes: ClassVar[tuple[str, ...]] = (".ulg", ".ulog")
    description: ClassVar[str] = "PX4 ULog"

    def __init__(self, *, engine: str | None = None) -> None:
        self.engine = resolve_engine(engine)

    def sniff(self, path: Path, head: bytes) -> bool:
        """True when the file starts with the ULog magic bytes."""
        return head.startswith(MAGIC)

    def read(
        self,
        path: Path,
        *,
        streams: Collection[str] | None = None,
        vehicle: str | None = None,
    ) -> FlightLog:
        """Read a ULog into canonical streams (see :class:`~rotequil_logs.ingest.base.Reader`).

        Raises
        ------
        CorruptLogError
            The file is not a ULog or holds no data.
        """
        from pyulog import ULog
        from pyulog.core import ULogException

        warnings: list[str] = []
        data = path.read_bytes()
        head = data[: len(MAGIC)]
        if head != MAGIC:
            raise CorruptLogError(
                f"{path}: not a PX4 ULog (its first bytes are {head!r}, a ULog starts with {MAGIC!r}); "
                "check that this is the .ulg file from the vehicle's SD card."
            )
        captured = io.StringIO()
        try:
            with contextlib.redirect_stdout(captured):
                ulog = ULog(io.BytesIO(data)) if self.engine == "library" else fast_ulog(data, streams)
        except (ULogException, struct.error, ValueError, IndexError, KeyError, UnicodeDecodeError) as err:
            raise CorruptLogError(
                f"{path}: pyulog cannot parse this ULog ({err}); the file is damaged before its data section."
            ) from err

        framing = getattr(ulog, "framing", None) or scan_framing(path, data)
        size, bad = framing.file_bytes, framing.bad_offset
        if bad is not None and not ulog.has_data_appended:
            lost = size - framing.parsed_bytes
            if framing.cut:
                last_us = max((int(d.data["timestamp"].max()) for d in ulog.data_list), default=0)
                warnings.append(
                    f"{path.name}: the log is cut: it ends inside a message at byte {bad:,}, so the last "
                    f"{lost:,} bytes of {size:,} were not read; data stops at "
                    f"{max(0, last_us - int(ulog.start_timestamp)) / 1e6:.3f} s."
                )
            else:
                warnings.append(
                    f"{path.name}: the log is damaged at byte {bad:,} of {size:,}: "
                    + (
                        "pyulog resynchronised and read on, "
                        if ulog.file_corruption
                        else "data after it could not be read, "
                    )
                    + f"up to {lost:,} bytes ({100.0 * lost / size:.1f} %) are lost."
                )
        elif ulog.file_corruption:
            warnings.append(
                f"{path.name}: pyulog detected corruption inside the data and skipped the damaged messages."
            )
        for line in captured.getvalue().splitlines():
            if line.strip() and ("orrupt" in line or "Warning" in line or "Error" in line):
                warnings.append(f"{path.name}: pyulog: {line.strip()}")
        if ulog.dropouts:
            total_ms = sum(d.duration for d in ulog.dropouts)
            warnings.append(
                f"{path.name}: {len(ulog.dropouts)} logging dropouts, {total_ms} ms of data lost in total."
            )

        if not ulog.data_list:
            raise CorruptLogError(
                f"{path}: the ULog has no data messages (only {len(ulog.message_formats)} definitions); "
                "the log was stopped before it recorded anything or is cut in its header."
            )

        t0 = int(ulog.start_timestamp)
        tables: list[TopicTable] = []
        topics: list[TopicInfo] = []
        n_dropped = 0
        last_us = t0
        for d in ulog.data_list:
            ts = np.asarray(d.data["timestamp"], dtype=np.int64)
            n = int(ts.size)
            span = (float(ts.max()) - float(ts.min())) / 1e6 if n > 1 else 0.0
            topics.append(
                TopicInfo(
                    name=f"{d.name}[{d.multi_id}]", count=n, rate_hz=(n - 1) / span if span > 0 else 0.0
                )
            )
            unset = ts == _UNSET_TIMESTAMP  # published before the clock ran: not a time, left out
            ordered = _monotonic(ts[~unset])
            keep = ~unset
            keep[np.flatnonzero(~unset)[~ordered]] = False
            n_dropped += int((~ordered).sum())
            fields: dict[str, Any] = {k: v[keep] for k, v in d.data.items() if k != "timestamp"}
            if keep.any():
                last_us = max(last_us, int(ts[keep].max()))
            tables.append(
                TopicTable(name=d.name, instance=int(d.multi_id), t_s=(ts[keep] - t0) / 1e6, fields=fields)
            )
        topics.sort(key=lambda t: t.name)
        if n_dropped:
            warnings.append(
                f"{path.name}: {n_dropped} samples with out-of-order timestamps (damaged messages) were "
                "left out of the canonical streams."
            )

        sha = hashlib.sha256(data).hexdigest()  # the bytes read above: file_sha256 of the file
        canon = apply_mapping(
            load_mapping(self.name),
            tables,
            source=str(path),
            sha256=sha,
            kinds=None if streams is None else set(streams),
        )

        params: dict[str, float | int | str] = dict(ulog.initial_parameters)
        changes = tuple(((int(t) - t0) / 1e6, str(k), v) for t, k, v in ulog.changed_parameters)
        messages = [
            LogMessage(
                t_s=(int(m.timestamp) - t0) / 1e6,
                level=_LEVELS.get(m.log_level_str(), m.log_level_str().lower()),
                text=m.message.strip(),
            )
            for m in ulog.logged_messages
        ]
        for tagged in ulog.logged_messages_tagged.values():
            messages.extend(
                LogMessage(
                    t_s=(int(m.timestamp) - t0) / 1e6,
                    level=_LEVELS.get(m.log_level_str(), m.log_level_str().lower()),
                    text=m.message.strip(),
                )
                for m in tagged
            )
        messages.sort(key=lambda m: m.t_s)

        info = ulog.msg_info_dict
        metadata = {
            k: str(info[src])
            for k, src in (
                ("autopilot", "sys_name"),
                ("hardware", "ver_hw"),
                ("software", "ver_sw"),
                ("vehicle_uuid", "sys_uuid"),
            )
            if src in info
        }
        release = ulog.get_version_info_str()
        if release:
            metadata["software_release"] = str(release)
        if ulog.has_data_appended:
            metadata["data_appended"] = "true"

        return FlightLog(
            source=path,
            format=self.name,
            sha256=sha,
            duration_s=(last_us - t0) / 1e6,
            start_utc=_start_utc(tables),
            topics=tuple(topics),
            streams=canon,
            parameters=params,
            parameter_changes=changes,
            messages=tuple(messages),
            warnings=tuple(warnings),
            metadata=metadata,
        )


def fast_ulog(data: bytes, streams: Collection[str] | None) -> Any:
    """A pyulog ``ULog`` of ``data`` decoded by the numpy fast path (:mod:`.fast.ulog`)."""
    from .fast.ulog import FastULog, wanted_topics

    return FastULog(data, wanted=wanted_topics(load_mapping("ulog"), streams))


def _monotonic(ts: np.ndarray) -> np.ndarray:
    """Samples that keep a topic's timestamps non-decreasing (drops spikes from corrupt messages).

    A sample is kept when it is not later than every sample after it; the last
    sample is kept unless it jumps past its predecessor by more than a minute.
    """
    n = ts.size
    if n < 2:
        return np.ones(n, dtype=bool)
    suffix_min = np.minimum.accumulate(ts[::-1])[::-1]
    keep = np.ones(n, dtype=bool)
    keep[:-1] = ts[:-1] <= suffix_min[1:]
    prev = ts[:-1][keep[:-1]]
    if prev.size and ts[-1] - prev.max() > 60_000_000:
        keep[-1] = False
    return keep


def _start_utc(tables: list[TopicTable]) -> datetime | None:
    """Absolute time of t_s = 0 from the GPS receiver's UTC, where a fix gave one."""
    for name in ("sensor_gps", "vehicle_gps_position"):
        for tb in tables:
            if tb.name != name or "time_utc_usec" not in tb.fields:
                continue
            utc = np.asarray(tb.fields["time_utc_usec"], dtype=np.float64)
            ok = utc > 1e15  # after 2001: a real UTC time, not "no fix yet"
            if ok.any():
                i = int(np.argmax(ok))
                start_us = utc[i] - tb.t_s[i] * 1e6
                return datetime(1970, 1, 1, tzinfo=UTC) + timedelta(microseconds=float(start_us))
    return None
