"""The claims the report grades, as data: one :class:`ClaimSpec` per sentence, each a list of clauses.

A clause is a small declarative object (:class:`Rate`, :class:`Change`, :class:`Versus`,
:class:`Fastest`, :class:`Computed`) holding its thresholds once; the same object
generates the clause's text (``clause.text()``) and checks it (``clause.check(tables)``),
so the criterion printed in the report is the criterion applied.  A claim's verdict
follows from its clauses only (:func:`verdict`):

* **holds**: every clause measured and true;
* **partly**: at least one clause true, at least one false or not measured;
* **does not hold**: clauses measured, none true;
* **not measured**: no clause could be measured (its study or levels were not run).

Every clause prints an interval computed from *independent* trials.  The studies use
common random numbers: trial i of every level (and every controller) starts from the
same initial orientation (base seed 0), a good design for comparisons between levels.
A rate pooled over levels therefore counts each (controller, seed, trial index) once:
its interval is the Wilson interval for ``n = independent units`` and ``k = rate × n``
(:func:`independent_interval`), not for the pooled trial count.  Differences between
two rates use Newcombe's hybrid score interval (method 10) built from the two Wilson
intervals; medians use the distribution-free order-statistic interval.  A clause is
**firm** when its whole interval lies on the side of the threshold that its point
estimate is on; otherwise the report names the threshold at which it would flip.
Thresholds at 0% or 100% are count statements ("no trial reaches", "flawless"): the
interval there says how large a true failure rate is consistent with the count.

Tables: ``{study name: trial DataFrame}`` (the runner's ``results.parquet``, one row
per trial), plus ``"analysis"`` (a dict of computed facts, :func:`analysis_facts`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

HOLDS, PARTLY, FAILS, MISSING = "holds", "partly", "does not hold", "not measured"
Z95 = 1.959963984540054

#: how a setting column is written in a clause's text
_NAMES = {"drag": "c_d", "actuation_noise": "P", "sensor_noise": "P", "distance": "D", "modules_per_side": "k",
          "orthoconvex": "orthogonally convex", "convex": "convex", "dim": "dimension"}
_UNITS = {"distance": " cm"}
_METRICS = {"success": "success", "reached": "reached (any face)",
            "wrong_face": "share of the failures that reached the goal with a wrong face",
            "timeouts": "share of the failures that timed out (never touched the goal)"}
_OPS = {">=": lambda a, b: a >= b - 1e-12, "<=": lambda a, b: a <= b + 1e-12, ">": lambda a, b: a > b + 1e-12,
        "<": lambda a, b: a < b - 1e-12, "==": lambda a, b: abs(a - b) <= 1e-9}


# ---------------------------------------------------------------- statistics
def wilson(k: float, n: float) -> tuple[float, float]:
    """95% Wilson score interval; ``k`` may be fractional (a rate times an independent count)."""
    from mhpsim.engine.trials import wilson as _w
    return _w(k, n)


def independent_units(g) -> int:
    """Independent trials in a group: distinct (controller, seed, trial index) (common random numbers)."""
    return int(len(g[["controller", "seed", "trial"]].drop_duplicates())) if len(g) else 0


def independent_interval(rate: float, n_indep: int) -> tuple[float, float]:
    return wilson(rate * n_indep, n_indep)


def newcombe(p1, ci1, p0, ci0, scale=1.0):
    """Interval of p1 - scale * p0 from the two Wilson intervals (Newcombe 1998, method 10)."""
    d = p1 - scale * p0
    lo = d - math.sqrt((p1 - ci1[0]) ** 2 + (scale * (ci0[1] - p0)) ** 2)
    hi = d + math.sqrt((ci1[1] - p1) ** 2 + (scale * (p0 - ci0[0])) ** 2)
    return lo, hi


def median_interval(x) -> tuple[float, float]:
    """Distribution-free 95% interval of a median: order statistics j, k with binomial(n, 1/2) coverage."""
    x = np.sort(np.asarray(x, float))
    n = len(x)
    if n == 0:
        return (math.nan, math.nan)
    from math import comb
    cdf = np.cumsum([comb(n, i) for i in range(n + 1)]) / 2.0 ** n
    j = int(np.searchsorted(cdf, 0.025, side="right"))          # P(B < j) <= 2.5%
    lo = x[max(j - 1, 0)]
    hi = x[min(n - j, n - 1)]
    return float(lo), float(hi)


# ---------------------------------------------------------------- selections
@dataclass(frozen=True)
class Where:
    """A condition on a setting's parameter: ``column op value`` (``name`` replaces the text)."""
    column: str
    op: str
    value: float
    name: str = ""

    def text(self) -> str:
        if self.name:
            return self.name
        if isinstance(self.value, (bool, np.bool_)):
            return ("" if self.value else "not ") + _NAMES.get(self.column, self.column)
        return f"{_NAMES.get(self.column, self.column)} {self.op} {self.value:g}{_UNITS.get(self.column, '')}"

    def mask(self, col):
        if isinstance(self.value, (bool, np.bool_)):
            return col.astype(bool) == bool(self.value)
        if isinstance(self.value, str):
            return col.astype(str) == self.value
        v = col.astype(float)
        return {"<=": v <= self.value + 1e-9, ">=": v >= self.value - 1e-9, "<": v < self.value - 1e-9,
                ">": v > self.value + 1e-9, "==": np.isclose(v, self.value)}[self.op]


