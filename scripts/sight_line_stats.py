"""How the sight lines of a non-box robot are decided, step by step, along one recorded trial.

    python scripts/sight_line_stats.py [SHAPE] [CONTROLLER] [--every K]

Records trial 0 of the shapes study's setting for SHAPE (default ``random-1000-s10``) under
CONTROLLER (default ``3d-0sp``), then replays every K-th step (default 5) in NumPy: for each
occludable face with the goal in front of it, its direction-table bin (the engine's binning), and
whether the table decides it (clear: an unmarked bin; blocked: a sure bin beyond the face's far
depth, or beyond the bin's depth) or a traversal must (``kernels.sight_blocked``), and what that
finds. Prints the table's marked fraction and the mean count of each kind a step
(docs/performance.md "Direction tables exact beside the face's plane"). A diagnostic: it reads the
engine's tables and traversal, it is not an independent check.
"""
from __future__ import annotations

import argparse

import numpy as np


def _rotation(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("shape", nargs="?", default="random-1000-s10")
    ap.add_argument("controller", nargs="?", default="3d-0sp")
    ap.add_argument("--every", type=int, default=5)
    a = ap.parse_args(argv)
    if a.every < 1:
        ap.error(f"--every must be at least 1, got {a.every}")
    import sys
    import mhpsim
    from mhpsim.engine import kernels, plan
    from mhpsim.errors import MhpsimError
    from mhpsim.studies import catalog, runner
    try:
        robot, params = runner.resolve_setting(catalog.shape_setting(a.shape))
        ro = mhpsim.rollout(robot, a.controller, params, trials=1, seed=0, stride=1)
    except MhpsimError as e:
        print(f"sight_line_stats.py: {e}", file=sys.stderr)
        raise SystemExit(2)
    sense, geom = plan.sense_tables(robot), plan.geometry(robot)
    O = len(sense.occ_mod)
    if O == 0 or sense.occ_depth.shape[1] == 0:
        raise SystemExit(f"{a.shape}: no direction tables (no occludable face, or too large a robot)")
    nb = int(round(np.sqrt(sense.occ_depth.shape[1])))
    rows = np.arange(O)
    f = sense.occ_face
    ax, fw, geo = f >> 1, (f & 1) == 1, sense.occ_geo
    bit = lambda words, k: ((words[rows, k >> 6] >> (k & 63).astype(np.uint64)) & np.uint64(1)).astype(bool)
    counts = []
    for t in range(0, int(ro.valid[0].sum()), a.every):
        g = _rotation(ro.quat[0, t]).T @ (ro.goal[0, t] - ro.pos[0, t])
        gl = g / geom.module_size + geom.com_lattice
        z = np.where(fw, gl[ax] - geo[:, 0], geo[:, 0] - gl[ax])
        rx, ry = gl[(ax + 1) % 3] - geo[:, 1], gl[(ax + 2) % 3] - geo[:, 2]
        front = z > 0
        zs = np.where(front, z, 1.0)
        fx = np.clip((rx / (np.abs(rx) + zs) + 1) * nb / 2, 0, nb - 0.5)
        fy = np.clip((ry / (np.abs(ry) + zs) + 1) * nb / 2, 0, nb - 0.5)
        k = fy.astype(np.int64) * nb + fx.astype(np.int64)
        marked = bit(sense.occ_bins, k) & front
        sure = np.where(z > sense.occ_far, bit(sense.occ_sure, k), z > sense.occ_depth[rows, k] + 1e-9)
        table_blocked = marked & sure
        traced = np.nonzero(marked & ~sure)[0]
        hit = sum(kernels.sight_blocked(geom.grid, sense.cells[sense.occ_mod[o]], int(f[o]), gl) >= 0 for o in traced)
        counts.append((front.sum(), marked.sum(), table_blocked.sum(), hit, len(traced) - hit))
    m = np.array(counts, float).mean(axis=0)
    words = np.unpackbits(sense.occ_bins.view(np.uint8)).sum()
    print(f"{a.shape} under {a.controller}: {O} occludable faces, {nb} x {nb} bins, "
          f"{words / (O * nb * nb):.3f} of the bins marked; {len(counts)} steps replayed (every {a.every})")
    print(f"a step: {m[0]:.1f} faces with the goal in front, {m[1]:.1f} in a marked bin, {m[2]:.1f} blocked by "
          f"the table, {m[3]:.1f} traversals blocked, {m[4]:.1f} traversals clear")


if __name__ == "__main__":
    main()
