import json

import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.model import rotation as rot
from mhpsim.analysis.graph import GOAL, STUCK, WRONG, sensing_graph
from mhpsim.cli import main
from mhpsim.engine.oracle import distance
from mhpsim.controllers import from_text
from mhpsim.model.robot import box
from mhpsim.model.params import Params
from mhpsim.physics.quasistatic import terminal_twist
from mhpsim.engine.probe import control_at
from mhpsim.analysis.states import patterns
from mhpsim.physics.drag import drag_wrench
from mhpsim.engine import oracle
from mhpsim.engine.trials import run_trials


@pytest.fixture(scope="module")
def graph_3d_2sp():
    return sensing_graph(controllers.get("3d-2sp"), box((3, 4, 5)), samples=60)


def test_26_and_8_states():
    assert len(patterns(3)) == 26 and len(patterns(2)) == 8


def test_3d_2sp_graph_matches_paper_except_uniqueness(graph_3d_2sp):
    g = graph_3d_2sp
    assert len(g.states) == 26
    assert g.acyclic and g.all_reach_target and g.max_path_length == 8
    assert g.state(g.target).successors == [GOAL]
    assert g.state(g.target).action == "translate -X1"
    # the states where the goal is behind the robot and beside face 5 or 6 split
    split = {n.id: n.faces for n in g.states if len(n.successors) > 1}
    assert sorted(split.values()) == [(2, 5), (2, 6)]
    assert not g.unique_paths
    assert "unique path from every state does not" in g.paper_claim["verdict"]
    for n in g.states:
        if n.id != g.target:
            assert n.action.startswith("rotate about +X")      # CCW rotations only


def test_2d_graphs():
    g1 = sensing_graph(controllers.get("2d-1sp"), box((5, 3)), samples=80)
    assert g1.acyclic and g1.all_reach_target and g1.unique_paths and g1.max_path_length == 7
    g2 = sensing_graph(controllers.get("2d-2sp"), box((5, 3)), samples=80)
    assert g2.acyclic and g2.all_reach_target and g2.max_path_length == 4
    assert {n.action for n in g2.states if n.id != g2.target} == {"rotate about +X3", "rotate about -X3"}


def test_broken_controllers_are_caught():
    # always backs up (face 1 pumps, the robot moves towards +X1): face 2 hits the goal
    back = from_text("dim: 2\np1 = ~c1\np2 = 0\np3 = 0\np4 = 0\n", name="back")
    g = sensing_graph(back, box((4, 4)), samples=60)
    assert not g.all_reach_target and WRONG in g.state(7).successors
    # always goes forward: a goal behind the robot is left behind for ever
    push = from_text("dim: 2\np1 = 0\np2 = ~c2\np3 = 0\np4 = 0\n", name="push")
    g = sensing_graph(push, box((4, 4)), samples=60)
    assert not g.all_reach_target and g.state(7).successors == [STUCK]
    assert g.state(g.target).successors == [GOAL]


def test_json_dot_png(tmp_path, capsys):
    dot, png = tmp_path / "g.dot", tmp_path / "g.png"
    rc = main(["analyze", "2d-1sp", "--size", "4", "3", "--samples", "40", "--json", "--dot", str(dot), "--png", str(png)])
    out = capsys.readouterr().out
    assert rc == 0
    d = json.loads(out)
    for key in ("controller", "size", "states", "acyclic", "all_reach_target", "max_path_length", "unique_paths"):
        assert key in d
    assert {"id", "faces", "action", "force", "torque", "successors"} <= set(d["states"][0])
    assert dot.read_text().startswith('digraph "2d-1sp"') and "s1 ->" in dot.read_text()
    from matplotlib.image import imread
    img = imread(png)
    assert img.shape[0] > 300 and img.shape[1] > 300
    # the target node is drawn in green
    green = (np.abs(img[..., 0] - 0x9f / 255) < 0.02) & (np.abs(img[..., 1] - 0xd3 / 255) < 0.02)
    assert green.sum() > 200
    assert main(["analyze", "2d-1sp", "--size", "4", "3", "3"]) == 2


def test_terminal_twist_balances_wrench():
    r = box((3, 4, 5))
    rng = np.random.default_rng(0)
    w = rng.normal(size=(20, 6))
    tw = terminal_twist(r, 20.0, w)
    res = drag_wrench(r, 20.0, tw[:, :3], tw[:, 3:]) + w
    assert np.abs(res).max() < 1e-9 * np.abs(w).max()


