"""Fast ROS 1 bag path: rosbags reads the bag's records, numpy decodes the wanted connections.

``rosbags.rosbag1.Reader`` parses the bag header, the connection records
(topics, types, message definitions) and the chunk infos and chunk headers;
its index-data step is replaced by a numpy one (one array per connection and
chunk instead of a Python tuple per message). Each chunk is then
decompressed once with rosbags' decompressor; the message data records the
index points at are checked (header layout, op, connection and time equal to
the index, as rosbags asserts) and the messages of the wanted connections are
copied out per topic and decoded with :mod:`.cdr` (ROS 1 serialisation). The
type store is built the way ``rosbags.highlevel.AnyReader`` builds it, so a
topic the bulk decoder does not handle is deserialised by rosbags exactly
as the reference reader does.

The whole bag falls back to the reference reader when rosbags cannot open
it, a message record does not match the index, or a digest check fails.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..base import describe_error
from ..ros_common import RosCollector
from ._gather import byte_rows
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

__all__ = ["FastBag", "read_bag1_fast"]

log = logging.getLogger(__name__)

#: Messages of one connection in uncompressed chunks decoded together.
_DECODE_BATCH = 8192
_INDEX_DTYPE = np.dtype([("sec", "<u4"), ("nsec", "<u4"), ("offset", "<u4")])


class _FallbackError(Exception):
    """The fast path cannot read this bag: the reference reader reads it."""


@dataclass(frozen=True, slots=True)
class FastBag:
    """Result of the fast ROS 1 path.

    Attributes
    ----------
    sha256 : str
        SHA-256 of the bag, computed on the bytes read.
    """

    sha256: str


def _reader_class() -> Any:
    from rosbags.rosbag1 import Reader

    class _NumpyIndexReader(Reader):
        """rosbags' bag reader whose index data are kept as numpy arrays."""

        np_index: list[tuple[int, int, np.ndarray]]

        def read_index_data(self, pos: int, indexes: dict[int, list[Any]]) -> None:
            bio = self.bio
            assert bio is not None
            hlen = int.from_bytes(bio.read(4), "little")
            head = bio.read(hlen)
            fields: dict[str, bytes] = {}
            i = 0
            while i + 4 <= len(head):
                n = int.from_bytes(head[i : i + 4], "little")
                name, _, value = head[i + 4 : i + 4 + n].partition(b"=")
                fields[name.decode("ascii", "replace")] = value
                i += 4 + n
            if fields.get("op") != b"\x04" or int.from_bytes(fields.get("ver", b""), "little") != 1:
                raise _FallbackError("an index data record is damaged or of another version")
            conn = int.from_bytes(fields["conn"], "little")
            count = int.from_bytes(fields["count"], "little")
            size = int.from_bytes(bio.read(4), "little")
            if size != 12 * count:
                raise _FallbackError("an index data record's size disagrees with its count")
            data = bio.read(size)
            if len(data) != size:
                raise _FallbackError("the bag is cut inside its index")
            if not hasattr(self, "np_index"):
                self.np_index = []
            self.np_index.append((pos, conn, np.frombuffer(data, dtype=_INDEX_DTYPE)))

    return _NumpyIndexReader


def _typestore(connections: list[Any]) -> Any:
    """The type store ``AnyReader`` would build for these connections (same registrations, same checks).

    Built once per process for each distinct set of connection definitions
    (:func:`_typestore_of`): bags recorded by one system carry the same ones.
    """
    return _typestore_of(tuple((c.msgtype, c.msgdef.data, c.digest) for c in connections))


