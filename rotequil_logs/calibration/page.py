"""The calibration page: a bench calibration as one self-contained HTML page.

Three panels: both current traces on the log's clock (the supply shifted by
the clock offset) with the plateaus shaded; the plateau means with the fitted
line and its 95 % confidence band; the residuals. The last two need only the
record (:func:`calibration_fit_figure_spec`), so the campaign report reuses
them for every vehicle. The page is rendered by the page layer
(:mod:`rotequil_logs.report.page`: jinja2 with autoescaping, plotly.js inlined
once, the page opens offline) and written atomically. The figures are specs,
plain dicts in plotly's JSON form (:mod:`rotequil_logs.report.plotly_json`)
that the pages draw as they are; plotly is imported only by the public
``*_figure`` functions, which return the specs' plotly figures.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic import write_bytes_atomic

if TYPE_CHECKING:  # pragma: no cover
    from .fit import BenchCalibration
    from .record import Calibration

__all__ = [
    "calibration_facts",
    "calibration_figure",
    "calibration_figure_spec",
    "calibration_fit_figure",
    "calibration_fit_figure_spec",
    "render_calibration_page",
    "write_calibration_page",
]

#: Most points drawn per trace (longer traces are min-max downsampled, peaks kept).
MAX_POINTS = 4_000


def _add_fit_panels(spec: dict[str, Any], cal: Calibration, *, fit_row: int, residual_row: int) -> None:
    """Plateau means, the fit and its band (``fit_row``); residuals with the band about zero.

    Appends the traces to ``spec["data"]``, the zero line to
    ``spec["layout"]["shapes"]`` and the axis titles to the two rows' axes
    (the layout must already hold them: :func:`~rotequil_logs.report.plotly_json.subplots`).
    """
    from .._student_t import t_ppf
    from ..report.page import plotly_text
    from ..report.plotly_json import hline, scatter, title_axes

    data: list[dict[str, Any]] = spec["data"]
    layout: dict[str, Any] = spec["layout"]
    used = [p for p in cal.plateaus if p.used]
    rejected = [p for p in cal.plateaus if not p.used]
    data.append(
        scatter(
            fit_row,
            x=[p.reported_a for p in used],
            y=[p.true_a for p in used],
            mode="markers",
            name="plateaus (used)",
            marker={"size": 9, "color": "#2ca02c"},
        )
    )
    if rejected:
        data.append(
            scatter(
                fit_row,
                x=[p.reported_a for p in rejected],
                y=[p.true_a for p in rejected],
                mode="markers",
                name="outlier (not used)",
                marker={"size": 11, "color": "#d62728", "symbol": "x"},
            )
        )
    xs_all = [p.reported_a for p in cal.plateaus] or [0.0, 1.0]
    lo, hi = min(xs_all), max(xs_all)
    pad = 0.05 * (hi - lo or 1.0)
    grid = np.linspace(lo - pad, hi + pad, 200)
    line = cal.slope * grid + cal.offset_a
    data.append(
        scatter(
            fit_row,
            x=grid,
            y=line,
            mode="lines",
            name=plotly_text(f"fit: {cal.slope:.5f} × reported {cal.offset_a:+.4f} A"),
            line={"color": "#1f77b4"},
        )
    )
    if cal.covariance is not None and cal.dof > 0:
        var_s, var_o, cov = cal.covariance
        half = t_ppf(0.975, cal.dof) * np.sqrt(np.maximum(var_s * grid**2 + 2 * cov * grid + var_o, 0.0))
        band_x = np.concatenate([grid, grid[::-1]])
        data.append(
            scatter(
                fit_row,
                x=band_x,
                y=np.concatenate([line + half, (line - half)[::-1]]),
                fill="toself",
                fillcolor="rgba(31,119,180,0.2)",
                line={"width": 0},
                name="95 % confidence band",
                hoverinfo="skip",
            )
        )
        data.append(  # the same band about zero, where it is visible
            scatter(
                residual_row,
                x=band_x,
                y=np.concatenate([half, -half[::-1]]),
                fill="toself",
                fillcolor="rgba(31,119,180,0.2)",
                line={"width": 0},
                name="95 % band of the fit",
                hoverinfo="skip",
                showlegend=False,
            )
        )
    data.append(
        scatter(
            residual_row,
            x=[p.reported_a for p in cal.plateaus],
            y=[p.residual_a for p in cal.plateaus],
            mode="markers",
            name="residual",
            marker={"size": 8, "color": ["#2ca02c" if p.used else "#d62728" for p in cal.plateaus]},
            showlegend=False,
        )
    )
    layout.setdefault("shapes", []).append(hline(0.0, row=residual_row, line={"dash": "dot"}))
    title_axes(layout, fit_row, x="reported current (A)", y="supply current (A)")
    title_axes(layout, residual_row, x="reported current (A)", y="residual (A)")


def calibration_fit_figure_spec(cal: Calibration, *, title: str | None = None) -> dict[str, Any]:
    """The fit and residual panels of a calibration record, as a figure spec (no plotly needed).

    Top panel: the plateau means (supply current over reported current, A),
    rejected plateaus marked ×, the fitted line and its 95 % confidence band;
    bottom panel: each plateau's residual (A) with the band about zero.

    Parameters
    ----------
    cal : Calibration
        A record, as loaded from ``calibration/VEHICLE.json``.
    title : str, optional
        Figure title (escaped for plotly's markup); default names the vehicle.

    Returns
    -------
    dict
        ``{"data": [...], "layout": {...}}`` in plotly's JSON form (numpy
        arrays for the fit's grid and band): see
        :mod:`rotequil_logs.report.plotly_json` (:func:`~rotequil_logs.report.plotly_json.page_figure`
        for the page, :func:`~rotequil_logs.report.plotly_json.plotly_figure` for plotly's figure).
    """
    from ..report.page import plotly_text
    from ..report.plotly_json import subplots

    layout = subplots(
        2,
        row_heights=[0.6, 0.4],
        vertical_spacing=0.2,
        subplot_titles=("Plateau means and fit (95 % confidence band)", "Residuals: supply − fit"),
    )
    spec: dict[str, Any] = {"data": [], "layout": layout}
    _add_fit_panels(spec, cal, fit_row=1, residual_row=2)
    layout["height"] = 620
    layout["template"] = "plotly_white"
    layout["title"] = {
        "text": plotly_text(title if title is not None else f"Current calibration of {cal.vehicle}")
    }
    layout["legend"] = {"orientation": "h", "y": -0.12}
    return spec


def calibration_fit_figure(cal: Calibration, *, title: str | None = None) -> Any:
    """The fit and residual panels of a calibration record (no bench traces needed).

    The plotly figure of :func:`calibration_fit_figure_spec` (which see).

    Parameters
    ----------
    cal : Calibration
        A record, as loaded from ``calibration/VEHICLE.json``.
    title : str, optional
        Figure title (escaped); default names the vehicle.

    Returns
    -------
    plotly.graph_objects.Figure
    """
    from ..report.plotly_json import plotly_figure

    return plotly_figure(calibration_fit_figure_spec(cal, title=title))


def calibration_figure_spec(bench: BenchCalibration) -> dict[str, Any]:
    """The calibration page's three-panel figure, as a figure spec (no plotly needed).

    Top panel: the reported and the supply current (A) over the bench log's
    time (s), the supply shifted by the clock offset and both min-max
    downsampled to :data:`MAX_POINTS`, each plateau shaded (green used, red
    rejected, grey idle); then the fit and residual panels of
    :func:`calibration_fit_figure_spec`.

    Parameters
    ----------
    bench : BenchCalibration
        What :func:`~rotequil_logs.calibration.fit.calibrate_bench` returned.

    Returns
    -------
    dict
        ``{"data": [...], "layout": {...}}`` in plotly's JSON form (numpy
        arrays for the traces): see :mod:`rotequil_logs.report.plotly_json`.
    """
    from ..report.downsample import minmax_downsample
    from ..report.page import plotly_text
    from ..report.plotly_json import scatter, subplots, title_axes, vrect

    cal = bench.calibration
    layout = subplots(
        3,
        row_heights=[0.45, 0.33, 0.22],
        vertical_spacing=0.09,
        subplot_titles=(
            f"Currents on the bench log's clock (supply shifted by {cal.clock_offset_s:+.3f} s)",
            "Plateau means and fit (95 % confidence band)",
            "Residuals: supply − fit",
        ),
    )
    tr, yr = minmax_downsample(bench.reported.t_s, bench.reported.current_a, MAX_POINTS)
    tp, yp = minmax_downsample(bench.psu_t_log_s, bench.psu.current_a, MAX_POINTS)
    data = [
        scatter(1, x=tr, y=yr, mode="lines", name=plotly_text(f"reported ({cal.reported_signal})")),
        scatter(1, x=tp, y=yp, mode="lines+markers", name="supply", marker={"size": 4}),
    ]
    shapes = []
    for plat in cal.plateaus:
        colour = "rgba(44,160,44,0.18)" if plat.used else "rgba(214,39,40,0.22)"
        if plat.idle:
            colour = "rgba(127,127,127,0.25)"
        shapes.append(vrect(plat.start_s, plat.end_s, row=1, fillcolor=colour, line={"width": 0}))
    if shapes:
        layout["shapes"] = shapes
    spec: dict[str, Any] = {"data": data, "layout": layout}
    _add_fit_panels(spec, cal, fit_row=2, residual_row=3)
    title_axes(layout, 1, x="log time (s)", y="current (A)")
    layout["height"] = 1100
    layout["template"] = "plotly_white"
    layout["legend"] = {"orientation": "h", "y": 1.06}
    return spec


def calibration_figure(bench: BenchCalibration) -> Any:
    """The page's three-panel figure: currents on the log's clock, the fit, the residuals.

    The plotly figure of :func:`calibration_figure_spec` (which see).

    Parameters
    ----------
    bench : BenchCalibration
        What :func:`~rotequil_logs.calibration.fit.calibrate_bench` returned.

    Returns
    -------
    plotly.graph_objects.Figure
    """
    from ..report.plotly_json import plotly_figure

    return plotly_figure(calibration_figure_spec(bench))


def _ci(ci: tuple[float, float] | None, spec: str, unit: str = "") -> str:
    if ci is None:
        return ""
    return f" (95 % CI {format(ci[0], spec)} – {format(ci[1], spec)}{unit})"


def calibration_facts(cal: Calibration) -> list[tuple[str, str]]:
    """The record's key numbers as (label, text) rows for a page table (plain text; the template escapes)."""
    r2 = "n/a" if cal.r2 is None or cal.r2 != cal.r2 else f"{cal.r2:.6f}"
    return [
        ("vehicle", cal.vehicle),
        ("slope", f"{cal.slope:.5f}" + _ci(cal.slope_ci95, ".5f")),
        ("offset", f"{cal.offset_a:+.4f} A" + _ci(cal.offset_ci95_a, "+.4f", " A")),
        ("R²", r2),
        ("plateaus used", f"{cal.n_plateaus} of {len(cal.plateaus)}"),
        ("idle power", f"{cal.idle_power_w:.3f} W ({cal.idle_source})"),
        (
            "clock offset",
            f"{cal.clock_offset_s:+.3f} s (log time = supply time + offset; {cal.clock_offset_method})",
        ),
        ("reported current", cal.reported_signal),
        ("supply columns", cal.psu_columns),
    ]


def render_calibration_page(bench: BenchCalibration) -> str:
    """The calibration page as an HTML document (see :func:`write_calibration_page`)."""
    return _calibration_page(bench).decode("utf-8")


def _calibration_page(bench: BenchCalibration) -> bytes:
    """The calibration page, UTF-8 (:func:`~rotequil_logs.report.page.render_page_bytes`)."""
    from ..report.page import PageFigure, render_page_bytes
    from ..report.plotly_json import page_figure

    cal = bench.calibration
    return render_page_bytes(
        "calibration.html.j2",
        title=f"Current calibration: {cal.vehicle}",
        figures=[PageFigure("calibration-figure", page_figure(calibration_figure_spec(bench)))],
        cal=cal,
        facts=calibration_facts(cal),
    )


def write_calibration_page(path: str | PathLike[str], bench: BenchCalibration) -> Path:
    """Write the calibration page.

    Parameters
    ----------
    path : path-like
        Output ``.html``; parent directories are created.
    bench : BenchCalibration
        What :func:`~rotequil_logs.calibration.fit.calibrate_bench` returned.

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    StoreError
        If the file cannot be written.
    """
    return write_bytes_atomic(path, _calibration_page(bench))
