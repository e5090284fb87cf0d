"""The campaign summary's figures and the model's two as specs: each exactly what plotly makes of it."""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rotequil_logs.config import load_pipeline
from rotequil_logs.model.params import SystemParams
from rotequil_logs.model.plots import (
    MAX_OMEGA_CURVES,
    power_analysis_html,
    power_vs_beta_figure,
    power_vs_beta_figure_spec,
    power_vs_omega_figure,
    power_vs_omega_figure_spec,
)
from rotequil_logs.pipeline import prepare_flight, run_campaign
from rotequil_logs.report import figures
from rotequil_logs.report.build import report_data_from_campaign
from rotequil_logs.report.campaign import _SUMMARY, _summary_figure
from rotequil_logs.report.data import MAX_POINTS, BetaRow, CampaignSummary, FlightView, ReportData
from rotequil_logs.report.page import figure_data
from rotequil_logs.report.plotly_json import page_figure
from tests.fresh_process import run_python

from .plotly_reference import array_values, assert_same_as_plotly
from .synth import HOSTILE, flight, report_data

ROOT = Path(__file__).resolve().parents[2]
PIPELINE = ROOT / "pipelines" / "demo.toml"

Spec = Callable[[ReportData], dict[str, Any]]

#: Every summary figure's spec builder, by its name in the report.
BUILDERS: dict[str, Spec] = {
    "power_vs_beta_measured_figure": figures.power_vs_beta_measured_figure_spec,
    "saving_figure": figures.saving_figure_spec,
    "ratio_figure": figures.ratio_figure_spec,
    "power_vs_omega_measured_figure": figures.power_vs_omega_measured_figure_spec,
}


@pytest.fixture(scope="module")
def demo() -> ReportData:
    """The sample campaign's report data, as ``run`` builds it."""
    cfg = load_pipeline(PIPELINE)
    prepare = partial(prepare_flight, store=False, display_points=MAX_POINTS)
    result = run_campaign(cfg, prepare=prepare, keep_logs=False)
    return report_data_from_campaign(result, config=cfg, pipeline=PIPELINE)


def _all_same(data: ReportData) -> dict[str, dict[str, Any]]:
    """Every summary figure of ``data`` held to plotly's; the page data by figure name."""
    return {name: assert_same_as_plotly(build(data)) for name, build in BUILDERS.items()}


def _floats(array: Any) -> np.ndarray:
    """A float64 array of the page data (typed or a list), decoded."""
    values = array_values(array)
    assert values.dtype == np.float64
    return values


def _names(fig: dict[str, Any]) -> list[str]:
    return [t["name"] for t in fig["data"]]


def _campaign(data: ReportData, **changes: Any) -> ReportData:
    return dataclasses.replace(data, campaign=dataclasses.replace(data.campaign, **changes))


def _measured_windows(data: ReportData, mode: str) -> int:
    """Windows of ``mode`` with a power and a β (the window's or the flight's): one marker each."""
    return sum(
        1
        for f in data.flights
        if f.mode == mode
        for v in f.vehicles
        for w in v.windows
        if w.power_mean_w is not None and (w.beta_mean_deg is not None or f.beta_ref_deg is not None)
    )


def test_the_report_draws_every_summary_figure_from_its_spec() -> None:
    assert [builder for _, builder, _ in _SUMMARY] == list(BUILDERS)


def test_the_demo_campaign(demo: ReportData) -> None:
    assert demo.campaign.eta is not None and demo.campaign.eta_ci95 is not None
    made = _all_same(demo)
    for name, build in BUILDERS.items():
        assert _summary_figure(name, demo) == page_figure(build(demo))
    beta = made["power_vs_beta_measured_figure"]
    assert _names(beta)[:4] == [
        "model, static",
        "model, rotating at ω*",
        f"model / η (η = {demo.campaign.eta:.3f}), static",
        f"model / η (η = {demo.campaign.eta:.3f}), rotating",
    ]
    static_windows, rotating_windows = beta["data"][4], beta["data"][5]
    assert len(static_windows["x"]) == _measured_windows(demo, "static") > 0
    assert len(rotating_windows["x"]) == _measured_windows(demo, "rotating") > 0
    assert beta["data"][6]["x"] == [r.beta_deg for r in demo.campaign.rows if r.static_power_w is not None]
    ratio = made["ratio_figure"]["layout"]
    # 1/η, its interval's band and the model's line at 1, in the order plotly's add_hline/add_hrect add them
    lo, hi = demo.campaign.eta_ci95
    assert [(s["type"], s["y0"], s["y1"]) for s in ratio["shapes"]] == [
        ("line", 1.0 / demo.campaign.eta, 1.0 / demo.campaign.eta),
        ("rect", 1.0 / hi, 1.0 / lo),
        ("line", 1.0, 1.0),
    ]
    assert [a["text"] for a in ratio["annotations"]] == [f"1/η, η = {demo.campaign.eta:.3f}", "model"]
    saving = made["saving_figure"]
    assert saving["data"][1]["x"] == [r.beta_deg for r in demo.campaign.rows if r.saving_pct is not None]
    assert [(s["y0"], s["line"]) for s in saving["layout"]["shapes"]] == [(0.0, {"dash": "dot"})]
    omega = made["power_vs_omega_measured_figure"]
    flight_betas = sorted({f.beta_ref_deg for f in demo.flights if f.beta_ref_deg is not None})
    assert _names(omega) == [
        *(f"β = {b:g}°" for b in flight_betas),
        "ω* (thrust vertical)",
        "measured rotating windows",
    ]


