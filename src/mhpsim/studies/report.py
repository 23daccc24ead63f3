"""The reproduction report: run the studies, grade every claim, write the report.

``reproduce(out, quick=False)`` runs (or resumes) the studies into ``out/<study>/``;
``regrade(out)`` grades studies already there.  Both write ``out/report.md``, a
self-contained ``out/report.html`` (figures inlined as base64 PNG; no network requests)
and ``out/claims.json``.  The claims are data (:mod:`mhpsim.studies.claimbook`), graded
clause by clause (:mod:`mhpsim.studies.claims`); rendering is :mod:`mhpsim.studies.render`.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

from mhpsim.errors import MhpsimError
from mhpsim.studies.claimbook import CLAIMS, analysis_facts
from mhpsim.studies.causes import Cause
from mhpsim.studies.claims import (FAILS, HOLDS, MISSING, PARTLY, Change, Claim, Fastest, Rate, Versus, grade,
                                   relabel)
from mhpsim.studies.figures import plot_study, summary_table
from mhpsim.studies.render import markdown, page
from mhpsim.studies.runner import Study, TrialStore, builtin, chunks, load_results, run_study, trial_key

__all__ = ["reproduce", "regrade", "grade_tables", "studies", "variant", "NOISE_VARIANTS", "QUICK_LEVELS",
           "HOLDS", "PARTLY", "FAILS", "MISSING"]

#: --quick: the levels kept from each study (indices into the full lists) and trials.
QUICK_TRIALS = 8
QUICK_LEVELS = {
    "drag": [0, 13, 15, 26, 29],                         # k = 1, 14, 16, 27, 30
    "distance": [0, 1, 2],
    "resolution": [0, 2, 5, 7],                            # 2, 4, 10, 20 modules per side
    "actuation-noise": [0, 8, 10, 16],                     # P = 0, 0.4, 0.5, 0.8
    "sensor-noise": [0, 3, 19],                            # P = 0, 0.05, 0.85
    "moving-goal": [0, 3, 5, 7, 10, 12],                   # 0, 0.2, 0.5, 0.9 v_inf; a circle; the course
    "shapes": "l cup plus box-6 u2 ring2 diamond2 random-100-s1 random-200-s2-oc".split(),   # by label
    "robust-noise": [f"{k} P={p} ({m})" for m in ("replace", "held")
                     for k, p in (("sensor", 0), ("sensor", 0.01), ("sensor", 0.5), ("sensor", 0.85),
                                  ("actuation", 0.4), ("actuation", 0.6))],
    "synthesized": [0, 25, 26, 28],                        # c_d = 1.2, 1.2^26; 2 and 32 body lengths
}


#: The paper's noise claims rerun under the other noise models (docs/model.md "Noise models"):
#: (study, model, hold time s); the burst hold of 10 s is our choice (the paper gives none).
NOISE_VARIANTS = (("actuation-noise", "flip", 0.0), ("actuation-noise", "held", 0.0),
                  ("actuation-noise", "burst", 10.0), ("sensor-noise", "flip", 0.0))


def variant(st: Study, model: str, hold: float) -> Study:
    """A noise study under another noise model (same levels, seeds and controllers)."""
    sets = [{**s, "noise_model": model, **({"noise_hold": hold} if model == "burst" else {})} for s in st.settings]
    return st.with_(name=f"{st.name}-{model}", settings=sets, title=f"{st.title}, {model} noise model"
                    + (f" (hold {hold:g} s)" if model == "burst" else ""))


def studies(quick: bool, trials: int | None = None) -> list[Study]:
    out = []
    for name in QUICK_LEVELS:
        st = builtin(name, trials=trials or (QUICK_TRIALS if quick else 100))
        if quick:
            keep = QUICK_LEVELS[name]
            st = st.with_(settings=[s for i, s in enumerate(st.settings) if i in keep or s["label"] in keep])
        out.append(st)
    base = {st.name: st for st in out}
    out += [variant(base[name], model, hold) for name, model, hold in NOISE_VARIANTS]
    return out


def study_names() -> tuple:
    """The names of the reproduction's studies, in its order (:func:`studies`)."""
    return tuple(QUICK_LEVELS) + tuple(f"{name}-{model}" for name, model, _ in NOISE_VARIANTS)


