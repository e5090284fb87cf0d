"""Downsampling long traces for display (min-max per bucket, so peaks survive).

Figures never need more points than a screen has pixels; statistics are
always computed elsewhere from the full-rate data. Vectorised: one reshape and
one ``argmin``/``argmax`` per trace.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["minmax_downsample", "minmax_indices"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


def minmax_indices(y: npt.ArrayLike, max_points: int) -> IntArray:
    """Indices of the samples kept: first, last, and each bucket's minimum and maximum.

    The samples are cut into ``max_points // 2`` buckets of equal count; every
    bucket keeps its smallest and largest value (so every peak and trough of
    the full trace is drawn), plus its first NaN if it has one (so a gap stays
    a gap). The indices are sorted and unique.

    Parameters
    ----------
    y : array_like
        The values, in time order.
    max_points : int
        Most points wanted (at least 4); a shorter trace is kept whole.

    Returns
    -------
    numpy.ndarray of intp

    Examples
    --------
    >>> y = [0, 5, 1, 1, -3, 1, 1, 1, 9, 1]
    >>> minmax_indices(y, 4).tolist()  # one bucket: its minimum and maximum
    [0, 4, 8, 9]
    >>> minmax_indices(y, 6).tolist()  # two buckets of five
    [0, 1, 4, 5, 8, 9]
    """
    values = np.asarray(y, dtype=np.float64)
    n = values.size
    if max_points < 4:
        raise ValueError(f"max_points must be at least 4, got {max_points}")
    if n <= max_points:
        return np.arange(n, dtype=np.intp)
    buckets = max(1, (max_points - 2) // 2)
    size = int(np.ceil(n / buckets))
    padded = np.full(buckets * size, np.nan)
    padded[:n] = values
    grid = padded.reshape(buckets, size)
    nan = np.isnan(grid)
    lo = np.argmin(np.where(nan, np.inf, grid), axis=1)
    hi = np.argmax(np.where(nan, -np.inf, grid), axis=1)
    base = np.arange(buckets) * size
    picks = [base + lo, base + hi, np.array([0, n - 1])]
    real_nan = nan.copy()
    real_nan.reshape(-1)[n:] = False  # padding is not a gap
    has_gap = real_nan.any(axis=1)
    if has_gap.any():
        picks.append((base + np.argmax(real_nan, axis=1))[has_gap])
    idx = np.unique(np.concatenate(picks))
    return idx[idx < n].astype(np.intp)


def minmax_downsample(
    t: npt.ArrayLike, y: npt.ArrayLike, max_points: int = 2000
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """``(t, y)`` reduced to at most about ``max_points`` samples, peaks kept, as float32 for compact JSON.

    Parameters
    ----------
    t, y : array_like
        Sample times (s) and values, same length, time order.
    max_points : int
        Most points wanted.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The kept times and values (float32: ample for display).
    """
    tt = np.asarray(t, dtype=np.float64)
    yy = np.asarray(y, dtype=np.float64)
    if tt.shape != yy.shape or tt.ndim != 1:
        raise ValueError(f"t and y must be 1-D of one length, got {tt.shape} and {yy.shape}")
    idx = minmax_indices(yy, max_points)
    return tt[idx].astype(np.float32), yy[idx].astype(np.float32)
