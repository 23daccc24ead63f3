"""What a first run compiles (docs/performance.md "Compile time"): a noise-free box run with a goal
that stays compiles the static table kernel, the box's drag and the class table, and none of the
moving goals', the drag columns' or the general kernel's code.  The kernels prune that code by
closure constants (``kernels._table_kernel``) and a constant argument (``integrate(..., box)``);
if the pruning stopped working (another Numba version) the results would not change, only the
cold start would grow, so this test watches Numba's compile events in a fresh process with an
empty cache."""
import json
import os
import subprocess
import sys

SCRIPT = r'''
import json
from numba.core import event
import mhpsim
names = []
class L(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        names.append(f.__module__ + ":" + f.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", L())
goal = dict(goal_motion="circle:3:200") if MOVING else {}
df = mhpsim.run(mhpsim.box((3, 2, 2)), mhpsim.controller("3d-2sp"), mhpsim.Params(distance=6.0, duration=60.0, **goal),
                trials=2, seed=0)
print(json.dumps(names))
'''


def _compiled(tmp_path, moving: bool) -> set:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / ("moving" if moving else "static"))}
    r = subprocess.run([sys.executable, "-c", f"MOVING = {moving}\n" + SCRIPT], capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return {n.split(":", 1)[1] for n in json.loads(r.stdout.strip().splitlines()[-1])
            if n.startswith("mhpsim.")}


def test_a_static_box_run_compiles_only_the_static_table_kernel_and_the_box_drag(tmp_path):
    got = _compiled(tmp_path, moving=False)
    assert "_table_kernel.<locals>.run_table" in got and "box_drag_wrench" in got and "fill_table" in got
    for absent in ("drag_wrench", "_refind_columns", "face1_touches", "run_boolean", "run_central",
                   "gated_lines", "candidate_bins"):
        assert absent not in got, (absent, sorted(got))


def test_a_moving_goal_box_run_compiles_the_waypoint_contact_but_no_drag_columns(tmp_path):
    got = _compiled(tmp_path, moving=True)
    assert "face1_touches" in got                           # the waypoint rule's contact test: not pruned
    for absent in ("drag_wrench", "_refind_columns", "run_boolean"):
        assert absent not in got, (absent, sorted(got))
