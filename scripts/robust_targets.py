"""Issue #12's precision and noise targets for a controller, 100 trials per setting (docs/controllers.md
"3D-robust").  Usage: ``python scripts/robust_targets.py CONTROLLER TRIALS drag,distance,resolution,sensor,act``
(the paper's settings: drag 1.2^16..1.2^22, the three distances, every resolution; sensor and actuation
noise levels under the replace model)."""
import sys, time, mhpsim
from mhpsim.studies.catalog import resolve
from mhpsim.studies.runner import builtin
ctl = mhpsim.controller(sys.argv[1]); trials = int(sys.argv[2]); which = sys.argv[3].split(",")
def level(study, pred):
    st = builtin(study)
    return [(s["label"], s) for s in st.settings if pred(s)]
sets = []
if "drag" in which: sets += [("drag",)+x for x in level("drag", lambda s: 18.4 <= s["drag"] <= 55.3)]
if "distance" in which: sets += [("distance",)+x for x in level("distance", lambda s: True)]
if "resolution" in which: sets += [("resolution",)+x for x in level("resolution", lambda s: True)]
if "sensor" in which: sets += [("sensor",)+x for x in level("sensor-noise", lambda s: s["sensor_noise"] in (0.001, 0.01, 0.1, 0.3, 0.5, 0.7, 0.85, 0.9))]
if "act" in which: sets += [("act",)+x for x in level("actuation-noise", lambda s: s["actuation_noise"] in (0.1, 0.2, 0.3, 0.4, 0.5, 0.7))]
for study, label, s in sets:
    robot, params = resolve(s)
    t = time.time(); df = mhpsim.run(robot, ctl, params, trials=trials, seed=0)
    print(f"{study:10s} {label:22s} {df.success.sum():3d}/{trials} reached {df.reached.sum():3d} med pump-s {df.pump_seconds.median():9.0f} med t {df.time.median():6.0f}  {time.time()-t:5.1f}s", flush=True)
