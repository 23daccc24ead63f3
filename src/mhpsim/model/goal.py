"""Goal motion: where the goal is at each control step (docs/model.md "Moving goals").

A :class:`GoalMotion` is part of a trial's parameters (:class:`mhpsim.Params`,
field ``goal_motion``).  Positions are in the world frame, cm; times in s; every
motion starts at the §8 goal position g0 = (D, 0, 0), except ``waypoints``, which
starts at its first waypoint.  With t = k dt at control step k:

``static``
    g(t) = g0 (the default; the paper's task).
``linear:SPEED[:DX,DY,DZ]``
    g(t) = g0 + SPEED t u; u = (DX, DY, DZ)/|.| or, without a direction, a uniform
    random unit vector per trial (2D: in the plane) drawn from the trial's goal stream.
``circle:RADIUS:PERIOD[:xy|xz]``
    g(t) = c + RADIUS (cos(w t) e1 + sin(w t) e2) with c = g0 - RADIUS e1, e1 = X1,
    e2 = X2 (``xy``, the default) or X3 (``xz``), w = 2 pi / PERIOD: a circle through g0,
    counter-clockwise about the plane's normal (a negative PERIOD turns the other way).
    RADIUS = D puts the centre at the robot's start: the goal orbits it.
``random-walk:SPEED:TURN``
    constant speed, a heading that diffuses: g_k = g_{k-1} + SPEED dt u_{k-1}, and at each
    step the heading turns by the fixed angle delta = TURN sqrt((N - 1) dt) (N = 2, 3) towards
    a uniformly random direction perpendicular to it (2D: left or right), so that
    <u(0) . u(t)> = cos(delta)^(t/dt) ~ exp(-(N - 1) TURN^2 t / 2): rotational diffusion with
    coefficient TURN^2/2, TURN in rad/sqrt(s); u_0 uniform random; all from the trial's goal stream.
``waypoints:FILE``
    a list of positions (CSV ``x,y[,z]`` lines or a JSON list); the goal sits at the
    first; when face 1 touches it the goal moves to the next one (docs/model.md).

Speeds are in cm/s; :func:`terminal_speed` gives v_inf = 1/sqrt(c_d), the speed the
paper's thrust normalisation gives a robot pushing with one full side.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mhpsim.errors import MhpsimError

KINDS = ("static", "linear", "circle", "random-walk", "waypoints")
#: Engine codes of the kinds.
CODES = {k: i for i, k in enumerate(KINDS)}
#: Most waypoints a course may have, and the largest waypoint file read.
MAX_WAYPOINTS = 10_000
MAX_WAYPOINT_FILE = 1 << 20
#: Largest |coordinate| of a waypoint, cm (the robot's own coordinates are far smaller).
MAX_COORD = 1e9
PLANES = ("xy", "xz")


def terminal_speed(drag: float) -> float:
    """v_inf = v_ref sqrt(c_ref / c_d) = 1/sqrt(c_d) cm/s (docs/model.md §5)."""
    return math.inf if drag <= 0 else 1.0 / math.sqrt(drag)


def _num(text: str, what: str, spec: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise MhpsimError(f"goal motion {spec!r}: {what} must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise MhpsimError(f"goal motion {spec!r}: {what} must be finite, got {text!r}")
    return v


@dataclass(frozen=True)
class GoalMotion:
    """How the goal moves (module docstring).  Build with :func:`parse` or :meth:`of`."""

    kind: str = "static"
    speed: float = 0.0                 # linear, random-walk: cm/s
    direction: tuple | None = None     # linear: unit vector (3,); None: random per trial
    radius: float = 0.0                # circle: cm
    period: float = 0.0                # circle: s (sign: sense of rotation)
    plane: str = "xy"                  # circle: xy or xz
    turn: float = 0.0                  # random-walk: rad/sqrt(s)
    waypoints: tuple = ()              # waypoints: ((x, y, z), ...)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise MhpsimError(f"goal motion must be one of {', '.join(KINDS)}, got {self.kind!r}")
        spec = self.kind
        for name in ("speed", "radius", "period", "turn"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MhpsimError(f"goal motion {spec}: {name} must be a finite number, got {v!r}")
        if self.kind in ("linear", "random-walk") and self.speed < 0:
            raise MhpsimError(f"goal motion {spec}: speed must be >= 0 cm/s, got {self.speed!r}")
        if self.kind == "random-walk" and self.turn < 0:
            raise MhpsimError(f"goal motion {spec}: turning rate must be >= 0, got {self.turn!r}")
        if self.kind == "circle":
            if not self.radius > 0:
                raise MhpsimError(f"goal motion circle: radius must be > 0 cm, got {self.radius!r}")
            if self.period == 0:
                raise MhpsimError("goal motion circle: period must be non-zero, got 0")
            if self.plane not in PLANES:
                raise MhpsimError(f"goal motion circle: plane must be xy or xz, got {self.plane!r}")
        if self.direction is not None:
            d = np.asarray(self.direction, dtype=float)
            if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
                raise MhpsimError(f"goal motion linear: direction must be a non-zero vector, got {self.direction!r}")
            if not math.isclose(float(np.linalg.norm(d)), 1.0, rel_tol=0, abs_tol=1e-12):
                object.__setattr__(self, "direction", tuple(float(v) for v in d / np.linalg.norm(d)))
        if self.kind == "waypoints":
            _check_points(self.waypoints, "waypoints")
            object.__setattr__(self, "waypoints", tuple(tuple(float(v) for v in p) for p in self.waypoints))

    @property
    def is_static(self) -> bool:
        return self.kind == "static"

    @property
    def spec(self) -> str:
        """The canonical text form (``parse(m.spec) == m``); waypoints are written inline."""
        if self.kind == "static":
            return "static"
        if self.kind == "linear":
            s = f"linear:{self.speed!r}"
            return s if self.direction is None else s + ":" + ",".join(repr(v) for v in self.direction)
        if self.kind == "circle":
            s = f"circle:{self.radius!r}:{self.period!r}"
            return s if self.plane == "xy" else s + f":{self.plane}"
        if self.kind == "random-walk":
            return f"random-walk:{self.speed!r}:{self.turn!r}"
        return "waypoints:" + json.dumps([list(p) for p in self.waypoints])

    def __str__(self) -> str:
        return self.spec

    def check(self, dim: int, clearance: float) -> None:
        """Errors for a robot of dimension ``dim`` whose start occupies the ball of radius
        ``clearance`` (half-diagonal + goal radius) about the origin."""
        if dim == 2:
            if self.direction is not None and abs(self.direction[2]) > 0:
                raise MhpsimError(f"goal motion {self.spec}: a 2D robot needs a direction in the plane (DZ = 0)")
            if self.kind == "circle" and self.plane != "xy":
                raise MhpsimError(f"goal motion {self.spec}: a 2D robot needs the plane xy")
            for p in self.waypoints:
                if p[2] != 0:
                    raise MhpsimError(f"waypoint {_fmt(p)}: a 2D robot needs z = 0")
        for i, p in enumerate(self.waypoints):
            if not math.hypot(*p) > clearance:
                raise MhpsimError(f"waypoint {i + 1} {_fmt(p)} is inside the robot at start: it must be farther "
                                  f"than {clearance:.4g} cm from the origin")

    @property
    def nominal_speed(self) -> float:
        """The goal's speed, cm/s: linear and random walk their speed, a circle 2 pi r / |period|,
        static and waypoints 0 (a waypoint goal jumps; it does not move)."""
        if self.kind in ("linear", "random-walk"):
            return float(self.speed)
        if self.kind == "circle":
            return 2 * math.pi * self.radius / abs(self.period)
        return 0.0

    def turn_angle(self, dim: int, dt: float) -> float:
        """The random walk's turn per step, delta = TURN sqrt((dim - 1) dt), rad (0 otherwise)."""
        return self.turn * math.sqrt((dim - 1) * dt) if self.kind == "random-walk" else 0.0

    def start(self, distance: float) -> np.ndarray:
        """Goal position at t = 0, (3,)."""
        if self.kind == "waypoints":
            return np.array(self.waypoints[0])
        return np.array([float(distance), 0.0, 0.0])


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:g}" for v in p) + ")"


