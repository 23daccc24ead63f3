"""Every claim the report grades, as data (the clause vocabulary: :mod:`mhpsim.studies.claims`).

Each threshold is written once, here; the report's criterion text is generated from
these objects.  The paper's sentences are quoted or closely paraphrased from its
Section V (Figs. 4-8); the claims marked ``source="ours"`` are about our studies beyond
the paper (moving goals, shapes).  Choices of reading (what "about 70%" or "hardly
affected" means as a number) are ours and stated in the criterion; they were fixed
before grading and are not tuned to the data (docs/studies.md "Claims").
"""
from __future__ import annotations

import numpy as np

from mhpsim.studies.causes import Cause
from mhpsim.studies.claims import (ClaimSpec, ClauseResult, Change, Computed, Custom, Fastest, Rate, Versus,
                                   Where as W)

# -- the levels the sentences name
ALL_BUT_HIGHEST = W("drag", "<=", 138, "c_d <= 138 (k <= 27: all but the highest drag)")
HIGHEST = W("drag", ">", 138, "c_d > 138 (k >= 28: the highest drag)")
WINDOW = (W("drag", ">=", 18.4), W("drag", "<=", 55.3))       # [1.2^16, 1.2^22]; the paper rounds 1.2^16 to 18.5
BELOW_WINDOW = W("drag", "<", 18.4)
D2 = W("distance", "==", 25.5, "2 body lengths (D = 25.5 cm)")
D8 = W("distance", "==", 85.5, "8 body lengths (D = 85.5 cm)")
D32 = W("distance", "==", 325.5, "32 body lengths (D = 325.5 cm)")
COARSEST = W("modules_per_side", "==", 2)
FINE = W("modules_per_side", ">=", 32)
FINEST = W("modules_per_side", ">=", 64, "k = 64 (0.16 cm modules)")
UP_TO_32 = W("modules_per_side", "<=", 32)
A_NOISE_FREE, A_UP_TO_04, A_FROM_05 = (W("actuation_noise", "==", 0.0), W("actuation_noise", "<=", 0.4),
                                       W("actuation_noise", ">=", 0.5))
S_NOISE_FREE = W("sensor_noise", "==", 0.0)
S_LOW = (W("sensor_noise", ">", 0.0), W("sensor_noise", "<=", 0.05))
S_BELOW_085, S_AT_085 = (W("sensor_noise", ">", 0.0), W("sensor_noise", "<", 0.85)), W("sensor_noise", "==", 0.85)

#: "hardly affected": at most this many points below the noise-free success
HARDLY = -0.10
#: "robust": at least this share of the noise-free success
ROBUST = 0.8

THRUST_NORMALISATION = (
    "the thrust normalisation (docs/model.md §5) makes the terminal speed 1/sqrt(c_d) cm/s; at c_d = 225 that is "
    "0.0667 cm/s, and 0.0667 cm/s x 1200 s = 80 cm = D - L/2 - r_goal, so above c_d = 225 no trial can reach the goal "
    "by construction: the check confirms the implementation, it is not independent evidence")


