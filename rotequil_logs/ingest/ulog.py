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
import mmap
import struct
import sys
from collections.abc import Callable, Collection, Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..errors import CorruptLogError
from ..streams import FlightLog, LogMessage, TopicInfo
from .base import describe_error, one_line, ordered_mask
from .engine import resolve_engine
from .mapping import TopicTable, apply_mapping, load_mapping

__all__ = ["Framing", "ULogReader", "scan_framing"]

MAGIC = b"ULog\x01\x12\x35"
#: A log's bytes as the reader holds them: read into memory, or a read-only map of the file.
FileBytes = bytes | mmap.mmap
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


def scan_framing(path: Path, data: FileBytes | None = None) -> Framing:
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


# types a ULog field may have besides nested formats, with their sizes in bytes
_BASIC_SIZES = {
    "int8_t": 1, "uint8_t": 1, "int16_t": 2, "uint16_t": 2, "int32_t": 4, "uint32_t": 4,
    "int64_t": 8, "uint64_t": 8, "float": 4, "double": 8, "bool": 1, "char": 1,
}  # fmt: skip
#: A data message is at most 65535 bytes (uint16 size), so no real format is larger.
_MAX_FORMAT_BYTES = 0xFFFF
# boot-time microseconds beyond this (about 100 years) are damage, not time
_MAX_BOOT_US = 100 * 365 * 86_400 * 10**6
_NOT_A_FORMAT = b"\x7f"  # a name byte no PX4 topic uses: renamed formats match nothing


@dataclass(frozen=True, slots=True)
class _Definitions:
    """Format (``F``) messages whose flattening would recurse or explode, and where they are."""

    bad: dict[str, str]  # name -> why
    offsets: dict[str, list[tuple[int, int]]]  # name -> (offset of the name, its length) per F message
    stop: int = -1  # where a ``section_only`` walk stopped (the first A, L or C message), else -1


# message types that end the definitions section for pyulog (add-logged, logging, tagged logging)
_SECTION_END = frozenset(b"ALC")


