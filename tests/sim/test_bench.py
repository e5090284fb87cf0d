"""The bench pair: a ULog with the reported current and a korad-logger CSV with the true one."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rotequil_logs.errors import ModelDomainError
from rotequil_logs.ingest import open_log
from rotequil_logs.sim.bench import BenchResult, BenchSim, BenchTest, simulate_bench, write_bench
from rotequil_logs.sim.powertrain import default_vehicles


def _read_korad(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lines = path.read_text(encoding="ascii").splitlines()
    assert lines[:4] == [
        "# Device: KORADKA3010PV2.0",
        "# Vmax: 16.00",
        "# Imax: 10.200",
        "# Timestamp[s] Voltage[V] Current[A]",
    ]
    rows = np.array([[float(x) for x in ln.split()] for ln in lines[4:]])
    return rows[:, 0], rows[:, 1], rows[:, 2]


@pytest.fixture(scope="module", params=[0, 1])
def bench(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> tuple[BenchSim, BenchResult]:
    hw = default_vehicles()[request.param]
    sim = simulate_bench(hw, seed=3 + request.param)
    return sim, write_bench(sim, tmp_path_factory.mktemp(hw.name))


def _plateau_mean(t: np.ndarray, y: np.ndarray, a: float, b: float) -> float:
    m = (t >= a) & (t <= b)
    assert m.sum() >= 3
    return float(np.mean(y[m]))


def test_csv_has_plateaus_idle_and_the_stated_clock_offset(bench: tuple[BenchSim, BenchResult]) -> None:
    sim, files = bench
    truth = json.loads(files.truth_path.read_text())
    epoch, volt, curr = _read_korad(files.csv_path)
    assert 1.7e9 < epoch[0] < 1.8e9  # Unix epoch seconds
    assert np.median(np.diff(epoch)) == pytest.approx(1.0 / 2.0, rel=0.05)  # 2 Hz
    psu_t = epoch - epoch[0]
    on_log_clock = psu_t + truth["clock_offset_s"]  # log_t = psu_t + clock_offset
    assert abs(truth["clock_offset_s"]) >= 2.0
    assert len(truth["plateaus"]) == 5
    for p in truth["plateaus"]:
        got = _plateau_mean(on_log_clock, curr, p["steady_start_s"], p["end_s"])
        assert got == pytest.approx(p["true_current_a"], abs=0.005)
    levels = [p["true_current_a"] for p in truth["plateaus"]]
    assert levels == sorted(levels) and levels[-1] < BenchTest().psu_current_limit_a  # within the rating
    idle_current = truth["idle_power_w"] / 16.0
    for span in truth["idle_periods"][1:-1]:
        got = _plateau_mean(on_log_clock, curr, span["start_s"] + 2.0, span["end_s"] - 0.2)
        assert got == pytest.approx(idle_current, rel=0.02)
        got_v = _plateau_mean(on_log_clock, volt, span["start_s"] + 2.0, span["end_s"] - 0.2)
        assert got_v == pytest.approx(16.0, abs=0.02)

    # a wrong offset misplaces the steps: the mismatch against the simulated current grows
    def mismatch(offset: float) -> float:
        return float(np.mean(np.abs(np.interp(psu_t + offset, sim.t_s, sim.current_a) - curr)))

    assert mismatch(truth["clock_offset_s"]) < 0.02
    assert mismatch(truth["clock_offset_s"] + 1.0) > 3 * mismatch(truth["clock_offset_s"])


def test_log_reports_the_current_through_the_sensor_line(bench: tuple[BenchSim, BenchResult]) -> None:
    sim, files = bench
    truth = json.loads(files.truth_path.read_text())
    log = open_log(files.log_path, format="ulog")
    bat = log.stream("battery[0]")
    cal = truth["calibration"]
    assert cal["slope"] == sim.vehicle.current_sensor.slope
    reported = [
        _plateau_mean(bat.t_s, bat["current_a"], p["steady_start_s"], p["end_s"]) for p in truth["plateaus"]
    ]
    true = [p["true_current_a"] for p in truth["plateaus"]]
    slope, offset = np.polyfit(reported, true, 1)
    assert slope == pytest.approx(cal["slope"], abs=0.01)
    assert offset == pytest.approx(cal["offset_a"], abs=0.03)
    for p, r in zip(truth["plateaus"], reported, strict=True):
        assert r == pytest.approx(p["reported_current_a"], abs=0.03)
    idle = truth["idle_periods"][0]
    v_idle = _plateau_mean(bat.t_s, bat["voltage_v"], 0.5, idle["end_s"] - 0.5)
    i_idle = (
        cal["slope"] * _plateau_mean(bat.t_s, bat["current_a"], 0.5, idle["end_s"] - 0.5) + cal["offset_a"]
    )
    assert v_idle * i_idle == pytest.approx(truth["idle_power_w"], rel=0.03)
    assert log.duration_s == pytest.approx(truth["log_duration_s"], abs=1e-5)


def test_offset_can_be_fixed_and_limits_are_checked() -> None:
    hw = default_vehicles()[0]
    assert simulate_bench(hw, clock_offset_s=-4.5).clock_offset_s == -4.5
    with pytest.raises(ModelDomainError, match=r"above the supply's 10\.2 A rating"):
        simulate_bench(hw, test=BenchTest(levels_frac=(0.5, 2.6)))


def test_calibration_package_aligns_the_pair(bench: tuple[BenchSim, BenchResult]) -> None:
    """The calibration package's reader takes the CSV and its aligner finds the offset."""
    from rotequil_logs.calibration import align, psu_csv

    sim, files = bench
    trace = psu_csv.read_psu_csv(files.csv_path)
    bat = open_log(files.log_path, format="ulog").stream("battery[0]")
    found = align.estimate_clock_offset(bat.t_s, bat["current_a"], trace.t_s, trace.current_a)
    assert found.offset_s == pytest.approx(sim.clock_offset_s, abs=0.25)
