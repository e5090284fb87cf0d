"""MCAP adapter: the shared contract, the real corpus file, message types, signs, frames and damage."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotequil_logs.errors import ConfigError, CorruptLogError, InputFileError
from rotequil_logs.frames import rotate, tilt_deg, yaw_deg
from rotequil_logs.ingest import guess_format, open_log
from rotequil_logs.ingest.mcap import McapReader
from rotequil_logs.sim.ros_writers import (
    RosMessage,
    battery_state,
    imu,
    mavros_state,
    odometry,
    pose_stamped,
    px4_battery_status,
    px4_vehicle_attitude,
    px4_vehicle_local_position,
    px4_vehicle_odometry,
    write_mcap_ros2,
)
from rotequil_logs.streams import FlightLog

from .contract import ReaderContract
from .known_flight import KNOWN

#: Unix time of KNOWN's t = 0 in the ROS recordings (2023-11-14).
START_NS = 1_700_000_000 * 10**9
G = 9.81


def _ns(t_s: float) -> int:
    return START_NS + round(t_s * 1e9)


def known_ros_messages(ns: str = "/mavros", *, start_ns: int = START_NS) -> list[RosMessage]:
    """KNOWN in ROS conventions: mavros battery (negative current), odometry (body twist), IMU, state."""
    t = KNOWN.t_s
    tb = KNOWN.t_battery_s
    pos = KNOWN.position_enu_m(t)
    vel = KNOWN.velocity_enu_m_s(t)
    q = KNOWN.q_enu_flu(t)
    roll_rate = np.radians(8.0 * 0.5 * np.cos(0.5 * t))
    msgs: list[RosMessage] = []
    for ti, v, i in zip(tb, KNOWN.voltage_v(tb), KNOWN.current_a(tb), strict=True):
        stamp = start_ns + round(ti * 1e9)
        msgs.append(
            RosMessage(
                f"{ns}/battery",
                "sensor_msgs/msg/BatteryState",
                stamp,
                battery_state(stamp, voltage_v=v, current_a=i, percentage=0.9),
            )
        )
    for k, ti in enumerate(t):
        stamp = start_ns + round(ti * 1e9)
        accel = rotate(np.array([q[k, 0], -q[k, 1], -q[k, 2], -q[k, 3]]), np.array([0.0, 0.0, G]))
        msgs.append(
            RosMessage(
                f"{ns}/local_position/odom",
                "nav_msgs/msg/Odometry",
                stamp,
                odometry(stamp, pos[k], q[k], vel[k]),
            )
        )
        msgs.append(
            RosMessage(
                f"{ns}/imu/data", "sensor_msgs/msg/Imu", stamp, imu(stamp, q[k], [roll_rate[k], 0, 0], accel)
            )
        )
        msgs.append(
            RosMessage(
                f"{ns}/state",
                "mavros_msgs/msg/State",
                stamp,
                mavros_state(stamp, armed=bool(2 < ti < 18), mode="POSCTL" if ti < 15 else "AUTO.LAND"),
            )
        )
    return msgs


class CachedKnown(ReaderContract):
    """Write KNOWN once per class and give each test its own copy (writing is the slow part)."""

    @pytest.fixture(scope="class")
    @classmethod
    def known_master(cls, tmp_path_factory: pytest.TempPathFactory) -> Path:
        return cls().write_known(tmp_path_factory.mktemp(cls.format_name))

    @pytest.fixture
    def known_path(self, known_master: Path, tmp_path: Path) -> Path:
        dst = tmp_path / known_master.name
        if known_master.is_dir():
            shutil.copytree(known_master, dst)
        else:
            shutil.copyfile(known_master, dst)
        return dst


class TestMcapContract(CachedKnown):
    format_name = "mcap"

    def write_known(self, directory: Path) -> Path:
        return write_mcap_ros2(directory / "known.mcap", known_ros_messages())


@pytest.fixture
def known_mcap(tmp_path: Path) -> FlightLog:
    return open_log(write_mcap_ros2(tmp_path / "known.mcap", known_ros_messages()))


# ----------------------------------------------------------------------------- real file


@pytest.fixture(scope="module")
def nav2_log(real_logs: Path) -> FlightLog:
    return open_log(real_logs / "mcap/nav2_turtlebot.mcap")


@pytest.mark.real_logs
def test_nav2_turtlebot_matches_facts(real_logs: Path, facts: dict[str, Any], nav2_log: FlightLog) -> None:
    key = "mcap/nav2_turtlebot.mcap"
    want = facts[key]
    path = real_logs / key
    assert guess_format(path) == "mcap"
    log = nav2_log
    assert log.format == "mcap"
    assert log.duration_s == pytest.approx(want["duration_s"], abs=1e-6)
    assert {t.name: t.count for t in log.topics} == want["topics"]
    assert {t.name: t.type for t in log.topics} == want["topic_types"]
    assert sum(t.count for t in log.topics) == want["n_messages_total"]
    assert log.sha256 == want["sha256"]
    assert log.start_utc is not None
    assert log.start_utc.timestamp() == pytest.approx(want["first_timestamp_ns"] / 1e9, abs=1e-6)
    # no battery: a pose source, and it says so and from where
    assert want["battery"] is None
    assert not log.streams_of("battery")
    assert any("no battery data" in w and "local_position from /odom" in w for w in log.warnings)
    assert log.metadata["source_role"] == "pose"
    # /odom is the local position; its values are the reference reader's
    pos = log.stream("local_position")
    assert pos.provenance.topic == "/odom"
    ref = want["positions"]["/odom"]
    assert len(pos) == ref["n_samples"]
    for col, axis in (("x_m", "x"), ("y_m", "y"), ("z_m", "z")):
        for stat, f in (("min", np.min), ("mean", np.mean), ("max", np.max)):
            assert float(f(pos[col])) == pytest.approx(ref[axis][stat], abs=1e-6)
    # the odometry header stamps are simulation time: receive time is used, and the user is told
    assert pos.t_s[0] == pytest.approx(
        (ref["first_timestamp_ns"] - want["first_timestamp_ns"]) / 1e9, abs=1e-9
    )
    assert any("header stamps" in w and "/odom" in w for w in log.warnings)


@pytest.mark.real_logs
def test_nav2_info_document(facts: dict[str, Any], nav2_log: FlightLog) -> None:
    doc = nav2_log.summary()
    assert doc["format"] == "mcap"
    odom = next(t for t in doc["topics"] if t["name"] == "/odom")
    lo, hi = facts["mcap/nav2_turtlebot.mcap"]["topic_time_ranges_ns"]["/odom"]
    assert odom["rate_hz"] == pytest.approx((odom["count"] - 1) / ((hi - lo) / 1e9), rel=1e-6)
    assert odom["type"] == "nav_msgs/msg/Odometry"
    assert "local_position.x_m" in doc["signals"]


# ----------------------------------------------------------------------------- conventions


def test_imu_and_state_streams(known_mcap: FlightLog) -> None:
    acc = known_mcap.stream("imu")
    t = acc.t_s
    q = KNOWN.q_enu_flu(t)
    # specific force of a vehicle at rest is +g along world up, seen in the body frame
    world = rotate(q, np.stack([acc["accel_x_m_s2"], acc["accel_y_m_s2"], acc["accel_z_m_s2"]], axis=-1))
    np.testing.assert_allclose(world, np.tile([0.0, 0.0, G], (len(t), 1)), atol=1e-9)
    np.testing.assert_allclose(acc["gyro_x_rad_s"], np.radians(4.0 * np.cos(0.5 * t)), atol=1e-9)
    armed = known_mcap.stream("armed")
    np.testing.assert_array_equal(armed["armed"], ((armed.t_s > 2) & (armed.t_s < 18)).astype(float))
    mode = known_mcap.stream("flight_mode")
    names = [mode.labels["mode_id"][int(i)] for i in mode["mode_id"]]
    assert names[0] == "POSCTL"
    assert names[-1] == "AUTO.LAND"
    assert known_mcap.stream("battery[0]")["remaining_frac"] == pytest.approx(0.9, abs=1e-6)


def test_battery_current_sign_is_normalised_without_warning(known_mcap: FlightLog) -> None:
    bat = known_mcap.stream("battery[0]")
    assert bat.provenance.fields["current_a"] == "-current"
    np.testing.assert_allclose(bat["current_a"], KNOWN.current_a(KNOWN.t_battery_s), rtol=1e-6)
    assert not any("sign" in w for w in known_mcap.warnings)


def _battery_only(
    tmp_path: Path, current_raw: float, *, status: int = 2, moving: bool = False, nan: bool = False
) -> FlightLog:
    msgs = []
    for k in range(50):
        s = _ns(k * 0.2)
        b = battery_state(s, voltage_v=15.0, current_a=-current_raw, status=status)
        if nan:
            b["current"] = math.nan
        msgs.append(RosMessage("/battery", "sensor_msgs/msg/BatteryState", s, b))
        if moving:
            msgs.append(
                RosMessage(
                    "/pose",
                    "geometry_msgs/msg/PoseStamped",
                    s,
                    pose_stamped(s, [k * 0.2, 0, 1], [1, 0, 0, 0]),
                )
            )
    return open_log(write_mcap_ros2(tmp_path / f"b{current_raw}_{status}_{moving}_{nan}.mcap", msgs))


def test_positive_battery_state_current_while_moving_warns(tmp_path: Path) -> None:
    log = _battery_only(tmp_path, current_raw=8.0, status=0, moving=True)
    bat = log.stream("battery[0]")
    assert np.all(bat["current_a"] == -8.0)  # the sign rule is applied, never silently flipped back
    (w,) = [w for w in log.warnings if "sign-reversed" in w]
    assert "while the vehicle moves" in w
    assert "/battery" in w


def test_positive_current_with_discharging_status_warns(tmp_path: Path) -> None:
    log = _battery_only(tmp_path, current_raw=8.0, status=2)
    assert any("sign-reversed" in w and "DISCHARGING" in w for w in log.warnings)


def test_negative_battery_state_current_does_not_warn(tmp_path: Path) -> None:
    log = _battery_only(tmp_path, current_raw=-8.0, status=2, moving=True)
    assert np.all(log.stream("battery[0]")["current_a"] == 8.0)
    assert not any("sign" in w for w in log.warnings)


def test_nan_battery_fields_are_unmeasured(tmp_path: Path) -> None:
    log = _battery_only(tmp_path, current_raw=-8.0, nan=True)
    bat = log.stream("battery[0]")
    assert np.isnan(bat["current_a"]).all()
    assert np.isnan(bat["remaining_frac"]).all()
    assert bat["voltage_v"] == pytest.approx(15.0)
    assert "battery[0].current_a" not in log.signals()


def test_header_stamps_used_when_sane_else_receive_time(tmp_path: Path) -> None:
    msgs = []
    for k in range(20):
        recv = _ns(k * 0.1)
        sane = recv - 30_000_000  # stamped 30 ms before it was received
        msgs.append(
            RosMessage(
                "/a/pose", "geometry_msgs/msg/PoseStamped", recv, pose_stamped(sane, [k, 0, 0], [1, 0, 0, 0])
            )
        )
        msgs.append(
            RosMessage(
                "/b/mavros/battery",
                "sensor_msgs/msg/BatteryState",
                recv,
                battery_state(0, voltage_v=12, current_a=1),
            )
        )
    log = open_log(write_mcap_ros2(tmp_path / "stamps.mcap", msgs))
    pos = log.stream("local_position")
    np.testing.assert_allclose(pos.t_s, np.arange(20) * 0.1 - 0.03, atol=1e-9)
    bat = log.stream("battery[0]")
    np.testing.assert_allclose(bat.t_s, np.arange(20) * 0.1, atol=1e-9)  # stamp 0 is not a time
    assert log.duration_s == pytest.approx(1.9)


def test_px4_bridge_messages_are_converted_from_ned_frd(tmp_path: Path) -> None:
    t = KNOWN.t_s
    tb = KNOWN.t_battery_s
    ned = KNOWN.position_ned_m(t)
    vned = KNOWN.velocity_ned_m_s(t)
    q = KNOWN.q_ned_frd(t)
    msgs = [
        RosMessage(
            "/fmu/out/battery_status",
            "px4_msgs/msg/BatteryStatus",
            _ns(ti),
            px4_battery_status(int(ti * 1e6), voltage_v=float(v), current_a=float(i)),
        )
        for ti, v, i in zip(tb, KNOWN.voltage_v(tb), KNOWN.current_a(tb), strict=True)
    ]
    for k, ti in enumerate(t):
        us = KNOWN.t0_us + int(ti * 1e6)  # PX4 boot time: not a usable clock, receive time is used
        msgs.append(
            RosMessage(
                "/fmu/out/vehicle_local_position",
                "px4_msgs/msg/VehicleLocalPosition",
                _ns(ti),
                px4_vehicle_local_position(us, ned[k], vned[k]),
            )
        )
        msgs.append(
            RosMessage(
                "/fmu/out/vehicle_attitude",
                "px4_msgs/msg/VehicleAttitude",
                _ns(ti),
                px4_vehicle_attitude(us, q[k]),
            )
        )
    log = open_log(write_mcap_ros2(tmp_path / "px4.mcap", msgs))
    bat = log.stream("battery[0]")
    np.testing.assert_allclose(bat["current_a"], KNOWN.current_a(tb), rtol=1e-6)
    pos = log.stream("local_position")
    np.testing.assert_allclose(
        np.stack([pos["x_m"], pos["y_m"], pos["z_m"]], -1), KNOWN.position_enu_m(t), atol=1e-5
    )
    np.testing.assert_allclose(
        np.stack([pos["vx_m_s"], pos["vy_m_s"], pos["vz_m_s"]], -1), KNOWN.velocity_enu_m_s(t), atol=1e-5
    )
    att = log.stream("attitude")
    qa = np.stack([att["qw"], att["qx"], att["qy"], att["qz"]], axis=-1)
    np.testing.assert_allclose(yaw_deg(qa), KNOWN.yaw_enu_deg(t), atol=1e-3)
    np.testing.assert_allclose(tilt_deg(qa), KNOWN.tilt_deg(t), atol=1e-3)
    # the roll is about the same physical axis: body x (forward) is the same in FRD and FLU
    np.testing.assert_allclose(rotate(qa, [1.0, 0, 0]), rotate(KNOWN.q_enu_flu(t), [1.0, 0, 0]), atol=1e-5)


def test_px4_odometry_body_frame_velocity_is_rotated_to_enu(tmp_path: Path) -> None:
    t = KNOWN.t_s
    ned = KNOWN.position_ned_m(t)
    vned = KNOWN.velocity_ned_m_s(t)
    q = KNOWN.q_ned_frd(t)
    msgs = [
        RosMessage(
            "/fmu/out/vehicle_odometry",
            "px4_msgs/msg/VehicleOdometry",
            _ns(ti),
            px4_vehicle_odometry(int(ti * 1e6), ned[k], q[k], vned[k], body_frame_velocity=True),
        )
        for k, ti in enumerate(t)
    ]
    log = open_log(write_mcap_ros2(tmp_path / "odom.mcap", msgs))
    pos = log.stream("local_position")
    np.testing.assert_allclose(
        np.stack([pos["vx_m_s"], pos["vy_m_s"], pos["vz_m_s"]], -1), KNOWN.velocity_enu_m_s(t), atol=1e-5
    )
    att = log.stream("attitude")
    np.testing.assert_allclose(
        yaw_deg(np.stack([att[c] for c in ("qw", "qx", "qy", "qz")], -1)), KNOWN.yaw_enu_deg(t), atol=1e-3
    )


def test_json_encoded_messages_are_decoded(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "json.mcap"
    with path.open("wb") as fh:
        w: Any = Writer(fh)
        w.start(profile="", library="test")
        sid = w.register_schema("sensor_msgs/msg/BatteryState", "jsonschema", b"{}")
        cid = w.register_channel("/battery", "json", sid)
        for k in range(5):
            s = _ns(k * 0.5)
            data = {
                "header": {"stamp": {"sec": s // 10**9, "nanosec": s % 10**9}},
                "voltage": 12.5,
                "current": -2.0,
            }
            w.add_message(cid, log_time=s, publish_time=s, data=json.dumps(data).encode())
        w.finish()
    bat = open_log(path).stream("battery[0]")
    assert len(bat) == 5
    assert bat["current_a"] == pytest.approx(2.0)
    np.testing.assert_allclose(bat.t_s, np.arange(5) * 0.5)


def test_mapping_override_comes_first(tmp_path: Path) -> None:
    user = tmp_path / "user.toml"
    user.write_text(
        '[[stream]]\nkind = "battery"\ntopic = "/mavros/battery"\n[stream.columns]\n'
        'voltage_v = "voltage"\ncurrent_a = "current"\n'
    )
    path = write_mcap_ros2(tmp_path / "k.mcap", known_ros_messages())
    log = McapReader(mapping=user).read(path)
    bat = log.stream("battery[0]")
    assert bat.provenance.fields["current_a"] == "current"
    assert np.nanmean(bat["current_a"]) < 0  # the user's rule (no negation) won over the packaged one
    bad = tmp_path / "bad.toml"
    bad.write_text("[bodies]\nvehicle_patterns = ['/(?P<body>x)/']\n")
    with pytest.raises(ConfigError, match="vehicle"):
        McapReader(mapping=bad).read(path)


def test_stream_filter(tmp_path: Path) -> None:
    log = open_log(write_mcap_ros2(tmp_path / "k.mcap", known_ros_messages()), streams={"battery"})
    assert set(log.streams) == {"battery[0]"}
    assert sum(t.count for t in log.topics) == len(known_ros_messages())


# ----------------------------------------------------------------------------- damage


def test_cut_mcap_with_several_chunks_reads_up_to_the_cut(tmp_path: Path) -> None:
    msgs = known_ros_messages()
    full = write_mcap_ros2(tmp_path / "full.mcap", msgs, chunk_size=4096)
    cut = tmp_path / "cut.mcap"
    data = full.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    log = open_log(cut)
    (w,) = [w for w in log.warnings if "cut" in w]
    assert f"of {len(data) // 2:,}" in w and "bytes" in w
    n = sum(t.count for t in log.topics)
    assert 0 < n < len(msgs)
    assert 5.0 < log.duration_s < KNOWN.duration_s


def test_wrong_magic(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAX0\r\n" + b"\0" * 100)
    with pytest.raises(CorruptLogError, match=r"bad\.mcap: not an MCAP file"):
        open_log(bad)
    with pytest.raises(CorruptLogError, match="not an MCAP file"):
        open_log(bad, format="mcap")


def test_cut_in_the_first_chunk_is_a_clear_error(tmp_path: Path) -> None:
    full = write_mcap_ros2(tmp_path / "full.mcap", known_ros_messages())
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[:200])
    with pytest.raises(CorruptLogError, match=r"cut\.mcap: the MCAP file is damaged or cut before its first"):
        open_log(cut)


def test_empty_and_magic_only(tmp_path: Path) -> None:
    empty = tmp_path / "e.mcap"
    empty.write_bytes(b"")
    with pytest.raises(InputFileError, match=r"e\.mcap: the file is empty"):
        open_log(empty)
    with pytest.raises(CorruptLogError, match=r"e\.mcap: the file is empty"):
        McapReader().read(empty)
    magic = tmp_path / "m.mcap"
    magic.write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(CorruptLogError, match=r"m\.mcap: the MCAP file is damaged or cut"):
        open_log(magic)
