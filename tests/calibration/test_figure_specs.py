"""The calibration figures as specs: each is plotly's own figure of it, drawn from what the test knows.

``assert_same_as_plotly`` holds every spec to plotly's validated ``Figure``
of it (a property plotly does not know, or one not in its canonical form,
fails), and :func:`_with_plotly_api` to the figure assembled from the spec's
traces with plotly's own API (``make_subplots``, ``add_trace(row=)``,
``add_vrect`` / ``add_hline(row=)``, ``update_xaxes(title_text=, row=)``), as
the figures were built before they had specs. The contents are checked
against the record's own file, the bench log's samples and the Student t
quantile from scipy, not against the code that draws them.
"""

from __future__ import annotations

import base64
import json
import os
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import plotly.graph_objects as go
import pytest
from plotly.subplots import make_subplots
from scipy import stats

from rotequil_logs.calibration import (
    BenchCalibration,
    Calibration,
    calibrate_bench,
    read_psu_csv,
    reported_current_from_log,
    reported_current_from_trace,
)
from rotequil_logs.calibration.page import (
    MAX_POINTS,
    calibration_figure,
    calibration_figure_spec,
    calibration_fit_figure,
    calibration_fit_figure_spec,
)
from rotequil_logs.ingest import open_log
from rotequil_logs.report.campaign import calibration_figure_data
from rotequil_logs.report.page import figure_data
from rotequil_logs.report.plotly_json import page_figure
from tests.fresh_process import run_cli, run_python

from ..report.plotly_reference import assert_same_as_plotly, canonical

REPO = Path(__file__).resolve().parents[2]
RECORDS = [REPO / "calibration" / "quad1.json", REPO / "calibration" / "quad2.json"]
SIM_BENCH = REPO / "sample_data" / "campaign" / "calibration" / "bench" / "quad1"
#: the real supply layouts the other calibration tests calibrate with (reported: the Castle ESC log)
REAL_SUPPLIES = ["keysight_n6705_dlog-viewer_export.csv", "tyto_rcbenchmark_series1580.csv"]

USED, REJECTED, IDLE = "rgba(44,160,44,0.18)", "rgba(214,39,40,0.22)", "rgba(127,127,127,0.25)"


FIT_TITLES = ("Plateau means and fit (95 % confidence band)", "Residuals: supply − fit")
CURRENT = "reported current (A)"


def _with_plotly_api(spec: dict[str, Any], *, bench: BenchCalibration | None = None) -> dict[str, Any]:
    """The spec's traces and plateaus assembled with plotly's own API, as page data.

    The fit figure (``bench`` None) or the bench figure (its clock offset in the
    top panel's title); the grid, the axis titles and the layout are written
    here as the figures were specified, not taken from the spec.
    """
    fit_row = 1 if bench is None else 2
    residual_row = fit_row + 1
    if bench is None:
        fig = make_subplots(
            rows=2, cols=1, row_heights=[0.6, 0.4], vertical_spacing=0.2, subplot_titles=FIT_TITLES
        )
    else:
        top = (
            f"Currents on the bench log's clock (supply shifted by {bench.calibration.clock_offset_s:+.3f} s)"
        )
        fig = make_subplots(
            rows=3,
            cols=1,
            row_heights=[0.45, 0.33, 0.22],
            vertical_spacing=0.09,
            subplot_titles=(top, *FIT_TITLES),
        )
    for trace in spec["data"]:
        props = {k: v for k, v in trace.items() if k not in ("type", "xaxis", "yaxis")}
        row = 1 if trace["xaxis"] == "x" else int(trace["xaxis"][1:])
        fig.add_trace(go.Scatter(**props), row=row, col=1)
    if bench is not None:
        for p in bench.calibration.plateaus:
            colour = IDLE if p.idle else USED if p.used else REJECTED
            fig.add_vrect(x0=p.start_s, x1=p.end_s, fillcolor=colour, line_width=0, row=1, col=1)
    fig.add_hline(y=0.0, line_dash="dot", row=residual_row, col=1)
    fig.update_xaxes(title_text=CURRENT, row=fit_row, col=1)
    fig.update_yaxes(title_text="supply current (A)", row=fit_row, col=1)
    fig.update_xaxes(title_text=CURRENT, row=residual_row, col=1)
    fig.update_yaxes(title_text="residual (A)", row=residual_row, col=1)
    if bench is None:
        fig.update_layout(
            height=620,
            template="plotly_white",
            title=spec["layout"]["title"],
            legend={"orientation": "h", "y": -0.12},
        )
    else:
        fig.update_xaxes(title_text="log time (s)", row=1, col=1)
        fig.update_yaxes(title_text="current (A)", row=1, col=1)
        fig.update_layout(height=1100, template="plotly_white", legend={"orientation": "h", "y": 1.06})
    return figure_data(fig)


