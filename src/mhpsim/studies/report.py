"""The reproduction report: the five studies, their figures, and every docs/studies.md claim
checked against the data by an explicit criterion written next to it.

``reproduce(out, quick=False)`` runs (or resumes) the five studies into
``out/<study>/`` and writes ``out/report.md`` and a self-contained ``out/report.html``
(figures inlined as base64 PNG; no network requests).
"""
from __future__ import annotations

import base64
import html
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mhpsim import __version__
from mhpsim.studies.runner import Study, builtin, run_study
from mhpsim.studies.figures import plot_study, summary_table

HOLDS, PARTLY, FAILS, MISSING = "holds", "partly", "does not hold", "not measured"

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


def _base_study(name: str) -> str:
    """The study a noise-model variant derives from (``actuation-noise-flip`` -> ``actuation-noise``)."""
    for b in ("actuation-noise", "sensor-noise"):
        if name.startswith(b + "-"):
            return b
    return name


# ---------------------------------------------------------------- claims
@dataclass
class Claim:
    study: str
    statement: str
    criterion: str
    verdict: str
    measured: str
    reason: str = ""


def _rate(summ, ctl, pred=None):
    s = summ[summ["controller"] == ctl]
    if pred is not None:
        s = s[pred(s)]
    return s


def _pct(x):
    return f"{100 * x:.0f}%"


def _fmt_rates(s, key="label"):
    return ", ".join(f"{r[key]}: {r['success']}/{r['trials']}" for _, r in s.iterrows())


def claims_drag(df, summ) -> list[Claim]:
    out = []
    per = df.groupby("setting")["drag"].first()
    summ = summ.assign(drag=summ["setting"].map(per))
    # 1
    hi = summ[summ["drag"] > 225]
    if len(hi):
        reached = int(hi["reached"].sum())
        n = int(hi["trials"].sum())
        v = HOLDS if reached == 0 else (PARTLY if reached <= 0.05 * n else FAILS)
        out.append(Claim("drag", "no controller reaches the goal for c_d > 225",
                         "reached trials over all controllers at c_d > 225: 0 holds, <= 5% partly",
                         v, f"{reached}/{n} reached at c_d = {', '.join(f'{x:.1f}' for x in sorted(set(hi['drag'])))}",
                         "" if v == HOLDS else "some trials start close to alignment and finish in time"))
    else:
        out.append(Claim("drag", "no controller reaches the goal for c_d > 225", "-", MISSING, "no setting with c_d > 225"))
    # 2: 3D-0SP about 70%, failures reach with a wrong face (all but the highest drag: c_d <= 137, k <= 27)
    s = _rate(summ, "3d-0sp", lambda s: s["drag"] <= 138)
    if len(s):
        rate = s["success"].sum() / s["trials"].sum()
        reach = s["reached"].sum() / s["trials"].sum()
        v = HOLDS if (0.6 <= rate <= 0.8 and reach >= 0.95) else (PARTLY if (0.5 <= rate <= 0.9 or reach >= 0.95) else FAILS)
        out.append(Claim("drag", "3D-0SP succeeds in about 70% of trials for all but the highest drag; its failures reach the goal with a wrong face",
                         "pooled success over c_d <= 137 (k <= 27) in [60%, 80%] and reached >= 95%: holds; one of the two (success within [50%, 90%]): partly",
                         v, f"success {_pct(rate)}, reached {_pct(reach)} (pooled over {len(s)} drag levels; per level {_pct(s['success_rate'].min())}-{_pct(s['success_rate'].max())})",
                         "" if v == HOLDS else "the rotation rate of edge-only rotation relative to the approach speed decides how often alignment completes"))
    # 3: 3D-2SP flawless in [18.5, 55.2], fails below by overshoot
    s = _rate(summ, "3d-2sp")
    if len(s):
        win = s[(s["drag"] >= 18.4) & (s["drag"] <= 55.3)]
        low = s[s["drag"] < 18.4]
        a = len(win) > 0 and bool((win["success"] == win["trials"]).all())
        low_fail = low[low["success"] < low["trials"]]
        timeouts = int((low["trials"] - low["reached"]).sum())
        fails = int((low["trials"] - low["success"]).sum())
        b = len(low_fail) > 0 and fails > 0 and timeouts >= 0.5 * fails
        v = HOLDS if a and b else (PARTLY if a or b else FAILS)
        out.append(Claim("drag", "3D-2SP is flawless for 18.5 <= c_d <= 55.2 and fails below through rotational overshoot",
                         "100% success at every level in [1.2^16, 1.2^22] = [18.49, 55.2] (the paper's 18.5 is 1.2^16 rounded), and below it some level < 100% with most failures timeouts (overshoot: the robot keeps rotating past the target and never settles): both holds, one partly",
                         v, f"in window: {_fmt_rates(win)}; below: {_fmt_rates(low)}; {timeouts} of {fails} failures below 18.5 are timeouts",
                         "" if v == HOLDS else "see the per-level rates"))
    # 4: 3D-5SP and centralized flawless except at the highest drag (k >= 28)
    for c in ("3d-5sp", "centralized"):
        s = _rate(summ, c)
        if not len(s):
            continue
        upto = s[s["drag"] <= 138]
        bad = upto[upto["success_rate"] < 0.99]
        v = HOLDS if len(bad) == 0 else (PARTLY if bool((bad["drag"] >= 90).all()) else FAILS)
        why = ""
        if len(bad):
            tmo = int((bad["trials"] - bad["reached"]).sum())
            med = summ[(summ["controller"] == c) & summ["setting"].isin(bad["setting"])]["median_time"]
            why = (f"failures at c_d = {', '.join(f'{x:.1f}' for x in bad['drag'])} are {tmo} timeouts of "
                   f"{int((bad['trials'] - bad['success']).sum())}: rotation plus translation at terminal speed "
                   f"(1/sqrt(c_d) cm/s) no longer fits in T (median time of the successes {med.max():.0f} s of 1200 s)")
        out.append(Claim("drag", f"{c.upper() if c != 'centralized' else 'the centralized controller'} is flawless except at the highest drag",
                         ">= 99% success at every level with c_d <= 137 (k <= 27): holds; failing levels all at c_d >= 90 (k >= 25): partly",
                         v, _fmt_rates(s[s["drag"] >= 60]) + " (levels with c_d >= 60; all lower levels " +
                         ("flawless" if bool((s[s['drag'] < 60]['success_rate'] >= 0.99).all()) else "see table") + ")", why))
    return out


