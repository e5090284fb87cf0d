"""``ordered_mask`` with reused buffers gives the masks of the two rules written out on whole arrays."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotequil_logs.ingest import base
from rotequil_logs.ingest.base import ordered_mask


def _reference(t: list[int]) -> list[bool]:
    """The two rules as loops: drop stamps later than a later one, or earlier than an earlier one."""
    n = len(t)
    if n < 2:
        return [True] * n
    too_late = [all(t[i] <= t[j] for j in range(i + 1, n)) for i in range(n)]
    too_early = [all(t[i] >= t[j] for j in range(i)) for i in range(n)]
    return too_late if sum(too_late) >= sum(too_early) else too_early


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(-50, 50), max_size=40), st.sampled_from([np.int64, np.uint64, np.float64]))
def test_ordered_mask_matches_the_rules(t: list[int], dtype: type) -> None:
    if dtype is np.uint64:
        t = [abs(x) for x in t]
    got = ordered_mask(np.array(t, dtype=dtype))
    assert got.dtype == np.bool_
    assert got.tolist() == _reference(t)
    kept = np.array(t)[got]
    assert (np.diff(kept) >= 0).all()


def test_ordered_mask_accepts_a_list_and_views() -> None:
    a = np.array([5, 1, 2, 99, 3, 4, 0, 6])
    assert ordered_mask(a[1:-1]).tolist() == _reference(a[1:-1].tolist())
    assert ordered_mask(a[::2]).tolist() == _reference(a[::2].tolist())
    assert ordered_mask([3]).tolist() == [True]


@pytest.mark.parametrize("chunk", [1, 2, 3, 7])
def test_ordered_mask_chunk_boundaries(monkeypatch: pytest.MonkeyPatch, chunk: int) -> None:
    """The sortedness check runs chunk by chunk: a decrease or a NaN on any boundary is seen."""
    monkeypatch.setattr(base, "_CHECK_CHUNK", chunk)
    rng = np.random.default_rng(chunk)
    for _ in range(400):
        t = np.cumsum(rng.integers(0, 3, size=int(rng.integers(2, 20)))).tolist()
        if rng.random() < 0.7:
            t[int(rng.integers(0, len(t)))] = int(rng.integers(-5, 60))
        assert ordered_mask(np.array(t)).tolist() == _reference(t)
    with_nan = np.array([1.0, 2.0, np.nan, 3.0, 4.0])
    assert not ordered_mask(with_nan).all()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(-5, 5), max_size=30), st.integers(1, 4))
def test_non_decreasing_is_the_pairwise_rule_across_chunk_boundaries(t: list[int], chunk: int) -> None:
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(base, "_CHECK_CHUNK", chunk)
        assert base.non_decreasing(np.array(t, dtype=np.int64)) == all(
            a <= b for a, b in itertools.pairwise(t)
        )
    assert base.non_decreasing(np.array([np.nan]))  # one sample never decreases
    assert not base.non_decreasing(np.array([1.0, np.nan, 2.0]))
