"""ROS 1 ``.bag`` and ROS 2 bag adapters (reference reader: ``rosbags.highlevel.AnyReader``).

Two readers share one walk: every message is counted, the topics the ROS
mapping needs are deserialised, and :class:`~.ros_common.RosCollector`
builds the canonical streams with ``mappings/ros.toml`` (the same mapping as
MCAP files).

ROS 2 bags are read as a directory (``metadata.yaml`` plus ``.db3`` or
``.mcap`` storage files; ``metadata.yaml`` itself may be named) or as a bare
``.db3`` / ``.mcap`` storage file. Sources are never modified:

* SQLite storage is opened by rosbags through apsw as
  ``file:...?immutable=1`` with ``SQLITE_OPEN_READONLY``: no ``-wal``/``-shm``
  side files are created, and a read-only directory is fine. Only when a
  write-ahead log with data sits next to a ``.db3`` (a recorder that did not
  shut down cleanly; ``immutable`` would ignore it) is the bag copied to a
  temporary directory, checkpointed there, and read from the copy.
* rosbags can yield zero messages from an ``mcap``-storage bag whose
  ``metadata.yaml`` QoS profiles disagree with the channels in the file. When
  the metadata announces messages for a topic and the reader yields none, the
  ``.mcap`` files are read directly with the mcap library instead
  (:func:`.mcap.scan_mcap`), with a warning.
"""

from __future__ import annotations

import os
import re
import shutil
import sqlite3
import tempfile
from collections.abc import Collection, Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path, PurePath
from typing import Any, ClassVar

from ..errors import CorruptLogError
from ..streams import FlightLog
from .base import check_regular_file, describe_error, file_sha256, one_line
from .fast import Engine
from .mcap import MAGIC as MCAP_MAGIC
from .mcap import mcap_warnings, scan_mcap
from .ros_common import EXTRA_MSG_DEFINITIONS, RosCollector, load_ros_mapping

__all__ = ["ROS1_MAGIC", "SQLITE_MAGIC", "Ros1BagReader", "Ros2BagReader"]

#: First bytes of a ROS 1 bag (format 2.0, the only one in use since ROS C Turtle).
ROS1_MAGIC = b"#ROSBAG V2.0\n"
#: First bytes of every SQLite 3 database (ROS 2 ``.db3`` storage).
SQLITE_MAGIC = b"SQLite format 3\x00"
_URI_UNSAFE = frozenset("?#%")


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


def _head(path: Path, n: int = 16) -> bytes:
    with path.open("rb") as fh:
        return fh.read(n)


@contextmanager
def _staged(path: Path, name: str) -> Iterator[Path]:
    """``path`` itself, or a symlink to it named ``name`` in a temporary directory.

    ``path`` is used as it is when it already has the suffix of ``name``.

    rosbags picks its storage plugin by suffix and passes SQLite paths in a URI,
    so files with another suffix or with ``?#%`` in their path are linked under a
    safe name. Nothing is written next to the source.
    """
    if path.suffix == PurePath(name).suffix and not (_URI_UNSAFE & set(str(path))):
        yield path
        return
    with tempfile.TemporaryDirectory(prefix="rotequil-") as tmp:
        link = Path(tmp) / name
        try:
            link.symlink_to(path.resolve())
        except OSError:
            shutil.copyfile(path, link)
        yield link


