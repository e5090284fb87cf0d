"""The mapping's chunked arithmetic equals the whole-array formulas bit for bit.

The references are the plain formulas written out here on whole arrays (the
frames module's :func:`~rotequil_logs.frames.ned_frd_to_enu_flu` and
:func:`~rotequil_logs.frames.euler_zyx_to_quat`, ``numpy.linalg.norm``, casts and
masks of the full column): the chunked code must give the same bits, NaN, inf,
-0.0 and tiny or huge values included, at every chunk size and at the chunk
boundaries.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rotequil_logs.frames import euler_zyx_to_quat, ned_frd_to_enu_flu
from rotequil_logs.ingest.mapping import (
    CHUNK_ROWS,
    TopicTable,
    _Column,
    apply_mapping,
    euler_quaternion_columns,
    load_mapping,
    quaternion_columns,
    split_instances,
)
from rotequil_logs.streams import Provenance, Stream

PROV = Provenance(source="x", sha256="0" * 64, topic="x[0]")
SPECIALS = np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 1e-300, -1e300, 1e300, 5e-7, -1e-8, 1.0, -1.0])
CONVERSIONS = ("ned_frd_to_enu_flu", "none")
SIZES = (1, 2, 3, 7, CHUNK_ROWS - 1, CHUNK_ROWS, CHUNK_ROWS + 1, 2 * CHUNK_ROWS + 5)


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def _assert_bits(got: np.ndarray, want: np.ndarray) -> None:
    assert got.dtype == np.float64 and got.flags.c_contiguous
    assert got.shape == want.shape
    diff = np.flatnonzero(_bits(got) != _bits(want))
    assert diff.size == 0, (
        f"{diff.size} values differ, first at {diff[0]}: {got[diff[0]]!r} != {want[diff[0]]!r}"
    )


def _reference(q: np.ndarray, convert: str) -> np.ndarray:
    """Normalise (N, 4) float64 rows with numpy.linalg.norm, convert, NaN on bad rows: whole arrays."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        norm = np.linalg.norm(q, axis=-1, keepdims=True)
        bad = ~np.isfinite(norm[:, 0]) | (norm[:, 0] < 1e-6)
        q = q / np.where(bad[:, None], 1.0, norm)
        out = ned_frd_to_enu_flu(q) if convert == "ned_frd_to_enu_flu" else q.copy()
    out[bad] = np.nan
    return out


