"""Fast paths of the ROS-side readers: numpy bulk decoding of the wanted topics.

The reference readers (:mod:`..mcap`, :mod:`..rosbag`) decode one message at
a time with the format's library. With ``engine="fast"`` the same readers let
the library parse what it is good at (MCAP summary, schemas and chunk
indexes; bag connection records and message definitions) and decode the
messages of the topics the mapping wants in bulk (:mod:`.cdr`). Whatever the
fast path does not understand falls back to the library for that part and
says so in debug output; the canonical streams are identical either way
(``tests/ingest/test_fast_ros.py``).
"""

from __future__ import annotations

from typing import Literal, get_args

__all__ = ["ENGINES", "Engine"]

#: Which decoding path a reader uses: the reference library, or numpy bulk decoding.
Engine = Literal["library", "fast"]
#: The engines, in order.
ENGINES: tuple[Engine, ...] = get_args(Engine)
