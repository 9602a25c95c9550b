"""tauhil fly as a user runs it: outputs, bad input, and an interrupted run."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from studies import fly
from studies.flight_log import CSV_COLUMNS
from tests.command_line import assert_one_line_error, tauhil


def test_a_default_flight_config_is_the_flight_tauhil_fly_flies_by_default():
    from sim.config import FlightConfig

    assert fly.FlyOptions().flight_config() == FlightConfig()


def test_fly_defaults_exercise_the_whole_path(tmp_path):
    result = tauhil("fly", "--out", str(tmp_path), "--quiet")
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("landing: four-leg (4 pads)")
    assert "device tau error" in result.stdout
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["run"]["device"].startswith("tcp://127.0.0.1:")  # the real protocol, on loopback
    assert summary["run"]["frames_lost"] == 0
    assert summary["run"]["outcome"]["verdict"] == "four-leg"
    device, reference = summary["accuracy"]["device"], summary["accuracy"]["reference"]
    # the centred scheme (the default) on the HM01B0's frames: 0.054 s at most over the default flight
    assert device["max_abs_err_s"] <= 0.06
    assert summary["accuracy"]["uncorrected"]["n"] == reference["n"]  # --imu corrected is the default
    assert summary["accuracy"]["max_abs_device_minus_reference_s"] <= 1e-3 * reference["max_abs_err_s"] + 1e-4
    assert summary["provenance"]["options"]["tau_cr_s"] == fly.DEFAULT_TAU_CR_S
    with (tmp_path / "frames.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == summary["run"]["frames"] and rows[0].keys() == set(CSV_COLUMNS)
    assert all(r["loss"] == "" for r in rows)
    assert (tmp_path / "tau.png").stat().st_size > 10_000


def test_the_thesis_estimator_meets_its_goal_in_the_thesis_conditions(tmp_path):
    summary = fly.run(out=tmp_path, estimator="thesis", imu="ignored")
    assert summary["accuracy"]["device"]["max_abs_err_s"] <= 0.05  # the thesis's 0.05 s goal
    assert "uncorrected" not in summary["accuracy"]


def test_fly_through_a_faulty_emulator_and_saving_frames(tmp_path):
    summary = fly.run(device="emulator://?drop=0.05&corrupt=0.01&seed=2", out=tmp_path, save_frames=True,
                      estimator="refine3", fps=50)
    assert summary["run"]["frames_lost"] == 0
    assert summary["accuracy"]["device"]["max_abs_err_s"] <= 0.05
    import numpy as np

    frames = np.load(tmp_path / "frames.npy", allow_pickle=False)
    assert frames.shape == (summary["run"]["frames"], 160, 160) and frames.dtype == np.uint8


@pytest.mark.parametrize("args, phrase", [
    (["--speed", "0"], "speed must be > 0"),
    (["--speed", "-2"], "speed must be > 0"),
    (["--angle", "100"], "flight angle"),
    (["--L", "-0.1"], "--L must be > 0"),
    (["--fps", "30"], "not a whole number"),
    (["--device", "tcp://127.0.0.1:1"], "cannot connect"),
    (["--device", "ftp://x"], "unknown scheme"),
    (["--view"], "display"),
])
def test_bad_input_is_one_line(args, phrase, tmp_path):
    # no --quiet: no progress bar before the error either
    assert_one_line_error(tauhil("fly", "--out", str(tmp_path), *args), phrase)


def test_device_protocol_mismatch_is_reported(tmp_path):
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)

    def wrong_version_device():  # a device of protocol version 1: ERROR VERSION, GAP8 to HOST, no CRC-16
        client, _ = server.accept()
        client.settimeout(5)
        try:
            while client.recv(64):
                client.sendall(bytes.fromhex("0c00" "6305" "7f01" "0200000000") + b"old")
        except OSError:
            pass
        client.close()

    threading.Thread(target=wrong_version_device, daemon=True).start()
    result = tauhil("fly", "--quiet", "--out", str(tmp_path), "--device", f"tcp://127.0.0.1:{server.getsockname()[1]}")
    server.close()
    assert result.returncode == 2 and "protocol mismatch" in result.stderr


def long_flight(out, rows: int) -> subprocess.Popen:
    """tauhil fly on a slow climb from 2 m (a long flight), once ``rows`` frames are logged."""
    proc = subprocess.Popen([sys.executable, "-m", "tauhil", "fly", "--quiet", "--out", str(out), "--start", "d0",
                             "--speed", "0.6", "--estimator", "refine3"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv_path = out / "frames.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not csv_path.exists() or csv_path.read_text().count("\n") < rows + 1):
        time.sleep(0.05)
    return proc


def test_interrupted_run_keeps_a_valid_log(tmp_path):
    proc = long_flight(tmp_path, 20)
    csv_path = tmp_path / "frames.csv"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["run"]["outcome"] is None
    with csv_path.open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) >= 20 and len(rows) == summary["run"]["frames"]
    assert all(math.isfinite(float(r["tau_true_s"])) for r in rows)


def test_a_second_ctrl_c_stops_at_once_and_still_keeps_the_outputs(tmp_path):
    proc = long_flight(tmp_path, 10)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["run"]["frames"] >= 10
    assert (tmp_path / "tau.png").is_file()


def test_a_device_lost_mid_flight_ends_the_run_with_the_frame_logged_as_lost(tmp_path):
    proc = long_flight(tmp_path, 10)
    csv_path = tmp_path / "frames.csv"
    children = open(f"/proc/{proc.pid}/task/{proc.pid}/children").read().split()
    emulator = next(int(c) for c in children if b"studies.fly_plot" not in open(f"/proc/{c}/cmdline", "rb").read())
    os.kill(emulator, signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "link lost" in err and len(err.strip().splitlines()) == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    with csv_path.open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == summary["run"]["frames"] >= 10 and summary["run"]["frames_lost"] == 1
    assert rows[-1]["loss"].startswith("link lost") and all(r["loss"] == "" for r in rows[:-1])
    assert [e["kind"] for e in summary["run"]["link_events"]][-1] == "gave up"


def plot_rows() -> list[dict]:
    """A flight's rows as tau.png reads them: tau falling at 3 m/s, a device answer lost."""
    from studies.fly_plot import COLUMNS

    rows = []
    for k in range(30):
        t_s = 0.01 * k
        rows.append({key: 0.1 * math.sin(k + i) for i, key in enumerate(COLUMNS)})
        rows[-1].update(t_ref_s=t_s, tau_true_at_ref_s=0.6 - t_s, ref_tau_s=0.58 - t_s, dev_tau_s=0.58 - t_s)
    rows[7]["dev_tau_s"] = rows[7]["dev_of_x_per_s"] = None  # lost: NaN in the plot's job, a gap in the plot
    return rows


