"""The MuJoCo simulation: a clean model, faithful frames, physical control, deterministic flights.

Longer than most modules (about 320 lines) because these properties are checked on the
same built model and flights; the landing, the IMU, the spread and the sensor have their
own test modules."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from reference import Scene, SinePattern, estimate
from reference.scene import ground_truth
from sim import params as P
from sim.camera import CameraModel, camera_truth
from sim.control import MIX, Motors, flip_moment, rotor_thrusts, velocity_control
from sim.flight import FlightConfig, fly, truth_tau
from sim.latency import Latency, TauReading
from sim.model import CeilingPattern, build

RENDER_RESIDUAL_RMS_LEVELS = 1.0
"""Grey levels: MuJoCo's frame against the analytic scene at one pose, after a best-fit
gain and offset.  Texture minification (mipmaps) adds up to ~3 levels of offset at 1 m
and scales contrast by ~0.99; gain and offset do not change theta."""
RENDER_OFFSET_LEVELS = 3.5
RENDER_THETA_REL_TOL = 0.01  # theta from MuJoCo frames against theta from analytic frames, same poses


def test_scene_compiles_and_steps_without_warnings():
    for pattern in (CeilingPattern("sine", 0.25), CeilingPattern("checker", 0.05)):
        model = build(pattern)
        data = mujoco.MjData(model)
        data.qpos[:3] = (0, 0, 1.0)
        data.ctrl[:] = P.hover_thrust_n()
        for _ in range(2000):
            mujoco.mj_step(model, data)
        assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
        assert np.isfinite(data.qpos).all()


COMPOSITE_INERTIA_REL_TOL = 1e-3
"""MuJoCo computes the legs' inertia from their capsules (radius 1 mm); sim.model.body_inertia
takes them as thin rods: about 0.02 % of the whole."""


def composite_inertia(model: mujoco.MjModel) -> np.ndarray:
    """The vehicle's inertia about its centre of mass at rest, legs included [kg m^2]."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cf = model.body("cf").id
    bodies = [b for b in range(model.nbody) if b == cf or model.body_parentid[b] == cf]
    centre = sum(model.body_mass[b] * data.xipos[b] for b in bodies) / sum(model.body_mass[b] for b in bodies)
    total = np.zeros((3, 3))
    for b in bodies:
        rotation = data.ximat[b].reshape(3, 3)
        r = data.xipos[b] - centre
        total += rotation @ np.diag(model.body_inertia[b]) @ rotation.T
        total += model.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    return total


@pytest.mark.parametrize("gear", ["rigid", "compliant"])
def test_vehicle_parameters_reach_the_model(gear):
    model = build(gear=gear)
    assert model.body_subtreemass[model.body("cf").id] == pytest.approx(P.MASS_KG)
    assert np.allclose(np.diag(composite_inertia(model)), P.INERTIA_KG_M2, rtol=COMPOSITE_INERTIA_REL_TOL)
    assert model.opt.timestep == P.TIMESTEP_S
    assert np.allclose(model.actuator_ctrlrange[:, 1], P.MAX_THRUST_N)


def render_pair(depth_m: float, dz_m: float, x_m: float = 0.03, y_m: float = 0.07):
    model = build(CeilingPattern("sine", 0.25))
    data = mujoco.MjData(model)
    frames, positions = [], []
    with CameraModel(model, noise_sigma=0.0) as camera:
        for dz in (0.0, dz_m):
            data.qpos[:3] = (x_m, y_m, P.CEILING_HEIGHT_M - depth_m - P.CAMERA_Z_M + dz)
            mujoco.mj_forward(model, data)
            frames.append(camera.ideal(data))
            positions.append(data.cam_xpos[0].copy())
    return frames, positions


def test_mujoco_frames_agree_with_the_analytic_scene():
    frames, positions = render_pair(1.0, 0.03)
    analytic = Scene(pattern=SinePattern(0.25), noise_sigma=0.0, quantise=False, supersample=4)
    ideal = [analytic.ideal(p) * 255.0 for p in positions]
    for rendered, expected in zip(frames, ideal):
        design = np.column_stack([expected.ravel(), np.ones(expected.size)])
        fit, *_ = np.linalg.lstsq(design, rendered.ravel().astype(float), rcond=None)
        residual = rendered.ravel() - design @ fit
        assert np.sqrt(np.mean(residual ** 2)) <= RENDER_RESIDUAL_RMS_LEVELS
        assert abs(np.mean(rendered - expected)) <= RENDER_OFFSET_LEVELS
    # The estimator sees the same motion in both.
    from_mujoco = estimate(frames[0], frames[1], 0.01, refine=3)
    from_analytic = estimate(ideal[0] / 255.0, ideal[1] / 255.0, 0.01, refine=3)
    scale = np.linalg.norm(from_analytic.theta)
    assert np.max(np.abs(from_mujoco.theta - from_analytic.theta)) <= RENDER_THETA_REL_TOL * scale


