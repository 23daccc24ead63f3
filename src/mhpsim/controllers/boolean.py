"""Boolean controllers: parsed from text, compiled to truth tables.

A *reactive* controller (no state, wired-OR lines) is compiled to two tables. Bit layout
of a truth-table index for a controller of dimension N (2N faces) with M lines: bit ``i``
(0 <= i < 2N) is ``c_{i+1}``, bit ``2N + i`` is ``d_{i+1}``, bit ``4N + k`` is the k-th
line in :attr:`BooleanController.line_names` order.

* ``line_table[idx_cd]``: (2^(4N),) uint8 bit mask of the lines a module activates.
* ``pump_table[idx_cd | lines << 4N]``: (2^(4N+M),) uint8 bit mask of its pumps.

A controller with **state** (``state: m1 m2``, next-state equations ``m1' = ...``,
``vote(x, k, w)`` filters) or **quorum lines** (``quorum: b1 3, b2 0.5``) is compiled to
one small table per equation over the bits it reads (:meth:`BooleanController.program`),
over the module word: bits ``[0, 2N)`` c and d as above, ``[2N, 2N + S)`` the state bits
in :attr:`state_names` order, ``[2N + S, 2N + S + M)`` the lines (docs/controllers.md
"State and quorum lines").
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from mhpsim.controllers.boolexpr import (Equation, ParseError, evaluate, evaluate_array, evaluate_words, input_words,
                                         names_in, parse_controller_text, state_declaration, unpack_words)
from mhpsim.errors import MhpsimError

MAX_LINES = 8
#: State bits per module, the hidden ones of vote(...) filters included.
MAX_STATE_BITS = 16
#: Bits one equation may read (its table has 2^bits entries).
MAX_SUPPORT = 20


@dataclass(frozen=True, eq=False)
class BooleanController:
    """A per-module reactive policy ``b = f_b(c, d)``, ``p = f_p(c, d, b)``.

    Attributes
    ----------
    name : str
    dim : int               2 or 3
    line_names : tuple      e.g. ("b1", "b2"); M = len(line_names)
    equations : dict        target ("p1", "b1") -> Equation (as written)
    meta : dict             the file's ``key: value`` lines
    source : str            the file's full text
    """

    name: str
    dim: int
    line_names: tuple
    equations: dict
    meta: dict = field(default_factory=dict)
    source: str = ""
    state_names: tuple = ()      # declared state bits, then the hidden ones of vote(...) filters
    state_init: tuple = ()       # initial value of each state bit (bool)
    quorum: tuple = ()           # per line: None (wired OR) or ("count", q) / ("fraction", f)
    kind = "boolean"

    @property
    def num_state(self) -> int:
        return len(self.state_names)

    @property
    def has_state(self) -> bool:
        return bool(self.state_names)

    @property
    def has_quorum(self) -> bool:
        return any(q is not None for q in self.quorum)

    @property
    def reactive(self) -> bool:
        """No state and wired-OR lines only: the paper's kind, evaluated by class tables."""
        return not self.has_state and not self.has_quorum

    def quorum_count(self, n_modules: int) -> np.ndarray:
        """(M,) the number of driving modules at which each line reads on (1: wired OR)."""
        out = np.ones(self.num_lines, np.int64)
        for k, q in enumerate(self.quorum):
            if q is None:
                continue
            need = q[1] if q[0] == "count" else int(np.ceil(q[1] * n_modules - 1e-9))
            if need > n_modules:
                raise MhpsimError(f"controller {self.name}: quorum {q[1]} of line {self.line_names[k]} exceeds the "
                                  f"robot's {n_modules} modules")
            out[k] = max(1, need)
        return out

    @property
    def num_lines(self) -> int:
        return len(self.line_names)

    @property
    def n_faces(self) -> int:
        return 2 * self.dim

    @property
    def n_cd_bits(self) -> int:
        return 4 * self.dim

    @property
    def uses_sensors(self) -> bool:
        return True

    # ---------------------------------------------------------------- tables
    def _input_env(self, n_bits: int) -> tuple:
        """The packed truth-table inputs (:func:`input_words`) by name: c_i at bit i - 1, d_i at
        nf + i - 1, line k at 2 nf + k."""
        words = input_words(n_bits)
        nf = self.n_faces
        env = {}
        for i in range(nf):
            env[f"c{i + 1}"] = words[i]
            env[f"d{i + 1}"] = words[nf + i]
        for k, ln in enumerate(self.line_names):       # (a table without the lines: they read 0)
            env[ln] = words[2 * nf + k] if 2 * nf + k < n_bits else np.zeros_like(words[0])
        return env, words

    def _reactive_only(self, what):
        if not self.reactive:
            raise MhpsimError(f"controller {self.name} has state or quorum lines: it has no {what} over (c, d, b) "
                              "(see program())")

    def _bit_table(self, targets, n_bits: int, state: bool = False) -> np.ndarray:
        """(2^n_bits,) uint8: bit j = equation targets[j] over the inputs (c, d, lines and, with
        ``state``, the state bits at 2nf + M + j)."""
        env, words = self._input_env(n_bits)
        if state:
            for j, nm in enumerate(self.state_names):
                env[nm] = words[self.n_cd_bits + self.num_lines + j]
        out = np.zeros(2**n_bits, dtype=np.uint8)
        for j, t in enumerate(targets):
            out |= unpack_words(evaluate_words(self.equations[t].expr, env, len(words[0])), n_bits) << j
        out.setflags(write=False)
        return out

    @cached_property
    def line_table(self) -> np.ndarray:
        self._reactive_only("line table")
        return self._bit_table(self.line_names, self.n_cd_bits)

    @cached_property
    def pump_table(self) -> np.ndarray:
        self._reactive_only("pump table")
        return self._bit_table([f"p{i + 1}" for i in range(self.n_faces)], self.n_cd_bits + self.num_lines)

    @cached_property
    def line_memory(self):
        """For a controller whose every state bit copies a line (``m' = b``), whose lines read no
        state and which has no quorum line: the line each state bit copies (a tuple of line
        indices).  Its state is then the same in every module, the lines of the last step, and the
        engine runs it as a reactive controller whose pumps also read those lines
        (:attr:`memory_tables`).  None otherwise."""
        if not self.has_state or self.has_quorum:
            return None
        src = []
        for n in self.state_names:
            e = self.equations[f"{n}'"].expr
            if e[0] != "var" or e[1] not in self.line_names:
                return None
            src.append(self.line_names.index(e[1]))
        states = set(self.state_names)
        if any(nm in states for ln in self.line_names for nm, _ in names_in(self.equations[ln].expr)):
            return None
        return tuple(src)

    @cached_property
    def memory_tables(self):
        """(line_table (2^(2nf),), pump_table (2^(2nf + M + S),)) uint8 of a :attr:`line_memory`
        controller: the lines over (c, d) and the pumps over (c, d, lines, state), state bit j at
        bit 2nf + M + j."""
        if self.line_memory is None:
            raise MhpsimError(f"controller {self.name}: its state is not a copy of its lines")
        pumps = [f"p{i + 1}" for i in range(self.n_faces)]
        return (self._bit_table(self.line_names, self.n_cd_bits),
                self._bit_table(pumps, self.n_cd_bits + self.num_lines + self.num_state, state=True))

    # ---------------------------------------------------------------- module programs
    def word_bits(self) -> dict:
        """Position of every name in the module word (c, d, state, lines)."""
        nf, S = self.n_faces, self.num_state
        pos = {f"c{i + 1}": i for i in range(nf)} | {f"d{i + 1}": nf + i for i in range(nf)}
        pos |= {n: 2 * nf + j for j, n in enumerate(self.state_names)}
        pos |= {ln: 2 * nf + S + k for k, ln in enumerate(self.line_names)}
        return pos

    def targets(self) -> list[str]:
        """Equation order of :meth:`program`: lines, next states, pumps."""
        return list(self.line_names) + [f"{n}'" for n in self.state_names] + [f"p{i + 1}" for i in range(self.n_faces)]

    @cached_property
    def program(self):
        """Per-equation tables: (sup_ptr (E+1,), sup_pos (Σ,), tab_ptr (E+1,), tab (Σ 2^|sup|,) uint8),
        equations in :meth:`targets` order; an equation's table index has bit j = word bit sup_pos[j]."""
        pos = self.word_bits()
        sup_ptr, sup_pos, tab_ptr, tabs = [0], [], [0], []
        for t in self.targets():
            expr = self.equations[t].expr
            names = sorted({n for n, _ in names_in(expr)}, key=lambda n: pos[n])
            if len(names) > MAX_SUPPORT:
                raise MhpsimError(f"controller {self.name}: {t} reads {len(names)} bits; at most {MAX_SUPPORT}")
            idx = np.arange(1 << len(names), dtype=np.int64)
            env = {n: (idx >> j) & 1 == 1 for j, n in enumerate(names)}
            tab = evaluate_array(expr, env, idx.shape).astype(np.uint8)
            sup_pos += [pos[n] for n in names]
            sup_ptr.append(len(sup_pos))
            tabs.append(tab)
            tab_ptr.append(tab_ptr[-1] + len(tab))
        arrs = (np.array(sup_ptr, np.int64), np.array(sup_pos, np.int64), np.array(tab_ptr, np.int64),
                np.concatenate(tabs) if tabs else np.zeros(0, np.uint8))
        for a in arrs:
            a.setflags(write=False)
        return arrs

    def evaluate_module(self, c, d, s, lines=None):
        """Direct evaluation (the reference) for one module: c, d (2N,), s (S,) bools; with ``lines``
        (M,) returns (pumps (2N,), next state (S,)), without it the line drives (M,)."""
        env = {f"c{i + 1}": bool(c[i]) for i in range(self.n_faces)}
        env |= {f"d{i + 1}": bool(d[i]) for i in range(self.n_faces)}
        env |= {n: bool(s[j]) for j, n in enumerate(self.state_names)}
        if lines is None:
            return np.array([evaluate(self.equations[ln].expr, env) for ln in self.line_names], bool)
        env |= {ln: bool(lines[k]) for k, ln in enumerate(self.line_names)}
        return (np.array([evaluate(self.equations[f"p{i + 1}"].expr, env) for i in range(self.n_faces)], bool),
                np.array([evaluate(self.equations[f"{n}'"].expr, env) for n in self.state_names], bool))

    # ---------------------------------------------------------------- docs/api.md API
    def _index(self, *arrays) -> np.ndarray:
        bits = np.concatenate([np.asarray(a, dtype=bool) for a in arrays], axis=-1)
        weights = (1 << np.arange(bits.shape[-1], dtype=np.int64))
        return (bits.astype(np.int64) * weights).sum(-1)

    def _check(self, arr, width, what):
        arr = np.asarray(arr)
        if arr.shape[-1:] != (width,):
            raise MhpsimError(f"{what} must have last axis {width} for {self.name}, got shape {arr.shape}")
        return arr.astype(bool)

    def lines(self, c, d) -> np.ndarray:
        """Per-module line activations f_b(c, d): (..., 2N), (..., 2N) -> (..., M) bool."""
        self._reactive_only("lines(c, d) (use evaluate_module)")
        c = self._check(c, self.n_faces, "c")
        d = self._check(d, self.n_faces, "d")
        c, d = np.broadcast_arrays(c, d)
        mask = self.line_table[self._index(c, d)]
        return (mask[..., None] >> np.arange(self.num_lines, dtype=np.uint8)) & 1 == 1

    def pumps(self, c, d, b) -> np.ndarray:
        """Per-module pumps f_p(c, d, b): (..., 2N), (..., 2N), (..., M) -> (..., 2N) bool."""
        self._reactive_only("pumps(c, d, b) (use evaluate_module)")
        c = self._check(c, self.n_faces, "c")
        d = self._check(d, self.n_faces, "d")
        b = self._check(b, self.num_lines, "b") if self.num_lines else np.zeros(np.shape(c)[:-1] + (0,), bool)
        c, d, b = _broadcast_last(c, d, b)
        mask = self.pump_table[self._index(c, d, b)]
        return (mask[..., None] >> np.arange(self.n_faces, dtype=np.uint8)) & 1 == 1

    # ---------------------------------------------------------------- info
    def pump_on_counts(self) -> dict:
        """For each pump, over how many of the 2^(4N+M) inputs it is switched on (reactive controllers)."""
        t = self.pump_table
        return {f"p{i + 1}": int(((t >> i) & 1).sum()) for i in range(self.n_faces)}

    def describe(self) -> str:
        lines = [f"controller {self.name}: {self.dim}D, {self.num_lines} power line(s)"
                 + (f", {self.num_state} state bit(s)" if self.has_state else "")]
        for key in ("title", "equations", "reference"):
            if key in self.meta:
                lines.append(f"  {key}: {self.meta[key]}")
        if self.has_state:
            lines.append("  state: " + " ".join(f"{n}={int(v)}" for n, v in zip(self.state_names, self.state_init)))
            for n in self.state_names:
                lines.append(f"  {n}' = {self.equations[n + chr(39)].text}")
        for ln, q in zip(self.line_names, self.quorum or (None,) * self.num_lines):
            kind = "" if q is None else f"    [quorum: on when at least {q[1]:g}{' of the modules' if q[0] == 'fraction' else ''} drive it]"
            lines.append(f"  {ln} = {self.equations[ln].text}{kind}")
        counts = self.pump_on_counts() if self.reactive else {}
        n_in = 2 ** (self.n_cd_bits + self.num_lines)
        for i in range(self.n_faces):
            t = f"p{i + 1}"
            extra = f"    [on for {counts[t]} of {n_in} inputs]" if counts else ""
            lines.append(f"  {t} = {self.equations[t].text}{extra}")
        return "\n".join(lines)


