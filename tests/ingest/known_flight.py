"""A known flight, the same for every format: what each writer writes and each reader must give back.

All truth is canonical (ENU world, FLU body, current positive on discharge,
SI). Writers convert it into their format's conventions (NED/FRD for PX4 and
MAVLink, REP-103 for ROS, negative BatteryState current...) with the helpers
here, so the contract test checks that each reader converts it back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KnownFlight:
    """A 20 s flight sampled at 10 Hz (battery at 2 or 10 Hz, see :attr:`t_battery_s`) starting at boot time ``t0_us``."""

    t0_us: int = 5_000_000
    duration_s: float = 20.0
    rate_hz: float = 10.0
    battery_rate_hz: float = 5.0

    @property
    def t_s(self) -> np.ndarray:
        return np.arange(0.0, self.duration_s + 1e-9, 1.0 / self.rate_hz)

    @property
    def t_battery_s(self) -> np.ndarray:
        """Battery times: 10 Hz during the 12 A hover (5-15 s), 2 Hz otherwise, so the plain mean of
        the samples (~10 A) is far from the time-weighted mean (~6.4 A) a reader must preserve."""
        slow_a = np.arange(0.0, 5.0, 0.5)
        fast = np.arange(5.0, 15.0, 0.1)
        slow_b = np.arange(15.0, self.duration_s + 1e-9, 0.5)
        return np.round(np.concatenate([slow_a, fast, slow_b]), 9)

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
        """Heading counter-clockwise from east: around 60 deg (30 deg east of north), swinging
        25 deg one way and 10 deg the other, so no sign or axis error averages out."""
        return 60.0 + np.where(np.sin(0.2 * t) > 0, 25.0, 10.0) * np.sin(0.2 * t)

    def roll_deg(self, t: np.ndarray) -> np.ndarray:
        """Right wing down positive (FRD +x, the same physical axis as FLU +x): 3 deg bias plus 8 deg swing."""
        return 3.0 + 8.0 * np.sin(0.5 * t)

    def pitch_deg(self, t: np.ndarray) -> np.ndarray:
        """Nose up positive: 5 deg bias plus a 4 deg swing at another rate than roll."""
        return 5.0 + 4.0 * np.sin(0.35 * t + 0.7)

    def r_enu_flu(self, t: np.ndarray) -> np.ndarray:
        """Body (FLU) -> world (ENU) rotation matrices, (n, 3, 3), built from the angles alone.

        Heading ψ about world up, then pitch about the body's left axis (nose up
        turns the forward axis towards up: a negative rotation about FLU +y),
        then roll about the forward axis (right wing down: positive about +x).
        """
        psi = np.radians(self.yaw_enu_deg(t))
        theta = np.radians(self.pitch_deg(t))
        phi = np.radians(self.roll_deg(t))
        c, s = np.cos, np.sin
        one, zero = np.ones_like(psi), np.zeros_like(psi)
        rz = np.stack([np.stack([c(psi), -s(psi), zero], -1), np.stack([s(psi), c(psi), zero], -1),
                       np.stack([zero, zero, one], -1)], -2)  # fmt: skip
        ry = np.stack([np.stack([c(-theta), zero, s(-theta)], -1), np.stack([zero, one, zero], -1),
                       np.stack([-s(-theta), zero, c(-theta)], -1)], -2)  # fmt: skip
        rx = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, c(phi), -s(phi)], -1),
                       np.stack([zero, s(phi), c(phi)], -1)], -2)  # fmt: skip
        return np.asarray(rz @ ry @ rx)

    def q_enu_flu(self, t: np.ndarray) -> np.ndarray:
        """Attitude FLU -> ENU as (w, x, y, z) with w >= 0, from :meth:`r_enu_flu`."""
        return _quat_from_matrix(self.r_enu_flu(t))

    def tilt_deg(self, t: np.ndarray) -> np.ndarray:
        """Angle between body up and world up: arccos(cos(roll) cos(pitch))."""
        cos_tilt = np.cos(np.radians(self.roll_deg(t))) * np.cos(np.radians(self.pitch_deg(t)))
        return np.asarray(np.degrees(np.arccos(cos_tilt)))

    # helpers for writers ---------------------------------------------
    def position_ned_m(self, t: np.ndarray) -> np.ndarray:
        e, n, u = self.position_enu_m(t).T
        return np.stack([n, e, -u], axis=-1)

    def velocity_ned_m_s(self, t: np.ndarray) -> np.ndarray:
        e, n, u = self.velocity_enu_m_s(t).T
        return np.stack([n, e, -u], axis=-1)

    def q_ned_frd(self, t: np.ndarray) -> np.ndarray:
        """The same attitude as PX4/MAVLink log it (FRD body -> NED world), with w >= 0.

        Built by swapping axes of the rotation matrix (ENU -> NED swaps x and y
        and negates z; FRD -> FLU negates y and z), not from the package's frame constants.
        """
        ned_from_enu = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        flu_from_frd = np.diag([1.0, -1.0, -1.0])
        return _quat_from_matrix(ned_from_enu @ self.r_enu_flu(t) @ flu_from_frd)

    def euler_ned_frd_deg(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(roll, pitch, yaw) as ArduPilot and MAVLink ATTITUDE log them: ZYX Euler angles of
        FRD -> NED, yaw clockwise from north, in degrees."""
        return self.roll_deg(t), self.pitch_deg(t), np.mod(90.0 - self.yaw_enu_deg(t), 360.0)


def _quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z), w >= 0, of rotation matrices (..., 3, 3) (Shepperd's method)."""
    r = np.asarray(r, dtype=np.float64)
    tr = r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2]
    cands = np.stack(
        [
            np.stack([1 + tr, r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], -1),
            np.stack([r[..., 2, 1] - r[..., 1, 2], 1 + 2 * r[..., 0, 0] - tr, r[..., 0, 1] + r[..., 1, 0], r[..., 0, 2] + r[..., 2, 0]], -1),
            np.stack([r[..., 0, 2] - r[..., 2, 0], r[..., 0, 1] + r[..., 1, 0], 1 + 2 * r[..., 1, 1] - tr, r[..., 1, 2] + r[..., 2, 1]], -1),
            np.stack([r[..., 1, 0] - r[..., 0, 1], r[..., 0, 2] + r[..., 2, 0], r[..., 1, 2] + r[..., 2, 1], 1 + 2 * r[..., 2, 2] - tr], -1),
        ],
        -2,
    )  # fmt: skip
    pick = np.argmax(np.stack([tr, r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]], -1), axis=-1)
    q = np.take_along_axis(cands, pick[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.asarray(np.where(q[..., :1] < 0, -q, q))


KNOWN = KnownFlight()
