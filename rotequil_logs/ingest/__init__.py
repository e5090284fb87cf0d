"""Ingest: any supported log in, canonical streams out.

``open_log(path)`` sniffs the format (magic bytes first, then the suffix),
hands the file to that format's adapter and returns a
:class:`~rotequil_logs.streams.FlightLog`. Adapters are listed in
:data:`READERS`, imported only when used.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Collection
from os import PathLike
from pathlib import Path

from ..errors import ConfigError, InputFileError, UnknownFormatError
from ..streams import FlightLog
from .base import HEAD_BYTES, Reader, check_regular_file, file_sha256
from .engine import ENGINES, Engine, resolve_engine

__all__ = ["ENGINES", "READERS", "Engine", "Reader", "file_sha256", "get_reader", "guess_format", "open_log"]

#: Format name -> "module:Class" of its adapter, in sniffing order.
READERS: dict[str, str] = {
    "ulog": "rotequil_logs.ingest.ulog:ULogReader",
    "dataflash": "rotequil_logs.ingest.dataflash:DataFlashReader",
    "tlog": "rotequil_logs.ingest.tlog:TlogReader",
    "mcap": "rotequil_logs.ingest.mcap:McapReader",
    "ros1": "rotequil_logs.ingest.rosbag:Ros1BagReader",
    "ros2": "rotequil_logs.ingest.rosbag:Ros2BagReader",
    "crazyflie": "rotequil_logs.ingest.crazyflie:CrazyflieReader",
}


def get_reader(
    name: str, *, mapping: str | PathLike[str] | None = None, engine: Engine | None = None
) -> Reader:
    """Return an instance of the adapter for format ``name``.

    Parameters
    ----------
    name : str
        Format name (a key of :data:`READERS`).
    mapping : path-like, optional
        A user mapping TOML whose ``[[stream]]`` entries are tried before the
        packaged ones (topic patterns, body names...).
    engine : {"fast", "library"}, optional
        Decoding path of adapters that have both (ULog, DataFlash, tlog, MCAP,
        ROS 1 and ROS 2); None: ``$ROTEQUIL_ENGINE``, else ``fast`` (see
        :mod:`.engine`). Adapters with one path (Crazyflie) ignore it.

    Raises
    ------
    UnknownFormatError
        No such format.
    ConfigError
        The format's adapter takes no mapping override.
    """
    try:
        target = READERS[name]
    except KeyError:
        raise UnknownFormatError(
            f"unknown format {name!r}; supported formats: {', '.join(READERS)}."
        ) from None
    module, _, cls = target.partition(":")
    factory = getattr(importlib.import_module(module), cls)
    kwargs: dict[str, object] = {}
    if "engine" in inspect.signature(factory).parameters:
        kwargs["engine"] = resolve_engine(engine)
    if mapping is None:
        reader: Reader = factory(**kwargs)
        return reader
    if "mapping" not in inspect.signature(factory).parameters:
        raise ConfigError(
            f"{mapping}: the {name} reader takes no mapping override yet (ROS and MCAP readers do); "
            f"edit rotequil_logs/ingest/mappings/{name}.toml instead."
        )
    reader = factory(mapping=Path(mapping), **kwargs)
    return reader


def _check_path(path: Path) -> None:
    if not path.exists():
        raise InputFileError(f"{path}: no such file or directory; check the path.")
    check_regular_file(path)
    if path.is_file():
        try:
            size = path.stat().st_size
            with path.open("rb"):
                pass
        except OSError as err:
            raise InputFileError(
                f"{path}: cannot be opened ({err.strerror}); check its permissions."
            ) from err
        if size == 0:
            raise InputFileError(
                f"{path}: the file is empty (0 bytes); it is not a log, re-copy it from the vehicle."
            )


def guess_format(path: str | PathLike[str]) -> str:
    """Name of the format of ``path``: by magic bytes first, then by suffix.

    Raises
    ------
    InputFileError
        The path does not exist, is empty or unreadable.
    UnknownFormatError
        No adapter recognises it.
    """
    p = Path(path)
    _check_path(p)
    head = b""
    if p.is_file():
        with p.open("rb") as fh:
            head = fh.read(HEAD_BYTES)
    # adapters imported one at a time, in sniffing order: a ULog never imports pymavlink or rosbags
    readers: dict[str, Reader] = {}
    for name in READERS:
        readers[name] = get_reader(name)
        if readers[name].sniff(p, head):
            return name
    suffix = p.suffix.lower()
    for name, reader in readers.items():
        if suffix and suffix in reader.suffixes:
            return name
    known = ", ".join(f"{r.description} ({'/'.join(r.suffixes) or 'no suffix'})" for r in readers.values())
    raise UnknownFormatError(
        f"{p}: not a log format rotequil-logs reads (its first bytes match none and the suffix "
        f"{suffix or '(none)'!r} is unknown); supported: {known}."
    )


def open_log(
    path: str | PathLike[str],
    *,
    format: str | None = None,
    streams: Collection[str] | None = None,
    vehicle: str | None = None,
    mapping: str | PathLike[str] | None = None,
    engine: Engine | None = None,
) -> FlightLog:
    """Read any supported log into canonical streams.

    Parameters
    ----------
    path : path-like
        The log (a ROS 2 bag may be a directory). Never modified.
    format : str, optional
        Force a format instead of sniffing it.
    streams : collection of str, optional
        Stream kinds to read (``{"battery"}``); all when None.
    vehicle : str, optional
        Which vehicle or body, for logs that hold several.
    mapping : path-like, optional
        A user mapping TOML tried before the packaged one (see :func:`get_reader`).
    engine : {"fast", "library"}, optional
        ``library``: the format's own library decodes every record (the
        reference); ``fast``: numpy bulk decoding where an adapter has it (the
        streams are identical). Default ``$ROTEQUIL_ENGINE``, else ``fast``.

    Returns
    -------
    FlightLog

    Raises
    ------
    InputFileError
        Missing, empty, unreadable or corrupt file (``CorruptLogError``), or
        unknown format (``UnknownFormatError``).
    """
    p = Path(path)
    _check_path(p)
    name = format or guess_format(p)
    return get_reader(name, mapping=mapping, engine=engine).read(p, streams=streams, vehicle=vehicle)
