"""When a frame's tau starts the flip: the trigger's two timings.

``threshold`` (the thesis's rule, the default): a frame whose tau is at or below tau_cr
fires, and the flip starts a latency after that frame's capture (sim.latency).  The flip
then lands anywhere within one frame period past tau_cr, and every millisecond the
compute time varies (a refinement pass more or less) moves it further.

``predicted``: the flight controller also uses what it knows of a result when it
arrives: its age (the sensor's lag, the hand-off, the compute time the device reports and
the UART: every part of the latency but the wait for the 500 Hz tick), and that in a
steady approach tau falls by one second per second.  Frame k predicts that tau reaches
tau_cr at capture + (tau_k - tau_cr).  It fires when that instant comes before the next
frame's result can arrive (capture + period + age); the flip starts then, at the next
tick, or as soon as the result is in if that is later.  The frame period's quantisation
and the compute time's spread drop out, which leaves the estimate's own error and the
tick.  tau_cr then means the tau at which the flip starts.  (sim/README.md, "Trigger";
docs/MODEL.md, "Vehicle and control".)
"""

from __future__ import annotations

import math

FLIP_TIMINGS = ("threshold", "predicted")


def fires(timing: str, tau_s: float, tau_cr_s: float, period_s: float, age_s: float) -> bool:
    """Whether a frame with this tau [s] starts the flip; ``age_s``: the known part of its
    latency [s] (sim.latency.Latency.known_s), ``period_s``: the frame period [s]."""
    if math.isnan(tau_s):
        return False
    if timing == "threshold":
        return tau_s <= tau_cr_s
    return tau_s - tau_cr_s < period_s + age_s


def flip_delay_s(timing: str, tau_s: float, tau_cr_s: float, latency_s: float, age_s: float) -> float:
    """For a frame that fires: the delay [s] from its capture to the flip.  ``latency_s``
    is the drawn latency, of which ``age_s`` is the part the controller knows."""
    if timing == "threshold":
        return latency_s
    return max(latency_s, tau_s - tau_cr_s + (latency_s - age_s))  # the unknown part: the tick's wait
