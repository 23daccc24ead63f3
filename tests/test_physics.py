import math

import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.model import rotation as rot
from mhpsim.physics.actuation import face_wrenches
from mhpsim.engine.oracle import boolean_act
from mhpsim.engine.trials import rollout
from mhpsim.physics.drag import drag_wrench, drag_wrench_reference
from mhpsim.physics.dynamics import State, auto_substeps, step, stiffness
from mhpsim.model.robot import box, parse_shape_text
from mhpsim.model.params import Params
from mhpsim.analysis.states import TARGET_2D, TARGET_3D, patterns, representative_goal, wrench_at
from mhpsim.engine.trials import run_trials


@pytest.mark.parametrize("cd", [1.2, 20.0, 100.0])
@pytest.mark.parametrize("size", [(10, 10, 10), (4, 3, 5), (6, 4)])
def test_terminal_speed(cd, size):
    """One full face layer firing drives a box to 1/sqrt(c_d) cm/s."""
    r = box(size)
    p = Params(drag=cd)
    per_face = face_wrenches(r, p)
    act = r.ext_active
    pumps = (r.ext_face[act] == 1)[None]             # the face-2 (+X) layer pushes along -X
    thrust = (pumps.astype(float) @ per_face)
    assert np.allclose(thrust[0, 3:], 0)             # symmetric layer: no torque
    s = State.at_rest(np.array([[1.0, 0, 0, 0]]))
    tau = size[0] / math.sqrt(cd)                     # relaxation time near terminal speed, s
    for _ in range(int(10 * tau / p.dt) + 50):
        s = step(r, p, s, thrust)
    speed = np.linalg.norm(s.vel[0])
    assert speed == pytest.approx(1 / math.sqrt(cd), rel=0.01)
    assert s.vel[0, 0] < 0 and abs(s.vel[0, 1]) < 1e-12 and np.allclose(s.omega, 0)


@pytest.mark.parametrize("size", [(10, 10, 10), (3, 4, 5), (2, 5, 3), (7, 2, 2)])
def test_pure_translation_gives_no_drag_torque(size):
    r = box(size, module_size=0.3)
    rng = np.random.default_rng(0)
    v = rng.normal(size=(50, 3))
    for fn in (drag_wrench, drag_wrench_reference):
        w = fn(r, 20.0, v, np.zeros((50, 3)))
        scale = np.abs(w[:, :3]).max() * max(size)
        assert np.abs(w[:, 3:]).max() < 1e-12 * scale
        # drag opposes the motion
        assert np.all((w[:, :3] * v).sum(1) < 0)


def test_drag_only_removes_energy():
    """With the pumps off, kinetic energy never increases, from any state whose speeds
    are in the range the pumps can produce (up to twice the terminal speeds)."""
    for r in [box((4, 3, 5)), parse_shape_text("X.X\nX.X\nXXX\n---\nX..\n...\n..X\n")]:
        rng = np.random.default_rng(1)
        B = 40
        q = rot.from_uniforms(rng.random((B, 3)))
        p = Params(drag=20.0)
        vt = 1 / math.sqrt(p.drag)
        L = float(r.extent.max() * r.module_size)
        s = State(np.zeros((B, 3)), 2 * vt * rng.uniform(-1, 1, (B, 3)), q, 2 * vt / L * rng.uniform(-1, 1, (B, 3)))
        e = e0 = s.kinetic_energy(r)
        for _ in range(300):
            s = step(r, p, s, np.zeros((B, 6)))
            e2 = s.kinetic_energy(r)
            assert np.all(e2 <= e + 1e-12 * e)
            e = e2
        assert np.all(e < 0.5 * e0)                  # and drag really did remove energy


@pytest.mark.parametrize("shape", ["box", "plus"])
def test_drag_moment_form_equals_face_by_face(shape):
    r = box((5, 3, 4), module_size=0.37) if shape == "box" else parse_shape_text(
        ".X.\nXXX\n.X.\n---\n...\n.X.\n...\n")
    rng = np.random.default_rng(3)
    v, w = rng.normal(size=(300, 3)), rng.normal(size=(300, 3))
    v[:50] = 0                                               # pure rotation
    w[50:100] = 0                                            # pure translation
    a, b = drag_wrench(r, 7.0, v, w), drag_wrench_reference(r, 7.0, v, w)
    scale = np.abs(b).max(axis=1, keepdims=True)
    assert np.all(np.abs(a - b) <= 1e-9 * scale)


