"""Equilibrium of the three-mass system: two quadrotors and a payload on two tethers.

Geometry (the paper's control frame C, per vehicle). Each tether of length ℓ hangs the payload
below a vehicle at angle β from vertical; the vehicle sits at radius r = ℓ sin β from the
vertical axis through the payload, and the formation turns about that axis at ω_C. In the
radial-vertical plane of one vehicle, with the horizontal axis pointing *outward* (away from
the axis) and z up:

* the tether pulls the vehicle towards the payload: F (−sin β, −cos β);
* gravity: (0, −m_q g);
* the vehicle moves on a circle of radius r, so its acceleration is −ω_C² r outward.

Newton's law, and the payload's vertical balance 2 F cos β = m_p g, give::

    F   = m_p g / (2 cos β)                       (the paper's eq-forces prints m_q; m_p is right)
    T_z = F cos β + m_q g = m_p g / 2 + m_q g     (vertical, independent of β and ω_C)
    T_x = F sin β − m_q ω_C² ℓ sin β
        = sin β (m_p g / (2 cos β) − m_q ω_C² ℓ)  (horizontal, outward positive)

so T = sqrt(T_z² + T_x²), the paper's eq. T_general. T_x vanishes at
ω* = sqrt(m_p g / (2 m_q ℓ cos β)); above ω* the thrust tilts inward (T_x < 0).

Every function broadcasts over all of its array arguments (β, ω_C, masses, lengths).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ._domain import (
    STANDARD_GRAVITY_M_S2,
    FloatArray,
    check_beta_deg,
    check_omega,
    check_positive,
)
from .params import SystemParams

__all__ = [
    "Equilibrium",
    "equilibrium",
    "omega_star_rad_s",
    "optimal_equilibrium",
    "orbit_radius_m",
    "rotating_thrust_n",
    "static_equilibrium",
    "static_thrust_n",
    "tangential_speed_m_s",
    "tether_tension_n",
    "thrust_components_n",
    "thrust_n",
    "tilt_deg",
]


def tether_tension_n(
    beta_deg: npt.ArrayLike,
    *,
    payload_mass_kg: npt.ArrayLike,
    g_m_s2: npt.ArrayLike = STANDARD_GRAVITY_M_S2,
) -> FloatArray:
    """Tension in each tether at equilibrium, F = m_p g / (2 cos β).

    The tension does not depend on ω_C: the payload hangs at rest on the axis.

    Parameters
    ----------
    beta_deg : array_like
        Tether angle from vertical (deg), 0 <= β < 90.
    payload_mass_kg : array_like
        Payload mass m_p (kg), > 0.
    g_m_s2 : array_like, optional
        Gravitational acceleration (m/s^2), default 9.81.

    Returns
    -------
    numpy.ndarray
        Tension F (N), broadcast over the inputs.

    Raises
    ------
    ModelDomainError
        If β is outside [0, 90) deg or a mass or g is not positive.

    Examples
    --------
    >>> round(float(tether_tension_n(60.0, payload_mass_kg=0.6)), 3)
    5.886
    >>> tether_tension_n([0.0, 60.0], payload_mass_kg=0.6).round(3)
    array([2.943, 5.886])
    """
    beta = np.radians(check_beta_deg(beta_deg))
    m_p = check_positive("payload_mass_kg", payload_mass_kg, unit="kg")
    g = check_positive("g_m_s2", g_m_s2, unit="m/s^2")
    return np.asarray(m_p * g / (2.0 * np.cos(beta)), dtype=np.float64)


def thrust_components_n(
    beta_deg: npt.ArrayLike,
    omega_rad_s: npt.ArrayLike,
    *,
    quad_mass_kg: npt.ArrayLike,
    payload_mass_kg: npt.ArrayLike,
    tether_length_m: npt.ArrayLike,
    g_m_s2: npt.ArrayLike = STANDARD_GRAVITY_M_S2,
) -> tuple[FloatArray, FloatArray]:
    """Horizontal and vertical thrust one vehicle needs to hold the equilibrium at (β, ω_C).

    ``T_x = sin β (m_p g / (2 cos β) − m_q ω_C² ℓ)`` (outward positive: the tether tension's
    horizontal part minus the centripetal force m_q ω_C² r on the circle of radius
    r = ℓ sin β), and ``T_z = m_p g / 2 + m_q g``.

    Parameters
    ----------
    beta_deg : array_like
        Tether angle from vertical (deg), 0 <= β < 90.
    omega_rad_s : array_like
        Formation rate ω_C (rad/s), >= 0; 0 is the static formation.
    quad_mass_kg, payload_mass_kg : array_like
        Vehicle mass m_q and payload mass m_p (kg), > 0.
    tether_length_m : array_like
        Tether length ℓ (m), > 0.
    g_m_s2 : array_like, optional
        Gravitational acceleration (m/s^2), default 9.81.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``(thrust_horizontal_n, thrust_vertical_n)``, broadcast to a common shape.

    Raises
    ------
    ModelDomainError
        If an input is outside its physical domain.

    Examples
    --------
    >>> h, v = thrust_components_n(60.0, 0.0, quad_mass_kg=0.7, payload_mass_kg=0.6, tether_length_m=1.0)
    >>> round(float(h), 3), round(float(v), 3)
    (5.097, 9.81)
    """
    beta = np.radians(check_beta_deg(beta_deg))
    omega = check_omega(omega_rad_s)
    m_q = check_positive("quad_mass_kg", quad_mass_kg, unit="kg")
    m_p = check_positive("payload_mass_kg", payload_mass_kg, unit="kg")
    length = check_positive("tether_length_m", tether_length_m, unit="m")
    g = check_positive("g_m_s2", g_m_s2, unit="m/s^2")
    horizontal = np.sin(beta) * (m_p * g / (2.0 * np.cos(beta)) - m_q * omega**2 * length)
    vertical = m_p * g / 2.0 + m_q * g
    h, v = np.broadcast_arrays(
        np.asarray(horizontal, dtype=np.float64), np.asarray(vertical, dtype=np.float64)
    )
    return np.array(h, dtype=np.float64), np.array(v, dtype=np.float64)


def thrust_n(
    beta_deg: npt.ArrayLike,
    omega_rad_s: npt.ArrayLike,
    *,
    quad_mass_kg: npt.ArrayLike,
    payload_mass_kg: npt.ArrayLike,
    tether_length_m: npt.ArrayLike,
    g_m_s2: npt.ArrayLike = STANDARD_GRAVITY_M_S2,
) -> FloatArray:
    """Thrust magnitude of one vehicle at (β, ω_C), the paper's eq. T_general.

    ``T = sqrt((m_p g/2 + m_q g)² + (sin β (m_p g / (2 cos β) − m_q ω_C² ℓ))²)``.
    Parameters, domain and errors as in :func:`thrust_components_n`.

    Returns
    -------
    numpy.ndarray
        Thrust T (N).

    Examples
    --------
    >>> kw = dict(quad_mass_kg=0.7, payload_mass_kg=0.6, tether_length_m=1.0)
    >>> round(float(thrust_n(60.0, 0.0, **kw)), 3)  # static
    11.055
    >>> w = omega_star_rad_s(60.0, **kw)
    >>> round(float(thrust_n(60.0, w, **kw)), 3)  # rotating at ω*: purely vertical
    9.81
    """
    h, v = thrust_components_n(
        beta_deg,
        omega_rad_s,
        quad_mass_kg=quad_mass_kg,
        payload_mass_kg=payload_mass_kg,
        tether_length_m=tether_length_m,
        g_m_s2=g_m_s2,
    )
    return np.asarray(np.hypot(h, v), dtype=np.float64)


def static_thrust_n(
    beta_deg: npt.ArrayLike,
    *,
    quad_mass_kg: npt.ArrayLike,
    payload_mass_kg: npt.ArrayLike,
    g_m_s2: npt.ArrayLike = STANDARD_GRAVITY_M_S2,
) -> FloatArray:
    """Thrust of one vehicle in the static formation (ω_C = 0), the paper's eq. T-static.

    ``T_s = sqrt((m_p g/2 + m_q g)² + (m_p g/2 · tan β)²)``; grows without bound as β → 90°.

    Parameters
    ----------
    beta_deg : array_like
        Tether angle from vertical (deg), 0 <= β < 90.
    quad_mass_kg, payload_mass_kg : array_like
        Vehicle and payload mass (kg), > 0.
    g_m_s2 : array_like, optional
        Gravitational acceleration (m/s^2), default 9.81.

    Returns
    -------
    numpy.ndarray
        Static thrust T_s (N).

    Raises
    ------
    ModelDomainError
        If an input is outside its physical domain.

    Examples
    --------
    >>> static_thrust_n([30.0, 45.0, 60.0], quad_mass_kg=0.7, payload_mass_kg=0.6).round(3)
    array([ 9.956, 10.242, 11.055])
    """
    beta = np.radians(check_beta_deg(beta_deg))
    m_q = check_positive("quad_mass_kg", quad_mass_kg, unit="kg")
    m_p = check_positive("payload_mass_kg", payload_mass_kg, unit="kg")
    g = check_positive("g_m_s2", g_m_s2, unit="m/s^2")
    return np.asarray(np.hypot(m_p * g / 2.0 + m_q * g, m_p * g / 2.0 * np.tan(beta)), dtype=np.float64)


def rotating_thrust_n(
    *,
    quad_mass_kg: npt.ArrayLike,
    payload_mass_kg: npt.ArrayLike,
    g_m_s2: npt.ArrayLike = STANDARD_GRAVITY_M_S2,
) -> FloatArray:
    """Thrust of one vehicle at the optimal rotating equilibrium ω_C = ω*: T* = m_p g/2 + m_q g.

    Independent of β: at ω* the thrust is vertical and carries the vehicle plus half the payload.

    Parameters
    ----------
    quad_mass_kg, payload_mass_kg : array_like
        Vehicle and payload mass (kg), > 0.
    g_m_s2 : array_like, optional
        Gravitational acceleration (m/s^2), default 9.81.

    Returns
    -------
    numpy.ndarray
        T* (N).

    Raises
    ------
    ModelDomainError
        If a mass or g is not positive.

    Examples
    --------
    >>> round(float(rotating_thrust_n(quad_mass_kg=0.7, payload_mass_kg=0.6)), 3)
    9.81
    """
    m_q = check_positive("quad_mass_kg", quad_mass_kg, unit="kg")
    m_p = check_positive("payload_mass_kg", payload_mass_kg, unit="kg")
    g = check_positive("g_m_s2", g_m_s2, unit="m/s^2")
    return np.asarray(m_p * g / 2.0 + m_q * g, dtype=np.float64)


def omega_star_rad_s(
    beta_deg: npt.ArrayLike,
    *,
    quad_mass_kg: npt.ArrayLike,
    payload_mass_kg: npt.ArrayLike,
    tether_length_m: npt.ArrayLike,
    g_m_s2: npt.ArrayLike = STANDARD_GRAVITY_M_S2,
) -> FloatArray:
    """Formation rate that makes the thrust vertical, ω* = sqrt(m_p g / (2 m_q ℓ cos β)).

    At ω* the tether tension alone supplies the centripetal force: F sin β = m_q ω*² ℓ sin β.

    Parameters
    ----------
    beta_deg : array_like
        Tether angle from vertical (deg), 0 <= β < 90.
    quad_mass_kg, payload_mass_kg : array_like
        Vehicle and payload mass (kg), > 0.
    tether_length_m : array_like
        Tether length ℓ (m), > 0.
    g_m_s2 : array_like, optional
        Gravitational acceleration (m/s^2), default 9.81.

    Returns
    -------
    numpy.ndarray
        ω* (rad/s).

    Raises
    ------
    ModelDomainError
        If an input is outside its physical domain.

    Examples
    --------
    >>> kw = dict(quad_mass_kg=0.7, payload_mass_kg=0.6, tether_length_m=1.0)
    >>> round(float(omega_star_rad_s(60.0, **kw)), 3)
    2.9
    >>> omega_star_rad_s(91.0, **kw)
    Traceback (most recent call last):
    ...
    rotequil_logs.errors.ModelDomainError: beta_deg must be in [0, 90) deg (tether angle from vertical); got 91
    """
    beta = np.radians(check_beta_deg(beta_deg))
    m_q = check_positive("quad_mass_kg", quad_mass_kg, unit="kg")
    m_p = check_positive("payload_mass_kg", payload_mass_kg, unit="kg")
    length = check_positive("tether_length_m", tether_length_m, unit="m")
    g = check_positive("g_m_s2", g_m_s2, unit="m/s^2")
    return np.asarray(np.sqrt(m_p * g / (2.0 * m_q * length * np.cos(beta))), dtype=np.float64)


def orbit_radius_m(beta_deg: npt.ArrayLike, *, tether_length_m: npt.ArrayLike) -> FloatArray:
    """Radius of the circle each vehicle flies about the vertical axis, r = ℓ sin β.

    Parameters
    ----------
    beta_deg : array_like
        Tether angle from vertical (deg), 0 <= β < 90.
    tether_length_m : array_like
        Tether length ℓ (m), > 0.

    Returns
    -------
    numpy.ndarray
        r (m).

    Raises
    ------
    ModelDomainError
        If an input is outside its physical domain.

    Examples
    --------
    >>> round(float(orbit_radius_m(30.0, tether_length_m=1.0)), 3)
    0.5
    """
    beta = np.radians(check_beta_deg(beta_deg))
    length = check_positive("tether_length_m", tether_length_m, unit="m")
    return np.asarray(length * np.sin(beta), dtype=np.float64)


def tangential_speed_m_s(
    beta_deg: npt.ArrayLike, omega_rad_s: npt.ArrayLike, *, tether_length_m: npt.ArrayLike
) -> FloatArray:
    """Speed of a vehicle along its circle, v = ω_C ℓ sin β (the airspeed in still air).

    Parameters
    ----------
    beta_deg : array_like
        Tether angle from vertical (deg), 0 <= β < 90.
    omega_rad_s : array_like
        Formation rate ω_C (rad/s), >= 0.
    tether_length_m : array_like
        Tether length ℓ (m), > 0.

    Returns
    -------
    numpy.ndarray
        v (m/s).

    Raises
    ------
    ModelDomainError
        If an input is outside its physical domain.

    Examples
    --------
    >>> kw = dict(quad_mass_kg=0.7, payload_mass_kg=0.6, tether_length_m=1.0)
    >>> round(float(tangential_speed_m_s(60.0, omega_star_rad_s(60.0, **kw), tether_length_m=1.0)), 2)
    2.51
    """
    omega = check_omega(omega_rad_s)
    return np.asarray(omega * orbit_radius_m(beta_deg, tether_length_m=tether_length_m), dtype=np.float64)


def tilt_deg(thrust_horizontal_n: npt.ArrayLike, thrust_vertical_n: npt.ArrayLike) -> FloatArray:
    """Tilt of the thrust from vertical, φ = atan(horizontal / vertical), in degrees.

    Positive when the thrust leans outward (static formation), negative when it leans inward
    (ω_C > ω*).

    Parameters
    ----------
    thrust_horizontal_n : array_like
        Horizontal thrust component, outward positive (N).
    thrust_vertical_n : array_like
        Vertical thrust component (N), > 0.

    Returns
    -------
    numpy.ndarray
        φ (deg), in (−90, 90).

    Raises
    ------
    ModelDomainError
        If the vertical component is not positive.

    Examples
    --------
    >>> round(float(tilt_deg(1.0, 1.0)), 6)
    45.0
    """
    v = check_positive("thrust_vertical_n", thrust_vertical_n, unit="N")
    h = np.asarray(thrust_horizontal_n, dtype=np.float64)
    return np.asarray(np.degrees(np.arctan2(h, v)), dtype=np.float64)


@dataclass(frozen=True, slots=True, eq=False)
class Equilibrium:
    """Equilibrium of one vehicle of the symmetric formation at (β, ω_C); arrays broadcast together.

    Attributes
    ----------
    beta_deg : numpy.ndarray
        Tether angle from vertical (deg).
    omega_rad_s : numpy.ndarray
        Formation rate ω_C (rad/s).
    orbit_radius_m : numpy.ndarray
        Radius of the vehicle's circle, ℓ sin β (m).
    tangential_speed_m_s : numpy.ndarray
        Vehicle speed along its circle, ω_C ℓ sin β (m/s).
    tension_n : numpy.ndarray
        Tether tension F (N).
    thrust_horizontal_n : numpy.ndarray
        Horizontal thrust component, outward positive (N).
    thrust_vertical_n : numpy.ndarray
        Vertical thrust component (N).
    thrust_n : numpy.ndarray
        Thrust magnitude T (N).
    tilt_deg : numpy.ndarray
        Tilt of the thrust from vertical, outward positive (deg).
    """

    beta_deg: FloatArray
    omega_rad_s: FloatArray
    orbit_radius_m: FloatArray
    tangential_speed_m_s: FloatArray
    tension_n: FloatArray
    thrust_horizontal_n: FloatArray
    thrust_vertical_n: FloatArray
    thrust_n: FloatArray
    tilt_deg: FloatArray


def equilibrium(
    beta_deg: npt.ArrayLike, omega_rad_s: npt.ArrayLike, *, params: SystemParams | None = None
) -> Equilibrium:
    """Equilibrium of one vehicle at tether angle β and formation rate ω_C.

    Parameters
    ----------
    beta_deg : array_like
        Tether angle from vertical (deg), 0 <= β < 90.
    omega_rad_s : array_like
        Formation rate ω_C (rad/s), >= 0 (0 is the static formation).
    params : SystemParams, optional
        The system; default the paper's vehicle.

    Returns
    -------
    Equilibrium
        Every attribute broadcast to the common shape of ``beta_deg`` and ``omega_rad_s``.

    Raises
    ------
    ModelDomainError
        If β or ω_C is outside its domain.

    Examples
    --------
    >>> eq = equilibrium([30.0, 60.0], 0.0)
    >>> eq.tilt_deg.round(2)
    array([ 9.83, 27.46])
    >>> eq.thrust_n.round(3)
    array([ 9.956, 11.055])
    """
    p = SystemParams() if params is None else params
    beta, omega = np.broadcast_arrays(check_beta_deg(beta_deg), check_omega(omega_rad_s))
    beta = np.array(beta, dtype=np.float64)
    omega = np.array(omega, dtype=np.float64)
    h, v = thrust_components_n(
        beta,
        omega,
        quad_mass_kg=p.quad_mass_kg,
        payload_mass_kg=p.payload_mass_kg,
        tether_length_m=p.tether_length_m,
        g_m_s2=p.g_m_s2,
    )
    radius = np.broadcast_to(orbit_radius_m(beta, tether_length_m=p.tether_length_m), beta.shape)
    tension = np.broadcast_to(
        tether_tension_n(beta, payload_mass_kg=p.payload_mass_kg, g_m_s2=p.g_m_s2), beta.shape
    )
    return Equilibrium(
        beta_deg=beta,
        omega_rad_s=omega,
        orbit_radius_m=np.array(radius, dtype=np.float64),
        tangential_speed_m_s=np.asarray(omega * radius, dtype=np.float64),
        tension_n=np.array(tension, dtype=np.float64),
        thrust_horizontal_n=h,
        thrust_vertical_n=v,
        thrust_n=np.asarray(np.hypot(h, v), dtype=np.float64),
        tilt_deg=tilt_deg(h, v),
    )


def static_equilibrium(beta_deg: npt.ArrayLike, *, params: SystemParams | None = None) -> Equilibrium:
    """Equilibrium of the static formation (ω_C = 0); see :func:`equilibrium`.

    Examples
    --------
    >>> round(float(static_equilibrium(45.0).thrust_horizontal_n), 3)
    2.943
    """
    return equilibrium(beta_deg, 0.0, params=params)


def optimal_equilibrium(beta_deg: npt.ArrayLike, *, params: SystemParams | None = None) -> Equilibrium:
    """Equilibrium of the rotating formation at ω_C = ω*(β), where the thrust is vertical.

    Examples
    --------
    >>> eq = optimal_equilibrium([45.0, 60.0])
    >>> eq.tangential_speed_m_s.round(2), bool(abs(eq.tilt_deg).max() < 1e-9)
    (array([1.72, 2.51]), True)
    """
    p = SystemParams() if params is None else params
    omega = omega_star_rad_s(
        beta_deg,
        quad_mass_kg=p.quad_mass_kg,
        payload_mass_kg=p.payload_mass_kg,
        tether_length_m=p.tether_length_m,
        g_m_s2=p.g_m_s2,
    )
    return equilibrium(beta_deg, omega, params=p)