@pytest.mark.parametrize("gear", ["compliant", "rigid"])
def test_the_onboard_camera_sees_no_part_of_the_vehicle(gear):
    # sim.camera renders the ceiling's geom group alone, into a framebuffer its own size: at
    # tilted poses near and far from the ceiling, with the legs bent to their stops, every
    # geom in MuJoCo's default framebuffer gives the same pixels
    model = build(gear=gear)
    data = mujoco.MjData(model)
    everything = mujoco.MjvOption()
    everything.geomgroup[:] = 1
    hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    rng = np.random.default_rng(7)
    default = mujoco.Renderer(model, 160, 160)
    with CameraModel(model, noise_sigma=0.0) as camera:
        for depth_m in (0.02, 0.1, 0.5, 1.5):
            axis = rng.normal(size=3)
            half_turn_rad = 0.5 * rng.uniform(0.0, 0.6)
            data.qpos[:3] = (0.1, -0.05, P.CEILING_HEIGHT_M - depth_m - P.CAMERA_Z_M)
            data.qpos[3:7] = (math.cos(half_turn_rad), *(math.sin(half_turn_rad) * axis / np.linalg.norm(axis)))
            for j in hinges:
                data.qpos[model.jnt_qposadr[j]] = model.jnt_range[j][int(rng.integers(2))]
            mujoco.mj_forward(model, data)
            onboard = camera.ideal(data)
            default.update_scene(data, camera="up", scene_option=everything)
            assert np.array_equal(default.render()[:, :, 0], onboard)
            assert onboard.std() > 1.0  # the ceiling's pattern is in view
    default.close()
    assert (gear == "compliant") == bool(hinges)
    assert model.vis.global_.offwidth == 640  # the model keeps its own framebuffer size


def test_camera_truth_matches_the_pose():
    model = build()
    data = mujoco.MjData(model)
    data.qpos[:3] = (0.0, 0.0, 1.0)
    data.qvel[:3] = (0.5, -0.25, 2.0)
    mujoco.mj_forward(model, data)
    truth = camera_truth(model, data, P.CEILING_HEIGHT_M)
    depth = P.CEILING_HEIGHT_M - 1.0 - P.CAMERA_Z_M
    assert truth.depth_m == pytest.approx(depth)
    assert truth.velocity_m_s == pytest.approx((0.5, -0.25, 2.0))  # camera frame = body frame, level
    assert truth.tau_s == pytest.approx(depth / 2.0)
    assert truth.of_x_per_s == pytest.approx(-0.5 / depth)


TRUTH_ABS_TOL = 1e-9  # MuJoCo's float64 kinematics against the same rigid-body formulas: rounding only


def test_camera_truth_of_a_tilted_turning_body_is_the_analytic_scenes_truth():
    # a rotating body moves its camera (0.012 m above the centre) at v + R (w x r): truth
    # must be reference.scene's truth of that camera pose, in the same type
    model = build()
    data = mujoco.MjData(model)
    roll_rad, rate_rad_s = 0.2, np.array([0.3, -0.2, 0.5])
    data.qpos[:3] = (0.1, -0.2, 1.0)
    data.qpos[3:7] = (math.cos(roll_rad / 2), math.sin(roll_rad / 2), 0.0, 0.0)
    data.qvel[:3] = (0.5, -0.25, 2.0)
    data.qvel[3:6] = rate_rad_s  # the free joint's angular velocity is in the body frame
    data.time = 0.125
    mujoco.mj_forward(model, data)
    truth = camera_truth(model, data, P.CEILING_HEIGHT_M)
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    world_from_body = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    offset_m = np.array([0.0, 0.0, P.CAMERA_Z_M])
    position_m = data.qpos[:3] + world_from_body @ offset_m
    velocity_m_s = data.qvel[:3] + world_from_body @ np.cross(rate_rad_s, offset_m)
    expected = ground_truth(0.125, position_m, velocity_m_s, P.CEILING_HEIGHT_M, world_from_body, rate_rad_s)
    assert type(truth) is type(expected)
    for name in ("t_s", "depth_m", "velocity_m_s", "tau_s", "of_x_per_s", "of_y_per_s", "normal", "body_rate_rad_s",
                 "attitude_rpy_rad"):
        assert np.allclose(getattr(truth, name), getattr(expected, name), rtol=0, atol=TRUTH_ABS_TOL), name
    assert truth.attitude_rpy_rad == pytest.approx((roll_rad, 0.0, 0.0), abs=TRUTH_ABS_TOL)


