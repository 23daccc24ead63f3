"""Noise models (docs/model.md "Noise models"): replace, flip and held on the engine against
the oracle (the same trials where they share streams, the same distribution otherwise)."""
import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.engine import kernels, oracle, rng
from mhpsim.engine.plan import Plan, new_work
from mhpsim.engine.trials import rollout, run_trials
from mhpsim.errors import MhpsimError
from mhpsim.model.params import Params
from mhpsim.model.robot import box, parse_shape_text
from mhpsim.physics.actuation import face_wrenches

CUP = parse_shape_text("XXX\nXXX\nXXX\n---\nXXX\nX.X\nXXX\n", name="cup")
KEYS = ("success", "reached", "time", "contact_faces", "pump_seconds")


def _params(model, **kw):
    return Params(noise_model=model, noise_hold=2.0 if model == "burst" else 0.0, **kw)


@pytest.mark.parametrize("model,name,robot", [("flip", "3d-2sp", box((3, 2, 3))), ("flip", "centralized", box((3, 3, 2))),
                                              ("held", "3d-0sp", CUP), ("held", "2d-1sp", box((4, 3))),
                                              ("held", "3d-2sp", box((3, 2, 3))), ("held", "centralized", box((3, 3, 2))),
                                              ("burst", "3d-2sp", box((3, 2, 3))), ("burst", "centralized", box((3, 3, 2))),
                                              ("burst", "2d-1sp", box((4, 3)))],
                         ids=lambda x: getattr(x, "name", x))
def test_actuation_noise_models_give_the_oracle_trials(model, name, robot):
    p = _params(model, distance=8.0, duration=100.0, actuation_noise=0.3)
    ctl = controllers.get(name)
    eng = run_trials(robot, ctl, p, trials=4, seed=5)
    ref = run_trials(robot, ctl, p, trials=4, seed=5, path="oracle")
    for a, b in zip(eng, ref):
        for k in KEYS:
            assert a[k] == b[k], (k, a["trial"], a[k], b[k])
    assert eng != run_trials(robot, ctl, Params(distance=8.0, duration=100.0, actuation_noise=0.3), trials=4, seed=5)


def _z(a, b):
    se = np.sqrt(a.var() / len(a) + b.var() / len(b))
    return abs(a.mean() - b.mean()) / se if se > 0 else abs(a.mean() - b.mean()) * 1e9


@pytest.mark.parametrize("model,name,robot,ps,pa,contact", [
    ("replace", "3d-2sp", box((3, 3, 3)), 0.2, 0.0, False), ("flip", "3d-2sp", box((3, 3, 3)), 0.2, 0.0, False),
    ("held", "3d-2sp", box((3, 3, 3)), 0.2, 0.0, False), ("burst", "3d-2sp", box((3, 3, 3)), 0.2, 0.0, False),
    ("flip", "3d-5sp", CUP, 0.1, 0.2, True), ("held", "3d-5sp", CUP, 0.1, 0.2, True),
    ("burst", "2d-2sp", box((4, 3)), 0.3, 0.1, False), ("held", "2d-2sp", box((4, 3)), 0.3, 0.1, False),
    ("replace", "3d-nonconvex", box((3, 3, 3)), 0.3, 0.0, False), ("held", "3d-nonconvex", box((3, 3, 3)), 0.2, 0.1, True)],
    ids=lambda x: getattr(x, "name", x))
