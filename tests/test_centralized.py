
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
