"""Lattice robots: which cells are occupied, and everything that follows from that.

A :class:`Robot` is the fixed description of one modular robot: a set of occupied
cells of the cubic lattice (3D) or of the square lattice (2D), the module size ``s``
and, derived from those, the rigid-body properties (mass, centre of mass, inertia
tensor) and the external faces (centre, normal, area) that sense, pump and feel drag.

Conventions (docs/model.md §2)
---------------------
* Cell ``(i, j, k)`` occupies ``[i, i+1] x [j, j+1] x [k, k+1]`` in lattice units
  (multiply by ``s`` for cm).  2D robots are one layer thick: every cell has ``k = 0``.
* Body frame: origin at the centre of mass, axes along the lattice axes X1, X2, X3.
* Faces are numbered 1..6 as in the paper: face ``2j-1`` has outward normal ``-Xj``,
  face ``2j`` has ``+Xj``.  In arrays face ``i`` is index ``i - 1``.  A 2D robot has
  faces 1-4 for sensing and actuation; its faces 5 and 6 (the top and bottom of the
  layer) exist geometrically but never sense, pump, or (in planar motion) feel drag.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from mhpsim.errors import MhpsimError

RHO = 1.0  # g/cm^3, density of the fluid and of the modules (docs/model.md)
#: Most modules a robot may have (a 100^3 box; docs/model.md "Limits").
MAX_MODULES = 1_000_000
#: Largest lattice coordinate span of a shape along an axis, and largest bounding-box
#: volume in cells (occupancy grids are allocated over the bounding box: 2^27 cells = 128 MiB).
MAX_SPAN = 4096
MAX_GRID = 1 << 27

#: Outward unit normal of face index 0..5 (faces 1..6).
FACE_NORMALS = np.array(
    [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], dtype=np.int64
)
#: Lattice axis (0, 1, 2) of face index 0..5.
FACE_AXIS = np.array([0, 0, 1, 1, 2, 2])
#: Sign (-1 or +1) of the outward normal of face index 0..5 along its axis.
FACE_SIGN = np.array([-1, 1, -1, 1, -1, 1])


@dataclass(frozen=True, eq=False)
class Robot:
    """A rigid lattice robot.  Never changes during a trial.

    Attributes
    ----------
    cells : (N, 3) int64
        Occupied lattice cells, in a canonical order (sorted by z, then y, then x).
    dim : int
        2 (square lattice, one layer) or 3 (cubic lattice).
    module_size : float
        Side ``s`` of a module in cm.
    name : str
        Human-readable label, e.g. ``"10x10x10"``.

    Derived values are cached properties; see their docstrings for shapes.
    """

    cells: np.ndarray
    dim: int
    module_size: float = 1.0
    name: str = field(default="")

    # ------------------------------------------------------------------ build
    def __post_init__(self):
        if isinstance(self.dim, bool) or self.dim not in (2, 3):
            raise MhpsimError(f"dimension must be 2 or 3, got {self.dim!r}")
        s = self.module_size
        if isinstance(s, bool) or not (isinstance(s, (int, float, np.floating)) and np.isfinite(s) and s > 0):
            raise MhpsimError(f"module size must be a positive finite number, got {s!r}")
        if not 1e-6 <= s <= 1e6:
            raise MhpsimError(f"module size must be in [1e-6, 1e6] cm, got {s!r}")
        cells = np.asarray(self.cells)
        if cells.size == 0:
            raise MhpsimError("robot shape is empty: it needs at least one module")
        if cells.ndim != 2 or cells.shape[1] not in (2, 3):
            raise MhpsimError(f"cells must be an (N, 2) or (N, 3) integer array, got shape {cells.shape}")
        if len(cells) > MAX_MODULES:
            raise MhpsimError(f"robot has {len(cells)} modules; the limit is {MAX_MODULES}")
        if cells.dtype == object or not (np.issubdtype(cells.dtype, np.integer) or np.issubdtype(cells.dtype, np.floating)):
            raise MhpsimError("cell coordinates must be integers")
        if not np.issubdtype(cells.dtype, np.integer):
            if not np.all(np.isfinite(cells)) or not np.all(cells == np.round(cells)):
                raise MhpsimError("cell coordinates must be integers")
        if np.abs(cells.astype(float)).max() > 2.0**52:
            raise MhpsimError(f"cell coordinates must be below 2^52 in magnitude, got {np.abs(cells.astype(float)).max():.4g}")
        cells = cells.astype(np.int64)
        if cells.shape[1] == 2:
            cells = np.concatenate([cells, np.zeros((len(cells), 1), np.int64)], axis=1)
        if self.dim == 2 and np.any(cells[:, 2] != cells[0, 2]):
            raise MhpsimError("a 2D robot must be a single layer (all cells with the same z)")
        cells = cells - cells.min(axis=0)
        span = cells.max(axis=0) + 1
        if span.max() > MAX_SPAN:
            raise MhpsimError(f"shape spans {int(span.max())} cells along an axis; the limit is {MAX_SPAN}")
        if int(np.prod(span.astype(object))) > MAX_GRID:
            raise MhpsimError(f"shape's bounding box {'x'.join(str(int(v)) for v in span)} has more than {MAX_GRID} "
                              f"cells (the limit)")
        order = np.lexsort((cells[:, 0], cells[:, 1], cells[:, 2]))
        cells = cells[order]
        dup = np.nonzero(np.all(cells[1:] == cells[:-1], axis=1))[0]
        if len(dup):
            raise MhpsimError(f"cell {tuple(int(v) for v in cells[dup[0]])} is listed twice")
        cells.setflags(write=False)
        object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "module_size", float(s))
        if not self.name:
            object.__setattr__(self, "name", "x".join(str(int(v)) for v in self.extent) if self.is_box else f"shape{len(cells)}")
        if not self.is_box:
            _check_connected(cells, self.neighbours)

    @classmethod
    def _canonical(cls, cells: np.ndarray, dim: int, module_size: float, name: str) -> "Robot":
        """A robot from cells already in canonical order, unique, at the origin and connected
        (a box): the checks that cannot fail are skipped."""
        s = module_size
        if not (isinstance(s, (int, float, np.floating)) and not isinstance(s, bool) and np.isfinite(s) and s > 0):
            raise MhpsimError(f"module size must be a positive finite number, got {s!r}")
        if not 1e-6 <= s <= 1e6:
            raise MhpsimError(f"module size must be in [1e-6, 1e6] cm, got {s!r}")
        obj = object.__new__(cls)
        cells.setflags(write=False)
        object.__setattr__(obj, "cells", cells)
        object.__setattr__(obj, "dim", dim)
        object.__setattr__(obj, "module_size", float(s))
        object.__setattr__(obj, "name", name)
        return obj

    # ------------------------------------------------------------ topology
    @property
    def n_modules(self) -> int:
        return len(self.cells)

    @property
    def n_faces(self) -> int:
        """Faces per module that sense and pump: 2*dim."""
        return 2 * self.dim

    @cached_property
    def extent(self) -> np.ndarray:
        """(3,) int: bounding-box size in modules (a1, a2, a3); a3 = 1 in 2D."""
        return self.cells.max(axis=0) + 1

    @cached_property
    def is_box(self) -> bool:
        """True iff the robot fills its bounding box (the convex case)."""
        return int(np.prod(self.extent)) == self.n_modules

    @cached_property
    def neighbours(self) -> np.ndarray:
        """(N, 6) int: index of the module joined at each face, -1 where none.

        Index arithmetic on a padded grid of module indices (no per-cell lookups)."""
        ext = self.extent
        grid = np.full(tuple(ext + 2), -1, dtype=np.int64)
        c = self.cells + 1
        grid[c[:, 0], c[:, 1], c[:, 2]] = np.arange(self.n_modules)
        out = np.empty((self.n_modules, 6), dtype=np.int64)
        for f in range(6):
            sh = c + FACE_NORMALS[f]
            out[:, f] = grid[sh[:, 0], sh[:, 1], sh[:, 2]]
        out.setflags(write=False)
        return out

    @cached_property
    def contact(self) -> np.ndarray:
        """(N, 2*dim) bool: contact sensor bits c_i (docs/model.md §3)."""
        c = self.neighbours[:, : self.n_faces] >= 0
        c.setflags(write=False)
        return c

    # ------------------------------------------------------------ mass
    @cached_property
    def com_lattice(self) -> np.ndarray:
        """(3,) float: centre of mass in lattice units (cell corners at integers)."""
        return self.cells.mean(axis=0) + 0.5

    @cached_property
    def centres(self) -> np.ndarray:
        """(N, 3) float: module centres in the body frame, cm."""
        return (self.cells + 0.5 - self.com_lattice) * self.module_size

    @property
    def module_mass(self) -> float:
        return RHO * self.module_size**3

    @property
    def mass(self) -> float:
        """Total mass in g."""
        return self.module_mass * self.n_modules

    @cached_property
    def inertia(self) -> np.ndarray:
        """(3, 3): inertia tensor about the centre of mass, body frame, g cm^2.

        Each module is a uniform cube (own inertia m s^2/6 on the diagonal) moved to its
        centre by the parallel-axis theorem.
        """
        m, s, r = self.module_mass, self.module_size, self.centres
        own = self.n_modules * m * s * s / 6.0 * np.eye(3)
        shift = m * ((r * r).sum() * np.eye(3) - r.T @ r)
        return own + shift

    @cached_property
    def inertia_inv(self) -> np.ndarray:
        return np.linalg.inv(self.inertia)

    # ------------------------------------------------------------ external faces
    @cached_property
    def _external(self):
        mod, face = np.nonzero(self.neighbours < 0)  # geometry: all six directions
        return mod, face

    @property
    def ext_module(self) -> np.ndarray:
        """(F,) int: module of each external face (all six directions, 2D included)."""
        return self._external[0]

    @property
    def ext_face(self) -> np.ndarray:
        """(F,) int: face index 0..5 of each external face."""
        return self._external[1]

    @cached_property
    def ext_normal(self) -> np.ndarray:
        """(F, 3) float: outward unit normal of each external face, body frame."""
        return FACE_NORMALS[self.ext_face].astype(float)

    @cached_property
    def ext_centre(self) -> np.ndarray:
        """(F, 3) float: centre of each external face, body frame, cm."""
        return self.centres[self.ext_module] + 0.5 * self.module_size * self.ext_normal

    @cached_property
    def ext_active(self) -> np.ndarray:
        """(F,) bool: external faces that have a sensor and a pump (faces 1..2*dim)."""
        return self.ext_face < self.n_faces

    @property
    def face_area(self) -> float:
        return self.module_size**2

    @cached_property
    def is_edge_cell(self) -> np.ndarray:
        """(N,) bool: modules with at least one external face."""
        return np.any(self.neighbours < 0, axis=1)

    # ------------------------------------------------------------ extents
    @cached_property
    def half_extent(self) -> np.ndarray:
        """(3,) float: half-size of the bounding box, cm (for a box: a_j s / 2)."""
        return 0.5 * self.extent * self.module_size

    @cached_property
    def bbox_body(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi): corners of the bounding box in the body frame, cm."""
        lo = -self.com_lattice * self.module_size
        return lo, lo + self.extent * self.module_size

    @cached_property
    def bounding_radius(self) -> float:
        """Largest distance from the centre of mass to any point of the robot, cm.

        For a box this is the half-diagonal of docs/model.md "Trials".  In 2D only the
        in-plane part counts (the robot and goal share the plane z = 0).  Per cell, the
        farthest corner is the far end on every axis.
        """
        k = 2 if self.dim == 2 else 3
        if self.is_box:
            return float(np.sqrt(((0.5 * self.extent[:k]) ** 2).sum()) * self.module_size)
        lo = self.cells[:, :k] - self.com_lattice[:k]
        far = np.maximum(np.abs(lo), np.abs(lo + 1.0))
        return float(np.sqrt((far * far).sum(axis=1).max()) * self.module_size)

    @cached_property
    def occupancy(self) -> np.ndarray:
        """(a1, a2, a3) bool grid of occupied cells."""
        grid = np.zeros(tuple(self.extent), dtype=bool)
        grid[tuple(self.cells.T)] = True
        grid.setflags(write=False)
        return grid

    def describe(self) -> str:
        kind = "box" if self.is_box else "shape"
        return (f"{self.dim}D {kind} {self.name}: {self.n_modules} modules of {self.module_size:g} cm, "
                f"mass {self.mass:g} g, {int(self.ext_active.sum())} external (actuated) faces")


