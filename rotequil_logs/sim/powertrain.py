"""Power train and sensors: from rotor thrust to the battery current the autopilot logs.

Per vehicle, on top of the dynamics (beyond the paper, which compares against the ideal power
only):

* **Propulsion power** (electrical, W): ``P_prop = (P_ad(|T|) + P_drag) / η``, where P_ad is the
  paper's actuator-disk power of the simulated thrust (:func:`~rotequil_logs.model.actuator_disk_power_w`),
  ``P_drag = −f_d · v`` the power spent against the drag the vehicle meets and η the overall
  power-train efficiency (motor, ESC, propeller figure of merit); the paper measured about 30 %
  above the model, i.e. η ≈ 0.77.
* **Idle power** ``P_idle`` (W): flight controller and ESCs with the motors stopped, always on.
  The battery delivers ``P_elec = P_prop + P_idle``.
* **Battery**: open-circuit voltage as a function of the state of charge (a LiPo curve per cell),
  an ohmic internal resistance R₀ and one polarisation branch (R₁ with time constant τ₁). The
  current that delivers P_elec solves ``P = (V_oc − v₁ − R₀ I) I``.
* **Current sensor** (power module / ESC shunt): linear error, so that
  ``true_current = slope · reported_current + offset`` (the calibration the pipeline fits), plus
  white noise.
* **Voltage sensor**: white noise.
* **Motion capture**: poses of every body with white position and attitude noise, stamped by
  its own clock, which runs ``clock_error_s`` ahead of UTC.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..errors import ModelDomainError
from ..model.params import SystemParams
from ..model.power import actuator_disk_power_w

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "BatteryParams",
    "BatteryState",
    "CurrentSensor",
    "MotionCapture",
    "Powertrain",
    "VehicleHardware",
    "VoltageSensor",
    "default_vehicles",
    "simulate_battery",
]

#: LiPo open-circuit voltage per cell (V) against state of charge (0..1), a typical curve.
_SOC = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
_OCV_CELL_V = np.array([3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.97, 4.06, 4.18])


@dataclass(frozen=True, slots=True)
class BatteryParams:
    """A LiPo pack.

    Attributes
    ----------
    cells : int
        Cells in series.
    capacity_ah : float
        Capacity (Ah).
    internal_resistance_ohm : float
        Ohmic resistance R₀ of the pack and its leads (Ω).
    polarization_resistance_ohm : float
        R₁ of the polarisation branch (Ω).
    polarization_time_constant_s : float
        τ₁ of the polarisation branch (s).
    initial_soc : float
        State of charge at the start of the simulation (0..1).

    Examples
    --------
    >>> round(float(BatteryParams().open_circuit_voltage_v(1.0)), 2)
    16.72
    """

    cells: int = 4
    capacity_ah: float = 2.2
    internal_resistance_ohm: float = 0.032
    polarization_resistance_ohm: float = 0.012
    polarization_time_constant_s: float = 25.0
    initial_soc: float = 0.95

    def open_circuit_voltage_v(self, soc: npt.ArrayLike) -> FloatArray:
        """Open-circuit voltage of the pack (V) at state of charge ``soc`` (clipped to 0..1)."""
        return np.asarray(self.cells * np.interp(np.clip(soc, 0.0, 1.0), _SOC, _OCV_CELL_V), dtype=np.float64)


@dataclass(frozen=True, slots=True)
class BatteryState:
    """The battery's true state on the simulation grid.

    Attributes
    ----------
    voltage_v : numpy.ndarray
        Terminal voltage (V).
    current_a : numpy.ndarray
        Current, positive on discharge (A).
    soc_frac : numpy.ndarray
        State of charge (0..1).
    open_circuit_voltage_v : numpy.ndarray
        V_oc at that state of charge (V).
    charge_ah : numpy.ndarray
        Charge drawn since the start (Ah).
    """

    voltage_v: FloatArray
    current_a: FloatArray
    soc_frac: FloatArray
    open_circuit_voltage_v: FloatArray
    charge_ah: FloatArray


def simulate_battery(t_s: FloatArray, power_w: FloatArray, battery: BatteryParams) -> BatteryState:
    """Voltage and current of a battery delivering the electrical power ``power_w``.

    Stepped on the grid ``t_s`` (a zero-order hold of the power over each interval).

    Parameters
    ----------
    t_s : numpy.ndarray
        Increasing times (s).
    power_w : numpy.ndarray
        Electrical power drawn at each time (W), >= 0.
    battery : BatteryParams
        The pack.

    Returns
    -------
    BatteryState

    Raises
    ------
    ModelDomainError
        If the pack cannot deliver the power (the quadratic has no real root) or runs empty.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 10.0, 0.02)
    >>> s = simulate_battery(t, np.full(t.size, 80.0), BatteryParams())
    >>> bool(np.allclose(s.voltage_v * s.current_a, 80.0))
    True
    """
    n = t_s.size
    volt = np.empty(n)
    curr = np.empty(n)
    soc = np.empty(n)
    ocv = np.empty(n)
    charge = np.empty(n)
    q_ah = 0.0
    v1 = 0.0
    r0, r1, tau = (
        battery.internal_resistance_ohm,
        battery.polarization_resistance_ohm,
        battery.polarization_time_constant_s,
    )
    dt = np.diff(t_s, append=t_s[-1] if n else 0.0)
    for k in range(n):
        s = battery.initial_soc - q_ah / battery.capacity_ah
        if s <= 0.0:
            raise ModelDomainError(f"the battery ran empty at t = {t_s[k]:.1f} s; use a larger capacity_ah")
        e = float(battery.open_circuit_voltage_v(s)) - v1
        disc = e * e - 4.0 * r0 * float(power_w[k])
        if disc < 0.0:
            raise ModelDomainError(
                f"the battery cannot deliver {power_w[k]:.0f} W at t = {t_s[k]:.1f} s "
                f"(V_oc {e + v1:.2f} V, R₀ {r0:g} Ω)"
            )
        i = (e - np.sqrt(disc)) / (2.0 * r0)
        volt[k], curr[k], soc[k], ocv[k], charge[k] = e - r0 * i, i, s, e + v1, q_ah
        q_ah += i * dt[k] / 3600.0
        v1 += (i * r1 - v1) * (1.0 - np.exp(-dt[k] / tau))
    return BatteryState(volt, curr, soc, ocv, charge)


@dataclass(frozen=True, slots=True)
class CurrentSensor:
    """The autopilot's battery-current sensor.

    ``true_current = slope · reported_current + offset_a``, so the sensor reports
    ``(true − offset_a) / slope`` plus white noise of ``noise_a``.

    Attributes
    ----------
    slope : float
        Calibration slope (dimensionless), > 0.
    offset_a : float
        Calibration offset (A).
    noise_a : float
        Standard deviation of the reporting noise (A).

    Examples
    --------
    >>> import numpy as np
    >>> s = CurrentSensor(slope=1.05, offset_a=-0.2, noise_a=0.0)
    >>> reported = s.reported_a(np.array([5.0]), np.random.default_rng(0))
    >>> round(float(s.true_a(reported)[0]), 12)
    5.0
    """

    slope: float = 1.0
    offset_a: float = 0.0
    noise_a: float = 0.05

    def __post_init__(self) -> None:
        if not self.slope > 0.0:
            raise ModelDomainError(f"current sensor slope must be > 0; got {self.slope:g}")

    def reported_a(self, true_current_a: FloatArray, rng: np.random.Generator) -> FloatArray:
        """What the sensor reports for the true current (A)."""
        clean = (np.asarray(true_current_a, dtype=np.float64) - self.offset_a) / self.slope
        return np.asarray(clean + rng.normal(0.0, self.noise_a, clean.shape), dtype=np.float64)

    def true_a(self, reported_current_a: FloatArray) -> FloatArray:
        """The calibration applied: true current from a reported one (A)."""
        return np.asarray(self.slope * np.asarray(reported_current_a) + self.offset_a, dtype=np.float64)


@dataclass(frozen=True, slots=True)
class VoltageSensor:
    """The autopilot's battery-voltage sensor: white noise of ``noise_v`` (V)."""

    noise_v: float = 0.01

    def measured_v(self, true_voltage_v: FloatArray, rng: np.random.Generator) -> FloatArray:
        """What the sensor reports (V)."""
        v = np.asarray(true_voltage_v, dtype=np.float64)
        return np.asarray(v + rng.normal(0.0, self.noise_v, v.shape), dtype=np.float64)