def _paper() -> list[ClaimSpec]:
    out = [
        ClaimSpec("drag-none-above-225", "drag", "no controller reaches the goal for c_d > 225",
                  (Rate("drag", (), "reached", (W("drag", ">", 225),), "pooled", "<=", 0.0),),
                  follows_from=THRUST_NORMALISATION),
        ClaimSpec("drag-0sp-70", "drag", "3D-0SP succeeds in about 70% of trials for all but the highest drag; its "
                  "failures reach the goal with a wrong face",
                  (Rate("drag", ("3d-0sp",), "success", (ALL_BUT_HIGHEST,), "pooled", threshold=(0.6, 0.8)),
                   Rate("drag", ("3d-0sp",), "wrong_face", (ALL_BUT_HIGHEST,), "pooled", ">=", 0.95)),
                  reason="the rotation rate of edge-only rotation relative to the approach speed decides how often "
                         "alignment completes; every level reuses the same 100 orientations, so the pooled rate rests "
                         "on 100 independent trials"),
        ClaimSpec("drag-2sp-window", "drag", "3D-2SP is flawless for 18.5 <= c_d <= 55.2 and fails below through "
                  "rotational overshoot",
                  (Rate("drag", ("3d-2sp",), "success", WINDOW, "every", ">=", 1.0),
                   Rate("drag", ("3d-2sp",), "success", (BELOW_WINDOW,), "some", "<", 1.0),
                   Cause("drag", "3d-2sp", (BELOW_WINDOW,), "overshoot")),
                  reason="see the per-level rates and the failure signatures"),
    ]
    for c, who in (("3d-5sp", "3D-5SP"), ("centralized", "the centralized controller")):
        out.append(ClaimSpec(f"drag-{c}-flawless", "drag", f"{who} is flawless except at the highest drag",
                             (Rate("drag", (c,), "success", (ALL_BUT_HIGHEST,), "every", ">=", 0.99),
                              Rate("drag", (c,), "success", (HIGHEST,), "some", "<", 0.99)),
                             reason="at the highest drag rotation plus translation at terminal speed (1/sqrt(c_d) "
                                    "cm/s) no longer fits in T"))
    out += [
        ClaimSpec("distance-0sp", "distance", "3D-0SP is excellent at 32 and poor at 2 body lengths",
                  (Rate("distance", ("3d-0sp",), "success", (D32,), "every", ">=", 0.9),
                   Rate("distance", ("3d-0sp",), "success", (D2,), "every", "<=", 0.5))),
        ClaimSpec("distance-2sp", "distance", "3D-2SP fails some trials at 2 body lengths (time limit), none at 8, "
                  "many at 32 (over-shoot)",
                  (Rate("distance", ("3d-2sp",), "success", (D2,), "every", "<", 1.0),
                   Cause("distance", "3d-2sp", (D2,), "approaching"),
                   Rate("distance", ("3d-2sp",), "success", (D8,), "every", ">=", 1.0),
                   Rate("distance", ("3d-2sp",), "success", (D32,), "every", "<=", 0.9),
                   Cause("distance", "3d-2sp", (D32,), "overshoot"))),
    ]
    for c in ("3d-5sp", "centralized"):
        out.append(ClaimSpec(f"distance-{c}-always", "distance", f"{c} always completes the task (2, 8 and 32 body "
                             "lengths)", (Rate("distance", (c,), "success", (), "every", ">=", 0.99),)))
    out += [
        ClaimSpec("distance-0sp-fastest", "distance", "3D-0SP has the best completion times",
                  (Fastest("distance", "3d-0sp"),)),
        ClaimSpec("resolution-0sp", "resolution", "3D-0SP degrades substantially as modules get smaller",
                  (Change("resolution", "3d-0sp", (FINE,), (COARSEST,), "every", "points", "<=", -0.20),)),
        ClaimSpec("resolution-2sp", "resolution", "3D-2SP is more robust but decays near 0.16 cm modules "
                  "(64 per side)",
                  (Versus("resolution", "3d-2sp", "3d-0sp", (), "every", ">=", 0.0),
                   Rate("resolution", ("3d-2sp",), "success", (UP_TO_32,), "every", ">=", 0.9),
                   Change("resolution", "3d-2sp", (FINEST,), (UP_TO_32,), "every", "points", "<=", -0.10)),
                  reason="3D-2SP's rotation state is decided by the lines, which do not weaken with module size "
                         "in this model"),
        ClaimSpec("resolution-5sp", "resolution", "3D-5SP is flawless over the range",
                  (Rate("resolution", ("3d-5sp",), "success", (), "every", ">=", 0.99),)),
        ClaimSpec("resolution-centralized", "resolution", "the centralized controller is fine over the range",
                  (Rate("resolution", ("centralized",), "success", (), "every", ">=", 0.95),)),
        ClaimSpec("actuation-hardly", "actuation-noise", "apart from 3D-2SP, performance is hardly affected up to "
                  "P = 0.4",
                  tuple(Change("actuation-noise", c, (A_UP_TO_04,), (A_NOISE_FREE,), "every", "points", ">=", HARDLY)
                        for c in ("3d-0sp", "3d-5sp", "centralized"))
                  + (Change("actuation-noise", "3d-2sp", (A_UP_TO_04,), (A_NOISE_FREE,), "some", "points", "<",
                            HARDLY),),
                  reason="the contrast \"apart from 3D-2SP\" needs 3D-2SP to be affected up to P = 0.4; under the "
                         "replace model it is not"),
        ClaimSpec("actuation-none-from-05", "actuation-noise", "from P = 0.5 no controller reaches the goal in time",
                  (Rate("actuation-noise", (), "reached", (A_FROM_05,), "pooled", "<=", 0.0),),
                  reason="under the replace model a random pump is as likely on as off and random pumps push equally "
                         "in opposite directions, so noise only removes a fraction P of the controlled thrust: the "
                         "terminal speed falls as sqrt(1 - P) and translation still fits in T; the flip model, where "
                         "a noisy pump does the opposite of its command, reproduces the sentence "
                         "(docs/noise-models.md)"),
        ClaimSpec("sensor-susceptible", "sensor-noise", "3D-2SP and 3D-5SP are highly susceptible to sensor noise",
                  tuple(Rate("sensor-noise", (c,), "success", S_LOW, "every", "<=", 0.5) for c in ("3d-2sp", "3d-5sp"))),
        ClaimSpec("sensor-0sp-085", "sensor-noise", "3D-0SP is robust to sensor noise up to P = 0.85",
                  (Change("sensor-noise", "3d-0sp", S_BELOW_085, (S_NOISE_FREE,), "every", "ratio", ">=", ROBUST),
                   Change("sensor-noise", "3d-0sp", (S_AT_085,), (S_NOISE_FREE,), "every", "ratio", ">=", ROBUST)),
                  reason="with every goal sensor replaced by a coin flip with probability P the net thrust towards the "
                         "goal is (1 - P) of the noise-free thrust (0.15 at P = 0.85): the robot arrives at about "
                         "sqrt(1 - P) of its terminal speed and many trials time out at the highest levels"),
        ClaimSpec("analysis-2sp-graph", "analysis", "3D-2SP: the 26 global sensing states form an acyclic graph with "
                  "a unique path from every state to 'only face 1 sees the goal', at most 8 transitions long",
                  tuple(Computed(f"sensing graph of 3D-2SP on a 10x10x10 box (mhpsim analyze 3d-2sp): {p}",
                                 f"graph:{p}") for p in ("acyclic", "every path ends in the target",
                                                         "unique path from every state", "at most 8 transitions")),
                  reason="some states have two successors depending on where the goal lies within the state "
                         "(mhpsim analyze 3d-2sp lists them)"),
        ClaimSpec("analysis-quasi-static", "analysis", "under quasi-static motion 2D-1SP and 3D-2SP always succeed "
                  "(Theorems 2, 3)",
                  tuple(Computed(f"success of random quasi-static trials of {n} on a {s} box", f"qs:{n}:{s}", ">=", 1.0)
                        for n, s in QUASI_STATIC),
                  follows_from="a theorem of the paper: the check tests the implementation against it"),
        ClaimSpec("analysis-corollary-1", "analysis", "a 1x1 (1x1x1) robot cannot rotate (Corollary 1)",
                  (Computed("largest pump torque of a single-module robot over every Boolean controller and sensing "
                            "state, dyn cm,", "corollary-torque", "<=", 0.0),),
                  follows_from="a theorem of the paper (every pump force of a single module passes through its "
                               "centre): the check tests the implementation against it"),
    ]
    return out


