"""The direction tables of non-box robots (engine/visibility.py) against the voxel traversal.

A table verdict must never contradict the traversal it spares (CLEAR where a cell blocks the
sight line, BLOCKED where none does), and trials must be identical with the tables and with
tables that decide nothing (every face traced, as the engine ran before they existed).
"""
import numpy as np
import pytest
from numba import njit

from mhpsim import controllers
from mhpsim.engine import kernels, visibility
from mhpsim.engine.plan import Plan, sense_tables
from mhpsim.engine.trials import initial_quaternions
from mhpsim.model import library
from mhpsim.model.params import Params
from mhpsim.model.polycube import random_polycube


@njit(cache=False)
def _verdicts(sense, geom, gls, nb, out):
    """out[verdict, traversal blocked] counts over every goal (G, 3) and occludable face in front."""
    for i in range(gls.shape[0]):
        gl = gls[i]
        for o in range(sense.occ_mod.shape[0]):
            cell = sense.cells[sense.occ_mod[o]]
            f = sense.occ_face[o]
            ax = f >> 1
            z = gl[ax] - (cell[ax] + 1) if f & 1 else cell[ax] - gl[ax]
            if not z > 0.0:
                continue
            v = kernels.sight_table(sense, nb, o, z, gl[(ax + 1) % 3] - (cell[(ax + 1) % 3] + 0.5), gl[(ax + 2) % 3] - (cell[(ax + 2) % 3] + 0.5))
            out[v, 1 if kernels.sight_blocked(geom.grid, cell, f, gl) >= 0 else 0] += 1


def _goals(cells, rng, n):
    lo, hi = cells.min(0), cells.max(0) + 1
    near = rng.uniform(lo - 3, hi + 3, (n, 3))
    far = (lo + hi) / 2 + rng.normal(size=(n, 3)) * 10 * (hi - lo).max()
    # on lattice planes, edges and corners, and at face centres' heights: the traversal's tie cases
    snapped = np.round(rng.uniform(lo - 2, hi + 2, (n, 3)) * 2) / 2
    return np.ascontiguousarray(np.concatenate([near, far, snapped]))


SHAPES = ["cup", "hollow-box", "ring", "comb", "tunnel-box", "stairs", "l"]


@pytest.mark.parametrize("name", SHAPES + ["random-300-s7", "random-150-s2"])
def test_table_verdicts_agree_with_the_traversal(name):
    robot = (random_polycube(int(name.split("-")[1]), seed=int(name.split("s")[-1]))
             if name.startswith("random") else library.load(name))
    ctl = controllers.get("3d-0sp")
    plan = Plan(robot, ctl, Params())
    out = np.zeros((3, 2), np.int64)
    nb = int(round(np.sqrt(plan.sense.occ_depth.shape[1])))
    assert nb in visibility.BIN_CHOICES
    _verdicts(plan.sense, plan.geometry, _goals(plan.sense.cells, np.random.default_rng(1), 300), nb, out)
    assert out[kernels.CLEAR, 1] == 0, f"{name}: the table says clear where a cell blocks ({out.tolist()})"
    assert out[kernels.BLOCKED, 0] == 0, f"{name}: the table says blocked where nothing blocks ({out.tolist()})"
    # and it is worth having: it decides a good part of the sight lines, both ways
    decided = out[kernels.CLEAR, 0] + out[kernels.BLOCKED, 1]
    assert decided > 0.3 * out.sum() and out[kernels.CLEAR, 0] > 0 and out[kernels.BLOCKED, 1] > 0, out.tolist()


