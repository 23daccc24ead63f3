"""The shape library: named robot shapes shipped as data (docs/shapes.md).

``names()`` lists them, ``load(name)`` builds the robot.  A name may carry a scale,
``NAME@K`` (K = 1..16): every module becomes a K x K x K block (K x K in 2D), the same
shape at a finer resolution.  Random polycubes are named by their generator's arguments,
``random-N-sS`` (3D), ``random2d-N-sS``, with ``-oc`` for the orthogonally convex variant
(:mod:`mhpsim.model.polycube`): the name alone rebuilds the shape.  ``resolve(spec)`` is what ``--shape`` does: an existing
file path is loaded as a shape file, otherwise the library is asked.
"""
from __future__ import annotations

import json
import re
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from mhpsim.errors import MhpsimError
from mhpsim.model.robot import Robot, load_shape

MAX_SCALE = 16


@lru_cache(maxsize=None)
def _catalog() -> dict:
    out = {}
    folder = resources.files(__package__).joinpath("data", "shapes")
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".json"):
            data = json.loads(entry.read_text())
            out[data["name"]] = data
    return out


def names(dim: int | None = None) -> list[str]:
    """Library names (3D first, then 2D), optionally of one dimension."""
    cat = _catalog()
    order = sorted(cat, key=lambda n: (-cat[n]["dim"], n))
    return [n for n in order if dim is None or cat[n]["dim"] == dim]


def entry(name: str) -> dict:
    """The library entry (name, dim, title, cells) of a plain name (no scale)."""
    cat = _catalog()
    if name not in cat:
        close = [n for n in cat if n.startswith(name[:2])] or names()
        raise MhpsimError(f"unknown shape {name!r} (library: {', '.join(close[:12])}{', ...' if len(close) > 12 else ''}; "
                          "`mhpsim shapes list`), and no such file")
    return cat[name]


def split(spec: str) -> tuple[str, int]:
    """(name, scale) of ``NAME`` or ``NAME@K``."""
    name, sep, k = spec.strip().partition("@")
    if not sep:
        return name, 1
    try:
        scale = int(k)
    except ValueError:
        raise MhpsimError(f"shape {spec!r}: the scale after @ must be an integer 1..{MAX_SCALE}, got {k!r}") from None
    if not 1 <= scale <= MAX_SCALE:
        raise MhpsimError(f"shape {spec!r}: the scale after @ must be an integer 1..{MAX_SCALE}, got {scale}")
    return name, scale


_RANDOM = re.compile(r"random(2d)?-(\d{1,7})-s(\d{1,20})(-oc)?")


def load(spec: str, module_size: float = 1.0) -> Robot:
    """The library robot ``NAME`` or ``NAME@K`` (module side ``module_size`` cm), or a
    random polycube by its name (module docstring)."""
    name, scale = split(spec)
    m = _RANDOM.fullmatch(name)
    if m:
        from mhpsim.model.polycube import random_cells
        dim = 2 if m.group(1) else 3
        cells = random_cells(int(m.group(2)), int(m.group(3)), dim=dim, orthoconvex=bool(m.group(4)))
        e = {"dim": dim}
    else:
        e = entry(name)
        cells = np.array(e["cells"], dtype=np.int64)
    if scale > 1:
        d = cells.shape[1]
        offs = np.stack(np.meshgrid(*[np.arange(scale)] * d, indexing="ij"), axis=-1).reshape(-1, d)
        cells = (cells[:, None, :] * scale + offs[None]).reshape(-1, d)
    label = name if scale == 1 else f"{name}@{scale}"
    return Robot(cells, dim=int(e["dim"]), module_size=module_size, name=label)


def resolve(spec, module_size: float = 1.0) -> Robot:
    """``--shape``: an existing file (JSON or text shape format), else a library name."""
    text = str(spec)
    if not text.strip():
        raise MhpsimError("shape: empty name or path")
    if Path(text).exists():
        return load_shape(text, module_size=module_size)
    if "/" in text or text.endswith((".json", ".txt")):
        raise MhpsimError(f"shape file {text!r} does not exist")
    return load(text, module_size=module_size)
