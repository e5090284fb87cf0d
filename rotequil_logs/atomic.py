"""Atomic file writes: a temporary file in the target's folder, then ``os.replace``.

Every output rotequil-logs writes (records, pages, logs it simulates) goes
through here, so a crash never leaves a half-written file under the final name.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from os import PathLike
from pathlib import Path
from typing import IO

from .errors import StoreError

__all__ = ["atomic_file", "default_file_mode", "write_bytes_atomic", "write_text_atomic"]


def default_file_mode() -> int:
    """Permission bits a new file gets here (0666 minus the umask)."""
    return _umask_mode()


def _umask_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextmanager
def atomic_file(path: str | PathLike[str], *, make_parents: bool = True) -> Iterator[IO[bytes]]:
    """Open a temporary binary file that replaces ``path`` when the block ends without error.

    Parameters
    ----------
    path : path-like
        Final file name.
    make_parents : bool
        Create missing parent folders (else a missing folder is an error).

    Raises
    ------
    StoreError
        The folder is missing (with ``make_parents=False``) or the file cannot be written.
    """
    target = Path(path)
    folder = target.parent
    try:
        if make_parents:
            folder.mkdir(parents=True, exist_ok=True)
        elif not folder.is_dir():
            raise StoreError(
                f"cannot write {target}: folder {folder} does not exist; create it or choose another path."
            )
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as err:
        raise StoreError(f"cannot write {target}: {err.strerror or err}.") from err
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _umask_mode())  # mkstemp creates 0600; outputs are meant to be shared
        os.replace(tmp, target)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise StoreError(f"cannot write {target}: {err.strerror or err}.") from err
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: str | PathLike[str], data: bytes, *, make_parents: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_file(path, make_parents=make_parents) as fh:
        fh.write(data)
    return Path(path)


def write_text_atomic(path: str | PathLike[str], text: str, *, make_parents: bool = True) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically and return the path."""
    return write_bytes_atomic(path, text.encode("utf-8"), make_parents=make_parents)
