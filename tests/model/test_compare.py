"""Measured windows against the model: ratio per window, fitted efficiency, fitted drag coefficient."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rotequil_logs.errors import ModelDomainError
from rotequil_logs.model import (
    MeasuredWindow,
    SystemParams,
    compare_window,
    compare_windows,
    equilibrium,
    fit_efficiency,
    fit_efficiency_and_drag,
    optimal_equilibrium,
    power_analysis,
    vehicle_power_w,
)

BETAS = [30.0, 37.5, 45.0, 52.5, 60.0]  # the paper flew five tether angles in [30, 60] deg
ETA = 0.77  # measured ~30 % above the model (1 / 0.77 = 1.30)
K_KG_M = 0.3


def synthetic_windows(
    rng: np.random.Generator,
    *,
    eta: float = ETA,
    drag_coeff_kg_m: float = 0.0,
    rel_noise: float = 0.02,
    repeats: int = 2,
    params: SystemParams | None = None,
    induced: str = "actuator_disk",
) -> list[MeasuredWindow]:
    """Static and rotating-at-omega* windows at each beta, measured = (model + k v^3) / eta * (1 + noise)."""
    p = params or SystemParams()
    out = []
    rot = optimal_equilibrium(BETAS, params=p)
    for _ in range(repeats):
        for i, beta in enumerate(BETAS):
            for omega in (0.0, float(rot.omega_rad_s[i])):
                eq = equilibrium(beta, omega, params=p)
                true = (
                    float(
                        vehicle_power_w(eq.thrust_n, eq.tangential_speed_m_s, params=p, induced=induced)  # type: ignore[arg-type]
                        + drag_coeff_kg_m * eq.tangential_speed_m_s**3
                    )
                    / eta
                )
                measured = true * (1.0 + rel_noise * rng.standard_normal())
                mode = "rotating" if omega else "static"
                out.append(MeasuredWindow(measured, beta, omega, label=f"{mode} b{beta:g}"))
    return out


def test_compare_window_uses_the_model_at_the_measured_state() -> None:
    pa = power_analysis([60.0])
    w_star = float(pa.omega_star_rad_s[0])
    c = compare_window(80.0, 60.0, w_star, label="rot b60")
    assert c.model_power_w == pytest.approx(float(pa.power_rotating_w[0]))
    assert c.measured_over_model == pytest.approx(80.0 / float(pa.power_rotating_w[0]))
    assert c.tangential_speed_m_s == pytest.approx(float(pa.tangential_speed_m_s[0]))
    assert c.tilt_deg == pytest.approx(0.0, abs=1e-9)
    assert c.label == "rot b60"
    s = compare_window(80.0, 60.0, 0.0)
    assert s.model_power_w == pytest.approx(float(pa.power_static_w[0]))
    assert s.tilt_deg == pytest.approx(float(pa.tilt_static_deg[0]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.model_power_w = 1.0  # type: ignore[misc]


def test_compare_window_with_the_extensions() -> None:
    w = float(optimal_equilibrium(60.0).omega_rad_s)
    paper = compare_window(80.0, 60.0, w)
    ext = compare_window(80.0, 60.0, w, induced="glauert", drag_coeff_kg_m=K_KG_M)
    v = paper.tangential_speed_m_s
    expected = float(vehicle_power_w(paper.thrust_n, v, induced="glauert")) + K_KG_M * v**3
    assert ext.model_power_w == pytest.approx(expected)
    assert compare_windows([]) == ()


def test_efficiency_fit_recovers_a_known_eta_within_its_ci() -> None:
    windows = synthetic_windows(np.random.default_rng(5))
    fit = fit_efficiency(windows)
    lo, hi = fit.efficiency_ci
    assert lo < ETA < hi
    assert fit.efficiency == pytest.approx(ETA, abs=0.02)
    assert lo < fit.efficiency < hi and hi - lo < 0.05
    assert (fit.n_windows, fit.dof, fit.confidence) == (len(windows), len(windows) - 1, 0.95)
    assert len(fit.residuals) == len(windows)
    assert [r.label for r in fit.residuals] == [w.label for w in windows]
    r0 = fit.residuals[0]
    assert r0.fitted_power_w == pytest.approx(r0.model_power_w / fit.efficiency)
    assert r0.residual_w == pytest.approx(r0.power_mean_w - r0.fitted_power_w)
    assert fit.rms_residual_w == pytest.approx(np.sqrt(np.mean([r.residual_w**2 for r in fit.residuals])))


def test_efficiency_fit_is_exact_without_noise() -> None:
    fit = fit_efficiency(synthetic_windows(np.random.default_rng(0), rel_noise=0.0, repeats=1))
    assert fit.efficiency == pytest.approx(ETA, rel=1e-12)
    assert fit.efficiency_ci == pytest.approx((ETA, ETA), rel=1e-12)
    assert max(abs(r.residual_w) for r in fit.residuals) < 1e-9


def test_efficiency_ci_has_its_nominal_coverage() -> None:
    rng = np.random.default_rng(2024)
    truth = synthetic_windows(rng, rel_noise=0.0, repeats=1)[:6]
    trials = 400
    hits = 0
    for _ in range(trials):
        noisy = [
            dataclasses.replace(w, power_mean_w=w.power_mean_w * (1.0 + 0.05 * rng.standard_normal()))
            for w in truth
        ]
        lo, hi = fit_efficiency(noisy).efficiency_ci
        hits += lo < ETA < hi
    # binomial(400, 0.95): sd ~ 1.1 %; a normal quantile instead of Student's t (5 dof) would give ~ 90 %
    assert 0.92 <= hits / trials <= 0.98


def test_efficiency_fit_residuals_show_where_the_model_fails() -> None:
    """With drag in the data but not in the model, rotating windows sit above the fit, worse at large beta."""
    windows = synthetic_windows(np.random.default_rng(1), drag_coeff_kg_m=1.0, rel_noise=0.0, repeats=1)
    fit = fit_efficiency(windows)
    rotating = [r for r in fit.residuals if r.omega_rad_s > 0]
    static = [r for r in fit.residuals if r.omega_rad_s == 0]
    assert np.all(np.diff([r.relative_residual for r in rotating]) > 0)
    assert all(r.relative_residual < 0 for r in static)
    assert rotating[-1].relative_residual > 0


def test_joint_fit_recovers_eta_and_drag_from_rotating_windows() -> None:
    rng = np.random.default_rng(11)
    windows = [
        w for w in synthetic_windows(rng, drag_coeff_kg_m=K_KG_M, rel_noise=0.002, repeats=3) if w.omega_rad_s
    ]
    assert len({w.beta_deg for w in windows}) == len(BETAS)
    fit = fit_efficiency_and_drag(windows)
    assert fit.efficiency_ci[0] < ETA < fit.efficiency_ci[1]
    assert fit.drag_coeff_ci_kg_m[0] < K_KG_M < fit.drag_coeff_ci_kg_m[1]
    assert fit.drag_coeff_kg_m == pytest.approx(K_KG_M, abs=0.1)
    assert fit.dof == len(windows) - 2
    assert fit.covariance[0][1] == pytest.approx(fit.covariance[1][0])
    assert len(fit.residuals) == len(windows)
    # the drag-aware fit explains the windows better than efficiency alone
    assert fit.rms_residual_w < fit_efficiency(windows).rms_residual_w


def test_joint_fit_is_exact_without_noise_and_with_glauert() -> None:
    windows = synthetic_windows(
        np.random.default_rng(0), drag_coeff_kg_m=K_KG_M, rel_noise=0.0, repeats=1, induced="glauert"
    )
    fit = fit_efficiency_and_drag(windows, induced="glauert")
    assert fit.efficiency == pytest.approx(ETA, rel=1e-9)
    assert fit.drag_coeff_kg_m == pytest.approx(K_KG_M, rel=1e-7)
    assert fit.induced == "glauert"
    # the same data read with the paper's induced model gives a different (wrong) k
    assert fit_efficiency_and_drag(windows).drag_coeff_kg_m != pytest.approx(K_KG_M, rel=1e-3)


def test_fewer_windows_than_parameters_is_an_error() -> None:
    windows = synthetic_windows(np.random.default_rng(0), repeats=1)
    with pytest.raises(ModelDomainError, match=r"efficiency needs at least 2 windows .*got 1"):
        fit_efficiency(windows[:1])
    with pytest.raises(ModelDomainError, match=r"needs at least 3 windows .*got 2"):
        fit_efficiency_and_drag(windows[:2])
    with pytest.raises(ModelDomainError, match=r"got 0"):
        fit_efficiency([])


def test_joint_fit_needs_two_distinct_speeds() -> None:
    same = [MeasuredWindow(70.0 + i, 45.0, 0.0) for i in range(4)]
    with pytest.raises(ModelDomainError, match=r"at least two distinct tangential speeds.*got speeds 0 m/s"):
        fit_efficiency_and_drag(same)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"power_mean_w": 0.0, "beta_deg": 30.0, "omega_rad_s": 0.0},
            r"power_mean_w must be in \(0, inf\) W; got 0",
        ),
        ({"power_mean_w": 70.0, "beta_deg": 90.0, "omega_rad_s": 0.0}, r"beta_deg .*got 90"),
        ({"power_mean_w": 70.0, "beta_deg": 30.0, "omega_rad_s": -2.0}, r"omega_rad_s .*got -2"),
    ],
)
def test_measured_window_domain(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ModelDomainError, match=match):
        MeasuredWindow(kwargs["power_mean_w"], kwargs["beta_deg"], kwargs["omega_rad_s"])


def test_confidence_domain() -> None:
    windows = synthetic_windows(np.random.default_rng(0), repeats=1)
    with pytest.raises(ModelDomainError, match=r"confidence must be in \(0, 1\)"):
        fit_efficiency(windows, confidence=1.0)
    wider = fit_efficiency(windows, confidence=0.99).efficiency_ci
    narrower = fit_efficiency(windows, confidence=0.9).efficiency_ci
    assert wider[0] < narrower[0] and wider[1] > narrower[1]


@pytest.mark.parametrize("seed", range(4))
def test_joint_fit_is_the_nonlinear_least_squares_optimum(seed: int) -> None:
    """The closed form (linear in 1/eta, k/eta) equals scipy's iterative minimum of the same residuals."""
    from scipy.optimize import least_squares

    rng = np.random.default_rng(seed)
    windows = synthetic_windows(rng, drag_coeff_kg_m=K_KG_M, rel_noise=0.03, repeats=2)
    fit = fit_efficiency_and_drag(windows)
    # the model's induced power and tangential speed per window (tested on their own above)
    comps = compare_windows(windows, drag_coeff_kg_m=0.0)
    induced = np.array([c.model_power_w for c in comps])
    v3 = np.array([c.tangential_speed_m_s for c in comps]) ** 3
    measured = np.array([w.power_mean_w for w in windows])

    def residual(x: np.ndarray) -> np.ndarray:
        return np.asarray((induced + x[1] * v3) / x[0] - measured, dtype=np.float64)

    # started well away from the optimum: the iteration, not the linear solution, finds it
    ref = least_squares(residual, np.array([0.5, 0.0]), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert fit.efficiency == pytest.approx(ref.x[0], rel=1e-9)
    assert fit.drag_coeff_kg_m == pytest.approx(ref.x[1], rel=1e-7)
    # covariance s^2 (J^T J)^-1 from scipy's own Jacobian at its optimum
    jac = ref.jac
    s2 = float(ref.fun @ ref.fun) / (len(windows) - 2)
    cov = s2 * np.linalg.inv(jac.T @ jac)
    assert np.allclose(np.array(fit.covariance), cov, rtol=1e-6)
    from scipy import stats

    half = float(np.sqrt(cov[0, 0])) * float(stats.t.ppf(0.975, len(windows) - 2))
    assert fit.efficiency_ci[1] - fit.efficiency == pytest.approx(half, rel=1e-6)
