"""Global sensing-state graphs of Boolean controllers on box robots (paper Section IV).

For a box robot and noise-free sensors the goal sensors' readings, hence the lines and
the pumps, depend only on the *global sensing state*: the sign pattern of the goal's
body-frame coordinates against the box's slabs (see :mod:`mhpsim.states`).  Within a
state the wrench is therefore constant, and so (quasi-statically) is the body-frame
twist (v, omega): the terminal twist of that wrench.  In the body frame the goal moves
as

    dg/dt = -v - omega x g,

so the states the goal can enter next are found by following that motion from many
starting goal positions in the state, from just outside the robot's bounding sphere to
far away, region boundaries included, until the goal leaves the state or touches the
robot.  The result is the controller's transition graph (the paper's Fig. 3).

Limits, stated in every result: the successor sets are computed from samples, with a
spatial resolution of ``resolution`` (a fraction of the smallest box half-extent):
a trajectory that clips a region for less than that may be missed.  For states whose
motion is a pure rotation or a pure translation this only concerns grazing passes
near region corners; for mixed motions (translating while rotating) the graph is
empirical (``exact_motion`` false for that state).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import math

import numpy as np
from mhpsim.engine.jit import njit

from mhpsim.physics.contact import contact_faces
from mhpsim.engine import cachestamp, kernels as _kernels
from mhpsim.engine.kernels import goal_distance_far
from mhpsim.engine.plan import geometry
from mhpsim.errors import MhpsimError
from mhpsim.model.robot import Robot
from mhpsim.model.params import Params
from mhpsim.physics.quasistatic import terminal_twist
from mhpsim.model.rotation import cross
from mhpsim.analysis.states import faces_of, patterns, representative_goal, wrench_at

GOAL, WRONG, STUCK = "contact-face-1", "contact-other-face", "stays"


@dataclass
class StateNode:
    id: int
    pattern: tuple
    faces: tuple
    lines: tuple
    action: str
    force: list
    torque: list
    twist: list
    exact_motion: bool
    successors: list = field(default_factory=list)
    successor_counts: dict = field(default_factory=dict)
    successor_examples: dict = field(default_factory=dict)


@dataclass
class SensingGraph:
    controller: str
    size: list
    drag: float
    dim: int
    target: int
    states: list
    acyclic: bool
    all_reach_target: bool
    max_path_length: int | None
    unique_paths: bool
    samples_per_state: int
    resolution: float
    empirical_states: list
    paper_claim: dict | None = None

    def as_dict(self) -> dict:
        d = asdict(self)
        return d

    def state(self, sid: int) -> StateNode:
        return self.states[sid - 1]

    def summary(self) -> str:
        lines = [f"{self.controller} on a {'x'.join(map(str, self.size))} box, c_d = {self.drag:g}: "
                 f"{len(self.states)} global sensing states, target {self.target} (only face 1 sees the goal)"]
        for s in self.states:
            succ = ", ".join(str(x) for x in s.successors) or "-"
            faces = "+".join(map(str, s.faces))
            lines.append(f"  state {s.id:2d}  faces {faces:7s} lines {''.join('1' if b else '0' for b in s.lines) or '-':3s}"
                         f" {s.action:28s} -> {succ}")
        lines.append(f"acyclic: {self.acyclic}; every path ends in the target: {self.all_reach_target}; "
                     f"longest path: {self.max_path_length}; unique paths: {self.unique_paths}")
        if self.empirical_states:
            lines.append(f"empirical (mixed motion) states: {self.empirical_states}")
        if self.paper_claim:
            c = self.paper_claim
            lines.append(f"paper's claim (Fig. 3, Theorem 3): {c['statement']}")
            lines.append(f"  computed: {c['verdict']}")
            for w in c["where"]:
                lines.append(f"  {w}")
        return "\n".join(lines)


def _pattern_of(robot: Robot, g: np.ndarray) -> np.ndarray:
    h = robot.half_extent
    p = np.where(g > h, 1, np.where(g < -h, -1, 0))
    return p[:, : robot.dim]


def classify(force: np.ndarray, torque: np.ndarray, scale: float) -> str:
    tol = 1e-9 * scale
    fz, tz = np.abs(force).max() <= tol, np.abs(torque).max() <= tol

    def axis_name(vec):
        nz = np.nonzero(np.abs(vec) > tol)[0]
        if len(nz) == 1:
            return f"{'+' if vec[nz[0]] > 0 else '-'}X{nz[0] + 1}"
        return "(" + ", ".join(f"{v:.3g}" for v in vec / np.linalg.norm(vec)) + ")"

    if fz and tz:
        return "idle"
    if tz:
        return f"translate {axis_name(force)}"
    if fz:
        return f"rotate about {axis_name(torque)}"
    return f"mixed: F {axis_name(force)}, tau {axis_name(torque)}"


def _samples(robot: Robot, pattern, n: int, r_min: float, r_max: float, rng) -> np.ndarray:
    """Goal positions in a state: random ones with r_min <= |g| <= r_max, plus boundary ones."""
    h = robot.half_extent
    dim = robot.dim
    out = []
    tries = 0
    while sum(len(o) for o in out) < n and tries < 200:
        tries += 1
        m = 4 * n
        g = np.zeros((m, 3))
        for j in range(dim):
            if pattern[j] == 0:
                g[:, j] = rng.uniform(-h[j], h[j], m)
                edge = rng.random(m) < 0.15                  # region boundaries (closed slab)
                g[edge, j] = h[j] * np.where(rng.random(edge.sum()) < 0.5, -1.0, 1.0)
            else:
                t = rng.uniform(0, r_max, m)
                t[rng.random(m) < 0.1] = 1e-9                # just outside the slab
                g[:, j] = pattern[j] * (h[j] + t)
        rad = np.linalg.norm(g, axis=1)
        out.append(g[(rad >= r_min) & (rad <= r_max)])
    g = np.concatenate(out)[:n]
    if len(g) == 0:
        raise MhpsimError(f"could not sample goal positions for state {pattern}")
    return g


def _rhs(g, v, w):
    return -v - cross(w, g)


def _rk4(g, v, w, dt):
    k1 = _rhs(g, v, w)
    k2 = _rhs(g + 0.5 * dt[:, None] * k1, v, w)
    k3 = _rhs(g + 0.5 * dt[:, None] * k2, v, w)
    k4 = _rhs(g + dt[:, None] * k3, v, w)
    return g + dt[:, None] / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


# the compiled follower links the engine's goal distance into its cached machine code: a change of
# kernels.py alone must invalidate it too (engine/cachestamp.py)
cachestamp.depend_on(__file__, _kernels.__file__)

#: outcome codes of :func:`_follow_starts`
_STUCK, _HIT, _LEFT = 1, 2, 3


@njit(cache=True, inline="always")
def _rhs_of(g0, g1, g2, v0, v1, v2, w0, w1, w2):
    """:func:`_rhs` for one goal: -v - w x g, component by component in :func:`cross`'s order."""
    return -v0 - (w1 * g2 - w2 * g1), -v1 - (w2 * g0 - w0 * g2), -v2 - (w0 * g1 - w1 * g0)


