"""Topic/field -> canonical stream mappings, kept as data (TOML) and applied by one engine.

An adapter turns its format into :class:`TopicTable` objects (a dict of numpy
arrays per topic instance, the way pyulog returns data) and calls
:func:`apply_mapping`; the mapping file decides which topic becomes which
canonical stream, with which unit scale, sign and sentinel values. Frame
changes that are a swap or a sign (NED -> ENU positions) are written in the
mapping itself; quaternion frame changes name a conversion.

Mapping file layout (``mappings/<format>.toml``)::

    [[stream]]
    kind = "battery"              # canonical stream kind (streams.CANONICAL_COLUMNS)
    topic = "battery_status"      # or topic_pattern = "regex" (group 'instance' names the stream)
    instances = "each"            # one stream per topic instance (default for battery, esc)
    [stream.columns]
    voltage_v = "voltage_v"       # "field", "-field", or a table:
    current_a = { field = "current_a", missing = [-1.0], scale = 1.0 }
    # keys: field, scale, offset, missing (values meaning "not measured"),
    #       valid_min / valid_max (outside -> missing), equals (-> 1.0 / 0.0)
    [stream.quaternion]           # optional: qw, qx, qy, qz from four fields
    fields = ["q[0]", "q[1]", "q[2]", "q[3]"]
    convert = "ned_frd_to_enu_flu"   # or "none"
    [stream.each_index]           # optional: one stream per array element (ESCs)
    prefix = "esc[{i}]."
    count_field = "esc_count"
    max = 8
    start = 0                     # index of the first element in field names (motor m1 -> 1)
    [stream.euler]                # optional: qw..qz from roll, pitch, yaw (rad, z-y-x order)
    fields = ["roll", "pitch", "-yaw"]   # "-field" negates
    convert = "none"              # frame of the angles' rotation: body FLU -> world ENU as is
    # instance = "payload"        # optional: a fixed stream label (pose[payload])
    # origin = "onboard"          # optional: who produced the values, "onboard" (the vehicle's
    #                             # own estimate) or "external" (motion capture): Provenance.origin

Several ``[[stream]]`` entries of one kind are alternatives in order of
preference (new PX4 topic first, older one after): the first whose topic is
in the log wins.

Every mapping, packaged or a user's ``--mapping``, is validated by
:class:`rotequil_logs.config.MappingDoc` (unknown keys, a column that is neither a
field name nor a table, a bad regex, a prefix without ``{i}``...): a bad one is a
:class:`~rotequil_logs.errors.ConfigError` naming the file and the key
(``stream[3].columns.current_a``).
"""

from __future__ import annotations

import functools
import pickle
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import numpy.typing as npt

from ..config import ColumnSpec, StreamRule, parse_toml, read_toml, validate_mapping
from ..errors import ConfigError
from ..frames import EULER_SCRATCH_BUFFERS, Q_FLU_TO_FRD, Q_NED_TO_ENU, euler_zyx_rows
from ..streams import FloatArray, Provenance, Stream
from ..vocab import StreamOrigin

__all__ = [
    "LoadedMapping",
    "TopicTable",
    "apply_mapping",
    "euler_quaternion_columns",
    "load_mapping",
    "matching_kinds",
    "quaternion_columns",
    "split_instances",
]

#: Kinds with one stream per source instance unless the mapping says otherwise.
MULTI_INSTANCE_KINDS = frozenset({"battery", "esc", "pose"})


#: Rows per chunk of the quaternion and column work: scratch of a few hundred kB that stays in
#: cache and is reused, so a stream costs only its float64 output columns in fresh memory.
CHUNK_ROWS = 8192


