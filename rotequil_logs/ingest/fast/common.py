"""What the fast ROS paths share: which types may be bulk-decoded, reading a file once, and
accumulating the wanted messages' bytes topic by topic."""

from __future__ import annotations

import functools
import hashlib
import logging
import mmap
import pickle
import re
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..ros_common import _LOG_TYPES, _STRING_FIELDS, RosCollector, normalise_type
from .cdr import Decoded, Plan, decode

__all__ = [
    "Bulk",
    "alongside",
    "bulk_decodable",
    "concat_decoded",
    "kept_strings",
    "mapped_file",
    "sha256_of",
    "types_from_msg",
]

log = logging.getLogger(__name__)


def bulk_decodable(msgtype: str) -> bool:
    """False for types the collector reads specially (text logs): the library decodes those."""
    return normalise_type(msgtype) not in _LOG_TYPES


def kept_strings(msgtype: str) -> frozenset[str]:
    """String fields the collector keeps for this type (as labelled codes)."""
    return frozenset(_STRING_FIELDS.get(normalise_type(msgtype), ()))


@contextmanager
def mapped_file(path: Path) -> Iterator[np.ndarray]:
    """The file's bytes as a read-only uint8 array (memory-mapped: the page cache, read once)."""
    with path.open("rb") as fh:
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            arr = np.frombuffer(mm, dtype=np.uint8)
            yield arr
            del arr
        finally:
            with suppress(BufferError):  # a view still alive (an exception traceback); the GC closes it
                mm.close()


_SEPARATOR = "\n" + "=" * 80 + "\n"
_SECTION = re.compile(r"MSG: ([A-Za-z0-9/_]+)[ \t]*\n")


def types_from_msg(text: str, name: str, cache: dict[tuple[str, str], dict[str, Any]]) -> dict[str, Any]:
    """``rosbags.typesys.get_types_from_msg(text, name)``, each section of the definition parsed once.

    A message definition repeats its dependencies (``std_msgs/Header``...) after
    ``=====`` separator lines, and the definitions of one file repeat them
    again; rosbags parses the sections independently of each other, so each
    distinct section is parsed once per process (:func:`_parsed_section`) and
    copied once per file (``cache``, owned by the caller); the results are
    merged in order, as one parse would give them. A
    section that does not parse alone, or a definition that does not split
    cleanly, is parsed whole (rosbags then raises what it raises).
    """
    from rosbags.typesys import get_types_from_msg

    pieces = f"MSG: {name}\n{text}".split(_SEPARATOR)
    sections: list[tuple[str, str]] = []
    for k, piece in enumerate(pieces):
        m = _SECTION.match(piece)
        if m is None:
            return get_types_from_msg(text, name)
        body = piece[m.end() :] + ("\n" if k < len(pieces) - 1 else "")
        sections.append((m.group(1), body))
    out: dict[str, Any] = {}
    for key in sections:
        got = cache.get(key)
        if got is None:
            try:
                got = pickle.loads(_parsed_section(*key))
            except Exception:  # rosbags' parser: the whole definition decides what happens
                return get_types_from_msg(text, name)
            cache[key] = got
        out.update(got)
    return out


@functools.lru_cache(maxsize=512)
def _parsed_section(name: str, body: str) -> bytes:
    """``get_types_from_msg(body, name)`` of one definition section, parsed once per process.

    Bounded (a few hundred distinct message types at most in practice) and
    immutable: the result is kept pickled, so each caller gets its own copy
    (a few µs, against about 0.3 ms for rosbags' parser per section). A
    section that does not parse raises each time (exceptions are not cached).
    """
    from rosbags.typesys import get_types_from_msg

    return pickle.dumps(get_types_from_msg(body, name), protocol=pickle.HIGHEST_PROTOCOL)


def sha256_of(buf: np.ndarray) -> str:
    """SHA-256 of the bytes already mapped (the same digest as :func:`~..base.file_sha256`)."""
    return hashlib.sha256(buf.data).hexdigest()