@njit(cache=True, inline="always")
def _rk4_into(g0, g1, g2, v0, v1, v2, w0, w1, w2, dt):
    """One RK4 step of dg/dt = -v - w x g from g with step dt: the arithmetic of :func:`_rk4`
    element by element (the same operations in the same order, so the same bits)."""
    h = 0.5 * dt
    k10, k11, k12 = _rhs_of(g0, g1, g2, v0, v1, v2, w0, w1, w2)
    k20, k21, k22 = _rhs_of(g0 + h * k10, g1 + h * k11, g2 + h * k12, v0, v1, v2, w0, w1, w2)
    k30, k31, k32 = _rhs_of(g0 + h * k20, g1 + h * k21, g2 + h * k22, v0, v1, v2, w0, w1, w2)
    k40, k41, k42 = _rhs_of(g0 + dt * k30, g1 + dt * k31, g2 + dt * k32, v0, v1, v2, w0, w1, w2)
    s = dt / 6.0
    return (g0 + s * (((k10 + 2 * k20) + 2 * k30) + k40),
            g1 + s * (((k11 + 2 * k21) + 2 * k31) + k41),
            g2 + s * (((k12 + 2 * k22) + 2 * k32) + k42))


@njit(cache=True, inline="always")
def _event(geom, half, dim, pat, i, x, goal_radius):
    """Whether the goal at x (3,) has left start i's state (its sign pattern ``pat[i]`` against the
    slabs ``half``) or touches the robot (the engine's goal distance, :func:`mhpsim.engine.kernels.goal_distance_far`)."""
    for j in range(dim):
        p = 1 if x[j] > half[j] else (-1 if x[j] < -half[j] else 0)
        if p != pat[i, j]:
            return True
    return goal_distance_far(geom, x) <= goal_radius


