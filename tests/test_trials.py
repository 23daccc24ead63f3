import math

import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.errors import MhpsimError
from mhpsim.model.robot import box, parse_shape_text
from mhpsim.model.params import Params
from mhpsim.engine.trials import run_trials, summarise, wilson

SPEC_FIELDS = {"controller", "seed", "trial", "q0", "success", "reached", "time", "contact_faces",
               "contact_region", "pump_seconds", "final_distance", "drag", "distance", "duration",
               "dt", "actuation_noise", "sensor_noise", "module_size", "robot"}


def small_noisy_runs(batch_size, trials=100):
    p = Params(distance=8.0, duration=40.0, actuation_noise=0.1, sensor_noise=0.1, contact_noise=True)
    return run_trials(box((3, 3, 3)), controllers.get("3d-0sp"), p, trials=trials, seed=7,
                      batch_size=batch_size)


def test_same_seed_same_result_for_batch_sizes_1_7_100():
    a = small_noisy_runs(100)
    b = small_noisy_runs(7)
    c = small_noisy_runs(1)
    assert a == b == c
    assert len({r["trial"] for r in a}) == 100
    assert any(r["reached"] for r in a) and not all(r["reached"] for r in a)
    assert any(r["success"] for r in a) and not all(r["success"] for r in a)


@pytest.mark.parametrize("kw", [dict(), dict(actuation_noise=0.2), dict(quasi_static=True)])
@pytest.mark.parametrize("s", [1.0, 0.7])
def test_batch_size_independence_on_every_path(kw, s):
    p = Params(distance=8.0, duration=40.0, **kw)
    r, ctl = box((3, 3, 3), module_size=s), controllers.get("3d-2sp")
    one = run_trials(r, ctl, p, trials=12, seed=9, batch_size=1)
    assert one == run_trials(r, ctl, p, trials=12, seed=9, batch_size=12)
    assert one == run_trials(r, ctl, p, trials=12, seed=9, batch_size=5)
    c = controllers.get("centralized")
    assert run_trials(r, c, p, trials=6, seed=9, batch_size=1) == run_trials(r, c, p, trials=6, seed=9)


def test_batch_equals_naive_loop_and_chunk_offsets():
    p = Params(distance=10.0, duration=60.0, sensor_noise=0.05)
    r, ctl = box((4, 3, 2)), controllers.get("3d-0sp")
    batch = run_trials(r, ctl, p, trials=6, seed=3)
    naive = [run_trials(r, ctl, p, trials=1, seed=3, first_trial=i)[0] for i in range(6)]
    assert batch == naive
    other_seed = run_trials(r, ctl, p, trials=6, seed=4)
    assert [x["q0"] for x in other_seed] != [x["q0"] for x in batch]


def test_records_have_every_spec_field_and_are_consistent():
    rows = run_trials(box((4, 4, 4)), controllers.get("3d-2sp"), Params(distance=15.0, duration=300.0),
                      trials=12, seed=0)
    for row in rows:
        assert SPEC_FIELDS <= set(row)
        assert abs(np.linalg.norm(row["q0"]) - 1) < 1e-12
        if row["reached"]:
            assert row["time"] is not None and row["final_distance"] <= 0.5
            assert row["contact_region"] in ("face", "edge", "corner")
            assert row["success"] == (1 in row["contact_faces"])
            assert {"face": 1, "edge": 2, "corner": 3}[row["contact_region"]] == len(row["contact_faces"])
        else:
            assert row["time"] is None and not row["success"] and row["contact_faces"] == []
            assert row["final_distance"] > 0.5


def test_aligned_robot_translates_straight_to_the_goal():
    # q = (0, 0, 0, 1): 180 degrees about X3, so face 1 (-X body) faces the goal at +X world.
    p = Params()
    rows = run_trials(box((10, 10, 10)), controllers.get("3d-2sp"), p, orientations=[[0, 0, 0, 1]], seed=0)
    row = rows[0]
    assert row["success"] and row["contact_faces"] == [1] and row["contact_region"] == "face"
    travel = p.distance - 5.0 - p.goal_radius
    vt = 1 / math.sqrt(p.drag)
    assert travel / vt < row["time"] < travel / vt + 30.0
    # only the 100 pumps of face 2 fire, every step
    steps = round(row["time"] / p.dt)
    assert row["pump_seconds"] == pytest.approx(100 * steps * p.dt)


def test_2d_and_nonconvex_trials_run():
    rows = run_trials(box((5, 4)), controllers.get("2d-2sp"), Params(distance=15.0, duration=200.0),
                      trials=5, seed=1)
    assert len(rows) == 5 and all(r["dim"] == 2 for r in rows)
    L = parse_shape_text("X..\nX..\nXXX\n---\nX..\n...\n...\n")
    rows = run_trials(L, controllers.get("3d-0sp"), Params(distance=8.0, duration=100.0), trials=4, seed=1)
    assert len(rows) == 4


