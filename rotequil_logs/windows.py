"""Windows of a flight and their statistics: the paper's "mean power over the final 20 s of a hover".

Two steps, both pure functions:

:func:`window_edges`
    Where the windows are, from the flight's phases and the ``[window]`` options
    (:class:`~rotequil_logs.options.WindowOptions`): by default the last 20 s of each hover.
    ``first_s`` (when set) takes precedence over ``last_s``; ``skip_s`` drops the start of the
    phase first; an explicit ``start_s``/``end_s`` replaces the phase rule. A phase shorter than
    the window shrinks it, with a warning on the window. A trajectory-only log whose one phase is
    ``transit`` (no take-off or landing recorded) gets that whole phase as its window when it has
    no phase of the requested name, again with a warning.
:func:`compute_windows`
    The statistics of each window (:class:`~rotequil_logs.results.Window`): propulsion power
    (``power_prop_w`` of the primary battery: calibrated V·I minus idle power) time-weighted
    mean, std, min, max and a 95 % CI of the mean that accounts for autocorrelation
    (:func:`rotequil_logs.stats.mean_ci`; ``ci_method`` says how), electrical power, voltage and
    current means, energy, the time actually covered by data, the means of the kinematics
    stream's ω_C, β and tilt, and the actuator-disk model at the window's measured β and ω_C.
    Where the log has no calibrated power but a ``thrust`` stream (collective thrust, N), the
    power is the actuator-disk power of the measured thrust (``power_source = "thrust"``) and the
    window says that it is not a measured electrical power.

Statistics are computed for all windows of a stream at once with
:func:`rotequil_logs.stats.window_stats`; the only Python loop is over windows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .flight import primary_battery
from .model.equilibrium import equilibrium
from .model.params import SystemParams
from .model.power import actuator_disk_power_w, vehicle_power_w
from .options import WindowOptions
from .results import Phase, Window
from .stats import (
    CI_METHODS,
    CiMethod,
    MeanCI,
    WindowStatsArrays,
    gap_threshold_s,
    mean_ci_given_mean,
    window_stats,
)
from .streams import FlightLog, FloatArray, Stream
from .vocab import BetaSource, PhaseName, PowerSource

__all__ = [
    "COVERAGE_TOLERANCE",
    "WindowSpan",
    "compute_windows",
    "thrust_power_w",
    "window_edges",
]

#: A window whose data cover less than this fraction of its length gets a dropout warning.
COVERAGE_TOLERANCE = 0.99


@dataclass(frozen=True, slots=True)
class WindowSpan:
    """Where one window lies: ``[start_s, end_s]`` on the flight's timeline, in phase ``phase``.

    ``warnings`` holds what the placement had to give up (a phase shorter than the window, an
    explicit window outside the log), one sentence each.
    """

    phase: PhaseName
    start_s: float
    end_s: float
    warnings: tuple[str, ...] = ()

    @property
    def duration_s(self) -> float:
        """Length of the window, s."""
        return self.end_s - self.start_s


def _fmt_s(x: float) -> str:
    return f"{x:.1f}"


def _clip(span: WindowSpan, duration_s: float) -> WindowSpan:
    if not math.isfinite(duration_s) or (span.start_s >= 0.0 and span.end_s <= duration_s):
        return span
    a = min(max(span.start_s, 0.0), duration_s)
    b = min(max(span.end_s, 0.0), duration_s)
    note = (
        f"window {_fmt_s(span.start_s)}–{_fmt_s(span.end_s)} s reaches outside the log "
        f"(0–{_fmt_s(duration_s)} s); it is cut to {_fmt_s(a)}–{_fmt_s(b)} s."
    )
    return WindowSpan(span.phase, a, b, (*span.warnings, note))


def _phase_window(p: Phase, options: WindowOptions, *, whole: bool) -> WindowSpan:
    a = p.start_s + options.skip_s
    b = p.end_s
    where = f"{p.name} {_fmt_s(p.start_s)}–{_fmt_s(p.end_s)} s"
    if b <= a:
        return WindowSpan(
            p.name,
            b,
            b,
            (
                f"{where} lasts {_fmt_s(p.duration_s)} s, no longer than skip_s = {options.skip_s:g} s; its window is empty.",
            ),
        )
    avail = b - a
    after_skip = f" after skipping {options.skip_s:g} s" if options.skip_s > 0 else ""
    if whole:
        return WindowSpan(p.name, a, b)
    if options.first_s is not None:
        want = options.first_s
        span = WindowSpan(p.name, a, min(a + want, b))
        rule = "first"
    elif options.last_s is not None:
        want = options.last_s
        span = WindowSpan(p.name, max(a, b - want), b)
        rule = "last"
    else:
        return WindowSpan(p.name, a, b)
    if want > avail + 1e-9 * max(1.0, want):  # not for a phase that is the window's length up to rounding
        note = (
            f"{where} leaves {_fmt_s(avail)} s{after_skip}, shorter than the {rule} {want:g} s window; "
            f"the window shrinks to {_fmt_s(avail)} s."
        )
        return WindowSpan(span.phase, span.start_s, span.end_s, (note,))
    return span


def window_edges(phases: Sequence[Phase], options: WindowOptions, *, duration_s: float) -> list[WindowSpan]:
    """Place the windows of one flight.

    Parameters
    ----------
    phases : sequence of Phase
        The flight's phases (they tile the timeline).
    options : WindowOptions
        The ``[window]`` rule: ``phase``, ``last_s``, ``first_s`` (takes precedence when set),
        ``skip_s``, or an explicit ``start_s``/``end_s``.
    duration_s : float
        Length of the flight's timeline, s; windows are cut to ``[0, duration_s]``.

    Returns
    -------
    list of WindowSpan
        One per phase named ``options.phase`` (in time order), or the one explicit window.
        Without such a phase, every ``transit`` phase gives one window over the whole phase
        (after ``skip_s``). Empty when neither exists.

    Examples
    --------
    >>> ph = [Phase("takeoff", 0.0, 5.0), Phase("hover", 5.0, 45.0), Phase("landing", 45.0, 50.0)]
    >>> [(w.phase, w.start_s, w.end_s) for w in window_edges(ph, WindowOptions(), duration_s=50.0)]
    [('hover', 25.0, 45.0)]
    >>> w = window_edges(ph, WindowOptions(first_s=60.0, skip_s=2.0), duration_s=50.0)[0]
    >>> (w.start_s, w.end_s), w.warnings[0]
    ((7.0, 45.0), 'hover 5.0–45.0 s leaves 38.0 s after skipping 2 s, shorter than the first 60 s window; the window shrinks to 38.0 s.')
    """
    ordered = sorted(phases, key=lambda p: p.start_s)
    if options.start_s is not None and options.end_s is not None:
        a, b = float(options.start_s), float(options.end_s)
        mid = 0.5 * (a + b)
        inside = [p for p in ordered if p.start_s <= mid < p.end_s]
        name: PhaseName = inside[0].name if inside else options.phase
        return [_clip(WindowSpan(name, a, b), duration_s)]
    chosen = [p for p in ordered if p.name == options.phase]
    if chosen:
        return [_clip(_phase_window(p, options, whole=False), duration_s) for p in chosen]
    out = []
    for p in ordered:
        if p.name != "transit":
            continue
        span = _phase_window(p, options, whole=True)
        note = (
            f"the flight has no {options.phase} phase; the whole transit phase "
            f"{_fmt_s(p.start_s)}–{_fmt_s(p.end_s)} s is its window."
        )
        out.append(
            _clip(WindowSpan(span.phase, span.start_s, span.end_s, (*span.warnings, note)), duration_s)
        )
    return out


def thrust_power_w(thrust_n: npt.ArrayLike, *, params: SystemParams) -> FloatArray:
    """Actuator-disk power of a measured collective thrust, per sample (W).

    ``P = T^(3/2) / (r_p sqrt(2 π ρ N_p))`` with the rotors, rotor radius and air density of
    ``params``. NaN stays NaN; a slightly negative thrust (sensor noise) counts as 0.

    Examples
    --------
    >>> thrust_power_w([9.81, float("nan")], params=SystemParams()).round(2).tolist()
    [55.38, nan]
    """
    t = np.asarray(thrust_n, dtype=np.float64)
    out = np.full(t.shape, np.nan)
    fin = np.isfinite(t)
    out[fin] = actuator_disk_power_w(
        np.maximum(t[fin], 0.0),
        rotor_radius_m=params.rotor_radius_m,
        rotors=params.rotors,
        air_density_kg_m3=params.air_density_kg_m3,
    )
    return out


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _power_signal(
    log: FlightLog, params: SystemParams
) -> tuple[PowerSource, Stream | None, FloatArray | None]:
    battery = primary_battery(log)
    if battery is not None and "power_prop_w" in battery.valid_columns():
        return "electrical", battery, battery["power_prop_w"]
    thrust = log.streams.get("thrust")
    if thrust is not None and "thrust_n" in thrust.valid_columns():
        return "thrust", thrust, thrust_power_w(thrust["thrust_n"], params=params)
    return "electrical", None, None


def _stats(stream: Stream | None, column: str, edges: FloatArray) -> WindowStatsArrays | None:
    if stream is None or column not in stream.columns:
        return None
    values = stream[column]
    if not np.isfinite(values).any():
        return None
    return window_stats(stream.t_s, values, edges, gap_s=gap_threshold_s(stream.t_s))


def _mean_at(s: WindowStatsArrays | None, i: int) -> float | None:
    return None if s is None else _finite(float(s.mean[i]))


def _model_power(
    beta_deg: list[float | None], omega_rad_s: list[float | None], params: SystemParams
) -> list[float | None]:
    """Actuator-disk model power at each window's (β, |ω_C|); None where either is unknown or outside the domain."""
    ok = [
        b is not None and w is not None and 0.0 <= b < 90.0 and math.isfinite(w)
        for b, w in zip(beta_deg, omega_rad_s, strict=True)
    ]
    out: list[float | None] = [None] * len(ok)
    idx = [i for i, good in enumerate(ok) if good]
    if not idx:
        return out
    beta = np.array([beta_deg[i] for i in idx], dtype=np.float64)
    omega = np.abs(np.array([omega_rad_s[i] for i in idx], dtype=np.float64))
    eq = equilibrium(beta, omega, params=params)
    power = vehicle_power_w(eq.thrust_n, eq.tangential_speed_m_s, params=params)
    for j, i in enumerate(idx):
        out[i] = float(power[j])
    return out


