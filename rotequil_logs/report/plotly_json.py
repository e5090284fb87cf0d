"""plotly figures as page data, without plotly's objects.

A plotly ``Figure`` validates every property it is given against plotly's
schema. The first figure of a process pays for the schema (the template and
the validator modules, ~0.15 s here) and every figure after it ~0.01–0.03 s;
a campaign's report has a dozen figures, built in every worker process. The
report's figures are therefore written as *specs*: plain dicts in plotly's
own JSON form (``{"data": [...], "layout": {...}}``, every property spelled
out as plotly's JSON gives it back, numpy arrays where plotly takes arrays).
:func:`page_figure` turns a spec into what the page draws, as plotly's
``Figure`` would serialise it; :func:`plotly_figure` gives the plotly
``Figure`` of the same spec (what the public ``*_figure`` functions return).

The pieces plotly would compute are computed here the way plotly computes
them: the template (read from plotly's own package data), the typed-array
encoding of numpy arrays (plotly >= 6), ``make_subplots``' axes and
subplot titles (:func:`subplots`), and the shapes and annotations of
``add_hline`` / ``add_hrect`` / ``add_vrect``. The tests hold each of them to
plotly's own, and every report figure's spec to plotly's validation of it.

Nothing here imports plotly, except :func:`plotly_figure`.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Mapping, Sequence
from functools import cache
from typing import Any, Literal

import numpy as np

__all__ = [
    "axis_ids",
    "axis_key",
    "encode_arrays",
    "hline",
    "hline_annotation",
    "hrect",
    "package_data",
    "package_data_bytes",
    "page_figure",
    "plotly_figure",
    "scatter",
    "subplots",
    "template",
    "title_axes",
    "vrect",
]

#: The template every report figure uses.
DEFAULT_TEMPLATE = "plotly_white"

#: numpy dtypes plotly.js reads as typed arrays, by their plotly.js short names.
_TYPED = {
    "int8": "i1",
    "uint8": "u1",
    "int16": "i2",
    "uint16": "u2",
    "int32": "i4",
    "uint32": "u4",
    "float32": "f4",
    "float64": "f8",
}

#: Keys plotly never encodes as typed arrays (``_plotly_utils.utils.is_skipped_key``).
_SKIPPED_KEYS = frozenset({"geojson", "layer", "layers", "range"})


def package_data_bytes(name: str) -> bytes:
    """The bytes of plotly's package data file ``name`` (``plotly.min.js``, ``templates/plotly.json``).

    Read from the installed plotly's folder without importing plotly, as
    plotly itself reads it (``pkgutil.get_data("plotly", "package_data/" + name)``).
    """
    import importlib.util
    from pathlib import Path

    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:  # pragma: no cover - plotly is a dependency
        raise ModuleNotFoundError("plotly is not installed")
    return (Path(next(iter(spec.submodule_search_locations))) / "package_data" / name).read_bytes()


def package_data(name: str) -> str:
    """The text (UTF-8) of plotly's package data file ``name``, as :func:`package_data_bytes` reads it."""
    return package_data_bytes(name).decode("utf-8")


@cache
def _template_text(name: str) -> str:
    return package_data(f"templates/{name}.json")


def template(name: str = DEFAULT_TEMPLATE) -> dict[str, Any]:
    """plotly's template ``name`` as its JSON (a fresh copy), read from plotly's package data.

    The same as ``layout.template`` in the JSON of a ``Figure`` with
    ``template=name``, without importing plotly (which builds and validates
    the template object on first use).
    """
    value: dict[str, Any] = json.loads(_template_text(name))
    return value


