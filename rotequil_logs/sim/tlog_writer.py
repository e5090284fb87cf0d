"""A small MAVLink telemetry-log (``.tlog``) writer, using pymavlink's own encoder.

A tlog is what a ground station records: every MAVLink packet as it came off
the link, each preceded by the time it arrived, an 8-byte big-endian count of
microseconds since the Unix epoch. Packets are encoded by pymavlink's
generated ``ardupilotmega`` dialect (MAVLink 2 by default, MAVLink 1 on
request), one encoder per sending system and component so each has its own
sequence numbers, exactly as they would be on a real link.

Examples
--------
>>> import os, tempfile
>>> path = os.path.join(tempfile.mkdtemp(), "x.tlog")
>>> with TlogWriter(path) as w:
...     w.write(1_700_000_000_000_000, "HEARTBEAT", type=2, autopilot=3, base_mode=129,
...             custom_mode=5, system_status=4, mavlink_version=3)
...     w.write(1_700_000_000_200_000, "SYS_STATUS", voltage_battery=16400, current_battery=1250)
>>> from rotequil_logs.ingest import open_log
>>> log = open_log(path)
>>> bat = log.stream("battery[0]")
>>> (float(bat["voltage_v"][0]), float(bat["current_a"][0]), float(bat.t_s[0]), log.start_utc.isoformat())
(16.4, 12.5, 0.2, '2023-11-14T22:13:20+00:00')
"""

from __future__ import annotations

import os
import struct
import tempfile
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from ..atomic import default_file_mode

__all__ = ["TlogWriter"]

#: Zero defaults so a test can give only the fields it cares about.
_DEFAULTS: dict[str, dict[str, Any]] = {
    "SYS_STATUS": {
        "onboard_control_sensors_present": 0,
        "onboard_control_sensors_enabled": 0,
        "onboard_control_sensors_health": 0,
        "load": 0,
        "voltage_battery": 65535,
        "current_battery": -1,
        "battery_remaining": -1,
        "drop_rate_comm": 0,
        "errors_comm": 0,
        "errors_count1": 0,
        "errors_count2": 0,
        "errors_count3": 0,
        "errors_count4": 0,
    },
    "BATTERY_STATUS": {
        "id": 0,
        "battery_function": 0,
        "type": 0,
        "temperature": 32767,
        "voltages": [65535] * 10,
        "current_battery": -1,
        "current_consumed": -1,
        "energy_consumed": -1,
        "battery_remaining": -1,
    },
    "HEARTBEAT": {
        "type": 2,
        "autopilot": 3,
        "base_mode": 0,
        "custom_mode": 0,
        "system_status": 3,
        "mavlink_version": 3,
    },
    "ATTITUDE": {"time_boot_ms": 0, "rollspeed": 0.0, "pitchspeed": 0.0, "yawspeed": 0.0},
    "ATTITUDE_QUATERNION": {"time_boot_ms": 0, "rollspeed": 0.0, "pitchspeed": 0.0, "yawspeed": 0.0},
    "LOCAL_POSITION_NED": {"time_boot_ms": 0, "vx": 0.0, "vy": 0.0, "vz": 0.0},
    "STATUSTEXT": {"severity": 6},
}


class _Capture:
    """The file pymavlink's encoder writes a packed packet into."""

    def __init__(self) -> None:
        self.buf = b""

    def write(self, buf: bytes) -> None:
        self.buf += bytes(buf)


class TlogWriter:
    """Write a ``.tlog`` record by record; the file appears (atomically) on :meth:`close`.

    Parameters
    ----------
    path : path-like
        Output file.
    mavlink2 : bool
        Encode MAVLink 2 packets (default) or MAVLink 1.
    """

    def __init__(self, path: str | os.PathLike[str], *, mavlink2: bool = True) -> None:
        if mavlink2:
            from pymavlink.dialects.v20 import ardupilotmega as dialect
        else:
            from pymavlink.dialects.v10 import ardupilotmega as dialect
        self._dialect: Any = dialect
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self._tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp")
        self._fh: IO[bytes] | None = os.fdopen(fd, "wb")
        self._links: dict[tuple[int, int], tuple[Any, _Capture]] = {}

    def write(
        self, timestamp_us: int, name: str, *, system: int = 1, component: int = 1, **fields: Any
    ) -> None:
        """Encode one message and append it with its arrival time.

        Parameters
        ----------
        timestamp_us : int
            Arrival time, microseconds since the Unix epoch.
        name : str
            Message name (``SYS_STATUS``), as in the MAVLink XML.
        system, component : int
            Sender's system and component id.
        **fields
            Message fields by name (``str`` for ``char[]`` fields); fields not
            given take zero (or the "unknown" value for battery fields, see ``_DEFAULTS``).

        Raises
        ------
        ValueError
            Unknown message, a missing field or a value that does not fit.
        """
        if self._fh is None:
            raise ValueError(f"{self.path}: the writer is closed")
        key = (system, component)
        if key not in self._links:
            cap = _Capture()
            self._links[key] = (self._dialect.MAVLink(cap, srcSystem=system, srcComponent=component), cap)
        mav, cap = self._links[key]
        encode = getattr(mav, f"{name.lower()}_encode", None)
        if encode is None:
            raise ValueError(f"MAVLink message {name!r} is not in the ardupilotmega dialect")
        try:
            values = {**_DEFAULTS.get(name.upper(), {}), **fields}
            # char[] fields (STATUSTEXT.text, PARAM_VALUE.param_id) are bytes to the encoder
            msg = encode(**{k: v.encode() if isinstance(v, str) else v for k, v in values.items()})
        except TypeError as err:
            raise ValueError(f"{name}: {err}") from err
        cap.buf = b""
        try:
            mav.send(msg)
        except struct.error as err:
            raise ValueError(f"{name}: a value does not fit its field ({err})") from err
        self._fh.write(struct.pack(">Q", int(timestamp_us)) + cap.buf)

    def write_raw(self, timestamp_us: int, packet: bytes) -> None:
        """Append already-encoded bytes with a time stamp (for damaged-log tests)."""
        if self._fh is None:
            raise ValueError(f"{self.path}: the writer is closed")
        self._fh.write(struct.pack(">Q", int(timestamp_us)) + packet)

    def close(self) -> Path:
        """Finish the file and move it into place; returns its path."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
            os.chmod(self._tmp, default_file_mode())  # mkstemp creates 0600
            os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the partial file."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
            if os.path.exists(self._tmp):
                os.unlink(self._tmp)

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
