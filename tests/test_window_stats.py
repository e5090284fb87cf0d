"""Many-window statistics against a naive loop, and the autocorrelation-aware CI of a mean."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps
from scipy.signal import lfilter

from rotequil_logs.stats import (
    find_runs,
    integrated_autocorr_time,
    mean_ci,
    runs,
    window_stats,
)

Arr = npt.NDArray[np.float64]


def naive_window(t: Arr, y: Arr, a: float, b: float, gap: float) -> dict[str, float]:
    """One window by a plain loop over sample pairs: lines clipped to [a, b], Simpson for the variance."""
    pieces: list[tuple[float, float, float]] = []  # (length, value at left end, value at right end)
    for i in range(1, len(t)):
        t0, t1, y0, y1 = t[i - 1], t[i], y[i - 1], y[i]
        if not (math.isfinite(y0) and math.isfinite(y1)) or t1 - t0 > gap or t1 <= t0:
            continue
        lo, hi = max(t0, a), min(t1, b)
        if hi <= lo:
            continue
        slope = (y1 - y0) / (t1 - t0)
        pieces.append((hi - lo, y0 + slope * (lo - t0), y0 + slope * (hi - t0)))
    covered = sum(p[0] for p in pieces)
    integral = sum(L * (u + w) / 2 for L, u, w in pieces)
    inside = [v for tt, v in zip(t, y, strict=True) if a <= tt < b and math.isfinite(v)]
    out = {
        "covered": covered,
        "integral": integral,
        "count": float(len(inside)),
        "min": min(inside) if inside else math.nan,
        "max": max(inside) if inside else math.nan,
        "mean": math.nan,
        "std": math.nan,
    }
    if covered > 0:
        m = integral / covered
        # Simpson's rule is exact for the squared deviation of a line (a quadratic)
        sq = sum(L / 6 * ((u - m) ** 2 + 4 * ((u + w) / 2 - m) ** 2 + (w - m) ** 2) for L, u, w in pieces)
        out["mean"] = m
        out["std"] = math.sqrt(max(sq / covered, 0.0))
    return out


@settings(max_examples=150, deadline=None)
@given(
    dts=st.lists(st.one_of(st.floats(0.01, 0.5), st.floats(0.5, 3.0)), min_size=1, max_size=80),
    ys=st.lists(st.one_of(st.floats(-50, 50), st.just(math.nan)), min_size=81, max_size=81),
    wins=st.lists(st.tuples(st.floats(-2, 60), st.floats(0, 30)), min_size=1, max_size=6),
    gap=st.floats(0.2, 2.0),
)
def test_window_stats_equal_a_naive_loop(
    dts: list[float], ys: list[float], wins: list[tuple[float, float]], gap: float
) -> None:
    t = np.concatenate(([0.0], np.cumsum(dts)))
    y = np.array(ys[: len(t)])
    edges = np.array([[a, a + d] for a, d in wins])
    got = window_stats(t, y, edges, gap_s=gap)
    for i, (a, b) in enumerate(edges):
        want = naive_window(t, y, a, b, gap)
        assert got.covered_s[i] == pytest.approx(want["covered"], abs=1e-9)
        assert got.integral[i] == pytest.approx(want["integral"], abs=1e-7)
        assert got.count[i] == want["count"]
        for key, arr in (("min", got.min), ("max", got.max), ("mean", got.mean)):
            if math.isnan(want[key]):
                assert math.isnan(arr[i])
            else:
                assert arr[i] == pytest.approx(want[key], abs=1e-7)
        if math.isnan(want["std"]):
            assert math.isnan(got.std[i])
        else:
            assert got.std[i] == pytest.approx(want["std"], abs=1e-5)


@settings(max_examples=100, deadline=None)
@given(
    dts=st.lists(st.one_of(st.floats(0.01, 0.5), st.floats(0.5, 3.0)), min_size=0, max_size=60),
    ys=st.lists(st.one_of(st.floats(-5, 5), st.just(math.nan)), min_size=61, max_size=61),
)
def test_runs_equal_a_naive_loop(dts: list[float], ys: list[float]) -> None:
    t = np.concatenate(([0.0], np.cumsum(dts)))
    y = np.array(ys[: len(t)])
    want: list[tuple[int, int]] = []
    i = 0
    while i < len(t):
        if not math.isfinite(y[i]):
            i += 1
            continue
        j = i + 1
        while j < len(t) and math.isfinite(y[j]) and t[j] - t[j - 1] <= 1.0:
            j += 1
        want.append((i, j))
        i = j
    assert [(r.start, r.stop) for r in runs(t, y, gap_s=1.0)] == want
    found = find_runs(t, y, gap_s=1.0)
    assert int(found.joined.sum()) == sum(b - a - 1 for a, b in want)


def test_consecutive_edges_and_empty_windows() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    y = 2.0 * t
    s = window_stats(t, y, [0.0, 4.0, 9.5, 20.0, 30.0], gap_s=1.0)
    assert s.mean.tolist()[:2] == pytest.approx([4.0, 2.0 * (4.0 + 9.5) / 2.0])
    assert s.covered_s.tolist() == pytest.approx([4.0, 5.5, 0.0, 0.0])
    assert s.count.tolist() == [8, 11, 1, 0]
    assert math.isnan(s.mean[2]) and math.isnan(s.std[3]) and math.isnan(s.min[3])
    with pytest.raises(ValueError, match="start_s <= end_s"):
        window_stats(t, y, [[3.0, 1.0]])


def test_window_mean_of_a_built_signal_is_within_half_a_percent() -> None:
    # 80 W with a 2 W, 0.7 Hz oscillation and a 3 W, 23 s drift, irregular 50 Hz sampling, a dropout
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.01, 0.03, 6000))

    def truth(x: Arr) -> Arr:
        return 80.0 + 2.0 * np.sin(2 * np.pi * 0.7 * x) + 3.0 * np.sin(2 * np.pi * x / 23.0)

    y = truth(t) + rng.normal(0.0, 0.5, t.size)
    y[(t > 50) & (t < 53)] = np.nan
    edges = np.array([[20.0, 40.0], [45.0, 65.0], [70.0, 110.0]])
    got = window_stats(t, y, edges)
    for i, (a, b) in enumerate(edges):
        fine = np.linspace(a, b, 200001)
        keep = ~((fine > 50) & (fine < 53))
        want = float(np.mean(truth(fine[keep])))
        assert got.mean[i] == pytest.approx(want, rel=0.005)
    assert got.covered_s[1] == pytest.approx(17.0, abs=0.1)


def ar1(rng: np.random.Generator, n: int, phi: float) -> Arr:
    """Stationary AR(1) with unit innovations."""
    e = rng.standard_normal(n)
    e[0] /= math.sqrt(1.0 - phi * phi)
    return np.asarray(lfilter([1.0], [1.0, -phi], e), dtype=np.float64)


def test_autocorrelation_time_of_ar1() -> None:
    rng = np.random.default_rng(3)
    phi = 0.9
    taus = [integrated_autocorr_time(ar1(rng, 20000, phi)) for _ in range(10)]
    assert float(np.mean(taus)) == pytest.approx((1 + phi) / (1 - phi), rel=0.1)


def test_ar1_ci_covers_at_close_to_the_nominal_rate_where_iid_does_not() -> None:
    rng = np.random.default_rng(2026)
    phi, n, trials = 0.9, 2000, 300
    t = np.arange(n) * 0.02  # 50 Hz, a 40 s window
    hits = {"n_eff": 0, "iid": 0}
    for _ in range(trials):
        y = 80.0 + ar1(rng, n, phi)  # true mean 80 W
        for method in hits:
            ci = mean_ci(t, y, 0.0, float(t[-1]), gap_s=1.0, method=method)  # type: ignore[arg-type]
            assert ci is not None and ci.ci_method == method
            hits[method] += ci.low <= 80.0 <= ci.high
    cover = {k: v / trials for k, v in hits.items()}
    assert 0.90 <= cover["n_eff"] <= 0.98, cover
    # the i.i.d. interval is sqrt(tau) ~ 4.4 times too narrow: about 35 % coverage
    z = sps.norm.ppf(0.975) / math.sqrt((1 + phi) / (1 - phi))
    assert cover["iid"] < 0.6, cover
    assert cover["iid"] == pytest.approx(2 * sps.norm.cdf(z) - 1, abs=0.1)


def test_block_bootstrap_ci_covers_ar1_roughly() -> None:
    rng = np.random.default_rng(11)
    phi, n, trials = 0.9, 2000, 150
    t = np.arange(n) * 0.02
    hits = 0
    for _ in range(trials):
        ci = mean_ci(t, ar1(rng, n, phi), 0.0, float(t[-1]), gap_s=1.0, method="block_bootstrap", n_boot=500)
        assert (
            ci is not None
            and ci.ci_method == "block_bootstrap"
            and ci.block_len >= max(13, math.ceil(2 * ci.tau))
        )
        hits += ci.low <= 0.0 <= ci.high
    # moving-block bootstrap intervals are known to run a little short of nominal
    assert 0.82 <= hits / trials <= 0.99


def test_ci_uses_only_samples_inside_joined_runs() -> None:
    t = np.arange(0.0, 60.0, 0.1)
    y = np.where(t < 30, 10.0, 20.0) + np.random.default_rng(0).normal(0, 0.1, t.size)
    y[(t > 20) & (t < 40)] = np.nan  # the window 10..50 has two runs: 10..20 at 10, 40..50 at 20
    ci = mean_ci(t, y, 10.0, 50.0)
    assert ci is not None
    assert ci.mean == pytest.approx(15.0, abs=0.05)
    assert ci.n == pytest.approx(2 * 100, abs=4)
    assert ci.dt_s == pytest.approx(0.1)
    assert mean_ci(t, y, 25.0, 35.0) is None
    with pytest.raises(ValueError, match="method"):
        mean_ci(t, y, 0.0, 10.0, method="magic")  # type: ignore[arg-type]


def test_empty_and_single_sample_streams() -> None:
    assert runs([], []) == []
    assert find_runs([], []).joined.size == 0
    assert mean_ci([], [], 0.0, 1.0) is None
    one = window_stats([0.5], [2.0], [[0.0, 1.0]], gap_s=1.0)
    assert (one.covered_s[0], one.count[0], one.min[0]) == (0.0, 1, 2.0)
    assert math.isnan(one.mean[0])