def claims_distance(df, summ) -> list[Claim]:
    out = []
    per = df.groupby("setting")["distance"].first()
    summ = summ.assign(distance=summ["setting"].map(per))
    get = lambda c, d: summ[(summ["controller"] == c) & (np.isclose(summ["distance"], d))]
    s2, s32 = get("3d-0sp", 25.5), get("3d-0sp", 325.5)
    if len(s2) and len(s32):
        a, b = float(s32["success_rate"].iloc[0]) >= 0.9, float(s2["success_rate"].iloc[0]) <= 0.5
        v = HOLDS if a and b else (PARTLY if a or b else FAILS)
        out.append(Claim("distance", "3D-0SP is excellent at 32 and poor at 2 body lengths",
                         ">= 90% at 32 and <= 50% at 2 body lengths: both holds, one partly", v,
                         f"2: {_pct(float(s2['success_rate'].iloc[0]))}, 32: {_pct(float(s32['success_rate'].iloc[0]))}"))
    r = [get("3d-2sp", d) for d in (25.5, 85.5, 325.5)]
    if all(len(x) for x in r):
        s2, s8, s32 = (x.iloc[0] for x in r)
        a = s2["success"] < s2["trials"] and (s2["trials"] - s2["reached"]) >= 0.5 * (s2["trials"] - s2["success"])
        b = s8["success"] == s8["trials"]
        c = s32["success_rate"] <= 0.9
        parts = int(a) + int(b) + int(c)
        v = HOLDS if parts == 3 else (PARTLY if parts else FAILS)
        out.append(Claim("distance", "3D-2SP fails some trials at 2 body lengths (time limit), none at 8, many at 32 (overshoot)",
                         "at 2: < 100% with most failures timeouts; at 8: 100%; at 32: <= 90%: all three holds, some partly", v,
                         f"2: {s2['success']}/{s2['trials']} ({s2['trials'] - s2['reached']} timeouts), 8: {s8['success']}/{s8['trials']}, 32: {s32['success']}/{s32['trials']}"))
    for c in ("3d-5sp", "centralized"):
        r = [get(c, d) for d in (25.5, 85.5, 325.5)]
        if all(len(x) for x in r):
            rates = [float(x["success_rate"].iloc[0]) for x in r]
            v = HOLDS if min(rates) >= 0.99 else (PARTLY if min(rates) >= 0.9 else FAILS)
            out.append(Claim("distance", f"{c} always completes the task (2, 8 and 32 body lengths)",
                             ">= 99% at every distance: holds; >= 90%: partly", v,
                             ", ".join(f"{n}: {_pct(x)}" for n, x in zip((2, 8, 32), rates))))
    med = summ.pivot_table(index="distance", columns="controller", values="median_time")
    if "3d-0sp" in med.columns and len(med.columns) > 1:
        best = (med.idxmin(axis=1) == "3d-0sp")
        v = HOLDS if best.all() else (PARTLY if best.any() else FAILS)
        out.append(Claim("distance", "3D-0SP has the best completion times", "lowest median completion time (successful trials) at every distance: holds; at some: partly",
                         v, "; ".join(f"D={d:g}: " + ", ".join(f"{c} {t:.0f} s" for c, t in row.items() if t == t) for d, row in med.iterrows())))
    return out


