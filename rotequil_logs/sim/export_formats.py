"""Exporters of the formats besides PX4 ULog: ArduPilot DataFlash, MAVLink tlog, MCAP, ROS 1 and ROS 2 bags.

Each format has one function that turns a vehicle of a :class:`~rotequil_logs.sim.flight.FlightSim`
(canonical: SI, ENU world, FLU body, current positive on discharge, simulation seconds) into
that format's records in its own conventions, and one ``write_*_logs`` function with the
:data:`~rotequil_logs.sim.export.EXPORTERS` signature ``(flight, out_dir, stem, vehicles)``.
Every log spans the vehicle's ``[log_start_s, log_end_s]``; the :class:`WrittenLog` it returns
gives the simulation time of the file's first and last record, which is where the format's
reader puts ``t_s = 0`` (DataFlash: the earliest ``TimeUS``; tlog: the earliest record stamp;
ROS: the earliest recording time), so ``truth.json`` phases are on each log's own clock.

What each file holds
--------------------
``bin`` (ArduPilot 4.x DataFlash, :func:`dataflash_tables`)
    ``TimeUS`` = microseconds since boot. ``PARM`` (``BATT_*``, ``LOG_DISARMED`` = 1, ...),
    ``MSG`` (firmware, frame), ``BAT`` (``Volt`` V, ``Curr`` A as the sensor reports it,
    ``CurrTot`` mAh, ``EnrgTot`` Wh, ``RemPct`` %), ``ATT`` (FRD→NED Euler angles in degrees,
    desired and estimated), ``XKF1`` (EKF3 core 0: NED position and velocity), ``ESC`` (per
    motor), ``GPS`` (week and ms of week: the log's UTC), ``MODE`` (LOITER, GUIDED while
    armed), ``ARM`` and ``EV`` (armed, disarmed, not landed, land complete).
``tlog`` (MAVLink 2 as a ground station records it, :func:`tlog_records`)
    Record stamps in Unix microseconds; one system id per vehicle (``quad1`` → 1, ``quad2`` → 2)
    plus the ground station's heartbeat (system 255). ``HEARTBEAT`` (armed flag, ArduCopter
    ``custom_mode``), ``SYS_STATUS`` (mV, cA) and ``BATTERY_STATUS`` at the battery rate,
    ``ATTITUDE_QUATERNION`` (FRD→NED), ``LOCAL_POSITION_NED``, ``ESC_TELEMETRY_1_TO_4``,
    ``EXTENDED_SYS_STATE``, ``SYSTEM_TIME``, ``STATUSTEXT`` and the ``PARAM_VALUE`` download.
``mcap``, ``bag``, ``ros2`` (mavros on a PX4, :func:`ros_vehicle_messages`)
    REP-103 (ENU / FLU), header stamps in UTC ns, recorded at their stamp:
    ``/<vehicle>/mavros/battery`` (``sensor_msgs/BatteryState``, current negative while
    discharging), ``/<vehicle>/mavros/local_position/pose`` (``geometry_msgs/PoseStamped``),
    ``/<vehicle>/mavros/local_position/odom`` (``nav_msgs/Odometry``, twist in the body frame),
    ``/<vehicle>/mavros/state`` (``mavros_msgs/State``), ``/<vehicle>/mavros/extended_state``
    and ``/rosout``. A ROS 2 bag is a directory (``metadata.yaml`` and ``.db3``, or ``.mcap``
    storage with ``storage="mcap"``).

Motion capture stays a recording of its own (the existing mocap writers of
:mod:`rotequil_logs.sim.export`): it is made on another computer whose clock runs
``clock_error_s`` off UTC, so merging it into a vehicle bag would hide the clock offset the
pipeline has to find.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from ..frames import quat_multiply
from ..vocab import FormatName
from .export import _events, _log_slice, enu_flu_to_ned_frd, enu_to_ned
from .flight import FlightSim, WrittenLog

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "ARDUCOPTER_MODES",
    "ROS_TOPICS",
    "TLOG_SYSTEM_IDS",
    "TlogRecord",
    "VehicleView",
    "dataflash_formats",
    "dataflash_tables",
    "quat_to_euler_zyx",
    "ros_vehicle_messages",
    "tlog_records",
    "vehicle_view",
    "write_bag_logs",
    "write_dataflash_logs",
    "write_mcap_logs",
    "write_ros2_logs",
    "write_tlog_logs",
]

#: ArduCopter mode numbers used: LOITER on the ground, GUIDED (companion computer) while armed.
ARDUCOPTER_MODES: Mapping[str, int] = {"LOITER": 5, "GUIDED": 4}
#: MAVLink system id of each vehicle in its tlog (others: their index + 1).
TLOG_SYSTEM_IDS: Mapping[str, int] = {"quad1": 1, "quad2": 2}
#: The ground station that recorded the tlogs (MAVLink system and component id).
GCS_SYSTEM_ID, GCS_COMPONENT_ID = 255, 190
#: ROS topics of one vehicle's recording (``{v}`` is the vehicle name).
ROS_TOPICS: Mapping[str, str] = {
    "battery": "/{v}/mavros/battery",
    "pose": "/{v}/mavros/local_position/pose",
    "odom": "/{v}/mavros/local_position/odom",
    "state": "/{v}/mavros/state",
    "extended_state": "/{v}/mavros/extended_state",
    "rosout": "/rosout",
}
#: Firmware string in the DataFlash MSG and tlog STATUSTEXT records.
ARDUPILOT_FIRMWARE = "ArduCopter V4.5.7 (rotequil-sim)"
#: Where the simulated lab is (GPS of the DataFlash log): latitude, longitude (deg), altitude (m).
LAB_LOCATION = (47.397742, 8.545594, 488.0)
#: Sampling rates of the streams (Hz); each is taken from the 50 Hz simulation grid.
RATES_HZ: Mapping[str, float] = {
    "attitude": 50.0,  # DataFlash ATT
    "ekf": 25.0,  # DataFlash XKF1
    "gps": 5.0,
    "mavlink_attitude": 25.0,
    "mavlink_position": 10.0,
    "ros_pose": 25.0,
    "heartbeat": 1.0,
}
_GPS_EPOCH_UNIX_S = 315_964_800  # 1980-01-06T00:00:00Z
_GPS_MINUS_UTC_S = 18  # leap seconds since 2017
_WEEK_S = 604_800
_EARTH_RADIUS_M = 6_378_137.0
_UINT16_MAX = 65535


# ----------------------------------------------------------------------------- shared view
@dataclass(frozen=True)
class VehicleView:
    """One vehicle's log content on its log span, shared by the exporters (canonical frames).

    Attributes
    ----------
    name : str
        Vehicle name.
    t_s : numpy.ndarray
        Simulation times of the 50 Hz grid inside the log span (s).
    boot_s : float
        The autopilot's time since boot at simulation time 0 (s).
    utc0_ns : int
        UTC at simulation time 0, ns since the Unix epoch.
    position_m, velocity_m_s : numpy.ndarray, shape (n, 3)
        The autopilot's ENU position (m) and velocity (m/s) estimates.
    attitude_q : numpy.ndarray, shape (n, 4)
        Its attitude estimate, FLU → ENU.
    desired_q : numpy.ndarray, shape (n, 4)
        The attitude the position controller asks for (body z along the thrust setpoint).
    rates_flu_rad_s : numpy.ndarray, shape (n, 3)
        Body rates (FLU, rad/s) of the true attitude.
    armed, landed : numpy.ndarray of bool
        Arming state and land detector on ``t_s``.
    battery_t_s, voltage_v, current_a, discharged_mah, remaining_frac : numpy.ndarray
        The battery as logged (sensor rate): sample times (s), measured voltage (V), reported
        current (A, positive on discharge, uncalibrated), the firmware's integral (mAh) and
        state of charge (0..1).
    energy_wh : numpy.ndarray
        The firmware's integral of measured voltage × reported current (Wh).
    esc_index : numpy.ndarray of int
        Indices into ``t_s`` of the ESC telemetry samples (battery rate on the grid).
    esc_rpm : numpy.ndarray, shape (m, rotors)
        Rotor speeds at those samples (rpm).
    esc_current_a, esc_voltage_v : numpy.ndarray, shape (m,)
        Current per ESC (A) and the voltage the ESCs see (V).
    cells : int
        Cells of the pack.
    capacity_mah : float
        Pack capacity (mAh).
    resistance_ohm : float
        The pack's internal resistance (Ω), the firmware's estimate.
    """

    name: str
    t_s: FloatArray
    boot_s: float
    utc0_ns: int
    position_m: FloatArray
    velocity_m_s: FloatArray
    attitude_q: FloatArray
    desired_q: FloatArray
    rates_flu_rad_s: FloatArray
    armed: BoolArray
    landed: BoolArray
    battery_t_s: FloatArray
    voltage_v: FloatArray
    current_a: FloatArray
    discharged_mah: FloatArray
    remaining_frac: FloatArray
    energy_wh: FloatArray
    esc_index: IntArray
    esc_rpm: FloatArray
    esc_current_a: FloatArray
    esc_voltage_v: FloatArray
    cells: int
    capacity_mah: float
    resistance_ohm: float

    def boot_us(self, t_s: npt.ArrayLike) -> IntArray:
        """Microseconds since boot at simulation times ``t_s``."""
        return np.round((self.boot_s + np.asarray(t_s, dtype=np.float64)) * 1e6).astype(np.int64)

    def boot_ms(self, t_s: npt.ArrayLike) -> IntArray:
        """Milliseconds since boot at simulation times ``t_s``."""
        return np.round((self.boot_s + np.asarray(t_s, dtype=np.float64)) * 1e3).astype(np.int64)

    def utc_ns(self, t_s: npt.ArrayLike) -> IntArray:
        """UTC (ns since the Unix epoch) at simulation times ``t_s``, in integer arithmetic."""
        return self.utc0_ns + np.round(np.asarray(t_s, dtype=np.float64) * 1e9).astype(np.int64)

    def utc_us(self, t_s: npt.ArrayLike) -> IntArray:
        """UTC (µs since the Unix epoch) at simulation times ``t_s``."""
        return self.utc0_ns // 1000 + np.round(np.asarray(t_s, dtype=np.float64) * 1e6).astype(np.int64)

    def every(self, rate_hz: float) -> IntArray:
        """Indices into :attr:`t_s` of a ``rate_hz`` subsample of the grid (at most the grid rate)."""
        if self.t_s.size < 2:
            return np.arange(self.t_s.size)
        step = max(1, round(1.0 / (rate_hz * float(self.t_s[1] - self.t_s[0]))))
        return np.arange(0, self.t_s.size, step)


def _body_rates_flu(t: FloatArray, q: FloatArray) -> FloatArray:
    """Body angular velocity (FLU, rad/s) of attitudes ``q`` (FLU → ENU): ω = 2 vec(q* ⊗ dq/dt)."""
    if t.size < 2:
        return np.zeros((t.size, 3))
    qc = q.copy()
    flips = np.sum(qc[1:] * qc[:-1], axis=1) < 0.0
    qc[1:][np.cumsum(flips) % 2 == 1] *= -1.0
    dq = np.gradient(qc, t, axis=0)
    conj = qc * np.array([1.0, -1.0, -1.0, -1.0])
    return np.asarray(2.0 * quat_multiply(conj, dq)[:, 1:], dtype=np.float64)


def vehicle_view(flight: FlightSim, vehicle: str) -> VehicleView:
    """What every exporter logs of ``vehicle``, cut to its log span.

    Parameters
    ----------
    flight : FlightSim
        The simulated flight.
    vehicle : str
        Vehicle name.

    Returns
    -------
    VehicleView
    """
    from .dynamics import attitude_from_thrust

    v = flight.vehicle(vehicle)
    sl = _log_slice(v)
    t = v.t_s[sl]
    bl = v.battery_log
    dt_grid = float(t[1] - t[0]) if t.size > 1 else 1.0
    dt_bat = float(bl.t_s[1] - bl.t_s[0]) if bl.t_s.size > 1 else dt_grid
    every = max(1, round(dt_bat / dt_grid))
    esc_index = np.arange(0, t.size, every)
    k = np.clip(np.searchsorted(v.t_s, t[esc_index]), 0, v.t_s.size - 1)
    rotors = flight.system.rotors
    p = bl.voltage_v * bl.current_a
    energy = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(bl.t_s))]) / 3600.0
    pack = v.hardware.powertrain.battery
    return VehicleView(
        name=vehicle,
        t_s=t,
        boot_s=v.boot_time_s,
        utc0_ns=round(flight.start_utc.timestamp() * 1e6) * 1000,
        position_m=v.est_position_m[sl],
        velocity_m_s=v.est_velocity_m_s[sl],
        attitude_q=v.est_attitude_q[sl],
        desired_q=attitude_from_thrust(v.thrust_setpoint_n[sl], v.heading_rad[sl]),
        rates_flu_rad_s=_body_rates_flu(t, v.attitude_q[sl]),
        armed=np.asarray(v.armed[sl], dtype=np.bool_),
        landed=np.asarray(v.landed[sl], dtype=np.bool_),
        battery_t_s=bl.t_s,
        voltage_v=bl.voltage_v,
        current_a=bl.current_a,
        discharged_mah=bl.discharged_mah,
        remaining_frac=bl.remaining_frac,
        energy_wh=energy,
        esc_index=esc_index,
        esc_rpm=v.rotor_speed_rad_s[k][:, :rotors] * 60.0 / (2.0 * math.pi),
        esc_current_a=v.propulsion_power_w[k] / v.battery.voltage_v[k] / rotors,
        esc_voltage_v=np.interp(t[esc_index], bl.t_s, bl.voltage_v),
        cells=int(pack.cells),
        capacity_mah=float(pack.capacity_ah * 1000.0),
        resistance_ohm=float(pack.internal_resistance_ohm),
    )


def quat_to_euler_zyx(q: npt.ArrayLike) -> FloatArray:
    """Aerospace Euler angles (roll, pitch, yaw; rad) of quaternions, the inverse of
    :func:`rotequil_logs.frames.euler_zyx_to_quat`.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Scalar-first unit quaternions (for ArduPilot and MAVLink: FRD body → NED world).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Roll about x, pitch about y, yaw about z (rad), yaw in (−π, π].

    Examples
    --------
    >>> import numpy as np
    >>> from rotequil_logs.frames import euler_zyx_to_quat
    >>> np.round(quat_to_euler_zyx(euler_zyx_to_quat(0.1, -0.2, 2.5)), 12).tolist()
    [0.1, -0.2, 2.5]
    """
    a = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(a, -1, 0)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def _span(times: Sequence[FloatArray]) -> tuple[float, float]:
    """First and last simulation time over several arrays of record times."""
    nonempty = [a for a in times if a.size]
    return min(float(a.min()) for a in nonempty), max(float(a.max()) for a in nonempty)


def _mode_changes(view: VehicleView) -> list[tuple[float, bool]]:
    """(time, armed) at the log start and at every arming change."""
    up, down = _events(view.t_s, view.armed)
    changes = [(float(view.t_s[0]), bool(view.armed[0]))]
    changes += [(x, True) for x in up] + [(x, False) for x in down]
    return sorted(changes)


def _parameters(view: VehicleView, *, system_id: int) -> dict[str, float]:
    """ArduPilot parameters of the simulated vehicle (nominal power-module scale, no offset)."""
    return {
        "BATT_MONITOR": 4.0,  # analog voltage and current
        "BATT_CAPACITY": view.capacity_mah,
        "BATT_AMP_PERVLT": 17.0,
        "BATT_AMP_OFFSET": 0.0,
        "BATT_VOLT_MULT": 10.1,
        "FRAME_CLASS": 1.0,  # quad
        "FRAME_TYPE": 1.0,  # X
        "LOG_DISARMED": 1.0,  # log from boot, not only while armed
        "SYSID_THISMAV": float(system_id),
    }


def _system_id(flight: FlightSim, vehicle: str) -> int:
    return TLOG_SYSTEM_IDS.get(vehicle, flight.vehicle_names.index(vehicle) + 1)


# ----------------------------------------------------------------------------- DataFlash
def dataflash_formats() -> list[Any]:
    """The message types of the simulator's DataFlash logs (ArduPilot 4.x layouts, trimmed).

    Returns
    -------
    list of DataFlashFormat
    """
    from .dataflash_writer import DataFlashFormat as F

    return [
        F("PARM", "QNf", ("TimeUS", "Name", "Value"), units="s--", multipliers="F--"),
        F("MSG", "QZ", ("TimeUS", "Message"), units="s-", multipliers="F-"),
        F(
            "BAT",
            "QBfffffcfB",
            ("TimeUS", "Inst", "Volt", "VoltR", "Curr", "CurrTot", "EnrgTot", "Temp", "Res", "RemPct"),
            units="s#vvAa-Ow%",
            multipliers="F-000C-000",
        ),
        F(
            "ATT",
            "QccccCCCC",
            ("TimeUS", "DesRoll", "Roll", "DesPitch", "Pitch", "DesYaw", "Yaw", "ErrRP", "ErrYaw"),
            units="sddddhhdh",
            multipliers="F--------",
        ),
        F(
            "XKF1",
            "QBccCffffffff",
            ("TimeUS", "C", "Roll", "Pitch", "Yaw", "VN", "VE", "VD", "dPD", "PN", "PE", "PD", "OH"),
            units="s#ddhnnnnmmmm",
            multipliers="F------------",
        ),
        F(
            "ESC",
            "QBffff",
            ("TimeUS", "Instance", "RPM", "Volt", "Curr", "Temp"),
            units="s#qvAO",
            multipliers="F-----",
        ),
        F(
            "GPS",
            "QBBIHBcLLeffff",
            (
                "TimeUS",
                "I",
                "Status",
                "GMS",
                "GWk",
                "NSats",
                "HDop",
                "Lat",
                "Lng",
                "Alt",
                "Spd",
                "GCrs",
                "VZ",
                "Yaw",
            ),
            units="s#-s---DDmnhnh",
            multipliers="F--C----------",
        ),
        F("MODE", "QMBB", ("TimeUS", "Mode", "ModeNum", "Rsn"), units="s---", multipliers="F---"),
        F(
            "ARM",
            "QBIBB",
            ("TimeUS", "ArmState", "ArmChecks", "Forced", "Method"),
            units="s----",
            multipliers="F----",
        ),
        F("EV", "QB", ("TimeUS", "Id"), units="s-", multipliers="F-"),
    ]


def _gps_time(view: VehicleView, t_s: FloatArray) -> tuple[IntArray, IntArray]:
    """GPS week and milliseconds of week at simulation times (GPS time = UTC + 18 s)."""
    ms = (view.utc_ns(t_s) // 1_000_000) - _GPS_EPOCH_UNIX_S * 1000 + _GPS_MINUS_UTC_S * 1000
    week = ms // (_WEEK_S * 1000)
    return week, ms - week * _WEEK_S * 1000


def dataflash_tables(flight: FlightSim, vehicle: str) -> tuple[dict[str, dict[str, Any]], float, float]:
    """One vehicle's DataFlash content as column tables, in ArduPilot conventions.

    ``TimeUS`` is microseconds since boot; ``ATT`` and ``XKF1`` angles are FRD→NED Euler
    angles in degrees (yaw 0..360 from north); positions and velocities are NED; ``BAT.Curr``
    is the current as the sensor reports it (A, positive on discharge).

    Parameters
    ----------
    flight : FlightSim
        The simulated flight.
    vehicle : str
        Vehicle name.

    Returns
    -------
    tables : dict
        Message name (``"ESC@2"`` for one instance) → column → values, for
        :func:`~rotequil_logs.sim.dataflash_writer.interleave`.
    start_sim_s, end_sim_s : float
        Simulation times of the first and last record.
    """
    view = vehicle_view(flight, vehicle)
    t = view.t_s
    t0 = float(t[0])
    us0 = int(view.boot_us([t0])[0])
    tables: dict[str, dict[str, Any]] = {}
    params = _parameters(view, system_id=_system_id(flight, vehicle))
    tables["PARM"] = {
        "TimeUS": np.full(len(params), us0),
        "Name": list(params),
        "Value": list(params.values()),
    }
    tables["MSG"] = {
        "TimeUS": np.full(3, us0),
        "Message": [
            ARDUPILOT_FIRMWARE,
            "Frame: QUAD/X",
            f"rotequil-logs sim {flight.name} {vehicle} seed {flight.seed}",
        ],
    }
    tb = view.battery_t_s
    remaining = np.clip(np.round(view.remaining_frac * 100.0), 0, 100).astype(np.int64)
    tables["BAT"] = {
        "TimeUS": view.boot_us(tb),
        "Inst": np.zeros(tb.size, np.int64),
        "Volt": view.voltage_v,
        "VoltR": view.voltage_v + view.current_a * view.resistance_ohm,
        "Curr": view.current_a,
        "CurrTot": view.discharged_mah,
        "EnrgTot": view.energy_wh,
        "Temp": np.full(tb.size, 25.0),
        "Res": np.full(tb.size, view.resistance_ohm),
        "RemPct": remaining,
    }
    ia = view.every(RATES_HZ["attitude"])
    est = np.degrees(quat_to_euler_zyx(enu_flu_to_ned_frd(view.attitude_q[ia])))
    des = np.degrees(quat_to_euler_zyx(enu_flu_to_ned_frd(view.desired_q[ia])))
    tables["ATT"] = {
        "TimeUS": view.boot_us(t[ia]),
        "DesRoll": des[:, 0],
        "Roll": est[:, 0],
        "DesPitch": des[:, 1],
        "Pitch": est[:, 1],
        "DesYaw": np.mod(des[:, 2], 360.0),
        "Yaw": np.mod(est[:, 2], 360.0),
        "ErrRP": np.full(ia.size, 0.02),
        "ErrYaw": np.full(ia.size, 0.05),
    }
    ie = view.every(RATES_HZ["ekf"])
    ned = enu_to_ned(view.position_m[ie])
    vned = enu_to_ned(view.velocity_m_s[ie])
    eul = np.degrees(quat_to_euler_zyx(enu_flu_to_ned_frd(view.attitude_q[ie])))
    tables["XKF1"] = {
        "TimeUS": view.boot_us(t[ie]),
        "C": np.zeros(ie.size, np.int64),
        "Roll": eul[:, 0],
        "Pitch": eul[:, 1],
        "Yaw": np.mod(eul[:, 2], 360.0),
        "VN": vned[:, 0],
        "VE": vned[:, 1],
        "VD": vned[:, 2],
        "dPD": vned[:, 2],
        "PN": ned[:, 0],
        "PE": ned[:, 1],
        "PD": ned[:, 2],
        "OH": np.zeros(ie.size),
    }
    te = t[view.esc_index]
    for j in range(view.esc_rpm.shape[1]):
        tables[f"ESC@{j}"] = {
            "TimeUS": view.boot_us(te),
            "Instance": np.full(te.size, j),
            "RPM": view.esc_rpm[:, j],
            "Volt": view.esc_voltage_v,
            "Curr": view.esc_current_a,
            "Temp": np.full(te.size, 38.0),
        }
    ig = view.every(RATES_HZ["gps"])
    tg = t[ig]
    week, ms = _gps_time(view, tg)
    lat0, lng0, alt0 = LAB_LOCATION
    pos = view.position_m[ig]
    vel = view.velocity_m_s[ig]
    tables["GPS"] = {
        "TimeUS": view.boot_us(tg),
        "I": np.zeros(tg.size, np.int64),
        "Status": np.full(tg.size, 3),  # GPS_OK_FIX_3D
        "GMS": ms,
        "GWk": week,
        "NSats": np.full(tg.size, 14),
        "HDop": np.full(tg.size, 0.7),
        "Lat": lat0 + np.degrees(pos[:, 1] / _EARTH_RADIUS_M),
        "Lng": lng0 + np.degrees(pos[:, 0] / (_EARTH_RADIUS_M * math.cos(math.radians(lat0)))),
        "Alt": alt0 + pos[:, 2],
        "Spd": np.hypot(vel[:, 0], vel[:, 1]),
        "GCrs": np.mod(np.degrees(np.arctan2(vel[:, 0], vel[:, 1])), 360.0),
        "VZ": -vel[:, 2],
        "Yaw": np.zeros(tg.size),
    }
    changes = _mode_changes(view)
    tables["MODE"] = {
        "TimeUS": view.boot_us([c[0] for c in changes]),
        "Mode": [ARDUCOPTER_MODES["GUIDED" if armed else "LOITER"] for _, armed in changes],
        "ModeNum": [ARDUCOPTER_MODES["GUIDED" if armed else "LOITER"] for _, armed in changes],
        "Rsn": [2 if armed else 1 for _, armed in changes],  # GCS command / RC command
    }
    arm_changes = changes[1:]
    tables["ARM"] = {
        "TimeUS": view.boot_us([c[0] for c in arm_changes]),
        "ArmState": [int(a) for _, a in arm_changes],
        "ArmChecks": [0xFFFF if a else 0 for _, a in arm_changes],
        "Forced": [0] * len(arm_changes),
        "Method": [1] * len(arm_changes),  # by MAVLink command
    }
    air_up, air_down = _events(t, ~view.landed)
    events = sorted(
        [(c[0], 10 if c[1] else 11) for c in arm_changes]
        + [(x, 28) for x in air_up]
        + [(x, 18) for x in air_down]
    )
    tables["EV"] = {"TimeUS": view.boot_us([e[0] for e in events]), "Id": [e[1] for e in events]}
    start, end = _span([t, tb])
    return tables, start, end


def write_dataflash_logs(
    flight: FlightSim, out_dir: Path, stem: str, vehicles: Sequence[str]
) -> list[WrittenLog]:
    """Write one ArduPilot DataFlash log (``{stem}_{vehicle}.bin``) per vehicle.

    Parameters
    ----------
    flight : FlightSim
        The simulated flight.
    out_dir : pathlib.Path
        Output directory.
    stem : str
        File-name stem.
    vehicles : sequence of str
        The vehicles to write.

    Returns
    -------
    list of WrittenLog
    """
    from .dataflash_writer import interleave, write_dataflash

    formats = dataflash_formats()
    out = []
    for name in vehicles:
        tables, start, end = dataflash_tables(flight, name)
        path = write_dataflash(out_dir / f"{stem}_{name}.bin", formats, interleave(tables))
        out.append(WrittenLog(path, "dataflash", "vehicle", name, start, end))
    return out


# ----------------------------------------------------------------------------- MAVLink tlog
@dataclass(frozen=True, slots=True)
class TlogRecord:
    """One MAVLink message of a tlog.

    Attributes
    ----------
    t_sim_s : float
        Arrival time on the simulation clock (s).
    name : str
        Message name (``SYS_STATUS``).
    system, component : int
        Sender.
    fields : Mapping
        Message fields in MAVLink units.
    """

    t_sim_s: float
    name: str
    system: int
    component: int
    fields: Mapping[str, Any]


def _centi_amps(current_a: FloatArray) -> IntArray:
    """cA for MAVLink's int16 current fields; −1 means "not measured", so a reading of −1 cA is sent as 0."""
    ca = np.clip(np.round(current_a * 100.0), -32768, 32767).astype(np.int64)
    ca[ca == -1] = 0
    return ca