@functools.lru_cache(maxsize=16)
def _typestore_of(definitions: tuple[tuple[str, str, str], ...]) -> Any:
    """The type store of ``(msgtype, definition text, digest)`` per connection, in connection order.

    Cached (bounded, keyed on the definitions' text, an immutable value):
    building one parses every definition and generates and executes the
    Python code of every type (about 10 ms for a dozen types), and rosbags
    generates each type's deserialiser on first use. The store is only read
    after it is built (its fields for the bulk layouts, its deserialisers for
    the topics rosbags decodes); what rosbags memoises in it is a function of
    the definitions alone. A digest mismatch raises each time (exceptions are
    not cached).
    """
    from rosbags.typesys import Stores, get_typestore

    typs: dict[str, Any] = {}
    digests: dict[str, str] = {}
    sections: dict[tuple[str, str], dict[str, Any]] = {}
    for msgtype, text, digest in definitions:
        typs.update(types_from_msg(text, msgtype, sections))
        if digest:
            digests[msgtype] = digest
    store = get_typestore(Stores.EMPTY)
    store.register(typs)
    for msgtype, digest in digests.items():
        if store.generate_msgdef(msgtype)[1] != digest:
            raise _FallbackError(f"message type {msgtype} hash mismatch")
    return store


def read_bag1_fast(path: Path, collector: RosCollector) -> FastBag | None:
    """Read a ROS 1 bag with the fast path, feeding ``collector``.

    Returns
    -------
    FastBag or None
        None when the bag must be read by the reference reader (nothing has
        been fed to ``collector`` then).
    """
    try:
        with mapped_file(path) as buf, alongside() as background:
            digest = background.submit(sha256_of, buf)  # hashed in a second thread while the bag is walked
            feed = _read(path, buf, collector)
            sha256 = digest.result()
    except _FallbackError as why:
        log.debug("%s: fast ROS 1 path not used (%s); rosbags reads the bag", path, why)
        return None
    except Exception as err:  # rosbags raises several unrelated types for damaged bags
        log.debug(
            "%s: fast ROS 1 path not used (%s: %s); rosbags reads the bag", path, type(err).__name__, err
        )
        return None
    feed()
    return FastBag(sha256=sha256)


def _read(path: Path, buf: np.ndarray, collector: RosCollector) -> Any:
    reader = _reader_class()(path)
    reader.open()
    try:
        connections = list(reader.connections)
        chunks = dict(reader.chunks)
        np_index: list[tuple[int, int, np.ndarray]] = getattr(reader, "np_index", [])
    finally:
        reader.close()
    if not connections:
        raise _FallbackError("no connections")
    if any(c.msgdef.data == "" for c in connections):
        raise _FallbackError("a connection without a message definition")
    store = _typestore(connections)
    conn_by_id = {c.id: c for c in connections}
    # index arrays per connection, in chunk order (as rosbags reads them)
    per_conn: dict[int, list[tuple[int, np.ndarray]]] = {}
    for pos, conn, arr in np_index:
        if conn not in conn_by_id:
            raise _FallbackError(f"index data of unknown connection {conn}")
        per_conn.setdefault(conn, []).append((pos, arr))
    plans: dict[tuple[str, str], Plan | None] = {}
    for c in connections:
        key = (c.topic, c.msgtype)
        if key in plans or not collector.wants(*key):
            continue
        plan = None
        if bulk_decodable(c.msgtype):
            try:
                plan = compile_plan(store.fielddefs, c.msgtype, "ros1", keep_strings=kept_strings(c.msgtype))
            except UnsupportedLayoutError as why:
                log.debug("%s: %s not bulk-decodable (%s); rosbags decodes it", path.name, c.msgtype, why)
        plans[key] = plan
    order_chunks = _chunks_in_order(per_conn)
    slow: set[tuple[str, str]] = {key for key, plan in plans.items() if plan is None}
    while True:
        try:
            decoded, located = _walk_chunks(buf, chunks, order_chunks, conn_by_id, plans, slow)
        except _UncleanError as why:
            # a message of this topic is not clean for the bulk decoder: rosbags decodes it, from the start
            log.debug(
                "%s: %s (%s) is not clean for the bulk decoder; rosbags decodes it", path.name, *why.key
            )
            slow.add(why.key)
            continue
        break

    def feed() -> None:
        # one key (topic, type) may be published by several connections: rosbags merges them by time
        keys: dict[tuple[str, str], list[int]] = {}
        for c in connections:
            keys.setdefault((c.topic, c.msgtype), []).append(c.id)
        for key, ids in keys.items():
            if key in plans and key not in slow:
                _feed_decoded(collector, key, [decoded.get(cid, []) for cid in ids])
                continue
            pieces = [p for cid in ids for p in located.get(cid, [])]
            if not pieces:
                continue
            # per connection: stable sort by time (rosbags sorts each connection's index); then merge
            bufs, times = [], []
            for cid in ids:
                cp = located.get(cid, [])
                if not cp:
                    continue
                b = np.concatenate([p[0] for p in cp])
                ln = np.concatenate([p[1] for p in cp])
                t = np.concatenate([p[2] for p in cp])
                order = np.argsort(t, kind="stable")
                st = np.cumsum(ln) - ln
                bufs.append((b, st[order], ln[order], bool((order == np.arange(order.size)).all())))
                times.append(t[order])
            t_all = np.concatenate(times)
            if key not in plans:
                # rosbags yields a topic's connections merged by time
                collector.add_counted(key[0], key[1], np.sort(t_all, kind="stable"))
                continue
            if len(bufs) == 1 and bufs[0][3]:
                # one connection, already in time order: its bytes as they are
                b, _st, ln, _same = bufs[0]
                final = Bulk(topic=key[0], msgtype=key[1], plan=_EMPTY)
                final.parts, final.lengths, final.log_ns = [b], [ln], [t_all]
            else:
                merged = Bulk(topic=key[0], msgtype=key[1], plan=_EMPTY)
                for (b, st, ln, _same), t in zip(bufs, times, strict=True):
                    merged.extend(b, st, ln, t)
                order = np.argsort(t_all, kind="stable")
                mbuf, mst, mln = merged.messages()
                final = Bulk(topic=key[0], msgtype=key[1], plan=_EMPTY)
                final.extend(mbuf, mst[order], mln[order], t_all[order])
            log.debug("%s: %s (%s) is decoded by rosbags", path.name, key[0], key[1])
            _library(collector, store, key, final)

    return feed


