"""ULog fast path: pyulog parses the definitions, numpy decodes the data messages in bulk.

:class:`FastULog` is a :class:`pyulog.ULog` whose data-section reader is
replaced: pyulog still parses the file header, the definitions section
(formats, info, parameters, flag bits, appended offsets) and every rare
message of the data section (subscriptions, logged text, parameter changes,
dropouts) with its own classes; the data (``D``) messages are found by one
walk over the 3-byte message headers (a tight loop over offsets only) and
each subscription's messages are gathered at once into pyulog's own
structured dtype. The result is the same :class:`pyulog.ULog` object the
library builds, so the adapter downstream does not know which engine ran.

Topics that no mapping rule wants keep only their ``timestamp`` column (the
adapter needs counts, rates and the log's duration from every topic).

The inner loops (the header walk, the grouping of a chunk's messages by id,
the timestamps, the record copies and the summaries of unmapped topics) run
compiled where ``_rotequil_speedups`` was built at install
(:mod:`._compiled`), else in numpy: the numpy versions are the reference, and
the tests run every differential test with both.

Memory stays bounded by what is extracted, not by the file: the data section
is walked and decoded in chunks of about 4 MiB, each topic's records are
gathered chunk by chunk into one growing array (no per-chunk blocks to join),
and when the file is memory-mapped (the adapter maps it) the pages of each
chunk are released once it is decoded, so the file is never resident at once.

Anything unusual from some message on (an unknown message type, a data
message without subscription or of the wrong size, a subscription pyulog
cannot flatten, a second subscription of one id) hands the rest of that data
section to pyulog's own reader, after the messages before it were decoded in
bulk; a ``DEBUG`` log line says where and why.
"""

from __future__ import annotations

import logging
import mmap
from array import array
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from pyulog import ULog

from ..ulog import _MAX_BOOT_US, _UNSET_TIMESTAMP, Framing, _BudgetedView
from . import _compiled
from ._gather import Growing, gather
from ._rules import topic_filter

__all__ = ["FastULog", "TimeSummary", "wanted_topics"]

_LOG = logging.getLogger(__name__)

_HEADER_LEN = 16
_D = ord("D")
_A = ord("A")
_S = ord("S")
# data-section message types handled here with pyulog's own message classes
_RARE = frozenset(b"IMPQALCOS")
_RARE_TABLE = bytes(1 if t in _RARE else 0 for t in range(256))  # the compiled walk's view of _RARE
# message types the framing scan of the adapter accepts (ingest/ulog.py)
_KNOWN = frozenset(b"BFIMPQALCDROSc")
_CHUNK = 1 << 20  # candidate search in 1 MiB pieces: bounded temporaries
_SPAN = 4 << 20  # the data section is walked and decoded in chunks of this many bytes
_LONGEST = 3 + 0xFFFF  # the longest message (header and payload)
_PYULOG_CAUGHT = (IndexError, KeyError, ValueError, OverflowError)