def claims_resolution(df, summ) -> list[Claim]:
    out = []
    per = df.groupby("setting")["modules_per_side"].first()
    summ = summ.assign(k=summ["setting"].map(per))
    s = _rate(summ, "3d-0sp").sort_values("k")
    if len(s) >= 2:
        coarse, fine = float(s["success_rate"].iloc[0]), float(s["success_rate"].iloc[-1])
        drop = coarse - fine
        v = HOLDS if drop >= 0.2 else (PARTLY if drop >= 0.1 else FAILS)
        out.append(Claim("resolution", "3D-0SP degrades substantially as modules get smaller",
                         "success drops by >= 20 points from the coarsest to the finest robot: holds; >= 10: partly", v,
                         _fmt_rates(s, "k").replace(":", " per side:")))
    s = _rate(summ, "3d-2sp").sort_values("k")
    if len(s) >= 2:
        fine = s[s["k"] >= 64]
        rest = s[s["k"] <= 32]
        a = bool((rest["success_rate"] >= 0.9).all())
        b = len(fine) > 0 and float(fine["success_rate"].min()) <= float(rest["success_rate"].max()) - 0.1
        v = HOLDS if a and b else (PARTLY if a or b else FAILS)
        out.append(Claim("resolution", "3D-2SP is more robust but decays near 0.16 cm modules (64 per side)",
                         ">= 90% up to 32 per side and >= 10 points lower at 64: both holds, one partly" +
                         ("" if len(fine) else " (64 per side not run)"), v if len(fine) or a else FAILS,
                         _fmt_rates(s, "k").replace(":", " per side:")))
    for c, thr, what in (("3d-5sp", 0.99, "flawless over the range"), ("centralized", 0.95, "fine over the range")):
        s = _rate(summ, c).sort_values("k")
        if len(s):
            m = float(s["success_rate"].min())
            v = HOLDS if m >= thr else (PARTLY if m >= thr - 0.1 else FAILS)
            out.append(Claim("resolution", f"{c} is {what}", f">= {_pct(thr)} at every resolution: holds; within 10 points: partly",
                             v, _fmt_rates(s, "k").replace(":", " per side:")))
    return out