class _UncleanError(Exception):
    """A message of ``key`` is not clean for the bulk decoder."""

    def __init__(self, key: tuple[str, str]) -> None:
        super().__init__(key)
        self.key = key


def _chunks_in_order(
    per_conn: dict[int, list[tuple[int, np.ndarray]]],
) -> list[tuple[int, list[tuple[int, np.ndarray]]]]:
    by_chunk: dict[int, list[tuple[int, np.ndarray]]] = {}
    for conn, items in per_conn.items():
        for pos, arr in items:
            by_chunk.setdefault(pos, []).append((conn, arr))
    return [(pos, by_chunk[pos]) for pos in sorted(by_chunk)]


def _walk_chunks(
    buf: np.ndarray,
    chunks: dict[int, Any],
    order: list[tuple[int, list[tuple[int, np.ndarray]]]],
    conn_by_id: dict[int, Any],
    plans: dict[tuple[str, str], Plan | None],
    slow: set[tuple[str, str]],
) -> tuple[
    dict[int, list[tuple[Decoded, np.ndarray]]], dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]
]:
    """Each chunk once, in file order: messages located and checked; bulk topics decoded where they lie.

    Returns
    -------
    decoded : dict
        Per connection of a bulk-decoded topic: (decoded messages, log times) per chunk.
    located : dict
        Per connection of any other topic: (message bytes back to back, lengths, log times) per
        chunk (no bytes for a topic that is only counted).

    Raises
    ------
    _UncleanError
        A message of a bulk-decoded topic is not clean (the caller hands that topic to rosbags).
    """
    from rosbags.rosbag1.reader import Compression, decompressors

    plain = decompressors[Compression.NONE.value]
    decoded: dict[int, list[tuple[Decoded, np.ndarray]]] = {}
    located: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    # messages of uncompressed chunks, by connection, waiting to be decoded where they lie in ``buf``
    pending: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}

    def flush(conn: int) -> None:
        parts = pending.pop(conn, None)
        if parts:
            s, n, t = (np.concatenate(x) for x in zip(*parts, strict=True))
            key = (conn_by_id[conn].topic, conn_by_id[conn].msgtype)
            plan = plans[key]
            assert plan is not None
            decoded.setdefault(conn, []).append((_decode_or_raise(plan, key, buf, s, n), t))

    for pos, entries in order:
        ch = chunks[pos]
        raw = buf[ch.datapos : ch.datapos + ch.datasize]
        if raw.size != ch.datasize:
            raise _FallbackError("the bag is cut inside a chunk")
        if ch.decompressor is plain:
            data = raw  # an uncompressed chunk: its bytes where they are mapped
        else:
            try:
                data = np.frombuffer(ch.decompressor(raw.tobytes()), dtype=np.uint8)
            except Exception as err:  # bz2 / lz4 errors on damaged data
                raise _FallbackError(f"a chunk does not decompress ({err})") from err
        for conn, arr in entries:
            times = arr["sec"].astype(np.int64) * 1_000_000_000 + arr["nsec"].astype(np.int64)
            offs = arr["offset"].astype(np.int64)
            starts, lengths = _locate(data, offs, conn, arr)
            key = (conn_by_id[conn].topic, conn_by_id[conn].msgtype)
            plan = plans.get(key)
            if plan is not None and key not in slow and data is raw:
                # several chunks per decode: positions in the mapped file
                pending.setdefault(conn, []).append((starts + ch.datapos, lengths, times))
                if sum(int(p[0].size) for p in pending[conn]) >= _DECODE_BATCH:
                    flush(conn)
            elif plan is not None and key not in slow:
                flush(conn)  # keep the connection's messages in order
                decoded.setdefault(conn, []).append(
                    (_decode_or_raise(plan, key, data, starts, lengths), times)
                )
            elif key in plans:
                part = Bulk(topic=key[0], msgtype=key[1], plan=_EMPTY)
                part.extend(data, starts, lengths, times)
                located.setdefault(conn, []).append(
                    (part.parts[0] if part.parts else np.zeros(0, np.uint8), part.lengths[0], times)
                )
            else:
                located.setdefault(conn, []).append((np.zeros(0, np.uint8), lengths, times))
    for conn in list(pending):
        flush(conn)
    return decoded, located


