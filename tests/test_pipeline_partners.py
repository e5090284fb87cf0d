"""``run`` gives each vehicle its formation partners, as ``ingest`` does (β from the vehicles' separation)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from rotequil_logs.config import PipelineConfig, load_pipeline
from rotequil_logs.errors import ConfigError
from rotequil_logs.pipeline import (
    CampaignResult,
    FlightResult,
    ProcessOptions,
    campaign_partners,
    ingest_logs,
    process_flight,
    run_campaign,
)
from tests.campaign_runs import page_without_time, run_json, stored_bytes

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = ROOT / "sample_data" / "campaign"
LOGS = CAMPAIGN / "logs"
ROT = LOGS / "rot_b45"
Q1, Q2, MOCAP = ROT / "rot_b45_quad1.ulg", ROT / "rot_b45_quad2.ulg", ROT / "rot_b45_mocap.bag"
ELL_M = 1.0  # the sample campaign's tether (truth.json "system")


def _pipeline(
    tmp_path: Path, logs: dict[str, list[Path]], *, name: str = "rot_b45", mode: str = "rotating"
) -> Path:
    """A pipeline TOML of one flight of the sample campaign, written in ``tmp_path``."""
    entries = "\n".join(f"{k} = [{', '.join(json.dumps(str(p)) for p in v)}]" for k, v in logs.items())
    text = f"""
[campaign]
name = "partners"

[system]
quad_mass_kg = 0.7
payload_mass_kg = 0.6
tether_length_m = {ELL_M}
rotor_radius_m = 0.1
rotors = 4

[[vehicles]]
name = "quad1"

[[vehicles]]
name = "quad2"

[[flights]]
name = "{name}"
mode = "{mode}"
beta_deg = 45.0
[flights.logs]
{entries}

[window]
phase = "hover"
last_s = 20
"""
    path = tmp_path / "partners.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _doc(result: CampaignResult) -> str:
    return json.dumps(
        {"flights": [f.to_dict() for f in result.flights], "errors": [e.to_dict() for e in result.errors]},
        sort_keys=True,
        default=str,
    )


def _options(config: PipelineConfig) -> ProcessOptions:
    """What ``ingest --beta 45`` with the pipeline's tables is given (the flight's name comes from the logs)."""
    return ProcessOptions(
        beta_ref_deg=45.0, mode="rotating", segmentation=config.segmentation, window=config.window
    )


@pytest.fixture(scope="module")
def no_mocap(tmp_path_factory: pytest.TempPathFactory) -> tuple[PipelineConfig, CampaignResult]:
    path = _pipeline(tmp_path_factory.mktemp("no_mocap"), {"quad1": [Q1], "quad2": [Q2]})
    config = load_pipeline(path)
    return config, run_campaign(config)


def _pyulog_xyz_sim(path: Path, offset_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Simulator times (s) and ENU positions of ``vehicle_local_position``, read with pyulog.

    ``offset_s`` is the log's clock offset from the simulator's truth
    (``t_sim = log t_s + offset_s``).
    """
    ulog = ULog(str(path), ["vehicle_local_position"])
    d = ulog.get_dataset("vehicle_local_position").data
    t = offset_s + (d["timestamp"].astype(np.float64) - ulog.start_timestamp) / 1e6
    ned = np.column_stack([d["x"], d["y"], d["z"]]).astype(np.float64)
    return t, ned[:, [1, 0, 2]] * np.array([1.0, 1.0, -1.0])  # NED -> ENU


def test_run_without_mocap_takes_beta_from_the_partner_as_ingest_does(
    no_mocap: tuple[PipelineConfig, CampaignResult],
) -> None:
    config, run = no_mocap
    assert not run.errors and [f.vehicle for f in run.flights] == ["quad1", "quad2"]
    ingest = ingest_logs([Q1, Q2], options=_options(config))
    assert not ingest.errors
    for mine, theirs in zip(run.flights, ingest.flights, strict=True):
        assert mine.vehicle == theirs.vehicle
        assert [w.beta_source for w in mine.windows] == ["vehicles"]
        assert mine.kinematics.beta_source == "vehicles"
        # the same document, windows (β, power) and all: sources, alignment, phases, warnings
        assert [w.to_dict() for w in mine.windows] == [w.to_dict() for w in theirs.windows]
        assert json.dumps(mine.to_dict(), default=str) == json.dumps(theirs.to_dict(), default=str)
        other = Q2 if mine.vehicle == "quad1" else Q1
        assert [(s.path, s.role) for s in mine.sources][1:] == [(str(other), "partner")]


