"""The DataFlash, tlog, MCAP, ROS 1 and ROS 2 exporters: their reference readers, and open_log against truth.

One rotating flight (the session's ``rotating_flight``, β = 45°, 8 s hover, with motion capture) is
written in every format; each file is then read twice: by the format's reference reader
(pymavlink DFReader / mavutil, the mcap reader, rosbags AnyReader) to check the format's own
conventions, and by :func:`rotequil_logs.ingest.open_log` to check that the canonical streams give
back what ``truth.json`` says, on each log's own clock.
"""

from __future__ import annotations

import functools
import itertools
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotequil_logs.errors import RotequilError
from rotequil_logs.frames import ned_frd_to_enu_flu, tilt_deg, yaw_deg
from rotequil_logs.ingest import open_log
from rotequil_logs.sim.export import (
    ExportResult,
    UnknownOutputFormatError,
    WriterUnavailableError,
    enu_flu_to_ned_frd,
    enu_to_ned,
    export_flight,
    get_exporter,
    ros2_exporter,
)
from rotequil_logs.sim.export_formats import ROS_TOPICS, TLOG_SYSTEM_IDS, quat_to_euler_zyx
from rotequil_logs.sim.flight import FlightSim, VehicleTrack, time_weighted_mean
from rotequil_logs.streams import FlightLog, Stream

#: Every exporter besides ULog; "ros2-mcap" is the ROS 2 bag with mcap storage.
FORMATS = ("dataflash", "tlog", "mcap", "ros1", "ros2", "ros2-mcap")
ROS_FORMATS = frozenset({"mcap", "ros1", "ros2", "ros2-mcap"})
#: open_log's format name for each exporter.
READER = {
    "dataflash": "dataflash",
    "tlog": "tlog",
    "mcap": "mcap",
    "ros1": "ros1",
    "ros2": "ros2",
    "ros2-mcap": "ros2",
}


@dataclass
class Exported:
    fmt: str
    flight: FlightSim
    result: ExportResult
    truth: dict[str, Any]
    logs: dict[str, FlightLog]

    def vehicle_log(self, name: str) -> Path:
        return next(lg.path for lg in self.result.logs if lg.kind == "vehicle" and lg.vehicle == name)

    @functools.cached_property
    def mocap(self) -> FlightLog:
        return open_log(next(lg.path for lg in self.result.logs if lg.kind == "mocap"))


class Exports:
    """The flight in each format, written and read once per module (on first use)."""

    def __init__(self, flight: FlightSim, root: Path) -> None:
        self.flight, self.root, self._done = flight, root, dict[str, Exported]()

    def __call__(self, fmt: str) -> Exported:
        if fmt not in self._done:
            out = self.root / fmt
            # mocap: the ROS formats write their own; dataflash shows the ROS 1 bag fallback (tlog's is the same)
            mocap = fmt != "tlog"
            if fmt == "ros2-mcap":
                result = export_flight(self.flight, out, format="ros2", mocap=True, ros2_storage="mcap")
            else:
                result = export_flight(self.flight, out, format=fmt, mocap=mocap)
            truth = json.loads(result.truth_path.read_text())
            logs = {
                lg.vehicle: open_log(lg.path) for lg in result.logs if lg.kind == "vehicle" and lg.vehicle
            }
            self._done[fmt] = Exported(fmt, self.flight, result, truth, logs)
        return self._done[fmt]


@pytest.fixture(scope="module")
def exports(rotating_flight: FlightSim, tmp_path_factory: pytest.TempPathFactory) -> Exports:
    return Exports(rotating_flight, tmp_path_factory.mktemp("export"))


@pytest.fixture(params=FORMATS)
def exported(request: pytest.FixtureRequest, exports: Exports) -> Exported:
    return exports(request.param)


def _vehicles(ex: Exported) -> Iterator[tuple[VehicleTrack, FlightLog, dict[str, Any]]]:
    assert sorted(ex.logs) == ["quad1", "quad2"]
    for name, log in ex.logs.items():
        yield ex.flight.vehicle(name), log, ex.truth["vehicles"][name]


def _span(truth: dict[str, Any], name: str) -> tuple[float, float]:
    p = next(p for p in truth["phases"] if p["name"] == name)
    return float(p["start_s"]), float(p["end_s"])