QUASI_STATIC = (("2d-1sp", "6x4"), ("2d-1sp", "3x2"), ("3d-2sp", "4x4x4"), ("3d-2sp", "3x2x5"))


def analysis_facts(quick: bool) -> dict:
    """The facts the analysis claims read: the sensing graph, quasi-static trials, single-module torques."""
    from mhpsim import controllers
    from mhpsim.analysis.graph import sensing_graph
    from mhpsim.analysis.states import patterns, representative_goal, wrench_at
    from mhpsim.engine.trials import run_trials
    from mhpsim.model.params import Params
    from mhpsim.model.robot import box
    facts = {}
    g = sensing_graph(controllers.get("3d-2sp"), box((10, 10, 10)), samples=40 if quick else 300)
    for part, ok in g.paper_claim["parts"].items():
        facts[f"graph:{part}"] = bool(ok)
    n = 50 if quick else 500
    for name, size in QUASI_STATIC:
        r = box(tuple(int(v) for v in size.split("x")))
        rows = run_trials(r, controllers.get(name), Params(distance=r.bounding_radius + 3, duration=4000.0,
                                                           quasi_static=True), trials=n, seed=0)
        facts[f"qs:{name}:{size}"] = (sum(x["success"] for x in rows), n)
    worst = 0.0
    for name in controllers.names():
        ctl = controllers.get(name)
        r = box((1, 1) if ctl.dim == 2 else (1, 1, 1))
        goals = np.stack([representative_goal(r, tuple(p) + (0,) * (3 - ctl.dim)) for p in patterns(ctl.dim)])
        w, _, _ = wrench_at(r, ctl, goals)
        worst = max(worst, float(np.abs(w[:, 3:]).max()))
    facts["corollary-torque"] = worst
    return facts


# ---------------------------------------------------------------- ours: moving goals
F90_SHARE = 0.9       # "still succeeds": >= 90% of trials


