"""The compiled inner loops (``csrc/_rotequil_speedups.c``) against their numpy versions and typed-out rules.

Each function of the module is checked on inputs the test builds (random
message streams, random buffers and offsets) against the numpy version the
fast path runs without it, and against the rule written out here in plain
Python; the ULog walk also on the data sections of the real logs. Bad
arguments raise ``ValueError``/``IndexError``, never read out of bounds.
"""

from __future__ import annotations

import itertools
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rotequil_logs.ingest.fast._compiled as compiled_mod
from rotequil_logs.ingest.fast import ulog as fast_ulog
from tests.conftest import compiled_module

from .test_fast_ulog import REAL, _data_start

_MAX_BOOT_US = 100 * 365 * 86_400 * 10**6
_TYPES = b"DDDDDDILMPQACOSxB"  # mostly data messages; 'x' and 'B' are types the walk stops at


@pytest.fixture
def c() -> Any:
    return compiled_module()


def _messages(draw: Any) -> tuple[bytes, np.ndarray]:
    """A random stream of ULog messages, and a size table marking some of the sizes used."""
    sizes = draw(st.lists(st.integers(2, 40), min_size=1, max_size=6, unique=True))
    body = bytearray()
    for _ in range(draw(st.integers(0, 60))):
        t = draw(st.sampled_from(_TYPES))
        size = draw(st.sampled_from(sizes)) if t == ord("D") else draw(st.integers(0, 30))
        payload = draw(st.binary(min_size=size, max_size=size))
        body += struct.pack("<HB", size, t) + payload
    size_ok = np.zeros(1 << 16, dtype=bool)
    for s in sizes[: max(1, len(sizes) - draw(st.integers(0, 1)))]:  # sometimes one size is not a format's
        size_ok[s] = True
    return bytes(body), size_ok


@st.composite
def streams(draw: Any) -> tuple[bytes, np.ndarray, int, int]:
    body, size_ok = _messages(draw)
    junk = draw(st.binary(max_size=8))  # a cut message or garbage at the end
    data = body + junk
    start = draw(st.integers(0, 3))
    limit = draw(st.integers(0, len(data)))
    return data, size_ok, start, limit


def _walk_by_rule(
    data: bytes, size_ok: np.ndarray, start: int, limit: int
) -> tuple[list[int], list[int], int, int]:
    """The walk, typed out: one header after the other (returns dpos, opos, anomaly or -1, stop)."""
    dpos, opos, pos, anomaly = [], [], start, -1
    while pos + 3 <= len(data):
        size = data[pos] | (data[pos + 1] << 8)
        t = data[pos + 2]
        if pos + 3 + size > limit:
            break
        if t == ord("D"):
            if not size_ok[size]:
                anomaly = pos
                break
            dpos.append(pos)
        elif t in b"IMPQALCOS":
            opos.append(pos)
        else:
            anomaly = pos
            break
        pos += 3 + size
    return dpos, opos, anomaly, pos


@settings(max_examples=300, deadline=None)
@given(streams())
def test_walk_is_the_rule_and_the_numpy_walk(case: tuple[bytes, np.ndarray, int, int]) -> None:
    c = compiled_module()
    data, size_ok, start, limit = case
    u8 = np.frombuffer(data, dtype=np.uint8)
    dpos, opos, anomaly, stop = _walk_by_rule(data, size_ok, start, limit)
    ref = fast_ulog._walk_numpy(data, u8, start, limit, size_ok)
    assert ref.dpos.tolist() == dpos and list(ref.opos) == opos
    assert (ref.anomaly if ref.anomaly is not None else -1, ref.stop) == (anomaly, stop)
    saved = compiled_mod.speedups
    try:
        compiled_mod.speedups = c
        got = fast_ulog._walk(data, u8, start, limit, size_ok)
    finally:
        compiled_mod.speedups = saved
    assert got.dpos.tolist() == dpos and got.opos.tolist() == opos
    assert (got.anomaly if got.anomaly is not None else -1, got.stop) == (anomaly, stop)
    assert got.sizes is not None and got.ids is not None and got.first8 is not None
    assert got.sizes.tolist() == [data[p] | (data[p + 1] << 8) for p in dpos]
    assert got.ids.tolist() == [data[p + 3] | (data[p + 4] << 8) for p in dpos]
    first8 = [struct.unpack_from("<Q", data, p + 5)[0] if p + 13 <= len(data) else 0 for p in dpos]
    assert got.first8.tolist() == first8


