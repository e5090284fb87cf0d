"""The bundled sample flights ingest to the truth written beside them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.frames import yaw_deg
from rotequil_logs.ingest import open_log

SAMPLES = sorted((Path(__file__).resolve().parents[1] / "sample_data").glob("*.ulg"))


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.name)
def test_sample_flight_recovers_truth(path: Path) -> None:
    truth = json.loads(path.with_suffix(".truth.json").read_text())
    log = open_log(path)
    assert log.metadata["vehicle_uuid"] == truth["vehicle"]
    assert log.duration_s == pytest.approx(truth["duration_s"], abs=1e-6)
    assert log.start_utc is not None and log.start_utc.isoformat() == truth["start_utc"]
    bat = log.stream("battery[0]")
    assert np.mean(bat["voltage_v"]) == pytest.approx(truth["battery"]["voltage_sample_mean_v"], rel=1e-6)
    assert np.mean(bat["current_a"]) == pytest.approx(truth["battery"]["current_sample_mean_a"], rel=1e-6)
    pos = log.stream("local_position")
    assert np.max(pos["z_m"]) == pytest.approx(truth["hover_altitude_m"], abs=1e-3)
    att = log.stream("attitude")
    q = np.stack([att["qw"], att["qx"], att["qy"], att["qz"]], axis=-1)
    assert np.median(yaw_deg(q)) == pytest.approx(truth["heading_enu_deg"], abs=0.1)
    assert len(log.streams_of("esc")) == 4
