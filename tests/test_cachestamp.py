"""engine.cachestamp: a cached kernel that inlines another file's function is rebuilt when that file
changes (Numba alone checks only the kernel's own file), as the stateful kernel needs for kernels.py."""
import os
import subprocess
import sys
import textwrap

MOD = '''
from numba import njit
from mhpsim.engine import cachestamp
import dep
{register}
@njit(cache=True)
def g():
    return dep.val()
print(g())
'''


def _run(tmp_path, register: bool) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path)] + sys.path)}
    env.pop("NUMBA_CACHE_DIR", None)
    return subprocess.run([sys.executable, str(tmp_path / "mod.py")], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120).stdout.strip()


def _write_dep(tmp_path, value: int, stamp: float):
    p = tmp_path / "dep.py"
    p.write_text(textwrap.dedent(f'''
        from numba import njit
        @njit(inline="always")
        def val():
            return {value}
        '''))
    os.utime(p, (stamp, stamp))


def test_a_change_in_an_inlined_file_rebuilds_the_cached_kernel(tmp_path):
    for register, expected_after in ((True, "2"), (False, "1")):
        d = tmp_path / ("with" if register else "without")
        d.mkdir()
        reg = 'cachestamp.depend_on(__file__, dep.__file__)' if register else ''
        (d / "mod.py").write_text(MOD.format(register=reg))
        _write_dep(d, 1, 1_700_000_000)
        assert _run(d, register) == "1"
        assert any(n.endswith(".nbi") for n in os.listdir(d / "__pycache__"))     # cached
        _write_dep(d, 2, 1_700_000_100)                 # the inlined function changes, mod.py does not
        # with the dependency registered the kernel is rebuilt; without it Numba's own check
        # loads the stale machine code (the hazard the module exists for)
        assert _run(d, register) == expected_after


def test_the_stateful_kernel_cache_stamp_includes_kernels_py():
    from mhpsim.engine import kernels, stateful
    loc = stateful.run_stateful._cache._impl._locator
    st = os.stat(kernels.__file__)
    assert ("kernels.py", st.st_mtime, st.st_size) in loc.get_source_stamp()


def test_the_sensing_graph_follower_cache_stamp_includes_kernels_py():
    # analysis.graph._follow_starts links the engine's goal distance into its cached code
    from mhpsim.analysis import graph
    from mhpsim.engine import kernels
    loc = graph._follow_starts._cache._impl._locator
    st = os.stat(kernels.__file__)
    assert ("kernels.py", st.st_mtime, st.st_size) in loc.get_source_stamp()
