"""The claims report's grading: clauses as checks, verdicts from clauses, intervals from independent trials.

A synthetic "paper world" (tables in which every sentence of the paper is true) is graded:
every claim holds.  Then each clause of each claim is made false in turn by a hand-written
change to the tables; the clause must read false and the claim must no longer hold.
"""
import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from mhpsim.errors import MhpsimError
from mhpsim.studies import causes
from mhpsim.studies.claimbook import CLAIMS, BY_ID
from mhpsim.studies.claims import (FAILS, HOLDS, MISSING, PARTLY, ClauseResult, Rate, Where, grade,
                                   independent_units, median_interval, newcombe, verdict)
from mhpsim.studies.runner import builtin

N = 100


def _outcome(study, c, s):
    """(successes, wrong-face failures, timeouts) of N trials in the paper's world; s: the setting's values."""
    if study == "drag":
        cd = s["drag"]
        if cd > 225:
            return 0, 0, N
        if c == "3d-0sp":
            return 70, 30, 0
        if c == "3d-2sp":
            return (50, 0, 50) if cd < 18.4 else (100, 0, 0)
        return (100, 0, 0) if cd <= 138 else (50, 0, 50)
    if study == "distance":
        bl = {25.5: 2, 85.5: 8, 325.5: 32}[s["distance"]]
        if c == "3d-0sp":
            return {2: (30, 70, 0), 8: (70, 30, 0), 32: (100, 0, 0)}[bl]
        if c == "3d-2sp":
            return {2: (70, 0, 30), 8: (100, 0, 0), 32: (10, 0, 90)}[bl]
        return 100, 0, 0
    if study == "resolution":
        k = s["modules_per_side"]
        if c == "3d-0sp":
            return (100, 0, 0) if k <= 4 else (30, 70, 0)
        if c == "3d-2sp":
            return (100, 0, 0) if k <= 32 else (70, 0, 30)
        return 100, 0, 0
    if study == "actuation-noise":
        p = s["actuation_noise"]
        if p >= 0.5:
            return 0, 0, N
        if c == "3d-0sp":
            return 70, 30, 0
        if c == "3d-2sp":
            return (100, 0, 0) if p < 0.2 else (60, 0, 40)
        return 100, 0, 0
    if study == "sensor-noise":
        p = s["sensor_noise"]
        if c == "3d-0sp":
            return (70, 30, 0) if p <= 0.85 else (20, 0, 80)
        return (100, 0, 0) if p == 0 else (0, 0, N)
    raise KeyError(study)


def _table(study):
    st = builtin(study)
    rows = []
    for i, setting in enumerate(st.settings):
        s = {"drag": 20.0, "distance": 85.5, "actuation_noise": 0.0, "sensor_noise": 0.0, **setting}
        s["modules_per_side"] = (setting.get("size") or (10,))[0]
        for c in st.controllers:
            k, w, _ = _outcome(study, c, s)
            for t in range(N):
                ok, reached = t < k, t < k + w
                rows.append({"setting": i, "label": s["label"], "controller": c, "trial": t, "seed": 0,
                             "success": ok, "reached": reached,
                             "time": (100.0 + t) * (1.0 if c == "3d-0sp" else 1.5) if reached else np.nan,
                             "drag": s["drag"], "distance": s["distance"], "modules_per_side": s["modules_per_side"],
                             "actuation_noise": s["actuation_noise"], "sensor_noise": s["sensor_noise"]})
    return pd.DataFrame(rows)


STUDIES = ("drag", "distance", "resolution", "actuation-noise", "sensor-noise")
FACTS = {"graph:acyclic": True, "graph:every path ends in the target": True, "graph:unique path from every state": True,
         "graph:at most 8 transitions": True, "qs:2d-1sp:6x4": (50, 50), "qs:2d-1sp:3x2": (50, 50),
         "qs:3d-2sp:4x4x4": (50, 50), "qs:3d-2sp:3x2x5": (50, 50), "corollary-torque": 0.0}


@pytest.fixture(scope="module")
def world():
    return {name: _table(name) for name in STUDIES} | {"analysis": dict(FACTS)}