def test_the_model_figures_of_the_demo_campaign(demo: ReportData) -> None:
    betas = [r.beta_deg for r in demo.campaign.rows]
    assert betas
    beta = assert_same_as_plotly(power_vs_beta_figure_spec(params=demo.params, highlight_beta_deg=betas))
    assert _names(beta)[2:] == ["static, requested β", "rotating, requested β"]
    omega = assert_same_as_plotly(power_vs_omega_figure_spec(betas, params=demo.params))
    assert _names(omega) == [*(f"β = {b:g}°" for b in sorted(set(betas))), "ω* (thrust vertical)"]


def test_no_fitted_eta(demo: ReportData) -> None:
    made = _all_same(_campaign(demo, eta=None, eta_ci95=None))
    assert not any("η" in n for n in _names(made["power_vs_beta_measured_figure"]))
    ratio = made["ratio_figure"]["layout"]
    assert len(ratio["shapes"]) == 1 and [a["text"] for a in ratio["annotations"]] == ["model"]


def test_eta_without_its_interval(demo: ReportData) -> None:
    made = _all_same(_campaign(demo, eta_ci95=None))
    assert [s["type"] for s in made["ratio_figure"]["layout"]["shapes"]] == ["line", "line"]
    assert len(made["power_vs_beta_measured_figure"]["data"]) == 8


def test_an_interval_that_is_not_positive_draws_no_band() -> None:
    data = report_data()
    made = _all_same(_campaign(data, eta_ci95=(-0.1, 0.9)))
    assert [s["type"] for s in made["ratio_figure"]["layout"]["shapes"]] == ["line", "line"]


def test_only_static_flights() -> None:
    data = report_data()
    rows = tuple(
        dataclasses.replace(
            r, rotating_power_w=None, saving_pct=None, saving_ci95_pct=None, p_value=None, n_rotating=0
        )
        for r in data.campaign.rows
    )
    static = dataclasses.replace(
        data,
        flights=tuple(f for f in data.flights if f.mode == "static"),
        campaign=CampaignSummary(rows=rows),
    )
    made = _all_same(static)
    beta = made["power_vs_beta_measured_figure"]
    assert _names(beta) == [
        "model, static",
        "model, rotating at ω*",
        "windows, static",
        "windows, rotating",
        "measured static: mean ± std",
        "measured rotating: mean ± std",
    ]
    assert beta["data"][3]["x"] == [] and beta["data"][5]["x"] == []
    assert made["saving_figure"]["data"][1]["x"] == []
    assert made["power_vs_omega_measured_figure"]["data"][-1]["x"] == []


def test_no_windows_and_no_rows() -> None:
    data = report_data()
    bare = tuple(
        dataclasses.replace(f, vehicles=tuple(dataclasses.replace(v, windows=()) for v in f.vehicles))
        for f in data.flights
    )
    made = _all_same(dataclasses.replace(data, flights=bare, campaign=CampaignSummary()))
    assert all(t["x"] == [] for t in made["ratio_figure"]["data"])
    # the model's curves still span 0 to 60 deg (no β measured)
    assert _floats(made["saving_figure"]["data"][0]["x"])[[0, -1]].tolist() == [0.0, 60.0]
    nothing = dataclasses.replace(data, flights=(), campaign=CampaignSummary())
    made = _all_same(nothing)
    assert _names(made["power_vs_omega_measured_figure"])[:2] == ["β = 45°", "β = 60°"]  # the default angles


def test_windows_without_beta() -> None:
    data = report_data()
    no_beta = tuple(
        FlightView(
            name=f.name,
            mode=f.mode,
            beta_ref_deg=None,
            vehicles=tuple(
                dataclasses.replace(
                    v, windows=tuple(dataclasses.replace(w, beta_mean_deg=None) for w in v.windows)
                )
                for v in f.vehicles
            ),
        )
        for f in data.flights
    )
    made = _all_same(dataclasses.replace(data, flights=no_beta))
    assert all(t["x"] == [] for t in made["ratio_figure"]["data"])  # a window needs a β to be placed
    omega = made["power_vs_omega_measured_figure"]
    # the curves come from the campaign's β; the windows are drawn over ω_C, their text without a β
    assert _names(omega)[:2] == [f"β = {r.beta_deg:g}°" for r in data.campaign.rows]
    measured = omega["data"][-1]
    assert len(measured["x"]) == sum(
        1
        for f in data.flights
        if f.mode == "rotating"
        for v in f.vehicles
        for w in v.windows
        if w.omega_mean_rad_s is not None
    )
    assert measured["text"] and not any("β" in t for t in measured["text"])


