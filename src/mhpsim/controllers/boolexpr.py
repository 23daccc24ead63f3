"""A small, safe parser for controllers written in the paper's notation.

Syntax (docs/controllers.md has the full description)::

    # comment to the end of the line
    name: 3d-2sp              # metadata lines are  key: value
    dim: 3
    b1 = d2 | d3 | d4         # power line k: may use c_i and d_i only
    p1 = b1 ~b2 ~c1 ~c3 | ~b1 b2 ~c1 ~c6

* NOT: ``~x`` or ``!x`` (the paper's overbar).
* AND: ``&``, ``*`` or plain juxtaposition (``~c1 ~d1`` is the paper's c̄1 d̄1).
* OR: ``|`` or ``+`` (the paper's ∨).
* parentheses, and the constants ``0`` and ``1``.
* names: ``c1``..``c{2N}`` (contact), ``d1``..``d{2N}`` (goal), ``b1``..``b8`` (lines), and
  the state bits declared by ``state: m1 m2=1`` (next state: ``m1' = ...``).
* ``vote(x, k, w)``: at least k of the last w readings of x (this step's included).

Nothing is ever passed to ``eval``: the text is tokenised and parsed by recursive
descent into a tiny expression tree, which is then either evaluated directly
(:func:`evaluate`, the slow reference) or compiled over every input into a truth
table: :func:`evaluate_words` on packed bits, 64 inputs a word (the controllers' tables),
or :func:`evaluate_array` on one bool per input (the oracle's and the checks' evaluation).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from mhpsim.errors import MhpsimError

# Expression tree: tuples, so that it is immutable and easy to print.
#   ("var", "c1") | ("const", True) | ("not", e) | ("and", (e, ...)) | ("or", (e, ...))

_TOKEN = re.compile(r"\s*(?:(?P<name>[A-Za-z_][A-Za-z_0-9@]*)|(?P<int>[0-9]+)|(?P<op>[~!&*|+()=,]))")
_NAME = re.compile(r"^([cdbp])([1-9][0-9]*)$")
_META = re.compile(r"^\s*([A-Za-z_][A-Za-z_0-9-]*)\s*:(.*)$")


class ParseError(MhpsimError):
    pass


@dataclass(frozen=True)
class Equation:
    target: str          # "p3" or "b1"
    expr: tuple          # expression tree
    text: str            # the right-hand side as written
    line: int


#: Deepest nesting of parentheses and negations in one expression, and the longest line.
MAX_DEPTH = 64
MAX_LINE = 10_000


#: A k-of-w vote keeps w - 1 previous readings: windows of at most this many readings.
MAX_WINDOW = 8


class _Parser:
    def __init__(self, text: str, source: str, lineno: int, col0: int, state_names=()):
        self.source, self.lineno = source, lineno
        self.state_names = frozenset(state_names)
        self.depth = 0
        if len(text) > MAX_LINE:
            self.fail(col0, f"expression is {len(text)} characters long; at most {MAX_LINE} are allowed")
        self.toks: list[tuple[str, str, int]] = []  # (kind, value, column)
        pos = 0
        while True:
            while pos < len(text) and text[pos].isspace():
                pos += 1
            if pos >= len(text):
                break
            m = _TOKEN.match(text, pos)
            if not m or m.end() == pos:
                self.fail(col0 + pos, f"unexpected character {text[pos]!r}")
            kind = m.lastgroup
            start = m.start(kind)
            self.toks.append((kind, m.group(kind), col0 + start))
            pos = m.end()
        self.end_col = col0 + len(text)
        self.i = 0

    def fail(self, col: int, msg: str):
        raise ParseError(f"{self.source}:{self.lineno}:{col + 1}: {msg}")

    def peek(self):
        return self.toks[self.i] if self.i < len(self.toks) else ("end", "", self.end_col)

    def take(self):
        t = self.peek()
        self.i += 1
        return t

    def parse(self):
        if not self.toks:
            self.fail(self.end_col, "empty expression")
        e = self.expr()
        kind, val, col = self.peek()
        if kind != "end":
            self.fail(col, f"unexpected {val!r}")
        return e

    def expr(self):
        terms = [self.term()]
        while self.peek()[0] == "op" and self.peek()[1] in "|+":
            self.take()
            terms.append(self.term())
        return terms[0] if len(terms) == 1 else ("or", tuple(terms))

    def _starts_factor(self):
        kind, val, _ = self.peek()
        return kind in ("name", "int") or (kind == "op" and val in "~!(")

    def term(self):
        factors = [self.factor()]
        while True:
            kind, val, _ = self.peek()
            if kind == "op" and val in "&*":
                self.take()
                factors.append(self.factor())
            elif self._starts_factor():
                factors.append(self.factor())
            else:
                break
        return factors[0] if len(factors) == 1 else ("and", tuple(factors))

    def factor(self):
        kind, val, col = self.take()
        if kind == "op" and val in "~!(":
            self.depth += 1
            if self.depth > MAX_DEPTH:
                self.fail(col, f"expression nested deeper than {MAX_DEPTH} levels of '(' and '~'")
            try:
                return self._nested(kind, val, col)
            finally:
                self.depth -= 1
        return self._leaf(kind, val, col)

    def _nested(self, kind, val, col):
        if val in "~!":
            return ("not", self.factor())
        e = self.expr()
        k2, v2, c2 = self.take()
        if not (k2 == "op" and v2 == ")"):
            self.fail(c2, f"expected ')' to close the '(' at column {col + 1}, got {v2 or 'end of line'!r}")
        return e

    def _leaf(self, kind, val, col):
        if kind == "int":
            if val not in ("0", "1"):
                self.fail(col, f"unexpected number {val!r} (the constants are 0 and 1)")
            return ("const", val == "1")
        if kind == "name":
            if val == "vote" and self.peek()[:2] == ("op", "("):
                return self._vote(col)
            if val in self.state_names:
                return ("var", val, col)
            if not _NAME.match(val) or val[0] == "p":
                hint = f", or a state bit: {', '.join(sorted(self.state_names))}" if self.state_names else ""
                self.fail(col, f"unknown name {val!r} (use c1.., d1.., b1..{hint})")
            return ("var", val, col)
        if kind == "end":
            self.fail(col, "expression ends too early")
        self.fail(col, f"unexpected {val!r}")


    def _vote(self, col):
        """vote(x, k, w): at least k of the last w readings of x (this step's included)."""
        self.take()
        kind, x, xcol = self.take()
        if kind != "name" or not (_NAME.match(x) and x[0] != "p" or x in self.state_names):
            self.fail(xcol, f"vote(...) needs a sensor, line or state name first, got {x!r}")
        nums = []
        for what in ("k", "w"):
            k2, v2, c2 = self.take()
            if (k2, v2) != ("op", ","):
                self.fail(c2, f"expected ',' in vote(x, k, w), got {v2 or 'end of line'!r}")
            k3, v3, c3 = self.take()
            if k3 != "int":
                self.fail(c3, f"vote(x, k, w): {what} must be a whole number, got {v3 or 'end of line'!r}")
            nums.append((int(v3), c3))
        k2, v2, c2 = self.take()
        if (k2, v2) != ("op", ")"):
            self.fail(c2, f"expected ')' to close vote(, got {v2 or 'end of line'!r}")
        (k, kc), (w, wc) = nums
        if not 1 <= w <= MAX_WINDOW:
            self.fail(wc, f"vote window w = {w} is out of range (1..{MAX_WINDOW} readings)")
        if not 1 <= k <= w:
            self.fail(kc, f"vote threshold k = {k} must be in 1..w = {w}")
        return ("vote", ("var", x, xcol), k, w, col)


def names_in(expr) -> list[tuple[str, int]]:
    """All (name, column) pairs used in an expression tree (a vote's variable included)."""
    tag = expr[0]
    if tag == "var":
        return [(expr[1], expr[2])]
    if tag == "const":
        return []
    if tag == "not":
        return names_in(expr[1])
    if tag == "vote":
        return names_in(expr[1])
    if tag == "atleast":
        return [n for e in expr[2] for n in names_in(e)]
    return [n for e in expr[1] for n in names_in(e)]


_STATE_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


def state_declaration(value: str, source: str, lineno: int) -> list[tuple[str, bool]]:
    """``state: m1 m2=1 ...`` -> [(name, initial value)] (initial value 0 unless ``=1``)."""
    out = []
    for item in value.replace(",", " ").split():
        name, _, init = item.partition("=")
        if not _STATE_NAME.match(name) or _NAME.match(name) or name == "vote":
            raise ParseError(f"{source}:{lineno}: state name {name!r} must be lower case letters, digits or '_', "
                             "start with a letter, and not be a c/d/b/p name or 'vote'")
        if init not in ("", "0", "1"):
            raise ParseError(f"{source}:{lineno}: initial value of state {name} must be 0 or 1, got {init!r}")
        if any(n == name for n, _ in out):
            raise ParseError(f"{source}:{lineno}: state {name} is declared twice")
        out.append((name, init == "1"))
    return out


def parse_controller_text(text: str, source: str = "<text>"):
    """Parse a controller file into (metadata dict, list of Equation).

    Targets: pumps ``p<i>``, lines ``b<k>`` and next-state equations ``name'`` for the
    state bits declared in a ``state:`` line (which may come anywhere in the file)."""
    meta: dict[str, str] = {}
    eqs: list[Equation] = []
    lines = []
    state_names: list[str] = []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0]
        if not line.strip():
            continue
        m = _META.match(line)
        if m and "=" not in line.split(":", 1)[0] and (m.group(1).lower() == "state" or "=" not in line):
            key = m.group(1).lower()
            if key in meta:
                raise ParseError(f"{source}:{lineno}:1: '{key}:' is given twice")
            meta[key] = m.group(2).strip()
            if key == "state":
                state_names = [n for n, _ in state_declaration(meta[key], source, lineno)]
            continue
        lines.append((lineno, line))
    for lineno, line in lines:
        if "=" not in line:
            col = len(line) - len(line.lstrip())
            raise ParseError(f"{source}:{lineno}:{col + 1}: expected 'p<i> = ...', 'b<k> = ...', \"name' = ...\" "
                             "or 'key: value'")
        lhs, rhs = line.split("=", 1)
        target = lhs.strip()
        tcol = len(lhs) - len(lhs.lstrip())
        tm = _NAME.match(target)
        if target.endswith("'"):
            if target[:-1].strip() not in state_names:
                raise ParseError(f"{source}:{lineno}:{tcol + 1}: {target!r}: {target[:-1].strip()!r} is not a declared "
                                 f"state bit ({'state: ' + ' '.join(state_names) if state_names else 'no state: line'})")
            target = target[:-1].strip() + "'"
        elif not tm or tm.group(1) not in "pb":
            raise ParseError(f"{source}:{lineno}:{tcol + 1}: left side must be a pump p<i>, a line b<k> or a "
                             f"next state name', got {target!r}")
        col0 = len(lhs) + 1
        expr = _Parser(rhs, source, lineno, col0, state_names).parse()
        eqs.append(Equation(target, expr, " ".join(rhs.split()), lineno))
    return meta, eqs


