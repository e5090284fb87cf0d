"""Byte-level builders of small hostile logs, written here from the format specifications.

Independent of the project's writers (``rotequil_logs.sim``): a reader bug
that a writer shares would otherwise go unseen.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

ULOG_MAGIC = b"ULog\x01\x12\x35"


def ulog_header(start_us: int = 1_000_000, version: int = 1) -> bytes:
    """The 16-byte ULog file header."""
    return ULOG_MAGIC + bytes([version]) + struct.pack("<Q", start_us)


def ulog_msg(kind: str, body: bytes, *, size: int | None = None) -> bytes:
    """One ULog message: uint16 size, uint8 type, body (``size`` may lie)."""
    return struct.pack("<HB", len(body) if size is None else size, ord(kind)) + body


def ulog_format(text: str) -> bytes:
    """An ``F`` (format definition) message, e.g. ``"bat:uint64_t timestamp;float v;"``."""
    return ulog_msg("F", text.encode())


def ulog_info(type_and_key: str, value: bytes) -> bytes:
    """An ``I`` (information) message: ``"char[7] ver_sw_release"`` and its value bytes."""
    key = type_and_key.encode()
    return ulog_msg("I", bytes([len(key)]) + key + value)


def ulog_subscribe(name: str, msg_id: int, multi_id: int = 0) -> bytes:
    """An ``A`` (add logged message) subscription."""
    return ulog_msg("A", struct.pack("<BH", multi_id, msg_id) + name.encode())


def ulog_data(msg_id: int, payload: bytes) -> bytes:
    """A ``D`` (data) message."""
    return ulog_msg("D", struct.pack("<H", msg_id) + payload)


def battery_ulog(
    timestamps_us: Sequence[int],
    *,
    start_us: int = 1_000_000,
    extra_definitions: bytes = b"",
    info: bytes = b"",
) -> bytes:
    """A ULog with one ``battery_status`` topic (timestamp, voltage_v, current_a) at the given times."""
    out = bytearray(ulog_header(start_us))
    out += info
    out += ulog_format("battery_status:uint64_t timestamp;float voltage_v;float current_a;")
    out += extra_definitions
    out += ulog_subscribe("battery_status", 0)
    for k, t in enumerate(timestamps_us):
        out += ulog_data(0, struct.pack("<Qff", t, 16.0 - 0.001 * k, 10.0))
    return bytes(out)


def tlog_record(stamp_us: int, packet: bytes) -> bytes:
    """One tlog record: big-endian uint64 arrival time (us) then the MAVLink packet."""
    return struct.pack(">Q", stamp_us) + packet


def mavlink2_battery_status(seq: int = 0, *, current_ca: int = 1200) -> bytes:
    """A MAVLink 2 BATTERY_STATUS packet (system 1, component 1), packed by pymavlink."""
    import os

    prev = os.environ.get("MAVLINK20")
    os.environ["MAVLINK20"] = "1"
    try:
        from pymavlink.dialects.v20 import ardupilotmega as mav

        link = mav.MAVLink(None, srcSystem=1, srcComponent=1)
        link.seq = seq
        volts = [4000, 4000, 4000, 4000] + [65535] * 6
        msg = mav.MAVLink_battery_status_message(0, 1, 1, 250, volts, current_ca, 1000, 500, 80)
        packet: bytes = msg.pack(link)
        return packet
    finally:
        if prev is None:
            os.environ.pop("MAVLINK20", None)
        else:
            os.environ["MAVLINK20"] = prev


def mavlink2_attitude(seq: int, roll: float, pitch: float) -> bytes:
    """A MAVLink 2 ATTITUDE packet (floats, so NaN and Inf can be planted)."""
    import os

    prev = os.environ.get("MAVLINK20")
    os.environ["MAVLINK20"] = "1"
    try:
        from pymavlink.dialects.v20 import ardupilotmega as mav

        link = mav.MAVLink(None, srcSystem=1, srcComponent=1)
        link.seq = seq
        packet: bytes = mav.MAVLink_attitude_message(1000, roll, pitch, 0.0, 0.0, 0.0, 0.0).pack(link)
        return packet
    finally:
        if prev is None:
            os.environ.pop("MAVLINK20", None)
        else:
            os.environ["MAVLINK20"] = prev


def df_fmt(type_id: int, length: int, name: str, fmt: str, columns: str) -> bytes:
    """A DataFlash FMT record (89 bytes) defining ``type_id`` (``length`` may lie)."""
    return (
        b"\xa3\x95\x80"
        + struct.pack("<BB", type_id, length)
        + name.encode().ljust(4, b"\0")[:4]
        + fmt.encode().ljust(16, b"\0")[:16]
        + columns.encode().ljust(64, b"\0")[:64]
    )


def df_record(type_id: int, payload: bytes) -> bytes:
    """A DataFlash data record: header A3 95, type, payload."""
    return b"\xa3\x95" + bytes([type_id]) + payload


def dataflash_log(
    bat_times_us: Sequence[int], *, gps: Sequence[tuple[int, float, float]] = (), parm: Sequence[bytes] = ()
) -> bytes:
    """A small DataFlash log: FMT for FMT, BAT (TimeUS, Volt, Curr), GPS (TimeUS, Status, GMS, GWk), PARM.

    ``gps`` holds (TimeUS, GMS, GWk) rows (GMS and GWk as floats so tests can plant NaN/Inf);
    ``parm`` holds raw PARM payloads (TimeUS Q, Name N, Value f: 8 + 16 + 4 bytes) or, for
    a string-typed Value, whatever the test's FMT declares.
    """
    out = bytearray(df_fmt(128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns"))
    out += df_fmt(130, 3 + 8 + 4 + 4, "BAT", "Qff", "TimeUS,Volt,Curr")
    out += df_fmt(131, 3 + 8 + 1 + 8 + 8, "GPS", "QBdd", "TimeUS,Status,GMS,GWk")
    out += df_fmt(132, 3 + 8 + 16 + 4, "PARM", "QNf", "TimeUS,Name,Value")
    for p in parm:
        out += df_record(132, p)
    for t, gms, gwk in gps:
        out += df_record(131, struct.pack("<QBdd", t, 3, gms, gwk))
    for k, t in enumerate(bat_times_us):
        out += df_record(130, struct.pack("<Qff", t, 16.0 - 0.001 * k, 10.0 + (k % 3)))
    return bytes(out)
