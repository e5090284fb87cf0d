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

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..config import ColumnSpec, StreamRule, parse_toml, read_toml, validate_mapping
from ..errors import ConfigError
from ..frames import Q_FLU_TO_FRD, Q_NED_TO_ENU, euler_zyx_to_quat
from ..streams import FloatArray, Provenance, Stream

__all__ = ["TopicTable", "apply_mapping", "load_mapping", "matching_kinds", "split_instances"]

#: Kinds with one stream per source instance unless the mapping says otherwise.
MULTI_INSTANCE_KINDS = frozenset({"battery", "esc", "pose"})


def _columns_as_is(q: FloatArray) -> tuple[FloatArray, ...]:
    return tuple(np.ascontiguousarray(q[:, i]) for i in range(4))


def _hamilton_columns(a: Sequence[Any], b: Sequence[Any]) -> tuple[Any, Any, Any, Any]:
    """``a ⊗ b`` component by component: :func:`~rotequil_logs.frames.quat_multiply`'s formula and order."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _columns_ned_frd_to_enu_flu(q: FloatArray) -> tuple[FloatArray, ...]:
    """:func:`~rotequil_logs.frames.ned_frd_to_enu_flu` as four contiguous columns, bit for bit.

    The same products in the same order, without stacking the (N, 4)
    intermediates twice and splitting the result again.
    """
    first = _hamilton_columns(tuple(Q_NED_TO_ENU), tuple(q.T))
    w, x, y, z = _hamilton_columns(first, tuple(Q_FLU_TO_FRD))
    sign = np.where(w < 0, -1.0, 1.0)
    return tuple(np.multiply(c, sign) for c in (w, x, y, z))


#: Quaternion frame changes by mapping name: unit quaternions (N, 4) -> qw, qx, qy, qz columns.
_QUAT_CONVERSIONS: dict[str, Callable[[FloatArray], tuple[FloatArray, ...]]] = {
    "ned_frd_to_enu_flu": _columns_ned_frd_to_enu_flu,
    "none": _columns_as_is,
}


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
    """
    out = []
    for value in np.unique(instances[np.isfinite(instances)]):
        sel = instances == value
        out.append(
            TopicTable(
                name=name,
                instance=int(value),
                t_s=t_s[sel],
                fields={k: v[sel] for k, v in fields.items()},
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

    def compute(self, raw: np.ndarray) -> FloatArray:
        out: FloatArray
        checked = bool(self.missing) or self.valid_min is not None or self.valid_max is not None
        if self.equals is not None or checked:
            v: np.ndarray = np.asarray(raw, dtype=np.float64)
        else:  # nothing compares the float64 values: cast inside the multiplication, no copy
            v = raw
        if self.equals is not None:
            out = (v == self.equals).astype(np.float64)
        else:
            out = np.multiply(v, self.scale, dtype=np.float64)
            out += self.offset
        if checked:
            bad = np.zeros(v.shape, dtype=bool)
            for m in self.missing:
                bad |= v == m
            if self.valid_min is not None:
                bad |= v < self.valid_min
            if self.valid_max is not None:
                bad |= v > self.valid_max
            out[bad] = np.nan
        return out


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
    )


def _rules(doc: Mapping[str, Any], where: str) -> list[_Rule]:
    return [_rule(entry) for entry in validate_mapping(doc, source=where).stream]


def load_mapping(name_or_path: str | Path) -> dict[str, Any]:
    """Load and validate a mapping: a packaged one by format name (``"ulog"``) or a TOML file path.

    Every mapping, packaged or the user's, is checked against
    :class:`~rotequil_logs.config.MappingDoc`.

    Returns
    -------
    dict
        The mapping document as written (adapters read their own tables from it).

    Raises
    ------
    ConfigError
        The file is missing, unreadable, not UTF-8 text or not valid TOML, or a key is
        unknown or wrong (the message names the file and the key, ``stream[3].columns.current_a``).
    """
    if isinstance(name_or_path, Path) or str(name_or_path).endswith(".toml"):
        source = str(name_or_path)
        doc = read_toml(Path(name_or_path), what="mapping")
    else:
        source = f"packaged mapping {name_or_path}.toml"
        try:
            text = (
                resources.files("rotequil_logs.ingest")
                .joinpath(f"mappings/{name_or_path}.toml")
                .read_text(encoding="utf-8")
            )
        except (OSError, UnicodeDecodeError) as err:
            raise ConfigError(f"{source} cannot be loaded ({err}); reinstall rotequil-logs.") from err
        doc = parse_toml(text, source=source)
    validate_mapping(doc, source=source)  # validate early
    return doc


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
    return {r.kind for r in _rules(mapping, "mapping") if r.matches(probe)}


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
    for c in rule.columns:
        raw = table.fields.get(prefix + c.field)
        if raw is None:
            continue
        values = c.compute(raw)
        cols[c.name] = values
        fields[c.name] = prefix + c.expr()
    q: npt.NDArray[np.float64] | None = None
    conv = "none"
    if rule.quaternion is not None:
        qf, conv = rule.quaternion
        if all(prefix + f in table.fields for f in qf):
            q = np.stack([np.asarray(table.fields[prefix + f], dtype=np.float64) for f in qf], axis=-1)
            fields["q"] = f"{conv}({', '.join(prefix + f for f in qf)})"
    if q is None and rule.euler is not None:
        ef, conv = rule.euler
        names = [prefix + f.lstrip("-") for f in ef]
        if all(n in table.fields for n in names):
            roll, pitch, yaw = (
                (-1.0 if f.startswith("-") else 1.0) * np.asarray(table.fields[n], dtype=np.float64)
                for f, n in zip(ef, names, strict=True)
            )
            q = euler_zyx_to_quat(roll, pitch, yaw)
            fields["q"] = f"{conv}(euler_zyx({', '.join(prefix + f for f in ef)}))"
    if q is not None:
        norm = np.linalg.norm(q, axis=-1, keepdims=True)
        bad = ~np.isfinite(norm[:, 0]) | (norm[:, 0] < 1e-6)
        q /= np.where(bad[:, None], 1.0, norm)  # q is this function's own array
        for qname, col in zip(("qw", "qx", "qy", "qz"), _QUAT_CONVERSIONS[conv](q), strict=True):
            col[bad] = np.nan
            cols[qname] = col
    if not cols:
        return None
    return Stream(
        name=name,
        t_s=np.ascontiguousarray(t, dtype=np.float64),
        columns=cols,
        provenance=Provenance(source=source, sha256=sha256, topic=table.key, fields=fields),
        labels=rule.labels,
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
    rules = _rules(mapping, "mapping")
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
