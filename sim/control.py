"""Control: a geometric velocity-tracking controller, the rotor mixer and the motor lag.

Before the flip the controller holds the launch velocity (gains from sim.params):

    F = m g z + K (v_d - v)                    [N], K = diag(KD_XY, KD_XY, KD_Z) N/(m/s)
    b3_d = F/|F|, yaw 0;  e_R = vee(R_dᵀ R - Rᵀ R_d)/2
    M = -R_KP e_R - R_KD ω                     [N m];  thrust T = F · (R z)

(the KP gains act on position error, which velocity tracking does not use.)  A force may
be fed forward: a launch from hover (``LaunchProfile``) feeds its set-point's m a forward,
and the rotor drag (``rotor_drag_n``, Förster 2015) is cancelled as the Crazyflie's
integral terms cancel it in steady flight.  The mixer
turns (T, Mx, My, Mz) into four rotor thrusts, each clipped to [0, MAX_THRUST_N]; the
flip asks for a pitch moment with no collective thrust, which the mixer can only
approximate with thrusts >= 0, as on the real vehicle.  Rotors follow their commands
with a first-order lag of 0.05 s rising and 0.15 s falling.  The controller runs at
500 Hz, every CONTROL_SUBSTEPS physics steps, as the Crazyflie's attitude loop does.
"""

from __future__ import annotations

import math

import numpy as np

from sim import params as P

CONTROL_SUBSTEPS = 4  # 500 Hz at the 0.5 ms physics step

# Rotor layout (sim/model.py): positions (±ARM, ±ARM), spin alternating.
ROTOR_XY = np.array([(1, 1), (-1, 1), (-1, -1), (1, -1)], dtype=float) * P.ARM_M
ROTOR_SPIN = np.array([1.0, -1.0, 1.0, -1.0])
# Rows: thrust T, Mx = Σ y f, My = -Σ x f, Mz = -Σ spin k f (the drag torque's sign in model.py).
MIX = np.vstack([np.ones(4), ROTOR_XY[:, 1], -ROTOR_XY[:, 0], -ROTOR_SPIN * P.TORQUE_RATIO_M])
UNMIX = np.linalg.inv(MIX)


def rotor_thrusts(thrust_n: float, moment_n_m) -> np.ndarray:
    """Per-rotor thrusts [N] for a collective thrust and body moment, clipped to the motors' range."""
    return np.array(rotor_thrust_list(thrust_n, moment_n_m))


def rotor_thrust_list(thrust_n: float, moment_n_m) -> list[float]:
    """:func:`rotor_thrusts` as a list of floats, the same values (sim.vehicle's per-step form)."""
    mx, my, mz = moment_n_m.tolist() if isinstance(moment_n_m, np.ndarray) else map(float, moment_n_m)
    return [min(max(a * thrust_n + b * mx + c * my + d * mz, 0.0), MAX_THRUST_N) for a, b, c, d in UNMIX_ROWS]


UNMIX_ROWS = tuple(tuple(row) for row in UNMIX.tolist())
GAIN_XY, GAIN_Z = P.KD_XY, P.KD_Z
WEIGHT_N = P.MASS_KG * P.GRAVITY_M_S2
MAX_THRUST_N = P.MAX_THRUST_N


def velocity_control(rotation: np.ndarray, velocity: np.ndarray, body_rates: np.ndarray,
                     velocity_wanted: np.ndarray, force_ff=(0.0, 0.0, 0.0)) -> tuple[float, np.ndarray]:
    """(collective thrust [N], body moment [N m]) that track ``velocity_wanted`` [m/s], with
    ``force_ff`` [N, world] fed forward (the launch's m a, less the rotor drag).  Yaw is
    held at 0 (b1 in the x-z plane).  :func:`velocity_control_floats` computes it."""
    r = rotation.tolist()
    thrust, moment = velocity_control_floats(r[0] + r[1] + r[2], velocity.tolist(), body_rates.tolist(),
                                             np.asarray(velocity_wanted, dtype=float).tolist(), force_ff)
    return thrust, np.array(moment)