def test_one_step_distribution_matches_the_oracle(model, name, robot, ps, pa, contact):
    ctl = controllers.get(name)
    p = _params(model, sensor_noise=ps, actuation_noise=pa, contact_noise=contact, distance=20.0)
    pl = Plan(robot, ctl, p)
    n = 4000
    g = np.array([30.0, 20.0, -25.0]) if robot.dim == 3 else np.array([30.0, 20.0, 0.0])
    count, lines, wrench = np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros((n, 6))
    kernels.sample_boolean_control(pl.sense, pl.geometry, pl.control, pl.noise,
                                   new_work(robot, pl.sense, pl.burst_bits), g,
                                   np.uint64(1), np.arange(n, dtype=np.int64), 3, count, lines, wrench, False)
    trials = np.arange(n)
    c, d = oracle.sense(robot, p, np.broadcast_to(g, (n, 3)).copy(), 2, trials, 3)
    state = np.broadcast_to(np.array(getattr(ctl, "state_init", ()), bool),
                            (n, robot.n_modules, len(getattr(ctl, "state_names", ())))).copy()   # its first step
    pumps, ref_lines, _ = oracle.boolean_act(robot, ctl, c, d, state)
    if pa > 0:
        pumps = oracle._noisy(p, pumps, 2, trials, 3, rng.ACTUATION, rng.HELD_ACTUATION, pumps.shape[1])
    ref_w = pumps.astype(float) @ face_wrenches(robot, p)
    assert _z(count.astype(float), pumps.sum(axis=1).astype(float)) < 4.5
    for j in range(6):
        assert _z(wrench[:, j], ref_w[:, j]) < 4.5, j
    ref_code = (ref_lines.astype(np.int64) << np.arange(ctl.num_lines)).sum(axis=1)
    for s in range(1 << ctl.num_lines):
        assert _z((lines == s).astype(float), (ref_code == s).astype(float)) < 4.5, s


def test_sensor_flip_at_p_is_replace_at_2p():
    robot, ctl = box((3, 3, 3)), controllers.get("3d-2sp")
    g = np.array([30.0, 20.0, -25.0])
    out = {}
    for model, ps in (("flip", 0.15), ("replace", 0.3)):
        pl = Plan(robot, ctl, Params(sensor_noise=ps, distance=20.0, noise_model=model))
        n = 6000
        count, lines, wrench = np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros((n, 6))
        kernels.sample_boolean_control(pl.sense, pl.geometry, pl.control, pl.noise, new_work(robot, pl.sense), g,
                                       np.uint64(7 if model == "flip" else 8), np.arange(n, dtype=np.int64), 0,
                                       count, lines, wrench, False)
        out[model] = (count, lines)
    assert _z(out["flip"][0].astype(float), out["replace"][0].astype(float)) < 4.5
    for s in range(4):
        assert _z((out["flip"][1] == s).astype(float), (out["replace"][1] == s).astype(float)) < 4.5


def _echo():
    """3D-2SP with one state bit per line, each the line's last value (a line memory), and an extra pump on
    face 2 in the step where line 1 turns on: its pumps differ between two steps of one rank code."""
    c = controllers.get("3d-2sp")
    eqs = {t: c.equations[t].text for t in list(c.line_names) + [f"p{i + 1}" for i in range(c.n_faces)]}
    eqs["p2"] = f"({eqs['p2']}) | (b1 & ~m1)"
    from mhpsim.controllers.boolean import from_text
    return from_text("dim: 3\nstate: m1 m2\nm1' = b1\nm2' = b2\n" + "\n".join(f"{t} = {e}" for t, e in eqs.items())
                     + "\n", name="echo")


@pytest.mark.parametrize("name,robot,ps,pa,contact", [
    ("3d-2sp", box((4, 3, 3)), 0.02, 0.0, False), ("3d-0sp", box((3, 3, 3)), 0.05, 0.3, True),
    ("3d-5sp", box((3, 4, 3)), 0.0, 0.4, False), ("3d-nonconvex", box((4, 4, 3)), 0.3, 0.1, False),
    ("echo", box((3, 3, 4)), 0.0, 0.2, False), ("2d-2sp", box((4, 3)), 0.3, 0.2, False),
    ("3d-2sp", CUP, 0.2, 0.2, False), ("3d-robust", box((4, 4, 4)), 0.3, 0.1, False),
    ("3d-robust", box((3, 4, 3)), 0.005, 0.0, True), ("3d-0sp", CUP, 0.004, 0.0, False)],
    ids=lambda x: getattr(x, "name", x))
