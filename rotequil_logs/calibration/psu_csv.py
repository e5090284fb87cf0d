"""Read a bench power supply's (or power logger's) CSV export.

Supplies, thrust stands and watt-meters write very different files: a UTF-8
BOM, preambles, ``#`` comment headers, ``;`` with decimal commas, whitespace
columns, trailing delimiters, rows with more fields than the header, epoch
seconds, ISO date-times, separate date and time columns, ``HH:MM:SS``
elapsed time, a sample index with the interval in the preamble, scaled units
(``mA``, ``cA``, ``cV``, ``Amps*100``), per-channel columns and set-point
columns next to the measured ones. :func:`read_psu_csv` finds the time,
voltage and current columns by name and unit (case-insensitive) and returns
a :class:`PsuTrace` in SI units.

How the file is split
    The delimiter is the one of ``,``, ``;`` and tab under which most lines
    have two or more numeric fields; whitespace when none does. Fields are
    split by :mod:`csv` (so quoted names work). The data rows are the lines
    after the header with the most common field count; the header is the
    nearest line (or ``#`` comment) above the first data row whose names look
    most like quantities. Extra fields beyond the header are ignored.

How columns are chosen
    Current: a name such as ``current``, ``curr``, ``amps``, ``I``,
    ``Iactual``, or a current unit (``A``, ``mA``, ``cA``, ``uA``) in
    brackets, parentheses or as a ``_A`` suffix. Names that say ``set``,
    ``limit``, ``max``, ``cutoff``, ``servo``, ``cell``, ``ser``/``par`` are
    never measurements. Voltage likewise (``voltage``, ``volt``, ``U``,
    ``Uactual``, ``V``/``mV``/``cV``). With per-channel columns (``CH1``,
    ``output2``, ``slot 1``, ``voltage.3``, ``Curr avg 1``) channel 1 is
    taken unless ``channel`` says otherwise. Time, in order of preference: a
    numeric column named like time (``Time (s)``, ``t``, ``Milliseconds``,
    ``interval`` [ms]); ISO date-times; a date column with a clock column; a
    clock column (``HH:MM:SS``); a sample index times the interval from the
    preamble; the row number times the interval from the preamble.

Examples
--------
>>> import tempfile, os
>>> path = os.path.join(tempfile.mkdtemp(), "psu.csv")
>>> _ = open(path, "w").write("Time (s),Voltage (V),Current (mA)\\n0,16.0,400\\n1,16.0,1500\\n")
>>> trace = read_psu_csv(path)
>>> trace.current_a.tolist(), trace.columns_used["current"]
([0.4, 1.5], 'Current (mA)')
"""

from __future__ import annotations

import csv
import hashlib
import math
import re
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import CalibrationError, InputFileError
from ..ingest.base import check_regular_file, ordered_mask

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

FloatArray = npt.NDArray[np.float64]

__all__ = ["ColumnInfo", "PsuTrace", "describe_column", "read_psu_csv"]

_CURRENT_UNITS = {"a": 1.0, "amp": 1.0, "amps": 1.0, "ma": 1e-3, "ca": 1e-2, "ua": 1e-6, "ka": 1e3}
_VOLTAGE_UNITS = {"v": 1.0, "volt": 1.0, "volts": 1.0, "mv": 1e-3, "cv": 1e-2, "uv": 1e-6, "kv": 1e3}
_TIME_UNITS = {
    "s": 1.0,
    "sec": 1.0,
    "secs": 1.0,
    "seconds": 1.0,
    "ms": 1e-3,
    "us": 1e-6,
    "min": 60.0,
    "h": 3600.0,
}
_KNOWN_UNITS = {**_CURRENT_UNITS, **_VOLTAGE_UNITS, **_TIME_UNITS, "w": 1.0, "mw": 1e-3}

