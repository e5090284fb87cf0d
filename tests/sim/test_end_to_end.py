"""simulate → ULog → open_log: the canonical streams give back what the simulator's truth says.

And, for every format: a campaign's bench data → ``rotequil-logs calibrate`` → ``rotequil-logs
ingest --calibration`` gives the simulator's calibration and hover power.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from rotequil_logs.frames import tilt_deg, yaw_deg
from rotequil_logs.ingest import open_log
from rotequil_logs.sim.export import ExportResult
from rotequil_logs.sim.flight import FlightSim, time_weighted_mean
from rotequil_logs.streams import FlightLog


def _logs(export: ExportResult) -> dict[str, tuple[FlightLog, dict[str, Any]]]:
    truth = json.loads(export.truth_path.read_text())
    out = {}
    for lg in export.logs:
        if lg.kind == "vehicle" and lg.vehicle:
            out[lg.vehicle] = (open_log(lg.path, format="ulog"), truth["vehicles"][lg.vehicle])
    return out


def _span(truth: dict[str, Any], name: str) -> tuple[float, float]:
    p = next(p for p in truth["phases"] if p["name"] == name)
    return float(p["start_s"]), float(p["end_s"])


def test_battery_truth_is_recovered(rotating_export: ExportResult) -> None:
    for log, truth in _logs(rotating_export).values():
        bat = log.stream("battery[0]")
        t, v, i = bat.t_s, bat["voltage_v"], bat["current_a"]
        logged = truth["battery"]["logged"]
        assert len(bat) == logged["samples"]
        assert time_weighted_mean(t, v) == pytest.approx(logged["voltage_mean_v"], rel=1e-6)
        assert time_weighted_mean(t, i) == pytest.approx(logged["current_mean_a"], rel=1e-5)
        assert np.trapezoid(v * i, t) / 3600.0 == pytest.approx(logged["energy_wh"], rel=1e-5)
        # the calibration in truth.json turns the reported current into the true one
        cal = truth["calibration"]
        true = truth["battery"]["true"]
        calibrated = cal["slope"] * i + cal["offset_a"]
        assert time_weighted_mean(t, calibrated) == pytest.approx(true["current_mean_a"], rel=5e-3)
        assert time_weighted_mean(t, v) == pytest.approx(true["voltage_mean_v"], rel=1e-3)
        assert np.trapezoid(v * calibrated, t) / 3600.0 == pytest.approx(true["energy_wh"], rel=5e-3)
        # and the uncalibrated current is measurably off
        assert abs(time_weighted_mean(t, i) / true["current_mean_a"] - 1.0) > 0.01
        assert log.duration_s == pytest.approx(truth["log_duration_s"], abs=1e-6)
        assert log.start_utc is not None and log.start_utc.isoformat() == truth["start_utc"].replace(
            ".000000", ""
        )


def test_hover_power_window_matches_truth(rotating_export: ExportResult) -> None:
    """Calibrated V·I over the truth's window, minus idle power, is the truth's propulsion power."""
    for log, truth in _logs(rotating_export).values():
        bat = log.stream("battery[0]")
        w = truth["window"]
        m = (bat.t_s >= w["start_s"]) & (bat.t_s <= w["end_s"])
        cal = truth["calibration"]
        power = bat["voltage_v"][m] * (cal["slope"] * bat["current_a"][m] + cal["offset_a"])
        measured = time_weighted_mean(bat.t_s[m], power) - truth["idle_power_w"]
        assert measured == pytest.approx(w["propulsion_power_w"], rel=0.01)
        assert w["propulsion_power_w"] > 1.2 * w["model_power_w"]  # the power train's losses


def test_positions_and_attitude_are_enu_flu(
    rotating_flight: FlightSim, rotating_export: ExportResult
) -> None:
    for name, (log, truth) in _logs(rotating_export).items():
        v = rotating_flight.vehicle(name)
        pos = log.stream("local_position")
        t_sim = pos.t_s + truth["log_start_sim_s"]
        k = np.searchsorted(v.t_s, t_sim - 1e-6)
        xyz = np.stack([pos["x_m"], pos["y_m"], pos["z_m"]], axis=1)
        assert np.abs(xyz - v.position_m[k]).max() < 0.02  # estimator noise is 2 mm
        vel = np.stack([pos["vx_m_s"], pos["vy_m_s"], pos["vz_m_s"]], axis=1)
        assert np.abs(vel - v.velocity_m_s[k]).max() < 0.1
        att = log.stream("attitude")
        q = np.stack([att["qw"], att["qx"], att["qy"], att["qz"]], axis=1)
        w = truth["window"]
        m = (att.t_s >= w["start_s"]) & (att.t_s <= w["end_s"])
        assert float(np.mean(tilt_deg(q[m]))) == pytest.approx(w["tilt_deg"], abs=0.1)
        # body x points radially outward from the payload (the tether's attachment plane)
        pk = np.searchsorted(rotating_flight.t_s, att.t_s[m] + truth["log_start_sim_s"] - 1e-6)
        radial = v.position_m[pk] - rotating_flight.payload_position_m[pk]
        expected = np.degrees(np.arctan2(radial[:, 1], radial[:, 0]))
        diff = (yaw_deg(q[m]) - expected + 180.0) % 360.0 - 180.0
        assert np.abs(diff).mean() < 0.5 and np.abs(diff).max() < 3.0  # gusts, estimator noise
        # the two vehicles face opposite ways and orbit counter-clockwise (ω about +z)
        hover = _span(truth, "hover")
        hm = (pos.t_s > hover[0]) & (pos.t_s < hover[1])
        angular = xyz[hm, 0] * vel[hm, 1] - xyz[hm, 1] * vel[hm, 0]
        assert (angular > 0).mean() > 0.99


def test_phases_are_consistent_with_the_log(rotating_export: ExportResult) -> None:
    for log, truth in _logs(rotating_export).values():
        landed = log.stream("landed")
        armed = log.stream("armed")
        thrust = log.stream("thrust_setpoint")
        pos = log.stream("local_position")
        takeoff, hover, landing = _span(truth, "takeoff"), _span(truth, "hover"), _span(truth, "landing")
        ground_before = _span(truth, "ground")
        air = landed["landed"] < 0.5
        first_air = float(landed.t_s[np.argmax(air)])
        last_air = float(landed.t_s[len(air) - 1 - np.argmax(air[::-1])])
        assert takeoff[0] <= first_air <= takeoff[0] + 1.0
        assert landing[1] - 2.0 <= last_air <= landing[1]
        m = (armed.t_s > takeoff[0]) & (armed.t_s < landing[1])
        assert armed["armed"][m].min() == 1.0
        assert armed["armed"][armed.t_s < ground_before[1] - 2.5].max() == 0.0
        # the thrust comes up at take-off, not before
        up = thrust["thrust_z_norm"] > 0.2
        assert takeoff[0] <= float(thrust.t_s[np.argmax(up)]) <= takeoff[0] + 0.5
        # hover at altitude: vehicles at 1 m + ℓ cos β above the floor
        hm = (pos.t_s > hover[0]) & (pos.t_s < hover[1])
        assert pos["z_m"][hm].mean() == pytest.approx(1.0 + np.cos(np.radians(45.0)), abs=0.02)
        gm = pos.t_s < takeoff[0]
        assert np.abs(pos["z_m"][gm]).max() < 0.01


def test_mocap_recording_with_its_clock(rotating_flight: FlightSim, rotating_export: ExportResult) -> None:
    mocap = [lg for lg in rotating_export.logs if lg.kind == "mocap"]
    if not mocap:
        pytest.skip(f"no mocap writer here: {rotating_export.skipped}")
    truth = json.loads(rotating_export.truth_path.read_text())
    m = truth["mocap"]
    assert m["bodies"] == ["quad1", "quad2", "payload"]
    assert m["clock_error_s"] == pytest.approx(rotating_flight.mocap.clock_error_s)  # type: ignore[union-attr]
    log = open_log(mocap[0].path)
    pose = log.stream("pose[quad1]")
    q1 = rotating_flight.vehicle("quad1")
    # mocap t_s + offset_to_vehicle = the vehicle log's t_s; + the vehicle's offset = simulation time
    t_sim = pose.t_s + m["offset_to_vehicle_s"]["quad1"] + truth["clock_offsets"]["offsets_s"]["quad1"]
    x = np.interp(t_sim, q1.t_s, q1.position_m[:, 0])
    assert np.abs(pose["x_m"] - x).max() < 0.01
    # its absolute clock is off by clock_error_s
    assert log.start_utc is not None
    claimed = log.start_utc.timestamp() - rotating_flight.start_utc.timestamp()
    assert claimed == pytest.approx(m["log_start_sim_s"] + m["clock_error_s"], abs=1e-5)


# ----------------------------------------------------------------------------- every format, calibrated
runner = CliRunner()


@pytest.fixture(scope="module")
def campaign_calibrations(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, dict[str, Any]]]:
    """A small campaign's bench data, each vehicle calibrated with ``rotequil-logs calibrate``."""
    out = tmp_path_factory.mktemp("campaign")
    result = runner.invoke(
        app,
        ["simulate-campaign", "--betas", "45", "--duration-hover", "3", "--no-mocap", "--format", "bin",
         "--out", str(out), "--json"],
    )  # fmt: skip
    assert result.exit_code == 0, result.stderr
    index = json.loads(result.stdout)
    assert index["format"] == "dataflash"  # the alias "bin" is written by its one name
    for f in index["flights"]:  # the campaign's flights are in the format asked for
        assert sorted(Path(p).suffix for p in f["files"]) == [".bin", ".bin"]
    records = {}
    for bench in index["bench"]:
        vehicle = bench["vehicle"]
        record = out / bench["calibration"]
        res = runner.invoke(
            app,
            ["calibrate", str(out / bench["log"]), str(out / bench["psu_csv"]), "--vehicle", vehicle,
             "--out", str(record), "--json"],
        )  # fmt: skip
        assert res.exit_code == 0, res.stderr
        doc = json.loads(res.stdout)
        doc["truth"] = json.loads((out / bench["truth"]).read_text())
        records[vehicle] = (record, doc)
    return records


