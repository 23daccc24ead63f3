"""Sensing-state graphs and failure analysis of a controller on any shape (issue #13).

On a box, which outer faces see the goal depends only on the goal's sign pattern against
the box's slabs: 26 global sensing states in 3D (:mod:`mhpsim.analysis.graph`).  On any
other shape the state is the *set of outer faces that see the goal* (half-space test and
the robot's own occlusion, exactly as the engine senses; ``engine.probe.control_at``),
and there can be many more: every plane of outer faces cuts space, and every branch of
the robot casts a shadow.  Within a state the controller's pumps, hence (quasi-statically)
the body-frame twist (v, omega), are constant, so the goal moves in the body frame as

    dg/dt = -v - omega x g                                    (docs/analysis.md)

This module follows that motion from goal positions sampled on the sphere of the trial's
initial distance D (the trials' start, in every direction), step by step with steps of
``resolution`` module sizes of goal travel, until the goal touches the robot, and records
every state the goal passes through.  Nodes are the states met; an edge A -> B says some
start went from A straight to B.  Every start ends in one outcome:

* ``reaches``: touched by a face-1 face (a success);
* ``wrong-face``: touched first by another face (a failure: the trial ends);
* ``stops``: in a state whose pumps give no wrench (a quasi-static equilibrium: the
  robot stops without reaching);
* ``spins``: a state with a wrench the goal never leaves (the robot turns or translates
  for ever in one state: it spins about the goal axis, orbits or runs alongside);
* ``recedes``: the goal ends farther than twice its start (the robot moves away);
* ``times-out``: still moving between states at the trial's duration T (quasi-static
  time), usually a cycle between states: the ``cycles`` field lists the strongly
  connected sets of states met.

The fraction of ``reaches`` is a quasi-static prediction of the success rate; the trials
add inertia, so they are not expected to agree start by start (docs/analysis.md says
where they differ).  Limits, stated in every result: the states and edges are those met
by the sampled starts at the given step resolution (a state visited for less than one
step can be missed); controllers with state are analysed in their steady state.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from mhpsim.errors import MhpsimError
from mhpsim.model.params import Params
from mhpsim.model.robot import Robot

OUTCOMES = ("reaches", "wrong-face", "stops", "spins", "recedes", "times-out")
#: at most this many starts (each is followed to its end; documented in docs/analysis.md)
MAX_STARTS = 20_000
#: a start is followed for at most this many steps
MAX_STEPS = 200_000


@dataclass
class ShapeState:
    """One sensing state: the outer faces that see the goal, and what the controller does."""
    id: int
    seeing: dict            # face number (1..2 dim) -> how many outer faces of that direction see the goal
    lines: tuple            # the power lines' states
    pumps: int              # active pumps
    action: str             # classify(force, torque): idle, translate, rotate or mixed
    force: list
    torque: list
    twist: list             # quasi-static body-frame (v, omega)
    entered: int = 0        # how many times a start entered it
    successors: dict = field(default_factory=dict)      # state id or outcome -> count
    example: list = field(default_factory=list)         # a body-frame goal position in the state

    @property
    def faces(self) -> tuple:
        return tuple(sorted(self.seeing))


@dataclass
class ShapeGraph:
    controller: str
    robot: str
    modules: int
    dim: int
    drag: float
    distance: float
    duration: float
    starts: int
    resolution: float
    seed: int
    states: list
    outcomes: dict          # outcome -> number of starts
    traps: list             # one per (outcome, state) that is not a success: count, example goal, pose
    cycles: list            # strongly connected sets of states (sorted ids), largest first
    no_way_to_goal: list    # states from which no edge path reaches "reaches"
    orthoconvex: bool | None = None

    @property
    def predicted_success(self) -> float:
        return self.outcomes.get("reaches", 0) / max(self.starts, 1)

    def as_dict(self) -> dict:
        d = asdict(self)
        for s, node in zip(d["states"], self.states):
            s["faces"] = list(node.faces)
            s["seeing"] = {str(k): v for k, v in node.seeing.items()}
            s["successors"] = {str(k): v for k, v in node.successors.items()}
        d["predicted_success"] = self.predicted_success
        return d

    def summary(self, max_states: int = 40) -> str:
        out = [f"{self.controller} on {self.robot} ({self.modules} modules, {self.dim}D), c_d = {self.drag:g}, "
               f"goal starts at D = {self.distance:g} cm in {self.starts} directions, T = {self.duration:g} s "
               f"(quasi-static; steps of {self.resolution:g} module sizes)",
               f"{len(self.states)} sensing states met; outcomes of the starts: "
               + ", ".join(f"{k} {v}" for k, v in self.outcomes.items() if v)
               + f"; predicted success {100 * self.predicted_success:.0f}%"]
        shown = sorted(self.states, key=lambda s: -s.entered)[:max_states]
        for s in sorted(shown, key=lambda s: s.id):
            seeing = " ".join(f"{f}:{n}" for f, n in sorted(s.seeing.items())) or "none"
            succ = ", ".join(f"{k} ({v})" for k, v in sorted(s.successors.items(), key=lambda kv: -kv[1])[:6]) or "-"
            lines = "".join("1" if b else "0" for b in s.lines) or "-"
            out.append(f"  state {s.id:3d}  sees {seeing:22s} lines {lines:5s} {s.action:30s} entered {s.entered:5d} "
                       f"-> {succ}")
        if len(self.states) > len(shown):
            out.append(f"  ... {len(self.states) - len(shown)} more states (--json lists them all)")
        if self.cycles:
            out.append("cycles between states: " + "; ".join(" <-> ".join(map(str, c)) for c in self.cycles[:8]))
        if self.no_way_to_goal:
            out.append(f"states with no way to a face-1 contact: {self.no_way_to_goal[:30]}"
                       + (" ..." if len(self.no_way_to_goal) > 30 else ""))
        for t in self.traps:
            pic = f", picture {t['picture']}" if t.get("picture") else ""
            out.append(f"trap: {t['outcome']} in state {t['state']} ({t['action']}) from {t['count']} starts, "
                       f"e.g. goal at {t['goal']}{pic}")
        return "\n".join(out)


def _directions(n: int, dim: int, rng) -> np.ndarray:
    """(n, 3) unit vectors, uniform on the sphere (3D) or circle (2D)."""
    if dim == 2:
        a = rng.uniform(0.0, 2 * np.pi, n)
        return np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def shape_graph(controller, robot: Robot, params: Params | None = None, starts: int = 300,
                resolution: float = 0.1, seed: int = 0) -> ShapeGraph:
    """Follow the quasi-static body-frame goal motion of ``controller`` on ``robot`` from
    ``starts`` goal positions at distance ``params.distance`` and build the state graph."""
    import networkx as nx

    from mhpsim.analysis.graph import classify
    from mhpsim.engine.probe import Prober, goal_distance
    from mhpsim.physics.contact import contact_faces
    from mhpsim.physics.quasistatic import terminal_twist

    if getattr(controller, "kind", None) not in ("boolean", "stateful") and not hasattr(controller, "program"):
        raise MhpsimError(f"sensing-state analysis needs a Boolean controller, got {controller.name}")
    if controller.dim != robot.dim:
        raise MhpsimError(f"controller {controller.name} is {controller.dim}D but the robot is {robot.dim}D")
    if not (isinstance(starts, (int, np.integer)) and 1 <= starts <= MAX_STARTS):
        raise MhpsimError(f"starts must be an integer 1..{MAX_STARTS}, got {starts!r}")
    if not (isinstance(resolution, (int, float)) and 0.01 <= resolution <= 10):
        raise MhpsimError(f"resolution must be 0.01..10 module sizes, got {resolution!r}")
    params = params or Params()
    if params.drag <= 0:
        raise MhpsimError(f"analysis needs drag > 0, got {params.drag!r}")
    params.check_distance(robot)
    dim = robot.dim
    rng = np.random.default_rng(seed)
    g = params.distance * _directions(int(starts), dim, rng)
    n = len(g)
    fp = params.thrust(robot)
    scale = fp * robot.n_modules
    delta = resolution * robot.module_size
    face_dir = robot.ext_face[robot.ext_active]                  # (F,) direction 0..5 of each actuated outer face

    probe = Prober(robot, controller, params)
    twists: dict = {}                                            # wrench bytes -> twist (states share pump sets)
    ids: dict = {}
    nodes: list[ShapeState] = []
    twist_of: list[np.ndarray] = []

    def state_ids(goals):
        ctl = probe(goals)
        keys = np.packbits(ctl.d, axis=1)
        out = np.empty(len(goals), np.int64)
        fresh = []
        for i, k in enumerate(keys):
            kb = k.tobytes()
            sid = ids.get(kb)
            if sid is None:
                sid = ids[kb] = len(nodes)
                seen = np.bincount(face_dir[ctl.d[i]], minlength=6)
                F, T = ctl.wrench[i, :3].copy(), ctl.wrench[i, 3:].copy()
                nodes.append(ShapeState(
                    id=sid + 1, seeing={int(f) + 1: int(c) for f, c in enumerate(seen) if c},
                    lines=tuple(bool(x) for x in ctl.lines[i]), pumps=int(ctl.count[i]),
                    action=classify(F, T, scale), force=[float(x) for x in F], torque=[float(x) for x in T],
                    twist=[], example=[round(float(x), 6) for x in goals[i, :dim]]))
                fresh.append((sid, ctl.wrench[i]))
            out[i] = sid
        for sid, wr in fresh:
            key = wr.tobytes()
            if key not in twists:
                twists[key] = _twist(robot, params.drag, wr, terminal_twist)
            t = twists[key]
            twist_of.append(t)
            nodes[sid].twist = [float(x) for x in t]
        return out

    cur = state_ids(g)
    for sid in cur:
        nodes[sid].entered += 1
    since = np.zeros(n)                       # time in the current state
    t = np.zeros(n)
    outcome = np.full(n, "", dtype=object)
    alive = np.arange(n)
    far = 2.0 * params.distance
    for _ in range(MAX_STEPS):
        if len(alive) == 0:
            break
        ga = g[alive]
        tw = np.stack([twist_of[s] for s in cur[alive]])
        v, w = tw[:, :3], tw[:, 3:]
        speed = np.linalg.norm(v, axis=1) + np.linalg.norm(w, axis=1) * np.linalg.norm(ga, axis=1)
        still = speed <= 1e-12
        # a state's time cap: a full turn plus crossing the start sphere twice
        wn, vn = np.linalg.norm(w, axis=1), np.linalg.norm(v, axis=1)
        cap = np.where(wn > 0, 2 * np.pi / np.maximum(wn, 1e-300), 0.0) + np.where(
            vn > 0, 4 * far / np.maximum(vn, 1e-300), 0.0)
        dt = np.where(still, 0.0, delta / np.maximum(speed, 1e-300))
        gn = _rk4(ga, v, w, dt)
        dist = goal_distance(robot, gn)
        touch = dist <= params.goal_radius
        # bisect the step of a touching goal back to its first contact
        if touch.any():
            k = np.nonzero(touch)[0]
            lo, hi = np.zeros(len(k)), dt[k]
            for _b in range(30):
                mid = 0.5 * (lo + hi)
                hit = goal_distance(robot, _rk4(ga[k], v[k], w[k], mid)) <= params.goal_radius
                hi, lo = np.where(hit, mid, hi), np.where(hit, lo, mid)
            gn[k] = _rk4(ga[k], v[k], w[k], hi)
        g[alive] = gn
        t[alive] += dt
        since[alive] += dt
        ended = np.zeros(len(alive), bool)
        for j in np.nonzero(touch)[0]:
            i = alive[j]
            outcome[i] = "reaches" if 1 in contact_faces(robot, g[i]) else "wrong-face"
            ended[j] = True
        rest = ~touch
        ends = [(still, "stops"), (np.linalg.norm(gn, axis=1) > far, "recedes"), (since[alive] > cap, "spins"),
                (t[alive] >= params.duration, "times-out")]
        for mask, name in ends:
            m = rest & mask & ~ended
            outcome[alive[m]] = name
            ended |= m
        for j in np.nonzero(ended)[0]:
            i = alive[j]
            node = nodes[cur[i]]
            node.successors[outcome[i]] = node.successors.get(outcome[i], 0) + 1
        alive = alive[~ended]
        if len(alive) == 0:
            break
        new = state_ids(g[alive])
        changed = new != cur[alive]
        for i, sid in zip(alive[changed], new[changed]):
            a = nodes[cur[i]]
            a.successors[int(sid) + 1] = a.successors.get(int(sid) + 1, 0) + 1
            nodes[sid].entered += 1
        since[alive[changed]] = 0.0
        cur[alive] = new
    else:
        for i in alive:
            outcome[i] = "times-out"
            node = nodes[cur[i]]
            node.successors["times-out"] = node.successors.get("times-out", 0) + 1

    G = nx.DiGraph()
    G.add_nodes_from(s.id for s in nodes)
    G.add_node("reaches")
    for s in nodes:
        for k in s.successors:
            if isinstance(k, int) or k == "reaches":
                G.add_edge(s.id, k)
    cycles = sorted((sorted(c) for c in nx.strongly_connected_components(G) if len(c) > 1),
                    key=lambda c: (-len(c), c))
    to_goal = nx.ancestors(G, "reaches")
    no_way = sorted(s.id for s in nodes if s.id not in to_goal)
    counts = {k: int(np.sum(outcome == k)) for k in OUTCOMES}
    traps = []
    for s in nodes:
        for k, c in s.successors.items():
            if isinstance(k, str) and k != "reaches":
                traps.append({"outcome": k, "state": s.id, "action": s.action, "count": int(c)})
    traps.sort(key=lambda x: -x["count"])
    # an example goal where each trap ended: the first start that ended there
    for tr in traps:
        i = next(int(i) for i in range(n) if outcome[i] == tr["outcome"] and int(cur[i]) + 1 == tr["state"])
        tr["goal"] = [round(float(x), 4) for x in g[i, :dim]]
    from mhpsim.analysis.geometry import is_orthoconvex
    return ShapeGraph(
        controller=controller.name, robot=robot.name, modules=int(robot.n_modules), dim=dim, drag=params.drag,
        distance=params.distance, duration=params.duration, starts=n, resolution=resolution, seed=seed,
        states=nodes, outcomes=counts, traps=traps, cycles=cycles, no_way_to_goal=no_way,
        orthoconvex=is_orthoconvex(robot.cells[:, :dim]))


def _twist(robot, drag, wrench, terminal_twist) -> np.ndarray:
    """(6,) terminal twist of one wrench: Newton to a relative residual of 1e-11, or, where
    the drag's kinks (faces whose u.n crosses zero) stall it, 1e-8 or 1e-6 (ample for
    following the goal at the analysis's step size)."""
    for tol in (1e-11, 1e-8, 1e-6):
        try:
            return terminal_twist(robot, drag, wrench[None], tol=tol)[0]
        except MhpsimError:
            continue
    raise MhpsimError(f"the terminal twist of the wrench {np.round(wrench, 6).tolist()} does not converge: "
                      "this state cannot be followed quasi-statically")