def _linear(tables):
    df = tables.get("moving-goal")
    if df is None:
        return None, None
    first = df.groupby("setting").first()
    lin = first[first["goal_motion"].astype(str).str.startswith("linear")]
    return df[df["setting"].isin(lin.index)], lin


def _per_speed(df):
    from mhpsim.studies.figures import summary_table
    f_of = df.groupby("setting")["goal_speed_vinf"].first().round(6).to_dict()
    return summary_table(df).assign(f=lambda s: s["setting"].map(f_of))


def _pursuit_bound():
    from mhpsim.analysis.pursuit import largest_speed
    from mhpsim.model.goal import terminal_speed
    from mhpsim.studies.catalog import DEFAULTS
    gap = DEFAULTS["distance"] - DEFAULTS["size"][0] / 2 - 0.5
    return largest_speed(gap, terminal_speed(DEFAULTS["drag"]), DEFAULTS["duration"], F90_SHARE)


def _f90(s):
    """The largest measured speed up to which every measured speed has >= F90_SHARE success (None: fails at 0)."""
    s = s.sort_values("f")
    if not len(s) or s["success_rate"].iloc[0] < F90_SHARE:
        return None
    good, below = s[s["success_rate"] >= F90_SHARE]["f"], s[s["success_rate"] < F90_SHARE]["f"]
    return float(good[good < below.min()].max()) if len(below) else float(good.max())


def _beats_pursuit(tables, text):
    df, _ = _linear(tables)
    if df is None or not len(df):
        return ClauseResult(text, None, "no linear goal motion run")
    summ, bound = _per_speed(df), _pursuit_bound()
    rows, ok = [], True
    for c in dict.fromkeys(summ["controller"]):
        f90 = _f90(summ[summ["controller"] == c])
        ok &= f90 is None or f90 <= bound + 1e-9
        rows.append(f"{c}: " + ("below 90% already at speed 0" if f90 is None else f"{f90:g} v_inf"))
    return ClauseResult(text, ok, "; ".join(rows) + f" (pursuit reference {bound:.2f} v_inf)")


def _monotone(tables, text):
    df, _ = _linear(tables)
    if df is None or not len(df):
        return ClauseResult(text, None, "no linear goal motion run")
    summ, ok, curves = _per_speed(df), True, []
    for c in dict.fromkeys(summ["controller"]):
        s = summ[summ["controller"] == c].sort_values("f")
        hi = s["ci_high"].to_numpy()
        ok &= bool(np.all(s["ci_low"].to_numpy()[1:] <= np.minimum.accumulate(hi)[:-1] + 1e-12))
        curves.append(f"{c}: " + ", ".join(f"{r.f:g}: {r.success}/{r.trials}" for r in s.itertuples()))
    return ClauseResult(text, ok, "; ".join(curves) + " (speed in v_inf: successes/trials)")


def _speed_zero_is_static(tables, text):
    from mhpsim.studies.catalog import DEFAULTS
    df, lin = _linear(tables)
    static = tables.get("distance")
    if df is None or static is None:
        return ClauseResult(text, None, "the moving-goal or the distance study not run")
    zero = lin[lin["goal_speed_vinf"] == 0]
    ref = static[(static["distance"] == DEFAULTS["distance"]) & (static["duration"] == DEFAULTS["duration"])]
    both = df[df["setting"].isin(zero.index)].merge(ref, on=["controller", "trial"], suffixes=("", "_s"))
    if not len(both):
        return ClauseResult(text, None, "no trials in common")
    same = all((both[k] == both[k + "_s"]).all() for k in ("success", "reached", "pump_seconds"))
    same &= bool((both["time"].fillna(-1) == both["time_s"].fillna(-1)).all())
    return ClauseResult(text, same, f"{len(both)} trials compared")