def _fit_page(cal: Calibration, *, title: str | None = None) -> dict[str, Any]:
    """The fit figure's page data, held to plotly's figure of its spec and to the plotly-API figure."""
    spec = calibration_fit_figure_spec(cal, title=title)
    page = assert_same_as_plotly(spec)
    assert canonical(page) == canonical(_with_plotly_api(spec))
    return page


def _bench_page(bench: BenchCalibration) -> dict[str, Any]:
    """The bench figure's page data, held as :func:`_fit_page` holds the fit figure's."""
    spec = calibration_figure_spec(bench)
    page = assert_same_as_plotly(spec)
    assert canonical(page) == canonical(_with_plotly_api(spec, bench=bench))
    return page


def _values(value: Any) -> npt.NDArray[np.float64]:
    """A trace's array as numbers, whether plotly wrote it as a list or as a typed array."""
    if isinstance(value, dict):
        raw = np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
        return raw.astype(np.float64)
    return np.asarray(value, dtype=np.float64)


def _traces(page: dict[str, Any]) -> dict[str, dict[str, Any]]:
    traces = {t["name"]: t for t in page["data"]}
    assert len(traces) == len(page["data"])  # every trace is named once
    return traces


def _on(trace: dict[str, Any]) -> tuple[str, str]:
    return trace["xaxis"], trace["yaxis"]


def _check_fit_panels(page: dict[str, Any], raw: dict[str, Any], *, fit: int, residual: int) -> None:
    """The fit and residual panels against the record's JSON (``raw``) and scipy's t quantile."""
    fit_axes = ("x", "y") if fit == 1 else (f"x{fit}", f"y{fit}")
    res_axes = (f"x{residual}", f"y{residual}")
    traces = _traces(page)
    plateaus = raw["plateaus"]
    used = [p for p in plateaus if p["used"]]
    rejected = [p for p in plateaus if not p["used"]]
    points = traces["plateaus (used)"]
    assert _on(points) == fit_axes
    assert list(_values(points["x"])) == [p["reported_a"] for p in used]
    assert list(_values(points["y"])) == [p["true_a"] for p in used]
    if rejected:
        outliers = traces["outlier (not used)"]
        assert _on(outliers) == fit_axes
        assert list(_values(outliers["x"])) == [p["reported_a"] for p in rejected]
        assert outliers["marker"]["symbol"] == "x"
    else:
        assert "outlier (not used)" not in traces
    (line,) = [t for name, t in traces.items() if name.startswith("fit: ")]
    assert _on(line) == fit_axes
    x, y = _values(line["x"]), _values(line["y"])
    np.testing.assert_allclose(y, raw["slope"] * x + raw["offset_a"], rtol=1e-12, atol=1e-12)
    xs = [p["reported_a"] for p in plateaus] or [0.0, 1.0]
    assert x[0] < min(xs) and x[-1] > max(xs)  # the line spans every plateau
    residuals = traces["residual"]
    assert _on(residuals) == res_axes
    assert list(_values(residuals["y"])) == [p["residual_a"] for p in plateaus]
    assert residuals["marker"]["color"] == ["#2ca02c" if p["used"] else "#d62728" for p in plateaus]
    banded = raw["covariance"] is not None and raw["dof"] > 0
    assert ("95 % confidence band" in traces) is banded
    assert ("95 % band of the fit" in traces) is banded
    if banded:
        var_s, var_o, cov = raw["covariance"]
        half = stats.t.ppf(0.975, raw["dof"]) * np.sqrt(var_s * x**2 + 2 * cov * x + var_o)
        band = traces["95 % confidence band"]
        assert _on(band) == fit_axes and band["fill"] == "toself"
        np.testing.assert_allclose(_values(band["x"]), np.concatenate([x, x[::-1]]))
        np.testing.assert_allclose(
            _values(band["y"]), np.concatenate([y + half, (y - half)[::-1]]), rtol=1e-9, atol=1e-12
        )
        about_zero = traces["95 % band of the fit"]
        assert _on(about_zero) == res_axes
        np.testing.assert_allclose(_values(about_zero["y"]), np.concatenate([half, -half[::-1]]), atol=1e-12)
    layout = page["layout"]
    zero_lines = [s for s in layout["shapes"] if s["type"] == "line"]
    assert [(s["y0"], s["y1"], s["yref"], s["line"]["dash"]) for s in zero_lines] == [
        (0.0, 0.0, res_axes[1], "dot")
    ]
    fx, fy = ("xaxis", "yaxis") if fit == 1 else (f"xaxis{fit}", f"yaxis{fit}")
    assert layout[fx]["title"] == {"text": "reported current (A)"}
    assert layout[fy]["title"] == {"text": "supply current (A)"}
    assert layout[f"xaxis{residual}"]["title"] == {"text": "reported current (A)"}
    assert layout[f"yaxis{residual}"]["title"] == {"text": "residual (A)"}


