"""The analysis stages' numpy helpers against plain per-point loops and ``numpy.linalg.lstsq``."""

from __future__ import annotations

import bisect
import math

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotequil_logs._signal import moving_average, resample, resample_many
from rotequil_logs.kinematics import _circle_fit

Arr = npt.NDArray[np.float64]


def _path(m: int = 2400, dt: float = 0.02, seed: int = 3) -> Arr:
    """Horizontal positions (m, 2): standing still, a line, a circle about (3, -2) at a changing rate, a dropout."""
    rng = np.random.default_rng(seed)
    t = np.arange(m) * dt
    xy = np.empty((m, 2))
    still, line = t < 6.0, (t >= 6.0) & (t < 12.0)
    xy[still] = (3.8, -2.0)
    xy[line, 0] = 3.8 + 0.0 * t[line]
    xy[line, 1] = -2.0 + 0.3 * (t[line] - 6.0)
    circ = t >= 12.0
    phase = 1.2 * (t[circ] - 12.0) + 0.05 * (t[circ] - 12.0) ** 2
    xy[circ, 0] = 3.0 + 0.8 * np.cos(phase)
    xy[circ, 1] = -2.0 + 0.2 + 0.8 * np.sin(phase)
    xy += rng.normal(0.0, 0.01, xy.shape)
    xy[1500:1540] = np.nan  # a dropout inside the circling
    xy[1700, 1] = np.nan  # one missing coordinate
    return xy


