"""Frame conversions checked against hand-built PX4 attitudes (independent of the converter)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rotequil_logs.frames import ned_frd_to_enu_flu, ned_to_enu, rotate, tilt_deg, yaw_deg


def px4_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """PX4's Euler (ZYX, FRD->NED) to quaternion, as matrix/Eulerf.hpp builds it."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def test_heading_east_in_ned_is_zero_yaw_in_enu() -> None:
    q = ned_frd_to_enu_flu(px4_quaternion(0.0, 0.0, np.pi / 2))  # nose east
    assert float(yaw_deg(q)) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(rotate(q, [1.0, 0.0, 0.0]), [1.0, 0.0, 0.0], atol=1e-12)


def test_pitch_up_in_frd_points_nose_up_in_enu() -> None:
    q = ned_frd_to_enu_flu(px4_quaternion(0.0, np.radians(10.0), 0.0))  # nose north, 10 deg up
    nose = rotate(q, [1.0, 0.0, 0.0])
    assert nose[1] > 0.98 and nose[2] == pytest.approx(np.sin(np.radians(10.0)), abs=1e-12)


def test_roll_right_lowers_the_right_side() -> None:
    q = ned_frd_to_enu_flu(px4_quaternion(np.radians(15.0), 0.0, 0.0))
    left = rotate(q, [0.0, 1.0, 0.0])  # FLU +y is the left wing
    assert left[2] == pytest.approx(np.sin(np.radians(15.0)), abs=1e-12)  # left wing up when rolled right


@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-3.1, 3.1))
def test_tilt_is_frame_independent(roll: float, pitch: float, yaw: float) -> None:
    q_ned = px4_quaternion(roll, pitch, yaw)
    expected = np.degrees(np.arccos(np.cos(roll) * np.cos(pitch)))
    assert float(tilt_deg(q_ned)) == pytest.approx(expected, abs=1e-7)
    assert float(tilt_deg(ned_frd_to_enu_flu(q_ned))) == pytest.approx(expected, abs=1e-7)


def test_ned_to_enu_vectors() -> None:
    np.testing.assert_array_equal(ned_to_enu([1.0, 2.0, -3.0]), [2.0, 1.0, 3.0])
