"""What the ``tauhil`` commands that fly and learn do (accuracy, fly, learn, evaluate,
study, results, export): parse-checked arguments in, one package's ``run`` called, its
result printed, an exit status out.  tauhil.parsers_sim declares their options."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from tauhil.options import UsageError, as_usage, progress_bar


def cmd_accuracy(args: argparse.Namespace) -> int:
    """``tauhil accuracy``: the table and its bars (exit 1 when one is missed), or the envelope."""
    from studies import accuracy

    if args.envelope:
        from studies import envelope

        return envelope.command(args.estimator, args.out, args.quiet, args.workers)
    traces: dict = {}
    with progress_bar(len(args.fps) * len(args.estimator), "accuracy", "run", args.quiet) as bar:
        rows = accuracy.run(fps_list=args.fps, estimators=args.estimator, progress=bar.update, traces=traces,
                            conditions=accuracy.Conditions(seed=args.seed))
    with progress_bar(1, "accuracy, turning camera", "run", args.quiet) as bar:
        turning_rows = accuracy.run_turning(args.estimator, args.seed)
        bar.update(1)
    print(accuracy.format_table(rows))
    print()
    print(accuracy.format_turning_table(turning_rows))
    print()
    status = 0
    turning_bar = accuracy.turning_bar_result(turning_rows)
    for text, value, limit, met in accuracy.bar_results(rows) + ([turning_bar] if turning_bar else []):
        print(f"{'met   ' if met else 'MISSED'} {text}: {value:.4g}")
        status |= 0 if met else 1
    if args.out:
        for path in accuracy.write_outputs(rows, traces, Path(args.out)) + accuracy.write_turning(turning_rows,
                                                                                                  Path(args.out)):
            print(f"wrote {path}")
    return status


def cmd_fly(args: argparse.Namespace) -> int:
    """``tauhil fly``: one closed-loop flight; prints the landing and the accuracy."""
    from studies.fly_plot import PlotProcess

    plotter = PlotProcess()  # first: it imports matplotlib while this process imports the simulation
    try:
        return fly_command(args, plotter)
    finally:
        plotter.close()


def fly_command(args: argparse.Namespace, plotter) -> int:
    """cmd_fly's flight, with tau.png drawn by ``plotter`` (studies.fly_plot.PlotProcess)."""
    from hil.urls import check_url
    from studies import fly

    if args.view and not os.environ.get("DISPLAY"):
        raise UsageError("--view needs a display for MuJoCo's viewer, and DISPLAY is not set")
    with as_usage():
        options = fly.FlyOptions(device=args.device, fps=args.fps, pattern=args.pattern, period_m=args.L,
                                 speed_m_s=args.speed, angle_deg=args.angle, tau_cr_s=args.tau_cr, my_n_mm=args.my,
                                 estimator=args.estimator, trigger=args.trigger, start=args.start, d0_m=args.d0,
                                 noise_sigma=args.noise, seed=args.seed, out=Path(args.out),
                                 save_frames=args.save_frames, view=args.view, launch=args.launch,
                                 latency=args.latency, latency_ms=args.latency_ms, idealised=args.idealised,
                                 camera=args.camera, exposure_ms=args.exposure_ms, camera_off=tuple(args.camera_off),
                                 imu=args.imu, flip_timing=args.flip_timing,
                                 video=Path(args.video) if args.video else None,
                                 mcap=Path(args.mcap) if args.mcap else None, mcap_profile=args.mcap_profile)
        options.check()
        config = options.flight_config()  # frames expected: from launch to the frame after true tau meets tau_cr
        if args.device:
            check_url(args.device)
    approach_s = max(0.0, config.start_depth_m / config.velocity_m_s[2] - args.tau_cr)
    expected = int(approach_s * args.fps + 1e-9) + 2
    bars = []  # the bar appears with the first frame, not before an error about the device

    def progress(n: int) -> None:
        if not bars:
            bars.append(progress_bar(expected, "fly", "frame", args.quiet))
        bars[0].update(n)

    try:
        summary = fly.run(options, progress=progress, plotter=plotter)
    finally:
        for bar in bars:
            bar.close()
    print_flight(summary, Path(args.out), args.save_frames)
    for path in (args.video, args.mcap):
        if path:
            print(f"wrote {path}")
    return 0


