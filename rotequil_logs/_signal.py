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
    d = np.diff(t)
    d = d[d > 0]
    return float(np.median(d)) if d.size else 0.1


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
    t, y = t[ok], y[ok]
    out = np.full(grid.shape, np.nan)
    if t.size < 2:
        return out
    gap = default_gap_s(t) if max_gap_s is None else max_gap_s
    inside = (grid >= t[0]) & (grid <= t[-1])
    idx = np.clip(np.searchsorted(t, grid, side="right"), 1, t.size - 1)
    bridged = (t[idx] - t[idx - 1]) <= gap
    sel = inside & bridged
    out[sel] = np.interp(grid[sel], t, y)
    return out


def moving_average(y: FloatArray, n: int) -> FloatArray:
    """Centred moving average over ``n`` samples (odd width used), ignoring NaN.

    A point with fewer than half of its window valid is NaN.
    """
    n = max(1, int(n))
    if n % 2 == 0:
        n += 1
    if n == 1 or y.size == 0:
        return y.copy()
    ok = np.isfinite(y)
    v = np.where(ok, y, 0.0)
    cs = np.concatenate(([0.0], np.cumsum(v)))
    cn = np.concatenate(([0], np.cumsum(ok.astype(np.int64))))
    h = n // 2
    i = np.arange(y.size)
    lo = np.clip(i - h, 0, y.size)
    hi = np.clip(i + h + 1, 0, y.size)
    s = cs[hi] - cs[lo]
    c = (cn[hi] - cn[lo]).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = s / c
    out[c < 0.5 * (hi - lo)] = np.nan
    return out
