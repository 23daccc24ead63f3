"""The shape library, random polycubes and shape geometry (docs/shapes.md)."""
import itertools
import json
import subprocess
import sys
import time

import numpy as np
import pytest

import mhpsim
from mhpsim.analysis.geometry import describe, hull_volume, is_orthoconvex
from mhpsim.errors import MhpsimError
from mhpsim.model import library
from mhpsim.model.polycube import random_cells, random_polycube


def _segments_brute(cells) -> bool:
    """Orthogonal convexity written out: every axis line's cells form one run."""
    pts = {tuple(c) for c in np.asarray(cells).tolist()}
    d = len(next(iter(pts)))
    for a in range(d):
        lines = {}
        for p in pts:
            lines.setdefault(p[:a] + p[a + 1:], []).append(p[a])
        for vals in lines.values():
            if max(vals) - min(vals) + 1 != len(vals):
                return False
    return True


def test_library_has_the_named_shapes_and_they_load():
    assert len(library.names(3)) >= 12 and len(library.names(2)) >= 6
    for name in library.names():
        r = library.load(name)
        e = library.entry(name)
        assert r.dim == e["dim"] and r.n_modules == len(e["cells"]) and r.name == name
        assert describe(r)["convex"] == r.is_box
    for a, b in itertools.combinations(library.names(), 2):
        ca, cb = library.entry(a)["cells"], library.entry(b)["cells"]
        assert sorted(map(tuple, ca)) != sorted(map(tuple, cb)), (a, b)


def test_scaled_names_and_resolution_order(tmp_path):
    for name in ("l", "u2", "plus"):
        r1, r3 = library.load(name), library.load(f"{name}@3")
        assert r3.n_modules == r1.n_modules * 3 ** r1.dim
        assert hull_volume(r3) == pytest.approx(hull_volume(r1) * 3 ** r1.dim)
    for bad in ("cup@0", "cup@17", "cup@x", "nosuch", "", "nosuch.json"):
        with pytest.raises(MhpsimError):
            library.resolve(bad)
    f = tmp_path / "cup"                       # an existing file wins over a library name
    f.write_text("XX\n")
    assert library.resolve(str(f)).n_modules == 2
    assert mhpsim.shape("cup").n_modules == library.load("cup").n_modules


def test_geometry_against_hand_values_and_brute_force():
    assert hull_volume(mhpsim.shape([[0, 0], [1, 0], [0, 1]])) == 3.5
    assert hull_volume(mhpsim.shape([[0, 0, 0], [1, 0, 0], [1, 1, 0]])) == 3.5
    corner = [c for c in itertools.product(range(2), repeat=3) if c != (1, 1, 1)]
    assert hull_volume(mhpsim.shape([list(c) for c in corner])) == pytest.approx(8 - 1 / 6)
    for size in ((3, 4, 5), (2, 7), (1, 1, 1)):
        r = mhpsim.box(size)
        d = describe(r)
        assert d["convex"] and d["orthoconvex"] and d["hull_deficiency"] == 0 and d["occludable_faces"] == 0
    for name in library.names():
        r = library.load(name)
        assert is_orthoconvex(r.cells[:, :r.dim]) == _segments_brute(r.cells[:, :r.dim]), name
        hv = hull_volume(r)
        assert r.n_modules <= hv + 1e-9 and hv <= np.prod(r.extent[:r.dim]) + 1e-9
    assert describe(library.load("cup"))["orthoconvex"] is False
    assert describe(library.load("pyramid"))["orthoconvex"] is True


def test_random_polycubes_are_reproducible_connected_and_orthoconvex_when_asked():
    a, b = random_cells(300, 11), random_cells(300, 11)
    assert np.array_equal(a, b) and not np.array_equal(a, random_cells(300, 12))
    # remembered per process: read-only, and the arguments that make the shape are all in the key
    from mhpsim.model import polycube
    assert not a.flags.writeable
    for args in ((300, 11, 3, False), (300, 11, 2, False), (300, 11, 3, True), (299, 11, 3, False)):
        got = random_cells(args[0], args[1], dim=args[2], orthoconvex=args[3])
        assert np.array_equal(got, polycube._grow(*args)) and not got.flags.writeable
    for dim in (2, 3):
        for oc in (False, True):
            for seed in range(4):
                r = random_polycube(250, seed, dim=dim, orthoconvex=oc)    # Robot checks connectivity
                assert r.n_modules == 250 and r.dim == dim
                if oc:
                    assert _segments_brute(r.cells[:, :dim])
    assert not all(_segments_brute(random_cells(250, s)) for s in range(4))   # plain growth is not
    t0 = time.perf_counter()
    random_polycube(1000, 5)
    random_polycube(1000, 5, orthoconvex=True)
    assert time.perf_counter() - t0 < 2.0          # docs: ~4 ms and ~18 ms (target 0.2 s each)
    for bad in (0, -1, 10**6 + 1, 2.5, True):
        with pytest.raises(MhpsimError, match="modules"):
            random_cells(bad, 1)
    with pytest.raises(MhpsimError, match="seed"):
        random_cells(10, -1)


