"""Student's t without scipy.stats: the same numbers as scipy.stats.t, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from rotequil_logs._student import t_ppf, t_sf


@pytest.mark.parametrize("seed", range(3))
def test_t_ppf_and_sf_equal_scipy_stats(seed: int) -> None:
    rng = np.random.default_rng(seed)
    dofs = [*rng.uniform(0.5, 400.0, 200), 1.0, 2.0, 7.0, 1e6, math.inf]
    for dof in dofs:
        for q in (0.975, 0.995, 0.5 + 0.9 / 2, float(rng.uniform(1e-6, 1 - 1e-6))):
            assert t_ppf(q, dof) == float(stats.t.ppf(q, dof))
        for x in (float(rng.normal() * 4), 0.0, 2.5, -3.0, 40.0):
            assert t_sf(x, dof) == float(stats.t.sf(x, dof))


def test_known_quantiles() -> None:
    # tables of Student's t: t_{0.975, 1} = 12.706, t_{0.975, 10} = 2.228, t_{0.975, inf} = 1.960
    assert t_ppf(0.975, 1) == pytest.approx(12.7062, abs=1e-4)
    assert t_ppf(0.975, 10) == pytest.approx(2.2281, abs=1e-4)
    assert t_ppf(0.975, math.inf) == pytest.approx(1.95996, abs=1e-5)
    assert t_sf(0.0, 5) == 0.5