def claims_actuation(df, summ) -> list[Claim]:
    out = []
    per = df.groupby("setting")["actuation_noise"].first()
    summ = summ.assign(P=summ["setting"].map(per))
    ok, details = True, []
    for c in ("3d-0sp", "3d-5sp", "centralized"):
        s = _rate(summ, c)
        if not len(s):
            continue
        base = float(s[s["P"] == 0]["success_rate"].iloc[0]) if (s["P"] == 0).any() else None
        upto = s[s["P"] <= 0.4 + 1e-9]
        if base is None:
            continue
        worst = float(upto["success_rate"].min())
        ok &= worst >= base - 0.1
        details.append(f"{c}: P=0 {_pct(base)}, worst up to 0.4 {_pct(worst)}")
    if details:
        out.append(Claim("actuation-noise", "apart from 3D-2SP, performance is hardly affected up to P = 0.4",
                         "for 3D-0SP, 3D-5SP and centralized, success at every P <= 0.4 within 10 points of P = 0", HOLDS if ok else FAILS,
                         "; ".join(details)))
    hi = summ[summ["P"] >= 0.5 - 1e-9]
    if len(hi):
        reached, n = int(hi["reached"].sum()), int(hi["trials"].sum())
        v = HOLDS if reached == 0 else (PARTLY if reached <= 0.05 * n else FAILS)
        out.append(Claim("actuation-noise", "from P = 0.5 no controller reaches the goal in time",
                         "no trial reached at P >= 0.5: holds; <= 5%: partly", v, f"{reached}/{n} reached at P >= 0.5",
                         "" if v == HOLDS else
                         "in this model (docs/model.md §5) a random pump is as likely on as off and random pumps push equally in "
                         "opposite directions, so on average noise only removes a fraction P of the controlled thrust: "
                         "the terminal speed falls as sqrt(1 - P) (0.71 v_t at P = 0.5) and translation takes 1/sqrt(1 - P) "
                         "as long (1.4x at P = 0.5), which still fits in T = 1200 s. The paper's steeper decline suggests "
                         "its noise differed from this per-step, per-pump model (e.g. noise held over longer periods)"))
    return out


def claims_sensor(df, summ) -> list[Claim]:
    out = []
    per = df.groupby("setting")["sensor_noise"].first()
    summ = summ.assign(P=summ["setting"].map(per))
    low = summ[(summ["P"] > 0) & (summ["P"] <= 0.05 + 1e-9)]
    if len(low):
        rates = {c: float(low[low["controller"] == c]["success_rate"].max()) for c in ("3d-2sp", "3d-5sp")
                 if (low["controller"] == c).any()}
        v = HOLDS if rates and max(rates.values()) <= 0.5 else (PARTLY if rates and min(rates.values()) <= 0.5 else FAILS)
        out.append(Claim("sensor-noise", "3D-2SP and 3D-5SP are highly susceptible to sensor noise",
                         "success <= 50% at every 0 < P <= 0.05 for both: holds; for one: partly", v,
                         ", ".join(f"{c}: best {_pct(r)} for 0 < P <= 0.05" for c, r in rates.items())))
    s = _rate(summ, "3d-0sp")
    if len(s) and (s["P"] == 0).any():
        base = float(s[s["P"] == 0]["success_rate"].iloc[0])
        upto = s[s["P"] <= 0.85 + 1e-9]
        worst = float(upto["success_rate"].min())
        v = HOLDS if worst >= 0.8 * base else (PARTLY if worst >= 0.6 * base else FAILS)
        hi = upto[upto["P"] >= 0.5]
        tmo = int((hi["trials"] - hi["reached"]).sum())
        out.append(Claim("sensor-noise", "3D-0SP is robust to sensor noise up to P = 0.85",
                         "success at every P <= 0.85 at least 80% of its noise-free success: holds; 60%: partly", v,
                         f"P=0: {_pct(base)}; worst for P <= 0.85: {_pct(worst)} ({_fmt_rates(upto)}); "
                         f"{tmo} timeouts at P >= 0.5",
                         "" if v == HOLDS else
                         "with every goal sensor replaced by a coin flip with probability P, an occluded face pumps with "
                         "probability 1 - P/2 and a face that sees the goal with P/2, so the net thrust towards the goal is "
                         "only (1 - P) of the noise-free thrust (0.15 at P = 0.85): the robot arrives at about "
                         "sqrt(1 - P) = 0.39 of its terminal speed and most trials time out (see the timeouts)"))
    return out


