"""MCAP adapter (reference reader: the ``mcap`` library with the ROS 2, ROS 1 and JSON decoders).

The file is read sequentially with :class:`mcap.stream_reader.StreamReader`,
so a recording that was cut (no summary, a chunk running past the end) is
read up to the last complete record, with a warning saying how many bytes
were lost; a seeking reader would refuse it. Messages of the topics the ROS
mapping needs are decoded (``cdr`` + ``ros2msg``, ``ros1`` + ``ros1msg``,
``json``); every message is counted. Canonical streams come from
:class:`~.ros_common.RosCollector` and ``mappings/ros.toml``.
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from ..errors import CorruptLogError
from ..streams import FlightLog
from .base import check_regular_file, describe_error, file_sha256, one_line
from .fast import Engine
from .ros_common import RosCollector, load_ros_mapping

__all__ = ["MAGIC", "McapReader", "McapScan", "scan_mcap"]

#: The 8 bytes every MCAP file starts (and ends) with.
MAGIC = b"\x89MCAP0\r\n"


@dataclass(slots=True)
class McapScan:
    """What a sequential walk of an MCAP file found besides its messages.

    Attributes
    ----------
    profile : str
        Header profile (``ros2``, ``ros1``, ``""``).
    library : str
        Header library (the writer).
    file_bytes : int
        Size of the file.
    good_bytes : int
        Bytes covered by complete records from the start.
    complete : bool
        True when the footer and closing magic were read.
    error : str
        Why the walk stopped early ("" when complete).
    undecodable : dict of str to str
        Topic -> why its messages could not be decoded (no decoder for its encoding).
    damage : list of str
        Integrity problems found on the way (wrong CRCs, chunks skipped).
    """

    profile: str = ""
    library: str = ""
    file_bytes: int = 0
    good_bytes: int = 0
    complete: bool = False
    error: str = ""
    undecodable: dict[str, str] = field(default_factory=dict)
    damage: list[str] = field(default_factory=list)


#: Chunk compressions the mcap library can decompress ("" is uncompressed).
COMPRESSIONS = frozenset({"", "zstd", "lz4"})
#: A chunk claiming to decompress to more than this is skipped (its size field is damaged).
MAX_CHUNK_BYTES = 512 << 20


def _json_decoder_factory() -> Any:
    from mcap.decoder import DecoderFactory

    class JsonDecoderFactory(DecoderFactory):
        """Decode ``json``-encoded messages into dicts."""

        def decoder_for(self, message_encoding: str, schema: Any) -> Callable[[bytes], Any] | None:
            if message_encoding != "json":
                return None
            return lambda data: json.loads(data)

    return JsonDecoderFactory()


def _ros1_decoder_factory() -> Any:
    """mcap-ros1-support's decoder factory, imported the first time a ``ros1`` channel asks for it."""
    from mcap.decoder import DecoderFactory

    class LazyRos1DecoderFactory(DecoderFactory):
        """Decode ``ros1``-encoded messages (``mcap_ros1`` is imported on first use: it is slow to import)."""

        def __init__(self) -> None:
            self._real: Any = None

        def decoder_for(self, message_encoding: str, schema: Any) -> Callable[[bytes], Any] | None:
            if message_encoding != "ros1":
                return None  # as mcap_ros1's factory answers for any other encoding
            if self._real is None:
                from mcap_ros1.decoder import DecoderFactory as Ros1DecoderFactory

                self._real = Ros1DecoderFactory()
            decoder: Callable[[bytes], Any] | None = self._real.decoder_for(message_encoding, schema)
            return decoder

    return LazyRos1DecoderFactory()


def decoder_factories() -> list[Any]:
    """The decoders the reference walk tries, in order: ROS 2 (CDR), ROS 1, JSON."""
    from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

    return [Ros2DecoderFactory(), _ros1_decoder_factory(), _json_decoder_factory()]


