"""Controller synthesis over the line-gated design space (issue #15; docs/synthesis.md).

**The space.**  M power lines; line j is the wired OR, over all modules, of the goal
sensors of a set of faces S_j (``b_j = d_f | d_g | ...``); a pump of face i runs, when
the lines show the pattern lam in {0,1}^M, under one of these rules:

* ``off``;
* ``all``: every module with face i outside (``~c_i``);
* ``edge k``: the modules with face i and the adjacent face k outside (``~c_i ~c_k``),
  the row along the edge between the two faces.

2D-1SP and 3D-2SP are in this space.  With ``own_goal`` the pumps also read their module's
own goal sensors (as 2D-0SP and 3D-0SP do): then each far-field *state* gets a motion, and
the modules must pump alike in states they cannot tell apart (:func:`view_conflicts`).

**Why it can be searched exactly.**  On a box robot far from the goal, all modules of a
face see the goal together, so in each global sensing state (the goal's sign pattern
against the box's slabs: 8 in 2D, 26 in 3D) the lines are fixed, so are the pumps, and
the wrench is a sum of per-rule wrenches that are polynomials in the box size with
small integer coefficients (``rule_wrench``).  A wrench is accepted only if its motion
class is the same for every box size: a pure translation along +-X_k or a pure rotation
about +-X_k (then, by the box's symmetry, the quasi-static twist is the same pure
motion), or zero.  Pure motions move the goal between states by fixed rules
(``successor``: a translation moves the goal's pattern one slab along the axis, a
rotation one step round the 8-cycle of the other two axes, far from the goal).  A
controller is valid when every state's path ends with face 1 touching the goal.

So the search is over (S_1..S_M, a motion class per line pattern), exhaustive; each
valid motion-level controller is realised by the pump rules giving its motions (the
strongest wrench, then the fewest pumps), and counted at the pump level.  Survivors are
verified by the sampled exact analysis (``mhpsim analyze``) on boxes of other shapes
and by quasi-static trials: a refuted candidate is reported as such (the far-field
rules are a model; the analysis is the check).
"""
from __future__ import annotations

import copy
import functools
import itertools
from dataclasses import dataclass, field

import numpy as np

from mhpsim.errors import MhpsimError

#: the largest number of lines the search supports per dimension
MAX_LINES = {2: 2, 3: 3}
#: box sizes (modules per side) at which "the same motion for every size" is also checked numerically
CHECK_SIZES = (2, 3, 5, 10, 17, 64)


def faces(dim: int) -> list[int]:
    return list(range(2 * dim))


def axis(face: int) -> int:
    return face // 2


def sign(face: int) -> int:
    return -1 if face % 2 == 0 else 1       # face 1 (index 0) looks along -X1


def rules(dim: int, face: int, diagonal: bool = False) -> list:
    """The pump rules of one face: None (off), 'all', or the adjacent face index k (edge k);
    with ``diagonal`` (3D) also the pairs (k, l) of adjacent faces on different axes (edges k
    and l: the two rows meeting at a corner, ``~c_i (~c_k | ~c_l)``)."""
    edges = [k for k in faces(dim) if axis(k) != axis(face)]
    pairs = [(k, l) for k, l in itertools.combinations(edges, 2) if axis(k) != axis(l)] if diagonal and dim == 3 else []
    return [None, "all"] + edges + pairs


# ------------------------------------------------------------------ wrenches as polynomials
# A polynomial in the box size: {monomial: coefficient}; a monomial is a sorted tuple of
# symbols "A1".."A3" (modules along X_j) and "B1".."B3" (A_j - 1); coefficients are
# multiplied by 2 so that they stay integers.  Thrust per pumping face: 1 (the units do
# not matter for signs), along -n.

def _mono(*syms) -> tuple:
    return tuple(sorted(syms))


def rule_wrench(dim: int, face: int, rule) -> list[dict]:
    """The wrench (F1, F2, F3, T1, T2, T3) of one face's rule as polynomials (2x)."""
    out = [dict() for _ in range(6)]
    if rule is None:
        return out
    a, s = axis(face), sign(face)
    others = [j for j in range(dim) if j != a]
    if rule == "all":
        # every module of the face: area = product of the other sizes; torque 0 by symmetry
        out[a][_mono(*(f"A{j + 1}" for j in others))] = -2 * s
        return out
    if isinstance(rule, tuple):
        # two rows meeting at a corner: row k (length A_c) + row l (length A_b) - the corner module, so
        # the force is -s (A_c + B_b) and each row's torque loses the corner's: B_b B_c about c and b
        k, l = rule
        b, c = axis(k), axis(l)
        out[a][_mono(f"A{c + 1}")] = -2 * s
        out[a][_mono(f"B{b + 1}")] = -2 * s
        for kk, bb, cc in ((k, b, c), (l, c, b)):
            eps = 1 if (bb, a) in ((0, 1), (1, 2), (2, 0)) else -1
            mono = _mono(f"B{bb + 1}", f"B{cc + 1}")
            out[3 + cc][mono] = out[3 + cc].get(mono, 0) - s * sign(kk) * eps
        return out
    k = rule
    b, sk = axis(k), sign(k)
    t = [j for j in range(dim) if j not in (a, b)]
    length = _mono(*(f"A{j + 1}" for j in t))                      # the row's length (1 in 2D)
    out[a][length] = -2 * s
    # lever arm: s*A_a/2 e_a (parallel to the thrust: no torque) + sk*(A_b - 1)/2 e_b (+ symmetric along t)
    # torque = r x F = (sk (A_b-1)/2 e_b) x (-s e_a) * length = -s sk (A_b-1)/2 (e_b x e_a) length
    cross_axis = 3 - a - b
    eps = 1 if (b, a) in ((0, 1), (1, 2), (2, 0)) else -1           # e_b x e_a = eps e_cross
    mono = _mono(f"B{b + 1}", *length)
    out[3 + cross_axis][mono] = out[3 + cross_axis].get(mono, 0) - s * sk * eps   # (2x) (A_b-1)/2 -> (A_b-1)
    return out


def _add(p: dict, q: dict) -> dict:
    r = dict(p)
    for m, c in q.items():
        r[m] = r.get(m, 0) + c
        if r[m] == 0:
            del r[m]
    return r


def _sign_of(p: dict):
    """+1 or -1 if the polynomial has that sign for every box size (sizes >= 2), 0 if it is
    identically zero, None if its sign depends on the size."""
    if not p:
        return 0
    signs = {np.sign(c) for c in p.values()}
    return int(signs.pop()) if len(signs) == 1 else None


def motion_of(dim: int, wrench: list[dict], diagonal: bool = False):
    """The motion class of a wrench for every box size: ('idle',), ('translate', axis, sign),
    ('rotate', axis, sign), or None (mixed, off-axis or size-dependent).  With ``diagonal``
    (3D) also ('rotate2', k1, s1, k2, s2), k1 < k2: no force and a torque with exactly two
    components, each of one sign for every size (their ratio may depend on the size)."""
    fs = [_sign_of(wrench[j]) for j in range(3)]
    ts = [_sign_of(wrench[3 + j]) for j in range(3)]
    if None in fs or None in ts:
        return None
    return _motion_from_signs(dim, fs, ts, diagonal)


def _motion_from_signs(dim: int, fs, ts, diagonal: bool):
    """The motion class of a wrench whose force and torque components have the signs fs, ts
    (each -1, 0 or +1), or None."""
    nf = [j for j in range(3) if fs[j]]
    nt = [j for j in range(3) if ts[j]]
    if not nf and not nt:
        return ("idle",)
    if len(nf) == 1 and not nt:
        return ("translate", nf[0], int(fs[nf[0]]))
    if len(nt) == 1 and not nf:
        if dim == 2 and nt[0] != 2:
            return None
        return ("rotate", nt[0], int(ts[nt[0]]))
    if diagonal and dim == 3 and len(nt) == 2 and not nf:
        return ("rotate2", nt[0], int(ts[nt[0]]), nt[1], int(ts[nt[1]]))
    return None


def evaluate(poly: dict, size) -> float:
    """The polynomial's value (not doubled) at a box size."""
    v = 0.0
    for m, c in poly.items():
        term = c / 2.0
        for sym in m:
            j = int(sym[1]) - 1
            term *= size[j] if sym[0] == "A" else size[j] - 1
        v += term
    return v


@dataclass
class Realisation:
    """The pump rules (one per face) giving a motion, the strongest found and its count."""
    rules: tuple
    strength: float          # |force| or |torque| on the 10^dim box (thrust 1 per face)
    pumps: int               # pumping faces on the 10^dim box
    count: int = 1           # how many rule assignments give this motion
    ties: list = field(default_factory=list)   # every assignment as strong with as few pumps (``rules`` first)


def realisations(dim: int, diagonal: bool = False) -> dict:
    """motion class -> Realisation: every assignment of a rule to each face, classified
    (:func:`_realisations`; this returns a copy, the searches share one computed table)."""
    if isinstance(dim, bool) or dim not in (2, 3):
        raise MhpsimError(f"dim must be 2 or 3, got {dim!r}")
    return copy.deepcopy(_realisations(int(dim), bool(diagonal)))


