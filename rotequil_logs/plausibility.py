"""Plausibility checks: numbers a log reports that cannot be measurements of a flying multirotor.

A reader turns whatever a log holds into canonical streams; it does not ask
whether the values make sense. :func:`plausibility_warnings` does, for every
battery stream, and returns one sentence per doubt, naming the stream (and
the topic it came from) and the value:

* the battery says it is **disconnected** (PX4 ``battery_status.connected``
  is 0 in every sample): its voltage and current are not the flight's;
* a **voltage per cell** below :data:`MIN_CELL_V` or above
  :data:`MAX_CELL_V` in more than :data:`OUT_OF_RANGE_FRACTION` of the
  samples, for the cell count given, logged (``BAT1_N_CELLS``) or inferred
  from the highest voltage;
* a **negative mean current** (current is positive on discharge: a flight
  cannot charge its battery throughout; the sign or the offset is wrong);
* a current **constant to the last digit** over at least
  :data:`MIN_CONSTANT_SAMPLES` samples (no sensor, or a firmware override);
* a **power above what the motors could draw** (``max_power_w``, default
  :data:`DEFAULT_MAX_POWER_W`).

Examples
--------
>>> import numpy as np
>>> from pathlib import Path
>>> from rotequil_logs.streams import FlightLog, Provenance, Stream
>>> t = np.arange(0.0, 20.0, 0.1)
>>> bat = Stream("battery[0]", t, {"voltage_v": np.full(t.size, 15.8), "current_a": np.full(t.size, -11.2)},
...              Provenance("f.bin", "", "BAT", {}))
>>> log = FlightLog(source=Path("f.bin"), format="dataflash", sha256="", duration_s=20.0,
...                 streams={"battery[0]": bat})
>>> for w in plausibility_warnings(log):
...     print(w)
battery[0] (BAT): the mean current_a is -11.200 A, negative: current is positive while the battery discharges, so the sensor's sign or offset is wrong and power and energy from it are meaningless.
battery[0] (BAT): current_a is -11.200 A in every one of its 200 samples; a current that never changes in the last digit is not a measurement (no sensor, or a firmware override).
"""

from __future__ import annotations

import math
import re

import numpy as np
import numpy.typing as npt

from .stats import time_weighted_mean
from .streams import FlightLog, Stream

__all__ = [
    "DEFAULT_MAX_POWER_W",
    "MAX_CELL_V",
    "MIN_CELL_V",
    "battery_disconnected",
    "plausibility_warnings",
]

#: Lowest plausible voltage of one lithium cell under load, V.
MIN_CELL_V = 2.5
#: Highest plausible voltage of one lithium cell (LiHV charges to 4.35 V), V.
MAX_CELL_V = 4.5
#: Cell voltage used to infer the cell count from the highest voltage seen, V.
INFER_CELL_V = 4.25
#: Share of samples outside the cell-voltage range that raises a warning.
OUT_OF_RANGE_FRACTION = 0.01
#: A mean current below this is "negative" (A); smaller means are sensor noise around zero.
NEGATIVE_CURRENT_A = -0.01
#: Fewest finite samples for "constant to the last digit" to mean anything.
MIN_CONSTANT_SAMPLES = 10
#: Ceiling on electrical power when the vehicle's own is not given, W: more than any
#: multirotor this tool is meant for (a few kg, 4–8 motors on up to 12 cells) can draw.
DEFAULT_MAX_POWER_W = 10_000.0

FloatArray = npt.NDArray[np.float64]


def _finite(values: npt.ArrayLike) -> FloatArray:
    v = np.asarray(values, dtype=np.float64)
    return v[np.isfinite(v)]


def _label(stream: Stream) -> str:
    topic = stream.provenance.topic
    return f"{stream.name} ({topic})" if topic and topic != stream.name else stream.name


def battery_disconnected(stream: Stream) -> bool:
    """True when a battery stream's ``connected`` column is 0 in every sample that has one."""
    if "connected" not in stream.columns:
        return False
    c = _finite(stream.columns["connected"])
    return bool(c.size) and bool(np.all(c < 0.5))


def _cells_parameter(log: FlightLog, stream: Stream) -> tuple[int, str] | None:
    m = re.fullmatch(r"battery\[(\d+)\]", stream.name)
    names = [f"BAT{int(m.group(1)) + 1}_N_CELLS"] if m else []
    names.append("BAT_N_CELLS")
    for name in names:
        value = log.parameters.get(name)
        if isinstance(value, int | float) and not isinstance(value, bool) and value >= 1:
            return int(value), f"the log's parameter {name}"
    return None


def _cell_count(log: FlightLog, stream: Stream, volts: FloatArray, cells: int | None) -> tuple[int, str]:
    if cells is not None:
        return cells, "configured"
    logged = _cells_parameter(log, stream)
    if logged is not None:
        return logged
    high = float(np.percentile(volts, 99))
    return max(1, math.ceil(high / INFER_CELL_V)), f"inferred from its highest voltages, ~{high:.2f} V"


