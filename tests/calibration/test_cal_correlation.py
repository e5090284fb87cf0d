"""The clock alignment's cross-correlation without scipy.signal: bit-identical to it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import fft as sp_fft
from scipy import signal

from rotequil_logs.calibration.align import _cross_correlation, _fft_size_real, _pearson_by_lag


def test_fft_size_is_scipys_next_fast_len_for_real_transforms() -> None:
    sizes = range(1, 20_001)
    assert [_fft_size_real(n) for n in sizes] == [sp_fft.next_fast_len(n, real=True) for n in sizes]


@pytest.mark.parametrize(
    ("nx", "ny"), [(1, 1), (1, 7), (7, 1), (2, 3), (64, 64), (1201, 1201), (5000, 3001), (20_000, 717)]
)
def test_cross_correlation_equals_scipy_signal_bit_for_bit(nx: int, ny: int) -> None:
    rng = np.random.default_rng(nx * 7919 + ny)
    x, y = rng.normal(size=nx), rng.normal(3.0, 2.0, size=ny)
    ref = signal.correlate(x, y, mode="full", method="fft")
    got = _cross_correlation(x, y)
    assert got.dtype == ref.dtype and got.shape == ref.shape
    assert np.array_equal(got, ref)


def test_pearson_by_lag_matches_a_direct_loop() -> None:
    rng = np.random.default_rng(4)
    x, y = rng.normal(size=40), rng.normal(size=25)
    lags, r = _pearson_by_lag(x, y, 5)
    assert np.array_equal(lags, signal.correlation_lags(x.size, y.size, mode="full"))
    for k, rk in zip(lags.tolist(), r.tolist(), strict=True):
        j = np.arange(max(0, -k), min(y.size, x.size - k))
        if j.size < 5:
            assert rk == -np.inf
        else:
            assert rk == pytest.approx(float(np.corrcoef(x[j + k], y[j])[0, 1]), abs=1e-12)
