"""Steady plateaus: transitions excluded, at any sample rate; pairing across sources."""

from __future__ import annotations

import numpy as np
import pytest

from rotequil_logs.calibration import Plateau, find_plateaus, noise_sigma, pair_plateaus

from .synth import BenchTruth, make_bench


@pytest.mark.parametrize("rate_hz", [1.0, 2.0, 20.0, 100.0])
def test_finds_every_level_without_transitions(rate_hz: float) -> None:
    truth = BenchTruth(log_rate_hz=rate_hz, seed=1)
    data = make_bench(truth)
    found = find_plateaus(data.log_t_s, data.log_current_a)
    expected = [(x - truth.offset_a) / truth.slope for x in (*truth.levels, truth.levels[0])]
    assert len(found) == len(expected)
    for p in found:
        # no plateau starts inside a transition (the first 1.5 time constants after a step)
        assert not any(e - 1e-9 <= p.start_s < e + 1.5 * truth.tau_s for e in truth.edges_s), p
        assert p.n >= 3
    tol = max(0.01, 4 * truth.log_noise_a / np.sqrt(min(p.n for p in found)))
    for p, x in zip(found, expected, strict=True):
        assert p.mean == pytest.approx(x, abs=tol)


def test_ramp_is_not_a_plateau() -> None:
    t = np.arange(0.0, 40.0, 0.1)
    y = np.where(t < 10, 0.4, np.where(t < 30, 0.4 + 0.5 * (t - 10), 10.4))
    y = y + np.random.default_rng(0).normal(0, 0.01, t.size)
    means = [p.mean for p in find_plateaus(t, y)]
    assert len(means) == 2
    assert means[0] == pytest.approx(0.4, abs=0.01)
    assert means[1] == pytest.approx(10.4, abs=0.01)


def test_gaps_and_nan_are_ignored() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    y = np.where(t < 15, 1.0, 4.0)
    y[40:60] = np.nan
    found = find_plateaus(t, y)
    assert [round(p.mean, 6) for p in found] == [1.0, 4.0]


def test_noise_sigma() -> None:
    rng = np.random.default_rng(2)
    y = np.repeat([0.0, 5.0, 2.0], 300) + rng.normal(0, 0.1, 900)
    assert noise_sigma(y) == pytest.approx(0.1, rel=0.15)
    assert noise_sigma(np.repeat([1.0, 2.0], 50)) > 0


def test_pairing() -> None:
    a = [Plateau(0.0, 10.0, 1.0, 0.0, 10), Plateau(20.0, 30.0, 2.0, 0.0, 10)]
    b = [Plateau(1.0, 9.0, 1.1, 0.0, 5), Plateau(29.0, 40.0, 2.1, 0.0, 5)]
    assert pair_plateaus(a, b, min_duration_s=1.5) == [(1.0, 9.0)]
    assert pair_plateaus(a, b, min_duration_s=0.5) == [(1.0, 9.0), (29.0, 30.0)]
