"""Goal sensing: the engine's readings (plane ranks + voxel traversal) against the brute-force oracle."""
import numpy as np
import pytest

from mhpsim import controllers
from mhpsim.engine.oracle import distance
from mhpsim.engine.plan import sense_tables
from mhpsim.engine.probe import control_at
from mhpsim.model.robot import Robot, box, parse_shape_text
from mhpsim.physics.sensing import visible_bruteforce


def random_goals(robot, n, rng, spread=3.0):
    lo, hi = robot.bbox_body
    centre, size = (lo + hi) / 2, (hi - lo)
    g = centre + (rng.random((n, 3)) - 0.5) * size * spread
    if robot.dim == 2:
        g[:, 2] = 0.0
    return g[distance(robot, g) > 1e-6]           # keep goals outside the robot


def engine_readings(robot, g):
    """(B, F) goal readings of the actuated outer faces, from the engine."""
    ctl = controllers.get("3d-0sp" if robot.dim == 3 else "2d-0sp")
    return control_at(robot, ctl, g).d


def oracle_readings(robot, g):
    act = robot.ext_active
    return visible_bruteforce(robot, g)[:, robot.ext_module[act], robot.ext_face[act]]


@pytest.mark.parametrize("size", [(3, 2, 2), (2, 3), (4, 1, 3), (1, 1, 1)])
def test_box_readings_equal_bruteforce(size):
    rng = np.random.default_rng(2)
    r = box(size, module_size=0.7)
    g = random_goals(r, 300, rng)
    d = engine_readings(r, g)
    np.testing.assert_array_equal(d, oracle_readings(r, g))
    # Theorem 1: all goal sensors of at least one robot face see the goal
    faces = r.ext_face[r.ext_active]
    whole = [np.all(d[:, faces == j], axis=1) for j in range(r.n_faces)]
    assert np.all(np.any(np.stack(whole, 1), axis=1))


SHAPES = {
    "L": "X..\nX..\nXXX\n",
    "U": "X.X\nX.X\nXXX\n",
    "plus": ".X.\nXXX\n.X.\n",
    "3d": "XXX\nX.X\nXXX\n---\nX..\n...\n..X\n",
    "cup": "XXX\nXXX\nXXX\n---\nXXX\nX.X\nXXX\n---\nXXX\nX.X\nXXX\n",
}


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_nonconvex_readings_equal_bruteforce(name):
    rng = np.random.default_rng(3)
    r = parse_shape_text(SHAPES[name])
    g = random_goals(r, 600, rng, spread=4.0)
    d = engine_readings(r, g)
    np.testing.assert_array_equal(d, oracle_readings(r, g))
    assert len(sense_tables(r).occ_mod) > 0


def test_box_minus_corner_and_random_polycube():
    rng = np.random.default_rng(5)
    cells = np.array([(i, j, k) for i in range(4) for j in range(3) for k in range(3) if (i, j, k) != (0, 0, 0)])
    corner = Robot(cells, dim=3)
    assert len(sense_tables(corner).occ_mod) == 3          # only the three faces of the notch
    g = random_goals(corner, 400, rng, spread=5.0)
    np.testing.assert_array_equal(engine_readings(corner, g), oracle_readings(corner, g))
    # a random tree-like polycube
    occ = {(0, 0, 0)}
    steps = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    while len(occ) < 25:
        c = list(occ)[rng.integers(len(occ))]
        occ.add(tuple(int(v) for v in np.array(c) + steps[rng.integers(6)]))
    tree = Robot(np.array(sorted(occ)), dim=3)
    g = random_goals(tree, 300, rng, spread=3.0)
    np.testing.assert_array_equal(engine_readings(tree, g), oracle_readings(tree, g))


def test_u_shape_hides_goal_from_inner_face():
    # U open at the top: cells x in {0, 2} for y in {1, 2}, bottom row y = 0.
    r = parse_shape_text("X.X\nX.X\nXXX\n")
    com = r.com_lattice
    act = r.ext_active
    mods, faces = r.ext_module[act], r.ext_face[act]
    left_arm = [i for i, c in enumerate(r.cells.tolist()) if c[0] == 0 and c[1] == 1][0]
    right_arm = [i for i, c in enumerate(r.cells.tolist()) if c[0] == 2 and c[1] == 1][0]
    col = {(m, f): j for j, (m, f) in enumerate(zip(mods.tolist(), faces.tolist()))}
    # goal far to the right at the height of the arms: the left arm's +X face faces it, the right arm hides it
    g = (np.array([[10.0, 1.5, 0.5]]) - com) * r.module_size
    d = engine_readings(r, g)[0]
    assert not d[col[(left_arm, 1)]]
    assert d[col[(right_arm, 1)]]
    # goal above the gap: the inner faces of both arms see it through the opening
    g2 = (np.array([[1.5, 8.0, 0.5]]) - com) * r.module_size
    d2 = engine_readings(r, g2)[0]
    assert d2[col[(left_arm, 1)]] and d2[col[(right_arm, 0)]]
