"""Small numpy helpers shared by the analysis stages (timeline, kinematics, segment).

Resampling never extrapolates and never bridges a gap: a grid point outside a
stream's span, or between two samples further apart than ``max_gap_s``, is
NaN. Smoothing is a centred moving average that ignores NaN and returns NaN
where fewer than half of the window's samples are valid.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = ["default_gap_s", "median_dt", "moving_average", "resample", "resample_many", "uniform_grid"]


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
    return resample_many(t, [y], grid, max_gap_s=max_gap_s)[0]


def resample_many(
    t: FloatArray, ys: Sequence[FloatArray], grid: FloatArray, *, max_gap_s: float | None = None
) -> list[FloatArray]:
    """:func:`resample` of several columns of one stream, sharing the work on ``t``.

    Columns with the same missing samples (usually all of them) share the sample
    interval, the gaps and the grid points they blank, which :func:`resample`
    would find again for each; the numbers are :func:`resample`'s.
    """
    t_ok = np.isfinite(t)
    out: list[FloatArray] = []
    shared: tuple[BoolArray, _Knots] | None = None
    for y in ys:
        ok = t_ok & np.isfinite(y)
        if shared is None or not np.array_equal(ok, shared[0]):
            shared = (ok, _Knots(t, ok, grid, max_gap_s))
        out.append(shared[1].values(y))
    return out


class _Knots:
    """The times of one stream's valid samples and the grid points that none of them bridge."""

    __slots__ = ("blank", "grid", "ok", "sel", "t")

    def __init__(self, t: FloatArray, ok: BoolArray, grid: FloatArray, max_gap_s: float | None) -> None:
        self.ok: BoolArray | None = None if ok.all() else ok
        self.t = t if self.ok is None else t[ok]
        self.grid = grid
        self.sel: BoolArray | None = None  # unsorted times: the grid points that are bridged
        self.blank: list[slice] | BoolArray | None = None  # sorted times: what to blank after interp
        t = self.t
        if t.size < 2:
            return
        d = np.diff(t)
        gap = max(0.5, 5.0 * _median_step(d)) if max_gap_s is None else max_gap_s
        gaps = np.flatnonzero(d > gap)
        if (d < 0).any():  # times out of order (a damaged log): each grid point's own interval
            idx = np.clip(np.searchsorted(t, grid, side="right"), 1, t.size - 1)
            self.sel = (grid >= t[0]) & (grid <= t[-1]) & ((t[idx] - t[idx - 1]) <= gap)
            return
        if gaps.size == 0:
            self.blank = []
            return
        if _ascending(grid):  # the grid points inside each gap are one slice of the grid
            starts = np.searchsorted(grid, t[gaps], side="left")
            ends = np.searchsorted(grid, t[gaps + 1], side="left")
            if gaps.size <= _FEW_GAPS and gaps[-1] != t.size - 2:
                self.blank = [slice(a, b) for a, b in zip(starts.tolist(), ends.tolist(), strict=True)]
                return
            # +1 where a gap's slice starts, -1 where it ends: inside a gap where the sum is positive
            marks = np.zeros(grid.size + 1, dtype=np.int32)
            np.add.at(marks, starts, 1)
            np.add.at(marks, ends, -1)
            mask = np.cumsum(marks[:-1]) > 0
            if gaps[-1] == t.size - 2:  # the last sample ends a gap: it is not bridged either
                mask |= grid == t[-1]
            self.blank = mask
            return
        idx = np.clip(np.searchsorted(t, grid, side="right"), 1, t.size - 1)
        self.blank = (t[idx] - t[idx - 1]) > gap

    def values(self, y: FloatArray) -> FloatArray:
        """``y`` (one value per sample of the stream) on the grid."""
        t, grid = self.t, self.grid
        if t.size < 2:
            return np.full(grid.shape, np.nan)
        yy = y if self.ok is None else y[self.ok]
        if self.sel is not None:
            out = np.full(grid.shape, np.nan)
            out[self.sel] = np.interp(grid[self.sel], t, yy)
            return out
        # outside [t[0], t[-1]] (and at a NaN time) NaN; inside, linear interpolation, then NaN
        # on every grid point whose interval [t[k], t[k+1]) is longer than the gap
        out = np.interp(grid, t, yy, left=np.nan, right=np.nan)
        if isinstance(self.blank, list):
            for s in self.blank:
                out[s] = np.nan
        elif self.blank is not None:
            out[self.blank] = np.nan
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