def _plotly_major() -> int:
    """plotly's major version; 0 where its metadata cannot be read (lists, which every plotly.js reads)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        major = version("plotly").split(".", 1)[0]
    except PackageNotFoundError:  # pragma: no cover - plotly without its metadata (vendored)
        return 0
    return int(major) if major.isdigit() else 0


#: Whether the installed plotly writes numpy arrays as typed arrays (plotly >= 6; before: lists).
#: Worked out once, at import: processes forked after it inherit the answer.
TYPED_ARRAYS: bool = _plotly_major() >= 6


def _typed_array(array: np.ndarray) -> Any:
    """``array`` as plotly.js's typed-array spec, as ``_plotly_utils.utils.to_typed_array_spec`` makes it.

    With plotly < 6 (whose plotly.js may not read typed arrays), a list, as that plotly writes it.
    """
    v = np.ascontiguousarray(array)
    if v.size == 0 or not TYPED_ARRAYS:
        return v.tolist()
    # plotly.js has no 64-bit integers: the smallest integer type that holds the values
    if v.dtype in (np.int64, np.uint64):
        lo, hi = int(v.min()), int(v.max())
        prefix = "" if v.dtype == np.int64 else "u"
        for bits in (8, 16, 32):
            kind = np.dtype(f"{prefix}int{bits}")
            info = np.iinfo(kind)
            if info.min <= lo and hi <= info.max:
                v = v.astype(kind)
                break
        else:
            return v.tolist()
    short = _TYPED.get(str(v.dtype))
    if short is None:
        return v.tolist()
    spec: dict[str, Any] = {"dtype": short, "bdata": base64.b64encode(v.tobytes()).decode("ascii")}
    if v.ndim > 1:
        spec["shape"] = str(v.shape)[1:-1]
    return spec


def encode_arrays(value: Any, key: str | None = None) -> Any:
    """``value`` with every numpy array as plotly's typed-array spec and numpy scalars as Python numbers.

    Dicts and lists are walked (tuples become lists, as in JSON); the keys
    plotly never encodes (``range`` and the like) keep their values as lists.
    """
    if isinstance(value, np.ndarray):
        return value.tolist() if key in _SKIPPED_KEYS else _typed_array(value)
    if isinstance(value, Mapping):
        return {str(k): encode_arrays(v, str(k)) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [encode_arrays(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def page_figure(spec: Mapping[str, Any]) -> dict[str, Any]:
    """A figure spec as the page draws it: what ``figure_data(plotly_figure(spec))`` gives.

    Parameters
    ----------
    spec : mapping
        ``{"data": [trace, ...], "layout": {...}}`` in plotly's JSON form;
        ``layout["template"]`` is a template's name (default
        :data:`DEFAULT_TEMPLATE`) or its JSON.

    Returns
    -------
    dict
        ``{"data": [...], "layout": {...}}``, arrays as typed arrays and the
        template in full, ready for :class:`~rotequil_logs.report.page.PageFigure`.
    """
    layout = dict(spec.get("layout", {}))
    name = layout.pop("template", DEFAULT_TEMPLATE)
    value: dict[str, Any] = _as_json(
        {"data": encode_arrays(list(spec.get("data", []))), "layout": encode_arrays(layout)}
    )
    # a template's name: its JSON, read from plotly's own file (parsed once, not round-tripped)
    value["layout"]["template"] = template(name) if isinstance(name, str) else _as_json(name)
    return value


def _as_json(value: Any) -> Any:
    """``value`` as plotly's serialiser gives it back: tuples as lists, NaN and infinities as null."""
    return json.loads(json.dumps(value, default=_json_default), parse_constant=lambda _: None)


def plotly_figure(spec: Mapping[str, Any]) -> Any:
    """The plotly ``Figure`` of a spec (plotly validates every property)."""
    import plotly.graph_objects as go

    layout = dict(spec.get("layout", {}))
    layout.setdefault("template", DEFAULT_TEMPLATE)
    return go.Figure({"data": list(spec.get("data", [])), "layout": layout})


def axis_ids(row: int | None) -> tuple[str, str]:
    """The x and y axis ids of subplot ``row`` of a one-column grid (``("x", "y")``, ``("x2", "y2")``, ...).

    ``None`` (a figure without subplots) is the first.
    """
    if row is None or row == 1:
        return "x", "y"
    return f"x{row}", f"y{row}"


def axis_key(axis_id: str) -> str:
    """The layout key of an axis id (``x`` → ``xaxis``, ``y2`` → ``yaxis2``)."""
    return axis_id[0] + "axis" + axis_id[1:]


def scatter(row: int | None, **props: Any) -> dict[str, Any]:
    """A scatter trace on subplot ``row``, as ``add_trace(go.Scatter(**props), row=row, col=1)`` leaves it.

    plotly names the row's axes on the trace, the first row's too (``"x"``, ``"y"``).
    """
    x_id, y_id = axis_ids(row)
    return {"type": "scatter", **props, "xaxis": x_id, "yaxis": y_id}


def title_axes(
    layout: dict[str, Any],
    row: int | None,
    *,
    x: str | None = None,
    y: str | None = None,
    font: Mapping[str, Any] | None = None,
) -> None:
    """``update_xaxes(title_text=x, ...)`` / ``update_yaxes(title_text=y, ...)`` of subplot ``row``, in place.

    ``font`` is the titles' ``title_font``; a title left None is not touched.
    The layout must hold the row's axes (:func:`subplots`).
    """
    for axis_id, text in zip(axis_ids(row), (x, y), strict=True):
        if text is not None:
            title: dict[str, Any] = {"text": text}
            if font is not None:
                title["font"] = dict(font)
            layout[axis_key(axis_id)]["title"] = title


