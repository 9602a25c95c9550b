"""The ``tauhil`` commands that fly and learn: accuracy, fly, learn, evaluate, study,
results and export, each a function that declares its options and whose docstring is its
``--help`` text (tauhil.options.Command); what they do is in tauhil.commands_sim."""

from __future__ import annotations

from tauhil import commands_sim as c
from tauhil import options as o


@o.command("accuracy", c.cmd_accuracy)
def accuracy(acc) -> None:
    """estimator error against analytic ground truth (table, optional CSV and plot)

    Fly analytic constant-velocity approaches (sine ceiling L = 0.25 m, Vz = 3 m/s from 2.0 m to 0.1 m, noise
    0.005, 8-bit) and print, per frame rate and estimator, the max and RMS tau error for tau < 1 s and the OFx
    relative error with Vx = 1 m/s.  Exits 1 if a project accuracy bar is missed.
    """
    from reference import ESTIMATORS

    acc.add_argument("--fps", type=o.positive_int, nargs="+", default=[25, 50, 100], help="frame rates [1/s]")
    acc.add_argument("--estimator", nargs="+", choices=list(ESTIMATORS), default=list(ESTIMATORS),
                     help="estimators to compare (default: all)")
    o.add_seed(acc, "noise seed")
    o.add_out(acc, None, "also write accuracy.csv, accuracy.md and accuracy.png here")
    acc.add_argument("--envelope", action="store_true",
                     help="instead, sweep the refined estimator's envelope (noiseless 8-bit frames, tau <= 2 s, "
                          "period >= 6 px, 25-100 FPS, up to 1 m/s sideways, at most half a period of motion at "
                          "the edge); print the worst case and tables of error over depth and motion per frame; "
                          "--out writes envelope.csv, .md and .png; exits 1 if refine3 errs by more than 1 %%")
    o.add_workers(acc)
    o.add_quiet(acc)


@o.command("fly", c.cmd_fly)
def fly(parser) -> None:
    """the main job: one closed-loop flight at the ceiling, device in the loop

    Fly a simulated Crazyflie (MuJoCo) at a textured ceiling.  Each rendered frame goes over the real CPX
    protocol to the device (default: the built-in emulator, its own process on a loopback port) and is estimated
    by the reference on the host too; the chosen tau triggers the flip.  The simulation steps ahead while the
    device computes, so the flight is the same as in strict lockstep.  Writes frames.csv, summary.json and
    tau.png to --out (docs/RUNS.md).  Ctrl-C or SIGTERM stops at the next frame and still writes them.  Defaults
    are the thesis's conditions.
    """
    from reference import ESTIMATORS
    from sim import params as P

    parser.add_argument("--device", metavar="URL", help="device URL (emulator://, tcp://HOST:PORT, serial://PATH, "
                                                        "spy://URL); default: the built-in emulator over TCP")
    o.add_fps(parser)
    parser.add_argument("--pattern", choices=["sine", "checker"], default="sine", help="ceiling pattern")
    parser.add_argument("--period-m", "--L", dest="L", type=o.finite(what="a period in metres"), default=0.25,
                        metavar="L", help="sine period, or checker square [m] (default 0.25)")
    o.add_flight(parser)
    o.add_policy(parser, P.DEFAULT_TAU_CR_S, P.DEFAULT_MY_N_MM)
    parser.add_argument("--estimator", choices=list(ESTIMATORS), default="centered",
                        help="estimator (default centered: its estimate refers to the midpoint of the two frames, "
                             "so it does not lag a frame behind as the thesis scheme's does)")
    parser.add_argument("--trigger", choices=["device", "reference", "truth"], default="device",
                        help="whose tau triggers the flip (default device)")
    parser.add_argument("--start", choices=["tau0", "d0"], default="tau0",
                        help="start 0.6 s of tau below the ceiling (tau0), or at depth --d0 (default tau0)")
    parser.add_argument("--d0-m", "--d0", dest="d0", type=o.non_negative, default=2.0, metavar="M",
                        help="start depth for --start d0 [m] (default 2)")
    parser.add_argument("--noise", type=o.finite(what="a noise sigma in [0, 1]"), default=0.005,
                        help="sensor noise sigma, fraction of full scale (default 0.005)")
    o.add_seed(parser, "noise seed")
    o.add_out(parser, "runs/fly", "run folder")
    parser.add_argument("--save-frames", action="store_true", help="also write frames.npy")
    parser.add_argument("--view", action="store_true", help="watch in MuJoCo's viewer (needs a display)")
    o.add_realism(parser, "moving", measured=True)
    parser.add_argument("--exposure-ms", type=o.non_negative, default=None, metavar="MS",
                        help="the HM01B0's exposure [ms] (default 4)")
    parser.add_argument("--camera-off", nargs="+", default=[], metavar="EFFECT",
                        choices=["blur", "rolling-shutter", "gain", "flicker", "shot-noise"],
                        help="turn camera effects off: blur, rolling-shutter, gain, flicker, shot-noise")
    parser.add_argument("--video", metavar="FILE.mp4",
                        help="also write a video: the onboard frames beside a chase view through the whole flight, "
                             "with tau, tau_cr, the trigger and the outcome (H.264, 25 frames/s)")
    parser.add_argument("--mcap", metavar="FILE.mcap",
                        help="also write an MCAP log for Foxglove: frames, pose, transforms, truth, estimates, link "
                             "(docs/RUNS.md)")
    o.add_mcap_profile(parser)
    o.add_quiet(parser)


