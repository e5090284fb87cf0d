"""The physics every report compares against: rotating-equilibrium thrust and actuator-disk power.

Modules
-------
params
    :class:`SystemParams`, the system (defaults: the paper's vehicle).
equilibrium
    Tether tension, thrust vector, ω*, tilt and tangential speed of the three-mass system at
    (β, ω_C); :class:`Equilibrium`.
power
    The paper's actuator-disk power, the static → rotating saving, :func:`power_analysis`; and,
    labelled *beyond the paper*, Glauert forward-flight induced power, parasitic drag k v³ and
    air density from temperature and pressure.
compare
    Measured windows against the model: ``model_power_w``, ``measured_over_model``, a fitted
    efficiency η with its confidence interval, optionally a fitted drag coefficient.
plots
    The paper's two power-analysis figures (plotly, imported lazily).

Every function is vectorised over numpy arrays and raises
:class:`~rotequil_logs.errors.ModelDomainError` for inputs outside the physical domain.

Examples
--------
>>> from rotequil_logs.model import power_analysis
>>> round(float(power_analysis([60.0]).saving_pct[0]), 1)
16.4
"""

from __future__ import annotations

from .compare import (
    EfficiencyDragFit,
    EfficiencyFit,
    MeasuredWindow,
    WindowComparison,
    WindowResidual,
    compare_window,
    compare_windows,
    fit_efficiency,
    fit_efficiency_and_drag,
)
from .equilibrium import (
    Equilibrium,
    equilibrium,
    omega_star_rad_s,
    optimal_equilibrium,
    orbit_radius_m,
    rotating_thrust_n,
    static_equilibrium,
    static_thrust_n,
    tangential_speed_m_s,
    tether_tension_n,
    thrust_components_n,
    thrust_n,
    tilt_deg,
)
from .params import SystemParams
from .power import (
    OMEGA_ROW_KEYS,
    ROW_KEYS,
    InducedModel,
    PowerAnalysis,
    actuator_disk_power_w,
    air_density_from_celsius_kg_m3,
    air_density_kg_m3,
    glauert_induced_power_w,
    glauert_induced_velocity_m_s,
    hover_induced_velocity_m_s,
    parasitic_drag_power_w,
    power_analysis,
    saving_pct,
    vehicle_power_w,
)

__all__ = [
    "OMEGA_ROW_KEYS",
    "ROW_KEYS",
    "EfficiencyDragFit",
    "EfficiencyFit",
    "Equilibrium",
    "InducedModel",
    "MeasuredWindow",
    "PowerAnalysis",
    "SystemParams",
    "WindowComparison",
    "WindowResidual",
    "actuator_disk_power_w",
    "air_density_from_celsius_kg_m3",
    "air_density_kg_m3",
    "compare_window",
    "compare_windows",
    "equilibrium",
    "fit_efficiency",
    "fit_efficiency_and_drag",
    "glauert_induced_power_w",
    "glauert_induced_velocity_m_s",
    "hover_induced_velocity_m_s",
    "omega_star_rad_s",
    "optimal_equilibrium",
    "orbit_radius_m",
    "parasitic_drag_power_w",
    "power_analysis",
    "rotating_thrust_n",
    "saving_pct",
    "static_equilibrium",
    "static_thrust_n",
    "tangential_speed_m_s",
    "tether_tension_n",
    "thrust_components_n",
    "thrust_n",
    "tilt_deg",
    "vehicle_power_w",
]