def evaluate(expr, env: dict) -> bool:
    """Direct evaluation of an expression tree on one input (the reference)."""
    tag = expr[0]
    if tag == "var":
        return bool(env[expr[1]])
    if tag == "const":
        return expr[1]
    if tag == "not":
        return not evaluate(expr[1], env)
    if tag == "atleast":
        return sum(bool(evaluate(e, env)) for e in expr[2]) >= expr[1]
    if tag == "and":
        return all(evaluate(e, env) for e in expr[1])
    return any(evaluate(e, env) for e in expr[1])


def evaluate_array(expr, env: dict, shape) -> np.ndarray:
    """Evaluate an expression tree on arrays of bits (used to build truth tables)."""
    tag = expr[0]
    if tag == "var":
        return np.asarray(env[expr[1]], dtype=bool)
    if tag == "const":
        return np.full(shape, expr[1], dtype=bool)
    if tag == "not":
        return ~evaluate_array(expr[1], env, shape)
    if tag == "atleast":
        n = sum(evaluate_array(e, env, shape).astype(np.int64) for e in expr[2])
        return np.asarray(n >= expr[1], dtype=bool) & np.ones(shape, bool)
    return _fold(tag, [evaluate_array(e, env, shape) for e in expr[1]])


def _fold(tag: str, parts: list) -> np.ndarray:
    """The AND (``tag`` "and") or OR of arrays of bits, bools or packed words alike (a new array)."""
    out = parts[0].copy()
    for p in parts[1:]:
        if tag == "and":
            out &= p
        else:
            out |= p
    return out


