"""The calibration page: a bench calibration as one self-contained HTML page.

Three panels: both current traces on the log's clock (the supply shifted by
the clock offset) with the plateaus shaded; the plateau means with the fitted
line and its 95 % confidence band; the residuals. The last two need only the
record (:func:`calibration_fit_figure`), so the campaign report reuses them
for every vehicle. The page is rendered by the page layer
(:mod:`rotequil_logs.report.page`: jinja2 with autoescaping, plotly.js inlined
once, the page opens offline) and written atomically. plotly is imported only
inside the figure functions.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic import write_text_atomic

if TYPE_CHECKING:  # pragma: no cover
    from .fit import BenchCalibration
    from .record import Calibration

__all__ = [
    "calibration_facts",
    "calibration_figure",
    "calibration_fit_figure",
    "render_calibration_page",
    "write_calibration_page",
]

#: Most points drawn per trace (longer traces are min-max downsampled, peaks kept).
MAX_POINTS = 4_000


def _add_fit_panels(fig: Any, cal: Calibration, *, fit_row: int, residual_row: int) -> None:
    """Plateau means, the fit and its band (``fit_row``); residuals with the band about zero."""
    import plotly.graph_objects as go

    from .._student_t import t_ppf
    from ..report.page import plotly_text

    used = [p for p in cal.plateaus if p.used]
    rejected = [p for p in cal.plateaus if not p.used]
    fig.add_trace(
        go.Scatter(
            x=[p.reported_a for p in used],
            y=[p.true_a for p in used],
            mode="markers",
            name="plateaus (used)",
            marker={"size": 9, "color": "#2ca02c"},
        ),
        row=fit_row,
        col=1,
    )
    if rejected:
        fig.add_trace(
            go.Scatter(
                x=[p.reported_a for p in rejected],
                y=[p.true_a for p in rejected],
                mode="markers",
                name="outlier (not used)",
                marker={"size": 11, "color": "#d62728", "symbol": "x"},
            ),
            row=fit_row,
            col=1,
        )
    xs_all = [p.reported_a for p in cal.plateaus] or [0.0, 1.0]
    lo, hi = min(xs_all), max(xs_all)
    pad = 0.05 * (hi - lo or 1.0)
    grid = np.linspace(lo - pad, hi + pad, 200)
    line = cal.slope * grid + cal.offset_a
    fig.add_trace(
        go.Scatter(
            x=grid,
            y=line,
            mode="lines",
            name=plotly_text(f"fit: {cal.slope:.5f} × reported {cal.offset_a:+.4f} A"),
            line={"color": "#1f77b4"},
        ),
        row=fit_row,
        col=1,
    )
    if cal.covariance is not None and cal.dof > 0:
        var_s, var_o, cov = cal.covariance
        half = t_ppf(0.975, cal.dof) * np.sqrt(np.maximum(var_s * grid**2 + 2 * cov * grid + var_o, 0.0))
        fig.add_trace(
            go.Scatter(
                x=np.concatenate([grid, grid[::-1]]),
                y=np.concatenate([line + half, (line - half)[::-1]]),
                fill="toself",
                fillcolor="rgba(31,119,180,0.2)",
                line={"width": 0},
                name="95 % confidence band",
                hoverinfo="skip",
            ),
            row=fit_row,
            col=1,
        )
        fig.add_trace(  # the same band about zero, where it is visible
            go.Scatter(
                x=np.concatenate([grid, grid[::-1]]),
                y=np.concatenate([half, -half[::-1]]),
                fill="toself",
                fillcolor="rgba(31,119,180,0.2)",
                line={"width": 0},
                name="95 % band of the fit",
                hoverinfo="skip",
                showlegend=False,
            ),
            row=residual_row,
            col=1,
        )
    fig.add_trace(
        go.Scatter(
            x=[p.reported_a for p in cal.plateaus],
            y=[p.residual_a for p in cal.plateaus],
            mode="markers",
            name="residual",
            marker={"size": 8, "color": ["#2ca02c" if p.used else "#d62728" for p in cal.plateaus]},
            showlegend=False,
        ),
        row=residual_row,
        col=1,
    )
    fig.add_hline(y=0.0, line_dash="dot", row=residual_row, col=1)
    fig.update_xaxes(title_text="reported current (A)", row=fit_row, col=1)
    fig.update_yaxes(title_text="supply current (A)", row=fit_row, col=1)
    fig.update_xaxes(title_text="reported current (A)", row=residual_row, col=1)
    fig.update_yaxes(title_text="residual (A)", row=residual_row, col=1)


def calibration_fit_figure(cal: Calibration, *, title: str | None = None) -> Any:
    """The fit and residual panels of a calibration record (no bench traces needed).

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
    from plotly.subplots import make_subplots

    from ..report.page import plotly_text

    fig = make_subplots(
        rows=2,
        cols=1,
        row_heights=[0.6, 0.4],
        vertical_spacing=0.2,
        subplot_titles=("Plateau means and fit (95 % confidence band)", "Residuals: supply − fit"),
    )
    _add_fit_panels(fig, cal, fit_row=1, residual_row=2)
    fig.update_layout(
        height=620,
        template="plotly_white",
        title=plotly_text(title if title is not None else f"Current calibration of {cal.vehicle}"),
        legend={"orientation": "h", "y": -0.12},
    )
    return fig


def calibration_figure(bench: BenchCalibration) -> Any:
    """The page's three-panel figure: currents on the log's clock, the fit, the residuals.

    Parameters
    ----------
    bench : BenchCalibration
        What :func:`~rotequil_logs.calibration.fit.calibrate_bench` returned.

    Returns
    -------
    plotly.graph_objects.Figure
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    from ..report.downsample import minmax_downsample
    from ..report.page import plotly_text

    cal = bench.calibration
    fig = make_subplots(
        rows=3,
        cols=1,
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
    fig.add_trace(
        go.Scatter(x=tr, y=yr, mode="lines", name=plotly_text(f"reported ({cal.reported_signal})")),
        row=1,
        col=1,
    )
    fig.add_trace(
        go.Scatter(x=tp, y=yp, mode="lines+markers", name="supply", marker={"size": 4}), row=1, col=1
    )
    for plat in cal.plateaus:
        colour = "rgba(44,160,44,0.18)" if plat.used else "rgba(214,39,40,0.22)"
        if plat.idle:
            colour = "rgba(127,127,127,0.25)"
        fig.add_vrect(x0=plat.start_s, x1=plat.end_s, fillcolor=colour, line_width=0, row=1, col=1)
    _add_fit_panels(fig, cal, fit_row=2, residual_row=3)
    fig.update_xaxes(title_text="log time (s)", row=1, col=1)
    fig.update_yaxes(title_text="current (A)", row=1, col=1)
    fig.update_layout(height=1100, template="plotly_white", legend={"orientation": "h", "y": 1.06})
    return fig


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
    from ..report.page import PageFigure, figure_data, render_page

    cal = bench.calibration
    return render_page(
        "calibration.html.j2",
        title=f"Current calibration: {cal.vehicle}",
        figures=[PageFigure("calibration-figure", figure_data(calibration_figure(bench)))],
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
    return write_text_atomic(path, render_calibration_page(bench))
