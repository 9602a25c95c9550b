"""tauhil fly --mcap and tauhil export --mcap: the log read back with the mcap library's reader.

Checked against the run folder the flight wrote: topics and schema names, one message
per frame (per answered frame, per estimate, per track sample), log times equal to the
frames' simulated times, images equal to frames.npy, poses equal to frames.csv, every
message valid against its channel's JSON schema, and link events and losses where the
log has them.
"""

from __future__ import annotations

import base64
import csv
import json
import math
import subprocess
import sys
from collections import defaultdict

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from studies import fly
from studies.export import export_mcap
from studies.mcap_log import link_events
from tests.command_line import assert_one_line_error, tauhil

SCHEMAS = {"/camera/image": "foxglove.RawImage", "/camera/calibration": "foxglove.CameraCalibration",
           "/tf": "foxglove.FrameTransform", "/vehicle/pose": "foxglove.PoseInFrame", "/tau/truth": "tauhil.Truth",
           "/tau/reference": "tauhil.ReferenceEstimate", "/tau/device": "tauhil.DeviceEstimate",
           "/tau/trigger": "tauhil.Trigger", "/link/frame": "tauhil.LinkFrame", "/link/events": "tauhil.LinkEvent",
           "/link/loss": "tauhil.FrameLoss", "/flight/outcome": "tauhil.Outcome"}  # as docs/RUNS.md lists them
POSE_TOLERANCE = 1e-8  # frames.csv keeps 9 significant digits; the log carries the same cells


def read(path) -> tuple[dict, dict, list]:
    """(channels by topic, schemas by topic, [(topic, log_time, message)]) of an MCAP file."""
    messages = []
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        for schema, channel, message in reader.iter_messages():
            messages.append((channel.topic, message.log_time, json.loads(message.data)))
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    return channels, schemas, messages, attachments


def rows_of(run_dir) -> list[dict]:
    """frames.csv of a run folder, as strings."""
    with (run_dir / "frames.csv").open() as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """One default flight with --mcap and --save-frames, read back."""
    out = tmp_path_factory.mktemp("fly")
    summary = fly.run(out=out, mcap=out / "flight.mcap", save_frames=True)
    return out, summary, read(out / "flight.mcap")


def test_topics_and_schemas_are_foxglove_and_tauhil_types(logged):
    _, _, (channels, schemas, _, _) = logged
    assert {t: s.name for t, s in schemas.items()} == SCHEMAS
    assert {c.message_encoding for c in channels.values()} == {"json"}
    assert {s.encoding for s in schemas.values()} == {"jsonschema"}


def test_message_counts_follow_the_frames(logged):
    out, summary, (_, _, messages, _) = logged
    counts = defaultdict(int)
    for topic, _, _ in messages:
        counts[topic] += 1
    rows, n = rows_of(out), summary["run"]["frames"]
    track = sum(1 for _ in (out / "track.csv").open()) - 1
    for topic in ("/camera/image", "/camera/calibration", "/vehicle/pose", "/tau/truth", "/tau/trigger",
                  "/link/frame"):
        assert counts[topic] == n, topic
    assert counts["/tf"] == track + n  # world to body through the whole flight, body to camera per frame
    assert counts["/tau/reference"] == sum(r["ref_tau_s"] != "" for r in rows) == n - 1
    assert counts["/tau/device"] == sum(r["dev_tau_s"] != "" for r in rows) == n - summary["run"]["frames_lost"]
    assert counts["/flight/outcome"] == 1 and counts["/link/loss"] == 0


def test_images_poses_and_log_times_are_the_frames(logged):
    out, _, (_, _, messages, _) = logged
    frames, rows = np.load(out / "frames.npy"), rows_of(out)
    images = [(t, m) for topic, t, m in messages if topic == "/camera/image"]
    poses = [m for topic, _, m in messages if topic == "/vehicle/pose"]
    for k, ((log_time, image), pose, row) in enumerate(zip(images, poses, rows)):
        assert log_time == round(float(row["t_s"]) * 1e9)
        assert image["timestamp"]["sec"] * 10**9 + image["timestamp"]["nsec"] == log_time
        assert (image["encoding"], image["width"], image["height"], image["step"]) == ("mono8", 160, 160, 160)
        pixels = np.frombuffer(base64.b64decode(image["data"]), np.uint8).reshape(160, 160)
        assert np.array_equal(pixels, frames[k]), k
        position, orientation = pose["pose"]["position"], pose["pose"]["orientation"]
        logged_pose = [float(row[c]) for c in ("x_m", "y_m", "z_m", "qx", "qy", "qz", "qw")]
        got = [position["x"], position["y"], position["z"], *(orientation[a] for a in "xyzw")]
        assert np.allclose(got, logged_pose, atol=POSE_TOLERANCE, rtol=0), k
    times = [t for _, t, _ in messages]
    assert times == sorted(times)