def _typestore() -> Any:
    """ROS 2 Humble types plus the few stable extra types of :data:`EXTRA_MSG_DEFINITIONS`."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name, text in EXTRA_MSG_DEFINITIONS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


class _Walk:
    """How one AnyReader pass went."""

    def __init__(self) -> None:
        self.announced_total = 0
        self.announced: dict[str, int] = {}
        self.error = ""
        self.metadata: dict[str, str] = {}
        self.notes: list[str] = []


def announce(walk: _Walk, reader: Any, topics: Mapping[str, Any]) -> None:
    """Record what an opened rosbags reader says before any message is read: the message count
    its metadata announces per topic (and in all), and the ROS distribution."""
    for topic, info in topics.items():
        count = info.msgcount if isinstance(info.msgcount, int) else 0
        walk.announced[topic] = walk.announced.get(topic, 0) + count
    walk.announced_total = sum(walk.announced.values())
    for r in reader.readers:
        distro = getattr(getattr(r, "metadata", None), "ros_distro", None)
        if distro:
            walk.metadata["ros_distro"] = one_line(distro, limit=40)


def _walk(bag: Path, collector: RosCollector, *, source: Path, what: str) -> _Walk:
    """Feed every message of a bag (file or directory) opened with AnyReader to ``collector``."""
    from rosbags.highlevel import AnyReader

    walk = _Walk()
    ok: dict[tuple[str, str], int] = {}
    broken: dict[tuple[str, str], str] = {}
    try:
        reader = AnyReader([bag], default_typestore=_typestore())
        reader.open()
    except Exception as err:  # rosbags raises several unrelated types for damaged bags
        raise CorruptLogError(_open_error(source, what, err)) from err
    try:
        try:
            topics = dict(reader.topics)
        except (TypeError, ValueError, KeyError, AttributeError) as err:  # counts missing from metadata.yaml
            topics = {}
            walk.notes.append(
                f"the bag's metadata does not give its message counts ({describe_error(err)}); "
                "the messages were read without them"
            )
        announce(walk, reader, topics)
        messages = reader.messages()
        while True:
            try:  # only rosbags' iteration: our own code runs outside
                conn, t, raw = next(messages)
            except StopIteration:
                break
            except Exception as err:  # damage found while iterating
                if collector.n_messages == 0:
                    raise CorruptLogError(_open_error(source, what, err)) from err
                walk.error = describe_error(err)
                break
            key = (conn.topic, conn.msgtype)
            if not collector.wants(conn.topic, conn.msgtype):
                collector.add(conn.topic, conn.msgtype, t)
                continue
            if key in broken:
                collector.failed(conn.topic, conn.msgtype, t, broken[key])
                continue
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as err:  # unknown type or damaged message
                collector.failed(conn.topic, conn.msgtype, t, err)
                if not ok.get(key):
                    broken[key] = describe_error(err)
                continue
            ok[key] = ok.get(key, 0) + 1
            collector.add(conn.topic, conn.msgtype, t, msg)
    finally:
        with suppress(Exception):  # closing a half-open reader may fail; nothing to recover
            reader.close()
    return walk


def _open_error(path: Path, what: str, err: BaseException) -> str:
    hint = (
        "it is probably cut or was not closed (a ROS 1 bag's index is written last); run `rosbag reindex` "
        "on a copy and read the copy"
        if what == "ROS 1 bag"
        else "it is probably cut, damaged or not a ROS 2 bag; re-copy it from the recorder"
    )
    return f"{path}: the {what} cannot be read ({describe_error(err)}); {hint}."


class Ros1BagReader:
    """ROS 1 bags (``.bag``, format 2.0), read with rosbags.

    Parameters
    ----------
    mapping : str, path or mapping, optional
        A user mapping TOML tried before the packaged ``ros.toml``.
    """

    name: ClassVar[str] = "ros1"
    suffixes: ClassVar[tuple[str, ...]] = (".bag",)
    description: ClassVar[str] = "ROS 1 bag"

    def __init__(
        self, *, mapping: str | Path | Mapping[str, Any] | None = None, engine: Engine = "fast"
    ) -> None:
        self._mapping_override = mapping
        self._engine = engine

    def sniff(self, path: Path, head: bytes) -> bool:
        """True when the file starts with ``#ROSBAG V``."""
        return head.startswith(b"#ROSBAG V")

    def read(
        self,
        path: Path,
        *,
        streams: Collection[str] | None = None,
        vehicle: str | None = None,
    ) -> FlightLog:
        """Read a ROS 1 bag into canonical streams (see :class:`~rotequil_logs.ingest.base.Reader`).

        Raises
        ------
        CorruptLogError
            Not a ROS 1 bag (or an unsupported version), cut, damaged, or empty.
        MissingSignalError
            ``vehicle`` is named by no topic while the topics name several bodies.
        """
        _check_file(path)
        head = _head(path)
        if not head.startswith(ROS1_MAGIC):
            if head.startswith(b"#ROSBAG V"):
                version = head[len(b"#ROSBAG V") :].split(b"\n", 1)[0].decode("ascii", "replace")
                raise CorruptLogError(
                    f"{path}: ROS 1 bag format {one_line(version, limit=20)} is not supported (only 2.0 is); "
                    "convert it with `rosbag fix` in a ROS 1 installation."
                )
            raise CorruptLogError(
                f"{path}: not a ROS 1 bag (its first bytes are {head[:13]!r}, a bag starts with "
                f"{ROS1_MAGIC!r}); check that this is the .bag file the recorder wrote."
            )
        collector = RosCollector(load_ros_mapping(self._mapping_override), kinds=streams)
        from .fast.rosbag1 import read_bag1_fast

        fast = read_bag1_fast(path, collector) if self._engine == "fast" else None
        if fast is not None:
            walk = _Walk()
        else:
            with _staged(path, "log.bag") as staged:
                walk = _walk(staged, collector, source=path, what="ROS 1 bag")
        warnings = [f"{path.name}: {n}." for n in walk.notes]
        if walk.error:
            warnings.append(
                f"{path.name}: reading stopped early ({walk.error}); {collector.n_messages:,} of "
                f"{walk.announced_total:,} messages the bag's index announces were read."
            )
        return collector.build(
            path=path,
            fmt=self.name,
            sha256=fast.sha256 if fast is not None else file_sha256(path),
            what="ROS 1 bag",
            vehicle=vehicle,
            warnings=warnings,
            metadata=walk.metadata,
        )


