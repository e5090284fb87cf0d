"""Gathers of fixed-layout records at arbitrary byte offsets of a file held in memory."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from . import _compiled

__all__ = ["Growing", "byte_rows", "gather"]


def gather(u8: np.ndarray, dtype: npt.DTypeLike, offsets: np.ndarray) -> np.ndarray[Any, Any]:
    """The ``dtype`` record starting at each byte offset of ``u8``, as one new contiguous array.

    ``u8`` is viewed (no copy) as records of ``dtype`` starting at every byte
    (a stride of one byte, unaligned), and ``offsets`` picks the wanted ones:
    one vectorised copy of exactly the bytes asked for.

    Parameters
    ----------
    u8 : numpy.ndarray
        The file, as ``uint8``.
    dtype : dtype-like
        Layout of one record (little-endian, packed).
    offsets : numpy.ndarray
        Byte offsets of the records; each record must lie inside ``u8``.

    Notes
    -----
    Where the compiled loops are installed (:mod:`._compiled`) the records
    are copied by ``take`` (one ``memcpy`` each), else by numpy's fancy
    indexing of the one-byte-strided view: the same bytes either way.
    """
    dt = np.dtype(dtype)
    c = _compiled.speedups
    if c is not None and u8.flags.c_contiguous:
        records: np.ndarray[Any, Any] = np.empty(np.shape(offsets)[0], dtype=dt)
        c.take(u8, np.asarray(offsets, dtype=np.int64), dt.itemsize, records.view(np.uint8))
        return records
    count = max(u8.size - dt.itemsize + 1, 0)
    # opaque records copy as plain bytes (a structured dtype would be copied field by field)
    raw = dt if dt.fields is None and dt.itemsize <= 8 else np.dtype(f"V{dt.itemsize}")
    every = np.ndarray((count,), dtype=raw, buffer=u8, offset=0, strides=(1,))
    out: np.ndarray[Any, Any] = every[offsets]
    return out if raw is dt else out.view(dt)


def byte_rows(u8: np.ndarray, offsets: np.ndarray, width: int) -> np.ndarray[Any, Any]:
    """The ``width`` bytes at each byte offset of ``u8``, one row each: a new ``(len(offsets), width)`` uint8 array.

    :func:`gather` of ``width``-byte opaque records, seen as bytes.
    """
    out: np.ndarray[Any, Any] = (
        gather(u8, np.dtype((np.void, width)), offsets).view(np.uint8).reshape(-1, width)
    )
    return out


class Growing:
    """An array filled block by block at its end, without keeping the blocks (nor joining them).

    The capacity is a guess made by the caller and doubled when it runs
    out; :meth:`view` is the filled part. The unfilled rest of a large
    allocation is never written, so it takes address space but no memory.

    Parameters
    ----------
    dtype : dtype-like
        Record layout.
    capacity : int
        Records to make room for at first.
    """

    __slots__ = ("_arr", "_n")

    def __init__(self, dtype: npt.DTypeLike, capacity: int) -> None:
        self._arr: np.ndarray[Any, Any] = np.empty(max(int(capacity), 1), dtype=dtype)
        self._n = 0

    def _room(self, m: int) -> np.ndarray[Any, Any]:
        """The next ``m`` records' slots (growing the array if needed), not yet counted as filled."""
        n = self._n
        if n + m > self._arr.size:
            bigger = np.empty(max(2 * self._arr.size, n + m), dtype=self._arr.dtype)
            bigger[:n] = self._arr[:n]
            self._arr = bigger
        return self._arr[n : n + m]

    def append(self, block: np.ndarray) -> None:
        """Add the records of ``block`` (of this array's dtype) at the end."""
        self._room(block.size)[...] = block
        self._n += block.size

    def gather(self, u8: np.ndarray, offsets: np.ndarray) -> None:
        """Add the records at byte ``offsets`` of ``u8`` at the end (see :func:`gather`).

        With the compiled loops the records are copied straight into their
        slots; with numpy the gathered block is a temporary of one chunk's
        size (``np.take`` with ``out=`` would copy the whole one-byte-strided
        view first).
        """
        c = _compiled.speedups
        if c is None:
            self.append(gather(u8, self._arr.dtype, offsets))
            return
        m = int(np.shape(offsets)[0])
        room = self._room(m)
        c.take(u8, np.asarray(offsets, dtype=np.int64), self._arr.dtype.itemsize, room.view(np.uint8))
        self._n += m

    def view(self) -> np.ndarray[Any, Any]:
        """The records added so far (a view: no copy)."""
        return self._arr[: self._n]

    def __len__(self) -> int:
        return self._n
