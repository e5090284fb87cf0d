"""Clock offset between a bench log and a supply's CSV.

Sign convention (used everywhere in the package)::

    log_time_s = psu_time_s + clock_offset_s

so a PSU sample stamped ``t`` (seconds since the CSV's first row) happened at
``t + clock_offset_s`` on the bench log's clock. A positive offset means the
supply started logging after the log did.

Method: both current signals are resampled on one uniform grid (linear
interpolation; a supply may log at 1–2 Hz), z-scored, and their Pearson
correlation is computed for every lag with at least half of the shorter
recording overlapping (FFT cross-correlation plus running sums). The best lag
is refined by a parabola through its neighbours, then by least squares on the
native samples: for offsets within two grid steps, the sparser signal is
regressed (slope and intercept free) on the denser one interpolated at the
shifted times, and the offset with the least squared error (parabola through
a fine scan) wins. The transitions carry the timing, so this lands well
inside one PSU sample interval — provided the steps are not sharper than the
supply's sampling (an ideal step sampled at 1 Hz only fixes the offset to
within one sample).

Examples
--------
>>> import numpy as np
>>> t_log = np.arange(0.0, 60.0, 0.05)
>>> def level(t):  # steps at 10, 25 and 40 s with 0.4 s first-order transitions
...     steps = ((10.0, 2.6), (25.0, 3.0), (40.0, -5.6))
...     return 0.4 + sum(d * np.clip(1 - np.exp(-(t - e) / 0.4), 0, None) for e, d in steps)
>>> t_psu = np.arange(0.0, 55.0, 1.0)  # a 1 Hz supply whose row at t happened at log time t + 3.3
>>> a = estimate_clock_offset(t_log, level(t_log), t_psu, 1.02 * level(t_psu + 3.3) + 0.1)
>>> round(a.offset_s, 2)
3.3
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import CalibrationError

FloatArray = npt.NDArray[np.float64]

__all__ = ["ClockAlignment", "estimate_clock_offset"]


@dataclass(frozen=True, slots=True)
class ClockAlignment:
    """How the supply's clock maps onto the log's.

    Attributes
    ----------
    offset_s : float
        ``log_time_s = psu_time_s + offset_s``, s.
    method : str
        ``"cross-correlation"`` or ``"forced"`` (given by the user).
    correlation : float or None
        Pearson correlation of the two currents at the coarse peak (None
        when forced); below about 0.9 the alignment is doubtful.
    coarse_offset_s : float or None
        The grid-level cross-correlation estimate before refinement, s.
    """

    offset_s: float
    method: str
    correlation: float | None = None
    coarse_offset_s: float | None = None


def _finite(t: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    ok = np.isfinite(t) & np.isfinite(y)
    return t[ok], y[ok]


def _median_dt(t: FloatArray) -> float:
    d = np.diff(t)
    d = d[d > 0]
    return float(np.median(d)) if d.size else 1.0


#: Most points of the resampling grid of one signal (2e6 at 0.02 s is 11 hours).
MAX_GRID_POINTS = 2_000_000


def _grid(t: FloatArray, y: FloatArray, dt: float) -> FloatArray:
    g = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    return np.interp(g, t, y)


def _check_span(name: str, t: FloatArray, dt: float) -> None:
    span = float(t[-1] - t[0])
    if not np.isfinite(span) or span / dt > MAX_GRID_POINTS:
        raise CalibrationError(
            f"the {name} spans {span:,.0f} s, too long to align at {dt:g} s steps (at most "
            f"{MAX_GRID_POINTS * dt:,.0f} s); a time stamp is probably damaged, or trim the recording "
            "to the bench test, or pass --clock-offset."
        )


def _fft_size_real(n: int) -> int:
    """The smallest 2·3·5-smooth length ≥ ``n`` (``scipy.fft.next_fast_len(n, real=True)``)."""
    if n <= 6:
        return n
    best = 1 << (n - 1).bit_length()  # the power of two ≥ n
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            size = p35 * (1 << max(0, (-(-n // p35) - 1).bit_length()))  # p35 · 2^k ≥ n
            best = min(best, size)
            p35 *= 3
        p5 *= 5
    return best


def _cross_correlation(x: FloatArray, y: FloatArray) -> FloatArray:
    # sum_j x[j + k] y[j] for k = -(ny - 1) .. nx - 1: scipy.signal.correlate(x, y, "full", method="fft")
    # computed the same way (real FFTs of the same fast length), with numpy's FFT: bit-identical, and
    # it spares a multi-log ingest the import of scipy.signal (about 0.7 s CPU and 75 MB, issue 12)
    if x.size == 1 or y.size == 1:  # as scipy: a length-one input is a plain product
        product: FloatArray = x * y[::-1]
        return product
    n = x.size + y.size - 1
    size = _fft_size_real(n)
    spectrum = np.fft.rfft(x, size) * np.fft.rfft(y[::-1], size)
    out: FloatArray = np.fft.irfft(spectrum, size)[:n]
    return out


def _pearson_by_lag(
    x: FloatArray, y: FloatArray, min_overlap: int
) -> tuple[npt.NDArray[np.int64], FloatArray]:
    """Pearson r of x[j + k] with y[j] over their overlap, for every lag k."""
    nx, ny = x.size, y.size
    lags = np.arange(-(ny - 1), nx, dtype=np.int64)
    sxy = _cross_correlation(x, y)
    cx, cx2 = np.concatenate(([0.0], np.cumsum(x))), np.concatenate(([0.0], np.cumsum(x * x)))
    cy, cy2 = np.concatenate(([0.0], np.cumsum(y))), np.concatenate(([0.0], np.cumsum(y * y)))
    j0 = np.maximum(0, -lags)
    j1 = np.minimum(ny, nx - lags)
    m = (j1 - j0).astype(np.float64)
    sy, sy2 = cy[j1] - cy[j0], cy2[j1] - cy2[j0]
    sx, sx2 = cx[j1 + lags] - cx[j0 + lags], cx2[j1 + lags] - cx2[j0 + lags]
    with np.errstate(invalid="ignore", divide="ignore"):
        cov = sxy - sx * sy / m
        var = (sx2 - sx * sx / m) * (sy2 - sy * sy / m)
        r = cov / np.sqrt(var)
    r[(m < min_overlap) | ~np.isfinite(r)] = -np.inf
    return lags.astype(np.int64), r


def _parabola_vertex(ym: float, y0: float, yp: float) -> float:
    den = ym - 2.0 * y0 + yp
    if not np.isfinite(den) or den == 0.0:
        return 0.0
    return float(np.clip(0.5 * (ym - yp) / den, -0.5, 0.5))


def _sse_at(
    offset: float,
    dense_t: FloatArray,
    dense_y: FloatArray,
    sparse_t: FloatArray,
    sparse_y: FloatArray,
    sign: float,
    gap_s: float,
) -> tuple[float, int]:
    """SSE of the sparse signal regressed on the dense one, shifted by ``sign * offset``."""
    at = sparse_t + sign * offset
    inside = (at >= dense_t[0]) & (at <= dense_t[-1])
    idx = np.clip(np.searchsorted(dense_t, at), 1, dense_t.size - 1)
    no_gap = (dense_t[idx] - dense_t[idx - 1]) <= gap_s
    sel = inside & no_gap
    if sel.sum() < 4:
        return np.inf, 0
    x = np.interp(at[sel], dense_t, dense_y)
    y = sparse_y[sel]
    n = float(sel.sum())
    dx, dy = x - x.mean(), y - y.mean()
    sxx, sxy, syy = float(dx @ dx), float(dx @ dy), float(dy @ dy)
    sse = syy - (sxy * sxy / sxx if sxx > 0 else 0.0)
    return max(sse, 0.0) / n, int(n)


def _scan(
    centre: float,
    half: float,
    step: float,
    args: tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, float],
) -> tuple[float, bool]:
    """Offset of least SSE on a scan around ``centre`` (parabola-refined); and whether one was found."""
    trial = centre + np.arange(-half, half + 0.5 * step, step)
    sse = np.array([_sse_at(o, *args)[0] for o in trial])
    if not np.isfinite(sse).any():
        return centre, False
    i = int(np.argmin(np.where(np.isfinite(sse), sse, np.inf)))
    best = float(trial[i])
    if 0 < i < sse.size - 1 and np.isfinite(sse[i - 1]) and np.isfinite(sse[i + 1]):
        best += _parabola_vertex(float(sse[i - 1]), float(sse[i]), float(sse[i + 1])) * step
    return best, True


def estimate_clock_offset(
    log_t_s: npt.ArrayLike,
    log_current_a: npt.ArrayLike,
    psu_t_s: npt.ArrayLike,
    psu_current_a: npt.ArrayLike,
    *,
    grid_dt_s: float | None = None,
    min_overlap_frac: float = 0.5,
) -> ClockAlignment:
    """Estimate ``offset_s`` with ``log_time = psu_time + offset_s`` from two current signals.

    Parameters
    ----------
    log_t_s, log_current_a : array_like
        The bench log's reported current: times (s, log clock) and values (A).
    psu_t_s, psu_current_a : array_like
        The supply's current: times (s, supply clock) and values (A).
    grid_dt_s : float, optional
        Resampling step for the cross-correlation, s; default the denser
        signal's median interval, clipped to 0.02–0.1 s.
    min_overlap_frac : float
        Lags leaving less than this fraction of the shorter recording
        overlapping are not considered.

    Returns
    -------
    ClockAlignment

    Raises
    ------
    CalibrationError
        A signal has fewer than four samples or does not change (nothing to
        align on: pass the offset by hand).
    """
    lt, ly = _finite(np.asarray(log_t_s, dtype=np.float64), np.asarray(log_current_a, dtype=np.float64))
    pt, py = _finite(np.asarray(psu_t_s, dtype=np.float64), np.asarray(psu_current_a, dtype=np.float64))
    for name, t, y in (("bench log", lt, ly), ("supply", pt, py)):
        if t.size < 4 or t[-1] - t[0] <= 0:
            raise CalibrationError(
                f"the {name} current has fewer than four timed samples; nothing to align on."
            )
        if float(np.ptp(y)) <= 0:
            raise CalibrationError(
                f"the {name} current never changes, so the clocks cannot be aligned; pass --clock-offset."
            )
    dt_log, dt_psu = _median_dt(lt), _median_dt(pt)
    dt = grid_dt_s if grid_dt_s is not None else float(np.clip(min(dt_log, dt_psu), 0.02, 0.1))
    _check_span("bench log", lt, dt)
    _check_span("supply", pt, dt)
    gx = _grid(lt, ly, dt)
    gy = _grid(pt, py, dt)
    gx = (gx - gx.mean()) / gx.std()
    gy = (gy - gy.mean()) / gy.std()
    min_overlap = max(4, int(min_overlap_frac * min(gx.size, gy.size)))
    lags, r = _pearson_by_lag(gx, gy, min_overlap)
    k = int(np.argmax(r))
    if not np.isfinite(r[k]):
        raise CalibrationError(
            "the two recordings do not overlap enough in time to align them; pass --clock-offset."
        )
    frac = 0.0
    if 0 < k < r.size - 1 and np.isfinite(r[k - 1]) and np.isfinite(r[k + 1]):
        frac = _parabola_vertex(float(r[k - 1]), float(r[k]), float(r[k + 1]))
    coarse = float(lt[0] - pt[0] + (lags[k] + frac) * dt)

    # refine on native samples: regress the sparser signal on the denser one
    if dt_log <= dt_psu:
        dense_t, dense_y, sparse_t, sparse_y, sign = lt, ly, pt, py, 1.0
        gap = max(1.0, 3.0 * dt_log)
    else:
        dense_t, dense_y, sparse_t, sparse_y, sign = pt, py, lt, ly, -1.0
        gap = max(1.0, 3.0 * dt_psu)
    half = 2.0 * dt + 0.5 * max(dt_log, dt_psu)
    args = (dense_t, dense_y, sparse_t, sparse_y, sign, gap)
    step = min(dt / 2.0, 0.02)
    best, found = _scan(coarse, half, step, args)
    if found:
        best, _ = _scan(best, 2.0 * step, step / 10.0, args)
    return ClockAlignment(
        offset_s=best, method="cross-correlation", correlation=float(r[k]), coarse_offset_s=coarse
    )
