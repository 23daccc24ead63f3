"""Compare controllers on the paper's drag, distance and resolution studies.

    python scripts/compare_controllers.py CONTROLLER [...] [--studies drag distance resolution]
        [--trials 100] [--seed 0] [--drag-max-k 27] --out FILE.jsonl

Each line of the output file is one setting's summary; the table is printed at the end
(and can be re-printed from the file with --table-only).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from mhpsim import controllers
from mhpsim.studies.catalog import resolve, settings
from mhpsim.engine.trials import run_trials, summarise


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("controllers", nargs="+")
    ap.add_argument("--studies", nargs="+", default=["drag", "distance", "resolution"])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--drag-max-k", type=int, default=27)
    ap.add_argument("--out", required=True)
    ap.add_argument("--table-only", action="store_true")
    a = ap.parse_args()
    out = Path(a.out)
    done = set()
    if out.exists():
        for line in out.read_text().splitlines():
            r = json.loads(line)
            done.add((r["controller"], r["study"], r["label"]))
    if not a.table_only:
        for name in a.controllers:
            ctl = controllers.get(name)
            for study in a.studies:
                sets = settings(study)
                if study == "drag":
                    sets = sets[: a.drag_max_k]
                for s in sets:
                    if (ctl.name, study, s["label"]) in done:
                        continue
                    robot, params = resolve(s)
                    t0 = time.perf_counter()
                    rows = run_trials(robot, ctl, params, trials=a.trials, seed=a.seed)
                    summ = summarise(rows)
                    rec = {"controller": ctl.name, "study": study, "label": s["label"], "trials": a.trials,
                           "seed": a.seed, "success": summ["success"], "reached": summ["reached"],
                           "median_time": summ["median_time_success"], "wall_s": round(time.perf_counter() - t0, 2)}
                    with out.open("a") as fh:
                        fh.write(json.dumps(rec) + "\n")
                    print(json.dumps(rec), flush=True)
    rows = [json.loads(l) for l in out.read_text().splitlines()]
    names = sorted({r["controller"] for r in rows})
    for study in a.studies:
        labels = [s["label"] for s in settings(study)]
        print(f"\n| {study} | " + " | ".join(names) + " |")
        print("| --- |" + " --- |" * len(names))
        for lab in labels:
            cells = []
            for n in names:
                m = [r for r in rows if r["controller"] == n and r["study"] == study and r["label"] == lab]
                cells.append(f"{m[0]['success']}/{m[0]['trials']}" if m else "")
            if any(cells):
                print(f"| {lab} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