def _where_text(where) -> str:
    return " and ".join(w.text() for w in where)


def _select(df, controllers=(), where=()):
    if df is None or not len(df):
        return df
    m = np.ones(len(df), bool)
    if controllers:
        m &= df["controller"].isin(controllers).to_numpy()
    for w in where:
        if w.column not in df.columns:
            return df.iloc[:0]
        m &= np.asarray(w.mask(df[w.column]), bool)
    return df[m]


def _levels(df):
    """(label, group) per setting, in setting order."""
    return [(str(g["label"].iloc[0]), g) for _, g in df.groupby("setting", sort=True)]


def _metric(g, metric):
    """(k, n) of a metric over trial rows ``g``."""
    s = g["success"].to_numpy(bool)
    r = g["reached"].to_numpy(bool)
    if metric == "success":
        return float(s.sum()), len(g)
    if metric == "reached":
        return float(r.sum()), len(g)
    fail = ~s
    if metric == "wrong_face":
        return float((r & fail).sum()), int(fail.sum())
    if metric == "timeouts":
        return float((~r & fail).sum()), int(fail.sum())
    raise KeyError(metric)


def _pct(x) -> str:
    return f"{100 * x:.0f}%" if x == x else "-"


def _pct_ci(ci) -> str:
    return f"[{100 * ci[0]:.1f}%, {100 * ci[1]:.1f}%]"


def _thr_text(op, thr) -> str:
    if isinstance(thr, tuple):
        return f"in [{_pct(thr[0])}, {_pct(thr[1])}]"
    return f"{op} {_pct(thr)}"


# ---------------------------------------------------------------- results
@dataclass
class ClauseResult:
    text: str
    holds: bool | None            # None: not measured
    measured: str
    interval: str = ""            # the 95% interval behind the decision, from independent trials
    independent: int = 0          # independent trials behind the interval
    firm: bool | None = None      # the interval lies on the point estimate's side of the threshold
    flips: str = ""               # where it would flip, when not firm


def _firm(point_ok: bool, lo: float, hi: float, test, threshold=None) -> bool | None:
    """The interval [lo, hi] gives the same answer as the point estimate at both ends
    (None for a count statement: a threshold of 0% or 100% of a rate, which no interval clears)."""
    if isinstance(threshold, (int, float)) and not isinstance(threshold, bool) and threshold in (0.0, 1.0):
        return None
    return test(lo) == point_ok and test(hi) == point_ok


