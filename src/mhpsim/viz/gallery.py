"""The picture gallery: ``mhpsim gallery --out docs/img/gallery`` makes every image of
docs/gallery.md (paper Figs. 1-3 in our style, and one animation per 3D controller
from the same start)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from mhpsim import controllers
from mhpsim.model.robot import box
from mhpsim.model.params import Params
from mhpsim.engine.recording import record
from mhpsim.analysis.states import faces_of, patterns, representative_goal
from mhpsim.engine.probe import control_at
from mhpsim.viz.pictures import animate, snapshot


def _pose_readings(robot, ctl, goal_body):
    """Pumps, readings and lines with the robot at the origin (identity pose)."""
    c = control_at(robot, ctl, goal_body[None])
    return c.pumps[0], c.d[0], c.lines[0]


def _save(fig, path: Path, dpi: int) -> Path:
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def fig1(out: Path) -> Path:
    """2D-0SP in its eight global sensing states (paper Fig. 1)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    robot, ctl = box((6, 4)), controllers.get("2d-0sp")
    fig, axes = plt.subplots(2, 4, figsize=(16, 8))
    for ax, pat in zip(axes.ravel(), patterns(2)):
        g = representative_goal(robot, tuple(pat) + (0,), margin=3.0)
        pumps, d, _ = _pose_readings(robot, ctl, g)
        snapshot(robot, np.zeros(3), [1, 0, 0, 0], g, pumps, d,
                 title=f"goal seen by face(s) {'+'.join(map(str, faces_of(pat)))}", ax=ax)
    fig.suptitle("2D-0SP: the eight global scenarios (blue: pumping faces, yellow: faces that see the goal)")
    return _save(fig, out / "fig1-2d-0sp-scenarios.png", 90)


def fig2(out: Path) -> Path:
    """2D-1SP translating (only face 1 sees the goal) and rotating (paper Fig. 2)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    robot, ctl = box((6, 4)), controllers.get("2d-1sp")
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.5))
    for ax, pat, what in zip(axes, [(-1, 0), (1, 1)], ["translating (b1 = 0)", "rotating counter-clockwise (b1 = 1)"]):
        g = representative_goal(robot, pat + (0,), margin=3.0)
        pumps, d, lines = _pose_readings(robot, ctl, g)
        snapshot(robot, np.zeros(3), [1, 0, 0, 0], g, pumps, d, title=f"2D-1SP {what}", ax=ax)
    return _save(fig, out / "fig2-2d-1sp-translate-rotate.png", 90)


START = [0.2, 0.6, -0.3, 0.7]          # one start orientation for the sequences and the animations


def fig3(out: Path) -> Path:
    """3D-2SP moving through its global sensing states (paper Fig. 3 c-f)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    robot, ctl = box((10, 10, 10)), controllers.get("3d-2sp")
    p = Params(distance=25.5, duration=300.0)
    rec = record(robot, ctl, p, seed=0, orientations=[START], stride=1)
    steps = np.nonzero(rec["valid"][0])[0]
    lines = [tuple(rec["lines"][0, j].tolist()) for j in steps]
    changes = [steps[0]] + [steps[i] for i in range(1, len(steps)) if lines[i] != lines[i - 1]]
    changes = (changes + [steps[-1]])[:4]
    fig = plt.figure(figsize=(16, 4.6))
    for i, j in enumerate(changes):
        ax = fig.add_subplot(1, len(changes), i + 1, projection="3d")
        ln = "".join("1" if b else "0" for b in rec["lines"][0, j])
        snapshot(robot, rec["pos"][0, j], rec["quat"][0, j], [p.distance, 0.0, 0.0], rec["pumps"][0, j],
                 rec["d"][0, j], title=f"t = {rec['t'][j]:.1f} s, lines {ln}", ax=ax)
    fig.suptitle("3D-2SP from one start: the states it passes through (a snapshot at each change of the power lines)")
    return _save(fig, out / "fig3-3d-2sp-sequence.png", 80)


def animations(out: Path, seconds: float = 8.0, fps: int = 8) -> list[Path]:
    import json
    robot = box((10, 10, 10))
    paths = []
    for name in ("3d-0sp", "3d-2sp", "3d-5sp", "centralized"):
        p = Params(distance=25.5, duration=300.0)
        rec = record(robot, controllers.get(name), p, seed=0, orientations=[START], stride=2)
        rec["meta"] = json.loads(rec["meta"])
        paths.append(animate(rec, robot, 0, out / f"anim-{name}.gif", fps=fps, seconds=seconds))
    return paths


def moving_goal_animation(out: Path, seconds: float = 8.0, fps: int = 8) -> Path:
    """3D-5SP chasing a goal that moves sideways at 0.3 v_inf (docs/moving-goals.md)."""
    import json
    robot = box((10, 10, 10))
    v = 0.3 / 20.0 ** 0.5
    p = Params(distance=25.5, duration=600.0, goal_motion=f"linear:{v!r}:0,1,0.5")
    rec = record(robot, controllers.get("3d-5sp"), p, seed=0, orientations=[START], stride=2)
    rec["meta"] = json.loads(rec["meta"])
    return animate(rec, robot, 0, out / "anim-3d-5sp-moving-goal.gif", fps=fps, seconds=seconds)


def make(out, animate_too: bool = True) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [fig1(out), fig2(out), fig3(out)]
    if animate_too:
        paths += animations(out) + [moving_goal_animation(out)]
    return paths