def _fake_signatures(flip=()):
    """The reruns of the cause clauses, faked: low drag and 32 body lengths overshoot, 2 body lengths approach;
    ``flip``: (study, column, value) whose signature is swapped."""
    def rerun(study, rows, controller):
        r = rows.iloc[0]
        sig = "overshoot" if study == "drag" or r["distance"] == 325.5 else "approaching"
        for st, col, val in flip:
            if st == study and (val is None or np.isclose(r[col], val)):
                sig = {"overshoot": "approaching", "approaching": "overshoot"}[sig]
        return [{sig} for _ in range(len(rows))]
    return rerun


def _where(df, **cond):
    m = np.ones(len(df), bool)
    for k, v in cond.items():
        if k == "controller":
            m &= (df["controller"] == v).to_numpy()
        else:
            lo, hi = v if isinstance(v, tuple) else (v, v)
            m &= ((df[k] >= lo - 1e-9) & (df[k] <= hi + 1e-9)).to_numpy()
    return m


def _set(study, values, **cond):
    def f(t):
        df = t[study].copy()
        m = _where(df, **cond)
        for col, v in values.items():
            df.loc[m, col] = v(df[m]) if callable(v) else v
        return {**t, study: df}
    return f


def _fail(study, k, **cond):
    """The first k trials of every selected level fail with a timeout."""
    def f(t):
        df = t[study].copy()
        m = _where(df, **cond) & (df["trial"] < k).to_numpy()
        df.loc[m, ["success", "reached"]] = False
        df.loc[m, "time"] = np.nan
        return {**t, study: df}
    return f


def _succeed(study, **cond):
    return _set(study, {"success": True, "reached": True, "time": 100.0}, **cond)


def _facts(**kv):
    return lambda t: {**t, "analysis": {**t["analysis"], **kv}}


FLIP = "flip"     # marker: the clause is a cause clause; the fake reruns swap signatures at this level
BREAK = {
    ("drag-none-above-225", 0): _set("drag", {"reached": True}, drag=(226, 1e9), trial=0),
    ("drag-0sp-70", 0): _succeed("drag", controller="3d-0sp"),
    ("drag-0sp-70", 1): _set("drag", {"reached": False}, controller="3d-0sp", trial=(70, 99)),
    ("drag-2sp-window", 0): _fail("drag", 1, controller="3d-2sp", drag=(31, 32)),
    ("drag-2sp-window", 1): _succeed("drag", controller="3d-2sp", drag=(0, 18.3)),
    ("drag-2sp-window", 2): (FLIP, ("drag", "drag", None)),
    ("drag-3d-5sp-flawless", 0): _fail("drag", 5, controller="3d-5sp", drag=(6, 6.3)),
    ("drag-3d-5sp-flawless", 1): _succeed("drag", controller="3d-5sp", drag=(139, 1e9)),
    ("drag-centralized-flawless", 0): _fail("drag", 5, controller="centralized", drag=(6, 6.3)),
    ("drag-centralized-flawless", 1): _succeed("drag", controller="centralized", drag=(139, 1e9)),
    ("distance-0sp", 0): _fail("distance", 50, controller="3d-0sp", distance=325.5),
    ("distance-0sp", 1): _succeed("distance", controller="3d-0sp", distance=25.5),
    ("distance-2sp", 0): _succeed("distance", controller="3d-2sp", distance=25.5),
    ("distance-2sp", 1): (FLIP, ("distance", "distance", 25.5)),
    ("distance-2sp", 2): _fail("distance", 1, controller="3d-2sp", distance=85.5),
    ("distance-2sp", 3): _succeed("distance", controller="3d-2sp", distance=325.5),
    ("distance-2sp", 4): (FLIP, ("distance", "distance", 325.5)),
    ("distance-3d-5sp-always", 0): _fail("distance", 2, controller="3d-5sp", distance=85.5),
    ("distance-centralized-always", 0): _fail("distance", 2, controller="centralized", distance=325.5),
    ("distance-0sp-fastest", 0): _set("distance", {"time": lambda d: d["time"] * 3}, controller="3d-0sp"),
    ("resolution-0sp", 0): _succeed("resolution", controller="3d-0sp", modules_per_side=(32, 64)),
    ("resolution-2sp", 0): _fail("resolution", 50, controller="3d-2sp", modules_per_side=3),
    ("resolution-2sp", 1): _fail("resolution", 20, controller="3d-2sp", modules_per_side=16),
    ("resolution-2sp", 2): _succeed("resolution", controller="3d-2sp", modules_per_side=64),
    ("resolution-5sp", 0): _fail("resolution", 2, controller="3d-5sp", modules_per_side=8),
    ("resolution-centralized", 0): _fail("resolution", 10, controller="centralized", modules_per_side=8),
    ("actuation-hardly", 0): _fail("actuation-noise", 40, controller="3d-0sp", actuation_noise=0.3),
    ("actuation-hardly", 1): _fail("actuation-noise", 20, controller="3d-5sp", actuation_noise=0.4),
    ("actuation-hardly", 2): _fail("actuation-noise", 20, controller="centralized", actuation_noise=0.1),
    ("actuation-hardly", 3): _succeed("actuation-noise", controller="3d-2sp", actuation_noise=(0, 0.45)),
    ("actuation-none-from-05", 0): _set("actuation-noise", {"reached": True}, actuation_noise=(0.5, 1), trial=3),
    ("sensor-susceptible", 0): _succeed("sensor-noise", controller="3d-2sp", sensor_noise=0.01),
    ("sensor-susceptible", 1): _succeed("sensor-noise", controller="3d-5sp", sensor_noise=0.05),
    ("sensor-0sp-085", 0): _fail("sensor-noise", 50, controller="3d-0sp", sensor_noise=0.5),
    ("sensor-0sp-085", 1): _fail("sensor-noise", 60, controller="3d-0sp", sensor_noise=0.85),
    ("analysis-2sp-graph", 0): _facts(**{"graph:acyclic": False}),
    ("analysis-2sp-graph", 1): _facts(**{"graph:every path ends in the target": False}),
    ("analysis-2sp-graph", 2): _facts(**{"graph:unique path from every state": False}),
    ("analysis-2sp-graph", 3): _facts(**{"graph:at most 8 transitions": False}),
    ("analysis-quasi-static", 0): _facts(**{"qs:2d-1sp:6x4": (49, 50)}),
    ("analysis-quasi-static", 1): _facts(**{"qs:2d-1sp:3x2": (0, 50)}),
    ("analysis-quasi-static", 2): _facts(**{"qs:3d-2sp:4x4x4": (49, 50)}),
    ("analysis-quasi-static", 3): _facts(**{"qs:3d-2sp:3x2x5": (49, 50)}),
    ("analysis-corollary-1", 0): _facts(**{"corollary-torque": 1e-3}),
}
PAPER = [c for c in CLAIMS if c.source == "paper"]