class Ros2BagReader:
    """ROS 2 bags: a directory with ``metadata.yaml`` (sqlite3 or mcap storage), or a bare ``.db3``.

    Parameters
    ----------
    mapping : str, path or mapping, optional
        A user mapping TOML tried before the packaged ``ros.toml``.
    """

    name: ClassVar[str] = "ros2"
    suffixes: ClassVar[tuple[str, ...]] = (".db3",)
    description: ClassVar[str] = "ROS 2 bag (directory with metadata.yaml, or .db3)"

    def __init__(
        self, *, mapping: str | Path | Mapping[str, Any] | None = None, engine: Engine = "fast"
    ) -> None:
        self._mapping_override = mapping
        self._engine = engine

    def sniff(self, path: Path, head: bytes) -> bool:
        """True for a bag directory (or its ``metadata.yaml``) and for SQLite files."""
        if head == b"" and path.is_dir():
            return (path / "metadata.yaml").is_file() or any(
                p.suffix in (".db3", ".mcap") for p in path.iterdir() if p.is_file()
            )
        if path.name == "metadata.yaml":
            return True
        return head.startswith(SQLITE_MAGIC)

    def read(
        self,
        path: Path,
        *,
        streams: Collection[str] | None = None,
        vehicle: str | None = None,
    ) -> FlightLog:
        """Read a ROS 2 bag into canonical streams (see :class:`~rotequil_logs.ingest.base.Reader`).

        Raises
        ------
        CorruptLogError
            No ``metadata.yaml``, a storage file it lists is missing or empty,
            not a bag, damaged, or no messages.
        MissingSignalError
            ``vehicle`` is named by no topic while the topics name several bodies.
        """
        source = path
        bag = path.parent if path.is_file() and path.name == "metadata.yaml" else path
        warnings: list[str] = []
        meta: dict[str, str] = {}
        if bag.is_dir():
            storage, files = _bag_files(bag)
            meta["storage"] = storage
        else:
            _check_file(bag)
            head = _head(bag)
            if head.startswith(SQLITE_MAGIC):
                storage, files = "sqlite3", [bag]
            elif head.startswith(MCAP_MAGIC):
                storage, files = "mcap", [bag]
            else:
                raise CorruptLogError(
                    f"{bag}: not a ROS 2 bag storage file (its first bytes are {head!r}; a .db3 starts with "
                    f"{SQLITE_MAGIC!r}, an .mcap with {MCAP_MAGIC!r}); name the bag directory or its .db3/.mcap file."
                )
            meta["storage"] = storage
        mapping = load_ros_mapping(self._mapping_override)

        collector = RosCollector(mapping, kinds=streams)
        with _readable(bag, files, storage, warnings) as readable:
            from .fast.ros2 import read_ros2_sqlite_fast

            walk = _Walk()
            fast = self._engine == "fast" and storage == "sqlite3"
            if not (fast and read_ros2_sqlite_fast(readable, collector, walk, _typestore())):
                walk = _walk(readable, collector, source=source, what="ROS 2 bag")
        meta.update(walk.metadata)
        warnings.extend(f"{source.name}: {n}." for n in walk.notes)
        got = collector.counts()
        silent = sorted(t for t, n in walk.announced.items() if n > 0 and got.get(t, 0) == 0)
        if silent and storage == "mcap":
            collector = RosCollector(mapping, kinds=streams)
            scans = [scan_mcap(f, collector) for f in files]
            warnings.append(
                f"{source.name}: rosbags yielded no messages for {', '.join(silent)} although the bag metadata "
                f"announces {sum(walk.announced[t] for t in silent):,} (its QoS metadata probably disagrees with "
                "the channels in the .mcap file); the .mcap storage was read directly with the mcap library."
            )
            for f, scan in zip(files, scans, strict=True):
                warnings.extend(mcap_warnings(f, scan, collector.n_messages))
        elif silent:
            warnings.append(
                f"{source.name}: the bag metadata announces messages for {', '.join(silent)} but the "
                "storage holds none; the metadata is stale or the storage file was replaced."
            )
        if walk.error:
            warnings.append(
                f"{source.name}: reading stopped early ({walk.error}); {collector.n_messages:,} of "
                f"{walk.announced_total:,} announced messages were read."
            )
        return collector.build(
            path=source,
            fmt=self.name,
            sha256=file_sha256(bag),
            what="ROS 2 bag",
            vehicle=vehicle,
            warnings=warnings,
            metadata=meta,
        )


