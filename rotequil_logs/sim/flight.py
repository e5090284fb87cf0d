"""One simulated flight: the closed loop, the power train, the sensors, and the truth they give.

:func:`simulate_flight` flies the mission (:mod:`~rotequil_logs.sim.mission`) with the LQR
(:mod:`~rotequil_logs.sim.control`) on the three-mass dynamics (:mod:`~rotequil_logs.sim.dynamics`),
then runs each vehicle's power train and sensors (:mod:`~rotequil_logs.sim.powertrain`) and,
optionally, a motion-capture system. The result, :class:`FlightSim`, holds per-vehicle time
series in canonical units and frames (SI, world ENU, body FLU, current positive on discharge)
on the simulation clock; exporters (:mod:`~rotequil_logs.sim.export`) turn it into log files,
and :meth:`FlightSim.truth_dict` into the ``truth.json`` that goes beside them.

Clocks
------
``t_s`` on a :class:`FlightSim` is seconds of simulation (0 = its first sample). Each vehicle's
log covers ``[log_start_s, log_end_s]`` of it and counts its own ``t_s`` from its first sample;
the autopilot's boot clock reads ``boot_time_s`` at simulation time 0. UTC at simulation time 0
is ``start_utc`` (the autopilots know UTC exactly; the motion-capture clock runs
``clock_error_s`` ahead of it).

Examples
--------
>>> sim = simulate_flight("static", 45.0, hover_s=4.0, seed=3)
>>> [p.name for p in sim.phases]
['ground', 'takeoff', 'hover', 'landing', 'ground']
>>> w = sim.window("quad1")
>>> abs(w.tension_n - 0.6 * 9.81 / (2 * 0.7071)) < 0.1
True
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .. import __version__
from ..errors import ModelDomainError
from ..frames import quat_multiply, tilt_deg
from ..model.equilibrium import equilibrium, omega_star_rad_s
from ..model.params import SystemParams
from ..vocab import FormatName
from .control import FormationController
from .dynamics import DynamicsParams, attitude_from_thrust, make_scalar_rhs, rk4_steps
from .mission import MissionPlan, Mode, Phase, check_mode
from .powertrain import (
    BatteryState,
    MotionCapture,
    VehicleHardware,
    default_vehicles,
    simulate_battery,
)

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "BETA_RANGE_DEG",
    "DEFAULT_START_UTC",
    "TRUTH_SCHEMA",
    "BatteryLog",
    "FlightSim",
    "Gusts",
    "MocapTrack",
    "VehicleTrack",
    "WindowTruth",
    "WrittenLog",
    "default_flight_name",
    "simulate_flight",
    "time_weighted_mean",
]

#: Tether angles the simulator flies (deg).
BETA_RANGE_DEG = (5.0, 75.0)
#: UTC at simulation time 0 unless given.
DEFAULT_START_UTC = datetime(2026, 3, 5, 14, 0, 0, tzinfo=UTC)
#: Identifies the layout of ``truth.json``.
TRUTH_SCHEMA = "rotequil-logs/sim-truth/1"
#: Control rate of the LQR (Hz), the paper's.
CONTROL_RATE_HZ = 50.0
#: Runge–Kutta steps per control interval.
SUBSTEPS = 6


@dataclass(frozen=True, slots=True)
class Gusts:
    """Random external forces: an Ornstein–Uhlenbeck process per body and axis.

    Attributes
    ----------
    quad_force_n : float
        Standard deviation on each vehicle, per axis (N).
    payload_force_n : float
        Standard deviation on the payload, per axis (N).
    time_constant_s : float
        Correlation time (s).
    """

    quad_force_n: float = 0.03
    payload_force_n: float = 0.015
    time_constant_s: float = 1.5


@dataclass(frozen=True, slots=True)
class WrittenLog:
    """A log file an exporter wrote, and which part of the flight it holds.

    Attributes
    ----------
    path : pathlib.Path
        The file (or bag directory).
    format : FormatName
        Format name (``ulog``, ``dataflash``, ``ros1``, ...; :mod:`rotequil_logs.vocab`).
    kind : str
        ``"vehicle"`` (one vehicle's autopilot log) or ``"mocap"`` (poses of every body).
    vehicle : str or None
        The vehicle of a vehicle log; None for motion capture.
    start_sim_s : float
        Simulation time of the log's first sample, i.e. of its ``t_s = 0`` (s).
    end_sim_s : float
        Simulation time of its last sample (s).
    clock_error_s : float
        How far the log's absolute clock runs ahead of UTC (s).
    """

    path: Path
    format: FormatName
    kind: str
    vehicle: str | None
    start_sim_s: float
    end_sim_s: float
    clock_error_s: float = 0.0


@dataclass(frozen=True)
class BatteryLog:
    """The battery as one vehicle's autopilot logs it, sampled at the sensor rate.

    Attributes
    ----------
    t_s : numpy.ndarray
        Sample times on the simulation clock (s).
    voltage_v : numpy.ndarray
        Measured voltage (V).
    current_a : numpy.ndarray
        Reported current (A), before any calibration.
    true_voltage_v, true_current_a : numpy.ndarray
        The true values at the same instants (V, A).
    discharged_mah : numpy.ndarray
        The firmware's integral of the reported current (mAh).
    remaining_frac : numpy.ndarray
        The firmware's state-of-charge estimate (0..1).
    """

    t_s: FloatArray
    voltage_v: FloatArray
    current_a: FloatArray
    true_voltage_v: FloatArray
    true_current_a: FloatArray
    discharged_mah: FloatArray
    remaining_frac: FloatArray


@dataclass(frozen=True)
class VehicleTrack:
    """Everything about one vehicle over the flight, on the simulation grid ``t_s``.

    Frames: world ENU, body FLU; quaternions scalar-first, body → world.

    Attributes
    ----------
    name : str
        Vehicle name.
    hardware : VehicleHardware
        Its power train and sensors (the calibration truth).
    t_s : numpy.ndarray
        Simulation times (s), 50 Hz.
    position_m, velocity_m_s : numpy.ndarray, shape (n, 3)
        True position (m) and velocity (m/s).
    attitude_q : numpy.ndarray, shape (n, 4)
        True attitude: body z along the thrust, body x towards the heading.
    heading_rad : numpy.ndarray
        Commanded heading of body x (rad, counter-clockwise from east): radially outward.
    est_position_m, est_velocity_m_s, est_attitude_q : numpy.ndarray
        The autopilot's estimates (truth plus white noise), what its log holds.
    thrust_n : numpy.ndarray, shape (n, 3)
        Thrust vector the rotors produce (N).
    thrust_setpoint_n : numpy.ndarray, shape (n, 3)
        Thrust vector commanded by the position controller (N).
    tension_n : numpy.ndarray
        Tension of this vehicle's tether (N).
    rotor_speed_rad_s : numpy.ndarray, shape (n, rotors)
        Rotor speeds (rad/s).
    drag_power_w, ideal_power_w, propulsion_power_w, electrical_power_w : numpy.ndarray
        Power against drag, actuator-disk power of |T|, electrical propulsion power
        ((ideal + drag) / η) and total electrical power (propulsion + idle) (W).
    battery : BatteryState
        The true battery state.
    battery_log : BatteryLog
        The battery as logged.
    armed, landed : numpy.ndarray of bool
        Arming state and the land detector's verdict (on the floor).
    log_start_s, log_end_s : float
        The span of this vehicle's log on the simulation clock (s).
    boot_time_s : float
        The autopilot's time since boot at simulation time 0 (s).
    """

    name: str
    hardware: VehicleHardware
    t_s: FloatArray
    position_m: FloatArray
    velocity_m_s: FloatArray
    attitude_q: FloatArray
    heading_rad: FloatArray
    est_position_m: FloatArray
    est_velocity_m_s: FloatArray
    est_attitude_q: FloatArray
    thrust_n: FloatArray
    thrust_setpoint_n: FloatArray
    tension_n: FloatArray
    rotor_speed_rad_s: FloatArray
    drag_power_w: FloatArray
    ideal_power_w: FloatArray
    propulsion_power_w: FloatArray
    electrical_power_w: FloatArray
    battery: BatteryState
    battery_log: BatteryLog
    armed: BoolArray
    landed: BoolArray
    log_start_s: float
    log_end_s: float
    boot_time_s: float

    def to_pandas(self) -> pd.DataFrame:
        """The simulation-grid series as a DataFrame (one column per component)."""
        import pandas as pd

        cols: dict[str, Any] = {"t_s": self.t_s}
        for name, arr, parts in (
            ("position", self.position_m, ("x_m", "y_m", "z_m")),
            ("velocity", self.velocity_m_s, ("x_m_s", "y_m_s", "z_m_s")),
            ("attitude", self.attitude_q, ("qw", "qx", "qy", "qz")),
            ("thrust", self.thrust_n, ("x_n", "y_n", "z_n")),
        ):
            for j, part in enumerate(parts):
                cols[f"{name}_{part}"] = arr[:, j]
        cols.update(
            tension_n=self.tension_n,
            propulsion_power_w=self.propulsion_power_w,
            electrical_power_w=self.electrical_power_w,
            voltage_v=self.battery.voltage_v,
            current_a=self.battery.current_a,
            armed=self.armed,
            landed=self.landed,
        )
        return pd.DataFrame(cols)


@dataclass(frozen=True)
class MocapTrack:
    """Motion-capture poses of every body.

    Attributes
    ----------
    t_s : numpy.ndarray
        Frame times on the simulation clock (s).
    stamp_utc_s : numpy.ndarray
        The mocap computer's stamp of each frame: seconds since 1970 on its own clock, which
        runs ``clock_error_s`` ahead of UTC.
    positions_m : Mapping[str, numpy.ndarray]
        Body name (``quad1``, ``quad2``, ``payload``) → positions (n, 3) in ENU (m).
    attitudes_q : Mapping[str, numpy.ndarray]
        Body name → attitudes (n, 4), body FLU → world ENU.
    clock_error_s : float
        Mocap clock minus UTC (s).
    config : MotionCapture
        The system's rates and noise.
    """

    t_s: FloatArray
    stamp_utc_s: FloatArray
    positions_m: Mapping[str, FloatArray]
    attitudes_q: Mapping[str, FloatArray]
    clock_error_s: float
    config: MotionCapture

    @property
    def bodies(self) -> tuple[str, ...]:
        """Names of the tracked bodies."""
        return tuple(self.positions_m)


@dataclass(frozen=True, slots=True)
class WindowTruth:
    """What the last stretch of hover of one vehicle really was (the paper's averaging window).

    Attributes
    ----------
    vehicle : str
        Vehicle name.
    phase : str
        ``"hover"``.
    start_s, end_s : float
        The window on the simulation clock (s).
    last_s : float
        Its length: the last ``last_s`` seconds of hover (s).
    propulsion_power_w : float
        Mean electrical propulsion power, idle power excluded (W): what a calibrated,
        idle-subtracted measurement should give.
    electrical_power_w : float
        Mean electrical power the battery delivered, V·I (W).
    idle_power_w : float
        The vehicle's idle power (W).
    ideal_power_w : float
        Mean actuator-disk power of the simulated thrust (W).
    drag_power_w : float
        Mean power against drag (W).
    model_power_w : float
        The paper's model at (β, ω_C): actuator-disk power of the analytical thrust (W).
    thrust_n, tension_n : float
        Mean thrust magnitude and tether tension (N).
    tilt_deg : float
        Mean tilt of the body z axis from vertical (deg).
    tilt_radial_deg, tilt_tangential_deg : float
        Mean thrust tilt in the radial-vertical plane (outward positive) and along the
        direction of motion (deg).
    beta_deg : float
        Mean measured tether angle from vertical (deg).
    omega_rad_s : float
        Mean measured formation rate (rad/s).
    speed_m_s : float
        Mean speed of the vehicle (m/s).
    voltage_mean_v, current_mean_a : float
        Mean true battery voltage (V) and current (A).
    """

    vehicle: str
    phase: str
    start_s: float
    end_s: float
    last_s: float
    propulsion_power_w: float
    electrical_power_w: float
    idle_power_w: float
    ideal_power_w: float
    drag_power_w: float
    model_power_w: float
    thrust_n: float
    tension_n: float
    tilt_deg: float
    tilt_radial_deg: float
    tilt_tangential_deg: float
    beta_deg: float
    omega_rad_s: float
    speed_m_s: float
    voltage_mean_v: float
    current_mean_a: float

    def as_dict(self, *, offset_s: float = 0.0) -> dict[str, Any]:
        """The window as a JSON-ready dict, times on a clock that reads ``offset_s`` less."""
        d = dataclasses.asdict(self)
        d.pop("vehicle")
        d["start_s"] = self.start_s - offset_s
        d["end_s"] = self.end_s - offset_s
        return d


def time_weighted_mean(t_s: FloatArray, values: FloatArray) -> float:
    """Trapezoid mean of ``values`` over ``t_s`` (the mean an integrating meter shows).

    Examples
    --------
    >>> import numpy as np
    >>> time_weighted_mean(np.array([0.0, 1.0, 3.0]), np.array([0.0, 2.0, 2.0]))
    1.6666666666666667
    """
    span = float(t_s[-1] - t_s[0])
    if span <= 0.0:
        return float(values[0])
    return float(np.trapezoid(values, t_s) / span)


def default_flight_name(mode: Mode, beta_deg: float) -> str:
    """``static_b45``, ``rot_b37p5``: the flight's name from mode and β.

    Examples
    --------
    >>> default_flight_name("rotating", 37.5)
    'rot_b37p5'
    """
    prefix = "rot" if mode == "rotating" else "static"
    return f"{prefix}_b{beta_deg:g}".replace(".", "p")


def _iso(dt: datetime) -> str:
    return dt.astimezone(UTC).isoformat(timespec="microseconds")


def _window_mask(t: FloatArray, start: float, end: float) -> BoolArray:
    return np.asarray((t >= start - 1e-9) & (t <= end + 1e-9))


@dataclass(frozen=True)
class FlightSim:
    """A simulated flight of the whole system.

    Attributes
    ----------
    name : str
        Flight name (``rot_b45``).
    plan : MissionPlan
        Mission timeline and reference.
    params : DynamicsParams
        The simulated physics.
    t_s : numpy.ndarray
        Simulation grid (s), 50 Hz.
    theta_rad, omega_c_rad_s : numpy.ndarray
        Orientation and rate of the control frame C (rad, rad/s).
    payload_position_m, payload_velocity_m_s : numpy.ndarray, shape (n, 3)
        The payload (ENU; m, m/s).
    vehicles : tuple of VehicleTrack
        quad1, quad2.
    mocap : MocapTrack or None
        Motion capture, when simulated.
    start_utc : datetime
        UTC at simulation time 0.
    seed : int
        The noise seed.
    max_thrust_n : float
        Thrust limit of one vehicle (N): what a normalised thrust setpoint of 1 means.
    cpu_s : float
        Processor time the simulation took (s).
    """

    name: str
    plan: MissionPlan
    params: DynamicsParams
    t_s: FloatArray
    theta_rad: FloatArray
    omega_c_rad_s: FloatArray
    payload_position_m: FloatArray
    payload_velocity_m_s: FloatArray
    vehicles: tuple[VehicleTrack, ...]
    mocap: MocapTrack | None
    start_utc: datetime
    seed: int
    max_thrust_n: float = 22.0
    cpu_s: float = 0.0
    _windows: dict[tuple[str, float], WindowTruth] = field(default_factory=dict, repr=False, compare=False)

    @property
    def mode(self) -> Mode:
        """``"static"`` or ``"rotating"``."""
        return self.plan.mode

    @property
    def beta_deg(self) -> float:
        """Reference tether angle (deg)."""
        return self.plan.beta_deg

    @property
    def omega_rad_s(self) -> float:
        """Formation rate in hover (rad/s)."""
        return self.plan.omega_rad_s

    @property
    def system(self) -> SystemParams:
        """Masses, lengths, rotors, air."""
        return self.params.system

    @property
    def phases(self) -> tuple[Phase, ...]:
        """The timeline on the simulation clock."""
        return self.plan.phases()

    @property
    def vehicle_names(self) -> tuple[str, ...]:
        """Names of the vehicles."""
        return tuple(v.name for v in self.vehicles)

    def vehicle(self, name: str) -> VehicleTrack:
        """The vehicle called ``name``."""
        for v in self.vehicles:
            if v.name == name:
                return v
        raise ModelDomainError(f"no vehicle {name!r} in this flight; it has {', '.join(self.vehicle_names)}")

    def utc_at(self, t_sim_s: float) -> datetime:
        """UTC at a simulation time."""
        return self.start_utc + timedelta(seconds=t_sim_s)

    def window(self, vehicle: str, *, last_s: float = 20.0) -> WindowTruth:
        """The truth of the last ``last_s`` seconds of hover (the whole hover if shorter) of one vehicle."""
        key = (vehicle, float(last_s))
        cached = self._windows.get(key)
        if cached is not None:
            return cached
        v = self.vehicle(vehicle)
        hover = self.plan.phase("hover")
        length = min(float(last_s), hover.duration_s)
        start, end = hover.end_s - length, hover.end_s
        t = self.t_s
        m = _window_mask(t, start, end)
        tw = t[m]

        def mean(x: FloatArray) -> float:
            return time_weighted_mean(tw, x[m])

        i = self.vehicle_names.index(vehicle)
        other = self.vehicles[1 - i].position_m if len(self.vehicles) == 2 else self.payload_position_m
        tether = v.position_m - self.payload_position_m
        horiz = np.hypot(tether[:, 0], tether[:, 1])
        beta = np.degrees(np.arctan2(horiz, tether[:, 2]))
        radial = tether.copy()
        radial[:, 2] = 0.0
        radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-12)
        tangential = np.stack([-radial[:, 1], radial[:, 0], np.zeros(t.size)], axis=1)
        tz = np.maximum(v.thrust_n[:, 2], 1e-9)
        tilt_r = np.degrees(np.arctan2(np.sum(v.thrust_n * radial, axis=1), tz))
        tilt_t = np.degrees(np.arctan2(np.sum(v.thrust_n * tangential, axis=1), tz))
        axis = v.position_m - other
        angle = np.unwrap(np.arctan2(axis[:, 1], axis[:, 0]))
        omega = np.gradient(angle, t)
        eq = equilibrium(self.beta_deg, self.omega_rad_s, params=self.system)
        model_power = float(v.hardware.powertrain.ideal_power_w(float(eq.thrust_n), self.system))
        out = WindowTruth(
            vehicle=vehicle,
            phase="hover",
            start_s=float(start),
            end_s=float(end),
            last_s=float(length),
            propulsion_power_w=mean(v.propulsion_power_w),
            electrical_power_w=mean(v.battery.voltage_v * v.battery.current_a),
            idle_power_w=float(v.hardware.powertrain.idle_power_w),
            ideal_power_w=mean(v.ideal_power_w),
            drag_power_w=mean(v.drag_power_w),
            model_power_w=model_power,
            thrust_n=mean(np.linalg.norm(v.thrust_n, axis=1)),
            tension_n=mean(v.tension_n),
            tilt_deg=mean(tilt_deg(v.attitude_q)),
            tilt_radial_deg=mean(tilt_r),
            tilt_tangential_deg=mean(tilt_t),
            beta_deg=mean(beta),
            omega_rad_s=mean(omega),
            speed_m_s=mean(np.linalg.norm(v.velocity_m_s, axis=1)),
            voltage_mean_v=mean(v.battery.voltage_v),
            current_mean_a=mean(v.battery.current_a),
        )
        self._windows[key] = out
        return out

    # ------------------------------------------------------------------ truth
    def _phases_on(self, start_sim_s: float, end_sim_s: float) -> list[dict[str, Any]]:
        span = end_sim_s - start_sim_s
        out = []
        for p in self.phases:
            a = max(p.start_s - start_sim_s, 0.0)
            b = min(p.end_s - start_sim_s, span)
            if b > a:
                out.append({"name": p.name, "start_s": round(a, 6), "end_s": round(b, 6)})
        return out

    def _battery_truth(self, v: VehicleTrack, start: float, end: float) -> dict[str, Any]:
        log = v.battery_log
        lm = _window_mask(log.t_s, start, end)
        t, volt, curr = log.t_s[lm], log.voltage_v[lm], log.current_a[lm]
        m = _window_mask(self.t_s, start, end)
        tt = self.t_s[m]
        tv, ti = v.battery.voltage_v[m], v.battery.current_a[m]
        return {
            "logged": {
                "note": "the samples as logged: measured voltage, reported (uncalibrated) current",
                "samples": int(t.size),
                "rate_hz": v.hardware.battery_rate_hz,
                "voltage_mean_v": time_weighted_mean(t, volt),
                "current_mean_a": time_weighted_mean(t, curr),
                "energy_wh": float(np.trapezoid(volt * curr, t) / 3600.0),
                "charge_ah": float(np.trapezoid(curr, t) / 3600.0),
            },
            "true": {
                "note": "the true terminal voltage and current over the same span",
                "voltage_mean_v": time_weighted_mean(tt, tv),
                "current_mean_a": time_weighted_mean(tt, ti),
                "energy_wh": float(np.trapezoid(tv * ti, tt) / 3600.0),
                "charge_ah": float(np.trapezoid(ti, tt) / 3600.0),
                "calibrated_current_mean_a": time_weighted_mean(t, v.hardware.current_sensor.true_a(curr)),
            },
            "pack": dataclasses.asdict(v.hardware.powertrain.battery),
        }

    def truth_dict(
        self,
        logs: Sequence[WrittenLog] = (),
        *,
        relative_to: Path | None = None,
        last_s: float = 20.0,
        skipped: Sequence[Mapping[str, str]] = (),
    ) -> dict[str, Any]:
        """The truth a pipeline must recover from the logs, as a JSON-ready dict.

        Phase and window times are given on each log's own clock (seconds since its first
        sample). Without ``logs``, each vehicle's nominal log span is used and no mocap entry
        is written.

        Parameters
        ----------
        logs : sequence of WrittenLog
            The files an exporter wrote for this flight.
        relative_to : pathlib.Path, optional
            Write log paths relative to this directory (where ``truth.json`` goes).
        last_s : float, optional
            Length of the averaging window at the end of hover (s); the paper's 20 s.
        skipped : sequence of mapping
            Outputs that were not written, each ``{"what": ..., "reason": ...}``.

        Returns
        -------
        dict
            ``schema``, ``flight``, ``mode``, ``beta_deg``, ``omega_rad_s``, ``tilt_deg``,
            ``equilibrium``, ``system``, ``timeline`` (simulation clock), ``vehicles`` (per
            vehicle: ``log``, ``phases`` and ``window`` on the log's clock, ``calibration``,
            ``idle_power_w``, ``battery``), ``mocap`` (when written), ``clock_offsets``,
            ``skipped``.
        """

        def rel(p: Path) -> str:
            if relative_to is None:
                return str(p)
            try:
                return p.resolve().relative_to(relative_to.resolve()).as_posix()
            except ValueError:
                return str(p)

        eq = equilibrium(self.beta_deg, self.omega_rad_s, params=self.system)
        star = float(
            omega_star_rad_s(
                self.beta_deg,
                quad_mass_kg=self.system.quad_mass_kg,
                payload_mass_kg=self.system.payload_mass_kg,
                tether_length_m=self.system.tether_length_m,
                g_m_s2=self.system.g_m_s2,
            )
        )
        by_vehicle = {lg.vehicle: lg for lg in logs if lg.kind == "vehicle"}
        vehicles: dict[str, Any] = {}
        clock_offsets: dict[str, float] = {}
        for v in self.vehicles:
            lg = by_vehicle.get(v.name)
            if logs and lg is None:
                continue
            start = v.log_start_s if lg is None else lg.start_sim_s
            end = v.log_end_s if lg is None else lg.end_sim_s
            w = self.window(v.name, last_s=last_s)
            sensor = v.hardware.current_sensor
            clock_offsets[v.name] = start
            vehicles[v.name] = {
                "log": None if lg is None else rel(lg.path),
                "format": None if lg is None else lg.format,
                "log_start_sim_s": start,
                "log_duration_s": end - start,
                "start_utc": _iso(self.utc_at(start)),
                "phases": self._phases_on(start, end),
                "window": w.as_dict(offset_s=start),
                "calibration": {
                    "slope": sensor.slope,
                    "offset_a": sensor.offset_a,
                    "noise_a": sensor.noise_a,
                    "relation": "true_current_a = slope * reported_current_a + offset_a",
                },
                "idle_power_w": v.hardware.powertrain.idle_power_w,
                "efficiency": v.hardware.powertrain.efficiency,
                "battery": self._battery_truth(v, start, end),
            }
        doc: dict[str, Any] = {
            "schema": TRUTH_SCHEMA,
            "generator": {"package": "rotequil-logs", "version": __version__, "seed": self.seed},
            "flight": self.name,
            "mode": self.mode,
            "beta_deg": self.beta_deg,
            "omega_rad_s": self.omega_rad_s,
            "omega_star_rad_s": star,
            "tilt_deg": float(eq.tilt_deg),
            "equilibrium": {
                "note": "the paper's analytical equilibrium at (beta_deg, omega_rad_s), per vehicle",
                "tension_n": float(eq.tension_n),
                "thrust_n": float(eq.thrust_n),
                "thrust_horizontal_n": float(eq.thrust_horizontal_n),
                "thrust_vertical_n": float(eq.thrust_vertical_n),
                "tilt_deg": float(eq.tilt_deg),
                "tangential_speed_m_s": float(eq.tangential_speed_m_s),
            },
            "system": self.system.to_dict(),
            "start_utc": _iso(self.start_utc),
            "timeline": [{"name": p.name, "start_s": p.start_s, "end_s": p.end_s} for p in self.phases],
            "vehicles": vehicles,
        }
        mocap_logs = [lg for lg in logs if lg.kind == "mocap"]
        if mocap_logs and self.mocap is not None:
            lg = mocap_logs[0]
            clock_offsets["mocap"] = lg.start_sim_s
            doc["mocap"] = {
                "log": rel(lg.path),
                "format": lg.format,
                "bodies": list(self.mocap.bodies),
                "log_start_sim_s": lg.start_sim_s,
                "log_duration_s": lg.end_sim_s - lg.start_sim_s,
                "rate_hz": self.mocap.config.rate_hz,
                "clock_error_s": self.mocap.clock_error_s,
                "phases": self._phases_on(lg.start_sim_s, lg.end_sim_s),
                "offset_to_vehicle_s": {
                    name: lg.start_sim_s - clock_offsets[name] for name in vehicles if name in clock_offsets
                },
            }
        doc["clock_offsets"] = {
            "convention": (
                "t_sim_s = log_t_s + offset_s for each log; so t_s in log a = t_s in log b + "
                "(offset_b - offset_a). Vehicle clocks carry exact UTC (start_utc); the mocap clock "
                "runs mocap.clock_error_s ahead of UTC."
            ),
            "offsets_s": clock_offsets,
        }
        doc["skipped"] = [dict(s) for s in skipped]
        doc["frames"] = "truth in canonical ENU world / FLU body, SI units, current positive on discharge"
        return doc


# ---------------------------------------------------------------------------- simulation
def _gust_forces(gusts: Gusts, n: int, dt: float, rng: np.random.Generator) -> FloatArray:
    """Ornstein–Uhlenbeck forces (n, 9), stationary from the first sample."""
    a = math.exp(-dt / gusts.time_constant_s)
    sigma = np.array([gusts.payload_force_n] * 3 + [gusts.quad_force_n] * 6)
    white = rng.standard_normal((n, 9)) * sigma * math.sqrt(1.0 - a * a)
    out = np.empty((n, 9))
    out[0] = rng.standard_normal(9) * sigma
    for k in range(1, n):
        out[k] = a * out[k - 1] + white[k]
    return out


def _noisy_attitude(q: FloatArray, sigma_deg: float, rng: np.random.Generator) -> FloatArray:
    half = np.radians(sigma_deg) / 2.0 * rng.standard_normal((q.shape[0], 3))
    dq = np.concatenate([np.ones((q.shape[0], 1)), half], axis=1)
    dq /= np.linalg.norm(dq, axis=1, keepdims=True)
    out = quat_multiply(q, dq)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return np.asarray(np.where(out[:, :1] < 0.0, -out, out), dtype=np.float64)


def _interp_rows(t_new: FloatArray, t: FloatArray, values: FloatArray) -> FloatArray:
    return np.stack([np.interp(t_new, t, values[:, j]) for j in range(values.shape[1])], axis=1)


def interp_positions(t_new: FloatArray, t: FloatArray, pos: FloatArray, vel: FloatArray) -> FloatArray:
    """Positions at ``t_new`` by cubic Hermite interpolation of positions and velocities."""
    from scipy.interpolate import CubicHermiteSpline

    return np.asarray(CubicHermiteSpline(t, pos, vel, axis=0)(t_new), dtype=np.float64)


def interp_quaternions(t_new: FloatArray, t: FloatArray, q: FloatArray) -> FloatArray:
    """Quaternions at ``t_new`` by normalised linear interpolation (sign-continuous)."""
    qc = q.copy()
    flips = np.sum(qc[1:] * qc[:-1], axis=1) < 0.0
    sign = np.concatenate([[1.0], np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)])
    qc *= sign[:, None]
    out = _interp_rows(t_new, t, qc)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return np.asarray(np.where(out[:, :1] < 0.0, -out, out), dtype=np.float64)


def _battery_log(
    hw: VehicleHardware,
    t: FloatArray,
    battery: BatteryState,
    start: float,
    end: float,
    rng: np.random.Generator,
) -> BatteryLog:
    tb = start + np.arange(0.0, end - start + 1e-9, 1.0 / hw.battery_rate_hz)
    tv = np.interp(tb, t, battery.voltage_v)
    ti = np.interp(tb, t, battery.current_a)
    volt = hw.voltage_sensor.measured_v(tv, rng)
    curr = hw.current_sensor.reported_a(ti, rng)
    mah = np.concatenate([[0.0], np.cumsum(0.5 * (curr[1:] + curr[:-1]) * np.diff(tb))]) / 3.6
    pack = hw.powertrain.battery
    remaining = np.clip(pack.initial_soc - mah / (1000.0 * pack.capacity_ah), 0.0, 1.0)
    return BatteryLog(tb, volt, curr, tv, ti, mah, remaining)


def _simulate_mocap(
    config: MotionCapture,
    t: FloatArray,
    bodies: Mapping[str, tuple[FloatArray, FloatArray, FloatArray]],
    start: float,
    end: float,
    utc0: datetime,
    rng: np.random.Generator,
) -> MocapTrack:
    error = float(rng.uniform(-0.8, 0.8)) if config.clock_error_s is None else float(config.clock_error_s)
    tm = start + np.arange(0.0, end - start + 1e-9, 1.0 / config.rate_hz)
    positions: dict[str, FloatArray] = {}
    attitudes: dict[str, FloatArray] = {}
    for name, (pos, vel, q) in bodies.items():
        p = interp_positions(tm, t, pos, vel)
        positions[name] = p + rng.normal(0.0, config.position_noise_m, p.shape)
        attitudes[name] = _noisy_attitude(interp_quaternions(tm, t, q), config.attitude_noise_deg, rng)
    stamps = utc0.timestamp() + tm + error
    return MocapTrack(tm, stamps, positions, attitudes, error, config)


def simulate_flight(
    mode: str,
    beta_deg: float,
    *,
    omega_rad_s: float | None = None,
    hover_s: float = 40.0,
    seed: int = 1,
    name: str | None = None,
    system: SystemParams | None = None,
    dynamics: DynamicsParams | None = None,
    vehicles: Sequence[VehicleHardware] | None = None,
    mocap: MotionCapture | None = None,
    gusts: Gusts | None = None,
    timing: Mapping[str, float] | None = None,
    start_utc: datetime | None = None,
) -> FlightSim:
    """Fly one mission of the two-vehicle system and record everything.

    Parameters
    ----------
    mode : {"static", "rotating"}
        Static formation, or rotating at ``omega_rad_s``.
    beta_deg : float
        Reference tether angle (deg), within :data:`BETA_RANGE_DEG`.
    omega_rad_s : float, optional
        Formation rate in hover (rad/s); default ω*(β) for a rotating flight (the paper's),
        0 for a static one.
    hover_s : float, optional
        Hover duration (s); the paper's 40 s by default.
    seed : int, optional
        Seed of every random part (gusts, sensor noise, log start times, mocap clock).
    name : str, optional
        Flight name; default :func:`default_flight_name`.
    system : SystemParams, optional
        Masses, tether length, rotors, air; the paper's vehicle by default. Ignored when
        ``dynamics`` is given (its ``system`` is used).
    dynamics : DynamicsParams, optional
        Tethers, drag, thrust response, floor; defaults around ``system``.
    vehicles : sequence of two VehicleHardware, optional
        Power trains and sensors; :func:`~rotequil_logs.sim.powertrain.default_vehicles` by default.
    mocap : MotionCapture, optional
        Simulate motion capture with this configuration; None for none.
    gusts : Gusts, optional
        Random external forces; ``Gusts()`` by default, ``Gusts(0, 0)`` for none.
    timing : mapping, optional
        Overrides of :class:`~rotequil_logs.sim.mission.MissionPlan` durations and geometry
        (``spinup_s``, ``hover_altitude_m``, ``heading_deg``, ...).
    start_utc : datetime, optional
        UTC at simulation time 0; :data:`DEFAULT_START_UTC` by default.

    Returns
    -------
    FlightSim

    Raises
    ------
    ModelDomainError
        For a mode, β, ω_C, duration or parameter outside the simulator's domain.
    """
    cpu0 = time.process_time()
    kind = check_mode(mode)
    lo, hi = BETA_RANGE_DEG
    if not (lo <= float(beta_deg) <= hi):
        raise ModelDomainError(
            f"the simulator flies tether angles in [{lo:g}, {hi:g}] deg (tether angle from vertical); got {beta_deg:g}"
        )
    dyn = dynamics if dynamics is not None else DynamicsParams(system=system or SystemParams())
    s = dyn.system
    if omega_rad_s is None:
        omega = (
            float(
                omega_star_rad_s(
                    beta_deg,
                    quad_mass_kg=s.quad_mass_kg,
                    payload_mass_kg=s.payload_mass_kg,
                    tether_length_m=s.tether_length_m,
                    g_m_s2=s.g_m_s2,
                )
            )
            if kind == "rotating"
            else 0.0
        )
    else:
        omega = float(omega_rad_s)
    if kind == "rotating" and not 0.0 < omega <= 6.0:
        raise ModelDomainError(f"the simulator flies formation rates in (0, 6] rad/s; got {omega:g}")
    if not hover_s >= 1.0:
        raise ModelDomainError(f"hover duration must be >= 1 s; got {hover_s:g}")
    overrides = dict(timing or {})
    try:
        plan = MissionPlan(kind, float(beta_deg), omega_rad_s=omega, hover_s=float(hover_s), **overrides)
    except TypeError as err:
        raise ModelDomainError(f"unknown mission timing key in {sorted(overrides)}: {err}") from None
    hardware = tuple(vehicles) if vehicles is not None else default_vehicles()
    if len(hardware) != 2:
        raise ModelDomainError(f"the system has two vehicles; got {len(hardware)} vehicle descriptions")
    utc0 = start_utc or DEFAULT_START_UTC
    g = gusts if gusts is not None else Gusts()

    seeds = np.random.SeedSequence(seed).spawn(5)
    rng_gust, rng_clock, rng_mocap = (np.random.default_rng(x) for x in seeds[:3])
    rng_vehicle = [np.random.default_rng(x) for x in seeds[3:5]]

    ctrl = FormationController(dyn, plan.beta_deg, omega)
    geometry = ctrl.geometry
    rhs = make_scalar_rhs(dyn)
    dt = 1.0 / CONTROL_RATE_HZ
    n = round(plan.duration_s / dt) + 1
    t = np.round(np.arange(n) * dt, 9)
    disturbance = _gust_forces(g, n, dt, rng_gust)

    # initial state: everything resting on the floor, tethers slack
    y0 = np.zeros(24)
    theta0 = math.radians(plan.heading_deg)

    def rest(mass_kg: float) -> float:  # floor penetration under the body's weight (m)
        return -mass_kg * s.g_m_s2 / dyn.ground_stiffness_n_m

    y0[0:3] = [0.0, 0.0, rest(s.payload_mass_kg)]
    for i, sign in ((1, 1.0), (2, -1.0)):
        r = sign * geometry.offsets_c_m[1, 0]
        y0[3 * i : 3 * i + 3] = [r * math.cos(theta0), r * math.sin(theta0), rest(s.quad_mass_kg)]

    states = np.empty((n, 24))
    commands = np.empty((n, 6))
    theta = np.empty(n)
    omega_c = np.empty(n)
    idle = [h.powertrain.idle_thrust_n for h in hardware]
    y = y0.tolist()
    sub_dt = dt / SUBSTEPS
    lead = dyn.thrust_time_constant_s + dt / 2.0  # the lag the feed-forward cancels
    sched = plan.schedule()
    for k in range(n):
        tk = float(t[k])
        ref = sched.reference(tk, geometry)
        arr = np.asarray(y)
        if ref.motors_on:
            ahead = sched.reference(tk + lead, geometry)
            cmd = ctrl.command_n(arr, ref, ff_ref=ahead) * sched.thrust_scale(tk)
        else:
            cmd = np.zeros((2, 3))
        if sched.armed(tk):
            for i in range(2):
                cmd[i, 2] = max(cmd[i, 2], idle[i])
        states[k] = arr
        commands[k] = cmd.ravel()
        theta[k], omega_c[k] = ref.theta_rad, ref.omega_rad_s
        if k < n - 1:
            y = rk4_steps(rhs, y, commands[k].tolist(), disturbance[k].tolist(), sub_dt, SUBSTEPS)
            if not all(math.isfinite(v) for v in y):  # pragma: no cover - a diverging configuration
                raise ModelDomainError(
                    f"the simulation diverged at t = {tk:.2f} s (β {beta_deg:g} deg, ω_C {omega:g} rad/s); "
                    "the parameters are outside what the controller can hold"
                )

    pos = states[:, 0:9].reshape(n, 3, 3)
    vel = states[:, 9:18].reshape(n, 3, 3)
    thrust = states[:, 18:24].reshape(n, 2, 3)
    setpoint = commands.reshape(n, 2, 3)
    tether = pos[:, 1:] - pos[:, :1]
    length = np.linalg.norm(tether, axis=2)
    rate = np.sum((vel[:, 1:] - vel[:, :1]) * tether, axis=2) / length
    tension = np.maximum(
        dyn.tether_stiffness_n_m * (length - s.tether_length_m) + dyn.tether_damping_n_s_m * rate, 0.0
    )
    armed = np.array([sched.armed(float(x)) for x in t])
    duration = float(t[-1])

    tracks = []
    for i, hw in enumerate(hardware):
        rng = rng_vehicle[i]
        p_i, v_i, thr_i = pos[:, i + 1], vel[:, i + 1], thrust[:, i]
        heading = theta + (0.0 if i == 0 else math.pi)
        q = attitude_from_thrust(thr_i, heading)
        on_floor = p_i[:, 2] < 0.0
        q[on_floor] = attitude_from_thrust(
            np.tile([0.0, 0.0, 1.0], (int(on_floor.sum()), 1)), heading[on_floor]
        )
        speed = np.linalg.norm(v_i, axis=1)
        drag_power = (dyn.quad_drag_linear_n_s_m + dyn.quad_drag_quadratic_kg_m * speed) * speed**2
        mag = np.linalg.norm(thr_i, axis=1)
        pt = hw.powertrain
        ideal = pt.ideal_power_w(mag, s)
        prop = pt.propulsion_power_w(mag, drag_power, s)
        elec = prop + pt.idle_power_w
        batt = simulate_battery(t, elec, pt.battery)
        rotor = np.repeat(pt.rotor_speed_rad_s(mag, s.rotors)[:, None], s.rotors, axis=1)
        # each log starts and stops on the simulation grid, at its own moment
        log_start = float(t[int(rng_clock.integers(0, int(1.5 / dt)))])
        log_end = float(t[n - 1 - int(rng_clock.integers(0, int(1.0 / dt)))])
        boot = float(rng_clock.uniform(20.0, 90.0))
        tracks.append(
            VehicleTrack(
                name=hw.name,
                hardware=hw,
                t_s=t,
                position_m=p_i.copy(),
                velocity_m_s=v_i.copy(),
                attitude_q=q,
                heading_rad=heading,
                est_position_m=p_i + rng.normal(0.0, hw.estimator_position_noise_m, p_i.shape),
                est_velocity_m_s=v_i + rng.normal(0.0, hw.estimator_velocity_noise_m_s, v_i.shape),
                est_attitude_q=_noisy_attitude(q, hw.estimator_attitude_noise_deg, rng),
                thrust_n=thr_i.copy(),
                thrust_setpoint_n=setpoint[:, i].copy(),
                tension_n=tension[:, i].copy(),
                rotor_speed_rad_s=rotor,
                drag_power_w=drag_power,
                ideal_power_w=ideal,
                propulsion_power_w=prop,
                electrical_power_w=elec,
                battery=batt,
                battery_log=_battery_log(hw, t, batt, log_start, log_end, rng),
                armed=armed,
                landed=np.asarray(p_i[:, 2] < 0.02),
                log_start_s=log_start,
                log_end_s=log_end,
                boot_time_s=boot,
            )
        )

    payload_q = attitude_from_thrust(np.tile([0.0, 0.0, 1.0], (n, 1)), theta)
    mocap_track = None
    if mocap is not None:
        bodies = {
            "quad1": (tracks[0].position_m, tracks[0].velocity_m_s, tracks[0].attitude_q),
            "quad2": (tracks[1].position_m, tracks[1].velocity_m_s, tracks[1].attitude_q),
            "payload": (pos[:, 0], vel[:, 0], payload_q),
        }
        m_start = float(rng_clock.uniform(0.0, 1.0))
        m_end = duration - float(rng_clock.uniform(0.0, 1.0))
        mocap_track = _simulate_mocap(mocap, t, bodies, m_start, m_end, utc0, rng_mocap)

    return FlightSim(
        name=name or default_flight_name(kind, float(beta_deg)),
        plan=plan,
        params=dyn,
        t_s=t,
        theta_rad=theta,
        omega_c_rad_s=omega_c,
        payload_position_m=pos[:, 0].copy(),
        payload_velocity_m_s=vel[:, 0].copy(),
        vehicles=tuple(tracks),
        mocap=mocap_track,
        start_utc=utc0,
        seed=seed,
        max_thrust_n=ctrl.max_thrust_n,
        cpu_s=time.process_time() - cpu0,
    )
