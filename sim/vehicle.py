"""The vehicle between frames: physics, control, drag, motors and perching, one step at a time.

``Flight`` starts the vehicle as its configuration and drawn start say (sim.spread): at
its velocity (``launch="moving"``), or in hover with the velocity controller's set-point
ramping up to it (``launch="hover"``, sim.control.LaunchProfile).  Before the flip the
controller tracks the set-point at 500 Hz; the flip starts at the step the flight
schedules (its frame's capture plus the latency, sim.flight): thrust goes to zero and the
rotors make the flip moment, each within [0, max thrust]; the moment stops at the first
contact, after which the motors are cut.  Rotor drag acts at every step (sim.physics);
before the flip the controller feeds it forward.

``save``/``restore`` let sim.flight step ahead of a tau still being computed and go back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sim import params as P
from sim.config import FlightConfig
from sim.control import CONTROL_SUBSTEPS, LaunchProfile, Motors, flip_moment, rotor_drag_n, rotor_thrust_list, \
    velocity_control_floats
from sim.exposure import FrameClock, Recorder
from sim.landing import Outcome, Perching, PerchingState
from sim.model import build
from sim.spread import StartState, draw_start, quat_from_roll_pitch

MIN_DEPTH_TRACKED_M = 0.1  # the reward's d_min is updated only while farther than this (docs/MODEL.md, "Learning")
SETTLE_S = 0.6  # simulated time after the first contact before the outcome is read
MAX_TIME_S = 4.0
TIMESTEP_S = P.TIMESTEP_S
mj_step = mujoco.mj_step
NO_THRUST = (0.0, 0.0, 0.0, 0.0)  # the rotor command once the motors are cut [N]


class FlightResult:
    """What a flight did: its outcome, trigger, flip and frames (units: s, m)."""

    def __init__(self, outcome: Outcome, start: StartState) -> None:
        self.outcome, self.start = outcome, start
        self.trigger_s = self.trigger_tau_true_s = self.flip_s = self.latency_s = math.nan
        self.sim_time_s = 0.0
        self.n_frames = 0
        self.trajectory: list[tuple[float, ...]] = []  # (t, x, y, z, qw, qx, qy, qz) per frame
        self.min_clearance_m = math.inf  # closest the body's centre came to the ceiling, while above 0.1 m


def steady_attitude(quat: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, float]:
    """The attitude (w, x, y, z) and per-rotor thrust [N] of steady flight at ``velocity``
    against the rotor drag: the thrust axis along m g z - F_drag, then ``quat``'s own tilt
    (the spread's) on top.  Yaw stays 0."""
    level = np.eye(3)
    drag = np.array(rotor_drag_n(level, velocity, [P.hover_thrust_n()] * 4))
    axis = np.array([0.0, 0.0, P.MASS_KG * P.GRAVITY_M_S2]) - drag
    thrust = float(np.linalg.norm(axis))
    axis /= thrust
    pitch, roll = math.atan2(axis[0], axis[2]), -math.asin(axis[1])
    w, x, y, z = quat_from_roll_pitch(roll, pitch)
    mine = np.empty(4)
    mujoco.mju_mulQuat(mine, np.array([w, x, y, z]), quat)
    return mine, thrust / 4.0


@dataclass(frozen=True)
class SavedState:
    """What Flight.save() keeps beside MuJoCo's data (Flight.saved_data), so that stepping
    ahead of a tau still being computed can go back: the motors' lagging thrust and the
    rotor command [N per rotor, four floats], the physics step count, the controller's and the flip's
    switches and scheduled step, whether the flight ended, the closest clearance so far
    [m], the velocity set-point [m/s, world] and feed-forward force [N, world], and the
    perching's own state (sim.landing.Perching.save())."""

    thrust_n: list[float]
    command: list[float] | tuple[float, ...]
    step_count: int
    control_switched: bool
    flip_on: bool
    triggered: bool
    flip_step: int | None
    ended: bool
    min_clearance_m: float
    velocity_wanted: np.ndarray
    force_ff: tuple[float, float, float]
    perching: PerchingState


class Flight:
    """The vehicle between frames (see the module docstring)."""

    def __init__(self, config: FlightConfig, model: mujoco.MjModel | None = None) -> None:
        """``model``: the scene built from ``config`` (sim.cache keeps one), else built here."""
        self.config = config
        self.model = model = model if model is not None else build(config.pattern, config.ceiling_m, config.camera,
                                                                   config.physics.gear)
        self.data = data = mujoco.MjData(model)
        self.ctrl, self.qpos = data.ctrl, data.qpos  # views, made once (step())
        self.start = start = draw_start(config.spread, config.velocity_m_s, config.fps, config.pattern.tile_m,
                                        config.seed)
        depth = config.start_depth_m + start.depth_extra_m
        data.qpos[:3] = (*start.position_m, config.ceiling_m - depth - P.CAMERA_Z_M)
        data.qpos[3:7] = start.quat
        data.qvel[3:6] = start.rates_rad_s
        velocity = np.array(start.velocity_m_s)
        self.profile = LaunchProfile(velocity) if config.launch == "hover" else None
        thrust_n = P.hover_thrust_n()
        if self.profile is None:
            data.qvel[:3] = velocity
            if config.physics.drag:  # steady flight: tilted and thrusting against the drag
                data.qpos[3:7], thrust_n = steady_attitude(np.array(start.quat), velocity)
        mujoco.mj_forward(model, data)
        self.body = model.body("cf").id
        self.xmat, self.qvel = data.xmat[self.body], data.qvel  # views, as ctrl and qpos
        self.perching = Perching(model, data, config.ceiling_m, config.physics)
        self.motors = Motors(thrust_n)
        self.result = FlightResult(self.perching.outcome, start)
        # Commands are kept as four floats (the motors step on them 2,000 times a simulated second)
        self.flip_command = rotor_thrust_list(0.0, flip_moment(config.my_n_mm))
        self.command = NO_THRUST
        self.step_count = 0
        self.flip_step: int | None = None
        self.triggered = self.flip_on = self.control_switched = False
        self.decided = self.ended = False
        self.saved_data = mujoco.MjData(model)
        self.velocity_wanted, self.force_ff = velocity, (0.0, 0.0, 0.0)
        self.drag = config.physics.drag
        self.ceiling_m = config.ceiling_m
        self.clock = FrameClock(config.sensor, config.steps_per_frame, config.camera.height)
        self.recorder = Recorder(model, self.clock, config.ceiling_m)
        self.recorder.observe(0, data)

    def schedule_flip(self, step: int) -> None:
        """Start the flip at physics step ``step`` (now, if that has passed)."""
        self.flip_step = max(step, self.step_count)

    def control(self) -> None:
        """The rotor command of this step: velocity tracking, the flip, or nothing; and the
        rotor drag until the next control step (500 Hz: the drag changes with the velocity
        and the rotors' lagging thrust, both slow beside 2 ms)."""
        data = self.data
        drag = self.apply_drag(self.motors.thrusts) if self.drag else (0.0, 0.0, 0.0)
        if not self.triggered:
            if self.profile is not None:
                wanted, accel = self.profile.at(float(data.time))
                self.velocity_wanted = wanted
                self.force_ff = (P.MASS_KG * accel[0], P.MASS_KG * accel[1], P.MASS_KG * accel[2])
            qvel = self.qvel.tolist()
            force = self.force_ff
            if self.drag:  # cancel the drag as the Crazyflie's integral terms would
                force = (force[0] - drag[0], force[1] - drag[1], force[2] - drag[2])
            thrust, moment = velocity_control_floats(self.xmat.tolist(), qvel[:3], qvel[3:6],
                                                     self.velocity_wanted.tolist(), force)
            self.command = rotor_thrust_list(thrust, moment)
        elif self.flip_on:
            self.command = self.flip_command
        else:
            self.command = NO_THRUST

    def step(self) -> None:
        """One physics step with control; sets ``ended`` when the flight is over.

        A flight runs ~2,450 of these a rollout, so MuJoCo's arrays are read through views
        made once (``ctrl``, ``qpos``: MjData keeps its buffers for its lifetime, and
        restore() copies into them) rather than made anew at each access."""
        data = self.data
        step = self.step_count
        if self.flip_step is not None and not self.triggered and step >= self.flip_step:
            self.triggered = True
            self.flip_on = math.isnan(self.perching.outcome.first_contact_s)  # no flip once it has hit
        if step % CONTROL_SUBSTEPS == 0 or (self.triggered and not self.control_switched):
            self.control_switched = self.triggered
            self.control()
        self.ctrl[:] = self.motors.advance(self.command, TIMESTEP_S)
        mj_step(self.model, data)
        self.step_count = step = step + 1
        t_s = data.time
        clearance = self.ceiling_m - float(self.qpos[2])
        result = self.result
        if MIN_DEPTH_TRACKED_M < clearance < result.min_clearance_m:
            result.min_clearance_m = clearance
        perching = self.perching
        # update() has work without a contact only while a pad that may let go is caught
        if (data.ncon or perching.limited and perching.outcome.pads_attached) and perching.update(t_s):
            self.flip_on = False  # the moment stops at the first contact
            self.command = NO_THRUST
        first = perching.outcome.first_contact_s
        self.ended = (first == first and t_s - first >= SETTLE_S  # first is NaN until a contact
                      or self.triggered and clearance > 3.0  # fell well clear of the ceiling
                      or t_s >= MAX_TIME_S)
        if step >= self.recorder.next_step:
            self.recorder.observe(step, data)

    def apply_drag(self, thrusts_n: list[float]) -> tuple[float, float, float]:
        """Set the rotor drag [N, world] at the vehicle's centre of mass (the body's own lies
        above it: the legs hang below), as a force and the torque that moves it there."""
        data, body = self.data, self.body
        fx, fy, fz = rotor_drag_n(data.xmat[body].reshape(3, 3), data.qvel[:3], thrusts_n)
        (cx, cy, cz), (bx, by, bz) = data.subtree_com[body].tolist(), data.xipos[body].tolist()
        ax, ay, az = cx - bx, cy - by, cz - bz
        data.xfrc_applied[body] = (fx, fy, fz, ay * fz - az * fy, az * fx - ax * fz, ax * fy - ay * fx)
        return fx, fy, fz

    def advance(self, steps: int) -> None:
        """Step ``steps`` times, or until the flight ends."""
        for _ in range(steps):
            if self.ended:
                return
            self.step()

    def advance_to(self, step: int) -> None:
        """Step until the step count reaches ``step`` (or the flight ends)."""
        self.advance(step - self.step_count)

    # -- stepping ahead of a tau that is still being computed ------------------------

    def save(self) -> SavedState:
        """The state that stepping changes, for restore(); MuJoCo's own goes to ``saved_data``."""
        mujoco.mj_copyData(self.saved_data, self.model, self.data)
        return SavedState(self.motors.thrusts, self.command, self.step_count, self.control_switched, self.flip_on,
                          self.triggered, self.flip_step, self.ended, self.result.min_clearance_m,
                          self.velocity_wanted, self.force_ff, self.perching.save())

    def restore(self, saved: SavedState) -> None:
        """Back to a saved state; what was recorded beyond it is forgotten."""
        mujoco.mj_copyData(self.data, self.model, self.saved_data)
        self.motors.thrusts, self.command = saved.thrust_n, saved.command
        self.step_count, self.control_switched = saved.step_count, saved.control_switched
        self.flip_on, self.triggered, self.flip_step = saved.flip_on, saved.triggered, saved.flip_step
        self.ended, self.result.min_clearance_m = saved.ended, saved.min_clearance_m
        self.velocity_wanted, self.force_ff = saved.velocity_wanted, saved.force_ff
        self.perching.restore(saved.perching)
        self.recorder.truncate(self.step_count)