def _bag_files(bag: Path) -> tuple[str, list[Path]]:
    """Storage id and storage files of a bag directory, checked against its ``metadata.yaml``."""
    yml = bag / "metadata.yaml"
    if not yml.is_file():
        inside = sorted(p.name for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))
        hint = (
            f"open its storage file directly ({', '.join(inside)})"
            if inside
            else "name a ROS 2 bag directory (the one holding metadata.yaml)"
        )
        raise CorruptLogError(
            f"{bag}: this directory has no metadata.yaml, so it is not a ROS 2 bag; {hint}."
        )
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError

    try:
        raw = yml.read_bytes()
        if len(raw) > MAX_METADATA_BYTES:
            raise CorruptLogError(
                f"{yml}: is {len(raw):,} bytes; a rosbag2 metadata file is a few kilobytes, so this one is "
                "not one (or is damaged)."
            )
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise CorruptLogError(
            f"{yml}: cannot be read as a rosbag2 metadata file ({describe_error(err)}); re-copy the bag."
        ) from err
    problem = _yaml_hazard(text)
    if problem:
        raise CorruptLogError(f"{yml}: not a valid rosbag2 metadata file: {problem}; re-copy the bag.")
    try:
        doc = YAML(typ="safe").load(text)
    except (YAMLError, RecursionError, ValueError) as err:
        raise CorruptLogError(
            f"{yml}: not a valid rosbag2 metadata file (its YAML does not parse: {describe_error(err)}); "
            "re-copy the bag's metadata.yaml."
        ) from err
    try:
        info = doc["rosbag2_bagfile_information"]
        storage = str(info["storage_identifier"])
        listed = [str(x) for x in info["relative_file_paths"]]
    except (KeyError, TypeError, IndexError) as err:
        raise CorruptLogError(
            f"{yml}: not a valid rosbag2 metadata file ({describe_error(err)}); "
            "it needs rosbag2_bagfile_information with storage_identifier and relative_file_paths."
        ) from err
    if storage not in ("sqlite3", "mcap"):
        raise CorruptLogError(
            f"{yml}: storage {one_line(storage, limit=40)!r} is not supported (sqlite3 and mcap are)."
        )
    files = []
    for rel in listed:
        # rosbags (like rosbag2) resolves by file name: old bags list "bagname/bagname_0.db3"
        f = bag / PurePath(rel).name
        if not f.is_file():
            raise CorruptLogError(
                f"{yml}: lists the storage file {rel!r}, but {f} does not exist; copy the whole bag "
                "directory (metadata.yaml and every file it lists)."
            )
        if f.stat().st_size == 0:
            raise CorruptLogError(f"{f}: the storage file of the bag is empty (0 bytes); re-copy the bag.")
        files.append(f)
    if not files:
        raise CorruptLogError(f"{yml}: lists no storage files (relative_file_paths is empty).")
    return storage, files


#: A metadata.yaml larger than this is not one (rosbag2 writes a few kB).
MAX_METADATA_BYTES = 4 << 20
#: Deepest nesting of YAML collections accepted in a metadata.yaml (rosbag2 writes about 5).
MAX_YAML_DEPTH = 64
_YAML_ALIAS = re.compile(r"(?:^|[\s\[{,:-])\*[^\s\]},]+")