def add_rollout_options(parser, out: str) -> None:
    """The options learn and evaluate share: tau source, flight, fps, seed, workers, out, quiet."""
    from studies.rollout import TAU_SOURCES

    parser.add_argument("--tau-source", choices=list(TAU_SOURCES), default="truth",
                        help="what triggers the flip: ground truth, or an estimator on the frames (default truth)")
    parser.add_argument("--via-device", action="store_true",
                        help="compute the estimate through the emulated device (real protocol) instead of the host")
    o.add_flight(parser)
    o.add_fps(parser)
    o.add_realism(parser, "hover")
    o.add_seed(parser)
    o.add_workers(parser)
    o.add_executor(parser)
    o.add_out(parser, out)
    o.add_quiet(parser)


@o.command("learn", c.cmd_learn)
def learn(lrn) -> None:
    """learn the landing policy (tau_cr, My) with EPHE

    EM-based policy hyper-parameter exploration (Wang, Uchibe & Doya, as Habas et al. use it): truncated normals
    over (10 tau_cr, My), 8 rollouts per episode, the best 3 re-fit the distribution by reward.  Writes tables
    and the convergence and reward plots (thesis Figs 3.13-3.14).  Rollouts run in --workers local processes
    that keep their model and renderer, or on a Dask cluster (--executor); from Python,
    studies.learn.run(executor=...) also takes any executor with submit().
    """
    lrn.add_argument("--episodes", type=o.positive_int, default=20, help="episodes (default 20)")
    lrn.add_argument("--rollouts", type=o.positive_int, default=8, help="rollouts per episode (default 8)")
    lrn.add_argument("--top-k", type=o.positive_int, default=3, help="best rollouts kept (default 3)")
    add_rollout_options(lrn, "results/learn")


@o.command("evaluate", c.cmd_evaluate)
def evaluate(ev) -> None:
    """fly a policy many times; four-leg, two-leg and failure rates with 95 %% intervals

    Fly a policy over --flights seeded, noisy flights and report the landing rates with Wilson 95 % intervals,
    beside the thesis's camera result (23.7 % four-leg, 21.8 % two-leg).
    """
    ev.add_argument("--policy", metavar="FILE", help="policy.json from tauhil learn")
    o.add_policy(ev, None, None)
    ev.add_argument("--flights", type=o.positive_int, default=100, help="flights (default 100)")
    ev.add_argument("--video-first", type=o.non_negative_int, default=0, metavar="N",
                    help="also write videos of the first N flights (--out/flight-000.mp4 on; see tauhil fly --video)")
    add_rollout_options(ev, "results/evaluate")


@o.command("study", c.cmd_study)
def study(sty) -> None:
    """the thesis's estimator studies on MuJoCo frames: pattern, fps or stride; or conditions

    Fly the thesis's conditions once per condition (ground-truth trigger, so every estimator sees the same
    frames) and score thesis, centered and refine3 on tau < 1 s.  pattern: checker against sine, raw against
    smoothed, and the L sweep (15 periods) with the best L; fps: 25, 50, 100; stride: N = 1..32 with the work
    fraction (Table 3.1).  conditions: beyond the thesis, learn and evaluate a policy for V in {1,2,3,4} m/s x
    angle in {30,60,90} deg, per tau source.  tilt: on analytic frames, a camera tilted 0-30 deg and turning at
    0-4 rad/s, each estimator without and with de-rotation and the tilted plane.
    """
    sty.add_argument("study", choices=["pattern", "fps", "stride", "conditions", "tilt"], help="which study")
    sty.add_argument("--tau-sources", nargs="+", default=["truth", "centered"], metavar="SOURCE",
                     help="for conditions: truth and/or estimators (default truth centered)")
    sty.add_argument("--imu", nargs="+", choices=["corrected", "ignored"], default=["corrected"],
                     help="for conditions: each estimator with the IMU's corrections (de-rotation, the tilted "
                          "plane) and/or without them, as NAME-uncorrected (default corrected)")
    sty.add_argument("--episodes", type=o.positive_int, default=10, help="for conditions: EPHE episodes (default 10)")
    sty.add_argument("--flights", type=o.positive_int, default=30, help="for conditions: evaluation flights (default 30)")
    sty.add_argument("--idealised", action="store_true",
                     help="fly the first simulator (no spread, latency or landing and camera realism)")
    o.add_seed(sty, "noise seed")
    o.add_workers(sty)
    o.add_executor(sty)
    o.add_out(sty, "results")
    o.add_quiet(sty)


@o.command("results", c.cmd_results)
def results(res) -> None:
    """write docs/RESULTS.md from the results folder, beside the thesis's numbers

    Collect every table and figure under --results (from tauhil study, learn and evaluate) into one Markdown
    report, with the thesis's figures and numbers beside ours.
    """
    res.add_argument("--results", default="results", metavar="DIR", help="results folder (default results)")
    res.add_argument("--out", default="docs/RESULTS.md", metavar="FILE", help="report (default docs/RESULTS.md)")


@o.command("export", c.cmd_export)
def export(exp) -> None:
    """write a saved flight as an MCAP log (Foxglove, ROS 2 tools) or a video

    Read a run folder written with tauhil fly --save-frames and write, with --mcap, its frames, the vehicle's
    pose and frame transforms, truth, the reference's and the device's estimates, the trigger, link events and
    losses as an MCAP log, each message at the simulated time of its frame (topics in docs/RUNS.md); with
    --video, the flight's video.  The same files as tauhil fly --mcap and --video give.
    """
    o.add_run_dir(exp)
    exp.add_argument("--mcap", metavar="FILE.mcap", help="the MCAP file to write")
    o.add_mcap_profile(exp)
    exp.add_argument("--video", metavar="FILE.mp4", help="the video to write")
