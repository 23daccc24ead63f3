import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.physics.actuation import face_wrenches, pump_wrench
from mhpsim.engine.fastpath import BoxClasses
from mhpsim.model.robot import box
from mhpsim.model.params import Params
from mhpsim.physics.sensing import visible_box
from mhpsim.physics.drag import drag_wrench_reference
from mhpsim.engine.trials import Setup, initial_quaternions, run_batch, run_trials


def goals(robot, n, seed):
    rng = np.random.default_rng(seed)
    g = rng.normal(size=(n, 3)) * robot.half_extent * 3
    if robot.dim == 2:
        g[:, 2] = 0
    # include goals exactly on the box planes and on its axes
    g[: n // 10] = np.round(g[: n // 10] / robot.half_extent) * robot.half_extent
    return g


@pytest.mark.parametrize("size,s", [((10, 10, 10), 1.0), ((3, 4, 5), 10 / 3), ((1, 4, 2), 0.7),
                                    ((6, 3), 1.0), ((1, 1), 1.0), ((64, 2, 2), 10 / 64)])
def test_aggregated_pumps_identical_and_wrench_equal(size, s):
    robot = box(size, module_size=s)
    p = Params()
    per_face = face_wrenches(robot, p)
    cl = BoxClasses.build(robot, per_face)
    assert len(cl.codes) <= 3 ** robot.dim
    g = goals(robot, 400, 1)
    for name in controllers.names():
        ctl = controllers.get(name)
        if ctl.dim != robot.dim:
            continue
        ref_pumps, ref_lines = ctl.act(robot, robot.contact, visible_box(robot, g))
        masks, lines = cl.masks(ctl, cl.front(g))
        np.testing.assert_array_equal(cl.expand(robot, masks), ref_pumps)
        np.testing.assert_array_equal((lines[:, None] >> np.arange(ctl.num_lines)) & 1 == 1, ref_lines)
        w_ref = pump_wrench(per_face, ref_pumps)
        w, n = cl.wrench_and_count(masks)
        scale = np.abs(w_ref).max() + 1e-300
        assert np.abs(w - w_ref).max() <= 1e-9 * scale
        np.testing.assert_array_equal(n, ref_pumps.sum(1))
        if s == 1.0:
            np.testing.assert_array_equal(w, w_ref)        # binary fractions: exact


CASES = [("3d-2sp", 0.0), ("3d-0sp", 0.0), ("3d-2sp", 0.2)]


@pytest.mark.parametrize("name,noise", CASES)
def test_aggregated_control_with_reference_drag_is_bit_identical(name, noise):
    """Same pumps, and (s = 1) the same wrench bits: whole trials are identical."""
    p = Params(distance=12.0, duration=150.0, actuation_noise=noise)
    r, ctl = box((4, 3, 5)), controllers.get(name)
    ref_setup, agg_setup = Setup(r, ctl, p, "reference"), Setup(r, ctl, p, "aggregated")
    object.__setattr__(agg_setup, "drag_fn", drag_wrench_reference)
    q0 = initial_quaternions(r, 5, np.arange(8))
    ref = run_batch(ref_setup, 5, np.arange(8), q0)
    agg = run_batch(agg_setup, 5, np.arange(8), q0)
    assert ref == agg and any(x["reached"] for x in ref)


@pytest.mark.parametrize("name,noise", CASES)
def test_aggregated_trials_match_reference(name, noise):
    """With the moment-form drag too: same outcomes, continuous fields to 1e-6."""
    p = Params(distance=12.0, duration=150.0, actuation_noise=noise)
    r, ctl = box((4, 3, 5)), controllers.get(name)
    ref = run_trials(r, ctl, p, trials=8, seed=5, path="reference")
    agg = run_trials(r, ctl, p, trials=8, seed=5, path="aggregated")
    assert {x["path"] for x in agg} == {"aggregated"} and any(x["reached"] for x in ref)
    for a, b in zip(ref, agg):
        for key in ("success", "reached", "time", "contact_faces", "contact_region", "q0", "pump_seconds"):
            assert a[key] == b[key], key
        assert a["final_distance"] == pytest.approx(b["final_distance"], abs=1e-6)


def test_auto_path_choice():
    r = box((3, 3, 3))
    ctl = controllers.get("3d-2sp")
    assert run_trials(r, ctl, Params(distance=8.0, duration=1.0), trials=1)[0]["path"] == "compiled"
    noisy = Params(distance=8.0, duration=1.0, sensor_noise=0.1, contact_noise=True)
    assert run_trials(r, ctl, noisy, trials=1)[0]["path"] == "per-module"
    quasi = Params(distance=8.0, duration=1.0, quasi_static=True)
    assert run_trials(r, ctl, quasi, trials=1)[0]["path"] == "aggregated"


def test_per_module_path_matches_reference_with_noise():
    p = Params(distance=10.0, duration=100.0, sensor_noise=0.05, actuation_noise=0.1)
    r, ctl = box((3, 4, 3)), controllers.get("3d-0sp")
    ref = run_trials(r, ctl, p, trials=8, seed=2, path="reference")
    fast = run_trials(r, ctl, p, trials=8, seed=2, path="per-module")
    assert any(x["reached"] for x in ref)
    for a, b in zip(ref, fast):
        for key in ("success", "reached", "time", "contact_faces", "pump_seconds"):
            assert a[key] == b[key], key
