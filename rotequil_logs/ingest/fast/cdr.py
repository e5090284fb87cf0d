"""Bulk decoding of ROS messages (CDR for ROS 2, ROS 1 serialisation) with numpy.

A message type is compiled once, from the type definitions the reference
library parsed (``rosbags`` field definitions), into a :class:`Plan`: the
flat list of fields :func:`~..ros_common.flatten_message` would produce,
with their wire types, plus the variable-length parts (strings and
sequences) between them. :func:`decode` then walks all messages of a topic
at once: one offset per message, advanced field by field; fixed runs of
fields are gathered with one fancy index and viewed through a structured
dtype, per CDR alignment residue (a string before them shifts the padding).

The bulk decoder is only used when it is certain to give what the
reference decoders give: anything it does not handle raises
:class:`UnsupportedLayoutError` at compile time (sequences of messages or strings,
``wstring``, types the reference decoders spell differently), and
:func:`decode` returns None when a message is not clean (out of bounds,
big-endian, a string that is not plain ASCII or lacks its terminator, a
size mismatch the reference decoder would reject); the caller then decodes
that topic with the library, message by message.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ..ros_common import MAX_FLAT_ARRAY
from ._gather import byte_rows
from ._gather import gather as gather_records

__all__ = ["Decoded", "Plan", "UnsupportedLayoutError", "Wire", "compile_plan", "decode", "gather"]

#: Wire format: ``cdr`` (ROS 2, XCDR1 little-endian, aligned) or ``ros1`` (packed).
Wire = Literal["cdr", "ros1"]

_MAX_DEPTH = 6  # as ros_common._MAX_DEPTH: nested messages deeper than this are not flattened
_PRIM: Mapping[str, str] = {
    "bool": "u1",
    "int8": "i1",
    "uint8": "u1",
    "int16": "<i2",
    "uint16": "<u2",
    "int32": "<i4",
    "uint32": "<u4",
    "int64": "<i8",
    "uint64": "<u8",
    "float32": "<f4",
    "float64": "<f8",
}
_STAMP_SEC = "\0stamp.sec"
_STAMP_NSEC = "\0stamp.nsec"
_U2 = np.dtype("<u2")
_U4 = np.dtype("<u4")
_I8 = np.dtype(np.int64)
_F8 = np.dtype(np.float64)


class UnsupportedLayoutError(Exception):
    """The message layout is one the bulk decoder does not handle (use the library)."""


@dataclass(frozen=True, slots=True)
class _Prim:
    key: str | None  # flattened name; None = skipped (bytes walked, not kept)
    dtype: np.dtype[Any]
    count: int  # 1 for a scalar, n for a fixed array (keys name[i])
    array: bool
    is_bool: bool


@dataclass(frozen=True, slots=True)
class _String:
    key: str | None = None  # kept (decoded to str) only when named in keep_strings


@dataclass(frozen=True, slots=True)
class _Seq:
    key: str | None
    dtype: np.dtype[Any]
    is_bool: bool


_Op = _Prim | _String | _Seq


@dataclass(frozen=True, slots=True)
class Plan:
    """A compiled message layout.

    Attributes
    ----------
    typename : str
        Message type (``sensor_msgs/msg/BatteryState``).
    wire : {"cdr", "ros1"}
        Serialisation.
    ops : tuple
        Fields in wire order (fixed fields, strings, primitive sequences).
    """

    typename: str
    wire: Wire
    ops: tuple[_Op, ...]
    steps: tuple[_Step, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "steps", _steps(self.ops, self.wire))


@dataclass(frozen=True, slots=True)
class _RunLayout:
    """Where a run of fixed fields lies when it starts at one CDR alignment residue."""

    length: int  # bytes the run takes
    lo: int  # offset of its first kept byte
    dtype: np.dtype[Any] | None  # the kept fields as one (unaligned) record; None: nothing kept


@dataclass(frozen=True, slots=True)
class _Run:
    """Consecutive fixed fields, with their layouts precomputed per alignment residue."""

    layouts: tuple[_RunLayout, ...]  # by residue 0..7 (CDR), one layout (ROS 1)
    outs: tuple[tuple[str, int, str, bool], ...]  # (record field, element or -1, output key, bool)
    int_keys: frozenset[str]  # output keys kept as int64 (the header stamp)


_Step = _Run | _String | _Seq


def _steps(ops: tuple[_Op, ...], wire: Wire) -> tuple[_Step, ...]:
    steps: list[_Step] = []
    i = 0
    while i < len(ops):
        op = ops[i]
        if not isinstance(op, _Prim):
            steps.append(op)
            i += 1
            continue
        run: list[_Prim] = []
        while i < len(ops) and isinstance(ops[i], _Prim):
            nxt = ops[i]
            assert isinstance(nxt, _Prim)
            run.append(nxt)
            i += 1
        steps.append(_compile_run(run, wire == "cdr"))
    return tuple(steps)


def _compile_run(run: list[_Prim], cdr: bool) -> _Run:
    layouts = []
    for residue in range(8 if cdr else 1):
        offs, length = _layout(run, residue, cdr)
        kept = [(o, fo) for o, fo in zip(run, offs, strict=True) if o.key is not None]
        if not kept:
            layouts.append(_RunLayout(length=length, lo=0, dtype=None))
            continue
        lo = min(fo for _, fo in kept)
        hi = max(fo + o.dtype.itemsize * o.count for o, fo in kept)
        dt = np.dtype(
            {
                "names": [f"f{k}" for k in range(len(kept))],
                "formats": [(o.dtype, (o.count,)) if o.array else o.dtype for o, _ in kept],
                "offsets": [fo - lo for _, fo in kept],
                "itemsize": hi - lo,
            }
        )
        layouts.append(_RunLayout(length=length, lo=lo, dtype=dt))
    outs: list[tuple[str, int, str, bool]] = []
    kept_ops = [o for o in run if o.key is not None]
    for k, o in enumerate(kept_ops):
        assert o.key is not None
        if o.array:
            outs.extend((f"f{k}", e, f"{o.key}[{e}]", o.is_bool) for e in range(o.count))
        else:
            outs.append((f"f{k}", -1, o.key, o.is_bool))
    ints = frozenset(o.key for o in kept_ops if o.key is not None and not o.array and o.key.startswith("\0"))
    return _Run(layouts=tuple(layouts), outs=tuple(outs), int_keys=ints)


@dataclass(frozen=True, slots=True)
class Decoded:
    """All messages of a topic, decoded.

    Attributes
    ----------
    stamp_ns : numpy.ndarray
        ``header.stamp`` per message in ns (0 without a header), int64.
    fields : dict of str to numpy.ndarray
        Flattened fields as float64, NaN where a message lacks the key; kept
        string fields as object arrays of ``str``.
    """

    stamp_ns: np.ndarray
    fields: dict[str, np.ndarray]


def _split(desc: Any) -> tuple[Any, Any]:
    return desc[0], desc[1]


def compile_plan(
    fielddefs: Mapping[str, Any], typename: str, wire: Wire, *, keep_strings: frozenset[str] = frozenset()
) -> Plan:
    """Compile the layout of ``typename`` from rosbags field definitions.

    Parameters
    ----------
    fielddefs : Mapping
        ``Typestore.fielddefs`` or the result of ``get_types_from_msg``:
        type name -> (constants, fields).
    typename : str
        Message type to compile.
    wire : {"cdr", "ros1"}
        Serialisation of the messages.
    keep_strings : frozenset of str
        Flattened names of string fields decoded to ``str`` (as
        :func:`~..ros_common.flatten_message` keeps them).

    Raises
    ------
    UnsupportedLayoutError
        The type (or a nested one) is unknown, or has a part the bulk decoder
        does not handle.
    """
    ops: list[_Op] = []
    _compile(fielddefs, typename, "", 0, ops, top=True, keep=True)
    ops = [op if not isinstance(op, _String) or op.key in keep_strings else _String() for op in ops]
    return Plan(typename=typename, wire=wire, ops=tuple(ops))


def _kept(name: str) -> bool:
    return not name.startswith("_") and not name.isupper()


def _compile(
    defs: Mapping[str, Any], typename: str, prefix: str, depth: int, ops: list[_Op], *, top: bool, keep: bool
) -> None:
    try:
        _consts, fields = defs[typename]
    except KeyError:
        raise UnsupportedLayoutError(f"no definition of {typename}") from None
    if not fields:
        raise UnsupportedLayoutError(f"{typename} has no fields")
    for name, desc in fields:
        kind, detail = _split(desc)
        kind = int(kind)
        kept = keep and _kept(name)
        if top and name == "header":
            _compile_header(defs, detail if kind == 2 else "", ops)
            continue
        key = prefix + name if kept else None
        if kind == 1:  # BASE
            _base(detail[0], key, depth, ops)
        elif kind == 2:  # NAME: a nested message
            _compile(
                defs, detail, (key or "") + ".", depth + 1, ops, top=False, keep=kept and depth < _MAX_DEPTH
            )
        elif kind == 3:  # ARRAY (fixed length)
            sub, length = detail
            skind, sdetail = _split(sub)
            skind = int(skind)
            if skind == 1 and sdetail[0] in _PRIM:
                # rosbags: numpy array (no depth limit); mcap_ros2: a list (depth limit); both agree below it
                if depth >= _MAX_DEPTH:
                    raise UnsupportedLayoutError("a primitive array nested too deep")
                arr_key = key if key is not None and length <= MAX_FLAT_ARRAY else None
                ops.append(_prim(sdetail[0], arr_key, length, array=True))
            elif skind == 1 and sdetail[0] == "string":
                ops.extend(_String() for _ in range(length))
            elif skind == 2:
                flat = key is not None and length <= MAX_FLAT_ARRAY and depth < _MAX_DEPTH
                for i in range(length):
                    _compile(
                        defs,
                        sdetail,
                        f"{key}[{i}]." if flat else ".",
                        depth + 2,
                        ops,
                        top=False,
                        keep=flat and depth + 1 < _MAX_DEPTH,
                    )
            else:
                raise UnsupportedLayoutError(f"array of {sdetail}")
        elif kind == 4:  # SEQUENCE
            sub, _bound = detail
            skind, sdetail = _split(sub)
            if int(skind) == 1 and sdetail[0] in _PRIM:
                if depth >= _MAX_DEPTH:
                    raise UnsupportedLayoutError("a primitive sequence nested too deep")
                dt = np.dtype(_PRIM[sdetail[0]])
                ops.append(_Seq(key=key, dtype=dt, is_bool=sdetail[0] == "bool"))
            else:
                raise UnsupportedLayoutError(f"sequence of {sdetail}")
        else:
            raise UnsupportedLayoutError(f"field kind {kind}")


def _prim(typ: str, key: str | None, count: int, *, array: bool) -> _Prim:
    return _Prim(key=key, dtype=np.dtype(_PRIM[typ]), count=count, array=array, is_bool=typ == "bool")


def _base(typ: str, key: str | None, depth: int, ops: list[_Op]) -> None:
    if typ in _PRIM:
        ops.append(_prim(typ, key, 1, array=False))
    elif typ == "string":
        ops.append(_String(key=key))
    else:
        raise UnsupportedLayoutError(f"primitive type {typ}")


def _compile_header(defs: Mapping[str, Any], typename: str, ops: list[_Op]) -> None:
    """The top-level header: not flattened, but its ``stamp`` is kept for the time base."""
    if not typename:
        raise UnsupportedLayoutError("a header field that is not a message")
    try:
        _consts, fields = defs[typename]
    except KeyError:
        raise UnsupportedLayoutError(f"no definition of {typename}") from None
    for name, desc in fields:
        kind, detail = _split(desc)
        if name == "stamp" and int(kind) == 2:
            try:
                _c, tfields = defs[detail]
            except KeyError:
                raise UnsupportedLayoutError(f"no definition of {detail}") from None
            names = [n for n, _ in tfields]
            if len(tfields) != 2 or names not in (["sec", "nanosec"], ["secs", "nsecs"]):
                raise UnsupportedLayoutError(f"header stamp of type {detail}")
            for (_n, d), special in zip(tfields, (_STAMP_SEC, _STAMP_NSEC), strict=True):
                k, det = _split(d)
                if int(k) != 1 or det[0] not in _PRIM:
                    raise UnsupportedLayoutError("header stamp fields")
                ops.append(_prim(det[0], special, 1, array=False))
        else:
            _compile_field(defs, name, desc, ops)


def _compile_field(defs: Mapping[str, Any], name: str, desc: Any, ops: list[_Op]) -> None:
    # a field of the header other than stamp (seq, frame_id): walked, not kept
    kind, detail = _split(desc)
    kind = int(kind)
    if kind == 1:
        _base(detail[0], None, 0, ops)
    elif kind == 2:
        _compile(defs, detail, ".", 1, ops, top=False, keep=False)
    else:
        raise UnsupportedLayoutError(f"header field {name}")


# ----------------------------------------------------------------------------- decoding


def _records(buf: np.ndarray, dtype: np.dtype[Any]) -> np.ndarray:
    """``buf`` seen as one (unaligned) record of ``dtype`` starting at every byte: no copy."""
    count = int(buf.size) - dtype.itemsize + 1
    if count <= 0:
        return np.zeros(0, dtype=dtype)
    return np.ndarray((count,), dtype=dtype, buffer=buf, strides=(1,))


def gather(buf: np.ndarray, pos: np.ndarray, dtype: np.dtype[Any]) -> np.ndarray:
    """The record of ``dtype`` at each byte position ``pos`` of ``buf``: :func:`._gather.gather`, in this module's argument order."""
    return gather_records(buf, dtype, pos)


