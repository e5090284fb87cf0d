"""Small numpy helpers shared by the analysis stages (timeline, kinematics, segment).

Resampling never extrapolates and never bridges a gap: a grid point outside a
stream's span, or between two samples further apart than ``max_gap_s``, is
NaN. Smoothing is a centred moving average that ignores NaN and returns NaN
where fewer than half of the window's samples are valid.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = ["default_gap_s", "median_dt", "moving_average", "resample", "uniform_grid"]


def median_dt(t: FloatArray) -> float:
    """Median positive sample interval of ``t`` (s); 0.1 s for fewer than two samples."""
    return _median_step(np.diff(t))


def _median_step(d: FloatArray) -> float:
    """Median of the positive entries of ``d`` (s); 0.1 s when there is none."""
    d = d[d > 0]  # a copy, so the median may reorder it
    return float(np.median(d, overwrite_input=True)) if d.size else 0.1


def default_gap_s(t: FloatArray) -> float:
    """The longest interval interpolated across: five median intervals, at least 0.5 s."""
    return max(0.5, 5.0 * median_dt(t))


def uniform_grid(t0: float, t1: float, dt: float) -> FloatArray:
    """Times ``t0, t0 + dt, ...`` up to and including ``t1`` (within half a step)."""
    if not t1 > t0:
        return np.array([t0], dtype=np.float64)
    n = int(np.floor((t1 - t0) / dt + 0.5)) + 1
    return t0 + dt * np.arange(n, dtype=np.float64)


def resample(t: FloatArray, y: FloatArray, grid: FloatArray, *, max_gap_s: float | None = None) -> FloatArray:
    """Linear interpolation of ``y(t)`` onto ``grid``: NaN outside the data and across gaps.

    Parameters
    ----------
    t, y : numpy.ndarray
        Sample times (s, non-decreasing) and values; NaN samples are dropped.
    grid : numpy.ndarray
        Times to evaluate at (s).
    max_gap_s : float, optional
        Longest interval bridged, s; default :func:`default_gap_s` of ``t``.
    """
    ok = np.isfinite(t) & np.isfinite(y)
    if not ok.all():
        t, y = t[ok], y[ok]
    if t.size < 2:
        return np.full(grid.shape, np.nan)
    d = np.diff(t)
    gap = max(0.5, 5.0 * _median_step(d)) if max_gap_s is None else max_gap_s
    gaps = np.flatnonzero(d > gap)
    if (d < 0).any():  # times out of order (a damaged log): each grid point's own interval
        idx = np.clip(np.searchsorted(t, grid, side="right"), 1, t.size - 1)
        sel = (grid >= t[0]) & (grid <= t[-1]) & ((t[idx] - t[idx - 1]) <= gap)
        out = np.full(grid.shape, np.nan)
        out[sel] = np.interp(grid[sel], t, y)
        return out
    # outside [t[0], t[-1]] (and at a NaN time) NaN; inside, linear interpolation, then NaN
    # on every grid point whose interval [t[k], t[k+1]) is longer than ``gap``
    out = np.interp(grid, t, y, left=np.nan, right=np.nan)
    if gaps.size == 0:
        return out
    if _ascending(grid):  # the grid points inside each gap are one slice of the grid
        starts = np.searchsorted(grid, t[gaps], side="left")
        ends = np.searchsorted(grid, t[gaps + 1], side="left")
        if gaps.size <= _FEW_GAPS:
            for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
                out[a:b] = np.nan
        else:  # +1 where a gap's slice starts, -1 where it ends: inside a gap where the sum is positive
            marks = np.zeros(grid.size + 1, dtype=np.int32)
            np.add.at(marks, starts, 1)
            np.add.at(marks, ends, -1)
            out[np.cumsum(marks[:-1]) > 0] = np.nan
        if gaps[-1] == t.size - 2:  # the last sample ends a gap: it is not bridged either
            out[grid == t[-1]] = np.nan
        return out
    idx = np.clip(np.searchsorted(t, grid, side="right"), 1, t.size - 1)
    out[(t[idx] - t[idx - 1]) > gap] = np.nan
    return out


#: Up to this many gaps, :func:`resample` blanks them one slice of the grid at a time.
_FEW_GAPS = 256


def _ascending(a: FloatArray) -> bool:
    """True when ``a`` is non-decreasing and holds no NaN."""
    return bool(a.size < 2 or (a[1:] >= a[:-1]).all())


def moving_average(y: FloatArray, n: int) -> FloatArray:
    """Centred moving average over ``n`` samples (odd width used), ignoring NaN.

    A point with fewer than half of its window valid is NaN.
    """
    n = max(1, int(n))
    if n % 2 == 0:
        n += 1
    if n == 1 or y.size == 0:
        return y.copy()
    m = y.size
    h = n // 2
    ok = np.isfinite(y)
    cs = np.empty(m + 1)
    cs[0] = 0.0
    np.cumsum(np.where(ok, y, 0.0), out=cs[1:])
    # window of sample i: [max(i - h, 0), min(i + h + 1, m)); full windows are slices of the running sum
    out = np.empty(m)
    full = max(0, m - 2 * h)  # samples h .. m - h - 1
    if full:
        np.subtract(cs[n:], cs[: m + 1 - n], out=out[h : h + full])
    edge = np.concatenate((np.arange(min(h, m)), np.arange(max(h + full, min(h, m)), m)))
    lo = np.maximum(edge - h, 0)
    hi = np.minimum(edge + h + 1, m)
    out[edge] = cs[hi] - cs[lo]
    if ok.all():
        count = np.full(m, float(n))
        count[edge] = (hi - lo).astype(np.float64)
        out /= count
        return out
    cn = np.empty(m + 1, dtype=np.int64)
    cn[0] = 0
    np.cumsum(ok, out=cn[1:])
    count = np.empty(m)
    if full:
        np.subtract(cn[n:], cn[: m + 1 - n], out=count[h : h + full], casting="unsafe")
    count[edge] = cn[hi] - cn[lo]
    length = np.full(m, float(n))
    length[edge] = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        out /= count
    out[count < 0.5 * length] = np.nan
    return out