def _hamilton_into(a: Sequence[Any], b: Sequence[Any], out: Sequence[FloatArray], tmp: FloatArray) -> None:
    """``a ⊗ b`` component by component into ``out``, :func:`~rotequil_logs.frames.quat_multiply`'s formula and order.

    Each component is evaluated left to right as Python evaluates
    ``aw * bw - ax * bx - ay * by - az * bz``: the same products and the same
    sums, written with ``out=`` into ``out[i]`` and one scratch ``tmp``, so the
    result is bit for bit that of the expression.
    """
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    terms = (
        ((aw, bw, 1), (ax, bx, -1), (ay, by, -1), (az, bz, -1)),
        ((aw, bx, 1), (ax, bw, 1), (ay, bz, 1), (az, by, -1)),
        ((aw, by, 1), (ax, bz, -1), (ay, bw, 1), (az, bx, 1)),
        ((aw, bz, 1), (ax, by, 1), (ay, bx, -1), (az, bw, 1)),
    )
    for o, ((p0, q0, _), *rest) in zip(out, terms, strict=True):
        np.multiply(p0, q0, out=o)
        for p, q, sign in rest:
            np.multiply(p, q, out=tmp)
            if sign > 0:
                np.add(o, tmp, out=o)
            else:
                np.subtract(o, tmp, out=o)


class _QuatChunks:
    """Scratch of one chunked quaternion pass: allocated once per stream, reused for every chunk."""

    def __init__(self, rows: int) -> None:
        self.q = np.empty((rows, 4))  # the chunk's quaternions, row-major like the (N, 4) stack
        self.sq = np.empty((rows, 4))
        self.norm = np.empty(rows)
        self.bad = np.empty(rows, dtype=bool)
        self.low = np.empty(rows, dtype=bool)
        self.first = np.empty((4, rows))
        self.tmp = np.empty(rows)

    def normalise(self, k: int) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
        """Divide the first ``k`` rows of :attr:`q` by their norm; return the rows and the bad-row mask.

        The same operations as ``np.linalg.norm(q, axis=-1, keepdims=True)``
        (``sqrt(add.reduce(q * q, axis=-1))``) and ``q /= where(bad, 1.0, norm)``, on a chunk.
        A row is bad when its norm is not finite or below 1e-6.
        """
        q, norm, bad, low = self.q[:k], self.norm[:k], self.bad[:k], self.low[:k]
        sq = self.sq[:k]
        np.multiply(q, q, out=sq)
        np.add.reduce(sq, axis=-1, out=norm)
        np.sqrt(norm, out=norm)
        np.isfinite(norm, out=bad)
        np.logical_not(bad, out=bad)
        np.less(norm, 1e-6, out=low)
        np.logical_or(bad, low, out=bad)
        np.copyto(norm, 1.0, where=bad)
        np.divide(q, norm[:, None], out=q)
        return q, bad


def _ned_frd_to_enu_flu_into(q: FloatArray, out: Sequence[FloatArray], scratch: _QuatChunks) -> None:
    """:func:`~rotequil_logs.frames.ned_frd_to_enu_flu` of the rows ``q`` (k, 4) into four column slices.

    The same products in the same order as the frames function (and the same
    ``w >= 0`` sign flip, a multiplication by -1.0 or 1.0), bit for bit.
    """
    k = len(q)
    first = tuple(scratch.first[i, :k] for i in range(4))
    tmp = scratch.tmp[:k]
    _hamilton_into(tuple(Q_NED_TO_ENU), tuple(q.T), first, tmp)
    _hamilton_into(first, tuple(Q_FLU_TO_FRD), out, tmp)
    neg = scratch.low[:k]
    np.less(out[0], 0, out=neg)
    sign = scratch.tmp[:k]
    sign.fill(1.0)
    np.copyto(sign, -1.0, where=neg)
    for c in out:
        np.multiply(c, sign, out=c)


def _as_is_into(q: FloatArray, out: Sequence[FloatArray], scratch: _QuatChunks) -> None:
    for i, c in enumerate(out):
        c[...] = q[:, i]