_CURRENT_WORDS = {
    "current",
    "curr",
    "amps",
    "amp",
    "ampere",
    "amperes",
    "i",
    "iactual",
    "iact",
    "imeas",
    "iout",
    "imon",
}
_VOLTAGE_WORDS = {
    "voltage",
    "volt",
    "volts",
    "v",
    "u",
    "uactual",
    "uact",
    "umeas",
    "uout",
    "vactual",
    "vmeas",
    "vout",
}
_EXCLUDE_WORDS = {
    "set", "iset", "uset", "vset", "setpoint", "target", "limit", "lim", "max", "min", "vmax", "imax",
    "vmin", "imin", "cutoff", "ocp", "ovp", "protect", "protection", "ser", "par", "servo", "cell",
    "ripple", "prog", "programmed", "cmd", "offset",
}  # fmt: skip
_NUMERIC_TIME_WORDS = {"time", "timestamp", "t", "elapsed", "seconds", "secs", "sec", "milliseconds", "millis",
                       "ms", "interval", "datetime"}  # fmt: skip
_INDEX_WORDS = {"sample", "samples", "index", "idx", "record", "no"}
_TIME_EXCLUDE = {"esc", "signal", "servo", "pulse", "period", "gps", "gpsutc", "utc"}

_CLOCK_RE = re.compile(r"^(\d{1,2}):(\d{2})(?::(\d{2}(?:[.,]\d+)?))?$")
_ISO_RE = re.compile(r"^\d{4}-\d{2}-\d{2}[T ]\d{1,2}:\d{2}")
_DATE_RES = (
    (re.compile(r"^(\d{4})-(\d{2})-(\d{2})$"), "ymd"),
    (re.compile(r"^(\d{1,2})\.(\d{1,2})\.(\d{4})$"), "dmy"),
    (re.compile(r"^(\d{4})/(\d{2})/(\d{2})$"), "ymd"),
)
_INTERVAL_RES = (
    re.compile(
        r"\b(?:sample|sampling|log|logging|record|recording)\s*(?:interval|period|time|rate)\s*[:=]?\s*"
        r"([0-9]*\.?[0-9]+(?:[eE][-+]?\d+)?)\s*(ms|s|sec|seconds|hz)?\b",
        re.IGNORECASE,
    ),
    re.compile(
        r"\b(?:interval|period)\s*[:=]\s*([0-9]*\.?[0-9]+(?:[eE][-+]?\d+)?)\s*(ms|s|sec|seconds|hz)?\b",
        re.IGNORECASE,
    ),
)
_DATE_LINE_RE = re.compile(r"\b(?:date|start(?:ed)?|time)\s*[:=]\s*(.+?)\s*$", re.IGNORECASE)
_CHANNEL_RES = (
    re.compile(r"\b(?:ch|channel|chan|output|outp|out|slot)\s*[_#]?\s*(\d+)"),
    re.compile(r"\.(\d+)$"),
    re.compile(r"\s(\d+)$"),
)


@dataclass(frozen=True, slots=True)
class ColumnInfo:
    """What a column name says about its content.

    Attributes
    ----------
    name : str
        The name as written in the file.
    base : str
        Lower-case name without the unit (``"current"`` for ``Current (mA)``).
    unit : str or None
        Lower-case unit from brackets, parentheses or a ``_unit`` suffix.
    scale : float
        Factor from the file's number to the SI value (0.001 for ``mA``,
        0.01 for ``Amps*100``).
    channel : int or None
        Output channel the column belongs to, where the name says.
    words : tuple of str
        Alphabetic words of ``base``.
    """

    name: str
    base: str
    unit: str | None
    scale: float
    channel: int | None
    words: tuple[str, ...]

    def current_score(self) -> int:
        """How much the name says "measured current" (0: not a current column)."""
        return _quantity_score(self, _CURRENT_WORDS, "current", _CURRENT_UNITS)

    def voltage_score(self) -> int:
        """How much the name says "measured voltage" (0: not a voltage column)."""
        return _quantity_score(self, _VOLTAGE_WORDS, "volt", _VOLTAGE_UNITS)

    def is_excluded(self) -> bool:
        """True for set-points, limits and other non-measurements."""
        return any(w in _EXCLUDE_WORDS or w.startswith("servo") or w.endswith("set") for w in self.words)


def _quantity_score(info: ColumnInfo, words: set[str], stem: str, units: Mapping[str, float]) -> int:
    if info.is_excluded():
        return 0
    score = 0
    if any(w in words or w.startswith(stem) or w.endswith(stem) for w in info.words):
        score += 2
    if info.unit is not None and info.unit in units:
        score += 1
    elif info.unit is not None and info.unit not in units:
        return 0  # named like a current but in W or mAh: not one
    return score