def _decode_or_raise(
    plan: Plan, key: tuple[str, str], buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray
) -> Decoded:
    try:
        dec = decode(plan, buf, starts, lengths)
    except (IndexError, ValueError) as err:  # a layout check missed: rosbags decides
        log.debug("%s (%s): bulk decoding failed (%s)", key[0], key[1], err)
        dec = None
    if dec is None:
        raise _UncleanError(key)
    return dec


def _feed_decoded(
    collector: RosCollector, key: tuple[str, str], per_conn: list[list[tuple[Decoded, np.ndarray]]]
) -> None:
    """Hand a bulk-decoded topic to ``collector`` in rosbags' order.

    Each connection's messages are sorted by log time (stable: rosbags sorts
    each connection's index), then the connections are merged by time (stable).
    """
    pieces: list[Decoded] = []
    perms: list[np.ndarray] = []
    t_sorted: list[np.ndarray] = []
    n = 0
    for cp in per_conn:
        if not cp:
            continue
        t = np.concatenate([tt for _d, tt in cp])
        o = np.argsort(t, kind="stable")
        perms.append(o + n)
        t_sorted.append(t[o])
        pieces.extend(d for d, _tt in cp)
        n += int(t.size)
    if not pieces:
        return
    perm = np.concatenate(perms)
    t_all = np.concatenate(t_sorted)
    if len(perms) > 1:
        o = np.argsort(t_all, kind="stable")
        perm, t_all = perm[o], t_all[o]
    stamps, fields = concat_decoded(pieces)
    if not bool((perm == np.arange(n)).all()):
        stamps = stamps[perm]
        fields = {k: v[perm] for k, v in fields.items()}
    collector.add_columns(key[0], key[1], t_all, stamps, fields)


