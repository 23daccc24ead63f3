"""Compare two reproduction folders study by study: every results table of OLD against the one of
the same study in NEW, row by row on (setting, controller, trial): how many rows differ in success,
reached, time or pump-seconds, and the largest relative difference of the final distance.

    python scripts/compare_reproductions.py NEW OLD      # e.g. a fresh `mhpsim reproduce --out NEW`
                                                          # against docs/reproduction/full
"""
import glob
import os
import sys

import numpy as np
import pandas as pd

KEY = ["setting", "controller", "trial"]


def main(new: str, old: str) -> int:
    total = differ = 0
    worst = 0.0
    for f in sorted(glob.glob(os.path.join(old, "*", "results.parquet"))):
        name = f.split(os.sep)[-2]
        g = os.path.join(new, name, "results.parquet")
        if not os.path.exists(g):
            print(f"{name:24s} missing in {new}")
            differ += 1
            continue
        a = pd.read_parquet(f).sort_values(KEY).reset_index(drop=True)
        b = pd.read_parquet(g).sort_values(KEY).reset_index(drop=True)
        if len(a) != len(b) or not (a[KEY].values == b[KEY].values).all():
            print(f"{name:24s} other rows ({len(a)} against {len(b)})")
            differ += 1
            continue
        n = sum(int((a[c].values != b[c].values).sum()) for c in ("success", "reached", "pump_seconds"))
        ta, tb = a["time"].to_numpy(float), b["time"].to_numpy(float)
        n += int((~((ta == tb) | (np.isnan(ta) & np.isnan(tb)))).sum())
        fa, fb = a["final_distance"].to_numpy(float), b["final_distance"].to_numpy(float)
        rel = float(np.nanmax(np.abs(fa - fb) / np.maximum(np.abs(fa), 1e-300))) if len(a) else 0.0
        worst = max(worst, rel)
        total += len(a)
        differ += n
        print(f"{name:24s} {len(a):6d} rows, {n} differ (success, reached, time, pump-seconds); "
              f"final distance within {rel:.1e} relative")
    print(f"all: {total} rows, {differ} differences; final distances within {worst:.1e} relative")
    return 0 if differ == 0 else 1


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[-2].strip(), file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))
