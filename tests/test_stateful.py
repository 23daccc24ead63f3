"""Controllers with per-module state and quorum lines: the language, the engine against the oracle."""
import numpy as np
import pytest

import mhpsim
from mhpsim import controllers
from mhpsim.cli import main
from mhpsim.controllers.boolean import from_text
from mhpsim.engine.trials import run_trials
from mhpsim.errors import MhpsimError
from mhpsim.model.params import Params
from mhpsim.model.robot import box, parse_shape_text

CUP = parse_shape_text("XXX\nXXX\nXXX\n---\nXXX\nX.X\nXXX\n", name="cup")
TEE = parse_shape_text("XXX\n.X.\n.X.", name="T")


def _variant(base: str, head: str, lines: dict | None = None, extra: str = "") -> str:
    """A registered controller's equations with a new head (state, quorum) and some lines replaced."""
    c = controllers.get(base)
    eqs = {t: c.equations[t].text for t in list(c.line_names) + [f"p{i + 1}" for i in range(c.n_faces)]}
    eqs.update(lines or {})
    return f"dim: {c.dim}\n{head}\n" + "\n".join(f"{t} = {e}" for t, e in eqs.items()) + "\n" + extra


FILTERED = from_text(_variant("3d-2sp", "", {"b1": "vote(d2, 2, 3) | vote(d3, 2, 3) | vote(d4, 2, 3)",
                                            "b2": "vote(d5, 2, 3) | vote(d6, 2, 3)"}), name="filtered")
QUORUM = from_text(_variant("3d-2sp", "quorum: b1 2, b2 0.01"), name="quorum")
LATCH = from_text(_variant("3d-0sp", "state: seen", extra="seen' = seen | d1\n"), name="latch")
LATCH2D = from_text(_variant("2d-1sp", "state: m=1\nquorum: b1 2",
                             {"b1": "vote(d2, 1, 2) | vote(d3, 1, 2) | vote(d4, 1, 2) | ~m"},
                             extra="m' = m | d1\n"), name="latch2d")


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for k in ("success", "reached", "contact_faces", "q0"):
            assert x[k] == y[k], (k, x[k], y[k])
        assert (x["time"] is None) == (y["time"] is None)
        if x["time"] is not None:
            assert x["time"] == pytest.approx(y["time"], abs=1e-9)
        assert x["pump_seconds"] == pytest.approx(y["pump_seconds"], rel=1e-9, abs=1e-9)


def test_the_language_state_votes_and_quorum():
    assert FILTERED.num_state == 10 and FILTERED.has_state and not FILTERED.reactive
    assert QUORUM.quorum == (("count", 2), ("fraction", 0.01)) and not QUORUM.has_state
    assert list(QUORUM.quorum_count(1000)) == [2, 10]
    assert LATCH2D.state_init[0] is True
    with pytest.raises(MhpsimError, match="quorum 2 of line b1 exceeds"):
        QUORUM.quorum_count(1)
    with pytest.raises(MhpsimError, match="state or quorum"):
        FILTERED.line_table      # noqa: B018


def test_vote_is_k_of_the_last_w_readings():
    c = from_text("dim: 2\np1 = vote(d1, 2, 3)\np2 = 0\np3 = 0\np4 = 0\n", name="v")
    assert c.state_names == ("d1@1", "d1@2")
    rng = np.random.default_rng(3)
    seq = rng.random(200) < 0.4
    s = np.zeros(2, bool)
    for t, x in enumerate(seq):
        d = np.array([x, 0, 0, 0], bool)
        pumps, s = c.evaluate_module(np.zeros(4, bool), d, s, np.zeros(0, bool))
        window = seq[max(0, t - 2): t + 1]
        assert pumps[0] == (window.sum() >= 2), t