def test_every_message_is_valid_against_its_schema(logged):
    _, _, (_, schemas, messages, _) = logged
    validators = {t: jsonschema.Draft202012Validator(json.loads(s.data)) for t, s in schemas.items()}
    for topic, _, message in messages:
        validators[topic].validate(message)


def test_the_camera_sits_on_the_body_and_the_body_climbs_then_turns_over(logged):
    _, summary, (_, _, messages, attachments) = logged
    transforms = [m for topic, _, m in messages if topic == "/tf"]
    mounts = [m for m in transforms if m["child_frame_id"] == "camera"]
    assert {(m["parent_frame_id"], m["translation"]["z"], m["rotation"]["w"]) for m in mounts} == \
        {("base_link", 0.012, 1.0)}  # camera frame = body frame, 12 mm up (docs/RUNS.md, frames.csv)
    body = [m for m in transforms if m["child_frame_id"] == "base_link"]
    assert body[-1]["translation"]["z"] > body[0]["translation"]["z"] + 1.5  # up to the ceiling
    assert abs(body[-1]["rotation"]["w"]) < 0.3  # perched upside down: a half turn about a horizontal axis
    outcome = [m for topic, _, m in messages if topic == "/flight/outcome"][0]
    assert outcome["verdict"] == summary["run"]["outcome"]["verdict"]
    assert json.loads(attachments["summary.json"])["run"]["frames"] == summary["run"]["frames"]


def test_export_of_the_run_folder_is_the_same_file(logged, tmp_path):
    out, _, _ = logged
    result = subprocess.run([sys.executable, "-m", "tauhil", "export", str(out), "--mcap", str(tmp_path / "x.mcap")],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "x.mcap").read_bytes() == (out / "flight.mcap").read_bytes()