def _check_definitions(data: FileBytes, *, section_only: bool = False) -> _Definitions:
    """Find formats pyulog could not flatten in bounded time and memory.

    pyulog flattens a subscribed format recursively, element by element; a
    format that contains itself (directly or through others) recurses without
    end and nested arrays (``b[65535]`` of ``c[65535]``) make billions of
    fields. A format is bad when it is cyclic, names an undefined type, or
    flattens to more bytes than any ULog message can hold.

    With ``section_only`` the walk stops at the first message that ends
    pyulog's definitions section (``A``, ``L``, ``C``) and records where in
    ``stop``: enough when the fast path's walk of the data section is clean,
    since that walk accepts no ``F`` message (see :meth:`ULogReader.read`).
    """
    n = len(data)
    stop = -1
    pos = _HEADER_LEN
    fields: dict[str, list[tuple[str, int]]] = {}
    offsets: dict[str, list[tuple[int, int]]] = {}
    unpack = struct.Struct("<HB").unpack_from
    while pos + 3 <= n:
        size, mtype = unpack(data, pos)
        if section_only and mtype in _SECTION_END:
            stop = pos
            break
        if mtype == 70 and pos + 3 + size <= n:  # "F", whole
            body = data[pos + 3 : pos + 3 + size]
            text = body.decode("utf-8", errors="replace")
            name, sep, rest = text.partition(":")
            if sep:
                parsed: list[tuple[str, int]] = []
                for item in rest.split(";"):
                    typ = item.strip().split(" ", 1)[0]
                    if not typ:
                        continue
                    base, br, tail = typ.partition("[")
                    count = 1
                    if br:
                        digits = tail.split("]", 1)[0]
                        count = int(digits) if digits.isdigit() else 1
                    parsed.append((base, max(count, 1)))
                fields[name] = parsed
                offsets.setdefault(name, []).append((pos + 3, len(name.encode("utf-8", errors="replace"))))
        elif mtype not in _KNOWN_TYPES:
            break
        pos += 3 + size
    sizes: dict[str, int] = {}
    bad: dict[str, str] = {}
    for root in fields:
        # iterative depth-first walk with an explicit stack: no recursion of our own
        stack: list[tuple[str, int]] = [(root, 0)]
        on_path: list[str] = [root]
        partial: dict[str, int] = {root: 0}
        while stack:
            name, i = stack[-1]
            if name in bad or name in sizes:
                stack.pop()
                on_path.pop()
                continue
            items = fields.get(name, [])
            if i == len(items):
                sizes[name] = partial.pop(name, 0)  # the parent adds it when it revisits the field
                stack.pop()
                on_path.pop()
                continue
            stack[-1] = (name, i + 1)
            typ, count = items[i]
            if typ in _BASIC_SIZES:
                partial[name] = partial.get(name, 0) + _BASIC_SIZES[typ] * count
                if partial[name] > _MAX_FORMAT_BYTES:
                    bad[name] = f"it flattens to more than {_MAX_FORMAT_BYTES:,} bytes"
                continue
            if typ in on_path:
                bad[name] = f"it contains itself through {typ!r}"
                continue
            if typ in bad or typ not in fields:
                bad[name] = f"its field type {typ!r} is " + ("damaged" if typ in bad else "not defined")
                continue
            if typ in sizes:
                partial[name] = partial.get(name, 0) + sizes[typ] * count
                if partial[name] > _MAX_FORMAT_BYTES:
                    bad[name] = f"it flattens to more than {_MAX_FORMAT_BYTES:,} bytes"
                continue
            stack[-1] = (name, i)  # revisit this field once the nested type is sized
            stack.append((typ, 0))
            on_path.append(typ)
            partial[typ] = 0
        # formats left unsized on a bad path are bad too
        for name in list(partial):
            if name not in sizes:
                bad.setdefault(name, "it depends on a damaged format")
    # anything that uses a bad format is bad
    changed = True
    while changed:
        changed = False
        for name, items in fields.items():
            if name not in bad and any(t in bad for t, _ in items):
                bad[name] = "it uses a damaged format"
                changed = True
    return _Definitions(bad=bad, offsets={k: v for k, v in offsets.items() if k in bad}, stop=stop)


def _neutralise(data: FileBytes, defs: _Definitions) -> bytes:
    """A copy of ``data`` in which the bad formats are renamed so that no subscription matches them."""
    buf = bytearray(data)
    for spans in defs.offsets.values():
        for start, length in spans:
            buf[start : start + length] = _NOT_A_FORMAT * length
    return bytes(buf)


class _ReadBudgetExceededError(Exception):
    """pyulog read far more bytes than the file holds (it is looping over damaged headers)."""


class _BudgetedView:
    """The log's bytes (in memory or a read-only map) as a file that stops pyulog once it has
    read ``budget`` bytes or made ``calls`` reads.

    A well-formed log needs at most two reads per message of at least three
    bytes, so fewer reads than bytes; a reader looping over the same messages
    exceeds that quickly even when each read is small. Reads copy only the
    bytes asked for (``io.BytesIO`` would copy a whole map); the position
    rules are BytesIO's (a relative or end seek stops at 0, a negative
    absolute seek is a ``ValueError``), so pyulog sees the same file either way.
    """

    def __init__(self, data: FileBytes, budget: int, calls: int) -> None:
        self._data = data
        self._n = len(memoryview(data))
        self._pos = 0
        self._left = budget
        self._calls = calls

    def read(self, size: int | None = -1, /) -> bytes:
        end = self._n if size is None or size < 0 else min(self._n, self._pos + size)
        out = bytes(memoryview(self._data)[self._pos : end]) if end > self._pos else b""
        self._pos += len(out)
        self._left -= len(out)
        self._calls -= 1
        if self._left < 0 or self._calls < 0:
            raise _ReadBudgetExceededError
        return out

    def seek(self, offset: int, whence: int = 0, /) -> int:
        if offset > sys.maxsize or offset < -sys.maxsize - 1:
            raise OverflowError("Python int too large to convert to C ssize_t")
        if whence == 0:
            if offset < 0:
                raise ValueError(f"negative seek value {offset}")
            self._pos = offset
        elif whence == 1:
            self._pos = max(0, self._pos + offset)
        elif whence == 2:
            self._pos = max(0, self._n + offset)
        else:
            raise ValueError(f"invalid whence ({whence}, should be 0, 1 or 2)")
        return self._pos

    def tell(self) -> int:
        return self._pos

    def close(self) -> None:
        self._data = b""


