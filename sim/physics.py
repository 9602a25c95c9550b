"""What the landing's physics includes: the gear, the pads' limits, rotor drag, the verdicts.

``Physics()`` is the realistic model (docs/MODEL.md, "Landing"; sim/README.md gives each
number's source or calibration):

* gear "compliant": legs on sprung, damped hinges (sim.model), so the thin plastic of the
  Narrow-Long gear bends and absorbs the impact, as the thesis says it does;
* pads catch only when they press on the ceiling with at least ``catch_min_n`` and slide
  along it at no more than ``catch_max_slip_m_s`` (a skidding pad can catch later, once
  it slows down), and let go when pulled with more than ``hold_max_n`` (sim.landing);
* rotor drag, F = −K (Σ ω_i) v in the body frame (Förster 2015), at all times; before the
  trigger the velocity controller feeds it forward, as the Crazyflie's integral terms
  cancel it in steady flight;
* a rotor or body strike on the ceiling before the pads hold is a ``crash``.

``Physics.idealised()`` is the first simulator: rigid legs, pads that stick on any touch
and never let go, no drag, and strikes that still count as landings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.checks import check_choice, check_numbers
from sim.model import GEARS

PAD_CATCH_MIN_N = 0.05
PAD_CATCH_MAX_SLIP_M_S = 1.0
PAD_HOLD_MAX_N = 3.0


@dataclass(frozen=True)
class Physics:
    """The landing's physics (see the module docstring).  Units: N, m/s."""

    gear: str = "compliant"
    catch_min_n: float = PAD_CATCH_MIN_N
    catch_max_slip_m_s: float = PAD_CATCH_MAX_SLIP_M_S
    hold_max_n: float = PAD_HOLD_MAX_N
    drag: bool = True
    crash: bool = True

    def __post_init__(self) -> None:
        check_choice("gear", self.gear, GEARS)
        check_numbers(self, "physics", dict.fromkeys(("catch_min_n", "catch_max_slip_m_s", "hold_max_n"), math.inf),
                      "a number >= 0 (inf for no limit)", finite=False)

    @classmethod
    def idealised(cls) -> "Physics":
        """The first simulator's landing: rigid, sticky on any touch, no drag, no crash verdict."""
        return cls("rigid", 0.0, math.inf, math.inf, False, False)

    @property
    def pads_limited(self) -> bool:
        """True when pads may skid or let go (so contact forces must be read)."""
        return self.catch_min_n > 0 or math.isfinite(self.catch_max_slip_m_s) or math.isfinite(self.hold_max_n)