def test_the_plot_process_draws_the_tau_png_the_flight_would_draw(tmp_path):
    from studies.fly_plot import PlotProcess, plot_tau

    options, rows = fly.FlyOptions(), plot_rows()
    plotter = PlotProcess()
    plotter.send(rows, tmp_path / "child.png", options)
    assert plotter.wait()  # the child said it drew it
    plot_tau(rows, tmp_path / "here.png", options)
    assert (tmp_path / "child.png").read_bytes() == (tmp_path / "here.png").read_bytes()
    assert plotter.child.returncode == 0


def test_the_plot_process_runs_this_package_from_any_working_directory(tmp_path, monkeypatch):
    # a folder named studies where the command is run must not stand in for the package
    from studies.fly_plot import PlotProcess

    (tmp_path / "studies").mkdir()
    (tmp_path / "studies" / "__init__.py").write_text("raise SystemExit('not tauhil')\n")
    monkeypatch.chdir(tmp_path)
    plotter = PlotProcess()
    plotter.send(plot_rows(), tmp_path / "tau.png", fly.FlyOptions())
    assert plotter.wait() and (tmp_path / "tau.png").stat().st_size > 10_000


def test_a_plot_process_that_died_leaves_tau_png_to_the_flight(tmp_path):
    from studies.fly_plot import PlotProcess, plot_tau

    options, rows = fly.FlyOptions(), plot_rows()
    plotter = PlotProcess()
    plotter.child.kill()
    plotter.child.wait()
    plotter.finish(rows, tmp_path / "tau.png", options)
    plot_tau(rows, tmp_path / "here.png", options)
    assert (tmp_path / "tau.png").read_bytes() == (tmp_path / "here.png").read_bytes()


def test_a_plot_process_without_a_job_is_stopped_at_once():
    from studies.fly_plot import PlotProcess

    plotter = PlotProcess()
    start = time.perf_counter()
    plotter.close()
    assert plotter.child.returncode is not None and time.perf_counter() - start < 0.5


@pytest.mark.skipif(not __import__("shutil").which("Xvfb") and not os.environ.get("CI"),
                    reason="needs Xvfb for a virtual display (scripts/setup installs it; under CI it must be there)")
def test_view_opens_mujocos_viewer_on_a_display(tmp_path):
    display = ":97"
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "1024x768x24"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        env = {**os.environ, "DISPLAY": display}
        result = subprocess.run([sys.executable, "-m", "tauhil", "fly", "--view", "--quiet", "--out", str(tmp_path)],
                                capture_output=True, text=True, timeout=300, env=env)
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("landing: four-leg")