_EMPTY = Plan(typename="", wire="ros1", ops=())


def _library(collector: RosCollector, store: Any, key: tuple[str, str], bulk: Bulk) -> None:
    """Decode a topic message by message with rosbags, as the reference walk does."""
    from rosbags.highlevel.anyreader import AnyReaderError
    from rosbags.serde import SerdeError

    topic, msgtype = key
    broken = ""
    ok = 0
    for t, raw in bulk.raw():
        if broken:
            collector.failed(topic, msgtype, t, broken)
            continue
        try:
            try:
                msg = store.deserialize_ros1(raw, msgtype)
            except SerdeError as err:
                raise AnyReaderError(*err.args) from None
        except Exception as err:  # unknown type or damaged message
            collector.failed(topic, msgtype, t, err)
            if not ok:
                broken = describe_error(err)
            continue
        ok += 1
        collector.add(topic, msgtype, t, msg)


def _locate(data: np.ndarray, offs: np.ndarray, conn: int, arr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and length of each message's data in a decompressed chunk, checked against the index."""
    m = int(data.size)
    if offs.size == 0:
        return offs, offs
    if int(offs.max()) + 4 > m:
        raise _FallbackError("an index offset points past its chunk")
    hlen = _u32(data, offs)
    if bool((offs + 4 + hlen + 4 > m).any()):
        raise _FallbackError("a message header runs past its chunk")
    first = int(offs[0])
    h0 = int(hlen[0])
    if not bool((hlen == h0).all()):
        raise _FallbackError("message headers of one connection differ in layout")
    head = data[first + 4 : first + 4 + h0].tobytes()
    layout: dict[str, tuple[int, int]] = {}
    const = np.zeros(h0, dtype=bool)
    i = 0
    while i + 4 <= h0:
        n = int.from_bytes(head[i : i + 4], "little")
        name, eq, _ = head[i + 4 : i + 4 + n].partition(b"=")
        if not eq or i + 4 + n > h0:
            raise _FallbackError("a message header is damaged")
        const[i : i + 4 + len(name) + 1] = True
        layout[name.decode("ascii", "replace")] = (i + 4 + len(name) + 1, n - len(name) - 1)
        i += 4 + n
    if i != h0 or set(layout) - {"op", "conn", "time"} or layout.get("op", (0, 0))[1] != 1:
        raise _FallbackError("a message header has an unexpected layout")
    if layout.get("conn", (0, 0))[1] != 4 or layout.get("time", (0, 0))[1] != 8:
        raise _FallbackError("a message header has an unexpected layout")
    hdr = byte_rows(data, offs + 4, h0)
    if not bool((hdr[:, const] == np.frombuffer(head, np.uint8)[const]).all()):
        raise _FallbackError("a message header differs from the others")
    op = hdr[:, layout["op"][0]]
    c_at = layout["conn"][0]
    t_at = layout["time"][0]
    conns = np.ascontiguousarray(hdr[:, c_at : c_at + 4]).view("<u4")[:, 0]
    tt = np.ascontiguousarray(hdr[:, t_at : t_at + 8]).view("<u4")
    if not (bool((op == 2).all()) and bool((conns == conn).all())):
        raise _FallbackError("an index entry does not point at a message of its connection")
    if not (bool((tt[:, 0] == arr["sec"]).all()) and bool((tt[:, 1] == arr["nsec"]).all())):
        raise _FallbackError("a message's time disagrees with the index")
    dlen = _u32(data, offs + 4 + hlen)
    starts = offs + 8 + hlen
    if bool((starts + dlen > m).any()):
        raise _FallbackError("a message runs past its chunk")
    return starts, dlen


def _u32(buf: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return gather(buf, pos, np.dtype("<u4")).astype(np.int64)
