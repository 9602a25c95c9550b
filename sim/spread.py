"""How one flight differs from the next: the start, drawn from the flight's seed.

A real approach never starts at the same distance, speed, direction, attitude and body
rate twice, and its frames never fall at the same phase against the moment of contact.
``Spread`` names each distribution; sim/README.md gives every default with its source or
rationale.  ``draw_start`` draws a flight's start from its own random stream, separate
from the camera's noise, so that switching one effect off leaves the other draws as they
were.

* Frame phase: the start depth gains U(0, 1) × Vz / fps, the distance flown in one frame
  period, so that the frames fall at a phase uniform over one period against any later
  depth (for a launch from hover, once the vehicle has reached its speed).
* Start position: x and y uniform over one period of the ceiling's pattern, so that the
  pattern's phase under the camera differs from flight to flight.
* Speed: V (1 + N(0, σ)), σ relative.
* Direction: the velocity's direction turned by N(0, σ) about each of two axes
  perpendicular to it (so a vertical approach gains a small sideways component).
* Attitude: roll and pitch N(0, σ) each at the start; yaw stays 0, as the controller
  holds it.
* Body rates: N(0, σ) about each body axis at the start.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from sim.checks import check_numbers

SPREAD_STREAM = 1
"""The flight's seed and this number seed the start's generator (numpy SeedSequence entropy
[seed, SPREAD_STREAM]); the camera's noise keeps the seed alone."""


@dataclass(frozen=True)
class Spread:
    """Flight-to-flight variation of the start (sim/README.md has each default's source)."""

    phase: bool = True
    position: bool = True
    speed_rel_sigma: float = 0.03
    direction_sigma_deg: float = 2.0
    attitude_sigma_deg: float = 1.0
    rate_sigma_rad_s: float = 0.2

    def __post_init__(self) -> None:
        names = ("speed_rel_sigma", "direction_sigma_deg", "attitude_sigma_deg", "rate_sigma_rad_s")
        check_numbers(self, "spread", dict.fromkeys(names, math.inf), "a finite number >= 0")
        if self.speed_rel_sigma >= 0.3:
            raise ValueError(f"spread speed_rel_sigma must be below 0.3, got {self.speed_rel_sigma!r}")

    @classmethod
    def none(cls) -> "Spread":
        """Every flight starts the same: the idealised simulator's start."""
        return cls(False, False, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class StartState:
    """One flight's drawn start.  depth_extra_m: added to the nominal start depth [m];
    position_m: (x, y) [m]; velocity_m_s: the velocity flown (or, from hover, tracked)
    [m/s, world]; quat: body attitude (w, x, y, z); rates_rad_s: body rates [rad/s]."""

    depth_extra_m: float
    position_m: tuple[float, float]
    velocity_m_s: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    rates_rad_s: tuple[float, float, float]
    phase: float = 0.0  # the U(0, 1) draw behind depth_extra_m
    speed_factor: float = 1.0
    direction_error_deg: float = 0.0
    tilt_deg: float = 0.0

    def as_dict(self) -> dict:
        """The draw, as plain data (for tables and summaries)."""
        return asdict(self)


def perpendicular_axes(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to ``direction`` and to each other."""
    helper = np.array([0.0, 1.0, 0.0]) if abs(direction[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    first = np.cross(direction, helper)
    first /= np.linalg.norm(first)
    return first, np.cross(direction, first)


def quat_from_roll_pitch(roll_rad: float, pitch_rad: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of roll about x then pitch about y (ZYX with yaw 0)."""
    cr, sr, cp, sp = math.cos(roll_rad / 2), math.sin(roll_rad / 2), math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    return (cr * cp, sr * cp, cr * sp, -sr * sp)


def draw_start(spread: Spread, velocity_m_s: np.ndarray, fps: int, period_m: float, seed: int) -> StartState:
    """The start of the flight seeded ``seed``, around the nominal ``velocity_m_s`` [m/s]."""
    rng = np.random.default_rng([seed, SPREAD_STREAM])
    phase, x, y, speed_z, turn_a, turn_b, roll, pitch, rates = (
        rng.random(), rng.random(), rng.random(), rng.standard_normal(), rng.standard_normal(),
        rng.standard_normal(), rng.standard_normal(), rng.standard_normal(), rng.standard_normal(3))
    nominal = np.asarray(velocity_m_s, dtype=float)
    speed = float(np.linalg.norm(nominal))
    direction = nominal / speed
    first, second = perpendicular_axes(direction)
    sigma_dir = math.radians(spread.direction_sigma_deg)
    turned = direction + sigma_dir * (turn_a * first + turn_b * second)
    turned /= np.linalg.norm(turned)
    factor = 1.0 + spread.speed_rel_sigma * speed_z
    velocity = speed * factor * turned
    if velocity[2] <= 0:  # a draw 30 sigma out: keep the nominal direction rather than fly away from the ceiling
        velocity = speed * factor * direction
    sigma_att = math.radians(spread.attitude_sigma_deg)
    roll_rad, pitch_rad = sigma_att * roll, sigma_att * pitch
    depth_extra = phase * nominal[2] / fps if spread.phase else 0.0
    position = (x * period_m, y * period_m) if spread.position else (0.0, 0.0)
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, math.cos(roll_rad) * math.cos(pitch_rad)))))
    return StartState(float(depth_extra), (float(position[0]), float(position[1])),
                      tuple(float(v) for v in velocity), quat_from_roll_pitch(roll_rad, pitch_rad),
                      tuple(float(w) for w in spread.rate_sigma_rad_s * rates), float(phase) if spread.phase else 0.0,
                      float(factor), float(math.degrees(math.acos(max(-1.0, min(1.0, float(turned @ direction)))))),
                      float(tilt))
