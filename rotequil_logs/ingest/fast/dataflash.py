"""DataFlash fast path: pymavlink's ``DFFormat`` parses FMT/FMTU, numpy decodes the records in bulk.

The walk over the records follows pymavlink's ``DFReader_binary`` framing:
from byte 0, a record starts at ``A3 95 <type>`` for a type some FMT record
defined and is that FMT's ``Length`` long; any other byte is skipped. Here
every ``A3 95`` is found with numpy (in 256 KiB pieces), and the chain of
records is followed a whole run at a time: where a candidate's record ends at
or before the next candidate the walk simply goes on to it, so only the few
other candidates (a false ``A3 95`` inside a record, a cut) are stepped over
in Python (:func:`_chain`). FMT, FMTU, UNIT and MULT records are parsed with
pymavlink's own ``DFFormat`` (format strings, multipliers, instance fields);
each message type's records are then gathered into a structured dtype built
from the format string, and boot times are carried forward to the records
without one of their own (:func:`_inherit_times`).

Each type's records come out as columns (:class:`ColumnarType`), except the
text types the adapter reads row by row (``MSG``, ``PARM``), whose rows are
unpacked with the same ``struct`` format pymavlink uses. :func:`tables` turns
the columns into :class:`~rotequil_logs.ingest.mapping.TopicTable` objects
exactly as the adapter's library path does from rows, keeping only the
columns something reads (``used``).

What the fast path does not follow (a record type used before its FMT or
never defined, two different FMTs of one type, an FMT whose Length does not
match its format string, an instance column beyond the columns, a format
character pymavlink rejects) makes :func:`read_fast` return None: the adapter
then reads the whole file with pymavlink, and a ``DEBUG`` line says why.
"""

from __future__ import annotations

import bisect
import contextlib
import io
import logging
import struct
from array import array
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import dataflash as df
from ..mapping import TopicTable
from ._gather import gather

__all__ = ["ColumnarType", "FastDataFlash", "candidates", "read_fast", "tables"]

_LOG = logging.getLogger(__name__)

_FMT_TYPE = 0x80
_FMT_LEN = 89
_ROW_TYPES = frozenset({"MSG", "PARM"})  # read row by row by the adapter (text)
_CHUNK = 1 << 18  # candidate search in 256 KiB pieces: temporaries that stay in cache
_INT32_FILE = 2**31 - 1024  # files below this many bytes have int32 offsets
_NUMPY_OF_STRUCT = {
    "b": "i1", "B": "u1", "h": "<i2", "H": "<u2", "i": "<i4", "I": "<u4",
    "q": "<i8", "Q": "<u8", "f": "<f4", "d": "<f8", "e": "<f2",
}  # fmt: skip


class _FallbackError(Exception):
    """Something the fast path does not follow; the library reads the file."""


@dataclass
class ColumnarType:
    """One message type's records as arrays (the fast path's ``_TypeData``).

    Attributes
    ----------
    name : str
        Message type name (``BAT``).
    fmt : pymavlink.DFReader.DFFormat
        Its format, parsed by pymavlink.
    time_col : int or None
        Column holding boot time; ``time_scale`` converts it to microseconds.
    rows : range
        One entry per record (only its length is used).
    t_us : numpy.ndarray
        Boot time of each record, own or inherited from the record before (NaN before any).
    own_time : numpy.ndarray
        True where the record carries its own boot time.
    block : numpy.ndarray
        The records as a structured array of the format's fields.
    """

    name: str
    fmt: Any
    time_col: int | None
    time_scale: int
    rows: range
    t_us: np.ndarray
    own_time: np.ndarray
    block: np.ndarray = field(repr=False)

    def release(self) -> None:
        """Drop the records (``block`` becomes empty): after the tables were made from them."""
        self.block = self.block[:0].copy()


@dataclass
class FastDataFlash:
    """What :func:`read_fast` found: the same quantities as the adapter's ``_read_all``."""

    types: dict[str, Any]
    consumed: int
    skipped: int
    n_records: int
    n_absurd: int


def _dtype(fmt: Any) -> np.dtype[Any]:
    names, formats = [], []
    for i, c in enumerate(fmt.msg_fmts):
        s = df_struct_char(c)
        if s.endswith("s"):
            code = f"S{int(s[:-1])}"
        else:
            code = _NUMPY_OF_STRUCT[s]
        names.append(f"f{i}")
        formats.append(code)
    return np.dtype({"names": names, "formats": formats})


