"""A campaign report of a real third-party flight: the IMRCLab two-Crazyflie payload transport logs."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from tests.report.browser import check_report_page
from tests.report.conftest import OfflinePage

pytestmark = [pytest.mark.real_logs, pytest.mark.browser]

runner = CliRunner()


def test_real_two_vehicle_flight_report(
    real_logs: Path, tmp_path: Path, open_offline: Callable[[Path], OfflinePage]
) -> None:
    cf = real_logs / "crazyflie"
    pipeline = tmp_path / "cf.toml"
    pipeline.write_text(
        f"""
[campaign]
name = "col-trans <two Crazyflies>"

[system]   # pipelines/crazyflie.toml's vehicle
quad_mass_kg = 0.0345
payload_mass_kg = 0.010
tether_length_m = 0.5
rotor_radius_m = 0.0231

[[vehicles]]
name = "cf3"

[[vehicles]]
name = "cf9"

[[flights]]
name = "cf_02"
mode = "static"
[flights.logs]
cf3 = ["{cf / "cf3_02"}"]
cf9 = ["{cf / "cf9_02"}"]
""",
        encoding="utf-8",
    )
    out = tmp_path / "report.html"
    res = runner.invoke(
        app, ["run", str(pipeline), "--json", "--store", str(tmp_path / "s"), "--out", str(out)]
    )
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    opened = open_offline(out)
    page = check_report_page(opened, flights=["cf_02"], calibrations=0)
    assert page["campaign"] == doc["campaign"]
    windows = {v["vehicle"]: v["windows"] for v in page["flights"][0]["vehicles"]}
    assert windows == {f["vehicle"]: f["windows"] for f in doc["flights"]}
    assert {w["power_source"] for ws in windows.values() for w in ws} == {"thrust"}
    text = opened.page.inner_text("body")
    assert "col-trans <two Crazyflies>" in text  # the config's name, escaped and shown
    for name in ("cf3_02", "cf9_02"):  # the provenance's hash of each log is the one hashlib gives
        assert hashlib.sha256((cf / name).read_bytes()).hexdigest() in text
    # both vehicles are drawn on one time axis: the timeline has a power trace of each
    names = opened.page.evaluate(
        "Array.from(document.getElementById('flight-0')._fullData).filter(t => t.yaxis === 'y').map(t => t.name)"
    )
    assert sorted(names) == ["cf3", "cf9"]
