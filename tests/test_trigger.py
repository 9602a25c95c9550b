"""The trigger's timings (sim.trigger) on flights whose tau is the truth: where the flip starts.

With ``threshold`` the flip starts a latency after the first frame at or below tau_cr, so
the true tau at the flip lies within one frame period below tau_cr - latency.  With
``predicted`` it starts when the true tau reaches tau_cr, to within a physics step."""

from __future__ import annotations

from hypothesis import given, settings, strategies as st

from sim import params as P
from sim.flight import FlightConfig, fly
from sim.latency import Latency

STEADY_TAU_RATE_SLACK_S = 0.5e-3
"""The flights keep their speed under velocity control, so tau falls at very nearly 1 s
per s; the true tau at the flip is taken as the trigger frame's minus the time between:
allow half a millisecond for the difference, beside the physics step."""

latencies_s = st.floats(0.0, 0.040)  # none to refine3's worst budget on the GAP8
thresholds_s = st.floats(0.15, 0.35)  # the learned policies' tau_cr
frame_rates = st.sampled_from([25, 50, 100])


def tau_at_flip_s(timing: str, tau_cr_s: float, fps: int, latency_s: float) -> tuple[float, float]:
    """(true tau at the flip [s], the frame period [s]) of a truth-triggered flight."""
    config = FlightConfig.idealised(tau_cr_s=tau_cr_s, my_n_mm=8.0, fps=fps, latency=Latency.fixed(latency_s),
                                    flip_timing=timing)
    result = fly(config, lambda frame, t, truth, imu: truth.tau_s, render=False)
    return result.trigger_tau_true_s - (result.flip_s - result.trigger_s), 1.0 / fps


@settings(max_examples=12, deadline=None)
@given(tau_cr_s=thresholds_s, fps=frame_rates, latency_s=latencies_s)
def test_a_predicted_flip_starts_when_tau_reaches_tau_cr(tau_cr_s, fps, latency_s):
    tau_s, _ = tau_at_flip_s("predicted", tau_cr_s, fps, latency_s)
    assert abs(tau_s - tau_cr_s) <= P.TIMESTEP_S + STEADY_TAU_RATE_SLACK_S


@settings(max_examples=12, deadline=None)
@given(tau_cr_s=thresholds_s, fps=frame_rates, latency_s=latencies_s)
def test_a_threshold_flip_starts_a_latency_after_the_first_frame_below_tau_cr(tau_cr_s, fps, latency_s):
    tau_s, period_s = tau_at_flip_s("threshold", tau_cr_s, fps, latency_s)
    slack_s = P.TIMESTEP_S + STEADY_TAU_RATE_SLACK_S
    assert tau_cr_s - latency_s - period_s - slack_s <= tau_s <= tau_cr_s - latency_s + slack_s