def test_run_without_mocap_beta_is_the_simulators_truth(
    no_mocap: tuple[PipelineConfig, CampaignResult],
) -> None:
    _config, run = no_mocap
    truth = json.loads((CAMPAIGN / "truth.json").read_text(encoding="utf-8"))
    (flight,) = [f for f in truth["flights"] if f["name"] == "rot_b45"]
    for f in run.flights:
        (w,) = f.windows
        assert w.beta_source == "vehicles"
        assert w.beta_mean_deg == pytest.approx(flight["windows"][f.vehicle]["beta_deg"], abs=0.3)


def test_run_without_mocap_beta_is_the_separation_of_the_two_vehicles(
    no_mocap: tuple[PipelineConfig, CampaignResult],
) -> None:
    """β = asin(d / 2ℓ), d between the two vehicles' positions as pyulog reads them, on their UTC clocks."""
    _config, run = no_mocap
    (quad1, _quad2) = run.flights
    (w,) = quad1.windows
    assert w.beta_source == "vehicles"
    offsets = json.loads((ROT / "truth.json").read_text(encoding="utf-8"))["clock_offsets"]["offsets_s"]
    t1, p1 = _pyulog_xyz_sim(Q1, offsets["quad1"])
    t2, p2 = _pyulog_xyz_sim(Q2, offsets["quad2"])
    t = offsets["quad1"] + np.arange(w.start_s, w.end_s, 0.05)  # the window, on the simulator's clock
    p1_at = np.column_stack([np.interp(t, t1, p1[:, k]) for k in range(3)])
    p2_at = np.column_stack([np.interp(t, t2, p2[:, k]) for k in range(3)])
    d = np.linalg.norm(p1_at - p2_at, axis=1)
    expected = float(np.mean(np.degrees(np.arcsin(d / (2 * ELL_M)))))
    assert 44.0 < expected < 46.0  # the geometry itself is the 45° formation
    assert w.beta_mean_deg == pytest.approx(expected, abs=0.1)


def test_with_mocap_of_the_payload_no_partner_is_read_and_the_windows_are_ingests(tmp_path: Path) -> None:
    path = _pipeline(tmp_path, {"quad1": [Q1], "quad2": [Q2], "shared": [MOCAP]})
    config = load_pipeline(path)
    run = run_campaign(config)
    ingest = ingest_logs([Q1, Q2, MOCAP], options=_options(config))
    for mine, theirs in zip(run.flights, ingest.flights, strict=True):
        assert [w.beta_source for w in mine.windows] == ["mocap"]
        assert [w.to_dict() for w in mine.windows] == [w.to_dict() for w in theirs.windows]
        assert mine.phases == theirs.phases
        assert [s.role for s in mine.sources] == ["vehicle", "pose"]  # the partner was not read
        assert [s.role for s in theirs.sources] == ["vehicle", "pose", "partner"]


def test_process_flight_reads_partners_always_or_only_where_needed() -> None:
    always = process_flight([Q1, MOCAP], vehicle="quad1", partners=[Q2])
    needed = process_flight([Q1, MOCAP], vehicle="quad1", partners=[Q2], partners_when="needed")
    alone = process_flight([Q1, MOCAP], vehicle="quad1")
    assert [s.role for s in always.sources] == ["vehicle", "pose", "partner"]
    assert json.dumps(needed.to_dict(), default=str) == json.dumps(alone.to_dict(), default=str)
    assert [w.to_dict() for w in always.windows] == [w.to_dict() for w in alone.windows]
    # without motion capture the partner is needed, and read
    used = process_flight([Q1], vehicle="quad1", partners=[Q2], partners_when="needed")
    assert used.kinematics.beta_source == "vehicles"
    assert [s.role for s in used.sources] == ["vehicle", "partner"]
    with pytest.raises(ConfigError, match="partners_when must be one of always, needed"):
        process_flight([Q1], partners=[Q2], partners_when="sometimes")  # type: ignore[arg-type]