# ---------------------------------------------------------------- clauses
@dataclass(frozen=True)
class Rate:
    """A rate compared with a threshold: pooled over the selected levels, at every level, or at some level.

    ``threshold`` is a number (with ``op``) or a (low, high) range."""
    study: str
    controllers: tuple = ()
    metric: str = "success"
    where: tuple = ()
    each: str = "pooled"          # pooled | every | some
    op: str = ">="
    threshold: float | tuple = 1.0

    def _test(self, x):
        if isinstance(self.threshold, tuple):
            return self.threshold[0] - 1e-12 <= x <= self.threshold[1] + 1e-12
        return _OPS[self.op](x, self.threshold)

    def text(self) -> str:
        who = " and ".join(self.controllers) if self.controllers else "all controllers"
        sel = _where_text(self.where)
        q = {"pooled": f"pooled over the levels with {sel}" if sel else "pooled over all levels",
             "every": f"at every level with {sel}" if sel else "at every level",
             "some": f"at some level with {sel}" if sel else "at some level"}[self.each]
        return f"{_METRICS[self.metric]} of {who} {q} {_thr_text(self.op, self.threshold)}"

    def check(self, tables) -> ClauseResult:
        df = _select(tables.get(self.study), self.controllers, self.where)
        if df is None or not len(df):
            return ClauseResult(self.text(), None, "no such trials")
        if self.each == "pooled":
            k, n = _metric(df, self.metric)
            if n == 0:
                return ClauseResult(self.text(), True, "no failures (nothing to count)", independent=0)
            rate = k / n
            ni = independent_units(df) if self.metric in ("success", "reached") else \
                independent_units(df[~df["success"].to_numpy(bool)])
            ci = independent_interval(rate, ni)
            ok = self._test(rate)
            nlev = df["setting"].nunique()
            return ClauseResult(self.text(), ok, f"{_pct(rate)} ({int(k)}/{n} trials over {nlev} level"
                                f"{'s' if nlev != 1 else ''})", _pct_ci(ci), ni, _firm(ok, *ci, self._test, self.threshold),
                                self._flip())
        per = []
        for label, g in _levels(df):
            for c, gc in g.groupby("controller", sort=False):
                k, n = _metric(gc, self.metric)
                per.append((f"{c} {label}" if len(self.controllers) != 1 else label, k, n))
        per = [p for p in per if p[2] > 0]
        if not per:
            return ClauseResult(self.text(), True if self.each == "every" else False, "no failures to count")
        oks = [self._test(k / n) for _, k, n in per]
        ok = all(oks) if self.each == "every" else any(oks)
        # the deciding level: for "every" the worst (a failing one if any), for "some" the best
        key = (lambda p: (p[1] / p[2]) * (1 if self.op in (">=", ">") else -1))
        if isinstance(self.threshold, tuple):
            mid = sum(self.threshold) / 2
            key = lambda p: -abs(p[1] / p[2] - mid)          # noqa: E731
        pick = min(per, key=key) if self.each == "every" else max(per, key=key)
        ci = wilson(pick[1], pick[2])
        measured = ", ".join(f"{lab}: {int(k)}/{n}" for lab, k, n in per)
        return ClauseResult(self.text(), ok, measured, f"{pick[0]}: {_pct_ci(ci)}", pick[2],
                            _firm(self._test(pick[1] / pick[2]), *ci, self._test, self.threshold), self._flip())

    def _flip(self):
        return f"flips at {_thr_text(self.op, self.threshold).split(' ', 1)[-1]}"