def test_drag_power_nonpositive():
    r = parse_shape_text(".X.\nXXX\n.X.\n---\n...\n.X.\n...\n")
    rng = np.random.default_rng(2)
    v, w = rng.normal(size=(200, 3)), rng.normal(size=(200, 3))
    wr = drag_wrench_reference(r, 5.0, v, w)
    power = (wr[:, :3] * v).sum(1) + (wr[:, 3:] * w).sum(1)
    assert np.all(power <= 1e-12)


SIZES_3D = [(10, 10, 10), (3, 4, 5), (2, 2, 2), (5, 2, 3)]
SIZES_2D = [(10, 10), (3, 5), (2, 2), (6, 1)]


def _state_wrenches(robot, ctl):
    pats = patterns(robot.dim)
    goals = np.stack([representative_goal(robot, pt) for pt in pats])
    w, pumps, lines = wrench_at(robot, ctl, goals)
    return pats, w, lines


@pytest.mark.parametrize("size", SIZES_3D)
def test_3d_2sp_translation_and_rotation_states(size):
    """Lemma 2 / Theorem 3 premises: b1 = b2 = 0 translates without torque; otherwise
    the robot rotates about one lattice axis with zero net force."""
    r = box(size)
    pats, w, lines = _state_wrenches(r, controllers.get("3d-2sp"))
    fp = Params().thrust(r)
    for pt, wi, li in zip(pats, w, lines):
        force, torque = wi[:3], wi[3:]
        if pt == TARGET_3D:
            assert not li.any()
            assert np.abs(torque).max() < 1e-12
            np.testing.assert_allclose(force, [-fp * size[1] * size[2], 0, 0])   # towards face 1
        else:
            assert li.any()
            assert np.abs(force).max() < 1e-12
            axes = np.nonzero(np.abs(torque) > 1e-12)[0]
            assert len(axes) == 1                                   # a 2D rotation
            ax = axes[0]
            others = [a for a in range(3) if a != ax]
            expect = fp * (size[others[0]] + size[others[1]] - 2) * size[ax]
            assert abs(torque[ax]) == pytest.approx(expect)
            assert torque[ax] > 0                                   # counter-clockwise


@pytest.mark.parametrize("size", SIZES_2D)
def test_2d_1sp_translation_and_rotation_states(size):
    """Lemma 1 / Theorem 2: translate with zero torque, or rotate CCW with torque
    (a1 + a2 - 2) f_p and zero net force."""
    r = box(size)
    pats, w, lines = _state_wrenches(r, controllers.get("2d-1sp"))
    fp = Params().thrust(r)
    for pt, wi, li in zip(pats, w, lines):
        if pt == TARGET_2D:
            assert abs(wi[5]) < 1e-12 and wi[0] == pytest.approx(-fp * size[1])
        else:
            assert np.abs(wi[:3]).max() < 1e-12
            assert wi[5] == pytest.approx((size[0] + size[1] - 2) * fp)


@pytest.mark.parametrize("name", [n for n in controllers.names()])
def test_single_module_never_produces_torque(name):
    """Corollary 1: a 1x1 (1x1x1) robot produces zero torque in every sensing state."""
    ctl = controllers.get(name)
    r = box((1, 1) if ctl.dim == 2 else (1, 1, 1))
    pats, w, _ = _state_wrenches(r, ctl)
    assert np.abs(w[:, 3:]).max() == 0.0
    # and also for every possible reading, not just the consistent ones
    nf = r.n_faces
    d = ((np.arange(2**nf)[:, None] >> np.arange(nf)) & 1 == 1)[:, None, :]
    pumps, _, _ = boolean_act(r, ctl, np.broadcast_to(r.contact, d.shape[:1] + r.contact.shape), np.broadcast_to(d, d.shape[:1] + r.contact.shape))
    assert np.abs((pumps.astype(float) @ face_wrenches(r, Params()))[:, 3:]).max() == 0.0


def _trajectory(robot, ctl, heading, params, steps):
    q0 = rot.from_heading(np.array([heading])) if robot.dim == 3 else [heading]
    _, rec = rollout(robot, ctl, params, orientations=q0, stride=1)
    ok = rec.valid[0]
    return np.concatenate([rec.pos[0, ok], rec.quat[0, ok]], axis=1)


