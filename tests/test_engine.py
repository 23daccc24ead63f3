"""The engine against the independent NumPy oracle (mhpsim.engine.oracle)."""
import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.engine import kernels, oracle, plan as plan_mod, rng
from mhpsim.engine.plan import Plan, TableControl, TableSense, new_work, table_work, view
from mhpsim.engine.trials import initial_quaternions, rollout, run_trials
from mhpsim.model.params import Params
from mhpsim.model.robot import Robot, box, parse_shape_text
from mhpsim.physics.actuation import face_wrenches
from mhpsim.physics.drag import drag_wrench, drag_wrench_reference

KEYS = ("success", "reached", "time", "contact_faces", "contact_region", "q0", "pump_seconds")

CORNER = Robot(np.array([(i, j, k) for i in range(3) for j in range(3) for k in range(2) if (i, j, k) != (0, 0, 0)]),
               dim=3, name="corner")
CUP = parse_shape_text("XXX\nXXX\nXXX\n---\nXXX\nX.X\nXXX\n", name="cup")
TEE = parse_shape_text("XXX\n.X.\n.X.", name="T", module_size=0.8)
ELL3 = parse_shape_text("XX\nX.\n---\nX.\n..", name="L3")
#: eight modules: the centre of mass on the half-lattice, so its pump sums are exact (the integer
#: path), and a notch, so some steps have blocked sight lines (the float path)
U8 = Robot(np.array([(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0), (2, 1, 0), (0, 2, 0), (2, 2, 0), (1, 0, 1)]), dim=3,
           name="U8")