@dataclass(frozen=True)
class Change:
    """A controller's rate at the selected levels against a baseline level of its own.

    ``kind="points"``: rate - base compared with ``threshold`` (e.g. >= -0.10: at most 10 points below);
    ``kind="ratio"``: rate compared with ``threshold`` x base.  ``base`` selects the baseline
    levels; with several, the best one is the baseline."""
    study: str
    controller: str
    where: tuple
    base: tuple
    each: str = "every"           # every | some
    kind: str = "points"
    op: str = ">="
    threshold: float = -0.10
    metric: str = "success"

    def text(self) -> str:
        base = f"its {'best ' if len(self.base) > 1 or self.base[0].op != '==' else ''}success at {_where_text(self.base)}"
        q = "at every level" if self.each == "every" else "at some level"
        sel = f"{q} with {_where_text(self.where)}"
        if self.kind == "ratio":
            rel = f"{self.op} {_pct(self.threshold)} of {base}"
        elif self.op in (">=", ">"):
            rel = (f"at most {100 * -self.threshold:.0f} points below {base}" if self.threshold <= 0
                   else f"at least {100 * self.threshold:.0f} points above {base}")
        else:
            rel = (f"more than {100 * -self.threshold:.0f} points below {base}" if self.op == "<"
                   else f"at least {100 * -self.threshold:.0f} points below {base}")
        return f"{_METRICS[self.metric]} of {self.controller} {sel} {rel}"

    def check(self, tables) -> ClauseResult:
        df = _select(tables.get(self.study), (self.controller,))
        if df is None or not len(df):
            return ClauseResult(self.text(), None, "no such trials")
        basedf, cmp_ = _select(df, where=self.base), _select(df, where=self.where)
        cmp_ = cmp_[~cmp_["setting"].isin(set(basedf["setting"]))]     # a level is not compared with itself
        if not len(basedf) or not len(cmp_):
            return ClauseResult(self.text(), None, "baseline or compared levels not run")
        bl = [(lab, *_metric(g, self.metric)) for lab, g in _levels(basedf)]
        blab, bk, bn = max(bl, key=lambda p: p[1] / p[2])
        p0, ci0 = bk / bn, wilson(bk, bn)
        scale = self.threshold if self.kind == "ratio" else 1.0
        thr = 0.0 if self.kind == "ratio" else self.threshold
        test = lambda d: _OPS[self.op](d, thr)                    # noqa: E731
        rows = []
        for lab, g in _levels(cmp_):
            k, n = _metric(g, self.metric)
            d = k / n - scale * p0
            rows.append((lab, k, n, d, newcombe(k / n, wilson(k, n), p0, ci0, scale)))
        oks = [test(r[3]) for r in rows]
        ok = all(oks) if self.each == "every" else any(oks)
        sign = 1 if self.op in (">=", ">") else -1
        pick = (min if self.each == "every" else max)(rows, key=lambda r: sign * r[3])
        lo, hi = pick[4]
        unit = "points" if self.kind == "points" else f"points (rate - {_pct(scale)} x base)"
        measured = (f"base {blab}: {int(bk)}/{bn}; " + ", ".join(f"{lab}: {int(k)}/{n}" for lab, k, n, _, _ in rows))
        return ClauseResult(self.text(), ok, measured,
                            f"{pick[0]} minus base: [{100 * lo:+.1f}, {100 * hi:+.1f}] {unit}", pick[2],
                            _firm(test(pick[3]), lo, hi, test), f"flips at a difference of {100 * thr:+.0f} points")


