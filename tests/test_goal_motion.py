"""Moving goals (docs/model.md "Moving goals"): the engine against the oracle, the goal's
path against its closed forms and diffusion law, the face-1 touch rule against
contact_faces, waypoint records, and bad input."""
import json
import subprocess
import sys

import numpy as np
import pytest

import mhpsim
from mhpsim import controllers
from mhpsim.engine import kernels
from mhpsim.engine.plan import Plan
from mhpsim.engine.trials import rollout, run_trials
from mhpsim.errors import MhpsimError
from mhpsim.model.goal import parse, terminal_speed
from mhpsim.model.params import Params
from mhpsim.model.robot import Robot, box, parse_shape_text
from mhpsim.physics.contact import contact_faces

CUP = parse_shape_text("XXX\nXXX\nXXX\n---\nXXX\nX.X\nXXX\n", name="cup")
CORNER = Robot(np.array([(i, j, k) for i in range(3) for j in range(3) for k in range(2) if (i, j, k) != (0, 0, 0)]),
               dim=3, name="corner")
TEE = parse_shape_text("XXX\n.X.\n.X.", name="T", module_size=0.8)
KEYS = ("success", "reached", "time", "contact_faces", "waypoints_reached", "waypoint_times", "pump_seconds")
MOTIONS = ["linear:0.05", "linear:0.08:0,1,0", "circle:5:100", "circle:4:-80:xz", "random-walk:0.1:0.5",
           "waypoints:[[8,0,0],[8,8,0],[0,8,0]]"]


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for k in KEYS:
            assert x[k] == y[k], (k, x["trial"], x[k], y[k])


# every motion against the oracle on two robots/controllers, and every robot/controller on two motions
CASES = [("3d-2sp", box((3, 2, 3)), MOTIONS[0]), ("3d-0sp", box((3, 3, 3)), MOTIONS[1]), ("3d-5sp", CUP, MOTIONS[2]),
         ("centralized", box((3, 3, 2)), MOTIONS[3]), ("2d-1sp", box((4, 3)), MOTIONS[4]), ("2d-0sp", TEE, MOTIONS[5]),
         ("3d-5sp", CUP, MOTIONS[5]), ("centralized", box((3, 3, 2)), MOTIONS[4]), ("2d-1sp", box((4, 3)), MOTIONS[2]),
         ("3d-0sp", box((3, 3, 3)), MOTIONS[3]), ("2d-0sp", TEE, MOTIONS[0]), ("3d-2sp", box((3, 2, 3)), MOTIONS[1])]


@pytest.mark.parametrize("name,robot,motion", CASES, ids=lambda x: getattr(x, "name", str(x)[:24]))
def test_moving_goal_trials_identical_to_oracle(name, robot, motion):
    p = Params(distance=8.0, duration=100.0, goal_motion=motion)
    ctl = controllers.get(name)
    eng = run_trials(robot, ctl, p, trials=3, seed=3)
    _same(run_trials(robot, ctl, p, trials=3, seed=3, path="oracle"), eng)


def test_wrong_face_touch_ends_a_waypoint_course():
    # 3D-0SP often touches with another face: the course then ends there, as a single goal's trial would
    r, ctl = box((3, 3, 3)), controllers.get("3d-0sp")
    p = Params(distance=8.0, duration=300.0, goal_motion="waypoints:[[8,0,0],[8,9,0],[0,9,0]]")
    eng = run_trials(r, ctl, p, trials=12, seed=1)
    _same(run_trials(r, ctl, p, trials=12, seed=1, path="oracle"), eng)
    ended_early = [x for x in eng if x["reached"] and not x["success"]]
    assert ended_early and all(1 not in x["contact_faces"] for x in ended_early)
    assert all(x["waypoints_reached"] == len(x["waypoint_times"]) < 3 for x in ended_early)
    done = [x for x in eng if x["success"]]
    assert done and all(x["waypoint_times"][-1] == x["time"] and x["waypoints_reached"] == 3 for x in done)
    assert all(t1 < t2 for x in eng for t1, t2 in zip(x["waypoint_times"], x["waypoint_times"][1:]))


