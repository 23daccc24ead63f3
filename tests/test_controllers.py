import itertools

import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.controllers.boolexpr import ParseError, evaluate, parse_controller_text, to_text
from mhpsim.controllers import from_text
from mhpsim.errors import MhpsimError

ALL = controllers.names()


@pytest.mark.parametrize("name", ALL)
def test_truth_tables_equal_direct_evaluation_over_every_input(name):
    ctl = controllers.get(name)
    nf, M = ctl.n_faces, ctl.num_lines
    n_bits = 4 * ctl.dim + M
    idx = np.arange(2**n_bits)
    bits = (idx[:, None] >> np.arange(n_bits)) & 1 == 1
    c, d, b = bits[:, :nf], bits[:, nf:2 * nf], bits[:, 2 * nf:]
    fast_p = ctl.pumps(c, d, b)
    fast_l = ctl.lines(c, d)
    for row in range(2**n_bits):
        env = {f"c{i + 1}": c[row, i] for i in range(nf)}
        env.update({f"d{i + 1}": d[row, i] for i in range(nf)})
        env.update({ln: b[row, k] for k, ln in enumerate(ctl.line_names)})
        for i in range(nf):
            assert fast_p[row, i] == evaluate(ctl.equations[f"p{i + 1}"].expr, env)
        for k, ln in enumerate(ctl.line_names):
            assert fast_l[row, k] == evaluate(ctl.equations[ln].expr, env)


def test_paper_equations_spot_checks():
    # 2D-1SP, Lemma 1: b1 = 0 -> only p2 = ~c2
    c = controllers.get("2d-1sp")
    assert c.num_lines == 1 and c.dim == 2
    assert c.pumps([0, 1, 1, 1], [1, 0, 0, 0], [0]).tolist() == [False, False, False, False]
    assert c.pumps([1, 0, 1, 1], [0, 0, 0, 0], [0]).tolist() == [False, True, False, False]
    # corner module (faces 1 and 3 external) with b1 = 1 fires p1
    assert c.pumps([0, 1, 0, 1], [0, 0, 0, 0], [1]).tolist() == [True, False, False, False]
    assert c.lines([1, 1, 1, 1], [0, 0, 0, 1]).tolist() == [True]
    assert c.lines([1, 1, 1, 1], [1, 0, 0, 0]).tolist() == [False]
    c3 = controllers.get("3d-2sp")
    assert c3.lines([1] * 6, [0, 0, 0, 0, 1, 0]).tolist() == [False, True]
    assert controllers.get("2D-OSP") is controllers.get("2d-0sp")


def test_api_shapes_and_broadcasting():
    ctl = controllers.get("3d-2sp")
    c = np.zeros((5, 7, 6), bool)
    d = np.zeros((5, 7, 6), bool)
    assert ctl.lines(c, d).shape == (5, 7, 2)
    assert ctl.pumps(c, d, np.zeros((5, 7, 2), bool)).shape == (5, 7, 6)
    assert ctl.pumps(c[0, 0], d, np.zeros(2, bool)).shape == (5, 7, 6)   # broadcast
    with pytest.raises(MhpsimError, match="last axis 6"):
        ctl.lines(np.zeros(4, bool), np.zeros(6, bool))
    z = controllers.get("3d-0sp")
    assert z.num_lines == 0 and z.lines(np.zeros(6), np.zeros(6)).shape == (0,)


def test_parser_syntax_variants_agree():
    a = from_text("dim: 2\np1 = ~c1 ~d1 | ~c1 ~c3 d3\np2 = c2\np3 = 0\np4 = 1\n")
    b = from_text("dim: 2\np1 = !c1 & !d1 + (!c1 * !c3 * d3)\np2 = (c2)\np3 = 0\np4 = 1\n")
    np.testing.assert_array_equal(a.pump_table, b.pump_table)
    # canonical text round-trips
    meta, eqs = parse_controller_text("dim: 2\np1 = ~(c1 | d2) c3 | ~~d4\n")
    again = parse_controller_text("dim: 2\np1 = " + to_text(eqs[0].expr) + "\n")[1][0]
    for bits in itertools.product([0, 1], repeat=4):
        env = {"c1": bits[0], "d2": bits[1], "c3": bits[2], "d4": bits[3]}
        assert evaluate(eqs[0].expr, env) == evaluate(again.expr, env)