def describe_column(name: str) -> ColumnInfo:
    """Parse a column name into base, unit, scale and channel.

    Parameters
    ----------
    name : str
        Column name as written in the file.

    Returns
    -------
    ColumnInfo

    Examples
    --------
    >>> info = describe_column("output1_current_mA")
    >>> info.base, info.unit, info.scale, info.channel
    ('output1_current', 'ma', 0.001, 1)
    >>> describe_column("Amps*100").scale
    0.01
    """
    s = name.strip().strip('"').strip().replace("µ", "u").replace("μ", "u").lower()
    factor = 1.0
    m = re.search(r"\*\s*(\d+(?:\.\d+)?)\s*$", s)
    if m:
        factor = 1.0 / float(m.group(1))
        s = s[: m.start()].strip()
    unit: str | None = None
    m = re.search(r"[(\[]\s*([^()\[\]]*?)\s*[)\]]\s*$", s)
    if m:
        unit = m.group(1).strip() or None
        s = s[: m.start()].strip()
    else:
        m = re.search(r"[_\s]([a-z]{1,7})$", s)
        if m and m.group(1) in _KNOWN_UNITS:
            unit = m.group(1)
            s = s[: m.start()].strip()
    channel: int | None = None
    for rx in _CHANNEL_RES:
        cm = rx.search(s)
        if cm:
            channel = int(cm.group(1))
            break
    words = tuple(re.findall(r"[a-z]+", s))
    if unit is not None:
        factor *= _KNOWN_UNITS.get(unit, 1.0)
    return ColumnInfo(name=name, base=s, unit=unit, scale=factor, channel=channel, words=words)


@dataclass(frozen=True, slots=True)
class PsuTrace:
    """Current (and voltage) over time from a bench supply or power logger.

    Attributes
    ----------
    t_s : numpy.ndarray
        Sample times, float64 seconds since the first row, non-decreasing.
    current_a : numpy.ndarray
        Current, A (NaN where missing).
    voltage_v : numpy.ndarray
        Voltage, V (all NaN when the file has no voltage column).
    source : str
        The file as named by the user (empty for arrays).
    sha256 : str
        SHA-256 of the file's bytes (hex; empty for arrays).
    start_time : datetime or None
        Absolute time of the first row where the file says: timezone-aware
        (UTC) for epoch seconds, naive (the instrument's local wall clock) for
        date-times written without a zone.
    columns_used : Mapping[str, str]
        Role (``time``, ``voltage``, ``current``) -> the column name used.
    description : str
        One line saying which columns and units were used.
    columns : tuple of str
        Every column name of the file.
    warnings : tuple of str
        Rows dropped and other oddities, one sentence each.
    """

    t_s: FloatArray
    current_a: FloatArray
    voltage_v: FloatArray
    source: str = ""
    sha256: str = ""
    start_time: datetime | None = None
    columns_used: Mapping[str, str] = field(default_factory=dict)
    description: str = ""
    columns: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if len(self.current_a) != n or len(self.voltage_v) != n:
            raise ValueError(
                f"t_s has {n} samples, current_a {len(self.current_a)}, voltage_v {len(self.voltage_v)}"
            )

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def has_voltage(self) -> bool:
        """True when at least one voltage sample is finite."""
        return bool(np.isfinite(self.voltage_v).any())

    def to_pandas(self) -> pd.DataFrame:
        """Return ``t_s``, ``voltage_v``, ``current_a`` as a DataFrame."""
        import pandas as pd

        return pd.DataFrame({"t_s": self.t_s, "voltage_v": self.voltage_v, "current_a": self.current_a})


# --------------------------------------------------------------------------- splitting


def _decode(raw: bytes) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        try:
            return raw.decode("cp1252")
        except UnicodeDecodeError:
            return raw.decode("latin-1")


def _is_number(text: str, decimal_comma: bool) -> bool:
    s = text.strip()
    if not s:
        return False
    if decimal_comma:
        s = s.replace(",", ".")
    try:
        float(s)
    except ValueError:
        return False
    return True


def _split(line: str, delimiter: str | None) -> list[str]:
    if delimiter is None:
        return line.split()
    try:
        fields = next(csv.reader([line], delimiter=delimiter, skipinitialspace=True), [])
    except csv.Error:  # a field beyond the csv module's size limit (no real supply writes one)
        fields = line.split(delimiter)
    return [f.strip() for f in fields]


