"""Apply a calibration record to flight data: true current, power, propulsion power, energy.

For each battery stream with a ``current_a`` column:

* ``current_true_a = slope × current_a + offset_a``  (A)
* ``power_w = voltage_v × current_true_a``  (W, electrical)
* ``power_prop_w = power_w − idle_power_w``  (W, what the rotors get)

Without a record, :func:`identity_calibration` gives slope 1, offset 0 and
zero idle power (callers should say so). Energy and charge are integrated
from calibrated samples with :func:`rotequil_logs.stats.integrate`
(trapezoid, time-weighted, gaps not bridged) over the whole stream or any
time range — never from the firmware's ``discharged_mah``.

Examples
--------
>>> import numpy as np
>>> t = np.array([0.0, 1800.0, 3600.0])
>>> energy_wh(t, np.array([100.0, 100.0, 100.0]), gap_s=3600.0)
100.0
>>> charge_mah(t, np.array([2.0, 2.0, 2.0]), gap_s=3600.0)
2000.0
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import CalibrationError
from ..stats import integrate, time_weighted_mean
from ..streams import FlightLog, Stream
from .record import Calibration

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "BatteryEnergy",
    "apply_calibration",
    "apply_to_log",
    "battery_energy",
    "calibration_warnings",
    "charge_mah",
    "check_vehicle",
    "coverage_warning",
    "energy_wh",
    "identity_calibration",
    "true_current",
]

#: Fraction of flight samples outside the bench range that triggers :func:`coverage_warning`.
COVERAGE_FRACTION = 0.01
#: Margin beyond the bench range still counted as covered (fraction of its upper end).
COVERAGE_MARGIN = 0.02


def identity_calibration(vehicle: str = "") -> Calibration:
    """The "no calibration" record: slope 1, offset 0 A, idle power 0 W.

    Examples
    --------
    >>> identity_calibration("quad1").is_identity
    True
    """
    return Calibration(
        vehicle=vehicle,
        slope=1.0,
        offset_a=0.0,
        idle_power_w=0.0,
        idle_source="none (no calibration record: identity map, zero idle power)",
        fit_method="identity (no calibration)",
    )


def true_current(current_a: npt.ArrayLike, calibration: Calibration) -> FloatArray:
    """``slope × current_a + offset_a``, A (NaN stays NaN)."""
    i = np.asarray(current_a, dtype=np.float64)
    return calibration.slope * i + calibration.offset_a


def apply_calibration(stream: Stream, calibration: Calibration) -> Stream:
    """Add ``current_true_a``, ``power_w`` and ``power_prop_w`` to a battery stream.

    Parameters
    ----------
    stream : Stream
        A ``battery[...]`` stream with ``current_a`` (and ``voltage_v`` for
        the power columns; without it they are NaN).
    calibration : Calibration
        The record (or :func:`identity_calibration`).

    Returns
    -------
    Stream
        A new stream with the three columns added (existing columns kept).

    Raises
    ------
    CalibrationError
        The stream has no ``current_a`` column.
    """
    if "current_a" not in stream.columns:
        raise CalibrationError(
            f"stream {stream.name} has no current_a column to calibrate; it has {', '.join(stream.columns)}."
        )
    cur = true_current(stream.columns["current_a"], calibration)
    volt = stream.columns.get("voltage_v")
    power = volt * cur if volt is not None else np.full(cur.shape, np.nan)
    prop = power - calibration.idle_power_w
    columns = {**dict(stream.columns), "current_true_a": cur, "power_w": power, "power_prop_w": prop}
    src = dict(stream.provenance.fields)
    how = "identity (no calibration)" if calibration.is_identity else f"calibration {calibration.vehicle!r}"
    src["current_true_a"] = f"{calibration.slope!r} * current_a + {calibration.offset_a!r} ({how})"
    src["power_w"] = "voltage_v * current_true_a"
    src["power_prop_w"] = f"power_w - {calibration.idle_power_w!r} (idle power)"
    prov = dataclasses.replace(stream.provenance, fields=src)
    return dataclasses.replace(stream, columns=columns, provenance=prov)


def apply_to_log(log: FlightLog, calibration: Calibration) -> FlightLog:
    """Apply :func:`apply_calibration` to every battery stream of a log that has ``current_a``."""
    streams = {
        name: apply_calibration(s, calibration) if s.kind == "battery" and "current_a" in s.columns else s
        for name, s in log.streams.items()
    }
    return dataclasses.replace(log, streams=streams)


def calibration_warnings(calibration: Calibration, *, record: str = "") -> list[str]:
    """The record's own warnings, to repeat wherever it is applied (every ingest).

    A record keeps what was doubtful about its fit. One that failed its own
    checks (R² < 0.995, fewer than 4 plateaus, curvature) was written only
    with ``calibrate --accept-warnings``; those sentences say so.

    Parameters
    ----------
    calibration : Calibration
        The record applied.
    record : str
        Its file, for the messages.

    Returns
    -------
    list of str
        One sentence per warning of the record, naming the vehicle (and the
        file); empty for the identity record and for a clean fit.

    Examples
    --------
    >>> c = Calibration(vehicle="q", slope=0.9, offset_a=0.1, warnings=("R² = 0.3600 is below 0.995.",),
    ...                 failed_checks=("R² = 0.3600 is below 0.995.",))
    >>> calibration_warnings(c)
    ["calibration of 'q', written despite failed checks (--accept-warnings): R² = 0.3600 is below 0.995."]
    """
    if calibration.is_identity:
        return []
    where = f" ({record})" if record else ""
    failed = set(calibration.failed_checks)
    ordered = [*calibration.failed_checks, *(w for w in calibration.warnings if w not in failed)]
    out = []
    for w in dict.fromkeys(ordered):
        how = ", written despite failed checks (--accept-warnings)" if w in failed else ""
        out.append(f"calibration of {calibration.vehicle!r}{where}{how}: {w}")
    return out


def check_vehicle(
    calibration: Calibration, vehicle: str | None, *, force: bool = False, source: str = ""
) -> None:
    """Refuse a record made for another vehicle name unless forced.

    Superseded by :func:`rotequil_logs.calibration.check_calibration_vehicle`,
    which also compares the log's own vehicle id and returns the warning of
    a forced case.

    Raises
    ------
    CalibrationError
        ``vehicle`` is given, differs from the record's, and ``force`` is False.
    """
    if vehicle is None or force or calibration.is_identity or calibration.vehicle == vehicle:
        return
    where = f"{source}: " if source else ""
    raise CalibrationError(
        f"{where}the calibration record is for vehicle {calibration.vehicle!r}, not {vehicle!r}; "
        "pass the right record or force it."
    )


def coverage_warning(calibration: Calibration, flight_current_a: npt.ArrayLike) -> str | None:
    """A sentence when a flight's reported currents go beyond the bench range, else None.

    Parameters
    ----------
    calibration : Calibration
        The record applied.
    flight_current_a : array_like
        The flight's *reported* (uncalibrated) current, A.

    Returns
    -------
    str or None
        The warning when more than 1 % of the finite samples fall outside
        ``current_range_a`` widened by 2 % of its upper end; None when
        covered, for the identity record, or without samples.

    Examples
    --------
    >>> c = Calibration(vehicle="q", slope=1.0, offset_a=0.0, current_range_a=(0.4, 10.0))
    >>> coverage_warning(c, [5.0, 6.0, 7.0]) is None
    True
    >>> print(coverage_warning(c, [5.0, 14.0]))
    flight currents reach 5.00–14.00 A but the bench calibration of 'q' covers 0.40–10.00 A; 50 % of the samples are outside it, where the linear map is extrapolated.
    """
    if calibration.current_range_a is None or calibration.is_identity:
        return None
    i = np.asarray(flight_current_a, dtype=np.float64)
    i = i[np.isfinite(i)]
    if i.size == 0:
        return None
    lo, hi = calibration.current_range_a
    margin = COVERAGE_MARGIN * max(abs(hi), abs(lo))
    outside = float(np.mean((i < lo - margin) | (i > hi + margin)))
    if outside <= COVERAGE_FRACTION:
        return None
    return (
        f"flight currents reach {float(i.min()):.2f}–{float(i.max()):.2f} A but the bench calibration of "
        f"{calibration.vehicle!r} covers {lo:.2f}–{hi:.2f} A; {100 * outside:.0f} % of the samples are "
        "outside it, where the linear map is extrapolated."
    )


def _measured(t_s: npt.ArrayLike, y: npt.ArrayLike, t_start_s: float | None, t_end_s: float | None) -> bool:
    """True when ``y`` has a finite sample in the range (touching its ends counts)."""
    t = np.asarray(t_s, dtype=np.float64)
    ok = np.isfinite(np.asarray(y, dtype=np.float64))
    if t_start_s is not None:
        ok &= t >= t_start_s
    if t_end_s is not None:
        ok &= t <= t_end_s
    return bool(ok.any())


def energy_wh(
    t_s: npt.ArrayLike,
    power_w: npt.ArrayLike,
    t_start_s: float | None = None,
    t_end_s: float | None = None,
    *,
    gap_s: float | None = None,
) -> float:
    """Energy, Wh: the time integral of power, not bridging gaps.

    Parameters
    ----------
    t_s : array_like
        Sample times, s.
    power_w : array_like
        Power, W (NaN ends a run).
    t_start_s, t_end_s : float, optional
        Integrate only over this range, s.
    gap_s : float, optional
        Longest interval joined, s; default
        :func:`rotequil_logs.stats.gap_threshold_s` (1 s, or 3 × the median
        interval for slow streams).

    Returns
    -------
    float
        Wh; NaN when power has no finite sample in the range (a signal never
        measured has no energy, not zero energy).
    """
    if not _measured(t_s, power_w, t_start_s, t_end_s):
        return math.nan
    return integrate(t_s, power_w, gap_s=gap_s, t_start_s=t_start_s, t_end_s=t_end_s) / 3600.0


def charge_mah(
    t_s: npt.ArrayLike,
    current_a: npt.ArrayLike,
    t_start_s: float | None = None,
    t_end_s: float | None = None,
    *,
    gap_s: float | None = None,
) -> float:
    """Charge, mAh: the time integral of current (A·s / 3.6), not bridging gaps.

    Parameters are as for :func:`energy_wh`, with current in A; NaN when the
    current has no finite sample in the range.
    """
    if not _measured(t_s, current_a, t_start_s, t_end_s):
        return math.nan
    return integrate(t_s, current_a, gap_s=gap_s, t_start_s=t_start_s, t_end_s=t_end_s) / 3.6


@dataclass(frozen=True, slots=True)
class BatteryEnergy:
    """Energy figures of one calibrated battery stream over a time range.

    Attributes
    ----------
    energy_wh : float
        ∫ power_w dt, Wh.
    energy_prop_wh : float
        ∫ power_prop_w dt, Wh.
    charge_mah : float
        ∫ current_true_a dt, mAh.
    power_mean_w : float
        Time-weighted mean electrical power, W.
    power_prop_mean_w : float
        Time-weighted mean propulsion power, W.
    current_mean_a : float
        Time-weighted mean true current, A.
    """

    energy_wh: float
    energy_prop_wh: float
    charge_mah: float
    power_mean_w: float
    power_prop_mean_w: float
    current_mean_a: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (non-finite values become None)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = float(getattr(self, f.name))
            out[f.name] = v if math.isfinite(v) else None
        return out


def battery_energy(
    stream: Stream,
    t_start_s: float | None = None,
    t_end_s: float | None = None,
    *,
    gap_s: float | None = None,
) -> BatteryEnergy:
    """Energy, charge and mean power of a stream returned by :func:`apply_calibration`.

    Raises
    ------
    CalibrationError
        The stream has not been through :func:`apply_calibration`.
    """
    cols: Mapping[str, FloatArray] = stream.columns
    missing = [c for c in ("current_true_a", "power_w", "power_prop_w") if c not in cols]
    if missing:
        raise CalibrationError(
            f"stream {stream.name} lacks {', '.join(missing)}; apply a calibration (or the identity) first."
        )
    t = stream.t_s
    kw: dict[str, Any] = {"gap_s": gap_s, "t_start_s": t_start_s, "t_end_s": t_end_s}
    return BatteryEnergy(
        energy_wh=energy_wh(t, cols["power_w"], t_start_s, t_end_s, gap_s=gap_s),
        energy_prop_wh=energy_wh(t, cols["power_prop_w"], t_start_s, t_end_s, gap_s=gap_s),
        charge_mah=charge_mah(t, cols["current_true_a"], t_start_s, t_end_s, gap_s=gap_s),
        power_mean_w=time_weighted_mean(t, cols["power_w"], **kw),
        power_prop_mean_w=time_weighted_mean(t, cols["power_prop_w"], **kw),
        current_mean_a=time_weighted_mean(t, cols["current_true_a"], **kw),
    )