def compute_windows(
    log: FlightLog,
    phases: Sequence[Phase],
    *,
    kinematics: Stream | None,
    options: WindowOptions,
    params: SystemParams,
    beta_ref_deg: float | None,
    beta_source: BetaSource,
    omega_ref_rad_s: float | None = None,
    ci_method: CiMethod = "n_eff",
) -> list[Window]:
    """Statistics and model comparison of every window of one flight.

    Parameters
    ----------
    log : FlightLog
        The calibrated flight (battery streams with ``power_w``/``power_prop_w`` from
        :func:`rotequil_logs.calibration.apply_to_log`), or one with a ``thrust`` stream
        (column ``thrust_n``, N) and no calibrated power.
    phases : sequence of Phase
        The flight's phases.
    kinematics : Stream or None
        The formation kinematics on the flight's timeline, with any of the columns
        ``omega_rad_s`` (formation rate, rad/s, signed), ``beta_deg`` (tether angle from
        vertical) and ``tilt_deg`` (thrust tilt from vertical).
    options : WindowOptions
        Where the windows go (:func:`window_edges`).
    params : SystemParams
        The system, for the model and for thrust-based power.
    beta_ref_deg : float or None
        The reference tether angle (``--beta``), used where the kinematics have no β.
    beta_source : BetaSource
        Where the kinematics' β comes from (``"mocap"``, ``"onboard"``, ``"vehicles"``, ``"circle"``); windows
        that fall back to ``beta_ref_deg`` say ``"reference"``, those without any β ``"none"``.
    omega_ref_rad_s : float, optional
        Formation rate assumed where the kinematics have no ω_C (e.g. 0 for a static flight
        without poses); without it such windows get no model power, with a warning.
    ci_method : {"n_eff", "block_bootstrap", "iid"}
        How the CI of the mean power is obtained (:func:`rotequil_logs.stats.mean_ci`).

    Returns
    -------
    list of Window
        One per :class:`WindowSpan` of :func:`window_edges`, in time order.
    """
    if ci_method not in CI_METHODS:
        raise ValueError(f"method must be one of {', '.join(CI_METHODS)}; got {ci_method!r}")
    spans = window_edges(phases, options, duration_s=log.duration_s)
    if not spans:
        return []
    edges = np.array([[s.start_s, s.end_s] for s in spans], dtype=np.float64)
    source, pstream, power = _power_signal(log, params)
    p_stats: WindowStatsArrays | None = None
    p_gap = 1.0
    if pstream is not None and power is not None:
        p_gap = gap_threshold_s(pstream.t_s)
        p_stats = window_stats(pstream.t_s, power, edges, gap_s=p_gap)
        p_t, p_y = np.asarray(pstream.t_s, dtype=np.float64), np.asarray(power, dtype=np.float64)
    battery = primary_battery(log)
    elec = _stats(battery, "power_w", edges) if source == "electrical" else None
    volt = _stats(battery, "voltage_v", edges)
    cur_col = "current_true_a" if battery is not None and "current_true_a" in battery.columns else "current_a"
    cur = _stats(battery, cur_col, edges)
    omega = _stats(kinematics, "omega_rad_s", edges)
    beta = _stats(kinematics, "beta_deg", edges)
    tilt = _stats(kinematics, "tilt_deg", edges)

    betas: list[float | None] = []
    beta_sources: list[BetaSource] = []
    omegas: list[float | None] = []
    for i in range(len(spans)):
        b = _mean_at(beta, i)
        if b is not None:
            betas.append(b)
            beta_sources.append(beta_source)
        elif beta_ref_deg is not None:
            betas.append(float(beta_ref_deg))
            beta_sources.append("reference")
        else:
            betas.append(None)
            beta_sources.append("none")
        w = _mean_at(omega, i)
        omegas.append(w if w is not None else omega_ref_rad_s)
    model = _model_power(betas, omegas, params)

    out: list[Window] = []
    for i, span in enumerate(spans):
        notes = list(span.warnings)
        ci: MeanCI | None = None
        mean: float | None = None
        std: float | None = None
        vmin: float | None = None
        vmax: float | None = None
        energy: float | None = None
        covered = 0.0
        if p_stats is not None and pstream is not None and power is not None:
            covered = float(p_stats.covered_s[i])
            mean = _finite(float(p_stats.mean[i]))
            std = _finite(float(p_stats.std[i]))
            vmin = _finite(float(p_stats.min[i]))
            vmax = _finite(float(p_stats.max[i]))
            energy = float(p_stats.integral[i]) if covered > 0 else None
            if covered > 0:  # what mean_ci would check first, with the same window_stats numbers
                ci = mean_ci_given_mean(
                    p_t, p_y, span.start_s, span.end_s, float(p_stats.mean[i]), gap_s=p_gap, method=ci_method
                )
            if source == "thrust":
                notes.append(
                    "power is the actuator-disk power of the logged collective thrust (thrust.thrust_n), "
                    "not a measured electrical power."
                )
        else:
            notes.append(
                "the log has no calibrated battery power (battery power_prop_w) and no thrust stream, "
                "so the window has no power; apply a calibration to a log with battery voltage and current."
            )
        duration = span.duration_s
        if pstream is not None and duration > 0:
            if covered <= 0:
                notes.append(
                    f"no {source} power data between {_fmt_s(span.start_s)} and {_fmt_s(span.end_s)} s; "
                    "the window has no power statistics."
                )
            elif covered < COVERAGE_TOLERANCE * duration:
                notes.append(
                    f"power data cover {covered:.2f} s of the {duration:.2f} s window "
                    f"{_fmt_s(span.start_s)}–{_fmt_s(span.end_s)} s ({duration - covered:.2f} s of dropouts or "
                    "missing samples); the statistics use the covered time only."
                )
        if model[i] is None and betas[i] is not None and omegas[i] is None:
            notes.append(
                "the formation rate was not measured in this window (no kinematics omega_rad_s), "
                "so the model power is not evaluated."
            )
        elif model[i] is None and betas[i] is None:
            notes.append("no tether angle measured or given (--beta), so the model power is not evaluated.")
        model_w = model[i]
        ratio = mean / model_w if mean is not None and model_w is not None and model_w > 0 else None
        out.append(
            Window(
                phase=span.phase,
                start_s=span.start_s,
                end_s=span.end_s,
                power_source=source,
                power_mean_w=mean,
                power_std_w=std,
                power_min_w=vmin,
                power_max_w=vmax,
                power_ci95_w=(ci.low, ci.high) if ci is not None else None,
                n_eff=ci.n_eff if ci is not None else None,
                ci_method=ci.ci_method if ci is not None else "none",
                electrical_power_mean_w=_mean_at(elec, i),
                voltage_mean_v=_mean_at(volt, i),
                current_mean_a=_mean_at(cur, i),
                energy_j=energy,
                covered_s=covered,
                omega_mean_rad_s=_mean_at(omega, i),
                beta_mean_deg=betas[i],
                beta_source=beta_sources[i],
                tilt_mean_deg=_mean_at(tilt, i),
                model_power_w=model_w,
                measured_over_model=ratio,
                warnings=tuple(notes),
            )
        )
    return out