def test_mixer_makes_the_asked_moment_within_motor_limits():
    thrusts = rotor_thrusts(0.3, np.array([1e-4, -2e-4, 1e-5]))
    assert np.allclose(MIX @ thrusts, [0.3, 1e-4, -2e-4, 1e-5])
    flip = rotor_thrusts(0.0, flip_moment(8.0))
    assert (flip >= 0).all() and (flip <= P.MAX_THRUST_N).all()
    assert (MIX @ flip)[2] < 0  # a negative pitch moment, made with positive thrusts only
    assert (MIX @ flip)[0] > 0  # which needs collective thrust: a free torque is not physical


def test_motor_lag_rises_faster_than_it_falls():
    motors = Motors(0.0)
    up = motors.step(np.full(4, 0.1), 0.05)[0]
    motors = Motors(0.1)
    down = 0.1 - motors.step(np.zeros(4), 0.05)[0]
    assert up == pytest.approx(0.1 * (1 - np.exp(-1)))
    assert down == pytest.approx(0.1 * (1 - np.exp(-1 / 3)))


def test_the_velocity_controller_is_the_geometric_law_in_matrices():
    # sim.control writes Lee et al.'s law out in floats; here it is in 3x3 matrices:
    # F = m g z + K (v* - v) + F_ff, b3 = F/|F|, b2 ∥ b3 × x, R_d = [b2 × b3, b2, b3],
    # e_R = vee(R_dᵀ R - Rᵀ R_d)/2, M = -k_R e_R - k_ω ω, T = F · R z
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(11)
    gains = np.array([P.KD_XY, P.KD_XY, P.KD_Z])
    for _ in range(50):
        rotation = Rotation.from_rotvec(rng.normal(scale=0.6, size=3)).as_matrix()
        v, w, wanted, ff = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3), rng.normal(scale=0.01, size=3)
        force = np.array([0.0, 0.0, P.MASS_KG * P.GRAVITY_M_S2]) + gains * (wanted - v) + ff
        b3 = force / np.linalg.norm(force)
        b2 = np.cross(b3, [1.0, 0.0, 0.0])
        b2 /= np.linalg.norm(b2)
        desired = np.column_stack([np.cross(b2, b3), b2, b3])
        skew = 0.5 * (desired.T @ rotation - rotation.T @ desired)
        moment = -P.R_KP * np.array([skew[2, 1], skew[0, 2], skew[1, 0]]) - P.R_KD * w
        thrust, got = velocity_control(rotation, v, w, wanted, tuple(ff))
        assert thrust == pytest.approx(force @ rotation[:, 2], rel=1e-12)
        np.testing.assert_allclose(got, moment, rtol=1e-10, atol=1e-15)


@pytest.mark.parametrize("fps", [30, 0, 3000, 7])
def test_frame_rate_must_be_a_whole_number_of_steps(fps):
    with pytest.raises(ValueError, match="whole number"):
        FlightConfig(fps=fps)


@pytest.mark.parametrize("kwargs, phrase", [({"speed_m_s": 0.0}, "speed"), ({"angle_deg": 0.0}, "angle"),
                                            ({"angle_deg": 95.0}, "angle"), ({"start": "moon"}, "start")])
def test_bad_flight_parameters_are_refused(kwargs, phrase):
    with pytest.raises(ValueError, match=phrase):
        FlightConfig(**kwargs)


def flight_log(config: FlightConfig):
    frames = []
    result = fly(config, lambda frame, t, truth, imu: (frames.append(frame), truth.tau_s)[1])
    return frames, result