def test_every_clause_of_every_paper_claim_has_a_breaking_case():
    want = {(c.id, i) for c in PAPER for i in range(len(c.clauses))}
    assert want == set(BREAK)


def test_the_paper_world_satisfies_every_claim(world, monkeypatch):
    monkeypatch.setattr(causes, "rerun_signatures", _fake_signatures())
    for spec in PAPER:
        c = grade(spec, dict(world))
        assert c.verdict == HOLDS, (spec.id, [(r.text, r.holds, r.measured) for r in c.clauses])


@pytest.mark.parametrize("key", sorted(BREAK), ids=lambda k: f"{k[0]}-{k[1]}")
def test_a_failing_clause_changes_the_verdict(world, monkeypatch, key):
    claim_id, i = key
    change = BREAK[key]
    if isinstance(change, tuple):                      # a cause clause: the reruns show the other signature
        monkeypatch.setattr(causes, "rerun_signatures", _fake_signatures([change[1]]))
        tables = dict(world)
    else:
        monkeypatch.setattr(causes, "rerun_signatures", _fake_signatures())
        tables = change(dict(world))
    c = grade(BY_ID[claim_id], tables)
    assert c.clauses[i].holds is False, (c.clauses[i].text, c.clauses[i].measured)
    assert c.verdict in (PARTLY, FAILS), c.verdict
    assert (c.verdict == FAILS) == all(r.holds is not True for r in c.clauses)


def test_verdict_from_clauses():
    r = lambda h: ClauseResult("x", h, "")           # noqa: E731
    assert verdict([r(True), r(True)]) == HOLDS
    assert verdict([r(True), r(False)]) == PARTLY
    assert verdict([r(True), r(None)]) == PARTLY
    assert verdict([r(False), r(None)]) == FAILS
    assert verdict([r(None)]) == MISSING
    assert verdict([]) == MISSING