def study_selection(text: str, arg: str | None = "only") -> tuple:
    """The studies named by ``text``, comma-separated (``paper``: the paper's five,
    :data:`mhpsim.studies.catalog.PAPER_STUDIES`), in the reproduction's order; a one-line
    :class:`MhpsimError` naming an unknown one (and the argument ``arg``, where given)."""
    from mhpsim.studies.catalog import PAPER_STUDIES
    pre = f"{arg}: " if arg else ""
    if not isinstance(text, str) or len(text) > 2000:
        raise MhpsimError(f"{pre}expected comma-separated study names, got {str(text)[:60]!r}")
    known = study_names()
    want = set()
    for w in (x.strip() for x in text.split(",")):
        if w == "paper":
            want.update(PAPER_STUDIES)
        elif w in known:
            want.add(w)
        else:
            raise MhpsimError(f"{pre}unknown study {w[:60]!r} (known: paper, {', '.join(known)})")
    return tuple(n for n in known if n in want)


def _base_study(name: str) -> str:
    """The study a noise-model variant derives from (``actuation-noise-flip`` -> ``actuation-noise``)."""
    for b in ("actuation-noise", "sensor-noise"):
        if name.startswith(b + "-"):
            return b
    return name


# ---------------------------------------------------------------- grading
#: the clause kinds that read only the table of their own ``study`` (the others may read any table)
_TABLE_CLAUSES = (Rate, Change, Versus, Fastest, Cause)


def grade_tables(tables: dict, quick: bool = False, facts: dict | None = None) -> list[Claim]:
    """Grade every claim whose study is in ``tables`` ({study name: trial DataFrame}); the analysis
    claims too when ``facts`` (:func:`mhpsim.studies.claimbook.analysis_facts`) is given.

    Noise-model variants in ``tables`` (``actuation-noise-flip``, ...) are graded with the
    base study's claims and attached to each claim as ``claim.sensitivity[model]``."""
    t = dict(tables)
    if facts is not None:
        t["analysis"] = facts
    return [_grade_spec(spec, t, list(tables)) for spec in CLAIMS if _graded_here(spec, t, facts)]


def _graded_here(spec, t: dict, facts) -> bool:
    """Whether :func:`grade_tables` grades ``spec`` (its study's table, or the facts, are there)."""
    return facts is not None if spec.study == "analysis" else t.get(spec.study) is not None


def _grade_spec(spec, t: dict, names: list) -> Claim:
    """One claim graded on the tables ``t``, with its sensitivity to each noise-model variant among
    the study names ``names``."""
    c = grade(spec, t)
    c.sensitivity = {name[len(spec.study) + 1:]: grade(spec, relabel(t, spec.study, name))
                     for name in names if name != spec.study and _base_study(name) == spec.study}
    return c


class Grading:
    """The claims of a run graded as the tables they read arrive: :meth:`add` each study's table
    as it is done, and a claim whose clauses all read tables of named studies (:data:`_TABLE_CLAUSES`)
    is graded as soon as those tables and its study's noise-model variants among ``names`` (the
    run's studies) are in; :meth:`finish` grades the rest (the analysis claims, and those with a
    clause of its own code, which may read any table) and returns exactly what
    :func:`grade_tables` gives for the same tables added in the same order (tested).  So
    :func:`reproduce` grades most claims while its later studies run."""

    def __init__(self, names):
        self.names = list(names)
        self.tables: dict = {}
        self.early: dict = {}               # index in CLAIMS -> Claim
        self.causes: dict = {}              # the failure reruns' signatures, shared as grade_tables shares them
        # per claim: the study tables it waits for (None: the end); the analysis claims wait for the facts
        self.needs = {i: self._needs(spec) for i, spec in enumerate(CLAIMS) if spec.study != "analysis"}

    def _needs(self, spec):
        need = {spec.study} | {n for n in self.names if n != spec.study and _base_study(n) == spec.study}
        for c in spec.clauses:
            if not isinstance(c, _TABLE_CLAUSES):
                return None
            need.add(c.study)
        return need

    def add(self, name: str, df) -> None:
        self.tables[name] = df
        for i, need in self.needs.items():
            if i not in self.early and need is not None and need <= self.tables.keys():
                self.early[i] = _grade_spec(CLAIMS[i], {**self.tables, "_causes": self.causes}, list(self.tables))

    def finish(self, facts: dict | None) -> list[Claim]:
        t = {**self.tables, "_causes": self.causes}
        if facts is not None:
            t["analysis"] = facts
        return [self.early[i] if i in self.early else _grade_spec(spec, t, list(self.tables))
                for i, spec in enumerate(CLAIMS) if _graded_here(spec, t, facts)]


