"""Physics invariants of the engine, checked with formulas of the test's own (no engine helper).

* no drag, no thrust: world-frame linear and angular momentum and kinetic energy are
  conserved by the rigid-body step (asymmetric box: catches a wrong gyroscopic sign);
* drag only dissipates: kinetic energy never rises without thrust, and drag power is <= 0;
* terminal speed 1/sqrt(c_d) under one full face layer of pumps;
* a tumbling, drifting box follows the NumPy oracle's integrator over thousands of steps.
"""
import math

import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.engine import kernels
from mhpsim.engine.plan import Plan, new_drag_memo
from mhpsim.model.params import Params
from mhpsim.model.robot import box, parse_shape_text
from mhpsim.physics.dynamics import State, step
from mhpsim.physics.drag import drag_wrench_reference


def quat_to_matrix(q):
    """Rotation matrix of a unit quaternion (w, x, y, z), body -> world (written out here)."""
    w, x, y, z = q
    return np.array([[w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z]])


def inertia_by_sampling(robot, n=6):
    """Inertia tensor about the centre of mass from a fine point sampling of the cells (independent)."""
    s = robot.module_size
    t = (np.arange(n) + 0.5) / n
    sub = np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    pts = (robot.cells[:, None, :] + sub[None]).reshape(-1, 3) * s
    pts -= pts.mean(axis=0)
    dm = robot.mass / len(pts)
    r2 = (pts * pts).sum(1)
    return dm * (r2.sum() * np.eye(3) - pts.T @ pts)


class Stepper:
    """Drive the engine's integrator directly from a given state."""

    def __init__(self, robot, drag, dt):
        p = Params(drag=drag, dt=dt, distance=robot.bounding_radius + 5.0, duration=max(dt, 1.0), substeps=1)
        self.plan = Plan(robot, controllers.get("3d-0sp" if robot.dim == 3 else "2d-0sp"), p)
        self.R = np.zeros((3, 3))
        self.memo = new_drag_memo(self.plan.drag)

    def run(self, x, v, q, w, thrust, steps):
        for _ in range(steps):
            self.R[:] = quat_to_matrix(q)
            kernels.integrate(self.plan.body, self.plan.drag, self.memo, thrust, x, v, q, w, self.R)


ASYM = box((5, 3, 2))                               # three distinct principal moments


def test_inertia_tensor_matches_point_sampling():
    for r in (ASYM, parse_shape_text("XX.\n.XX\n---\nX..\n...", name="s")):
        I = inertia_by_sampling(r, n=8)
        # sampling converges to the exact moments as n^-2; 8 points per edge is within 2%
        np.testing.assert_allclose(r.inertia, I, rtol=0.02, atol=0.02 * np.abs(I).max())


def test_free_rotation_conserves_world_angular_momentum_and_energy():
    r = ASYM
    st = Stepper(r, drag=0.0, dt=1e-3)
    I = inertia_by_sampling(r, n=10)
    x, v = np.zeros(3), np.array([0.3, -0.2, 0.1])
    q = np.array([0.8, 0.2, -0.4, 0.4])
    q /= np.linalg.norm(q)
    w = np.array([0.9, -0.5, 0.7])             # body frame, off every principal axis
    L0 = quat_to_matrix(q) @ (I @ w)
    E0 = 0.5 * w @ I @ w
    p0 = r.mass * v.copy()
    st.run(x, v, q, w, np.zeros(6), 4000)      # 4 s: several tumbles
    L1 = quat_to_matrix(q) @ (I @ w)
    E1 = 0.5 * w @ I @ w
    np.testing.assert_allclose(r.mass * v, p0, rtol=0, atol=1e-12)              # linear momentum exactly
    assert np.linalg.norm(L1 - L0) <= 0.03 * np.linalg.norm(L0)                  # angular momentum (Euler, dt 1e-3)
    assert abs(E1 - E0) <= 0.03 * E0
    np.testing.assert_allclose(x, 4.0 * p0 / r.mass, rtol=1e-9)                  # uniform drift


