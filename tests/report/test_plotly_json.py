"""plotly's JSON without plotly's objects: each piece held to plotly's own (template, arrays, subplots, lines)."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import plotly.graph_objects as go
import plotly.io as pio
import pytest
from plotly.subplots import make_subplots

from rotequil_logs.report import plotly_json as pj
from rotequil_logs.report.page import figure_data

from .plotly_reference import assert_same_as_plotly, canonical


def _layout(fig: Any) -> dict[str, Any]:
    layout: dict[str, Any] = json.loads(pio.to_json(fig, validate=False, engine="json"))["layout"]
    layout.pop("template", None)
    return layout


@pytest.mark.parametrize("name", ["plotly_white", "plotly", "simple_white"])
def test_template_is_plotlys(name: str) -> None:
    fig = go.Figure()
    fig.update_layout(template=name)
    assert pj.template(name) == figure_data(fig)["layout"]["template"]


def test_plotly_js_is_plotlys_bundle() -> None:
    from plotly.offline import get_plotlyjs

    from rotequil_logs.report.page import plotly_js

    assert plotly_js() == get_plotlyjs()


def test_template_is_a_fresh_copy() -> None:
    first = pj.template()
    first["layout"]["font"] = {"size": 99}
    assert pj.template()["layout"]["font"] != {"size": 99}


def _plotly_encoded(values: np.ndarray) -> Any:
    """What plotly's own serialiser writes for ``values`` as a trace's data array (``customdata``)."""
    return figure_data(go.Figure(go.Scatter(customdata=values)))["data"][0].get("customdata")


@pytest.mark.parametrize(
    "values",
    [
        np.linspace(0.0, 1.0, 7),
        np.linspace(0.0, 1.0, 7).astype(np.float32),
        np.array([1.5, np.nan, -np.inf]),
        np.arange(10)[::3],  # not contiguous
        np.array([1, -2, 3], dtype=np.int64),  # fits int8
        np.array([1, 300], dtype=np.int64),  # int16
        np.array([1, 70_000], dtype=np.int64),  # int32
        np.array([1, 2**40], dtype=np.int64),  # no plotly.js type: a list
        np.array([3, 250], dtype=np.uint64),
        np.array([True, False]),  # bool: not a typed array
        np.zeros((2, 3)),
        np.array([], dtype=np.float64),
    ],
)
def test_arrays_are_encoded_as_plotly_encodes_them(values: np.ndarray) -> None:
    encoded = json.loads(json.dumps(pj.encode_arrays(values)), parse_constant=lambda _: None)
    assert canonical({"v": encoded}) == canonical({"v": _plotly_encoded(values)})


def test_arrays_are_lists_where_plotly_is_older_than_6(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(pj, "TYPED_ARRAYS", False)
    assert pj.encode_arrays({"x": np.array([1.5, 2.0]), "n": np.arange(3)}) == {
        "x": [1.5, 2.0],
        "n": [0, 1, 2],
    }


def test_typed_arrays_where_the_installed_plotly_writes_them() -> None:
    """What plotly's own serialiser does with a numpy array decides the answer (dicts from plotly 6 on)."""
    assert pj.TYPED_ARRAYS is isinstance(_plotly_encoded(np.arange(3.0)), dict)


def test_encode_walks_dicts_and_lists_and_leaves_ranges_as_lists() -> None:
    value = {
        "a": [np.float64(1.5), (np.int64(2), np.arange(3, dtype=np.int32))],
        "range": np.array([0.0, 1.0]),
    }
    out = pj.encode_arrays(value)
    assert out["a"][0] == 1.5 and type(out["a"][0]) is float
    assert out["a"][1][0] == 2 and type(out["a"][1][0]) is int
    assert out["a"][1][1] == _plotly_encoded(np.arange(3, dtype=np.int32))
    assert out["range"] == [0.0, 1.0]


@pytest.mark.parametrize(
    ("rows", "spacing"),
    [(r, s) for r in (1, 2, 3, 5, 7, 8) for s in (None, 0.025, 0.12) if s is None or s * (r - 1) < 1.0],
)
def test_subplots_shared_x_are_make_subplots(rows: int, spacing: float | None) -> None:
    kwargs: dict[str, Any] = {} if spacing is None else {"vertical_spacing": spacing}
    reference = _layout(make_subplots(rows=rows, cols=1, shared_xaxes=True, **kwargs))
    assert pj.subplots(rows, shared_xaxes=True, **kwargs) == reference


@pytest.mark.parametrize(
    ("heights", "spacing", "titles"),
    [
        ([0.6, 0.4], 0.2, ("Plateau means and fit", "Residuals")),
        ([0.45, 0.33, 0.22], 0.09, ("a", "b", "c")),
        ([1, 2, 3], 0.05, ("", "only the middle", "")),
        (None, None, ("one",)),
    ],
)
def test_subplots_with_heights_and_titles_are_make_subplots(
    heights: list[float] | None, spacing: float | None, titles: tuple[str, ...]
) -> None:
    rows = len(heights) if heights is not None else 2
    kwargs: dict[str, Any] = {"row_heights": heights, "subplot_titles": titles}
    if spacing is not None:
        kwargs["vertical_spacing"] = spacing
    reference = _layout(make_subplots(rows=rows, cols=1, **kwargs))
    assert pj.subplots(rows, **kwargs) == reference


