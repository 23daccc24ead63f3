"""The geometry of a shape that the controllers care about (docs/shapes.md).

* **convex**: a lattice shape is convex exactly when it is a full box;
* **orthogonally convex**: every axis-parallel line meets it in one segment (or not at
  all) — the class for which the MHP group's journal paper proves 2D-0SP reaches the goal;
* **occludable faces**: outer faces some cell lies strictly in front of, so that some goal
  position's sight line from that face passes through the robot (a box has none);
* **hull deficiency**: 1 − V / V_hull, V the robot's volume (area in 2D) and V_hull that
  of the convex hull of its cubes (squares); 0 for a box.  The hull is computed exactly
  in integer arithmetic (incremental hull of the cube corners).
"""
from __future__ import annotations

import numpy as np

from mhpsim.model.robot import FACE_AXIS, FACE_SIGN, Robot


def is_orthoconvex(cells: np.ndarray) -> bool:
    """Every axis-parallel line meets the cells (N, d) in one run of consecutive cells."""
    cells = np.asarray(cells, dtype=np.int64)
    d = cells.shape[1]
    for a in range(d):
        others = [i for i in range(d) if i != a]
        order = np.lexsort([cells[:, a]] + [cells[:, i] for i in others[::-1]])
        c = cells[order]
        same_line = np.all(c[1:, others] == c[:-1, others], axis=1) if others else np.ones(len(c) - 1, bool)
        gaps = same_line & (c[1:, a] - c[:-1, a] > 1)
        if gaps.any():
            return False
    return True


def occludable_faces(robot: Robot) -> int:
    """Outer faces (1..2*dim) with some cell strictly in front of their plane."""
    cells = robot.cells
    lo, hi = cells.min(axis=0), cells.max(axis=0)
    n = 0
    for i in range(robot.n_faces):
        a = int(FACE_AXIS[i])
        ext = ~robot.contact[:, i]
        front = cells[ext, a] < hi[a] if FACE_SIGN[i] > 0 else cells[ext, a] > lo[a]
        if robot.is_box:
            continue
        # a cell strictly in front of the plane and in the face's half-space
        n += int(front.sum())
    return n


def _corners(cells: np.ndarray, dim: int) -> np.ndarray:
    """Integer corners of the cells' cubes (squares), reduced to those that can be on the hull:
    per line along each axis only the two extreme corners."""
    cells = np.asarray(cells, dtype=np.int64)[:, :dim]
    offs = np.stack(np.meshgrid(*[np.arange(2)] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    pts = np.unique((cells[:, None, :] + offs[None]).reshape(-1, dim), axis=0)
    keep = np.zeros(len(pts), bool)
    for a in range(dim):
        others = [i for i in range(dim) if i != a]
        key = pts[:, others]
        order = np.lexsort([pts[:, a]] + [key[:, i] for i in range(len(others))][::-1])
        k = key[order]
        first = np.ones(len(k), bool)
        first[1:] = np.any(k[1:] != k[:-1], axis=1)
        last = np.ones(len(k), bool)
        last[:-1] = first[1:]
        keep[order[first | last]] = True
    return pts[keep]


def _hull_area_2d(p: np.ndarray) -> int:
    """Twice the area of the convex hull of integer points (monotone chain), exact."""
    p = sorted(map(tuple, p.tolist()))
    if len(p) < 3:
        return 0

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    lower, upper = [], []
    for q in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in reversed(p):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    hull = lower[:-1] + upper[:-1]
    return abs(sum(hull[i][0] * hull[(i + 1) % len(hull)][1] - hull[(i + 1) % len(hull)][0] * hull[i][1]
                   for i in range(len(hull))))


def _hull_volume_3d(p: np.ndarray) -> int:
    """Six times the volume of the convex hull of integer points (incremental hull), exact."""
    pts = [tuple(int(v) for v in q) for q in p]

    def orient(a, b, c, d):     # 6 x signed volume of (a, b, c, d); > 0: d above the plane of a, b, c
        ax, ay, az = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        bx, by, bz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
        cx, cy, cz = d[0] - a[0], d[1] - a[1], d[2] - a[2]
        return ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
    # an initial tetrahedron
    a = pts[0]
    b = next((q for q in pts if q != a), None)
    if b is None:
        return 0
    c = next((q for q in pts if any(((b[i] - a[i]) * (q[j] - a[j]) - (b[j] - a[j]) * (q[i] - a[i])) != 0
                                    for i in range(3) for j in range(3))), None)
    if c is None:
        return 0
    d = next((q for q in pts if orient(a, b, c, q) != 0), None)
    if d is None:
        return 0
    if orient(a, b, c, d) > 0:
        b, c = c, b                      # faces oriented so that the inside is below each
    faces = {(a, b, c), (a, d, b), (b, d, c), (c, d, a)}
    for q in pts:
        visible = [f for f in faces if orient(f[0], f[1], f[2], q) > 0]
        if not visible:
            continue
        edges = {}
        for f in visible:
            for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
                edges[e] = edges.get(e, 0) + 1
        horizon = [e for e in edges if (e[1], e[0]) not in edges]
        faces.difference_update(visible)
        for u, v in horizon:
            faces.add((u, v, q))
    o = (0, 0, 0)
    return abs(sum(orient(o, f[0], f[1], f[2]) for f in faces))


def hull_volume(robot: Robot) -> float:
    """Volume (area in 2D) of the convex hull of the robot's cubes, in module units."""
    pts = _corners(robot.cells, robot.dim)
    if robot.dim == 2:
        return _hull_area_2d(pts) / 2.0
    return _hull_volume_3d(pts) / 6.0


def describe(robot: Robot) -> dict:
    """The geometry record of ``mhpsim shapes show`` and of the shapes study."""
    cells = robot.cells[:, :robot.dim]
    hv = hull_volume(robot)
    return {
        "name": robot.name, "dim": robot.dim, "modules": int(robot.n_modules),
        "extent": [int(v) for v in robot.extent[:robot.dim]],
        "convex": bool(robot.is_box),
        "orthoconvex": bool(is_orthoconvex(cells)),
        "occludable_faces": occludable_faces(robot),
        "outer_faces": int(robot.ext_active.sum()),
        "hull_volume": hv,
        "hull_deficiency": float(1.0 - robot.n_modules / hv) if hv > 0 else 0.0,
    }
