"""LQR position control of the formation in the rotating control frame C (the paper's Section "Control").

The frame C has its origin at the payload's desired position x_C and turns about the vertical
at ω_C; its orientation is a rotation θ about z. The controller's state is the paper's
s ∈ R¹⁸ — positions and velocities of payload, quad1 and quad2 relative to E, in C components —
and its input u ∈ R⁶ the two thrust vectors in C. The LQR is designed on the dynamics of
:mod:`rotequil_logs.sim.dynamics` (tethers as stiff springs, drag, no floor, thrust applied
instantly) linearised about the equilibrium at (β, ω_C), written in C::

    d/dt x^C = v^C − ω × x^C
    d/dt v^C = a(x^C, v^C, u) − ω × v^C

with the paper's weights Q = diag(Q_p, Q_1, Q_2), Q_j = diag(Q_x, Q_v), Q_x = 5 I, Q_v = 0 and
R = diag(1.2, 1.2, 1) per vehicle, solved with :func:`scipy.linalg.solve_continuous_are`.
Because the linearisation depends on ω_C, the gain is scheduled: computed at a few rates from 0
to the hover rate and interpolated linearly in between (the spin-up ramp passes through them).

The command is the feed-forward thrust of the reference trajectory plus the LQR feedback::

    T_i = m_q a_ref,i − m_q g − f_d(v_ref,i) + λ F_ff r̂_ref,i  −  R_C^E K (s − s_ref)

where F_ff = m_p (g + a_ref,p,z) / (2 cos β) is the tether tension that carries (and
accelerates) the payload, λ ∈ [0, 1] the share of the payload the tethers carry (0 while it
rests on the ground) and f_d the drag model (the controller knows the drag, so it flies the
reference without a lag). Commands are limited to a maximum thrust and tilt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .dynamics import DynamicsParams, ThreeMassDynamics

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "FormationController",
    "FormationGeometry",
    "LqrWeights",
    "Reference",
    "formation_geometry",
    "linearize",
    "lqr_gain",
]


@dataclass(frozen=True, slots=True)
class LqrWeights:
    """LQR weights, the paper's by default.

    Attributes
    ----------
    position : float
        Q_x, the weight on each position component (1/m²·…); paper: 5.
    velocity : float
        Q_v, the weight on each velocity component; paper: 0.
    thrust : tuple of float
        R_T, the weights on the thrust components (x, y, z in C); paper: (1.2, 1.2, 1).
    """

    position: float = 5.0
    velocity: float = 0.0
    thrust: tuple[float, float, float] = (1.2, 1.2, 1.0)

    def q_matrix(self) -> FloatArray:
        """Q (18 × 18) for the state [x_p, v_p, x_1, v_1, x_2, v_2]."""
        block = [self.position] * 3 + [self.velocity] * 3
        return np.diag(block * 3).astype(np.float64)

    def r_matrix(self) -> FloatArray:
        """R (6 × 6) for the input [T_1, T_2]."""
        return np.diag(list(self.thrust) * 2).astype(np.float64)


@dataclass(frozen=True, slots=True)
class FormationGeometry:
    """Where the bodies sit in C at the equilibrium for β.

    Attributes
    ----------
    beta_deg : float
        Tether angle from vertical (deg).
    tension_n : float
        Equilibrium tension of each tether, m_p g / (2 cos β) (N).
    loaded_length_m : float
        Tether length under that tension, ℓ + F / k_T (m): the reference keeps the tethers at
        this length, so the reference is an exact equilibrium of the spring model.
    offsets_c_m : numpy.ndarray, shape (3, 3)
        Payload, quad1, quad2 positions relative to the payload in C (m): quad1 at
        ℓ'(sin β, 0, cos β), quad2 at ℓ'(−sin β, 0, cos β).
    """

    beta_deg: float
    tension_n: float
    loaded_length_m: float
    offsets_c_m: FloatArray


def formation_geometry(params: DynamicsParams, beta_deg: float) -> FormationGeometry:
    """The equilibrium geometry at β (see :class:`FormationGeometry`).

    Examples
    --------
    >>> g = formation_geometry(DynamicsParams(), 60.0)
    >>> round(g.tension_n, 3), round(g.loaded_length_m, 5)
    (5.886, 1.00196)
    """
    s = params.system
    beta = np.radians(beta_deg)
    tension = s.payload_mass_kg * s.g_m_s2 / (2.0 * np.cos(beta))
    length = s.tether_length_m + tension / params.tether_stiffness_n_m
    offsets = np.array(
        [[0.0, 0.0, 0.0], [np.sin(beta), 0.0, np.cos(beta)], [-np.sin(beta), 0.0, np.cos(beta)]]
    )
    return FormationGeometry(float(beta_deg), float(tension), float(length), offsets * length)


def _equilibrium_c(
    params: DynamicsParams, geometry: FormationGeometry, omega_rad_s: float
) -> tuple[FloatArray, FloatArray]:
    """Equilibrium state (positions (3,3), velocities (3,3)) and thrust (2,3) in C at ω."""
    s = params.system
    w = np.array([0.0, 0.0, omega_rad_s])
    pos = geometry.offsets_c_m.copy()
    vel = np.cross(w, pos)
    g = np.array([0.0, 0.0, -s.g_m_s2])
    thrust = np.zeros((2, 3))
    for i in (1, 2):
        r_hat = pos[i] / np.linalg.norm(pos[i])
        accel = -(omega_rad_s**2) * np.array([pos[i, 0], pos[i, 1], 0.0])
        thrust[i - 1] = s.quad_mass_kg * (accel - g) - params.quad_drag_n(vel[i]) + geometry.tension_n * r_hat
    return np.concatenate([pos.ravel(), vel.ravel()]), thrust


def _paper_order() -> npt.NDArray[np.intp]:
    """Index map from the paper's state [x_p, v_p, x_1, v_1, x_2, v_2] into [x_p, x_1, x_2, v_p, v_1, v_2]."""
    idx = []
    for body in range(3):
        idx += [3 * body + k for k in range(3)]
        idx += [9 + 3 * body + k for k in range(3)]
    return np.array(idx, dtype=np.intp)