@functools.lru_cache(maxsize=None)
def _realisations(dim: int, diagonal: bool) -> dict:
    """motion class -> Realisation: every assignment of a rule to each face, classified
    (with ``diagonal``, the two-row rules and the two-axis rotations too; a two-axis turn's
    strength is the smaller of its two torque components on the 10^3 box, so the most
    balanced strong turn is chosen).  The strongest realisation, then the fewest pumps, then
    the first in the order of ``itertools.product`` over the faces' rules.  Vectorised: the
    wrench polynomials as integer coefficient arrays over their monomials."""
    per_face = [rules(dim, f, diagonal) for f in faces(dim)]
    polys = [[rule_wrench(dim, f, r) for r in per_face[f]] for f in faces(dim)]
    monos = sorted({m for fl in polys for w in fl for comp in w for m in comp})
    ref = (10,) * dim + (1,) * (3 - dim)
    value = np.array([evaluate({m: 2}, ref) for m in monos])        # each monomial's value at the reference size
    coef = [np.array([[[w[j].get(m, 0) for m in monos] for j in range(6)] for w in fl], np.int64) for fl in polys]
    pumps_of = [np.array([_row_count(dim, f, r, ref) for r in per_face[f]]) for f in faces(dim)]
    shape = tuple(len(r) for r in per_face)
    n = int(np.prod(shape))
    out: dict = {}
    chunk = 1 << 16
    for lo in range(0, n, chunk):
        idx = np.arange(lo, min(n, lo + chunk))
        choice = np.stack(np.unravel_index(idx, shape), axis=1)               # (N, faces), product order
        C = sum(coef[f][choice[:, f]] for f in range(len(shape)))               # (N, 6, monomials)
        pos, neg = (C > 0).any(-1), (C < 0).any(-1)
        sg = pos.astype(np.int64) - neg.astype(np.int64)                        # (N, 6): sign where one sign
        ok = ~(pos & neg).any(1)
        vec = (C * value).sum(-1) / 2.0                                         # (N, 6) at the reference size
        pumps = sum(pumps_of[f][choice[:, f]] for f in range(len(shape)))
        for i in np.nonzero(ok)[0]:
            m = _motion_from_signs(dim, sg[i, :3].tolist(), sg[i, 3:].tolist(), diagonal)
            if m is None:
                continue
            v = vec[i]
            strength = float(np.abs(v).max()) if m[0] != "rotate2" else float(min(abs(v[3 + m[1]]), abs(v[3 + m[3]])))
            p = int(pumps[i])
            best = out.get(m)
            rs = tuple(per_face[f][c] for f, c in enumerate(choice[i]))
            if best is None:
                out[m] = Realisation(rs, strength, p, 1, [rs])
            else:
                best.count += 1
                if (strength, -p) > (best.strength, -best.pumps):
                    best.rules, best.strength, best.pumps, best.ties = rs, strength, p, [rs]
                elif (strength, -p) == (best.strength, -best.pumps):
                    best.ties.append(rs)
    return out


def _row_count(dim, face, rule, size) -> int:
    if rule is None:
        return 0
    a = axis(face)
    if rule == "all":
        return int(np.prod([size[j] for j in range(dim) if j != a]))
    if isinstance(rule, tuple):
        return _row_count(dim, face, rule[0], size) + _row_count(dim, face, rule[1], size) - 1
    b = axis(rule)
    return int(np.prod([size[j] for j in range(dim) if j not in (a, b)]))


# ------------------------------------------------------------------ states and transitions
GOAL, WRONG, STUCK = "goal", "wrong-face", "stuck"


def states(dim: int) -> list[tuple]:
    return [p for p in itertools.product((-1, 0, 1), repeat=dim) if any(p)]


def seeing(p) -> set:
    """Faces (indices) that see the goal in state p."""
    return {2 * j + (0 if s < 0 else 1) for j, s in enumerate(p) if s}


_CYCLE = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]      # counter-clockwise


def successor(dim: int, p: tuple, motion):
    """The next state (or GOAL/WRONG/STUCK) of the goal in state p under a pure motion, far
    from the robot (docs/synthesis.md)."""
    if motion[0] == "idle":
        return STUCK
    if motion[0] == "translate":
        _, a, s = motion                   # the robot moves along s e_a; the goal, relative to it, along -s e_a
        if p[a] == s:
            if all(p[j] == 0 for j in range(dim) if j != a):
                face = 2 * a + (0 if s < 0 else 1)
                return GOAL if face == 0 else WRONG
            q = list(p); q[a] = 0
            return tuple(q)
        if p[a] == 0:
            q = list(p); q[a] = -s
            return tuple(q)
        return STUCK                       # the goal recedes
    _, k, s = motion                       # the robot turns by s about e_k; the goal, relative to it, by -s
    u, v = (k + 1) % 3, (k + 2) % 3
    if dim == 2:
        u, v = 0, 1
    if p[u] == 0 and p[v] == 0:
        return STUCK                       # on the axis: it spins
    i = _CYCLE.index((p[u], p[v]))
    j = (i - s) % 8                        # -s: counter-clockwise when the robot turns clockwise
    q = list(p); q[u], q[v] = _CYCLE[j]
    return tuple(q)


def _turn_signs(om, p, j):
    """The possible signs of component j of the goal's apparent velocity -om x g, g in state p
    (om a sign vector, magnitudes unknown): a set of -1, 0, +1."""
    a, b = (j + 1) % 3, (j + 2) % 3
    terms = {t for t in (-om[a] * p[b], om[b] * p[a]) if t}
    return terms or {0}


def successors(dim: int, p: tuple, motion) -> set:
    """Every next state (or GOAL/WRONG/STUCK) the goal in state p can reach under a motion, far
    from the robot: {:func:`successor`} for the pure motions; for a two-axis rotation
    ('rotate2', docs/synthesis.md "Diagonal turns") the goal turns by -w about an axis w whose
    two components have known signs and an unknown ratio.  Then a goal in a band (p_j = 0)
    whose velocity component j is not zero leaves it at once (to either side where that sign is
    unknown), one band at a time in any order; else the next event is the goal entering the
    band of any component moving towards zero (which one first depends on the ratio); a goal
    that can lie on the axis (p's signs those of +-w) can spin there: STUCK."""
    if motion[0] != "rotate2":
        return {successor(dim, p, motion)}
    _, k1, s1, k2, s2 = motion
    om = [0, 0, 0]
    om[k1], om[k2] = s1, s2
    if any(tuple(p) == tuple(sg * x for x in om) for sg in (1, -1)):
        return {STUCK}
    out = set()
    for j in range(3):
        if p[j] == 0:
            for sg in _turn_signs(om, p, j) - {0}:
                q = list(p); q[j] = sg
                out.add(tuple(q))
    if out:
        return out
    for j in range(3):
        if p[j] and -p[j] in _turn_signs(om, p, j):
            q = list(p); q[j] = 0
            out.add(tuple(q))
    return out or {STUCK}


def check(dim: int, motions: dict, lam_of: dict):
    """(valid, longest path) of a motion-level controller: ``motions`` maps a line pattern to
    a motion, ``lam_of`` a state to its line pattern.  Valid: from every state every path of
    :func:`successors` ends with face 1 touching the goal (no cycle, no failure)."""
    sts = states(dim)
    nxt = {p: successors(dim, p, motions[lam_of[p]]) for p in sts}
    depth: dict = {}

    def walk(p, path):
        if p in depth:
            return depth[p]
        if p in path:
            return None                        # a cycle
        path.add(p)
        best = 0
        for q in nxt[p]:
            if not isinstance(q, tuple):
                if q != GOAL:
                    return None
                n = 1
            else:
                n = walk(q, path)
                if n is None:
                    return None
                n += 1
            best = max(best, n)
        path.discard(p)
        depth[p] = best
        return best

    longest = 0
    for p in sts:
        n = walk(p, set())
        if n is None:
            return False, None
        longest = max(longest, n)
    return True, longest


# ------------------------------------------------------------------ the search
@dataclass
class Candidate:
    dim: int
    lines: tuple                 # S_j: tuples of face indices
    motions: dict                # line pattern (tuple of 0/1) -> motion
    pump_rules: dict             # line pattern -> rules per face
    longest_path: int
    pump_level_count: int        # pump-rule assignments with these motions
    name: str = ""
    verified: dict = field(default_factory=dict)
    n_variants: int = 1          # controllers (ordered lines) in its symmetry class, where known
    diagonal: bool = False       # found in the space with two-row rules and two-axis turns
    #: pumps read their module's own goal sensors too (docs/synthesis.md "Own goal sensors"); then
    #: ``motions`` and ``pump_rules`` map a far-field *state* (not a line pattern) to its motion and rules
    own_goal: bool = False

    def to_ctl(self, name: str, title: str = "") -> str:
        """The controller in the .ctl language."""
        if self.own_goal:
            head = [f"# synthesized by mhpsim synthesize --own-goal (docs/synthesis.md): lines {self._lines_text()}",
                    "# motions: " + "; ".join(f"{state_text(p)} -> {_motion_text(m)}"
                                             for p, m in sorted(self.motions.items()))]
            return own_goal_ctl(self.dim, self.lines, self.pump_rules, name,
                                title or f"synthesized, {len(self.lines)} lines, pumps read own goal sensors", head)
        head = [f"# synthesized by mhpsim synthesize (docs/synthesis.md): lines {self._lines_text()}",
                "# motions: " + "; ".join(f"{''.join(map(str, lam)) or '-'} -> {_motion_text(m)}"
                                         for lam, m in sorted(self.motions.items()))]
        return line_gated_ctl(self.dim, self.lines, self.pump_rules, name,
                              title or f"synthesized, {len(self.lines)} lines", head)

    def motions_record(self) -> dict:
        """The motions as text for a record: line pattern (or, with ``own_goal``, state) -> motion."""
        if self.own_goal:
            return {state_text(p): _motion_text(m) for p, m in sorted(self.motions.items())}
        return {"".join(map(str, lam)) or "-": _motion_text(m) for lam, m in sorted(self.motions.items())}

    def _lines_text(self) -> str:
        return ", ".join("{" + ",".join(str(f + 1) for f in S) + "}" for S in self.lines) or "none"