def _check_bench_figure(page: dict[str, Any], bench: BenchCalibration) -> None:
    """The bench figure's top panel against the bench's own samples, and its fit panels."""
    cal = bench.calibration
    traces = _traces(page)
    (reported,) = [t for name, t in traces.items() if name.startswith("reported (")]
    supply = traces["supply"]
    assert _on(reported) == ("x", "y") and _on(supply) == ("x", "y")
    for trace, values in ((reported, bench.reported.current_a), (supply, bench.psu.current_a)):
        y = _values(trace["y"])
        assert y.size <= min(2 * MAX_POINTS, np.size(values))
        # min-max downsampling keeps the peaks (float32 on the page)
        assert y.max() == np.float32(np.nanmax(values)) and y.min() == np.float32(np.nanmin(values))
    t_supply = _values(supply["x"])
    assert t_supply[0] == np.float32(bench.psu.t_s[0] + bench.alignment.offset_s)
    layout = page["layout"]
    rects = [s for s in layout["shapes"] if s["type"] == "rect"]
    expected = [(p.start_s, p.end_s, IDLE if p.idle else USED if p.used else REJECTED) for p in cal.plateaus]
    assert [(s["x0"], s["x1"], s["fillcolor"]) for s in rects] == expected
    assert all((s["xref"], s["yref"], s["line"]) == ("x", "y domain", {"width": 0}) for s in rects)
    assert layout["xaxis"]["title"] == {"text": "log time (s)"}
    assert layout["yaxis"]["title"] == {"text": "current (A)"}
    assert f"{cal.clock_offset_s:+.3f} s" in layout["annotations"][0]["text"]
    _check_fit_panels(page, cal.to_dict(), fit=2, residual=3)


@pytest.fixture(scope="module")
def sim_bench() -> BenchCalibration:
    """The sample campaign's simulated bench test of quad1, calibrated (what the demo's record came from)."""
    reported = reported_current_from_log(open_log(SIM_BENCH / "quad1_bench.ulg"))
    return calibrate_bench(reported, read_psu_csv(SIM_BENCH / "quad1_psu.csv"), vehicle="quad1")


