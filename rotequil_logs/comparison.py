"""Comparing sets of windows: static versus rotating at one tether angle, and the η fit over windows.

:func:`compare_windows` answers the paper's question with honest statistics: how much less power
does the rotating formation need than the static one at the same β, with a confidence interval
and a test that respects the autocorrelation inside each window.

Method
------
Each window i has a time-weighted mean power m_i and a 95 % interval built from ``n_eff``
effectively independent samples (:func:`rotequil_logs.stats.mean_ci`). Its standard error is
recovered from that interval, ``se_i = half-width / t_{0.975}(ν_i)`` with ``ν_i = n_eff − 1``
(exact for ``ci_method="n_eff"``; for a bootstrap interval the equivalent t standard error).

A group (the static or the rotating windows) has mean ``m = mean(m_i)`` (windows weighted
equally: each is one hover of one flight). Its variance is the larger of

* the *within-window* variance ``Σ se_i² / k²``, with Welch–Satterthwaite degrees of freedom
  ``(Σ se_i²)² / Σ (se_i⁴ / ν_i)``, and
* with k >= 2 windows, the *between-window* variance ``s²(m_i) / k`` with k − 1 degrees of
  freedom.

The first is what autocorrelated noise alone would give; the second also contains what changes
from flight to flight (battery state, wind, trim). Taking the larger never understates the
uncertainty: a scatter of window means smaller than their own noise is not trusted, a larger
one is real variation the within-window errors miss.

The two groups are compared with a Welch-type t test: ``d = m_R − m_S``,
``se_d = sqrt(v_S + v_R)``, degrees of freedom ``(v_S + v_R)² / (v_S² / ν_S + v_R² / ν_R)``,
two-sided p-value from Student's t. The relative saving ``100 (m_S − m_R) / m_S`` gets a
delta-method standard error, ``100 (m_R / m_S) sqrt(v_R / m_R² + v_S / m_S²)``, and the same t
quantile.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .errors import MissingSignalError
from .model.compare import EfficiencyFit, MeasuredWindow, fit_efficiency
from .model.params import SystemParams
from .results import Window

__all__ = [
    "GroupMean",
    "Saving",
    "compare_windows",
    "fit_window_efficiency",
    "group_mean",
    "to_measured_window",
    "window_std_error",
]


def _label(w: Window) -> str:
    return f"{w.phase} {w.start_s:.1f}–{w.end_s:.1f} s"


def _t_ppf(q: float, dof: float) -> float:
    from ._student_t import MIN_DOF, t_ppf

    # every dof here is at least 1 (n_eff − 1 clamped, n − 1, or Welch–Satterthwaite's, which is
    # at least the smallest of its parts): the clamp only absorbs the last bit of rounding
    return t_ppf(q, max(dof, MIN_DOF))


def _t_sf(x: float, dof: float) -> float:
    from ._student_t import MIN_DOF, t_sf

    return t_sf(x, max(dof, MIN_DOF))


def window_std_error(w: Window) -> tuple[float, float]:
    """Standard error (W) of a window's mean power and its degrees of freedom, from its CI and n_eff.

    Raises
    ------
    MissingSignalError
        When the window has no power mean, interval or n_eff.
    """
    if w.power_mean_w is None or w.power_ci95_w is None or w.n_eff is None:
        raise MissingSignalError(
            f"window {_label(w)} has no power mean with a confidence interval (power source "
            f"{w.power_source}, warnings: {'; '.join(w.warnings) or 'none'}); compare only windows with power."
        )
    dof = max(float(w.n_eff) - 1.0, 1.0)
    lo, hi = w.power_ci95_w
    return 0.5 * (hi - lo) / _t_ppf(0.975, dof), dof


@dataclass(frozen=True, slots=True)
class GroupMean:
    """The mean power of a set of windows with its standard error.

    Attributes
    ----------
    mean_w : float
        Mean of the windows' mean powers, W.
    std_error_w : float
        Its standard error, W.
    dof : float
        Degrees of freedom of ``std_error_w``.
    n_windows : int
        Windows in the group.
    variance_from : {"within", "between"}
        Which variance was the larger and used (see the module docstring).
    """

    mean_w: float
    std_error_w: float
    dof: float
    n_windows: int
    variance_from: str


def group_mean(windows: Sequence[Window], *, what: str = "windows") -> GroupMean:
    """Combine several windows into one mean with an n_eff-aware standard error (module docstring).

    Raises
    ------
    MissingSignalError
        For an empty group or a window without power statistics.
    """
    if not windows:
        raise MissingSignalError(f"there are no {what} to compare; give at least one window with power.")
    means = [float(w.power_mean_w) for w in windows if w.power_mean_w is not None]
    errs = [window_std_error(w) for w in windows]
    k = len(windows)
    m = sum(means) / k
    s2 = [se * se for se, _ in errs]
    v_within = sum(s2) / k**2
    denom = sum(v * v / dof for v, (_, dof) in zip(s2, errs, strict=True))
    dof_within = sum(s2) ** 2 / denom if denom > 0 else float(sum(d for _, d in errs))
    if k >= 2:
        between = sum((x - m) ** 2 for x in means) / (k - 1) / k
        if between > v_within:
            return GroupMean(m, math.sqrt(between), float(k - 1), k, "between")
    return GroupMean(m, math.sqrt(v_within), dof_within, k, "within")


@dataclass(frozen=True, slots=True)
class Saving:
    """Static versus rotating power at one tether angle: difference, relative saving, test.

    Attributes
    ----------
    static, rotating : GroupMean
        Each group's mean power and standard error.
    difference_w : float
        Rotating minus static mean power, W (negative when rotating saves power).
    difference_ci95_w : tuple of float
        Its interval, W.
    saving_pct : float
        ``100 (static − rotating) / static``, %.
    saving_ci95_pct : tuple of float
        Its interval (delta method), %.
    t_statistic : float
        ``difference_w / se``.
    dof : float
        Welch–Satterthwaite degrees of freedom.
    p_value : float
        Two-sided p-value of "no difference".
    confidence : float
        Level of the intervals (0.95).
    method : str
        One line on how this was computed.
    """

    static: GroupMean
    rotating: GroupMean
    difference_w: float
    difference_ci95_w: tuple[float, float]
    saving_pct: float
    saving_ci95_pct: tuple[float, float]
    t_statistic: float
    dof: float
    p_value: float
    confidence: float
    method: str

    def to_dict(self) -> dict[str, Any]:
        """JSON form (intervals as two-element lists)."""
        d = dataclasses.asdict(self)
        d["difference_ci95_w"] = list(self.difference_ci95_w)
        d["saving_ci95_pct"] = list(self.saving_ci95_pct)
        return d


def compare_windows(static: Sequence[Window], rotating: Sequence[Window]) -> Saving:
    """Compare static and rotating windows (same β): difference, saving with a 95 % CI, Welch-type p-value.

    The method (per-window standard errors from n_eff, combining windows, the test) is in the
    module docstring.

    Parameters
    ----------
    static, rotating : sequence of Window
        At least one window each, with power statistics (``power_mean_w``, ``power_ci95_w``,
        ``n_eff``).

    Returns
    -------
    Saving

    Raises
    ------
    MissingSignalError
        For an empty group or a window without power statistics.
    """
    s = group_mean(static, what="static windows")
    r = group_mean(rotating, what="rotating windows")
    vs, vr = s.std_error_w**2, r.std_error_w**2
    v = vs + vr
    d = r.mean_w - s.mean_w
    denom = (vs * vs / s.dof if s.dof > 0 else 0.0) + (vr * vr / r.dof if r.dof > 0 else 0.0)
    dof = v * v / denom if denom > 0 else float(s.dof + r.dof)
    conf = 0.95
    q = _t_ppf(0.5 + conf / 2.0, dof)
    se = math.sqrt(v)
    if se > 0:
        t_stat = d / se
        p = min(1.0, 2.0 * _t_sf(abs(t_stat), dof))
    else:
        t_stat = math.copysign(math.inf, d) if d != 0 else 0.0
        p = 0.0 if d != 0 else 1.0
    ratio = r.mean_w / s.mean_w
    rel_var = (vr / r.mean_w**2 if r.mean_w != 0 else 0.0) + vs / s.mean_w**2
    se_pct = 100.0 * abs(ratio) * math.sqrt(rel_var)
    saving = 100.0 * (1.0 - ratio)
    return Saving(
        static=s,
        rotating=r,
        difference_w=d,
        difference_ci95_w=(d - q * se, d + q * se),
        saving_pct=saving,
        saving_ci95_pct=(saving - q * se_pct, saving + q * se_pct),
        t_statistic=t_stat,
        dof=dof,
        p_value=p,
        confidence=conf,
        method=(
            "per-window standard errors from the n_eff-based CI; group variance max(within, between); "
            "Welch t test with Satterthwaite dof; saving CI by the delta method"
        ),
    )


def to_measured_window(
    window: Window, *, omega_ref_rad_s: float | None = None, label: str = ""
) -> MeasuredWindow:
    """The model's view of a window: mean propulsion power, β and |ω_C|.

    Parameters
    ----------
    window : Window
        A window with ``power_mean_w`` and ``beta_mean_deg``.
    omega_ref_rad_s : float, optional
        Formation rate to use when the window has no measured ω_C (e.g. 0 for a static flight).
    label : str, optional
        Name shown with the fit residuals; default ``"<phase> <start>–<end> s"``.

    Raises
    ------
    MissingSignalError
        When the window lacks power, β or (without ``omega_ref_rad_s``) ω_C.
    """
    omega = window.omega_mean_rad_s if window.omega_mean_rad_s is not None else omega_ref_rad_s
    missing = [
        name
        for name, value in (("power", window.power_mean_w), ("beta", window.beta_mean_deg), ("omega", omega))
        if value is None
    ]
    if missing or window.power_mean_w is None or window.beta_mean_deg is None or omega is None:
        raise MissingSignalError(
            f"window {_label(window)} has no {' or '.join(missing)}; the model comparison needs power, "
            "a tether angle (measured or --beta) and a formation rate."
        )
    return MeasuredWindow(
        window.power_mean_w, window.beta_mean_deg, abs(omega), label=label or _label(window)
    )


def fit_window_efficiency(
    windows: Sequence[Window],
    *,
    params: SystemParams | None = None,
    omega_ref_rad_s: float | None = None,
    confidence: float = 0.95,
) -> EfficiencyFit:
    """η (measured = model / η) with its CI over windows: :func:`rotequil_logs.model.fit_efficiency` on them.

    Raises
    ------
    MissingSignalError
        When a window lacks power, β or ω_C (see :func:`to_measured_window`).
    ModelDomainError
        With fewer than two windows.
    """
    measured = [to_measured_window(w, omega_ref_rad_s=omega_ref_rad_s) for w in windows]
    return fit_efficiency(measured, params=params, confidence=confidence)