R_KP, R_KD = P.R_KP, P.R_KD


def velocity_control_floats(r: list[float], velocity, rates, velocity_wanted,
                            force_ff=(0.0, 0.0, 0.0)) -> tuple[float, tuple[float, float, float]]:
    """:func:`velocity_control` on floats: ``r`` the rotation's nine entries row by row,
    the vectors as three floats each; the moment comes back as three floats.

    Written out in floats: at 500 Hz this runs 5 times a frame, and NumPy's per-call
    overhead on 3-vectors was most of its cost."""
    vx, vy, vz = velocity
    wx, wy, wz = velocity_wanted
    fx = GAIN_XY * (wx - vx) + force_ff[0]
    fy = GAIN_XY * (wy - vy) + force_ff[1]
    fz = WEIGHT_N + GAIN_Z * (wz - vz) + force_ff[2]
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    b3 = (fx / norm, fy / norm, fz / norm)
    b2 = (0.0, b3[2], -b3[1])  # b3 × x
    norm = math.sqrt(b2[1] * b2[1] + b2[2] * b2[2])
    b2 = (0.0, b2[1] / norm, b2[2] / norm)
    b1 = (b2[1] * b3[2] - b2[2] * b3[1], b2[2] * b3[0], -b2[1] * b3[0])  # b2 × b3
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    # e_R = ½ vee(R_dᵀ R − Rᵀ R_d), R_d's columns b1, b2, b3: (R_dᵀ R)_ij = b_i · R[:, j]
    # and (Rᵀ R_d)_ij = R[:, i] · b_j, each summed in that order
    e_x = 0.5 * ((b3[0] * r01 + b3[1] * r11 + b3[2] * r21) - (r02 * b2[0] + r12 * b2[1] + r22 * b2[2]))
    e_y = 0.5 * ((b1[0] * r02 + b1[1] * r12 + b1[2] * r22) - (r00 * b3[0] + r10 * b3[1] + r20 * b3[2]))
    e_z = 0.5 * ((b2[0] * r00 + b2[1] * r10 + b2[2] * r20) - (r01 * b1[0] + r11 * b1[1] + r21 * b1[2]))
    moment = (-R_KP * e_x - R_KD * rates[0], -R_KP * e_y - R_KD * rates[1], -R_KP * e_z - R_KD * rates[2])
    return fx * r02 + fy * r12 + fz * r22, moment


def flip_moment(my_n_mm: float) -> np.ndarray:
    """The flip's body moment [N m] for My [N mm] (the original's (0, -My 1e-3, 0) * 2)."""
    return np.array([0.0, -my_n_mm * P.FLIP_MOMENT_SCALE, 0.0])


