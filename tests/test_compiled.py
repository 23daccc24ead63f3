"""The compiled path against the NumPy reference path."""
import numpy as np
import pytest

from mhpsim.engine import compiled
from mhpsim import controllers
from mhpsim.engine import rng
from mhpsim.physics.actuation import pump_wrench
from mhpsim.physics.drag import drag_wrench_reference
from mhpsim.model.robot import box
from mhpsim.model.params import Params
from mhpsim.engine.trials import Setup, run_trials, sense

KEYS = ("success", "reached", "time", "contact_faces", "contact_region", "q0", "pump_seconds")


@pytest.mark.parametrize("size", [(10, 10, 10), (3, 4, 5), (1, 1, 1), (2, 2, 2), (10, 10, 1), (1, 6, 2),
                                  (7, 3), (1, 4), (24, 24, 24)])
def test_closed_form_drag_equals_face_by_face(size):
    r = box(size, module_size=0.7)
    g = np.random.default_rng(sum(size))
    B = 300
    v = g.normal(size=(B, 3)) * g.choice([1e-3, 1, 30], size=(B, 1))
    w = g.normal(size=(B, 3)) * g.choice([0, 1e-4, 1, 10], size=(B, 1))
    w[:20] = 0                                  # pure translation
    w[20:40, 1:] = 0                            # rotation about X1 only
    v[40:60] = 0                                # pure rotation
    v[60:70, 1:] = 0
    w[60:70, :2] = 0                            # mixed, zero line parallel to a grid axis
    if r.dim == 2:
        v[:, 2] = 0
        w[:, :2] = 0
    ref = drag_wrench_reference(r, 17.0, v, w)
    fast = compiled.drag_wrench(r, 17.0, v, w)
    scale = np.maximum(np.abs(ref).max(axis=1, keepdims=True), 1e-300)
    assert np.all(np.abs(fast - ref) <= 1e-9 * scale)
    assert np.all(np.abs(fast[:20, 3:]) <= 1e-12 * scale[:20])   # translation: no torque


