"""The calibration record: exact JSON round trip, atomic save, clear errors on bad files."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotequil_logs import __version__
from rotequil_logs.calibration import SCHEMA_VERSION, Calibration, PlateauRecord, SourceFile
from rotequil_logs.errors import CalibrationError, InputFileError

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
opt = st.none() | finite
pair = st.tuples(finite, finite)
text = st.text(max_size=40)

plateaus = st.builds(
    PlateauRecord,
    start_s=finite,
    end_s=finite,
    reported_a=finite,
    true_a=finite,
    reported_std_a=finite,
    true_std_a=finite,
    n_reported=st.integers(0, 10**6),
    n_true=st.integers(0, 10**6),
    voltage_v=finite,
    power_w=finite,
    residual_a=finite,
    used=st.booleans(),
    idle=st.booleans(),
)
calibrations = st.builds(
    Calibration,
    vehicle=text,
    slope=finite,
    offset_a=finite,
    slope_ci95=st.none() | pair,
    offset_ci95_a=st.none() | pair,
    r2=opt,
    covariance=st.none() | st.tuples(finite, finite, finite),
    dof=st.integers(0, 100),
    residual_std_a=opt,
    plateaus=st.lists(plateaus, max_size=8).map(tuple),
    idle_power_w=finite,
    idle_power_std_w=opt,
    idle_power_ci95_w=st.none() | pair,
    idle_current_a=opt,
    idle_source=text,
    clock_offset_s=finite,
    clock_offset_method=st.sampled_from(["cross-correlation", "forced", "none"]),
    clock_correlation=opt,
    current_range_a=st.none() | pair,
    true_current_range_a=st.none() | pair,
    curvature_p=opt,
    trusted_range_a=st.none() | pair,
    fit_method=text,
    reported_signal=text,
    psu_columns=text,
    warnings=st.lists(text, max_size=4).map(tuple),
    sources=st.lists(st.builds(SourceFile, role=text, path=text, sha256=text), max_size=2).map(tuple),
    created_utc=text,
    tool_version=text,
)


@settings(max_examples=150, deadline=None)
@given(calibrations)
def test_round_trip_is_exact(cal: Calibration) -> None:
    assert Calibration.from_dict(json.loads(json.dumps(cal.to_dict(), allow_nan=False))) == cal
    with tempfile.TemporaryDirectory() as d:
        path = cal.save(Path(d) / "sub" / "rec.json")
        assert Calibration.load(path) == cal
        assert os.listdir(path.parent) == ["rec.json"]  # no temporary file left behind


def test_record_carries_the_contract_keys(tmp_path: Path) -> None:
    cal = Calibration(
        vehicle="quad1",
        slope=0.95,
        offset_a=0.2,
        slope_ci95=(0.94, 0.96),
        offset_ci95_a=(0.1, 0.3),
        r2=0.9999,
        plateaus=(PlateauRecord(0.0, 5.0, 0.2, 0.4, residual_a=0.001, idle=True),),
        idle_power_w=6.4,
        tool_version=__version__,
    )
    doc = json.loads(cal.save(tmp_path / "quad1.json").read_text())
    assert next(iter(doc)) == "schema_version" and doc["schema_version"] == SCHEMA_VERSION
    for key in ("vehicle", "slope", "offset_a", "slope_ci95", "offset_ci95_a", "r2", "residuals_a", "plateaus",
                "idle_power_w", "idle_power_std_w", "clock_offset_s", "current_range_a", "warnings", "sources",
                "created_utc", "tool_version", "n_plateaus"):  # fmt: skip
        assert key in doc, key
    assert doc["plateaus"][0]["duration_s"] == 5.0
    assert doc["residuals_a"] == [0.001]
    assert cal.summary()["n_plateaus"] == 1


def test_save_replaces_atomically(tmp_path: Path) -> None:
    path = tmp_path / "q.json"
    Calibration(vehicle="a", slope=1.0, offset_a=0.0).save(path)
    Calibration(vehicle="b", slope=2.0, offset_a=0.0).save(path)
    assert Calibration.load(path).vehicle == "b"
    assert sorted(os.listdir(tmp_path)) == ["q.json"]


def test_non_finite_core_values_refused() -> None:
    with pytest.raises(CalibrationError, match="slope must be a finite number"):
        Calibration(vehicle="q", slope=float("nan"), offset_a=0.0)


@pytest.mark.parametrize(
    ("content", "error", "message"),
    [
        ("{not json", CalibrationError, r"not valid JSON \(line 1"),
        ("[1, 2]", CalibrationError, "expected a JSON object"),
        ('{"slope": 1}', CalibrationError, "no integer schema_version"),
        (
            '{"schema_version": 99, "vehicle": "q", "slope": 1, "offset_a": 0}',
            CalibrationError,
            "schema_version 99 is newer",
        ),
        ('{"schema_version": 1, "vehicle": "q", "offset_a": 0}', CalibrationError, "key 'slope' is missing"),
        (
            '{"schema_version": 1, "vehicle": "q", "slope": "x", "offset_a": 0}',
            CalibrationError,
            "malformed field",
        ),
    ],
)
def test_bad_records(tmp_path: Path, content: str, error: type[Exception], message: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(error, match=message):
        Calibration.load(path)


def test_missing_record(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="no such calibration record"):
        Calibration.load(tmp_path / "none.json")
