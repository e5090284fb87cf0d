"""ingest --calibration: true current, electrical and propulsion power, energy, vehicle checks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rotequil_logs.calibration import Calibration
from rotequil_logs.cli import app
from rotequil_logs.stats import integrate, time_weighted_mean

from ..ingest.known_flight import KNOWN
from ..ingest.test_ulog_contract import write_known_ulog

runner = CliRunner()
SLOPE, OFFSET_A, IDLE_W = 1.05, -0.2, 3.0


@pytest.fixture
def known(tmp_path: Path) -> Path:
    return write_known_ulog(tmp_path / "known.ulg")


def record(tmp_path: Path, *, vehicle: str = "quad1", range_a: tuple[float, float] = (0.3, 13.0)) -> Path:
    cal = Calibration(
        vehicle=vehicle, slope=SLOPE, offset_a=OFFSET_A, idle_power_w=IDLE_W, current_range_a=range_a
    )
    return cal.save(tmp_path / f"{vehicle}.json")


def ingest(*args: str) -> tuple[int, dict, str]:  # type: ignore[type-arg]
    res = runner.invoke(app, ["ingest", *args, "--json"])
    return res.exit_code, (json.loads(res.stdout) if res.exit_code == 0 else {}), res.stderr


def test_calibrated_power_and_energy(known: Path, tmp_path: Path) -> None:
    code, doc, err = ingest(
        str(known),
        "--vehicle",
        "quad1",
        "--calibration",
        str(record(tmp_path)),
        "--store",
        str(tmp_path / "s"),
    )
    assert code == 0, err
    b = doc["flights"][0]["battery"]
    t = KNOWN.t_battery_s
    v = KNOWN.voltage_v(t).astype(np.float32).astype(float)
    i_rep = KNOWN.current_a(t).astype(np.float32).astype(float)
    i_true = SLOPE * i_rep + OFFSET_A
    p = v * i_true
    assert b["current_reported_mean_a"] == pytest.approx(time_weighted_mean(t, i_rep), rel=1e-6)
    assert b["current_mean_a"] == pytest.approx(time_weighted_mean(t, i_true), rel=1e-6)
    assert b["power_mean_w"] == pytest.approx(time_weighted_mean(t, p), rel=1e-6)
    assert b["power_prop_mean_w"] == pytest.approx(time_weighted_mean(t, p) - IDLE_W, rel=1e-6)
    assert b["energy_wh"] == pytest.approx(integrate(t, p) / 3600.0, rel=1e-6)
    assert b["energy_prop_wh"] == pytest.approx(integrate(t, p - IDLE_W) / 3600.0, rel=1e-6)
    assert b["charge_mah"] == pytest.approx(integrate(t, i_true) / 3.6, rel=1e-6)
    cal = doc["flights"][0]["calibration"]
    assert cal["identity"] is False and cal["slope"] == SLOPE
    assert "calibration" in err and "applied" in err


def test_without_calibration_identity_is_said(known: Path, tmp_path: Path) -> None:
    code, doc, err = ingest(str(known), "--vehicle", "quad1", "--store", str(tmp_path / "s"))
    assert code == 0
    b = doc["flights"][0]["battery"]
    assert b["current_mean_a"] == pytest.approx(b["current_reported_mean_a"])
    assert b["power_prop_mean_w"] == pytest.approx(b["power_mean_w"])
    assert doc["flights"][0]["calibration"]["identity"] is True
    assert "no calibration applied" in err


def test_other_vehicles_record_is_an_error_unless_forced(known: Path, tmp_path: Path) -> None:
    rec = record(tmp_path, vehicle="quad2")
    code, _, err = ingest(
        str(known), "--vehicle", "quad1", "--calibration", str(rec), "--store", str(tmp_path / "s")
    )
    assert code == 2
    assert "quad2" in err and "Traceback" not in err
    code, doc, err = ingest(
        str(known),
        "--vehicle",
        "quad1",
        "--calibration",
        str(rec),
        "--force-calibration",
        "--store",
        str(tmp_path / "s"),
    )
    assert code == 0, err
    assert doc["flights"][0]["calibration"]["vehicle"] == "quad2"


def test_vehicle_defaults_to_the_records(known: Path, tmp_path: Path) -> None:
    code, doc, _ = ingest(str(known), "--calibration", str(record(tmp_path)), "--store", str(tmp_path / "s"))
    assert code == 0
    assert doc["flights"][0]["vehicle"] == "quad1"


def test_flight_beyond_bench_range_warns(known: Path, tmp_path: Path) -> None:
    rec = record(tmp_path, range_a=(0.3, 5.0))
    code, doc, err = ingest(str(known), "--calibration", str(rec), "--store", str(tmp_path / "s"))
    assert code == 0
    assert any("covers 0.30–5.00 A" in w for w in doc["flights"][0]["warnings"])
    assert "extrapolated" in err


def test_missing_record_is_a_user_error(known: Path, tmp_path: Path) -> None:
    code, _, err = ingest(
        str(known), "--calibration", str(tmp_path / "nope.json"), "--store", str(tmp_path / "s")
    )
    assert code == 2
    assert "nope.json" in err and "Traceback" not in err