def test_a_box_has_no_tables_and_a_huge_shape_traces_every_face(monkeypatch):
    assert sense_tables(library.load("box-6")).occ_bins.shape[0] == 0
    robot = random_polycube(60, seed=4)
    faces = (np.array([0, 1]), np.array([0, 1]))
    marks, sure, far, depth = visibility.visibility_tables(robot.cells, *faces)
    size = marks.nbytes + sure.nbytes + far.nbytes + depth.nbytes
    assert marks.shape == sure.shape == (2, 64) and depth.shape == (2, 64 ** 2)   # the finest bins that fit
    assert depth.dtype == np.float32 and size == visibility.table_bytes(2, 64) <= 2 * 17_500
    monkeypatch.setattr(visibility, "MAX_TABLE_BYTES", visibility.table_bytes(2, 64) - 1)
    marks, sure, far, depth = visibility.visibility_tables(robot.cells, *faces)   # 64 bins do not fit: 32
    size = marks.nbytes + sure.nbytes + far.nbytes + depth.nbytes
    assert marks.shape == (2, 16) and depth.shape == (2, 32 ** 2) and size <= 2 * 4400
    monkeypatch.undo()
    for limit, value in (("MAX_PAIRS", 10), ("MAX_TABLE_BYTES", 8000)):
        monkeypatch.setattr(visibility, limit, value)
        marks, sure, far, depth = visibility.visibility_tables(robot.cells, *faces)
        assert marks.shape == sure.shape == (2, 0) and depth.shape == (2, 0), limit      # nothing allocated
        monkeypatch.undo()


@pytest.mark.parametrize("name", ["cup", "random-300-s7"])
def test_sure_bits_and_far_depth_summarise_the_depths(name):
    """The sure bits are the bins with a finite depth, and beyond a face's far depth every one of
    them is blocked by the kernels' own comparison (depth + 1e-9 in float64); the far depth is the
    least such value (no goal is called blocked that its bin's depth would leave undecided)."""
    robot = (random_polycube(300, seed=7) if name.startswith("random") else library.load(name))
    s = sense_tables(robot)
    nb = int(round(np.sqrt(s.occ_depth.shape[1])))
    k = np.arange(nb * nb)
    bits = (s.occ_sure[:, k >> 6] >> (k & 63).astype(np.uint64)) & np.uint64(1)
    finite = np.isfinite(s.occ_depth)
    np.testing.assert_array_equal(bits == 1, finite)
    assert not (finite & ((s.occ_bins[:, k >> 6] >> (k & 63).astype(np.uint64)) & np.uint64(1) == 0)).any()
    thr = np.where(finite, s.occ_depth.astype(np.float64) + 1e-9, -np.inf)
    has = finite.any(axis=1)
    assert has.sum() > 0.2 * len(has)
    np.testing.assert_array_equal(s.occ_far[has], thr[has].max(axis=1))
    assert (s.occ_far[~has] == 0).all()


