"""The library pipeline: process_flight and ingest_logs, checked against numbers computed here."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog
from typer.testing import CliRunner

from rotequil_logs.calibration import Calibration
from rotequil_logs.cli import app
from rotequil_logs.errors import MissingSignalError
from rotequil_logs.ingest import open_log
from rotequil_logs.pipeline import ProcessOptions, classify_source, ingest_logs, process_flight

REPO = Path(__file__).resolve().parents[1]
CAMPAIGN = REPO / "sample_data" / "campaign" / "logs"
QUAD1 = CAMPAIGN / "rot_b60" / "rot_b60_quad1.ulg"
MOCAP = CAMPAIGN / "rot_b60" / "rot_b60_mocap.bag"
RECORD = REPO / "calibration" / "quad1.json"

runner = CliRunner()


def _pyulog_battery(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Battery samples read with pyulog, the format's own reader (not ours)."""
    ulog = ULog(str(path), ["battery_status"])
    d = ulog.get_dataset("battery_status").data
    t = (d["timestamp"].astype(np.float64) - ulog.start_timestamp) / 1e6
    return t, d["voltage_v"].astype(np.float64), d["current_a"].astype(np.float64)


def test_process_flight_power_equals_calibrated_vi_from_pyulog() -> None:
    record = json.loads(RECORD.read_text())
    result = process_flight([QUAD1], calibration=RECORD)
    t, v, i = _pyulog_battery(QUAD1)
    p = v * (record["slope"] * i + record["offset_a"])  # typed here, from the record's JSON
    assert np.max(np.diff(t)) < 1.0  # no gap: a plain trapezoid is the time-weighted mean
    expected = np.trapezoid(p, t) / (t[-1] - t[0])
    assert result.summary["battery"]["power_mean_w"] == pytest.approx(expected, rel=1e-9)
    assert result.vehicle == "quad1"
    assert result.calibration_record == str(RECORD)
    assert result.sources[0].sha256 == result.log.sha256
    assert result.to_dict()["battery"]["power_prop_mean_w"] == pytest.approx(
        expected - record["idle_power_w"], rel=1e-9
    )


def test_process_flight_accepts_a_calibration_object_and_an_opened_log() -> None:
    from rotequil_logs.ingest import open_log

    by_path = process_flight([QUAD1], calibration=RECORD)
    by_object = process_flight([open_log(QUAD1)], calibration=Calibration.load(RECORD))
    assert by_object.summary["battery"] == by_path.summary["battery"]


def test_pose_only_source_joins_the_vehicle_flight() -> None:
    result = ingest_logs([QUAD1, MOCAP], vehicle="quad1")
    assert not result.errors
    (flight,) = result.flights
    assert [s.role for s in flight.sources] == ["vehicle", "pose"]
    assert classify_source(flight.log) == "vehicle"


def test_a_pose_source_joined_to_a_flight_carries_no_no_battery_warning() -> None:
    mocap = open_log(MOCAP)
    # read alone, the motion-capture bag says it has no battery data, and its reader says as data
    # that this warning is its role: a pose source
    assert not mocap.streams_of("battery") and classify_source(mocap) == "pose"
    assert mocap.pose_source_note in mocap.warnings
    assert mocap.pose_source_note.startswith(f"{MOCAP.name}: no battery data")
    (flight,) = ingest_logs([QUAD1, MOCAP], vehicle="quad1").flights
    assert [s.role for s in flight.sources] == ["vehicle", "pose"]
    assert "pose[payload]" in flight.log.streams  # joined
    assert not [w for w in flight.summary["warnings"] if "no battery" in w]
    assert not [w for w in flight.log.warnings if "no battery" in w]
    # the bag on its own is its flight's only source: the note is a warning there
    assert mocap.pose_source_note in process_flight([MOCAP]).summary["warnings"]


def test_the_pose_note_is_dropped_by_the_role_the_reader_reports_not_by_its_wording() -> None:
    mocap = open_log(MOCAP)
    lookalike = f"{MOCAP.name}: no battery data were lost, but 3 pose messages were cut short."
    reworded = "only tracked bodies here: read as a pose source."
    log = dataclasses.replace(mocap, warnings=(lookalike, reworded), pose_source_note=reworded)
    warnings = process_flight([QUAD1, log], vehicle="quad1").summary["warnings"]
    assert f"{MOCAP}: {lookalike}" in warnings  # begins like the note, but is not the reader's note
    assert not [w for w in warnings if reworded in w]


