"""Our Student-t quantile and tail against scipy.special (the reference it replaces in ingest)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special

from rotequil_logs._student_t import MIN_DOF, t_ppf, t_sf
from rotequil_logs.stats import _t_quantile

# non-integer degrees of freedom from the smallest allowed to 1e7, plus the integers with closed forms
DOFS = np.unique(
    np.concatenate(
        [
            [MIN_DOF, 1.0 + 1e-9, 1.0001, 1.3, 1.5, 2.0, 2.0 + 1e-9, 2.5, 3.7, 4.5, 9999.0, 10001.5],
            np.geomspace(1.01, 1e7, 97),
        ]
    )
)
TAILS = np.geomspace(1e-10, 0.5, 45)
PS = np.unique(np.concatenate([TAILS, 1.0 - TAILS, [0.975, 0.025, 0.5 + 1e-9, 0.5 - 1e-9, 0.3, 0.7]]))


def _close(got: float, ref: float) -> bool:
    # 1e-12 relative; near p = 1/2 the quantile is ~1e-9 and scipy itself is good only to ~1e-16 absolute
    return abs(got - ref) <= 1e-12 * abs(ref) + 2e-16


@pytest.mark.parametrize("dof", DOFS.tolist())
def test_quantile_matches_scipy_stdtrit_over_a_dense_grid(dof: float) -> None:
    bad = [
        (p, got, ref)
        for p in PS.tolist()
        if not _close(got := t_ppf(p, dof), ref := float(special.stdtrit(dof, p)))
    ]
    assert not bad, bad[:5]


def test_quantile_of_the_95_percent_interval_and_its_clamp() -> None:
    for dof in (1.0, 1.7, 4.0, 12.3, 73.64, 1e3, 2.5e5):
        ref = float(special.stdtrit(dof, 0.975))
        assert abs(_t_quantile(0.95, dof) - ref) <= 1e-13 * ref
    # below one degree of freedom the windows clamp to one (Cauchy): tan(0.475 π)
    assert _t_quantile(0.95, 0.3) == pytest.approx(math.tan(0.475 * math.pi), rel=1e-14)


def test_quantile_closed_forms_typed_here() -> None:
    # Cauchy and ν = 2: t = (2p − 1) / sqrt(2 p (1 − p))
    for p in (1e-10, 0.01, 0.2, 0.6, 0.975, 1.0 - 1e-10):
        lower = min(p, 1.0 - p)  # tan(π (p − 1/2)) = ∓cot(π · lower tail), without p − 1/2 rounding
        assert t_ppf(p, 1.0) == pytest.approx(
            math.copysign(1.0 / math.tan(math.pi * lower), p - 0.5), rel=1e-14
        )
        assert t_ppf(p, 2.0) == pytest.approx((2 * p - 1) / math.sqrt(2 * p * (1 - p)), rel=1e-12)
    assert t_ppf(0.5, 7.3) == 0.0
    assert t_ppf(0.0, 3.0) == -math.inf and t_ppf(1.0, 3.0) == math.inf
    assert math.isnan(t_ppf(1.5, 3.0)) and math.isnan(t_ppf(math.nan, 3.0))


def test_quantile_is_antisymmetric_and_inverts_the_tail() -> None:
    for dof in (1.0, 1.37, 6.2, 88.8, 5000.0):
        for upper in (1e-10, 1e-4, 0.025, 0.3):
            tail = 1.0 - (1.0 - upper)  # the tail that 1 - tail represents exactly
            t = t_ppf(1.0 - tail, dof)
            assert t_ppf(tail, dof) == pytest.approx(-t, rel=1e-13)
            assert t_sf(t, dof) == pytest.approx(tail, rel=1e-12)


def test_tail_matches_scipy() -> None:
    for dof in [1.0, 1.01, 1.6, 2.0, 3.3, 17.9, 250.5, 9000.0]:
        for t in np.concatenate([-np.geomspace(1e-3, 1e4, 25), np.geomspace(1e-3, 1e4, 25)]).tolist():
            ref = float(special.stdtr(dof, -t))
            if ref > 1e-300:
                assert t_sf(t, dof) == pytest.approx(ref, rel=1e-12, abs=1e-16), (dof, t)
    assert t_sf(0.0, 3.0) == 0.5 and t_sf(math.inf, 3.0) == 0.0 and t_sf(-math.inf, 3.0) == 1.0


@pytest.mark.parametrize("dof", [0.0, 0.99, -1.0, math.inf, math.nan])
def test_degrees_of_freedom_below_the_minimum_are_refused(dof: float) -> None:
    with pytest.raises(ValueError, match="degrees of freedom"):
        t_ppf(0.975, dof)
    with pytest.raises(ValueError, match="degrees of freedom"):
        t_sf(1.0, dof)
