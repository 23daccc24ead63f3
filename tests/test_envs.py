"""Learning interfaces (docs/learning.md): Gymnasium and PettingZoo conformance, seeding that
reproduces mhpsim run, and errors."""
import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

import mhpsim  # noqa: E402
import mhpsim.envs as envs  # noqa: E402
from mhpsim.engine.trials import run_trials  # noqa: E402
from mhpsim.errors import MhpsimError  # noqa: E402


def test_gymnasium_checker_passes():
    from gymnasium.utils.env_checker import check_env
    env = gym.make(envs.ENV_ID, size=(3, 3, 3), distance=10.0, duration=50.0)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space == gym.spaces.MultiBinary(54) and env.action_space == gym.spaces.MultiBinary(54)


@pytest.mark.parametrize("name,size,extra", [("3d-2sp", (4, 4, 4), {}), ("3d-5sp", None, {"shape": "cup"}),
                                             ("2d-1sp", (5, 3), {"goal_motion": "linear:0.05"})])
def test_the_paper_controller_plugged_in_reproduces_mhpsim_run(name, size, extra):
    ctl = mhpsim.controller(name)
    opts = dict(distance=20.0, duration=300.0, **extra)
    if size is not None:
        opts["size"] = size
    env = gym.make(envs.ENV_ID, **opts)
    sim = env.unwrapped.sim
    policy = envs.controller_policy(ctl, sim.robot)
    got = []
    env.reset(seed=5)
    for ep in range(5):
        if ep:
            env.reset()
        done = False
        while not done:
            pumps, _ = policy(*sim.module_bits())
            _, _, term, trunc, info = env.step(pumps.astype(np.int8))
            done = term or trunc
        got.append(info)
    robot = sim.robot
    p = mhpsim.Params(**{k: v for k, v in opts.items() if k not in ("size", "shape")})
    ref = run_trials(robot, ctl, p, trials=5, seed=5)
    for a, b in zip(got, ref):
        for k in ("trial", "success", "reached", "time", "contact_faces", "pump_seconds", "q0"):
            assert a[k] == b[k], (k, a[k], b[k])


def test_pettingzoo_parallel_api():
    from pettingzoo.test import parallel_api_test
    env = envs.modular_parallel_env(size=(2, 2, 2), distance=6.0, duration=20.0, lines=2)
    parallel_api_test(env, num_cycles=40)
    obs, _ = env.reset(seed=1)
    assert len(obs) == 8 and obs["module_0"].shape == (14,)


def test_bad_options_and_actions_are_named():
    with pytest.raises(MhpsimError, match="'speed'"):
        gym.make(envs.ENV_ID, speed=3)
    with pytest.raises(MhpsimError, match="modules"):
        gym.make(envs.ENV_ID, size=(1000, 1000, 1000))
    env = gym.make(envs.ENV_ID, size=(3, 3, 3), distance=10.0, duration=20.0).unwrapped
    env.reset(seed=0)
    with pytest.raises(MhpsimError, match="54 bits"):
        env.step(np.zeros(5, np.int8))
    with pytest.raises(MhpsimError, match="trial"):
        env.reset(options={"trial": -1})
    with pytest.raises(MhpsimError, match="not a Boolean"):
        envs.controller_policy(mhpsim.controller("centralized"), env.sim.robot)
    with pytest.raises(MhpsimError, match="lines"):
        envs.modular_parallel_env(size=(2, 2, 2), lines=9)


def test_render_rgb_array():
    env = gym.make(envs.ENV_ID, size=(3, 3, 3), distance=10.0, duration=20.0, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8


def test_vector_env_with_the_table_policy_reproduces_mhpsim_run():
    ctl = mhpsim.controller("3d-5sp")
    ve = envs.vector_env(5, size=(3, 4, 3), distance=15.0, duration=250.0)
    assert isinstance(ve, gym.vector.VectorEnv) and ve.action_space.shape == (5, ve.single_action_space.n)
    policy = envs.table_policy(ctl, ve.robot)
    obs, info = ve.reset(seed=9)
    assert list(info["trial"]) == [0, 1, 2, 3, 4]
    got = {}
    while not all(t in got for t in range(12)):
        obs, reward, term, trunc, info = ve.step(policy(obs))
        assert reward.shape == (5,) and obs.shape == (5, ve.single_observation_space.n)
        for b in np.nonzero(term | trunc)[0]:
            got[int(info["trial"][b])] = (bool(info["success"][b]), float(info["time"][b]), float(info["pump_seconds"][b]))
    ref = run_trials(ve.robot, ctl, mhpsim.Params(distance=15.0, duration=250.0), trials=12, seed=9)
    for r in ref:
        s, t, ps = got[r["trial"]]
        assert s == r["success"] and ps == r["pump_seconds"]
        assert (np.isnan(t) and r["time"] is None) or t == r["time"]
    # the table policy equals the per-module reference policy on the same readings
    sim = envs.Trial(ve.robot, ve.params)
    ref_policy = envs.controller_policy(ctl, ve.robot)
    rng = np.random.default_rng(0)
    o = rng.random((20, ve.single_action_space.n)) < 0.3
    c = ve.robot.contact[:, :6]
    for row, pumps in zip(o, policy(o)):
        d = np.zeros((ve.robot.n_modules, 6), bool)
        d[sim.face_mod, sim.face_bit] = row
        assert np.array_equal(ref_policy(c, d)[0], pumps)
    one = envs.vector_env(5, threads=1, size=(3, 4, 3), distance=15.0, duration=250.0)
    o1, _ = one.reset(seed=9)
    o2, _ = ve.reset(seed=9)
    for _ in range(30):
        o1, r1, *_ = one.step(policy(o1))
        o2, r2, *_ = ve.step(policy(o2))
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)      # threads do not change results
    with pytest.raises(MhpsimError, match="actions must have shape"):
        ve.step(np.zeros((4, 3)))
    with pytest.raises(MhpsimError, match="num_envs"):
        envs.vector_env(0, size=(3, 3, 3))


def test_table_policy_does_not_depend_on_its_threads():
    robot = mhpsim.box((4, 3, 3))
    ctl = mhpsim.controller("3d-2sp")
    o = np.random.default_rng(3).random((301, int(robot.ext_active.sum()))) < 0.4
    one = envs.table_policy(ctl, robot, threads=1)(o)
    assert np.array_equal(envs.table_policy(ctl, robot, threads=3)(o), one)
    assert np.array_equal(envs.table_policy(ctl, robot)(o[:7]), one[:7])
    with pytest.raises(mhpsim.MhpsimError, match="threads"):
        envs.table_policy(ctl, robot, threads=0)
