"""Rerun trials of the committed full reproduction (docs/reproduction/full) on today's engine.

For each study (the five paper studies and the shapes study), the first, middle and last
setting, every controller of the setting, trials 0-5:
prints how many trials are identical (success, contact time, pump-seconds) to the
stored table.  Run from the repository root: ``python scripts/compare_with_full_run.py``.
"""
import pandas as pd

from mhpsim.studies.runner import run_chunk, study_of

for st in ["drag", "distance", "resolution", "actuation-noise", "sensor-noise", "shapes"]:
    d = f"docs/reproduction/full/{st}"
    old = pd.read_parquet(f"{d}/results.parquet")
    study = study_of(d)
    n_set = len(study.settings)
    picks = sorted({0, n_set // 2, n_set - 1})
    tot = same = 0
    for i in picks:
        setting = study.settings[i]
        ctls = setting.get("controllers") if isinstance(setting, dict) else None
        for c in ctls or study.controllers:
            rows = run_chunk(study.as_dict(), (i, c, 0, 6), 1)
            o = old[(old.setting == i) & (old.controller == c) & (old.trial < 6)].sort_values("trial")
            for r, (_, x) in zip(rows, o.iterrows()):
                tot += 1
                t_o = None if pd.isna(x["time"]) else float(x["time"])
                same += (r["success"] == bool(x["success"])) and (r["time"] == t_o) and \
                    abs(r["pump_seconds"] - x["pump_seconds"]) < 1e-9
    print(f"{st:16s} settings {picks}: {same} of {tot} trials identical to the stored full run", flush=True)
