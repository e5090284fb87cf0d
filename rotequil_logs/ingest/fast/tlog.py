"""MAVLink telemetry log (``.tlog``) fast path: numpy frames and decodes the packets in bulk.

pymavlink stays the reference for what a message is: its ``ardupilotmega``
dialect classes give each message id's struct format, wire order
(``orders``), array lengths, payload size and CRC extra. numpy then

1. finds the records: every offset whose byte 8 later is a MAVLink marker
   (``fe``/``fd``) is a candidate, its length gives the next record's offset,
   and pointer doubling keeps the chain that starts at byte 0;
2. checks every packet's X.25 CRC (with the message's CRC extra), all packets
   of one length at once, two bytes per table lookup;
3. decodes each message id's payloads at once with a structured dtype, the
   truncated MAVLink 2 payloads padded back with zeros (as pymavlink does).

The few messages whose text or whole object the adapter needs (``HEARTBEAT``,
``PARAM_VALUE``, ``STATUSTEXT``) are also decoded one by one by pymavlink.
Whenever the file is not a clean chain of records from the first byte to the
last, a CRC fails, a message id is unknown to the dialect, or a time stamp is
after 2100, :func:`read_fast` returns None and the adapter reads the whole
file with pymavlink (said in debug output), so damaged files get the
reference reader's warnings word for word.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import re
from collections.abc import Callable, Collection
from pathlib import Path
from typing import Any

import numpy as np

from ...streams import FlightLog, TopicInfo
from ..base import non_decreasing, ordered_mask
from ..dataflash import derive_tables
from ..mapping import TopicTable, apply_mapping, load_mapping, split_instances
from ..tlog import (
    _MAV_AUTOPILOT_INVALID,
    _MAV_COMP_ID_GIMBAL,
    _MAV_TYPE_NOT_VEHICLE,
    _MAX_STAMP_US,
    _MIN_STAMP_US,
    _choose_vehicle,
    _flight_log,
    _Record,
    _split_arrays,
)
from . import _compiled
from ._gather import byte_rows

__all__ = ["read_fast"]

log = logging.getLogger(__name__)

_MAX_RECORD = 8 + 10 + 255 + 2 + 13
_NO_DROP_NOTE = ("HEARTBEAT", "PARAM_VALUE", "STATUSTEXT", "COMMAND_ACK", "TIMESYNC")
_STRUCT_TO_NP = {
    "b": "i1",
    "B": "u1",
    "h": "<i2",
    "H": "<u2",
    "i": "<i4",
    "I": "<u4",
    "q": "<i8",
    "Q": "<u8",
    "f": "<f4",
    "d": "<f8",
}
_FMT_ITEM = re.compile(r"(\d*)([a-zA-Z?])")


def _x25_table() -> np.ndarray:
    table = np.zeros(256, dtype=np.uint16)
    for b in range(256):
        crc = 0xFFFF
        tmp = (b ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        step = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
        # step = (crc >> 8) ^ T[b ^ (crc & 0xff)]; with crc = 0xFFFF: T[b ^ 0xFF] = step ^ 0x00FF
        table[b ^ 0xFF] = step ^ 0x00FF
    return table


def _x25_pair_table(table: np.ndarray) -> np.ndarray:
    """The X.25 register after two bytes, by ``register ^ (first | second << 8)`` (65,536 entries).

    Two steps ``crc = (crc >> 8) ^ table[(crc ^ byte) & 0xFF]`` shift the whole
    16-bit register out, so their result depends only on the register XOR the
    two bytes as one little-endian word: one lookup per two bytes.
    """
    t = table.astype(np.intp)
    x = np.arange(1 << 16, dtype=np.intp)
    c = (x >> 8) ^ t[x & 0xFF]
    out: np.ndarray = (c >> 8) ^ t[c & 0xFF]
    return out


def _x25(rows: np.ndarray, extra: np.ndarray, table: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """X.25 CRC (pymavlink's ``x25crc``) of every row of ``rows`` followed by its ``extra`` byte.

    Two bytes at a time through ``pairs`` (:func:`_x25_pair_table`), the odd
    last byte and the extra byte one at a time through ``table``; in place,
    with two reused registers.
    """
    k, width = rows.shape
    crc = np.full(k, 0xFFFF, dtype=np.intp)
    x = np.empty(k, dtype=np.intp)
    n_pairs = width // 2
    if n_pairs:
        even = rows if width % 2 == 0 else np.ascontiguousarray(rows[:, : 2 * n_pairs])
        words = np.ascontiguousarray(even).view("<u2")
        for j in range(n_pairs):
            np.bitwise_xor(crc, words[:, j], out=x)
            np.take(pairs, x, out=crc)
    t = table.astype(np.intp)
    for col in ([rows[:, -1]] if width % 2 else []) + [extra]:
        np.bitwise_xor(crc, col, out=x)
        np.bitwise_and(x, 0xFF, out=x)
        np.take(t, x, out=x)
        np.right_shift(crc, 8, out=crc)
        np.bitwise_xor(crc, x, out=crc)
    return crc


def _crcs_match(
    padded: np.ndarray,
    starts: np.ndarray,
    lengths: np.ndarray,
    extra: np.ndarray,
    got: np.ndarray,
    windows: Callable[[np.ndarray, int], np.ndarray],
) -> bool:
    """True when every packet's X.25 CRC (of ``lengths`` bytes from ``starts``, then ``extra``) is ``got``.

    One pass over all the packets with the compiled loops; numpy computes
    all packets of one length at once otherwise (``windows(at, width)``: the
    ``width`` bytes at each offset ``at`` of ``padded``, as rows).
    """
    c = _compiled.speedups
    if c is not None:
        crc = np.empty(starts.size, dtype=np.uint16)
        c.x25(padded, starts.astype(np.int64), lengths.astype(np.int64), extra.astype(np.uint8), crc)
        return bool((crc == got).all())
    table = _x25_table()
    pair_table = _x25_pair_table(table)
    for ln in np.unique(lengths):
        sel = np.flatnonzero(lengths == ln)
        if not (_x25(windows(starts[sel], int(ln)), extra[sel], table, pair_table) == got[sel]).all():
            return False
    return True


def _chain(b: np.ndarray) -> np.ndarray | None:
    """Offsets of the records chained from byte 0 to the end of the file, or None if the chain breaks.

    One record after the other with the compiled loops (:mod:`._compiled`);
    :func:`_chain_numpy`, the reference, otherwise.
    """
    c = _compiled.speedups
    if c is None:
        return _chain_numpy(b)
    out = np.empty(b.size // 18 + 1, dtype=np.int64)
    k = c.tlog_chain(b, out)
    return None if k < 0 else out[:k].copy()


def _chain_numpy(b: np.ndarray) -> np.ndarray | None:
    """:func:`_chain` in numpy: candidate markers chained by pointer doubling."""
    n = b.size
    if n < 8 + 8:
        return None
    cand = np.flatnonzero((b[8:] == 0xFE) | (b[8:] == 0xFD))
    cand = cand[cand + 18 <= n]
    if cand.size == 0 or cand[0] != 0:
        return None
    v2 = b[cand + 8] == 0xFD
    plen = b[cand + 9].astype(np.int64)
    signed = v2 & ((b[cand + 10] & 1) == 1)
    nxt = cand + 8 + np.where(v2, 10, 6) + plen + 2 + 13 * signed
    c = cand.size
    end, dead = c, c + 1
    pos = np.searchsorted(cand, nxt)
    hit = pos < c
    hit[hit] = cand[pos[hit]] == nxt[hit]
    succ = np.where(hit, pos, np.where(nxt == n, end, dead))
    jump = np.concatenate([succ, [end, dead]])
    on = np.zeros(c + 2, dtype=bool)
    on[0] = True
    span = 1
    while span <= c:
        on[jump[on]] = True
        jump = jump[jump]
        span *= 2
    if on[dead] or not on[end]:
        return None
    return cand[on[:c]]


@dataclasses.dataclass(frozen=True, slots=True)
class _Layout:
    """How pymavlink turns one message type's payload into fields (mirrors its ``decode``)."""

    dtype: np.dtype[Any]
    numeric: tuple[tuple[str, tuple[int, ...], bool], ...]  # field, flat columns, is array


def _layout(msgtype: Any) -> _Layout | None:
    items = _FMT_ITEM.findall(str(msgtype.unpacker.format).lstrip("<"))
    names: list[tuple[str, Any] | tuple[str, Any, tuple[int, ...]]] = []
    flat: list[tuple[str, int, bool]] = []  # (dtype field, element, is bytes)
    for k, (count, code) in enumerate(items):
        num = int(count) if count else 1
        if code in ("s", "c"):
            names.append((f"f{k}", f"S{num}"))
            flat.append((f"f{k}", -1, True))
        elif code in _STRUCT_TO_NP:
            if num == 1:
                names.append((f"f{k}", _STRUCT_TO_NP[code]))
                flat.append((f"f{k}", -1, False))
            else:
                names.append((f"f{k}", _STRUCT_TO_NP[code], (num,)))
                flat.extend((f"f{k}", e, False) for e in range(num))
        else:
            return None
    dtype = np.dtype(names)
    if dtype.itemsize != int(msgtype.unpacker.size):
        return None
    order_map, len_map = list(msgtype.orders), list(msgtype.lengths)
    fields: list[tuple[int, ...] | None] = []  # flat columns per fieldname, None for bytes
    if sum(len_map) == len(len_map):
        for i in range(len(flat)):
            col = order_map[i]
            fields.append(None if flat[col][2] else (col,))
    else:
        for i in range(len(order_map)):
            order = order_map[i]
            n_el = len_map[order]
            tip = sum(len_map[:order])
            if tip >= len(flat):
                return None
            if n_el == 1 or flat[tip][2]:
                fields.append(None if flat[tip][2] else (tip,))
            else:
                cols = tuple(range(tip, tip + n_el))
                if cols[-1] >= len(flat):
                    return None
                fields.append(None if any(flat[c][2] for c in cols) else cols)
    numeric: list[tuple[str, tuple[int, ...], bool]] = []
    fieldnames = list(msgtype.fieldnames)
    if len(fieldnames) != len(fields):
        return None
    for name, fcols in zip(fieldnames, fields, strict=True):
        if fcols is not None:
            numeric.append((name, fcols, len(fcols) > 1))
    return _Layout(dtype=dtype, numeric=tuple((n, c, a) for n, c, a in numeric))


def _columns(layout: _Layout, rec: np.ndarray) -> dict[str, np.ndarray]:
    """Flattened float64 fields of decoded records (``name`` or ``name[i]``, as the adapter names them)."""
    flat_src: list[tuple[str, int]] = []
    for fname in layout.dtype.names or ():
        shape = layout.dtype[fname].shape
        if shape:
            flat_src.extend((fname, e) for e in range(shape[0]))
        else:
            flat_src.append((fname, -1))
    out: dict[str, np.ndarray] = {}
    for name, cols, is_array in layout.numeric:
        for i, c in enumerate(cols):
            fname, e = flat_src[c]
            v = rec[fname] if e < 0 else rec[fname][:, e]
            key = f"{name}[{i}]" if is_array else name
            out[key] = np.ascontiguousarray(v, dtype=np.float64)
    return out


def read_fast(
    reader: Any,
    path: Path,
    streams: Collection[str] | None,
    vehicle: str | None,
    mavutil: Any,
) -> FlightLog | None:
    """The whole tlog read by the numpy fast path, or None when pymavlink must read it.

    Parameters
    ----------
    reader : TlogReader
        The adapter (for its format name).
    path : pathlib.Path
        The ``.tlog`` file.
    streams, vehicle
        As :meth:`TlogReader.read`.
    mavutil : module
        pymavlink's mavutil with the MAVLink 2 ``ardupilotmega`` dialect selected.

    Raises
    ------
    MissingSignalError
        ``vehicle`` names no vehicle of the log (the same message as the library path).
    """
    data = path.read_bytes()
    b = np.frombuffer(data, dtype=np.uint8)
    starts = _chain(b)
    if starts is None:
        log.debug("%s: not a clean chain of tlog records; pymavlink reads it", path)
        return None
    mav = mavutil.mavlink
    n_rec = starts.size
    # zero padding past the end: fixed-width windows of any record (the MAVLink 2 payload padding too)
    padded = np.concatenate([b, np.zeros(_MAX_RECORD, dtype=np.uint8)])

    def windows(at: np.ndarray, width: int) -> np.ndarray:
        """The ``width`` bytes at each offset ``at`` of the padded file, one row each (a copy)."""
        return byte_rows(padded, at, width)

    t_raw = np.ascontiguousarray(windows(starts, 8)).view(">u8").ravel()
    stamp_s = t_raw.astype(np.float64) * 1.0e-6
    if not (stamp_s * 1e6 < _MAX_STAMP_US).all():
        log.debug("%s: time stamps after 2100; pymavlink reads it", path)
        return None
    t_us = np.rint(stamp_s * 1e6).astype(np.int64)
    m = starts + 8
    v2 = b[m] == 0xFD
    plen = b[m + 1].astype(np.int64)
    hdr = np.where(v2, 10, 6)
    sysid = np.where(v2, b[np.minimum(m + 5, b.size - 1)], b[m + 3]).astype(np.int64)
    comp = np.where(v2, b[np.minimum(m + 6, b.size - 1)], b[m + 4]).astype(np.int64)
    lo = np.minimum(m + 9, b.size - 1)
    msgid = np.where(
        v2,
        b[np.minimum(m + 7, b.size - 1)].astype(np.int64)
        | (b[np.minimum(m + 8, b.size - 1)].astype(np.int64) << 8)
        | (b[lo].astype(np.int64) << 16),
        b[m + 5].astype(np.int64),
    )
    ids = np.unique(msgid)
    known = {int(i): mav.mavlink_map.get(int(i)) for i in ids}
    if any(v is None for v in known.values()):
        log.debug("%s: message ids unknown to the dialect; pymavlink reads it", path)
        return None
    extra_by_id = np.zeros(int(ids.max()) + 1, dtype=np.uint16)
    for i, cls in known.items():
        extra_by_id[i] = int(cls.crc_extra)
    # CRC of every packet, all packets of one (version, payload length) at once
    crc_len = hdr - 1 + plen  # bytes after the marker up to the CRC
    crc_at = m + hdr + plen
    got = b[crc_at].astype(np.uint16) | (b[crc_at + 1].astype(np.uint16) << 8)
    if not _crcs_match(padded, m + 1, crc_len, extra_by_id[msgid], got, windows):
        log.debug("%s: a packet's CRC fails; pymavlink reads it", path)
        return None

    def payloads(sel: np.ndarray, size: int) -> np.ndarray:
        """Payloads of packets ``sel``, ``size`` bytes each, zero-padded as pymavlink pads them."""
        raw = windows(m[sel] + hdr[sel], size)
        short = np.flatnonzero(plen[sel] < size)  # MAVLink 2 truncation, MAVLink 1 without extensions
        if short.size:
            part = raw[short]
            part[np.arange(size)[None, :] >= plen[sel][short][:, None]] = 0
            raw[short] = part
        return raw

    # payloads of every message id at once
    decoded: dict[int, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
    for i, cls in known.items():
        lay = _layout(cls)
        if lay is None:
            log.debug("%s: message %s has a layout the fast path does not know; pymavlink reads it", path, i)
            return None
        sel = np.flatnonzero(msgid == i)
        size = lay.dtype.itemsize
        raw = payloads(sel, size)
        rec = np.ascontiguousarray(raw).view(lay.dtype).ravel()
        decoded[i] = (sel, _columns(lay, rec))
    type_of = {i: str(known[i].msgname) for i in known}

    def objects_of(i: int, rows: np.ndarray) -> list[Any]:
        """pymavlink objects of packets ``rows`` (all of message id ``i``), as its decoder builds them."""
        cls = known[i]
        names = list(cls.ordered_fieldnames)
        values = list(
            cls.unpacker.iter_unpack(np.ascontiguousarray(payloads(rows, int(cls.unpacker.size))).tobytes())
        )
        if values and len(values[0]) != len(names):  # arrays: pymavlink's own decode, packet by packet
            parser = mav.MAVLink(None)
            out = []
            for k in rows.tolist():
                end = int(m[k] + hdr[k] + plen[k] + 2 + (13 if v2[k] and b[m[k] + 2] & 1 else 0))
                out.append(parser.decode(bytearray(data[int(m[k]) : end])))
            return out
        return [
            cls(
                **{
                    n: v.rstrip(b"\x00") if isinstance(v, bytes) else v
                    for n, v in zip(names, row, strict=True)
                }
            )
            for row in values
        ]

    # _in_order: per (system, component, type)
    keep = np.ones(n_rec, dtype=bool)
    key = (sysid << 40) | (comp << 24) | msgid
    order = np.argsort(key, kind="stable")
    ks = key[order]
    bounds = np.flatnonzero(np.diff(ks)) + 1
    for grp in np.split(order, bounds):
        t_grp = t_us[grp]
        if not non_decreasing(t_grp):  # else ordered_mask keeps all
            keep[grp] = ordered_mask(t_grp)
    n_back = int(n_rec - keep.sum())
    warnings: list[str] = []
    if n_back:
        warnings.append(
            f"{path.name}: {n_back:,} messages carry an arrival stamp earlier than the message of their "
            "type before them (a clock step or damaged records) and were left out."
        )
    kept = np.flatnonzero(keep)
    t0_us = int(t_us[kept].min())
    t1_us = int(t_us[kept].max())
    if t0_us < _MIN_STAMP_US:
        warnings.append(
            f"{path.name}: the arrival time stamps start at {t0_us / 1e6:,.3f} s, before the year 2000, "
            "so they are not Unix time; the log has no absolute start time (times are relative)."
        )

    # topics per system
    systems = sorted(int(s) for s in np.unique(sysid[kept]))
    by_system = {s: kept[sysid[kept] == s] for s in systems}
    topics: list[TopicInfo] = []
    for s, idx in by_system.items():
        # count, first and last stamp of each message type: one sort, then per-type reductions
        ids_s = msgid[idx]
        by_id = np.argsort(ids_s, kind="stable")
        uniq, first, counts = np.unique(ids_s[by_id], return_index=True, return_counts=True)
        ts_sorted = t_us[idx][by_id]
        lo_t = np.minimum.reduceat(ts_sorted, first).tolist() if first.size else []
        hi_t = np.maximum.reduceat(ts_sorted, first).tolist() if first.size else []
        stats = {
            int(i): (int(c), int(a), int(z)) for i, c, a, z in zip(uniq, counts, lo_t, hi_t, strict=True)
        }
        for tname, i in sorted((type_of[i], i) for i in stats):
            count, t_first, t_last = stats[i]
            span = (t_last - t_first) / 1e6
            rate = (count - 1) / span if span > 0 else 0.0
            topics.append(TopicInfo(name=f"sysid{s}/{tname}", count=count, rate_hz=rate, type=tname))

    # autopilot heartbeats
    hb_id = next((i for i in known if type_of[i] == "HEARTBEAT"), None)
    is_ap = np.zeros(n_rec, dtype=bool)
    if hb_id is not None:
        sel, cols = decoded[hb_id]
        ok = (
            (comp[sel] != _MAV_COMP_ID_GIMBAL)
            & ~np.isin(cols["type"], list(_MAV_TYPE_NOT_VEHICLE))
            & (cols["autopilot"] != _MAV_AUTOPILOT_INVALID)
        )
        is_ap[sel[ok]] = True
    autopilots: dict[int, int] = {}
    for s, idx in by_system.items():
        hb = idx[is_ap[idx]]
        if hb.size:
            comps, first, counts = np.unique(comp[hb], return_index=True, return_counts=True)
            best = max(range(comps.size), key=lambda j: (counts[j], -first[j]))
            autopilots[s] = int(comps[best])
    sys_chosen, note = _choose_vehicle(path, vehicle, by_system, autopilots)
    if note:
        warnings.append(note)
    ap = autopilots.get(sys_chosen)

    # one component per type
    idx = by_system[sys_chosen]
    idx = idx[~((msgid[idx] == hb_id) & ~is_ap[idx])] if hb_id is not None else idx
    chosen: dict[int, np.ndarray] = {}
    for i in sorted(np.unique(msgid[idx]), key=lambda j: type_of[int(j)]):
        sub = idx[msgid[idx] == i]
        comps, counts = np.unique(comp[sub], return_counts=True)
        cl = [int(c) for c in comps]
        if ap is not None and ap in cl:
            keep_c = ap
        else:
            keep_c = max(cl, key=lambda c: (int(counts[cl.index(c)]), -c))
        chosen[int(i)] = sub[comp[sub] == keep_c]
        others = [(c, int(counts[j])) for j, c in enumerate(cl) if c != keep_c]
        tname = type_of[int(i)]
        if others and tname not in _NO_DROP_NOTE:
            warnings.append(
                f"{path.name}: sysid{sys_chosen} {tname} also comes from component(s) "
                f"{', '.join(f'{c} ({n} messages)' for c, n in others)}; component {keep_c}'s is used."
            )
    mapping = load_mapping(reader.name)
    tables: list[TopicTable] = []
    for tname, i in sorted((type_of[i], i) for i in chosen):
        sel_all, cols_all = decoded[i]
        if chosen[i].size == sel_all.size:  # every packet of the type (one component sends it)
            fields = dict(cols_all)
        else:
            pick = np.searchsorted(sel_all, chosen[i])
            fields = {k: v[pick] for k, v in cols_all.items()}
        t_s = (t_us[chosen[i]] - t0_us) / 1e6
        inst_field = getattr(known[i], "instance_field", None)
        if isinstance(inst_field, str) and inst_field in fields:
            tables.extend(split_instances(tname, t_s, fields, fields[inst_field], type=tname))
        else:
            tables.append(TopicTable(name=tname, instance=0, t_s=t_s, fields=fields, type=tname))
    tables = _split_arrays(tables, mapping.get("tlog", {}).get("split_arrays", []))
    tables = derive_tables(tables, mapping.get("derive", []))
    sha = hashlib.sha256(data).hexdigest()
    canon = apply_mapping(
        mapping, tables, source=str(path), sha256=sha, kinds=None if streams is None else set(streams)
    )

    def records(tname: str) -> list[_Record]:
        i = next((j for j in chosen if type_of[j] == tname), None)
        if i is None:
            return []
        rows = chosen[i]
        if tname == "HEARTBEAT" and rows.size:
            # _flight_log reads the first heartbeat and, for the mode names, the first of each
            # custom_mode: only those become objects (a long log has tens of thousands)
            sel_all, cols = decoded[i]
            _, first = np.unique(cols["custom_mode"][np.searchsorted(sel_all, rows)], return_index=True)
            rows = rows[np.union1d([0], first)]
        return [
            _Record(t_us=int(t_us[k]), system=sys_chosen, component=int(comp[k]), type=tname, msg=msg)
            for k, msg in zip(rows.tolist(), objects_of(i, rows), strict=True)
        ]

    return _flight_log(
        path,
        fmt=reader.name,
        sha=sha,
        canon=canon,
        topics=topics,
        warnings=warnings,
        heartbeats=[r.msg for r in records("HEARTBEAT")],
        param_records=records("PARAM_VALUE"),
        text_records=records("STATUSTEXT"),
        span_us=(t0_us, t1_us),
        vehicle=vehicle,
        sysid=sys_chosen,
        systems=systems,
        autopilots=sorted(autopilots),
        comp=ap,
        mavutil=mavutil,
    )