def _grid_index(v: VehicleTrack, t_sim: np.ndarray) -> np.ndarray:
    """Index of the simulation sample each log sample was taken from (they lie on the grid)."""
    k = np.clip(np.searchsorted(v.t_s, t_sim - 1e-4), 0, v.t_s.size - 1)
    assert np.abs(v.t_s[k] - t_sim).max() < 1e-3  # sample times survive the format (µs, ms or ns)
    return k


def _held(s: Stream, column: str, t: np.ndarray) -> np.ndarray:
    """Sample-and-hold value of a state stream at times ``t`` (NaN before its first sample)."""
    i = np.searchsorted(s.t_s, t, side="right") - 1
    out = s[column][np.clip(i, 0, len(s) - 1)].astype(np.float64)
    out[i < 0] = np.nan
    return out


# ----------------------------------------------------------------------------- open_log vs truth
def test_files_read_as_their_format(exported: Exported) -> None:
    vehicle_logs = [lg for lg in exported.result.logs if lg.kind == "vehicle"]
    assert [lg.vehicle for lg in vehicle_logs] == ["quad1", "quad2"]
    for lg in vehicle_logs:
        assert exported.logs[str(lg.vehicle)].format == READER[exported.fmt]
        assert lg.path.name == f"rot_b45_{lg.vehicle}{get_exporter(lg.format).suffix}"
    mocap = [lg for lg in exported.result.logs if lg.kind == "mocap"]
    if exported.fmt == "tlog":
        assert not mocap  # not asked for
        return
    # the ROS formats record motion capture themselves, the others in a ROS 1 bag
    want = exported.fmt.split("-")[0] if exported.fmt in ROS_FORMATS else "ros1"
    assert [lg.format for lg in mocap] == [want] and exported.mocap.format == READER[want]
    assert sorted(s for s in exported.mocap.streams if s.startswith("pose[")) == [
        "pose[payload]",
        "pose[quad1]",
        "pose[quad2]",
    ]
    assert not exported.result.skipped