def line_gated_ctl(dim: int, lines, pump_rules: dict, name: str, title: str, comments=()) -> str:
    """A line-gated controller as .ctl text: ``lines`` the face sets S_j (0-based), and
    ``pump_rules`` a line pattern -> one rule per face (None, "all" or an adjacent face)."""
    out = _ctl_head(dim, lines, name, title, comments)
    for f in range(2 * dim):
        terms = []
        for lam, rs in sorted(pump_rules.items()):
            r = rs[f]
            if r is None:
                continue
            lit = [("" if bit else "~") + f"b{j + 1}" for j, bit in enumerate(lam)]
            lit.append(f"~c{f + 1}")
            for k in (r if isinstance(r, tuple) else (() if r == "all" else (r,))) or (None,):
                terms.append(" ".join(lit + ([] if k is None else [f"~c{k + 1}"])))
        out.append(f"p{f + 1} = " + (" | ".join(terms) if terms else f"c{f + 1} ~c{f + 1}"))
    return "\n".join(out) + "\n"


def _ctl_head(dim: int, lines, name: str, title: str, comments) -> list:
    """The lines of a synthesized controller's .ctl text before its pumps: comments, header, lines."""
    out = list(comments) + [f"name: {name}", f"dim: {dim}", f"title: {title}", ""]
    out += [f"b{j + 1} = " + " | ".join(f"d{f + 1}" for f in S) for j, S in enumerate(lines)]
    return out + [""]


def state_text(p) -> str:
    """A far-field state as text, one character per axis: "-00" is the target (face 1 sees the goal)."""
    return "".join("-0+"[x + 1] for x in p)


def _rows_of(rule) -> tuple:
    """The edge rows (adjacent face indices) a rule pumps: () for off and all."""
    if rule is None or rule == "all":
        return ()
    return rule if isinstance(rule, tuple) else (rule,)


def own_goal_ctl(dim: int, lines, state_rules: dict, name: str, title: str, comments=()) -> str:
    """A controller whose pumps read the lines and their module's own goal sensors, as .ctl text:
    ``lines`` the face sets S_j (0-based), ``state_rules`` a far-field state -> one rule per face.

    In state p a module on face i knows the line pattern and d_i (every module of face i sees the
    goal, or none does), and a module on the row along face k also d_k; so face i's rule "all"
    becomes the term ``lines d_i ~c_i`` and each row k it pumps ``lines d_i d_k ~c_i ~c_k``, with
    each literal as it reads in p.  The search makes states a module cannot tell apart agree
    (:func:`sat_search`), so these terms give every state its rules.  Terms that differ only
    in one literal's sign are merged (x A | ~x A = A: the same function, fewer terms)."""
    out = _ctl_head(dim, lines, name, title, comments)
    for f in range(2 * dim):
        terms = set()
        for p, rs in state_rules.items():
            see = seeing(p)
            lam = [int(bool(see & set(S))) for S in lines]
            lit = [(f"b{j + 1}", bit) for j, bit in enumerate(lam)] + [(f"d{f + 1}", f in see)]
            if rs[f] == "all":
                terms.add(frozenset(lit + [(f"c{f + 1}", False)]))
            for k in _rows_of(rs[f]):
                terms.add(frozenset(lit + [(f"d{k + 1}", k in see), (f"c{f + 1}", False), (f"c{k + 1}", False)]))
        text = sorted(" ".join(("" if v else "~") + n for n, v in sorted(t, key=_literal_order))
                      for t in _merge_terms(terms))
        out.append(f"p{f + 1} = " + (" | ".join(text) if text else f"c{f + 1} ~c{f + 1}"))
    return "\n".join(out) + "\n"


def _literal_order(lit):
    name, _ = lit
    return ("bdc".index(name[0]), int(name[1:]))


def _merge_terms(terms: set) -> set:
    """Products of literals (frozensets of (name, value)) with every pair that differs only in
    one literal's value replaced by their common part, until none is left: the same OR."""
    terms = set(terms)
    while True:
        merged = None
        for a in sorted(terms, key=sorted):
            for n, v in sorted(a):
                b = (a - {(n, v)}) | {(n, not v)}
                if b in terms:
                    merged = (a, b, a - {(n, v)})
                    break
            if merged:
                break
        if merged is None:
            return terms
        a, b, common = merged
        terms -= {a, b}
        terms.add(common)


def _motion_text(m) -> str:
    if m[0] == "idle":
        return "idle"
    if m[0] == "rotate2":
        return f"rotate {'+' if m[2] > 0 else '-'}X{m[1] + 1} {'+' if m[4] > 0 else '-'}X{m[3] + 1}"
    return f"{m[0]} {'+' if m[2] > 0 else '-'}X{m[1] + 1}"


def search(dim: int, n_lines: int, progress=None) -> tuple[list[Candidate], dict]:
    """Every valid motion-level controller with exactly ``n_lines`` non-constant lines, up
    to relabelling the lines (line sets are unordered); returns (candidates, counts).

    Exhaustive and vectorised: for each choice of line sets, every assignment of a motion
    class to each line pattern that occurs is checked at once (successor tables, pointer
    jumping to the goal)."""
    if dim not in (2, 3):
        raise MhpsimError(f"--dim must be 2 or 3, got {dim!r}")
    if isinstance(n_lines, bool) or not isinstance(n_lines, (int, np.integer)) or not 0 <= n_lines <= MAX_LINES[dim]:
        raise MhpsimError(f"--lines must be 0..{MAX_LINES[dim]} in {dim}D, got {n_lines!r}")
    real = _realisations(dim, False)
    motions = sorted(real, key=str)
    sts = states(dim)
    ns, nm = len(sts), len(motions)
    GOAL_I, FAIL_I = ns, ns + 1
    table = np.empty((ns + 2, nm), np.int64)             # successor index of (state, motion)
    for i, p in enumerate(sts):
        for j, m in enumerate(motions):
            q = successor(dim, p, m)
            table[i, j] = sts.index(q) if isinstance(q, tuple) else (GOAL_I if q == GOAL else FAIL_I)
    table[GOAL_I], table[FAIL_I] = GOAL_I, FAIL_I
    want = motions.index(("translate", 0, -1))
    nf = 2 * dim
    subsets = [S for r in range(1, nf) for S in itertools.combinations(range(nf), r)]   # non-constant lines
    line_sets = list(itertools.combinations(subsets, n_lines))
    out = []
    counts = {"line_sets": len(line_sets), "motion_level": 0, "valid_motion_level": 0, "valid_pump_level": 0}
    target = sts.index((-1,) + (0,) * (dim - 1))
    for li, S in enumerate(line_sets):
        if progress and li % 64 == 0:
            progress(li, len(line_sets))
        lam = [tuple(int(bool(seeing(p) & set(x))) for x in S) for p in sts]
        lams = sorted(set(lam))
        lam_i = np.array([lams.index(x) for x in lam])
        free = [k for k in range(len(lams)) if k != lam_i[target]]
        combos = (np.array(list(itertools.product(range(nm), repeat=len(free))), np.int64) if free
                  else np.zeros((1, 0), np.int64))
        choice = np.full((len(combos), len(lams)), want, np.int64)
        choice[:, free] = combos
        counts["motion_level"] += len(combos)
        nxt = np.empty((len(combos), ns + 2), np.int64)
        nxt[:, :ns] = table[np.arange(ns)[None, :], choice[:, lam_i]]
        nxt[:, GOAL_I], nxt[:, FAIL_I] = GOAL_I, FAIL_I
        # pointer jumping: after 2^5 = 32 >= 26 steps every state is at its end
        pos = np.broadcast_to(np.arange(ns), (len(combos), ns)).copy()
        steps = np.zeros((len(combos), ns), np.int64)
        for _ in range(ns + 1):
            moving = pos < ns
            steps += moving
            pos = np.take_along_axis(nxt, pos, axis=1)
        ok = np.all(pos == GOAL_I, axis=1)
        for c in np.nonzero(ok)[0]:
            ms = {lams[k]: motions[choice[c, k]] for k in range(len(lams))}
            n_pump = int(np.prod([real[m].count for m in ms.values()]))
            counts["valid_motion_level"] += 1
            counts["valid_pump_level"] += n_pump
            out.append(Candidate(dim, tuple(S), ms, {lk: real[m].rules for lk, m in ms.items()},
                                 int(steps[c].max()), n_pump))
    return out, counts