def claims_analysis(quick: bool) -> list[Claim]:
    from mhpsim import controllers
    from mhpsim.analysis.graph import sensing_graph
    from mhpsim.model.robot import box
    from mhpsim.model.params import Params
    from mhpsim.analysis.states import patterns, representative_goal, wrench_at
    from mhpsim.engine.trials import run_trials

    out = []
    g = sensing_graph(controllers.get("3d-2sp"), box((10, 10, 10)), samples=40 if quick else 300)
    c = g.paper_claim
    parts = c["parts"]
    v = HOLDS if all(parts.values()) else (PARTLY if any(parts.values()) else FAILS)
    out.append(Claim("analysis", "3D-2SP: the 26 global sensing states form an acyclic graph with a unique path from every state to 'only face 1 sees the goal', at most 8 transitions long",
                     "computed graph (mhpsim analyze 3d-2sp): every part true holds, some partly", v,
                     c["verdict"], " ".join(c["where"])))
    n = 50 if quick else 500
    res = []
    for name, size in (("2d-1sp", (6, 4)), ("2d-1sp", (3, 2)), ("3d-2sp", (4, 4, 4)), ("3d-2sp", (3, 2, 5))):
        r = box(size)
        rows = run_trials(r, controllers.get(name), Params(distance=r.bounding_radius + 3, duration=4000.0, quasi_static=True),
                          trials=n, seed=0)
        res.append((name, size, sum(x["success"] for x in rows)))
    ok = all(k == n for *_, k in res)
    out.append(Claim("analysis", "under quasi-static motion 2D-1SP and 3D-2SP always succeed (Theorems 2, 3)",
                     f"{n} random quasi-static trials per robot all successful", HOLDS if ok else FAILS,
                     "; ".join(f"{nm} {'x'.join(map(str, sz))}: {k}/{n}" for nm, sz, k in res)))
    worst = 0.0
    for name in controllers.names():
        ctl = controllers.get(name)
        r = box((1, 1) if ctl.dim == 2 else (1, 1, 1))
        goals = np.stack([representative_goal(r, tuple(p) + (0,) * (3 - ctl.dim)) for p in patterns(ctl.dim)])
        w, _, _ = wrench_at(r, ctl, goals)
        worst = max(worst, float(np.abs(w[:, 3:]).max()))
    out.append(Claim("analysis", "a 1x1 (1x1x1) robot cannot rotate (Corollary 1)",
                     "zero pump torque in every sensing state for every Boolean controller", HOLDS if worst == 0 else FAILS,
                     f"largest torque {worst:g} dyn cm over {len(controllers.names())} controllers"))
    return out


def claims_moving_goal(df, summ, static=None) -> list[Claim]:
    """Our claims about moving goals (not the paper's; docs/moving-goals.md), each checked by code.

    ``static``: the distance study's results, if run, for the zero-speed identity check."""
    from mhpsim.analysis.pursuit import largest_speed
    from mhpsim.model.goal import terminal_speed
    from mhpsim.studies.catalog import DEFAULTS
    out = []
    first = df.groupby("setting").first()
    lin = first[first["goal_motion"].str.startswith("linear")]
    f_of = lin["goal_speed_vinf"].round(6).to_dict()
    summ = summ[summ["setting"].isin(f_of)].assign(f=lambda s: s["setting"].map(f_of))
    v = terminal_speed(DEFAULTS["drag"])
    gap = DEFAULTS["distance"] - DEFAULTS["size"][0] / 2 - 0.5
    bound = largest_speed(gap, v, DEFAULTS["duration"], 0.9)
    rows, curves, ok, monotone = [], [], True, True
    for c in sorted(set(summ["controller"]), key=list(summ["controller"]).index):
        s = summ[summ["controller"] == c].sort_values("f")
        good = s[s["success_rate"] >= 0.9]["f"]
        # the largest measured speed below which every measured speed succeeds in >= 90%
        f90 = None if not len(s) or s["success_rate"].iloc[0] < 0.9 else float(good.max())
        below = s[s["success_rate"] < 0.9]["f"]
        if f90 is not None and len(below):
            f90 = float(good[good < below.min()].max())
        ok &= f90 is None or f90 <= bound + 1e-9
        hi = s["ci_high"].to_numpy()
        monotone &= bool(np.all(s["ci_low"].to_numpy()[1:] <= np.minimum.accumulate(hi)[:-1] + 1e-12))
        rows.append(f"{c}: " + ("below 90% already at speed 0" if f90 is None else f"{f90:g} v_inf"))
        curves.append(f"{c}: " + ", ".join(f"{r.f:g}: {r.success}/{r.trials}" for r in s.itertuples()))
    if rows:
        out.append(Claim("moving-goal", "no reactive controller beats the pure-pursuit reference: the largest linear goal "
                         "speed at which a controller still succeeds in >= 90% of trials is at most the speed at which "
                         "an ideal pursuer at v_inf catches 90% of random-direction goals in T",
                         f"measured f90 <= {bound:.2f} v_inf for every controller (f90: the largest measured speed "
                         "up to which every speed has >= 90% success)", HOLDS if ok else FAILS,
                         "; ".join(rows) + f" (pursuit reference {bound:.2f} v_inf)"))
        out.append(Claim("moving-goal", "success does not rise with goal speed",
                         "at each speed, the 95% interval's low end is not above the high end at some slower speed",
                         HOLDS if monotone else FAILS, "; ".join(curves) + " (speed in v_inf: successes/trials)"))
    zero = lin[lin["goal_speed_vinf"] == 0]
    if static is not None and len(zero):
        ref = static[(static["distance"] == DEFAULTS["distance"]) & (static["duration"] == DEFAULTS["duration"])]
        mine = df[df["setting"].isin(zero.index)]
        keys = ["controller", "trial"]
        both = mine.merge(ref, on=keys, suffixes=("", "_s"))
        same = bool(len(both)) and all((both[k] == both[k + "_s"]).all() for k in ("success", "reached", "pump_seconds"))
        same &= bool((both["time"].fillna(-1) == both["time_s"].fillna(-1)).all()) if len(both) else False
        out.append(Claim("moving-goal", "a goal moving at speed 0 gives exactly the static task's trials",
                         "every trial of the speed-0 setting equals the distance study's 8-body-length trial "
                         "(success, reached, time, pump-seconds)", HOLDS if same else FAILS,
                         f"{len(both)} trials compared"))
    return out