@contextmanager
def alongside() -> Iterator[ThreadPoolExecutor]:
    """One worker thread for the digests of a file (SHA-256, CRC-32), computed while the caller decodes.

    ``hashlib`` and ``zlib.crc32`` release the GIL while they work on a large
    buffer, so where a second core is free the file's hash and checksums cost
    no wall time (about 20 ms for SHA-256 and 11 ms per CRC pass of 25 MB on
    this machine); the CPU time is the same. Submit jobs with
    ``executor.submit(sha256_of, buf)`` and read their ``result()`` where the
    value is needed. Leaving the block waits for a job that is running and
    drops the queued ones, so the buffers they read must stay mapped until
    then (enter this inside :func:`mapped_file`).
    """
    ex = ThreadPoolExecutor(max_workers=1, thread_name_prefix="rotequil-digest")
    try:
        yield ex
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def concat_decoded(parts: list[Decoded]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Stamps and fields of consecutive decoded pieces of one topic (a key missing from a piece is NaN)."""
    stamps = np.concatenate([p.stamp_ns for p in parts])
    keys: dict[str, None] = {}
    for p in parts:
        keys.update(dict.fromkeys(p.fields))
    fields: dict[str, np.ndarray] = {}
    for k in keys:
        cols = [p.fields[k] if k in p.fields else np.full(p.stamp_ns.size, np.nan) for p in parts]
        fields[k] = cols[0] if len(cols) == 1 else np.concatenate(cols)
    return stamps, fields


@dataclass(slots=True)
class Bulk:
    """The messages of one (topic, type) to bulk-decode: their bytes, compacted, and log times.

    Attributes
    ----------
    topic, msgtype : str
        As the collector keys them.
    plan : Plan
        Compiled layout.
    parts : list of numpy.ndarray
        uint8 pieces holding the messages back to back.
    lengths : list of numpy.ndarray
        Message lengths per piece.
    log_ns : list of numpy.ndarray
        Log (receive) times per piece.
    """

    topic: str
    msgtype: str
    plan: Plan
    parts: list[np.ndarray] = field(default_factory=list)
    lengths: list[np.ndarray] = field(default_factory=list)
    log_ns: list[np.ndarray] = field(default_factory=list)

    def extend(self, buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, log_ns: np.ndarray) -> None:
        """Copy the messages at ``starts`` (of ``lengths`` bytes) out of ``buf``."""
        total = int(lengths.sum())
        if total and int(lengths.min()) == int(lengths.max()):
            # one length: a 2-D gather, in batches that bound the index arrays
            width = np.arange(int(lengths[0]), dtype=np.int64)
            step = max(1, (1 << 22) // max(1, width.size))
            self.parts.extend(
                buf[starts[i : i + step, None] + width].ravel() for i in range(0, starts.size, step)
            )
        elif total:
            # slicing a memoryview per message and one join beats a byte-wise fancy index
            mv = buf.data
            joined = b"".join([mv[a : a + n] for a, n in zip(starts.tolist(), lengths.tolist(), strict=True)])
            self.parts.append(np.frombuffer(joined, dtype=np.uint8))
        self.lengths.append(lengths.astype(np.int64))
        self.log_ns.append(log_ns.astype(np.int64))

    def messages(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(bytes, starts, lengths) of all messages, plus nothing else."""
        buf = np.concatenate(self.parts) if self.parts else np.zeros(0, np.uint8)
        lengths = np.concatenate(self.lengths) if self.lengths else np.zeros(0, np.int64)
        starts = np.cumsum(lengths) - lengths
        return buf, starts, lengths

    def times(self) -> np.ndarray:
        """Log times of all messages, ns."""
        return np.concatenate(self.log_ns) if self.log_ns else np.zeros(0, np.int64)

    def finish(self, collector: RosCollector) -> bool:
        """Decode and hand the topic to ``collector``; False when the library must decode it instead."""
        buf, starts, lengths = self.messages()
        try:
            dec = decode(self.plan, buf, starts, lengths)
        except (IndexError, ValueError) as err:  # a layout check missed: the library decides
            log.debug("%s (%s): bulk decoding failed (%s)", self.topic, self.msgtype, err)
            dec = None
        if dec is None:
            log.debug(
                "%s (%s): a message is not clean for the bulk decoder; the library decodes it",
                self.topic,
                self.msgtype,
            )
            return False
        collector.add_columns(self.topic, self.msgtype, self.times(), dec.stamp_ns, dec.fields)
        return True

    def raw(self) -> Iterator[tuple[int, bytes]]:
        """(log time, bytes) of each message, for the library fallback."""
        buf, starts, lengths = self.messages()
        raw = buf.tobytes()
        for t, s, n in zip(self.times().tolist(), starts.tolist(), lengths.tolist(), strict=True):
            yield t, raw[s : s + n]
