"""Benchmark: the simulation's speeds, fly's fixed cost and memory; exits 1 when a target is missed.

Figures, each the median of ``--repeats`` runs:
  physics steps/s   mj_step on the Crazyflie scene, with the controller in the loop
  renders/s         160x160 offscreen renders of the up camera, with sensor model 2 (the
                    simulation's) and 1 (the golden frames'), measured alternately; and
                    with model 2's noise drawn in a thread beside the render; and the two
                    sensor models alone on a rendered frame
  fly frames/s      tauhil fly end to end, in steady state (render, reference, device over
                    TCP loopback, control, physics per frame), built-in emulator: with blur off
                    (--camera-off blur rolling-shutter: one render a frame; the target), and
                    with the HM01B0's defaults (sub-frames every 1 ms for the exposure blur and
                    the rolling shutter), and its cost against blur off
  fly wall vs sim   wall-clock time of the whole fly command at thesis conditions (start-up
                    and plot included) against its simulated time
  peak RSS          of a process that runs the fly command once (ru_maxrss), plus that of
                    its largest child (tau.png's process or the built-in device): the target
                    is on their sum
  tauhil fly        the command's wall time in its own process (--quiet, the default flight:
                    the target; and with blur and rolling shutter off),
                    and where it goes: interpreter start-up, tauhil.cli's import, the
                    command until tau.png is wanted (its imports, the flight, the outputs),
                    the wait for tau.png's process (studies.fly_plot: started first, it
                    imports matplotlib beside the command and draws during the perch), the
                    rest of the run, and the process's exit after the command returns
                    (tauhil.cli.finish, as the console command ends: without the
                    interpreter's teardown)
  video             what tauhil fly --video adds: writing the default flight's video from
                    its run folder (chase renders, overlay, H.264), per flight and per frame

    .venv/bin/python bench/sim.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

# This script is bench/sim.py: drop its own folder from the path, or it would shadow the sim package.
sys.path = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

import tauhil  # noqa: E402,F401  (first: one BLAS thread per process, see tauhil/__init__.py)
from sim import params as P  # noqa: E402  (first: it selects MuJoCo's offscreen GL before mujoco loads)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from concurrent.futures import ThreadPoolExecutor  # noqa: E402

from reference.scene import noise_v1, noise_v2  # noqa: E402
from sim.camera import CameraModel  # noqa: E402
from sim.control import CONTROL_SUBSTEPS, Motors, rotor_thrusts, velocity_control  # noqa: E402
from sim.model import build  # noqa: E402

TARGET_E2E_RATIO = 0.5
TARGET_RSS_MB = 600
TARGET_FLY_WALL_S = 1.2


def physics_steps_per_s(n: int = 4000) -> float:
    """Physics steps/s of the vehicle with its velocity controller and motors, over ``n`` steps."""
    model = build()
    data = mujoco.MjData(model)
    data.qpos[:3] = (0, 0, 0.5)
    data.qvel[2] = 3.0
    motors, body = Motors(P.hover_thrust_n()), model.body("cf").id
    wanted = np.array([0.0, 0.0, 3.0])
    command = np.zeros(4)
    start = time.perf_counter()
    for step in range(n):
        if step % CONTROL_SUBSTEPS == 0:
            thrust, moment = velocity_control(data.xmat[body].reshape(3, 3), data.qvel[:3], data.qvel[3:6], wanted)
            command = rotor_thrusts(thrust, moment)
        data.ctrl[:] = motors.step(command, P.TIMESTEP_S)
        mujoco.mj_step(model, data)
    return n / (time.perf_counter() - start)


def scene_at_1_m():
    """The model and its data with the vehicle 1 m up, positions current."""
    model = build()
    data = mujoco.MjData(model)
    data.qpos[:3] = (0, 0, 1.0)
    mujoco.mj_forward(model, data)
    return model, data


def rate_per_s(fn, n: int) -> float:
    """Calls/s of ``fn`` over ``n`` calls, after one to warm up."""
    fn()
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - start)


def render_rates(n: int = 200) -> dict:
    """Frames/s of one renderer: with sensor model 2, with 1, with model 2's noise drawn in a
    thread while the frame renders; and of the two sensor models alone on a rendered frame."""
    model, data = scene_at_1_m()
    rng = np.random.default_rng(0)
    noise = np.empty((160, 160), np.float32)
    with CameraModel(model) as camera, ThreadPoolExecutor(1) as thread:
        def beside():
            drawn = thread.submit(rng.standard_normal, dtype=np.float32, out=noise)
            camera.renderer.update_scene(data, camera="up", scene_option=camera.option)
            np.copyto(camera.levels, camera.render_grey())
            drawn.result()
            camera.levels += noise * np.float32(0.005 * 255.0)
            return noise_v2(camera.levels, 0.0, rng)

        rates = {"model 2": rate_per_s(lambda: camera.frame(data), n)}
        camera.reset(sensor_model=1)
        rates["model 1"] = rate_per_s(lambda: camera.frame(data), n)
        rates["beside"] = rate_per_s(beside, n)
        ideal = camera.ideal(data)
        levels = np.empty(ideal.shape, np.float32)
        rates["sensor 2"] = rate_per_s(lambda: noise_v2(np.copyto(levels, ideal) or levels, 0.005, rng), 5 * n)
        rates["sensor 1"] = rate_per_s(lambda: noise_v1(ideal / 255.0, 0.005, rng), 5 * n)
    return rates


BLUR_OFF = ("blur", "rolling-shutter")  # the camera effects that need sub-frames


def render_only_rate(n: int = 200) -> float:
    """Renders/s of one renderer with sensor model 2: the figure fly's rate is held against."""
    model, data = scene_at_1_m()
    with CameraModel(model) as camera:
        return rate_per_s(lambda: camera.frame(data), n)