@dataclass(frozen=True, slots=True)
class _Grid:
    """Messages of one length stored back to back from ``start``: ``count`` rows of ``length`` bytes."""

    start: int
    count: int
    length: int
    hdr: int  # bytes before the payload (the CDR encapsulation header)


def _grid(buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, hdr: int) -> _Grid | None:
    n = int(starts.size)
    if n < 2:
        return None
    length = int(lengths[0])
    if length <= 0 or not bool((lengths == length).all()) or not bool((np.diff(starts) == length).all()):
        return None
    return _Grid(start=int(starts[0]), count=n, length=length, hdr=hdr)


def _take(
    buf: np.ndarray, base: np.ndarray, off: np.ndarray, dtype: np.dtype[Any], grid: _Grid | None
) -> np.ndarray:
    """The record of ``dtype`` at payload offset ``off`` of every message (a strided view on a grid)."""
    view = _take_view(buf, off, dtype, grid)
    return view if view is not None else gather(buf, base + off, dtype)


def decode(plan: Plan, buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> Decoded | None:
    """Decode every message of a topic at once.

    Parameters
    ----------
    plan : Plan
        The compiled layout.
    buf : numpy.ndarray
        uint8 buffer holding the messages' serialised bytes.
    starts, lengths : numpy.ndarray
        Where each message starts in ``buf`` and how long it is (int64); for
        CDR, including its 4-byte encapsulation header.

    Returns
    -------
    Decoded or None
        None when any message is not clean: the caller decodes this topic
        with the reference library instead.
    """
    n = int(starts.size)
    starts = np.asarray(starts, dtype=np.int64)
    lengths = np.asarray(lengths, dtype=np.int64)
    cdr = plan.wire == "cdr"
    if cdr:
        if n and (int(lengths.min()) < 4):
            return None
        if n and not bool((gather(buf, starts, _U2) == 0x0100).all()):
            return None  # big-endian or another encapsulation
        base = starts + 4
        end = starts + lengths
    else:
        base = starts
        end = starts + lengths
    grid = _grid(buf, starts, lengths, 4 if cdr else 0)
    off = np.zeros(n, dtype=np.int64)  # relative to base
    out: dict[str, np.ndarray] = {}
    stamp_sec = np.zeros(n, dtype=np.int64)
    stamp_nsec = np.zeros(n, dtype=np.int64)
    have_stamp = False
    for op in plan.steps:
        if isinstance(op, _Run):
            moved = _fixed_run(op, buf, base, end, off, cdr, out, grid)
            if moved is None:
                return None
            off = moved
            if _STAMP_SEC in op.int_keys:
                stamp_sec = out.pop(_STAMP_SEC)
                have_stamp = True
            if _STAMP_NSEC in op.int_keys:
                stamp_nsec = out.pop(_STAMP_NSEC)
            continue
        if cdr:
            off = (off + 3) & ~3
        if n and bool((base + off + 4 > end).any()):
            return None
        count = _take(buf, base, off, _U4, grid).astype(np.int64)
        off = off + 4
        if isinstance(op, _String):
            if cdr and n and bool((count < 1).any()):
                return None
            if n and bool((base + off + count > end).any()):
                return None
            if n and not _ascii_ok(buf, base + off, count, terminated=cdr):
                return None
            if op.key is not None:
                mv = buf.data
                cut = 1 if cdr else 0
                values = np.empty(n, dtype=object)
                values[:] = [
                    str(mv[p : p + c - cut], "ascii")
                    for p, c in zip((base + off).tolist(), count.tolist(), strict=True)
                ]
                out[op.key] = values
            off = off + count
        else:
            size = op.dtype.itemsize
            if cdr and size > 1:
                off = np.where(count > 0, (off + size - 1) & ~(size - 1), off)
            if n and bool((base + off + count * size > end).any()):
                return None
            if op.key is not None and n:
                small = count <= MAX_FLAT_ARRAY
                top = int(count[small].max()) if bool(small.any()) else 0
                for k in range(top):
                    has = small & (count > k)
                    col = np.full(n, np.nan)
                    idx = np.nonzero(has)[0]
                    if idx.size:
                        vals = gather(buf, base[idx] + off[idx] + k * size, op.dtype)
                        col[idx] = (vals != 0) if op.is_bool else vals
                    out[f"{op.key}[{k}]"] = col
            off = off + count * size
    if n:
        final = base + off
        if cdr:
            # rosbags rejects a message with more than 3 bytes of padding after its last field
            if bool((final > end).any()) or bool((final + 3 < end).any()):
                return None
        elif bool((final != end).any()):
            return None
    stamp = stamp_sec * 1_000_000_000 + stamp_nsec if have_stamp else np.zeros(n, dtype=np.int64)
    return Decoded(stamp_ns=stamp, fields=out)


def _ascii_ok(buf: np.ndarray, pos: np.ndarray, count: np.ndarray, *, terminated: bool) -> bool:
    """True when every string is plain ASCII (and, in CDR, ends with its NUL)."""
    total = int(count.sum())
    if total == 0:
        return True
    c0 = int(count[0])
    if c0 > 0 and bool((count == c0).all()):
        # one length (the usual frame_id): the strings as an (n, length) byte matrix
        mat = byte_rows(buf, pos, c0)
        if terminated and bool((mat[:, -1] != 0).any()):
            return False
        return bool((mat < 0x80).all())
    cum = np.cumsum(count) - count
    idx = np.repeat(pos - cum, count) + np.arange(total, dtype=np.int64)
    chars = buf[idx]
    if terminated:
        last = buf[pos + count - 1]
        if bool((last != 0).any()):
            return False
        # the terminator is the only NUL allowed; others would still decode, so only ASCII matters
    return bool((chars < 0x80).all())


def _layout(run: list[_Prim], residue: int, cdr: bool) -> tuple[list[int], int]:
    pos = residue
    offs = []
    for o in run:
        if cdr and o.dtype.itemsize > 1 and o.count > 0:
            a = o.dtype.itemsize
            pos = (pos + a - 1) & ~(a - 1)
        offs.append(pos - residue)
        pos += o.dtype.itemsize * o.count
    return offs, pos - residue


def _fixed_run(
    run: _Run,
    buf: np.ndarray,
    base: np.ndarray,
    end: np.ndarray,
    off: np.ndarray,
    cdr: bool,
    out: dict[str, np.ndarray],
    grid: _Grid | None = None,
) -> np.ndarray | None:
    n = int(off.size)
    residues = off & 7
    if not n:
        groups: list[int] = []
    elif not cdr:
        groups = [0]  # packed: no alignment, one layout
    else:
        r0 = int(residues[0])
        groups = [r0] if bool((residues == r0).all()) else np.unique(residues).tolist()
    new_off = off.copy()
    whole = len(groups) == 1
    cols: dict[str, np.ndarray] = {}
    if not whole:
        cols = {key: np.empty(n, dtype=_target(run, key)) for _f, _e, key, _b in run.outs}
    for r in groups:
        sel = slice(None) if whole else np.nonzero(residues == r)[0]
        lay = run.layouts[r]
        start = base[sel] + off[sel]
        if bool((start + lay.length > end[sel]).any()):
            return None
        new_off[sel] = off[sel] + lay.length
        if lay.dtype is None:
            continue
        view = _take_view(buf, off[sel] + lay.lo, lay.dtype, grid if whole else None)
        records = _records(buf, lay.dtype) if view is None else view
        pos = None if view is not None else start + lay.lo
        fields: dict[str, np.ndarray] = {}
        for fname, e, key, is_bool in run.outs:
            v = fields.get(fname)
            if v is None:
                # one field of every message: its bytes only (a view on a grid)
                v = fields[fname] = records[fname] if pos is None else records[fname][pos]
            ve = v if e < 0 else v[:, e]
            if not whole:
                cols[key][sel] = (ve != 0) if is_bool else ve
            elif is_bool:
                cols[key] = (ve != 0).astype(np.float64)
            elif pos is not None and e < 0 and ve.dtype == _target(run, key):
                cols[key] = ve  # gathered just now: already the column
            else:
                cols[key] = ve.astype(_target(run, key))
        if not cdr:
            break
    out.update(cols)
    return new_off


def _target(run: _Run, key: str) -> np.dtype[Any]:
    return _I8 if key in run.int_keys else _F8


def _take_view(
    buf: np.ndarray, off: np.ndarray, dtype: np.dtype[Any], grid: _Grid | None
) -> np.ndarray | None:
    """The records at payload offset ``off`` as a strided view when the messages lie on ``grid`` at one offset."""
    if grid is not None and off.size == grid.count:
        o = int(off[0])
        if bool((off == o).all()):
            return np.ndarray(
                (grid.count,),
                dtype=dtype,
                buffer=buf,
                offset=grid.start + grid.hdr + o,
                strides=(grid.length,),
            )
    return None
