"""tauhil's reference estimator: pure NumPy, arrays in and results out, no I/O.

The device kernel, the emulator, HIL runs and the studies are all checked against this
package.  See SPEC §2 for the equations, and reference.estimator for the conventions.
"""

from reference.camera import Camera
from reference.ema import Ema
from reference.estimator import ESTIMATORS, SCHEMES, Estimate, estimate
from reference.sampling import stride_cost
from reference.scene import (CheckerPattern, ConstantVelocity, Scene, SinePattern, Truth, UniformPattern,
                             approach, flight, ground_truth)

__all__ = ["Camera", "Ema", "Estimate", "ESTIMATORS", "SCHEMES", "estimate", "stride_cost", "CheckerPattern",
           "ConstantVelocity", "Scene", "SinePattern", "Truth", "UniformPattern", "approach", "flight", "ground_truth"]