def _broadcast_last(*arrays):
    lead = np.broadcast_shapes(*[a.shape[:-1] for a in arrays])
    return [np.broadcast_to(a, lead + a.shape[-1:]) for a in arrays]


def _quorum(value: str, line_names, source: str) -> tuple:
    """``quorum: b1 3, b2 0.5, b3 25%`` -> per line None or ("count", q) / ("fraction", f)."""
    out = {ln: None for ln in line_names}
    for item in [x.strip() for x in value.split(",") if x.strip()]:
        parts = item.split()
        if len(parts) != 2:
            raise ParseError(f"{source}: quorum entry {item!r} must be '<line> <q>' (e.g. 'b1 3' or 'b1 0.5')")
        ln, q = parts
        if ln not in out:
            raise ParseError(f"{source}: quorum names {ln!r}, which is not a line of this controller "
                             f"({', '.join(line_names) or 'none'})")
        try:
            if q.endswith("%"):
                val, kind = float(q[:-1]) / 100.0, "fraction"
            elif "." in q or "e" in q.lower():
                val, kind = float(q), "fraction"
            else:
                val, kind = int(q), "count"
        except ValueError:
            raise ParseError(f"{source}: quorum of {ln} must be a count (3) or a fraction (0.5, 50%), got {q!r}") from None
        if kind == "fraction" and not (0.0 < val <= 1.0 and np.isfinite(val)):
            raise ParseError(f"{source}: quorum fraction of {ln} must be in (0, 1], got {q!r}")
        if kind == "count" and not 1 <= val <= 10**9:
            raise ParseError(f"{source}: quorum count of {ln} must be at least 1, got {q!r}")
        out[ln] = (kind, val)
    return tuple(out[ln] for ln in line_names)