def claims_shapes(df, summ) -> list[Claim]:
    """Claims about non-convex robots (docs/shapes.md), each checked by code."""
    out = []
    geo = df.groupby("setting")[["label", "dim", "convex", "orthoconvex"]].first()
    summ = summ.join(geo[["dim", "convex", "orthoconvex"]], on="setting")
    oc2 = summ[(summ["controller"] == "2d-0sp") & summ["orthoconvex"] & (summ["dim"] == 2)]
    if len(oc2):
        bad = oc2[oc2["reached"] < oc2["trials"]]
        out.append(Claim("shapes", "2D orthogonally convex robots under 2D-0SP reach the goal (MHP journal paper)",
                         "every trial on every orthogonally convex 2D shape reaches the goal (any face) within T",
                         HOLDS if not len(bad) else FAILS,
                         f"{len(oc2) - len(bad)} of {len(oc2)} shapes: all trials reached"
                         + (f"; not: {_fmt_rates(bad.assign(success=bad['reached']))}" if len(bad) else "")))
    for ctl, theorem in (("2d-1sp", "Theorem 2 (2D-1SP)"), ("3d-2sp", "Theorem 3 (3D-2SP)")):
        s = summ[(summ["controller"] == ctl) & ~summ["convex"]]
        if not len(s):
            continue
        full = s[s["success"] == s["trials"]]
        v = HOLDS if len(full) == len(s) else (PARTLY if len(full) else FAILS)
        out.append(Claim("shapes", f"the conclusion of {theorem}, every trial succeeds, extends to non-convex shapes",
                         f"{ctl} succeeds in every trial on each non-convex shape (the theorem covers convex robots "
                         "under quasi-static motion only)", v,
                         f"{len(full)} of {len(s)} non-convex shapes flawless; worst: "
                         + _fmt_rates(s.sort_values("success_rate").head(4))))
    return out


CHECKS = {"drag": claims_drag, "distance": claims_distance, "resolution": claims_resolution,
          "actuation-noise": claims_actuation, "sensor-noise": claims_sensor, "moving-goal": claims_moving_goal,
          "shapes": claims_shapes}


# ---------------------------------------------------------------- report
def reproduce(out, quick: bool = False, trials: int | None = None, workers=None, scheduler=None,
              dask_local=None, quiet=False) -> Path:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sections, claims, figs = [], [], {}
    for st in studies(quick, trials):
        df = run_study(st, out / st.name, workers=workers, scheduler=scheduler, dask_local=dask_local, quiet=quiet)
        png, _svg = plot_study(df, st, out / st.name)
        figs[st.name] = png
        summ = summary_table(df)
        if st.name == "shapes":
            from mhpsim.studies.figures import plot_shapes
            figs["shapes-grid"] = plot_shapes(df, st, out / st.name)
        if st.name == "moving-goal":
            from mhpsim.studies.figures import plot_goal_speed
            figs["moving-goal-speed"] = plot_goal_speed(df, st, out / st.name)
            dist = next((d for s_, d, _ in sections if s_.name == "distance"), None)
            claims += claims_moving_goal(df, summ, dist)
        else:
            found = CHECKS[_base_study(st.name)](df, summ)
            if st.name != _base_study(st.name):      # a noise-model variant: the same claims, labelled
                for c in found:
                    c.study = st.name
            claims += found
        sections.append((st, df, summ))
    claims += claims_analysis(quick)
    wall = time.perf_counter() - t0
    md = _markdown(out, sections, claims, figs, quick, wall)
    from mhpsim.fileio import atomic_output
    for name, text in (("report.md", md), ("report.html", _html(md, figs, out)),
                       ("claims.json", json.dumps([c.__dict__ for c in claims], indent=1))):
        with atomic_output(out / name) as tmp:
            tmp.write_text(text)
    return out / "report.md"


