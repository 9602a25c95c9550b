"""tauhil's simulation: MuJoCo model, camera, control, flight and landing.

MuJoCo picks its GL backend when it is first imported, so this package chooses one
first, unless the environment already set ``MUJOCO_GL``: EGL (CPU rendering through
Mesa's llvmpipe) when libEGL is installed, else OSMesa when libOSMesa is, else EGL,
whose failure sim.camera then explains with the packages to install.

It also asks llvmpipe to rasterise in the rendering thread (``LP_NUM_THREADS=0``),
unless the environment says otherwise: a 160 x 160 frame is too small to share out.
Drawing the whole scene, a render took 1.59 ms against 2.00 ms with two rasteriser
threads (medians of three runs in turn on a 2-core machine, the same pixels); drawing the
ceiling alone, as sim.camera does, 0.64-0.67 ms against 0.56-0.79 ms (three runs each),
no gain, while those threads would compete with the flight, the device and the other
workers for the cores.
"""

import ctypes.util
import os


def choose_gl_backend(environ=os.environ, find_library=ctypes.util.find_library) -> str:
    """The MUJOCO_GL to use: the environment's, or egl, falling back to osmesa."""
    if environ.get("MUJOCO_GL"):
        return environ["MUJOCO_GL"]
    if find_library("EGL") is None and find_library("OSMesa") is not None:
        return "osmesa"
    return "egl"


os.environ["MUJOCO_GL"] = choose_gl_backend()
os.environ.setdefault("LP_NUM_THREADS", "0")  # read by Mesa when the first GL context is made
