"""Frame conversions, done once at ingest: NED/FRD (PX4, MAVLink) to ENU/FLU.

Quaternions are scalar-first ``(w, x, y, z)`` arrays of shape ``(..., 4)``
and rotate body vectors into the world frame (Hamilton convention).

Examples
--------
A PX4 vehicle level and facing north (identity in NED/FRD) faces +y (north)
in ENU, i.e. a yaw of +90 degrees:

>>> import numpy as np
>>> q = ned_frd_to_enu_flu(np.array([1.0, 0.0, 0.0, 0.0]))
>>> np.round(rotate(q, np.array([1.0, 0.0, 0.0])), 12) + 0.0
array([0., 1., 0.])
>>> float(tilt_deg(q))
0.0
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = [
    "euler_zyx_to_quat",
    "ned_frd_to_enu_flu",
    "ned_to_enu",
    "quat_multiply",
    "rotate",
    "tilt_deg",
    "yaw_deg",
]

_S = float(np.sqrt(0.5))
#: Rotation taking NED coordinates to ENU (180 deg about (1, 1, 0)/sqrt 2).
Q_NED_TO_ENU = np.array([0.0, _S, _S, 0.0])
#: Rotation taking FLU body coordinates to FRD (180 deg about x).
Q_FLU_TO_FRD = np.array([0.0, 1.0, 0.0, 0.0])


def quat_multiply(a: npt.ArrayLike, b: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Hamilton product ``a ⊗ b`` of scalar-first quaternions, broadcasting over leading axes."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def ned_frd_to_enu_flu(q_ned_frd: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Convert attitude quaternions FRD→NED (PX4, MAVLink) into FLU→ENU (ROS REP-103).

    Parameters
    ----------
    q_ned_frd : array_like, shape (..., 4)
        Scalar-first quaternions rotating FRD body vectors into NED.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Quaternions rotating FLU body vectors into ENU, with ``w >= 0``.
    """
    q = quat_multiply(quat_multiply(Q_NED_TO_ENU, q_ned_frd), Q_FLU_TO_FRD)
    sign = np.where(q[..., :1] < 0, -1.0, 1.0)
    return np.asarray(q * sign, dtype=np.float64)


def ned_to_enu(xyz_ned: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Convert NED vectors (..., 3) to ENU: (x, y, z) -> (y, x, -z)."""
    v = np.asarray(xyz_ned, dtype=np.float64)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def rotate(q: npt.ArrayLike, v: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Rotate body vectors ``v`` (..., 3) into the world frame by unit quaternions ``q`` (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return np.asarray(v + w * t + np.cross(u, t), dtype=np.float64)


def tilt_deg(q: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Angle between the body's up axis and world up, degrees (0 = level), frame-independent.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (body to world, z up or z down alike).
    """
    q = np.asarray(q, dtype=np.float64)
    c = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)
    return np.asarray(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))), dtype=np.float64)


def yaw_deg(q: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Heading of the body x axis in the world frame, degrees counter-clockwise from world x."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.asarray(np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))), dtype=np.float64)


def euler_zyx_to_quat(
    roll: npt.ArrayLike, pitch: npt.ArrayLike, yaw: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """Quaternions from aerospace Euler angles (yaw about z, then pitch about y, then roll about x).

    The angles are the ones MAVLink ``ATTITUDE`` and ArduPilot ``ATT`` log:
    body FRD relative to world NED, so the result rotates FRD body vectors into
    NED (feed it to :func:`ned_frd_to_enu_flu` for the canonical frame).

    Parameters
    ----------
    roll, pitch, yaw : array_like
        Angles in radians, broadcast against each other.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Scalar-first unit quaternions ``q = q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll)``.

    Examples
    --------
    >>> import numpy as np
    >>> q = euler_zyx_to_quat(0.0, 0.0, np.pi / 2)  # facing east in NED
    >>> np.round(rotate(q, np.array([1.0, 0.0, 0.0])), 12) + 0.0
    array([0., 1., 0.])
    """
    r = np.asarray(roll, dtype=np.float64) / 2
    p = np.asarray(pitch, dtype=np.float64) / 2
    y = np.asarray(yaw, dtype=np.float64) / 2
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )
