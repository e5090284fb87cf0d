"""Fast MCAP path: the mcap library reads the summary, numpy decodes the wanted channels in bulk.

The summary (schemas, channels, chunk indexes, statistics) comes from
:meth:`mcap.reader.SeekingReader.get_summary`. Each chunk is decompressed on
its own (``zstandard`` / ``lz4`` as the library does); its message index
records give every message's offset, and the message records are read there
with numpy (opcode, channel, log time, data), checked to tile the chunk with
the chunk's other records the way a sequential reader walks it. Messages of
the channels the mapping wants are decoded with :mod:`.cdr` where they lie in
the chunk (only the wanted fields' bytes are read); the others are only counted.

The whole file falls back to the reference walk (:func:`..mcap.scan_mcap`)
when it has no summary, statistics or message indexes (a cut or streamed
recording), when a chunk does not match its index, does not decompress or
fails its CRC, when the data-section CRC fails (the reference reports these),
when the messages found do not add up to the statistics, or when a message
of a bulk-decoded topic is not clean (the library then reports that message
exactly as it does). A topic whose
schema the bulk decoder does not handle (``ros1``/``json`` encodings, nested
sequences...) or whose messages are not clean is decoded with the library's
decoders message by message. Each fallback is logged at debug level.
"""

from __future__ import annotations

import io
import logging
import zlib
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..mcap import MAGIC, MAX_CHUNK_BYTES, McapScan, _add, decoder_factories
from ..ros_common import RosCollector
from .cdr import Decoded, Plan, UnsupportedLayoutError, compile_plan, decode, gather
from .common import (
    Bulk,
    alongside,
    bulk_decodable,
    concat_decoded,
    kept_strings,
    mapped_file,
    sha256_of,
    types_from_msg,
)

__all__ = ["FastScan", "scan_mcap_fast"]

log = logging.getLogger(__name__)

#: Messages of one topic in uncompressed chunks decoded together (bounds the bytes out of cache).
_DECODE_BATCH = 8192
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
_OP_MESSAGE_INDEX = 0x07
_OP_SCHEMA = 0x03
_OP_CHANNEL = 0x04


class _FallbackError(Exception):
    """The fast path cannot read this file: the reference walk reads it."""


@dataclass(frozen=True, slots=True)
class FastScan:
    """Result of the fast MCAP path.

    Attributes
    ----------
    scan : McapScan
        The same facts the reference walk reports.
    sha256 : str
        SHA-256 of the file, computed on the bytes read.
    """

    scan: McapScan
    sha256: str


def _u(buf: np.ndarray, pos: int, n: int) -> int:
    return int.from_bytes(buf[pos : pos + n].tobytes(), "little")


def _gather(buf: np.ndarray, pos: np.ndarray, dtype: str) -> np.ndarray:
    return gather(buf, pos, np.dtype(dtype))


def scan_mcap_fast(path: Path, collector: RosCollector) -> FastScan | None:
    """Read an MCAP file with the fast path, feeding ``collector``.

    Returns
    -------
    FastScan or None
        None when the file must be read by the reference walk instead
        (nothing has been fed to ``collector`` then).
    """
    with mapped_file(path) as buf, alongside() as background:
        if buf[: len(MAGIC)].tobytes() != MAGIC:
            return None
        digest = background.submit(sha256_of, buf)  # hashed in a second thread while the file is decoded
        try:
            scan, feed = _read(path, buf, collector, background)
        except _FallbackError as why:
            log.debug("%s: fast MCAP path not used (%s); the mcap library reads the file", path, why)
            return None
        except Exception as err:  # the mcap library raises many types on damaged summaries
            log.debug(
                "%s: fast MCAP path not used (%s: %s); the mcap library reads the file",
                path,
                type(err).__name__,
                err,
            )
            return None
        feed()
        sha256 = digest.result()
    return FastScan(scan=scan, sha256=sha256)