class FastULog(ULog):  # type: ignore[misc]  # pyulog is untyped
    """A :class:`pyulog.ULog` parsed with a bulk numpy decoder of the data section.

    Parameters
    ----------
    data : bytes or mmap.mmap
        The whole file (bytes, or a read-only memory map of it).
    log_file : file-like, optional
        What pyulog reads the header and definitions from (default: a
        view reader over ``data``, as the adapter's); must hold the
        same bytes as ``data``.
    wanted : callable, optional
        ``wanted(topic_name)`` is True for topics whose fields are decoded;
        the others keep only ``timestamp``. All topics are decoded when None.
    drop_pages : callable, optional
        ``drop_pages(start, stop)`` is called once the bytes ``[start,
        stop)`` of ``data`` have been decoded (a memory-mapped file releases
        its pages there, so the file never needs to be resident at once).

    Attributes
    ----------
    framing : Framing or None
        The framing walk's result, when the walk over the data section was
        clean enough to give it (else None: call ``scan_framing``).
    fallbacks : list of str
        Where and why pyulog's own reader took over (empty on the fast path).
    timestamp_summaries : list of TimeSummary
        The topics ``wanted`` was False for: no records are kept, only what
        the adapter needs of their times (counts, first and last, order);
        they are not in ``data_list``.
    timestamp_only : set of (str, int)
        ``(topic, multi_id)`` of the unwanted topics whose times go
        backwards somewhere: these are in ``data_list``, with their
        ``timestamp`` field only.
    """

    def __init__(
        self,
        data: bytes | mmap.mmap,
        *,
        log_file: Any = None,
        wanted: Callable[[str], bool] | None = None,
        drop_pages: Callable[[int, int], None] | None = None,
    ) -> None:
        self._fast_data = data
        self._fast_wanted = wanted
        self._fast_drop = drop_pages
        self.timestamp_only: set[tuple[str, int]] = set()
        self.timestamp_summaries: list[TimeSummary] = []
        self._fast_calls = 0
        self._fast_largest = 0
        self._fast_sizes: np.ndarray | None = None
        self._ts_checked: dict[
            int, Any
        ] = {}  # msg_id -> its subscription, once its timestamp field is checked
        self.framing: Framing | None = None
        self.fallbacks: list[str] = []
        self.data_start: int | None = None  # where pyulog's definitions section ended
        if log_file is None:  # the adapter's reader, without its read budget
            log_file = _BudgetedView(data, 1 << 62, 1 << 62)
        super().__init__(log_file)

    def release_file(self) -> None:
        """Drop the reference to the file's bytes (the decoded topics do not refer to them)."""
        self._fast_data = b""

    # pyulog's hook: called once per (appended) data section
    def _read_file_data(self, message_name_filter_list: Any, read_until: int | None = None) -> None:
        self._fast_calls += 1
        if message_name_filter_list is not None:  # not used by the adapter; keep pyulog's semantics
            super()._read_file_data(message_name_filter_list, read_until)
            return
        data = self._fast_data
        fh = self._file_handle
        start = int(fh.tell())
        if self.data_start is None:
            self.data_start = start
        n = len(data)
        limit = n if read_until is None else min(n, int(read_until))
        u8 = np.frombuffer(data, dtype=np.uint8)
        table = self._size_table()
        header = self._MessageHeader()
        a_pos: dict[int, int] = {}  # msg_id -> offset of its subscription
        pieces: dict[int, Growing] = {}  # msg_id -> its records so far
        summaries: dict[int, TimeSummary] = {}  # msg_id -> its times, summarised (topics not wanted)
        whole: dict[int, bool] = {}  # msg_id -> pieces are whole records (else timestamps only)
        chunks: list[tuple[int, int]] = []  # the (start, limit) of each walked chunk
        last_run = int(getattr(self, "_last_timestamp"))  # noqa: B009  # pyulog's untyped state
        scratch = _Scratch()  # the compiled walk's output buffers, reused chunk after chunk
        anomaly: int | None = None
        why = ""
        pos = start
        stop_pos = start
        # the data section in chunks of about _SPAN bytes: each chunk is walked, its messages decoded
        # and its pages of the file released before the next one (bounded memory on a mapped file)
        while True:
            hi = min(pos + max(_SPAN, _LONGEST), limit)  # room for at least one message
            walk = _walk(data, u8, pos, hi, table, scratch)
            stop_pos = walk.stop
            anomaly = walk.anomaly
            why = "" if anomaly is None else f"message type {data[anomaly + 2]} at byte {anomaly:,}"
            d_at = walk.dpos
            o_at = np.frombuffer(walk.opos, dtype=np.int64) if len(walk.opos) else np.zeros(0, dtype=np.int64)

            # subscriptions (A messages), in file order, with pyulog's class
            for o in o_at.tolist():
                if anomaly is not None and o >= anomaly:
                    break
                if data[o + 2] != _A:
                    continue
                size = data[o] | (data[o + 1] << 8)
                header.initialize(data[o : o + 3])
                try:
                    sub = self._MessageAddLogged(data[o + 3 : o + 3 + size], header, self._message_formats)
                except (*_PYULOG_CAUGHT, RecursionError) as err:
                    anomaly, why = o, f"subscription pyulog cannot build at byte {o:,} ({type(err).__name__})"
                    break
                if sub.msg_id in self._subscriptions:
                    anomaly, why = o, f"second subscription of message id {sub.msg_id} at byte {o:,}"
                    break
                self._subscriptions[sub.msg_id] = sub
                a_pos[sub.msg_id] = o

            # validate the data messages against their subscriptions (vectorised)
            if walk.sizes is not None and walk.ids is not None:
                sizes, ids = walk.sizes, walk.ids
            else:
                sizes, ids = _u16(u8, d_at), _u16(u8, d_at + 3)
            first8 = walk.first8
            if anomaly is not None:
                kept = d_at < anomaly
                d_at, sizes, ids = d_at[kept], sizes[kept], ids[kept]
                first8 = None if first8 is None else first8[kept]
            order, spans, extremes = _group(ids, sizes)  # each id's messages together, in file order
            first_bad = self._first_bad(d_at, sizes, order, spans, extremes, a_pos)
            if first_bad is not None and (anomaly is None or first_bad[0] < anomaly):
                anomaly, why = first_bad[0], f"{first_bad[1]} (byte {first_bad[0]:,})"
            if anomaly is not None:
                keep_n = int(np.searchsorted(d_at, d_at.dtype.type(anomaly)))
                d_at, sizes, ids = d_at[:keep_n], sizes[:keep_n], ids[:keep_n]
                first8 = None if first8 is None else first8[:keep_n]
                o_at = o_at[o_at < anomaly]
                for msg_id in [k for k, p in a_pos.items() if p >= anomaly]:
                    del self._subscriptions[msg_id]
                    del a_pos[msg_id]
                order, spans, extremes = _group(ids, sizes)

            # timestamps of every data message (file order), for pyulog's running last timestamp
            ts_all = self._timestamps(u8, d_at, order, spans, first8)
            last0 = last_run

            # the rare messages, in order, exactly as pyulog's data reader handles them
            kinds = u8[o_at + 2] if o_at.size else np.zeros(0, dtype=np.uint8)
            sync = kinds == _S
            if sync.any():  # a sync message only counts (pyulog's reader): all of the chunk's at once
                self._sync_seq_cnt = int(getattr(self, "_sync_seq_cnt")) + int(np.count_nonzero(sync))  # noqa: B009
            rare_at = o_at[(kinds != _A) & ~sync]
            lasts = _lasts_before(d_at, ts_all, last0, rare_at)
            for o, last_ts in zip(rare_at.tolist(), lasts, strict=True):
                t = data[o + 2]
                size = data[o] | (data[o + 1] << 8)
                header.initialize(data[o : o + 3])
                payload = data[o + 3 : o + 3 + size]
                try:
                    self._rare_message(t, payload, header, last_ts)
                except UnicodeDecodeError:
                    raise
                except _PYULOG_CAUGHT:
                    if not getattr(self, "_file_corrupt"):  # noqa: B009
                        print("File corruption detected while reading file data!")
                        self._file_corrupt = True
            if ts_all.size:
                last_run = max(last0, int(ts_all.max()))

            # one gather per subscription into its structured dtype (or its timestamps only)
            partial = anomaly is not None
            if partial and summaries:  # pyulog's reader needs every topic's whole records
                pieces.update(self._regather(u8, chunks, {k: s.count for k, s in summaries.items()}))
                for k in summaries:
                    whole[k] = True
                summaries.clear()
            summarised: list[tuple[TimeSummary, int, int]] = []  # (summary, start, stop in order)
            for msg_id, (a, b) in spans.items():
                sub = self._subscriptions[msg_id]
                if msg_id not in whole:
                    whole[msg_id] = (
                        partial or self._fast_wanted is None or self._fast_wanted(sub.message_name)
                    )
                if not (partial or whole[msg_id]):  # a topic no mapping reads: its times summarised
                    if msg_id not in summaries:
                        summaries[msg_id] = TimeSummary(str(sub.message_name), int(sub.multi_id))
                    summarised.append((summaries[msg_id], a, b))
                    continue
                if msg_id not in pieces:  # room for as many in the rest of the section, and 10 % more
                    guess = (b - a) * (limit - pos) / max(stop_pos - pos, 1)
                    most = (limit - pos) // (5 + sub.dtype.itemsize)
                    pieces[msg_id] = Growing(sub.dtype, max(b - a, min(int(1.1 * guess) + 64, most)))
                pieces[msg_id].gather(u8, d_at[order[a:b]] + 5)  # where each message's record starts
            TimeSummary.add_spans(ts_all, order, summarised)
            del order, ts_all, summarised
            if d_at.size or o_at.size:
                self._fast_largest = max(
                    self._fast_largest,
                    int(sizes.max()) if sizes.size else 0,
                    int(_u16(u8, o_at).max()) if o_at.size else 0,
                )
            chunks.append((pos, hi))
            if self._fast_drop is not None:
                self._fast_drop(pos, stop_pos)
            if partial or hi >= limit or stop_pos <= pos:
                break
            pos = stop_pos
        self._last_timestamp = last_run

        if anomaly is not None:
            for msg_id, sub in self._subscriptions.items():
                if msg_id in pieces:  # pyulog's reader appends to the buffer: whole records as bytes
                    sub.buffer = bytearray(pieces.pop(msg_id).view().tobytes())
            self.fallbacks.append(why)
            _LOG.debug("ULog fast path: pyulog reads on from byte %d: %s", anomaly, why)
            fh.seek(anomaly)
            super()._read_file_data(None, read_until)
            return

        # a summarised topic whose times go backwards somewhere: its timestamps, read again
        unordered = {k: s.count for k, s in summaries.items() if not s.ordered}
        times = self._regather(u8, chunks, unordered, times=True) if unordered else {}
        for msg_id, sub in self._subscriptions.items():
            if msg_id in times:
                sub.dtype = np.dtype([("timestamp", "<u8")])
                self.timestamp_only.add((str(sub.message_name), int(sub.multi_id)))
                sub.buffer = times.pop(msg_id).view()
            elif msg_id in summaries:
                self.timestamp_summaries.append(summaries.pop(msg_id))
            elif msg_id in pieces:
                sub.buffer = pieces.pop(msg_id).view()
        if read_until is None and self._fast_calls == 1 and not self.has_data_appended:
            self.framing = self._framing_from(start, stop_pos)
        fh.seek(stop_pos)
        while self._subscriptions:
            _, value = self._subscriptions.popitem()
            if len(value.buffer) > 0:
                self._data_list.append(ULog.Data(value))
        self._data_list.sort(key=lambda ds: (ds.name, ds.multi_id))

    def _first_bad(
        self,
        d_at: np.ndarray,
        sizes: np.ndarray,
        order: np.ndarray,
        spans: Mapping[int, tuple[int, int]],
        extremes: Mapping[int, tuple[int, int]],
        a_pos: Mapping[int, int],
    ) -> tuple[int, str] | None:
        """The first data message of a chunk the bulk decoder cannot take, and why (None: all good).

        ``order`` sorts the chunk's messages by id (stably), ``spans`` gives
        each id's range in it and ``extremes`` its smallest and largest
        message size (:func:`_group`).
        """
        bad_at: list[tuple[int, str]] = []
        short = sizes < 2
        if short.any():
            i = int(np.argmax(short))
            bad_at.append((int(d_at[i]), f"data message of {int(sizes[i])} bytes at byte {int(d_at[i]):,}"))
        if not spans:
            return None
        for msg_id, (a, b) in spans.items():
            low, high = extremes[msg_id]
            first = int(d_at[order[a]])
            sub = self._subscriptions.get(msg_id)
            if sub is None:
                bad_at.append((first, f"data message id {msg_id} without subscription"))
                continue
            if self._ts_checked.get(msg_id) is not sub:  # once per subscription, not per chunk
                if "timestamp" not in (sub.dtype.names or ()) or sub.dtype["timestamp"] != np.dtype("<u8"):
                    bad_at.append((first, f"topic {sub.message_name!r} without a uint64 timestamp"))
                    continue
                self._ts_checked[msg_id] = sub
            if (
                first >= a_pos.get(msg_id, -1)
                and low - 2 >= sub.dtype.itemsize
                and high - 2 <= sub.max_data_size
            ):
                continue  # every message of this id is good: the usual case, decided without arrays
            sel = order[a:b]
            rows = d_at[sel]
            body = sizes[sel].astype(np.int64) - 2
            wrong = (rows < a_pos.get(msg_id, -1)) | (body < sub.dtype.itemsize) | (body > sub.max_data_size)
            if wrong.any():
                i = int(np.argmax(wrong))
                bad_at.append((int(rows[i]), f"data message of {sub.message_name!r} of the wrong size"))
        return min(bad_at) if bad_at else None

    def _timestamps(
        self,
        u8: np.ndarray,
        d_at: np.ndarray,
        order: np.ndarray,
        spans: Mapping[int, tuple[int, int]],
        first8: np.ndarray | None,
    ) -> np.ndarray:
        """Every data message's timestamp (uint64), in file order.

        ``d_at`` are the messages' offsets (each of an id with a
        subscription), ``order`` and ``spans`` their grouping by id
        (:func:`_group`); ``first8`` (the compiled walk's) holds each
        message's first 8 record bytes, its timestamp where the topic's
        ``timestamp`` field comes first (as it does in PX4's topics): only the
        others' are gathered.
        """
        ts_all = first8 if first8 is not None else np.zeros(d_at.size, dtype=np.uint64)
        for msg_id, (a, b) in spans.items():
            offset = int(self._subscriptions[msg_id].timestamp_offset)
            if first8 is None or offset != 0:
                sel = order[a:b]
                ts_all[sel] = gather(u8, "<u8", d_at[sel] + (5 + offset))
        return ts_all

    def _regather(
        self,
        u8: np.ndarray,
        chunks: list[tuple[int, int]],
        counts: Mapping[int, int],
        *,
        times: bool = False,
    ) -> dict[int, Growing]:
        """Whole records (or timestamps), from the chunks already walked, of the summarised topics.

        Before pyulog's reader takes over from a damaged message, every topic
        needs its whole records (pyulog appends to them); a summarised topic
        whose times go backwards needs its timestamps. The walk of each chunk
        is repeated (it depends on the chunk's bounds only). ``counts`` gives
        each message id's number of messages so far.
        """
        subs = {k: self._subscriptions[k] for k in counts}
        fresh = {k: Growing("<u8" if times else sub.dtype, max(counts[k], 1)) for k, sub in subs.items()}
        table = self._size_table()
        for lo, hi in chunks:
            walk = _walk(self._fast_data, u8, lo, hi, table)
            d_at = walk.dpos
            ids = walk.ids if walk.ids is not None else _u16(u8, d_at + 3)
            order = np.argsort(ids, kind="stable")
            for msg_id, (a, b) in _spans(ids, order).items():
                if msg_id in fresh:
                    rows = d_at[order[a:b]] + 5
                    fresh[msg_id].gather(u8, rows + subs[msg_id].timestamp_offset if times else rows)
            if self._fast_drop is not None:
                self._fast_drop(lo, hi)
        return fresh

    def _size_table(self) -> np.ndarray:
        """True at every data-message size (payload + 2) some format of the definitions can have."""
        if self._fast_sizes is None:
            self._fast_sizes = _size_table(self._message_formats)
        return self._fast_sizes

    def _rare_message(self, t: int, body: bytes, header: Any, last_ts: int) -> None:
        """One non-data message of the data section, handled as pyulog's reader does."""
        if t == self.MSG_TYPE_INFO:
            msg_info = self._MessageInfo(body, header)
            self._msg_info_dict[msg_info.key] = msg_info.value
            self._msg_info_dict_types[msg_info.key] = msg_info.type
        elif t == self.MSG_TYPE_INFO_MULTIPLE:
            msg_info = self._MessageInfo(body, header, is_info_multiple=True)
            self._add_message_info_multiple(msg_info)
        elif t == self.MSG_TYPE_PARAMETER:
            msg_info = self._MessageInfo(body, header)
            self._changed_parameters.append((last_ts, msg_info.key, msg_info.value))
        elif t == self.MSG_TYPE_PARAMETER_DEFAULT:
            self._add_parameter_default(self._MessageParameterDefault(body, header))
        elif t == self.MSG_TYPE_LOGGING:
            self._logged_messages.append(self.MessageLogging(body, header))
        elif t == self.MSG_TYPE_LOGGING_TAGGED:
            tagged = self.MessageLoggingTagged(body, header)
            self._logged_messages_tagged.setdefault(tagged.tag, []).append(tagged)
        elif t == self.MSG_TYPE_DROPOUT:
            self._dropouts.append(self.MessageDropout(body, header, last_ts))
        # sync messages (only counted) are counted by the caller, a chunk at a time

    def _framing_from(self, start: int, stop: int) -> Framing | None:
        """What ``scan_framing`` finds, from the definitions walk plus this data-section walk."""
        data = self._fast_data
        n = len(data)
        pos = _HEADER_LEN
        largest = 0
        while pos < start:  # the definitions section: small, walked as scan_framing does
            if pos + 3 > n:
                return None
            size = data[pos] | (data[pos + 1] << 8)
            if data[pos + 2] not in _KNOWN or pos + 3 + size > n:
                return None
            largest = max(largest, size)
            pos += 3 + size
        if pos != start:
            return None
        largest = max(largest, self._fast_largest)
        if stop == n:
            return Framing(n, n, None, cut=False)
        if stop + 3 > n:
            return Framing(stop, n, stop, cut=True)
        size = data[stop] | (data[stop + 1] << 8)
        if data[stop + 2] not in _KNOWN:
            return Framing(stop, n, stop, cut=False)
        return Framing(stop, n, stop, cut=size <= max(largest, 512))


