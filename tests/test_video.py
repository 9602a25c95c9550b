"""tauhil fly --video and tauhil evaluate --video-first: the files decoded back.

The video is decoded with PyAV (the package that wrote it) and checked against what the
flight logged: one video frame per frame period of the whole flight plus the held
outcome, the onboard frames upscaled pixel for pixel, and a chase view that shows the
vehicle, before the trigger and through the flip and the perch.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import sim  # noqa: F401  (first: it chooses MuJoCo's offscreen GL)
from sim.model import build
from studies import fly
from studies.export import flight_config, load_run
from studies.rollout import RolloutSpec, rollout
from studies.video import PANEL_PX, STRIP_PX, VIDEO_RATE_FPS, ChaseView, hold_frames, upscale
from studies.video_flight import rollout_video
from tests.command_line import assert_one_line_error, tauhil

# H.264 at CRF 20 (yuv420p) changes a grey level by 2.3-2.6 on average over the onboard
# panel of these frames, and by 3.6-5.5 over the vehicle in the chase view.
ONBOARD_MEAN_ERROR_LEVELS = 4.0
CHASE_MEAN_ERROR_LEVELS = 12.0
LABEL_ROWS = 60  # the onboard panel's label covers its top rows
DRONE_PIXEL_LEVELS = 40  # a pixel is the vehicle's where it differs this much from the view without it
MIN_DRONE_PIXELS = 300  # the vehicle covers 800-1,500 px of the 480 x 480 chase view


def decode(path) -> tuple[list[np.ndarray], float]:
    """(RGB frames, frame rate) of a video file."""
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]
        return frames, float(stream.average_rate)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """One default flight with --video and --save-frames, decoded."""
    out = tmp_path_factory.mktemp("fly")
    summary = fly.run(out=out, video=out / "flight.mp4", save_frames=True)
    frames, rate = decode(out / "flight.mp4")
    return summary, load_run(out), frames, rate


def test_one_video_frame_per_frame_period_of_the_whole_flight_then_the_outcome(flown):
    summary, run, frames, rate = flown
    fps, sim_s = summary["provenance"]["flight"]["fps"], summary["run"]["sim_time_s"]
    first_s = run.track_times_s[0]  # the first frame's capture: the frame phase is drawn
    assert first_s == pytest.approx(run.rows[0]["t_s"]) and 0 <= first_s < 1.0 / fps + 1e-9
    periods = math.floor((sim_s - first_s) * fps + 1e-6) + 1  # every 1/fps from it to the end of the flight
    assert np.diff(run.track_times_s) == pytest.approx(1.0 / fps, abs=1e-6)
    assert periods > summary["run"]["frames"] + 50  # the flip and the perch go on well after the last frame
    assert len(frames) == periods + hold_frames()
    assert {f.shape for f in frames} == {(PANEL_PX + STRIP_PX, 2 * PANEL_PX, 3)}
    assert rate == VIDEO_RATE_FPS


def test_the_onboard_panel_is_each_frame_upscaled_without_smoothing(flown):
    _, run, frames, _ = flown
    for k, frame in enumerate(run.frames):
        decoded = frames[k][LABEL_ROWS:PANEL_PX, :PANEL_PX].astype(float).mean(axis=2)
        nearest = upscale(frame)[LABEL_ROWS:, :, 0].astype(float)
        assert np.abs(decoded - nearest).mean() < ONBOARD_MEAN_ERROR_LEVELS, k
    from PIL import Image  # the first frame has the finest pattern: smoothing would show most there

    decoded = frames[0][LABEL_ROWS:PANEL_PX, :PANEL_PX].astype(float).mean(axis=2)
    smooth = np.asarray(Image.fromarray(run.frames[0]).resize((PANEL_PX, PANEL_PX), Image.BILINEAR))
    nearest = upscale(run.frames[0])[:, :, 0]
    assert 2 * np.abs(decoded - nearest[LABEL_ROWS:]).mean() < np.abs(decoded - smooth[LABEL_ROWS:]).mean()


def test_the_chase_view_shows_the_vehicle_before_and_after_the_trigger(flown):
    summary, run, frames, _ = flown
    config = flight_config(run.summary)
    hidden = build(config.pattern, config.ceiling_m, config.camera)
    hidden.geom_rgba[hidden.geom_bodyid == hidden.body("cf").id, 3] = 0.0  # the same scene, the vehicle invisible
    with_vehicle = ChaseView(build(config.pattern, config.ceiling_m, config.camera), config)
    without = ChaseView(hidden, config)
    n, last = summary["run"]["frames"], len(run.track_poses) - 1
    try:
        for k in (0, n // 2, n - 1, n + 10, (n + last) // 2, last):  # approach, trigger, flip, perch
            expected, empty = [], []
            for view, out in ((with_vehicle, expected), (without, empty)):
                view.set_pose(run.track_poses[k])
                out.append(view.render().astype(float))
            mask = np.abs(expected[0] - empty[0]).max(axis=2) > DRONE_PIXEL_LEVELS
            decoded = frames[k][:PANEL_PX, PANEL_PX:].astype(float)
            assert mask.sum() >= MIN_DRONE_PIXELS, k
            shown = np.abs(decoded - expected[0])[mask].mean()
            assert shown < CHASE_MEAN_ERROR_LEVELS and 4 * shown < np.abs(decoded - empty[0])[mask].mean(), k
    finally:
        with_vehicle.close()
        without.close()


def test_the_video_of_an_evaluation_flight_is_that_flight(tmp_path):
    spec = RolloutSpec(0.24, 8.0, seed=3, tau_source="refine3")
    again = rollout_video(spec, str(tmp_path / "flight.mp4"))
    flown = rollout(spec)
    assert (again["verdict"], again["pads_attached"], again["trigger_s"]) == \
        (flown["verdict"], flown["pads_attached"], flown["trigger_s"])
    frames, _ = decode(tmp_path / "flight.mp4")
    assert len(frames) > hold_frames() + 100


def test_evaluate_video_first_writes_the_first_flights(tmp_path):
    result = subprocess.run([sys.executable, "-m", "tauhil", "evaluate", "--tau-cr", "0.24", "--my", "8",
                             "--flights", "3", "--video-first", "2", "--workers", "1", "--out", str(tmp_path),
                             "--quiet"], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in tmp_path.glob("*.mp4")) == ["flight-000.mp4", "flight-001.mp4"]
    evaluated = json.loads((tmp_path / "evaluate.json").read_text())
    assert evaluated["flights"] == 3
    frames, _ = decode(tmp_path / "flight-001.mp4")
    assert len(frames) > hold_frames() + 100 and frames[0][:PANEL_PX, :PANEL_PX].std() > 10  # frames rendered


@pytest.mark.parametrize("args, phrase", [
    (["fly", "--video", "flight.avi"], "--video must name a .mp4 file"),
    (["fly", "--video", "/no/such/folder/flight.mp4"], "no folder"),
    (["evaluate", "--tau-cr", "0.2", "--my", "5", "--flights", "2", "--video-first", "3"], "more than the 2 flights"),
    (["evaluate", "--tau-cr", "0.2", "--my", "5", "--video-first", "-1"], "expected an integer >= 0"),
])
def test_bad_video_options_are_one_line(args, phrase, tmp_path):
    assert_one_line_error(tauhil(*args, "--out", str(tmp_path), timeout=120, cwd=tmp_path), phrase)


def test_an_interrupted_flight_still_gets_its_video_and_log(tmp_path):
    import signal
    import time

    from mcap.reader import make_reader

    proc = subprocess.Popen([sys.executable, "-m", "tauhil", "fly", "--quiet", "--out", str(tmp_path), "--start", "d0",
                             "--speed", "0.6", "--video", str(tmp_path / "f.mp4"), "--mcap", str(tmp_path / "f.mcap")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log, deadline = tmp_path / "frames.csv", time.monotonic() + 60
    while time.monotonic() < deadline and (not log.exists() or log.read_text().count("\n") < 21):
        time.sleep(0.05)  # a slow climb from 2 m: stopped long before the ceiling
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err, err
    rows = log.read_text().count("\n") - 1
    track = (tmp_path / "track.csv").read_text().count("\n") - 1
    frames, _ = decode(tmp_path / "f.mp4")
    assert rows >= 20 and track >= rows and len(frames) == track + hold_frames()
    with open(tmp_path / "f.mcap", "rb") as handle:
        counts = make_reader(handle).get_summary().statistics.channel_message_counts
        topics = {c.id: c.topic for c in make_reader(handle).get_summary().channels.values()}
    by_topic = {topics[i]: n for i, n in counts.items()}
    assert by_topic["/camera/image"] == rows and "/flight/outcome" not in by_topic  # no outcome: cut short
