"""Study figures in the style of the paper's Figs. 4-8.

Top panel: success rate per setting and controller with 95% Wilson intervals.
Bottom panel: box plots of the completion times of the successful trials.
Every figure is written as PNG and SVG and can be regenerated from a results table
alone (``mhpsim study plot DIR``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from mhpsim.engine.trials import wilson

COLOURS = {"3d-0sp": "#1b9e77", "3d-2sp": "#d95f02", "3d-5sp": "#7570b3", "centralized": "#e7298a",
           "2d-0sp": "#1b9e77", "2d-1sp": "#66a61e", "2d-2sp": "#d95f02", "2d-centralized": "#e7298a",
           "3d-robust": "#222222"}


#: the figures' resolution; they are made at it (not only saved), so that the layout and the PNG
#: measure the text with one renderer
DPI = 110


def _save(fig, paths) -> None:
    """PNG and SVG, each written atomically; the figure is closed.  The same data give the same
    bytes: the SVG carries no date and its element ids come from a fixed salt (Matplotlib's
    ``svg.hashsalt``) instead of a random one (:func:`mhpsim.viz.files.save_figure`)."""
    import matplotlib.pyplot as plt
    from mhpsim.fileio import atomic_output
    from mhpsim.viz.files import save_figure
    try:
        for p in paths:
            with atomic_output(p) as tmp:
                save_figure(fig, tmp, DPI, p.suffix.lstrip("."))
    finally:
        plt.close(fig)


def summary_table(df):
    """Per (setting, label, controller), in the order of first appearance, sorted by setting
    (stable): trials, successes, rate, Wilson CI, reached, the median completion time of the
    successful trials and the mean pump time.  Each group's numbers are NumPy's on its rows (the
    median and mean as pandas' ``Series.median``/``mean`` compute them, NaN left out: the mean sums
    the group with NaN as 0, as pandas does; tested against them): one grouping for the whole
    table instead of a pandas selection per group."""
    import pandas as pd
    gb = df.groupby(["setting", "label", "controller"], sort=False)
    codes = gb.ngroup().to_numpy()
    order = np.argsort(codes, kind="stable")
    order = order[codes[order] >= 0]                 # rows of a key with no value belong to no group
    bounds = np.searchsorted(codes[order], np.arange(gb.ngroups + 1))
    success = df["success"].to_numpy(dtype=bool)
    reached = df["reached"].to_numpy()
    time = df["time"].to_numpy(dtype=float)
    pump = df["pump_seconds"].to_numpy(dtype=float)
    key_of = df[["setting", "label", "controller"]]
    rows = []
    for g in range(gb.ngroups):
        idx = order[bounds[g]:bounds[g + 1]]
        i, label, ctl = key_of.iloc[idx[0]]
        ok = success[idx]
        n, k = len(idx), int(ok.sum())
        lo, hi = wilson(k, n)
        t = time[idx][ok]
        t = t[~np.isnan(t)]
        p = pump[idx]
        counted = int((~np.isnan(p)).sum())
        rows.append({"setting": int(i), "label": label, "controller": ctl, "trials": n, "success": k,
                     "success_rate": k / n, "ci_low": lo, "ci_high": hi, "reached": int(reached[idx].sum()),
                     "median_time": float(np.median(t)) if len(t) else float("nan"),
                     "mean_pump_seconds": float(np.where(np.isnan(p), 0.0, p).sum() / counted) if counted
                     else float("nan")})
    return pd.DataFrame(rows).sort_values(["setting"], kind="stable").reset_index(drop=True)


def success_times(df) -> dict:
    """{(controller, setting): completion times of the successful trials, in row order}."""
    ok = df.loc[df["success"].to_numpy(dtype=bool), ["controller", "setting", "time"]]
    return {(c, int(i)): g["time"].to_numpy() for (c, i), g in ok.groupby(["controller", "setting"], sort=False)}


def _x_values(df, study):
    per = df.groupby("setting").first()
    if study.axis and study.axis in per.columns:
        x = per[study.axis].astype(float)
        if study.name == "distance":
            x = per["distance"].astype(float)
        return dict(zip(per.index, x)), True
    return {i: i for i in per.index}, False


def box_plot(ax, data, positions, width, colours) -> None:
    """Box plots of the samples ``data`` (a list of 1-D arrays) at x ``positions``, as Matplotlib's
    ``boxplot`` draws them (quartile box filled in the sample's colour at alpha 0.6, median line,
    whiskers to the furthest sample within 1.5 interquartile ranges, caps half the box's width,
    the samples beyond as fliers, x limits half a unit beyond the outermost boxes), with one
    collection per kind of mark instead of six artists per box: the figures with the most boxes
    drew about four hundred artists, twice (PNG and SVG).  The statistics are
    ``matplotlib.cbook.boxplot_stats``'s, so the marks are Matplotlib's own."""
    from matplotlib import cbook
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.colors import to_rgba
    stats = cbook.boxplot_stats(data)
    h = 0.5 * width
    boxes, whiskers, medians, fx, fy = [], [], [], [], []
    for x, st in zip(positions, stats):
        q1, q3 = st["q1"], st["q3"]
        boxes.append([(x - h, q1), (x + h, q1), (x + h, q3), (x - h, q3)])
        medians.append([(x - h, st["med"]), (x + h, st["med"])])
        whiskers += [[(x, q1), (x, st["whislo"])], [(x, q3), (x, st["whishi"])],
                     [(x - 0.5 * h, st["whislo"]), (x + 0.5 * h, st["whislo"])],
                     [(x - 0.5 * h, st["whishi"]), (x + 0.5 * h, st["whishi"])]]
        fx += [x] * len(st["fliers"])
        fy += list(st["fliers"])
    ax.add_collection(PolyCollection(boxes, facecolors=[to_rgba(c, 0.6) for c in colours],
                                     edgecolors=to_rgba("black", 0.6), linewidths=1.0, zorder=2),
                      autolim=True)
    ax.add_collection(LineCollection(whiskers, colors="black", linewidths=1.0, zorder=2), autolim=True)
    ax.add_collection(LineCollection(medians, colors="C1", linewidths=1.0, zorder=2.1), autolim=True)
    if fx:
        ax.plot(fx, fy, linestyle="none", marker="o", markersize=2, markerfacecolor="none",
                markeredgecolor="black", zorder=2)
    ax.autoscale_view()
    ax.set_xlim(min(positions) - 0.5, max(positions) + 0.5)


def plot_study(df, study, out_dir, stem: str | None = None) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = stem or f"fig-{study.name}"
    summ = summary_table(df)
    xmap, numeric = _x_values(df, study)
    settings = sorted(xmap)
    labels = {int(i): lab for i, lab in df.groupby("setting")["label"].first().items()}
    ctls = [c for c in study.controllers if c in set(df["controller"])]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7.5), sharex=False, dpi=DPI,
                                   gridspec_kw={"height_ratios": [1.1, 1]})
    n = len(ctls)
    if numeric:
        xs = np.array([xmap[i] for i in settings], dtype=float)
        if study.log_axis:
            span = np.log(xs.max() / xs.min()) if xs.max() > xs.min() else 1.0
            width = 0.012 * span
            offset = lambda j: np.exp(np.log(xs) + (j - (n - 1) / 2) * width)
        else:
            span = xs.max() - xs.min() if xs.max() > xs.min() else 1.0
            width = 0.01 * span
            offset = lambda j: xs + (j - (n - 1) / 2) * width
    else:
        xs = np.arange(len(settings), dtype=float)
        offset = lambda j: xs + (j - (n - 1) / 2) * 0.12
    for j, c in enumerate(ctls):
        s = summ[summ["controller"] == c].set_index("setting").reindex(settings)
        rate = 100 * s["success_rate"].to_numpy()
        err = np.vstack([rate - 100 * s["ci_low"].to_numpy(), 100 * s["ci_high"].to_numpy() - rate])
        ax1.errorbar(offset(j), rate, yerr=err, fmt="o-", ms=4, lw=1.2, capsize=2,
                     color=COLOURS.get(c), label=c)
    ax1.set_ylabel("successful trials (%)")
    ax1.set_ylim(-3, 103)
    ax1.grid(alpha=0.3)
    # above the panel, outside the data (a legend inside can hide a line)
    ax1.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=8, ncol=max(1, n), frameon=False)
    trials = int(summ["trials"].max()) if len(summ) else 0
    fig.suptitle(f"{study.title or study.name} — {trials} trials per setting and controller; "
                 f"bars: 95% Wilson intervals", fontsize=10)
    # box plots of completion times (successful trials)
    pos_all, data_all, col_all = [], [], []
    times = success_times(df)
    for j, c in enumerate(ctls):
        for k, i in enumerate(settings):
            t = times.get((c, int(i)), ())
            if len(t):
                pos_all.append(k + (j - (n - 1) / 2) * (0.8 / max(n, 1)))
                data_all.append(t)
                col_all.append(COLOURS.get(c, "#888888"))
    if data_all:
        box_plot(ax2, data_all, pos_all, 0.6 / max(n, 1), col_all)
    ax2.set_xticks(range(len(settings)))
    ax2.set_xticklabels([labels[i] for i in settings], rotation=60, ha="right", fontsize=7)
    ax2.set_ylabel("completion time (s), successful trials")
    ax2.grid(alpha=0.3)
    if numeric:
        ax1.set_xlabel(study.axis_label or study.axis)
        if study.log_axis:
            ax1.set_xscale("log")
    else:
        ax1.set_xticks(xs)
        ax1.set_xticklabels([labels[i] for i in settings], rotation=30, ha="right", fontsize=7)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    paths = [out_dir / f"{stem}.png", out_dir / f"{stem}.svg"]
    _save(fig, paths)
    return paths


def plot_goal_speed(df, study, out_dir, stem: str = "fig-moving-goal-speed") -> Path:
    """Success and completion time against the speed of a linearly moving goal (fractions of
    v_inf), per controller, with the pure-pursuit reference (docs/moving-goals.md)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mhpsim.analysis.pursuit import caught_fraction
    from mhpsim.model.goal import terminal_speed
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    first = df.groupby("setting").first()
    lin = first[first["goal_motion"].astype(str).str.startswith("linear")]
    summ = summary_table(df[df["setting"].isin(lin.index)])
    f_of = lin["goal_speed_vinf"].to_dict()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2), dpi=DPI)
    ctls = [c for c in study.controllers if c in set(summ["controller"])]
    for j, c in enumerate(ctls):
        s = summ[summ["controller"] == c].assign(f=lambda x: x["setting"].map(f_of)).sort_values("f")
        rate = 100 * s["success_rate"].to_numpy()
        err = np.vstack([rate - 100 * s["ci_low"].to_numpy(), 100 * s["ci_high"].to_numpy() - rate])
        ax1.errorbar(s["f"] + 0.004 * (j - len(ctls) / 2), rate, yerr=err, fmt="o-", ms=4, capsize=2,
                     color=COLOURS.get(c), label=c)
        ax2.plot(s["f"], s["median_time"], "o-", ms=4, color=COLOURS.get(c), label=c)
    if len(lin):
        row = lin.iloc[0]
        gap = float(row["distance"]) - 0.5 * float(row["module_size"]) * float(np.max(row["size"])) - float(row["goal_radius"])
        fs = np.linspace(0, 0.99, 200)
        v = terminal_speed(float(row["drag"]))
        ref = [100 * caught_fraction(gap, v, f, float(row["duration"])) for f in fs]
        ax1.plot(fs, ref, "k--", lw=1, label="pure pursuit at v_inf")
    ax1.set_xlabel("goal speed / v_inf (random direction)")
    ax1.set_ylabel("successful trials (%)")
    ax1.set_ylim(-3, 103)
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    ax2.set_xlabel("goal speed / v_inf (random direction)")
    ax2.set_ylabel("median completion time (s), successful trials")
    ax2.grid(alpha=0.3)
    trials = int(summ["trials"].max()) if len(summ) else 0
    fig.suptitle(f"Catching a goal in linear motion — {trials} trials per point; bars: 95% Wilson intervals",
                 fontsize=10)
    fig.tight_layout()
    paths = [out_dir / f"{stem}.png", out_dir / f"{stem}.svg"]
    _save(fig, paths)
    return paths[0]