# ------------------------------------------------------------------ symmetry
def symmetries(dim: int) -> list[tuple]:
    """The cube's symmetries that keep face 1 (-X1): signed permutations of X2 (and X3),
    as (perm, flips) with axis j going to perm[j] and sign flips[j]."""
    out = []
    rest = list(range(1, dim))
    for perm_rest in itertools.permutations(rest):
        for flips_rest in itertools.product((1, -1), repeat=dim - 1):
            perm = (0,) + tuple(perm_rest)
            flips = (1,) + tuple(flips_rest)
            out.append((perm, flips))
    return out


@functools.lru_cache(maxsize=None)
def _map_face(f, perm, flips):
    a, s = axis(f), sign(f)
    b, t = perm[a], s * flips[a]
    return 2 * b + (0 if t < 0 else 1)


def _signed_permutation_det(perm, flips) -> int:
    """The determinant of the signed permutation matrix P[perm[j], j] = flips[j]: the
    permutation's parity (its number of inversions) times the product of the signs."""
    inversions = sum(perm[i] > perm[j] for i in range(len(perm)) for j in range(i + 1, len(perm)))
    return (-1) ** inversions * int(np.prod(flips))


@functools.lru_cache(maxsize=None)
def _map_motion(m, perm, flips, dim):
    if m[0] == "idle":
        return m
    if m[0] == "translate":
        return ("translate", perm[m[1]], m[2] * flips[m[1]])
    full_perm = list(perm) + [2] * (3 - dim)
    full_flips = list(flips) + [1] * (3 - dim)
    det = _signed_permutation_det(full_perm, full_flips)   # a rotation axis is a pseudovector
    if m[0] == "rotate2":
        (a, sa), (b, sb) = sorted(((full_perm[m[1]], m[2] * full_flips[m[1]] * det),
                                   (full_perm[m[3]], m[4] * full_flips[m[3]] * det)))
        return ("rotate2", a, sa, b, sb)
    k = m[1]
    return ("rotate", full_perm[k], m[2] * full_flips[k] * det)


def _map_state(p, perm, flips) -> tuple:
    q = [0] * len(p)
    for j, x in enumerate(p):
        q[perm[j]] = x * flips[j]
    return tuple(q)


def _map_rule(r, perm, flips):
    if r is None or r == "all":
        return r
    if isinstance(r, tuple):
        return tuple(sorted(_map_face(k, perm, flips) for k in r))
    return _map_face(r, perm, flips)


def image(c: Candidate, perm, flips) -> Candidate:
    """An own-goal candidate's image under a symmetry keeping face 1 (lines in the same order)."""
    rules = {}
    for p, rs in c.pump_rules.items():
        mapped = [None] * len(rs)
        for f, r in enumerate(rs):
            mapped[_map_face(f, perm, flips)] = _map_rule(r, perm, flips)
        rules[_map_state(p, perm, flips)] = tuple(mapped)
    return Candidate(c.dim, tuple(tuple(sorted(_map_face(f, perm, flips) for f in S)) for S in c.lines),
                     {_map_state(p, perm, flips): _map_motion(m, perm, flips, c.dim) for p, m in c.motions.items()},
                     rules, c.longest_path, c.pump_level_count, diagonal=c.diagonal, own_goal=True)


def variants(c: Candidate) -> set:
    """The distinct controllers equivalent to ``c`` (its symmetry images, lines relabelled),
    each as (lines, motions) with ordered lines and ``motions`` a sorted tuple of
    (line pattern, motion) over the patterns that occur (with ``own_goal``: of (state,
    motion) over the states); ``c`` itself is one of them."""
    out = set()
    M = len(c.lines)
    for perm, flips in symmetries(c.dim):
        lines = [tuple(sorted(_map_face(f, perm, flips) for f in S)) for S in c.lines]
        if c.own_goal:
            ms = tuple(sorted(image(c, perm, flips).motions.items()))
            out.update((tuple(lines[o] for o in order), ms) for order in itertools.permutations(range(M)))
            continue
        for order in itertools.permutations(range(M)):
            L = [lines[o] for o in order]
            ms = tuple(sorted((tuple(lam[o] for o in order), _map_motion(m, perm, flips, c.dim))
                              for lam, m in c.motions.items()))
            out.add((tuple(L), ms))
    return out


def canonical(c: Candidate) -> tuple:
    """A key equal for controllers that are the same up to a symmetry and relabelling the lines."""
    return min(variants(c))


def classes(cands: list[Candidate]) -> list[list[Candidate]]:
    """The candidates grouped by symmetry (first of each group is its representative)."""
    groups: dict = {}
    for c in cands:
        groups.setdefault(canonical(c), []).append(c)
    return list(groups.values())


# ------------------------------------------------------------------ verification and ranking
#: boxes on which every survivor's sensing graph is computed (sampled exact analysis)
VERIFY_BOXES = {2: ([5, 3], [10, 10]), 3: ([3, 4, 5], [10, 10, 10])}


def verify(ctl, dim: int, samples: int = 40, quasi_trials: int = 40) -> dict:
    """The checks every synthesized controller must pass, cheapest first (the first failure
    refutes it and the rest are not run): ``check_controller``; quasi-static trials on the
    first box of :data:`VERIFY_BOXES`, all successful; the sampled exact sensing graph on
    both boxes: acyclic, and every path ends with a face-1 contact (from the target state
    or at an edge of face 1: the model's success)."""
    import mhpsim
    from mhpsim.analysis.graph import GOAL as GOAL_CONTACT, sensing_graph
    from mhpsim.model.params import Params
    from mhpsim.model.robot import box
    mhpsim.check_controller(ctl)
    out = {}
    r = box(VERIFY_BOXES[dim][0])
    df = mhpsim.run(r, ctl, Params(distance=4 * r.bounding_radius + 2, duration=600.0, quasi_static=True),
                    trials=quasi_trials, seed=0, threads=1)
    out["quasi-static trials"] = float(df.success.mean())
    out["passed"] = out["quasi-static trials"] == 1.0
    for size in VERIFY_BOXES[dim]:
        if not out["passed"]:
            break
        r = box(size)
        g = sensing_graph(ctl, r, Params(distance=4 * r.bounding_radius + 2), samples=samples, seed=0)
        ends = {k for n in g.states for k in n.successors if not isinstance(k, int)}
        ok = bool(g.acyclic and ends <= {GOAL_CONTACT} and all(n.successors for n in g.states))
        out["graph " + "x".join(map(str, size))] = ok
        out["passed"] = ok
    return out


#: the ranking grids (``--grid``)
GRIDS = ("quick", "full", "target")


def grid(dim: int, which: str = "quick") -> list[dict]:
    """The ranking grid, one dict per setting (label, drag, n modules per side, distance,
    and for the target grid the duration).

    * ``quick``: drag 1.2^1, 1.2^9, 1.2^18, 1.2^27; distances 2, 8 and 32 body lengths;
      resolutions 2, 10 and 32 (3D) or 64 (2D) modules per side;
    * ``full``: drag 1.2^1 ... 1.2^27 and resolutions 2, 4, 8, 16, 32, 64;
    * ``target``: issue #15's measure, the paper's own settings on the 10^dim box: the drag
      study's c_d = 1.2^1 ... 1.2^26 (D = 85.5 cm, T = 1200 s) and the distance study's
      three settings (2, 8 and 32 body lengths, T = 300, 1200, 4800 s).

    Without a duration the time limit grows with the distance and the terminal speed
    (``rank``)."""
    if which not in GRIDS:
        raise MhpsimError(f"--grid must be one of {', '.join(GRIDS)}, got {which!r}")
    L = 10.0
    out = []
    if which == "target":
        from mhpsim.studies.catalog import DEFAULTS, settings
        for k in range(1, 27):
            out.append({"label": f"drag 1.2^{k}", "drag": 1.2 ** k, "n": 10, "distance": DEFAULTS["distance"],
                        "duration": DEFAULTS["duration"]})
        for st in settings("distance"):
            out.append({"label": f"distance {st['label'].split()[0]} BL", "drag": DEFAULTS["drag"], "n": 10,
                        "distance": st["distance"], "duration": st["duration"]})
        return out
    quick = which == "quick"
    ks = (1, 9, 18, 27) if quick else tuple(range(1, 28))
    res = (2, 10, 64) if quick else (2, 4, 8, 16, 32, 64)
    for k in ks:
        out.append({"label": f"drag 1.2^{k}", "drag": 1.2 ** k, "n": 10, "distance": 8 * L + L / 2 + 0.5})
    for bl in (2, 8, 32):
        out.append({"label": f"distance {bl} BL", "drag": 20.0, "n": 10, "distance": bl * L + L / 2 + 0.5})
    for n in res:
        if dim == 3 and n > 32 and quick:
            n = 32
        out.append({"label": f"resolution {n}", "drag": 20.0, "n": n, "distance": 8 * L + L / 2 + 0.5})
    return out


