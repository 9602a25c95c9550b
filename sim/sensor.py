"""The HM01B0 as a sensor: exposure and motion blur, rolling shutter, gain, flicker, noise.

``Sensor`` holds the parameters (sim/README.md gives each default's source) and the
arithmetic that turns rendered images into a frame; sim.camera renders, sim.exposure
schedules the renders.  Times (docs/MODEL.md, "Camera and sensor"):

* A frame's time stamp t is the middle of its middle row's exposure.  Row r is exposed
  over [c_r − E/2, c_r + E/2], c_r = t + (r − (H − 1)/2) t_row: the rolling shutter
  reads one row every t_row, and each row integrates for the exposure E before it is read.
* Motion blur is the average of the scene over each row's exposure.  The scene is
  rendered on a grid of sub-frame times and each row takes the integral over its
  exposure of the piecewise-linear interpolation between sub-frames (``row_weights``).
  The grid's spacing follows the image's motion (``subframe_spacing_s``): the largest of
  ``subframe_s`` × 1, 2, 4 ... up to ``max_subframe_s`` over which the image moves by at
  most ``subframe_motion_px``, so that a slow approach far from the ceiling needs few
  renders and the last frames before the flip many.  With blur off a row sees the scene
  at c_r; with the rolling shutter off every row's c_r is t.
* Light: a global gain per frame, 1 + N(0, σ_gain) (the auto-exposure's steps), and the
  lamps' flicker, L(τ) = 1 + m sin(2π f τ + φ) with φ uniform per flight, integrated
  over each row's exposure (``flicker_rows``): at 100 FPS and 100 Hz every frame samples
  the same phase, so the rolling shutter turns flicker into fixed horizontal bands.
* Noise: read noise of σ_read [full scale] and shot noise of a Poisson count, σ² = n for n
  electrons, with ``electrons_full_scale`` electrons at grey level 255, then 8 bits.

``Sensor.ideal()`` is the thesis's camera: an instantaneous image with Gaussian noise
(sensor model 2's frames, bit for bit).  The latency budget (sim.latency) counts the
sensor's lag, E/2 + H t_row/2, whatever is rendered: it is how long the last row takes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reference.scene import FULL_SCALE_LEVELS
from sim.checks import check_numbers

SENSOR_STREAM = 3  # the flicker phase and the per-frame gain: seed entropy [seed, SENSOR_STREAM]


@dataclass(frozen=True)
class Sensor:
    """The HM01B0 at 100 FPS (defaults) or an ideal camera (``Sensor.ideal()``).  Units: s, Hz."""

    exposure_s: float = 4e-3
    row_time_s: float = 62.5e-6
    blur: bool = True
    rolling_shutter: bool = True
    subframe_s: float = 1e-3
    max_subframe_s: float = 8e-3
    subframe_motion_px: float = 0.5
    gain_sigma: float = 0.01
    flicker_hz: float = 100.0
    flicker_depth: float = 0.08
    electrons_full_scale: float = 20_000.0

    def __post_init__(self) -> None:
        check_numbers(self, "sensor", {"exposure_s": 0.1, "row_time_s": 1e-3, "subframe_s": 0.1, "max_subframe_s": 0.1,
                                       "subframe_motion_px": 100.0, "gain_sigma": 0.2, "flicker_hz": 1e4,
                                       "flicker_depth": 1.0, "electrons_full_scale": 1e9})
        if self.blur and self.exposure_s <= 0:
            raise ValueError("motion blur needs an exposure > 0 s")
        if self.renders_over_time and self.subframe_s <= 0:
            raise ValueError("blur or a rolling shutter needs sub-frames: subframe_s > 0")

    @classmethod
    def ideal(cls) -> "Sensor":
        """An instantaneous image, Gaussian noise only: the thesis's camera."""
        return cls(0.0, 0.0, False, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def renders_over_time(self) -> bool:
        """True when a frame is made of sub-frames at several times."""
        return self.blur or (self.rolling_shutter and self.row_time_s > 0)

    def lag_s(self, height: int) -> float:
        """From the time stamp until the last row is read out [s]: E/2 + H t_row/2."""
        return 0.5 * self.exposure_s + 0.5 * height * self.row_time_s

    def row_centres_s(self, t_s: float, height: int) -> np.ndarray:
        """c_r [s]: when row r is in the middle of its exposure, as rendered."""
        rows = np.arange(height) - 0.5 * (height - 1)
        step = self.row_time_s if self.rolling_shutter else 0.0
        return t_s + rows * step

    def subframe_spacing_s(self, motion_px_s: float) -> float:
        """The sub-frames' spacing [s] for an image moving at ``motion_px_s`` at its fastest:
        subframe_s doubled while the motion over it stays within subframe_motion_px."""
        spacing = self.subframe_s
        while spacing * 2 <= self.max_subframe_s + 1e-12 and motion_px_s * spacing * 2 <= self.subframe_motion_px:
            spacing *= 2
        return spacing

    def span_s(self, height: int) -> tuple[float, float]:
        """(before, after) [s]: how far the rendered exposures reach around the time stamp."""
        half = 0.5 * self.exposure_s if self.blur else 0.0
        rows = 0.5 * (height - 1) * self.row_time_s if self.rolling_shutter else 0.0
        return rows + half, rows + half


def hat_integral(u: np.ndarray) -> np.ndarray:
    """∫_{-inf}^{u} max(0, 1 - |s|) ds: the antiderivative of the unit hat."""
    u = np.clip(u, -1.0, 1.0)
    return np.where(u < 0, 0.5 * (u + 1.0) ** 2, 1.0 - 0.5 * (1.0 - u) ** 2)


def row_weights(sensor: Sensor, centres_s: np.ndarray, times_s: np.ndarray, step_s: float | None = None) -> np.ndarray:
    """(H, K) weights: row r of the frame is Σ_j w[r, j] × sub-frame j (taken at times_s[j],
    evenly spaced by ``step_s``, subframe_s unless given): the mean over the row's exposure
    of the linear interpolation between sub-frames.  Rows sum to 1."""
    step = sensor.subframe_s if step_s is None else step_s
    centres = centres_s[:, None]
    nodes = np.asarray(times_s, dtype=float)[None, :]
    if sensor.blur:
        half = 0.5 * sensor.exposure_s
        upper = hat_integral((centres + half - nodes) / step)
        lower = hat_integral((centres - half - nodes) / step)
        weights = (upper - lower) * step / sensor.exposure_s
    else:
        weights = np.maximum(0.0, 1.0 - np.abs(centres - nodes) / step)
    return weights / weights.sum(axis=1, keepdims=True)  # the ends of the grid: exact for a covered window


def flicker_rows(sensor: Sensor, centres_s: np.ndarray, phase_rad: float) -> np.ndarray:
    """(H,) the mean light over each row's exposure, L = 1 + m sin(2π f τ + φ)."""
    if sensor.flicker_depth == 0 or sensor.flicker_hz == 0:
        return np.ones_like(centres_s)
    omega = 2.0 * math.pi * sensor.flicker_hz
    if sensor.exposure_s == 0:
        return 1.0 + sensor.flicker_depth * np.sin(omega * centres_s + phase_rad)
    half = 0.5 * sensor.exposure_s
    swing = np.cos(omega * (centres_s - half) + phase_rad) - np.cos(omega * (centres_s + half) + phase_rad)
    return 1.0 + sensor.flicker_depth * swing / (omega * sensor.exposure_s)


def add_noise(sensor: Sensor, levels: np.ndarray, read_sigma: float, normals: np.ndarray) -> np.ndarray:
    """Read and shot noise on float32 grey levels (overwritten), clip, 8 bits; ``normals``
    (float32 standard normals of the frame's shape, overwritten) are the frame's draw.
    Without shot noise this is sensor model 2 (reference.scene.noise_v2), draw for draw."""
    from reference.scene import noise_v2

    scratch = normals
    if sensor.electrons_full_scale <= 0:
        scratch *= np.float32(read_sigma * FULL_SCALE_LEVELS)
        levels += scratch
        return noise_v2(levels, 0.0, None)
    # variance [levels^2]: (σ_read 255)^2 + level × 255 / electrons at full scale
    variance = np.maximum(levels, 0.0) * np.float32(FULL_SCALE_LEVELS / sensor.electrons_full_scale)
    variance += np.float32((read_sigma * FULL_SCALE_LEVELS) ** 2)
    scratch *= np.sqrt(variance, out=variance)
    levels += scratch
    return noise_v2(levels, 0.0, None)


class LightDraws:
    """A flight's random light: the flicker phase, then one gain per frame, from the
    flight's sensor stream."""

    def __init__(self, sensor: Sensor, seed: int) -> None:
        self.sensor = sensor
        self.rng = np.random.default_rng([seed, SENSOR_STREAM])
        self.phase_rad = float(self.rng.uniform(0.0, 2.0 * math.pi))

    def frame_gain(self) -> float:
        """The next frame's global gain."""
        draw = self.rng.standard_normal()
        return 1.0 + self.sensor.gain_sigma * float(draw)
