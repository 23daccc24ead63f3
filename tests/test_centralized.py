
import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.physics.actuation import face_wrenches
from mhpsim.controllers.calibration import calibrate
from mhpsim.cli import main
from mhpsim.controllers.centralized import CentralizedController, default_gains, rotation_error
from mhpsim.model.robot import box
from mhpsim.model.params import Params
from mhpsim.engine.trials import run_trials


def test_rotation_error():
    g = np.array([[-5.0, 0, 0], [5.0, 0.0, 0.0], [0.0, -3.0, 0.0], [0.0, 0.0, 7.0]])
    e = rotation_error(g, 3)
    np.testing.assert_allclose(e[0], 0, atol=1e-15)                 # aligned
    assert np.linalg.norm(e[1]) == pytest.approx(np.pi)             # behind
    np.testing.assert_allclose(e[2], [0, 0, np.pi / 2])             # -X1 to -X2: +X3
    np.testing.assert_allclose(e[3], [0, np.pi / 2, 0])             # -X1 to +X3: +X2


@pytest.mark.parametrize("size", [(10, 10, 10), (3, 4, 5), (6, 4)])
def test_allocation_translates_when_aligned_and_rotates_in_place(size):
    r = box(size)
    dim = len(size)
    ctl = CentralizedController(dim=dim, gains={"lam": 30.0, "tau_t": 0.0, "tau_r": 0.0})
    per_face = face_wrenches(r, Params())
    # aligned: goal straight ahead of face 1 -> only face-2 pumps: pure forward force
    g = np.array([[-40.0, 0.0, 0.0]])
    pumps = ctl.act(r, g, ctl.init_memory(1), np.array([0]), 0.1)
    w = (pumps.astype(float) @ per_face)[0]
    assert np.abs(w[3:]).max() < 1e-12 and w[0] < 0 and abs(w[1]) < 1e-12
    # A+ and B+ really are pseudo-inverses of the pump force and torque columns
    Ap, Bp = ctl.allocation(r)
    A, B = per_face[:, :3].T, per_face[:, 3:].T
    if dim == 2:
        A, B, Ap, Bp = A[:2], B[2:], Ap[:, :2], Bp[:, 2:]
    np.testing.assert_allclose(A @ Ap, np.eye(len(A)), atol=1e-12)
    np.testing.assert_allclose(B @ Bp, np.eye(len(B)), atol=1e-12)


def test_default_setting_with_shipped_gains():
    rows = run_trials(box((10, 10, 10)), controllers.get("centralized"), Params(), trials=6, seed=0)
    assert all(r["success"] for r in rows) and not rows[0]["controller_uses_sensors"]
    rows = run_trials(box((6, 4)), controllers.get("2d-centralized"), Params(distance=25.0), trials=6, seed=0)
    assert all(r["success"] for r in rows)


def test_gains_file_and_calibration(tmp_path):
    g = default_gains()
    assert set(g) == {"lam", "tau_t", "tau_r"}
    res = calibrate(trials=1, size=(3, 3, 3), grid={"lam": [30.0], "tau_t": [0.0], "tau_r": [0.0, 5.0]}, progress=None)
    assert len(res["points"]) == 2 and res["gains"]["lam"] == 30.0
    assert {s["seed"] for s in res["calibration_sets"]}.isdisjoint(range(0, 1000))
    with pytest.raises(Exception):
        CentralizedController(gains={"lam": -1.0, "tau_t": 0.0, "tau_r": 0.0})


def test_cli_sensor_noise_note(capsys):
    rc = main(["run", "--controller", "centralized", "--size", "3", "3", "3", "--distance", "8",
               "--duration", "5", "--trials", "1", "--sensor-noise", "0.2"])
    err = capsys.readouterr().err
    assert rc == 0 and "has no sensors" in err


_ROW_SUMS = []


def _row_sums(rows, X):
    """``kernels.central_row_sums`` (compiled code calls it only) called from compiled code (one
    compiled caller for the module)."""
    if not _ROW_SUMS:
        from numba import njit
        from mhpsim.engine.kernels import central_row_sums

        @njit(cache=False, _nrt=False)
        def call(rows, x0, x1, x2, x3, x4, x5):
            return central_row_sums(rows, x0, x1, x2, x3, x4, x5)
        _ROW_SUMS.append(call)
    return _ROW_SUMS[0](rows, *[float(v) for v in X])