class TimeSummary:
    """What the ULog adapter needs of the timestamps of a topic no mapping reads, gathered chunk by chunk.

    A timestamp is *sane* when it is neither 0 (published before the clock
    ran) nor beyond 100 years of boot time (damage), as in the adapter.

    Attributes
    ----------
    name : str
        Topic name.
    multi_id : int
        Topic instance.
    count : int
        Messages.
    n_absurd : int
        Timestamps beyond 100 years of boot time.
    n_sane : int
        Sane timestamps.
    first, last : int
        Smallest and largest sane timestamp (us; 0 when there is none).
    ordered : bool
        True when the sane timestamps never decrease (in file order).
    """

    __slots__ = ("_prev", "count", "first", "last", "multi_id", "n_absurd", "n_sane", "name", "ordered")

    def __init__(self, name: str, multi_id: int) -> None:
        self.name = name
        self.multi_id = multi_id
        self.count = 0
        self.n_absurd = 0
        self.n_sane = 0
        self.first = 0
        self.last = 0
        self.ordered = True
        self._prev = -1  # the last sane timestamp so far

    @staticmethod
    def add_spans(ts_all: np.ndarray, order: np.ndarray, spans: list[tuple[TimeSummary, int, int]]) -> None:
        """For each ``(summary, a, b)``: ``summary.add(ts_all[order[a:b]])``, with one compiled call for all.

        ``ts_all`` are a chunk's timestamps (uint64), ``order`` int64 indexes
        into it (:func:`_group`), each span a topic's, in file order.
        """
        c = _compiled.speedups
        if c is None or not spans:
            for summary, a, b in spans:
                summary.add(ts_all[order[a:b]])
            return
        rows = c.time_stats_spans(ts_all, order, [(a, b) for _, a, b in spans], _MAX_BOOT_US)
        for (summary, a, b), row in zip(spans, rows, strict=True):
            summary._merge(b - a, row)

    def _merge(self, count: int, stats: tuple[int, int, int, int, int, int, bool]) -> None:
        """Count ``count`` more timestamps whose compiled statistics (``time_stats_spans``) are ``stats``."""
        n_absurd, n_sane, lo, hi, first, last, ordered = stats
        self.count += count
        self.n_absurd += n_absurd
        if not n_sane:
            return
        self.first = lo if not self.n_sane else min(self.first, lo)
        self.last = max(self.last, hi)
        self.n_sane += n_sane
        if self.ordered:
            self.ordered = first >= self._prev and ordered
        self._prev = last

    def add(self, ts: np.ndarray) -> None:
        """Count the next timestamps ``ts`` (uint64, in file order)."""
        self.count += int(ts.size)
        absurd = ts > _MAX_BOOT_US
        n_absurd = int(np.count_nonzero(absurd))
        self.n_absurd += n_absurd
        zero = ts == _UNSET_TIMESTAMP
        n_zero = int(np.count_nonzero(zero))
        sv = ts if n_absurd + n_zero == 0 else ts[~(absurd | zero)]
        if not sv.size:
            return
        lo, hi = int(sv.min()), int(sv.max())
        self.first = lo if not self.n_sane else min(self.first, lo)
        self.last = max(self.last, hi)
        self.n_sane += int(sv.size)
        if self.ordered:
            self.ordered = int(sv[0]) >= self._prev and bool((sv[1:] >= sv[:-1]).all())
        self._prev = int(sv[-1])