def fly_once(camera_off: tuple[str, ...] = BLUR_OFF) -> dict:
    """One default ``tauhil fly`` through studies.fly: its frames/s, wall time [s] and simulated time [s]."""
    from studies import fly

    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        summary = fly.run(out=out, camera_off=camera_off)
        wall = time.perf_counter() - start  # the whole command: model, renderer, emulator, flight, plot
    return {"frames_per_s": summary["run"]["frames_per_s"], "wall_s": wall, "sim_s": summary["run"]["sim_time_s"]}


def peak_rss_mb() -> tuple[float, float]:
    """Peak resident memory [MB] of a process that runs one default flight, and of its largest child."""
    code = ("import resource, tempfile\nfrom studies import fly\nwith tempfile.TemporaryDirectory() as d: fly.run(out=d)\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
            "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    own, child = out.strip().splitlines()[-1].split()
    return int(own) / 1024.0, int(child) / 1024.0


FLY_PROBE = r"""
import json, sys, time
started = time.time()
import tauhil.cli as cli
imported = time.time()
import studies.fly_plot as fly_plot  # tauhil fly's first import: what the command would import next anyway
figures = {}
finish = fly_plot.PlotProcess.finish

def timed_finish(*args, **kwargs):
    figures["plot_wait_from"] = time.time()
    finish(*args, **kwargs)
    figures["plot_wait_to"] = time.time()

fly_plot.PlotProcess.finish = timed_finish
code = cli.main(["fly", "--quiet", "--out", sys.argv[1], *sys.argv[2:]])
with open(sys.argv[1] + "/summary.json") as handle:
    figures["flight_s"] = json.load(handle)["run"]["wall_time_s"]
figures.update(started=started, imported=imported, returned=time.time())
print(json.dumps(figures), flush=True)
cli.finish(code)  # as the console command ends (tauhil.cli.entry): no interpreter teardown
"""


def fly_command(*extra: str) -> dict:
    """One ``tauhil fly --quiet`` (with ``extra`` options) in its own process, and where its wall time goes [s]."""
    with tempfile.TemporaryDirectory() as out:
        launched = time.time()
        done = subprocess.run([sys.executable, "-c", FLY_PROBE, out, *extra], capture_output=True, text=True,
                              check=True)
        ended = time.time()
    f = json.loads(done.stdout.strip().splitlines()[-1])
    before_plot = f["plot_wait_from"] - f["imported"]
    return {"wall": ended - launched, "interpreter start-up": f["started"] - launched,
            "import of tauhil.cli": f["imported"] - f["started"],
            "the command until tau.png is wanted": before_plot,
            "  of which the flight (model, renderer, emulator, frames, perch)": f["flight_s"],
            "  of which its imports, options and outputs": before_plot - f["flight_s"],
            "tau.png: waiting for its process": f["plot_wait_to"] - f["plot_wait_from"],
            "rest of the run (emulator stop)": f["returned"] - f["plot_wait_to"],
            "exit after the command returns": ended - f["returned"]}


def video_s(repeats: int) -> tuple[float, int]:
    """Median seconds to write the default flight's video, and its frame count."""
    from studies import export, fly

    with tempfile.TemporaryDirectory() as out:
        fly.run(out=out, save_frames=True)
        times, frames = [], 0
        for _ in range(repeats):
            start = time.perf_counter()
            frames = export.export_video(out, os.path.join(out, "flight.mp4"))
            times.append(time.perf_counter() - start)
    return statistics.median(times), frames


def main() -> int:
    """Print the figures; exit 1 when a target is missed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    steps = statistics.median(physics_steps_per_s() for _ in range(args.repeats))
    rates = [render_rates() for _ in range(args.repeats)]  # each alternates its variants: they share the load
    r2, r1, beside, s2, s1 = (statistics.median(r[k] for r in rates)
                              for k in ("model 2", "model 1", "beside", "sensor 2", "sensor 1"))
    flights, blurred, ratios, blur_costs = [], [], [], []
    for _ in range(args.repeats):  # render-only, blur off, blur on in turn: each ratio shares the machine's load
        render = render_only_rate()
        flights.append(fly_once())
        blurred.append(fly_once(()))
        ratios.append(flights[-1]["frames_per_s"] / render)
        blur_costs.append(blurred[-1]["frames_per_s"] / flights[-1]["frames_per_s"])
    e2e, ratio, blur_cost = statistics.median(f["frames_per_s"] for f in flights), statistics.median(ratios), \
        statistics.median(blur_costs)
    e2e_blur = statistics.median(f["frames_per_s"] for f in blurred)
    wall_blur = statistics.median(f["wall_s"] for f in blurred)
    sim_blur = statistics.median(f["sim_s"] for f in blurred)
    wall = statistics.median(f["wall_s"] for f in flights)
    sim_s = statistics.median(f["sim_s"] for f in flights)
    rss_own, rss_child = peak_rss_mb()
    rss = rss_own + rss_child
    commands, blur_off_walls = [], []
    for _ in range(args.repeats):  # the default flight and the one with blur off in turn
        commands.append(fly_command())
        blur_off_walls.append(fly_command("--camera-off", *BLUR_OFF)["wall"])
    parts = {name: statistics.median(c[name] for c in commands) for name in commands[0]}
    video, video_frames = video_s(args.repeats)
    met = {"e2e": ratio >= TARGET_E2E_RATIO, "realtime": wall / sim_s < 1, "rss": rss <= TARGET_RSS_MB,
           "fly": parts["wall"] <= TARGET_FLY_WALL_S}
    print(f"median of {args.repeats} runs each")
    print(f"physics steps/s (with control)        {steps:10.0f}")
    print(f"renders/s (160x160, sensor model 2)   {r2:10.0f}   {r2 / r1:.2f}x sensor model 1's {r1:.0f}")
    print(f"  model 2, noise drawn beside render  {beside:10.0f}   {beside / r2:.2f}x (sim.camera draws it in line)")
    print(f"sensor model alone, ms per frame      {1e3 / s2:10.3f}   model 1: {1e3 / s1:.3f} ms ({s2 / s1:.2f}x)")
    print(f"fly end-to-end frames/s, blur off     {e2e:10.0f}   {ratio:.2f} of the render-only rate, median "
          f"ratio (target >= {TARGET_E2E_RATIO}){'' if met['e2e'] else ': NOT met'}")
    print(f"  with blur and rolling shutter on    {e2e_blur:10.0f}   {blur_cost:.2f}x blur off's rate, median "
          f"ratio (sub-frames every 1 ms); wall / simulated {wall_blur:.2f} s / {sim_blur:.2f} s")
    print(f"fly wall time / simulated time   {wall:.2f} s / {sim_s:.2f} s = {wall / sim_s:.2f} (target < 1)"
          f"{'' if met['realtime'] else ': NOT met'}")
    print(f"fly peak RSS                          {rss:10.0f} MB (target <= {TARGET_RSS_MB} MB)"
          f"{'' if met['rss'] else ': NOT met'}: the flight {rss_own:.0f} MB, its largest child {rss_child:.0f} MB")
    print(f"tauhil fly, the command               {parts['wall']:10.2f} s (target <= {TARGET_FLY_WALL_S} s): "
          f"{'met' if met['fly'] else 'NOT met'}")
    for name, seconds in parts.items():
        if name != "wall":
            print(f"  {name:<44} {seconds:6.3f} s")
    print(f"  the same with --camera-off {' '.join(BLUR_OFF)}  {statistics.median(blur_off_walls):6.2f} s")
    print(f"fly --video, added                    {video:10.2f} s = {video / parts['wall']:.1f}x the command's wall "
          f"time ({1e3 * video / video_frames:.0f} ms per video frame, {video_frames} frames)")
    return 0 if all(met.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