BAD = [
    ("state: m1\np1 = q9", "unknown name 'q9'"),
    ("state: m1\np1 = m1", "m1 has no next-state equation"),
    ("m2' = d1\np1 = 1", "'m2' is not a declared state bit"),
    ("b1 = d1 | b1\np1 = b1", "line b1 may not read itself"),
    ("quorum: b1 0\nb1 = d1\np1 = b1", "quorum count of b1 must be at least 1"),
    ("quorum: b1 1.5\nb1 = d1\np1 = b1", "quorum fraction of b1 must be in (0, 1]"),
    ("quorum: b1 -0.5\nb1 = d1\np1 = b1", "quorum"),
    ("quorum: b7 2\nb1 = d1\np1 = b1", "not a line of this controller"),
    ("p1 = vote(d1, 2, 9)", "vote window w = 9 is out of range"),
    ("p1 = vote(d1, 0, 3)", "vote threshold k = 0"),
    ("state: " + " ".join(f"s{i}q" for i in range(9)) + "\n" + "".join(f"s{i}q' = vote(d1, 1, 2)\n" for i in range(9))
     + "p1 = vote(d2, 1, 8) | vote(d3, 1, 2)", "state bits"),
    ("state: d1\np1 = 1", "must be lower case"),
]


@pytest.mark.parametrize("body,msg", BAD)
def test_bad_controllers_are_one_line_errors(tmp_path, capsys, body, msg):
    text = "dim: 2\n" + body + "\n" + "".join(f"p{i} = 0\n" for i in range(2, 5))
    with pytest.raises(MhpsimError) as e:
        from_text(text, source="bad.ctl")
    assert msg in str(e.value)
    f = tmp_path / "bad.ctl"
    f.write_text(text)
    capsys.readouterr()
    assert main(["run", "--controller", str(f), "--size", "3", "3", "--distance", "8", "--trials", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg.split("'")[0] in err[0]


def test_quorum_above_the_robot_is_refused_by_run(capsys):
    ctl = from_text(_variant("3d-2sp", "quorum: b1 30"), name="q30")
    with pytest.raises(MhpsimError, match="exceeds the robot's 27 modules"):
        mhpsim.run(box((3, 3, 3)), ctl, Params(distance=10.0, duration=10.0), trials=1)


@pytest.mark.parametrize("ctl,robot", [(FILTERED, box((3, 2, 4))), (QUORUM, box((3, 3, 2))), (LATCH, box((4, 3, 2))),
                                       (FILTERED, CUP), (LATCH, CUP), (LATCH2D, box((4, 3))), (LATCH2D, TEE)],
                         ids=lambda x: x.name)
@pytest.mark.parametrize("pa,model", [(0.0, "replace"), (0.2, "replace"), (0.3, "burst")])
def test_trials_identical_to_the_oracle(ctl, robot, pa, model):
    """Noise-free and actuation-noise trials (replaced pumps, and bursts held 1 s): grouped (boxes) and
    per-module (occluding shapes) evaluation."""
    kw = dict(noise_model=model, noise_hold=1.0) if model == "burst" else {}
    p = Params(distance=10.0, duration=80.0, actuation_noise=pa, **kw)
    eng = run_trials(robot, ctl, p, trials=5, seed=3)
    ref = run_trials(robot, ctl, p, trials=5, seed=3, path="oracle")
    assert pa > 0 or any(x["reached"] for x in ref)
    _same(ref, eng)


@pytest.mark.parametrize("ctl,robot", [(FILTERED, box((3, 2, 4))), (LATCH2D, box((4, 3)))], ids=lambda x: x.name)
def test_held_actuation_trials_identical_to_the_oracle(ctl, robot):
    """The held model's pumps, drawn once per trial by the stateful kernel (kernels.pump_draws) and their
    sums kept per group word (kernels.held_pump_sums), against the oracle's draws at every step."""
    p = Params(distance=10.0, duration=80.0, actuation_noise=0.4, noise_model="held")
    _same(run_trials(robot, ctl, p, trials=5, seed=3, path="oracle"), run_trials(robot, ctl, p, trials=5, seed=3))


def test_quorum_reads_the_count_of_driving_modules():
    """A 3x3x3 box at rest with the goal straight out of face 2: exactly the 9 modules of that face see it."""
    r = box((3, 3, 3))
    p = Params(distance=10.0, duration=1.0)
    for q, on in ((9, True), (10, False)):
        ctl = from_text(f"dim: 3\nquorum: b1 {q}\nb1 = d2\np1 = 0\np2 = b1\np3 = 0\np4 = 0\np5 = 0\np6 = 0\n", name="q")
        ro = mhpsim.rollout(r, ctl, p, trials=1, stride=1, orientations=np.array([[1.0, 0, 0, 0]]))
        assert bool(ro.lines[0, 0, 0]) == on
        assert ro.pumps[0, 0].sum() == (9 if on else 0)


def test_recording_does_not_change_outcomes_and_sensor_noise_agrees_in_distribution():
    r = box((3, 3, 3))
    p = Params(distance=10.0, duration=120.0, sensor_noise=0.05)
    rows = run_trials(r, FILTERED, p, trials=40, seed=5)
    ro = mhpsim.rollout(r, FILTERED, p, trials=40, seed=5, stride=7)
    assert [x["success"] for x in rows] == list(ro.success)
    assert [x["pump_seconds"] for x in rows] == pytest.approx(list(ro.pump_seconds))
    ref = run_trials(r, FILTERED, p, trials=40, seed=5, path="oracle")
    a, b = sum(x["success"] for x in rows), sum(x["success"] for x in ref)
    # two samples of 40 from one law: a difference of more than 15 would happen with p < 0.001
    assert abs(a - b) <= 15, (a, b)
    held = run_trials(r, FILTERED, p.__class__(**{**p.__dict__, "noise_model": "held"}), trials=8, seed=5)
    assert len(held) == 8


def test_results_do_not_depend_on_batching_or_threads():
    r = CUP
    p = Params(distance=10.0, duration=60.0, sensor_noise=0.1, actuation_noise=0.1)
    one = run_trials(r, LATCH, p, trials=9, seed=2, threads=1)
    many = run_trials(r, LATCH, p, trials=9, seed=2, threads=2, batch_size=2)
    _same(one, many)


def test_check_controller_verifies_the_equation_tables():
    for c in (FILTERED, QUORUM, LATCH2D):
        mhpsim.check_controller(c)
    broken = from_text(FILTERED.source, name="broken")
    sup_ptr, sup_pos, tab_ptr, tab = broken.program
    bad = tab.copy()
    bad[tab_ptr[0]:tab_ptr[1]] ^= 1                    # the first line's table, inverted
    broken.__dict__["program"] = (sup_ptr, sup_pos, tab_ptr, bad)
    with pytest.raises(mhpsim.ArgumentError, match="table of b1 disagrees"):
        mhpsim.check_controller(broken)


def test_steady_state_analysis_and_quasi_static_runs_of_3d_robust():
    """Without noise 3D-robust's lines settle to 3D-5SP's in every sensing state (so its sensing graph is
    3D-5SP's); a state that never settles has no steady control and is refused."""
    from mhpsim.analysis.states import patterns, representative_goal, wrench_at
    r = box((4, 3, 5))
    goals = np.stack([representative_goal(r, p) for p in patterns(3)])
    w_robust, p_robust, l_robust = wrench_at(r, controllers.get("3d-robust"), goals)
    w_5sp, p_5sp, l_5sp = wrench_at(r, controllers.get("3d-5sp"), goals)
    assert np.array_equal(l_robust, l_5sp) and np.array_equal(p_robust, p_5sp)
    assert np.allclose(w_robust, w_5sp, atol=1e-9)
    toggle = from_text("dim: 3\nstate: m\nm' = ~m\np1 = m\np2 = 0\np3 = 0\np4 = 0\np5 = 0\np6 = 0\n", name="toggle")
    with pytest.raises(MhpsimError, match="does not settle"):
        wrench_at(r, toggle, goals[:1])
    q = box((3, 2, 5))
    rows = run_trials(q, controllers.get("3d-robust"), Params(distance=q.bounding_radius + 3, duration=4000.0,
                                                              quasi_static=True), trials=40, seed=0)
    assert all(x["success"] for x in rows)


@pytest.mark.parametrize("model", ["replace", "held", "burst"])
def test_shortcuts_do_not_change_noisy_trials(monkeypatch, model):
    """The kernel's shortcuts (inert classes skipped, pumps per class, modules parting from and rejoining
    their class only over the bits that matter) against the same kernel with every shortcut off: identical
    trials with sensor and actuation noise (the same random streams)."""
    from mhpsim.engine import plan as plan_mod, trials as trials_mod
    kw = dict(noise_hold=2.0) if model == "burst" else {}
    p = Params(distance=12.0, duration=150.0, sensor_noise=0.2, actuation_noise=0.1, noise_model=model, **kw)
    cases = [(box((4, 4, 4)), controllers.get("3d-robust")), (CUP, controllers.get("3d-robust")), (CUP, LATCH)]
    fast = [run_trials(r, c, p, trials=6, seed=7) for r, c in cases]
    original = plan_mod.state_tables

    def plain(robot, ctl, per_face, sense):
        t = original(robot, ctl, per_face, sense)
        return t._replace(cls_live=np.ones_like(t.cls_live), pumps_by_class=False,
                          cls_lines=np.full_like(t.cls_lines, (1 << ctl.num_lines) - 1),
                          rel_in=np.full_like(t.rel_in, (1 << (2 * robot.n_faces)) - 1),
                          rel_state=np.full_like(t.rel_state, (1 << max(ctl.num_state, 1)) - 1))
    monkeypatch.setattr(plan_mod, "state_tables", plain)
    monkeypatch.setattr(trials_mod, "_PLANS", {})
    for (r, c), a in zip(cases, fast):
        b = run_trials(r, c, p, trials=6, seed=7)
        assert not trials_mod.plan_for(r, c, p).control.pumps_by_class
        _same(b, a)
        assert [x["pump_seconds"] for x in b] == [x["pump_seconds"] for x in a]


def test_3d_nonconvex_is_3d_5sp_on_convex_robots_and_reaches_on_trees():
    """Opposite lines never both fire on a convex robot: there 3D-nonconvex's steady control (goal
    held, docs/controllers.md) is 3D-5SP's at every goal, and its trials succeed like 3D-5SP's; on
    tree-like polycubes, where the lines contradict, it reaches the goal and 3D-5SP does not, also on
    the one where the yaw and pitch lines swap sides from step to step near the goal (random-100-s1-oc:
    the one-step memory's case; without it every trial there times out)."""
    from mhpsim.engine.probe import control_at
    from mhpsim.studies.catalog import resolve, shape_setting
    nc, c5 = controllers.get("3d-nonconvex"), controllers.get("3d-5sp")
    assert nc.state_names == ("m3", "m4", "m5", "m6")
    g = np.random.default_rng(5).normal(size=(400, 3))
    for r in (box((4, 3, 5)), box((10, 10, 10))):
        goals = g / np.linalg.norm(g, axis=1, keepdims=True) * (r.bounding_radius + 3.0 + 20.0 * np.abs(g[:, :1]))
        a, b = control_at(r, nc, goals), control_at(r, c5, goals)
        assert np.array_equal(a.pumps, b.pumps) and np.array_equal(a.lines, b.lines)
    p = Params(distance=20.0, duration=400.0, actuation_noise=0.1)
    assert all(x["success"] for x in run_trials(box((4, 3, 5)), nc, p, trials=8, seed=2))
    for name in ("random-300-s3", "random-100-s1-oc"):
        tree, pt = resolve(shape_setting(name))
        a = run_trials(tree, nc, pt, trials=4, seed=0)
        b = run_trials(tree, c5, pt, trials=4, seed=0)
        assert sum(x["success"] for x in a) == 4 and sum(x["reached"] for x in b) == 0, name


@pytest.mark.parametrize("model", ["replace", "flip", "held", "burst"])
def test_bit_sliced_evaluation_is_the_class_units(monkeypatch, model):
    """The bit-sliced evaluation (every live module 64 a word, its own sensor-noise draws; chosen from
    sensor noise 0.01) and the class units with the modules apart: identical trials and recordings (the
    same lines, pumps and readings at every recorded step) on boxes, an occluding shape, 2D, a quorum."""
    from mhpsim.engine import plan as plan_mod, trials as trials_mod
    kw = dict(noise_hold=2.0) if model == "burst" else {}
    p = Params(distance=12.0, duration=150.0, sensor_noise=0.3, actuation_noise=0.1, noise_model=model, **kw)
    cases = [(box((4, 4, 4)), controllers.get("3d-robust")), (CUP, controllers.get("3d-robust")),
             (box((4, 3, 5)), FILTERED), (box((3, 3, 3)), QUORUM), (TEE, LATCH2D), (box((5, 4)), LATCH2D)]
    runs = {}
    original = plan_mod.words_mode
    for words in (True, False):
        monkeypatch.setattr(plan_mod, "words_mode", lambda t, q, w=words: w and original(t, q.__class__(
            **{**q.__dict__, "sensor_noise": 1.0})))
        monkeypatch.setattr(trials_mod, "_PLANS", {})
        out = []
        for r, c in cases:
            assert trials_mod.plan_for(r, c, p).control.by_words == words
            rows = run_trials(r, c, p, trials=6, seed=11)
            ro = mhpsim.rollout(r, c, p, trials=3, seed=11, stride=3)
            out.append((rows, ro))
        runs[words] = out
    for (a, ra), (b, rb) in zip(runs[True], runs[False]):
        _same(a, b)
        assert [x["pump_seconds"] for x in a] == [x["pump_seconds"] for x in b]
        for f in ("lines", "pumps", "d", "pos", "quat"):
            assert np.array_equal(getattr(ra, f), getattr(rb, f), equal_nan=f in ("pos", "quat")), f


def test_the_bit_sliced_covers_are_their_truth_tables():
    """plan._cubes (prime implicants chosen greedily, of the ones or of the zeros) against each table
    entry by entry, evaluated here from the literal lists alone: random tables of 1-9 bits (all-zero and
    all-one among them) and every equation of the stateful test controllers."""
    from mhpsim.engine.plan import _cubes

    def check(sup_ptr, sup_pos, tab_ptr, tab):
        E = len(sup_ptr) - 1
        cube_ptr, lit_ptr, lit_pos, lit_neg, inv = _cubes(sup_ptr, sup_pos, tab_ptr, tab, list(range(E)))
        for e in range(E):
            pos = list(sup_pos[sup_ptr[e]:sup_ptr[e + 1]])
            t = tab[tab_ptr[e]:tab_ptr[e + 1]]
            assert inv[e] in (0, -1)
            for j in range(len(t)):
                word = {p: (j >> q) & 1 for q, p in enumerate(pos)}
                val = any(all(word[lit_pos[x]] == (1 if lit_neg[x] == 0 else 0)
                              for x in range(lit_ptr[c], lit_ptr[c + 1]))
                          for c in range(cube_ptr[e], cube_ptr[e + 1]))
                assert int(val) ^ (inv[e] == -1) == t[j], (e, j)
    rng = np.random.default_rng(4)
    ptr, pos, tptr, tabs = [0], [], [0], []
    for k in list(range(1, 10)) * 3:
        p = rng.choice(40, size=k, replace=False)
        t = rng.integers(0, 2, size=1 << k) if len(tabs) % 5 else np.full(1 << k, len(tabs) % 2)
        pos += sorted(p.tolist())
        ptr.append(len(pos))
        tabs.append(t)
        tptr.append(tptr[-1] + len(t))
    check(np.array(ptr), np.array(pos), np.array(tptr), np.concatenate(tabs).astype(np.uint8))
    for c in (FILTERED, QUORUM, LATCH, LATCH2D, controllers.get("3d-robust")):
        check(*[np.asarray(a) for a in c.program])