@pytest.mark.real_logs
def test_a_vehicle_log_without_battery_still_warns(real_logs: Path) -> None:
    """A robot's own log (odometry, no battery) is a vehicle source: its "no battery data" stays a warning."""
    path = real_logs / "mcap" / "nav2_turtlebot.mcap"
    log = open_log(path)
    assert classify_source(log) == "vehicle" and not log.streams_of("battery")
    note = log.pose_source_note
    assert note.startswith(f"{path.name}: no battery data") and "local_position from /odom" in note
    assert note in process_flight([log]).summary["warnings"]
    # joined to another vehicle log (clock forced), it is a second vehicle log, not a pose source: kept
    joined = process_flight([QUAD1, log], options=ProcessOptions(offsets_s={path.name: 0.0}))
    assert [s.role for s in joined.sources] == ["vehicle", "vehicle"]
    assert f"{path}: {note}" in joined.summary["warnings"]


def test_require_lists_what_the_sources_provide() -> None:
    with pytest.raises(MissingSignalError, match=r"--require power .*provide.*pose\["):
        process_flight([MOCAP], options=ProcessOptions(require=("power",)))


def test_each_flight_fails_alone(tmp_path: Path) -> None:
    good = REPO / "sample_data" / "formats" / "bin" / "static_b45_quad1.bin"
    bad = tmp_path / "bad.ulg"
    bad.write_bytes(QUAD1.read_bytes()[:200])  # a header cut short
    res = runner.invoke(
        app, ["ingest", str(good), str(bad), "--vehicle", "quad1", "--store", str(tmp_path / "s"), "--json"]
    )
    assert res.exit_code == 2
    doc = json.loads(res.stdout)
    assert [Path(f["source"]).name for f in doc["flights"]] == [good.name]
    assert [Path(e["source"]).name for e in doc["errors"]] == [bad.name]
    assert doc["flights"][0]["flight_id"]
    assert "Traceback" not in res.stderr


def test_bad_offset_and_require_are_one_sentence(tmp_path: Path) -> None:
    for extra in (["--offset", "mocap.bag"], ["--require", "thrust"]):
        res = runner.invoke(app, ["ingest", str(QUAD1), "--store", str(tmp_path / "s"), *extra])
        assert res.exit_code == 2
        assert res.stderr.startswith("error: ") and len(res.stderr.strip().splitlines()) == 1


def test_a_record_for_another_vehicle_is_refused_then_forced_with_a_stored_warning(tmp_path: Path) -> None:
    quad2_log = CAMPAIGN / "rot_b60" / "rot_b60_quad2.ulg"
    store = str(tmp_path / "s")
    res = runner.invoke(
        app, ["ingest", str(quad2_log), "--calibration", str(RECORD), "--store", store, "--json"]
    )
    assert res.exit_code == 2
    doc = json.loads(res.stdout)
    assert doc["flights"] == []
    (err,) = doc["errors"]
    assert "quad2" in err["error"] and "quad1" in err["error"]
    res = runner.invoke(
        app,
        [
            "ingest",
            str(quad2_log),
            "--calibration",
            str(RECORD),
            "--force-calibration",
            "--store",
            store,
            "--json",
        ],
    )
    assert res.exit_code == 0, res.stderr
    (flight,) = json.loads(res.stdout)["flights"]
    forced = [w for w in flight["warnings"] if "force" in w.lower()]
    assert forced and "quad1" in forced[0]
    from rotequil_logs.store import Store

    stored = Store(tmp_path / "s").load_flight(flight["flight_id"])
    assert any("force" in w.lower() for w in stored["summary"]["warnings"])


