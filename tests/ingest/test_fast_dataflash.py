"""DataFlash: the numpy fast path gives the same logs as pymavlink's DFReader (the reference)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotequil_logs.frames import euler_zyx_to_quat
from rotequil_logs.ingest import open_log
from rotequil_logs.ingest.base import ordered_mask
from rotequil_logs.ingest.dataflash import (
    _in_order,
    _TypeData,
    kept_records,
    quat_columns_from_euler,
    type_tables,
)
from rotequil_logs.ingest.fast.dataflash import _candidates, _chain, _FallbackError, _inherit_times, read_fast
from rotequil_logs.ingest.mapping import split_instances
from rotequil_logs.sim.export import export_flight
from rotequil_logs.sim.flight import simulate_flight
from tests.ingest.differential import assert_engines_agree, damaged_copies

# every test here runs with the compiled inner loops and again with their numpy versions
pytestmark = pytest.mark.usefixtures("kernel")

REPO = Path(__file__).resolve().parents[2]
REAL = ["dataflash/log171.bin", "dataflash/test.BIN"]
SAMPLES = sorted(p.relative_to(REPO).as_posix() for p in (REPO / "sample_data").rglob("*.bin"))


def _first_data_record(data: bytes) -> int:
    """Offset of the first record that is not an FMT (A3 95 80) record."""
    pos = 0
    while True:
        pos = data.find(b"\xa3\x95", pos)
        if pos < 0 or data[pos + 2] != 0x80:
            return max(pos, 0)
        pos += 89


@pytest.mark.real_logs
@pytest.mark.parametrize("rel", REAL)
def test_real_logs_identical(rel: str, real_logs: Path) -> None:
    assert read_fast((real_logs / rel).read_bytes()) is not None  # the fast path itself ran
    log = assert_engines_agree(real_logs / rel)
    assert log is not None and log.topics


@pytest.mark.parametrize("rel", SAMPLES)
def test_sample_logs_identical(rel: str) -> None:
    log = assert_engines_agree(REPO / rel)
    assert log is not None and "battery[0]" in log.streams


@pytest.mark.real_logs
@pytest.mark.parametrize("rel", REAL)
def test_damaged_real_logs_identical(rel: str, real_logs: Path, tmp_path: Path) -> None:
    src = real_logs / rel
    for p in damaged_copies(src, tmp_path, data_start=_first_data_record(src.read_bytes())):
        assert_engines_agree(p)


def test_simulated_log_and_its_damaged_copies_identical(tmp_path: Path) -> None:
    flight = simulate_flight("rotating", 45.0, hover_s=4.0, seed=3)
    (written,) = export_flight(flight, tmp_path, format="dataflash", vehicles=["quad1"]).logs
    log = assert_engines_agree(written.path)
    assert log is not None and "battery[0]" in log.streams
    out = tmp_path / "damaged"
    out.mkdir()
    data = written.path.read_bytes()
    for p in damaged_copies(written.path, out, data_start=_first_data_record(data)):
        assert_engines_agree(p)


def test_garbage_between_records_is_skipped_the_same_way(real_logs: Path, tmp_path: Path) -> None:
    data = (real_logs / "dataflash/log171.bin").read_bytes()
    mid = data.find(b"\xa3\x95", len(data) // 2)
    p = tmp_path / "garbage.bin"
    p.write_bytes(data[:mid] + b"\x00\x17garbage\xa3" * 9 + data[mid:])
    log = assert_engines_agree(p)
    assert log is not None
    assert any("bytes between records were not valid" in w for w in log.warnings)


def test_undefined_record_type_falls_back_and_says_so(
    real_logs: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    data = bytearray((real_logs / "dataflash/log171.bin").read_bytes())
    mid = data.find(b"\xa3\x95", len(data) // 2)
    data[mid + 2] = 0xFE  # a type no FMT defines
    p = tmp_path / "undefined.bin"
    p.write_bytes(bytes(data))
    with caplog.at_level("DEBUG", logger="rotequil_logs.ingest.fast.dataflash"):
        assert read_fast(bytes(data)) is None
        assert_engines_agree(p)
    assert any("undefined type 254" in r.getMessage() for r in caplog.records)
    assert open_log(p, engine="fast").streams


def test_a_format_pymavlink_rejects_falls_back_with_stdout_clean(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    data = bytearray((REPO / SAMPLES[0]).read_bytes())
    fmt_bat = data.find(b"BAT\x00", 0)  # the name field of BAT's FMT record
    assert fmt_bat > 0 and data[fmt_bat - 5 : fmt_bat - 2] == b"\xa3\x95\x80"
    data[fmt_bat + 4] = ord("?")  # first format character: one pymavlink does not know
    p = tmp_path / "badfmt.bin"
    p.write_bytes(bytes(data))
    assert read_fast(bytes(data)) is None
    assert_engines_agree(p)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def _walk_byte_by_byte(data: bytes, lens: list[int]) -> tuple[list[int], int | None]:
    """Record starts by the rule pymavlink's DFReader follows, one record at a time: from byte 0, the
    next ``A3 95 <type>`` is a record of its type's Length; and the first type met without a Length."""
    starts: list[int] = []
    pos = 0
    while True:
        p = data.find(b"\xa3\x95", pos)
        if p < 0 or p + 2 >= len(data):
            return starts, None
        length = lens[data[p + 2]]
        if length == 0:
            return starts, data[p + 2]
        if p + length > len(data):
            return starts, None
        starts.append(p)
        pos = p + length


