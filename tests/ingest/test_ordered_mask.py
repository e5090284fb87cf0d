"""``ordered_mask`` with reused buffers gives the masks of the two rules written out on whole arrays."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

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
