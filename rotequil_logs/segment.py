"""Flight phases: ``ground``, ``takeoff``, ``spinup``, ``hover``, ``spindown``, ``landing``, ``transit``.

:func:`segment` splits a flight's timeline ``[0, duration_s]`` into phases that
tile it with no overlap or gap. The thresholds are
:class:`~rotequil_logs.options.SegmentationOptions` (``[segmentation]``).

The rules
---------
1. **On the ground or not.** Where the log says so: disarmed (``armed`` = 0)
   is on the ground; so is a stretch where every logged indicator agrees —
   the land detector says landed (``landed`` = 1) and the thrust setpoint is
   at idle (``thrust_setpoint``, when it varies at all). The first sign of
   flight (land detector off *or* thrust up) starts a candidate flight, so a
   take-off begins when the motors spool up and a landing ends when they
   wind down. A state stream whose first sample comes more than 2 s into
   the log is an event record (ArduPilot's ``EV``): before it the state was
   the opposite.
2. **Confirmed by altitude.** Events alone overstate airborne time, so a
   candidate counts as a flight only if the altitude (``local_position.z_m``,
   smoothed over ``smooth_s``) rises more than ``airborne_height_m`` above the
   ground level before it (the median altitude of the 2 s before), and its
   start (end) is moved to the altitude's own lift-off (touch-down) when the
   events lead (lag) it by more than ``max_event_lag_s``.
3. **No state logged** (trajectory-only logs), or a state that says
   "airborne" from the log's first sample to its last: the ground is the lowest
   altitude level, and only if the log starts or ends sitting still on it
   (its first or last 2 s within ``airborne_height_m / 3`` of it); a flight is
   a stretch more than ``airborne_height_m`` above it, starting and ending
   where the altitude leaves and regains that level.
   A log that neither starts nor ends on the ground (it starts mid-air and
   never lands, like a Crazyflie SD-card log), or whose altitude never leaves
   its lowest level, is **one phase**: ``hover`` if at least 90 % of it has a
   steady altitude and a steady ω_C (rule 4), else ``transit``. A flight
   already airborne at the log's start (or still airborne at its end) has no
   take-off (landing): that stretch is ``transit``.
4. **Hover** = a steady altitude (smoothed vertical speed below
   ``steady_vz_m_s``) and a steady ω_C (static: ``|ω_C|`` below
   ``rotating_omega_rad_s``; rotating: ``|dω_C/dt|·1 s`` within
   ``steady_omega_frac`` of ``|ω_C|``), airborne, for at least ``min_hover_s``.
   A flight may hold several; two hovers at the same altitude and rate
   separated by less than ``min_hover_s`` are one.
5. **Between the anchors** (take-off, hovers, landing): before the first
   hover, ``takeoff`` until the altitude settles, then ``spinup`` if the
   hover rotates; after the last, ``spindown`` (if it rotated) until the
   altitude starts to fall, then ``landing``; between two hovers,
   ``spinup``/``spindown`` if ω_C changes, else ``transit``. A flight
   without a hover is ``takeoff`` up to its highest point, then ``landing``.
6. **Edges to a fraction of a second.** Each hover edge and the take-off /
   spin-up split is placed where the changing signal (altitude or ω_C)
   meets its plateau: the approach ``d(t)`` (0 on the plateau, 1 at the
   other level) is fitted between 5 % and 50 % by ``(c·|t − t_edge|)^k`` for
   k = 1, 2, 3 (linear, quadratic and cubic approaches: ramps and smooth
   steps), and the best fit's ``t_edge`` is the boundary.

Without any altitude the flight between the events is one ``transit`` phase.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._signal import BoolArray, FloatArray, moving_average, resample, uniform_grid
from .errors import MissingSignalError
from .kinematics import Kinematics, formation_kinematics
from .model.params import SystemParams
from .options import SegmentationOptions
from .results import Phase
from .streams import FlightLog, Stream
from .vocab import PhaseName

__all__ = ["GRID_DT_S", "analyse", "segment"]

#: Step of the segmentation grid, s.
GRID_DT_S = 0.05
#: A state stream starting later than this is an event record (state before it = the opposite), s.
LATE_STATE_S = 2.0
#: Without state streams, a log starts (ends) on the ground only if its first (last) this-many seconds sit still at its lowest level, s.
GROUND_STILL_S = 2.0
#: An edge is where the signal comes within this fraction of its step from the plateau.
EDGE_BAND = 0.01
#: Length of plateau beside an edge whose median is the plateau's level, s.
EDGE_PLATEAU_S = 2.0
#: Width of the light smoothing used to place edges, s.
EDGE_SMOOTH_S = 0.25


@dataclass(frozen=True, slots=True)
class _Signals:
    t: FloatArray
    z: FloatArray  # smoothed altitude (NaN where unknown)
    zl: FloatArray  # lightly smoothed altitude
    vz: FloatArray
    w: FloatArray  # smoothed omega (NaN where unknown)
    wl: FloatArray
    dw: FloatArray
    alt_ok: BoolArray  # steady altitude: |vz| below steady_vz_m_s (rule 4)


@dataclass(frozen=True, slots=True)
class _Hover:
    start: int
    end: int  # exclusive index
    z: float
    w: float  # 0 for a static hover


def _state(s: Stream | None, column: str, grid: FloatArray) -> FloatArray:
    """Tri-state (1, 0, NaN) on the grid by sample-and-hold; see rule 1 for late streams."""
    out = np.full(grid.shape, np.nan)
    if s is None:
        return out
    t, v = s.t_s, s[column]
    ok = np.isfinite(t) & np.isfinite(v)
    t, v = t[ok], (v[ok] > 0.5).astype(np.float64)
    if t.size == 0:
        return out
    i = np.searchsorted(t, grid, side="right") - 1
    have = i >= 0
    out[have] = v[i[have]]
    before = ~have
    out[before] = 1.0 - v[0] if t[0] > grid[0] + LATE_STATE_S else v[0]
    return out


def _thrust_idle(log: FlightLog, grid: FloatArray) -> FloatArray:
    """1 where the thrust is at idle, 0 where it is up, NaN where unknown or uninformative."""
    out = np.full(grid.shape, np.nan)
    s = log.streams.get("thrust_setpoint")
    col = "thrust_z_norm"
    if s is None or col not in s.valid_columns():
        cands = [x for x in log.streams_of("thrust") if x.valid_columns()]
        if not cands:
            return out
        s, col = cands[0], cands[0].valid_columns()[0]
    y = resample(s.t_s, s[col], grid)
    fin = y[np.isfinite(y)]
    if fin.size < 10:
        return out
    lo, hi = float(np.percentile(fin, 5)), float(np.percentile(fin, 95))
    if not hi > 0 or hi - lo < 0.5 * abs(hi):  # never off (mid-air log) or never on: says nothing
        return out
    level = lo + 0.15 * (hi - lo)
    ok = np.isfinite(y)
    out[ok] = (y[ok] < level).astype(np.float64)
    return out


def _altitude_stream(log: FlightLog) -> Stream | None:
    lp = log.streams.get("local_position")
    if lp is not None and "z_m" in lp.valid_columns():
        return lp
    poses = [s for s in log.streams_of("pose") if s.name != "pose[payload]" and "z_m" in s.valid_columns()]
    return poses[0] if len(poses) == 1 else None


def _runs(mask: BoolArray) -> list[tuple[int, int]]:
    """``[start, end)`` index pairs of the True runs of ``mask``."""
    if mask.size == 0:
        return []
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _median(x: FloatArray) -> float:
    f = x[np.isfinite(x)]
    return _median_of(f) if f.size else float("nan")


def _median_of(f: FloatArray) -> float:
    """``numpy.median`` of a non-empty array without NaN, the same number with less overhead.

    The median is the middle order statistic (the mean of the two middle ones for an even
    size, summed then halved as ``numpy.median`` does); segmentation takes thousands of
    medians of short stretches, where ``numpy.median``'s own bookkeeping is most of the cost.
    """
    n = f.size
    k = n // 2
    if n % 2:
        return float(np.partition(f, k)[k])
    p = np.partition(f, (k - 1, k))
    return float((p[k - 1] + p[k]) / 2.0)


def _noise(y: FloatArray) -> float:
    """White-noise level of ``y`` from the median absolute first difference."""
    d = np.diff(y[np.isfinite(y)])
    return float(1.4826 * _median_of(np.abs(d)) / np.sqrt(2.0)) if d.size >= 4 else 0.0


def _edge(
    y: FloatArray, i0: int, far: float, *, side: int, lo: int, hi: int, level: float | None = None
) -> int | None:
    """Index of the first plateau sample at the edge nearest ``i0`` (rule 6).

    ``side`` is +1 when the plateau follows the edge (an arrival), -1 when it
    precedes it (a departure). The plateau's level is the median of the
    :data:`EDGE_PLATEAU_S` on its side of ``i0``; a sample belongs to it when
    within :data:`EDGE_BAND` of the step ``|far - level|`` (or four noise
    levels, whichever is larger). From ``i0`` the walk goes towards the
    transition while inside the band, or towards the plateau until inside it;
    it stays within ``[lo, hi)``. ``level`` overrides the plateau's level (ω_C
    uses the whole hover's median: it wobbles but does not drift).
    """
    w = max(2, round(EDGE_PLATEAU_S / GRID_DT_S))
    win = y[i0 : i0 + w] if side > 0 else y[max(0, i0 - w + 1) : i0 + 1]
    plateau = _median(win) if level is None else level
    if not np.isfinite(plateau) or not np.isfinite(far) or far == plateau:
        return None
    band = max(EDGE_BAND * abs(far - plateau), 4.0 * _noise(win))
    lo, hi = max(0, lo), min(y.size, hi)
    if not lo <= i0 < hi:
        return None

    def inside(j: int) -> bool:
        return bool(np.isfinite(y[j]) and abs(y[j] - plateau) <= band)

    j = i0
    if inside(j):
        while lo <= j - side < hi and (inside(j - side) or not np.isfinite(y[j - side])):
            j -= side
        while not np.isfinite(y[j]):
            j += side
        return j
    while lo <= j + side < hi:
        j += side
        if inside(j):
            return j
    return None


def _signals(
    log: FlightLog, kinematics: Kinematics | None, grid: FloatArray, opt: SegmentationOptions
) -> _Signals:
    dt = GRID_DT_S
    n, nl = max(1, round(opt.smooth_s / dt)), max(1, round(EDGE_SMOOTH_S / dt))
    alt = _altitude_stream(log)
    z_raw = resample(alt.t_s, alt["z_m"], grid) if alt is not None else np.full(grid.shape, np.nan)
    z = moving_average(z_raw, n)
    zl = moving_average(z_raw, nl)
    vz = np.gradient(z, dt) if z.size > 1 else np.zeros_like(z)
    w_raw = np.full(grid.shape, np.nan)
    if kinematics is not None and kinematics.stream is not None:
        ks = kinematics.stream
        w_raw = resample(ks.t_s, ks["omega_rad_s"], grid)
    w = moving_average(w_raw, n)
    wl = moving_average(w_raw, nl)
    dw = np.gradient(w, dt) if w.size > 1 else np.zeros_like(w)
    with np.errstate(invalid="ignore"):
        alt_ok = np.abs(vz) < opt.steady_vz_m_s
    return _Signals(grid, z, zl, vz, w, wl, dw, alt_ok)


def _steady(sig: _Signals, opt: SegmentationOptions) -> tuple[BoolArray, BoolArray]:
    """Steady hover samples (rule 4) and which of them rotate."""
    with np.errstate(invalid="ignore"):
        rotating = np.abs(sig.w) > opt.rotating_omega_rad_s
        w_ok = ~rotating | (np.abs(sig.dw) < opt.steady_omega_frac * np.abs(sig.w))
    return sig.alt_ok & w_ok, rotating


def _hovers(
    sig: _Signals,
    a: int,
    b: int,
    ground_z: float,
    opt: SegmentationOptions,
    steady: BoolArray,
    rotating: BoolArray,
) -> list[_Hover]:
    dt = GRID_DT_S
    ok = steady[a:b].copy()
    if np.isfinite(ground_z):
        with np.errstate(invalid="ignore"):
            ok &= sig.z[a:b] > ground_z + opt.airborne_height_m
    rot = rotating[a:b]
    out: list[_Hover] = []
    for s, e in _runs(ok):
        # split where the rotation status changes
        cuts = [s, *(s + 1 + np.flatnonzero(np.diff(rot[s:e].astype(np.int8)) != 0)).tolist(), e]
        for s2, e2 in itertools.pairwise(cuts):
            if (e2 - s2) * dt < opt.min_hover_s:
                continue
            i0, i1 = a + s2, a + e2
            wv = _median(sig.w[i0:i1]) if rot[s2] else 0.0
            out.append(_Hover(i0, i1, _median(sig.z[i0:i1]), wv if np.isfinite(wv) else 0.0))
    # merge neighbours at the same altitude and rate separated by a short unsteady gap
    merged: list[_Hover] = []
    for h in out:
        if merged:
            p = merged[-1]
            same_w = abs(h.w - p.w) <= max(
                opt.steady_omega_frac * max(abs(h.w), abs(p.w)), 0.5 * opt.rotating_omega_rad_s
            )
            if (h.start - p.end) * dt < opt.min_hover_s and abs(h.z - p.z) < opt.airborne_height_m and same_w:
                merged[-1] = _Hover(p.start, h.end, _median(sig.z[p.start : h.end]), 0.5 * (p.w + h.w))
                continue
        merged.append(h)
    return merged


def _run_edge(mask: BoolArray, i: int, limit: int, step: int) -> int:
    """Last index from ``i`` towards ``limit`` (by ``step``) with ``mask`` still True."""
    j = i
    while j != limit and 0 <= j + step < mask.size and mask[j + step]:
        j += step
    return j


def _flight_phases(
    sig: _Signals,
    a: int,
    b: int,
    *,
    mid_start: bool,
    mid_end: bool,
    ground_before: float,
    ground_after: float,
    opt: SegmentationOptions,
    steady: BoolArray,
    rotating: BoolArray,
) -> list[tuple[PhaseName, float]]:
    """Phases of one flight ``[t[a], t[b-1]]`` as (name, end time) pairs, in order."""
    t = sig.t
    t_b = float(t[b]) if b < t.size else float(t[-1])
    gz = ground_before if np.isfinite(ground_before) else ground_after
    hovers = _hovers(sig, a, b, gz, opt, steady, rotating)
    out: list[tuple[PhaseName, float]] = []
    if not np.isfinite(sig.z[a:b]).any():
        return [("transit", t_b)]
    if not hovers:
        k = a + int(np.nanargmax(sig.z[a:b]))
        t_k = float(t[k])
        out.append(("transit" if mid_start else "takeoff", t_k))
        out.append(("transit" if mid_end else "landing", t_b))
        return out
    is_rot = [abs(h.w) > opt.rotating_omega_rad_s for h in hovers]
    alt_ok = sig.alt_ok

    def when(i: int | None, default: int) -> float:
        return float(t[i if i is not None else default])

    # before the first hover
    h0 = hovers[0]
    if mid_start:
        if h0.start > a:
            out.append(("transit", float(t[h0.start])))
    else:
        i_alt = _run_edge(alt_ok, h0.start, a, -1)  # where the altitude became steady before this hover
        t_alt = when(_edge(sig.zl, i_alt, gz, side=1, lo=a, hi=h0.end), i_alt)
        if is_rot[0]:
            t_w = when(_edge(sig.w, h0.start, 0.0, side=1, lo=a, hi=h0.end, level=h0.w), h0.start)
            out.append(("takeoff", min(t_alt, t_w)))
            out.append(("spinup", max(t_alt, t_w)))
        else:
            out.append(("takeoff", t_alt))
    # hovers and what lies between them
    for i, h in enumerate(hovers):
        last = h.end - 1
        if i + 1 < len(hovers):
            nxt = hovers[i + 1]
            if abs(nxt.w - h.w) > opt.rotating_omega_rad_s:
                name: PhaseName = "spinup" if abs(nxt.w) > abs(h.w) else "spindown"
                y, p0, p1 = sig.w, h.w, nxt.w
            else:
                name, y, p0, p1 = "transit", sig.zl, h.z, nxt.z
            spin = name != "transit"
            t_end = when(
                _edge(y, last, p1, side=-1, lo=h.start, hi=nxt.start, level=p0 if spin else None), last
            )
            t_next = when(
                _edge(y, nxt.start, p0, side=1, lo=h.end, hi=nxt.end, level=p1 if spin else None), nxt.start
            )
            out.append(("hover", t_end))
            out.append((name, max(t_end, t_next)))
            continue
        if mid_end:
            out.append(("hover", float(t[last])))
            if h.end < b:
                out.append(("transit", t_b))
            continue
        gz2 = ground_after if np.isfinite(ground_after) else gz
        i_dep = _run_edge(alt_ok, last, b - 1, 1)  # the altitude stays steady through a spin-down
        t_dep = when(_edge(sig.zl, i_dep, gz2, side=-1, lo=h.start, hi=b), i_dep)
        if is_rot[i]:
            w_dep = when(_edge(sig.w, last, 0.0, side=-1, lo=h.start, hi=b, level=h.w), last)
            out.append(("hover", min(w_dep, t_dep)))
            out.append(("spindown", t_dep))
        else:
            out.append(("hover", t_dep))
        out.append(("landing", t_b))
    return out


def _trim(
    z: FloatArray,
    a: int,
    b: int,
    g0: float,
    g1: float,
    h: float,
    max_lag_s: float,
    *,
    mid_start: bool,
    mid_end: bool,
) -> tuple[int, int]:
    """Move a flight's event-based start (end) to the altitude's lift-off (touch-down) when it leads (lags) by more than ``max_lag_s`` (rule 2)."""
    dt = GRID_DT_S
    with np.errstate(invalid="ignore"):
        up = np.flatnonzero(z[a:b] > max(g0, g1) + h)
    if up.size == 0:
        return a, b
    lift, down = a + int(up[0]), a + int(up[-1])
    with np.errstate(invalid="ignore"):
        while lift > a and z[lift] > g0 + 0.25 * h:
            lift -= 1
        while down < b - 1 and z[down] > g1 + 0.25 * h:
            down += 1
    if not mid_start and (lift - a) * dt > max_lag_s:
        a = lift
    if not mid_end and (b - 1 - down) * dt > max_lag_s:
        b = down + 1
    return a, b


def _altitude_flights(sig: _Signals, h: float) -> list[tuple[int, int, bool, bool, float, float]]:
    """Flights from the altitude alone (rule 3); empty unless the log starts or ends still on the ground."""
    g = float(np.nanpercentile(sig.z, 2))
    with np.errstate(invalid="ignore"):
        up = sig.z > g + h
    w = round(GROUND_STILL_S / GRID_DT_S)
    if not (_still_at(sig.z, g, h, slice(0, w)) or _still_at(sig.z, g, h, slice(-w, None))):
        return []
    n = sig.z.size
    out = []
    for a, b in _runs(up):
        mid_start, mid_end = a == 0, b == n
        lo, hi = a, b
        if not mid_start:
            e = _edge(sig.zl, a, _median(sig.z[a:b]), side=-1, lo=0, hi=b)
            lo = e if e is not None else a
        if not mid_end:
            e = _edge(sig.zl, b - 1, _median(sig.z[a:b]), side=1, lo=a, hi=n)
            hi = e + 1 if e is not None else b
        out.append((lo, min(hi, n), mid_start, mid_end, g, g))
    return out


def _still_at(z: FloatArray, g: float, h: float, part: slice) -> bool:
    """True when ``z[part]`` sits still (range below h/3) within h/3 of the ground level ``g``."""
    seg = z[part]
    seg = seg[np.isfinite(seg)]
    return bool(seg.size >= 4 and np.ptp(seg) < h / 3 and abs(_median_of(seg) - g) < h / 3)


def _ground_level(z: FloatArray, t: FloatArray, t0: float, t1: float) -> float:
    """Median of ``z`` over ``t0 <= t <= t1`` (``t`` ascending, the grid)."""
    a, b = np.searchsorted(t, t0, side="left"), np.searchsorted(t, t1, side="right")
    return _median(z[a:b])


def segment(
    log: FlightLog, *, kinematics: Kinematics | None, options: SegmentationOptions
) -> tuple[Phase, ...]:
    """Split the flight's timeline ``[0, duration_s]`` into phases (rules in the module docstring).

    Parameters
    ----------
    log : FlightLog
        The vehicle's flight (its own log, joined with other sources where there are some).
    kinematics : Kinematics or None
        The formation's kinematics (:func:`~rotequil_logs.kinematics.formation_kinematics`);
        its ω_C separates spin-up, hover and spin-down. None (or no ω_C): no spin phases.
    options : SegmentationOptions
        Thresholds (``[segmentation]``).

    Returns
    -------
    tuple of Phase
        In time order, tiling ``[0, duration_s]``: the first starts at 0, each
        starts where the previous ends, the last ends at ``duration_s``.

    Raises
    ------
    MissingSignalError
        The log holds neither an altitude (``local_position``) nor an armed or
        landed state, so nothing tells flight from ground.
    """
    duration = float(log.duration_s) if np.isfinite(log.duration_s) and log.duration_s > 0 else 0.0
    if duration <= 0.0:
        return (Phase("ground", 0.0, max(0.0, duration)),)
    grid = uniform_grid(0.0, duration, GRID_DT_S)
    sig = _signals(log, kinematics, grid, options)
    armed = (
        _state(log.streams.get("armed"), "armed", grid)
        if "armed" in log.streams
        else np.full(grid.shape, np.nan)
    )
    landed = (
        _state(log.streams.get("landed"), "landed", grid)
        if "landed" in log.streams
        else np.full(grid.shape, np.nan)
    )
    idle = _thrust_idle(log, grid)
    has_z = bool(np.isfinite(sig.z).any())
    has_state = bool(np.isfinite(armed).any() or np.isfinite(landed).any() or np.isfinite(idle).any())
    if not has_z and not has_state:
        have = ", ".join(log.streams) or "none"
        raise MissingSignalError(
            f"{log.source}: cannot tell flight from ground without an altitude (local_position) or an "
            f"armed/landed state; streams found: {have}."
        )
    steady, rotating = _steady(sig, options)
    h = options.airborne_height_m
    t = grid
    flights: list[tuple[int, int, bool, bool, float, float]] = []
    if has_state:
        known = np.isfinite(landed) | np.isfinite(idle)
        agree = (np.isnan(landed) | (landed == 1)) & (np.isnan(idle) | (idle == 1)) & known
        ground = (armed == 0) | agree
        for a, b in _runs(~ground):
            mid_start, mid_end = a == 0, b == grid.size
            g0 = _ground_level(sig.z, t, t[a] - 2.0, t[a]) if not mid_start else float("nan")
            g1 = _ground_level(sig.z, t, t[b - 1], t[b - 1] + 2.0) if not mid_end else float("nan")
            if has_z:
                ref = g0 if np.isfinite(g0) else g1
                zmax = float(np.nanmax(sig.z[a:b])) if np.isfinite(sig.z[a:b]).any() else float("nan")
                if np.isfinite(ref) and not zmax > ref + h:
                    continue  # the altitude does not confirm the events (rule 2)
                if np.isfinite(ref):
                    a, b = _trim(
                        sig.z,
                        a,
                        b,
                        g0 if np.isfinite(g0) else ref,
                        g1 if np.isfinite(g1) else ref,
                        h,
                        options.max_event_lag_s,
                        mid_start=mid_start,
                        mid_end=mid_end,
                    )
            flights.append((a, b, mid_start, mid_end, g0, g1))
    if has_z and (not has_state or (len(flights) == 1 and flights[0][2] and flights[0][3])):
        # no state, or a state that says "airborne" throughout: the altitude alone (rule 3)
        flights = _altitude_flights(sig, h) or flights
    # the whole log one phase (rule 3)
    whole_air = (len(flights) == 1 and flights[0][2] and flights[0][3]) or (not has_state and not flights)
    if whole_air:
        fin = np.isfinite(sig.z)
        frac = float(steady[fin].mean()) if fin.any() else 0.0
        return (Phase("hover" if frac >= 0.9 else "transit", 0.0, duration),)
    seq: list[tuple[PhaseName, float]] = []
    cursor = 0.0
    for a, b, mid_start, mid_end, g0, g1 in flights:
        t_a = float(t[a])
        if t_a > cursor:
            seq.append(("ground", t_a))
        if not has_z:
            seq.append(("transit", float(t[b]) if b < grid.size else duration))
        else:
            seq.extend(
                _flight_phases(
                    sig,
                    a,
                    b,
                    mid_start=mid_start,
                    mid_end=mid_end,
                    ground_before=g0,
                    ground_after=g1,
                    opt=options,
                    steady=steady,
                    rotating=rotating,
                )
            )
        cursor = seq[-1][1]
        if mid_end:  # still airborne when the log ends
            seq[-1] = (seq[-1][0], duration)
            return _tile(seq, duration)
    seq.append(("ground", duration))
    return _tile(seq, duration)


def analyse(
    log: FlightLog,
    *,
    vehicle: str,
    params: SystemParams,
    options: SegmentationOptions,
    partner: FlightLog | None = None,
    beta_ref_deg: float | None = None,
) -> tuple[Kinematics, tuple[Phase, ...]]:
    """Kinematics and phases of one vehicle's flight in one call.

    :func:`~rotequil_logs.kinematics.formation_kinematics` (smoothed over
    ``options.smooth_s``) followed by :func:`segment`; the arguments are theirs.

    Returns
    -------
    (Kinematics, tuple of Phase)
    """
    kin = formation_kinematics(
        log,
        vehicle=vehicle,
        params=params,
        partner=partner,
        beta_ref_deg=beta_ref_deg,
        smooth_s=options.smooth_s,
    )
    return kin, segment(log, kinematics=kin, options=options)


def _tile(seq: Sequence[tuple[PhaseName, float]], duration: float) -> tuple[Phase, ...]:
    """Phases from (name, end) pairs: ends made non-decreasing within [0, duration], empties dropped, equal neighbours merged."""
    phases: list[Phase] = []
    start = 0.0
    for i, (name, end) in enumerate(seq):
        e = duration if i == len(seq) - 1 else float(np.clip(end, start, duration))
        if e <= start:
            continue
        if phases and phases[-1].name == name:
            phases[-1] = Phase(name, phases[-1].start_s, e)
        else:
            phases.append(Phase(name, start, e))
        start = e
    if not phases:
        return (Phase("ground", 0.0, duration),)
    return tuple(phases)