def tlog_records(flight: FlightSim, vehicle: str, *, system_id: int | None = None) -> list[TlogRecord]:
    """One vehicle's telemetry as a ground station receives it, in MAVLink conventions.

    Voltages in mV, currents in cA (``SYS_STATUS``, ``BATTERY_STATUS``; reported current,
    positive on discharge), ``ATTITUDE_QUATERNION`` FRD→NED, ``LOCAL_POSITION_NED`` NED,
    ``HEARTBEAT`` with ``MAV_MODE_FLAG_SAFETY_ARMED`` and the ArduCopter ``custom_mode``.

    Parameters
    ----------
    flight : FlightSim
        The simulated flight.
    vehicle : str
        Vehicle name.
    system_id : int, optional
        MAVLink system id; :data:`TLOG_SYSTEM_IDS` by default.

    Returns
    -------
    list of TlogRecord
        In arrival order.
    """
    view = vehicle_view(flight, vehicle)
    sysid = _system_id(flight, vehicle) if system_id is None else system_id
    t = view.t_s
    recs: list[TlogRecord] = []

    def add(ts: float, name: str, **fields: Any) -> None:
        recs.append(TlogRecord(ts, name, sysid, 1, fields))

    ih = view.every(RATES_HZ["heartbeat"])
    for i in ih.tolist():
        ts = float(t[i])
        armed = bool(view.armed[i])
        add(
            ts,
            "HEARTBEAT",
            type=2,  # MAV_TYPE_QUADROTOR
            autopilot=3,  # MAV_AUTOPILOT_ARDUPILOTMEGA
            base_mode=1 | 16 | (8 | 128 if armed else 0),  # CUSTOM_MODE | STABILIZE | GUIDED | SAFETY_ARMED
            custom_mode=ARDUCOPTER_MODES["GUIDED" if armed else "LOITER"],
            system_status=4 if armed else 3,  # ACTIVE / STANDBY
            mavlink_version=3,
        )
        add(
            ts,
            "SYSTEM_TIME",
            time_unix_usec=int(view.utc_us([ts])[0]),
            time_boot_ms=int(view.boot_ms([ts])[0]),
        )
        add(ts, "EXTENDED_SYS_STATE", vtol_state=0, landed_state=1 if view.landed[i] else 2)
    t0 = float(t[0])
    add(t0, "STATUSTEXT", severity=6, text=ARDUPILOT_FIRMWARE)
    add(t0, "STATUSTEXT", severity=6, text="Frame: QUAD/X")
    params = _parameters(view, system_id=sysid)
    for j, (pname, value) in enumerate(params.items()):
        add(
            t0 + 0.1,
            "PARAM_VALUE",
            param_id=pname,
            param_value=float(value),
            param_type=9,  # MAV_PARAM_TYPE_REAL32
            param_count=len(params),
            param_index=j,
        )
    tb = view.battery_t_s
    mv = np.round(view.voltage_v * 1000.0).astype(np.int64)
    ca = _centi_amps(view.current_a)
    pct = np.clip(np.round(view.remaining_frac * 100.0), 0, 100).astype(np.int64)
    mah = np.round(view.discharged_mah).astype(np.int64)
    hj = np.round(view.energy_wh * 36.0).astype(np.int64)  # hectojoules
    for k, ts in enumerate(tb.tolist()):
        add(
            ts,
            "SYS_STATUS",
            voltage_battery=int(mv[k]),
            current_battery=int(ca[k]),
            battery_remaining=int(pct[k]),
        )
        add(
            ts,
            "BATTERY_STATUS",
            id=0,
            battery_function=1,  # MAV_BATTERY_FUNCTION_ALL
            type=1,  # MAV_BATTERY_TYPE_LIPO
            temperature=32767,  # unknown
            voltages=[int(mv[k])] + [_UINT16_MAX] * 9,  # ArduPilot: the pack in cell 0 when cells are unknown
            current_battery=int(ca[k]),
            current_consumed=int(mah[k]),
            energy_consumed=int(hj[k]),
            battery_remaining=int(pct[k]),
        )
    te = t[view.esc_index]
    ncv = np.round(view.esc_voltage_v * 100.0).astype(np.int64)
    nca = np.round(view.esc_current_a * 100.0).astype(np.int64)
    rpm = np.clip(np.round(view.esc_rpm), 0, _UINT16_MAX).astype(np.int64)
    esc_mah = (
        np.concatenate(
            [[0.0], np.cumsum(0.5 * (view.esc_current_a[1:] + view.esc_current_a[:-1]) * np.diff(te))]
        )
        / 3.6
    )
    rotors = min(4, rpm.shape[1])
    pad = [0] * (4 - rotors)
    for k, ts in enumerate(te.tolist()):
        add(
            ts,
            "ESC_TELEMETRY_1_TO_4",
            temperature=[38] * rotors + pad,
            voltage=[int(ncv[k])] * rotors + pad,
            current=[int(nca[k])] * rotors + pad,
            totalcurrent=[round(float(esc_mah[k]))] * rotors + pad,
            rpm=[int(x) for x in rpm[k, :rotors]] + pad,
            count=[k % 65536] * rotors + pad,
        )
    ia = view.every(RATES_HZ["mavlink_attitude"])
    q = enu_flu_to_ned_frd(view.attitude_q[ia])
    rates = view.rates_flu_rad_s[ia] * np.array([1.0, -1.0, -1.0])  # FLU → FRD
    ms_a = view.boot_ms(t[ia])
    for j, i in enumerate(ia.tolist()):
        add(
            float(t[i]),
            "ATTITUDE_QUATERNION",
            time_boot_ms=int(ms_a[j]),
            q1=float(q[j, 0]),
            q2=float(q[j, 1]),
            q3=float(q[j, 2]),
            q4=float(q[j, 3]),
            rollspeed=float(rates[j, 0]),
            pitchspeed=float(rates[j, 1]),
            yawspeed=float(rates[j, 2]),
        )
    ip = view.every(RATES_HZ["mavlink_position"])
    ned = enu_to_ned(view.position_m[ip])
    vned = enu_to_ned(view.velocity_m_s[ip])
    ms_p = view.boot_ms(t[ip])
    for j, i in enumerate(ip.tolist()):
        add(
            float(t[i]),
            "LOCAL_POSITION_NED",
            time_boot_ms=int(ms_p[j]),
            x=float(ned[j, 0]),
            y=float(ned[j, 1]),
            z=float(ned[j, 2]),
            vx=float(vned[j, 0]),
            vy=float(vned[j, 1]),
            vz=float(vned[j, 2]),
        )
    # the ground station's own heartbeat, half a second after each of the vehicle's
    for i in ih.tolist():
        ts = float(t[i]) + 0.5
        if ts <= float(t[-1]):
            recs.append(
                TlogRecord(
                    ts,
                    "HEARTBEAT",
                    GCS_SYSTEM_ID,
                    GCS_COMPONENT_ID,
                    {
                        "type": 6,
                        "autopilot": 8,
                        "base_mode": 0,
                        "custom_mode": 0,
                        "system_status": 4,
                        "mavlink_version": 3,
                    },
                )
            )
    order = sorted(range(len(recs)), key=lambda j: (recs[j].t_sim_s, j))
    return [recs[j] for j in order]


