"""Time-weighted statistics over irregular, gappy samples.

Logs sample at uneven rates and drop out; a plain sample mean over-weights
bursts (PX4 Flight Review's "Average Current" is one). Everything here is
time-weighted: samples are joined by straight lines (trapezoid rule) within a
*run*, and a run ends at a gap longer than ``gap_s`` or at a missing (NaN)
sample, so nothing is interpolated across a dropout.

Two layers:

* :func:`find_runs` finds the runs of a stream once (vectorised);
  :func:`window_stats` gives, for many windows at once, the time-weighted
  mean, standard deviation, min, max, integral, covered time and sample
  count, in O(samples inside the windows) numpy work (``searchsorted`` for
  the window bounds, then one pass over the joined segments they contain,
  summed per window with ``np.bincount``). :func:`integrate`,
  :func:`time_weighted_mean` and :func:`runs` are the one-window forms.
* :func:`mean_ci` gives a 95 % interval of a window's mean that is honest
  about autocorrelation: the samples are resampled onto a uniform grid inside
  the joined runs, the integrated autocorrelation time τ is estimated with
  Geyer's initial-positive-sequence estimator, and the interval is Student's
  t with ``n_eff = N / τ`` effectively independent samples
  (``ci_method="n_eff"``), or a moving-block bootstrap
  (``ci_method="block_bootstrap"``). The i.i.d. interval
  (``ci_method="iid"``, τ = 1) is there for comparison only: on strongly
  autocorrelated power noise it is several times too narrow.

Examples
--------
>>> import numpy as np
>>> t = np.array([0.0, 1.0, 2.0, 10.0, 11.0])
>>> y = np.array([1.0, 1.0, 1.0, 5.0, 5.0])
>>> float(integrate(t, y))  # the 2..10 s gap is not bridged
7.0
>>> float(time_weighted_mean(t, y))
2.3333333333333335
>>> ws = window_stats(t, y, [[0.0, 2.0], [1.5, 11.0]], gap_s=1.0)
>>> ws.integral.tolist(), ws.covered_s.tolist(), ws.count.tolist()  # samples counted in [start, end)
([2.0, 5.5], [2.0, 1.5], [2, 2])
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt

from ._student_t import MIN_DOF, t_ppf

__all__ = [
    "CI_METHODS",
    "DEFAULT_GAP_S",
    "CiMethod",
    "MeanCI",
    "Runs",
    "WindowStatsArrays",
    "find_runs",
    "gap_threshold_s",
    "integrate",
    "integrated_autocorr_time",
    "mean_ci",
    "mean_ci_given_mean",
    "runs",
    "time_weighted_mean",
    "window_stats",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: A gap longer than this (s) is never bridged, whatever the sample rate.
DEFAULT_GAP_S = 1.0

#: How a confidence interval of a mean was obtained.
CiMethod = Literal["n_eff", "block_bootstrap", "iid"]
CI_METHODS: tuple[CiMethod, ...] = get_args(CiMethod)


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


@dataclass(frozen=True, slots=True)
class Runs:
    """The runs of one stream: maximal stretches of joined samples.

    Attributes
    ----------
    start, stop : numpy.ndarray
        int64 index ranges ``[start[i], stop[i])``, each with at least one sample.
    joined : numpy.ndarray
        bool, one per interval between consecutive samples (length n − 1):
        True where samples ``k`` and ``k + 1`` are joined (both finite, no gap
        longer than ``gap_s``).
    gap_s : float
        The gap threshold used, s.
    """

    start: IntArray
    stop: IntArray
    joined: npt.NDArray[np.bool_]
    gap_s: float

    def slices(self) -> list[slice]:
        """The runs as slices."""
        return [slice(int(a), int(b)) for a, b in zip(self.start, self.stop, strict=True)]


def _as_pair(t_s: npt.ArrayLike, y: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(y, dtype=np.float64)
    if t.shape != v.shape or t.ndim != 1:
        raise ValueError(f"t_s has {t.shape} samples, y has {v.shape}; both must be 1-D of one length")
    return t, v


def find_runs(t_s: npt.ArrayLike, y: npt.ArrayLike, *, gap_s: float | None = None) -> Runs:
    """Find the runs of a stream once, without a per-sample Python loop.

    Parameters
    ----------
    t_s : array_like
        Sample times, s, non-decreasing.
    y : array_like
        Values; NaN marks a missing sample and ends a run.
    gap_s : float, optional
        Longest interval joined, s; default :func:`gap_threshold_s`.

    Returns
    -------
    Runs

    Examples
    --------
    >>> r = find_runs([0.0, 1.0, 2.0, 5.0, 6.0], [1.0, float("nan"), 1.0, 1.0, 1.0], gap_s=1.5)
    >>> r.start.tolist(), r.stop.tolist(), r.joined.tolist()
    ([0, 2, 3], [1, 3, 5], [False, False, False, True])
    """
    t, v = _as_pair(t_s, y)
    gap = gap_threshold_s(t) if gap_s is None else float(gap_s)
    ok = np.isfinite(v) & np.isfinite(t)
    if t.size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return Runs(start=empty, stop=empty, joined=np.zeros(0, dtype=bool), gap_s=gap)
    with np.errstate(invalid="ignore"):
        joined = ok[:-1] & ok[1:] & (np.diff(t) <= gap)
    # a run starts at a valid sample not joined to its predecessor, ends at one not joined to its successor
    first = ok & ~np.concatenate(([False], joined))
    last = ok & ~np.concatenate((joined, [False]))
    start = np.flatnonzero(first).astype(np.int64)
    stop = np.flatnonzero(last).astype(np.int64) + 1
    return Runs(start=start, stop=stop, joined=joined, gap_s=gap)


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
    return find_runs(t_s, y, gap_s=gap_s).slices()


@dataclass(frozen=True, slots=True)
class WindowStatsArrays:
    """Statistics of many windows of one signal, one array element per window.

    The signal is the piecewise-linear curve through the samples within each
    run (nothing across a gap); a window's statistics are those of that curve
    restricted to the window's joined time.

    Attributes
    ----------
    start_s, end_s : numpy.ndarray
        The windows, s.
    mean : numpy.ndarray
        Time-weighted mean, ``integral / covered_s`` (NaN where nothing is covered).
    std : numpy.ndarray
        Time-weighted standard deviation, ``sqrt(∫ (y − mean)² dt / covered_s)``
        of the piecewise-linear curve (NaN where nothing is covered).
    min, max : numpy.ndarray
        Extremes of the finite samples with ``start_s <= t < end_s`` (NaN without one).
    integral : numpy.ndarray
        ∫ y dt over the covered time, unit of y times s (0 where nothing is covered).
    covered_s : numpy.ndarray
        Time inside the window that lies between two joined samples, s.
    count : numpy.ndarray
        int64: finite samples with ``start_s <= t < end_s``.
    gap_s : float
        The gap threshold used, s.
    """

    start_s: FloatArray
    end_s: FloatArray
    mean: FloatArray
    std: FloatArray
    min: FloatArray
    max: FloatArray
    integral: FloatArray
    covered_s: FloatArray
    count: IntArray
    gap_s: float

    def __len__(self) -> int:
        return int(self.start_s.size)


def _edges(edges_s: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    e = np.asarray(edges_s, dtype=np.float64)
    if e.ndim == 1:
        if e.size < 2:
            raise ValueError("edges_s needs at least two edges (one window)")
        a, b = e[:-1], e[1:]
    elif e.ndim == 2 and e.shape[1] == 2:
        a, b = e[:, 0], e[:, 1]
    else:
        raise ValueError(f"edges_s must be n+1 edges or n (start, end) pairs; got shape {e.shape}")
    if np.any(np.isnan(a)) or np.any(np.isnan(b)) or np.any(b < a):
        raise ValueError("every window needs start_s <= end_s (no NaN)")
    return np.ascontiguousarray(a), np.ascontiguousarray(b)


def _ranges(lo: IntArray, hi: IntArray) -> tuple[IntArray, IntArray]:
    """Concatenated ``arange(lo[i], hi[i])`` for all i, and the window index of each element."""
    counts = np.maximum(hi - lo, 0)
    total = int(counts.sum())
    owner = np.repeat(np.arange(lo.size, dtype=np.int64), counts)
    if total == 0:
        return np.zeros(0, dtype=np.int64), owner
    offsets = np.cumsum(counts) - counts
    idx = np.arange(total, dtype=np.int64) - np.repeat(offsets, counts) + np.repeat(lo, counts)
    return idx, owner


def _sum_by(owner: IntArray, weights: FloatArray, n: int) -> FloatArray:
    """Sum of ``weights`` per owner index, for owners 0..n-1."""
    return np.asarray(np.bincount(owner, weights=weights, minlength=n), dtype=np.float64)


def _segments(
    t: FloatArray, v: FloatArray, a: FloatArray, b: FloatArray, s_hi: IntArray, gap: float
) -> tuple[IntArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The joined segments of windows [a, b): owner, clipped length, end values, covered time, integral.

    ``s_hi`` is ``searchsorted(t, b, "left")``. The first part of :func:`window_stats`, alone
    for the callers that want only an integral and the time it covers.
    """
    n = t.size
    # segments k (between samples k and k+1) with t[k+1] > a and t[k] < b
    k_lo = np.maximum(np.searchsorted(t, a, side="right").astype(np.int64) - 1, 0)
    k_hi = np.minimum(s_hi, max(n - 1, 0))
    k, owner = _ranges(k_lo, k_hi)
    t0, t1 = t[k], t[k + 1]
    y0, y1 = v[k], v[k + 1]
    dt = t1 - t0
    ok = np.isfinite(y0) & np.isfinite(y1) & (dt <= gap) & (dt > 0)
    wa, wb = a[owner], b[owner]
    c0 = np.maximum(t0, wa)
    c1 = np.minimum(t1, wb)
    length = np.where(ok, np.maximum(c1 - c0, 0.0), 0.0)
    slope = np.divide(y1 - y0, dt, out=np.zeros_like(dt), where=ok)
    y0z = np.where(ok, y0, 0.0)
    v0 = y0z + slope * np.where(ok, c0 - t0, 0.0)
    v1 = y0z + slope * np.where(ok, c1 - t0, 0.0)
    covered = _sum_by(owner, length, a.size)
    integral = _sum_by(owner, 0.5 * (v0 + v1) * length, a.size)
    return owner, length, v0, v1, covered, integral