def _claims_json(claims) -> str:
    rows = []
    for c in claims:
        d = asdict(c)
        d["firm"] = c.firm
        d["sensitivity"] = {m: {"verdict": v.verdict, "clauses": [r.holds for r in v.clauses]}
                            for m, v in getattr(c, "sensitivity", {}).items()}
        rows.append(d)
    return json.dumps(rows, indent=1)


# ---------------------------------------------------------------- report
def reproduce(out, quick: bool = False, trials: int | None = None, workers=None, scheduler=None,
              dask_local=None, quiet=False, only=None) -> Path:
    """Run (or resume) every study of :func:`studies` into ``out/<study>/`` and write the report.
    ``only``: the names of the studies to run (:func:`study_selection`), the others neither run nor
    graded (the report grades the claims of the studies run, and the analysis claims); default all."""
    if isinstance(only, (list, tuple)):
        if not all(isinstance(x, str) for x in only):
            raise MhpsimError(f"only: expected study names, got {str(only)[:60]!r}")
        only = ",".join(only)
    if only is not None:
        only = study_selection(only)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    facts = None
    todo = studies(quick, trials)   # (before the workers fork: they begin with its robots)
    if only is not None:
        todo = [st for st in todo if st.name in only]
    if scheduler is None and dask_local is None:
        _compile_if_cold(workers, quiet)
        from mhpsim.studies.runner import worker_count, worker_pool
        if worker_count(workers) > 1:       # the analysis facts computed by a worker while the studies start
            pool = worker_pool(worker_count(workers))
            facts = pool.submit(analysis_facts, quick)
            pool.submit(_ready_to_draw)     # the other worker, idle until the first study's chunks come
    done = []
    store = TrialStore()            # trials two studies share are computed once (docs/studies.md)
    for st in todo:
        store.expect(trial_key(st, c) for c in chunks(st))
    figures = {}
    grading = Grading(st.name for st in todo)
    # the claims whose tables are all in are graded by a thread of this process, one study after
    # another, while the next study runs (not between two studies, when the workers wait)
    from concurrent.futures import ThreadPoolExecutor
    grader = ThreadPoolExecutor(1, thread_name_prefix="mhpsim-grading")
    try:
        graded = []
        for st in todo:
            df = run_study(st, out / st.name, workers=workers, scheduler=scheduler, dask_local=dask_local,
                           quiet=quiet, store=store)
            done.append((st, df))
            pool = _pool()
            if pool is not None:        # drawn by a worker while the next studies run (the same files)
                figures[st.name] = pool.submit(study_figures, df, st, out / st.name)
            graded.append(grader.submit(grading.add, st.name, df))
        for g in graded:
            g.result()                  # (an error in grading is raised here)
    finally:                            # (interrupted: the queued gradings are dropped, not waited for)
        grader.shutdown(wait=False, cancel_futures=True)
    return _write(out, done, quick, t0, figures, facts, grading)


