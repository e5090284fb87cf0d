"""One timeline for several sources of one flight (vehicle logs, motion capture).

Every source is put on the timeline of the flight's *reference* (primary) log::

    flight t_s = source t_s + offset_s

:func:`align` finds ``offset_s`` for one source, :func:`shift` moves a log by
an offset and :func:`join` adds the streams of aligned sources to the primary
log.

How an offset is found
----------------------
1. **Forced**: ``forced_offset_s`` (the CLI's ``--offset SOURCE=SECONDS``) is
   used as given (method ``"forced"``, confidence 1).
2. **Cross-correlation**, always run as a check when a signal is shared. The
   shared signal is chosen in this order: the vehicle's own position in the
   reference (``pose[<vehicle>]`` or ``local_position``) against the same
   body's ``pose[<vehicle>]`` in the other source (motion capture names every
   tracked body); ``pose[payload]`` in both (each Crazyflie estimates the
   payload's position); ``local_position`` in both (two vehicles of one
   formation climb and land together; altitude only). Altitude ``z`` and
   vertical velocity (its derivative) are resampled on a 0.05 s grid,
   z-scored, and their Pearson correlation is computed for every lag with
   at least :data:`MIN_OVERLAP_S` of overlap (FFT cross-correlation; for two
   recordings of about the same stretch, the shorter at least half the
   longer, :data:`SHORT_OVERLAP_FRAC` of the shorter one's span suffices, but
   at least :data:`SHORT_OVERLAP_S`: uSD logs of a few seconds); the
   mean of the two correlations is the score. The best lag is then refined
   on a 5 ms scan of the native samples (altitude, plus the horizontal
   position when both sources describe the same body in agreeing frames)
   with a parabola through the best three points, which puts two sources
   within a few hundredths of a second of each other.
3. **Absolute time**: when both logs know ``start_utc``, the UTC offset is
   used if the cross-correlation agrees with it within
   :data:`UTC_AGREEMENT_S` (method ``"utc"``, confidence the larger of 0.9
   and the check's); if it disagrees, one clock is
   wrong (motion-capture computers often are) and the cross-correlation wins
   (method ``"xcorr:<signal>"``, the disagreement in ``detail``). When no
   shared signal can check it, UTC is used with confidence 0.5.

Confidence (0..1) of a cross-correlation is the product of three factors:
the correlation at the peak (clipped to 0..1); its distinctness,
``min(1, (r_peak - r_second) / 0.2)``, where ``r_second`` is the highest
other peak separated from the main one by a dip; and the overlap,
``min(1, overlap_s / min(20 s, span of the shorter source))``. An alignment is refused with
:class:`~rotequil_logs.errors.AlignmentError` when a signal is flat (altitude
standard deviation below :data:`FLAT_STD_M`), the sources overlap less than
that minimum, the peak correlation is below :data:`MIN_PEAK_R`, or a
second peak comes within :data:`MIN_PEAK_MARGIN` of the first; the message
says to pass ``--offset SOURCE=SECONDS``.

Examples
--------
>>> from datetime import datetime, timezone
>>> from pathlib import Path
>>> import numpy as np
>>> from rotequil_logs.streams import FlightLog, Provenance, Stream
>>> def log(name, t, z):
...     s = Stream("local_position", t, {"x_m": 0 * t, "y_m": 0 * t, "z_m": z}, Provenance(name, "", "lp"))
...     return FlightLog(Path(name), "ulog", "", float(t[-1]), streams={s.name: s})
>>> t = np.arange(0.0, 60.0, 0.02)
>>> z = np.interp(t, [0, 10, 15, 40, 47, 60], [0, 0, 1.2, 1.2, 0, 0])
>>> a = log("a.ulg", t, z)
>>> b = log("b.ulg", t, np.interp(t + 2.37, [0, 10, 15, 40, 47, 60], [0, 0, 1.2, 1.2, 0, 0]))
>>> round(align(a, b, vehicle="quad1").offset_s, 2)
2.37
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ._signal import FloatArray, moving_average, resample
from .errors import AlignmentError
from .results import Alignment
from .streams import FlightLog, LogMessage, Stream

__all__ = [
    "FLAT_STD_M",
    "MIN_OVERLAP_S",
    "MIN_PEAK_MARGIN",
    "MIN_PEAK_R",
    "SHORT_OVERLAP_FRAC",
    "SHORT_OVERLAP_S",
    "UTC_AGREEMENT_S",
    "align",
    "join",
    "shift",
]

#: Coarse cross-correlation grid step, s.
GRID_DT_S = 0.05
#: Shortest overlap of the two signals considered, s.
MIN_OVERLAP_S = 10.0
#: A source shorter than MIN_OVERLAP_S must overlap by this fraction of its span (and ≥ SHORT_OVERLAP_S).
SHORT_OVERLAP_FRAC = 0.75
SHORT_OVERLAP_S = 4.0
#: An altitude with a smaller standard deviation than this is flat (nothing to align on), m.
FLAT_STD_M = 0.05
#: Lowest peak correlation accepted.
MIN_PEAK_R = 0.6
#: A second peak within this much of the first makes the alignment ambiguous.
MIN_PEAK_MARGIN = 0.05
#: UTC and cross-correlation agreeing within this are taken as agreeing, s.
UTC_AGREEMENT_S = 0.1


@dataclass(frozen=True, slots=True)
class _Pair:
    """A signal both sources carry: the two streams and a label."""

    ref: Stream
    other: Stream
    label: str
    same_body: bool


@dataclass(frozen=True, slots=True)
class _Xcorr:
    offset_s: float
    confidence: float
    r_peak: float
    r_second: float
    overlap_s: float
    channels: str


def _body_stream(log: FlightLog, vehicle: str) -> Stream | None:
    for name in (f"pose[{vehicle}]", "local_position"):
        s = log.streams.get(name)
        if s is not None and "z_m" in s.valid_columns():
            return s
    return None


def _with_z(log: FlightLog, name: str) -> Stream | None:
    s = log.streams.get(name)
    return s if s is not None and "z_m" in s.valid_columns() and len(s) >= 4 else None


def _shared_signal(reference: FlightLog, other: FlightLog, vehicle: str) -> _Pair | None:
    ref_body = _body_stream(reference, vehicle)
    oth_body = _with_z(other, f"pose[{vehicle}]")
    if ref_body is not None and oth_body is not None:
        return _Pair(ref_body, oth_body, f"{ref_body.name}~{oth_body.name}", True)
    rp, op = _with_z(reference, "pose[payload]"), _with_z(other, "pose[payload]")
    if rp is not None and op is not None:
        return _Pair(rp, op, "pose[payload]", True)
    rl, ol = _with_z(reference, "local_position"), _with_z(other, "local_position")
    if rl is not None and ol is not None:
        return _Pair(rl, ol, "local_position.z_m", False)
    return None


def _grid_signal(s: Stream, dt: float) -> tuple[float, FloatArray, FloatArray]:
    """Altitude and vertical velocity of ``s`` on a uniform grid (gaps bridged linearly)."""
    t, z = s.t_s, s["z_m"]
    ok = np.isfinite(t) & np.isfinite(z)
    t, z = t[ok], z[ok]
    g = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    zg = np.interp(g, t, z)
    vz = np.gradient(moving_average(zg, max(1, round(0.5 / dt))), dt)
    vz = np.where(np.isfinite(vz), vz, 0.0)
    return float(g[0]), zg, vz


def _zscore(x: FloatArray) -> FloatArray:
    sd = float(x.std())
    return (x - x.mean()) / sd if sd > 0 else x * 0.0


def _pearson_by_lag(
    x: FloatArray, y: FloatArray, min_overlap: int
) -> tuple[npt.NDArray[np.int64], FloatArray]:
    from .calibration.align import _pearson_by_lag as pearson

    return pearson(x, y, min_overlap)


def _second_peak(r: FloatArray, k: int, dt: float) -> float:
    """Highest local maximum of ``r`` other than ``k`` separated from it by a dip of 0.1."""
    fin = np.isfinite(r)
    rr = np.where(fin, r, -np.inf)
    inner = np.flatnonzero((rr[1:-1] > rr[:-2]) & (rr[1:-1] >= rr[2:]) & fin[1:-1]) + 1
    best = -1.0
    if inner.size == 0:
        return best
    # running minimum between each candidate and the main peak
    for i in inner[np.argsort(-rr[inner])]:
        if abs(int(i) - k) * dt < 0.5:
            continue
        lo, hi = (int(i), k) if i < k else (k, int(i))
        dip = float(np.min(rr[lo : hi + 1]))
        if dip < rr[i] - 0.1:
            best = float(rr[i])
            break
    return best


def _fine_score(pair: _Pair, offsets: FloatArray, channels: Sequence[str]) -> FloatArray:
    """Mean Pearson r over ``channels`` of the reference against the other shifted by each offset."""
    rt = pair.ref.t_s
    out = np.full(offsets.shape, -np.inf)
    ot = pair.other.t_s
    for n, off in enumerate(offsets):
        rs: list[float] = []
        at = rt - off
        sel = (at >= ot[0]) & (at <= ot[-1])
        if sel.sum() < 8:
            continue
        for c in channels:
            x = pair.ref[c][sel]
            y = resample(ot, pair.other[c], at[sel])
            ok = np.isfinite(x) & np.isfinite(y)
            if ok.sum() < 8:
                continue
            sx, sy = float(np.std(x[ok])), float(np.std(y[ok]))
            if sx <= 0 or sy <= 0:
                continue
            rs.append(float(np.corrcoef(x[ok], y[ok])[0, 1]))
        if rs:
            out[n] = float(np.mean(rs))
    return out


def _parabola(ym: float, y0: float, yp: float) -> float:
    den = ym - 2.0 * y0 + yp
    if not np.isfinite(den) or den == 0.0:
        return 0.0
    return float(np.clip(0.5 * (ym - yp) / den, -0.5, 0.5))


def _cross_correlate(pair: _Pair, source: str, reference: str) -> _Xcorr:
    """Offset of ``pair.other`` onto ``pair.ref`` by cross-correlation, or AlignmentError."""
    what = f"cannot align {source} with {reference} on {pair.label}"
    advice = f"pass --offset {Path(source).name}=SECONDS (flight time = source time + SECONDS)."
    dt = GRID_DT_S
    r0, rz, rv = _grid_signal(pair.ref, dt)
    o0, oz, ov = _grid_signal(pair.other, dt)
    for label, z in (("reference", rz), ("other", oz)):
        if float(np.std(z)) < FLAT_STD_M:
            who = reference if label == "reference" else source
            raise AlignmentError(
                f"{what}: the altitude in {who} is flat (std {float(np.std(z)):.3f} m), "
                f"so there is nothing to match; {advice}"
            )
    # two short recordings of one flight (uSD logs of a few seconds) match over most of the shorter one
    shorter_s, longer_s = dt * min(rz.size, oz.size), dt * max(rz.size, oz.size)
    need_s = MIN_OVERLAP_S
    if shorter_s >= 0.5 * longer_s:  # two recordings of about the same stretch, not a clip of a long log
        need_s = min(MIN_OVERLAP_S, max(SHORT_OVERLAP_S, SHORT_OVERLAP_FRAC * shorter_s))
    min_overlap = round(need_s / dt)
    if min(rz.size, oz.size) < min_overlap:
        raise AlignmentError(
            f"{what}: one source spans {shorter_s:.1f} s, less than the {need_s:g} s needed to match; {advice}"
        )
    lags, r_z = _pearson_by_lag(_zscore(rz), _zscore(oz), min_overlap)
    _, r_v = _pearson_by_lag(_zscore(rv), _zscore(ov), min_overlap)
    r = 0.5 * (r_z + r_v)
    k = int(np.argmax(r))
    r_peak = float(r[k])
    if not np.isfinite(r_peak):
        raise AlignmentError(f"{what}: the sources never overlap by {need_s:g} s; {advice}")
    r_second = _second_peak(r, k, dt)
    coarse = r0 - o0 + float(lags[k]) * dt
    overlap_s = dt * float(min(rz.size, oz.size + lags[k]) - max(0, lags[k]))
    if r_peak < MIN_PEAK_R:
        raise AlignmentError(
            f"{what}: the best match correlates only {r_peak:.2f} (at {coarse:+.2f} s), too weak to trust; {advice}"
        )
    if r_peak - r_second < MIN_PEAK_MARGIN:
        raise AlignmentError(
            f"{what}: two offsets match about equally well (correlation {r_peak:.3f} at {coarse:+.2f} s "
            f"and {r_second:.3f} elsewhere), so the alignment is ambiguous; {advice}"
        )
    # refine on the native samples
    channels = ["z_m"]
    if pair.same_body:
        for c in ("x_m", "y_m"):
            if c in pair.ref.valid_columns() and c in pair.other.valid_columns():
                rc = _fine_score(pair, np.array([coarse]), [c])
                if np.isfinite(rc[0]) and rc[0] > 0.9:  # frames agree: the channel correlates > 0.9
                    channels.append(c)
    step = 0.005
    trial = coarse + np.arange(-2 * dt, 2 * dt + 0.5 * step, step)
    score = _fine_score(pair, trial, channels)
    best = coarse
    if np.isfinite(score).any():
        i = int(np.argmax(score))
        best = float(trial[i])
        if 0 < i < score.size - 1 and np.isfinite(score[i - 1]) and np.isfinite(score[i + 1]):
            best += _parabola(float(score[i - 1]), float(score[i]), float(score[i + 1])) * step
    distinct = 1.0 if r_second < -0.5 else min(1.0, (r_peak - r_second) / 0.2)
    confidence = max(0.0, min(1.0, r_peak)) * distinct * min(1.0, overlap_s / min(20.0, shorter_s))
    return _Xcorr(best, confidence, r_peak, r_second, overlap_s, "+".join(channels))


def align(
    reference: FlightLog,
    other: FlightLog,
    *,
    vehicle: str,
    forced_offset_s: float | None = None,
    name: str | None = None,
) -> Alignment:
    """Put ``other`` on ``reference``'s timeline: ``flight t_s = other t_s + offset_s``.

    Parameters
    ----------
    reference : FlightLog
        The flight's primary (vehicle) log; its ``t_s`` is the flight's timeline.
    other : FlightLog
        Another source of the same flight (motion capture, the partner vehicle).
    vehicle : str
        The reference vehicle's name; motion capture names its body ``pose[<vehicle>]``.
    forced_offset_s : float, optional
        An offset given by the user (``--offset``), s; used without checking.
    name : str, optional
        The source's name in the result; default ``str(other.source)``.

    Returns
    -------
    Alignment
        ``offset_s`` (s), ``method`` (``"forced"``, ``"utc"`` or ``"xcorr:<signal>"``),
        ``confidence`` (0..1, see the module docstring) and a ``detail`` sentence.

    Raises
    ------
    AlignmentError
        No absolute time and no usable shared signal, or the cross-correlation is
        ambiguous (flat signals, two similar peaks, too little overlap).
    """
    source = name if name is not None else str(other.source)
    if forced_offset_s is not None:
        if not np.isfinite(forced_offset_s):
            raise AlignmentError(f"the offset given for {source} is not a finite number of seconds.")
        return Alignment(source, float(forced_offset_s), "forced", 1.0, "given with --offset")
    utc: float | None = None
    if reference.start_utc is not None and other.start_utc is not None:
        utc = (other.start_utc - reference.start_utc).total_seconds()
    pair = _shared_signal(reference, other, vehicle)
    if pair is None:
        if utc is not None:
            return Alignment(
                source, utc, "utc", 0.5, "start_utc of both logs; no shared signal to check it against"
            )
        raise AlignmentError(
            f"cannot align {source} with {reference.source}: neither knows its absolute start time and they "
            f"share no position signal (local_position, pose[{vehicle}], pose[payload]); "
            f"pass --offset {Path(source).name}=SECONDS."
        )
    try:
        xc = _cross_correlate(pair, source, str(reference.source))
    except AlignmentError as err:
        if utc is None:
            raise
        return Alignment(source, utc, "utc", 0.5, f"start_utc of both logs, unchecked: {err}")
    if utc is not None and abs(utc - xc.offset_s) <= UTC_AGREEMENT_S:
        return Alignment(
            source,
            utc,
            "utc",
            max(0.9, xc.confidence),
            f"start_utc of both logs; cross-correlation of {pair.label} agrees within "
            f"{abs(utc - xc.offset_s):.3f} s",
        )
    detail = (
        f"peak correlation {xc.r_peak:.3f} on {xc.channels}, next peak {xc.r_second:.3f}, "
        f"overlap {xc.overlap_s:.1f} s"
    )
    if utc is not None:
        detail += f"; start_utc says {utc:+.3f} s, {xc.offset_s - utc:+.3f} s off (a clock is wrong)"
    return Alignment(source, xc.offset_s, f"xcorr:{pair.label}", xc.confidence, detail)


def _shift_stream(s: Stream, offset_s: float, name: str | None = None) -> Stream:
    return Stream(
        name=s.name if name is None else name,
        t_s=s.t_s + offset_s,
        columns=s.columns,
        provenance=s.provenance,
        labels=s.labels,
    )


def shift(log: FlightLog, offset_s: float) -> FlightLog:
    """``log`` with every time moved by ``offset_s`` (new ``t_s = t_s + offset_s``).

    ``start_utc`` (the absolute time of ``t_s = 0``) moves the other way, so
    every sample keeps its absolute time; the duration is unchanged.
    """
    from datetime import timedelta

    return dataclasses.replace(
        log,
        start_utc=None if log.start_utc is None else log.start_utc - timedelta(seconds=offset_s),
        streams={n: _shift_stream(s, offset_s) for n, s in log.streams.items()},
        parameter_changes=tuple((t + offset_s, k, v) for t, k, v in log.parameter_changes),
        messages=tuple(LogMessage(m.t_s + offset_s, m.level, m.text) for m in log.messages),
    )


def join(primary: FlightLog, others: Sequence[tuple[FlightLog, Alignment]]) -> FlightLog:
    """The primary log with the streams of aligned sources added on its timeline.

    A stream whose name the flight already has is renamed ``<name>@<file stem>``
    (``local_position@rot_b60_quad2``), so names stay unique and the primary's
    own streams keep theirs; every stream keeps its provenance (source file,
    topic). The flight's duration, ``start_utc`` and parameters are the
    primary's; the others' warnings are kept, prefixed with their file.
    """
    streams: dict[str, Stream] = dict(primary.streams)
    warnings = list(primary.warnings)
    topics = list(primary.topics)
    messages = list(primary.messages)
    metadata = dict(primary.metadata)
    for i, (log, alignment) in enumerate(others):
        moved = shift(log, alignment.offset_s)
        stem = Path(log.source).name.split(".")[0] or f"source{i + 1}"
        for s in moved:
            new = s.name
            if new in streams:
                new = f"{s.name}@{stem}"
                k = 2
                while new in streams:
                    new, k = f"{s.name}@{stem}.{k}", k + 1
            streams[new] = s if new == s.name else _shift_stream(s, 0.0, new)
        warnings.extend(f"{log.source}: {w}" for w in log.warnings)
        topics.extend(log.topics)
        messages.extend(moved.messages)
        metadata[f"joined[{i}]"] = (
            f"{alignment.source} offset {alignment.offset_s:+.3f} s ({alignment.method}, "
            f"confidence {alignment.confidence:.2f})"
        )
    messages.sort(key=lambda m: m.t_s)
    return dataclasses.replace(
        primary,
        streams=streams,
        warnings=tuple(warnings),
        topics=tuple(topics),
        messages=tuple(messages),
        metadata=metadata,
    )