@pytest.mark.real_logs
@pytest.mark.parametrize("rel", REAL)
def test_walk_of_real_data_sections(rel: str, real_logs: Path, c: Any) -> None:
    data = (real_logs / rel).read_bytes()
    u8 = np.frombuffer(data, dtype=np.uint8)
    size_ok = np.zeros(1 << 16, dtype=bool)
    size_ok[2:] = True  # every size: the walk goes as far as the message types let it
    start = _data_start(data)
    dpos, opos, anomaly, stop = _walk_by_rule(data, size_ok, start, len(data))
    assert len(dpos) > 1000  # a real data section, walked far
    ref = fast_ulog._walk_numpy(data, u8, start, len(data), size_ok)
    assert ref.dpos.tolist() == dpos and (ref.anomaly, ref.stop) == (None if anomaly < 0 else anomaly, stop)
    n = len(data)
    out = [np.empty(n // 3 + 1, dtype=t) for t in (np.int64, np.uint16, np.uint16, np.uint64, np.int64)]
    nd, no, got_anomaly, got_stop = c.ulog_walk(data, start, n, size_ok, fast_ulog._RARE_TABLE, *out)
    assert out[0][:nd].tolist() == dpos and out[4][:no].tolist() == opos
    assert (got_anomaly, got_stop) == (anomaly, stop)


@settings(max_examples=200, deadline=None)
@given(
    st.binary(min_size=0, max_size=400),
    st.integers(1, 40),
    st.lists(st.integers(0, 400), max_size=30),
)
def test_take_copies_exactly_the_records(data: bytes, itemsize: int, offsets: list[int]) -> None:
    c = compiled_module()
    at = np.array(offsets, dtype=np.int64)
    out = np.zeros(len(offsets) * itemsize, dtype=np.uint8)
    if any(o + itemsize > len(data) for o in offsets):
        with pytest.raises(IndexError):
            c.take(data, at, itemsize, out)
        assert not out.any()  # nothing copied before the check
        return
    c.take(data, at, itemsize, out)
    assert out.tobytes() == b"".join(data[o : o + itemsize] for o in offsets)


def test_take_refuses_bad_arguments(c: Any) -> None:
    data = bytes(range(64))
    with pytest.raises(IndexError):
        c.take(data, np.array([-1], dtype=np.int64), 4, np.zeros(4, dtype=np.uint8))
    with pytest.raises(ValueError, match="too small"):
        c.take(data, np.array([0, 4], dtype=np.int64), 4, np.zeros(7, dtype=np.uint8))
    with pytest.raises(ValueError, match="8 bytes"):
        c.take(data, np.array([0], dtype=np.int32), 4, np.zeros(4, dtype=np.uint8))
    with pytest.raises(ValueError, match="writable"):
        c.take(data, np.array([0], dtype=np.int64), 4, b"\0" * 4)
    with pytest.raises(ValueError, match="positive"):
        c.take(data, np.array([0], dtype=np.int64), 0, np.zeros(4, dtype=np.uint8))


def test_gather_and_growing_give_numpys_records(kernel: str) -> None:
    from rotequil_logs.ingest.fast._gather import Growing, gather

    rng = np.random.default_rng(7)
    u8 = np.frombuffer(rng.bytes(5000), dtype=np.uint8)
    dt = np.dtype([("timestamp", "<u8"), ("x", "<f4"), ("flags", "u1", (3,))])
    offsets = rng.integers(0, u8.size - dt.itemsize, 300)
    expected = np.frombuffer(b"".join(u8[o : o + dt.itemsize].tobytes() for o in offsets), dtype=dt)
    assert gather(u8, dt, offsets).tobytes() == expected.tobytes()
    assert gather(u8, "<u2", offsets).tolist() == [int(u8[o]) | (int(u8[o + 1]) << 8) for o in offsets]
    grow = Growing(dt, 7)  # grows several times
    for lo in range(0, 300, 45):
        grow.gather(u8, offsets[lo : lo + 45])
    assert len(grow) == 300 and grow.view().tobytes() == expected.tobytes()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 70_000)), max_size=80))