def scan_mcap(path: Path, collector: RosCollector) -> McapScan:
    """Walk an MCAP file record by record, feeding every message to ``collector``.

    Parameters
    ----------
    path : pathlib.Path
        The ``.mcap`` file (opened read-only).
    collector : RosCollector
        Receives (topic, schema name, log time, decoded message or None).

    Returns
    -------
    McapScan
        Header facts and how far the walk got.

    Raises
    ------
    CorruptLogError
        The file does not start with the MCAP magic.
    """
    from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Schema
    from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

    scan = McapScan(file_bytes=path.stat().st_size)
    factories = decoder_factories()
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    decoders: dict[int, Callable[[bytes], Any] | None] = {}
    bad_crc: list[int] = []
    skipped: dict[str, list[int]] = {}

    def records_of(record: Any, offset: int) -> list[Any]:
        if not isinstance(record, Chunk):
            return [record]
        if record.compression not in COMPRESSIONS:
            skipped.setdefault(f"unknown compression {one_line(record.compression, limit=40)!r}", []).append(
                offset
            )
            return []
        if record.uncompressed_size > MAX_CHUNK_BYTES:
            skipped.setdefault(f"claimed size {record.uncompressed_size:,} bytes", []).append(offset)
            return []
        try:
            return list(breakup_chunk(record, validate_crc=True))
        except CRCValidationError:
            bad_crc.append(offset)
            return list(breakup_chunk(record, validate_crc=False))

    with path.open("rb") as fh:
        head = fh.read(len(MAGIC))
        if head != MAGIC:
            raise CorruptLogError(
                f"{path}: not an MCAP file (its first bytes are {head!r}, an MCAP file starts with "
                f"{MAGIC!r}); check that this is the recording and not an index or a renamed file."
            )
        fh.seek(0)
        scan.good_bytes = len(MAGIC)
        reader = StreamReader(fh, record_size_limit=scan.file_bytes + 1, emit_chunks=True)
        data_crc: tuple[int, int] | None = None
        walk = iter(reader.records)
        while True:
            try:  # only the mcap library's parsing and decompression: our own code runs outside
                records = records_of(next(walk), scan.good_bytes)
            except StopIteration:
                break
            except Exception as err:  # mcap and the decompressors raise many types on damaged data
                scan.error = describe_error(err)
                break
            for record in records:
                if isinstance(record, Message):
                    ch = channels.get(record.channel_id)
                    if ch is None:
                        continue
                    _add(collector, scan, ch, schemas.get(ch.schema_id), record, factories, decoders)
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Header):
                    scan.profile, scan.library = one_line(record.profile), one_line(record.library)
                elif isinstance(record, DataEnd):
                    data_crc = (int(record.data_section_crc), fh.tell() - 13)  # 1 + 8 + 4 bytes
                elif isinstance(record, Footer):
                    scan.complete = True
            scan.good_bytes = fh.tell()
        if scan.complete:
            scan.good_bytes = scan.file_bytes
        if data_crc is not None and data_crc[0] != 0 and _crc32(fh, data_crc[1]) != data_crc[0]:
            scan.damage.append(
                "the data-section CRC in its DataEnd record does not match the bytes before it "
                "(the file was changed or damaged after it was written)"
            )
    if bad_crc:
        scan.damage.append(
            f"{len(bad_crc)} chunks have a wrong CRC (first at byte {bad_crc[0]:,}); their messages were read "
            "but may be damaged"
        )
    for why, offsets in skipped.items():
        scan.damage.append(
            f"{len(offsets)} chunks (first at byte {offsets[0]:,}) were skipped: {why}; their messages are missing"
        )
    return scan


def _crc32(fh: Any, end: int) -> int:
    """CRC-32 of the first ``end`` bytes of an open file."""
    fh.seek(0)
    crc = 0
    left = end
    while left > 0:
        block = fh.read(min(left, 1 << 20))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        left -= len(block)
    return crc


def _add(
    collector: RosCollector,
    scan: McapScan,
    channel: Any,
    schema: Any,
    message: Any,
    factories: list[Any],
    decoders: dict[int, Callable[[bytes], Any] | None],
) -> None:
    msgtype = schema.name if schema is not None and schema.name else channel.message_encoding
    topic = channel.topic
    if not collector.wants(topic, msgtype):
        collector.add(topic, msgtype, message.log_time)
        return
    if channel.id not in decoders:
        decoder = None
        try:
            for f in factories:
                decoder = f.decoder_for(channel.message_encoding, schema)
                if decoder is not None:
                    break
        except Exception as err:  # a schema the decoder cannot parse
            scan.undecodable[topic] = f"its schema cannot be parsed: {describe_error(err)}"
            decoder = None
        if decoder is None and topic not in scan.undecodable:
            scan.undecodable[topic] = f"no decoder for message encoding {channel.message_encoding!r}"
        decoders[channel.id] = decoder
    decode = decoders[channel.id]
    if decode is None:
        collector.add(topic, msgtype, message.log_time)
        return
    try:
        msg = decode(message.data)
    except Exception as err:  # a damaged message
        collector.failed(topic, msgtype, message.log_time, err)
        return
    collector.add(topic, msgtype, message.log_time, msg)