@njit(cache=True)
def _follow_starts(geom, half, dim, g, v, w, cap, far, pat, vn, wn, delta, goal_radius, max_steps, code, gh):
    """:func:`_follow`'s loop, start by start (each start's path is its own, so the order does not
    matter): g, v, w (n, 3), cap, far, vn, wn (n,), pat (n, dim) int64.  Writes code (n,) (_STUCK, _HIT:
    touching at gh[i], _LEFT: left its state at gh[i]) after at most ``max_steps`` steps each."""
    x = np.zeros(3)
    for i in range(g.shape[0]):
        g0, g1, g2 = g[i, 0], g[i, 1], g[i, 2]
        v0, v1, v2 = v[i, 0], v[i, 1], v[i, 2]
        w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
        t = 0.0
        code[i] = _STUCK
        for _ in range(max_steps):
            dt = delta / max(vn[i] + wn[i] * math.sqrt(g0 * g0 + g1 * g1 + g2 * g2), 1e-300)
            n0, n1, n2 = _rk4_into(g0, g1, g2, v0, v1, v2, w0, w1, w2, dt)
            t += dt
            x[0], x[1], x[2] = n0, n1, n2
            if _event(geom, half, dim, pat, i, x, goal_radius):
                lo, hi = 0.0, dt
                for _b in range(40):                     # bisect to the first event
                    mid = 0.5 * (lo + hi)
                    x[0], x[1], x[2] = _rk4_into(g0, g1, g2, v0, v1, v2, w0, w1, w2, mid)
                    if _event(geom, half, dim, pat, i, x, goal_radius):
                        hi = mid
                    else:
                        lo = mid
                x[0], x[1], x[2] = _rk4_into(g0, g1, g2, v0, v1, v2, w0, w1, w2, hi)
                gh[i, 0], gh[i, 1], gh[i, 2] = x[0], x[1], x[2]
                code[i] = _HIT if goal_distance_far(geom, x) <= goal_radius else _LEFT
                break
            g0, g1, g2 = n0, n1, n2
            if t > cap[i] or math.sqrt(n0 * n0 + n1 * n1 + n2 * n2) > 3 * far[i]:
                break