def _rk4(g, v, w, dt):
    from mhpsim.model.rotation import cross

    def rhs(x):
        return -v - cross(w, x)
    h = dt[:, None]
    k1 = rhs(g)
    k2 = rhs(g + 0.5 * h * k1)
    k3 = rhs(g + 0.5 * h * k2)
    k4 = rhs(g + h * k3)
    return g + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def trap_pictures(graph: ShapeGraph, controller, robot: Robot, params: Params, folder, limit: int = 8) -> list:
    """Write a pose picture per trap (the robot in its own frame, the goal where the trap
    ended, pumps and goal sensors coloured) into ``folder``; returns the paths."""
    from pathlib import Path

    from mhpsim.engine.probe import control_at
    from mhpsim.fileio import atomic_output
    from mhpsim.viz.pictures import snapshot

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for k, tr in enumerate(graph.traps[:limit]):
        goal = np.zeros(3)
        goal[: graph.dim] = tr["goal"]
        ctl = control_at(robot, controller, goal[None], params)
        path = folder / f"trap-{k + 1}-{tr['outcome']}-state-{tr['state']}.png"
        with atomic_output(path) as tmp:
            snapshot(robot, np.zeros(3), np.array([1.0, 0, 0, 0]), goal, pumps=ctl.pumps[0], d=ctl.d[0],
                     title=f"{graph.controller} on {graph.robot}: {tr['outcome']} in state {tr['state']}, "
                           f"{tr['count']} starts\n{tr['action']}", out=tmp, frame_goal=True)
        tr["picture"] = str(path)
        out.append(path)
    return out
