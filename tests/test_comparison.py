"""Static versus rotating windows, and the η fit over windows, on windows with known means."""

from __future__ import annotations

import math

import pytest
from scipy import stats as sps

from rotequil_logs.comparison import compare_windows, fit_window_efficiency, group_mean, to_measured_window
from rotequil_logs.errors import MissingSignalError
from rotequil_logs.model.params import SystemParams
from rotequil_logs.results import Window
from rotequil_logs.windows import compute_windows
from tests.test_windows import hover_flight, kinematics, model_power, opts


def win(mean: float, se: float, n_eff: float, *, beta: float = 60.0, omega: float | None = 0.0) -> Window:
    """A window whose 95 % CI is the n_eff Student-t interval of standard error ``se``."""
    half = se * float(sps.t.ppf(0.975, n_eff - 1))
    return Window(
        phase="hover", start_s=20.0, end_s=40.0, power_source="electrical",
        power_mean_w=mean, power_std_w=1.0, power_min_w=mean - 3, power_max_w=mean + 3,
        power_ci95_w=(mean - half, mean + half), n_eff=n_eff, ci_method="n_eff",
        electrical_power_mean_w=mean + 6, voltage_mean_v=15.0, current_mean_a=(mean + 6) / 15.0,
        energy_j=20 * mean, covered_s=20.0, omega_mean_rad_s=omega, beta_mean_deg=beta,
        beta_source="mocap", tilt_mean_deg=1.0, model_power_w=None, measured_over_model=None,
    )  # fmt: skip


def test_one_window_each_is_welchs_test() -> None:
    s = compare_windows([win(86.0, 0.5, 31)], [win(72.0, 0.4, 41)])
    assert s.difference_w == pytest.approx(-14.0)
    assert s.saving_pct == pytest.approx(100 * 14 / 86)
    # Welch's test from summary statistics: std = se sqrt(n), n = n_eff
    want = sps.ttest_ind_from_stats(
        72.0, 0.4 * math.sqrt(41), 41, 86.0, 0.5 * math.sqrt(31), 31, equal_var=False
    )
    assert s.t_statistic == pytest.approx(float(want.statistic), rel=1e-9)
    assert s.p_value == pytest.approx(float(want.pvalue), rel=1e-6, abs=1e-300)
    dof = (0.25 + 0.16) ** 2 / (0.25**2 / 30 + 0.16**2 / 40)
    assert s.dof == pytest.approx(dof, rel=1e-9)
    q = float(sps.t.ppf(0.975, dof))
    assert s.difference_ci95_w == pytest.approx((-14 - q * math.sqrt(0.41), -14 + q * math.sqrt(0.41)))
    se_pct = 100 * (72 / 86) * math.sqrt(0.16 / 72**2 + 0.25 / 86**2)
    lo, hi = s.saving_ci95_pct
    assert (lo, hi) == pytest.approx((100 * 14 / 86 - q * se_pct, 100 * 14 / 86 + q * se_pct))
    assert s.to_dict()["saving_ci95_pct"] == [lo, hi]


def test_several_windows_per_group() -> None:
    static = [
        win(86.0, 0.2, 51),
        win(86.6, 0.2, 51),
        win(85.4, 0.2, 51),
    ]  # flights scatter more than their noise
    rotating = [win(72.0, 0.3, 26), win(72.1, 0.3, 26), win(71.9, 0.3, 26)]  # they do not
    gs, gr = group_mean(static), group_mean(rotating)
    assert gs.mean_w == pytest.approx(86.0)
    assert (gs.variance_from, gs.dof) == ("between", 2.0)
    assert gs.std_error_w == pytest.approx(math.sqrt(0.36 / 3))
    assert gr.mean_w == pytest.approx(72.0) and gr.variance_from == "within"
    assert gr.std_error_w == pytest.approx(math.sqrt(3 * 0.09) / 3)
    assert gr.dof == pytest.approx(3 * 25)
    s = compare_windows(static, rotating)
    assert s.saving_pct == pytest.approx(100 * 14 / 86)
    assert s.saving_ci95_pct[0] < 100 * 14 / 86 < s.saving_ci95_pct[1]
    assert s.p_value < 0.01


def test_equal_groups_are_not_different() -> None:
    s = compare_windows([win(80.0, 0.5, 30), win(80.4, 0.5, 30)], [win(80.2, 0.5, 30)])
    assert s.p_value > 0.5
    assert s.saving_ci95_pct[0] < 0.0 < s.saving_ci95_pct[1]


def test_built_static_and_rotating_flights() -> None:
    static_w: list[Window] = []
    rotating_w: list[Window] = []
    for seed in range(3):
        for level, out in ((86.0, static_w), (72.0, rotating_w)):
            log, phases, _, t, *_ = hover_flight(level_w=level, seed=seed)
            out += compute_windows(
                log, phases, kinematics=kinematics(t, omega=0.0 if level > 80 else 2.9, beta=60.0, tilt=2.0),
                options=opts(), params=SystemParams(), beta_ref_deg=None, beta_source="mocap",
            )  # fmt: skip
    s = compare_windows(static_w, rotating_w)
    truth = 100 * (86.0 - 72.0) / 86.0
    assert s.saving_pct == pytest.approx(truth, abs=0.5)
    assert s.saving_ci95_pct[0] < truth < s.saving_ci95_pct[1]
    assert s.p_value < 1e-4  # three flights per group: the between-flight scatter sets the dof
    # the same windows through the η fit
    fit = fit_window_efficiency(static_w + rotating_w)
    assert fit.n_windows == 6 and fit.efficiency_ci[0] < fit.efficiency < fit.efficiency_ci[1]


def test_fit_efficiency_over_windows_recovers_eta() -> None:
    p = SystemParams()
    eta = 0.77
    ws = [
        win(model_power(b, w, p) / eta * (1 + e), 0.3, 40, beta=b, omega=w)
        for b, w, e in [(30.0, 0.0, 0.004), (45.0, 0.0, -0.003), (60.0, 0.0, 0.001), (60.0, 2.9, -0.002)]
    ]
    fit = fit_window_efficiency(ws)
    assert fit.efficiency == pytest.approx(eta, rel=0.005)
    assert fit.efficiency_ci[0] < eta < fit.efficiency_ci[1]
    m = to_measured_window(ws[3])
    assert (m.beta_deg, m.omega_rad_s, m.label) == (60.0, 2.9, "hover 20.0–40.0 s")


def test_windows_without_what_is_needed_are_refused() -> None:
    bare = win(80.0, 0.5, 30, omega=None)
    with pytest.raises(MissingSignalError, match="no omega"):
        to_measured_window(bare)
    assert to_measured_window(bare, omega_ref_rad_s=0.0).omega_rad_s == 0.0
    nopower = Window(**{**bare.to_dict(), "power_mean_w": None, "power_ci95_w": None, "warnings": ()})
    with pytest.raises(MissingSignalError, match="has no power mean"):
        compare_windows([nopower], [bare])
    with pytest.raises(MissingSignalError, match="no static windows"):
        compare_windows([], [bare])