@pytest.mark.parametrize("name,ctl_name", [("cup", "3d-5sp"), ("random-120-s3", "3d-0sp"), ("comb", "3d-2sp")])
def test_trials_identical_without_the_tables(name, ctl_name):
    robot = (random_polycube(int(name.split("-")[1]), seed=int(name.split("s")[-1]))
             if name.startswith("random") else library.load(name))
    ctl = controllers.get(ctl_name)
    p = Params(distance=4 * robot.bounding_radius, duration=150.0)
    idx = np.arange(6)
    q0 = initial_quaternions(robot, 5, idx)
    with_tables = Plan(robot, ctl, p)
    blind = Plan(robot, ctl, p)
    O = len(blind.sense.occ_mod)
    blind.sense = blind.sense._replace(occ_bins=np.zeros((O, 0), np.uint64), occ_sure=np.zeros((O, 0), np.uint64),
                                       occ_depth=np.zeros((O, 0), np.float32))
    a, _ = with_tables.run(5, idx, q0, threads=1)
    b, _ = blind.run(5, idx, q0, threads=1)
    for field in ("done_step", "reached", "final_dist", "pump_count", "final_g", "status"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_a_bin_is_met_where_a_point_of_the_cube_looks_through_it_and_not_far_from_it():
    """visibility._meets against sampled points: wherever a sampled point of the box has its direction
    in the bin, the bin is met (the marking stays conservative); and a cell beside the plane (depths
    from 0) far out along +x does not meet a bin of directions along +y (its bounding rectangle does)."""
    rng = np.random.default_rng(3)
    edges = np.array([-np.inf, -4.0, -1.0, -0.25, 0.0, 0.3, 1.0, 3.0, 31.0, np.inf])
    for _ in range(300):
        x0, y0 = rng.integers(-6, 6, 2) - 0.5
        z0 = float(rng.choice([0.0, 0.0, 1.0, 3.0]))
        pts = np.column_stack([rng.uniform(x0, x0 + 1, 4000), rng.uniform(y0, y0 + 1, 4000), rng.uniform(z0, z0 + 1, 4000)])
        pts = pts[pts[:, 2] > 0]
        tx, ty = pts[:, 0] / pts[:, 2], pts[:, 1] / pts[:, 2]
        for i in range(len(edges) - 1):
            for j in range(len(edges) - 1):
                seen = ((tx >= edges[i]) & (tx <= edges[i + 1]) & (ty >= edges[j]) & (ty <= edges[j + 1])).any()
                if seen:
                    assert visibility._meets(edges[i], edges[i + 1], edges[j], edges[j + 1], x0, x0 + 1, y0, y0 + 1, z0, z0 + 1)
    assert not visibility._meets(-0.25, 0.3, 3.0, 31.0, 7.5, 8.5, -0.5, 0.5, 0.0, 1.0)
    assert visibility._meets(7.0, 31.0, -1.0, 1.0, 7.5, 8.5, -0.5, 0.5, 0.0, 1.0)


@njit(cache=False, _nrt=False)
def _inputs_along(sense, geom, work, goals, fresh, inputs, codes):
    """inputs[b, m]: module m's input index (its class's unless a blocked sight line makes it an
    exception) at body-frame goal b, from ``kernels.occlusion_exceptions`` called goal after goal
    as a trial's steps call it: with the rank code, so that the candidate list and the direction
    tables' entries carry over from step to step, or (``fresh``) with -1 and no entry known, every
    list and entry anew.  codes[b]: the rank code at goal b."""
    for b in range(goals.shape[0]):
        code = kernels.plane_ranks(sense, goals[b], work.ranks)
        codes[b] = code
        kernels.class_inputs(sense, work.ranks, work.cls_idx)
        if fresh:
            for s in range(work.occ_kbin.shape[0]):
                for o in range(work.occ_kbin.shape[2]):
                    work.occ_kbin[s, 0, o] = -1     # no table entry known
        n = kernels.occlusion_exceptions(sense, geom, goals[b], work.cls_idx, work, 0, -1 if fresh else code)
        for m in range(inputs.shape[1]):
            mi = work.mod_idx[m]
            inputs[b, m] = mi if mi >= 0 else work.cls_idx[sense.mod_class[m]]
        for i in range(n):
            m = work.exc_list[i]
            work.mod_idx[m] = -1
            work.exc_count[sense.mod_class[m]] = 0


@pytest.mark.parametrize("name", ["random-300-s7", "cup"])
def test_sight_lines_step_after_step_equal_those_computed_afresh(name):
    """The table entries kept from one step to the next (``kernels.table_entries``) and the candidate
    list kept while the rank code stays give every module the inputs that a fresh evaluation gives,
    along a goal that turns slowly around the robot (the candidate list changes with the rank code
    many times on the way: a kept entry must never be read for another face)."""
    from mhpsim.engine.plan import new_work
    from mhpsim.model import rotation
    robot = random_polycube(300, seed=7) if name.startswith("random") else library.load(name)
    plan = Plan(robot, controllers.get("3d-0sp"), Params())
    axis = np.array([0.3, 0.8, 0.52]) / np.linalg.norm([0.3, 0.8, 0.52])
    ang = np.radians(0.25) * np.arange(4000)
    quat = np.column_stack([np.cos(ang / 2), np.sin(ang / 2)[:, None] * axis])
    goals = np.ascontiguousarray(rotation.apply_t(rotation.matrix(quat), np.tile([85.5, 0.0, 0.0], (len(ang), 1))))
    kept, fresh = (np.zeros((len(goals), robot.n_modules), np.int64) for _ in range(2))
    codes = np.zeros(len(goals), np.int64)
    _inputs_along(plan.sense, plan.geometry, new_work(robot, plan.sense), goals, False, kept, codes)
    _inputs_along(plan.sense, plan.geometry, new_work(robot, plan.sense), goals, True, fresh, codes)
    assert (np.diff(codes) != 0).sum() > 10         # the rank code (and the candidate list) changes on the way
    assert (kept != kept[:, :1]).any()              # not trivially equal: inputs differ between modules
    np.testing.assert_array_equal(kept, fresh)


@njit(cache=False)
def _slab_tests(cells, faces, gls, boxes, out):
    """out[i] = kernels.segment_meets_cell of case i, its cell given as kernels.cell_word."""
    for i in range(cells.shape[0]):
        w = kernels.cell_word(boxes[i, 0], boxes[i, 1], boxes[i, 2])
        out[i] = kernels.segment_meets_cell(cells[i], faces[i], gls[i], w)


def _meets_exactly(cell, face, gl, box):
    """Whether the segment from the sensor of (cell, face) to gl, t in (0, 1], meets the closed unit cube at
    box, in exact rational arithmetic (None: within 1e-9 of grazing it, where rounding may decide)."""
    from fractions import Fraction as Fr
    p = [Fr(int(c)) + Fr(1, 2) for c in cell]
    p[face >> 1] += Fr(1, 2) if face & 1 else Fr(-1, 2)
    lo, hi = Fr(0), Fr(1)
    for j in range(3):
        d = Fr(float(gl[j])) - p[j]
        a, b = Fr(int(box[j])), Fr(int(box[j])) + 1
        if d == 0:
            if not a <= p[j] <= b:
                return False
            continue
        t1, t2 = sorted(((a - p[j]) / d, (b - p[j]) / d))
        lo, hi = max(lo, t1), min(hi, t2)
    if abs(hi - lo) < Fr(1, 10**9) or abs(hi) < Fr(1, 10**9):
        return None
    return lo <= hi and hi > 0


def test_the_witness_slab_test_reads_its_cell_back_from_the_cell_word():
    """``segment_meets_cell`` of a cell given as ``cell_word`` (the traversal's witness, kept from step to
    step) is the exact segment-cube test of that cell, for coordinates up to 2^21 - 1 (every field of
    the word): a cell read back wrong would keep a sight line blocked by a cell that is not there."""
    rng = np.random.default_rng(5)
    n = 4000
    top = (1 << kernels.CELL_BITS) - 1
    base = rng.integers(0, top - 8, (n, 3))
    base[: n // 4] = top - 8                    # the top of every field
    cells = base + rng.integers(0, 3, (n, 3))
    boxes = base + rng.integers(0, 4, (n, 3))
    faces = rng.integers(0, 6, n)
    gls = (base + rng.uniform(-4.0, 8.0, (n, 3))).astype(np.float64)
    # half of them aimed through (or near) the cube: the goal beyond a point about its centre
    sensor = cells + 0.5
    sensor[np.arange(n), faces >> 1] += np.where(faces & 1, 0.5, -0.5)
    aim = boxes + 0.5 + rng.uniform(-0.8, 0.8, (n, 3))
    half = np.arange(n) % 2 == 0
    gls[half] = (sensor + (aim - sensor) * rng.uniform(0.8, 3.0, (n, 1)))[half]
    out = np.zeros(n, np.bool_)
    _slab_tests(cells, faces, gls, boxes, out)
    checked = met = 0
    for i in range(n):
        want = _meets_exactly(cells[i], faces[i], gls[i], boxes[i])
        if want is None:
            continue
        assert out[i] == want, (cells[i], faces[i], gls[i], boxes[i])
        checked += 1
        met += want
    assert checked > 0.9 * n and 0.1 * checked < met < 0.9 * checked