def df_struct_char(c: str) -> str:
    """pymavlink's struct code of a DataFlash format character."""
    from pymavlink.DFReader import FORMAT_TO_STRUCT

    return str(FORMAT_TO_STRUCT[c][0])


def _candidates(u8: np.ndarray) -> np.ndarray:
    """Offsets of every ``A3 95`` pair with a type byte after it, ascending.

    Searched in pieces of ``_CHUNK`` bytes with two reused masks; the offsets
    are ``int32`` when the file is under 2 GiB (half the memory of ``int64``).
    """
    n = u8.size
    dtype = np.int32 if n < _INT32_FILE else np.int64
    out = [np.zeros(0, dtype=dtype)]
    size = min(_CHUNK, max(n - 2, 0))
    first, second = np.empty(size, dtype=bool), np.empty(size, dtype=bool)
    for lo in range(0, max(n - 2, 0), _CHUNK):
        hi = min(lo + _CHUNK, n - 2)
        a, b = first[: hi - lo], second[: hi - lo]
        np.equal(u8[lo:hi], 0xA3, out=a)
        np.equal(u8[lo + 1 : hi + 1], 0x95, out=b)
        np.logical_and(a, b, out=a)
        hit = np.flatnonzero(a)
        hit += lo
        out.append(hit.astype(dtype))
    return np.concatenate(out)


def _chain(cand: np.ndarray, ctype: np.ndarray, clen: np.ndarray, n: int) -> slice | np.ndarray:
    """Which candidates pymavlink's walk reads as records: their indexes, in file order.

    From candidate 0, a record of Length ``L`` at offset ``p`` is followed by
    the first candidate at or after ``p + L`` (bytes before it are skipped).
    Where a candidate's record ends at or before the next candidate (nearly
    everywhere) the walk simply goes on to that one, so those runs are taken
    whole; the walk steps one candidate at a time only where a run stops: a
    false ``A3 95`` inside a record, a type no FMT defines, a record cut by
    the end of the file.

    Parameters
    ----------
    cand : numpy.ndarray
        Byte offsets of every ``A3 95`` pair with a type byte after it, ascending.
    ctype : numpy.ndarray
        The type byte of each candidate.
    clen : numpy.ndarray
        The Length (bytes) of each candidate's type; 0 for a type no FMT defines.
    n : int
        File size (bytes).

    Returns
    -------
    slice or numpy.ndarray
        The walked candidates: a slice when they are one run from the first, else indexes.

    Raises
    ------
    _FallbackError
        The walk reaches a record of a type no FMT defines.
    """
    m = cand.size
    end = cand + clen
    stop = np.empty(m, dtype=bool)  # where the walk does not simply go on to the next candidate
    np.less(cand[1:], end[:-1], out=stop[:-1])
    stop[-1] = True  # a record cut by the end of the file ends its run here or at this last candidate
    stop |= clen == 0
    stops = np.flatnonzero(stop).tolist()
    pieces: list[tuple[int, int]] = []
    i = k = 0
    while i < m:
        k = bisect.bisect_left(stops, i, k)
        j = stops[k]  # the last candidate, at least, is a stop
        if int(clen[j]) == 0:
            raise _FallbackError(f"a record of undefined type {int(ctype[j])} at byte {int(cand[j]):,}")
        if int(end[j]) > n:
            pieces.append((i, j))  # pymavlink: out of data
            break
        pieces.append((i, j + 1))
        i = int(np.searchsorted(cand, end[j]))
    pieces = [(a, b) for a, b in pieces if b > a]
    if len(pieces) == 1 and pieces[0][0] == 0:
        return slice(0, pieces[0][1])
    if not pieces:
        return slice(0, 0)
    return np.concatenate([np.arange(a, b) for a, b in pieces])