def test_held_draws_made_once_give_the_same_trials(name, robot, ps, pa, contact):
    """The held model's draws are the trial's, so the engine makes them once and keeps each step's control
    per (rank code, state) (kernels.held_control, pump_draws, held_pump_sums): the same trials as a
    recorded run, which computes every step afresh, and as one trial per call (a cache that outlived its
    trial would give the next trial the last one's pumps); 3D-robust (state, quorum lines) with its sensor
    draws kept per trial as words of the bit-sliced evaluation (sensor noise 0.3: stateful._word_noise)
    and as the exception list of the class units (0.005: kernels.held_sensor_masks)."""
    p = Params(noise_model="held", sensor_noise=ps, actuation_noise=pa, contact_noise=contact, distance=10.0,
               duration=80.0)
    ctl = _echo() if name == "echo" else controllers.get(name)
    from mhpsim.engine.plan import line_memory_of
    assert name != "echo" or line_memory_of(ctl)
    pl = Plan(robot, ctl, p)
    if name == "3d-robust":
        assert pl.control.by_words == (ps >= 0.01)
    if robot is CUP and ps < 0.01:
        assert not pl.noise.dense and pl.sense.occ_mod.shape[0] > 0     # the exception list, sight lines

    idx = np.arange(6)
    from mhpsim.engine.trials import initial_quaternions
    q0 = initial_quaternions(robot, 4, idx)
    ref, _ = pl.run(4, idx, q0, threads=1)
    rec, _ = pl.run(4, idx, q0, threads=1, stride=5)
    alone = [pl.run(4, idx[i:i + 1], q0[i:i + 1], threads=1)[0] for i in idx]
    for field, a in zip(ref._fields, ref):
        assert np.array_equal(a, getattr(rec, field), equal_nan=True), field
        assert np.array_equal(a, np.concatenate([getattr(o, field) for o in alone]), equal_nan=True), field
    assert ref.pump_count.sum() > 0 and len(set(ref.final_dist.tolist())) > 1


def test_held_faults_stay_all_trial_and_flip_negates():
    r, ctl = box((3, 3, 3)), controllers.get("3d-0sp")
    # held with P = 1: every sensor faulty, so every goal reading is one fixed value all trial long
    _, rec = rollout(r, ctl, Params(distance=8.0, duration=30.0, sensor_noise=1.0, noise_model="held"), trials=4,
                     stride=1)
    for b in range(4):
        d = rec.d[b, rec.valid[b]]
        assert (d == d[0]).all()
    _, rec = rollout(r, ctl, Params(distance=8.0, duration=30.0, actuation_noise=1.0, noise_model="held"), trials=4,
                     stride=1)
    for b in range(4):
        pm = rec.pumps[b, rec.valid[b]]
        assert (pm == pm[0]).all() and 0 < pm[0].mean() < 1
    # flip with P = 1: every pump is the negation of the controller's decision
    pl = Plan(r, ctl, Params(distance=20.0, actuation_noise=1.0, noise_model="flip"))
    pl0 = Plan(r, ctl, Params(distance=20.0))
    g = np.array([30.0, 20.0, -25.0])
    c1, c0 = np.zeros(3, np.int64), np.zeros(3, np.int64)
    for plan, cnt in ((pl, c1), (pl0, c0)):
        kernels.sample_boolean_control(plan.sense, plan.geometry, plan.control, plan.noise, new_work(r, plan.sense), g,
                                       np.uint64(1), np.arange(3, dtype=np.int64), 0, cnt, np.zeros(3, np.int64),
                                       np.zeros((3, 6)), False)
    assert (c1 == len(pl.per_face) - c0).all()


@pytest.mark.parametrize("hold", [0.1, 3.0])
def test_sensor_bursts_over_whole_trials_agree_with_the_oracle(hold):
    """Bursts make the noise correlated in time: whole trials, engine against oracle, in
    distribution (success, pump-seconds); hold = dt is the replace model."""
    r, ctl = box((2, 2, 2)), controllers.get("3d-2sp")
    p = Params(distance=5.0, duration=60.0, sensor_noise=0.005, actuation_noise=0.05, noise_model="burst",
               noise_hold=hold)
    n = 50
    a = run_trials(r, ctl, p, trials=n, seed=21)
    b = run_trials(r, ctl, p, trials=n, seed=22, path="oracle")
    for key in ("success", "pump_seconds"):
        x = np.array([t[key] for t in a], float)
        y = np.array([t[key] for t in b], float)
        assert _z(x, y) < 4.0, (key, x.mean(), y.mean())
    if hold == 0.1:
        c = run_trials(r, ctl, Params(distance=5.0, duration=60.0, sensor_noise=0.005, actuation_noise=0.05),
                       trials=n, seed=23)
        x = np.array([t["success"] for t in a], float)
        y = np.array([t["success"] for t in c], float)
        assert _z(x, y) < 4.0