@pytest.mark.parametrize("text, where, what", [
    ("dim: 2\np1 = ~c1 & \np2=0\np3=0\np4=0\n", ":2:", "ends too early"),
    ("dim: 2\np1 = c1 $ d1\np2=0\np3=0\np4=0\n", ":2:9", "unexpected character"),
    ("dim: 2\np1 = (c1 | d1\np2=0\np3=0\np4=0\n", ":2:", "expected ')'"),
    ("dim: 2\np1 = c1 d5\np2=0\np3=0\np4=0\n", ":2:9", "d5 does not exist in 2D"),
    ("dim: 2\np1 = c1\np2=0\np3=0\np4=0\np5 = c1\n", ":6:1", "p5 does not exist in 2D"),
    ("dim: 3\np1 = b1\np2=0\np3=0\np4=0\np5=0\np6=0\n", ":2:6", "b1 is used but no"),
    ("dim: 2\nb1 = b1\np1 = 0\np2=0\np3=0\np4=0\n", ":2:6", "may not read itself"),
    ("dim: 2\np1 = c1\np1 = c2\np2=0\np3=0\np4=0\n", ":3:1", "defined twice"),
    ("dim: 2\np1 = c1\np2=0\np3=0\n", "", "p4 is not defined"),
    ("p1 = c1\n", "", "dim: 2"),
    ("dim: 2\nq1 = c1\n", ":2:1", "left side"),
    ("dim: 2\np1 = x7\np2=0\np3=0\np4=0\n", ":2:6", "unknown name 'x7'"),
    ("dim: 2\nthis is not an equation\n", ":2:1", "expected"),
])
def test_parse_errors_name_line_and_column(text, where, what):
    with pytest.raises(ParseError) as e:
        from_text(text, source="t.ctl")
    msg = str(e.value)
    assert what in msg
    assert msg.startswith("t.ctl" + where)


def test_user_controller_file(tmp_path):
    p = tmp_path / "mine.ctl"
    p.write_text("# my controller\ndim: 2\nb1 = d2\np1 = 0\np2 = ~b1 ~c2\np3 = b1 ~c3 ~c2\np4 = b1 ~c4 ~c1\n")
    ctl = controllers.get(str(p))
    assert ctl.name == "mine" and ctl.num_lines == 1
    with pytest.raises(MhpsimError, match="does not exist"):
        controllers.get(str(tmp_path / "nope.ctl"))
    with pytest.raises(MhpsimError, match="unknown controller"):
        controllers.get("4d-9sp")


def test_describe_counts():
    ctl = controllers.get("2d-1sp")
    counts = ctl.pump_on_counts()
    # p2 = b1 ~c2 ~c4 | ~b1 ~c2: on for b1=1 (1/4 of c2,c4) + b1=0 (1/2 of c2) of 2^9 inputs
    assert counts["p2"] == 2**9 * (0.5 * 0.25 + 0.5 * 0.5)
    assert "p2 = b1 ~c2 ~c4 | ~b1 ~c2" in ctl.describe()


def _random_expr(rng, names, depth):
    r = rng.random()
    if depth == 0 or r < 0.25:
        return ("var", names[rng.integers(len(names))]) if rng.random() < 0.9 else ("const", bool(rng.random() < 0.5))
    if r < 0.4:
        return ("not", _random_expr(rng, names, depth - 1))
    parts = tuple(_random_expr(rng, names, depth - 1) for _ in range(rng.integers(1, 5)))
    if r < 0.6:
        return ("atleast", int(rng.integers(-1, len(parts) + 2)), parts)
    return ("and" if r < 0.8 else "or", parts)


def test_packed_truth_tables_equal_the_boolean_arrays():
    """evaluate_words (64 inputs a word) against evaluate_array (one bool per input) on random
    expression trees of 1..9 variables, atleast() with k from -1 to past its count included."""
    from mhpsim.controllers.boolexpr import evaluate_array, evaluate_words, input_words, unpack_words
    rng = np.random.default_rng(3)
    for n_bits in range(1, 10):
        names = [f"v{i}" for i in range(n_bits)]
        idx = np.arange(2**n_bits)
        arrays = {n: (idx >> i) & 1 == 1 for i, n in enumerate(names)}
        words = input_words(n_bits)
        env = dict(zip(names, words))
        for _ in range(40):
            e = _random_expr(rng, names, 4)
            want = evaluate_array(e, arrays, idx.shape)
            got = unpack_words(evaluate_words(e, env, len(words[0])), n_bits)
            assert got.shape == want.shape and np.array_equal(got.astype(bool), want), e


def test_memory_tables_equal_direct_evaluation():
    """The line and pump tables of a controller whose state copies its lines (3d-nonconvex: 21
    input bits) against evaluate() input by input, on sampled inputs."""
    ctl = controllers.get("3d-nonconvex")
    lt, pt = ctl.memory_tables
    nf, M, S = ctl.n_faces, ctl.num_lines, ctl.num_state
    assert pt.shape == (2 ** (2 * nf + M + S),) and lt.shape == (2 ** (2 * nf),)
    rng = np.random.default_rng(0)
    for row in rng.integers(0, len(pt), 1500):
        bit = lambda k: bool((int(row) >> k) & 1)
        env = {f"c{i + 1}": bit(i) for i in range(nf)} | {f"d{i + 1}": bit(nf + i) for i in range(nf)}
        env |= {ln: bit(2 * nf + k) for k, ln in enumerate(ctl.line_names)}
        env |= {nm: bit(2 * nf + M + j) for j, nm in enumerate(ctl.state_names)}
        for i in range(nf):
            assert bool((pt[row] >> i) & 1) == evaluate(ctl.equations[f"p{i + 1}"].expr, env)
        r = int(row) & (len(lt) - 1)
        for k, ln in enumerate(ctl.line_names):
            assert bool((lt[r] >> k) & 1) == evaluate(ctl.equations[ln].expr, env)
