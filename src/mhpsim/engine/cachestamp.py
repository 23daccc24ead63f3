"""Numba's on-disk cache for kernels that inline functions of another file.

Numba validates a cached kernel against the source file that defines it (its modification time
and size) and nothing else.  The stateful kernel (:mod:`mhpsim.engine.stateful`) inlines helpers
of :mod:`mhpsim.engine.kernels` (noise draws, the pump census, motion), so after an edit or an
update of ``kernels.py`` alone its cached machine code would still be loaded, built for the old
helpers: wrong results, or a crash where an array's layout changed.  :func:`depend_on` gives the
kernels of a module a cache stamp that includes the files they inline, so any change to those
invalidates them too.  The sensing-graph follower (:mod:`mhpsim.analysis.graph`) registers too: it
links the engine's goal distance into its cached code.  It uses Numba's cache-locator classes (``numba.core.caching``); where they
are not as expected it changes nothing and says so once (the cache then behaves as Numba's own).
"""
from __future__ import annotations

import os
import sys

_SUBCLASSES: dict = {}
_DEPENDS: dict = {}          # absolute path of a kernel module -> the files its kernels inline


def _stamp(path: str):
    st = os.stat(path)
    return (os.path.basename(path), st.st_mtime, st.st_size)


def _stamped(base):
    """A subclass of the locator class ``base`` whose source stamp adds the dependencies' stamps."""
    if base not in _SUBCLASSES:
        class Stamped(base):
            def get_source_stamp(self):
                own = super().get_source_stamp()
                deps = _DEPENDS.get(os.path.abspath(self._py_file), ())
                return (own,) + tuple(_stamp(p) for p in deps)
        Stamped.__name__ = f"MhpsimStamped{base.__name__}"
        _SUBCLASSES[base] = Stamped
    return _SUBCLASSES[base]


class _DependentLocator:
    """Placed first in Numba's locator list: for a module registered with :func:`depend_on`, the
    locator Numba would pick, with the extended stamp; for every other file, no opinion."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.path.abspath(py_file) not in _DEPENDS:
            return None
        from numba.core import caching
        for base in caching.CacheImpl._locator_classes:
            if base is cls:
                continue
            loc = base.from_function(py_func, py_file)
            if loc is not None:
                loc.__class__ = _stamped(type(loc))
                return loc
        return None


def depend_on(module_file: str, *dependencies: str) -> bool:
    """Make the cached kernels defined in ``module_file`` depend on ``dependencies`` (files) too.
    Call it before the module's ``@njit(cache=True)`` decorators run.  Returns whether it took
    effect."""
    try:
        from numba.core import caching
        classes = caching.CacheImpl._locator_classes
        if not isinstance(classes, list) or not hasattr(caching, "_SourceFileBackedLocatorMixin"):
            raise AttributeError("locator list")
    except (ImportError, AttributeError):
        print("mhpsim: this Numba version's cache cannot be told about inlined files; after editing "
              "mhpsim/engine/kernels.py, clear the Numba cache", file=sys.stderr)
        return False
    _DEPENDS[os.path.abspath(module_file)] = tuple(os.path.abspath(d) for d in dependencies)
    if _DependentLocator not in classes:
        classes.insert(0, _DependentLocator)
    return True