def test_burst_holds_its_value_for_the_hold_time():
    r, ctl = box((3, 3, 3)), controllers.get("3d-0sp")
    # P = 1: every pump is hit every step (a new random value each step, as replace with P = 1);
    # P small, hold = whole trial: once hit a pump keeps its value to the end
    _, rec = rollout(r, ctl, Params(distance=8.0, duration=30.0, actuation_noise=0.02, noise_model="burst",
                                    noise_hold=30.0), trials=3, stride=1)
    _, ref = rollout(r, ctl, Params(distance=8.0, duration=30.0), trials=3, stride=1)
    for b in range(3):
        pm = rec.pumps[b, rec.valid[b]]
        changed = np.nonzero((pm != pm[0]).any(axis=0))[0]
        assert len(changed) < pm.shape[1]              # most pumps keep one value all trial


def test_noise_model_parameters_are_checked():
    for bad, words in [(dict(noise_model="gauss"), "noise model"), (dict(noise_model="burst"), "hold time"),
                       (dict(noise_model="held", noise_hold=2.0), "burst model only"),
                       (dict(noise_model="burst", noise_hold=-1.0), "hold time"),
                       (dict(noise_model="burst", noise_hold=1e9), "exceeds the duration")]:
        with pytest.raises(MhpsimError, match=words):
            Params(**bad)
    assert Params(noise_model="burst", noise_hold=0.36, dt=0.1).hold_steps == 4
    assert Params().as_dict()["noise_model"] == "replace"


def test_actuation_draws_give_the_uniform_comparisons_exactly():
    """kernels.actuation_draws (53-bit integer thresholds, branch-free) and kernels.nonzero_list give
    exactly the oracle's verdicts on its uniforms (rng.uniforms of the actuation stream): replaced iff
    u < p, drawn on iff u >= p / 2, also for p equal to a drawn uniform and for p one ulp above a
    small one (where p * 2^53 is not an integer)."""
    from collections import namedtuple
    from mhpsim.engine.plan import uniform_threshold
    n = 20000
    key = rng.keys(3, np.array([5]), 17, rng.ACTUATION)[0]
    u = rng.uniforms(3, np.array([5]), 17, rng.ACTUATION, n)[0]
    small = u[u < 2.0 ** -10]
    assert len(small) > 0
    ps = [0.0, 1.0, 0.5, 0.25, 0.1, 1 / 3, 0.9, 5e-324, 1 - 2 ** -53, float(u[7]), float(small[0]),
          float(np.nextafter(small[0], 1.0)), float(np.nextafter(small[0], 0.0)), float(np.nextafter(u[11], 1.0)),
          2 * float(u[13])]
    Thr = namedtuple("Thr", "pa_bits pa_half_bits")
    act, out = np.zeros(n, np.int64), np.zeros(n, np.int64)
    for p in ps:
        kernels.actuation_draws(Thr(uniform_threshold(p), uniform_threshold(p / 2)), key, n, act)
        want = np.where(u < p, np.where(u >= p / 2, 2, 1), 0)
        assert np.array_equal(act, want), p
        c = kernels.nonzero_list(act, n, out)
        assert np.array_equal(out[:c], np.nonzero(u < p)[0]), p


@pytest.mark.parametrize("model,name,robot,ps,pa,contact", [
    ("replace", "3d-2sp", box((4, 3, 3)), 0.15, 0.1, False), ("flip", "3d-5sp", CUP, 0.1, 0.0, True),
    ("held", "3d-0sp", CUP, 0.3, 0.2, False), ("replace", "2d-2sp", box((4, 3)), 0.2, 0.0, False),
    ("replace", "3d-5sp", parse_shape_text("XXX\nX.X\n---\nX..\n...\n", name="hook"), 0.4, 0.1, False),
    ("burst", "3d-0sp", box((3, 3, 3)), 0.2, 0.2, False), ("burst", "3d-2sp", CUP, 0.05, 0.3, True),
    ("replace", "3d-nonconvex", box((4, 4, 4)), 0.2, 0.1, False), ("flip", "3d-nonconvex", CUP, 0.1, 0.0, False)],
    ids=lambda x: getattr(x, "name", x))
