"""Steady plateaus in a stepped current signal, and pairing them across two sources.

A motor test steps the thrust through levels; between levels the current
moves (first-order transitions, a few tenths of a second) and those samples
must not enter a plateau mean. :func:`find_plateaus` works on the native
samples of one signal, at any rate (a supply logging at 1 Hz gives a
five-second plateau only five samples):

1. Noise: ``sigma`` from the median absolute deviation of first differences
   (``1.4826 · MAD / √2``), which steps barely move; floored at the signal's
   quantisation step / √12.
2. Change points: binary segmentation for shifts in the mean, a split kept
   when it lowers the squared error by more than ``penalty · sigma² · ln n``.
3. Merge: neighbouring segments whose medians differ by less than
   ``s · max(1, merge_k · √(1/n₁ + 1/n₂))`` are one level, where ``s`` is
   the larger of ``sigma`` and the segments' own robust spreads.
4. Trim: leading and trailing samples further than ``trim_k`` robust spreads
   from the segment median (the tail of a transition) are dropped, and then
   ``guard ×`` the trimmed time more at that edge (still settling).
5. Keep: segments lasting at least ``min_duration_s`` with at least
   ``min_samples`` samples whose linear trend over the segment stays within
   ``max(6 sigma, 5 %)`` of the level (a ramp is not a plateau).

:func:`pair_plateaus` intersects the plateaus of two signals already on one
clock: each overlap lasting ``min_duration_s`` is one calibration point.

Examples
--------
>>> import numpy as np
>>> t = np.arange(0.0, 30.0, 0.1)
>>> y = np.where(t < 10, 0.4, np.where(t < 20, 3.0, 0.4)) + 0.01 * np.sin(7 * t)
>>> [round(p.mean, 2) for p in find_plateaus(t, y)]
[0.4, 3.0, 0.4]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..stats import time_weighted_mean

FloatArray = npt.NDArray[np.float64]

__all__ = ["Plateau", "find_plateaus", "noise_sigma", "pair_plateaus"]


@dataclass(frozen=True, slots=True)
class Plateau:
    """A steady stretch of one signal.

    Attributes
    ----------
    start_s, end_s : float
        Times of its first and last sample, s.
    mean : float
        Time-weighted mean over ``[start_s, end_s]`` (unit of the signal).
    std : float
        Sample standard deviation (unit of the signal).
    n : int
        Number of samples.
    """

    start_s: float
    end_s: float
    mean: float
    std: float
    n: int

    @property
    def duration_s(self) -> float:
        """``end_s - start_s``, s."""
        return self.end_s - self.start_s


def noise_sigma(y: npt.ArrayLike) -> float:
    """Robust white-noise standard deviation of a stepped signal.

    Parameters
    ----------
    y : array_like
        Samples (NaN ignored).

    Returns
    -------
    float
        ``1.4826 · MAD(diff(y)) / √2``, at least the quantisation step / √12
        and at least ``1e-9 ·`` the signal's range; 0 for fewer than 3 samples.
    """
    v = np.asarray(y, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size < 3:
        return 0.0
    d = np.diff(v)
    mad = float(np.median(np.abs(d - np.median(d))))
    sigma = 1.4826 * mad / np.sqrt(2.0)
    nz = np.abs(d[d != 0])
    quantum = float(nz.min()) if nz.size else 0.0
    span = float(v.max() - v.min())
    return float(max(sigma, quantum / np.sqrt(12.0), 1e-9 * span, 1e-12))


def _binary_segmentation(y: FloatArray, penalty: float) -> list[tuple[int, int]]:
    """Index ranges [a, b) of piecewise-constant segments."""
    out: list[tuple[int, int]] = []
    stack = [(0, y.size)]
    while stack:
        a, b = stack.pop()
        n = b - a
        if n < 2:
            out.append((a, b))
            continue
        seg = y[a:b]
        cs = np.cumsum(seg)
        cs2 = np.cumsum(seg * seg)
        k = np.arange(1, n)
        left_sum, left_sq = cs[:-1], cs2[:-1]
        right_sum, right_sq = cs[-1] - left_sum, cs2[-1] - left_sq
        sse_total = cs2[-1] - cs[-1] ** 2 / n
        sse = (left_sq - left_sum**2 / k) + (right_sq - right_sum**2 / (n - k))
        i = int(np.argmin(sse))
        if sse_total - sse[i] > penalty:
            split = a + i + 1
            stack.append((split, b))
            stack.append((a, split))
        else:
            out.append((a, b))
    return sorted(out)


def _spread(v: FloatArray, sigma: float) -> float:
    if v.size < 3:
        return sigma
    return max(sigma, 1.4826 * float(np.median(np.abs(v - np.median(v)))))


def find_plateaus(
    t_s: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    min_duration_s: float | None = None,
    min_samples: int = 3,
    penalty: float = 8.0,
    merge_k: float = 5.0,
    trim_k: float = 3.5,
    guard: float = 0.5,
) -> list[Plateau]:
    """Find the steady plateaus of one signal.

    Parameters
    ----------
    t_s : array_like
        Sample times, s, non-decreasing.
    y : array_like
        Samples (current in A, typically); NaN samples are ignored.
    min_duration_s : float, optional
        Shortest plateau kept, s; default ``max(1.5 s, 2 × median interval)``.
    min_samples : int
        Fewest samples in a plateau.
    penalty : float
        Change-point penalty in units of ``sigma² · ln n``.
    merge_k : float
        Neighbouring segments whose medians differ by less than this many
        standard errors (and at least one robust spread) merge.
    trim_k : float
        Edge samples further than this many robust spreads from the median
        are dropped (transition tails).
    guard : float
        After trimming, a further ``guard ×`` the trimmed time is dropped at
        that edge (the tail is still settling when it enters the band).

    Returns
    -------
    list of Plateau
        In time order.
    """
    t_all = np.asarray(t_s, dtype=np.float64)
    y_all = np.asarray(y, dtype=np.float64)
    if t_all.shape != y_all.shape:
        raise ValueError(f"t_s has {t_all.shape} samples, y has {y_all.shape}")
    ok = np.isfinite(t_all) & np.isfinite(y_all)
    t, v = t_all[ok], y_all[ok]
    if v.size < min_samples:
        return []
    dt = np.diff(t)
    dt_med = float(np.median(dt[dt > 0])) if np.any(dt > 0) else 1.0
    if min_duration_s is None:
        min_duration_s = max(1.5, 2.0 * dt_med)
    sigma = noise_sigma(v)
    segs = _binary_segmentation(v, penalty * sigma**2 * np.log(max(v.size, 2)))

    # merge neighbours at the same level (statistics cached per segment)
    merged = [list(s) for s in segs]
    med = [float(np.median(v[a:b])) for a, b in merged]
    spr = [_spread(v[a:b], sigma) for a, b in merged]
    while len(merged) > 1:
        m_arr, s_arr = np.array(med), np.array(spr)
        n_arr = np.array([b - a for a, b in merged], dtype=np.float64)
        scale = np.maximum(s_arr[:-1], s_arr[1:])
        # merge_k standard errors of the difference, and at least one spread
        limit = scale * np.maximum(1.0, merge_k * np.sqrt(1.0 / n_arr[:-1] + 1.0 / n_arr[1:]))
        ratio = np.abs(np.diff(m_arr)) / limit
        i = int(np.argmin(ratio))
        if ratio[i] >= 1.0:
            break
        a, b = merged[i][0], merged[i + 1][1]
        merged[i : i + 2] = [[a, b]]
        med[i : i + 2] = [float(np.median(v[a:b]))]
        spr[i : i + 2] = [_spread(v[a:b], sigma)]

    out: list[Plateau] = []
    for a, b in merged:
        a_raw, b_raw = a, b
        for _ in range(2):  # trim, then trim again around the new median
            if b - a < min_samples:
                break
            seg = v[a:b]
            centre = float(np.median(seg))
            tol = trim_k * _spread(seg, sigma)
            while a < b and abs(v[a] - centre) > tol:
                a += 1
            while b > a and abs(v[b - 1] - centre) > tol:
                b -= 1
        # guard: a transition's tail is still settling for a while after it enters the band
        if a < b and a > a_raw:
            limit_t = t[a] + guard * (t[a] - t[a_raw])
            while a < b and t[a] < limit_t:
                a += 1
        if a < b and b < b_raw:
            limit_t = t[b - 1] - guard * (t[b_raw - 1] - t[b - 1])
            while b > a and t[b - 1] > limit_t:
                b -= 1
        n = b - a
        if n < min_samples:
            continue
        tt, vv = t[a:b], v[a:b]
        duration = float(tt[-1] - tt[0])
        if duration < min_duration_s:
            continue
        level = float(np.median(vv))
        slope = float(np.polyfit(tt - tt[0], vv, 1)[0]) if duration > 0 else 0.0
        if abs(slope) * duration > max(6.0 * sigma, 0.05 * abs(level)):
            continue  # a ramp, not a plateau
        gap = max(1.0, 3.0 * dt_med)
        mean = time_weighted_mean(tt, vv, gap_s=gap)
        out.append(Plateau(float(tt[0]), float(tt[-1]), float(mean), float(np.std(vv, ddof=1)), int(n)))
    return out


def pair_plateaus(
    first: Sequence[Plateau], second: Sequence[Plateau], *, min_duration_s: float = 1.5
) -> list[tuple[float, float]]:
    """Time intervals where both signals are on a plateau.

    Parameters
    ----------
    first, second : sequence of Plateau
        Plateaus of two signals on one clock (seconds).
    min_duration_s : float
        Shortest overlap kept, s.

    Returns
    -------
    list of (start_s, end_s)
        One interval per overlapping pair, in time order.
    """
    out: list[tuple[float, float]] = []
    for p in first:
        for q in second:
            lo, hi = max(p.start_s, q.start_s), min(p.end_s, q.end_s)
            if hi - lo >= min_duration_s:
                out.append((lo, hi))
    return sorted(out)
