"""Two shortcuts of the Boolean kernel against the independent oracle and the general path:

* line-gated controllers (pumps read no goal bit, lines monotone in the goal bits): blocked
  sight lines are settled only as far as the lines need them (kernels.gated_lines);
* controllers whose state bits copy their lines (3D-nonconvex): run by the Boolean kernel with
  the last step's lines as the state, the same trials as the stateful kernel.
"""
import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.controllers.boolean import from_text as parse_controller
from mhpsim.engine import kernels, oracle, plan as plan_mod, trials as trials_mod
from mhpsim.engine.plan import Plan, lines_monotone, memory_init, new_work, pumps_read_goal
from mhpsim.model.params import Params
from mhpsim.model.polycube import random_polycube
from mhpsim.model.robot import FACE_AXIS, FACE_SIGN, parse_shape_text
from mhpsim.physics.actuation import face_wrenches
from mhpsim.physics.sensing import face_offsets

CUP = parse_shape_text("XXX\nXXX\nXXX\n---\nXXX\nX.X\nXXX\n", name="cup")
TREE = random_polycube(150, 4)
TREE2D = random_polycube(60, 2, dim=2)


def _goals(robot, n, seed):
    """Body-frame goals around the robot: far, near, and grazing its bounding box."""
    g = np.random.default_rng(seed)
    u = g.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = robot.bounding_radius * g.choice([1.05, 1.5, 3.0, 12.0], size=(n, 1))
    goals = u * r
    if robot.dim == 2:
        goals[:, 2] = 0.0
    return np.ascontiguousarray(goals)


@pytest.mark.parametrize("name,robot", [("3d-5sp", TREE), ("3d-2sp", TREE), ("3d-synth", CUP), ("3d-5sp", CUP),
                                        ("2d-1sp", TREE2D), ("2d-2sp", TREE2D), ("3d-0sp", TREE), ("3d-nonconvex", TREE),
                                        ("2d-0sp", TREE2D)],
                         ids=lambda x: getattr(x, "name", str(x)))
def test_gated_lines_equal_the_oracles_lines_and_pumps(name, robot):
    ctl = controllers.get(name)
    p = Params(distance=20.0)
    pl = Plan(robot, ctl, p)
    # the shortcut where the pumps read no goal bit, the general path (for comparison) otherwise
    assert pl.control.lines_gated == (name not in ("3d-0sp", "3d-nonconvex", "2d-0sp", "3d-synth")) and len(pl.sense.occ_mod) > 0
    goals = _goals(robot, 400, robot.n_modules)
    n = len(goals)
    work = new_work(robot, pl.sense)
    count, lines, wrench = np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros((1, 6))
    got_l, got_c, got_w = np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros((n, 6))
    for b in range(n):          # noise-free, not recorded, one goal after another
        work.mem[1] = 0         # (3D-nonconvex: its state as if the lines had been off; the oracle's s = 0)
        kernels.sample_boolean_control(pl.sense, pl.geometry, pl.control, pl.noise, work, goals[b], np.uint64(0),
                                       np.zeros(1, np.int64), 0, count, lines, wrench, False)
        got_l[b], got_c[b], got_w[b] = lines[0], count[0], wrench[0]
    c, d = oracle.sense(robot, p, goals, 0, np.arange(n), 0)
    s = np.zeros(c.shape[:2] + (ctl.num_state,), bool) if ctl.num_state else None
    pumps, ref_lines, _ = oracle.boolean_act(robot, ctl, c, d, s)
    ref_code = (ref_lines.astype(np.int64) << np.arange(ctl.num_lines)).sum(axis=1)
    assert np.array_equal(got_l, ref_code)
    assert np.array_equal(got_c, pumps.sum(axis=1))
    assert np.allclose(got_w, pumps.astype(float) @ face_wrenches(robot, p), atol=1e-9)
    # some goals must have needed the sight lines: lines the occlusion-blind bound would get wrong
    blind_pumps, blind, _ = oracle.boolean_act(robot, ctl, c, _half_space(robot, goals), s)
    blind_code = (blind.astype(np.int64) << np.arange(ctl.num_lines)).sum(axis=1)
    assert (blind_code != ref_code).any() or (blind_pumps != pumps).any()


