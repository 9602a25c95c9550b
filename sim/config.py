"""A flight's conditions: where it starts, how it launches, and which realism it includes.

``FlightConfig()`` is the realistic simulator with the thesis's start (a vehicle already
at its velocity, ``launch="moving"``); ``launch="hover"`` starts it in hover and lets the
velocity controller accelerate it (the studies' default, studies.rollout).  The realism
is in four parts, each with its own defaults and an ideal form: ``spread`` (sim.spread),
``latency`` (sim.latency), ``physics`` (sim.physics), ``sensor`` (sim.sensor) and the
``imu`` given to the tau source (sim.imu).  ``FlightConfig.idealised()`` is the first
simulator: every flight alike, the flip at the frame's time, rigid sticky legs, no drag,
an instantaneous camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from reference import Camera
from sim import params as P
from sim.camera import SENSOR_MODEL
from sim.checks import check_choice
from sim.control import LaunchProfile
from sim.imu import Imu
from sim.latency import Latency
from sim.trigger import FLIP_TIMINGS
from sim.model import CeilingPattern
from sim.physics import Physics
from sim.sensor import Sensor
from sim.spread import Spread

MAX_SPEED_M_S = 20.0  # a Crazyflie flies well below this; beyond it the controller's arithmetic overflows
MAX_DEPTH_M = 20.0  # there is no floor: a launch from hover may start deeper than the ceiling is high
LAUNCHES = ("moving", "hover")


@dataclass(frozen=True)
class FlightConfig:
    """A flight's conditions.  Units: m, s, m/s, degrees, N mm."""

    pattern: CeilingPattern = field(default_factory=CeilingPattern)
    ceiling_m: float = P.CEILING_HEIGHT_M
    fps: int = 100
    speed_m_s: float = 3.0
    angle_deg: float = 90.0  # flight angle above the horizontal
    tau_cr_s: float = P.DEFAULT_TAU_CR_S  # the landing policy tauhil fly flies by default
    my_n_mm: float = P.DEFAULT_MY_N_MM
    start: str = "tau0"  # "tau0": the approach reaches its velocity 0.6 s of tau below the ceiling; "d0": depth d0_m
    d0_m: float = 2.0
    noise_sigma: float = 0.005  # the sensor's read noise [full scale]; the thesis's Gaussian σ
    seed: int = 0
    camera: Camera = field(default_factory=Camera)
    sensor_model: int = SENSOR_MODEL  # reference.scene's version
    launch: str = "moving"
    spread: Spread = field(default_factory=Spread)
    latency: Latency = field(default_factory=Latency)
    physics: Physics = field(default_factory=Physics)
    sensor: Sensor = field(default_factory=Sensor)
    imu: Imu = field(default_factory=Imu)
    flip_timing: str = "threshold"  # or "predicted" (sim.trigger)

    def __post_init__(self) -> None:
        if not (0 < self.speed_m_s <= MAX_SPEED_M_S):
            raise ValueError(f"speed must be > 0 m/s and at most {MAX_SPEED_M_S:g} m/s, got {self.speed_m_s!r}")
        if not 0 < self.angle_deg <= 90:
            raise ValueError(f"flight angle must be in (0, 90] degrees, got {self.angle_deg!r}")
        if self.start not in ("tau0", "d0"):
            raise ValueError(f"start must be tau0 or d0, got {self.start!r}")
        check_choice("launch", self.launch, LAUNCHES)
        check_choice("flip timing", self.flip_timing, FLIP_TIMINGS)
        if self.start == "d0" and not 0 < self.d0_m <= MAX_DEPTH_M:
            raise ValueError(f"d0 must be in (0, {MAX_DEPTH_M:g}] m, got {self.d0_m!r}")
        if not (self.tau_cr_s >= 0 and self.my_n_mm >= 0):
            raise ValueError("tau_cr and My must be >= 0")
        if self.sensor_model == 1 and self.sensor != Sensor.ideal():
            raise ValueError("sensor model 1 (the golden frames') makes ideal frames only: use Sensor.ideal()")
        self.steps_per_frame  # validates fps

    @classmethod
    def idealised(cls, **overrides) -> "FlightConfig":
        """The first simulator's flight: no spread, no latency, rigid sticky legs, no drag, an
        ideal camera; ``overrides`` set any field."""
        ideal = dict(spread=Spread.none(), latency=Latency.none(), physics=Physics.idealised(), sensor=Sensor.ideal(),
                     imu=Imu.ideal(), launch="moving")
        return cls(**{**ideal, **overrides})

    def with_changes(self, **changes) -> "FlightConfig":
        """This configuration with some fields changed."""
        return replace(self, **changes)

    @property
    def steps_per_frame(self) -> int:
        """Physics steps per camera frame: the frame rate must be a whole number of them."""
        steps = 1.0 / (self.fps * P.TIMESTEP_S) if self.fps > 0 else math.nan
        if not (math.isfinite(steps) and abs(steps - round(steps)) < 1e-9 and round(steps) >= 1):
            divisors = [f for f in range(1, 2001) if 2000 % f == 0 and f >= 10]
            raise ValueError(f"fps {self.fps} is not a whole number of {P.TIMESTEP_S * 1e3:g} ms physics steps; "
                             f"use one of {', '.join(map(str, divisors))}")
        return int(round(steps))

    @property
    def velocity_m_s(self) -> np.ndarray:
        """The nominal approach velocity [m/s, world]: V at φ above the horizontal, along +x."""
        a = math.radians(self.angle_deg)
        return np.array([self.speed_m_s * math.cos(a), 0.0, self.speed_m_s * math.sin(a)])

    @property
    def start_depth_m(self) -> float:
        """Nominal depth of the camera below the ceiling at the start [m] (the spread's phase
        adds up to one frame's travel): tau0 is LAUNCH_TAU_S of tau at the nominal velocity,
        plus, from hover, the vertical distance the launch's ramp needs to reach it."""
        if self.start == "d0":
            return self.d0_m
        depth = P.LAUNCH_TAU_S * self.velocity_m_s[2]
        if self.launch == "hover":
            depth += float(LaunchProfile(self.velocity_m_s).distance_m()[2])
        return depth