def screening_settings(dim: int, which: str = "quick") -> list[dict]:
    """The settings a large search screens every class on: the grid's extremes (lowest and
    highest drag, shortest and longest distance), where the paper's controllers fail."""
    g = grid(dim, which)
    drags = [st for st in g if st["label"].startswith("drag")]
    dists = [st for st in g if st["label"].startswith("distance")]
    return [drags[0], drags[-1], dists[0], dists[-1]]


def rank(ctl, dim: int, trials: int, which: str = "quick", settings: list | None = None, seed: int = 0) -> dict:
    """Success, median time and pump-seconds on every setting of the grid (or of
    ``settings``), fixed seed (0: the ranking's; the confirmation uses 1), one thread."""
    import mhpsim
    from mhpsim.model.params import Params
    from mhpsim.model.robot import box
    rows = {}
    for st in (settings if settings is not None else grid(dim, which)):
        n = st["n"]
        r = box([n] * dim, module_size=10.0 / n)
        T = st.get("duration") or max(1200.0, round(1200.0 * st["distance"] / 85.5 * (st["drag"] / 20.0) ** 0.5, 1))
        df = mhpsim.run(r, ctl, Params(drag=st["drag"], distance=st["distance"], duration=T), trials=trials, seed=seed,
                        threads=1)
        ok = df[df.success]
        rows[st["label"]] = {"success": float(df.success.mean()),
                             "median_time": float(ok.time.median()) if len(ok) else None,
                             "pump_seconds": float(df.pump_seconds.mean())}
    worst = min(v["success"] for v in rows.values())
    times = [v["median_time"] for v in rows.values() if v["median_time"] is not None]
    return {"settings": rows, "worst_success": worst, "median_time": float(np.median(times)) if times else None,
            "pump_seconds": float(np.mean([v["pump_seconds"] for v in rows.values()]))}


# ------------------------------------------------------------------ behaviour: which controllers are rediscovered
def behaviour_of(c: Candidate) -> dict:
    """state -> motion of a candidate (far field)."""
    if c.own_goal:
        return dict(c.motions)
    out = {}
    for p in states(c.dim):
        lam = tuple(int(bool(seeing(p) & set(S))) for S in c.lines)
        out[p] = c.motions[lam]
    return out


def behaviour(ctl, dim: int) -> dict | None:
    """state -> motion of any Boolean controller on boxes (the engine's noise-free pumps at a
    goal in each state, on a 4x5x6 and a 9x7x8 box, classified from the wrench); None if
    some state's motion is not one pure motion the same on both boxes."""
    from mhpsim.analysis.states import representative_goal
    from mhpsim.engine.probe import control_at
    from mhpsim.model.robot import box
    sizes = ([4, 5], [9, 7]) if dim == 2 else ([4, 5, 6], [9, 7, 8])
    out = {}
    for size in sizes:
        r = box(size)
        full = [tuple(p) + (0,) * (3 - dim) for p in states(dim)]
        goals = np.stack([representative_goal(r, p) for p in full])
        w = control_at(r, ctl, goals).wrench
        for p, wr in zip(states(dim), w):
            m = _classify_numeric(dim, wr)
            if m is None or out.setdefault(p, m) != m:
                return None
    return out


def _classify_numeric(dim, w):
    tol = 1e-9 * max(1.0, float(np.abs(w).max()))
    f = [j for j in range(3) if abs(w[j]) > tol]
    t = [j for j in range(3) if abs(w[3 + j]) > tol]
    if not f and not t:
        return ("idle",)
    if len(f) == 1 and not t:
        return ("translate", f[0], int(np.sign(w[f[0]])))
    if len(t) == 1 and not f:
        return ("rotate", t[0], int(np.sign(w[3 + t[0]])))
    if dim == 3 and len(t) == 2 and not f:
        return ("rotate2", t[0], int(np.sign(w[3 + t[0]])), t[1], int(np.sign(w[3 + t[1]])))
    return None


def same_behaviour_up_to_symmetry(a: dict, b: dict, dim: int) -> bool:
    """Whether two state -> motion maps agree after some symmetry keeping face 1."""
    for perm, flips in symmetries(dim):
        ok = True
        for p, m in a.items():
            if b.get(_map_state(p, perm, flips)) != _map_motion(m, perm, flips, dim):
                ok = False
                break
        if ok:
            return True
    return False


# ------------------------------------------------------------------ the command
OBJECTIVES = ("worst-success", "median-time", "pump-seconds")


#: above this many symmetry classes every class is first screened (``screening_settings``)
SCREEN_ABOVE = 256


#: at most this many ranked classes are confirmed on held-out trials (``confirm_trials``)
CONFIRM_MAX = 50


def confirm_candidates(ranked: list, trials: int) -> list:
    """The ranked records (best first) worth confirming: every one whose worst-case success is
    within two binomial standard errors of the best one's (p the best's, clipped to
    [1/trials, 1 - 1/trials]), at most :data:`CONFIRM_MAX`.  On ``trials`` trials per setting
    classes that close cannot be told apart, so the held-out trials decide among them."""
    if not ranked:
        return []
    best = max(r["ranking"]["worst_success"] for r in ranked)
    p = min(max(best, 1.0 / trials), 1.0 - 1.0 / trials)
    margin = 2.0 * (p * (1.0 - p) / trials) ** 0.5
    return [r for r in ranked if r["ranking"]["worst_success"] >= best - margin - 1e-12][:CONFIRM_MAX]