@pytest.fixture(scope="module", params=REAL_SUPPLIES)
def real_bench(request: pytest.FixtureRequest) -> BenchCalibration:
    """The Castle Link ESC log calibrated against a real supply's file of the same test."""
    directory = REPO.parent / "shared" / "bench_csv"
    if not directory.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{directory} is missing: CI must run with ../shared beside the checkout.")
        pytest.skip(f"{directory} not present")
    esc = reported_current_from_trace(read_psu_csv(directory / "castle_link_esc_log.csv"))
    return calibrate_bench(esc, read_psu_csv(directory / request.param), vehicle="castle")


# ---------------------------------------------------------------- the report's figure: the record's fit


@pytest.mark.parametrize("record", RECORDS, ids=lambda p: p.stem)
def test_fit_figure_of_the_demo_records(record: Path) -> None:
    raw = json.loads(record.read_text(encoding="utf-8"))
    cal = Calibration.load(record)
    page = _fit_page(cal)
    _check_fit_panels(page, raw, fit=1, residual=2)
    assert page["layout"]["title"] == {"text": f"Current calibration of {raw['vehicle']}"}
    assert page["layout"]["height"] == 620
    assert canonical(calibration_figure_data(record)) == canonical(page)  # what the report's workers build


@pytest.mark.parametrize("record", RECORDS, ids=lambda p: p.stem)
def test_public_figure_is_plotlys_figure_of_the_spec(record: Path) -> None:
    cal = Calibration.load(record)
    fig = calibration_fit_figure(cal, title="quad")
    assert isinstance(fig, go.Figure)
    assert canonical(figure_data(fig)) == canonical(
        page_figure(calibration_fit_figure_spec(cal, title="quad"))
    )


def test_fit_figure_without_covariance_or_dof_has_no_band() -> None:
    cal = Calibration.load(RECORDS[0])
    for edited in (replace(cal, covariance=None), replace(cal, dof=0)):
        raw = {**cal.to_dict(), "covariance": edited.covariance, "dof": edited.dof}
        page = _fit_page(edited)
        _check_fit_panels(page, raw, fit=1, residual=2)
        names = [t["name"] for t in page["data"]]
        assert names[0] == "plateaus (used)" and names[1].startswith("fit: ") and names[2:] == ["residual"]


def test_fit_figure_marks_rejected_plateaus() -> None:
    cal = Calibration.load(RECORDS[1])
    assert all(p.used for p in cal.plateaus)  # the demo's records reject none: built here
    plateaus = tuple(replace(p, used=i not in (2, 5)) for i, p in enumerate(cal.plateaus))
    edited = replace(cal, plateaus=plateaus)
    page = _fit_page(edited)
    raw = json.loads(RECORDS[1].read_text(encoding="utf-8"))
    for i in (2, 5):
        raw["plateaus"][i]["used"] = False
    _check_fit_panels(page, raw, fit=1, residual=2)
    outliers = _traces(page)["outlier (not used)"]
    assert list(_values(outliers["y"])) == [raw["plateaus"][2]["true_a"], raw["plateaus"][5]["true_a"]]


def test_fit_figure_of_a_record_without_plateaus() -> None:
    cal = replace(Calibration.load(RECORDS[0]), plateaus=())
    page = _fit_page(cal)
    traces = _traces(page)
    assert (
        list(_values(traces["plateaus (used)"]["x"])) == [] and list(_values(traces["residual"]["x"])) == []
    )
    x = _values(next(t for n, t in traces.items() if n.startswith("fit: "))["x"])
    assert (x[0], x[-1]) == pytest.approx((-0.05, 1.05))  # the unit interval, padded 5 %


def test_titles_and_names_with_markup_are_shown_as_text() -> None:
    cal = replace(Calibration.load(RECORDS[0]), vehicle="<b>quad</b> & co")
    page = _fit_page(cal, title="Bench <i>7</i> & <br>more")
    assert page["layout"]["title"] == {"text": "Bench &lt;i&gt;7&lt;/i&gt; &amp; &lt;br&gt;more"}
    page = _fit_page(cal)
    assert page["layout"]["title"] == {"text": "Current calibration of &lt;b&gt;quad&lt;/b&gt; &amp; co"}


