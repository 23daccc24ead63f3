"""The ``mhpsim`` command: a thin layer over the library.

Every user error ends with one line on stderr naming the bad value, and exit status 2.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from . import __version__
from .errors import MhpsimError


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


def _int(lo: int, what: str = "integer"):
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an {what}, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {text!r}")
        return v
    return conv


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


def _robot_options(p):
    p.add_argument("--size", nargs="+", type=_int(1, "integer size"), metavar="A",
                   help="box size A1 A2 (2D) or A1 A2 A3 (3D); default 10 10 10 (10 10 for 2D controllers)")
    p.add_argument("--shape", help="robot shape file (.json or text, see docs/model.md) instead of --size")
    p.add_argument("--module-size", type=_positive, default=1.0, metavar="S", help="module side in cm (default 1)")


def _robot(a, dim: int):
    from .lattice import box, load_shape
    if a.shape and a.size:
        raise MhpsimError("give either --size or --shape, not both")
    if a.shape:
        return load_shape(a.shape, module_size=a.module_size)
    size = a.size or ([10, 10, 10] if dim == 3 else [10, 10])
    if len(size) not in (2, 3):
        raise MhpsimError(f"argument --size: needs 2 (2D) or 3 (3D) integers, got {len(size)}: {' '.join(map(str, size))}")
    return box(size, module_size=a.module_size)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mhpsim", description="Decentralized pose control of modular hydraulic-propulsion robots.")
    p.add_argument("--version", action="version", version=f"mhpsim {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    r = sub.add_parser("run", help="run trials and print a summary (or JSON lines)")
    r.add_argument("--controller", default="3d-2sp", help="registered name or path to a .ctl file (default 3d-2sp)")
    _robot_options(r)
    r.add_argument("--drag", type=_nonneg, default=20.0, metavar="CD", help="drag coefficient c_d (default 20)")
    r.add_argument("--distance", type=_positive, default=85.5, metavar="D", help="initial goal distance in cm (default 85.5)")
    r.add_argument("--duration", type=_positive, default=1200.0, metavar="T", help="time limit in s (default 1200)")
    r.add_argument("--dt", type=_positive, default=0.1, help="control period in s (default 0.1)")
    r.add_argument("--trials", type=_int(1), default=10, metavar="N", help="number of trials (default 10)")
    r.add_argument("--seed", type=_int(0, "non-negative integer"), default=0, metavar="S", help="base seed (default 0)")
    r.add_argument("--actuation-noise", type=_probability, default=0.0, metavar="P")
    r.add_argument("--sensor-noise", type=_probability, default=0.0, metavar="P")
    r.add_argument("--contact-noise", action="store_true", help="apply --sensor-noise to contact sensors too")
    r.add_argument("--orientation", action="append", type=_orientation, metavar="W,X,Y,Z",
                   help="initial orientation (repeatable; one trial each); 2D: heading in radians. Use --orientation=... for negative values")
    r.add_argument("--substeps", type=_int(0), default=0, help="physics sub-steps per control step (0: automatic)")
    r.add_argument("--batch-size", type=_int(1), default=None, help="trials per batch (results do not depend on it)")
    r.add_argument("--quasi-static", action="store_true",
                   help="move at the terminal velocity of the current wrench (the paper's proof assumption)")
    r.add_argument("--path", choices=["auto", "reference", "aggregated"], default="auto",
                   help="evaluation path (default auto: aggregated for noise-free box robots)")
    r.add_argument("--json", action="store_true", help="print one JSON object per trial per line")

    info = sub.add_parser("robot", help="describe a robot: mass, inertia, faces, terminal speed, step stability")
    _robot_options(info)
    info.add_argument("--drag", type=_nonneg, default=20.0, metavar="CD", help="drag coefficient c_d (default 20)")
    info.add_argument("--dt", type=_positive, default=0.1, help="control period in s (default 0.1)")

    an = sub.add_parser("analyze", help="global sensing-state graph of a Boolean controller on a box robot")
    an.add_argument("controller", help="registered name or path to a .ctl file")
    an.add_argument("--size", nargs="+", type=_int(1, "integer size"), metavar="A",
                    help="box size (default 10 10 10, or 10 10 for 2D controllers)")
    an.add_argument("--drag", type=_positive, default=20.0, metavar="CD", help="drag coefficient c_d (default 20)")
    an.add_argument("--samples", type=_int(1), default=300, help="sampled goal positions per state (default 300)")
    an.add_argument("--seed", type=_int(0, "non-negative integer"), default=0)
    an.add_argument("--json", action="store_true", help="print the graph as JSON")
    an.add_argument("--dot", metavar="FILE", help="write the graph in Graphviz DOT format")
    an.add_argument("--png", metavar="FILE", help="draw the graph (Fig. 3 style) to a PNG file")

    c = sub.add_parser("controllers", help="list or show the registered controllers")
    csub = c.add_subparsers(dest="action", parser_class=_Parser)
    csub.add_parser("list", help="list registered controllers")
    show = csub.add_parser("show", help="a controller's equations, lines and pump statistics")
    show.add_argument("name")
    return p


def _cmd_run(a) -> int:
    from . import controllers
    from .params import Params
    from .trials import run_trials, summarise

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
                    contact_noise=a.contact_noise, substeps=a.substeps, quasi_static=a.quasi_static)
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
          f"noise: actuation {params.actuation_noise:g}, sensor {params.sensor_noise:g}; seed {a.seed}")
    print(f"success  {s['success']}/{s['trials']} = {100 * s['success_rate']:.1f}%  (95% Wilson CI {100 * lo:.1f}-{100 * hi:.1f}%)")
    print(f"reached  {s['reached']}/{s['trials']} = {100 * s['reached_rate']:.1f}%")
    mt = s["median_time_success"]
    print(f"median completion time (successful trials): {'-' if mt is None else f'{mt:.1f} s'}")
    return 0


def _cmd_robot(a) -> int:
    import numpy as np

    from .dynamics import auto_substeps, stiffness
    from .params import Params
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
    from . import controllers
    from .analysis import draw, sensing_graph, to_dot
    from .lattice import box
    from .params import Params

    ctl = controllers.get(a.controller)
    size = a.size or ([10, 10, 10] if ctl.dim == 3 else [10, 10])
    if len(size) != ctl.dim:
        raise MhpsimError(f"argument --size: {' '.join(map(str, size))} is {len(size)}D but controller {ctl.name} is {ctl.dim}D")
    g = sensing_graph(ctl, box(size), Params(drag=a.drag), samples=a.samples, seed=a.seed)
    if a.dot:
        _write(a.dot, to_dot(g))
    if a.png:
        try:
            draw(g, a.png)
        except OSError as e:
            raise MhpsimError(f"cannot write {a.png!r}: {e.strerror}") from None
    if a.json:
        print(json.dumps(g.as_dict()))
    else:
        print(g.summary())
    return 0


def _write(path, text):
    try:
        with open(path, "w") as fh:
            fh.write(text)
    except OSError as e:
        raise MhpsimError(f"cannot write {path!r}: {e.strerror}") from None


def _cmd_controllers(a) -> int:
    from . import controllers
    if a.action == "show":
        print(controllers.get(a.name).describe())
        return 0
    for name in controllers.names():
        ctl = controllers.get(name)
        print(f"{name:12s} {ctl.dim}D  {ctl.num_lines} line(s)  {ctl.meta.get('title', '')}  [{ctl.meta.get('equations', '')}]")
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    try:
        a = parser.parse_args(argv)
        if a.command == "run":
            return _cmd_run(a)
        if a.command == "analyze":
            return _cmd_analyze(a)
        if a.command == "robot":
            return _cmd_robot(a)
        if a.command == "controllers":
            return _cmd_controllers(a)
        parser.print_help()
        return 0
    except MhpsimError as e:
        print(f"mhpsim: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mhpsim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
