"""tauhil fly's realism options as a user gives them: launch, latency, camera, the idealised
simulator; their effect in summary.json; and one-line errors for bad values."""

from __future__ import annotations

import json

import pytest

from tests.command_line import assert_one_line_error, tauhil

SENSOR_LAG_S = 0.007  # the HM01B0 default: half the 4 ms exposure and half the 10 ms readout


def flown(tmp_path, *args: str) -> dict:
    result = tauhil("fly", "--out", str(tmp_path), "--quiet", "--fps", "50", *args)
    assert result.returncode == 0, result.stderr
    return json.loads((tmp_path / "summary.json").read_text())


def test_a_fixed_latency_delays_the_flip(tmp_path):
    run = flown(tmp_path, "--latency-ms", "20,5", "--trigger", "truth")["run"]
    assert 0.015 <= run["latency_s"] <= 0.025
    assert run["flip_s"] - run["trigger_s"] == pytest.approx(run["latency_s"], abs=5e-4)  # rounded up to a step


def test_the_measured_round_trip_is_the_latency_beyond_the_sensor(tmp_path):
    summary = flown(tmp_path, "--latency", "measured")
    assert summary["provenance"]["flight"]["realism"]["latency"]["mode"] == "measured"
    assert SENSOR_LAG_S < summary["run"]["latency_s"] < SENSOR_LAG_S + 1.0


def test_the_idealised_simulator_flies_the_first_simulators_flight(tmp_path):
    run = flown(tmp_path, "--idealised", "--tau-cr", "0.24", "--my", "8")["run"]
    assert run["latency_s"] == 0.0 and run["flip_s"] == pytest.approx(run["trigger_s"])
    assert run["start"]["speed_factor"] == 1.0 and run["start"]["phase"] == 0.0
    assert run["outcome"]["crash_rule"] is False


def test_a_launch_from_hover_and_an_ideal_camera(tmp_path):
    summary = flown(tmp_path, "--launch", "hover", "--camera", "ideal", "--angle", "60")
    realism = summary["provenance"]["flight"]["realism"]
    assert realism["launch"] == "hover" and realism["sensor"]["exposure_s"] == 0.0
    assert summary["run"]["frames"] > 50  # from hover, 2.8 m below the ceiling at 50 FPS
    assert summary["run"]["outcome"]["verdict"] in ("four-leg", "two-leg", "crash", "failed")


@pytest.mark.parametrize("args, phrase", [
    (["--latency-ms", "5,9"], "JITTER <= MEAN"),
    (["--latency-ms", "abc"], "MEAN[,JITTER]"),
    (["--latency", "soon"], "invalid choice"),
    (["--launch", "catapult"], "invalid choice"),
    (["--exposure-ms", "50"], "--exposure-ms"),
    (["--camera-off", "lens"], "invalid choice"),
])
def test_bad_realism_options_are_one_line(args, phrase, tmp_path):
    assert_one_line_error(tauhil("fly", "--out", str(tmp_path), *args), phrase)
