"""The golden case list, ``golden/cases.toml``: one frozen dataclass per case.

Each case is a seeded constant-velocity flight under a ceiling, rendered by
``reference.scene``, and the estimator settings to run on its frames.  A case may tilt
the camera (``tilt_deg`` from the vertical, toward ``tilt_azimuth_deg``) and turn it at a
constant body rate; with ``imu = true`` the estimator is given the IMU's gyro and
ceiling normal for each pair (reference.imu), which the case stores as inputs.  A case
may expose each row for ``exposure_s`` (motion blur) and read its rows ``row_time_s``
apart (a rolling shutter), rendered by reference.exposure; frame k is stamped k/fps,
the middle of its middle row's exposure, and its truth is taken there.
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import math

import numpy as np

from reference import (CheckerPattern, ConstantRates, Scene, SinePattern, UniformPattern, flight, imu_between, tilted,
                       truth_of)
from reference.estimator import SCHEMES
from reference.exposure import exposed_frame

CASES_FORMAT_VERSION = 1
PATTERNS = ("sine", "checker", "uniform")


@dataclass(frozen=True)
class GoldenCase:
    """One golden case.  Units: metres, seconds, m/s; noise σ as a fraction of full scale."""

    name: str
    seed: int
    pattern: str  # "sine" (period_m), "checker" (square_m) or "uniform"
    period_m: float = 0.25
    square_m: float = 0.1
    noise_sigma: float = 0.005
    blur_sigma_px: float = 0.0
    supersample: int = 4
    start_depth_m: float = 1.0
    velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 3.0)
    fps: int = 100
    n_frames: int = 6
    tilt_deg: float = 0.0
    tilt_azimuth_deg: float = 0.0
    body_rate_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    exposure_s: float = 0.0  # each row's exposure [s]: 0 is an instant
    row_time_s: float = 0.0  # from one row's exposure to the next one's [s]: 0 is a global shutter
    scheme: str = "thesis"
    stride: int = 1
    refine: int = 0
    imu: bool = False
    note: str = ""

    def __post_init__(self) -> None:
        if self.pattern not in PATTERNS:
            raise ValueError(f"case {self.name}: unknown pattern {self.pattern!r}; expected one of {', '.join(PATTERNS)}")
        if self.scheme not in SCHEMES:
            raise ValueError(f"case {self.name}: unknown scheme {self.scheme!r}; expected one of {', '.join(SCHEMES)}")
        if self.n_frames < 2:
            raise ValueError(f"case {self.name}: n_frames must be at least 2, got {self.n_frames}")
        for key in ("exposure_s", "row_time_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and 0.0 <= value < self.dt_s):
                raise ValueError(f"case {self.name}: {key} must be in [0, 1/fps), got {value!r}")

    @property
    def exposed(self) -> bool:
        """Whether the frames take time: an exposure, or a rolling shutter."""
        return self.exposure_s > 0 or self.row_time_s > 0

    @property
    def dt_s(self) -> float:
        """The interval between frames [s]."""
        return 1.0 / self.fps

    def scene(self) -> Scene:
        """The case's ceiling and sensor."""
        pattern = {"sine": lambda: SinePattern(self.period_m),
                   "checker": lambda: CheckerPattern(self.square_m),
                   "uniform": lambda: UniformPattern(0.5)}[self.pattern]()
        return Scene(pattern=pattern, supersample=self.supersample, blur_sigma_px=self.blur_sigma_px,
                     noise_sigma=self.noise_sigma, quantise=True)

    def motion(self) -> ConstantRates:
        """The camera's path: from ``start_depth_m`` below the ceiling at x = y = 0, tilted
        and turning from t = 0."""
        attitude = tilted(math.radians(self.tilt_deg), math.radians(self.tilt_azimuth_deg))
        return ConstantRates((0.0, 0.0, self.scene().ceiling_m - self.start_depth_m), self.velocity_m_s,
                             tuple(map(tuple, attitude)), self.body_rate_rad_s)

    def render(self):
        """The case's frames and truths: list of (t_s, uint8 frame, Truth).  Exposed frames
        draw their noise from one generator seeded with the case's seed, frame after frame,
        as reference.scene.flight does."""
        scene, motion = self.scene(), self.motion()
        if not self.exposed:
            return list(flight(scene, motion, self.fps, self.seed, n_frames=self.n_frames, min_depth_m=0.0))
        rng = np.random.default_rng(self.seed)
        times = [k / self.fps for k in range(self.n_frames)]
        return [(t, exposed_frame(scene, motion, t, self.exposure_s, self.row_time_s, rng),
                 truth_of(motion, t, scene.ceiling_m)) for t in times]

    def imu_inputs(self, t_s: np.ndarray) -> dict[str, np.ndarray]:
        """What FRAME carries for each frame, float32 as the protocol sends it: the gyro
        averaged over the interval before it (row 0: zeros, no interval) and the normal."""
        motion = self.motion()
        gyro = [np.zeros(3)] + [imu_between(motion, t0, t1)[0] for t0, t1 in zip(t_s, t_s[1:])]
        normal = [imu_between(motion, t - self.dt_s, t)[1] for t in t_s]
        return {"gyro_rad_s": np.array(gyro, dtype=np.float32), "normal": np.array(normal, dtype=np.float32)}

    def truth_at(self, t_s: float):
        """Analytic truth at t [s]."""
        return truth_of(self.motion(), t_s, self.scene().ceiling_m)

    def scene_parameters(self) -> dict:
        """The parameters that determine the input frames (not the estimator settings)."""
        estimator = {"scheme", "stride", "refine", "imu", "note", "name"}
        scene = {k: v for k, v in asdict(self).items() if k not in estimator}
        if not (self.tilt_deg or self.body_rate_rad_s != (0.0, 0.0, 0.0)):  # as recorded before cameras turned
            for key in ("tilt_deg", "tilt_azimuth_deg", "body_rate_rad_s"):
                scene.pop(key)
        if not self.exposed:  # as recorded before frames took time
            for key in ("exposure_s", "row_time_s"):
                scene.pop(key)
        return scene

    def estimator_settings(self) -> dict:
        """The keyword arguments of reference.estimate."""
        return {"scheme": self.scheme, "stride": self.stride, "refine": self.refine}


def load_cases(path: Path) -> list[GoldenCase]:
    """Parse the case list.  Raises ValueError naming the file on any problem."""
    try:
        document = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise ValueError(f"cannot read case list {path}: {error}") from None
    version = document.get("format_version")
    if version != CASES_FORMAT_VERSION:
        raise ValueError(f"{path}: format_version {version!r} is not the supported {CASES_FORMAT_VERSION}")
    known = {f.name for f in fields(GoldenCase)}
    cases = []
    for entry in document.get("case", []):
        unknown = set(entry) - known
        if unknown:
            raise ValueError(f"{path}: case {entry.get('name', '?')} has unknown keys {sorted(unknown)}")
        for key in ("velocity_m_s", "body_rate_rad_s"):
            if key in entry:
                entry = {**entry, key: tuple(float(v) for v in entry[key])}
        try:
            cases.append(GoldenCase(**entry))
        except TypeError as error:
            raise ValueError(f"{path}: case {entry.get('name', '?')}: {error}") from None
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: case names must be unique")
    if not cases:
        raise ValueError(f"{path}: no [[case]] entries")
    return cases
