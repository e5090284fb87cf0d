"""A whole ``ingest`` process imports only what it uses: checked in a fresh subprocess."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
FLIGHT = REPO / "sample_data" / "campaign" / "logs" / "rot_b60"
LOG = FLIGHT / "rot_b60_quad1.ulg"

# run the CLI as `python -m rotequil_logs` would, then list the heavy modules the process holds
_PROBE = """
import json, runpy, sys
out, args = sys.argv[1], sys.argv[2:]
sys.argv = ["rotequil_logs", *args]
try:
    runpy.run_module("rotequil_logs", run_name="__main__", alter_sys=True)
except SystemExit as stop:
    code = stop.code
else:
    code = 0
roots = sorted({m.split(".")[0] for m in sys.modules})
with open(out, "w") as fh:
    json.dump({"code": code, "roots": roots}, fh)
"""


def _probe(tmp_path: Path, args: list[str]) -> tuple[dict[str, Any], list[str]]:
    """The CLI with ``args`` in a fresh process: its JSON document and the top-level modules it held."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    report = tmp_path / "modules.json"
    run = subprocess.run(
        [sys.executable, "-c", _PROBE, str(report), *args],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    probe = json.loads(report.read_text())
    assert probe["code"] == 0, run.stderr
    doc: dict[str, Any] = json.loads(run.stdout)
    return doc, list(probe["roots"])


@pytest.mark.parametrize(
    "logs",
    [
        [LOG],
        # a formation flight with motion capture: the clocks are aligned by cross-correlation
        [LOG, FLIGHT / "rot_b60_quad2.ulg", FLIGHT / "rot_b60_mocap.bag"],
    ],
    ids=["one-ulog", "formation-with-mocap"],
)
def test_ingest_with_windows_imports_no_scipy(tmp_path: Path, logs: list[Path]) -> None:
    args = ["ingest", *map(str, logs), "--store", str(tmp_path / "store"), "--json"]
    doc, roots = _probe(tmp_path, args)
    flights = doc["flights"]
    assert len(flights) == len(logs) - (1 if len(logs) > 1 else 0)  # one per vehicle; the mocap joins them
    for flight in flights:
        # the windows' 95 % intervals (Student t at n_eff - 1) were computed in this process
        assert flight["windows"] and all(w["power_ci95_w"] is not None for w in flight["windows"])
        if len(logs) > 1:
            assert flight["alignment"], flight["alignment"]
    heavy = [m for m in ("scipy", "plotly", "jinja2", "pandas") if m in roots]
    assert heavy == []


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_run_with_its_fits_and_report_imports_no_scipy(tmp_path: Path, jobs: str) -> None:
    """The campaign fits (η, the joint η-and-drag fit, the savings' Welch tests) need no scipy."""
    pipeline = REPO / "pipelines" / "demo.toml"
    args = ["run", str(pipeline), "--store", str(tmp_path / "store"), "--out", str(tmp_path / "r.html")]
    doc, roots = _probe(tmp_path, [*args, "--jobs", jobs, "--json"])
    campaign = doc["campaign"]
    # the fits ran here: η with its interval, and each β's saving with its interval and p-value
    assert campaign["eta"] is not None and campaign["eta_ci95"] is not None
    assert campaign["rows"] and all(r["p_value"] is not None for r in campaign["rows"])
    assert (tmp_path / "r.html").is_file()
    assert [m for m in ("scipy", "plotly", "pandas") if m in roots] == []


def test_report_from_a_store_imports_no_pandas_scipy_or_plotly(tmp_path: Path) -> None:
    """The stored streams are read into numpy without pyarrow's conversion (which imports pandas)."""
    pipeline = REPO / "pipelines" / "demo.toml"
    store = tmp_path / "store"
    doc, _ = _probe(
        tmp_path, ["run", str(pipeline), "--store", str(store), "--out", str(tmp_path / "a.html"), "--json"]
    )
    again = tmp_path / "again"
    again.mkdir()
    report = again / "b.html"
    doc2, roots = _probe(
        again, ["report", str(pipeline), "--store", str(store), "--out", str(report), "--json"]
    )
    assert report.is_file() and doc2["campaign"] == doc["campaign"]  # the same numbers, from the store
    assert [m for m in ("scipy", "plotly", "pandas") if m in roots] == []


def test_calibrate_with_its_outlier_tests_and_page_imports_no_scipy_or_plotly(tmp_path: Path) -> None:
    """The fit's outlier and curvature tests and its intervals use our own Student t; the page is specs."""
    bench = REPO / "sample_data" / "campaign" / "calibration" / "bench" / "quad1"
    out = tmp_path / "quad1.json"
    args = ["calibrate", str(bench / "quad1_bench.ulg"), str(bench / "quad1_psu.csv"), "--vehicle", "quad1"]
    doc, roots = _probe(tmp_path, [*args, "--out", str(out), "--json"])
    record = json.loads(out.read_text())
    # the tests and intervals ran in this process: the fit's 95 % intervals and the curvature test
    assert (
        doc["slope"] == record["slope"]
        and record["slope_ci95"][0] < record["slope"] < record["slope_ci95"][1]
    )
    assert record["curvature_p"] is not None and record["idle_power_ci95_w"] is not None
    assert out.with_suffix(".html").is_file()
    assert [m for m in ("scipy", "plotly", "pandas") if m in roots] == []