def window_stats(
    t_s: npt.ArrayLike,
    y: npt.ArrayLike,
    edges_s: npt.ArrayLike,
    *,
    gap_s: float | None = None,
) -> WindowStatsArrays:
    """Time-weighted statistics of many windows at once.

    Parameters
    ----------
    t_s : array_like
        Sample times, s, finite and non-decreasing.
    y : array_like
        Values (any unit U); NaN marks a missing sample.
    edges_s : array_like
        Either n + 1 increasing edges (n consecutive windows) or an (n, 2)
        array of ``(start_s, end_s)`` pairs (windows may overlap or leave
        holes).
    gap_s : float, optional
        Longest interval joined, s; default :func:`gap_threshold_s` of ``t_s``
        (which looks at the whole stream; pass it to stay within the windows'
        samples).

    Returns
    -------
    WindowStatsArrays

    Notes
    -----
    For each window, the joined segments (k, k + 1) that overlap it are found
    with ``np.searchsorted``; each is clipped to the window with the values
    at the clipped ends linearly interpolated. The integral of a segment of
    length L between values a and b is ``L (a + b) / 2``, and the integral of
    the squared deviation from the window mean m is
    ``L ((a − m)² + (a − m)(b − m) + (b − m)²) / 3`` (exact for a line).

    Examples
    --------
    >>> s = window_stats([0.0, 10.0], [0.0, 10.0], [2.0, 4.0, 10.0], gap_s=20.0)
    >>> s.mean.tolist(), s.integral.tolist()
    ([3.0, 7.0], [6.0, 42.0])
    """
    t, v = _as_pair(t_s, y)
    a, b = _edges(edges_s)
    n_win = a.size
    gap = gap_threshold_s(t) if gap_s is None else float(gap_s)
    s_hi = np.searchsorted(t, b, side="left").astype(np.int64)
    owner, length, v0, v1, covered, integral = _segments(t, v, a, b, s_hi, gap)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(covered > 0, integral / covered, np.nan)
    m = np.where(covered > 0, mean, 0.0)[owner]
    d0, d1 = v0 - m, v1 - m
    sq = _sum_by(owner, length * (d0 * d0 + d0 * d1 + d1 * d1) / 3.0, n_win)
    with np.errstate(invalid="ignore", divide="ignore"):
        std = np.where(covered > 0, np.sqrt(np.maximum(sq / covered, 0.0)), np.nan)
    # sample statistics over [a, b)
    s_lo = np.searchsorted(t, a, side="left").astype(np.int64)
    si, sowner = _ranges(s_lo, s_hi)
    sv = v[si]
    fin = np.isfinite(sv)
    count = np.bincount(sowner[fin], minlength=n_win).astype(np.int64)
    vmin = np.full(n_win, np.inf)
    vmax = np.full(n_win, -np.inf)
    np.minimum.at(vmin, sowner[fin], sv[fin])
    np.maximum.at(vmax, sowner[fin], sv[fin])
    vmin[count == 0] = np.nan
    vmax[count == 0] = np.nan
    return WindowStatsArrays(
        start_s=a,
        end_s=b,
        mean=mean,
        std=std,
        min=vmin,
        max=vmax,
        integral=integral,
        covered_s=covered,
        count=count,
        gap_s=gap,
    )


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
    t, v = _as_pair(t_s, y)
    if t.size == 0:
        return 0.0, 0.0
    gap = gap_threshold_s(t) if gap_s is None else gap_s
    lo = -np.inf if t_start_s is None else float(t_start_s)
    hi = np.inf if t_end_s is None else float(t_end_s)
    if hi <= lo:
        return 0.0, 0.0
    a, b = _edges([[lo, hi]])
    s_hi = np.searchsorted(t, b, side="left").astype(np.int64)
    _, _, _, _, covered, integral = _segments(t, v, a, b, s_hi, float(gap))
    return float(integral[0]), float(covered[0])