def subplots(
    rows: int,
    *,
    vertical_spacing: float | None = None,
    row_heights: Sequence[float] | None = None,
    shared_xaxes: bool = False,
    subplot_titles: Sequence[str] | None = None,
) -> dict[str, Any]:
    """The layout ``make_subplots(rows=rows, cols=1, ...)`` starts a figure with (its axes and titles).

    Computed as plotly computes it (rows from the top, the same float
    arithmetic), so the domains are equal to the last bit.

    Parameters
    ----------
    rows : int
        Panels, one above the other.
    vertical_spacing : float, optional
        Gap between panels (fraction of the plot height); plotly's default
        ``0.3 / rows``, ``0.5 / rows`` with ``subplot_titles``.
    row_heights : sequence of float, optional
        Relative heights of the panels, top first; default equal.
    shared_xaxes : bool
        Every panel's x axis matches the bottom one's, whose tick labels alone are shown.
    subplot_titles : sequence of str, optional
        A title above each panel (an empty one: none); plotly's 16 px font.

    Returns
    -------
    dict
        ``xaxis``, ``yaxis``, ``xaxis2``, ... and, with titles, ``annotations``.
    """
    if rows < 1:
        raise ValueError(f"rows must be at least 1 (got {rows})")
    if vertical_spacing is None:
        spacing = (0.3 if subplot_titles is None else 0.5) / rows
    else:
        spacing = float(vertical_spacing)
    if row_heights is None:
        heights = [(1.0 - spacing * (rows - 1)) / rows] * rows
    else:
        if len(row_heights) != rows:
            raise ValueError(f"row_heights needs {rows} values (got {len(row_heights)})")
        cum_sum = float(sum(row_heights))
        heights = [(1.0 - spacing * (rows - 1)) * (h / cum_sum) for h in row_heights]
        heights = list(reversed(heights))  # plotly lays rows out from the bottom
    starts = [sum(heights[:r]) + r * spacing for r in range(rows)][::-1]  # the top row first
    layout: dict[str, Any] = {}
    y_domains = []
    for r in range(rows):
        y0 = min(max(starts[r], 0.0), 1.0) if -0.01 < starts[r] < 1.01 else starts[r]
        end = starts[r] + heights[-1 - r]
        y1 = min(max(end, 0.0), 1.0) if -0.01 < end < 1.01 else end
        x_id, y_id = axis_ids(r + 1)
        layout[axis_key(x_id)] = {"anchor": y_id, "domain": [0.0, 1.0]}
        layout[axis_key(y_id)] = {"anchor": x_id, "domain": [y0, y1]}
        y_domains.append((y0, y1))
    if shared_xaxes and rows > 1:
        bottom = axis_ids(rows)[0]
        for r in range(1, rows):
            layout[axis_key(axis_ids(r)[0])].update({"matches": bottom, "showticklabels": False})
    titles = [
        {
            "y": y_domains[i][1],
            "xref": "paper",
            "x": 0.5,
            "yref": "paper",
            "text": text,
            "showarrow": False,
            "font": {"size": 16},
            "xanchor": "center",
            "yanchor": "bottom",
        }
        for i, text in enumerate(subplot_titles or ())
        if text and i < rows
    ]
    if titles:
        layout["annotations"] = titles
    return layout


def hline(y: float, *, row: int | None = None, line: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The shape ``add_hline(y, row=row, col=1)`` adds: a line across the panel's width at ``y``."""
    x_id, y_id = axis_ids(row)
    shape: dict[str, Any] = {
        "type": "line",
        "x0": 0,
        "x1": 1,
        "xref": f"{x_id} domain",
        "y0": y,
        "y1": y,
        "yref": y_id,
    }
    if line:
        shape["line"] = dict(line)
    return shape


def hline_annotation(
    y: float,
    text: str,
    *,
    position: Literal["top right", "bottom right"] = "top right",
    row: int | None = None,
) -> dict[str, Any]:
    """The annotation ``add_hline(y, annotation_text=text, annotation_position=position)`` adds."""
    x_id, y_id = axis_ids(row)
    return {
        "showarrow": False,
        "text": text,
        "x": 1,
        "xanchor": "right",
        "xref": f"{x_id} domain",
        "y": y,
        "yanchor": "bottom" if position == "top right" else "top",
        "yref": y_id,
    }


def hrect(
    y0: float,
    y1: float,
    *,
    row: int | None = None,
    fillcolor: str | None = None,
    line: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The shape ``add_hrect(y0, y1, row=row, col=1, ...)`` adds: a band across the panel's width."""
    x_id, y_id = axis_ids(row)
    return _rect(0, 1, f"{x_id} domain", y0, y1, y_id, fillcolor, line)


def vrect(
    x0: float,
    x1: float,
    *,
    row: int | None = None,
    fillcolor: str | None = None,
    line: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The shape ``add_vrect(x0, x1, row=row, col=1, ...)`` adds: a band across the panel's height."""
    x_id, y_id = axis_ids(row)
    return _rect(x0, x1, x_id, 0, 1, f"{y_id} domain", fillcolor, line)


def _rect(
    x0: float,
    x1: float,
    xref: str,
    y0: float,
    y1: float,
    yref: str,
    fillcolor: str | None,
    line: Mapping[str, Any] | None,
) -> dict[str, Any]:
    shape: dict[str, Any] = {
        "type": "rect",
        "x0": x0,
        "x1": x1,
        "xref": xref,
        "y0": y0,
        "y1": y1,
        "yref": yref,
    }
    if fillcolor is not None:
        shape["fillcolor"] = fillcolor
    if line:
        shape["line"] = dict(line)
    return shape
