"""tauhil's simulation: MuJoCo model, camera, control, flight and landing.

MuJoCo picks its GL backend when it is first imported, so this package sets
``MUJOCO_GL=egl`` (CPU rendering through Mesa; ``osmesa`` works too) unless the
environment already chose one.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