def test_battery_truth_is_recovered(exported: Exported) -> None:
    """Time-weighted means of the logged (reported) current and voltage equal the truth's.

    Tolerances: MAVLink stores mV and cA (a mean error below 1 mV / 1 mA over ~450 samples);
    the other formats store float32 or float64 (1e-5 relative).
    """
    quantised = exported.fmt == "tlog"
    for v, log, truth in _vehicles(exported):
        bat = log.streams_of("battery")[0]
        t, volt, cur = bat.t_s, bat["voltage_v"], bat["current_a"]
        logged = truth["battery"]["logged"]
        assert len(bat) == logged["samples"] == v.battery_log.t_s.size
        assert time_weighted_mean(t, volt) == pytest.approx(
            logged["voltage_mean_v"], abs=1e-3 if quantised else 1e-4
        )
        assert time_weighted_mean(t, cur) == pytest.approx(
            logged["current_mean_a"], abs=1e-3 if quantised else 1e-5
        )
        assert np.trapezoid(volt * cur, t) / 3600.0 == pytest.approx(logged["energy_wh"], rel=1e-3)
        assert np.nanmin(cur[len(cur) // 3 : 2 * len(cur) // 3]) > 1.0  # discharging is positive
        cal = truth["calibration"]
        true = truth["battery"]["true"]
        calibrated = cal["slope"] * cur + cal["offset_a"]
        assert time_weighted_mean(t, calibrated) == pytest.approx(true["current_mean_a"], rel=5e-3)
        assert abs(time_weighted_mean(t, cur) / true["current_mean_a"] - 1.0) > 0.01
        # the log's span and absolute time are the truth's
        assert log.duration_s == pytest.approx(truth["log_duration_s"], abs=1e-5)
        assert t[0] == pytest.approx(0.0, abs=1e-5)
        assert log.start_utc is not None
        assert log.start_utc.timestamp() == pytest.approx(
            exported.flight.utc_at(truth["log_start_sim_s"]).timestamp(), abs=1e-3
        )


def test_positions_and_attitude_are_enu_flu(exported: Exported) -> None:
    flight = exported.flight
    for v, log, truth in _vehicles(exported):
        pos = log.stream("local_position")
        k = _grid_index(v, pos.t_s + truth["log_start_sim_s"])
        xyz = np.stack([pos["x_m"], pos["y_m"], pos["z_m"]], axis=1)
        assert np.abs(xyz - v.position_m[k]).max() < 0.02  # estimator noise 2 mm
        np.testing.assert_allclose(xyz, v.est_position_m[k], atol=1e-4)  # float32 positions
        vel = np.stack([pos["vx_m_s"], pos["vy_m_s"], pos["vz_m_s"]], axis=1)
        np.testing.assert_allclose(vel, v.est_velocity_m_s[k], atol=1e-4)
        att = log.stream("attitude")
        ka = _grid_index(v, att.t_s + truth["log_start_sim_s"])
        q = np.stack([att["qw"], att["qx"], att["qy"], att["qz"]], axis=1)
        # DataFlash keeps centidegree Euler angles: 0.01 deg is 1e-4 in the quaternion
        dq = np.minimum(
            np.abs(q - v.est_attitude_q[ka]).max(axis=1), np.abs(q + v.est_attitude_q[ka]).max(axis=1)
        )
        assert dq.max() < (2e-4 if exported.fmt == "dataflash" else 1e-6)
        w = truth["window"]
        m = (att.t_s >= w["start_s"]) & (att.t_s <= w["end_s"])
        assert m.sum() > 100
        assert float(np.mean(tilt_deg(q[m]))) == pytest.approx(w["tilt_deg"], abs=0.1)
        # body x points radially outward from the payload
        radial = v.position_m[ka[m]] - flight.payload_position_m[ka[m]]
        diff = (yaw_deg(q[m]) - np.degrees(np.arctan2(radial[:, 1], radial[:, 0])) + 180.0) % 360.0 - 180.0
        assert np.abs(diff).mean() < 0.5 and np.abs(diff).max() < 3.0
        # counter-clockwise orbit (ω about +z) in hover, at 1 m + ℓ cos β
        hover = _span(truth, "hover")
        hm = (pos.t_s > hover[0]) & (pos.t_s < hover[1])
        assert (xyz[hm, 0] * vel[hm, 1] - xyz[hm, 1] * vel[hm, 0] > 0).mean() > 0.99
        assert pos["z_m"][hm].mean() == pytest.approx(1.0 + math.cos(math.radians(45.0)), abs=0.02)
        assert np.abs(pos["z_m"][pos.t_s < _span(truth, "takeoff")[0]]).max() < 0.01


def test_phases_and_states_are_consistent_with_the_log(exported: Exported) -> None:
    sched = exported.flight.plan.schedule()
    for _v, log, truth in _vehicles(exported):
        start = truth["log_start_sim_s"]
        phases = truth["phases"]
        assert phases[0]["start_s"] == 0.0 and phases[-1]["end_s"] == pytest.approx(log.duration_s, abs=1e-5)
        assert all(a["end_s"] == b["start_s"] for a, b in itertools.pairwise(phases))
        assert [p["name"] for p in phases] == [
            "ground",
            "takeoff",
            "spinup",
            "hover",
            "spindown",
            "landing",
            "ground",
        ]
        takeoff, landing = _span(truth, "takeoff"), _span(truth, "landing")
        # arming: the log's rising and falling edges at the schedule's instants (heartbeats: 1 Hz)
        armed = log.stream("armed")
        on = armed["armed"] > 0.5
        rise = float(armed.t_s[np.argmax(on)])
        fall = float(armed.t_s[np.argmax(~on & (armed.t_s > rise))])
        assert sched.t_arm - start - 1e-3 <= rise <= sched.t_arm - start + 1.0
        assert sched.t_disarm - start - 1e-3 <= fall <= sched.t_disarm - start + 1.0
        assert rise < takeoff[0] and fall > landing[1]
        inside = np.linspace(takeoff[0], landing[1], 50)
        assert np.all(_held(armed, "armed", inside) == 1.0)
        # the land detector: off the floor within the take-off phase, back on it at the end of landing
        landed = log.stream("landed")
        air = landed["landed"] < 0.5
        first_air = float(landed.t_s[np.argmax(air)])
        touchdown = float(landed.t_s[np.argmax(~air & (landed.t_s > first_air))])
        assert takeoff[0] <= first_air <= takeoff[0] + 1.5
        assert landing[1] - 2.5 <= touchdown <= landing[1] + 1.0
        assert np.all(_held(landed, "landed", np.linspace(first_air + 1.0, touchdown - 1.0, 50)) == 0.0)
        # flight mode: the autopilot's offboard mode while armed
        mode = log.stream("flight_mode")
        names = mode.labels["mode_id"]
        hover_mid = np.array([sum(_span(truth, "hover")) / 2])
        want = "OFFBOARD" if exported.fmt in ROS_FORMATS else "GUIDED"
        assert names[int(_held(mode, "mode_id", hover_mid)[0])] == want
        if exported.fmt != "dataflash":  # DataFlash logs arming only on change; the others keep sending it
            assert armed["armed"][armed.t_s < rise].max() == 0.0


@pytest.mark.parametrize("fmt", [f for f in FORMATS if f != "tlog"])  # tlog's fallback is bin's
def test_mocap_recording_keeps_its_own_clock(exports: Exports, fmt: str) -> None:
    exported = exports(fmt)
    m = exported.truth["mocap"]
    log = exported.mocap
    q1 = exported.flight.vehicle("quad1")
    pose = log.stream("pose[quad1]")
    t_sim = (
        pose.t_s + m["offset_to_vehicle_s"]["quad1"] + exported.truth["clock_offsets"]["offsets_s"]["quad1"]
    )
    assert np.abs(pose["x_m"] - np.interp(t_sim, q1.t_s, q1.position_m[:, 0])).max() < 0.01
    assert log.start_utc is not None
    claimed = log.start_utc.timestamp() - exported.flight.start_utc.timestamp()
    assert claimed == pytest.approx(m["log_start_sim_s"] + m["clock_error_s"], abs=1e-5)


# ----------------------------------------------------------------------------- reference readers
@pytest.fixture(scope="module")
def reference(exports: Exports) -> dict[str, Path]:
    """quad1's log in every format."""
    return {fmt: exports(fmt).vehicle_log("quad1") for fmt in FORMATS}


def _path(reference: dict[str, Path], fmt: str) -> Path:
    return reference[fmt]


def test_dataflash_opens_in_dfreader_with_ardupilot_conventions(
    reference: dict[str, Path], rotating_flight: FlightSim
) -> None:
    from pymavlink import DFReader

    v = rotating_flight.vehicle("quad1")
    reader = DFReader.DFReader_binary(str(_path(reference, "dataflash")), zero_time_base=True)
    rows: dict[str, list[Any]] = {}
    while (m := reader.recv_msg()) is not None:
        rows.setdefault(m.get_type(), []).append(m)
    assert set(rows) >= {
        "FMT",
        "FMTU",
        "PARM",
        "MSG",
        "BAT",
        "ATT",
        "XKF1",
        "ESC",
        "GPS",
        "MODE",
        "ARM",
        "EV",
    }
    params = {m.Name: m.Value for m in rows["PARM"]}
    assert params["BATT_AMP_PERVLT"] == pytest.approx(17.0) and params["LOG_DISARMED"] == 1.0
    assert any(m.Message.startswith("ArduCopter V4") for m in rows["MSG"])
    # TimeUS: microseconds since boot
    bat = rows["BAT"]
    t_sim = np.array([m.TimeUS for m in bat]) / 1e6 - v.boot_time_s
    np.testing.assert_allclose(t_sim, v.battery_log.t_s, atol=1e-6)
    np.testing.assert_allclose([m.Curr for m in bat], v.battery_log.current_a, atol=1e-5)
    np.testing.assert_allclose([m.Volt for m in bat], v.battery_log.voltage_v, atol=1e-5)
    assert all(m.Inst == 0 for m in bat)
    # ATT: FRD->NED Euler angles in centidegrees, read back in degrees; yaw 0..360 from north
    att = rows["ATT"][::10]
    k = np.searchsorted(v.t_s, np.array([m.TimeUS for m in att]) / 1e6 - v.boot_time_s - 1e-4)
    eul = np.degrees(quat_to_euler_zyx(enu_flu_to_ned_frd(v.est_attitude_q[k])))
    np.testing.assert_allclose([m.Roll for m in att], eul[:, 0], atol=0.006)
    np.testing.assert_allclose([m.Pitch for m in att], eul[:, 1], atol=0.006)
    yaw = np.array([m.Yaw for m in att])
    assert yaw.min() >= 0.0 and yaw.max() < 360.0
    assert np.abs((yaw - eul[:, 2] + 180.0) % 360.0 - 180.0).max() < 0.006
    # XKF1: NED
    ekf = rows["XKF1"]
    k = np.searchsorted(v.t_s, np.array([m.TimeUS for m in ekf]) / 1e6 - v.boot_time_s - 1e-4)
    ned = enu_to_ned(v.est_position_m[k])
    for j, col in enumerate(("PN", "PE", "PD")):
        np.testing.assert_allclose([getattr(m, col) for m in ekf], ned[:, j], atol=1e-5)
    assert min(m.PD for m in ekf) < -1.5  # up is negative down
    assert {m.Id for m in rows["EV"]} == {10, 11, 18, 28} and [m.ArmState for m in rows["ARM"]] == [1, 0]
    assert [m.ModeNum for m in rows["MODE"]] == [5, 4, 5]  # LOITER, GUIDED while armed, LOITER
    assert {m.Instance for m in rows["ESC"]} == {0, 1, 2, 3}
    gps = rows["GPS"][0]
    assert gps.Status == 3 and gps.GWk > 2400


@pytest.fixture
def mavlink2(monkeypatch: pytest.MonkeyPatch) -> Any:
    from pymavlink import mavutil

    monkeypatch.setenv("MAVLINK20", "1")
    previous = mavutil.current_dialect
    mavutil.set_dialect("ardupilotmega")
    yield mavutil
    mavutil.set_dialect(previous)


def test_tlog_opens_in_mavutil_with_mavlink_conventions(
    reference: dict[str, Path], rotating_flight: FlightSim, mavlink2: Any
) -> None:
    v = rotating_flight.vehicle("quad1")
    conn = mavlink2.mavlink_connection(str(_path(reference, "tlog")))
    by_type: dict[str, list[Any]] = {}
    systems: set[tuple[int, int]] = set()
    while (m := conn.recv_match()) is not None:
        by_type.setdefault(m.get_type(), []).append(m)
        systems.add((m.get_srcSystem(), m.get_srcComponent()))
    conn.close()
    assert "BAD_DATA" not in by_type
    assert set(by_type) >= {
        "HEARTBEAT",
        "SYS_STATUS",
        "BATTERY_STATUS",
        "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED",
        "ESC_TELEMETRY_1_TO_4",
        "EXTENDED_SYS_STATE",
        "SYSTEM_TIME",
        "STATUSTEXT",
        "PARAM_VALUE",
    }
    assert systems == {(TLOG_SYSTEM_IDS["quad1"], 1), (255, 190)}  # the vehicle and the ground station
    utc0 = rotating_flight.start_utc.timestamp()
    sys_status = by_type["SYS_STATUS"]
    t_sim = np.array([m._timestamp for m in sys_status]) - utc0  # record stamps: Unix time
    np.testing.assert_allclose(t_sim, v.battery_log.t_s, atol=2e-6)
    mv = np.array([m.voltage_battery for m in sys_status])
    np.testing.assert_array_equal(mv, np.round(v.battery_log.voltage_v * 1000))  # mV
    ca = np.array([m.current_battery for m in sys_status])
    assert np.abs(ca - v.battery_log.current_a * 100).max() <= 0.5 + 1e-9  # cA
    bs = by_type["BATTERY_STATUS"]
    assert [m.voltages[0] for m in bs] == mv.tolist() and all(m.voltages[1] == 65535 for m in bs)
    hb = [m for m in by_type["HEARTBEAT"] if m.get_srcSystem() == 1]
    t_hb = np.array([m._timestamp for m in hb]) - utc0
    armed = np.array([bool(m.base_mode & 128) for m in hb])
    k = _grid_index(v, t_hb)
    np.testing.assert_array_equal(armed, v.armed[k])
    assert {m.custom_mode for m, a in zip(hb, armed, strict=True) if a} == {4}  # GUIDED
    att = by_type["ATTITUDE_QUATERNION"]
    k = _grid_index(v, np.array([m._timestamp for m in att]) - utc0)
    q = np.array([[m.q1, m.q2, m.q3, m.q4] for m in att])
    np.testing.assert_allclose(ned_frd_to_enu_flu(q), v.est_attitude_q[k], atol=1e-6)
    assert np.all(np.abs(np.array([m.time_boot_ms for m in att]) / 1e3 - v.boot_time_s - v.t_s[k]) < 1e-3)
    lp = by_type["LOCAL_POSITION_NED"]
    k = _grid_index(v, np.array([m._timestamp for m in lp]) - utc0)
    np.testing.assert_allclose([m.x for m in lp], v.est_position_m[k, 1], atol=1e-5)  # north
    np.testing.assert_allclose([m.z for m in lp], -v.est_position_m[k, 2], atol=1e-5)  # down


def _ros_expected(vehicle: str, rosout: str) -> dict[str, str]:
    types = {
        "battery": "sensor_msgs/msg/BatteryState",
        "pose": "geometry_msgs/msg/PoseStamped",
        "odom": "nav_msgs/msg/Odometry",
        "state": "mavros_msgs/msg/State",
        "extended_state": "mavros_msgs/msg/ExtendedState",
        "rosout": rosout,
    }
    return {ROS_TOPICS[k].format(v=vehicle): t for k, t in types.items()}


def _check_ros_values(msgs: dict[str, list[tuple[int, Any]]], v: VehicleTrack, utc0_ns: int) -> None:
    """BatteryState negative while discharging, header stamps in UTC ns, REP-103 poses."""
    bat = msgs["/quad1/mavros/battery"]
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in bat])
    np.testing.assert_array_equal(stamps, [t for t, _ in bat])  # recorded at their stamps
    np.testing.assert_allclose((stamps - utc0_ns) / 1e9, v.battery_log.t_s, atol=1e-6)
    np.testing.assert_allclose([m.current for _, m in bat], -v.battery_log.current_a, atol=1e-5)
    assert all(m.power_supply_status == 2 for _, m in bat)  # DISCHARGING
    pose = msgs["/quad1/mavros/local_position/pose"]
    t_sim = np.array([m.header.stamp.sec + m.header.stamp.nanosec / 1e9 for _, m in pose]) - utc0_ns / 1e9
    k = _grid_index(v, t_sim)
    np.testing.assert_allclose([m.pose.position.z for _, m in pose], v.est_position_m[k, 2], atol=1e-6)  # up
    np.testing.assert_allclose([m.pose.orientation.w for _, m in pose], v.est_attitude_q[k, 0], atol=1e-9)
    assert {m.header.frame_id for _, m in pose} == {"map"}
    state = msgs["/quad1/mavros/state"]
    assert {m.mode for _, m in state if m.armed} == {"OFFBOARD"}


