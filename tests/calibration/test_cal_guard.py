"""Calibration that cannot be misapplied: no silent replacement, no silently bad fit, no ignored option."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rotequil_logs.calibration import (
    Calibration,
    calibrate_bench,
    calibration_warnings,
    read_psu_csv,
    reported_current_from_log,
)
from rotequil_logs.cli import app
from rotequil_logs.flight import flight_summary
from rotequil_logs.ingest import open_log

from .synth import BenchTruth, make_bench, write_bench_ulog, write_psu_csv

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_data" / "campaign"
FLIGHT_AS_BENCH = SAMPLE / "logs" / "static_b45" / "static_b45_quad1.ulg"
PSU_QUAD1 = SAMPLE / "calibration" / "bench" / "quad1" / "quad1_psu.csv"

runner = CliRunner()


@pytest.fixture
def bench(tmp_path: Path) -> tuple[Path, Path]:
    data = make_bench(BenchTruth(slope=0.96, offset_a=0.15, clock_offset_s=5.6, psu_rate_hz=2.0, seed=21))
    return write_bench_ulog(tmp_path / "bench.ulg", data), write_psu_csv(tmp_path / "psu.csv", data)


def _calibrate(*args: str) -> tuple[int, str, str]:
    res = runner.invoke(app, ["calibrate", *args])
    return res.exit_code, res.stdout, res.stderr


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# ------------------------------------------------------------------ never silently replaced


def test_default_record_is_not_replaced_without_force(
    bench: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    log, csv = bench
    monkeypatch.chdir(tmp_path)
    code, _, err = _calibrate(str(log), str(csv), "--vehicle", "quad1")
    assert code == 0, err
    record = tmp_path / "calibration" / "quad1.json"
    before = _digest(record)
    first = Calibration.load(record)

    code, out, err = _calibrate(str(log), str(csv), "--vehicle", "quad1", "--json")
    assert code == 2 and out == ""
    assert "calibration/quad1.json already exists" in err
    assert "the calibration of 'quad1'" in err and f"slope {first.slope:.5f}" in err
    assert "--force" in err and "Traceback" not in err
    assert _digest(record) == before  # untouched

    code, out, err = _calibrate(str(log), str(csv), "--vehicle", "quad1", "--json", "--force")
    assert code == 0, err
    assert json.loads(out)["record"] == str(Path("calibration") / "quad1.json")
    assert Calibration.load(record).slope == pytest.approx(first.slope)


def test_explicit_out_and_page_are_not_replaced_without_force(
    bench: tuple[Path, Path], tmp_path: Path
) -> None:
    log, csv = bench
    out = tmp_path / "elsewhere" / "q.json"
    out.parent.mkdir()
    out.write_text("my notes, not a record\n", encoding="utf-8")
    code, _, err = _calibrate(str(log), str(csv), "--vehicle", "q", "--out", str(out))
    assert code == 2
    assert f"{out} already exists (not a readable calibration record)" in err
    assert out.read_text(encoding="utf-8") == "my notes, not a record\n"
    assert not out.with_suffix(".html").exists()  # nothing written at all

    fresh, page = tmp_path / "fresh.json", tmp_path / "page.html"
    page.write_text("<p>someone's page</p>", encoding="utf-8")
    code, _, err = _calibrate(
        str(log), str(csv), "--vehicle", "q", "--out", str(fresh), "--report", str(page)
    )
    assert code == 2 and f"{page} already exists (a calibration page)" in err
    assert not fresh.exists()

    code, _, err = _calibrate(
        str(log), str(csv), "--vehicle", "q", "--out", str(fresh), "--report", str(page), "--force"
    )
    assert code == 0, err
    assert Calibration.load(fresh).vehicle == "q" and "Plotly" in page.read_text(encoding="utf-8")


# ------------------------------------------------------------------ a fit that fails its own checks


def test_flight_log_as_bench_log_exits_2_and_writes_nothing(tmp_path: Path) -> None:
    """The issue's case: a flight log given as the bench log fits with R² far below 0.995."""
    out = tmp_path / "cal" / "quad1.json"
    code, stdout, err = _calibrate(
        str(FLIGHT_AS_BENCH), str(PSU_QUAD1), "--vehicle", "quad1", "--out", str(out), "--json"
    )
    assert code == 2
    assert stdout == "" and "Traceback" not in err
    assert "fails its own checks, so nothing was written" in err
    assert "R² = 0." in err and "is below 0.995" in err
    assert "--accept-warnings" in err
    assert not out.exists() and not out.with_suffix(".html").exists()
    assert not out.parent.exists() or list(out.parent.iterdir()) == []


def test_accept_warnings_writes_a_record_that_keeps_them(tmp_path: Path) -> None:
    out = tmp_path / "quad1.json"
    code, stdout, err = _calibrate(
        str(FLIGHT_AS_BENCH),
        str(PSU_QUAD1),
        "--vehicle",
        "quad1",
        "--out",
        str(out),
        "--json",
        "--accept-warnings",
    )
    assert code == 0, err
    doc = json.loads(stdout)
    assert doc["r2"] < 0.995
    (r2_warning,) = [w for w in doc["failed_checks"] if w.startswith("R² = ")]
    assert set(doc["failed_checks"]) <= set(doc["warnings"])
    assert "written despite 1 failed check" in err or "failed check(s)" in err

    record = Calibration.load(out)
    assert record.r2 is not None and record.r2 < 0.995
    assert r2_warning in record.failed_checks and r2_warning in record.warnings
    raw = json.loads(out.read_text(encoding="utf-8"))
    assert r2_warning in raw["failed_checks"] and r2_warning in raw["warnings"]

    # repeated wherever the record is applied
    repeated = calibration_warnings(record, record=str(out))
    assert any(
        w.startswith(
            f"calibration of 'quad1' ({out}), written despite failed checks (--accept-warnings): R² = "
        )
        for w in repeated
    )
    assert len(repeated) == len(set(record.warnings) | set(record.failed_checks))
    from rotequil_logs.calibration import apply_to_log

    flight = apply_to_log(open_log(SAMPLE / "logs" / "rot_b45" / "rot_b45_quad1.ulg"), record)
    summary = flight_summary(flight, vehicle="quad1", calibration=record, record=str(out))
    for w in repeated:
        assert w in summary["warnings"]
    assert summary["calibration"]["failed_checks"] == list(record.failed_checks)


