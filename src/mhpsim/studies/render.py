"""The reproduction report as Markdown and as one self-contained HTML page (figures inlined).

Rendering only: what the claims say and how they are graded is in
:mod:`mhpsim.studies.claimbook` and :mod:`mhpsim.studies.claims`.
"""
from __future__ import annotations

import base64
import html
import math
import re
import time
from pathlib import Path

from mhpsim import __version__
from mhpsim.studies.claims import FAILS, HOLDS, MISSING, PARTLY, wilson

_MARK = {True: "yes", False: "no", None: "not measured"}


def counts(claims, source="paper") -> dict:
    mine = [c for c in claims if c.source == source]
    return {v: sum(c.verdict == v for c in mine) for v in (HOLDS, PARTLY, FAILS, MISSING)}


def _summary_line(n) -> str:
    return f"{n[HOLDS]} hold, {n[PARTLY]} partly, {n[FAILS]} do not hold, {n[MISSING]} not measured"


def markdown(sections, claims, figs, quick: bool, quick_trials: int, wall: float) -> str:
    L = ["# mhpsim reproduction report", "",
         f"mhpsim {__version__}; generated {time.strftime('%Y-%m-%d %H:%M')}; wall time {wall:.0f} s "
         "(studies resumed from finished chunks, or regraded with `mhpsim report`, count only the new work).", ""]
    if quick:
        lo_all = wilson(quick_trials, quick_trials)[0]
        lo_half, hi_half = wilson(quick_trials // 2, quick_trials)
        L += [f"**Quick mode**: {quick_trials} trials per setting and controller (the paper: 100) and a subset of the "
              "levels of each study (listed below). With so few trials a success rate's 95% Wilson interval is wide: "
              f"for {quick_trials} of {quick_trials} successes it is [{100 * lo_all:.0f}%, 100%], for half of them "
              f"[{100 * lo_half:.0f}%, {100 * hi_half:.0f}%]. Verdicts from quick mode are indications, not "
              "measurements; claims on levels quick mode does not run are \"not measured\".", ""]
    L += ["## Setup", "",
          "Model: `docs/model.md`. Defaults (docs/studies.md): 10x10x10 robot of 1 cm modules, c_d = 20, D = 85.5 cm, "
          "T = 1200 s, dt = 0.1 s; initial orientation uniform on SO(3); base seed 0 for every setting, so trial i of "
          "every level and every controller starts from the same orientation (common random numbers: a good design "
          "for comparing levels; a rate pooled over levels therefore counts each orientation once). Controllers: "
          "3d-0sp, 3d-2sp (paper Eqs. 20-33), 3d-5sp (our design, docs/controllers.md), centralized (calibrated "
          "gains).", ""]
    for st, df, summ in sections:
        L += _study_section(st, summ, figs)
    L += _claims_section(claims)
    return "\n".join(L) + "\n"


def _study_section(st, summ, figs) -> list[str]:
    L = [f"## {st.title}", "",
         f"Levels: {', '.join(s['label'] for s in st.settings)}; controllers: {', '.join(st.controllers)}"
         + (f" ({'; '.join(f'{k} not run: {v}' for k, v in st.skip.items())})" if st.skip else "")
         + f"; {st.trials} trials each. Data: `{st.name}/results.parquet`.", ""]
    if st.name in figs:
        L += [f"![{st.name}]({st.name}/{figs[st.name].name})", ""]
    if st.name == "shapes" and "shapes-grid" in figs:
        L += [f"![shapes]({st.name}/{figs['shapes-grid'].name})", "",
              "Each shape runs at 8 body lengths (D = 8 L + L/2 + 0.5 cm, L its largest extent) with "
              "T = 1200 s x D / 85.5 cm; geometry per shape in docs/shapes.md and in the table's columns.", ""]
    if st.name == "moving-goal" and "moving-goal-speed" in figs:
        L += [f"![goal speed]({st.name}/{figs['moving-goal-speed'].name})", "",
              "Goal speeds are fractions of v_inf = 1/sqrt(c_d) (0.224 cm/s at c_d = 20); linear motion in a random "
              "direction per trial; circles through the start goal; the course's trials succeed when face 1 touches "
              "all five waypoints in order within 3000 s. Analysis: docs/moving-goals.md.", ""]
    if st.name == "robust-noise" and "robust-noise-panels" in figs:
        L += [f"![robust noise]({st.name}/{figs['robust-noise-panels'].name})", "",
              "3D-robust (docs/controllers.md \"3D-robust\"): 3D-5SP's pumps over five quorum lines (1% of the "
              "modules) driven by outer faces whose goal sensor read 1 at each of the last 4 steps.", ""]
    L += ["| setting | " + " | ".join(st.controllers) + " |", "| --- |" + " --- |" * len(st.controllers)]
    for i, s in enumerate(st.settings):
        cells = []
        for c in st.controllers:
            r = summ[(summ["setting"] == i) & (summ["controller"] == c)]
            if len(r):
                r = r.iloc[0]
                mt = "" if math.isnan(r["median_time"]) else f", {r['median_time']:.0f} s"
                cells.append(f"{r['success']}/{r['trials']}{mt}")
            else:
                cells.append("")
        L.append(f"| {s['label']} | " + " | ".join(cells) + " |")
    L += ["", "Cells: successful/trials, median completion time of the successful trials.", ""]
    return L


def _claims_section(claims) -> list[str]:
    base = [c for c in claims if c.study == _base(c.study)]
    L = ["## The claims", ""]
    paper = counts(base, "paper")
    ours = counts(base, "ours")
    L += [f"The paper's claims: {_summary_line(paper)}."
          + (f" Our claims (beyond the paper): {_summary_line(ours)}." if sum(ours.values()) else ""), "",
          "A claim is a list of clauses, each a coded check (specs: `src/mhpsim/studies/claimbook.py`; clause "
          "types and statistics: `src/mhpsim/studies/claims.py`; docs/studies.md \"Claims\"). **holds**: every "
          "clause true; **partly**: some; **does not hold**: none. Each clause prints the 95% interval behind it, "
          "computed from independent trials (n); a verdict is *firm* when every clause's interval lies on the side "
          "of its threshold that the measurement is on, *fragile* otherwise (the clause says where it flips); a "
          "clause with a threshold of 0% or 100% is a count (no trial reaches, none fails), which no interval can "
          "clear: its interval says which true rates the count is consistent with (a claim of counts and computed facts only: *exact*).", "",
          "| claim | source | verdict | firm | rests on a modelling choice or theorem |", "| --- | --- | --- | --- | --- |"]
    for c in base:
        L.append(f"| {c.id}: {c.statement} | {c.source} | **{c.verdict}** | {_firmness(c)} | "
                 f"{'yes' if c.follows_from else ''} |")
    L.append("")
    for c in base:
        L += [f"### {c.id} — **{c.verdict}** ({_firmness(c)})", "", f"*{c.statement}*"
              f" ({'the paper' if c.source == 'paper' else 'ours'}; study `{c.study}`)", ""]
        for i, r in enumerate(c.clauses):
            extra = f" 95% interval {r.interval}" + (f" from n = {r.independent} independent trials" if r.independent else "") \
                if r.interval else ""
            fr = "" if r.firm is not False else f" — fragile: {r.flips}"
            L.append(f"* ({i + 1}) **{_MARK[r.holds]}**: {r.text}. Measured: {r.measured}.{extra}{fr}")
        if c.follows_from:
            L.append(f"* Rests on: {c.follows_from}.")
        if c.reason:
            L.append(f"* Most likely reason: {c.reason}.")
        sens = getattr(c, "sensitivity", None)
        if sens:
            L.append("* Under the other noise models (same levels, seeds and clauses): "
                     + "; ".join(f"{m}: **{v.verdict}** ({', '.join(_MARK[r.holds] for r in v.clauses)})"
                                 for m, v in sens.items()) + ".")
        L.append("")
    noisy = [c for c in base if getattr(c, "sensitivity", None)]
    if noisy:
        models = list(dict.fromkeys(m for c in noisy for m in c.sensitivity))
        L += ["### The paper's noise claims under each noise model", "",
              "The same levels, seeds and clauses under each noise model of docs/model.md \"Noise models\" (`replace` "
              "is the SPEC's model and the default; the others are readings the paper's text does not rule out). A "
              "model supports a claim where the verdict is **holds**.", "",
              "| claim | replace | " + " | ".join(models) + " |", "| --- | --- |" + " --- |" * len(models)]
        for c in noisy:
            L.append(f"| {c.statement} | {c.verdict} | " + " | ".join(
                c.sensitivity[m].verdict if m in c.sensitivity else "" for m in models) + " |")
        L.append("")
    return L


def _firmness(c) -> str:
    return {True: "firm", False: "fragile", None: "exact"}[c.firm]


def _base(name: str) -> str:
    for b in ("actuation-noise", "sensor-noise"):
        if name.startswith(b + "-"):
            return b
    return name


def page(md: str, out: Path) -> str:
    """A self-contained HTML rendering of the markdown (tables, headings, lists, images inlined)."""
    body, lines, i, in_list = [], md.splitlines(), 0, False
    while i < len(lines):
        line = lines[i]
        if line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            head, rest = rows[0], [r for r in rows[1:] if not all(set(c) <= set("- ") for c in r)]
            body.append("<table><thead><tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head) + "</tr></thead><tbody>"
                        + "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in rest)
                        + "</tbody></table>")
            continue
        if line.startswith("!["):
            src = line[line.index("(") + 1: line.rindex(")")]
            data = base64.b64encode((out / src).read_bytes()).decode()
            body.append(f'<p><img alt="{html.escape(src)}" src="data:image/png;base64,{data}" style="max-width:100%"></p>')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
        elif line.startswith("* "):
            if not in_list:
                body.append("<ul>")
                in_list = True
            body.append(f"<li>{_inline(line[2:])}</li>")
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
        if in_list and (i + 1 >= len(lines) or not lines[i + 1].startswith("* ")):
            body.append("</ul>")
            in_list = False
        i += 1
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:1em 0;font-size:0.85em}td,th{border:1px solid #bbb;padding:3px 6px}"
             "th{background:#eee}code{background:#f4f4f4}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>mhpsim reproduction report</title>"
            f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n")


def _inline(text: str) -> str:
    t = html.escape(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    t = re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"<i>\1</i>", t)
    t = re.sub(r"`(.+?)`", r"<code>\1</code>", t)
    return t