@pytest.mark.parametrize("robot", [box((4, 3, 2)), box((1, 1, 1)), CUP, CORNER, TEE, box((5, 2))], ids=lambda r: r.name)
def test_face1_rule_agrees_with_contact_faces(robot):
    geom = Plan(robot, controllers.get("3d-0sp" if robot.dim == 3 else "2d-0sp"), Params(distance=20.0)).geometry
    rng = np.random.default_rng(robot.n_modules)
    lo, hi = robot.bbox_body
    pts = rng.uniform(lo - 0.6, hi + 0.6, size=(4000, 3))
    # points on faces, edges and corners exactly, and at the contact radius off face 1
    snap = rng.random((4000, 3)) < 0.3
    pts = np.where(snap, np.where(rng.random((4000, 3)) < 0.5, lo, hi), pts)
    if robot.dim == 2:
        pts[:, 2] = rng.uniform(lo[2], hi[2], size=4000)
    radius = 0.5
    from mhpsim.engine.oracle import distance
    dist = distance(robot, pts)
    checked = 0
    for g, dd in zip(pts, dist):
        if not 0 < dd <= radius:
            continue
        checked += 1
        assert kernels.face1_touches(geom, g, radius) == (1 in contact_faces(robot, g)), g
    assert checked > 500


def test_goal_path_follows_its_closed_forms():
    r, ctl = box((3, 3, 3)), controllers.get("3d-0sp")
    D, T, dt = 40.0, 200.0, 0.1
    for spec in ("linear:0.2:0,3,4", "circle:7:50", "circle:7:-50:xz"):
        p = Params(distance=D, duration=T, goal_motion=spec)
        _, rec = rollout(r, ctl, p, trials=3, seed=2, stride=1)
        t = np.arange(rec.goal.shape[1]) * dt
        for b in range(3):
            v = rec.valid[b]
            g = rec.goal[b, v]
            if spec.startswith("linear"):
                want = np.array([D, 0, 0]) + 0.2 * t[v, None] * np.array([0, 0.6, 0.8])
            else:
                w = 2 * np.pi / (50.0 if ":-" not in spec else -50.0)
                e2 = np.array([0, 1.0, 0]) if spec.endswith(":50") else np.array([0, 0, 1.0])
                want = (np.array([D - 7, 0, 0]) + 7 * np.cos(w * t[v, None]) * np.array([1.0, 0, 0])
                        + 7 * np.sin(w * t[v, None]) * e2)
            np.testing.assert_allclose(g, want, atol=1e-9)


@pytest.mark.parametrize("dim", [3, 2])
def test_random_walk_speed_isotropy_and_heading_decorrelation(dim):
    # the goal path does not depend on the robot: a long trial that cannot reach it
    r = box((2, 2, 2)) if dim == 3 else box((2, 2))
    ctl = controllers.get("3d-0sp" if dim == 3 else "2d-0sp")
    speed, turn, dt = 0.5, 0.4, 0.1
    p = Params(distance=1e4, duration=30.0, drag=1e6, goal_motion=f"random-walk:{speed}:{turn}")
    _, rec = rollout(r, ctl, p, trials=400, seed=9, stride=1)
    assert rec.valid[:, :-1].all()
    g = rec.goal[:, :-1]                                        # the last step is a contact check only
    step = np.linalg.norm(np.diff(g, axis=1), axis=2)
    np.testing.assert_allclose(step, speed * dt, rtol=1e-9)
    u = np.diff(g, axis=1) / (speed * dt)                      # (n, T - 1, 3) headings
    if dim == 2:
        assert np.all(u[..., 2] == 0)
    assert np.abs(u[:, 0].mean(axis=0)).max() < 0.15           # uniform initial heading
    for lag in (10, 50, 150):                                   # <u(0).u(t)> = exp(-(dim - 1) turn^2 t / 2)
        c = (u[:, 0] * u[:, lag]).sum(1).mean()
        want = np.exp(-(dim - 1) * turn**2 * lag * dt / 2)
        assert abs(c - want) < 0.08, (lag, c, want)


def test_static_and_zero_speed_goals_give_the_same_trials():
    r, ctl = box((3, 3, 3)), controllers.get("3d-2sp")
    base = Params(distance=10.0, duration=200.0, sensor_noise=0.02, actuation_noise=0.05)
    ref = run_trials(r, ctl, base, trials=10, seed=5)
    for spec in ("linear:0:1,0,0", "linear:0", "random-walk:0:0"):
        got = run_trials(r, ctl, Params(**{**base.as_dict(), "goal_motion": spec}), trials=10, seed=5)
        _same(ref, got)
    assert all(x["goal_motion"] == "static" for x in ref)


def test_moving_goal_results_do_not_depend_on_batches_threads_or_recording():
    r, ctl = CUP, controllers.get("3d-2sp")
    p = Params(distance=9.0, duration=150.0, sensor_noise=0.05, goal_motion="random-walk:0.1:0.6")
    one = run_trials(r, ctl, p, trials=9, seed=4, threads=1)
    assert one == run_trials(r, ctl, p, trials=9, seed=4, threads=2, batch_size=4)
    rows, rec = rollout(r, ctl, p, trials=9, seed=4, stride=3)
    assert rows == one
    assert np.isfinite(rec.goal[rec.valid]).all()


def test_recorded_goal_agrees_with_oracle_capture():
    from mhpsim.engine import oracle
    from mhpsim.engine.trials import initial_quaternions
    r, ctl = CORNER, controllers.get("3d-5sp")
    p = Params(distance=10.0, duration=60.0, goal_motion="random-walk:0.2:0.5")
    _, rec = rollout(r, ctl, p, trials=3, seed=5, stride=4)
    got = {}

    def capture(k, slots, state, info):
        if k % 4 == 0:
            got[k] = (slots.copy(), info["goal"].copy())
    oracle.run(r, ctl, p, 5, np.arange(3), initial_quaternions(r, 5, np.arange(3)), capture=capture)
    assert got
    for k, (slots, goal) in got.items():
        np.testing.assert_allclose(rec.goal[slots, k // 4], goal, atol=1e-9)


def test_spec_round_trip_and_api():
    for spec in ["static", "linear:0.1", "linear:0.1:1,2,2", "circle:3:-20:xz", "random-walk:0.2:0.1",
                 "waypoints:[[10,0,0],[10,10,5]]"]:
        m = parse(spec)
        assert parse(m.spec) == m and Params(goal_motion=m) == Params(goal_motion=m.spec)
    assert parse("linear:1:1,2,2").direction == pytest.approx((1 / 3, 2 / 3, 2 / 3))
    assert parse("linear:1:3,4").direction == pytest.approx((0.6, 0.8, 0.0))
    assert terminal_speed(20.0) == pytest.approx(20**-0.5)
    df = mhpsim.run(mhpsim.box((3, 3, 3)), "3d-2sp", mhpsim.Params(distance=10, duration=100, goal_motion="linear:0.05"),
                    trials=3)
    assert df["goal_motion"].tolist() == ["linear:0.05"] * 3
    assert df["waypoints_reached"].dtype == np.int64 and isinstance(df["waypoint_times"][0], list)
    ro = mhpsim.rollout(mhpsim.box((3, 3, 3)), "3d-2sp", mhpsim.Params(distance=10, duration=100,
                                                                       goal_motion="circle:2:50"), trials=2, stride=5)
    assert ro.goal.shape == ro.pos.shape


@pytest.mark.parametrize("spec,words", [
    ("linear:-0.1", "speed must be >= 0"), ("circle:5:0", "period must be non-zero"), ("circle:0:10", "radius"),
    ("circle:5:10:yz", "plane"), ("random-walk:0.1:-1", "turning rate"), ("linear:0.1:0,0,0", "non-zero"),
    ("linear:inf", "finite"), ("linear", "expected linear"), ("spiral:1", "must be one of"),
    ("waypoints:", "needs a file"), ("waypoints:[]", "at least one"), ("waypoints:[[1,2,3,4]]", "2 or 3 numbers"),
    ("waypoints:[[1e300,0,0]]", "bad coordinate"), ("static:1", "takes no values")])
def test_bad_specs_name_the_problem(spec, words):
    with pytest.raises(MhpsimError, match=words):
        parse(spec)


def test_waypoint_files(tmp_path):
    csv = tmp_path / "c.csv"
    csv.write_text("# course\nx,y,z\n20,0,0\n20,20,0  # second\n")
    assert parse(f"waypoints:{csv}").waypoints == ((20.0, 0.0, 0.0), (20.0, 20.0, 0.0))
    js = tmp_path / "w.json"
    js.write_text(json.dumps({"waypoints": [[20, 0], [20, 20]]}))
    assert parse(f"waypoints:{js}").waypoints == ((20.0, 0.0, 0.0), (20.0, 20.0, 0.0))
    for text, words in [("", "empty"), ("1,2\nfoo,3\n", "line 2"), ("[[1,2]", "not valid JSON"), ("1,nan\n", "non-finite"),
                        ("{\"w\": 1}", "expected a list")]:
        f = tmp_path / "bad.txt"
        f.write_text(text)
        with pytest.raises(MhpsimError, match=words):
            parse(f"waypoints:{f}")
    with pytest.raises(MhpsimError, match="inside the robot"):
        Params(goal_motion="waypoints:[[20,0,0],[1,1,0]]").check_distance(box((4, 4, 4)))
    with pytest.raises(MhpsimError, match="z = 0"):
        Params(goal_motion="waypoints:[[20,0,3]]").check_distance(box((4, 4)))
    with pytest.raises(MhpsimError, match="xy"):
        Params(goal_motion="circle:3:10:xz").check_distance(box((4, 4)))


def test_cli_goal_motion_and_bad_input(tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "mhpsim", "run", "--size", "3", "3", "3", "--distance", "10",
                               "--duration", "80", "--trials", "2", *args], capture_output=True, text=True)
    ok = cli("--goal-motion", "linear:0.05", "--json")
    assert ok.returncode == 0, ok.stderr
    rows = [json.loads(x) for x in ok.stdout.splitlines()]
    assert all("waypoints_reached" in x and x["goal_motion"] == "linear:0.05" for x in rows)
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    for bad in ("linear:-1", "circle:3:0", f"waypoints:{empty}", f"waypoints:{tmp_path / 'none.csv'}",
                "waypoints:[[0,0,0]]"):
        res = cli("--goal-motion", bad)
        assert res.returncode == 2 and res.stdout == "" and len(res.stderr.strip().splitlines()) == 1, (bad, res.stderr)
        assert "Traceback" not in res.stderr


def test_pure_pursuit_capture_time_against_a_direct_simulation():
    from mhpsim.analysis.pursuit import capture_time, caught_fraction, largest_speed
    v, gap, dt = 1.0, 10.0, 1e-3
    for f, a in ((0.0, 0.0), (0.5, 0.0), (0.5, np.pi), (0.6, 1.0), (0.8, 2.5)):
        p, g = np.zeros(2), np.array([gap, 0.0])
        vg = f * v * np.array([np.cos(a), np.sin(a)])
        t = 0.0
        while np.linalg.norm(g - p) > 1e-2 and t < 1e3:
            p += dt * v * (g - p) / np.linalg.norm(g - p)
            g += dt * vg
            t += dt
        assert t == pytest.approx(float(capture_time(gap, v, f, np.cos(a))), rel=5e-3), (f, a)
    assert caught_fraction(gap, v, 0.5, 1e9) == 1.0 and caught_fraction(gap, v, 1.0, 1e9) == 0.0
    f90 = largest_speed(gap, v, 30.0, 0.9)
    assert caught_fraction(gap, v, f90, 30.0) == pytest.approx(0.9, abs=1e-6)


def test_moving_goal_study_claims_and_figure(tmp_path):
    from mhpsim.studies.catalog import GOAL_SPEEDS
    from mhpsim.studies.figures import plot_goal_speed, summary_table
    from mhpsim.studies.report import FAILS, HOLDS, grade_tables
    claims_moving_goal = lambda df, _summ: grade_tables({"moving-goal": df})      # noqa: E731
    from mhpsim.studies.runner import builtin, run_study
    full = builtin("moving-goal")
    assert [s["label"] for s in full.settings][:len(GOAL_SPEEDS)] == [f"linear {f:g} v_inf" for f in GOAL_SPEEDS]
    assert set(full.controllers) == {"3d-0sp", "3d-2sp", "3d-5sp", "centralized"}
    st = full.with_(settings=[full.settings[i] for i in (0, 5, 7)], controllers=["3d-5sp", "centralized"], trials=6)
    df = run_study(st, tmp_path / "mg", workers=1, quiet=True)
    assert {"goal_speed", "goal_speed_vinf", "waypoints_reached"} <= set(df.columns)
    assert sorted(df.groupby("setting")["goal_speed_vinf"].first().round(9)) == [0.0, 0.5, 0.9]
    claims = claims_moving_goal(df, summary_table(df))
    assert [c.verdict for c in claims[:2]] == [HOLDS, HOLDS]
    assert claims[2].verdict == "not measured"          # the speed-0 identity needs the distance study
    # a controller that caught every goal up to 0.9 v_inf would beat pure pursuit: the claim must fail
    cheat = df.assign(success=True)
    assert claims_moving_goal(cheat, summary_table(cheat))[0].verdict == FAILS
    # success rising with speed must fail the monotonicity claim
    rising = df.assign(success=df["goal_speed_vinf"] > 0)
    assert claims_moving_goal(rising, summary_table(rising))[1].verdict == FAILS
    assert plot_goal_speed(df, st, tmp_path).exists()


def test_study_file_goal_motion_waypoints_are_stored_inline(tmp_path):
    from mhpsim.studies.runner import load_toml
    wp = tmp_path / "course.csv"
    wp.write_text("30,0,0\n30,30,0\n")
    toml = tmp_path / "s.toml"
    toml.write_text(f'name = "c"\ncontrollers = ["3d-2sp"]\ntrials = 2\n[base]\nsize = [3, 3, 3]\n'
                    f'[[settings]]\ngoal_motion = "waypoints:{wp}"\n[[settings]]\ngoal_motion = "linear:-1"\n')
    with pytest.raises(MhpsimError, match="speed must be >= 0"):
        load_toml(toml)
    toml.write_text(toml.read_text().replace('goal_motion = "linear:-1"', 'goal_motion = "circle:5:100"'))
    st = load_toml(toml)
    assert st.settings[0]["goal_motion"] == "waypoints:[[30.0, 0.0, 0.0], [30.0, 30.0, 0.0]]"


def test_waypoint_entries_are_limited():
    pts = [[20.0 + i, 0.0, 0.0] for i in range(2000)]
    p = Params(goal_motion="waypoints:" + json.dumps(pts), duration=1.0)
    with pytest.raises(MhpsimError, match="waypoint times exceed"):
        run_trials(box((3, 3, 3)), controllers.get("3d-2sp"), p, trials=6000)