def run_synthesis(dim: int, n_lines: int, out, objective: str = "worst-success", budget: float = 600.0,
                  trials: int = 20, grid_name: str = "quick", log=None, workers: int = 1, reversal: bool = False,
                  screen_trials: int = 20, diagonal: bool = False, max_path: int | None = None,
                  confirm_trials: int = 0, own_goal: bool = False) -> dict:
    """``mhpsim synthesize``: search, verify each symmetry class's representative, rank the
    verified ones by simulation until the budget (seconds) is spent, and write into
    ``out``: ``candidates/NAME.ctl`` and ``NAME.json`` per class (a rerun resumes: finished
    JSON files are kept), ``summary.json``, ``summary.csv``, ``pareto.csv`` and
    ``pareto.png``.  ``reversal`` adds the overshoot condition (:func:`corrects_overshoot`).
    With more than :data:`SCREEN_ABOVE` classes every class is first simulated on the
    grid's extremes (``screen_trials`` trials each; ``screen.csv``, resumable), and classes
    are verified and ranked best-screened first.  ``workers`` processes work side by side
    (the results do not depend on it: fixed seeds, one thread per trial batch).  ``diagonal``
    (3D) widens the space by the two-row rules and two-axis turns and ``max_path`` bounds the
    longest far-field path (docs/synthesis.md "Diagonal turns"); either uses the SAT form.
    ``confirm_trials`` > 0: the ranked classes within two standard errors of the best
    (:func:`confirm_candidates`) are rerun on held-out trials (seed 1, that many per setting) at
    every setting where their ranking lost a trial and at the grid's extremes, so that the best
    is not just the luckiest of many on seed 0 (the winner's curse); ``summary["best_confirmed"]``
    is the best by that held-out worst case (ties: the ranking's order).  ``own_goal`` widens the
    space by pumps that read their module's own goal sensors (docs/synthesis.md "Own goal
    sensors"; the SAT form, one motion per far-field state)."""
    import json
    import time
    from pathlib import Path

    from mhpsim.fileio import atomic_output

    if objective not in OBJECTIVES:
        raise MhpsimError(f"--objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if not (isinstance(budget, (int, float)) and budget > 0 and np.isfinite(budget)):
        raise MhpsimError(f"--budget must be a positive number of seconds, got {budget!r}")
    if diagonal and dim != 3:
        raise MhpsimError(f"--diagonal needs --dim 3 (two-axis turns), got --dim {dim}")
    if max_path is not None and (isinstance(max_path, bool) or not isinstance(max_path, (int, np.integer))
                                 or not 1 <= max_path <= len(states(dim)) + 1):
        raise MhpsimError(f"--max-path must be 1..{len(states(dim)) + 1} in {dim}D, got {max_path!r}")
    grid(dim, grid_name)                                   # refuses an unknown grid before any work
    log = log or (lambda msg: None)
    t0 = time.time()
    if (dim == 3 and n_lines == 3) or diagonal or max_path is not None or own_goal:
        # beyond enumeration: the SAT form, one representative per symmetry class, within a quarter of the budget
        cands, complete = sat_search(dim, n_lines, limit=50_000, budget=budget / 4, reversal=reversal, by_class=True,
                                     diagonal=diagonal, max_path=max_path, own_goal=own_goal)
        found = sum(c.n_variants for c in cands)
        lines_order = int(np.prod(range(1, n_lines + 1)))                  # M! orders of the same lines
        counts = {"line_sets": None, "motion_level": None,
                  "valid_motion_level": found // lines_order if complete else None,
                  "valid_motion_level_found": found, "complete": complete,
                  "valid_pump_level": None, "method": "sat"}
        groups = sorted(([c] * c.n_variants for c in cands), key=lambda g: canonical(g[0]))
    else:
        cands, counts = search(dim, n_lines, progress=lambda i, n: log(f"line sets {i}/{n}"))
        if reversal:
            cands = [c for c in cands if corrects_overshoot(dim, c.motions, _patterns_of(c))]
            counts["valid_motion_level"] = len(cands)
            counts["valid_pump_level"] = sum(c.pump_level_count for c in cands)
        counts["method"] = "enumeration"
        groups = sorted(classes(cands), key=lambda g: canonical(g[0]))
    counts["reversal"] = reversal
    counts["diagonal"] = diagonal
    counts["own_goal"] = own_goal
    counts["max_path"] = max_path
    log(f"{counts['valid_motion_level'] or counts.get('valid_motion_level_found')} valid motion-level controllers "
        f"in {len(groups)} symmetry classes ({time.time() - t0:.1f} s)")
    out = Path(out)
    folder = out / "candidates"
    folder.mkdir(parents=True, exist_ok=True)
    names = [f"synth-{dim}d-{n_lines}l{'-own' if own_goal else ''}-{k + 1:03d}" for k in range(len(groups))]
    texts = [g[0].to_ctl(n) for g, n in zip(groups, names)]
    # what a stored result must match to be reused (a search cut short by its budget may find other
    # classes on a rerun, so the same name can stand for another class)
    keys = [class_key(g[0]) for g in groups]
    deadline = t0 + budget
    order = list(range(len(groups)))
    screened = None
    if len(groups) > SCREEN_ABOVE:
        screened = _screen(texts, names, keys, dim, grid_name, screen_trials, out / "screen.csv", deadline, workers,
                           log)
        done = [k for k in order if names[k] in screened]
        order = sorted(done, key=lambda k: (-screened[names[k]]["worst"], -screened[names[k]]["mean"],
                                            screened[names[k]]["median_time"], k))
    known = {}
    from mhpsim import controllers as registry
    for name in registry.all_names():
        ctl = registry.get(name)
        if getattr(ctl, "kind", "") == "boolean" and ctl.dim == dim:
            b = behaviour(ctl, dim)
            if b is not None:
                known[name] = b
    rows, jobs = {}, []
    for k in order:
        c, group, name, text = groups[k][0], groups[k], names[k], texts[k]
        ctl_path, res_path = folder / f"{name}.ctl", folder / f"{name}.json"
        rec = _read_record(res_path)
        if rec is not None and rec.get("key") != keys[k]:
            rec = None                                     # another class's result under this name
        if rec is not None and (rec["ranking"] is not None or not rec["verified"]["passed"]):
            rows[k] = rec
            continue
        beh = behaviour_of(c)
        base = {"name": name, "key": keys[k], "lines": [[f + 1 for f in S] for S in c.lines],
                "motions": c.motions_record(),
                "longest_path": c.longest_path, "symmetric_variants": len(group),
                "pump_level_realisations": None if c.own_goal else int(sum(g.pump_level_count for g in group)),
                "same_as": [n for n, b in known.items() if same_behaviour_up_to_symmetry(beh, b, dim)]}
        if screened is not None:
            base["screen"] = screened[name]
        jobs.append((k, base, text, str(ctl_path), None if rec is None else rec["verified"], res_path))
    work = [(text, src, dim, trials, grid_name, deadline, ver) for _, _, text, src, ver, _ in jobs]
    if workers > 1 and len(jobs) > 1:
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = pool.map(_verify_and_rank, work)
            _collect(jobs, results, rows, log)
    else:
        _collect(jobs, map(_verify_and_rank, work), rows, log)
    rows = [rows[k] for k in sorted(rows)]
    ranked = [r for r in rows if r["ranking"]]
    key = {"worst-success": lambda r: (-r["ranking"]["worst_success"], r["ranking"]["median_time"] or 1e99),
           "median-time": lambda r: (r["ranking"]["median_time"] or 1e99, -r["ranking"]["worst_success"]),
           "pump-seconds": lambda r: (r["ranking"]["pump_seconds"], -r["ranking"]["worst_success"])}[objective]
    ranked.sort(key=key)
    best_confirmed = None
    if confirm_trials:
        chosen = confirm_candidates(ranked, trials)
        _confirm(chosen, folder, dim, grid_name, confirm_trials, workers, log)
        if chosen:
            best_confirmed = max(chosen, key=lambda r: r["confirmed"]["worst_success"])["name"]
    pareto = [r for r in ranked if not any(_dominates(o, r) for o in ranked)]
    bound = None
    if screened is not None and screen_trials <= trials:
        # the screen's trials are the ranking's first ones (trial i's randomness depends on seed and i only),
        # so a class's worst case over the grid is at most its screen's best completion at each screened setting
        labels = [st["label"] for st in screening_settings(dim, grid_name)]
        settled = {r["name"] for r in rows if r["ranking"] or r["verified"]["passed"] is False}
        open_bounds = [min(screened[n][lab] * screen_trials + trials - screen_trials for lab in labels) / trials
                       for n in screened if n not in settled]
        bound = max(open_bounds) if open_bounds else None
    summary = {"dim": dim, "lines": n_lines, "objective": objective, "grid": grid_name, "counts": counts,
               "unranked_worst_success_at_most": bound,
               "classes": len(groups),
               "screened": None if screened is None else len(screened),
               "verified": sum(1 for r in rows if r["verified"]["passed"] is True), "ranked": len(ranked),
               "not_ranked": [r["name"] for r in rows if r["verified"]["passed"] and not r["ranking"]],
               "not_verified": [r["name"] for r in rows if r["verified"]["passed"] is None],
               "not_screened": None if screened is None else len(groups) - len(screened),
               "refuted": [r["name"] for r in rows if r["verified"]["passed"] is False],
               "rediscovered": sorted({n for r in rows if r["verified"]["passed"] for n in r["same_as"]}),
               "best": ranked[0]["name"] if ranked else None, "pareto": [r["name"] for r in pareto],
               "confirm_trials": confirm_trials, "best_confirmed": best_confirmed,
               "confirmed": {r["name"]: r["confirmed"]["worst_success"] for r in ranked
                             if r.get("confirmed") and r["confirmed"]["trials"] == confirm_trials},
               "seconds": round(time.time() - t0, 1)}
    with atomic_output(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=1))
    head = "name,lines,verified,worst_success,median_time,pump_seconds,same_as"
    lines = [head] + [f"{r['name']},{' '.join('{' + ','.join(map(str, S)) + '}' for S in r['lines'])},"
                      f"{r['verified']['passed']},{'' if not r['ranking'] else r['ranking']['worst_success']},"
                      f"{'' if not r['ranking'] else r['ranking']['median_time']},"
                      f"{'' if not r['ranking'] else round(r['ranking']['pump_seconds'], 3)},{' '.join(r['same_as'])}"
                      for r in (ranked + [r for r in rows if not r["ranking"]])]
    with atomic_output(out / "summary.csv") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    with atomic_output(out / "pareto.csv") as tmp:
        tmp.write_text("\n".join([head] + [ln for ln in lines[1:] if ln.split(",")[0] in summary["pareto"]]) + "\n")
    if ranked:
        _pareto_figure(ranked, pareto, out / "pareto.png",
                       f"{dim}D, {n_lines} lines" + (", pumps read own goal sensors" if own_goal else ""))
    return summary


def _patterns_of(c: Candidate) -> dict:
    """state -> line pattern of a candidate."""
    return {p: tuple(int(bool(seeing(p) & set(S))) for S in c.lines) for p in states(c.dim)}


SCREEN_COLUMNS = ("name", "key", "worst", "mean", "median_time")


def class_key(c: Candidate) -> str:
    """A short digest of a class's canonical form (the same for every member of the class)."""
    import hashlib
    # "|canonical": records made before representatives were the canonical members are not reused
    return hashlib.sha256((repr(canonical(c)) + ("|diagonal" if c.diagonal else "") + ("|own-goal" if c.own_goal else "")
                           + "|canonical").encode()
                          ).hexdigest()[:16]


def _screen(texts, names, keys, dim, grid_name, trials, path, deadline, workers, log) -> dict:
    """Every class simulated on ``screening_settings`` (``trials`` trials each): name ->
    {worst, mean, median_time, and the success per setting}.  Kept in ``path`` (a CSV,
    rewritten after every chunk, so an interrupted screen resumes where it stopped)."""
    import csv
    import time

    from mhpsim.fileio import atomic_output
    labels = [st["label"] for st in screening_settings(dim, grid_name)]
    key_of = dict(zip(names, keys))
    done: dict = {}
    try:
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh):
                if (row.get("name") in key_of and row.get("key") == key_of[row["name"]]
                        and all(row.get(k) not in (None, "") for k in SCREEN_COLUMNS + tuple(labels))):
                    done[row["name"]] = {k: float(row[k]) for k in SCREEN_COLUMNS[2:] + tuple(labels)}
    except (OSError, ValueError, csv.Error):
        done = {}
    todo = [k for k in range(len(names)) if names[k] not in done]
    chunk = 64 * max(1, workers)
    pool = None
    if workers > 1 and len(todo) > 1:
        from concurrent.futures import ProcessPoolExecutor
        pool = ProcessPoolExecutor(max_workers=workers)
    try:
        for i in range(0, len(todo), chunk):
            if time.time() >= deadline:
                break
            part = todo[i:i + chunk]
            work = [(texts[k], names[k], dim, grid_name, trials) for k in part]
            res = list(pool.map(_screen_one, work, chunksize=8) if pool else map(_screen_one, work))
            for k, r in zip(part, res):
                done[names[k]] = r
            with atomic_output(path) as tmp:
                with open(tmp, "w", newline="") as fh:
                    w = csv.writer(fh)
                    w.writerow(SCREEN_COLUMNS + tuple(labels))
                    for n in names:
                        if n in done:
                            w.writerow([n, key_of[n]] + [repr(done[n][k]) for k in SCREEN_COLUMNS[2:] + tuple(labels)])
            log(f"screened {len(done)}/{len(names)} classes")
    finally:
        if pool is not None:
            pool.shutdown()
    return done


