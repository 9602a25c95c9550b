"""Physical parameters of the simulated vehicle and scene, each with its source.

Sources: *(orig)* the thesis authors' public simulation (MIT licence), Narrow-Long
landing gear, the configuration the thesis uses; *(thesis)* the thesis itself;
*(spec)* tauhil's technical brief, SPEC.md; *(calibration)* chosen here and documented
as such (see sim/README.md).
"""

from __future__ import annotations

import math

# Vehicle (orig)
MASS_KG = 0.0381
INERTIA_KG_M2 = (27.93e-6, 30.46e-6, 47.12e-6)
ARM_M = 0.0325  # rotor centre offset along body x and y
THRUST_COEFF = 2.2e-8  # N/(rad/s)^2, kf (recorded; the model commands thrust directly)
TORQUE_RATIO_M = 0.00618  # rotor drag torque / thrust
MOTOR_TAU_UP_S = 0.05
MOTOR_TAU_DOWN_S = 0.15
MAX_THRUST_N = 15e-3 * 9.81  # 15 gf per motor

# Landing gear (orig): four rigid legs, r = 1 mm, L = 75 mm, 30 deg from vertical
LEG_RADIUS_M = 0.001
LEG_LENGTH_M = 0.075
LEG_PITCH_RAD = 0.524
LEG_PIVOTS_M = [(sx * 0.017, sy * 0.017, -0.005) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
PAD_POSITIONS_M = [(sx * 0.0435, sy * 0.0435, -0.0699) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
PAD_RADIUS_M = 0.002  # (calibration) contact sphere at each leg's end

# Body and rotor collision shapes (calibration: the Crazyflie 2.1's outline)
BODY_HALF_SIZE_M = (0.016, 0.016, 0.008)
ROTOR_RADIUS_M = 0.0235  # 47 mm propellers
ROTOR_HALF_HEIGHT_M = 0.002
ROTOR_Z_M = 0.012
CAMERA_Z_M = 0.012  # the AI-deck camera, facing up from the top of the body

# Scene (thesis, orig)
CEILING_HEIGHT_M = 2.1
GRAVITY_M_S2 = 9.81

# Solver (spec §4: settings that keep pads from sinking and raise no warnings)
TIMESTEP_S = 0.0005
CONTACT_SOLREF = "0.002 1"
CONTACT_SOLIMP = "0.95 0.99 0.001"
EQUALITY_SOLREF = "0.005 1"

# Controller before the flip (orig): geometric velocity tracking
KP_XY, KD_XY, KP_Z, KD_Z = 0.4, 0.35, 1.2, 0.35
R_KP, R_KD = 0.004, 0.0017

# The flip (orig): moment (0, -My 1e-3, 0) * 2 N m, My in N mm
FLIP_MOMENT_SCALE = 2e-3

# Launch (spec §4): start tau0 = 0.6 s below the ceiling
LAUNCH_TAU_S = 0.6

# The landing policy that `tauhil fly` uses by default (calibration): with ground truth as
# the trigger it perches on four legs at V = 3 m/s, 90 deg (tests/test_sim.py).
DEFAULT_TAU_CR_S = 0.24
DEFAULT_MY_N_MM = 8.0


def hover_thrust_n() -> float:
    return MASS_KG * GRAVITY_M_S2 / 4.0


def leg_axis(i: int) -> tuple[float, float, float]:
    """Unit vector from leg i's pivot to its pad."""
    p, q = LEG_PIVOTS_M[i], PAD_POSITIONS_M[i]
    d = [b - a for a, b in zip(p, q)]
    n = math.sqrt(sum(c * c for c in d))
    return tuple(c / n for c in d)