#: every bit of a packed word set
_ALL = np.uint64(0xFFFFFFFFFFFFFFFF)


def input_words(n_bits: int) -> list:
    """The truth-table inputs of ``n_bits`` variables, packed: entry v is a (W,) uint64 array,
    W = max(1, 2^n_bits / 64), whose bit i & 63 of word i >> 6 is bit v of input i (for
    n_bits < 6 one word, of which the first 2^n_bits bits count)."""
    n_words = max(1, (1 << n_bits) >> 6)
    w = np.arange(n_words, dtype=np.uint64)
    out = []
    for v in range(n_bits):
        if v < 6:
            mask = sum(1 << i for i in range(64) if (i >> v) & 1)
            out.append(np.full(n_words, mask, dtype=np.uint64))
        else:
            out.append(np.where((w >> np.uint64(v - 6)) & np.uint64(1), _ALL, np.uint64(0)))
    return out


def unpack_words(words: np.ndarray, n_bits: int) -> np.ndarray:
    """(2^n_bits,) uint8 0/1: the truth table of packed words (:func:`input_words`' layout)."""
    return np.unpackbits(np.ascontiguousarray(words, dtype="<u8").view(np.uint8), bitorder="little")[: 1 << n_bits]


def evaluate_words(expr, env: dict, n_words: int) -> np.ndarray:
    """Evaluate an expression tree on packed bits, 64 inputs a word: ``env`` maps each name to a
    (n_words,) uint64 array (:func:`input_words`); returns (n_words,) uint64.  The same truth
    table as :func:`evaluate_array` on the unpacked inputs, with a 64th of the memory traffic;
    ``atleast(k: ...)`` by the recurrence "at least r of the first j" (r = 0..k)."""
    tag = expr[0]
    if tag == "var":
        return env[expr[1]]
    if tag == "const":
        return np.full(n_words, _ALL if expr[1] else np.uint64(0), dtype=np.uint64)
    if tag == "not":
        return ~evaluate_words(expr[1], env, n_words)
    if tag == "atleast":
        k = expr[1]
        reach = [np.full(n_words, _ALL, dtype=np.uint64)] + [np.zeros(n_words, np.uint64) for _ in range(max(k, 0))]
        for e in expr[2]:
            p = evaluate_words(e, env, n_words)
            for r in range(len(reach) - 1, 0, -1):
                reach[r] = reach[r] | (reach[r - 1] & p)
        return reach[max(k, 0)]
    if tag not in ("and", "or"):
        raise MhpsimError(f"cannot tabulate a {tag!r} expression")
    return _fold(tag, [evaluate_words(e, env, n_words) for e in expr[1]])


def to_text(expr) -> str:
    """Canonical text of an expression tree (round-trips through the parser)."""
    tag = expr[0]
    if tag == "var":
        return expr[1]
    if tag == "const":
        return "1" if expr[1] else "0"
    if tag == "not":
        inner = expr[1]
        s = to_text(inner)
        return "~" + (s if inner[0] in ("var", "const", "not", "vote") else f"({s})")
    if tag == "vote":
        return f"vote({expr[1][1]}, {expr[2]}, {expr[3]})"
    if tag == "atleast":
        return f"atleast({expr[1]}: {', '.join(to_text(e) for e in expr[2])})"
    if tag == "and":
        return " ".join(to_text(e) if e[0] != "or" else f"({to_text(e)})" for e in expr[1])
    return " | ".join(to_text(e) for e in expr[1])
