"""The fit and the whole bench step on arrays: known truth recovered, honest CIs, the right warnings."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import TypeVar

import numpy as np
import pytest

from rotequil_logs.calibration import (
    Calibration,
    PsuTrace,
    ReportedCurrent,
    calibrate_bench,
    fit_linear,
    parameter_warnings,
    read_psu_csv,
    reported_current_from_trace,
)
from rotequil_logs.errors import CalibrationError

from .synth import BenchData, BenchTruth, FloatArray, make_bench

T = TypeVar("T")


def some(x: T | None) -> T:
    """The value of an optional field that the test expects to be set."""
    assert x is not None
    return x


def run(
    data: BenchData,
    *,
    parameters: Mapping[str, float | int | str] | None = None,
    disarmed: tuple[tuple[float, float], ...] = (),
    psu_v: FloatArray | None = None,
    clock_offset_s: float | None = None,
) -> Calibration:
    reported = ReportedCurrent(
        t_s=data.log_t_s,
        current_a=data.log_current_a,
        voltage_v=data.log_voltage_v,
        parameters=dict(parameters or {}),
        disarmed=disarmed,
    )
    volts = data.psu_voltage_v if psu_v is None else psu_v
    psu = PsuTrace(t_s=data.psu_t_s, current_a=data.psu_current_a, voltage_v=volts)
    return calibrate_bench(reported, psu, vehicle="quad1", clock_offset_s=clock_offset_s).calibration


# ---------------------------------------------------------------- fit_linear


def test_fit_linear_exact_and_ci() -> None:
    x = np.array([0.2, 1.3, 2.9, 4.8, 7.2, 9.6, 0.21])
    f = fit_linear(x, 0.95 * x + 0.2)
    assert f.slope == pytest.approx(0.95, abs=1e-12)
    assert f.offset_a == pytest.approx(0.2, abs=1e-12)
    assert f.r2 == pytest.approx(1.0)
    assert f.outliers == ()
    assert not f.nonlinear
    assert f.dof == 5


def test_fit_linear_one_outlier_is_rejected() -> None:
    rng = np.random.default_rng(0)
    x = np.array([0.2, 1.3, 2.9, 4.8, 7.2, 9.6, 0.21])
    y = 0.95 * x + 0.2 + rng.normal(0, 0.003, x.size)
    y[3] += 0.3
    f = fit_linear(x, y)
    assert f.outliers == (3,)
    assert f.used == (True, True, True, False, True, True, True)
    assert f.slope == pytest.approx(0.95, abs=0.003)
    assert f.residuals_a[3] == pytest.approx(0.3, abs=0.02)
    # with the outlier in, a plain least-squares line would be pulled off
    plain = fit_linear(x, y, max_outliers=0)
    assert abs(plain.offset_a - 0.2) > abs(f.offset_a - 0.2)


def test_fit_linear_needs_three_points() -> None:
    with pytest.raises(CalibrationError, match="only 2 plateaus"):
        fit_linear([1.0, 2.0], [1.0, 2.0])
    with pytest.raises(CalibrationError, match="all plateaus are at one current"):
        fit_linear([1.0, 1.0, 1.0], [1.0, 1.1, 0.9])


# ---------------------------------------------------------------- the bench step


@pytest.mark.parametrize(
    ("psu_rate_hz", "log_rate_hz", "clock_tol_s"), [(1.0, 20.0, 0.1), (2.0, 10.0, 0.06), (10.0, 50.0, 0.03)]
)
def test_recovers_known_calibration(psu_rate_hz: float, log_rate_hz: float, clock_tol_s: float) -> None:
    truth = BenchTruth(
        slope=0.93,
        offset_a=0.31,
        clock_offset_s=-6.4,
        psu_rate_hz=psu_rate_hz,
        log_rate_hz=log_rate_hz,
        seed=11,
    )
    data = make_bench(truth)
    cal = run(data)
    assert cal.slope == pytest.approx(truth.slope, rel=0.003)
    assert cal.offset_a == pytest.approx(truth.offset_a, abs=0.02)
    assert some(cal.slope_ci95)[0] < cal.slope < some(cal.slope_ci95)[1]
    assert cal.idle_power_w == pytest.approx(truth.idle_power_w, rel=0.015)
    assert cal.clock_offset_s == pytest.approx(data.truth.clock_offset_s, abs=clock_tol_s)
    assert cal.n_plateaus == 7  # idle, five levels, idle
    assert sum(p.idle for p in cal.plateaus) == 2
    assert some(cal.r2) > 0.9999
    assert cal.warnings == ()
    assert some(cal.current_range_a)[0] == pytest.approx((0.4 - truth.offset_a) / truth.slope, abs=0.02)
    assert some(cal.current_range_a)[1] == pytest.approx((10.0 - truth.offset_a) / truth.slope, abs=0.02)
    lo, hi = some(cal.idle_power_ci95_w)
    assert lo < cal.idle_power_w < hi


def test_ci_covers_truth_in_repeated_trials() -> None:
    rng = np.random.default_rng(2024)
    n, slope_hits, offset_hits = 50, 0, 0
    for k in range(n):
        truth = BenchTruth(
            slope=float(rng.uniform(0.9, 1.1)),
            offset_a=float(rng.uniform(-0.3, 0.3)),
            clock_offset_s=float(rng.uniform(-10, 10)),
            psu_rate_hz=float(rng.choice([1.0, 2.0])),
            log_rate_hz=10.0,
            log_noise_a=0.03,
            psu_noise_a=0.005,
            seed=k,
        )
        cal = run(make_bench(truth))
        s_lo, s_hi = some(cal.slope_ci95)
        o_lo, o_hi = some(cal.offset_ci95_a)
        slope_hits += s_lo <= truth.slope <= s_hi
        offset_hits += o_lo <= truth.offset_a <= o_hi
    # nominal 95 %; "most" trials, and not vacuously wide (checked in the recovery test)
    assert slope_hits / n >= 0.8
    assert offset_hits / n >= 0.8


def test_ci_width_shrinks_with_less_noise() -> None:
    noisy = run(make_bench(BenchTruth(log_noise_a=0.1, seed=5)))
    quiet = run(make_bench(BenchTruth(log_noise_a=0.005, psu_noise_a=0.001, seed=5)))
    assert noisy.slope_ci95 is not None and quiet.slope_ci95 is not None
    assert quiet.slope_ci95[1] - quiet.slope_ci95[0] < noisy.slope_ci95[1] - noisy.slope_ci95[0]


def test_outlier_plateau_is_flagged() -> None:
    truth = BenchTruth(outlier=(3, 0.35), seed=7)  # segment 3 (the 5 A plateau) reads 0.35 A high
    cal = run(make_bench(truth))
    bad = [p for p in cal.plateaus if not p.used]
    assert len(bad) == 1
    assert bad[0].true_a == pytest.approx(5.0, abs=0.02)
    assert any("outlier" in w and "supply 5.00" in w for w in cal.warnings)
    assert cal.slope == pytest.approx(truth.slope, rel=0.004)
    assert cal.offset_a == pytest.approx(truth.offset_a, abs=0.03)
    assert cal.n_plateaus == 6


def test_nonlinear_sensor_warns_with_trusted_range() -> None:
    # linear up to 5 A, then under-reads (0.2 A low at 7.5 A, 0.8 A at 10 A)
    truth = BenchTruth(quadratic_per_a=0.03, knee_a=5.1, seed=8)
    cal = run(make_bench(truth))
    curved = [w for w in cal.warnings if "not linear" in w]
    assert len(curved) == 1, cal.warnings
    lo, hi = some(cal.trusted_range_a)
    assert lo < 0.3 and 4.9 < hi < 5.3  # idle to 5 A is linear, the top is not
    assert f"trustworthy only over {lo:.2f}–{hi:.2f} A" in curved[0]
    assert some(cal.curvature_p) < 0.01
    assert all(p.used for p in cal.plateaus)  # curvature, not outliers


def test_uniformly_curved_sensor_warns() -> None:
    truth = BenchTruth(quadratic_per_a=0.004, seed=8)  # amps-per-volt rising with current everywhere
    cal = run(make_bench(truth))
    assert any("not linear" in w for w in cal.warnings)
    if cal.trusted_range_a is not None:  # a narrower stretch is straight within tolerance
        lo, hi = cal.trusted_range_a
        r_lo, r_hi = some(cal.current_range_a)
        assert hi - lo < r_hi - r_lo


def test_linear_sensor_has_no_curvature_warning() -> None:
    cal = run(make_bench(BenchTruth(seed=9)))
    assert not any("not linear" in w for w in cal.warnings)
    assert cal.trusted_range_a is None


def test_low_r2_warns() -> None:
    truth = BenchTruth(plateau_bias_a=(0.0, 0.4, -0.5, 0.45, -0.4, 0.5, -0.45, 0.3), seed=10)
    cal = run(make_bench(truth))
    assert some(cal.r2) < 0.995
    assert any("below 0.995" in w for w in cal.warnings)


def test_few_plateaus_warn() -> None:
    cal = run(make_bench(BenchTruth(levels=(0.4, 3.0, 6.0), seed=12)))
    assert cal.n_plateaus == 4
    assert not any("fewer than 4" in w for w in cal.warnings)
    cal3 = run(make_bench(BenchTruth(levels=(0.4, 3.0), seed=12)))
    assert cal3.n_plateaus == 3
    assert any("fewer than 4" in w for w in cal3.warnings)


def test_too_few_plateaus_fail() -> None:
    data = make_bench(BenchTruth(levels=(0.4,), seed=1))
    with pytest.raises(CalibrationError):
        run(data, clock_offset_s=data.truth.clock_offset_s)


def test_forced_clock_offset() -> None:
    data = make_bench(BenchTruth(seed=13))
    cal = run(data, clock_offset_s=data.truth.clock_offset_s + 0.02)
    assert cal.clock_offset_s == data.truth.clock_offset_s + 0.02
    assert cal.clock_offset_method == "forced"
    assert cal.slope == pytest.approx(0.95, rel=0.003)
    wrong = run(data, clock_offset_s=data.truth.clock_offset_s + 4.0)
    assert any("below 0.995" in w for w in wrong.warnings)


def test_firmware_filtering_parameters_warn() -> None:
    data = make_bench(BenchTruth(seed=14))
    cal = run(data, parameters={"BAT1_I_FILT": 0.1, "BAT2_I_OVERWRITE": 0.5, "BAT1_A_PER_V": 36.0})
    assert any("BAT1_I_FILT = 0.1" in w for w in cal.warnings)
    assert any("BAT2_I_OVERWRITE = 0.5" in w for w in cal.warnings)
    assert parameter_warnings({"BAT1_I_FILT": 0.0, "BAT1_I_OVERWRITE": 0.0, "BAT_I_FILT": "x"}) == []


def test_disarmed_periods_choose_idle() -> None:
    truth = BenchTruth(seed=15)
    data = make_bench(truth)
    # disarmed only before the motor test: only the first idle plateau is idle
    cal = run(data, disarmed=((-np.inf, truth.edges_s[0] + 0.5),))
    idle = [p for p in cal.plateaus if p.idle]
    assert len(idle) == 1 and idle[0].end_s <= truth.edges_s[0] + 0.01
    assert "while disarmed" in cal.idle_source
    assert cal.idle_power_w == pytest.approx(truth.idle_power_w, rel=0.015)


def test_motor_test_disarmed_throughout_takes_idle_from_the_lowest_level() -> None:
    # PX4 motor tests run disarmed: every plateau is "disarmed", only the lowest level is motors-stopped
    truth = BenchTruth(seed=18)
    data = make_bench(truth)
    cal = run(data, disarmed=((-np.inf, np.inf),))
    idle = [p for p in cal.plateaus if p.idle]
    assert 0 < len(idle) < len(cal.plateaus)
    assert cal.idle_source == "lowest plateau level (motors stopped)"
    assert cal.idle_power_w == pytest.approx(truth.idle_power_w, rel=0.015)


def test_supply_without_voltage_uses_log_voltage() -> None:
    data = make_bench(BenchTruth(seed=16))
    cal = run(data, psu_v=np.full(data.psu_t_s.size, np.nan))
    assert any("no voltage column" in w for w in cal.warnings)
    assert cal.idle_power_w == pytest.approx(0.4 * (16.0 - 0.025 * 0.4), rel=0.02)


def test_nonlinear_truth_is_not_hidden_by_replace() -> None:
    # guard for the helper itself: the recorded truth offset includes the CSV's first-row time
    data = make_bench(replace(BenchTruth(), seed=17))
    assert data.truth.clock_offset_s >= BenchTruth().clock_offset_s


def test_castle_esc_log_as_reported_current(bench_csv_dir: Path) -> None:
    """The Castle Link ESC log (reads ~6 % high, -0.25 A) against a supply file of the same test."""
    esc = reported_current_from_trace(read_psu_csv(bench_csv_dir / "castle_link_esc_log.csv"))
    psu = read_psu_csv(bench_csv_dir / "keysight_n6705_dlog-viewer_export.csv")
    cal = calibrate_bench(esc, psu, vehicle="bench").calibration
    assert cal.slope == pytest.approx(1 / 1.06, abs=0.03)
    assert cal.offset_a == pytest.approx(0.25 / 1.06, abs=0.1)
    assert cal.n_plateaus >= 6
    assert cal.idle_power_w == pytest.approx(0.4 * 16.0, rel=0.03)
