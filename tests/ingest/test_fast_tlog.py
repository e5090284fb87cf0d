"""tlog: the numpy fast path gives the same logs as pymavlink (the reference), or hands over to it."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.ingest import open_log
from rotequil_logs.ingest.fast.tlog import _x25, _x25_pair_table, _x25_table
from rotequil_logs.sim.export import export_flight
from rotequil_logs.sim.export_formats import tlog_records
from rotequil_logs.sim.flight import simulate_flight
from rotequil_logs.sim.tlog_writer import TlogWriter
from tests.ingest.differential import assert_engines_agree, damaged_copies
from tests.ingest.test_tlog import write_known_tlog

# every test here runs with the compiled chain, CRCs and copies, and again with their numpy versions
pytestmark = pytest.mark.usefixtures("kernel")

REPO = Path(__file__).resolve().parents[2]
SAMPLES = sorted(p.relative_to(REPO).as_posix() for p in (REPO / "sample_data").rglob("*.tlog"))
START_US = 1_700_000_000_000_000


def _records(data: bytes) -> list[tuple[int, int]]:
    """(offset, length) of every record: 8-byte stamp + MAVLink 1/2 packet (written here from the spec)."""
    out, pos = [], 0
    while pos < len(data):
        marker, plen = data[pos + 8], data[pos + 9]
        if marker == 0xFD:
            n = 8 + 10 + plen + 2 + (13 if data[pos + 10] & 1 else 0)
        else:
            n = 8 + 6 + plen + 2
        out.append((pos, n))
        pos += n
    return out


def _fast_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make pymavlink's tlog reader unusable, so a read succeeds only through the fast path."""
    from pymavlink import mavutil

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("pymavlink's sequential reader was used")

    monkeypatch.setattr(mavutil, "mavlogfile", refuse)