def test_names_from_logs_stay_escaped() -> None:
    made = _all_same(report_data(flight_names=(HOSTILE, HOSTILE)))
    text = json.dumps(made)
    assert "<img" not in text and "&lt;img" in text


def test_many_tether_angles() -> None:
    betas = [float(b) for b in np.linspace(5.0, 85.0, 12)]
    flights = []
    rows = []
    for beta in betas:
        flights.append(flight(f"rot_b{beta:g}", mode="rotating", beta=beta, duration_s=30.0, rate_hz=20.0))
        rows.append(
            BetaRow(
                beta_deg=beta,
                static_power_w=None,
                rotating_power_w=66.0,
                saving_pct=None,
                saving_ci95_pct=None,
                p_value=None,
                model_saving_pct=None,
            )
        )
    data = dataclasses.replace(
        report_data(), flights=tuple(flights), campaign=CampaignSummary(rows=tuple(rows))
    )
    made = _all_same(data)
    omega = made["power_vs_omega_measured_figure"]
    assert len(omega["data"]) == MAX_OMEGA_CURVES + 2  # the curves drawn, ω*, the measured windows
    assert _names(omega)[0] == "β = 5°" and _names(omega)[MAX_OMEGA_CURVES - 1] == "β = 85°"
    # the β axis runs 15 deg past the largest β, but stops at 85 deg
    assert _floats(made["power_vs_beta_measured_figure"]["data"][0]["x"])[-1] == 85.0
    assert _floats(made["saving_figure"]["data"][0]["x"])[-1] == 85.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"highlight_beta_deg": (30.0, 60.0)},
        {"highlight_beta_deg": [60.0], "induced": "glauert", "drag_coeff_kg_m": 0.02, "beta_max_deg": 70.0},
        {"params": SystemParams(quad_mass_kg=1.2)},
    ],
)
def test_the_model_power_vs_beta(kwargs: dict[str, Any]) -> None:
    fig = assert_same_as_plotly(power_vs_beta_figure_spec(**kwargs))
    marks = len(kwargs.get("highlight_beta_deg", ()))
    assert len(fig["data"]) == (4 if marks else 2)
    if marks:
        assert _floats(fig["data"][2]["x"]).tolist() == pytest.approx(list(kwargs["highlight_beta_deg"]))


@pytest.mark.parametrize(
    "betas",
    [
        [],
        [60.0],
        [45.0, 60.0, 45.0],
        [float(b) for b in range(5, 86, 5)],  # 17 angles: MAX_OMEGA_CURVES of them drawn
    ],
)
def test_the_model_power_vs_omega(betas: list[float]) -> None:
    fig = assert_same_as_plotly(power_vs_omega_figure_spec(betas, drag_coeff_kg_m=0.01))
    curves = min(len(set(betas)), MAX_OMEGA_CURVES)
    assert len(fig["data"]) == curves + (1 if betas else 0)
    if betas:
        assert fig["data"][-1]["name"] == "ω* (thrust vertical)"


def test_the_model_page_draws_the_plotly_figures() -> None:
    betas = [30.0, 45.0, 60.0]
    page = power_analysis_html(betas, induced="glauert", drag_coeff_kg_m=0.01)
    blocks = re.findall(
        r'<script type="application/json" data-figure="([^"]+)">(.*?)</script>', page, re.DOTALL
    )
    drawn = {div: json.loads(text) for div, text in blocks}
    reference = {
        "power-vs-beta": figure_data(
            power_vs_beta_figure(induced="glauert", drag_coeff_kg_m=0.01, highlight_beta_deg=betas)
        ),
        "power-vs-omega": figure_data(power_vs_omega_figure(betas, induced="glauert", drag_coeff_kg_m=0.01)),
    }
    assert list(drawn) == list(reference)
    for div, fig in reference.items():
        assert {k: drawn[div][k] for k in ("data", "layout")} == json.loads(
            json.dumps(fig), parse_constant=lambda _: None
        )


# build every summary figure in a fresh process, then list the top-level modules it holds
_PROBE = """
import json, sys
from rotequil_logs.report.campaign import _SUMMARY, _summary_figure
from tests.report.synth import report_data

data = report_data()
made = {builder: _summary_figure(builder, data) for _, builder, _ in _SUMMARY}
roots = sorted({m.split(".")[0] for m in sys.modules})
with open(sys.argv[1], "w") as fh:
    json.dump({"figures": made, "roots": roots}, fh)
"""


def test_the_summary_figures_are_built_without_plotly(tmp_path: Path) -> None:
    out = tmp_path / "probe.json"
    run = run_python(_PROBE, out, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    probe = json.loads(out.read_text())
    assert [m for m in ("plotly", "_plotly_utils") if m in probe["roots"]] == []
    # and they are the figures plotly makes (built here, where plotly is imported)
    data = report_data()
    assert probe["figures"] == json.loads(json.dumps(_all_same(data)))