def write_tlog_logs(flight: FlightSim, out_dir: Path, stem: str, vehicles: Sequence[str]) -> list[WrittenLog]:
    """Write one MAVLink telemetry log (``{stem}_{vehicle}.tlog``) per vehicle.

    Parameters are as for :func:`write_dataflash_logs`.

    Returns
    -------
    list of WrittenLog
    """
    from .tlog_writer import TlogWriter

    out = []
    for name in vehicles:
        view_utc = vehicle_view(flight, name)
        recs = tlog_records(flight, name)
        stamps = view_utc.utc_us(np.array([r.t_sim_s for r in recs]))
        path = out_dir / f"{stem}_{name}.tlog"
        with TlogWriter(path) as w:
            for r, us in zip(recs, stamps.tolist(), strict=True):
                w.write(us, r.name, system=r.system, component=r.component, **r.fields)
        times = np.array([r.t_sim_s for r in recs])
        out.append(WrittenLog(path, "tlog", "vehicle", name, float(times.min()), float(times.max())))
    return out


# ----------------------------------------------------------------------------- ROS
RosVersion = Literal[1, 2]


def ros_vehicle_messages(flight: FlightSim, vehicle: str, *, ros_version: RosVersion = 2) -> list[Any]:
    """One vehicle's recording as mavros publishes it (REP-103, header stamps in UTC ns).

    Parameters
    ----------
    flight : FlightSim
        The simulated flight.
    vehicle : str
        Vehicle name; the topics are under ``/<vehicle>/mavros/`` (:data:`ROS_TOPICS`).
    ros_version : {1, 2}
        Which log message type ``/rosout`` carries (``rosgraph_msgs/Log`` or
        ``rcl_interfaces/Log``); everything else is the same.

    Returns
    -------
    list of RosMessage
        Recorded at their header stamps.
    """
    from . import ros_writers as ros

    view = vehicle_view(flight, vehicle)
    topic = {k: v.format(v=vehicle) for k, v in ROS_TOPICS.items()}
    t = view.t_s
    msgs: list[Any] = []
    tb = view.battery_t_s
    for ns, volt, cur, pct in zip(
        view.utc_ns(tb).tolist(),
        view.voltage_v.tolist(),
        view.current_a.tolist(),
        view.remaining_frac.tolist(),
        strict=True,
    ):
        battery = ros.battery_state(ns, voltage_v=volt, current_a=cur, percentage=pct)
        msgs.append(ros.RosMessage(topic["battery"], "sensor_msgs/msg/BatteryState", ns, battery))
    ip = view.every(RATES_HZ["ros_pose"])
    stamps = view.utc_ns(t[ip]).tolist()
    for j, ns in zip(ip.tolist(), stamps, strict=True):
        pos, q = view.position_m[j], view.attitude_q[j]
        msgs.append(
            ros.RosMessage(
                topic["pose"],
                "geometry_msgs/msg/PoseStamped",
                ns,
                ros.pose_stamped(ns, pos, q, frame_id="map"),
            )
        )
        odom = ros.odometry(ns, pos, q, view.velocity_m_s[j], frame_id="map", child_frame_id="base_link")
        rate = view.rates_flu_rad_s[j]
        odom["twist"]["twist"]["angular"] = {"x": float(rate[0]), "y": float(rate[1]), "z": float(rate[2])}
        msgs.append(ros.RosMessage(topic["odom"], "nav_msgs/msg/Odometry", ns, odom))
    ih = view.every(RATES_HZ["heartbeat"])
    for i, ns in zip(ih.tolist(), view.utc_ns(t[ih]).tolist(), strict=True):
        armed = bool(view.armed[i])
        state = ros.mavros_state(ns, armed=armed, mode="OFFBOARD" if armed else "POSCTL")
        state.update(guided=armed, system_status=4 if armed else 3)
        msgs.append(ros.RosMessage(topic["state"], "mavros_msgs/msg/State", ns, state))
        ext = {"header": ros.header(ns), "vtol_state": 0, "landed_state": 1 if view.landed[i] else 2}
        msgs.append(ros.RosMessage(topic["extended_state"], "mavros_msgs/msg/ExtendedState", ns, ext))
    texts = [(float(t[0]), "FCU: PX4 v1.15.2 (rotequil-sim)")]
    up, down = _events(t, view.armed)
    air_up, air_down = _events(t, ~view.landed)
    texts += [(x, "FCU: Armed by external command") for x in up]
    texts += [(x, "FCU: Takeoff detected") for x in air_up]
    texts += [(x, "FCU: Landing detected") for x in air_down]
    texts += [(x, "FCU: Disarmed by landing") for x in down]
    node = f"/{vehicle}/mavros"
    for ts, text in sorted(texts):
        ns = int(view.utc_ns([ts])[0])
        data: dict[str, Any]
        if ros_version == 1:
            data = {"header": ros.header(ns), "level": 2, "name": node, "msg": text}
            msgs.append(ros.RosMessage(topic["rosout"], "rosgraph_msgs/msg/Log", ns, data))
        else:
            stamp = {"sec": ns // 10**9, "nanosec": ns % 10**9}
            data = {"stamp": stamp, "level": 20, "name": node, "msg": text}
            msgs.append(ros.RosMessage(topic["rosout"], "rcl_interfaces/msg/Log", ns, data))
    return msgs


def _ros_span(flight: FlightSim, msgs: Sequence[Any]) -> tuple[float, float]:
    utc0_ns = round(flight.start_utc.timestamp() * 1e6) * 1000
    times = np.array([m.log_time_ns for m in msgs], dtype=np.int64)
    return float(times.min() - utc0_ns) / 1e9, float(times.max() - utc0_ns) / 1e9


def _write_ros_logs(
    flight: FlightSim,
    out_dir: Path,
    stem: str,
    vehicles: Sequence[str],
    *,
    fmt: FormatName,
    suffix: str,
    ros_version: RosVersion,
    storage: Literal["sqlite3", "mcap"] = "sqlite3",
) -> list[WrittenLog]:
    from . import ros_writers as ros

    out = []
    for name in vehicles:
        msgs = ros_vehicle_messages(flight, name, ros_version=ros_version)
        path = out_dir / f"{stem}_{name}{suffix}"
        if fmt == "mcap":
            ros.write_mcap_ros2(path, msgs)
        elif fmt == "ros1":
            ros.write_ros1_bag(path, msgs)
        else:
            if path.exists():
                shutil.rmtree(path)
            ros.write_ros2_bag(path, msgs, storage=storage)
        start, end = _ros_span(flight, msgs)
        out.append(WrittenLog(path, fmt, "vehicle", name, start, end))
    return out


def write_mcap_logs(flight: FlightSim, out_dir: Path, stem: str, vehicles: Sequence[str]) -> list[WrittenLog]:
    """Write one ROS 2 MCAP recording (``{stem}_{vehicle}.mcap``) per vehicle.

    Parameters are as for :func:`write_dataflash_logs`.

    Returns
    -------
    list of WrittenLog
    """
    return _write_ros_logs(flight, out_dir, stem, vehicles, fmt="mcap", suffix=".mcap", ros_version=2)


def write_bag_logs(flight: FlightSim, out_dir: Path, stem: str, vehicles: Sequence[str]) -> list[WrittenLog]:
    """Write one ROS 1 bag (``{stem}_{vehicle}.bag``) per vehicle.

    Parameters are as for :func:`write_dataflash_logs`.

    Returns
    -------
    list of WrittenLog
    """
    return _write_ros_logs(flight, out_dir, stem, vehicles, fmt="ros1", suffix=".bag", ros_version=1)


def write_ros2_logs(
    flight: FlightSim,
    out_dir: Path,
    stem: str,
    vehicles: Sequence[str],
    *,
    storage: Literal["sqlite3", "mcap"] = "sqlite3",
) -> list[WrittenLog]:
    """Write one ROS 2 bag directory (``{stem}_{vehicle}/``) per vehicle; an existing one is replaced.

    Parameters
    ----------
    flight, out_dir, stem, vehicles
        As for :func:`write_dataflash_logs`.
    storage : {"sqlite3", "mcap"}
        Storage plugin: ``metadata.yaml`` with a ``.db3`` (default) or an ``.mcap`` file.

    Returns
    -------
    list of WrittenLog
    """
    return _write_ros_logs(
        flight, out_dir, stem, vehicles, fmt="ros2", suffix="", ros_version=2, storage=storage
    )