@pytest.mark.parametrize("make", [FlightConfig, FlightConfig.idealised])
def test_same_seed_gives_identical_frames_trajectory_and_outcome(make):
    frames_a, result_a = flight_log(make(seed=3, tau_cr_s=0.24, my_n_mm=8.0))
    frames_b, result_b = flight_log(make(seed=3, tau_cr_s=0.24, my_n_mm=8.0))
    frames_c, _ = flight_log(make(seed=4, tau_cr_s=0.24, my_n_mm=8.0))
    assert len(frames_a) == len(frames_b) > 10
    assert all(np.array_equal(a, b) for a, b in zip(frames_a, frames_b))
    assert result_a.trajectory == result_b.trajectory
    assert result_a.outcome.as_dict() == result_b.outcome.as_dict()
    assert (result_a.latency_s, result_a.flip_s) == (result_b.latency_s, result_b.flip_s)
    assert not np.array_equal(frames_a[1], frames_c[1])  # the seed drives the noise


def test_default_flip_with_the_truth_trigger_perches_on_four_legs_in_the_idealised_simulator():
    _, result = flight_log(FlightConfig.idealised(seed=0, tau_cr_s=0.24, my_n_mm=8.0))
    outcome = result.outcome
    assert outcome.verdict == "four-leg" and outcome.pads_attached == 4
    assert not outcome.body_contact and not outcome.rotor_contact
    assert outcome.impact_pitch_deg > 120  # upside down at contact
    assert result.trigger_tau_true_s <= 0.24


def test_without_a_flip_the_drone_strikes_the_ceiling_upright():
    ideal = fly(FlightConfig.idealised(tau_cr_s=0.0, my_n_mm=0.0))
    assert ideal.outcome.verdict == "failed"  # the first simulator's rule
    assert ideal.outcome.rotor_contact or ideal.outcome.body_contact
    real = fly(FlightConfig(tau_cr_s=0.0, my_n_mm=0.0), render=False)
    assert real.outcome.verdict == "crash" and real.outcome.strike_s == real.outcome.strike_s


def pending(tau_of):
    """A tau source whose tau arrives later (as a device's): the flight steps ahead meanwhile."""
    return lambda frame, t, truth, imu: (lambda: tau_of(truth))


STEP_AHEAD_CASES = [
    FlightConfig.idealised(tau_cr_s=0.24, my_n_mm=8.0, fps=50),  # a flip and perch
    FlightConfig.idealised(tau_cr_s=0.0, my_n_mm=0.0, fps=50),  # into the ceiling
    FlightConfig(tau_cr_s=0.24, my_n_mm=8.0, fps=50, seed=2),  # latency (budget) shorter than a frame: restored
    FlightConfig(tau_cr_s=0.24, my_n_mm=8.0, fps=100, seed=3, latency=Latency.fixed(0.025, 0.005)),  # longer
    FlightConfig(tau_cr_s=0.27, my_n_mm=6.0, fps=100, seed=4, launch="hover"),
    FlightConfig(tau_cr_s=0.27, my_n_mm=6.0, fps=100, seed=6, launch="hover", flip_timing="predicted"),
]


@pytest.mark.parametrize("config", STEP_AHEAD_CASES,
                         ids=["ideal-perch", "ideal-strike", "budget", "long", "hover", "predicted"])
def test_stepping_ahead_of_a_pending_tau_changes_nothing(config):
    frames = {"now": [], "later": []}
    now = fly(config, lambda frame, t, truth, imu: truth.tau_s, on_frame=lambda r: frames["now"].append(r.frame))
    later = fly(config, pending(lambda truth: truth.tau_s), on_frame=lambda r: frames["later"].append(r.frame))
    assert later.trajectory == now.trajectory and len(now.trajectory) > 10
    assert later.outcome.as_dict() == now.outcome.as_dict()
    assert (later.sim_time_s, later.trigger_s, later.min_clearance_m, later.flip_s) == (
        now.sim_time_s, now.trigger_s, now.min_clearance_m, now.flip_s)
    assert all(np.array_equal(a, b) for a, b in zip(frames["now"], frames["later"]))
    assert (now.outcome.verdict == "four-leg") == (config.tau_cr_s > 0) or config.latency.mode != "none"


MEASURED_ROUND_TRIP_S = (0.004, 0.013, 0.021)  # below, near and above the 20 ms frame period at 50 FPS


