"""Measured versus model: per-window comparison, a fitted efficiency, and optionally a drag coefficient.

A *window* is a stretch of steady flight of one vehicle (e.g. the final 20 s of a hover) with
its mean propulsion power (W, idle power already subtracted), tether angle β and formation rate
ω_C. The paper found measured power ~30 % above the actuator-disk model; here that difference
becomes a fitted overall efficiency η (measured = model / η) with a confidence interval, and,
beyond the paper, a parasitic-drag coefficient k fitted jointly with η from the rotating
windows (measured = (model_induced + k v³) / η). Each fit returns its residuals per window, so
a user sees where the model fails (large β, rotating).

Statistics
----------
:func:`fit_efficiency`
    Least squares on the ratio: q_i = measured_i / model_i estimates 1/η, so 1/η is the mean of
    the q_i and its interval is Student's t with n − 1 degrees of freedom,
    ``mean ± t · s / sqrt(n)``. The interval for η is that interval inverted (an exact mapping,
    since 1/x is monotone). Windows are weighted equally; the t interval assumes the ratios
    scatter independently and roughly normally about 1/η.
:func:`fit_efficiency_and_drag`
    Least squares in (η, k) on the power residuals (W). The model is linear in a = 1/η and
    b = k/η, and (η, k) ↦ (1/η, k/η) is one-to-one for η > 0, so the minimum of the residual sum
    of squares over (η, k) is the linear least-squares solution (a, b) mapped back:
    η = 1/a, k = b/a, exactly (no iterative solver; the tests hold it to
    :func:`scipy.optimize.least_squares` started elsewhere). The covariance is
    ``s² (JᵀJ)⁻¹`` from the Jacobian J of the residuals in (η, k) at the optimum,
    ``s² = RSS / (n − 2)``, and the intervals are Student's t with n − 2 degrees of freedom.

The Student-t quantiles come from :mod:`rotequil_logs._student_t` (plain :mod:`math`, within
about 1e-13 relative of scipy's), so that fitting imports no scipy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ModelDomainError
from ._domain import FloatArray, check_beta_deg, check_non_negative, check_omega, check_positive, check_range
from .equilibrium import equilibrium
from .params import SystemParams
from .power import InducedModel, check_induced_model, vehicle_power_w

__all__ = [
    "EfficiencyDragFit",
    "EfficiencyFit",
    "MeasuredWindow",
    "WindowComparison",
    "WindowResidual",
    "compare_window",
    "compare_windows",
    "fit_efficiency",
    "fit_efficiency_and_drag",
]


@dataclass(frozen=True, slots=True)
class MeasuredWindow:
    """One measured window of one vehicle.

    Attributes
    ----------
    power_mean_w : float
        Mean propulsion power over the window (W), idle power subtracted; > 0.
    beta_deg : float
        Tether angle from vertical (deg), in [0, 90).
    omega_rad_s : float
        Formation rate ω_C (rad/s), >= 0; 0 for a static window.
    label : str
        Free-form name shown with the residuals (flight, phase, vehicle).

    Raises
    ------
    ModelDomainError
        If a value is outside its domain.

    Examples
    --------
    >>> MeasuredWindow(70.0, 60.0, 0.0, label="static b60").label
    'static b60'
    """

    power_mean_w: float
    beta_deg: float
    omega_rad_s: float
    label: str = ""

    def __post_init__(self) -> None:
        check_positive("power_mean_w", self.power_mean_w, unit="W")
        check_beta_deg(self.beta_deg)
        check_omega(self.omega_rad_s)


@dataclass(frozen=True, slots=True)
class WindowComparison:
    """A measured window next to the model's prediction for it.

    Attributes
    ----------
    label : str
        The window's label.
    power_mean_w : float
        Measured mean power (W).
    beta_deg : float
        Tether angle (deg).
    omega_rad_s : float
        Formation rate (rad/s).
    tangential_speed_m_s : float
        Vehicle speed along its circle (m/s).
    thrust_n : float
        Model thrust at (β, ω_C) (N).
    tilt_deg : float
        Model tilt of the thrust from vertical, outward positive (deg).
    model_power_w : float
        Model power (W).
    measured_over_model : float
        power_mean_w / model_power_w.
    """

    label: str
    power_mean_w: float
    beta_deg: float
    omega_rad_s: float
    tangential_speed_m_s: float
    thrust_n: float
    tilt_deg: float
    model_power_w: float
    measured_over_model: float


def _model_arrays(
    beta_deg: FloatArray,
    omega_rad_s: FloatArray,
    *,
    params: SystemParams,
    induced: InducedModel,
    drag_coeff_kg_m: float,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    eq = equilibrium(beta_deg, omega_rad_s, params=params)
    power = vehicle_power_w(
        eq.thrust_n, eq.tangential_speed_m_s, params=params, induced=induced, drag_coeff_kg_m=drag_coeff_kg_m
    )
    return eq.tangential_speed_m_s, eq.thrust_n, eq.tilt_deg, power


def compare_window(
    power_mean_w: float,
    beta_deg: float,
    omega_rad_s: float,
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
    label: str = "",
) -> WindowComparison:
    """Model power for one measured window, and the measured/model ratio.

    Parameters
    ----------
    power_mean_w : float
        Measured mean propulsion power of one vehicle (W), > 0.
    beta_deg : float
        Tether angle from vertical (deg), in [0, 90).
    omega_rad_s : float
        Formation rate ω_C (rad/s), >= 0.
    params : SystemParams, optional
        The system; default the paper's vehicle.
    induced : {"actuator_disk", "glauert"}, optional
        Induced-power model; default the paper's.
    drag_coeff_kg_m : float, optional
        Parasitic-drag coefficient k (kg/m); default 0 (the paper's model).
    label : str, optional
        Name of the window.

    Returns
    -------
    WindowComparison

    Raises
    ------
    ModelDomainError
        If an input is outside its domain.

    Examples
    --------
    >>> c = compare_window(86.1, 60.0, 0.0)
    >>> round(c.model_power_w, 2), round(c.measured_over_model, 2)
    (66.25, 1.3)
    """
    window = MeasuredWindow(power_mean_w, beta_deg, omega_rad_s, label=label)
    return compare_windows([window], params=params, induced=induced, drag_coeff_kg_m=drag_coeff_kg_m)[0]


def compare_windows(
    windows: Sequence[MeasuredWindow],
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
) -> tuple[WindowComparison, ...]:
    """:func:`compare_window` for many windows at once (vectorised).

    Examples
    --------
    >>> cs = compare_windows([MeasuredWindow(72.0, 45.0, 0.0), MeasuredWindow(72.0, 45.0, 2.4385)])
    >>> [round(c.measured_over_model, 2) for c in cs]
    [1.22, 1.3]
    """
    p = SystemParams() if params is None else params
    model = check_induced_model(induced)
    k = float(check_non_negative("drag_coeff_kg_m", drag_coeff_kg_m, unit="kg/m"))
    if not windows:
        return ()
    beta = np.array([w.beta_deg for w in windows], dtype=np.float64)
    omega = np.array([w.omega_rad_s for w in windows], dtype=np.float64)
    measured = np.array([w.power_mean_w for w in windows], dtype=np.float64)
    speed, thrust, tilt, power = _model_arrays(beta, omega, params=p, induced=model, drag_coeff_kg_m=k)
    return tuple(
        WindowComparison(
            label=w.label,
            power_mean_w=float(measured[i]),
            beta_deg=float(beta[i]),
            omega_rad_s=float(omega[i]),
            tangential_speed_m_s=float(speed[i]),
            thrust_n=float(thrust[i]),
            tilt_deg=float(tilt[i]),
            model_power_w=float(power[i]),
            measured_over_model=float(measured[i] / power[i]),
        )
        for i, w in enumerate(windows)
    )


@dataclass(frozen=True, slots=True)
class WindowResidual:
    """How well a fitted model explains one window.

    Attributes
    ----------
    label : str
        The window's label.
    beta_deg, omega_rad_s, tangential_speed_m_s : float
        Where the window was flown (deg, rad/s, m/s).
    power_mean_w : float
        Measured mean power (W).
    model_power_w : float
        The unscaled model's power (W): actuator disk (or Glauert), without drag, before η.
    fitted_power_w : float
        The fitted prediction (W): model / η, or (model + k v³) / η.
    residual_w : float
        power_mean_w − fitted_power_w (W).
    relative_residual : float
        residual_w / fitted_power_w.
    """

    label: str
    beta_deg: float
    omega_rad_s: float
    tangential_speed_m_s: float
    power_mean_w: float
    model_power_w: float
    fitted_power_w: float
    residual_w: float
    relative_residual: float


@dataclass(frozen=True, slots=True)
class EfficiencyFit:
    """Overall efficiency η fitted so that measured = model / η.

    Attributes
    ----------
    efficiency : float
        η (dimensionless; < 1 when the vehicles use more power than the model says).
    efficiency_ci : tuple of float
        (low, high) confidence interval of η at level ``confidence``.
    confidence : float
        Confidence level of the interval, e.g. 0.95.
    n_windows : int
        Number of windows fitted.
    dof : int
        Degrees of freedom of the t interval, n − 1.
    rms_residual_w : float
        Root-mean-square of the power residuals (W).
    induced : {"actuator_disk", "glauert"}
        Induced-power model used.
    drag_coeff_kg_m : float
        Fixed drag coefficient k included in the model (kg/m); 0 in the paper's model.
    method : str
        How η and its interval were obtained.
    residuals : tuple of WindowResidual
        One per window, in input order.
    """

    efficiency: float
    efficiency_ci: tuple[float, float]
    confidence: float
    n_windows: int
    dof: int
    rms_residual_w: float
    induced: InducedModel
    drag_coeff_kg_m: float
    method: str
    residuals: tuple[WindowResidual, ...]


@dataclass(frozen=True, slots=True)
class EfficiencyDragFit:
    """Efficiency η and drag coefficient k fitted jointly: measured = (model_induced + k v³) / η.

    Attributes
    ----------
    efficiency : float
        η (dimensionless).
    efficiency_ci : tuple of float
        (low, high) interval of η at level ``confidence``.
    drag_coeff_kg_m : float
        k (kg/m); drag force k v², drag power k v³.
    drag_coeff_ci_kg_m : tuple of float
        (low, high) interval of k at level ``confidence`` (kg/m).
    covariance : tuple of tuple of float
        2×2 covariance of (η, k) from the Jacobian at the optimum.
    confidence : float
        Confidence level of the intervals.
    n_windows : int
        Number of windows fitted.
    dof : int
        Degrees of freedom, n − 2.
    rms_residual_w : float
        Root-mean-square of the power residuals (W).
    induced : {"actuator_disk", "glauert"}
        Induced-power model used.
    method : str
        How the parameters and intervals were obtained.
    residuals : tuple of WindowResidual
        One per window, in input order.
    """

    efficiency: float
    efficiency_ci: tuple[float, float]
    drag_coeff_kg_m: float
    drag_coeff_ci_kg_m: tuple[float, float]
    covariance: tuple[tuple[float, float], tuple[float, float]]
    confidence: float
    n_windows: int
    dof: int
    rms_residual_w: float
    induced: InducedModel
    method: str
    residuals: tuple[WindowResidual, ...]


def _t_quantile(confidence: float, dof: int) -> float:
    from .._student_t import t_ppf

    return t_ppf(0.5 + confidence / 2.0, dof)


def _check_confidence(confidence: float) -> float:
    return float(check_range("confidence", confidence, low=0.0, high=1.0, low_open=True, high_open=True))


def _residuals(
    windows: Sequence[WindowComparison], model_w: FloatArray, fitted_w: FloatArray
) -> tuple[WindowResidual, ...]:
    out = []
    for i, c in enumerate(windows):
        resid = c.power_mean_w - float(fitted_w[i])
        out.append(
            WindowResidual(
                label=c.label,
                beta_deg=c.beta_deg,
                omega_rad_s=c.omega_rad_s,
                tangential_speed_m_s=c.tangential_speed_m_s,
                power_mean_w=c.power_mean_w,
                model_power_w=float(model_w[i]),
                fitted_power_w=float(fitted_w[i]),
                residual_w=resid,
                relative_residual=resid / float(fitted_w[i]),
            )
        )
    return tuple(out)


def fit_efficiency(
    windows: Sequence[MeasuredWindow],
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
    confidence: float = 0.95,
) -> EfficiencyFit:
    """Fit the overall efficiency η (measured = model / η) with a Student-t confidence interval.

    The estimate of 1/η is the mean of the ratios measured/model; see the module docstring.

    Parameters
    ----------
    windows : sequence of MeasuredWindow
        At least 2 windows (static, rotating or both).
    params : SystemParams, optional
        The system; default the paper's vehicle.
    induced : {"actuator_disk", "glauert"}, optional
        Induced-power model; default the paper's.
    drag_coeff_kg_m : float, optional
        A known drag coefficient to include in the model (kg/m); default 0.
    confidence : float, optional
        Level of the interval, in (0, 1); default 0.95.

    Returns
    -------
    EfficiencyFit

    Raises
    ------
    ModelDomainError
        With fewer than 2 windows (one parameter plus one degree of freedom for the interval),
        or an input outside its domain.

    Examples
    --------
    >>> ws = [MeasuredWindow(p, b, 0.0) for p, b in [(73.0, 30.0), (77.0, 45.0), (86.0, 60.0)]]
    >>> fit = fit_efficiency(ws)
    >>> round(fit.efficiency, 3), [round(x, 3) for x in fit.efficiency_ci]
    (0.771, [0.761, 0.782])
    """
    conf = _check_confidence(confidence)
    n = len(windows)
    if n < 2:
        raise ModelDomainError(
            f"fitting the efficiency needs at least 2 windows (1 parameter plus 1 degree of freedom "
            f"for its confidence interval); got {n}"
        )
    comps = compare_windows(windows, params=params, induced=induced, drag_coeff_kg_m=drag_coeff_kg_m)
    model_w = np.array([c.model_power_w for c in comps], dtype=np.float64)
    ratio = np.array([c.measured_over_model for c in comps], dtype=np.float64)
    inv_eta = float(np.mean(ratio))
    half = _t_quantile(conf, n - 1) * float(np.std(ratio, ddof=1)) / float(np.sqrt(n))
    eta = 1.0 / inv_eta
    lo = 1.0 / (inv_eta + half)
    hi = 1.0 / (inv_eta - half) if inv_eta - half > 0.0 else float("inf")
    fitted = model_w / eta
    resid = np.array([c.power_mean_w for c in comps]) - fitted
    return EfficiencyFit(
        efficiency=eta,
        efficiency_ci=(lo, hi),
        confidence=conf,
        n_windows=n,
        dof=n - 1,
        rms_residual_w=float(np.sqrt(np.mean(resid**2))),
        induced=check_induced_model(induced),
        drag_coeff_kg_m=float(drag_coeff_kg_m),
        method=(
            "1/eta = mean of measured/model ratios; Student-t interval with n-1 dof on 1/eta, inverted for eta"
        ),
        residuals=_residuals(comps, model_w, fitted),
    )


def fit_efficiency_and_drag(
    windows: Sequence[MeasuredWindow],
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    confidence: float = 0.95,
) -> EfficiencyDragFit:
    """Fit η and the drag coefficient k jointly: measured = (model_induced + k v³) / η (beyond the paper).

    v is each window's tangential speed ω_C ℓ sin β; static windows (v = 0) pin η alone, and
    rotating windows at several β or ω_C separate k from η. The fit and its intervals are
    described in the module docstring.

    Parameters
    ----------
    windows : sequence of MeasuredWindow
        At least 3 windows, at two or more distinct tangential speeds.
    params : SystemParams, optional
        The system; default the paper's vehicle.
    induced : {"actuator_disk", "glauert"}, optional
        Induced-power model for ``model_induced``; default the paper's.
    confidence : float, optional
        Level of the intervals, in (0, 1); default 0.95.

    Returns
    -------
    EfficiencyDragFit

    Raises
    ------
    ModelDomainError
        With fewer than 3 windows (2 parameters plus 1 degree of freedom), when the windows do
        not span two distinct tangential speeds, or for an input outside its domain.

    Examples
    --------
    >>> from rotequil_logs.model.equilibrium import optimal_equilibrium
    >>> betas = [30.0, 40.0, 50.0, 60.0]
    >>> eq = optimal_equilibrium(betas)
    >>> truth = (55.385 + 0.3 * eq.tangential_speed_m_s**3) / 0.77
    >>> ws = [MeasuredWindow(float(p), b, float(w)) for p, b, w in zip(truth, betas, eq.omega_rad_s)]
    >>> fit = fit_efficiency_and_drag(ws)
    >>> round(fit.efficiency, 3), round(fit.drag_coeff_kg_m, 2)
    (0.77, 0.3)
    """
    conf = _check_confidence(confidence)
    model = check_induced_model(induced)
    n = len(windows)
    if n < 3:
        raise ModelDomainError(
            f"fitting efficiency and drag coefficient needs at least 3 windows (2 parameters plus 1 "
            f"degree of freedom for their confidence intervals); got {n}"
        )
    comps = compare_windows(windows, params=params, induced=model, drag_coeff_kg_m=0.0)
    induced_w = np.array([c.model_power_w for c in comps], dtype=np.float64)
    speed = np.array([c.tangential_speed_m_s for c in comps], dtype=np.float64)
    measured = np.array([c.power_mean_w for c in comps], dtype=np.float64)
    v3 = speed**3
    design = np.column_stack([induced_w, v3])
    if np.ptp(speed) <= 1e-9 * max(1.0, float(np.max(speed))) or np.linalg.matrix_rank(design) < 2:
        speeds = ", ".join(f"{s:.3g}" for s in sorted(set(np.round(speed, 6).tolist())))
        raise ModelDomainError(
            "cannot separate the drag coefficient from the efficiency: the windows need at least two "
            f"distinct tangential speeds (fly rotating windows at several beta or omega); got speeds {speeds} m/s"
        )
    # measured = a·induced + b·v³ with a = 1/η, b = k/η: the linear solution is the (η, k) optimum
    (a, b), *_ = np.linalg.lstsq(design, measured, rcond=None)
    if a <= 0.0:
        raise ModelDomainError(
            "the windows imply a non-positive efficiency (measured power falls with model power); "
            "check the windows' beta, omega and power"
        )
    eta, k = 1.0 / float(a), float(b) / float(a)
    # residuals (W) and their Jacobian in (η, k) at the optimum
    resid = (induced_w + k * v3) / eta - measured
    jac = np.column_stack([-(induced_w + k * v3) / eta**2, v3 / eta])
    dof = n - 2
    s2 = float(resid @ resid) / dof
    cov = s2 * np.linalg.inv(jac.T @ jac)
    t = _t_quantile(conf, dof)
    se_eta, se_k = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    fitted = (induced_w + k * v3) / eta
    return EfficiencyDragFit(
        efficiency=eta,
        efficiency_ci=(eta - t * float(se_eta), eta + t * float(se_eta)),
        drag_coeff_kg_m=k,
        drag_coeff_ci_kg_m=(k - t * float(se_k), k + t * float(se_k)),
        covariance=((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1]))),
        confidence=conf,
        n_windows=n,
        dof=dof,
        rms_residual_w=float(np.sqrt(np.mean(resid**2))),
        induced=model,
        method=(
            "least squares in (eta, k) on power residuals, solved exactly as linear least squares in "
            "(1/eta, k/eta); covariance s^2 (J^T J)^-1 from the Jacobian; Student-t intervals with n-2 dof"
        ),
        residuals=_residuals(comps, induced_w, fitted),
    )
