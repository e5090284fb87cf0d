"""Formation kinematics in the paper's notation: tether angle β, formation rate ω_C, tilt.

:func:`formation_kinematics` turns one vehicle's flight (its own log, joined
with motion capture where there is one) into a ``kinematics`` stream on a
uniform grid over ``[0, duration_s]`` with the columns

``beta_deg``
    angle of the vehicle's tether from vertical (deg);
``omega_rad_s``
    formation rate ω_C, signed, positive counter-clockwise about world +z (rad/s);
``tangential_speed_m_s``
    ``|ω_C| · R`` with R the vehicle's horizontal distance from the formation axis (m/s);
``centre_x_m``, ``centre_y_m``
    the formation axis (circle centre) in the world frame (m);
``tilt_deg``
    angle of the vehicle's thrust axis (body +z) from vertical, from the
    ``attitude`` quaternion (or the vehicle's motion-capture pose) (deg).

Where β comes from (``beta_source``), in order of preference:

``"mocap"``
    the payload's position ``pose[payload]`` measured by motion capture, and the
    vehicle's (``pose[<vehicle>]`` from the same motion capture, else its
    ``local_position``): β is the angle of vehicle − payload from vertical
    (:func:`cable_angle_deg`), and the axis passes through the payload.
``"onboard"``
    the same geometry, from a ``pose[payload]`` that is the vehicle's own
    estimate of the payload's position (its stream's ``provenance.origin`` is
    ``"onboard"``, from the mapping rule's ``origin``): a Crazyflie running the
    col-trans payload controller logs its estimate of the payload beside its own
    position. Nothing outside the vehicle measured the angle.
``"vehicles"``
    both vehicles' positions (``partner``, on the same timeline and in the same
    world frame): their separation is ``2 ℓ sin β``; the axis is the midpoint.
    :func:`partner_used` says whether a log's kinematics would use a partner.
``"circle"``
    one vehicle's circular motion about the formation axis: a least-squares
    circle through the last :data:`CIRCLE_WINDOW_S` of horizontal positions
    (accepted where the arc is round enough to fit) gives radius R and the
    axis; ``β = asin(R / ℓ)``. Measured only while the formation rotates, for
    at least twice that window without a break.
``"reference"``
    nothing to measure it from: β is ``beta_ref_deg`` (``--beta``), not a measurement.
``"none"``
    no measurement and no reference: ``beta_deg`` is NaN.

ω_C is the time derivative of the unwrapped angle of the vehicle about the axis
(of the vehicle–vehicle baseline for ``"vehicles"``), after a centred moving
average over ``smooth_s``; it is NaN where the vehicle is within 5 % of ℓ of
the axis (the angle is then noise). Its gaps (a circle too slow to fit; the
part of the flight a motion-capture recording does not cover) are filled,
within each stretch where the vehicle keeps moving faster than
:data:`MIN_TURN_SPEED_M_S` and that ω_C measures somewhere, with the turn
rate of the vehicle's horizontal velocity from its own position: on a circle
about a fixed axis the two are equal.

Examples
--------
A vehicle circling a payload at ω = 1.5 rad/s on a 1.2 m tether at β = 40°:

>>> from pathlib import Path
>>> import numpy as np
>>> from rotequil_logs.model.params import SystemParams
>>> from rotequil_logs.streams import FlightLog, Provenance, Stream
>>> t = np.arange(0.0, 20.0, 0.02)
>>> R, h = 1.2 * np.sin(np.radians(40)), 1.2 * np.cos(np.radians(40))
>>> pose = lambda x, y, z: {"x_m": x, "y_m": y, "z_m": z}
>>> p = Stream("pose[payload]", t, pose(0 * t, 0 * t, 0 * t + 1.0), Provenance("m", "", "p"))
>>> v = Stream("pose[q]", t, pose(R * np.cos(1.5 * t), R * np.sin(1.5 * t), 1.0 + h + 0 * t), Provenance("m", "", "q"))
>>> log = FlightLog(Path("m.bag"), "ros1", "", 20.0, streams={s.name: s for s in (p, v)})
>>> k = formation_kinematics(log, vehicle="q", params=SystemParams(tether_length_m=1.2))
>>> k.beta_source, round(float(np.nanmedian(k.stream["beta_deg"])), 3), round(float(np.nanmedian(k.stream["omega_rad_s"])), 3)
('mocap', 40.0, 1.5)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._signal import BoolArray, FloatArray, median_dt, moving_average, resample, resample_many, uniform_grid
from .model.params import SystemParams
from .streams import FlightLog, Provenance, Stream
from .vocab import BetaSource

__all__ = [
    "CIRCLE_WINDOW_S",
    "KINEMATICS_COLUMNS",
    "MIN_TURN_SPEED_M_S",
    "Kinematics",
    "cable_angle_deg",
    "formation_kinematics",
    "partner_used",
    "tilt_deg",
]

#: Columns of the ``kinematics`` stream.
KINEMATICS_COLUMNS: tuple[str, ...] = (
    "beta_deg",
    "omega_rad_s",
    "tangential_speed_m_s",
    "centre_x_m",
    "centre_y_m",
    "tilt_deg",
)

#: Slowest horizontal speed at which the velocity's direction gives a turn rate, m/s.
MIN_TURN_SPEED_M_S = 0.15

#: Length of the sliding window of the circle fit (``beta_source = "circle"``), s.
CIRCLE_WINDOW_S = 3.0


@dataclass(frozen=True, slots=True)
class Kinematics:
    """The formation's kinematics for one vehicle.

    Attributes
    ----------
    stream : Stream or None
        The ``kinematics`` stream (columns :data:`KINEMATICS_COLUMNS`) on the
        flight's timeline; None when the log holds neither positions nor attitude.
    beta_source : {"mocap", "onboard", "vehicles", "circle", "reference", "none"}
        Where ``beta_deg`` comes from (module docstring).
    warnings : tuple of str
        Doubts found on the way (a tether distance unlike ℓ, β measured only
        part of the time...), one sentence each.
    """

    stream: Stream | None
    beta_source: BetaSource
    warnings: tuple[str, ...] = ()


def cable_angle_deg(vehicle_m: FloatArray, payload_m: FloatArray) -> FloatArray:
    """Angle of the cable (payload → vehicle) from vertical, deg.

    Parameters
    ----------
    vehicle_m, payload_m : numpy.ndarray
        Positions, shape (n, 3), world ENU (m).

    Examples
    --------
    >>> import numpy as np
    >>> cable_angle_deg(np.array([[0.5, 0.0, 1.5 + 0.5]]), np.array([[0.0, 0.0, 1.5]])).round(6)
    array([45.])
    """
    r = np.asarray(vehicle_m, dtype=np.float64) - np.asarray(payload_m, dtype=np.float64)
    out: FloatArray = np.degrees(np.arctan2(np.hypot(r[:, 0], r[:, 1]), r[:, 2]))
    return out


def tilt_deg(qw: FloatArray, qx: FloatArray, qy: FloatArray, qz: FloatArray) -> FloatArray:
    """Angle of body +z from world +z for scalar-first quaternions (FLU → ENU), deg.

    Examples
    --------
    >>> import numpy as np
    >>> a = np.radians(10.0) / 2  # 10 deg about body x
    >>> tilt_deg(np.array([np.cos(a)]), np.array([np.sin(a)]), np.array([0.0]), np.array([0.0])).round(6)
    array([10.])
    """
    n2 = qw * qw + qx * qx + qy * qy + qz * qz
    with np.errstate(invalid="ignore", divide="ignore"):
        c = 1.0 - 2.0 * (qx * qx + qy * qy) / n2
    out: FloatArray = np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
    return out


def _xyz(s: Stream, grid: FloatArray) -> FloatArray:
    return np.column_stack(resample_many(s.t_s, [s[c] for c in ("x_m", "y_m", "z_m")], grid))


def _has_xyz(s: Stream | None) -> bool:
    return s is not None and {"x_m", "y_m", "z_m"} <= set(s.valid_columns()) and len(s) >= 2


def _has_quat(s: Stream | None) -> bool:
    return s is not None and {"qw", "qx", "qy", "qz"} <= set(s.valid_columns()) and len(s) >= 2


def _rate(theta: FloatArray, dt: float, smooth_s: float) -> FloatArray:
    """d/dt of an angle with NaN gaps: unwrapped per valid run, smoothed, differentiated."""
    ok = np.isfinite(theta)
    out = np.full(theta.shape, np.nan)
    if ok.sum() < 3:
        return out
    idx = np.flatnonzero(ok)
    run_breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate(([0], run_breaks + 1))
    ends = np.concatenate((run_breaks + 1, [idx.size]))
    n = max(1, round(smooth_s / dt))
    for a, b in zip(starts, ends, strict=True):
        seg = idx[a:b]
        if seg.size < 3:
            continue
        th = moving_average(np.unwrap(theta[seg]), n)
        out[seg] = np.gradient(th, dt)
    return out


def _heading(s: Stream, grid: FloatArray) -> FloatArray:
    """Unwrapped direction of the horizontal velocity on ``grid`` (rad); NaN below :data:`MIN_TURN_SPEED_M_S`."""
    t = s.t_s
    n = max(1, round(0.5 / median_dt(t)))
    x, y = moving_average(s["x_m"], n), moving_average(s["y_m"], n)
    with np.errstate(invalid="ignore"):
        vx, vy = np.gradient(x, t), np.gradient(y, t)
        moving = np.hypot(vx, vy) > MIN_TURN_SPEED_M_S
    heading = np.where(moving, np.arctan2(vy, vx), np.nan)
    return resample(t, _unwrap(heading), grid)


def _long_runs(mask: BoolArray, n: int) -> BoolArray:
    """``mask`` with its True runs shorter than ``n`` samples cleared."""
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    starts, ends = np.flatnonzero(np.diff(m) == 1), np.flatnonzero(np.diff(m) == -1)
    out = np.zeros_like(mask)
    for a, b in zip(starts, ends, strict=True):
        if b - a >= n:
            out[a:b] = True
    return out


def _fill_turn_rate(omega: FloatArray, turn: FloatArray, n_min: int) -> FloatArray:
    """``omega``'s gaps filled by ``turn`` within each stretch of motion where ``omega`` measures ``n_min`` samples."""
    moving = np.isfinite(turn)
    m = np.concatenate(([False], moving, [False])).astype(np.int8)
    starts, ends = np.flatnonzero(np.diff(m) == 1), np.flatnonzero(np.diff(m) == -1)
    out = omega.copy()
    for a, b in zip(starts, ends, strict=True):
        seg = out[a:b]
        if int(np.isfinite(seg).sum()) >= n_min:
            out[a:b] = np.where(np.isfinite(seg), seg, turn[a:b])
    return out