def _numeric_count(fields: Sequence[str], decimal_comma: bool) -> int:
    return sum(_is_number(f, decimal_comma) for f in fields)


def _choose_delimiter(lines: Sequence[str]) -> str | None:
    best: tuple[int, str | None] = (0, None)
    for delim in (",", ";", "\t"):
        counts: Counter[tuple[int, int]] = Counter()
        for line in lines:
            fields = _split(line, delim)
            n_num = _numeric_count(fields, decimal_comma=delim != ",")
            if n_num >= 2:
                counts[(len(fields), n_num)] += 1
        if not counts:
            continue
        (_width, n_num), n_lines = counts.most_common(1)[0]
        score = n_lines * n_num
        if score > best[0]:
            best = (score, delim)
    return best[1]


def _header_score(fields: Sequence[str]) -> int:
    score = 0
    for f in fields:
        info = describe_column(f)
        if info.current_score() or info.voltage_score():
            score += 2
        elif info.unit is not None or set(info.words) & (
            _NUMERIC_TIME_WORDS | _INDEX_WORDS | {"date", "yyyy", "hh"}
        ):
            score += 1
    return score


@dataclass(frozen=True, slots=True)
class _Table:
    header: list[str]
    rows: list[list[str]]
    preamble: list[str]
    decimal_comma: bool
    delimiter: str | None
    skipped: int


#: Most fields a supply CSV row may have (real exports have a few dozen at most).
MAX_COLUMNS = 1024
#: Longest line considered (longer ones are not supply data rows and are skipped).
MAX_LINE_CHARS = 64 * 1024
#: Absolute times (s since 1970) beyond this (2100-01-01) are not times.
MAX_EPOCH_S = 4_102_444_800.0