def _half_space(robot, goals):
    """(B, N, nf) the goal in front of each outer face's plane, occlusion ignored."""
    nf = robot.n_faces
    gn = goals[:, FACE_AXIS[:nf]] * FACE_SIGN[:nf]
    return (gn[:, None, :] > face_offsets(robot)[None]) & ~robot.contact[None]


def test_line_gated_detection():
    for name in ("3d-2sp", "3d-5sp", "3d-synth", "2d-1sp", "2d-2sp", "3d-0sp", "3d-nonconvex"):
        c = controllers.get(name)
        lt = c.memory_tables[0] if c.line_memory else c.line_table
        assert lines_monotone(lt, c.n_faces), name
    for name in ("3d-2sp", "3d-5sp", "2d-1sp", "2d-2sp"):
        c = controllers.get(name)
        assert not pumps_read_goal(c.pump_table, c.n_faces)
    for name in ("3d-0sp", "2d-0sp", "3d-synth"):
        c = controllers.get(name)
        assert pumps_read_goal(c.pump_table, c.n_faces)
    base = "name: t\ndim: 3\nb1 = d3 | d4\np1 = b1 ~c1\np2 = ~b1 ~c2\np3 = 0\np4 = 0\np5 = 0\np6 = 0\n"
    c = parse_controller(base)
    assert lines_monotone(c.line_table, c.n_faces) and not pumps_read_goal(c.pump_table, c.n_faces)
    c = parse_controller(base.replace("b1 = d3 | d4", "b1 = d3 ~d4"))          # occlusion could turn b1 on
    assert not lines_monotone(c.line_table, c.n_faces)
    c = parse_controller(base.replace("p1 = b1 ~c1", "p1 = b1 d1"))            # a pump reads a goal bit
    assert pumps_read_goal(c.pump_table, c.n_faces)


def _stateful_too(monkeypatch):
    monkeypatch.setattr(plan_mod, "line_memory_of", lambda ctl: None)
    trials_mod._PLANS.clear()


@pytest.mark.parametrize("robot", [CUP, TREE], ids=lambda r: r.name)
def test_line_memory_on_the_boolean_kernel_equals_the_stateful_kernel(robot, monkeypatch):
    ctl = controllers.get("3d-nonconvex")
    assert ctl.line_memory == (1, 2, 3, 4)
    p = Params(distance=3.0 * robot.bounding_radius, duration=120.0)
    assert Plan(robot, ctl, p).kind == "boolean"
    a = trials_mod.run_trials(robot, ctl, p, trials=10, seed=0)
    with monkeypatch.context() as m:
        _stateful_too(m)
        assert Plan(robot, ctl, p).kind == "stateful"
        b = trials_mod.run_trials(robot, ctl, p, trials=10, seed=0)
    trials_mod._PLANS.clear()
    for x, y in zip(a, b):
        for k in ("success", "reached", "time", "contact_faces", "pump_seconds"):
            assert x[k] == y[k], (k, x["trial"], x[k], y[k])
        assert x["final_distance"] == pytest.approx(y["final_distance"], abs=1e-9)