def test_group_ids_is_a_stable_sort_with_size_ranges(rows: list[tuple[int, int]]) -> None:
    c = compiled_module()
    ids = np.array([r[0] * 9000 for r in rows], dtype=np.uint16)  # a few ids, spread over the range
    sizes = np.array([r[1] % 65536 for r in rows], dtype=np.uint16)
    order = np.empty(ids.size, dtype=np.int64)
    got = c.group_ids(ids, sizes, order)
    expected = []
    start = 0
    for k in sorted(set(ids.tolist())):
        members = [i for i in range(ids.size) if ids[i] == k]
        assert order[start : start + len(members)].tolist() == members  # file order within an id
        expected.append((k, start, start + len(members), min(sizes[members]), max(sizes[members])))
        start += len(members)
    assert got == expected
    saved = compiled_mod.speedups
    try:  # the fast path's grouping gives the same, compiled or in numpy
        compiled_mod.speedups = None
        ref = fast_ulog._group(ids, sizes)
        compiled_mod.speedups = c
        fast = fast_ulog._group(ids, sizes)
    finally:
        compiled_mod.speedups = saved
    assert ref[0].tolist() == fast[0].tolist() == order.tolist()
    assert ref[1] == fast[1] and ref[2] == fast[2]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.one_of(st.integers(0, 20), st.integers(_MAX_BOOT_US - 2, 2**64 - 1)), max_size=40),
    st.randoms(use_true_random=False),
    st.booleans(),
)
def test_time_stats_is_the_rule(values: list[int], rnd: Any, every: bool) -> None:
    c = compiled_module()
    ts = np.array(values, dtype=np.uint64)
    sel = (
        list(range(len(values)))
        if every
        else sorted(rnd.sample(range(len(values)), rnd.randint(0, len(values))))
    )
    (got,) = c.time_stats_spans(ts, np.array(sel, dtype=np.int64), [(0, len(sel))], _MAX_BOOT_US)
    assert got == _stats_by_rule([values[i] for i in sel])


def _stats_by_rule(picked: list[int]) -> tuple[int, int, int, int, int, int, bool]:
    """What is kept of a topic's timestamps, typed out: absurd count, sane count, range, ends, order."""
    sane = [v for v in picked if v != 0 and v <= _MAX_BOOT_US]
    return (
        sum(v > _MAX_BOOT_US for v in picked),
        len(sane),
        min(sane, default=0),
        max(sane, default=0),
        sane[0] if sane else 0,
        sane[-1] if sane else 0,
        all(b >= a for a, b in itertools.pairwise(sane)),
    )


def test_time_summary_compiled_and_numpy_agree(c: Any) -> None:
    rng = np.random.default_rng(3)
    ts = rng.integers(1, 10**7, 5000).astype(np.uint64)
    ts[rng.integers(0, 5000, 40)] = 0
    ts[rng.integers(0, 5000, 10)] = np.uint64(2**63)
    ts[:2500].sort()
    summaries = []
    for module in (c, None):
        saved = compiled_mod.speedups
        try:
            compiled_mod.speedups = module
            sm = fast_ulog.TimeSummary("t", 0)
            every = np.arange(5000, dtype=np.int64)
            for lo in range(0, 5000, 700):  # chunk after chunk, as the fast path adds them
                fast_ulog.TimeSummary.add_spans(ts, every, [(sm, lo, min(lo + 700, 5000))])
        finally:
            compiled_mod.speedups = saved
        summaries.append((sm.count, sm.n_absurd, sm.n_sane, sm.first, sm.last, sm.ordered))
    assert summaries[0] == summaries[1]
    assert summaries[0][5] is False  # the unsorted half


