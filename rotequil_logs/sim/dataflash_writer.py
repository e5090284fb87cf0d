"""A small, standard-conforming ArduPilot DataFlash (``.bin``) writer.

Used by the tests and the simulator to write logs with known content; the
files it writes are read back by pymavlink's ``DFReader``, the reference
reader. The writer is self-contained (it does not use pymavlink), so a round
trip checks the reader against the format, not against itself.

The binary format, as ArduPilot's ``AP_Logger`` writes it: every record is
``0xA3 0x95 <type id>`` followed by the packed little-endian fields of that
type. Type 128 is ``FMT``, which defines the others (id, record length, name,
format characters, column names); the log starts with the ``FMT`` of ``FMT``
itself. Modern logs add ``UNIT``, ``MULT`` and ``FMTU`` records giving each
column a unit and multiplier; unit ``#`` marks a column as the message's
instance number (``BAT.Inst``, ``ESC.Instance``).

Values are given the way pymavlink returns them: format characters that carry
a fixed multiplier (``c``/``C`` ×0.01, ``e``/``E`` ×0.01, ``L`` ×1e-7) take
the scaled value (degrees for ``ATT.Roll`` in ``c``) and are rounded to the
stored integer here.

Examples
--------
>>> import os, tempfile
>>> bat = DataFlashFormat("BAT", "QBff", ("TimeUS", "Inst", "Volt", "Curr"), units="s#vA")
>>> recs = [("BAT", {"TimeUS": 1_000_000 + 200_000 * i, "Inst": 0, "Volt": 16.0, "Curr": 3.5}) for i in range(3)]
>>> path = write_dataflash(os.path.join(tempfile.mkdtemp(), "x.bin"), [bat], recs)
>>> from pymavlink import DFReader
>>> m = DFReader.DFReader_binary(str(path)).recv_match(type="BAT")
>>> (m.TimeUS, round(m.Volt, 3), round(m.Curr, 3))
(1000000, 16.0, 3.5)
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..atomic import write_bytes_atomic

__all__ = ["DataFlashFormat", "DataFlashWriter", "interleave", "write_dataflash"]

HEAD = b"\xa3\x95"
FMT_TYPE = 0x80

#: format character -> (struct code, multiplier pymavlink applies on read or None)
_CHARS: dict[str, tuple[str, float | None]] = {
    "a": ("32h", None),
    "b": ("b", None),
    "B": ("B", None),
    "h": ("h", None),
    "H": ("H", None),
    "i": ("i", None),
    "I": ("I", None),
    "q": ("q", None),
    "Q": ("Q", None),
    "f": ("f", None),
    "d": ("d", None),
    "g": ("e", None),
    "n": ("4s", None),
    "N": ("16s", None),
    "Z": ("64s", None),
    "M": ("B", None),
    "c": ("h", 0.01),
    "C": ("H", 0.01),
    "e": ("i", 0.01),
    "E": ("I", 0.01),
    "L": ("i", 1e-7),
}

#: ArduPilot unit identifiers (AP_Logger LogStructure.h ``log_Units``) this writer can declare.
UNITS: Mapping[str, str] = {
    "-": "",
    "#": "instance",
    "%": "%",
    "A": "A",
    "a": "Ah",
    "d": "deg",
    "D": "deglatitude",
    "h": "degheading",
    "m": "m",
    "n": "m/s",
    "O": "degC",
    "q": "rpm",
    "r": "rad",
    "s": "s",
    "v": "V",
    "w": "Ohm",
    "J": "Ws",
}

#: ArduPilot multiplier identifiers (``log_Multipliers``).
MULTIPLIERS: Mapping[str, float] = {
    "-": 0.0,
    "?": 1.0,
    "0": 1.0,
    "1": 1e1,
    "2": 1e2,
    "A": 1e-1,
    "B": 1e-2,
    "C": 1e-3,
    "E": 1e-5,
    "F": 1e-6,
    "G": 1e-7,
}


@dataclass(frozen=True, slots=True)
class DataFlashFormat:
    """One message type of a DataFlash log.

    Attributes
    ----------
    name : str
        Message name, at most 4 characters (``BAT``, ``ATT``).
    format : str
        DataFlash format characters, one per column (``QBff``).
    columns : tuple of str
        Column names (``TimeUS``, ``Inst``...).
    units : str, optional
        ``FMTU`` unit identifiers, one per column (``s#vA``); ``#`` marks the
        instance column. None writes no ``FMTU`` record for this type (legacy logs).
    multipliers : str, optional
        ``FMTU`` multiplier identifiers, one per column; ``-`` (none) when omitted.
    """

    name: str
    format: str
    columns: tuple[str, ...]
    units: str | None = None
    multipliers: str | None = None

    def __post_init__(self) -> None:
        if not 0 < len(self.name) <= 4:
            raise ValueError(f"DataFlash message name {self.name!r} must be 1 to 4 characters")
        if len(self.format) != len(self.columns):
            raise ValueError(
                f"{self.name}: {len(self.format)} format characters but {len(self.columns)} columns"
            )
        bad = [c for c in self.format if c not in _CHARS]
        if bad:
            raise ValueError(f"{self.name}: unsupported format characters {bad}")
        for label, ids, table in (
            ("units", self.units, UNITS),
            ("multipliers", self.multipliers, MULTIPLIERS),
        ):
            if ids is None:
                continue
            if len(ids) != len(self.columns):
                raise ValueError(f"{self.name}: {label} {ids!r} must have one character per column")
            unknown = sorted(set(ids) - set(table))
            if unknown:
                raise ValueError(f"{self.name}: unknown {label} identifiers {unknown}")
        if len(self.format) > 16 or len(",".join(self.columns)) > 64:
            raise ValueError(f"{self.name}: format or column list too long for an FMT record")

    @property
    def packer(self) -> struct.Struct:
        """Packer of the record body (without the 3-byte header)."""
        return struct.Struct("<" + "".join(_CHARS[c][0] for c in self.format))

    @property
    def length(self) -> int:
        """Record length in bytes, header included."""
        return 3 + self.packer.size


_FMT = DataFlashFormat("FMT", "BBnNZ", ("Type", "Length", "Name", "Format", "Columns"))
_UNIT = DataFlashFormat("UNIT", "QbZ", ("TimeUS", "Id", "Label"))
_MULT = DataFlashFormat("MULT", "Qbd", ("TimeUS", "Id", "Mult"))
_FMTU = DataFlashFormat("FMTU", "QBNN", ("TimeUS", "FmtType", "UnitIds", "MultIds"))


def _encode(fmt: DataFlashFormat, values: Mapping[str, Any]) -> bytes:
    unknown = set(values) - set(fmt.columns)
    if unknown:
        raise ValueError(f"{fmt.name}: no columns {sorted(unknown)}; it has {', '.join(fmt.columns)}")
    out: list[Any] = []
    for col, ch in zip(fmt.columns, fmt.format, strict=True):
        v = values.get(col, 0)
        code, mult = _CHARS[ch]
        if ch in "nNZ":
            raw = v.encode() if isinstance(v, str) else bytes(v) if v else b""
            out.append(raw[: struct.calcsize(code)])
        elif ch == "a":
            arr = [int(x) for x in (v if v else [])][:32]
            out.extend(arr + [0] * (32 - len(arr)))
        elif ch in "fdg":
            out.append(float(v))
        elif mult is not None:
            out.append(round(float(v) / mult))
        else:
            out.append(int(v))
    return fmt.packer.pack(*out)


class DataFlashWriter:
    """Build a DataFlash log in memory: formats first, then records in the order given.

    Parameters
    ----------
    formats : iterable of DataFlashFormat
        The message types the log will hold. Type ids are assigned from 129
        upwards (128 is ``FMT``).
    time_us : int
        ``TimeUS`` of the ``UNIT``/``MULT``/``FMTU`` records (ArduPilot stamps
        them with the boot time at which logging started).
    """

    def __init__(self, formats: Iterable[DataFlashFormat], *, time_us: int = 0) -> None:
        fmts = list(formats)
        names = [f.name for f in fmts]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate message names in {names}")
        reserved = {"FMT", "UNIT", "MULT", "FMTU"} & set(names)
        if reserved:
            raise ValueError(f"{sorted(reserved)} are written by the writer itself")
        with_units = [f for f in fmts if f.units is not None]
        extra = [_UNIT, _MULT, _FMTU] if with_units else []
        self._formats: dict[str, tuple[int, DataFlashFormat]] = {"FMT": (FMT_TYPE, _FMT)}
        next_id = FMT_TYPE + 1
        for f in [*extra, *fmts]:
            if next_id > 255:
                raise ValueError("a DataFlash log holds at most 127 message types besides FMT")
            self._formats[f.name] = (next_id, f)
            next_id += 1
        self._header = bytearray()
        for type_id, f in self._formats.values():
            self._header += self._record(
                "FMT",
                {
                    "Type": type_id,
                    "Length": f.length,
                    "Name": f.name,
                    "Format": f.format,
                    "Columns": ",".join(f.columns),
                },
            )
        if with_units:
            unit_ids = sorted({u for f in with_units for u in (f.units or "")})
            mult_ids = sorted({m for f in with_units for m in (f.multipliers or "-" * len(f.columns))})
            for u in unit_ids:
                self._header += self._record("UNIT", {"TimeUS": time_us, "Id": ord(u), "Label": UNITS[u]})
            for m in mult_ids:
                self._header += self._record(
                    "MULT", {"TimeUS": time_us, "Id": ord(m), "Mult": MULTIPLIERS[m]}
                )
            for f in with_units:
                self._header += self._record(
                    "FMTU",
                    {
                        "TimeUS": time_us,
                        "FmtType": self._formats[f.name][0],
                        "UnitIds": f.units or "",
                        "MultIds": f.multipliers or "-" * len(f.columns),
                    },
                )
        self._body = bytearray()

    def _record(self, name: str, values: Mapping[str, Any]) -> bytes:
        try:
            type_id, fmt = self._formats[name]
        except KeyError:
            raise ValueError(f"message {name!r} has no format; formats: {', '.join(self._formats)}") from None
        return HEAD + bytes([type_id]) + _encode(fmt, values)

    def record(self, name: str, values: Mapping[str, Any]) -> None:
        """Append one record; missing columns are written as zero (or an empty string).

        Raises
        ------
        ValueError
            Unknown message or column, or a value that does not fit its field.
        """
        self._body += self._record(name, values)

    def to_bytes(self) -> bytes:
        """The whole log: FMT (and UNIT/MULT/FMTU) records, then the records."""
        return bytes(self._header + self._body)


def interleave(
    tables: Mapping[str, Mapping[str, npt.ArrayLike]], *, time_field: str = "TimeUS"
) -> list[tuple[str, dict[str, Any]]]:
    """Turn per-message column arrays into records ordered by time.

    Parameters
    ----------
    tables : Mapping
        Message name -> {column: array}; every table needs ``time_field``.
        Several tables may share a message name with a suffix after ``@``
        (``"BAT@1"``), e.g. one per instance.
    time_field : str
        The column that orders the records (``TimeUS``, or ``TimeMS`` in legacy logs).

    Returns
    -------
    list of (name, values)
        Records sorted by time (stable: ties keep the tables' order).
    """
    events: list[tuple[float, int, int, str, dict[str, Any]]] = []
    for order, (key, cols) in enumerate(tables.items()):
        name = key.split("@", 1)[0]
        arrays = {c: np.asarray(v) for c, v in cols.items()}
        if time_field not in arrays:
            raise ValueError(f"table {key}: a {time_field!r} column is required")
        n = len(arrays[time_field])
        lists = {c: a.tolist() for c, a in arrays.items()}
        for c, vals in lists.items():
            if len(vals) != n:
                raise ValueError(f"table {key}: column {c} has {len(vals)} values, {time_field} has {n}")
        for i in range(n):
            row = {c: vals[i] for c, vals in lists.items()}
            events.append((float(row[time_field]), order, i, name, row))
    events.sort(key=lambda e: (e[0], e[1], e[2]))
    return [(name, row) for _, _, _, name, row in events]


def write_dataflash(
    path: str | os.PathLike[str],
    formats: Iterable[DataFlashFormat],
    records: Iterable[tuple[str, Mapping[str, Any]]],
) -> Path:
    """Write a DataFlash ``.bin`` log atomically.

    Parameters
    ----------
    path : path-like
        Output file; written to a temporary file beside it, then renamed.
    formats : iterable of DataFlashFormat
        Message types.
    records : iterable of (name, values)
        Records in file order (see :func:`interleave` for time order). The
        ``UNIT``/``MULT``/``FMTU`` records get the smallest ``TimeUS`` among them.

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    ValueError
        A record names an unknown message or column, or a value does not fit.
    """
    recs = list(records)
    times = [int(v["TimeUS"]) for _, v in recs if "TimeUS" in v]
    writer = DataFlashWriter(formats, time_us=min(times) if times else 0)
    for name, values in recs:
        writer.record(name, values)
    return write_bytes_atomic(path, writer.to_bytes())