def _expand_votes(by_target: dict, state: list, source: str) -> None:
    """Replace every vote(x, k, w) by at-least-k of (x, x@1, .., x@(w-1)), adding the hidden state bits
    x@j (the reading of x j steps ago, 0 before the trial) and their shift equations."""
    depth = {}

    def walk(e):
        tag = e[0]
        if tag == "vote":
            _, (_, x, col), k, w, _ = e
            depth[x] = max(depth.get(x, 0), w - 1)
            return ("atleast", k, (("var", x, col),) + tuple(("var", f"{x}@{j}", col) for j in range(1, w)))
        if tag in ("var", "const"):
            return e
        if tag == "not":
            return ("not", walk(e[1]))
        return (tag, tuple(walk(x) for x in e[1]))

    for t, eq in list(by_target.items()):
        by_target[t] = Equation(eq.target, walk(eq.expr), eq.text, eq.line)
    for x, n in depth.items():
        for j in range(1, n + 1):
            name = f"{x}@{j}"
            state.append((name, False))
            prev = ("var", x, 0) if j == 1 else ("var", f"{x}@{j - 1}", 0)
            by_target[f"{name}'"] = Equation(f"{name}'", prev, x if j == 1 else f"{x}@{j - 1}", 0)


def from_text(text: str, source: str = "<text>", name: str | None = None) -> BooleanController:
    """Build a controller from its text; every error names the line and column."""
    meta, eqs = parse_controller_text(text, source)
    dim_s = meta.get("dim")
    if dim_s not in ("2", "3"):
        raise ParseError(f"{source}: needs a 'dim: 2' or 'dim: 3' line, got {dim_s!r}")
    dim = int(dim_s)
    nf = 2 * dim
    state = state_declaration(meta.get("state", ""), source, 0)
    declared = [n for n, _ in state]
    by_target: dict[str, Equation] = {}
    for eq in eqs:
        if eq.target in by_target:
            raise ParseError(f"{source}:{eq.line}:1: {eq.target} is defined twice (first on line {by_target[eq.target].line})")
        if not eq.target.endswith("'"):
            idx = int(eq.target[1:])
            if eq.target[0] == "p" and idx > nf:
                raise ParseError(f"{source}:{eq.line}:1: pump {eq.target} does not exist in {dim}D (faces 1..{nf})")
            if eq.target[0] == "b" and idx > MAX_LINES:
                raise ParseError(f"{source}:{eq.line}:1: line {eq.target} is out of range (b1..b{MAX_LINES})")
        by_target[eq.target] = eq
    line_names = tuple(sorted((t for t in by_target if t[0] == "b" and not t.endswith("'")), key=lambda t: int(t[1:])))
    for i in range(nf):
        if f"p{i + 1}" not in by_target:
            raise ParseError(f"{source}: pump p{i + 1} is not defined (a {dim}D controller defines p1..p{nf})")
    for n in declared:
        if f"{n}'" not in by_target:
            raise ParseError(f"{source}: state {n} has no next-state equation ({n}' = ...)")
    for eq in by_target.values():
        for nm, col in names_in(eq.expr):
            if nm in declared:
                continue
            kind, idx = nm[0], int(nm[1:])
            if kind in "cd" and idx > nf:
                raise ParseError(f"{source}:{eq.line}:{col + 1}: {nm} does not exist in {dim}D (faces 1..{nf})")
            if kind == "b":
                if eq.target[0] == "b" and not eq.target.endswith("'"):
                    why = "itself" if nm == eq.target else f"a line ({nm})"
                    raise ParseError(f"{source}:{eq.line}:{col + 1}: line {eq.target} may not read {why}; lines read "
                                     "c, d and state (a state bit may hold an earlier line reading)")
                if nm not in line_names:
                    raise ParseError(f"{source}:{eq.line}:{col + 1}: {nm} is used but no '{nm} = ...' line defines it")
    _expand_votes(by_target, state, source)
    if len(state) > MAX_STATE_BITS:
        raise ParseError(f"{source}: {len(state)} state bits ({len(declared)} declared, {len(state) - len(declared)} "
                         f"held by vote(...) windows); at most {MAX_STATE_BITS}")
    quorum = _quorum(meta["quorum"], line_names, source) if "quorum" in meta else (None,) * len(line_names)
    return BooleanController(
        name=name or meta.get("name") or Path(source).stem,
        dim=dim,
        line_names=line_names,
        equations=by_target,
        meta=meta,
        source=text,
        state_names=tuple(n for n, _ in state),
        state_init=tuple(bool(v) for _, v in state),
        quorum=quorum,
    )


def load(path) -> BooleanController:
    from mhpsim.fileio import read_text
    text = read_text(path, "controller file", 1 << 20)
    return from_text(text, source=str(path), name=None)