def test_bad_arguments():
    r, c = box((3, 3, 3)), controllers.get("3d-2sp")
    with pytest.raises(MhpsimError, match="2D"):
        run_trials(box((3, 3)), c, Params(distance=5.0))
    with pytest.raises(MhpsimError, match="distance"):
        run_trials(r, c, Params(distance=3.0))
    with pytest.raises(MhpsimError, match="seed"):
        run_trials(r, c, Params(distance=10.0), seed=-1)
    with pytest.raises(MhpsimError, match="zero quaternion"):
        run_trials(r, c, Params(distance=10.0), orientations=[[0, 0, 0, 0]])
    for bad in [dict(drag=-1.0), dict(dt=0.0), dict(sensor_noise=1.1), dict(actuation_noise=float("nan")),
                dict(duration=float("inf"))]:
        with pytest.raises(MhpsimError):
            Params(**bad)


def test_wilson_and_summary():
    lo, hi = wilson(7, 10)
    assert lo == pytest.approx(0.3968, abs=1e-4) and hi == pytest.approx(0.8922, abs=1e-4)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    s = summarise([{"success": True, "reached": True, "time": 3.0, "pump_seconds": 1.0},
                   {"success": False, "reached": True, "time": 5.0, "pump_seconds": 1.0}])
    assert s["success_rate"] == 0.5 and s["reached_rate"] == 1.0 and s["median_time_success"] == 3.0


def test_initial_orientations_are_uniform_on_so3():
    from mhpsim.model import rotation as rot
    from mhpsim.engine.trials import initial_quaternions
    q = initial_quaternions(box((2, 2, 2)), 0, np.arange(40000))
    assert np.allclose(np.linalg.norm(q, axis=1), 1)
    R = rot.matrix(q)
    assert np.abs(R.mean(axis=0)).max() < 0.02                      # Haar measure: E[R] = 0
    angle = 2 * np.arccos(np.clip(np.abs(q[:, 0]), 0, 1))
    for th in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0):                      # P(angle <= th) = (th - sin th) / pi
        assert abs((angle <= th).mean() - (th - np.sin(th)) / np.pi) < 0.01
    h = initial_quaternions(box((2, 2)), 0, np.arange(40000))
    heading = rot.heading(h)
    assert abs(heading.mean()) < 0.05 and abs((heading < 0).mean() - 0.5) < 0.01


def test_remember_keeps_the_newest_and_survives_threads():
    """mhpsim.memo.remember: at most ``limit`` entries, the oldest dropped first; eight threads
    storing into one small cache at once never raise and leave it within its limit (the plan,
    controller-table and robot caches use it)."""
    import threading
    from mhpsim.memo import remember
    c = {}
    for k in range(10):
        assert remember(c, k, -k, 4) == -k
    assert list(c) == [6, 7, 8, 9]
    errors, shared = [], {}

    def fill(t):
        try:
            for k in range(20_000):
                remember(shared, (t, k), k, 3)
        except Exception as e:          # noqa: BLE001 (any error is the failure)
            errors.append(e)
    import sys
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)             # threads switch between almost any two steps
    try:
        threads = [threading.Thread(target=fill, args=(t,)) for t in range(8)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    finally:
        sys.setswitchinterval(interval)
    assert not errors and len(shared) <= 3 + 8


def test_runs_from_several_threads_at_once_equal_the_serial_runs():
    """mhpsim.run called from four threads at once, on shared robots and controllers with more
    parameter sets than the plan cache holds: every table equals the serial run's."""
    from concurrent.futures import ThreadPoolExecutor
    import pandas as pd
    import mhpsim
    from mhpsim.engine import trials as trials_mod
    robots = [mhpsim.box((3, 3, 3)), mhpsim.shape("cup")]
    jobs = [(r, c, mhpsim.Params(distance=8.0, duration=20.0, drag=2.0 + k, sensor_noise=0.05 * (k % 3)))
            for k in range(12) for r in robots for c in ("3d-2sp", "centralized")]
    ctl = {n: mhpsim.controller(n) for n in ("3d-2sp", "centralized")}
    serial = [mhpsim.run(r, ctl[c], p, trials=3, seed=1, threads=1) for r, c, p in jobs]
    trials_mod._PLANS.clear()
    with ThreadPoolExecutor(4) as ex:
        both = list(ex.map(lambda j: mhpsim.run(j[0], ctl[j[1]], j[2], trials=3, seed=1, threads=1), jobs))
    for a, b in zip(serial, both):
        pd.testing.assert_frame_equal(a, b)
