"""The bundled sample data (written by the simulator) ingests to the truth written beside it."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from rotequil_logs.calibration import Calibration, apply_to_log, battery_energy
from rotequil_logs.flight import primary_battery
from rotequil_logs.ingest import open_log
from rotequil_logs.stats import time_weighted_mean

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_data"
FLIGHT_TRUTHS = sorted(SAMPLE.glob("*/logs/*/truth.json")) + sorted(SAMPLE.glob("formats/*/truth.json"))


def _vehicle_logs() -> list[tuple[Path, str, dict[str, Any]]]:
    out = []
    for truth_path in FLIGHT_TRUTHS:
        truth = json.loads(truth_path.read_text())
        for name, v in truth["vehicles"].items():
            out.append((truth_path.parent / v["log"], name, v))
    return out


VEHICLE_LOGS = _vehicle_logs()


def test_sample_data_is_small_and_complete() -> None:
    files = [p for p in SAMPLE.rglob("*") if p.is_file()]
    assert sum(p.stat().st_size for p in files) < 5.5e6
    formats = {v["format"] for _, _, v in VEHICLE_LOGS}
    assert formats == {"ulog", "dataflash", "tlog", "mcap", "ros1", "ros2"}
    index = json.loads((SAMPLE / "campaign" / "truth.json").read_text())
    assert {(f["mode"], f["beta_deg"]) for f in index["flights"]} == {
        (m, b) for m in ("static", "rotating") for b in (45.0, 60.0)
    }


@pytest.mark.parametrize(
    ("log", "vehicle", "truth"), VEHICLE_LOGS, ids=lambda x: x.name if isinstance(x, Path) else ""
)
def test_sample_log_recovers_its_truth(log: Path, vehicle: str, truth: dict[str, Any]) -> None:
    flight = open_log(log, vehicle=vehicle if truth["format"] == "tlog" else None)
    assert flight.duration_s == pytest.approx(truth["log_duration_s"], abs=0.05)
    bat = primary_battery(flight)
    assert bat is not None
    logged = truth["battery"]["logged"]
    assert time_weighted_mean(bat.t_s, bat["voltage_v"]) == pytest.approx(logged["voltage_mean_v"], abs=2e-3)
    assert time_weighted_mean(bat.t_s, bat["current_a"]) == pytest.approx(logged["current_mean_a"], abs=2e-3)
    # with the simulator's own calibration, the hover window's propulsion power is the truth's
    cal_truth = truth["calibration"]
    cal = Calibration(
        vehicle=vehicle,
        slope=cal_truth["slope"],
        offset_a=cal_truth["offset_a"],
        idle_power_w=truth["idle_power_w"],
    )
    calibrated = primary_battery(apply_to_log(flight, cal))
    assert calibrated is not None
    w = truth["window"]
    got = battery_energy(calibrated, w["start_s"], w["end_s"]).power_prop_mean_w
    assert got == pytest.approx(w["propulsion_power_w"], rel=0.02)


def test_committed_calibration_records_fit_the_sample_bench() -> None:
    index = json.loads((SAMPLE / "campaign" / "truth.json").read_text())
    for bench in index["bench"]:
        cal = Calibration.load(REPO / "calibration" / f"{bench['vehicle']}.json")
        assert cal.vehicle == bench["vehicle"]
        assert cal.slope == pytest.approx(bench["slope"], rel=0.005)
        assert cal.offset_a == pytest.approx(bench["offset_a"], abs=0.02)
        assert cal.idle_power_w == pytest.approx(bench["idle_power_w"], rel=0.03)
        assert cal.clock_offset_s == pytest.approx(bench["clock_offset_s"], abs=0.1)


def _close(a: Any, b: Any, path: str = "") -> list[str]:
    """Paths where two JSON documents differ beyond float round-off."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{path}: keys {sorted(set(a) ^ set(b))}"]
        return [d for k in a for d in _close(a[k], b[k], f"{path}.{k}")]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} vs {len(b)} items"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in _close(x, y, f"{path}[{i}]")]
    if isinstance(a, float) and isinstance(b, float | int):
        return [] if math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9) else [f"{path}: {a} vs {b}"]
    return [] if a == b else [f"{path}: {a!r} vs {b!r}"]


def test_sample_data_is_what_the_generator_writes(tmp_path: Path) -> None:
    from rotequil_logs.sim.sample import write_sample_data

    written = write_sample_data(tmp_path)
    rel = sorted(p.relative_to(tmp_path).as_posix() for p in written)
    committed = sorted(p.relative_to(SAMPLE).as_posix() for p in SAMPLE.rglob("*") if p.is_file())
    assert rel == committed, "sample_data/ is stale: regenerate it (README, 'Sample data')"
    for name in rel:
        if name.endswith("truth.json"):
            new = json.loads((tmp_path / name).read_text())
            old = json.loads((SAMPLE / name).read_text())
            assert _close(new, old) == [], f"{name} is stale: regenerate sample_data/"


def test_sample_module_help_prints_usage_and_writes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from rotequil_logs.sim.sample import main

    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    assert "usage: python -m rotequil_logs.sim.sample" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []
