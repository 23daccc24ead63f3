"""``mhpsim view``: one self-contained HTML page that replays recorded trials in 3D with
WebGL, through three.js vendored inside the package (``viz/vendor``: r170, MIT licence
beside it, updated only by ``scripts/vendor_three.py``; never fetched at run time).

What the page carries, once: the robot's outer faces as integers (cell, direction; the
page builds the geometry), and a dictionary of the distinct pump/sensor patterns met.
Per recorded step: time, position, orientation, goal position, the pattern's index and
the line states, as base64 typed arrays.  So the file grows with frames x trials (plus
the distinct patterns), not with modules x frames.

The page: lit robot (outer faces, pumping blue, sees the goal yellow, other grey; face 1
outlined green), the goal as a sphere with its path when it moves, the robot's path, the
centre-to-goal line, a ground grid with its spacing, world axes, a legend, orbit (drag),
pan (right drag or shift-drag), zoom (wheel), follow-the-robot, play/pause/scrub/speed,
a trial selector, and an overlay with the clock, controller, line states and outcome.
It fills the window and resizes.  It reports its state for tests in
``document.body.dataset`` (``status`` ok/blank, ``errors``, ``painted``, ``fps``,
``frame``, ``trial``, ``robotScreen``) and ``window.mhpsimViewer``.
"""
from __future__ import annotations

import base64
import html
import json
from importlib import resources

import numpy as np

from mhpsim.errors import MhpsimError
from mhpsim.model.robot import Robot

#: most frames per trial in one page (longer trials show every k-th recorded step; the page says so)
MAX_FRAMES_PER_TRIAL = 5000


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode()


def three_js() -> str:
    """The vendored three.js build (a classic script defining ``THREE``)."""
    return resources.files("mhpsim.viz").joinpath("vendor", "three.min.js").read_text()


def three_version() -> str:
    return json.loads(resources.files("mhpsim.viz").joinpath("vendor", "provenance.json").read_text())["version"]


def _outcome(rec: dict, trial: int) -> str:
    rows = rec["meta"].get("rows") if isinstance(rec.get("meta"), dict) else None
    if isinstance(rows, list) and trial < len(rows) and isinstance(rows[trial], dict):
        r = rows[trial]
        if r.get("success"):
            return f"success at {r.get('time', 0):.1f} s"
        if r.get("reached"):
            return f"touched by face {'+'.join(str(f) for f in r.get('contact_faces', []))} (failure)"
        return "time limit (failure)"
    return ""