# --- uncertainty of a window's mean -------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class MeanCI:
    """A confidence interval of a window's time-weighted mean.

    Attributes
    ----------
    mean : float
        The time-weighted mean (unit of y).
    low, high : float
        The interval at level ``confidence``.
    std_error : float
        Standard error of the mean, ``sqrt(variance / n_eff)`` (unit of y).
    n_eff : float
        Effectively independent samples, ``n / tau``.
    tau : float
        Integrated autocorrelation time in grid samples (1 for white noise).
    n : int
        Grid samples the interval was computed from.
    dt_s : float
        Grid step, s.
    confidence : float
        Level of the interval.
    ci_method : {"n_eff", "block_bootstrap", "iid"}
        How the interval was obtained.
    block_len : int
        Block length (grid samples) of the bootstrap; 0 for the other methods.
    """

    mean: float
    low: float
    high: float
    std_error: float
    n_eff: float
    tau: float
    n: int
    dt_s: float
    confidence: float
    ci_method: CiMethod
    block_len: int = 0


def _uniform_grid(
    t: FloatArray, v: FloatArray, start_s: float, end_s: float, gap_s: float, dt_s: float | None
) -> tuple[FloatArray, IntArray, float]:
    """Values on a uniform grid inside the joined runs of [start_s, end_s], and each point's run id."""
    lo = max(int(np.searchsorted(t, start_s, side="right")) - 1, 0)
    hi = min(int(np.searchsorted(t, end_s, side="left")) + 1, t.size)
    tt, vv = t[lo:hi], v[lo:hi]
    r = find_runs(tt, vv, gap_s=gap_s)
    if dt_s is None:
        d = np.diff(tt)[r.joined]
        d = d[d > 0]
        if d.size == 0:
            return np.zeros(0), np.zeros(0, dtype=np.int64), float("nan")
        dt_s = float(np.median(d))
    # each run's span clipped to the window
    ra = np.maximum(tt[r.start], start_s)
    rb = np.minimum(tt[r.stop - 1], end_s)
    m = np.where(rb > ra, np.floor((rb - ra) / dt_s + 1e-9).astype(np.int64) + 1, 0)
    m = np.where((rb > ra) & (m < 2), 2, m)  # a joined stretch shorter than a step still has two ends
    idx, owner = _ranges(np.zeros_like(m), m)
    step = np.where(m > 1, (rb - ra) / np.maximum(m - 1, 1), 0.0)
    grid_t = ra[owner] + idx * step[owner]
    # interpolation inside a run only ever uses that run's samples (the grid stays inside its span)
    values = np.interp(grid_t, tt, np.where(np.isfinite(vv), vv, 0.0))
    return values, owner, dt_s


