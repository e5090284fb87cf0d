"""System parameters of the two-quadrotor tethered-payload system (defaults: the paper's vehicle)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from ..errors import ModelDomainError
from ._domain import STANDARD_GRAVITY_M_S2, check_positive, check_rotors

__all__ = ["SystemParams"]


@dataclass(frozen=True, slots=True)
class SystemParams:
    """Physical parameters of one vehicle of the symmetric two-vehicle system.

    The defaults are the paper's experimental vehicle (its Table "Parameters of the system
    used in experiments") flown in sea-level air.

    Attributes
    ----------
    quad_mass_kg : float
        Mass of one quadrotor, m_q (kg).
    payload_mass_kg : float
        Mass of the payload shared by the two vehicles, m_p (kg).
    tether_length_m : float
        Length of each tether, ℓ (m).
    rotor_radius_m : float
        Propeller radius, r_p (m).
    rotors : int
        Number of rotors per vehicle, N_p.
    air_density_kg_m3 : float
        Air density, ρ (kg/m^3).
    g_m_s2 : float
        Gravitational acceleration, g (m/s^2).

    Raises
    ------
    ModelDomainError
        If a mass, length, radius, density or g is not strictly positive, or ``rotors`` is not
        a whole number >= 1.

    Examples
    --------
    >>> p = SystemParams()
    >>> p.quad_mass_kg, p.payload_mass_kg, p.rotors
    (0.7, 0.6, 4)
    >>> SystemParams(payload_mass_kg=-1.0)
    Traceback (most recent call last):
    ...
    rotequil_logs.errors.ModelDomainError: payload_mass_kg must be in (0, inf) kg; got -1
    """

    quad_mass_kg: float = 0.7
    payload_mass_kg: float = 0.6
    tether_length_m: float = 1.0
    rotor_radius_m: float = 0.1
    rotors: int = 4
    air_density_kg_m3: float = 1.225
    g_m_s2: float = STANDARD_GRAVITY_M_S2

    def __post_init__(self) -> None:
        check_positive("quad_mass_kg", self.quad_mass_kg, unit="kg")
        check_positive("payload_mass_kg", self.payload_mass_kg, unit="kg")
        check_positive("tether_length_m", self.tether_length_m, unit="m")
        check_positive("rotor_radius_m", self.rotor_radius_m, unit="m")
        check_positive("air_density_kg_m3", self.air_density_kg_m3, unit="kg/m^3")
        check_positive("g_m_s2", self.g_m_s2, unit="m/s^2")
        if isinstance(self.rotors, bool) or not isinstance(self.rotors, int):
            raise ModelDomainError(f"rotors must be a whole number >= 1; got {self.rotors!r}")
        check_rotors(self.rotors)

    def to_dict(self) -> dict[str, float | int]:
        """The parameters as a flat dict (the keys of a ``[system]`` TOML table).

        Examples
        --------
        >>> SystemParams().to_dict()["tether_length_m"]
        1.0
        """
        return asdict(self)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], *, source: str = "") -> SystemParams:
        """Build parameters from a ``[system]`` table; missing keys keep the paper's defaults.

        Parameters
        ----------
        mapping : Mapping[str, Any]
            Keys as in :meth:`to_dict` (``quad_mass_kg``, ``payload_mass_kg``, ...).
        source : str, optional
            Where the table came from (a file path), used in error messages.

        Raises
        ------
        ConfigError
            For an unknown key, a value of the wrong type or outside the physical domain
            (validated by :class:`rotequil_logs.config.SystemConfig`).

        Examples
        --------
        >>> SystemParams.from_mapping({"payload_mass_kg": 1.2}).payload_mass_kg
        1.2
        >>> SystemParams.from_mapping({"quad_mass": 1.0})
        Traceback (most recent call last):
        ...
        rotequil_logs.errors.ConfigError: [system]: unknown key quad_mass (did you mean 'quad_mass_kg'?); valid keys: quad_mass_kg, payload_mass_kg, tether_length_m, rotor_radius_m, rotors, air_density_kg_m3, g_m_s2.
        """
        from ..config import SystemConfig, parse_config

        table = parse_config(SystemConfig, mapping, source=source or "[system]")
        return table.to_params()