def linearize(
    params: DynamicsParams, geometry: FormationGeometry, omega_rad_s: float, *, step: float = 1e-6
) -> tuple[FloatArray, FloatArray]:
    """Linear model (A, B) of the three-mass system in C about the equilibrium at (β, ω_C).

    Central finite differences of the C-frame dynamics (see the module docstring), with the
    thrust applied instantly and without the floor.

    Parameters
    ----------
    params : DynamicsParams
        The system.
    geometry : FormationGeometry
        The equilibrium geometry (β).
    omega_rad_s : float
        Formation rate ω_C (rad/s).
    step : float, optional
        Finite-difference step (m, m/s, N).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        A (18 × 18) and B (18 × 6) for the paper's state order [x_p, v_p, x_1, v_1, x_2, v_2]
        and input [T_1, T_2] (C components).
    """
    dyn = ThreeMassDynamics(params, ground=False)
    w = np.array([0.0, 0.0, omega_rad_s])
    zero = np.zeros((3, 3))

    def f(z: FloatArray, u: FloatArray) -> FloatArray:
        pos = z[0:9].reshape(3, 3)
        vel = z[9:18].reshape(3, 3)
        y = np.concatenate([z, u])
        acc = dyn.forces_n(y, zero) / dyn._m
        return np.concatenate([(vel - np.cross(w, pos)).ravel(), (acc - np.cross(w, vel)).ravel()])

    z0, u0 = _equilibrium_c(params, geometry, omega_rad_s)
    u0 = u0.ravel()
    a = np.empty((18, 18))
    for j in range(18):
        dz = np.zeros(18)
        dz[j] = step
        a[:, j] = (f(z0 + dz, u0) - f(z0 - dz, u0)) / (2 * step)
    b = np.empty((18, 6))
    for j in range(6):
        du = np.zeros(6)
        du[j] = step
        b[:, j] = (f(z0, u0 + du) - f(z0, u0 - du)) / (2 * step)
    order = _paper_order()
    return a[np.ix_(order, order)], b[order, :]