@dataclass(frozen=True)
class Versus:
    """Controller ``a``'s rate against controller ``b``'s at every (or some) selected level: a - b op margin."""
    study: str
    a: str
    b: str
    where: tuple = ()
    each: str = "every"
    op: str = ">="
    margin: float = 0.0
    metric: str = "success"

    def text(self) -> str:
        q = "at every level" if self.each == "every" else "at some level"
        sel = f" with {_where_text(self.where)}" if self.where else ""
        m = f" by more than {100 * self.margin:.0f} points" if self.margin else ""
        rel = {">=": "at least", ">": "higher than", "<=": "at most", "<": "lower than"}[self.op]
        return f"{_METRICS[self.metric]} of {self.a} {rel} that of {self.b}{m} {q}{sel}"

    def check(self, tables) -> ClauseResult:
        df = _select(tables.get(self.study), (self.a, self.b), self.where)
        if df is None or not len(df):
            return ClauseResult(self.text(), None, "no such trials")
        test = lambda d: _OPS[self.op](d, self.margin)            # noqa: E731
        rows = []
        for lab, g in _levels(df):
            ga, gb = g[g["controller"] == self.a], g[g["controller"] == self.b]
            if not len(ga) or not len(gb):
                continue
            (ka, na), (kb, nb) = _metric(ga, self.metric), _metric(gb, self.metric)
            d = ka / na - kb / nb
            rows.append((lab, ka, na, kb, nb, d, newcombe(ka / na, wilson(ka, na), kb / nb, wilson(kb, nb))))
        if not rows:
            return ClauseResult(self.text(), None, "the two controllers share no level")
        oks = [test(r[5]) for r in rows]
        ok = all(oks) if self.each == "every" else any(oks)
        sign = 1 if self.op in (">=", ">") else -1
        pick = (min if self.each == "every" else max)(rows, key=lambda r: sign * r[5])
        lo, hi = pick[6]
        measured = ", ".join(f"{lab}: {int(ka)}/{na} vs {int(kb)}/{nb}" for lab, ka, na, kb, nb, _, _ in rows)
        return ClauseResult(self.text(), ok, measured, f"{pick[0]}: [{100 * lo:+.1f}, {100 * hi:+.1f}] points",
                            pick[2], _firm(test(pick[5]), lo, hi, test), f"flips at a difference of {100 * self.margin:+.0f} points")


@dataclass(frozen=True)
class Fastest:
    """``controller`` has the lowest median completion time (successful trials) at every level."""
    study: str
    controller: str
    where: tuple = ()

    def text(self) -> str:
        sel = f" with {_where_text(self.where)}" if self.where else ""
        return f"{self.controller} has the lowest median completion time of the successful trials at every level{sel}"

    def check(self, tables) -> ClauseResult:
        df = _select(tables.get(self.study), where=self.where)
        if df is None or not len(df) or not (df["controller"] == self.controller).any():
            return ClauseResult(self.text(), None, "no such trials")
        ok, firm, parts, pick = True, True, [], None
        for lab, g in _levels(df):
            med = {c: gc.loc[gc["success"].to_numpy(bool), "time"] for c, gc in g.groupby("controller", sort=False)}
            med = {c: t for c, t in med.items() if len(t)}
            if self.controller not in med:
                ok = False
                parts.append(f"{lab}: {self.controller} never succeeds")
                continue
            m = {c: float(t.median()) for c, t in med.items()}
            others = {c: v for c, v in m.items() if c != self.controller}
            if not others:
                continue
            rival = min(others, key=others.get)
            best = m[self.controller] <= others[rival]
            ok &= best
            mi, ri = median_interval(med[self.controller]), median_interval(med[rival])
            sep = mi[1] < ri[0] if best else ri[1] < mi[0]
            firm &= sep
            if pick is None or not sep:
                pick = f"{lab}: {self.controller} {_s(mi)}, {rival} {_s(ri)}"
            parts.append(f"{lab}: " + ", ".join(f"{c} {v:.0f} s" for c, v in m.items()))
        return ClauseResult(self.text(), ok, "; ".join(parts), f"median intervals {pick}" if pick else "",
                            0, firm, "the median intervals overlap" if not firm else "")


def _s(ci):
    return f"[{ci[0]:.0f}, {ci[1]:.0f}] s"


