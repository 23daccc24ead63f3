"""The ``mhpsim`` command: a thin layer over the library.

Every user error ends with one line on stderr naming the bad value, and exit status 2.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from mhpsim import __version__
from mhpsim.errors import MhpsimError

MAX_TRIALS = 1_000_000          # trials of one `mhpsim run` (mhpsim.engine.trials.MAX_TRIALS)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's default prints usage too)
        raise MhpsimError(message)


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def _positive(text: str) -> float:
    v = _finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return v


def _nonneg(text: str) -> float:
    v = _finite(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return v


def _probability(text: str) -> float:
    v = _finite(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a probability in [0, 1], got {text!r}")
    return v


def _int(lo: int, what: str = "integer", hi: int | None = None):
    article = "an" if what[:1] in "aeiou" else "a"

    def conv(text: str) -> int:
        if len(text) > 40:
            raise argparse.ArgumentTypeError(f"expected {article} {what}, got a {len(text)}-character value")
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {article} {what}, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {text!r}")
        if hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"must be <= {hi:,}, got {text!r}")
        return v
    return conv


def _study_names(text: str) -> tuple:
    """``--studies``: comma-separated study names of the reproduction (``paper``: the paper's five)."""
    from mhpsim.studies.report import study_selection
    try:
        return study_selection(text, arg=None)
    except MhpsimError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _out(*suffixes: str):
    """An output file: checked when the arguments are parsed, before any work."""
    def conv(text: str) -> str:
        from mhpsim.fileio import check_output
        try:
            check_output(text, "output file", suffixes)
        except MhpsimError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
        return text
    return conv


def _out_dir(text: str) -> str:
    """An output directory: not empty, not an existing file, its parent existing."""
    from pathlib import Path
    if not text.strip():
        raise argparse.ArgumentTypeError("empty directory path")
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not p.exists() and not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: directory {str(parent)!r} does not exist")
    return text


def _scheduler(text: str) -> str:
    import re
    if not re.fullmatch(r"(tcp|tls|inproc|ucx)://[^\s:/]+(:\d{1,5})?", text):
        raise argparse.ArgumentTypeError(f"expected a Dask scheduler address such as tcp://HOST:PORT, got {text!r}")
    return text


def _orientation(text: str) -> list[float]:
    parts = [p for p in text.split(",")]
    vals = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected W,X,Y,Z (3D) or a heading in radians (2D), got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"components must be finite, got {text!r}")
        vals.append(v)
    if len(vals) not in (1, 4):
        raise argparse.ArgumentTypeError(f"expected 4 components W,X,Y,Z (3D) or 1 heading (2D), got {text!r}")
    if len(vals) == 4 and math.sqrt(sum(v * v for v in vals)) < 1e-12:
        raise argparse.ArgumentTypeError(f"zero quaternion is not a rotation: {text!r}")
    return vals