def candidates(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Record header candidates: the byte offset of every ``A3 95`` pair with a type byte after
    it, and that type byte.

    Parameters
    ----------
    data : bytes
        The whole file.
    """
    u8 = np.frombuffer(data, dtype=np.uint8)
    cand = _candidates(u8)
    return cand, u8[cand + 2]


def read_fast(data: bytes, *, scan: tuple[np.ndarray, np.ndarray] | None = None) -> FastDataFlash | None:
    """Every record of a DataFlash log, decoded in bulk; None when the library must read it.

    Parameters
    ----------
    data : bytes
        The whole file.
    scan : tuple of numpy.ndarray, optional
        :func:`candidates` of ``data``, when already found.
    """
    # pymavlink prints before it raises (DFFormat); the library path re-reads and reports it
    quiet = io.StringIO()
    try:
        with contextlib.redirect_stdout(quiet), contextlib.redirect_stderr(quiet):
            return _read(data, candidates(data) if scan is None else scan)
    except _FallbackError as why:
        _LOG.debug("DataFlash fast path: pymavlink reads this log: %s", why)
        return None


def _read(data: bytes, scan: tuple[np.ndarray, np.ndarray]) -> FastDataFlash:
    from pymavlink.DFReader import DFFormat, null_term

    n = len(data)
    u8 = np.frombuffer(data, dtype=np.uint8)
    cand, ctype = scan
    if cand.size == 0:
        raise _FallbackError("no record header")

    # FMT records (candidates; false ones inside payloads are told apart by the walk)
    fmt_struct = struct.Struct("<BB4s16s64s")
    defs: dict[int, tuple[int, str, str, str]] = {}
    conflict: set[int] = set()
    for p in cand[ctype == _FMT_TYPE].tolist():
        if p + _FMT_LEN > n:
            continue
        ftype, flen, name, fstr, cols = fmt_struct.unpack_from(data, p + 3)
        d = (int(flen), null_term(name), null_term(fstr), null_term(cols))
        if ftype in defs and defs[ftype] != d:
            conflict.add(ftype)
        defs.setdefault(ftype, d)
    lens = np.zeros(256, dtype=np.uint8)  # an FMT's Length is one byte
    lens[_FMT_TYPE] = _FMT_LEN
    for t, (flen, *_rest) in defs.items():
        if t != _FMT_TYPE:
            lens[t] = flen

    # the chain of records, followed a whole run at a time
    clen = lens[ctype]
    vis = _chain(cand, ctype, clen, n)
    rec, rtype, rlen = cand[vis], ctype[vis], clen[vis]
    if rec.size == 0:
        raise _FallbackError("no complete record")
    consumed = int(rec[-1]) + int(rlen[-1])
    skipped = consumed - int(rlen.sum(dtype=np.int64))  # a walked record never overlaps the one before it

    # formats, exactly as pymavlink builds them, from the FMT records the walk met
    formats: dict[int, Any] = {}
    counts = np.bincount(rtype, minlength=256)
    present = np.flatnonzero(counts).tolist()
    by_type = np.argsort(rtype, kind="stable")  # one sort (radix, for bytes) instead of a pass per type
    ends = np.cumsum(counts).tolist()
    sels = {t: by_type[ends[t] - int(counts[t]) : ends[t]] for t in present}  # each type's, in file order
    fmt_rows = rec[sels[_FMT_TYPE]] if _FMT_TYPE in sels else rec[:0]
    for t in present:
        if t == _FMT_TYPE:
            continue
        if t in conflict or t not in defs:
            raise _FallbackError(f"type {t} has no single FMT definition")
    seen_fmt: dict[int, int] = {}
    for p in fmt_rows.tolist():
        ftype, flen, name, fstr, cols = fmt_struct.unpack_from(data, p + 3)
        if ftype == _FMT_TYPE and (flen, null_term(fstr)) == (_FMT_LEN, "BBnNZ"):
            continue  # the log's own definition of FMT, the one pymavlink starts with
        if ftype == _FMT_TYPE or ftype in conflict or ftype in seen_fmt:
            raise _FallbackError(f"FMT at byte {p:,} redefines type {ftype}")
        seen_fmt[ftype] = p
        try:
            fmt = DFFormat(
                ftype, null_term(name), flen, null_term(fstr), null_term(cols), oldfmt=formats.get(ftype)
            )
            want = 3 + struct.calcsize(fmt.msg_struct)
        except Exception as err:  # pymavlink raises bare Exception for a bad format character
            raise _FallbackError(f"FMT at byte {p:,}: {err}") from err
        if want != flen:
            raise _FallbackError(f"FMT at byte {p:,}: Length {flen} but the format needs {want}")
        formats[ftype] = fmt
    for t in present:
        if t != _FMT_TYPE and (t not in seen_fmt or int(rec[sels[t][0]]) < seen_fmt[t]):
            raise _FallbackError(f"records of type {t} before its FMT")
    formats[_FMT_TYPE] = DFFormat(_FMT_TYPE, "FMT", _FMT_LEN, "BBnNZ", "Type,Length,Name,Format,Columns")

    # units, multipliers and instance fields (FMTU/UNIT/MULT), in file order
    by_name = {f.name: t for t, f in formats.items()}
    special = [by_name[k] for k in ("FMTU", "UNIT", "MULT") if k in by_name]
    unit_lookup: dict[str, str] = {}
    mult_lookup: dict[str, float] = {}
    in_order = np.sort(np.concatenate([sels[t] for t in special if t in sels] + [sels[present[0]][:0]]))
    for j in in_order.tolist():
        t = int(rtype[j])
        fmt = formats[t]
        p = int(rec[j])
        el = list(struct.unpack(fmt.msg_struct, data[p + 3 : p + int(rlen[j])]))
        try:
            if fmt.name == "UNIT":
                unit_lookup[chr(el[1])] = null_term(el[2])
            elif fmt.name == "MULT":
                mult_lookup[chr(el[1])] = float(f"{el[2]:.7g}")
            elif int(el[1]) in formats:
                target = formats[int(el[1])]
                if "UnitIds" in fmt.colhash:
                    target.set_unit_ids(null_term(el[fmt.colhash["UnitIds"]]), unit_lookup)
                if "MultIds" in fmt.colhash:
                    target.set_mult_ids(null_term(el[fmt.colhash["MultIds"]]), mult_lookup)
        except Exception as err:  # pymavlink's own errors on a damaged FMTU
            raise _FallbackError(f"{fmt.name} at byte {p:,}: {err}") from err

    # own boot times, inherited by the records after them (any type), in file order
    n_absurd = 0
    groups: dict[str, list[tuple[int, Any, np.ndarray, np.ndarray]]] = {}
    own_t: dict[int, np.ndarray] = {}  # per type: own boot time (us) of each record
    valid: dict[int, np.ndarray] = {}  # per type: True where that time is the record's own
    for t in present:
        fmt = formats[t]
        sel = sels[t]
        block = gather(u8, _dtype(fmt), rec[sel] + 3)
        col, scale = df._time_rule(fmt.name, list(fmt.columns))
        if col is not None and len(fmt.msg_fmts) == len(fmt.columns):
            raw_t = block[f"f{col}"]
            t_own = raw_t.astype(np.float64)
            if scale != 1 or raw_t.dtype.kind not in "iu":  # x * 1 is x for a float made from an integer
                t_own *= scale
            if t_own.size and t_own.min() >= 0.0 and t_own.max() <= df._MAX_BOOT_US:  # (NaN fails both)
                ok = np.ones(t_own.size, dtype=bool)
            else:
                ok = (t_own >= 0.0) & (t_own <= df._MAX_BOOT_US)  # else damage: no time of its own
                n_absurd += int(ok.size - np.count_nonzero(ok))
        else:
            t_own = np.full(sel.size, np.nan)
            ok = np.zeros(sel.size, dtype=bool)
        own_t[t], valid[t] = t_own, ok
        groups.setdefault(fmt.name, []).append((t, fmt, sel, block))
    t_us = _inherit_times(rtype, sels, own_t, valid)

    types: dict[str, Any] = {}
    for name, parts in groups.items():
        if len(parts) != 1:
            raise _FallbackError(f"two type numbers named {name!r}")
        t, fmt, sel, block = parts[0]
        col, scale = df._time_rule(fmt.name, list(fmt.columns))
        if name in _ROW_TYPES:
            rows = _rows(fmt, block)
            types[name] = df._TypeData(
                name=name,
                fmt=fmt,
                time_col=col,
                time_scale=scale,
                rows=rows,
                t_us=t_us[t].tolist(),
                own_time=valid[t].tolist(),
            )
        else:
            types[name] = ColumnarType(
                name=name,
                fmt=fmt,
                time_col=col,
                time_scale=scale,
                rows=range(sel.size),
                t_us=t_us[t],
                own_time=valid[t],
                block=block,
            )
    # the adapter sees types in order of first appearance, as pymavlink's walk met them
    first = {str(formats[t].name): int(sels[t][0]) for t in present}
    ordered = {k: types[k] for k in sorted(types, key=first.__getitem__)}
    return FastDataFlash(
        types=ordered, consumed=consumed, skipped=skipped, n_records=int(rec.size), n_absurd=n_absurd
    )


def _inherit_times(
    rtype: np.ndarray,
    sels: Mapping[int, np.ndarray],
    own_t: Mapping[int, np.ndarray],
    valid: Mapping[int, np.ndarray],
) -> dict[int, np.ndarray]:
    """Each type's boot times: a record's own, else that of the last record before it (of any type)
    with one of its own, else NaN; computed per type, touching only the records without a time.

    Parameters
    ----------
    rtype : numpy.ndarray
        Type of each record, in file order.
    sels : Mapping
        Per type, the indexes of its records (ascending).
    own_t, valid : Mapping
        Per type, each record's own boot time (microseconds) and whether it has one.
        ``own_t`` arrays are overwritten where ``valid`` is False and returned.
    """
    lost = {t: np.flatnonzero(~valid[t]) for t in sels}  # positions within the type
    where = [sels[t][pos] for t, pos in lost.items() if pos.size]
    if not where:
        return dict(own_t)
    g = np.concatenate(where)  # records without a time of their own (file indexes)
    order = np.argsort(g, kind="stable")
    gs = g[order]
    # the last record before each with a time of its own: the one before its run of such records
    starts = np.ones(gs.size, dtype=bool)
    starts[1:] = gs[1:] != gs[:-1] + 1
    prev = gs[np.maximum.accumulate(np.where(starts, np.arange(gs.size), 0))] - 1
    value = np.full(gs.size, np.nan)
    have = prev >= 0
    ptype = rtype[prev[have]]
    got = np.full(int(have.sum()), np.nan)
    for t in np.unique(ptype).tolist():
        m = ptype == t
        got[m] = own_t[t][np.searchsorted(sels[t], prev[have][m])]
    value[have] = got
    inherited = np.empty(gs.size)
    inherited[order] = value  # back in the order of ``where``
    k = 0
    for t, pos in lost.items():
        if pos.size:
            own_t[t][pos] = inherited[k : k + pos.size]
            k += pos.size
    return dict(own_t)


def _rows(fmt: Any, block: np.ndarray) -> list[list[Any]]:
    """Rows of a text type, unpacked with pymavlink's struct format (arrays as pymavlink makes them)."""
    rows = [list(r) for r in struct.iter_unpack(fmt.msg_struct, block.tobytes())]
    for a in fmt.a_indexes:
        for r in rows:
            r[a] = array("h", r[a])
    return rows


def tables(
    types: Iterable[Any], t0_us: float, cfg: Mapping[str, Any], *, used: Collection[str] | None = None
) -> tuple[list[TopicTable], dict[str, float], dict[str, int]]:
    """Numeric columns of every type, one table per instance; the legacy scalings applied; and per
    type, how many records were left out because their boot time goes backwards.

    The columnar twin of the adapter's ``_tables``: the same columns, instance
    split, multipliers and legacy scalings, from :class:`ColumnarType` blocks
    (row-wise types go through the adapter's own function).

    Parameters
    ----------
    types : iterable
        The types :func:`read_fast` found.
    t0_us : float
        Boot time of the log's start (microseconds): ``t_s`` counts from it.
    cfg : Mapping
        The mapping's ``[dataflash]`` table.
    used : collection of str, optional
        The only column names anything reads from the tables (see the adapter's
        ``used_fields``); the others are left out. None keeps every column.
    """
    legacy: Mapping[str, float] = cfg.get("legacy_integer_scale", {})
    numbered = tuple(cfg.get("numbered_instances", ()))
    scaled: dict[str, float] = {}
    out: list[TopicTable] = []
    backwards: dict[str, int] = {}
    for td in types:
        if not isinstance(td, ColumnarType):
            more, sc, back = df._tables([td], t0_us, cfg)
            out.extend(more)
            scaled.update(sc)
            backwards.update(back)
            continue
        if len(td.fmt.msg_fmts) != len(td.fmt.columns) or not len(td.rows) or td.name == "FMT":
            continue
        keep = df.kept_records(td.name, td.t_us, backwards)
        every = bool(keep.all())
        inst_col = df.instance_column(td, cfg)  # type: ignore[arg-type]  # same attributes as _TypeData
        fields: dict[str, np.ndarray] = {}
        for i, ch in enumerate(td.fmt.format[: len(td.fmt.columns)]):
            col = td.fmt.columns[i]
            if ch in df._STRING_CHARS or ch == "a":
                continue
            if used is not None and col not in used and i != inst_col and f"{td.name}.{col}" not in legacy:
                continue  # no rule, derive entry or start-time search reads it
            values = df.scaled_column(
                td,  # type: ignore[arg-type]  # same attributes as _TypeData
                i,
                td.block[f"f{i}"].astype(np.float64),
                legacy=legacy,
                scaled=scaled,
            )
            fields[col] = values if every else values[keep]
        t_s = td.t_us - t0_us if every else td.t_us[keep] - t0_us
        t_s /= 1e6
        out.extend(df.type_tables(td, t_s, fields, cfg, numbered))  # type: ignore[arg-type]
    return out, scaled, backwards