def test_link_events_and_losses_are_logged_at_their_frames(tmp_path):
    out = tmp_path / "run"
    fly.run(out=out, device="emulator://?disconnect_after=10&drop=0.02&seed=3", save_frames=True)
    rows = rows_of(out)
    lost = 5  # the log of a frame the device never answered, as frames.csv records one
    rows[lost].update(loss="gave up after 8 rounds", dev_tau_s="", dev_of_x_per_s="", dev_of_y_per_s="",
                      dev_valid="", dev_tau_filtered_s="", dev_compute="", dev_fresh="")
    with (out / "frames.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    export_mcap(out, tmp_path / "x.mcap")
    _, _, messages, _ = read(tmp_path / "x.mcap")
    events = [m for topic, _, m in messages if topic == "/link/events"]
    expected = [(int(r["index"]), kind, detail) for r in rows for kind, detail in link_events(r["link_events"])]
    assert [(m["index"], m["kind"], m["detail"]) for m in events] == expected
    assert {kind for _, kind, _ in expected} == {"disconnected", "reconnected"}
    losses = [m for topic, _, m in messages if topic == "/link/loss"]
    assert [(m["index"], m["reason"]) for m in losses] == [(lost, "gave up after 8 rounds")]
    assert lost not in [m["index"] for topic, _, m in messages if topic == "/tau/device"]
    answered = {m["index"]: m["answered"] for topic, _, m in messages if topic == "/link/frame"}
    assert answered[lost] is False and answered[lost + 1] is True


def test_export_explains_itself():
    result = subprocess.run([sys.executable, "-m", "tauhil", "export", "--help"], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0 and "usage: tauhil export" in result.stdout and "--mcap-profile" in result.stdout


@pytest.mark.parametrize("make, args, phrase", [
    (lambda d: None, ["--mcap", "x.mcap"], "has no frames.csv"),
    (lambda d: (d / "frames.csv").write_text("index\n"), ["--mcap", "x.mcap"], "has no track.csv"),
    (lambda d: None, [], "give --mcap FILE.mcap, --video FILE.mp4, or both"),
    (lambda d: None, ["--mcap", "x.json"], "--mcap must name a .mcap file"),
    (lambda d: None, ["--mcap", "x.mcap", "--mcap-profile", "ros1"], "invalid choice"),
])
def test_export_of_a_folder_that_is_not_a_run_is_one_line(make, args, phrase, tmp_path):
    make(tmp_path)
    assert_one_line_error(tauhil("export", str(tmp_path), *args, timeout=120, cwd=tmp_path), phrase)


ROS2_TYPES = {"/camera/image": "sensor_msgs/msg/Image", "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
              "/vehicle/pose": "geometry_msgs/msg/PoseStamped", "/tf": "tf2_msgs/msg/TFMessage",
              "/tf_static": "tf2_msgs/msg/TFMessage", "/tau/truth": "tauhil_msgs/msg/Truth",
              "/tau/reference": "tauhil_msgs/msg/ReferenceEstimate", "/tau/device": "tauhil_msgs/msg/DeviceEstimate",
              "/tau/trigger": "tauhil_msgs/msg/Trigger", "/link/frame": "tauhil_msgs/msg/LinkFrame",
              "/flight/outcome": "tauhil_msgs/msg/Outcome"}  # the topics this flight has messages on


def test_the_ros2_profile_is_a_ros2_bag_of_the_same_flight(logged, tmp_path):
    from mcap_ros2.decoder import DecoderFactory

    out, summary, (_, _, json_messages, _) = logged
    result = subprocess.run([sys.executable, "-m", "tauhil", "export", str(out), "--mcap", str(tmp_path / "r.mcap"),
                             "--mcap-profile", "ros2"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    with open(tmp_path / "r.mcap", "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        decoded = defaultdict(list)
        for schema, channel, message, value in reader.iter_decoded_messages():
            assert (schema.encoding, channel.message_encoding) == ("ros2msg", "cdr")
            assert ROS2_TYPES[channel.topic] == schema.name
            stamp = value.header.stamp if hasattr(value, "header") else value.transforms[0].header.stamp
            assert stamp.sec * 10**9 + stamp.nanosec == message.log_time
            decoded[channel.topic].append(value)
    assert set(decoded) == set(ROS2_TYPES)
    frames, n = np.load(out / "frames.npy"), summary["run"]["frames"]
    assert [len(decoded[t]) for t in ("/camera/image", "/camera/camera_info", "/tau/truth")] == [n, n, n]
    for k, image in enumerate(decoded["/camera/image"]):
        assert (image.encoding, image.height, image.width, image.step) == ("mono8", 160, 160, 160)
        assert np.array_equal(np.frombuffer(bytes(image.data), np.uint8).reshape(160, 160), frames[k])
    (mount,) = decoded["/tf_static"]
    assert (mount.transforms[0].header.frame_id, mount.transforms[0].child_frame_id) == ("base_link", "camera")
    json_device = [m for topic, _, m in json_messages if topic == "/tau/device"]
    for ros, js in zip(decoded["/tau/device"], json_device, strict=True):
        assert ros.index == js["index"]
        assert ros.tau_s == js["tau_s"] if js["tau_s"] is not None else math.isnan(ros.tau_s)  # null is NaN in CDR
    assert len(decoded["/tf"]) == sum(1 for _ in (out / "track.csv").open()) - 1
    assert decoded["/flight/outcome"][0].verdict == summary["run"]["outcome"]["verdict"]


def matches_protobuf(descriptor, value, where: str) -> None:
    """``value`` (a decoded JSON message) has exactly the fields of Foxglove's own definition, typed alike."""
    from google.protobuf.descriptor import FieldDescriptor as F

    assert set(value) == {f.name for f in descriptor.fields}, where
    for f in descriptor.fields:
        v, at = value[f.name], f"{where}.{f.name}"
        repeated = f.is_repeated if hasattr(f, "is_repeated") else f.label == F.LABEL_REPEATED
        if f.message_type is not None and f.message_type.full_name == "google.protobuf.Timestamp":
            assert set(v) == {"sec", "nsec"} and all(isinstance(x, int) for x in v.values()), at
        elif f.message_type is not None:
            matches_protobuf(f.message_type, v, at)
        elif repeated:
            assert isinstance(v, list) and all(isinstance(x, (int, float)) for x in v), at
        elif f.type == F.TYPE_BYTES:
            base64.b64decode(v, validate=True)
        elif f.type == F.TYPE_STRING:
            assert isinstance(v, str), at
        elif f.type in (F.TYPE_UINT32, F.TYPE_INT32, F.TYPE_UINT64, F.TYPE_INT64, F.TYPE_FIXED32, F.TYPE_FIXED64):
            assert isinstance(v, int) and not isinstance(v, bool), at
        else:
            assert f.type == F.TYPE_DOUBLE and isinstance(v, (int, float)), at


def test_foxglove_messages_have_the_fields_of_foxglove_own_definitions(logged):
    from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

    _, _, (_, _, messages, _) = logged
    official = {"/camera/image": RawImage, "/camera/calibration": CameraCalibration, "/vehicle/pose": PoseInFrame,
                "/tf": FrameTransform}  # Foxglove's published schemas, through their protobuf package
    seen = set()
    for topic, _, message in messages:
        if topic in official:
            matches_protobuf(official[topic].DESCRIPTOR, message, topic)
            seen.add(topic)
    assert seen == set(official)