def test_pooled_rates_count_each_orientation_once():
    """Common random numbers: 27 levels of the same 100 trials are 100 independent trials, not 2,700."""
    rows = [{"setting": s, "label": f"l{s}", "controller": "a", "trial": t, "seed": 0, "success": t < 61,
             "reached": True, "drag": float(s)} for s in range(27) for t in range(100)]
    df = pd.DataFrame(rows)
    assert independent_units(df) == 100
    res = Rate("x", ("a",), "success", (), "pooled", threshold=(0.6, 0.8)).check({"x": df})
    assert res.holds is True and res.independent == 100
    lo, hi = (float(v.strip("%")) / 100 for v in res.interval.strip("[]").split(", "))
    assert lo < 0.6 < hi and res.firm is False        # 61/100 cannot tell 60% from 61%
    fresh = df.assign(seed=df["setting"])               # fresh orientations per level: 2,700 independent
    res2 = Rate("x", ("a",), "success", (), "pooled", threshold=(0.55, 0.8)).check({"x": fresh})
    assert res2.independent == 2700 and res2.firm is True


def test_the_criterion_text_comes_from_the_thresholds_it_checks():
    base = Rate("x", ("a",), "success", (Where("drag", "<=", 138),), "every", ">=", 0.9)
    moved = dataclasses.replace(base, threshold=0.5)
    assert "90%" in base.text() and "50%" in moved.text() and "90%" not in moved.text()
    df = pd.DataFrame([{"setting": 0, "label": "l", "controller": "a", "trial": t, "seed": 0, "success": t < 70,
                        "reached": True, "drag": 20.0} for t in range(100)])
    assert base.check({"x": df}).holds is False and moved.check({"x": df}).holds is True


def test_interval_helpers_against_known_values():
    x = np.arange(1, 101, dtype=float)
    assert median_interval(x) == (40.0, 61.0)           # order statistics 40 and 61 for n = 100
    assert median_interval(np.arange(1, 11, dtype=float)) == (2.0, 9.0)     # n = 10: x(2), x(9)
    # Newcombe's example (1998, method 10): 56/70 vs 48/80 -> [0.0524, 0.3339]
    from mhpsim.studies.claims import wilson
    lo, hi = newcombe(56 / 70, wilson(56, 70), 48 / 80, wilson(48, 80))
    assert lo == pytest.approx(0.0524, abs=5e-4) and hi == pytest.approx(0.3339, abs=5e-4)