@pytest.mark.parametrize("name,size,cd", [
    ("3d-2sp", (4, 4, 4), 20.0), ("3d-2sp", (3, 2, 5), 5.0), ("3d-2sp", (2, 3, 2), 100.0),
    ("2d-1sp", (5, 3), 20.0), ("2d-1sp", (2, 6), 3.0), ("2d-1sp", (1, 2), 80.0),
])
def test_theorems_2_and_3_quasi_static_always_succeeds(name, size, cd):
    r = box(size)
    p = Params(drag=cd, distance=r.bounding_radius + 3.0, duration=4000.0, quasi_static=True)
    rows = run_trials(r, controllers.get(name), p, trials=500, seed=11)
    assert all(row["success"] for row in rows)


@pytest.mark.parametrize("name", controllers.names())
def test_corollary_1_single_module_never_rotates(name):
    ctl = controllers.get(name)
    r = box((1, 1) if ctl.dim == 2 else (1, 1, 1))
    p = Params(distance=5.0, duration=30.0, quasi_static=True)
    rng = np.random.default_rng(1)
    q0 = rot.from_uniforms(rng.random((40, 3))) if ctl.dim == 3 else rot.from_heading(rng.uniform(-3, 3, 40))
    seen = []
    oracle.run(r, ctl, p, 0, np.arange(40), q0,
               capture=lambda k, t, s, info: seen.append((t.copy(), s.quat.copy(), s.omega.copy())))
    assert len(seen) == 300                                    # records k = 0..299
    for t, q, w in seen:
        assert np.all(w == 0)                                  # no angular velocity, ever
        assert np.all(np.abs(np.abs((q * q0[t]).sum(1)) - 1) < 1e-12)   # same orientation


def test_theorem_1_random_boxes():
    rng = np.random.default_rng(5)
    for _ in range(40):
        dim = rng.choice([2, 3])
        size = tuple(int(x) for x in rng.integers(1, 9, dim))
        r = box(size, module_size=float(rng.uniform(0.1, 2)))
        g = rng.normal(size=(300, 3)) * r.half_extent * rng.uniform(1, 6)
        if dim == 2:
            g[:, 2] = 0
        g = g[distance(r, g) > 0]
        vis = control_at(r, controllers.get("3d-0sp" if dim == 3 else "2d-0sp"), g).d     # the engine's readings
        faces = r.ext_face[r.ext_active]
        whole = np.stack([vis[:, faces == j].all(axis=1) for j in range(r.n_faces)], axis=1)
        assert whole.any(axis=1).all()


def test_compiled_follower_steps_as_the_numpy_rk4_and_detects_the_same_events():
    # the sensing graph follows each start with a compiled RK4 step (analysis.graph._rk4_into) that
    # must give the bits of the NumPy step (_rk4) it replaced, and its event test (state left or
    # goal touched) must agree with _pattern_of and the engine's goal distance
    from mhpsim.analysis import graph
    from mhpsim.engine.plan import geometry
    from mhpsim.engine.probe import goal_distance
    from numba import njit

    rng = np.random.default_rng(11)
    n = 2000
    g, v, w = rng.normal(size=(n, 3)) * 5, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 0.3
    dt = rng.uniform(1e-4, 2.0, n)
    ref = graph._rk4(g, v, w, dt)

    @njit
    def steps(g, v, w, dt, out):
        for i in range(g.shape[0]):
            out[i, 0], out[i, 1], out[i, 2] = graph._rk4_into(g[i, 0], g[i, 1], g[i, 2], v[i, 0], v[i, 1], v[i, 2],
                                                              w[i, 0], w[i, 1], w[i, 2], dt[i])
    got = np.zeros((n, 3))
    steps(g, v, w, dt, got)
    assert np.array_equal(got, ref)

    r = box((3, 4, 5))
    geom, half = geometry(r), np.ascontiguousarray(r.half_extent, dtype=float)
    pat = np.ascontiguousarray(graph._pattern_of(r, g[::-1]), dtype=np.int64)     # patterns of other points
    radius = 0.5

    @njit
    def events(geom, half, pat, x, out):
        for i in range(x.shape[0]):
            out[i] = graph._event(geom, half, 3, pat, i, x[i], radius)
    got_ev = np.zeros(n, np.bool_)
    events(geom, half, pat, np.ascontiguousarray(g), got_ev)
    want = np.any(graph._pattern_of(r, g) != pat, axis=1) | (goal_distance(r, g) <= radius)
    assert np.array_equal(got_ev, want) and 0 < want.sum() < n