@dataclass(frozen=True, slots=True)
class Powertrain:
    """Propulsion, idle power and battery of one vehicle.

    Attributes
    ----------
    efficiency : float
        Overall power-train efficiency η (0..1]: ideal power / electrical propulsion power.
    idle_power_w : float
        Power of flight controller and ESCs with the motors stopped (W).
    idle_thrust_n : float
        Thrust of the rotors idling while armed on the ground (N).
    rotor_thrust_coeff_n_s2 : float
        k_f in T_rotor = k_f Ω² (N s²/rad²), for the rotor speeds the ESCs report.
    battery : BatteryParams
        The pack.
    """

    efficiency: float = 0.77
    idle_power_w: float = 6.0
    idle_thrust_n: float = 0.3
    rotor_thrust_coeff_n_s2: float = 6.0e-6
    battery: BatteryParams = field(default_factory=BatteryParams)

    def __post_init__(self) -> None:
        if not 0.0 < self.efficiency <= 1.0:
            raise ModelDomainError(f"efficiency must be in (0, 1]; got {self.efficiency:g}")
        if self.idle_power_w < 0.0:
            raise ModelDomainError(f"idle_power_w must be >= 0 W; got {self.idle_power_w:g}")

    def ideal_power_w(self, thrust_n: npt.ArrayLike, system: SystemParams) -> FloatArray:
        """The paper's actuator-disk power of the thrust magnitude (W)."""
        return actuator_disk_power_w(
            np.maximum(np.asarray(thrust_n, dtype=np.float64), 0.0),
            rotor_radius_m=system.rotor_radius_m,
            rotors=system.rotors,
            air_density_kg_m3=system.air_density_kg_m3,
        )

    def propulsion_power_w(
        self, thrust_n: npt.ArrayLike, drag_power_w: npt.ArrayLike, system: SystemParams
    ) -> FloatArray:
        """Electrical propulsion power (W): (P_ad(|T|) + P_drag) / η, idle power not included.

        Examples
        --------
        >>> round(float(Powertrain(efficiency=0.77).propulsion_power_w(9.81, 0.0, SystemParams())), 2)
        71.92
        """
        drag = np.maximum(np.asarray(drag_power_w, dtype=np.float64), 0.0)
        return np.asarray((self.ideal_power_w(thrust_n, system) + drag) / self.efficiency, dtype=np.float64)

    def rotor_speed_rad_s(self, thrust_n: npt.ArrayLike, rotors: int) -> FloatArray:
        """Rotor speed (rad/s) when the thrust is shared equally by the rotors."""
        t = np.maximum(np.asarray(thrust_n, dtype=np.float64), 0.0)
        return np.asarray(np.sqrt(t / (rotors * self.rotor_thrust_coeff_n_s2)), dtype=np.float64)


