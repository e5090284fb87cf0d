"""``rotequil-logs model``: what would this formation cost, from first principles.

Heavy modules (numpy-backed model, plotly) are imported inside the command so that
``rotequil-logs --help`` stays light.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from ..errors import ModelDomainError
from ._common import emit_json, err_console, parse_angle_range, user_errors
from ._system import (
    AirDensityOpt,
    ParamsOpt,
    PayloadMassOpt,
    QuadMassOpt,
    RotorRadiusOpt,
    RotorsOpt,
    TetherLengthOpt,
    resolve_system,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..model.params import SystemParams
    from ..model.power import InducedModel, PowerAnalysis

__all__ = ["model", "parse_beta_range"]

_BEYOND = "Beyond the paper (off by default)"


def parse_beta_range(text: str) -> list[float]:
    """Parse ``--beta-range START:STOP:STEP`` (deg); STOP included when a step lands on it.

    Examples
    --------
    >>> parse_beta_range("30:60:10")
    [30.0, 40.0, 50.0, 60.0]
    """
    return parse_angle_range(text, option="--beta-range", example="30:60:5", max_angles=10_001)


def _system(
    params_file: Path | None,
    overrides: dict[str, float | int | None],
    temperature_c: float | None,
    pressure_pa: float | None,
) -> SystemParams:
    from ..model.power import (
        ISA_SEA_LEVEL_PRESSURE_PA,
        ISA_SEA_LEVEL_TEMPERATURE_K,
        air_density_from_celsius_kg_m3,
    )

    if temperature_c is not None or pressure_pa is not None:
        if overrides.get("air_density_kg_m3") is not None:
            raise ModelDomainError(
                "give either --air-density or --temperature-c/--pressure-pa (density from the ideal-gas law), not both"
            )
        rho = air_density_from_celsius_kg_m3(
            temperature_c=ISA_SEA_LEVEL_TEMPERATURE_K - 273.15 if temperature_c is None else temperature_c,
            pressure_pa=ISA_SEA_LEVEL_PRESSURE_PA if pressure_pa is None else pressure_pa,
        )
        overrides = {**overrides, "air_density_kg_m3": float(rho)}
    params, _ = resolve_system(params_file, overrides)
    return params


def _print_table(analysis: PowerAnalysis) -> None:
    from rich import box
    from rich.table import Table

    p = analysis.params
    title = (
        f"Power per vehicle: m_q {p.quad_mass_kg:g} kg, m_p {p.payload_mass_kg:g} kg, ℓ {p.tether_length_m:g} m, "
        f"{p.rotors} × r_p {p.rotor_radius_m:g} m, ρ {p.air_density_kg_m3:.4g} kg/m³"
    )
    table = Table(
        title=title,
        title_justify="left",
        caption="s = static (ω_C = 0), r = rotating at ω*; v* = tangential speed at ω*; F = tether tension",
        caption_justify="left",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
    )
    columns = [
        ("β\ndeg", "beta_deg", "{:.1f}"),
        ("ω*\nrad/s", "omega_star_rad_s", "{:.3f}"),
        ("v*\nm/s", "tangential_speed_m_s", "{:.2f}"),
        ("F\nN", "tension_n", "{:.2f}"),
        ("T_s\nN", "thrust_static_n", "{:.2f}"),
        ("T_r\nN", "thrust_rotating_n", "{:.2f}"),
        ("φ_s\ndeg", "tilt_static_deg", "{:.1f}"),
        ("P_s\nW", "power_static_w", "{:.1f}"),
        ("P_r\nW", "power_rotating_w", "{:.1f}"),
        ("saving\n%", "saving_pct", "{:.1f}"),
    ]
    if analysis.omega_rad_s is not None:
        columns += [
            ("T(ω)\nN", "thrust_at_omega_n", "{:.2f}"),
            ("φ(ω)\ndeg", "tilt_at_omega_deg", "{:.1f}"),
            ("P(ω)\nW", "power_at_omega_w", "{:.1f}"),
        ]
        table.caption = f"{table.caption}; (ω) = at ω_C = {analysis.omega_rad_s:g} rad/s"
    cells = [[fmt.format(row[key]) for _, key, fmt in columns] for row in analysis.rows()]
    for j, (header, _, _) in enumerate(columns):
        # never truncate a number: a too-narrow terminal gets a wider line instead
        width = max([len(line) for line in header.splitlines()] + [len(r[j]) for r in cells])
        table.add_column(header, justify="right", no_wrap=True, min_width=width)
    for r in cells:
        table.add_row(*r)
    err_console.print(table)
    if analysis.induced != "actuator_disk" or analysis.drag_coeff_kg_m > 0:
        err_console.print(
            f"model beyond the paper: induced={analysis.induced}, drag_coeff_kg_m={analysis.drag_coeff_kg_m:g}",
            markup=False,
        )


@user_errors
def model(
    beta: Annotated[
        list[float] | None,
        typer.Option(
            "--beta", metavar="DEG", help="Tether angle from vertical (deg), 0 <= β < 90; repeatable."
        ),
    ] = None,
    beta_range: Annotated[
        str | None,
        typer.Option(
            "--beta-range",
            metavar="START:STOP:STEP",
            help="Tether angles from START to STOP (deg) in steps of STEP; STOP included when a step lands on it.",
        ),
    ] = None,
    omega: Annotated[
        float | None,
        typer.Option(
            "--omega", metavar="RAD_S", help="Also evaluate each β at this formation rate ω_C (rad/s)."
        ),
    ] = None,
    quad_mass: QuadMassOpt = None,
    payload_mass: PayloadMassOpt = None,
    tether_length: TetherLengthOpt = None,
    rotor_radius: RotorRadiusOpt = None,
    rotors: RotorsOpt = None,
    air_density: AirDensityOpt = None,
    params_file: ParamsOpt = None,
    json_out: Annotated[
        bool, typer.Option("--json", help="Write one JSON document {system, model, rows} to stdout.")
    ] = False,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            metavar="FILE.html",
            help="Write the paper's two power-analysis figures to a self-contained HTML file.",
        ),
    ] = None,
    glauert: Annotated[
        bool,
        typer.Option(
            "--glauert",
            help="Use Glauert forward-flight induced power at the tangential speed instead of the hover formula.",
            rich_help_panel=_BEYOND,
        ),
    ] = False,
    drag_coeff: Annotated[
        float,
        typer.Option(
            "--drag-coeff",
            metavar="KG_M",
            help="Add parasitic-drag power k·v³ with this k (kg/m).",
            rich_help_panel=_BEYOND,
        ),
    ] = 0.0,
    temperature_c: Annotated[
        float | None,
        typer.Option(
            "--temperature-c",
            metavar="DEG_C",
            help="Air temperature (°C) for ρ = p/(R T); pressure defaults to 101325 Pa.",
            rich_help_panel=_BEYOND,
        ),
    ] = None,
    pressure_pa: Annotated[
        float | None,
        typer.Option(
            "--pressure-pa",
            metavar="PA",
            help="Air pressure (Pa) for ρ = p/(R T); temperature defaults to 15 °C.",
            rich_help_panel=_BEYOND,
        ),
    ] = None,
) -> None:
    """Static vs rotating-equilibrium thrust and actuator-disk power per vehicle, for each tether angle."""
    from ..model.power import power_analysis

    betas: list[float] = list(beta or [])
    if beta_range is not None:
        betas += parse_beta_range(beta_range)
    betas = list(dict.fromkeys(betas))  # drop repeats, keep order
    if not betas:
        raise ModelDomainError(
            "no tether angle given; pass --beta DEG (repeatable) or --beta-range START:STOP:STEP, e.g. --beta 60"
        )
    params = _system(
        params_file,
        {
            "quad_mass_kg": quad_mass,
            "payload_mass_kg": payload_mass,
            "tether_length_m": tether_length,
            "rotor_radius_m": rotor_radius,
            "rotors": rotors,
            "air_density_kg_m3": air_density,
        },
        temperature_c,
        pressure_pa,
    )
    induced: InducedModel = "glauert" if glauert else "actuator_disk"
    analysis = power_analysis(
        betas, params=params, omega_rad_s=omega, induced=induced, drag_coeff_kg_m=drag_coeff
    )
    _print_table(analysis)
    if plot is not None:
        from ..model.plots import write_power_analysis_html

        written = write_power_analysis_html(
            plot, betas, params=params, induced=analysis.induced, drag_coeff_kg_m=analysis.drag_coeff_kg_m
        )
        err_console.print(f"wrote {written}", markup=False)
    if json_out:
        emit_json(
            {
                "system": params.to_dict(),
                "model": {
                    "induced": analysis.induced,
                    "drag_coeff_kg_m": analysis.drag_coeff_kg_m,
                    "paper": analysis.induced == "actuator_disk" and analysis.drag_coeff_kg_m == 0.0,
                },
                "rows": analysis.rows(),
            }
        )