def _compare(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for k in KEYS:
            assert x[k] == y[k], (k, x["trial"], x[k], y[k])
        assert x["final_distance"] == pytest.approx(y["final_distance"], abs=1e-6)


@pytest.mark.parametrize("robot", [box((10, 10, 10)), box((3, 4, 5), module_size=0.7), box((1, 1, 1)), box((7, 3)),
                                   box((24, 24, 24)), CORNER, CUP, TEE, ELL3], ids=lambda r: r.name)
def test_closed_form_drag_equals_face_by_face(robot):
    g = np.random.default_rng(robot.n_modules)
    B = 300
    v = g.normal(size=(B, 3)) * g.choice([1e-3, 1, 30], size=(B, 1))
    w = g.normal(size=(B, 3)) * g.choice([0, 1e-4, 1, 10], size=(B, 1))
    w[:20] = 0                                  # pure translation
    w[20:40, 1:] = 0                            # rotation about X1 only
    v[40:60] = 0                                # pure rotation
    v[60:70, 1:] = 0
    w[60:70, :2] = 0                            # mixed, zero line parallel to a grid axis
    if robot.dim == 2:
        v[:, 2] = 0
        w[:, :2] = 0
    ref = drag_wrench_reference(robot, 17.0, v, w)
    fast = drag_wrench(robot, 17.0, v, w)
    scale = np.maximum(np.abs(ref).max(axis=1, keepdims=True), 1e-300)
    assert np.all(np.abs(fast - ref) <= 1e-9 * scale)


@pytest.mark.parametrize("name,robot", [("3d-0sp", box((4, 3, 2))), ("3d-2sp", box((3, 2, 4))),
                                        ("3d-5sp", box((3, 3, 2))), ("centralized", box((4, 3, 2))),
                                        ("3d-2sp", CORNER), ("3d-5sp", CUP), ("3d-0sp", ELL3), ("centralized", CUP),
                                        ("2d-0sp", box((5, 4))), ("2d-1sp", TEE), ("2d-2sp", box((4, 6))),
                                        ("2d-centralized", TEE), ("3d-0sp", U8), ("centralized", U8)],
                         ids=lambda x: getattr(x, "name", x))
@pytest.mark.parametrize("pa", [0.0, 0.2])
def test_noise_free_and_actuation_noise_trials_identical_to_oracle(name, robot, pa):
    p = Params(distance=10.0, duration=100.0, actuation_noise=pa)
    ctl = controllers.get(name)
    eng = run_trials(robot, ctl, p, trials=6, seed=4)
    ref = run_trials(robot, ctl, p, trials=6, seed=4, path="oracle")
    assert {x["path"] for x in eng} == {"engine"}
    assert pa > 0 or any(x["reached"] for x in ref)
    _compare(ref, eng)


def test_quasi_static_identical_to_oracle():
    r, ctl = box((3, 2, 3)), controllers.get("3d-2sp")
    p = Params(distance=r.bounding_radius + 3.0, duration=300.0, quasi_static=True)
    _compare(run_trials(r, ctl, p, trials=6, seed=2, path="oracle"), run_trials(r, ctl, p, trials=6, seed=2))


def test_table_and_class_evaluation_agree(monkeypatch):
    """The tabulated noise-free evaluation and the per-step class evaluation are the same function."""
    r, ctl = CORNER, controllers.get("3d-5sp")
    p = Params(distance=10.0, duration=100.0, sensor_noise=0.05)
    assert Plan(r, ctl, p).control.has_table
    with_table = run_trials(r, ctl, p, trials=8, seed=1)
    monkeypatch.setattr(plan_mod, "MAX_TABLE", 0)
    monkeypatch.setattr(plan_mod, "_CONTROL", {})       # the kept tables were built with a table
    from mhpsim.engine import trials as trials_mod
    trials_mod._PLANS.clear()
    assert not Plan(r, ctl, p).control.has_table
    assert run_trials(r, ctl, p, trials=8, seed=1) == with_table
    trials_mod._PLANS.clear()


@pytest.mark.parametrize("name,robot,kw", [("3d-2sp", box((4, 3, 3)), {}), ("3d-0sp", box((2, 3, 2)), {}),
                                           ("2d-1sp", box((5, 3)), {}),
                                           ("3d-5sp", box((3, 3, 3)), dict(goal_motion="circle:3:200"))],
                         ids=lambda x: getattr(x, "name", x))
def test_the_table_kernel_runs_the_same_trials_as_the_general_one(name, robot, kw):
    """kernels.run_table and, for a goal that stays, run_table_static (picked for a table-only plan with
    dynamics and no recording, so that such a run compiles no noise, sight-line, recording or drag-column
    code, and the static one no moving-goal code) give every output of kernels.run_boolean bit for bit;
    recorded, noisy, quasi-static and non-box plans get run_boolean."""
    ctl = controllers.get(name)
    p = Params(distance=robot.bounding_radius + 6.0, duration=150.0, **kw)
    pl = Plan(robot, ctl, p)
    table = kernels.run_table if kw else kernels.run_table_static      # a moving goal, or one that stays
    assert pl.kernel_for(0) is table and pl.kernel_for(5) is kernels.run_boolean
    idx = np.arange(9)
    q0 = initial_quaternions(robot, 4, idx)
    outs = []
    for kern in (kernels.run_table, kernels.run_table_static, kernels.run_boolean):
        if kern is kernels.run_table_static and kw:
            continue
        out, rec = pl.new_out(len(idx)), pl.new_rec(len(idx), 0)
        if kern is kernels.run_boolean:
            kern(pl.body, pl.motion, pl.drag, pl.axis_res, pl.geometry, pl.sense, pl.control, pl.noise,
                 *pl.new_works(), np.uint64(4), idx, q0, out, rec)
        else:
            kern(pl.body, pl.motion, pl.drag, pl.geometry, view(TableSense, pl.sense), view(TableControl, pl.control),
                 table_work(pl.new_works()[0]), np.uint64(4), idx, q0, out)
        outs.append(out)
    assert outs[0].done_step.min() > 0
    for o in outs[1:]:
        for name_, a in outs[0]._asdict().items():
            np.testing.assert_array_equal(a, getattr(o, name_), err_msg=name_)
    for other in (Params(distance=p.distance, sensor_noise=0.1), Params(distance=p.distance, actuation_noise=0.1),
                  Params(distance=p.distance, quasi_static=True)):
        assert Plan(robot, ctl, other).kernel_for(0) is kernels.run_boolean
    assert Plan(CORNER, controllers.get("3d-2sp"), Params(distance=10.0)).kernel_for(0) is kernels.run_boolean


def _z(a, b):
    se = np.sqrt(a.var() / len(a) + b.var() / len(b))
    return 0.0 if se == 0 else abs(a.mean() - b.mean()) / se


@pytest.mark.parametrize("name,robot,ps,pa,contact", [
    ("3d-2sp", box((3, 2, 3)), 0.2, 0.1, False), ("3d-0sp", box((3, 3, 3)), 0.1, 0.0, False),
    ("3d-5sp", CORNER, 0.3, 0.2, False), ("2d-1sp", box((4, 3)), 0.25, 0.1, False),
    ("3d-2sp", CUP, 0.15, 0.0, True), ("2d-2sp", TEE, 0.3, 0.0, True)],
    ids=lambda x: getattr(x, "name", str(x)))
def test_grouped_noise_has_the_oracle_distribution(name, robot, ps, pa, contact):
    """One control step, many independent draws: lines, pump count and wrench agree in distribution."""
    ctl = controllers.get(name)
    p = Params(sensor_noise=ps, actuation_noise=pa, contact_noise=contact, distance=20.0)
    pl = Plan(robot, ctl, p)
    n = 6000
    g = np.array([30.0, 20.0, -25.0])
    if robot.dim == 2:
        g[2] = 0.0
    count, lines, wrench = np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros((n, 6))
    kernels.sample_boolean_control(pl.sense, pl.geometry, pl.control, pl.noise, new_work(robot, pl.sense), g,
                                   np.uint64(1), np.arange(n, dtype=np.int64), 0, count, lines, wrench, False)
    trials = np.arange(n)
    G = np.broadcast_to(g, (n, 3)).copy()
    c, d = oracle.sense(robot, p, G, 2, trials, 0)
    pumps, ref_lines, _ = oracle.boolean_act(robot, ctl, c, d)
    if pa > 0:
        pumps = rng.corrupt(pumps, pa, rng.uniforms(2, trials, 0, rng.ACTUATION, pumps.shape[1]))
    ref_w = pumps.astype(float) @ face_wrenches(robot, p)
    ref_count = pumps.sum(axis=1)
    assert _z(count.astype(float), ref_count.astype(float)) < 4.5
    for j in range(6):
        assert _z(wrench[:, j], ref_w[:, j]) < 4.5, j
    ref_code = (ref_lines.astype(np.int64) << np.arange(ctl.num_lines)).sum(axis=1)
    for s in range(1 << ctl.num_lines):
        assert _z((lines == s).astype(float), (ref_code == s).astype(float)) < 4.5, s
    assert abs(count.var() - ref_count.var()) <= 0.1 * max(ref_count.var(), 1e-9) + 1e-9


def test_noisy_trials_agree_with_oracle_statistically():
    """Whole trials: success rate, completion times and pump-seconds, two independent samples."""
    r, ctl = box((3, 3, 2)), controllers.get("3d-0sp")
    p = Params(distance=8.0, duration=60.0, sensor_noise=0.1, actuation_noise=0.1)
    n = 80
    a = run_trials(r, ctl, p, trials=n, seed=11)
    b = run_trials(r, ctl, p, trials=n, seed=11, path="oracle")
    sa = np.array([x["success"] for x in a], float)
    sb = np.array([x["success"] for x in b], float)
    assert 0.1 < sb.mean() < 0.95
    assert _z(sa, sb) < 4.0
    assert _z(np.array([x["pump_seconds"] for x in a]), np.array([x["pump_seconds"] for x in b])) < 4.0


def test_threads_batches_and_recording_do_not_change_results():
    r, ctl = box((4, 4, 4)), controllers.get("3d-2sp")
    p = Params(distance=20.0, duration=100.0, sensor_noise=0.05, actuation_noise=0.05)
    one = run_trials(r, ctl, p, trials=12, seed=3, threads=1)
    two = run_trials(r, ctl, p, trials=12, seed=3, threads=2, batch_size=5)
    assert one == two and {x["path"] for x in one} == {"engine"}
    assert run_trials(r, ctl, p, trials=4, seed=3, first_trial=8, threads=2) == one[8:]
    rows, rec = rollout(r, ctl, p, trials=12, seed=3, stride=7)
    assert rows == one
    assert rec.valid[:, 0].all() and rec.pos.shape[:2] == rec.valid.shape


def test_recording_agrees_with_oracle_capture():
    r, ctl = CORNER, controllers.get("3d-2sp")
    p = Params(distance=10.0, duration=60.0, actuation_noise=0.1)
    rows, rec = rollout(r, ctl, p, trials=3, seed=5, stride=4)
    got = {}

    def capture(k, slots, state, info):
        if k % 4 == 0:
            got[k] = (slots.copy(), state.pos.copy(), info["pumps"].copy(), info["d"].copy(), info["lines"].copy())
    oracle.run(r, ctl, p, 5, np.arange(3), initial_quaternions(r, 5, np.arange(3)), capture=capture)
    for k, (slots, pos, pumps, d, lines) in got.items():
        j = k // 4
        assert rec.valid[slots, j].all()
        np.testing.assert_array_equal(rec.pumps[slots, j], pumps)
        np.testing.assert_array_equal(rec.d[slots, j], d)
        np.testing.assert_array_equal(rec.lines[slots, j], lines)
        np.testing.assert_allclose(rec.pos[slots, j], pos, atol=1e-9)


def test_public_api_shapes_errors_and_equality():
    import mhpsim
    r, c = mhpsim.box((3, 2, 2)), mhpsim.controller("3d-2sp")
    p = mhpsim.Params(distance=8.0, duration=40.0, sensor_noise=0.05)
    df = mhpsim.run(r, c, p, trials=5, seed=2)
    assert list(df.trial) == list(range(5)) and df["time"].dtype == np.float64
    assert df.loc[~df.reached, "time"].isna().all()
    rows = run_trials(r, c, p, trials=5, seed=2)
    assert [x["success"] for x in rows] == df.success.tolist()
    ro = mhpsim.rollout(r, c, p, trials=5, seed=2, stride=4)
    assert ro.pos.shape == (5, 400 // 4 + 1, 3) and ro.pumps.shape[:2] == ro.valid.shape
    assert ro.records.success.tolist() == df.success.tolist() and ro.records.time.equals(df.time)
    import dataclasses
    for f in dataclasses.fields(ro):
        assert getattr(ro, f.name).shape[0] == 5, f.name          # the trial is the first axis everywhere
    assert ro.success.tolist() == df.success.tolist() and np.array_equal(ro.time, df.time.to_numpy(), equal_nan=True)
    assert ro.stride == 4 and ro.t[0, 1] == pytest.approx(0.4)
    mhpsim.check_controller(c)
    mhpsim.check_controller(mhpsim.controller("centralized"))
    cells = mhpsim.shape([[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    assert cells.n_modules == 3 and cells.dim == 3
    for call, arg in [(lambda: mhpsim.run("x", c), "robot"), (lambda: mhpsim.run(r, c, p, threads=0), "threads"),
                      (lambda: mhpsim.run(r, c, p, seed=-1), "seed"), (lambda: mhpsim.run(r, c, {"drag": 1}), "params"),
                      (lambda: mhpsim.run(r, c, p, orientations=[[1, 2, 3]]), "orientations"),
                      (lambda: mhpsim.rollout(r, c, p, stride=0), "stride"), (lambda: mhpsim.box("abc"), "size"),
                      (lambda: mhpsim.shape([[0.5, 1]]), "path_or_cells"),
                      (lambda: mhpsim.run(r, mhpsim.controller("2d-0sp"), p), "controller"),
                      (lambda: mhpsim.check_controller(object()), "controller")]:
        with pytest.raises(mhpsim.ArgumentError) as e:
            call()
        assert e.value.argument == arg


def test_check_controller_catches_a_corrupted_table():
    import dataclasses
    import mhpsim
    c = mhpsim.controller("3d-0sp")
    bad = dataclasses.replace(c)
    table = c.pump_table.copy()
    table[5] ^= 1
    object.__setattr__(bad, "pump_table", table)
    with pytest.raises(mhpsim.ArgumentError, match="pump_table disagrees"):
        mhpsim.check_controller(bad)


def test_the_compile_notice_is_printed_only_before_a_kernel_first_compiles(monkeypatch, tmp_path):
    """plan._notice_compile: one line on a terminal when the kernel has no compiled overload and
    no cache index on disk; nothing once it has one (the check runs on every call)."""
    import io
    import sys
    import types

    class Tty(io.StringIO):
        def isatty(self):
            return True

    cache = types.SimpleNamespace(_cache_file=types.SimpleNamespace(_index_path=str(tmp_path / "none.nbi")))
    fresh = types.SimpleNamespace(overloads={}, _cache=cache)
    warm = types.SimpleNamespace(overloads={("sig",): object()}, _cache=cache)
    out = Tty()
    monkeypatch.setattr(sys, "stderr", out)
    plan_mod._notice_compile(warm)
    assert out.getvalue() == ""
    plan_mod._notice_compile(fresh)
    assert "compiling the engine" in out.getvalue()


def test_exact_face_units_give_every_float_sum_of_the_pumps():
    """plan.exact_face_units: where it says exact, any signed subset of the faces summed in floating
    point in face order is float(the integer sum) * unit (the engine's vector loop); where a value is
    no multiple of a power of two it refuses."""
    g = np.random.default_rng(3)
    for robot, module_size, exact in [((10, 10, 10), 1.0, True), ((6, 5, 4), 0.5, True), ((7, 3), 1.0, True),
                                      ((4, 4, 4), 10 / 64 * 16, True), ((3, 3, 3), 10 / 3, False),
                                      ((3, 4, 5), 0.7, False)]:
        r = box(robot, module_size=module_size)
        per_face = face_wrenches(r, Params())
        ok, ints, unit = plan_mod.exact_face_units(per_face)
        assert ok == exact, r.name
        if not ok:
            continue
        assert ints.dtype == np.int32 and np.all(np.ldexp(ints.T.astype(float), np.frexp(unit)[1] - 1) == per_face)
        for _ in range(50):
            c = g.integers(-1, 2, size=len(per_face))
            t = np.zeros(6)
            for f in range(len(per_face)):
                t = t + float(c[f]) * per_face[f]
            assert np.array_equal(t, (ints.astype(np.int64) @ c).astype(float) * unit)
    assert not plan_mod.exact_face_units(np.array([[0.1, 0, 0, 0, 0, 0]]))[0]
    assert not plan_mod.exact_face_units(np.array([[2.0**60, 0, 0, 0, 0, 0], [1.0, 0, 0, 0, 0, 0]]))[0]
    assert not plan_mod.exact_face_units(np.array([[np.inf, 0, 0, 0, 0, 0]]))[0]
    assert plan_mod.exact_face_units(np.zeros((0, 6)))[0]


def test_the_paper_robots_take_the_integer_pump_sums():
    """The actuation-noise studies' 10^3 box sums the replaced pumps in integers (one vector loop):
    its plans say so for every kernel; a module size that is no power of two keeps the float sums."""
    assert Plan(U8, controllers.get("3d-0sp"), Params(distance=10.0)).control.exact_sums
    for name in ("3d-2sp", "centralized", "3d-robust"):
        pl = Plan(box((10, 10, 10)), controllers.get(name), Params(actuation_noise=0.5))
        assert pl.control.exact_sums
        if name != "centralized":
            assert pl.control.face_grp.shape[0] == pl.n_faces and pl.control.grp_cls.shape[0] <= 63
        assert not Plan(box((3, 3, 3), module_size=10 / 3), controllers.get(name), Params()).control.exact_sums


@pytest.mark.parametrize("name,kw", [("3d-2sp", {"sensor_noise": 0.2}), ("3d-nonconvex", {"actuation_noise": 0.2}),
                                     ("3d-robust", {"contact_noise": True, "sensor_noise": 0.1}),
                                     ("centralized", {"actuation_noise": 0.3})])
def test_kept_controller_tables_give_the_trials_of_fresh_ones(name, kw):
    """The controller tables kept per (robot, controller) across plans of other drags and noise
    (plan.controller_tables): a plan that finds them kept runs the trials of one that builds them."""
    from mhpsim.engine import trials as trials_mod
    from mhpsim.model.library import load
    ctl = controllers.get(name)
    robot = load("cup") if name == "3d-nonconvex" else box((3, 4, 2))
    first, second = Params(distance=8.0, duration=30.0, drag=5.0), Params(distance=8.0, duration=30.0, **kw)
    plan_mod._CONTROL.clear()
    trials_mod._PLANS.clear()
    run_trials(robot, ctl, first, trials=3, seed=2)
    assert len(plan_mod._CONTROL) == 1
    kept = run_trials(robot, ctl, second, trials=6, seed=4)
    assert len(plan_mod._CONTROL) == 1                     # found, not built again
    plan_mod._CONTROL.clear()
    trials_mod._PLANS.clear()
    assert run_trials(robot, ctl, second, trials=6, seed=4) == kept