def _autocov(x: FloatArray, owner: IntArray, max_lag: int) -> FloatArray:
    """Biased autocovariance (divided by N) of centred x, using only pairs within one run."""
    n = x.size
    # lay the runs out with zero padding of max_lag between them, so no product crosses runs
    if owner.size and owner[-1] != owner[0]:
        breaks = np.flatnonzero(np.diff(owner)) + 1
        pos = np.arange(n) + np.searchsorted(breaks, np.arange(n), side="right") * max_lag
        padded = np.zeros(int(pos[-1]) + 1)
        padded[pos] = x
    else:
        padded = x
    size = 1 << math.ceil(math.log2(max(padded.size + max_lag + 1, 2)))
    f = np.fft.rfft(padded, size)
    acov = np.fft.irfft(f * np.conj(f), size)[: max_lag + 1]
    return np.asarray(acov / n, dtype=np.float64)


def integrated_autocorr_time(x: npt.ArrayLike, *, run_id: npt.ArrayLike | None = None) -> float:
    """Integrated autocorrelation time τ = 1 + 2 Σ ρ_k (in samples), Geyer's initial positive sequence.

    The sums of adjacent autocovariance pairs Γ_m = γ(2m) + γ(2m+1) of a
    stationary reversible series are positive and decreasing; Geyer (1992,
    *Practical Markov chain Monte Carlo*, Statist. Sci. 7) truncates the sum
    at the first non-positive Γ_m and enforces monotonicity (the initial
    monotone sequence), which gives a consistent, conservative τ. Here
    ``τ = (−γ(0) + 2 Σ Γ_m) / γ(0)``, clipped to at least 1 (so n_eff never
    exceeds n).

    Parameters
    ----------
    x : array_like
        Equally spaced samples (one or more runs laid end to end).
    run_id : array_like of int, optional
        Run of each sample (non-decreasing); lag products never cross runs.

    Returns
    -------
    float
        τ in samples (1 for white noise; (1 + φ)/(1 − φ) for AR(1) with coefficient φ).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> round(integrated_autocorr_time(rng.standard_normal(20000)), 1)
    1.0
    """
    v = np.asarray(x, dtype=np.float64)
    n = v.size
    if n < 4:
        return 1.0
    owner = np.zeros(n, dtype=np.int64) if run_id is None else np.asarray(run_id, dtype=np.int64)
    c = v - v.mean()
    max_lag = min(n - 1, max(8, n // 2))
    gamma = _autocov(c, owner, max_lag)
    if gamma[0] <= 0:
        return 1.0
    pairs = gamma[: 2 * ((max_lag + 1) // 2)].reshape(-1, 2).sum(axis=1)
    nonpos = np.flatnonzero(pairs <= 0)
    keep = pairs[: nonpos[0]] if nonpos.size else pairs
    keep = np.minimum.accumulate(keep)
    tau = (-gamma[0] + 2.0 * float(keep.sum())) / gamma[0]
    return max(1.0, float(tau))


def _t_quantile(confidence: float, dof: float) -> float:
    # our own Student-t quantile: importing scipy.special for stdtrit cost 0.26-0.45 s of every ingest
    return t_ppf(0.5 + confidence / 2.0, max(dof, MIN_DOF))


def mean_ci(
    t_s: npt.ArrayLike,
    y: npt.ArrayLike,
    start_s: float,
    end_s: float,
    *,
    gap_s: float | None = None,
    method: CiMethod = "n_eff",
    confidence: float = 0.95,
    dt_s: float | None = None,
    n_boot: int = 2000,
    seed: int = 0,
) -> MeanCI | None:
    """Confidence interval of the time-weighted mean of ``y`` over ``[start_s, end_s]``.

    The window's joined runs are resampled (linear interpolation, never
    across a gap) onto a uniform grid of step ``dt_s``; the grid's variance
    s² and its integrated autocorrelation time τ (:func:`integrated_autocorr_time`,
    lag products only within one run) give ``n_eff = n / τ``.

    * ``"n_eff"``: ``mean ± t(n_eff − 1) · s / sqrt(n_eff)`` (Student's t).
    * ``"block_bootstrap"``: moving-block bootstrap of the grid (blocks inside
      one run, block length ``max(n^(1/3), 2 τ)`` samples, ``n_boot``
      resamples, seeded); the percentile interval of the resampled means,
      shifted onto the time-weighted mean. ``n_eff`` is reported as
      ``s² / var(bootstrap means)``.
    * ``"iid"``: as ``"n_eff"`` with τ = 1 (ignores autocorrelation; for comparison).

    Parameters
    ----------
    t_s, y : array_like
        Samples of one stream (s; any unit), NaN = missing.
    start_s, end_s : float
        The window, s.
    gap_s : float, optional
        Longest interval joined, s; default :func:`gap_threshold_s`.
    method : {"n_eff", "block_bootstrap", "iid"}
        How to build the interval; default ``"n_eff"``.
    confidence : float
        Level in (0, 1); default 0.95.
    dt_s : float, optional
        Grid step, s; default the median joined sample interval in the window.
    n_boot : int
        Bootstrap resamples.
    seed : int
        Seed of the bootstrap's random generator.

    Returns
    -------
    MeanCI or None
        None when the window holds fewer than two joined samples.

    Examples
    --------
    >>> t = np.arange(0.0, 100.0, 0.1)
    >>> ci = mean_ci(t, 5.0 + np.sin(t), 0.0, 100.0)
    >>> ci.ci_method, ci.low < 5.0 < ci.high
    ('n_eff', True)
    """
    if method not in CI_METHODS:
        raise ValueError(f"method must be one of {', '.join(CI_METHODS)}; got {method!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1); got {confidence}")
    t, v = _as_pair(t_s, y)
    gap = gap_threshold_s(t) if gap_s is None else float(gap_s)
    st = window_stats(t, v, [[start_s, end_s]], gap_s=gap)
    if not st.covered_s[0] > 0:
        return None
    return mean_ci_given_mean(
        t,
        v,
        start_s,
        end_s,
        float(st.mean[0]),
        gap_s=gap,
        method=method,
        confidence=confidence,
        dt_s=dt_s,
        n_boot=n_boot,
        seed=seed,
    )


def mean_ci_given_mean(
    t_s: FloatArray,
    y: FloatArray,
    start_s: float,
    end_s: float,
    mean: float,
    *,
    gap_s: float,
    method: CiMethod = "n_eff",
    confidence: float = 0.95,
    dt_s: float | None = None,
    n_boot: int = 2000,
    seed: int = 0,
) -> MeanCI | None:
    """:func:`mean_ci` of a window whose time-weighted mean is known already.

    :func:`rotequil_logs.windows.compute_windows` has every window's mean from one
    :func:`window_stats` call over all windows (the same numbers a one-window call
    gives), so each window's interval does not compute it again.

    Parameters
    ----------
    t_s, y : numpy.ndarray
        Samples of one stream, float64 (s; any unit U), NaN = missing.
    start_s, end_s : float
        The window, s.
    mean : float
        Its time-weighted mean (U), from :func:`window_stats` with ``gap_s``, over a
        window that data cover for some time (``covered_s > 0``).
    gap_s : float
        Longest interval joined, s.
    method, confidence, dt_s, n_boot, seed
        As for :func:`mean_ci`.

    Returns
    -------
    MeanCI or None
        None when the window holds fewer than two joined samples.
    """
    if method not in CI_METHODS:
        raise ValueError(f"method must be one of {', '.join(CI_METHODS)}; got {method!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1); got {confidence}")
    t, v, gap = t_s, y, float(gap_s)
    grid, owner, step = _uniform_grid(t, v, start_s, end_s, gap, dt_s)
    n = int(grid.size)
    if n < 2:
        return None
    var = float(np.var(grid))
    tau = 1.0 if method == "iid" else integrated_autocorr_time(grid, run_id=owner)
    if method == "block_bootstrap":
        low, high, se, block = _block_bootstrap(grid, owner, mean, tau, confidence, n_boot, seed)
        n_eff = var / se**2 if se > 0 else float(n)
        return MeanCI(mean, low, high, se, min(n_eff, float(n)), tau, n, step, confidence, method, block)
    n_eff = n / tau
    se = math.sqrt(var / n_eff) if var > 0 else 0.0
    half = _t_quantile(confidence, n_eff - 1.0) * se
    return MeanCI(mean, mean - half, mean + half, se, n_eff, tau, n, step, confidence, method)


def _block_bootstrap(
    grid: FloatArray, owner: IntArray, mean: float, tau: float, confidence: float, n_boot: int, seed: int
) -> tuple[float, float, float, int]:
    n = grid.size
    block = int(min(n, max(math.ceil(n ** (1.0 / 3.0)), math.ceil(2.0 * tau), 1)))
    # every block start whose block stays inside one run
    csum = np.concatenate(([0.0], np.cumsum(grid)))
    starts = np.arange(n - block + 1)
    same_run = owner[starts] == owner[starts + block - 1]
    starts = starts[same_run]
    if starts.size == 0:  # every run shorter than a block: blocks of one run each
        block = 1
        starts = np.arange(n)
    block_means = (csum[starts + block] - csum[starts]) / block
    k = max(1, round(n / block))
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, block_means.size, size=(n_boot, k))
    boot = block_means[picks].mean(axis=1)
    centre = float(block_means.mean())
    alpha = (1.0 - confidence) / 2.0
    qlo, qhi = np.quantile(boot - centre, [alpha, 1.0 - alpha])
    # basic (reflected) interval around the time-weighted mean
    return mean - float(qhi), mean - float(qlo), float(np.std(boot, ddof=1)), block