def _screen_one(job) -> dict:
    from mhpsim.controllers import from_text
    text, name, dim, grid_name, trials = job
    r = rank(from_text(text, source=name), dim, trials, settings=screening_settings(dim, grid_name))
    out = {"worst": r["worst_success"], "mean": float(np.mean([v["success"] for v in r["settings"].values()])),
           "median_time": r["median_time"] if r["median_time"] is not None else float("inf")}
    out.update({lab: v["success"] for lab, v in r["settings"].items()})
    return out


def _read_record(path):
    """A finished class record, or None (missing, or not readable: it is recomputed)."""
    import json
    try:
        rec = json.loads(path.read_text())
        rec["verified"]["passed"], rec["ranking"]          # noqa: B018 (the keys must be there)
        return rec
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _confirm(records, folder, dim, grid_name, trials, workers, log) -> None:
    """Rerun each record's lost settings and the grid's extremes on seed 1 (``trials`` per
    setting) into ``record["confirmed"]``, stored in its JSON (kept on a rerun with as many trials)."""
    import json
    from mhpsim.fileio import atomic_output
    extremes = {st["label"] for st in screening_settings(dim, grid_name)}
    todo = []
    for rec in records:
        c = rec.get("confirmed")
        if c is not None and c["trials"] == trials:
            continue
        labels = sorted(extremes | {k for k, v in rec["ranking"]["settings"].items() if v["success"] < 1})
        todo.append((rec, ((folder / f"{rec['name']}.ctl").read_text(), dim, grid_name, trials, labels)))
    jobs = [j for _, j in todo]
    if workers > 1 and len(jobs) > 1:
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(_confirm_one, jobs))
    else:
        results = [_confirm_one(j) for j in jobs]
    for (rec, _), res in zip(todo, results):
        rec["confirmed"] = {"seed": 1, "trials": trials, "settings": res["settings"],
                            "worst_success": res["worst_success"]}
        with atomic_output(folder / f"{rec['name']}.json") as tmp:
            tmp.write_text(json.dumps(rec, indent=1))
        log(f"{rec['name']}: confirmed worst success {res['worst_success']:.3f} ({trials} trials, seed 1)")


def _confirm_one(job) -> dict:
    from mhpsim.controllers import from_text
    text, dim, grid_name, trials, labels = job
    sel = [st for st in grid(dim, grid_name) if st["label"] in labels]
    return rank(from_text(text), dim, trials, grid_name, settings=sel, seed=1)


def _verify_and_rank(job):
    import time
    from mhpsim.controllers import from_text
    text, src, dim, trials, grid_name, deadline, ver = job
    if ver is None and time.time() >= deadline:
        return None, None                      # the budget is spent: left for a rerun
    ctl = from_text(text, source=src)
    ver = ver or verify(ctl, dim)
    ranking = rank(ctl, dim, trials, grid_name) if ver["passed"] and time.time() < deadline else None
    return ver, ranking


def _collect(jobs, results, rows, log):
    import json
    from mhpsim.fileio import atomic_output
    for (k, base, _text, _src, _v, res_path), (ver, ranking) in zip(jobs, results):
        if ver is None:
            rows[k] = {**base, "verified": {"passed": None}, "ranking": None}
            continue
        rec = {**base, "verified": ver, "ranking": ranking}
        # verified controllers under candidates/, refuted ones under refuted/ (records stay in candidates/)
        ctl_path = res_path.with_suffix(".ctl")
        if not ver["passed"]:
            ctl_path = res_path.parent.parent / "refuted" / ctl_path.name
            ctl_path.parent.mkdir(exist_ok=True)
        if not ctl_path.exists() or ctl_path.read_text() != _text:
            with atomic_output(ctl_path) as tmp:
                tmp.write_text(_text)
        with atomic_output(res_path) as tmp:
            tmp.write_text(json.dumps(rec, indent=1))
        rows[k] = rec
        log(f"{rec['name']}: verified {ver['passed']}" + (f", worst success {ranking['worst_success']:.2f}" if ranking
                                                           else "") + (f" (= {', '.join(rec['same_as'])})" if rec["same_as"] else ""))


def _dominates(a, b) -> bool:
    ra, rb = a["ranking"], b["ranking"]
    ta, tb = ra["median_time"] or 1e99, rb["median_time"] or 1e99
    better = (ra["worst_success"] >= rb["worst_success"], ta <= tb, ra["pump_seconds"] <= rb["pump_seconds"])
    strictly = (ra["worst_success"] > rb["worst_success"], ta < tb, ra["pump_seconds"] < rb["pump_seconds"])
    return all(better) and any(strictly)


def _pareto_figure(ranked, pareto, path, title) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mhpsim.fileio import atomic_output
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    x = [r["ranking"]["median_time"] or np.nan for r in ranked]
    y = [100 * r["ranking"]["worst_success"] for r in ranked]
    ps = np.array([r["ranking"]["pump_seconds"] for r in ranked])
    s = 15 + 85 * (ps - ps.min()) / max(float(np.ptp(ps)), 1e-12)        # marker area: pump-seconds, min to max
    ax.scatter(x, y, s=s, color="#9fb6d6", edgecolors="#4a4a4a", alpha=0.8,
               label=f"verified controllers (area: mean pump-seconds, {ps.min():.3g} to {ps.max():.3g})")
    names = {r["name"] for r in pareto}
    px = [xi for xi, r in zip(x, ranked) if r["name"] in names]
    py = [yi for yi, r in zip(y, ranked) if r["name"] in names]
    ax.scatter(px, py, s=60, color="#f07f12", edgecolors="#4a4a4a", label="Pareto front")
    for r, xi, yi in zip(ranked, x, y):
        if r["name"] in names or r["same_as"]:
            ax.annotate(r["name"].split("-")[-1] + (f" = {','.join(r['same_as'])}" if r["same_as"] else ""), (xi, yi),
                        fontsize=7, xytext=(4, 3), textcoords="offset points")
    ax.set_xlabel("median completion time over the grid (s)")
    ax.set_ylabel("worst-case success over the grid (%)")
    ax.set_title(f"synthesized controllers, {title}", fontsize=10)
    ax.legend(loc="lower left", fontsize=7, bbox_to_anchor=(0, 1.08), ncol=2, frameon=False, markerscale=0.6)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------ the same search as a SAT problem
def view_conflicts(dim: int, lines, state_rules: dict) -> list:
    """The pumps an own-goal controller cannot realise: (face, "all" or row k, view) where two
    far-field states that the modules concerned see alike (the line pattern, d_i and for a row
    d_k) ask for different pumping.  Empty for every controller :func:`sat_search` returns."""
    seen: dict = {}
    bad = []
    for p, rs in sorted(state_rules.items()):
        see = seeing(p)
        lam = tuple(int(bool(see & set(S))) for S in lines)
        for i in range(2 * dim):
            rows = {k for k in range(2 * dim) if axis(k) != axis(i)}
            on = rows if rs[i] == "all" else set(_rows_of(rs[i]))
            views = [(("all",), (lam, i in see), rs[i] == "all")]
            views += [(("row", k), (lam, i in see, k in see), k in on) for k in sorted(rows)]
            for what, view, pumping in views:
                key = (i, what, view)
                if seen.setdefault(key, pumping) != pumping:
                    bad.append(key)
    return bad


def canonical_member(c: Candidate) -> Candidate:
    """An own-goal candidate's class member whose (lines, state motions) is least (the class's
    canonical member, with the rules of that image)."""
    best = None
    for perm, flips in symmetries(c.dim):
        img = image(c, perm, flips)
        for order in itertools.permutations(range(len(c.lines))):
            key = (tuple(img.lines[o] for o in order), tuple(sorted(img.motions.items())))
            if best is None or key < best[0]:
                best = (key, img)
    (lines, _), img = best
    img.lines = lines
    return img


def near_target_states(dim: int) -> list[tuple]:
    """The states next to the target: face 1 and exactly one side face see the goal
    (2 in 2D, 4 in 3D).  The robot passes through one of them whenever it turns past the
    aligned pose."""
    return [p for p in states(dim) if p[0] == -1 and sum(1 for x in p[1:] if x) == 1]


def corrects_overshoot(dim: int, motions: dict, lam_of: dict) -> bool:
    """The reversal condition (docs/synthesis.md): every near-target state turns straight
    back to the target in one step, so a robot that turns past the aligned pose, on
    either side and about either axis, is turned back (the far-field rules say nothing
    about inertia; without this the robot overshoots at low drag and goes round again)."""
    target = (-1,) + (0,) * (dim - 1)
    return all(successors(dim, p, motions[lam_of[p]]) == {target} for p in near_target_states(dim))