def _check_points(points, what: str) -> None:
    if not isinstance(points, (tuple, list)) or len(points) == 0:
        raise MhpsimError(f"{what}: needs at least one waypoint")
    if len(points) > MAX_WAYPOINTS:
        raise MhpsimError(f"{what}: {len(points)} waypoints, at most {MAX_WAYPOINTS} are allowed")
    for i, p in enumerate(points):
        if not isinstance(p, (tuple, list)) or len(p) != 3:
            raise MhpsimError(f"{what}: waypoint {i + 1} must have 3 coordinates, got {p!r}")
        for v in p:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or abs(v) > MAX_COORD:
                raise MhpsimError(f"{what}: waypoint {i + 1} has a bad coordinate {v!r} "
                                  f"(finite numbers up to {MAX_COORD:g} cm)")


def _points(rows, what: str) -> tuple:
    """((x, y, z), ...) from rows of 2 or 3 numbers (2: z = 0)."""
    out = []
    for i, r in enumerate(rows):
        if not isinstance(r, (list, tuple)) or len(r) not in (2, 3):
            raise MhpsimError(f"{what}: waypoint {i + 1} must be 2 or 3 numbers, got {r!r}")
        vals = []
        for v in r:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise MhpsimError(f"{what}: waypoint {i + 1} has a non-number {v!r}")
            vals.append(float(v))
        out.append(tuple(vals) + (0.0,) * (3 - len(vals)))
    _check_points(out, what)
    return tuple(out)


