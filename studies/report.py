"""``tauhil results``: docs/RESULTS.md from the results folder, our numbers beside the thesis's.

It reads what ``tauhil study``, ``learn`` and ``evaluate`` wrote (their .md tables and
.png figures), copies the figures next to the report (docs/results/), and writes one
Markdown file.  Sections whose results are missing say which command makes them.
"""

from __future__ import annotations

import datetime
import shutil
from pathlib import Path

THESIS = {
    "pattern": "Thesis §3.2 (Figs 3.2–3.8): smoothing barely changes the error on the sine ceiling; L = 1 m has a "
               "constant offset and L = 0.1 m errs near the ceiling; 15 periods were tried and **L = 0.25 m** was best.",
    "fps": "Thesis §3.3 (Figs 3.9–3.11): at 100 FPS the error rarely crosses the 0.05 s baseline within 2 s of "
           "contact; 25 and 50 FPS are worse. On analytic frames the single pass errs by 0.019, 0.10 and 0.64 s "
           "at 100, 50 and 25 FPS (tauhil accuracy). These studies fly the realistic simulator, whose HM01B0 reads "
           "its rows out one after another: each frame sees the ceiling from a range of depths, which no estimator "
           "here models, and that sets refine3's floor near 0.02 s. One flight at the thesis's conditions (`tauhil fly "
           "--estimator refine3 --imu ignored --trigger truth`) errs by at most 0.0225 s; 0.0077 s with "
           "`--camera-off rolling-shutter`, 0.0171 s with gain, flicker and shot noise off instead, 0.0025 s with "
           "`--camera ideal`. `tauhil study fps --idealised` (the first simulator's instantaneous camera) gives "
           "refine3 0.0012, 0.0023 and 0.0052 s at 25, 50 and 100 FPS.",
    "stride": "Thesis §3.4 (Table 3.1, Fig. 3.12): the error changes negligibly with N. Table 3.1's work fractions "
              "are 100, 50, 6.409, 1.602, 0.401 and 0.100 %; its N = 2 entry is a typo for 25 %. On the grid the "
              "thesis uses, the jump at N = 8 (and 16) is aliasing of the sampling lattice against the pattern: the "
              "large errors sit at the frames where the sine's period in the image is 2N px (16 px at depth 1.43 m; "
              "with L = 0.25 m the period is 0.25 f_px / d px), where every sampled row and column sees the pattern "
              "at only two phases, half a period apart, so the errors of the gradient and of the linearisation no "
              "longer average out over the pattern's phases. Frame by frame at N = 8 on the grid: refine3 errs by "
              "0.46 s at a period of 16.0 px and by at most 0.010 s at every other frame; the thesis single pass by "
              "0.40 s at 16.4 px and 0.16 s at 15.7 px. At N = 16 the single pass errs by 1.07 s at 32.3 px. The "
              "rotated lattice (reference/sampling.py: basis (1, N+1) and (N-1, -1) px, the grid's density within "
              "2.5 %) puts its samples on every row and every column, so it sees every phase of any period: at N = 8 "
              "refine3 errs by at most 0.0057 s and the single pass by 0.021 s, at N = 16 by 0.0063 s and 0.029 s. "
              "With it, as the thesis found, the error changes little with N.",
    "tilt": "Thesis §4.2 (future work): \"Due to the underactuated nature of the MAV the body must rotate in order "
            "to translate with varying horizontal velocities. If the system's body angle changes then so does the "
            "apparent angle of the ceiling\"; it proposes the IMU's attitude with the ceiling assumed horizontal, and "
            "rejects Horn's arbitrary-orientation method as iterative. Here (docs/MODEL.md, \"A camera that rotates\") "
            "the gyro's rotation is removed and the tilted plane is solved in closed form; refine3 warps by the "
            "plane's exact homography. On analytic frames of the thesis's climb, with the camera tilted 0-30° and "
            "turning at 0-4 rad/s at every pair, refine3 with both corrections errs by at most 0.004 s at 25 FPS and "
            "0.002 s at 100 FPS; without them by up to 56 s and 2,563 s (its estimates fall apart). The corrected "
            "single passes stay far off wherever the rotation moves the image by more than a pixel or two per frame "
            "(the thesis single pass errs by 0.02-0.56 s at 100 FPS and 10-30° of tilt, and by up to 85 s at 4 rad/s "
            "without tilt): they linearise that motion, where refinement warps it.",
    "learn": "Thesis §3.5 (Figs 3.13–3.14): with the camera estimator at 3 m/s and 90°, **23.7 % four-leg** and "
             "**21.8 % two-leg** landings, in its Gazebo simulation; it puts the failures down to offsets and noise in "
             "the estimated cues, which changed the trigger from flight to flight. Habas et al., with motion capture: "
             "**nearly 100 %** success over 0.25–4 m/s and 20–90°. Here the flights differ (the start drawn from each "
             "seed, so that frames fall at every phase against the ceiling), launch from hover, flip an AI-deck's "
             "latency after the frame's capture, land on compliant legs with pads that catch and hold within limits "
             "and rotor drag, and a rotor or body strike before the pads hold is a crash; the camera is the HM01B0 "
             "with exposure blur, rolling shutter, gain, flicker and shot noise (docs/MODEL.md, sim/README.md). The "
             "estimator is in the loop while EPHE learns, so it learns tau_cr for that estimator's own bias. The "
             "share of four-leg landings over all of a learning run's rollouts (learn.md) is the count the thesis's "
             "23.7 % may have been; the evaluations count learned policies. Folders named -idealised hold the first "
             "simulator's numbers (every flight alike, no latency, rigid sticky legs, no drag, an instantaneous "
             "camera), kept for comparison. Some of the differences can be traced: ground truth's policy flown "
             "with the centred estimator (`tauhil evaluate --tau-cr 0.25 --my 7.72 --tau-source centered`) lands "
             "four-leg in 76 % and crashes in 24 %, because the estimator's bias and the GAP8's 10 ms for the IMU's "
             "arithmetic move the flip; the centred policy flown with `--imu ignored` triggers on the same frames, "
             "flips 7.7 ms sooner and lands four-leg in 86 %, within the interval of the corrected 88 %. refine3 "
             "waits longest for the GAP8, 2 or 3 refinement passes (21.5 or 31.1 ms), and the spread of that wait "
             "spreads its flip: its flights with 3 passes flip 9.6 ms later, and all its crashes are among them. "
             "Folders named -predicted fly `--flip-timing predicted` (sim/README.md, \"Trigger\"): the flight "
             "controller extrapolates each result's tau from its known age (the budget without the tick) and starts "
             "the flip when tau reaches tau_cr, instead of a latency after the first frame below it; the true tau "
             "at the flip then spreads by 0.6-4.2 ms. With the IMU's corrections refine3 (learn-refine3-predicted) "
             "computes for 69 or 91 ms a frame on the GAP8 (homography passes of about 22 ms, each pixel's source "
             "found in integers), so its results are 100 ms old. One learning run is not a statistic: learned with "
             "`--seed 0` to `4` and flown over the same 100 flights, the thesis scheme (IMU ignored) lands four-leg "
             "in 68, 84, 82, 83 and 95 % (mean 82 %), refine3 with the IMU ignored in 61, 90, 75, 72 and 88 % "
             "(77 %) and refine3 with the IMU's corrections in 89, 74, 88, 86 and 86 % (85 %): one estimator's "
             "rate moves by up to 29 points between learning runs, more than the estimators' means differ, so no "
             "estimator beats the thesis scheme by a margin outside the spread of its learning, and refine3 with "
             "the IMU's corrections stays below 90 %.",
    "conditions": "The thesis evaluated only 3 m/s at 90° with the camera, and names φ < 90° as what keeps the method "
                  "to near-vertical approaches: the body must pitch to fly sideways, which tilts the camera (thesis "
                  "§4.2). Launched from hover, the vehicle here pitches by up to 24° on the way at 30° and still swings "
                  "by several degrees at up to 1 rad/s near the trigger. The estimator de-rotates with the IMU's gyro "
                  "and takes the tilted plane from its attitude (docs/MODEL.md, \"A camera that rotates\"); the rows "
                  "named -uncorrected fly the same estimator as the thesis does, assuming a level camera that does not "
                  "turn: the rows at φ < 90° measure the difference. At V sin φ ≤ 0.5 m/s the trigger, which needs a climb above "
                  "0.5 m/s, fires only when the launch overshoots. Habas et al. report nearly 100 % with motion capture "
                  "over 0.25–4 m/s and 20–90°.",
}
SECTIONS = [("pattern", "Ceiling pattern", "tauhil study pattern"), ("fps", "Frame rate", "tauhil study fps"),
            ("stride", "Stride", "tauhil study stride"),
            ("tilt", "Beyond the thesis: a tilted camera that turns", "tauhil study tilt")]