def _follow(robot: Robot, patterns_, starts, twists, goal_radius, resolution, max_steps=200000):
    """Outcome labels (next state's pattern, GOAL, WRONG or STUCK) of the starts of every state at once:
    ``patterns_`` (S,) 3-tuples, ``starts`` S arrays (n_s, 3), ``twists`` (S, 6).  Each start is
    followed with its own state's twist, step length, time cap and escape radius by the compiled
    :func:`_follow_starts` (RK4 steps of :func:`_rk4`'s arithmetic, the same bits as the NumPy loop
    over all starts at once that it replaced, 8-17 times faster: docs/performance.md); the labels
    are made here."""
    S = len(patterns_)
    outs = [np.empty(len(g), dtype=object) for g in starts]
    delta = resolution * float(robot.half_extent[: robot.dim].min())
    rows, owner = [], []
    v_all, w_all, cap_all, far_all, pat_all, spd_v, spd_w = [], [], [], [], [], [], []
    for s in range(S):
        twist, g0 = twists[s], starts[s]
        if np.abs(twist).max() == 0:
            outs[s][:] = STUCK
            continue
        # time cap: a full revolution plus crossing the sampled region twice; a goal that
        # recedes beyond three times the farthest start is "stays" too (it escapes)
        wn, vn = np.linalg.norm(twist[3:]), np.linalg.norm(twist[:3])
        far = float(np.linalg.norm(g0, axis=1).max())
        cap = (2 * np.pi / wn if wn > 0 else 0.0) + (4 * far / vn if vn > 0 else 0.0)
        n = len(g0)
        rows.append(g0)
        owner += [(s, k) for k in range(n)]
        v_all.append(np.broadcast_to(twist[:3], g0.shape))
        w_all.append(np.broadcast_to(twist[3:], g0.shape))
        cap_all.append(np.full(n, cap))
        far_all.append(np.full(n, far))
        pat_all.append(np.broadcast_to(np.array(patterns_[s][: robot.dim]), (n, robot.dim)))
        spd_v.append(np.full(n, vn))
        spd_w.append(np.full(n, wn))
    if not rows:
        return outs
    g = np.concatenate(rows)
    v, w = np.concatenate(v_all), np.concatenate(w_all)
    cap, far, pat = np.concatenate(cap_all), np.concatenate(far_all), np.concatenate(pat_all)
    vn_all, wn_all = np.concatenate(spd_v), np.concatenate(spd_w)
    code, gh = np.zeros(len(g), np.int64), np.zeros((len(g), 3))
    _follow_starts(geometry(robot), np.ascontiguousarray(robot.half_extent, dtype=float), robot.dim,
                   np.ascontiguousarray(g), np.ascontiguousarray(v), np.ascontiguousarray(w), cap, far,
                   np.ascontiguousarray(pat, dtype=np.int64), vn_all, wn_all, float(delta), float(goal_radius),
                   max_steps, code, gh)
    out = np.empty(len(g), dtype=object)
    out[code == _STUCK] = STUCK
    for i in np.nonzero(code != _STUCK)[0]:
        if code[i] == _HIT:
            out[i] = GOAL if 1 in contact_faces(robot, gh[i]) else WRONG
        else:
            out[i] = tuple(int(x) for x in _pattern_of(robot, gh[i:i + 1])[0])
    for (s, k), o in zip(owner, out):
        outs[s][k] = o
    return outs


