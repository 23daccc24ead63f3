"""The common ending of every benchmark: a header with the machine and its load, the rows, a JSON file."""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import mhpsim


def finish(title: str, conditions: str, load0, rows: list[str], results: dict, json_path: str | None) -> None:
    """Print ``title`` with the version, cores, Python, ``conditions`` and the load average
    before (``load0``, from ``os.getloadavg()``) and now, then the rows; write JSON if asked."""
    load1 = os.getloadavg()
    head = (f"mhpsim {mhpsim.__version__} {title}, {os.cpu_count()} cores, Python {sys.version.split()[0]}; "
            f"{conditions}; load average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
            f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    print(head)
    print("\n".join(rows))
    if json_path:
        Path(json_path).write_text(json.dumps({"header": head, "results": results}, indent=1))