def plot_shapes(df, study, out_dir, stem: str = "fig-shapes-grid") -> Path:
    """Success per shape (rows, each with a thumbnail) and controller (columns), one panel per
    dimension; cells coloured by success rate and labelled successes/trials."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mhpsim.model.library import resolve
    from mhpsim.viz.pictures import shape_picture
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summ = summary_table(df)
    first = df.groupby("setting")[["label", "dim"]].first()
    panels = [(d, first[first["dim"] == d]) for d in (3, 2) if (first["dim"] == d).any()]
    rows_total = sum(len(p) for _, p in panels)
    fig = plt.figure(figsize=(9, 0.42 * rows_total + 1.2 * len(panels) + 1.0), dpi=DPI)
    top = 1.0 - 0.5 / fig.get_figheight()
    for dim, part in panels:
        ctls = [c for c in study.controllers if c in set(summ[summ["setting"].isin(part.index)]["controller"])]
        h = (0.42 * len(part) + 0.6) / fig.get_figheight()
        ax = fig.add_axes((0.22, top - h + 0.25 / fig.get_figheight(), 0.7, h - 0.55 / fig.get_figheight()))
        grid = np.full((len(part), len(ctls)), np.nan)
        for i, sid in enumerate(part.index):
            for j, c in enumerate(ctls):
                r = summ[(summ["setting"] == sid) & (summ["controller"] == c)]
                if len(r):
                    grid[i, j] = r["success_rate"].iloc[0]
                    ax.text(j, i, f"{r['success'].iloc[0]}/{r['trials'].iloc[0]}", ha="center", va="center", fontsize=7)
        ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
        ax.set_xticks(range(len(ctls)))
        ax.set_xticklabels(ctls, fontsize=8)
        ax.xaxis.tick_top()
        ax.set_yticks(range(len(part)))
        ax.set_yticklabels(part["label"], fontsize=7)
        # a thumbnail left of each row
        for i, lab in enumerate(part["label"]):
            y0 = ax.get_position().y1 - (i + 1) * ax.get_position().height / len(part)
            hh = ax.get_position().height / len(part)
            tax = fig.add_axes((0.02, y0, 0.07, hh), projection="3d" if dim == 3 else None)
            try:
                shape_picture(resolve(lab), tax, raster=True)
            except Exception:           # a label that is not a shape name: no thumbnail
                tax.set_axis_off()
        top -= h + 0.6 / fig.get_figheight()
    trials = int(summ["trials"].max()) if len(summ) else 0
    fig.suptitle(f"{study.title or study.name}\nsuccess per shape and controller, {trials} trials each",
                 fontsize=10, y=0.998)
    paths = [out_dir / f"{stem}.png", out_dir / f"{stem}.svg"]
    _save(fig, paths)
    return paths[0]


def plot_robust_noise(df, study, out_dir, stem: str = "fig-robust-noise-panels") -> Path:
    """Success against sensor and actuation noise P under each noise model, per controller
    (the robust-noise study, docs/controllers.md "3D-robust"); bars: 95% Wilson intervals."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    first = df.groupby("setting").first()
    summ = summary_table(df)
    models = list(dict.fromkeys(first["noise_model"].astype(str)))
    fig, axes = plt.subplots(len(models), 2, figsize=(11, 3.6 * len(models)), squeeze=False, dpi=DPI)
    for r, model in enumerate(models):
        for col, (kind, column) in enumerate((("sensor", "sensor_noise"), ("actuation", "actuation_noise"))):
            ax = axes[r, col]
            sel = first[(first["noise_model"] == model) & first["label"].astype(str).str.startswith(kind)]
            p_of = sel[column].astype(float).to_dict()
            for j, c in enumerate(study.controllers):
                s = summ[(summ["controller"] == c) & summ["setting"].isin(p_of)]
                if not len(s):
                    continue
                s = s.assign(P=s["setting"].map(p_of)).sort_values("P")
                rate = 100 * s["success_rate"].to_numpy()
                err = np.vstack([rate - 100 * s["ci_low"].to_numpy(), 100 * s["ci_high"].to_numpy() - rate])
                ax.errorbar(s["P"] + 0.006 * (j - len(study.controllers) / 2), rate, yerr=err, fmt="o-", ms=3,
                            capsize=2, color=COLOURS.get(c), label=c)
            ax.set_title(f"{kind} noise, {model} model", fontsize=10)
            ax.set_xlabel(f"{kind} noise P")
            ax.set_ylabel("successful trials (%)")
            ax.set_ylim(-3, 103)
            ax.grid(alpha=0.3)
            if r == 0 and col == 0:
                ax.legend(fontsize=8)
    trials = int(summ["trials"].max()) if len(summ) else 0
    fig.suptitle(f"Memory and quorum lines under noise — 10x10x10, c_d 20, D 85.5 cm, T 1200 s, {trials} trials "
                 "per point", fontsize=10)
    fig.tight_layout()
    path = out_dir / f"{stem}.png"
    _save(fig, [path])
    return path
