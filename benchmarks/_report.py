"""The common ending of every benchmark: a header with the machine and its load, the rows, a JSON file."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import mhpsim


def cpu_model() -> str:
    """The processor: its name, family and model (Linux: /proc/cpuinfo; elsewhere platform.processor())
    and the CPU LLVM compiles the engine for (two machines of one name differ: "AMD EPYC" was a Zen 3
    on 2026-12-22 and a Zen 5 on 2026-12-24, docs/performance.md)."""
    fields = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            key = key.strip()
            if key in ("model name", "cpu family", "model") and key not in fields:
                fields[key] = value.strip()
            if not line.strip() and fields:
                break
    except OSError:
        pass
    if "model name" in fields:
        name = fields["model name"]
        if "cpu family" in fields and "model" in fields:
            name += f", family {fields['cpu family']} model {fields['model']}"
    else:
        import platform
        name = platform.processor() or "unknown processor"
    try:
        import llvmlite.binding as ll
        name += f", LLVM target {ll.get_host_cpu_name()}"
    except Exception:       # the name is a label only; no benchmark depends on it
        pass
    return name


def finish(title: str, conditions: str, load0, rows: list[str], results: dict, json_path: str | None) -> None:
    """Print ``title`` with the version, cores, Python, ``conditions`` and the load average
    before (``load0``, from ``os.getloadavg()``) and now, then the rows; write JSON if asked."""
    load1 = os.getloadavg()
    head = (f"mhpsim {mhpsim.__version__} {title}, {os.cpu_count()} cores ({cpu_model()}), "
            f"Python {sys.version.split()[0]}; "
            f"{conditions}; load average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
            f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    print(head)
    print("\n".join(rows))
    if json_path:
        Path(json_path).write_text(json.dumps({"header": head, "results": results}, indent=1))


def arguments(doc: str, argv=None, repeats: int = 3, trials: int | None = None, quick: bool = False,
              cases: bool = False):
    """The options every benchmark takes: ``--repeats`` (default ``repeats``), ``--json FILE``, and
    ``--trials N`` (when ``trials`` is given) or ``--quick`` (when ``quick``); with ``cases``, the
    positional ``CASE ...``: substrings of the case labels to run (none: all)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=repeats)
    if trials is not None:
        ap.add_argument("--trials", type=int, default=trials)
    if quick:
        ap.add_argument("--quick", action="store_true", help="fewer trials (a smoke run)")
    ap.add_argument("--json", help="write the results to this JSON file")
    if cases:
        ap.add_argument("cases", nargs="*", help="substrings of the case labels to run (default: all)")
    a = ap.parse_args(argv)
    if a.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {a.repeats}")
    return a