@pytest.mark.parametrize("pair", [("3d-0sp", "2d-0sp"), ("3d-2sp", "2d-1sp")])
@pytest.mark.parametrize("size,heading", [((4, 3), 2.0), ((5, 2), -2.5), ((3, 3), 0.7)])
def test_flat_3d_box_reproduces_2d_controller(pair, size, heading):
    c3, c2 = (controllers.get(n) for n in pair)
    p = Params(distance=12.0, duration=150.0, drag=20.0)
    t3 = _trajectory(box(size + (1,)), c3, heading, p, None)
    t2 = _trajectory(box(size), c2, heading, p, None)
    assert len(t3) == len(t2) and len(t2) > 100
    np.testing.assert_allclose(t3, t2, atol=1e-9, rtol=0)
    assert np.abs(t3[:, 2]).max() < 1e-12          # stays in the plane


def test_stiffness_and_substeps():
    # the paper's configurations integrate in one step
    assert auto_substeps(box((10, 10, 10)), Params(drag=1.2**30)) == 1
    assert auto_substeps(box((64, 64, 64), module_size=10 / 64), Params(drag=20)) == 1
    # a single small module in thick fluid needs sub-steps; stays finite
    r, p = box((1, 1, 1), module_size=0.1), Params(drag=200.0)
    n = auto_substeps(r, p)
    assert n > 1 and stiffness(r, Params(drag=200.0, dt=0.1 / n)) <= 1.0
    ctl = controllers.get("3d-2sp")
    rows = run_trials(r, ctl, Params(drag=200.0, distance=2.0, duration=20.0), trials=5)
    assert rows[0]["substeps_used"] == n
    assert all(np.isfinite(row["final_distance"]) for row in rows)


def test_remembered_stiffness_is_the_computed_one():
    """stiffness() remembers its value per (robot, drag, dt): every pair, in any order, on a robot
    asked before, gives what a fresh robot computes."""
    from mhpsim.physics.dynamics import _stiffness
    r = box((3, 2, 1), module_size=0.1)
    pairs = [(200.0, 0.1), (200.0, 0.05), (20.0, 0.1), (200.0, 0.1), (20.0, 0.05), (1.0, 0.1)]
    for drag, dt in pairs + pairs[::-1]:
        fresh = box((3, 2, 1), module_size=0.1)
        assert stiffness(r, Params(drag=drag, dt=dt)) == _stiffness(fresh, Params(drag=drag, dt=dt))
    assert len({stiffness(r, Params(drag=d, dt=t)) for d, t in pairs}) == 5


def test_drag_of_vanishing_twists_terminates_and_matches_the_faces():
    # denormal angular velocities (a symmetric robot's spin decays into them) make the row
    # searches' boundary estimate 0 * inf; the search must still end, with the faces' answer.
    # Run in a child process: a regression would hang.
    import subprocess
    import sys
    code = """
import numpy as np
from mhpsim.model.robot import box
from mhpsim.model import library
from mhpsim.physics.drag import drag_wrench, drag_wrench_reference
tw = [((0, 0, 0), (5e-324, 0, 0)), ((0, 0, 0), (0, 1e-310, 0)), ((0, 0, 0), (1e-320, -1e-321, 4e-323)),
      ((1e-320, 0, 0), (0, 0, 1e-315)), ((0.1, 0, 0), (0, 1e-318, 0))]
for r in (box((1, 1, 20)), box((10, 10, 10)), library.load('cup'), library.load('plus')):
    for v, w in tw:
        got = drag_wrench(r, 20.0, np.array([v], float), np.array([w], float))
        ref = drag_wrench_reference(r, 20.0, np.array([v], float), np.array([w], float))
        assert np.allclose(got, ref, rtol=1e-9, atol=1e-12 * max(1e-300, abs(ref).max())), (r.name, v, w, got, ref)
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]


def _column_drag_case(n=300, seed=11):
    from mhpsim.model.polycube import random_polycube
    r = random_polycube(n, seed)
    rng = np.random.default_rng(5)
    # a slowly turning twist (the case the scratch spares work on), jumps, pure rotations, zero
    base = rng.normal(size=(1, 6)) * [1, 1, 1, 0.2, 0.2, 0.2]
    walk = base + np.cumsum(rng.normal(size=(400, 6)) * 1e-3, axis=0)
    jumps = rng.normal(size=(200, 6)) * [1, 1, 1, 0.3, 0.3, 0.3]
    rot_only = np.concatenate([np.zeros((50, 3)), rng.normal(size=(50, 3))], axis=1)
    tw = np.concatenate([walk, jumps, rot_only, np.zeros((1, 6)), walk[::-1]])
    return r, tw


def _engine_drag(robot, drag, tw, direct):
    """The engine's drag of each twist with the columns summed one by one (direct 1) or kept per direction (0)."""
    from mhpsim.engine import kernels
    from mhpsim.engine.plan import drag_rectangles, new_drag_memo
    from mhpsim.model.robot import RHO
    tables = drag_rectangles(robot)._replace(dcoef=float(-0.5 * RHO * drag * robot.face_area), col_direct=direct)
    memo = new_drag_memo(tables)
    return np.array([kernels.drag_wrench(tables, memo, *t) for t in tw.tolist()])