def page_data(rec: dict, robot: Robot, trials=None, max_frames: int = MAX_FRAMES_PER_TRIAL) -> dict:
    """The page's data (a JSON-able dict) for the given trials (default: all) of a recording."""
    valid = rec["valid"]
    n = len(valid)
    trials = list(range(n)) if trials is None else [int(t) for t in trials]
    for t in trials:
        if not 0 <= t < n:
            raise MhpsimError(f"trial {t} is not in the recording (it has {n})")
    act = np.nonzero(robot.ext_active)[0]
    col = np.full(len(robot.ext_face), -1, np.int64)
    col[act] = np.arange(len(act))
    s = robot.module_size
    origin = robot.centres[0] - robot.cells[0] * s                      # body-frame centre of cell (0, 0, 0)
    faces = np.concatenate([robot.cells[robot.ext_module], robot.ext_face[:, None], col[:, None]], axis=1)
    meta = rec["meta"]
    params = meta.get("params", {}) if isinstance(meta.get("params"), dict) else {}
    patterns: dict = {}
    out_trials = []
    F = len(act)
    for tr in trials:
        steps = np.nonzero(valid[tr])[0]
        every = 1
        if len(steps) > max_frames:
            every = int(np.ceil(len(steps) / max_frames))
            steps = steps[::every]
        bits = np.concatenate([rec["pumps"][tr, steps], rec["d"][tr, steps]], axis=1)
        packed = np.packbits(bits, axis=1, bitorder="little")
        idx = np.empty(len(steps), np.uint32)
        for k, row in enumerate(packed):
            key = row.tobytes()
            idx[k] = patterns.setdefault(key, len(patterns))
        lines = rec["lines"][tr, steps]
        M = lines.shape[1]
        line_code = (lines.astype(np.uint32) << np.arange(M, dtype=np.uint32)).sum(axis=1).astype(np.uint32) \
            if M else np.zeros(len(steps), np.uint32)
        goal = rec["goal"][tr, steps] if "goal" in rec else np.broadcast_to(np.asarray(meta["goal"], float), (len(steps), 3))
        out_trials.append({
            "trial": int(meta.get("rows", [{}] * n)[tr].get("trial", tr)) if isinstance(meta.get("rows"), list)
            and tr < len(meta["rows"]) and isinstance(meta["rows"][tr], dict) else tr,
            "outcome": _outcome(rec, tr), "recorded": int(valid[tr].sum()), "every": every,
            "t": _b64(np.asarray(rec["t"], float)[steps].astype(np.float32)),
            "pos": _b64(rec["pos"][tr, steps].astype(np.float32)),
            "quat": _b64(rec["quat"][tr, steps].astype(np.float32)),
            "goal": _b64(np.asarray(goal, float).astype(np.float32)),
            "pattern": _b64(idx), "lines": _b64(line_code), "frames": len(steps),
        })
    pat = np.frombuffer(b"".join(patterns), np.uint8) if patterns else np.zeros(0, np.uint8)
    return {
        "version": 2, "controller": str(meta.get("controller", "")), "robot": str(meta.get("robot", "")),
        "dim": int(robot.dim), "module_size": float(s), "modules": int(robot.n_modules),
        "goal_radius": float(params.get("goal_radius", 0.5)) if isinstance(params.get("goal_radius", 0.5), (int, float))
        else 0.5,
        "bounding_radius": float(robot.bounding_radius), "origin": [float(x) for x in origin],
        "faces": _b64(faces.astype(np.int32)), "n_faces": int(len(faces)), "n_active": int(F),
        "n_lines": int(rec["lines"].shape[2]), "patterns": _b64(pat), "pattern_bytes": int((2 * F + 7) // 8),
        "trials": out_trials, "three": three_version(),
    }


def page(rec: dict, robot: Robot, trial: int | None = None, trials=None) -> str:
    """The whole HTML page (a string).  ``trial``: show only that trial; ``trials``: a list;
    default every trial of the recording, trial 0 first."""
    if trial is not None:
        if trials is not None:
            raise MhpsimError("give trial or trials, not both")
        trials = [trial]
    data = page_data(rec, robot, trials)
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    title = html.escape(f"mhpsim: {data['controller']} on {data['robot'] or 'robot'}")
    head, tail = _template().replace("__TITLE__", title).split("__DATA__", 1)
    return head.replace("__THREE__", three_js().replace("</script", "<\\/script")) + payload + tail


def write(path, rec: dict, robot: Robot, trial: int | None = None) -> None:
    """Write the page atomically (an existing file is replaced only by a complete page)."""
    from mhpsim.fileio import atomic_output
    text = page(rec, robot, trial)
    with atomic_output(path) as tmp:
        tmp.write_text(text)


class Replay:
    """A replay page for a notebook: displayed inline (an iframe with the page as its
    ``srcdoc``; no server, nothing fetched).  ``.html`` is the page, ``.save(path)`` writes it."""

    def __init__(self, text: str, height: int = 600):
        self.html, self.height = text, int(height)

    def _repr_html_(self) -> str:
        return (f'<iframe srcdoc="{html.escape(self.html, quote=True)}" style="width:100%;height:{self.height}px;'
                'border:0" sandbox="allow-scripts"></iframe>')

    def save(self, path) -> None:
        from mhpsim.fileio import atomic_output
        with atomic_output(path) as tmp:
            tmp.write_text(self.html)


def show(what, trial: int | None = None, height: int = 600, robot: Robot | None = None) -> Replay:
    """Replay a recording inline in Jupyter: ``what`` is a recording file (``.npz``), a
    recording dict (``engine.recording.load``) or a :class:`mhpsim.Rollout`.  Returns a
    :class:`Replay`, which Jupyter displays (and which is displayed at once when IPython
    is running)."""
    from mhpsim.api import Rollout
    from mhpsim.engine.recording import load
    if isinstance(what, Rollout):
        rec, robot = _from_rollout(what, robot)
    elif isinstance(what, dict):
        rec = what
        if robot is None:
            robot = _robot_of(rec)
    elif isinstance(what, (str, bytes)) or hasattr(what, "__fspath__"):
        rec = load(what)
        robot = _robot_of(rec)
    else:
        raise MhpsimError(f"show needs a recording file, a recording dict or a Rollout, got {type(what).__name__}")
    if isinstance(height, bool) or not isinstance(height, int) or not 100 <= height <= 4000:
        raise MhpsimError(f"height must be an integer 100..4000 (pixels), got {height!r}")
    rep = Replay(page(rec, robot, trial), height)
    try:
        from IPython import get_ipython
        from IPython.display import display
        if get_ipython() is not None:
            display(rep)
    except ImportError:
        pass
    return rep


def _robot_of(rec: dict) -> Robot:
    """The recorded robot, rebuilt from the recording's cells."""
    meta = rec["meta"]
    name = meta.get("robot") if isinstance(meta.get("robot"), str) else ""
    return Robot(rec["cells"], dim=int(meta["dim"]), module_size=float(meta["module_size"]), name=name)


def _from_rollout(ro, robot):
    robot = robot if robot is not None else ro.__dict__.get("_robot")
    if robot is None:
        raise MhpsimError("this Rollout does not know its robot: pass robot=")
    if ro.pumps.shape[-1] == 0 and int(np.sum(robot.ext_active)) > 0:
        raise MhpsimError("this Rollout has poses only (rollout(..., faces=False)); the viewer draws each "
                          "face's pump and reading: record with faces=True")
    ctl = ro.__dict__.get("_controller", "")
    params = ro.__dict__.get("_params")
    rows = ro.records.to_dict("records")
    for r in rows:
        r["contact_faces"] = list(r.get("contact_faces") or [])
    meta = {"controller": getattr(ctl, "name", str(ctl)), "dim": robot.dim, "module_size": robot.module_size,
            "robot": robot.name, "params": params.as_dict() if params is not None else {},
            "goal": [float(x) for x in ro.goal[0, 0]], "rows": rows}
    rec = {"t": np.asarray(ro.t[0], float), "valid": ro.valid, "pos": ro.pos, "quat": ro.quat, "pumps": ro.pumps,
           "d": ro.d, "lines": ro.lines, "goal": ro.goal, "meta": meta}
    return rec, robot


def _template() -> str:
    """The page template (viz/viewer.html): __TITLE__, __THREE__ and __DATA__ are filled in."""
    return resources.files("mhpsim.viz").joinpath("viewer.html").read_text()