def _size_table(formats: Mapping[str, Any]) -> np.ndarray:
    """True at every data-message size (payload + 2) a format can have, sized without flattening.

    A message holds the format's bytes, possibly without the top-level
    ``_padding`` fields at its end (pyulog accepts both). Formats sized here
    by memoised recursion over their fields (never element by element), so a
    nested array of arrays costs nothing; a format that names an unknown type
    or nests too deep is left out: its messages, if any, meet pyulog's reader.
    """
    basic = {k: int(v[1]) for k, v in ULog._UNPACK_TYPES.items()}
    sizes: dict[str, int | None] = {}

    def size_of(name: str, depth: int) -> int | None:
        if name in basic:
            return basic[name]
        if name in sizes:
            return sizes[name]
        fmt = formats.get(name)
        if fmt is None or depth > 64:
            return None
        sizes[name] = None  # a cycle reads as unknown
        total = 0
        for type_name, array_size, _ in fmt.fields:
            one = size_of(type_name, depth + 1)
            if one is None:
                return None
            total += one * max(int(array_size), 1)
        sizes[name] = total
        return total

    ok = np.zeros(1 << 16, dtype=bool)
    for name, fmt in formats.items():
        full = size_of(name, 0)
        if full is None or full + 2 >= 1 << 16:
            continue
        low = full
        for type_name, array_size, field_name in reversed(fmt.fields):
            if not str(field_name).startswith("_padding") or type_name not in basic:
                break
            low -= basic[type_name] * max(int(array_size), 1)
        ok[low + 2 : full + 3] = True
    return ok


