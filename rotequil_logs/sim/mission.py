"""The mission: take-off in the static formation, spin-up, hover, spin-down, landing.

The paper's protocol (Section "Experiments"): a static flight is take-off, hover, landing; a
rotating flight is take-off (static), spin-up, hover, spin-down, landing. Here each is a
smooth reference for the formation's centre x_C (the payload's desired position), the
orientation θ and rate ω_C of the control frame C, and the share λ of the payload the tethers
carry in the feed-forward. The phase timeline, with the names segmentation uses (:data:`rotequil_logs.vocab.PHASE_NAMES`)::

    ground   motors stopped (armed, idling, for the last ``arm_lead_s`` of it)
    takeoff  climb: the vehicles rise from the floor until the tethers are taut (payload on
             the floor); pretension: λ goes 0 → 1; lift: the formation lifts the payload to
             ``hover_altitude_m``
    spinup   ω_C rises 0 → ω_C,hover (smoothstep, so ω̇ is continuous)   [rotating only]
    hover    constant β and ω_C for ``hover_s``
    spindown ω_C falls back to 0                                           [rotating only]
    landing  the reverse of take-off, then the vehicles sit on the floor while the thrust
             winds down (``touchdown_s``); ends when the motors stop
    ground   motors idling until disarmed, then stopped

Times are seconds from the start of the simulation (t = 0 is the first sample of the
simulation, not of any log; see :mod:`rotequil_logs.sim.flight` for each log's own clock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ModelDomainError
from ..results import Phase
from ..vocab import PHASE_NAMES, FlightMode, PhaseName, check_mode
from .control import FormationGeometry, Reference

__all__ = [
    "PHASE_NAMES",
    "MissionPlan",
    "Mode",
    "Phase",
    "Schedule",
    "check_mode",
]

#: A static flight (ω_C = 0 throughout) or a rotating one (:data:`rotequil_logs.vocab.FlightMode`).
Mode = FlightMode


def _smooth3(x: float) -> tuple[float, float, float]:
    """Cubic smoothstep on [0, 1]: value, first and second derivative in x."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0
    return 3 * x * x - 2 * x**3, 6 * x - 6 * x * x, 6 - 12 * x