#: Quaternion frame changes by mapping name: unit quaternion rows (k, 4) -> qw, qx, qy, qz slices.
_QUAT_CONVERSIONS: dict[str, Callable[[FloatArray, Sequence[FloatArray], _QuatChunks], None]] = {
    "ned_frd_to_enu_flu": _ned_frd_to_enu_flu_into,
    "none": _as_is_into,
}


def quaternion_columns(
    components: Sequence[np.ndarray], convert: str, *, chunk: int = CHUNK_ROWS
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Normalised, frame-converted quaternions as four float64 columns, computed chunk by chunk.

    Bit for bit what the unchunked formula gives: stack the components as
    float64 rows ``q`` (n, 4), divide each row by ``numpy.linalg.norm(q, axis=-1)``,
    apply the named frame change (:func:`~rotequil_logs.frames.ned_frd_to_enu_flu`
    or none) and set rows whose norm is not finite or below 1e-6 to NaN. Only the
    four output columns are allocated at full length; the work uses scratch of
    ``chunk`` rows that stays in cache.

    Parameters
    ----------
    components : sequence of four numpy.ndarray
        The ``w, x, y, z`` source columns (any real dtype, cast to float64), of one length n.
    convert : {"ned_frd_to_enu_flu", "none"}
        Frame change of the normalised quaternions.
    chunk : int
        Rows per chunk.

    Returns
    -------
    tuple of four numpy.ndarray
        ``qw, qx, qy, qz`` (n,) float64, NaN on bad rows.

    Raises
    ------
    ValueError
        The components are not four or not of one length.

    Examples
    --------
    >>> import numpy as np
    >>> w, x, y, z = quaternion_columns([np.array([2.0, 0.0]), np.zeros(2), np.zeros(2), np.zeros(2)], "none")
    >>> w.tolist(), x.tolist()
    ([1.0, nan], [0.0, nan])
    """
    if len(components) != 4:
        raise ValueError(f"a quaternion has 4 components, got {len(components)}")
    n = len(components[0])
    if any(len(c) != n for c in components):
        raise ValueError(f"quaternion components of different lengths: {[len(c) for c in components]}")

    def fill(a: int, b: int, rows: FloatArray) -> None:
        for i, c in enumerate(components):
            rows[:, i] = c[a:b]

    return _quaternions(fill, n, convert, chunk)


def euler_quaternion_columns(
    angles: Sequence[tuple[float, np.ndarray]], convert: str, *, chunk: int = CHUNK_ROWS
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`quaternion_columns` of :func:`~rotequil_logs.frames.euler_zyx_to_quat`, chunk by chunk.

    Bit for bit the unchunked ``euler_zyx_to_quat(s_r * roll, s_p * pitch, s_y * yaw)``
    (each angle cast to float64 and multiplied by its sign), normalised and converted
    as :func:`quaternion_columns` does, with only the four outputs at full length.

    Parameters
    ----------
    angles : sequence of three (float, numpy.ndarray)
        ``(sign, radians)`` of roll, pitch and yaw, of one length n.
    convert : {"ned_frd_to_enu_flu", "none"}
        Frame change of the quaternions.
    chunk : int
        Rows per chunk.

    Returns
    -------
    tuple of four numpy.ndarray
        ``qw, qx, qy, qz`` (n,) float64, NaN on bad rows.

    Raises
    ------
    ValueError
        The angles are not three or not of one length.
    """
    if len(angles) != 3:
        raise ValueError(f"Euler angles are 3 (roll, pitch, yaw), got {len(angles)}")
    n = len(angles[0][1])
    if any(len(v) != n for _, v in angles):
        raise ValueError(f"Euler angles of different lengths: {[len(v) for _, v in angles]}")
    rows = max(1, min(int(chunk), n))
    return _quaternions(
        _euler_rows(angles, [np.empty(rows) for _ in range(EULER_SCRATCH_BUFFERS)]), n, convert, rows
    )


def _quaternions(
    fill: Callable[[int, int, FloatArray], None], n: int, convert: str, chunk: int
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The chunk loop of :func:`quaternion_columns`: ``fill(start, stop, rows)`` writes float64 rows."""
    convert_into = _QUAT_CONVERSIONS[convert]
    out = (np.empty(n), np.empty(n), np.empty(n), np.empty(n))
    if n == 0:
        return out
    rows = max(1, min(int(chunk), n))
    scratch = _QuatChunks(rows)
    # only bad rows (not finite, ~0) can overflow or divide by zero, and they become NaN below
    with np.errstate(all="ignore"):
        for a in range(0, n, rows):
            b = min(a + rows, n)
            k = b - a
            fill(a, b, scratch.q[:k])
            q, bad = scratch.normalise(k)
            dest = tuple(c[a:b] for c in out)
            convert_into(q, dest, scratch)
            for c in dest:
                np.copyto(c, np.nan, where=bad)
    return out


def _euler_rows(
    angles: Sequence[tuple[float, np.ndarray]], scratch: list[FloatArray]
) -> Callable[[int, int, FloatArray], None]:
    """A ``fill`` for :func:`quaternion_columns`: rows of :func:`~rotequil_logs.frames.euler_zyx_to_quat`.

    ``angles`` are ``(sign, values)`` of roll, pitch and yaw; the rows are the
    frames function's ``sign * float64(values) / 2``, cosines, sines and
    products, in its order, on each chunk.
    """

    def fill(a: int, b: int, rows: FloatArray) -> None:
        r, p, y = (buf[: b - a] for buf in scratch[:3])
        for buf, (sign, values) in zip((r, p, y), angles, strict=True):
            buf[...] = values[a:b]
            np.multiply(sign, buf, out=buf)
        euler_zyx_rows(r, p, y, rows, scratch)

    return fill


@dataclass(frozen=True, slots=True)
class TopicTable:
    """One source topic instance as columns of numbers.

    Attributes
    ----------
    name : str
        Topic (or message type) name without instance.
    instance : int
        Instance number (PX4 multi_id, battery id...).
    t_s : numpy.ndarray
        Sample times, s since the log start.
    fields : Mapping[str, numpy.ndarray]
        Flattened field name -> values (``q[0]``, ``esc[1].esc_current``).
    type : str
        Message type, where the format has one.
    """

    name: str
    instance: int
    t_s: FloatArray
    fields: Mapping[str, np.ndarray]
    type: str = ""

    @property
    def key(self) -> str:
        """``name[instance]``."""
        return f"{self.name}[{self.instance}]"


class _SelectedFields(Mapping[str, np.ndarray]):
    """A table's fields restricted to selected samples, each field selected when first read.

    The mapping reads a few fields of a topic: selecting only those saves a
    copy of every other field of every instance.
    """

    __slots__ = ("_done", "_fields", "_sel")

    def __init__(self, fields: Mapping[str, np.ndarray], sel: npt.NDArray[np.bool_]) -> None:
        self._fields = fields
        self._sel = sel
        self._done: dict[str, np.ndarray] = {}

    def __getitem__(self, key: str) -> np.ndarray:
        got = self._done.get(key)
        if got is None:
            got = self._done[key] = self._fields[key][self._sel]
        return got

    def __iter__(self) -> Iterator[str]:
        return iter(self._fields)

    def __len__(self) -> int:
        return len(self._fields)

    def __contains__(self, key: object) -> bool:
        return key in self._fields


def split_instances(
    name: str,
    t_s: FloatArray,
    fields: Mapping[str, np.ndarray],
    instances: np.ndarray,
    *,
    type: str = "",
) -> list[TopicTable]:
    """One table per finite value of a per-sample instance column (``BAT.Inst``, ``BATTERY_STATUS.id``).

    Samples whose instance is NaN belong to no table; tables come in increasing instance order.
    A table's fields are its samples of ``fields``, each selected when first read
    (the mapping reads a few of them).
    """
    out = []
    for value in np.unique(instances[np.isfinite(instances)]):
        sel = instances == value
        out.append(
            TopicTable(
                name=name,
                instance=int(value),
                t_s=t_s[sel],
                fields=_SelectedFields(fields, sel),
                type=type,
            )
        )
    return out


@dataclass(frozen=True, slots=True)
class _Column:
    name: str
    field: str
    scale: float = 1.0
    offset: float = 0.0
    missing: tuple[float, ...] = ()
    valid_min: float | None = None
    valid_max: float | None = None
    equals: float | None = None

    def expr(self) -> str:
        s = self.field
        if self.equals is not None:
            return f"{s} == {self.equals:g}"
        if self.scale != 1.0:
            s = f"-{s}" if self.scale == -1.0 else f"{s} * {self.scale:g}"
        if self.offset:
            s += f" + {self.offset:g}"
        return s

    @property
    def checked(self) -> bool:
        """Whether values are compared (``missing``, ``valid_min``, ``valid_max``)."""
        return bool(self.missing) or self.valid_min is not None or self.valid_max is not None

    def compute_into(self, raw: np.ndarray, out: FloatArray, scratch: _ColumnScratch) -> None:
        """One chunk of :meth:`compute`: source values ``raw`` into the float64 slice ``out`` (same length)."""
        k = len(out)
        if self.equals is None:  # the cast happens inside the multiplication
            np.multiply(raw, self.scale, out=out, dtype=np.float64)
            np.add(out, self.offset, out=out)
            if not self.checked:
                return
        v = scratch.v[:k]
        v[...] = raw
        hit = scratch.hit[:k]
        if self.equals is not None:
            np.equal(v, self.equals, out=hit)
            out[...] = hit
            if not self.checked:
                return
        bad = scratch.bad[:k]
        bad.fill(False)
        for m in self.missing:
            np.equal(v, m, out=hit)
            bad |= hit
        if self.valid_min is not None:
            np.less(v, self.valid_min, out=hit)
            bad |= hit
        if self.valid_max is not None:
            np.greater(v, self.valid_max, out=hit)
            bad |= hit
        np.copyto(out, np.nan, where=bad)

    def compute(self, raw: np.ndarray, *, chunk: int = CHUNK_ROWS) -> FloatArray:
        """The canonical column of a source field: float64, scaled, offset, NaN where missing.

        Bit for bit ``float64(raw) * scale + offset`` (or ``float64(raw) == equals``
        as 1.0/0.0), then NaN where ``missing``, ``valid_min`` or ``valid_max`` say
        so, compared on the float64 values. Only the output is allocated at full
        length; the work goes chunk by chunk through a reused scratch.
        """
        return _compute_columns([(self, raw)], len(raw), chunk)[0]


class _ColumnScratch:
    """Reused per-chunk buffers of :meth:`_Column.compute_into`."""

    __slots__ = ("bad", "hit", "v")

    def __init__(self, rows: int) -> None:
        self.v = np.empty(rows)
        self.bad = np.empty(rows, dtype=bool)
        self.hit = np.empty(rows, dtype=bool)


def _compute_columns(
    pairs: Sequence[tuple[_Column, np.ndarray]], n: int, chunk: int = CHUNK_ROWS
) -> list[FloatArray]:
    """Several columns of one table (each source field of length ``n``), chunk by chunk.

    The outer loop runs over chunks and the inner one over columns, so the
    chunk of a record array that holds every field is read from memory once
    and stays in cache while each of its columns is converted.
    """
    outs = [np.empty(n) for _ in pairs]
    rows = max(1, min(int(chunk), n))
    scratch = _ColumnScratch(rows)
    for a in range(0, n, rows):
        b = min(a + rows, n)
        for (col, raw), out in zip(pairs, outs, strict=True):
            col.compute_into(raw[a:b], out[a:b], scratch)
    return outs


@dataclass(frozen=True, slots=True)
class _Rule:
    kind: str
    topic: str | None
    topic_pattern: re.Pattern[str] | None
    msg_type: str | None
    each_instance: bool
    columns: tuple[_Column, ...]
    quaternion: tuple[tuple[str, ...], str] | None
    each_index: tuple[str, str | None, int] | None
    labels: Mapping[str, Mapping[int, str]] = field(default_factory=dict)
    euler: tuple[tuple[str, ...], str] | None = None
    index_start: int = 0
    instance: str | None = None
    origin: StreamOrigin | None = None

    def matches(self, table: TopicTable) -> bool:
        if self.topic is not None and table.name != self.topic:
            return False
        if self.topic_pattern is not None and not self.topic_pattern.fullmatch(table.name):
            return False
        return not (self.msg_type is not None and table.type != self.msg_type)


def _column(name: str, spec: ColumnSpec) -> _Column:
    f, scale = spec.field, spec.scale
    if f.startswith("-"):
        f, scale = f[1:], -scale
    return _Column(
        name=name,
        field=f,
        scale=scale,
        offset=spec.offset,
        missing=tuple(spec.missing),
        valid_min=spec.valid_min,
        valid_max=spec.valid_max,
        equals=spec.equals,
    )


def _rule(entry: StreamRule) -> _Rule:
    quat = None if entry.quaternion is None else (tuple(entry.quaternion.fields), entry.quaternion.convert)
    idx = entry.each_index
    instances = entry.instances or ("each" if entry.kind in MULTI_INSTANCE_KINDS else "first")
    return _Rule(
        kind=entry.kind,
        topic=entry.topic,
        topic_pattern=re.compile(entry.topic_pattern) if entry.topic_pattern else None,
        msg_type=entry.type,
        each_instance=instances == "each",
        columns=tuple(_column(n, c) for n, c in entry.columns.items()),
        quaternion=quat,
        each_index=None if idx is None else (idx.prefix, idx.count_field, idx.max),
        labels={col: dict(table) for col, table in entry.labels.items()},
        euler=None if entry.euler is None else (tuple(entry.euler.fields), entry.euler.convert),
        index_start=0 if idx is None else idx.start,
        instance=entry.instance,
        origin=entry.origin,
    )


def _rules(doc: Mapping[str, Any], where: str) -> tuple[_Rule, ...]:
    return tuple(_rule(entry) for entry in validate_mapping(doc, source=where).stream)


class LoadedMapping(dict[str, Any]):
    """A validated mapping document together with its rules, built once.

    A plain ``dict`` of the document as written (adapters read their own tables
    from it), validated by :class:`~rotequil_logs.config.MappingDoc` when made;
    :func:`apply_mapping` and :func:`matching_kinds` use :attr:`rules` instead of
    validating and building the rules again on every call. The document is
    read-only at its top level, so the rules cannot go stale: a changed
    mapping is a new dict (``{**doc, "stream": [...]}``), to be wrapped again.

    Parameters
    ----------
    doc : Mapping
        The mapping document.
    source : str
        Where it came from, for error messages (a path or ``packaged mapping ros.toml``).

    Raises
    ------
    ConfigError
        The document is not a valid mapping (naming ``source`` and the key).
    """

    __slots__ = ("rules",)

    rules: tuple[_Rule, ...]

    def __init__(self, doc: Mapping[str, Any], *, source: str = "mapping") -> None:
        dict.__init__(self, doc)
        self.rules = _rules(doc, source)

    @classmethod
    def _with_rules(cls, doc: Mapping[str, Any], rules: tuple[_Rule, ...]) -> LoadedMapping:
        """A mapping whose ``rules`` were built from an equal, validated document."""
        out = cls.__new__(cls)
        dict.__init__(out, doc)
        out.rules = rules
        return out

    def __reduce__(self) -> tuple[Any, ...]:
        return (LoadedMapping._with_rules, (dict(self), self.rules))

    def _read_only(self, *args: Any, **kwargs: Any) -> NoReturn:
        raise TypeError("a LoadedMapping is read-only; build a new dict and wrap it in LoadedMapping")

    __setitem__ = __delitem__ = _read_only
    clear = pop = popitem = setdefault = update = __ior__ = _read_only


def _rules_of(mapping: Mapping[str, Any]) -> tuple[_Rule, ...]:
    """The rules of a mapping: built once for a :class:`LoadedMapping`, else validated and built now."""
    if isinstance(mapping, LoadedMapping):
        return mapping.rules
    return _rules(mapping, "mapping")


@functools.lru_cache(maxsize=8)
def _packaged(name: str) -> tuple[bytes, tuple[_Rule, ...]]:
    """A packaged mapping parsed and validated once per process: (pickled document, rules).

    Bounded (there are five packaged mappings) and immutable: the document is
    kept as pickled bytes, so every :func:`load_mapping` gets its own copy of
    it (about 30 µs, against 3 ms for parsing the TOML and 1 ms for validating
    it and building its rules), and the rules are frozen dataclasses.
    """
    source = f"packaged mapping {name}.toml"
    try:
        text = (
            resources.files("rotequil_logs.ingest")
            .joinpath(f"mappings/{name}.toml")
            .read_text(encoding="utf-8")
        )
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{source} cannot be loaded ({err}); reinstall rotequil-logs.") from err
    doc = parse_toml(text, source=source)
    return pickle.dumps(doc, protocol=pickle.HIGHEST_PROTOCOL), _rules(doc, source)


def load_mapping(name_or_path: str | Path) -> LoadedMapping:
    """Load and validate a mapping: a packaged one by format name (``"ulog"``) or a TOML file path.

    Every mapping, packaged or the user's, is checked against
    :class:`~rotequil_logs.config.MappingDoc`. A packaged mapping is parsed and
    validated once per process; each call still returns its own copy.

    Returns
    -------
    LoadedMapping
        The mapping document as written (adapters read their own tables from it),
        with its rules built.

    Raises
    ------
    ConfigError
        The file is missing, unreadable, not UTF-8 text or not valid TOML, or a key is
        unknown or wrong (the message names the file and the key, ``stream[3].columns.current_a``).
    """
    if isinstance(name_or_path, Path) or str(name_or_path).endswith(".toml"):
        return LoadedMapping(read_toml(Path(name_or_path), what="mapping"), source=str(name_or_path))
    data, rules = _packaged(str(name_or_path))
    return LoadedMapping._with_rules(pickle.loads(data), rules)


def matching_kinds(mapping: Mapping[str, Any], name: str, type: str = "") -> set[str]:
    """Stream kinds whose rules match a topic of this name and message type.

    Lets an adapter decide which topics to decode before reading their data
    (a rule matches on ``topic``, ``topic_pattern`` and ``type``, never on fields).

    Parameters
    ----------
    mapping : Mapping
        A loaded mapping (:func:`load_mapping`).
    name : str
        Topic name without instance.
    type : str
        Message type as the adapter writes it into :attr:`TopicTable.type`.

    Returns
    -------
    set of str
        Canonical kinds some rule would build from such a topic (empty if none).
    """
    probe = TopicTable(name=name, instance=0, t_s=np.empty(0), fields={}, type=type)
    return {r.kind for r in _rules_of(mapping) if r.matches(probe)}


def _stream_from(
    rule: _Rule,
    table: TopicTable,
    name: str,
    prefix: str,
    source: str,
    sha256: str,
) -> Stream | None:
    cols: dict[str, FloatArray] = {}
    fields: dict[str, str] = {}
    t = table.t_s
    present = [(c, raw) for c in rule.columns if (raw := table.fields.get(prefix + c.field)) is not None]
    lengths = {len(raw) for _, raw in present}
    # columns of one length in one chunked pass (the source record array is read once)
    values = (
        _compute_columns(present, lengths.pop())
        if len(lengths) == 1
        else [c.compute(raw) for c, raw in present]
    )
    for (c, _), v in zip(present, values, strict=True):
        cols[c.name] = v
        fields[c.name] = prefix + c.expr()
    quat: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None
    if rule.quaternion is not None:
        qf, conv = rule.quaternion
        if all(prefix + f in table.fields for f in qf):
            quat = quaternion_columns([table.fields[prefix + f] for f in qf], conv)
            fields["q"] = f"{conv}({', '.join(prefix + f for f in qf)})"
    if quat is None and rule.euler is not None:
        ef, conv = rule.euler
        names = [prefix + f.lstrip("-") for f in ef]
        if all(n in table.fields for n in names):
            angles = [
                (-1.0 if f.startswith("-") else 1.0, table.fields[n]) for f, n in zip(ef, names, strict=True)
            ]
            quat = euler_quaternion_columns(angles, conv)
            fields["q"] = f"{conv}(euler_zyx({', '.join(prefix + f for f in ef)}))"
    if quat is not None:
        cols.update(zip(("qw", "qx", "qy", "qz"), quat, strict=True))
    if not cols:
        return None
    return Stream(
        name=name,
        t_s=np.ascontiguousarray(t, dtype=np.float64),
        columns=cols,
        provenance=Provenance(
            source=source, sha256=sha256, topic=table.key, fields=fields, origin=rule.origin
        ),
        labels={col: dict(table) for col, table in rule.labels.items()},  # the rule's are shared
    )


def apply_mapping(
    mapping: Mapping[str, Any],
    tables: Sequence[TopicTable],
    *,
    source: str,
    sha256: str,
    kinds: set[str] | frozenset[str] | None = None,
) -> dict[str, Stream]:
    """Build canonical streams from source tables with a mapping.

    Parameters
    ----------
    mapping : Mapping
        A loaded mapping (:func:`load_mapping`).
    tables : sequence of TopicTable
        The log's topics.
    source, sha256 : str
        Provenance of the file.
    kinds : set of str, optional
        Only build these stream kinds.

    Returns
    -------
    dict of str to Stream
        Streams by canonical name (``battery[0]``, ``attitude``...).
    """
    rules = _rules_of(mapping)
    done_kinds: set[str] = set()
    out: dict[str, Stream] = {}
    for rule in rules:
        if rule.kind in done_kinds or (kinds is not None and rule.kind not in kinds):
            continue
        matched = sorted(
            (t for t in tables if rule.matches(t) and len(t.t_s)), key=lambda t: (t.name, t.instance)
        )
        if not matched:
            continue
        if not rule.each_instance:
            matched = matched[:1]
        built: dict[str, Stream] = {}
        for table in matched:
            label: str | int = table.instance if rule.instance is None else rule.instance
            if rule.topic_pattern is not None:
                m = rule.topic_pattern.fullmatch(table.name)
                if m is not None and "instance" in m.groupdict():
                    label = m.group("instance")
            if rule.each_index is not None:
                prefix_t, count_field, max_n = rule.each_index
                count = max_n
                if count_field and count_field in table.fields and len(table.fields[count_field]):
                    count = min(
                        max_n, int(np.nanmax(np.asarray(table.fields[count_field], dtype=np.float64)))
                    )
                base = len(built)
                for i in range(count):
                    s = _stream_from(
                        rule,
                        table,
                        f"{rule.kind}[{base + i}]",
                        prefix_t.format(i=i + rule.index_start),
                        source,
                        sha256,
                    )
                    if s is not None:
                        built[s.name] = s
                continue
            name = (
                f"{rule.kind}[{label}]"
                if (rule.each_instance or rule.kind in MULTI_INSTANCE_KINDS)
                else rule.kind
            )
            s = _stream_from(rule, table, name, "", source, sha256)
            if s is not None:
                built[name] = s
        if built:
            out.update(built)
            done_kinds.add(rule.kind)
    return out