def _lasts_before(d_at: np.ndarray, ts: np.ndarray, last0: int, offsets: np.ndarray) -> list[int]:
    """pyulog's last timestamp at each byte of ``offsets``: the largest of the data messages' before it and ``last0``.

    ``d_at`` are the data messages' offsets (sorted), ``ts`` their
    timestamps (uint64) and ``offsets`` sorted: one search for all of them,
    then the maximum of each stretch of messages between two offsets, carried
    forward (no running maximum over every message).
    """
    if not offsets.size:
        return []
    k = np.searchsorted(d_at, offsets.astype(d_at.dtype))  # offsets lie in the file: they fit d_at's type
    cuts = np.unique(k[k > 0])  # the distinct counts of data messages before an offset
    if not cuts.size:
        return [last0] * int(offsets.size)
    # the maximum of ts[0:c0], ts[c0:c1], ... carried forward: the maximum of ts[:c_i], for each cut c_i
    stretch = np.maximum.reduceat(ts[: int(cuts[-1])], np.concatenate(([0], cuts[:-1])))
    upto = np.maximum(np.maximum.accumulate(stretch), np.uint64(last0))
    where = np.searchsorted(cuts, k)  # k == cuts[where] for k > 0
    out: list[int] = np.where(k > 0, upto[np.minimum(where, cuts.size - 1)], np.uint64(last0)).tolist()
    return out