def _lstsq_window(xy: Arr, i: int, n: int) -> tuple[float, float, float, float, float]:
    """Centre, radius, roundness and spread of the window of sample ``i``, straight from lstsq and eigvalsh."""
    h = n // 2
    win = xy[max(i - h, 0) : min(i + h + 1, xy.shape[0])]
    win = win[np.isfinite(win).all(axis=1)]
    if win.shape[0] < max(8, n // 2):
        return (math.nan,) * 5
    x, y = win[:, 0], win[:, 1]
    design = np.column_stack([x, y, np.ones_like(x)])
    u = np.linalg.lstsq(design, x * x + y * y, rcond=None)[0]
    a, b = u[0] / 2.0, u[1] / 2.0
    cov = np.cov(win.T, bias=True)
    lam = np.linalg.eigvalsh(cov)  # ascending
    return a, b, math.sqrt(u[2] + a * a + b * b), math.sqrt(lam[0] / lam[1]), math.sqrt(lam.sum())


@pytest.mark.parametrize("block", [37, 1000, 1 << 14])
def test_circle_fit_equals_lstsq_per_window(block: int) -> None:
    xy = _path()
    n = 150
    got = _circle_fit(xy, n, block=block)
    # both ends, a block edge, the line, the circle, beside and inside the dropout
    for i in (0, 40, 74, 75, 200, 450, 599, 600, 601, 900, 1100, 1460, 1499, 1520, 1560, 1700, 2399):
        want = _lstsq_window(xy, i, n)
        for name, g, w in zip(
            ("cx", "cy", "r", "roundness", "spread"), (o[i] for o in got), want, strict=True
        ):
            if math.isnan(w):
                assert math.isnan(g), (i, name)
            else:
                assert g == pytest.approx(w, rel=1e-9, abs=1e-9), (i, name)
    on_circle = got[2][800:1450]
    assert np.allclose(on_circle, 0.8, atol=0.01)  # the built radius
    assert np.allclose(got[0][800:1450], 3.0, atol=0.01) and np.allclose(got[1][800:1450], -1.8, atol=0.01)


def test_circle_fit_needs_enough_positions() -> None:
    xy = _path()
    xy[:] = np.nan
    xy[:5] = 1.0
    assert all(np.isnan(o).all() for o in _circle_fit(xy, 150))


def _naive_resample(t: Arr, y: Arr, grid: Arr, gap: float) -> Arr:
    keep = [
        (a, b) for a, b in zip(t.tolist(), y.tolist(), strict=True) if math.isfinite(a) and math.isfinite(b)
    ]
    out = np.full(grid.shape, np.nan)
    if len(keep) < 2:
        return out
    ts, ys = [k[0] for k in keep], [k[1] for k in keep]
    for j, g in enumerate(grid.tolist()):
        if not ts[0] <= g <= ts[-1]:
            continue
        k = min(bisect.bisect_right(ts, g) - 1, len(ts) - 2)  # the interval [t_k, t_k+1] holding g
        if ts[k + 1] - ts[k] > gap:
            continue
        out[j] = ys[k] + (ys[k + 1] - ys[k]) * (g - ts[k]) / (ts[k + 1] - ts[k])
    return out


@settings(max_examples=150, deadline=None)
@given(
    steps=st.lists(st.floats(0.01, 2.0), min_size=1, max_size=40),
    values=st.data(),
    grid_pts=st.lists(st.floats(-1.0, 45.0), min_size=0, max_size=60),
    sort_grid=st.booleans(),
    given_gap=st.one_of(st.none(), st.floats(0.05, 3.0)),
)
def test_resample_equals_a_per_point_loop(
    steps: list[float], values: st.DataObject, grid_pts: list[float], sort_grid: bool, given_gap: float | None
) -> None:
    t = np.cumsum([0.0, *steps])
    y = np.array(
        values.draw(
            st.lists(st.one_of(st.floats(-5, 5), st.just(math.nan)), min_size=t.size, max_size=t.size)
        )
    )
    grid = np.array(sorted(grid_pts) if sort_grid else grid_pts, dtype=np.float64)
    if given_gap is None:
        ok = np.isfinite(y)
        d = np.diff(t[ok])
        d = d[d > 0]
        gap = max(0.5, 5.0 * float(np.median(d))) if d.size else 0.5
    else:
        gap = given_gap
    got = resample(t, y, grid, max_gap_s=given_gap)
    want = _naive_resample(t, y, grid, gap)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert np.allclose(got[~np.isnan(got)], want[~np.isnan(want)], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n_gaps", [3, 80, 400])
def test_resample_blanks_many_gaps_and_the_last_sample_after_a_gap(n_gaps: int) -> None:
    t = np.concatenate([np.arange(0.0, 10.0, 0.1), [20.0], 20.0 + np.arange(1, 200) * 0.1])
    t = np.concatenate([t, *(t[-1] + 5.0 * k + np.arange(2) * 0.1 for k in range(1, n_gaps)), [t[-1] + 5e3]])
    y = np.sin(t)
    grid = np.arange(-1.0, t[-1] + 1.0, 0.05 if n_gaps < 100 else 0.5)
    grid = np.concatenate([grid, [t[-1]]])
    want = _naive_resample(t, y, grid, 0.5)
    for g in (grid, np.sort(grid)[::-1].copy()):
        got = resample(t, y, g)
        w = want if g is grid else _naive_resample(t, y, g, 0.5)
        assert np.array_equal(np.isnan(got), np.isnan(w))
        assert np.allclose(got[~np.isnan(got)], w[~np.isnan(w)], rtol=1e-12, atol=1e-12)
    assert math.isnan(resample(t, y, np.array([t[-1]]))[0])  # the last interval is a gap


@settings(max_examples=150, deadline=None)
@given(
    y=st.lists(st.one_of(st.floats(-100, 100), st.just(math.nan)), min_size=0, max_size=80),
    n=st.integers(1, 30),
)
def test_moving_average_equals_a_per_point_loop(y: list[float], n: int) -> None:
    arr = np.array(y, dtype=np.float64)
    width = n + 1 if n % 2 == 0 else n
    h = width // 2
    want = np.full(arr.shape, np.nan)
    for i in range(arr.size):
        win = arr[max(i - h, 0) : min(i + h + 1, arr.size)]
        fin = win[np.isfinite(win)]
        if width == 1:
            want[i] = arr[i]
        elif fin.size >= 0.5 * win.size and fin.size:
            want[i] = fin.mean()
    got = moving_average(arr, n)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert np.allclose(got[~np.isnan(got)], want[~np.isnan(want)], rtol=1e-9, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=50))
def test_segmentation_median_is_numpys_median(values: list[float]) -> None:
    from rotequil_logs.segment import _median_of

    arr = np.array(values, dtype=np.float64)
    assert _median_of(arr.copy()) == float(np.median(arr))


def test_resample_many_is_resample_of_each_column() -> None:
    rng = np.random.default_rng(11)
    t = np.cumsum(rng.uniform(0.01, 0.05, 3000))
    t[1000:] += 2.0  # a gap
    cols = [rng.normal(size=t.size) for _ in range(4)]
    cols[2][::7] = np.nan  # its own missing samples
    cols[3][2990:] = np.nan
    grid = np.arange(-1.0, t[-1] + 1.0, 0.02)
    for g in (grid, grid[::-1].copy()):
        many = resample_many(t, cols, g)
        for y, got in zip(cols, many, strict=True):
            assert got.tobytes() == resample(t, y, g).tobytes()
            want = _naive_resample(t, y, g, max(0.5, 5.0 * float(np.median(np.diff(t[np.isfinite(y)])))))
            assert np.array_equal(np.isnan(got), np.isnan(want))
