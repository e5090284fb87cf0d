"""Three-mass dynamics: two quadrotors and a point-mass payload on stiff spring-damper tethers.

The paper's eqs. quad_dyn, payload_dyn and tether_dyn, in the world frame E (ENU, z up,
g = [0, 0, −g]), for quadrotor i = 1, 2 at x_i and the payload at x_p::

    m_q ẍ_i = T_i + m_q g + f_d,i − F_i r̂_i
    m_p ẍ_p = m_p g + f_d,p + Σ_i F_i r̂_i
    F_i     = max(0, k_T (‖r_i‖ − ℓ) + c_T d‖r_i‖/dt),    r_i = x_i − x_p

(a tether pulls but never pushes, so it may go slack on the ground). Beyond the paper:

* **Thrust response.** Each vehicle's thrust *vector* T_i follows its command with a first-order
  lag, ``dT_i/dt = (T_cmd,i − T_i) / τ``: the attitude loop and the rotors together, fast compared
  with the position loop (the paper's separation of time scales). The attitude is the rotation
  that points body z along T_i (see :func:`attitude_from_thrust`).
* **Drag.** Quadrotor: rotor drag plus airframe drag, ``f_d = −(c_lin v + k_quad ‖v‖ v)``;
  payload: ``f_d = −k_quad,p ‖v‖ v``. Still air.
* **Ground.** A spring-damper floor at z = 0 with viscous friction, so the system can rest on
  the ground before take-off and after landing.
* **Disturbance.** An external force per body (gusts, tether swing the model does not have),
  given by the caller, held constant over one integration interval.

The state is a flat float64 vector of 24 numbers::

    [x_p, x_1, x_2 (3 each, m) | v_p, v_1, v_2 (3 each, m/s) | T_1, T_2 (3 each, N)]

integrated by :func:`rk4_steps`, a fixed-step classical Runge–Kutta on :func:`make_scalar_rhs`
(plain float arithmetic). Measured on 20 s of rotating flight at β = 60°: six steps per 50 Hz
control interval take 0.4 s of CPU and stay within 0.03 mm of a 48-step reference, while
:func:`scipy.integrate.solve_ivp` restarted at every control update takes 1.8 s (LSODA) to
2.7 s (RK45) at tight tolerances; ``tests/sim/test_dynamics.py`` checks the two agree.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..model.params import SystemParams

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "N_STATE",
    "DynamicsParams",
    "Rhs",
    "ThreeMassDynamics",
    "attitude_from_thrust",
    "make_scalar_rhs",
    "rk4_steps",
    "rotation_to_quaternion",
]

#: Length of the state vector.
N_STATE = 24
#: Rows of the body blocks: payload, quad1, quad2.
PAYLOAD, QUAD1, QUAD2 = 0, 1, 2


@dataclass(frozen=True, slots=True)
class DynamicsParams:
    """Physical constants of the simulated system beyond :class:`SystemParams`.

    Attributes
    ----------
    system : SystemParams
        Masses, tether length ℓ (the rest length of each tether) and g.
    tether_stiffness_n_m : float
        k_T (N/m); 3000 N/m stretches a tether by 2 mm under the 5.9 N of β = 60°.
    tether_damping_n_s_m : float
        c_T (N s/m).
    quad_drag_linear_n_s_m : float
        Rotor (induced) drag of a quadrotor, linear in speed (N s/m).
    quad_drag_quadratic_kg_m : float
        Airframe drag of a quadrotor, ½ ρ C_D A (kg/m).
    payload_drag_quadratic_kg_m : float
        Payload drag, ½ ρ C_D A (kg/m).
    thrust_time_constant_s : float
        τ of the first-order thrust-vector response (s).
    ground_stiffness_n_m, ground_damping_n_s_m : float
        Floor contact spring (N/m) and damper (N s/m), per body.
    ground_friction_n_s_m : float
        Viscous friction of a body touching the floor (N s/m).
    """

    system: SystemParams = field(default_factory=SystemParams)
    tether_stiffness_n_m: float = 3000.0
    tether_damping_n_s_m: float = 12.0
    quad_drag_linear_n_s_m: float = 0.10
    quad_drag_quadratic_kg_m: float = 0.03
    payload_drag_quadratic_kg_m: float = 0.01
    thrust_time_constant_s: float = 0.05
    ground_stiffness_n_m: float = 3000.0
    ground_damping_n_s_m: float = 60.0
    ground_friction_n_s_m: float = 6.0

    def quad_drag_n(self, velocity_m_s: FloatArray) -> FloatArray:
        """Drag force on a quadrotor (N) at velocity (..., 3) m/s in still air."""
        v = np.asarray(velocity_m_s, dtype=np.float64)
        speed = np.linalg.norm(v, axis=-1, keepdims=True)
        return np.asarray(-(self.quad_drag_linear_n_s_m + self.quad_drag_quadratic_kg_m * speed) * v)

    def payload_drag_n(self, velocity_m_s: FloatArray) -> FloatArray:
        """Drag force on the payload (N) at velocity (..., 3) m/s in still air."""
        v = np.asarray(velocity_m_s, dtype=np.float64)
        speed = np.linalg.norm(v, axis=-1, keepdims=True)
        return np.asarray(-self.payload_drag_quadratic_kg_m * speed * v)


class ThreeMassDynamics:
    """The right-hand side of the three-mass system, with its constants bound once.

    Parameters
    ----------
    params : DynamicsParams
        The physical constants.
    ground : bool, optional
        Include the floor at z = 0 (default); the controller's linear model leaves it out.

    Examples
    --------
    The payload hanging at rest under two vehicles holding the static equilibrium stays put:

    >>> import numpy as np
    >>> dyn = ThreeMassDynamics(DynamicsParams(), ground=False)
    >>> y = dyn.static_hover_state(45.0, altitude_m=1.0)
    >>> float(np.abs(dyn.derivative(y, y[18:].reshape(2, 3), np.zeros((3, 3)))[9:18]).max()) < 1e-9
    True
    """

    def __init__(self, params: DynamicsParams, *, ground: bool = True) -> None:
        self.params = params
        self.ground = ground
        s = params.system
        self._m = np.array([s.payload_mass_kg, s.quad_mass_kg, s.quad_mass_kg])[:, None]
        self._g = np.array([0.0, 0.0, -s.g_m_s2])

    def tether_tension_n(self, y: FloatArray) -> FloatArray:
        """Tension of the two tethers (N) in state ``y``."""
        pos = y[0:9].reshape(3, 3)
        vel = y[9:18].reshape(3, 3)
        d = pos[1:] - pos[0]
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        unit = d / length[:, None]
        rate = np.einsum("ij,ij->i", vel[1:] - vel[0], unit)
        p = self.params
        tension = p.tether_stiffness_n_m * (length - p.system.tether_length_m) + p.tether_damping_n_s_m * rate
        return np.asarray(np.maximum(tension, 0.0), dtype=np.float64)

    def forces_n(self, y: FloatArray, disturbance_n: FloatArray) -> FloatArray:
        """External forces (3, 3) on payload, quad1, quad2 (N): gravity, drag, tethers, floor, disturbance."""
        p = self.params
        pos = y[0:9].reshape(3, 3)
        vel = y[9:18].reshape(3, 3)
        thrust = y[18:24].reshape(2, 3)
        d = pos[1:] - pos[0]
        length = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
        unit = d / length[:, None]
        dv = vel[1:] - vel[0]
        rate = dv[:, 0] * unit[:, 0] + dv[:, 1] * unit[:, 1] + dv[:, 2] * unit[:, 2]
        tension = p.tether_stiffness_n_m * (length - p.system.tether_length_m) + p.tether_damping_n_s_m * rate
        pull = np.maximum(tension, 0.0)[:, None] * unit
        speed = np.sqrt(vel[:, 0] * vel[:, 0] + vel[:, 1] * vel[:, 1] + vel[:, 2] * vel[:, 2])
        force = self._m * self._g + disturbance_n
        force[0] += pull[0] + pull[1] - p.payload_drag_quadratic_kg_m * speed[0] * vel[0]
        drag_q = (p.quad_drag_linear_n_s_m + p.quad_drag_quadratic_kg_m * speed[1:])[:, None]
        force[1:] += thrust - pull - drag_q * vel[1:]
        if self.ground:
            below = pos[:, 2] < 0.0
            if below.any():
                for j in np.flatnonzero(below):
                    normal = -p.ground_stiffness_n_m * pos[j, 2] - p.ground_damping_n_s_m * vel[j, 2]
                    force[j, 2] += max(normal, 0.0)
                    force[j, 0] -= p.ground_friction_n_s_m * vel[j, 0]
                    force[j, 1] -= p.ground_friction_n_s_m * vel[j, 1]
        return np.asarray(force, dtype=np.float64)

    def derivative(self, y: FloatArray, thrust_cmd_n: FloatArray, disturbance_n: FloatArray) -> FloatArray:
        """dy/dt for state ``y`` (24,), thrust commands (2, 3) N and disturbance forces (3, 3) N."""
        out = np.empty(N_STATE)
        out[0:9] = y[9:18]
        out[9:18] = (self.forces_n(y, disturbance_n) / self._m).ravel()
        out[18:24] = ((thrust_cmd_n - y[18:24].reshape(2, 3)) / self.params.thrust_time_constant_s).ravel()
        return out

    def static_hover_state(self, beta_deg: float, *, altitude_m: float) -> FloatArray:
        """State of the static equilibrium at β with the payload at ``altitude_m``, thrust already settled.

        The tethers are at the length that carries the equilibrium tension, so the state is an
        exact equilibrium of these dynamics (without the floor).
        """
        s = self.params.system
        beta = np.radians(beta_deg)
        tension = s.payload_mass_kg * s.g_m_s2 / (2.0 * np.cos(beta))
        length = s.tether_length_m + tension / self.params.tether_stiffness_n_m
        y = np.zeros(N_STATE)
        y[0:3] = [0.0, 0.0, altitude_m]
        for k, sign in ((1, 1.0), (2, -1.0)):
            r_hat = np.array([sign * np.sin(beta), 0.0, np.cos(beta)])
            y[3 * k : 3 * k + 3] = y[0:3] + length * r_hat
            y[18 + 3 * (k - 1) : 21 + 3 * (k - 1)] = tension * r_hat - s.quad_mass_kg * self._g
        return y


Rhs = Callable[[Sequence[float], Sequence[float], Sequence[float]], tuple[float, ...]]


def make_scalar_rhs(params: DynamicsParams, *, ground: bool = True) -> Rhs:
    """The right-hand side as plain float arithmetic: ``rhs(y, thrust_cmd, disturbance) -> dy/dt``.

    The same equations as :meth:`ThreeMassDynamics.derivative`, unrolled over the 24 state
    components, because numpy's per-call overhead on 3-vectors dominates at this size: about
    8 µs per evaluation against about 100 µs.

    Parameters
    ----------
    params : DynamicsParams
        The physical constants.
    ground : bool, optional
        Include the floor at z = 0.

    Returns
    -------
    callable
        ``rhs(y, u, d)`` with ``y`` the 24-state, ``u`` the two thrust commands
        ``[Tx1, Ty1, Tz1, Tx2, Ty2, Tz2]`` (N) and ``d`` the disturbance forces on payload,
        quad1, quad2 (9 numbers, N); returns dy/dt as a tuple of 24 floats.
    """
    s = params.system
    mp, mq, g = s.payload_mass_kg, s.quad_mass_kg, s.g_m_s2
    k, c, l0 = params.tether_stiffness_n_m, params.tether_damping_n_s_m, s.tether_length_m
    clin, cq, cqp = (
        params.quad_drag_linear_n_s_m,
        params.quad_drag_quadratic_kg_m,
        params.payload_drag_quadratic_kg_m,
    )
    kg, cg, cf = params.ground_stiffness_n_m, params.ground_damping_n_s_m, params.ground_friction_n_s_m
    inv_mp, inv_mq, inv_tau = 1.0 / mp, 1.0 / mq, 1.0 / params.thrust_time_constant_s
    wp, wq = mp * g, mq * g
    sqrt = math.sqrt

    def rhs(y: Sequence[float], u: Sequence[float], d: Sequence[float]) -> tuple[float, ...]:
        (
            xp, yp, zp, x1, y1, z1, x2, y2, z2,
            vxp, vyp, vzp, vx1, vy1, vz1, vx2, vy2, vz2,
            tx1, ty1, tz1, tx2, ty2, tz2,
        ) = y  # fmt: skip
        dx, dy, dz = x1 - xp, y1 - yp, z1 - zp
        length = sqrt(dx * dx + dy * dy + dz * dz)
        ux1, uy1, uz1 = dx / length, dy / length, dz / length
        f1 = k * (length - l0) + c * ((vx1 - vxp) * ux1 + (vy1 - vyp) * uy1 + (vz1 - vzp) * uz1)
        f1 = f1 if f1 > 0.0 else 0.0
        dx, dy, dz = x2 - xp, y2 - yp, z2 - zp
        length = sqrt(dx * dx + dy * dy + dz * dz)
        ux2, uy2, uz2 = dx / length, dy / length, dz / length
        f2 = k * (length - l0) + c * ((vx2 - vxp) * ux2 + (vy2 - vyp) * uy2 + (vz2 - vzp) * uz2)
        f2 = f2 if f2 > 0.0 else 0.0
        sp = cqp * sqrt(vxp * vxp + vyp * vyp + vzp * vzp)
        s1 = clin + cq * sqrt(vx1 * vx1 + vy1 * vy1 + vz1 * vz1)
        s2 = clin + cq * sqrt(vx2 * vx2 + vy2 * vy2 + vz2 * vz2)
        fxp = f1 * ux1 + f2 * ux2 - sp * vxp + d[0]
        fyp = f1 * uy1 + f2 * uy2 - sp * vyp + d[1]
        fzp = f1 * uz1 + f2 * uz2 - sp * vzp - wp + d[2]
        fx1 = tx1 - f1 * ux1 - s1 * vx1 + d[3]
        fy1 = ty1 - f1 * uy1 - s1 * vy1 + d[4]
        fz1 = tz1 - f1 * uz1 - s1 * vz1 - wq + d[5]
        fx2 = tx2 - f2 * ux2 - s2 * vx2 + d[6]
        fy2 = ty2 - f2 * uy2 - s2 * vy2 + d[7]
        fz2 = tz2 - f2 * uz2 - s2 * vz2 - wq + d[8]
        if ground:
            if zp < 0.0:
                n = -kg * zp - cg * vzp
                fzp += n if n > 0.0 else 0.0
                fxp -= cf * vxp
                fyp -= cf * vyp
            if z1 < 0.0:
                n = -kg * z1 - cg * vz1
                fz1 += n if n > 0.0 else 0.0
                fx1 -= cf * vx1
                fy1 -= cf * vy1
            if z2 < 0.0:
                n = -kg * z2 - cg * vz2
                fz2 += n if n > 0.0 else 0.0
                fx2 -= cf * vx2
                fy2 -= cf * vy2
        return (
            vxp, vyp, vzp, vx1, vy1, vz1, vx2, vy2, vz2,
            fxp * inv_mp, fyp * inv_mp, fzp * inv_mp,
            fx1 * inv_mq, fy1 * inv_mq, fz1 * inv_mq,
            fx2 * inv_mq, fy2 * inv_mq, fz2 * inv_mq,
            (u[0] - tx1) * inv_tau, (u[1] - ty1) * inv_tau, (u[2] - tz1) * inv_tau,
            (u[3] - tx2) * inv_tau, (u[4] - ty2) * inv_tau, (u[5] - tz2) * inv_tau,
        )  # fmt: skip

    return rhs


def rk4_steps(
    rhs: Rhs,
    y: Sequence[float],
    u: Sequence[float],
    d: Sequence[float],
    dt_s: float,
    n_steps: int,
) -> list[float]:
    """Advance ``dy/dt = rhs(y, u, d)`` by ``n_steps`` classical Runge–Kutta steps of ``dt_s`` s.

    ``u`` and ``d`` are held constant (a zero-order hold over one control interval).

    Examples
    --------
    >>> import math
    >>> y = rk4_steps(lambda y, u, d: tuple(-v for v in y), [1.0], [], [], 0.01, 100)
    >>> abs(y[0] - math.exp(-1.0)) < 1e-9
    True
    """
    h, h2, h6 = dt_s, 0.5 * dt_s, dt_s / 6.0
    state = list(y)
    for _ in range(n_steps):
        k1 = rhs(state, u, d)
        k2 = rhs([a + h2 * b for a, b in zip(state, k1)], u, d)  # noqa: B905 - equal lengths by construction
        k3 = rhs([a + h2 * b for a, b in zip(state, k2)], u, d)  # noqa: B905
        k4 = rhs([a + h * b for a, b in zip(state, k3)], u, d)  # noqa: B905
        state = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(state, k1, k2, k3, k4)]  # noqa: B905
    return state


def rotation_to_quaternion(rot: FloatArray) -> FloatArray:
    """Scalar-first unit quaternions (..., 4) with ``w >= 0`` from rotation matrices (..., 3, 3).

    Shepperd's method, robust for every rotation.

    Examples
    --------
    >>> import numpy as np
    >>> rotation_to_quaternion(np.eye(3)).tolist()
    [1.0, 0.0, 0.0, 0.0]
    """
    m = np.asarray(rot, dtype=np.float64)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cand = np.stack(
        [
            1.0 + tr,
            1.0 + 2.0 * m[..., 0, 0] - tr,
            1.0 + 2.0 * m[..., 1, 1] - tr,
            1.0 + 2.0 * m[..., 2, 2] - tr,
        ],
        axis=-1,
    )
    k = np.argmax(cand, axis=-1)
    q = np.empty((*m.shape[:-2], 4))
    s = np.sqrt(np.maximum(np.take_along_axis(cand, k[..., None], axis=-1)[..., 0], 1e-300)) * 2.0
    w_, x_, y_, z_ = 0, 1, 2, 3
    m21_12 = m[..., 2, 1] - m[..., 1, 2]
    m02_20 = m[..., 0, 2] - m[..., 2, 0]
    m10_01 = m[..., 1, 0] - m[..., 0, 1]
    m01p10 = m[..., 0, 1] + m[..., 1, 0]
    m02p20 = m[..., 0, 2] + m[..., 2, 0]
    m12p21 = m[..., 1, 2] + m[..., 2, 1]
    q0 = np.stack([s / 4, m21_12 / s, m02_20 / s, m10_01 / s], axis=-1)
    q1 = np.stack([m21_12 / s, s / 4, m01p10 / s, m02p20 / s], axis=-1)
    q2 = np.stack([m02_20 / s, m01p10 / s, s / 4, m12p21 / s], axis=-1)
    q3 = np.stack([m10_01 / s, m02p20 / s, m12p21 / s, s / 4], axis=-1)
    q = np.where((k == w_)[..., None], q0, q)
    q = np.where((k == x_)[..., None], q1, q)
    q = np.where((k == y_)[..., None], q2, q)
    q = np.where((k == z_)[..., None], q3, q)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.asarray(np.where(q[..., :1] < 0.0, -q, q), dtype=np.float64)


def attitude_from_thrust(thrust_n: FloatArray, heading_rad: FloatArray, *, idle_n: float = 0.2) -> FloatArray:
    """Attitude quaternions (FLU body → ENU world) that point body z along the thrust.

    Body x is the heading direction ``(cos ψ, sin ψ, 0)`` projected onto the plane normal to
    the thrust (no roll about the thrust axis). Below ``idle_n`` of thrust the vehicle is
    taken as level (resting on its legs), with a smooth blend towards the thrust direction.

    Parameters
    ----------
    thrust_n : numpy.ndarray, shape (n, 3)
        Thrust vectors in ENU (N).
    heading_rad : numpy.ndarray, shape (n,)
        Desired heading of body x, counter-clockwise from east (rad).
    idle_n : float, optional
        Thrust below which the attitude is level (N).

    Returns
    -------
    numpy.ndarray, shape (n, 4)
        Scalar-first quaternions with ``w >= 0``.

    Examples
    --------
    >>> import numpy as np
    >>> q = attitude_from_thrust(np.array([[0.0, 0.0, 9.81]]), np.array([np.pi / 2]))
    >>> np.round(q, 6).tolist()  # level, facing north: 90 deg yaw
    [[0.707107, 0.0, 0.0, 0.707107]]
    """
    t = np.asarray(thrust_n, dtype=np.float64)
    mag = np.linalg.norm(t, axis=-1, keepdims=True)
    up = np.array([0.0, 0.0, 1.0])
    blend = np.clip(mag / idle_n, 0.0, 1.0)
    z = blend * t / np.maximum(mag, 1e-12) + (1.0 - blend) * up
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    psi = np.asarray(heading_rad, dtype=np.float64)
    h = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], axis=-1)
    x = h - np.sum(h * z, axis=-1, keepdims=True) * z
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    rot = np.stack([x, y, z], axis=-1)  # columns: body axes in world coordinates
    return rotation_to_quaternion(rot)