def test_subplots_refuses_what_plotly_refuses() -> None:
    with pytest.raises(ValueError, match="rows"):
        pj.subplots(0)
    with pytest.raises(ValueError, match="row_heights"):
        pj.subplots(2, row_heights=[1.0])


@pytest.mark.parametrize("row", [None, 1, 2, 3])
def test_lines_and_bands_are_add_hline_hrect_vrect(row: int | None) -> None:
    fig = make_subplots(rows=3, cols=1) if row is not None else go.Figure()
    # plotly adds a line to a panel without traces only when asked: these helpers always add it
    where: dict[str, Any] = {} if row is None else {"row": row, "col": 1, "exclude_empty_subplots": False}
    fig.add_hline(y=0.25, line_dash="dot", **where)
    fig.add_hline(y=0.5, line_color="black", annotation_text="1/η, η = 0.8", **where)
    fig.add_hline(y=1.0, annotation_text="model", annotation_position="bottom right", **where)
    fig.add_hrect(y0=0.7, y1=0.9, fillcolor="rgba(0,0,0,0.08)", line_width=0, **where)
    fig.add_vrect(x0=2.0, x1=3.5, fillcolor="rgba(44,160,44,0.18)", line_width=0, **where)
    reference = _layout(fig)
    shapes = [
        pj.hline(0.25, row=row, line={"dash": "dot"}),
        pj.hline(0.5, row=row, line={"color": "black"}),
        pj.hline(1.0, row=row),
        pj.hrect(0.7, 0.9, row=row, fillcolor="rgba(0,0,0,0.08)", line={"width": 0}),
        pj.vrect(2.0, 3.5, row=row, fillcolor="rgba(44,160,44,0.18)", line={"width": 0}),
    ]
    annotations = [
        pj.hline_annotation(0.5, "1/η, η = 0.8", row=row),
        pj.hline_annotation(1.0, "model", position="bottom right", row=row),
    ]
    assert shapes == reference["shapes"]
    assert annotations == reference["annotations"][-2:]


@pytest.mark.parametrize("row", [1, 2, 3])
def test_traces_and_axis_titles_on_a_row_are_add_trace_and_update_axes(row: int) -> None:
    fig = make_subplots(rows=3, cols=1)
    fig.add_trace(go.Scatter(x=[1.0, 2.0], y=[3.0, 4.0], mode="lines", name="n"), row=row, col=1)
    fig.update_xaxes(title_text="t (s)", row=row, col=1)
    fig.update_yaxes(title_text="P (W)", row=row, col=1, title_font={"size": 11})
    reference = json.loads(pio.to_json(fig, validate=False, engine="json"))
    layout = pj.subplots(3)
    pj.title_axes(layout, row, x="t (s)")
    pj.title_axes(layout, row, y="P (W)", font={"size": 11})
    trace = pj.scatter(row, x=[1.0, 2.0], y=[3.0, 4.0], mode="lines", name="n")
    assert trace == reference["data"][0]
    reference["layout"].pop("template")
    assert layout == reference["layout"]
    assert pj.axis_key("x") == "xaxis" and pj.axis_key("y12") == "yaxis12"


def test_a_whole_spec_is_plotlys_figure_of_it() -> None:
    layout: dict[str, Any] = pj.subplots(
        2, row_heights=[0.6, 0.4], vertical_spacing=0.2, subplot_titles=("a", "b")
    )
    layout["shapes"] = [pj.hline(0.0, row=2, line={"dash": "dot"})]
    layout.update(
        {
            "title": {"text": "t &lt;b&gt;"},
            "height": 620,
            "legend": {"orientation": "h", "y": -0.12},
            "template": "plotly_white",
        }
    )
    layout["xaxis"]["title"] = {"text": "reported current (A)"}
    spec = {
        "data": [
            {
                "type": "scatter",
                "x": np.linspace(0, 1, 5),
                "y": np.linspace(0, 1, 5).astype(np.float32),
                "mode": "lines",
                "name": "fit",
                "line": {"color": "#1f77b4"},
                "xaxis": "x",
                "yaxis": "y",
            },
            {
                "type": "scatter",
                "x": [1.0, 2.0],
                "y": [float("nan"), 3.0],
                "mode": "markers",
                "marker": {"size": 8, "color": ["#2ca02c", "#d62728"]},
                "customdata": [[1.0, 2.0, 3]],
                "error_y": {"type": "data", "array": [0.1, float("nan")], "visible": True},
                "showlegend": False,
                "xaxis": "x2",
                "yaxis": "y2",
            },
        ],
        "layout": layout,
    }
    assert_same_as_plotly(spec)


def test_plotly_rewrites_a_spec_not_in_its_own_form() -> None:
    """The reference comparison catches a spec plotly would have rewritten (here a title as a bare string)."""
    spec = {"data": [], "layout": {"title": "bare"}}
    with pytest.raises(AssertionError):
        assert_same_as_plotly(spec)