def test_calibrate_recovers_the_bench_calibration(
    campaign_calibrations: dict[str, tuple[Path, dict[str, Any]]],
) -> None:
    """Slope within 0.01 and offset within 0.03 A of the simulator's current sensor (95 % CIs are ~±0.006, ±0.013 A)."""
    assert sorted(campaign_calibrations) == ["quad1", "quad2"]
    for _record, doc in campaign_calibrations.values():
        truth = doc["truth"]["calibration"]
        assert doc["slope"] == pytest.approx(truth["slope"], abs=0.01)
        assert doc["offset_a"] == pytest.approx(truth["offset_a"], abs=0.03)
        lo, hi = doc["slope_ci95"]
        assert lo - 0.005 <= truth["slope"] <= hi + 0.005
        assert doc["clock_offset_s"] == pytest.approx(doc["truth"]["clock_offset_s"], abs=0.25)


def test_calibrate_recovers_the_idle_power(
    campaign_calibrations: dict[str, tuple[Path, dict[str, Any]]],
) -> None:
    """Idle power within 3 % (the supply's 1 mA / 10 mV resolution over ~30 s of motors stopped)."""
    for _record, doc in campaign_calibrations.values():
        assert doc["idle_power_w"] == pytest.approx(doc["truth"]["idle_power_w"], rel=0.03)


