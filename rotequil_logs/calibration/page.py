"""A small self-contained HTML page showing a bench calibration.

Three panels: both current traces on the log's clock (the supply shifted by
the clock offset) with the plateaus shaded; the plateau means with the fitted
line and its 95 % confidence band; the residuals. plotly.js is embedded in
the file (no CDN: the page works offline), and the file is written
atomically. plotly is imported only inside :func:`write_calibration_page`.
"""

from __future__ import annotations

import html
import math
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..atomic import write_text_atomic

if TYPE_CHECKING:  # pragma: no cover
    from .fit import BenchCalibration

__all__ = ["write_calibration_page"]

#: Most points drawn per trace (longer traces are thinned evenly).
MAX_POINTS = 20_000


def _thin(t: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> tuple[list[float], list[float]]:
    step = max(1, math.ceil(t.size / MAX_POINTS))
    return t[::step].tolist(), y[::step].tolist()


def _fmt(x: float | None, spec: str) -> str:
    return "n/a" if x is None or not math.isfinite(x) else format(x, spec)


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
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots
    from scipy import stats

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
    tr, yr = _thin(bench.reported.t_s, bench.reported.current_a)
    tp, yp = _thin(bench.psu_t_log_s, bench.psu.current_a)
    fig.add_trace(
        go.Scattergl(x=tr, y=yr, mode="lines", name=f"reported ({cal.reported_signal})"), row=1, col=1
    )
    fig.add_trace(
        go.Scattergl(x=tp, y=yp, mode="lines+markers", name="supply", marker={"size": 4}), row=1, col=1
    )
    for plat in cal.plateaus:
        colour = "rgba(44,160,44,0.18)" if plat.used else "rgba(214,39,40,0.22)"
        if plat.idle:
            colour = "rgba(127,127,127,0.25)"
        fig.add_vrect(x0=plat.start_s, x1=plat.end_s, fillcolor=colour, line_width=0, row=1, col=1)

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
        row=2,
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
            row=2,
            col=1,
        )
    xs_all = [p.reported_a for p in cal.plateaus]
    lo, hi = min(xs_all), max(xs_all)
    pad = 0.05 * (hi - lo or 1.0)
    grid = np.linspace(lo - pad, hi + pad, 200)
    line = cal.slope * grid + cal.offset_a
    fig.add_trace(
        go.Scatter(
            x=grid.tolist(),
            y=line.tolist(),
            mode="lines",
            name=f"fit: {cal.slope:.5f} × reported {cal.offset_a:+.4f} A",
            line={"color": "#1f77b4"},
        ),
        row=2,
        col=1,
    )
    if cal.covariance is not None and cal.dof > 0:
        var_s, var_o, cov = cal.covariance
        half = float(stats.t.ppf(0.975, cal.dof)) * np.sqrt(
            np.maximum(var_s * grid**2 + 2 * cov * grid + var_o, 0.0)
        )
        fig.add_trace(
            go.Scatter(
                x=np.concatenate([grid, grid[::-1]]).tolist(),
                y=np.concatenate([line + half, (line - half)[::-1]]).tolist(),
                fill="toself",
                fillcolor="rgba(31,119,180,0.2)",
                line={"width": 0},
                name="95 % confidence band",
                hoverinfo="skip",
            ),
            row=2,
            col=1,
        )
        fig.add_trace(  # the same band about zero, where it is visible
            go.Scatter(
                x=np.concatenate([grid, grid[::-1]]).tolist(),
                y=np.concatenate([half, -half[::-1]]).tolist(),
                fill="toself",
                fillcolor="rgba(31,119,180,0.2)",
                line={"width": 0},
                name="95 % band of the fit",
                hoverinfo="skip",
                showlegend=False,
            ),
            row=3,
            col=1,
        )
    fig.add_trace(
        go.Scatter(
            x=xs_all,
            y=[p.residual_a for p in cal.plateaus],
            mode="markers",
            name="residual",
            marker={"size": 8, "color": ["#2ca02c" if p.used else "#d62728" for p in cal.plateaus]},
            showlegend=False,
        ),
        row=3,
        col=1,
    )
    fig.add_hline(y=0.0, line_dash="dot", row=3, col=1)
    fig.update_xaxes(title_text="log time (s)", row=1, col=1)
    fig.update_yaxes(title_text="current (A)", row=1, col=1)
    fig.update_xaxes(title_text="reported current (A)", row=2, col=1)
    fig.update_yaxes(title_text="supply current (A)", row=2, col=1)
    fig.update_xaxes(title_text="reported current (A)", row=3, col=1)
    fig.update_yaxes(title_text="residual (A)", row=3, col=1)
    fig.update_layout(height=1100, template="plotly_white", legend={"orientation": "h", "y": 1.06})
    body = fig.to_html(include_plotlyjs=True, full_html=False, div_id="calibration-figure")

    ci = cal.slope_ci95
    oci = cal.offset_ci95_a
    facts = [
        ("vehicle", html.escape(cal.vehicle)),
        ("slope", f"{cal.slope:.5f}" + (f" (95 % CI {ci[0]:.5f} – {ci[1]:.5f})" if ci else "")),
        ("offset", f"{cal.offset_a:+.4f} A" + (f" (95 % CI {oci[0]:+.4f} – {oci[1]:+.4f} A)" if oci else "")),
        ("R²", _fmt(cal.r2, ".6f")),
        ("plateaus used", f"{cal.n_plateaus} of {len(cal.plateaus)}"),
        ("idle power", f"{cal.idle_power_w:.3f} W ({html.escape(cal.idle_source)})"),
        (
            "clock offset",
            f"{cal.clock_offset_s:+.3f} s (log time = supply time + offset; {cal.clock_offset_method})",
        ),
        ("reported current", html.escape(cal.reported_signal)),
        ("supply columns", html.escape(cal.psu_columns)),
    ]
    rows = "\n".join(f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in facts)
    warns = "".join(f"<li>{html.escape(w)}</li>" for w in cal.warnings) or "<li>none</li>"
    sources = "".join(
        f"<li>{html.escape(s.role)}: {html.escape(s.path)} <code>{s.sha256[:16]}…</code></li>"
        for s in cal.sources
    )
    doc = f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>Current calibration: {html.escape(cal.vehicle)}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 1.5rem; max-width: 1200px; }}
table {{ border-collapse: collapse; }} th {{ text-align: left; padding-right: 1rem; font-weight: 600; }}
td, th {{ padding: 0.15rem 0.5rem 0.15rem 0; }} .warnings li {{ color: #a15c00; }}
</style>
</head>
<body>
<h1>Current calibration: {html.escape(cal.vehicle)}</h1>
<p>current_true_a = slope × current_a + offset_a, fitted on steady plateaus seen by both the bench log
and the supply. Written {html.escape(cal.created_utc)} by rotequil-logs {html.escape(cal.tool_version)}.</p>
<table>
{rows}
</table>
<h2>Warnings</h2>
<ul class="warnings">{warns}</ul>
{body}
<h2>Sources</h2>
<ul>{sources}</ul>
</body>
</html>
"""
    return write_text_atomic(path, doc)