def test_walk_refuses_bad_buffers(c: Any) -> None:
    data = b"\x02\x00D\x01\x00" * 4
    ok = np.ones(1 << 16, dtype=bool)
    out = [np.empty(8, dtype=t) for t in (np.int64, np.uint16, np.uint16, np.uint64, np.int64)]
    assert c.ulog_walk(data, 0, len(data), ok, fast_ulog._RARE_TABLE, *out)[:2] == (4, 0)
    with pytest.raises(ValueError, match="65536"):
        c.ulog_walk(data, 0, len(data), ok[:100], fast_ulog._RARE_TABLE, *out)
    small = [np.empty(2, dtype=t) for t in (np.int64, np.uint16, np.uint16, np.uint64, np.int64)]
    with pytest.raises(ValueError, match="too small"):
        c.ulog_walk(data, 0, len(data), ok, fast_ulog._RARE_TABLE, *small)
    with pytest.raises(ValueError, match="negative"):
        c.ulog_walk(data, -1, len(data), ok, fast_ulog._RARE_TABLE, *out)


def test_walk_reads_nothing_beyond_a_short_last_message(c: Any) -> None:
    # a data message of 0 or 1 bytes at the very end (a size table marking those sizes): no id or
    # timestamp is read past the file's last byte, they read as 0
    ok = np.ones(1 << 16, dtype=bool)
    for data in (b"\x00\x00D", b"\x01\x00D\x07"):
        out = [np.full(4, 99, dtype=t) for t in (np.int64, np.uint16, np.uint16, np.uint64, np.int64)]
        assert c.ulog_walk(data, 0, len(data), ok, fast_ulog._RARE_TABLE, *out) == (1, 0, -1, len(data))
        assert (out[0][0], out[1][0], out[2][0], out[3][0]) == (0, len(data) - 3, 0, 0)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(st.booleans(), st.integers(0, 50)), max_size=40),
    st.integers(0, 60),
)
def test_last_timestamp_before_each_rare_message(stream: list[tuple[bool, int]], last0: int) -> None:
    # pyulog's rule, typed out: a rare message sees the largest timestamp of the data messages before
    # it, or the last timestamp of the chunks before (last0)
    d_at = [i for i, (is_data, _) in enumerate(stream) if is_data]
    ts = [t for is_data, t in stream if is_data]
    rare = [i for i, (is_data, _) in enumerate(stream) if not is_data]
    expected = [max([last0, *(t for p, t in zip(d_at, ts, strict=True) if p < o)]) for o in rare]
    got = fast_ulog._lasts_before(
        np.array(d_at, dtype=np.int64), np.array(ts, dtype=np.uint64), last0, np.array(rare, dtype=np.int64)
    )
    assert got == expected


@st.composite
def tlog_bytes(draw: Any) -> bytes:
    """Random tlog records (stamp, MAVLink 1 or 2 packet, maybe signed), sometimes damaged or cut."""
    out = bytearray()
    for _ in range(draw(st.integers(0, 12))):
        v2 = draw(st.booleans())
        plen = draw(st.integers(0, 40))
        flags = draw(st.integers(0, 3)) if v2 else 0
        head = (
            bytes([0xFD, plen, flags]) + draw(st.binary(min_size=7, max_size=7))
            if v2
            else bytes([0xFE, plen]) + draw(st.binary(min_size=4, max_size=4))
        )
        sig = draw(st.binary(min_size=13, max_size=13)) if v2 and flags & 1 else b""
        out += (
            draw(st.binary(min_size=8, max_size=8))
            + head
            + draw(st.binary(min_size=plen + 2, max_size=plen + 2))
            + sig
        )
    if out and draw(st.booleans()):  # damage: a byte changed, or the end cut
        at = draw(st.integers(0, len(out) - 1))
        out[at] = draw(st.integers(0, 255))
        if draw(st.booleans()):
            del out[at:]
    return bytes(out)