@contextlib.contextmanager
def _mapped(path: Path) -> Iterator[FileBytes]:
    """The file's bytes as a read-only memory map (its pages are faulted in only where read).

    Falls back to reading the bytes where the file cannot be mapped (empty,
    or a file system without ``mmap``).
    """
    with path.open("rb") as fh:
        try:
            mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        except (OSError, ValueError):
            yield fh.read()
            return
        try:
            yield mm
        finally:
            with contextlib.suppress(BufferError):  # a view of the map still alive: it goes with it
                mm.close()


def _page_dropper(data: FileBytes) -> Callable[[int, int], None] | None:
    """``drop(start, stop)``: let the pages of ``data[start:stop]`` leave this process's memory.

    For a read-only file map, ``MADV_DONTNEED`` unmaps the pages (the page
    cache keeps them; a later read faults them in again). None for bytes.
    """
    if not isinstance(data, mmap.mmap) or not hasattr(mmap, "MADV_DONTNEED"):
        return None
    page = mmap.PAGESIZE
    mm = data

    def drop(start: int, stop: int) -> None:
        lo = max(0, start - start % page)
        hi = min(len(mm), stop)
        if hi > lo:
            mm.madvise(mmap.MADV_DONTNEED, lo, hi - lo)

    return drop


class _HashAlong:
    """SHA-256 of the file's bytes, hashed in the same pass as the fast path decodes them.

    :meth:`drop` is the fast path's ``drop_pages``: before the pages of
    ``[start, stop)`` are released, every byte of ``data`` up to ``stop`` not
    hashed yet is hashed (in file order, each byte once, whatever the calls'
    ranges), so the file is read from memory once; :meth:`hexdigest` hashes
    the rest. The digest is :func:`~.base.file_sha256`'s.

    Parameters
    ----------
    data : bytes or mmap.mmap
        The file's bytes.
    """

    _STEP = 8 << 20  # the rest is hashed in 8 MiB pieces, each released after it is hashed

    def __init__(self, data: FileBytes) -> None:
        self._data = data
        self._sha = hashlib.sha256()
        self._done = 0  # bytes hashed so far
        self._release = _page_dropper(data)

    def _upto(self, stop: int) -> None:
        stop = min(stop, len(self._data))
        if stop > self._done:
            with memoryview(self._data) as view:
                self._sha.update(view[self._done : stop])
            self._done = stop

    def drop(self, start: int, stop: int) -> None:
        """Hash ``data`` up to ``stop``, then release the pages of ``[start, stop)`` (a map's)."""
        self._upto(stop)
        if self._release is not None:
            self._release(start, stop)

    def hexdigest(self) -> str:
        """The SHA-256 of the whole of ``data`` (hex), hashing what is left."""
        for lo in range(self._done, len(self._data), self._STEP):
            self.drop(lo, lo + self._STEP)
        return self._sha.hexdigest()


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
        if self.engine == "library":
            return self._read(path, path.read_bytes(), streams)
        # the fast path maps the file: its pages are read (and released) chunk by chunk
        with _mapped(path) as data:
            return self._read(path, data, streams)

    def _read(self, path: Path, data: FileBytes, streams: Collection[str] | None) -> FlightLog:
        """:meth:`read` of the file's bytes ``data`` (bytes, or a read-only map of the file)."""
        warnings: list[str] = []
        head = bytes(memoryview(data)[: len(MAGIC)])
        if head != MAGIC:
            raise CorruptLogError(
                f"{path}: not a PX4 ULog (its first bytes are {head!r}, a ULog starts with {MAGIC!r}); "
                "check that this is the .ulg file from the vehicle's SD card."
            )
        fast = self.engine != "library"
        hashed = _HashAlong(data)  # the fast path hashes each piece of the file as it decodes it
        # the fast path checks the definitions section only, then the rest if its walk was not clean
        defs = _check_definitions(data, section_only=fast)
        try:
            ulog = self._parse(path, data, defs, streams, hashed)
        except CorruptLogError:
            if not fast:
                raise
            whole = _check_definitions(data)
            if whole.bad == defs.bad and whole.offsets == defs.offsets:
                raise
            defs = whole
            ulog = self._parse(path, data, defs, streams, hashed)
        if (
            fast
            and defs.stop >= 0
            and not (
                getattr(ulog, "framing", None) is not None
                and not ulog.fallbacks
                and defs.stop >= 0
                and ulog.data_start == defs.stop
            )
        ):
            whole = _check_definitions(data)
            if whole.bad != defs.bad or whole.offsets != defs.offsets:
                ulog = self._parse(path, data, whole, streams, hashed)
            defs = whole
        if defs.bad:
            listed = "; ".join(f"{k!r} ({why})" for k, why in sorted(defs.bad.items())[:3])
            more = f" and {len(defs.bad) - 3} more" if len(defs.bad) > 3 else ""
            warnings.append(
                f"{path.name}: {len(defs.bad)} message format definitions are damaged: {one_line(listed)}{more}; "
                "their topics were not read."
            )
        captured = ulog.captured_stdout

        framing = getattr(ulog, "framing", None) or scan_framing(path, data)
        sha = hashed.hexdigest()  # the bytes read above: file_sha256 of the file
        # nothing reads the file's bytes from here on: let them go before the streams are built
        del data
        if hasattr(ulog, "release_file"):
            ulog.release_file()
        size, bad = framing.file_bytes, framing.bad_offset
        if bad is not None and not ulog.has_data_appended:
            lost = size - framing.parsed_bytes
            if framing.cut:
                warnings.append(
                    f"{path.name}: the log is cut: it ends inside a message at byte {bad:,}, so the last "
                    f"{lost:,} bytes of {size:,} were not read."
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
                warnings.append(f"{path.name}: pyulog: {one_line(line)}")
        if ulog.dropouts:
            total_ms = sum(d.duration for d in ulog.dropouts)
            warnings.append(
                f"{path.name}: {len(ulog.dropouts)} logging dropouts, {total_ms} ms of data lost in total."
            )

        # topics the fast path summarised (no mapping reads them): counts and times, no samples
        summaries: list[Any] = list(getattr(ulog, "timestamp_summaries", ()))
        if not ulog.data_list and not summaries:
            raise CorruptLogError(
                f"{path}: the ULog has no data messages (only {len(ulog.message_formats)} definitions); "
                "the log was stopped before it recorded anything or is cut in its header."
            )

        datasets: list[tuple[Any, np.ndarray]] = []
        no_time = []
        for d in ulog.data_list:
            if "timestamp" not in d.data:
                no_time.append(f"{d.name}[{d.multi_id}]")
                continue
            datasets.append((d, _raw_times(d.data["timestamp"])))
        if no_time:
            warnings.append(
                f"{path.name}: {len(no_time)} topics have no timestamp field ({one_line(', '.join(no_time[:5]))}); "
                "they cannot be put on the timeline and were left out."
            )
        n_absurd = sum(sm.n_absurd for sm in summaries)
        for _, ts_raw in datasets:
            n_absurd += int(np.count_nonzero(ts_raw > _MAX_BOOT_US))
        limit = float(_MAX_BOOT_US)
        if n_absurd:
            warnings.append(
                f"{path.name}: {n_absurd} samples carry timestamps beyond 100 years of boot time "
                "(damaged messages) and were left out."
            )
        start_raw = float(ulog.start_timestamp)
        if start_raw > limit:
            warnings.append(
                f"{path.name}: the header start timestamp ({start_raw:.0f} us) is impossible (later than "
                "every sample); times count from the first sample instead."
            )
            firsts = [float(sm.first) for sm in summaries if sm.n_sane]
            t0 = int(_kept_min((ts for _, ts in datasets), firsts))
        else:
            t0 = int(start_raw)
        timestamp_only: Collection[tuple[str, int]] = getattr(ulog, "timestamp_only", frozenset())
        tables: list[TopicTable] = []
        has_table = False
        topics: list[TopicInfo] = []
        n_dropped = 0
        last_us = t0
        for sm in summaries:  # the same as below for a topic whose sane times never decrease
            span = (float(sm.last) - float(sm.first)) / 1e6 if sm.n_sane > 1 else 0.0
            n = sm.count
            topics.append(
                TopicInfo(
                    name=f"{sm.name}[{sm.multi_id}]", count=n, rate_hz=(n - 1) / span if span > 0 else 0.0
                )
            )
            if sm.n_sane:
                last_us = max(last_us, sm.last)
            has_table = True
        while datasets:  # each topic's temporaries freed once its table exists
            d, ts_raw = datasets.pop(0)
            n = int(ts_raw.size)
            sane = (ts_raw != _UNSET_TIMESTAMP) & (
                ts_raw <= _MAX_BOOT_US
            )  # 0: published before the clock ran
            n_sane = int(np.count_nonzero(sane))
            # the sane timestamps as int64 (a view where all are sane and stored as uint64)
            sv = (
                ts_raw.view(np.int64)
                if n_sane == n and ts_raw.dtype == np.uint64
                else ts_raw[sane].astype(np.int64)
            )
            span = (float(sv.max()) - float(sv.min())) / 1e6 if n_sane > 1 else 0.0
            topics.append(
                TopicInfo(
                    name=f"{d.name}[{d.multi_id}]", count=n, rate_hz=(n - 1) / span if span > 0 else 0.0
                )
            )
            ordered = _monotonic(sv)
            n_bad = int(ordered.size - np.count_nonzero(ordered))
            n_dropped += n_bad
            if n_bad:
                keep = sane.copy()
                keep[np.flatnonzero(sane)[~ordered]] = False
                kept = sv[ordered]
            else:
                keep, kept = sane, sv
            del sane, ordered
            n_keep = int(kept.size)
            if n_keep:
                last_us = max(last_us, int(kept.max()))
            has_table = True
            if (d.name, int(d.multi_id)) in timestamp_only:
                # decoded for its counts only (no mapping reads it): no table, and its times go now
                d.data.clear()
                continue
            # views of the decoded topic where every sample is kept; else masked on first use
            fields: Mapping[str, np.ndarray] = (
                {k: v for k, v in d.data.items() if k != "timestamp"}
                if n_keep == n
                else _MaskedFields(d.data, keep)
            )
            tables.append(
                TopicTable(name=d.name, instance=int(d.multi_id), t_s=(kept - t0) / 1e6, fields=fields)
            )
        topics.sort(key=lambda t: t.name)
        if n_dropped:
            warnings.append(
                f"{path.name}: {n_dropped} samples whose timestamps go backwards (damaged messages) were "
                "left out of the canonical streams."
            )
        if not has_table:
            raise CorruptLogError(
                f"{path}: no topic of this ULog has a usable timestamp field; the log cannot be put on a timeline."
            )

        canon = apply_mapping(
            load_mapping(self.name),
            tables,
            source=str(path),
            sha256=sha,
            kinds=None if streams is None else set(streams),
        )

        params: dict[str, float | int | str] = dict(ulog.initial_parameters)
        changes = tuple(
            ((float(t) - t0) / 1e6, str(k), v) for t, k, v in ulog.changed_parameters if float(t) <= limit
        )
        levels: dict[Any, str] = {}  # pyulog's log level -> ours, looked up once per level

        def level_of(m: Any) -> str:
            if m.log_level not in levels:
                name = m.log_level_str()
                levels[m.log_level] = _LEVELS.get(name, name.lower())
            return levels[m.log_level]

        messages = [
            LogMessage(t_s=(float(m.timestamp) - t0) / 1e6, level=level_of(m), text=m.message.strip())
            for m in ulog.logged_messages
            if float(m.timestamp) <= limit
        ]
        for tagged in ulog.logged_messages_tagged.values():
            messages.extend(
                LogMessage(t_s=(float(m.timestamp) - t0) / 1e6, level=level_of(m), text=m.message.strip())
                for m in tagged
                if float(m.timestamp) <= limit
            )
        messages.sort(key=lambda m: m.t_s)

        metadata, notes = _metadata(ulog.msg_info_dict)
        warnings.extend(f"{path.name}: {note}" for note in notes)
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

    def _parse(
        self,
        path: Path,
        data: FileBytes,
        defs: _Definitions,
        streams: Collection[str] | None,
        hashed: _HashAlong,
    ) -> Any:
        """pyulog's ``ULog`` (or the fast path's) of ``data`` with the bad formats of ``defs`` neutralised.

        The fast path hashes ``data`` into ``hashed`` as it decodes it.
        """
        from pyulog import ULog
        from pyulog.core import ULogException

        captured = io.StringIO()
        budget = 8 * len(data) + (64 << 20)
        calls = len(data) + 10_000
        try:
            with contextlib.redirect_stdout(captured):
                parsed = _neutralise(data, defs) if defs.bad else data
                source: Any = _BudgetedView(parsed, budget, calls)
                ulog = (
                    ULog(source)
                    if self.engine == "library"
                    else fast_ulog(parsed, source, streams, drop_pages=hashed.drop)
                )
        except _ReadBudgetExceededError as err:
            raise CorruptLogError(
                f"{path}: pyulog went over the same messages again and again (more reads than the file has "
                "bytes); its message headers are damaged and the log cannot be read."
            ) from err
        except (
            ULogException,
            struct.error,
            ValueError,
            IndexError,
            KeyError,
            OSError,
            OverflowError,
            RecursionError,
            UnicodeDecodeError,
        ) as err:
            raise CorruptLogError(
                f"{path}: pyulog cannot parse this ULog ({describe_error(err)}); "
                "the file is damaged before its data section."
            ) from err

        ulog.captured_stdout = captured
        return ulog


def fast_ulog(
    data: FileBytes,
    source: Any,
    streams: Collection[str] | None,
    *,
    drop_pages: Callable[[int, int], None] | None = None,
) -> Any:
    """A pyulog ``ULog`` of ``data`` (read through ``source``) decoded by the numpy fast path (:mod:`.fast.ulog`).

    ``drop_pages(start, stop)`` is called as each piece of ``data`` is
    decoded (default: release a map's pages there).
    """
    from .fast.ulog import FastULog, wanted_topics

    return FastULog(
        data,
        log_file=source,
        wanted=wanted_topics(load_mapping("ulog"), streams),
        drop_pages=drop_pages if drop_pages is not None else _page_dropper(data),
    )


class _MaskedFields(Mapping[str, np.ndarray]):
    """A topic's fields (but ``timestamp``) with only the kept samples, each masked when first read.

    The mapping reads a few fields of a topic: masking only those saves a
    copy of every other field.
    """

    def __init__(self, data: Mapping[str, np.ndarray], keep: np.ndarray) -> None:
        self._data = data
        self._keep = keep
        self._done: dict[str, np.ndarray] = {}

    def __getitem__(self, key: str) -> np.ndarray:
        if key == "timestamp":
            raise KeyError(key)
        if key not in self._done:
            self._done[key] = self._data[key][self._keep]
        return self._done[key]

    def __iter__(self) -> Iterator[str]:
        return (k for k in self._data if k != "timestamp")

    def __len__(self) -> int:
        return len(self._data) - ("timestamp" in self._data)

    def __contains__(self, key: object) -> bool:
        return key != "timestamp" and key in self._data


def _raw_times(ts: Any) -> np.ndarray:
    """A topic's timestamps as read: uint64 as they are (no copy), any other type as float64."""
    arr = np.asarray(ts)
    return arr if arr.dtype == np.uint64 else arr.astype(np.float64)


def _kept_min(times: Iterator[np.ndarray], firsts: Collection[float] = ()) -> float:
    """The earliest sane timestamp (neither 0 nor beyond 100 years) of all topics, as float; 0.0 if none.

    ``firsts`` are the earliest sane timestamps of topics known only by a summary.
    """
    best = min(firsts, default=float("inf"))
    for ts in times:
        good = ts[(ts != _UNSET_TIMESTAMP) & (ts <= _MAX_BOOT_US)]
        if good.size:
            best = min(best, float(good.min()))
    return best if best != float("inf") else 0.0


def _monotonic(ts: np.ndarray) -> np.ndarray:
    """Samples that keep a topic's timestamps non-decreasing (drops spikes from corrupt messages).

    Only a timestamp out of order with its neighbours is damage
    (:func:`~.base.ordered_mask`): a topic logged on change (a disarm) may
    jump far ahead of its previous sample. Impossible timestamps (beyond 100
    years of boot time) are removed before.
    """
    keep: np.ndarray = ordered_mask(ts)  # returns at once when the stamps are already in order
    return keep


#: ULog info keys that become metadata, and the metadata names.
_INFO_KEYS = (
    ("autopilot", "sys_name"),
    ("hardware", "ver_hw"),
    ("software", "ver_sw"),
    ("vehicle_uuid", "sys_uuid"),
)


def _info_text(value: Any) -> str:
    if isinstance(value, bytes | bytearray):
        value = bytes(value).split(b"\0", 1)[0].decode("utf-8", errors="replace")
    return one_line(value, limit=120)


def _metadata(info: dict[str, Any]) -> tuple[dict[str, str], list[str]]:
    """Metadata from the info messages, whatever type each field was written as; and notes on odd ones."""
    metadata = {k: _info_text(info[src]) for k, src in _INFO_KEYS if src in info}
    notes: list[str] = []
    if "ver_sw_release" in info:
        val = info["ver_sw_release"]
        if isinstance(val, int) and not isinstance(val, bool):
            kind = val & 0xFF
            if kind >= 64:  # pyulog's rule: below 64 is a development build, no release name
                suffix = (
                    " (alpha)" if kind < 128 else " (beta)" if kind < 192 else " (RC)" if kind < 255 else ""
                )
                metadata["software_release"] = (
                    f"v{(val >> 24) & 0xFF}.{(val >> 16) & 0xFF}.{(val >> 8) & 0xFF}{suffix}"
                )
        else:
            text = _info_text(val)
            if text:
                metadata["software_release"] = text
            notes.append(
                f"the info field ver_sw_release is {type(val).__name__} {text!r}, not the uint32_t PX4 "
                "writes; it is kept as text."
            )
    return metadata, notes


def _start_utc(tables: list[TopicTable]) -> datetime | None:
    """Absolute time of t_s = 0 from the GPS receiver's UTC, where a fix gave one."""
    for name in ("sensor_gps", "vehicle_gps_position"):
        for tb in tables:
            if tb.name != name or "time_utc_usec" not in tb.fields:
                continue
            utc = np.asarray(tb.fields["time_utc_usec"]).astype(np.float64)
            # after 2001 and before 2100: a real UTC time, not "no fix yet" nor damage
            ok = (utc > 1e15) & (utc < 4.1e15) & np.isfinite(tb.t_s)
            if ok.any():
                i = int(np.argmax(ok))
                start_us = utc[i] - tb.t_s[i] * 1e6
                return datetime(1970, 1, 1, tzinfo=UTC) + timedelta(microseconds=float(start_us))
    return None
