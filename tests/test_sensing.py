import numpy as np
import pytest

from mhpsim.model.robot import box, parse_shape_text
from mhpsim.physics.sensing import (_segments_blocked, goal_visibility, halfspace, visible_box, visible_bruteforce, visible_traversal)


def random_goals(robot, n, rng, spread=3.0):
    lo, hi = robot.bbox_body
    centre, size = (lo + hi) / 2, (hi - lo)
    g = centre + (rng.random((n, 3)) - 0.5) * size * spread
    if robot.dim == 2:
        g[:, 2] = 0.0
    # keep goals outside the robot
    from mhpsim.physics.contact import distance
    return g[distance(robot, g) > 1e-6]


def traversal_forced(robot, g):
    """Run the voxel traversal even on boxes (where it is normally skipped)."""
    front = halfspace(robot, g)
    b, m, f = np.nonzero(front)
    gl = g / robot.module_size + robot.com_lattice
    blocked = _segments_blocked(robot, m, f, gl[b])
    out = front.copy()
    out[b[blocked], m[blocked], f[blocked]] = False
    return out


@pytest.mark.parametrize("size", [(10, 10, 10), (3, 4, 5), (1, 1, 1), (6, 3)])
def test_box_halfspace_equals_traversal(size):
    rng = np.random.default_rng(1)
    r = box(size, module_size=0.7)
    g = random_goals(r, 3000, rng)
    assert len(g) > 1000
    fast = visible_box(r, g)
    np.testing.assert_array_equal(fast, traversal_forced(r, g))
    # Theorem 1: all goal sensors of at least one robot face see the goal
    ext = ~r.contact
    whole = [np.all(fast[:, ext[:, j], j], axis=1) for j in range(r.n_faces)]
    assert np.all(np.any(np.stack(whole, 1), axis=1))


@pytest.mark.parametrize("size", [(3, 2, 2), (2, 3)])
def test_box_bruteforce_reference(size):
    rng = np.random.default_rng(2)
    r = box(size)
    g = random_goals(r, 200, rng)
    np.testing.assert_array_equal(visible_box(r, g), visible_bruteforce(r, g))


SHAPES = {
    "L": "X..\nX..\nXXX\n",
    "U": "X.X\nX.X\nXXX\n",
    "plus": ".X.\nXXX\n.X.\n",
    "3d": "XXX\nX.X\nXXX\n---\nX..\n...\n..X\n",
}


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_nonconvex_traversal_equals_bruteforce(name):
    rng = np.random.default_rng(3)
    r = parse_shape_text(SHAPES[name])
    g = random_goals(r, 600, rng, spread=4.0)
    trav = visible_traversal(r, g)
    brute = visible_bruteforce(r, g)
    np.testing.assert_array_equal(trav, brute)
    # and the shape really hides the goal from some external faces that face it
    assert (halfspace(r, g) & ~trav).any()
    assert np.array_equal(goal_visibility(r, g), trav)


def test_u_shape_hides_goal_from_inner_face():
    # U open at the top: cells x in {0, 2} for y in {1, 2}, bottom row y = 0.
    r = parse_shape_text("X.X\nX.X\nXXX\n")
    com = r.com_lattice
    # goal far to the right at the height of the arms: the left arm's +X faces
    # (facing the gap) are in front of the goal's half-space but the right arm blocks them.
    g = (np.array([[10.0, 1.5, 0.5]]) - com) * r.module_size
    vis = visible_traversal(r, g)[0]
    left_arm = [i for i, c in enumerate(r.cells.tolist()) if c[0] == 0 and c[1] == 1][0]
    right_arm = [i for i, c in enumerate(r.cells.tolist()) if c[0] == 2 and c[1] == 1][0]
    assert halfspace(r, g)[0, left_arm, 1]        # face 2 (+X) of the left arm faces the goal...
    assert not vis[left_arm, 1]                   # ...but the right arm hides it
    assert vis[right_arm, 1]                      # the right arm's own +X face sees it
    # goal above the gap: the inner faces of both arms see it through the opening
    g2 = (np.array([[1.5, 8.0, 0.5]]) - com) * r.module_size
    vis2 = visible_traversal(r, g2)[0]
    assert vis2[left_arm, 1] and vis2[right_arm, 0]


def test_joined_faces_never_see():
    r = box((3, 3, 3))
    rng = np.random.default_rng(4)
    g = random_goals(r, 500, rng)
    assert not (visible_box(r, g) & r.contact[None]).any()