@dataclass(frozen=True)
class Computed:
    """A fact computed outside the study tables (``tables['analysis'][key]``): a boolean, or a (k, n)
    count compared with ``op threshold``, or a number compared with ``op threshold``."""
    description: str
    key: str
    op: str = "=="
    threshold: float | bool = True

    def text(self) -> str:
        if isinstance(self.threshold, bool):
            return self.description
        return f"{self.description} {self.op} {self.threshold:g}"

    def check(self, tables) -> ClauseResult:
        facts = tables.get("analysis") or {}
        if self.key not in facts:
            return ClauseResult(self.text(), None, "not computed")
        v = facts[self.key]
        if isinstance(self.threshold, bool):
            return ClauseResult(self.text(), bool(v) == self.threshold, str(bool(v)).lower())
        if isinstance(v, tuple):
            k, n = v
            ci = wilson(k, n)
            ok = _OPS[self.op](k / n, self.threshold)
            return ClauseResult(self.text(), ok, f"{k}/{n}", _pct_ci(ci), n,
                                _firm(ok, *ci, lambda x: _OPS[self.op](x, self.threshold), self.threshold),
                                f"flips at {_pct(self.threshold)}")
        return ClauseResult(self.text(), _OPS[self.op](float(v), self.threshold), f"{float(v):g}")


@dataclass(frozen=True)
class Custom:
    """A clause whose check needs its own code (the moving-goal claims); ``fn(tables) -> ClauseResult``."""
    description: str
    fn: object
    study: str = ""

    def text(self) -> str:
        return self.description

    def check(self, tables) -> ClauseResult:
        if self.study and tables.get(self.study) is None:
            return ClauseResult(self.text(), None, "study not run")
        return self.fn(tables, self.description)


# ---------------------------------------------------------------- claims
@dataclass(frozen=True)
class ClaimSpec:
    """One graded sentence: the paper's (or our) wording, its clauses, and what it rests on."""
    id: str
    study: str
    sentence: str
    clauses: tuple
    source: str = "paper"          # paper | ours
    follows_from: str = ""         # a modelling choice that makes it hold by construction
    reason: str = ""               # the most likely reason when it does not (fully) hold

    def criterion(self) -> str:
        return "; ".join(f"({i + 1}) {c.text()}" for i, c in enumerate(self.clauses))


@dataclass
class Claim:
    """A graded claim (what the report prints)."""
    id: str
    study: str
    statement: str
    criterion: str
    verdict: str
    measured: str
    reason: str = ""
    clauses: list = field(default_factory=list)
    follows_from: str = ""
    source: str = "paper"

    @property
    def firm(self) -> bool | None:
        """False if some measured clause is fragile; None if every measured clause is a count statement."""
        fs = [c.firm for c in self.clauses if c.holds is not None]
        if any(f is False for f in fs):
            return False
        return True if any(f is True for f in fs) else None

    def interval(self) -> str:
        return "; ".join(f"({i + 1}) {c.interval}" + (f" [n={c.independent}]" if c.independent else "")
                         for i, c in enumerate(self.clauses) if c.interval)


def verdict(results) -> str:
    """holds iff every clause is measured and true; partly iff some true; else does not hold / not measured."""
    states = [r.holds for r in results]
    if not states or all(s is None for s in states):
        return MISSING
    if all(s is True for s in states):
        return HOLDS
    if any(s is True for s in states):
        return PARTLY
    return FAILS


def grade(spec: ClaimSpec, tables) -> Claim:
    res = [c.check(tables) for c in spec.clauses]
    v = verdict(res)
    measured = "; ".join(f"({i + 1}) {'yes' if r.holds else 'no' if r.holds is False else 'not measured'}: "
                         f"{r.measured}" for i, r in enumerate(res))
    return Claim(spec.id, spec.study, spec.sentence, spec.criterion(), v, measured,
                 spec.reason if v != HOLDS else "", res, spec.follows_from, spec.source)


def relabel(tables, study: str, variant: str):
    """The tables with ``variant``'s data under ``study``'s name (a noise-model variant graded by the same specs)."""
    t = dict(tables)
    t[study] = tables.get(variant)
    return t