def _euler_reference(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll) written out on whole float64 arrays."""
    r = np.asarray(roll, dtype=np.float64) / 2
    p = np.asarray(pitch, dtype=np.float64) / 2
    y = np.asarray(yaw, dtype=np.float64) / 2
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def _with_specials(rng: np.random.Generator, a: np.ndarray, share: float = 0.15) -> np.ndarray:
    idx = rng.integers(0, a.size, size=max(1, int(a.size * share)))
    with np.errstate(over="ignore"):  # 1e300 is inf in float32
        a[idx] = rng.choice(SPECIALS, size=idx.size).astype(a.dtype)
    return a


@pytest.mark.parametrize("convert", CONVERSIONS)
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("n", SIZES)
def test_quaternion_columns_equal_the_whole_array_formula(n: int, dtype: type, convert: str) -> None:
    rng = np.random.default_rng(n)
    comps = [_with_specials(rng, rng.normal(scale=2.0, size=n).astype(dtype)) for _ in range(4)]
    comps[0][0] = -0.0  # a negative-zero w, whose sign the frame change must leave alone
    want = _reference(np.stack([np.asarray(c, dtype=np.float64) for c in comps], axis=-1), convert)
    for chunk in (1, 4, CHUNK_ROWS, 10 * CHUNK_ROWS):
        got = quaternion_columns(comps, convert, chunk=chunk)
        for i in range(4):
            _assert_bits(got[i], want[:, i])


@pytest.mark.parametrize("convert", CONVERSIONS)
@pytest.mark.parametrize("n", [1, 5, CHUNK_ROWS, CHUNK_ROWS + 3])
def test_euler_quaternion_columns_equal_the_whole_array_formula(n: int, convert: str) -> None:
    rng = np.random.default_rng(100 + n)
    angles = [_with_specials(rng, rng.uniform(-7.0, 7.0, size=n).astype(np.float32)) for _ in range(3)]
    signs = (1.0, -1.0, -1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        q = euler_zyx_to_quat(
            *(s * np.asarray(a, dtype=np.float64) for s, a in zip(signs, angles, strict=True))
        )
    want = _reference(q, convert)
    for chunk in (1, 3, CHUNK_ROWS, 10 * CHUNK_ROWS):
        got = euler_quaternion_columns(list(zip(signs, angles, strict=True)), convert, chunk=chunk)
        for i in range(4):
            _assert_bits(got[i], want[:, i])


@pytest.mark.parametrize("n", [1, 2, CHUNK_ROWS - 1, CHUNK_ROWS, CHUNK_ROWS + 1, 2 * CHUNK_ROWS + 3])
def test_euler_zyx_to_quat_chunks_equal_the_whole_array_formula(n: int) -> None:
    rng = np.random.default_rng(200 + n)
    roll, pitch, yaw = (_with_specials(rng, rng.uniform(-7.0, 7.0, size=n)) for _ in range(3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        want = _euler_reference(roll, pitch, yaw)
        got = euler_zyx_to_quat(roll, pitch, yaw)
        _assert_bits(got, want)
        _assert_bits(
            euler_zyx_to_quat(roll.astype(np.float32), 0.25, yaw[::-1]),
            _euler_reference(roll.astype(np.float32), np.full(n, 0.25), yaw[::-1]),
        )
        _assert_bits(euler_zyx_to_quat(list(roll), pitch, 1), _euler_reference(roll, pitch, np.ones(n)))
        # n-d and scalar angles keep the whole-array formula and its shapes
        assert euler_zyx_to_quat(0.1, 0.2, 0.3).shape == (4,)
        _assert_bits(
            euler_zyx_to_quat(roll[:1, None], pitch[:1, None], 0.5),
            _euler_reference(roll[:1, None], pitch[:1, None], np.full((1, 1), 0.5)),
        )


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(np.float64, st.tuples(st.integers(1, 40), st.just(4)), elements=st.floats(width=64)),
    st.integers(1, 9),
    st.sampled_from(CONVERSIONS),
)
def test_quaternion_columns_property(q: np.ndarray, chunk: int, convert: str) -> None:
    want = _reference(q.copy(), convert)
    got = quaternion_columns([q[:, i] for i in range(4)], convert, chunk=chunk)
    for i in range(4):
        _assert_bits(got[i], want[:, i])


def test_bad_quaternions_become_nan_and_raise_no_warning() -> None:
    comps = [np.array([np.inf, 0.0, np.nan, 1e300, 3.0]), *(np.array([0.0, 0.0, 0.0, 1e300, 0.0]),) * 3]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        w, x, y, z = quaternion_columns(comps, "ned_frd_to_enu_flu", chunk=2)
    assert np.isnan(w[:4]).all() and np.isnan(z[:4]).all()
    # level and facing north in NED/FRD is a yaw of +90 deg in ENU/FLU: (cos 45, 0, 0, sin 45)
    np.testing.assert_allclose([w[4], x[4], y[4], z[4]], [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)], atol=1e-15)


def test_quaternion_columns_refuse_unequal_components() -> None:
    with pytest.raises(ValueError, match="lengths"):
        quaternion_columns([np.zeros(3), np.zeros(3), np.zeros(2), np.zeros(3)], "none")


def _column_reference(col: _Column, raw: np.ndarray) -> np.ndarray:
    """The column arithmetic on the whole field: cast, scale, offset, then the masks."""
    v = np.asarray(raw, dtype=np.float64)
    out: np.ndarray
    if col.equals is not None:
        out = (v == col.equals).astype(np.float64)
    else:
        out = v * col.scale
        out += col.offset
    bad = np.zeros(v.shape, dtype=bool)
    for m in col.missing:
        bad |= v == m
    if col.valid_min is not None:
        bad |= v < col.valid_min
    if col.valid_max is not None:
        bad |= v > col.valid_max
    out[bad] = np.nan
    return out


COLUMNS = (
    _Column("a", "f"),
    _Column("b", "f", scale=-1.0),
    _Column("c", "f", scale=0.10471975511965977, offset=-3.5),
    _Column("d", "f", missing=(-1.0, 0.0)),
    _Column("e", "f", valid_min=0.001),
    _Column("f", "f", scale=2.0, valid_min=-1.0, valid_max=1.5, missing=(-1.0,)),
    _Column("g", "f", equals=2.0),
    _Column("h", "f", equals=1.0, missing=(0.0,)),
)


@pytest.mark.parametrize("col", COLUMNS, ids=lambda c: c.name)
@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int16, np.uint8])
@pytest.mark.parametrize("n", [0, 1, CHUNK_ROWS, CHUNK_ROWS + 1, 3 * CHUNK_ROWS - 1])
def test_column_compute_equals_the_whole_array_formula(col: _Column, dtype: type, n: int) -> None:
    rng = np.random.default_rng(n + 7)
    if np.issubdtype(dtype, np.floating):
        raw = _with_specials(rng, rng.normal(size=n).astype(dtype), 0.3) if n else np.zeros(0, dtype)
    else:
        raw = rng.integers(0, 4, size=n).astype(dtype)
    want = _column_reference(col, raw)
    for chunk in (1, 5, CHUNK_ROWS):
        _assert_bits(col.compute(raw, chunk=chunk), want)


def test_mapping_builds_the_reference_attitude_from_a_table() -> None:
    """apply_mapping's attitude stream (ULog mapping): the whole-array formula, on a table longer than a chunk."""
    rng = np.random.default_rng(3)
    n = 2 * CHUNK_ROWS + 11
    q = [_with_specials(rng, rng.normal(size=n).astype(np.float32), 0.05) for _ in range(4)]
    table = TopicTable(
        name="vehicle_attitude",
        instance=0,
        t_s=np.arange(n) / 100.0,
        fields={f"q[{i}]": q[i] for i in range(4)},
    )
    streams = apply_mapping(load_mapping("ulog"), [table], source="x.ulg", sha256="0" * 64)
    want = _reference(np.stack([np.asarray(c, dtype=np.float64) for c in q], axis=-1), "ned_frd_to_enu_flu")
    att = streams["attitude"]
    for i, name in enumerate(("qw", "qx", "qy", "qz")):
        _assert_bits(att[name], want[:, i])