@pytest.mark.parametrize("round_trip_s", MEASURED_ROUND_TRIP_S)
def test_a_measured_round_trip_gives_the_same_flight_ahead_or_in_lockstep(round_trip_s):
    """--latency measured: the flip follows each frame's measured round trip, and stepping
    ahead while it is measured changes nothing (given the same measurements)."""
    config = FlightConfig(tau_cr_s=0.24, my_n_mm=8.0, fps=50, seed=5, latency=Latency("measured"))
    reading = lambda truth: TauReading(truth.tau_s, round_trip_s=round_trip_s)  # noqa: E731
    now = fly(config, lambda frame, t, truth, imu: reading(truth), render=False)
    later = fly(config, lambda frame, t, truth, imu: (lambda: reading(truth)), render=False)
    assert later.trajectory == now.trajectory and later.outcome.as_dict() == now.outcome.as_dict()
    lag_s = config.sensor.lag_s(config.camera.height)
    assert now.latency_s == pytest.approx(lag_s + round_trip_s)
    assert now.flip_s - now.trigger_s == pytest.approx(math.ceil((lag_s + round_trip_s) / P.TIMESTEP_S - 1e-9)
                                                       * P.TIMESTEP_S)


def test_a_stop_while_stepping_ahead_leaves_the_flight_at_the_frame():
    config = FlightConfig.idealised(tau_cr_s=0.24, my_n_mm=8.0, fps=50)
    counts = {"frames": 0}

    def stop_after_five() -> bool:
        counts["frames"] += 1
        return counts["frames"] >= 5

    now = fly(config, truth_tau, should_stop=stop_after_five)
    counts["frames"] = 0
    later = fly(config, pending(lambda truth: truth.tau_s), should_stop=stop_after_five)
    assert later.sim_time_s == now.sim_time_s == pytest.approx(4 / 50)
    assert later.trajectory == now.trajectory


def test_the_forward_pass_before_each_frame_does_not_change_the_physics():
    # sim.flight calls mj_forward before each frame so frames and truth are at data.time;
    # MuJoCo must then integrate exactly as without it (it keeps its warm start in mj_step).
    model = build()
    plain, observed = mujoco.MjData(model), mujoco.MjData(model)
    for data in (plain, observed):
        data.qpos[:3] = (0.0, 0.0, 1.0)
        data.qvel[:3] = (0.3, 0.0, 3.0)
        data.ctrl[:] = (0.12, 0.08, 0.1, 0.09)  # an uneven thrust: the body turns
        mujoco.mj_forward(model, data)
    for step in range(400):
        if step % 20 == 0:
            mujoco.mj_forward(model, observed)
        mujoco.mj_step(model, plain)
        mujoco.mj_step(model, observed)
    assert np.array_equal(plain.qpos, observed.qpos) and np.array_equal(plain.qvel, observed.qvel)
    assert abs(plain.qvel[3:6]).max() > 0.1  # it did turn


@pytest.mark.parametrize("environ, libraries, backend", [
    ({}, {"EGL", "OSMesa"}, "egl"),
    ({}, {"OSMesa"}, "osmesa"),  # no EGL: fall back
    ({}, set(), "egl"),  # neither: EGL, whose failure names the packages
    ({"MUJOCO_GL": "glfw"}, {"EGL"}, "glfw"),  # the user's choice wins
])
def test_gl_backend_is_egl_falling_back_to_osmesa(environ, libraries, backend):
    from sim import choose_gl_backend

    assert choose_gl_backend(environ, lambda name: f"lib{name}.so" if name in libraries else None) == backend


def test_osmesa_renders_the_same_ceiling():
    # The fallback must really render: a child process with MUJOCO_GL=osmesa.
    code = ("import sys, numpy, mujoco\nfrom sim.model import build\nfrom sim.camera import CameraModel\n"
            "m = build(); d = mujoco.MjData(m); d.qpos[:3] = (0, 0, 1.0); mujoco.mj_forward(m, d)\n"
            "with CameraModel(m, noise_sigma=0) as c: sys.stdout.buffer.write(c.ideal(d).tobytes())\n")
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}  # MuJoCo set it here for EGL
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120,
                         env={**env, "MUJOCO_GL": "osmesa"})
    assert out.returncode == 0, out.stderr.decode()[-500:]
    osmesa = np.frombuffer(out.stdout, dtype=np.uint8)
    model = build()
    data = mujoco.MjData(model)
    data.qpos[:3] = (0, 0, 1.0)
    mujoco.mj_forward(model, data)
    with CameraModel(model, noise_sigma=0) as camera:
        egl = camera.ideal(data)
    assert osmesa.size == egl.size and np.abs(osmesa.astype(int) - egl.ravel()).mean() <= 1.0