def _smooth5(x: float) -> tuple[float, float, float]:
    """Quintic smoothstep on [0, 1] (zero velocity and acceleration at both ends)."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0
    return (
        10 * x**3 - 15 * x**4 + 6 * x**5,
        30 * x**2 - 60 * x**3 + 30 * x**4,
        60 * x - 180 * x**2 + 120 * x**3,
    )


@dataclass(frozen=True, slots=True)
class MissionPlan:
    """Timeline and reference trajectory of one flight.

    Attributes
    ----------
    mode : {"static", "rotating"}
        Static flights have no spin-up or spin-down.
    beta_deg : float
        Reference tether angle (deg).
    omega_rad_s : float
        Formation rate in hover (rad/s); must be 0 for a static flight.
    hover_s : float
        Hover duration (s); the paper's is 40 s.
    ground_before_s : float
        Time on the ground before take-off (s).
    arm_lead_s : float
        The vehicles arm (motors idling) this long before take-off (s).
    climb_s, pretension_s, lift_s : float
        The three stages of take-off (and, reversed, of landing) (s).
    spinup_s, spindown_s : float
        Ramps of ω_C (s).
    touchdown_s : float
        After landing, the thrust winds down on the floor for this long (s).
    disarm_lag_s : float
        The vehicles disarm this long after the motors stop (s).
    ground_after_s : float
        Time on the ground after landing (s).
    hover_altitude_m : float
        Payload height above the floor in hover (m).
    heading_deg : float
        Initial orientation θ₀ of the formation axis (quad2 → quad1), counter-clockwise from east (deg).
    """

    mode: Mode
    beta_deg: float
    omega_rad_s: float = 0.0
    hover_s: float = 40.0
    ground_before_s: float = 4.0
    arm_lead_s: float = 2.0
    climb_s: float = 3.0
    pretension_s: float = 1.0
    lift_s: float = 3.0
    spinup_s: float = 8.0
    spindown_s: float = 8.0
    touchdown_s: float = 1.0
    disarm_lag_s: float = 1.0
    ground_after_s: float = 3.0
    hover_altitude_m: float = 1.0
    heading_deg: float = 20.0

    def __post_init__(self) -> None:
        check_mode(self.mode)
        if self.mode == "static" and self.omega_rad_s != 0.0:
            raise ModelDomainError(f"a static flight has ω_C = 0; got omega_rad_s = {self.omega_rad_s:g}")
        if self.mode == "rotating" and not self.omega_rad_s > 0.0:
            raise ModelDomainError(f"a rotating flight needs ω_C > 0 rad/s; got {self.omega_rad_s:g}")
        for name in ("hover_s", "climb_s", "pretension_s", "lift_s", "spinup_s", "spindown_s", "touchdown_s"):
            if not getattr(self, name) > 0.0:
                raise ModelDomainError(f"{name} must be > 0 s; got {getattr(self, name):g}")
        if not self.ground_before_s >= self.arm_lead_s > 0.0:
            raise ModelDomainError(
                f"arm_lead_s must be in (0, ground_before_s = {self.ground_before_s:g}] s; got {self.arm_lead_s:g}"
            )
        if not self.ground_after_s > self.disarm_lag_s >= 0.0:
            raise ModelDomainError(
                f"disarm_lag_s must be in [0, ground_after_s = {self.ground_after_s:g}) s; got {self.disarm_lag_s:g}"
            )

    # ---------------------------------------------------------------- timeline
    @property
    def rotating(self) -> bool:
        """True for a rotating flight."""
        return self.mode == "rotating"

    @property
    def takeoff_s(self) -> float:
        """Duration of the take-off phase (s)."""
        return self.climb_s + self.pretension_s + self.lift_s

    @property
    def landing_s(self) -> float:
        """Duration of the landing phase (s)."""
        return self.lift_s + self.pretension_s + self.climb_s + self.touchdown_s

    def phases(self) -> tuple[Phase, ...]:
        """The phases, tiling [0, duration_s] without gaps.

        Examples
        --------
        >>> [p.name for p in MissionPlan("static", 45.0, hover_s=10.0).phases()]
        ['ground', 'takeoff', 'hover', 'landing', 'ground']
        """
        # airborne phases in the vocabulary's order; a static flight neither spins up nor down
        lengths: dict[PhaseName, float] = {
            "takeoff": self.takeoff_s,
            "spinup": self.spinup_s,
            "hover": self.hover_s,
            "spindown": self.spindown_s,
            "landing": self.landing_s,
        }
        if not self.rotating:
            del lengths["spinup"], lengths["spindown"]
        names = [p for p in PHASE_NAMES if p in lengths]
        out = [Phase("ground", 0.0, self.ground_before_s)]
        t = self.ground_before_s
        for name in names:
            out.append(Phase(name, t, t + lengths[name]))
            t += lengths[name]
        out.append(Phase("ground", t, t + self.ground_after_s))
        return tuple(out)

    def phase(self, name: str) -> Phase:
        """The first phase called ``name``.

        Raises
        ------
        ModelDomainError
            If the flight has no such phase (a static flight has no spin-up).
        """
        for p in self.phases():
            if p.name == name:
                return p
        raise ModelDomainError(f"a {self.mode} flight has no {name!r} phase")

    @property
    def duration_s(self) -> float:
        """Total simulated time (s)."""
        return self.phases()[-1].end_s

    @property
    def takeoff_start_s(self) -> float:
        """When the motors spin up for take-off (s)."""
        return self.ground_before_s

    @property
    def motors_stop_s(self) -> float:
        """When the motors stop after landing (s)."""
        return self.phases()[-1].start_s

    def schedule(self) -> Schedule:
        """The timeline's instants, precomputed, with the reference as a function of time."""
        return Schedule(self)

    def armed(self, t_s: float) -> bool:
        """True while the vehicles are armed."""
        return self.schedule().armed(t_s)

    def rotation(self, t_s: float) -> tuple[float, float, float]:
        """θ (rad), ω_C (rad/s) and dω_C/dt (rad/s²) of the control frame at ``t_s``.

        Examples
        --------
        >>> plan = MissionPlan("rotating", 60.0, omega_rad_s=2.9, hover_s=10.0)
        >>> round(plan.rotation(plan.phase("hover").start_s + 1.0)[1], 6)
        2.9
        """
        return self.schedule().rotation(t_s)

    def thrust_scale(self, t_s: float) -> float:
        """Factor on the thrust command: winds from 1 to 0 over the touchdown, else 1."""
        return self.schedule().thrust_scale(t_s)

    def reference(self, t_s: float, geometry: FormationGeometry) -> Reference:
        """The reference of every body at ``t_s`` for the formation ``geometry``.

        Examples
        --------
        In hover the payload's reference is at the hover altitude and the vehicles at ℓ' cos β above it:

        >>> from rotequil_logs.sim.control import formation_geometry
        >>> from rotequil_logs.sim.dynamics import DynamicsParams
        >>> g = formation_geometry(DynamicsParams(), 60.0)
        >>> plan = MissionPlan("static", 60.0, hover_s=10.0)
        >>> ref = plan.reference(plan.phase("hover").start_s + 1.0, g)
        >>> [round(float(z), 4) for z in ref.position_m[:, 2]]
        [1.0, 1.501, 1.501]
        """
        return self.schedule().reference(t_s, geometry)