def test_campaign_partners_are_the_other_vehicles_own_logs(tmp_path: Path) -> None:
    extra = tmp_path / "extra_quad2.ulg"
    extra.write_bytes(Q2.read_bytes())
    config = load_pipeline(_pipeline(tmp_path, {"quad1": [Q1], "quad2": [Q2, extra], "shared": [MOCAP]}))
    assert campaign_partners(config, "rot_b45", "quad1") == [Q2, extra]
    assert campaign_partners(config, "rot_b45", "quad2") == [Q1]


def _by_vehicle(result: CampaignResult) -> dict[str, FlightResult]:
    return {f.vehicle: f for f in result.flights}


@pytest.mark.parametrize("damage", ["corrupt", "missing"])
def test_a_partner_that_cannot_be_read_leaves_the_flight_standing_with_a_warning(
    tmp_path: Path, damage: str
) -> None:
    bad = tmp_path / "broken_quad2.ulg"
    if damage == "corrupt":
        bad.write_bytes(b"this is no flight log\n" * 50)
    config = load_pipeline(_pipeline(tmp_path, {"quad1": [Q1], "quad2": [bad]}), check_files=False)
    result = run_campaign(config)
    quad1 = _by_vehicle(result)["quad1"]
    assert "quad2" not in _by_vehicle(result)  # its own flight fails, alone
    (error,) = result.errors
    assert error.source.startswith("rot_b45/quad2")
    (named,) = [
        w for w in quad1.warnings if w.startswith("broken_quad2.ulg: not used for the formation kinematics")
    ]
    assert str(bad) in named  # the reason names the file too
    assert [s.role for s in quad1.sources] == ["vehicle"]
    # without a partner nor motion capture, the rotating vehicle's β is its circle's
    assert [w.beta_source for w in quad1.windows] == ["circle"]
    alone = process_flight([Q1], vehicle="quad1", options=_flight_options(config))
    assert [w.to_dict() for w in quad1.windows] == [w.to_dict() for w in alone.windows]


def _flight_options(config: PipelineConfig) -> ProcessOptions:
    """The options :func:`process_campaign_flight` gives the flight ``rot_b45``."""
    return ProcessOptions(
        beta_ref_deg=45.0,
        mode="rotating",
        name="rot_b45",
        segmentation=config.segmentation,
        window=config.window,
    )


def test_a_partner_without_a_shared_clock_is_left_out_with_a_warning() -> None:
    """A partner log with no absolute time and no position is not aligned: left out, loudly."""
    from rotequil_logs.ingest import open_log

    q2 = open_log(Q2)
    clockless = dataclasses.replace(
        q2, start_utc=None, streams={k: v for k, v in q2.streams.items() if k != "local_position"}
    )
    res = process_flight([Q1], vehicle="quad1", partners=[clockless], partners_when="needed")
    assert any(w.startswith("rot_b45_quad2.ulg: not used for the formation kinematics") for w in res.warnings)
    assert res.kinematics.beta_source == "circle"


def test_run_jobs_2_same_as_jobs_1_with_partners(
    tmp_path: Path, no_mocap: tuple[PipelineConfig, CampaignResult]
) -> None:
    config, serial = no_mocap
    assert _doc(run_campaign(config, jobs=2)) == _doc(serial)
    path = _pipeline(tmp_path, {"quad1": [Q1], "quad2": [Q2]})

    one = run_json(path, tmp_path, "one")
    assert [w["beta_source"] for f in one["flights"] for w in f["windows"]] == ["vehicles", "vehicles"]
    assert run_json(path, tmp_path, "two", "--jobs", "2") == one
    pages = [page_without_time(tmp_path / f"{tag}.html") for tag in ("one", "two")]
    assert pages[0] == pages[1]
    stored = stored_bytes(tmp_path / "one")
    assert len(stored) >= 2 * 5 and stored_bytes(tmp_path / "two") == stored