_PIECE = st.one_of(
    st.tuples(st.sampled_from([1, 2, 3, 200]), st.binary(max_size=40)),  # a record of a type, its payload
    st.tuples(st.just(-1), st.binary(max_size=12)),  # bytes between records
    st.tuples(st.just(-1), st.sampled_from([b"\xa3\x95", b"\xa3\x95\x01", b"\xa3\x95\x07", b"\xa3"])),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(_PIECE, max_size=60), st.integers(min_value=0, max_value=8))
def test_record_chain_is_the_byte_by_byte_walk(pieces: list[tuple[int, bytes]], cut: int) -> None:
    lens = [0] * 256
    lens[1], lens[2], lens[3], lens[200] = 3, 7, 20, 41  # type 7 has no Length: undefined
    buf = bytearray()
    for t, payload in pieces:
        if t < 0:
            buf += payload
        else:  # a record of exactly its Length, its payload random (false A3 95 pairs included)
            buf += bytes([0xA3, 0x95, t]) + (payload + bytes(lens[t]))[: lens[t] - 3]
    data = bytes(buf[: max(len(buf) - cut, 0)])
    starts, undefined = _walk_byte_by_byte(data, lens)
    u8 = np.frombuffer(data, dtype=np.uint8)
    cand = _candidates(u8)
    if cand.size == 0:
        assert starts == [] and undefined is None
        return
    ctype = u8[cand + 2]
    clen = np.asarray(lens, dtype=np.int64)[ctype]
    if undefined is not None:
        with pytest.raises(_FallbackError, match=f"undefined type {undefined} "):
            _chain(cand, ctype, clen, len(data))
    else:
        assert cand[_chain(cand, ctype, clen, len(data))].tolist() == starts


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3), st.booleans()), min_size=1, max_size=80))
def test_inherited_times_are_those_of_the_last_record_with_its_own(records: list[tuple[int, bool]]) -> None:
    rtype = np.asarray([t for t, _ in records], dtype=np.uint8)
    has_own = np.asarray([ok for _, ok in records])
    times = np.arange(len(records), dtype=np.float64) * 10.0 + 5.0
    # expected: a plain walk in file order, the last own time carried forward (NaN before any)
    expected, last = [], np.nan
    for k in range(len(records)):
        if has_own[k]:
            last = times[k]
        expected.append(last)
    sels = {t: np.flatnonzero(rtype == t) for t in np.unique(rtype).tolist()}
    own_t = {t: np.where(has_own[s], times[s], -1.0) for t, s in sels.items()}  # -1: a damaged own time
    got = _inherit_times(rtype, sels, own_t, {t: has_own[s] for t, s in sels.items()})
    for t, s in sels.items():
        np.testing.assert_array_equal(got[t], np.asarray(expected)[s])


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 16383, 16384, 16385, 40000])
@pytest.mark.parametrize("scale", [math.pi / 180.0, 1.0])
def test_chunked_quaternion_from_euler_is_the_formula_bit_for_bit(n: int, scale: float) -> None:
    rng = np.random.default_rng(n)
    special = np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 1e300, -5e-324, 180.0, -90.0])
    angles = []
    for k in range(3):
        a = rng.integers(-18000, 18000, n) * 0.01 if k == 0 else rng.normal(0.0, 200.0, n)
        if n:
            a[rng.integers(0, n, max(1, n // 7))] = rng.choice(special, max(1, n // 7))
        angles.append(a)
    with np.errstate(invalid="ignore"):
        ref = euler_zyx_to_quat(*(a * scale for a in angles))  # the formula, on whole arrays
        got = quat_columns_from_euler(*angles, scale=scale)
    for i in range(4):
        assert got[i].flags.c_contiguous
        np.testing.assert_array_equal(_bits(got[i]), _bits(ref[..., i]))


_TIMES = st.lists(
    st.one_of(st.integers(0, 6).map(float), st.just(math.nan), st.just(math.inf)), max_size=30
).map(lambda v: np.asarray(v, dtype=np.float64))


@settings(max_examples=300, deadline=None)
@given(_TIMES, st.booleans())
def test_kept_records_are_the_finite_ordered_ones(t_us: np.ndarray, sort: bool) -> None:
    if sort:
        t_us = np.sort(t_us)  # the common case the shortcut takes (NaN sorts last)
    finite = np.isfinite(t_us)
    expected = finite.copy()
    order = ordered_mask(t_us[finite])  # the rule itself, on the finite times
    expected[np.flatnonzero(finite)[~order]] = False
    backwards: dict[str, int] = {}
    np.testing.assert_array_equal(kept_records("T", t_us, backwards), expected)
    assert backwards == ({"T": int((~order).sum())} if not order.all() else {})
    finite_t = t_us[finite]
    np.testing.assert_array_equal(_in_order(finite_t), finite_t[ordered_mask(finite_t)])


@pytest.mark.parametrize(
    "instances", [[2.0] * 5, [0.0, -0.0, 0.0], [1.0, 1.0, 3.0, 1.0], [np.nan, 1.0], [1.0, np.nan]]
)
def test_one_instance_table_is_the_split(instances: list[float]) -> None:
    fmt = type("Fmt", (), {"columns": ["TimeUS", "Inst", "Volt"], "instance_field": "Inst"})()
    td = _TypeData(name="BAT", fmt=fmt, time_col=0, time_scale=1)
    inst = np.asarray(instances)
    t_s = np.arange(inst.size, dtype=np.float64)
    fields = {"Inst": inst, "Volt": t_s * 2.0 + 11.0}
    got = type_tables(td, t_s, fields, {}, ())
    want = split_instances("BAT", t_s, fields, inst, type="BAT")
    assert [(t.name, t.instance, t.type) for t in got] == [(t.name, t.instance, t.type) for t in want]
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a.t_s, b.t_s)
        assert list(a.fields) == list(b.fields)
        for k in a.fields:
            np.testing.assert_array_equal(a.fields[k], b.fields[k])


@pytest.mark.parametrize("n", [0, 2, 3, 4, (1 << 18) + 1, (1 << 18) + 2, (1 << 18) + 3, (1 << 19) + 5])
def test_header_candidates_across_search_pieces(n: int) -> None:
    u8 = np.random.default_rng(n).choice(np.array([0xA3, 0x95, 0x00], dtype=np.uint8), n)
    pairs = np.flatnonzero((u8[:-1] == 0xA3) & (u8[1:] == 0x95)) if n > 1 else np.zeros(0, dtype=np.int64)
    expected = pairs[pairs + 2 < n]  # a type byte follows
    assert _candidates(u8).tolist() == expected.tolist()