def _split_table(text: str, path: Path) -> _Table:
    lines = text.splitlines()
    n_long = sum(1 for ln in lines if len(ln) > MAX_LINE_CHARS)
    if n_long:
        lines = ["" if len(ln) > MAX_LINE_CHARS else ln for ln in lines]
    body = [(i, ln) for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise InputFileError(
            f"{path}: no data rows (the file is empty or all comments); export the log again."
        )
    delim = _choose_delimiter([ln for _, ln in body[:2000]])  # a sample decides
    sample = "\n".join(ln for _, ln in body[:200])
    decimal_comma = delim in (";", "\t") and re.search(r"\d,\d", sample) is not None
    split = {i: _split(ln, delim) for i, ln in body}
    data_idx = [i for i, f in split.items() if _numeric_count(f, decimal_comma) >= 2]
    if not data_idx:
        raise InputFileError(
            f"{path}: no rows with numbers found; it does not look like a supply log (CSV with time, "
            "voltage and current)."
        )
    width = Counter(len(split[i]) for i in data_idx).most_common(1)[0][0]
    if width > MAX_COLUMNS:
        raise InputFileError(
            f"{path}: its data rows have {width:,} fields; a supply log has a few columns (time, voltage, "
            f"current), at most {MAX_COLUMNS:,}: check the delimiter or export the log again."
        )
    first = next(i for i in data_idx if len(split[i]) == width)
    # header: nearest line above the first data row (comments included) that names quantities best
    best: tuple[int, int, list[str]] | None = None
    for j in range(first - 1, max(-1, first - 12), -1):
        ln = lines[j].strip()
        if not ln:
            continue
        is_comment = ln.startswith("#")
        if not is_comment and j in split and _numeric_count(split[j], decimal_comma) >= 2:
            break
        fields = _split(ln.lstrip("#").strip(), delim) if is_comment else split[j]
        fields_nonempty = [f for f in fields if f]
        if len(fields_nonempty) < 2 or len(set(fields_nonempty)) == 1:
            continue
        if not width - 3 <= len(fields) <= width + 1:
            continue
        score = _header_score(fields)
        if best is None or score > best[0]:
            best = (score, j, fields)
    if best is not None:
        header, header_line = best[2], best[1]
    else:
        header, header_line = [f"column {k + 1}" for k in range(width)], first - 1
    rows = [split[i] for i in data_idx if i > header_line and len(split[i]) == width]
    skipped = sum(1 for i in data_idx if i > header_line and len(split[i]) != width)
    header = [h.strip().strip('"').strip() for h in header]
    names: list[str] = []
    seen: Counter[str] = Counter()
    for k, h in enumerate(header):
        name = h or f"column {k + 1}"
        seen[name] += 1
        names.append(name if seen[name] == 1 else f"{name} ({seen[name]})")
    n = len(names)
    rows = [(r + [""] * (n - len(r)))[:n] for r in rows]
    preamble = [ln.strip().lstrip("#").strip() for ln in lines[: max(header_line, 0)]]
    preamble += [ln.strip().lstrip("#").strip() for ln in lines if ln.lstrip().startswith("#")]
    return _Table(names, rows, preamble, decimal_comma, delim, skipped + n_long)


# --------------------------------------------------------------------------- values


def _to_float(values: Sequence[str], decimal_comma: bool) -> FloatArray:
    out = np.full(len(values), np.nan)
    for k, v in enumerate(values):
        s = v.strip().replace(",", ".") if decimal_comma else v.strip()
        if not s:
            continue
        try:
            out[k] = float(s)
        except ValueError:
            continue
    return out


def _numeric_fraction(values: Sequence[str], decimal_comma: bool) -> float:
    nonempty = [v for v in values if v.strip()]
    if not nonempty:
        return 0.0
    return sum(_is_number(v, decimal_comma) for v in nonempty) / len(nonempty)


def _clock_seconds(values: Sequence[str]) -> FloatArray | None:
    out = np.full(len(values), np.nan)
    hits = 0
    for k, v in enumerate(values):
        m = _CLOCK_RE.match(v.strip())
        if m:
            sec = float(m.group(3).replace(",", ".")) if m.group(3) else 0.0
            out[k] = int(m.group(1)) * 3600 + int(m.group(2)) * 60 + sec
            hits += 1
    if hits < 0.9 * max(1, sum(1 for v in values if v.strip())):
        return None
    # wrap past midnight
    for k in range(1, len(out)):
        if np.isfinite(out[k]) and np.isfinite(out[k - 1]) and out[k] < out[k - 1] - 43200:
            out[k:] += 86400.0
    return out


def _dates(values: Sequence[str]) -> list[datetime | None] | None:
    out: list[datetime | None] = []
    hits = 0
    for v in values:
        s = v.strip()
        d: datetime | None = None
        for rx, order in _DATE_RES:
            m = rx.match(s)
            if m:
                a, b, c = (int(g) for g in m.groups())
                y, mo, da = (a, b, c) if order == "ymd" else (c, b, a)
                try:
                    d = datetime(y, mo, da)
                except ValueError:
                    d = None
                break
        hits += d is not None
        out.append(d)
    if hits < 0.9 * max(1, sum(1 for v in values if v.strip())):
        return None
    return out


def _iso_datetimes(values: Sequence[str]) -> pd.Series | None:
    import pandas as pd

    nonempty = [v for v in values if v.strip()]
    if not nonempty or sum(bool(_ISO_RE.match(v.strip())) for v in nonempty) < 0.9 * len(nonempty):
        return None
    parsed = pd.to_datetime(pd.Series(list(values)).str.strip(), format="ISO8601", errors="coerce")
    if parsed.notna().sum() < 0.9 * len(nonempty):
        return None
    return parsed


@dataclass(frozen=True, slots=True)
class _Time:
    t_s: FloatArray
    start: datetime | None
    column: str
    how: str


def _preamble_interval(preamble: Sequence[str]) -> float | None:
    for line in preamble:
        for rx in _INTERVAL_RES:
            m = rx.search(line)
            if m:
                value = float(m.group(1))
                unit = (m.group(2) or "s").lower()
                if unit == "hz":
                    return 1.0 / value if value > 0 else None
                return value * (1e-3 if unit == "ms" else 1.0)
    return None


def _preamble_start(preamble: Sequence[str]) -> datetime | None:
    for line in preamble:
        m = _DATE_LINE_RE.search(line.strip().strip('"'))
        if not m:
            continue
        text = " ".join(m.group(1).strip().strip('"').split())
        for fmt in ("%a %b %d %H:%M:%S %Y", "%Y-%m-%d %H:%M:%S", "%d.%m.%Y %H:%M:%S", "%Y-%m-%dT%H:%M:%S"):
            try:
                return datetime.strptime(text, fmt)
            except ValueError:
                continue
        try:
            return datetime.fromisoformat(text)
        except ValueError:
            continue
    return None


def _numeric_time(name: str, values: FloatArray) -> tuple[FloatArray, datetime | None, str]:
    info = describe_column(name)
    if info.unit in _TIME_UNITS:
        scale, unit = _TIME_UNITS[info.unit], info.unit
    elif set(info.words) & {"milliseconds", "millis", "ms", "interval"}:
        scale, unit = 1e-3, "ms"
    else:
        scale, unit = 1.0, "s"
    seconds = values * scale
    finite = seconds[np.isfinite(seconds)]
    t0 = float(finite[0]) if finite.size else 0.0
    if not abs(t0) <= MAX_EPOCH_S:
        raise InputFileError(
            f"time column {name!r} starts at {t0:g} s, which is neither a time since the start nor a date "
            "before 2100; pick the time column with --time-col."
        )
    if t0 > 1e8:  # seconds since 1970: an absolute time
        return seconds - t0, datetime.fromtimestamp(t0, tz=UTC), f"Unix epoch, {unit}"
    return seconds - t0, None, f"{unit}, relative"


def _resolve_time(
    table: _Table, text_cols: Mapping[str, list[str]], num_cols: Mapping[str, FloatArray], forced: str | None
) -> _Time:
    n = len(table.rows)
    infos = {name: describe_column(name) for name in table.header}

    def from_strings(name: str) -> _Time | None:
        values = text_cols[name]
        iso = _iso_datetimes(values)
        if iso is not None:
            first = iso.dropna().iloc[0]
            t = ((iso - first).dt.total_seconds()).to_numpy(dtype=np.float64)
            tz = "UTC" if first.tzinfo is not None else "local, no time zone"
            return _Time(t, first.to_pydatetime(), name, f"ISO date-time ({tz})")
        clock = _clock_seconds(values)
        if clock is not None:
            finite = clock[np.isfinite(clock)]
            # a date column beside it makes the clock absolute
            for other in table.header:
                if other == name:
                    continue
                dates = _dates(text_cols[other])
                if dates is None:
                    continue
                day0 = next(d for d in dates if d is not None)
                abs_s = np.array(
                    [
                        ((d - day0).total_seconds() if d is not None else np.nan) + c
                        for d, c in zip(dates, clock, strict=True)
                    ]
                )
                ok = abs_s[np.isfinite(abs_s)]
                start = day0 + timedelta(seconds=float(ok[0]))
                return _Time(abs_s - ok[0], start, f"{other} + {name}", "date + clock (local, no time zone)")
            return _Time(clock - finite[0], None, name, "HH:MM:SS (elapsed or time of day)")
        return None

    if forced is not None:
        if _numeric_fraction(text_cols[forced], table.decimal_comma) >= 0.5:
            t, start, how = _numeric_time(forced, num_cols[forced])
            return _Time(t, start, forced, how)
        got = from_strings(forced)
        if got is None:
            raise InputFileError(
                f"time column {forced!r} holds neither numbers nor date-times (first value "
                f"{text_cols[forced][0]!r}); pick another with --time-col."
            )
        return got

    numeric = [
        name
        for name in table.header
        if _numeric_fraction(text_cols[name], table.decimal_comma) >= 0.9
        and set(infos[name].words) & _NUMERIC_TIME_WORDS
        and not set(infos[name].words) & _TIME_EXCLUDE
        and not infos[name].current_score()
        and not infos[name].voltage_score()
    ]
    if numeric:
        name = numeric[0]
        t, start, how = _numeric_time(name, num_cols[name])
        return _Time(t, start, name, how)
    for name in table.header:
        if (
            _numeric_fraction(text_cols[name], table.decimal_comma) < 0.5
            and not set(infos[name].words) & _TIME_EXCLUDE
        ):
            got = from_strings(name)
            if got is not None:
                return got
    interval = _preamble_interval(table.preamble)
    index = [
        name
        for name in table.header
        if set(infos[name].words) & _INDEX_WORDS
        and _numeric_fraction(text_cols[name], table.decimal_comma) >= 0.9
    ]
    if interval is not None:
        start = _preamble_start(table.preamble)
        if index:
            idx = num_cols[index[0]]
            return _Time(
                (idx - idx[0]) * interval, start, index[0], f"sample index × {interval:g} s (preamble)"
            )
        return _Time(
            np.arange(n, dtype=np.float64) * interval,
            start,
            "(row number)",
            f"row × {interval:g} s (preamble)",
        )
    raise InputFileError(
        f"no time column found (columns: {', '.join(table.header)}) and no sample interval in the preamble; "
        "name the time column with --time-col."
    )


# --------------------------------------------------------------------------- columns


def _find_column(names: Sequence[str], wanted: str, path: Path, option: str) -> str:
    for name in names:
        if name == wanted:
            return name
    for name in names:
        if name.lower() == wanted.strip().lower():
            return name
    raise CalibrationError(
        f"{path}: no column named {wanted!r} for {option}; its columns are {', '.join(repr(c) for c in names)}."
    )


def _pick(
    candidates: Sequence[tuple[str, int, int | None]], channel: int | None, prefer_channel: int | None
) -> str | None:
    """Pick among (name, score, channel): requested channel, else channel 1 / lowest, then best score."""
    if channel is not None:
        candidates = [c for c in candidates if c[2] in (channel, None)]
        with_channel = [c for c in candidates if c[2] == channel]
        if with_channel:
            candidates = with_channel
    if not candidates:
        return None

    def key(c: tuple[str, int, int | None]) -> tuple[int, int, int]:
        ch = c[2]
        ch_rank = 0 if ch is None or ch == prefer_channel else 1 + ch
        return (ch_rank, -c[1], 0)

    return sorted(candidates, key=key)[0][0]


def read_psu_csv(
    path: str | PathLike[str],
    *,
    time_col: str | None = None,
    voltage_col: str | None = None,
    current_col: str | None = None,
    channel: int | None = None,
) -> PsuTrace:
    """Read a bench supply's CSV log, detecting its time, voltage and current columns.

    Parameters
    ----------
    path : path-like
        The CSV (any of the layouts described in the module docstring).
    time_col, voltage_col, current_col : str, optional
        Use these columns (exact name, or case-insensitive) instead of
        detecting them; units are still read from the name (``current_mA``).
    channel : int, optional
        Output channel to read where the file has per-channel columns;
        default channel 1 (or the lowest present).

    Returns
    -------
    PsuTrace
        ``t_s`` in seconds from the first row, ``voltage_v`` in V,
        ``current_a`` in A.

    Raises
    ------
    InputFileError
        The file is missing, empty, has no numeric rows, no recognisable
        current (or time) column. The message names the file and lists the
        columns it has.
    CalibrationError
        A column named by ``time_col``/``voltage_col``/``current_col``, or
        the ``channel``, does not exist; the message lists those that do.
    """
    p = Path(path)
    if not p.exists():
        raise InputFileError(f"{p}: no such file; check the path to the supply's CSV.")
    check_regular_file(p, "supply CSV")
    if p.is_dir():
        raise InputFileError(f"{p}: is a directory, not a supply CSV.")
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise InputFileError(f"{p}: cannot be read ({err.strerror}); check its permissions.") from err
    if not raw.strip():
        raise InputFileError(f"{p}: the file is empty; export the supply's log again.")
    sha = hashlib.sha256(raw).hexdigest()
    table = _split_table(_decode(raw), p)
    if not table.rows:
        raise InputFileError(f"{p}: no data rows below the header; export the supply's log again.")
    names = table.header
    text_cols = {name: [r[k] for r in table.rows] for k, name in enumerate(names)}
    num_cols = {name: _to_float(text_cols[name], table.decimal_comma) for name in names}
    infos = {name: describe_column(name) for name in names}
    numeric_ok = {name: _numeric_fraction(text_cols[name], table.decimal_comma) >= 0.5 for name in names}
    warnings: list[str] = []
    if table.skipped:
        warnings.append(f"{p}: {table.skipped} rows with a different number of fields were skipped.")

    present = sorted(  # channels of the supply's outputs (a "Servo 2" column is no output)
        {
            i.channel
            for i in infos.values()
            if i.channel is not None and (i.current_score() or i.voltage_score())
        }
    )
    if channel is not None and channel not in present and (present or channel != 1):
        listed = f"its channels are {', '.join(map(str, present))}" if present else "it has one output"
        raise CalibrationError(
            f"{p}: no channel {channel} for --channel; {listed} (columns {', '.join(repr(c) for c in names)})."
        )
    if current_col is not None:
        cur_name = _find_column(names, current_col, p, "--current-col")
    else:
        cands = [(n, infos[n].current_score(), infos[n].channel) for n in names if numeric_ok[n]]
        cur_pick = _pick([c for c in cands if c[1] > 0], channel, 1)
        if cur_pick is None:
            where = f" for channel {channel}" if channel is not None else ""
            raise InputFileError(
                f"{p}: no current column found{where}; its columns are "
                f"{', '.join(repr(c) for c in names)}; name the current column with --current-col."
            )
        cur_name = cur_pick
    cur_channel = infos[cur_name].channel
    if voltage_col is not None:
        volt_name: str | None = _find_column(names, voltage_col, p, "--voltage-col")
    else:
        vcands = [
            (n, infos[n].voltage_score(), infos[n].channel) for n in names if numeric_ok[n] and n != cur_name
        ]
        volt_name = _pick(
            [c for c in vcands if c[1] > 0], channel, cur_channel if cur_channel is not None else 1
        )
        if volt_name is None:
            warnings.append(f"{p}: no voltage column found; idle power will use the bench log's voltage.")
    forced_time = _find_column(names, time_col, p, "--time-col") if time_col is not None else None
    try:
        tinfo = _resolve_time(table, text_cols, num_cols, forced_time)
    except InputFileError as err:
        raise InputFileError(f"{p}: {err}") from None

    current = num_cols[cur_name] * infos[cur_name].scale
    voltage = (
        num_cols[volt_name] * infos[volt_name].scale
        if volt_name is not None
        else np.full(len(current), np.nan)
    )
    t = tinfo.t_s
    ok_t = np.isfinite(t)
    if not ok_t.all():
        warnings.append(f"{p}: {int((~ok_t).sum())} rows without a readable time were dropped.")
        t, current, voltage = t[ok_t], current[ok_t], voltage[ok_t]
    if t.size and np.any(np.diff(t) < 0):
        # a row or two out of place is damage (a time that lost digits); many are an unsorted export
        keep = ordered_mask(t)
        n_bad = int((~keep).sum())
        if n_bad <= max(2, t.size // 100) and keep.sum() >= 2:
            t, current, voltage = t[keep], current[keep], voltage[keep]
            warnings.append(
                f"{p}: {n_bad} rows have a time out of order with the rows around them (damaged time stamps) "
                "and were dropped."
            )
        else:
            order = np.argsort(t, kind="stable")
            t, current, voltage = t[order], current[order], voltage[order]
            warnings.append(f"{p}: time goes backwards in places; the rows were sorted by time.")
    if t.size:
        t = t - t[0]
    n_missing = int((~np.isfinite(current)).sum())
    if n_missing:
        warnings.append(f"{p}: {n_missing} of {len(current)} current readings are missing (kept as gaps).")
    if np.isfinite(current).sum() < 2:
        raise InputFileError(f"{p}: column {cur_name!r} has fewer than two current readings.")

    used = {"time": tinfo.column, "current": cur_name}
    parts = [f"time from {tinfo.column!r} ({tinfo.how})"]
    if volt_name is not None:
        used["voltage"] = volt_name
        parts.append(f"voltage from {volt_name!r} (× {_fmt_scale(infos[volt_name].scale)} → V)")
    parts.append(f"current from {cur_name!r} (× {_fmt_scale(infos[cur_name].scale)} → A)")
    return PsuTrace(
        t_s=np.ascontiguousarray(t, dtype=np.float64),
        current_a=np.ascontiguousarray(current, dtype=np.float64),
        voltage_v=np.ascontiguousarray(voltage, dtype=np.float64),
        source=str(path),
        sha256=sha,
        start_time=tinfo.start,
        columns_used=used,
        description="; ".join(parts),
        columns=tuple(names),
        warnings=tuple(warnings),
    )


def _fmt_scale(scale: float) -> str:
    if scale == 1.0:
        return "1"
    exp = math.log10(scale)
    if abs(exp - round(exp)) < 1e-12:
        return f"1e{round(exp)}"
    return f"{scale:g}"