def test_mcap_opens_in_the_mcap_reader(reference: dict[str, Path], rotating_flight: FlightSim) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    msgs: dict[str, list[tuple[int, Any]]] = {}
    with _path(reference, "mcap").open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and reader.get_header().profile == "ros2"
        types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            msgs.setdefault(channel.topic, []).append((message.log_time, decoded))
    assert types == _ros_expected("quad1", "rcl_interfaces/msg/Log")
    _check_ros_values(
        msgs, rotating_flight.vehicle("quad1"), round(rotating_flight.start_utc.timestamp()) * 10**9
    )


@pytest.mark.parametrize(
    ("fmt", "rosout"),
    [
        ("ros1", "rosgraph_msgs/msg/Log"),
        ("ros2", "rcl_interfaces/msg/Log"),
        ("ros2-mcap", "rcl_interfaces/msg/Log"),
    ],
)
def test_bags_open_in_rosbags_anyreader(
    reference: dict[str, Path], rotating_flight: FlightSim, fmt: str, rosout: str
) -> None:
    from rosbags.highlevel import AnyReader

    path = _path(reference, fmt)
    if fmt.startswith("ros2"):
        storage = {p.suffix for p in path.iterdir()}
        assert storage == {".yaml", ".mcap" if fmt == "ros2-mcap" else ".db3"}
    msgs: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == _ros_expected("quad1", rosout)
        for conn, t_ns, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
    _check_ros_values(
        msgs, rotating_flight.vehicle("quad1"), round(rotating_flight.start_utc.timestamp()) * 10**9
    )