def _markdown(out, sections, claims, figs, quick, wall) -> str:
    L = []
    L.append("# mhpsim reproduction report")
    L.append("")
    L.append(f"mhpsim {__version__}; generated {time.strftime('%Y-%m-%d %H:%M')}; wall time {wall:.0f} s "
             f"(studies resumed from finished chunks count only the new work).")
    L.append("")
    if quick:
        L.append(f"**Quick mode**: {QUICK_TRIALS} trials per setting and controller (the paper: 100) and a subset of "
                 "the levels of each study (listed below). With so few trials a success rate's 95% Wilson interval "
                 f"is wide: for {QUICK_TRIALS} of {QUICK_TRIALS} successes it is "
                 f"[{100 * _wilson(QUICK_TRIALS, QUICK_TRIALS)[0]:.0f}%, 100%], for half of them "
                 f"[{100 * _wilson(QUICK_TRIALS // 2, QUICK_TRIALS)[0]:.0f}%, {100 * _wilson(QUICK_TRIALS // 2, QUICK_TRIALS)[1]:.0f}%]. "
                 "Verdicts from quick mode are indications, not measurements.")
        L.append("")
    L.append("## Setup")
    L.append("")
    L.append("Model: `docs/model.md` (docs/model.md §1-8). Defaults (docs/studies.md): 10x10x10 robot of 1 cm modules, c_d = 20, "
             "D = 85.5 cm, T = 1200 s, dt = 0.1 s; initial orientation uniform on SO(3); base seed 0 for every "
             "setting (trial i of every setting starts from the same orientation). Controllers: 3d-0sp, 3d-2sp "
             "(paper Eqs. 20-33), 3d-5sp (our design, docs/controllers.md), centralized (calibrated gains).")
    L.append("")
    for st, df, summ in sections:
        L.append(f"## {st.title}")
        L.append("")
        L.append(f"Levels: {', '.join(s['label'] for s in st.settings)}; controllers: {', '.join(st.controllers)}"
                 + (f" ({'; '.join(f'{k} not run: {v}' for k, v in st.skip.items())})" if st.skip else "")
                 + f"; {st.trials} trials each. Data: `{st.name}/results.parquet`.")
        L.append("")
        L.append(f"![{st.name}]({st.name}/{figs[st.name].name})")
        L.append("")
        if st.name == "shapes":
            L.append(f"![shapes]({st.name}/{figs['shapes-grid'].name})")
            L.append("")
            L.append("Each shape runs at 8 body lengths (D = 8 L + L/2 + 0.5 cm, L its largest extent) with "
                     "T = 1200 s x D / 85.5 cm; geometry per shape in docs/shapes.md and in the table's columns.")
            L.append("")
        if st.name == "moving-goal":
            L.append(f"![goal speed]({st.name}/{figs['moving-goal-speed'].name})")
            L.append("")
            L.append("Goal speeds are fractions of v_inf = 1/sqrt(c_d) (0.224 cm/s at c_d = 20); linear motion in a "
                     "random direction per trial; circles through the start goal; the course's trials succeed when "
                     "face 1 touches all five waypoints in order within 3000 s. Analysis: docs/moving-goals.md.")
            L.append("")
        L.append("| setting | " + " | ".join(st.controllers) + " |")
        L.append("| --- |" + " --- |" * len(st.controllers))
        for i, s in enumerate(st.settings):
            cells = []
            for c in st.controllers:
                r = summ[(summ["setting"] == i) & (summ["controller"] == c)]
                if len(r):
                    r = r.iloc[0]
                    mt = "" if math.isnan(r["median_time"]) else f", {r['median_time']:.0f} s"
                    cells.append(f"{r['success']}/{r['trials']}{mt}")
                else:
                    cells.append("")
            L.append(f"| {s['label']} | " + " | ".join(cells) + " |")
        L.append("")
        L.append("Cells: successful/trials, median completion time of the successful trials.")
        L.append("")
    L.append("## The claims")
    L.append("")
    counts = {v: sum(c.verdict == v for c in claims) for v in (HOLDS, PARTLY, FAILS, MISSING)}
    L.append(f"{counts[HOLDS]} hold, {counts[PARTLY]} partly, {counts[FAILS]} do not hold, {counts[MISSING]} not measured. "
             "Each verdict is computed by the criterion in its row (code: `src/mhpsim/studies/report.py`).")
    L.append("")
    L.append("| study | claim (paper) | criterion | measured | verdict |")
    L.append("| --- | --- | --- | --- | --- |")
    for c in claims:
        L.append(f"| {c.study} | {c.statement} | {c.criterion} | {c.measured} | **{c.verdict}** |")
    L.append("")
    noisy = [c for c in claims if _base_study(c.study) in ("actuation-noise", "sensor-noise")]
    if any(c.study != _base_study(c.study) for c in noisy):
        L.append("### The paper's noise claims under each noise model")
        L.append("")
        L.append("The same levels, seeds and criteria under each noise model of docs/model.md \"Noise models\" "
                 "(`replace` is the SPEC's model and the default; the others are alternatives the paper's text "
                 "does not rule out). A model reproduces a claim where the verdict is **holds**.")
        L.append("")
        models = sorted({c.study for c in noisy}, key=lambda n: (n != _base_study(n), n))
        statements = list(dict.fromkeys(c.statement for c in noisy))
        L.append("| claim | " + " | ".join(m.replace("actuation-noise", "actuation").replace("sensor-noise", "sensor")
                                          + ("-replace" if m == _base_study(m) else "") for m in models) + " |")
        L.append("| --- |" + " --- |" * len(models))
        for st_ in statements:
            cells = []
            for m in models:
                hit = [c for c in noisy if c.study == m and c.statement == st_]
                cells.append(f"{hit[0].verdict} ({hit[0].measured[:60]})" if hit else "")
            L.append(f"| {st_} | " + " | ".join(cells) + " |")
        L.append("")
    notes = [c for c in claims if c.verdict != HOLDS and c.reason]
    if notes:
        L.append("### Where a claim does not (fully) hold")
        L.append("")
        for c in notes:
            L.append(f"* **{c.statement}** — {c.verdict}. Evidence: {c.measured}. Most likely reason: {c.reason}")
        L.append("")
    return "\n".join(L) + "\n"


