"""The two figures of the paper's power analysis, as figure specs, plotly figures and one self-contained HTML page.

Each figure is written once, as a spec (``*_figure_spec``: plotly's JSON form, see
:mod:`rotequil_logs.report.plotly_json`); ``*_figure`` gives its plotly ``Figure``, and the
page is drawn from the specs without plotly's objects. plotly is imported inside the functions
so importing this module (and ``rotequil-logs --help``) stays light. The page embeds plotly.js
(no CDN): it opens offline.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import write_bytes_atomic
from ._domain import check_beta_deg
from .equilibrium import equilibrium, omega_star_rad_s
from .params import SystemParams
from .power import InducedModel, power_analysis, vehicle_power_w

__all__ = [
    "power_analysis_html",
    "power_vs_beta_figure",
    "power_vs_beta_figure_spec",
    "power_vs_omega_figure",
    "power_vs_omega_figure_spec",
    "write_power_analysis_html",
]

#: At most this many curves in the power-vs-ω_C figure (evenly picked from the tether angles given).
MAX_OMEGA_CURVES = 8


def _model_label(induced: InducedModel, drag_coeff_kg_m: float) -> str:
    if induced == "actuator_disk" and drag_coeff_kg_m == 0.0:
        return "actuator-disk model (the paper's)"
    parts = [
        "Glauert forward-flight induced power" if induced == "glauert" else "actuator-disk induced power"
    ]
    if drag_coeff_kg_m > 0.0:
        parts.append(f"drag k = {drag_coeff_kg_m:g} kg/m")
    return "beyond the paper: " + ", ".join(parts)


def power_vs_beta_figure_spec(
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
    highlight_beta_deg: Sequence[float] = (),
    beta_max_deg: float = 80.0,
) -> dict[str, Any]:
    """:func:`power_vs_beta_figure` as a figure spec (plotly's JSON form, no plotly objects).

    Parameters
    ----------
    params : SystemParams, optional
        The system; default the paper's vehicle.
    induced : {"actuator_disk", "glauert"}, optional
        Induced-power model; default the paper's.
    drag_coeff_kg_m : float, optional
        Parasitic-drag coefficient (kg/m); default 0.
    highlight_beta_deg : sequence of float, optional
        Tether angles (deg) to mark on both curves.
    beta_max_deg : float, optional
        Right end of the β axis (deg), < 90 (static power diverges at 90).

    Returns
    -------
    dict
        ``{"data": [trace, ...], "layout": {...}}`` (:mod:`rotequil_logs.report.plotly_json`):
        the static and rotating curves (x: β in deg, y: W, 161 points from 0 to
        ``beta_max_deg``), then, with ``highlight_beta_deg``, their marks.

    Raises
    ------
    ModelDomainError
        If ``beta_max_deg`` or a highlighted angle is outside the model's domain.
    """
    p = SystemParams() if params is None else params
    beta = np.linspace(0.0, float(check_beta_deg(beta_max_deg)), 161)
    pa = power_analysis(beta, params=p, induced=induced, drag_coeff_kg_m=drag_coeff_kg_m)
    data: list[dict[str, Any]] = [
        {"type": "scatter", "x": beta, "y": pa.power_static_w, "mode": "lines", "name": "static (ω_C = 0)"},
        {
            "type": "scatter",
            "x": beta,
            "y": pa.power_rotating_w,
            "mode": "lines",
            "name": "rotating (ω_C = ω*)",
        },
    ]
    if len(highlight_beta_deg):
        marks = power_analysis(
            list(highlight_beta_deg), params=p, induced=induced, drag_coeff_kg_m=drag_coeff_kg_m
        )
        data.append(
            {
                "type": "scatter",
                "x": marks.beta_deg,
                "y": marks.power_static_w,
                "mode": "markers",
                "name": "static, requested β",
                "customdata": marks.saving_pct,
                "hovertemplate": "β %{x:.1f}°: %{y:.1f} W (saving %{customdata:.1f} %)<extra></extra>",
            }
        )
        data.append(
            {
                "type": "scatter",
                "x": marks.beta_deg,
                "y": marks.power_rotating_w,
                "mode": "markers",
                "name": "rotating, requested β",
            }
        )
    layout = {
        "title": {
            "text": f"Power per vehicle vs tether angle — {_model_label(pa.induced, pa.drag_coeff_kg_m)}"
        },
        "xaxis": {"title": {"text": "tether angle β (deg)"}},
        "yaxis": {"title": {"text": "power per vehicle (W)"}},
        "template": "plotly_white",
    }
    return {"data": data, "layout": layout}


def power_vs_beta_figure(
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
    highlight_beta_deg: Sequence[float] = (),
    beta_max_deg: float = 80.0,
) -> Any:
    """Power of one vehicle versus tether angle, static and rotating at ω* (the paper's Fig. power-beta).

    The plotly figure of :func:`power_vs_beta_figure_spec`.

    Parameters
    ----------
    params : SystemParams, optional
        The system; default the paper's vehicle.
    induced : {"actuator_disk", "glauert"}, optional
        Induced-power model; default the paper's.
    drag_coeff_kg_m : float, optional
        Parasitic-drag coefficient (kg/m); default 0.
    highlight_beta_deg : sequence of float, optional
        Tether angles to mark on both curves.
    beta_max_deg : float, optional
        Right end of the β axis (deg), < 90 (static power diverges at 90).

    Returns
    -------
    plotly.graph_objects.Figure
    """
    from ..report.plotly_json import plotly_figure

    return plotly_figure(
        power_vs_beta_figure_spec(
            params=params,
            induced=induced,
            drag_coeff_kg_m=drag_coeff_kg_m,
            highlight_beta_deg=highlight_beta_deg,
            beta_max_deg=beta_max_deg,
        )
    )


def power_vs_omega_figure_spec(
    beta_deg: Sequence[float],
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
    omega_max_factor: float = 1.75,
) -> dict[str, Any]:
    """:func:`power_vs_omega_figure` as a figure spec (plotly's JSON form, no plotly objects).

    Parameters
    ----------
    beta_deg : sequence of float
        Tether angles (deg); at most :data:`MAX_OMEGA_CURVES` evenly picked curves are drawn.
    params : SystemParams, optional
        The system; default the paper's vehicle.
    induced : {"actuator_disk", "glauert"}, optional
        Induced-power model; default the paper's.
    drag_coeff_kg_m : float, optional
        Parasitic-drag coefficient (kg/m); default 0.
    omega_max_factor : float, optional
        The ω_C axis runs to this multiple of the largest ω*.

    Returns
    -------
    dict
        ``{"data": [trace, ...], "layout": {...}}`` (:mod:`rotequil_logs.report.plotly_json`):
        one curve per tether angle (x: ω_C in rad/s, 401 points; y: W), then, if any
        angle was given, the markers at ω*.

    Raises
    ------
    ModelDomainError
        If a tether angle is outside the model's domain.
    """
    p = SystemParams() if params is None else params
    betas = sorted(set(np.ravel(check_beta_deg(list(beta_deg))).tolist()))
    if len(betas) > MAX_OMEGA_CURVES:
        picks = np.linspace(0, len(betas) - 1, MAX_OMEGA_CURVES).round().astype(int)
        betas = [betas[i] for i in picks]
    kw = {
        "quad_mass_kg": p.quad_mass_kg,
        "payload_mass_kg": p.payload_mass_kg,
        "tether_length_m": p.tether_length_m,
        "g_m_s2": p.g_m_s2,
    }
    w_star = omega_star_rad_s(np.array(betas, dtype=np.float64), **kw)
    omega = np.linspace(0.0, omega_max_factor * float(np.max(w_star)) if betas else 1.0, 401)
    data: list[dict[str, Any]] = []
    for beta in betas:
        eq = equilibrium(beta, omega, params=p)
        power = vehicle_power_w(
            eq.thrust_n, eq.tangential_speed_m_s, params=p, induced=induced, drag_coeff_kg_m=drag_coeff_kg_m
        )
        data.append({"type": "scatter", "x": omega, "y": power, "mode": "lines", "name": f"β = {beta:g}°"})
    if betas:
        eq_star = equilibrium(np.array(betas), w_star, params=p)
        p_star = vehicle_power_w(
            eq_star.thrust_n,
            eq_star.tangential_speed_m_s,
            params=p,
            induced=induced,
            drag_coeff_kg_m=drag_coeff_kg_m,
        )
        data.append(
            {
                "type": "scatter",
                "x": w_star,
                "y": p_star,
                "mode": "markers",
                "marker": {"symbol": "x", "size": 10, "color": "black"},
                "name": "ω* (thrust vertical)",
                "hovertemplate": "ω* %{x:.3f} rad/s: %{y:.1f} W<extra></extra>",
            }
        )
    layout = {
        "title": {"text": f"Power per vehicle vs formation rate — {_model_label(induced, drag_coeff_kg_m)}"},
        "xaxis": {"title": {"text": "formation rate ω_C (rad/s)"}},
        "yaxis": {"title": {"text": "power per vehicle (W)"}},
        "template": "plotly_white",
    }
    return {"data": data, "layout": layout}


def power_vs_omega_figure(
    beta_deg: Sequence[float],
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
    omega_max_factor: float = 1.75,
) -> Any:
    """Power of one vehicle versus formation rate ω_C for several β, minimum at ω* marked (Fig. power-omega).

    The plotly figure of :func:`power_vs_omega_figure_spec`.

    Parameters
    ----------
    beta_deg : sequence of float
        Tether angles (deg); at most :data:`MAX_OMEGA_CURVES` evenly picked curves are drawn.
    params : SystemParams, optional
        The system; default the paper's vehicle.
    induced : {"actuator_disk", "glauert"}, optional
        Induced-power model; default the paper's.
    drag_coeff_kg_m : float, optional
        Parasitic-drag coefficient (kg/m); default 0.
    omega_max_factor : float, optional
        The ω_C axis runs to this multiple of the largest ω*.

    Returns
    -------
    plotly.graph_objects.Figure
    """
    from ..report.plotly_json import plotly_figure

    return plotly_figure(
        power_vs_omega_figure_spec(
            beta_deg,
            params=params,
            induced=induced,
            drag_coeff_kg_m=drag_coeff_kg_m,
            omega_max_factor=omega_max_factor,
        )
    )


def power_analysis_html(
    beta_deg: Sequence[float],
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
) -> str:
    """One self-contained HTML page (plotly.js embedded once) with both power-analysis figures.

    Rendered by the page layer (:mod:`rotequil_logs.report.page`) from the
    figures' specs (:func:`power_vs_beta_figure_spec`, :func:`power_vs_omega_figure_spec`).

    Parameters
    ----------
    beta_deg : sequence of float
        Tether angles to mark in the first figure and draw in the second.
    params, induced, drag_coeff_kg_m
        As in :func:`power_vs_beta_figure`.

    Returns
    -------
    str
        The HTML document.
    """
    return _power_analysis_page(
        beta_deg, params=params, induced=induced, drag_coeff_kg_m=drag_coeff_kg_m
    ).decode("utf-8")


def _power_analysis_page(
    beta_deg: Sequence[float],
    *,
    params: SystemParams | None,
    induced: InducedModel,
    drag_coeff_kg_m: float,
) -> bytes:
    """:func:`power_analysis_html`, UTF-8 (:func:`~rotequil_logs.report.page.render_page_bytes`)."""
    from ..report.page import PageFigure, render_page_bytes
    from ..report.plotly_json import page_figure

    p = SystemParams() if params is None else params
    fig_beta = power_vs_beta_figure_spec(
        params=p, induced=induced, drag_coeff_kg_m=drag_coeff_kg_m, highlight_beta_deg=beta_deg
    )
    fig_omega = power_vs_omega_figure_spec(
        beta_deg, params=p, induced=induced, drag_coeff_kg_m=drag_coeff_kg_m
    )
    return render_page_bytes(
        "model.html.j2",
        title="rotequil-logs model: power analysis",
        figures=[
            PageFigure("power-vs-beta", page_figure(fig_beta)),
            PageFigure("power-vs-omega", page_figure(fig_omega)),
        ],
        system=", ".join(f"{k} = {v:g}" for k, v in p.to_dict().items()),
        model=_model_label(induced, drag_coeff_kg_m),
    )


def write_power_analysis_html(
    path: str | os.PathLike[str],
    beta_deg: Sequence[float],
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
) -> Path:
    """Write :func:`power_analysis_html` to ``path`` atomically; return the path.

    Raises
    ------
    StoreError
        If the file cannot be written.
    """
    page = _power_analysis_page(beta_deg, params=params, induced=induced, drag_coeff_kg_m=drag_coeff_kg_m)
    return write_bytes_atomic(path, page, make_parents=False)