def test_line_memory_reads_the_last_steps_lines_from_its_initial_state():
    # p1 is on at a step iff line b1 was on at the step before; the state starts at 1
    src = ("name: mem\ndim: 3\nstate: m1=1\nm1' = b1\nb1 = d3\n"
           "p1 = m1 ~c1\np2 = 0\np3 = 0\np4 = 0\np5 = 0\np6 = 0\n")
    ctl = parse_controller(src)
    assert ctl.line_memory == (0,) and memory_init(ctl) == 1
    robot = CUP
    pl = Plan(robot, ctl, Params(distance=20.0))
    assert pl.kind == "boolean"
    work = new_work(robot, pl.sense, 0, memory_init(ctl))
    wrench = np.zeros((1, 6))
    rp, rd = np.zeros(pl.n_faces, bool), np.zeros(pl.n_faces, bool)
    seen = np.array([0.0, -40.0, 0.0])     # in front of the face-3 (-X2) faces: b1 on
    hidden = np.array([0.0, 40.0, 0.0])    # behind them: b1 off
    ons = []
    work.mem[0] = work.mem[1]
    for g in (hidden, hidden, seen, seen, hidden):
        c, ln = kernels.boolean_control_call(pl.sense, pl.geometry, pl.control, pl.noise, g, np.uint64(0),
                                             np.uint64(0), work, wrench[0], False, rp, rd)
        ons.append((c > 0, ln))
    assert [o for o, _ in ons] == [True, False, False, True, True]   # m1: 1 (initial), 0, 0, 1, 1
    assert [ln for _, ln in ons] == [0, 0, 1, 1, 0]


def test_a_line_memory_too_large_for_one_table_runs_on_the_stateful_kernel():
    # 8 lines and 8 state bits copying them: 2nf + M + S = 28 bits, above plan.MAX_MEMORY_BITS
    lines = [f"b{k} = d{k % 6 + 1}" for k in range(1, 9)]
    state = "state: " + " ".join(f"m{k}" for k in range(1, 9))
    copies = [f"m{k}' = b{k}" for k in range(1, 9)]
    pumps = ["p1 = m1 ~c1", "p2 = m8 ~c2", "p3 = 0", "p4 = 0", "p5 = 0", "p6 = 0"]
    ctl = parse_controller("\n".join(["name: wide", "dim: 3", state, *copies, *lines, *pumps]) + "\n")
    assert ctl.line_memory == tuple(range(8))
    assert 4 * 3 + 8 + 8 > plan_mod.MAX_MEMORY_BITS
    assert plan_mod.line_memory_of(ctl) is None
    assert Plan(CUP, ctl, Params(distance=20.0)).kind == "stateful"


@pytest.mark.parametrize("name", ["3d-5sp", "3d-nonconvex"])
def test_recorded_and_unrecorded_runs_agree_on_a_tree(name):
    """A recording takes the general path (every face's reading); the trials must not change."""
    ctl = controllers.get(name)
    p = Params(distance=3.0 * TREE.bounding_radius, duration=150.0)
    a = trials_mod.run_trials(TREE, ctl, p, trials=6, seed=4)
    out, rec = trials_mod.rollout(TREE, ctl, p, trials=6, seed=4, stride=7)
    for x, y in zip(a, out):
        for k in ("success", "reached", "time", "contact_faces", "pump_seconds"):
            assert x[k] == y[k], (k, x["trial"], x[k], y[k])


def _z(a, b):
    se = np.sqrt(a.var() / len(a) + b.var() / len(b))
    return 0.0 if se == 0 else abs(a.mean() - b.mean()) / se


def test_line_memory_with_noise_agrees_with_the_oracle_statistically():
    """3D-nonconvex under sensor and actuation noise on the Boolean kernel (its own draws) against
    the oracle's module-by-module evaluation with state: whole trials, two independent samples."""
    ctl = controllers.get("3d-nonconvex")
    p = Params(distance=8.0, duration=53.0, sensor_noise=0.3, actuation_noise=0.2)   # about half in time
    n = 60
    a = trials_mod.run_trials(CUP, ctl, p, trials=n, seed=5)
    b = trials_mod.run_trials(CUP, ctl, p, trials=n, seed=5, path="oracle")
    sa = np.array([x["success"] for x in a], float)
    sb = np.array([x["success"] for x in b], float)
    assert 0.1 < sb.mean() < 0.95, sb.mean()
    assert _z(sa, sb) < 4.0
    assert _z(np.array([x["pump_seconds"] for x in a]), np.array([x["pump_seconds"] for x in b])) < 4.0
