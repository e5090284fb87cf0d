"""A known flight, the same for every format: what each writer writes and each reader must give back.

All truth is canonical (ENU world, FLU body, current positive on discharge,
SI). Writers convert it into their format's conventions (NED/FRD for PX4 and
MAVLink, REP-103 for ROS, negative BatteryState current...) with the helpers
here, so the contract test checks that each reader converts it back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotequil_logs.frames import Q_FLU_TO_FRD, Q_NED_TO_ENU, quat_multiply


@dataclass(frozen=True)
class KnownFlight:
    """A 20 s flight sampled at 10 Hz (battery 5 Hz) starting at boot time ``t0_us``."""

    t0_us: int = 5_000_000
    duration_s: float = 20.0
    rate_hz: float = 10.0
    battery_rate_hz: float = 5.0

    @property
    def t_s(self) -> np.ndarray:
        return np.arange(0.0, self.duration_s + 1e-9, 1.0 / self.rate_hz)

    @property
    def t_battery_s(self) -> np.ndarray:
        return np.arange(0.0, self.duration_s + 1e-9, 1.0 / self.battery_rate_hz)

    # battery -----------------------------------------------------------
    def voltage_v(self, t: np.ndarray) -> np.ndarray:
        return 16.4 - 0.02 * t

    def current_a(self, t: np.ndarray) -> np.ndarray:
        """Positive (discharging): idle 0.5 A, then 12 A hover from 5 s to 15 s."""
        return np.where((t >= 5.0) & (t < 15.0), 12.0, 0.5)

    # motion (ENU) ------------------------------------------------------
    def position_enu_m(self, t: np.ndarray) -> np.ndarray:
        """East drifts 0.1 m/s, north oscillates, climbs to 2 m."""
        east = 0.1 * t
        north = 0.5 * np.sin(0.3 * t)
        up = np.clip(t - 3.0, 0.0, 2.0)
        return np.stack([east, north, up], axis=-1)

    def velocity_enu_m_s(self, t: np.ndarray) -> np.ndarray:
        ve = np.full_like(t, 0.1)
        vn = 0.15 * np.cos(0.3 * t)
        vu = np.where((t > 3.0) & (t < 5.0), 1.0, 0.0)
        return np.stack([ve, vn, vu], axis=-1)

    def yaw_enu_deg(self, t: np.ndarray) -> np.ndarray:
        """Heading counter-clockwise from east: 60 deg (i.e. 30 deg east of north)."""
        return np.full_like(t, 60.0)

    def roll_deg(self, t: np.ndarray) -> np.ndarray:
        """Right-wing-down roll about body x (FRD convention), so the FLU tilt is its magnitude."""
        return 8.0 * np.sin(0.5 * t)

    def q_enu_flu(self, t: np.ndarray) -> np.ndarray:
        """Attitude FLU->ENU: yaw about z then roll about body x (FLU roll = -FRD roll is not used:
        both rotate about x by the same physical angle)."""
        yaw = np.radians(self.yaw_enu_deg(t))
        roll = np.radians(self.roll_deg(t))
        qz = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=-1)
        qx = np.stack([np.cos(roll / 2), np.sin(roll / 2), 0 * roll, 0 * roll], axis=-1)
        return quat_multiply(qz, qx)

    def tilt_deg(self, t: np.ndarray) -> np.ndarray:
        return np.asarray(np.abs(self.roll_deg(t)))

    # helpers for writers ---------------------------------------------
    def position_ned_m(self, t: np.ndarray) -> np.ndarray:
        e, n, u = self.position_enu_m(t).T
        return np.stack([n, e, -u], axis=-1)

    def velocity_ned_m_s(self, t: np.ndarray) -> np.ndarray:
        e, n, u = self.velocity_enu_m_s(t).T
        return np.stack([n, e, -u], axis=-1)

    def q_ned_frd(self, t: np.ndarray) -> np.ndarray:
        """The same attitude as PX4/MAVLink log it (FRD body -> NED world)."""
        q_enu_ned = np.array([0.0, -Q_NED_TO_ENU[1], -Q_NED_TO_ENU[2], 0.0])  # inverse
        q_frd_flu = np.array([0.0, -Q_FLU_TO_FRD[1], 0.0, 0.0])
        q = quat_multiply(quat_multiply(q_enu_ned, self.q_enu_flu(t)), q_frd_flu)
        return np.where(q[..., :1] < 0, -q, q)


KNOWN = KnownFlight()