def _unwrap(theta: FloatArray) -> FloatArray:
    """``numpy.unwrap`` over the finite values, NaN kept where it was."""
    out = theta.copy()
    ok = np.isfinite(theta)
    if ok.any():
        out[ok] = np.unwrap(theta[ok])
    return out


#: Samples per block of the circle fit's sliding sums (a few hundred kB of buffers, reused).
CIRCLE_BLOCK = 16384

_N_SUMS = 9  # w, x, y, xx, yy, xy, z, xz, yz with z = x² + y²


def _circle_fit(
    xy: FloatArray, n: int, *, block: int = CIRCLE_BLOCK
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Sliding (centred, ``n`` samples) least-squares circle through ``xy``.

    The circle ``x² + y² = u0 x + u1 y + u2`` minimising the squared residuals
    (Kåsa's algebraic fit) in each window of ``n`` samples centred on a sample
    (clipped at the ends), NaN positions left out.

    Parameters
    ----------
    xy : numpy.ndarray
        Horizontal positions, shape (m, 2), m.
    n : int
        Window length, samples.
    block : int
        Samples computed at a time: the window sums come from running sums over
        one block (plus the half windows beside it) in small reused buffers,
        and each window's 3×3 normal equations are solved in closed form
        (Cramer's rule), so nothing of shape (m, 9) or (m, 3, 3) is built.

    Returns
    -------
    centre_x, centre_y, radius : numpy.ndarray
        The circle's centre (m) and radius (m), NaN where a window has fewer
        than ``max(8, n // 2)`` valid positions or its equations are singular.
    roundness : numpy.ndarray
        Ratio of the smaller to the larger spread of the window's positions
        (1 for a full circle, 0 for a line).
    spread : numpy.ndarray
        RMS distance of the window's positions from their mean, m.
    """
    m = xy.shape[0]
    cx, cy, r, roundness, spread = (np.full(m, np.nan) for _ in range(5))
    ok: BoolArray = np.all(np.isfinite(xy), axis=1)
    n_min = max(8, n // 2)
    if ok.sum() < n_min:
        return cx, cy, r, roundness, spread
    x0, y0 = float(np.mean(xy[ok, 0])), float(np.mean(xy[ok, 1]))
    h = n // 2
    block = max(1, int(block))
    width = min(m, block + 2 * h) + 1
    # running sums of the nine terms over [lo, j) for one block; row k of `cs` is term k.
    # Each block restarts from the running total at its first needed sample (`carry`), so the
    # sums are the same additions in the same order as one running sum over the whole log.
    cs = np.empty((_N_SUMS, width))
    carry = np.zeros(_N_SUMS)
    for c0 in range(0, m, block):
        c1 = min(c0 + block, m)
        a, b = max(c0 - h, 0), min(c1 + h, m)  # samples any window of the block touches
        k = b - a
        buf = cs[:, : k + 1]
        buf[:, 0] = carry
        w, x, y, xx, yy, xy_, z, xz, yz = buf[:, 1:]
        oks = ok[a:b]
        np.copyto(w, oks)
        x.fill(0.0)
        y.fill(0.0)
        np.subtract(xy[a:b, 0], x0, out=x, where=oks)
        np.subtract(xy[a:b, 1], y0, out=y, where=oks)
        np.multiply(x, x, out=xx)
        np.multiply(y, y, out=yy)
        np.multiply(x, y, out=xy_)
        np.add(xx, yy, out=z)
        np.multiply(x, z, out=xz)
        np.multiply(y, z, out=yz)
        np.cumsum(buf, axis=1, out=buf)
        if c0 >= h and c1 + h <= m:  # no window of the block is clipped: two slices of the sums
            sums = buf[:, 2 * h + 1 : 2 * h + 1 + (c1 - c0)] - buf[:, : c1 - c0]
        else:
            i = np.arange(c0, c1)
            sums = buf[:, np.minimum(i + h + 1, m) - a] - buf[:, np.maximum(i - h, 0) - a]
        N, Sx, Sy, Sxx, Syy, Sxy, Sz, Sxz, Syz = sums
        nxt = max(c1 - h, 0)  # where the next block's sums start
        if c1 < m:
            carry = buf[:, nxt - a].copy()
        # A = [[Sxx, Sxy, Sx], [Sxy, Syy, Sy], [Sx, Sy, N]] is symmetric: cofactors, determinant, Cramer
        c11 = Syy * N - Sy * Sy
        c12 = Sx * Sy - Sxy * N
        c13 = Sxy * Sy - Syy * Sx
        c22 = Sxx * N - Sx * Sx
        c23 = Sxy * Sx - Sxx * Sy
        c33 = Sxx * Syy - Sxy * Sxy
        det = Sxx * c11 + Sxy * c12 + Sx * c13
        good = (n_min <= N) & np.isfinite(det) & (np.abs(det) > 1e-12)
        if not good.any():
            continue
        with np.errstate(invalid="ignore", divide="ignore"):
            u0 = (c11 * Sxz + c12 * Syz + c13 * Sz) / det
            u1 = (c12 * Sxz + c22 * Syz + c23 * Sz) / det
            u2 = (c13 * Sxz + c23 * Syz + c33 * Sz) / det
            # one step of iterative refinement: Cramer's rule alone loses digits where the
            # window's positions hardly spread (standing still); the residual step recovers them
            r0 = Sxz - (Sxx * u0 + Sxy * u1 + Sx * u2)
            r1 = Syz - (Sxy * u0 + Syy * u1 + Sy * u2)
            r2 = Sz - (Sx * u0 + Sy * u1 + N * u2)
            u0 += (c11 * r0 + c12 * r1 + c13 * r2) / det
            u1 += (c12 * r0 + c22 * r1 + c23 * r2) / det
            u2 += (c13 * r0 + c23 * r1 + c33 * r2) / det
            ca, cb = u0 / 2.0, u1 / 2.0
            r2 = u2 + ca * ca + cb * cb
            # roundness: ratio of the spreads of the window's positions (1 for a full circle, 0 for a line)
            mx, my = Sx / N, Sy / N
            vxx = Sxx / N - mx * mx
            vyy = Syy / N - my * my
            vxy = Sxy / N - mx * my
            tr, dd = vxx + vyy, np.sqrt(np.maximum(0.0, (vxx - vyy) ** 2 + 4 * vxy * vxy))
            ratio = np.sqrt(np.clip((tr - dd) / (tr + dd), 0.0, 1.0))
            rad = np.sqrt(np.where(r2 > 0, r2, np.nan))
        sl = slice(c0, c1)
        np.copyto(cx[sl], ca + x0, where=good)
        np.copyto(cy[sl], cb + y0, where=good)
        np.copyto(r[sl], rad, where=good)
        np.copyto(roundness[sl], ratio, where=good)
        np.copyto(spread[sl], np.sqrt(np.maximum(tr, 0.0)), where=good)
    return cx, cy, r, roundness, spread


def _circle_kinematics(
    vpos: Stream, grid: FloatArray, ell: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray] | None:
    """Centre x, y, radius, angle about the centre and β on ``grid`` from the vehicle's circle.

    None where the vehicle never circles long enough (``beta_source = "circle"``, module
    docstring). A function of its own so that its full-length temporaries (the fit on the
    native samples) are gone before the rest of the kinematics runs.
    """
    tb = vpos.t_s
    v = np.column_stack(resample_many(tb, [vpos["x_m"], vpos["y_m"]], tb))  # the circle is horizontal
    step = median_dt(tb)
    n = max(8, round(CIRCLE_WINDOW_S / step))
    b_cx, b_cy, b_radius, round_, spread = _circle_fit(v, n)
    with np.errstate(invalid="ignore"):
        valid = (round_ > 0.3) & (b_radius < ell) & (spread > np.maximum(0.05 * ell, 0.2 * b_radius))
    del round_, spread
    valid = _long_runs(valid, round(2 * CIRCLE_WINDOW_S / step))  # sustained circling only
    if not valid.any():
        return None
    np.logical_not(valid, out=valid)
    for x in (b_cx, b_cy, b_radius):
        x[valid] = np.nan
    del valid
    cx, cy, radius = resample_many(tb, [b_cx, b_cy, b_radius], grid)
    del b_radius
    np.subtract(v[:, 1], b_cy, out=b_cy)
    np.subtract(v[:, 0], b_cx, out=b_cx)
    theta = resample(tb, _unwrap(np.arctan2(b_cy, b_cx)), grid)
    del v, b_cx, b_cy
    beta = np.degrees(np.arcsin(np.clip(radius / ell, 0.0, 1.0)))
    return cx, cy, radius, theta, beta


def _vehicle_position(log: FlightLog, vehicle: str) -> Stream | None:
    """The vehicle's position β is measured from: its motion-capture pose beside a payload, else its own."""
    payload = log.streams.get("pose[payload]")
    own_pose = log.streams.get(f"pose[{vehicle}]")
    lp = log.streams.get("local_position")
    if _has_xyz(payload) and _has_xyz(own_pose):
        return own_pose
    if _has_xyz(lp):
        return lp
    if _has_xyz(own_pose):
        return own_pose
    return None


def partner_used(log: FlightLog, *, vehicle: str) -> bool:
    """Whether :func:`formation_kinematics` of ``log`` would take β from a partner's position.

    It does where the vehicle has a position and nothing sees the payload
    (no ``pose[payload]``): with the payload seen, β is ``"mocap"`` whatever
    the partner; without a vehicle position there is no separation.

    Parameters
    ----------
    log : FlightLog
        The vehicle's flight, joined with its motion capture where there is one.
    vehicle : str
        The vehicle's name (its motion-capture body is ``pose[<vehicle>]``).

    Returns
    -------
    bool

    Examples
    --------
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from rotequil_logs.streams import FlightLog, Provenance, Stream
    >>> t = np.arange(0.0, 1.0, 0.1)
    >>> xyz = {"x_m": 0 * t, "y_m": 0 * t, "z_m": 0 * t + 1.0}
    >>> lp = Stream("local_position", t, xyz, Provenance("q.ulg", "", "lp"))
    >>> log = FlightLog(Path("q.ulg"), "ulog", "", 1.0, streams={"local_position": lp})
    >>> partner_used(log, vehicle="q")
    True
    >>> seen = Stream("pose[payload]", t, xyz, Provenance("m.bag", "", "p"))
    >>> partner_used(FlightLog(Path("q.ulg"), "ulog", "", 1.0, streams={"local_position": lp, "pose[payload]": seen}), vehicle="q")
    False
    """
    return not _has_xyz(log.streams.get("pose[payload]")) and _vehicle_position(log, vehicle) is not None


def formation_kinematics(
    log: FlightLog,
    *,
    vehicle: str,
    params: SystemParams,
    partner: FlightLog | None = None,
    beta_ref_deg: float | None = None,
    smooth_s: float = 1.0,
) -> Kinematics:
    """β, ω_C, tangential speed, axis and tilt of one vehicle (module docstring).

    Parameters
    ----------
    log : FlightLog
        The vehicle's flight: its own log, joined with motion capture where
        there is one (:func:`rotequil_logs.timeline.join`).
    vehicle : str
        The vehicle's name (its motion-capture body is ``pose[<vehicle>]``).
    params : SystemParams
        The system; its tether length ℓ (m) turns distances into β.
    partner : FlightLog, optional
        The other vehicle's flight on the same timeline (its ``local_position``).
    beta_ref_deg : float, optional
        The reference tether angle (``--beta``), deg, used where β cannot be measured.
    smooth_s : float
        Width of the moving average before differentiating the angle, s.

    Returns
    -------
    Kinematics
    """
    ell = params.tether_length_m
    warnings: list[str] = []
    payload = log.streams.get("pose[payload]")
    own_pose = log.streams.get(f"pose[{vehicle}]")
    lp = log.streams.get("local_position")
    vpos = _vehicle_position(log, vehicle)
    att = log.streams.get("attitude")
    if not _has_quat(att):
        att = own_pose if _has_quat(own_pose) else None
    partner_pos = partner.streams.get("local_position") if partner is not None else None
    if partner is not None and not _has_xyz(partner_pos):
        warnings.append(f"{partner.source}: the partner has no local_position, so β is not taken from it.")
        partner_pos = None
    used = [s for s in (vpos, payload if _has_xyz(payload) else None, att) if s is not None]
    if not used:
        return Kinematics(None, "reference" if beta_ref_deg is not None else "none", tuple(warnings))
    dt = float(np.clip(min(median_dt(s.t_s) for s in used), 0.01, 0.1))
    grid = uniform_grid(0.0, max(log.duration_s, dt), dt)
    m = grid.size
    nan = np.full(m, np.nan)
    # placeholders share one all-NaN array (never written in place) until a branch measures them;
    # the stream gets its own copy of any column still unmeasured
    beta, cx, cy, radius, theta = nan, nan, nan, nan, nan
    source: BetaSource = "none"
    other = payload if _has_xyz(payload) else partner_pos
    if vpos is not None and other is not None:
        # derived on the native samples of the sparser stream, then resampled: interpolating a
        # 10 Hz position on a circle would cut its chords and shrink the radius
        base = vpos if len(vpos) <= len(other) else other
        tb = base.t_s
        v, o = _xyz(vpos, tb), _xyz(other, tb)
        r = v - o
        if other is payload:
            b_beta = cable_angle_deg(v, o)
            b_cx, b_cy = o[:, 0], o[:, 1]
            b_radius = np.hypot(r[:, 0], r[:, 1])
            # who located the payload: its stream's mapping says (a pose is a tracked body unless marked)
            source = "onboard" if other.provenance.origin == "onboard" else "mocap"
            fin = np.isfinite(r).all(axis=1)
            dist = float(np.median(np.linalg.norm(r[fin], axis=1))) if fin.any() else float("nan")
            if np.isfinite(dist) and abs(dist - ell) > 0.25 * ell:
                warnings.append(
                    f"{log.source}: the vehicle is a median {dist:.2f} m from the payload but the tether is "
                    f"{ell:g} m; check the tether length and that both positions share one frame."
                )
        else:
            d = np.linalg.norm(r, axis=1)
            with np.errstate(invalid="ignore"):
                over = d > 2 * ell
            if np.any(over):
                warnings.append(
                    f"{log.source}: the vehicles are up to {float(np.nanmax(d)):.2f} m apart, more than 2ℓ = "
                    f"{2 * ell:g} m; β is clipped to 90° there (check the frames and the tether length)."
                )
            b_beta = np.degrees(np.arcsin(np.clip(d / (2 * ell), 0.0, 1.0)))
            b_cx, b_cy = 0.5 * (v[:, 0] + o[:, 0]), 0.5 * (v[:, 1] + o[:, 1])
            b_radius = 0.5 * np.hypot(r[:, 0], r[:, 1])
            source = "vehicles"
        b_theta = np.arctan2(r[:, 1], r[:, 0])
        beta, cx, cy, radius = resample_many(tb, [b_beta, b_cx, b_cy, b_radius], grid)
        theta = resample(tb, _unwrap(np.where(b_radius >= 0.05 * ell, b_theta, np.nan)), grid)
    elif vpos is not None:
        circle = _circle_kinematics(vpos, grid, ell)
        if circle is not None:
            cx, cy, radius, theta, beta = circle
            source = "circle"
            covered = float(np.isfinite(beta).mean())
            if covered < 0.95:
                warnings.append(
                    f"{log.source}: β comes from the vehicle's circle about the formation axis, measured only "
                    f"while it circles ({100 * covered:.0f} % of the log); elsewhere it is NaN."
                )
    if source == "none" and beta_ref_deg is not None:
        beta = np.full(m, float(beta_ref_deg))
        source = "reference"
    omega = _rate(theta, dt, smooth_s)
    own = lp if _has_xyz(lp) else vpos
    if own is not None and np.isfinite(omega).any() and not np.isfinite(omega).all():
        omega = _fill_turn_rate(omega, _rate(_heading(own, grid), dt, smooth_s), round(CIRCLE_WINDOW_S / dt))
    speed = np.abs(omega) * radius
    del theta
    tilt = nan
    if att is not None:
        q = resample_many(att.t_s, [att[c] for c in ("qw", "qx", "qy", "qz")], grid)
        tilt = tilt_deg(*q)
        del q
    beta, cx, cy, tilt = (x.copy() if x is nan else x for x in (beta, cx, cy, tilt))
    fields = {
        "beta_deg": {
            "mocap": "angle of vehicle - pose[payload] from vertical",
            "onboard": "angle of vehicle - pose[payload] from vertical, pose[payload] the vehicle's own estimate",
            "vehicles": "asin(separation / 2 l) with the partner's local_position",
            "circle": "asin(R / l), R from a circle fit of the vehicle's path",
            "reference": "the reference angle given by the user",
            "none": "not measured",
        }[source],
        "omega_rad_s": "d/dt of the vehicle's angle about the formation axis",
        "tilt_deg": f"body +z from vertical, from {att.name if att is not None else 'nothing'}",
    }
    stream = Stream(
        name="kinematics",
        t_s=grid,
        columns={
            "beta_deg": beta,
            "omega_rad_s": omega,
            "tangential_speed_m_s": speed,
            "centre_x_m": cx,
            "centre_y_m": cy,
            "tilt_deg": tilt,
        },
        provenance=Provenance(source=str(log.source), sha256=log.sha256, topic="kinematics", fields=fields),
    )
    return Kinematics(stream, source, tuple(warnings))