def print_flight(summary: dict, out: Path, saved_frames: bool) -> None:
    """The flight's outcome, accuracy and outputs, as fly prints them."""
    run, accuracy = summary["run"], summary["accuracy"]
    outcome = run["outcome"]
    print(f"landing: {outcome['verdict']} ({outcome['pads_attached']} pads"
          f"{', body contact' if outcome['body_contact'] else ''}{', rotor contact' if outcome['rotor_contact'] else ''})"
          f", trigger at t = {run['trigger_s']:.3f} s (true tau {run['trigger_tau_true_s']:.3f} s)"
          + (f", flip {1e3 * (run['flip_s'] - run['trigger_s']):.1f} ms later" if run.get("flip_s") is not None
             and run.get("trigger_s") is not None else ""))
    for who in ("reference", "device", "uncorrected"):  # uncorrected: the reference without the IMU
        stats = accuracy.get(who, {})
        if stats.get("n"):
            print(f"{who:>11} tau error ({accuracy['window']}): max {stats['max_abs_err_s']:.4f} s, "
                  f"RMS {stats['rms_err_s']:.4f} s over {stats['n']} frames")
    print(f"frames {run['frames']}, lost {run['frames_lost']}, device {run['device']}, "
          f"real-time factor {run['real_time_factor']:.2f}")
    print(f"wrote {out / 'frames.csv'}, track.csv, summary.json, tau.png" + (", frames.npy" if saved_frames else ""))


def rollout_conditions(args: argparse.Namespace, tau_cr_s: float = 0.0, my_n_mm: float = 0.0):
    """A RolloutSpec from learn's and evaluate's options (checked: exit 2 if bad)."""
    from sim.flight import FlightConfig
    from studies.rollout import RolloutSpec

    with as_usage():
        FlightConfig(fps=args.fps, speed_m_s=args.speed, angle_deg=args.angle)  # checks speed, angle, fps
        latency, mean, jitter = args.latency, 0.0, 0.0
        if args.latency_ms is not None:
            latency, (mean, jitter) = "fixed", args.latency_ms
        return RolloutSpec(tau_cr_s, my_n_mm, speed_m_s=args.speed, angle_deg=args.angle, fps=args.fps,
                           tau_source=args.tau_source, via_device=args.via_device,
                           realism="idealised" if args.idealised else "realistic", launch=args.launch,
                           latency=latency, latency_ms=mean, jitter_ms=jitter,
                           sensor="ideal" if args.camera == "ideal" else "hm01b0", imu=args.imu,
                           flip_timing=args.flip_timing)


def cmd_learn(args: argparse.Namespace) -> int:
    """``tauhil learn``: EPHE, then the learned policy."""
    from studies import learn

    with as_usage():
        config = learn.LearnConfig(episodes=args.episodes, rollouts=args.rollouts, top_k=args.top_k, seed=args.seed,
                                   conditions=rollout_conditions(args))
    with progress_bar(args.episodes * args.rollouts, "learn", "rollout", args.quiet) as bar:
        result = learn.run(config, out=Path(args.out), workers=args.workers, executor=args.executor,
                           progress=bar.update)
    print(f"learned policy: tau_cr = {result['tau_cr_s']:.3f} s, My = {result['my_n_mm']:.2f} N mm "
          f"after {args.episodes} episodes of {args.rollouts} rollouts")
    print("over all rollouts: " + ", ".join(f"{v} {100 * share:.1f} %" for v, share in result["rollout_shares"].items())
          + " (thesis: four-leg 23.7 %)")
    print(f"wrote {Path(args.out)}/rollouts.csv, distribution.csv, learn.md, convergence.png, rewards.png, policy.json")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    """``tauhil evaluate``: a policy's landing rates with 95 % intervals."""
    from studies import evaluate

    if args.policy:
        with as_usage():
            tau_cr, my = evaluate.policy_from(Path(args.policy))
    elif args.tau_cr is not None and args.my is not None:
        tau_cr, my = args.tau_cr, args.my
    else:
        raise UsageError("give --policy FILE (from tauhil learn), or both --tau-cr and --my")
    spec = rollout_conditions(args, tau_cr, my)
    if args.video_first > args.flights:
        raise UsageError(f"--video-first {args.video_first} is more than the {args.flights} flights")
    with progress_bar(args.flights, "evaluate", "flight", args.quiet) as bar:
        summary = evaluate.run(spec, flights=args.flights, seed=args.seed, out=Path(args.out), workers=args.workers,
                               executor=args.executor, progress=bar.update, video_first=args.video_first)
    for verdict, value in summary["rates"].items():
        low, high = value["ci95"]
        print(f"{verdict:>8}: {100 * value['rate']:5.1f} %  (95 % CI {100 * low:.1f}–{100 * high:.1f} %, "
              f"{value['count']} of {summary['flights']})")
    drawn = summary.get("spread", {})
    if drawn:
        print("spread drawn: " + "; ".join(f"{v['label']} {v['mean']:.4g} ± {v['sd']:.2g} ({v['min']:.4g} to "
                                           f"{v['max']:.4g})" for v in drawn.values()))
    print(f"wrote {Path(args.out)}/evaluate.csv, evaluate.json, evaluate.md, evaluate.png"
          + (f", flight-000.mp4 to flight-{args.video_first - 1:03d}.mp4" if args.video_first else ""))
    return 0