def _check_connected(cells: np.ndarray, neighbours: np.ndarray) -> None:
    seen = _reached_from_first(np.ascontiguousarray(neighbours))
    if not seen.all():
        lone = tuple(int(v) for v in cells[np.argmin(seen)])
        raise MhpsimError(
            f"robot shape is disconnected: cell {lone} is not joined face-to-face to cell "
            f"{tuple(int(v) for v in cells[0])}"
        )


def _reached_from_first(neighbours: np.ndarray) -> np.ndarray:
    from mhpsim.model._graph import reached_from_first
    return reached_from_first(neighbours)


# ---------------------------------------------------------------- constructors
def box(size, module_size: float = 1.0) -> Robot:
    """An ``a1 x a2`` (2D) or ``a1 x a2 x a3`` (3D) box of modules (at most :data:`MAX_MODULES`)."""
    size = tuple(size)
    if len(size) not in (2, 3):
        raise MhpsimError(f"size needs 2 (2D) or 3 (3D) numbers, got {len(size)}: {size}")
    for a in size:
        if isinstance(a, bool) or not (isinstance(a, (int, np.integer)) and a >= 1):
            raise MhpsimError(f"size must be positive integers, got {a!r}")
    n = 1
    for a in size:
        n *= int(a)
    if n > MAX_MODULES:
        raise MhpsimError(f"size {'x'.join(map(str, size))} has {n} modules; the limit is {MAX_MODULES}")
    a1, a2 = int(size[0]), int(size[1])
    a3 = int(size[2]) if len(size) == 3 else 1
    # canonical order (sorted by z, then y, then x): x varies fastest
    z, y, x = np.indices((a3, a2, a1)).reshape(3, -1)
    cells = np.stack([x, y, z], axis=1).astype(np.int64)
    return Robot._canonical(cells, dim=len(size), module_size=module_size, name="x".join(str(a) for a in size))