def load_waypoints(path) -> tuple:
    """Waypoints from a file: JSON (a list of [x, y(, z)] or {"waypoints": [...]}) or CSV
    (one ``x,y[,z]`` per line; ``#`` comments and one header line allowed)."""
    from mhpsim.fileio import read_text
    p = Path(path)
    text = read_text(path, "waypoint file", MAX_WAYPOINT_FILE)
    what = f"waypoint file {str(path)!r}"
    if not text.strip():
        raise MhpsimError(f"{what} is empty")
    if p.suffix.lower() == ".json" or text.lstrip().startswith(("[", "{")):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise MhpsimError(f"{what} is not valid JSON: {e.msg} at line {e.lineno}") from None
        except RecursionError:
            raise MhpsimError(f"{what}: JSON nested too deeply") from None
        if isinstance(data, dict):
            data = data.get("waypoints")
        if not isinstance(data, list):
            raise MhpsimError(f"{what}: expected a list of [x, y(, z)] or {{\"waypoints\": [...]}}")
        return _points(data, what)
    rows = []
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        cells = [c.strip() for c in line.split(",")]
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            if not rows and n == _first_line(text):
                continue                     # a header line
            raise MhpsimError(f"{what}: line {n} is not x,y[,z] numbers: {line[:60]!r}") from None
        if not all(math.isfinite(v) for v in rows[-1]):
            raise MhpsimError(f"{what}: line {n} has a non-finite number")
    if not rows:
        raise MhpsimError(f"{what} has no waypoints")
    return _points(rows, what)


def _first_line(text: str) -> int:
    for n, line in enumerate(text.splitlines(), 1):
        if line.split("#", 1)[0].strip():
            return n
    return 0


def parse(spec) -> GoalMotion:
    """A :class:`GoalMotion` from its text form (module docstring) or itself."""
    if isinstance(spec, GoalMotion):
        return spec
    if not isinstance(spec, str):
        raise MhpsimError(f"goal motion must be a string such as 'linear:0.1' or a GoalMotion, got {spec!r}")
    text = spec.strip()
    kind, _, rest = text.partition(":")
    kind = kind.strip().lower()
    if kind == "waypoints":
        if not rest.strip():
            raise MhpsimError("goal motion waypoints needs a file: waypoints:FILE")
        if rest.lstrip().startswith("["):
            try:
                data = json.loads(rest)
            except (json.JSONDecodeError, RecursionError) as e:
                raise MhpsimError(f"goal motion waypoints: inline list is not valid JSON: {getattr(e, 'msg', e)}") from None
            if not isinstance(data, list):
                raise MhpsimError("goal motion waypoints: expected a list of [x, y(, z)]")
            return GoalMotion("waypoints", waypoints=_points(data, "waypoints"))
        return GoalMotion("waypoints", waypoints=load_waypoints(rest))
    parts = rest.split(":") if rest else []
    if kind == "static":
        if parts:
            raise MhpsimError(f"goal motion {spec!r}: static takes no values")
        return GoalMotion()
    if kind == "linear":
        if len(parts) not in (1, 2):
            raise MhpsimError(f"goal motion {spec!r}: expected linear:SPEED[:DX,DY,DZ]")
        speed = _num(parts[0], "SPEED", spec)
        direction = None
        if len(parts) == 2:
            comps = [_num(c, "direction component", spec) for c in parts[1].split(",")]
            if len(comps) not in (2, 3):
                raise MhpsimError(f"goal motion {spec!r}: direction needs 2 or 3 components, got {len(comps)}")
            comps += [0.0] * (3 - len(comps))
            if not any(comps):
                raise MhpsimError(f"goal motion {spec!r}: direction must be non-zero")
            direction = tuple(comps)
        return GoalMotion("linear", speed=speed, direction=direction)
    if kind == "circle":
        if len(parts) not in (2, 3):
            raise MhpsimError(f"goal motion {spec!r}: expected circle:RADIUS:PERIOD[:xy|xz]")
        plane = parts[2].strip().lower() if len(parts) == 3 else "xy"
        return GoalMotion("circle", radius=_num(parts[0], "RADIUS", spec), period=_num(parts[1], "PERIOD", spec),
                          plane=plane)
    if kind == "random-walk":
        if len(parts) != 2:
            raise MhpsimError(f"goal motion {spec!r}: expected random-walk:SPEED:TURN")
        return GoalMotion("random-walk", speed=_num(parts[0], "SPEED", spec), turn=_num(parts[1], "TURN", spec))
    raise MhpsimError(f"goal motion must be one of {', '.join(KINDS)} (e.g. linear:0.1), got {spec!r}")