def test_signatures_of_spinning_and_approaching_trajectories():
    T = 400
    ang = np.linspace(0, 6 * np.pi, T)            # three turns about z
    spin = np.stack([np.cos(ang / 2), 0 * ang, 0 * ang, np.sin(ang / 2)], 1)
    still = np.tile([1.0, 0, 0, 0], (T, 1))
    goal = np.tile([-50.0, 0, 0], (T, 1))
    pos0 = np.zeros((T, 3))
    approach = np.stack([np.linspace(0, -30, T), 0 * ang, 0 * ang], 1)
    n1 = np.array([-1.0, 0, 0])
    assert causes.signature(spin, pos0, goal, n1) == {"overshoot"}
    assert causes.signature(still, approach, goal, n1) == {"approaching"}
    assert causes.signature(still, pos0, goal, n1) == set()
    half = np.stack([np.cos(ang / 6), 0 * ang, 0 * ang, np.sin(ang / 6)], 1)     # one turn: not a full extra turn
    assert causes.signature(half[: T // 2], pos0[: T // 2], goal[: T // 2], n1) == set()


def test_cause_reruns_reproduce_the_table(tmp_path):
    """A real rerun: 3D-2SP's failures at 2 body lengths (time limit), from a small study run."""
    from mhpsim.studies.causes import Cause
    from mhpsim.studies.claimbook import D2
    from mhpsim.studies.runner import run_study
    st = builtin("distance", trials=12)
    st = st.with_(settings=st.settings[:1], controllers=["3d-2sp"])
    df = run_study(st, tmp_path / "d", workers=1, quiet=True)
    assert (~df["success"]).any()
    res = Cause("distance", "3d-2sp", (D2,), "approaching", sample=3).check({"distance": df})
    assert res.holds is not None and res.independent == min(3, int((~df["success"]).sum()))
    forged = df.assign(success=~df["success"])           # outcomes the engine does not give: refused, not graded
    bad = Cause("distance", "3d-2sp", (D2,), "approaching", sample=2).check({"distance": forged})
    assert bad.holds is None and "does not reproduce" in bad.measured


def test_regrade_writes_the_report_from_finished_folders(tmp_path, monkeypatch, capsys):
    from mhpsim.cli import main
    from mhpsim.studies import report
    from mhpsim.studies.runner import run_study
    st = builtin("resolution", trials=3)
    st = st.with_(settings=st.settings[:2], controllers=["3d-0sp", "3d-5sp"])
    run_study(st, tmp_path / "resolution", workers=1, quiet=True)
    monkeypatch.setattr(report, "analysis_facts", lambda quick: dict(FACTS))
    assert main(["report", str(tmp_path), "--quick"]) == 0
    md = (tmp_path / "report.md").read_text()
    assert "resolution-5sp" in md and "95% interval" in md and (tmp_path / "report.html").exists()
    import json
    claims = json.loads((tmp_path / "claims.json").read_text())
    assert {c["id"] for c in claims} >= {"resolution-5sp", "analysis-corollary-1"}
    assert all("clauses" in c and "firm" in c for c in claims)
    capsys.readouterr()
    assert main(["report", str(tmp_path / "nowhere")]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_readme_and_reproduction_summary_follow_the_full_report():
    import json
    import re
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    claims = json.loads((root / "docs/reproduction/full/claims.json").read_text())
    paper = [c for c in claims if c["source"] == "paper"]
    n = {v: sum(c["verdict"] == v for c in paper) for v in (HOLDS, PARTLY, FAILS)}
    m = re.search(r"(\d+) of the paper's (\d+) claims hold,\s+(\d+) partly, (\d+) does? not",
                  (root / "README.md").read_text())
    assert m and tuple(map(int, m.groups())) == (n[HOLDS], len(paper), n[PARTLY], n[FAILS])
    assert f"**{n[HOLDS]} hold, {n[PARTLY]} partly, {n[FAILS]} does not hold**" in \
        (root / "docs/reproduction/README.md").read_text()


def test_robust_claims_read_the_robust_noise_study():
    from mhpsim.studies.catalog import ROBUST_CONTROLLERS
    st = builtin("robust-noise")
    rows = []
    for i, s in enumerate(st.settings):
        for c in ROBUST_CONTROLLERS:
            ps, pa = s.get("sensor_noise", 0.0), s.get("actuation_noise", 0.0)
            k = 100 if c == "3d-robust" else (60 if ps <= 0.8 else 20)
            for t in range(N):
                rows.append({"setting": i, "label": s["label"], "controller": c, "trial": t, "seed": 0,
                             "success": t < k, "reached": t < k, "time": 100.0, "sensor_noise": ps,
                             "actuation_noise": pa, "noise_model": s["noise_model"]})
    df = pd.DataFrame(rows)
    specs = [c for c in CLAIMS if c.study == "robust-noise"]
    assert len(specs) == 4
    assert all(grade(c, {"robust-noise": df}).verdict == HOLDS for c in specs)
    bad = df.copy()
    m = (bad["controller"] == "3d-robust") & np.isclose(bad["sensor_noise"], 0.85) & (bad["trial"] >= 50)
    bad.loc[m, "success"] = False                        # 50% at P = 0.85: below the 60% target
    g = grade(BY_ID["robust-sensor"], {"robust-noise": bad})
    assert g.verdict == PARTLY and [r.holds for r in g.clauses] == [True, False]
    held_only = df.copy()
    m = (held_only["controller"] == "3d-robust") & (held_only["noise_model"] == "held") & (held_only["trial"] >= 10)
    held_only.loc[m, "success"] = False                  # the held model does not count for the replace targets
    assert grade(BY_ID["robust-sensor"], {"robust-noise": held_only}).verdict == HOLDS


def test_the_synthesized_study_is_issue_15s_target_grid_and_its_claim_reads_it():
    """The `synthesized` study runs 3D-synth on exactly the settings of synthesis.grid(3, "target")
    (the drag study to c_d = 1.2^26, the distance study), and claim synth-95 holds on the stored
    full run and fails when one setting drops below 95%."""
    from pathlib import Path
    from mhpsim.controllers import synthesis as sy
    from mhpsim.studies.catalog import DEFAULTS
    st = builtin("synthesized")
    assert st.controllers == ("3d-synth",)
    got = [(s.get("drag", DEFAULTS["drag"]), s.get("distance", DEFAULTS["distance"]),
            s.get("duration", DEFAULTS["duration"])) for s in st.settings]
    assert got == [(g["drag"], g["distance"], g["duration"]) for g in sy.grid(3, "target")]
    root = Path(__file__).resolve().parents[1]
    df = pd.read_parquet(root / "docs/reproduction/full/synthesized/results.parquet")
    assert len(df) == 29 * 100
    assert grade(BY_ID["synth-95"], {"synthesized": df}).verdict == HOLDS
    bad = df.copy()
    m = (bad["label"] == "c_d=1.2^26") & (bad["trial"] < 6)
    bad.loc[m, "success"] = False                        # 94% at the highest drag
    assert grade(BY_ID["synth-95"], {"synthesized": bad}).verdict == FAILS


def test_claims_graded_as_their_tables_arrive_equal_grading_at_the_end():
    """report.Grading (reproduce grades each claim once the tables it reads are in) gives the claims
    of grade_tables on the same tables, clause by clause, also with the studies added in another
    order; on the full reproduction's tables."""
    import json
    from dataclasses import asdict
    from pathlib import Path
    from mhpsim.studies.report import Grading, grade_tables, studies
    root = Path(__file__).resolve().parents[1] / "docs/reproduction/full"
    tables = {st.name: pd.read_parquet(root / st.name / "results.parquet") for st in studies(False)}
    facts = {"graph:reach": True, "qs:2d-1sp:6x4": (50, 50), "corollary-torque": 0.0}
    dump = lambda cs: json.dumps([{**asdict(c), "sens": {k: asdict(v) for k, v in c.sensitivity.items()}}
                                  for c in cs], default=str)
    for order in (list(tables), list(reversed(tables))):
        g = Grading(order)
        early = []
        for name in order:
            g.add(name, tables[name])
            early.append(len(g.early))
        assert early[-1] >= 20                             # most claims graded before the end
        assert early[0] > 0 or order[0] != "drag"          # the drag claims once drag is in
        want = grade_tables({n: tables[n] for n in order}, False, facts)
        assert dump(g.finish(facts)) == dump(want)


def test_reproduce_on_workers_equals_its_regrade_here(tmp_path):
    """reproduce with two workers (the figures and the analysis facts on the workers, most claims
    graded by a thread while the later studies run) against regrade of its folder (everything in
    this process, claims graded at the end): the same claims.json and byte-identical figures."""
    from mhpsim.studies import runner
    from mhpsim.studies.report import regrade, reproduce
    out = tmp_path / "r"
    try:
        reproduce(out, quick=True, trials=1, workers=2, quiet=True)
    finally:
        runner.close_pools()
    figs = {p: p.read_bytes() for p in out.rglob("fig-*")}
    assert len(figs) >= 25 and {p.suffix for p in figs} == {".png", ".svg"}
    claims = (out / "claims.json").read_text()
    assert len(json.loads(claims)) >= 30
    for p in figs:
        p.unlink()
    regrade(out, quick=True)
    assert (out / "claims.json").read_text() == claims
    assert {p: p.read_bytes() for p in out.rglob("fig-*")} == figs


def test_reproduce_runs_and_grades_only_the_studies_asked_for(tmp_path, capsys):
    """``reproduce(only=...)`` (``mhpsim reproduce --studies``): just those studies' folders, their
    claims and the analysis claims, graded as regrade grades the same folders; an unknown name is a
    one-line error that names it, before anything is written."""
    from mhpsim.cli import main
    from mhpsim.studies import runner
    from mhpsim.studies.report import regrade, reproduce, study_selection
    assert study_selection("paper") == ("drag", "distance", "resolution", "actuation-noise", "sensor-noise")
    assert study_selection("synthesized, distance,paper")[:2] == ("drag", "distance")
    out = tmp_path / "r"
    try:
        reproduce(out, quick=True, trials=1, workers=1, quiet=True, only="synthesized,distance")
    finally:
        runner.close_pools()
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["distance", "synthesized"]
    claims = json.loads((out / "claims.json").read_text())
    assert {c["study"] for c in claims} == {"distance", "synthesized", "analysis"}
    text = (out / "claims.json").read_text()
    regrade(out, quick=True)
    assert (out / "claims.json").read_text() == text
    bad = tmp_path / "bad"
    assert main(["reproduce", "--quick", "--studies", "distance,nope", "--out", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'nope'" in err and "--studies" in err and not bad.exists()
    with pytest.raises(MhpsimError, match="only: unknown study 'x'"):
        reproduce(bad, quick=True, only="x")
    assert not bad.exists()