def lqr_gain(a: FloatArray, b: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
    """The LQR gain K = R⁻¹ Bᵀ P from the continuous algebraic Riccati equation.

    Parameters
    ----------
    a, b : numpy.ndarray
        The linear model dx/dt = A x + B u.
    q, r : numpy.ndarray
        State and input weights of J = ∫ xᵀ Q x + uᵀ R u dt.

    Returns
    -------
    numpy.ndarray
        K, so that u = −K x.

    Examples
    --------
    A 1 kg double integrator with the paper's Q_x = 5, Q_v = 0 and R = 1 gets
    K = [√5, √(2√5)]:

    >>> import numpy as np
    >>> k = lqr_gain(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
    ...              np.diag([5.0, 0.0]), np.array([[1.0]]))
    >>> np.round(k, 4).tolist()
    [[2.2361, 2.1147]]
    """
    from scipy.linalg import solve_continuous_are

    p = solve_continuous_are(a, b, q, r)
    return np.asarray(np.linalg.solve(r, b.T @ p), dtype=np.float64)


@dataclass(frozen=True, slots=True)
class Reference:
    """The reference trajectory at one instant, in E.

    Attributes
    ----------
    position_m : numpy.ndarray, shape (3, 3)
        Desired positions of payload, quad1, quad2 (m).
    velocity_m_s : numpy.ndarray, shape (3, 3)
        Desired velocities (m/s).
    accel_m_s2 : numpy.ndarray, shape (3, 3)
        Desired accelerations (m/s²).
    theta_rad : float
        Orientation of C about z (rad).
    omega_rad_s : float
        Formation rate ω_C (rad/s).
    load : float
        Share of the payload carried by the tethers in the feed-forward, λ ∈ [0, 1].
    motors_on : bool
        False while the motors are stopped or idling on the ground: the command is then the
        idle thrust straight up.
    """

    position_m: FloatArray
    velocity_m_s: FloatArray
    accel_m_s2: FloatArray
    theta_rad: float
    omega_rad_s: float
    load: float
    motors_on: bool


class FormationController:
    """The paper's LQR about the rotating equilibrium, gain-scheduled in ω_C.

    Parameters
    ----------
    params : DynamicsParams
        The system the controller is designed for (its own model: the same as simulated).
    beta_deg : float
        Reference tether angle (deg).
    omega_max_rad_s : float
        Highest formation rate flown (the hover rate; 0 for a static flight).
    weights : LqrWeights, optional
        The LQR weights; the paper's by default.
    schedule_points : int, optional
        Number of rates in [0, omega_max] at which the gain is computed.
    max_thrust_n : float, optional
        Thrust limit of one vehicle (N).
    max_tilt_deg : float, optional
        Tilt limit of the thrust command from vertical (deg).

    Attributes
    ----------
    geometry : FormationGeometry
        The equilibrium geometry at β.
    omegas_rad_s : numpy.ndarray
        The scheduling rates.
    gains : numpy.ndarray, shape (n, 6, 18)
        K at each scheduling rate.
    """

    def __init__(
        self,
        params: DynamicsParams,
        beta_deg: float,
        omega_max_rad_s: float,
        *,
        weights: LqrWeights | None = None,
        schedule_points: int = 7,
        max_thrust_n: float = 22.0,
        max_tilt_deg: float = 40.0,
    ) -> None:
        self.params = params
        self.weights = LqrWeights() if weights is None else weights
        self.geometry = formation_geometry(params, beta_deg)
        n = 1 if omega_max_rad_s <= 0.0 else max(2, schedule_points)
        self.omegas_rad_s = np.linspace(0.0, max(omega_max_rad_s, 0.0), n)
        self.gains = np.stack(
            [
                lqr_gain(
                    *linearize(params, self.geometry, float(w)),
                    self.weights.q_matrix(),
                    self.weights.r_matrix(),
                )
                for w in self.omegas_rad_s
            ]
        )
        self.max_thrust_n = max_thrust_n
        self._tan_tilt = float(np.tan(np.radians(max_tilt_deg)))
        s = params.system
        self._mq, self._mp, self._g = s.quad_mass_kg, s.payload_mass_kg, s.g_m_s2
        self._cos_beta = float(np.cos(np.radians(beta_deg)))
        self._order = _paper_order()

    def gain(self, omega_rad_s: float) -> FloatArray:
        """K (6 × 18) at ω_C, interpolated linearly between the scheduling rates."""
        w = self.omegas_rad_s
        if w.size == 1 or omega_rad_s <= w[0]:
            return np.asarray(self.gains[0])
        if omega_rad_s >= w[-1]:
            return np.asarray(self.gains[-1])
        j = int(np.searchsorted(w, omega_rad_s)) - 1
        f = (omega_rad_s - w[j]) / (w[j + 1] - w[j])
        return np.asarray((1.0 - f) * self.gains[j] + f * self.gains[j + 1])

    def feedforward_n(self, ref: Reference) -> FloatArray:
        """Feed-forward thrust (2, 3) in E for the reference (N)."""
        g = np.array([0.0, 0.0, -self._g])
        tension = ref.load * self._mp * (self._g + ref.accel_m_s2[0, 2]) / (2.0 * self._cos_beta)
        out = np.empty((2, 3))
        for i in (1, 2):
            r = ref.position_m[i] - ref.position_m[0]
            r_hat = r / np.linalg.norm(r)
            out[i - 1] = (
                self._mq * (ref.accel_m_s2[i] - g)
                - self.params.quad_drag_n(ref.velocity_m_s[i])
                + tension * r_hat
            )
        return out

    def command_n(
        self,
        y: FloatArray,
        ref: Reference,
        *,
        ff_ref: Reference | None = None,
        idle_thrust_n: float = 0.0,
    ) -> FloatArray:
        """Thrust commands (2, 3) in E for state ``y`` (24,) and the reference (N).

        Parameters
        ----------
        y : numpy.ndarray
            The simulator state (see :mod:`rotequil_logs.sim.dynamics`).
        ref : Reference
            The reference at this instant (for the feedback).
        ff_ref : Reference, optional
            The reference the feed-forward is computed from; by default ``ref``. Passing the
            reference a little ahead (the thrust time constant plus half a control interval)
            cancels the lag of the thrust response and of the zero-order hold, which would
            otherwise leave a steady error in the rotating formation (the drag compensation
            turns with the vehicles).
        idle_thrust_n : float, optional
            Thrust straight up while the motors are not flying (``ref.motors_on`` false).
        """
        if not ref.motors_on:
            out = np.zeros((2, 3))
            out[:, 2] = idle_thrust_n
            return out
        c, s = np.cos(ref.theta_rad), np.sin(ref.theta_rad)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # C -> E
        pos_err = (y[0:9].reshape(3, 3) - ref.position_m) @ rot  # rows: R^T e
        vel_err = (y[9:18].reshape(3, 3) - ref.velocity_m_s) @ rot
        err = np.concatenate([pos_err.ravel(), vel_err.ravel()])[self._order]
        u_c = -(self.gain(ref.omega_rad_s) @ err).reshape(2, 3)
        cmd = self.feedforward_n(ref if ff_ref is None else ff_ref) + u_c @ rot.T
        return self._limit(cmd)

    def _limit(self, cmd: FloatArray) -> FloatArray:
        out = cmd.copy()
        for i in range(2):
            tz = max(out[i, 2], 0.0)
            horiz = float(np.hypot(out[i, 0], out[i, 1]))
            limit = self._tan_tilt * tz
            if horiz > limit:
                scale = limit / horiz if horiz > 0.0 else 0.0
                out[i, 0] *= scale
                out[i, 1] *= scale
            out[i, 2] = tz
            mag = float(np.linalg.norm(out[i]))
            if mag > self.max_thrust_n:
                out[i] *= self.max_thrust_n / mag
        return out
