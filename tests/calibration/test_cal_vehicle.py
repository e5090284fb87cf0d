"""A calibration record is applied only to its own vehicle: ids from the logs, refused, forced with a warning."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from rotequil_logs.calibration import (
    Calibration,
    apply_to_log,
    check_calibration_vehicle,
    identity_calibration,
    log_vehicle_id,
    log_vehicle_ids,
)
from rotequil_logs.errors import CalibrationError
from rotequil_logs.flight import flight_summary
from rotequil_logs.ingest import open_log
from rotequil_logs.sim.ulog_writer import write_ulog
from rotequil_logs.streams import FlightLog

REPO = Path(__file__).resolve().parents[2]
LOGS = REPO / "sample_data" / "campaign" / "logs"
FORMATS = REPO / "sample_data" / "formats"


def _battery_ulog(path: Path, *, info: dict[str, str], parameters: dict[str, float | int]) -> Path:
    t = np.arange(0.0, 5.0, 0.1)
    topics: dict[str, dict[str, npt.NDArray[Any]]] = {
        "battery_status": {
            "timestamp": (1_000_000 + t * 1e6).astype(np.uint64),
            "voltage_v": np.full(t.size, 15.9, np.float32),
            "current_a": np.full(t.size, 4.0, np.float32)
            + np.float32(0.01) * np.arange(t.size, dtype=np.float32),
        }
    }
    return write_ulog(path, topics, info=info, parameters=parameters)


def _record(vehicle: str, ids: tuple[str, ...]) -> Calibration:
    return Calibration(vehicle=vehicle, slope=0.95, offset_a=0.2, idle_power_w=6.0, vehicle_ids=ids)


# ------------------------------------------------------------------ what each reader tells


def test_ulog_ids_are_sys_uuid_then_mav_sys_id(tmp_path: Path) -> None:
    path = _battery_ulog(
        tmp_path / "v.ulg",
        info={"sys_name": "PX4", "sys_uuid": "000600000000383638393239510d0035002d"},
        parameters={"MAV_SYS_ID": 7},
    )
    log = open_log(path)
    assert log_vehicle_ids(log) == ("sys_uuid=000600000000383638393239510d0035002d", "sysid=7")
    assert log_vehicle_id(log) == "sys_uuid=000600000000383638393239510d0035002d"
    bare = open_log(_battery_ulog(tmp_path / "bare.ulg", info={"sys_name": "PX4"}, parameters={}))
    assert log_vehicle_ids(bare) == () and log_vehicle_id(bare) is None


def test_metadata_of_other_readers() -> None:
    def log(metadata: dict[str, str], parameters: dict[str, float | int | str] | None = None) -> FlightLog:
        return FlightLog(Path("x"), "x", "", 1.0, metadata=metadata, parameters=parameters or {})

    assert log_vehicle_ids(log({"system_id": "3", "vehicle": "sysid3"}, {"SYSID_THISMAV": 1.0})) == (
        "sysid=3",
    )
    assert log_vehicle_ids(log({}, {"SYSID_THISMAV": 12.0})) == ("sysid=12",)  # DataFlash: only the parameter
    assert log_vehicle_ids(log({}, {"SYSID_THISMAV": "garbage"})) == ()
    assert log_vehicle_ids(log({"bodies": "quad1", "source_role": "vehicle"})) == ("ros_namespace=quad1",)
    assert log_vehicle_ids(log({"bodies": "payload, quad1", "source_role": "vehicle"})) == (
        "ros_namespace=quad1",
    )
    # motion capture names many bodies and no vehicle of its own
    assert log_vehicle_ids(log({"bodies": "payload, quad1, quad2", "source_role": "pose"})) == ()
    # a vehicle log with two namespaces: the one the reader kept with --vehicle
    two = {"bodies": "quad1, quad2", "source_role": "vehicle"}
    assert log_vehicle_ids(log(two)) == ()
    assert log_vehicle_ids(log({**two, "vehicle": "quad2"})) == ("ros_namespace=quad2",)


@pytest.mark.parametrize(
    ("path", "expected"),
    [
        (
            LOGS / "rot_b45" / "rot_b45_quad1.ulg",
            "sys_uuid=quad1",
        ),  # sim/export.py: sys_uuid = the vehicle's name
        (LOGS / "rot_b45" / "rot_b45_quad2.ulg", "sys_uuid=quad2"),
        (FORMATS / "tlog" / "static_b45_quad1.tlog", "sysid=1"),  # sim TLOG_SYSTEM_IDS: quad1 -> 1
        (FORMATS / "bin" / "static_b45_quad1.bin", "sysid=1"),  # SYSID_THISMAV parameter
        (FORMATS / "bag" / "static_b45_quad1.bag", "ros_namespace=quad1"),
        (FORMATS / "mcap" / "static_b45_quad1.mcap", "ros_namespace=quad1"),
        (FORMATS / "ros2" / "static_b45_quad1", "ros_namespace=quad1"),
        (LOGS / "rot_b45" / "rot_b45_mocap.bag", None),
    ],
)
def test_sample_data_ids(path: Path, expected: str | None) -> None:
    assert log_vehicle_id(open_log(path)) == expected


# ------------------------------------------------------------------ the sample campaign


@pytest.fixture(scope="module")
def records() -> dict[str, Calibration]:
    return {v: Calibration.load(REPO / "calibration" / f"{v}.json") for v in ("quad1", "quad2")}


def test_sample_records_know_their_bench_ids(records: dict[str, Calibration]) -> None:
    assert records["quad1"].vehicle_ids == ("sys_uuid=quad1",)
    assert records["quad2"].vehicle_ids == ("sys_uuid=quad2",)


@pytest.mark.parametrize("flight", ["rot_b45", "static_b60"])
def test_sample_campaign_own_records_pass(records: dict[str, Calibration], flight: str) -> None:
    for v in ("quad1", "quad2"):
        log = open_log(LOGS / flight / f"{flight}_{v}.ulg")
        for requested in (None, v):
            assert (
                check_calibration_vehicle(
                    records[v], log_vehicle=log_vehicle_id(log), requested=requested, force=False
                )
                == []
            )


def test_quad2_log_with_quad1_record_is_refused(records: dict[str, Calibration]) -> None:
    log = open_log(LOGS / "rot_b45" / "rot_b45_quad2.ulg")
    with pytest.raises(
        CalibrationError,
        match=r"^rot_b45_quad2\.ulg: the log names its vehicle by PX4 sys_uuid 'quad2' but the calibration record "
        r"calibration/quad1\.json is for 'quad1' \(seen on its bench log as PX4 sys_uuid 'quad1'\); pass the record "
        r"of this vehicle, or --vehicle quad1 if this log really is quad1's, or --force-calibration\.$",
    ):
        check_calibration_vehicle(
            records["quad1"],
            log_vehicle=log_vehicle_id(log),
            requested=None,
            force=False,
            source="rot_b45_quad2.ulg",
            record="calibration/quad1.json",
        )


def test_forced_mismatch_warns_and_the_warning_reaches_the_flight(records: dict[str, Calibration]) -> None:
    log = open_log(LOGS / "rot_b45" / "rot_b45_quad2.ulg")
    (forced,) = check_calibration_vehicle(
        records["quad1"], log_vehicle=log_vehicle_id(log), requested=None, force=True
    )
    assert "PX4 sys_uuid 'quad2'" in forced and "'quad1'" in forced and "--force-calibration" in forced
    summary = flight_summary(
        apply_to_log(log, records["quad1"]), vehicle="quad1", calibration=records["quad1"], warnings=[forced]
    )
    assert forced in summary["warnings"]


def test_vehicle_naming_the_record_overrides_the_log_id_with_a_warning(
    records: dict[str, Calibration],
) -> None:
    log = open_log(LOGS / "rot_b45" / "rot_b45_quad2.ulg")
    (said,) = check_calibration_vehicle(
        records["quad1"], log_vehicle=log_vehicle_id(log), requested="quad1", force=False
    )
    assert "--vehicle quad1 says it is 'quad1'" in said and "PX4 sys_uuid 'quad2'" in said


def test_requested_vehicle_other_than_the_record(records: dict[str, Calibration]) -> None:
    log = open_log(LOGS / "rot_b45" / "rot_b45_quad2.ulg")
    with pytest.raises(
        CalibrationError, match=r"record is for vehicle 'quad1', not 'quad2'; .*--force-calibration"
    ):
        check_calibration_vehicle(
            records["quad1"], log_vehicle=log_vehicle_id(log), requested="quad2", force=False
        )
    (w,) = check_calibration_vehicle(
        records["quad1"], log_vehicle=log_vehicle_id(log), requested="quad2", force=True
    )
    assert "'quad1' was applied to vehicle 'quad2'" in w


# ------------------------------------------------------------------ how ids are compared


def test_ids_of_another_kind_are_not_compared() -> None:
    quad1 = _record("quad1", ("sys_uuid=AAAA",))
    # a tlog of some vehicle: the record knows no system id, so nothing can be said
    assert check_calibration_vehicle(quad1, log_vehicle="sysid=2", requested=None, force=False) == []
    # every id of the log: the sysid matches one the record saw
    both = _record("quad1", ("sys_uuid=AAAA", "sysid=1"))
    assert (
        check_calibration_vehicle(both, log_vehicle=("sys_uuid=AAAA", "sysid=1"), requested=None, force=False)
        == []
    )
    with pytest.raises(
        CalibrationError, match=r"MAVLink system id '2'.*seen on its bench log as MAVLink system id '1'"
    ):
        check_calibration_vehicle(both, log_vehicle=("sysid=2",), requested=None, force=False)


def test_a_uuid_never_contradicts_a_name_but_a_ros_namespace_does() -> None:
    old = _record("quad1", ())  # a record written before vehicle ids were kept
    assert check_calibration_vehicle(old, log_vehicle="sys_uuid=0006ABCD", requested=None, force=False) == []
    assert check_calibration_vehicle(old, log_vehicle="sys_uuid=quad1", requested=None, force=False) == []
    assert (
        check_calibration_vehicle(old, log_vehicle="ros_namespace=quad1", requested=None, force=False) == []
    )
    with pytest.raises(
        CalibrationError, match=r"ROS namespace 'quad2' but the calibration record is for 'quad1';"
    ):
        check_calibration_vehicle(old, log_vehicle="ros_namespace=quad2", requested=None, force=False)


def test_a_tlog_system_selector_is_an_id_not_a_name() -> None:
    quad2 = _record("quad2", ("sysid=2",))
    for selector in ("2", "sysid2"):
        assert check_calibration_vehicle(quad2, log_vehicle="sysid=2", requested=selector, force=False) == []
    with pytest.raises(
        CalibrationError, match=r"MAVLink system id '1' but the calibration record is for 'quad2'"
    ):
        check_calibration_vehicle(quad2, log_vehicle="sysid=1", requested="1", force=False)


def test_nothing_to_check() -> None:
    cal = _record("quad1", ("sys_uuid=AAAA",))
    assert check_calibration_vehicle(cal, log_vehicle=None, requested=None, force=False) == []
    assert (
        check_calibration_vehicle(
            identity_calibration("x"), log_vehicle="sys_uuid=B", requested="y", force=False
        )
        == []
    )


def test_calibrate_writes_the_bench_logs_ids(tmp_path: Path) -> None:
    from rotequil_logs.calibration import calibrate_bench, read_psu_csv, reported_current_from_log

    from .synth import BenchTruth, make_bench, write_psu_csv

    data = make_bench(BenchTruth(seed=3))
    t = data.log_t_s
    topics: dict[str, dict[str, npt.NDArray[Any]]] = {
        "battery_status": {
            "timestamp": (1_000_000 + t * 1e6).astype(np.uint64),
            "voltage_v": np.full(t.size, 15.9, np.float32),
            "current_a": data.log_current_a.astype(np.float32),
        }
    }
    bench = write_ulog(
        tmp_path / "b.ulg",
        topics,
        info={"sys_uuid": "0035002B3434511732343031"},
        parameters={"MAV_SYS_ID": 4},
    )
    reported = reported_current_from_log(open_log(bench))
    cal = calibrate_bench(
        reported, read_psu_csv(write_psu_csv(tmp_path / "p.csv", data)), vehicle="quad9"
    ).calibration
    assert cal.vehicle_ids == ("sys_uuid=0035002B3434511732343031", "sysid=4")
    assert Calibration.from_dict(cal.to_dict()).vehicle_ids == cal.vehicle_ids
