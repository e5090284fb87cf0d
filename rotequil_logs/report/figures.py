"""The campaign report's figures, built from a :class:`~rotequil_logs.report.data.ReportData`.

Each figure is written once, as a figure spec (``*_figure_spec``: plain
dicts in plotly's JSON form, see :mod:`.plotly_json`), which the report turns
into page data without plotly; the ``*_figure`` functions return the plotly
``Figure`` of the same spec.
Every string that came from a log or a config goes through
:func:`~rotequil_logs.report.page.plotly_text`. plotly is imported inside the
functions that return its figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..results import Window
from .data import TRACE_KINDS, TRACE_LABELS, FlightView, ReportData, TraceKind
from .downsample import minmax_downsample
from .page import plotly_text
from .plotly_json import (
    hline,
    hline_annotation,
    hrect,
    page_figure,
    plotly_figure,
    scatter,
    subplots,
    title_axes,
)

__all__ = [
    "PHASE_COLOURS",
    "VEHICLE_COLOURS",
    "flight_timeline_figure",
    "flight_timeline_figure_data",
    "flight_timeline_figure_spec",
    "power_vs_beta_measured_figure",
    "power_vs_beta_measured_figure_spec",
    "power_vs_omega_measured_figure",
    "power_vs_omega_measured_figure_spec",
    "ratio_figure",
    "ratio_figure_spec",
    "saving_figure",
    "saving_figure_spec",
]

#: Shading of each phase on a flight's timeline.
PHASE_COLOURS = {
    "ground": "rgba(127,127,127,0.10)",
    "takeoff": "rgba(31,119,180,0.12)",
    "spinup": "rgba(255,127,14,0.14)",
    "hover": "rgba(44,160,44,0.12)",
    "spindown": "rgba(255,187,120,0.18)",
    "landing": "rgba(148,103,189,0.12)",
    "transit": "rgba(140,86,75,0.10)",
}

#: Line colour of each vehicle, in the order they appear in a flight.
VEHICLE_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2")

STATIC_COLOUR = "#1f77b4"
ROTATING_COLOUR = "#ff7f0e"


def _windows(data: ReportData, mode: str) -> list[tuple[FlightView, str, Window]]:
    out: list[tuple[FlightView, str, Window]] = []
    for f in data.flights:
        if f.mode != mode:
            continue
        for v in f.vehicles:
            out.extend((f, v.vehicle, w) for w in v.windows if w.power_mean_w is not None)
    return out


def _beta_of(flight: FlightView, window: Window) -> float | None:
    return window.beta_mean_deg if window.beta_mean_deg is not None else flight.beta_ref_deg


def _err(values: Sequence[float | None]) -> list[float]:
    return [float("nan") if v is None else float(v) for v in values]


def _ci_arrays(
    centre: Sequence[float | None], ci: Sequence[tuple[float, float] | None]
) -> tuple[list[float], list[float]]:
    plus, minus = [], []
    for c, iv in zip(centre, ci, strict=True):
        if c is None or iv is None:
            plus.append(float("nan"))
            minus.append(float("nan"))
        else:
            plus.append(iv[1] - c)
            minus.append(c - iv[0])
    return plus, minus


def _window_markers(
    items: list[tuple[FlightView, str, Window]],
    *,
    name: str,
    colour: str,
    y: str,
    size: int = 6,
    opacity: float = 0.45,
) -> dict[str, Any]:
    """One marker per window at its β (those without a β or a value left out): power or measured / model."""
    xs, ys, text = [], [], []
    for f, vehicle, w in items:
        beta = _beta_of(f, w)
        val = w.power_mean_w if y == "power" else w.measured_over_model
        if beta is None or val is None:
            continue
        xs.append(beta)
        ys.append(val)
        text.append(plotly_text(f"{f.name} / {vehicle}, {w.phase} {w.start_s:.1f}–{w.end_s:.1f} s"))
    return {
        "type": "scatter",
        "x": xs,
        "y": ys,
        "mode": "markers",
        "name": name,
        "text": text,
        "marker": {"size": size, "color": colour, "opacity": opacity, "symbol": "circle-open"},
        "hovertemplate": "%{text}<br>β %{x:.1f}°: %{y:.3g}<extra></extra>",
    }


def _mean_marker(colour: str, size: int = 11) -> dict[str, Any]:
    """The marker of a measured mean (a black-edged diamond)."""
    return {"size": size, "color": colour, "symbol": "diamond", "line": {"width": 1, "color": "black"}}


def power_vs_beta_measured_figure_spec(data: ReportData) -> dict[str, Any]:
    """:func:`power_vs_beta_measured_figure` as a figure spec (plotly's JSON form, no plotly objects).

    Parameters
    ----------
    data : ReportData
        The campaign.

    Returns
    -------
    dict
        ``{"data": [...], "layout": {...}}`` (:mod:`.plotly_json`). Traces, in
        order: the model's static and rotating curves (W over β in deg, to
        15° past the largest β measured, at least 60°, at most 85°); with a
        fitted η, both divided by η (dashed); every window's mean power, static
        then rotating; the measured means ± std per β (W), static then rotating.
    """
    from ..model.plots import power_vs_beta_figure_spec

    rows = data.campaign.rows
    beta_max = max([60.0, *(r.beta_deg + 15.0 for r in rows)])
    spec = power_vs_beta_figure_spec(params=data.params, beta_max_deg=min(beta_max, 85.0))
    traces: list[dict[str, Any]] = spec["data"]
    static, rotating = traces[0], traces[1]
    static.update(name="model, static", line={"color": STATIC_COLOUR})
    rotating.update(name="model, rotating at ω*", line={"color": ROTATING_COLOUR})
    eta = data.campaign.eta
    if eta is not None and eta > 0:  # the model's own curves, divided by η
        for mode, curve, colour in (
            ("static", static, STATIC_COLOUR),
            ("rotating", rotating, ROTATING_COLOUR),
        ):
            traces.append(
                {
                    "type": "scatter",
                    "x": curve["x"],
                    "y": curve["y"] / eta,
                    "mode": "lines",
                    "name": f"model / η (η = {eta:.3f}), {mode}",
                    "line": {"color": colour, "dash": "dash"},
                }
            )
    traces.append(
        _window_markers(_windows(data, "static"), name="windows, static", colour=STATIC_COLOUR, y="power")
    )
    traces.append(
        _window_markers(
            _windows(data, "rotating"), name="windows, rotating", colour=ROTATING_COLOUR, y="power"
        )
    )
    for mode, colour in (("static", STATIC_COLOUR), ("rotating", ROTATING_COLOUR)):
        sel = [r for r in rows if getattr(r, f"{mode}_power_w") is not None]
        cis = [getattr(r, f"{mode}_ci95_w") for r in sel]
        custom = [
            [
                float("nan") if ci is None else ci[0],
                float("nan") if ci is None else ci[1],
                getattr(r, f"n_{mode}"),
            ]
            for r, ci in zip(sel, cis, strict=True)
        ]
        traces.append(
            {
                "type": "scatter",
                "x": [r.beta_deg for r in sel],
                "y": [getattr(r, f"{mode}_power_w") for r in sel],
                "mode": "markers",
                "name": f"measured {mode}: mean ± std",
                "marker": _mean_marker(colour),
                "error_y": {
                    "type": "data",
                    "array": _err([getattr(r, f"{mode}_std_w") for r in sel]),
                    "visible": True,
                },
                "customdata": custom,
                "hovertemplate": (
                    "β %{x:.1f}°: %{y:.2f} W<br>95 % CI %{customdata[0]:.2f} – %{customdata[1]:.2f} W"
                    "<br>%{customdata[2]} windows<extra></extra>"
                ),
            }
        )
    spec["layout"]["title"] = {"text": "Power per vehicle vs tether angle: model and measured (mean ± std)"}
    return spec


def power_vs_beta_measured_figure(data: ReportData) -> Any:
    """Model power over β (static and rotating at ω*) with the measured means ± std and every window.

    When the campaign fitted η, the model divided by η is drawn as well. The
    plotly figure of :func:`power_vs_beta_measured_figure_spec`.
    """
    return plotly_figure(power_vs_beta_measured_figure_spec(data))


def saving_figure_spec(data: ReportData) -> dict[str, Any]:
    """:func:`saving_figure` as a figure spec (plotly's JSON form, no plotly objects).

    Parameters
    ----------
    data : ReportData
        The campaign.

    Returns
    -------
    dict
        ``{"data": [...], "layout": {...}}`` (:mod:`.plotly_json`): the model's
        saving (%) over β (deg, 171 points to 15° past the largest β measured,
        at least 60°, at most 85°), the measured savings with their 95 %
        intervals (asymmetric error bars, p-value in the hover), and a dotted
        line at 0 %.
    """
    from ..model.power import power_analysis

    rows = [r for r in data.campaign.rows if r.saving_pct is not None]
    hi = max([60.0, *(r.beta_deg + 15.0 for r in data.campaign.rows)])
    beta = np.linspace(0.0, min(hi, 85.0), 171)
    pa = power_analysis(beta, params=data.params)
    plus, minus = _ci_arrays([r.saving_pct for r in rows], [r.saving_ci95_pct for r in rows])
    traces: list[dict[str, Any]] = [
        {
            "type": "scatter",
            "x": beta,
            "y": pa.saving_pct,
            "mode": "lines",
            "name": "model saving",
            "line": {"color": "#555"},
        },
        {
            "type": "scatter",
            "x": [r.beta_deg for r in rows],
            "y": [r.saving_pct for r in rows],
            "mode": "markers",
            "name": "measured saving (95 % CI)",
            "marker": _mean_marker(ROTATING_COLOUR),
            "error_y": {
                "type": "data",
                "symmetric": False,
                "array": plus,
                "arrayminus": minus,
                "visible": True,
            },
            "customdata": [[float("nan") if r.p_value is None else r.p_value] for r in rows],
            "hovertemplate": "β %{x:.1f}°: %{y:.2f} %<br>p = %{customdata[0]:.3g}<extra></extra>",
        },
    ]
    layout = {
        "shapes": [hline(0.0, line={"dash": "dot"})],
        "title": {"text": "Saving of the rotating formation over the static one"},
        "xaxis": {"title": {"text": "tether angle β (deg)"}},
        "yaxis": {"title": {"text": "saving (%)"}},
        "template": "plotly_white",
    }
    return {"data": traces, "layout": layout}


def saving_figure(data: ReportData) -> Any:
    """Saving static → rotating per β: measured with its 95 % interval, the model's curve.

    The plotly figure of :func:`saving_figure_spec`.
    """
    return plotly_figure(saving_figure_spec(data))


def ratio_figure_spec(data: ReportData) -> dict[str, Any]:
    """:func:`ratio_figure` as a figure spec (plotly's JSON form, no plotly objects).

    Parameters
    ----------
    data : ReportData
        The campaign.

    Returns
    -------
    dict
        ``{"data": [...], "layout": {...}}`` (:mod:`.plotly_json`): every
        window's measured / model power over its β (deg), static then rotating;
        with a fitted η a line at 1/η and, with its interval, the band of 1/η's
        interval; a dotted line at 1 ("model").
    """
    traces = [
        _window_markers(
            _windows(data, "static"),
            name="static windows",
            colour=STATIC_COLOUR,
            y="ratio",
            size=9,
            opacity=0.85,
        ),
        _window_markers(
            _windows(data, "rotating"),
            name="rotating windows",
            colour=ROTATING_COLOUR,
            y="ratio",
            size=9,
            opacity=0.85,
        ),
    ]
    shapes: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    eta = data.campaign.eta
    if eta is not None and eta > 0:
        shapes.append(hline(1.0 / eta, line={"color": "black"}))
        annotations.append(hline_annotation(1.0 / eta, f"1/η, η = {eta:.3f}"))
        ci = data.campaign.eta_ci95
        if ci is not None and ci[0] > 0 and ci[1] > 0:
            shapes.append(hrect(1.0 / ci[1], 1.0 / ci[0], fillcolor="rgba(0,0,0,0.08)", line={"width": 0}))
    shapes.append(hline(1.0, line={"dash": "dot"}))
    annotations.append(hline_annotation(1.0, "model", position="bottom right"))
    layout = {
        "shapes": shapes,
        "annotations": annotations,
        "title": {"text": "Measured / model power per window"},
        "xaxis": {"title": {"text": "tether angle β (deg)"}},
        "yaxis": {"title": {"text": "measured / model"}},
        "template": "plotly_white",
    }
    return {"data": traces, "layout": layout}


def ratio_figure(data: ReportData) -> Any:
    """Measured / model power of every window over β, with 1/η (the fitted efficiency) and its interval.

    The plotly figure of :func:`ratio_figure_spec`.
    """
    return plotly_figure(ratio_figure_spec(data))


def power_vs_omega_measured_figure_spec(data: ReportData) -> dict[str, Any]:
    """:func:`power_vs_omega_measured_figure` as a figure spec (plotly's JSON form, no plotly objects).

    Parameters
    ----------
    data : ReportData
        The campaign.

    Returns
    -------
    dict
        ``{"data": [...], "layout": {...}}`` (:mod:`.plotly_json`): the model's
        power (W) over ω_C (rad/s) for the flights' reference tether angles
        (else the campaign's β, else 45° and 60°; see
        :func:`~rotequil_logs.model.plots.power_vs_omega_figure_spec`), then
        every rotating window with a measured ω_C at its mean ω_C and power.
    """
    from ..model.plots import power_vs_omega_figure_spec

    betas = sorted({f.beta_ref_deg for f in data.flights if f.beta_ref_deg is not None})
    betas = betas or sorted({r.beta_deg for r in data.campaign.rows}) or [45.0, 60.0]
    spec = power_vs_omega_figure_spec(betas, params=data.params)
    xs, ys, text = [], [], []
    for f, vehicle, w in _windows(data, "rotating"):
        if w.omega_mean_rad_s is None or w.power_mean_w is None:
            continue
        xs.append(w.omega_mean_rad_s)
        ys.append(w.power_mean_w)
        beta = _beta_of(f, w)
        text.append(plotly_text(f"{f.name} / {vehicle}" + (f", β {beta:.1f}°" if beta is not None else "")))
    spec["data"].append(
        {
            "type": "scatter",
            "x": xs,
            "y": ys,
            "mode": "markers",
            "name": "measured rotating windows",
            "text": text,
            "marker": _mean_marker(ROTATING_COLOUR, size=10),
            "hovertemplate": "%{text}<br>ω_C %{x:.3f} rad/s: %{y:.2f} W<extra></extra>",
        }
    )
    spec["layout"]["title"] = {
        "text": "Power per vehicle vs formation rate: model and measured rotating windows"
    }
    return spec


def power_vs_omega_measured_figure(data: ReportData) -> Any:
    """Model power over ω_C for the campaign's tether angles, with the measured rotating windows.

    The plotly figure of :func:`power_vs_omega_measured_figure_spec`.
    """
    return plotly_figure(power_vs_omega_measured_figure_spec(data))


@dataclass(frozen=True)
class _Timeline:
    """What a flight's timeline figure holds, before :func:`flight_timeline_figure_spec` assembles it."""

    rows: int
    #: (row, the scatter trace's properties; x and y as float32 arrays)
    traces: list[tuple[int, dict[str, Any]]]
    shapes: list[dict[str, Any]]
    annotations: list[dict[str, Any]]
    #: (row, its y-axis title)
    y_titles: list[tuple[int, str]]
    x_title: str
    #: the layout's last update: title, height, legend, margin, hovermode
    layout: dict[str, Any]


def _timeline(flight: FlightView, max_points: int) -> _Timeline:
    kinds: list[TraceKind] = [k for k in TRACE_KINDS if any(k in v.traces for v in flight.vehicles)]
    if not kinds:
        kinds = ["power_w"]
    traces: list[tuple[int, dict[str, Any]]] = []
    for vi, v in enumerate(flight.vehicles):
        colour = VEHICLE_COLOURS[vi % len(VEHICLE_COLOURS)]
        for row, kind in enumerate(kinds, start=1):
            trace = v.traces.get(kind)
            if trace is None or trace.t_s.size == 0:
                continue
            if trace.display_points == max_points:  # reduced by Trace.for_display: drawn as it is
                t = (trace.t_s + v.time_offset_s).astype(np.float32)
                y = trace.values.astype(np.float32)
            else:
                t, y = minmax_downsample(trace.t_s + v.time_offset_s, trace.values, max_points)
            traces.append(
                (
                    row,
                    {
                        "x": t,
                        "y": y,
                        "mode": "lines",
                        "line": {"color": colour, "width": 1.3},
                        "name": plotly_text(v.vehicle),
                        "legendgroup": f"vehicle{vi}",
                        "showlegend": row == 1 or all(kk not in v.traces for kk in kinds[: row - 1]),
                        "hovertemplate": plotly_text(f"{v.vehicle} {TRACE_LABELS[kind]}")
                        + ": %{y:.4g} at %{x:.2f} s<extra></extra>",
                    },
                )
            )
    # shapes spanning every panel (x on the shared time axis, y over the whole plot area), added at once
    shapes: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    shade = next((v for v in flight.vehicles if v.phases), None)
    if shade is not None:
        for ph in shade.phases:
            x0, x1 = ph.start_s + shade.time_offset_s, ph.end_s + shade.time_offset_s
            shapes.append(
                {
                    "type": "rect",
                    "xref": "x",
                    "yref": "paper",
                    "x0": x0,
                    "x1": x1,
                    "y0": 0.0,
                    "y1": 1.0,
                    "fillcolor": PHASE_COLOURS.get(ph.name, "rgba(0,0,0,0.05)"),
                    "line": {"width": 0},
                    "layer": "below",
                }
            )
            annotations.append(
                {
                    "x": (x0 + x1) / 2,
                    "y": 1.0,
                    "xref": "x",
                    "yref": "paper",
                    "yanchor": "bottom",
                    "text": ph.name,
                    "showarrow": False,
                    "font": {"size": 10, "color": "#555"},
                }
            )
    for vi, v in enumerate(flight.vehicles):
        colour = VEHICLE_COLOURS[vi % len(VEHICLE_COLOURS)]
        for w in v.windows:
            shapes.append(
                {
                    "type": "rect",
                    "xref": "x",
                    "yref": "paper",
                    "x0": w.start_s + v.time_offset_s,
                    "x1": w.end_s + v.time_offset_s,
                    "y0": 0.0,
                    "y1": 1.0,
                    "fillcolor": "rgba(0,0,0,0)",
                    "line": {"color": colour, "width": 1.5, "dash": "dash"},
                }
            )
    mode = flight.mode or "mode not given"
    beta = f", β = {flight.beta_ref_deg:g}°" if flight.beta_ref_deg is not None else ""
    return _Timeline(
        rows=len(kinds),
        traces=traces,
        shapes=shapes,
        annotations=annotations,
        y_titles=[(row, TRACE_LABELS[kind]) for row, kind in enumerate(kinds, start=1)],
        x_title="time on the flight's timeline (s)",
        layout={
            "title": plotly_text(f"{flight.name} ({mode}{beta}): phases shaded, windows dashed"),
            "height": 170 * len(kinds) + 120,
            "legend": {"orientation": "h", "y": 1.02, "x": 1.0, "xanchor": "right", "yanchor": "bottom"},
            "margin": {"t": 90},
            "hovermode": "x",
        },
    )


#: Vertical gap between the timeline's panels (fraction of the plot height).
_TIMELINE_SPACING = 0.025
#: The y-axis title font of the timeline's panels.
_TIMELINE_Y_TITLE_FONT = {"size": 11}


def flight_timeline_figure_spec(flight: FlightView, *, max_points: int = 1200) -> dict[str, Any]:
    """One flight's timeline as a figure spec (:mod:`.plotly_json`): power, altitude, ω_C, β, tilt, voltage, current.

    Panels share the time axis (the first vehicle's timeline); the first
    vehicle's phases are shaded across all panels and every vehicle's
    windows are outlined in its colour. Traces are min-max downsampled to
    ``max_points`` for display.

    Parameters
    ----------
    flight : FlightView
        The flight, every vehicle.
    max_points : int
        Most points drawn per trace.

    Returns
    -------
    dict
        ``{"data": [...], "layout": {...}}`` in plotly's JSON form (x and y as float32 arrays).
    """
    parts = _timeline(flight, max_points)
    layout = subplots(parts.rows, shared_xaxes=True, vertical_spacing=_TIMELINE_SPACING)
    data = [scatter(row, **props) for row, props in parts.traces]
    for key, items in (("shapes", parts.shapes), ("annotations", parts.annotations)):
        if items:  # plotly leaves an empty list out
            layout[key] = items
    for row, title in parts.y_titles:
        title_axes(layout, row, y=title, font=_TIMELINE_Y_TITLE_FONT)
    title_axes(layout, parts.rows, x=parts.x_title)
    layout.update({**parts.layout, "title": {"text": parts.layout["title"]}, "template": "plotly_white"})
    return {"data": data, "layout": layout}


def flight_timeline_figure(flight: FlightView, *, max_points: int = 1200) -> Any:
    """:func:`flight_timeline_figure_spec` as a plotly ``Figure``."""
    return plotly_figure(flight_timeline_figure_spec(flight, max_points=max_points))


def flight_timeline_figure_data(flight: FlightView, *, max_points: int = 1200) -> dict[str, Any]:
    """:func:`flight_timeline_figure_spec` as page data, without plotly's objects (a few ms a flight).

    The same data as ``figure_data(flight_timeline_figure(...))``: building
    and serialising plotly's figure costs ~60 ms a flight here, and the first
    one in a process ~0.15 s more.
    """
    return page_figure(flight_timeline_figure_spec(flight, max_points=max_points))