def _yaml_hazard(text: str) -> str:
    """Why ``text`` must not reach a YAML parser (deep nesting, aliases), or "".

    A YAML composer recurses once per nesting level and expands aliases
    without limit ("billion laughs"); rosbag2 never writes either, so a cheap
    scan of the text refuses them before any parser sees it.
    """
    depth = 0
    deepest = 0
    quote = ""
    for c in text:
        if quote:
            if c == quote:
                quote = ""
            continue
        if c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif c in "]}":
            depth = max(0, depth - 1)
    indents = [len(ln) - len(ln.lstrip(" -")) for ln in text.splitlines() if ln.strip()]
    if deepest > MAX_YAML_DEPTH or (indents and max(indents) > 4 * MAX_YAML_DEPTH):
        return f"its collections are nested deeper than {MAX_YAML_DEPTH} levels"
    unquoted = re.sub(r"\"[^\"\n]*\"|'[^'\n]*'", "", text)
    if _YAML_ALIAS.search(unquoted):
        return "it uses YAML aliases (*name), which rosbag2 never writes"
    return ""


@contextmanager
def _readable(bag: Path, files: list[Path], storage: str, warnings: list[str]) -> Iterator[Path]:
    """A path rosbags can read without writing anywhere near the source.

    A ``.db3`` with a non-empty ``-wal`` file beside it is copied (with its
    write-ahead log) to a temporary directory and checkpointed there, because an
    immutable read would not see the data still in the log.
    """
    wal = [f for f in files if storage == "sqlite3" and _nonempty(Path(f"{f}-wal"))]
    for f in files:
        if storage == "sqlite3" and f not in wal:
            _check_sqlite_size(f)
    if not wal:
        if bag.is_dir():
            yield bag
        else:
            with _staged(bag, "bag.db3" if storage == "sqlite3" else "bag.mcap") as staged:
                yield staged
        return
    with tempfile.TemporaryDirectory(prefix="rotequil-") as tmp:
        dst = Path(tmp) / "bag"
        dst.mkdir()
        if bag.is_dir():
            shutil.copyfile(bag / "metadata.yaml", dst / "metadata.yaml")
        for f in files:
            name = f.name if bag.is_dir() else "bag.db3"
            shutil.copyfile(f, dst / name)
            side = Path(f"{f}-wal")
            if side.exists():
                shutil.copyfile(side, dst / f"{name}-wal")
            with (dst / name).open("rb") as fh:
                if not fh.read(len(SQLITE_MAGIC)).startswith(SQLITE_MAGIC):
                    raise CorruptLogError(
                        f"{f}: not an SQLite database (it does not start with {SQLITE_MAGIC!r}), so its "
                        "write-ahead log cannot be merged; name a ROS 2 bag whose .db3 files are intact."
                    )
            try:
                con = sqlite3.connect(dst / name)
                try:
                    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
                    con.execute("PRAGMA journal_mode=DELETE")
                finally:
                    con.close()
            except sqlite3.Error as err:
                raise CorruptLogError(
                    f"{f}: SQLite cannot merge its write-ahead log ({describe_error(err)}); the database or "
                    "its -wal file is damaged: re-copy the bag."
                ) from err
        sizes = ", ".join(f"{f.name}-wal ({os.path.getsize(f'{f}-wal'):,} bytes)" for f in wal)
        warnings.append(
            f"{bag.name}: {sizes} holds data not yet merged into the database (the recorder did not shut down "
            "cleanly); the bag was read from a temporary checkpointed copy, the source is untouched."
        )
        yield dst if bag.is_dir() else dst / "bag.db3"


def _check_sqlite_size(f: Path) -> None:
    """Raise when a SQLite file is shorter than the database size its header states (a cut copy)."""
    with f.open("rb") as fh:
        head = fh.read(100)
    if len(head) < 100 or not head.startswith(SQLITE_MAGIC):
        return
    page_size = int.from_bytes(head[16:18], "big")
    page_size = 65536 if page_size == 1 else page_size
    pages = int.from_bytes(head[28:32], "big")
    # the in-header size is valid only when the change counter matches "version-valid-for"
    if head[24:28] != head[92:96] or pages == 0:
        return
    size = f.stat().st_size
    if size < page_size * pages:
        raise CorruptLogError(
            f"{f}: the SQLite storage is cut: its header describes {pages:,} pages of {page_size:,} bytes "
            f"({page_size * pages:,} bytes) but the file has {size:,} bytes; re-copy the bag from the recorder."
        )


def _nonempty(p: Path) -> bool:
    try:
        return p.is_file() and p.stat().st_size > 0
    except OSError:
        return False
