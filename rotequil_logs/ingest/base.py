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
from typing import Any, ClassVar, Protocol, runtime_checkable

from ..streams import FlightLog

__all__ = [
    "HEAD_BYTES",
    "Reader",
    "check_regular_file",
    "describe_error",
    "file_sha256",
    "non_decreasing",
    "one_line",
    "ordered_mask",
]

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


#: Longest detail quoted from a library's error message in one of ours.
DETAIL_CHARS = 160


def one_line(text: object, *, limit: int = DETAIL_CHARS) -> str:
    """A library's message (or any text from a file) made safe to quote inside one sentence.

    Only the first non-empty line is kept, control characters become ``\\xNN``
    escapes and the result is cut to ``limit`` characters, so a message never
    spans several lines (YAML parser context, a whole message definition) nor
    echoes raw bytes of a damaged file.

    Examples
    --------
    >>> one_line("while parsing a mapping\\n  in '<unicode string>', line 1")
    'while parsing a mapping'
    >>> one_line("bad \\x07 byte")
    'bad \\\\x07 byte'
    """
    s = str(text)
    lines = [ln.strip() for ln in s.splitlines() if ln.strip()]
    first = lines[0] if lines else s.strip()
    clean = "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in first)
    if len(clean) > limit:
        clean = clean[: limit - 1].rstrip() + "…"
    return clean


def describe_error(err: BaseException) -> str:
    """``TypeName: first line of the message`` of a library exception, for quoting (see :func:`one_line`)."""
    detail = one_line(err)
    return f"{type(err).__name__}: {detail}" if detail else type(err).__name__


def check_regular_file(path: Path, what: str = "log") -> None:
    """Refuse a path that exists but is not a regular file or directory (a FIFO, socket or device).

    Opening a FIFO blocks until a writer appears and a device can be endless,
    so these are refused before anything calls ``open()`` on them.

    Raises
    ------
    InputFileError
        The path is a FIFO, socket, character or block device.
    """
    import stat

    from ..errors import InputFileError

    try:
        mode = path.stat().st_mode
    except OSError:
        return  # missing or unreadable: the caller's own check says so
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return
    kind = (
        "a FIFO (named pipe)"
        if stat.S_ISFIFO(mode)
        else "a socket"
        if stat.S_ISSOCK(mode)
        else "a device"
        if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
        else "not a regular file"
    )
    raise InputFileError(f"{path}: is {kind}, not a {what} file; copy the {what} to a regular file first.")


def ordered_mask(t: object) -> Any:
    """Samples to keep so that ``t`` never decreases, dropping as few as the two simple rules allow.

    A damaged time stamp is either too late (kept samples must not be later
    than any sample after them) or too early (kept samples must not be
    earlier than any sample before them); whichever rule drops fewer samples
    wins, so one bad stamp costs one sample, not everything on one side of it.

    Examples
    --------
    >>> ordered_mask([1, 2, 99, 4, 5]).tolist()
    [True, True, False, True, True]
    >>> ordered_mask([10, 11, 0, 13, 14]).tolist()
    [True, True, False, True, True]
    """
    import numpy as np

    a = np.asarray(t)
    n = a.size
    if n < 2 or non_decreasing(a):  # the common case: nothing to drop, and both rules agree
        return np.ones(n, dtype=bool)
    # one running-extremum buffer serves both rules; the masks are written in place
    extreme = np.empty_like(a)
    np.minimum.accumulate(a[::-1], out=extreme[::-1])  # the smallest stamp at or after each sample
    too_late = np.ones(n, dtype=bool)
    np.less_equal(a[:-1], extreme[1:], out=too_late[:-1])
    np.maximum.accumulate(a, out=extreme)  # the largest stamp at or before each sample
    too_early = np.ones(n, dtype=bool)
    np.greater_equal(a[1:], extreme[:-1], out=too_early[1:])
    return too_late if np.count_nonzero(too_late) >= np.count_nonzero(too_early) else too_early


#: Samples per step of :func:`non_decreasing` (a small reused comparison buffer).
_CHECK_CHUNK = 1 << 16


def non_decreasing(a: Any) -> bool:
    """True when the 1-D array ``a`` never decreases (NaN among two or more samples makes it False), chunk by chunk.

    Then :func:`ordered_mask` keeps every sample; a reader may skip its masked copies.
    """
    import numpy as np

    n = a.size
    if n < 2:
        return True
    rows = min(_CHECK_CHUNK, n - 1)
    ok = np.empty(rows, dtype=bool)
    for start in range(0, n - 1, rows):
        stop = min(start + rows, n - 1)
        step = ok[: stop - start]
        np.greater_equal(a[start + 1 : stop + 1], a[start:stop], out=step)
        if not step.all():
            return False
    return True