# ----------------------------------------------------------------------------- registry
def test_missing_library_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "pymavlink" else real(name, *a)
    )
    with pytest.raises(
        WriterUnavailableError, match=r"format tlog writer not available: it needs .*pymavlink"
    ) as err:
        get_exporter("tlog").check()
    assert isinstance(err.value, RotequilError)
    get_exporter("bin").check()  # the DataFlash writer needs no third-party library


def test_ros2_storage_is_checked() -> None:
    assert ros2_exporter("mcap").description == "ROS 2 bag (mcap)"
    assert get_exporter("ros2").description == "ROS 2 bag (sqlite3)"
    with pytest.raises(UnknownOutputFormatError, match="unknown ROS 2 bag storage 'zip'"):
        ros2_exporter("zip")  # type: ignore[arg-type]


def test_rewriting_a_ros2_bag_replaces_it(rotating_flight: FlightSim, tmp_path: Path) -> None:
    first = export_flight(rotating_flight, tmp_path, format="ros2", vehicles=["quad2"])
    bag = first.logs[0].path
    (bag / "stale.txt").write_text("left over")
    export_flight(rotating_flight, tmp_path, format="ros2", vehicles=["quad2"], ros2_storage="mcap")
    assert sorted(p.suffix for p in bag.iterdir()) == [".mcap", ".yaml"]
    assert open_log(bag).stream("battery[0]")["current_a"].mean() > 0
