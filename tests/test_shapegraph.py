"""The sensing-state graph of any shape (issue #13 item 4): mhpsim.analysis.shapegraph.

Checked against the independent box analysis (slab sign patterns, not engine sensing
bits), the MHP journal's 2D theorem (orthogonally convex robots under 2D-0SP reach the
goal), the quasi-static trap kinds, and the CLI's errors.
"""
import json

import pytest

import mhpsim
from mhpsim.analysis.graph import GOAL, WRONG, sensing_graph
from mhpsim.analysis.shapegraph import OUTCOMES, shape_graph
from mhpsim.analysis.states import patterns
from mhpsim.cli import main
from mhpsim.controllers import from_text
from mhpsim.errors import MhpsimError
from mhpsim.model.library import resolve
from mhpsim.model.params import Params
from mhpsim.model.robot import box


def _pattern(faces, dim):
    p = [0] * dim
    for f in faces:
        p[(f - 1) // 2] = -1 if f % 2 == 1 else 1
    return tuple(p)


@pytest.mark.parametrize("name, size", [("2d-1sp", [5, 3]), ("3d-2sp", [3, 3, 3])])
def test_on_a_box_every_state_and_edge_is_one_of_the_slab_graph(name, size):
    """On a box the engine's sensing bits group the goal into the slab sign patterns: every
    state met is a pattern whose outer faces all see the goal, and every edge and ending
    met is one the box analysis (slab patterns, its own sampling) finds as well."""
    ctl, robot = mhpsim.controller(name), box(size)
    params = Params(distance=4.0 * robot.bounding_radius, duration=1200.0)
    sg = shape_graph(ctl, robot, params, starts=40, resolution=0.1, seed=3)
    bg = sensing_graph(ctl, robot, params, samples=200, seed=1)
    ids = {p: i + 1 for i, p in enumerate(patterns(robot.dim))}
    full_face = {1: size[1] * (size[2] if len(size) == 3 else 1), 3: size[0] * (size[2] if len(size) == 3 else 1)}
    full_face[2], full_face[4] = full_face[1], full_face[3]
    if len(size) == 3:
        full_face[5] = full_face[6] = size[0] * size[1]
    box_of = {}
    for s in sg.states:
        assert s.seeing and all(n == full_face[f] for f, n in s.seeing.items()), s.seeing
        box_of[s.id] = ids[_pattern(s.faces, robot.dim)]
    assert len(set(box_of.values())) == len(box_of)          # one state per pattern
    name_of = {"reaches": GOAL, "wrong-face": WRONG}
    for s in sg.states:
        allowed = set(bg.state(box_of[s.id]).successors)
        for k in s.successors:
            mapped = box_of[k] if isinstance(k, int) else name_of.get(k, k)
            assert mapped in allowed, (s.id, s.faces, k, allowed)
    assert sum(sg.outcomes.values()) == 40


@pytest.mark.parametrize("shape_name", ["diamond2", "box2-8x6"])
def test_journal_theorem_orthogonally_convex_2d_robots_reach_the_goal_under_2d_0sp(shape_name):
    robot = resolve(shape_name)
    g = shape_graph(mhpsim.controller("2d-0sp"), robot, Params(distance=60.0, duration=1500.0), starts=60,
                    resolution=0.1, seed=0)
    assert g.orthoconvex
    assert g.outcomes["reaches"] + g.outcomes["wrong-face"] == 60, g.outcomes      # every start touches the goal


def test_the_trap_kinds_stops_recedes_and_a_shape_failure():
    robot = resolve("l2")
    params = Params(distance=60.0, duration=1500.0)
    never = "".join(f"p{i} = c{i} ~c{i}\n" for i in range(1, 5))
    idle = from_text("name: idle\ndim: 2\n" + never)                  # never pumps
    g = shape_graph(idle, robot, params, starts=10)
    assert g.outcomes["stops"] == 10 and g.predicted_success == 0.0
    assert g.traps and g.traps[0]["outcome"] == "stops" and g.no_way_to_goal == sorted(s.id for s in g.states)
    away = from_text("name: away\ndim: 2\n" + never.replace("p2 = c2 ~c2", "p2 = ~c2"))  # face 2 always pumps
    g = shape_graph(away, robot, params, starts=10)
    assert set(k for k, v in g.outcomes.items() if v) <= {"recedes", "wrong-face", "reaches"}
    assert g.outcomes["recedes"] > 0
    # 2D-0SP on the L: faces that see the goal past the robot's own arm pull it onto another face
    g = shape_graph(mhpsim.controller("2d-0sp"), robot, params, starts=40, resolution=0.1)
    assert g.outcomes["wrong-face"] > 0 and any(t["outcome"] == "wrong-face" for t in g.traps)
    assert g.outcomes["reaches"] + g.outcomes["wrong-face"] == 40
    d = json.loads(json.dumps(g.as_dict()))
    assert set(d["outcomes"]) == set(OUTCOMES) and d["states"][0]["faces"]


def test_same_seed_same_graph_and_errors():
    robot, ctl = resolve("u2"), mhpsim.controller("2d-1sp")
    params = Params(distance=50.0, duration=1000.0)
    a = shape_graph(ctl, robot, params, starts=12, seed=5).as_dict()
    b = shape_graph(ctl, robot, params, starts=12, seed=5).as_dict()
    assert a == b
    with pytest.raises(MhpsimError, match="3D"):
        shape_graph(mhpsim.controller("3d-2sp"), robot, params)
    with pytest.raises(MhpsimError, match="starts"):
        shape_graph(ctl, robot, params, starts=0)
    with pytest.raises(MhpsimError, match="resolution"):
        shape_graph(ctl, robot, params, resolution=0.0)
    with pytest.raises(MhpsimError, match="distance"):
        shape_graph(ctl, robot, Params(distance=1.0))


def test_cli_analyze_shape(tmp_path, capsys):
    assert main(["analyze", "2d-0sp", "--shape", "l2", "--samples", "20", "--pictures", str(tmp_path / "p")]) == 0
    out = capsys.readouterr().out
    assert "sensing states met" in out and "trap: wrong-face" in out
    pics = sorted((tmp_path / "p").glob("trap-*.png"))
    assert pics and all(p.stat().st_size > 1000 for p in pics)
    assert main(["analyze", "2d-1sp", "--shape", "u2", "--samples", "10", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["starts"] == 10 and d["robot"] == "u2" and 0.0 <= d["predicted_success"] <= 1.0
    for argv, words in [(["analyze", "3d-2sp", "--shape", "l2"], "2D"),
                        (["analyze", "2d-0sp", "--shape", "l2", "--size", "3", "3"], "not both"),
                        (["analyze", "2d-0sp", "--shape", "l2", "--samples", "20001"], "--samples"),
                        (["analyze", "2d-0sp", "--shape", "l2", "--resolution", "20"], "--resolution"),
                        (["analyze", "2d-0sp", "--shape", "nosuch"], "unknown shape"),
                        (["analyze", "2d-0sp", "--shape", "l2", "--png", str(tmp_path / "g.png")], "--png"),
                        (["analyze", "2d-0sp", "--distance", "50"], "--shape"),
                        (["analyze", "2d-0sp", "--shape", "l2", "--distance", "2"], "distance")]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (argv, err)
    assert not (tmp_path / "g.png").exists()