@dataclass(frozen=True, slots=True)
class VehicleHardware:
    """Everything specific to one vehicle: its power train and its sensors.

    Attributes
    ----------
    name : str
        Vehicle name (``quad1``); also its ``sys_uuid`` in a PX4 log.
    powertrain : Powertrain
        Propulsion, idle power, battery.
    current_sensor : CurrentSensor
        Battery-current sensor (its slope and offset are the calibration truth).
    voltage_sensor : VoltageSensor
        Battery-voltage sensor.
    battery_rate_hz : float
        Rate at which the autopilot logs the battery (Hz).
    estimator_position_noise_m : float
        White noise of the autopilot's position estimate (m).
    estimator_velocity_noise_m_s : float
        White noise of its velocity estimate (m/s).
    estimator_attitude_noise_deg : float
        White noise of its attitude estimate, per axis (deg).
    """

    name: str
    powertrain: Powertrain = field(default_factory=Powertrain)
    current_sensor: CurrentSensor = field(default_factory=CurrentSensor)
    voltage_sensor: VoltageSensor = field(default_factory=VoltageSensor)
    battery_rate_hz: float = 10.0
    estimator_position_noise_m: float = 0.002
    estimator_velocity_noise_m_s: float = 0.01
    estimator_attitude_noise_deg: float = 0.15


def default_vehicles() -> tuple[VehicleHardware, VehicleHardware]:
    """The two simulated vehicles, each with its own sensor errors, idle power and efficiency.

    Examples
    --------
    >>> q1, q2 = default_vehicles()
    >>> q1.name, q2.name, q1.current_sensor.slope != q2.current_sensor.slope
    ('quad1', 'quad2', True)
    """
    return (
        VehicleHardware(
            "quad1",
            powertrain=Powertrain(efficiency=0.77, idle_power_w=6.3, battery=BatteryParams(initial_soc=0.97)),
            current_sensor=CurrentSensor(slope=0.94, offset_a=-0.25, noise_a=0.05),
        ),
        VehicleHardware(
            "quad2",
            powertrain=Powertrain(efficiency=0.76, idle_power_w=5.6, battery=BatteryParams(initial_soc=0.94)),
            current_sensor=CurrentSensor(slope=1.07, offset_a=0.12, noise_a=0.05),
        ),
    )


@dataclass(frozen=True, slots=True)
class MotionCapture:
    """A motion-capture system tracking both vehicles and the payload.

    Attributes
    ----------
    rate_hz : float
        Frame rate (Hz).
    position_noise_m : float
        White noise per position component (m).
    attitude_noise_deg : float
        White noise of the attitude, per axis (deg).
    clock_error_s : float or None
        How far the mocap computer's clock runs ahead of UTC (s); None draws it from the seed
        (uniform in ±0.8 s).
    """

    rate_hz: float = 100.0
    position_noise_m: float = 0.0005
    attitude_noise_deg: float = 0.3
    clock_error_s: float | None = None