class Schedule:
    """A :class:`MissionPlan` with its instants precomputed, for evaluating it at every control step.

    Parameters
    ----------
    plan : MissionPlan
        The mission.
    """

    def __init__(self, plan: MissionPlan) -> None:
        self.plan = plan
        phases = plan.phases()
        start = {p.name: p.start_s for p in reversed(phases)}
        self.t_takeoff = plan.ground_before_s
        self.t_pretension = self.t_takeoff + plan.climb_s
        self.t_lift = self.t_pretension + plan.pretension_s
        self.t_land = start["landing"]
        self.t_land_pretension = self.t_land + plan.lift_s
        self.t_land_climb = self.t_land_pretension + plan.pretension_s
        self.t_touchdown = self.t_land_climb + plan.climb_s
        self.t_stop = self.t_touchdown + plan.touchdown_s
        self.t_arm = plan.ground_before_s - plan.arm_lead_s
        self.t_disarm = self.t_stop + plan.disarm_lag_s
        self.theta0 = math.radians(plan.heading_deg)
        if plan.rotating:
            self.t_up = start["spinup"]
            self.t_hover = self.t_up + plan.spinup_s
            self.t_down = self.t_hover + plan.hover_s
            self.t_still = self.t_down + plan.spindown_s

    def armed(self, t_s: float) -> bool:
        """True while the vehicles are armed."""
        return self.t_arm <= t_s < self.t_disarm

    def thrust_scale(self, t_s: float) -> float:
        """Factor on the thrust command: winds from 1 to 0 over the touchdown, else 1."""
        if t_s < self.t_touchdown:
            return 1.0
        return max(0.0, 1.0 - (t_s - self.t_touchdown) / self.plan.touchdown_s)

    def rotation(self, t_s: float) -> tuple[float, float, float]:
        """θ (rad), ω_C (rad/s) and dω_C/dt (rad/s²) at ``t_s``."""
        p = self.plan
        theta0 = self.theta0
        if not p.rotating or t_s <= self.t_up:
            return theta0, 0.0, 0.0
        w = p.omega_rad_s
        up_angle = w * p.spinup_s * 0.5  # a smoothstep ramp covers half of w T
        if t_s < self.t_hover:
            x = (t_s - self.t_up) / p.spinup_s
            s, ds, _ = _smooth3(x)
            return theta0 + w * p.spinup_s * (x**3 - x**4 / 2), w * s, w * ds / p.spinup_s
        if t_s < self.t_down:
            return theta0 + up_angle + w * (t_s - self.t_hover), w, 0.0
        hover_angle = up_angle + w * p.hover_s
        if t_s < self.t_still:
            x = (t_s - self.t_down) / p.spindown_s
            s, ds, _ = _smooth3(x)
            angle = w * p.spindown_s * (x - x**3 + x**4 / 2)
            return theta0 + hover_angle + angle, w * (1.0 - s), -w * ds / p.spindown_s
        return theta0 + hover_angle + w * p.spindown_s * 0.5, 0.0, 0.0

    def vertical(self, t_s: float, geometry: FormationGeometry) -> tuple[float, float, float, float, bool]:
        """z_C (m), its rate (m/s) and acceleration (m/s²), λ, and whether the motors fly, at ``t_s``."""
        p = self.plan
        z_floor = -float(geometry.offsets_c_m[1, 2])  # z_C with the vehicles at the floor
        h = p.hover_altitude_m

        def ramp(start: float, length: float, a: float, b: float) -> tuple[float, float, float]:
            s, ds, dds = _smooth5((t_s - start) / length)
            return a + (b - a) * s, (b - a) * ds / length, (b - a) * dds / length**2

        if t_s < self.t_takeoff:
            return z_floor, 0.0, 0.0, 0.0, False
        if t_s < self.t_pretension:
            return (*ramp(self.t_takeoff, p.climb_s, z_floor, 0.0), 0.0, True)
        if t_s < self.t_lift:
            return 0.0, 0.0, 0.0, _smooth3((t_s - self.t_pretension) / p.pretension_s)[0], True
        if t_s < self.t_land:
            return (*ramp(self.t_lift, p.lift_s, 0.0, h), 1.0, True)
        if t_s < self.t_land_pretension:
            return (*ramp(self.t_land, p.lift_s, h, 0.0), 1.0, True)
        if t_s < self.t_land_climb:
            return 0.0, 0.0, 0.0, 1.0 - _smooth3((t_s - self.t_land_pretension) / p.pretension_s)[0], True
        if t_s < self.t_touchdown:
            return (*ramp(self.t_land_climb, p.climb_s, 0.0, z_floor - 0.03), 0.0, True)
        if t_s < self.t_stop:
            return z_floor - 0.03, 0.0, 0.0, 0.0, True
        return z_floor, 0.0, 0.0, 0.0, False

    def reference(self, t_s: float, geometry: FormationGeometry) -> Reference:
        """The reference of every body at ``t_s`` (see :meth:`MissionPlan.reference`)."""
        theta, omega, domega = self.rotation(t_s)
        z, vz, az, load, motors = self.vertical(t_s, geometry)
        c, s = math.cos(theta), math.sin(theta)
        pos = np.empty((3, 3))
        vel = np.zeros((3, 3))
        acc = np.zeros((3, 3))
        if z >= 0.0:
            pos[0] = (0.0, 0.0, z)
            vel[0, 2], acc[0, 2] = vz, az
        else:  # the payload rests on the floor while the vehicles climb to it
            pos[0] = (0.0, 0.0, 0.0)
        off = geometry.offsets_c_m
        for i in (1, 2):
            ox, oy, oz = off[i]
            rx, ry = c * ox - s * oy, s * ox + c * oy
            pos[i] = (rx, ry, z + oz)
            # ω × r, dω/dt × r and ω × (ω × r) for rotation about z
            vel[i] = (-omega * ry, omega * rx, vz)
            acc[i] = (-domega * ry - omega**2 * rx, domega * rx - omega**2 * ry, az)
        return Reference(
            position_m=pos,
            velocity_m_s=vel,
            accel_m_s2=acc,
            theta_rad=theta,
            omega_rad_s=omega,
            load=load,
            motors_on=motors,
        )