@pytest.mark.parametrize(
    ("truth", "check"),
    [
        (BenchTruth(levels=(0.4, 3.0), seed=12), "plateaus were used in the fit (fewer than 4)"),
        (BenchTruth(quadratic_per_a=0.03, knee_a=5.1, seed=8), "the sensor is not linear"),
    ],
)
def test_each_failed_check_refuses_then_accepts(tmp_path: Path, truth: BenchTruth, check: str) -> None:
    data = make_bench(truth)
    log, csv = write_bench_ulog(tmp_path / "b.ulg", data), write_psu_csv(tmp_path / "p.csv", data)
    out = tmp_path / "r.json"
    code, _, err = _calibrate(str(log), str(csv), "--vehicle", "q", "--out", str(out))
    assert code == 2 and check in err and "nothing was written" in err
    assert not out.exists()
    code, _, err = _calibrate(str(log), str(csv), "--vehicle", "q", "--out", str(out), "--accept-warnings")
    assert code == 0, err
    record = Calibration.load(out)
    assert any(check in w for w in record.failed_checks)
    assert any(check in w and "written despite failed checks" in w for w in calibration_warnings(record))


def test_clean_fit_has_no_failed_checks_and_nothing_to_repeat(bench: tuple[Path, Path]) -> None:
    log, csv = bench
    cal = calibrate_bench(
        reported_current_from_log(open_log(log)), read_psu_csv(csv), vehicle="q"
    ).calibration
    assert cal.failed_checks == () and cal.warnings == ()
    assert calibration_warnings(cal) == []


def test_old_record_without_the_new_keys_still_loads(tmp_path: Path) -> None:
    """Records written before failed_checks / vehicle_ids: their warnings are still repeated."""
    raw = json.loads((REPO / "calibration" / "quad1.json").read_text(encoding="utf-8"))
    del raw["failed_checks"], raw["vehicle_ids"]
    raw["warnings"] = ["R² = 0.9000 is below 0.995: check the clock offset."]
    path = tmp_path / "old.json"
    path.write_text(json.dumps(raw), encoding="utf-8")
    old = Calibration.load(path)
    assert old.failed_checks == () and old.vehicle_ids == ()
    assert calibration_warnings(old) == [
        "calibration of 'quad1': R² = 0.9000 is below 0.995: check the clock offset."
    ]


# ------------------------------------------------------------------ options naming what does not exist


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--current-col", "Amps", "no column named 'Amps' for --current-col; its columns are 'Time (s)', 'Voltage (V)', 'Current (A)'"),
        ("--voltage-col", "Volts", "no column named 'Volts' for --voltage-col; its columns are 'Time (s)'"),
        ("--time-col", "clock", "no column named 'clock' for --time-col; its columns are 'Time (s)'"),
        ("--channel", "2", "no channel 2 for --channel; it has one output (columns 'Time (s)', 'Voltage (V)', 'Current (A)')"),
    ],
)  # fmt: skip
def test_an_option_naming_nothing_lists_what_exists(
    bench: tuple[Path, Path], tmp_path: Path, option: str, value: str, message: str
) -> None:
    log, _ = bench
    csv = tmp_path / "one.csv"
    csv.write_text("Time (s),Voltage (V),Current (A)\n0,16,0.4\n1,16,0.4\n2,16,3.0\n", encoding="utf-8")
    out = tmp_path / "r.json"
    code, stdout, err = _calibrate(str(log), str(csv), "--vehicle", "q", "--out", str(out), option, value)
    assert code == 2 and stdout == ""
    assert message in err, err
    assert "Traceback" not in err and not out.exists()


def test_ingest_repeats_the_warnings_of_an_accepted_record(tmp_path: Path) -> None:
    out = tmp_path / "quad1.json"
    code, _, err = _calibrate(
        str(FLIGHT_AS_BENCH), str(PSU_QUAD1), "--vehicle", "quad1", "--out", str(out), "--accept-warnings"
    )
    assert code == 0, err
    record = Calibration.load(out)
    flight = SAMPLE / "logs" / "rot_b45" / "rot_b45_quad1.ulg"
    for _ in range(2):  # every ingest, not only the first
        res = runner.invoke(
            app, ["ingest", str(flight), "--calibration", str(out), "--store", str(tmp_path / "s"), "--json"]
        )
        assert res.exit_code == 0, res.stderr
        (entry,) = json.loads(res.stdout)["flights"]
        assert calibration_warnings(record, record=str(out)) == [
            w for w in entry["warnings"] if w.startswith("calibration of 'quad1'")
        ]
        assert any("written despite failed checks" in w and "R² = " in w for w in entry["warnings"])