def _chain_by_rule(data: bytes) -> list[int] | None:
    """The record chain, typed out: each record's length from its own header."""
    if len(data) < 16:
        return None
    pos, found = 0, []
    while pos != len(data):
        if pos + 18 > len(data) or data[pos + 8] not in (0xFE, 0xFD):
            return None
        v2 = data[pos + 8] == 0xFD
        found.append(pos)
        pos += 8 + (10 if v2 else 6) + data[pos + 9] + 2 + (13 if v2 and data[pos + 10] & 1 else 0)
        if pos > len(data):
            return None
    return found


@settings(max_examples=300, deadline=None)
@given(tlog_bytes())
def test_tlog_chain_is_the_rule_and_the_numpy_chain(data: bytes) -> None:
    from rotequil_logs.ingest.fast import tlog as fast_tlog

    c = compiled_module()
    b = np.frombuffer(data, dtype=np.uint8)
    expected = _chain_by_rule(data)
    ref = fast_tlog._chain_numpy(b)
    assert (None if ref is None else ref.tolist()) == expected
    out = np.empty(len(data) // 18 + 1, dtype=np.int64)
    k = c.tlog_chain(b, out)
    assert (None if k < 0 else out[:k].tolist()) == expected


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.binary(max_size=300), st.integers(0, 255)), max_size=12))
def test_x25_is_pymavlinks_crc(packets: list[tuple[bytes, int]]) -> None:
    from pymavlink.generator.mavcrc import x25crc

    c = compiled_module()
    data = b"".join(p for p, _ in packets)
    starts = np.cumsum([0] + [len(p) for p, _ in packets]).astype(np.int64)[:-1]
    lengths = np.array([len(p) for p, _ in packets], dtype=np.int64)
    extra = np.array([e for _, e in packets], dtype=np.uint8)
    out = np.empty(len(packets), dtype=np.uint16)
    c.x25(data, starts, lengths, extra, out)
    expected = []
    for p, e in packets:
        crc = x25crc(p)
        crc.accumulate(bytes([e]))
        expected.append(crc.crc)
    assert out.tolist() == expected
    if packets:
        with pytest.raises(IndexError):
            c.x25(data, starts, lengths + 1 + len(data), extra, out)


def test_time_stats_spans_is_the_rule_per_span(c: Any) -> None:
    rng = np.random.default_rng(5)
    ts = rng.integers(0, 30, 400).astype(np.uint64)
    ts[::37] = np.uint64(2**63)
    order = rng.permutation(400).astype(np.int64)
    spans = [(0, 0), (0, 50), (50, 51), (51, 300), (300, 400)]
    assert c.time_stats_spans(ts, order, spans, _MAX_BOOT_US) == [
        _stats_by_rule([int(v) for v in ts[order[a:b]]]) for a, b in spans
    ]
    with pytest.raises(IndexError):
        c.time_stats_spans(ts, order, [(300, 401)], _MAX_BOOT_US)
    # the fast path's batched summaries give what the numpy summaries give
    results = []
    for module in (c, None):
        saved = compiled_mod.speedups
        try:
            compiled_mod.speedups = module
            sums = [fast_ulog.TimeSummary(f"t{k}", 0) for k in range(len(spans))]
            fast_ulog.TimeSummary.add_spans(
                ts, order, [(sm, a, b) for sm, (a, b) in zip(sums, spans, strict=True)]
            )
        finally:
            compiled_mod.speedups = saved
        results.append([(s.count, s.n_absurd, s.n_sane, s.first, s.last, s.ordered) for s in sums])
    assert results[0] == results[1]
