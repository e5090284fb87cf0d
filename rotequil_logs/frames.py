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
    "euler_zyx_rows",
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


#: Rows per chunk of :func:`euler_zyx_to_quat` on long arrays (scratch that stays in cache).
_CHUNK_ROWS = 8192
#: Scratch buffers :func:`euler_zyx_rows` uses: three angles, six cosines and sines, one product.
EULER_SCRATCH_BUFFERS = 10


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
    shape = np.broadcast_shapes(np.shape(roll), np.shape(pitch), np.shape(yaw))
    if len(shape) != 1:  # scalars and n-d arrays: the formula on whole arrays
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
    # one axis: the same operations chunk by chunk into the (n, 4) result, with reused scratch
    n = shape[0]
    angles = [np.broadcast_to(np.asarray(v), shape) for v in (roll, pitch, yaw)]
    out = np.empty((n, 4))
    rows = max(1, min(_CHUNK_ROWS, n))
    scratch = [np.empty(rows) for _ in range(EULER_SCRATCH_BUFFERS)]
    for a in range(0, n, rows):
        b = min(a + rows, n)
        r, p, y = (buf[: b - a] for buf in scratch[:3])
        for buf, v in zip((r, p, y), angles, strict=True):
            buf[...] = v[a:b]
        euler_zyx_rows(r, p, y, out[a:b], scratch)
    return out


def euler_zyx_rows(
    roll: npt.NDArray[np.float64],
    pitch: npt.NDArray[np.float64],
    yaw: npt.NDArray[np.float64],
    rows: npt.NDArray[np.float64],
    scratch: list[npt.NDArray[np.float64]],
) -> None:
    """:func:`euler_zyx_to_quat` of one chunk, written into ``rows`` (k, 4) with no allocation.

    ``roll``, ``pitch`` and ``yaw`` are contiguous float64 buffers of k angles
    (radians); they are halved in place. ``scratch`` holds at least
    ``EULER_SCRATCH_BUFFERS`` float64 buffers of k or more elements, of which the first
    three may be the angle buffers themselves. The operations are those of the
    whole-array formula, in its order, so the rows are bit for bit its rows.
    """
    k = len(roll)
    c0, s0, c1, s1, c2, s2, t = (buf[:k] for buf in scratch[3:EULER_SCRATCH_BUFFERS])
    for ang in (roll, pitch, yaw):
        np.divide(ang, 2, out=ang)
    for ang, c, s in ((roll, c0, s0), (pitch, c1, s1), (yaw, c2, s2)):
        np.cos(ang, out=c)
        np.sin(ang, out=s)
    cr, sr, cp, sp, cy, sy = c0, s0, c1, s1, c2, s2
    col = roll  # the angles are no longer needed
    for i, (x0, x1, x2, op, z0, z1, z2) in enumerate(
        (
            (cr, cp, cy, np.add, sr, sp, sy),
            (sr, cp, cy, np.subtract, cr, sp, sy),
            (cr, sp, cy, np.add, sr, cp, sy),
            (cr, cp, sy, np.subtract, sr, sp, cy),
        )
    ):
        np.multiply(x0, x1, out=col)
        np.multiply(col, x2, out=col)
        np.multiply(z0, z1, out=t)
        np.multiply(t, z2, out=t)
        op(col, t, out=rows[:, i])
