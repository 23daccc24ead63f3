"""Controller synthesis (issue #15): the design space's wrenches against direct geometry,
the far-field transition rules against the sampled exact analysis, the exhaustive 2D
search (2D-1SP rediscovered, every survivor verified), the export, symmetry, the CLI."""
import json

import numpy as np
import pytest

import mhpsim
from mhpsim.analysis.graph import sensing_graph
from mhpsim.analysis.states import patterns
from mhpsim.cli import main
from mhpsim.controllers import from_text
from mhpsim.controllers import synthesis as sy
from mhpsim.model.params import Params
from mhpsim.model.robot import box


@pytest.mark.parametrize("size", [(4, 5, 6), (2, 7, 3), (4, 7), (9, 2)])
def test_rule_wrenches_equal_a_sum_over_the_robots_faces(size):
    """The polynomial wrench of every pump rule, evaluated at a size, equals the sum of
    r x (-n) over the faces the rule selects on a real box (model.robot)."""
    dim = len(size)
    r = box(list(size))
    full = tuple(size) + (1,) * (3 - dim)
    for f in sy.faces(dim):
        for rule in sy.rules(dim, f, diagonal=True):
            if rule is None:
                continue
            sel = r.ext_face == f
            if isinstance(rule, tuple):             # two rows at a corner: face f and face k or face l outside
                sel &= np.isin(r.ext_module, r.ext_module[np.isin(r.ext_face, rule)])
            elif rule != "all":
                sel &= np.isin(r.ext_module, r.ext_module[r.ext_face == rule])
            want = np.r_[-r.ext_normal[sel].sum(axis=0), np.cross(r.ext_centre[sel], -r.ext_normal[sel]).sum(axis=0)]
            w = sy.rule_wrench(dim, f, rule)
            got = np.array([sy.evaluate(w[j], full) for j in range(6)])
            assert np.allclose(got, want), (f, rule, got, want)


@pytest.mark.parametrize("diagonal", [False, True])
def test_motion_classes_hold_for_every_size_checked_numerically(diagonal):
    """Each realisation (the vectorised classification) is the polynomial classifier's
    motion_of, and its wrench has that motion's components and signs at other sizes."""
    real = sy.realisations(3, diagonal)
    assert any(m[0] == "rotate2" for m in real) == diagonal
    for m, rz in real.items():
        w = [dict() for _ in range(6)]
        for f, rule in enumerate(rz.rules):
            w = [sy._add(w[j], sy.rule_wrench(3, f, rule)[j]) for j in range(6)]
        assert sy.motion_of(3, w, diagonal) == m
        for size in [(2, 2, 2), (3, 10, 64), (17, 5, 2)]:
            vec = np.array([sy.evaluate(w[j], size) for j in range(6)])
            nz = np.nonzero(np.abs(vec) > 1e-9)[0]
            if m[0] == "idle":
                assert len(nz) == 0
            elif m[0] == "rotate2":
                assert list(nz) == [3 + m[1], 3 + m[3]], (m, size, vec)
                assert (np.sign(vec[3 + m[1]]), np.sign(vec[3 + m[3]])) == (m[2], m[4])
            else:
                j = m[1] + (0 if m[0] == "translate" else 3)
                assert list(nz) == [j] and np.sign(vec[j]) == m[2], (m, size, vec)


def test_realisation_counts_cover_every_rule_assignment():
    """Every assignment of a rule to each face is counted once, in its motion class or not at all
    (4^4 in 2D, 6^6 and 10^6 in 3D); the diagonal space keeps the pure motions' best rules."""
    for dim, diagonal, total in ((2, False, 4 ** 4), (3, False, 6 ** 6), (3, True, 10 ** 6)):
        real = sy.realisations(dim, diagonal)
        assert 0 < sum(r.count for r in real.values()) < total
    pure, wide = sy.realisations(3), sy.realisations(3, True)
    assert all(wide[m].rules == pure[m].rules for m in pure if m[0] == "rotate")
    # the strongest two-axis turn: both couples at 171 (two rows per face less their corner) on 10^3
    assert {r.strength for m, r in wide.items() if m[0] == "rotate2"} == {171.0}
    # the table is computed once per process: each call hands out its own copy
    first = next(iter(wide))
    n_ties = len(wide[first].ties)
    sy.realisations(3, True)[first].ties.append("changed")
    assert len(sy.realisations(3, True)[first].ties) == n_ties
    for bad in (4, [3], "3", True):
        with pytest.raises(mhpsim.MhpsimError, match="dim must be 2 or 3"):
            sy.realisations(bad)