def sensing_graph(controller, robot: Robot, params: Params | None = None, samples: int = 300,
                  resolution: float = 0.02, seed: int = 0) -> SensingGraph:
    """The controller's global-sensing-state transition graph on a box robot."""
    import networkx as nx

    if getattr(controller, "kind", None) != "boolean":
        raise MhpsimError(f"sensing-state analysis needs a Boolean controller, got {controller.name}")
    if not robot.is_box:
        raise MhpsimError("sensing-state analysis needs a box robot")
    if controller.dim != robot.dim:
        raise MhpsimError(f"controller {controller.name} is {controller.dim}D but the robot is {robot.dim}D")
    params = params or Params()
    if params.drag <= 0:
        raise MhpsimError(f"analysis needs drag > 0, got {params.drag!r}")
    pats = patterns(robot.dim)
    full = [tuple(p) + (0,) * (3 - robot.dim) for p in pats]
    goals = np.stack([representative_goal(robot, p) for p in full])
    wrench, _pumps, lines = wrench_at(robot, controller, goals, params)
    twists = terminal_twist(robot, params.drag, wrench)
    fp = params.thrust(robot)
    scale = fp * robot.n_modules
    r_min = robot.bounding_radius + params.goal_radius + 1e-6
    r_max = 10.0 * robot.bounding_radius
    rng = np.random.default_rng(seed)
    ids = {p: i + 1 for i, p in enumerate(pats)}
    target = ids[(-1,) + (0,) * (robot.dim - 1)]
    nodes = []
    all_starts = [_samples(robot, full[i], samples, r_min, r_max, rng) for i in range(len(pats))]
    all_outcomes = _follow(robot, full, all_starts, twists, params.goal_radius, resolution)
    for i, p in enumerate(pats):
        F, T = wrench[i, :3], wrench[i, 3:]
        action = classify(F, T, scale)
        exact = not action.startswith("mixed")
        starts, outcomes = all_starts[i], all_outcomes[i]
        counts: dict = {}
        examples: dict = {}
        for o, g0 in zip(outcomes, starts):
            key = ids[o] if isinstance(o, tuple) else o
            counts[key] = counts.get(key, 0) + 1
            examples.setdefault(str(key), [round(float(x), 6) for x in g0[: robot.dim]])
        succ = sorted(counts, key=lambda k: (isinstance(k, str), k))
        nodes.append(StateNode(
            id=i + 1, pattern=p, faces=faces_of(p), lines=tuple(bool(x) for x in lines[i]),
            action=action, force=[float(x) for x in F], torque=[float(x) for x in T],
            twist=[float(x) for x in twists[i]], exact_motion=exact,
            successors=succ, successor_counts={str(k): v for k, v in counts.items()},
            successor_examples=examples))
    G = nx.DiGraph()
    G.add_nodes_from(n.id for n in nodes)
    for n in nodes:
        for s in n.successors:
            G.add_edge(n.id, s)
    states_only = G.subgraph([n.id for n in nodes]).copy()
    acyclic = nx.is_directed_acyclic_graph(states_only)
    bad_terminal = any(s in (WRONG, STUCK) for n in nodes for s in n.successors)
    early_goal = any(GOAL in n.successors for n in nodes if n.id != target)
    sinks_ok = all(n.id == target or any(isinstance(s, int) for s in n.successors) for n in nodes)
    target_ok = nodes[target - 1].successors == [GOAL]
    all_reach = acyclic and not bad_terminal and not early_goal and sinks_ok and target_ok
    longest = None
    if acyclic:
        longest = 0
        for n in nodes:
            if nx.has_path(states_only, n.id, target):
                for path in _longest_to(states_only, n.id, target):
                    longest = max(longest, path)
    unique = all(len(n.successors) == 1 for n in nodes)
    claim = None
    if controller.name == "3d-2sp" and robot.dim == 3:
        claim = paper_claim_3d_2sp(nodes, acyclic, all_reach, longest, unique)
    return SensingGraph(
        controller=controller.name, size=[int(x) for x in robot.extent[: robot.dim]], drag=params.drag,
        dim=robot.dim, target=target, states=nodes, acyclic=acyclic, all_reach_target=all_reach,
        max_path_length=longest, unique_paths=unique, samples_per_state=samples, resolution=resolution,
        empirical_states=[n.id for n in nodes if not n.exact_motion], paper_claim=claim)