def test_dense_and_exception_sensor_noise_give_the_same_trials(model, name, robot, ps, pa, contact):
    """Noise.dense (every surface module in turn) and the exception list compute the same exact pump
    census from the same draws, so the trials are identical, recorded or not (a recorded dense step
    lists its modules as exceptions too)."""
    p = _params(model, sensor_noise=ps, actuation_noise=pa, contact_noise=contact, distance=10.0, duration=60.0)
    ctl = controllers.get(name)
    pl = Plan(robot, ctl, p)
    idx = np.arange(12)
    from mhpsim.engine.trials import initial_quaternions
    q0 = initial_quaternions(robot, 3, idx)
    outs = []
    for dense in (False, True):
        pl.noise = pl.noise._replace(dense=dense)
        for stride in (0, 7):
            out, _ = pl.run(3, idx, q0, threads=1, stride=stride)
            outs.append(out)
    for o in outs[1:]:
        for a, b in zip(outs[0], o):
            assert np.array_equal(a, b, equal_nan=True)
    assert outs[0].pump_count.sum() > 0


def test_pump_census_wrench_equals_the_face_by_face_sum():
    """The census (integers per direction, docs/model.md "Lines and pumps") against the plain sum of
    each active face's force and torque, for random pump sets on a box and a cup."""
    from mhpsim.engine.plan import boolean_tables, sense_tables
    rs = np.random.default_rng(4)
    for robot in (box((5, 3, 2)), CUP, box((4, 3))):
        p = Params(distance=20.0)
        per_face = face_wrenches(robot, p)
        ctl = boolean_tables(robot, controllers.get("3d-2sp" if robot.dim == 3 else "2d-2sp"), per_face,
                             sense_tables(robot))
        for _ in range(20):
            on = rs.random(len(per_face)) < 0.4
            census = np.zeros((robot.n_faces, 4), np.int64)
            for f in np.nonzero(on)[0]:
                kernels.census_face(census, ctl, f, 1)
            thrust = np.zeros(6)
            count = kernels.census_wrench(ctl, census, thrust)
            assert count == on.sum()
            np.testing.assert_allclose(thrust, per_face[on].sum(axis=0), rtol=1e-12, atol=1e-12)


def test_alias_words_draw_each_mask_with_its_probability_exactly():
    """plan.alias_words: over every column and its threshold, the probability of each outcome is the
    table's (summed exactly from the thresholds), within 2^-(64 - bits) of the target."""
    from mhpsim.engine.plan import alias_words, flip_probs
    for bits, p in ((6, 0.5), (6, 1e-3), (4, 0.3), (12, 0.05), (6, 1e-300), (6, 1.0)):
        prob = flip_probs(bits, p)
        prob = prob / prob.sum()
        words = alias_words(prob, bits)
        n, low = 1 << bits, 64 - bits
        got = np.zeros(n)
        for c in range(n):
            w = int(words[c])
            keep = (w >> bits) / 2.0**low
            got[c] += keep / n
            got[w & (n - 1)] += (1 - keep) / n
        np.testing.assert_allclose(got, prob, rtol=0, atol=1e-15 + 4 * 2.0**-low * n)
        # and the compiled draw agrees with that reading of the table
        x = np.random.default_rng(bits).integers(0, 2**63, 2 * n + 2000, dtype=np.uint64) * np.uint64(2)
        x[:n] = np.arange(n, dtype=np.uint64) << np.uint64(low)             # every column's first word
        x[n:2 * n] = (np.arange(n, dtype=np.uint64) << np.uint64(low)) | np.uint64((1 << low) - 1)  # and last
        got = x.view(np.int64).copy()
        kernels.alias_masks(words, bits, got, np.zeros_like(got), len(got) - 7)          # the last 7 untouched
        for xi, gi in zip(x[:-7], got[:-7]):
            c = int(xi) >> low
            w = int(words[c])
            want = c if int(xi) & ((1 << low) - 1) < (w >> bits) else w & (n - 1)
            assert int(gi) == want
        assert np.array_equal(got[-7:], x[-7:].view(np.int64))
