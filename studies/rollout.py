"""One landing rollout for learning or evaluation: a flight with a given policy, scored.

``rollout(spec)`` is a top-level function of plain data in, plain data out, so that any
``concurrent.futures`` executor (local processes, or a cluster's) can run it.

The tau that triggers the flip comes from ``spec.tau_source``: "truth" (no rendering),
or an estimator name (thesis, centered, refine3) run on the rendered frames, on the
host or, with ``via_device``, through the emulated device over the real protocol (with
the GAP8 timing model, so that its RESULT reports the GAP8's compute time).  With
``imu="corrected"`` (the default) the estimator de-rotates with the IMU's gyro and takes
the tilted plane from its normal, on the host as on the device (docs/MODEL.md, "A camera
that rotates"); "ignored" is the thesis's estimator.  The estimate passes through the EMA
filter (α = 0.99, clamp [0, 10] s) either way.

A rollout flies the realistic simulator (sim.config) from hover by default: its start
drawn from its seed (sim.spread), the flip late by the AI-deck's latency budget with the
estimator's compute time (the GAP8 cycle model for an estimator on the host; none for
ground truth), the landing's physics (sim.physics) and the HM01B0 (sim.sensor).
``realism="idealised"`` flies the first simulator instead.  Its result carries what the
spread drew, the latency, and the outcome.

A worker keeps its models and renderers for its lifetime (sim.cache): rollouts after
its first need not rebuild them, and fly the same, bit for bit.  TAUHIL_CACHE=off
rebuilds them every rollout.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from reference import ESTIMATORS, Ema, estimate
from reference.scene import CURRENT_SENSOR_MODEL, check_sensor_model
from sim.trigger import FLIP_TIMINGS
from studies.device import EMA_ALPHA, IMU_CORRECTIONS, TAU_CLAMP_S, connect, gap8_compute_s, imu_estimate_args
from studies.reward import reward

TAU_SOURCES = ("truth", *ESTIMATORS)
REALISMS = ("realistic", "idealised")
LATENCIES = ("budget", "fixed", "none")
SENSORS = ("hm01b0", "ideal")
DEVICE_URL = "emulator://?timing=gap8"


@dataclass(frozen=True)
class RolloutSpec:
    """One rollout as plain data: the policy, the seed and the conditions (units in the names)."""

    tau_cr_s: float
    my_n_mm: float
    seed: int = 0
    speed_m_s: float = 3.0
    angle_deg: float = 90.0
    fps: int = 100
    tau_source: str = "truth"
    via_device: bool = False
    noise_sigma: float = 0.005
    sensor_model: int = CURRENT_SENSOR_MODEL  # reference.scene's version
    realism: str = "realistic"
    launch: str = "hover"
    latency: str = "budget"
    latency_ms: float = 0.0  # with latency "fixed": the mean [ms]
    jitter_ms: float = 0.0  # with latency "fixed": the half-width of a uniform jitter [ms]
    sensor: str = "hm01b0"
    imu: str = "corrected"  # or "ignored": what an estimator does with the IMU (studies.device)
    flip_timing: str = "threshold"  # or "predicted": how the trigger times the flip (sim.trigger)

    def __post_init__(self) -> None:
        if self.tau_source not in TAU_SOURCES:
            raise ValueError(f"unknown tau source {self.tau_source!r}; expected one of {', '.join(TAU_SOURCES)}")
        check_sensor_model(self.sensor_model)
        for name, allowed in (("realism", REALISMS), ("latency", LATENCIES), ("sensor", SENSORS),
                              ("imu", IMU_CORRECTIONS), ("flip_timing", FLIP_TIMINGS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"unknown {name} {getattr(self, name)!r}; expected one of {', '.join(allowed)}")


def flight_config(spec: RolloutSpec):
    """The sim.config.FlightConfig a rollout flies."""
    from sim.config import FlightConfig
    from sim.latency import Latency
    from sim.sensor import Sensor

    common = dict(fps=spec.fps, speed_m_s=spec.speed_m_s, angle_deg=spec.angle_deg, tau_cr_s=spec.tau_cr_s,
                  my_n_mm=spec.my_n_mm, noise_sigma=spec.noise_sigma, seed=spec.seed, sensor_model=spec.sensor_model,
                  flip_timing=spec.flip_timing)
    if spec.realism == "idealised":
        return FlightConfig.idealised(**common)
    latency = Latency.fixed(spec.latency_ms * 1e-3, spec.jitter_ms * 1e-3) if spec.latency == "fixed" \
        else Latency(spec.latency)
    return FlightConfig(**common, launch=spec.launch, latency=latency,
                        sensor=Sensor() if spec.sensor == "hm01b0" else Sensor.ideal())


def tau_function(spec: RolloutSpec):
    """The trigger's tau for each frame (a sim.latency.TauReading), and a close() for what it opened."""
    from sim.latency import TauReading

    if spec.tau_source == "truth":
        return (lambda frame, t_s, truth, imu: truth.tau_s), (lambda: None)
    settings = ESTIMATORS[spec.tau_source]
    dt = 1.0 / spec.fps
    if spec.via_device:
        device = connect(DEVICE_URL, spec.tau_source, spec.imu)
        counter = iter(range(1 << 30))

        def from_device(frame, t_s, truth, imu):
            answer = device.process(frame, next(counter), t_s, imu.as_frame_fields())
            value = answer.result.tau_filtered_s if answer.result is not None else math.nan
            compute = answer.result.compute * 1e-6 if answer.result is not None else math.nan
            return TauReading(math.inf if math.isnan(value) else value, compute)

        return from_device, device.close
    ema = Ema(EMA_ALPHA, clamp=TAU_CLAMP_S)
    previous = []
    corrected = spec.imu == "corrected"

    def from_host(frame, t_s, truth, imu):
        value, passes = math.nan, None
        if previous:
            result = estimate(previous[-1], frame, dt, **settings, **imu_estimate_args(imu, spec.imu))
            value, passes = ema.update(result.tau_s), result.passes
        previous[:] = [frame]
        return TauReading(math.inf if math.isnan(value) else value,
                          gap8_compute_s(spec.tau_source, passes=passes, imu=corrected))

    return from_host, (lambda: None)


