"""Differential checks: the library engine and the fast engine must give identical logs.

Both engines of a reader read the same file; everything a later stage sees
must be equal: stream names, columns, ``t_s`` and values bit for bit (NaN
equal to NaN at the same place), labels, provenance, topics and their counts
and rates, duration, start time, parameters, messages and metadata. Warnings
are compared too: the fast path reports the same damage in the same words.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.errors import RotequilError
from rotequil_logs.ingest import open_log
from rotequil_logs.streams import FlightLog


def _same_array(a: np.ndarray, b: np.ndarray, where: str) -> None:
    assert a.dtype == b.dtype, f"{where}: dtype {a.dtype} != {b.dtype}"
    assert a.shape == b.shape, f"{where}: shape {a.shape} != {b.shape}"
    if a.dtype.kind == "f":
        # bit for bit, so that -0.0 / 0.0 and NaN payloads count too; NaN equal to NaN
        both_nan = np.isnan(a) & np.isnan(b)
        same = (a.view(np.uint8).reshape(a.size, -1) == b.view(np.uint8).reshape(b.size, -1)).all(axis=1)
        assert (same | both_nan.ravel()).all(), f"{where}: values differ"
    else:
        assert np.array_equal(a, b), f"{where}: values differ"


def assert_same_log(ref: FlightLog, fast: FlightLog) -> None:
    """Assert that two engines' reads of one file are identical for every later stage."""
    assert ref.format == fast.format
    assert ref.sha256 == fast.sha256
    assert ref.duration_s == fast.duration_s
    assert ref.start_utc == fast.start_utc
    assert ref.topics == fast.topics
    assert list(ref.streams) == list(fast.streams)
    for name, a in ref.streams.items():
        b = fast.streams[name]
        assert a.name == b.name
        assert a.provenance == b.provenance, name
        assert dict(a.labels) == dict(b.labels), name
        _same_array(np.asarray(a.t_s), np.asarray(b.t_s), f"{name}.t_s")
        assert list(a.columns) == list(b.columns), name
        for col in a.columns:
            _same_array(np.asarray(a.columns[col]), np.asarray(b.columns[col]), f"{name}.{col}")
    assert dict(ref.parameters) == dict(fast.parameters)
    assert ref.parameter_changes == fast.parameter_changes
    assert ref.messages == fast.messages
    assert dict(ref.metadata) == dict(fast.metadata)
    assert ref.warnings == fast.warnings
    assert ref.pose_source_note == fast.pose_source_note


def assert_engines_agree(path: Path) -> FlightLog | None:
    """Read ``path`` with both engines; both succeed identically or both fail with one message."""
    try:
        ref = open_log(path, engine="library")
    except RotequilError as err:
        failure = err
    else:
        fast = open_log(path, engine="fast")
        assert_same_log(ref, fast)
        return ref
    with pytest.raises(type(failure)) as info:
        open_log(path, engine="fast")
    assert str(info.value) == str(failure)
    return None


def damaged_copies(src: Path, out_dir: Path, *, data_start: int) -> Iterator[Path]:
    """Copies of ``src`` cut at several offsets and with one byte flipped in the data section."""
    data = src.read_bytes()
    n = len(data)
    cuts = sorted({data_start + 1, data_start + 97, n // 3, n // 2 + 7, n - 1, n - 13})
    for cut in cuts:
        if 0 < cut < n:
            p = out_dir / f"cut{cut}{src.suffix}"
            p.write_bytes(data[:cut])
            yield p
    for k, at in enumerate(sorted({data_start + 5, (data_start + n) // 2, n - 40, (3 * n) // 4 + 1})):
        if data_start <= at < n:
            buf = bytearray(data)
            buf[at] ^= 0xFF if k % 2 else 0x5A
            p = out_dir / f"flip{at}{src.suffix}"
            p.write_bytes(bytes(buf))
            yield p
    shutil.copyfile(src, out_dir / f"whole{src.suffix}")
