"""Time-weighted statistics: properties against a naive loop, and gaps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rotequil_logs.stats import gap_threshold_s, integrate, runs, time_weighted_mean


def naive_integral(t: np.ndarray, y: np.ndarray, gap: float) -> float:
    total = 0.0
    for i in range(1, len(t)):
        if np.isfinite(y[i]) and np.isfinite(y[i - 1]) and t[i] - t[i - 1] <= gap:
            total += 0.5 * (y[i] + y[i - 1]) * (t[i] - t[i - 1])
    return total


@given(
    st.lists(st.floats(0.01, 0.5), min_size=2, max_size=60),
    st.lists(st.floats(-50, 50), min_size=60, max_size=60),
)
def test_integral_equals_naive_loop(dts: list[float], ys: list[float]) -> None:
    t = np.concatenate(([0.0], np.cumsum(dts)))
    y = np.array(ys[: len(t)])
    assert integrate(t, y, gap_s=0.3) == pytest.approx(naive_integral(t, y, 0.3), abs=1e-9)


def test_uneven_sampling_is_time_weighted() -> None:
    # a burst of 100 samples at 10 A in 0.1 s, then 1 A for 10 s at 1 Hz
    t = np.concatenate((np.linspace(0, 0.1, 100), np.arange(1.0, 11.0)))
    y = np.concatenate((np.full(100, 10.0), np.full(10, 1.0)))
    assert y.mean() > 9  # the plain sample mean is dominated by the burst
    assert time_weighted_mean(t, y, gap_s=1.0) == pytest.approx((10 * 0.1 + 5.5 * 0.9 + 9 * 1.0) / 10.0)


def test_gaps_and_nans_are_not_bridged() -> None:
    t = np.arange(10.0)
    y = np.ones(10)
    y[4] = np.nan
    assert [(r.start, r.stop) for r in runs(t, y, gap_s=1.5)] == [(0, 4), (5, 10)]
    assert integrate(t, y, gap_s=1.5) == pytest.approx(3.0 + 4.0)


def test_range_limits_interpolate_edges() -> None:
    t = np.array([0.0, 10.0])
    y = np.array([0.0, 10.0])
    assert integrate(t, y, gap_s=20, t_start_s=2.0, t_end_s=4.0) == pytest.approx(6.0)
    assert time_weighted_mean(t, y, gap_s=20, t_start_s=2.0, t_end_s=4.0) == pytest.approx(3.0)


def test_gap_threshold_follows_the_rate() -> None:
    assert gap_threshold_s(np.arange(0, 10, 0.1)) == pytest.approx(1.0)
    assert gap_threshold_s(np.arange(0, 100, 2.0)) == pytest.approx(6.0)


def test_isolated_samples_fall_back_to_plain_mean() -> None:
    assert time_weighted_mean([0.0, 100.0], [1.0, 3.0], gap_s=1.0) == pytest.approx(2.0)
    assert np.isnan(time_weighted_mean([0.0], [np.nan]))