def test_ingest_params_file_sets_the_system_and_a_bad_key_is_one_sentence(tmp_path: Path) -> None:
    bad = tmp_path / "p.toml"
    bad.write_text("[system]\nquad_mas_kg = 0.8\n")
    res = runner.invoke(
        app, ["ingest", str(QUAD1), "--params", str(bad), "--store", str(tmp_path / "s"), "--json"]
    )
    assert res.exit_code == 2
    (err,) = json.loads(res.stdout)["errors"]
    assert err["source"] == str(bad)
    assert "system.quad_mas_kg" in err["error"] and "quad_mass_kg" in err["error"]
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    good = tmp_path / "q.toml"
    good.write_text("[system]\nquad_mass_kg = 0.8\n[window]\nlast_s = 10\n")
    from rotequil_logs.config import load_params

    settings = load_params(good)
    result = process_flight([QUAD1], params=settings.params, options=ProcessOptions(window=settings.window))
    assert result.params.quad_mass_kg == 0.8


def test_ingest_stores_sources_calibration_phases_and_windows(tmp_path: Path) -> None:
    from rotequil_logs.store import Store

    res = runner.invoke(
        app,
        [
            "ingest",
            str(QUAD1),
            str(MOCAP),
            "--calibration",
            str(RECORD),
            "--store",
            str(tmp_path / "s"),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.stderr
    (flight,) = json.loads(res.stdout)["flights"]
    store = Store(tmp_path / "s")
    fid = flight["flight_id"]
    assert [p.to_dict() for p in store.phases(fid)] == flight["phases"]
    assert [w.to_dict() for w in store.windows(fid)] == flight["windows"]
    assert [s.role for s in store.sources(fid)] == ["vehicle", "pose"]
    assert store.sources(fid)[1].offset_s == pytest.approx(flight["alignment"][1]["offset_s"])
    (cal,) = store.calibrations(fid)
    assert cal["slope"] == pytest.approx(json.loads(RECORD.read_text())["slope"])
    assert "kinematics" in store.stream_names(fid)


def test_a_battery_only_log_is_summarised_without_phases_and_an_explicit_window_still_works(
    tmp_path: Path,
) -> None:
    from rotequil_logs.options import WindowOptions
    from rotequil_logs.sim.ulog_writer import write_ulog

    t = np.arange(0.0, 30.0, 0.1)
    log = tmp_path / "bench.ulg"
    write_ulog(
        str(log),
        {
            "battery_status": {
                "timestamp": (1_000_000 + t * 1e6).astype(np.uint64),
                "voltage_v": np.full(t.size, 15.0, np.float32),
                "current_a": np.where(t < 10.0, 1.0, 3.0).astype(np.float32),
            }
        },
    )
    plain = process_flight([log])
    assert plain.phases == () and plain.windows == ()
    assert any("no phases" in w for w in plain.warnings)
    assert plain.summary["battery"]["voltage_mean_v"] == pytest.approx(15.0)
    window = WindowOptions.model_validate({"start_s": 12.0, "end_s": 28.0})
    (w,) = process_flight([log], options=ProcessOptions(window=window)).windows
    assert w.power_mean_w == pytest.approx(45.0, rel=1e-6)  # 15 V x 3 A, identity calibration


def test_run_campaign_gives_the_numbers_ingest_gives(tmp_path: Path) -> None:
    from rotequil_logs.config import load_pipeline
    from rotequil_logs.pipeline import run_campaign

    config = load_pipeline(REPO / "pipelines" / "demo.toml")
    campaign = run_campaign(config)
    assert not campaign.errors and len(campaign.flights) == 8
    (mine,) = [f for f in campaign.flights if f.name == "rot_b60" and f.vehicle == "quad1"]
    res = runner.invoke(
        app,
        [
            "ingest",
            str(QUAD1),
            str(MOCAP),
            "--calibration",
            str(RECORD),
            "--beta",
            "60",
            "--store",
            str(tmp_path / "s"),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.stderr
    (entry,) = json.loads(res.stdout)["flights"]
    assert entry["battery"] == json.loads(json.dumps(mine.summary["battery"]))
    assert entry["phases"] == [p.to_dict() for p in mine.phases]
    assert [w["power_mean_w"] for w in entry["windows"]] == [w.power_mean_w for w in mine.windows]
    assert [w["beta_mean_deg"] for w in entry["windows"]] == [w.beta_mean_deg for w in mine.windows]