@pytest.mark.parametrize("direct", [0, 1])
@pytest.mark.parametrize("which", ["polycube", "plus"])
def test_column_drag_equals_the_faces(which, direct):
    # the non-box robots' columns, summed one by one (few columns) or as kept sets of columns with
    # u.n > 0 (integer moment sums), against the face-by-face oracle, on twists that walk slowly (the
    # kept set reused), jump and spin; both ways on a robot of many columns and one of few
    r, tw = _column_drag_case()
    if which == "plus":
        r = parse_shape_text(".X.\nXXX\n.X.\n---\n...\n.X.\n...\n")
    a, b = _engine_drag(r, 20.0, tw, direct), drag_wrench_reference(r, 20.0, tw[:, :3], tw[:, 3:])
    scale = np.abs(b).max(axis=1, keepdims=True) + 1e-300
    assert np.all(np.abs(a - b) <= 1e-10 * scale)


@pytest.mark.parametrize("name", ["plus", "cup", "dumbbell", "stairs"])
def test_paired_column_directions_give_the_unpaired_sums_bit_for_bit(name):
    """Directions whose columns are the opposite direction's (``col_geo[:, 6]``) are summed in one
    pass with u.n negated; the result is the two passes' to the last bit (the plus shape pairs every
    axis, dumbbell and stairs one, cup none), and the pairing is what the plan says it is."""
    from mhpsim.engine import kernels
    from mhpsim.engine.plan import drag_rectangles, new_drag_memo
    r = (parse_shape_text(".X.\nXXX\n.X.\n---\n...\n.X.\n...\n") if name == "plus"
         else __import__("mhpsim").shape(name))
    _, tw = _column_drag_case()
    tables = drag_rectangles(r)._replace(dcoef=-0.5, col_direct=1)
    ptr, cols = tables.col_ptr, tables.cols
    for a in range(3):
        i, j = 2 * a, 2 * a + 1
        same = (ptr[i + 1] - ptr[i] == ptr[j + 1] - ptr[j] > 0
                and np.array_equal(cols[:2, ptr[i]:ptr[i + 1]], cols[:2, ptr[j]:ptr[j + 1]]))
        assert tables.col_geo[i, 6] == tables.col_geo[j, 6] == float(same)
    want = {"plus": 3, "cup": 0, "dumbbell": 1, "stairs": 1}[name]
    assert int(tables.col_geo[::2, 6].sum()) == want
    geo = tables.col_geo.copy()
    geo[:, 6] = 0.0
    unpaired = tables._replace(col_geo=geo)
    m1, m2 = new_drag_memo(tables), new_drag_memo(unpaired)
    a = np.array([kernels.drag_wrench(tables, m1, *t) for t in tw.tolist()])
    b = np.array([kernels.drag_wrench(unpaired, m2, *t) for t in tw.tolist()])
    assert np.array_equal(a.view(np.int64), b.view(np.int64))


def test_column_drag_mode_follows_the_column_count():
    from mhpsim.engine.plan import DIRECT_COLUMNS, drag_rectangles
    small = drag_rectangles(parse_shape_text(".X.\nXXX\n.X.\n---\n...\n.X.\n...\n"))
    big = drag_rectangles(_column_drag_case()[0])
    assert small.cols.shape[1] <= DIRECT_COLUMNS < big.cols.shape[1]
    assert (small.col_direct, big.col_direct) == (1, 0)
    assert drag_rectangles(box((4, 5, 6))).cols.shape[1] == 0


