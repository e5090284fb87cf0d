"""A whole command's process (``ingest``, ``run``, ``report``, ``calibrate``) imports only what it uses: checked in a fresh subprocess."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.fresh_process import run_cli

REPO = Path(__file__).resolve().parents[1]
FLIGHT = REPO / "sample_data" / "campaign" / "logs" / "rot_b60"
LOG = FLIGHT / "rot_b60_quad1.ulg"


def _probe(tmp_path: Path, args: list[str]) -> tuple[dict[str, Any], list[str]]:
    """The CLI with ``args`` (and ``--json``) in a fresh process: its JSON document and the top-level modules it held."""
    run, roots = run_cli(tmp_path, args)
    doc: dict[str, Any] = json.loads(run.stdout)
    return doc, roots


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
