"""Fast paths of the readers: numpy bulk decoding of the wanted message types.

Each module here keeps the format's own library for what it is good at and
decodes the bulk data records of the wanted types with numpy:

``ulog``, ``dataflash``
    PX4 ULog and ArduPilot DataFlash: pyulog / pymavlink parse the
    definitions and formats; one walk over the record headers, then one
    gather per wanted message type into a structured dtype.
``mcap``, ``rosbag1``, ``ros2``, ``cdr``
    MCAP, ROS 1 and ROS 2 (sqlite) bags: the mcap library and rosbags parse
    summaries, chunk indexes, connections and message definitions; the
    messages of the topics the mapping wants are decoded in bulk (CDR and
    ROS 1 layouts compiled from the type definitions).
``tlog``
    MAVLink telemetry logs: pymavlink's dialect gives every message's
    layout and CRC extra; numpy finds the records, checks every CRC and
    decodes each message id at once. Any doubt (damage, an unknown id, a
    cut) hands the whole file to pymavlink.

Anything a fast path does not understand falls back to the library for that
part and says so at ``DEBUG`` level; the canonical streams are identical
either way (``tests/ingest/test_fast_*.py``). The engine is chosen by
:func:`rotequil_logs.ingest.engine.resolve_engine`.
"""

from __future__ import annotations

from ..engine import ENGINES, Engine

__all__ = ["ENGINES", "Engine"]
