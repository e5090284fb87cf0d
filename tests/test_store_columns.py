"""Stored columns read without pyarrow's numpy conversion: the same arrays as pyarrow's own."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotequil_logs.store import float64_column


def _reference(column: pa.ChunkedArray | pa.Array) -> np.ndarray:
    return np.asarray(column.to_numpy(), dtype=np.float64)


def _same(column: pa.ChunkedArray | pa.Array) -> np.ndarray:
    got = float64_column(column)
    want = _reference(column)
    assert got.dtype == np.float64 and got.shape == want.shape
    np.testing.assert_array_equal(got, want)  # NaN equal to NaN, in the same places
    assert got.flags.writeable and got.flags.owndata
    return got


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=40), min_size=1, max_size=4),
    st.integers(0, 5),
)
def test_float_columns_in_chunks_and_slices(chunks: list[list[float]], cut: int) -> None:
    column = pa.chunked_array([pa.array(c, type=pa.float64()) for c in chunks], type=pa.float64())
    _same(column)
    total = sum(map(len, chunks))
    _same(column.slice(min(cut, total)))  # offsets into the chunks' buffers
    for chunk in column.chunks:
        _same(chunk.slice(min(cut, len(chunk))))


@pytest.mark.parametrize(
    "kind", ["float16", "float32", "int64", "int32", "int16", "int8", "uint64", "uint32", "uint16", "uint8"]
)
def test_other_numeric_types(kind: str) -> None:
    values = np.array([0, 1, 2, 100, 7, 3], dtype=kind)
    _same(pa.chunked_array([pa.array(values), pa.array(values[::-1].copy())]))
    _same(pa.array(values).slice(2, 3))


def test_nulls_booleans_and_empty_go_through_pyarrow() -> None:
    _same(pa.chunked_array([pa.array([1.0, None, 3.0])]))  # null -> NaN
    _same(pa.chunked_array([pa.array([True, False, True])]))
    _same(pa.chunked_array([], type=pa.float64()))
    _same(pa.chunked_array([pa.array([], type=pa.float64()), pa.array([2.5])]))


def test_the_result_is_a_copy() -> None:
    chunk = pa.array([1.0, 2.0, 3.0])
    out = float64_column(chunk)
    out[0] = 99.0
    assert chunk[0].as_py() == 1.0