def _u16(u8: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The little-endian uint16 at each offset ``at``."""
    return gather(u8, "<u2", at)


def _spans(ids: np.ndarray, order: np.ndarray) -> dict[int, tuple[int, int]]:
    """Message id -> [start, stop) of its messages in ``order`` (``ids`` sorted stably)."""
    if not ids.size:
        return {}
    ordered = ids[order]
    cuts = (np.flatnonzero(np.diff(ordered)) + 1).tolist()
    starts, stops = [0, *cuts], [*cuts, int(ids.size)]
    return {int(ordered[a]): (a, b) for a, b in zip(starts, stops, strict=True)}


def _group(
    ids: np.ndarray, sizes: np.ndarray
) -> tuple[np.ndarray, dict[int, tuple[int, int]], dict[int, tuple[int, int]]]:
    """The messages grouped by id: ``(order, spans, extremes)``.

    ``order`` sorts the message indexes by id, stably (each id's messages
    in file order); ``spans`` maps each id to the ``[start, stop)`` of its
    messages in ``order`` and ``extremes`` to its smallest and largest
    message size (``ids`` and ``sizes`` are uint16). One counting sort with
    the compiled loops; a stable argsort and reductions in numpy.
    """
    c = _compiled.speedups
    if c is not None:
        order = np.empty(ids.size, dtype=np.int64)
        rows = c.group_ids(np.ascontiguousarray(ids), np.ascontiguousarray(sizes), order)
        return order, {r[0]: (r[1], r[2]) for r in rows}, {r[0]: (r[3], r[4]) for r in rows}
    order = np.argsort(ids, kind="stable")
    spans = _spans(ids, order)
    if not spans:
        return order, spans, {}
    by_id = sizes[order]  # each id's smallest and largest message, from one pass over the sorted sizes
    starts = np.fromiter((a for a, _ in spans.values()), dtype=np.int64, count=len(spans))
    lows = np.minimum.reduceat(by_id, starts).tolist()
    highs = np.maximum.reduceat(by_id, starts).tolist()
    return order, spans, {k: (lo, hi) for k, lo, hi in zip(spans, lows, highs, strict=True)}


@dataclass(frozen=True, slots=True)
class _Walk:
    dpos: np.ndarray  # offsets of the data messages, in file order
    opos: array[int] | np.ndarray  # offsets of the rare messages, in file order (int64)
    anomaly: int | None  # offset of a message of a type not handled here
    stop: int  # where the walk stopped (end of the section, a cut, or the anomaly)
    sizes: np.ndarray | None = None  # the data messages' payload sizes, when the walk read them
    ids: np.ndarray | None = None  # and their message ids
    first8: np.ndarray | None = None  # and the uint64 after the id (the timestamp at offset 0 of a record)


class _Scratch:
    """The compiled walk's output buffers, kept from one chunk to the next (no fresh pages per chunk)."""

    __slots__ = ("did", "dpos", "dsize", "dts", "opos")

    def __init__(self) -> None:
        self.dpos = np.empty(0, dtype=np.int64)
        self.dsize = np.empty(0, dtype=np.uint16)
        self.did = np.empty(0, dtype=np.uint16)
        self.dts = np.empty(0, dtype=np.uint64)
        self.opos = np.empty(0, dtype=np.int64)

    def room(self, cap: int) -> None:
        """Make each buffer hold at least ``cap`` items."""
        if self.dpos.size < cap:
            self.dpos = np.empty(cap, dtype=np.int64)
            self.dsize = np.empty(cap, dtype=np.uint16)
            self.did = np.empty(cap, dtype=np.uint16)
            self.dts = np.empty(cap, dtype=np.uint64)
            self.opos = np.empty(cap, dtype=np.int64)


def _walk(
    data: bytes | mmap.mmap,
    u8: np.ndarray,
    start: int,
    limit: int,
    size_ok: np.ndarray,
    scratch: _Scratch | None = None,
) -> _Walk:
    """Walk the message headers of a data section from ``start`` up to ``limit`` (``limit <= len(data)``).

    With ``scratch`` the compiled walk writes into (and returns views of) its
    buffers, which the next walk with it overwrites.

    One message after the other from ``start``, the walk stops at the first
    message that does not end by ``limit``, at a data message whose size no
    format can have (``size_ok``) and at a message of a type not handled
    here (the anomaly). The compiled walk (:mod:`._compiled`) follows the
    headers one by one; :func:`_walk_numpy`, the reference, chains them with
    numpy. Both give the same walk.
    """
    c = _compiled.speedups
    if c is None:
        return _walk_numpy(data, u8, start, limit, size_ok)
    cap = max(min(len(data), limit) - start, 0) // 3 + 1  # a message takes 3 bytes at least
    buf = scratch if scratch is not None else _Scratch()
    buf.room(cap)
    nd, no, anomaly, stop = c.ulog_walk(
        data,
        start,
        limit,
        size_ok,
        _RARE_TABLE,
        buf.dpos[:cap],
        buf.dsize[:cap],
        buf.did[:cap],
        buf.dts[:cap],
        buf.opos[:cap],
    )
    # views of the buffers: a caller passing ``scratch`` is done with them before its next walk
    return _Walk(
        dpos=buf.dpos[:nd],
        opos=buf.opos[:no],
        anomaly=None if anomaly < 0 else int(anomaly),
        stop=int(stop),
        sizes=buf.dsize[:nd],
        ids=buf.did[:nd],
        first8=buf.dts[:nd],
    )


def _walk_numpy(
    data: bytes | mmap.mmap, u8: np.ndarray, start: int, limit: int, size_ok: np.ndarray
) -> _Walk:
    """:func:`_walk` in numpy: the reference of the compiled walk.

    Data messages are chained with numpy: every offset whose type byte is
    ``D`` and whose size is one some format can have (``size_ok``) is a
    candidate; the end of each candidate is looked up among the candidates
    with one ``searchsorted``. Runs of candidates that each end where the next
    begins are taken whole; the chain is followed one step at a time only
    where a run ends (a false candidate inside a payload, a rare message).
    False candidates are never reached from a real message. The rare
    messages between data messages are walked one header at a time.
    """
    n = len(data)
    hi = max(start, min(n, limit) - 2)  # candidates only where a message could end by ``limit``
    pos_type = np.int32 if n < 2**31 - (1 << 17) else np.int64  # offsets (and ends) fit: half the memory
    pieces = []
    for lo in range(start, hi, _CHUNK):
        at = np.flatnonzero(u8[lo + 2 : min(lo + _CHUNK, hi) + 2] == _D) + lo
        pieces.append(at[size_ok[_u16(u8, at)]].astype(pos_type))
    cand: np.ndarray = np.concatenate(pieces) if pieces else np.zeros(0, dtype=pos_type)
    cand = cand[cand <= n - 3]
    size = _u16(u8, cand)
    end = cand + (size + 3).astype(pos_type)
    del size
    # index of the candidate at each end (if any): mostly the next one, else a binary search
    nx = np.arange(1, cand.size + 1, dtype=np.int32)
    off = np.flatnonzero(end[:-1] != cand[1:]) if cand.size else np.zeros(0, dtype=np.int64)
    if cand.size:
        off = np.append(off, cand.size - 1)
    nx[off] = np.searchsorted(cand, end[off])
    inside = nx < cand.size
    miss = ~inside
    miss[inside] = cand[nx[inside]] != end[inside]
    del inside
    nx[miss] = -1
    del miss
    nx[end > limit] = -2
    step = np.arange(1, cand.size + 1, dtype=np.int32)
    breaks = np.flatnonzero(nx != step)  # where a run of back-to-back messages ends
    del step
    runs: list[tuple[int, int]] = []  # [first, last] candidate indexes taken whole
    opos = array("q")
    o_append = opos.append
    rare = _RARE
    pos = start
    anomaly: int | None = None
    while True:
        # rare messages, one header at a time, up to the next data message
        k = -1
        while pos + 3 <= n:
            nxt = pos + 3 + (data[pos] | (data[pos + 1] << 8))
            if nxt > limit:
                break
            t = data[pos + 2]
            if t == _D:
                k = int(np.searchsorted(cand, cand.dtype.type(pos)))  # same dtype: no cast of cand
                if k >= cand.size or int(cand[k]) != pos:  # a size no format has: pyulog decides
                    anomaly, k = pos, -1
                break
            if t not in rare:
                anomaly = pos
                break
            o_append(pos)
            pos = nxt
        if k < 0:
            break
        # data messages: whole runs, then one step along the chain
        stop = False
        while True:
            last = int(breaks[np.searchsorted(breaks, k)])  # a run always ends at a break
            nj = int(nx[last])
            if nj == -2:  # the last message of the run is cut (or past read_until)
                if last > k:
                    runs.append((k, last - 1))
                pos, stop = int(cand[last]), True
                break
            runs.append((k, last))
            if nj == -1:
                pos = int(end[last])
                break
            k = nj
        if stop:
            break
    if runs:
        idx = np.concatenate([np.arange(a, b + 1) for a, b in runs])
    else:
        idx = np.zeros(0, dtype=np.int64)
    return _Walk(dpos=cand[idx], opos=opos, anomaly=anomaly, stop=pos)


def wanted_topics(mapping: Any, streams: Collection[str] | None = None) -> Callable[[str], bool]:
    """Topics whose fields the ULog adapter uses: the mapping's, plus GPS time for the start time."""
    return topic_filter(mapping, streams, extra=("sensor_gps", "vehicle_gps_position"))