def mcap_warnings(path: Path, scan: McapScan, n_messages: int) -> list[str]:
    """Warnings for an MCAP walk that stopped early or could not decode a mapped topic."""
    out = [f"{path.name}: {d}." for d in scan.damage]
    if not scan.complete:
        lost = scan.file_bytes - scan.good_bytes
        out.append(
            f"{path.name}: the MCAP file is cut or was not closed ({scan.error or 'no footer'}): "
            f"{n_messages:,} messages read up to byte {scan.good_bytes:,} of {scan.file_bytes:,}; "
            f"{lost:,} bytes ({100.0 * lost / max(scan.file_bytes, 1):.1f} %) after it could not be read."
        )
    for topic, why in sorted(scan.undecodable.items()):
        out.append(
            f"{path.name}: {one_line(topic, limit=80)} is not decoded: {why}; its messages are only counted."
        )
    return out


class McapReader:
    """MCAP files (``.mcap``) holding ROS 2, ROS 1 or JSON messages.

    Parameters
    ----------
    mapping : str, path or mapping, optional
        A user mapping TOML whose ``[[stream]]`` entries are tried before
        the packaged ``ros.toml`` (:func:`~.ros_common.load_ros_mapping`).
    engine : {"fast", "library"}
        ``fast``: numpy bulk decoding (:mod:`.fast.mcap`); ``library``: the reference walk.
    """

    name: ClassVar[str] = "mcap"
    suffixes: ClassVar[tuple[str, ...]] = (".mcap",)
    description: ClassVar[str] = "MCAP"

    def __init__(
        self, *, mapping: str | Path | Mapping[str, Any] | None = None, engine: Engine = "fast"
    ) -> None:
        self._mapping_override = mapping
        self._engine = engine

    def sniff(self, path: Path, head: bytes) -> bool:
        """True when the file starts with the MCAP magic bytes."""
        return head.startswith(MAGIC)

    def read(
        self,
        path: Path,
        *,
        streams: Collection[str] | None = None,
        vehicle: str | None = None,
    ) -> FlightLog:
        """Read an MCAP file into canonical streams (see :class:`~rotequil_logs.ingest.base.Reader`).

        Raises
        ------
        CorruptLogError
            Not an MCAP file, or no complete message in it.
        MissingSignalError
            ``vehicle`` is named by no topic while the topics name several bodies.
        """
        _check_file(path)
        collector = RosCollector(load_ros_mapping(self._mapping_override), kinds=streams)
        from .fast.mcap import scan_mcap_fast

        fast = scan_mcap_fast(path, collector) if self._engine == "fast" else None
        scan = fast.scan if fast is not None else scan_mcap(path, collector)
        if collector.n_messages == 0 and scan.damage:
            raise CorruptLogError(
                f"{path}: no message of this MCAP file can be read: {scan.damage[0]}; "
                "re-copy it from the recorder, or recover it with `mcap recover`."
            )
        if collector.n_messages == 0 and not scan.complete:
            raise CorruptLogError(
                f"{path}: the MCAP file is damaged or cut before its first complete message "
                f"(stopped at byte {scan.good_bytes:,} of {scan.file_bytes:,}: {scan.error or 'no footer'}); "
                "re-copy it from the recorder, or recover it with `mcap recover`."
            )
        meta = {k: v for k, v in (("profile", scan.profile), ("library", scan.library)) if v}
        return collector.build(
            path=path,
            fmt=self.name,
            sha256=fast.sha256 if fast is not None else file_sha256(path),
            what="MCAP file",
            vehicle=vehicle,
            warnings=mcap_warnings(path, scan, collector.n_messages),
            metadata=meta,
        )


def _check_file(path: Path) -> None:
    check_regular_file(path, "recording")
    try:
        size = path.stat().st_size
        with path.open("rb"):
            pass
    except OSError as err:
        raise CorruptLogError(
            f"{path}: cannot be opened ({err.strerror}); check the path and permissions."
        ) from err
    if size == 0:
        raise CorruptLogError(f"{path}: the file is empty (0 bytes); it is not a recording, re-copy it.")