def test_a_2d_robots_faces_across_its_plane_never_refind_columns():
    # u.n = 0 on every face across a 2D robot's plane: the kept set (empty) is reused, not searched again
    from mhpsim.engine import kernels
    from mhpsim.engine.plan import drag_rectangles, new_drag_memo
    r = parse_shape_text("X.X\nXXX\n")
    assert r.dim == 2
    tables = drag_rectangles(r)._replace(dcoef=-0.5, col_direct=0)
    memo = new_drag_memo(tables)
    rng = np.random.default_rng(4)
    for v0, v1, w2 in rng.normal(size=(50, 3)):
        kernels.drag_wrench(tables, memo, v0, v1, 0.0, 0.0, 0.0, w2)
    for d in (4, 5):        # the +-z directions: still the start's reference and bound
        ref = memo[kernels._M_REF + 4 * d:kernels._M_REF + 4 * d + 4]
        assert ref.tolist() == [0.0, 0.0, 0.0, -1.0]
        assert tables.col_ptr[d + 1] > tables.col_ptr[d]


@pytest.mark.parametrize("n, seed", [(300, 11), (1000, 3)])
def test_column_drag_is_a_function_of_the_twist_alone(n, seed):
    # the drag kernel's scratch changes no result: each twist gives the same bits after any history
    # (fresh scratch, after the walk, after the walk backwards), so trials cannot depend on it.  The
    # kernel finds the columns that changed side 64 at a time: 64-84 columns a direction here (one
    # block exactly full, and two blocks), 153-181 on the larger robot (three blocks)
    from mhpsim.engine import kernels
    from mhpsim.engine.plan import drag_rectangles, new_drag_memo
    r, tw = _column_drag_case(n, seed)
    drag = drag_rectangles(r)._replace(dcoef=-0.5)
    assert drag.col_direct == 0                 # the kept sets
    sizes = np.diff(drag.col_ptr)
    assert (64 in sizes and sizes.max() > 64) if n == 300 else sizes.min() > 128
    warm = new_drag_memo(drag)
    for i in range(len(tw)):
        kept = kernels.drag_wrench(drag, warm, *tw[i])
        fresh = kernels.drag_wrench(drag, new_drag_memo(drag), *tw[i])
        assert kept == fresh, i
    # and the kept sums are the sums over the columns inside, whatever the order they came in
    inside = warm[kernels._M_IN:] != 0.0
    for d in range(6):
        lo, hi = drag.col_ptr[d], drag.col_ptr[d + 1]
        kept = warm[kernels._M_ISUM + 19 * d:kernels._M_ISUM + 19 * d + 19]
        w = drag.cols[kernels._C_W:kernels._C_MOM, lo:hi].T               # the columns' integer moments
        assert np.array_equal(w, np.round(w))
        assert np.array_equal(kept, w[inside[lo:hi]].sum(axis=0))


def test_the_drag_search_bit_helpers_are_exact():
    """``jit.float_bits``/``bits_float`` are bit casts (so the least |u.n| found as an integer minimum of
    the bits is the float minimum, for non-negative floats) and ``jit.trailing_zeros`` is the lowest
    set bit's index, over every bit of a word."""
    from numba import njit
    from mhpsim.engine.jit import bits_float, float_bits, trailing_zeros

    @njit(cache=False)
    def casts(x, out):
        for i in range(x.shape[0]):
            out[i] = float_bits(x[i])
            x[i] = bits_float(out[i])

    @njit(cache=False)
    def least_by_bits(x):
        lb = float_bits(np.inf)
        for i in range(x.shape[0]):
            b = float_bits(abs(x[i]))
            lb = b if b < lb else lb
        return bits_float(lb)

    @njit(cache=False)
    def tz(w, out):
        for i in range(w.shape[0]):
            out[i] = trailing_zeros(w[i])

    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(size=1000) * 10.0 ** rng.integers(-300, 300, 1000),
                        [0.0, -0.0, 5e-324, np.inf, 1.0, 2.0 ** 52]])
    bits = np.zeros(len(x), np.int64)
    y = x.copy()
    casts(y, bits)
    assert np.array_equal(bits, x.view(np.int64)) and np.array_equal(y.view(np.int64), x.view(np.int64))
    for _ in range(20):
        sample = x[rng.integers(0, len(x), 50)]
        assert least_by_bits(sample) == np.abs(sample).min()
    w = (np.uint64(1) << np.arange(64, dtype=np.uint64)) | (np.uint64(1) << np.uint64(63))
    out = np.zeros(64, np.uint64)
    tz(w, out)
    assert out.tolist() == list(range(64))