def load_shape(path, module_size: float = 1.0) -> Robot:
    """Load a robot shape from a ``.json`` or text file (see docs/shapes.md).

    JSON: ``{"dim": 2|3, "cells": [[x, y(, z)], ...], "name": "..."}``.

    Text: rows of ``X`` (module) and ``.`` (empty); the first row is the highest y.
    Layers (z = 0, 1, ...) are separated by a line ``---``.  ``#`` starts a comment.
    A ``dim: 3`` line makes a single layer a 3D robot (default: 2D for one layer).
    """
    from mhpsim.fileio import read_text
    p = Path(path)
    text = read_text(path, "shape file")
    name = p.stem
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise MhpsimError(f"{path}: not valid JSON (line {e.lineno}, column {e.colno}): {e.msg}") from None
        except RecursionError:
            raise MhpsimError(f"{path}: JSON nested too deeply") from None
        if not isinstance(data, dict) or "cells" not in data:
            raise MhpsimError(f"{path}: JSON shape needs an object with a 'cells' list")
        cells = data["cells"]
        if not isinstance(cells, list) or not all(
            isinstance(c, list) and len(c) in (2, 3) and all(isinstance(v, int) and not isinstance(v, bool) for v in c)
            for c in cells
        ):
            raise MhpsimError(f"{path}: 'cells' must be a list of [x, y] or [x, y, z] integer lists")
        dims = {len(c) for c in cells}
        if len(dims) > 1:
            raise MhpsimError(f"{path}: cells mix 2 and 3 coordinates")
        dim = data.get("dim", 3 if dims == {3} else 2)
        if dim not in (2, 3):
            raise MhpsimError(f"{path}: 'dim' must be 2 or 3, got {dim!r}")
        arr = np.array(cells, dtype=np.int64).reshape(-1, dims.pop() if dims else 3)
        return Robot(arr, dim=dim, module_size=module_size, name=str(data.get("name", name)))
    return parse_shape_text(text, module_size=module_size, name=name, source=str(path))


