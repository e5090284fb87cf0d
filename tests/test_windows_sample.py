"""Windows of the sample campaign (simulated ULog) against the truth the simulator wrote beside it.

The phases are the simulator's own (segmentation is tested elsewhere); the calibration is the
truth's power-module error and idle power, so only the windows' statistics are under test.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from rotequil_logs.calibration import Calibration, apply_to_log
from rotequil_logs.comparison import compare_windows
from rotequil_logs.ingest import open_log
from rotequil_logs.model.params import SystemParams
from rotequil_logs.options import WindowOptions
from rotequil_logs.results import Phase, Window
from rotequil_logs.windows import compute_windows

CAMPAIGN = Path(__file__).resolve().parents[1] / "sample_data" / "campaign"


def flight_windows(flight: str) -> dict[str, tuple[Window, dict[str, Any]]]:
    truth = json.loads((CAMPAIGN / "logs" / flight / "truth.json").read_text())
    out = {}
    for name, v in truth["vehicles"].items():
        c = v["calibration"]
        cal = Calibration(
            vehicle=name, slope=c["slope"], offset_a=c["offset_a"], idle_power_w=v["idle_power_w"]
        )
        log = apply_to_log(open_log(CAMPAIGN / "logs" / flight / v["log"]), cal)
        phases = [Phase(p["name"], p["start_s"], p["end_s"]) for p in v["phases"]]
        (w,) = compute_windows(
            log, phases, kinematics=None, options=WindowOptions.model_validate({}),
            params=SystemParams.from_mapping(truth["system"]), beta_ref_deg=truth["beta_deg"],
            beta_source="none", omega_ref_rad_s=truth["omega_rad_s"],
        )  # fmt: skip
        out[name] = (w, v["window"])
    return out


@pytest.mark.parametrize("flight", ["static_b45", "rot_b45", "static_b60", "rot_b60"])
def test_sample_windows_match_the_simulators_truth(flight: str) -> None:
    for w, truth in flight_windows(flight).values():
        assert w.start_s == pytest.approx(truth["start_s"]) and w.end_s == pytest.approx(truth["end_s"])
        assert w.warnings == ()
        assert w.power_mean_w == pytest.approx(truth["propulsion_power_w"], rel=0.005)
        assert w.electrical_power_mean_w == pytest.approx(truth["electrical_power_w"], rel=0.005)
        assert w.voltage_mean_v == pytest.approx(truth["voltage_mean_v"], rel=0.005)
        assert w.current_mean_a == pytest.approx(truth["current_mean_a"], rel=0.005)
        assert w.covered_s == pytest.approx(20.0, abs=0.05)
        assert w.beta_source == "reference"
        assert w.model_power_w == pytest.approx(truth["model_power_w"], rel=1e-6)
        assert w.power_ci95_w is not None and w.n_eff is not None and w.ci_method == "n_eff"
        # 10 Hz samples, but the noise is correlated: fewer effective samples than samples
        assert 2 < w.n_eff < 200


@pytest.mark.parametrize("beta", [45, 60])
def test_sample_static_vs_rotating_saving(beta: int) -> None:
    static = flight_windows(f"static_b{beta}")
    rotating = flight_windows(f"rot_b{beta}")
    s = compare_windows([w for w, _ in static.values()], [w for w, _ in rotating.values()])
    true_static = sum(t["propulsion_power_w"] for _, t in static.values()) / 2
    true_rotating = sum(t["propulsion_power_w"] for _, t in rotating.values()) / 2
    truth = 100 * (true_static - true_rotating) / true_static
    assert s.saving_pct == pytest.approx(truth, abs=0.5)
    assert s.saving_ci95_pct[0] < truth < s.saving_ci95_pct[1]
    assert s.saving_pct > 0 and s.difference_w < 0
