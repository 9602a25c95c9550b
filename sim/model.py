"""The MuJoCo scene: a Crazyflie 2.1 with Narrow-Long landing gear under a textured ceiling.

``build(pattern, ceiling_m)`` returns the compiled model.  The MJCF is generated here
from sim.params, so that every number has one source; the ceiling texture is made
procedurally and handed to MuJoCo as an in-memory PNG.

Texture (docs/MODEL.md, "Camera and sensor"): one exact period of the pattern as an N x N tile, N = 1024, on a
plane with ``texuniform="true"``, where one tile spans 2/texrepeat metres, so
``texrepeat = 2/period``.  A texel is then 0.24 mm at L = 0.25 m, a quarter of a pixel's
footprint at the closest frame (d = 0.1 m: 1.1 mm), so texture filtering does not limit
accuracy.  Rendered values equal texel values: a headlight with ambient 1 and no
diffuse or specular light, a material with no specular, and a linear colour space.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

import mujoco
import numpy as np

from reference import Camera
from sim import params as P
from sim.checks import check_choice

TEXTURE_TEXELS = 1024
CHASE_CAMERA = "chase"
CHASE_DISTANCE_M = 0.6  # the Crazyflie (9 cm across its rotors) spans about a fifth of the chase view
CHASE_ELEVATION_DEG = 20.0  # looking up at the vehicle, so the ceiling comes into view as it nears
CHASE_FOVY_DEG = 50.0
CEILING_GROUP = 2
"""The ceiling's geom group: the only geoms the onboard camera renders (sim.camera).  The
vehicle lies behind the camera's image plane, so leaving its geoms out changes no pixel
(tests/test_sim.py), and a render costs about half as much (bench/sim.py).  The
chase view (studies.video) shows every group MuJoCo shows by default, this one too."""


@dataclass(frozen=True)
class CeilingPattern:
    """kind "sine" (period_m = L, thesis eqs 3.2-3.4) or "checker" (period_m = square side)."""

    kind: str = "sine"
    period_m: float = 0.25

    def __post_init__(self) -> None:
        if self.kind not in ("sine", "checker"):
            raise ValueError(f"pattern must be sine or checker, got {self.kind!r}")
        if not self.period_m > 0:
            raise ValueError(f"pattern period must be > 0 m, got {self.period_m!r}")

    @property
    def tile_m(self) -> float:
        """World size of one texture tile: one sine period, or two checker squares."""
        return self.period_m if self.kind == "sine" else 2.0 * self.period_m

    def tile(self, n: int = TEXTURE_TEXELS) -> np.ndarray:
        """One tile, (n, n) uint8, sampled at texel centres."""
        u = (np.arange(n) + 0.5) / n
        if self.kind == "sine":
            s = 0.25 * (np.sin(2 * np.pi * u) + 1.0)
            values = s[None, :] + s[:, None]
        else:
            half = u >= 0.5
            values = (half[None, :] ^ half[:, None]).astype(float)
        return np.rint(values * 255.0).astype(np.uint8)


def png_grey(image: np.ndarray) -> bytes:
    """A minimal 8-bit greyscale PNG (one IDAT, no filtering, stored without compression:
    it goes straight to MuJoCo in memory, and deflating a 1024² tile took 17 ms of a 28 ms
    build)."""
    height, width = image.shape

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    raw = b"".join(b"\x00" + image[r].tobytes() for r in range(height))
    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 0)) + chunk(b"IEND", b"")


def vec(values) -> str:
    """Numbers as an MJCF attribute."""
    return " ".join(f"{v:.6g}" for v in values)


GEARS = ("compliant", "rigid")


def leg_axes(pivot, pad) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The leg's unit direction and two unit axes perpendicular to it (the hinges' axes):
    one horizontal, one in the leg's vertical plane."""
    direction = np.subtract(pad, pivot, dtype=float)
    direction /= np.linalg.norm(direction)
    across = np.cross(direction, (0.0, 0.0, 1.0))
    across /= np.linalg.norm(across)
    return direction, across, np.cross(direction, across)


def rigid_leg(i: int) -> tuple[str, str]:
    """Leg i as massless geoms of the body, and its pad's equality to the world."""
    pivot, pad = P.LEG_PIVOTS_M[i], P.PAD_POSITIONS_M[i]
    geoms = (f'<geom name="leg{i}" type="capsule" size="{P.LEG_RADIUS_M}" fromto="{vec(pivot)} {vec(pad)}" '
             f'mass="0" contype="0" conaffinity="0" rgba="0.6 0.6 0.6 1"/>'
             f'<geom name="pad{i}" type="sphere" size="{P.PAD_RADIUS_M}" pos="{vec(pad)}" mass="0" '
             f'rgba="0.9 0.3 0.1 1"/>')
    equality = (f'<connect name="stick{i}" body1="cf" body2="world" anchor="{vec(pad)}" active="false" '
                f'solref="{P.EQUALITY_SOLREF}"/>')
    return geoms, equality