def parse_shape_text(text: str, module_size: float = 1.0, name: str = "shape", source: str = "<text>") -> Robot:
    """Parse the text shape format of :func:`load_shape`."""
    layers: list[list[tuple[int, str]]] = [[]]
    dim = None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip():
            continue
        stripped = line.strip()
        if stripped.lower().startswith("dim:"):
            val = stripped[4:].strip()
            if val not in ("2", "3"):
                raise MhpsimError(f"{source}:{lineno}: dim must be 2 or 3, got {val!r}")
            dim = int(val)
            continue
        if stripped == "---":
            layers.append([])
            continue
        for col, ch in enumerate(line, 1):
            if ch not in "Xx. ":
                raise MhpsimError(f"{source}:{lineno}:{col}: unexpected character {ch!r} (use X for a module, . for empty)")
        layers[-1].append((lineno, line))
    layers = [l for l in layers if l]
    if not layers:
        raise MhpsimError(f"{source}: robot shape is empty: it needs at least one module")
    cells = []
    for z, rows in enumerate(layers):
        height = len(rows)
        for r, (_, line) in enumerate(rows):
            for x, ch in enumerate(line):
                if ch in "Xx":
                    cells.append((x, height - 1 - r, z))
    if dim is None:
        dim = 3 if len(layers) > 1 else 2
    if dim == 2 and len(layers) > 1:
        raise MhpsimError(f"{source}: a 2D shape must have a single layer, got {len(layers)}")
    if not cells:
        raise MhpsimError(f"{source}: robot shape is empty: it needs at least one module")
    return Robot(np.array(cells, dtype=np.int64), dim=dim, module_size=module_size, name=name)
