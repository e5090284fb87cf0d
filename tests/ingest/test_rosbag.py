"""ROS 1 and ROS 2 bag adapters: contract, real corpus, read-only sources, fallbacks, bodies, damage."""

from __future__ import annotations

import os
import re
import shutil
import sqlite3
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotequil_logs.errors import CorruptLogError, InputFileError, MissingSignalError
from rotequil_logs.ingest import guess_format, open_log
from rotequil_logs.ingest.rosbag import Ros2BagReader
from rotequil_logs.sim.ros_writers import (
    RosMessage,
    battery_state,
    pose_stamped,
    write_ros1_bag,
    write_ros2_bag,
)
from rotequil_logs.streams import FlightLog

from .known_flight import KNOWN
from .test_mcap import START_NS, CachedKnown, known_ros_messages

ROS_FILES = ("ros1/example.bag", "ros1/tilt_laser.bag", "ros2/rosbag2_test")


def _listing(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``root`` with its size and mtime (ns)."""
    paths = [root] if root.is_file() else sorted(root.rglob("*"))
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns) for p in paths}


# ----------------------------------------------------------------------------- contract


class TestRos1Contract(CachedKnown):
    format_name = "ros1"

    def write_known(self, directory: Path) -> Path:
        return write_ros1_bag(directory / "known.bag", known_ros_messages())


class TestRos2SqliteContract(CachedKnown):
    format_name = "ros2"

    def write_known(self, directory: Path) -> Path:
        return write_ros2_bag(directory / "known_sqlite3", known_ros_messages(), storage="sqlite3")


class TestRos2McapContract(CachedKnown):
    format_name = "ros2"

    def write_known(self, directory: Path) -> Path:
        return write_ros2_bag(directory / "known_mcap", known_ros_messages(), storage="mcap")


class TestRos2BareDb3Contract(CachedKnown):
    format_name = "ros2"

    def write_known(self, directory: Path) -> Path:
        bag = write_ros2_bag(directory / "bag", known_ros_messages(), storage="sqlite3")
        db3 = directory / "known.db3"
        shutil.move(bag / "bag.db3", db3)
        return db3


# ----------------------------------------------------------------------------- real files


@pytest.mark.real_logs
@pytest.mark.parametrize("key", ROS_FILES)
def test_real_bag_matches_facts(real_logs: Path, facts: dict[str, Any], key: str) -> None:
    want = facts[key]
    path = real_logs / key
    before = _listing(path.parent)
    assert guess_format(path) == want["format"]
    log = open_log(path)
    assert log.format == want["format"]
    assert log.duration_s == pytest.approx(want["duration_s"], abs=1e-9)
    assert {t.name: t.count for t in log.topics} == want["topics"]
    assert {t.name: [t.type] for t in log.topics} == want["topic_types"]
    assert sum(t.count for t in log.topics) == want["n_messages_total"]
    assert log.start_utc is not None
    assert log.start_utc.timestamp() == pytest.approx(want["first_timestamp_ns"] / 1e9, abs=1e-6)
    if path.is_file():
        assert log.sha256 == want["sha256"]
    for topic, (lo, _hi) in want["topic_time_ranges_ns"].items():
        info = next(t for t in log.topics if t.name == topic)
        if info.count > 1:
            assert info.rate_hz == pytest.approx((info.count - 1) / ((_hi - lo) / 1e9), rel=1e-9)
    if want["battery"] is None:
        assert not log.streams_of("battery")
        assert any("no battery data" in w and "read as a pose/IMU source" in w for w in log.warnings)
        # the reader states the role as data too: that warning is the log's pose-source note
        assert log.pose_source_note in log.warnings and "read as a pose/IMU source" in log.pose_source_note
    else:
        assert log.pose_source_note == ""
    assert _listing(path.parent) == before  # nothing written next to the source


@pytest.mark.real_logs
def test_example_bag_turtle_poses(real_logs: Path, facts: dict[str, Any]) -> None:
    want = facts["ros1/example.bag"]["positions"]
    log = open_log(real_logs / "ros1/example.bag")
    for body in ("turtle1", "turtle2"):
        pose = log.stream(f"pose[{body}]")
        ref = want[f"/{body}/pose"]
        assert pose.provenance.topic == f"/{body}/pose"
        assert len(pose) == ref["n_samples"]
        for col, axis in (("x_m", "x"), ("y_m", "y"), ("z_m", "z")):
            for stat_name, f in (("min", np.min), ("mean", np.mean), ("max", np.max)):
                assert float(f(pose[col])) == pytest.approx(ref[axis][stat_name], abs=1e-6)
    assert any("pose[turtle1] from /turtle1/pose" in w for w in log.warnings)
    assert len(log.messages) == facts["ros1/example.bag"]["topics"]["/rosout"]


@pytest.mark.real_logs
def test_tilt_laser_is_an_imu_source(real_logs: Path) -> None:
    log = open_log(real_logs / "ros1/tilt_laser.bag")
    acc = log.stream("imu")
    assert acc.provenance.topic == "/imu_data"
    assert len(acc) == 356
    assert float(np.median(acc["accel_z_m_s2"])) == pytest.approx(9.81, abs=0.1)  # level and still: +g up
    att = log.stream("attitude")
    np.testing.assert_allclose(
        np.linalg.norm(np.stack([att[c] for c in ("qw", "qx", "qy", "qz")], -1), axis=-1), 1.0
    )
    assert any("imu from /imu_data" in w and "no battery data" in w for w in log.warnings)
    # header stamps are ~0.1 s before the receive time: sane, so they time the samples
    assert acc.t_s[0] == pytest.approx(-0.0992579, abs=1e-6)


@pytest.mark.real_logs
def test_rosbag2_test_battery(real_logs: Path, facts: dict[str, Any]) -> None:
    want = facts["ros2/rosbag2_test"]
    ref = want["battery"]["/battery"]
    log = open_log(real_logs / "ros2/rosbag2_test")
    bat = log.stream("battery[0]")
    assert bat.provenance.topic == "/battery"
    assert len(bat) == ref["n_samples"]
    v = bat["voltage_v"]
    for stat_name, f in (("min", np.min), ("mean", np.mean), ("max", np.max)):
        assert round(float(f(v)), 6) == pytest.approx(ref["voltage_v"][stat_name], abs=1e-6)
    # BatteryState sign rule: published +3.0 A is charging, canonical current is its negation
    i = bat["current_a"]
    assert float(np.min(i)) == pytest.approx(-ref["current_a"]["max"])
    assert float(np.mean(i)) == pytest.approx(-ref["current_a"]["mean"])
    assert float(np.max(i)) == pytest.approx(-ref["current_a"]["min"])
    assert np.isnan(i).sum() == ref["n_nan_current"]
    (sign,) = [w for w in log.warnings if "sign-reversed" in w]
    assert "/battery" in sign and "moves" in sign
    assert any("negative voltages" in w for w in log.warnings)
    # the vehicle's pose: /pose is the local position
    pos = log.stream("local_position")
    pref = want["positions"]["/pose"]
    for col, axis in (("x_m", "x"), ("y_m", "y"), ("z_m", "z")):
        assert float(np.mean(pos[col])) == pytest.approx(pref[axis]["mean"], abs=1e-6)
    # header stamps are sane here: battery sample times are the stamps, relative to the first log time
    assert bat.t_s[0] == pytest.approx(-0.000255657, abs=1e-6)
    assert log.metadata["storage"] == "sqlite3"


@pytest.mark.real_logs
def test_rosbag2_test_other_spellings(real_logs: Path, facts: dict[str, Any]) -> None:
    want = facts["ros2/rosbag2_test"]["topics"]
    bag = real_logs / "ros2/rosbag2_test"
    for path in (bag / "metadata.yaml", bag / "rosbag2_test_0.db3"):
        assert guess_format(path) == "ros2"
        log = open_log(path)
        assert {t.name: t.count for t in log.topics} == want
        assert log.stream("battery[0]")["current_a"][0] == pytest.approx(-3.0)


@pytest.fixture
def readonly_copy(real_logs: Path, tmp_path: Path) -> Iterator[Path]:
    src = real_logs / "ros2/rosbag2_test"
    with (src / "rosbag2_test_0.db3").open("rb") as fh:
        header = fh.read(20)
    assert header[18:20] == b"\x02\x02", "the corpus bag should be in WAL mode for this test to mean anything"
    dst = tmp_path / "ro" / "rosbag2_test"
    shutil.copytree(src, dst)
    for p in [*dst.iterdir(), dst, dst.parent]:
        p.chmod(0o555 if p.is_dir() else 0o444)
    yield dst
    for p in [dst.parent, dst, *dst.iterdir()]:
        p.chmod(stat.S_IRWXU)


@pytest.mark.real_logs
def test_wal_bag_in_read_only_directory(readonly_copy: Path, facts: dict[str, Any]) -> None:
    before = _listing(readonly_copy.parent)
    log = open_log(readonly_copy)
    assert sum(t.count for t in log.topics) == facts["ros2/rosbag2_test"]["n_messages_total"]
    assert _listing(readonly_copy.parent) == before
    assert not list(readonly_copy.glob("*-wal")) and not list(readonly_copy.glob("*-shm"))
    if os.geteuid() != 0:  # root ignores 0555; the side-file check above still holds
        with pytest.raises(PermissionError):
            (readonly_copy / "probe").write_bytes(b"")


# ----------------------------------------------------------------------------- storage edge cases


def test_pending_write_ahead_log_is_read_from_a_checkpointed_copy(tmp_path: Path) -> None:
    (tmp_path / "made").mkdir()
    bag = write_ros2_bag(tmp_path / "made" / "bag", known_ros_messages(), storage="sqlite3")
    n = len(known_ros_messages())
    snap = tmp_path / "snap" / "bag"
    snap.mkdir(parents=True)
    shutil.copyfile(bag / "metadata.yaml", snap / "metadata.yaml")
    con = sqlite3.connect(bag / "bag.db3")
    try:
        con.execute("PRAGMA journal_mode=WAL")
        con.execute("PRAGMA wal_autocheckpoint=0")
        con.execute(
            "INSERT INTO messages (topic_id, timestamp, data) "
            "SELECT topic_id, timestamp + 1000000, data FROM messages ORDER BY timestamp DESC LIMIT 1"
        )
        con.commit()
        # a recorder killed now leaves the database plus a write-ahead log holding the last row
        shutil.copyfile(bag / "bag.db3", snap / "bag.db3")
        shutil.copyfile(bag / "bag.db3-wal", snap / "bag.db3-wal")
    finally:
        con.close()
    assert (snap / "bag.db3-wal").stat().st_size > 0
    before = _listing(snap)
    log = open_log(snap)
    assert sum(t.count for t in log.topics) == n + 1
    assert log.duration_s == pytest.approx(KNOWN.duration_s + 1e-3)
    assert any("bag.db3-wal" in w and "temporary" in w for w in log.warnings)
    assert _listing(snap) == before


def test_mcap_bag_with_disagreeing_qos_falls_back_to_the_mcap_file(tmp_path: Path) -> None:
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    qos = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE, zero, zero,
              QosLiveliness.AUTOMATIC, zero, False)  # fmt: skip
    msgs = known_ros_messages()
    bag = write_ros2_bag(tmp_path / "bag", msgs, storage="mcap", qos=[qos])
    good = open_log(bag)
    assert not any("QoS" in w for w in good.warnings)
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    assert "reliability: reliable" in text
    meta.write_text(text.replace("reliability: reliable", "reliability: best_effort"))
    log = open_log(bag)
    assert any("rosbags yielded no messages" in w and "QoS" in w for w in log.warnings)
    assert {t.name: t.count for t in log.topics} == {t.name: t.count for t in good.topics}
    assert sum(t.count for t in log.topics) == len(msgs)
    np.testing.assert_array_equal(
        log.stream("battery[0]")["current_a"], good.stream("battery[0]")["current_a"]
    )


# ----------------------------------------------------------------------------- bodies


def _mocap_bag(tmp_path: Path, bodies: tuple[str, ...] = ("quad1", "quad2", "payload")) -> Path:
    msgs = []
    for k in range(40):
        s = START_NS + k * 50_000_000
        for j, body in enumerate(bodies):
            topic = f"/vrpn_client_node/{body}/pose" if body != "quad2" else "/mocap/quad2/pose"
            msgs.append(
                RosMessage(
                    topic,
                    "geometry_msgs/msg/PoseStamped",
                    s,
                    pose_stamped(s, [j, k * 0.01, 1.0], [1, 0, 0, 0]),
                )
            )
        for j, vehicle in enumerate(("quad1", "quad2")):
            msgs.append(
                RosMessage(
                    f"/{vehicle}/mavros/battery",
                    "sensor_msgs/msg/BatteryState",
                    s,
                    battery_state(s, voltage_v=16.0 - j, current_a=10.0 + j),
                )
            )
    return write_ros1_bag(tmp_path / "mocap.bag", msgs)


def test_without_a_vehicle_every_body_is_a_pose_stream(tmp_path: Path) -> None:
    log = open_log(_mocap_bag(tmp_path))
    assert {n for n in log.streams if n.startswith("pose[")} == {
        "pose[quad1]",
        "pose[quad2]",
        "pose[payload]",
    }
    assert log.stream("pose[quad2]").provenance.topic == "/mocap/quad2/pose"
    assert log.stream("pose[payload]")["x_m"][0] == 2.0
    assert len(log.streams_of("battery")) == 2
    assert log.metadata["bodies"] == "payload, quad1, quad2"
    assert "local_position" not in log.streams  # a mocap body is not the vehicle's own estimate


@pytest.mark.parametrize(("vehicle", "x", "current"), [("quad1", 0.0, 10.0), ("quad2", 1.0, 11.0)])
def test_vehicle_selects_its_body_and_topics(tmp_path: Path, vehicle: str, x: float, current: float) -> None:
    log = open_log(_mocap_bag(tmp_path), vehicle=vehicle)
    assert {n for n in log.streams if n.startswith("pose[")} == {f"pose[{vehicle}]", "pose[payload]"}
    assert log.stream(f"pose[{vehicle}]")["x_m"][0] == x
    (bat,) = log.streams_of("battery")
    assert bat.provenance.topic == f"/{vehicle}/mavros/battery"
    assert bat["current_a"] == pytest.approx(current)
    assert log.metadata["vehicle"] == vehicle


def test_unknown_vehicle_names_the_bodies(tmp_path: Path) -> None:
    with pytest.raises(
        MissingSignalError, match=r"mocap\.bag: no topic names vehicle 'quad3'.*payload, quad1, quad2"
    ):
        open_log(_mocap_bag(tmp_path), vehicle="quad3")


def test_payload_body_name_is_configurable(tmp_path: Path) -> None:
    from rotequil_logs.ingest.rosbag import Ros1BagReader

    user = tmp_path / "bodies.toml"
    user.write_text('[bodies]\npayload = "load"\n')
    bag = _mocap_bag(tmp_path, bodies=("quad1", "quad2", "load"))
    log = Ros1BagReader(mapping=user).read(bag, vehicle="quad1")
    assert {n for n in log.streams if n.startswith("pose[")} == {"pose[quad1]", "pose[payload]"}
    assert log.stream("pose[payload]").provenance.topic == "/vrpn_client_node/load/pose"
    default = open_log(bag, vehicle="quad1")  # without the override "load" is just another body
    assert "pose[payload]" not in default.streams


# ----------------------------------------------------------------------------- bad input


def test_cut_ros1_bag_is_a_clear_error(tmp_path: Path) -> None:
    full = write_ros1_bag(tmp_path / "full.bag", known_ros_messages())
    cut = tmp_path / "cut.bag"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    with pytest.raises(CorruptLogError, match=r"cut\.bag: the ROS 1 bag cannot be read .*rosbag reindex"):
        open_log(cut)


def test_wrong_magic_and_versions(tmp_path: Path) -> None:
    bad = tmp_path / "bad.bag"
    bad.write_bytes(b"#ROSBAG? " + b"\0" * 64)
    with pytest.raises(CorruptLogError, match=r"bad\.bag: not a ROS 1 bag"):
        open_log(bad)
    old = tmp_path / "old.bag"
    old.write_bytes(b"#ROSBAG V1.2\n" + b"\0" * 64)
    with pytest.raises(CorruptLogError, match=r"old\.bag: ROS 1 bag format 1\.2 is not supported"):
        open_log(old)
    db3 = tmp_path / "x.db3"
    db3.write_bytes(b"not sqlite at all" + b"\0" * 64)
    with pytest.raises(CorruptLogError, match=r"x\.db3: not a ROS 2 bag storage file"):
        open_log(db3)


def test_empty_files_and_directories(tmp_path: Path) -> None:
    for name in ("e.bag", "e.db3"):
        (tmp_path / name).write_bytes(b"")
        with pytest.raises(InputFileError, match=re.escape(name) + ": the file is empty"):
            open_log(tmp_path / name)
    empty_dir = tmp_path / "nothing"
    empty_dir.mkdir()
    with pytest.raises(InputFileError, match=r"nothing: not a log format"):
        open_log(empty_dir)
    with pytest.raises(CorruptLogError, match=r"nothing: this directory has no metadata\.yaml"):
        open_log(empty_dir, format="ros2")


def test_bag_without_messages(tmp_path: Path) -> None:
    bag = write_ros2_bag(tmp_path / "silent", [])
    with pytest.raises(CorruptLogError, match=r"silent: the ROS 2 bag holds no messages"):
        open_log(bag)


def test_other_suffixes_are_read_by_their_magic(tmp_path: Path) -> None:
    msgs = known_ros_messages()[:40]
    bag1 = write_ros1_bag(tmp_path / "a.bag", msgs).rename(tmp_path / "a.rosbag")
    bag2 = write_ros2_bag(tmp_path / "b", msgs)
    db3 = (bag2 / "b.db3").rename(tmp_path / "b.sqlite")
    for path, fmt in ((bag1, "ros1"), (db3, "ros2")):
        assert guess_format(path) == fmt
        assert sum(t.count for t in open_log(path).topics) == len(msgs)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.rosbag", "b", "b.sqlite"]


def test_directory_without_metadata_points_at_its_storage_file(tmp_path: Path) -> None:
    bag = write_ros2_bag(tmp_path / "bag", known_ros_messages()[:20])
    (bag / "metadata.yaml").unlink()
    with pytest.raises(
        CorruptLogError,
        match=r"no metadata\.yaml, so it is not a ROS 2 bag; open its storage file directly \(bag\.db3\)",
    ):
        open_log(bag)


def test_metadata_pointing_at_a_missing_file(tmp_path: Path) -> None:
    bag = write_ros2_bag(tmp_path / "bag", known_ros_messages()[:20])
    (bag / "bag.db3").rename(tmp_path / "elsewhere.db3")
    with pytest.raises(
        CorruptLogError,
        match=r"metadata\.yaml: lists the storage file 'bag\.db3', but .*bag\.db3 does not exist",
    ):
        open_log(bag)
    (tmp_path / "elsewhere.db3").write_bytes(b"")
    (tmp_path / "elsewhere.db3").rename(bag / "bag.db3")
    with pytest.raises(CorruptLogError, match=r"bag\.db3: the storage file of the bag is empty"):
        open_log(bag)


def test_invalid_metadata_yaml(tmp_path: Path) -> None:
    bag = write_ros2_bag(tmp_path / "bag", known_ros_messages()[:20])
    (bag / "metadata.yaml").write_text("just: [a, list\n")
    with pytest.raises(CorruptLogError, match=r"metadata\.yaml: not a valid rosbag2 metadata file"):
        open_log(bag)


def test_sqlite_database_that_is_not_a_bag(tmp_path: Path) -> None:
    db = tmp_path / "other.db3"
    con = sqlite3.connect(db)
    con.execute("CREATE TABLE t (x INTEGER)")
    con.commit()
    con.close()
    with pytest.raises(CorruptLogError, match=r"other\.db3: the ROS 2 bag cannot be read"):
        open_log(db)


def test_cut_db3_is_a_clear_error(tmp_path: Path) -> None:
    bag = write_ros2_bag(tmp_path / "bag", known_ros_messages(), storage="sqlite3")
    data = (bag / "bag.db3").read_bytes()
    cut = tmp_path / "cut.db3"
    cut.write_bytes(data[: len(data) // 3])
    with pytest.raises(
        CorruptLogError,
        match=rf"cut\.db3: the SQLite storage is cut: .* \({len(data):,} bytes\) but the file has {len(data) // 3:,} bytes",
    ):
        open_log(cut)
    (bag / "bag.db3").write_bytes(data[: len(data) // 2])
    with pytest.raises(CorruptLogError, match=r"bag\.db3: the SQLite storage is cut"):
        open_log(bag)


def test_reader_can_be_called_directly_on_a_mcap_storage_file(tmp_path: Path) -> None:
    bag = write_ros2_bag(tmp_path / "bag", known_ros_messages(), storage="mcap")
    assert guess_format(bag / "bag.mcap") == "mcap"  # a bare .mcap is an MCAP file
    log: FlightLog = Ros2BagReader().read(bag / "bag.mcap")
    assert log.format == "ros2"
    assert sum(t.count for t in log.topics) == len(known_ros_messages())


def test_a_bag_with_nothing_mapped_warns_but_is_no_pose_source(tmp_path: Path) -> None:
    """No battery and no pose either: the warning says so, and the reader claims no pose-source role."""
    msgs = [
        RosMessage(
            topic="/lab/notes",  # a type no mapping rule reads
            msgtype="std_msgs/msg/String",
            log_time_ns=START_NS + i * 20_000_000,
            data={"data": f"note {i}"},
        )
        for i in range(20)
    ]
    log = open_log(write_ros1_bag(tmp_path / "lab.bag", msgs))
    assert not log.streams
    assert any("no battery data" in w and "no pose, attitude or IMU data either" in w for w in log.warnings)
    assert log.pose_source_note == ""
