import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.analysis.graph import GOAL, sensing_graph
from mhpsim.model.robot import box
from mhpsim.model.params import Params
from mhpsim.analysis.states import TARGET_3D, patterns, representative_goal, wrench_at
from mhpsim.engine.trials import run_trials

CANDIDATES = "src/mhpsim/controllers/data/candidates/"


def intended(lines):
    b2, b3, b4, b5, b6 = lines
    yaw = 1 if (b3 or (b2 and not (b4 or b5 or b6))) else (-1 if b4 else 0)
    pitch = 1 if b6 else (-1 if b5 else 0)
    return yaw, pitch


@pytest.mark.parametrize("size", [(10, 10, 10), (3, 4, 5), (2, 2, 2), (5, 2, 3)])
def test_3d_5sp_no_unintended_translation_or_rotation(size):
    r = box(size)
    ctl = controllers.get("3d-5sp")
    assert ctl.num_lines == 5 and ctl.line_names == ("b2", "b3", "b4", "b5", "b6")
    pats = patterns(3)
    w, _, lines = wrench_at(r, ctl, np.stack([representative_goal(r, p) for p in pats]))
    fp = Params().thrust(r)
    for p, wi, li in zip(pats, w, lines):
        force, torque = wi[:3], wi[3:]
        # convex robot: opposite faces never both see the goal
        assert not (li[1] and li[2]) and not (li[3] and li[4])
        if p == TARGET_3D:
            assert not li.any() and np.abs(torque).max() < 1e-12
            np.testing.assert_allclose(force, [-fp * size[1] * size[2], 0, 0])
            continue
        assert np.abs(force).max() < 1e-12                 # rotation only: no translation leaks
        assert abs(torque[0]) < 1e-12                        # never about X1 (roll)
        yaw, pitch = intended(li)
        assert np.sign(np.round(torque[2], 9)) == yaw
        assert np.sign(np.round(torque[1], 9)) == pitch


def test_3d_5sp_graph_and_quasi_static():
    g = sensing_graph(controllers.get("3d-5sp"), box((3, 4, 5)), samples=60)
    assert g.acyclic and g.all_reach_target and g.max_path_length <= 4
    assert g.state(g.target).successors == [GOAL]
    r = box((4, 3, 5))
    p = Params(distance=r.bounding_radius + 3, duration=3000.0, quasi_static=True)
    assert all(row["success"] for row in run_trials(r, controllers.get("3d-5sp"), p, trials=300, seed=2))


def test_candidates_load_and_differ():
    rt = controllers.get(CANDIDATES + "3d-5sp-rt.ctl")
    tr = controllers.get(CANDIDATES + "3d-5sp-tr.ctl")
    shipped = controllers.get("3d-5sp")
    np.testing.assert_array_equal(rt.pump_table, shipped.pump_table)
    np.testing.assert_array_equal(rt.line_table, shipped.line_table)
    assert (rt.pump_table != tr.pump_table).any()


def test_3d_5sp_default_setting_runs_and_succeeds():
    rows = run_trials(box((10, 10, 10)), controllers.get("3d-5sp"), Params(), trials=10, seed=0)
    assert all(r["success"] for r in rows)