# ---------------------------------------------------------------- the calibrate command's page


def test_bench_figure_of_the_simulated_bench_log(sim_bench: BenchCalibration) -> None:
    cal = sim_bench.calibration
    assert any(p.idle for p in cal.plateaus)  # the idle plateau is drawn grey
    page = _bench_page(sim_bench)
    _check_bench_figure(page, sim_bench)
    assert "reported (battery[0].current_a)" in _traces(page)
    assert page["layout"]["height"] == 1100
    fit = _fit_page(cal)
    _check_fit_panels(fit, cal.to_dict(), fit=1, residual=2)
    assert canonical(figure_data(calibration_figure(sim_bench))) == canonical(page)


def test_bench_figure_of_the_real_bench_files(real_bench: BenchCalibration) -> None:
    page = _bench_page(real_bench)
    _check_bench_figure(page, real_bench)
    fit = _fit_page(real_bench.calibration)
    _check_fit_panels(fit, real_bench.calibration.to_dict(), fit=1, residual=2)


def test_bench_figure_shades_used_rejected_and_idle_plateaus(sim_bench: BenchCalibration) -> None:
    cal = sim_bench.calibration
    plateaus = tuple(replace(p, used=i % 3 != 1, idle=i in (0, 4)) for i, p in enumerate(cal.plateaus))
    bench = replace(sim_bench, calibration=replace(cal, plateaus=plateaus, reported_signal="esc[<0>] & more"))
    page = _bench_page(bench)
    _check_bench_figure(page, bench)
    colours = [s["fillcolor"] for s in page["layout"]["shapes"] if s["type"] == "rect"]
    assert colours[0] == colours[4] == IDLE and colours[1] == REJECTED and colours[2] == USED
    assert "reported (esc[&lt;0&gt;] &amp; more)" in _traces(page)


def test_bench_figure_without_plateaus_or_band(sim_bench: BenchCalibration) -> None:
    bench = replace(sim_bench, calibration=replace(sim_bench.calibration, plateaus=(), covariance=None))
    page = _bench_page(bench)
    _check_bench_figure(page, bench)
    assert [s["type"] for s in page["layout"]["shapes"]] == ["line"]


# ---------------------------------------------------------------- no plotly in a worker

_NO_PLOTLY = """
import json, sys
from rotequil_logs.report.campaign import calibration_figure_data
figure = calibration_figure_data(sys.argv[1])
roots = sorted({m.split(".")[0] for m in sys.modules})
print(json.dumps({"figure": figure, "roots": roots}))
"""


def test_calibration_figure_data_imports_no_plotly(tmp_path: Path) -> None:
    run = run_python(_NO_PLOTLY, RECORDS[0], cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert [m for m in out["roots"] if "plotly" in m] == []
    # and what it built is plotly's own figure of the record
    reference = figure_data(calibration_fit_figure(Calibration.load(RECORDS[0])))
    assert canonical(out["figure"]) == canonical(reference)


def test_calibrate_writes_its_page_without_plotly(tmp_path: Path, sim_bench: BenchCalibration) -> None:
    """The ``calibrate`` command draws its page from the spec: no plotly in the process, plotly's figure on the page."""
    args = [str(SIM_BENCH / "quad1_bench.ulg"), str(SIM_BENCH / "quad1_psu.csv"), "--vehicle", "quad1"]
    _, roots = run_cli(tmp_path, ["calibrate", *args, "--out", str(tmp_path / "q1.json")])
    assert [m for m in roots if "plotly" in m] == []
    html = (tmp_path / "q1.html").read_text(encoding="utf-8")
    (block,) = re.findall(
        r'<script type="application/json" data-figure="calibration-figure">(.*?)</script>', html, re.S
    )
    drawn = json.loads(block)
    reference = figure_data(calibration_figure(sim_bench))  # the same bench, calibrated in this process
    assert canonical({"data": drawn["data"], "layout": drawn["layout"]}) == canonical(reference)
