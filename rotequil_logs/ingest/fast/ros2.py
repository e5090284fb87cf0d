"""Fast ROS 2 sqlite3 bag path: rosbags opens the bag, one SQL query per wanted topic, numpy decodes.

``rosbags.highlevel.AnyReader`` reads ``metadata.yaml``, the topics table and
the message definitions and builds the type store, exactly as on the
reference path. The messages of each wanted topic are then fetched with one
query (the same ``ORDER BY timestamp`` as rosbags, through apsw with the
same immutable read-only URI) and decoded in bulk with :mod:`.cdr`; other
topics only have their timestamps fetched. A topic the bulk decoder does not
handle, or whose messages are not clean, is deserialised by rosbags message
by message, as the reference walk does.

Bags split over several storage files, and ``mcap`` storage, are read by the
reference path (debug output says so).
"""

from __future__ import annotations

import logging
from contextlib import suppress
from pathlib import Path
from typing import Any

import numpy as np

from ..base import describe_error
from ..ros_common import RosCollector
from .cdr import Plan, UnsupportedLayoutError, compile_plan
from .common import Bulk, bulk_decodable, kept_strings

__all__ = ["read_ros2_sqlite_fast"]

log = logging.getLogger(__name__)


def read_ros2_sqlite_fast(bag: Path, collector: RosCollector, walk: Any, typestore: Any) -> bool:
    """Read a sqlite3 ROS 2 bag (directory or ``.db3``) with the fast path, feeding ``collector``.

    Parameters
    ----------
    bag : pathlib.Path
        A path rosbags can open (see ``rosbag._readable``).
    collector : RosCollector
        Receives the messages.
    walk : rosbag._Walk
        Filled with what the reference walk would report (announced counts, ROS distro).
    typestore : rosbags Typestore
        The default type store of the reference path.

    Returns
    -------
    bool
        False when the reference walk must read the bag (nothing fed then).
    """
    import apsw
    from rosbags.highlevel import AnyReader

    from ..rosbag import announce

    try:
        reader = AnyReader([bag], default_typestore=typestore)
        reader.open()
    except Exception as err:  # rosbags raises several unrelated types for damaged bags
        log.debug("%s: fast ROS 2 path not used (%s); rosbags reads the bag", bag, err)
        return False
    try:
        storage = getattr(reader.readers[0], "storage", None) if len(reader.readers) == 1 else None
        inner = getattr(storage, "storages", None)  # a bag directory: one storage per file
        if inner is not None:
            storage = inner[0] if len(inner) == 1 else None
        db_path = getattr(storage, "path", None)
        if not isinstance(db_path, Path) or db_path.suffix != ".db3" or not db_path.is_file():
            log.debug("%s: fast ROS 2 path reads single-file sqlite3 bags only; rosbags reads it", bag)
            return False
        db = db_path
        try:
            con = apsw.Connection(
                f"file:{db}?immutable=1", flags=apsw.SQLITE_OPEN_READONLY | apsw.SQLITE_OPEN_URI
            )
        except apsw.Error as err:
            log.debug("%s: sqlite not opened (%s); rosbags reads it", db, err)
            return False
        try:
            feed = _query(con, reader, collector)
        except apsw.Error as err:
            log.debug("%s: sqlite query failed (%s); rosbags reads it", db, err)
            return False
        finally:
            con.close()
        try:
            topics = dict(reader.topics)
        except (TypeError, ValueError, KeyError, AttributeError) as err:  # counts missing from metadata.yaml
            log.debug("%s: no message counts in the metadata (%s); rosbags reads the bag", bag, err)
            return False
        announce(walk, reader, topics)
        feed(reader)
    finally:
        with suppress(Exception):  # closing a half-open reader may fail; nothing to recover
            reader.close()
    return True


def _query(con: Any, reader: Any, collector: RosCollector) -> Any:
    ids = {(name, typ): int(i) for i, name, typ in con.execute("SELECT id, name, type FROM topics")}
    work: list[tuple[Any, int, Plan | None, bool]] = []
    for conn in reader.connections:
        tid = ids.get((conn.topic, conn.msgtype))
        if tid is None:
            continue
        wanted = collector.wants(conn.topic, conn.msgtype)
        plan = None
        if wanted and bulk_decodable(conn.msgtype):
            try:
                plan = compile_plan(
                    reader.typestore.fielddefs, conn.msgtype, "cdr", keep_strings=kept_strings(conn.msgtype)
                )
            except UnsupportedLayoutError as why:
                log.debug("%s: not bulk-decodable (%s); rosbags decodes it", conn.msgtype, why)
        work.append((conn, tid, plan, wanted))
    fetched: list[tuple[Any, Plan | None, bool, np.ndarray, list[bytes]]] = []
    # the reference reader's query, whole: the same rows in the same order (and the same damage found)
    rows = con.execute(
        "SELECT topics.id,messages.timestamp,messages.data FROM messages JOIN topics ON "
        f"messages.topic_id=topics.id WHERE topics.id IN ({','.join('?' for _ in work)}) ORDER BY timestamp",
        tuple(tid for _c, tid, _p, _w in work),
    ).fetchall()
    n = len(rows)
    tids = np.fromiter((r[0] for r in rows), dtype=np.int64, count=n)
    times = np.fromiter((r[1] for r in rows), dtype=np.int64, count=n)
    for conn, tid, plan, wanted in work:
        idx = np.nonzero(tids == tid)[0]
        datas = [bytes(rows[i][2]) for i in idx.tolist()] if wanted else []
        fetched.append((conn, plan, wanted, times[idx], datas))
    del rows

    def feed(reader: Any) -> None:
        for conn, plan, wanted, t, datas in fetched:
            if not wanted:
                collector.add_counted(conn.topic, conn.msgtype, t)
                continue
            if plan is not None:
                lengths = np.fromiter(map(len, datas), dtype=np.int64, count=len(datas))
                bulk = Bulk(topic=conn.topic, msgtype=conn.msgtype, plan=plan)
                # the messages back to back, as Bulk holds them: no second copy
                bulk.parts = [np.frombuffer(b"".join(datas), dtype=np.uint8)]
                bulk.lengths, bulk.log_ns = [lengths], [np.asarray(t, dtype=np.int64)]
                if bulk.finish(collector):
                    continue
                log.debug(
                    "%s (%s): not clean for the bulk decoder; rosbags decodes it", conn.topic, conn.msgtype
                )
            _library(collector, reader, conn, t, datas)

    return feed


def _library(collector: RosCollector, reader: Any, conn: Any, times: np.ndarray, datas: list[bytes]) -> None:
    """Deserialise a topic message by message with rosbags, as the reference walk does."""
    broken = ""
    ok = 0
    for t, raw in zip(times.tolist(), datas, strict=True):
        if broken:
            collector.failed(conn.topic, conn.msgtype, t, broken)
            continue
        try:
            msg = reader.deserialize(raw, conn.msgtype)
        except Exception as err:  # unknown type or damaged message
            collector.failed(conn.topic, conn.msgtype, t, err)
            if not ok:
                broken = describe_error(err)
            continue
        ok += 1
        collector.add(conn.topic, conn.msgtype, t, msg)