def _plan_for(
    channel: Any, schema: Any, cache: dict[int, Plan | None], sections: dict[tuple[str, str], dict[str, Any]]
) -> Plan | None:
    if schema is None:
        return None
    if schema.id in cache:
        return cache[schema.id]
    plan = None
    if channel.message_encoding == "cdr" and schema.encoding == "ros2msg" and bulk_decodable(schema.name):
        try:
            types = types_from_msg(schema.data.decode(), schema.name, sections)
            plan = compile_plan(types, schema.name, "cdr", keep_strings=kept_strings(schema.name))
        except UnsupportedLayoutError as why:
            log.debug("%s: not bulk-decodable (%s); the library decodes it", schema.name, why)
        except Exception as err:  # rosbags' parser on a schema it cannot read
            log.debug("%s: schema not parsed by rosbags (%s); the library decodes it", schema.name, err)
    cache[schema.id] = plan
    return plan


def _read(
    path: Path, buf: np.ndarray, collector: RosCollector, background: ThreadPoolExecutor
) -> tuple[McapScan, Any]:
    from mcap.reader import SeekingReader

    size = int(buf.size)
    with path.open("rb") as fh:  # the library seeks to the header and the summary only
        reader = SeekingReader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
    if summary is None or summary.statistics is None:
        raise _FallbackError("no summary or statistics")
    if summary.statistics.message_count and not summary.chunk_indexes:
        raise _FallbackError("messages outside chunks")
    channels = summary.channels
    schemas = summary.schemas
    wanted: dict[int, tuple[str, str]] = {}
    msgtypes: dict[int, str] = {}
    for cid, ch in channels.items():
        sc = schemas.get(ch.schema_id)
        msgtypes[cid] = sc.name if sc is not None and sc.name else ch.message_encoding
        if collector.wants(ch.topic, msgtypes[cid]):
            wanted[cid] = (ch.topic, msgtypes[cid])
    plans: dict[int, Plan | None] = {}
    bulks: dict[tuple[str, str], Bulk | None] = {}  # None: this key is decoded by the library
    plan_of: dict[tuple[str, str], Plan | None] = {}
    sections: dict[tuple[str, str], dict[str, Any]] = {}
    for cid, key in wanted.items():
        plan = _plan_for(channels[cid], schemas.get(channels[cid].schema_id), plans, sections)
        if key in plan_of and plan_of[key] != plan:
            plan = None
        plan_of[key] = plan
    for key, plan in plan_of.items():
        bulks[key] = Bulk(topic=key[0], msgtype=key[1], plan=plan) if plan is not None else None
    slow: dict[tuple[str, str], list[tuple[int, bytes]]] = {k: [] for k, b in bulks.items() if b is None}
    counted: dict[int, list[np.ndarray]] = {}
    decoded: dict[tuple[str, str], list[tuple[Decoded, np.ndarray]]] = {}
    found: list[tuple[str, Any]] = []
    # CRC-32s computed in the background thread: (job, expected value, what a mismatch means)
    crcs: list[tuple[Future[int], int, str]] = []
    _top_level(buf, size, found, background, crcs)
    if any(ci.compression for ci in summary.chunk_indexes):
        _check_crcs(crcs)  # the data-section CRC guards decompression: checked before any chunk is
    n_total = 0
    pending: dict[tuple[str, str], list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    waiting: dict[tuple[str, str], int] = {}
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        chunk, at = _chunk_bytes(buf, ci, size, background, crcs)
        cids, offsets = _message_index(buf, ci, size)
        if offsets.size == 0:
            continue
        order = np.argsort(offsets, kind="stable")
        cids, offsets = cids[order], offsets[order]
        m = int(chunk.size)
        if int(offsets.max()) + 31 > m:
            raise _FallbackError("a message index points past its chunk")
        if not bool((chunk[offsets] == _OP_MESSAGE).all()):
            raise _FallbackError("a message index does not point at a message")
        rec_len = _gather(chunk, offsets + 1, "<u8").astype(np.int64)
        if bool((rec_len < 22).any()) or bool((offsets + 9 + rec_len > m).any()):
            raise _FallbackError("a message record length is damaged")
        if not bool((_gather(chunk, offsets + 9, "<u2").astype(np.int64) == cids).all()):
            raise _FallbackError("a message's channel disagrees with its index")
        _check_tiling(chunk, offsets, rec_len, found)
        log_ns = _gather(chunk, offsets + 15, "<u8").astype(np.int64)
        data_start = offsets + 31
        data_len = rec_len - 22
        n_total += int(offsets.size)
        for cid, sel in _by_channel(cids):
            if cid not in channels:
                continue  # the reference walk skips messages of unknown channels
            want = wanted.get(cid)
            if want is None:
                counted.setdefault(cid, []).append(log_ns[sel])
                continue
            key = want
            bulk = bulks[key]
            if bulk is not None and at >= 0:
                # an uncompressed chunk: its messages are decoded where they lie in the mapped file, a few
                # chunks at a time (the bytes are still in cache, and small topics are decoded in one go)
                pending.setdefault(key, []).append((data_start[sel] + at, data_len[sel], log_ns[sel]))
                waiting[key] = waiting.get(key, 0) + int(data_start[sel].size)
                if waiting[key] >= _DECODE_BATCH:
                    _flush(bulk.plan, key, buf, pending, waiting, decoded)
            elif bulk is not None:
                _flush(bulk.plan, key, buf, pending, waiting, decoded)  # keep the messages in order
                # decoded where the chunk lies (in cache after its CRC): only the wanted fields' bytes are read
                dec = decode(bulk.plan, chunk, data_start[sel], data_len[sel])
                if dec is None:
                    raise _FallbackError(f"a message of {key[0]} is not clean for the bulk decoder")
                decoded.setdefault(key, []).append((dec, log_ns[sel]))
            else:
                mv = chunk.data
                for s, ln, t in zip(
                    data_start[sel].tolist(), data_len[sel].tolist(), log_ns[sel].tolist(), strict=True
                ):
                    slow[key].append((t, bytes(mv[s : s + ln])))
    for key in list(pending):
        b = bulks[key]
        assert b is not None
        _flush(b.plan, key, buf, pending, waiting, decoded)
    _check_crcs(crcs)
    _check_definitions(found, summary)
    if n_total != int(summary.statistics.message_count):
        raise _FallbackError(
            f"{n_total} indexed messages, the statistics count {summary.statistics.message_count}"
        )

    scan = McapScan(
        file_bytes=size, good_bytes=size, complete=True, profile=header.profile, library=header.library
    )

    def feed() -> None:
        for cid, parts in counted.items():
            collector.add_counted(channels[cid].topic, msgtypes[cid], np.concatenate(parts))
        factories: list[Any] = []
        decoders: dict[int, Any] = {}
        key_channel = {key: cid for cid, key in wanted.items()}
        for key, bulk in bulks.items():
            if bulk is not None:
                pieces = decoded.get(key, [])
                if pieces:
                    stamps, fields = concat_decoded([d for d, _t in pieces])
                    collector.add_columns(
                        key[0], key[1], np.concatenate([t for _d, t in pieces]), stamps, fields
                    )
                continue
            ch = channels[key_channel[key]]
            log.debug("%s: %s (%s) is decoded by the library", path.name, key[0], key[1])
            if slow.get(key) and not factories:
                factories = decoder_factories()
            for t, data in slow.get(key, []):
                _add(collector, scan, ch, schemas.get(ch.schema_id), _Msg(t, data), factories, decoders)

    return scan, feed


def _flush(
    plan: Plan,
    key: tuple[str, str],
    buf: np.ndarray,
    pending: dict[tuple[str, str], list[tuple[np.ndarray, np.ndarray, np.ndarray]]],
    waiting: dict[tuple[str, str], int],
    decoded: dict[tuple[str, str], list[tuple[Decoded, np.ndarray]]],
) -> None:
    """Decode the messages of ``key`` waiting in uncompressed chunks (positions in the mapped file)."""
    parts = pending.pop(key, None)
    waiting.pop(key, None)
    if not parts:
        return
    starts, lengths, times = (np.concatenate(x) for x in zip(*parts, strict=True))
    dec = decode(plan, buf, starts, lengths)
    if dec is None:
        raise _FallbackError(f"a message of {key[0]} is not clean for the bulk decoder")
    decoded.setdefault(key, []).append((dec, times))


def _by_channel(cids: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """(channel id, positions in ``cids``) per channel, ascending; positions keep their order."""
    grp = np.argsort(cids, kind="stable")
    ordered = cids[grp]
    cuts = np.flatnonzero(ordered[1:] != ordered[:-1]) + 1
    return [(int(cids[p[0]]), p) for p in np.split(grp, cuts)]


@dataclass(frozen=True, slots=True)
class _Msg:
    log_time: int
    data: bytes


def _check_crcs(crcs: list[tuple[Future[int], int, str]]) -> None:
    """Wait for the CRC-32 jobs submitted so far; a mismatch is a fallback to the reference walk."""
    for job, expected, what in crcs:
        if job.result() != expected:
            raise _FallbackError(what)
    crcs.clear()


def _chunk_bytes(
    buf: np.ndarray,
    ci: Any,
    size: int,
    background: ThreadPoolExecutor,
    crcs: list[tuple[Future[int], int, str]],
) -> tuple[np.ndarray, int]:
    """The decompressed records of one chunk, checked against its index.

    An uncompressed chunk's CRC is computed in ``background`` and appended to
    ``crcs`` (checked before anything is fed); a decompressed one's is checked here.

    Returns
    -------
    records : numpy.ndarray
        The chunk's records (a view of ``buf`` when the chunk is uncompressed).
    at : int
        Where ``records`` starts in ``buf`` when it is such a view, else -1.
    """
    start = int(ci.chunk_start_offset)
    if start + 9 + 8 * 3 + 4 + 4 > size or int(buf[start]) != _OP_CHUNK:
        raise _FallbackError("a chunk index does not point at a chunk")
    rec_len = _u(buf, start + 1, 8)
    if 9 + rec_len != int(ci.chunk_length) or start + 9 + rec_len > size:
        raise _FallbackError("a chunk's length disagrees with its index")
    p = start + 9
    usize = _u(buf, p + 16, 8)
    ucrc = _u(buf, p + 24, 4)
    if usize > MAX_CHUNK_BYTES:
        raise _FallbackError("a chunk claims an impossible size")
    clen = _u(buf, p + 28, 4)
    if p + 32 + clen + 8 > start + 9 + rec_len:
        raise _FallbackError("a chunk's header is damaged")
    compression = buf[p + 32 : p + 32 + clen].tobytes().decode("utf-8", "replace")
    q = p + 32 + clen
    dlen = _u(buf, q, 8)
    if q + 8 + dlen != start + 9 + rec_len or compression != ci.compression:
        raise _FallbackError("a chunk's header disagrees with its index")
    data = buf[q + 8 : q + 8 + dlen].data
    try:
        if compression == "zstd":
            import zstandard

            raw = zstandard.decompress(data, usize)
        elif compression == "lz4":
            import lz4.frame

            raw = lz4.frame.decompress(data)
        elif compression == "":
            plain = buf[q + 8 : q + 8 + dlen]
            if plain.size != usize:
                raise _FallbackError("an uncompressed chunk's size does not match")
            if ucrc:
                crcs.append(
                    (
                        background.submit(zlib.crc32, plain.data),
                        ucrc,
                        "an uncompressed chunk's CRC does not match",
                    )
                )
            return plain, q + 8
        else:
            raise _FallbackError(f"chunk compression {compression!r}")
    except _FallbackError:
        raise
    except Exception as err:  # zstandard / lz4 errors on damaged data
        raise _FallbackError(f"a chunk does not decompress ({err})") from err
    out = np.frombuffer(raw, dtype=np.uint8)
    if out.size != usize:
        raise _FallbackError("a chunk's size disagrees with its header")
    if ucrc and zlib.crc32(raw) != ucrc:
        raise _FallbackError("a chunk's CRC does not match")
    return out, -1


def _message_index(buf: np.ndarray, ci: Any, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(channel id, offset in the chunk) of every message the chunk's message indexes list."""
    cids, offs = [], []
    for cid, pos in ci.message_index_offsets.items():
        pos = int(pos)
        if pos + 15 > size or int(buf[pos]) != _OP_MESSAGE_INDEX:
            raise _FallbackError("a message index offset is damaged")
        rec_len = _u(buf, pos + 1, 8)
        if _u(buf, pos + 9, 2) != cid:
            raise _FallbackError("a message index names another channel")
        n_bytes = _u(buf, pos + 11, 4)
        if n_bytes % 16 or 6 + n_bytes != rec_len or pos + 15 + n_bytes > size:
            raise _FallbackError("a message index record is damaged")
        pairs = buf[pos + 15 : pos + 15 + n_bytes].view("<u8").reshape(-1, 2)
        offs.append(pairs[:, 1].astype(np.int64))
        cids.append(np.full(len(pairs), cid, dtype=np.int64))
    if not offs:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(cids), np.concatenate(offs)


def _definition(op: int, content: bytes) -> tuple[str, Any]:
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Schema

    stream = ReadDataStream(io.BytesIO(content))
    if op == _OP_SCHEMA:
        return "schema", Schema.read(stream)
    return "channel", Channel.read(stream)


def _check_definitions(found: list[tuple[str, Any]], summary: Any) -> None:
    """Schemas and channels of the data section must be the summary's (a reader walking the data uses those)."""
    for kind, rec in found:
        table = summary.schemas if kind == "schema" else summary.channels
        if table.get(rec.id) != rec:
            raise _FallbackError(f"the summary's {kind} {rec.id} differs from the data section's")


def _top_level(
    buf: np.ndarray,
    size: int,
    found: list[tuple[str, Any]],
    background: ThreadPoolExecutor,
    crcs: list[tuple[Future[int], int, str]],
) -> None:
    """Walk the data section's top-level records (chunks, indexes, definitions) up to DataEnd.

    The DataEnd CRC is computed in ``background`` and appended to ``crcs``.
    """
    pos = 8
    while pos + 9 <= size:
        op = int(buf[pos])
        length = _u(buf, pos + 1, 8)
        if op == 0x0F:  # DataEnd: its CRC covers every byte before it, as the reference walk checks
            crc = _u(buf, pos + 9, 4) if length >= 4 and pos + 13 <= size else 0
            if crc:
                crcs.append(
                    (
                        background.submit(zlib.crc32, buf[:pos].data),
                        crc,
                        "the data-section CRC does not match",
                    )
                )
            return
        if pos + 9 + length > size:
            raise _FallbackError("a data-section record runs past the end of the file")
        if op in (_OP_SCHEMA, _OP_CHANNEL):
            found.append(_definition(op, buf[pos + 9 : pos + 9 + length].tobytes()))
        elif op == _OP_MESSAGE:
            raise _FallbackError("a message outside chunks")
        pos += 9 + length
    raise _FallbackError("no DataEnd record")


def _check_tiling(
    chunk: np.ndarray, offsets: np.ndarray, rec_len: np.ndarray, found: list[tuple[str, Any]]
) -> None:
    """The message records and the records between them cover the chunk exactly, as a sequential walk reads it."""
    ends = offsets + 9 + rec_len
    starts_next = np.append(offsets[1:], chunk.size)
    gaps = np.nonzero(ends != starts_next)[0].tolist()
    spans = [(0, int(offsets[0]))] if int(offsets[0]) else []
    spans += [(int(ends[i]), int(starts_next[i])) for i in gaps]
    for a, b in spans:
        pos = a
        while pos < b:
            if pos + 9 > b:
                raise _FallbackError("a chunk holds a record the index does not describe")
            op = int(chunk[pos])
            length = _u(chunk, pos + 1, 8)
            if op == _OP_MESSAGE:
                raise _FallbackError("a chunk holds a message its index does not list")
            if pos + 9 + length > b:
                raise _FallbackError("the records of a chunk overlap")
            if op in (_OP_SCHEMA, _OP_CHANNEL):
                found.append(_definition(op, chunk[pos + 9 : pos + 9 + length].tobytes()))
            pos += 9 + length
        if pos != b:
            raise _FallbackError("the records of a chunk overlap")
