"""Test-session set-up: compile the engine once before parallel workers start.

With ``-n N`` (pytest-xdist, N >= 2) every worker compiles each kernel it needs on first use, and
two workers that need the same kernel at the same time both compile it (Numba's on-disk cache has
no lock): on a fresh install that doubled about half of the suite's compile time.  So the
controlling process first runs :func:`mhpsim.engine.warm.compile_all` (every kernel mode, N
processes, the longest first; a few seconds when the cache is already filled), and the workers
then load the cached machine code.  ``MHPSIM_TEST_WARM=0`` skips it.  Serial runs (no ``-n``)
compile lazily, as before.
"""
from __future__ import annotations

import os
import sys
import time


def pytest_configure(config):
    if hasattr(config, "workerinput"):                       # an xdist worker: the controller did it
        return
    workers = len(config.getoption("tx", None) or [])
    if workers < 2 or os.environ.get("MHPSIM_TEST_WARM", "1") == "0" or config.getoption("collectonly"):
        return
    from mhpsim.engine.warm import compile_all
    t = time.perf_counter()
    compile_all(jobs=workers, quiet=True)
    print(f"mhpsim: engine kernels compiled or loaded in {time.perf_counter() - t:.1f} s "
          f"({workers} processes; MHPSIM_TEST_WARM=0 skips this)", file=sys.stderr, flush=True)