def test_shapes_cli(tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "mhpsim", "shapes", *args], capture_output=True, text=True)
    out = cli("list")
    assert out.returncode == 0
    assert [line.split()[0] for line in out.stdout.splitlines()] == library.names()
    show = cli("show", "hollow-box", "--json")
    d = json.loads(show.stdout)
    assert d["modules"] == 280 and d["orthoconvex"] is False and 0 < d["hull_deficiency"] < 1
    f = tmp_path / "r.json"
    assert cli("random", "--modules", "120", "--seed", "3", "--orthoconvex", "--out", str(f)).returncode == 0
    data = json.loads(f.read_text())
    assert len(data["cells"]) == 120 and data["generator"]["seed"] == 3
    assert mhpsim.shape(str(f)).n_modules == 120
    png = tmp_path / "s.png"
    assert cli("render", "l2", "--out", str(png)).returncode == 0 and png.stat().st_size > 1000
    for bad in (("show", "nosuch"), ("random", "--modules", "0", "--seed", "1", "--out", str(f)),
                ("random", "--modules", "2000000", "--seed", "1", "--out", str(f)),
                ("render", "cup", "--out", str(tmp_path / "x.txt"))):
        res = cli(*bad)
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, (bad, res.stderr)
    run = subprocess.run([sys.executable, "-m", "mhpsim", "run", "--shape", "u2", "--controller", "2d-0sp",
                          "--distance", "12", "--duration", "50", "--trials", "2", "--json"],
                         capture_output=True, text=True)
    assert run.returncode == 0 and json.loads(run.stdout.splitlines()[0])["robot"] == "u2"


def test_shapes_study_settings_controllers_and_claims(tmp_path):
    from mhpsim.studies.catalog import RANDOM_SHAPES
    from mhpsim.studies.figures import plot_shapes, summary_table
    from mhpsim.studies.report import FAILS, HOLDS, grade_tables
    claims_shapes = lambda df, _summ: grade_tables({"shapes": df})      # noqa: E731
    from mhpsim.studies.runner import builtin, chunks, run_study
    st = builtin("shapes", trials=2)
    labels = [s["label"] for s in st.settings]
    assert set(library.names()) <= set(labels) and len(RANDOM_SHAPES) == 20
    assert sum(oc for _, _, oc in RANDOM_SHAPES) == 10
    for c in chunks(st):
        r = library.resolve(st.settings[c.setting]["shape"])
        assert mhpsim.controller(c.controller).dim == r.dim
    small = st.with_(settings=[s for s in st.settings if s["label"] in ("diamond2", "u2", "s-tetromino")], trials=3)
    df = run_study(small, tmp_path / "s", workers=1, quiet=True)
    assert {"shape", "convex", "orthoconvex", "hull_deficiency"} <= set(df.columns)
    assert df.groupby("label")["orthoconvex"].first().to_dict() == {"diamond2": True, "s-tetromino": True, "u2": False}
    verdicts = {c.statement: c.verdict for c in claims_shapes(df, summary_table(df))}
    assert len(verdicts) == 4          # the three shape claims and 3D-nonconvex's target
    never = df.assign(reached=df["reached"] & (df["label"] != "diamond2"))        # a 2D-0SP miss on diamond2
    first = claims_shapes(never, summary_table(never))[0]
    assert first.verdict == FAILS
    perfect = df.assign(success=True, reached=True)
    assert all(c.verdict == HOLDS for c in claims_shapes(perfect, summary_table(perfect)))
    from mhpsim.studies.figures import plot_study
    grid = plot_shapes(df, small, tmp_path)
    standard, _ = plot_study(df, small, tmp_path)
    # the grid must not overwrite the study's standard figure (they once shared fig-shapes.png)
    assert grid.exists() and standard.exists() and grid != standard and grid.read_bytes() != standard.read_bytes()