@pytest.mark.real_logs
def test_real_log_identical_and_read_by_the_fast_path(
    real_logs: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    src = real_logs / "tlog/vtol.tlog"
    ref = assert_engines_agree(src)
    assert ref is not None and ref.topics
    _fast_only(monkeypatch)
    assert open_log(src, engine="fast").streams.keys() == ref.streams.keys()


@pytest.mark.real_logs
def test_damaged_real_log_identical(real_logs: Path, tmp_path: Path) -> None:
    for p in damaged_copies(real_logs / "tlog/vtol.tlog", tmp_path, data_start=9):
        assert_engines_agree(p)


@pytest.mark.parametrize("rel", SAMPLES)
def test_sample_logs_identical(rel: str, monkeypatch: pytest.MonkeyPatch) -> None:
    log = assert_engines_agree(REPO / rel)
    assert log is not None and "battery[0]" in log.streams
    _fast_only(monkeypatch)
    assert open_log(REPO / rel, engine="fast").streams.keys() == log.streams.keys()


def test_simulated_log_and_its_damaged_copies_identical(tmp_path: Path) -> None:
    flight = simulate_flight("rotating", 45.0, hover_s=4.0, seed=3)
    (written,) = export_flight(flight, tmp_path, format="tlog", vehicles=["quad1"]).logs
    log = assert_engines_agree(written.path)
    assert log is not None and "battery[0]" in log.streams
    out = tmp_path / "damaged"
    out.mkdir()
    for p in damaged_copies(written.path, out, data_start=9):
        assert_engines_agree(p)


def test_several_systems_in_one_log_identical_for_every_vehicle(tmp_path: Path) -> None:
    flight = simulate_flight("rotating", 30.0, hover_s=4.0, seed=5)
    recs = [(r, 1) for r in tlog_records(flight, "quad1", system_id=1)]
    recs += [(r, 2) for r in tlog_records(flight, "quad2", system_id=2)]
    recs.sort(key=lambda x: x[0].t_sim_s)
    path = tmp_path / "two.tlog"
    with TlogWriter(path) as w:
        for r, _ in recs:
            w.write(
                START_US + round(r.t_sim_s * 1e6), r.name, system=r.system, component=r.component, **r.fields
            )
    log = assert_engines_agree(path)
    assert log is not None and log.metadata["vehicles"] == "sysid1, sysid2"
    for pick in ("sysid1", "2"):
        ref = open_log(path, vehicle=pick, engine="library")
        fast = open_log(path, vehicle=pick, engine="fast")
        from tests.ingest.differential import assert_same_log

        assert_same_log(ref, fast)
    with pytest.raises(Exception, match="no vehicle with system id 9") as lib_err:
        open_log(path, vehicle="sysid9", engine="library")
    with pytest.raises(type(lib_err.value)) as fast_err:
        open_log(path, vehicle="sysid9", engine="fast")
    assert str(fast_err.value) == str(lib_err.value)


@pytest.mark.parametrize("mavlink2", [True, False])
def test_known_log_with_gcs_and_second_system_identical(tmp_path: Path, mavlink2: bool) -> None:
    path = write_known_tlog(tmp_path / "known.tlog", mavlink2=mavlink2, extra_systems=(2,))
    log = assert_engines_agree(path)
    assert log is not None and log.parameters and log.messages


def _restamp(data: bytes, stamp: dict[int, int] | None = None, shift_us: int = 0) -> bytes:
    buf = bytearray(data)
    for k, (pos, _) in enumerate(_records(data)):
        (t,) = struct.unpack(">Q", data[pos : pos + 8])
        t = (stamp or {}).get(k, t + shift_us)
        buf[pos : pos + 8] = struct.pack(">Q", t)
    return bytes(buf)


def test_out_of_order_and_pre_2000_stamps_identical(tmp_path: Path) -> None:
    data = write_known_tlog(tmp_path / "known.tlog").read_bytes()
    recs = _records(data)
    (first,) = struct.unpack(">Q", data[:8])
    back = tmp_path / "back.tlog"
    back.write_bytes(_restamp(data, {len(recs) // 2: first + 1, len(recs) // 3: first + 2}))
    log = assert_engines_agree(back)
    assert log is not None and any("earlier than the message of their type" in w for w in log.warnings)
    early = tmp_path / "early.tlog"
    early.write_bytes(_restamp(data, shift_us=-first + 5_000_000))
    log = assert_engines_agree(early)
    assert log is not None and log.start_utc is None


def test_bad_crc_falls_back_and_says_so(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    data = bytearray(write_known_tlog(tmp_path / "known.tlog").read_bytes())
    pos, n = _records(bytes(data))[40]
    data[pos + n - 1] ^= 0x55  # the CRC's high byte
    p = tmp_path / "crc.tlog"
    p.write_bytes(bytes(data))
    with caplog.at_level("DEBUG", logger="rotequil_logs.ingest.fast.tlog"):
        log = assert_engines_agree(p)
    assert log is not None and any("could not be decoded" in w for w in log.warnings)
    assert any("CRC fails" in r.getMessage() for r in caplog.records)


def test_stamp_after_2100_and_cut_file_fall_back(tmp_path: Path) -> None:
    data = write_known_tlog(tmp_path / "known.tlog").read_bytes()
    late = tmp_path / "late.tlog"
    late.write_bytes(_restamp(data, {7: 4_200_000_000_000_000}))
    log = assert_engines_agree(late)
    assert log is not None and any("after the year 2100" in w for w in log.warnings)
    pos, n = _records(data)[-3]
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[: pos + n // 2])
    log = assert_engines_agree(cut)
    assert log is not None and any("ends inside a record" in w for w in log.warnings)


@pytest.mark.parametrize("width", [0, 1, 2, 5, 6, 9, 30, 31, 264])
def test_packet_crcs_two_bytes_at_a_time_are_pymavlinks(width: int) -> None:
    from pymavlink.mavutil import x25crc

    rng = np.random.default_rng(width)
    rows = rng.integers(0, 256, (40, width), dtype=np.uint8)
    extra = rng.integers(0, 256, 40).astype(np.uint16)
    table = _x25_table()
    got = _x25(rows, extra, table, _x25_pair_table(table))
    want = [x25crc(bytes(r) + bytes([int(e)])).crc for r, e in zip(rows, extra, strict=True)]
    assert got.tolist() == want


def test_px4_mode_names_from_every_custom_mode_identical(tmp_path: Path) -> None:
    """PX4 heartbeats (mode names from each custom_mode, not a table): the fast path builds objects only
    for the first heartbeat and the first of each custom_mode, and must name every mode as pymavlink does."""
    from pymavlink import mavutil

    # PX4 custom_mode: main mode in byte 2, sub mode in byte 3 (POSCTL, ALTCTL, AUTO.LOITER, AUTO.LAND)
    modes = [3 << 16, 2 << 16, (4 << 16) | (3 << 24), 3 << 16, (4 << 16) | (6 << 24)]
    path = tmp_path / "px4.tlog"
    with TlogWriter(path) as w:
        for k in range(200):
            t = START_US + k * 100_000
            w.write(
                t,
                "HEARTBEAT",
                system=1,
                component=1,
                type=2,  # MAV_TYPE_QUADROTOR
                autopilot=12,  # MAV_AUTOPILOT_PX4
                base_mode=mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                custom_mode=modes[k * len(modes) // 200],
                system_status=4,
                mavlink_version=3,
            )
            w.write(
                t + 50_000,
                "ATTITUDE_QUATERNION",
                system=1,
                component=1,
                time_boot_ms=k * 100,
                q1=1.0,
                q2=0.0,
                q3=0.0,
                q4=0.0,
                rollspeed=0.0,
                pitchspeed=0.0,
                yawspeed=0.0,
            )
    log = assert_engines_agree(path)
    assert log is not None and "flight_mode" in log.streams
    names = dict(log.streams["flight_mode"].labels)["mode_id"]
    # pymavlink's own names, typed from its PX4 table: one per distinct custom_mode, none lost
    assert sorted(names.values()) == sorted({"POSCTL", "ALTCTL", "LOITER", "LAND"})