def _run_dir_options(p, trials_default=None):
    from mhpsim.studies.runner import MAX_STUDY_TRIALS
    p.add_argument("--out", required=True, type=_out_dir, metavar="DIR", help="run directory (created; resumed if it exists)")
    p.add_argument("--trials", type=_int(1, hi=MAX_STUDY_TRIALS), default=trials_default, metavar="N",
                   help="trials per setting and controller")
    p.add_argument("--workers", type=_int(1, hi=1024), default=None, metavar="W", help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", type=_scheduler, metavar="tcp://HOST:PORT", help="run on this Dask distributed scheduler")
    p.add_argument("--dask-local", type=_int(1, hi=1024), default=None, metavar="N", help="start a local Dask cluster of N workers")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def _robot_options(p):
    p.add_argument("--size", nargs="+", type=_int(1, "integer size"), metavar="A",
                   help="box size A1 A2 (2D) or A1 A2 A3 (3D); default 10 10 10 (10 10 for 2D controllers)")
    p.add_argument("--shape", help="robot shape: a library name (mhpsim shapes list; NAME@K scales it) or a "
                                   "shape file (.json or text, docs/shapes.md), instead of --size")
    p.add_argument("--module-size", type=_positive, default=1.0, metavar="S", help="module side in cm (default 1)")


def _robot(a, dim: int):
    from mhpsim.model.robot import box
    if a.shape is not None and a.size:
        raise MhpsimError("give either --size or --shape, not both")
    if a.shape is not None:
        if not a.shape.strip():
            raise MhpsimError("argument --shape: empty path")
        from mhpsim.model.library import resolve
        return resolve(a.shape, module_size=a.module_size)
    size = a.size or ([10, 10, 10] if dim == 3 else [10, 10])
    if len(size) not in (2, 3):
        raise MhpsimError(f"argument --size: needs 2 (2D) or 3 (3D) integers, got {len(size)}: {' '.join(map(str, size))}")
    return box(size, module_size=a.module_size)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mhpsim", description="Decentralized pose control of modular hydraulic-propulsion robots.")
    p.add_argument("--version", action="version", version=f"mhpsim {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    r = sub.add_parser("run", help="run trials and print a summary (or JSON lines)")
    r.set_defaults(func=_cmd_run)
    r.add_argument("--controller", default="3d-2sp", help="registered name or path to a .ctl file (default 3d-2sp)")
    _robot_options(r)
    r.add_argument("--drag", type=_nonneg, default=20.0, metavar="CD", help="drag coefficient c_d (default 20)")
    r.add_argument("--distance", type=_positive, default=85.5, metavar="D", help="initial goal distance in cm (default 85.5)")
    r.add_argument("--duration", type=_positive, default=1200.0, metavar="T", help="time limit in s (default 1200)")
    r.add_argument("--dt", type=_positive, default=0.1, help="control period in s (default 0.1)")
    r.add_argument("--trials", type=_int(1, hi=MAX_TRIALS), default=10, metavar="N", help="number of trials (default 10)")
    r.add_argument("--seed", type=_int(0, "non-negative integer", 2**64 - 1), default=0, metavar="S",
                   help="base seed (default 0)")
    r.add_argument("--actuation-noise", type=_probability, default=0.0, metavar="P")
    r.add_argument("--sensor-noise", type=_probability, default=0.0, metavar="P")
    r.add_argument("--contact-noise", action="store_true", help="apply --sensor-noise to contact sensors too")
    r.add_argument("--noise-model", choices=["replace", "flip", "held", "burst"], default="replace",
                   help="how noise acts on sensors and pumps (default replace, the paper's; docs/model.md 'Noise models')")
    r.add_argument("--noise-hold", type=_nonneg, default=None, metavar="SECONDS",
                   help="burst model: how long a replaced value is held")
    r.add_argument("--orientation", action="append", type=_orientation, metavar="W,X,Y,Z",
                   help="initial orientation (repeatable; one trial each); 2D: heading in radians. Use --orientation=... for negative values")
    r.add_argument("--goal-motion", default="static", metavar="MOTION",
                   help="static (default) | linear:SPEED[:DX,DY,DZ] | circle:RADIUS:PERIOD[:xy|xz] | "
                        "random-walk:SPEED:TURN | waypoints:FILE (speeds cm/s; docs/model.md 'Moving goals')")
    r.add_argument("--substeps", type=_int(0, hi=1000), default=0, help="physics sub-steps per control step (0: automatic)")
    r.add_argument("--batch-size", type=_int(1, hi=MAX_TRIALS), default=None, help="trials per batch (results do not depend on it)")
    r.add_argument("--quasi-static", action="store_true",
                   help="move at the terminal velocity of the current wrench (the paper's proof assumption)")
    r.add_argument("--path", choices=["engine", "oracle"], default="engine",
                   help="engine (default) or the slow NumPy test oracle (docs/performance.md)")
    r.add_argument("--json", action="store_true", help="print one JSON object per trial per line")
    r.add_argument("--record", type=_out(".npz"), metavar="FILE.npz", help="also record the trajectories (see mhpsim.recording)")
    r.add_argument("--record-stride", type=_int(1, hi=10**9), default=10, metavar="K", help="record every K-th step (default 10)")

    info = sub.add_parser("robot", help="describe a robot: mass, inertia, faces, terminal speed, step stability")
    info.set_defaults(func=_cmd_robot)
    _robot_options(info)
    info.add_argument("--drag", type=_nonneg, default=20.0, metavar="CD", help="drag coefficient c_d (default 20)")
    info.add_argument("--dt", type=_positive, default=0.1, help="control period in s (default 0.1)")

    an = sub.add_parser("analyze", help="sensing-state graph of a Boolean controller: on a box (the paper's 26 states) "
                                         "or, with --shape, on any shape, with its traps")
    an.set_defaults(func=_cmd_analyze)
    an.add_argument("controller", help="registered name or path to a .ctl file")
    an.add_argument("--size", nargs="+", type=_int(1, "integer size"), metavar="A",
                    help="box size (default 10 10 10, or 10 10 for 2D controllers)")
    an.add_argument("--shape", help="analyse this shape instead of a box (library name or shape file): states are the "
                                    "sets of outer faces that see the goal, followed from --samples start directions")
    an.add_argument("--module-size", type=_positive, default=1.0, metavar="S", help="module side in cm (default 1)")
    an.add_argument("--drag", type=_positive, default=20.0, metavar="CD", help="drag coefficient c_d (default 20)")
    an.add_argument("--samples", type=_int(1, hi=100_000), default=300,
                    help="sampled goal positions per state (box), or start directions (--shape; at most 20,000); default 300")
    an.add_argument("--distance", type=_positive, metavar="D", help="--shape: the goal's start distance in cm "
                                                                     "(default: the shapes study's 8 body lengths)")
    an.add_argument("--duration", type=_positive, metavar="T", help="--shape: quasi-static time limit in s "
                                                                     "(default: the shapes study's, times sqrt(c_d/20) above c_d = 20)")
    an.add_argument("--resolution", type=_positive, default=0.1, metavar="R",
                    help="--shape: goal travel per step in module sizes, 0.01..10 (default 0.1)")
    an.add_argument("--pictures", type=_out_dir, metavar="DIR", help="--shape: write a pose picture per trap into DIR")
    an.add_argument("--seed", type=_int(0, "non-negative integer", 2**64 - 1), default=0)
    an.add_argument("--json", action="store_true", help="print the graph as JSON")
    an.add_argument("--dot", type=_out(".dot", ".gv"), metavar="FILE", help="write the graph in Graphviz DOT format")
    an.add_argument("--png", type=_out(".png"), metavar="FILE", help="draw the graph (Fig. 3 style) to a PNG file")

    sy = sub.add_parser("study", help="run, list or plot studies (grids of settings x controllers x trials)")
    sy.set_defaults(func=_cmd_study)
    ssub = sy.add_subparsers(dest="action", parser_class=_Parser)
    ssub.add_parser("list", help="the built-in studies")
    srun = ssub.add_parser("run", help="run (or resume) a study into a directory")
    srun.add_argument("study", help="built-in study name or a .toml file")
    _run_dir_options(srun)
    splot = ssub.add_parser("plot", help="regenerate a study's figures from its results table")
    splot.add_argument("dir")

    res = sub.add_parser("results", help="summaries of a run directory")
    res.set_defaults(func=_cmd_results)
    rsub = res.add_subparsers(dest="action", parser_class=_Parser)
    rsum = rsub.add_parser("summary", help="per-setting success rates and median times")
    rsum.add_argument("dir")
    rsum.add_argument("--csv", type=_out(".csv"), metavar="FILE", help="also write the summary as CSV")

    rep = sub.add_parser("reproduce", help="run every study (the paper's five and those beyond it) and write the report")
    rep.set_defaults(func=_cmd_reproduce)
    rep.add_argument("--quick", action="store_true", help="fewer trials and levels (a few minutes)")
    rep.add_argument("--studies", type=_study_names, default=None, metavar="NAMES",
                     help="only these studies, comma-separated ('paper': the paper's five; default: every study, "
                          "docs/studies.md)")
    _run_dir_options(rep, trials_default=None)

    cp = sub.add_parser("compile", help="compile every engine kernel now (Numba's cache), instead of at first use")
    cp.set_defaults(func=_cmd_compile)
    cp.add_argument("--jobs", type=_int(1, hi=64), default=None, metavar="N",
                    help="processes compiling at once (default: the CPU count)")
    from mhpsim.engine.warm import MODES
    cp.add_argument("--mode", action="append", metavar="MODE",
                    help=f"only this mode (repeatable; {', '.join(MODES)})")

    rg = sub.add_parser("report", help="grade the finished studies in a directory and write its report (runs no study)")
    rg.set_defaults(func=_cmd_report)
    rg.add_argument("dir", help="a directory written by mhpsim reproduce (or holding mhpsim study run folders)")
    rg.add_argument("--quick", action="store_true", help="the quick sizes for the analysis claims and quick levels")

    rd = sub.add_parser("render", help="a picture of a robot: from a recording, or in a given pose")
    rd.set_defaults(func=_cmd_render)
    rd.add_argument("recording_file", nargs="?", metavar="FILE.npz", help="a recording (as for animate and view)")
    rd.add_argument("--out", required=True, type=_out(".png", ".svg", ".pdf"), metavar="FILE.png|.svg")
    rd.add_argument("--recording", metavar="FILE.npz", help="a file written by mhpsim run --record (same as FILE.npz)")
    rd.add_argument("--trial", type=_int(0), default=0, help="trial of the recording (default 0)")
    rd.add_argument("--time", type=_nonneg, default=None, metavar="T", help="time in s (default: the last recorded step)")
    rd.add_argument("--controller", default="3d-2sp", help="for a pose: the controller whose pumps are shown")
    _robot_options(rd)
    rd.add_argument("--orientation", type=_orientation, default=None, metavar="W,X,Y,Z",
                    help="for a pose: orientation (2D: heading); default identity")
    rd.add_argument("--distance", type=_positive, default=None, metavar="D",
                    help="for a pose: goal distance in cm (default 3 x the bounding radius)")

    an2 = sub.add_parser("animate", help="a GIF of a recorded trial (mhpsim run --record)")
    an2.set_defaults(func=_cmd_animate)
    an2.add_argument("recording", metavar="FILE.npz")
    an2.add_argument("--out", required=True, type=_out(".gif"), metavar="FILE.gif")
    an2.add_argument("--trial", type=_int(0), default=0)
    an2.add_argument("--fps", type=_int(1, hi=60), default=12, help="frames per second (1..60, default 12)")
    an2.add_argument("--seconds", type=_positive, default=15.0, help="clip length (default 15 s; frames are at most 3,600)")

    vw = sub.add_parser("view", help="a self-contained HTML page replaying recorded trials in 3D (WebGL, offline)")
    vw.set_defaults(func=_cmd_view)
    vw.add_argument("recording", metavar="FILE.npz")
    vw.add_argument("--out", required=True, type=_out(".html", ".htm"), metavar="FILE.html")
    vw.add_argument("--trial", type=_int(0), default=None, help="show only this trial (default: every trial, "
                                                                 "with a trial selector)")

    gal = sub.add_parser("gallery", help="make every image of docs/gallery.md")
    gal.set_defaults(func=_cmd_gallery)
    gal.add_argument("--out", default="docs/img/gallery", type=_out_dir, metavar="DIR")
    gal.add_argument("--no-animations", action="store_true")

    st = sub.add_parser("states", help="net force and torque of a Boolean controller in every global sensing state")
    st.set_defaults(func=_cmd_states)
    st.add_argument("controller")
    st.add_argument("--size", nargs="+", type=_int(1, "integer size"), metavar="A")
    st.add_argument("--json", action="store_true")

    cal = sub.add_parser("calibrate", help="grid-search the centralized controller's gains")
    cal.set_defaults(func=_cmd_calibrate)
    cal.add_argument("what", choices=["centralized"])
    cal.add_argument("--trials", type=_int(1, hi=100_000), default=20, help="trials per calibration set and grid point (default 20)")
    cal.add_argument("--out", default="centralized.json", type=_out(".json"), help="gains file to write (default ./centralized.json)")

    syn = sub.add_parser("synthesize", help="search the line-gated controller space, verify and rank the survivors "
                                            "(docs/synthesis.md)")
    syn.set_defaults(func=_cmd_synthesize)
    syn.add_argument("--dim", type=int, choices=[2, 3], required=True)
    syn.add_argument("--lines", type=_int(0, hi=3), required=True, metavar="M",
                     help="number of power lines (2D: 0..2 by enumeration; 3D: 0..2 by enumeration, 3 by SAT)")
    syn.add_argument("--objective", choices=["worst-success", "median-time", "pump-seconds"], default="worst-success",
                     help="how survivors are ranked (default worst-success)")
    syn.add_argument("--budget", type=_positive, default=600.0, metavar="SECONDS",
                     help="stop ranking after this long (a rerun resumes; default 600)")
    syn.add_argument("--trials", type=_int(1, hi=10_000), default=20, help="trials per ranking setting (default 20)")
    syn.add_argument("--grid", choices=["quick", "full", "target"], default=None,
                     help="ranking grid: quick (4 drags, 3 distances, 3 resolutions; default), full (drag "
                          "1.2^1..1.2^27, six resolutions) or target (the paper's drag study k = 1..26 and distance "
                          "study: issue #15's measure)")
    syn.add_argument("--full-grid", action="store_true", help="the same as --grid full")
    syn.add_argument("--reversal", action="store_true",
                     help="also require the overshoot condition: the four near-target states turn straight back "
                          "to the target (docs/synthesis.md)")
    syn.add_argument("--diagonal", action="store_true",
                     help="3D: widen the space by rules pumping two rows at a corner and by two-axis turns "
                          "(docs/synthesis.md \"Diagonal turns\"; the SAT form)")
    syn.add_argument("--own-goal", action="store_true",
                     help="widen the space by pumps that read their module's own goal sensors: one motion per "
                          "far-field state (docs/synthesis.md \"Own goal sensors\"; the SAT form)")
    syn.add_argument("--max-path", type=_int(1, hi=27), default=None, metavar="K",
                     help="only controllers whose longest far-field path to the goal has at most K state changes "
                          "(the SAT form)")
    syn.add_argument("--confirm-trials", type=_int(0, hi=100_000), default=0, metavar="N",
                     help="rerun the ranked classes within two standard errors of the best (at most 50) on held-out "
                          "trials (seed 1, N per setting) where they lost a trial and at the grid's extremes, and name "
                          "the best by that (default 0: off)")
    syn.add_argument("--screen-trials", type=_int(1, hi=10_000), default=20, metavar="N",
                     help="trials per screening setting when there are too many classes to verify all (default 20)")
    syn.add_argument("--workers", type=_int(1, hi=256), default=None, metavar="N",
                     help="processes verifying and ranking side by side (default: the number of cores)")
    syn.add_argument("--out", required=True, type=_out_dir, metavar="DIR")

    sh = sub.add_parser("shapes", help="the shape library: list, show, render, and random polycubes")
    sh.set_defaults(func=_cmd_shapes)
    shsub = sh.add_subparsers(dest="action", parser_class=_Parser)
    shl = shsub.add_parser("list", help="one library shape per line: name, dim, modules, title")
    shl.add_argument("--dim", type=int, choices=[2, 3], default=None)
    shs = shsub.add_parser("show", help="a shape's geometry: convexity, occludable faces, hull deficiency")
    shs.add_argument("name", help="library name (NAME@K scales it) or shape file")
    shs.add_argument("--json", action="store_true")
    shr = shsub.add_parser("render", help="a picture of a shape (PNG or SVG)")
    shr.add_argument("name", help="library name (NAME@K scales it) or shape file")
    shr.add_argument("--out", required=True, type=_out(".png", ".svg", ".pdf"), metavar="FILE.png|.svg")
    shrand = shsub.add_parser("random", help="a random polycube grown by face attachment, written as JSON")
    from mhpsim.model.robot import MAX_MODULES
    shrand.add_argument("--modules", type=_int(1, hi=MAX_MODULES), required=True, metavar="N")
    shrand.add_argument("--seed", type=_int(0, "non-negative integer", 2**64 - 1), required=True, metavar="S")
    shrand.add_argument("--orthoconvex", action="store_true", help="keep every axis-parallel line in one segment")
    shrand.add_argument("--dim", type=int, choices=[2, 3], default=3)
    shrand.add_argument("--out", required=True, type=_out(".json"), metavar="FILE.json")

    c = sub.add_parser("controllers", help="list or show the registered controllers")
    c.set_defaults(func=_cmd_controllers)
    csub = c.add_subparsers(dest="action", parser_class=_Parser)
    csub.add_parser("list", help="list registered controllers")
    show = csub.add_parser("show", help="a controller's equations, lines and pump statistics")
    show.add_argument("name")
    return p


def _cmd_run(a) -> int:
    from mhpsim import controllers
    from mhpsim.model.params import Params
    from mhpsim.engine.trials import run_trials, summarise

    ctl = controllers.get(a.controller)
    robot = _robot(a, ctl.dim)
    if robot.dim != ctl.dim:
        what = f"--size {' '.join(map(str, a.size))}" if a.size else (f"--shape {a.shape}" if a.shape else "the robot")
        raise MhpsimError(f"{what} is {robot.dim}D but controller {ctl.name} is {ctl.dim}D")
    orientations = None
    if a.orientation:
        want = 4 if robot.dim == 3 else 1
        for o in a.orientation:
            if len(o) != want:
                raise MhpsimError(
                    f"argument --orientation: {','.join(f'{v:g}' for v in o)} has {len(o)} component(s); "
                    f"a {robot.dim}D robot needs {'W,X,Y,Z' if want == 4 else 'a heading in radians'}")
        orientations = [o if want == 4 else o[0] for o in a.orientation]
    params = Params(drag=a.drag, distance=a.distance, duration=a.duration, dt=a.dt,
                    actuation_noise=a.actuation_noise, sensor_noise=a.sensor_noise,
                    contact_noise=a.contact_noise, substeps=a.substeps, quasi_static=a.quasi_static,
                    goal_motion=_goal_motion(a.goal_motion), noise_model=a.noise_model,
                    noise_hold=_noise_hold(a))
    params.check_distance(robot)
    if params.sensor_noise > 0 and not ctl.uses_sensors:
        print(f"mhpsim: note: {ctl.name} has no sensors; --sensor-noise {params.sensor_noise:g} does not apply to it",
              file=sys.stderr)
    if a.record:
        # one engine run gives both the records and the trajectory (the same trials as without --record)
        from mhpsim.engine.recording import record, save
        if a.path != "engine":
            raise MhpsimError("--record needs --path engine (recordings come from the engine)")
        rec = record(robot, ctl, params, seed=a.seed, trials=a.trials, orientations=orientations,
                     stride=a.record_stride)
        save(a.record, rec)
        rows = json.loads(rec["meta"])["rows"]
        print(f"mhpsim: recorded {len(rows)} trial(s) to {a.record}", file=sys.stderr)
    elif sys.stderr.isatty() and orientations is None and a.trials * params.n_steps >= 5_000_000:
        # a long run on a terminal: progress per batch (the trials are the same in any batches)
        from tqdm import tqdm
        bs = a.batch_size or max(1, a.trials // 50)
        rows = []
        with tqdm(total=a.trials, unit="trial", file=sys.stderr, leave=False) as bar:
            for first in range(0, a.trials, bs):
                n = min(bs, a.trials - first)
                rows += run_trials(robot, ctl, params, trials=n, seed=a.seed, first_trial=first, path=a.path)
                bar.update(n)
    else:
        rows = run_trials(robot, ctl, params, trials=a.trials, seed=a.seed,
                          orientations=orientations, batch_size=a.batch_size, path=a.path)
    if a.json:
        for row in rows:
            print(json.dumps(row, allow_nan=False))
        return 0
    s = summarise(rows)
    lo, hi = s["success_ci95"]
    print(f"{ctl.name} on {robot.describe()}")
    print(f"c_d = {params.drag:g}, D = {params.distance:g} cm, T = {params.duration:g} s, dt = {params.dt:g} s, "
          f"noise: actuation {params.actuation_noise:g}, sensor {params.sensor_noise:g}"
          f"{'' if params.noise_model == 'replace' else ' (' + params.noise_model + ')'}; seed {a.seed}")
    print(f"success  {s['success']}/{s['trials']} = {100 * s['success_rate']:.1f}%  (95% Wilson CI {100 * lo:.1f}-{100 * hi:.1f}%)")
    print(f"reached  {s['reached']}/{s['trials']} = {100 * s['reached_rate']:.1f}%")
    mt = s["median_time_success"]
    print(f"median completion time (successful trials): {'-' if mt is None else f'{mt:.1f} s'}")
    gm = params.goal_motion
    if gm.kind == "waypoints":
        import numpy as np
        n = len(gm.waypoints)
        counts = [r["waypoints_reached"] for r in rows]
        print(f"goal: {n} waypoints; reached in order with face 1: median {float(np.median(counts)):g}, "
              f"all {n} in {sum(c == n for c in counts)}/{len(rows)} trials")
    elif not gm.is_static:
        print(f"goal motion: {gm.spec}")
    return 0


def _noise_hold(a) -> float:
    if a.noise_hold is None:
        if a.noise_model == "burst":
            raise MhpsimError("argument --noise-hold: the burst model needs a hold time in seconds")
        return 0.0
    if a.noise_model != "burst":
        raise MhpsimError(f"argument --noise-hold: applies to --noise-model burst only, not {a.noise_model}")
    return a.noise_hold


def _goal_motion(text: str):
    from mhpsim.model.goal import parse
    try:
        return parse(text)
    except MhpsimError as e:
        raise MhpsimError(f"argument --goal-motion: {e}") from None


def _cmd_robot(a) -> int:
    import numpy as np

    from mhpsim.physics.dynamics import auto_substeps, stiffness
    from mhpsim.model.params import Params
    robot = _robot(a, 3 if not a.size else len(a.size))
    p = Params(drag=a.drag, dt=a.dt)
    print(robot.describe())
    print(f"extent {' x '.join(str(int(v)) for v in robot.extent[:robot.dim])} modules, "
          f"{'box (convex)' if robot.is_box else 'non-box shape'}, bounding radius {robot.bounding_radius:.4g} cm")
    np.set_printoptions(precision=6, suppress=True)
    print(f"inertia about the centre of mass (g cm^2):\n{robot.inertia}")
    print(f"pump thrust f_p = {p.thrust(robot):.6g} dyn per face")
    vt = "inf" if p.drag == 0 else f"{1 / np.sqrt(p.drag):.6g}"
    print(f"terminal speed with one full face layer: 1/sqrt(c_d) = {vt} cm/s")
    print(f"step stiffness dt*k at c_d = {p.drag:g}, dt = {p.dt:g}: {stiffness(robot, p):.4f} "
          f"-> {auto_substeps(robot, p)} sub-step(s) per control step")
    return 0


def _cmd_analyze(a) -> int:
    from mhpsim import controllers
    from mhpsim.analysis.graph import draw, sensing_graph, to_dot
    from mhpsim.model.robot import box
    from mhpsim.model.params import Params

    ctl = controllers.get(a.controller)
    if a.shape is not None:
        return _analyze_shape(a, ctl)
    for opt in ("distance", "duration", "pictures"):
        if getattr(a, opt) is not None:
            raise MhpsimError(f"argument --{opt}: only with --shape")
    size = _box_size(a.size, ctl)
    if sys.stderr.isatty():
        print(f"mhpsim: sampling {a.samples} goal positions per sensing state and following each (about half a minute)",
              file=sys.stderr, flush=True)
    g = sensing_graph(ctl, box(size), Params(drag=a.drag), samples=a.samples, seed=a.seed)
    if a.dot:
        _write(a.dot, to_dot(g))
    if a.png:
        from mhpsim.fileio import atomic_output
        with atomic_output(a.png) as tmp:
            draw(g, tmp)
    if a.json:
        print(json.dumps(g.as_dict()))
    else:
        print(g.summary())
    return 0


def _cmd_synthesize(a) -> int:
    from mhpsim.controllers.synthesis import MAX_LINES, run_synthesis
    if a.lines > MAX_LINES[a.dim]:
        raise MhpsimError(f"argument --lines: {a.lines} lines in {a.dim}D is above the supported maximum "
                          f"({MAX_LINES[a.dim]})")
    log = (lambda m: print(f"mhpsim: {m}", file=sys.stderr, flush=True)) if sys.stderr.isatty() else None
    import os
    if a.full_grid and a.grid not in (None, "full"):
        raise MhpsimError(f"argument --full-grid: conflicts with --grid {a.grid}")
    s = run_synthesis(a.dim, a.lines, a.out, a.objective, a.budget, a.trials, "full" if a.full_grid else (a.grid or "quick"),
                      log=log, workers=a.workers or os.cpu_count() or 1, reversal=a.reversal,
                      screen_trials=a.screen_trials, diagonal=a.diagonal, max_path=a.max_path,
                      confirm_trials=a.confirm_trials, own_goal=a.own_goal)
    c = s["counts"]
    if c["method"] == "sat":
        print(f"{a.dim}D, {a.lines} line(s), SAT: {c['valid_motion_level_found']:,} valid controllers (ordered lines) "
              f"found{', all of them' if c['complete'] else ' (not all: budget)'}, in {s['classes']} symmetry classes")
    else:
        print(f"{a.dim}D, {a.lines} line(s): {c['line_sets']} line sets, {c['motion_level']:,} motion assignments, "
              f"{c['valid_motion_level']} valid ({c['valid_pump_level']:,} at the pump level) in {s['classes']} "
              "symmetry classes")
    if s["screened"] is not None:
        print(f"screened {s['screened']} of {s['classes']} classes on the grid's extremes (screen.csv)"
              + ("" if s["unranked_worst_success_at_most"] is None else
                 f"; no screened class left unranked can have a worst-case success above "
                 f"{s['unranked_worst_success_at_most']:.2f}"))
    left = len(s["not_ranked"]) + len(s["not_verified"]) + (s["not_screened"] or 0)
    print(f"verified {s['verified']}, refuted {len(s['refuted'])}, ranked {s['ranked']}"
          + (f" ({left} left for a rerun: budget)" if left else ""))
    print(f"rediscovered: {', '.join(s['rediscovered']) or 'none of the registered controllers'}")
    if s["best"]:
        print(f"best by {a.objective}: {s['best']}; Pareto front: {', '.join(s['pareto'])}")
    if s["best_confirmed"]:
        print(f"best on held-out trials ({a.confirm_trials} per setting, seed 1): {s['best_confirmed']}, worst case "
              f"{s['confirmed'][s['best_confirmed']]:.3f}")
    print(f"results in {a.out} ({s['seconds']} s)")
    return 0


def _analyze_shape(a, ctl) -> int:
    from mhpsim.analysis.shapegraph import MAX_STARTS, shape_graph, trap_pictures
    from mhpsim.studies.catalog import shape_distance_duration
    from mhpsim.model.params import Params
    if a.size:
        raise MhpsimError("give either --size or --shape, not both")
    if a.dot or a.png:
        raise MhpsimError(f"argument {'--dot' if a.dot else '--png'}: the box graph's picture; with --shape use --pictures DIR")
    if a.samples > MAX_STARTS:
        raise MhpsimError(f"argument --samples: at most {MAX_STARTS:,} start directions with --shape, got {a.samples}")
    if not 0.01 <= a.resolution <= 10:
        raise MhpsimError(f"argument --resolution: must be 0.01..10 module sizes, got {a.resolution!r}")
    robot = _robot(a, ctl.dim)
    if robot.dim != ctl.dim:
        raise MhpsimError(f"argument --shape: {a.shape!r} is {robot.dim}D but controller {ctl.name} is {ctl.dim}D")
    d, t = shape_distance_duration(robot)
    # the study's T is for c_d = 20; speeds scale as 1/sqrt(c_d), so the default T as sqrt(c_d / 20)
    params = Params(drag=a.drag, distance=a.distance or d,
                    duration=a.duration or round(t * max(1.0, (a.drag / 20.0) ** 0.5), 1))
    if sys.stderr.isatty():
        print(f"mhpsim: following the goal from {a.samples} start directions on {robot.name} "
              f"({robot.n_modules} modules; about a minute per 100 starts for 200 modules)", file=sys.stderr, flush=True)
    g = shape_graph(ctl, robot, params, starts=a.samples, resolution=a.resolution, seed=a.seed)
    if a.pictures:
        trap_pictures(g, ctl, robot, params, a.pictures)
    if a.json:
        print(json.dumps(g.as_dict()))
    else:
        print(g.summary())
    return 0


def _box_size(size, ctl) -> list:
    """The --size of an analysis command: default 10^dim, and of the controller's dimension."""
    size = size or ([10, 10, 10] if ctl.dim == 3 else [10, 10])
    if len(size) != ctl.dim:
        raise MhpsimError(f"argument --size: {' '.join(map(str, size))} is {len(size)}D but controller {ctl.name} is {ctl.dim}D")
    return size


def _write(path, text):
    from mhpsim.fileio import atomic_output
    with atomic_output(path) as tmp:
        tmp.write_text(text)


def _study_arg(name: str, trials):
    from pathlib import Path
    from mhpsim.studies.runner import builtin, load_toml
    if name.endswith(".toml") or Path(name).is_file():
        st = load_toml(name)
        return st.with_(trials=trials) if trials else st
    return builtin(name, trials=trials or 100)


def _cmd_study(a) -> int:
    from mhpsim.studies.runner import run_study, study_of, load_results
    from mhpsim.studies.figures import plot_study
    from mhpsim.studies.catalog import STUDIES
    if a.action == "run":
        st = _study_arg(a.study, a.trials)
        df = run_study(st, a.out, workers=a.workers, scheduler=a.scheduler, dask_local=a.dask_local, quiet=a.quiet)
        plot_study(df, st, a.out)
        _extra_figures(df, st, a.out)
        _print_summary(df)
        return 0
    if a.action == "plot":
        df, st = load_results(a.dir), study_of(a.dir)
        paths = plot_study(df, st, a.dir) + _extra_figures(df, st, a.dir)
        print("\n".join(str(p) for p in paths))
        return 0
    from mhpsim.studies.runner import builtin
    for name in STUDIES:
        st = builtin(name)
        print(f"{name:16s} {len(st.settings):3d} settings x {len(st.controllers)} controllers x {st.trials} trials  {st.title}")
    return 0


def _extra_figures(df, st, out) -> list:
    """Figures a study has beyond the standard one (moving goals: success against goal speed;
    shapes: success per shape with thumbnails)."""
    if "shape" in df.columns and df["shape"].notna().any():
        from mhpsim.studies.figures import plot_shapes
        return [plot_shapes(df, st, out)]
    if "goal_speed_vinf" in df.columns and df["goal_motion"].astype(str).str.startswith("linear").any():
        from mhpsim.studies.figures import plot_goal_speed
        return [plot_goal_speed(df, st, out)]
    return []


def _print_summary(df, csv=None):
    from mhpsim.studies.figures import summary_table
    summ = summary_table(df)
    print(f"{'setting':28s} {'controller':14s} {'success':>9s} {'95% CI':>13s} {'reached':>8s} {'median t (s)':>12s}")
    for r in summ.itertuples():
        mt = "-" if r.median_time != r.median_time else f"{r.median_time:.1f}"
        print(f"{r.label[:28]:28s} {r.controller:14s} {r.success:4d}/{r.trials:<4d} {100 * r.ci_low:5.1f}-{100 * r.ci_high:5.1f}% "
              f"{r.reached:8d} {mt:>12s}")
    if csv:
        from mhpsim.fileio import atomic_output
        with atomic_output(csv) as tmp:
            summ.to_csv(tmp, index=False)


def _cmd_results(a) -> int:
    from pathlib import Path
    from mhpsim.studies.runner import load_results
    if a.action is None:
        raise MhpsimError("results needs an action: mhpsim results summary DIR")
    if not (Path(a.dir) / "manifest.json").exists():
        raise MhpsimError(f"{a.dir!r} is not a run directory (no manifest.json)")
    _print_summary(load_results(a.dir), a.csv)
    return 0


def _cmd_reproduce(a) -> int:
    from mhpsim.studies.report import reproduce
    path = reproduce(a.out, quick=a.quick, trials=a.trials, workers=a.workers, scheduler=a.scheduler,
                     dask_local=a.dask_local, quiet=a.quiet, only=a.studies)
    print(f"report: {path} (and {path.with_suffix('.html')})")
    return 0


def _cmd_report(a) -> int:
    from mhpsim.studies.report import regrade
    path = regrade(a.dir, quick=a.quick)
    print(f"report: {path} (and {path.with_suffix('.html')})")
    return 0


def _load_recording(path):
    from mhpsim.engine.recording import load
    from mhpsim.viz.viewer import _robot_of
    rec = load(path)
    return rec, _robot_of(rec)


def _cmd_gallery(a) -> int:
    from mhpsim.viz.gallery import make
    for p in make(a.out, animate_too=not a.no_animations):
        print(p)
    return 0


def _cmd_view(a) -> int:
    from mhpsim.viz.viewer import write
    rec, robot = _load_recording(a.recording)
    write(a.out, rec, robot, a.trial)
    print(a.out)
    return 0


def _cmd_animate(a) -> int:
    from mhpsim.viz.pictures import animate
    rec, robot = _load_recording(a.recording)
    print(animate(rec, robot, a.trial, a.out, fps=a.fps, seconds=a.seconds))
    return 0


def _cmd_render(a) -> int:
    import numpy as np
    from mhpsim import controllers
    from mhpsim.viz.pictures import render_recording, snapshot
    if a.recording and a.recording_file and a.recording != a.recording_file:
        raise MhpsimError("give the recording once: FILE.npz or --recording FILE.npz")
    recording = a.recording or a.recording_file
    if recording is not None:
        rec, robot = _load_recording(recording)
        render_recording(rec, robot, a.trial, a.time, a.out)
        print(a.out)
        return 0
    from mhpsim.model.params import Params
    from mhpsim.engine.probe import control_at
    from mhpsim.engine.trials import check_orientations
    ctl = controllers.get(a.controller)
    robot = _robot(a, ctl.dim)
    if robot.dim != ctl.dim:
        raise MhpsimError(f"the robot is {robot.dim}D but controller {ctl.name} is {ctl.dim}D")
    if a.orientation is not None and len(a.orientation) != (4 if robot.dim == 3 else 1):
        raise MhpsimError(f"argument --orientation: a {robot.dim}D robot needs "
                          f"{'W,X,Y,Z' if robot.dim == 3 else 'a heading in radians'}, got "
                          f"{','.join(f'{v:g}' for v in a.orientation)}")
    o = a.orientation or ([1.0, 0.0, 0.0, 0.0] if robot.dim == 3 else [0.0])
    q = check_orientations(robot, [o if robot.dim == 3 else o[0]])[0]
    dist = a.distance or 3.0 * robot.bounding_radius
    params = Params(distance=dist)
    goal = np.array([params.distance, 0.0, 0.0])
    from mhpsim.model import rotation as rot
    g = rot.apply_t(rot.matrix(q[None]), goal[None])
    info = control_at(robot, ctl, g, params)
    lines = "".join("1" if b else "0" for b in info.lines[0]) or "-"
    snapshot(robot, np.zeros(3), q, goal, info.pumps[0], info.d[0],
             title=f"{ctl.name} on {robot.name}, lines {lines}", out=a.out)
    print(a.out)
    return 0


def _cmd_states(a) -> int:
    from mhpsim import controllers
    from mhpsim.analysis.graph import classify
    from mhpsim.model.robot import box
    from mhpsim.model.params import Params
    from mhpsim.analysis.states import faces_of, patterns, representative_goal, wrench_at
    import numpy as np

    ctl = controllers.get(a.controller)
    if ctl.kind != "boolean":
        raise MhpsimError(f"controller {ctl.name} is not a Boolean controller")
    size = _box_size(a.size, ctl)
    robot = box(size)
    pats = patterns(robot.dim)
    goals = np.stack([representative_goal(robot, tuple(p) + (0,) * (3 - robot.dim)) for p in pats])
    p = Params()
    w, pumps, lines = wrench_at(robot, ctl, goals, p)
    fp = p.thrust(robot)
    rows = []
    for i, pt in enumerate(pats):
        f, t = w[i, :3] / fp, w[i, 3:] / fp
        rows.append({"id": i + 1, "pattern": list(pt), "faces": list(faces_of(pt)),
                     "lines": [bool(x) for x in lines[i]], "pumps_on": int(pumps[i].sum()),
                     "force_fp": [round(float(x), 9) + 0.0 for x in f], "torque_fp_cm": [round(float(x), 9) + 0.0 for x in t],
                     "action": classify(w[i, :3], w[i, 3:], fp * robot.n_modules)})
    if a.json:
        print(json.dumps({"controller": ctl.name, "size": size, "unit_force": "f_p", "unit_torque": "f_p cm", "states": rows}))
        return 0
    print(f"{ctl.name} on a {'x'.join(map(str, size))} box (s = 1 cm): pump wrench in each global sensing state, "
          f"force in units of f_p, torque in f_p cm (body frame)")
    print(f"| state | faces seeing the goal | lines {' '.join(ctl.line_names)} | pumps on | force (F1, F2, F3) | torque (T1, T2, T3) | action |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        fmt = lambda v: "(" + ", ".join(f"{x:g}" for x in v) + ")"
        print(f"| {r['id']} | {'+'.join(map(str, r['faces']))} | {''.join('1' if b else '0' for b in r['lines']) or '-'} | "
              f"{r['pumps_on']} | {fmt(r['force_fp'])} | {fmt(r['torque_fp_cm'])} | {r['action']} |")
    return 0


def _cmd_calibrate(a) -> int:
    from mhpsim.controllers.calibration import calibrate
    result = calibrate(trials=a.trials, progress=lambda m: print(m, file=sys.stderr, flush=True))
    _write(a.out, json.dumps(result, indent=1) + "\n")
    g, sc = result["gains"], result["score"]
    print(f"best gains: lam = {g['lam']:g}, tau_t = {g['tau_t']:g} s, tau_r = {g['tau_r']:g} s "
          f"({sc['success']}/{sc['of']} successful, mean time {sc['mean_time']:.1f} s); written to {a.out}")
    return 0


def _cmd_compile(a) -> int:
    import os
    from mhpsim.engine.warm import compile_all
    times = compile_all(a.jobs or os.cpu_count() or 1, modes=a.mode)
    print(f"compiled or loaded {len(times)} kernel modes")
    return 0


def _cmd_shapes(a) -> int:
    from mhpsim.analysis.geometry import describe
    from mhpsim.model import library
    if a.action in (None, "list"):
        for name in library.names(getattr(a, "dim", None)):
            e = library.entry(name)
            print(f"{name:16s} {e['dim']}D {len(e['cells']):6d} modules  {e['title']}")
        return 0
    if a.action == "random":
        from mhpsim.fileio import atomic_output
        from mhpsim.model.polycube import random_polycube
        r = random_polycube(a.modules, a.seed, dim=a.dim, orthoconvex=a.orthoconvex)
        data = {"name": r.name, "dim": r.dim, "cells": r.cells[:, :r.dim].tolist(),
                "generator": {"modules": a.modules, "seed": a.seed, "orthoconvex": a.orthoconvex, "dim": a.dim}}
        with atomic_output(a.out) as tmp:
            tmp.write_text(json.dumps(data, separators=(",", ":")) + "\n")
        print(a.out)
        return 0
    robot = library.resolve(a.name)
    if a.action == "show":
        d = describe(robot)
        if a.json:
            print(json.dumps(d))
            return 0
        print(f"{d['name']}: {d['dim']}D, {d['modules']} modules, extent {' x '.join(map(str, d['extent']))}")
        print(f"convex: {'yes' if d['convex'] else 'no'}; orthogonally convex: {'yes' if d['orthoconvex'] else 'no'}")
        print(f"occludable outer faces: {d['occludable_faces']} of {d['outer_faces']}")
        print(f"convex hull: {d['hull_volume']:g} module volumes; hull deficiency 1 - V/V_hull = {d['hull_deficiency']:.3f}")
        return 0
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mhpsim.fileio import atomic_output
    from mhpsim.viz.files import save_figure
    from mhpsim.viz.pictures import shape_picture
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d") if robot.dim == 3 else fig.add_subplot()
    shape_picture(robot, ax, title=f"{robot.name}: {robot.n_modules} modules")
    fig.tight_layout()
    try:
        with atomic_output(a.out) as tmp:
            save_figure(fig, tmp, 110, a.out.rsplit(".", 1)[-1])
    finally:
        plt.close(fig)
    print(a.out)
    return 0


def _cmd_controllers(a) -> int:
    from mhpsim import controllers
    if a.action == "show":
        print(controllers.get(a.name).describe())
        return 0
    for name in controllers.all_names() + controllers.beyond_names():
        ctl = controllers.get(name)
        if ctl.kind == "boolean":
            st = f", {ctl.num_state} state bits" if ctl.has_state else ""
            print(f"{name:14s} {ctl.dim}D  {ctl.num_lines} line(s){st}  {ctl.meta.get('title', '')}  "
                  f"[{ctl.meta.get('equations', '')}]")
        else:
            print(f"{name:14s} {ctl.dim}D  centralized baseline (pseudo-inverse allocation, PD laws; no sensors)")
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    try:
        a = parser.parse_args(argv)
        if getattr(a, "func", None) is not None:
            return a.func(a)
        parser.print_help()
        return 0
    except MhpsimError as e:
        print(f"mhpsim: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mhpsim: interrupted (a study run resumes where it stopped when run again)", file=sys.stderr)
        return 130
    except BrokenPipeError:                     # e.g. `mhpsim ... | head`
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as e:
        where = f" {e.filename!r}" if getattr(e, "filename", None) else ""
        print(f"mhpsim: error: cannot use{where}: {e.strerror or e}", file=sys.stderr)
        return 2


def entry() -> None:
    """The ``mhpsim`` command (console script and ``python -m mhpsim``): :func:`main`, then a quick
    exit: the study runner's worker pool stopped and the collector frozen, so that the interpreter's
    teardown does not walk every object of Numba, Matplotlib and pandas (0.3-0.5 s a process)."""
    status = main()
    runner = sys.modules.get("mhpsim.studies.runner")
    if runner is not None:
        runner.close_pools()
    import gc
    gc.disable()
    gc.freeze()
    sys.exit(status)


if __name__ == "__main__":
    entry()
