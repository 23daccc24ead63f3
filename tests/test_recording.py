import json

import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.cli import main
from mhpsim.model.robot import box
from mhpsim.model.params import Params
from mhpsim.engine.recording import load, record, save
from mhpsim.engine.trials import run_trials


@pytest.mark.parametrize("name,noise", [("3d-2sp", 0.0), ("3d-5sp", 0.1), ("centralized", 0.0)])
def test_recording_matches_the_run(tmp_path, name, noise):
    r, ctl = box((4, 3, 5)), controllers.get(name)
    p = Params(distance=12.0, duration=150.0, actuation_noise=noise)
    rec = record(r, ctl, p, seed=3, trials=3, stride=5)
    rows = run_trials(r, ctl, p, trials=3, seed=3)
    assert [x["time"] for x in json.loads(rec["meta"])["rows"]] == [x["time"] for x in rows]
    assert rec["valid"][:, 0].all() and rec["pumps"].any()
    assert json.loads(rec["meta"])["rows"] == json.loads(json.dumps(rows))
    f = tmp_path / "r.npz"
    save(f, rec)
    back = load(f)
    np.testing.assert_array_equal(back["pumps"], rec["pumps"])
    assert back["meta"]["controller"] == ctl.name


def test_pump_seconds_from_a_stride_1_recording():
    r, ctl = box((3, 3, 3)), controllers.get("3d-0sp")
    p = Params(distance=8.0, duration=60.0)
    rec = record(r, ctl, p, seed=1, trials=2, stride=1)
    rows = run_trials(r, ctl, p, trials=2, seed=1)
    for i in range(2):
        assert rec["pumps"][i][rec["valid"][i]].sum() * p.dt == pytest.approx(rows[i]["pump_seconds"])


def test_cli_record(tmp_path, capsys):
    f = tmp_path / "t.npz"
    assert main(["run", "--size", "3", "3", "3", "--distance", "8", "--duration", "20", "--trials", "2",
                 "--record", str(f), "--record-stride", "2"]) == 0
    assert load(f)["pos"].shape == (2, 101, 3)
    assert main(["run", "--record", str(tmp_path / "no" / "dir.npz"), "--size", "3", "3", "3", "--distance", "8",
                 "--duration", "2", "--trials", "1"]) == 2


@pytest.mark.parametrize("shape,name,kw", [
    ((4, 3, 5), "3d-2sp", {}),                                          # the table path when unrecorded
    ((4, 3, 5), "3d-0sp", {"sensor_noise": 0.3}),                       # dense sensor noise
    ((4, 3, 5), "3d-5sp", {"sensor_noise": 0.05, "noise_model": "held"}),
    ((4, 3, 5), "centralized", {"actuation_noise": 0.1}),
    ((4, 3, 5), "3d-robust", {"sensor_noise": 0.1}),                    # with state and quorum lines
    ("cup", "3d-nonconvex", {}),                                        # sight lines
])
def test_a_recording_of_poses_only_is_the_full_recording_less_the_faces(shape, name, kw):
    """``rollout(..., faces=False)``: the same trials and the same poses, lines and goal at every
    recorded step as a recording of every face, with no face columns."""
    import mhpsim
    robot = mhpsim.shape(shape) if isinstance(shape, str) else mhpsim.box(shape)
    p = Params(distance=12.0, duration=150.0, **kw)
    full = mhpsim.rollout(robot, name, p, trials=3, seed=5, stride=1)
    poses = mhpsim.rollout(robot, name, p, trials=3, seed=5, stride=1, faces=False)
    assert poses.pumps.shape == full.pumps.shape[:2] + (0,) and poses.d.shape == poses.pumps.shape
    assert full.pumps.shape[2] > 0
    for k in ("valid", "pos", "quat", "vel", "omega", "lines", "goal", "success", "time", "pump_seconds"):
        np.testing.assert_array_equal(getattr(poses, k), getattr(full, k), err_msg=k)
    assert poses.records.equals(full.records)
    assert poses.records.equals(mhpsim.run(robot, name, p, trials=3, seed=5))


def test_a_recording_of_poses_only_refuses_a_non_bool_and_the_viewer():
    import mhpsim
    from mhpsim.errors import MhpsimError
    robot, p = mhpsim.box((3, 3, 3)), Params(distance=8.0, duration=5.0)
    with pytest.raises(MhpsimError, match="faces"):
        mhpsim.rollout(robot, "3d-2sp", p, faces="no")
    ro = mhpsim.rollout(robot, "3d-2sp", p, faces=False)
    from mhpsim.viz.viewer import _from_rollout
    with pytest.raises(MhpsimError, match="poses only"):
        _from_rollout(ro, robot)
