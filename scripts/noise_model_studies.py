"""Run the paper's noise studies under the other noise models (docs/noise-models.md).

Each variant of ``mhpsim.studies.report.NOISE_VARIANTS`` (the ones ``mhpsim reproduce``
runs) with 100 trials into ``OUT/<study>-<model>`` and prints the verdicts of the paper's
claims.  Usage: ``python scripts/noise_model_studies.py [OUT]`` (default runs/noise-models).
"""
import sys
import time

from mhpsim.studies.report import NOISE_VARIANTS, grade_tables, variant
from mhpsim.studies.runner import builtin, run_study


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "runs/noise-models"
    for name, model, hold in NOISE_VARIANTS:
        st = variant(builtin(name, trials=100), model, hold)
        t = time.time()
        df = run_study(st, f"{out}/{st.name}", quiet=True)
        claims = grade_tables({name: df})            # the variant's table graded by the base study's claims
        print(st.name, f"{time.time() - t:.0f} s", flush=True)
        for c in claims:
            print("   ", c.verdict, "|", c.statement, "|", c.measured, flush=True)


if __name__ == "__main__":        # the study runner's worker processes import this file
    main()