def _every_face(cent, X):
    """The centralized command of every face in floating point, as the per-face loop computes it
    (left to right, no fused operations), and the pumps it turns on: (count, integer sums (6,))."""
    a, b = cent.a_pinv, cent.b_pinv
    cmd = X[0] * a[0] + X[1] * a[1] + X[2] * a[2] + X[3] * b[0] + X[4] * b[1] + X[5] * b[2]
    on = cmd > 0
    return int(on.sum()), cent.face_int[:, on].astype(np.int64).sum(axis=1)


@pytest.mark.parametrize("size", [(32, 32, 32), (48, 32, 20)])
def test_central_rows_turn_on_the_pumps_of_every_face(size):
    """A large box's centralized pumps taken by rows (``kernels.central_row_sums``: the affine fit
    of each side's allocation, and face by face only near each row's zero) are those of the
    command of every face, also where the command of some face is zero up to rounding (the goal
    set so), with zero gains on some axes (a row's slope 0) and where a term overflows."""
    from mhpsim.engine.plan import Plan
    cent = Plan(box(size), controllers.get("centralized"), Params()).control
    assert cent.rows.row_face.shape[0] == cent.face_mod.shape[0]
    rng = np.random.default_rng(5)
    alloc = np.vstack([cent.a_pinv, cent.b_pinv])
    near = 0
    for trial in range(600):
        X = rng.normal(size=6) * rng.choice([1e-3, 1.0, 100.0], size=6)
        if trial % 3 == 1:                      # some face's command zero in exact arithmetic
            f = rng.integers(alloc.shape[1])
            c = rng.integers(6)
            if alloc[c, f] != 0.0:
                X[c] = -(X @ alloc[:, f] - X[c] * alloc[c, f]) / alloc[c, f]
                near += 1
        if trial % 5 == 2:
            X[rng.integers(3, 6)] = 0.0
            X[rng.integers(0, 3)] = 0.0
        want = _every_face(cent, X)
        got = _row_sums(cent.rows, X)
        assert got[0] == want[0] and list(got[1:]) == want[1].tolist(), (trial, X)
    assert near > 100
    big = np.array([1e300, -1e300, 1e299, 0.0, 1e300, 0.0])
    want, got = _every_face(cent, big), _row_sums(cent.rows, big)
    assert got[0] == want[0] and list(got[1:]) == want[1].tolist()
    assert _row_sums(cent.rows, [np.inf, 0.0, 0.0, 0.0, 0.0, 0.0])[0] == -1            # not finite: every face


def test_central_rows_give_the_trials_of_every_face():
    """Trials of the centralized controller on a 32^3 box are the same with its pumps by rows and
    with the command of every face (the rows removed), and with a recording (each pump's state)."""
    import mhpsim
    from mhpsim.engine.plan import Plan, _no_rows
    from mhpsim.engine.trials import initial_quaternions
    robot = box((32, 32, 32))
    plan = Plan(robot, controllers.get("centralized"), Params(duration=300.0))
    idx = np.arange(3)
    q0 = initial_quaternions(robot, 11, idx)
    rows, _ = plan.run(11, idx, q0, threads=1)
    plan.control = plan.control._replace(rows=_no_rows())
    faces, _ = plan.run(11, idx, q0, threads=1)
    for name in ("done_step", "reached", "pump_count", "final_dist", "final_g", "status"):
        np.testing.assert_array_equal(getattr(rows, name), getattr(faces, name), err_msg=name)
    ctl, params = controllers.get("centralized"), Params(duration=300.0)
    ro = mhpsim.rollout(robot, ctl, params, trials=2, seed=11, stride=50)
    df = mhpsim.run(robot, ctl, params, trials=2, seed=11)
    assert ro.pumps.any()
    np.testing.assert_array_equal(ro.pump_seconds, df["pump_seconds"].to_numpy())
    np.testing.assert_array_equal(ro.final_distance, df["final_distance"].to_numpy())