def _ours() -> list[ClaimSpec]:
    return [
        ClaimSpec("moving-goal-pursuit", "moving-goal", "no reactive controller beats the pure-pursuit reference: the "
                  "largest linear goal speed at which a controller still succeeds in >= 90% of trials is at most the "
                  "speed at which an ideal pursuer at v_inf catches 90% of random-direction goals in T",
                  (Custom(f"measured f90 (the largest measured speed up to which every speed has >= "
                          f"{100 * F90_SHARE:.0f}% success) <= the pursuit reference's for every controller",
                          _beats_pursuit, "moving-goal"),), source="ours"),
        ClaimSpec("moving-goal-monotone", "moving-goal", "success does not rise with goal speed",
                  (Custom("at each speed, the 95% interval's low end is not above the high end at some slower speed",
                          _monotone, "moving-goal"),), source="ours"),
        ClaimSpec("moving-goal-zero-speed", "moving-goal", "a goal moving at speed 0 gives exactly the static task's "
                  "trials",
                  (Custom("every trial of the speed-0 setting equals the distance study's 8-body-length trial "
                          "(success, reached, time, pump-seconds)", _speed_zero_is_static, "moving-goal"),),
                  source="ours"),
        ClaimSpec("shapes-orthoconvex-2d", "shapes", "2D orthogonally convex robots under 2D-0SP reach the goal "
                  "(MHP journal paper)",
                  (Rate("shapes", ("2d-0sp",), "reached", (W("orthoconvex", "==", True), W("dim", "==", 2)), "every",
                        ">=", 1.0),), source="ours"),
        ClaimSpec("shapes-nonconvex-90", "shapes", "3D-nonconvex succeeds in >= 90% of trials on every 3D shape of "
                  "the benchmark (issue #13's target)",
                  (Rate("shapes", ("3d-nonconvex",), "success", (W("dim", "==", 3),), "every", ">=", 0.9),),
                  source="ours"),
        ClaimSpec("shapes-theorem-2", "shapes", "the conclusion of Theorem 2 (2D-1SP), every trial succeeds, extends "
                  "to non-convex shapes",
                  (Rate("shapes", ("2d-1sp",), "success", (W("convex", "==", False),), "every", ">=", 1.0),),
                  source="ours"),
        ClaimSpec("shapes-theorem-3", "shapes", "the conclusion of Theorem 3 (3D-2SP), every trial succeeds, extends "
                  "to non-convex shapes",
                  (Rate("shapes", ("3d-2sp",), "success", (W("convex", "==", False),), "every", ">=", 1.0),),
                  source="ours"),
    ]


def _robust() -> list[ClaimSpec]:
    """Issue #12's targets for 3D-robust on the robust-noise study (replace model; the held model is
    reported beside them)."""
    rep = W("noise_model", "==", "replace", "the replace model")
    sens = lambda lo, hi: (rep, W("sensor_noise", ">=", lo, f"sensor noise P >= {lo:g}"),     # noqa: E731
                           W("sensor_noise", "<=", hi, f"P <= {hi:g}"),
                           W("actuation_noise", "==", 0.0, "no actuation noise"))
    act = (rep, W("actuation_noise", "<=", 0.4, "actuation noise P <= 0.4"),
           W("sensor_noise", "==", 0.0, "no sensor noise"))
    return [
        ClaimSpec("robust-precise", "robust-noise", "3D-robust is precise without noise",
                  (Rate("robust-noise", ("3d-robust",), "success", sens(0.0, 0.0), "every", ">=", 0.99),),
                  source="ours"),
        ClaimSpec("robust-sensor", "robust-noise", "3D-robust succeeds in >= 95% of trials for sensor noise "
                  "P <= 0.5 and in >= 60% at P = 0.85",
                  (Rate("robust-noise", ("3d-robust",), "success", sens(0.0, 0.5), "every", ">=", 0.95),
                   Rate("robust-noise", ("3d-robust",), "success", sens(0.85, 0.85), "every", ">=", 0.6)),
                  source="ours"),
        ClaimSpec("robust-actuation", "robust-noise", "3D-robust succeeds in >= 95% of trials for actuation noise "
                  "P <= 0.4", (Rate("robust-noise", ("3d-robust",), "success", act, "every", ">=", 0.95),),
                  source="ours"),
        ClaimSpec("robust-beats-0sp", "robust-noise", "3D-robust is at least as successful as 3D-0SP at every sensor "
                  "noise level (replace model)",
                  (Versus("robust-noise", "3d-robust", "3d-0sp", sens(0.0, 1.0), "every", ">=", 0.0),),
                  source="ours"),
    ]


def _synth() -> list[ClaimSpec]:
    """Issue #15's target for the registered synthesized controller (docs/synthesis.md)."""
    return [
        ClaimSpec("synth-95", "synthesized", "a synthesized controller with at most three lines (3D-synth) succeeds "
                  "in >= 95% of trials at every setting of the paper's drag study (c_d = 1.2^1 ... 1.2^26) and "
                  "distance study", (Rate("synthesized", ("3d-synth",), "success", (), "every", ">=", 0.95),),
                  source="ours"),
    ]


CLAIMS: tuple[ClaimSpec, ...] = tuple(_paper() + _ours() + _robust() + _synth())
BY_ID = {c.id: c for c in CLAIMS}


def for_study(study: str) -> list[ClaimSpec]:
    return [c for c in CLAIMS if c.study == study]


__all__ = ["CLAIMS", "BY_ID", "for_study", "analysis_facts"]