def compliant_leg(i: int) -> tuple[str, str]:
    """Leg i as a body hinged at its pivot about two axes, with the stiffness and damping of
    sim.params, and its pad's equality to the world (anchored in the leg's frame)."""
    pivot, pad = P.LEG_PIVOTS_M[i], P.PAD_POSITIONS_M[i]
    tip = np.subtract(pad, pivot, dtype=float)
    _, across, along = leg_axes(pivot, pad)
    stiffness, damping = P.leg_stiffness_n_m_rad(), P.leg_damping_n_m_s_rad()
    joints = "".join(f'<joint name="leg{i}_{name}" type="hinge" axis="{vec(axis)}" stiffness="{stiffness:.6g}" '
                     f'damping="{damping:.6g}" limited="true" range="{-P.LEG_RANGE_RAD} {P.LEG_RANGE_RAD}"/>'
                     for name, axis in (("across", across), ("along", along)))
    rod_kg = P.LEG_ROD_FRACTION * P.LEG_MASS_KG  # the rod, and the pad at its end
    body = (f'<body name="leg{i}" pos="{vec(pivot)}">{joints}'
            f'<geom name="leg{i}" type="capsule" size="{P.LEG_RADIUS_M}" fromto="0 0 0 {vec(tip)}" '
            f'mass="{rod_kg:.6g}" contype="0" conaffinity="0" rgba="0.6 0.6 0.6 1"/>'
            f'<geom name="pad{i}" type="sphere" size="{P.PAD_RADIUS_M}" pos="{vec(tip)}" '
            f'mass="{P.LEG_MASS_KG - rod_kg:.6g}" rgba="0.9 0.3 0.1 1"/></body>')
    equality = (f'<connect name="stick{i}" body1="leg{i}" body2="world" anchor="{vec(tip)}" active="false" '
                f'solref="{P.EQUALITY_SOLREF}"/>')
    return body, equality


