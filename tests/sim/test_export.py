"""Exporters: the registry, PX4 conventions in the ULog (read back with pyulog), truth.json."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.frames import ned_frd_to_enu_flu
from rotequil_logs.sim.export import (
    EXPORTERS,
    ExportResult,
    UnknownOutputFormatError,
    WriterUnavailableError,
    enu_flu_to_ned_frd,
    export_flight,
    get_exporter,
)
from rotequil_logs.sim.flight import FlightSim, simulate_flight

EXPECTED_TOPICS = {
    "battery_status",
    "esc_status",
    "vehicle_attitude",
    "vehicle_local_position",
    "vehicle_thrust_setpoint",
    "vehicle_status",
    "vehicle_land_detected",
    "sensor_gps",
}


def test_registry_names_every_cli_format() -> None:
    from rotequil_logs.cli.simulate import FORMATS

    assert tuple(EXPORTERS) == FORMATS
    assert get_exporter("ulog").suffix == ".ulg"
    with pytest.raises(UnknownOutputFormatError, match="unknown output format 'csv'; choose one of ulog"):
        get_exporter("csv")


def test_missing_writer_module_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "rotequil_logs.sim.dataflash_writer", None)  # import now fails
    with pytest.raises(
        WriterUnavailableError, match="format dataflash writer not available yet: this installation has no"
    ):
        get_exporter("bin").check()


def test_quaternion_conversion_inverts_the_readers() -> None:
    rng = np.random.default_rng(2)
    q = rng.normal(size=(100, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    np.testing.assert_allclose(ned_frd_to_enu_flu(enu_flu_to_ned_frd(q)), q, atol=1e-12)


def test_ulog_opens_in_pyulog_with_px4_conventions(
    rotating_flight: FlightSim, rotating_export: ExportResult
) -> None:
    from pyulog import ULog

    for lg in [x for x in rotating_export.logs if x.kind == "vehicle"]:
        assert lg.vehicle is not None
        v = rotating_flight.vehicle(lg.vehicle)
        ulog = ULog(str(lg.path))
        topics = {d.name for d in ulog.data_list}
        assert topics == EXPECTED_TOPICS
        assert ulog.msg_info_dict["sys_uuid"] == lg.vehicle
        assert ulog.initial_parameters["BAT1_N_CELLS"] == 4
        # header time = first sample = boot clock at the log's start
        assert ulog.start_timestamp == round((v.boot_time_s + v.log_start_s) * 1e6)
        pos = ulog.get_dataset("vehicle_local_position").data
        att = ulog.get_dataset("vehicle_attitude").data
        t_us = pos["timestamp"].astype(np.int64)
        t_sim = t_us / 1e6 - v.boot_time_s
        k = np.searchsorted(v.t_s, t_sim - 1e-7)
        np.testing.assert_allclose(t_sim, v.t_s[k], atol=1e-6)
        # NED: x north, y east, z down
        est = v.est_position_m[k]
        np.testing.assert_allclose(pos["x"], est[:, 1], atol=1e-5)
        np.testing.assert_allclose(pos["y"], est[:, 0], atol=1e-5)
        np.testing.assert_allclose(pos["z"], -est[:, 2], atol=1e-5)
        np.testing.assert_allclose(pos["vz"], -v.est_velocity_m_s[k, 2], atol=1e-5)
        q_ned = np.stack([att[f"q[{j}]"] for j in range(4)], axis=1).astype(np.float64)
        np.testing.assert_allclose(ned_frd_to_enu_flu(q_ned), v.est_attitude_q[k], atol=1e-6)
        bat = ulog.get_dataset("battery_status").data
        np.testing.assert_allclose(bat["current_a"], v.battery_log.current_a, atol=1e-5)
        np.testing.assert_allclose(bat["voltage_v"], v.battery_log.voltage_v, atol=1e-5)
        assert bat["timestamp"].size == v.battery_log.t_s.size
        thrust = ulog.get_dataset("vehicle_thrust_setpoint").data["xyz[2]"]
        assert thrust.max() <= 0.0 and thrust.min() < -0.3  # up is -z in FRD
        texts = [m.message for m in ulog.logged_messages]
        assert any("Takeoff detected" in m for m in texts) and any("Landing detected" in m for m in texts)


def test_truth_json_beside_the_logs(rotating_flight: FlightSim, rotating_export: ExportResult) -> None:
    truth = json.loads(rotating_export.truth_path.read_text())
    out = rotating_export.truth_path.parent
    assert truth["flight"] == "rot_b45" and truth["mode"] == "rotating" and truth["beta_deg"] == 45.0
    assert truth["omega_rad_s"] == pytest.approx(truth["omega_star_rad_s"])
    assert truth["tilt_deg"] == pytest.approx(0.0, abs=1e-9)
    for name, v in truth["vehicles"].items():
        assert (out / v["log"]).is_file()
        assert [p["name"] for p in v["phases"]] == [
            "ground",
            "takeoff",
            "spinup",
            "hover",
            "spindown",
            "landing",
            "ground",
        ]
        assert v["phases"][0]["start_s"] == 0.0
        assert v["phases"][-1]["end_s"] == pytest.approx(v["log_duration_s"])
        sensor = rotating_flight.vehicle(name).hardware.current_sensor
        assert v["calibration"]["slope"] == sensor.slope and v["calibration"]["offset_a"] == sensor.offset_a
        w = v["window"]
        hover = next(p for p in v["phases"] if p["name"] == "hover")
        assert w["end_s"] == pytest.approx(hover["end_s"]) and w["last_s"] == 8.0  # hover shorter than 20 s
        assert w["propulsion_power_w"] == pytest.approx(w["electrical_power_w"] - w["idle_power_w"], rel=1e-9)
        assert v["idle_power_w"] == w["idle_power_w"]
        assert truth["clock_offsets"]["offsets_s"][name] == v["log_start_sim_s"]
    assert truth["vehicles"]["quad1"]["idle_power_w"] != truth["vehicles"]["quad2"]["idle_power_w"]


def test_one_vehicle_only(tmp_path: Path) -> None:
    sim = simulate_flight("static", 30.0, hover_s=1.0, seed=2)
    result = export_flight(sim, tmp_path, vehicles=["quad2"], stem="solo")
    assert [p.name for p in sorted(tmp_path.iterdir())] == ["solo_quad2.ulg", "truth.json"]
    truth = json.loads(result.truth_path.read_text())
    assert list(truth["vehicles"]) == ["quad2"]