def _compare(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for k in KEYS:
            assert x[k] == y[k], (k, x[k], y[k])
        assert x["final_distance"] == pytest.approx(y["final_distance"], abs=1e-6)


@pytest.mark.parametrize("name,size", [("3d-0sp", (4, 3, 5)), ("3d-2sp", (4, 3, 5)), ("3d-5sp", (3, 3, 4)),
                                       ("centralized", (4, 3, 5)), ("2d-0sp", (5, 4)), ("2d-1sp", (5, 4)),
                                       ("2d-2sp", (4, 6)), ("2d-centralized", (5, 4))])
def test_noise_free_trials_identical_to_reference(name, size):
    p = Params(distance=20.0, duration=200.0)
    r, ctl = box(size), controllers.get(name)
    ref = run_trials(r, ctl, p, trials=10, seed=4, path="reference")
    fast = run_trials(r, ctl, p, trials=10, seed=4, path="compiled")
    assert {x["path"] for x in fast} == {"compiled"} and any(x["reached"] for x in ref)
    _compare(ref, fast)


@pytest.mark.parametrize("name", ["3d-0sp", "3d-2sp", "centralized"])
def test_actuation_noise_samples_the_same_trials_as_reference(name):
    """Actuation noise uses the reference path's stream and elements: the same trials."""
    p = Params(distance=15.0, duration=150.0, actuation_noise=0.2)
    r, ctl = box((3, 4, 3)), controllers.get(name)
    ref = run_trials(r, ctl, p, trials=8, seed=9, path="reference")
    fast = run_trials(r, ctl, p, trials=8, seed=9, path="compiled")
    assert any(x["reached"] for x in ref)
    _compare(ref, fast)


def test_table_pumps_and_wrench_match_per_module_evaluation():
    """Pump sets identical and wrench equal (1e-9) for goals all around the robot."""
    r, ctl, p = box((4, 3, 5)), controllers.get("3d-2sp"), Params()
    st = Setup(r, ctl, p, "compiled")
    plan = st.plan
    g = np.random.default_rng(0).normal(size=(400, 3)) * 20
    front = st.classes.front(g) if st.classes is not None else None
    c, d = sense(r, p, g, 0, np.arange(len(g)), 0)
    pumps, _ = ctl.act(r, c, d)
    wref = pump_wrench(st.per_face, pumps)
    assert front is not None
    np.testing.assert_array_equal(plan.ctab[front], pumps.sum(axis=1))
    np.testing.assert_allclose(plan.wtab[front], wref, rtol=0, atol=1e-9 * np.abs(wref).max())


def test_noisy_plan_without_noise_equals_table():
    r, ctl = box((3, 4, 5)), controllers.get("3d-2sp")
    table = Setup(r, ctl, Params(), "compiled").plan
    noisy = Setup(r, ctl, Params(sensor_noise=1e-300, actuation_noise=1e-300), "compiled").plan
    for front in range(64):
        count, _, w = noisy.sample_control(front, 0, np.arange(3))
        assert np.all(count == table.ctab[front])
        np.testing.assert_allclose(w, np.broadcast_to(table.wtab[front], w.shape), atol=1e-12)


def _z(a, b):
    se = np.sqrt(a.var() / len(a) + b.var() / len(b))
    return 0.0 if se == 0 else abs(a.mean() - b.mean()) / se


@pytest.mark.parametrize("name,ps,pa", [("3d-2sp", 0.2, 0.1), ("3d-0sp", 0.1, 0.0), ("3d-5sp", 0.3, 0.2),
                                        ("2d-1sp", 0.25, 0.1)])
def test_grouped_noise_has_the_reference_distribution(name, ps, pa):
    """One control step, many independent draws: lines, pump count and wrench agree in distribution."""
    ctl = controllers.get(name)
    r = box((3, 4, 3) if ctl.dim == 3 else (4, 5))
    p = Params(sensor_noise=ps, actuation_noise=pa)
    st = Setup(r, ctl, p, "compiled")
    n = 20000
    g = np.array([30.0, 20.0, -25.0])
    if r.dim == 2:
        g[2] = 0.0
    front = int(Setup(r, ctl, Params(), "aggregated").classes.front(g[None])[0])
    count, lines, wrench = st.plan.sample_control(front, 1, np.arange(n))
    trials = np.arange(n)
    c, d = sense(r, p, np.broadcast_to(g, (n, 3)).copy(), 2, trials, 0)
    pumps, ref_lines = ctl.act(r, c, d)
    if pa > 0:
        pumps = rng.corrupt(pumps, pa, rng.uniforms(2, trials, 0, rng.ACTUATION, pumps.shape[1]))
    ref_w = pump_wrench(st.per_face, pumps)
    ref_count = pumps.sum(axis=1)
    assert _z(count.astype(float), ref_count.astype(float)) < 4.5
    for j in range(6):
        assert _z(wrench[:, j], ref_w[:, j]) < 4.5, j
    ref_code = (ref_lines.astype(np.int64) << np.arange(ctl.num_lines)).sum(axis=1) if ctl.num_lines else \
        np.zeros(n, np.int64)
    for s in range(1 << ctl.num_lines):
        a, b = (lines == s).astype(float), (ref_code == s).astype(float)
        assert _z(a, b) < 4.5, s
    # spread too, not only the means: compare pump-count variances
    assert abs(count.var() - ref_count.var()) <= 0.1 * max(ref_count.var(), 1e-9) + 1e-9


def test_noisy_trials_agree_with_per_module_path_statistically():
    """Whole trials: success rate, completion times and pump-seconds, two independent samples."""
    r, ctl = box((3, 3, 3)), controllers.get("3d-0sp")
    p = Params(distance=12.0, duration=120.0, sensor_noise=0.1, actuation_noise=0.1)
    n = 240
    a = run_trials(r, ctl, p, trials=n, seed=11, path="compiled")
    b = run_trials(r, ctl, p, trials=n, seed=11, path="per-module")
    sa = np.array([x["success"] for x in a], float)
    sb = np.array([x["success"] for x in b], float)
    assert 0.1 < sb.mean() < 0.95
    assert _z(sa, sb) < 4.0
    pa_ = np.array([x["pump_seconds"] for x in a])
    pb_ = np.array([x["pump_seconds"] for x in b])
    assert _z(pa_, pb_) < 4.0
    ta = np.sort([x["time"] for x in a if x["reached"]])
    tb = np.sort([x["time"] for x in b if x["reached"]])
    grid = np.union1d(ta, tb)
    D = np.abs(np.searchsorted(ta, grid, "right") / len(ta) - np.searchsorted(tb, grid, "right") / len(tb)).max()
    assert D < 1.95 * np.sqrt((len(ta) + len(tb)) / (len(ta) * len(tb)))      # KS test at alpha = 0.001


def test_threads_and_batches_do_not_change_results():
    r, ctl = box((4, 4, 4)), controllers.get("3d-2sp")
    p = Params(distance=20.0, duration=100.0, sensor_noise=0.05, actuation_noise=0.05)
    one = run_trials(r, ctl, p, trials=12, seed=3, threads=1)
    two = run_trials(r, ctl, p, trials=12, seed=3, threads=2, batch_size=5)
    assert one == two and {x["path"] for x in one} == {"compiled"}
    later = run_trials(r, ctl, p, trials=4, seed=3, first_trial=8, threads=2)
    assert later == one[8:]


def test_path_choice_and_refusals():
    from mhpsim.errors import MhpsimError
    from mhpsim.model.robot import parse_shape_text
    ctl = controllers.get("3d-2sp")
    assert Setup(box((3, 3, 3)), ctl, Params(sensor_noise=0.1)).path == "compiled"
    assert Setup(box((3, 3, 3)), ctl, Params(sensor_noise=0.1, contact_noise=True)).path == "per-module"
    assert Setup(box((3, 3, 3)), ctl, Params(quasi_static=True)).path == "aggregated"
    shape = parse_shape_text("xx\nx.", name="L")
    with pytest.raises(MhpsimError, match="compiled path needs a box"):
        Setup(shape, controllers.get("2d-1sp"), Params(), "compiled")