def uses_imu(spec: RolloutSpec) -> bool:
    """Whether the rollout's tau reads the IMU: a device is sent it with every frame; an
    estimator on the host reads it only to correct for it.  Without it the flight makes no
    readings (about 0.1 ms a frame), and flies the same."""
    return spec.via_device or (spec.tau_source != "truth" and spec.imu == "corrected")


def rollout(spec: RolloutSpec) -> dict:
    """Fly the policy once; returns the spec, what its start drew, the outcome and the reward."""
    from sim.cache import cache_if_enabled  # here, so that the command line's parser need not load MuJoCo
    from sim.flight import fly

    config = flight_config(spec)
    tau, close = tau_function(spec)
    try:
        result = fly(config, tau, render=spec.tau_source != "truth", cache=cache_if_enabled(),
                     imu_readings=uses_imu(spec))
    finally:
        close()
    outcome = result.outcome
    touched = outcome.body_contact or outcome.rotor_contact
    start = result.start
    drawn = {"start_phase": start.phase, "speed_factor": start.speed_factor,
             "direction_error_deg": start.direction_error_deg, "start_tilt_deg": start.tilt_deg,
             "start_rate_rad_s": math.sqrt(sum(w * w for w in start.rates_rad_s))}
    return {**asdict(spec), **outcome.as_dict(), **drawn, "pad_times_s": None, "min_clearance_m": result.min_clearance_m,
            "trigger_s": result.trigger_s, "trigger_tau_true_s": result.trigger_tau_true_s,
            "latency_s": result.latency_s, "flip_s": result.flip_s,
            # the approach keeps its speed until the flip, so tau falls at 1 s per s from the trigger frame's
            "flip_tau_true_s": result.trigger_tau_true_s - (result.flip_s - result.trigger_s),
            "reward": reward(result.min_clearance_m, outcome.impact_pitch_deg, outcome.pads_attached, touched)}