@pytest.mark.parametrize("name", ["2d-1sp", "3d-2sp"])
def test_far_field_successors_are_ones_the_sampled_analysis_finds(name):
    """The search's transition rules against the independent sampled analysis
    (mhpsim.analysis.graph) for the paper's controllers, whose behaviour is in the space."""
    ctl = mhpsim.controller(name)
    dim = ctl.dim
    beh = sy.behaviour(ctl, dim)
    assert beh is not None
    size = [6, 5] if dim == 2 else [4, 5, 6]
    g = sensing_graph(ctl, box(size), Params(), samples=150 if dim == 2 else 80, seed=2)
    ids = {p: i + 1 for i, p in enumerate(patterns(dim))}
    name_of = {sy.GOAL: "contact-face-1", sy.WRONG: "contact-other-face", sy.STUCK: "stays"}
    for p, m in beh.items():
        q = sy.successor(dim, p, m)
        want = ids[q] if isinstance(q, tuple) else name_of[q]
        assert want in g.state(ids[p]).successors, (p, m, q, g.state(ids[p]).successors)


def test_two_axis_turn_successors_against_the_sampled_analysis():
    """docs/synthesis.md "Diagonal turns": 3D-5SP's corner states turn about two axes at once.
    Every far-field successor the model predicts for 3D-5SP's states is one the independent
    sampled analysis finds, and at the eight corners the two sets are equal; a pure
    rotation's successor set is the one successor of the pure model."""
    ctl = mhpsim.controller("3d-5sp")
    beh = sy.behaviour(ctl, 3)
    assert sum(m[0] == "rotate2" for m in beh.values()) == 12
    g = sensing_graph(ctl, box([4, 5, 6]), Params(), samples=80, seed=2)
    ids = {p: i + 1 for i, p in enumerate(patterns(3))}
    name_of = {sy.GOAL: "contact-face-1", sy.WRONG: "contact-other-face", sy.STUCK: "stays"}
    for p, m in beh.items():
        model = {ids[q] if isinstance(q, tuple) else name_of[q] for q in sy.successors(3, p, m)}
        seen = set(g.state(ids[p]).successors)
        assert model <= seen, (p, m, model, seen)
        if all(p):
            assert model == seen, (p, m, model, seen)
    for p in sy.states(3):
        for k in range(3):
            for s in (1, -1):
                assert sy.successors(3, p, ("rotate", k, s)) == {sy.successor(3, p, ("rotate", k, s))}
    # a goal that may lie on the turning axis can spin there; one in a band leaves it to either side
    assert sy.successors(3, (0, 1, 1), ("rotate2", 1, 1, 2, 1)) == {sy.STUCK}
    assert sy.successors(3, (0, 1, -1), ("rotate2", 1, 1, 2, 1)) == {(1, 1, -1)}
    # at a corner the goal enters whichever band it reaches first: both are successors
    assert sy.successors(3, (1, 1, -1), ("rotate2", 1, 1, 2, 1)) == {(1, 0, -1), (1, 1, 0)}
    lam_of = {p: p for p in sy.states(3)}
    assert sy.check(3, beh, lam_of) == (True, 5)           # 3D-5SP is valid in the widened model
    # 3D-5SP is symmetric under the square's 8 symmetries but for the state behind it (it must pick a
    # side): the two-axis turns map consistently (axial vectors, determinant and axis order)
    for perm, flips in sy.symmetries(3):
        for p, m in beh.items():
            q = [0] * 3
            for j in range(3):
                q[perm[j]] = p[j] * flips[j]
            assert p == (1, 0, 0) or beh[tuple(q)] == sy._map_motion(m, perm, flips, 3), (perm, flips, p, m)


def test_2d_search_is_exhaustive_and_rediscovers_2d_1sp():
    none, c0 = sy.search(2, 0)
    assert none == [] and c0["valid_motion_level"] == 0                  # without a line nothing sees the goal
    cands, counts = sy.search(2, 1)
    assert counts == {"line_sets": 14, "motion_level": 98, "valid_motion_level": 4, "valid_pump_level": 144}
    groups = sy.classes(cands)
    assert len(groups) == 2 and sorted(len(g) for g in groups) == [2, 2]   # each with its mirror image
    ref = sy.behaviour(mhpsim.controller("2d-1sp"), 2)
    hits = [c for c in cands if sy.same_behaviour_up_to_symmetry(sy.behaviour_of(c), ref, 2)]
    assert [tuple(tuple(f + 1 for f in S) for S in c.lines) for c in hits] == [((2, 3, 4),), ((2, 3, 4),)]


