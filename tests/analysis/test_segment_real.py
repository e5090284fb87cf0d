"""Segmentation of the real third-party flights against their own land-detector and event records.

Expected times come from the files through pyulog and pymavlink directly (not
through our readers), on the time base facts.json states for each file
(``first_timestamp_us`` is ``t_s = 0``).
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotequil_logs.ingest import open_log
from rotequil_logs.model.params import SystemParams
from rotequil_logs.options import SegmentationOptions
from rotequil_logs.results import Phase
from rotequil_logs.segment import analyse

pytestmark = pytest.mark.real_logs

OPTIONS = SegmentationOptions()
TOL_S = 1.0
FLYING = ("takeoff", "spinup", "hover", "spindown", "landing", "transit")


def _phases(path: Path) -> tuple[Phase, ...]:
    log = open_log(path)
    _, phases = analyse(log, vehicle="vehicle", params=SystemParams(), options=OPTIONS)
    assert phases[0].start_s == 0.0
    assert phases[-1].end_s == pytest.approx(log.duration_s)
    for a, b in itertools.pairwise(phases):
        assert a.end_s == b.start_s
    return phases


@pytest.mark.parametrize(
    "name",
    [
        "ulog/sample.ulg",
        "ulog/sample_appended_multiple.ulg",
        "ulog/sample_log_small.ulg",
        "ulog/sample_px4_events.ulg",
        "ulog/test_ulog.ulg",
        "dataflash/log171.bin",
        "dataflash/test.BIN",
        "tlog/vtol.tlog",
    ],
)
def test_real_flights_segment_and_tile(real_logs: Path, name: str) -> None:
    _phases(real_logs / name)


def _land_detector_flights(path: Path, t0_us: int) -> list[tuple[float, float, float]]:
    """(not-landed time, landed-again time, altitude rise in between, m) for each land-detector flight."""
    from pyulog import ULog

    ulog = ULog(str(path), ["vehicle_land_detected", "vehicle_local_position"])
    lnd = ulog.get_dataset("vehicle_land_detected").data
    pos = ulog.get_dataset("vehicle_local_position").data
    t = (lnd["timestamp"].astype(np.int64) - t0_us) / 1e6
    landed = lnd["landed"].astype(int)
    tz = (pos["timestamp"].astype(np.int64) - t0_us) / 1e6
    alt = -pos["z"].astype(float)  # NED down -> up
    out = []
    change = np.flatnonzero(np.diff(landed) != 0) + 1
    offs = [i for i in change if landed[i] == 0]
    for i in offs:
        ons = [j for j in change if j > i and landed[j] == 1]
        if not ons:
            continue
        t_off, t_on = float(t[i]), float(t[ons[0]])
        before = alt[(tz >= t_off - 2.0) & (tz <= t_off)]
        during = alt[(tz >= t_off) & (tz <= t_on)]
        rise = float(during.max() - np.median(before)) if before.size and during.size else float("nan")
        out.append((t_off, t_on, rise))
    return out


@pytest.mark.parametrize(
    ("name", "confirmed"),
    [
        ("ulog/sample_px4_events.ulg", True),  # SITL auto take-off, loiter, RTL: climbs 2 m
        ("ulog/test_ulog.ulg", True),  # rises ~0.6 m while the land detector says flying
        (
            "ulog/sample_log_small.ulg",
            False,
        ),  # the land detector says flying for 1.2 s; the altitude only sinks
    ],
)
def test_take_off_and_landing_agree_with_the_land_detector(
    real_logs: Path, facts: dict[str, Any], name: str, confirmed: bool
) -> None:
    flights = _land_detector_flights(real_logs / name, int(facts[name]["first_timestamp_us"]))
    assert len(flights) == 1
    t_off, t_on, rise = flights[0]
    assert (rise > OPTIONS.airborne_height_m) == confirmed  # what the file itself says about the altitude
    phases = _phases(real_logs / name)
    if confirmed:
        takeoff = [p for p in phases if p.name == "takeoff"]
        landing = [p for p in phases if p.name == "landing"]
        assert len(takeoff) == 1 and len(landing) == 1, phases
        assert abs(takeoff[0].start_s - t_off) <= TOL_S
        assert abs(landing[0].end_s - t_on) <= TOL_S
    else:
        # events alone overstate airborne time: the altitude never confirms this "flight"
        assert [p.name for p in phases] == ["ground"]


def _dataflash_events(path: Path, t0_us: int) -> list[tuple[float, int]]:
    """(t_s, Id) of every EV record, timed by the boot clock of the records before it (file order)."""
    from pymavlink import DFReader

    reader = DFReader.DFReader_binary(str(path))
    last_us: float | None = None
    out: list[tuple[float, int]] = []
    while True:
        m = reader.recv_msg()
        if m is None:
            break
        typ = m.get_type()
        d = m.to_dict()
        if "TimeUS" in d:
            last_us = float(d["TimeUS"])
        elif "TimeMS" in d and not typ.startswith("GPS"):
            last_us = float(d["TimeMS"]) * 1000.0
        if typ == "EV" and last_us is not None:
            out.append(((last_us - t0_us) / 1e6, int(d["Id"])))
    return out


def test_ardupilot_take_off_agrees_with_its_not_landed_event(real_logs: Path, facts: dict[str, Any]) -> None:
    name = "dataflash/log171.bin"
    events = _dataflash_events(real_logs / name, int(facts[name]["first_timestamp_us"]))
    ids = [i for _, i in events]
    not_landed = [t for t, i in events if i == 28]  # ArduCopter LOG_EVENT NOT_LANDED
    assert len(not_landed) == 1
    assert 18 not in ids and 11 not in ids  # no LAND_COMPLETE and no DISARMED: the log ends in the air
    phases = _phases(real_logs / name)
    takeoff = [p for p in phases if p.name == "takeoff"]
    assert len(takeoff) == 1
    assert abs(takeoff[0].start_s - not_landed[0]) <= TOL_S
    assert phases[0].name == "ground" and phases[-1].name in FLYING and phases[-1].name != "landing"