def leg_masses() -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Each compliant leg's parts: (mass [kg], centre [m, body frame], inertia about the
    centre along the body's axes [kg m^2]): the rod (LEG_ROD_FRACTION of the leg's mass, a
    thin rod, m L^2/12 about axes across it) and the pad at its end (a point)."""
    rod = P.LEG_ROD_FRACTION * P.LEG_MASS_KG
    parts = []
    for pivot, pad in zip(P.LEG_PIVOTS_M, P.PAD_POSITIONS_M):
        direction, _, _ = leg_axes(pivot, pad)
        own = rod * P.LEG_LENGTH_M ** 2 / 12.0 * (1.0 - direction ** 2)
        parts.append((rod, 0.5 * (np.array(pivot) + np.array(pad)), own))
        parts.append((P.LEG_MASS_KG - rod, np.array(pad, dtype=float), np.zeros(3)))
    return parts


def body_inertia(gear: str) -> tuple[float, tuple[float, float, float], tuple[float, float, float]]:
    """The central body's mass [kg], centre of mass [m] and diagonal inertia about it [kg m^2]:
    the vehicle's less the compliant legs' (rods and pads), so that the whole keeps the
    original's mass, centre (the body's origin) and inertia."""
    if gear == "rigid":
        return P.MASS_KG, (0.0, 0.0, 0.0), P.INERTIA_KG_M2
    parts = leg_masses()
    mass = P.MASS_KG - sum(m for m, _, _ in parts)
    centre = -sum(m * c for m, c, _ in parts) / mass
    legs = np.zeros(3)
    for m, c, own in parts:
        legs += m * np.array([c[1] ** 2 + c[2] ** 2, c[0] ** 2 + c[2] ** 2, c[0] ** 2 + c[1] ** 2]) + own
    shift = mass * np.array([centre[1] ** 2 + centre[2] ** 2, centre[0] ** 2 + centre[2] ** 2,
                             centre[0] ** 2 + centre[1] ** 2])
    inertia = np.array(P.INERTIA_KG_M2) - legs - shift
    return mass, tuple(float(v) for v in centre), tuple(float(v) for v in inertia)


def chase_camera() -> str:
    """The chase camera of the video (studies.video): beside the vehicle, on its -y side so
    that the pitch flip is seen in profile, a little below it and looking up at it.  It
    follows the vehicle's centre of mass without turning (MuJoCo's ``trackcom``)."""
    elevation = math.radians(CHASE_ELEVATION_DEG)
    s, c = math.sin(elevation), math.cos(elevation)
    offset = (0.0, -CHASE_DISTANCE_M * c, -CHASE_DISTANCE_M * s)
    return (f'<camera name="{CHASE_CAMERA}" mode="trackcom" pos="{vec(offset)}" xyaxes="1 0 0 0 {-s:.6g} {c:.6g}" '
            f'fovy="{CHASE_FOVY_DEG}"/>')


def mjcf(pattern: CeilingPattern, ceiling_m: float, fovy_deg: float, gear: str = "compliant") -> str:
    """The scene's MJCF text (see the module docstring)."""
    check_choice("gear", gear, GEARS)
    mass, centre, inertia = body_inertia(gear)
    rotors, legs, equalities, actuators = [], [], [], []
    for i, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        x, y = sx * P.ARM_M, sy * P.ARM_M
        spin = 1 if i % 2 == 0 else -1  # alternate spin: the drag torques cancel in hover
        rotors.append(f'<geom name="rotor{i}" type="cylinder" size="{P.ROTOR_RADIUS_M} {P.ROTOR_HALF_HEIGHT_M}" '
                      f'pos="{x} {y} {P.ROTOR_Z_M}" mass="0" rgba="0.2 0.2 0.2 0.4"/>'
                      f'<site name="rotor{i}" pos="{x} {y} {P.ROTOR_Z_M}"/>')
        actuators.append(f'<general name="motor{i}" site="rotor{i}" gear="0 0 1 0 0 {-spin * P.TORQUE_RATIO_M}" '
                         f'ctrllimited="true" ctrlrange="0 {P.MAX_THRUST_N:.6g}"/>')
        leg, equality = (compliant_leg if gear == "compliant" else rigid_leg)(i)
        legs.append(leg)
        equalities.append(equality)
    repeat = 2.0 / pattern.tile_m
    return f"""
<mujoco model="crazyflie_ceiling">
  <compiler angle="radian"/>
  <option timestep="{P.TIMESTEP_S}" integrator="implicitfast" gravity="0 0 {-P.GRAVITY_M_S2}"/>
  <visual>
    <quality offsamples="0" shadowsize="0"/>
    <headlight ambient="1 1 1" diffuse="0 0 0" specular="0 0 0"/>
    <map znear="0.002"/>
  </visual>
  <asset>
    <texture name="ceiling" type="2d" file="ceiling.png" colorspace="linear"/>
    <material name="ceiling" texture="ceiling" texuniform="true" texrepeat="{repeat:.9g} {repeat:.9g}"
              specular="0" shininess="0" reflectance="0" rgba="1 1 1 1"/>
  </asset>
  <default>
    <geom solref="{P.CONTACT_SOLREF}" solimp="{P.CONTACT_SOLIMP}" condim="3" friction="1 0.005 0.0001"/>
  </default>
  <worldbody>
    <geom name="ceiling" type="plane" size="6 6 1" pos="0 0 {ceiling_m}" quat="0 1 0 0" material="ceiling"
          group="{CEILING_GROUP}"/>
    <body name="cf" pos="0 0 0.3">
      <freejoint name="cf"/>
      <inertial pos="{vec(centre)}" mass="{mass:.9g}" diaginertia="{vec(inertia)}"/>
      <geom name="body" type="box" size="{vec(P.BODY_HALF_SIZE_M)}" mass="0" rgba="0.1 0.1 0.1 1"/>
      {"".join(rotors)}
      {"".join(legs)}
      <camera name="up" pos="0 0 {P.CAMERA_Z_M}" quat="0 1 0 0" fovy="{fovy_deg:.9g}"/>
      {chase_camera()}
    </body>
  </worldbody>
  <equality>{"".join(equalities)}</equality>
  <actuator>{"".join(actuators)}</actuator>
</mujoco>
"""


def build(pattern: CeilingPattern = CeilingPattern(), ceiling_m: float = P.CEILING_HEIGHT_M,
          camera: Camera = Camera(), gear: str = "compliant") -> mujoco.MjModel:
    """The compiled model.  The camera's vertical field of view comes from ``camera``
    (f and pixel size, docs/MODEL.md "Conventions"); MuJoCo renders square pixels, so fovy fixes f_px.
    ``gear``: "compliant" legs (bodies on sprung hinges) or "rigid" ones (geoms of the body)."""
    if not ceiling_m > 0:
        raise ValueError(f"ceiling height must be > 0 m, got {ceiling_m!r}")
    fovy_deg = float(np.degrees(2 * np.arctan(0.5 * camera.height * camera.pixel_m / camera.f_m)))
    xml = mjcf(pattern, ceiling_m, fovy_deg, gear)
    return mujoco.MjModel.from_xml_string(xml, assets={"ceiling.png": png_grey(pattern.tile())})