def test_3d_needs_two_lines_and_3d_2sp_is_valid_in_the_model():
    cands, counts = sy.search(3, 1)
    assert cands == [] and counts["line_sets"] == 62
    S = ((1, 2, 3), (4, 5))                                  # 3D-2SP: b1 = d2|d3|d4, b2 = d5|d6 (0-based faces)
    lam_of = {p: tuple(int(bool(sy.seeing(p) & set(x))) for x in S) for p in sy.states(3)}
    beh = sy.behaviour(mhpsim.controller("3d-2sp"), 3)
    motions = {}
    for p, m in beh.items():
        assert motions.setdefault(lam_of[p], m) == m          # one motion per line pattern: it is in the space
    ok, longest = sy.check(3, motions, lam_of)
    assert ok and longest <= 9


def test_exported_controllers_do_what_the_search_says(tmp_path):
    cands, _ = sy.search(2, 2)
    for c in cands[:: max(1, len(cands) // 12)]:
        ctl = from_text(c.to_ctl("x"))
        assert sy.behaviour(ctl, 2) == sy.behaviour_of(c)
        mhpsim.check_controller(ctl)


def test_synthesize_command_writes_resumes_and_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["synthesize", "--dim", "2", "--lines", "1", "--trials", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "rediscovered: 2d-1sp" in text and "2 symmetry classes" in text
    summ = json.loads((out / "summary.json").read_text())
    assert summ["verified"] == 2 and summ["ranked"] == 2 and (out / "pareto.png").stat().st_size > 1000
    js = sorted((out / "candidates").glob("*.json"))
    stamps = [p.stat().st_mtime_ns for p in js]
    assert main(["synthesize", "--dim", "2", "--lines", "1", "--trials", "2", "--out", str(out)]) == 0
    assert [p.stat().st_mtime_ns for p in js] == stamps                    # a rerun keeps finished results
    # held-out confirmation of the best ranked classes: seed 1, stored with each class, the best named
    assert main(["synthesize", "--dim", "2", "--lines", "1", "--trials", "2", "--confirm-trials", "3",
                 "--out", str(out)]) == 0
    summ = json.loads((out / "summary.json").read_text())
    assert summ["best_confirmed"] in summ["confirmed"] and len(summ["confirmed"]) == 2
    rec = json.loads((out / "candidates" / f"{summ['best_confirmed']}.json").read_text())
    assert rec["confirmed"]["seed"] == 1 and rec["confirmed"]["trials"] == 3
    assert set(rec["confirmed"]["settings"]) >= {st["label"] for st in sy.screening_settings(2, "quick")}
    capsys.readouterr()
    for argv, words in [(["--dim", "2", "--lines", "3"], "supported maximum"),
                        (["--dim", "2", "--lines", "1", "--budget", "0"], "--budget"),
                        (["--dim", "2", "--lines", "1", "--objective", "fast"], "--objective"),
                        (["--dim", "4", "--lines", "1"], "--dim"),
                        (["--dim", "2", "--lines", "1", "--diagonal"], "--diagonal"),
                        (["--dim", "3", "--lines", "1", "--max-path", "0"], "--max-path"),
                        (["--dim", "2", "--lines", "1", "--max-path", "12"], "--max-path"),
                        (["--dim", "2", "--lines", "1", "--confirm-trials", "-1"], "--confirm-trials"),
                        (["--dim", "2", "--lines", "1", "--out", str(tmp_path / "no" / "such")], "does not exist")]:
        if "--out" not in argv:
            argv = argv + ["--out", str(tmp_path / "x")]
        assert main(["synthesize", *argv]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (argv, err)
    assert not (tmp_path / "x").exists()


def test_learning_example_writes_a_valid_controller(tmp_path, capsys):
    """examples/learn_table_policy.py (issue #16) in a few seconds: its genome is a
    line-gated table, written as a .ctl that loads and passes check_controller."""
    import importlib.util
    from pathlib import Path
    spec = importlib.util.spec_from_file_location("learn", Path(__file__).parents[1] / "examples" / "learn_table_policy.py")
    learn = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(learn)
    rng = np.random.default_rng(3)
    g = learn.random_genome(rng, 2)
    ctl = from_text(learn.ctl_text(g))
    mhpsim.check_controller(ctl)
    assert ctl.num_lines == 2
    child = learn.mutate(rng, learn.crossover(rng, g, learn.random_genome(rng, 2)), 0.2)
    mhpsim.check_controller(from_text(learn.ctl_text(child)))
    out = tmp_path / "l.ctl"
    assert learn.main(["--minutes", "0.02", "--population", "4", "--trials", "2", "--out", str(out)]) == 0
    assert "held-out (100 trials, seed 0)" in capsys.readouterr().out
    mhpsim.check_controller(from_text(out.read_text()))


def test_the_sat_form_finds_exactly_the_enumerated_controllers():
    """Two independent searches of the same space: the vectorised enumeration and the SAT
    encoding (python-sat; lines ordered, so each unordered set of M distinct lines is
    found M! times) agree on every controller, and the 3-line search's solutions pass the
    direct check."""
    pytest.importorskip("pysat")
    for dim, M in ((2, 1), (2, 2), (3, 2)):
        enum, _ = sy.search(dim, M)
        sat, complete = sy.sat_search(dim, M, limit=100_000)
        assert complete and len(sat) == len(enum) * (1 if M == 1 else 2)
        assert {sy.canonical(c) for c in sat} == {sy.canonical(c) for c in enum}
    three, complete = sy.sat_search(3, 3, limit=40)
    assert len(three) == 40 and not complete
    for c in three:
        lam_of = {p: tuple(int(bool(sy.seeing(p) & set(x))) for x in c.lines) for p in sy.states(3)}
        assert sy.check(3, c.motions, lam_of)[0]


def test_3d_synth_is_registered_and_passes_the_checks_of_every_synthesized_controller():
    """The registered 3d-synth is the own-goal search's class with 3D-5SP's behaviour: two lines,
    one motion per far-field state as its record says, valid with the overshoot condition and a
    longest path of 5, and verified as every synthesized controller is."""
    import json
    from pathlib import Path
    ctl = mhpsim.controller("3d-synth")
    assert ctl.dim == 3 and ctl.num_lines == 2
    rec = json.loads((Path(__file__).parents[1] / "docs" / "synthesis" / "synth-3d-2l-own-1419.json").read_text())
    beh = sy.behaviour(ctl, 3)
    assert {sy.state_text(p): sy._motion_text(m) for p, m in beh.items()} == rec["motions"]
    identity = {p: p for p in sy.states(3)}
    assert sy.check(3, beh, identity) == (True, 5) and sy.corrects_overshoot(3, beh, identity)
    assert sy.same_behaviour_up_to_symmetry(beh, sy.behaviour(mhpsim.controller("3d-5sp"), 3), 3)
    v = sy.verify(ctl, 3, samples=30)
    assert v["passed"], v
    cands, _ = sy.search(2, 1)                          # and the synthesized 2D ones pass them too
    for c in cands[:2]:
        assert sy.verify(from_text(c.to_ctl("x")), 2, samples=30)["passed"]


def test_3d_synth_is_3d_5sp_pump_for_pump_up_to_a_symmetry():
    """docs/controllers.md "3D-synth": its image under X2 <-> X3 pumps exactly as 3D-5SP in every
    far-field state on boxes with A2 = A3 (the same wrench, bit for bit), so their trials there are
    the same trial by trial; the unmapped one differs (a symmetric image, not a copy)."""
    from mhpsim.analysis.states import representative_goal
    from mhpsim.engine.probe import control_at
    pytest.importorskip("pysat")
    cands, _ = sy.sat_search(3, 2, reversal=True, diagonal=True, own_goal=True, max_path=5, by_class=True,
                             limit=10 ** 5)
    ctl, five = mhpsim.controller("3d-synth"), mhpsim.controller("3d-5sp")
    c = next(c for c in cands if from_text(c.to_ctl("3d-synth")).pump_table.tobytes() == ctl.pump_table.tobytes())
    img = from_text(sy.image(c, (0, 2, 1), (1, 1, 1)).to_ctl("img"))
    for size in ([4, 5, 5], [9, 7, 7], [2, 3, 3]):
        r = box(size)
        goals = np.stack([representative_goal(r, p) for p in sy.states(3)])
        assert np.array_equal(control_at(r, img, goals).wrench, control_at(r, five, goals).wrench)
        assert not np.array_equal(control_at(r, ctl, goals).wrench, control_at(r, five, goals).wrench)
    r = box([6, 8, 8])
    cols = ["success", "time", "pump_seconds", "final_distance"]
    a = mhpsim.run(r, img, Params(drag=3.0), trials=12, seed=4)[cols]
    b = mhpsim.run(r, five, Params(drag=3.0), trials=12, seed=4)[cols]
    assert a.equals(b)


def test_class_blocking_finds_the_same_classes_as_plain_enumeration():
    """sat_search(by_class=True) blocks each solution's whole symmetry class: the same
    classes as the plain SAT enumeration, and the class sizes add up to its count."""
    pytest.importorskip("pysat")
    for dim, M in ((2, 2), (3, 2)):
        plain, complete = sy.sat_search(dim, M, limit=100_000)
        reps, complete2 = sy.sat_search(dim, M, limit=100_000, by_class=True)
        assert complete and complete2
        assert sorted(sy.canonical(c) for c in reps) == sorted({sy.canonical(c) for c in plain})
        assert sum(c.n_variants for c in reps) == len(plain)
        sizes = {}
        for c in plain:
            sizes[sy.canonical(c)] = sizes.get(sy.canonical(c), 0) + 1
        assert {sy.canonical(c): c.n_variants for c in reps} == sizes


def test_the_reversal_condition_theorems_and_both_searches_agree():
    """The overshoot condition (every near-target state turns straight to the target):
    no 2D controller with one line and no 3D controller with two lines meets it (a 3D
    controller needs five different motions in the target and its four neighbours, so
    at least three lines); the enumeration filtered by the condition and the SAT form with
    it agree; 2D-2SP, which the paper designed to correct overshoot, is among them, and
    2D-1SP, which does not, is not."""
    pytest.importorskip("pysat")
    assert sy.sat_search(2, 1, reversal=True) == ([], True)
    assert sy.sat_search(3, 2, reversal=True) == ([], True)
    enum, _ = sy.search(2, 2)
    kept = [c for c in enum if sy.corrects_overshoot(2, c.motions, sy._patterns_of(c))]
    sat, complete = sy.sat_search(2, 2, reversal=True, by_class=True)
    assert complete and 0 < len(kept) < len(enum)
    assert sorted(sy.canonical(c) for c in sat) == sorted({sy.canonical(c) for c in kept})
    for c in sat:
        assert sy.corrects_overshoot(2, c.motions, sy._patterns_of(c))
    b2, b1 = sy.behaviour(mhpsim.controller("2d-2sp"), 2), sy.behaviour(mhpsim.controller("2d-1sp"), 2)
    assert any(sy.same_behaviour_up_to_symmetry(sy.behaviour_of(c), b2, 2) for c in sat)
    assert not any(sy.same_behaviour_up_to_symmetry(sy.behaviour_of(c), b1, 2) for c in sat)
    lam = {p: (0,) for p in sy.states(2)}                     # a controller that never turns fails it
    assert not sy.corrects_overshoot(2, {(0,): ("translate", 0, -1)}, lam)


def test_the_diagonal_space_theorems_and_its_superset_of_the_pure_space():
    """docs/synthesis.md "Diagonal turns": every controller of the pure space is in the widened
    one (the pure motions' successors are unchanged); with the overshoot condition no 3D
    controller with two lines exists even with two-axis turns, and with three lines none has a
    far-field path of at most 4 state changes and exactly 29 classes have 5."""
    pytest.importorskip("pysat")
    pure, c1 = sy.sat_search(3, 2, limit=100_000, by_class=True)
    wide, c2 = sy.sat_search(3, 2, limit=100_000, by_class=True, diagonal=True)
    assert c1 and c2 and {sy.canonical(c) for c in pure} < {sy.canonical(c) for c in wide}
    assert sy.sat_search(3, 2, reversal=True, diagonal=True) == ([], True)
    assert sy.sat_search(3, 3, reversal=True, diagonal=True, max_path=4, by_class=True) == ([], True)
    five, complete = sy.sat_search(3, 3, reversal=True, diagonal=True, max_path=5, by_class=True)
    assert complete and len(five) == 29 and max(c.longest_path for c in five) == 5
    for c in five:
        assert sy.check(3, c.motions, sy._patterns_of(c)) == (True, c.longest_path)
        assert sy.corrects_overshoot(3, c.motions, sy._patterns_of(c))
    assert sy.class_key(five[0]) != sy.class_key(sy.Candidate(**{**five[0].__dict__, "diagonal": False}))


def test_the_target_grid_is_the_papers_drag_and_distance_studies():
    from mhpsim.studies.catalog import DEFAULTS, settings
    g = sy.grid(3, "target")
    drags = [st for st in g if st["label"].startswith("drag")]
    assert [st["drag"] for st in drags] == [1.2 ** k for k in range(1, 27)]
    assert {(st["distance"], st["duration"]) for st in drags} == {(DEFAULTS["distance"], DEFAULTS["duration"])}
    dist = [(st["distance"], st["duration"]) for st in g if st["label"].startswith("distance")]
    assert dist == [(s["distance"], s["duration"]) for s in settings("distance")]
    assert [st["label"] for st in sy.screening_settings(3, "target")] == [
        "drag 1.2^1", "drag 1.2^26", "distance 2 BL", "distance 32 BL"]
    with pytest.raises(mhpsim.MhpsimError, match="--grid"):
        sy.grid(3, "huge")


def test_a_screened_search_orders_by_its_screen_and_resumes(tmp_path, monkeypatch, capsys):
    """Above SCREEN_ABOVE classes every class is screened first (screen.csv), the classes
    are then verified and ranked best-screened first, and a rerun reuses the screen."""
    pytest.importorskip("pysat")
    monkeypatch.setattr(sy, "SCREEN_ABOVE", 3)
    out = tmp_path / "s"
    argv = ["synthesize", "--dim", "2", "--lines", "2", "--reversal", "--trials", "2", "--screen-trials", "2",
            "--grid", "target", "--workers", "1", "--out", str(out)]
    assert main(argv) == 0
    assert "screened 9 of 9 classes" in capsys.readouterr().out
    import csv
    rows = list(csv.DictReader(open(out / "screen.csv")))
    assert len(rows) == 9 and set(rows[0]) >= {"name", "worst", "distance 32 BL"}
    summ = json.loads((out / "summary.json").read_text())
    assert summ["screened"] == 9 and summ["counts"]["reversal"] and summ["grid"] == "target"
    rec = json.loads(next((out / "candidates").glob("*.json")).read_text())
    assert set(rec["screen"]) >= {"worst", "drag 1.2^26"} and "drag 1.2^26" in rec["ranking"]["settings"]
    assert summ["unranked_worst_success_at_most"] is None    # every class was verified and ranked
    monkeypatch.setattr(sy, "_screen_one", lambda job: (_ for _ in ()).throw(AssertionError("rescreened")))
    monkeypatch.setattr(sy, "verify", lambda *a, **k: (_ for _ in ()).throw(AssertionError("reverified")))
    assert main(argv) == 0                                   # everything is reused
    # a stored result is reused only for the class it was made for (its key), not for its name alone
    text = (out / "screen.csv").read_text().splitlines()
    first = text[1].split(",")
    first[1] = "0" * 16
    (out / "screen.csv").write_text("\n".join([text[0], ",".join(first)] + text[2:]) + "\n")
    rec_path = next((out / "candidates").glob("*.json"))
    rec = json.loads(rec_path.read_text())
    rec["key"] = "0" * 16
    rec_path.write_text(json.dumps(rec))
    screened, verified = [], []
    labels = ["drag 1.2^1", "drag 1.2^26", "distance 2 BL", "distance 32 BL"]
    monkeypatch.setattr(sy, "_screen_one", lambda job: screened.append(job[1]) or dict(
        {"worst": 1.0, "mean": 1.0, "median_time": 1.0}, **{k: 1.0 for k in labels}))
    monkeypatch.setattr(sy, "verify", lambda *a, **k: verified.append(1) or {"passed": False})
    assert main(argv) == 0
    assert screened == [first[0]] and verified == [1]
    # as if the budget ran out after the screen: the bound on what the unranked classes could reach
    fresh = tmp_path / "t"
    fresh.mkdir()
    (fresh / "screen.csv").write_text((out / "screen.csv").read_text())
    monkeypatch.setattr(sy, "_verify_and_rank", lambda job: (None, None))
    assert main(argv[:-1] + [str(fresh), "--trials", "4"]) == 0
    rows = list(csv.DictReader(open(fresh / "screen.csv")))
    want = max(min(float(r[k]) * 2 + 2 for k in labels) / 4 for r in rows)
    got = json.loads((fresh / "summary.json").read_text())
    assert got["ranked"] == 0 and got["unranked_worst_success_at_most"] == want
    for bad, words in [(["--grid", "huge"], "--grid"), (["--grid", "target", "--full-grid"], "--full-grid"),
                       (["--screen-trials", "0"], "--screen-trials")]:
        capsys.readouterr()
        assert main(["synthesize", "--dim", "2", "--lines", "1", *bad, "--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (bad, err)


def test_3d_synth_on_the_target_grid_as_documented():
    """docs/synthesis.md and docs/controllers.md "3D-synth": 100 trials per setting of the
    target grid, flawless everywhere (the issue's 95% target); the previous 3d-synth (three
    lines, two-axis turns) 94% at the highest drag, its pure-turn predecessor 90%."""
    r = sy.rank(mhpsim.controller("3d-synth"), 3, 100, "target")
    assert r["worst_success"] == 1.0 and len(r["settings"]) == 29
    from pathlib import Path
    high = [st for st in sy.grid(3, "target") if st["label"] == "drag 1.2^26"]
    for name, want in (("synth-3d-3l-diagonal-105.ctl", 0.94), ("synth-3d-3l-3128.ctl", 0.9)):
        prev = Path(__file__).parents[1] / "docs" / "synthesis" / name
        assert sy.rank(mhpsim.controller(str(prev)), 3, 100, "target", settings=high)["worst_success"] == want


def test_class_representatives_do_not_depend_on_string_hashing():
    """sat_search(by_class=True) returns each class's canonical member: the solver's order
    follows the clauses', which followed set iteration and so PYTHONHASHSEED (a rerun of
    `mhpsim synthesize` wrote symmetric images of the same classes before); the own-goal
    space's too."""
    pytest.importorskip("pysat")
    import os
    import subprocess
    import sys
    code = ("from mhpsim.controllers import synthesis as sy, hashlib; "
            "c, _ = sy.sat_search(3, 3, reversal=True, diagonal=True, max_path=6, by_class=True); "
            "print(len(c), hashlib.sha256(''.join(sorted(x.to_ctl('x') for x in c)).encode()).hexdigest()); "
            "c, _ = sy.sat_search(3, 2, reversal=True, diagonal=True, max_path=5, by_class=True, own_goal=True); "
            "print(len(c), hashlib.sha256(''.join(sorted(x.to_ctl('x') for x in c)).encode()).hexdigest())")
    code = code.replace("synthesis as sy, hashlib", "synthesis as sy; import hashlib")
    # this process's string hashing against a subprocess's with another seed (a different one for sure)
    import contextlib
    import io
    here = io.StringIO()
    with contextlib.redirect_stdout(here):
        exec(code, {})
    own = os.environ.get("PYTHONHASHSEED", "")
    other = str(int(own) + 1) if own.isdigit() else "1"
    assert sys.flags.hash_randomization or own.isdigit()
    sub = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONHASHSEED": other},
                         capture_output=True, text=True, check=True).stdout
    assert sub == here.getvalue()
    lines = sub.splitlines()
    assert lines[0].startswith("1150 ") and lines[1].startswith("580 ")


# ------------------------------------------------------------------ pumps that read their own goal sensors
def _own_goal_version(c):
    """A line-gated candidate as a member of the own-goal space: its motion and rules per state."""
    lam_of = sy._patterns_of(c)
    return sy.Candidate(c.dim, c.lines, {p: c.motions[lam_of[p]] for p in sy.states(c.dim)},
                        {p: c.pump_rules[lam_of[p]] for p in sy.states(c.dim)}, c.longest_path, 0,
                        diagonal=c.diagonal, own_goal=True)


def test_every_motion_has_one_strongest_realisation():
    """The own-goal search gives each motion its strongest rules with the fewest pumps; that is
    no restriction only because they are unique."""
    for dim, diagonal in ((2, False), (3, False), (3, True)):
        for m, r in sy.realisations(dim, diagonal).items():
            assert r.ties == [r.rules], (dim, m)


def test_own_goal_theorems_and_the_two_line_controllers():
    """docs/synthesis.md "Own goal sensors": no 3D controller with fewer than two lines even
    when pumps read their own goal sensors; with two lines, the overshoot condition and two-axis
    turns, 580 classes have a far-field path of at most 5, among them 3D-5SP's behaviour; every
    one the engine's pumps realise as the search says."""
    pytest.importorskip("pysat")
    for M in (0, 1):
        assert sy.sat_search(3, M, diagonal=True, own_goal=True) == ([], True)
    cands, complete = sy.sat_search(3, 2, reversal=True, diagonal=True, own_goal=True, max_path=5, by_class=True,
                                    limit=10 ** 5)
    assert complete and len(cands) == 580 and sum(c.n_variants for c in cands) == 8720
    b5 = sy.behaviour(mhpsim.controller("3d-5sp"), 3)
    same = [c for c in cands if sy.same_behaviour_up_to_symmetry(sy.behaviour_of(c), b5, 3)]
    assert len(same) == 1 and same[0].lines == ((2, 3), (4, 5))           # b1 = d3 | d4, b2 = d5 | d6
    rng = np.random.default_rng(3)
    for k in [0, len(cands) - 1, *rng.choice(len(cands), 8, replace=False)]:
        c = cands[int(k)]
        assert not sy.view_conflicts(3, c.lines, c.pump_rules)
        ctl = from_text(c.to_ctl("x"))
        assert sy.behaviour(ctl, 3) == c.motions                          # the engine's probe, classified numerically
        lam_of = {p: p for p in sy.states(3)}
        assert sy.check(3, c.motions, lam_of) == (True, c.longest_path) and sy.corrects_overshoot(3, c.motions, lam_of)


def test_view_conflicts_are_what_lines_and_own_sensors_cannot_tell_apart():
    """Mutations: the 3D-5SP-like controller with one state's motion replaced by another (with
    its rules).  Where ``view_conflicts`` finds none, the written controller does exactly the
    mutated motions (the engine's probe); where it finds some, some module sees two states alike
    that ask it to pump differently, and the written controller does not."""
    pytest.importorskip("pysat")
    cands, _ = sy.sat_search(3, 2, reversal=True, diagonal=True, own_goal=True, max_path=5, by_class=True,
                             limit=10 ** 5)
    b5 = sy.behaviour(mhpsim.controller("3d-5sp"), 3)
    c = next(c for c in cands if sy.same_behaviour_up_to_symmetry(sy.behaviour_of(c), b5, 3))
    real = sy.realisations(3, True)
    seen = set()
    for state in [(1, 0, 0), (0, 1, 1), (-1, -1, 0), (1, -1, 1)]:
        for other in sorted(real, key=str)[::3]:
            if other == c.motions[state] or other == ("idle",):
                continue
            mutated = {**c.pump_rules, state: real[other].rules}
            bad = bool(sy.view_conflicts(3, c.lines, mutated))
            mc = sy.Candidate(3, c.lines, {**c.motions, state: other}, mutated, 0, 0, diagonal=True, own_goal=True)
            assert (sy.behaviour(from_text(mc.to_ctl("m")), 3) == mc.motions) is (not bad), (state, other)
            seen.add(bad)
    assert seen == {True, False}


def test_the_own_goal_space_holds_every_line_gated_controller():
    """Two searches written independently (the line-gated enumeration, the own-goal SAT form):
    every line-gated class, its motions written per state, is an own-goal class (2D, one and two
    lines, with and without the overshoot condition), and the own-goal 2D counts."""
    pytest.importorskip("pysat")
    for M, counts in ((1, (4, 8)), (2, (226, 904))):
        own, complete = sy.sat_search(2, M, own_goal=True, by_class=True, limit=10 ** 5)
        assert complete and (len(own), sum(c.n_variants for c in own)) == counts
        keys = {sy.canonical(c) for c in own}
        gated, _ = sy.search(2, M)
        assert gated and all(sy.canonical(_own_goal_version(c)) in keys for c in gated)
        rev, _ = sy.sat_search(2, M, own_goal=True, reversal=True, by_class=True, limit=10 ** 5)
        rkeys = {sy.canonical(c) for c in rev}
        assert rkeys <= keys
        lam = lambda c: sy._patterns_of(c)
        assert all(sy.canonical(_own_goal_version(c)) in rkeys for c in gated
                   if sy.corrects_overshoot(2, c.motions, lam(c)))


def test_synthesize_own_goal_command(tmp_path, capsys):
    pytest.importorskip("pysat")
    out = tmp_path / "og"
    assert main(["synthesize", "--dim", "2", "--lines", "1", "--own-goal", "--trials", "3", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["counts"]["own_goal"] and s["counts"]["complete"] and s["classes"] == 4
    assert s["counts"]["valid_motion_level"] == 8                 # one line: no relabelling
    rec = json.loads((out / "candidates" / "synth-2d-1l-own-001.json").read_text())
    assert set(rec["motions"]) == {sy.state_text(p) for p in sy.states(2)} and rec["pump_level_realisations"] is None
    assert s["verified"] == 4 and {"2d-1sp", "2d-2sp"} <= set(s["rediscovered"])
    text = (out / "candidates" / "synth-2d-1l-own-001.ctl").read_text()
    assert " d" in text.split("p1 =")[1]                              # its pumps read goal sensors
