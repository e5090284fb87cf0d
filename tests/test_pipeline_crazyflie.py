"""The real two-Crazyflie payload flight through the whole pipeline: one aligned flight, cable angles, thrust power.

`rotequil-logs ingest cf3_02 cf9_02 --params pipelines/crazyflie.toml --json`,
checked against facts.json (Bitcraze's cfusdlog.py), the logs' own cable
direction estimate, the reader's second alignment implementation, and the
actuator-disk formula typed here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from rotequil_logs.cli import app
from rotequil_logs.ingest import open_log
from rotequil_logs.ingest.crazyflie import align_payload
from rotequil_logs.store import Store

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "pipelines" / "crazyflie.toml"
runner = CliRunner()

pytestmark = pytest.mark.real_logs


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("store")


@pytest.fixture(scope="module")
def flight(real_logs: Path, store: Path) -> dict[str, dict[str, Any]]:
    cf = real_logs / "crazyflie"
    res = runner.invoke(
        app,
        [
            "ingest",
            str(cf / "cf3_02"),
            str(cf / "cf9_02"),
            "--params",
            str(PARAMS),
            "--store",
            str(store),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["errors"] == []
    return {f["vehicle"]: f for f in doc["flights"]}


def test_one_flight_of_two_vehicles_on_one_clock(flight: dict[str, dict[str, Any]], real_logs: Path) -> None:
    assert set(flight) == {"cf3", "cf9"}
    assert flight["cf3"]["name"] == flight["cf9"]["name"]
    (partner,) = [a for a in flight["cf3"]["alignment"] if a["source"].endswith("cf9_02")]
    assert partner["method"] == "xcorr:pose[payload]"
    assert partner["confidence"] > 0.9
    # the reader's own payload alignment (an independent implementation) agrees within 5 ms
    cf = real_logs / "crazyflie"
    other = align_payload(open_log(cf / "cf3_02"), open_log(cf / "cf9_02"))
    assert partner["offset_s"] == pytest.approx(other.offset_s, abs=0.005)
    (back,) = [a for a in flight["cf9"]["alignment"] if a["source"].endswith("cf3_02")]
    assert back["offset_s"] == pytest.approx(-partner["offset_s"], abs=0.002)


def test_whole_log_is_one_phase_with_one_window(
    flight: dict[str, dict[str, Any]], facts: dict[str, Any]
) -> None:
    for v in ("cf3", "cf9"):
        f = flight[v]
        (phase,) = f["phases"]
        assert phase["name"] in {"hover", "transit"}  # no invented take-off or landing
        (w,) = f["windows"]
        assert w["power_source"] == "thrust"
        assert any("not a measured electrical power" in x for x in w["warnings"])
        span = facts[f"crazyflie/{v}_02"]["fixedFrequency_duration_s"]
        assert w["end_s"] - w["start_s"] == pytest.approx(span, abs=0.05)


def _disk_power_w(thrust_n: float) -> float:
    r, n, rho = 0.0231, 4, 1.225  # pipelines/crazyflie.toml
    power: float = thrust_n**1.5 / (r * math.sqrt(2 * math.pi * rho * n))
    return power


def test_thrust_power_and_model_comparison(flight: dict[str, dict[str, Any]], facts: dict[str, Any]) -> None:
    for v in ("cf3", "cf9"):
        (w,) = flight[v]["windows"]
        lo, median, hi = facts[f"crazyflie/{v}_02"]["signals"]["ctrlLeeP.thrustSI"]["min_median_max"]
        slack = 1e-3  # facts.json rounds the thrust to 4 digits
        assert _disk_power_w(lo) * (1 - slack) <= w["power_min_w"] <= w["power_mean_w"]
        assert w["power_mean_w"] <= w["power_max_w"] <= _disk_power_w(hi) * (1 + slack)
        assert w["power_mean_w"] == pytest.approx(_disk_power_w(median), rel=0.05)
        # the model at the measured beta and omega, typed from DESIGN.md with the col-trans system
        g, mq, mp, ell = 9.81, 0.0345, 0.010, 0.5
        b, om = math.radians(w["beta_mean_deg"]), w["omega_mean_rad_s"]
        thrust = math.hypot(
            mp * g / 2 + mq * g, math.sin(b) * (mp * g / (2 * math.cos(b)) - mq * om**2 * ell)
        )
        assert w["model_power_w"] == pytest.approx(_disk_power_w(thrust), rel=1e-6)
        assert w["measured_over_model"] == pytest.approx(w["power_mean_w"] / w["model_power_w"], rel=1e-9)
        assert abs(w["omega_mean_rad_s"]) < 0.5  # these flights translate, they do not spin


def test_cable_angle_from_positions_agrees_with_the_controllers_estimate(
    flight: dict[str, dict[str, Any]], real_logs: Path
) -> None:
    for v in ("cf3", "cf9"):
        (w,) = flight[v]["windows"]
        cable = open_log(real_logs / "crazyflie" / f"{v}_02").stream("cable")
        cz = cable["uz_norm"]  # unit vector payload -> vehicle, the controller's estimate (qi)
        controller_deg = float(np.nanmean(np.degrees(np.arccos(np.clip(cz, -1.0, 1.0)))))
        assert w["beta_mean_deg"] == pytest.approx(controller_deg, abs=0.5)


def test_beta_is_labelled_the_vehicles_own_estimate_not_motion_capture(
    flight: dict[str, dict[str, Any]], store: Path
) -> None:
    """These logs carry each vehicle's estimate of the payload position (stateEstimateZ.px..pz, MANIFEST.md)."""
    for v in ("cf3", "cf9"):
        (w,) = flight[v]["windows"]
        assert w["beta_source"] == "onboard"
    # the store says the same: its windows table, and the payload stream's provenance in the file
    # and read back
    st = Store(store)
    rows = st.flights()
    assert sorted(r["vehicle"] for r in rows) == ["cf3", "cf9"]
    for row in rows:
        (w,) = st.windows(row["flight_id"])
        assert w.beta_source == "onboard"
        meta = pq.read_schema(store / "flights" / row["directory"] / "pose@payload.parquet").metadata
        assert json.loads(meta[b"rotequil.provenance"])["origin"] == "onboard"
        prov = st.load_stream(row["flight_id"], "pose[payload]").provenance
        assert prov.origin == "onboard" and prov.fields["x_m"].startswith("stateEstimateZ.px")
    assert st.query("SELECT DISTINCT beta_source FROM windows") == [{"beta_source": "onboard"}]
