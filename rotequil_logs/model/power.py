"""Aerodynamic power of one vehicle: the paper's actuator-disk model, plus labelled extensions.

The paper (Section "Power analysis") uses actuator-disk (momentum) theory at hover,

    P = T^(3/2) / (r_p sqrt(2 π ρ N_p)),

for one vehicle whose thrust T is shared equally by N_p rotors of radius r_p, and applies it to
the rotating formation too, "for lack of more accurate theory". That is the default everywhere
here (``induced="actuator_disk"``, ``drag_coeff_kg_m=0``): the paper-replication view.

**Beyond the paper** (off by default, clearly named):

* :func:`glauert_induced_velocity_m_s` / :func:`glauert_induced_power_w` — Glauert's momentum
  theory for a rotor in edgewise (forward) flight at airspeed V. In the rotating formation the
  airspeed is the tangential speed ω_C ℓ sin β and the thrust tilts only in the radial-vertical
  plane, so the relative wind lies in the rotor disk: the disk angle of attack is exactly 0.
* :func:`parasitic_drag_power_w` — airframe drag power k v³ (k = ½ ρ C_D A, in kg/m).
* :func:`air_density_kg_m3` — density from temperature and pressure, ρ = p / (R T) with the
  ISA specific gas constant of dry air R = 287.05 J/(kg K).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt

from ..errors import ModelDomainError
from ._domain import (
    FloatArray,
    as_float_array,
    check_beta_deg,
    check_non_negative,
    check_omega,
    check_positive,
    check_range,
    check_rotors,
)
from .equilibrium import equilibrium, omega_star_rad_s, rotating_thrust_n, static_thrust_n
from .params import SystemParams

__all__ = [
    "ISA_SEA_LEVEL_PRESSURE_PA",
    "ISA_SEA_LEVEL_TEMPERATURE_K",
    "OMEGA_ROW_KEYS",
    "ROW_KEYS",
    "R_SPECIFIC_AIR_J_KG_K",
    "InducedModel",
    "PowerAnalysis",
    "actuator_disk_power_w",
    "air_density_from_celsius_kg_m3",
    "air_density_kg_m3",
    "check_induced_model",
    "disk_area_m2",
    "glauert_induced_power_w",
    "glauert_induced_velocity_m_s",
    "hover_induced_velocity_m_s",
    "parasitic_drag_power_w",
    "power_analysis",
    "saving_pct",
    "vehicle_power_w",
]

#: Specific gas constant of dry air used by the ISA (J/(kg K)).
R_SPECIFIC_AIR_J_KG_K = 287.05
#: ISA sea-level pressure (Pa).
ISA_SEA_LEVEL_PRESSURE_PA = 101_325.0
#: ISA sea-level temperature (K).
ISA_SEA_LEVEL_TEMPERATURE_K = 288.15

#: Induced-power model: the paper's hover formula, or Glauert's forward-flight theory (beyond the paper).
InducedModel = Literal["actuator_disk", "glauert"]

#: The keys of one ``rotequil-logs model --json`` row (DESIGN.md, CLI contract), in order.
ROW_KEYS: tuple[str, ...] = (
    "beta_deg",
    "omega_star_rad_s",
    "tangential_speed_m_s",
    "tension_n",
    "thrust_static_n",
    "thrust_rotating_n",
    "tilt_static_deg",
    "power_static_w",
    "power_rotating_w",
    "saving_pct",
)
#: Extra keys of a row when a formation rate ω_C is given (``--omega``).
OMEGA_ROW_KEYS: tuple[str, ...] = (
    "omega_rad_s",
    "tangential_speed_at_omega_m_s",
    "thrust_at_omega_n",
    "tilt_at_omega_deg",
    "power_at_omega_w",
    "saving_at_omega_pct",
)


def check_induced_model(induced: str) -> InducedModel:
    """Return ``induced`` as an :data:`InducedModel`, or raise :class:`ModelDomainError`.

    Examples
    --------
    >>> check_induced_model("glauert")
    'glauert'
    """
    choices: tuple[InducedModel, ...] = get_args(InducedModel)
    for choice in choices:
        if induced == choice:
            return choice
    raise ModelDomainError(f"induced must be one of {', '.join(choices)}; got {induced!r}")


def disk_area_m2(*, rotor_radius_m: npt.ArrayLike, rotors: npt.ArrayLike) -> FloatArray:
    """Total rotor-disk area of one vehicle, A = N_p π r_p² (m²).

    Examples
    --------
    >>> round(float(disk_area_m2(rotor_radius_m=0.1, rotors=4)), 4)
    0.1257
    """
    r = check_positive("rotor_radius_m", rotor_radius_m, unit="m")
    n = check_rotors(rotors)
    return np.asarray(n * np.pi * r**2, dtype=np.float64)


def actuator_disk_power_w(
    thrust_n: npt.ArrayLike,
    *,
    rotor_radius_m: npt.ArrayLike,
    rotors: npt.ArrayLike,
    air_density_kg_m3: npt.ArrayLike,
) -> FloatArray:
    """Ideal induced power of one hovering vehicle, P = T^(3/2) / (r_p sqrt(2 π ρ N_p)).

    The paper's eq. power-consmp: actuator-disk theory per rotor, thrust shared equally by the
    N_p rotors. Equal to T · v_h with v_h from :func:`hover_induced_velocity_m_s`.

    Parameters
    ----------
    thrust_n : array_like
        Thrust of the vehicle (N), >= 0.
    rotor_radius_m : array_like
        Rotor radius r_p (m), > 0.
    rotors : array_like
        Rotors per vehicle N_p, a whole number >= 1.
    air_density_kg_m3 : array_like
        Air density ρ (kg/m³), > 0.

    Returns
    -------
    numpy.ndarray
        Power (W).

    Raises
    ------
    ModelDomainError
        If an input is outside its domain.

    Examples
    --------
    >>> round(float(actuator_disk_power_w(9.81, rotor_radius_m=0.1, rotors=4, air_density_kg_m3=1.225)), 2)
    55.38
    """
    t = check_non_negative("thrust_n", thrust_n, unit="N")
    r = check_positive("rotor_radius_m", rotor_radius_m, unit="m")
    n = check_rotors(rotors)
    rho = check_positive("air_density_kg_m3", air_density_kg_m3, unit="kg/m^3")
    return np.asarray(t**1.5 / (r * np.sqrt(2.0 * np.pi * rho * n)), dtype=np.float64)


def hover_induced_velocity_m_s(
    thrust_n: npt.ArrayLike,
    *,
    rotor_radius_m: npt.ArrayLike,
    rotors: npt.ArrayLike,
    air_density_kg_m3: npt.ArrayLike,
) -> FloatArray:
    """Induced velocity at the disk in hover, v_h = sqrt(T / (2 ρ A)), A = N_p π r_p².

    Parameters and errors as in :func:`actuator_disk_power_w`.

    Returns
    -------
    numpy.ndarray
        v_h (m/s).

    Examples
    --------
    >>> round(float(hover_induced_velocity_m_s(9.81, rotor_radius_m=0.1, rotors=4, air_density_kg_m3=1.225)), 3)
    5.645
    """
    t = check_non_negative("thrust_n", thrust_n, unit="N")
    rho = check_positive("air_density_kg_m3", air_density_kg_m3, unit="kg/m^3")
    area = disk_area_m2(rotor_radius_m=rotor_radius_m, rotors=rotors)
    return np.asarray(np.sqrt(t / (2.0 * rho * area)), dtype=np.float64)


def glauert_induced_velocity_m_s(
    thrust_n: npt.ArrayLike,
    airspeed_m_s: npt.ArrayLike,
    *,
    rotor_radius_m: npt.ArrayLike,
    rotors: npt.ArrayLike,
    air_density_kg_m3: npt.ArrayLike,
    disk_angle_of_attack_deg: npt.ArrayLike = 0.0,
) -> FloatArray:
    """Induced velocity of a rotor in forward flight from Glauert's momentum theory (beyond the paper).

    Solves ``v_i = v_h² / sqrt((V cos α)² + (V sin α + v_i)²)`` for v_i, where V is the airspeed,
    α the disk angle of attack (the free stream's component ``V sin α`` flows through the disk
    in the direction of the induced flow, as for a disk tilted into the wind) and v_h the
    hover induced velocity. For α in [0, 90] deg the left side minus the right side is
    increasing and convex in v_i with the root in (0, v_h], so Newton's method from v_h
    converges monotonically. At V = 0 it gives v_h; for a level disk (α = 0) the exact
    solution is ``v_i² = −V²/2 + sqrt(V⁴/4 + v_h⁴)``.

    Parameters
    ----------
    thrust_n : array_like
        Thrust of the vehicle (N), >= 0.
    airspeed_m_s : array_like
        Airspeed V (m/s), >= 0 (the tangential speed in the rotating formation).
    rotor_radius_m, rotors, air_density_kg_m3 : array_like
        As in :func:`actuator_disk_power_w`.
    disk_angle_of_attack_deg : array_like, optional
        α in [0, 90] deg; default 0 (edgewise flow, exact for the rotating formation).

    Returns
    -------
    numpy.ndarray
        v_i (m/s), broadcast over the inputs.

    Raises
    ------
    ModelDomainError
        If an input is outside its domain.

    Examples
    --------
    >>> kw = dict(rotor_radius_m=0.1, rotors=4, air_density_kg_m3=1.225)
    >>> round(float(glauert_induced_velocity_m_s(9.81, 0.0, **kw)), 3)  # hover
    5.645
    >>> round(float(glauert_induced_velocity_m_s(9.81, 2.51, **kw)), 3)
    5.373
    """
    v_h = hover_induced_velocity_m_s(
        thrust_n, rotor_radius_m=rotor_radius_m, rotors=rotors, air_density_kg_m3=air_density_kg_m3
    )
    speed = check_non_negative("airspeed_m_s", airspeed_m_s, unit="m/s")
    alpha = np.radians(
        check_range(
            "disk_angle_of_attack_deg",
            disk_angle_of_attack_deg,
            low=0.0,
            high=90.0,
            unit="deg",
            what="disk angle of attack",
        )
    )
    v_h, speed, alpha = np.broadcast_arrays(v_h, speed, alpha)
    out = np.zeros(v_h.shape, dtype=np.float64)
    lifting = v_h > 0.0
    if not np.any(lifting):
        return out
    vh = v_h[lifting]
    mu = speed[lifting] * np.cos(alpha[lifting]) / vh  # parallel to the disk, in units of v_h
    lam = speed[lifting] * np.sin(alpha[lifting]) / vh  # through the disk, in units of v_h
    x = np.ones_like(vh)  # v_i / v_h; the root is in (0, 1]
    for _ in range(200):
        root = np.sqrt(mu**2 + (lam + x) ** 2)
        f = x * root - 1.0
        df = root + x * (lam + x) / root
        step = f / df
        x = x - step
        if np.max(np.abs(step)) < 1e-14:
            break
    out[lifting] = x * vh
    return out


def glauert_induced_power_w(
    thrust_n: npt.ArrayLike,
    airspeed_m_s: npt.ArrayLike,
    *,
    rotor_radius_m: npt.ArrayLike,
    rotors: npt.ArrayLike,
    air_density_kg_m3: npt.ArrayLike,
    disk_angle_of_attack_deg: npt.ArrayLike = 0.0,
) -> FloatArray:
    """Induced power in forward flight, P_i = T v_i, from Glauert's theory (beyond the paper).

    Equals :func:`actuator_disk_power_w` at V = 0 and decreases with V: the disk meets more air
    per second, so it needs a smaller velocity increment for the same thrust. The climb power
    ``T V sin α`` (non-zero only for α > 0) is not included. Parameters, domain and errors as in
    :func:`glauert_induced_velocity_m_s`.

    Returns
    -------
    numpy.ndarray
        P_i (W).

    Examples
    --------
    >>> kw = dict(rotor_radius_m=0.1, rotors=4, air_density_kg_m3=1.225)
    >>> glauert_induced_power_w(9.81, [0.0, 2.51, 10.0], **kw).round(2)
    array([55.38, 52.71, 29.9 ])
    """
    v_i = glauert_induced_velocity_m_s(
        thrust_n,
        airspeed_m_s,
        rotor_radius_m=rotor_radius_m,
        rotors=rotors,
        air_density_kg_m3=air_density_kg_m3,
        disk_angle_of_attack_deg=disk_angle_of_attack_deg,
    )
    return np.asarray(np.asarray(thrust_n, dtype=np.float64) * v_i, dtype=np.float64)


def parasitic_drag_power_w(airspeed_m_s: npt.ArrayLike, *, drag_coeff_kg_m: npt.ArrayLike) -> FloatArray:
    """Airframe (parasitic) drag power, P_d = k v³ (beyond the paper).

    ``k = ½ ρ C_D A`` lumps density, drag coefficient and frontal area, so the drag force is
    k v² (N) and its power k v³ (W).

    Parameters
    ----------
    airspeed_m_s : array_like
        Airspeed v (m/s), >= 0.
    drag_coeff_kg_m : array_like
        k (kg/m), >= 0.

    Returns
    -------
    numpy.ndarray
        P_d (W).

    Raises
    ------
    ModelDomainError
        If an input is negative or not finite.

    Examples
    --------
    >>> round(float(parasitic_drag_power_w(2.0, drag_coeff_kg_m=0.5)), 3)
    4.0
    """
    v = check_non_negative("airspeed_m_s", airspeed_m_s, unit="m/s")
    k = check_non_negative("drag_coeff_kg_m", drag_coeff_kg_m, unit="kg/m")
    return np.asarray(k * v**3, dtype=np.float64)


def air_density_kg_m3(*, temperature_k: npt.ArrayLike, pressure_pa: npt.ArrayLike) -> FloatArray:
    """Air density from temperature and pressure, ρ = p / (R T), R = 287.05 J/(kg K) (beyond the paper).

    Parameters
    ----------
    temperature_k : array_like
        Absolute temperature (K), > 0.
    pressure_pa : array_like
        Static pressure (Pa), > 0.

    Returns
    -------
    numpy.ndarray
        ρ (kg/m³).

    Raises
    ------
    ModelDomainError
        If temperature or pressure is not positive.

    Examples
    --------
    >>> round(float(air_density_kg_m3(temperature_k=288.15, pressure_pa=101325.0)), 4)  # ISA sea level
    1.225
    """
    t = check_positive("temperature_k", temperature_k, unit="K")
    p = check_positive("pressure_pa", pressure_pa, unit="Pa")
    return np.asarray(p / (R_SPECIFIC_AIR_J_KG_K * t), dtype=np.float64)


def air_density_from_celsius_kg_m3(*, temperature_c: npt.ArrayLike, pressure_pa: npt.ArrayLike) -> FloatArray:
    """Air density from temperature in degrees Celsius and pressure (beyond the paper).

    Same as :func:`air_density_kg_m3` with T = temperature_c + 273.15.

    Raises
    ------
    ModelDomainError
        If the temperature is at or below absolute zero or the pressure is not positive.

    Examples
    --------
    >>> round(float(air_density_from_celsius_kg_m3(temperature_c=15.0, pressure_pa=101325.0)), 4)
    1.225
    """
    t_c = check_range("temperature_c", temperature_c, low=-273.15, low_open=True, unit="degC")
    return air_density_kg_m3(temperature_k=t_c + 273.15, pressure_pa=pressure_pa)


def vehicle_power_w(
    thrust_n: npt.ArrayLike,
    airspeed_m_s: npt.ArrayLike,
    *,
    params: SystemParams | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
) -> FloatArray:
    """Aerodynamic power of one vehicle at thrust T and airspeed V under the chosen model.

    ``induced="actuator_disk"`` with ``drag_coeff_kg_m=0`` (the defaults) is the paper's
    model, which ignores V. ``induced="glauert"`` and ``drag_coeff_kg_m > 0`` are the
    extensions beyond the paper: P = T v_i(V) + k V³.

    Parameters
    ----------
    thrust_n : array_like
        Thrust (N), >= 0.
    airspeed_m_s : array_like
        Airspeed (m/s), >= 0.
    params : SystemParams, optional
        Rotor radius, rotor count and air density; default the paper's vehicle.
    induced : {"actuator_disk", "glauert"}, optional
        Induced-power model.
    drag_coeff_kg_m : float, optional
        Parasitic-drag coefficient k (kg/m), >= 0.

    Returns
    -------
    numpy.ndarray
        Power (W).

    Raises
    ------
    ModelDomainError
        If an input is outside its domain or ``induced`` is unknown.

    Examples
    --------
    >>> round(float(vehicle_power_w(9.81, 2.51)), 2)
    55.38
    >>> round(float(vehicle_power_w(9.81, 2.51, induced="glauert", drag_coeff_kg_m=0.1)), 2)
    54.29
    """
    p = SystemParams() if params is None else params
    model = check_induced_model(induced)
    rotor = {"rotor_radius_m": p.rotor_radius_m, "rotors": p.rotors, "air_density_kg_m3": p.air_density_kg_m3}
    speed = check_non_negative("airspeed_m_s", airspeed_m_s, unit="m/s")
    if model == "glauert":
        base = glauert_induced_power_w(thrust_n, speed, **rotor)
    else:
        base = np.broadcast_to(
            actuator_disk_power_w(thrust_n, **rotor), np.broadcast_shapes(np.shape(thrust_n), speed.shape)
        )
    return np.asarray(base + parasitic_drag_power_w(speed, drag_coeff_kg_m=drag_coeff_kg_m), dtype=np.float64)


def saving_pct(power_static_w: npt.ArrayLike, power_rotating_w: npt.ArrayLike) -> FloatArray:
    """Power saving from static to rotating, 100 (P_static − P_rotating) / P_static (%).

    Parameters
    ----------
    power_static_w : array_like
        Power in the static formation (W), > 0.
    power_rotating_w : array_like
        Power in the rotating formation (W).

    Returns
    -------
    numpy.ndarray
        Saving (%); negative when rotating costs more.

    Raises
    ------
    ModelDomainError
        If the static power is not positive.

    Examples
    --------
    >>> round(float(saving_pct(100.0, 80.0)), 6)
    20.0
    """
    ps = check_positive("power_static_w", power_static_w, unit="W")
    pr = as_float_array("power_rotating_w", power_rotating_w)
    return np.asarray(100.0 * (ps - pr) / ps, dtype=np.float64)


@dataclass(frozen=True, slots=True, eq=False)
class PowerAnalysis:
    """The paper's power analysis, static versus rotating at ω*, for a set of tether angles.

    All arrays are 1-D, one element per tether angle. The ``*_at_omega_*`` attributes are set
    only when a formation rate was given.

    Attributes
    ----------
    params : SystemParams
        The system analysed.
    induced : {"actuator_disk", "glauert"}
        Induced-power model ("actuator_disk" is the paper's).
    drag_coeff_kg_m : float
        Parasitic-drag coefficient k (kg/m); 0 in the paper's model.
    beta_deg : numpy.ndarray
        Tether angle from vertical (deg).
    omega_star_rad_s : numpy.ndarray
        ω* (rad/s).
    tangential_speed_m_s : numpy.ndarray
        Vehicle speed at ω* (m/s).
    tension_n : numpy.ndarray
        Tether tension (N).
    thrust_static_n, thrust_rotating_n : numpy.ndarray
        Thrust at ω_C = 0 and at ω* (N).
    tilt_static_deg : numpy.ndarray
        Outward tilt of the thrust in the static formation (deg); 0 at ω*.
    power_static_w, power_rotating_w : numpy.ndarray
        Power of one vehicle at ω_C = 0 and at ω* (W).
    saving_pct : numpy.ndarray
        Saving static → rotating (%).
    omega_rad_s : float or None
        The extra formation rate ω_C (rad/s), if given.
    tangential_speed_at_omega_m_s, thrust_at_omega_n, tilt_at_omega_deg, power_at_omega_w, saving_at_omega_pct : numpy.ndarray or None
        Speed, thrust, tilt, power and saving (vs static) at ``omega_rad_s``.
    """

    params: SystemParams
    induced: InducedModel
    drag_coeff_kg_m: float
    beta_deg: FloatArray
    omega_star_rad_s: FloatArray
    tangential_speed_m_s: FloatArray
    tension_n: FloatArray
    thrust_static_n: FloatArray
    thrust_rotating_n: FloatArray
    tilt_static_deg: FloatArray
    power_static_w: FloatArray
    power_rotating_w: FloatArray
    saving_pct: FloatArray
    omega_rad_s: float | None = None
    tangential_speed_at_omega_m_s: FloatArray | None = None
    thrust_at_omega_n: FloatArray | None = None
    tilt_at_omega_deg: FloatArray | None = None
    power_at_omega_w: FloatArray | None = None
    saving_at_omega_pct: FloatArray | None = None

    def rows(self) -> list[dict[str, float]]:
        """One dict per tether angle with exactly :data:`ROW_KEYS` (plus :data:`OMEGA_ROW_KEYS` if ω_C was given).

        Examples
        --------
        >>> rows = power_analysis([60.0]).rows()
        >>> list(rows[0]) == list(ROW_KEYS), round(rows[0]["saving_pct"], 1)
        (True, 16.4)
        """
        out: list[dict[str, float]] = []
        for i in range(self.beta_deg.size):
            row = {key: float(getattr(self, key)[i]) for key in ROW_KEYS}
            if self.omega_rad_s is not None:
                row["omega_rad_s"] = float(self.omega_rad_s)
                for key in OMEGA_ROW_KEYS[1:]:
                    values = getattr(self, key)
                    row[key] = float(values[i])
            out.append(row)
        return out


def power_analysis(
    beta_deg: npt.ArrayLike,
    *,
    params: SystemParams | None = None,
    omega_rad_s: float | None = None,
    induced: InducedModel = "actuator_disk",
    drag_coeff_kg_m: float = 0.0,
) -> PowerAnalysis:
    """Static versus optimal-rotating power for each tether angle (the paper's Fig. power-beta).

    Parameters
    ----------
    beta_deg : array_like
        Tether angles from vertical (deg), each in [0, 90); flattened to 1-D.
    params : SystemParams, optional
        The system; default the paper's vehicle.
    omega_rad_s : float, optional
        Also evaluate the equilibrium at this formation rate ω_C (rad/s), >= 0.
    induced : {"actuator_disk", "glauert"}, optional
        Induced-power model; the default is the paper's.
    drag_coeff_kg_m : float, optional
        Parasitic-drag coefficient k (kg/m); default 0 (the paper's model).

    Returns
    -------
    PowerAnalysis

    Raises
    ------
    ModelDomainError
        If an input is outside its domain.

    Examples
    --------
    >>> pa = power_analysis([30.0, 45.0, 60.0])
    >>> pa.power_static_w.round(1), pa.power_rotating_w.round(1)
    (array([56.6, 59.1, 66.2]), array([55.4, 55.4, 55.4]))
    >>> pa.saving_pct.round(1)
    array([ 2.2,  6.3, 16.4])
    """
    p = SystemParams() if params is None else params
    model = check_induced_model(induced)
    k = float(check_non_negative("drag_coeff_kg_m", drag_coeff_kg_m, unit="kg/m"))
    beta = np.ravel(check_beta_deg(beta_deg)).astype(np.float64)
    masses = {"quad_mass_kg": p.quad_mass_kg, "payload_mass_kg": p.payload_mass_kg, "g_m_s2": p.g_m_s2}
    w_star = omega_star_rad_s(beta, tether_length_m=p.tether_length_m, **masses)
    rotating = equilibrium(beta, w_star, params=p)
    static = equilibrium(beta, 0.0, params=p)
    t_static = static_thrust_n(beta, **masses)
    t_rot = np.broadcast_to(rotating_thrust_n(**masses), beta.shape).astype(np.float64)

    def power(thrust: FloatArray, speed: FloatArray) -> FloatArray:
        return vehicle_power_w(thrust, speed, params=p, induced=model, drag_coeff_kg_m=k)

    p_static = power(t_static, static.tangential_speed_m_s)
    p_rot = power(t_rot, rotating.tangential_speed_m_s)
    omega: float | None = None
    at_speed = at_thrust = at_tilt = at_power = at_saving = None
    if omega_rad_s is not None:
        omega = float(check_omega(omega_rad_s))
        at = equilibrium(beta, omega, params=p)
        at_speed, at_thrust, at_tilt = at.tangential_speed_m_s, at.thrust_n, at.tilt_deg
        at_power = power(at.thrust_n, at.tangential_speed_m_s)
        at_saving = saving_pct(p_static, at_power)
    return PowerAnalysis(
        params=p,
        induced=model,
        drag_coeff_kg_m=k,
        beta_deg=beta,
        omega_star_rad_s=w_star,
        tangential_speed_m_s=rotating.tangential_speed_m_s,
        tension_n=static.tension_n,
        thrust_static_n=t_static,
        thrust_rotating_n=t_rot,
        tilt_static_deg=static.tilt_deg,
        power_static_w=p_static,
        power_rotating_w=p_rot,
        saving_pct=saving_pct(p_static, p_rot),
        omega_rad_s=omega,
        tangential_speed_at_omega_m_s=at_speed,
        thrust_at_omega_n=at_thrust,
        tilt_at_omega_deg=at_tilt,
        power_at_omega_w=at_power,
        saving_at_omega_pct=at_saving,
    )
