"""Latency in the loop: from a frame's capture to the moment the flip starts.

A frame is captured at its time stamp t (the middle of the middle row's exposure, see
sim.sensor); its tau can act on the vehicle only later.  ``Latency.seconds`` gives that
delay for the frame that fires the trigger, and the flight starts the flip then
(sim.flight).  Modes:

* ``budget`` (default): the AI-deck on board, a sum of documented parts (sim/README.md):
  exposure and readout (the sensor's lag: half the exposure and half the readout, so
  that the last row is in), the hand-off of the frame to the GAP8's cluster, the
  compute time the tau source reports (a device's RESULT, or the GAP8 cycle model for an
  estimator on the host; none for ground truth), delivery of the result to the STM32 over
  the UART, and the wait for the next 500 Hz attitude-loop tick, U(0, 2 ms): the jitter.
* ``fixed``: ``mean_s`` with a uniform jitter of ± ``jitter_s`` (``--latency-ms MEAN,JITTER``).
* ``measured``: the sensor's lag plus the round trip the tau source measured through the
  device actually in the loop (``--latency measured``).  Such a flight depends on the
  link's timing, so it repeats only as far as the link does.
* ``none``: the flip starts at the frame's own time (the idealised simulator).

The jitter is drawn from the flight's own stream (seed, LATENCY_STREAM), so the same
seed gives the same flight.  A latency never goes below the sensor's lag: a frame cannot
act before it has been read out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.checks import check_choice, check_numbers

LATENCY_STREAM = 2
MODES = ("budget", "fixed", "measured", "none")
HANDOFF_S = 0.5e-3
"""The camera interface's last line into L2 and the end-of-frame callback that starts the
cluster (guess, of the order of the GAP8 driver's interrupt and task switch)."""
DELIVERY_S = 0.6e-3
"""RESULT (29 bytes in a CPX packet of about 34) over the GAP8-STM32 UART at 576,000 baud,
8N1: 34 x 10 bits / 576,000 baud = 0.59 ms."""
CONTROL_TICK_S = 2e-3
"""The Crazyflie's attitude loop runs at 500 Hz: a set-point waits up to one tick."""


@dataclass(frozen=True)
class TauReading:
    """A tau source's answer: the tau [s], and, when known, the compute time the device
    reported [s] and the measured round trip through the link [s]."""

    tau_s: float
    compute_s: float = math.nan
    round_trip_s: float = math.nan


@dataclass(frozen=True)
class Latency:
    """How late the flip starts after its frame's capture (see the module docstring)."""

    mode: str = "budget"
    mean_s: float = 0.0
    jitter_s: float = 0.0
    handoff_s: float = HANDOFF_S
    delivery_s: float = DELIVERY_S
    tick_s: float = CONTROL_TICK_S

    def __post_init__(self) -> None:
        check_choice("latency mode", self.mode, MODES)
        check_numbers(self, "latency", dict.fromkeys(("mean_s", "jitter_s", "handoff_s", "delivery_s", "tick_s"), 1.0),
                      "in [0, 1] s")
        if self.mode == "fixed" and self.jitter_s > self.mean_s:
            raise ValueError(f"latency jitter ({self.jitter_s * 1e3:g} ms) must not exceed the mean "
                             f"({self.mean_s * 1e3:g} ms)")

    @classmethod
    def none(cls) -> "Latency":
        """The flip at the frame's own time."""
        return cls("none")

    @classmethod
    def fixed(cls, mean_s: float, jitter_s: float = 0.0) -> "Latency":
        """``mean_s`` ± a uniform ``jitter_s``."""
        return cls("fixed", mean_s, jitter_s)

    def seconds(self, reading: TauReading, sensor_lag_s: float, rng: np.random.Generator) -> float:
        """The delay [s] from capture to the flip for the frame whose reading fired: what the
        controller knows of it (``known_s``) and the jitter, drawn from ``rng``."""
        if self.mode == "none":
            return 0.0
        u = rng.random()
        if self.mode == "measured" and not math.isfinite(reading.round_trip_s):
            raise ValueError("--latency measured needs a tau source that measures its round trip (a device)")
        jitter = {"fixed": self.jitter_s * (2.0 * u - 1.0), "budget": self.tick_s * u}.get(self.mode, 0.0)
        return max(self.known_s(reading, sensor_lag_s) + jitter, sensor_lag_s)

    def known_s(self, reading: TauReading, sensor_lag_s: float) -> float:
        """The part of ``seconds`` [s] the flight controller knows when the result arrives:
        all of it but the jitter (for ``budget``, the wait for the tick; sim.trigger)."""
        if self.mode == "none":
            return 0.0
        if self.mode == "fixed":
            return self.mean_s
        if self.mode == "measured":
            return sensor_lag_s + reading.round_trip_s if math.isfinite(reading.round_trip_s) else sensor_lag_s
        compute = reading.compute_s if math.isfinite(reading.compute_s) else 0.0
        return sensor_lag_s + self.handoff_s + compute + self.delivery_s

    def describe(self, sensor_lag_s: float, compute_s: float = 0.0) -> str:
        """One line: what this latency is, in ms."""
        if self.mode == "none":
            return "none (the flip at the frame's time)"
        if self.mode == "fixed":
            return f"{self.mean_s * 1e3:.1f} ± {self.jitter_s * 1e3:.1f} ms (uniform)"
        if self.mode == "measured":
            return f"sensor {sensor_lag_s * 1e3:.1f} ms + the measured round trip"
        low = self.known_s(TauReading(math.nan, compute_s), sensor_lag_s)
        return (f"AI-deck budget {low * 1e3:.1f}-{(low + self.tick_s) * 1e3:.1f} ms (sensor {sensor_lag_s * 1e3:.1f}, "
                f"hand-off {self.handoff_s * 1e3:.1f}, compute {compute_s * 1e3:.2f}, delivery "
                f"{self.delivery_s * 1e3:.1f}, tick U(0, {self.tick_s * 1e3:.0f}))")