def paper_claim_3d_2sp(nodes, acyclic, all_reach, longest, unique) -> dict:
    """Check the paper's statement about 3D-2SP's graph and say where it disagrees."""
    parts = {
        "acyclic": acyclic,
        "every path ends in the target": all_reach,
        "at most 8 transitions": longest is not None and longest <= 8,
        "unique path from every state": unique,
    }
    held = [k for k, v in parts.items() if v]
    failed = [k for k, v in parts.items() if not v]
    where = []
    for n in nodes:
        if len(n.successors) > 1:
            alts = "; ".join(f"-> {k} from {n.successor_counts[str(k)]} starts (e.g. goal at {n.successor_examples[str(k)]})"
                             for k in n.successors)
            where.append(f"state {n.id} (faces {'+'.join(map(str, n.faces))}, {n.action}) has {len(n.successors)} successors: {alts}")
    verdict = ("holds" if not failed else
               f"partly: {', '.join(held)} hold; {', '.join(failed)} does not") + f" (longest path {longest})"
    return {
        "statement": "the graph over the 26 states is acyclic, with a unique path from every state to "
                     "'only face 1 sees the goal', at most 8 transitions long",
        "parts": parts, "verdict": verdict, "where": where,
    }


def _longest_to(G, src, dst):
    """Lengths (edges) of the longest path from src to dst in a DAG."""
    import networkx as nx
    order = list(nx.topological_sort(G))
    best = {src: 0}
    for u in order:
        if u not in best:
            continue
        for w in G.successors(u):
            best[w] = max(best.get(w, -1), best[u] + 1)
    return [best[dst]] if dst in best else []


# ---------------------------------------------------------------- output
def to_dot(graph: SensingGraph) -> str:
    lines = [f'digraph "{graph.controller}" {{', "  rankdir=LR;"]
    for n in graph.states:
        label = f"{n.id}\\nfaces {'+'.join(map(str, n.faces))}\\n{n.action}"
        style = ', style=filled, fillcolor="#9fd39f"' if n.id == graph.target else ""
        lines.append(f'  s{n.id} [label="{label}"{style}];')
    for n in graph.states:
        for s in n.successors:
            dst = f"s{s}" if isinstance(s, int) else f'"{s}"'
            lines.append(f"  s{n.id} -> {dst};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def draw(graph: SensingGraph, path) -> None:
    """A Fig. 3-style picture: each state at the position of its sign pattern."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import networkx as nx

    G = nx.DiGraph()
    pos = {}
    for n in graph.states:
        p = list(n.pattern) + [0] * (3 - len(n.pattern))
        G.add_node(n.id)
        # oblique projection of the sign-pattern cube
        pos[n.id] = (p[0] + 0.45 * p[2], p[1] + 0.3 * p[2])
    terminals = {}
    for n in graph.states:
        for s in n.successors:
            if isinstance(s, int):
                G.add_edge(n.id, s)
            else:
                terminals.setdefault(s, []).append(n.id)
    for k, (label, srcs) in enumerate(terminals.items()):
        node = label
        G.add_node(node)
        pos[node] = (-2.1, 1.6 - 0.5 * k)
        for src in srcs:
            G.add_edge(src, node)
    fig, ax = plt.subplots(figsize=(9, 7))
    colours = ["#9fd39f" if n == graph.target else ("#f4a261" if isinstance(n, str) else "#cfe2f3") for n in G.nodes]
    nx.draw_networkx_nodes(G, pos, ax=ax, node_color=colours, node_size=650, edgecolors="#333333")
    faces = {n.id: "+".join(map(str, n.faces)) for n in graph.states}
    nx.draw_networkx_labels(G, pos, ax=ax, labels={n: (f"{n}\n{faces[n]}" if isinstance(n, int) else n.replace("-", "\n"))
                                                   for n in G.nodes}, font_size=7)
    nx.draw_networkx_edges(G, pos, ax=ax, arrows=True, arrowsize=14, connectionstyle="arc3,rad=0.12",
                           node_size=650, edge_color="#444444")
    ax.set_title(f"{graph.controller}: global sensing states of a {'x'.join(map(str, graph.size))} box "
                 f"(node: id, faces that see the goal; target {graph.target})\n"
                 f"acyclic={graph.acyclic}, every path ends in target={graph.all_reach_target}, "
                 f"longest path={graph.max_path_length}, unique paths={graph.unique_paths}", fontsize=10)
    ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