class Motors:
    """Four rotors with first-order lag: thrust [N] approaches the command at 1/tau.

    The thrusts are kept as a list of four floats (``thrusts``), a new list each step:
    sim.vehicle steps the motors 2,000 times a simulated second, and building a NumPy
    array each time cost more than the arithmetic (``thrust_n`` is that list as an array).
    """

    def __init__(self, initial_n: float = 0.0) -> None:
        self.thrusts = [float(initial_n)] * 4
        self.gains: dict[float, tuple[float, float]] = {}

    @property
    def thrust_n(self) -> np.ndarray:
        """The rotors' thrusts [N], (4,)."""
        return np.array(self.thrusts)

    @thrust_n.setter
    def thrust_n(self, value) -> None:
        self.thrusts = np.asarray(value, dtype=float).tolist()

    def step(self, command_n: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance the thrusts [N] by ``dt_s`` toward ``command_n``; returns them."""
        return np.array(self.advance(command_n, dt_s))

    def advance(self, command_n, dt_s: float) -> list[float]:
        """:meth:`step` with the thrusts returned as the list ``thrusts`` (not to be changed)."""
        gains = self.gains.get(dt_s)
        if gains is None:  # exact discretisation of the lag, per direction
            gains = self.gains[dt_s] = (1.0 - math.exp(-dt_s / P.MOTOR_TAU_UP_S),
                                        1.0 - math.exp(-dt_s / P.MOTOR_TAU_DOWN_S))
        up, down = gains
        # Four scalars, written out: plain floats are ~5x faster than NumPy's per-call
        # overhead, with the same arithmetic.
        c0, c1, c2, c3 = command_n.tolist() if isinstance(command_n, np.ndarray) else command_n
        t0, t1, t2, t3 = self.thrusts
        self.thrusts = thrusts = [t0 + (c0 - t0) * (up if c0 > t0 else down),
                                  t1 + (c1 - t1) * (up if c1 > t1 else down),
                                  t2 + (c2 - t2) * (up if c2 > t2 else down),
                                  t3 + (c3 - t3) * (up if c3 > t3 else down)]
        return thrusts


def rotor_drag_n(rotation: np.ndarray, velocity: np.ndarray, thrusts_n) -> tuple[float, float, float]:
    """Rotor drag [N, world] on a vehicle moving at ``velocity`` [m/s, world] with rotor
    thrusts ``thrusts_n`` [N]: F = -K (Σ ω_i) v in the body frame, ω_i = sqrt(T_i / kf)
    (Förster 2015's model and coefficients, sim.params)."""
    r, (vx, vy, vz) = rotation.tolist(), velocity.tolist()
    omega_sum = sum(math.sqrt(t) for t in thrusts_n if t > 0) * INV_SQRT_KF
    bx = r[0][0] * vx + r[1][0] * vy + r[2][0] * vz  # Rᵀ v
    by = r[0][1] * vx + r[1][1] * vy + r[2][1] * vz
    bz = r[0][2] * vx + r[1][2] * vy + r[2][2] * vz
    fx, fy, fz = -P.DRAG_COEFF_XY * omega_sum * bx, -P.DRAG_COEFF_XY * omega_sum * by, -P.DRAG_COEFF_Z * omega_sum * bz
    return (r[0][0] * fx + r[0][1] * fy + r[0][2] * fz, r[1][0] * fx + r[1][1] * fy + r[1][2] * fz,
            r[2][0] * fx + r[2][1] * fy + r[2][2] * fz)


INV_SQRT_KF = 1.0 / math.sqrt(P.KF_N_S2)


class LaunchProfile:
    """The velocity set-point of a launch from hover: 0 to ``velocity_m_s`` along a cubic
    smoothstep, s(x) = 3x² - 2x³, x = t/T, whose peak acceleration 1.5 |V| / T is
    ``accel_m_s2``, over at least LAUNCH_MIN_RAMP_S; ``at(t)`` gives (set-point [m/s],
    acceleration to feed forward [m/s²])."""

    def __init__(self, velocity_m_s, accel_m_s2: float = P.LAUNCH_ACCEL_M_S2) -> None:
        self.velocity = np.asarray(velocity_m_s, dtype=float)
        self.duration_s = max(P.LAUNCH_MIN_RAMP_S, 1.5 * float(np.linalg.norm(self.velocity)) / accel_m_s2)

    def distance_m(self) -> np.ndarray:
        """How far the set-point travels during the ramp [m, world]: V T / 2."""
        return 0.5 * self.duration_s * self.velocity

    def at(self, t_s: float) -> tuple[np.ndarray, tuple[float, float, float]]:
        """(set-point [m/s], acceleration [m/s^2]) at ``t_s`` after the start."""
        if t_s >= self.duration_s:
            return self.velocity, (0.0, 0.0, 0.0)
        x = t_s / self.duration_s
        rate = (6.0 * x - 6.0 * x * x) / self.duration_s
        a = self.velocity * rate
        return self.velocity * (3.0 * x * x - 2.0 * x ** 3), (float(a[0]), float(a[1]), float(a[2]))