def test_drag_only_dissipates():
    r = parse_shape_text("XXX\nX.X\n---\nX..\n...", name="hook")
    st = Stepper(r, drag=20.0, dt=0.01)
    x, v, w = np.zeros(3), np.array([0.5, -0.3, 0.2]), np.array([0.4, 0.6, -0.8])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    I = r.inertia
    energy = []
    for _ in range(300):
        energy.append(0.5 * r.mass * v @ v + 0.5 * w @ I @ w)
        st.run(x, v, q, w, np.zeros(6), 1)
    assert np.all(np.diff(energy) <= 1e-15 * energy[0])
    assert energy[-1] < 0.5 * energy[0]
    # drag power F.u + tau.w <= 0 for any twist (body frame)
    g = np.random.default_rng(0)
    for _ in range(500):
        vb, wb = g.normal(size=3) * 3, g.normal(size=3) * 3
        out = np.array(kernels.drag_wrench(st.plan.drag, st.memo, *vb, *wb))
        assert out[:3] @ vb + out[3:] @ wb <= 1e-12


@pytest.mark.parametrize("cd,size", [(1.2, (4, 3, 5)), (20.0, (10, 10, 10)), (100.0, (6, 4))])
def test_terminal_speed(cd, size):
    """One full face layer of pumps (thrust 1/2 rho A (1 cm/s)^2 each, written here) drives the box to 1/sqrt(c_d)."""
    r = box(size)
    st = Stepper(r, drag=cd, dt=0.1)
    n_layer = size[1] * (size[2] if len(size) == 3 else 1)
    thrust = np.array([-0.5 * 1.0 * r.module_size**2 * n_layer, 0, 0, 0, 0, 0])   # face 2 (+X) pushes along -X
    x, v, w, q = np.zeros(3), np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0])
    tau = size[0] / math.sqrt(cd)
    st.run(x, v, q, w, thrust, int(10 * tau / 0.1) + 50)
    assert np.linalg.norm(v) == pytest.approx(1 / math.sqrt(cd), rel=0.01)
    assert v[0] < 0 and abs(v[1]) < 1e-12 and np.allclose(w, 0)


def test_tumbling_box_follows_the_oracle_integrator():
    r = box((4, 2, 3), module_size=0.6)
    p = Params(drag=5.0, dt=0.02, distance=20.0, duration=100.0, substeps=1)
    st = Stepper(r, drag=5.0, dt=0.02)
    g = np.random.default_rng(3)
    thrust = np.concatenate([g.normal(size=3) * 0.3, g.normal(size=3) * 0.2])
    x, v, w = np.zeros(3), np.array([0.2, 0.1, -0.1]), np.array([1.0, -0.7, 0.4])
    q = np.array([0.6, -0.3, 0.5, 0.54])
    q /= np.linalg.norm(q)
    state = State(x[None].copy(), v[None].copy(), q[None].copy(), w[None].copy())
    for k in range(3000):
        st.run(x, v, q, w, thrust, 1)
        state = step(r, p, state, thrust[None], 1, drag_wrench_reference)
    assert np.abs(x).max() > 1.0                                   # it went somewhere
    np.testing.assert_allclose(x, state.pos[0], atol=1e-7)
    np.testing.assert_allclose(q, state.quat[0], atol=1e-7)
    np.testing.assert_allclose(w, state.omega[0], atol=1e-7)


@pytest.mark.parametrize("pumps", ["p2 = ~c2", "p2 = ~c2\np4 = ~c4", "p2 = ~c2\np4 = ~c4\np6 = ~c6",
                                   "p1 = ~c1\np2 = ~c2\np4 = ~c4"])
def test_no_pump_combination_translates_faster_than_the_terminal_speed(pumps):
    """Face drag acts along u with magnitude ~ (u.n)|u| (docs/model.md §6): pushing with one, two
    or three sides, or with opposing sides, the centre's speed never exceeds 1/sqrt(c_d)
    (docs/moving-goals.md); one or more full sides reach it exactly."""
    import mhpsim
    from mhpsim.controllers import from_text
    names = {f"p{i}" for i in range(1, 7)}
    text = "dim: 3\n" + pumps + "\n" + "\n".join(f"{n} = 0" for n in sorted(names - {ln.split()[0] for ln in pumps.splitlines()}))
    ctl = from_text(text, source="<test>", name="push")
    r = mhpsim.box((4, 3, 2))
    ro = mhpsim.rollout(r, ctl, mhpsim.Params(distance=1e4, duration=400, drag=20.0), trials=1, stride=5,
                        orientations=[[1, 0, 0, 0]])
    v = np.linalg.norm(ro.vel[0][ro.valid[0]], axis=1)
    assert v.max() <= 20 ** -0.5 * (1 + 1e-9)
    if "p1" not in pumps:
        assert v[-1] == pytest.approx(20 ** -0.5, rel=1e-6)
