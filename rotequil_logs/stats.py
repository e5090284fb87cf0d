"""Time-weighted statistics over irregular, gappy samples.

Logs sample at uneven rates and drop out; a plain sample mean over-weights
bursts (PX4 Flight Review's "Average Current" is one). Everything here is
time-weighted: samples are joined by straight lines (trapezoid rule) within a
*run*, and a run ends at a gap longer than ``gap_s`` or at a missing (NaN)
sample, so nothing is interpolated across a dropout.

Examples
--------
>>> import numpy as np
>>> t = np.array([0.0, 1.0, 2.0, 10.0, 11.0])
>>> y = np.array([1.0, 1.0, 1.0, 5.0, 5.0])
>>> float(integrate(t, y))  # the 2..10 s gap is not bridged
7.0
>>> float(time_weighted_mean(t, y))
2.3333333333333335
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["DEFAULT_GAP_S", "gap_threshold_s", "integrate", "runs", "time_weighted_mean"]

#: A gap longer than this (s) is never bridged, whatever the sample rate.
DEFAULT_GAP_S = 1.0


def gap_threshold_s(t_s: npt.ArrayLike, *, min_gap_s: float = DEFAULT_GAP_S) -> float:
    """Gap length (s) above which two samples are not joined.

    ``max(min_gap_s, 3 × median sample interval)``: a 1 Hz battery topic is
    not a string of gaps, but a one-second hole in a 10 Hz one is.
    """
    t = np.asarray(t_s, dtype=np.float64)
    if t.size < 2:
        return min_gap_s
    dt = np.diff(t)
    dt = dt[dt > 0]
    if dt.size == 0:
        return min_gap_s
    return max(min_gap_s, 3.0 * float(np.median(dt)))


def runs(t_s: npt.ArrayLike, y: npt.ArrayLike, *, gap_s: float | None = None) -> list[slice]:
    """Slices of consecutive finite samples with no gap longer than ``gap_s``.

    Parameters
    ----------
    t_s : array_like
        Sample times, s, non-decreasing.
    y : array_like
        Values; NaN marks a missing sample and ends a run.
    gap_s : float, optional
        Longest interval joined; default :func:`gap_threshold_s`.

    Returns
    -------
    list of slice
        Index ranges, each with at least one sample.
    """
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(y, dtype=np.float64)
    if t.shape != v.shape:
        raise ValueError(f"t_s has {t.shape} samples, y has {v.shape}")
    if gap_s is None:
        gap_s = gap_threshold_s(t)
    ok = np.isfinite(v) & np.isfinite(t)
    out: list[slice] = []
    n = t.size
    i = 0
    while i < n:
        if not ok[i]:
            i += 1
            continue
        j = i + 1
        while j < n and ok[j] and (t[j] - t[j - 1]) <= gap_s:
            j += 1
        out.append(slice(i, j))
        i = j
    return out


def integrate(
    t_s: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    gap_s: float | None = None,
    t_start_s: float | None = None,
    t_end_s: float | None = None,
) -> float:
    """Trapezoid integral of ``y`` over time, not bridging gaps.

    Parameters
    ----------
    t_s, y : array_like
        Sample times (s) and values (any unit U); the result is in U·s.
    gap_s : float, optional
        Longest interval joined; default :func:`gap_threshold_s`.
    t_start_s, t_end_s : float, optional
        Integrate only over this time range (samples are linearly
        interpolated at the range's edges inside a run).

    Returns
    -------
    float
        The integral, U·s (0 when no two samples are joined).
    """
    total, _ = _integral_and_span(t_s, y, gap_s=gap_s, t_start_s=t_start_s, t_end_s=t_end_s)
    return total


def time_weighted_mean(
    t_s: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    gap_s: float | None = None,
    t_start_s: float | None = None,
    t_end_s: float | None = None,
) -> float:
    """Mean of ``y`` weighted by the time each stretch lasts.

    Gaps and missing values carry no weight. Where no two samples are joined
    (isolated samples only), the plain mean of the finite samples is returned;
    with no finite sample at all, NaN.

    Parameters
    ----------
    t_s, y : array_like
        Sample times (s) and values.
    gap_s : float, optional
        Longest interval joined; default :func:`gap_threshold_s`.
    t_start_s, t_end_s : float, optional
        Restrict to this time range.

    Returns
    -------
    float
        The mean, in the unit of ``y``.
    """
    total, span = _integral_and_span(t_s, y, gap_s=gap_s, t_start_s=t_start_s, t_end_s=t_end_s)
    if span > 0:
        return total / span
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(y, dtype=np.float64)
    sel = np.isfinite(v)
    if t_start_s is not None:
        sel &= t >= t_start_s
    if t_end_s is not None:
        sel &= t <= t_end_s
    return float(v[sel].mean()) if sel.any() else float("nan")


def _integral_and_span(
    t_s: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    gap_s: float | None,
    t_start_s: float | None,
    t_end_s: float | None,
) -> tuple[float, float]:
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(y, dtype=np.float64)
    lo = -np.inf if t_start_s is None else t_start_s
    hi = np.inf if t_end_s is None else t_end_s
    total = 0.0
    span = 0.0
    for r in runs(t, v, gap_s=gap_s):
        tt, vv = t[r], v[r]
        if tt.size < 2 or tt[-1] <= lo or tt[0] >= hi:
            continue
        a, b = max(tt[0], lo), min(tt[-1], hi)
        if b <= a:
            continue
        inner = (tt > a) & (tt < b)
        ts = np.concatenate(([a], tt[inner], [b]))
        vs = np.concatenate(([np.interp(a, tt, vv)], vv[inner], [np.interp(b, tt, vv)]))
        total += float(np.sum(0.5 * (vs[1:] + vs[:-1]) * np.diff(ts)))
        span += float(b - a)
    return total, span
