"""Gathers of fixed-layout records at arbitrary byte offsets of a file held in memory."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["gather"]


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
    """
    dt = np.dtype(dtype)
    count = max(u8.size - dt.itemsize + 1, 0)
    # opaque records copy as plain bytes (a structured dtype would be copied field by field)
    raw = dt if dt.fields is None and dt.itemsize <= 8 else np.dtype(f"V{dt.itemsize}")
    every = np.ndarray((count,), dtype=raw, buffer=u8, offset=0, strides=(1,))
    out: np.ndarray[Any, Any] = every[offsets]
    return out if raw is dt else out.view(dt)
