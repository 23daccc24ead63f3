"""Why trials fail: a study's failing trials rerun with a full recording and classified.

The paper explains its failures by causes ("fails through rotational overshoot",
"unable to correct the over-shoot", "the time limit").  :class:`Cause` is a claim
clause that tests such a cause on the data: it reruns a deterministic sample of the
failing trials of the selected levels on the engine with a recording of every control
step (the same trials: the rerun's outcome is checked against the table), and
classifies each trajectory by a signature (docs/studies.md "Claims"):

* ``overshoot``: the robot turned at least one full turn (360 degrees) more than its initial
  misalignment (the angle between face 1's outward normal and the direction to the goal
  at t = 0): it rotated past the target orientation and kept turning instead of settling.
  Total turning is the sum over the recorded steps of the rotation angle between
  successive orientations, 2 arccos |q_k . q_k+1|;
* ``approaching``: no overshoot, and the centre ended at least 1 cm closer to the goal
  than it started: the robot was on its way when time ran out (the time limit).

The clause's rate is the share of the sampled failures with the signature; its interval
is the Wilson interval of that count.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mhpsim.studies.claims import ClauseResult, _OPS, _firm, _pct, _pct_ci, _select, _where_text, wilson

SIGNATURES = {"overshoot": "turned at least a full turn more than their initial misalignment (rotational overshoot)",
              "approaching": "did not overshoot and ended at least 1 cm closer to the goal (the time limit)"}
FULL_TURN = 2 * np.pi


def _rotate(q, v):
    """Body vector v (3,) to world for orientations q (T, 4) (w, x, y, z)."""
    u = q[:, 1:]
    t = 2 * np.cross(u, v)
    return v + q[:, :1] * t + np.cross(u, t)


def signature(quat, pos, goal, face1_normal) -> set[str]:
    """Signatures of one trajectory: quat (T, 4), pos (T, 3), goal (T, 3) of the valid steps."""
    d0 = goal[0] - pos[0]
    n0 = _rotate(quat[:1], face1_normal)[0]
    misalign = float(np.arccos(np.clip(n0 @ d0 / np.linalg.norm(d0), -1, 1)))
    dots = np.clip(np.abs(np.einsum("ij,ij->i", quat[1:], quat[:-1])), 0, 1)
    turned = float((2 * np.arccos(dots)).sum())
    if turned - misalign >= FULL_TURN:
        return {"overshoot"}
    if np.linalg.norm(goal[-1] - pos[-1]) <= np.linalg.norm(d0) - 1.0:
        return {"approaching"}
    return set()


def _sample(rows, n):
    """Up to n rows spread evenly over the failing trials (sorted by setting, then trial)."""
    rows = rows.sort_values(["setting", "trial"], kind="stable")
    if len(rows) <= n:
        return rows
    idx = np.linspace(0, len(rows) - 1, n).round().astype(int)
    return rows.iloc[np.unique(idx)]


def rerun_signatures(study: str, rows, controller: str) -> list[set[str]]:
    """Signatures of the given failing trials (rows of ``study``'s table, one controller)."""
    import mhpsim
    from mhpsim.studies.catalog import resolve
    from mhpsim.studies.runner import builtin
    settings = builtin(study).settings
    ctl = mhpsim.controller(controller)
    out = []
    for r in rows.itertuples():
        robot, params = resolve(settings[int(r.setting)])
        ro = mhpsim.rollout(robot, ctl, params, trials=1, seed=int(r.seed), first_trial=int(r.trial), stride=1,
                            faces=False)            # the signature reads the motion only
        if bool(ro.success[0]) != bool(r.success) or bool(ro.reached[0]) != bool(r.reached):
            raise RuntimeError(f"the rerun of {study} setting {r.setting} trial {r.trial} ({controller}) "
                               "does not reproduce the table's outcome")
        v = ro.valid[0]
        normal = np.array([-1.0, 0.0, 0.0])            # face 1: outward normal -X1 (docs/model.md §1)
        out.append(signature(ro.quat[0][v], ro.pos[0][v], ro.goal[0][v], normal))
    return out


@dataclass(frozen=True)
class Cause:
    """The share of a controller's failures at the selected levels that show ``signature``, op threshold."""
    study: str
    controller: str
    where: tuple
    signature: str
    op: str = ">="
    threshold: float = 0.5
    sample: int = 12

    def text(self) -> str:
        return (f"of up to {self.sample} failing {self.controller} trials at {_where_text(self.where)} (rerun with a "
                f"recording of every step), the share that {SIGNATURES[self.signature]} {self.op} {_pct(self.threshold)}")

    def check(self, tables) -> ClauseResult:
        df = _select(tables.get(self.study), (self.controller,), self.where)
        if df is None or not len(df):
            return ClauseResult(self.text(), None, "no such trials")
        fails = df[~df["success"].to_numpy(bool)]
        if not len(fails):
            return ClauseResult(self.text(), None, "no failures to explain")
        rows = _sample(fails, self.sample)
        cache = tables.setdefault("_causes", {})
        key = (self.study, self.controller, tuple(zip(rows["setting"], rows["trial"], rows["seed"])))
        if key not in cache:
            try:
                cache[key] = rerun_signatures(self.study, rows, self.controller)
            except RuntimeError as e:
                return ClauseResult(self.text(), None, str(e))
        sigs = cache[key]
        k, n = sum(self.signature in s for s in sigs), len(sigs)
        test = lambda x: _OPS[self.op](x, self.threshold)          # noqa: E731
        ok = test(k / n)
        ci = wilson(k, n)
        kinds = {s: sum(s in x for x in sigs) for s in SIGNATURES}
        kinds["neither"] = sum(not x for x in sigs)
        return ClauseResult(self.text(), ok, f"{k}/{n} of {len(fails)} failures sampled ("
                            + ", ".join(f"{s} {v}" for s, v in kinds.items()) + ")",
                            _pct_ci(ci), n, _firm(ok, *ci, test, self.threshold), f"flips at {_pct(self.threshold)}")