E2E_FORMATS = ("ulog", "dataflash", "tlog", "mcap", "ros1", "ros2")


HoverPower = list[tuple[Any, dict[str, Any]]]


class CalibratedHovers:
    """Per format (once): ``ingest --calibration`` of each vehicle's log, battery_energy over the truth's window."""

    def __init__(
        self, flight: FlightSim, records: dict[str, tuple[Path, dict[str, Any]]], root: Path
    ) -> None:
        self.flight, self.records, self.root, self._done = flight, records, root, dict[str, HoverPower]()

    def __call__(self, fmt: str) -> HoverPower:
        if fmt in self._done:
            return self._done[fmt]
        from rotequil_logs.calibration import battery_energy
        from rotequil_logs.sim.export import export_flight
        from rotequil_logs.store import Store

        export = export_flight(self.flight, self.root / fmt, format=fmt)
        truth = json.loads(export.truth_path.read_text())
        store = self.root / f"{fmt}_store"
        out = []
        for lg in export.logs:
            assert lg.vehicle is not None
            record, _doc = self.records[lg.vehicle]
            res = runner.invoke(
                app,
                ["ingest", str(lg.path), "--vehicle", lg.vehicle, "--calibration", str(record), "--store",
                 str(store), "--json"],
            )  # fmt: skip
            assert res.exit_code == 0, res.stderr
            flight = json.loads(res.stdout)["flights"][0]
            assert flight["format"] == open_log(lg.path).format
            stream = Store(store).load_stream(flight["flight_id"], flight["battery"]["stream"])
            w = truth["vehicles"][lg.vehicle]["window"]
            out.append((battery_energy(stream, w["start_s"], w["end_s"]), w))
        assert len(out) == 2
        self._done[fmt] = out
        return out


@pytest.fixture(scope="module")
def calibrated_hovers(
    rotating_flight: FlightSim,
    campaign_calibrations: dict[str, tuple[Path, dict[str, Any]]],
    tmp_path_factory: pytest.TempPathFactory,
) -> CalibratedHovers:
    return CalibratedHovers(rotating_flight, campaign_calibrations, tmp_path_factory.mktemp("hover"))


@pytest.mark.parametrize("fmt", E2E_FORMATS)
def test_calibrated_hover_electrical_power_in_every_format(
    fmt: str, calibrated_hovers: CalibratedHovers
) -> None:
    """Calibrated V·I in the hover window within 1.5 % of the true battery power.

    The budget: the fitted slope's 95 % CI (±0.6 %) and offset (±0.013 A ≈ 0.2 W), the battery
    sampled at 10 Hz against the truth's 50 Hz mean of a gust-driven power (~0.3 %), sensor noise
    (0.05 A, 10 mV: ~0.1 %). Voltage sag is in both: the log's voltage is measured under load.
    """
    for energy, w in calibrated_hovers(fmt):
        assert energy.power_mean_w == pytest.approx(w["electrical_power_w"], rel=0.015)
        assert energy.current_mean_a == pytest.approx(w["current_mean_a"], rel=0.015)


@pytest.mark.parametrize("fmt", E2E_FORMATS)
def test_calibrated_hover_propulsion_power_in_every_format(
    fmt: str, calibrated_hovers: CalibratedHovers
) -> None:
    """battery_energy(...).power_prop_mean_w within 2 % of the truth's propulsion power.

    The electrical budget above (1.5 % of ~79 W) plus the idle power's error (3 % of ~6 W), over
    a propulsion power of ~73 W.
    """
    for energy, w in calibrated_hovers(fmt):
        assert energy.power_prop_mean_w == pytest.approx(w["propulsion_power_w"], rel=0.02)
