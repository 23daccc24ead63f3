"""The controller registry.

``get(name)`` returns a controller by its registered name (``2d-0sp``, ``2d-1sp``,
``2d-2sp``, ``3d-0sp``, ``3d-2sp``, ``3d-5sp``, ``centralized``, ``2d-centralized``, and the
designs beyond the paper ``3d-robust``, ``3d-nonconvex``)
or, when ``name`` is the path of a controller text file, loads that file.  Names are case-insensitive; the paper's ``2D-OSP``
(letter O) is accepted for ``2d-0sp``.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from mhpsim.errors import MhpsimError
from mhpsim.controllers.boolean import BooleanController, from_text, load

__all__ = ["get", "names", "BooleanController", "from_text", "load"]

_BUILTIN = ("2d-0sp", "2d-1sp", "2d-2sp", "3d-0sp", "3d-2sp", "3d-5sp")
#: our designs beyond the paper: memory and quorum lines (docs/controllers.md "3D-robust"), and
#: 3D-5SP made consistent for non-convex robots ("3D-nonconvex")
_BEYOND = ("3d-robust", "3d-nonconvex", "3d-synth")
_CENTRAL = {"centralized": 3, "2d-centralized": 2}
_cache: dict = {}


def names() -> tuple[str, ...]:
    """Registered Boolean controller names (the ones with truth tables)."""
    return _BUILTIN


def all_names() -> tuple[str, ...]:
    """The paper's controllers, 3D-5SP and the centralized baselines (the studies' sets)."""
    return _BUILTIN + tuple(_CENTRAL)


def beyond_names() -> tuple[str, ...]:
    """Registered controllers of our own design beyond the paper (not in the studies' default sets)."""
    return _BEYOND


def _normalise(name: str) -> str:
    n = name.strip().lower()
    return n.replace("-osp", "-0sp")


def get(name: str):
    """The controller called ``name``, or the one in the file at path ``name``."""
    if not isinstance(name, str) or not name.strip():
        raise MhpsimError(f"controller name must be a non-empty string, got {name!r}")
    key = _normalise(name)
    if key in _CENTRAL:
        if key not in _cache:
            from mhpsim.controllers.centralized import CentralizedController
            _cache[key] = CentralizedController(dim=_CENTRAL[key], name=key)
        return _cache[key]
    if key in _BUILTIN or key in _BEYOND:
        if key not in _cache:
            text = resources.files(__package__).joinpath("data", f"{key}.ctl").read_text()
            _cache[key] = from_text(text, source=f"{key}.ctl", name=key)
        return _cache[key]
    p = Path(name)
    if p.suffix or p.exists() or "/" in name:
        if not p.is_file():
            raise MhpsimError(f"controller file {name!r} does not exist")
        return load(p)
    raise MhpsimError(f"unknown controller {name!r} (known: {', '.join(all_names() + _BEYOND)}, or a path to a "
                      ".ctl file)")