def _ready_to_draw() -> None:
    """Import Matplotlib (Agg) and read its font list in a worker, as its first figure would (about
    half a second of CPU): :func:`reproduce` has a worker do it while it waits for the first study's
    chunks instead of before its first figure.  Draws nothing."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    from matplotlib import font_manager
    font_manager.fontManager.get_default_size()


def _pool():
    """The worker pool the studies of this process ran on (None: they ran here or on Dask)."""
    from mhpsim.studies import runner
    return next(iter(runner._POOL.values()), None)


def _compile_if_cold(workers, quiet: bool) -> None:
    """On a first run after an install or an update (a trial kernel with nothing cached), compile
    the engine once, every mode a reproduction runs in ``workers`` processes, the longest first
    (:func:`mhpsim.engine.warm.compile_all`), before the studies start: otherwise each of the
    study workers compiles the kernels it first needs, both the same ones at the same time.  The
    same machine code either way; nothing when the kernels are cached (their cache indexes read)."""
    import sys
    from mhpsim.engine import warm
    from mhpsim.studies.runner import worker_count
    n = worker_count(workers)
    if n < 2:
        return
    cold = warm.cold_kernels()
    if not cold:
        return
    if not quiet:
        print(f"mhpsim: compiling the engine once for this install ({', '.join(cold)} not cached; a few "
              f"minutes in {n} processes; `mhpsim compile` does this ahead of time)", file=sys.stderr, flush=True)
    warm.compile_all(jobs=n, modes=list(warm.REPRODUCE_MODES), quiet=True)


def regrade(out, quick: bool = False) -> Path:
    """Grade the finished studies found in ``out`` (folders written by :func:`reproduce` or
    ``mhpsim study run``) and write the report; runs no study (only the analysis checks and
    the failure reruns the cause clauses need)."""
    out = Path(out)
    if not out.is_dir():
        raise MhpsimError(f"{out} is not a directory")
    t0 = time.perf_counter()
    done = []
    for st in studies(quick):
        if (out / st.name / "manifest.json").exists():
            df = load_results(out / st.name)
            done.append((_stored_study(out / st.name, st), df))
    if not done:
        raise MhpsimError(f"{out} holds no finished study (expected folders such as {out / 'drag'})")
    return _write(out, done, quick, t0)


def _stored_study(folder: Path, fallback: Study) -> Study:
    try:
        return Study.from_dict(json.loads((folder / "manifest.json").read_text())["config"]["study"])
    except (OSError, ValueError, KeyError, TypeError):
        raise MhpsimError(f"{folder / 'manifest.json'} is missing or corrupt") from None


def study_figures(df, st: Study, out_dir: Path) -> dict:
    """Every figure of one study into out_dir: {figure name: PNG path}."""
    png, _svg = plot_study(df, st, out_dir)
    figs = {st.name: png}
    if st.name == "shapes":
        from mhpsim.studies.figures import plot_shapes
        figs["shapes-grid"] = plot_shapes(df, st, out_dir)
    if st.name == "moving-goal":
        from mhpsim.studies.figures import plot_goal_speed
        figs["moving-goal-speed"] = plot_goal_speed(df, st, out_dir)
    if st.name == "robust-noise":
        from mhpsim.studies.figures import plot_robust_noise
        figs["robust-noise-panels"] = plot_robust_noise(df, st, out_dir)
    return figs


def _write(out: Path, done, quick: bool, t0: float, figures: dict | None = None, facts=None,
           grading: Grading | None = None) -> Path:
    """Grade and write the report of the finished studies ``done`` ([(study, trials)]).
    ``figures``: {study name: future of its :func:`study_figures`} for the studies whose figures
    a worker process is drawing (:func:`reproduce` submits each as its study ends, so they are
    drawn while the later studies run and while this process grades the claims); the others are
    drawn here.  ``facts``: the future of :func:`analysis_facts` where a worker computes them
    (:func:`reproduce` submits it first, beside the studies), else they are computed here.
    ``grading``: the :class:`Grading` the tables of ``done`` were added to (most claims already
    graded), else they are graded here (:func:`grade_tables`).  The same files either way."""
    from mhpsim.fileio import atomic_output
    sections, drawn, tables = [], {}, {}
    figures = figures or {}
    for st, df in done:
        if st.name not in figures:
            drawn[st.name] = study_figures(df, st, out / st.name)
        sections.append((st, df, summary_table(df)))
        tables[st.name] = df
    facts = facts.result() if facts is not None else analysis_facts(quick)
    claims = grading.finish(facts) if grading is not None else grade_tables(tables, quick, facts)
    figs = {}
    for st, _df in done:
        figs.update(drawn[st.name] if st.name in drawn else figures[st.name].result())
    md = markdown(sections, claims, figs, quick, QUICK_TRIALS, time.perf_counter() - t0)
    for name, text in (("report.md", md), ("report.html", page(md, out)), ("claims.json", _claims_json(claims))):
        with atomic_output(out / name) as tmp:
            tmp.write_text(text)
    return out / "report.md"
