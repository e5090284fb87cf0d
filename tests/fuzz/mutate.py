"""Seeded mutations of log and CSV bytes: bit flips, interesting bytes, truncations, splices,
duplicated and removed records and lying length fields.

Records are found per format (ULog messages, DataFlash records, tlog records,
MCAP records, CSV lines); where a format is not recognised, fixed-size spans
stand in for records.
"""

from __future__ import annotations

import random
import struct
from collections.abc import Callable

#: Byte values that often reach edge cases.
INTERESTING = (0x00, 0x01, 0x7F, 0x80, 0xFF, 0xFE, 0xFD, 0x3A, 0x3B, 0x0A, 0x5B)


def records(data: bytes, fmt: str) -> list[tuple[int, int]]:
    """(start, end) of the records of ``data`` as far as they frame cleanly, plus where length fields sit."""
    out: list[tuple[int, int]] = []
    if fmt == "ulog":
        pos = 16
        while pos + 3 <= len(data):
            (size,) = struct.unpack_from("<H", data, pos)
            if pos + 3 + size > len(data):
                break
            out.append((pos, pos + 3 + size))
            pos += 3 + size
    elif fmt == "mcap":
        pos = 8
        while pos + 9 <= len(data):
            (length,) = struct.unpack_from("<Q", data, pos + 1)
            if pos + 9 + length > len(data):
                break
            out.append((pos, pos + 9 + length))
            pos += 9 + length
    elif fmt == "tlog":
        pos = 0
        while pos + 10 <= len(data):
            marker, plen = data[pos + 8], data[pos + 9]
            n = 8 + (plen + 8 if marker == 0xFE else plen + 12 if marker == 0xFD else 0)
            if n == 8 or pos + n > len(data):
                break
            out.append((pos, pos + n))
            pos += n
    elif fmt == "dataflash":
        starts: list[int] = []
        pos = data.find(b"\xa3\x95")
        while pos >= 0 and len(starts) < 200_000:
            starts.append(pos)
            pos = data.find(b"\xa3\x95", pos + 3)
        out = list(zip(starts, [*starts[1:], len(data)], strict=True))
    elif fmt == "csv":
        pos = 0
        for line in data.splitlines(keepends=True):
            out.append((pos, pos + len(line)))
            pos += len(line)
    if len(out) < 4:
        step = max(16, len(data) // 64)
        out = [(k, min(k + step, len(data))) for k in range(0, len(data), step)]
    return out


def _lie(data: bytearray, rng: random.Random, fmt: str, recs: list[tuple[int, int]]) -> str:
    start, _ = rng.choice(recs)
    if fmt == "ulog" and start + 2 <= len(data):
        data[start : start + 2] = struct.pack("<H", rng.choice((0, 1, 0xFFFF, rng.randrange(1 << 16))))
        return f"ulog size@{start}"
    if fmt == "mcap" and start + 9 <= len(data):
        data[start + 1 : start + 9] = struct.pack(
            "<Q", rng.choice((0, 1 << 63, (1 << 64) - 1, rng.randrange(1 << 32)))
        )
        return f"mcap length@{start}"
    if fmt == "tlog" and start + 10 <= len(data):
        data[start + 9] = rng.randrange(256)
        return f"tlog payload length@{start}"
    if fmt == "dataflash":
        fmt_at = bytes(data).find(b"\xa3\x95\x80", rng.randrange(max(1, len(data))))
        if fmt_at >= 0 and fmt_at + 5 <= len(data):
            data[fmt_at + 4] = rng.choice((0, 1, 2, 255, rng.randrange(256)))
            return f"FMT Length@{fmt_at}"
    # any format: a 16-, 32- or 64-bit little-endian count somewhere in a record
    width = rng.choice((2, 4, 8))
    pos = min(start + rng.randrange(8), max(0, len(data) - width))
    data[pos : pos + width] = rng.choice((b"\xff" * width, b"\x00" * width, b"\x7f" + b"\xff" * (width - 1)))
    return f"count{width * 8}@{pos}"


def mutate(data: bytes, fmt: str, rng: random.Random, *, splice_from: bytes = b"") -> tuple[bytes, str]:
    """One to three mutations of ``data``; returns the mutant and what was done."""
    buf = bytearray(data)
    done: list[str] = []
    recs = records(data, fmt)
    ops: list[Callable[[], str]] = []

    def bitflip() -> str:
        k = rng.randrange(1, 9)
        for _ in range(k):
            if buf:
                i = rng.randrange(len(buf))
                buf[i] ^= 1 << rng.randrange(8)
        return f"flip{k}"

    def interesting() -> str:
        if not buf:
            return "noop"
        i = rng.randrange(len(buf))
        buf[i] = rng.choice(INTERESTING)
        return f"byte@{i}"

    def truncate() -> str:
        n = rng.randrange(len(buf) + 1)
        del buf[n:]
        return f"cut@{n}"

    def splice() -> str:
        other = splice_from or bytes(buf)
        if not other or not buf:
            return "noop"
        a = rng.randrange(len(other))
        chunk = other[a : a + rng.randrange(1, 4096)]
        at = rng.randrange(len(buf))
        buf[at : at + (len(chunk) if rng.random() < 0.5 else 0)] = chunk
        return f"splice@{at}"

    def duplicate() -> str:
        s, e = rng.choice(recs)
        s, e = min(s, len(buf)), min(e, len(buf))
        one = bytes(buf[s:e])
        # many copies of a small record (a lying count); a large one (a whole chunk) once or twice,
        # so a mutant stays near its seed's size and a case tests robustness, not throughput
        chunk = one * (rng.choice((1, 2, 50)) if len(one) <= 2048 else rng.choice((1, 2)))
        buf[e:e] = chunk
        return f"dup@{s}"

    def remove() -> str:
        s, e = rng.choice(recs)
        del buf[s:e]
        return f"del@{s}"

    def lie() -> str:
        return _lie(buf, rng, fmt, recs)

    ops = [bitflip, interesting, truncate, splice, duplicate, remove, lie, lie]
    for _ in range(rng.choice((1, 1, 2, 3))):
        done.append(rng.choice(ops)())
    return bytes(buf), "+".join(done)