def test_split_instances_selects_each_instance() -> None:
    inst = np.array([0.0, 1.0, np.nan, 1.0, 0.0, 2.0])
    t = np.arange(6, dtype=np.float64)
    f = {"a": np.arange(6) * 10, "b": np.arange(6) * -1.5}
    tables = split_instances("BAT", t, f, inst, type="BAT")
    assert [tb.instance for tb in tables] == [0, 1, 2]
    assert tables[1].t_s.tolist() == [1.0, 3.0]
    assert dict(tables[1].fields)["a"].tolist() == [10, 30]
    assert sorted(tables[0].fields) == ["a", "b"] and len(tables[0].fields) == 2
    assert tables[2].fields["b"].tolist() == [-7.5]
    assert "c" not in tables[2].fields


def test_mapping_builds_reference_columns_from_strided_record_fields() -> None:
    """Columns read from one record array (strided views, as the fast ULog decoder gives them)."""
    rng = np.random.default_rng(11)
    n = 3 * CHUNK_ROWS + 17
    rec = np.zeros(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("pad", "u1"), ("vx", "<f4")])
    rec["pad"] = 7
    for k in ("x", "y", "z", "vx"):
        rec[k] = _with_specials(rng, rng.normal(size=n).astype(np.float32), 0.1)
    bat = np.zeros(n // 5, dtype=[("voltage_v", "<f4"), ("current_a", "<f4"), ("connected", "u1")])
    bat["voltage_v"] = rng.choice([0.0, 0.0005, 16.1, -0.0, np.nan], size=bat.size)
    bat["current_a"] = rng.choice([-1.0, 3.5, 0.0, np.inf], size=bat.size)
    bat["connected"] = rng.integers(0, 2, size=bat.size)
    tables = [
        TopicTable(
            "vehicle_local_position", 0, np.arange(n) / 50.0, {k: rec[k] for k in ("x", "y", "z", "vx")}
        ),
        TopicTable(
            "battery_status", 0, np.arange(bat.size) / 10.0, {k: bat[k] for k in bat.dtype.names or ()}
        ),
    ]
    streams = apply_mapping(load_mapping("ulog"), tables, source="x.ulg", sha256="0" * 64)
    pos = streams["local_position"]
    assert list(pos.columns) == ["x_m", "y_m", "z_m", "vy_m_s"]
    _assert_bits(pos["x_m"], np.asarray(rec["y"], dtype=np.float64) * 1.0 + 0.0)
    _assert_bits(pos["z_m"], np.asarray(rec["z"], dtype=np.float64) * -1.0 + 0.0)
    _assert_bits(pos["vy_m_s"], np.asarray(rec["vx"], dtype=np.float64) * 1.0 + 0.0)
    b = streams["battery[0]"]
    v = np.asarray(bat["voltage_v"], dtype=np.float64)
    _assert_bits(b["voltage_v"], np.where(v < 0.001, np.nan, v + 0.0))
    i = np.asarray(bat["current_a"], dtype=np.float64)
    _assert_bits(b["current_a"], np.where(i == -1.0, np.nan, i + 0.0))
    _assert_bits(b["connected"], np.asarray(bat["connected"], dtype=np.float64))


def test_columns_of_different_lengths_are_refused_by_the_stream() -> None:
    table = TopicTable("vehicle_local_position", 0, np.arange(5.0), {"x": np.zeros(5), "y": np.zeros(4)})
    with pytest.raises(ValueError, match="samples"):
        apply_mapping(load_mapping("ulog"), [table], source="x.ulg", sha256="0" * 64)


@pytest.mark.parametrize("where", [None, 0, 16383, 16384, 16385, 50_000 - 1])
def test_valid_columns_find_a_finite_value_anywhere(where: int | None) -> None:
    """``Stream.valid_columns`` stops at the first finite chunk; a lone finite value in any chunk counts."""
    n = 50_000
    v = np.full(n, np.nan)
    v[::3] = np.inf
    if where is not None:
        v[where] = -0.0
    s = Stream(
        "x", np.arange(n, dtype=np.float64), {"a": v, "b": v.astype(np.float32), "c": np.zeros(n)}, PROV
    )
    want = [c for c, col in s.columns.items() if np.isfinite(col).any()]
    assert s.valid_columns() == want
    assert ("a" in want) == (where is not None)


def test_mapping_allocates_little_beyond_its_outputs() -> None:
    """Peak memory of apply_mapping (numpy allocations, as tracemalloc sees them): outputs plus scratch.

    A generous bound: the outputs plus 8 MB. Whole-array temporaries (a stacked
    (n, 4) quaternion, its norm, the frame change's products) would add more
    than 30 MB here.
    """
    import tracemalloc

    n = 400_000
    rng = np.random.default_rng(9)
    att = np.zeros(n, dtype=[("t", "<u8"), *((f"q[{i}]", "<f4") for i in range(4))])
    for i in range(4):
        att[f"q[{i}]"] = rng.normal(size=n)
    pos = np.zeros(n, dtype=[(k, "<f4") for k in ("x", "y", "z", "vx", "vy", "vz")])
    bat = np.zeros(n // 4, dtype=[("voltage_v", "<f4"), ("current_a", "<f4"), ("remaining", "<f4")])
    bat["current_a"] = rng.choice([-1.0, 5.0], size=bat.size)
    t, tb = np.arange(n) / 100.0, np.arange(bat.size) / 25.0
    tables = [
        TopicTable("vehicle_attitude", 0, t, {f"q[{i}]": att[f"q[{i}]"] for i in range(4)}),
        TopicTable("vehicle_local_position", 0, t, {k: pos[k] for k in pos.dtype.names or ()}),
        TopicTable("battery_status", 0, tb, {k: bat[k] for k in bat.dtype.names or ()}),
    ]
    mapping = load_mapping("ulog")
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        streams = apply_mapping(mapping, tables, source="x.ulg", sha256="0" * 64)
        peak = tracemalloc.get_traced_memory()[1] - before
    finally:
        tracemalloc.stop()
    outputs = sum(c.nbytes for s in streams.values() for c in s.columns.values())
    assert outputs == (4 + 6) * n * 8 + 3 * bat.size * 8
    assert peak <= outputs + 8 * 2**20, f"peak {peak / 2**20:.1f} MB for {outputs / 2**20:.1f} MB of outputs"
