"""Fit ``current_true_a = slope × current_a + offset_a`` from a bench log and a supply CSV.

:func:`fit_linear` is the statistics on plateau means; :func:`calibrate_bench`
is the whole bench step (align the clocks, find and pair plateaus, fit,
measure idle power, collect warnings) and returns a
:class:`~rotequil_logs.calibration.record.Calibration` with the traces it
came from.

The fit
    Ordinary least squares on the plateau means (one point per plateau seen
    by both sources), 95 % confidence intervals from the t distribution with
    ``n − 2`` degrees of freedom. An outlier plateau is found by its
    externally studentized residual (leave-one-out; Bonferroni-corrected
    two-sided p < ``alpha``), removed, and the test repeated, at most
    ``max(1, n // 4)`` times and never below three points. Before a point is
    rejected, a quadratic is tried: when a quadratic term is significant and
    leaves no outlier, the data are curved rather than contaminated and
    nothing is rejected.

Curvature
    A quadratic term is added to the fit on the used plateaus; when it is
    significant (p < 0.01) *and* the quadratic departs from the line by more
    than ``max(0.5 % of full scale, 0.02 A)`` somewhere on the plateaus, the
    sensor is not linear. The trustworthy range is then the widest run of
    consecutive plateau levels (at least three) that a straight line fits
    within that tolerance.

Examples
--------
>>> import numpy as np
>>> x = np.array([0.2, 1.3, 2.9, 4.8, 7.2, 9.6])
>>> f = fit_linear(x, 1.04 * x + 0.15 + np.array([1, -1, 1, -1, 1, -1]) * 1e-3)
>>> round(f.slope, 3), round(f.offset_a, 3), f.outliers
(1.04, 0.15, ())
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime

import numpy as np
import numpy.typing as npt

from .. import __version__
from ..errors import CalibrationError
from ..stats import time_weighted_mean
from ..streams import FlightLog
from .align import ClockAlignment, estimate_clock_offset
from .plateaus import Plateau, find_plateaus, pair_plateaus
from .psu_csv import PsuTrace
from .record import Calibration, PlateauRecord, SourceFile
from .vehicle import log_vehicle_ids

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "BenchCalibration",
    "LinearFit",
    "ReportedCurrent",
    "calibrate_bench",
    "fit_linear",
    "parameter_warnings",
    "reported_current_from_log",
    "reported_current_from_trace",
]

#: Fewer plateaus than this raise a warning.
MIN_PLATEAUS = 4
#: R² below this raises a warning.
MIN_R2 = 0.995
#: Significance level of the curvature test.
CURVATURE_ALPHA = 0.01


@dataclass(frozen=True, slots=True)
class LinearFit:
    """Result of :func:`fit_linear`.

    Attributes
    ----------
    slope : float
        A/A.
    offset_a : float
        A.
    slope_ci95, offset_ci95_a : (float, float)
        95 % confidence intervals (infinite when ``dof`` is 0).
    covariance : (float, float, float)
        ``(var slope, var offset, cov)``.
    dof : int
        Residual degrees of freedom (used points − 2).
    r2 : float
        Coefficient of determination on the used points.
    residual_std_a : float
        Residual standard error, A.
    residuals_a : tuple of float
        ``y − (slope x + offset)`` for every point, used or not, A.
    used : tuple of bool
        Points in the fit.
    outliers : tuple of int
        Indices of rejected points.
    curvature_p : float or None
        p-value of a quadratic term (None with fewer than four points).
    curvature_dev_a : float or None
        Largest departure of the quadratic from the line on the points, A.
    linearity_tol_a : float
        Tolerance a departure must exceed to count as non-linear, A.
    nonlinear : bool
        Curvature significant and larger than the tolerance.
    trusted_range_a : (float, float) or None
        When non-linear: the x range a line fits within tolerance.
    """

    slope: float
    offset_a: float
    slope_ci95: tuple[float, float]
    offset_ci95_a: tuple[float, float]
    covariance: tuple[float, float, float]
    dof: int
    r2: float
    residual_std_a: float
    residuals_a: tuple[float, ...]
    used: tuple[bool, ...]
    outliers: tuple[int, ...]
    curvature_p: float | None
    curvature_dev_a: float | None
    linearity_tol_a: float
    nonlinear: bool
    trusted_range_a: tuple[float, float] | None


@dataclass(frozen=True, slots=True)
class _Ols:
    coef: FloatArray
    cov: FloatArray
    s2: float
    dof: int
    resid: FloatArray
    hat: FloatArray


def _design(x: FloatArray, deg: int) -> FloatArray:
    return np.vstack([x**k for k in range(deg, -1, -1)]).T


def _ols(x: FloatArray, y: FloatArray, deg: int) -> _Ols:
    a = _design(x, deg)
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    resid = y - a @ coef
    dof = x.size - (deg + 1)
    sse = float(resid @ resid)
    s2 = sse / dof if dof > 0 else math.nan
    xtx_inv = np.linalg.pinv(a.T @ a)
    hat = np.einsum("ij,jk,ik->i", a, xtx_inv, a)
    cov = xtx_inv * (s2 if dof > 0 else math.inf)
    return _Ols(np.asarray(coef, dtype=np.float64), np.asarray(cov, dtype=np.float64), s2, dof, resid, hat)


def _worst_point(x: FloatArray, y: FloatArray, deg: int, floor: float) -> tuple[int, float]:
    """Index of the largest externally studentized residual and its Bonferroni p-value."""
    from .._student_t import t_sf

    n, p = x.size, deg + 1
    if n - p - 1 < 1:
        return -1, 1.0
    fit = _ols(x, y, deg)
    h = np.clip(fit.hat, 0.0, 1.0 - 1e-12)
    e = fit.resid
    s2_del = ((n - p) * fit.s2 - e**2 / (1.0 - h)) / (n - p - 1)
    s_del = np.sqrt(np.maximum(s2_del, floor**2))
    t = np.abs(e) / (s_del * np.sqrt(1.0 - h))
    i = int(np.argmax(t))
    pval = 2.0 * t_sf(float(t[i]), n - p - 1) * n
    return i, min(1.0, pval)


def _distinct_levels(x: FloatArray, tol: float) -> int:
    xs = np.sort(x)
    return 1 + int(np.sum(np.diff(xs) > tol)) if xs.size else 0


def _trusted_range(x: FloatArray, y: FloatArray, tol: float, level_tol: float) -> tuple[float, float] | None:
    order = np.argsort(x)
    xs, ys = x[order], y[order]
    best: tuple[float, float, float] | None = None  # (span, lo, hi)
    n = xs.size
    for i in range(n):
        for j in range(i + 2, n):
            xx, yy = xs[i : j + 1], ys[i : j + 1]
            if _distinct_levels(xx, level_tol) < 3:
                continue
            fit = _ols(xx, yy, 1)
            if float(np.max(np.abs(fit.resid))) > tol:
                continue
            span = float(xx[-1] - xx[0])
            if best is None or span > best[0] + 1e-12:
                best = (span, float(xx[0]), float(xx[-1]))
    return None if best is None else (best[1], best[2])


def fit_linear(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    alpha: float = 0.01,
    noise_floor_a: float | None = None,
    max_outliers: int | None = None,
    linearity_tol_a: float | None = None,
) -> LinearFit:
    """Fit ``y = slope x + offset`` on plateau means, robust to an outlier, with 95 % CIs.

    Parameters
    ----------
    x : array_like
        Reported current of each plateau, A.
    y : array_like
        True (supply) current of each plateau, A.
    alpha : float
        Family-wise significance of the outlier test.
    noise_floor_a : float, optional
        Smallest residual scale the outlier test assumes, A (the standard
        error of a plateau mean); default ``1e-6 × max |y|``.
    max_outliers : int, optional
        Most points rejected; default ``max(1, n // 4)``.
    linearity_tol_a : float, optional
        Departure from a line that counts as non-linear, A; default
        ``max(0.005 × max |y|, 0.02 A)``.

    Returns
    -------
    LinearFit

    Raises
    ------
    CalibrationError
        Fewer than three points, or all at one current.
    """
    from .._student_t import t_ppf, t_sf

    xa = np.asarray(x, dtype=np.float64)
    ya = np.asarray(y, dtype=np.float64)
    if xa.shape != ya.shape or xa.ndim != 1:
        raise ValueError(f"x has shape {xa.shape}, y has {ya.shape}")
    n = xa.size
    if n < 3:
        raise CalibrationError(
            f"only {n} plateaus seen by both sources; at least 3 are needed to fit a line."
        )
    full_scale = float(np.max(np.abs(ya)))
    floor = noise_floor_a if noise_floor_a is not None else 1e-6 * max(full_scale, 1e-3)
    tol = linearity_tol_a if linearity_tol_a is not None else max(0.005 * full_scale, 0.02)
    level_tol = max(0.02 * float(np.ptp(xa)), 3.0 * floor)
    if _distinct_levels(xa, level_tol) < 2:
        raise CalibrationError("all plateaus are at one current; step the thrust through several levels.")
    limit = max(1, n // 4) if max_outliers is None else max_outliers
    used = np.ones(n, dtype=bool)
    outliers: list[int] = []
    while len(outliers) < limit and used.sum() > 3:
        idx = np.flatnonzero(used)
        i, p = _worst_point(xa[idx], ya[idx], 1, floor)
        if i < 0 or p >= alpha:
            break
        if used.sum() >= 5:  # is it curvature rather than an outlier?
            q = _ols(xa[idx], ya[idx], 2)
            se2 = math.sqrt(q.cov[0, 0]) if q.dof > 0 and q.cov[0, 0] > 0 else math.inf
            p_quad = 2.0 * t_sf(abs(float(q.coef[0])) / se2, q.dof) if math.isfinite(se2) else 1.0
            _, p_q_out = _worst_point(xa[idx], ya[idx], 2, floor)
            if p_quad < CURVATURE_ALPHA and p_q_out >= alpha:
                break
        used[idx[i]] = False
        outliers.append(int(idx[i]))

    xu, yu = xa[used], ya[used]
    lin = _ols(xu, yu, 1)
    slope, offset = float(lin.coef[0]), float(lin.coef[1])
    tcrit = t_ppf(0.975, lin.dof) if lin.dof > 0 else math.inf
    se_s = math.sqrt(lin.cov[0, 0]) if lin.dof > 0 else math.inf
    se_o = math.sqrt(lin.cov[1, 1]) if lin.dof > 0 else math.inf
    sst = float(np.sum((yu - yu.mean()) ** 2))
    r2 = 1.0 - float(lin.resid @ lin.resid) / sst if sst > 0 else math.nan
    resid_all = ya - (slope * xa + offset)

    curvature_p: float | None = None
    dev: float | None = None
    nonlinear = False
    trusted: tuple[float, float] | None = None
    if xu.size >= 4 and _distinct_levels(xu, level_tol) >= 3:
        xs = (xu - xu.mean()) / (xu.std() or 1.0)  # the t of the x² term is invariant to this
        q = _ols(xs, yu, 2)
        se2 = math.sqrt(q.cov[0, 0]) if q.dof > 0 and q.cov[0, 0] > 0 else 0.0
        if se2 > 0:
            curvature_p = 2.0 * t_sf(abs(float(q.coef[0])) / se2, q.dof)
        elif q.dof > 0:
            curvature_p = 0.0 if abs(q.coef[0]) > floor else 1.0
        quad_at = _design(xs, 2) @ q.coef
        dev = float(np.max(np.abs(quad_at - (slope * xu + offset))))
        nonlinear = curvature_p is not None and curvature_p < CURVATURE_ALPHA and dev > tol
        if nonlinear:
            trusted = _trusted_range(xu, yu, tol, level_tol)
    cov = (float(lin.cov[0, 0]), float(lin.cov[1, 1]), float(lin.cov[0, 1]))
    return LinearFit(
        slope=slope,
        offset_a=offset,
        slope_ci95=(slope - tcrit * se_s, slope + tcrit * se_s),
        offset_ci95_a=(offset - tcrit * se_o, offset + tcrit * se_o),
        covariance=cov,
        dof=lin.dof,
        r2=r2,
        residual_std_a=math.sqrt(lin.s2) if lin.dof > 0 else math.nan,
        residuals_a=tuple(float(r) for r in resid_all),
        used=tuple(bool(u) for u in used),
        outliers=tuple(outliers),
        curvature_p=curvature_p,
        curvature_dev_a=dev,
        linearity_tol_a=tol,
        nonlinear=nonlinear,
        trusted_range_a=trusted,
    )


# --------------------------------------------------------------------------- sources


@dataclass(frozen=True, slots=True)
class ReportedCurrent:
    """The current the vehicle itself reported during the bench test.

    Attributes
    ----------
    t_s : numpy.ndarray
        Sample times on the bench log's clock, s.
    current_a : numpy.ndarray
        Reported current, A (NaN where missing).
    voltage_v : numpy.ndarray or None
        Reported voltage, V, on the same times, where known.
    signal : str
        What was used (``battery[0].current_a``, ``sum of esc[*].current_a``).
    source : str
        The log file (empty for arrays).
    sha256 : str
        SHA-256 of the log file.
    parameters : Mapping
        The log's parameters (checked for current filtering/overrides).
    disarmed : tuple of (float, float)
        Intervals (log clock, s) with the vehicle disarmed, where the log says.
    warnings : tuple of str
        From reading the log.
    vehicle_ids : tuple of str
        The log's own vehicle identities
        (:func:`~rotequil_logs.calibration.vehicle.log_vehicle_ids`).
    """

    t_s: FloatArray
    current_a: FloatArray
    voltage_v: FloatArray | None = None
    signal: str = "current_a"
    source: str = ""
    sha256: str = ""
    parameters: Mapping[str, float | int | str] = field(default_factory=dict)
    disarmed: tuple[tuple[float, float], ...] = ()
    warnings: tuple[str, ...] = ()
    vehicle_ids: tuple[str, ...] = ()


def _intervals_where(t: FloatArray, flag: npt.NDArray[np.bool_]) -> tuple[tuple[float, float], ...]:
    out: list[tuple[float, float]] = []
    i, n = 0, t.size
    while i < n:
        if not flag[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and flag[j + 1]:
            j += 1
        end = float(t[j + 1]) if j + 1 < n else math.inf
        out.append((float(t[i]) if i > 0 else -math.inf, end))
        i = j + 1
    return tuple(out)


def reported_current_from_log(log: FlightLog) -> ReportedCurrent:
    """The bench log's reported current: the first battery stream with a valid current, else the ESC sum.

    Parameters
    ----------
    log : FlightLog
        The bench log, as :func:`rotequil_logs.ingest.open_log` returns it.

    Returns
    -------
    ReportedCurrent

    Raises
    ------
    CalibrationError
        The log has neither battery nor ESC current; the message lists the
        streams it has.
    """
    disarmed: tuple[tuple[float, float], ...] = ()
    for s in log.streams_of("armed"):
        if "armed" in s.valid_columns():
            a = s["armed"]
            disarmed = _intervals_where(s.t_s, np.isfinite(a) & (a < 0.5))
            break
    common = {
        "source": str(log.source),
        "sha256": log.sha256,
        "parameters": dict(log.parameters),
        "disarmed": disarmed,
        "warnings": tuple(log.warnings),
        "vehicle_ids": log_vehicle_ids(log),
    }
    for s in log.streams_of("battery"):
        if "current_a" in s.valid_columns():
            volt = s.columns.get("voltage_v")
            return ReportedCurrent(
                t_s=s.t_s,
                current_a=s["current_a"],
                voltage_v=volt if volt is not None and np.isfinite(volt).any() else None,
                signal=f"{s.name}.current_a",
                **common,  # type: ignore[arg-type]
            )
    escs = [s for s in log.streams_of("esc") if "current_a" in s.valid_columns()]
    if escs:
        base = escs[0]
        total = np.zeros(len(base.t_s))
        for s in escs:
            cur = s["current_a"]
            ok = np.isfinite(cur)
            inside = (base.t_s >= s.t_s[ok][0]) & (base.t_s <= s.t_s[ok][-1])
            total += np.where(inside, np.interp(base.t_s, s.t_s[ok], cur[ok]), np.nan)
        volt = base.columns.get("voltage_v")
        return ReportedCurrent(
            t_s=base.t_s,
            current_a=total,
            voltage_v=volt if volt is not None and np.isfinite(volt).any() else None,
            signal=f"sum of {len(escs)} ESC currents ({', '.join(s.name for s in escs)}.current_a)",
            **common,  # type: ignore[arg-type]
        )
    have = ", ".join(log.streams) or "none"
    raise CalibrationError(
        f"{log.source}: no battery or ESC current to calibrate; streams found: {have}. "
        "Log battery_status (or ESC telemetry) during the bench test."
    )


def reported_current_from_trace(trace: PsuTrace) -> ReportedCurrent:
    """Use a CSV-logged current (an ESC's own log, e.g. Castle Link) as the reported current."""
    return ReportedCurrent(
        t_s=trace.t_s,
        current_a=trace.current_a,
        voltage_v=trace.voltage_v if trace.has_voltage else None,
        signal=f"{trace.columns_used.get('current', 'current')} ({trace.description})",
        source=trace.source,
        sha256=trace.sha256,
        warnings=trace.warnings,
    )


def parameter_warnings(parameters: Mapping[str, float | int | str]) -> list[str]:
    """Warnings for firmware parameters that filter or override the logged current.

    ``BAT*_I_FILT`` > 0 (PX4 low-pass filters and clamps the current) and a
    non-zero ``BAT*_I_OVERWRITE`` (a constant replaces the current while
    disarmed) both break a linear map from logged to true current.
    """
    out: list[str] = []
    for name in sorted(parameters):
        value = parameters[name]
        try:
            v = float(value)
        except (TypeError, ValueError):
            continue
        if re.fullmatch(r"BAT\d*_I_FILT", name) and v > 0:
            out.append(
                f"the log's parameter {name} = {v:g} (> 0): PX4 low-pass filters and clamps the logged "
                "current, which breaks a linear map; set it to 0 and repeat the bench test."
            )
        elif re.fullmatch(r"BAT\d*_I_OVERWRITE", name) and v != 0:
            out.append(
                f"the log's parameter {name} = {v:g} is set: PX4 replaces the current with that constant "
                "while disarmed, so readings with the motors stopped are not measurements."
            )
    return out


# --------------------------------------------------------------------------- the bench step


@dataclass(frozen=True, slots=True)
class BenchCalibration:
    """A calibration with everything it was computed from (for the report page).

    Attributes
    ----------
    calibration : Calibration
        The record.
    reported : ReportedCurrent
        The log's current (log clock).
    psu : PsuTrace
        The supply trace (its own clock; add ``alignment.offset_s``).
    alignment : ClockAlignment
        The clock offset used.
    fit : LinearFit
        The fit on the plateau means.
    reported_plateaus, psu_plateaus : tuple of Plateau
        Steady stretches found in each signal (log clock).
    """

    calibration: Calibration
    reported: ReportedCurrent
    psu: PsuTrace
    alignment: ClockAlignment
    fit: LinearFit
    reported_plateaus: tuple[Plateau, ...]
    psu_plateaus: tuple[Plateau, ...]

    @property
    def psu_t_log_s(self) -> FloatArray:
        """Supply sample times on the log's clock, s."""
        return self.psu.t_s + self.alignment.offset_s


def _within(t: FloatArray, lo: float, hi: float) -> npt.NDArray[np.bool_]:
    return (t >= lo) & (t <= hi)


def _median_dt(t: FloatArray) -> float:
    d = np.diff(t[np.isfinite(t)])
    d = d[d > 0]
    return float(np.median(d)) if d.size else 1.0


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> float:
    return max(0.0, min(a[1], b[1]) - max(a[0], b[0]))


def calibrate_bench(
    reported: ReportedCurrent,
    psu: PsuTrace,
    *,
    vehicle: str,
    clock_offset_s: float | None = None,
    created_utc: str | None = None,
) -> BenchCalibration:
    """Calibrate the reported current against the supply: the whole bench step.

    Parameters
    ----------
    reported : ReportedCurrent
        The vehicle's own current reading (:func:`reported_current_from_log`).
    psu : PsuTrace
        The supply's log (:func:`~rotequil_logs.calibration.psu_csv.read_psu_csv`).
    vehicle : str
        Vehicle name written into the record.
    clock_offset_s : float, optional
        Force ``log_time = psu_time + clock_offset_s`` instead of estimating it.
    created_utc : str, optional
        Creation time to record (ISO 8601); default now.

    Returns
    -------
    BenchCalibration

    Raises
    ------
    CalibrationError
        The clocks cannot be aligned, fewer than three plateaus are seen by
        both sources, or there is no voltage for the idle power.
    """
    t_rep = np.asarray(reported.t_s, dtype=np.float64)
    i_rep = np.asarray(reported.current_a, dtype=np.float64)
    if clock_offset_s is None:
        alignment = estimate_clock_offset(t_rep, i_rep, psu.t_s, psu.current_a)
    else:
        if not math.isfinite(clock_offset_s):
            raise CalibrationError(
                f"--clock-offset must be a finite number of seconds, got {clock_offset_s}."
            )
        alignment = ClockAlignment(offset_s=float(clock_offset_s), method="forced")
    t_psu = psu.t_s + alignment.offset_s
    i_psu = psu.current_a
    warnings: list[str] = []
    warnings += list(reported.warnings) + list(psu.warnings)

    # supply voltage, or the log's where the supply has none
    if psu.has_voltage:
        v_psu = psu.voltage_v
    elif reported.voltage_v is not None:
        ok = np.isfinite(reported.voltage_v)
        v_psu = np.interp(t_psu, t_rep[ok], reported.voltage_v[ok], left=np.nan, right=np.nan)
        warnings.append("the supply CSV has no voltage column; idle power uses the bench log's voltage.")
    else:
        raise CalibrationError(
            "neither the supply CSV nor the bench log has a voltage, so the idle power cannot be measured; "
            "name the supply's voltage column with --voltage-col."
        )

    rep_plat = find_plateaus(t_rep, i_rep)
    psu_plat = find_plateaus(t_psu, i_psu)
    pair_min = max(1.0, 1.5 * max(_median_dt(t_rep), _median_dt(psu.t_s)))
    intervals = pair_plateaus(rep_plat, psu_plat, min_duration_s=pair_min)
    gap_rep = max(1.0, 3.0 * _median_dt(t_rep))
    gap_psu = max(1.0, 3.0 * _median_dt(psu.t_s))
    power = v_psu * i_psu
    rows: list[dict[str, float]] = []
    for lo, hi in intervals:
        mr, mp = _within(t_rep, lo, hi) & np.isfinite(i_rep), _within(t_psu, lo, hi) & np.isfinite(i_psu)
        if mr.sum() < 2 or mp.sum() < 2:
            continue
        rows.append(
            {
                "start_s": lo,
                "end_s": hi,
                "reported_a": time_weighted_mean(t_rep, i_rep, gap_s=gap_rep, t_start_s=lo, t_end_s=hi),
                "true_a": time_weighted_mean(t_psu, i_psu, gap_s=gap_psu, t_start_s=lo, t_end_s=hi),
                "reported_std_a": float(np.std(i_rep[mr], ddof=1)),
                "true_std_a": float(np.std(i_psu[mp], ddof=1)),
                "n_reported": float(mr.sum()),
                "n_true": float(mp.sum()),
                "voltage_v": time_weighted_mean(t_psu, v_psu, gap_s=gap_psu, t_start_s=lo, t_end_s=hi),
                "power_w": time_weighted_mean(t_psu, power, gap_s=gap_psu, t_start_s=lo, t_end_s=hi),
            }
        )
    if len(rows) < 3:
        hint = (
            " (the clock offset was forced; check it)"
            if alignment.method == "forced"
            else f" at the estimated clock offset {alignment.offset_s:+.2f} s"
        )
        raise CalibrationError(
            f"found only {len(rows)} steady plateaus seen by both the bench log and the supply{hint}; "
            f"at least 3 are needed ({len(rep_plat)} in the log, {len(psu_plat)} in the supply CSV). "
            "Hold each thrust level for a few seconds."
        )
    xs = np.array([r["reported_a"] for r in rows])
    ys = np.array([r["true_a"] for r in rows])
    sem = np.array([r["true_std_a"] / math.sqrt(r["n_true"]) for r in rows])
    floor = float(np.median(sem[np.isfinite(sem)])) if np.isfinite(sem).any() else None
    fit = fit_linear(xs, ys, noise_floor_a=floor)

    # idle: the lowest current level (motors stopped). "Disarmed" alone is not enough: a PX4 motor
    # test spins the motors while disarmed, so the arming state only narrows the lowest level down.
    spans = [(r["start_s"], r["end_s"]) for r in rows]
    lowest = float(ys.min())
    tol = max(0.05, 0.1 * abs(lowest))
    lowest_level = [bool(y <= lowest + tol) for y in ys]
    disarmed = [any(_overlap(s, d) >= 0.8 * (s[1] - s[0]) for d in reported.disarmed) for s in spans]
    both = [a and b for a, b in zip(lowest_level, disarmed, strict=True)]
    if any(both) and not all(disarmed):
        idle, idle_source = both, "lowest plateau level while disarmed (the log's arming state)"
    else:
        idle, idle_source = lowest_level, "lowest plateau level (motors stopped)"
    sel = np.zeros(t_psu.size, dtype=bool)
    for (lo, hi), is_idle in zip(spans, idle, strict=True):
        if is_idle:
            sel |= _within(t_psu, lo, hi)
    sel &= np.isfinite(power)
    durations = np.array([hi - lo for lo, hi in spans])
    idle_mask = np.array(idle)
    pw = np.array([r["power_w"] for r in rows])
    idle_power = float(np.sum(pw[idle_mask] * durations[idle_mask]) / np.sum(durations[idle_mask]))
    idle_current = float(np.sum(ys[idle_mask] * durations[idle_mask]) / np.sum(durations[idle_mask]))
    if not math.isfinite(idle_power):
        raise CalibrationError(
            "the supply voltage is missing on the motors-stopped plateaus; idle power unknown."
        )
    idle_std: float | None = None
    idle_ci: tuple[float, float] | None = None
    if sel.sum() >= 2:
        from .._student_t import t_ppf

        samples = power[sel]
        idle_std = float(np.std(samples, ddof=1))
        half = t_ppf(0.975, samples.size - 1) * idle_std / math.sqrt(samples.size)
        idle_ci = (idle_power - half, idle_power + half)

    # warnings; the fit's own checks also go to failed_checks
    failed: list[str] = []

    def fail(message: str) -> None:
        failed.append(message)
        warnings.append(message)

    n_used = sum(fit.used)
    if n_used < MIN_PLATEAUS:
        fail(
            f"only {n_used} plateaus were used in the fit (fewer than {MIN_PLATEAUS}): the confidence "
            "intervals are wide and linearity cannot be checked; step through more thrust levels."
        )
    for i in fit.outliers:
        r = rows[i]
        warnings.append(
            f"the plateau at {r['start_s']:.1f}–{r['end_s']:.1f} s (reported {r['reported_a']:.3f} A, "
            f"supply {r['true_a']:.3f} A) lies {fit.residuals_a[i]:+.3f} A off the line and was left out "
            "of the fit as an outlier."
        )
    if math.isfinite(fit.r2) and fit.r2 < MIN_R2:
        fail(
            f"R² = {fit.r2:.4f} is below {MIN_R2}: the reported current does not follow the supply "
            f"closely; check the clock offset ({alignment.offset_s:+.2f} s) and the sensor wiring."
        )
    if fit.nonlinear:
        dev = fit.curvature_dev_a or 0.0
        head = (
            f"the residuals curve (quadratic term p = {fit.curvature_p:.2g}, up to {dev:.3f} A off a "
            "straight line): the sensor is not linear"
        )
        if fit.trusted_range_a is not None:
            lo, hi = fit.trusted_range_a
            fail(
                f"{head}; the linear map is trustworthy only over {lo:.2f}–{hi:.2f} A of reported current "
                f"(within {fit.linearity_tol_a:.3f} A)."
            )
        else:
            fail(
                f"{head}; no run of three or more levels is linear within {fit.linearity_tol_a:.3f} A, "
                "so a multi-point curve is needed."
            )
    if alignment.correlation is not None and alignment.correlation < 0.9:
        warnings.append(
            f"the two currents correlate poorly at the chosen clock offset (r = {alignment.correlation:.2f}); "
            "the alignment may be wrong: check the page or pass --clock-offset."
        )
    warnings += parameter_warnings(reported.parameters)

    used = np.array(fit.used)
    plateaus = tuple(
        PlateauRecord(
            start_s=float(r["start_s"]),
            end_s=float(r["end_s"]),
            reported_a=float(r["reported_a"]),
            true_a=float(r["true_a"]),
            reported_std_a=_finite_or_zero(r["reported_std_a"]),
            true_std_a=_finite_or_zero(r["true_std_a"]),
            n_reported=int(r["n_reported"]),
            n_true=int(r["n_true"]),
            voltage_v=_finite_or_zero(r["voltage_v"]),
            power_w=_finite_or_zero(r["power_w"]),
            residual_a=float(fit.residuals_a[k]),
            used=bool(used[k]),
            idle=bool(idle[k]),
        )
        for k, r in enumerate(rows)
    )
    sources = []
    if reported.source:
        sources.append(SourceFile("bench_log", reported.source, reported.sha256))
    if psu.source:
        sources.append(SourceFile("psu_csv", psu.source, psu.sha256))
    calibration = Calibration(
        vehicle=vehicle,
        slope=fit.slope,
        offset_a=fit.offset_a,
        slope_ci95=_range_or_none(fit.slope_ci95),
        offset_ci95_a=_range_or_none(fit.offset_ci95_a),
        r2=fit.r2 if math.isfinite(fit.r2) else None,
        covariance=fit.covariance if all(math.isfinite(c) for c in fit.covariance) else None,
        dof=fit.dof,
        residual_std_a=fit.residual_std_a if math.isfinite(fit.residual_std_a) else None,
        plateaus=plateaus,
        idle_power_w=idle_power,
        idle_power_std_w=idle_std,
        idle_power_ci95_w=idle_ci,
        idle_current_a=idle_current,
        idle_source=idle_source,
        clock_offset_s=alignment.offset_s,
        clock_offset_method=alignment.method,
        clock_correlation=alignment.correlation,
        current_range_a=(float(xs[used].min()), float(xs[used].max())),
        true_current_range_a=(float(ys[used].min()), float(ys[used].max())),
        curvature_p=fit.curvature_p,
        trusted_range_a=fit.trusted_range_a,
        fit_method=(
            "ordinary least squares on plateau means; outliers rejected by externally studentized "
            "residual (Bonferroni, alpha 0.01); 95 % CIs from the t distribution"
        ),
        reported_signal=reported.signal,
        psu_columns=psu.description,
        warnings=tuple(dict.fromkeys(warnings)),
        failed_checks=tuple(dict.fromkeys(failed)),
        vehicle_ids=reported.vehicle_ids,
        sources=tuple(sources),
        created_utc=created_utc or datetime.now(UTC).isoformat(timespec="seconds").replace("+00:00", "Z"),
        tool_version=__version__,
    )
    return BenchCalibration(
        calibration=calibration,
        reported=reported,
        psu=psu,
        alignment=alignment,
        fit=fit,
        reported_plateaus=tuple(rep_plat),
        psu_plateaus=tuple(psu_plat),
    )


def _finite_or_zero(x: float) -> float:
    return float(x) if math.isfinite(x) else 0.0


def _range_or_none(r: Sequence[float]) -> tuple[float, float] | None:
    if all(math.isfinite(v) for v in r):
        return (float(r[0]), float(r[1]))
    return None
