"""Hand-written flights for the analysis tests, independent of the project's simulator.

A two-vehicle formation with its own numbers (not the paper's): tether
ℓ = 1.4 m, β = 35°, ω_C = −1.8 rad/s (clockwise), thrust axis tilted 4°.
Altitude follows raised-cosine ramps, ω_C linear ramps; the phases are given
explicitly, so every boundary and value is known. Noise is white Gaussian.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import numpy.typing as npt

from rotequil_logs.streams import FlightLog, Provenance, Stream

FloatArray = npt.NDArray[np.float64]

START_UTC = datetime(2025, 6, 1, 9, 0, 0, tzinfo=UTC)


@dataclass(frozen=True)
class Profile:
    """Piecewise profile: ``knots`` (t, altitude of vehicle 1 m, ω_C rad/s) with the phase names between them."""

    knots: Sequence[tuple[float, float, float]]
    names: Sequence[str]
    tether_m: float = 1.4
    beta_deg: float = 35.0
    tilt_deg: float = 4.0
    centre: tuple[float, float] = (0.3, -0.2)
    theta0: float = 0.4
    extra: dict[str, float] = field(default_factory=dict)

    def phases(self) -> list[tuple[str, float, float]]:
        ts = [k[0] for k in self.knots]
        return [(n, a, b) for n, a, b in zip(self.names, ts[:-1], ts[1:], strict=True)]

    @property
    def duration_s(self) -> float:
        return float(self.knots[-1][0])


def rotating_profile() -> Profile:
    """ground, takeoff (raised cosine, 4 s), spinup (linear, 8 s), hover 30 s, spindown 7 s, landing 4 s, ground."""
    w = -1.8
    return Profile(
        knots=[
            (0.0, 0.05, 0.0),
            (5.0, 0.05, 0.0),
            (9.0, 2.2, 0.0),
            (17.0, 2.2, w),
            (47.0, 2.2, w),
            (54.0, 2.2, 0.0),
            (58.0, 0.05, 0.0),
            (65.0, 0.05, 0.0),
        ],
        names=["ground", "takeoff", "spinup", "hover", "spindown", "landing", "ground"],
    )


def static_two_hovers() -> Profile:
    """A static flight with two hovers at 1.6 m and 2.6 m, a climb between them."""
    return Profile(
        knots=[
            (0.0, 0.05, 0.0),
            (4.0, 0.05, 0.0),
            (8.0, 1.6, 0.0),
            (23.0, 1.6, 0.0),
            (27.0, 2.6, 0.0),
            (45.0, 2.6, 0.0),
            (50.0, 0.05, 0.0),
            (56.0, 0.05, 0.0),
        ],
        names=["ground", "takeoff", "hover", "transit", "hover", "landing", "ground"],
    )


def _cosine_ramp(t: FloatArray, t0: float, t1: float, a: float, b: float) -> FloatArray:
    x = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    out: FloatArray = a + (b - a) * 0.5 * (1.0 - np.cos(np.pi * x))
    return out


def altitude(p: Profile, t: FloatArray) -> FloatArray:
    """Vehicle altitude: raised-cosine ramps between the knots."""
    z = np.full(t.shape, p.knots[0][1])
    for (t0, z0, _), (t1, z1, _) in zip(p.knots[:-1], p.knots[1:], strict=True):
        sel = (t >= t0) & (t <= t1)
        z[sel] = _cosine_ramp(t[sel], t0, t1, z0, z1)
    return z


def omega(p: Profile, t: FloatArray) -> FloatArray:
    """ω_C: linear ramps between the knots."""
    ts = np.array([k[0] for k in p.knots])
    ws = np.array([k[2] for k in p.knots])
    out: FloatArray = np.interp(t, ts, ws)
    return out


def theta(p: Profile, t: FloatArray) -> FloatArray:
    """Angle of vehicle 1 about the axis: θ0 + ∫ω dt (trapezoid on a fine grid)."""
    fine = np.arange(0.0, p.duration_s + 0.001, 0.001)
    w = omega(p, fine)
    th = p.theta0 + np.concatenate(([0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(fine))))
    out: FloatArray = np.interp(t, fine, th)
    return out


def positions(p: Profile, t: FloatArray, *, vehicle: int) -> FloatArray:
    """World position (n, 3) of vehicle 1 or 2 (opposite), or the payload (``vehicle=0``)."""
    b = np.radians(p.beta_deg)
    radius, drop = p.tether_m * np.sin(b), p.tether_m * np.cos(b)
    z = altitude(p, t)
    cx, cy = p.centre
    if vehicle == 0:
        return np.column_stack([np.full(t.shape, cx), np.full(t.shape, cy), z - drop])
    th = theta(p, t) + (0.0 if vehicle == 1 else np.pi)
    return np.column_stack([cx + radius * np.cos(th), cy + radius * np.sin(th), z])


def _qmul(a: FloatArray, b: FloatArray) -> FloatArray:
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.column_stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def attitude(p: Profile, t: FloatArray, rng: np.random.Generator, noise_deg: float) -> FloatArray:
    """Quaternions (n, 4): yaw = θ, thrust axis tilted ``tilt_deg`` about the radial axis, plus noise."""
    th = theta(p, t)
    yaw = np.column_stack([np.cos(th / 2), 0 * th, 0 * th, np.sin(th / 2)])
    half = np.radians(p.tilt_deg) / 2
    axis = np.column_stack([np.cos(th), np.sin(th), 0 * th])  # radial, world frame
    tilt = np.column_stack([np.full(t.shape, np.cos(half)), np.sin(half) * axis])
    q = _qmul(tilt, yaw)
    if noise_deg > 0:
        v = rng.normal(0.0, np.radians(noise_deg), (t.size, 3))
        ang = np.linalg.norm(v, axis=1)
        ax = v / np.where(ang > 0, ang, 1.0)[:, None]
        dq = np.column_stack([np.cos(ang / 2), np.sin(ang / 2)[:, None] * ax])
        q = _qmul(dq, q)
    return q


def _stream(name: str, t: FloatArray, cols: dict[str, FloatArray], source: str) -> Stream:
    return Stream(name, t, cols, Provenance(source, "0" * 64, name))


def vehicle_log(
    p: Profile,
    *,
    vehicle: int = 1,
    rate_hz: float = 50.0,
    noise_m: float = 0.004,
    attitude_noise_deg: float = 0.3,
    states: bool = True,
    landed_lag_s: tuple[float, float] = (0.3, 0.4),
    armed_s: tuple[float, float] | None = None,
    t_start: float = 0.0,
    t_end: float | None = None,
    seed: int = 1,
    source: str = "synth_quad1.ulg",
    start_utc: datetime | None = START_UTC,
) -> FlightLog:
    """The vehicle's own log: local_position, attitude and (``states``) armed/landed at 10 Hz.

    The land detector says "not landed" ``landed_lag_s[0]`` after the take-off
    starts and "landed" ``landed_lag_s[1]`` after the landing ends (like a real
    one, a little late); the vehicle is armed 2 s before take-off until 2 s
    after landing unless ``armed_s`` is given. Times are shifted so the log
    starts at ``t_start`` of the profile (``t_s = 0`` there).
    """
    rng = np.random.default_rng(seed)
    end = p.duration_s if t_end is None else t_end
    t = np.arange(t_start, end + 1e-9, 1.0 / rate_hz)
    pos = positions(p, t, vehicle=vehicle) + rng.normal(0.0, noise_m, (t.size, 3))
    vel = np.gradient(positions(p, t, vehicle=vehicle), t, axis=0)
    q = attitude(p, t, rng, attitude_noise_deg)
    ts = t - t_start
    streams = [
        _stream(
            "local_position",
            ts,
            {
                "x_m": pos[:, 0],
                "y_m": pos[:, 1],
                "z_m": pos[:, 2],
                "vx_m_s": vel[:, 0],
                "vy_m_s": vel[:, 1],
                "vz_m_s": vel[:, 2],
            },
            source,
        ),
        _stream("attitude", ts, {"qw": q[:, 0], "qx": q[:, 1], "qy": q[:, 2], "qz": q[:, 3]}, source),
    ]
    if states:
        ph = p.phases()
        flying = [(a, b) for n, a, b in ph if n != "ground"]
        t_off, t_on = flying[0][0], flying[-1][1]
        ts10 = np.arange(t_start, end + 1e-9, 0.1)
        lift = t_off + landed_lag_s[0] if ph[0][0] == "ground" else -np.inf
        touch = t_on + landed_lag_s[1] if ph[-1][0] == "ground" else np.inf
        landed = ~((ts10 >= lift) & (ts10 < touch))
        arm0, arm1 = armed_s if armed_s is not None else (t_off - 2.0, t_on + 2.0)
        armed = (ts10 >= arm0) & (ts10 < arm1)
        streams.append(_stream("landed", ts10 - t_start, {"landed": landed.astype(np.float64)}, source))
        streams.append(_stream("armed", ts10 - t_start, {"armed": armed.astype(np.float64)}, source))
    return FlightLog(
        source=Path(source),
        format="ulog",
        sha256="0" * 64,
        duration_s=float(ts[-1]),
        start_utc=None if start_utc is None else start_utc + timedelta(seconds=t_start),
        streams={s.name: s for s in streams},
    )


def mocap_log(
    p: Profile,
    *,
    t_start: float = 0.0,
    t_end: float | None = None,
    rate_hz: float = 100.0,
    noise_m: float = 0.002,
    seed: int = 2,
    utc_error_s: float | None = 0.0,
    names: tuple[str, str] = ("quad1", "quad2"),
    source: str = "synth_mocap.bag",
) -> FlightLog:
    """Motion capture of both vehicles and the payload on its own clock.

    The recording covers profile times ``[t_start, t_end]``; its ``t_s = 0`` is
    profile time ``t_start``, so on the timeline of a vehicle log starting at
    profile time 0, ``flight t = mocap t + t_start``: the offset to find is
    ``t_start``. ``utc_error_s`` is how far its absolute clock is off (None: it
    has none).
    """
    rng = np.random.default_rng(seed)
    end = p.duration_s if t_end is None else t_end
    t = np.arange(t_start, end + 1e-9, 1.0 / rate_hz)
    ts = t - t_start
    streams = []
    unit = np.column_stack([np.ones_like(t), 0 * t, 0 * t, 0 * t])
    for body, idx in ((names[0], 1), (names[1], 2), ("payload", 0)):
        pos = positions(p, t, vehicle=idx) + rng.normal(0.0, noise_m, (t.size, 3))
        q = attitude(p, t, rng, 0.2) if idx else unit
        streams.append(
            _stream(
                f"pose[{body}]",
                ts,
                {
                    "x_m": pos[:, 0],
                    "y_m": pos[:, 1],
                    "z_m": pos[:, 2],
                    "qw": q[:, 0],
                    "qx": q[:, 1],
                    "qy": q[:, 2],
                    "qz": q[:, 3],
                },
                source,
            )
        )
    utc = None if utc_error_s is None else START_UTC + timedelta(seconds=t_start + utc_error_s)
    return FlightLog(
        source=Path(source),
        format="ros1",
        sha256="1" * 64,
        duration_s=float(ts[-1]),
        start_utc=utc,
        streams={s.name: s for s in streams},
    )
