"""Write the shape library (src/mhpsim/model/data/shapes/*.json) from the definitions below.

Each shape is a set of integer cells; the files are the shipped data (``mhpsim shapes
list``).  Run from the repository root: ``python scripts/make_shape_library.py``.
"""
import json
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "src" / "mhpsim" / "model" / "data" / "shapes"


def block(x0, x1, y0, y1, z0=0, z1=1):
    return {(x, y, z) for x in range(x0, x1) for y in range(y0, y1) for z in range(z0, z1)}


def shapes3d():
    s = {}
    s["box-6"] = ("6x6x6 box (convex reference)", block(0, 6, 0, 6, 0, 6))
    s["slab-8x8x3"] = ("8x8x3 box (convex, flat)", block(0, 8, 0, 8, 0, 3))
    s["l"] = ("L: two 2-thick arms, 8 and 6 long, 4 high", block(0, 8, 0, 2, 0, 4) | block(0, 2, 2, 8, 0, 4))
    s["t"] = ("T: a 9x2 bar on a 2x6 stem, 3 high", block(0, 9, 6, 8, 0, 3) | block(3, 5, 0, 6, 0, 3))
    s["cup"] = ("U / cup: a 6x6x6 box hollowed 4x4x5 from the top", block(0, 6, 0, 6, 0, 6) - block(1, 5, 1, 5, 1, 6))
    s["plus"] = ("3D plus: three orthogonal 8-long, 2-thick bars through one centre",
                 block(0, 8, 3, 5, 3, 5) | block(3, 5, 0, 8, 3, 5) | block(3, 5, 3, 5, 0, 8))
    s["stairs"] = ("stairs: four 2-deep steps, 6 wide", set().union(*[block(2 * i, 8, 0, 6, 2 * i, 2 * i + 2)
                                                                        for i in range(4)]))
    s["hollow-box"] = ("8x8x8 shell, 1 thick, with a 4x4 opening in its top",
                       (block(0, 8, 0, 8, 0, 8) - block(1, 7, 1, 7, 1, 7)) - block(2, 6, 2, 6, 7, 8))
    s["ring"] = ("square ring 8x8x2 with a 4x4 hole", block(0, 8, 0, 8, 0, 2) - block(2, 6, 2, 6, 0, 2))
    s["dumbbell"] = ("dumbbell: two 4x4x4 cubes joined by a 6x2x2 bar",
                     block(0, 4, 0, 4, 0, 4) | block(10, 14, 0, 4, 0, 4) | block(4, 10, 1, 3, 1, 3))
    s["bar-1x1x20"] = ("bar 1x1x20", block(0, 1, 0, 1, 0, 20))
    s["plate-20x20x1"] = ("plate 20x20x1", block(0, 20, 0, 20, 0, 1))
    s["tunnel-box"] = ("8x8x8 box with a 2x2 tunnel through it along X1", block(0, 8, 0, 8, 0, 8) - block(0, 8, 3, 5, 3, 5))
    s["pyramid"] = ("stepped pyramid 8x8 base, 4 layers (orthogonally convex)",
                    set().union(*[block(i, 8 - i, i, 8 - i, i, i + 1) for i in range(4)]))
    s["s-tetromino"] = ("S polycube: two offset 4x2 bars, 2 high", block(0, 4, 0, 2, 0, 2) | block(2, 6, 2, 4, 0, 2))
    s["comb"] = ("comb: a 10x2 spine with four 2x5 teeth, 2 high",
                 block(0, 10, 0, 2, 0, 2) | set().union(*[block(3 * i, 3 * i + 1, 2, 7, 0, 2) for i in range(4)]))
    return s


def shapes2d():
    s = {}
    s["box2-8x6"] = ("8x6 rectangle (convex reference)", block(0, 8, 0, 6))
    s["l2"] = ("2D L: arms 8 and 6 long, 2 thick", block(0, 8, 0, 2) | block(0, 2, 2, 8))
    s["t2"] = ("2D T: a 9x2 bar on a 2x6 stem", block(0, 9, 6, 8) | block(3, 5, 0, 6))
    s["u2"] = ("2D U: 6x6 square with a 4x5 notch from the top", block(0, 6, 0, 6) - block(1, 5, 1, 6))
    s["plus2"] = ("2D plus: two 8-long, 2-thick bars", block(0, 8, 3, 5) | block(3, 5, 0, 8))
    s["ring2"] = ("2D ring 8x8 with a 4x4 hole", block(0, 8, 0, 8) - block(2, 6, 2, 6))
    s["stairs2"] = ("2D stairs: four 2x2 steps", set().union(*[block(2 * i, 8, 2 * i, 2 * i + 2) for i in range(4)]))
    s["diamond2"] = ("2D stepped diamond (orthogonally convex, not convex)",
                     set().union(*[block(abs(3 - j) , 8 - abs(3 - j) - (j > 3), j, j + 1) for j in range(7)]))
    return s


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.glob("*.json"):
        old.unlink()
    for dim, table in ((3, shapes3d()), (2, shapes2d())):
        for name, (title, cells) in table.items():
            cells = sorted(cells, key=lambda c: (c[2], c[1], c[0]))
            data = {"name": name, "dim": dim, "title": title,
                    "cells": [list(c) if dim == 3 else list(c[:2]) for c in cells]}
            (OUT / f"{name}.json").write_text(json.dumps(data, separators=(",", ":")) + "\n")
            print(f"{name:16s} {dim}D {len(cells):5d} modules  {title}")


if __name__ == "__main__":
    main()


def thumbnails(out_dir: Path) -> None:
    """docs/img/shapes/NAME.png: a small picture of every library shape."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mhpsim.model import library
    from mhpsim.viz.pictures import shape_picture
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in library.names():
        r = library.load(name)
        fig = plt.figure(figsize=(2.6, 2.6))
        ax = fig.add_subplot(projection="3d") if r.dim == 3 else fig.add_subplot()
        shape_picture(r, ax, title=f"{name} ({r.n_modules})")
        fig.tight_layout()
        fig.savefig(out_dir / f"{name}.png", dpi=72)
        plt.close(fig)


if __name__ == "__main__" and "--thumbnails" in __import__("sys").argv:
    thumbnails(Path(__file__).resolve().parents[1] / "docs" / "img" / "shapes")