def _voltage_warnings(log: FlightLog, stream: Stream, cells: int | None) -> list[str]:
    if "voltage_v" not in stream.columns:
        return []
    v = _finite(stream.columns["voltage_v"])
    if v.size == 0:
        return []
    n, how = _cell_count(log, stream, v, cells)
    out = []
    low, high = v < MIN_CELL_V * n, v > MAX_CELL_V * n
    for mask, word, limit, extreme in (
        (low, "below", MIN_CELL_V, float(v.min())),
        (high, "above", MAX_CELL_V, float(v.max())),
    ):
        share = float(mask.mean())
        if share > OUT_OF_RANGE_FRACTION:
            out.append(
                f"{_label(stream)}: voltage_v is {word} {limit} V per cell in {100 * share:.0f} % of the samples "
                f"({'lowest' if word == 'below' else 'highest'} {extreme:.3f} V = {extreme / n:.3f} V per cell "
                f"for {n} cell{'s' if n != 1 else ''}, {how}); that is not a charged lithium pack in use: check the cell count, "
                "the voltage scale or the wiring."
            )
    return out


def _current_warnings(stream: Stream) -> list[str]:
    out: list[str] = []
    cols = stream.columns
    for col in ("current_a", "current_true_a"):
        if col not in cols:
            continue
        mean = time_weighted_mean(stream.t_s, cols[col])
        if math.isfinite(mean) and mean < NEGATIVE_CURRENT_A:
            what = "calibrated " if col == "current_true_a" else ""
            out.append(
                f"{_label(stream)}: the mean {what}{col} is {mean:.3f} A, negative: current is positive while "
                "the battery discharges, so the sensor's sign or offset is wrong and power and energy from it "
                "are meaningless."
            )
            break  # the calibrated current of a negative sensor says nothing new
    if "current_a" in cols:
        c = _finite(cols["current_a"])
        if c.size >= MIN_CONSTANT_SAMPLES and bool(np.all(c == c[0])):
            out.append(
                f"{_label(stream)}: current_a is {float(c[0]):.3f} A in every one of its {c.size} samples; "
                "a current that never changes in the last digit is not a measurement (no sensor, or a "
                "firmware override)."
            )
    return out


def _power_warnings(stream: Stream, max_power_w: float) -> list[str]:
    cols = stream.columns
    if "power_w" in cols:
        power, name = np.asarray(cols["power_w"], dtype=np.float64), "power_w"
    elif "voltage_v" in cols and "current_a" in cols:
        power, name = cols["voltage_v"] * cols["current_a"], "voltage_v × current_a"
    else:
        return []
    p = _finite(power)
    if p.size == 0:
        return []
    peak = float(p.max())
    if peak <= max_power_w:
        return []
    share = float(np.mean(p > max_power_w))
    return [
        f"{_label(stream)}: {name} reaches {peak:.1f} W ({100 * share:.1f} % of the samples above "
        f"{max_power_w:g} W), more than the motors could draw; the voltage or current scale is wrong "
        "or those samples are damaged."
    ]


def plausibility_warnings(
    log: FlightLog, *, cells: int | None = None, max_power_w: float | None = None
) -> list[str]:
    """One sentence per implausible battery reading of a log.

    Parameters
    ----------
    log : FlightLog
        A canonical log (before or after
        :func:`rotequil_logs.calibration.apply_to_log`; with ``power_w`` the
        calibrated power is checked).
    cells : int, optional
        Cells in series of the flight pack; default the log's
        ``BAT<n>_N_CELLS`` parameter, else inferred from the highest
        voltage (``ceil(V / 4.25)``).
    max_power_w : float, optional
        Most electrical power the vehicle's motors can draw, W; default
        :data:`DEFAULT_MAX_POWER_W`.

    Returns
    -------
    list of str
        Warnings, each naming the stream, its topic and the value; empty
        when nothing is implausible or the log has no battery.

    Raises
    ------
    ValueError
        ``cells`` below 1 or ``max_power_w`` not a positive number.
    """
    if cells is not None and cells < 1:
        raise ValueError(f"cells must be at least 1, got {cells}")
    limit = DEFAULT_MAX_POWER_W if max_power_w is None else float(max_power_w)
    if not limit > 0:
        raise ValueError(f"max_power_w must be a positive number of watts, got {max_power_w}")
    out: list[str] = []
    for stream in log.streams_of("battery"):
        if battery_disconnected(stream):
            v = _finite(stream.columns.get("voltage_v", np.empty(0)))
            volts = (
                f"; its voltage, {float(v.min()):.3f}–{float(v.max()):.3f} V, is not the pack's"
                if v.size
                else ""
            )
            out.append(
                f"{_label(stream)}: the battery reports connected = 0 in all {len(stream)} samples{volts}; "
                "its readings are not a measurement of the flight's battery."
            )
            continue
        out += _voltage_warnings(log, stream, cells)
        out += _current_warnings(stream)
        out += _power_warnings(stream, limit)
    return out