def _wilson(k, n):
    from mhpsim.engine.trials import wilson
    return wilson(k, n)


def _html(md: str, figs: dict, out: Path) -> str:
    """A self-contained HTML rendering of the markdown (tables, headings, lists, images inlined)."""
    body = []
    lines = md.splitlines()
    i = 0
    in_list = False
    while i < len(lines):
        line = lines[i]
        if line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            head, rest = rows[0], [r for r in rows[1:] if not all(set(c) <= set("- ") for c in r)]
            body.append("<table><thead><tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head) + "</tr></thead><tbody>"
                        + "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in rest)
                        + "</tbody></table>")
            continue
        if line.startswith("!["):
            src = line[line.index("(") + 1: line.rindex(")")]
            data = base64.b64encode((out / src).read_bytes()).decode()
            body.append(f'<p><img alt="{html.escape(src)}" src="data:image/png;base64,{data}" style="max-width:100%"></p>')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
        elif line.startswith("* "):
            if not in_list:
                body.append("<ul>")
                in_list = True
            body.append(f"<li>{_inline(line[2:])}</li>")
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
        if in_list and (i + 1 >= len(lines) or not lines[i + 1].startswith("* ")):
            body.append("</ul>")
            in_list = False
        i += 1
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:1em 0;font-size:0.85em}td,th{border:1px solid #bbb;padding:3px 6px}"
             "th{background:#eee}code{background:#f4f4f4}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>mhpsim reproduction report</title>"
            f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n")


def _inline(text: str) -> str:
    import re
    t = html.escape(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    t = re.sub(r"`(.+?)`", r"<code>\1</code>", t)
    return t
