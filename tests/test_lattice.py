import json

import numpy as np
import pytest

from mhpsim.errors import MhpsimError
from mhpsim.model.robot import Robot, box, load_shape, parse_shape_text


@pytest.mark.parametrize("size", [(1, 1, 1), (10, 10, 10), (3, 4, 5), (2, 7), (1, 1)])
def test_box_mass_inertia_faces(size):
    s = 0.5
    r = box(size, module_size=s)
    a = np.array(list(size) + [1] * (3 - len(size)), float) * s
    m = np.prod(a)  # rho = 1
    assert r.mass == pytest.approx(m)
    expect = m / 12 * np.diag([a[1] ** 2 + a[2] ** 2, a[0] ** 2 + a[2] ** 2, a[0] ** 2 + a[1] ** 2])
    np.testing.assert_allclose(r.inertia, expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.centres.mean(axis=0), 0, atol=1e-12)
    a1, a2, a3 = (list(size) + [1])[:3]
    n_ext = 2 * (a1 * a2 + a1 * a3 + a2 * a3)
    assert len(r.ext_face) == n_ext                      # geometric outer faces
    if len(size) == 2:
        assert r.ext_active.sum() == 2 * (a1 + a2)       # 2D: faces 1-4 only
    # face centres lie on the box surface with outward normals
    on = np.abs((r.ext_centre * r.ext_normal).sum(1) - (np.abs(r.ext_normal) @ (a / 2)))
    assert on.max() < 1e-12


def test_l_shape_centre_of_mass_and_inertia():
    # L: cells (0,0),(1,0),(2,0),(0,1) in 3D (one layer); check against a point-mass-free
    # reference built from sub-cube sampling.
    cells = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]])
    r = Robot(cells, dim=3)
    np.testing.assert_allclose(r.com_lattice, [1.25 + 0.0, 0.75, 0.5])
    # reference: each cube sampled by 20^3 points (midpoint rule is exact for x^2 terms up to h^2/12)
    n = 20
    t = (np.arange(n) + 0.5) / n
    sub = np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    pts = (cells[:, None, :] + sub[None]).reshape(-1, 3) - r.com_lattice
    w = 1.0 / n**3
    I = w * ((pts**2).sum(1).sum() * np.eye(3) - pts.T @ pts)
    # midpoint rule under-estimates each x^2 integral by h^2/12 per unit cube per axis
    corr = len(cells) * (1 / n) ** 2 / 12 * 2 * np.eye(3)
    np.testing.assert_allclose(r.inertia, I + corr, rtol=1e-10, atol=1e-10)
    assert abs(r.inertia[0, 1]) > 0.1                    # non-zero product of inertia


def test_errors():
    with pytest.raises(MhpsimError, match="empty"):
        Robot(np.zeros((0, 3), int), dim=3)
    with pytest.raises(MhpsimError, match="disconnected"):
        Robot(np.array([[0, 0, 0], [2, 0, 0]]), dim=3)
    with pytest.raises(MhpsimError, match="disconnected"):
        Robot(np.array([[0, 0, 0], [1, 1, 0]]), dim=3)     # edge contact is not a joint
    with pytest.raises(MhpsimError, match="twice"):
        Robot(np.array([[0, 0, 0], [0, 0, 0]]), dim=3)
    with pytest.raises(MhpsimError, match="single layer"):
        Robot(np.array([[0, 0, 0], [0, 0, 1]]), dim=2)
    with pytest.raises(MhpsimError, match="size"):
        box((0, 3, 3))
    with pytest.raises(MhpsimError, match="size"):
        box((1, 2, 3, 4))
    with pytest.raises(MhpsimError, match="module size"):
        box((2, 2), module_size=-1)


def test_text_and_json_shapes(tmp_path):
    u = parse_shape_text("X.X\nX.X\nXXX\n")
    assert u.dim == 2 and u.n_modules == 7 and not u.is_box
    plus = parse_shape_text(".X.\nXXX\n.X.\n")
    assert plus.n_modules == 5
    three = parse_shape_text("XX\nXX\n---\nX.\n..\n")
    assert three.dim == 3 and three.n_modules == 5
    p = tmp_path / "l.json"
    p.write_text(json.dumps({"dim": 3, "cells": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}))
    assert load_shape(p).n_modules == 3
    p.write_text("{bad json")
    with pytest.raises(MhpsimError, match="line 1"):
        load_shape(p)
    q = tmp_path / "bad.txt"
    q.write_text("XX\nXo\n")
    with pytest.raises(MhpsimError, match=r"bad.txt:2:2"):
        load_shape(q)
    q.write_text("X..X\n")
    with pytest.raises(MhpsimError, match="disconnected"):
        load_shape(q)
    with pytest.raises(MhpsimError, match="cannot read"):
        load_shape(tmp_path / "missing.txt")