def sat_search(dim: int, n_lines: int, limit: int = 10_000, budget: float | None = None,
               reversal: bool = False, by_class: bool = False, diagonal: bool = False,
               max_path: int | None = None, own_goal: bool = False):
    """The motion-level search as one SAT problem (python-sat), for line counts the
    enumeration cannot reach.  Variables: x[j][f] (line j reads face f), the line states
    of every state (ORs of x), the state's line pattern, one motion per pattern
    (exactly one), and an order-encoded rank per state; every (state, pattern, motion)
    whose far-field successor is a failure is forbidden, one whose successor is a state
    must lower the rank, the target translates along -X1; lines are non-constant and
    pairwise different.  Solutions are enumerated (each blocked on its lines and the
    motions of the patterns that occur) up to ``limit`` or ``budget`` seconds.  With
    ``reversal`` the near-target states must also turn straight to the target
    (:func:`corrects_overshoot`).  With ``by_class`` each solution's whole symmetry class
    (:func:`variants`) is blocked at once, so one representative per class is returned
    (its ``n_variants`` the class's size): the same classes, found many times faster.
    With ``diagonal`` (3D) the two-axis rotations are motions too, each (state, motion) with
    every one of its far-field successors (:func:`successors`); ``max_path`` bounds the
    longest far-field path (the number of state changes to the goal, target included).
    With ``own_goal`` the pumps read their module's own goal sensors too (docs/synthesis.md
    "Own goal sensors"): one motion per *state* (each realised by its strongest rules, then the
    fewest pumps, which is unique for every motion), and a module must pump alike in states it
    cannot tell apart: face i's interior modules see (pattern, d_i), its row k (pattern, d_i,
    d_k); a variable per face and such view (``all`` and each row) ties them.

    Returns (candidates, complete): ``complete`` is True when the solver proved there are
    no more (the list is then every valid controller, with ordered lines)."""
    import time
    try:
        from pysat.card import CardEnc, EncType
        from pysat.formula import IDPool
        from pysat.solvers import Solver
    except ImportError:
        raise MhpsimError("the SAT search needs python-sat (pip install python-sat)") from None
    real = _realisations(dim, bool(diagonal))
    motions = sorted(real, key=str)
    sts = states(dim)
    nf, M, R = 2 * dim, n_lines, len(sts)
    pats = list(itertools.product((0, 1), repeat=M))
    pool = IDPool()
    X = lambda j, f: pool.id(("x", j, f))
    L = lambda s, j: pool.id(("l", s, j))
    E = lambda s, p: pool.id(("e", s, p))
    Mv = lambda p, k: pool.id(("m", p, k))
    Rk = lambda s, i: pool.id(("r", s, i))           # rank(s) >= i, i = 1..R
    cls = []
    for s, st in enumerate(sts):
        see = sorted(seeing(st))
        for j in range(M):
            cls += [[-X(j, f), L(s, j)] for f in see]
            cls.append([-L(s, j)] + [X(j, f) for f in see])
        for p, pat in enumerate(pats):
            lits = [L(s, j) if pat[j] else -L(s, j) for j in range(M)]
            cls += [[-E(s, p), q] for q in lits]
            cls.append([E(s, p)] + [-q for q in lits])
        for i in range(2, R + 1):
            cls.append([-Rk(s, i), Rk(s, i - 1)])
    target = sts.index((-1,) + (0,) * (dim - 1))
    want = motions.index(("translate", 0, -1))
    if own_goal:
        # the motion of each state, and what the modules that pump it see
        Ms = lambda s, k: pool.id(("ms", s, k))
        View_all = lambda i, p, di: pool.id(("all", i, p, di))
        View_row = lambda i, k, p, di, dk: pool.id(("row", i, k, p, di, dk))
        gated = lambda s, k: [[-Ms(s, k), -E(s, p)] for p in range(len(pats))]
        for s in range(R):
            cls += CardEnc.equals(lits=[Ms(s, k) for k in range(len(motions))], bound=1, vpool=pool,
                                  encoding=EncType.pairwise).clauses
        cls.append([Ms(target, want)])
        for s, st in enumerate(sts):
            see = seeing(st)
            for k, m in enumerate(motions):
                if any(t in (WRONG, STUCK) for t in successors(dim, st, m)):
                    continue                               # forbidden below
                rs = real[m].rules
                for i in range(nf):
                    di = int(i in see)
                    on = {kk for kk in range(nf) if axis(kk) != axis(i)} if rs[i] == "all" else set(_rows_of(rs[i]))
                    for p in range(len(pats)):
                        pre = [-Ms(s, k), -E(s, p)]
                        v = View_all(i, p, di)
                        cls.append(pre + [v if rs[i] == "all" else -v])
                        for kk in range(nf):
                            if axis(kk) != axis(i):
                                v = View_row(i, kk, p, di, int(kk in see))
                                cls.append(pre + [v if kk in on else -v])
    else:
        gated = lambda s, k: [[-E(s, p), -Mv(p, k)] for p in range(len(pats))]
        for p in range(len(pats)):
            enc = CardEnc.equals(lits=[Mv(p, k) for k in range(len(motions))], bound=1, vpool=pool,
                                 encoding=EncType.pairwise)
            cls += enc.clauses
        for p in range(len(pats)):
            cls.append([-E(target, p), Mv(p, want)])
    for s, st in enumerate(sts):
        for k, m in enumerate(motions):
            for t in successors(dim, st, m):
                for pre in gated(s, k):
                    if t in (WRONG, STUCK):
                        cls.append(pre)
                    elif isinstance(t, tuple):
                        ti = sts.index(t)
                        cls.append(pre + [Rk(s, 1)])
                        for i in range(1, R + 1):
                            cls.append(pre + [-Rk(ti, i)] + ([Rk(s, i + 1)] if i < R else []))
    if max_path is not None:
        # rank(s) >= the longest path from s minus 1 (the target has rank 0 and a path of 1)
        cls += [[-Rk(s, max_path)] for s in range(R) if max_path <= R]
    if reversal:
        tgt = (-1,) + (0,) * (dim - 1)
        for st in near_target_states(dim):
            s = sts.index(st)
            for k, m in enumerate(motions):
                if successors(dim, st, m) != {tgt}:
                    cls += gated(s, k)
    for j in range(M):
        cls.append([X(j, f) for f in range(nf)])
        cls.append([-X(j, f) for f in range(nf)])
        for j2 in range(j + 1, M):
            diff = []
            for f in range(nf):
                d = pool.id(("d", j, j2, f))
                cls += [[-d, X(j, f), X(j2, f)], [-d, -X(j, f), -X(j2, f)]]
                diff.append(d)
            cls.append(diff)
    out, t0, complete = [], time.time(), False
    with Solver(name="g4", bootstrap_with=cls) as solver:
        while len(out) < limit and (budget is None or time.time() - t0 < budget):
            if not solver.solve():
                complete = True
                break
            model = set(v for v in solver.get_model() if v > 0)
            S = tuple(tuple(f for f in range(nf) if X(j, f) in model) for j in range(M))
            if own_goal:
                ms = {st: motions[next(k for k in range(len(motions)) if Ms(s, k) in model)] for s, st in enumerate(sts)}
                lam_of = {st: st for st in sts}
            else:
                used = sorted({p for s in range(R) for p in range(len(pats)) if E(s, p) in model})
                ms = {}
                for p in used:
                    k = next(k for k in range(len(motions)) if Mv(p, k) in model)
                    ms[pats[p]] = motions[k]
                lam_of = {st: tuple(int(bool(seeing(st) & set(x))) for x in S) for st in sts}
            ok, longest = check(dim, ms, lam_of)
            rules = {key: real[m].rules for key, m in ms.items()}
            if (not ok or (reversal and not corrects_overshoot(dim, ms, lam_of))
                    or (max_path is not None and longest > max_path)
                    or (own_goal and view_conflicts(dim, S, rules))):
                raise MhpsimError("internal: a SAT solution fails the direct check")   # the encoding is wrong
            out.append(Candidate(dim, S, ms, rules, longest,
                                 0 if own_goal else int(np.prod([real[m].count for m in ms.values()])),
                                 diagonal=diagonal, own_goal=own_goal))
            cand = out[-1]
            found = variants(cand) if by_class else {(S, tuple(sorted(ms.items())))}
            if by_class and own_goal:
                cand = out[-1] = canonical_member(cand)
            elif by_class:
                # the class's canonical member, not whichever the solver met first (its order follows
                # the clauses', which follows set iteration and so the process's string hashing)
                S_c, ms_c = min(found)
                ms_c = dict(ms_c)
                cand = out[-1] = Candidate(dim, S_c, ms_c, {lam: real[m].rules for lam, m in ms_c.items()}, longest,
                                           cand.pump_level_count, diagonal=diagonal)
            cand.n_variants = len(found)
            for lines_v, ms_v in found:
                block = [-X(j, f) if f in lines_v[j] else X(j, f) for j in range(M) for f in range(nf)]
                if own_goal:
                    block += [-Ms(sts.index(st), motions.index(m)) for st, m in ms_v]
                else:
                    block += [-Mv(pats.index(lam), motions.index(m)) for lam, m in ms_v]
                solver.add_clause(block)
    return out, complete
