"""Reactive Boolean controllers: parsed from text, compiled to truth tables.

Bit layout of a truth-table index for a controller of dimension N (2N faces) with M
lines: bit ``i`` (0 <= i < 2N) is ``c_{i+1}``, bit ``2N + i`` is ``d_{i+1}``, bit
``4N + k`` is the k-th line in :attr:`BooleanController.line_names` order.

* ``line_table[idx_cd]``: (2^(4N),) uint8 bit mask of the lines a module activates.
* ``pump_table[idx_cd | lines << 4N]``: (2^(4N+M),) uint8 bit mask of its pumps.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from mhpsim.controllers.boolexpr import Equation, ParseError, evaluate_array, names_in, parse_controller_text
from mhpsim.errors import MhpsimError

MAX_LINES = 8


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
    kind = "boolean"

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
    def _input_env(self, n_bits: int) -> dict:
        idx = np.arange(2**n_bits, dtype=np.int64)
        nf = self.n_faces
        env = {}
        for i in range(nf):
            env[f"c{i + 1}"] = (idx >> i) & 1 == 1
            env[f"d{i + 1}"] = (idx >> (nf + i)) & 1 == 1
        for k, ln in enumerate(self.line_names):
            env[ln] = (idx >> (2 * nf + k)) & 1 == 1
        return env

    @cached_property
    def line_table(self) -> np.ndarray:
        n = self.n_cd_bits
        env = self._input_env(n)
        out = np.zeros(2**n, dtype=np.uint8)
        for k, ln in enumerate(self.line_names):
            out |= evaluate_array(self.equations[ln].expr, env, (2**n,)).astype(np.uint8) << k
        out.setflags(write=False)
        return out

    @cached_property
    def pump_table(self) -> np.ndarray:
        n = self.n_cd_bits + self.num_lines
        env = self._input_env(n)
        out = np.zeros(2**n, dtype=np.uint8)
        for i in range(self.n_faces):
            out |= evaluate_array(self.equations[f"p{i + 1}"].expr, env, (2**n,)).astype(np.uint8) << i
        out.setflags(write=False)
        return out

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
        c = self._check(c, self.n_faces, "c")
        d = self._check(d, self.n_faces, "d")
        c, d = np.broadcast_arrays(c, d)
        mask = self.line_table[self._index(c, d)]
        return (mask[..., None] >> np.arange(self.num_lines, dtype=np.uint8)) & 1 == 1

    def pumps(self, c, d, b) -> np.ndarray:
        """Per-module pumps f_p(c, d, b): (..., 2N), (..., 2N), (..., M) -> (..., 2N) bool."""
        c = self._check(c, self.n_faces, "c")
        d = self._check(d, self.n_faces, "d")
        b = self._check(b, self.num_lines, "b") if self.num_lines else np.zeros(np.shape(c)[:-1] + (0,), bool)
        c, d, b = _broadcast_last(c, d, b)
        mask = self.pump_table[self._index(c, d, b)]
        return (mask[..., None] >> np.arange(self.n_faces, dtype=np.uint8)) & 1 == 1

    # ---------------------------------------------------------------- info
    def pump_on_counts(self) -> dict:
        """For each pump, over how many of the 2^(4N+M) inputs it is switched on."""
        t = self.pump_table
        return {f"p{i + 1}": int(((t >> i) & 1).sum()) for i in range(self.n_faces)}

    def describe(self) -> str:
        lines = [f"controller {self.name}: {self.dim}D, {self.num_lines} power line(s)"]
        for key in ("title", "equations", "reference"):
            if key in self.meta:
                lines.append(f"  {key}: {self.meta[key]}")
        n_in = 2 ** (self.n_cd_bits + self.num_lines)
        for ln in self.line_names:
            lines.append(f"  {ln} = {self.equations[ln].text}")
        counts = self.pump_on_counts()
        for i in range(self.n_faces):
            t = f"p{i + 1}"
            lines.append(f"  {t} = {self.equations[t].text}    [on for {counts[t]} of {n_in} inputs]")
        return "\n".join(lines)


def _broadcast_last(*arrays):
    lead = np.broadcast_shapes(*[a.shape[:-1] for a in arrays])
    return [np.broadcast_to(a, lead + a.shape[-1:]) for a in arrays]


def from_text(text: str, source: str = "<text>", name: str | None = None) -> BooleanController:
    """Build a controller from its text; every error names the line and column."""
    meta, eqs = parse_controller_text(text, source)
    dim_s = meta.get("dim")
    if dim_s not in ("2", "3"):
        raise ParseError(f"{source}: needs a 'dim: 2' or 'dim: 3' line, got {dim_s!r}")
    dim = int(dim_s)
    nf = 2 * dim
    by_target: dict[str, Equation] = {}
    for eq in eqs:
        if eq.target in by_target:
            raise ParseError(f"{source}:{eq.line}:1: {eq.target} is defined twice (first on line {by_target[eq.target].line})")
        idx = int(eq.target[1:])
        if eq.target[0] == "p" and idx > nf:
            raise ParseError(f"{source}:{eq.line}:1: pump {eq.target} does not exist in {dim}D (faces 1..{nf})")
        if eq.target[0] == "b" and idx > MAX_LINES:
            raise ParseError(f"{source}:{eq.line}:1: line {eq.target} is out of range (b1..b{MAX_LINES})")
        by_target[eq.target] = eq
    line_names = tuple(sorted((t for t in by_target if t[0] == "b"), key=lambda t: int(t[1:])))
    for i in range(nf):
        if f"p{i + 1}" not in by_target:
            raise ParseError(f"{source}: pump p{i + 1} is not defined (a {dim}D controller defines p1..p{nf})")
    for eq in by_target.values():
        for nm, col in names_in(eq.expr):
            kind, idx = nm[0], int(nm[1:])
            if kind in "cd" and idx > nf:
                raise ParseError(f"{source}:{eq.line}:{col + 1}: {nm} does not exist in {dim}D (faces 1..{nf})")
            if kind == "b":
                if eq.target[0] == "b":
                    raise ParseError(f"{source}:{eq.line}:{col + 1}: line {eq.target} may not depend on a line ({nm}); lines read c and d only")
                if nm not in line_names:
                    raise ParseError(f"{source}:{eq.line}:{col + 1}: {nm} is used but no '{nm} = ...' line defines it")
    return BooleanController(
        name=name or meta.get("name") or Path(source).stem,
        dim=dim,
        line_names=line_names,
        equations=by_target,
        meta=meta,
        source=text,
    )


def load(path) -> BooleanController:
    from mhpsim.fileio import read_text
    text = read_text(path, "controller file", 1 << 20)
    return from_text(text, source=str(path), name=None)
