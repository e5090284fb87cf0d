"""Clock offset between the bench log and the supply: log_time = psu_time + offset."""

from __future__ import annotations

import numpy as np
import pytest

from rotequil_logs.calibration import estimate_clock_offset
from rotequil_logs.errors import CalibrationError

from .synth import BenchTruth, make_bench


@pytest.mark.parametrize(
    ("psu_rate_hz", "offset_s", "tol_s"),
    [(1.0, 7.3, 0.1), (1.0, -4.6, 0.1), (2.0, 12.25, 0.06), (10.0, -0.8, 0.03), (10.0, 3.0, 0.03)],
)
def test_recovers_offset(psu_rate_hz: float, offset_s: float, tol_s: float) -> None:
    for seed in range(3):
        data = make_bench(BenchTruth(psu_rate_hz=psu_rate_hz, clock_offset_s=offset_s, seed=seed))
        a = estimate_clock_offset(data.log_t_s, data.log_current_a, data.psu_t_s, data.psu_current_a)
        assert a.method == "cross-correlation"
        assert a.correlation is not None and a.correlation > 0.99
        assert a.offset_s == pytest.approx(data.truth.clock_offset_s, abs=tol_s)


def test_sign_convention() -> None:
    """A supply that starts logging 5 s after the log has offset +5: its row at t=0 is log time 5."""
    t_log = np.arange(0.0, 60.0, 0.05)
    level = np.select([t_log < 10, t_log < 25, t_log < 40], [0.4, 3.0, 6.0], 0.4)
    t_psu = np.arange(0.0, 50.0, 0.5)
    psu = np.interp(t_psu + 5.0, t_log, level)
    later = estimate_clock_offset(t_log, level, t_psu, psu)
    assert later.offset_s == pytest.approx(5.0, abs=0.05)
    earlier = estimate_clock_offset(t_log, level, t_psu, np.interp(t_psu - 5.0, t_log, level, left=0.4))
    assert earlier.offset_s == pytest.approx(-5.0, abs=0.05)


def test_log_sparser_than_supply() -> None:
    data = make_bench(BenchTruth(log_rate_hz=2.0, psu_rate_hz=10.0, clock_offset_s=-2.2, seed=4))
    a = estimate_clock_offset(data.log_t_s, data.log_current_a, data.psu_t_s, data.psu_current_a)
    assert a.offset_s == pytest.approx(data.truth.clock_offset_s, abs=0.06)


def test_constant_signal_cannot_be_aligned() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    with pytest.raises(CalibrationError, match=r"never changes.*--clock-offset"):
        estimate_clock_offset(t, np.full(t.size, 0.4), t, np.sin(t))
    with pytest.raises(CalibrationError, match="fewer than four"):
        estimate_clock_offset(t[:3], np.ones(3), t, np.sin(t))


@pytest.mark.parametrize("seed", range(6))
def test_cross_correlation_equals_scipy_signal_correlate(seed: int) -> None:
    """The FFT cross-correlation is scipy.signal.correlate(..., "full", method="fft"), bit for bit."""
    from scipy.fft import next_fast_len
    from scipy.signal import correlate, correlation_lags

    from rotequil_logs.calibration.align import _cross_correlation, _fft_size_real, _pearson_by_lag

    rng = np.random.default_rng(seed)
    for _ in range(20):
        nx, ny = (int(v) for v in rng.integers(1, 3000, 2))
        x, y = rng.standard_normal(nx), rng.standard_normal(ny)
        assert np.array_equal(_cross_correlation(x, y), correlate(x, y, mode="full", method="fft"))
        assert _fft_size_real(nx + ny - 1) == next_fast_len(nx + ny - 1, True)
        lags, _r = _pearson_by_lag(x, y, 1)
        assert np.array_equal(lags, correlation_lags(nx, ny, mode="full"))


def test_alignment_does_not_import_scipy_signal() -> None:
    """Aligning (calibration and flights) needs no scipy.signal: it takes longer to import than a flight."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from rotequil_logs.calibration.align import _pearson_by_lag\n"
        "_pearson_by_lag(np.arange(50.0), np.arange(40.0) ** 2, 10)\n"
        "assert 'scipy.signal' not in sys.modules, 'scipy.signal imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