def copy_figure(src: Path, figures: Path, name: str) -> str:
    """Copy a figure into ``figures`` as ``name`` and return its Markdown image link."""
    figures.mkdir(parents=True, exist_ok=True)
    shutil.copy(src, figures / name)
    return f"![{name}]({figures.name}/{name})"


def run(results: Path = Path("results"), out: Path = Path("docs/RESULTS.md")) -> Path:
    """Write the results report (``out``) from the tables and figures under ``results``; returns its path."""
    figures = out.parent / "results"
    parts = ["# Results", "",
             f"Generated by `tauhil results` on {datetime.date.today().isoformat()} from `{results}/`. Every "
             "number here comes from a command in its section; the thesis's own result stands beside it.", ""]
    for key, title, command in SECTIONS:
        folder = results / f"study-{key}"
        parts += [f"## {title}", "", f"`{command}`", ""]
        if (folder / f"{key}.md").is_file():
            parts += [(folder / f"{key}.md").read_text().strip(), "", copy_figure(folder / f"{key}.png", figures,
                                                                                f"{key}.png"), ""]
        else:
            parts += [f"*Not run yet: `{command}` writes it.*", ""]
        parts += [f"> {THESIS[key]}", ""]
    parts += ["## Learning the inverted landing (EPHE)", ""]
    learned = sorted(results.glob("learn*/learn.md"))
    for md in learned:
        name = md.parent.name
        parts += [f"### {name}", "", md.read_text().strip(), "",
                  copy_figure(md.parent / "convergence.png", figures, f"{name}-convergence.png"),
                  copy_figure(md.parent / "rewards.png", figures, f"{name}-rewards.png"), ""]
    if not learned:
        parts += ["*Not run yet: `tauhil learn` writes it.*", ""]
    evaluated = sorted(results.glob("evaluate*/evaluate.md"))
    for path in evaluated:
        name = path.parent.name
        parts += [f"### {name}", "", (path.parent / "evaluate.md").read_text().strip(), "",
                  copy_figure(path.parent / "evaluate.png", figures, f"{name}.png"), ""]
    if not evaluated:
        parts += ["*Not run yet: `tauhil evaluate` writes it.*", ""]
    parts += [f"> {THESIS['learn']}", ""]
    parts += ["## Beyond the thesis: every flight condition", "", "`tauhil study conditions`", ""]
    folder = results / "study-conditions"
    if (folder / "conditions.md").is_file():
        parts += [(folder / "conditions.md").read_text().strip(), "",
                  copy_figure(folder / "conditions.png", figures, "conditions.png"), ""]
    else:
        parts += ["*Not run yet: `tauhil study conditions` writes it.*", ""]
    ideal = results / "idealised" / "study-conditions"
    if (ideal / "conditions.md").is_file():
        parts += ["### The first simulator (idealised), for comparison", "",
                  "`tauhil study conditions --idealised --out results/idealised`", "",
                  (ideal / "conditions.md").read_text().strip(), ""]
    parts += [f"> {THESIS['conditions']}", ""]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(parts))
    return out
