"""A flight's timeline figure as page data without plotly's objects: the same data as plotly's own figure.

The reference is the figure built with plotly's own API (``make_subplots``, ``add_trace(row=)``,
``update_yaxes(row=)``) from the same parts, as the report built it before it had specs.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from pathlib import Path
from typing import Any

import pytest

from rotequil_logs.config import load_params, load_pipeline
from rotequil_logs.pipeline import ingest_logs, prepare_flight, run_campaign
from rotequil_logs.report import figures
from rotequil_logs.report.build import flight_views, report_data_from_campaign
from rotequil_logs.report.data import MAX_POINTS, FlightView
from rotequil_logs.report.figures import flight_timeline_figure, flight_timeline_figure_data
from rotequil_logs.report.page import figure_data

from .plotly_reference import array_values, canonical

ROOT = Path(__file__).resolve().parents[2]
PIPELINE = ROOT / "pipelines" / "demo.toml"


def _plotly_api_figure(view: FlightView, max_points: int) -> Any:
    """The timeline assembled with plotly's own API from :func:`figures._timeline`'s parts."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    parts = figures._timeline(view, max_points)
    fig = make_subplots(rows=parts.rows, cols=1, shared_xaxes=True, vertical_spacing=0.025)
    for row, props in parts.traces:
        fig.add_trace(go.Scatter(**props), row=row, col=1)
    fig.update_layout(shapes=parts.shapes, annotations=parts.annotations)
    for row, title in parts.y_titles:
        fig.update_yaxes(title_text=title, row=row, col=1, title_font={"size": 11})
    fig.update_xaxes(title_text=parts.x_title, row=parts.rows, col=1)
    fig.update_layout(template="plotly_white", **parts.layout)
    return fig


def _same(view: FlightView, max_points: int) -> dict[str, Any]:
    reference = figure_data(_plotly_api_figure(view, max_points))
    fast = flight_timeline_figure_data(view, max_points=max_points)
    assert canonical(fast) == canonical(reference)
    # the public plotly figure is the same figure
    assert canonical(figure_data(flight_timeline_figure(view, max_points=max_points))) == canonical(reference)
    return fast


@pytest.fixture(scope="module")
def campaign_views() -> tuple[FlightView, ...]:
    cfg = load_pipeline(PIPELINE)
    prepare = partial(prepare_flight, store=False, display_points=MAX_POINTS)
    result = run_campaign(cfg, prepare=prepare, keep_logs=False)
    return report_data_from_campaign(result, config=cfg, pipeline=PIPELINE).flights


def test_every_sample_flight_with_traces_reduced_for_display(campaign_views: tuple[FlightView, ...]) -> None:
    assert len(campaign_views) == 4
    for view in campaign_views:
        fig = _same(view, MAX_POINTS)
        assert len(fig["data"]) == sum(len(v.traces) for v in view.vehicles)
        assert fig["layout"]["template"]["layout"]["plot_bgcolor"] == "white"  # plotly_white


def test_whole_traces_downsampled_here_and_other_point_counts() -> None:
    result = run_campaign(load_pipeline(PIPELINE))
    views = flight_views(result.flights[:2])  # whole-rate traces: min-max reduced inside
    (view,) = views
    for points in (MAX_POINTS, 500, 37):
        fig = _same(view, points)
        assert all(len(array_values(t["x"])) <= points for t in fig["data"])


def test_edge_cases_one_vehicle_no_phases_missing_panels(campaign_views: tuple[FlightView, ...]) -> None:
    view = campaign_views[1]
    one = dataclasses.replace(view, vehicles=view.vehicles[:1])
    _same(one, MAX_POINTS)
    bare = dataclasses.replace(
        view,
        mode=None,
        beta_ref_deg=None,
        vehicles=tuple(dataclasses.replace(v, phases=(), windows=()) for v in view.vehicles),
    )
    fig = _same(bare, MAX_POINTS)
    assert "shapes" not in fig["layout"] and "mode not given" in fig["layout"]["title"]["text"]
    first = view.vehicles[0]
    few = dataclasses.replace(first, traces={k: t for i, (k, t) in enumerate(first.traces.items()) if i % 2})
    fig = _same(dataclasses.replace(view, vehicles=(few, view.vehicles[1])), MAX_POINTS)
    nothing = dataclasses.replace(first, traces={})
    fig = _same(dataclasses.replace(view, vehicles=(nothing,)), MAX_POINTS)
    assert fig["data"] == [] and "yaxis" in fig["layout"]


@pytest.mark.real_logs
def test_the_real_two_crazyflie_flight(real_logs: Path) -> None:
    cf = real_logs / "crazyflie"
    params = load_params(ROOT / "pipelines" / "crazyflie.toml").params
    result = ingest_logs([cf / "cf3_02", cf / "cf9_02"], params=params)
    assert not result.errors
    (view,) = flight_views(result.flights)
    assert {v.vehicle for v in view.vehicles} == {"cf3", "cf9"}
    fig = _same(view, MAX_POINTS)
    # every trace of both vehicles is drawn, each vehicle's in its own legend group
    assert len(fig["data"]) == sum(len(v.traces) for v in view.vehicles) >= 2
    assert {t["legendgroup"] for t in fig["data"]} == {"vehicle0", "vehicle1"}
