"""The one small interface every format adapter implements.

An adapter is a class with a ``name``, the file ``suffixes`` it usually has, a
``sniff`` that recognises its magic bytes and a ``read`` that returns a
:class:`~rotequil_logs.streams.FlightLog`. Nothing of the format's library
(pyulog, pymavlink, mcap, rosbags) is visible past ``read``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Collection
from pathlib import Path
from typing import ClassVar, Protocol, runtime_checkable

from ..streams import FlightLog

__all__ = ["HEAD_BYTES", "Reader", "file_sha256"]

#: How many leading bytes ``sniff`` sees.
HEAD_BYTES = 64


@runtime_checkable
class Reader(Protocol):
    """A log-format adapter.

    Attributes
    ----------
    name : str
        Format name used in outputs and ``--format`` (``ulog``...).
    suffixes : tuple of str
        Lower-case file suffixes the format usually has (``.ulg``).
    description : str
        Human name of the format.
    """

    name: ClassVar[str]
    suffixes: ClassVar[tuple[str, ...]]
    description: ClassVar[str]

    def sniff(self, path: Path, head: bytes) -> bool:
        """True when ``head`` (the first :data:`HEAD_BYTES` bytes; empty for a directory) is this format."""
        ...

    def read(
        self,
        path: Path,
        *,
        streams: Collection[str] | None = None,
        vehicle: str | None = None,
    ) -> FlightLog:
        """Read ``path`` into canonical streams.

        Parameters
        ----------
        path : pathlib.Path
            The log file (or bag directory). Opened read-only.
        streams : collection of str, optional
            Canonical stream kinds to read (``{"battery", "attitude"}``); all if None.
        vehicle : str, optional
            For logs holding several vehicles or bodies: which one.

        Raises
        ------
        CorruptLogError
            The file cannot be read at all.
        """
        ...


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes, or of a directory's files (names and bytes, in name order)."""
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        if path.is_dir():
            h.update(f.relative_to(path).as_posix().encode() + b"\0")
        with f.open("rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()