def cmd_study(args: argparse.Namespace) -> int:
    """``tauhil study``: an estimator study, or the conditions study."""
    from studies import sweeps

    if args.study == "conditions":
        from studies import conditions
        from studies.rollout import TAU_SOURCES

        unknown = [s for s in args.tau_sources if s not in TAU_SOURCES]
        if unknown:
            raise UsageError(f"unknown tau source {', '.join(unknown)}; expected {', '.join(TAU_SOURCES)}")
        total = len(conditions.sources(args.tau_sources, args.imu)) * len(conditions.SPEEDS_M_S) * \
            len(conditions.ANGLES_DEG)
        with progress_bar(total, "study conditions", "condition", args.quiet) as bar:
            conditions.run(args.tau_sources, episodes=args.episodes, flights=args.flights, seed=args.seed,
                           out=Path(args.out) / "study-conditions", workers=args.workers, executor=args.executor,
                           progress=bar.update, realism="idealised" if args.idealised else "realistic",
                           imu_modes=tuple(args.imu))
        print((Path(args.out) / "study-conditions" / "conditions.md").read_text(), end="")
        return 0
    study = sweeps
    if args.study == "tilt":
        from studies import tilt as study
    todo = study.conditions(args.seed) if args.study == "tilt" else sweeps.conditions(args.study, args.seed)
    with progress_bar(len(todo), f"study {args.study}", "flight", args.quiet) as bar:
        if args.study == "tilt":
            study.run(out=Path(args.out), seed=args.seed, workers=args.workers, executor=args.executor,
                      progress=bar.update)
        else:
            sweeps.run(args.study, out=Path(args.out), seed=args.seed, workers=args.workers, executor=args.executor,
                       progress=bar.update, idealised=args.idealised)
    folder = Path(args.out) / f"study-{args.study}"
    print((folder / f"{args.study}.md").read_text(), end="")
    print(f"wrote {folder}/{args.study}.csv, {args.study}.md, {args.study}.png")
    return 0


def cmd_results(args: argparse.Namespace) -> int:
    """``tauhil results``: docs/RESULTS.md from the results folder."""
    from studies import report

    if not Path(args.results).is_dir():
        raise UsageError(f"--results {args.results}: no such folder; run tauhil study, learn or evaluate first")
    path = report.run(results=Path(args.results), out=Path(args.out))
    print(f"wrote {path}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """``tauhil export``: a saved flight as an MCAP log and/or a video."""
    from studies import export

    if not (args.mcap or args.video):
        raise UsageError("give --mcap FILE.mcap, --video FILE.mp4, or both")
    with as_usage():
        for option, path, suffix in (("--mcap", args.mcap, ".mcap"), ("--video", args.video, ".mp4")):
            if path:
                export.check_suffix(option, Path(path), suffix)
        export.load_run(Path(args.run_dir))  # a bad folder is one line before any work
    if args.mcap:
        counts = export.export_mcap(Path(args.run_dir), Path(args.mcap), profile=args.mcap_profile)
        print(f"wrote {args.mcap}: " + ", ".join(f"{topic} {n}" for topic, n in counts.items() if n))
    if args.video:
        frames = export.export_video(Path(args.run_dir), Path(args.video))
        print(f"wrote {args.video}: {frames} frames at 25 frames/s")
    return 0
